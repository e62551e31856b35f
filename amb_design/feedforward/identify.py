"""The feedforward gains from flight data: least squares on the exact model, updated per maneuver.

The seed ends with "the optimal compensation factor lambda can be identified through iterative
tuning". This module does it from a logged maneuver (:class:`Telemetry`): the gyro rates the
compensator read, the rotor speed, the coil control currents and/or the displacements, and the
gains that were flown.

Derivation
----------
Everything is linear and time invariant. Let ``w`` be the true base motion and ``m`` the logged
gyro samples, which are the samples the compensator read (the same bus). The flight software
forms the amplifier commands ``d = sum_k g_k D_k[m]``; ``D_k`` (filtered derivative, amplifier
inverse, torque distribution, believed Jp, Jd, Ki and the logged speed) is software and known
exactly. A measured signal ``z`` of the true plant is::

    z = P_w[w] + sum_k g_app,k P_u[D_k m] + v,

``P_w`` the true map from base motion, ``P_u`` the true map from the amplifier commands, ``v``
sensor noise. The gains that would have cancelled the base motion best on *this* maneuver are::

    g* = argmin_g || P_w[w] + sum_k g_k P_u[D_k m] ||^2        (true plant, no noise).

The model's regressors ``r_k = P^_u[D_k m]`` are exact linear simulations of the *believed*
closed loop driven by the logged gyro through channel ``k``. Subtracting the model's prediction
of what the flown gains did leaves an estimate of the disturbance response,
``z0 = z - sum_k g_app,k r_k``, and::

    g^ = argmin_g || z0 + R g ||^2 = g_app - (R'R)^-1 R' z.

*Unbiased when the feedforward path is right.* If ``P^_u = P_u``, ``z0 = P_w[w] + v`` exactly,
whatever the errors of the gyro (scale, delay), of Jp, Jd and of the speed estimate: those
shape ``P_w[w]`` only, and ``g*`` absorbs them. ``v`` is independent of ``R`` (which depends on
the gyro log only), so ``E g^ = g*``. Gyro noise is in ``m`` and drives the flown feedforward
and the regressors alike, so there is no errors-in-variables bias: the fit targets the optimum
of the flight as flown, noise injection included, which asks less gain of a noisy channel. For
lambda this moves the estimate by ~1e-5 (1e-4 rad/s of gyro noise at 1 kHz, seed, maneuver A);
for the acceleration channel alone (``basis=("rate", "accel")``) the filtered derivative of that
noise is comparable with the maneuver's acceleration, and its gain comes out ~10 % lower than
the noise-free optimum.

*Which signal.* The objective must vanish when the disturbance is cancelled.
``signal="displacement"``: the sensor (or bearing) displacements, as measured.
``signal="current"``: the *feedback* part of the coil current, ``i - G^_w[d]``, the measured
control current minus the current the believed amplifier ``Kw/(tau_w s + 1)`` makes of the
known feedforward command. The total coil current is not a valid objective: with perfect
cancellation it equals the feedforward current, so minimizing it would trade tilt for current.
With the believed amplifier right, ``i - G^_w[d]`` is exactly the current the levitation
controller commands, which is zero when the rotor stays centred.

*Dynamic mismatch* (``P_u = P^_u + Delta``: Ki, tau_w, Jp, Jd or the speed of the true plant
differ from the model's, so the true regressors are ``R + E``). With ``e* = P_w[w] + (R + E) g*``
the uncancellable residual (orthogonal to ``R + E``)::

    g^ - g* = -(R'R)^-1 R'E (g_app - g*)  +  (R'R)^-1 E'e*  +  noise.

The first term is first order in the mismatch but proportional to the distance flown from the
optimum: flying the estimate again contracts it by the factor ``(R'R)^-1 R'E`` per maneuver (the
relative error of the model's feedforward path: 0.15 % for lambda on the seed with Ki x1.07,
Jp x0.96 and a 0.5 % speed error, since the closed-loop stiffness scales with Ki too; for the
weakly excited acceleration channel of the two-gain basis, ~15 % with a 0.4 coupling from the
rate gain's error). The second is second order (mismatch times the
uncancellable residual) and is what remains at the fixed point of the update::

    g_fp - g* = (R'(R + E))^-1 E'e*.

A single maneuver cannot see the first term: a path gain error moves the fit and the residual
alike, so no residual-based interval covers it; :class:`LambdaUpdater` removes it by flying the
estimate. The confidence interval ``ci`` states noise (and residual colour) only; with
``model_error`` a box of true/believed factors bounds the first-order bias at the box's
vertices (``bias_bound``, ``ci_model``).

*Nominal optimum.* With the model exact the estimate is the same whatever was flown, and for the
seed it is 1 within ~3e-8 over a rest-to-rest maneuver, though the compensator lags (2 kHz
amplifier inverse, 50 Hz filtered derivative): its torque is ``M(t - tau) ~ M - tau dM/dt``, the
loop's response to ``dM/dt`` is the derivative of its response ``y`` to ``M``, and
``integral y y' = [y^2/2]`` vanishes when the log starts and ends at rest. A log cut while the
rate is changing breaks it (2e-4 when cut 0.6 s into maneuver A's first ramp).

*Confidence interval.* Sensor noise is white, but the residual also holds the deterministic
uncancelled response, which is coloured. The covariance is Newey-West (Bartlett kernel) on the
per-sample score ``s_t = sum_c x_tc e_tc`` (channels summed at each time, so the correlation
between channels, e.g. the opposite displacements at the two bearings of a tilt, is counted),
with Andrews' AR(1) plug-in bandwidth (capped at a quarter of the record). With white noise the
score is uncorrelated, the bandwidth is near zero and the interval is the ordinary least-squares
one; a coloured residual widens it. The deterministic misfit in the residual is counted as noise
(conservative). Chosen over an effective-sample-size correction of the
residual because the variance of ``sum x e`` depends on the correlation of the *product*, which
the score carries and the residual alone does not.

Scope: continuous controllers, prescribed or eq21 base (as the compensator); the compensator's
acceleration is the filtered derivative of the gyro (``accel_source="filtered"``); between
samples the compensator sees the linear interpolation of the gyro samples (first-order hold).
The log must start with the rotor at rest (the regressors start from zero state).
"""

from __future__ import annotations

import hashlib
import itertools
import math
import reprlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._repr import round_sig
from ..design import CHANNELS, RPM, Design
from ..errors import InputError, SolverFailure
from ..model.speedcheck import speed_checked
from .compensator import BASIS, feedforward_closed_loop, feedforward_compensator, sensor_model
from .mismatch import DEFAULT_MISMATCH, MismatchSet

__all__ = [
    "LambdaEstimate",
    "LambdaHistory",
    "LambdaUpdater",
    "Telemetry",
    "identify_lambda",
    "synthetic_telemetry",
    "update_lambda",
]

SIGNALS = ("current", "displacement")
_AT = ("sensor", "bearing")
_TIME_TOL = 1e-3  # relative deviation of a time step from the mean step accepted as uniform
# plausibility bounds for the units check (values beyond are almost surely in other units)
_MAX_RATE = 2 * math.pi  # rad/s: a spacecraft turning at 1 rev/s; deg/s logs exceed it
_MAX_CURRENT = 100.0  # A
_MAX_DISPLACEMENT = 0.01  # m; a log in um exceeds it
_NOISE_KEYS = ("gyro", "current", "displacement")
_SCENARIO_KEYS = ("Jp", "Jd", "Ki", "amp_time_constant", "gyro_scale", "gyro_delay", "speed")
#: the mismatch parameters that change the feedforward path P_u (the gyro ones do not: the
#: regressors are driven by the logged gyro)
PATH_PARAMETERS = ("Jp", "Jd", "Ki", "amp_time_constant", "speed")


# --------------------------------------------------------------------------------------------
# Telemetry
# --------------------------------------------------------------------------------------------
def _array(name, v, shape_tail, n=None):
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"telemetry.{name}", f"expected numbers; got {reprlib.repr(v)}") from exc
    if shape_tail and a.ndim == 1 and shape_tail == (1,):
        a = a[:, None]
    want = len(shape_tail) + 1
    if a.ndim != want or (shape_tail and a.shape[1:] != shape_tail):
        exp = "(N,)" if not shape_tail else f"(N, {', '.join(map(str, shape_tail))})"
        raise InputError(f"telemetry.{name}", f"expected shape {exp}; got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(
            f"telemetry.{name}", f"expected {n} samples (one per time); got {a.shape[0]}"
        )
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        raise InputError(
            f"telemetry.{name}", f"non-finite value {a[tuple(bad[0])]} at sample {bad[0][0]}"
        )
    a.setflags(write=False)
    return a


@dataclass(frozen=True, repr=False)
class Telemetry:
    """A logged maneuver (SI units), validated on construction.

    Attributes
    ----------
    t : (N,) ndarray
        Sample times (s), strictly increasing and uniform (to 0.1 % of the step).
    gyro : (N, 2) ndarray
        Base body rates about x and y as the gyro delivered them to the compensator (rad/s).
    speed : (N,) ndarray
        Rotor speed estimate the compensator used (rad/s); a scalar is broadcast.
    current : (N, 4) ndarray or None
        Control currents i_xu, i_xd, i_yu, i_yd (A), without the bias.
    displacement : (N, 4) ndarray or None
        Displacements xu, xd, yu, yd (m), at the sensor or bearing planes (``displacement_at``).
    lam : float or None
        The compensation factor flown (scales the design's ``rate_gain`` and ``accel_gain``).
    gains : mapping or None
        Or the gain per channel flown (names from :data:`~amb_design.feedforward.BASIS`).
        Exactly one of ``lam`` and ``gains``.
    displacement_at : {"sensor", "bearing"}
    name : str

    Raises
    ------
    InputError
        Naming the field, the value and what was expected: lengths, monotone and uniform time,
        finite values, units (rates above 2 pi rad/s, currents above 100 A, displacements above
        1 cm, speeds <= 0 are refused), no measured signal, both or neither of lam and gains.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(5) * 1e-3
    >>> tel = Telemetry(t, np.zeros((5, 2)), 314.0, current=np.zeros((5, 4)), lam=1.0)
    >>> tel.dt, tel.signals
    (0.001, ('current',))
    >>> try:
    ...     Telemetry(t[::-1], np.zeros((5, 2)), 314.0, current=np.zeros((5, 4)), lam=1.0)
    ... except InputError as err:
    ...     print(err)
    telemetry.t: must increase strictly; t[1] = 0.003 s <= t[0] = 0.004 s
    """

    t: np.ndarray
    gyro: np.ndarray
    speed: np.ndarray
    current: np.ndarray | None = None
    displacement: np.ndarray | None = None
    lam: float | None = None
    gains: Mapping[str, float] | None = None
    displacement_at: str = "sensor"
    name: str = ""

    def __post_init__(self):
        t = _array("t", self.t, ())
        if t.size < 3:
            raise InputError("telemetry.t", f"expected at least 3 samples; got {t.size}")
        dtv = np.diff(t)
        if np.any(dtv <= 0):
            k = int(np.flatnonzero(dtv <= 0)[0]) + 1
            raise InputError(
                "telemetry.t",
                f"must increase strictly; t[{k}] = {t[k]:g} s <= t[{k - 1}] = {t[k - 1]:g} s",
            )
        h = (t[-1] - t[0]) / (t.size - 1)
        dev = np.abs(dtv - h)
        if dev.max() > _TIME_TOL * h:
            k = int(np.argmax(dev))
            raise InputError(
                "telemetry.t",
                f"expected uniform sampling (each step within {_TIME_TOL:.1%} of the mean "
                f"{h:g} s); step {k} is {dtv[k]:g} s: resample the log first",
            )
        n = t.size
        gyro = _array("gyro", self.gyro, (2,), n)
        pk = float(np.abs(gyro).max())
        if pk > _MAX_RATE:
            raise InputError(
                "telemetry.gyro",
                f"peak |rate| {pk:g} exceeds {_MAX_RATE:.4g} rad/s: expected rad/s (deg/s?)",
            )
        sp = self.speed
        sp = _array("speed", np.full(n, sp, dtype=object) if np.ndim(sp) == 0 else sp, (), n)
        if np.any(sp <= 0):
            raise InputError(
                "telemetry.speed", f"expected a rotor speed > 0 rad/s; got {float(sp.min()):g}"
            )
        cur = None if self.current is None else _array("current", self.current, (4,), n)
        dis = (
            None
            if self.displacement is None
            else _array("displacement", self.displacement, (4,), n)
        )
        if cur is None and dis is None:
            raise InputError(
                "telemetry.current", "expected at least one of current (A) or displacement (m)"
            )
        if cur is not None and np.abs(cur).max() > _MAX_CURRENT:
            raise InputError(
                "telemetry.current",
                f"peak |i| {np.abs(cur).max():g} exceeds {_MAX_CURRENT:g}: expected A (mA?)",
            )
        if dis is not None and np.abs(dis).max() > _MAX_DISPLACEMENT:
            raise InputError(
                "telemetry.displacement",
                f"peak |x| {np.abs(dis).max():g} exceeds {_MAX_DISPLACEMENT:g}: expected m (um?)",
            )
        if (self.lam is None) == (self.gains is None):
            raise InputError(
                "telemetry.lam", "expected exactly one of lam or gains (what was flown)"
            )
        lam = None
        gains = None
        if self.lam is not None:
            lam = _finite_number("telemetry.lam", self.lam)
        else:
            if not isinstance(self.gains, Mapping) or not self.gains:
                raise InputError(
                    "telemetry.gains", f"expected a mapping channel -> gain; got {self.gains!r}"
                )
            bad = [k for k in self.gains if k not in BASIS]
            if bad:
                raise InputError(
                    "telemetry.gains",
                    f"unknown channel {bad[0]!r}; expected names from {list(BASIS)}",
                )
            gains = {k: _finite_number(f"telemetry.gains.{k}", v) for k, v in self.gains.items()}
        if self.displacement_at not in _AT:
            raise InputError(
                "telemetry.displacement_at",
                f"expected one of {list(_AT)}; got {self.displacement_at!r}",
            )
        for k, v in (("t", t), ("gyro", gyro), ("speed", sp), ("current", cur)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "displacement", dis)
        object.__setattr__(self, "lam", lam)
        object.__setattr__(self, "gains", gains)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def dt(self) -> float:
        """Mean sampling step (s)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def signals(self) -> tuple[str, ...]:
        """The measured signals present."""
        return tuple(
            s
            for s, v in (("current", self.current), ("displacement", self.displacement))
            if v is not None
        )

    def applied_gains(self, design: Design) -> dict[str, float]:
        """The gain per channel that was flown (``lam`` times the design's channel gains)."""
        if self.gains is not None:
            return dict(self.gains)
        return _lambda_gains(design, self.lam)

    def __repr__(self) -> str:
        fl = f"lam={self.lam:g}" if self.lam is not None else f"gains={self.gains}"
        return (
            f"Telemetry({self.name + ', ' if self.name else ''}{self.n} samples, "
            f"dt={self.dt:g} s, t={self.t[0]:g}..{self.t[-1]:g} s, "
            f"speed={float(np.mean(self.speed)) / RPM:.1f} rpm, signals={list(self.signals)}, "
            f"{fl})"
        )


def _check_identifiable(design: Design) -> None:
    """The identification's model: a continuous loop and a prescribed or eq21 base."""
    if design.base.model == "coupled":
        raise InputError(
            "base.model",
            "identification needs a prescribed base motion ('prescribed' or 'eq21'); got 'coupled'",
        )
    if design.controller.sampled:
        raise InputError(
            "controller.Ts",
            f"identification is implemented for continuous-time designs (Ts = 0); got "
            f"Ts = {design.controller.Ts} s",
        )


def _finite_number(fld, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise InputError(fld, f"expected a finite number; got {v!r}")
    if not math.isfinite(float(v)):
        raise InputError(fld, f"expected a finite number; got {v!r}")
    return float(v)


def _lambda_gains(design: Design, lam: float) -> dict[str, float]:
    f = design.feedforward
    return {"rate": lam * f.rate_gain, "accel": lam * f.accel_gain}


# --------------------------------------------------------------------------------------------
# Model pieces (public API of the package only)
# --------------------------------------------------------------------------------------------
def _measured_sensors(design: Design):
    """The compensator's chain from the *logged* gyro: no gyro error, lag, delay or bias (they
    are in the samples), the logged speed as is; filtered derivative for the acceleration."""
    return sensor_model(
        design,
        "filtered",
        gyro_scale=1.0,
        gyro_bias=0.0,
        gyro_bandwidth=math.inf,
        gyro_delay=0.0,
        speed_error=0.0,
    )


def _gyro_compensator(design: Design, speed: float, gains: Mapping[str, float]):
    """Compensator driven by the logged gyro: inputs ``gyro_x, gyro_y`` (rad/s), outputs
    ``d_amp_*`` (counts)."""
    import control as ct

    basis = tuple(k for k in BASIS if k in gains)
    K = feedforward_compensator(
        design, speed, gains=dict(gains), basis=basis, sensors=_measured_sensors(design)
    )
    B, D = np.asarray(K.B), np.asarray(K.D)
    ins = list(K.input_labels)
    cols = [ins.index("thetadot_x"), ins.index("thetadot_y")]
    acc = [ins.index("thetaddot_x"), ins.index("thetaddot_y")]
    if np.any(B[:, acc]) or np.any(D[:, acc]):  # pragma: no cover - guarded by the sensor model
        raise RuntimeError("compensator uses the ideal acceleration: cannot drive it from a log")
    return ct.ss(
        np.asarray(K.A),
        B[:, cols],
        np.asarray(K.C),
        D[:, cols],
        inputs=["gyro_x", "gyro_y"],
        outputs=list(K.output_labels),
        states=list(K.state_labels),
        name="feedforward_from_gyro",
    )


def _signal_rows(signal: str, at: str) -> list[str]:
    if signal == "current":
        return [f"i_{c}" for c in CHANNELS]
    return [f"sensor_{c}" if at == "sensor" else c for c in CHANNELS]


def _amplifier_model(design: Design):
    """Believed amplifier per channel: (a, b) of x' = a x + b u, i = x."""
    tau = design.amplifier.time_constant
    return -1.0 / tau, design.amplifier.gain / tau


def _loop_matrices(design, plant, speed, K, rows, inputs, feedback_current):
    """(A, B, C, D) of [compensator K -> plant's closed loop] from ``inputs`` to ``rows``; with
    ``feedback_current`` the rows ``i_*`` become ``i_* - G^_w[ff_*]`` (believed amplifier)."""
    S = feedforward_closed_loop(design, speed, K, true_design=plant)
    A, B, C, D = (np.asarray(m, float) for m in (S.A, S.B, S.C, S.D))
    ins, outs = list(S.input_labels), list(S.output_labels)
    cols = [ins.index(n) for n in inputs]
    B, D = B[:, cols], D[:, cols]
    Cr, Dr = C[[outs.index(r) for r in rows]], D[[outs.index(r) for r in rows]]
    if not feedback_current:
        return A, B, Cr, Dr
    a, b = _amplifier_model(design)
    ff = [outs.index(f"ff_{c}") for c in CHANNELS]
    n = A.shape[0]
    A2 = np.block([[A, np.zeros((n, 4))], [b * C[ff], a * np.eye(4)]])
    B2 = np.vstack([B, b * D[ff]])
    C2 = np.hstack([Cr, -np.eye(4)])
    return A2, B2, C2, Dr


# Model runs on one log are memoized: refitting the same log (other channels, windows, bases,
# signals, noise draws on the measured signal) reuses them. Keyed by the design and plant objects
# (kept alive in the entry, so their ids stay unique), speeds, gains and a digest of t and gyro.
_MEMO: dict = {}
_MEMO_SIZE = 32


def _memo(fn):
    def wrapper(design, speed, gains, t, gyro, *args):
        h = hashlib.blake2b(np.ascontiguousarray(t).tobytes(), digest_size=16)
        h.update(np.ascontiguousarray(gyro).tobytes())
        objs = (design, *(a for a in args if isinstance(a, Design)))
        key = (
            fn.__name__,
            tuple(id(o) for o in objs),
            float(speed),
            tuple(sorted(gains.items())),
            h.hexdigest(),
            tuple(a if not isinstance(a, Design) else None for a in args),
        )
        hit = _MEMO.get(key)
        if hit is not None:
            return hit[1]
        out = fn(design, speed, gains, t, gyro, *args)
        out.setflags(write=False)
        if len(_MEMO) >= _MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = (objs, out)
        return out

    wrapper.__name__ = fn.__name__
    wrapper.__doc__ = fn.__doc__
    return wrapper


@_memo
def _commanded_current(design, speed, gains, t, gyro):
    """(N, 4) current the believed amplifier makes of the flown feedforward command (A)."""
    from ..maneuver import simulate_lti

    K = _gyro_compensator(design, speed, gains)
    a, b = _amplifier_model(design)
    A, B, C, D = (np.asarray(m, float) for m in (K.A, K.B, K.C, K.D))
    n = A.shape[0]
    A2 = np.block([[A, np.zeros((n, 4))], [b * C, a * np.eye(4)]])
    B2 = np.vstack([B, b * D])
    C2 = np.hstack([np.zeros((4, n)), np.eye(4)])
    return simulate_lti(A2, B2, C2, np.zeros((4, 2)), t - t[0], gyro, method="foh")


@_memo
def _regressor(design, speed, gains, t, gyro, signal, at, plant=None, plant_speed=None):
    """(N, 4) model response of ``signal`` to the feedforward ``gains`` driven by the log; the
    compensator is the believed one at ``speed``, the plant ``plant`` (default: the design) at
    ``plant_speed`` (default: ``speed``)."""
    from ..maneuver import simulate_lti

    K = _gyro_compensator(design, speed, gains)
    A, B, C, D = _loop_matrices(
        design,
        design if plant is None else plant,
        speed if plant_speed is None else plant_speed,
        K,
        _signal_rows(signal, at),
        ["gyro_x", "gyro_y"],
        signal == "current",
    )
    return simulate_lti(A, B, C, D, t - t[0], gyro, method="foh")


# --------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class LambdaEstimate:
    """Feedforward gains identified from one logged maneuver.

    Attributes
    ----------
    parameters : tuple of str
        ``("lambda",)`` or the channel names estimated.
    value : (P,) ndarray
        Estimate per parameter (dimensionless gains).
    std_error : (P,) ndarray
        Standard errors (Newey-West).
    ci : (P, 2) ndarray
        Confidence interval per parameter, level ``confidence``.
    covariance : (P, P) ndarray
    confidence : float
    applied : dict
        Gain per channel flown during the log.
    channel_gains : (P, C) ndarray
        Gain per compensator channel ``compensator_channels`` for a unit parameter.
    compensator_channels : tuple of str
    signal : str
        ``"current"`` (feedback current, A) or ``"displacement"`` (m).
    channels : tuple of str
        Measurement channels used (of xu, xd, yu, yd).
    unit : str
        Unit of the signal.
    t : (N,) ndarray
        Times of the fitted samples (s).
    measured, predicted, residual : (N, C) ndarray
        The measured signal, the model's fit of it (``R_applied - R g^``), and the residual, which
        is what the model says would remain had the estimate been flown (plus noise).
    residual_rms, measured_rms : float
        RMS over the fitted samples and channels (signal unit).
    cond : float
        2-norm condition number of the regressor matrix.
    bandwidth : int
        Newey-West bandwidth (samples).
    n_samples : int
        Samples times channels fitted.
    speed : float
        Rotor speed used by the model (rad/s).
    bias_bound : (P,) ndarray or None
        With ``model_error``: the largest first-order bias of the estimate over the vertices of
        the mismatch box, ``|-(X'X)^-1 X'(E_app - E g^) + (X'X)^-1 E'e|`` (module docstring),
        per parameter. None without.
    ci_model : (P, 2) ndarray or None
        The interval widened by ``bias_bound`` (noise and model error).
    model_error : dict or None
        The box used (path parameters only) and the worst vertex.
    method : str
    """

    parameters: tuple[str, ...]
    value: np.ndarray
    std_error: np.ndarray
    ci: np.ndarray
    covariance: np.ndarray
    confidence: float
    applied: dict
    channel_gains: np.ndarray
    compensator_channels: tuple[str, ...]
    signal: str
    channels: tuple[str, ...]
    unit: str
    t: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    residual: np.ndarray
    residual_rms: float
    measured_rms: float
    cond: float
    bandwidth: int
    n_samples: int
    speed: float
    bias_bound: np.ndarray | None = None
    ci_model: np.ndarray | None = None
    model_error: dict | None = None
    method: str = field(default="")

    @property
    def lam(self) -> float | None:
        """lambda when the estimate is scalar, else None."""
        return float(self.value[0]) if self.parameters == ("lambda",) else None

    @property
    def interval(self) -> np.ndarray:
        """``ci_model`` when the model error was bounded, else ``ci`` (P, 2)."""
        return self.ci if self.ci_model is None else self.ci_model

    @property
    def gains(self) -> dict[str, float]:
        """The estimated gain per compensator channel."""
        g = self.value @ self.channel_gains
        return {c: float(v) for c, v in zip(self.compensator_channels, g, strict=True)}

    def applied_value(self) -> np.ndarray:
        """The flown gains in the estimate's parameters (least squares if not in their span)."""
        ga = np.array([self.applied.get(c, 0.0) for c in self.compensator_channels])
        return np.linalg.lstsq(self.channel_gains.T, ga, rcond=None)[0]

    def summary(self) -> dict:
        """Key numbers (JSON-ready)."""
        return {
            "parameters": list(self.parameters),
            "value": [float(v) for v in self.value],
            "std_error": [float(v) for v in self.std_error],
            "ci": [[float(a), float(b)] for a, b in self.ci],
            "confidence": self.confidence,
            "gains": self.gains,
            "applied": dict(self.applied),
            "signal": self.signal,
            "channels": list(self.channels),
            "unit": self.unit,
            "residual_rms": self.residual_rms,
            "measured_rms": self.measured_rms,
            "cond": self.cond,
            "bandwidth_samples": self.bandwidth,
            "n_samples": self.n_samples,
            "speed_rpm": round_sig(self.speed / RPM),
            "bias_bound": None if self.bias_bound is None else [float(v) for v in self.bias_bound],
            "ci_model": None
            if self.ci_model is None
            else [[float(a), float(b)] for a, b in self.ci_model],
            "model_error": self.model_error,
            "method": self.method,
        }

    to_dict = summary

    def __repr__(self) -> str:
        pc = f"{100 * self.confidence:g} %"
        parts = []
        for k, p in enumerate(self.parameters):
            a, b = self.ci[k]
            txt = (
                f"{p} = {self.value[k]:.5g} +- {self.std_error[k]:.2g} ({pc} CI [{a:.5g}, {b:.5g}]"
            )
            if self.bias_bound is not None:
                a, b = self.ci_model[k]
                txt += f"; with model error +-{self.bias_bound[k]:.2g}: [{a:.5g}, {b:.5g}]"
            parts.append(txt + ")")
        fl = ", ".join(f"{k} {v:g}" for k, v in self.applied.items())
        return (
            "LambdaEstimate(" + "; ".join(parts) + f"; signal {self.signal} "
            f"[{', '.join(self.channels)}], residual RMS {self.residual_rms:.3g} {self.unit} of "
            f"{self.measured_rms:.3g} {self.unit} measured, cond {self.cond:.3g}, flown at {fl})"
        )

    def plot(self, ax=None):
        """Measured vs predicted signal per channel, and the residual. Returns the Figure.

        ``ax``: None (new figure) or a sequence of 2 Axes.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
        else:
            axes = list(np.ravel(ax))
            if len(axes) != 2:
                raise InputError("ax", f"expected 2 Axes; got {len(axes)}")
            fig = axes[0].figure
        sc, unit = (1e6, "um") if self.unit == "m" else (1.0, self.unit)
        for j, c in enumerate(self.channels):
            (ln,) = axes[0].plot(self.t, sc * self.measured[:, j], lw=1, label=f"{c} measured")
            axes[0].plot(
                self.t,
                sc * self.predicted[:, j],
                ls="--",
                lw=1,
                color=ln.get_color(),
                label=f"{c} model",
            )
            axes[1].plot(self.t, sc * self.residual[:, j], lw=1, label=c)
        name = "feedback current" if self.signal == "current" else "displacement"
        axes[0].set_ylabel(f"{name} ({unit})")
        axes[0].legend(loc="best", fontsize=7, ncol=2)
        axes[1].set_ylabel(f"residual ({unit})")
        axes[1].set_xlabel("time (s)")
        axes[1].legend(loc="best", fontsize=7, ncol=4)
        est = ", ".join(
            f"{p} = {v:.4g} +- {s:.2g}"
            for p, v, s in zip(self.parameters, self.value, self.std_error, strict=True)
        )
        axes[0].set_title(f"identified {est}; residual RMS {self.residual_rms * sc:.3g} {unit}")
        return fig


# --------------------------------------------------------------------------------------------
# Estimation
# --------------------------------------------------------------------------------------------
def _parameters(design: Design, basis):
    """(names, compensator channels, (P, C) channel gains per unit parameter)."""
    if isinstance(basis, str):
        if basis != "lambda":
            raise InputError(
                "basis",
                f"expected 'lambda' or a sequence of channels from {list(BASIS)}; got {basis!r}",
            )
        g = _lambda_gains(design, 1.0)
        chans = tuple(g)
        return ("lambda",), chans, np.array([[g[c] for c in chans]])
    basis = tuple(basis)
    if not basis:
        raise InputError("basis", "expected at least one channel")
    bad = [b for b in basis if b not in BASIS]
    if bad:
        raise InputError("basis", f"unknown channel {bad[0]!r}; expected names from {list(BASIS)}")
    if len(set(basis)) != len(basis):
        raise InputError("basis", f"channels must be unique; got {list(basis)}")
    return basis, basis, np.eye(len(basis))


def _path_ranges(design: Design, model_error) -> dict[str, tuple[float, float]] | None:
    """The path parameters' ranges of a ``model_error`` argument (validated), or None."""
    if model_error is None:
        return None
    if isinstance(model_error, str):
        if model_error != "design":
            raise InputError(
                "model_error", f"expected 'design', a mapping or a MismatchSet; got {model_error!r}"
            )
        rg = design.feedforward.mismatch or DEFAULT_MISMATCH
    elif isinstance(model_error, MismatchSet):
        rg = model_error.ranges
    elif isinstance(model_error, Mapping):
        rg = model_error
    else:
        raise InputError(
            "model_error",
            f"expected 'design', a mapping or a MismatchSet; got {type(model_error).__name__}",
        )
    out = {}
    for k, v in rg.items():
        if k not in _SCENARIO_KEYS:
            raise InputError(
                f"model_error.{k}", f"unknown parameter; expected one of {list(_SCENARIO_KEYS)}"
            )
        if k not in PATH_PARAMETERS:
            continue
        try:
            lo, hi = (float(x) for x in v)
        except (TypeError, ValueError) as exc:
            raise InputError(f"model_error.{k}", f"expected (low, high); got {v!r}") from exc
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise InputError(f"model_error.{k}", f"expected factors 0 < low <= high; got {v!r}")
        out[k] = (lo, hi)
    if not out:
        raise InputError(
            "model_error",
            f"no path parameter in {sorted(rg)}; expected some of {list(PATH_PARAMETERS)}",
        )
    return out


def _bartlett_bandwidth(s: np.ndarray) -> int:
    """Andrews (1991) AR(1) plug-in bandwidth for the Bartlett kernel, capped at T/4."""
    T = s.shape[0]
    num = den = 0.0
    for a in s.T:
        x0, x1 = a[:-1], a[1:]
        d = float(x0 @ x0)
        if d == 0.0:
            continue
        rho = min(max(float(x0 @ x1) / d, -0.99), 0.99)
        sig2 = float(np.mean((x1 - rho * x0) ** 2))
        num += 4 * rho**2 * sig2**2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += sig2**2 / (1 - rho) ** 4
    if den == 0.0:
        return 0
    L = 1.1447 * (num / den * T) ** (1.0 / 3.0)
    return int(min(math.floor(L), T // 4))


def _newey_west(s: np.ndarray, L: int) -> np.ndarray:
    """Bartlett-weighted long-run covariance of the score rows ``s`` (T, P)."""
    T, P = s.shape
    S = s.T @ s
    if L <= 0:
        return S
    nfft = 1 << math.ceil(math.log2(2 * T))
    F = np.fft.rfft(s, n=nfft, axis=0)
    w = 1.0 - np.arange(1, L + 1) / (L + 1.0)
    G = np.zeros((P, P))
    for i in range(P):
        for j in range(P):
            # Gamma_l[i, j] = sum_t s_i[t] s_j[t - l], l = 1..L
            c = np.fft.irfft(F[:, i] * np.conj(F[:, j]), n=nfft)[1 : L + 1]
            G[i, j] = float(w @ c)
    return S + G + G.T


def identify_lambda(
    design: Design,
    telemetry: Telemetry,
    *,
    basis: str | Sequence[str] = "lambda",
    signal: str = "current",
    channels: Sequence[str] | None = None,
    window: tuple[float, float] | None = None,
    offsets: bool = False,
    confidence: float = 0.95,
    bandwidth: int | None = None,
    model_error: Mapping[str, tuple[float, float]] | MismatchSet | str | None = None,
) -> LambdaEstimate:
    """The feedforward gains that would have cancelled the base motion of a logged maneuver.

    Least squares on the exact model (derivation in the module docstring): the believed closed
    loop is simulated, exactly, driven by the logged gyro through each compensator channel;
    the measured signal less the model's response to the flown gains is fitted by those
    responses.

    Parameters
    ----------
    design : Design
        The believed design, whose compensator flew (continuous controller; prescribed or eq21
        base). Its ``[feedforward]`` settings are the flight software's.
    telemetry : Telemetry
    basis : "lambda" or sequence of str
        ``"lambda"``: one factor scaling the design's ``rate_gain`` and ``accel_gain``; or the
        channels to estimate separately, e.g. ``("rate", "accel")``.
    signal : {"current", "displacement"}
        ``"current"``: the feedback current, measured current less the believed amplifier's
        response to the flown feedforward command; ``"displacement"``: the logged displacements.
    channels : sequence of str, optional
        Measurement channels to fit (of ``xu, xd, yu, yd``); all by default.
    window : (float, float), optional
        Fit only samples with ``window[0] <= t <= window[1]`` (s); the model still runs from the
        first sample.
    offsets : bool
        Fit a constant offset per measurement channel as well (sensor or current offsets).
    confidence : float
        Level of the interval, in (0, 1).
    bandwidth : int, optional
        Newey-West bandwidth (samples); Andrews' AR(1) plug-in by default.
    model_error : mapping, MismatchSet or "design", optional
        A box of true/believed factors (``{"Ki": (0.9, 1.1), ...}``, a
        :class:`~amb_design.feedforward.MismatchSet`'s ranges, or ``"design"`` for the design's
        ``[feedforward.mismatch]``) within which the true plant is assumed. Its path parameters
        (``Jp, Jd, Ki, amp_time_constant, speed``; the gyro ones do not change the path) are
        enumerated at the box's vertices (2^p model runs per parameter) to bound the bias a
        single maneuver cannot see (``bias_bound``, ``ci_model``). Vertex enumeration: the
        bound is exact when the bias is affine in the parameters, otherwise an estimate.

    Returns
    -------
    LambdaEstimate

    Raises
    ------
    InputError
        Bad arguments, a signal the log lacks, a speed outside the design's range (rpm logged
        as rad/s?), a log that does not start at rest, a sampled or coupled design.
    SolverFailure
        A rank-deficient regression (a channel the maneuver does not excite).

    Examples
    --------
    Round trip on synthetic data: a true plant with Ki x1.07, Jp x0.96, a 1 % gyro scale error,
    a 0.5 % speed-estimate error, gyro and current noise, flown at lambda = 1.

    >>> import amb_design as amb
    >>> from amb_design.feedforward import identify_lambda, synthetic_telemetry
    >>> d = amb.load_design("seed_table1")
    >>> truth = {"Ki": 1.07, "Jp": 0.96, "gyro_scale": 1.01, "speed": 1.005}
    >>> tel = synthetic_telemetry(d, truth, amb.maneuver_A("x"), 1.0, t_end=12.0,
    ...                           noise={"gyro": 1e-4, "current": 2e-3}, seed=1)
    >>> est = identify_lambda(d, tel)
    >>> round(est.lam, 3), bool(est.ci[0, 1] - est.ci[0, 0] < 1e-3)
    (0.893, True)

    Ki x1.07 makes each ampere of feedforward 7 % stronger: lambda* ~ 0.96*1.005/(1.01*1.07).
    """
    if not isinstance(design, Design):
        raise InputError("design", f"expected a Design; got {type(design).__name__}")
    if not isinstance(telemetry, Telemetry):
        raise InputError("telemetry", f"expected a Telemetry; got {type(telemetry).__name__}")
    _check_identifiable(design)
    if signal not in SIGNALS:
        raise InputError("signal", f"expected one of {list(SIGNALS)}; got {signal!r}")
    if signal not in telemetry.signals:
        raise InputError(
            "signal", f"the telemetry has no {signal} (it has {list(telemetry.signals)})"
        )
    chans = tuple(CHANNELS) if channels is None else tuple(channels)
    bad = [c for c in chans if c not in CHANNELS]
    if bad or not chans or len(set(chans)) != len(chans):
        raise InputError("channels", f"expected distinct names from {list(CHANNELS)}; got {chans}")
    if not (isinstance(confidence, float | int) and 0 < confidence < 1):
        raise InputError("confidence", f"expected a level in (0, 1); got {confidence!r}")
    if bandwidth is not None and not (isinstance(bandwidth, int | np.integer) and bandwidth >= 0):
        raise InputError("bandwidth", f"expected a whole number >= 0; got {bandwidth!r}")
    names, comp, G = _parameters(design, basis)
    t, gyro = telemetry.t, telemetry.gyro
    W = float(np.mean(telemetry.speed))
    spread = float(np.ptp(telemetry.speed)) / W
    if spread > 0.01:
        raise InputError(
            "telemetry.speed",
            f"varies by {spread:.2%} over the log; the model is time invariant (<= 1 % expected)",
        )
    lo, hi = design.speed.min, design.speed.max
    if 1.5 * hi < W:
        raise InputError(
            "telemetry.speed",
            f"{W:g} rad/s is above 1.5 x the design's maximum {hi:g} rad/s "
            f"({hi / RPM:g} rpm): expected rad/s (rpm?)",
        )
    if 0.5 * lo > W:
        raise InputError(
            "telemetry.speed", f"{W:g} rad/s is below half the design's minimum {lo:g} rad/s"
        )
    pk = float(np.abs(gyro).max())
    n0 = max(3, telemetry.n // 100)
    if pk > 0 and float(np.abs(gyro[:n0]).mean()) > 0.1 * pk:
        raise InputError(
            "telemetry.gyro",
            "the log must start before the maneuver, with the rotor at rest: the first "
            f"{n0} samples average {float(np.abs(gyro[:n0]).mean()):g} rad/s "
            f"(peak {pk:g} rad/s)",
        )
    if window is None:
        sel = np.ones(telemetry.n, bool)
    else:
        a, b = (float(v) for v in window)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise InputError("window", f"expected (start, end) s with start < end; got {window!r}")
        sel = (t >= a) & (t <= b)
        if sel.sum() < 3:
            raise InputError("window", f"{window!r} holds {int(sel.sum())} samples; expected >= 3")
    at = telemetry.displacement_at
    applied = telemetry.applied_gains(design)
    for c in applied:
        if c not in BASIS:  # pragma: no cover - validated by Telemetry
            raise InputError("telemetry.gains", f"unknown channel {c!r}")

    ranges = _path_ranges(design, model_error)
    cidx = [CHANNELS.index(c) for c in chans]
    # regressors, one simulation per parameter
    R = np.stack(
        [
            _regressor(design, W, dict(zip(comp, G[p], strict=True)), t, gyro, signal, at)[:, cidx]
            for p in range(len(names))
        ],
        axis=2,
    )  # (N, C, P)
    # the flown gains' response: from the regressors when the flown gains are in their span
    ga = np.array([applied.get(c, 0.0) for c in comp])
    coef = np.linalg.lstsq(G.T, ga, rcond=None)[0]
    in_span = set(applied) <= set(comp) and np.allclose(G.T @ coef, ga, rtol=1e-12, atol=1e-15)
    R_app = R @ coef if in_span else _regressor(design, W, applied, t, gyro, signal, at)[:, cidx]
    if signal == "current":
        z = telemetry.current - _commanded_current(design, W, applied, t, gyro)
    else:
        z = np.array(telemetry.displacement)
    z = z[:, cidx]
    y0 = z - R_app  # the model's estimate of the disturbance response
    # least squares on the selected samples, channels stacked
    Rw, yw = R[sel], y0[sel]
    Tn, C, P = Rw.shape
    X = Rw
    if offsets:
        X = np.concatenate([Rw, np.broadcast_to(np.eye(C), (Tn, C, C))], axis=2)
    Xs = X.reshape(Tn * C, -1)
    scale = np.linalg.norm(Xs, axis=0)
    if np.any(scale == 0):
        k = int(np.flatnonzero(scale == 0)[0])
        nm = names[k] if k < P else f"offset {chans[k - P]}"
        raise SolverFailure(f"regressor '{nm}' is identically zero: the log does not excite it")
    cond = float(np.linalg.cond(Xs[:, :P]))
    sol, *_ = np.linalg.lstsq(Xs / scale, -yw.reshape(-1), rcond=None)
    theta = sol / scale
    if np.linalg.cond(Xs / scale) > 1e10:
        raise SolverFailure(
            f"regression rank deficient (condition {np.linalg.cond(Xs / scale):.2e}): the log "
            f"does not separate the parameters {list(names)}",
            status="ill-conditioned",
        )
    e = yw + Xs.reshape(Tn, C, -1) @ theta  # residual (Tn, C)
    score = np.einsum("tcp,tc->tp", X, e)
    L = _bartlett_bandwidth(score) if bandwidth is None else int(bandwidth)
    Q = Xs.T @ Xs
    Qi = np.linalg.inv(Q)
    S = _newey_west(score, L)
    cov = (Qi @ S @ Qi)[:P, :P]
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    from scipy import stats

    q = float(stats.norm.ppf(0.5 + confidence / 2.0))
    val = theta[:P]
    Xf = R
    if offsets:
        Xf = np.concatenate([R, np.broadcast_to(np.eye(C), (telemetry.n, C, C))], axis=2)
    e_full = y0 + Xf @ theta
    bias = ci_model = me = None
    if ranges is not None:
        # first-order bias at each vertex of the path box (module docstring)
        keys = list(ranges)
        bias = np.zeros(P)
        worst = {}
        for vals in itertools.product(*(ranges[k] for k in keys)):
            sc = dict(zip(keys, (float(v) for v in vals), strict=True))
            plant = design.with_params({k: v for k, v in sc.items() if k != "speed"})
            Wp = W * sc.get("speed", 1.0)
            Rv = np.stack(
                [
                    _regressor(
                        design,
                        W,
                        dict(zip(comp, G[p], strict=True)),
                        t,
                        gyro,
                        signal,
                        at,
                        plant,
                        Wp,
                    )[:, cidx]
                    for p in range(P)
                ],
                axis=2,
            )
            Ev = (Rv - R)[sel]
            if in_span:
                Eapp = Ev @ coef
            else:
                Eapp = (
                    _regressor(design, W, applied, t, gyro, signal, at, plant, Wp)[:, cidx] - R_app
                )[sel]
            d = (Eapp - Ev @ theta[:P]).reshape(-1)
            g = np.zeros(Xs.shape[1])
            g[:P] = Ev.reshape(-1, P).T @ e.reshape(-1)
            b = (-Qi @ (Xs.T @ d) + Qi @ g)[:P]
            for p in range(P):
                if abs(b[p]) >= bias[p]:
                    bias[p] = abs(b[p])
                    worst[names[p]] = sc
        ci_model = np.column_stack([val - q * se - bias, val + q * se + bias])
        me = {
            "ranges": {k: [float(a), float(b)] for k, (a, b) in ranges.items()},
            "worst_vertex": worst,
            "vertices": 2 ** len(keys),
        }
    unit = "A" if signal == "current" else "m"
    return LambdaEstimate(
        parameters=tuple(names),
        value=val,
        std_error=se,
        ci=np.column_stack([val - q * se, val + q * se]),
        covariance=cov,
        confidence=float(confidence),
        applied=applied,
        channel_gains=G,
        compensator_channels=tuple(comp),
        signal=signal,
        channels=chans,
        unit=unit,
        t=t[sel],
        measured=z[sel],
        predicted=(z - e_full)[sel],
        residual=e_full[sel],
        residual_rms=float(np.sqrt(np.mean(e**2))),
        measured_rms=float(np.sqrt(np.mean(z[sel] ** 2))),
        cond=cond,
        bandwidth=L,
        n_samples=int(Tn * C),
        speed=W,
        bias_bound=bias,
        ci_model=ci_model,
        model_error=me,
        method=(
            "least squares on the exact model (regressors: believed closed loop driven by the "
            "logged gyro, first-order hold); "
            + (
                "feedback current = measured - believed amplifier x flown command; "
                if signal == "current"
                else ""
            )
            + f"Newey-West covariance, Bartlett kernel, bandwidth {L} samples"
            + (" (Andrews AR(1) plug-in)" if bandwidth is None else "")
            + ("; per-channel offsets fitted" if offsets else "")
            + (
                f"; model error over {2 ** len(ranges)} vertices of {sorted(ranges)}"
                if ranges is not None
                else ""
            )
        ),
    )


# --------------------------------------------------------------------------------------------
# Update across maneuvers
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class LambdaHistory:
    """Estimates over successive maneuvers and the gains recommended after each.

    Attributes
    ----------
    parameters : tuple of str
    flown : (M, P) ndarray
        Gains flown in each maneuver (in the parameters).
    recommended : (M, P) ndarray
        Gains recommended after each maneuver (to fly next).
    estimates : tuple of LambdaEstimate
    """

    parameters: tuple[str, ...]
    flown: np.ndarray
    recommended: np.ndarray
    estimates: tuple[LambdaEstimate, ...]

    @property
    def value(self) -> np.ndarray:
        """The latest recommendation."""
        return self.recommended[-1]

    @property
    def lam(self) -> float | None:
        return float(self.value[0]) if self.parameters == ("lambda",) else None

    @property
    def converged(self) -> bool:
        """The last correction lies within two standard errors of zero."""
        e = self.estimates[-1]
        return bool(np.all(np.abs(e.value - self.flown[-1]) <= 2 * e.std_error))

    def __repr__(self) -> str:
        rows = "; ".join(
            f"#{k + 1}: flown {np.array2string(f, precision=5)} -> "
            f"{np.array2string(r, precision=5)}"
            for k, (f, r) in enumerate(zip(self.flown, self.recommended, strict=True))
        )
        return f"LambdaHistory({list(self.parameters)}: {rows}; converged={self.converged})"

    def plot(self, ax=None):
        """Estimate with its interval per maneuver, and the gains flown. Returns the Figure."""
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(6, 3.5))
        else:
            fig = ax.figure
        k = np.arange(1, len(self.estimates) + 1)
        for p, nm in enumerate(self.parameters):
            v = np.array([e.value[p] for e in self.estimates])
            lo = np.array([e.ci[p, 0] for e in self.estimates])
            hi = np.array([e.ci[p, 1] for e in self.estimates])
            ax.errorbar(k, v, yerr=[v - lo, hi - v], marker="o", capsize=3, label=f"{nm} estimate")
            ax.plot(k, self.flown[:, p], ls=":", marker="x", label=f"{nm} flown")
        ax.set_xlabel("maneuver")
        ax.set_ylabel("gain")
        ax.legend(loc="best", fontsize=8)
        return fig


class LambdaUpdater:
    """Iterative tuning: each maneuver, flown with the current gains, corrects them.

    The correction is the estimate's residual correction ``g^ - g_flown``, scaled by ``step``.
    Under a dynamic mismatch the single-maneuver bias is proportional to the distance flown
    from the optimum (module docstring), so each maneuver contracts the error by the relative
    error of the model's feedforward path.

    Parameters
    ----------
    design : Design
    lam : float, optional
        Initial lambda (``basis="lambda"``); the design's ``feedforward.lam`` by default.
    gains : mapping, optional
        Initial gain per channel (``basis`` a sequence of channels).
    basis, signal, **identify_kw
        Passed to :func:`identify_lambda`.
    step : float
        Fraction of the correction applied, in (0, 1].

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.feedforward import LambdaUpdater, synthetic_telemetry
    >>> d = amb.load_design()
    >>> u = LambdaUpdater(d, lam=0.0, signal="displacement")
    >>> for k in range(2):
    ...     est = u.update(synthetic_telemetry(d, {"Jp": 0.96}, amb.maneuver_B(), u.lam,
    ...                                        t_end=8.0, seed=k))
    >>> f"{u.lam:.4f}"
    '0.9600'
    """

    def __init__(
        self,
        design: Design,
        lam: float | None = None,
        *,
        gains: Mapping[str, float] | None = None,
        basis: str | Sequence[str] = "lambda",
        signal: str = "current",
        step: float = 1.0,
        **identify_kw,
    ):
        if not isinstance(design, Design):
            raise InputError("design", f"expected a Design; got {type(design).__name__}")
        names, comp, _ = _parameters(design, basis)
        if not (isinstance(step, float | int) and 0 < step <= 1):
            raise InputError("step", f"expected a fraction in (0, 1]; got {step!r}")
        if names == ("lambda",):
            if gains is not None:
                raise InputError("gains", "basis 'lambda' takes lam, not gains")
            lam = design.feedforward.lam if lam is None else _finite_number("lam", lam)
            value = np.array([lam])
        else:
            if lam is not None:
                raise InputError("lam", "a channel basis takes gains, not lam")
            gains = {} if gains is None else dict(gains)
            bad = [k for k in gains if k not in comp]
            if bad:
                raise InputError("gains", f"channel {bad[0]!r} not in basis {list(comp)}")
            value = np.array([_finite_number(f"gains.{c}", gains.get(c, 0.0)) for c in comp])
        self.design = design
        self.basis = basis
        self.signal = signal
        self.step = float(step)
        self.identify_kw = dict(identify_kw)
        self.parameters = names
        self.value = value
        self._flown: list[np.ndarray] = []
        self._rec: list[np.ndarray] = []
        self._est: list[LambdaEstimate] = []

    @property
    def lam(self) -> float | None:
        """The lambda to fly next (scalar basis)."""
        return float(self.value[0]) if self.parameters == ("lambda",) else None

    @property
    def gains(self) -> dict[str, float]:
        """The gain per compensator channel to fly next."""
        _, comp, G = _parameters(self.design, self.basis)
        return {c: float(v) for c, v in zip(comp, self.value @ G, strict=True)}

    def update(self, telemetry: Telemetry | LambdaEstimate) -> LambdaEstimate:
        """Identify from ``telemetry`` (flown with whatever gains it records) and correct; an
        already computed :class:`LambdaEstimate` (same parameters) is used as it is."""
        if isinstance(telemetry, LambdaEstimate):
            est = telemetry
            if est.parameters != self.parameters:
                raise InputError(
                    "estimate",
                    f"parameters {list(est.parameters)} differ from the updater's "
                    f"{list(self.parameters)}",
                )
        else:
            est = identify_lambda(
                self.design, telemetry, basis=self.basis, signal=self.signal, **self.identify_kw
            )
        flown = est.applied_value() + 0.0  # + 0.0: no negative zero
        self.value = flown + self.step * (est.value - flown)
        self._flown.append(flown)
        self._rec.append(self.value.copy())
        self._est.append(est)
        return est

    @property
    def history(self) -> LambdaHistory:
        if not self._est:
            raise InputError("history", "no maneuver yet: call update(telemetry) first")
        return LambdaHistory(
            self.parameters, np.array(self._flown), np.array(self._rec), tuple(self._est)
        )


def update_lambda(
    design: Design,
    telemetries: Sequence[Telemetry | LambdaEstimate],
    *,
    basis: str | Sequence[str] = "lambda",
    signal: str = "current",
    step: float = 1.0,
    **identify_kw,
) -> LambdaHistory:
    """Run :class:`LambdaUpdater` over logged maneuvers (each flown with the gains it records),
    or over estimates already made from them.

    Returns
    -------
    LambdaHistory
        ``recommended[-1]`` is the gain to fly next.
    """
    tels = list(telemetries)
    if not tels:
        raise InputError("telemetries", "expected at least one Telemetry")
    u = LambdaUpdater(design, basis=basis, signal=signal, step=step, **identify_kw)
    for tel in tels:
        u.update(tel)
    return u.history


# --------------------------------------------------------------------------------------------
# Synthetic telemetry
# --------------------------------------------------------------------------------------------
def _gyro_chain(sens, scale, delay):
    """(A, B, C, D) of the true gyro, one axis: scale x lag x Pade(delay)."""
    import control as ct

    G = ct.tf([scale], [1.0])
    if math.isfinite(sens.gyro_bandwidth):
        G = G * ct.tf([sens.gyro_bandwidth], [1.0, sens.gyro_bandwidth])
    if delay > 0:
        num, den = ct.pade(delay, sens.pade_order)
        G = G * ct.tf(num, den)
    S = ct.ss(G)
    return tuple(np.atleast_2d(np.asarray(m, float)) for m in (S.A, S.B, S.C, S.D))


@speed_checked()
def synthetic_telemetry(
    design: Design,
    truth: Design | Mapping[str, float] | None,
    profile,
    lam: float | None = None,
    *,
    gains: Mapping[str, float] | None = None,
    speed: float | None = None,
    dt: float = 1e-3,
    t_end: float | None = None,
    noise: Mapping[str, float] | None = None,
    seed: int = 0,
    displacement_at: str = "sensor",
) -> Telemetry:
    """A logged maneuver made from the model with a known mismatch and sensor noise.

    The truth: the true plant (``truth``) at the true speed, driven by the base motion
    ``profile``; the true gyro (scale, lag, delay, bias) samples the base rate, white noise is
    added to the samples, and the *believed* compensator (``design``, the logged speed) reads
    those samples (first-order hold) and adds its commands at the amplifier inputs. The
    measured currents and displacements get white noise too. One exact linear simulation.

    Parameters
    ----------
    design : Design
        What the compensator believes.
    truth : Design, mapping or None
        The true plant as a Design (gyro and speed as believed), or a mismatch scenario
        ``{name: value}`` with names of :data:`~amb_design.design.MISMATCH_PARAMETERS` (as a
        row of :func:`~amb_design.feedforward.mismatch_set`: factors true/believed for Jp, Jd,
        Ki, amp_time_constant, gyro_scale (times the sensor model's), speed; gyro_delay in s,
        replacing the design's), or None for the nominal plant.
    profile : RateProfile
        The base motion.
    lam : float, optional
        lambda flown (or ``gains``); the design's ``feedforward.lam`` if neither.
    gains : mapping, optional
    speed : float, optional
        The compensator's speed estimate (rad/s), logged; the design's nominal by default. The
        plant runs at ``speed * truth["speed"]``.
    dt : float
        Sampling step of the log (s).
    t_end : float, optional
        End of the log (s); the profile's duration + 2 s by default.
    noise : mapping, optional
        White Gaussian noise standard deviations: ``gyro`` (rad/s), ``current`` (A),
        ``displacement`` (m). None: noise-free.
    seed : int
        Seed of ``numpy.random.default_rng``.
    displacement_at : {"sensor", "bearing"}

    Returns
    -------
    Telemetry
    """
    from ..maneuver import RateProfile, centripetal_acceleration, simulate_lti

    if not isinstance(design, Design):
        raise InputError("design", f"expected a Design; got {type(design).__name__}")
    if not isinstance(profile, RateProfile):
        raise InputError("profile", f"expected a RateProfile; got {type(profile).__name__}")
    _check_identifiable(design)
    sens = sensor_model(design)
    scen: dict[str, float] = {}
    if truth is None:
        plant = design
    elif isinstance(truth, Design):
        plant = truth
        _check_identifiable(plant)
    elif isinstance(truth, Mapping):
        bad = [k for k in truth if k not in _SCENARIO_KEYS]
        if bad:
            raise InputError(
                f"truth.{bad[0]}",
                f"unknown mismatch parameter; expected one of {list(_SCENARIO_KEYS)}",
            )
        scen = {k: _finite_number(f"truth.{k}", v) for k, v in truth.items()}
        for k, v in scen.items():
            if (k == "gyro_delay" and v < 0) or (k != "gyro_delay" and v <= 0):
                raise InputError(
                    f"truth.{k}",
                    f"expected {'>= 0 s' if k == 'gyro_delay' else 'a factor > 0'}; got {v:g}",
                )
        plant = design.with_params(
            {k: scen[k] for k in ("Jp", "Jd", "Ki", "amp_time_constant") if k in scen}
        )
    else:
        raise InputError(
            "truth", f"expected a Design, a mismatch mapping or None; got {type(truth).__name__}"
        )
    W = design.speed.nominal if speed is None else _finite_number("speed", speed)
    if not W > 0:
        raise InputError("speed", f"expected > 0 rad/s; got {W:g}")
    W_true = W * scen.get("speed", 1.0)
    if not (isinstance(dt, float | int) and math.isfinite(dt) and dt > 0):
        raise InputError("dt", f"expected a step > 0 s; got {dt!r}")
    t_end = profile.duration + 2.0 if t_end is None else _finite_number("t_end", t_end)
    if not t_end > 2 * dt:
        raise InputError("t_end", f"expected > 2 dt = {2 * dt:g} s; got {t_end:g}")
    noise = {} if noise is None else dict(noise)
    bad = [k for k in noise if k not in _NOISE_KEYS]
    if bad:
        raise InputError(f"noise.{bad[0]}", f"unknown noise; expected keys {list(_NOISE_KEYS)}")
    for k, v in noise.items():
        if not (_finite_number(f"noise.{k}", v) >= 0):
            raise InputError(f"noise.{k}", f"expected a standard deviation >= 0; got {v!r}")
    if (lam is None) == (gains is None) and gains is not None:
        raise InputError("lam", "expected lam or gains, not both")
    if lam is None and gains is None:
        lam = design.feedforward.lam
    applied = _lambda_gains(design, float(lam)) if gains is None else dict(gains)
    if displacement_at not in _AT:
        raise InputError("displacement_at", f"expected one of {list(_AT)}; got {displacement_at!r}")

    N = round(t_end / dt) + 1
    t = np.arange(N) * dt
    rng = np.random.default_rng(seed)
    rate = profile.rate(t)
    acc = np.zeros_like(rate)
    acc[:-1] = np.diff(rate, axis=0) / dt  # exact derivative of the held (FOH) rate
    acc[-1] = profile.accel(t[-1:])[0]
    # the true gyro samples
    Ag, Bg, Cg, Dg = _gyro_chain(
        sens, sens.gyro_scale * scen.get("gyro_scale", 1.0), scen.get("gyro_delay", sens.gyro_delay)
    )
    gyro = np.column_stack(
        [simulate_lti(Ag, Bg, Cg, Dg, t, rate[:, j], method="foh")[:, 0] for j in (0, 1)]
    )
    gyro = gyro + sens.gyro_bias + noise.get("gyro", 0.0) * rng.standard_normal((N, 2))
    # the flight: believed compensator on the gyro samples, true plant at the true speed
    K = _gyro_compensator(design, W, applied)
    rows = [f"i_{c}" for c in CHANNELS] + _signal_rows("displacement", displacement_at)
    ins = ["thetadot_x", "thetadot_y", "thetaddot_x", "thetaddot_y", "gyro_x", "gyro_y"]
    U = [rate, acc, gyro]
    holds = ["foh", "foh", "zoh", "zoh", "foh", "foh"]
    r = design.base.pivot_offset
    if design.base.model == "prescribed" and (r[0] or r[1]):
        ins += ["accel_x", "accel_y"]
        U.append(centripetal_acceleration(rate, r))
        holds += ["foh", "foh"]
    A, B, C, D = _loop_matrices(design, plant, W_true, K, rows, ins, False)
    Y = simulate_lti(A, B, C, D, t, np.hstack(U), method=holds)
    cur = Y[:, :4] + noise.get("current", 0.0) * rng.standard_normal((N, 4))
    dis = Y[:, 4:] + noise.get("displacement", 0.0) * rng.standard_normal((N, 4))
    return Telemetry(
        t=t,
        gyro=gyro,
        speed=np.full(N, W),
        current=cur,
        displacement=dis,
        lam=None if gains is not None else float(lam),
        gains=None if gains is None else dict(gains),
        displacement_at=displacement_at,
        name=f"synthetic {profile.name}",
    )
