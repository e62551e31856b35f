"""The fast tuning view: what an engineer looks at while moving a slider, from the engine.

:func:`evaluate` computes, for one design, the ISO 14839-3 sensitivity peak and zone of every
channel over the speed range, the loop-at-a-time gain, phase and (balanced) disk margins, the
closed-loop whirl modes for a Campbell diagram, and the response to a base maneuver (tilt,
currents, bearing displacement) with its limits at the nominal speed.

It is a view, not a second engine: the peaks and margins are
:func:`amb_design.analysis.loop_metrics` (the object the analysis, the gates and the report
read), the modes :func:`amb_design.analysis.campbell`, the maneuver
:func:`amb_design.maneuver.simulate`, all on the design's one
:func:`amb_design.closed_loop_family`. The same design and speed give the same numbers here
as in the report, to the last bit (``tests/test_views_agree.py``). It is fast because the
engine is: one batched eigen-decomposition over the speeds, the modal sensitivities on the
design's search grid (policy points plus points across each lightly damped mode), the peaks
and crossings refined on the exact response, vectorized over speeds and channels
(``benchmarks/bench_tuning.py``).

The maneuver runs at a 1 ms output step by default: exact at the grid points for the
piecewise-linear rate of maneuvers A and B (all breakpoints lie on the grid); the step only sets
how finely the output is sampled (pass a smaller ``dt`` for fast transients).

Examples
--------
>>> import amb_design as amb
>>> from amb_design.tuning import evaluate
>>> r = evaluate(amb.load_design())
>>> r.zone, bool(r.stable.all())
('A', True)
>>> round(r.maneuver.summary()["peak_current_a"], 2)
0.3
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._repr import short_repr
from ..analysis.loopmetrics import LoopMetrics
from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import (
    argworst,
    check_speeds,
    closed_loop_family,
    single_blas_thread,
    speed_grid,
    worst_key,
)
from ..model.speedcheck import speed_checked

__all__ = ["TuningResult", "evaluate"]


@short_repr
@dataclass(frozen=True)
class TuningResult:
    """What :func:`evaluate` computed for one design.

    Attributes
    ----------
    design : Design
        The design evaluated.
    speeds : ndarray (S,)
        Rotor speeds of the sweep (rad/s).
    metrics : LoopMetrics
        The sensor loops' peak |S| and margins at each speed: the object
        :func:`amb_design.analysis.loop_metrics` returns, which the analysis, the gates and the
        report read too (so every number here is theirs, to the last bit). ``peak``,
        ``peak_omega``, ``stable``, ``gain_margin_db``, ``phase_margin_deg`` and ``disk_margin``
        are views of it (the margins None when ``margins=False``).
    limits : tuple of 3 float
        ISO 14839-3 zone limits A/B, B/C, C/D on ``|S|`` (absolute).
    campbell : CampbellResult
        Closed-loop whirl modes over ``speeds``.
    maneuver : ManeuverResult or None
        Response to the maneuver at ``maneuver_speed``; None when ``maneuver=None``.
    maneuver_speed : float
        Rotor speed of the maneuver run (rad/s).
    lam : float
        Feedforward compensation factor used in the maneuver run (0 = none).
    current_limit : float
        Control-current magnitude that keeps both coils in ``[0, max_current]`` (A).
    timings_ms : dict
        Wall time of the parts (ms): ``family``, ``sweep``, ``campbell``, ``maneuver``, ``total``.
    notes : tuple of str
        What was skipped and why (e.g. no maneuver run when the loop is unstable at its speed).
    """

    design: Design
    speeds: np.ndarray
    metrics: LoopMetrics
    limits: tuple[float, float, float]
    margins_computed: bool
    campbell: object
    maneuver: object
    maneuver_speed: float
    lam: float
    current_limit: float
    timings_ms: dict = field(default_factory=dict, compare=False)
    notes: tuple[str, ...] = ()
    channels: tuple[str, ...] = CHANNELS

    # ---- views of the loop metrics -----------------------------------------------------------
    @property
    def peak(self) -> np.ndarray:
        """Refined peak ``|S_c|`` per speed and channel (S, 4) (absolute; inf where unstable)."""
        return self.metrics.peak

    @property
    def peak_omega(self) -> np.ndarray:
        """Frequency of that peak (rad/s), (S, 4)."""
        return self.metrics.peak_omega

    @property
    def stable(self) -> np.ndarray:
        """Closed-loop stability at each speed (S,)."""
        return self.metrics.stable

    @property
    def gain_margin_db(self) -> np.ndarray | None:
        """Gain margin (dB) per speed and channel (0 where unstable), or None."""
        return self.metrics.gain_margin_db if self.margins_computed else None

    @property
    def phase_margin_deg(self) -> np.ndarray | None:
        """Signed phase margin (deg) per speed and channel (0 where unstable), or None."""
        return self.metrics.phase_margin_deg if self.margins_computed else None

    @property
    def disk_margin(self) -> np.ndarray | None:
        """Balanced (skew 0) disk margin per speed and channel (0 where unstable), or None."""
        return self.metrics.disk_margin if self.margins_computed else None

    # ---- summaries ----------------------------------------------------------------------------
    def channel_summary(self, channel: str) -> dict:
        """Worst over speed of one channel: {peak, freq_hz, speed_rpm, zone[, gm_db, pm_deg,
        disk_margin]} (margins: the smallest over speed)."""
        from ..analysis import iso_zone

        if channel not in self.channels:
            raise InputError("channel", f"expected one of {self.channels}; got {channel!r}")
        j = self.channels.index(channel)
        k = argworst(self.peak[:, j])  # where: the tie rule (amb_design.model.ties)
        p = float(np.max(self.peak[:, j]))  # the value: the extreme
        out = {
            "peak": p,
            "freq_hz": float(self.peak_omega[k, j] / (2 * np.pi)),
            "speed_rpm": float(self.speeds[k] / RPM),
            "zone": iso_zone(p, self.limits),
        }
        if self.gain_margin_db is not None:
            out["gain_margin_db"] = float(np.min(self.gain_margin_db[:, j]))
            out["phase_margin_deg"] = float(np.min(np.abs(self.phase_margin_deg[:, j])))
            out["disk_margin"] = float(np.min(self.disk_margin[:, j]))
        return out

    @property
    def zones(self) -> dict[str, str]:
        """ISO 14839-3 zone per channel (worst over speed)."""
        return {c: self.channel_summary(c)["zone"] for c in self.channels}

    @property
    def worst(self) -> dict:
        """The worst channel: {channel, peak, freq_hz, speed_rpm, zone, ...}."""
        rows = {c: self.channel_summary(c) for c in self.channels}
        from ..analysis import iso_zone

        c = worst_key(rows, key=lambda n: rows[n]["peak"])  # where: the tie rule
        p = max(r["peak"] for r in rows.values())  # the value: the extreme
        return {"channel": c, **rows[c], "peak": p, "zone": iso_zone(p, self.limits)}

    @property
    def zone(self) -> str:
        """Zone of the worst channel."""
        return self.worst["zone"]

    @property
    def min_damping(self) -> float:
        """Smallest closed-loop damping ratio over the speeds."""
        return float(np.min(self.campbell.min_damping))

    def maneuver_summary(self) -> dict:
        """Maneuver peaks against their limits (edge units), empty without a maneuver.

        Keys: ``maneuver``, ``speed_rpm``, ``lam``, ``peak_tilt_deg``, ``peak_current_a``,
        ``current_limit_a``, ``current_fraction``, ``peak_displacement_um``,
        ``displacement_limit_um`` (zone A/B boundary), ``displacement_fraction`` (of the
        clearance), ``clearance_um``, ``crossings`` (count), ``ok``.
        """
        m = self.maneuver
        if m is None:
            return {}
        s = m.summary()
        clear = m.clearance
        return {
            "maneuver": m.profile.name,
            "speed_rpm": self.maneuver_speed / RPM,
            "lam": self.lam,
            "peak_tilt_deg": s["peak_tilt_deg"],
            "peak_current_a": s["peak_current_a"],
            "current_limit_a": self.current_limit,
            "current_fraction": (
                s["peak_current_a"] / self.current_limit if self.current_limit > 0 else math.inf
            ),
            "peak_displacement_um": s["peak_bearing_displacement_um"],
            "displacement_limit_um": m.zones[0] * clear * 1e6,
            "displacement_fraction": s["displacement_fraction_of_clearance"],
            "clearance_um": clear * 1e6,
            "crossings": len(m.crossings),
            "ok": bool(m.ok),
        }

    def to_dict(self) -> dict:
        """JSON-ready dict: per-channel summaries, worst, min damping, maneuver summary."""

        def f(x):
            if isinstance(x, (float, np.floating)):
                return float(x) if np.isfinite(x) else None
            return x

        return {
            "design": self.design.name,
            "speeds_rpm": [float(x) for x in self.speeds / RPM],
            "channels": {
                c: {k: f(v) for k, v in self.channel_summary(c).items()} for c in self.channels
            },
            "worst": {k: f(v) for k, v in self.worst.items()},
            "stable": bool(np.all(self.stable)),
            "min_damping_ratio": f(self.min_damping),
            "maneuver": {k: f(v) for k, v in self.maneuver_summary().items()},
            "timings_ms": {k: float(v) for k, v in self.timings_ms.items()},
            "notes": list(self.notes),
        }

    def _repr_html_(self) -> str:
        zone_color = {"A": "#2e7d32", "B": "#f9a825", "C": "#ef6c00", "D": "#c62828"}
        margins = self.gain_margin_db is not None
        head = "<tr><th>channel</th><th>worst |S|</th><th>at Hz</th><th>at rpm</th><th>zone</th>"
        if margins:
            head += "<th>GM (dB)</th><th>PM (deg)</th><th>disk</th>"
        rows = ""
        for c in self.channels:
            r = self.channel_summary(c)
            z = r["zone"]
            rows += (
                f"<tr><td>{c}</td><td>{r['peak']:.3f}</td><td>{r['freq_hz']:.1f}</td>"
                f"<td>{r['speed_rpm']:.0f}</td>"
                f"<td style='color:{zone_color[z]};font-weight:bold'>{z}</td>"
            )
            if margins:
                rows += (
                    f"<td>{r['gain_margin_db']:.2f}</td><td>{r['phase_margin_deg']:.1f}</td>"
                    f"<td>{r['disk_margin']:.3f}</td>"
                )
            rows += "</tr>"
        rng = f"{self.speeds[0] / RPM:.0f}-{self.speeds[-1] / RPM:.0f} rpm"
        html = (
            f"<b>Tuning: {self.design.name}</b> ({self.speeds.size} speeds, {rng}; "
            f"stable: {bool(np.all(self.stable))}; min damping ratio {self.min_damping:.3f})"
            f"<table>{head}</tr>{rows}</table>"
        )
        ms = self.maneuver_summary()
        if ms:
            ok = "ok" if ms["ok"] else f"{ms['crossings']} limit(s) crossed"
            html += (
                f"<b>Maneuver {ms['maneuver']}</b> at {ms['speed_rpm']:.0f} rpm, "
                f"lambda = {ms['lam']:g}: {ok}<table>"
                "<tr><th></th><th>peak</th><th>limit</th><th>fraction</th></tr>"
                f"<tr><td>tilt (deg)</td><td>{ms['peak_tilt_deg']:.4g}</td><td></td><td></td></tr>"
                f"<tr><td>control current (A)</td><td>{ms['peak_current_a']:.3f}</td>"
                f"<td>{ms['current_limit_a']:.3f}</td><td>{ms['current_fraction']:.2f}</td></tr>"
                f"<tr><td>bearing displacement (um)</td><td>{ms['peak_displacement_um']:.3g}</td>"
                f"<td>{ms['displacement_limit_um']:.1f} (zone A/B)</td>"
                f"<td>{ms['displacement_fraction']:.3f} of clearance</td></tr></table>"
            )
        for n in self.notes:
            html += f"<p><i>note: {n}</i></p>"
        if self.timings_ms:
            html += f"<small>evaluated in {self.timings_ms.get('total', 0.0):.0f} ms</small>"
        return html

    # ---- plot ---------------------------------------------------------------------------------
    def plot(self, fig=None, ax=None):
        """A 2x2 dashboard: peak |S| vs speed with the zone limits; Campbell diagram; maneuver
        tilt; control currents with their limit.

        Parameters
        ----------
        fig : matplotlib Figure, optional
            Drawn into (cleared first); a new 11 x 7.5 in figure by default.
        ax : array of 4 Axes, optional
            Draw into these instead.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if ax is not None:
            axes = list(np.ravel(ax))
            if len(axes) != 4:
                raise InputError("ax", f"expected 4 Axes; got {len(axes)}")
            fig = axes[0].figure
        else:
            if fig is None:
                fig = plt.figure(figsize=(11, 7.5))
            else:
                fig.clear()
            axes = list(fig.subplots(2, 2).ravel())
        a0, a1, a2, a3 = axes
        rpm = self.speeds / RPM
        for j, c in enumerate(self.channels):
            a0.plot(rpm, np.where(np.isfinite(self.peak[:, j]), self.peak[:, j], np.nan), label=c)
        for lim, z in zip(self.limits, "ABC", strict=True):
            a0.axhline(lim, color="r", ls=":", lw=0.8)
            a0.annotate(f"{z}/{chr(ord(z) + 1)}", (rpm[-1], lim), color="r", fontsize=7, ha="right")
        a0.set_xlabel("speed (rpm)")
        a0.set_ylabel("peak |S| (absolute)")
        w = self.worst
        a0.set_title(f"sensitivity: worst {w['peak']:.2f} ({w['channel']}), zone {w['zone']}")
        a0.set_ylim(
            0,
            max(
                self.limits[-1] * 1.15,
                float(np.nanmax(np.where(np.isfinite(self.peak), self.peak, np.nan), initial=0.0))
                * 1.1,
            ),
        )
        a0.grid(True, alpha=0.3)
        a0.legend(fontsize="small", ncol=2)
        self.campbell.plot(ax=a1)
        a1.set_title(f"Campbell (min damping ratio {self.min_damping:.3f})")
        m = self.maneuver
        if m is not None:
            a2.plot(m.t, np.degrees(m.beta), label=r"$\beta$ (about y)")
            a2.plot(m.t, np.degrees(m.alpha), label=r"$\alpha$ (about x)")
            a2.set_xlabel("time (s)")
            a2.set_ylabel("tilt (deg)")
            ms = self.maneuver_summary()
            a2.set_title(
                f"maneuver {ms['maneuver']} at {ms['speed_rpm']:.0f} rpm, lambda {self.lam:g}"
                f"\npeak tilt {ms['peak_tilt_deg']:.3g} deg",
                fontsize="medium",
            )
            # an explicit place: "best" searches 220 000 points, >1 s on a loaded machine
            a2.legend(fontsize="small", loc="upper right")
            a2.grid(True, alpha=0.3)
            for j, c in enumerate(self.channels):
                a3.plot(m.t, m.current[:, j], lw=1, label=f"i_{c}")
            for s in (1, -1):
                a3.axhline(s * self.current_limit, color="k", ls="--", lw=0.8)
            a3.set_xlabel("time (s)")
            a3.set_ylabel("control current (A)")
            a3.set_title(
                f"control currents: peak {ms['peak_current_a']:.3f} A "
                f"of +-{self.current_limit:.3f} A"
                f"\nbearing displacement {ms['peak_displacement_um']:.3g} um "
                f"(zone A/B {ms['displacement_limit_um']:.0f} um)",
                fontsize="medium",
            )
            a3.legend(fontsize="small", ncol=4, loc="upper right")
            a3.grid(True, alpha=0.3)
        else:
            for a in (a2, a3):
                msg = self.notes[-1] if self.notes else "no maneuver run"
                a.text(0.5, 0.5, msg, ha="center", va="center", wrap=True)
        fig.tight_layout()
        return fig


def _profile(maneuver, axis: str):
    from ..maneuver import RateProfile, maneuver_A, maneuver_B

    if isinstance(maneuver, RateProfile):
        return maneuver
    if maneuver == "A":
        return maneuver_A(axis)
    if maneuver == "B":
        return maneuver_B(axis)
    raise InputError("maneuver", f"expected 'A', 'B', a RateProfile or None; got {maneuver!r}")


def _maneuver(design: Design, profile, speed: float, lam: float, dt: float):
    """Maneuver run on the design's family (shared with the sweep, not rebuilt); a sampled
    design runs at Ts."""
    from ..feedforward import feedforward_compensator
    from ..maneuver import simulate

    K = feedforward_compensator(design, speed, lam=lam) if lam else None
    return simulate(
        design, profile, speed, dt=None if design.controller.sampled else dt, feedforward=K
    )


@speed_checked()
def evaluate(
    design: Design,
    *,
    speeds=None,
    maneuver="A",
    axis: str = "x",
    speed: float | None = None,
    lam: float = 0.0,
    dt: float = 1e-3,
    margins: bool = True,
) -> TuningResult:
    """Evaluate a design fast enough for a slider: sensitivity, margins, modes, maneuver.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds of the sweep (rad/s); default 50 equally spaced over ``design.speed``.
    maneuver : {"A", "B"}, RateProfile or None
        Base maneuver to run at ``speed`` (the seed's A or B about ``axis``, or any
        profile); None skips the run.
    axis : {"x", "y", "both"}
        Axis of maneuver A or B.
    speed : float, optional
        Rotor speed of the maneuver run (rad/s); default ``design.speed.nominal``.
    lam : float
        Feedforward compensation factor lambda for the maneuver run
        (:func:`amb_design.feedforward.feedforward_compensator`, with the design's
        ``[feedforward]`` settings); 0 runs feedback alone.
    dt : float
        Output step of the maneuver run (s). Exact at the grid points when the profile's
        breakpoints lie on the grid (true for A and B at 1 ms); a sampled design runs at Ts.
    margins : bool
        Also compute gain, phase and disk margins.

    Returns
    -------
    TuningResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.tuning import evaluate
    >>> r = evaluate(amb.load_design().updated({"controller.kD": 0.03}), maneuver=None)
    >>> r.zones
    {'xu': 'A', 'xd': 'A', 'yu': 'A', 'yd': 'A'}
    """
    from ..analysis import campbell, loop_metrics, max_growth
    from ..maneuver import current_limit

    if not isinstance(design, Design):
        raise InputError("design", f"expected an amb_design.Design; got {type(design).__name__}")
    sp = speed_grid(design) if speeds is None else check_speeds(speeds)
    if not (isinstance(lam, int | float) and math.isfinite(lam) and lam >= 0):
        raise InputError("lam", f"expected a finite number >= 0; got {lam!r}")
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise InputError("dt", f"expected a step > 0 s; got {dt!r}")
    mspeed = design.speed.nominal if speed is None else float(speed)
    if not math.isfinite(mspeed):
        raise InputError("speed", f"expected a finite speed (rad/s); got {speed!r}")
    profile = None if maneuver is None else _profile(maneuver, axis)
    tm = {}
    notes: list[str] = []
    t0 = time.perf_counter()
    with single_blas_thread():
        fam = closed_loop_family(design)
        t1 = time.perf_counter()
        camp = campbell(design, sp, family=fam)
        t2 = time.perf_counter()
        lm = loop_metrics(fam, sp, "sensor", 0.0, margins=margins)
        t3 = time.perf_counter()
        man = None
        if profile is not None:
            k = np.flatnonzero(sp == mspeed)
            g = camp.max_real[k] if k.size else max_growth(fam, np.array([mspeed]))
            if np.all(g <= 0):
                man = _maneuver(design, profile, mspeed, lam, dt)
            else:
                notes.append(
                    f"maneuver not simulated: the closed loop is unstable at {mspeed / RPM:.0f} rpm"
                )
        t4 = time.perf_counter()
    tm.update(
        family=(t1 - t0) * 1e3,
        campbell=(t2 - t1) * 1e3,
        sweep=(t3 - t2) * 1e3,
        maneuver=(t4 - t3) * 1e3,
        total=(t4 - t0) * 1e3,
    )
    return TuningResult(
        design=design,
        speeds=sp,
        metrics=lm,
        limits=tuple(design.limits.sensitivity_zones),
        margins_computed=bool(margins),
        campbell=camp,
        maneuver=man,
        maneuver_speed=mspeed,
        lam=float(lam),
        current_limit=current_limit(design),
        timings_ms=tm,
        notes=tuple(notes),
    )
