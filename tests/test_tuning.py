"""amb_design.tuning: the fast view returns the analysis's own numbers, the maneuver run, the
app's update step, the written TOML, result display."""

from __future__ import annotations

import json

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import campbell, margins, sensitivity
from amb_design.errors import DesignError, InputError
from amb_design.feedforward import feedforward_compensator
from amb_design.maneuver import current_limit, maneuver_A, maneuver_B, simulate
from amb_design.tuning import (
    TUNING_KEYS,
    TuningResult,
    evaluate,
    tuned_design,
    tuning_update,
    tuning_values,
    write_tuned_design,
)

RPM = amb.RPM

# designs the fast path must reproduce: the seed, a retuned PID, a speed range that leaves zone
# A (precession mode above ~5700 rpm), and a sampled controller with a computation delay
VARIANTS = {
    "seed": {},
    "retuned": {"controller.kP": 9.0, "controller.kD": 0.035, "controller.kI": 2.0},
    "wide_range": {"speed.max_rpm": 7000.0},
    "sampled": {"controller.Ts": 1e-4, "controller.delay_samples": 1},
}


@pytest.fixture(scope="module", params=list(VARIANTS))
def pair(request, seed):
    """(design, fast result, reference sensitivity, reference margins) on 12 speeds."""
    d = seed.updated(VARIANTS[request.param]) if VARIANTS[request.param] else seed
    sp = np.linspace(d.speed.min, d.speed.max, 12)
    fast = evaluate(d, speeds=sp, maneuver=None)
    return d, fast, sensitivity(d, speeds=sp), margins(d, speeds=sp, max_polish=0)


def test_sensitivity_peaks_match_reference(pair):
    # the tuning view reads the analysis's own loop metrics: identical, not close
    _, fast, ref, _ = pair
    np.testing.assert_array_equal(fast.stable, ref.stable)
    np.testing.assert_array_equal(fast.peak, ref.peak)
    np.testing.assert_array_equal(fast.peak_omega, ref.peak_omega)
    for c in amb.CHANNELS:
        assert fast.channel_summary(c)["zone"] == ref.channel_summary(c)["zone"]
    assert fast.zone == ref.zone


def test_margins_match_reference(pair):
    _, fast, _, ref = pair
    np.testing.assert_array_equal(fast.gain_margin_db, ref.gain_margin_db)
    np.testing.assert_array_equal(fast.phase_margin_deg, ref.phase_margin_deg)
    np.testing.assert_array_equal(fast.disk_margin, ref.disk_margin)


def test_campbell_is_the_analysis_one(pair):
    d, fast, _, _ = pair
    ref = campbell(d, fast.speeds)
    np.testing.assert_allclose(fast.campbell.eigenvalues, ref.eigenvalues, rtol=1e-9)
    assert fast.min_damping == pytest.approx(float(np.min(ref.min_damping)), rel=1e-9)


def test_wide_range_leaves_zone_a(seed):
    """Independent fact (seed preset comment): above ~5700 rpm the precession mode leaves A."""
    d = seed.updated(VARIANTS["wide_range"])
    r = evaluate(d, speeds=np.linspace(0, 7000 * RPM, 8), maneuver=None, margins=False)
    assert r.zone != "A"
    assert evaluate(seed, speeds=[0.0, 4000 * RPM], maneuver=None).zone == "A"


@pytest.mark.parametrize(
    ("maneuver", "axis", "lam", "rpm"),
    [("A", "x", 0.0, 3000.0), ("A", "both", 0.5, 4000.0), ("B", "y", 1.0, 2000.0)],
)
def test_maneuver_matches_simulate(seed, maneuver, axis, lam, rpm):
    """1 ms fast run vs the reference simulate (default step 0.2 ms, LTI feedforward)."""
    prof = (maneuver_A if maneuver == "A" else maneuver_B)(axis)
    r = evaluate(
        seed,
        speeds=[0.0, 4000 * RPM],
        maneuver=maneuver,
        axis=axis,
        lam=lam,
        speed=rpm * RPM,
        margins=False,
    )
    K = feedforward_compensator(seed, rpm * RPM, lam=lam) if lam else None
    ref = simulate(seed, prof, speed=rpm * RPM, feedforward=K).summary()
    got = r.maneuver.summary()
    # with lambda = 1 tilt and displacement are cancelled down to a fast transient residue
    # (amplifier-inverse mismatch, ~1e-3 of the uncompensated peaks), which a 1 ms grid samples
    # less finely than the default step: compare it in absolute terms
    tilt_atol = 1e-3 * ref["peak_tilt_deg"] if lam < 1 else 1e-6
    disp_atol = 1e-6 if lam < 1 else 1e-3
    assert got["peak_tilt_deg"] == pytest.approx(ref["peak_tilt_deg"], rel=1e-3, abs=tilt_atol)
    assert got["peak_current_a"] == pytest.approx(ref["peak_current_a"], rel=1e-3)
    assert got["peak_bearing_displacement_um"] == pytest.approx(
        ref["peak_bearing_displacement_um"], rel=1e-3, abs=disp_atol
    )
    assert r.maneuver.exact and r.maneuver.t[1] == pytest.approx(1e-3)
    assert r.current_limit == current_limit(seed)


def test_maneuver_same_as_simulate_at_same_step(seed):
    """Same step: the fast run and simulate solve the same exact recurrence."""
    r = evaluate(seed, speeds=[0.0], margins=False).maneuver
    ref = simulate(seed, maneuver_A("x"), dt=1e-3)
    np.testing.assert_allclose(r.beta, ref.beta, rtol=0, atol=1e-9 * np.abs(ref.beta).max())
    np.testing.assert_allclose(r.current, ref.current, rtol=0, atol=1e-9)
    assert r.crossings == ref.crossings


def test_unstable_design_is_zone_d_without_maneuver(seed):
    d = seed.updated({"controller.kP": 0.3})  # stiffness below the negative stiffness Kh
    r = evaluate(d, speeds=[0.0, 2000 * RPM])
    assert not r.stable.any()
    assert r.zone == "D" and np.all(np.isinf(r.peak))
    assert np.all(r.gain_margin_db == 0) and np.all(r.disk_margin == 0)
    assert r.maneuver is None and "unstable" in r.notes[0]
    assert "unstable" in r._repr_html_()


# ---- update step and TOML ---------------------------------------------------------------------
def test_tuning_values_round_trip(seed):
    v = tuning_values(seed)
    assert set(v) == set(TUNING_KEYS)
    d = tuned_design(seed, v)
    assert d.controller == seed.controller and d.speed == seed.speed


def test_tuning_update_applies_values(seed):
    vals = {"kP": 14.0, "kI": 1.0, "kD": 0.025, "N": 9000.0, "speed_rpm": 2500.0, "lam": 0.5}
    d, r = tuning_update(seed, vals, speeds=[0.0, 4000 * RPM])
    assert isinstance(r, TuningResult)
    for g in d.controller.channels:
        assert (g.kP, g.kI, g.kD, g.N) == (14.0, 1.0, 0.025, 9000.0)
    assert d.speed.nominal == pytest.approx(2500 * RPM)
    assert d.feedforward.lam == 0.5 and r.lam == 0.5
    assert r.maneuver_speed == pytest.approx(2500 * RPM)
    assert r.maneuver.speed == pytest.approx(2500 * RPM)
    assert "'feedforward'" in r.maneuver.feedforward
    # lambda = 0.5 halves the tilt of the same run without feedforward (linearity)
    _, r_none = tuning_update(seed, {**vals, "lam": 0.0}, speeds=[0.0, 4000 * RPM])
    peak = np.max(np.abs(r.maneuver.beta[r.maneuver.t < 10]))
    peak0 = np.max(np.abs(r_none.maneuver.beta[r_none.maneuver.t < 10]))
    assert peak / peak0 == pytest.approx(0.5, rel=2e-3)
    # a larger kD damps the tilt modes more: the smallest damping ratio grows
    _, r0 = tuning_update(seed, {"kD": 0.02}, speeds=[0.0, 4000 * RPM], maneuver=None)
    _, r1 = tuning_update(seed, {"kD": 0.03}, speeds=[0.0, 4000 * RPM], maneuver=None)
    assert r1.min_damping > r0.min_damping


@pytest.mark.parametrize(
    ("values", "err", "match"),
    [
        ({"kq": 1.0}, InputError, "unknown key 'kq'"),
        ({"kD": float("nan")}, InputError, "values.kD"),
        ({"kP": "15"}, InputError, "values.kP"),
        ({"speed_rpm": 9000.0}, DesignError, "nominal"),
    ],
)
def test_tuning_update_rejects_bad_values(seed, values, err, match):
    with pytest.raises(err, match=match):
        tuned_design(seed, values)


def test_written_toml_loads_and_passes_the_gates_cli(seed, tmp_path, capsys):
    from amb_design.gates.__main__ import main as gates_main

    d, _ = tuning_update(seed, {"kD": 0.03, "lam": 0.5}, speeds=[0.0], maneuver=None)
    p = write_tuned_design(d, tmp_path / "tuned.toml")
    back = amb.load_design(p)
    assert back == d
    assert back.controller.channels[0].kD == 0.03 and back.feedforward.lam == 0.5
    code = gates_main(["--design", str(p)])
    out = capsys.readouterr().out
    assert code in (0, 1), out
    assert "summary:" in out


@pytest.mark.slow
def test_written_toml_is_accepted_by_the_report(seed, tmp_path, capsys):
    from amb_design.report.__main__ import main as report_main

    d = tuned_design(seed, {"kD": 0.03, "lam": 0.5})
    p = write_tuned_design(d, tmp_path / "tuned.toml")
    code = report_main(
        ["--design", str(p), "--out", str(tmp_path / "rep"), "--quick", "--no-progress"]
    )
    assert code == 0, capsys.readouterr()
    assert (tmp_path / "rep" / "index.html").is_file()


# ---- result display ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def result(seed):
    return evaluate(seed)


def test_result_summaries_and_dict(result):
    ms = result.maneuver_summary()
    assert ms["current_limit_a"] == 0.5 and 0 < ms["current_fraction"] < 1
    assert ms["displacement_limit_um"] == pytest.approx(0.3 * 250.0)
    assert result.zones == {c: "A" for c in amb.CHANNELS}
    d = json.loads(json.dumps(result.to_dict()))
    assert d["worst"]["zone"] == "A" and d["stable"] is True
    assert set(result.timings_ms) == {"family", "campbell", "sweep", "maneuver", "total"}


def test_repr_html_has_key_numbers(result):
    html = result._repr_html_()
    w = result.worst
    assert f"{w['peak']:.3f}" in html
    for key in ("zone", "min damping ratio", "Maneuver", "control current", "zone A/B"):
        assert key in html


def test_plot_dashboard(result):
    import matplotlib.pyplot as plt

    fig = result.plot()
    assert len(fig.axes) >= 4
    assert "zone" in fig.axes[0].get_title()
    fig2 = result.plot(fig=fig)
    assert fig2 is fig
    plt.close(fig)
    fig3, axes = plt.subplots(2, 2)
    assert result.plot(ax=axes) is fig3
    with pytest.raises(InputError, match="4 Axes"):
        result.plot(ax=axes[0])
    plt.close(fig3)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"maneuver": "C"}, "maneuver"),
        ({"lam": -1.0}, "lam"),
        ({"dt": 0.0}, "dt"),
        ({"speeds": []}, "speeds"),
    ],
)
def test_evaluate_rejects_bad_input(seed, kw, match):
    with pytest.raises(InputError, match=match):
        evaluate(seed, **kw)


def test_main_results_have_html_reprs():
    from amb_design.analysis import (
        AnalysisResult,
        CampbellResult,
        MarginsResult,
        SensitivityResult,
    )
    from amb_design.feedforward import RobustFeedforward
    from amb_design.maneuver import ManeuverResult

    for cls in (
        CampbellResult,
        SensitivityResult,
        MarginsResult,
        ManeuverResult,
        RobustFeedforward,
        AnalysisResult,
        TuningResult,
    ):
        assert callable(getattr(cls, "_repr_html_", None)), cls.__name__


# ---- the widget app (no browser: drive its update function) -----------------------------------
def test_tuning_app_updates_and_writes(seed, tmp_path):
    pytest.importorskip("ipywidgets")
    from amb_design.tuning import tuning_app

    target = tmp_path / "app.toml"
    app = tuning_app(seed, path=str(target), speeds=[0.0, 4000 * RPM])
    assert set(app.sliders) == set(TUNING_KEYS)
    assert app.state["result"].zone == "A"
    app.sliders["kD"].value = 0.03  # triggers a re-evaluation, as a slider release does
    assert app.state["design"].controller.channels[0].kD == pytest.approx(0.03)
    assert "Maneuver" in app.children[0].children[1].value
    app.write(None)
    assert amb.load_design(target) == app.state["design"]


def test_ill_conditioned_fallback_route(seed, monkeypatch):
    """Speeds whose eigenvector matrix is refused take the engine's Schur route: the same
    numbers (the two routes are independent evaluations of one response)."""
    import amb_design.model.engine as engine

    sp = np.linspace(0.0, 4000 * RPM, 4)
    fast = evaluate(seed, speeds=sp, maneuver=None)
    monkeypatch.setattr(engine, "EIG_COND_LIMIT", 0.0)  # every speed falls back
    slow = evaluate(seed, speeds=sp, maneuver=None)
    np.testing.assert_allclose(slow.peak, fast.peak, rtol=1e-9)
    np.testing.assert_allclose(slow.gain_margin_db, fast.gain_margin_db, rtol=1e-9)
    np.testing.assert_allclose(slow.phase_margin_deg, fast.phase_margin_deg, rtol=1e-9)
    np.testing.assert_allclose(slow.disk_margin, fast.disk_margin, rtol=1e-9)


def test_docstring_examples():
    import doctest

    from amb_design.tuning import app, design_io, view

    for mod in (view, design_io, app):
        res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        assert res.attempted > 0 and res.failed == 0, mod.__name__


def test_tuning_app_tune_button(seed):
    """The tune button runs amb_design.tune from the current values and puts the tuned gains
    on the sliders (a cheap goal: nominal only, two speeds, one certificate round)."""
    pytest.importorskip("ipywidgets")
    from amb_design.tune import TuneGoals
    from amb_design.tuning import tuning_app

    app = tuning_app(seed, speeds=[0.0, 4000 * RPM])
    goals = TuneGoals(
        box=False, n_speeds=2, n_freqs=30, max_rounds=1, stable_to_rpm=None, max_steps=4
    )
    r = app.tune(None, goals=goals)
    assert r is not None and app.state["tune"] is r
    for k in ("kP", "kI", "kD"):
        assert app.sliders[k].value == pytest.approx(r.gains[k], rel=1e-6)
        assert app.state["design"].controller.channels[0].__getattribute__(k) == pytest.approx(
            r.gains[k], rel=1e-6
        )
    assert app.children[2].value  # the before/after figure
