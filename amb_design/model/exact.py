"""Exact stability and robustness numbers, as pure functions of matrices.

Every routine here takes state-space matrices (SI units: rad/s for speeds and frequencies, s
for sampling periods) and returns a frozen dataclass that says what it proves: ``method``
names the mathematics, ``bound`` says whether the number is ``"exact"`` (to a stated
tolerance, over the whole continuous speed range or all frequencies), a ``"lower bound"`` or
an ``"upper bound"`` (a search). Nothing here knows about designs: the module imports only
numpy, scipy and :mod:`amb_design.errors`.

Speed (continuous loop, ``A(W) = A0 + W A1``)
    :func:`speed_certificate` - every speed in ``[w_lo, w_hi]`` where an eigenvalue reaches
    the imaginary axis, as generalized eigenvalues of two pencils affine in ``W``: the
    ``n x n`` pencil ``(A0, -A1)`` (a real eigenvalue through 0) and the bialternate pencil
    ``(2 A0 (.) I, -2 A1 (.) I)`` of size ``n(n-1)/2`` (a pair ``+-jw``), then one eigenvalue
    count inside each interval between consecutive candidates. A certificate, not a sample.
Speed (sampled loop)
    :func:`sampled_speed_search` - the spectral radius on a grid, every sign change of
    ``rho - 1`` and every local maximum refined. A search: an instability found is certain,
    none found is not a proof.
Frequency
    :func:`hinf_norm` (two-step Hamiltonian method of Boyd-Balakrishnan and
    Bruinsma-Steinbuch, continuous or discrete), :func:`peak_sensitivity`,
    :func:`disk_margin` (SISO, any skew), :func:`multiloop_disk_margin` (a proved lower bound
    from a constant-D upper bound on mu over all frequencies, and an upper bound from a
    destabilizing diagonal perturbation).
Loop gain and phase
    :func:`gain_margins` (both sides, as the loop gains ``k`` at which a closed-loop pole reaches
    the stability boundary: an eigenvalue problem affine in ``k``), :func:`phase_margins`
    (phase and delay margins at the exact gain crossovers, the imaginary eigenvalues of the
    Hamiltonian of ``L`` with ``gamma = 1``), :func:`loop_from_sensitivity`.

References: Govaerts, *Numerical methods for bifurcations of dynamical equilibria*, SIAM 2000,
ch. 4 (bialternate product); Boyd, Balakrishnan, Syst. Control Lett. 15 (1990) and Bruinsma,
Steinbuch, Syst. Control Lett. 14 (1990) (H-infinity norm); Seiler, Packard, Gahinet, IEEE
Control Syst. Mag. 40(5) (2020) (disk margins); Packard, Doyle, Automatica 29 (1993) (mu).

Examples
--------
A lightly damped pair whose damping falls with speed, ``-1 + 1e-3 W``: the certificate gives
the exact speed where it turns unstable, and the frequency there.

>>> import numpy as np
>>> from amb_design.model.exact import speed_certificate
>>> A0 = np.array([[-1.0, 10.0], [-10.0, -1.0]])
>>> A1 = 1e-3 * np.eye(2)
>>> c = speed_certificate(A0, A1, 0.0, 2000.0)
>>> c.stable, round(c.first_unstable_speed, 9), c.bound
(False, 1000.0, 'exact')
"""

from __future__ import annotations

import contextlib
import functools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq, minimize, minimize_scalar

from .._repr import short_repr
from ..errors import InputError, SolverFailure

__all__ = [
    "DiskMargin",
    "GainMargins",
    "HinfNorm",
    "MultiloopDiskMargin",
    "PhaseMargins",
    "SampledSpeedSearch",
    "SpeedCertificate",
    "bialternate_sum",
    "bilinear_to_continuous",
    "disk_margin",
    "gain_margins",
    "hinf_norm",
    "loop_from_sensitivity",
    "multiloop_disk_margin",
    "peak_sensitivity",
    "phase_margins",
    "sampled_speed_search",
    "speed_certificate",
]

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
#: Loop-gain factors resolved by :func:`gain_margins` (k_down = 0 means "< 1e-8", k_up = inf
#: means "> 1e8", i.e. beyond +-160 dB).
_K_MIN, _K_MAX = 1e-8, 1e8
#: Hamiltonian eigenvalue counted as (near-)imaginary when |Re| <= this * max(|lambda|, floor).
#: Generous for the same reason as _REAL_TOL: an extra candidate frequency only splits an
#: interval (its midpoints are evaluated, never trusted), a missed one could stop the
#: iteration early; merging imaginary pairs near the peak are perturbed by ~sqrt(eps).
_IMAG_TOL = 1e-5


# ============================================================================================
# one BLAS thread
# ============================================================================================
# The matrices here are small (20-200). On a loaded 2-core machine OpenBLAS's spinning threads
# make an LU of 190 x 190 take ~280 ms instead of ~2.4 ms (measured on the CI box), so every
# public function runs with one BLAS thread (threadpoolctl, a declared dependency, imported on
# first use; a no-op without it) and restores the previous setting on exit. Nothing changes
# at import. Set ONE_BLAS_THREAD = False to opt out.
ONE_BLAS_THREAD = True
_tls = threading.local()
_controller: list = []


@contextlib.contextmanager
def _blas_one():
    depth = getattr(_tls, "depth", 0)
    if depth or not ONE_BLAS_THREAD:
        _tls.depth = depth + 1
        try:
            yield
        finally:
            _tls.depth = depth
        return
    if not _controller:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl is a dependency
            _controller.append(None)
        else:
            _controller.append(ThreadpoolController())
    _tls.depth = 1
    try:
        if _controller[0] is None:  # pragma: no cover
            yield
        else:
            with _controller[0].limit(limits=1, user_api="blas"):
                yield
    finally:
        _tls.depth = 0


def _one_thread(func):
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with _blas_one():
            return func(*args, **kwargs)

    return wrapper


# ============================================================================================
# input checks
# ============================================================================================


def _matrix(x, field: str) -> np.ndarray:
    if np.iscomplexobj(x):
        raise InputError(field, "expected a real matrix; got complex entries")
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(field, f"expected a real matrix; got {type(x).__name__}") from exc
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim != 2:
        raise InputError(field, f"expected a 2-D array; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(field, "expected finite entries; got inf or nan")
    return a


def _square(x, field: str) -> np.ndarray:
    a = _matrix(x, field)
    if a.shape[0] != a.shape[1]:
        raise InputError(field, f"expected a square matrix; got shape {a.shape}")
    return a


def _dt(dt) -> float:
    try:
        v = float(dt)
    except (TypeError, ValueError) as exc:
        raise InputError("dt", f"expected a sampling period >= 0 s; got {dt!r}") from exc
    if not np.isfinite(v) or v < 0:
        raise InputError("dt", f"expected a sampling period >= 0 s (0 = continuous); got {dt!r}")
    return v


def _system(A, B, C, D, dt=0.0):
    A = _square(A, "A")
    n = A.shape[0]
    B = _matrix(B, "B") if np.size(B) else np.zeros((n, 0))
    C = _matrix(C, "C") if np.size(C) else np.zeros((0, n))
    D = _matrix(D, "D")
    if n == 0:
        raise InputError("A", "expected at least one state; got an empty matrix")
    if B.shape[0] != n:
        raise InputError("B", f"expected {n} rows (states); got shape {B.shape}")
    if C.shape[1] != n:
        raise InputError("C", f"expected {n} columns (states); got shape {C.shape}")
    if D.shape != (C.shape[0], B.shape[1]):
        raise InputError(
            "D", f"expected shape {(C.shape[0], B.shape[1])} (outputs, inputs); got {D.shape}"
        )
    if B.shape[1] == 0 or C.shape[0] == 0:
        raise InputError("B", "expected at least one input and one output")
    return A, B, C, D, _dt(dt)


def _siso(B, C, what: str):
    if B.shape[1] != 1 or C.shape[0] != 1:
        raise InputError(
            "B", f"{what} needs a SISO system; got {C.shape[0]} outputs x {B.shape[1]} inputs"
        )


def _range(w_lo, w_hi):
    try:
        lo, hi = float(w_lo), float(w_hi)
    except (TypeError, ValueError) as exc:
        raise InputError("w_lo", f"expected finite speeds (rad/s); got {w_lo!r}, {w_hi!r}") from exc
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError("w_lo", f"expected finite speeds (rad/s); got {w_lo!r}, {w_hi!r}")
    if not lo < hi:
        raise InputError("w_hi", f"expected w_hi > w_lo; got w_lo = {lo!r}, w_hi = {hi!r} rad/s")
    return lo, hi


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


@_one_thread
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


def _axis_check(A0, A1, p: float, scale: float):
    """Is there an eigenvalue of A0 + p A1 on the imaginary axis at p (to tolerance)?

    Returns (on_axis, p_refined, frequency). On the axis when a Newton step on Re(lambda)
    (derivative y^H A1 x / y^H x) moves p by <= _NEWTON_TOL * max(|p|, scale), or
    |Re lambda| is within 100x its rounding level n eps ||A|| kappa(lambda).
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
    ok = ok_newton | ok_noise
    if not np.any(ok):
        return False, p, np.nan
    i = np.flatnonzero(ok)[np.argmin(np.abs(lam.real[ok]))]
    p_ref = p + step[i] if ok_newton[i] and np.isfinite(step[i]) else p
    return True, float(p_ref), float(abs(lam[i].imag))


def _count_unstable(A: np.ndarray):
    """(number of eigenvalues with Re > 0, min |Re|, rounding level n eps ||A||)."""
    lam = np.linalg.eigvals(A)
    return (
        int(np.sum(lam.real > 0)),
        float(np.min(np.abs(lam.real))),
        (A.shape[0] * _EPS * np.linalg.norm(A)),
    )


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
        """(from, to, number of unstable eigenvalues) for each unstable stretch (rad/s)."""
        e, u = self.interval_edges, self.interval_unstable
        return [(float(e[i]), float(e[i + 1]), int(u[i])) for i in range(u.size) if u[i] > 0]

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


@_one_thread
def speed_certificate(
    A0,
    A1,
    w_lo: float,
    w_hi: float,
    *,
    zero_tol: float = 1e-10,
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


def _interval_counts(A_of: Callable[[float], np.ndarray], edges: np.ndarray):
    """Unstable count inside each interval [edges[i], edges[i+1]] and the decision margin.

    The count is taken at the midpoint; when an eigenvalue there is within 100x rounding of
    the axis, at other interior points; all ambiguous -> SolverFailure.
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
            raise SolverFailure(
                f"cannot decide the unstable count on [{a:.9g}, {b:.9g}]: an eigenvalue is "
                f"within rounding ({mg:.3g}) of the imaginary axis throughout",
                status="marginal",
            )
        counts[i] = c
        margin = min(margin, mg)
    return counts, float(margin)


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


@_one_thread
def sampled_speed_search(
    Ad_of: Callable[[float], np.ndarray],
    w_lo: float,
    w_hi: float,
    *,
    n_grid: int = 401,
    xtol: float = 1e-9,
) -> SampledSpeedSearch:
    """Search a sampled loop for instability over [w_lo, w_hi] (not affine in speed).

    The spectral radius ``rho(W)`` of ``Ad_of(W)`` on ``n_grid`` equally spaced speeds; every
    sign change of ``rho - 1`` between grid points is refined by Brent's method, every local
    maximum of ``rho`` by bounded Brent (golden section + parabola) in its two neighbouring
    grid cells; a maximum above 1 between two stable grid points yields its two crossings.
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
        return float(np.max(np.abs(np.linalg.eigvals(A))))

    W = np.linspace(lo, hi, int(n_grid))
    R = np.array([rho(w) for w in W])
    g = R - 1.0
    crossings = []
    for i in np.flatnonzero(np.signbit(g[:-1]) != np.signbit(g[1:])):
        crossings.append(brentq(lambda w: rho(w) - 1.0, W[i], W[i + 1], xtol=xtol * width))
    mx_w, mx_r = [], []
    for i in range(1, W.size - 1):
        # a local maximum (not a flat stretch of a speed-independent dominant eigenvalue)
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
            f"search: spectral radius on {int(n_grid)} speeds, every sign change of rho - 1 "
            "refined by Brent's method and every local maximum by bounded Brent; an "
            "instability found is certain, none found is not a proof of stability"
        ),
        bound="lower bound",
        elapsed_s=time.perf_counter() - t0,
    )


# ============================================================================================
# 2. H-infinity norm over all frequencies (Hamiltonian, two-step)
# ============================================================================================


@_one_thread
def bilinear_to_continuous(A, B, C, D, dt: float):
    """Continuous system ``Gc`` with ``Gc(j wc) = Gd(exp(j theta))``, Tustin scaled.

    ``z = (1 + s/a)/(1 - s/a)``, ``a = 2/dt``: the unit circle maps onto the imaginary axis
    (``wc = a tan(theta/2)``, theta = w dt), inside onto the left half-plane, so the
    H-infinity norm, the stability and the number of unstable poles are preserved. Needs
    ``A + I`` invertible (no pole at z = -1). The realization is returned in the balanced
    coordinates of A (a diagonal similarity), which changes no transfer function.

    Returns
    -------
    (Ac, Bc, Cc, Dc)

    Examples
    --------
    >>> import numpy as np
    >>> from amb_design.model.exact import bilinear_to_continuous
    >>> Ac, Bc, Cc, Dc = bilinear_to_continuous([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    >>> z = np.exp(0.3j); s = 20 * np.tan(0.15) * 1j
    >>> bool(np.isclose(1 / (z - 0.5), (Cc @ np.linalg.solve(s * np.eye(1) - Ac, Bc) + Dc)[0, 0]))
    True
    """
    A, B, C, D, dt = _system(A, B, C, D, dt)
    if dt <= 0:
        raise InputError("dt", f"expected a sampling period > 0 s; got {dt!r}")
    n = A.shape[0]
    a = 2.0 / dt
    A, B, C = _balance_ss(A, B, C)  # a similarity: same transfer function, better conditioned
    F = A + np.eye(n)
    lu = sla.lu_factor(F, check_finite=False)
    rcond, _ = sla.lapack.dgecon(lu[0], np.abs(F).sum(axis=0).max(), norm="1")
    if rcond <= n * _EPS:
        raise InputError(
            "A", "has an eigenvalue at z = -1; the bilinear map needs A + I invertible"
        )
    X = sla.lu_solve(lu, np.hstack([A - np.eye(n), B]))
    Ac = a * X[:, :n]
    FB = X[:, n:]
    Bc = np.sqrt(2 * a) * FB
    Cc = np.sqrt(2 * a) * sla.lu_solve(lu, C.T, trans=1).T
    Dc = D - C @ FB
    return Ac, Bc, Cc, Dc


def _wc_to_w(wc, dt):
    return (2.0 / dt) * np.arctan(np.asarray(wc, float) * dt / 2.0)


def _w_to_wc(w, dt):
    return (2.0 / dt) * np.tan(np.asarray(w, float) * dt / 2.0)


def _freqresp(A, B, C, D, w, dt=0.0):
    """G at frequencies w (rad/s; inf allowed for continuous): (F, p, m) complex."""
    w = np.atleast_1d(np.asarray(w, float))
    n = A.shape[0]
    out = np.empty((w.size, C.shape[0], B.shape[1]), complex)
    fin = np.isfinite(w)
    if np.any(~fin):
        out[~fin] = D
    if np.any(fin):
        x = np.exp(1j * w[fin] * dt) if dt else 1j * w[fin]
        X = np.linalg.solve(
            x[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (x.size, *B.shape))
        )
        out[fin] = C @ X + D
    return out


def _smax(G):
    if G.shape[1] == 1 or G.shape[2] == 1:
        return np.sqrt(np.sum(np.abs(G) ** 2, axis=(1, 2)))
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def _ham_eigs(A, B, C, D, gamma):
    """The 2n finite eigenvalues of the Hamiltonian of G at gamma, as the zeros of the
    Hermitian ``[[gamma I, G], [G~, gamma I]]`` (a pencil, no inverse of gamma^2 - D^T D).
    jw is one of them exactly when gamma is a singular value of G(jw)."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    N = 2 * n + p + m
    M = np.zeros((N, N))
    M[:n, :n] = A
    M[:n, 2 * n + p :] = B
    M[n : 2 * n, n : 2 * n] = -A.T
    M[n : 2 * n, 2 * n : 2 * n + p] = -C.T
    M[2 * n : 2 * n + p, :n] = C
    M[2 * n : 2 * n + p, 2 * n : 2 * n + p] = gamma * np.eye(p)
    M[2 * n : 2 * n + p, 2 * n + p :] = D
    M[2 * n + p :, n : 2 * n] = B.T
    M[2 * n + p :, 2 * n : 2 * n + p] = D.T
    M[2 * n + p :, 2 * n + p :] = gamma * np.eye(m)
    E = np.zeros((N, N))
    E[: 2 * n, : 2 * n] = np.eye(2 * n)
    ab = sla.eig(M, E, right=False, homogeneous_eigvals=True)
    al, be = ab[0], ab[1]
    order = np.argsort(-np.abs(be) / (np.abs(al) + np.abs(be)))[: 2 * n]
    return al[order] / be[order]


def _imag_freqs(lam):
    """Non-negative frequencies of the (near-)imaginary eigenvalues, sorted, merged."""
    lam = lam[np.isfinite(lam)]
    if lam.size == 0:
        return np.zeros(0)
    floor = 1e-8 * max(np.max(np.abs(lam)), 1e-300)
    sel = np.abs(lam.real) <= _IMAG_TOL * np.maximum(np.abs(lam), floor)
    w = np.sort(np.abs(lam[sel].imag))
    if w.size:
        w = w[np.r_[True, np.diff(w) > 1e-13 * np.maximum(w[1:], floor)]]
    return w


def _balance_ss(A, B, C):
    _, (T, _) = sla.matrix_balance(A, permute=False, separate=True)
    A = A * T[None, :] / T[:, None]
    B = B / T[:, None]
    C = C * T[None, :]
    nb, nc = np.linalg.norm(B), np.linalg.norm(C)
    if nb > 0 and nc > 0:
        f = 2.0 ** np.round(np.log2(np.sqrt(nc / nb)))
        B, C = B * f, C / f
    return A, B, C


def _null(X: np.ndarray, atol: float) -> np.ndarray:
    """Orthonormal basis of the right null space of X: singular values <= atol."""
    m, n = X.shape
    if m == 0:
        return np.eye(n)
    _, sv, Vt = np.linalg.svd(X)
    s = np.zeros(n)
    s[: sv.size] = sv[:n]
    return Vt[s <= atol].T


def _complement(N: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the orthogonal complement of the columns of N."""
    Qf, _ = np.linalg.qr(N, mode="complete")
    return Qf[:, N.shape[1] :]


def _deflate_decoupled(A, B, C, pole: float, tol=1e-10):
    """Remove modes at ``pole`` (0; 1 for discrete) that no output sees or no input reaches
    (the attitude of a free base): x with ``(A - pole I) x = 0`` (to tol relative to ||A||)
    and ``C x = 0`` (relative to ||C||), and likewise on the left with B. The realization is
    balanced first (the tests are relative); what is kept is exact: the other eigenvalues and
    the transfer function are unchanged. Repeated until none is left."""
    A, B, C = _balance_ss(A, B, C)
    while A.shape[0]:
        Ap = A - pole * np.eye(A.shape[0])
        na = tol * np.linalg.norm(Ap, 2)
        X = None
        N = _null(Ap, na)
        if N.shape[1]:
            Y = _null(C @ N, tol * np.linalg.norm(C, 2))
            X = N @ Y if Y.shape[1] else None
        if X is None:
            N = _null(Ap.T, na)
            if N.shape[1]:
                Y = _null(B.T @ N, tol * np.linalg.norm(B, 2))
                X = N @ Y if Y.shape[1] else None
        if X is None:
            break
        Q = _complement(X)
        A, B, C = Q.T @ A @ Q, Q.T @ B, C @ Q
    return A, B, C


def _require_stable(A, B, C, dt):
    A, B, C = _deflate_decoupled(A, B, C, 1.0 if dt else 0.0)
    if A.shape[0] == 0:
        return A, B, C
    lam = np.linalg.eigvals(A)
    if dt:
        r = float(np.max(np.abs(lam)))
        if r >= 1.0:
            raise InputError(
                "A", f"the H-infinity norm needs a stable system; spectral radius {r:.6g} >= 1"
            )
    else:
        g = float(np.max(lam.real))
        if g >= 0.0:
            raise InputError(
                "A",
                f"the H-infinity norm needs a stable system; largest real part {g:.6g} 1/s >= 0",
            )
    return A, B, C


def _hinf_core(A, B, C, D, rtol, max_iter=60, polish=True):
    """Two-step method on a stable continuous system. Returns (lb, ub, w, iterations);
    ``polish=False`` skips the peak-frequency polish (the bounds are the same)."""
    sD = float(np.linalg.svd(D, compute_uv=False)[0]) if D.size else 0.0
    if A.shape[0] == 0:
        return sD, sD, np.inf, 0
    lam = np.linalg.eigvals(A)
    mag = np.abs(lam)
    # starting lower bound: 0, the pole magnitudes and frequencies, and a coarse log grid
    # over the poles' span (only a starting point: the iteration finds the peak anyway)
    span = np.geomspace(max(mag.min(), 1e-6) / 10, max(mag.max(), 1e-6) * 10, 40)
    w0 = np.unique(np.r_[0.0, mag, np.abs(lam.imag), span])
    s0 = _smax(_freqresp(A, B, C, D, w0))
    k = int(np.argmax(s0))
    lb, wlb = (float(s0[k]), float(w0[k])) if s0[k] > sD else (sD, np.inf)
    if lb == 0.0:
        return 0.0, 0.0, 0.0, 0
    bracket = None
    for it in range(1, max_iter + 1):  # noqa: B007 (it is returned)
        gam = (1.0 + 2.0 * rtol) * lb
        ws = _imag_freqs(_ham_eigs(A, B, C, D, gam))
        if ws.size < 2:
            break
        # geometric midpoints where both ends are > 0 (the crossings spread over decades),
        # else arithmetic: any interior point works, the test is sigma_max > gamma there
        a, b = ws[:-1], ws[1:]
        mids = np.where(a > 0, np.sqrt(a * b), 0.5 * (a + b))
        sm = _smax(_freqresp(A, B, C, D, mids))
        j = int(np.argmax(sm))
        if sm[j] <= gam:
            break
        lb, wlb, bracket = float(sm[j]), float(mids[j]), (float(ws[j]), float(ws[j + 1]))
    else:
        raise SolverFailure(
            f"H-infinity iteration did not converge in {max_iter} steps", status="max_iter"
        )
    ub = (1.0 + 2.0 * rtol) * lb
    # polish the peak frequency: crossings slightly below the peak bracket it
    if polish and np.isfinite(wlb):
        ws = _imag_freqs(_ham_eigs(A, B, C, D, lb * (1.0 - 1e-6)))
        if ws.size:
            i = np.searchsorted(ws, wlb)
            a = ws[i - 1] if i > 0 else 0.0
            b = ws[i] if i < ws.size else (bracket[1] if bracket else 2 * wlb + 1.0)
            if b > a:
                res = minimize_scalar(
                    lambda x: -_smax(_freqresp(A, B, C, D, [x]))[0],
                    bounds=(a, b),
                    method="bounded",
                    options={"xatol": 1e-12 * max(b, 1e-300)},
                )
                if -res.fun > lb:
                    lb, wlb = float(-res.fun), float(res.x)
            s_at0 = _smax(_freqresp(A, B, C, D, [0.0]))[0]
            if s_at0 >= lb:
                lb, wlb = float(s_at0), 0.0
        ub = max(ub, lb)
    return lb, ub, wlb, it


@short_repr
@dataclass(frozen=True)
class HinfNorm:
    """H-infinity norm of a stable system (see :func:`hinf_norm`).

    Attributes
    ----------
    norm : float
        ``sigma_max(G)`` attained at ``frequency`` (a lower bound of the norm, within
        ``rtol`` of it).
    upper : float
        A gamma at which the Hamiltonian has no imaginary eigenvalue: an upper bound,
        ``<= norm * (1 + 2 rtol)``.
    frequency : float
        Where the peak is (rad/s): 0, a finite frequency, ``inf`` for a continuous system
        whose supremum is approached as w -> inf, or ``pi/dt`` (Nyquist).
    dt : float
        0 for continuous; the sampling period (s) otherwise.
    rtol : float
    iterations : int
    method, bound : str
        ``bound`` is ``"exact"`` (to rtol, over all frequencies).
    elapsed_s : float
    """

    norm: float
    upper: float
    frequency: float
    dt: float
    rtol: float
    iterations: int
    method: str
    bound: str
    elapsed_s: float


@_one_thread
def hinf_norm(A, B, C, D, dt: float = 0.0, *, rtol: float = 1e-9) -> HinfNorm:
    """H-infinity norm over all frequencies, and the frequency of the peak.

    Two-step Hamiltonian method (Boyd-Balakrishnan 1990, Bruinsma-Steinbuch 1990): a lower
    bound from G at 0, at infinity and at the pole magnitudes; then repeatedly, at
    ``gamma = (1 + 2 rtol) lb``, the imaginary eigenvalues ``jw_i`` of the Hamiltonian (the
    frequencies where a singular value equals gamma), ``sigma_max`` at the midpoints of
    consecutive ``w_i``, ``lb`` = the largest; stop when none exceeds gamma (quadratic
    convergence: a handful of steps). The Hamiltonian is solved as the zeros of
    ``[[gamma I, G], [G~, gamma I]]``, a pencil of size ``2n + p + m`` that needs no inverse
    of ``gamma^2 I - D^T D`` (so a peak at w -> inf is handled). The peak frequency is then
    polished by bounded Brent between the crossings at ``gamma = lb (1 - 1e-6)``.
    Discrete systems are mapped by the bilinear transform (norm-preserving, exact on the unit
    circle) and the frequency is mapped back. Modes exactly at s = 0 (z = 1) that are
    uncontrollable or unobservable (a free base's attitude) are removed first.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices.
    dt : float
        0 for continuous, else the sampling period (s).
    rtol : float
        Relative tolerance: the norm lies in ``[norm, upper]``, ``upper = norm (1 + 2 rtol)``.

    Returns
    -------
    HinfNorm

    Raises
    ------
    InputError
        Unstable system, bad shapes.
    SolverFailure
        The iteration did not converge.

    Examples
    --------
    >>> from amb_design.model.exact import hinf_norm
    >>> r = hinf_norm([[-0.2, -1.0], [1.0, 0.0]], [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]])
    >>> round(r.norm, 6), round(r.frequency, 6)       # 1/(2 zeta sqrt(1 - zeta^2)), zeta 0.1
    (5.025189, 0.989949)
    """
    t0 = time.perf_counter()
    A, B, C, D, dt = _system(A, B, C, D, dt)
    if not (np.isfinite(rtol) and 1e-14 <= rtol < 0.1):
        raise InputError("rtol", f"expected 1e-14 <= rtol < 0.1; got {rtol!r}")
    A, B, C = _require_stable(A, B, C, dt)
    if dt and A.shape[0]:
        A, B, C, D = bilinear_to_continuous(A, B, C, D, dt)
    if A.shape[0]:
        A, B, C = _balance_ss(A, B, C)
    lb, ub, w, it = _hinf_core(A, B, C, D, rtol)
    if dt:
        w = float(np.pi / dt) if not np.isfinite(w) else float(_wc_to_w(w, dt))
    return HinfNorm(
        norm=lb,
        upper=ub,
        frequency=w,
        dt=dt,
        rtol=rtol,
        iterations=it,
        method=(
            "exact: two-step Hamiltonian method (Boyd-Balakrishnan, Bruinsma-Steinbuch) over "
            "all frequencies" + ("; bilinear map of the unit circle" if dt else "")
        ),
        bound="exact",
        elapsed_s=time.perf_counter() - t0,
    )


@_one_thread
def peak_sensitivity(A, B, C, D, dt: float = 0.0, *, rtol: float = 1e-9) -> HinfNorm:
    """ISO 14839-3 peak ``max_w |S(jw)|`` of one channel's sensitivity S (SISO).

    Examples
    --------
    >>> from amb_design.model.exact import peak_sensitivity
    >>> # S = s/(s + 1) (L = 1/s): |S| rises to 1 as w -> inf
    >>> r = peak_sensitivity([[-1.0]], [[1.0]], [[-1.0]], [[1.0]])
    >>> round(r.norm, 9), r.frequency
    (1.0, inf)
    """
    A, B, C, D, dt = _system(A, B, C, D, dt)
    _siso(B, C, "peak_sensitivity")
    return hinf_norm(A, B, C, D, dt, rtol=rtol)


def _disk_gains(alpha: float, skew: float):
    """Disk-based gain range [gmin, gmax] and phase margin (deg) of a disk margin alpha."""
    a, s = alpha, skew
    gmin = (1 - 0.5 * a * (1 - s)) / (1 + 0.5 * a * (1 + s))
    den = 1 - 0.5 * a * (1 + s)
    gmax = (1 + 0.5 * a * (1 - s)) / den if den > 0 else np.inf
    if np.isinf(gmax):
        pm = 90.0
    else:
        c = (1 + gmin * gmax) / (gmin + gmax)
        pm = float(np.degrees(np.arccos(np.clip(c, -1, 1))))
    return float(max(gmin, 0.0)), float(gmax), pm


@short_repr
@dataclass(frozen=True)
class DiskMargin:
    """SISO disk margin (see :func:`disk_margin`).

    Attributes
    ----------
    alpha : float
        ``1/||S + (skew - 1)/2||_inf`` (exact to rtol); ``alpha_lower = 1/upper`` is proved.
    alpha_lower : float
    frequency : float
        Where the disk touches (rad/s).
    skew : float
    gain_range : tuple of float
        Disk-based simultaneous gain range ``(gmin, gmax)`` (factors).
    gain_margin_down_db, gain_margin_up_db, phase_margin_deg : float
        The same in dB (both >= 0) and the disk-based phase margin (deg).
    method, bound : str
    elapsed_s : float
    """

    alpha: float
    alpha_lower: float
    frequency: float
    skew: float
    gain_range: tuple[float, float]
    gain_margin_down_db: float
    gain_margin_up_db: float
    phase_margin_deg: float
    method: str
    bound: str
    elapsed_s: float


@_one_thread
def disk_margin(
    A, B, C, D, dt: float = 0.0, *, skew: float = 0.0, rtol: float = 1e-9
) -> DiskMargin:
    """SISO disk margin from the sensitivity S = (A, B, C, D) of one loop.

    ``alpha = 1/||S + (skew - 1)/2||_inf`` (Seiler, Packard, Gahinet 2020): skew 0 is the
    balanced disk ``1/||S - 1/2||``, skew 1 gives ``1/||S||`` (the ISO 14839-3 peak), skew -1
    ``1/||T||``. The loop tolerates any simultaneous gain/phase change in the disk.

    Examples
    --------
    >>> from amb_design.model.exact import disk_margin
    >>> # L = 2/(s (s + 1)): S = 1 - 2/(s^2 + s + 2); alpha = 2/3 at w = sqrt(2),
    >>> # i.e. gains in [1/2, 2] (6.02 dB each way) and 36.87 deg
    >>> m = disk_margin([[0.0, 1.0], [-2.0, -1.0]], [[0.0], [1.0]], [[-2.0, 0.0]], [[1.0]])
    >>> round(m.alpha, 9), round(m.frequency, 6), round(m.gain_margin_up_db, 4)
    (0.666666667, 1.414214, 6.0206)
    """
    t0 = time.perf_counter()
    A, B, C, D, dt = _system(A, B, C, D, dt)
    _siso(B, C, "disk_margin")
    if not (np.isfinite(skew)):
        raise InputError("skew", f"expected a finite skew; got {skew!r}")
    r = hinf_norm(A, B, C, D + 0.5 * (skew - 1.0), dt, rtol=rtol)
    alpha = 1.0 / r.norm if r.norm > 0 else np.inf
    gmin, gmax, pm = _disk_gains(alpha, skew)
    with np.errstate(divide="ignore"):
        down = float(-20 * np.log10(gmin)) if gmin > 0 else np.inf
        up = float(20 * np.log10(gmax)) if np.isfinite(gmax) else np.inf
    return DiskMargin(
        alpha=alpha,
        alpha_lower=1.0 / r.upper if r.upper > 0 else np.inf,
        frequency=r.frequency,
        skew=float(skew),
        gain_range=(gmin, gmax),
        gain_margin_down_db=down,
        gain_margin_up_db=up,
        phase_margin_deg=pm,
        method=f"exact: 1/||S + (skew - 1)/2||_inf; {r.method}",
        bound="exact",
        elapsed_s=time.perf_counter() - t0,
    )


# ============================================================================================
# 3. gain margins on both sides
# ============================================================================================


@_one_thread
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


@_one_thread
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
            raise SolverFailure(
                f"cannot decide the unstable count for k in ({a:.9g}, {b:.9g}): a pole is "
                "within rounding of the stability boundary throughout",
                status="marginal",
            )
        counts[i] = c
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
    nominal_is_edge = bool(np.any(np.isclose(ks, 1.0, rtol=_MERGE_TOL, atol=0)))
    stable = bool(counts[i1] == 0 and not nominal_is_edge)
    if stable:
        lo_i, hi_i = i1, i1
        while lo_i > 0 and counts[lo_i - 1] == counts[i1]:
            lo_i -= 1
        while hi_i < counts.size - 1 and counts[hi_i + 1] == counts[i1]:
            hi_i += 1
        k_down, k_up = float(edges[lo_i]), float(edges[hi_i + 1])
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
        ),
        bound="exact",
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


@_one_thread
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


@_one_thread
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
