"""Base-motion feedforward: the compensator ``H*Ki*Gw*G_FC = W`` of the seed's Section 5.

The base's body rates produce the disturbance torques on the rotor tilt (``docs/seed-reading.md``,
"Base motion")::

    W_beta  = +Jp*Omega*thetadot_x - Jd*thetaddot_y
    W_alpha = -Jp*Omega*thetadot_y - Jd*thetaddot_x

The compensator measures the base motion, forms the bearing torque ``M = -W`` from its
*believed* parameters (Jp, Jd, Omega), spreads each torque over the differential pair of bearings
with zero net force, converts the force to coil current (1/Ki) and the current to amplifier-input
counts through a proper approximate inverse of the amplifier lag::

    Ginv(s) = (tau_w s + 1) / (Kw (s/wb + 1))        so that  Gw*Ginv = 1/(s/wb + 1).

Two channels, each with its own gain, both scaled by lambda: the *rate* channel
``Jp*Omega*thetadot`` (the gyroscopic torque, the dominant term) and the *acceleration* channel
``Jd*thetaddot`` (the inertial term). For ``base.model = "eq21"`` the seed's variant has a bearing
torque gain (1 + Jd/JD) and a rate coefficient (Jp + Jd*Jp/JD)*Omega, so the torque command is again
``-Jp*Omega*thetadot`` and the acceleration channel is absent (coefficient 0).

Measurements (:class:`SensorModel`): the gyro rate with scale-factor error, bias, first-order
bandwidth and a delay (Padé); the acceleration either *ideal* (the true thetaddot) or a filtered
derivative of the measured rate (bandwidth ``accel_bandwidth``); the rotor-speed estimate with a
relative error. The dynamic feedforward adds *lead* terms (time advances of the rate and
acceleration channels by a derivative of the estimated signals) on the same measurement chain.

Torque distribution (derived from ``M_beta = l_mu*F_xu - l_md*F_xd``,
``M_alpha = l_md*F_yd - l_mu*F_yu`` and zero net force)::

    F_xu = +M_beta/(l_mu + l_md),   F_xd = -M_beta/(l_mu + l_md)
    F_yu = -M_alpha/(l_mu + l_md),  F_yd = +M_alpha/(l_mu + l_md),      i = F/Ki.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import CHANNELS, Design
from ..errors import InputError
from ..model.blocks import Block, connect
from ..model.speedcheck import speed_checked

ct = lazy_module("control")

__all__ = [
    "BASIS",
    "CoupledResponse",
    "SensorModel",
    "amplifier_inverse",
    "coupled_response",
    "feedforward_closed_loop",
    "feedforward_compensator",
    "sensor_model",
    "torque_distribution",
]

#: The compensator channels: name -> (torque family, derivative order of the family's signal).
#: ``rate``: Jp*Omega*thetadot; ``accel``: Jd*thetaddot; ``*_lead``: the same torque advanced by
#: one derivative (times ``lead_time``), ``rate_lead2`` by two. The seed uses rate and accel.
BASIS = {
    "rate": ("rate", 0),
    "accel": ("accel", 0),
    "rate_lead": ("rate", 1),
    "rate_lead2": ("rate", 2),
    "accel_lead": ("accel", 1),
}

ACCEL_SOURCES = ("filtered", "ideal", "torque")

_MIN_DELAY = 1e-6  # s; a Padé delay below this is taken as this (error < 1 us of rate)


def torque_distribution(design: Design, Ki: Sequence[float] | None = None) -> np.ndarray:
    """Coil currents (xu, xd, yu, yd) that produce a bearing torque with zero net force.

    Parameters
    ----------
    design : Design
    Ki : sequence of 4 float, optional
        Current stiffnesses to use (N/A); the design's by default (the compensator's belief).

    Returns
    -------
    (4, 2) ndarray
        ``i = T @ [M_beta, M_alpha]`` (A per N m).

    Examples
    --------
    >>> import numpy as np, amb_design as amb
    >>> d = amb.load_design()
    >>> T = torque_distribution(d)
    >>> i = T @ [1.0, 0.0]                     # 1 N m about beta
    >>> F = np.array(d.bearings.Ki) * i
    >>> float(round(0.02 * F[0] - 0.02 * F[1], 12)), float(round(F[0] + F[1], 12))
    (1.0, 0.0)
    """
    b = design.bearings
    ki = np.asarray(b.Ki if Ki is None else Ki, float)
    L = b.l_mu + b.l_md
    T = np.zeros((4, 2))
    T[0, 0] = 1.0 / (L * ki[0])
    T[1, 0] = -1.0 / (L * ki[1])
    T[2, 1] = -1.0 / (L * ki[2])
    T[3, 1] = 1.0 / (L * ki[3])
    return T


def amplifier_inverse(
    design: Design, bandwidth: float | None = None, *, time_constant: float | None = None
) -> ct.TransferFunction:
    """Proper approximate inverse of the amplifier, (tau_w s + 1)/(Kw (s/wb + 1)) (counts/A).

    Parameters
    ----------
    design : Design
    bandwidth : float, optional
        ``wb`` (rad/s); ``design.feedforward.inversion_bandwidth`` by default. ``inf`` gives the
        static inverse ``1/Kw`` (no lag compensation).
    time_constant : float, optional
        Believed amplifier time constant (s); the design's by default.

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design()
    >>> G = amplifier_inverse(d, 1e5)
    >>> Gw = amb.load_design().amplifier
    >>> import control as ct
    >>> round(abs(complex((G * ct.tf([Gw.gain], [Gw.time_constant, 1]))(1j * 1e3))), 4)
    1.0
    """
    wb = design.feedforward.inversion_bandwidth if bandwidth is None else float(bandwidth)
    tau = design.amplifier.time_constant if time_constant is None else float(time_constant)
    Kw = design.amplifier.gain
    if not wb > 0:
        raise InputError("inversion_bandwidth", f"must be > 0 rad/s; got {wb!r}")
    if math.isinf(wb):
        return ct.tf([1.0 / Kw], [1.0])
    return ct.tf([tau / Kw, 1.0 / Kw], [1.0 / wb, 1.0])


@dataclass(frozen=True)
class SensorModel:
    """What the compensator measures.

    Attributes
    ----------
    gyro_scale : float
        Gyro scale factor (1 = exact; ``1 + gyro_scale_error``).
    gyro_bias : float
        Gyro bias (rad/s); enters through the ``gyro_bias_x/y`` inputs (feed it as a constant).
    gyro_bandwidth : float
        First-order gyro bandwidth (rad/s); ``inf`` for none.
    gyro_delay : float
        Gyro output delay (s), Padé of order ``pade_order``; 0 for none.
    pade_order : int
    accel_source : str
        ``"filtered"``: acceleration = filtered derivative of the *measured* rate,
        wa*s/(s + wa); ``"ideal"``: the true thetaddot; ``"torque"`` (coupled base): the
        acceleration the attitude torque T the attitude controller commands gives the base
        carrying a centred rotor, T/(JD + Jd) (no differentiation; see the module docstring).
    accel_bandwidth : float
        ``wa`` (rad/s).
    jerk_bandwidth : float
        Bandwidth of the filtered derivative of the acceleration estimate used by the lead
        channels (rad/s).
    speed_error : float
        Relative error of the rotor-speed estimate: the compensator uses Omega*(1 + speed_error).
    """

    gyro_scale: float = 1.0
    gyro_bias: float = 0.0
    gyro_bandwidth: float = math.inf
    gyro_delay: float = 0.0
    pade_order: int = 2
    accel_source: str = "filtered"
    accel_bandwidth: float = 2 * math.pi * 50.0
    jerk_bandwidth: float = 2 * math.pi * 200.0
    speed_error: float = 0.0

    def __post_init__(self):
        if self.accel_source not in ACCEL_SOURCES:
            raise InputError(
                "accel_source", f"expected one of {list(ACCEL_SOURCES)}; got {self.accel_source!r}"
            )
        for name in ("gyro_bandwidth", "accel_bandwidth", "jerk_bandwidth"):
            v = getattr(self, name)
            if not v > 0:
                raise InputError(name, f"must be > 0 rad/s (inf for ideal); got {v!r}")
        if not self.gyro_delay >= 0:
            raise InputError("gyro_delay", f"must be >= 0 s; got {self.gyro_delay!r}")
        if not (isinstance(self.pade_order, int) and 1 <= self.pade_order <= 6):
            raise InputError("pade_order", f"expected an integer 1..6; got {self.pade_order!r}")
        if math.isclose(self.accel_bandwidth, self.jerk_bandwidth, rel_tol=1e-3):
            raise InputError(
                "jerk_bandwidth", "must differ from accel_bandwidth (equal poles in cascade)"
            )


def sensor_model(design: Design, accel_source: str | None = None, **changes) -> SensorModel:
    """The design's measurement model (``[feedforward]`` gyro_* / accel_* / speed_error).

    Parameters
    ----------
    design : Design
    accel_source : {"filtered", "ideal", "torque"}, optional
        Default ``"torque"`` for the coupled base (the attitude controller's torque),
        ``"filtered"`` otherwise.
    **changes
        Fields of :class:`SensorModel` to override.

    Examples
    --------
    >>> import amb_design as amb
    >>> sensor_model(amb.load_design(), "ideal").gyro_scale
    1.0
    """
    f = design.feedforward
    if accel_source is None:
        accel_source = "torque" if design.base.model == "coupled" else "filtered"
    if accel_source == "torque" and design.base.model != "coupled":
        raise InputError(
            "accel_source",
            f"'torque' needs the coupled base (base.model = 'coupled'); got {design.base.model!r}",
        )
    kw = dict(
        gyro_scale=1.0 + f.gyro_scale_error,
        gyro_bias=f.gyro_bias,
        gyro_bandwidth=f.gyro_bandwidth,
        gyro_delay=f.gyro_delay,
        accel_source=accel_source,
        accel_bandwidth=f.accel_bandwidth,
        speed_error=f.speed_error,
    )
    unknown = sorted(set(changes) - set(SensorModel.__dataclass_fields__))
    if unknown:
        raise InputError(
            unknown[0],
            f"unknown sensor-model field; expected one of "
            f"{sorted(SensorModel.__dataclass_fields__)}",
        )
    kw.update(changes)
    return SensorModel(**kw)


# --------------------------------------------------------------------------------------------
# The per-axis measurement-and-inversion chain (numpy), shared by the python-control system and
# the fast robust evaluator.
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Chain:
    """One axis: inputs (thetadot, thetaddot, bias); outputs the basis signals (counts per unit
    torque coefficient, i.e. Ginv applied to the estimated rate/accel/jerk times lead_time^k).

    ``A = A0 + A1/d``, ``B = B0 + B1/d`` with d the gyro delay (when ``has_delay``).
    """

    A0: np.ndarray
    A1: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    C: np.ndarray
    D: np.ndarray
    outputs: tuple[str, ...]
    has_delay: bool
    gyro_cols: tuple[int, ...]  # input columns that pass through the gyro (scale applies)

    def at(self, delay: float, scale: float = 1.0):
        """Matrices at gyro delay ``delay`` (s) and gyro scale ``scale``."""
        if self.has_delay:
            inv = 1.0 / max(delay, _MIN_DELAY)
            A, B = self.A0 + inv * self.A1, self.B0 + inv * self.B1
        else:
            A, B = self.A0.copy(), self.B0.copy()
        B = B.copy()
        D = self.D.copy()
        for c in self.gyro_cols:
            B[:, c] *= scale
            D[:, c] *= scale
        return A, B, self.C, D


def _first_order(name, w, inp, out, *, deriv=False):
    """w/(s+w) (lag) or w*s/(s+w) (filtered derivative)."""
    if deriv:
        return Block(
            np.array([[-w]]),
            np.array([[w]]),
            np.array([[-w]]),
            np.array([[w]]),
            (inp,),
            (out,),
            (name,),
        )
    return Block(
        np.array([[-w]]),
        np.array([[w]]),
        np.array([[1.0]]),
        np.array([[0.0]]),
        (inp,),
        (out,),
        (name,),
    )


def _gyro_blocks(sensors: SensorModel, delay_param, blocks, wiring, sig):
    """Append the gyro's lag and Padé delay blocks after signal ``sig``; return the output
    signal and whether a delay block was added."""
    if math.isfinite(sensors.gyro_bandwidth):
        blocks.append(_first_order("gyro_lag", sensors.gyro_bandwidth, "lag_in", "lag_out"))
        wiring["lag_in"] = {sig: 1.0}
        sig = "lag_out"
    d = sensors.gyro_delay if delay_param is None else delay_param
    has_delay = d > 0 or delay_param is not None
    if has_delay:
        # realization of the delay-1 s approximant, time-scaled: (A/d, B/d, C, D) is P(s d),
        # which keeps the chain affine in 1/d
        num, den = ct.pade(1.0, sensors.pade_order)
        p = ct.ss(ct.tf(num, den))
        inv_d = 1.0 / max(d, _MIN_DELAY)
        blocks.append(
            Block(
                np.asarray(p.A) * inv_d,
                np.asarray(p.B) * inv_d,
                np.asarray(p.C),
                np.asarray(p.D),
                ("pade_in",),
                ("pade_out",),
                tuple(f"gyro_pade_{k}" for k in range(p.nstates)),
            )
        )
        wiring["pade_in"] = {sig: 1.0}
        sig = "pade_out"
    return sig, has_delay


def gyro_model(sensors: SensorModel, delay: float | None = None):
    """The gyro of one axis without its scale factor: ``(A, B, C, D)`` of the lag times the
    Padé delay, from the true rate to the gyro output (rad/s per rad/s); ``delay`` (s)
    overrides the sensor model's. Empty ``A`` for an ideal gyro."""
    blocks: list[Block] = []
    wiring: dict[str, dict[str, float]] = {}
    d = sensors.gyro_delay if delay is None else float(delay)
    sig, _ = _gyro_blocks(sensors, d if d > 0 else None, blocks, wiring, "rate")
    if not blocks:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    con = connect(blocks, wiring, ["rate"], [sig])
    return con.A, con.B, con.C, con.D


def _build_chain(
    design: Design,
    sensors: SensorModel,
    basis: Sequence[str],
    *,
    inversion_bandwidth: float,
    tau_believed: float,
    lead_time: float,
    delay_param: float | None,
    gyro: bool = True,
) -> tuple[Block, bool]:
    """Assemble one axis' chain for a given delay (``delay_param``; None -> sensors' value).

    With ``gyro=False`` the chain is the software only: its ``thetadot`` input is the gyro
    sample (no lag, no delay)."""
    Kw = design.amplifier.gain
    blocks: list[Block] = []
    wiring: dict[str, dict[str, float]] = {}
    sig = "thetadot"
    has_delay = False
    if gyro:
        sig, has_delay = _gyro_blocks(sensors, delay_param, blocks, wiring, sig)
    # measured rate r_m = gyro output + bias
    blocks.append(Block.static([[1.0, 1.0]], ["rm_in", "rm_bias"], ["r_m"]))
    wiring["rm_in"] = {sig: 1.0}
    wiring["rm_bias"] = {"bias": 1.0}
    families = {BASIS[b] for b in basis}
    need_acc = any(o >= 1 for f, o in families if f == "rate") or any(
        f == "accel" for f, _ in families
    )
    need_jerk = ("rate", 2) in families or ("accel", 1) in families
    if need_acc:
        if sensors.accel_source == "filtered":
            blocks.append(
                _first_order("accel_filter", sensors.accel_bandwidth, "acc_in", "a_m", deriv=True)
            )
            wiring["acc_in"] = {"r_m": 1.0}
        else:
            blocks.append(Block.static([[1.0]], ["acc_in"], ["a_m"]))
            wiring["acc_in"] = {"thetaddot": 1.0}
    if need_jerk:
        blocks.append(
            _first_order("jerk_filter", sensors.jerk_bandwidth, "jerk_in", "j_m", deriv=True)
        )
        wiring["jerk_in"] = {"a_m": 1.0}
    # amplifier inversion per estimated signal
    wb = inversion_bandwidth
    used = {"r_m": False, "a_m": False, "j_m": False}
    src = {
        ("rate", 0): "r_m",
        ("rate", 1): "a_m",
        ("rate", 2): "j_m",
        ("accel", 0): "a_m",
        ("accel", 1): "j_m",
    }
    for b in basis:
        used[src[BASIS[b]]] = True
    for s, u in used.items():
        if not u:
            continue
        if math.isinf(wb):
            blocks.append(Block.static([[1.0 / Kw]], [f"inv_in_{s}"], [f"inv_{s}"]))
        else:
            # (tau s + 1)/(Kw (s/wb + 1)) = (1/Kw)[tau wb + (1 - tau wb) wb/(s + wb)]
            blocks.append(
                Block(
                    np.array([[-wb]]),
                    np.array([[wb]]),
                    np.array([[(1.0 - tau_believed * wb) / Kw]]),
                    np.array([[tau_believed * wb / Kw]]),
                    (f"inv_in_{s}",),
                    (f"inv_{s}",),
                    (f"amp_inverse_{s}",),
                )
            )
        wiring[f"inv_in_{s}"] = {s: 1.0}
    outs = []
    for b in basis:
        fam, order = BASIS[b]
        name = f"s_{b}"
        blocks.append(Block.static([[lead_time**order]], [f"in_{name}"], [name]))
        wiring[f"in_{name}"] = {f"inv_{src[(fam, order)]}": 1.0}
        outs.append(name)
    con = connect(blocks, wiring, ["thetadot", "thetaddot", "bias"], outs)
    return Block(con.A, con.B, con.C, con.D, con.inputs, con.outputs, con.states), has_delay


def _chain(
    design, sensors, basis, *, inversion_bandwidth, tau_believed, lead_time, vary_delay=False
) -> _Chain:
    """The axis chain; with ``vary_delay`` its matrices are kept affine in 1/delay."""
    kw = dict(
        inversion_bandwidth=inversion_bandwidth, tau_believed=tau_believed, lead_time=lead_time
    )
    if vary_delay:
        b1, _ = _build_chain(design, sensors, basis, delay_param=1.0, **kw)
        b2, _ = _build_chain(design, sensors, basis, delay_param=0.5, **kw)
        # A(1/d) is affine: A(d=1) = A0 + A1, A(d=1/2) = A0 + 2 A1
        A1, B1 = b2.A - b1.A, b2.B - b1.B
        return _Chain(b1.A - A1, A1, b1.B - B1, B1, b1.C, b1.D, b1.outputs, True, (0,))
    blk, _ = _build_chain(design, sensors, basis, delay_param=None, **kw)
    Z = np.zeros_like(blk.A)
    return _Chain(blk.A, Z, blk.B, np.zeros_like(blk.B), blk.C, blk.D, blk.outputs, False, (0,))


# --------------------------------------------------------------------------------------------
# Channel coefficients and directions
# --------------------------------------------------------------------------------------------
def _check_design(design: Design) -> None:
    """Every design has a compensator (continuous or sampled; prescribed, eq21 or coupled)."""
    if not isinstance(design, Design):
        raise InputError("design", f"expected an amb_design.Design; got {type(design).__name__}")


def _check_affine(design: Design) -> None:
    """The scenario responses need the tilt affine in the gains: not so for the coupled base,
    whose compensator reads the base's rate, which the compensator's own torque moves."""
    _check_design(design)
    if design.base.model == "coupled":
        raise InputError(
            "base.model",
            "the robust design needs the tilt affine in the compensator gains, true for a "
            "prescribed base motion ('prescribed', 'eq21'); with 'coupled' the gyro reads the "
            "base's rate, which the compensator's own bearing torque moves (a feedback through "
            "the base): use feedforward_closed_loop to evaluate gains",
        )


def latency_samples(design: Design, gyro: bool = True) -> int:
    """Whole samples between a gyro sample and the amplifier command it makes (sampled design):
    the integrating gyro's period (1, with ``gyro``) plus the computation delay
    ``controller.delay_samples``. 0 for a continuous design."""
    if not design.controller.sampled:
        return 0
    return int(gyro) + int(design.controller.delay_samples)


@speed_checked()
def channel_vectors(
    design: Design,
    speed: float,
    sensors: SensorModel,
    basis: Sequence[str],
    axis: str,
    *,
    Jp: float | None = None,
    Jd: float | None = None,
) -> np.ndarray:
    """d_amp (counts) per unit basis signal: column k is channel ``basis[k]`` on ``axis``.

    The coefficients use the believed Jp, Jd and the estimated speed Omega*(1 + speed_error).
    Returns a (4, K) array (rows xu, xd, yu, yd). The basis signals already contain 1/Kw.
    """
    Jp = design.rotor.Jp if Jp is None else Jp
    Jd = design.rotor.Jd if Jd is None else Jd
    W = speed * (1.0 + sensors.speed_error)
    c_rate = Jp * W  # eq21: (Jp + Jd Jp/JD) W / (1 + Jd/JD) = Jp W
    c_acc = 0.0 if design.base.model == "eq21" else Jd
    if design.base.model == "coupled" and sensors.accel_source == "torque":
        # the base's acceleration from the commanded torque T: (JD + Jd) thetaddot = T - Jp W
        # thetadot (other axis) with the rotor held centred, so the prescribed-base torque
        # -W_beta = -Jp W thetadot_x + Jd thetaddot_y becomes
        # -Jp W JD/(JD + Jd) thetadot_x + Jd T_y/(JD + Jd)  (the accel signal is T/(JD + Jd))
        c_rate *= design.base.JD / (design.base.JD + Jd)
    T = torque_distribution(design)  # A per N m; the basis signals carry 1/Kw (counts/A)
    out = np.zeros((4, len(basis)))
    for k, b in enumerate(basis):
        fam, _ = BASIS[b]
        if fam == "rate":
            # M = -W_rate: axis x -> M_beta = -c*r_x ; axis y -> M_alpha = +c*r_y
            M = np.array([-c_rate, 0.0]) if axis == "x" else np.array([0.0, c_rate])
        else:
            # W_alpha = -Jd thetaddot_x -> M_alpha = +Jd a_x ; W_beta = -Jd a_y -> M_beta = +Jd a_y
            M = np.array([0.0, c_acc]) if axis == "x" else np.array([c_acc, 0.0])
        out[:, k] = T @ M
    return out


def _check_basis(basis: Sequence[str]) -> tuple[str, ...]:
    basis = tuple(basis)
    if not basis:
        raise InputError("basis", "expected at least one channel")
    bad = [b for b in basis if b not in BASIS]
    if bad:
        raise InputError("basis", f"unknown channel {bad[0]!r}; expected names from {list(BASIS)}")
    if len(set(basis)) != len(basis):
        raise InputError("basis", f"channels must be unique; got {list(basis)}")
    return basis


def _gains(design: Design, basis, gains, lam) -> np.ndarray:
    f = design.feedforward
    if gains is not None:
        if not isinstance(gains, Mapping):
            raise InputError("gains", f"expected a mapping channel -> gain; got {gains!r}")
        bad = [k for k in gains if k not in basis]
        if bad:
            raise InputError("gains", f"channel {bad[0]!r} not in basis {list(basis)}")
        return np.array([float(gains.get(b, 0.0)) for b in basis])
    lam = f.lam if lam is None else float(lam)
    g = {"rate": f.rate_gain, "accel": f.accel_gain}
    return np.array([lam * g.get(b, 0.0) for b in basis])


def _check_sensors(design: Design, sensors: SensorModel) -> None:
    coupled = design.base.model == "coupled"
    if sensors.accel_source == "torque" and not coupled:
        raise InputError(
            "accel_source", f"'torque' needs the coupled base; got base.model {design.base.model!r}"
        )
    if sensors.accel_source == "ideal" and coupled:
        raise InputError(
            "accel_source",
            "the coupled base's true acceleration is not a signal of the loop: use 'torque' (the "
            "attitude controller's torque) or 'filtered' (derivative of the gyro rate)",
        )


def software_chain(
    design: Design,
    sensors: SensorModel,
    basis: Sequence[str],
    *,
    inversion_bandwidth: float,
    lead_time: float,
):
    """The compensator's software of one axis, discretized as the controller is when the
    design is sampled: ``(A, B, C, D)`` from (gyro sample, acceleration input, bias) to the
    basis signals (counts per unit torque coefficient)."""
    blk, _ = _build_chain(
        design,
        sensors,
        basis,
        inversion_bandwidth=inversion_bandwidth,
        tau_believed=design.amplifier.time_constant,
        lead_time=lead_time,
        delay_param=None,
        gyro=False,
    )
    if not design.controller.sampled:
        return blk.A, blk.B, blk.C, blk.D
    from ..model.chain import discretize_filter

    return discretize_filter(design, blk.A, blk.B, blk.C, blk.D)


def sampled_gyro(sensors: SensorModel, Ts: float, delay=None):
    """The gyro of one axis in a sampled loop, without the scale factor: ``(A, B, C, D,
    shift)``, a discrete system at ``Ts`` from the held inputs (period-mean rate, period-mean
    acceleration) to the gyro output, and ``shift`` whole samples of pure delay to add.

    The delay ``d = (shift + f) Ts`` is exact: ``shift`` whole samples, and the fraction ``f``
    by the mean of the delayed rate over each period, which for a rate linear in each period
    is ``(1 - f) (rbar[k] - f Ts a[k]/2) + f (rbar[k-1] + (1 - f) Ts a[k-1]/2)`` (one state).
    The lag (bandwidth) is the ZOH equivalent of ``wg/(s + wg)`` driven by that held signal.
    ``delay`` (s): the sensor model's by default; an array gives ``B (S, g, 2)``,
    ``D (S, 1, 2)`` and ``shift (S,)`` for each delay (``A`` and ``C`` are the same for all).
    """
    from ..model.propagate import discretize

    d = np.asarray(sensors.gyro_delay if delay is None else delay, float)
    shift = np.floor(d / Ts + 1e-9).astype(int)
    f = np.clip(d / Ts - shift, 0.0, 1.0)[..., None, None]
    # fractional delay: y = c0 u + w, w+ = c1 u, u = (rbar, a)
    c0 = np.concatenate([1.0 - f, -(1.0 - f) * f * Ts / 2], axis=-1)
    c1 = np.concatenate([f, f * (1.0 - f) * Ts / 2], axis=-1)
    if math.isfinite(sensors.gyro_bandwidth):
        wg = sensors.gyro_bandwidth
        Pl, Gl, _ = discretize(np.array([[-wg]]), np.array([[wg]]), Ts, "zoh")
        # states (w, lag): lag+ = Pl lag + Gl (c0 u + w); output: lag
        A = np.array([[0.0, 0.0], [Gl[0, 0], Pl[0, 0]]])
        B = np.concatenate([c1, Gl[0, 0] * c0], axis=-2)
        C = np.array([[0.0, 1.0]])
        D = np.zeros_like(c0)
    else:
        A, B, C, D = np.zeros((1, 1)), c1, np.ones((1, 1)), c0
    if d.ndim == 0:
        return A, B, C, D, int(shift)
    return A, B, C, D, shift


def _sampled_axis(design, sensors, basis, *, inversion_bandwidth, lead_time, gyro=True):
    """One axis of the sampled compensator without its pure delays: ``(A, B, C, D, shift)``
    from (held base rate, held acceleration or the coupled base's torque-acceleration, bias)
    to the basis signals, and the gyro's whole samples of delay. The gyro
    (:func:`sampled_gyro`) sees the held inputs; the software reads its output. ``gyro=False``:
    the rate input is the gyro sample itself."""
    As, Bs, Cs, Ds = software_chain(
        design, sensors, basis, inversion_bandwidth=inversion_bandwidth, lead_time=lead_time
    )
    if not gyro:
        return As, Bs, Cs, Ds, 0
    Ag, Bg, Cg, Dg, shift = sampled_gyro(sensors, design.controller.Ts)
    Bg, Dg = Bg * sensors.gyro_scale, Dg * sensors.gyro_scale
    ng, ns = Ag.shape[0], As.shape[0]
    A = np.zeros((ng + ns, ng + ns))
    A[:ng, :ng] = Ag
    A[ng:, :ng] = Bs[:, [0]] @ Cg
    A[ng:, ng:] = As
    B = np.zeros((ng + ns, 3))
    B[:ng, :2] = Bg
    B[ng:, :2] = Bs[:, [0]] @ Dg
    B[ng:, 1:] += Bs[:, 1:]
    C = np.hstack([Ds[:, [0]] @ Cg, Cs])
    D = np.zeros((Ds.shape[0], 3))
    D[:, :2] = Ds[:, [0]] @ Dg
    D[:, 1:] += Ds[:, 1:]
    return A, B, C, D, shift


def _compensator(
    design: Design,
    speed: float,
    g: np.ndarray,
    basis,
    sensors: SensorModel,
    wb: float,
    lead_time: float,
    *,
    gyro: bool = True,
) -> ct.StateSpace:
    """Assemble the two axes, the channel vectors and (sampled) the latency register."""
    coupled = design.base.model == "coupled"
    shift = 0
    if design.controller.sampled:
        A, B, C, D, shift = _sampled_axis(
            design, sensors, basis, inversion_bandwidth=wb, lead_time=lead_time, gyro=gyro
        )
    else:
        if not gyro:
            sensors = dataclasses.replace(sensors, gyro_bandwidth=math.inf, gyro_delay=0.0)
        ch = _chain(
            design,
            sensors,
            basis,
            inversion_bandwidth=wb,
            tau_believed=design.amplifier.time_constant,
            lead_time=lead_time,
        )
        A, B, C, D = ch.at(sensors.gyro_delay, sensors.gyro_scale if gyro else 1.0)
    n = A.shape[0]
    # compensator inputs; per axis the chain's (rate, acceleration, bias) come from them
    second = "attitude_torque" if coupled else "thetaddot"
    inputs = [
        "thetadot_x",
        "thetadot_y",
        f"{second}_x",
        f"{second}_y",
        "gyro_bias_x",
        "gyro_bias_y",
    ]
    acc_gain = 1.0 / (design.base.JD + design.rotor.Jd) if coupled else 1.0
    Ab = np.block([[A, np.zeros((n, n))], [np.zeros((n, n)), A]])
    Bx = np.zeros((2 * n, 6))
    Bx[:n, [0, 2, 4]] = B * [1.0, acc_gain, 1.0]
    Bx[n:, [1, 3, 5]] = B * [1.0, acc_gain, 1.0]
    Cc = np.zeros((4, 2 * n))
    Dc = np.zeros((4, 6))
    for ax, sl, cols in (("x", slice(0, n), [0, 2, 4]), ("y", slice(n, 2 * n), [1, 3, 5])):
        V = channel_vectors(design, speed, sensors, basis, ax) * g  # (4, K)
        Cc[:, sl] = V @ C
        Dc[:, cols] = V @ D * [1.0, acc_gain, 1.0]
    states = [f"ff_{ax}_{k}" for ax in ("x", "y") for k in range(n)]
    dt = design.controller.Ts if design.controller.sampled else 0
    lat = latency_samples(design, gyro) + shift
    if lat:
        # d_amp[k] = u[k - lat]: a shift register per output
        m = 4 * lat
        Ar = np.zeros((m, m))
        for j in range(1, lat):
            Ar[4 * j : 4 * j + 4, 4 * (j - 1) : 4 * j] = np.eye(4)
        nn = 2 * n
        A2 = np.block([[Ab, np.zeros((nn, m))], [np.zeros((m, nn)), Ar]])
        A2[nn : nn + 4, :nn] = Cc
        B2 = np.vstack([Bx, np.zeros((m, 6))])
        B2[nn : nn + 4] = Dc
        C2 = np.zeros((4, nn + m))
        C2[:, nn + m - 4 :] = np.eye(4)
        Ab, Bx, Cc, Dc = A2, B2, C2, np.zeros((4, 6))
        states += [f"ff_latency_{c}_{j}" for j in range(lat) for c in CHANNELS]
    return ct.ss(
        Ab,
        Bx,
        Cc,
        Dc,
        dt,
        inputs=inputs,
        outputs=[f"d_amp_{c}" for c in CHANNELS],
        states=states,
        name="feedforward",
    )


@speed_checked()
def feedforward_compensator(
    design: Design,
    speed: float | None = None,
    *,
    lam: float | None = None,
    gains: Mapping[str, float] | None = None,
    basis: Sequence[str] = ("rate", "accel"),
    sensors: SensorModel | None = None,
    inversion_bandwidth: float | None = None,
    lead_time: float = 1e-3,
) -> ct.StateSpace:
    """The feedforward compensator as a python-control system with named signals.

    Continuous design: a continuous system. Sampled design (``controller.Ts > 0``): a discrete
    system at ``Ts`` that runs in the controller's loop. The gyro (scale, lag, Padé delay)
    sees the base rate held over each period (the sampled loop's input convention) and
    delivers at each sample the rate of the period just ended (an integrating gyro's angle
    increment over ``Ts``: one sample of latency); the software (filtered derivative,
    amplifier inverse, lead terms) is discretized as the controller is
    (``controller.discretization``); its command waits ``controller.delay_samples`` samples of
    computation delay, like the controller's, and is held by the DAC (the loop's ``d_amp``
    input is held). Coupled base: the acceleration channel takes the attitude torque the
    attitude controller commands (``accel_source="torque"``, the default there), see the
    module docstring.

    Parameters
    ----------
    design : Design
        The *believed* design: Jp, Jd, Ki, Kw, tau_w, l_mu, l_md are taken from it.
    speed : float, optional
        Rotor speed (rad/s) the compensator believes before the estimate error; the design's
        nominal speed by default.
    lam : float, optional
        Compensation factor lambda; ``design.feedforward.lam`` by default. The channel gains
        are ``lam*rate_gain`` and ``lam*accel_gain`` (``design.feedforward``).
    gains : mapping, optional
        Explicit gain per basis channel (overrides ``lam``).
    basis : sequence of str
        Channels, from :data:`BASIS`: ``("rate", "accel")`` is the seed's compensator.
    sensors : SensorModel, optional
        Measurement model; :func:`sensor_model` of the design by default.
    inversion_bandwidth : float, optional
        Bandwidth of the amplifier inverse (rad/s); ``inf`` for the static inverse 1/Kw.
    lead_time : float
        Time scale of the lead channels (s).

    Returns
    -------
    control.StateSpace
        Inputs ``thetadot_x, thetadot_y`` (rad/s, true base rates), ``thetaddot_x,
        thetaddot_y`` (rad/s^2, used by ``accel_source="ideal"``; for the coupled base
        ``attitude_torque_x, attitude_torque_y``, N m, the torque the attitude controller
        commands), ``gyro_bias_x, gyro_bias_y`` (rad/s, feed the bias as a constant). Outputs
        ``d_amp_xu ... d_amp_yd`` (counts). Discrete with ``dt = Ts`` for a sampled design.

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design()
    >>> K = feedforward_compensator(d, lam=1.0)
    >>> K.output_labels
    ['d_amp_xu', 'd_amp_xd', 'd_amp_yu', 'd_amp_yd']
    >>> # static gain from the rate about x to the upper-x amplifier (counts per rad/s):
    >>> round(float(K.dcgain()[0, 0]))     # -Jp*Omega/((l_mu + l_md)*Ki*Kw)
    -77776
    >>> Kd = feedforward_compensator(d.updated({"controller.Ts": 1e-4}), lam=1.0)
    >>> Kd.dt, round(float(Kd.dcgain()[0, 0]))    # the same static gain, sampled
    (0.0001, -77776)
    """
    _check_design(design)
    basis = _check_basis(basis)
    speed = design.speed.nominal if speed is None else float(speed)
    sensors = sensor_model(design) if sensors is None else sensors
    _check_sensors(design, sensors)
    wb = (
        design.feedforward.inversion_bandwidth
        if inversion_bandwidth is None
        else float(inversion_bandwidth)
    )
    if not wb > 0:
        raise InputError("inversion_bandwidth", f"must be > 0 rad/s; got {wb!r}")
    g = _gains(design, basis, gains, lam)
    return _compensator(design, speed, g, basis, sensors, wb, lead_time)


def _attitude_torque(design: Design, outputs, inputs):
    """The torque the attitude controller commands, per axis, as weights on the coupled loop's
    outputs and inputs: ``base_torque + Jt (wn^2 (theta_cmd - theta) - 2 zeta wn thetadot)``,
    ``Jt = JD + Jd`` (the PD loop of :func:`amb_design.mechanical_model`)."""
    b = design.base
    wn, z = b.attitude_bandwidth, b.attitude_damping
    Jt = b.JD + design.rotor.Jd
    out = {}
    for a in ("x", "y"):
        wo = np.zeros(len(outputs))
        wi = np.zeros(len(inputs))
        wi[inputs.index(f"base_torque_{a}")] = 1.0
        if wn > 0:
            wi[inputs.index(f"theta_cmd_{a}")] = Jt * wn**2
            wo[outputs.index(f"theta_{a}")] = -Jt * wn**2
            wo[outputs.index(f"thetadot_{a}")] = -2 * z * wn * Jt
        out[a] = (wo, wi)
    return out


@speed_checked()
def feedforward_closed_loop(
    design: Design,
    speed: float,
    compensator: ct.StateSpace | None = None,
    *,
    true_design: Design | None = None,
    controller: ct.LTI | None = None,
    **compensator_kw,
) -> ct.StateSpace:
    """The closed loop with the feedforward wired into the amplifier inputs.

    Prescribed and eq21 base: a cascade (the compensator reads the base motion, an input of
    the loop). Coupled base: a feedback through the base: the compensator's gyro reads the
    loop's ``thetadot_x/y`` outputs and its ``attitude_torque_x/y`` inputs are the torque the
    attitude controller commands (the ``base_torque`` input plus, with an attitude loop, its
    PD torque on the base's angle and rate). Sampled design: the discrete loop at ``Ts``
    (discrete compensator, :func:`feedforward_compensator`).

    Parameters
    ----------
    design : Design
        Believed design (builds the compensator when ``compensator`` is None).
    speed : float
        True rotor speed (rad/s) of the plant; the compensator's belief is ``compensator_kw``'s
        ``speed`` (default: the same speed).
    compensator : control.StateSpace, optional
        From :func:`feedforward_compensator`; built from ``design`` and ``compensator_kw`` if
        None.
    true_design : Design, optional
        The true plant (``design.with_params(...)``); ``design`` by default.
    controller : control.LTI, optional
        Levitation controller passed to :func:`amb_design.closed_loop`.

    Returns
    -------
    control.StateSpace
        The closed loop's inputs (``d_amp_*`` still available, added to the feedforward) plus
        ``gyro_bias_x, gyro_bias_y``; its outputs plus ``ff_xu ... ff_yd`` (feedforward counts).

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design()
    >>> sys = feedforward_closed_loop(d, d.speed.nominal, lam=1.0)
    >>> "ff_xu" in sys.output_labels and "gyro_bias_x" in sys.input_labels
    True
    """
    from ..model import closed_loop

    _check_design(design)
    true_design = design if true_design is None else true_design
    _check_design(true_design)
    if (true_design.base.model == "coupled") != (design.base.model == "coupled") or (
        true_design.controller.sampled != design.controller.sampled
    ):
        raise InputError(
            "true_design", "the true plant must have the believed design's base model and Ts"
        )
    if compensator is None:
        compensator_kw.setdefault("speed", speed)
        compensator = feedforward_compensator(design, **compensator_kw)
    elif compensator_kw:
        raise InputError(
            sorted(compensator_kw)[0], "compensator options given together with a compensator"
        )
    cl = closed_loop(true_design, speed, controller)
    K = compensator
    dt = cl.dt
    if bool(dt) != bool(K.dt) or (dt and not math.isclose(float(K.dt), float(dt))):
        raise InputError(
            "compensator", f"the compensator's dt = {K.dt} s differs from the loop's {dt} s"
        )
    ci, co = list(cl.input_labels), list(cl.output_labels)
    ki = list(K.input_labels)
    extra = [n for n in ki if n not in ci and not n.startswith("attitude_torque")]
    if design.base.model == "coupled":
        extra = [n for n in extra if not n.startswith("thetadot")]
    inputs = ci + extra
    m = len(inputs)
    nc = cl.nstates
    Ac, Bc, Cc, Dc = (np.asarray(M, float) for M in (cl.A, cl.B, cl.C, cl.D))
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (K.A, K.B, K.C, K.D))
    # K.u = Sx x_loop + Sk w   (w: the closed loop's inputs)
    Sk = np.zeros((len(ki), m))
    Sx = np.zeros((len(ki), nc))
    tq = _attitude_torque(true_design, co, ci) if design.base.model == "coupled" else {}
    for r, nme in enumerate(ki):
        if nme.startswith("attitude_torque"):
            wo, wi = tq[nme[-1]]
            Sx[r] = wo @ Cc
            Sk[r, : len(ci)] = wi + wo @ Dc
        elif design.base.model == "coupled" and nme.startswith("thetadot"):
            Sx[r] = Cc[co.index(nme)]
            Sk[r, : len(ci)] = Dc[co.index(nme)]
        else:
            Sk[r, inputs.index(nme)] = 1.0
    Sc = np.zeros((len(ci), m))
    Sc[:, : len(ci)] = np.eye(len(ci))
    damp = [ci.index(f"d_amp_{c}") for c in CHANNELS]
    Bd, Dd = Bc[:, damp], Dc[:, damp]
    if tq:  # the compensator reads loop outputs: none may feed through from d_amp
        used = [co.index(f"{q}_{a}") for q in ("theta", "thetadot") for a in ("x", "y")]
        if np.any(Dd[used]):  # pragma: no cover - the plant has no such feedthrough
            raise RuntimeError("base outputs feed through from d_amp: model structure changed")
    A = np.block([[Ac + Bd @ Dk @ Sx, Bd @ Ck], [Bk @ Sx, Ak]])
    B = np.vstack([Bc @ Sc + Bd @ Dk @ Sk, Bk @ Sk])
    C = np.vstack(
        [
            np.hstack([Cc + Dd @ Dk @ Sx, Dd @ Ck]),
            np.hstack([Dk @ Sx, Ck]),
        ]
    )
    D = np.vstack([Dc @ Sc + Dd @ Dk @ Sk, Dk @ Sk])
    return ct.ss(
        A,
        B,
        C,
        D,
        dt,
        inputs=inputs,
        outputs=co + [f"ff_{c}" for c in CHANNELS],
        states=list(cl.state_labels) + list(K.state_labels),
        name="closed_loop_ff",
    )


@short_repr
@dataclass(frozen=True)
class CoupledResponse:
    """The coupled base's maneuver with the feedforward, from the exact closed loop.

    Attributes
    ----------
    t : (N,) ndarray
        s.
    tilt : (N, 2) ndarray
        beta, alpha (rad), the rotor relative to the base.
    current : (N, 4) ndarray
        Control currents (A).
    base_rate : (N, 2) ndarray
        The base's body rates (rad/s): the maneuver is a torque or attitude command.
    lam : float or None
    gains : dict
    """

    t: np.ndarray
    tilt: np.ndarray
    current: np.ndarray
    base_rate: np.ndarray
    lam: float | None
    gains: dict

    @property
    def peak_tilt(self) -> float:
        """Peak |tilt| (rad) over both axes."""
        return float(np.abs(self.tilt).max())

    @property
    def peak_current(self) -> float:
        """Peak |control current| (A)."""
        return float(np.abs(self.current).max())

    def plot(self, ax=None):
        """Tilt (deg) against time. Returns the Figure."""
        import matplotlib.pyplot as plt

        fig = plt.figure() if ax is None else ax.figure
        ax = fig.add_subplot() if ax is None else ax
        ax.plot(self.t, np.degrees(self.tilt[:, 0]), label="beta")
        ax.plot(self.t, np.degrees(self.tilt[:, 1]), label="alpha")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tilt (deg)")
        ax.legend(loc="best")
        return fig


def coupled_response(
    design: Design,
    profile,
    *,
    lam: float | None = None,
    gains: Mapping[str, float] | None = None,
    speed: float | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    **compensator_kw,
) -> CoupledResponse:
    """A maneuver of the coupled base with the feedforward, simulated exactly.

    The maneuver is a command, as in :func:`amb_design.simulate`: the attitude command
    ``theta_cmd = profile angle`` with an attitude loop (``base.attitude_bandwidth > 0``),
    else the base torque ``(JD + Jd) * thetaddot``. The compensator reads the base's rate
    (the loop's output) and the attitude torque (:func:`feedforward_closed_loop`).

    Parameters
    ----------
    design : Design
        Coupled base (``base.model = "coupled"``), continuous or sampled.
    profile : RateProfile
    lam, gains, **compensator_kw
        As :func:`feedforward_compensator`.
    speed : float, optional
        rad/s; nominal by default.
    dt : float, optional
        Output step (s): 1 ms, or ``Ts`` for a sampled design.
    t_end : float, optional
        s; the profile's duration + 2 s by default.

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design().updated({"base.model": "coupled"})
    >>> r0 = coupled_response(d, amb.maneuver_A("x", start=0.5, reverse=6.5), lam=0.0)
    >>> r1 = coupled_response(d, amb.maneuver_A("x", start=0.5, reverse=6.5), lam=1.0)
    >>> bool(r1.peak_tilt < 1e-3 * r0.peak_tilt)
    True
    """
    from ..model import simulate_lti

    if design.base.model != "coupled":
        raise InputError(
            "base.model", f"expected the coupled base; got {design.base.model!r} (use simulate)"
        )
    W = design.speed.nominal if speed is None else float(speed)
    sampled = design.controller.sampled
    h = design.controller.Ts if sampled else (1e-3 if dt is None else float(dt))
    if sampled and dt is not None and not math.isclose(dt, h):
        raise InputError("dt", f"a sampled design runs at Ts = {h} s; got {dt}")
    if not (h > 0 and math.isfinite(h)):
        raise InputError("dt", f"expected a step > 0 s; got {dt!r}")
    t_end = profile.duration + 2.0 if t_end is None else float(t_end)
    N = round(t_end / h) + 1
    t = np.arange(N) * h
    S = feedforward_closed_loop(design, W, lam=lam, gains=gains, **compensator_kw)
    ins, outs = list(S.input_labels), list(S.output_labels)
    u = np.zeros((N, len(ins)))
    holds = ["zoh"] * len(ins)
    if design.base.attitude_bandwidth > 0:
        ang = profile.angle(t)
        for j, a in enumerate("xy"):
            u[:, ins.index(f"theta_cmd_{a}")] = ang[:, j]
            holds[ins.index(f"theta_cmd_{a}")] = "foh"
    else:
        rate = profile.rate(t)
        acc = np.zeros_like(rate)
        acc[:-1] = np.diff(rate, axis=0) / h
        Jt = design.base.JD + design.rotor.Jd
        for j, a in enumerate("xy"):
            u[:, ins.index(f"base_torque_{a}")] = Jt * acc[:, j]
    u[:, ins.index("gyro_bias_x")] = design.feedforward.gyro_bias
    u[:, ins.index("gyro_bias_y")] = design.feedforward.gyro_bias
    rows = [outs.index(o) for o in ("beta", "alpha", *(f"i_{c}" for c in CHANNELS))]
    rows += [outs.index("thetadot_x"), outs.index("thetadot_y")]
    A, B, C, D = (np.asarray(M, float) for M in (S.A, S.B, S.C, S.D))
    y = simulate_lti(A, B, C[rows], D[rows], t, u, method=holds, dt=h if sampled else 0.0)
    g = dict(zip(("rate", "accel"), _gains(design, ("rate", "accel"), gains, lam), strict=True))
    return CoupledResponse(
        t, y[:, :2], y[:, 2:6], y[:, 6:8], None if gains is not None else lam, gains or g
    )
