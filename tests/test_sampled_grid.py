"""Sampled controllers down to 1 kHz are gated and reported: every frequency grid of the gates
and the report ends at the Nyquist frequency pi/Ts of a sampled design.

The seed's gains with one sample of delay are unstable at 1 kHz (a real verdict, not a grid
error), so the 1 kHz report is made for gains that a 1 kHz loop can hold (kP 4, kD 0.008,
N 1500 rad/s, no computation delay); the gates are run on both."""

from __future__ import annotations

import pytest

import amb_design as amb
from amb_design.gates.__main__ import main as gates_main
from amb_design.report.__main__ import main as report_main

# a common 8 kHz AMB controller and the slowest the issue asks for, one sample of delay each
TS = [pytest.param(1.25e-4, id="8kHz"), pytest.param(1e-3, id="1kHz")]


def _design(tmp_path, seed, ts, **changes):
    d = seed.updated({"controller.Ts": ts, "controller.delay_samples": 1, **changes})
    return str(amb.dump_design(d, tmp_path / "sampled.toml"))


#: gains a 1 kHz loop holds on the seed plant (the seed's own are unstable at 1 kHz)
SLOW = {"controller.kP": 4.0, "controller.kD": 0.008, "controller.N": 1500.0}


@pytest.mark.parametrize("ts", TS)
def test_sampled_design_is_gated(tmp_path, seed, capsys, ts):
    code = gates_main(["--design", _design(tmp_path, seed, ts)])
    out = capsys.readouterr()
    assert code in (0, 1), out.err  # evaluated, whatever the verdict
    assert "summary:" in out.out


@pytest.mark.parametrize("ts", [pytest.param(1e-3, id="1kHz")])  # 10 kHz: test_report.py
def test_sampled_design_is_reported(tmp_path, seed, capsys, ts):
    out = tmp_path / "rep"
    changes = SLOW | {"controller.delay_samples": 0} if ts == 1e-3 else {}
    path = _design(tmp_path, seed, ts, **changes)
    code = report_main(["--quick", "--no-progress", "--design", path, "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert (out / "index.html").is_file()
