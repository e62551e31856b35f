"""Feedforward compensator: distribution signs, amplifier inverse, nominal cancellation."""

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import InputError
from amb_design.feedforward import (
    amplifier_inverse,
    feedforward_closed_loop,
    feedforward_compensator,
    mismatch_set,
    scenario_responses,
    sensor_model,
    torque_distribution,
)
from amb_design.maneuver.profiles import maneuver_A, maneuver_B
from amb_design.model import simulate_lti


@pytest.fixture(scope="module")
def design():
    return amb.load_design()


@pytest.mark.parametrize("lu,ld", [(0.02, 0.02), (0.03, 0.015)])
@pytest.mark.parametrize("M", [(1.0, 0.0), (0.0, 1.0), (-0.3, 0.7)])
def test_distribution_torque_and_zero_force(design, lu, ld, M):
    d = design.updated({"bearings.l_mu": lu, "bearings.l_md": ld, "bearings.Ki": 110.0})
    i = torque_distribution(d) @ np.array(M)
    F = np.array(d.bearings.Ki) * i
    # docs/seed-reading.md: M_beta = l_mu F_xu - l_md F_xd, M_alpha = l_md F_yd - l_mu F_yu
    # abs=1e-12: torques of O(1) N m from a 4x2 solve; rounding is ~1e-16
    assert lu * F[0] - ld * F[1] == pytest.approx(M[0], abs=1e-12)
    assert ld * F[3] - lu * F[2] == pytest.approx(M[1], abs=1e-12)
    assert F[0] + F[1] == pytest.approx(0.0, abs=1e-12)
    assert F[2] + F[3] == pytest.approx(0.0, abs=1e-12)


def test_distribution_matches_closed_loop_torque_output(design):
    """The model's own M_beta/M_alpha outputs, fed the distributed currents (static map)."""
    W = design.speed.nominal
    cl = amb.closed_loop(design, W)
    # steady state of the amplifier: d_amp counts -> current i = Kw * counts; torque at zero
    # displacement from the output map F = Ki i. Check via the DC gain from d_amp to M with
    # the rotor held: use the F_* outputs' D/C relation on the amplifier states instead.
    T = torque_distribution(design)
    i = T @ np.array([0.4, -0.2])
    Ki = np.array(design.bearings.Ki)
    lm = design.bearings.l_mu
    F = Ki * i
    Mb = lm * F[0] - design.bearings.l_md * F[1]
    Ma = design.bearings.l_md * F[3] - lm * F[2]
    x = np.zeros(cl.nstates)
    st = list(cl.state_labels)
    for c, v in zip(amb.CHANNELS, i, strict=True):
        x[st.index(f"amp_{c}")] = v
    y = np.asarray(cl.C) @ x
    out = list(cl.output_labels)
    # rel=1e-12: one matrix-vector product of the realization against the same sum by hand
    assert y[out.index("M_beta")] == pytest.approx(Mb, rel=1e-12)
    assert y[out.index("M_alpha")] == pytest.approx(Ma, rel=1e-12)
    assert (Mb, Ma) == pytest.approx((0.4, -0.2), rel=1e-12)


@pytest.mark.parametrize("w", [1e2, 1e3, 1e4])
def test_amplifier_inverse(design, w):
    wb = 2e5
    G = amplifier_inverse(design, wb)
    a = design.amplifier
    Gw = ct.tf([a.gain], [a.time_constant, 1.0])
    val = complex((G * Gw)(1j * w))
    # rel=1e-12: the inverse cancels the lag exactly in exact arithmetic; evaluating two
    # first-order transfer functions at one frequency rounds at ~1e-16
    assert val == pytest.approx(1.0 / (1j * w / wb + 1.0), rel=1e-12)


def _simulate(sys, prof, names, h=5e-4, t_end=20.0):
    t = np.arange(0.0, t_end + h / 2, h)
    ins = list(sys.input_labels)
    u = np.zeros((t.size, len(ins)))
    u[:, ins.index("thetadot_x")] = prof.rate(t)[:, 0]
    u[:, ins.index("thetaddot_x")] = prof.accel(t)[:, 0]
    meth = ["zoh" if n.startswith("thetaddot") else "foh" for n in ins]
    rows = [sys.output_labels.index(n) for n in names]
    C, D = np.asarray(sys.C)[rows], np.asarray(sys.D)[rows]
    return t, simulate_lti(np.asarray(sys.A), np.asarray(sys.B), C, D, t, u, method=meth)


@pytest.mark.parametrize("maneuver", [maneuver_A, maneuver_B])
def test_nominal_cancellation_and_half(design, maneuver):
    """lambda = 1, ideal measurements, a 1e7 rad/s amplifier inverse: tilt ratio < 1e-6;
    lambda = 0.5 halves the tilt (linearity), to the same residual."""
    W = design.speed.nominal
    prof = maneuver()
    names = ("beta", "alpha")
    _, y0 = _simulate(amb.closed_loop(design, W), prof, names)
    peak0 = np.abs(y0).max()
    sens = sensor_model(design, "ideal")
    ys = {}
    for lam in (1.0, 0.5):
        S = feedforward_closed_loop(design, W, lam=lam, sensors=sens, inversion_bandwidth=1e7)
        _, ys[lam] = _simulate(S, prof, names)
    assert np.abs(ys[1.0]).max() / peak0 < 1e-6
    assert np.abs(ys[0.5] - 0.5 * y0).max() / peak0 < 1e-6
    assert np.abs(ys[0.5]).max() / peak0 == pytest.approx(0.5, abs=1e-6)


def test_nominal_cancellation_eq21(design):
    d = design.updated({"base.model": "eq21", "base.JD": 0.5})
    W = d.speed.nominal
    prof = maneuver_A()
    _, y0 = _simulate(amb.closed_loop(d, W), prof, ("beta", "alpha"))
    S = feedforward_closed_loop(
        d, W, lam=1.0, sensors=sensor_model(d, "ideal"), inversion_bandwidth=1e7
    )
    _, y = _simulate(S, prof, ("beta", "alpha"))
    assert np.abs(y).max() / np.abs(y0).max() < 1e-6


def test_residual_scales_with_inversion_bandwidth(design):
    """What limits the cancellation: the amplifier inverse's bandwidth (residual ~ 1/wb)."""
    W = design.speed.nominal
    prof = maneuver_A()
    _, y0 = _simulate(amb.closed_loop(design, W), prof, ("beta",))
    sens = sensor_model(design, "ideal")
    r = []
    for wb in (1e5, 1e6):
        S = feedforward_closed_loop(design, W, lam=1.0, sensors=sens, inversion_bandwidth=wb)
        _, y = _simulate(S, prof, ("beta",))
        r.append(np.abs(y).max() / np.abs(y0).max())
    assert r[0] / r[1] == pytest.approx(10.0, rel=0.05)


def test_closed_loop_matches_series_formula(design):
    W = design.speed.nominal
    K = feedforward_compensator(design, W, lam=0.8)
    S = feedforward_closed_loop(design, W, K)
    cl = amb.closed_loop(design, W)
    # frequency response from thetadot_x to beta: series formula
    w = 2 * np.pi * 5.0
    g_cl = np.asarray(cl(1j * w))
    g_k = np.asarray(K(1j * w))
    ic = list(cl.input_labels)
    ob = cl.output_labels.index("beta")
    damp = [ic.index(f"d_amp_{c}") for c in amb.CHANNELS]
    expect = g_cl[ob, ic.index("thetadot_x")] + g_cl[ob, damp] @ g_k[:, 0]
    got = np.asarray(S(1j * w))[S.output_labels.index("beta"), S.input_labels.index("thetadot_x")]
    assert got == pytest.approx(expect, rel=1e-9)


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"basis": ("rate", "nope")}, "unknown channel"),
        ({"inversion_bandwidth": -1.0}, "inversion_bandwidth"),
        ({"gains": {"lead": 1.0}}, "not in basis"),
    ],
)
def test_bad_input(design, kw, match):
    with pytest.raises(InputError, match=match):
        feedforward_compensator(design, **kw)


def test_coupled_base_refused_by_the_affine_design(design):
    """The coupled base has a compensator (its gyro reads the base the compensator moves), but
    the scenario responses need the tilt affine in the gains: a typed refusal names the field."""
    d = design.updated({"base.model": "coupled"})
    assert "attitude_torque_x" in feedforward_compensator(d).input_labels
    with pytest.raises(InputError, match="affine") as exc:
        scenario_responses(d, maneuver_A(), mismatch_set(d, n=1, seed=0, vertices=False))
    assert exc.value.field == "base.model"
