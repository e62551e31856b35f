"""Peak sensitivity per channel over speed and the ISO 14839-3 zone.

The peak of ``|S_c(j w)|`` (loop broken at the sensor of channel c, the others closed) at each
speed is :func:`~amb_design.analysis.loopmetrics.loop_metrics`'s: searched on the design's
search grid (grid policy plus points across each lightly damped mode) and refined between grid
neighbours, so it depends on the design and the speed only, not on the grid the result is
plotted on (``freqs``). The zone is A below the first limit of
``design.limits.sensitivity_zones`` (default 3), B below the second (4), C below the third (5),
D above; an unstable closed loop is zone D with an infinite peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import CHANNELS, RPM, Design
from ..model import (
    argworst,
    check_omega,
    check_speeds,
    closed_loop_family,
    frequency_grid,
    speed_grid,
    worst_key,
)
from ..model.blas import blas1
from ..model.speedcheck import speed_checked
from .loopmetrics import LoopMetrics, loop_metrics
from .loops import LoopResponse, loop_responses
from .modes import _axes

ct = lazy_module("control")

__all__ = ["SensitivityResult", "iso_zone", "sensitivity", "sensitivity_result"]


def iso_zone(peak: float, limits=(3.0, 4.0, 5.0)) -> str:
    """ISO 14839-3 zone of a peak sensitivity (absolute): "A", "B", "C" or "D".

    Examples
    --------
    >>> from amb_design.analysis import iso_zone
    >>> iso_zone(2.9), iso_zone(3.5), iso_zone(4.5), iso_zone(5.0)
    ('A', 'B', 'C', 'D')
    """
    a, b, c = limits
    if not np.isfinite(peak):
        return "D"
    return "A" if peak < a else "B" if peak < b else "C" if peak < c else "D"


def _db(x):
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(x)


@short_repr
@dataclass(frozen=True)
class SensitivityResult:
    """Peak sensitivity per channel over speed (see :func:`sensitivity`).

    Attributes
    ----------
    speeds : ndarray (S,)
        rad/s.
    peak : ndarray (S, 4)
        Refined peak |S_c| at each speed (absolute; inf where the loop is unstable).
    peak_omega : ndarray (S, 4)
        Frequency of that peak (rad/s).
    limits : tuple of 3 float
        Zone limits A/B, B/C, C/D (absolute).
    stable : ndarray (S,) bool
        Closed-loop stability at each speed.
    omega : ndarray (F,)
        Frequency grid (rad/s).
    magnitude : ndarray (S, F, 4)
        |S_c(j w)| on the grid.
    sigma_max_peak : ndarray (S,)
        Peak over the grid of sigma_max of the 4x4 sensitivity.
    """

    speeds: np.ndarray
    peak: np.ndarray
    peak_omega: np.ndarray
    limits: tuple[float, float, float]
    stable: np.ndarray
    omega: np.ndarray
    magnitude: np.ndarray
    sigma_max_peak: np.ndarray
    channels: tuple[str, ...] = CHANNELS

    # ---- per channel, worst over speed -------------------------------------------------------
    def channel_summary(self, channel: str) -> dict:
        """{peak, peak_db, freq_hz, speed_rpm, zone} of one channel, worst over speeds."""
        j = self.channels.index(channel)
        k = argworst(self.peak[:, j])  # where: the tie rule (first speed among equal peaks)
        p = float(np.max(self.peak[:, j]))  # the value: the extreme
        return {
            "peak": p,
            "peak_db": float(_db(p)),
            "freq_hz": float(self.peak_omega[k, j] / (2 * np.pi)),
            "speed_rpm": float(self.speeds[k] / RPM),
            "zone": iso_zone(p, self.limits),
        }

    @property
    def worst(self) -> dict:
        """Worst channel: {channel, peak, peak_db, freq_hz, speed_rpm, zone}."""
        rows = {c: self.channel_summary(c) for c in self.channels}
        c = worst_key(rows, key=lambda n: rows[n]["peak"])  # ties: first in CHANNELS order
        # the channel by the tie rule, the value the extreme (channels equal to 1e-13 differ
        # in the last bits between machines; the value does not depend on which is named)
        p = max(r["peak"] for r in rows.values())
        return {
            "channel": c,
            **rows[c],
            "peak": p,
            "peak_db": float(_db(p)),
            "zone": iso_zone(p, self.limits),
        }

    @property
    def zone(self) -> str:
        """Zone of the worst channel."""
        return self.worst["zone"]

    def to_dict(self) -> dict:
        """Plain dict.

        Keys: ``channels``: {c: {peak, peak_db, freq_hz, speed_rpm, zone}}; ``worst``:
        {channel, peak, peak_db, freq_hz, speed_rpm, zone}; ``limits``; ``speeds_rpm``;
        ``peak_vs_speed``: {c: [peak per speed]}; ``sigma_max_peak`` (worst over speeds);
        ``stable`` (all speeds). Infinite peaks (unstable) are given as None (JSON has no inf).
        """

        def f(x):
            return float(x) if np.isfinite(x) else None

        ch = {}
        for c in self.channels:
            r = self.channel_summary(c)
            ch[c] = {k: (f(v) if isinstance(v, float) else v) for k, v in r.items()}
        w = self.worst
        return {
            "channels": ch,
            "worst": {k: (f(v) if isinstance(v, float) else v) for k, v in w.items()},
            "limits": [float(x) for x in self.limits],
            "speeds_rpm": [float(x) for x in self.speeds / RPM],
            "peak_vs_speed": {
                c: [f(x) for x in self.peak[:, j]] for j, c in enumerate(self.channels)
            },
            "sigma_max_peak": f(np.max(self.sigma_max_peak)),
            "stable": bool(np.all(self.stable)),
        }

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><td>{c}</td><td>{r['peak']:.3f}</td><td>{r['peak_db']:.2f}</td>"
            f"<td>{r['freq_hz']:.1f}</td><td>{r['speed_rpm']:.0f}</td><td>{r['zone']}</td></tr>"
            for c, r in ((c, self.channel_summary(c)) for c in self.channels)
        )
        return (
            "<b>Sensitivity (ISO 14839-3)</b><table><tr><th>channel</th><th>peak</th>"
            "<th>dB</th><th>Hz</th><th>rpm</th><th>zone</th></tr>" + rows + "</table>"
        )

    # ---- plots ------------------------------------------------------------------------------
    def plot(self, ax=None, speed: float | None = None):
        """|S_c(j w)| (absolute, log axes, frequency in Hz) of every channel at the worst speed
        (or ``speed``), the other speeds in grey, the ISO zones shaded and labelled;
        coinciding channels drawn once. Returns the Figure."""
        from .._plot import (
            LINESTYLES,
            coinciding,
            fix_margins,
            joined,
            legend_right,
            plain_log,
            shade_zones,
        )

        fig, ax, own = _axes(ax, (8.0, 4.6))
        if speed is None:
            k = argworst(np.where(np.isfinite(self.peak), self.peak, -1).max(axis=1))
        else:
            k = int(np.argmin(np.abs(self.speeds - float(speed))))
        fhz = self.omega / (2 * np.pi)
        ok = np.asarray(self.stable, bool)  # |S| of an unstable loop means nothing: not drawn
        others = [kk for kk in range(self.speeds.size) if kk != k and ok[kk]]
        for kk in others:
            ax.loglog(
                fhz,
                self.magnitude[kk, :, 0],
                color="0.6",
                lw=0.4,
                alpha=0.5,
                label="other speeds" if kk == others[0] else None,
            )
        if ok[k]:
            groups = coinciding(self.channels, [self.magnitude[k, :, j] for j in range(4)])
            for n, (names, c) in enumerate(groups):
                ax.loglog(fhz, c, label=f"|S| {joined(names)}", lw=1.4, ls=LINESTYLES[n % 4])
        else:
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlim(float(fhz[0]), float(fhz[-1]))
            ax.set_ylim(0.1, 10.0)
        if not ok.all():
            ax.text(
                0.02,
                0.04,
                f"not drawn: {int(np.sum(~ok))} of {ok.size} speeds where the loop is unstable",
                transform=ax.transAxes,
                fontsize=8,
                color="0.3",
                bbox={"fc": "white", "ec": "0.8", "lw": 0.5},
            )
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("|S| (-)")
        plain_log(ax.xaxis)
        plain_log(ax.yaxis)
        shade_zones(ax, self.limits)
        w = self.worst
        pk = "unstable" if w["peak"] is None or not np.isfinite(w["peak"]) else f"{w['peak']:.3g}"
        ax.set_title(
            f"Sensitivity at {self.speeds[k] / RPM:.0f} rpm (worst speed); worst peak |S| = "
            f"{pk}, zone {w['zone']}",
            fontsize=10,
        )
        ax.grid(True, which="both", alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=1.9)
        return fig

    def plot_vs_speed(self, ax=None):
        """Peak |S| of each channel vs speed (rpm), the ISO zones shaded and labelled;
        coinciding channels drawn once."""
        from .._plot import LINESTYLES, coinciding, fix_margins, joined, legend_right, shade_zones

        fig, ax, own = _axes(ax, (8.0, 4.4))
        pk = np.where(np.isfinite(self.peak), self.peak, np.nan)
        for n, (names, c) in enumerate(
            coinciding(self.channels, [pk[:, j] for j in range(pk.shape[1])])
        ):
            ax.plot(self.speeds / RPM, c, label=joined(names), lw=1.4, ls=LINESTYLES[n % 4])
        if np.isnan(pk).any():
            bad = np.isnan(pk).any(axis=1)
            ax.plot(
                self.speeds[bad] / RPM,
                np.full(bad.sum(), self.limits[-1]),
                "rx",
                label="unstable (no peak)",
            )
        ax.set_ylim(bottom=min(1.0, np.nanmin(pk) * 0.95) if np.isfinite(pk).any() else 1.0)
        shade_zones(ax, self.limits, top=self.limits[-1] * 1.15)
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("peak |S| over frequency (-)")
        ax.set_title(
            "Peak sensitivity of each channel vs rotor speed (ISO 14839-3 zones)", fontsize=10
        )
        ax.grid(True, alpha=0.3)
        legend_right(ax, title="channel")
        if own:
            fix_margins(fig, right=1.9)
        return fig


def sensitivity_result(design: Design, lm: LoopMetrics, loops: LoopResponse) -> SensitivityResult:
    """The :class:`SensitivityResult` view of sensor-loop metrics and the plotted loops."""
    return SensitivityResult(
        speeds=lm.speeds,
        peak=lm.peak,
        peak_omega=lm.peak_omega,
        limits=tuple(design.limits.sensitivity_zones),
        stable=lm.stable,
        omega=loops.omega,
        magnitude=np.abs(loops.S),
        sigma_max_peak=loops.sigma_max.max(axis=1),
    )


@speed_checked()
@blas1
def sensitivity(
    design: Design,
    speeds=None,
    freqs=None,
    *,
    controller: ct.LTI | None = None,
) -> SensitivityResult:
    """Peak ISO 14839-3 sensitivity of every channel over speed, and its zone.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds (rad/s); default 50 over ``design.speed``.
    freqs : array_like, optional
        Angular frequencies (rad/s) of the arrays and plots; default
        :func:`amb_design.model.frequency_grid` (the peaks do not depend on it).
    controller : control.LTI, optional

    Returns
    -------
    SensitivityResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import sensitivity
    >>> r = sensitivity(amb.load_design(), speeds=[0.0])
    >>> round(r.worst["peak"], 3), r.worst["zone"]
    (1.53, 'A')
    """
    speeds = speed_grid(design) if speeds is None else check_speeds(speeds)
    omega = frequency_grid(design) if freqs is None else check_omega(freqs, design)
    fam = closed_loop_family(design, controller)
    lm = loop_metrics(fam, speeds, "sensor", margins=False)
    return sensitivity_result(design, lm, loop_responses(design, speeds, omega, family=fam))
