"""The validated, immutable design of a magnetically suspended flywheel.

A design file is TOML. Inside the toolkit every quantity is SI (m, kg, s, A, N, rad);
edge units appear only in the file, and only where a key's suffix says so
(``_rpm``, ``_deg``, ``_um``, ``_hz``). :func:`load_design` reads a file or a built-in preset,
validates everything *before* anything is computed, and returns a frozen :class:`Design`.

Bounds
------
Every file is answered with a :class:`~amb_design.errors.DesignError` naming the field, or
accepted. Beyond types and signs, the loader refuses up front what the evaluation could not
finish in bounded time and memory, and the unit slips a number alone gives away:

* the file: at most 1 MiB, tables and arrays nested at most 8 deep, strings at most 10 000
  characters (``name`` at most 200, without control characters or bidirectional overrides:
  it names folders and appears in logs and CI reports), arrays and tables at most 1000
  entries;
* every number finite and at most 1e12 in magnitude in its key's unit, a positive physical
  parameter (mass, inertia, stiffness, gain, time constant, ...) at least 1e-12: products of
  a dozen parameters stay far inside floating point;
* ``controller.Ts`` 0 (continuous) or 0.1 us to 10 ms: below, no controller runs (and the
  discretization loses the plant's dynamics to rounding); above 10 ms it is taken for a unit
  slip ("controller.Ts: expects seconds"). A sampled maneuver run holds one sample per ``Ts``
  and is bounded by the run's sample limit below (22 s at 10 us are 2.2 million samples,
  about 1.2 GB; at 1 us a run is refused);
* ``controller.delay_samples`` at most 20 and ``delay_samples * Ts`` at most 10 ms;
  ``controller.delay`` at most 10 ms; ``controller.pade_order`` 1 to 10 (4 states per order;
  higher-order Pade coefficients lose all accuracy in floating point);
* ``speed.max_rpm`` at most 200 000 rpm (the nutation frequency and so the time step of the
  maneuver runs scale with speed);
* ``feedforward.n_scenarios`` at most 5 000 (the robust lambda's scenario set: 20 000 took
  3.8 GB and 56 s), ``feedforward.n_certify`` at most 50 000 (the certification set: 200 000
  took 3.9 GB and over 200 s), ``feedforward.seed`` 0 to 2**63 - 1;
* the ``[uncertainty]`` box keeps every parameter it scales inside the same bounds at both
  ends of its range (``controller.delay`` plus the box's largest delay at most 10 ms);
* unit slips: ``bearings.clearance_um`` 1 um to 10 mm ("expects micrometres"), ``sensors.ks``
  at least 100 V/m = 0.1 V/mm ("expects V/m": 8 V/mm is 8000 V/m), distances
  ``l_mu, l_md, l_su, l_sd, unbalance_radius`` at most 5 m ("expects metres"),
  ``amplifier.time_constant`` at most 0.1 s and ``feedforward.gyro_delay`` at most 1 s
  ("expects seconds"); a delay range in ``[uncertainty]`` at most 10 ms, in
  ``[feedforward.mismatch]`` (``gyro_delay``) at most 1 s; factor ranges at most 1000.

The maneuver runs themselves refuse more than ``amb_design.maneuver.response.MAX_SAMPLES``
output samples (a continuous design whose fastest lightly damped mode would need a finer step).

Examples
--------
>>> import amb_design as amb
>>> d = amb.load_design("seed_table1")
>>> d.rotor.Jp, d.bearings.clearance
(0.0458, 0.00025)
>>> round(d.speed.nominal, 3)          # rad/s
314.159
>>> d2 = d.updated({"controller.kP": 20.0})
>>> d2.controller.channels[0].kP
20.0
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import math
import numbers
import os
import re
import tomllib
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import DesignError

__all__ = [
    "CHANNELS",
    "UNCERTAIN_PARAMETERS",
    "Amplifier",
    "Base",
    "Bearings",
    "BoxGates",
    "Controller",
    "CrossGains",
    "Design",
    "Feedforward",
    "GainSchedule",
    "Gates",
    "Limits",
    "Notch",
    "PIDGains",
    "Rotor",
    "RunoutLine",
    "Sensors",
    "SpeedRange",
    "Unbalance",
    "design_from_dict",
    "design_text",
    "dump_design",
    "list_presets",
    "load_design",
    "zone_margins",
]

#: Bearing channels, in the order used by every 4-vector of the toolkit.
CHANNELS = ("xu", "xd", "yu", "yd")

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm

#: Bounds the loader enforces (see the module docstring for why each is what it is).
MAX_FILE_BYTES = 1 << 20
MAX_DEPTH = 8
MAX_ENTRIES = 1000
MAX_STRING = 10_000
MAX_NAME = 200
MAX_MAGNITUDE = 1e12
MIN_MAGNITUDE = 1e-12
MIN_TS = 1e-7  # s
MAX_TS = 1e-2  # s
MAX_DELAY = 1e-2  # s, controller.delay and delay_samples * Ts
MAX_DELAY_SAMPLES = 20
MAX_PADE_ORDER = 10
MAX_SPEED_RPM = 200_000.0
MAX_N_SCENARIOS = 5_000
MAX_N_CERTIFY = 50_000
MAX_SEED = 2**63 - 1
MIN_CLEARANCE_UM, MAX_CLEARANCE_UM = 1.0, 10_000.0
MAX_DISTANCE = 5.0  # m
#: V/m: the least sensor sensitivity taken for V/m. Displacement sensors of magnetic bearings
#: give about 1-20 V/mm (1000-20 000 V/m; the seed's eddy-current sensor 8 V/mm); below
#: 0.1 V/mm a clearance of 0.25 mm would span 25 mV, so a smaller number is V/mm written as V/m.
MIN_KS = 100.0
MAX_AMP_TIME_CONSTANT = 0.1  # s
MAX_GYRO_DELAY = 1.0  # s
MANEUVER_NAMES = ("A", "B")
MAX_HARMONIC = 10  # highest runout or notch harmonic (n x rotor speed)
MAX_NOTCH_HARMONICS = 4  # each harmonic adds 8 filter states
MAX_NOTCH_GAIN = 1e4  # 1/s: a notch whose poles decay in 0.1 ms is no notch
MAX_SCHEDULE_POINTS = 64
MAX_CONTROLLER_STATES = 40  # states of a user (ss/tf) controller over the four channels
MAX_RUNOUT_UM = 10_000.0
NOTCH_PLACEMENTS = ("series", "parallel")
NOTCH_SCHEDULES = ("inverse", "diagonal")
#: The synchronous-response gates of ``[gates]`` and the unit each is given in.
SYNC_GATE_KEYS = {
    "max_sync_displacement_fraction": "of clearance",
    "max_sync_current_fraction": "of linear range",
    "max_maneuver_sync_current_fraction": "of linear range",
}

BASE_MODELS = ("prescribed", "eq21", "coupled")

#: Parameters an uncertainty box or mismatch set may vary. Multiplicative ranges are factors
#: of the nominal value ([0.9, 1.1] is +-10 %); ``delay`` is absolute, in seconds, an extra
#: loop delay between controller and amplifier.
UNCERTAIN_PARAMETERS = {
    "Ki": "bearings.Ki (factor)",
    "Kh": "bearings.Kh (factor)",
    "Jp": "rotor.Jp (factor)",
    "Jd": "rotor.Jd (factor)",
    "mass": "rotor.mass (factor)",
    "ks": "sensors.ks (factor)",
    "amp_gain": "amplifier.gain (factor)",
    "amp_time_constant": "amplifier.time_constant (factor)",
    "delay": "extra loop delay (s, absolute)",
}


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rotor:
    """Rigid rotor.

    Attributes
    ----------
    mass : float
        Rotor mass (kg).
    Jp : float
        Polar moment of inertia (kg m^2).
    Jd : float
        Transverse (equatorial) moment of inertia about the centre (kg m^2).
    unbalance_mass, unbalance_radius, unbalance_phase : float
        Unbalance mass (kg), its radius (m) and phase (rad). Listed by the seed, unused by
        the base-motion analyses.
    """

    mass: float
    Jp: float
    Jd: float
    unbalance_mass: float = 0.0
    unbalance_radius: float = 0.0
    unbalance_phase: float = 0.0


@dataclass(frozen=True)
class Bearings:
    """Radial magnetic bearings, linearized: force = Ki*i + Kh*x per bearing axis.

    Attributes
    ----------
    Ki : tuple of 4 float
        Current stiffness per channel (xu, xd, yu, yd) (N/A).
    Kh : tuple of 4 float
        Displacement (negative) stiffness per channel (N/m), entered positive.
    l_mu, l_md : float
        Distances of the upper and lower bearing from the rotor centre (m), both > 0.
    clearance : float
        Backup-bearing radial clearance (m).
    bias_current : float
        Bias current per coil (A).
    max_current : float
        Maximum coil current, bias plus control (A).
    """

    Ki: tuple[float, float, float, float]
    Kh: tuple[float, float, float, float]
    l_mu: float
    l_md: float
    clearance: float
    bias_current: float
    max_current: float


@dataclass(frozen=True)
class Sensors:
    """Displacement sensors and ADC.

    Attributes
    ----------
    ks : float
        Sensor sensitivity (V/m).
    l_su, l_sd : float
        Distances of the upper and lower sensor planes from the rotor centre (m), both > 0.
    adc_gain : float
        Sampling gain (counts/V).
    """

    ks: float
    l_su: float
    l_sd: float
    adc_gain: float


@dataclass(frozen=True)
class Amplifier:
    """Power amplifier Kw/(tau_w s + 1).

    Attributes
    ----------
    gain : float
        Gain from controller output to coil current (A/count).
    time_constant : float
        First-order time constant (s).
    """

    gain: float
    time_constant: float


@dataclass(frozen=True)
class PIDGains:
    """One channel's PID on ADC counts: u = -(kP + kI/s + kD*N*s/(s+N)) * counts.

    Attributes
    ----------
    kP : float
        Proportional gain (counts/count).
    kI : float
        Integral gain (1/s).
    kD : float
        Derivative gain (s).
    N : float
        Incomplete-derivative filter corner (rad/s).
    """

    kP: float
    kI: float
    kD: float
    N: float


@dataclass(frozen=True)
class CrossGains:
    """Speed-scaled cross-feedback between the two tilt channels (``[controller.cross]``).

    With the differential errors ``e_tx = (e_xu - e_xd)/2`` and ``e_ty = (e_yu - e_yd)/2``
    (counts) and ``D(s) = N s/(s + N)``, the controller adds to its output v (u = -v)::

        c_x = -W (kP e_ty + kD D(s) e_ty),   c_y = +W (kP e_tx + kD D(s) e_tx)
        v_xu += c_x,  v_xd -= c_x,  v_yu += c_y,  v_yd -= c_y

    with W the signed rotor speed (rad/s). Sign convention: the overall minus on ``c_x`` makes
    a POSITIVE ``kD`` counteract the gyroscopic coupling ``Jp W`` of the tilt equations
    (``Jd beta'' - Jp W alpha' = M_beta``, ``Jd alpha'' + Jp W beta' = M_alpha``): with
    positive chain gains the cross moment is ``M_beta = -k kD W alpha'``, ``M_alpha = +k kD W
    beta'`` with ``k = Ki Kw ks Kad (l_su + l_sd)/2 (l_mu + l_md)`` (static approximation of
    the amplifier and the filter), so ``kD = Jp/k`` cancels the gyroscopic moment.

    Attributes
    ----------
    kP : float
        Cross proportional gain (s/rad: counts of command per count of differential error,
        per rad/s of speed).
    kD : float
        Cross derivative gain (s^2/rad).
    N : float
        Corner of the cross derivative filter (rad/s).
    """

    kP: float
    kD: float
    N: float


#: Gains a ``[controller.schedule]`` may list.
SCHEDULE_GAINS = ("kP", "kI", "kD", "cross_kP", "cross_kD")


@dataclass(frozen=True)
class GainSchedule:
    """PID gains piecewise linear in the rotor speed (``[controller.schedule]``).

    Between consecutive breakpoints a scheduled gain is linear in the signed speed W, below
    the first and above the last it is constant; it is shared by all four channels and
    replaces the constant gain of the same name.

    Attributes
    ----------
    speeds : tuple of float
        Breakpoints (rad/s), strictly increasing, at least 2 (``speed_rpm`` in the file).
    gains : tuple of (str, tuple of float)
        ``(name, values)`` per scheduled gain (names of ``SCHEDULE_GAINS``), one value per
        breakpoint, in the gain's unit.
    """

    speeds: tuple[float, ...]
    gains: tuple[tuple[str, tuple[float, ...]], ...]

    def has(self, name: str) -> bool:
        """True when gain ``name`` is scheduled."""
        return any(n == name for n, _ in self.gains)

    def values(self, name: str) -> tuple[float, ...]:
        """The breakpoint values of gain ``name``."""
        return dict(self.gains)[name]

    def segment(self, speed: float) -> int:
        """The speed band holding ``speed`` (rad/s): 0 below the first breakpoint, k on
        ``[speeds[k-1], speeds[k])``, ``len(speeds)`` from the last on."""
        return sum(1 for s in self.speeds if speed >= s)

    def value(self, name: str, speed: float, segment: int | None = None) -> float:
        """Gain ``name`` at ``speed`` (rad/s); with ``segment``, the affine formula of that
        band extended to ``speed`` (how the closed loop's affine parts are assembled)."""
        v, sp = self.values(name), self.speeds
        k = self.segment(speed) if segment is None else segment
        if k <= 0:
            return v[0]
        if k >= len(sp):
            return v[-1]
        t = (speed - sp[k - 1]) / (sp[k] - sp[k - 1])
        return v[k - 1] + t * (v[k] - v[k - 1])


@dataclass(frozen=True)
class Controller:
    """The levitation controller.

    Attributes
    ----------
    type : str
        ``"pid"`` (decentralized PID, one per channel; optional cross-feedback and gain
        schedule), ``"ss"`` (a user state space) or ``"tf"`` (a user transfer function per
        channel).
    channels : tuple of 4 PIDGains
        PID gains for xu, xd, yu, yd (a scheduled gain at its value at 0 rpm); empty for
        ``ss`` and ``tf``.
    Ts : float
        Sampling period (s); 0 for a continuous-time controller.
    delay_samples : int
        Computation delay in whole samples (used when Ts > 0).
    delay : float
        Continuous extra loop delay between controller and amplifier (s), modelled by a Padé
        approximant of order ``pade_order``. 0 for none.
    pade_order : int
        Order of that approximant.
    discretization : str
        How the PID is turned into a discrete controller when Ts > 0: ``"tustin"``,
        ``"zoh"`` or ``"backward"`` (backward Euler).
    cross : CrossGains or None
        Speed-scaled tilt cross-feedback (``[controller.cross]``, pid only).
    schedule : GainSchedule or None
        Gains scheduled over speed (``[controller.schedule]``, pid only).
    ss : tuple (A, B, C, D) of tuples of tuples, or None
        ``type = "ss"``: continuous-time, counts -> counts, u = -K e; SISO (used on every
        channel) or 4x4 (inputs and outputs xu, xd, yu, yd).
    tf : tuple of 4 (num, den), or None
        ``type = "tf"``: per channel xu, xd, yu, yd, coefficients in descending powers of s.
    """

    type: str
    channels: tuple[PIDGains, ...]
    Ts: float = 0.0
    delay_samples: int = 0
    delay: float = 0.0
    pade_order: int = 3
    discretization: str = "tustin"
    cross: CrossGains | None = None
    schedule: GainSchedule | None = None
    ss: tuple | None = None
    tf: tuple | None = None

    @property
    def sampled(self) -> bool:
        """True when the controller runs sampled (Ts > 0)."""
        return self.Ts > 0.0

    @property
    def speed_dependent(self) -> bool:
        """True when the controller's matrices change with the rotor speed (cross-feedback or
        a gain schedule)."""
        return self.cross is not None or self.schedule is not None

    @property
    def n_states(self) -> int:
        """States of a user controller (``ss``: of A, times 4 when SISO; ``tf``: the sum of
        the denominators' degrees); 0 for the PID."""
        if self.ss is not None:
            n = len(self.ss[0])
            return 4 * n if len(self.ss[3]) == 1 else n
        if self.tf is not None:
            return sum(len(den) - 1 for _, den in self.tf)
        return 0

    @property
    def xy_symmetric(self) -> bool:
        """True when the controller maps onto itself under the frame's 90 degree rotation
        about the spin axis (x channels equal to y channels): shared cross gains and schedule
        keep the symmetry (the cross terms have the gyroscopic structure)."""
        if self.type == "pid":
            ch = self.channels
            return ch[0] == ch[2] and ch[1] == ch[3]
        if self.type == "tf":
            return self.tf[0] == self.tf[2] and self.tf[1] == self.tf[3]
        return len(self.ss[3]) == 1

    def gains_at(self, speed: float, segment: int | None = None):
        """``(channels, cross)`` at ``speed`` (rad/s): the 4 PIDGains and the CrossGains (or
        None) with the schedule applied (``segment``: see :meth:`GainSchedule.value`)."""
        sch = self.schedule
        if sch is None:
            return self.channels, self.cross
        rep = {k: sch.value(k, speed, segment) for k in ("kP", "kI", "kD") if sch.has(k)}
        chans = tuple(dataclasses.replace(g, **rep) for g in self.channels)
        cross = self.cross
        if cross is not None:
            cr = {
                k[6:]: sch.value(k, speed, segment) for k in ("cross_kP", "cross_kD") if sch.has(k)
            }
            cross = dataclasses.replace(cross, **cr)
        return chans, cross

    def lti(self):
        """The user controller (``ss``, ``tf``) as a python-control state space: SISO, or
        4x4 (block diagonal for a per-channel ``tf``); None for the PID."""
        import control as ct
        import numpy as np

        if self.ss is not None:
            m = len(self.ss[3])
            n = len(self.ss[0])
            shapes = ((n, n), (n, m), (m, n), (m, m))
            return ct.ss(
                *(np.array(M, float).reshape(sh) for M, sh in zip(self.ss, shapes, strict=True))
            )
        if self.tf is None:
            return None
        if all(t == self.tf[0] for t in self.tf):
            return ct.ss(ct.tf(list(self.tf[0][0]), list(self.tf[0][1])))
        import scipy.linalg as sla

        parts = [ct.ss(ct.tf(list(n), list(d))) for n, d in self.tf]
        return ct.ss(*(sla.block_diag(*[getattr(p, m) for p in parts]) for m in "ABCD"))


@dataclass(frozen=True)
class Base:
    """How the spacecraft base moves.

    Attributes
    ----------
    model : str
        ``"prescribed"`` (default: body rates are inputs), ``"eq21"`` (the seed's Eq. (21)
        variant) or ``"coupled"`` (a free rigid base of inertia JD driven by an attitude torque).
    JD : float
        Base moment of inertia about x and y (kg m^2).
    pivot_offset : tuple of 3 float
        Flywheel centre from the spacecraft centre of mass, base frame (m).
    attitude_bandwidth : float
        Coupled base only: natural frequency of a PD attitude loop on the base (rad/s), which
        turns the maneuver into an attitude command ``theta_cmd_x/y``; 0 for none (the base is
        driven by ``base_torque_x/y`` alone).
    attitude_damping : float
        Damping ratio of that loop.
    """

    model: str = "prescribed"
    JD: float = 125.0
    pivot_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_bandwidth: float = 0.0
    attitude_damping: float = 0.7


@dataclass(frozen=True)
class SpeedRange:
    """Operating speeds (rad/s)."""

    min: float
    max: float
    nominal: float

    @property
    def min_rpm(self) -> float:
        """Lowest speed (rpm)."""
        return self.min / RPM

    @property
    def max_rpm(self) -> float:
        """Highest speed (rpm)."""
        return self.max / RPM

    @property
    def nominal_rpm(self) -> float:
        """Nominal speed (rpm)."""
        return self.nominal / RPM


@dataclass(frozen=True)
class Limits:
    """Evaluation limits.

    Attributes
    ----------
    displacement_zones : tuple of 3 float
        ISO 14839-2 style zone boundaries A/B, B/C, C/D as fractions of the backup-bearing
        clearance (default 0.3, 0.4, 0.5).
    sensitivity_zones : tuple of 3 float
        ISO 14839-3 zone boundaries A/B, B/C, C/D on the peak sensitivity |S| (absolute,
        default 3, 4, 5).
    """

    displacement_zones: tuple[float, float, float] = (0.3, 0.4, 0.5)
    sensitivity_zones: tuple[float, float, float] = (3.0, 4.0, 5.0)


@dataclass(frozen=True)
class Feedforward:
    """Base-motion feedforward (seed Section 5) and the mismatch set it must survive.

    Attributes
    ----------
    lam : float
        Compensation factor lambda (the file's key is ``lambda``).
    rate_gain, accel_gain : float
        Gains of the rate channel (Jp*Omega*thetadot) and acceleration channel (Jd*thetaddot),
        multiplied by lambda.
    inversion_bandwidth : float
        Bandwidth of the proper approximate inverse of the amplifier lag (rad/s).
    gyro_scale_error : float
        Gyro scale-factor error (fraction, e.g. 0.01).
    gyro_bias : float
        Gyro bias (rad/s).
    gyro_bandwidth : float
        Gyro bandwidth (rad/s); ``inf`` for an ideal gyro.
    gyro_delay : float
        Gyro output delay (s).
    accel_bandwidth : float
        Bandwidth of the filtered derivative that estimates the angular acceleration (rad/s).
    speed_error : float
        Relative error of the rotor speed estimate (fraction).
    mismatch : dict of str to tuple
        Ranges (factor or absolute) of what the compensator believes, per parameter name.
    n_scenarios, n_certify, seed : int
        Mismatch sample sizes and random seed.
    """

    lam: float = 1.0
    rate_gain: float = 1.0
    accel_gain: float = 1.0
    inversion_bandwidth: float = 2.0 * math.pi * 2000.0
    gyro_scale_error: float = 0.0
    gyro_bias: float = 0.0
    gyro_bandwidth: float = math.inf
    gyro_delay: float = 0.0
    accel_bandwidth: float = 2.0 * math.pi * 50.0
    speed_error: float = 0.0
    mismatch: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    n_scenarios: int = 1000
    n_certify: int = 10000
    seed: int = 0


def zone_margins(s: float) -> dict[str, float]:
    """The loop margins a sensitivity bound ``|S| < s`` guarantees (``|1 + L| >= 1/s``):
    gains in [s/(s + 1), s/(s - 1)], phase 2 asin(1/(2s)), balanced disk 1/(s + 1/2).

    Examples
    --------
    >>> from amb_design.design import zone_margins
    >>> {k: round(v, 4) for k, v in zone_margins(3.0).items()}  # doctest: +NORMALIZE_WHITESPACE
    {'min_gain_margin_down_db': 2.4988, 'min_gain_margin_up_db': 3.5218,
     'min_phase_margin_deg': 19.1881, 'min_disk_margin': 0.2857,
     'min_multiloop_disk_margin': 0.2857}
    """
    if not (s > 1 and math.isfinite(s)):
        return {}
    return {
        "min_gain_margin_down_db": 20 * math.log10((s + 1) / s),
        "min_gain_margin_up_db": 20 * math.log10(s / (s - 1)),
        "min_phase_margin_deg": math.degrees(2 * math.asin(min(1.0, 1 / (2 * s)))),
        "min_disk_margin": 1 / (s + 0.5),
        "min_multiloop_disk_margin": 1 / (s + 0.5),
    }


#: What zone A of ISO 14839-3 (|S| < 3, the standard's first boundary) guarantees: the
#: defaults of the margin limits in :class:`Gates` and :class:`BoxGates` (a design file whose
#: ``limits.sensitivity_zones`` tighten zone A gets its own, from :func:`zone_margins`).
_ZONE_A_MARGINS = zone_margins(3.0)


@dataclass(frozen=True)
class BoxGates:
    """Limits of the gates over the uncertainty box (``[gates.box]``). ``None`` disables one.

    Each defaults to the nominal limit of the same name; when ``max_zone`` here is looser
    than the nominal ``max_zone``, the margin limits the file does not set default instead to
    what the box zone's upper |S| boundary guarantees (as the nominal ones follow zone A).

    Attributes
    ----------
    stable : bool
    max_zone : str
    min_gain_margin_down_db, min_gain_margin_up_db, min_phase_margin_deg, min_disk_margin,
    min_multiloop_disk_margin : float or None
    """

    stable: bool = True
    max_zone: str = "A"
    min_gain_margin_down_db: float | None = _ZONE_A_MARGINS["min_gain_margin_down_db"]
    min_gain_margin_up_db: float | None = _ZONE_A_MARGINS["min_gain_margin_up_db"]
    min_phase_margin_deg: float | None = _ZONE_A_MARGINS["min_phase_margin_deg"]
    min_disk_margin: float | None = _ZONE_A_MARGINS["min_disk_margin"]
    min_multiloop_disk_margin: float | None = _ZONE_A_MARGINS["min_multiloop_disk_margin"]


@dataclass(frozen=True)
class Gates:
    """CI gate limits (``[gates]``). ``None`` disables a gate.

    Attributes
    ----------
    stable : bool
        Require stability over the whole speed range (and the uncertainty box if given).
    max_zone : str
        Worst ISO 14839-3 sensitivity zone allowed.
    min_gain_margin_down_db, min_gain_margin_up_db : float
        Gain margins on the two sides (dB): how far the loop gain may drop / rise before a
        closed-loop pole reaches the axis. Defaults: what the ISO 14839-3 zone A/B boundary
        |S| < s_A (``limits.sensitivity_zones[0]``, default 3) guarantees, ``|1 + L| >= 1/s_A``
        => gains in [s_A/(s_A + 1), s_A/(s_A - 1)]: 20 log10((s_A + 1)/s_A) = 2.50 dB down and
        20 log10(s_A/(s_A - 1)) = 3.52 dB up. An older file's single ``min_gain_margin_db``
        sets both sides (what it meant: the nearest crossing at least that far).
    min_phase_margin_deg, min_disk_margin : float
        Loop-at-a-time phase and (balanced) disk margins; defaults from the same boundary:
        2 asin(1/(2 s_A)) and 1/(s_A + 1/2).
    min_multiloop_disk_margin : float
        Simultaneous, independent disk perturbations of all four loops; default 1/(s_A + 1/2):
        the disk zone A guarantees one loop, demanded of all loops at once (ISO 14839-3 is
        loop-at-a-time, so this is stricter than the standard).
    min_damping_ratio : float
        Closed-loop damping ratio.
    max_displacement_fraction, max_current_fraction : float
        Maneuver peaks allowed: radial bearing displacement as a fraction of the backup
        clearance (default 0.3, the ISO 14839-2 style A/B boundary), and control current as a
        fraction of the linear range min(bias, max_current - bias) that keeps both coils of a
        differential pair within [0, max_current] (default 1.0).
    maneuvers : tuple of str
        Maneuvers the maneuver gates run.
    maneuver_speeds : tuple of float or None
        Speeds (rad/s; ``maneuver_speeds_rpm`` in the file) at which the maneuver gates fly
        them; None (default): the nominal and the top speed, where the gyroscopic torque is
        largest. A design whose top speed only spins (its maneuvers rate-limited there, see
        :func:`amb_design.maneuver_envelope`) names the speeds it maneuvers at; the gate lines
        say which.
    max_ff_worst_tilt_deg : float or None
        Robust feedforward worst-case peak tilt allowed (deg).
    max_ff_envelope_tilt_deg : float or None
        Certified worst peak tilt allowed over the feedforward envelope (deg): one lambda over
        the speed range x maneuvers A and B x the mismatch box
        (:func:`amb_design.feedforward.design_envelope`). Off by default.
    max_sync_displacement_fraction : float or None
        Steady-state synchronous (1X and nX) displacement over the speed range, as a fraction
        of the backup clearance (default 0.3, the ISO 14839-2 zone A/B boundary; a design
        without unbalance or runout passes it trivially).
    max_sync_current_fraction : float or None
        Synchronous control current over the speed range, as a fraction of the linear range
        (default None: off. The seed's Table 1 unbalance, read as static, needs 1.28 times its
        assumed 0.5 A range at 3000 rpm; a default-on gate would fail the seed preset on an
        assumed bias, so it is opt-in).
    max_maneuver_sync_current_fraction : float or None
        Maneuver peak plus synchronous current (``|i_sync| + max |i_maneuver|`` per channel) as
        a fraction of the linear range (default None: off, for the same reason).
    box : BoxGates
        The limits over the uncertainty box (``[gates.box]``).
    """

    stable: bool = True
    max_zone: str = "A"
    min_gain_margin_down_db: float | None = _ZONE_A_MARGINS["min_gain_margin_down_db"]
    min_gain_margin_up_db: float | None = _ZONE_A_MARGINS["min_gain_margin_up_db"]
    min_phase_margin_deg: float | None = _ZONE_A_MARGINS["min_phase_margin_deg"]
    min_disk_margin: float | None = _ZONE_A_MARGINS["min_disk_margin"]
    min_multiloop_disk_margin: float | None = _ZONE_A_MARGINS["min_multiloop_disk_margin"]
    min_damping_ratio: float | None = 0.05
    max_displacement_fraction: float | None = 0.3
    max_current_fraction: float | None = 1.0
    maneuvers: tuple[str, ...] = ("A", "B")
    maneuver_speeds: tuple[float, ...] | None = None
    max_ff_worst_tilt_deg: float | None = None
    max_ff_envelope_tilt_deg: float | None = None
    max_sync_displacement_fraction: float | None = 0.3
    max_sync_current_fraction: float | None = None
    max_maneuver_sync_current_fraction: float | None = None
    box: BoxGates = field(default_factory=BoxGates)


@dataclass(frozen=True)
class Unbalance:
    """Mass unbalance of the rotor: forces and moments rotating with it at 1X (``[unbalance]``;
    the static part also from the older ``rotor.unbalance_*`` keys).

    Attributes
    ----------
    mass : float
        Static unbalance mass (kg).
    radius : float
        Its radius from the spin axis (m).
    phase : float
        Its angle in the rotor at t = 0 (rad): the force is ``m r W^2 (cos, sin)(W t + phase)``
        along (x, y).
    position : float
        Axial position of its plane from the rotor centre (m, positive toward the upper
        bearing): the force also tilts the rotor by the moment ``position * force``.
    couple : float
        Couple (moment) unbalance ``U_c = m_c r_c h`` (kg m^2): two masses ``m_c`` at radius
        ``r_c``, 180 deg apart, ``h`` apart along the axis; the moment is ``U_c W^2``.
    couple_phase : float
        Angle of the couple's upper mass at t = 0 (rad).
    """

    mass: float = 0.0
    radius: float = 0.0
    phase: float = 0.0
    position: float = 0.0
    couple: float = 0.0
    couple_phase: float = 0.0

    @property
    def static(self) -> float:
        """Static unbalance ``mass * radius`` (kg m)."""
        return self.mass * self.radius


@dataclass(frozen=True)
class RunoutLine:
    """One harmonic of sensor runout on one channel (``[runout.<channel>]``).

    Attributes
    ----------
    channel : str
        ``xu``, ``xd``, ``yu`` or ``yd``.
    harmonic : int
        Multiple of the rotor speed (1 = synchronous).
    amplitude : float
        Amplitude added to the sensor signal (m).
    phase : float
        Phase at t = 0 (rad): ``amplitude * cos(harmonic * W t + phase)``.
    """

    channel: str
    harmonic: int
    amplitude: float
    phase: float = 0.0


@dataclass(frozen=True)
class Notch:
    """The speed-tracking generalized notch (``[notch]``; see :mod:`amb_design.model.notch`).

    Attributes
    ----------
    enable : bool
        Put the notch in the loop (every view of the design then includes it).
    harmonics : tuple of int
        Multiples of the rotor speed it rejects (1 = synchronous).
    gain : float
        Filter gain ``eps`` (1/s): with its input rotation the notch poles start from
        ``+-j n W`` straight into the left half-plane at ``-eps`` (first order).
    placement : str
        ``"series"`` (current nulling: the filter removes the nX part of the controller input,
        so no nX control current) or ``"parallel"`` (displacement nulling: the filter adds loop
        gain at nX, so no nX sensor signal).
    fraction : float
        Series only: the share of the nX controller input removed (1 = full current nulling;
        below 1 the controller keeps ``1 - fraction`` of its nX action).
    schedule : str
        Input rotation over speed: ``"inverse"`` (the matrix ``T(W) = -M(j n W)^-1`` of the
        loop seen by the filter, which moves every notch pole straight left) or ``"diagonal"``
        (the textbook per-channel rule, ``-1/M_cc``: phase ``-arg M_cc`` per channel).
    schedule_speeds : tuple of float
        Breakpoints of the piecewise-linear schedule (rad/s); empty for the adaptive default.
    on_speed : float or None
        Switch-on speed (rad/s); None for the default rule of
        :func:`amb_design.model.notch.notch_schedule`.
    off_speed : float
        Switch-off speed (rad/s); ``inf`` for none.
    """

    enable: bool = False
    harmonics: tuple[int, ...] = (1,)
    gain: float = 10.0
    placement: str = "series"
    fraction: float = 1.0
    schedule: str = "inverse"
    schedule_speeds: tuple[float, ...] = ()
    on_speed: float | None = None
    off_speed: float = math.inf


@dataclass(frozen=True)
class Design:
    """A complete, validated design. Build it with :func:`load_design` or :func:`design_from_dict`.

    Attributes
    ----------
    name, description : str
    rotor, bearings, sensors, amplifier, controller, base, speed, limits, feedforward, gates
        The sections, each a frozen dataclass in SI units.
    uncertainty : dict of str to (low, high)
        Parameter box for worst-case analyses (names in ``UNCERTAIN_PARAMETERS``).
    source : str
        Where the design came from (path or preset name).
    sha256 : str
        SHA-256 of the design file's bytes (of the canonical TOML dump for designs made from
        dicts).
    unbalance : Unbalance
        Static and couple unbalance (``[unbalance]``, or the older ``rotor.unbalance_*``).
    runout : tuple of RunoutLine
        Sensor runout per channel and harmonic (``[runout.<channel>]``).
    notch : Notch
        The speed-tracking notch (``[notch]``).
    notch_basis : Design or None
        The design whose loop the notch's rotation table is computed from: None (this one),
        or, for a design made by :meth:`with_params`, the nominal design (a controller's
        lookup table does not retune itself to a perturbed plant).
    """

    name: str
    description: str
    rotor: Rotor
    bearings: Bearings
    sensors: Sensors
    amplifier: Amplifier
    controller: Controller
    base: Base
    speed: SpeedRange
    limits: Limits
    feedforward: Feedforward
    gates: Gates
    uncertainty: Mapping[str, tuple[float, float]]
    raw: Mapping[str, Any] = field(repr=False, compare=False)
    source: str = field(default="", compare=False)
    sha256: str = field(default="", compare=False)
    unbalance: Unbalance = field(default_factory=Unbalance)
    runout: tuple[RunoutLine, ...] = ()
    notch: Notch = field(default_factory=Notch)
    notch_basis: Design | None = field(default=None, repr=False, compare=False)

    def __repr__(self) -> str:
        """One line: what the design is and where it came from (the sections are fields)."""
        sp, c = self.speed, self.controller
        ctrl = c.type + (f", Ts {c.Ts * 1e6:.4g} us" if c.sampled else "")
        return (
            f"Design(name={self.name!r}, source={self.source!r}, sha256={self.sha256[:12]!r}..., "
            f"speed {sp.min_rpm:.6g}-{sp.max_rpm:.6g} rpm, controller {ctrl}, "
            f"base {self.base.model}{', notch' if self.notch.enable else ''})"
        )

    # ---- derived quantities ---------------------------------------------------------------
    @property
    def loop_gain_per_m(self) -> tuple[float, ...]:
        """Per-channel proportional stiffness ks*Kad*kP*Kw*Ki (N/m)."""
        s, a, b = self.sensors, self.amplifier, self.bearings
        if self.controller.type != "pid":  # a user controller has no kP
            return (math.nan,) * 4
        return tuple(
            s.ks * s.adc_gain * g.kP * a.gain * ki
            for g, ki in zip(self.controller.channels, b.Ki, strict=True)
        )

    def to_dict(self) -> dict[str, Any]:
        """The design as a nested dict in file (edge) units; ``design_from_dict`` inverts it."""
        return copy.deepcopy(dict(self.raw))  # plain and at most MAX_DEPTH deep: validated

    def updated(self, changes: Mapping[str, Any]) -> Design:
        """A new, re-validated design with dotted keys changed.

        Parameters
        ----------
        changes : mapping
            ``{"controller.kP": 20.0, "speed.nominal_rpm": 2000.0}``; keys in file units.
            ``controller.kP`` etc. set every channel's shared gain (per-channel overrides go
            under ``controller.channels.xu.kP``); ``controller.cross.kD`` a cross-feedback
            gain, ``controller.schedule.kP`` a list (one value per breakpoint of
            ``controller.schedule.speed_rpm``).

        Returns
        -------
        Design

        Examples
        --------
        >>> import amb_design as amb
        >>> d = amb.load_design().updated({"controller.cross.kD": 3e-4,
        ...     "controller.schedule.speed_rpm": [0.0, 4000.0],
        ...     "controller.schedule.kD": [0.02, 0.03]})
        >>> d.controller.cross.kD, d.controller.gains_at(2000 * amb.RPM)[0][0].kD
        (0.0003, 0.025)
        """
        raw = self.to_dict()
        for key, value in changes.items():
            if not isinstance(key, str) or not key:
                raise DesignError(
                    "changes", f"expected dotted keys like 'rotor.Jd'; got {_show(key)}"
                )
            parts = key.split(".")
            node = raw
            for p in parts[:-1]:
                node = node.setdefault(p, {})
                if not isinstance(node, dict):
                    raise DesignError(key, f"cannot set a key below a non-table value; got {key!r}")
            node[parts[-1]] = value
        return design_from_dict(raw, source=self.source or self.name)

    def with_params(self, values: Mapping[str, float]) -> Design:
        """A new, re-validated design with uncertain parameters applied.

        Parameters
        ----------
        values : mapping
            Names from ``UNCERTAIN_PARAMETERS``; factors (> 0) multiply the nominal value,
            ``delay`` (s, >= 0) is added to ``controller.delay``. The change is written into the
            design's file form too, so ``dump_design`` and ``updated`` keep it.

        Raises
        ------
        DesignError
            For an unknown name, a non-finite value, a factor <= 0 or a negative delay.

        Examples
        --------
        >>> import amb_design as amb
        >>> d = amb.load_design().with_params({"Ki": 1.1, "delay": 1e-4})
        >>> round(d.bearings.Ki[0], 6), d.controller.delay
        (137.5, 0.0001)
        """
        raw = self.to_dict()
        where = {
            "Ki": ("bearings", "Ki"),
            "Kh": ("bearings", "Kh"),
            "Jp": ("rotor", "Jp"),
            "Jd": ("rotor", "Jd"),
            "mass": ("rotor", "mass"),
            "ks": ("sensors", "ks"),
            "amp_gain": ("amplifier", "gain"),
            "amp_time_constant": ("amplifier", "time_constant"),
        }
        for k, v in values.items():
            fld = f"uncertainty.{k}"
            if k not in UNCERTAIN_PARAMETERS:
                raise DesignError(
                    fld, f"unknown parameter {k!r}; expected one of {sorted(UNCERTAIN_PARAMETERS)}"
                )
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not _finite(v):
                raise DesignError(fld, f"expected a finite number; got {_show(v)}")
            v = _as_float(float(v), fld, "(-)" if k != "delay" else "s")
            if k == "delay":
                if v < 0:
                    raise DesignError(fld, f"an added delay must be >= 0 s; got {v:g}")
                ctrl = raw.setdefault("controller", {})
                ctrl["delay"] = float(ctrl.get("delay", 0.0)) + v
                continue
            if not v > 0:
                raise DesignError(fld, f"a factor must be > 0; got {v:g}")
            sec, key = where[k]
            cur = raw[sec][key]
            raw[sec][key] = (
                {c: float(x) * v for c, x in cur.items()} if isinstance(cur, Mapping) else cur * v
            )
        out = design_from_dict(raw, source=self.source or self.name)
        if self.notch.enable:  # the notch's rotation table stays the nominal design's
            out = dataclasses.replace(out, notch_basis=self.notch_basis or self)
        return out


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------
def _show(v: Any, limit: int = 60) -> str:
    """A short, safe rendering of a value for an error message (no huge reprs, no control
    characters: ``repr`` escapes them)."""
    if isinstance(v, bool) or v is None:
        return repr(v)
    if isinstance(v, int):
        digits = v.bit_length() * 0.30103
        if digits > 30:
            return f"an integer of about {digits:.0f} digits"
        return repr(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        r = repr(v if len(v) <= limit else v[:limit])
        return r if len(v) <= limit else f"{r[:-1]}...{r[-1]} ({len(v)} characters)"
    if isinstance(v, Mapping):
        return f"a table of {len(v)} entries"
    if isinstance(v, list | tuple):
        if len(v) <= 6 and all(isinstance(x, bool | int | float | str) for x in v):
            r = "[" + ", ".join(_show(x, 20) for x in v) + "]"
            if len(r) <= 2 * limit:
                return r
        return f"an array of {len(v)} entries"
    return f"a {type(v).__name__}"


def _kind(v: Any) -> str:
    return {dict: "table", list: "array", str: "string", bool: "boolean"}.get(
        type(v), type(v).__name__
    )


_BIDI = set(range(0x202A, 0x202F)) | set(range(0x2066, 0x206A))


def _plain(obj: Any, fld: str, depth: int = 0) -> Any:
    """A plain copy (dict, list, str, int, float, bool, TOML dates) of a design's nested dict,
    with the structural bounds checked: depth, number of entries, string length."""
    if depth > MAX_DEPTH:
        raise DesignError(fld, f"nested more than {MAX_DEPTH} levels deep")
    if isinstance(obj, bool):
        return obj
    if isinstance(obj, numbers.Integral):
        return int(obj)
    if isinstance(obj, numbers.Real):
        return float(obj)
    if isinstance(obj, str):
        if len(obj) > MAX_STRING:
            raise DesignError(fld, f"a string of at most {MAX_STRING} characters; got {len(obj)}")
        return obj
    if isinstance(obj, Mapping):
        if len(obj) > MAX_ENTRIES:
            raise DesignError(fld, f"a table of at most {MAX_ENTRIES} entries; got {len(obj)}")
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise DesignError(fld, f"keys must be strings; got {_show(k)}")
            if len(k) > 100:
                raise DesignError(fld, f"unknown key {_show(k)} (keys are at most 100 characters)")
            out[k] = _plain(v, f"{fld}.{k}" if fld else k, depth + 1)
        return out
    if isinstance(obj, list | tuple):
        if len(obj) > MAX_ENTRIES:
            raise DesignError(fld, f"an array of at most {MAX_ENTRIES} entries; got {len(obj)}")
        return [_plain(v, f"{fld}[{i}]", depth + 1) for i, v in enumerate(obj)]
    import datetime

    if isinstance(obj, datetime.date | datetime.time):
        return obj  # a TOML date or time: kept, and refused by the field that gets it
    raise DesignError(
        fld, f"expected a TOML value (table, array, string, number, boolean); got {_show(obj)}"
    )


def _table(raw: Mapping, key: str, path: str, required: bool = True) -> dict:
    fld = f"{path}.{key}" if path else key
    if key not in raw:
        if required:
            raise DesignError(fld, "missing table; expected a [" + fld + "] table")
        return {}
    val = raw[key]
    if not isinstance(val, Mapping):
        raise DesignError(fld, f"expected a table; got {_kind(val)} {_show(val)}")
    return dict(val)


def _check_keys(tbl: Mapping, allowed: set[str], path: str) -> None:
    unknown = sorted(set(tbl) - allowed)
    if unknown:
        k = unknown[0]
        name = k if len(k) <= 40 and k.isprintable() else _show(k, 40)
        import difflib

        low = {a.lower(): a for a in allowed}
        near = [low[k.lower()]] if k.lower() in low else difflib.get_close_matches(k, allowed, 1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise DesignError(
            f"{path}.{name}" if path else name,
            f"unknown key {_show(k, 40)}{hint}; expected one of {sorted(allowed)}",
        )


def _finite(v: numbers.Real) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an int too large for a float
        return False


def _as_float(v: Any, fld: str, unit: str, positive: bool = False) -> float:
    """A finite float of at most MAX_MAGNITUDE (and, when ``positive``, at least
    MIN_MAGNITUDE), from a TOML number (not a boolean)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise DesignError(fld, f"expected a number ({unit.strip('()')}); got {_kind(v)} {_show(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise DesignError(fld, f"must be finite ({unit}); got {_show(v)}")
    if abs(x) > MAX_MAGNITUDE:
        raise DesignError(
            fld, f"must be at most {MAX_MAGNITUDE:g} in magnitude ({unit}); got {x:g}"
        )
    if positive and 0 < x < MIN_MAGNITUDE:
        raise DesignError(fld, f"must be >= {MIN_MAGNITUDE:g} {unit}; got {x:g}")
    return x


def _number(
    tbl: Mapping,
    key: str,
    path: str,
    *,
    unit: str,
    default: float | None = None,
    positive: bool = False,
    nonneg: bool = False,
    maximum: float | None = None,
    slip: str = "",
) -> float:
    """A number of ``tbl[key]``; ``maximum`` (in the key's unit) bounds it, and ``slip``, when
    given, names the unit the key expects in the message ("expects seconds")."""
    fld = f"{path}.{key}"
    if key not in tbl:
        if default is None:
            raise DesignError(fld, f"missing; expected a number ({unit.strip('()')})")
        return float(default)
    v = _as_float(tbl[key], fld, unit, positive=positive)
    if positive and not v > 0:
        raise DesignError(fld, f"must be > 0 {unit}; got {v:g}")
    if nonneg and v < 0:
        raise DesignError(fld, f"must be >= 0 {unit}; got {v:g}")
    if maximum is not None and v > maximum:
        if slip:
            hint = {"seconds": "milli- or microseconds", "metres": "millimetres"}.get(slip, "")
            raise DesignError(
                fld,
                f"expects {slip}; got {v:g} (more than {maximum:g} {unit}"
                + (f": {hint} given?)" if hint else ")"),
            )
        raise DesignError(fld, f"must be <= {maximum:g} {unit}; got {v:g}")
    return v


def _integer(
    tbl: Mapping, key: str, path: str, default: int, minimum: int = 0, maximum: int | None = None
) -> int:
    fld = f"{path}.{key}"
    v = tbl.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise DesignError(fld, f"expected a whole number; got {_kind(v)} {_show(v)}")
    if v < minimum:
        raise DesignError(fld, f"must be >= {minimum}; got {_show(v)}")
    if maximum is not None and v > maximum:
        raise DesignError(fld, f"must be <= {maximum}; got {_show(v)}")
    return int(v)


def _string(tbl: Mapping, key: str, path: str, default: str, choices=None) -> str:
    fld = f"{path}.{key}" if path else key
    v = tbl.get(key, default)
    if not isinstance(v, str):
        raise DesignError(fld, f"expected a string; got {_kind(v)} {_show(v)}")
    if choices is not None and v not in choices:
        raise DesignError(fld, f"expected one of {list(choices)}; got {_show(v)}")
    return v


def _text(tbl: Mapping, key: str, default: str, limit: int, free: bool) -> str:
    """A string of at most ``limit`` characters. A free text (``free``) may hold any
    character TOML can (not a lone surrogate); a label (a name, used in folder names, logs and
    CI reports) holds no control character and no bidirectional override."""
    v = _string(tbl, key, "", default)
    if len(v) > limit:
        raise DesignError(key, f"at most {limit} characters; got {len(v)}")
    for i, ch in enumerate(v):
        cat = unicodedata.category(ch)
        # Zl, Zp: U+2028/U+2029 split a line for str.splitlines and log viewers
        if cat == "Cs" or (not free and (cat in ("Cc", "Zl", "Zp") or ord(ch) in _BIDI)):
            raise DesignError(
                key,
                f"must not hold control or line-separator characters; got {ch!a} at position {i}",
            )
    return v


def _per_channel(tbl: Mapping, key: str, path: str, unit: str) -> tuple[float, ...]:
    fld = f"{path}.{key}"
    if key not in tbl:
        u = unit.strip("()")
        raise DesignError(fld, f"missing; expected a number ({u}) or a table xu/xd/yu/yd")
    v = tbl[key]
    if isinstance(v, Mapping):
        _check_keys(v, set(CHANNELS), fld)
        missing = [c for c in CHANNELS if c not in v]
        if missing:
            u = unit.strip("()")
            raise DesignError(f"{fld}.{missing[0]}", f"missing; expected a number ({u})")
        return tuple(_number(v, c, fld, unit=unit, positive=True) for c in CHANNELS)
    x = _number(tbl, key, path, unit=unit, positive=True)
    return (x, x, x, x)


def _range(v: Any, fld: str, unit: str) -> tuple[float, float]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise DesignError(fld, f"expected [low, high] ({unit}); got {_show(v)}")
    lo, hi = (_as_float(x, fld, unit) for x in v)
    if lo > hi:
        raise DesignError(fld, f"low must be <= high ({unit}); got [{lo:g}, {hi:g}]")
    return lo, hi


def _param_box(tbl: Mapping, path: str, allowed: Mapping[str, str]) -> dict[str, tuple]:
    out = {}
    for k, v in tbl.items():
        fld = f"{path}.{k}"
        if k not in allowed:
            raise DesignError(fld, f"unknown parameter {k!r}; expected one of {sorted(allowed)}")
        unit = "s" if k.endswith("delay") else "factor of nominal"
        lo, hi = _range(v, fld, unit)
        if unit == "s" and lo < 0:
            raise DesignError(fld, f"a delay range must be >= 0 s; got [{lo:g}, {hi:g}]")
        dmax = MAX_GYRO_DELAY if k == "gyro_delay" else MAX_DELAY
        if unit == "s" and hi > dmax:
            raise DesignError(fld, f"expects seconds; got [{lo:g}, {hi:g}] (more than {dmax:g} s)")
        if unit != "s" and not lo >= MIN_MAGNITUDE:
            raise DesignError(fld, f"a factor range must be > 0; got [{lo:g}, {hi:g}]")
        if unit != "s" and hi > 1e3:
            raise DesignError(fld, f"a factor range must be <= 1000; got [{lo:g}, {hi:g}]")
        out[k] = (lo, hi)
    return out


# --------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------
_TOP_KEYS = {
    "name",
    "description",
    "rotor",
    "bearings",
    "sensors",
    "amplifier",
    "controller",
    "base",
    "speed",
    "limits",
    "feedforward",
    "gates",
    "uncertainty",
    "unbalance",
    "runout",
    "notch",
}

#: What a feedforward mismatch set may vary: the compensator's belief against the truth.
MISMATCH_PARAMETERS = {
    "Jp": "true Jp / believed Jp (factor)",
    "Jd": "true Jd / believed Jd (factor)",
    "Ki": "true Ki / believed Ki (factor)",
    "amp_time_constant": "true tau_w / believed tau_w (factor)",
    "gyro_scale": "gyro scale factor (factor, 1 = exact)",
    "gyro_delay": "gyro delay (s, absolute)",
    "speed": "true speed / estimated speed (factor)",
}


def _check_box_ends(box, rotor, bearings, sensors, amplifier, controller) -> None:
    """Every design the uncertainty box reaches must pass the same bounds as the nominal one
    (the gates and the worst case evaluate its corners)."""
    nominal = {
        "Ki": bearings.Ki,
        "Kh": bearings.Kh,
        "Jp": (rotor.Jp,),
        "Jd": (rotor.Jd,),
        "mass": (rotor.mass,),
        "ks": (sensors.ks,),
        "amp_gain": (amplifier.gain,),
        "amp_time_constant": (amplifier.time_constant,),
    }
    for k, (lo, hi) in box.items():
        fld = f"uncertainty.{k}"
        if k == "delay":
            if controller.delay + hi > MAX_DELAY * (1 + 1e-12):
                raise DesignError(
                    fld,
                    f"controller.delay + the box's largest delay must be <= {MAX_DELAY:g} s; "
                    f"got {controller.delay:g} + {hi:g} s",
                )
            continue
        top = MAX_AMP_TIME_CONSTANT if k == "amp_time_constant" else MAX_MAGNITUDE
        vals = nominal[k]
        if min(vals) * lo < MIN_MAGNITUDE or max(vals) * hi > top:
            raise DesignError(
                fld,
                f"the box takes the parameter to [{min(vals) * lo:g}, {max(vals) * hi:g}], "
                f"outside [{MIN_MAGNITUDE:g}, {top:g}]; narrow the range [{lo:g}, {hi:g}]",
            )


def _clearance(t: Mapping) -> float:
    """bearings.clearance_um (um), with the unit slips a value gives away refused."""
    c = _number(t, "clearance_um", "bearings", unit="um", positive=True)
    if c < MIN_CLEARANCE_UM:
        raise DesignError(
            "bearings.clearance_um",
            f"expects micrometres; got {c:g} (a clearance under {MIN_CLEARANCE_UM:g} um: "
            "metres or millimetres given?)",
        )
    if c > MAX_CLEARANCE_UM:
        raise DesignError(
            "bearings.clearance_um",
            f"expects micrometres; got {c:g} (a clearance over {MAX_CLEARANCE_UM / 1e3:g} mm: "
            "nanometres given?)",
        )
    return c


# --------------------------------------------------------------------------------------------
# Unbalance, sensor runout and the speed-tracking notch (issue 14)
# --------------------------------------------------------------------------------------------
def _numbers(v: Any, fld: str, unit: str) -> list[float]:
    """A number or a list of numbers (at most MAX_SCHEDULE_POINTS)."""
    if isinstance(v, int | float) and not isinstance(v, bool):
        v = [v]
    if not isinstance(v, list) or not v or len(v) > MAX_SCHEDULE_POINTS:
        raise DesignError(
            fld,
            f"expected a number or a list of 1 to {MAX_SCHEDULE_POINTS} numbers ({unit}); "
            f"got {_show(v)}",
        )
    return [_as_float(x, fld, unit) for x in v]


def _harmonics(v: Any, fld: str, most: int) -> tuple[int, ...]:
    if isinstance(v, int) and not isinstance(v, bool):
        v = [v]
    ok = isinstance(v, list) and 0 < len(v) <= most
    ok = ok and all(isinstance(h, int) and not isinstance(h, bool) for h in v)
    if not ok or not all(1 <= h <= MAX_HARMONIC for h in v) or len(set(v)) != len(v):
        raise DesignError(
            fld,
            f"expected 1 to {most} different whole multiples of the rotor speed in "
            f"[1, {MAX_HARMONIC}]; got {_show(v)}",
        )
    return tuple(int(h) for h in v)


def _parse_unbalance(raw: Mapping, rotor_tbl: Mapping) -> Unbalance:
    """``[unbalance]``; the static part may come from ``rotor.unbalance_*`` instead (not both)."""
    t = _table(raw, "unbalance", "", required=False)
    keys = {"mass", "radius", "phase_deg", "position", "couple", "couple_phase_deg"}
    _check_keys(t, keys, "unbalance")
    old = {
        "mass": "unbalance_mass",
        "radius": "unbalance_radius",
        "phase_deg": "unbalance_phase_deg",
    }
    legacy = {k: rotor_tbl[o] for k, o in old.items() if o in rotor_tbl}
    for k in ("mass", "radius", "phase_deg"):
        if k in t and legacy:
            raise DesignError(
                f"unbalance.{k}",
                f"the static unbalance is given twice (rotor.{old[next(iter(legacy))]} and "
                f"unbalance.{k}); keep one of the two",
            )
    src, path = (legacy, "rotor") if legacy else (t, "unbalance")
    pre = "unbalance_" if legacy else ""
    src = {pre + k: v for k, v in src.items()}
    p = "unbalance"
    return Unbalance(
        mass=_number(src, pre + "mass", path, unit="kg", default=0.0, nonneg=True),
        radius=_number(
            src,
            pre + "radius",
            path,
            unit="m",
            default=0.0,
            nonneg=True,
            maximum=MAX_DISTANCE,
            slip="metres",
        ),
        phase=math.radians(_number(src, pre + "phase_deg", path, unit="deg", default=0.0)),
        position=_position(t),
        couple=_number(t, "couple", p, unit="kg m^2", default=0.0, nonneg=True),
        couple_phase=math.radians(_number(t, "couple_phase_deg", p, unit="deg", default=0.0)),
    )


def _position(t: Mapping) -> float:
    z = _number(t, "position", "unbalance", unit="m", default=0.0)
    if abs(z) > MAX_DISTANCE:
        raise DesignError(
            "unbalance.position",
            f"expects metres; got {z:g} (more than {MAX_DISTANCE:g} m "
            "from the rotor centre: millimetres given?)",
        )
    return z


def _parse_runout(raw: Mapping) -> tuple[RunoutLine, ...]:
    """``[runout.xu]`` ... : ``harmonics``, ``amplitude_um``, ``phase_deg`` (equal lengths)."""
    t = _table(raw, "runout", "", required=False)
    _check_keys(t, set(CHANNELS), "runout")
    out = []
    for c in CHANNELS:
        if c not in t:
            continue
        p = f"runout.{c}"
        r = _table(t, c, "runout")
        _check_keys(r, {"harmonics", "amplitude_um", "phase_deg"}, p)
        if "amplitude_um" not in r:
            raise DesignError(f"{p}.amplitude_um", "missing; expected a number or list (um)")
        amp = _numbers(r["amplitude_um"], f"{p}.amplitude_um", "um")
        hs = _harmonics(
            r.get("harmonics", [1] * len(amp) if len(amp) == 1 else None),
            f"{p}.harmonics",
            MAX_HARMONIC,
        )
        ph = _numbers(r.get("phase_deg", [0.0] * len(amp)), f"{p}.phase_deg", "deg")
        if not len(hs) == len(amp) == len(ph):
            raise DesignError(
                p,
                f"harmonics, amplitude_um and phase_deg must have equal lengths; got "
                f"{len(hs)}, {len(amp)} and {len(ph)}",
            )
        for h, a, f in zip(hs, amp, ph, strict=True):
            if a < 0:
                raise DesignError(f"{p}.amplitude_um", f"must be >= 0 um; got {a:g}")
            if a > MAX_RUNOUT_UM:
                raise DesignError(
                    f"{p}.amplitude_um",
                    f"expects micrometres; got {a:g} (more than {MAX_RUNOUT_UM:g} um: "
                    "nanometres given?)",
                )
            out.append(RunoutLine(c, h, a / 1e6, math.radians(f)))
    return tuple(sorted(out, key=lambda r: (CHANNELS.index(r.channel), r.harmonic)))


def _rpm(t: Mapping, key: str, p: str) -> float:
    v = _number(t, key, p, unit="rpm", positive=True, maximum=MAX_SPEED_RPM)
    return v * RPM


def _parse_notch(raw: Mapping) -> Notch:
    """``[notch]``: enable, harmonics, gain, placement, fraction, schedule, speeds."""
    t = _table(raw, "notch", "", required=False)
    keys = {
        "enable",
        "harmonics",
        "gain",
        "placement",
        "fraction",
        "schedule",
        "schedule_rpm",
        "on_rpm",
        "off_rpm",
    }
    _check_keys(t, keys, "notch")
    p = "notch"
    enable = t.get("enable", False)
    if not isinstance(enable, bool):
        raise DesignError("notch.enable", f"expected true or false; got {_show(enable)}")
    placement = _string(t, "placement", p, "series", choices=NOTCH_PLACEMENTS)
    fraction = _number(t, "fraction", p, unit="(-)", default=1.0, positive=True, maximum=1.0)
    if placement == "parallel" and fraction != 1.0:
        raise DesignError(
            "notch.fraction",
            f"applies to the series placement (current nulling) only; got {fraction:g} with "
            "placement = 'parallel'",
        )
    on = _rpm(t, "on_rpm", p) if "on_rpm" in t else None
    off = _rpm(t, "off_rpm", p) if "off_rpm" in t else math.inf
    if on is not None and not off > on:
        raise DesignError(
            "notch.off_rpm", f"must be > notch.on_rpm = {on / RPM:g} rpm; got {off / RPM:g}"
        )
    sched: tuple[float, ...] = ()
    if "schedule_rpm" in t:
        v = _numbers(t["schedule_rpm"], "notch.schedule_rpm", "rpm")
        if not all(a < b for a, b in zip([0.0, *v[:-1]], v, strict=True)):
            raise DesignError(
                "notch.schedule_rpm", f"expected increasing speeds > 0 rpm; got {_show(v)}"
            )
        if v[-1] > MAX_SPEED_RPM:
            raise DesignError(
                "notch.schedule_rpm", f"must be <= {MAX_SPEED_RPM:g} rpm; got {v[-1]:g}"
            )
        lo = v[0] if on is None else on / RPM
        if v[0] < lo or v[-1] >= off / RPM:
            raise DesignError(
                "notch.schedule_rpm",
                f"expected speeds in [notch.on_rpm, notch.off_rpm) = [{lo:g}, {off / RPM:g}) "
                f"rpm; got {_show(v)}",
            )
        sched = tuple(x * RPM for x in v)
    return Notch(
        enable=enable,
        harmonics=_harmonics(t.get("harmonics", [1]), "notch.harmonics", MAX_NOTCH_HARMONICS),
        gain=_number(t, "gain", p, unit="1/s", default=10.0, positive=True, maximum=MAX_NOTCH_GAIN),
        placement=placement,
        fraction=fraction,
        schedule=_string(t, "schedule", p, "inverse", choices=NOTCH_SCHEDULES),
        schedule_speeds=sched,
        on_speed=on,
        off_speed=off,
    )


_PID_KEYS = {"kP", "kI", "kD", "N"}
_CONTROLLER_KEYS = {
    "type",
    "Ts",
    "delay_samples",
    "delay",
    "pade_order",
    "discretization",
    "channels",
    "cross",
    "schedule",
}


def _parse_controller(t: Mapping):
    """``[controller]``'s structure: (type, channels, cross, schedule, ss, tf)."""
    ctype = _string(t, "type", "controller", "pid", choices=("pid", "ss", "tf"))
    own = {"pid": _PID_KEYS, "ss": {"A", "B", "C", "D"}, "tf": {"num", "den"}}[ctype]
    for k in t:
        if k not in own and k in (_PID_KEYS | {"A", "B", "C", "D", "num", "den"}):
            raise DesignError(
                f"controller.{k}",
                f"not a key of controller.type = {ctype!r}; expected among {sorted(own)}",
            )
    _check_keys(t, _CONTROLLER_KEYS | own, "controller")
    if ctype != "pid":
        for k in ("cross", "schedule"):
            if k in t:
                raise DesignError(
                    f"controller.{k}", f"only for controller.type = 'pid'; got type {ctype!r}"
                )
    chans = _table(t, "channels", "controller", required=False)
    _check_keys(chans, set(CHANNELS), "controller.channels")
    if ctype == "ss":
        if chans:
            raise DesignError(
                "controller.channels",
                "a state-space controller is one system (SISO on every channel or 4x4); "
                "expected no per-channel tables",
            )
        return ctype, (), None, None, _parse_ss(t), None
    if ctype == "tf":
        return ctype, (), None, None, None, _parse_tf(t, chans)
    sched_tbl = _table(t, "schedule", "controller", required=False)
    scheduled = set(sched_tbl) & {"kP", "kI", "kD"}
    gains = []
    for c in CHANNELS:
        over = _table(chans, c, "controller.channels", required=False)
        _check_keys(over, _PID_KEYS, f"controller.channels.{c}")
        both = sorted(scheduled & set(over))
        if both:
            raise DesignError(
                f"controller.channels.{c}.{both[0]}",
                f"a per-channel value of a gain that controller.schedule.{both[0]} schedules "
                "(the schedule is shared by all channels); give one or the other",
            )
        merged = {k: t[k] for k in _PID_KEYS if k in t} | over
        p = f"controller.channels.{c}" if over else "controller"
        missing = sorted(_PID_KEYS - set(merged) - scheduled)
        if missing:
            raise DesignError(
                f"controller.{missing[0]}",
                "missing; expected a number (shared) or per channel under controller.channels",
            )
        gains.append(
            {
                "kP": _number(merged, "kP", p, unit="(counts/count)", default=1.0, positive=True),
                "kI": _number(merged, "kI", p, unit="1/s", default=0.0, nonneg=True),
                "kD": _number(merged, "kD", p, unit="s", default=0.0, nonneg=True),
                "N": _number(merged, "N", p, unit="rad/s", positive=True),
            }
        )
    cross = None
    ct_ = _table(t, "cross", "controller", required=False)
    if "cross" in t:
        _check_keys(ct_, {"kP", "kD", "N"}, "controller.cross")
        cross = CrossGains(
            kP=_number(ct_, "kP", "controller.cross", unit="s/rad", default=0.0),
            kD=_number(ct_, "kD", "controller.cross", unit="s^2/rad", default=0.0),
            N=_number(
                ct_, "N", "controller.cross", unit="rad/s", default=gains[0]["N"], positive=True
            ),
        )
    schedule = None
    if "schedule" in t:
        schedule = _parse_schedule(sched_tbl, cross is not None)
        # the constant (channels) value of a scheduled gain: the schedule's at 0 rpm
        for k in scheduled:
            for g in gains:
                g[k] = schedule.value(k, 0.0)
    return ctype, tuple(PIDGains(**g) for g in gains), cross, schedule, None, None


def _parse_schedule(t: Mapping, has_cross: bool) -> GainSchedule:
    p = "controller.schedule"
    _check_keys(t, {"speed_rpm", *SCHEDULE_GAINS}, p)
    if "speed_rpm" not in t:
        raise DesignError(f"{p}.speed_rpm", "missing; expected a list of breakpoints (rpm)")
    sp = _numbers(t["speed_rpm"], f"{p}.speed_rpm", "rpm")
    if len(sp) < 2:
        raise DesignError(f"{p}.speed_rpm", f"expected at least 2 breakpoints; got {len(sp)}")
    for a, b in itertools.pairwise(sp):
        if not b > a:
            raise DesignError(
                f"{p}.speed_rpm", f"expected strictly increasing speeds (rpm); got {a:g}, {b:g}"
            )
    if max(abs(sp[0]), abs(sp[-1])) > MAX_SPEED_RPM:
        raise DesignError(f"{p}.speed_rpm", f"must be within +-{MAX_SPEED_RPM:g} rpm; got {sp}")
    listed = [k for k in SCHEDULE_GAINS if k in t]
    if not listed:
        raise DesignError(p, f"schedules no gain; expected some of {list(SCHEDULE_GAINS)}")
    units = {"kP": "counts/count", "kI": "1/s", "kD": "s", "cross_kP": "s/rad"}
    gains = []
    for k in listed:
        fld = f"{p}.{k}"
        if k.startswith("cross_"):
            if not has_cross:
                raise DesignError(fld, "a scheduled cross gain needs a [controller.cross] table")
            raise DesignError(
                fld,
                "a scheduled cross gain (W times a gain linear in W) makes the loop quadratic "
                "in speed, which the exact speed certificate does not cover; give the constant "
                f"controller.cross.{k[6:]} instead",
            )
        v = _numbers(t[k], fld, units.get(k, "s^2/rad"))
        if len(v) != len(sp):
            raise DesignError(
                fld,
                f"expected one value per breakpoint of {p}.speed_rpm ({len(sp)}); got {len(v)}",
            )
        for x in v:
            if (k == "kP" and not x > 0) or x < 0:
                raise DesignError(
                    fld, f"must be {'> 0' if k == 'kP' else '>= 0'} at every breakpoint; got {x:g}"
                )
        gains.append((k, tuple(v)))
    return GainSchedule(speeds=tuple(x * RPM for x in sp), gains=tuple(gains))


def _matrix(v: Any, fld: str) -> tuple[tuple[float, ...], ...]:
    """A list of equal-length lists of finite numbers (may be empty: a static controller)."""
    if not isinstance(v, list) or not all(isinstance(r, list) for r in v):
        raise DesignError(fld, f"expected a list of lists of numbers (a matrix); got {_show(v)}")
    rows = tuple(tuple(_as_float(x, fld, "(-)") for x in r) for r in v)
    if len({len(r) for r in rows}) > 1:
        raise DesignError(fld, f"rows of unequal length {[len(r) for r in rows]}")
    return rows


def _parse_ss(t: Mapping) -> tuple:
    import numpy as np

    p = "controller"
    for k in ("A", "B", "C", "D"):
        if k not in t:
            raise DesignError(f"{p}.{k}", "missing; controller.type = 'ss' needs A, B, C and D")
    A, B, C, D = (_matrix(t[k], f"{p}.{k}") for k in ("A", "B", "C", "D"))
    n = len(A)
    m = len(D[0]) if D else 0
    q = len(D)
    if (q, m) not in ((1, 1), (4, 4)):
        raise DesignError(
            f"{p}.D",
            f"expected 1x1 (SISO, on every channel) or 4x4 (xu, xd, yu, yd); got {q}x{m}",
        )
    if n * (4 if m == 1 else 1) > MAX_CONTROLLER_STATES:
        raise DesignError(
            f"{p}.A",
            f"at most {MAX_CONTROLLER_STATES} controller states over the four channels; got "
            f"{n} states" + (" (SISO, times 4 channels)" if m == 1 else ""),
        )
    for k, M, shape in (("A", A, (n, n)), ("B", B, (n, m)), ("C", C, (q, n))):
        got = (len(M), len(M[0]) if M else 0)
        if n and got != shape:
            raise DesignError(
                f"{p}.{k}", f"expected shape {shape[0]}x{shape[1]}; got {got[0]}x{got[1]}"
            )
        if not n and any(len(r) for r in M) and k != "A":
            raise DesignError(f"{p}.{k}", f"expected no columns/rows with A empty; got {_show(M)}")
    if n:
        Am = np.array(A, float)
        lam = np.linalg.eigvals(Am)
        _refuse_unstable(lam, f"{p}.A", Am)
    return (A, B if n else (), C if n else (), D)


def _refuse_unstable(roots, fld: str, A=None) -> None:
    """Refuse a controller that is unstable: a pole with Re > 0, or a repeated pole on the
    imaginary axis that is a Jordan block (a double integrator grows like t). For a transfer
    function (``A`` None) every repeated root is one; for a state space, a repeated axis
    eigenvalue is fine where its eigenvectors span it (four channel integrators side by side)."""
    import numpy as np

    roots = np.asarray(roots, complex)
    scale = max(1.0, float(np.max(np.abs(roots)))) if roots.size else 1.0
    bad = roots[roots.real > 1e-9 * scale]
    if bad.size:
        raise DesignError(
            fld,
            f"an unstable controller (pole at {complex(bad[0]):.4g} rad/s); expected poles with "
            "real part <= 0 (an integrator at 0 is fine)",
        )
    axis = roots[np.abs(roots.real) <= 1e-9 * scale]
    for r in axis:
        m = int(np.sum(np.abs(axis - r) <= 1e-6 * scale))
        if m < 2:
            continue
        if A is not None:
            sv = np.linalg.svd(A - r * np.eye(A.shape[0]), compute_uv=False)
            if int(np.sum(sv <= 1e-9 * max(sv[0], 1.0))) >= m:
                continue  # as many eigenvectors as poles there: no growth
        raise DesignError(
            fld,
            f"an unstable controller (pole at {complex(r):.4g} rad/s repeated {m} times on the "
            "imaginary axis: a double integrator grows without bound); expected poles with "
            "real part < 0, or simple poles on the axis (one integrator)",
        )


def _parse_tf(t: Mapping, chans: Mapping) -> tuple:
    import numpy as np

    out = []
    for c in CHANNELS:
        over = _table(chans, c, "controller.channels", required=False)
        _check_keys(over, {"num", "den"}, f"controller.channels.{c}")
        merged = {k: t[k] for k in ("num", "den") if k in t} | over
        p = f"controller.channels.{c}" if over else "controller"
        polys = []
        for k in ("num", "den"):
            fld = f"{p}.{k}"
            if k not in merged:
                raise DesignError(
                    fld, "missing; controller.type = 'tf' needs num and den (shared or per channel)"
                )
            v = merged[k]
            if not isinstance(v, list) or not v or len(v) > MAX_CONTROLLER_STATES + 1:
                raise DesignError(
                    fld,
                    f"expected a list of 1 to {MAX_CONTROLLER_STATES + 1} coefficients "
                    f"(descending powers of s); got {_show(v)}",
                )
            polys.append(tuple(_as_float(x, fld, "(-)") for x in v))
        num, den = polys
        if den[0] == 0.0:
            raise DesignError(f"{p}.den", f"the leading coefficient must not be 0; got {list(den)}")
        while len(num) > 1 and num[0] == 0.0:
            num = num[1:]
        if len(num) > len(den):
            raise DesignError(
                f"{p}.num",
                f"an improper transfer function (numerator degree {len(num) - 1} > denominator "
                f"degree {len(den) - 1}); expected a proper one",
            )
        if len(den) > 1:
            _refuse_unstable(np.roots(den), f"{p}.den")
        out.append((num, den))
    states = sum(len(d) - 1 for _, d in out)
    if states > MAX_CONTROLLER_STATES:
        raise DesignError(
            "controller.den",
            f"at most {MAX_CONTROLLER_STATES} controller states over the four channels; the "
            f"denominators' degrees sum to {states}",
        )
    return tuple(out)


def design_from_dict(raw: Mapping[str, Any], source: str = "", sha256: str = "") -> Design:
    """Validate a nested dict (as read from TOML, edge units) into a :class:`Design`.

    Raises
    ------
    DesignError
        Naming the field, the value and what was expected, for missing or unknown keys,
        wrong types, non-positive or non-finite physical values, bearings or sensors on the
        same side of the centre, a maximum current below the bias, or an empty/negative
        speed range.
    """
    if not isinstance(raw, Mapping):
        raise DesignError("", f"a design must be a table; got {type(raw).__name__}")
    raw = _plain(raw, "")
    _check_keys(raw, _TOP_KEYS, "")
    name = _text(raw, "name", "unnamed", MAX_NAME, free=False)
    if not name.strip():
        raise DesignError("name", "must not be empty")
    description = _text(raw, "description", "", MAX_STRING, free=True)

    # rotor
    t = _table(raw, "rotor", "")
    _check_keys(
        t,
        {"mass", "Jp", "Jd", "unbalance_mass", "unbalance_radius", "unbalance_phase_deg"},
        "rotor",
    )
    rotor = Rotor(
        mass=_number(t, "mass", "rotor", unit="kg", positive=True),
        Jp=_number(t, "Jp", "rotor", unit="kg m^2", positive=True),
        Jd=_number(t, "Jd", "rotor", unit="kg m^2", positive=True),
        unbalance_mass=_number(t, "unbalance_mass", "rotor", unit="kg", default=0.0, nonneg=True),
        unbalance_radius=_number(
            t,
            "unbalance_radius",
            "rotor",
            unit="m",
            default=0.0,
            nonneg=True,
            maximum=MAX_DISTANCE,
            slip="metres",
        ),
        unbalance_phase=math.radians(
            _number(t, "unbalance_phase_deg", "rotor", unit="deg", default=0.0)
        ),
    )

    # bearings
    t = _table(raw, "bearings", "")
    _check_keys(
        t,
        {"Ki", "Kh", "l_mu", "l_md", "clearance_um", "bias_current", "max_current"},
        "bearings",
    )
    l_mu = _number(t, "l_mu", "bearings", unit="m", maximum=MAX_DISTANCE, slip="metres")
    l_md = _number(t, "l_md", "bearings", unit="m", maximum=MAX_DISTANCE, slip="metres")
    for key, val in (("l_mu", l_mu), ("l_md", l_md)):
        if not val > 0:
            raise DesignError(
                f"bearings.{key}",
                f"must be > 0 m (a distance from the rotor centre, upper bearing above and lower "
                f"below); got {val:g}, which puts both bearings on the same side of the centre",
            )
    bias = _number(t, "bias_current", "bearings", unit="A", positive=True)
    imax = _number(t, "max_current", "bearings", unit="A", positive=True)
    if imax < bias:
        raise DesignError(
            "bearings.max_current",
            f"must be >= bearings.bias_current = {bias:g} A; got {imax:g} A",
        )
    bearings = Bearings(
        Ki=_per_channel(t, "Ki", "bearings", "N/A"),
        Kh=_per_channel(t, "Kh", "bearings", "N/m"),
        l_mu=l_mu,
        l_md=l_md,
        clearance=_clearance(t) * 1e-6,
        bias_current=bias,
        max_current=imax,
    )

    # sensors
    t = _table(raw, "sensors", "")
    _check_keys(t, {"ks", "l_su", "l_sd", "adc_gain"}, "sensors")
    l_su = _number(t, "l_su", "sensors", unit="m", maximum=MAX_DISTANCE, slip="metres")
    l_sd = _number(t, "l_sd", "sensors", unit="m", maximum=MAX_DISTANCE, slip="metres")
    for key, val in (("l_su", l_su), ("l_sd", l_sd)):
        if not val > 0:
            raise DesignError(
                f"sensors.{key}",
                f"must be > 0 m (a distance from the rotor centre, upper sensor above and lower "
                f"below); got {val:g}, which puts both sensors on the same side of the centre",
            )
    ks = _number(t, "ks", "sensors", unit="V/m", positive=True)
    if ks < MIN_KS:
        raise DesignError(
            "sensors.ks",
            f"expects V/m; got {ks:g} (a sensitivity under {MIN_KS:g} V/m = "
            f"{MIN_KS / 1e3:g} V/mm: V/mm given? {ks:g} V/mm is {ks * 1e3:g} V/m)",
        )
    sensors = Sensors(
        ks=ks,
        l_su=l_su,
        l_sd=l_sd,
        adc_gain=_number(t, "adc_gain", "sensors", unit="counts/V", positive=True),
    )

    # amplifier
    t = _table(raw, "amplifier", "")
    _check_keys(t, {"gain", "time_constant"}, "amplifier")
    amplifier = Amplifier(
        gain=_number(t, "gain", "amplifier", unit="A/count", positive=True),
        time_constant=_number(
            t,
            "time_constant",
            "amplifier",
            unit="s",
            positive=True,
            maximum=MAX_AMP_TIME_CONSTANT,
            slip="seconds",
        ),
    )

    # controller
    t = _table(raw, "controller", "")
    ctype, gains, cross, schedule, lti_ss, lti_tf = _parse_controller(t)
    Ts = _number(
        t, "Ts", "controller", unit="s", default=0.0, nonneg=True, maximum=MAX_TS, slip="seconds"
    )
    if 0 < Ts < MIN_TS:
        raise DesignError(
            "controller.Ts",
            f"must be 0 (continuous) or >= {MIN_TS:g} s (a {1 / MIN_TS / 1e6:g} MHz "
            f"controller); got {Ts:g}",
        )
    nd = _integer(t, "delay_samples", "controller", 0, maximum=MAX_DELAY_SAMPLES)
    if nd * Ts > MAX_DELAY * (1 + 1e-12):
        raise DesignError(
            "controller.delay_samples",
            f"delay_samples * Ts must be <= {MAX_DELAY:g} s; got {nd} * {Ts:g} s = {nd * Ts:g} s",
        )
    controller = Controller(
        type=ctype,
        channels=tuple(gains),
        cross=cross,
        schedule=schedule,
        ss=lti_ss,
        tf=lti_tf,
        Ts=Ts,
        delay_samples=nd,
        delay=_number(
            t,
            "delay",
            "controller",
            unit="s",
            default=0.0,
            nonneg=True,
            maximum=MAX_DELAY,
            slip="seconds",
        ),
        pade_order=_integer(t, "pade_order", "controller", 3, minimum=1, maximum=MAX_PADE_ORDER),
        discretization=_string(
            t, "discretization", "controller", "tustin", choices=("tustin", "zoh", "backward")
        ),
    )
    if controller.delay_samples > 0 and controller.Ts == 0:
        raise DesignError(
            "controller.delay_samples",
            f"needs a sampling period controller.Ts > 0 s; got delay_samples = "
            f"{controller.delay_samples} with Ts = 0 (use controller.delay in seconds instead)",
        )

    # base
    t = _table(raw, "base", "", required=False)
    _check_keys(
        t, {"model", "JD", "pivot_offset", "attitude_bandwidth_hz", "attitude_damping"}, "base"
    )
    piv = t.get("pivot_offset", [0.0, 0.0, 0.0])
    if not isinstance(piv, list | tuple) or len(piv) != 3:
        raise DesignError("base.pivot_offset", f"expected [x, y, z] finite (m); got {_show(piv)}")
    piv = [_as_float(x, "base.pivot_offset", "m") for x in piv]
    base = Base(
        model=_string(t, "model", "base", "prescribed", choices=BASE_MODELS),
        JD=_number(t, "JD", "base", unit="kg m^2", default=125.0, positive=True),
        pivot_offset=tuple(float(x) for x in piv),
        attitude_bandwidth=2
        * math.pi
        * _number(t, "attitude_bandwidth_hz", "base", unit="Hz", default=0.0, nonneg=True),
        attitude_damping=_number(
            t, "attitude_damping", "base", unit="(-)", default=0.7, positive=True
        ),
    )

    # speed
    t = _table(raw, "speed", "")
    _check_keys(t, {"min_rpm", "max_rpm", "nominal_rpm"}, "speed")
    smin = _number(t, "min_rpm", "speed", unit="rpm", default=0.0)
    smax = _number(t, "max_rpm", "speed", unit="rpm", maximum=MAX_SPEED_RPM)
    if smin < 0:
        raise DesignError("speed.min_rpm", f"must be >= 0 rpm; got {smin:g}")
    if smax < 0:
        raise DesignError("speed.max_rpm", f"must be >= 0 rpm; got {smax:g}")
    if not smax > smin:
        raise DesignError(
            "speed.max_rpm",
            f"must be > speed.min_rpm = {smin:g} rpm (the speed range is empty); got {smax:g}",
        )
    snom = _number(t, "nominal_rpm", "speed", unit="rpm", default=smax)
    per_rad_s = 1.0 / RPM  # rpm per rad/s
    if snom > smax and "nominal_rpm" in t and snom <= smax * per_rad_s <= 3.0 * snom:
        # read as rad/s, the top of the range holds the nominal speed and is at most 3 times
        # it (a range top a little above the nominal): the slip is in max_rpm (3000 rpm
        # nominal with max_rpm = 418.9, 4000 rpm in rad/s); otherwise nominal_rpm is blamed
        raise DesignError(
            "speed.max_rpm",
            f"expects rpm; got {smax:g}, below speed.nominal_rpm = {snom:g} rpm "
            f"({smax:g} rad/s is {smax * per_rad_s:.6g} rpm: rad/s given?)",
        )
    if not smin <= snom <= smax:
        raise DesignError(
            "speed.nominal_rpm", f"must lie in [{smin:g}, {smax:g}] rpm; got {snom:g}"
        )
    speed = SpeedRange(min=smin * RPM, max=smax * RPM, nominal=snom * RPM)

    # limits
    t = _table(raw, "limits", "", required=False)
    _check_keys(t, {"displacement_zones", "sensitivity_zones"}, "limits")
    zones = {}
    # the standards' boundaries (ISO 14839-2 on displacement, 14839-3 on |S|): a design file
    # may tighten them, never loosen them (the zone letters and the margin defaults the gates
    # derive from them would otherwise pass a design the standard puts in a worse zone)
    for key, std, floor in (
        ("displacement_zones", (0.3, 0.4, 0.5), 0.0),
        ("sensitivity_zones", (3.0, 4.0, 5.0), 1.0),
    ):
        v = t.get(key, list(std))
        fld = f"limits.{key}"
        if not isinstance(v, list | tuple) or len(v) != 3:
            raise DesignError(fld, f"expected three increasing numbers; got {_show(v)}")
        v = tuple(_as_float(x, fld, "(-)") for x in v)
        if not (all(math.isfinite(x) and x > floor for x in v) and v[0] < v[1] < v[2]):
            raise DesignError(
                fld, f"expected three increasing numbers above {floor:g}; got {list(v)}"
            )
        if any(x > b for x, b in zip(v, std, strict=True)):
            raise DesignError(
                fld,
                f"the standard's boundaries are {list(std)}; a design file may tighten them, "
                f"not loosen them; got {list(v)}",
            )
        zones[key] = v
    limits = Limits(**zones)

    # feedforward
    t = _table(raw, "feedforward", "", required=False)
    _check_keys(
        t,
        {
            "lambda",
            "rate_gain",
            "accel_gain",
            "inversion_bandwidth_hz",
            "gyro_scale_error",
            "gyro_bias",
            "gyro_bandwidth_hz",
            "gyro_delay",
            "accel_bandwidth_hz",
            "speed_error",
            "mismatch",
            "n_scenarios",
            "n_certify",
            "seed",
        },
        "feedforward",
    )
    p = "feedforward"
    gyro_bw = _number(t, "gyro_bandwidth_hz", p, unit="Hz", default=0.0, nonneg=True)
    feedforward = Feedforward(
        lam=_number(t, "lambda", p, unit="(-)", default=1.0),
        rate_gain=_number(t, "rate_gain", p, unit="(-)", default=1.0),
        accel_gain=_number(t, "accel_gain", p, unit="(-)", default=1.0),
        inversion_bandwidth=2
        * math.pi
        * _number(t, "inversion_bandwidth_hz", p, unit="Hz", default=2000.0, positive=True),
        gyro_scale_error=_number(t, "gyro_scale_error", p, unit="(-)", default=0.0),
        gyro_bias=_number(t, "gyro_bias", p, unit="rad/s", default=0.0),
        gyro_bandwidth=2 * math.pi * gyro_bw if gyro_bw > 0 else math.inf,
        gyro_delay=_number(
            t,
            "gyro_delay",
            p,
            unit="s",
            default=0.0,
            nonneg=True,
            maximum=MAX_GYRO_DELAY,
            slip="seconds",
        ),
        accel_bandwidth=2
        * math.pi
        * _number(t, "accel_bandwidth_hz", p, unit="Hz", default=50.0, positive=True),
        speed_error=_number(t, "speed_error", p, unit="(-)", default=0.0),
        mismatch=_param_box(
            _table(t, "mismatch", p, required=False), "feedforward.mismatch", MISMATCH_PARAMETERS
        ),
        n_scenarios=_integer(t, "n_scenarios", p, 1000, minimum=1, maximum=MAX_N_SCENARIOS),
        n_certify=_integer(t, "n_certify", p, 10000, minimum=1, maximum=MAX_N_CERTIFY),
        seed=_integer(t, "seed", p, 0, maximum=MAX_SEED),
    )

    # gates
    t = _table(raw, "gates", "", required=False)
    gdef = Gates()
    gate_num = {
        "min_gain_margin_down_db": "dB",
        "min_gain_margin_up_db": "dB",
        "min_phase_margin_deg": "deg",
        "min_disk_margin": "(-)",
        "min_multiloop_disk_margin": "(-)",
        "min_damping_ratio": "(-)",
        "max_displacement_fraction": "of clearance",
        "max_current_fraction": "of max current",
        "max_ff_worst_tilt_deg": "deg",
        "max_ff_envelope_tilt_deg": "deg",
        **SYNC_GATE_KEYS,
    }
    margin_keys = tuple(zone_margins(3.0))
    _check_keys(
        t,
        set(gate_num)
        | {"stable", "max_zone", "maneuvers", "maneuver_speeds_rpm", "min_gain_margin_db", "box"},
        "gates",
    )
    if "min_gain_margin_db" in t:
        both = [k for k in ("min_gain_margin_down_db", "min_gain_margin_up_db") if k in t]
        if both:
            raise DesignError(
                "gates.min_gain_margin_db",
                f"sets both sides of the gain margin; give it or {' and '.join(both)}, not both",
            )
        t = dict(t)
        v = t.pop("min_gain_margin_db")
        if v is not False:  # validated under its own name
            v = _number(
                {"min_gain_margin_db": v}, "min_gain_margin_db", "gates", unit="dB", nonneg=True
            )
        t["min_gain_margin_down_db"] = t["min_gain_margin_up_db"] = v
    zones = limits.sensitivity_zones
    gkw: dict[str, Any] = dict(zone_margins(zones[0]))
    explicit: dict[str, Any] = {}
    for k, unit in gate_num.items():
        if k in t:
            if t[k] is False:
                gkw[k] = explicit[k] = None  # "false" disables the gate
            else:
                gkw[k] = explicit[k] = _number(t, k, "gates", unit=unit, nonneg=True)
    if "stable" in t:
        if not isinstance(t["stable"], bool):
            raise DesignError("gates.stable", f"expected true or false; got {_show(t['stable'])}")
        gkw["stable"] = t["stable"]
    gkw["max_zone"] = _string(t, "max_zone", "gates", gdef.max_zone, choices=("A", "B", "C", "D"))
    if "maneuvers" in t:
        m = t["maneuvers"]
        if not isinstance(m, list) or not all(isinstance(x, str) for x in m):
            raise DesignError(
                "gates.maneuvers", f"expected a list of names like ['A', 'B']; got {_show(m)}"
            )
        bad = [x for x in m if x not in MANEUVER_NAMES]
        if bad:
            raise DesignError(
                "gates.maneuvers",
                f"expected names from {list(MANEUVER_NAMES)}; got {_show(bad[0])}",
            )
        gkw["maneuvers"] = tuple(dict.fromkeys(m))
    if "maneuver_speeds_rpm" in t:
        m = t["maneuver_speeds_rpm"]
        lo_r, hi_r = speed.min / RPM, speed.max / RPM
        ok = (
            isinstance(m, list)
            and 1 <= len(m) <= 16
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in m)
        )
        if not ok or not all(math.isfinite(x) and lo_r - 1e-9 <= x <= hi_r + 1e-9 for x in m):
            raise DesignError(
                "gates.maneuver_speeds_rpm",
                f"expected a list of 1 to 16 speeds (rpm) in the speed range {lo_r:g}-{hi_r:g} "
                f"rpm; got {_show(m)}",
            )
        gkw["maneuver_speeds"] = tuple(sorted({float(x) * RPM for x in m}))
    # the box: each limit defaults to the nominal one; a looser box zone moves the margin
    # defaults the file does not set to what that zone's boundary guarantees
    tb = _table(t, "box", "gates", required=False)
    _check_keys(tb, set(margin_keys) | {"stable", "max_zone"}, "gates.box")
    bkw: dict[str, Any] = {k: gkw[k] for k in margin_keys}
    bkw["stable"] = gkw.get("stable", True)
    bkw["max_zone"] = _string(tb, "max_zone", "gates.box", gkw["max_zone"], choices=tuple("ABCD"))
    zi = "ABCD".index(bkw["max_zone"])
    if zi > "ABCD".index(gkw["max_zone"]) and zi < 3:
        for k, v in zone_margins(zones[zi]).items():
            if k not in explicit:
                bkw[k] = v
    for k in margin_keys:
        if k in tb:
            bkw[k] = (
                None
                if tb[k] is False
                else _number(tb, k, "gates.box", unit=gate_num[k], nonneg=True)
            )
    if "stable" in tb:
        if not isinstance(tb["stable"], bool):
            raise DesignError(
                "gates.box.stable", f"expected true or false; got {_show(tb['stable'])}"
            )
        bkw["stable"] = tb["stable"]
    gkw["box"] = BoxGates(**bkw)
    gates = Gates(**gkw)

    # uncertainty
    t = _table(raw, "uncertainty", "", required=False)
    uncertainty = _param_box(t, "uncertainty", UNCERTAIN_PARAMETERS)
    _check_box_ends(uncertainty, rotor, bearings, sensors, amplifier, controller)

    unbalance = _parse_unbalance(raw, _table(raw, "rotor", ""))
    runout = _parse_runout(raw)
    notch = _parse_notch(raw)

    if not sha256:
        sha256 = hashlib.sha256(_dumps(raw).encode()).hexdigest()
    return Design(
        name=name,
        description=description,
        rotor=rotor,
        bearings=bearings,
        sensors=sensors,
        amplifier=amplifier,
        controller=controller,
        base=base,
        speed=speed,
        limits=limits,
        feedforward=feedforward,
        gates=gates,
        uncertainty=uncertainty,
        raw=raw,
        source=source,
        sha256=sha256,
        unbalance=unbalance,
        runout=runout,
        notch=notch,
    )


def list_presets() -> list[str]:
    """Names of the built-in designs (package data under ``amb_design/presets``)."""
    root = resources.files("amb_design.presets")
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_design(name_or_path: str | os.PathLike = "seed_table1") -> Design:
    """Load and validate a design.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in preset name (see :func:`list_presets`) or a path to a TOML file.

    Returns
    -------
    Design

    Raises
    ------
    DesignError
        If the file cannot be found or read, is not valid TOML, or fails validation.

    Examples
    --------
    >>> from amb_design import load_design
    >>> load_design("seed_table1").name
    'seed_table1'
    """
    s = os.fspath(name_or_path)
    path = Path(s)
    if "\x00" in s:
        raise DesignError("design", f"no design file at {_show(s)}")
    if path.suffix == ".toml" or path.exists() or os.sep in s:
        if not path.is_file():
            raise DesignError("design", f"no design file at {_show(s, 200)}")
        try:
            with open(path, "rb") as fh:
                data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise DesignError("design", f"cannot read {_show(s, 200)}: {exc.strerror}") from None
        if len(data) > MAX_FILE_BYTES:
            raise DesignError(
                "design", f"{_show(s, 200)} is larger than {MAX_FILE_BYTES} bytes; not a design"
            )
        source = str(path)
    else:
        if s not in list_presets():
            raise DesignError(
                "design",
                f"unknown preset {_show(s)}; expected a file path or one of {list_presets()}",
            )
        data = resources.files("amb_design.presets").joinpath(f"{s}.toml").read_bytes()
        source = f"preset:{s}"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise DesignError(
            "design", f"{_show(source, 200)} is not UTF-8 (byte {exc.start}, line {line})"
        ) from None
    try:
        raw = tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise DesignError("design", f"{_show(source, 200)} is not valid TOML: {exc}") from None
    except RecursionError:
        raise DesignError(
            "design", f"{_show(source, 200)}: arrays or tables nested too deep to read"
        ) from None
    except ValueError as exc:  # e.g. an integer over the int/str conversion limit
        raise DesignError(
            "design", f"{_show(source, 200)} is not a readable design: {str(exc)[:200]}"
        ) from None
    return design_from_dict(raw, source=source, sha256=hashlib.sha256(data).hexdigest())


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------
_ESCAPES = {
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
    '"': '\\"',
    "\\": "\\\\",
}
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(v: str) -> str:
    """A TOML basic string: backslash, quote and every control character (U+0000-U+001F,
    U+007F) escaped, the rest as is (TOML files are UTF-8)."""
    out = []
    for ch in v:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.fullmatch(k) else _toml_string(k)


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return int.__repr__(v)
    if isinstance(v, float):
        v = float(v)  # a float subclass (numpy) prints as a plain float
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    import datetime

    if isinstance(v, datetime.date | datetime.time):
        return v.isoformat()
    raise DesignError("", f"cannot write a value of type {type(v).__name__} to TOML")


def _dumps(raw: Mapping[str, Any]) -> str:
    lines: list[str] = []

    def emit(tbl: Mapping, path: str) -> None:
        scalars = {k: v for k, v in tbl.items() if not isinstance(v, Mapping)}
        subs = {k: v for k, v in tbl.items() if isinstance(v, Mapping)}
        if path and (scalars or not subs):
            lines.append(f"\n[{path}]")
        for k, v in scalars.items():
            lines.append(f"{_toml_key(k)} = {_fmt(v)}")
        for k, v in subs.items():
            emit(v, f"{path}.{_toml_key(k)}" if path else _toml_key(k))

    emit(raw, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def design_text(design: Design) -> str:
    """The TOML text :func:`dump_design` writes: a ``# written by amb_design`` header line,
    then the design in file units."""
    return f"# written by amb_design.dump_design from {design.source or design.name}\n" + _dumps(
        design.to_dict()
    )


def dump_design(design: Design, path: str | os.PathLike) -> Path:
    """Write a design to a TOML file that :func:`load_design` reads back to an equal design.

    The file is written to a temporary name beside the target and renamed, so a failure
    never leaves half a file.

    Parameters
    ----------
    design : Design
    path : str or path-like
        Target file.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    text = design_text(design)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"no folder {str(path.parent)!r} to write {path.name!r} in")
    from ._output import write_atomic

    return write_atomic(path, text)
