"""Lambda from flight data: recovery of the true plant's optimum, intervals, update, errors.

The reference optimum is found independently of the estimator: a bounded scalar search over
lambda whose every cost is an ``amb.simulate`` run of the TRUE plant with the package's own
compensator (its SensorModel carrying the true gyro scale), and, for the current signal, the
commanded feedforward current from python-control's ``forced_response`` of the believed
amplifier times that compensator. No regressor and no least-squares formula of the estimator.
"""

import math

import control as ct
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import amb_design as amb
from amb_design.errors import InputError
from amb_design.feedforward import (
    LambdaEstimate,
    LambdaUpdater,
    Telemetry,
    feedforward_compensator,
    identify_lambda,
    sensor_model,
    synthetic_telemetry,
    update_lambda,
)
from amb_design.feedforward.identify import _bartlett_bandwidth, _newey_west

DT = 1e-3  # s, a 1 kHz log
#: the known mismatch of the true plant (true/believed), inside the seed's mismatch box
TRUTH = {"Ki": 1.07, "Jp": 0.96, "gyro_scale": 1.01, "speed": 1.005}
#: white sensor noise: a navigation-grade gyro at 1 kHz, 2 mA on a 1 A amplifier, 0.2 um
NOISE = {"gyro": 1e-4, "current": 2e-3, "displacement": 0.2e-6}
#: the path part of the seed's mismatch box that contains TRUTH (fewer vertices: faster)
PATH_BOX = {"Ki": (0.9, 1.1), "Jp": (0.95, 1.05), "speed": (0.99, 1.01)}
CASES = [  # maneuver, axis, signal: A and B, both axes, both signals
    ("A", "x", "current"),
    ("A", "y", "displacement"),
    ("B", "x", "displacement"),
    ("B", "y", "current"),
]


def _profile(name, axis):
    """The seed's maneuver, started after 0.5 s of rest instead of 4 s (the same shape shifted
    by 3.5 s: the quiet 3.5 s would only cost simulation time)."""
    return (amb.maneuver_A if name == "A" else amb.maneuver_B)(axis, start=0.5, reverse=6.5)


#: the mismatch logs end at 8.5 s (ramp, hold and the complete reversal of both maneuvers),
#: to keep the file fast; the nominal-exactness tests fly the whole maneuver (rest to rest)
T_CUT = 8.5


def _t_end(prof, full=False):
    return prof.duration + 1.0 if full else T_CUT


@pytest.fixture(scope="module")
def design():
    return amb.load_design("seed_table1")


class _TruePlant:
    """The true plant flown by the package's own compensator, simulated with amb.simulate."""

    def __init__(self, design, truth, prof, full=False):
        truth = truth or {}
        self.d, self.prof, self.W = design, prof, design.speed.nominal
        keys = ("Jp", "Jd", "Ki", "amp_time_constant")
        self.plant = design.with_params({k: truth[k] for k in keys if k in truth})
        s0 = sensor_model(design)
        self.sens = sensor_model(design, gyro_scale=s0.gyro_scale * truth.get("gyro_scale", 1.0))
        self.W_true = self.W * truth.get("speed", 1.0)
        self.t_end = _t_end(prof, full)
        self._icmd = None

    def run(self, gains):
        K = feedforward_compensator(self.d, self.W, gains=gains, sensors=self.sens)
        return amb.simulate(
            self.plant, self.prof, speed=self.W_true, dt=DT, t_end=self.t_end, feedforward=K
        )

    def commanded_current(self):
        """Believed amplifier x compensator (lambda = 1) driven by the true rate: python-control."""
        if self._icmd is None:
            K = feedforward_compensator(self.d, self.W, lam=1.0, sensors=self.sens)
            a = self.d.amplifier
            amp = ct.ss(ct.tf([a.gain], [a.time_constant, 1.0]))
            Ka = ct.append(amp, amp, amp, amp) * K
            t = np.arange(round(self.t_end / DT) + 1) * DT
            u = np.zeros((Ka.ninputs, t.size))
            u[:2] = self.prof.rate(t).T
            self._icmd = ct.forced_response(Ka, T=t, U=u).outputs.T
        return self._icmd

    def signal(self, lam, signal):
        r = self.run({"rate": lam, "accel": lam})
        if signal == "displacement":
            return r.sensor
        # the commanded feedforward current is software: exactly lam times that at lambda = 1
        return r.current - lam * self.commanded_current()

    def optimum(self, signal):
        """lambda minimizing the RMS of ``signal``: bounded Brent search on simulations (of the
        mean square, the same minimizer, on which Brent's parabolic steps are exact)."""
        res = minimize_scalar(
            lambda lam: float(np.mean(self.signal(lam, signal) ** 2)) / self.scale(signal),
            bounds=(0.5, 1.5),
            method="bounded",
            options={"xatol": 1e-8},
        )
        return float(res.x)

    def scale(self, signal):
        return 1e-6 if signal == "current" else 1e-14  # O(1) costs for the search's tolerances


_REF: dict = {}


def _reference(design, truth, name, axis, signal, full=False):
    key = (None if truth is None else tuple(sorted(truth.items())), name, axis, signal, full)
    if key not in _REF:
        _REF[key] = _TruePlant(design, truth, _profile(name, axis), full).optimum(signal)
    return _REF[key]


def _fly(design, truth, name, axis, lam=None, noise=NOISE, seed=0, full=False, **kw):
    prof = _profile(name, axis)
    return synthetic_telemetry(
        design, truth, prof, lam, dt=DT, t_end=_t_end(prof, full), noise=noise, seed=seed, **kw
    )


# --------------------------------------------------------------------------------------------
def test_synthetic_telemetry_is_the_true_plant(design):
    """The synthetic log (own LTI composition, gyro samples through a first-order hold) equals
    amb.simulate of the true plant with the package's compensator, whose gyro sees the true rate.
    Both are exact discretizations and the gyro is a pure scale here (its output piecewise
    linear with breakpoints on the grid, so the hold is exact): agreement to 1e-9 of the peak
    (observed ~1e-12; rounding of two different realizations)."""
    tel = _fly(design, TRUTH, "B", "x", 0.8, noise=None)
    r = _TruePlant(design, TRUTH, _profile("B", "x")).run({"rate": 0.8, "accel": 0.8})
    for meas, sim in ((tel.displacement, r.sensor), (tel.current, r.current)):
        assert np.abs(meas - sim).max() <= 1e-9 * np.abs(sim).max()
    np.testing.assert_allclose(tel.gyro[:, 0], 1.01 * r.rate[:, 0], rtol=0, atol=1e-15)


@pytest.mark.parametrize(("name", "axis", "signal"), CASES)
def test_recovers_true_optimum(design, name, axis, signal):
    """Flown at lambda = 1 with noise: within 1 % of the true plant's optimum (observed ~2e-4:
    the path-error bias k*(1 - lambda*), k ~ 0.15 %, plus noise). Flown again at the estimate
    (the update), the 95 % noise interval covers the optimum."""
    ref = _reference(design, TRUTH, name, axis, signal)
    est = identify_lambda(design, _fly(design, TRUTH, name, axis, 1.0, seed=1), signal=signal)
    assert est.lam == pytest.approx(ref, rel=0.01)
    again = identify_lambda(design, _fly(design, TRUTH, name, axis, est.lam, seed=2), signal=signal)
    assert again.lam == pytest.approx(ref, rel=0.01)
    assert again.ci[0, 0] <= ref <= again.ci[0, 1]


def test_model_error_interval_covers_single_shot_bias(design):
    """Flown far from the optimum (lambda = 0), the noise interval misses the optimum (the path
    bias, 1.5e-3, is ~30 standard errors and invisible in the residual) but the interval widened
    by the bias bound over the vertices of a mismatch box that contains the truth covers it."""
    ref = _reference(design, TRUTH, "A", "x", "current")
    est = identify_lambda(design, _fly(design, TRUTH, "A", "x", 0.0, seed=3), model_error=PATH_BOX)
    assert not est.ci[0, 0] <= ref <= est.ci[0, 1]
    assert est.ci_model[0, 0] <= ref <= est.ci_model[0, 1]
    assert est.model_error["vertices"] == 8
    # the bound is not vacuous: within 5x the actual error
    assert est.bias_bound[0] < 5 * abs(est.lam - ref)


def test_interval_is_calibrated(design):
    """20 draws of the current noise on one flight (nominal plant, gyro noise, flown at 0.9):
    the standard error matches the scatter (ratio in [0.6, 1.6]: P ~ 0.6 % outside for 20
    draws) and at least 16 of 20 intervals cover the optimum (P(<= 15 | p = 0.95) ~ 0.3 %).
    The model runs are shared across the draws (same gyro log), only the fit is repeated."""
    ref = _reference(design, None, "A", "x", "current")
    tel = _fly(design, None, "A", "x", 0.9, noise={"gyro": NOISE["gyro"]}, seed=7)
    rng = np.random.default_rng(2024)
    v, se, cover = [], [], 0
    for _ in range(20):
        cur = tel.current + NOISE["current"] * rng.standard_normal(tel.current.shape)
        noisy = Telemetry(tel.t, tel.gyro, tel.speed, current=cur, lam=tel.lam)
        e = identify_lambda(design, noisy)
        v.append(e.lam)
        se.append(e.std_error[0])
        cover += bool(e.ci[0, 0] <= ref <= e.ci[0, 1])
    ratio = np.mean(se) / np.std(v, ddof=1)
    assert 0.6 <= ratio <= 1.6
    assert cover >= 16


@pytest.mark.parametrize(("rho", "tol"), [(0.0, 0.05), (0.9, 0.3)])
def test_newey_west_against_ar1_long_run_variance(rho, tol):
    """The covariance machinery alone: for an AR(1) score the long-run variance is
    T sigma^2/(1 - rho)^2. White (rho = 0): the plug-in bandwidth stays small and the estimate
    is within 5 % (its sampling error ~1 %); rho = 0.9: Bartlett's downward bias and sampling
    error (observed 0.93 +- 0.09 over 50 draws) within 30 %. Ordinary least squares would report
    1/(1 - rho)^2 = 100 times too little variance for rho = 0.9."""
    rng = np.random.default_rng(11)
    n = 20000
    w = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = w[0] / math.sqrt(1 - rho**2)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + w[i]
    L = _bartlett_bandwidth(x[:, None])
    S = _newey_west(x[:, None], L)[0, 0]
    assert S / (n / (1 - rho) ** 2) == pytest.approx(1.0, abs=tol)
    assert (L <= 5) if rho == 0.0 else (L > 50)


@pytest.mark.parametrize(("lam0", "case"), [(0.0, CASES[0]), (1.0, CASES[2])])
def test_update_converges_in_three_maneuvers(design, lam0, case):
    """Each maneuver is flown with the updater's lambda (new noise each time); within 1 % of
    the optimum after 3 maneuvers (observed: after the first, ~1.5e-3 from lambda = 0)."""
    name, axis, signal = case
    ref = _reference(design, TRUTH, name, axis, signal)
    u = LambdaUpdater(design, lam=lam0, signal=signal)
    tels = []
    for k in range(3):
        tels.append(_fly(design, TRUTH, name, axis, u.lam, seed=10 + k))
        u.update(tels[-1])
    assert u.lam == pytest.approx(ref, rel=0.01)
    assert u.history.flown[0, 0] == pytest.approx(lam0, abs=1e-15)
    if lam0 == 0.0:  # the same logs replayed through update_lambda give the same history
        h = update_lambda(design, tels, signal=signal)
        np.testing.assert_allclose(h.recommended, u.history.recommended, rtol=1e-12)
        h2 = update_lambda(design, u.history.estimates)  # the estimates themselves
        np.testing.assert_allclose(h2.recommended, h.recommended, rtol=0)


@pytest.mark.parametrize("name", ["A", "B"])
def test_nominal_noise_free_is_exact(design, name):
    """Nominal plant, no noise: the model is exact, so the estimate does not depend on the
    lambda flown (to 1e-9, rounding of superposed simulations) and equals the nominal optimum
    found by the search (to 1e-6, the search's tolerance and the flatness of the cost).

    The optimum is 1 within 1e-6 (observed 3e-8 for A): the compensator's lags (2 kHz
    amplifier inverse, 50 Hz filtered derivative) make its torque M(t - tau) ~ M - tau dM/dt,
    and the loop's response to dM/dt is the derivative of its response to M, orthogonal to it
    over a log that starts and ends at rest (the integral of y y' is [y^2/2] = 0): the first
    order vanishes. A log cut mid-ramp breaks it (next test)."""
    ref = _reference(design, None, name, "x", "displacement", full=True)
    est = {
        lam: identify_lambda(
            design, _fly(design, None, name, "x", lam, noise=None, full=True), signal="displacement"
        ).lam
        for lam in (0.0, 1.0)
    }
    assert est[0.0] == pytest.approx(est[1.0], rel=1e-9, abs=0)
    assert est[1.0] == pytest.approx(ref, abs=1e-6)
    assert abs(est[1.0] - 1.0) < 1e-6


def test_nominal_optimum_off_one_when_the_log_ends_mid_ramp(design):
    """The same estimator on maneuver A cut at 1.1 s (0.6 s into the ramp, rate 0.06 rad/s):
    the lag error no longer averages out; lambda* - 1 grows by orders (observed 2e-4)."""
    tel = synthetic_telemetry(design, None, _profile("A", "x"), 1.0, dt=DT, t_end=1.1)
    assert abs(identify_lambda(design, tel).lam - 1.0) > 1e-5


def test_fixed_point_bias_is_second_order(design):
    """Noise-free, with the mismatch: the estimate is exactly affine in the lambda flown,
    lam^(l) = lam^(0) + k l (linearity), with k the relative error of the model's
    feedforward path (observed 0.15 %); the update's fixed point lam^(0)/(1 - k) misses the
    optimum by the second-order term only: < 1 % of the single-shot error from lambda = 0."""
    ref = _reference(design, TRUTH, "A", "x", "current")
    e = {
        lam: identify_lambda(design, _fly(design, TRUTH, "A", "x", lam, noise=None)).lam
        for lam in (0.0, 1.0, 0.5)
    }
    k = e[1.0] - e[0.0]
    assert e[0.5] == pytest.approx(e[0.0] + 0.5 * k, rel=1e-9)
    assert 0 < abs(k) < 0.01
    fixed_point = e[0.0] / (1.0 - k)
    assert abs(fixed_point - ref) < 0.01 * abs(e[0.0] - ref)


def test_two_channel_basis(design):
    """basis ("rate", "accel") against the true plant's optimum over both gains, from a quadratic
    fitted to 6 amb.simulate runs (the RMS^2 is exactly quadratic in the gains; a 7th run checks
    it to 1e-9). Noise-free, the update from (1, 1) brings both within 1 % in 3 maneuvers (the
    weakly excited acceleration channel, ~1/600 of the torque, keeps a ~0.5 % fixed-point
    bias: the second-order term, amplified by the regression's condition ~1e3)."""
    tp = _TruePlant(design, TRUTH, _profile("A", "x"))
    pts = [(0.8, 0.8), (1.0, 0.8), (0.8, 1.0), (1.0, 1.0), (0.9, 1.2), (1.2, 0.9), (0.95, 0.7)]
    J = [float(np.mean(tp.run({"rate": a, "accel": b}).sensor ** 2)) for a, b in pts]
    M = np.array([[1, a, b, a * a, a * b, b * b] for a, b in pts])
    c = np.linalg.solve(M[:6], J[:6])
    assert M[6] @ c == pytest.approx(J[6], rel=1e-9)
    H = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
    ref = np.linalg.solve(H, -c[1:3])
    u = LambdaUpdater(
        design, gains={"rate": 1.0, "accel": 1.0}, basis=("rate", "accel"), signal="displacement"
    )
    for _ in range(3):
        u.update(_fly(design, TRUTH, "A", "x", gains=u.gains, noise=None))
    np.testing.assert_allclose(u.value, ref, rtol=0.01)
    assert u.history.estimates[-1].cond > 10  # the channels are far from orthogonal


def test_gains_outside_the_basis_span(design):
    """Flown with gains not proportional to the seed's (rate 0.9, accel 0.3): the applied
    response is simulated separately; on the nominal noise-free plant the lambda estimate equals
    the one flown at lambda = 1 (exact superposition, to 1e-9)."""
    a = identify_lambda(design, _fly(design, None, "B", "y", noise=None, lam=1.0))
    b = identify_lambda(
        design, _fly(design, None, "B", "y", gains={"rate": 0.9, "accel": 0.3}, noise=None)
    )
    assert b.applied == {"rate": 0.9, "accel": 0.3}
    assert b.lam == pytest.approx(a.lam, rel=1e-9)


def test_offsets(design):
    """Constant sensor offsets (5 um) bias the plain fit; with offsets=True the estimate is the
    clean one to 1e-4 (observed 2.7e-5: the offset columns also take the mean of the
    uncancellable residual of the mismatched plant, which shifts the fit slightly)."""
    tel = _fly(design, TRUTH, "A", "y", 1.0, noise=None)
    off = Telemetry(
        tel.t,
        tel.gyro,
        tel.speed,
        displacement=tel.displacement + np.array([5e-6, -3e-6, 2e-6, 4e-6]),
        lam=tel.lam,
    )
    clean = identify_lambda(design, tel, signal="displacement").lam
    fitted = identify_lambda(design, off, signal="displacement", offsets=True).lam
    plain = identify_lambda(design, off, signal="displacement").lam
    assert fitted == pytest.approx(clean, rel=1e-4)
    assert abs(plain - clean) > 10 * abs(fitted - clean)


def test_channels_window_repr_plot(design):
    tel = _fly(design, TRUTH, "A", "x", 1.0, seed=5)
    est = identify_lambda(design, tel, channels=("xu", "xd"), window=(1.0, 7.0))
    assert isinstance(est, LambdaEstimate)
    assert est.channels == ("xu", "xd") and est.measured.shape[1] == 2
    assert est.t[0] >= 1.0 and est.t[-1] <= 7.0
    np.testing.assert_allclose(est.measured - est.predicted, est.residual, atol=1e-15)
    assert set(est.gains) == {"rate", "accel"} and est.gains["rate"] == pytest.approx(est.lam)
    assert "lambda =" in repr(est) and "Telemetry(" in repr(tel)
    s = est.summary()
    assert s["signal"] == "current" and s["ci"][0][0] < s["value"][0] < s["ci"][0][1]
    fig = est.plot()
    assert len(fig.axes) == 2
    u = LambdaUpdater(design, lam=1.0)
    u.update(tel)
    assert len(u.history.plot().axes) == 1 and "LambdaHistory" in repr(u.history)


# --------------------------------------------------------------------------------------------
# typed errors
# --------------------------------------------------------------------------------------------
_N = 50
_T = np.arange(_N) * 1e-3


def _tel(**kw):
    base = dict(t=_T, gyro=np.zeros((_N, 2)), speed=314.0, current=np.zeros((_N, 4)), lam=1.0)
    base.update(kw)
    return Telemetry(**base)


@pytest.mark.parametrize(
    ("kw", "field", "match"),
    [
        ({"gyro": np.zeros((_N - 1, 2))}, "telemetry.gyro", "expected 50 samples"),
        ({"gyro": np.zeros((_N, 3))}, "telemetry.gyro", r"shape \(N, 2\)"),
        ({"current": np.zeros((_N, 4, 1))}, "telemetry.current", "shape"),
        ({"t": _T[::-1]}, "telemetry.t", "increase strictly"),
        ({"t": _T**1.5}, "telemetry.t", "uniform sampling"),
        ({"gyro": np.full((_N, 2), np.nan)}, "telemetry.gyro", "non-finite"),
        ({"gyro": np.full((_N, 2), 10.0)}, "telemetry.gyro", "deg/s"),
        ({"current": np.full((_N, 4), 300.0)}, "telemetry.current", "mA"),
        ({"current": None, "displacement": np.full((_N, 4), 20.0)}, "telemetry.displacement", "um"),
        ({"current": None}, "telemetry.current", "at least one"),
        ({"speed": -1.0}, "telemetry.speed", "> 0"),
        ({"gains": {"rate": 1.0}}, "telemetry.lam", "exactly one"),
        ({"lam": None, "gains": {"yaw": 1.0}}, "telemetry.gains", "unknown channel"),
        ({"lam": math.inf}, "telemetry.lam", "finite"),
        ({"displacement_at": "rotor"}, "telemetry.displacement_at", "sensor"),
    ],
)
def test_bad_telemetry(kw, field, match):
    with pytest.raises(InputError, match=match) as exc:
        _tel(**kw)
    assert exc.value.field == field


@pytest.mark.parametrize(
    ("tel_kw", "kw", "field", "match"),
    [
        ({}, {"signal": "displacement"}, "signal", "no displacement"),
        ({}, {"signal": "tilt"}, "signal", "expected one of"),
        ({}, {"basis": "gamma"}, "basis", "lambda"),
        ({}, {"basis": ("rate", "yaw")}, "basis", "unknown channel"),
        ({}, {"channels": ("xu", "zz")}, "channels", "distinct names"),
        ({}, {"window": (5.0, 1.0)}, "window", "start < end"),
        ({}, {"confidence": 1.5}, "confidence", r"\(0, 1\)"),
        ({}, {"model_error": {"gyro_scale": (0.9, 1.1)}}, "model_error", "no path parameter"),
        ({"speed": 3000.0}, {}, "telemetry.speed", "rpm"),
        ({"gyro": np.full((_N, 2), 0.1)}, {}, "telemetry.gyro", "at rest"),
    ],
)
def test_bad_identify_input(design, tel_kw, kw, field, match):
    with pytest.raises(InputError, match=match) as exc:
        identify_lambda(design, _tel(**tel_kw), **kw)
    assert exc.value.field == field


def test_sampled_design_rejected(design):
    d = design.updated({"controller.Ts": 1e-4})
    with pytest.raises(InputError) as exc:
        identify_lambda(d, _tel())
    assert exc.value.field == "controller.Ts"
