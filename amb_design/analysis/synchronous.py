"""Synchronous (1X and nX) response over speed: unbalance, sensor runout, ISO 14839-2 zones and
the speed-tracking notch.

Every number here is the closed loop's frequency response at the rotor's own frequency: for
speed W and harmonic n, one linear solve ``(x I - A(W)) X = B(W) U`` with ``x = j n W``
(continuous) or ``exp(j n W Ts)`` (sampled) on the design's
:func:`~amb_design.closed_loop_family` (controller, amplifier, delay, sampling and, when enabled,
the notch included), batched over speeds (:func:`amb_design.model.family_synchronous`).

Sources (phasors ``u(t) = Re(U exp(j n W t))``, the design's ``[unbalance]`` and ``[runout]``)
    * static unbalance ``m r`` at angle ``phi`` and axial position ``z``:
      ``force_x = m r W^2 e^{j phi}``, ``force_y = -j force_x`` (it rotates with the rotor),
      ``torque_beta = z force_x``, ``torque_alpha = -z force_y``;
    * couple unbalance ``U_c`` at angle ``phi_c``: ``torque_beta = U_c W^2 e^{j phi_c}``,
      ``torque_alpha = j torque_beta``;
    * runout ``a`` at harmonic n and phase ``phi`` on channel c: ``d_sensor_c = a e^{j phi}``.
    With a sampled controller every exogenous input is sampled and held (the family's
    convention), so a force is its zero-order-hold staircase.

Outputs
    bearing-plane and sensor-plane rotor displacement (the sensor plane from ``x, beta, y,
    alpha``), the measured sensor signal (displacement plus runout), the control currents and
    the bearing forces ``Ki i + Kh x`` (the force the stator carries, reversed).

Peaks
    The peak over time of one channel, ``sum_n Re(Y_n e^{j n W t})``, is at most ``sum_n
    |Y_n|``: exact for one harmonic, a bound for several (reached when their phases align). The
    orbit at a plane is an ellipse per harmonic whose largest radius is
    ``|Y_x + j Y_y|/2 + |Y_x - j Y_y|/2`` (forward plus backward circle), summed over harmonics
    likewise. A maneuver on top: ``|i_sync| + max_t |i_maneuver(t)|`` per channel is the exact
    peak of the sum when the sinusoid's phase relative to the maneuver is free (some phase
    puts the sinusoid's crest on the maneuver's peak), and a bound otherwise.

ISO 14839-2 (zones at steady state)
    The standard judges the rotor vibration displacement measured by the machine's own AMB
    sensors, at the sensor locations, against the minimum radial clearance ``C_min`` of the
    backup (auxiliary) bearings. This toolkit puts the backup clearance
    ``bearings.clearance_um`` at the bearing planes (as :mod:`amb_design.maneuver.limits`
    does) and the zone boundaries at ``limits.displacement_zones`` (default 0.3, 0.4, 0.5 of
    it); the zone is taken from the larger of the rotor's orbit radii at the sensor and the
    bearing planes (the actual rotor displacement; the measured signal, which includes
    runout, is reported beside it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import check_speeds, closed_loop_family, family_synchronous, sensor_transform
from ..model.blas import blas1
from ..model.ties import argworst

__all__ = [
    "NotchStudy",
    "SyncResponse",
    "SynchronousResult",
    "displacement_zone",
    "maneuver_axes",
    "maneuver_plus_synchronous",
    "notch_design",
    "notch_study",
    "nulled",
    "sync_response",
    "synchronous",
]

_IN = (
    "force_x",
    "force_y",
    "torque_beta",
    "torque_alpha",
    *(f"d_sensor_{c}" for c in CHANNELS),
)
_OUT = (
    *CHANNELS,
    "x",
    "beta",
    "y",
    "alpha",
    *(f"sensor_{c}" for c in CHANNELS),
    *(f"i_{c}" for c in CHANNELS),
    *(f"F_{c}" for c in CHANNELS),
)


#: Relative size below which a current the notch nulls exactly is rounding (~1e-11 of the
#: own controller's current here, and different from machine to machine).
NULL_RTOL = 1e-9


def nulled(value: float, reference: float) -> float:
    """``value`` (A), or 0.0 when it is at most ``NULL_RTOL`` of ``reference`` (A): a 1X
    current the notch nulls exactly, printed as 0 so reports do not depend on rounding.

    >>> nulled(4.4e-12, 0.64), nulled(0.01, 0.64)
    (0.0, 0.01)
    """
    return 0.0 if abs(value) <= NULL_RTOL * abs(reference) else value


def displacement_zone(displacement: float, design: Design) -> str:
    """ISO 14839-2 zone ("A" to "D") of a displacement (m) against the design's backup
    clearance and ``limits.displacement_zones`` (the maneuver limits' boundaries).

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis.synchronous import displacement_zone
    >>> d = amb.load_design()                      # 250 um clearance
    >>> [displacement_zone(x * 1e-6, d) for x in (40, 80, 110, 233)]
    ['A', 'B', 'C', 'D']
    """
    c = design.bearings.clearance
    a, b, cc = design.limits.displacement_zones
    x = float(displacement)
    if not np.isfinite(x):
        return "D"
    return "A" if x < a * c else "B" if x < b * c else "C" if x < cc * c else "D"


def _radial(Yx: np.ndarray, Yy: np.ndarray) -> np.ndarray:
    """Largest radius of the orbit ``(Re Yx e^{jwt}, Re Yy e^{jwt})``: forward + backward."""
    return 0.5 * (np.abs(Yx + 1j * Yy) + np.abs(Yx - 1j * Yy))


@dataclass(frozen=True)
class SyncResponse:
    """Steady-state nX response of one loop over speed (see :func:`sync_response`).

    Attributes
    ----------
    label : str
    speeds : ndarray (S,)
        rad/s.
    harmonics : tuple of int
    bearing, sensor_plane, sensor_signal : ndarray (H, S, 4) complex
        Rotor displacement at the bearing and the sensor planes, and the measured sensor
        signal (m), channels xu, xd, yu, yd.
    current : ndarray (H, S, 4) complex
        Control currents (A).
    force : ndarray (H, S, 4) complex
        Bearing forces ``Ki i + Kh x`` (N).
    stable : ndarray (S,) bool
        Closed-loop stability at each speed (no steady state where False).
    notch : bool
        The speed-tracking notch was in the loop.
    """

    label: str
    speeds: np.ndarray
    harmonics: tuple[int, ...]
    bearing: np.ndarray
    sensor_plane: np.ndarray
    sensor_signal: np.ndarray
    current: np.ndarray
    force: np.ndarray
    stable: np.ndarray
    notch: bool = False

    def _mask(self, v):
        return np.where(self.stable[:, None] if v.ndim == 2 else self.stable, v, np.inf)

    @property
    def current_peak(self) -> np.ndarray:
        """(S, 4) peak synchronous control current per channel (A), ``sum_n |I_n|``."""
        return self._mask(np.abs(self.current).sum(axis=0))

    @property
    def force_peak(self) -> np.ndarray:
        """(S, 4) peak bearing force per channel (N)."""
        return self._mask(np.abs(self.force).sum(axis=0))

    def _planes(self, Y) -> np.ndarray:
        return np.stack(
            [_radial(Y[..., 0], Y[..., 2]).sum(axis=0), _radial(Y[..., 1], Y[..., 3]).sum(axis=0)],
            axis=1,
        )

    @property
    def bearing_radial(self) -> np.ndarray:
        """(S, 2) largest orbit radius at the upper and lower bearing planes (m)."""
        return self._mask(self._planes(self.bearing))

    @property
    def sensor_radial(self) -> np.ndarray:
        """(S, 2) largest orbit radius of the rotor at the upper and lower sensor planes (m)."""
        return self._mask(self._planes(self.sensor_plane))

    @property
    def signal_radial(self) -> np.ndarray:
        """(S, 2) largest radius of the measured sensor signal's orbit (m; with runout)."""
        return self._mask(self._planes(self.sensor_signal))

    @property
    def displacement_peak(self) -> np.ndarray:
        """(S,) the larger of the bearing- and sensor-plane orbit radii (m): the ISO 14839-2
        quantity this toolkit zones."""
        return np.maximum(self.bearing_radial.max(axis=1), self.sensor_radial.max(axis=1))

    def at(self, speed: float) -> dict:
        """Peaks at the grid speed nearest ``speed`` (rad/s): speed_rpm, current_a (worst
        channel), current_channel, displacement_um, force_n."""
        k = int(np.argmin(np.abs(self.speeds - float(speed))))
        ip = self.current_peak[k]
        j = argworst(ip)  # tie rule: equal channels -> the first in CHANNELS order
        return {
            "speed_rpm": float(self.speeds[k] / RPM),
            "current_a": float(ip[j]),
            "current_channel": CHANNELS[j],
            "displacement_um": float(self.displacement_peak[k] * 1e6),
            "force_n": float(self.force_peak[k].max()),
            "stable": bool(self.stable[k]),
        }


def _sources(design: Design, speeds: np.ndarray, harmonic: int) -> np.ndarray:
    """Input phasors (S, len(_IN)) of the design's unbalance and runout at ``harmonic``."""
    U = np.zeros((speeds.size, len(_IN)), complex)
    if harmonic == 1:
        ub = design.unbalance
        w2 = speeds**2
        fx = ub.static * w2 * np.exp(1j * ub.phase)
        U[:, 0] = fx
        U[:, 1] = -1j * fx
        U[:, 2] = ub.position * fx
        U[:, 3] = -ub.position * (-1j * fx)
        mc = ub.couple * w2 * np.exp(1j * ub.couple_phase)
        U[:, 2] += mc
        U[:, 3] += 1j * mc
    for r in design.runout:
        if r.harmonic == harmonic:
            U[:, 4 + CHANNELS.index(r.channel)] += r.amplitude * np.exp(1j * r.phase)
    return U


def _harmonics_of(design: Design) -> tuple[int, ...]:
    hs = {1} | {r.harmonic for r in design.runout}
    return tuple(sorted(hs))


@blas1
def sync_response(design: Design, speeds, label: str = "") -> SyncResponse:
    """The steady-state nX response of ``design`` (as it is: its notch in the loop if enabled)
    to its unbalance and runout at ``speeds`` (rad/s).

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis.synchronous import sync_response
    >>> r = sync_response(amb.load_design(), [3000 * amb.RPM])
    >>> round(float(r.current_peak[0, 0]), 3), round(float(r.bearing_radial[0, 0]) * 1e6, 1)
    (0.641, 40.2)
    """
    sp = check_speeds(speeds)
    fam = closed_loop_family(design)
    from .modes import max_growth

    stable = max_growth(fam, sp) < 0
    hs = _harmonics_of(design)
    # a free base at rest: s = 0 is its rigid-body mode, the solve is singular there. An
    # unbalance force (m e W^2) is then zero, and so is its response; a runout's DC response
    # is not defined (nan)
    at = (sp != 0) if fam.free_base else np.ones(sp.size, bool)
    Y = np.zeros((len(hs), sp.size, len(_OUT)), complex)
    if not at.all() and design.runout:
        Y[:, ~at] = np.nan
    for i, h in enumerate(hs):
        if at.any():
            Y[i, at] = family_synchronous(fam, sp[at], _IN, _OUT, _sources(design, sp[at], h), h)
    bearing = Y[..., 0:4]
    q = Y[..., 4:8]
    sensor_plane = q @ sensor_transform(design).T
    return SyncResponse(
        label=label or design.name,
        speeds=sp,
        harmonics=hs,
        bearing=bearing,
        sensor_plane=sensor_plane,
        sensor_signal=Y[..., 8:12],
        current=Y[..., 12:16],
        force=Y[..., 16:20],
        stable=stable,
        notch=design.notch.enable,
    )


def without_notch(design: Design) -> Design:
    """``design`` with its speed-tracking notch off (the design itself when it has none):
    the "own controller" every notch comparison is made against.

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design()
    >>> without_notch(d) is d, without_notch(notch_design(d)).notch.enable
    (True, False)
    """
    return design.updated({"notch.enable": False}) if design.notch.enable else design


def notch_design(design: Design, **changes) -> Design:
    """``design`` with its speed-tracking notch enabled (``[notch]`` settings kept), plus any
    ``notch.*`` changes given as keywords (``gain=5.0``, ``placement="parallel"``...).

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis.synchronous import notch_design
    >>> notch_design(amb.load_design(), fraction=0.5).notch.fraction
    0.5
    """
    upd = {"notch.enable": True, **{f"notch.{k}": v for k, v in changes.items()}}
    if design.notch.enable and not changes:
        return design
    return design.updated(upd)


@dataclass(frozen=True)
class SynchronousResult:
    """The synchronous response of a design with its own controller and with the notch added
    (see :func:`synchronous`).

    Attributes
    ----------
    design_name : str
    own : SyncResponse
        The design's controller without the notch (the design as it is unless it enables
        one).
    notch : SyncResponse or None
        With the speed-tracking notch (the design's ``[notch]`` settings, enabled).
    clearance : float
        Backup clearance (m).
    zones : tuple of 3 float
        ISO 14839-2 zone boundaries (fractions of the clearance).
    current_limit : float
        Linear range of the control current (A).
    nominal_speed : float
        rad/s.
    """

    design_name: str
    own: SyncResponse
    notch: SyncResponse | None
    clearance: float
    zones: tuple[float, float, float]
    current_limit: float
    nominal_speed: float
    notes: tuple[str, ...] = field(default_factory=tuple)

    def _zone(self, x: float) -> str:
        c = self.clearance
        a, b, cc = self.zones
        if not np.isfinite(x):
            return "D"
        return "A" if x < a * c else "B" if x < b * c else "C" if x < cc * c else "D"

    def summary(self, speed: float | None = None) -> dict:
        """At ``speed`` (default nominal, rad/s): ``{current_a, displacement_um, zone,
        current_fraction, speed_rpm, notch: {...same}}`` (``notch`` None without it)."""
        sp = self.nominal_speed if speed is None else float(speed)

        def one(r):
            d = r.at(sp)
            d["zone"] = self._zone(d["displacement_um"] * 1e-6)
            d["current_fraction"] = d["current_a"] / self.current_limit
            return d

        out = one(self.own)
        out["notch"] = one(self.notch) if self.notch is not None else None
        return out

    def to_dict(self) -> dict:
        """``summary()`` plus the worst over the speed range."""
        d = self.summary()
        for key, r in (("own", self.own), ("notch", self.notch)):
            if r is None:
                continue
            k = int(np.argmax(r.displacement_peak))
            j = int(np.argmax(r.current_peak.max(axis=1)))
            d[f"worst_{key}"] = {
                "displacement_um": float(r.displacement_peak[k] * 1e6),
                "displacement_speed_rpm": float(r.speeds[k] / RPM),
                "current_a": float(r.current_peak[j].max()),
                "current_speed_rpm": float(r.speeds[j] / RPM),
            }
        return d

    def plot(self, ax=None):
        """Peak synchronous displacement (um) vs speed (rpm) with and without the notch, the
        ISO 14839-2 zones shaded and labelled inside the frame. Returns the Figure."""
        from .._plot import shade_zones
        from .modes import _axes

        fig, ax, own = _axes(ax, (8.0, 4.4))
        c = self.clearance * 1e6
        top = c * 1.05
        for r, style in ((self.own, "-"), (self.notch, "--")):
            if r is None:
                continue
            x = r.displacement_peak * 1e6
            fin = np.isfinite(x)
            if fin.any():
                top = max(top, 1.05 * float(x[fin].max()))
            ax.plot(
                r.speeds / RPM,
                x,
                style,
                color="k",
                label=("with notch" if r.notch else "own controller") + _unstable_note(r),
            )
        ax.set_ylim(0, top)
        shade_zones(ax, [z * c for z in self.zones], top=top)
        ax.axhline(c, color="0.3", lw=0.8, ls=":", label=f"backup clearance {c:.0f} \u00b5m")
        return self._finish(
            fig, ax, own, "1X orbit radius, peak (\u00b5m)",
            "synchronous (1X) orbit of the rotor vs speed, ISO 14839-2 zones",
        )  # fmt: skip

    def _finish(self, fig, ax, own: bool, ylabel: str, title: str):
        from .._plot import fix_margins, legend_right

        rpm = self.own.speeds / RPM
        if rpm.size > 1:  # the speeds evaluated, also where nothing is defined (unstable)
            pad = 0.03 * float(rpm.max() - rpm.min())
            ax.set_xlim(float(rpm.min()) - pad, float(rpm.max()) + pad)
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{self.design_name}: {title}", fontsize=10)
        ax.grid(True, alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.3)
        return fig

    def plot_current(self, ax=None):
        """Peak synchronous control current (A) vs speed (rpm), the largest over the channels,
        with and without the notch, against the linear range. Returns the Figure."""
        from .modes import _axes

        fig, ax, own = _axes(ax, (8.0, 4.4))
        for r, style in ((self.own, "-"), (self.notch, "--")):
            if r is None:
                continue
            ax.plot(
                r.speeds / RPM,
                r.current_peak.max(axis=1),
                style,
                label=("with notch" if r.notch else "own controller") + _unstable_note(r),
            )
        ax.axhline(
            self.current_limit,
            color="r",
            ls=":",
            label=f"linear range {self.current_limit:g} A",
        )
        return self._finish(
            fig, ax, own, "1X control current, peak (A)",
            "synchronous (1X) control current vs speed, largest channel",
        )  # fmt: skip


def _unstable_note(r) -> str:
    """A legend's note of the speeds where the loop is unstable (not drawn there): "" when
    none; else ``"\n(unstable at 609-1400 rpm)"`` (runs of consecutive speeds), where the
    curve is not drawn."""
    bad = ~np.asarray(r.stable, bool)
    if not bad.any():
        return ""
    rpm = r.speeds / RPM
    runs, k = [], 0
    while k < bad.size:
        if bad[k]:
            j = k
            while j + 1 < bad.size and bad[j + 1]:
                j += 1
            runs.append(f"{rpm[k]:.0f}" if j == k else f"{rpm[k]:.0f}-{rpm[j]:.0f}")
            k = j + 1
        else:
            k += 1
    shown = ", ".join(runs[:3]) + (", ..." if len(runs) > 3 else "")
    return f"\n(unstable at {shown} rpm)"


def _speeds(design: Design, speeds, n: int) -> np.ndarray:
    if speeds is None:
        sp = design.speed
        return np.union1d(np.linspace(sp.min, sp.max, n), [sp.nominal])
    return check_speeds(speeds)


def synchronous(design: Design, speeds=None, *, notch: bool = True, n_speeds: int = 201):
    """Synchronous response of ``design`` over speed, with its own controller and (``notch``)
    with the speed-tracking notch added.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        rad/s; default ``n_speeds`` equally spaced over the range plus the nominal speed.
    notch : bool
        Also evaluate with the notch (``design``'s ``[notch]`` settings, enabled).

    Returns
    -------
    SynchronousResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis.synchronous import synchronous
    >>> s = synchronous(amb.load_design(), [3000 * amb.RPM]).summary()
    >>> round(s["current_a"], 3), s["zone"], s["notch"]["current_a"] < 1e-9, s["notch"]["zone"]
    (0.641, 'A', True, 'D')
    """
    from ..maneuver.limits import current_limit

    if not isinstance(design, Design):
        raise InputError("design", f"expected an amb_design.Design; got {type(design).__name__}")
    sp = _speeds(design, speeds, n_speeds)
    # "own": the controller without the notch, also when the design enables one (the notch
    # row is then the design as it is)
    base = without_notch(design)
    own = sync_response(base, sp, "own controller")
    nt = None
    if notch:
        nt = sync_response(notch_design(design), sp, "with notch")
    return SynchronousResult(
        design.name,
        own,
        nt,
        design.bearings.clearance,
        tuple(design.limits.displacement_zones),
        current_limit(design),
        design.speed.nominal,
    )


# --------------------------------------------------------------------------------------------
# the notch in the loop: certificate, sensitivity, whirl modes
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NotchStudy:
    """What the notch does to the loop (see :func:`notch_study`).

    Attributes
    ----------
    schedule : NotchSchedule
    certificate : SpeedStability
        Stability with the notch over ``[0, w_hi]``: :func:`amb_design.analysis.speed_stability`
        (the one certificate path; band by band, ``n_bands``).
    sensitivity_own, sensitivity_notch : dict
        Worst ISO 14839-3 peak over the speeds ({peak, zone, channel, speed_rpm, freq_hz}).
    campbell_own, campbell_notch : CampbellResult
    notch_poles : ndarray (S, K) complex
        Eigenvalues (s, rad/s) in which the notch states take more than half the
        participation, at ``campbell_notch.speeds``.
    margins_own, margins_notch : dict
        Smallest loop-at-a-time margins over the speeds and channels (loops broken at the
        sensors): ``disk_margin``, ``gain_margin_db``, ``phase_margin_deg``.
    phase_speeds : ndarray (P,)
        Speeds (rad/s) of the phase schedule, from the switch-on speed to 1.5 x the top.
    phase_exact, phase_table : ndarray (P, 4*H)
        Phases (deg) of the eigenvalues of the exact rotation ``-M^-1`` and of the table's
        interpolated ``T(W)``: for one channel this is the textbook ``theta = -arg S(jW)``.
    """

    schedule: object
    certificate: object
    sensitivity_own: dict
    sensitivity_notch: dict
    campbell_own: object
    campbell_notch: object
    notch_poles: np.ndarray
    margins_own: dict = field(default_factory=dict)
    margins_notch: dict = field(default_factory=dict)
    phase_speeds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    phase_exact: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    phase_table: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

    def plot_schedule(self, ax=None):
        """The phase schedule: eigen-phases of the exact rotation (dots) and of the table
        (lines) vs speed (rpm), breakpoints marked. Returns the Figure."""
        from .._plot import fix_margins, legend_right
        from .modes import _axes

        fig, ax, own = _axes(ax, (8.0, 4.4))
        rpm = self.phase_speeds / RPM
        ax.plot(rpm, self.phase_table, "-", color="C0", lw=1.0)
        ax.plot(rpm, self.phase_exact, ".", color="k", ms=2.5)
        for w in self.schedule.breakpoints:
            ax.axvline(w / RPM, color="0.6", lw=0.6, ls=":")
        ax.plot([], [], "-", color="C0", label="table T(W),\nlinear between breakpoints")
        ax.plot([], [], ".", color="k", label="exact rotation -M(jW)^-1")
        ax.plot([], [], ":", color="0.6", lw=0.6, label="breakpoint")
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("eigen-phase of the rotation (deg)")
        ax.set_title(
            "Notch phase schedule (the classic theta = -arg S(jW), in matrix form)", fontsize=10
        )
        ax.grid(True, alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.2)
        return fig

    def plot(self, ax=None):
        """Campbell diagram without (solid) and with (dashed) the notch, the notch poles as
        dots and the 1X line; modes that coincide are drawn once. Returns the Figure."""
        from .._plot import fix_margins, joined, legend_right
        from .modes import _axes

        fig, ax, own = _axes(ax, (8.8, 4.4))
        for cr, style, tag in (
            (self.campbell_own, "-", ""),
            (self.campbell_notch, "--", " (notch)"),
        ):
            for idx, names in cr._groups(cr.freq_hz):
                j = idx[0]
                ax.plot(
                    cr.speeds_rpm,
                    cr.freq_hz[:, j],
                    style,
                    color=f"C{j}",
                    label=joined(names) + tag,
                    zorder=3 if style == "--" else 2,
                )
        rpm = self.campbell_notch.speeds_rpm
        p = self.notch_poles
        on = self.campbell_notch.speeds >= self.schedule.on_speed  # off below: no poles
        if p.size and on.any():
            ax.plot(
                np.repeat(rpm[on], p.shape[1]),
                np.sort(np.abs(p[on].imag), axis=1).ravel() / (2 * np.pi),  # eig's order: none
                ".",
                color="k",
                ms=3,
                label="notch poles",
            )
        ax.plot(
            rpm, self.campbell_notch.speeds / (2 * np.pi), "k-", lw=0.6, label="1x (rotor speed)"
        )
        ax.axvline(self.schedule.on_speed / RPM, color="0.5", ls=":", lw=0.8, label="notch on")
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("damped natural frequency (Hz)")
        ax.set_title("Whirl modes without (solid) and with (dashed) the notch", fontsize=10)
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=3.1)
        return fig


@blas1
def notch_study(design: Design, speeds=None, w_hi: float | None = None) -> NotchStudy:
    """The notch in the loop of ``design``: the exact stability certificate from 0 to ``w_hi``
    (default the top of the range), the ISO 14839-3 sensitivity peak and the whirl modes
    without and with it.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Speeds (rad/s) of the sensitivity and Campbell sweeps; default 41 over the range.
    w_hi : float, optional
        Top of the certified range (rad/s).
    """
    from .loopmetrics import loop_metrics
    from .modes import campbell
    from .stability import speed_stability
    from .zones import iso_zone

    sp = (
        _speeds(design, speeds, 41)
        if speeds is not None
        else np.linspace(design.speed.min, design.speed.max, 41)
    )
    nd = notch_design(design)
    base = without_notch(design)
    fam_n = closed_loop_family(nd)
    top = design.speed.max if w_hi is None else float(w_hi)
    cert = speed_stability(nd, family=fam_n, speed_min=0.0, speed_max=top)

    def worst(d, fam):
        lm = loop_metrics(fam, sp, "sensor", margins=True, disk=True)
        k, j = np.unravel_index(argworst(lm.peak), lm.peak.shape)
        pk = float(lm.peak[k, j])
        mg = {
            "disk_margin": float(np.min(lm.disk_margin)),
            "gain_margin_db": float(np.min(lm.gain_margin_db)),
            "phase_margin_deg": float(np.min(np.abs(lm.phase_margin_deg))),
        }
        return {
            "peak": pk,
            "zone": iso_zone(pk, tuple(d.limits.sensitivity_zones)),
            "channel": CHANNELS[j],
            "speed_rpm": float(sp[k] / RPM),
            "freq_hz": float(lm.peak_omega[k, j] / (2 * np.pi)),
        }, mg

    fam_o = closed_loop_family(base)
    (s_own, m_own), (s_n, m_n) = worst(base, fam_o), worst(nd, fam_n)
    cb_o = campbell(base, sp, family=fam_o)
    cb_n = campbell(nd, sp, family=fam_n)
    from ..model import participation
    from ..model.notch import notch_state_names

    idx = fam_n.state_idx(notch_state_names(nd.notch.harmonics))
    A = fam_n.A_stack(sp)
    lam, V = np.linalg.eig(A)
    P = participation(V)[:, idx, :].sum(axis=1)
    s = fam_n.to_s(lam)
    keep = (P > 0.5) & (s.imag > 1e-6 * np.maximum(np.abs(s), 1.0))  # oscillating ones
    K = int(keep.sum(axis=1).max(initial=0))
    poles = np.full((sp.size, K), np.nan + 0j)
    for k in range(sp.size):
        v = s[k][keep[k]]
        poles[k, : v.size] = v
    sch = fam_n.notch
    ps, pe, pt = _phases(nd, sch, max(top, design.speed.max) * 1.5)
    return NotchStudy(fam_n.notch, cert, s_own, s_n, cb_o, cb_n, poles, m_own, m_n, ps, pe, pt)


def _phases(design: Design, sch, hi: float, n: int = 121):
    """Eigen-phases (deg) of the exact and the tabulated rotation, on ``n`` speeds from the
    switch-on speed to ``hi`` (rad/s)."""
    from ..model.chain import notch_loop_map
    from ..model.notch import exact_rotation

    ws = np.linspace(sch.on_speed, max(hi, 1.01 * sch.on_speed), n)
    M, Ts = notch_loop_map(design.notch_basis or design)
    ex, tb = [], []
    for k, h in enumerate(sch.harmonics):
        z0 = np.exp(1j * h * ws * Ts) if Ts else np.ones(ws.size, complex)
        ex.append(np.angle(np.linalg.eigvals(exact_rotation(M(ws, h), z0, sch.schedule)), deg=True))
        T = np.stack([sch.band_at(w).T(w)[k] for w in ws])
        tb.append(np.angle(np.linalg.eigvals(T), deg=True))
    return (
        ws,
        np.sort(np.concatenate(ex, axis=1), axis=1),
        np.sort(np.concatenate(tb, axis=1), axis=1),
    )


# --------------------------------------------------------------------------------------------
# a maneuver on top of the synchronous load
# --------------------------------------------------------------------------------------------
def maneuver_axes(design: Design) -> tuple[str, ...]:
    """The maneuver axes to run: one suffices for an x/y-symmetric design (the model's
    rotation symmetry), else both."""
    ki, kh = design.bearings.Ki, design.bearings.Kh
    sym = ki[0] == ki[2] and ki[1] == ki[3] and kh[0] == kh[2] and kh[1] == kh[3]
    sym = sym and design.controller.xy_symmetric
    sym = sym and design.base.pivot_offset == (0.0, 0.0, 0.0)
    return ("x",) if sym else ("x", "y")


def maneuver_plus_synchronous(
    design: Design, name: str = "A", speeds=None, axes=None, dt: float | None = None
) -> dict:
    """Peak control current of maneuver ``name`` on top of the synchronous load, per channel:
    ``|i_sync(W)| + max_t |i_maneuver(t)|`` (exact when the sinusoid's phase is free; see the
    module docstring), worst over ``speeds`` (rad/s; default nominal and top) and ``axes``
    (default :func:`maneuver_axes`).

    Returns
    -------
    dict
        ``current_a`` (the bound), ``channel``, ``speed_rpm``, ``sync_a`` and ``maneuver_a``
        (its two parts), ``fraction`` (of the linear range).
    """
    from ..maneuver import maneuver_A, maneuver_B, simulate
    from ..maneuver.limits import current_limit

    makers = {"A": maneuver_A, "B": maneuver_B}
    if name not in makers:
        raise InputError("name", f"expected one of {sorted(makers)}; got {name!r}")
    sp = (
        np.unique([design.speed.nominal, design.speed.max])
        if speeds is None
        else check_speeds(speeds)
    )
    sync = sync_response(design, sp)
    axes = maneuver_axes(design) if axes is None else tuple(axes)
    cands = []  # in order of speed, axis, channel: the tie rule picks the first of equals
    for k, w in enumerate(sp):
        for ax in axes:
            r = simulate(design, makers[name](ax), speed=float(w), dt=dt)
            for j, c in enumerate(CHANNELS):
                man = abs(r.peaks[f"i_{c}"][0])
                cands.append(
                    {
                        "current_a": float(sync.current_peak[k, j] + man),
                        "channel": f"{c} ({name} about {ax})",
                        "speed_rpm": float(w / RPM),
                        "sync_a": float(sync.current_peak[k, j]),
                        "maneuver_a": float(man),
                    }
                )
    best = cands[argworst([x["current_a"] for x in cands])]
    best["fraction"] = best["current_a"] / current_limit(design)
    return best
