"""Shared fixtures. Plots go to the non-interactive Agg backend."""

import matplotlib

matplotlib.use("Agg")

import pytest

import amb_design as amb


@pytest.fixture(scope="session")
def seed():
    """The built-in seed design (Table 1)."""
    return amb.load_design("seed_table1")


@pytest.fixture(scope="session", autouse=True)
def _seed_gates_once():
    """The built-in seed's gates (their box search included) are evaluated once per test
    process: the quick and full reports and the gate command line of the seed read the same
    GateReport. Only a design equal to the preset (same file hash and same content) is served
    from memory; every other design, and ``evaluate_gates.__wrapped__`` (the determinism test
    of the report), computes. Tests that replace ``evaluate_gates`` still can (monkeypatch)."""
    import amb_design.gates as gates_pkg
    from amb_design.gates import core

    real = core.evaluate_gates
    ref = amb.load_design("seed_table1")
    memo: dict = {}

    def evaluate_gates(design, progress=None):
        if design.sha256 == ref.sha256 and design == ref:
            if "seed" not in memo:
                memo["seed"] = real(design, progress)
            return memo["seed"]
        return real(design, progress)

    evaluate_gates.__wrapped__ = real
    evaluate_gates.__doc__ = real.__doc__
    core.evaluate_gates = gates_pkg.evaluate_gates = evaluate_gates
    try:
        yield
    finally:
        core.evaluate_gates = gates_pkg.evaluate_gates = real
