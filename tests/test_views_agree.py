"""One engine, many views: the analysis, the tuning view, the report and the gates return the
same numbers for the same design and speed: identical, not close (they all read
``analysis.loop_metrics`` on the design's one family and search grid).

Also the grid-policy facts the views used to disagree on: a loop whose lower gain margin sits
below 1 rad/s (kP = 3, kI = 0.01) has the same margin in the gates as in ``margins()``, and a
sampled design is gated and reported down to 1 kHz sampling.
"""

from __future__ import annotations

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import analyze, loop_metrics, margins, sensitivity
from amb_design.gates import checks
from amb_design.model import frequency_band, frequency_grid, speed_grid
from amb_design.report import make_report
from amb_design.tuning import evaluate

CH = amb.CHANNELS


@pytest.fixture(scope="module")
def top(seed):
    """The seed's top speed, present exactly in every view's speed grid (its end)."""
    return seed.speed.max


@pytest.fixture(scope="module")
def views(seed, top, tmp_path_factory):
    sp = np.array([top])
    out = tmp_path_factory.mktemp("views") / "rep"
    rep = make_report(seed, out=out, speeds_rpm=[seed.speed.max_rpm], quick=True)
    return {
        "sensitivity": sensitivity(seed, speeds=sp),
        "margins": margins(seed, speeds=sp, max_polish=0, exact_multiloop=False),
        "tuning": evaluate(seed, speeds=sp, maneuver=None),
        "report": rep.metrics,
    }


def test_the_report_speed_is_the_design_top_speed(seed, top, views):
    assert views["report"]["speeds_rpm"] == [seed.speed.max_rpm]
    assert seed.speed.max_rpm * amb.RPM == top  # the report's rpm edge maps back exactly
    assert speed_grid(seed, 21)[-1] == top and speed_grid(seed, 9)[-1] == top


def test_worst_sensitivity_and_its_frequency_identical(views):
    s, t, r = views["sensitivity"], views["tuning"], views["report"]["sensitivity"]
    np.testing.assert_array_equal(t.peak, s.peak)
    np.testing.assert_array_equal(t.peak_omega, s.peak_omega)
    for j, c in enumerate(CH):
        assert r[c]["peak"] == s.peak[0, j]
        assert r[c]["freq_hz"] == s.peak_omega[0, j] / (2 * np.pi)
    assert r["worst"]["peak"] == s.worst["peak"] == t.worst["peak"]
    assert r["worst"]["freq_hz"] == s.worst["freq_hz"] == t.worst["freq_hz"]


def test_margins_identical(views):
    m, t, r = views["margins"], views["tuning"], views["report"]["margins"]
    np.testing.assert_array_equal(t.gain_margin_db, m.gain_margin_db)
    np.testing.assert_array_equal(t.phase_margin_deg, m.phase_margin_deg)
    np.testing.assert_array_equal(t.disk_margin, m.disk_margin)
    for j, c in enumerate(CH):
        assert r[c]["gain_margin_db"] == m.gain_margin_db[0, j]
        assert r[c]["phase_margin_deg"] == m.phase_margin_deg[0, j]
        assert r[c]["delay_margin_s"] == m.delay_margin_s[0, j]
        assert r[c]["disk_margin"] == m.disk_margin[0, j]


def test_gates_read_the_same_numbers(seed):
    """The gates' margins are the worst over their speed grid of the analysis's numbers, the
    worst speed refined by the analysis's own refinement (``worst_over_speed``)."""
    from amb_design.analysis import worst_over_speed

    sp = speed_grid(seed, checks.GATE_SPEEDS)
    m = margins(seed, speeds=sp, max_polish=0, exact_multiloop=False)
    ov = worst_over_speed(amb.closed_loop_family(seed), m.lm)
    got = {g.name: g for g in checks.margin_gates(seed)[0]}
    assert got["min_gain_margin_down_db"].measured == ov["gain_margin_down_db"].value
    assert got["min_gain_margin_up_db"].measured == ov["gain_margin_up_db"].value
    assert got["min_phase_margin_deg"].measured == abs(ov["phase_margin_deg"].value)
    assert got["min_disk_margin"].measured == ov["disk_margin"].value
    # the seed's worst numbers are all at its top speed, a grid speed: the grid's own minimum
    assert got["min_gain_margin_down_db"].measured == float(m.gain_margin_down_db.min())
    assert got["min_disk_margin"].measured == float(m.disk_margin.min())
    zone = checks.sensitivity_gates(seed)[0][0]
    s = sensitivity(seed, speeds=sp)
    assert zone.measured == s.worst["zone"]
    assert f"|S| = {s.worst['peak']:.4f}" in zone.detail


def test_one_speed_alone_or_in_a_sweep_gives_the_same_bits(seed, top):
    """A speed's numbers do not depend on which other speeds are evaluated with it."""
    fam = amb.closed_loop_family(seed)
    alone = loop_metrics(fam, np.array([top]))
    sweep = loop_metrics(fam, speed_grid(seed, 50))
    for name in ("peak", "peak_omega", "gain_margin_db", "phase_margin_deg", "disk_margin"):
        np.testing.assert_array_equal(getattr(sweep, name)[-1], getattr(alone, name)[0], name)


def test_plot_grid_does_not_change_the_numbers(seed, top):
    a = analyze(seed, speeds=[top], freqs=frequency_grid(seed, 200), worst_case_check=False)
    b = analyze(seed, speeds=[top], freqs=frequency_grid(seed, 3000), worst_case_check=False)
    np.testing.assert_array_equal(a.sensitivity.peak, b.sensitivity.peak)
    np.testing.assert_array_equal(a.margins.gain_margin_db, b.margins.gain_margin_db)


@pytest.mark.parametrize(("kP", "kI", "gm_db"), [(3.0, 0.01, 17.92), (0.6, 0.002, 3.80)])
def test_gates_see_the_low_frequency_gain_margin(seed, kP, kI, gm_db):
    """The lower gain margin's phase crossover lies below 1 rad/s here: the exact methods see
    every frequency in every view (the gates used to start at 1 rad/s and print 32.6 dB)."""
    d = seed.updated({"controller.kP": kP, "controller.kI": kI, "uncertainty": {}})
    g = {r.name: r for r in checks.margin_gates(d)[0]}["min_gain_margin_down_db"]
    m = margins(d, speeds=speed_grid(d, checks.GATE_SPEEDS), max_polish=0, exact_multiloop=False)
    assert g.measured == float(m.gain_margin_down_db.min())
    assert g.measured == pytest.approx(gm_db, abs=0.005)  # the printed two decimals


@pytest.mark.parametrize("Ts", [125e-6, 1e-3])
def test_sampled_grids_end_just_below_nyquist(seed, Ts):
    d = seed.updated({"controller.Ts": Ts})
    lo, hi = frequency_band(d)
    assert lo == pytest.approx(2 * np.pi * 0.01)
    assert hi == pytest.approx(0.999 * np.pi / Ts) and hi < np.pi / Ts
    w = frequency_grid(d, 50)
    assert w[0] == pytest.approx(lo) and w[-1] == pytest.approx(hi)
