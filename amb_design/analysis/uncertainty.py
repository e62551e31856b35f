"""Worst case over an uncertain-parameter box: sensitivity peak and stability.

The objective is the largest ISO 14839-3 sensitivity peak over channels, speeds and
frequencies, ``J(p) = max_{c, Omega, w} |S_c(j w; p)|`` (the peaks of
:func:`~amb_design.analysis.loopmetrics.loop_metrics`, as every view of the package has them), for
parameters ``p`` in the box ``design.uncertainty`` (names in
:data:`amb_design.design.UNCERTAIN_PARAMETERS`, applied by ``design.with_params``). An unstable
point scores ``1e6 * (1 + growth rate)``, so the search is driven towards instability when it
exists and the result says so.

Search: bounded local maximization (L-BFGS-B on normalized coordinates, finite-difference
gradients) started from the nominal point and from every vertex of the box (up to
``max_vertices``; beyond that the vertices are evaluated and the best ``max_vertices`` start).
Check: ``n_check`` points drawn uniformly in the box with ``np.random.default_rng(seed)``; the
report states the worst found, the worst of the sample, and whether every sampled point and
every search point was stable.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .._repr import short_repr
from ..design import CHANNELS, RPM, UNCERTAIN_PARAMETERS, Design
from ..errors import DesignError, InputError
from ..model import argworst, check_speeds, closed_loop_family, speed_grid
from ..model.blas import blas1
from ..model.speedcheck import speed_checked
from .loopmetrics import loop_metrics
from .modes import _axes
from .zones import iso_zone

__all__ = ["WorstCaseResult", "evaluate_point", "format_params", "worst_case"]

UNSTABLE_SCORE = 1e6


@blas1
def evaluate_point(design: Design, params: Mapping[str, float], speeds) -> dict:
    """Peak sensitivity and stability of ``design.with_params(params)`` at ``speeds`` (rad/s).

    Returns
    -------
    dict
        {peak, channel, speed, omega, stable, growth}: peak |S| (inf if unstable), its channel
        index, speed (rad/s) and frequency (rad/s); stability over ``speeds``; largest real
        part of the closed-loop eigenvalues (1/s).
    """
    d = design.with_params(params)
    speeds = np.asarray(speeds, float)
    lm = loop_metrics(closed_loop_family(d), speeds, "sensor", margins=False, disk=False)
    growth = float(lm.growth.max())
    if growth > 0:
        return {
            "peak": np.inf,
            "channel": -1,
            "speed": float(speeds[argworst(lm.growth)]),
            "omega": np.nan,
            "stable": False,
            "growth": growth,
        }
    # the tie rule (amb_design.model.ties): first speed, then first channel among equal peaks
    k, j = np.unravel_index(argworst(lm.peak), lm.peak.shape)
    return {
        "peak": float(lm.peak[k, j]),
        "channel": int(j),
        "speed": float(speeds[k]),
        "omega": float(lm.peak_omega[k, j]),
        "stable": True,
        "growth": growth,
    }


@short_repr
@dataclass(frozen=True)
class WorstCaseResult:
    """Worst case of the sensitivity peak over a parameter box (see :func:`worst_case`).

    Attributes
    ----------
    box : dict of str to (low, high)
    nominal_peak : float
    worst_params : dict of str to float
        Parameter values of the worst found point.
    worst_peak : float
        Peak |S| there (inf if that point is unstable).
    worst_channel : str
    worst_speed, worst_omega : float
        rad/s.
    n_starts, n_evaluations : int
        Search size.
    n_check : int
        Size of the random check sample.
    check_worst_peak : float
        Worst peak in the check sample.
    check_worst_params : dict
    check_peaks : ndarray (n_check,)
    stable_fraction : float
        Fraction of the check sample (and search points) that is stable at every speed.
    all_stable : bool
        Every evaluated point (search and sample) stable.
    max_growth : float
        Largest eigenvalue real part met (1/s).
    limits : tuple
        ISO zone limits.
    seed : int
    """

    box: dict
    nominal_peak: float
    worst_params: dict
    worst_peak: float
    worst_channel: str
    worst_speed: float
    worst_omega: float
    n_starts: int
    n_evaluations: int
    n_check: int
    check_worst_peak: float
    check_worst_params: dict
    check_peaks: np.ndarray
    stable_fraction: float
    all_stable: bool
    max_growth: float
    limits: tuple
    seed: int

    @property
    def zone(self) -> str:
        """ISO zone of the worst peak found."""
        return iso_zone(max(self.worst_peak, self.check_worst_peak), self.limits)

    @property
    def search_beats_sample(self) -> bool:
        """True if the search found a peak at least as large as every sampled point."""
        return bool(self.worst_peak >= self.check_worst_peak * (1 - 1e-9))

    def to_dict(self) -> dict:
        """Plain dict: {box, nominal_peak, worst_found: {params, peak, peak_db, zone, channel,
        speed_rpm, freq_hz}, checked_on, check_worst_peak, check_worst_params,
        search_beats_sample, stability: {all_stable, stable_fraction, max_growth}, n_starts,
        n_evaluations, seed, statement}. Infinite peaks are None."""

        def f(x):
            return float(x) if np.isfinite(x) else None

        wp = self.worst_peak
        return {
            "box": {k: [float(a), float(b)] for k, (a, b) in self.box.items()},
            "nominal_peak": f(self.nominal_peak),
            "worst_found": {
                "params": {k: float(v) for k, v in self.worst_params.items()},
                "peak": f(wp),
                "peak_db": f(20 * np.log10(wp)) if np.isfinite(wp) else None,
                "zone": iso_zone(wp, self.limits),
                "channel": self.worst_channel,
                "speed_rpm": float(self.worst_speed / RPM),
                "freq_hz": f(self.worst_omega / (2 * np.pi)),
            },
            "checked_on": int(self.n_check),
            "check_worst_peak": f(self.check_worst_peak),
            "check_worst_params": {k: float(v) for k, v in self.check_worst_params.items()},
            "search_beats_sample": self.search_beats_sample,
            "stability": {
                "all_stable": bool(self.all_stable),
                "stable_fraction": float(self.stable_fraction),
                "max_growth": float(self.max_growth),
            },
            "n_starts": int(self.n_starts),
            "n_evaluations": int(self.n_evaluations),
            "seed": int(self.seed),
            "statement": self.statement,
        }

    @property
    def statement(self) -> str:
        """One sentence for a report (parameters formatted by :func:`format_params`)."""
        if not np.isfinite(self.worst_peak):
            return (
                f"unstable inside the box (worst found at {format_params(self.worst_params)}); "
                f"{self.stable_fraction:.1%} of {self.n_check} sampled points stable"
            )
        zone = iso_zone(self.worst_peak, self.limits)
        return (
            f"worst found |S| = {self.worst_peak:.3f} (zone {zone}) at "
            f"{format_params(self.worst_params)}; checked on {self.n_check} random points "
            f"(worst {self.check_worst_peak:.3f}); all stable: {'yes' if self.all_stable else 'no'}"
        )

    def _repr_html_(self) -> str:
        return f"<b>Worst case</b> {self.statement}"

    def plot(self, ax=None):
        """Histogram of the sampled peaks with the nominal and worst-found peaks marked, the ISO
        zones shaded and labelled."""
        from .._plot import fix_margins, legend_right, shade_zones

        fig, ax, own = _axes(ax, (8.0, 4.2))
        p = self.check_peaks[np.isfinite(self.check_peaks)]
        if p.size:
            cnt, *_ = ax.hist(p, bins=30, color="0.45", zorder=2, label=f"{p.size} random points")
            ax.set_ylim(0, 1.2 * max(float(cnt.max()), 1.0))  # room for the zone labels
        ax.axvline(self.nominal_peak, color="C0", lw=1.6, label="nominal", zorder=3)
        if np.isfinite(self.worst_peak):
            ax.axvline(self.worst_peak, color="C3", lw=1.6, label="worst found (search)", zorder=3)
        lo = min([self.nominal_peak, *(p.tolist() or [self.nominal_peak])])
        ax.set_xlim(max(0.0, 0.9 * lo), None)
        shade_zones(ax, self.limits, orientation="vertical", top=self.limits[-1] * 1.08)
        ax.set_xlabel("peak |S| over channels, speeds and frequencies (-)")
        ax.set_ylabel("number of points")
        ax.set_title(
            f"Sensitivity peaks over the uncertainty box ({self.n_check} random points)",
            fontsize=10,
        )
        ax.grid(True, axis="y", alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.0)
        return fig


def format_params(params: Mapping[str, float]) -> str:
    """Parameters of a box point in words: factors as ``Ki x0.9``, the delay in us.

    Examples
    --------
    >>> format_params({"Ki": 0.9, "delay": 5e-05})
    'Ki x0.9, delay 50 us'
    """
    parts = []
    for k, v in params.items():
        parts.append(f"delay {v * 1e6:.4g} us" if k == "delay" else f"{k} x{v:.4g}")
    return ", ".join(parts)


@speed_checked()
@blas1
def worst_case(
    design: Design,
    box: Mapping[str, tuple[float, float]] | None = None,
    *,
    speeds=None,
    n_check: int = 200,
    seed: int = 0,
    max_vertices: int = 16,
    maxiter: int = 20,
) -> WorstCaseResult:
    """Worst sensitivity peak and stability over a parameter box.

    Parameters
    ----------
    design : Design
    box : mapping, optional
        ``{name: (low, high)}``, names in ``UNCERTAIN_PARAMETERS`` (factors; ``delay`` in s);
        default ``design.uncertainty``.
    speeds : array_like, optional
        Speeds (rad/s); default 9 over ``design.speed``. The frequencies are the design's
        search grid (:func:`amb_design.model.search_grid`), as in every other view.
    n_check : int
        Random check points.
    seed : int
        Seed of ``np.random.default_rng``.
    max_vertices : int
        Most local searches started from vertices (all vertices are evaluated).
    maxiter : int
        L-BFGS-B iterations per start.

    Returns
    -------
    WorstCaseResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import worst_case
    >>> r = worst_case(amb.load_design(), {"Ki": (0.9, 1.1)}, speeds=[0.0, 314.16],
    ...                n_check=5, maxiter=3)
    >>> r.n_check, r.all_stable, bool(r.worst_peak >= r.nominal_peak)
    (5, True, True)
    """
    box = dict(design.uncertainty if box is None else box)
    if not box:
        raise InputError("box", "empty parameter box; give box= or set [uncertainty] in the design")
    for k, v in box.items():
        if k not in UNCERTAIN_PARAMETERS:
            raise DesignError(
                f"uncertainty.{k}",
                f"unknown parameter {k!r}; expected one of {sorted(UNCERTAIN_PARAMETERS)}",
            )
        if not (isinstance(v, tuple | list) and len(v) == 2 and v[0] <= v[1]):
            raise InputError(f"box.{k}", f"expected (low, high) with low <= high; got {v!r}")
    if not (isinstance(n_check, int) and n_check >= 0):
        raise InputError("n_check", f"expected an integer >= 0; got {n_check!r}")
    speeds = speed_grid(design, 9) if speeds is None else check_speeds(speeds)
    names = list(box)
    lo = np.array([float(box[k][0]) for k in names])
    hi = np.array([float(box[k][1]) for k in names])
    span = np.where(hi > lo, hi - lo, 1.0)
    nominal = np.array([0.0 if k == "delay" else 1.0 for k in names])
    nominal = np.clip(nominal, lo, hi)
    cache: dict = {}
    records: list = []

    def ev(p):
        key = tuple(np.round(p, 14))
        if key not in cache:
            r = evaluate_point(design, dict(zip(names, p, strict=True)), speeds)
            cache[key] = r
            records.append((np.array(p), r))
        return cache[key]

    def score(r):
        return r["peak"] if r["stable"] else UNSTABLE_SCORE * (1 + r["growth"])

    def obj(u):
        return -score(ev(lo + np.clip(u, 0, 1) * span))

    nom = ev(nominal)
    verts = [np.array(v) for v in itertools.product(*[(a, b) for a, b in zip(lo, hi, strict=True)])]
    vscores = [score(ev(v)) for v in verts]
    order = np.argsort(vscores)[::-1][:max_vertices]
    starts = [nominal] + [verts[i] for i in order]
    for p0 in starts:
        u0 = (p0 - lo) / span
        if not (np.isfinite(score(ev(p0))) and score(ev(p0)) < UNSTABLE_SCORE):
            continue
        minimize(
            obj,
            u0,
            method="L-BFGS-B",
            bounds=[(0.0, 1.0)] * len(names),
            options={"maxiter": maxiter, "eps": 1e-4},
        )
    n_search = len(records)
    # random check
    rng = np.random.default_rng(seed)
    U = rng.random((n_check, len(names)))
    check = [
        evaluate_point(design, dict(zip(names, lo + u * span, strict=True)), speeds) for u in U
    ]
    cpk = np.array([c["peak"] for c in check])
    cstable = np.array([c["stable"] for c in check], bool)
    # worst found over the search
    best_p, best_r = records[argworst([score(r) for _, r in records])]
    if n_check:
        ci = argworst(cpk)
        cw, cwp = float(cpk[ci]), dict(zip(names, (lo + U[ci] * span).tolist(), strict=True))
    else:
        cw, cwp = -np.inf, {}
    s_stable = [r["stable"] for _, r in records]
    allst = bool(all(s_stable) and cstable.all())
    growth = max([r["growth"] for _, r in records] + [c["growth"] for c in check])
    return WorstCaseResult(
        box={k: (float(a), float(b)) for k, a, b in zip(names, lo, hi, strict=True)},
        nominal_peak=float(nom["peak"]),
        worst_params=dict(zip(names, best_p.tolist(), strict=True)),
        worst_peak=float(best_r["peak"]),
        worst_channel=CHANNELS[best_r["channel"]] if best_r["channel"] >= 0 else "",
        worst_speed=float(best_r["speed"]),
        worst_omega=float(best_r["omega"]),
        n_starts=len(starts),
        n_evaluations=n_search,
        n_check=n_check,
        check_worst_peak=cw,
        check_worst_params=cwp,
        check_peaks=cpk,
        stable_fraction=float((cstable.sum() + sum(s_stable)) / max(n_check + n_search, 1)),
        all_stable=allst,
        max_growth=float(growth),
        limits=tuple(design.limits.sensitivity_zones),
        seed=int(seed),
    )
