"""Maneuver simulation: superposition, gyroscopic scaling, steady current, frequency response,
sampled -> continuous, limits, saturation, feedforward hook."""

import math

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import InputError
from amb_design.maneuver import (
    RateProfile,
    current_limit,
    default_dt,
    maneuver_A,
    maneuver_B,
    rate_profile,
    simulate,
)

W3000 = 3000 * amb.RPM


@pytest.fixture(scope="module")
def design():
    return amb.load_design("seed_table1")


@pytest.fixture(scope="module")
def run_A(design):
    return {ax: simulate(design, maneuver_A(ax), speed=W3000) for ax in ("x", "y", "both")}


def _all(r):
    return np.column_stack([r.beta, r.alpha, r.bearing, r.sensor, r.current, r.torque])


def test_superposition_x_plus_y_equals_both(run_A):
    s = _all(run_A["x"]) + _all(run_A["y"])
    b = _all(run_A["both"])
    scale = np.max(np.abs(b), axis=0)
    assert np.max(np.abs(s - b) / scale) < 1e-10


def test_symmetry_x_vs_y(run_A):
    # a symmetric rotor: the y maneuver mirrors the x one (alpha <-> beta up to sign)
    rx, ry = run_A["x"], run_A["y"]
    np.testing.assert_allclose(np.abs(rx.beta).max(), np.abs(ry.alpha).max(), rtol=1e-9)


def test_single_axis_barely_moves_other_axis(run_A):
    r = run_A["x"]
    assert np.abs(r.alpha).max() < 0.05 * np.abs(r.beta).max()
    assert np.abs(r.x).max() < 1e-15 and np.abs(r.y).max() < 1e-15  # pivot at centre


@pytest.mark.parametrize("rpm", [2000.0, 4000.0])
def test_steady_tilt_current_matches_gyroscopic_torque(design, rpm):
    # hold 0.05 rad/s long enough for the integrator to settle (exact at any dt)
    w = 0.05
    p = rate_profile(0.1, w, start=0.0, reverse=400.0)
    r = simulate(design, p, speed=rpm * amb.RPM, dt=1e-2, t_end=400.0)
    b = design.bearings
    per_amp = b.Ki[0] * (b.l_mu + b.l_md)  # torque per ampere of a differential pair
    expect = design.rotor.Jp * rpm * amb.RPM * w / per_amp
    np.testing.assert_allclose(r.current[-1, 0], -expect, rtol=1e-6)
    np.testing.assert_allclose(r.current[-1, 1], expect, rtol=1e-6)
    assert abs(r.beta[-1]) < 1e-8


def test_rate_response_scales_with_omega(design):
    # at a fixed closed loop, the thetadot input enters through Jp*Omega: doubling the speed
    # in the input only doubles the rate-driven response exactly
    fam = amb.closed_loop_family(design)
    A, B1, C, D = fam.at(W3000)
    _, B2, _, _ = fam.at(2 * W3000)
    k = fam.input_index("thetadot_x")
    # the column is Jp*Omega times a fixed vector: doubling Omega doubles it up to rounding of
    # one product (atol only lets exact zeros pass)
    np.testing.assert_allclose(B2[:, k], 2 * B1[:, k], rtol=1e-12, atol=1e-300)
    from amb_design.maneuver import simulate_lti

    t = np.arange(20001) * 1e-4
    u = np.interp(t, [0, 0.5, 2.0], [0, 0.1, 0.1])
    y1 = simulate_lti(A, B1[:, [k]], C, D[:, [k]], t, u)
    y2 = simulate_lti(A, B2[:, [k]], C, D[:, [k]], t, u)
    scale = np.abs(y2).max(axis=0)
    live = scale > 0
    assert np.max(np.abs(y2 - 2 * y1)[:, live] / scale[live]) < 1e-9


@pytest.mark.parametrize("freq_hz", [2.0, 16.0, 60.0])
def test_sinusoidal_rate_matches_frequency_response(design, freq_hz):
    fam = amb.closed_loop_family(design)
    A, B, C, D = fam.at(W3000)
    w, h, T, amp = 2 * math.pi * freq_hz, 1e-4, 4.0, 0.01
    tb = np.arange(round(T / h) + 1) * h
    p = RateProfile(tb, np.column_stack([amp * np.sin(w * tb), 0 * tb]), "sine")
    r = simulate(design, p, speed=W3000, dt=h, t_end=T)
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B)
    G = C @ X + D
    for out, sig in (("beta", r.beta), ("i_xu", r.current[:, 0])):
        o = fam.output_index(out)
        H = G[o, fam.input_index("thetadot_x")] + 1j * w * G[o, fam.input_index("thetaddot_x")]
        m = r.t >= 2.0
        tt = r.t[m]
        M = np.column_stack([np.cos(w * tt), np.sin(w * tt), np.ones_like(tt), tt, tt**2])
        c, *_ = np.linalg.lstsq(M, sig[m], rcond=None)
        Hest = (c[1] + 1j * c[0]) / amp  # y = Im(H amp e^{jwt})
        # the profile is the piecewise-linear interpolant of the sine: O((w h)^2) in amplitude
        assert abs(abs(Hest) / abs(H) - 1) < (w * h) ** 2 / 6 + 1e-6
        assert abs(np.angle(Hest / H)) < 1e-5


def test_sampled_converges_to_continuous(design):
    p = rate_profile(1.0, 0.1, start=0.05, reverse=0.25)
    rc = simulate(design, p, speed=W3000, dt=1e-5, t_end=0.6)
    errs = []
    for Ts in (2e-4, 1e-4, 5e-5):
        rs = simulate(design.updated({"controller.Ts": Ts}), p, speed=W3000, t_end=0.6)
        k = np.round(rs.t / 1e-5).astype(int)
        errs.append(np.max(np.abs(rs.beta - rc.beta[k])) / np.max(np.abs(rc.beta)))
    assert errs[2] < errs[1] < errs[0]
    assert errs[2] < 2e-3
    assert errs[1] / errs[0] == pytest.approx(0.5, abs=0.1)  # first order in Ts


def test_B_tilts_more_than_A_in_first_phase(design):
    pa = simulate(design, maneuver_A(), speed=W3000).phase_peaks()[0][2]
    pb = simulate(design, maneuver_B(), speed=W3000).phase_peaks()[0][2]
    assert pb > pa


def test_default_dt_puts_breakpoints_on_grid(design):
    h = default_dt(design, W3000, maneuver_B())
    q = maneuver_B().times / h
    assert np.allclose(q, np.round(q))
    r = simulate(design, maneuver_B(), speed=W3000)
    assert r.exact and "exact" in r.accuracy


def test_exact_regardless_of_dt(design):
    # the output at common times does not depend on the step when breakpoints are on the grid
    r1 = simulate(design, maneuver_A(), speed=W3000, dt=1e-4)
    r2 = simulate(design, maneuver_A(), speed=W3000, dt=5e-4)
    np.testing.assert_allclose(r2.beta, r1.beta[::5], rtol=0, atol=1e-9 * np.abs(r1.beta).max())


def test_limit_crossings_report_when_and_how_much(design):
    small = design.updated({"bearings.clearance_um": 60.0})  # zones at 18, 24, 30 um
    r = simulate(small, maneuver_A(), speed=W3000)
    rad = r.radial
    pk = float(rad.max())
    got = {(c.signal, c.limit.split(" (")[0]) for c in r.crossings}
    assert ("radial_u", "zone A/B") in got
    for c in r.crossings:
        if c.unit != "m":
            continue
        v = rad[:, 0 if c.signal == "radial_u" else 1]
        assert c.threshold < c.peak <= pk + 1e-18
        assert c.excess == pytest.approx(c.peak - c.threshold)
        k0 = np.argmax(v > c.threshold)
        assert c.first_time == pytest.approx(r.t[k0])
        assert str(c).startswith(c.signal)
    assert not r.ok
    assert r.to_dict()["crossings"]


def test_current_limit_crossing_and_saturation(design):
    # a bias just above the steady control current, below the transient peak: the opposite
    # coil would need < 0 A for a moment; the saturated run clips and stays bounded
    base = simulate(design, maneuver_A(), speed=W3000)
    peak, steady = np.abs(base.current).max(), abs(base.steady["i_xu"])
    bias = steady + 0.8 * (peak - steady)
    d = design.updated({"bearings.bias_current": bias})
    lin = simulate(d, maneuver_A(), speed=W3000)
    assert current_limit(d) == pytest.approx(bias)
    c = next(c for c in lin.crossings if "bias exhausted" in c.limit)
    assert c.excess == pytest.approx(peak - bias, rel=1e-9)
    assert c.peak == pytest.approx(bias - peak, rel=1e-9)
    sat = simulate(d, maneuver_A(), speed=W3000, nonlinear=True)
    assert np.abs(sat.current).max() <= bias * (1 + 1e-12)
    assert np.abs(sat.beta).max() > np.abs(lin.beta).max()  # less torque -> more tilt
    assert sat.t[-1] == lin.t[-1]


def test_saturation_below_steady_demand_ends_at_contact(design):
    # the bias cannot even carry the steady gyroscopic torque: the rotor tilts into the
    # backup bearing and the run stops there, saying so
    base = simulate(design, maneuver_A(), speed=W3000)
    d = design.updated({"bearings.bias_current": 0.7 * np.abs(base.current).max()})
    sat = simulate(d, maneuver_A(), speed=W3000, nonlinear=True)
    assert sat.t[-1] < maneuver_A().duration
    assert "contact" in sat.accuracy
    assert any("contact" in c.limit for c in sat.crossings)


def test_saturation_run_equals_linear_below_limit(design, run_A):
    sat = simulate(design, maneuver_A(), speed=W3000, nonlinear=True)
    lin = run_A["x"]
    np.testing.assert_allclose(sat.beta, lin.beta, rtol=0, atol=1e-9 * np.abs(lin.beta).max())


def test_feedforward_lti_equals_precomputed_signal(design):
    # a static feedforward: d_amp_xu = -d_amp_xd = k * thetadot_x
    k = 2.0e4
    ff = ct.ss(
        np.zeros((0, 0)),
        np.zeros((0, 1)),
        np.zeros((4, 0)),
        np.array([[k], [-k], [0], [0]]),
        inputs=["thetadot_x"],
        outputs=["d_amp_xu", "d_amp_xd", "d_amp_yu", "d_amp_yd"],
    )
    p = maneuver_A()
    r1 = simulate(design, p, speed=W3000, feedforward=ff)
    t = r1.t
    sig = np.column_stack([k * p.rate(t)[:, 0], -k * p.rate(t)[:, 0], 0 * t, 0 * t])
    r2 = simulate(design, p, speed=W3000, feedforward=sig)
    r3 = simulate(design, p, speed=W3000, feedforward=lambda t, rt, ac, sp: sig)
    # The three runs are the same linear recurrence over 110 001 steps; they differ only in
    # where the gain k enters (inside the loop's D matrix or as a precomputed input) and in the
    # evaluation order BLAS picks, so they agree to rounding accumulated over the run, not to
    # the last ulp (2.4e-12 of the peak measured on one machine; 2.6e-15 rad at a zero crossing
    # on another). rtol=0: beta crosses zero, where a relative test means nothing; the absolute
    # tolerance is 1e-9 of the peak tilt, orders of magnitude above rounding and far below the
    # effect of the feedforward checked on the last line.
    tol = 1e-9 * np.abs(r1.beta).max()
    np.testing.assert_allclose(r1.beta, r2.beta, rtol=0, atol=tol)
    np.testing.assert_allclose(r3.beta, r2.beta, rtol=0, atol=tol)
    r0 = simulate(design, p, speed=W3000)
    assert np.abs(r1.beta).max() != pytest.approx(np.abs(r0.beta).max())


def test_result_outputs(design, run_A):
    r = run_A["x"]
    d = r.to_dict()
    import json

    json.dumps(d)
    s = r.summary()
    assert s["peak_coil_current_a"] == pytest.approx(
        design.bearings.bias_current + s["peak_current_a"]
    )
    assert "ManeuverResult" in r._repr_html_()
    import matplotlib.pyplot as plt

    fig = r.plot()
    assert len(fig.axes) == 3
    plt.close(fig)
    fig, axes = plt.subplots(3, 1)
    assert r.plot(ax=axes) is fig
    plt.close(fig)
    extra = simulate(design, maneuver_A(), speed=W3000, outputs=["amp_in_xu"])
    assert extra.signals["amp_in_xu"].shape == r.t.shape


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"dt": -1.0}, "dt"),
        ({"t_end": 0.0}, "t_end"),
        ({"outputs": ["nope"]}, "unknown closed-loop output"),
        ({"feedforward": np.zeros((3, 4))}, "shape"),
        ({"speed": math.inf}, "speed"),
    ],
)
def test_simulate_rejects(design, kw, match):
    with pytest.raises(InputError, match=match):
        simulate(design, maneuver_A(), **kw)


def test_feedforward_rejects_bad_names(design):
    ff = ct.ss([], [], [], [[1.0]], inputs=["force_x"], outputs=["d_amp_xu"])
    with pytest.raises(InputError, match="inputs must be named"):
        simulate(design, maneuver_A(), feedforward=ff)
    ff = ct.ss([], [], [], [[1.0]], inputs=["thetadot_x"], outputs=["i_xu"])
    with pytest.raises(InputError, match="outputs must be named"):
        simulate(design, maneuver_A(), feedforward=ff)


def test_sampled_design_rejects_other_dt(design):
    with pytest.raises(InputError, match="Ts"):
        simulate(design.updated({"controller.Ts": 1e-4}), maneuver_A(), dt=2e-4)


@pytest.mark.parametrize("model", ["eq21", "coupled"])
def test_other_base_models_run(design, model):
    changes = {"base.model": model}
    if model == "coupled":
        changes["base.attitude_bandwidth_hz"] = 0.5
    d = design.updated(changes)
    r = simulate(d, maneuver_A(), speed=W3000, t_end=8.0)
    assert np.isfinite(r.beta).all() and np.abs(r.beta).max() > 0


def test_pivot_offset_feeds_centripetal(design):
    d = design.updated({"base.pivot_offset": [0.5, 0.0, 0.0]})
    r = simulate(d, maneuver_A("y"), speed=W3000)
    assert "centripetal" in r.inputs_used
    assert np.abs(r.x).max() > 0  # translation now excited
