"""Shared fixtures. Plots go to the non-interactive Agg backend."""

import matplotlib

matplotlib.use("Agg")

import pytest

import amb_design as amb


@pytest.fixture(scope="session")
def seed():
    """The built-in seed design (Table 1)."""
    return amb.load_design("seed_table1")
