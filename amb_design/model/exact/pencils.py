"""Roots of pencils affine in a parameter: where an eigenvalue of ``A0 + p A1`` reaches the
imaginary axis (a real eigenvalue through 0: the n x n pencil; a pair ``+-jw``: the bialternate
pencil), the axis check of a candidate and the unstable count of a matrix. Shared by the speed
certificate (p = speed) and the gain margins (p = loop gain)."""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg as sla

from ...errors import SolverFailure
from ..blas import blas1
from ._checks import _square

__all__ = ["bialternate_sum"]

_EPS = np.finfo(float).eps
#: A generalized eigenvalue W of a pencil is a real candidate when |Im W| <= this times
#: max(|W|, range width). Generous on purpose: a spurious candidate costs one eigenvalue
#: check and cannot change a verdict (the counts between candidates decide), while a missed
#: one could; a double (tangent) root is perturbed to about sqrt(eps) ~ 1.5e-8 relative.
_REAL_TOL = 1e-4
#: A candidate is a true axis crossing when one Newton step on the real part of an
#: eigenvalue moves it by less than this times max(|p|, range width): the generalized
#: eigenvalues are accurate to ~1e-10 relative, a spurious pair (lambda, -lambda) off the axis
#: is a finite distance away.
_NEWTON_TOL = 1e-6
#: Candidates closer than this (relative) are one: they are accurate to ~1e-10 relative, so
#: an interval narrower than this between them has no trustworthy interior point.
_MERGE_TOL = 1e-9

# ============================================================================================
# linear algebra helpers
# ============================================================================================


@functools.lru_cache(maxsize=16)
def _pair_index(n: int):
    """Index pairs (p, q), p > q, of the basis e_p ^ e_q of the exterior square, a lookup
    K[i, j] = index of e_max(i,j) ^ e_min(i,j), the sign of e_i ^ e_j in that basis, and the
    scatter pattern of :func:`bialternate_sum` (a pure function of n, cached read-only)."""
    p, q = np.tril_indices(n, -1)
    m = p.size
    K = np.zeros((n, n), dtype=int)
    K[p, q] = np.arange(m)
    K[q, p] = np.arange(m)
    sgn = np.sign(np.subtract.outer(np.arange(n), np.arange(n))).astype(float)
    col = np.repeat(np.arange(m), n)
    k = np.tile(np.arange(n), m)
    r, s = np.repeat(p, n), np.repeat(q, n)
    s1 = k != s  # (A e_r) ^ e_s = sum_k a_kr e_k ^ e_s
    s2 = k != r  # e_r ^ (A e_s) = sum_k a_ks e_r ^ e_k
    pat = (
        (K[k[s1], s[s1]], col[s1], sgn[k[s1], s[s1]], k[s1], r[s1]),
        (K[r[s2], k[s2]], col[s2], sgn[r[s2], k[s2]], k[s2], s[s2]),
    )
    for a in (p, q, K, sgn, *pat[0], *pat[1]):
        a.setflags(write=False)
    return p, q, K, sgn, pat


@blas1
def bialternate_sum(A) -> np.ndarray:
    """The bialternate product ``2A (.) I`` (``A (x) I + I (x) A`` on the exterior square).

    Its eigenvalues are ``lambda_i + lambda_j`` for ``i < j``, so it is singular exactly when
    two eigenvalues of ``A`` sum to zero (a pair ``+-jw`` on the imaginary axis, or a real
    pair ``+-a``). Linear in ``A``. Size ``n(n-1)/2``, basis ``e_p ^ e_q`` with ``p > q`` in
    the order of :func:`numpy.tril_indices` ``(n, -1)``.

    Parameters
    ----------
    A : (n, n) array_like

    Returns
    -------
    ndarray, shape (n(n-1)/2, n(n-1)/2)

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import bialternate_sum
    >>> A = np.diag([-1.0, -2.0, -4.0])
    >>> np.sort(np.linalg.eigvals(bialternate_sum(A)).real)
    array([-6., -5., -3.])
    """
    A = _square(A, "A")
    n = A.shape[0]
    if n < 2:
        return np.zeros((0, 0))
    p, *_, pat = _pair_index(n)
    M = np.zeros((p.size, p.size))
    # each of the two sums hits distinct entries, so plain fancy-index accumulation is exact
    for rows, cols, sg, i, j in pat:
        M[rows, cols] += sg * A[i, j]
    return M


def _wedge_factors(U: np.ndarray, V: np.ndarray):
    """Factor ``2 (U V^T) (.) I = P Q^T`` with P, Q of width ``r n`` (r = columns of U).

    ``(u v^T) ^ I + I ^ (u v^T)`` maps ``x ^ y`` to ``u ^ iota_v(x ^ y)`` where
    ``iota_v(x ^ y) = (v.x) y - (v.y) x``: P stacks the maps ``y -> u ^ y``, Q^T the
    contractions ``iota_v``.
    """
    n, r = U.shape
    p, q, K, sgn, _ = _pair_index(n)
    m = p.size
    P = np.zeros((m, r * n))
    Qt = np.zeros((r * n, m))
    i, j = np.nonzero(~np.eye(n, dtype=bool))
    cols = np.arange(m)
    for t in range(r):
        u, v = U[:, t], V[:, t]
        # column j of W_u: u ^ e_j = sum_{i != j} u_i sgn(i, j) e_max ^ e_min
        P[K[i, j], t * n + j] = sgn[i, j] * u[i]
        # iota_v(e_p ^ e_q) = v_p e_q - v_q e_p
        Qt[t * n + q, cols] = v[p]
        Qt[t * n + p, cols] = -v[q]
    return P, Qt


def _balance_T(A0: np.ndarray, A1: np.ndarray, w_ref: float) -> np.ndarray:
    """Diagonal power-of-two similarity T balancing |A0| + |w_ref A1| (exact in floating
    point; the same T for both matrices keeps the family affine)."""
    _, (T, _) = sla.matrix_balance(
        np.abs(A0) + abs(w_ref) * np.abs(A1), permute=False, separate=True
    )
    return T


def _balance(A0: np.ndarray, A1: np.ndarray, w_ref: float):
    """T^-1 A0 T, T^-1 A1 T with T from :func:`_balance_T`."""
    T = _balance_T(A0, A1, w_ref)
    return A0 * T[None, :] / T[:, None], A1 * T[None, :] / T[:, None]


def _deflate_structural_zeros(A0, A1, w_ref: float, zero_tol: float):
    """Remove the eigenvalues that are 0 for every W: the common right null space of (A0, A1)
    (columns nothing depends on: a free base attitude) and the common left null space (a
    quantity nothing changes), repeated until none is left (chains of them).

    With an orthonormal basis [Q, N] of the state space and A(W) N = 0 for all W,
    ``[Q N]^T A(W) [Q N]`` is block lower triangular with a zero block for N: the other
    eigenvalues are those of ``Q^T A(W) Q``, still affine in W. Likewise on the left.
    """
    s = max(abs(w_ref), 1.0)
    k = 0
    while A0.shape[0]:
        X = np.vstack([A0, s * A1])
        _, sv, Vt = np.linalg.svd(X)
        null = sv <= zero_tol * sv[0] if sv[0] > 0 else np.ones(sv.size, bool)
        if np.any(null):
            Q = Vt[~null].T
            A0, A1, k = Q.T @ A0 @ Q, Q.T @ A1 @ Q, k + int(null.sum())
            continue
        X = np.hstack([A0, s * A1])
        U, sv, _ = np.linalg.svd(X, full_matrices=False)
        null = sv <= zero_tol * sv[0]
        if np.any(null):
            Q = U[:, ~null]
            A0, A1, k = Q.T @ A0 @ Q, Q.T @ A1 @ Q, k + int(null.sum())
            continue
        break
    return A0, A1, k


def _low_rank(A1: np.ndarray, atol: float):
    """A1 = U V^T, dropping singular values <= atol (a perturbation below rounding)."""
    Us, sv, Vt = np.linalg.svd(A1)
    r = int(np.sum(sv > atol))
    return Us[:, :r] * sv[:r], Vt[:r].T


def _shift_invert_roots(Ms: np.ndarray, P: np.ndarray, Qt: np.ndarray, shift: float):
    """Roots p of det(Ms + (p - shift) P Qt) = 0 from the eigenvalues mu of Qt Ms^-1 P:
    p = shift - 1/mu. Returns (roots, rcond of Ms)."""
    lu, piv, info = sla.lapack.dgetrf(Ms)
    if info != 0:
        return None, 0.0
    anorm = np.abs(Ms).sum(axis=0).max()
    rcond, _ = sla.lapack.dgecon(lu, anorm, norm="1")
    X = sla.lu_solve((lu, piv), P)
    mu = np.linalg.eigvals(Qt @ X)
    mu = mu[np.abs(mu) > 0]
    return shift - 1.0 / mu, float(rcond)


def _affine_roots(A0, A1, U, V, shifts, method: str) -> np.ndarray:
    """All finite generalized eigenvalues p of the two pencils of A0 + p A1 (complex)."""
    n = A0.shape[0]
    if n == 0:
        return np.zeros(0, complex)
    m = n * (n - 1) // 2
    r = U.shape[1]
    if r == 0:
        return np.zeros(0, complex)
    out = []
    lowrank = method == "lowrank" or (method == "auto" and r * n <= m // 2 and r <= n // 2)
    if lowrank:
        P2, Q2t = _wedge_factors(U, V) if n >= 2 else (None, None)
        for part in ("real", "pair"):
            if part == "pair" and n < 2:
                continue
            best = None
            for w in shifts:
                As = A0 + w * A1
                if part == "real":
                    roots, rc = _shift_invert_roots(As, U, V.T, w)
                else:
                    roots, rc = _shift_invert_roots(bialternate_sum(As), P2, Q2t, w)
                if roots is not None and (best is None or rc > best[1]):
                    best = (roots, rc)
                if rc > 1e-10:  # conditioned enough; otherwise try the next shift, keep the best
                    break
            if best is None or best[1] <= 1e3 * _EPS:
                # every shift (nearly) singular: a structural zero the deflation did not see
                what = "A(p)" if part == "real" else "the bialternate product of A(p)"
                raise SolverFailure(
                    f"affine pencil: {what} is singular at every trial shift p = "
                    f"{np.round(shifts, 6).tolist()}: an eigenvalue (pair) on the axis for every "
                    "p that is not a structural zero (no constant null vector)",
                    status="singular pencil",
                )
            out.append(best[0])
    else:
        w = sla.eig(A0, -A1, right=False)
        out.append(w[np.isfinite(w)])
        if n >= 2:
            w = sla.eig(bialternate_sum(A0), -bialternate_sum(A1), right=False)
            out.append(w[np.isfinite(w)])
    return np.concatenate(out) if out else np.zeros(0, complex)


def _real_candidates(roots, lo, hi, scale) -> np.ndarray:
    roots = roots[np.isfinite(roots)]
    keep = np.abs(roots.imag) <= _REAL_TOL * np.maximum(np.abs(roots.real), scale)
    c = roots.real[keep]
    c = c[(c >= lo - _REAL_TOL * scale) & (c <= hi + _REAL_TOL * scale)]
    c = np.clip(c, lo, hi) if np.isfinite(lo) and np.isfinite(hi) else c
    c = np.sort(c)
    if c.size:  # merge duplicates (both pencils, conjugate pairs)
        keep = np.r_[True, np.diff(c) > _MERGE_TOL * np.maximum(np.abs(c[1:]), scale)]
        c = c[keep]
    return c


def _axis_check(A0, A1, p: float, scale: float, newton_only: bool = False):
    """Is there an eigenvalue of A0 + p A1 on the imaginary axis at p (to tolerance)?

    Returns (on_axis, p_refined, frequency). On the axis when a Newton step on Re(lambda)
    (derivative y^H A1 x / y^H x) moves p by <= _NEWTON_TOL * max(|p|, scale), or
    |Re lambda| is within 100x its rounding level n eps ||A|| kappa(lambda) (not with
    ``newton_only``: then only an eigenvalue whose real part changes sign at p counts).
    """
    A = A0 + p * A1
    lam, vl, vr = sla.eig(A, left=True, right=True)
    num = np.einsum("ij,ik,kj->j", vl.conj(), A1, vr)
    den = np.einsum("ij,ij->j", vl.conj(), vr)
    with np.errstate(divide="ignore", invalid="ignore"):
        dlam = num / den
        step = -lam.real / dlam.real
        kappa = 1.0 / np.abs(den)  # vl, vr have unit norm
    noise = A.shape[0] * _EPS * np.linalg.norm(A) * kappa
    ok_newton = np.abs(step) <= _NEWTON_TOL * max(abs(p), scale)
    ok_noise = np.abs(lam.real) <= 100 * noise
    ok = ok_newton if newton_only else ok_newton | ok_noise
    if not np.any(ok):
        return False, p, np.nan
    i = np.flatnonzero(ok)[np.argmin(np.abs(lam.real[ok]))]
    p_ref = p + step[i] if ok_newton[i] and np.isfinite(step[i]) else p
    return True, float(p_ref), float(abs(lam[i].imag))


def _fill_undecided(counts: np.ndarray, passable) -> np.ndarray:
    """Undecided interval counts (-1) from a decided neighbour: the unstable count changes
    only where an eigenvalue crosses the axis, so across an edge ``passable[e]`` (edge ``e``
    between intervals ``e`` and ``e + 1`` is no crossing) it stays the same. Returns a copy;
    intervals no decided neighbour reaches keep -1."""
    counts = np.array(counts, copy=True)
    changed = True
    while changed and np.any(counts < 0):
        changed = False
        for i in np.flatnonzero(counts < 0):
            for j, e in ((i - 1, i - 1), (i + 1, i)):
                if 0 <= j < counts.size and counts[j] >= 0 and passable[e]:
                    counts[i], changed = counts[j], True
                    break
    return counts


def _count_unstable(A: np.ndarray):
    """(number of eigenvalues with Re > 0, min |Re|, rounding level n eps ||A||)."""
    lam = np.linalg.eigvals(A)
    return (
        int(np.sum(lam.real > 0)),
        float(np.min(np.abs(lam.real))),
        (A.shape[0] * _EPS * np.linalg.norm(A)),
    )
