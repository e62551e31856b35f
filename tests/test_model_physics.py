"""The closed-loop model against facts independent of its assembly.

Second methods used here: the characteristic equations of the translation and (complex) tilt
coordinates written from the transfer functions of the chain; the PD stiffness approximation;
high-speed gyroscopic asymptotes; the 90-degree rotation symmetry; speed-sign mirroring.
"""

import itertools

import numpy as np
import pytest

import amb_design as amb
from amb_design.model import counts_per_metre

RPM = amb.RPM


def _chain_poly(d):
    """C(s) = Kw/(tau s + 1) * ks*Kad * PID(s) as (num, den) polynomials (A/m)."""
    g = d.controller.channels[0]
    c = counts_per_metre(d) * d.amplifier.gain
    # PID: kP + kI/s + kD N s/(s + N) = [kP s(s+N) + kI (s+N) + kD N s^2] / [s (s+N)]
    num = np.polyadd(
        np.polyadd(g.kP * np.array([1, g.N, 0]), g.kI * np.array([0, 1, g.N])),
        g.kD * g.N * np.array([1, 0, 0]),
    )
    den = np.polymul([1, g.N, 0], [d.amplifier.time_constant, 1])
    return c * num, den


def _tf_roots(d, speed):
    """Closed-loop eigenvalues from the transfer-function characteristic equations."""
    num, den = _chain_poly(d)
    Ki, Kh = d.bearings.Ki[0], d.bearings.Kh[0]
    lm, ls = d.bearings.l_mu, d.sensors.l_su
    m, Jp, Jd = d.rotor.mass, d.rotor.Jp, d.rotor.Jd
    # translation: m s^2 - 2 Kh + 2 Ki C(s) = 0 (twice: x and y)
    tr = np.polyadd(np.polymul(np.array([m, 0, -2 * Kh]), den), 2 * Ki * num)
    # tilt, gamma = beta + i alpha: Jd s^2 + i Jp W s + 2 lm (Ki ls C(s) - Kh lm) = 0, and conj
    tl = np.polyadd(
        np.polymul(np.array([Jd, 1j * Jp * speed, -2 * Kh * lm**2]), den), 2 * lm * ls * Ki * num
    )
    r = np.concatenate([np.roots(tr), np.roots(tr), np.roots(tl), np.conj(np.roots(tl))])
    return r


@pytest.mark.filterwarnings("ignore::amb_design.errors.SpeedWarning")  # above the range on purpose
@pytest.mark.parametrize("rpm", [0.0, 1000.0, 3000.0, 6000.0, 20000.0])
def test_eigenvalues_match_transfer_function_characteristic_equations(seed, rpm):
    p = amb.closed_loop(seed, rpm * RPM).poles()
    r = _tf_roots(seed, rpm * RPM)
    assert len(p) == len(r)
    # match each eigenvalue to the nearest root
    for z in r:
        assert np.min(np.abs(p - z)) <= 1e-7 * max(1.0, abs(z))


def test_seed_is_stable_over_0_to_6000_rpm(seed):
    for rpm in np.linspace(0, 6000, 61):
        assert amb.closed_loop(seed, rpm * RPM).poles().real.max() < 0, rpm


def _osc(p):
    p = p[p.imag > 1e-3 * np.abs(p)]
    return p[np.argsort(np.abs(p))]


def _pd_frequency(d, inertia, lever):
    """Undamped frequency from the PD stiffness at the mode's own frequency (fixed point)."""
    num, den = _chain_poly(d)
    Ki, Kh = d.bearings.Ki[0], d.bearings.Kh[0]
    w = 100.0
    for _ in range(50):
        C = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        k = 2 * (Ki * C.real * lever[1] - Kh * lever[0]) * lever[0]
        w = np.sqrt(k / inertia)
    return w


def test_standstill_frequencies_follow_from_stiffness_and_inertia(seed):
    d = seed
    modes = _osc(amb.closed_loop(d, 0.0).poles())
    lm, ls = d.bearings.l_mu, d.sensors.l_su
    w_tilt = _pd_frequency(d, d.rotor.Jd, (lm, ls))
    w_tr = _pd_frequency(d, d.rotor.mass, (1.0, 1.0))
    # the two lowest pairs: tilt (beta, alpha) then translation (x, y)
    wn = np.abs(modes[[0, 2]])  # |s| is the natural frequency of a damped pair
    z = -modes[[0, 2]].real / wn
    f = wn
    assert wn[0] == pytest.approx(w_tilt, rel=0.03)
    assert wn[1] == pytest.approx(w_tr, rel=0.05)
    # crude PD with kP alone is within 15 %: the derivative filter and amplifier lag add stiffness
    kp = d.loop_gain_per_m[0]
    k_tilt = 2 * lm * (kp * ls - d.bearings.Kh[0] * lm)
    assert f[0] == pytest.approx(np.sqrt(k_tilt / d.rotor.Jd), rel=0.05)
    assert f[1] == pytest.approx(np.sqrt(2 * (kp - d.bearings.Kh[0]) / d.rotor.mass), rel=0.15)
    assert np.all(z > 0.1)


def _tilt_modes(d, speed):
    cl = amb.closed_loop(d, speed)
    w, v = np.linalg.eig(cl.A)
    ib, ia = cl.state_labels.index("beta"), cl.state_labels.index("alpha")
    ix = cl.state_labels.index("x")
    out = []
    for k in range(len(w)):
        # lightly damped oscillatory modes only: drops the integrator, filter and amplifier poles
        if w[k].imag <= 1.0 or -w[k].real > 0.5 * abs(w[k]):
            continue
        vb, va, vx = v[ib, k], v[ia, k], v[ix, k]
        if abs(vx) > 0.1 * max(abs(vb), abs(va)):
            continue  # translation mode
        if max(abs(vb), abs(va)) < 1e-12:
            continue
        out.append((w[k], va / vb))
    out.sort(key=lambda t: abs(t[0]))
    return out


@pytest.mark.filterwarnings("ignore::amb_design.errors.SpeedWarning")  # above the range on purpose
@pytest.mark.parametrize("rpm", [20000.0, 40000.0])
def test_high_speed_nutation_and_precession_asymptotes(seed, rpm):
    d, W = seed, rpm * RPM
    modes = _tilt_modes(d, W)
    prec, nut = modes[0][0], modes[-1][0]
    lm, ls = d.bearings.l_mu, d.sensors.l_su
    k_tilt = 2 * lm * (d.loop_gain_per_m[0] * ls - d.bearings.Kh[0] * lm)
    nut_asym = d.rotor.Jp * W / d.rotor.Jd
    prec_asym = k_tilt / (d.rotor.Jp * W)
    tol = 0.04 if rpm < 30000 else 0.02
    assert nut.imag == pytest.approx(nut_asym, rel=tol)
    assert prec.imag == pytest.approx(prec_asym, rel=tol)


@pytest.mark.filterwarnings("ignore::amb_design.errors.SpeedWarning")  # above the range on purpose
def test_asymptote_errors_shrink_with_speed(seed):
    errs = []
    for rpm in (6000.0, 12000.0, 24000.0, 48000.0):
        W = rpm * RPM
        nut = _tilt_modes(seed, W)[-1][0]
        errs.append(abs(nut.imag / (seed.rotor.Jp * W / seed.rotor.Jd) - 1))
    assert all(a > b for a, b in itertools.pairwise(errs))


def test_speed_sign_mirrors_whirl(seed):
    W = 3000 * RPM
    p_pos = amb.closed_loop(seed, W).poles()
    p_neg = amb.closed_loop(seed, -W).poles()
    # same spectrum: match the poles one to one (assignment, not rounding and sorting)
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(p_pos[:, None] - p_neg[None, :])
    i, j = linear_sum_assignment(cost)
    assert np.all(cost[i, j] <= 1e-8 * np.maximum(1.0, np.abs(p_pos[i])))
    # whirl sense: alpha/beta = +-i; the sign flips with the spin direction for each mode
    pos = _tilt_modes(seed, W)
    neg = _tilt_modes(seed, -W)
    for (lp, rp), (ln, rn) in zip(pos, neg, strict=True):
        assert abs(lp - ln) < 1e-6 * abs(lp)
        assert abs(abs(rp) - 1) < 1e-6 and abs(abs(rn) - 1) < 1e-6
        assert np.sign(rp.imag) == -np.sign(rn.imag)
    # nutation and precession whirl in opposite senses
    assert np.sign(pos[0][1].imag) == -np.sign(pos[-1][1].imag)


def _fr(sys, out, inp, w):
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    i, o = sys.input_labels.index(inp), sys.output_labels.index(out)
    return np.array(
        [C[o] @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, B[:, i]) + D[o, i] for x in w]
    )


@pytest.mark.parametrize("rpm", [0.0, 3000.0])
def test_xy_rotation_symmetry(seed, rpm):
    """Rotating the whole machine 90 deg about z maps (alpha, beta) -> (-beta, alpha)."""
    cl = amb.closed_loop(seed, rpm * RPM)
    w = np.array([2.0, 60.0, 700.0])
    assert np.allclose(_fr(cl, "alpha", "thetadot_y", w), -_fr(cl, "beta", "thetadot_x", w))
    assert np.allclose(_fr(cl, "beta", "thetadot_y", w), _fr(cl, "alpha", "thetadot_x", w))
    assert np.allclose(_fr(cl, "y", "force_y", w), _fr(cl, "x", "force_x", w))
    S = [_fr(cl, f"sensor_{c}", f"d_sensor_{c}", w) for c in amb.CHANNELS]
    assert np.allclose(S[0], S[2]) and np.allclose(S[1], S[3])


def test_base_rate_does_not_excite_translation_at_centre_pivot(seed):
    cl = amb.closed_loop(seed, 3000 * RPM)
    w = np.array([1.0, 30.0, 300.0])
    assert np.max(np.abs(_fr(cl, "x", "thetadot_x", w))) < 1e-15
    off = seed.updated({"base.pivot_offset": [0.0, 0.0, 0.5]})
    assert np.max(np.abs(_fr(amb.closed_loop(off, 3000 * RPM), "x", "thetaddot_y", w))) > 0


def test_steady_tilt_torque_balances_gyroscopic_torque(seed):
    """At zero frequency the bearings carry the whole gyroscopic torque Jp*Omega*thetadot."""
    W = 3000 * RPM
    cl = amb.closed_loop(seed, W)
    g = _fr(cl, "M_beta", "thetadot_x", [1e-6])[0]
    assert g.real == pytest.approx(-seed.rotor.Jp * W, rel=1e-6)


def test_eq21_variant_uses_the_papers_coefficients(seed):
    d = seed.updated({"base.model": "eq21", "base.JD": 0.1185})
    mm = amb.mechanical_model(d, 100.0)
    Jp, Jd, JD = d.rotor.Jp, d.rotor.Jd, d.base.JD
    ref = amb.mechanical_model(seed, 100.0)
    assert mm.Bw[1, mm.w_names.index("thetadot_x")] == pytest.approx((Jp + Jd * Jp / JD) * 100)
    assert np.allclose(mm.Bi[1], (1 + Jd / JD) * ref.Bi[1])
    assert mm.Bw[1, mm.w_names.index("thetaddot_y")] == 0.0


def test_asymmetric_sensor_planes_at_dc(seed):
    """With integral action the measured sensor signals go to zero at DC. A static offset d on the
    upper x sensor then puts the true upper sensor plane at -d and the lower at 0, so
    x + l_su*beta = -d and x - l_sd*beta = 0 -- a check of the sensor geometry with l_su != l_sd
    that does not use the model's transform."""
    d = seed.updated({"sensors.l_su": 0.030, "sensors.l_sd": 0.018, "bearings.l_md": 0.025})
    cl = amb.closed_loop(d, 0.0)
    ls_u, ls_d = 0.030, 0.018
    g = {o: _fr(cl, o, "d_sensor_xu", [1e-7])[0].real for o in ("x", "beta", "sensor_xu")}
    assert g["beta"] == pytest.approx(-1 / (ls_u + ls_d), rel=1e-5)
    assert g["x"] == pytest.approx(-ls_d / (ls_u + ls_d), rel=1e-5)
    assert abs(g["sensor_xu"]) < 1e-5


@pytest.mark.parametrize("T", [2.3e-6, 5e-5, 1e-3])
@pytest.mark.parametrize("order", [1, 3, 6, 10])
def test_pade_delay_equals_python_control_and_scipy(T, order):
    """The loop's Padé block is python-control's Padé approximant realized as scipy's tf2ss.

    Compared with the two libraries it stands in for (it exists so that assembling a loop
    imports neither); the same arithmetic in the same order, so the realizations agree to a
    few ulps (rtol 1e-12, with an absolute floor for the zero entries), and the frequency
    response of the approximant matches exp(-j w T) closely below 1/T.
    """
    import control as ct
    import scipy.signal as sg

    from amb_design.model.chain import pade_delay

    got = pade_delay(T, order)
    ref = sg.tf2ss(*ct.pade(T, order))
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=0.0)
    A, B, C, D = got
    w = 0.2 / T
    h = (C @ np.linalg.solve(1j * w * np.eye(order) - A, B) + D)[0, 0]
    assert abs(h - np.exp(-1j * w * T)) < 1e-2  # order >= 1 at w T = 0.2: error ~ (wT)^3/12


def test_gates_never_execute_python_control():
    """The gates hand no system to the user, so python-control (1-2 s of imports: matplotlib,
    scipy.signal) is bound lazily and never executed by a gates run."""
    code = (
        "import sys, runpy\n"
        "sys.argv = ['gates', '--design', 'seed_table1']\n"
        "try:\n"
        "    runpy.run_module('amb_design.gates', run_name='__main__')\n"
        "except SystemExit as e:\n"
        "    assert e.code == 0, e.code\n"
        "loaded = sorted(m for m in sys.modules if m.startswith(('control.', 'matplotlib.')))\n"
        "assert not loaded, loaded[:5]\n"
    )
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
