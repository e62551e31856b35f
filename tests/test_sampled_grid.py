"""Sampled controllers down to 1 kHz are gated and reported: every frequency grid of the gates
and the report ends at the Nyquist frequency pi/Ts of a sampled design.

Expected to fail until the one grid policy of the numerical engine lands (issue 13's branch);
strict, so the merge that fixes it has to flip these markers."""

from __future__ import annotations

import pytest

import amb_design as amb
from amb_design.gates.__main__ import main as gates_main
from amb_design.report.__main__ import main as report_main

GRID_XFAIL = pytest.mark.xfail(strict=True, reason="grid policy: engine branch")

# a common 8 kHz AMB controller and the slowest the issue asks for, one sample of delay each
TS = [pytest.param(1.25e-4, id="8kHz"), pytest.param(1e-3, id="1kHz")]


def _design(tmp_path, seed, ts):
    d = seed.updated({"controller.Ts": ts, "controller.delay_samples": 1})
    return str(amb.dump_design(d, tmp_path / "sampled.toml"))


@GRID_XFAIL
@pytest.mark.parametrize("ts", TS)
def test_sampled_design_is_gated(tmp_path, seed, capsys, ts):
    code = gates_main(["--design", _design(tmp_path, seed, ts)])
    out = capsys.readouterr()
    assert code in (0, 1), out.err  # evaluated, whatever the verdict
    assert "summary:" in out.out


@GRID_XFAIL
@pytest.mark.parametrize("ts", TS)
def test_sampled_design_is_reported(tmp_path, seed, capsys, ts):
    out = tmp_path / "rep"
    code = report_main(
        ["--quick", "--no-progress", "--design", _design(tmp_path, seed, ts), "--out", str(out)]
    )
    assert code == 0, capsys.readouterr().err
    assert (out / "index.html").is_file()
