"""Gates that cannot pass falsely: four designs the old gates passed now exit 1, the failing
line naming where; the gates read the analysis's typed results (the same numbers)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_stability import WINDOW

import amb_design as amb
from amb_design.analysis import loop_metrics, worst_over_speed
from amb_design.gates import checks
from amb_design.gates.__main__ import main
from amb_design.model import speed_grid

#: Fast variants: the maneuver gates and the box are checked elsewhere (test_gates.py).
FAST = {
    "gates.max_displacement_fraction": False,
    "gates.max_current_fraction": False,
    "uncertainty": {},
}

HIGH_BW = {
    "sensors.ks": 8e6,
    "controller.kD": 0.001,
    "controller.N": 1e6,
    "amplifier.time_constant": 1e-6,
    "controller.delay": 2e-5,
}


def _gates(tmp_path, capsys, design):
    path = amb.dump_design(design, tmp_path / "d.toml")
    code = main(["--design", str(path), "--json", str(tmp_path / "g.json")])
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "g.json").read_text())
    lines = {ln.split()[1]: ln for ln in out.splitlines() if ln.startswith(("PASS", "FAIL"))}
    return code, {g["name"]: g for g in data["gates"]}, lines


def test_high_bandwidth_design_fails_at_its_8_9_khz_peak(tmp_path, capsys, seed):
    code, g, lines = _gates(tmp_path, capsys, seed.updated({**HIGH_BW, **FAST}))
    assert code == 1
    z = g["sensitivity_zone"]
    assert not z["passed"] and z["measured"] == "C"
    assert "8892 Hz" in z["where"] and "4000 rpm" in z["where"]
    up = g["min_gain_margin_up_db"]
    assert not up["passed"] and up["measured"] == pytest.approx(2.863, abs=1e-3)
    assert not g["min_disk_margin"]["passed"]
    assert g["min_disk_margin"]["measured"] == pytest.approx(0.2391, abs=1e-4)
    assert (
        lines["sensitivity_zone"].startswith("FAIL") and "|S| = 4.5758" in lines["sensitivity_zone"]
    )


def test_low_gain_fails_the_lower_gain_margin_below_1_rad_s(tmp_path, capsys, seed):
    d = seed.updated(
        {
            "controller.kP": 0.6,
            "controller.kI": 0.002,
            "gates.max_zone": "D",
            "gates.min_gain_margin_db": 6.0,  # an old file's one-sided key: both sides
            **FAST,
        }
    )
    code, g, _ = _gates(tmp_path, capsys, d)
    assert code == 1
    assert g["sensitivity_zone"]["passed"]  # zone D allowed
    down = g["min_gain_margin_down_db"]
    assert not down["passed"] and down["limit"] == 6.0
    assert down["measured"] == pytest.approx(3.80, abs=0.005)
    assert "0.05038 Hz" in down["where"]  # 0.3165 rad/s: the phase crossover of the lower side
    assert g["min_gain_margin_up_db"]["passed"]  # 32.9 dB up


def test_design_unstable_only_between_grid_speeds_fails(tmp_path, capsys, seed):
    code, g, _ = _gates(tmp_path, capsys, seed.updated({**WINDOW, **FAST}))
    assert code == 1
    s = g["stable_over_speed_range"]
    assert not s["passed"] and s["measured"] == "unstable"
    assert s["where"].startswith("3320.") and "3344." in s["where"]
    assert "PROVED" in s["basis"]
    assert "164.3 Hz" in s["detail"]


def test_free_base_nutation_fails_stability(tmp_path, capsys, seed):
    d = seed.updated({"base.model": "coupled", **FAST})
    code, g, _ = _gates(tmp_path, capsys, d)
    assert code == 1
    s = g["stable_over_speed_range"]
    assert not s["passed"] and s["where"] == "0-4000 rpm"
    assert "nutation grows" in s["detail"] and "rigid-body" in s["detail"]
    out_note = json.loads((tmp_path / "g.json").read_text())["notes"]
    assert any("whole-spacecraft nutation" in n for n in out_note)
    assert g["sensitivity_zone"]["measured"] == "unstable"


def test_the_gates_read_the_analysis_numbers(seed):
    """The gate's values are ``worst_over_speed`` of ``loop_metrics`` on the gates' speeds:
    identical, not close."""
    a = checks.gate_analysis(seed)
    fam = amb.closed_loop_family(seed)
    lm = loop_metrics(fam, speed_grid(seed, checks.GATE_SPEEDS))
    ov = worst_over_speed(fam, lm)
    got = {r.name: r for r in checks.margin_gates(seed)[0]}
    for name, q, _ in checks.MARGINS:
        want = abs(ov[q].value) if q == "phase_margin_deg" else ov[q].value
        assert got[name].measured == want, name
        assert a.over_speed[q].value == ov[q].value
    np.testing.assert_array_equal(a.margins.lm.peak, lm.peak)
    zone = checks.sensitivity_gates(seed)[0][0]
    assert f"|S| = {ov.peak.value:.4f}" in zone.detail
    ml = got["min_multiloop_disk_margin"]
    assert ml.measured == a.margins.multiloop.alpha_lower
    # proved and counterexample bounds of the seed at 4000 rpm agree to 1e-6
    assert a.margins.multiloop.alpha_upper == pytest.approx(ml.measured, rel=1e-6)
