"""Time propagation of the engine: exact simulation of LTI systems, modal where the
conditioning rule of :mod:`amb_design.model.engine` allows.

Two input models, one modal core (:func:`~amb_design.model.engine.eigen`, the same rule, the
same conjugate-pair reduction :func:`modal_pairs`):

* :func:`simulate_lti`: inputs *sampled* on a uniform grid (any signal), held between samples;
* :func:`propagate_segments`: inputs *piecewise linear in time* given by their segments (a rate
  profile), evaluated in closed form on any grid of uniform pieces, batched over many systems.

Sampled inputs on a uniform grid
--------------------------------

Continuous systems are discretized once, exactly, with the matrix exponential of an augmented
matrix (after balancing the realization). Per input column the hold is

* ``"foh"`` (first-order hold): the input is linear between grid points. The result is *exact*
  (to rounding) for piecewise-linear inputs whose breakpoints lie on the grid; this is the input
  convention of ``control.forced_response``.
* ``"zoh"`` (zero-order hold): the input is constant on ``[t_k, t_k+1)`` and equal to ``u[k]``.
  Exact for piecewise-constant inputs with jumps on the grid (e.g. the angular acceleration of a
  piecewise-linear rate profile, sampled at interval midpoints).

Discrete systems (``dt > 0``) run their own recurrence ``x[k+1] = A x[k] + B u[k]`` with the
grid spacing equal to ``dt``.

The recurrence itself runs without a Python loop per step: the discrete transition matrix is
diagonalized and each modal first-order recurrence is run by :func:`scipy.signal.lfilter`
(complex-conjugate modes once, real arithmetic for the output). Where the eigenvector matrix
fails the engine's conditioning rule (near-defective modes) or a mode is not strictly stable, a
plain loop is used instead.

Piecewise-linear inputs
-----------------------
On a segment where the rate ``r(t) = r_m + a_m (t - t_m)`` is linear and the acceleration
``a_m`` constant, each mode ``z' = lambda z + b0 r + b1 a`` has the closed form
``z(tau) = E(tau) (z_m + c1) - c1 - c2 tau`` with ``E = exp(lambda tau)``,
``c1 = (b0 r_m + b1 a_m)/lambda + b0 a_m/lambda^2``, ``c2 = b0 a_m/lambda``; on each uniform
piece of the output grid ``E`` is a cumulative product. Exact at the grid points.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg as sla

from .._lazy import lazy_module
from ..errors import InputError, SolverFailure
from .engine import balancing_scale, eigen

ss = lazy_module("scipy.signal")

__all__ = [
    "accel_step_response",
    "discretize",
    "modal_pairs",
    "propagate_segments",
    "simulate_lti",
]

#: Samples per time chunk of the modal recurrence (keeps its working set in cache).
_CHUNK = 16384


def modal_pairs(lam: np.ndarray):
    """The modes a real system needs: every real eigenvalue (weight 1) and one of each
    complex-conjugate pair (the one with Im > 0, weight 2: ``2 Re`` of its contribution).

    Parameters
    ----------
    lam : ndarray (..., n) complex
        Eigenvalues of real matrices.

    Returns
    -------
    (index (..., m), weight (..., m)) or (None, None)
        Indices into the last axis and their weights (0 pads rows that need fewer than ``m``,
        the largest count over the stack); None when some row's eigenvalues are not exactly
        real or in conjugate pairs (the weights would not add up to ``n``).
    """
    lam = np.asarray(lam)
    w = np.where(lam.imag > 0, 2.0, np.where(lam.imag == 0, 1.0, 0.0))
    if np.any(w.sum(axis=-1) != lam.shape[-1]):
        return None, None
    order = np.argsort(-w, axis=-1, kind="stable")
    m = int((w > 0).sum(axis=-1).max(initial=0))
    order = order[..., :m]
    return order, np.take_along_axis(w, order, axis=-1)


def _as2d(M, name: str) -> np.ndarray:
    a = np.asarray(M, dtype=float)
    if a.ndim == 1:
        a = a.reshape(1, -1) if name in ("C",) else a.reshape(-1, 1)
    if a.ndim != 2:
        raise InputError(name, f"expected a 2-D matrix; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(name, "matrix has non-finite entries")
    return a


def _holds(method, m: int) -> np.ndarray:
    """Boolean mask, True where an input column uses FOH."""
    if isinstance(method, str):
        methods = [method] * m
    else:
        methods = list(method)
        if len(methods) != m:
            raise InputError(
                "method", f"expected one hold per input ({m}); got {len(methods)} entries"
            )
    bad = [x for x in methods if x not in ("foh", "zoh")]
    if bad:
        raise InputError("method", f"expected 'foh' or 'zoh'; got {bad[0]!r}")
    return np.array([x == "foh" for x in methods], dtype=bool)


def discretize(
    A: np.ndarray,
    B: np.ndarray,
    h: float,
    method: str | Sequence[str] = "foh",
    algorithm: str = "expm",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretization of ``x' = A x + B u`` over one step ``h`` (s).

    Returns ``(Phi, G0, G1)`` with ``x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]``. For a ZOH column
    ``G1`` is zero; for an FOH column the input is taken linear between ``u[k]`` and ``u[k+1]``.

    Parameters
    ----------
    A : (..., n, n) ndarray
        One system or a stack of them (batched matrix exponential).
    B : (..., n, m) ndarray
    h : float
        Step (s), > 0.
    method : {"foh", "zoh"} or sequence of those, one per input column
    algorithm : {"expm", "modal"}
        ``"expm"``: the matrix exponential of the augmented generator. ``"modal"`` (a stack of
        ZOH systems, the fast way for many): ``Phi = V exp(L h) V^-1`` and
        ``G0 = V diag(h phi1(lambda h)) V^-1 B`` (``phi1(z) = (e^z - 1)/z``) from the engine's
        eigen-decomposition, for the systems its conditioning rule accepts; the others by
        ``expm``.

    Examples
    --------
    >>> import numpy as np
    >>> Phi, G0, G1 = discretize(np.array([[-1.0]]), np.array([[1.0]]), 0.1, "zoh")
    >>> bool(np.isclose(Phi[0, 0], np.exp(-0.1))), bool(np.isclose(G0[0, 0], 1 - np.exp(-0.1)))
    (True, True)
    >>> Phi, _, _ = discretize(np.array([[[-1.0]], [[-2.0]]]), np.ones((2, 1, 1)), 0.1, "zoh")
    >>> bool(np.allclose(Phi[:, 0, 0], np.exp([-0.1, -0.2])))
    True
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n, m = B.shape[-2:]
    lead = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    foh = _holds(method, m)
    if algorithm not in ("expm", "modal"):
        raise InputError("algorithm", f"expected 'expm' or 'modal'; got {algorithm!r}")
    if algorithm == "modal" and not foh.any() and lead:
        return _discretize_modal(A, B, h, lead)
    # augmented generator in normalized time tau = t/h: [x, w, v], w' = v (FOH columns), v' = 0
    nf = int(foh.sum())
    M = np.zeros((*lead, n + m + nf, n + m + nf))
    M[..., :n, :n] = A * h
    M[..., :n, n : n + m] = B * h
    M[..., n + np.flatnonzero(foh), n + m + np.arange(nf)] = 1.0
    E = sla.expm(M)
    Phi = E[..., :n, :n]
    Gam1 = E[..., :n, n : n + m]  # response to a held input
    G1 = np.zeros((*lead, n, m))
    G1[..., foh] = E[..., :n, n + m :]  # response to the unit ramp increment u[k+1]-u[k]
    G0 = Gam1 - G1
    return Phi, G0, G1


def _discretize_modal(A, B, h, lead):
    """ZOH discretization of a stack from its eigen-decomposition (see :func:`discretize`)."""
    A = np.broadcast_to(A, (*lead, *A.shape[-2:])).reshape(-1, *A.shape[-2:])
    B = np.broadcast_to(B, (*lead, *B.shape[-2:])).reshape(-1, *B.shape[-2:])
    sc = balancing_scale(np.abs(A).max(axis=0))
    Ab = A * sc[None, None, :] / sc[None, :, None]
    e = eigen(Ab)
    z = e.lam * h
    ez = np.exp(z)
    small = np.abs(z) < 1e-8
    phi1 = np.where(small, 1.0 + z / 2, np.expm1(np.where(small, 1.0, z)) / np.where(small, 1.0, z))
    Phi = np.einsum("sij,sj,sjk->sik", e.V, ez, e.Vi).real
    Gam = np.einsum("sij,sj,sjk->sik", e.V, h * phi1, e.Vi).real @ (B / sc[None, :, None])
    Phi = Phi * sc[None, :, None] / sc[None, None, :]
    Gam = Gam * sc[None, :, None]
    bad = np.flatnonzero(~np.asarray(e.ok).reshape(-1))
    if bad.size:
        P2, G2, _ = discretize(A[bad], B[bad], h, "zoh")
        Phi[bad], Gam[bad] = P2, G2
    shape = (*lead, A.shape[-1])
    return Phi.reshape(*shape, -1), Gam.reshape(*shape, -1), np.zeros((*shape, B.shape[-1]))


def _loop(Phi, Bx, Cx, Dx, u, z0):
    """Plain recurrence z[k+1] = Phi z[k] + Bx u[k]; y[k] = Cx z[k] + Dx u[k]."""
    N = u.shape[0]
    Z = np.empty((N, Phi.shape[0]))
    z = z0.copy()
    BU = u @ Bx.T
    PhiT = Phi.T
    for k in range(N):
        Z[k] = z
        z = z @ PhiT + BU[k]
    return Z @ Cx.T + u @ Dx.T


def _modal(Phi, Bx, Cx, Dx, u, z0):
    """Modal recurrence with lfilter; returns None if the eigenvectors are ill-conditioned.

    Modes whose contribution bound ``|C v| (|b| max|u| / (1 - |lam|) + |z0|)`` is below 1e-15 of
    the largest are dropped (uncontrollable or unobservable from the inputs and outputs given).
    """
    e = eigen(Phi)
    if not e.ok:
        return None
    w, V, Vi = e.lam, e.V, e.Vi
    if np.max(np.abs(w)) >= 1.0:
        return None  # unstable or marginal: the loop is as good and has no bound to trust
    keep, _ = modal_pairs(w)
    if keep is None:
        return None  # conjugate pairs not exact: let the plain loop do it
    real = w.imag == 0.0
    Bm = Vi[keep] @ Bx  # (nk, m) complex
    Cm = Cx @ V[:, keep]  # (p, nk) complex
    zm0 = Vi[keep] @ z0
    umax = np.max(np.abs(u), axis=0) if u.size else np.zeros(0)
    bound = np.linalg.norm(Cm, axis=0) * (
        (np.abs(Bm) @ umax) / (1.0 - np.abs(w[keep])) + np.abs(zm0)
    )
    if bound.size and bound.max() > 0:
        sel = bound > 1e-15 * bound.max()
        keep, Bm, Cm, zm0 = keep[sel], Bm[sel], Cm[:, sel], zm0[sel]
    else:
        return (Dx @ u.T).T
    N = u.shape[0]
    ut = np.ascontiguousarray(u.T)
    lam = w[keep]
    isreal = real[keep]
    cols = []
    for j in range(keep.size):
        if isreal[j]:
            cols.append(Cm[:, j].real)
        else:  # 2 Re(c z) = 2 Re(c) Re(z) - 2 Im(c) Im(z)
            cols.append(2.0 * Cm[:, j].real)
            cols.append(-2.0 * Cm[:, j].imag)
    Ceff = np.column_stack(cols)
    nz = Ceff.shape[1]
    has_d = bool(np.any(Dx))
    if has_d:
        Ceff = np.hstack([Ceff, Dx])
    F = np.asfortranarray(Ceff)
    Br = np.ascontiguousarray(Bm.real)  # contiguous small factors: numpy then uses BLAS
    Bi = np.ascontiguousarray(Bm.imag)
    b_re, b_cx = np.array([0.0, 1.0]), np.array([0.0, 1.0], complex)
    a_ = [
        np.array([1.0, -lam[j].real]) if isreal[j] else np.array([1.0, -lam[j]], complex)
        for j in range(keep.size)
    ]
    zi = [np.array([zm0[j].real]) if isreal[j] else np.array([zm0[j]]) for j in range(keep.size)]
    Y = np.empty((Ceff.shape[0], N))
    # in time chunks: the modal states of one chunk (modes, then the inputs for the feedthrough)
    # stay small and in cache, and each output chunk is one (p x states) by (states x chunk)
    # product; the recurrences carry their state across chunks (lfilter's zi), so the chunks
    # change nothing but the order of the work
    Z = np.empty((nz + (ut.shape[0] if has_d else 0), min(N, _CHUNK)))
    for s0 in range(0, N, _CHUNK):
        s1 = min(N, s0 + _CHUNK)
        n = s1 - s0
        Zc = Z[:, :n]
        Wr = Br @ ut[:, s0:s1]  # modal forcings of every mode, real and imaginary parts
        Wi = Bi @ ut[:, s0:s1]
        r = 0
        for j in range(keep.size):
            # filter q^-1/(1 - lam q^-1) with state z: z[k+1] = lam z[k] + w[k]
            if isreal[j]:
                Zc[r], zi[j] = ss.lfilter(b_re, a_[j], Wr[j], zi=zi[j])
                r += 1
            else:
                wj = np.empty(n, complex)
                wj.real = Wr[j]
                wj.imag = Wi[j]
                sj, zi[j] = ss.lfilter(b_cx, a_[j], wj, zi=zi[j])
                Zc[r] = sj.real
                Zc[r + 1] = sj.imag
                r += 2
        if has_d:
            Zc[nz:] = ut[:, s0:s1]
        # (p x states) by (states x chunk), the small factor in Fortran order: measured several
        # times faster on OpenBLAS than the (chunk x states) by (states x p) form
        np.matmul(F, Zc, out=Y[:, s0:s1])
    return Y.T


def simulate_lti(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    t: np.ndarray,
    u: np.ndarray,
    x0: np.ndarray | None = None,
    method: str | Sequence[str] = "foh",
    dt: float = 0.0,
    algorithm: str = "auto",
) -> np.ndarray:
    """Outputs of ``x' = A x + B u, y = C x + D u`` (or the discrete system) on a uniform grid.

    Parameters
    ----------
    A, B, C, D : ndarray
        State-space matrices, shapes (n, n), (n, m), (p, n), (p, m).
    t : (N,) ndarray
        Uniform, increasing time grid (s). ``t[0]`` is the time of ``x0``.
    u : (N, m) ndarray
        Input samples at ``t`` (a 1-D array for a single input).
    x0 : (n,) ndarray, optional
        Initial state (zero by default), in the coordinates of ``A``.
    method : {"foh", "zoh"} or sequence, one per input column
        Hold between grid points for a continuous system (see the module docstring). Ignored for
        a discrete system, whose inputs are sample values.
    dt : float
        0 for a continuous system; the sampling period (s) of a discrete one, which must equal
        the grid spacing.
    algorithm : {"auto", "modal", "loop"}
        ``"modal"``: diagonalize and run each mode with ``lfilter`` (fast); ``"loop"``: a plain
        per-step recurrence. ``"auto"`` uses modal unless the eigenvector matrix has condition
        number above 1e6 or a mode is on or outside the unit circle (e.g. a free integrator),
        where it runs the loop.

    Returns
    -------
    (N, p) ndarray
        Outputs at the grid points.

    Notes
    -----
    The realization is balanced (:func:`scipy.linalg.matrix_balance`, scaling only) before the
    matrix exponential. Only the input columns that are not identically zero are carried.
    With FOH the state recurrence is rewritten with ``xi[k] = x[k] - G1 u[k]`` so that it is a
    plain discrete system ``xi[k+1] = Phi xi[k] + (Phi G1 + G0) u[k]``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> y = simulate_lti([[-1.0]], [[1.0]], [[1.0]], [[0.0]], t, np.ones_like(t))
    >>> bool(np.allclose(y[:, 0], 1 - np.exp(-t)))
    True
    """
    A = _as2d(A, "A")
    n = A.shape[0]
    if A.shape != (n, n):
        raise InputError("A", f"expected a square matrix; got shape {A.shape}")
    B = np.asarray(B, float).reshape(n, -1) if n else np.asarray(B, float)
    C = np.atleast_2d(np.asarray(C, float))
    D = np.atleast_2d(np.asarray(D, float))
    m = B.shape[1] if B.ndim == 2 else D.shape[1]
    p = C.shape[0] if n else D.shape[0]
    if n and (B.shape != (n, m) or C.shape != (p, n)):
        raise InputError("B/C", f"shapes {B.shape}, {C.shape} do not fit A {A.shape}")
    if D.shape != (p, m):
        raise InputError("D", f"expected shape {(p, m)}; got {D.shape}")
    t = np.asarray(t, float).ravel()
    if t.size < 2:
        raise InputError("t", f"expected at least 2 time points; got {t.size}")
    h = (t[-1] - t[0]) / (t.size - 1)
    if not np.isfinite(h) or h <= 0:
        raise InputError("t", "expected an increasing time grid")
    if np.max(np.abs(np.diff(t) - h)) > 1e-6 * h:
        raise InputError("t", "expected a uniform time grid (spacing varies by more than 1e-6)")
    u = np.asarray(u, float)
    if u.ndim == 1:
        u = u.reshape(-1, 1)
    if u.shape != (t.size, m):
        raise InputError("u", f"expected shape {(t.size, m)}; got {u.shape}")
    if algorithm not in ("auto", "modal", "loop"):
        raise InputError("algorithm", f"expected 'auto', 'modal' or 'loop'; got {algorithm!r}")
    foh = _holds(method, m)
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, float).ravel()
    if x0.shape != (n,):
        raise InputError("x0", f"expected {n} states; got {x0.shape}")

    # keep only the inputs that are used (a non-finite entry marks its column as used)
    used = np.flatnonzero(np.einsum("ij,ij->j", u, u) != 0.0)
    u_used = u[:, used]
    if not np.all(np.isfinite(u_used)):
        row, col = np.argwhere(~np.isfinite(u_used))[0]
        raise InputError("u", f"non-finite input at row {row} (t = {t[row]} s), column {used[col]}")
    Dx = D[:, used]
    if n == 0:
        return u_used @ Dx.T
    if not used.size and not np.any(x0):
        return np.zeros((t.size, p))
    B = B[:, used]
    foh = foh[used]

    # balance (diagonal similarity, exact in binary floating point)
    s = balancing_scale(A)
    Ab = A * s[None, :] / s[:, None]
    Bb = B / s[:, None]
    Cb = C * s[None, :]
    xb0 = x0 / s

    if dt and dt > 0:
        if abs(h - dt) > 1e-6 * dt:
            raise InputError("t", f"grid spacing {h} s must equal the system's dt = {dt} s")
        Phi, G0, G1 = Ab, Bb, np.zeros_like(Bb)
    else:
        Phi, G0, G1 = discretize(Ab, Bb, h, ["foh" if f else "zoh" for f in foh])
    Bx = Phi @ G1 + G0
    Dd = Cb @ G1 + Dx
    z0 = xb0 - G1 @ u_used[0] if u_used.size else xb0
    if algorithm in ("auto", "modal"):
        y = _modal(Phi, Bx, Cb, Dd, u_used, z0)
        if y is not None:
            return y
        if algorithm == "modal":
            raise InputError(
                "algorithm",
                "modal recurrence refused: eigenvector matrix ill-conditioned (kappa_1 >= "
                "EIG_COND_LIMIT, amb_design.model.engine)",
            )
    return _loop(Phi, Bx, Cb, Dd, u_used, z0)


def propagate_segments(A, B, C, segments, pieces, dt: float = 0.0):
    """Outputs of ``x' = A x + B [r, a], y = C x`` (x(0) = 0) for a piecewise-linear rate ``r``
    with its acceleration ``a``, exact at the grid points, batched over systems; or of the
    discrete system ``x[k+1] = A x[k] + B [r[k], a[k]]`` (``dt > 0``, the sampling period).

    Parameters
    ----------
    A : ndarray (S, n, n)
        Continuous generator, or the discrete transition matrix when ``dt > 0``.
    B : ndarray (S, n, 2)
        Columns: the rate input and the acceleration input.
    C : ndarray (p, n) or (S, p, n)
    segments : sequence of (length, rate, accel)
        Consecutive segments (s, rad/s, rad/s^2): on each the rate starts at ``rate`` and grows
        at ``accel``. Discrete: the segment's samples ``j = 0, 1, ...`` have the inputs
        ``r[j] = rate + accel*dt*j`` and ``a[j] = accel``; lengths are whole samples.
    pieces : sequence of sequences of (tau0, h, count)
        Per segment, the uniform pieces of the output grid (offset from the segment start, step,
        number of points); the grid's last point is the end of the last segment. Discrete:
        offsets and steps are whole samples.
    dt : float
        0 (continuous) or the sampling period (s).

    Returns
    -------
    (Y (S, p, T), cond)
        Outputs at the grid points and the largest kappa_1 of the eigenvector matrices.

    Raises
    ------
    SolverFailure
        If the eigenvalues of a real system are not in exact conjugate pairs.
    InputError
        A discrete segment or piece that is not a whole number of samples.

    A system whose eigenvector matrix fails the conditioning rule of
    :mod:`amb_design.model.engine` (near-defective modes) is evaluated by transition matrices
    of the state augmented with the inputs instead (``_propagate_transition``: same grid
    points, no eigenvectors); ``cond`` is then that of the others (1 when none is modal).

    Notes
    -----
    Per mode ``z' = lambda z + b0 r + b1 a`` the continuous closed form is in the module
    docstring. Discrete, per mode ``z[j+1] = lambda z[j] + b0 (r + a dt j) + b1 a``: the
    particular solution is affine in ``j``, ``p + q j`` with ``q = b0 a dt/(1 - lambda)`` and
    ``p = (b0 r + b1 a - q)/(1 - lambda)``, so ``z[j] = lambda^j (z[0] - p) + p + q j``, the
    continuous form with ``exp(lambda tau)`` replaced by ``lambda^(tau/dt)``, ``c1 = -p`` and
    ``c2 = -q/dt``.
    """
    A = np.asarray(A, float)
    given = A, np.asarray(B), np.asarray(C)  # for the modal systems of a mixed batch
    # one balancing for the batch, from the largest magnitude of each entry over it: a system
    # whose block is far smaller than the others' (a gyro delay near zero) is not scaled up
    sc = balancing_scale(np.abs(A).max(axis=0))
    A = A * sc[None, None, :] / sc[None, :, None]
    B = np.asarray(B) / sc[None, :, None]
    C = np.asarray(C) * sc[..., None, :]
    e = eigen(A)
    if not np.all(e.ok):
        # the systems that fail the conditioning rule (near-defective modes) take the
        # transition-matrix route; the others keep the closed form
        bad = ~np.asarray(e.ok)
        S = A.shape[0]
        Cb = np.broadcast_to(C, (S, *C.shape[-2:]))
        Yd = _propagate_transition(A[bad], B[bad], Cb[bad], segments, pieces, dt)
        Y = np.empty((S, *Yd.shape[1:]))
        Y[bad] = Yd
        cond = 1.0
        if np.any(~bad):  # the others as their own batch (balanced and decomposed again)
            A0, B0, C0 = given
            C0 = C0 if C0.ndim == 2 else C0[~bad]
            Y[~bad], cond = propagate_segments(A0[~bad], B0[~bad], C0, segments, pieces, dt)
        return Y, cond
    cond = float(np.max(e.cond))
    lam, beta = e.lam, e.Vi @ B  # (S, n), (S, n, 2)
    gam = np.einsum("pi,sij->spj", C, e.V) if C.ndim == 2 else C @ e.V  # (S, p, n)
    order, w = modal_pairs(lam)
    if order is None:
        raise SolverFailure(
            "eigenvalues of a real system not in exact conjugate pairs", status="ill-conditioned"
        )
    lam = np.take_along_axis(lam, order, axis=1)
    beta = np.take_along_axis(beta, order[:, :, None], axis=1)
    gam = np.take_along_axis(gam, order[:, None, :], axis=2) * w[:, None, :]
    b0, b1 = beta[:, :, 0], beta[:, :, 1]
    discrete = bool(dt) and dt > 0

    def samples(x: float, what: str) -> int:
        k = round(x / dt)
        if abs(k * dt - x) > 1e-9 * max(abs(x), dt):
            raise InputError(what, f"{x!r} s is not a whole number of samples of {dt!r} s")
        return int(k)

    if discrete:
        one = 1.0 - lam

        def power(tau, what):  # lambda^(tau/dt), exact integer powers (lambda = 0 allowed)
            return np.power(lam, samples(tau, what))

    else:

        def power(tau, what):
            return np.exp(lam * tau)

    z = np.zeros_like(lam)
    ys = []
    for (L, rm, am), pcs in zip(segments, pieces, strict=True):
        if discrete:
            q = b0 * am * dt / one
            c1 = -(b0 * rm + b1 * am - q) / one
            c2 = -q / dt
        else:
            c1 = (b0 * rm + b1 * am) / lam + b0 * am / lam**2
            c2 = b0 * am / lam
        alpha = gam * (z + c1)[:, None, :]  # (S, p, n)
        k0 = np.einsum("spn,sn->sp", gam, c1).real
        k1 = np.einsum("spn,sn->sp", gam, c2).real
        for tau0, h, cnt in pcs:
            E = np.empty((*lam.shape, cnt), complex)
            E[..., :] = power(h, "pieces")[..., None]
            E[..., 0] = power(tau0, "pieces")
            np.cumprod(E, axis=-1, out=E)
            tau = tau0 + h * np.arange(cnt)
            ys.append((alpha @ E).real - k0[..., None] - k1[..., None] * tau)
        z = power(L, "segments") * (z + c1) - c1 - c2 * L
    ys.append(np.einsum("spn,sn->sp", gam, z).real[..., None])
    return np.concatenate(ys, axis=-1), cond


def _propagate_transition(A, B, C, segments, pieces, dt: float):
    """:func:`propagate_segments` for systems whose modes are near-defective: the state
    augmented with the inputs, ``xi = [x, r, a]``, moves by transition matrices, ``expm(M tau)``
    of ``M = [[A, B], [0, 0, 1], [0, 0, 0]]`` (continuous: ``r' = a``, ``a' = 0``) or
    ``M^j`` of ``M = [[A, B], [0, 1, dt], [0, 0, 1]]`` (discrete: ``r[j+1] = r[j] + a dt``).
    Exact at the grid points like the closed form, and backward stable: no eigenvectors. One
    matrix product per grid point (the closed form's cost is one per point too, over modes).
    ``A (F, n, n)``, ``B (F, n, 2)``, ``C (F, p, n)``; returns ``Y (F, p, T)``."""
    F, n = A.shape[0], A.shape[1]
    discrete = bool(dt) and dt > 0
    M = np.zeros((F, n + 2, n + 2))
    M[:, :n, :n] = A
    M[:, :n, n:] = B
    if discrete:
        M[:, n, n] = M[:, n + 1, n + 1] = 1.0
        M[:, n, n + 1] = dt
    else:
        M[:, n, n + 1] = 1.0

    def phi(tau):
        if not discrete:
            return sla.expm(M * tau)
        k = round(tau / dt)
        if abs(k * dt - tau) > 1e-9 * max(abs(tau), dt):
            raise InputError("pieces", f"{tau!r} s is not a whole number of samples of {dt!r} s")
        return np.linalg.matrix_power(M, int(k))

    x = np.zeros((F, n))
    ys = []
    for (L, rm, am), pcs in zip(segments, pieces, strict=True):
        xi0 = np.concatenate([x, np.full((F, 1), float(rm)), np.full((F, 1), float(am))], axis=1)
        for tau0, h, cnt in pcs:
            step = phi(h)
            xi = np.einsum("fij,fj->fi", phi(tau0), xi0)
            out = np.empty((F, C.shape[1], cnt))
            for k in range(cnt):
                if k:
                    xi = np.einsum("fij,fj->fi", step, xi)
                out[:, :, k] = np.einsum("fpn,fn->fp", C, xi[:, :n])
            ys.append(out)
        x = np.einsum("fij,fj->fi", phi(L), xi0)[:, :n]
    ys.append(np.einsum("fpn,fn->fp", C, x)[..., None])
    return np.concatenate(ys, axis=-1)


def accel_step_response(A, B, C, h: float, n: int, chunk: int = _CHUNK) -> np.ndarray:
    """Outputs of ``x' = A x + B [r, a], y = C x`` (x(0) = 0) for a unit acceleration step:
    rate ``r = t`` and acceleration ``a = 1`` from ``t = 0``, at ``t = k h``, ``k < n``.

    Closed form per mode (the engine's modal decomposition, :func:`eigen`, after balancing):
    ``z' = lam z + b_r t + b_a`` gives ``z = P (1 - exp(lam t)) + Q t`` with ``Q = -b_r/lam``,
    ``P = (Q - b_a)/lam``; ``exp(lam t)`` is a cumulative product over each chunk of ``chunk``
    samples, restarted from ``exp(lam t0)`` (no error carried across chunks). Exact at the grid
    points, as :func:`simulate_lti` with the rate FOH and the acceleration ZOH (the basis of
    a maneuver envelope by superposition, :mod:`amb_design.maneuver.envelope`).

    Parameters
    ----------
    A : (N, N) ndarray
        Continuous system matrix; every mode strictly stable.
    B : (N, 2) ndarray
        Columns: the rate input and the acceleration input.
    C : (p, N) ndarray
    h : float
        Grid step (s).
    n : int
        Number of grid points.

    Returns
    -------
    (p, n) ndarray

    Raises
    ------
    SolverFailure
        If the eigenvector matrix fails the conditioning rule, a mode is not strictly stable
        or its eigenvalues are not in exact conjugate pairs (use :func:`simulate_lti`).

    Examples
    --------
    >>> import numpy as np
    >>> y = accel_step_response([[-1.0]], [[1.0, 0.0]], [[1.0]], 0.5, 4)   # x' = -x + t
    >>> t = 0.5 * np.arange(4)
    >>> bool(np.allclose(y[0], t - 1 + np.exp(-t)))
    True
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], 2)
    C = np.atleast_2d(np.asarray(C, float))
    sc = balancing_scale(A)
    Ab = A * sc[None, :] / sc[:, None]
    e = eigen(Ab)
    if not bool(e.ok) or np.any(e.lam.real >= 0):
        raise SolverFailure(
            f"closed-form step response refused (eigenvector condition {float(e.cond):.1e}, "
            f"largest real part {float(e.lam.real.max()):.3g} 1/s)",
            status="ill-conditioned",
        )
    keep, w = modal_pairs(e.lam)
    if keep is None:
        raise SolverFailure("eigenvalues not in exact conjugate pairs", status="ill-conditioned")
    lam = e.lam[keep]
    beta = e.Vi[keep] @ (B / sc[:, None])  # (m, 2)
    gam = (C * sc[None, :]) @ e.V[:, keep] * w[None, :]  # (p, m), pair weights folded in
    Q = -beta[:, 0] / lam
    P = (Q - beta[:, 1]) / lam
    K = gam * P[None, :]  # y = Re(sum K) - Re(K exp(lam t)) + Re(gam Q) t
    y0 = K.sum(axis=1).real
    y1 = (gam @ Q).real
    # modes whose whole contribution from a chunk's start on is below 1e-17 of the output's
    # scale are left out of that chunk (fast modes die out within a few steps): a change at
    # the rounding level only
    kmag = np.abs(K).max(axis=0)
    scale = float(np.abs(y0).max() + np.abs(y1).max() * n * h + kmag.sum()) or 1.0
    cx = lam.imag != 0
    Y = np.empty((C.shape[0], n))
    for k0 in range(0, n, chunk):
        L = min(n, k0 + chunk) - k0
        t0 = k0 * h
        live = kmag * np.exp(lam.real * t0) > 1e-17 * scale
        c, r = live & cx, live & ~cx
        lc, lr = lam[c], lam[r].real
        nc, nr = lc.size, lr.size
        E = np.empty((2 * nc + nr, L))
        if nc:
            Ec = np.empty((nc, L), complex)
            Ec[:, 0] = np.exp(lc * t0)
            Ec[:, 1:] = np.exp(lc * h)[:, None]
            np.cumprod(Ec, axis=1, out=Ec)
            E[:nc] = Ec.real
            E[nc : 2 * nc] = Ec.imag
        if nr:
            Er = E[2 * nc :]
            Er[:, 0] = np.exp(lr * t0)
            Er[:, 1:] = np.exp(lr * h)[:, None]
            np.cumprod(Er, axis=1, out=Er)
        F = np.hstack([-K[:, c].real, K[:, c].imag, -K[:, r].real])  # -Re(K exp(lam t))
        t = t0 + h * np.arange(L)
        np.matmul(F, E, out=Y[:, k0 : k0 + L])
        Y[:, k0 : k0 + L] += y0[:, None] + y1[:, None] * t[None, :]
    return Y
