"""Multiloop disk margin: a proved lower bound (constant-D scaled H-infinity norm) and an upper
bound from a destabilizing perturbation."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from ..._repr import short_repr
from ...errors import InputError
from ..blas import blas1
from ._checks import _system
from .hinf import (
    _balance_ss,
    _freqresp,
    _hinf_core,
    _require_stable,
    _smax,
    _wc_to_w,
    bilinear_to_continuous,
)

__all__ = ["MultiloopDiskMargin", "multiloop_disk_margin"]

# ============================================================================================
# 5. multiloop disk margin: proved lower bound, counterexample upper bound
# ============================================================================================


def _mu_lower_phases(Mk: np.ndarray, th: np.ndarray, iters: int = 60):
    """Maximize rho(diag(e^{j th}) M) over the phases th, for a stack of matrices at once.

    At a maximum of |lambda| the products conj(y_i) x_i of the left and right eigenvectors of
    the dominant eigenvalue share one phase (d|lambda|/d th_i = -|lambda| Im(conj(y_i) x_i /
    y^H x)); each step rotates th_i by minus that phase (the scalar-block power iteration),
    halving the step whenever rho would drop. Returns (rho, th) per matrix: rho is a lower
    bound on mu at each, attained by the returned phases.
    """
    F, p, _ = Mk.shape
    th = np.array(th, float)

    def ev(t, Mx):
        n_ = Mx.shape[0]
        QM = np.exp(1j * t)[:, :, None] * Mx
        w, X = np.linalg.eig(QM)
        k = np.argmax(np.abs(w), axis=1)
        r = np.abs(w[np.arange(n_), k])
        with np.errstate(all="ignore"):
            try:
                Yh = np.linalg.inv(X)
            except np.linalg.LinAlgError:
                return r, np.zeros((n_, p))
        xk = X[np.arange(n_), :, k]
        yk = Yh[np.arange(n_), k, :]
        phi = np.angle(yk * xk)
        phi = np.where(np.isfinite(phi), phi, 0.0)
        return r, phi

    rho, phi = ev(th, Mk)
    step = np.ones(F)
    for _ in range(iters):
        act = (step >= 1e-6) & (np.max(np.abs(phi), axis=1) > 1e-10)
        if not np.any(act):
            break
        t_new = th[act] - step[act, None] * phi[act]
        r_new, phi_new = ev(t_new, Mk[act])
        up = r_new >= rho[act]
        ia = np.flatnonzero(act)
        iu = ia[up]
        th[iu], rho[iu], phi[iu] = t_new[up], r_new[up], phi_new[up]
        step[ia] = np.where(up, np.minimum(1.0, 2 * step[ia]), 0.5 * step[ia])
    return rho, th


@short_repr
@dataclass(frozen=True)
class MultiloopDiskMargin:
    """Bounds on the multiloop disk margin of a square loop (see :func:`multiloop_disk_margin`).

    Attributes
    ----------
    alpha_lower : float
        PROVED: the loop is stable for every simultaneous, independent complex perturbation
        ``delta_i`` of the skewed disk in each channel with ``|delta_i| < alpha_lower``.
        ``1/||Dsc M Dsc^-1||_inf`` (the Hamiltonian's upper bound) with ``M = S + (skew-1)/2 I``.
    alpha_upper : float
        From a COUNTEREXAMPLE: the perturbation ``perturbation`` (``|delta_i| = alpha_upper``)
        puts a closed-loop pole at ``j frequency_upper``; the true margin is <= alpha_upper.
    alpha_unscaled : float
        ``1/||M||_inf`` (no scaling), a weaker proved lower bound.
    scaling : ndarray
        The constant diagonal scaling ``Dsc`` used (first entry 1).
    frequency_lower : float
        Peak frequency of the scaled norm (rad/s).
    frequency_upper : float
        Frequency of the counterexample (rad/s).
    perturbation : ndarray (complex)
        The destabilizing ``delta_i``: ``det(I - diag(delta) M(j w)) = 0``.
    loop_multipliers : ndarray (complex)
        The same as loop gain/phase factors
        ``f_i = (1 + (1 - skew)/2 delta_i) / (1 - (1 + skew)/2 delta_i)``:
        ``det(I + L(jw) diag(f)) = 0``.
    skew : float
    method, bound : str
    elapsed_s : float
    """

    alpha_lower: float
    alpha_upper: float
    alpha_unscaled: float
    scaling: np.ndarray
    frequency_lower: float
    frequency_upper: float
    perturbation: np.ndarray
    loop_multipliers: np.ndarray
    skew: float
    method: str
    bound: str
    elapsed_s: float


@blas1
def multiloop_disk_margin(
    A,
    B,
    C,
    D,
    dt: float = 0.0,
    *,
    skew: float = 0.0,
    rtol: float = 1e-7,
    n_grid: int = 300,
    seed: int = 0,
) -> MultiloopDiskMargin:
    """Lower (proved) and upper (counterexample) bounds on the multiloop disk margin.

    For the square sensitivity ``S = (A, B, C, D)`` (inputs ``d_sensor_*``, outputs
    ``sensor_*``) and ``M = S + (skew - 1)/2 I``: the loop is stable for all diagonal
    ``Delta``, ``|delta_i| < alpha``, iff ``mu(M(jw)) < 1/alpha`` at every w (Seiler et al.).

    * Upper bound on mu: for any constant positive diagonal Dsc,
      ``mu(M(jw)) <= sigma_max(Dsc M(jw) Dsc^-1)`` at every w, so
      ``sup_w mu <= ||Dsc M Dsc^-1||_inf`` (Hamiltonian, all frequencies). The free ratios of
      Dsc are optimized (Nelder-Mead on log-scales; the objective is convex in them): first on
      a frequency grid (cheap, only to choose Dsc), then on the exact norm. Any Dsc gives a
      valid bound; ``alpha_lower = 1/upper`` is proved.
    * Lower bound on mu: ``rho(Q M(jw)) <= mu`` for every diagonal unitary Q, with equality
      for the best Q (Packard-Doyle). Maximized over the phases and w from the worst
      frequencies found; the maximizer gives ``Delta = Q/lambda``, an actual destabilizing
      perturbation, so ``alpha_upper = 1/rho`` is an upper bound on the margin.

    Parameters
    ----------
    A, B, C, D : array_like
        Square sensitivity (p x p, p >= 2), stable.
    dt : float
        0 for continuous, else the sampling period (s).
    skew : float
        Disk skew (0 balanced).
    rtol : float
        Tolerance of each H-infinity evaluation.
    n_grid : int
        Frequencies used to choose Dsc and to seed the counterexample search (not for any
        bound).
    seed : int
        Random phases of the counterexample search.

    Returns
    -------
    MultiloopDiskMargin

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import multiloop_disk_margin
    >>> # two decoupled loops L = 2/s: each alone alpha = 2, so jointly too
    >>> A = -2 * np.eye(2); B = np.eye(2); C = -2 * np.eye(2); D = np.eye(2)
    >>> r = multiloop_disk_margin(A, B, C, D)
    >>> round(r.alpha_lower, 6), round(r.alpha_upper, 6)
    (2.0, 2.0)
    """
    t0 = time.perf_counter()
    A, B, C, D, dt = _system(A, B, C, D, dt)
    p = D.shape[0]
    if D.shape != (p, p) or p < 2:
        raise InputError("D", f"expected a square p x p sensitivity, p >= 2; got {D.shape}")
    if not np.isfinite(skew):
        raise InputError("skew", f"expected a finite skew; got {skew!r}")
    if int(n_grid) != n_grid or n_grid < 10:
        raise InputError("n_grid", f"expected an integer >= 10; got {n_grid!r}")
    rng = np.random.default_rng(seed)
    Dm = D + 0.5 * (skew - 1.0) * np.eye(p)
    As, Bs, Cs = _require_stable(A, B, C, dt)
    # continuous equivalent for all Hamiltonian work (frequency mapped back at the end)
    if dt:
        Ac, Bc, Cc, Dc = bilinear_to_continuous(As, Bs, Cs, Dm, dt)
    else:
        Ac, Bc, Cc, Dc = As, Bs, Cs, Dm
    Ac, Bc, Cc = _balance_ss(Ac, Bc, Cc)

    def scaled_norm(x, polish=False):
        """||Dsc M Dsc^-1||_inf: realization (A, B Dsc^-1, Dsc C, Dsc D Dsc^-1)."""
        d = np.exp(np.r_[0.0, x])
        lb, ub, w, _ = _hinf_core(
            Ac,
            Bc / d[None, :],
            Cc * d[:, None],
            Dc * d[:, None] / d[None, :],
            rtol,
            polish=polish,
        )
        return lb, ub, w

    _, ub0, w0 = scaled_norm(np.zeros(p - 1), polish=True)
    # frequency grid (continuous-equivalent) to choose Dsc and seed the search; no bound
    # comes from it
    lam = np.linalg.eigvals(Ac)
    mags = np.abs(lam[np.abs(lam) > 0])
    wmin = max(mags.min() / 10, 1e-6) if mags.size else 1e-3
    wmax = mags.max() * 10 if mags.size else 1e3
    grid = np.r_[0.0, np.geomspace(wmin, wmax, int(n_grid)), np.abs(lam.imag)]
    if np.isfinite(w0):
        grid = np.r_[grid, w0]
    grid = np.unique(grid)
    Mg = _freqresp(Ac, Bc, Cc, Dc, grid)

    def scaled_sv(x, Mk):
        d = np.exp(np.r_[0.0, x])
        return _smax(Mk * d[None, :, None] / d[None, None, :])

    def active(x):
        """The frequencies that can set the scaled peak near x: the 24 highest grid values
        and every local maximum (the surrogate's max over them chooses Dsc)."""
        v = scaled_sv(x, Mg)
        loc = np.flatnonzero(np.r_[True, v[1:] >= v[:-1]] & np.r_[v[:-1] >= v[1:], True])
        top = np.argsort(-v)[:24]
        return np.unique(np.r_[top, loc[np.argsort(-v[loc])][:24]])

    best = (ub0, np.zeros(p - 1), w0)
    x = best[1]
    for _ in range(4):
        Mk = Mg[active(x)]
        res = minimize(
            lambda y, Mk=Mk: float(np.max(scaled_sv(y, Mk))),
            x,
            method="Nelder-Mead",
            options={"xatol": 1e-4, "fatol": 1e-7 * best[0], "maxiter": 300 * p},
        )
        x = res.x
        _, ub, w = scaled_norm(x)
        if ub < best[0]:
            best = (ub, x, w)
        if res.fun >= ub * (1 - 1e-6) or not np.isfinite(w):
            break  # the grid already sees the exact peak at this scaling
        grid = np.r_[grid, w]
        Mg = np.concatenate([Mg, _freqresp(Ac, Bc, Cc, Dc, [w])])
    # a short polish on the exact norm (convex in the log-scales)
    res = minimize(
        lambda y: scaled_norm(y)[1],
        best[1],
        method="Nelder-Mead",
        options={"xatol": 1e-3, "fatol": 1e-6 * best[0], "maxiter": 15 * p},
    )
    if res.fun < best[0]:
        best = (float(res.fun), res.x, None)
    _, mu_up, w_up = scaled_norm(best[1], polish=True)
    xs = best[1]
    dsc = np.exp(np.r_[0.0, xs])

    # ---- counterexample: maximize rho(diag(e^{j th}) M(j w)) over th and w
    def M_at(wc):
        return _freqresp(Ac, Bc, Cc, Dc, [wc])[0]

    # mu(w) <= sigma_max(Dsc M Dsc^-1)(w): visit the grid in decreasing order of that upper
    # bound, 16 frequencies at a time, until no frequency left can beat the best found
    ubg = _smax(Mg * dsc[None, :, None] / dsc[None, None, :])
    order = np.argsort(-ubg)
    best_lo = (-np.inf, None, None, None)
    for b0 in range(0, order.size, 16):
        idx = order[b0 : b0 + 16]
        if ubg[idx[0]] <= best_lo[0]:
            break
        for st in range(3):
            th0 = np.zeros((idx.size, p)) if st == 0 else rng.uniform(-np.pi, np.pi, (idx.size, p))
            rho, th = _mu_lower_phases(Mg[idx], th0)
            k = int(np.argmax(rho))
            if rho[k] > best_lo[0]:
                best_lo = (float(rho[k]), th[k], float(grid[idx[k]]), int(idx[k]))
    mu_lo, th, wb, k = best_lo
    # polish the frequency between the neighbouring grid points (phases re-aligned each time)
    lo_w, hi_w = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    if hi_w > lo_w:
        memo = {}

        def neg_rho(w):
            r_, t_ = _mu_lower_phases(M_at(w)[None], th[None], iters=30)
            memo[w] = (float(r_[0]), t_[0])
            return -float(r_[0])

        res = minimize_scalar(
            neg_rho, bounds=(lo_w, hi_w), method="bounded", options={"xatol": 1e-10 * hi_w}
        )
        if res.x in memo and memo[res.x][0] > mu_lo:
            mu_lo, th, wb = memo[res.x][0], memo[res.x][1], float(res.x)
    th = th - th[0]
    q = np.exp(1j * th)
    Mw = M_at(wb)
    ev = np.linalg.eigvals(q[:, None] * Mw)
    lam_star = ev[np.argmax(np.abs(ev))]
    delta = q / lam_star
    f = (1 + 0.5 * (1 - skew) * delta) / (1 - 0.5 * (1 + skew) * delta)
    w_lower_phys = w_up if not dt else (np.pi / dt if not np.isfinite(w_up) else _wc_to_w(w_up, dt))
    w_upper_phys = float(_wc_to_w(wb, dt)) if dt else float(wb)
    return MultiloopDiskMargin(
        alpha_lower=1.0 / mu_up,
        alpha_upper=float(1.0 / mu_lo),
        alpha_unscaled=1.0 / ub0,
        scaling=dsc,
        frequency_lower=float(w_lower_phys),
        frequency_upper=w_upper_phys,
        perturbation=delta,
        loop_multipliers=f,
        skew=float(skew),
        method=(
            "alpha_lower proved: 1/||Dsc (S + (skew-1)/2 I) Dsc^-1||_inf over all frequencies "
            "(Hamiltonian upper bound, constant diagonal scaling); alpha_upper from a "
            "destabilizing diagonal perturbation (max over phases and frequency of "
            "rho(Q M(jw)))"
        ),
        bound="lower bound (alpha_lower, proved); upper bound (alpha_upper, counterexample)",
        elapsed_s=time.perf_counter() - t0,
    )
