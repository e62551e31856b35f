"""H-infinity norms over all frequencies (two-step Hamiltonian method), the ISO 14839-3 peak
and the SISO disk margin; the bilinear map of sampled systems."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from ..._repr import short_repr
from ...errors import InputError, SolverFailure
from ..blas import blas1
from ._checks import _siso, _system
from .pencils import _EPS

__all__ = [
    "DiskMargin",
    "HinfNorm",
    "bilinear_to_continuous",
    "disk_margin",
    "hinf_norm",
    "peak_sensitivity",
]

#: Hamiltonian eigenvalue counted as (near-)imaginary when |Re| <= this * max(|lambda|, floor).
#: Generous for the same reason as _REAL_TOL: an extra candidate frequency only splits an
#: interval (its midpoints are evaluated, never trusted), a missed one could stop the
#: iteration early; merging imaginary pairs near the peak are perturbed by ~sqrt(eps).
_IMAG_TOL = 1e-5

# ============================================================================================
# 2. H-infinity norm over all frequencies (Hamiltonian, two-step)
# ============================================================================================


@blas1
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


@blas1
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


@blas1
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


@blas1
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
