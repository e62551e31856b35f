"""Gain margins on both sides (an eigenvalue problem in the loop gain) and phase and delay
margins at the exact gain crossovers of a SISO loop."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..._repr import short_repr
from ...errors import InputError, SolverFailure
from ..blas import blas1
from ._checks import _siso, _system
from .hinf import (
    _balance_ss,
    _deflate_decoupled,
    _freqresp,
    _ham_eigs,
    _imag_freqs,
    _wc_to_w,
    bilinear_to_continuous,
)
from .pencils import (
    _EPS,
    _MERGE_TOL,
    _affine_roots,
    _axis_check,
    _balance_T,
    _fill_undecided,
    _real_candidates,
)

__all__ = [
    "GainMargins",
    "PhaseMargins",
    "gain_margins",
    "loop_from_sensitivity",
    "phase_margins",
]

#: Loop-gain factors resolved by :func:`gain_margins` (k_down = 0 means "< 1e-8", k_up = inf
#: means "> 1e8", i.e. beyond +-160 dB).
_K_MIN, _K_MAX = 1e-8, 1e8

# ============================================================================================
# 3. gain margins on both sides
# ============================================================================================


@blas1
def loop_from_sensitivity(A, B, C, D):
    """Loop ``L = S^-1 - I`` from a sensitivity ``S = (A, B, C, D)`` with D invertible.

    ``S^-1 = (A - B D^-1 C, B D^-1, -D^-1 C, D^-1)``; for ``D = 1``:
    ``L = (A - B C, B, -C, 0)``, strictly proper.

    Returns
    -------
    (A_L, B_L, C_L, D_L)

    Examples
    --------
    >>> from amb_design.model.exact import loop_from_sensitivity
    >>> # S = s/(s + 2) <=> L = 2/s
    >>> [x.tolist() for x in loop_from_sensitivity([[-2.0]], [[1.0]], [[-2.0]], [[1.0]])]
    [[[0.0]], [[1.0]], [[2.0]], [[0.0]]]
    """
    A, B, C, D, _ = _system(A, B, C, D)
    if D.shape[0] != D.shape[1]:
        raise InputError("D", f"a sensitivity is square; got D of shape {D.shape}")
    try:
        Di = np.linalg.inv(D)
    except np.linalg.LinAlgError as exc:
        raise InputError(
            "D", "a sensitivity needs an invertible D (1 for a loop broken at the sensor)"
        ) from exc
    return A - B @ Di @ C, B @ Di, -Di @ C, Di - np.eye(D.shape[0])


@short_repr
@dataclass(frozen=True)
class GainMargins:
    """Gain margins on both sides of a SISO loop (see :func:`gain_margins`).

    Attributes
    ----------
    stable : bool
        Closed loop stable at the nominal gain k = 1.
    k_down, k_up : float
        Nearest loop-gain factors below / above 1 at which the number of unstable closed-loop
        poles changes: ``k_down = 0`` when none in [1e-8, 1), ``k_up = inf`` when none in
        (1, 1e8] (gains are resolved to +-160 dB). Both 1 when unstable at k = 1.
    gain_margin_down_db, gain_margin_up_db : float
        ``-20 log10(k_down)`` and ``20 log10(k_up)`` (>= 0, inf when none).
    w_down, w_up : float
        Phase-crossover frequency at k_down / k_up (rad/s), nan when none.
    crossing_gains, crossing_frequencies : ndarray
        Every k > 0 at which a closed-loop pole is on the stability boundary, and its
        frequency (rad/s).
    crossing_changes : ndarray of int
        Change of the unstable count across each, as k increases.
    interval_edges, interval_unstable : ndarray
        The k axis cut at the candidates (0 ... inf) and the unstable count in each piece.
    n_deflated : int
        Modes exactly at s = 0 (z = 1) that the loop neither sees nor drives, set aside
        (rigid-body modes: eigenvalues of the closed loop for every k, not counted).
    dt : float
    method, bound : str
        ``bound`` is ``"exact"``.
    elapsed_s : float
    """

    stable: bool
    k_down: float
    k_up: float
    gain_margin_down_db: float
    gain_margin_up_db: float
    w_down: float
    w_up: float
    crossing_gains: np.ndarray
    crossing_frequencies: np.ndarray
    crossing_changes: np.ndarray
    interval_edges: np.ndarray
    interval_unstable: np.ndarray
    n_deflated: int
    dt: float
    method: str
    bound: str
    elapsed_s: float


@blas1
def gain_margins(A, B, C, D, dt: float = 0.0) -> GainMargins:
    """Gain margins on both sides of a SISO loop L = (A, B, C, D), as an eigenvalue problem.

    With the loop gain scaled by k (negative feedback), the closed loop is
    ``A - k B (1 + k D)^-1 C``. Substituting ``kappa = k/(1 + k D)`` (monotone where
    defined) makes it affine, ``A - kappa B C``, so the pencils of :func:`speed_certificate`
    in kappa give every gain at which a pole reaches the axis; ``k = -1/D > 0``, where the loop
    is ill-posed (a pole through infinity), is a candidate too. The unstable count inside each
    k interval is checked; the margins are the nearest candidates below and above 1 at which
    it changes. Discrete loops: the bilinear transform (exact on the unit circle, |z| > 1 ->
    Re s > 0) gives the continuous-equivalent loop for the pencils, the counts are taken on
    the discrete closed loop itself, and the pole at infinity of the continuous equivalent is
    a pole at z = -1 (Nyquist). AMB loops are open-loop unstable: the lower margin exists.

    Parameters
    ----------
    A, B, C, D : array_like
        The loop (SISO); for the loop of a sensitivity use :func:`loop_from_sensitivity`.
    dt : float
        0 for continuous, else the sampling period (s).

    Returns
    -------
    GainMargins

    Examples
    --------
    >>> from amb_design.model.exact import gain_margins
    >>> # L = 2 (s + 1)/(s (s - 1)): closed loop s^2 + (2k - 1) s + 2k, stable for k > 1/2,
    >>> # with poles +-j at k = 1/2
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, 1.0]]); B = np.array([[0.0], [1.0]])
    >>> C = np.array([[2.0, 2.0]]); D = np.array([[0.0]])
    >>> g = gain_margins(A, B, C, D)
    >>> round(g.k_down, 9), g.k_up, round(g.gain_margin_down_db, 6), round(g.w_down, 9)
    (0.5, inf, 6.0206, 1.0)
    """
    t0 = time.perf_counter()
    A, B, C, D, dt = _system(A, B, C, D, dt)
    _siso(B, C, "gain_margins")
    # modes exactly at s = 0 (z = 1) that the loop neither sees nor drives (a free base's
    # attitude) are closed-loop eigenvalues for every k: set aside as rigid-body modes
    n_full = A.shape[0]
    A, B, C = _deflate_decoupled(A, B, C, 1.0 if dt else 0.0)
    n_defl = n_full - A.shape[0]
    if dt:
        Ac, Bc, Cc, Dc = bilinear_to_continuous(A, B, C, D, dt)
    else:
        Ac, Bc, Cc, Dc = A, B, C, D
    d = float(Dc[0, 0])
    # A(kappa) = A0 + kappa A1, A1 = -B C = U V^T (rank 1), balanced by one similarity T
    T = _balance_T(Ac, Bc @ Cc, 1.0)
    A0 = Ac * T[None, :] / T[:, None]
    U, V = -(Bc / T[:, None]), (Cc * T[None, :]).T
    A1 = U @ V.T
    kap_nom = 1.0 / (1.0 + d) if 1.0 + d != 0 else 0.5
    shifts = [kap_nom, 0.5 * kap_nom, 2.0 * kap_nom, 0.1 * kap_nom, 10.0 * kap_nom]
    roots = _affine_roots(A0, A1, U, V, shifts, "auto")
    kap = _real_candidates(roots, -np.inf, np.inf, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ks = kap / (1.0 - kap * d)
    # Gains are resolved in [1e-8, 1e8] (+-160 dB): below, k cannot be told from 0 (the
    # candidates are accurate to ~1e-10 relative to the nominal kappa; those are open-loop
    # poles on the axis, the PID integrator); above, A - k B C is rounding-dominated by k B C.
    ks = list(ks[np.isfinite(ks) & (ks > _K_MIN) & (ks < _K_MAX)])
    k_ill = -1.0 / d if d < 0 and _K_MIN < -1.0 / d < _K_MAX else None
    if k_ill is not None:
        ks.append(k_ill)
    ks = np.unique(np.asarray(ks, float))
    if ks.size:
        ks = ks[np.r_[True, np.diff(ks) > _MERGE_TOL * ks[1:]]]

    if dt:  # counts on the discrete closed loop itself, balanced like the continuous one
        Td = _balance_T(A, B @ C, 1.0)
        Ad0 = A * Td[None, :] / Td[:, None]
        Ad1 = -(B / Td[:, None]) @ (C * Td[None, :])
        dd = float(D[0, 0])

    def closed(k: float) -> np.ndarray:
        if dt:
            return Ad0 + (k / (1.0 + k * dd)) * Ad1
        return A0 + (k / (1.0 + k * d)) * A1

    def count(k: float):
        Acl = closed(k)
        lam = np.linalg.eigvals(Acl)
        noise = Acl.shape[0] * _EPS * np.linalg.norm(Acl)
        if dt:
            r = np.abs(lam)
            return int(np.sum(r > 1.0)), float(np.min(np.abs(r - 1.0))), noise
        return int(np.sum(lam.real > 0)), float(np.min(np.abs(lam.real))), noise

    edges = np.r_[0.0, ks, np.inf]
    counts = np.zeros(edges.size - 1, int)
    for i in range(counts.size):
        a, b = edges[i], edges[i + 1]
        if a == 0.0 and np.isinf(b):
            pts = [1.0, 0.5, 2.0]
        elif a == 0.0:
            pts = [0.5 * b, 0.25 * b, 0.75 * b]
        elif np.isinf(b):
            pts = [2.0 * a, 4.0 * a, 1.5 * a]
        else:
            g = np.sqrt(a * b)
            pts = [g, a + 0.25 * (b - a), a + 0.75 * (b - a)]
        for pt in pts:
            c, mg, noise = count(pt)
            if mg > 100 * noise:
                break
        else:
            c = -1  # undecided: from a neighbour below, or a bound
        counts[i] = c
    if np.any(counts < 0):
        # the count changes only where a pole crosses: across a candidate gain where no
        # pole's real part changes sign (Newton step), an undecided interval takes its
        # neighbour's count
        passable = []
        for k in ks:
            kp = k / (1.0 + k * d)
            crossing = (k_ill is not None and k == k_ill) or _axis_check(
                A0, A1, kp, max(abs(kp), 1.0), newton_only=True
            )[0]
            passable.append(not crossing)
        counts = _fill_undecided(counts, passable)
    cg, cf, cc = [], [], []
    for j, k in enumerate(ks):
        change = counts[j + 1] - counts[j]
        if k_ill is not None and k == k_ill:
            on, freq = True, (np.pi / dt if dt else np.inf)
        else:
            kp = k / (1.0 + k * d)
            on, _, wc = _axis_check(A0, A1, kp, max(abs(kp), 1.0))
            freq = float(_wc_to_w(wc, dt)) if (dt and on) else wc
        if on or change != 0:
            cg.append(k)
            cf.append(freq if on else np.nan)
            cc.append(change)
    cg, cf, cc = np.asarray(cg, float), np.asarray(cf, float), np.asarray(cc, int)
    i1 = int(np.searchsorted(edges, 1.0, side="right") - 1)
    if counts[i1] < 0:
        raise SolverFailure(
            f"cannot decide the unstable count for k in ({edges[i1]:.9g}, "
            f"{edges[i1 + 1]:.9g}), the nominal gain's interval: a pole is within rounding "
            "of the stability boundary throughout",
            status="marginal",
        )
    nominal_is_edge = bool(np.any(np.isclose(ks, 1.0, rtol=_MERGE_TOL, atol=0)))
    stable = bool(counts[i1] == 0 and not nominal_is_edge)
    bounded = []
    if stable:
        lo_i, hi_i = i1, i1
        while lo_i > 0 and counts[lo_i - 1] == counts[i1]:
            lo_i -= 1
        while hi_i < counts.size - 1 and counts[hi_i + 1] == counts[i1]:
            hi_i += 1
        k_down, k_up = float(edges[lo_i]), float(edges[hi_i + 1])
        # an undecided interval next to the stable stretch: the margin reaches at least to
        # its edge (a bound, said so), e.g. a gain beyond 1e4 where A - k B C is rounding
        if lo_i > 0 and counts[lo_i - 1] < 0:
            bounded.append(f"gain may drop at least to {k_down:.6g} (below: undecided)")
        if hi_i < counts.size - 1 and counts[hi_i + 1] < 0:
            bounded.append(f"gain may rise at least to {k_up:.6g} (above: undecided)")
    else:
        k_down = k_up = 1.0

    def freq_at(k):
        if k in (0.0, 1.0) or np.isinf(k):
            return np.nan
        j = np.flatnonzero(cg == k)
        return float(cf[j[0]]) if j.size else np.nan

    with np.errstate(divide="ignore"):
        down_db = float(-20 * np.log10(k_down)) + 0.0 if k_down > 0 else np.inf  # no -0.0
        up_db = float(20 * np.log10(k_up)) if np.isfinite(k_up) else np.inf
    return GainMargins(
        stable=stable,
        k_down=k_down,
        k_up=k_up,
        gain_margin_down_db=down_db,
        gain_margin_up_db=up_db,
        w_down=freq_at(k_down) if stable else np.nan,
        w_up=freq_at(k_up) if stable else np.nan,
        crossing_gains=cg,
        crossing_frequencies=cf,
        crossing_changes=cc,
        interval_edges=edges,
        interval_unstable=counts,
        n_deflated=n_defl,
        dt=dt,
        method=(
            "exact: closed-loop poles of A - kappa B C, kappa = k/(1 + k D), reach the axis "
            "where the n-pencil or the bialternate pencil in kappa is singular; unstable count "
            "checked inside each k interval"
            + ("; discrete loop via the bilinear map, counts on the unit circle" if dt else "")
            + "".join(f"; {b}" for b in bounded)
        ),
        bound="lower bound" if bounded else "exact",
        elapsed_s=time.perf_counter() - t0,
    )


# ============================================================================================
# 4. phase and delay margins at the exact gain crossovers
# ============================================================================================


@short_repr
@dataclass(frozen=True)
class PhaseMargins:
    """Phase and delay margins of a SISO loop (see :func:`phase_margins`).

    Attributes
    ----------
    crossover_frequencies : ndarray
        Every w > 0 with ``|L(jw)| = 1`` (rad/s), sorted.
    phase_margins_deg : ndarray
        ``angle L + 180 deg`` wrapped to (-180, 180] at each.
    delay_margins_s : ndarray
        Smallest extra loop delay that puts L through -1 at each crossover:
        ``mod(angle L + pi, 2 pi)/w`` (s).
    phase_margin_deg, w_phase : float
        The margin of smallest magnitude and its crossover (inf, nan when none).
    delay_margin_s, w_delay : float
        Smallest delay margin and its crossover (inf, nan when none).
    dt : float
    method, bound : str
    elapsed_s : float

    Notes
    -----
    The margins mean something only when the nominal closed loop is stable (check with
    :func:`gain_margins`). For a sampled loop the delay margin is in seconds of a
    continuous delay e^{-jw tau} evaluated below Nyquist.
    """

    crossover_frequencies: np.ndarray
    phase_margins_deg: np.ndarray
    delay_margins_s: np.ndarray
    phase_margin_deg: float
    w_phase: float
    delay_margin_s: float
    w_delay: float
    dt: float
    method: str
    bound: str
    elapsed_s: float


def _loop_at(A, B, C, D, w, dt):
    return _freqresp(A, B, C, D, w, dt)[:, 0, 0]


@blas1
def phase_margins(A, B, C, D, dt: float = 0.0) -> PhaseMargins:
    """Phase and delay margins at the exact gain crossovers of a SISO loop L = (A, B, C, D).

    The frequencies with ``|L(jw)| = 1`` are the imaginary eigenvalues of the Hamiltonian of
    L with gamma = 1 (the pencil of :func:`hinf_norm`; L may be unstable); each is checked by
    evaluating ``|L|`` (kept when within 1e-6 of 1) and polished by Brent's method on
    ``log|L|``. Discrete loops through the bilinear map.

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import phase_margins
    >>> # L = 1/(s (s + 1)): |L| = 1 at w = 0.786, PM = 51.8 deg
    >>> p = phase_margins([[0.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    >>> round(p.w_phase, 4), round(p.phase_margin_deg, 2), round(p.delay_margin_s, 4)
    (0.7862, 51.83, 1.1506)
    """
    t0 = time.perf_counter()
    A, B, C, D, dt = _system(A, B, C, D, dt)
    _siso(B, C, "phase_margins")
    A, B, C = _deflate_decoupled(A, B, C, 1.0 if dt else 0.0)
    Ac, Bc, Cc, Dc = bilinear_to_continuous(A, B, C, D, dt) if dt else (A, B, C, D)
    Ab, Bb, Cb = _balance_ss(Ac, Bc, Cc)
    wc = _imag_freqs(_ham_eigs(Ab, Bb, Cb, Dc, 1.0))
    wc = wc[wc > 0]
    w = _wc_to_w(wc, dt) if dt else wc
    ws = []
    for x in w:
        f = lambda v: np.log(np.abs(_loop_at(A, B, C, D, [v], dt)[0]))  # noqa: E731
        fx = f(x)
        if not np.isfinite(fx) or abs(fx) > 1e-6:
            continue
        a, b = x * (1 - 1e-7), x * (1 + 1e-7)
        if dt:
            b = min(b, np.pi / dt)
        fa, fb = f(a), f(b)
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            x = brentq(f, a, b, xtol=1e-15 * x)
        ws.append(x)
    ws = np.unique(np.asarray(ws, float))
    if ws.size:
        ang = np.angle(_loop_at(A, B, C, D, ws, dt))
        pm = np.degrees((ang + 2 * np.pi) % (2 * np.pi) - np.pi)
        pm = np.where(pm <= -180.0, pm + 360.0, pm)
        tau = ((ang + np.pi) % (2 * np.pi)) / ws
        k = int(np.argmin(np.abs(pm)))
        j = int(np.argmin(tau))
        pmk, wpk, tj, wj = float(pm[k]), float(ws[k]), float(tau[j]), float(ws[j])
    else:
        pm = tau = np.zeros(0)
        pmk, wpk, tj, wj = np.inf, np.nan, np.inf, np.nan
    return PhaseMargins(
        crossover_frequencies=ws,
        phase_margins_deg=np.asarray(pm, float),
        delay_margins_s=np.asarray(tau, float),
        phase_margin_deg=pmk,
        w_phase=wpk,
        delay_margin_s=tj,
        w_delay=wj,
        dt=dt,
        method=(
            "exact: gain crossovers as the imaginary eigenvalues of the Hamiltonian of L at "
            "gamma = 1, each polished on log|L|" + ("; bilinear map" if dt else "")
        ),
        bound="exact",
        elapsed_s=time.perf_counter() - t0,
    )
