"""The README's quoted mode frequencies and peaks are what the tools print, to the README's
rounding (a quoted "42.4" must be within half a unit of its last digit of the tool's value)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import campbell, sensitivity
from amb_design.maneuver import maneuver_A, maneuver_envelope, simulate

TEXT = re.sub(r"\s+", " ", (Path(__file__).resolve().parents[1] / "README.md").read_text())
W3000 = 3000 * amb.RPM


def _quoted(pattern: str) -> list[str]:
    m = re.search(pattern, TEXT)
    assert m, f"README no longer says: {pattern}"
    return list(m.groups())


def _agrees(value: float, quoted: str) -> bool:
    """Within half a unit of the quoted last digit (plus rounding noise)."""
    decimals = len(quoted.split(".")[1]) if "." in quoted else 0
    return abs(value - float(quoted)) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


@pytest.fixture(scope="module")
def modes(seed):
    return campbell(seed, speeds=[0.0, W3000])


def test_mode_frequencies_damped_and_undamped(modes):
    q = _quoted(
        r"at rest tilt ([\d.]+) Hz \(([\d.]+) Hz\), translation ([\d.]+) Hz \(([\d.]+) Hz\); "
        r"at 3000 rpm the backward tilt mode \(precession\) ([\d.]+) Hz \(([\d.]+) Hz\), the "
        r"forward tilt mode \(nutation\) ([\d.]+) Hz \(([\d.]+) Hz\)"
    )
    j = {lab: k for k, lab in enumerate(modes.labels)}
    fd, fn = modes.freq_hz, modes.natural_freq_hz  # damped Im(s)/2pi, undamped |s|/2pi
    tool = [
        fd[0, j["forward tilt"]],
        fn[0, j["forward tilt"]],
        fd[0, j["forward translation"]],
        fn[0, j["forward translation"]],
        fd[1, j["backward tilt"]],
        fn[1, j["backward tilt"]],
        fd[1, j["forward tilt"]],
        fn[1, j["forward tilt"]],
    ]
    bad = [(t, s) for t, s in zip(tool, q, strict=True) if not _agrees(float(t), s)]
    assert not bad, bad
    # at rest the forward and backward tilt modes are one (no gyroscopic coupling)
    assert fd[0, j["backward tilt"]] == pytest.approx(fd[0, j["forward tilt"]], rel=1e-9)


def test_sensitivity_peaks(seed):
    q4, q6 = _quoted(r"\|S\| = ([\d.]+) at 4000 rpm.*?raises \|S\| to ([\d.]+) \(zone B\)")
    s = sensitivity(seed, speeds=[4000 * amb.RPM, 6000 * amb.RPM])
    pk = s.peak.max(axis=1)
    assert _agrees(pk[0], q4) and _agrees(pk[1], q6), (pk, q4, q6)


def test_maneuver_a_peaks_and_envelope(seed):
    tilt, um, amp, rate = _quoted(
        r"Maneuver A about x at 3000 rpm: peak tilt ([\d.]+) deg, (\d+) um at the bearing, "
        r"([\d.]+) A of control current.*?allowed peak rate at 3000 rpm is ([\d.]+) rad/s"
    )
    s = simulate(seed, maneuver_A("x"), speed=W3000).summary()
    assert _agrees(s["peak_tilt_deg"], tilt), s["peak_tilt_deg"]
    assert _agrees(s["peak_bearing_displacement_um"], um), s["peak_bearing_displacement_um"]
    assert _agrees(s["peak_current_a"], amp), s["peak_current_a"]
    env = maneuver_envelope(seed, speeds=[W3000], axes=("x",))
    assert _agrees(env.at_nominal["x"], rate), env.at_nominal
    assert np.isfinite(env.at_nominal["x"])
