"""Stability over a speed range: the exact certificate of a continuous loop (affine in speed)
and the labelled search of a sampled one."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..._repr import short_repr
from ...errors import InputError, SolverFailure
from ..blas import blas1
from ._checks import _range, _square
from .pencils import (
    _EPS,
    _MERGE_TOL,
    _affine_roots,
    _axis_check,
    _balance,
    _count_unstable,
    _deflate_structural_zeros,
    _fill_undecided,
    _low_rank,
    _real_candidates,
)

__all__ = [
    "SampledSpeedSearch",
    "SpeedCertificate",
    "banded_speed_certificate",
    "sampled_speed_search",
    "speed_certificate",
]

# ============================================================================================
# 1. stability over a continuous speed range
# ============================================================================================


@short_repr
@dataclass(frozen=True)
class SpeedCertificate:
    """Stability of ``A(W) = A0 + W A1`` over every speed of ``[w_lo, w_hi]`` (see
    :func:`speed_certificate`).

    Attributes
    ----------
    w_lo, w_hi : float
        The speed range (rad/s).
    stable : bool
        True when no eigenvalue (other than the deflated structural zeros) has a real part
        >= 0 at any speed of the closed range: every interval count is 0 and no crossing
        lies in the range.
    first_unstable_speed : float or None
        Infimum of the speeds with an unstable eigenvalue (rad/s); ``w_lo`` when unstable
        from the start; None when there is none.
    crossing_speeds, crossing_frequencies : ndarray
        Speeds (rad/s) where an eigenvalue is on the imaginary axis, and its ``|Im|`` there
        (rad/s; 0 for a real eigenvalue through 0).
    crossing_changes : ndarray of int
        Change of the unstable count across each crossing, as the speed increases (0 for a
        touch).
    interval_edges : ndarray
        Edges of the intervals between consecutive candidates (rad/s), ``w_lo`` ... ``w_hi``.
    interval_unstable : ndarray of int
        Number of eigenvalues with positive real part inside each interval.
    n_candidates : int
        Real generalized eigenvalues of the two pencils in the range (true and spurious).
    n_deflated : int
        Eigenvalues that are 0 at every speed (free-base rigid-body modes, unobservable
        integrators), removed before solving and not counted as unstable.
    decision_margin : float
        Smallest ``|Re lambda|`` (1/s) among the eigenvalues at the points where the counts
        were taken: how clearly each count was decided.
    method, bound : str
        What was computed; ``bound`` is ``"exact"``.
    elapsed_s : float
    """

    w_lo: float
    w_hi: float
    stable: bool
    first_unstable_speed: float | None
    crossing_speeds: np.ndarray
    crossing_frequencies: np.ndarray
    crossing_changes: np.ndarray
    interval_edges: np.ndarray
    interval_unstable: np.ndarray
    n_candidates: int
    n_deflated: int
    decision_margin: float
    method: str
    bound: str
    elapsed_s: float

    @property
    def unstable_intervals(self) -> list[tuple[float, float, int]]:
        """(from, to, number of unstable eigenvalues) for each unstable stretch (rad/s);
        neighbouring intervals with the same count are one stretch."""
        e, u = self.interval_edges, self.interval_unstable
        out: list[tuple[float, float, int]] = []
        for i in range(u.size):
            if u[i] <= 0:
                continue
            if out and out[-1][1] == float(e[i]) and out[-1][2] == int(u[i]):
                out[-1] = (out[-1][0], float(e[i + 1]), int(u[i]))
            else:
                out.append((float(e[i]), float(e[i + 1]), int(u[i])))
        return out

    def plot(self, ax=None):
        """Unstable-eigenvalue count against speed (rpm), crossings marked. Returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        rpm = 60 / (2 * np.pi)
        e = self.interval_edges * rpm
        ax.stairs(self.interval_unstable, e, label="unstable eigenvalues")
        for w in self.crossing_speeds:
            ax.axvline(w * rpm, color="C3", lw=0.8, ls="--")
        ax.set_xlabel("speed (rpm)")
        ax.set_ylabel("unstable eigenvalues")
        ax.set_title("stable over the range" if self.stable else "UNSTABLE in the range")
        return ax


@blas1
def speed_certificate(
    A0,
    A1,
    w_lo: float,
    w_hi: float,
    *,
    zero_tol: float = 1e-13,
    method: str = "auto",
) -> SpeedCertificate:
    """Certify the stability of ``A(W) = A0 + W A1`` over the continuous range [w_lo, w_hi].

    1. Balance (diagonal power-of-two similarity) and deflate the eigenvalues that are 0 for
       every W: the common right and left null spaces of ``(A0, A1)``, to ``zero_tol``
       relative to ``||[A0; s A1]||``, ``s = max(|w_lo|, |w_hi|)``. These are the only modes
       set aside as rigid-body modes; any other growing mode is unstable.
    2. Candidates: the real generalized eigenvalues in the range of ``(A0, -A1)`` (size n: a
       real eigenvalue through 0) and of ``(2A0 (.) I, -2A1 (.) I)`` (size n(n-1)/2: two
       eigenvalues summing to 0, which a pair crossing at ``+-jw`` must do). With ``A1`` of
       rank r << n (gyroscopic terms) both are solved by shift-invert on the rank-r (resp.
       rank-rn) part: small dense eigenproblems; otherwise by QZ.
    3. One eigenvalue count inside each interval between consecutive candidates decides the
       interval: counts can only change at a candidate. A candidate is reported as a crossing
       when an eigenvalue is on the axis there (a Newton step on its real part moves the speed
       by <= 1e-6 relative) or the count changes across it; the others were spurious (a pair
       ``lambda, -lambda`` off the axis). Candidates closer than 1e-9 relative are merged: a
       window of instability narrower than that is below the resolution of double precision.

    Parameters
    ----------
    A0, A1 : (n, n) array_like
        ``A(W) = A0 + W A1``; A1 in (1/s) per (rad/s).
    w_lo, w_hi : float
        Speed range (rad/s), ``w_lo < w_hi``.
    zero_tol : float
        Relative singular-value level below which a common null direction is structural.
    method : {"auto", "lowrank", "qz"}
        How the pencils are solved ("auto": shift-invert when A1 has low rank, else QZ).

    Returns
    -------
    SpeedCertificate

    Raises
    ------
    InputError
        Bad shapes, non-finite entries, an empty range.
    SolverFailure
        A count that rounding cannot decide (an eigenvalue within rounding of the axis over a
        whole interval), or a pencil singular at every trial shift.

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import speed_certificate
    >>> A0 = np.array([[-1.0, 10.0], [-10.0, -1.0]])
    >>> A1 = np.eye(2) * 1e-3          # damping -1 + 1e-3 W: unstable above W = 1000 rad/s
    >>> c = speed_certificate(A0, A1, 0.0, 2000.0)
    >>> c.stable, round(c.first_unstable_speed, 9), round(float(c.crossing_frequencies[0]), 9)
    (False, 1000.0, 10.0)
    """
    t0 = time.perf_counter()
    A0 = _square(A0, "A0")
    A1 = _square(A1, "A1")
    if A0.shape != A1.shape:
        raise InputError("A1", f"expected the shape of A0 {A0.shape}; got {A1.shape}")
    lo, hi = _range(w_lo, w_hi)
    if method not in ("auto", "lowrank", "qz"):
        raise InputError("method", f"expected 'auto', 'lowrank' or 'qz'; got {method!r}")
    if not (np.isfinite(zero_tol) and 0 <= zero_tol < 1):
        raise InputError("zero_tol", f"expected 0 <= zero_tol < 1; got {zero_tol!r}")
    w_ref = max(abs(lo), abs(hi))
    width = hi - lo
    B0, B1 = _balance(A0, A1, 0.5 * (lo + hi))
    B0, B1, k = _deflate_structural_zeros(B0, B1, w_ref, zero_tol)
    if B0.shape[0] == 0:
        return _certificate_trivial(lo, hi, k, t0)
    atol = (
        B0.shape[0] * _EPS * max(np.linalg.norm(B0), w_ref * np.linalg.norm(B1)) / max(w_ref, 1.0)
    )
    U, V = _low_rank(B1, atol)
    shifts = lo + width * np.array([0.5, 0.3090169943749474, 0.8090169943749475, 0.1, 0.95])
    roots = _affine_roots(B0, B1, U, V, shifts, method)
    allc = _real_candidates(roots, lo, hi, width)
    # candidates within the merge tolerance of an end are at that end (a crossing there)
    near = _MERGE_TOL * np.maximum(np.abs(allc), width)
    at_lo, at_hi = np.abs(allc - lo) <= near, np.abs(allc - hi) <= near
    cand = allc[~at_lo & ~at_hi]
    edge_hits = [lo] * bool(np.any(at_lo)) + [hi] * bool(np.any(at_hi))
    edges = np.r_[lo, cand, hi]
    counts, margin = _interval_counts(lambda p: B0 + p * B1, edges)
    if np.any(counts < 0):
        counts = _propagate_counts(B0, B1, edges, counts, width)
    cs, cf, cc = [], [], []
    for j, p in enumerate(cand):
        on, p_ref, freq = _axis_check(B0, B1, p, width)
        change = counts[j + 1] - counts[j]
        if on or change != 0:
            cs.append(p_ref if on and abs(p_ref - p) <= 1e-3 * width else p)
            cf.append(freq if on else np.nan)
            cc.append(change)
    for p in edge_hits:  # a crossing exactly at an end of the range: marginal there
        on, p_ref, freq = _axis_check(B0, B1, p, width)
        if on:
            cs.append(p)
            cf.append(freq)
            cc.append(0)
    order = np.argsort(cs)
    cs, cf, cc = (
        np.asarray(cs, float)[order],
        np.asarray(cf, float)[order],
        np.asarray(cc, int)[order],
    )
    first = None
    if np.any(counts > 0):
        first = float(edges[int(np.flatnonzero(counts > 0)[0])])
    return SpeedCertificate(
        w_lo=lo,
        w_hi=hi,
        stable=bool(first is None and cs.size == 0),
        first_unstable_speed=first,
        crossing_speeds=cs,
        crossing_frequencies=cf,
        crossing_changes=cc,
        interval_edges=edges,
        interval_unstable=counts,
        n_candidates=int(cand.size),
        n_deflated=k,
        decision_margin=margin,
        method=(
            "exact: real generalized eigenvalues of (A0, -A1) and of the bialternate pencil "
            "(2A0(.)I, -2A1(.)I) in the range, then one eigenvalue count inside each interval "
            "between consecutive candidates"
            + (f"; {k} structural zero eigenvalue(s) deflated" if k else "")
        ),
        bound="exact",
        elapsed_s=time.perf_counter() - t0,
    )


def banded_speed_certificate(bands, w_lo: float, w_hi: float, **kw) -> SpeedCertificate:
    """Certify a loop that is *piecewise* affine in speed over ``[w_lo, w_hi]``.

    ``bands`` is a sequence of ``(lo, hi, A0, A1)``: ``A(W) = A0 + W A1`` on ``[lo, hi)``,
    the bands increasing and covering the range (the speed-tracking notch switched on at a
    speed, its rotation linear between breakpoints). :func:`speed_certificate` runs on each
    band met, on the CLOSED interval ``[max(lo, w_lo), min(hi, w_hi)]`` with that band's
    affine parts (at an inner band edge the matrix may jump; both one-sided limits are
    certified, so the matrix actually used at the edge is covered). The results are joined
    into one certificate: crossings and intervals of every band in order, the interval edges
    include the band edges. A single band is :func:`speed_certificate` itself (same result).

    Parameters
    ----------
    bands : sequence of (float, float, ndarray, ndarray)
    w_lo, w_hi : float
        Speed range (rad/s).
    **kw
        Passed to :func:`speed_certificate`.

    Returns
    -------
    SpeedCertificate
        ``method`` names the bands.

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import banded_speed_certificate
    >>> A0 = np.array([[-1.0, 10.0], [-10.0, -1.0]])
    >>> bands = [(-np.inf, 500.0, A0, np.zeros((2, 2))),        # constant below 500 rad/s
    ...          (500.0, np.inf, A0, np.eye(2) * 1e-3)]         # unstable above 1000 rad/s
    >>> c = banded_speed_certificate(bands, 0.0, 2000.0)
    >>> c.stable, round(c.first_unstable_speed, 9), c.interval_edges[:2].tolist()
    (False, 1000.0, [0.0, 500.0])
    """
    t0 = time.perf_counter()
    lo, hi = _range(w_lo, w_hi)
    pieces = []
    for a, b, A0, A1 in bands:
        a2, b2 = max(float(a), lo), min(float(b), hi)
        if b2 > a2:
            pieces.append(speed_certificate(A0, A1, a2, b2, **kw))
    if not pieces:
        raise InputError("bands", f"expected bands covering [{lo:g}, {hi:g}] rad/s; none met")
    if (
        pieces[0].w_lo != lo
        or pieces[-1].w_hi != hi
        or any(p.w_hi != q.w_lo for p, q in itertools.pairwise(pieces))
    ):
        raise InputError("bands", f"expected bands covering [{lo:g}, {hi:g}] rad/s without gaps")
    if len(pieces) == 1:
        return pieces[0]
    first = [p.first_unstable_speed for p in pieces if p.first_unstable_speed is not None]
    cat = np.concatenate
    return SpeedCertificate(
        w_lo=lo,
        w_hi=hi,
        stable=all(p.stable for p in pieces),
        first_unstable_speed=min(first) if first else None,
        crossing_speeds=cat([p.crossing_speeds for p in pieces]),
        crossing_frequencies=cat([p.crossing_frequencies for p in pieces]),
        crossing_changes=cat([p.crossing_changes for p in pieces]),
        interval_edges=cat([pieces[0].interval_edges[:1]] + [p.interval_edges[1:] for p in pieces]),
        interval_unstable=cat([p.interval_unstable for p in pieces]),
        n_candidates=sum(p.n_candidates for p in pieces),
        n_deflated=max(p.n_deflated for p in pieces),
        decision_margin=min(p.decision_margin for p in pieces),
        method=(
            f"piecewise affine in speed, {len(pieces)} bands (edges "
            + ", ".join(f"{p.w_hi:.6g}" for p in pieces[:-1])
            + " rad/s), each certified on its closed interval: "
            + pieces[0].method
        ),
        bound="exact",
        elapsed_s=time.perf_counter() - t0,
    )


def _interval_counts(A_of: Callable[[float], np.ndarray], edges: np.ndarray):
    """Unstable count inside each interval [edges[i], edges[i+1]] and the decision margin.

    The count is taken at the midpoint; when an eigenvalue there is within 100x rounding of
    the axis, at other interior points; an interval where every point is ambiguous gets the
    count -1 (resolved by :func:`_propagate_counts`). The margin is over the decided ones.
    """
    counts = np.zeros(edges.size - 1, dtype=int)
    margin = np.inf
    for i in range(edges.size - 1):
        a, b = edges[i], edges[i + 1]
        for frac in (0.5, 0.25, 0.75, 0.125, 0.875):
            c, mg, noise = _count_unstable(A_of(a + frac * (b - a)))
            if mg > 100 * noise:
                break
        else:
            counts[i] = -1
            continue
        counts[i] = c
        margin = min(margin, mg)
    return counts, float(margin)


def _propagate_counts(B0, B1, edges, counts, width):
    """Counts of the intervals :func:`_interval_counts` could not decide, from a decided
    neighbour: the number of eigenvalues in the right half-plane changes only where one
    crosses the axis, so across a candidate where no eigenvalue's real part changes sign (a
    Newton step on Re(lambda) that does not land on the candidate) the count is the same.
    A slow mode whose real part stays within rounding of the axis over a whole interval (the
    free-base nutation near standstill, whose growth rate vanishes like a power of the speed)
    is then counted as on the side its neighbour decides. Raises SolverFailure when an
    interval stays undecided."""
    passable = [not _axis_check(B0, B1, float(p), width, newton_only=True)[0] for p in edges[1:-1]]
    counts = _fill_undecided(counts, passable)
    if np.any(counts < 0):
        i = int(np.flatnonzero(counts < 0)[0])
        raise SolverFailure(
            f"cannot decide the unstable count on [{edges[i]:.9g}, {edges[i + 1]:.9g}]: an "
            "eigenvalue is within rounding of the imaginary axis throughout, and no decided "
            "neighbour interval lies across a candidate that is not a crossing",
            status="marginal",
        )
    return counts


def _certificate_trivial(lo, hi, k, t0):
    return SpeedCertificate(
        lo,
        hi,
        True,
        None,
        np.zeros(0),
        np.zeros(0),
        np.zeros(0, int),
        np.array([lo, hi]),
        np.zeros(1, int),
        0,
        k,
        np.inf,
        f"exact: every eigenvalue is a structural zero ({k} deflated)",
        "exact",
        time.perf_counter() - t0,
    )


# ============================================================================================
# 1b. sampled loops: a search over speed
# ============================================================================================


@short_repr
@dataclass(frozen=True)
class SampledSpeedSearch:
    """Spectral radius of a sampled loop over speed (see :func:`sampled_speed_search`).

    Attributes
    ----------
    speeds, rho : ndarray
        The grid (rad/s) and the spectral radius on it.
    unstable_found : bool
        True when some evaluated speed has ``rho > 1``: certain. False proves nothing.
    first_unstable_speed : float or None
        Lowest speed found where ``rho`` reaches 1 before exceeding it (rad/s, refined to
        ``xtol``), ``w_lo`` when ``rho(w_lo) > 1``.
    crossing_speeds : ndarray
        Refined speeds where ``rho = 1`` (rad/s).
    max_rho, speed_max_rho : float
        Largest spectral radius found and its speed (rad/s): a lower bound on the true maximum.
    maxima_speeds, maxima_rho : ndarray
        Refined local maxima.
    n_evaluations : int
    method, bound : str
        ``bound`` is ``"lower bound"``: on max rho, and on the set of unstable speeds.
    elapsed_s : float
    """

    speeds: np.ndarray
    rho: np.ndarray
    unstable_found: bool
    first_unstable_speed: float | None
    crossing_speeds: np.ndarray
    max_rho: float
    speed_max_rho: float
    maxima_speeds: np.ndarray
    maxima_rho: np.ndarray
    n_evaluations: int
    method: str
    bound: str
    elapsed_s: float

    def plot(self, ax=None):
        """Spectral radius against speed (rpm) with the refined points. Returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        rpm = 60 / (2 * np.pi)
        ax.plot(self.speeds * rpm, self.rho, label="grid")
        ax.plot(self.maxima_speeds * rpm, self.maxima_rho, "o", label="refined maxima")
        ax.plot(
            self.crossing_speeds * rpm, np.ones_like(self.crossing_speeds), "x", label="rho = 1"
        )
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xlabel("speed (rpm)")
        ax.set_ylabel("spectral radius")
        ax.legend()
        return ax


@blas1
def sampled_speed_search(
    Ad_of: Callable[[float], np.ndarray],
    w_lo: float,
    w_hi: float,
    *,
    n_grid: int = 401,
    xtol: float = 1e-9,
    exclude: Callable[[np.ndarray], np.ndarray] | None = None,
    extra_speeds=(),
) -> SampledSpeedSearch:
    """Search a sampled loop for instability over [w_lo, w_hi] (not affine in speed).

    The spectral radius ``rho(W)`` of ``Ad_of(W)`` on ``n_grid`` equally spaced speeds; every
    sign change of ``rho - 1`` between grid points is refined by Brent's method, every local
    maximum of ``rho`` at or below 1 (and the largest one) by bounded Brent (golden section +
    parabola) in its two neighbouring grid cells (a maximum above 1 is unstable already; a
    bump of less than 1e-9 relative more than 1e-6 below 1, rounding on a plateau of a
    speed-independent mode, cannot reach 1 between the grid points); a maximum above 1
    between two stable grid points yields its two crossings.
    A found crossing is certain (rho is evaluated exactly on both sides of it); finding none
    is not a proof of stability: narrower features than the grid and refinement resolve can
    be missed. ``bound = "lower bound"``.

    Parameters
    ----------
    Ad_of : callable
        ``speed (rad/s) -> (n, n)`` discrete-time closed-loop state matrix.
    w_lo, w_hi : float
        Speed range (rad/s).
    n_grid : int
        Grid points (>= 3).
    xtol : float
        Relative tolerance (to the range width) of the refined speeds.
    exclude : callable, optional
        ``eigenvalues (z) -> bool mask`` of eigenvalues left out of the spectral radius
        (a free base's rigid-body modes at z = 1).
    extra_speeds : array_like, optional
        Speeds (rad/s) evaluated besides the grid, each with its neighbours at 1e-6 of the
        range: where the loop's formula changes (gain-schedule breakpoints, notch bands).

    Returns
    -------
    SampledSpeedSearch

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import sampled_speed_search
    >>> Ad = lambda w: np.array([[0.9 + 1e-4 * w, 0.1], [-0.1, 0.9 + 1e-4 * w]])
    >>> r = sampled_speed_search(Ad, 0.0, 2000.0, n_grid=21)
    >>> r.unstable_found, r.bound
    (True, 'lower bound')
    """
    t0 = time.perf_counter()
    if not callable(Ad_of):
        raise InputError(
            "Ad_of", f"expected a callable speed -> matrix; got {type(Ad_of).__name__}"
        )
    lo, hi = _range(w_lo, w_hi)
    if int(n_grid) != n_grid or n_grid < 3:
        raise InputError("n_grid", f"expected an integer >= 3; got {n_grid!r}")
    if not (np.isfinite(xtol) and 0 < xtol < 1):
        raise InputError("xtol", f"expected 0 < xtol < 1; got {xtol!r}")
    width = hi - lo
    n_eval = [0]
    shape = []

    def rho(w: float) -> float:
        A = _square(Ad_of(float(w)), "Ad_of(speed)")
        if not shape:
            shape.append(A.shape)
        elif A.shape != shape[0]:
            raise InputError("Ad_of", f"matrix shape changed with speed: {shape[0]} -> {A.shape}")
        n_eval[0] += 1
        lam = np.linalg.eigvals(A)
        if exclude is not None:
            lam = lam[~np.asarray(exclude(lam), bool)]
        return float(np.max(np.abs(lam))) if lam.size else 0.0

    W = np.linspace(lo, hi, int(n_grid))
    extra = np.asarray(extra_speeds, float).ravel()
    if extra.size:
        # each extra speed (a breakpoint of the loop's formula) and its neighbours at 1e-6 of
        # the range either side: a feature between breakpoints is as narrow as they are
        near = np.r_[extra, extra - 1e-6 * width, extra + 1e-6 * width]
        W = np.unique(np.r_[W, near[(near >= lo) & (near <= hi)]])
    R = np.array([rho(w) for w in W])
    g = R - 1.0
    crossings = []
    for i in np.flatnonzero(np.signbit(g[:-1]) != np.signbit(g[1:])):
        crossings.append(brentq(lambda w: rho(w) - 1.0, W[i], W[i + 1], xtol=xtol * width))
    mx_w, mx_r = [], []
    top = int(np.argmax(R))
    for i in range(1, W.size - 1):
        # a local maximum (not a flat stretch of a speed-independent dominant eigenvalue);
        # one above 1 is unstable already: only the largest is refined (for max_rho)
        if R[i] > 1.0 and i != top:
            continue
        bump = R[i] - min(R[i - 1], R[i + 1])
        if i != top and bump <= 1e-9 * R[i] and R[i] < 1.0 - 1e-6:
            continue
        if R[i] >= R[i - 1] and R[i] >= R[i + 1] and (R[i] > R[i - 1] or R[i] > R[i + 1]):
            res = minimize_scalar(
                lambda w: -rho(w),
                bounds=(W[i - 1], W[i + 1]),
                method="bounded",
                options={"xatol": xtol * width},
            )
            wm, rm = float(res.x), float(-res.fun)
            if rm < R[i]:
                wm, rm = float(W[i]), float(R[i])
            mx_w.append(wm)
            mx_r.append(rm)
            if rm > 1.0 and R[i - 1] <= 1.0 and R[i + 1] <= 1.0 and R[i] <= 1.0:
                crossings.append(brentq(lambda w: rho(w) - 1.0, W[i - 1], wm, xtol=xtol * width))
                crossings.append(brentq(lambda w: rho(w) - 1.0, wm, W[i + 1], xtol=xtol * width))
    allw = np.r_[W, mx_w]
    allr = np.r_[R, mx_r]
    j = int(np.argmax(allr))
    crossings = np.unique(np.asarray(crossings, float))
    unstable = bool(allr[j] > 1.0)
    first = None
    if R[0] > 1.0:
        first = lo
    elif unstable:
        first = float(crossings.min()) if crossings.size else float(allw[allr > 1].min())
    return SampledSpeedSearch(
        speeds=W,
        rho=R,
        unstable_found=unstable,
        first_unstable_speed=first,
        crossing_speeds=crossings,
        max_rho=float(allr[j]),
        speed_max_rho=float(allw[j]),
        maxima_speeds=np.asarray(mx_w, float),
        maxima_rho=np.asarray(mx_r, float),
        n_evaluations=n_eval[0],
        method=(
            f"search: spectral radius on {W.size} speeds ({int(n_grid)} evenly spaced"
            + (f", {W.size - int(n_grid)} at and beside breakpoints" if W.size > n_grid else "")
            + "), every sign change of rho - 1 "
            "refined by Brent's method and every local maximum by bounded Brent; an "
            "instability found is certain, none found is not a proof of stability"
        ),
        bound="lower bound",
        elapsed_s=time.perf_counter() - t0,
    )
