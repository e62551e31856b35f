"""Stability over the whole continuous speed range, and the nutation of a free spacecraft.

:func:`speed_stability` is the one verdict "stable over the speed range" of the package (the
gates, the report and :func:`~amb_design.analysis.first_unstable_speed` read it):

* a continuous design: the exact certificate
  :func:`amb_design.model.exact.speed_certificate` on the family ``A(W) = A0 + W A1`` - every
  speed where an eigenvalue reaches the imaginary axis (generalized eigenvalues of the n x n
  and the bialternate pencils), then one eigenvalue count inside each interval between them.
  ``proved = True``: stable means stable at EVERY speed of the closed range. With the
  speed-tracking notch the family is piecewise affine (``ClosedLoopFamily.affine_bands``):
  :func:`amb_design.model.exact.banded_speed_certificate` certifies each band on its closed
  interval, the same proof band by band (``n_bands`` says how many).
* a sampled design (not affine in speed): :func:`amb_design.model.exact.sampled_speed_search`
  - the spectral radius on a dense grid, every sign change of ``rho - 1`` and every local
  maximum refined. ``proved = False``: an instability found is certain, none found is a
  search result (labelled so).

Rigid-body modes: only for a free base (coupled, no attitude loop), and only eigenvalues at
zero: the base attitude (zero at every speed: deflated as a structural zero) and the free drift
of the base rate at standstill. Every other growing mode is unstable, whatever its base
participation. The slow whole-spacecraft nutation is one of those modes:
:func:`nutation_mode` names it and compares it with the rigid-gyrostat estimate
``Jp |Omega| / (JD + Jd + m rz^2)`` (the rotor locked to the base).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import RPM, Design
from ..errors import InputError, SolverFailure
from ..model import ClosedLoopFamily, argworst, closed_loop_family, participation
from ..model.blas import blas1
from ..model.exact import banded_speed_certificate, sampled_speed_search
from ..model.family import BASE_STATES
from .rigid import rigid_body

ct = lazy_module("control")

__all__ = ["NutationMode", "SpeedStability", "nutation_mode", "speed_stability"]

#: Speeds of the sampled search grid (each rebuilds the exact discrete loop at that speed).
SAMPLED_GRID = 401


@short_repr
@dataclass(frozen=True)
class NutationMode:
    """The slow whole-spacecraft nutation of a coupled base (see :func:`nutation_mode`).

    Attributes
    ----------
    speed : float
        Rotor speed (rad/s).
    eigenvalue : complex
        The closed-loop eigenvalue (1/s), Im > 0.
    frequency : float
        ``Im`` of it (rad/s).
    growth : float
        ``Re`` of it (1/s); > 0 is an instability (e-folding time ``1/growth`` s).
    estimate : float
        Rigid-gyrostat estimate ``Jp |Omega| / J_T`` (rad/s).
    transverse_inertia : float
        ``J_T = JD + Jd + m rz^2`` (kg m^2): the whole spacecraft about its centre of mass,
        the rotor locked to the base.
    base_participation : float
        Share of the mode in the base states (1 = the base alone).
    attitude_loop : bool
        An attitude loop acts on the base (it moves the mode away from the estimate).
    """

    speed: float
    eigenvalue: complex
    frequency: float
    growth: float
    estimate: float
    transverse_inertia: float
    base_participation: float
    attitude_loop: bool

    @property
    def unstable(self) -> bool:
        """True when the mode grows."""
        return self.growth > 0

    @property
    def statement(self) -> str:
        """One sentence for a report."""
        d = 100 * (self.frequency / self.estimate - 1) if self.estimate > 0 else np.nan
        grow = (
            f"GROWS at {self.growth:.3g} 1/s (e-folding {1 / self.growth:.3g} s): unstable"
            if self.growth > 0
            else f"decays at {-self.growth:.3g} 1/s"
        )
        return (
            f"whole-spacecraft nutation at {self.speed / RPM:.0f} rpm: "
            f"{self.frequency:.6g} rad/s ({self.frequency / (2 * np.pi) * 1e3:.4g} mHz), "
            f"{grow}; rigid-gyrostat estimate Jp*Omega/J_T = {self.estimate:.6g} rad/s "
            f"(J_T = {self.transverse_inertia:.6g} kg m^2; {d:+.2f} %); base participation "
            f"{self.base_participation:.3f}"
        )


@blas1
def nutation_mode(
    design: Design, speed: float | None = None, *, family: ClosedLoopFamily | None = None
) -> NutationMode | None:
    """The whole-spacecraft nutation mode of a coupled base at ``speed`` (rad/s; default the
    nominal speed, the top speed when that is 0), or None for another base model.

    The mode is the closed-loop eigenvalue (Im > 0, not at zero) with the largest participation
    of the base states. For a free base its frequency is close to ``Jp |Omega| / J_T``: the
    spacecraft and the rotor nutate together like a rigid gyrostat of transverse inertia
    ``J_T = JD + Jd + m rz^2``.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import nutation_mode
    >>> m = nutation_mode(amb.load_design().updated({"base.model": "coupled"}))
    >>> round(m.frequency, 4), round(m.estimate, 4), m.unstable
    (0.115, 0.1151, True)
    """
    if design.base.model != "coupled":
        return None
    sp = design.speed
    w = float(speed) if speed is not None else (sp.nominal if sp.nominal != 0 else sp.max)
    if not np.isfinite(w) or w == 0:
        raise InputError("speed", f"expected a finite speed != 0 rad/s; got {speed!r}")
    fam = family or closed_loop_family(design)
    lam, V = np.linalg.eig(fam.balanced(w)[0])
    s = fam.to_s(lam)[None]
    P = participation(V[None])[0]
    pb = P[fam.state_idx(BASE_STATES)].sum(axis=0)
    cand = (s[0].imag > 0) & ~rigid_body(fam, s)[0]
    if not np.any(cand):
        return None
    i = int(np.flatnonzero(cand)[np.argmax(pb[cand])])
    r, b = design.rotor, design.base
    jt = b.JD + r.Jd + r.mass * b.pivot_offset[2] ** 2
    return NutationMode(
        speed=w,
        eigenvalue=complex(s[0, i]),
        frequency=float(s[0, i].imag),
        growth=float(s[0, i].real),
        estimate=float(r.Jp * abs(w) / jt),
        transverse_inertia=float(jt),
        base_participation=float(pb[i]),
        attitude_loop=b.attitude_bandwidth > 0,
    )


@short_repr
@dataclass(frozen=True)
class SpeedStability:
    """Stability over the continuous speed range (see :func:`speed_stability`).

    Attributes
    ----------
    speed_min, speed_max : float
        The range (rad/s).
    stable : bool
        No growing mode at any speed of the range (continuous: proved; sampled: none found).
    proved : bool
        True for the certificate (continuous design), False for the sampled search.
    first_unstable_speed : float or None
        Infimum of the unstable speeds (rad/s); None when stable.
    unstable_intervals : tuple of (from, to, count)
        Unstable stretches of the range (rad/s) and the number of growing eigenvalues there
        (the sampled search gives the stretches between the crossings it found, count 1).
    crossing_speeds, crossing_frequencies : ndarray
        Speeds (rad/s) where an eigenvalue is on the stability boundary, and its frequency
        there (rad/s).
    worst_speed : float
        Speed (rad/s) of ``max_growth``.
    max_growth : float
        Largest real part (1/s; continuous equivalent for a sampled design) at the points where
        the stability was decided (> 0 where unstable).
    worst_frequency : float
        ``|Im s|`` (rad/s) of that eigenvalue.
    n_rigid : int
        Eigenvalues at zero set aside as rigid-body modes (free base).
    method, bound : str
        What was computed; ``bound`` is ``"exact"`` (certificate) or ``"lower bound"``
        (search: the unstable set found is a subset of the true one).
    nutation : NutationMode or None
        The whole-spacecraft nutation (coupled base) at the worst speed (or the top speed).
    raw : SpeedCertificate or SampledSpeedSearch
        The underlying result.
    elapsed_s : float
    n_bands : int
        Speed bands of a piecewise-affine family met by the range (1 without the notch).
    """

    speed_min: float
    speed_max: float
    stable: bool
    proved: bool
    first_unstable_speed: float | None
    unstable_intervals: tuple
    crossing_speeds: np.ndarray
    crossing_frequencies: np.ndarray
    worst_speed: float
    max_growth: float
    worst_frequency: float
    n_rigid: int
    method: str
    bound: str
    nutation: NutationMode | None
    raw: object
    elapsed_s: float
    n_bands: int = 1

    @property
    def statement(self) -> str:
        """One sentence: the verdict and what it rests on."""
        rng = f"{self.speed_min / RPM:.0f}-{self.speed_max / RPM:.0f} rpm"
        how = (
            "proved over the continuous range (speed certificate)"
            if self.proved
            else "searched (sampled loop: dense speed grid with refinement; not a proof)"
        )
        if self.stable:
            return f"stable over {rng}: {how}"
        parts = ", ".join(
            f"{a / RPM:.6g}-{b / RPM:.6g} rpm ({n} growing)" for a, b, n in self.unstable_intervals
        )
        return (
            f"UNSTABLE in {parts or rng}: {how}; largest growth {self.max_growth:.3g} 1/s at "
            f"{self.worst_speed / RPM:.6g} rpm, {self.worst_frequency / (2 * np.pi):.4g} Hz"
        )

    def plot(self, ax=None):
        """The underlying certificate's or search's plot (speed in rpm). Returns the axes."""
        if self.raw is None:
            import matplotlib.pyplot as plt

            if ax is None:
                _, ax = plt.subplots()
            ax.set_title(self.statement, fontsize="small")
            return ax
        return self.raw.plot(ax)


def _unstable_intervals(fam, lo: float, hi: float, cs) -> list:
    """The intervals between consecutive crossing speeds ``cs`` in [lo, hi] whose midpoint
    grows: ``(start, end, 1)`` each (a search's intervals; the certificate counts its own)."""
    out = []
    for a, b in itertools.pairwise(np.r_[lo, cs, hi]):
        g, _ = _growth_at(fam, [0.5 * (a + b)])
        if g[0] > 0:
            out.append((float(a), float(b), 1))
    return out


def _counterexample_intervals(fam, edges: np.ndarray, grow: np.ndarray) -> tuple:
    """Where a growing eigenvalue overrides the certificate: the certificate's intervals
    (between consecutive ``edges``) that hold a growing speed of ``grow``, each with the number
    of growing eigenvalues at the first such speed, as ``(from, to, count)``. The certificate
    cannot tell where in its interval the growth starts, so the interval is the stretch named."""
    out = {}
    for w in np.sort(np.asarray(grow, float)):
        j = int(np.clip(np.searchsorted(edges, w, side="right") - 1, 0, edges.size - 2))
        if j not in out:
            s = fam.to_s(np.linalg.eigvals(fam.A_stack(np.array([w]))))
            re = np.where(rigid_body(fam, s), -np.inf, s.real)
            out[j] = (float(edges[j]), float(edges[j + 1]), max(1, int(np.sum(re > 0))))
    return tuple(out[j] for j in sorted(out))


def _growth_at(fam: ClosedLoopFamily, speeds) -> tuple[np.ndarray, np.ndarray]:
    """(largest real part, |Im| of that eigenvalue) at each speed (rigid-body modes out)."""
    speeds = np.atleast_1d(np.asarray(speeds, float))
    s = fam.to_s(np.linalg.eigvals(fam.A_stack(speeds)))
    re = np.where(rigid_body(fam, s), -np.inf, s.real)
    k = np.argmax(re, axis=1)
    r = np.arange(speeds.size)
    return re[r, k], np.abs(s[r, k].imag)


@blas1
def speed_stability(
    design: Design,
    controller: ct.LTI | None = None,
    *,
    speed_min: float | None = None,
    speed_max: float | None = None,
    family: ClosedLoopFamily | None = None,
    n_grid: int = SAMPLED_GRID,
) -> SpeedStability:
    """Stability of the closed loop over the continuous speed range (see the module).

    Parameters
    ----------
    design : Design
    controller : control.LTI, optional
        Replaces the design's PID.
    speed_min, speed_max : float, optional
        The range (rad/s); default ``design.speed``.
    family : ClosedLoopFamily, optional
        A prebuilt family (internal reuse).
    n_grid : int
        Grid speeds of the sampled search (ignored for a continuous design).

    Returns
    -------
    SpeedStability

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import speed_stability
    >>> r = speed_stability(amb.load_design())
    >>> r.stable, r.proved, r.bound
    (True, True, 'exact')
    """
    t0 = time.perf_counter()
    lo = design.speed.min if speed_min is None else float(speed_min)
    hi = design.speed.max if speed_max is None else float(speed_max)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi >= lo):
        raise InputError("speed_max", f"expected finite speed_min <= speed_max; got {lo}, {hi}")
    fam = family or closed_loop_family(design, controller)
    if hi == lo:  # one speed: its eigenvalues decide
        g, f = _growth_at(fam, [lo])
        stable = bool(g[0] < 0)
        return SpeedStability(
            lo, hi, stable, True, None if stable else lo, () if stable else ((lo, hi, 1),),
            np.zeros(0), np.zeros(0), lo, float(g[0]), float(f[0]), 0,
            "exact: the eigenvalues at the one speed of the range", "exact",
            nutation_mode(design, lo or None, family=fam) if lo else None,
            None, time.perf_counter() - t0,
        )  # fmt: skip
    if fam.sampled:
        return _sampled(design, fam, lo, hi, n_grid, t0)
    try:
        bands = fam.affine_bands()
        cert = banded_speed_certificate(bands, lo, hi)
    except SolverFailure as exc:
        return _continuous_search(design, fam, lo, hi, n_grid, t0, str(exc))
    cs, cf = cert.crossing_speeds, cert.crossing_frequencies
    counts = cert.interval_unstable
    if fam.free_base:
        # the free drift of the base rate at standstill is a rigid-body mode (at zero)
        rigid = (cs == 0.0) & (np.nan_to_num(cf, nan=1.0) == 0.0)
        cs, cf = cs[~rigid], cf[~rigid]
    stable = bool(np.all(counts == 0) and cs.size == 0)
    e = cert.interval_edges
    mids = 0.5 * (e[:-1] + e[1:])
    pts = np.unique(np.r_[lo, hi, mids])
    g, f = _growth_at(fam, pts)
    k = argworst(g)  # tie rule: a growth flat in speed gives the lowest speed
    if not stable and np.any(counts > 0):
        j = np.flatnonzero(counts > 0)
        # inside each unstable interval: its midpoint and quarter points, and the range ends
        # where they lie in one
        cand = np.r_[mids[j], 0.5 * (e[j] + mids[j]), 0.5 * (mids[j] + e[j + 1])]
        cand = np.r_[cand, [lo] * bool(counts[0] > 0), [hi] * bool(counts[-1] > 0)]
        gm, fm = _growth_at(fam, cand)
        i = argworst(gm)
        worst, gmax, fmax = float(cand[i]), float(gm[i]), float(fm[i])
    else:
        worst, gmax, fmax = float(pts[k]), float(g[k]), float(f[k])
    first = cert.first_unstable_speed
    if first is None and cs.size:
        first = float(cs[0])  # on the axis at a crossing (marginal there)
    method = cert.method
    intervals = tuple(cert.unstable_intervals)
    if stable and gmax > 0:
        # a counterexample outranks the certificate: a growing eigenvalue at a speed of the
        # range (a mode within the certificate's structural-zero tolerance of the axis)
        stable, first = False, float(pts[int(np.flatnonzero(g > 0)[0])])
        intervals = _counterexample_intervals(fam, e, pts[g > 0])
        method += (
            f"; but an eigenvalue at {worst:.6g} rad/s grows ({gmax:.3g} 1/s): unstable "
            "(an exact counterexample)"
        )
    return SpeedStability(
        speed_min=lo,
        speed_max=hi,
        stable=stable,
        proved=True,
        first_unstable_speed=None if stable else first,
        unstable_intervals=intervals,
        crossing_speeds=cs,
        crossing_frequencies=cf,
        worst_speed=worst,
        max_growth=gmax,
        worst_frequency=fmax,
        n_rigid=int(cert.n_deflated),
        method=method,
        bound="exact",
        nutation=nutation_mode(design, worst or hi or None, family=fam) if hi or worst else None,
        raw=cert,
        elapsed_s=time.perf_counter() - t0,
        n_bands=sum(1 for a, b, *_ in bands if min(b, hi) > max(a, lo)),
    )


def _continuous_search(design, fam, lo, hi, n_grid, t0, why: str) -> SpeedStability:
    """The labelled search where the certificate cannot decide (an eigenvalue pair within
    rounding of summing to zero over the whole range, e.g. a free base's nutation at almost
    standstill): the largest real part on ``n_grid`` speeds, each sign change refined."""
    from ..model import illinois

    W = np.linspace(lo, hi, int(n_grid))
    g, f = _growth_at(fam, W)
    cs = []
    for i in np.flatnonzero(np.signbit(g[:-1]) != np.signbit(g[1:])):
        r = illinois(lambda w: _growth_at(fam, w)[0], W[i : i + 1], W[i + 1 : i + 2],
                     g[i : i + 1], g[i + 1 : i + 2], xtol=1e-9)  # fmt: skip
        cs.append(float(r[0]))
    cs = np.asarray(cs, float)
    bad = g > 0
    stable = not np.any(bad)
    ivals = [] if stable else _unstable_intervals(fam, lo, hi, cs)
    k = argworst(g)
    first = None if stable else float(W[int(np.flatnonzero(bad)[0])])
    if not stable and cs.size and cs[0] <= first:
        first = float(cs[0])
    return SpeedStability(
        speed_min=lo,
        speed_max=hi,
        stable=stable,
        proved=False,
        first_unstable_speed=first,
        unstable_intervals=tuple(ivals),
        crossing_speeds=cs,
        crossing_frequencies=np.full(cs.size, np.nan),
        worst_speed=float(W[k]),
        max_growth=float(g[k]),
        worst_frequency=float(f[k]),
        n_rigid=0,
        method=(
            f"search ({n_grid} speeds, sign changes refined by Illinois): the certificate "
            f"could not decide ({why})"
        ),
        bound="lower bound",
        nutation=nutation_mode(design, W[k] or hi or None, family=fam) if hi or W[k] else None,
        raw=None,
        elapsed_s=time.perf_counter() - t0,
    )


def _sampled(design, fam, lo, hi, n_grid, t0) -> SpeedStability:
    exclude = None
    if fam.free_base:

        def exclude(z):
            s = fam.to_s(np.asarray(z)[None])
            return rigid_body(fam, s)[0]

    brk = fam.break_speeds()
    # the breakpoints and the midpoints between neighbouring ones (a band narrower than the
    # grid holds no grid speed otherwise)
    brk = np.r_[brk, 0.5 * (brk[:-1] + brk[1:])] if brk.size else brk
    r = sampled_speed_search(
        lambda w: fam.balanced(w)[0], lo, hi, n_grid=n_grid, exclude=exclude, extra_speeds=brk
    )
    cs = r.crossing_speeds
    stable = not r.unstable_found
    ivals = [] if stable else _unstable_intervals(fam, lo, hi, cs)
    pts = np.r_[r.speeds, r.maxima_speeds]
    worst = float(r.speed_max_rho)
    g, f = _growth_at(fam, [worst])
    return SpeedStability(
        speed_min=lo,
        speed_max=hi,
        stable=stable,
        proved=False,
        first_unstable_speed=r.first_unstable_speed,
        unstable_intervals=tuple(ivals),
        crossing_speeds=cs,
        crossing_frequencies=np.full(cs.size, np.nan),
        worst_speed=worst,
        max_growth=float(g[0]),
        worst_frequency=float(f[0]),
        n_rigid=0,
        method=r.method + f" ({pts.size} speeds evaluated)",
        bound="lower bound",
        nutation=nutation_mode(design, worst or hi or None, family=fam) if hi or worst else None,
        raw=r,
        elapsed_s=time.perf_counter() - t0,
    )
