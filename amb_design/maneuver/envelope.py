"""How agile may the spacecraft be? The maneuver envelope over rotor speed.

For each rotor speed, the largest peak base rate (at a fixed angular acceleration) or the largest
angular acceleration (at a fixed peak rate) of the seed-shaped maneuver that keeps the radial
bearing displacement and the coil currents inside their limits.

Method (exact for the linear model). The response to a rate ramp from 0 to 1 rad/s over one
grid step, ``y1``, is simulated once per speed and axis (rate FOH, acceleration ZOH: exact). A
ramp of duration ``T = M*dt`` is the sum of ``M`` such steps scaled by ``1/M``, so its response
is a moving sum of ``y1``; the whole maneuver (ramp up, reversal ramp of ``2T``, final ramp) is
three shifted ramp responses times the peak rate. Every candidate (rate, acceleration) then
costs a few cumulative sums, and the limit is found by a bracketing root finder (Illinois) on
the exact peaks. The only
approximation is that ``T`` is rounded to the grid (relative error ``<= dt/(2T)`` in the
acceleration). A combined maneuver (``"both"``) is the sum of the x and y responses
(superposition).

Where it is not linear: the limits themselves. The peak responses scale linearly with the rate
at fixed ramp time, but the allowed rate depends on the ramp time through the dynamics, hence
the search. The current limit is affine in the control current (coil = bias +- control); with
``min(i0, max_current - i0)`` it becomes a bound on the control current magnitude. Past that
bound a real amplifier saturates (``simulate(..., nonlinear=True)``) and nothing here applies.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import closed_loop_family, illinois, simulate_lti
from .limits import current_limit
from .profiles import maneuver_A, maneuver_B
from .response import default_dt, simulate

__all__ = ["ManeuverEnvelope", "maneuver_envelope", "maneuver_peaks"]

_KINDS = ("rate", "accel")
_AX = ("x", "y", "both")


@dataclass(frozen=True)
class ManeuverEnvelope:
    """Allowed maneuver amplitude per rotor speed and axis.

    Attributes
    ----------
    speeds : (S,) ndarray
        Rotor speeds (rad/s).
    kind : str
        ``"rate"``: allowed peak rate (rad/s) at the fixed acceleration ``accel``;
        ``"accel"``: allowed acceleration (rad/s^2) at the fixed peak rate ``peak_rate``.
    axes : tuple of str
    allowed : dict of str to (S,) ndarray
        Per axis, the allowed value (rad/s or rad/s^2). ``inf`` where no limit is reached up to
        the search cap (``cap``).
    limiting : dict of str to list of str
        Per axis and speed, which limit binds (``"displacement"`` or ``"current"``, or ``"cap"``).
    accel, peak_rate : float
        The fixed acceleration (kind "rate") or peak rate (kind "accel") of the maneuver.
    displacement_limit, current_limit : float
        Radial displacement (m) and control-current magnitude (A) allowed.
    cap : float
        Upper end of the search (rad/s or rad/s^2).
    nominal_speed : float
        The design's nominal speed (rad/s).
    at_nominal : dict of str to float
        The allowed value at the nominal speed, per axis (computed there exactly).
    method : str
    """

    speeds: np.ndarray
    kind: str
    axes: tuple[str, ...]
    allowed: dict
    limiting: dict
    accel: float
    peak_rate: float
    displacement_limit: float
    current_limit: float
    cap: float
    nominal_speed: float
    at_nominal: dict
    method: str

    @property
    def unit(self) -> str:
        """Unit of the allowed values."""
        return "rad/s" if self.kind == "rate" else "rad/s^2"

    def to_dict(self) -> dict:
        """JSON-ready dict (SI; speeds also in rpm)."""

        def f(v):
            return None if not math.isfinite(v) else float(v)

        return {
            "kind": self.kind,
            "unit": self.unit,
            "speeds_rpm": [float(s / RPM) for s in self.speeds],
            "allowed": {a: [f(v) for v in self.allowed[a]] for a in self.axes},
            "limiting": {a: list(self.limiting[a]) for a in self.axes},
            "accel_rad_s2": self.accel,
            "peak_rate_rad_s": self.peak_rate,
            "displacement_limit_m": self.displacement_limit,
            "current_limit_a": self.current_limit,
            "cap": self.cap,
            "nominal_speed_rpm": self.nominal_speed / RPM,
            "at_nominal": {a: f(v) for a, v in self.at_nominal.items()},
            "method": self.method,
        }

    def plot(self, ax=None):
        """Allowed rate (deg/s) or acceleration (deg/s^2) vs rotor speed (rpm)."""
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(7, 4)) if ax is None else ax.figure
        ax = fig.add_subplot(111) if ax is None else ax
        rpm = self.speeds / RPM
        for a in self.axes:
            v = np.degrees(np.where(np.isfinite(self.allowed[a]), self.allowed[a], np.nan))
            ax.plot(rpm, v, marker="o", ms=3, label=f"about {a}")
        ax.axvline(self.nominal_speed / RPM, color="grey", ls=":", lw=0.8)
        ax.set_xlabel("rotor speed (rpm)")
        if self.kind == "rate":
            ax.set_ylabel("allowed peak base rate (deg/s)")
            ax.set_title(
                f"maneuver envelope at {math.degrees(self.accel):.3g} deg/s$^2$", fontsize=9
            )
        else:
            ax.set_ylabel("allowed base acceleration (deg/s$^2$)")
            ax.set_title(
                f"maneuver envelope at peak rate {math.degrees(self.peak_rate):.3g} deg/s",
                fontsize=9,
            )
        ax.set_yscale("log")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        return fig

    def _repr_html_(self) -> str:
        vals = ", ".join(f"{a}: {v:.4g} {self.unit}" for a, v in self.at_nominal.items())
        return (
            f"<b>ManeuverEnvelope</b> ({self.kind}) at {self.nominal_speed / RPM:.0f} rpm: {vals}"
        )


def _unit_ramp(design: Design, speed: float, axis: str, h: float, t_end: float) -> np.ndarray:
    """Response (bearing xu, xd, yu, yd; currents) to a 0 -> 1 rad/s ramp over one step."""
    fam = closed_loop_family(design)
    A, B, C, D = fam.at(speed)
    ins, outs = list(fam.inputs), list(fam.outputs)
    dts = fam.dt
    N = round(t_end / h) + 1
    rate = np.ones(N)
    rate[0] = 0.0
    acc = np.zeros(N)
    acc[0] = 1.0 / h
    if design.base.model == "coupled":
        raise InputError("design.base.model", "the envelope needs a prescribed or eq21 base")
    names = [f"thetadot_{axis}", f"thetaddot_{axis}"]
    cols = [ins.index(n) for n in names]
    rows = [outs.index(o) for o in (*CHANNELS, *(f"i_{c}" for c in CHANNELS))]
    t = np.arange(N) * h
    return simulate_lti(
        A,
        B[:, cols],
        C[rows],
        D[np.ix_(rows, cols)],
        t,
        np.column_stack([rate, acc]),
        method=["foh", "zoh"],
        dt=dts,
    )


def _grid_step(design, speed, dt, start, hold) -> float:
    if dt is not None:
        return float(dt)
    h = min(default_dt(design, speed), 1e-3)
    while abs(start / h - round(start / h)) > 1e-6 or abs(hold / h - round(hold / h)) > 1e-6:
        h /= 2
    return h


def _ramp(c: np.ndarray, M: int, n: int) -> np.ndarray:
    """Response to a 0 -> 1 ramp over M steps (first n samples), from the cumsum ``c`` of y1."""
    m = M
    out = c[:n].copy()
    if m < n:
        out[m:] -= c[: n - m]
    out /= m
    return out


def _peaks(c, h, w, a, start, hold):
    """Peak radial displacement (m) and control current (A) of the maneuver (w, a)."""
    M = max(1, round(w / a / h))
    ks = round(start / h)
    kh = round(hold / h)
    kr = ks + M + kh  # reversal start
    k3 = kr + 2 * M + kh  # final ramp start
    n = min(c.shape[0], k3 + M + round(4.0 / h) + 1)
    R1, R2 = _ramp(c, M, n), _ramp(c, 2 * M, n)
    y = np.zeros_like(R1)
    for k, R, f in ((ks, R1, 1.0), (kr, R2, -2.0), (k3, R1, 1.0)):
        if k < n:
            y[k:] += f * R[: n - k]
    y *= w
    r2 = max(float(np.max(y[:, 0] ** 2 + y[:, 2] ** 2)), float(np.max(y[:, 1] ** 2 + y[:, 3] ** 2)))
    return math.sqrt(r2), float(np.abs(y[:, 4:]).max())


def _search(g, cap, floor, v0, rtol):
    """Largest v in (floor, cap] with max(g(v)) <= 1: (v, binding limit), or None if cap is ok.

    Brackets the limit from a start ``v0`` by factors of 2, then regula falsi (Illinois) on
    ``max(g) - 1`` to ``rtol`` in v (:func:`amb_design.model.illinois`, keeping the final
    bracket: the feasible end is what an envelope must return).
    """

    def f(v):
        gd, gi = g(v)
        return max(gd, gi) - 1.0, ("displacement" if gd >= gi else "current")

    v = min(max(v0, floor), cap)
    fv, _ = f(v)
    if fv <= 0:  # expand upwards; the cap (longest ramps for kind "rate") only if reached
        lo, flo = v, fv
        while True:
            if lo >= cap:
                return None
            hi = min(2 * lo, cap)
            fhi, _ = f(hi)
            if fhi > 0:
                break
            lo, flo = hi, fhi
    else:  # shrink downwards; the floor (longest ramps for kind "accel") only if reached
        hi, fhi = v, fv
        while True:
            if hi <= floor:
                return 0.0, "peak rate too large at any acceleration"
            lo = max(hi / 2, floor)
            if lo < 1e-9 * v0:
                return 0.0, f(hi)[1]
            flo, _ = f(lo)
            if flo <= 0:
                break
            hi, fhi = lo, flo
    if hi - lo > rtol * hi:
        a, b, fa, fb = illinois(
            lambda x: np.array([f(float(x[0]))[0]]), [lo], [hi], [flo], [fhi], rtol, 200, True
        )
        (lo, _), (hi, _) = sorted(
            ((float(a[0]), float(fa[0])), (float(b[0]), float(fb[0]))), key=lambda e: e[1] > 0
        )  # the feasible end (f <= 0) first
    return lo, f(hi)[1]


def maneuver_envelope(
    design: Design,
    speeds: Sequence[float] | None = None,
    kind: str = "rate",
    axes: Sequence[str] = ("x", "y", "both"),
    accel: float = 0.1,
    peak_rate: float = 0.1,
    displacement_fraction: float | None = None,
    start: float = 4.0,
    hold: float = 5.0,
    dt: float | None = None,
    cap: float | None = None,
    rtol: float = 1e-3,
) -> ManeuverEnvelope:
    """The maneuver envelope: allowed peak rate or acceleration per rotor speed and axis.

    Parameters
    ----------
    design : Design
        A prescribed or eq21 base model.
    speeds : sequence of float, optional
        Rotor speeds (rad/s); default 7 speeds over the design's range, plus the nominal.
    kind : {"rate", "accel"}
        ``"rate"``: largest peak rate at the fixed ``accel``; ``"accel"``: largest
        acceleration at the fixed ``peak_rate``.
    axes : sequence of {"x", "y", "both"}
    accel : float
        Angular acceleration of the maneuver (rad/s^2) for kind "rate" (default maneuver A).
    peak_rate : float
        Peak rate (rad/s) for kind "accel" (default maneuver A).
    displacement_fraction : float, optional
        Allowed radial bearing displacement as a fraction of the backup clearance; default the
        ISO zone A/B boundary ``design.limits.displacement_zones[0]``.
    start, hold : float
        Start of the maneuver and length of each constant-rate hold (s) (5 s as in maneuver A).
    dt : float, optional
        Grid step (s); default :func:`default_dt` at each speed (at most 1 ms).
    cap : float, optional
        Search cap: default ``min(1 rad/s, 10 s * accel)`` (kind "rate": ramps up to 10 s) or
        10 rad/s^2 (kind "accel", searched down to ``peak_rate / 10 s``).
    rtol : float
        Relative tolerance of the root finder (Illinois) on the limit.

    Returns
    -------
    ManeuverEnvelope

    Examples
    --------
    >>> import amb_design as amb
    >>> env = maneuver_envelope(amb.load_design(), speeds=[3000 * amb.RPM], axes=("x",))
    >>> 0 < env.at_nominal["x"] < 1
    True
    """
    if kind not in _KINDS:
        raise InputError("kind", f"expected one of {_KINDS}; got {kind!r}")
    bad = [a for a in axes if a not in _AX]
    if bad or not axes:
        raise InputError("axes", f"expected a non-empty subset of {_AX}; got {tuple(axes)}")
    for nm, v in (("accel", accel), ("peak_rate", peak_rate), ("hold", hold)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(nm, f"must be > 0; got {v!r}")
    if design.base.model == "coupled":
        raise InputError("design.base.model", "the envelope needs a prescribed or eq21 base")
    sp = design.speed
    if speeds is None:
        speeds = np.union1d(np.linspace(sp.min, sp.max, 7), [sp.nominal])
    speeds = np.asarray(speeds, float).ravel()
    if speeds.size == 0 or not np.all(np.isfinite(speeds)):
        raise InputError("speeds", "expected finite speeds (rad/s)")
    frac = (
        design.limits.displacement_zones[0]
        if displacement_fraction is None
        else float(displacement_fraction)
    )
    d_lim = frac * design.bearings.clearance
    i_lim = current_limit(design)
    T_max = 10.0  # longest ramp searched (s)
    if cap is None:
        cap = min(1.0, accel * T_max) if kind == "rate" else 10.0
    cap = float(cap)
    floor = 0.0 if kind == "rate" else peak_rate / T_max
    allowed = {a: np.full(speeds.size, np.inf) for a in axes}
    limiting = {a: ["cap"] * speeds.size for a in axes}

    def ramp_time(v):
        return v / accel if kind == "rate" else peak_rate / v

    for i, s in enumerate(speeds):
        h = _grid_step(design, float(s), dt, start, hold)
        cache: dict[str, tuple[float, np.ndarray]] = {}

        def cum(axis, T, s=s, h=h, cache=cache):
            """Cumulative unit-ramp response of ``axis``, long enough for ramp time T."""
            need = start + 4 * T + 2 * hold + 4.0
            if axis == "both":
                cx, cy = cum("x", T), cum("y", T)
                n = min(cx.shape[0], cy.shape[0])
                if "both" not in cache or cache["both"][1].shape[0] != n:
                    cache["both"] = (0.0, cx[:n] + cy[:n])
                return cache["both"][1]
            if axis not in cache or cache[axis][0] < need:
                horizon = min(max(1.5 * need, 30.0), start + 4 * T_max + 2 * hold + 4.0)
                horizon = max(horizon, need)
                cache[axis] = (horizon, np.cumsum(_unit_ramp(design, s, axis, h, horizon), 0))
            return cache[axis][1]

        for a in axes:

            def g(v, a=a, h=h, cum=cum):
                w, acc = (v, accel) if kind == "rate" else (peak_rate, v)
                pd, pi = _peaks(cum(a, ramp_time(v)), h, w, acc, start, hold)
                return pd / d_lim, pi / i_lim

            found = _search(g, cap, floor, peak_rate if kind == "rate" else accel, rtol)
            if found is None:
                continue
            v, why = found
            allowed[a][i] = v
            limiting[a][i] = why
    k_nom = int(np.argmin(np.abs(speeds - sp.nominal)))
    if not math.isclose(speeds[k_nom], sp.nominal, rel_tol=1e-9, abs_tol=1e-9):
        nom = maneuver_envelope(
            design,
            [sp.nominal],
            kind,
            axes,
            accel,
            peak_rate,
            displacement_fraction,
            start,
            hold,
            dt,
            cap,
            rtol,
        )
        at_nom = nom.at_nominal
    else:
        at_nom = {a: float(allowed[a][k_nom]) for a in axes}
    method = (
        f"exact linear superposition of one-step ramp responses (default dt per speed), "
        f"Illinois root finder to "
        f"rtol {rtol:g}; ramp time rounded to the grid; limits: radial displacement "
        f"{frac:g} x clearance = {d_lim * 1e6:.4g} um, control current {i_lim:.4g} A "
        f"(both coils in [0, max_current])"
    )
    return ManeuverEnvelope(
        speeds=speeds,
        kind=kind,
        axes=tuple(axes),
        allowed=allowed,
        limiting=limiting,
        accel=float(accel),
        peak_rate=float(peak_rate),
        displacement_limit=d_lim,
        current_limit=i_lim,
        cap=cap,
        nominal_speed=sp.nominal,
        at_nominal=at_nom,
        method=method,
    )


def maneuver_peaks(
    design: Design,
    name: str = "A",
    speeds: Sequence[float] | None = None,
    axes: Sequence[str] = ("x", "y"),
    dt: float | None = None,
) -> dict:
    """Worst peaks of the seed's maneuver ``name`` ("A" or "B") over speeds and axes.

    ``dt`` is the output step of the runs (s; default :func:`default_dt`); the runs are exact
    at the grid points, so a coarser step only samples the peaks more sparsely.

    Returns a dict: ``peak_bearing_displacement`` (m, radial), ``displacement_channel``
    (``radial_u``/``radial_d`` and axis), ``displacement_time`` (s), ``peak_coil_current``
    (A, bias + |control|), ``current_channel``, ``current_time`` (s), ``speed`` (rad/s, of the
    worst displacement), ``peak_tilt`` (rad), ``current_speed`` (rad/s).

    Examples
    --------
    >>> import amb_design as amb
    >>> p = maneuver_peaks(amb.load_design(), "A", speeds=[3000 * amb.RPM], axes=("x",))
    >>> p["peak_coil_current"] > amb.load_design().bearings.bias_current
    True
    """
    makers = {"A": maneuver_A, "B": maneuver_B}
    if name not in makers:
        raise InputError("name", f"expected one of {sorted(makers)}; got {name!r}")
    sp = design.speed
    if speeds is None:
        speeds = np.union1d(np.linspace(sp.min, sp.max, 5), [sp.nominal])
    best = {"peak_bearing_displacement": -1.0, "peak_coil_current": -1.0, "peak_tilt": 0.0}
    for s in speeds:
        for ax in axes:
            r = simulate(design, makers[name](ax), speed=float(s), dt=dt)
            pk = r.peaks
            for plane in ("radial_u", "radial_d"):
                v, tt = pk[plane]
                if abs(v) > best["peak_bearing_displacement"]:
                    best.update(
                        peak_bearing_displacement=abs(v),
                        displacement_channel=f"{plane} ({name} about {ax})",
                        displacement_time=tt,
                        speed=float(s),
                    )
            for c in CHANNELS:
                v, tt = pk[f"i_{c}"]
                if r.bias_current + abs(v) > best["peak_coil_current"]:
                    best.update(
                        peak_coil_current=r.bias_current + abs(v),
                        current_channel=f"{c} ({name} about {ax})",
                        current_time=tt,
                        current_speed=float(s),
                    )
            tl = max(abs(pk["beta"][0]), abs(pk["alpha"][0]))
            best["peak_tilt"] = max(best["peak_tilt"], tl)
    return best
