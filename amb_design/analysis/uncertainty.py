"""Worst case over an uncertain-parameter box: sensitivity, margins, multiloop, stability.

For parameters ``p`` in the box ``design.uncertainty`` (names in
:data:`amb_design.design.UNCERTAIN_PARAMETERS`, applied by ``design.with_params``) the search
looks for the worst of each number the gates check. It is a SEARCH: every value it reports is
attained at a named parameter vector and speed (computed there by the exact per-speed methods
of :func:`~amb_design.analysis.loopmetrics.loop_metrics`), so it is a lower bound on the worst
peak and an upper bound on the smallest margin over the box: a limit it violates is violated
for certain, a limit it meets is not proved over the box. No monotonicity or mu argument is
used (none holds for this parameter set in general: the delay, the amplifier lag and the
stiffnesses act on the loop in opposite directions at different frequencies).

The search, in order:

1. the nominal point and every vertex of the box (``2^m`` for ``m`` parameters, at most
   ``max_vertices``; beyond, a seeded sample of them);
2. a local ascent (L-BFGS-B on normalized coordinates, finite differences, ``maxiter``
   iterations) from the ``n_ascent`` worst vertices, on the largest |S|;
3. ``n_check`` seeded random points (``np.random.default_rng(seed)``).

The points are ranked on the search speeds (``speeds``) by the grid peaks of |S| and of the
disk margin (a search grid refined by two zooms: a ranking, never a verdict). Then exactly:
the worst |S| point over the search speeds with its worst speed refined
(:func:`~amb_design.analysis.worst_over_speed`); every margin at the ``n_exact`` points of
largest |S| and smallest disk margin; the multiloop disk margin (exact bounds,
:func:`~amb_design.analysis.multiloop_at`) at the point and speed of the smallest disk margin.
Stability: the speed certificate (:func:`~amb_design.analysis.speed_stability`, over the whole
continuous speed range) at the nominal point, every vertex and every random point; an
unstable point found is a counterexample.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .._repr import short_repr
from ..design import RPM, UNCERTAIN_PARAMETERS, Design
from ..errors import DesignError, InputError
from ..model import argworst, check_speeds, closed_loop_family, ranked, speed_grid
from ..model.blas import blas1
from ..model.speedcheck import speed_checked
from .extremes import QUANTITIES, worst_over_speed
from .loopmetrics import loop_metrics
from .modes import _axes
from .zones import iso_zone

__all__ = ["BoxWorst", "WorstCaseResult", "evaluate_point", "format_params", "worst_case"]

UNSTABLE_SCORE = 1e6
#: Vertices evaluated at most (a seeded sample beyond).
MAX_VERTICES = 256


@blas1
def evaluate_point(design: Design, params: Mapping[str, float], speeds) -> dict:
    """Peak sensitivity and stability of ``design.with_params(params)`` at ``speeds`` (rad/s),
    exact over frequency.

    Returns
    -------
    dict
        {peak, channel, speed, omega, stable, growth}: peak |S| (inf if unstable), its channel
        index, speed (rad/s) and frequency (rad/s); stability at ``speeds``; largest real
        part of the closed-loop eigenvalues (1/s).
    """
    d = design.with_params(params)
    speeds = np.asarray(speeds, float)
    lm = loop_metrics(closed_loop_family(d), speeds, "sensor", margins=False, disk=False)
    return _summary(lm, speeds)


def _summary(lm, speeds) -> dict:
    growth = float(lm.growth.max())
    if growth > 0:
        return {
            "peak": np.inf,
            "channel": -1,
            "speed": float(speeds[argworst(lm.growth)]),
            "omega": np.nan,
            "stable": False,
            "growth": growth,
            "disk": 0.0,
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
        "disk": float(np.min(lm.disk_margin)),
    }


@short_repr
@dataclass(frozen=True)
class BoxWorst:
    """The worst found of one number over the box (see :func:`worst_case`).

    Attributes
    ----------
    quantity, label, unit : str
        The number (a key of :data:`amb_design.analysis.extremes.QUANTITIES`, or
        ``"multiloop_disk_margin"``), its label and unit.
    worst : str
        ``"max"`` (a peak) or ``"min"`` (a margin).
    value : float
        The worst found (exact at ``params`` and ``speed``).
    nominal : float
        The same number at the nominal parameters (over the same speeds).
    params : dict of str to float
        Where.
    speed : float
        rad/s.
    channel : str
    frequency : float
        rad/s (nan when not defined).
    n_points : int
        Parameter vectors it was computed at exactly.
    upper : float
        For the multiloop disk margin: the counterexample bound at that point (the margin is
        at most this); nan otherwise.
    """

    quantity: str
    label: str
    unit: str
    worst: str
    value: float
    nominal: float
    params: dict
    speed: float
    channel: str
    frequency: float
    n_points: int
    upper: float = np.nan

    @property
    def where(self) -> str:
        """Parameter vector, speed and channel."""
        p = format_params(self.params)
        s = f"{p}; {self.speed / RPM:.6g} rpm"
        if self.channel:
            s += f", channel {self.channel}"
        if np.isfinite(self.frequency):
            s += f", {self.frequency / (2 * np.pi):.4g} Hz"
        return s


@short_repr
@dataclass(frozen=True)
class WorstCaseResult:
    """Worst case over a parameter box (see :func:`worst_case`).

    Attributes
    ----------
    box : dict of str to (low, high)
    nominal_peak : float
        Exact peak |S| at the nominal parameters (over ``analysis_speeds``, refined).
    worst_params : dict of str to float
        Parameter values of the worst |S| found.
    worst_peak : float
        Exact peak |S| there (inf if that point is unstable), worst over the analysis speeds
        with the worst speed refined.
    worst_channel : str
    worst_speed, worst_omega : float
        rad/s.
    n_starts, n_evaluations : int
        Ascent starts; parameter vectors evaluated in all.
    n_check : int
        Size of the random sample.
    check_worst_peak : float
        Largest grid peak in the random sample (a ranking value).
    check_worst_params : dict
    check_peaks : ndarray (n_check,)
        Grid peaks of the random sample (a ranking value; inf where unstable).
    stable_fraction : float
        Fraction of the evaluated points stable at the search speeds.
    all_stable : bool
        Every evaluated point stable (certificate where it ran, search speeds elsewhere).
    max_growth : float
        Largest eigenvalue real part met (1/s).
    limits : tuple
        ISO zone limits.
    seed : int
    speeds : ndarray
        Search speeds (rad/s).
    items : dict of str to BoxWorst
        The worst found of |S| (``"peak"``), every margin and the multiloop disk margin.
    unstable_params : dict or None
        A parameter vector found unstable (a counterexample), the worst growth.
    unstable_speed, unstable_growth : float
        Where and how fast (rad/s, 1/s); nan when none.
    unstable_proved : bool
        The counterexample comes from the speed certificate (exact over speed).
    n_vertices, n_certified : int
        Vertices evaluated; points whose stability was certified over the continuous range.
    method : str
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
    speeds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    items: dict = field(default_factory=dict)
    unstable_params: dict | None = None
    unstable_speed: float = np.nan
    unstable_growth: float = np.nan
    unstable_proved: bool = False
    n_vertices: int = 0
    n_certified: int = 0
    method: str = ""

    @property
    def zone(self) -> str:
        """ISO zone of the worst peak found."""
        return iso_zone(self.worst_peak, self.limits)

    @property
    def search_beats_sample(self) -> bool:
        """True if the reported worst is at least the largest grid peak of the sample."""
        return bool(self.worst_peak >= self.check_worst_peak * (1 - 1e-9))

    @property
    def bound(self) -> str:
        """What the numbers are."""
        return (
            "searched: each value is exact at its parameter vector and speed, so it is a "
            "lower bound on the worst peak (an upper bound on the smallest margin) over the "
            "box; a limit it violates is violated for certain, one it meets is not proved"
        )

    def to_dict(self) -> dict:
        """Plain dict: {box, nominal_peak, worst_found: {params, peak, peak_db, zone, channel,
        speed_rpm, freq_hz}, checked_on, check_worst_peak, check_worst_params,
        search_beats_sample, stability: {all_stable, stable_fraction, max_growth,
        unstable_params, unstable_speed_rpm, proved}, items: {quantity: {value, nominal,
        params, speed_rpm, channel}}, n_starts, n_evaluations, n_vertices, n_certified, seed,
        method, bound, statement}. Infinite values are None."""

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
                "unstable_params": self.unstable_params,
                "unstable_speed_rpm": f(self.unstable_speed / RPM),
                "proved": bool(self.unstable_proved),
            },
            "items": {
                k: {
                    "value": f(v.value),
                    "nominal": f(v.nominal),
                    "params": {a: float(b) for a, b in v.params.items()},
                    "speed_rpm": float(v.speed / RPM),
                    "channel": v.channel,
                }
                for k, v in self.items.items()
            },
            "n_starts": int(self.n_starts),
            "n_evaluations": int(self.n_evaluations),
            "n_vertices": int(self.n_vertices),
            "n_certified": int(self.n_certified),
            "seed": int(self.seed),
            "method": self.method,
            "bound": self.bound,
            "statement": self.statement,
        }

    @property
    def statement(self) -> str:
        """One sentence for a report (parameters formatted by :func:`format_params`)."""
        if not np.isfinite(self.worst_peak) or self.unstable_params is not None:
            p = self.unstable_params or self.worst_params
            return (
                f"unstable inside the box (at {format_params(p)}); "
                f"{self.stable_fraction:.1%} of {self.n_evaluations} evaluated points stable"
            )
        zone = iso_zone(self.worst_peak, self.limits)
        return (
            f"worst found |S| = {self.worst_peak:.3f} (zone {zone}) at "
            f"{format_params(self.worst_params)}, {self.worst_speed / RPM:.0f} rpm; searched "
            f"{self.n_evaluations} points ({self.n_vertices} vertices, checked on "
            f"{self.n_check} random points); all stable: {'yes' if self.all_stable else 'no'}"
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
        fin = [x for x in (self.nominal_peak, self.worst_peak) if np.isfinite(x)]
        if np.isfinite(self.nominal_peak):
            ax.axvline(self.nominal_peak, color="C0", lw=1.6, label="nominal", zorder=3)
        if np.isfinite(self.worst_peak):
            ax.axvline(self.worst_peak, color="C3", lw=1.6, label="worst found (search)", zorder=3)
        lo = min([*fin, *p.tolist()], default=self.limits[0])
        ax.set_xlim(max(0.0, 0.9 * lo), None)
        shade_zones(ax, self.limits, orientation="vertical", top=self.limits[-1] * 1.08)
        ax.set_xlabel("peak |S| over channels, speeds and frequencies (-)")
        ax.set_ylabel("number of points (-)")
        from matplotlib.ticker import MaxNLocator

        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts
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


_fmt_params = format_params


def _check_box(design: Design, box) -> dict:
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
    return box


@speed_checked()
@blas1
def worst_case(
    design: Design,
    box: Mapping[str, tuple[float, float]] | None = None,
    *,
    speeds=None,
    analysis_speeds=None,
    n_check: int = 16,
    seed: int = 0,
    max_vertices: int = MAX_VERTICES,
    n_ascent: int = 2,
    maxiter: int = 3,
    n_exact: int = 2,
    margins: bool = True,
    multiloop: bool = True,
    n_certify: int = 6,
    nominal=None,
) -> WorstCaseResult:
    """Worst |S|, margins, multiloop disk margin and stability over a parameter box (a search;
    see the module).

    Parameters
    ----------
    design : Design
    box : mapping, optional
        ``{name: (low, high)}``, names in ``UNCERTAIN_PARAMETERS`` (factors; ``delay`` in s);
        default ``design.uncertainty``.
    speeds : array_like, optional
        Search speeds (rad/s); default 5 over ``design.speed``.
    analysis_speeds : array_like, optional
        Speeds (rad/s) of the exact evaluation of the nominal point when ``nominal`` is not
        given; default ``speeds``. (The worst point is evaluated exactly on ``speeds``, its
        worst speed then refined between their neighbours.)
    n_check : int
        Random points.
    seed : int
        Seed of ``np.random.default_rng``.
    max_vertices : int
        Most vertices evaluated (a seeded sample beyond).
    n_ascent : int
        Local ascents, from the worst vertices.
    maxiter : int
        L-BFGS-B iterations per ascent.
    n_exact : int
        Points of largest |S| and of smallest disk margin whose margins are computed exactly.
    margins, multiloop : bool
        Also the margins over the box / the multiloop disk margin.
    n_certify : int
        Points whose stability is certified over the whole continuous speed range
        (:func:`~amb_design.analysis.speed_stability`): the ones closest to instability at the
        search speeds (largest growth rate), besides the nominal point and the worst |S| one.
    nominal : OverSpeed, optional
        The nominal point's worst numbers over ``analysis_speeds``, if already computed
        (:func:`~amb_design.analysis.worst_over_speed`; saves computing them again).

    Returns
    -------
    WorstCaseResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import worst_case
    >>> r = worst_case(amb.load_design(), {"Ki": (0.9, 1.1)}, speeds=[0.0, 314.16],
    ...                n_check=3, maxiter=2, margins=False, multiloop=False)
    >>> r.n_check, r.all_stable, bool(r.worst_peak >= r.nominal_peak)
    (3, True, True)
    """
    from .robustness import multiloop_at
    from .stability import speed_stability

    box = _check_box(design, box)
    if not (isinstance(n_check, int) and n_check >= 0):
        raise InputError("n_check", f"expected an integer >= 0; got {n_check!r}")
    speeds = speed_grid(design, 5) if speeds is None else check_speeds(speeds)
    aspeeds = (
        speeds if analysis_speeds is None else check_speeds(analysis_speeds, "analysis_speeds")
    )
    names = list(box)
    lo = np.array([float(box[k][0]) for k in names])
    hi = np.array([float(box[k][1]) for k in names])
    span = np.where(hi > lo, hi - lo, 1.0)
    nominal_p = np.clip(np.array([0.0 if k == "delay" else 1.0 for k in names]), lo, hi)
    rng = np.random.default_rng(seed)
    cache: dict = {}
    order: list = []
    certs: dict = {}

    def key(p):
        return tuple(np.round(np.asarray(p, float), 14))

    def ev(p):
        k = key(p)
        if k not in cache:
            d = design.with_params(dict(zip(names, p, strict=True)))
            fam = closed_loop_family(d)
            lm = loop_metrics(fam, speeds, "sensor", margins=False, exact=False)
            cache[k] = (np.array(p, float), d, fam, lm, _summary(lm, speeds))
            order.append(k)
        return cache[k]

    def certify_at(p):
        k = key(p)
        if k not in certs:
            _, d, fam, _, _ = ev(p)
            certs[k] = speed_stability(d, family=fam)
        return certs[k]

    def score(r):
        return r["peak"] if r["stable"] else UNSTABLE_SCORE * (1 + r["growth"])

    # 1. nominal and vertices
    ev(nominal_p)
    corners = list(itertools.product(*[(a, b) for a, b in zip(lo, hi, strict=True)]))
    if len(corners) > max_vertices:
        idx = np.sort(rng.choice(len(corners), max_vertices, replace=False))
        corners = [corners[i] for i in idx]
    verts = [np.array(v) for v in corners]
    for v in verts:
        ev(v)
    # 2. local ascent from the worst vertices
    vs = np.array([score(ev(v)[4]) for v in verts]) if verts else np.zeros(0)
    starts = [verts[i] for i in np.argsort(-vs, kind="stable")[:n_ascent]]
    for p0 in starts:
        if not score(ev(p0)[4]) < UNSTABLE_SCORE:
            continue
        minimize(
            lambda u: -score(ev(lo + np.clip(u, 0, 1) * span)[4]),
            (p0 - lo) / span,
            method="L-BFGS-B",
            bounds=[(0.0, 1.0)] * len(names),
            options={"maxiter": maxiter, "eps": 1e-3},
        )
    # 3. random points
    U = rng.random((n_check, len(names)))
    check = []
    for u in U:
        check.append(ev(lo + u * span)[4])
    cpk = np.array([c["peak"] for c in check])
    recs = [cache[k] for k in order]
    summ = [r[4] for r in recs]
    # the certificate: nominal, worst |S|, and the points closest to instability
    best = recs[argworst([score(r[4]) for r in recs])]  # the tie rule: first in order
    closest = [recs[i] for i in ranked([r[4]["growth"] for r in recs])]  # tie rule
    for r in [cache[key(nominal_p)], best, *closest]:
        if len(certs) >= n_certify + 2:
            break
        certify_at(r[0])
    # stability: the certificate where it ran, the search speeds elsewhere
    unstable = None
    growth = max(s["growth"] for s in summ)
    bad_c = [(k, c) for k, c in certs.items() if not c.stable]
    if bad_c:  # the fastest growth, under the tie rule (first certified of equals)
        k, c = bad_c[argworst([c.max_growth for _, c in bad_c])]
        unstable = (cache[k][0], c.worst_speed, c.max_growth, c.proved)
    if unstable is None:
        bad = [(r[0], s) for r, s in zip(recs, summ, strict=True) if not s["stable"]]
        if bad:
            p, s = bad[argworst([s["growth"] for _, s in bad])]
            unstable = (p, s["speed"], s["growth"], False)
    stable_pts = [
        (certs[k].stable if k in certs else s["stable"]) for k, s in zip(order, summ, strict=True)
    ]
    all_stable = bool(all(stable_pts))

    def params(p):
        return dict(zip(names, [float(x) for x in p], strict=True))

    # exact: the worst |S| point over the analysis speeds, worst speed refined
    nom = cache[key(nominal_p)]
    items: dict = {}

    def exact_peak(rec, sp):
        lm = loop_metrics(rec[2], sp, "sensor", margins=False, disk=False)
        return worst_over_speed(rec[2], lm, ["peak"])["peak"]

    wpk = exact_peak(best, speeds)
    npk = nominal["peak"] if nominal is not None and "peak" in nominal else exact_peak(nom, aspeeds)
    items["peak"] = BoxWorst(
        "peak", "peak |S|", "", "max", wpk.value, npk.value, params(best[0]), wpk.speed,
        wpk.channel, wpk.frequency, 1,
    )  # fmt: skip
    if margins:
        # every margin exactly at the points of largest |S| and smallest disk margin
        by_peak = sorted(recs, key=lambda r: -score(r[4]))[:n_exact]
        by_disk = sorted(recs, key=lambda r: r[4]["disk"])[:n_exact]
        cand = {key(r[0]): r for r in [*by_peak, *by_disk]}
        if nominal is None:
            cand[key(nominal_p)] = nom
        exact = {}
        qs = [q for q in QUANTITIES if q != "peak"]
        for k, r in cand.items():  # on the search speeds (they hold the nominal worst speeds)
            lm = loop_metrics(r[2], speeds, "sensor", 0.0)
            exact[k] = (r, lm, worst_over_speed(r[2], lm, qs, refine=False))
        for q in QUANTITIES:
            if q == "peak":
                continue
            label, worst, unit, _ = QUANTITIES[q]
            ws = [(v[0], v[2][q]) for v in exact.values() if q in v[2]]
            if not ws:
                continue
            vals = [abs(w.value) if q == "phase_margin_deg" else w.value for _, w in ws]
            r, w = ws[argworst(vals, largest=False)]
            if nominal is not None and q in nominal:
                nv = nominal[q].value
            else:
                nv = exact[key(nominal_p)][2][q].value if key(nominal_p) in exact else np.nan
            items[q] = BoxWorst(
                q, label, unit, worst, w.value, nv, params(r[0]), w.speed, w.channel,
                w.frequency, len(exact),
            )  # fmt: skip
        if multiloop:
            # at the point and speed of the smallest disk margin (the nominal's own multiloop
            # margin is the nominal gate's)
            r, lm, ow = min(exact.values(), key=lambda v: v[2]["disk_margin"].value)
            dm = ow["disk_margin"]
            if not dm.unstable and bool(np.all(lm.stable)):
                ml = multiloop_at(r[2], dm.speed, "sensor", 0.0)
                nv = ml.alpha_lower if key(r[0]) == key(nominal_p) else np.nan
                items["multiloop_disk_margin"] = BoxWorst(
                    "multiloop_disk_margin", "multiloop disk margin", "", "min",
                    ml.alpha_lower, nv, params(r[0]), ml.speed, "", ml.frequency_upper, 1,
                    upper=ml.alpha_upper,
                )  # fmt: skip
    if n_check:
        ci = argworst(cpk)
        cw, cwp = float(cpk[ci]), params(lo + U[ci] * span)
    else:
        cw, cwp = -np.inf, {}
    return WorstCaseResult(
        box={k: (float(a), float(b)) for k, a, b in zip(names, lo, hi, strict=True)},
        nominal_peak=float(npk.value),
        worst_params=params(best[0]),
        worst_peak=float(wpk.value),
        worst_channel=wpk.channel if np.isfinite(wpk.value) else "",
        worst_speed=float(wpk.speed),
        worst_omega=float(wpk.frequency),
        n_starts=len(starts),
        n_evaluations=len(recs),
        n_check=n_check,
        check_worst_peak=cw,
        check_worst_params=cwp,
        check_peaks=cpk,
        stable_fraction=float(np.mean(stable_pts)),
        all_stable=all_stable,
        max_growth=float(max([growth, *(c.max_growth for c in certs.values())])),
        limits=tuple(design.limits.sensitivity_zones),
        seed=int(seed),
        speeds=np.asarray(speeds, float),
        items=items,
        unstable_params=None if unstable is None else params(unstable[0]),
        unstable_speed=np.nan if unstable is None else float(unstable[1]),
        unstable_growth=np.nan if unstable is None else float(unstable[2]),
        unstable_proved=bool(unstable is not None and unstable[3]),
        n_vertices=len(verts),
        n_certified=len(certs),
        method=(
            f"search: nominal, {len(verts)} vertices, {len(starts)} local ascents "
            f"(L-BFGS-B, {maxiter} iterations), {n_check} seeded random points (seed {seed}); "
            f"ranked on {len(speeds)} speeds by the grid peaks; exact at the reported points; "
            f"stability certified over the continuous speed range at {len(certs)} points (the "
            "nominal, the worst |S| and those closest to instability), checked at the search "
            "speeds at the others"
        ),
    )
