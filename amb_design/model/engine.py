"""The evaluation engine: balancing, eigen-decomposition, participation, frequency responses.

Every layer (analysis, maneuver, feedforward, tuning, gates, report) evaluates the closed loop
through these functions; time propagation is in :mod:`amb_design.model.propagate`, the frequency
grids, root finder and peak refinement in :mod:`amb_design.model.search`.

The conditioning rule (the one place it is decided)
---------------------------------------------------
A modal (eigenvector) evaluation is used when the eigenvector matrix ``V`` of the balanced
``A`` satisfies

    kappa_1(V) = ||V||_1 ||V^-1||_1 < EIG_COND_LIMIT = 1e5,

otherwise a backward-stable route: the complex Schur form ``A = Z T Z^H`` with a back
substitution vectorized over frequencies (frequency responses), a plain step recurrence (time
propagation), or a typed :class:`~amb_design.errors.SolverFailure` where no such route exists
(the batched closed-form feedforward responses). Why this rule: the residue sum
``sum_k (C v_k)(w_k^T B)/(x - lambda_k)`` loses about ``kappa(V)`` times the unit roundoff
relative to the size of its terms, so 1e5 keeps the modal answer within ~1e-11 of its terms,
well inside the 1e-9 the benchmarks and tests ask of every response. The 1-norm is used because
``V^-1`` is needed anyway and ``kappa_1`` then costs two column sums (no SVD); it is within a
factor ``n`` of the 2-norm condition number. Eigenvalues that are exactly repeated with a
defective eigenspace make ``kappa`` infinite and take the other route automatically.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._repr import short_repr
from ..errors import InputError
from .blas import blas1

__all__ = [
    "EIG_COND_LIMIT",
    "Eigen",
    "Responses",
    "balancing_scale",
    "direct_response",
    "eigen",
    "factorize",
    "modal_condition",
    "participation",
    "pencil_qz",
    "pencil_solve",
    "solve_at",
]

#: Largest kappa_1(V) of an eigenvector matrix that the modal routes accept (see the module).
EIG_COND_LIMIT = 1e5
#: Largest M*N*K of one matrix product in the evaluation loops (keeps each product small).
_GEMM_CHUNK = 200_000


# --------------------------------------------------------------------------------------------
# balancing
# --------------------------------------------------------------------------------------------
def balancing_scale(A: np.ndarray) -> np.ndarray:
    """Diagonal power-of-two scale ``T`` balancing ``A`` (:func:`scipy.linalg.matrix_balance`,
    no permutation): ``T^-1 A T`` has rows and columns of comparable norm; exact in binary
    floating point.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[1.0, 1e6], [1e-6, 1.0]])
    >>> T = balancing_scale(A)
    >>> bool(np.all(np.log2(T) == np.round(np.log2(T))))   # powers of two: exact
    True
    >>> B = A * T[None, :] / T[:, None]                     # T^-1 A T
    >>> bool(abs(np.log10(abs(B[0, 1] / B[1, 0]))) < 1)     # off-diagonals within a decade
    True
    """
    _, (scale, _) = sla.matrix_balance(np.asarray(A, float), permute=False, separate=True)
    return np.asarray(scale, float)


# --------------------------------------------------------------------------------------------
# eigen-decomposition and the conditioning rule
# --------------------------------------------------------------------------------------------
def modal_condition(V: np.ndarray, Vi: np.ndarray) -> np.ndarray:
    """kappa_1 of eigenvector matrices ``V`` (..., n, n) given their inverses; inf if not finite."""
    with np.errstate(invalid="ignore", over="ignore"):
        c = np.abs(V).sum(axis=-2).max(axis=-1) * np.abs(Vi).sum(axis=-2).max(axis=-1)
    return np.where(np.isfinite(c), c, np.inf)


@short_repr
@dataclass(frozen=True, eq=False)
class Eigen:
    """Eigen-decomposition of a stack of matrices, with the conditioning verdict.

    Attributes
    ----------
    lam : ndarray (..., n) complex
    V, Vi : ndarray (..., n, n) complex
        Eigenvectors (unit 2-norm columns) and their inverse (identity where ``ok`` is False
        and the inverse does not exist).
    cond : ndarray (...)
        kappa_1(V).
    ok : ndarray (...) bool
        ``cond < EIG_COND_LIMIT``: the modal routes may be used.
    """

    lam: np.ndarray
    V: np.ndarray
    Vi: np.ndarray
    cond: np.ndarray
    ok: np.ndarray


def eigen(A: np.ndarray) -> Eigen:
    """Eigenvalues, eigenvectors and the modal verdict of ``A`` (..., n, n) (batched LAPACK).

    Examples
    --------
    >>> import numpy as np
    >>> e = eigen(np.array([[0.0, 1.0], [-4.0, -0.4]]))
    >>> bool(e.ok), np.round(np.sort_complex(e.lam), 3).tolist()
    (True, [(-0.2-1.99j), (-0.2+1.99j)])
    >>> bool(eigen(np.array([[0.0, 0.0], [1.0, 0.0]])).ok)   # a shift register: defective
    False
    """
    A = np.asarray(A, float)
    lam, V = np.linalg.eig(A)
    n = A.shape[-1]
    Vi = np.empty_like(V)
    fin = np.all(np.isfinite(V), axis=(-2, -1))
    # a copy (a single matrix gives a scalar here): an inverse that fails is marked in it
    flat_V, flat_Vi = V.reshape(-1, n, n), Vi.reshape(-1, n, n)
    flat_f = np.array(fin, dtype=bool).reshape(-1)
    try:  # one batched LAPACK call (the same routine per matrix as one call each)
        if not flat_f.all():
            raise np.linalg.LinAlgError
        flat_Vi[...] = np.linalg.inv(flat_V)
    except np.linalg.LinAlgError:  # a singular or non-finite one: matrix by matrix
        for k in range(flat_V.shape[0]):
            try:
                flat_Vi[k] = np.linalg.inv(flat_V[k]) if flat_f[k] else np.eye(n)
            except np.linalg.LinAlgError:
                flat_Vi[k] = np.eye(n)
                flat_f[k] = False
    cond = np.where(flat_f.reshape(np.shape(fin)), modal_condition(V, Vi), np.inf)
    return Eigen(lam, V, Vi, cond, cond < EIG_COND_LIMIT)


def participation(V: np.ndarray) -> np.ndarray:
    """Normalized participation factors |w_ik v_ik| (state i, mode k), columns summing to 1.

    Invariant to diagonal state scaling, so balancing does not change them.
    """
    W = np.linalg.inv(V)
    P = np.abs(np.swapaxes(W, -1, -2) * V)
    return P / np.maximum(P.sum(axis=-2, keepdims=True), 1e-300)


# --------------------------------------------------------------------------------------------
# frequency responses: H(x) = C (x I - A)^-1 B + D at many speeds and frequencies
# --------------------------------------------------------------------------------------------
@short_repr
@dataclass(frozen=True, eq=False)
class Responses:
    """A stack of factorized systems (one per speed), evaluable at any frequency.

    Built by :func:`factorize`. At speed ``k`` the system is either in modal form
    (``modal[k]``: ``left = C V``, ``right = V^-1 B``, ``lam`` the eigenvalues) or in complex
    Schur form (``left = C Z``, ``right = Z^H B``, ``schur[k]`` the triangular factor, ``lam``
    its diagonal). ``x = j w`` for a continuous and ``x = exp(j w Ts)`` for a sampled system.

    Attributes
    ----------
    dt : float
    lam : ndarray (S, n) complex
    modal : ndarray (S,) bool
    left : ndarray (S, p, n) complex
    right : ndarray (S, n, m) complex
    D : ndarray (S, p, m)
    schur : dict of int to ndarray (n, n)
    """

    dt: float
    lam: np.ndarray
    modal: np.ndarray
    left: np.ndarray
    right: np.ndarray
    D: np.ndarray
    schur: dict

    @property
    def shape(self) -> tuple[int, int, int]:
        """(speeds, outputs, inputs)."""
        return self.lam.shape[0], self.D.shape[1], self.D.shape[2]

    def variable(self, omega) -> np.ndarray:
        """The evaluation variable at angular frequencies ``omega`` (rad/s)."""
        omega = np.asarray(omega, float)
        return np.exp(1j * omega * self.dt) if self.dt else 1j * omega

    def sub(self, rows, cols) -> Responses:
        """The same factorizations restricted to outputs ``rows`` and inputs ``cols``."""
        rows, cols = list(rows), list(cols)
        return Responses(
            self.dt,
            self.lam,
            self.modal,
            self.left[:, rows],
            self.right[:, :, cols],
            self.D[:, rows][:, :, cols],
            self.schur,
        )

    def block(self, k: int, omega) -> np.ndarray:
        """The full response at speed ``k`` on ``omega`` (rad/s): shape (F, p, m)."""
        return self.evaluate(k, self.variable(omega))

    def evaluate(self, k: int, x) -> np.ndarray:
        """``C (x I - A)^-1 B + D`` of speed ``k`` at complex points ``x``: shape (F, p, m)."""
        x = np.atleast_1d(np.asarray(x, complex))
        _, p, m = self.shape
        n = self.lam.shape[1]
        if self.modal[k]:
            R = (self.left[k][:, :, None] * self.right[k][None, :, :]).transpose(1, 0, 2)
            R = np.ascontiguousarray(R.reshape(n, p * m))
            H = np.empty((x.size, p * m), complex)
            rows = max(16, _GEMM_CHUNK // max(n * p * m, 1))
            for a in range(0, x.size, rows):
                G = 1.0 / (x[a : a + rows, None] - self.lam[k][None, :])
                np.matmul(G, R, out=H[a : a + rows])
            H += self.D[k].ravel()
            return H.reshape(x.size, p, m)
        X = _schur_solve(self.schur[k], self.right[k], x)  # (n, m, F)
        H = (self.left[k] @ X.reshape(n, m * x.size)).reshape(p, m, x.size)
        return np.moveaxis(H, -1, 0) + self.D[k]

    def grid(self, omega) -> np.ndarray:
        """Responses at every speed on one grid ``omega`` (rad/s): shape (S, F, p, m)."""
        S, p, m = self.shape
        omega = np.atleast_1d(np.asarray(omega, float))
        out = np.empty((S, omega.size, p, m), complex)
        for k in range(S):
            out[k] = self.block(k, omega)
        return out

    def diagonal(self, k, W) -> np.ndarray:
        """Diagonal entries ``H[k_q, c, c]`` (c < min(p, m)) on per-speed grids.

        ``k`` (K,) speed indices, ``W`` (K, F) angular frequencies (rad/s); returns (K, F, J).
        One reciprocal per mode and frequency is shared by the J channels of a speed.
        """
        k = np.atleast_1d(np.asarray(k, int))
        W = np.atleast_2d(np.asarray(W, float))
        J = min(self.D.shape[1], self.D.shape[2])
        c = np.arange(J)
        out = np.empty((k.size, W.shape[1], J), complex)
        md = self.modal[k]
        qm = np.flatnonzero(md)
        if qm.size:
            kq = k[qm]
            R = self.left[kq][:, c, :].transpose(0, 2, 1) * self.right[kq][:, :, c]  # (K, n, J)
            G = self._resolvent_diag(W[qm], self.lam[kq])
            out[qm] = np.einsum("kfn,knj->kfj", G, R)
        for q in np.flatnonzero(~md):
            kb = int(k[q])
            x = self.variable(W[q])
            X = _schur_solve(self.schur[kb], self.right[kb][:, c], x)  # (n, J, F)
            out[q] = np.einsum("jn,njf->fj", self.left[kb][c], X)
        out += np.einsum("kjj->kj", self.D[k][:, c][:, :, c])[:, None, :]
        return out

    def _resolvent_diag(self, W, lam):
        """``1/(x - lambda)`` for grids W (K, F) and eigenvalues lam (K, n): (K, F, n)."""
        if self.dt:
            return _reciprocal(self.variable(W)[:, :, None] - lam[:, None, :])
        zr = np.broadcast_to(-lam.real[:, None, :], (*W.shape, lam.shape[1]))
        zi = W[:, :, None] - lam.imag[:, None, :]
        d = zr * zr + zi * zi
        out = np.empty(zi.shape, complex)
        np.divide(zr, d, out=out.real)
        np.divide(zi, d, out=out.imag)
        np.negative(out.imag, out=out.imag)
        return out

    def entries(self, k, i, j):
        """An evaluator of the entries ``H[k_q, i_q, j_q]`` for fixed triples (Q,).

        Returns ``f(omega)`` with ``omega`` of shape (Q,) or (Q, Z) (rad/s), giving values of
        the same shape.
        """
        k, i, j = (np.atleast_1d(np.asarray(v, int)) for v in (k, i, j))
        Q = k.size
        md = self.modal[k]
        qm = np.flatnonzero(md)
        lam = self.lam[k[qm]][:, None, :]  # (Qm, 1, n)
        r = (self.left[k[qm], i[qm], :] * self.right[k[qm], :, j[qm]])[:, None, :]  # (Qm, 1, n)
        d = self.D[k, i, j]
        groups = [(kb, np.flatnonzero(~md & (k == kb))) for kb in np.unique(k[~md])]

        def f(omega):
            omega = np.asarray(omega, float)
            w2 = omega.reshape(Q, -1)
            x = self.variable(w2)
            out = np.empty(w2.shape, complex)
            if qm.size:
                # an elementwise product and a sum over the modes (no BLAS call whose blocking
                # could depend on how many entries are asked together): each entry is the same
                # to the last bit whether evaluated alone or in a batch
                out[qm] = (r * _reciprocal(x[qm][:, :, None] - lam)).sum(axis=-1)
            for kb, sel in groups:
                for jv in np.unique(j[sel]):
                    s2 = sel[j[sel] == jv]
                    Z = w2.shape[1]
                    X = _schur_solve(self.schur[kb], self.right[kb][:, [jv]], x[s2].ravel())
                    Xr = X[:, 0, :].reshape(-1, s2.size, Z)
                    out[s2] = np.einsum("qn,nqz->qz", self.left[kb][i[s2]], Xr)
            out += d[:, None]
            return out.reshape(omega.shape)

        return f


def _reciprocal(z: np.ndarray) -> np.ndarray:
    """1/z elementwise in real arithmetic (faster than numpy's scaled complex division; the
    arguments here are x - lambda, far from overflow)."""
    zr, zi = z.real, z.imag
    d = zr * zr + zi * zi
    out = np.empty(z.shape, complex)
    out.real = zr / d
    out.imag = -zi / d
    return out


def _schur_solve(T: np.ndarray, right: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``(x I - T)^-1 right`` for upper-triangular ``T`` at every ``x``: shape (n, m, F)."""
    n, m = right.shape
    F = x.size
    X = np.empty((n, m, F), complex)
    for a in range(n - 1, -1, -1):
        acc = np.repeat(right[a][:, None], F, axis=1).astype(complex)
        if a < n - 1:
            acc = acc + (T[a, a + 1 :] @ X[a + 1 :].reshape(n - 1 - a, m * F)).reshape(m, F)
        X[a] = acc / (x - T[a, a])
    return X


def factorize(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    dt: float = 0.0,
    method: str = "auto",
    eig: Eigen | None = None,
) -> Responses:
    """Factorize systems for fast frequency evaluation (see :class:`Responses`).

    Parameters
    ----------
    A, B, C, D : ndarray
        One system ((n, n), (n, m), (p, n), (p, m)) or a stack over speeds (leading axis S).
        Balanced matrices are best (see :class:`~amb_design.model.family.ClosedLoopFamily`).
    dt : float
        0 (continuous) or the sampling period (s).
    method : {"auto", "eig", "schur"}
        ``"auto"`` applies the conditioning rule of this module per speed.
    eig : Eigen, optional
        A decomposition of ``A`` already computed (reused, not recomputed).

    Examples
    --------
    >>> import numpy as np
    >>> r = factorize(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1)))
    >>> complex(r.block(0, [1.0])[0, 0, 0])
    (0.5-0.5j)
    """
    if method not in ("auto", "eig", "schur"):
        raise InputError("method", f"expected 'auto', 'eig' or 'schur'; got {method!r}")
    A = np.asarray(A, float)
    one = A.ndim == 2
    A = A[None] if one else A
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    D = np.asarray(D, float)
    B = B[None] if B.ndim == 2 else B
    C = C[None] if C.ndim == 2 else C
    D = D[None] if D.ndim == 2 else D
    S, n = A.shape[0], A.shape[1]
    B = np.broadcast_to(B, (S, *B.shape[1:]))
    C = np.broadcast_to(C, (S, *C.shape[1:]))
    D = np.broadcast_to(D, (S, *D.shape[1:]))
    p, m = D.shape[1], D.shape[2]
    lam = np.empty((S, n), complex)
    left = np.empty((S, p, n), complex)
    right = np.empty((S, n, m), complex)
    modal = np.zeros(S, bool)
    schur = {}
    if method != "schur":
        e = eigen(A) if eig is None else eig
        use = np.ones(S, bool) if method == "eig" else e.ok.reshape(S)
        lam[:] = e.lam.reshape(S, n)
        V, Vi = e.V.reshape(S, n, n), e.Vi.reshape(S, n, n)
        if np.any(use):
            left[use] = C[use] @ V[use]
            right[use] = Vi[use] @ B[use]
        modal = use
    for k in np.flatnonzero(~modal):
        Tr, Zr = sla.schur(A[k], output="real")
        T, Z = sla.rsf2csf(Tr, Zr)
        schur[int(k)] = T
        lam[k] = np.diag(T)
        left[k] = C[k] @ Z
        right[k] = Z.conj().T @ B[k]
    return Responses(float(dt), lam, modal, left, right, np.array(D), schur)


def direct_response(A, B, C, D, x: np.ndarray) -> np.ndarray:
    """Reference: solve ``(x I - A) X = B`` at every ``x`` (dense LU), shape (F, p, m)."""
    x = np.atleast_1d(np.asarray(x, complex))
    n = A.shape[0]
    M = x[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (x.size, *B.shape)))
    return np.einsum("pj,fjm->fpm", C, X) + D


def family_responses(
    fam, speeds: Sequence[float], inputs: Sequence[str], outputs: Sequence[str], method="auto"
) -> Responses:
    """:func:`factorize` of a :class:`~amb_design.model.family.ClosedLoopFamily` at ``speeds``
    from the named ``inputs`` to ``outputs`` (balanced realization)."""
    ii, oo = fam.input_index(list(inputs)), fam.output_index(list(outputs))
    A = fam.A_stack(speeds)
    T = fam.scale
    Bb = fam.B_stack(speeds)[:, :, ii] / T[None, :, None]
    Cb, Db = fam.outputs_at(speeds, oo, ii)  # stacks when a controller output varies
    return factorize(A, Bb, Cb, Db, fam.dt, method)


def solve_at(A, B, C, D, x, U) -> np.ndarray:
    """``C_k (x_k I - A_k)^-1 B_k U_k + D_k U_k`` for a stack of systems, each at its own point.

    One LU solve per system (the synchronous response of a rotor: speed k evaluated at its own
    ``x_k = j n W_k``), batched over the stack. This is the engine's evaluator for one point per
    system; :class:`Responses` is the one for many points per system.

    Parameters
    ----------
    A : ndarray (S, n, n)
    B : ndarray (S, n, m)
    C : ndarray (p, n) or (S, p, n)
    D : ndarray (p, m) or (S, p, m)
    x : array_like (S,) complex
        ``j w`` (continuous) or ``exp(j w Ts)`` (sampled) per system.
    U : array_like (S, m) or (S, m, r) complex
        Input amplitudes per system (r columns: r separate excitations).

    Returns
    -------
    ndarray (S, p) or (S, p, r) complex

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[[-1.0]], [[-2.0]]])
    >>> B, C, D = np.ones((2, 1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    >>> Y = solve_at(A, B, C, D, [1j, 1j], np.ones((2, 1)))
    >>> np.round(Y[:, 0], 6).tolist()
    [(0.5-0.5j), (0.4-0.2j)]
    """
    A = np.asarray(A, float)
    S, n = A.shape[0], A.shape[1]
    U = np.asarray(U, complex)
    vec = U.ndim == 2
    U = U[:, :, None] if vec else U
    x = np.asarray(x, complex).reshape(S)
    M = -A.astype(complex)
    idx = np.arange(n)
    M[:, idx, idx] += x[:, None]
    rhs = np.matmul(np.asarray(B, float), U)
    X = np.linalg.solve(M, rhs)
    C = np.asarray(C, float)
    D = np.asarray(D, float)
    Y = np.matmul(C, X) + np.matmul(D, U)
    return Y[:, :, 0] if vec else Y


def pencil_solve(A0, A1, B0, B1, C, D, speeds, harmonic, U, qz=None) -> np.ndarray:
    """``C X + D U`` with ``(j n W I - A0 - W A1) X = (B0 + W B1) U`` at many speeds W of one
    affine family, from one complex QZ decomposition.

    At ``x = j n W`` the matrix is the pencil ``W E - A0`` with ``E = j n I - A1``; the
    generalized Schur form ``A0 = Q S_A Z^H``, ``E = Q S_E Z^H`` (both triangular, unitary
    ``Q, Z``: backward stable) turns each speed into one triangular solve
    ``(W S_E - S_A) y = Q^H (B0 + W B1) U``, ``X = Z y``: O(n^2) per speed, vectorized over the
    speeds (the ``E`` of a speed-tracking notch is singular, which QZ does not mind). A speed
    where ``W S_E - S_A`` has a zero diagonal entry has a closed-loop pole on ``j n W``: no
    steady state (inf or nan there).

    Parameters
    ----------
    A0, A1 : ndarray (n, n)
    B0, B1 : ndarray (n, m)
    C : ndarray (p, n)
    D : ndarray (p, m)
    speeds : ndarray (S,)
        rad/s.
    harmonic : int
    U : ndarray (S, m, r) complex
    qz : tuple, optional
        ``(S_A, S_E, Q, Z)`` of ``(A0, j n I - A1)`` already computed (:func:`pencil_qz`).

    Returns
    -------
    ndarray (S, p, r) complex

    Examples
    --------
    >>> import numpy as np
    >>> A0, A1 = np.array([[-1.0]]), np.array([[0.0]])
    >>> B0, B1, C, D = np.ones((1, 1)), np.zeros((1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    >>> Y = pencil_solve(A0, A1, B0, B1, C, D, np.array([1.0]), 1, np.ones((1, 1, 1)))
    >>> complex(np.round(Y[0, 0, 0], 12))
    (0.5-0.5j)
    """
    sp = np.asarray(speeds, float)
    U = np.asarray(U, complex)
    S, r = sp.size, U.shape[2]
    SA, SE, Q, Z = pencil_qz(A0, A1, harmonic) if qz is None else qz
    n = SA.shape[0]
    Qh = Q.conj().T
    QB0, QB1, CZ = Qh @ B0, Qh @ B1, C @ Z
    # right-hand sides, state-major: (n, S*r) so each step of the back substitution is a gemv
    rhs = np.matmul(QB0[None], U) + sp[:, None, None] * np.matmul(QB1[None], U)  # (S, n, r)
    rhs = np.ascontiguousarray(rhs.transpose(1, 0, 2).reshape(n, S * r))
    w = np.repeat(sp, r)
    y = np.empty_like(rhs)
    P = np.stack([-SE, SA], axis=1)  # row a: [-S_E[a], S_A[a]], one product per step
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / (w[None, :] * np.diag(SE)[:, None] - np.diag(SA)[:, None])  # (n, S r)
        y[n - 1] = rhs[n - 1] * inv[n - 1]
        for a in range(n - 2, -1, -1):
            t = P[a, :, a + 1 :] @ y[a + 1 :]  # (2, S r)
            y[a] = (rhs[a] + w * t[0] + t[1]) * inv[a]
    Y = (CZ @ y).reshape(CZ.shape[0], S, r).transpose(1, 0, 2)
    return Y + np.matmul(D[None], U)


def pencil_qz(A0, A1, harmonic: int = 1):
    """Complex QZ ``(S_A, S_E, Q, Z)`` of the synchronous pencil ``(A0, j n I - A1)``:
    ``A0 = Q S_A Z^H``, ``j n I - A1 = Q S_E Z^H`` (see :func:`pencil_solve`)."""
    n = A0.shape[0]
    E = 1j * harmonic * np.eye(n) - A1
    return sla.qz(np.asarray(A0, complex), E, output="complex")


@blas1
def family_synchronous(fam, speeds, inputs: Sequence[str], outputs: Sequence[str], U, harmonic=1):
    """Steady-state response of a :class:`~amb_design.model.family.ClosedLoopFamily` to inputs
    at ``harmonic`` times the rotor speed, at every speed, on the balanced loop: continuous,
    :func:`pencil_solve` per affine speed band (one QZ, then one triangular solve per speed);
    sampled, :func:`solve_at` at the loop's own ``z = exp(j n W Ts)`` (one LU per speed).

    Parameters
    ----------
    fam : ClosedLoopFamily
    speeds : array_like (S,)
        Rotor speeds W (rad/s).
    inputs, outputs : sequence of str
        Signal names.
    U : array_like (S, len(inputs)) or (S, len(inputs), r) complex
        Input phasors per speed (``u(t) = Re(U exp(j n W t))``).
    harmonic : int
        n.

    Returns
    -------
    ndarray (S, len(outputs)) or (S, len(outputs), r) complex
        Output phasors.
    """
    sp = np.atleast_1d(np.asarray(speeds, float))
    ii, oo = fam.input_index(list(inputs)), fam.output_index(list(outputs))
    T = fam.scale
    C, D = fam.outputs_at(sp, oo, ii)
    if fam.dt or fam.outputs_vary:  # per speed (sampled, or a speed-dependent controller)
        if not fam.dt:
            A = fam.A_stack(sp)
            B = fam.B_stack(sp)[:, :, ii] / T[None, :, None]
            return solve_at(A, B, C, D, 1j * harmonic * sp, U)
        A = fam.A_stack(sp)
        B = fam.B_stack(sp)[:, :, ii] / T[None, :, None]
        return solve_at(A, B, C, D, np.exp(1j * harmonic * sp * fam.dt), U)
    U = np.asarray(U, complex)
    vec = U.ndim == 2
    U = U[:, :, None] if vec else U
    S = T[None, :] / T[:, None]
    parts = [(-np.inf, np.inf, fam.A0, fam.A1, fam.B0, fam.B1)] if fam.bands == () else fam.bands
    his = np.array([b[1] for b in parts[:-1]])
    k = np.searchsorted(his, sp, side="right")
    out = np.empty((sp.size, len(oo), U.shape[2]), complex)
    for j in np.unique(k):
        sel = k == j
        _, _, A0, A1, B0, B1 = parts[j][:6]
        key = ("qz", int(j), int(harmonic))
        qz = fam._pencils.get(key)
        if qz is None:  # the family is immutable: its factorizations can be kept
            qz = fam._pencils[key] = pencil_qz(A0 * S, A1 * S, harmonic)
        out[sel] = pencil_solve(
            None,
            None,
            B0[:, ii] / T[:, None],
            B1[:, ii] / T[:, None],
            C,
            D,
            sp[sel],
            harmonic,
            U[sel],
            qz=qz,
        )
    return out[:, :, 0] if vec else out
