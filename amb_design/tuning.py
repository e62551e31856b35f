"""Interactive tuning: a fast re-evaluation of a design and a notebook app around it.

:func:`evaluate` computes, for one design, what an engineer looks at while moving a slider:
the ISO 14839-3 sensitivity peak and zone of every channel over the speed range, the
loop-at-a-time gain, phase and (balanced) disk margins, the closed-loop whirl modes for a
Campbell diagram, and the response to a base maneuver (tilt, currents, bearing displacement)
with its limits at the nominal speed. For the seed design one re-evaluation (new design,
family rebuilt) takes about 60 ms on the 2-core CI machine (``benchmarks/bench_tuning.py``),
against about 0.6 s for :func:`amb_design.analysis.sensitivity` over 50 speeds plus
:func:`amb_design.maneuver.simulate`, and 1.1 s with :func:`amb_design.analysis.margins`.

How it is fast, and why the numbers are the reference's:

* The closed loop is built once per design as a balanced, speed-affine family
  (:func:`amb_design.analysis.speed_family`); the eigenvalues and eigenvectors of all speeds
  come from one batched ``numpy.linalg.eig`` over the ``(S, n, n)`` stack.
* Every channel sensitivity ``S_c(x) = sum_k R_ck / (x - lambda_k) + D_cc`` is evaluated in this
  modal form (speeds whose eigenvector matrix has condition number above 1e5 use the Schur
  route of :func:`amb_design.analysis.resolvent_at` instead). The grid is modest: ``n_freq``
  log-spaced points plus nine points across each lightly damped mode
  (``omega_d + c |Re s|``, ``c`` in -3..3), so no resonance falls between grid points. The
  peak is then refined by the same two 65-point zooms as :func:`amb_design.analysis.sensitivity`
  and the margin crossings by the same regula falsi iteration as
  :func:`amb_design.analysis.margins`, on the exact modal response: the refined numbers do not
  depend on the grid. ``tests/test_tuning.py`` checks them against the analysis package.
* The maneuver runs through :func:`amb_design.maneuver.simulate_lti` at a 1 ms output step.
  The run is exact at the grid points for the piecewise-linear rate of maneuvers A and B (all
  breakpoints lie on the grid); the step only sets how finely the output is sampled. For the
  seed design at 3000 rpm the peak tilt, current and bearing displacement at 1 ms differ from
  those at the default 0.2 ms step of :func:`amb_design.maneuver.simulate` by less than 1e-5
  relative (the benchmark prints it). A fast transient (e.g. the small residue left by
  lambda = 1) is sampled more coarsely: pass a smaller ``dt`` when that matters.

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
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .design import CHANNELS, RPM, Design, dump_design, load_design
from .errors import InputError

__all__ = [
    "TUNING_KEYS",
    "TuningResult",
    "evaluate",
    "tuned_design",
    "tuning_app",
    "tuning_update",
    "tuning_values",
    "write_tuned_design",
]

#: Slider name -> dotted design key (file units) that :func:`tuned_design` sets.
TUNING_KEYS = {
    "kP": "controller.kP",
    "kI": "controller.kI",
    "kD": "controller.kD",
    "N": "controller.N",
    "speed_rpm": "speed.nominal_rpm",
    "lam": "feedforward.lambda",
}

_EIG_COND_LIMIT = 1e5
_MODE_OFFSETS = np.array([-3.0, -1.5, -0.75, -0.25, 0.0, 0.25, 0.75, 1.5, 3.0])
_ZOOM = 65


# --------------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TuningResult:
    """What :func:`evaluate` computed for one design.

    Attributes
    ----------
    design : Design
        The design evaluated.
    speeds : ndarray (S,)
        Rotor speeds of the sweep (rad/s).
    peak : ndarray (S, 4)
        Refined peak ``|S_c|`` per speed and channel (absolute; inf where unstable).
    peak_omega : ndarray (S, 4)
        Frequency of that peak (rad/s).
    limits : tuple of 3 float
        ISO 14839-3 zone limits A/B, B/C, C/D on ``|S|`` (absolute).
    stable : ndarray (S,) bool
        Closed-loop stability at each speed.
    gain_margin_db, phase_margin_deg, disk_margin : ndarray (S, 4) or None
        Loop-at-a-time margins with the loop broken at each sensor, as
        :func:`amb_design.analysis.margins` defines them (gain margin: distance in dB to the
        nearest destabilizing gain factor; phase margin signed, deg; balanced (skew 0) disk
        margin). 0 where the closed loop is unstable; None when ``margins=False``.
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
    peak: np.ndarray
    peak_omega: np.ndarray
    limits: tuple[float, float, float]
    stable: np.ndarray
    gain_margin_db: np.ndarray | None
    phase_margin_deg: np.ndarray | None
    disk_margin: np.ndarray | None
    campbell: object
    maneuver: object
    maneuver_speed: float
    lam: float
    current_limit: float
    timings_ms: dict = field(default_factory=dict, compare=False)
    notes: tuple[str, ...] = ()
    channels: tuple[str, ...] = CHANNELS

    # ---- summaries ----------------------------------------------------------------------------
    def channel_summary(self, channel: str) -> dict:
        """Worst over speed of one channel: {peak, freq_hz, speed_rpm, zone[, gm_db, pm_deg,
        disk_margin]} (margins: the smallest over speed)."""
        from .analysis import iso_zone

        if channel not in self.channels:
            raise InputError("channel", f"expected one of {self.channels}; got {channel!r}")
        j = self.channels.index(channel)
        k = int(np.argmax(self.peak[:, j]))
        p = float(self.peak[k, j])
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
        c = max(rows, key=lambda n: rows[n]["peak"])
        return {"channel": c, **rows[c]}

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
            a2.legend(fontsize="small")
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
            a3.legend(fontsize="small", ncol=4)
            a3.grid(True, alpha=0.3)
        else:
            for a in (a2, a3):
                msg = self.notes[-1] if self.notes else "no maneuver run"
                a.text(0.5, 0.5, msg, ha="center", va="center", wrap=True)
        fig.tight_layout()
        return fig


# --------------------------------------------------------------------------------------------
# fast sweep: modal sensitivities and margins over speed
# --------------------------------------------------------------------------------------------
class _ModalSweep:
    """Channel sensitivities ``S_c`` at every speed, evaluable at any (speed, channel, omega)."""

    def __init__(self, fam, speeds: np.ndarray):
        from .analysis import resolvent_at
        from .analysis._core import SENSOR_IN, SENSOR_OUT

        self.dt = fam.dt
        S = speeds.size
        ii, oo = fam.idx_in(SENSOR_IN), fam.idx_out(SENSOR_OUT)
        mats = [fam.at(float(w)) for w in speeds]
        A = np.stack([m[0] for m in mats])
        B = np.stack([m[1][:, ii] for m in mats])
        C = np.stack([m[2][oo] for m in mats])
        D = np.stack([m[3][np.ix_(oo, ii)] for m in mats])
        lam, V = np.linalg.eig(A)
        n = V.shape[1]
        Vi = np.linalg.inv(V)
        # 1-norm condition number (within a factor n of the 2-norm one; no SVD needed)
        with np.errstate(invalid="ignore", over="ignore"):
            cond = np.abs(V).sum(axis=1).max(axis=1) * np.abs(Vi).sum(axis=1).max(axis=1)
        self.good = np.isfinite(cond) & (cond < _EIG_COND_LIMIT)
        self.lam = lam
        Vi = np.where(self.good[:, None, None], Vi, np.eye(n)[None])
        V = np.where(self.good[:, None, None], V, np.eye(n)[None])
        WB = Vi @ B  # (S, n, 4)
        CV = C @ V  # (S, 4, n)
        self.R = np.swapaxes(CV, 1, 2) * WB  # (S, n, 4): residues of the diagonal entries
        self.d = np.einsum("kjj->kj", D)
        self.fallback = {
            int(k): resolvent_at(fam, float(speeds[k]), SENSOR_IN, SENSOR_OUT)
            for k in np.flatnonzero(~self.good)
        }
        self.s = fam.to_s(lam)
        self.S = S

    def variable(self, omega):
        omega = np.asarray(omega, float)
        return np.exp(1j * omega * self.dt) if self.dt else 1j * omega

    def grid(self, omega: np.ndarray) -> np.ndarray:
        """``S`` on per-speed grids ``omega`` (S, F): shape (S, F, 4)."""
        x = self.variable(omega)
        G = 1.0 / (x[:, :, None] - self.lam[:, None, :])
        H = G @ self.R + self.d[:, None, :]
        for k, res in self.fallback.items():
            H[k] = np.stack([res.entry(omega[k], j, j) for j in range(4)], axis=1)
        return H

    def pairs(self, k: np.ndarray, j: np.ndarray):
        """Evaluator ``f(omega)`` of ``S_j`` at speed index ``k`` for fixed pairs (P,); ``omega``
        is (P,) or (P, Z)."""
        k = np.asarray(k, int)
        j = np.asarray(j, int)
        lam = self.lam[k][:, None, :]  # (P, 1, n)
        R = self.R[k, :, j][:, :, None]  # (P, n, 1)
        d = self.d[k, j][:, None]
        fb = [(kb, np.flatnonzero(k == kb)) for kb in self.fallback]
        fb = [(kb, sel) for kb, sel in fb if sel.size]

        def f(omega):
            omega = np.asarray(omega, float)
            w2 = omega.reshape(k.size, -1)
            x = self.variable(w2)
            out = (1.0 / (x[:, :, None] - lam) @ R)[:, :, 0] + d
            for kb, sel in fb:
                Z = w2.shape[1]
                out[sel] = (
                    self.fallback[kb]
                    .diag_points(w2[sel].ravel(), np.repeat(j[sel], Z))
                    .reshape(-1, Z)
                )
            return out.reshape(omega.shape)

        return f


def _frequency_grid(sw: _ModalSweep, w_lo: float, w_hi: float, n_freq: int) -> np.ndarray:
    """Per-speed grids (S, F): log-spaced points plus points across each lightly damped mode."""
    base = np.geomspace(w_lo, w_hi, n_freq)
    s = sw.s
    wd = np.abs(s.imag)
    sig = np.maximum(np.abs(s.real), 1e-3 * wd)
    light = (s.imag > 0) & (wd > w_lo) & (wd < w_hi) & (np.abs(s.real) < 0.5 * np.abs(s))
    pts = wd[:, :, None] + sig[:, :, None] * _MODE_OFFSETS[None, None, :]
    pts = np.sort(np.where(light[:, :, None], pts, np.inf).reshape(sw.S, -1), axis=1)
    pts = pts[:, : max(int(light.sum(axis=1).max()), 1) * _MODE_OFFSETS.size]
    pts = np.clip(np.where(np.isfinite(pts), pts, w_hi), w_lo, w_hi)
    grid = np.concatenate([np.broadcast_to(base, (sw.S, base.size)), pts], axis=1)
    return np.sort(grid, axis=1)


def _zoom_max(f, omega: np.ndarray, vals: np.ndarray):
    """Refine the maxima of sampled curves by two zooms of 65 points between grid neighbours.

    ``omega`` (P, F) grids, ``vals`` (P, F) values; ``f(w)`` evaluates all P curves at
    ``w`` (P, Z). Returns (peak (P,), omega_peak (P,)).
    """
    P, F = vals.shape
    r = np.arange(P)
    i = np.argmax(vals, axis=1)
    best = vals[r, i].astype(float)
    wbest = omega[r, i].astype(float)
    lo = omega[r, np.maximum(i - 1, 0)]
    hi = omega[r, np.minimum(i + 1, F - 1)]
    t = np.linspace(0.0, 1.0, _ZOOM)
    for _ in range(2):
        w = np.exp(np.log(lo)[:, None] + np.log(hi / lo)[:, None] * t[None, :])
        m = f(w)
        k = np.argmax(m, axis=1)
        mk = m[r, k]
        better = mk > best
        best = np.where(better, mk, best)
        wbest = np.where(better, w[r, k], wbest)
        lo = w[r, np.maximum(k - 1, 0)]
        hi = w[r, np.minimum(k + 1, _ZOOM - 1)]
    return best, wbest


def _illinois(f, a, b, fa, fb, xtol=1e-12, iters=60):
    """The analysis package's vectorized Illinois root finder (one implementation)."""
    from .analysis.margins import _illinois as illinois

    return illinois(f, a, b, fa, fb, xtol=xtol, iters=iters)


def _margins(sw: _ModalSweep, omega: np.ndarray, Sg: np.ndarray):
    """Loop-at-a-time gain (dB), phase (deg) and balanced disk margins (S, 4) of L = 1/S - 1."""
    S, _, J = Sg.shape
    with np.errstate(divide="ignore", invalid="ignore"):
        Lg = 1.0 / Sg - 1.0

        W = np.broadcast_to(omega[:, :, None], Sg.shape)
        # phase crossovers: Im L changes sign with Re L < 0 at one end
        im = Lg.imag
        k, i, j = np.nonzero(np.signbit(im[:, :-1]) != np.signbit(im[:, 1:]))
        keep = (Lg[k, i, j].real < 0) | (Lg[k, i + 1, j].real < 0)
        k, i, j = k[keep], i[keep], j[keep]
        up = np.full((S, J), np.inf)
        low = np.zeros((S, J))
        if k.size:
            Sp = sw.pairs(k, j)
            wpc = _illinois(
                lambda w: (1.0 / Sp(w) - 1.0).imag,
                W[k, i, j],
                W[k, i + 1, j],
                im[k, i, j],
                im[k, i + 1, j],
            )
            Lpc = 1.0 / Sp(wpc) - 1.0
            neg = Lpc.real < 0
            g = -1.0 / Lpc.real[neg]
            kk, jj = k[neg], j[neg]
            hi_sel = g > 1
            np.minimum.at(up, (kk[hi_sel], jj[hi_sel]), g[hi_sel])
            lo_sel = g < 1
            np.maximum.at(low, (kk[lo_sel], jj[lo_sel]), g[lo_sel])
        gm = np.minimum(20 * np.log10(up), -20 * np.log10(low))
        # gain crossovers: log|L| changes sign
        lm = np.log(np.abs(Lg))
        k, i, j = np.nonzero(np.signbit(lm[:, :-1]) != np.signbit(lm[:, 1:]))
        pm = np.full((S, J), np.inf)
        if k.size:
            Sg_ = sw.pairs(k, j)
            wgc = _illinois(
                lambda w: np.log(np.abs(1.0 / Sg_(w) - 1.0)),
                W[k, i, j],
                W[k, i + 1, j],
                lm[k, i, j],
                lm[k, i + 1, j],
            )
            ang = np.angle(1.0 / Sg_(wgc) - 1.0)
            p = np.degrees((ang + 2 * np.pi) % (2 * np.pi) - np.pi)
            order = np.lexsort((np.abs(p), j, k))  # by pair, then |pm|
            kk, jj, pp = k[order], j[order], p[order]
            first = np.ones(kk.size, bool)
            first[1:] = (kk[1:] != kk[:-1]) | (jj[1:] != jj[:-1])
            pm[kk[first], jj[first]] = pp[first]
    return gm, pm


def _sweep(fam, speeds: np.ndarray, n_freq: int, want_margins: bool):
    from .analysis._core import default_omega

    sw = _ModalSweep(fam, speeds)
    om = default_omega(fam.design, 2)
    omega = _frequency_grid(sw, float(om[0]), float(om[-1]), n_freq)
    Sg = sw.grid(omega)  # (S, F, 4)
    S, F, J = Sg.shape
    kk = np.repeat(np.arange(S), J)
    jj = np.tile(np.arange(J), S)
    om_p = np.repeat(omega, J, axis=0)  # (S*J, F) rows ordered (k, j)
    vals = np.abs(np.swapaxes(Sg, 1, 2)).reshape(S * J, F)
    Sp = sw.pairs(kk, jj)

    def f(c):
        return lambda w: np.abs(Sp(w) + c)

    peak, wpk = _zoom_max(f(0.0), om_p, vals)
    out = {"peak": peak.reshape(S, J), "peak_omega": wpk.reshape(S, J), "omega": omega}
    if want_margins:
        gm, pm = _margins(sw, omega, Sg)
        vals_d = np.abs(np.swapaxes(Sg - 0.5, 1, 2)).reshape(S * J, F)
        dpk, _ = _zoom_max(f(-0.5), om_p, vals_d)
        out.update(gm=gm, pm=pm, disk=1.0 / dpk.reshape(S, J))
    return out


# --------------------------------------------------------------------------------------------
# fast maneuver run
# --------------------------------------------------------------------------------------------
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
_DRIVE = ("thetadot_x", "thetadot_y", "thetaddot_x", "thetaddot_y")


def _profile(maneuver, axis: str):
    from .maneuver import RateProfile, maneuver_A, maneuver_B

    if isinstance(maneuver, RateProfile):
        return maneuver
    if maneuver == "A":
        return maneuver_A(axis)
    if maneuver == "B":
        return maneuver_B(axis)
    raise InputError("maneuver", f"expected 'A', 'B', a RateProfile or None; got {maneuver!r}")


def _maneuver(design: Design, fam, profile, speed: float, lam: float, dt: float):
    """Maneuver run reusing the tuning family's closed loop (see :func:`simulate`'s
    ``system``); sampled designs rebuild their exact discrete loop."""
    from .feedforward import feedforward_compensator
    from .maneuver import simulate

    K = feedforward_compensator(design, speed, lam=lam) if lam else None
    if fam.dt:
        return simulate(design, profile, speed, feedforward=K)
    A, B, C, D = fam.raw(speed)
    return simulate(
        design,
        profile,
        speed,
        dt=dt,
        feedforward=K,
        system=(A, B, C, D, fam.inputs, fam.outputs),
    )


# --------------------------------------------------------------------------------------------
# evaluate
# --------------------------------------------------------------------------------------------
def evaluate(
    design: Design,
    *,
    speeds=None,
    maneuver="A",
    axis: str = "x",
    speed: float | None = None,
    lam: float = 0.0,
    dt: float = 1e-3,
    n_freq: int = 300,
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
    n_freq : int
        Log-spaced base frequencies per speed (plus nine per lightly damped mode).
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
    from .analysis import campbell, max_growth, speed_family
    from .analysis._core import check_speeds, default_speeds, single_blas_thread
    from .maneuver import current_limit

    if not isinstance(design, Design):
        raise InputError("design", f"expected an amb_design.Design; got {type(design).__name__}")
    sp = default_speeds(design) if speeds is None else check_speeds(speeds)
    if not (isinstance(lam, int | float) and math.isfinite(lam) and lam >= 0):
        raise InputError("lam", f"expected a finite number >= 0; got {lam!r}")
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise InputError("dt", f"expected a step > 0 s; got {dt!r}")
    if not (isinstance(n_freq, int) and n_freq >= 20):
        raise InputError("n_freq", f"expected an integer >= 20; got {n_freq!r}")
    mspeed = design.speed.nominal if speed is None else float(speed)
    if not math.isfinite(mspeed):
        raise InputError("speed", f"expected a finite speed (rad/s); got {speed!r}")
    profile = None if maneuver is None else _profile(maneuver, axis)
    tm = {}
    notes: list[str] = []
    t0 = time.perf_counter()
    with single_blas_thread():
        fam = speed_family(design, speed_ref=max(float(np.max(np.abs(sp))), abs(mspeed)))
        t1 = time.perf_counter()
        camp = campbell(design, sp, family=fam)
        t2 = time.perf_counter()
        sw = _sweep(fam, sp, n_freq, margins)
        t3 = time.perf_counter()
        man = None
        if profile is not None:
            g = camp.max_real if np.any(sp == mspeed) else None
            g = g[sp == mspeed] if g is not None else max_growth(fam, np.array([mspeed]))
            if np.all(g <= 0):
                man = _maneuver(design, fam, profile, mspeed, lam, dt)
            else:
                notes.append(
                    f"maneuver not simulated: the closed loop is unstable at {mspeed / RPM:.0f} rpm"
                )
        t4 = time.perf_counter()
    stable = camp.max_real <= 0
    peak = np.where(stable[:, None], sw["peak"], np.inf)
    pw = np.where(stable[:, None], sw["peak_omega"], np.nan)
    gm = pm = disk = None
    if margins:
        gm = np.where(stable[:, None], sw["gm"], 0.0)
        pm = np.where(stable[:, None], sw["pm"], 0.0)
        disk = np.where(stable[:, None], sw["disk"], 0.0)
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
        peak=peak,
        peak_omega=pw,
        limits=tuple(design.limits.sensitivity_zones),
        stable=stable,
        gain_margin_db=gm,
        phase_margin_deg=pm,
        disk_margin=disk,
        campbell=camp,
        maneuver=man,
        maneuver_speed=mspeed,
        lam=float(lam),
        current_limit=current_limit(design),
        timings_ms=tm,
        notes=tuple(notes),
    )


# --------------------------------------------------------------------------------------------
# tuning values <-> designs, and the update step of the app
# --------------------------------------------------------------------------------------------
def tuning_values(design: Design) -> dict[str, float]:
    """The slider values of a design: kP, kI (1/s), kD (s), N (rad/s) of channel xu,
    speed_rpm (nominal, rpm) and lam (feedforward lambda).

    Examples
    --------
    >>> import amb_design as amb
    >>> tuning_values(amb.load_design())["kD"]
    0.02
    """
    g = design.controller.channels[0]
    return {
        "kP": float(g.kP),
        "kI": float(g.kI),
        "kD": float(g.kD),
        "N": float(g.N),
        "speed_rpm": float(design.speed.nominal_rpm),
        "lam": float(design.feedforward.lam),
    }


def _check_values(values: Mapping[str, float]) -> dict[str, float]:
    if not isinstance(values, Mapping):
        raise InputError("values", f"expected a mapping; got {type(values).__name__}")
    bad = [k for k in values if k not in TUNING_KEYS]
    if bad:
        raise InputError("values", f"unknown key {bad[0]!r}; expected among {list(TUNING_KEYS)}")
    out = {}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"values.{k}", f"expected a finite number; got {v!r}")
        out[k] = float(v)
    return out


def tuned_design(design: Design, values: Mapping[str, float]) -> Design:
    """``design`` with tuning values applied (shared PID gains, nominal speed, lambda).

    Parameters
    ----------
    design : Design
    values : mapping
        Any of ``kP``, ``kI`` (1/s), ``kD`` (s), ``N`` (rad/s), ``speed_rpm`` (rpm), ``lam``.
        The gains set every channel's shared gain (``controller.kP`` ...); per-channel
        overrides in the design file, if any, still win.

    Returns
    -------
    Design
        Re-validated by :meth:`Design.updated` (a bad value raises ``DesignError``).
    """
    vals = _check_values(values)
    return design.updated({TUNING_KEYS[k]: v for k, v in vals.items()})


def tuning_update(
    design: Design, values: Mapping[str, float], **evaluate_kw
) -> tuple[Design, TuningResult]:
    """One step of the tuning app, without widgets: apply ``values`` and evaluate.

    The maneuver runs at the tuned nominal speed (``values["speed_rpm"]`` if given) with
    the feedforward factor ``values["lam"]`` if given, else feedback alone (lambda = 0).

    Parameters
    ----------
    design : Design
        The design the values are applied to.
    values : mapping
        As :func:`tuned_design`.
    **evaluate_kw
        Passed to :func:`evaluate` (``speeds``, ``maneuver``, ``n_freq`` ...).

    Returns
    -------
    (Design, TuningResult)

    Examples
    --------
    >>> import amb_design as amb
    >>> d, r = tuning_update(amb.load_design(), {"kD": 0.025, "lam": 0.5})
    >>> d.controller.channels[0].kD, r.lam
    (0.025, 0.5)
    """
    new = tuned_design(design, values)
    lam = float(values.get("lam", 0.0))
    return new, evaluate(new, lam=lam, **evaluate_kw)


def write_tuned_design(design: Design, path) -> Path:
    """Write ``design`` to a TOML file and check that it loads back equal.

    The file is what ``python -m amb_design.report --design FILE`` and
    ``python -m amb_design.gates --design FILE`` read.

    Returns
    -------
    pathlib.Path
    """
    p = dump_design(design, path)
    back = load_design(p)
    if back != design:  # pragma: no cover - dump_design guarantees a round trip
        raise InputError("path", f"{p} does not load back to the same design")
    return p


# --------------------------------------------------------------------------------------------
# the widget app
# --------------------------------------------------------------------------------------------
def _slider_ranges(values: dict[str, float], design: Design) -> dict[str, tuple]:
    """(min, max, step) of each slider around the design's values."""

    def around(v, lo=0.2, hi=3.0, floor=0.0):
        v = max(v, floor)
        return (lo * v, hi * v, v / 100.0)

    kI = values["kI"]
    return {
        "kP": around(values["kP"], floor=1e-3),
        "kI": (0.0, max(5.0 * kI, 1.0), max(kI, 0.2) / 50.0),
        "kD": around(values["kD"], floor=1e-5),
        "N": around(values["N"], floor=1.0),
        "speed_rpm": (design.speed.min_rpm, design.speed.max_rpm, 10.0),
        "lam": (0.0, 1.5, 0.05),
    }


def tuning_app(
    design: Design | str = "seed_table1",
    *,
    path: str = "tuned_design.toml",
    lam: float | None = None,
    speeds=None,
):
    """An ipywidgets app: sliders for kP, kI, kD, N, rotor speed and lambda; the sensitivity
    peak and zone per channel, the Campbell diagram and the maneuver A response with its
    limits, re-evaluated on each change; a button that writes the tuned design to TOML.

    Parameters
    ----------
    design : Design or str
        The starting design (or a preset name / path for :func:`amb_design.load_design`).
    path : str
        Default file name of the tuned design (editable in the app).
    lam : float, optional
        Starting value of the lambda slider (0 = feedback alone); default the design's
        ``feedforward.lambda``. The written design carries the slider's value.
    speeds : array_like, optional
        Speeds of the sweep (rad/s), default 50 over the design's range.

    Returns
    -------
    ipywidgets.VBox
        The app; its ``.update(values)`` re-evaluates without the sliders (as the sliders
        do) and ``.state`` holds the last ``{"design", "result"}``.

    Raises
    ------
    ImportError
        If ipywidgets is not installed (``pip install amb_design[notebook]``).
    """
    try:
        import ipywidgets as W
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "tuning_app needs ipywidgets (and IPython): pip install amb_design[notebook]"
        ) from exc
    import matplotlib.pyplot as plt

    from ._output import figure_bytes

    base = load_design(design) if isinstance(design, str | Path) else design
    if not isinstance(base, Design):
        raise InputError("design", f"expected a Design or preset name; got {type(design)}")
    vals = tuning_values(base)
    if lam is not None:
        vals["lam"] = float(lam)
    rng = _slider_ranges(vals, base)
    labels = {
        "kP": "kP",
        "kI": "kI (1/s)",
        "kD": "kD (s)",
        "N": "N (rad/s)",
        "speed_rpm": "speed (rpm)",
        "lam": "lambda",
    }
    style = {"description_width": "90px"}
    layout = W.Layout(width="420px")
    sliders = {}
    for k, (lo, hi, st) in rng.items():
        fmt = ".0f" if k in ("N", "speed_rpm") else ".4g"
        sliders[k] = W.FloatSlider(
            value=vals[k],
            min=lo,
            max=hi,
            step=st,
            description=labels[k],
            continuous_update=False,
            readout_format=fmt,
            style=style,
            layout=layout,
        )
    table = W.HTML()
    # the dashboard is a PNG in an Image widget, not a display() into an Output widget: a
    # headless runner (nbclient, nbconvert --execute) mimics a front end for Output widgets by
    # writing to the kernel's shell socket while it waits on that socket for the cell's reply,
    # and can miss the reply until its timeout (or forever without one)
    plot_out = W.Image(format="png")
    status = W.HTML()
    fname = W.Text(value=str(path), description="TOML file", style=style, layout=layout)
    button = W.Button(description="write tuned design", icon="save", button_style="primary")
    state: dict = {}

    def update(values=None):
        v = {k: s.value for k, s in sliders.items()} if values is None else dict(values)
        try:
            d, r = tuning_update(base, v, speeds=speeds)
        except Exception as exc:  # shown in the app, never swallowed silently
            status.value = f"<span style='color:#c62828'>{type(exc).__name__}: {exc}</span>"
            return None
        state["design"], state["result"] = d, r
        table.value = r._repr_html_()
        status.value = ""
        fig = r.plot()
        plot_out.value = figure_bytes(fig, "png", dpi=80)
        plt.close(fig)
        return r

    def on_change(_change):
        update()

    def on_write(_b):
        d = state.get("design")
        if d is None:
            status.value = "<span style='color:#c62828'>nothing evaluated yet</span>"
            return
        try:
            p = write_tuned_design(d, fname.value)
        except Exception as exc:
            status.value = f"<span style='color:#c62828'>{type(exc).__name__}: {exc}</span>"
            return
        status.value = (
            f"wrote <code>{p}</code>: check it with <code>python -m amb_design.gates --design "
            f"{p}</code> and <code>python -m amb_design.report --design {p}</code>"
        )

    for s in sliders.values():
        s.observe(on_change, names="value")
    button.on_click(on_write)
    controls = W.VBox([*sliders.values(), W.HBox([fname, button]), status])
    app = W.VBox([W.HBox([controls, table]), plot_out])
    app.update = update
    app.state = state
    app.sliders = sliders
    app.write = on_write
    update()
    return app
