"""The dynamic (lead) basis of robust_gains, and one feedforward over the whole envelope.

References independent of the code under test: a direct python-control simulation of the
closed loop with lead channels; the first-order Taylor expansion of a delayed rate (the lead
gain that cancels a gyro delay d is d/lead_time); separate response sets per speed against
the one batch that folds the speeds into the scenarios; the LP over a superset of gains is
never worse; a single design point of the envelope is the single-point robust lambda.
"""

import dataclasses

import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import InputError
from amb_design.feedforward import (
    DYNAMIC_BASIS,
    MismatchSet,
    certify_envelope,
    envelope_gains,
    envelope_sample,
    feedforward_closed_loop,
    feedforward_compensator,
    mismatch_set,
    robust_gains,
    robust_lambda,
    scenario_responses,
    sensor_model,
)
from amb_design.model import simulate_lti

RPM = amb.RPM
RANGE = (2000 * RPM, 4000 * RPM)


@pytest.fixture(scope="module")
def design():
    return amb.load_design()


@pytest.fixture(scope="module")
def prof():
    return amb.maneuver_A("x")


def _delay_set(d):
    return MismatchSet(("gyro_delay",), np.array([[d]]), {"gyro_delay": (d, d)}, 0, None)


# --------------------------------------------------------------------------------------------
# the dynamic basis
# --------------------------------------------------------------------------------------------
def test_lead_channels_against_direct_simulation(design):
    """The fast path's lead channels against the python-control closed loop simulated at
    0.5 ms (a mismatch scenario with gyro delay: the leads' reason to exist)."""
    prof = amb.maneuver_A("x", start=0.5, reverse=6.5)
    sc = mismatch_set(design, n=1, seed=3, vertices=False)
    rs = scenario_responses(design, prof, sc, basis=DYNAMIC_BASIS)
    g = dict(zip(DYNAMIC_BASIS, (1.02, 0.9, 1.4, 2.2, 1.5), strict=True))
    scn = sc.scenario(0)
    W = design.speed.nominal
    td = design.with_params({k: scn[k] for k in ("Jp", "Ki", "amp_time_constant")})
    sens = dataclasses.replace(
        sensor_model(design), gyro_scale=scn["gyro_scale"], gyro_delay=scn["gyro_delay"]
    )
    K = feedforward_compensator(design, W, gains=g, basis=DYNAMIC_BASIS, sensors=sens)
    S = feedforward_closed_loop(design, W * scn["speed"], K, true_design=td)
    h = 5e-4
    t = np.arange(0.0, rs.t[-1] + h / 2, h)
    ins, outs = list(S.input_labels), list(S.output_labels)
    u = np.zeros((t.size, len(ins)))
    u[:, ins.index("thetadot_x")] = prof.rate(t)[:, 0]
    u[:, ins.index("thetaddot_x")] = prof.accel(t)[:, 0]
    meth = ["zoh" if n.startswith("thetaddot") else "foh" for n in ins]
    rows = [outs.index("beta"), outs.index("alpha")]
    y = simulate_lti(
        *(np.asarray(M) for M in (S.A, S.B)),
        np.asarray(S.C)[rows],
        np.asarray(S.D)[rows],
        t,
        u,
        method=meth,
    )
    on = np.abs(np.round(rs.t / h) * h - rs.t) < 1e-9
    ye = rs.response([g[b] for b in DYNAMIC_BASIS])[0][:, on]
    yd = y[np.round(rs.t[on] / h).astype(int)].T
    # exact at the grid points both ways: rounding, and the segment closed form vs 3.3e4 steps
    assert np.abs(ye - yd).max() / np.abs(rs.Y[0, 0]).max() < 1e-7


def test_dynamic_basis_reduces_to_lambda_when_leads_are_zero(design, prof):
    sc = mismatch_set(design, n=3, seed=1, vertices=False)
    dyn = scenario_responses(design, prof, sc, basis=DYNAMIC_BASIS)
    seed = scenario_responses(design, prof, sc)
    lam = 1.0175
    a = dyn.response([lam, lam, 0.0, 0.0, 0.0])
    b = seed.response([lam, lam])
    assert np.abs(a - b).max() / np.abs(b).max() < 1e-9  # two eigen-decompositions: rounding


def test_lead_gain_cancels_a_gyro_delay_to_first_order(design, prof):
    """A delayed rate r(t - d) = r(t) - d r'(t) + ...: with the ideal acceleration the lead
    channel (lead_time * r') that cancels it has the gain d/lead_time; its slope in d is
    1/lead_time (the offset is the 2 kHz amplifier inverse's residual lag), and the lead
    beats the best lambda several times over."""
    sens = sensor_model(design, "ideal")
    g, worst, lam_worst = [], [], []
    for dl in (0.5e-3, 2e-3):
        sc = _delay_set(dl)
        r = robust_gains(
            design, prof, basis=("rate", "accel", "rate_lead"), scenarios=sc, sensors=sens
        )
        g.append(r.gains["rate_lead"])
        worst.append(r.worst)
        lam_worst.append(robust_lambda(design, prof, scenarios=sc, sensors=sens).worst)
    slope = (g[1] - g[0]) / 1.5e-3 * 1e-3  # per lead_time (1 ms)
    assert slope == pytest.approx(1.0, rel=0.05)  # measured 0.968: second-order terms
    assert all(w < lw / 2 for w, lw in zip(worst, lam_worst, strict=True))


def test_dynamic_basis_never_worse_than_the_best_lambda(design, prof):
    ranges = {"Jp": (0.95, 1.05), "amp_time_constant": (0.7, 1.5), "gyro_delay": (0.0, 2e-3)}
    sc = mismatch_set(design, ranges=ranges, n=4, seed=4)
    r = robust_gains(design, prof, scenarios=sc)
    lam = robust_lambda(design, prof, scenarios=sc)
    assert set(r.gains) == set(DYNAMIC_BASIS)
    # the LP over a superset of gains (lambda is the point rate = accel = lambda, leads 0)
    assert r.worst <= lam.worst * (1 + 1e-7)


# --------------------------------------------------------------------------------------------
# the envelope
# --------------------------------------------------------------------------------------------
def test_speeds_folded_into_one_batch_equal_one_batch_per_speed(design, prof):
    sc = mismatch_set(design, n=2, seed=2, vertices=False)
    Ws = np.array([0.0, 2500 * RPM, 4000 * RPM])
    pts = sc.subset(np.tile(np.arange(2), 3))
    W = np.repeat(Ws, 2)
    one = scenario_responses(design, prof, pts, speed=W, currents=True)
    for k, w in enumerate(Ws[1:], start=1):
        sep = scenario_responses(design, prof, sc, speed=w, currents=True)
        part = one.Y[2 * k : 2 * k + 2]
        assert np.abs(part - sep.Y).max() / np.abs(sep.Y).max() < 1e-9
    # at rest the rate channels and the gyroscopic disturbance vanish
    assert np.abs(one.Y[:2, 1]).max() == 0.0


def test_one_envelope_point_is_the_single_point_design(design, prof):
    sc = mismatch_set(design, n=6, seed=5)
    W = 3000 * RPM
    env = envelope_gains(design, [prof], speeds=(W, W), n_speeds=1, scenarios=sc)
    sp = robust_lambda(design, prof, speed=W, scenarios=sc)
    assert env.lam(W) == pytest.approx(sp.lam, abs=1e-6)  # the same LP, Clarabel's tolerance
    assert env.worst_peak_tilt_rad == pytest.approx(sp.worst_peak_tilt_rad, rel=1e-6)  # rad


@pytest.fixture(scope="module")
def small_envelope(design):
    """A small envelope over 2000-4000 rpm x {A, B}: 3 design speeds, a 3-parameter box."""
    ranges = {"Jp": (0.95, 1.05), "Ki": (0.9, 1.1), "gyro_delay": (0.0, 2e-3)}
    sc = mismatch_set(design, ranges=ranges, n=4, seed=6)
    out = {}
    for kind in ("lambda", "lambda_affine", "channels"):
        out[kind] = envelope_gains(
            design, ("A", "B"), speeds=RANGE, n_speeds=3, gains=kind, scenarios=sc
        )
    sample = envelope_sample(design, 30, speeds=RANGE, ranges=ranges, seed=9)
    return out, sc, sample


def test_richer_parametrizations_are_never_worse(small_envelope):
    env, _, _ = small_envelope
    base = env["lambda"].worst_peak_tilt_rad
    for kind in ("lambda_affine", "channels"):
        assert env[kind].worst_peak_tilt_rad <= base * (1 + 1e-7), kind
    assert all(e.status == "optimal" for e in env.values())
    a = env["lambda_affine"]
    lo, hi = RANGE
    assert a.lam(lo) == pytest.approx(a.coefficients["l0"] + a.coefficients["l1"] * lo)
    assert a.gains(hi)["rate"] == pytest.approx(a.lam(hi))  # rate_gain = 1


def test_certification_on_the_design_points_is_the_design_worst(design, small_envelope):
    """certify_envelope on the design points themselves gives back the LP's worst (the same
    responses by another path: combined gains per point)."""
    env, sc, _ = small_envelope
    e = env["lambda_affine"]
    pts = dataclasses.replace(
        envelope_sample(design, 0, speeds=RANGE, ranges=sc.ranges),
        speeds=np.repeat(e.design_speeds, len(sc)),
        scenarios=sc.subset(np.tile(np.arange(len(sc)), e.design_speeds.size)),
    )
    c = certify_envelope(e, design, ("A", "B"), pts)
    assert c.worst_peak_tilt_rad == pytest.approx(e.worst_peak_tilt_rad, rel=1e-9)


def test_envelope_tilts_carry_rad_in_their_names_and_the_old_names_warn(small_envelope):
    """Like the single-point result: ``*_rad`` fields, the old names deprecated aliases of
    the same value."""
    env, _, _ = small_envelope
    e = env["lambda"]
    for new, old in (
        ("worst_peak_tilt_rad", "worst_peak_tilt"),
        ("uncompensated_peak_tilt_rad", "uncompensated_peak_tilt"),
    ):
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated: use {new}"):
            assert getattr(e, old) == getattr(e, new)
    assert 0 < e.worst_peak_tilt_rad < e.uncompensated_peak_tilt_rad  # the feedforward helps
    assert e.to_dict()["worst_peak_tilt_deg"] == pytest.approx(
        np.degrees(e.worst_peak_tilt_rad), rel=1e-12
    )


def test_envelope_sample_and_single_point_comparison(design, small_envelope):
    env, _, sample = small_envelope
    lo, hi = RANGE
    nv = 2**3
    assert len(sample) == 2 * nv + 30
    assert np.all(sample.speeds[:nv] == lo) and np.all(sample.speeds[nv : 2 * nv] == hi)
    assert np.all((sample.speeds >= lo) & (sample.speeds <= hi))
    e = certify_envelope(env["lambda"], design, ("A", "B"), sample)
    sp = certify_envelope({"rate": 1.0, "accel": 1.0}, design, ("A", "B"), sample)
    assert set(e.per_profile) == {"A (x)", "B (x)"}
    # the gyroscopic torque grows with speed: both worst cases at the top of the range
    assert e.worst["speed_rpm"] == pytest.approx(4000) and sp.worst["speed_rpm"] > 3000
    assert e.worst_peak_current > 0.3  # the feedforward carries the gyroscopic torque
    fig = e.plot()
    assert fig is not None
    import matplotlib.pyplot as plt

    plt.close("all")


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"gains": "quadratic"}, "gains"),
        ({"gains": "lambda", "basis": DYNAMIC_BASIS}, "basis"),
        ({"gains": "lambda_affine", "n_speeds": 1}, "n_speeds"),
        ({"speeds": (4000 * RPM, 2000 * RPM)}, "speeds"),
        ({"objective": "rms"}, "objective"),
        ({"profiles": ["C"]}, "profiles"),
    ],
)
def test_envelope_refuses_bad_input(design, kw, field):
    with pytest.raises(InputError) as exc:
        envelope_gains(design, **{"profiles": ("A",), **kw})
    assert exc.value.field == field


def test_envelope_gate_reads_the_typed_result(design):
    """[gates] max_ff_envelope_tilt_deg, off by default: a limit below the certified worst
    fails, one above passes, with the worst point named."""
    from amb_design.gates.checks import feedforward_envelope_gates

    assert design.gates.max_ff_envelope_tilt_deg is None
    assert feedforward_envelope_gates(design) == ([], [])
    small = {
        "feedforward.n_scenarios": 2,
        "feedforward.n_certify": 6,
        "feedforward.mismatch": {"Jp": [0.95, 1.05], "gyro_delay": [0.0, 0.002]},
        "speed.min_rpm": 2000.0,
    }
    res = {}
    for lim in (1e-4, 1.0):
        (g,), _ = feedforward_envelope_gates(
            design.updated({**small, "gates.max_ff_envelope_tilt_deg": lim})
        )
        res[lim] = g
    assert not res[1e-4].passed and res[1.0].passed
    assert res[1.0].name == "feedforward_envelope_tilt" and "rpm" in res[1.0].where
    assert res[1e-4].measured == res[1.0].measured > 1e-4
