"""amb_design.tune: the convex-concave steps on a textbook loop against an independent
reference, the plant parametrization against the engine, the CLI's refusals."""

from __future__ import annotations

import numpy as np
import pytest

import amb_design as amb
from amb_design.design import CHANNELS, RPM
from amb_design.tune import ccp as C
from amb_design.tune.structure import basis, gains_of, unit_designs

A, KD, MS = 1.0, 2.0, 2.0  # P = 1/(s^2 - a^2), PD kP + kD s with kD fixed; max kP s.t. |S| <= Ms


def _block(w):
    s = 1j * np.asarray(w, float)
    G = (1.0 / (s**2 - A**2))[:, None, None]
    B = np.stack([np.ones_like(s), s])[:, :, None, None]
    return C.Block(G, B)


def _exact_peak(kP):
    """max over w of |S(jw)| = |(jw)^2 - a^2| / |(jw)^2 + kD jw + kP - a^2|, from the
    stationary points of |S|^2 as a rational function of x = w^2 (numpy roots), not a grid."""
    # |S|^2 = (x + a^2)^2 / ((kP - a^2 - x)^2 + kD^2 x) = n(x)/d(x); d/dx: n'd - nd' = 0
    n = np.poly1d([1.0, 2 * A**2, A**4])
    c = kP - A**2
    d = np.poly1d([1.0, -2 * c + KD**2, c**2])
    r = (n.deriv() * d - n * d.deriv()).roots
    xs = [0.0] + [float(x.real) for x in r if abs(x.imag) < 1e-9 and x.real > 0]
    return max(np.sqrt(n(x) / d(x)) for x in xs), 1.0  # (and |S| -> 1 as w -> inf)


def _reference_kP():
    lo, hi = A**2 + 2.0, 1e3  # |S(0)| = a^2/(kP - a^2) <= Ms from kP >= 1.5: lo is feasible
    assert _exact_peak(lo)[0] <= MS < _exact_peak(hi)[0]
    for _ in range(200):
        m = 0.5 * (lo + hi)
        lo, hi = (m, hi) if _exact_peak(m)[0] <= MS else (lo, m)
    return lo


def _ccp_kp(blocks, k, **kw):
    """CCP on the textbook loop: kP free (kD held), no bounds, unit trust scale, |S| <= MS,
    maximize kP."""
    return C.ccp(
        blocks,
        k,
        np.array([True, False]),
        np.zeros(2),
        np.full(2, np.inf),
        np.ones(2),
        MS,
        linear=np.array([-1.0, 0.0]),
        **kw,
    )


def test_textbook_pd_reaches_the_ms_optimal_kP():
    """CCP from kP = 3 on a coarse grid, frequencies added where the exact peak exceeds Ms:
    kP within 1 % of the bisection on the exact H-infinity peak (14 for a = 1, kD = 2, Ms = 2)."""
    ref = _reference_kP()
    w = np.logspace(-1, 2, 30)
    blocks = [_block(w)]
    k = np.array([3.0, KD])
    hist = []
    for _ in range(10):
        k, hist = _ccp_kp(blocks, k, history=hist)
        pk = _exact_peak(k[0])[0]
        if pk <= MS * (1 + 1e-3):
            break
        # the stationary frequency of the exact peak joins the points
        x = np.linspace(0.01, 100, 20001) ** 2
        s = 1j * np.sqrt(x)
        wp = float(np.sqrt(x[np.argmax(np.abs((s**2 - A**2) / (s**2 + KD * s + k[0] - A**2)))]))
        blocks.append(_block(wp * np.array([0.99, 1.0, 1.01])))
    assert k[1] == KD  # held
    assert abs(k[0] - ref) / ref < 0.01, (k[0], ref)
    assert _exact_peak(k[0])[0] <= MS * 1.005  # the tuned loop meets Ms (slack band 0.2 %)


def test_siso_step_keeps_the_constraint_at_the_points():
    """For an affine SISO loop the linearized constraint implies |S| <= Ms at every point
    (|z| >= Re(conj z0 z)/|z0|): each accepted phase-2 step holds it on the grid."""
    blocks = [_block(np.logspace(-1, 2, 40))]
    hist = []
    _ccp_kp(blocks, np.array([3.0, KD]), history=hist, slack=0.0)
    for s in hist:
        if s.accepted and s.phase == 2:
            assert C.peak(blocks, np.array(s.gains)) <= MS * (1 + 1e-9)


@pytest.mark.parametrize(
    "speed_rpm, cross", [(0.0, (0.0, 0.0)), (4000.0, (0.0, 0.0)), (4000.0, (2e-3, 3e-4))]
)
def test_plant_parametrization_matches_the_engine(speed_rpm, cross):
    """G from the engine's S at the seed gains, closed with other gains through the affine
    basis, equals the engine's S of the design with those gains (rebuilt independently)."""
    from amb_design.analysis.loops import frequency_responses
    from amb_design.tune.core import _Plants

    d = amb.load_design("seed_table1")
    W = speed_rpm * RPM
    w = np.logspace(0, 4, 25)
    pl = _Plants(d, gains_of(d))
    G, B, _ = pl.plant({}, W, w)
    k1 = np.array([40.0, 20.0, 0.05, *cross])
    S = np.linalg.inv(np.eye(4) + G @ np.tensordot(k1, B, axes=(0, 0)))
    ch = {"controller.kP": 40.0, "controller.kI": 20.0, "controller.kD": 0.05}
    if any(cross):
        ch |= {"controller.cross.kP": cross[0], "controller.cross.kD": cross[1]}
    d1 = d.updated(ch)
    io = [f"d_sensor_{c}" for c in CHANNELS], [f"sensor_{c}" for c in CHANNELS]
    S1 = frequency_responses(d1, [W], w, *io)[0]
    # both are O(1) responses of a 20-state loop: 1e-7 absolute is far above rounding
    assert np.max(np.abs(S - S1)) < 1e-7


def test_basis_is_the_pid():
    """kP + kI/s + kD N s/(s + N) on the diagonal (the PID of model.chain's docstring)."""
    d = amb.load_design("seed_table1")
    w = np.array([3.0, 300.0])
    N = d.controller.channels[0].N
    K = np.tensordot(np.array([15.0, 0.5, 0.02, 0, 0]), basis(unit_designs(d), w, 100.0), 1)
    s = 1j * w
    ref = 15.0 + 0.5 / s + 0.02 * N * s / (s + N)
    np.testing.assert_allclose(np.diagonal(K, axis1=1, axis2=2), np.repeat(ref[:, None], 4, 1))
    assert np.all(np.abs(K[:, 0, 1:]) < 1e-12 * np.abs(ref[:, None]))


def test_cli_refuses_a_foreign_out(tmp_path, capsys):
    from amb_design.tune.__main__ import main

    f = tmp_path / "mine.toml"
    f.write_text("# my notes\n")
    assert main(["--design", "seed_table1", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did not write" in err
    assert f.read_text() == "# my notes\n"


def test_cli_bad_design_is_one_line(tmp_path, capsys):
    from amb_design.tune.__main__ import main

    assert main(["--design", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o.toml")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "o.toml").exists()


def test_goals_refuse_bad_input():
    from amb_design.errors import DesignError, InputError
    from amb_design.tune import TuneGoals

    with pytest.raises(InputError, match="max_sensitivity"):
        TuneGoals(max_sensitivity=0.5)
    with pytest.raises(DesignError, match="structure"):
        TuneGoals(structure="lqr")


def test_shipped_tuned_preset_certificate_recomputed():
    """The shipped preset, checked by the library's own gates (not the optimizer): zone A at
    nominal and over the box, the start's stability range kept, maneuver A at 3000 rpm tilting
    no more than the seed. (The maneuver current gates at 6000 rpm cannot pass for any
    controller: the gyroscopic torque alone needs Jp W rate / (Ki (l_mu + l_md)) > the linear
    range; asserted here as that physics, not as a tuning result.)"""
    from amb_design.analysis import speed_stability
    from amb_design.gates.checks import box_gates, sensitivity_gates

    d = amb.load_design("seed_table1_tuned")
    seed = amb.load_design("seed_table1")
    assert d.speed.min_rpm == 0.0 and abs(d.speed.max_rpm - 6000.0) < 1e-9  # rpm <-> rad/s
    res = {r.name: r for r in sensitivity_gates(d)[0] + box_gates(d)[0]}
    assert res["sensitivity_zone"].passed and res["sensitivity_zone"].measured == "A"
    assert res["sensitivity_zone_box"].passed and res["sensitivity_zone_box"].measured == "A"
    assert d.gates.box.max_zone == "A"
    first_seed = speed_stability(seed, speed_max=60000 * RPM).first_unstable_speed
    first = speed_stability(d, speed_max=2 * first_seed).first_unstable_speed
    assert first is None or first > first_seed  # the seed: 54 760 rpm
    tilt = amb.simulate(d, amb.maneuver_A("x"), speed=3000 * RPM).summary()["peak_tilt_deg"]
    tilt0 = amb.simulate(seed, amb.maneuver_A("x"), speed=3000 * RPM).summary()["peak_tilt_deg"]
    assert tilt <= tilt0
    b = d.bearings
    need = d.rotor.Jp * d.speed.max * 0.1 / (b.Ki[0] * (b.l_mu + b.l_md))
    assert need > min(b.bias_current, b.max_current - b.bias_current)


def test_maneuver_objective_is_the_simulated_tilt():
    """The objective's maneuver A tilt, written through the loop's frequency response on a
    periodic FFT grid, against the time simulation of amb.simulate (a second method): the
    peak within 2 % (the grid keeps 60 rad/s and one 144 s period: truncation and wrap-around
    of the slow integral mode, ~1 %)."""
    from amb_design.model import counts_per_metre
    from amb_design.tune.core import _Plants, maneuver_peak

    d = amb.load_design("seed_table1")
    tp = maneuver_peak(_Plants(d, gains_of(d)), 3000 * RPM, None)
    y = tp.response(gains_of(d))  # (T, 2) tilt error counts (e_u - e_d)/2
    beta = 2 * y[:, 0] / (counts_per_metre(d) * (d.sensors.l_su + d.sensors.l_sd))
    sim = amb.simulate(d, amb.maneuver_A("x"), speed=3000 * RPM).summary()
    assert np.degrees(np.max(np.abs(beta))) == pytest.approx(sim["peak_tilt_deg"], rel=0.02)


def test_result_dict_plot_and_progress(capsys):
    """A cheap tune (nominal only, two speeds, one round): JSON-able result, the
    before/after figure, one progress line per step on stderr."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from amb_design.tune import TuneGoals, TuneResult, tune

    d = amb.load_design("seed_table1")
    goals = TuneGoals(
        box=False, n_speeds=2, n_freqs=30, max_rounds=1, stable_to_rpm=None, max_steps=3
    )
    r = tune(d, goals, progress=True)
    assert isinstance(r, TuneResult) and amb.TuneResult is TuneResult
    json.dumps(r.to_dict())
    lines = capsys.readouterr().err.count("tune step")  # solved steps print (failed: none)
    assert 0 < lines <= len(r.history)
    ax = r.plot()
    assert len(ax.lines) == 5  # start and tuned at two speeds, the zone line
    plt.close(ax.figure)


def test_amb_tune_is_callable_after_the_package_import():
    """``amb_design.tune`` names the package once imported: it calls the function."""
    import amb_design.tune as pkg
    from amb_design.tune import core

    assert callable(amb.tune) and (amb.tune is core.tune or amb.tune is pkg)
    with pytest.raises(amb.InputError, match="design"):
        amb.tune("seed_table1")  # a name, not a Design


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--max-sensitivity", "5"], "max_sensitivity"),  # above the zone A/B boundary 3
        (["--max-gain-ratio", "0.5"], "max_gain_ratio"),  # below the start's gains
        (["--max-gain-ratio", "nan"], "max_gain_ratio"),
        (["--name", "x\ny"], "name"),  # checked before tuning, not after
        (["--maneuver-speed-rpm", "9000"], "maneuver-speed-rpm"),  # outside the range
        (["--design", "COUPLED"], "base.model"),
    ],
)
def test_cli_refuses_bad_goals_before_tuning(tmp_path, capsys, seed, args, field):
    """Each refusal is one line, exit 2, before any tuning step (no progress line) and with
    nothing written."""
    from amb_design.tune.__main__ import main

    if "COUPLED" in args:
        amb.dump_design(seed.updated({"base.model": "coupled"}), tmp_path / "c.toml")
        args = ["--design", str(tmp_path / "c.toml")]
    out = tmp_path / "o.toml"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err and "tune step" not in err
    assert not out.exists()


def test_cli_out_with_a_newline_and_the_input_itself_are_refused(tmp_path, capsys, seed):
    from amb_design.tune.__main__ import main

    assert main(["--out", str(tmp_path / "a\n[x]\n#.toml")]) == 2
    src = amb.dump_design(seed, tmp_path / "mine.toml")  # amb_design's header, but the input
    before = src.read_bytes()
    assert main(["--design", str(src), "--out", str(src)]) == 2
    assert src.read_bytes() == before
    assert "--design file itself" in capsys.readouterr().err


def test_app_write_never_replaces_a_users_file(tmp_path, seed):
    """The tuning app's button writes through the same rule as the CLIs: a new file, or one
    amb_design wrote; a user's own file is refused and left as it was."""
    from amb_design.errors import InputError
    from amb_design.tuning.design_io import write_tuned_design

    mine = tmp_path / "mine.toml"
    mine.write_text("# my hand-commented design\nforeign = 1\n")
    with pytest.raises(InputError):
        write_tuned_design(seed, mine)
    assert mine.read_text() == "# my hand-commented design\nforeign = 1\n"
    ours = write_tuned_design(seed, tmp_path / "ours.toml")
    assert write_tuned_design(seed.updated({"controller.kP": 16.0}), ours) == ours
