"""The closed loop driven by a base maneuver: :func:`simulate` and :class:`ManeuverResult`.

Inputs to the closed loop (:func:`amb_design.closed_loop`), per base model:

* ``prescribed`` and ``eq21``: the body rates ``thetadot_x/y`` (first-order hold: the profile's
  rate is piecewise linear) and accelerations ``thetaddot_x/y`` (zero-order hold, value on
  ``[t_k, t_k+1)`` = ``(rate[k+1] - rate[k])/dt``, the exact derivative of the held rate). With a
  pivot offset having x or y components, the centripetal part ``thetadot x (thetadot x r)`` is
  fed to ``accel_x/y`` (first-order hold; the linear ``thetaddot x r`` part is in the model).
* ``coupled``: with ``base.attitude_bandwidth > 0`` the attitude command ``theta_cmd_x/y`` =
  the profile's angle (first-order hold); otherwise the base torque
  ``base_torque_x/y = (JD + Jd) * thetaddot`` (zero-order hold). The base then moves by its own
  dynamics; the profile is a command, not the base's actual motion.

Accuracy. For a continuous design the run is exact to rounding at the grid points when every
profile breakpoint lies on the grid (the default ``dt`` is chosen so); otherwise the input is the
piecewise-linear interpolant of the profile through the grid samples, which differs from the
profile by at most ``dt * max|jump of accel| / 4`` in rate inside a step that contains a
breakpoint. The centripetal input and the coupled-base angle command are quadratic between
breakpoints; their first-order hold errs by at most ``dt^2/8 * max|second derivative|``. For a
sampled design the loop is the exact discrete equivalent for inputs held over each period
(grid step = Ts): the base rate is held at its mean over each period (the midpoint value of the
linear rate) and the acceleration at its mean, a staircase that misses the continuous rate by at
most ``Ts * max|accel| / 2`` inside a period.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._lazy import lazy_module
from .._repr import rounded, short_repr
from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import (
    closed_loop_family,
    discretize,
    mechanical_model,
    simulate_lti,
    worst_key,
)
from ..model.speedcheck import speed_checked
from ..model.ties import argworst
from .limits import LimitCrossing, current_limit, find_crossings
from .profiles import RateProfile, centripetal_acceleration

ct = lazy_module("control")

__all__ = ["ManeuverResult", "default_dt", "simulate"]

_BASE_OUTPUTS = (
    "x",
    "beta",
    "y",
    "alpha",
    *CHANNELS,
    *(f"sensor_{c}" for c in CHANNELS),
    *(f"i_{c}" for c in CHANNELS),
    *(f"F_{c}" for c in CHANNELS),
    "M_beta",
    "M_alpha",
)
_FF_INPUTS = ("thetadot_x", "thetadot_y", "thetaddot_x", "thetaddot_y")
_FF_BIAS = ("gyro_bias_x", "gyro_bias_y")
_NICE = tuple(m * 10.0**k for k in range(-3, -8, -1) for m in (5.0, 2.0, 1.0))
#: Most output samples one run may hold (about 500 bytes each, measured: 2.5 GB at the bound).
MAX_SAMPLES = 5_000_000


# --------------------------------------------------------------------------------------------
# time step
# --------------------------------------------------------------------------------------------
def _on_grid(times: np.ndarray, h: float) -> bool:
    q = times / h
    return bool(np.all(np.abs(q - np.round(q)) < 1e-6))


def default_dt(
    design: Design,
    speed: float,
    profile: RateProfile | None = None,
    controller: ct.LTI | None = None,
) -> float:
    """The default output step (s) of :func:`simulate`.

    Sampled design: ``Ts``. Continuous design: the largest of 5, 2, 1 x 10^-k s (k = 3..7)
    that is at most ``2*pi/(40*w_max)`` and puts every breakpoint of ``profile`` on the grid,
    where ``w_max`` is the largest natural frequency (rad/s) among the closed-loop modes with
    damping ratio below 0.5 (the oscillatory modes that shape the peaks; well-damped fast modes,
    such as the amplifier lag, do not). 40 samples per period keep the sampled peak of a
    sinusoid within ``1 - cos(pi/40)`` = 0.3 % of the true peak. The run itself is exact at any
    step (see the module docstring); the step only sets how finely the output is sampled.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.maneuver import default_dt, maneuver_A
    >>> default_dt(amb.load_design(), 3000 * amb.RPM, maneuver_A())
    0.0002
    """
    if design.controller.sampled:
        return float(design.controller.Ts)
    lam = np.linalg.eigvals(closed_loop_family(design, controller).balanced(speed)[0])
    wn = np.abs(lam)
    zeta = np.where(wn > 0, -lam.real / np.where(wn > 0, wn, 1.0), 1.0)
    osc = wn[(zeta < 0.5) & (wn > 0)]
    w_max = float(osc.max()) if osc.size else float(wn.max())
    h_max = min(1e-3, 2 * math.pi / (40.0 * w_max))
    bps = profile.times if profile is not None else np.zeros(0)
    for h in _NICE:
        if h <= h_max * (1 + 1e-12) and _on_grid(bps, h):
            return h
    h = next((h for h in _NICE if h <= h_max), None)
    if h is None:
        raise InputError(
            "dt",
            f"the fastest lightly damped closed-loop mode ({w_max / (2 * math.pi):.4g} Hz) needs "
            f"a step below the smallest default {_NICE[-1]:g} s; give dt",
        )
    return h


# --------------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------------
@short_repr
@dataclass(frozen=True)
class ManeuverResult:
    """The closed-loop response to a base maneuver.

    Attributes
    ----------
    t : (N,) ndarray
        Time (s).
    beta, alpha : (N,) ndarray
        Rotor tilts about y and x relative to the base (rad).
    x, y : (N,) ndarray
        Rotor-centre displacements (m).
    bearing : (N, 4) ndarray
        Bearing displacements xu, xd, yu, yd (m).
    sensor : (N, 4) ndarray
        Measured sensor signals (m).
    current : (N, 4) ndarray
        Control current per channel (A), without bias; the coils of a differential pair carry
        ``bias_current +- current``. In a nonlinear run, the clipped current.
    force : (N, 4) ndarray
        Bearing forces (N).
    torque : (N, 2) ndarray
        Bearing torques M_beta, M_alpha (N m).
    rate, accel : (N, 2) ndarray
        The base rates (rad/s) and accelerations (rad/s^2) fed (for a coupled base: the
        profile's, which the base follows only approximately).
    speed : float
        Rotor speed (rad/s).
    profile : RateProfile
    design_name : str
    bias_current, max_current, clearance : float
        From the design (A, A, m).
    zones : tuple of 3 float
        Displacement zone boundaries (fractions of clearance).
    crossings : tuple of LimitCrossing
        Limits crossed (empty when none).
    exact : bool
        True when the run is exact at the grid points (see the module docstring).
    accuracy : str
        The accuracy statement for this run.
    inputs_used : str
        Which closed-loop inputs the maneuver drove, and how (hold).
    feedforward : str
        Description of the feedforward applied ("none" if none).
    nonlinear : bool
        Whether coil-current saturation was simulated.
    signals : dict of str to ndarray
        Extra closed-loop outputs requested with ``outputs=``.
    """

    t: np.ndarray
    beta: np.ndarray
    alpha: np.ndarray
    x: np.ndarray
    y: np.ndarray
    bearing: np.ndarray
    sensor: np.ndarray
    current: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    speed: float
    profile: RateProfile
    design_name: str
    bias_current: float
    max_current: float
    clearance: float
    zones: tuple[float, float, float]
    crossings: tuple[LimitCrossing, ...]
    exact: bool
    accuracy: str
    inputs_used: str
    feedforward: str = "none"
    nonlinear: bool = False
    signals: dict = field(default_factory=dict)

    # ---- derived signals ------------------------------------------------------------------
    @property
    def radial(self) -> np.ndarray:
        """(N, 2) radial displacement at the upper and lower bearing planes (m)."""
        b = self.bearing
        return np.column_stack([np.hypot(b[:, 0], b[:, 2]), np.hypot(b[:, 1], b[:, 3])])

    @property
    def coil_current(self) -> np.ndarray:
        """(N, 4) current of the more loaded coil of each pair, ``bias + |i|`` (A)."""
        return self.bias_current + np.abs(self.current)

    @property
    def coil_pair(self) -> np.ndarray:
        """(N, 4, 2) currents of the two coils of each pair, ``bias + i`` and ``bias - i`` (A).

        Values below zero or above ``max_current`` are what the linear model asks for; a real
        amplifier cannot deliver them (see ``crossings`` and ``simulate(nonlinear=True)``).
        """
        i = self.current[:, :, None]
        return self.bias_current + np.concatenate([i, -i], axis=2)

    @property
    def ok(self) -> bool:
        """True when no limit was crossed."""
        return not self.crossings

    def _peak(self, v: np.ndarray, after: float | None = None, before: float | None = None):
        m = np.ones(self.t.size, bool)
        if after is not None:
            m &= self.t >= after
        if before is not None:
            m &= self.t < before
        if not np.any(m):
            return float("nan"), float("nan")
        idx = np.flatnonzero(m)
        k = idx[argworst(np.abs(v[idx]))]  # a plateau: its first sample
        return float(v[k]), float(self.t[k])

    @property
    def peaks(self) -> dict[str, tuple[float, float]]:
        """Signed peak (largest magnitude) and its time, per signal: (value SI, time s)."""
        out = {
            "beta": self._peak(self.beta),
            "alpha": self._peak(self.alpha),
            "x": self._peak(self.x),
            "y": self._peak(self.y),
        }
        for j, c in enumerate(CHANNELS):
            out[c] = self._peak(self.bearing[:, j])
            out[f"i_{c}"] = self._peak(self.current[:, j])
        out["radial_u"] = self._peak(self.radial[:, 0])
        out["radial_d"] = self._peak(self.radial[:, 1])
        out["M_beta"] = self._peak(self.torque[:, 0])
        out["M_alpha"] = self._peak(self.torque[:, 1])
        return out

    def phase_peaks(self, signal: str = "tilt") -> list[tuple[float, float, float, float]]:
        """Peak of ``signal`` in each phase between profile breakpoints where the rate changes.

        Returns a list of (phase start s, phase end s, peak value SI, time s); the phases are
        [0, first ramp end + hold), [reversal start, ...), ... split at the starts of the
        acceleration segments. ``"tilt"`` is the larger of |beta| and |alpha|.
        """
        v = (
            np.maximum(np.abs(self.beta), np.abs(self.alpha))
            if signal == "tilt"
            else (self._signal(signal))
        )
        sl = self.profile.slopes
        starts = [float(self.profile.times[k]) for k in range(sl.shape[0]) if np.any(sl[k])]
        bounds = [*starts, float(self.t[-1]) + 1e-12]
        out = []
        for a, b in itertools.pairwise(bounds):
            pv, pt = self._peak(v, a, b)
            out.append((a, b, pv, pt))
        return out

    def _signal(self, name: str) -> np.ndarray:
        if name in ("beta", "alpha", "x", "y"):
            return getattr(self, name)
        if name in CHANNELS:
            return self.bearing[:, CHANNELS.index(name)]
        if name.startswith("i_") and name[2:] in CHANNELS:
            return self.current[:, CHANNELS.index(name[2:])]
        if name in ("M_beta", "M_alpha"):
            return self.torque[:, ("M_beta", "M_alpha").index(name)]
        if name in self.signals:
            return self.signals[name]
        raise InputError("signal", f"unknown signal {name!r}")

    @property
    def steady(self) -> dict[str, float]:
        """Values at the end of the first constant, non-zero rate hold (just before it ends).

        Keys: ``time`` (s), ``beta``, ``alpha`` (rad), ``i_*`` (A). Empty without such a hold.
        """
        p = self.profile
        sl = p.slopes
        for k in range(sl.shape[0]):
            if not np.any(sl[k]) and np.any(p.rates[k]) and p.times[k + 1] - p.times[k] > 0:
                te = float(p.times[k + 1])
                idx = int(np.searchsorted(self.t, te, side="left")) - 1
                idx = max(idx, 0)
                out = {
                    "time": float(self.t[idx]),
                    "beta": float(self.beta[idx]),
                    "alpha": float(self.alpha[idx]),
                }
                for j, c in enumerate(CHANNELS):
                    out[f"i_{c}"] = float(self.current[idx, j])
                return out
        return {}

    @property
    def settling_time(self) -> float | None:
        """Time after the maneuver's end (s) until both tilts stay within 2 % of the peak tilt.

        ``None`` if they are still outside at the end of the run.
        """
        tilt = np.maximum(np.abs(self.beta), np.abs(self.alpha))
        pk = float(tilt.max())
        if pk == 0:
            return 0.0
        end = self.profile.duration
        outside = np.flatnonzero((tilt > 0.02 * pk) & (self.t >= end))
        if outside.size == 0:
            return 0.0
        if outside[-1] == self.t.size - 1:
            return None
        return float(self.t[outside[-1] + 1] - end)

    # ---- output --------------------------------------------------------------------------
    def summary(self) -> dict:
        """Key numbers in edge units (deg, um, A, s, rpm), rounded to 6 significant digits
        (``amb_design._repr.SUMMARY_DIGITS``; the fields keep the exact SI values)."""
        pk = self.peaks
        # the tie rule (amb_design.model.ties): the first in order among equal peaks
        tilt = worst_key(("beta", "alpha"), key=lambda n: abs(pk[n][0]))
        rad = worst_key(("radial_u", "radial_d"), key=lambda n: abs(pk[n][0]))
        ich = worst_key(CHANNELS, key=lambda c: abs(pk[f"i_{c}"][0]))
        st = self.steady
        return rounded(
            {
                "design": self.design_name,
                "maneuver": self.profile.name,
                "speed_rpm": self.speed / RPM,
                "peak_tilt_deg": abs(math.degrees(pk[tilt][0])),
                "peak_tilt_axis": tilt,
                "time_of_peak_s": pk[tilt][1],
                "peak_beta_deg": math.degrees(pk["beta"][0]),
                "peak_alpha_deg": math.degrees(pk["alpha"][0]),
                "peak_bearing_displacement_um": abs(pk[rad][0]) * 1e6,
                "displacement_plane": rad,
                "displacement_time_s": pk[rad][1],
                "displacement_fraction_of_clearance": abs(pk[rad][0]) / self.clearance,
                "peak_current_a": abs(pk[f"i_{ich}"][0]),
                "current_channel": ich,
                "current_time_s": pk[f"i_{ich}"][1],
                "peak_coil_current_a": self.bias_current + abs(pk[f"i_{ich}"][0]),
                "steady_current_a": max(
                    (abs(st.get(f"i_{c}", 0.0)) for c in CHANNELS), default=0.0
                ),
                "steady_tilt_deg": math.degrees(
                    max(abs(st.get("beta", 0.0)), abs(st.get("alpha", 0.0)))
                ),
                "settling_time_s": self.settling_time,
                "limit_status": "ok" if self.ok else f"{len(self.crossings)} limit(s) crossed",
                "exact": self.exact,
                "nonlinear": self.nonlinear,
                "feedforward": self.feedforward,
            }
        )

    def to_dict(self) -> dict:
        """JSON-ready dict: the summary, the crossings and the profile (no time series)."""
        return {
            "summary": {
                k: (float(v) if isinstance(v, (float, np.floating)) else v)
                for k, v in self.summary().items()
            },
            "crossings": [c.to_dict() for c in self.crossings],
            "profile": self.profile.to_dict(),
            "accuracy": self.accuracy,
            "inputs_used": self.inputs_used,
            "dt_s": float(self.t[1] - self.t[0]),
            "t_end_s": float(self.t[-1]),
        }

    def plot(self, ax=None):
        """Tilt (deg), control currents (A) and radial bearing displacement (um) with limits.

        ``ax``: None (new figure) or a sequence of 3 Axes. Coinciding curves are drawn once
        (``i_yu = i_yd``); the current limit and the displacement zones (fractions of the
        backup clearance) are shaded and labelled inside the frame. Returns the Figure.
        """
        import matplotlib.pyplot as plt

        from .._plot import LINESTYLES, ZONE_COLORS, coinciding, fix_margins, joined, legend_right

        own = ax is None
        if own:
            fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8.5, 7.5))
        else:
            axes = list(np.ravel(ax))
            if len(axes) != 3:
                raise InputError("ax", f"expected 3 Axes; got {len(axes)}")
            fig = axes[0].figure
        t = self.t
        axes[0].plot(t, np.degrees(self.beta), label="\u03b2 (about y)")
        axes[0].plot(t, np.degrees(self.alpha), label="\u03b1 (about x)")
        axes[0].set_ylabel("tilt (deg)")
        names = [f"i_{c}" for c in CHANNELS]
        for n, (grp, c) in enumerate(
            coinciding(names, [self.current[:, j] for j in range(len(CHANNELS))])
        ):
            # dashes differ too: channels that nearly coincide (not within the tolerance) both show
            axes[1].plot(t, c, label=joined(grp), lw=1.1, color=f"C{n}", ls=LINESTYLES[n % 4])
        il = min(self.bias_current, self.max_current - self.bias_current)
        top = max(1.25 * il, 1.05 * float(np.abs(self.current).max()))
        for s0, s1 in ((il, top), (-top, -il)):
            axes[1].axhspan(s0, s1, color=ZONE_COLORS["D"], lw=0, zorder=0)
        axes[1].set_ylim(-top, top)
        axes[1].text(
            0.995,
            (il + top) / 2,
            f"beyond \u00b1{il:.3g} A: a coil outside [0, {self.max_current:g}] A",
            transform=axes[1].get_yaxis_transform(),
            ha="right",
            va="center",
            fontsize=7.5,
            color="0.25",
        )
        axes[1].set_ylabel("control current (A)")
        r = self.radial * 1e6
        for grp, c in coinciding(["upper bearing", "lower bearing"], [r[:, 0], r[:, 1]]):
            axes[2].plot(t, c, label=joined(grp), ls="-" if "upper" in grp[0] else "--")
        lim = [frac * self.clearance * 1e6 for frac in self.zones]
        hi = max(1.1 * lim[-1], 1.05 * float(np.nanmax(r)))
        edges = [0.0, *lim, hi]
        for z, lo_, hi_ in zip("ABCD", edges[:-1], edges[1:], strict=True):
            axes[2].axhspan(lo_, hi_, color=ZONE_COLORS[z], alpha=0.55, lw=0, zorder=0)
            axes[2].text(
                0.995,
                (lo_ + hi_) / 2,
                f"zone {z}",
                transform=axes[2].get_yaxis_transform(),
                ha="right",
                va="center",
                fontsize=7.5,
                color="0.25",
            )
        axes[2].set_ylim(0, hi)
        axes[2].set_ylabel("radial displacement (\u00b5m)")
        axes[2].set_xlabel("time (s)")
        for a in axes:
            a.grid(True, alpha=0.3)
            legend_right(a)
        axes[0].set_title(
            f"{self.design_name}: maneuver {self.profile.name} at {self.speed / RPM:.0f} rpm"
            + (" (current saturation)" if self.nonlinear else ""),
            fontsize=10,
        )
        if own:
            fix_margins(fig, left=1.05, right=1.9, hspace=0.12)  # room for -0.0050
        return fig

    def _repr_html_(self) -> str:
        s = self.summary()
        rows = "".join(
            f"<tr><td>{k}</td><td>{v:.4g}</td></tr>"
            if isinstance(v, float)
            else f"<tr><td>{k}</td><td>{v}</td></tr>"
            for k, v in s.items()
        )
        cr = "".join(f"<li>{c}</li>" for c in self.crossings) or "<li>none</li>"
        return f"<b>ManeuverResult</b><table>{rows}</table>limits crossed:<ul>{cr}</ul>"


# --------------------------------------------------------------------------------------------
# simulation
# --------------------------------------------------------------------------------------------
def _cols(B, D, inputs, names):
    """Columns of B, D for ``names``; zero for names that are not loop inputs (gyro bias)."""
    Bs = np.zeros((B.shape[0], len(names)))
    Ds = np.zeros((D.shape[0], len(names)))
    for k, nm in enumerate(names):
        if nm in inputs:
            Bs[:, k] = B[:, inputs.index(nm)]
            Ds[:, k] = D[:, inputs.index(nm)]
    return Bs, Ds


def _ff_series(A, B, C, D, inputs, ff: ct.LTI, drive_names, dt_loop):
    """Series-connect a feedforward system (base signals -> d_amp counts) to the loop."""
    ffs = ct.ss(ff)
    fin = list(ffs.input_labels)
    fout = list(ffs.output_labels)
    bad_in = [n for n in fin if n not in _FF_INPUTS + _FF_BIAS]
    if bad_in:
        raise InputError(
            "feedforward", f"inputs must be named among {_FF_INPUTS + _FF_BIAS}; got {bad_in}"
        )
    damp = [f"d_amp_{c}" for c in CHANNELS]
    bad_out = [n for n in fout if n not in damp]
    if bad_out:
        raise InputError("feedforward", f"outputs must be named among {damp}; got {bad_out}")
    missing = [n for n in fin if n not in drive_names]
    if missing:
        raise InputError("feedforward", f"inputs {missing} are not driven by this base model")
    if dt_loop:
        if ffs.isctime(strict=True):
            ffs = ct.sample_system(ffs, dt_loop, method="zoh")
        elif not math.isclose(float(ffs.dt), dt_loop, rel_tol=1e-9):
            raise InputError("feedforward", f"discrete dt = {ffs.dt} s differs from Ts = {dt_loop}")
    elif ffs.isdtime(strict=True):
        raise InputError("feedforward", "a discrete feedforward needs a sampled design (Ts > 0)")
    n, nf = A.shape[0], ffs.nstates
    Bd = B[:, [inputs.index(o) for o in fout]]  # loop columns of the ff outputs
    Dd = D[:, [inputs.index(o) for o in fout]]
    E = np.zeros((len(fin), len(drive_names)))  # drive vector -> ff inputs
    for i, nm in enumerate(fin):
        E[i, drive_names.index(nm)] = 1.0
    Bdrive, Ddrive = _cols(B, D, inputs, drive_names)
    A2 = np.block([[A, Bd @ ffs.C], [np.zeros((nf, n)), ffs.A]])
    B2 = np.vstack([Bdrive + Bd @ ffs.D @ E, ffs.B @ E])
    C2 = np.hstack([C, Dd @ ffs.C])
    D2 = Ddrive + Dd @ ffs.D @ E
    return A2, B2, C2, D2


@speed_checked()
def simulate(
    design: Design,
    profile: RateProfile,
    speed: float | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    outputs: Sequence[str] = (),
    feedforward: ct.LTI | np.ndarray | Callable | None = None,
    nonlinear: bool = False,
    controller: ct.LTI | None = None,
) -> ManeuverResult:
    """Simulate the closed loop of ``design`` during the base maneuver ``profile``.

    Parameters
    ----------
    design : Design
    profile : RateProfile
        Base rates about x and y (see :func:`maneuver_A`, :func:`profile_from_csv`).
    speed : float, optional
        Rotor speed (rad/s); default ``design.speed.nominal``.
    dt : float, optional
        Output step (s); default :func:`default_dt` (``Ts`` for a sampled design, where any
        other value is an error).
    t_end : float, optional
        End of the run (s); default the profile's duration + 4 s.
    outputs : sequence of str
        Extra closed-loop outputs to record in ``result.signals`` (e.g. ``"amp_in_xu"``).
    feedforward : control.LTI, ndarray or callable, optional
        Signals added at the amplifier inputs ``d_amp_*`` (counts):

        * a python-control system with inputs named among ``thetadot_x, thetadot_y,
          thetaddot_x, thetaddot_y`` (and ``gyro_bias_x/y``, fed the constant
          ``design.feedforward.gyro_bias``) and outputs among ``d_amp_xu .. d_amp_yd``, connected in
          series (exact; continuous systems are sampled by ZOH for a sampled design);
        * an ``(N, 4)`` array of ``d_amp_xu, d_amp_xd, d_amp_yu, d_amp_yd`` on the run's grid
          (first-order hold between samples);
        * a callable ``f(t, rate, accel, speed) -> (N, 4)`` array, evaluated on the grid.
    nonlinear : bool
        Clip each channel's control current at ``+-min(i0, max_current - i0)`` (both coils in
        ``[0, max_current]``), the force staying ``Ki * (clipped current) + Kh * x``. Runs a
        fixed-step scheme: exact linear step plus the clipping correction held over the step
        (first order in ``dt`` while saturated; identical to the linear run when no current
        saturates). Not available for the coupled base.
    controller : control.LTI, optional
        Replaces the design's PID (see :func:`amb_design.closed_loop`).

    The closed loop comes from :func:`amb_design.closed_loop_family` (the family of the design is
    shared with the analysis and the tuning view; a sampled design's exact discrete loop is
    rebuilt at ``speed``).

    Returns
    -------
    ManeuverResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.maneuver import maneuver_A, simulate
    >>> r = simulate(amb.load_design(), maneuver_A("x"), speed=3000 * amb.RPM)
    >>> round(r.summary()["peak_tilt_deg"], 3) > 0
    True
    """
    if not isinstance(design, Design):
        raise InputError("design", f"expected a Design; got {type(design).__name__}")
    if not isinstance(profile, RateProfile):
        raise InputError("profile", f"expected a RateProfile; got {type(profile).__name__}")
    speed = design.speed.nominal if speed is None else float(speed)
    if not math.isfinite(speed):
        raise InputError("speed", f"must be finite (rad/s); got {speed!r}")
    sampled = design.controller.sampled
    model = design.base.model
    if nonlinear and model == "coupled":
        raise InputError(
            "nonlinear", "current saturation is not available for base.model = 'coupled'"
        )
    # closed loop: the family answers for continuous and sampled designs alike
    fam = closed_loop_family(design, controller)
    A, B, C, D = fam.at(speed)
    ins, outs = list(fam.inputs), list(fam.outputs)
    dt_sys = fam.dt
    if dt is None:
        h = default_dt(design, speed, profile, controller)
    else:
        h = float(dt)
        if not (math.isfinite(h) and h > 0):
            raise InputError("dt", f"must be > 0 s; got {dt!r}")
        if sampled and not math.isclose(h, design.controller.Ts, rel_tol=1e-9):
            raise InputError(
                "dt", f"a sampled design runs at Ts = {design.controller.Ts} s; got {h}"
            )
    t_end = profile.duration + 4.0 if t_end is None else float(t_end)
    if not (math.isfinite(t_end) and t_end > h):
        raise InputError("t_end", f"must be > dt = {h} s; got {t_end!r}")
    N = round(t_end / h) + 1
    if N > MAX_SAMPLES:
        raise InputError(
            "dt",
            f"a run of {t_end:g} s at a step of {h:g} s"
            + (" (controller.Ts)" if sampled else "")
            + f" needs {N} samples, more than the {MAX_SAMPLES} one run may hold; give a "
            "larger dt or a shorter t_end",
        )
    t = np.arange(N) * h

    # drive signals
    rate = profile.rate(t)
    acc = np.zeros_like(rate)
    acc[:-1] = np.diff(rate, axis=0) / h  # exact derivative of the held (FOH) rate
    acc[-1] = profile.accel(t[-1:])[0]
    bp_on_grid = _on_grid(profile.times[profile.times <= t_end], h)
    drive_names: list[str] = []
    drive_cols: list[np.ndarray] = []
    holds: list[str] = []
    r = design.base.pivot_offset
    notes = []
    if model in ("prescribed", "eq21"):
        drive_names += list(_FF_INPUTS)
        # sampled loop: inputs are held over each period; hold the period's mean rate (the
        # midpoint of the linear rate), consistent with the held mean acceleration
        held = rate if not sampled else np.vstack([0.5 * (rate[1:] + rate[:-1]), rate[-1:]])
        drive_cols += [held[:, 0], held[:, 1], acc[:, 0], acc[:, 1]]
        holds += ["foh", "foh", "zoh", "zoh"]
        used = "thetadot_x/y (FOH), thetaddot_x/y (ZOH)"
        if model == "prescribed" and (r[0] or r[1]):
            ac = centripetal_acceleration(rate, r)
            drive_names += ["accel_x", "accel_y"]
            drive_cols += [ac[:, 0], ac[:, 1]]
            holds += ["foh", "foh"]
            used += ", accel_x/y = centripetal thetadot x (thetadot x r) (FOH)"
            notes.append(
                "centripetal input quadratic between samples: FOH error <= dt^2/8 max|d2a/dt2|"
            )
    else:  # coupled
        if design.base.attitude_bandwidth > 0:
            ang = profile.angle(t)
            drive_names += ["theta_cmd_x", "theta_cmd_y"]
            drive_cols += [ang[:, 0], ang[:, 1]]
            holds += ["foh", "foh"]
            used = "theta_cmd_x/y = profile angle (FOH; angle quadratic between samples)"
            notes.append(
                "attitude command quadratic between samples: FOH error <= dt^2/8 max|accel|"
            )
        else:
            Jt = design.base.JD + design.rotor.Jd
            drive_names += ["base_torque_x", "base_torque_y"]
            drive_cols += [Jt * acc[:, 0], Jt * acc[:, 1]]
            holds += ["zoh", "zoh"]
            used = "base_torque_x/y = (JD + Jd) * thetaddot (ZOH)"
    U = np.column_stack(drive_cols)

    # feedforward
    ff_desc = "none"
    if feedforward is not None:
        if isinstance(feedforward, ct.LTI):
            for nm in _FF_BIAS:  # a gyro bias input is fed the design's gyro bias (constant)
                if nm in feedforward.input_labels:
                    drive_names.append(nm)
                    U = np.column_stack([U, np.full(N, design.feedforward.gyro_bias)])
                    holds.append("foh")
            A, B2, C2, D2 = _ff_series(A, B, C, D, ins, feedforward, drive_names, dt_sys)
            ff_desc = (
                f"LTI series '{feedforward.name}' ({feedforward.ninputs} in, "
                f"{feedforward.noutputs} out)"
            )
            Bd, Dd = B2, D2
            C = C2
        else:
            sig = feedforward(t, rate, acc, speed) if callable(feedforward) else feedforward
            sig = np.asarray(sig, float)
            if sig.shape != (N, 4):
                raise InputError(
                    "feedforward",
                    f"expected d_amp signals of shape {(N, 4)} (grid of the run); got {sig.shape}",
                )
            if not np.all(np.isfinite(sig)):
                raise InputError("feedforward", "d_amp signals must be finite")
            names = [f"d_amp_{c}" for c in CHANNELS]
            drive_names += names
            U = np.column_stack([U, sig])
            holds += ["foh"] * 4
            ff_desc = (
                "precomputed d_amp signals (FOH)"
                if not callable(feedforward)
                else ("callable d_amp signals (FOH)")
            )
            Bd = B[:, [ins.index(n) for n in drive_names]]
            Dd = D[:, [ins.index(n) for n in drive_names]]
    if feedforward is None:
        Bd = B[:, [ins.index(n) for n in drive_names]]
        Dd = D[:, [ins.index(n) for n in drive_names]]

    want = [o for o in _BASE_OUTPUTS]
    extra = list(outputs)
    for o in extra:
        if o not in outs:
            raise InputError("outputs", f"unknown closed-loop output {o!r}; expected one of {outs}")
    rows = [outs.index(o) for o in want + extra]
    Cs, Ds = C[rows], Dd[rows]

    contact = ""
    if nonlinear:
        Y = _run_saturated(design, speed, A, Bd, Cs, Ds, B, ins, t, U, holds, dt_sys, want)
        if Y.shape[0] < N:
            contact = (
                f"; run stopped at backup-bearing contact, t = {t[Y.shape[0] - 1]:.6g} s "
                "(beyond it the model does not apply)"
            )
            N = Y.shape[0]
            t, rate, acc = t[:N], rate[:N], acc[:N]
    else:
        Y = simulate_lti(A, Bd, Cs, Ds, t, U, method=holds, dt=dt_sys)

    col = {o: Y[:, k] for k, o in enumerate(want)}
    bearing = np.column_stack([col[c] for c in CHANNELS])
    current = np.column_stack([col[f"i_{c}"] for c in CHANNELS])
    exact = bool(bp_on_grid and not notes and not nonlinear)
    if sampled:
        acc_s = (
            "sampled loop: exact at the samples for inputs held over each period; the base "
            "rate is held at its mean over each period (within Ts*max|accel|/2 of it)"
        )
    elif exact:
        acc_s = (
            f"exact to rounding at the grid points (dt = {h:g} s; all breakpoints on the "
            "grid; rate FOH, acceleration ZOH)"
        )
    else:
        parts = [f"dt = {h:g} s", *notes]
        if not bp_on_grid:
            parts.append(
                "breakpoints off the grid: the input is the interpolant of the profile "
                "through the grid samples"
            )
        acc_s = "; ".join(parts)
    if nonlinear:
        acc_s += "; saturation correction held over each step (first order in dt)" + contact
    return ManeuverResult(
        t=t,
        beta=col["beta"],
        alpha=col["alpha"],
        x=col["x"],
        y=col["y"],
        bearing=bearing,
        sensor=np.column_stack([col[f"sensor_{c}"] for c in CHANNELS]),
        current=current,
        force=np.column_stack([col[f"F_{c}"] for c in CHANNELS]),
        torque=np.column_stack([col["M_beta"], col["M_alpha"]]),
        rate=rate,
        accel=acc,
        speed=speed,
        profile=profile,
        design_name=design.name,
        bias_current=design.bearings.bias_current,
        max_current=design.bearings.max_current,
        clearance=design.bearings.clearance,
        zones=tuple(design.limits.displacement_zones),
        crossings=find_crossings(design, t, bearing, current),
        exact=exact and not sampled,
        accuracy=acc_s,
        inputs_used=used,
        feedforward=ff_desc,
        nonlinear=bool(nonlinear),
        signals={o: Y[:, len(want) + k] for k, o in enumerate(extra)},
    )


def _run_saturated(design, speed, A, Bd, Cs, Ds, Bfull, ins, t, U, holds, dt_sys, want):
    """Fixed-step run with the control current clipped (see :func:`simulate`)."""
    n = A.shape[0]
    lim = current_limit(design)
    mm = mechanical_model(design, speed)
    Bi4 = mm.Bi[:4]  # generalized force (x, beta, y, alpha) per ampere of each channel
    gcols = [ins.index(nm) for nm in ("force_x", "torque_beta", "force_y", "torque_alpha")]
    Bg = np.zeros((n, 4))
    Bg[: Bfull.shape[0]] = Bfull[:, gcols]
    h = t[1] - t[0]
    if dt_sys:
        Phi, G0, G1 = A, Bd, np.zeros_like(Bd)
        Gg = Bg
    else:
        Bcat = np.hstack([Bd, Bg])
        Phi, G0c, G1c = discretize(A, Bcat, h, [*holds, "zoh", "zoh", "zoh", "zoh"])
        m = Bd.shape[1]
        G0, G1, Gg = G0c[:, :m], G1c[:, :m], G0c[:, m:]
    irows = [want.index(f"i_{c}") for c in CHANNELS]
    Ci, Di = Cs[irows], Ds[irows]
    b = design.bearings
    Ki = np.array(b.Ki)
    N = t.size
    X = np.empty((N, n))
    x = np.zeros(n)
    GU = U @ G0.T + np.vstack([U[1:], U[-1:]]) @ G1.T
    DU = U @ Di.T
    Ycorr = np.zeros((N, 4))
    PhiT, GgT, CiT = Phi.T, (Gg @ Bi4).T, Ci.T
    brows = [want.index(c) for c in CHANNELS]
    CbT, DbU = Cs[brows].T, U @ Ds[brows].T
    clear2 = design.bearings.clearance**2
    stop = N
    for k in range(N):
        X[k] = x
        i = x @ CiT + DU[k]
        di = np.clip(i, -lim, lim) - i
        Ycorr[k] = di
        d = x @ CbT + DbU[k]
        if d[0] ** 2 + d[2] ** 2 > clear2 or d[1] ** 2 + d[3] ** 2 > clear2:
            stop = k + 1  # the rotor touches the backup bearing: the model ends here
            break
        x = x @ PhiT + GU[k] + di @ GgT
    X, U, Ycorr = X[:stop], U[:stop], Ycorr[:stop]
    Y = X @ Cs.T + U @ Ds.T
    # corrected outputs: clipped current, forces and torques from the clipped current
    for j, c in enumerate(CHANNELS):
        Y[:, want.index(f"i_{c}")] += Ycorr[:, j]
        Y[:, want.index(f"F_{c}")] += Ki[j] * Ycorr[:, j]
    Hm = np.array([[b.l_mu, -b.l_md, 0, 0], [0, 0, -b.l_mu, b.l_md]])
    dM = (Ycorr * Ki[None, :]) @ Hm.T
    Y[:, want.index("M_beta")] += dM[:, 0]
    Y[:, want.index("M_alpha")] += dM[:, 1]
    return Y
