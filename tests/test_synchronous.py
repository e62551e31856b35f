"""Synchronous response and the speed-tracking notch, against independent evidence: a time
simulation with a rotating force, python-control's evaluation of the closed loop at j*Omega,
the analytic rejection of the filter, the current-nulled rigid rotor, the exact certificate."""

from __future__ import annotations

import math

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import speed_stability
from amb_design.analysis.synchronous import (
    displacement_zone,
    notch_design,
    notch_study,
    sync_response,
    synchronous,
)
from amb_design.design import CHANNELS, RPM
from amb_design.model import closed_loop_family, family_synchronous, simulate_lti
from amb_design.model.notch import free_rotor_criticals

SEED = amb.load_design()
NOTCH = notch_design(SEED)
SAMPLED = SEED.updated({"controller.Ts": 1e-4, "controller.delay_samples": 1})
IN_F = ["force_x", "force_y"]
OUT = ["xu", "i_xu", "i_xd", "F_xu", "sensor_xu"]


def _force(design, W):
    F = design.unbalance.static * W**2
    return np.array([[F, -1j * F]])


@pytest.fixture(scope="module")
def fams():
    return {"own": closed_loop_family(SEED), "notch": closed_loop_family(NOTCH)}


@pytest.fixture(scope="module")
def study():
    """The notch in the seed's loop: certified from 0 to 6000 rpm (the top of the range is
    4000 rpm: the schedule is held above it), sensitivity and modes on 9 speeds."""
    return notch_study(SEED, speeds=np.linspace(0, 4000 * RPM, 9), w_hi=6000 * RPM)


# --------------------------------------------------------------------------------------------
# the 1X response against a time simulation and against python-control
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("which", "rpm"), [("own", 3000), ("own", 4000), ("notch", 3000)])
def test_1x_response_equals_time_simulation(fams, which, rpm):
    """A rotating force m r W^2 (cos, sin)(W t) from rest: after the transient, the outputs are
    the phasors' sinusoids. The amplitude and phase are fitted by least squares on the last
    0.2 s with a constant and a drift (the PID integrator's mode, time constant 30 s, is
    still settling)."""
    fam = fams[which]
    W = rpm * RPM
    Y = family_synchronous(fam, [W], IN_F, OUT, _force(SEED, W))[0]
    A, B, C, D = fam.select(W, IN_F, OUT)
    h = 2 * np.pi / W / 400  # 400 samples per period: FOH error ~ (2 pi/400)^2/12 = 2e-5
    t = np.arange(0.0, 2.5, h)
    F = SEED.unbalance.static * W**2
    u = F * np.stack([np.cos(W * t), np.sin(W * t)], axis=1)
    y = simulate_lti(A, B, C, D, t, u)
    k = t > t[-1] - 0.2
    tt = t[k]
    X = np.stack([np.cos(W * tt), -np.sin(W * tt), np.ones_like(tt), tt - tt[0]], axis=1)
    coef, *_ = np.linalg.lstsq(X, y[k], rcond=None)
    fit = coef[0] + 1j * coef[1]  # y = Re(Y e^{jWt})
    big = np.abs(Y) > 1e-9 * np.abs(Y).max()
    # 1e-3: the FOH hold (2e-5) and the remaining transient of the slowest notch pole
    # (e^{-9.3 * 2.3} = 5e-10 of its start) are far below; the fit's drift terms leave ~1e-5
    np.testing.assert_allclose(fit[big], Y[big], rtol=1e-3)
    if which == "notch":  # no 1X current: the fit sees only the transient's remains
        assert np.abs(fit[1:3]).max() < 1e-6 * np.abs(Y[0]) * 1e3


@pytest.mark.parametrize(
    ("design", "rpm"), [(SEED, 3000), (NOTCH, 3000), (NOTCH, 5000), (SAMPLED, 4000)]
)
def test_1x_response_equals_python_control_at_j_omega(design, rpm):
    """The batched solve against python-control's own evaluation of amb.closed_loop(d, W) at
    s = jW (z = e^{jWTs} for the sampled design), which builds the loop without the family."""
    W = rpm * RPM
    fam = closed_loop_family(design)
    Y = family_synchronous(fam, [W], IN_F, OUT, _force(design, W))[0]
    cl = amb.closed_loop(design, W)
    x = np.exp(1j * W * cl.dt) if cl.dt else 1j * W
    H = cl(x)
    ii = [cl.input_labels.index(n) for n in IN_F]
    oo = [cl.output_labels.index(n) for n in OUT]
    ref = H[np.ix_(oo, ii)] @ _force(design, W)[0]
    # 1e-9: both are direct solves of the same (balanced vs unbalanced) linear system; the
    # seed's unbalanced realization spans 1e10 in scale, costing ~1e-10 of the largest term
    scale = np.abs(ref).max()
    np.testing.assert_allclose(Y, ref, rtol=1e-9, atol=1e-9 * scale)


def test_sampled_1x_response_equals_discrete_simulation():
    """Sampled design: the response at z = e^{jWTs} against the discrete loop driven by the
    sampled force (every exogenous input of the sampled family is held)."""
    fam = closed_loop_family(SAMPLED)
    W = 3000 * RPM
    Y = family_synchronous(fam, [W], IN_F, OUT, _force(SAMPLED, W))[0]
    A, B, C, D = fam.select(W, IN_F, OUT)
    Ts = SAMPLED.controller.Ts
    t = np.arange(0.0, 2.0, Ts)
    F = SAMPLED.unbalance.static * W**2
    u = F * np.stack([np.cos(W * t), np.sin(W * t)], axis=1)
    y = simulate_lti(A, B, C, D, t, u, dt=Ts)
    k = t > t[-1] - 0.2
    tt = t[k]
    X = np.stack([np.cos(W * tt), -np.sin(W * tt), np.ones_like(tt), tt - tt[0]], axis=1)
    coef, *_ = np.linalg.lstsq(X, y[k], rcond=None)
    # 1e-6: no hold approximation here (the discrete loop is exact at the samples); the fit's
    # drift terms against the integrator's mode leave ~1e-8
    np.testing.assert_allclose(coef[0] + 1j * coef[1], Y, rtol=1e-6)


# --------------------------------------------------------------------------------------------
# the notch: analytic rejection, current-nulled rotor, poles, certificate
# --------------------------------------------------------------------------------------------
def _loop(fam, W, om, inputs, outputs):
    A, B, C, D = fam.balanced(W)
    ii, oo = fam.input_index(inputs), fam.output_index(outputs)
    X = np.linalg.solve(1j * om * np.eye(A.shape[0]) - A, B[:, ii])
    return C[oo] @ X + D[np.ix_(oo, ii)]


@pytest.mark.parametrize("delta", [0.0, 0.5, 1.0, -1.0, 3.0])
def test_notch_rejection_matches_its_analytic_depth_and_width(fams, delta):
    """Series notch, fraction 1, runout at W + delta*eps with the rotor at W = 3000 rpm.

    Analytic: the filter F_ic(s) = 2 eps (Re T s - Im T W)/(s^2 + W^2) closed around the own
    loop's M = -S gives the controller input, hence (identical channels) the currents, times
    R = (I - M F)^-1: zero at W (F infinite: the depth is complete), and to first order in
    eps/W, with T = -M(jW)^-1, R = j delta/(j delta + 1) I: |R| = 1/sqrt(2) at delta = +-1
    (the -3 dB half-width is eps)."""
    W = 3000 * RPM
    eps = NOTCH.notch.gain
    om = W + delta * eps
    ds = [f"d_sensor_{c}" for c in CHANNELS]
    cur = [f"i_{c}" for c in CHANNELS]
    i_own = _loop(fams["own"], W, om, ds, cur)
    i_n = _loop(fams["notch"], W, om, ds, cur)
    if delta == 0.0:
        # the depth: 1e-10 of the own current (rounding of a 28-state solve, cond ~1e4)
        assert np.abs(i_n).max() < 1e-10 * np.abs(i_own).max()
        return
    T = fams["notch"].notch.band_at(W).T(W)[0]
    s = 1j * om
    F = 2 * eps * (T.real * s - T.imag * W) / (s**2 + W**2)
    M = -_loop(fams["own"], W, om, ds, [f"sensor_{c}" for c in CHANNELS])
    R = np.linalg.inv(np.eye(4) - M @ F)
    # 1e-9: the structure is exact; both sides are solves of well-scaled 20/28-state systems
    np.testing.assert_allclose(i_n, R @ i_own, rtol=0, atol=1e-9 * np.abs(i_own).max())
    first_order = abs(delta) / math.hypot(delta, 1.0)
    # 12 %: first order in eps/W = 0.03, and M varies over the notch's width (|S| 0.39 -> 0.41)
    np.testing.assert_allclose(np.linalg.svd(R, compute_uv=False), first_order, rtol=0.12)


def test_partial_notch_keeps_its_fraction_of_the_controller_action():
    """fraction k: in steady state the controller input is (1 - k) times the measured signal
    at 1X, so i/sensor at W is (1 - k) times the own loop's i/sensor (the controller and
    amplifier path is the same)."""
    k = 0.6
    d = notch_design(SEED, fraction=k)
    W = 3000 * RPM
    fo, fn = closed_loop_family(SEED), closed_loop_family(d)
    f = _force(SEED, W)
    yo = family_synchronous(fo, [W], IN_F, ["i_xu", "sensor_xu"], f)[0]
    yn = family_synchronous(fn, [W], IN_F, ["i_xu", "sensor_xu"], f)[0]
    # 1e-9: an exact steady-state identity
    np.testing.assert_allclose(yn[0] / yn[1], (1 - k) * yo[0] / yo[1], rtol=1e-9)


@pytest.mark.parametrize("rpm", [1500, 3000, 4000])
def test_current_nulled_rotor_is_the_free_rotor_with_negative_stiffness(rpm):
    """With no 1X current the rigid rotor carries only Kh x: a static unbalance at the centre
    gives x = -m_u r W^2/(m W^2 + 2 Kh) (against the force: inertia and negative stiffness add,
    no resonance), a couple U_c gives the tilt U_c W^2/((Jp - Jd) W^2 - 2 Kh l^2) (forward
    whirl; gyroscopic stiffening against the negative stiffness, resonant at the free-rotor
    critical speed). Both phasors are along their source (phase 0), so the upper bearing sees
    x + l psi and the lower x - l psi."""
    W = rpm * RPM
    Uc = 2.8e-5  # kg m^2: Table 1's mass and radius at h = 20 mm (the other reading)
    d = notch_design(SEED.updated({"unbalance.couple": Uc}))
    r = sync_response(d, [W])
    m, Kh, lm = SEED.rotor.mass, SEED.bearings.Kh[0], SEED.bearings.l_mu
    F = SEED.unbalance.static * W**2
    x = -F / (m * W**2 + 2 * Kh)
    psi = Uc * W**2 / ((SEED.rotor.Jp - SEED.rotor.Jd) * W**2 - 2 * Kh * lm**2)
    # orbit radii at the bearings: translation and tilt are orthogonal circles (both forward);
    # 1e-9: exact identities of the linear model
    np.testing.assert_allclose(
        r.bearing_radial[0], [abs(x + lm * psi), abs(x - lm * psi)], rtol=1e-9
    )
    assert r.current_peak.max() < 1e-9


def test_free_rotor_critical_is_the_analytic_tilt_speed():
    """sqrt(2 Kh l^2/(Jp - Jd)) for the symmetric seed (the only one: translation and backward
    tilt have none with negative stiffness, and Jp < 2 Jd leaves no 2X one)."""
    b, r = SEED.bearings, SEED.rotor
    w = math.sqrt((b.Kh[0] * b.l_mu**2 + b.Kh[1] * b.l_md**2) / (r.Jp - r.Jd))
    np.testing.assert_allclose(free_rotor_criticals(SEED), [w], rtol=1e-9)
    assert free_rotor_criticals(SEED, 2).size == 0


def test_notch_poles_move_straight_left(fams):
    """First order: the 1X filter poles at j W - eps (4 of them, one per channel)."""
    W = 3000 * RPM
    ev = np.linalg.eigvals(fams["notch"].at(W)[0])
    near = ev[np.abs(ev - (1j * W - NOTCH.notch.gain)) < 0.5 * NOTCH.notch.gain]
    # within eps/2 of j W - eps: the first-order shift is exact as eps/W -> 0; at 0.03 the
    # coupling to the loop's modes moves them by up to 18 % (measured -9.3 ... -11.8)
    assert near.size == 4


def test_diagonal_rule_destabilizes_the_seed():
    """The per-channel textbook phase -arg S_cc ignores the channel coupling: the
    translation eigenvalue of S(jW) has 155 deg of phase at 3000 rpm, S_cc 8.6 deg."""
    d = notch_design(SEED, schedule="diagonal")
    ev = np.linalg.eigvals(closed_loop_family(d).at(3000 * RPM)[0])
    assert ev.real.max() > 1.0


def test_seed_with_notch_is_certified_stable_to_6000_rpm(study, fams):
    """The exact certificate, band by band, from standstill (notch off below its switch-on
    speed) to 6000 rpm (the schedule held above the range's 4000 rpm top)."""
    c = study.certificate
    assert c.stable and c.proved and c.bound == "exact" and c.speed_max == 6000 * RPM
    assert c.n_bands == len(fams["notch"].bands)  # (-inf, on) met from 0
    # the band edges are interval edges of the one joined certificate (exact equality: the
    # edge is copied, not computed)
    edges = c.raw.interval_edges
    assert np.any(edges == fams["notch"].bands[0][1])
    assert fams["notch"].bands[0][1] == pytest.approx(study.schedule.on_speed)


def test_notch_certificate_agrees_with_a_dense_eigenvalue_grid(study, fams):
    """Second method: the closed-loop eigenvalues on 241 speeds over 0-6000 rpm (every band
    edge and both sides of it included) are all in the open left half-plane, as the
    certificate says."""
    fam = fams["notch"]
    edges = [b[1] for b in fam.bands[:-1] if b[1] < 6000 * RPM]
    sp = np.union1d(np.linspace(0, 6000 * RPM, 241), [e * (1 + k * 1e-9) for e in edges
                                                       for k in (-1, 0, 1)])  # fmt: skip
    g = np.linalg.eigvals(fam.A_stack(sp)).real.max(axis=1)
    assert np.all(g < 0)


def test_certificate_finds_an_unstable_notch():
    """A gain twice the default destabilizes the first band (measured near 610 rpm): the
    certificate says so, exactly, where the default gain is certified."""
    d = notch_design(SEED, gain=20.0, on_rpm=610.0, schedule_rpm=[610.0, 1284.0])
    c = speed_stability(d, speed_min=0.0, speed_max=1284 * RPM)
    assert not c.stable and c.proved and c.first_unstable_speed is not None
    assert c.n_bands > 1 and c.unstable_intervals
    # second method: the eigenvalues just below and just above the first unstable speed
    # (1e-5 relative: far above the certificate's 1e-9 merge tolerance, far below the width
    # of the unstable stretch)
    fam = closed_loop_family(d)
    w = c.first_unstable_speed
    below, above = (np.linalg.eigvals(fam.at(w * f)[0]).real.max() for f in (1 - 1e-5, 1 + 1e-5))
    assert below < 0 < above
    a, b, _ = c.unstable_intervals[0]
    assert a == w and b > w * (1 + 1e-5)


# --------------------------------------------------------------------------------------------
# the seed's numbers
# --------------------------------------------------------------------------------------------
def test_seed_synchronous_current_and_runout_with_and_without_notch():
    W = 3000 * RPM
    s = synchronous(SEED, [W]).summary()
    # 1e-3: the coordinator's numbers quoted to three digits
    assert s["current_a"] == pytest.approx(0.641, rel=1e-3)
    assert s["displacement_um"] == pytest.approx(40.2, rel=1e-3)
    assert s["notch"]["current_a"] < 0.05
    assert s["notch"]["displacement_um"] == pytest.approx(232.8, rel=1e-3)
    assert (s["zone"], s["notch"]["zone"]) == ("A", "D")
    ro = SEED.updated({"rotor.unbalance_mass": 0.0, "runout.xu.amplitude_um": 10.0})
    r = synchronous(ro, [W]).summary()
    assert r["current_a"] == pytest.approx(0.0864, rel=1e-2)  # worst channel is xd
    own = sync_response(ro, [W]).current_peak[0, 0]
    assert own == pytest.approx(0.0621, rel=1e-3)
    assert r["notch"]["current_a"] < 0.01


def test_displacement_zone_boundaries():
    c = SEED.bearings.clearance
    assert [displacement_zone(f * c, SEED) for f in (0.29, 0.3, 0.45, 0.5, np.inf)] == [
        "A",
        "B",
        "C",
        "D",
        "D",
    ]


def test_notch_study_and_plots(study):
    st = study
    assert st.notch_poles.shape[0] == 9
    # the series notch lowers the seed's worst |S| slightly (measured 2.460 -> 2.360)
    assert st.sensitivity_notch["peak"] < st.sensitivity_own["peak"]
    st.plot()
    r = synchronous(SEED, np.linspace(0, 4000 * RPM, 9))
    r.plot()
    r.plot_current()
    st.certificate.plot()


# --------------------------------------------------------------------------------------------
# gates
# --------------------------------------------------------------------------------------------
def test_synchronous_gates_of_the_seed():
    """Default: the displacement gate only (0.3 of clearance), which the seed passes at
    4000 rpm (72.4 um); the opt-in current gate fails it (1.23 A of 0.5 A); with the notch the
    displacement gate fails (251 um: contact)."""
    from amb_design.gates.synchronous import synchronous_gates

    res, _ = synchronous_gates(SEED)
    assert [(g.name, g.passed) for g in res] == [("sync_displacement", True)]
    assert res[0].measured == pytest.approx(72.38 / 250, rel=1e-3)
    res, _ = synchronous_gates(SEED.updated({"gates.max_sync_current_fraction": 1.0}))
    cur = {g.name: g for g in res}["sync_current"]
    assert not cur.passed and cur.measured == pytest.approx(1.2266 / 0.5, rel=1e-3)
    assert "4000 rpm" in cur.where
    res, _ = synchronous_gates(NOTCH)
    assert not res[0].passed and res[0].measured > 1.0
    off = SEED.updated({"gates.max_sync_displacement_fraction": False})
    assert synchronous_gates(off)[0] == []


def test_maneuver_plus_synchronous_adds_the_parts():
    from amb_design.analysis.synchronous import maneuver_plus_synchronous

    r = maneuver_plus_synchronous(SEED, "A", speeds=[3000 * RPM])
    assert r["current_a"] == pytest.approx(r["sync_a"] + r["maneuver_a"], rel=1e-12)
    assert r["sync_a"] == pytest.approx(0.6406, rel=1e-3)
    assert 0.29 < r["maneuver_a"] < 0.31  # maneuver A at 3000 rpm, feedback alone


# --------------------------------------------------------------------------------------------
# tuning: the notch's switch and sliders
# --------------------------------------------------------------------------------------------
def test_tuning_values_switch_the_notch():
    from amb_design.errors import InputError
    from amb_design.tuning import tuned_design, tuning_values

    v = tuning_values(SEED)
    assert (v["notch"], v["notch_gain"], v["notch_fraction"]) == (0.0, 10.0, 1.0)
    d = tuned_design(SEED, {"notch": 1.0, "notch_gain": 5.0})
    assert d.notch.enable and d.notch.gain == 5.0
    with pytest.raises(InputError, match=r"values\.notch: expected 0 or 1"):
        tuned_design(SEED, {"notch": 0.5})


def test_tuning_update_with_the_notch():
    """The app's step with the notch switched on: every view of the tuned design has the
    filter in its loop (its states in the family), and the app's 1X table shows both loops.
    (The checkbox itself is driven in tests/test_tuning.py's app test: it is in TUNING_KEYS.)"""
    from amb_design.tuning import tuning_update
    from amb_design.tuning.app import synchronous_html

    d, r = tuning_update(SEED, {"notch": 1.0}, speeds=[0.0, 3000 * RPM], maneuver=None)
    assert d.notch.enable and "notch1x_xu_1" in closed_loop_family(d).states
    assert r.zone == "A" and bool(r.stable.all())
    html = synchronous_html(d)
    assert "1X load at 3000 rpm" in html and html.count("<tr>") == 3


def test_second_harmonic_runout_and_notch_against_python_control():
    """2X runout on xu with a 1X+2X notch: the engine's response at j 2W equals python-control's
    evaluation of amb.closed_loop at 2jW, and the 2X current is nulled."""
    d = SEED.updated(
        {
            "rotor.unbalance_mass": 0.0,
            "runout.xu.harmonics": [2],
            "runout.xu.amplitude_um": [5.0],
            "notch.harmonics": [1, 2],
        }
    )
    W = 3000 * RPM
    u = np.array([[5e-6]])
    outs = ["i_xu", "i_xd", "sensor_xu"]
    scale = None
    for design in (d, notch_design(d)):
        fam = closed_loop_family(design)
        Y = family_synchronous(fam, [W], ["d_sensor_xu"], outs, u, harmonic=2)[0]
        cl = amb.closed_loop(design, W)
        H = cl(2j * W)
        ref = H[[cl.output_labels.index(o) for o in outs], cl.input_labels.index("d_sensor_xu")]
        ref = ref * 5e-6
        scale = np.abs(ref) if scale is None else scale  # the own loop's amplitudes
        # 1e-9 of the own loop's amplitude per output: two direct solves of the same system
        np.testing.assert_allclose(Y, ref, rtol=0, atol=1e-9 * scale.max())
        assert np.all(np.abs(Y - ref) <= 1e-9 * scale)
    r = sync_response(notch_design(d), [W])
    assert r.harmonics == (1, 2) and r.current_peak.max() < 1e-12
    assert sync_response(d, [W]).current_peak[0, 0] > 1e-3
