"""Numerical core of the analyses: the closed loop over speed, balanced, and fast solvers.

The seed closed loop is badly scaled (state rows from 1 to 1e10 when the controller works in
ADC counts). Every analysis here works on one *balanced* realization per design: a diagonal,
power-of-two similarity ``T`` from :func:`scipy.linalg.matrix_balance` computed once at the
highest speed of interest and applied at every speed (so eigenvectors at different speeds live
in the same coordinates, which mode tracking needs). Powers of two make the scaling exact.

Frequency responses at one speed are evaluated from an eigendecomposition of the balanced
``A`` (``H(x) = sum_k R_k / (x - lambda_k) + D``, one matrix product over all frequencies) when
the eigenvector matrix is well conditioned, and otherwise from the complex Schur form
``A = Z T Z^H`` by a back substitution vectorized over frequencies (backward stable). Both are
checked against direct solves of ``(x I - A) X = B`` in ``tests/test_analysis_freq.py``.
"""

from __future__ import annotations

import contextlib
import functools
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.linalg as sla

from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import closed_loop, closed_loop_family

__all__ = ["SpeedFamily", "default_omega", "default_speeds", "speed_family"]

#: Eigenvector-matrix condition number above which the Schur route is used.
EIG_COND_LIMIT = 1e5
#: Largest M*N*K of one matrix product in the evaluation loops (keeps BLAS single-threaded).
_GEMM_CHUNK = 200_000

MECH_STATES = ("x", "beta", "y", "alpha", "x_dot", "beta_dot", "y_dot", "alpha_dot")
POS_STATES = ("x", "beta", "y", "alpha")
BASE_STATES = ("theta_x", "theta_y", "theta_x_dot", "theta_y_dot")

SENSOR_IN = tuple(f"d_sensor_{c}" for c in CHANNELS)
SENSOR_OUT = tuple(f"sensor_{c}" for c in CHANNELS)
AMP_IN = tuple(f"d_amp_{c}" for c in CHANNELS)
AMP_OUT = tuple(f"amp_in_{c}" for c in CHANNELS)


# --------------------------------------------------------------------------------------------
# BLAS threads. The products here are small (20-40 states, 4-8 channels, <= 2000 frequencies);
# OpenBLAS still splits some of them over threads, and on a loaded machine (the CI box runs
# several jobs on 2 cores) its spinning threads make them several times slower than one
# thread (measured: analyze() 4.3 s -> 1.8 s, worst_case() 11.5 s -> 3.1 s). Public entry
# points therefore run with one BLAS thread and restore the previous setting on exit; nothing
# changes at import. Set LIMIT_BLAS_THREADS = False to opt out.
# --------------------------------------------------------------------------------------------
LIMIT_BLAS_THREADS = True
_blas_state = threading.local()
_controller = None


@contextlib.contextmanager
def single_blas_thread():
    """Run the enclosed code with one BLAS thread (threadpoolctl), restoring the count after."""
    global _controller
    depth = getattr(_blas_state, "depth", 0)
    if depth or not LIMIT_BLAS_THREADS:
        _blas_state.depth = depth + 1
        try:
            yield
        finally:
            _blas_state.depth = depth
        return
    from threadpoolctl import ThreadpoolController

    if _controller is None:
        _controller = ThreadpoolController()
    _blas_state.depth = 1
    try:
        with _controller.limit(limits=1, user_api="blas"):
            yield
    finally:
        _blas_state.depth = 0


def blas1(func):
    """Decorator: run ``func`` under :func:`single_blas_thread`."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return func(*args, **kwargs)

    return wrapper


def check_speeds(speeds, field: str = "speeds") -> np.ndarray:
    """Validate a 1-D array of finite speeds (rad/s)."""
    arr = np.atleast_1d(np.asarray(speeds, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise InputError(field, f"expected a non-empty 1-D array of speeds (rad/s); got {speeds!r}")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, f"speeds must be finite (rad/s); got {arr}")
    return arr


def check_omega(omega, design: Design, field: str = "freqs") -> np.ndarray:
    """Validate angular frequencies (rad/s): positive, increasing, below Nyquist if sampled."""
    arr = np.atleast_1d(np.asarray(omega, dtype=float))
    if arr.ndim != 1 or arr.size < 2:
        raise InputError(field, f"expected a 1-D array of >= 2 frequencies (rad/s); got {omega!r}")
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0) and np.all(np.diff(arr) > 0)):
        raise InputError(field, "frequencies must be finite, > 0 rad/s and increasing")
    Ts = design.controller.Ts
    if Ts > 0 and arr[-1] > np.pi / Ts * (1 + 1e-12):
        raise InputError(
            field, f"frequencies must be <= the Nyquist frequency pi/Ts = {np.pi / Ts:g} rad/s"
        )
    return arr


def default_speeds(design: Design, n: int = 50) -> np.ndarray:
    """``n`` equally spaced speeds over ``design.speed`` (rad/s)."""
    return np.linspace(design.speed.min, design.speed.max, n)


def default_omega(design: Design, n: int = 2000) -> np.ndarray:
    """``n`` log-spaced angular frequencies (rad/s): 0.01 Hz to 10 kHz, or to 0.999 Nyquist.

    The low end reaches below the integrator corner, where an AMB loop (open-loop unstable)
    has the phase crossover of its lower gain margin.
    """
    hi = 2 * np.pi * 1e4
    if design.controller.sampled:
        hi = min(hi, 0.999 * np.pi / design.controller.Ts)
    return np.logspace(np.log10(2 * np.pi * 0.01), np.log10(hi), n)


@dataclass(frozen=True)
class SpeedFamily:
    """The closed loop of a design as a function of rotor speed, in balanced coordinates.

    Attributes
    ----------
    design : Design
    dt : float
        0 for continuous, else the sampling period Ts (s).
    inputs, outputs, states : tuple of str
        Signal and state names (as :func:`amb_design.closed_loop`).
    scale : ndarray
        Balancing scale ``T`` (state ``i`` of the balanced system is ``x_i / T_i``).
    """

    design: Design
    dt: float
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]
    scale: np.ndarray
    _affine: tuple | None
    _controller: object
    _memo: dict = field(default_factory=dict, repr=False, compare=False)

    # ---- matrices ---------------------------------------------------------------------------
    def raw(self, speed: float):
        """Unbalanced (A, B, C, D) at ``speed`` (rad/s)."""
        if self._affine is not None:
            A0, A1, B0, B1, C, D = self._affine
            return A0 + speed * A1, B0 + speed * B1, C, D
        # sampled designs are rebuilt per speed (exact ZOH); a pure memo of the rebuilds
        key = float(speed)
        if key not in self._memo:
            if len(self._memo) > 4096:
                self._memo.clear()
            if self._controller is None:
                if "family" not in self._memo:
                    self._memo["family"] = closed_loop_family(self.design)
                m = self._memo["family"].at(key)
            else:
                cl = closed_loop(self.design, key, self._controller)
                m = (cl.A, cl.B, cl.C, cl.D)
            self._memo[key] = m
        return self._memo[key]

    def at(self, speed: float):
        """Balanced (A, B, C, D) at ``speed`` (rad/s)."""
        A, B, C, D = self.raw(speed)
        T = self.scale
        return A * (T[None, :] / T[:, None]), B / T[:, None], C * T[None, :], D

    def A_stack(self, speeds: np.ndarray) -> np.ndarray:
        """Balanced A at every speed, shape (n_speeds, n, n)."""
        T = self.scale
        S = T[None, :] / T[:, None]
        if self._affine is not None:
            A0, A1 = self._affine[0] * S, self._affine[1] * S
            return A0[None] + np.asarray(speeds)[:, None, None] * A1[None]
        return np.stack([self.raw(w)[0] * S for w in speeds])

    # ---- names --------------------------------------------------------------------------------
    def idx_in(self, names: Sequence[str]) -> list[int]:
        """Input columns of ``names``."""
        return [self.inputs.index(n) for n in names]

    def idx_out(self, names: Sequence[str]) -> list[int]:
        """Output rows of ``names``."""
        return [self.outputs.index(n) for n in names]

    def state_idx(self, names: Sequence[str]) -> list[int]:
        """Indices of the states in ``names`` that exist."""
        return [self.states.index(n) for n in names if n in self.states]

    @property
    def free_base(self) -> bool:
        """True for a coupled base without attitude loop (its rigid-body modes are excluded)."""
        b = self.design.base
        return b.model == "coupled" and b.attitude_bandwidth == 0.0

    def to_s(self, eig: np.ndarray) -> np.ndarray:
        """Continuous-equivalent eigenvalues s (rad/s): identity, or log(z)/Ts if sampled."""
        if not self.dt:
            return eig
        z = eig.astype(complex)
        z = np.where(np.abs(z) < 1e-300, 1e-300, z)  # deadbeat (delay) states: z = 0
        return np.log(z) / self.dt


def speed_family(
    design: Design, controller: ct.LTI | None = None, speed_ref: float | None = None
) -> SpeedFamily:
    """Build the balanced closed-loop family of ``design``.

    Parameters
    ----------
    design : Design
    controller : control.LTI, optional
        Replaces the design's PID (see :func:`amb_design.closed_loop`).
    speed_ref : float, optional
        Speed (rad/s) at which the balancing scale is computed; default the largest
        ``|speed|`` of ``design.speed``.
    """
    if not isinstance(design, Design):
        raise InputError("design", f"expected an amb_design.Design; got {type(design).__name__}")
    if speed_ref is None:
        speed_ref = max(abs(design.speed.min), abs(design.speed.max), 100 * RPM)
    sampled = design.controller.sampled
    if controller is None:
        fam = closed_loop_family(design)
        names = fam.inputs, fam.outputs, fam.states
        affine = None if sampled else (fam.A0, fam.A1, fam.B0, fam.B1, fam.C, fam.D)
    else:
        c0 = closed_loop(design, 0.0, controller)
        names = tuple(c0.input_labels), tuple(c0.output_labels), tuple(c0.state_labels)
        affine = None
        if not sampled:
            c1 = closed_loop(design, 1.0, controller)
            affine = (c0.A, c1.A - c0.A, c0.B, c1.B - c0.B, c0.C, c0.D)
    tmp = SpeedFamily(
        design,
        design.controller.Ts if sampled else 0.0,
        *names,
        np.ones(len(names[2])),
        affine,
        controller,
    )
    A_ref = np.abs(tmp.raw(speed_ref)[0]) + np.abs(tmp.raw(0.0)[0])
    _, (scale, _) = sla.matrix_balance(A_ref, permute=False, separate=True)
    return SpeedFamily(design, tmp.dt, *names, np.asarray(scale, float), affine, controller)


# --------------------------------------------------------------------------------------------
# One speed: a factorization that evaluates H(x) = C (x I - A)^-1 B + D at many x quickly
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Resolvent:
    """A factorized system at one speed, restricted to some inputs and outputs.

    ``evaluate(x)`` returns ``C (x I - A)^-1 B + D`` for each complex ``x`` (``s = j w`` for a
    continuous, ``z = exp(j w Ts)`` for a sampled design), shape (len(x), p, m).
    """

    method: str
    lam: np.ndarray
    left: np.ndarray  # eig: C V (p, n); schur: C Z
    right: np.ndarray  # eig: V^-1 B (n, m); schur: Z^H B
    T: np.ndarray | None  # schur: upper triangular factor
    D: np.ndarray
    dt: float

    def variable(self, omega: np.ndarray) -> np.ndarray:
        """The evaluation variable at angular frequencies ``omega`` (rad/s)."""
        omega = np.asarray(omega, float)
        return np.exp(1j * omega * self.dt) if self.dt else 1j * omega

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, complex))
        p, m = self.D.shape
        n = self.lam.size
        if self.method == "eig":
            R = (self.left[:, :, None] * self.right[None, :, :]).transpose(1, 0, 2)
            R = np.ascontiguousarray(R.reshape(n, p * m))
            G = 1.0 / (x[:, None] - self.lam[None, :])
            H = np.empty((x.size, p * m), complex)
            # chunks small enough for single-threaded BLAS: on a loaded machine the threaded
            # path of these small products is several times slower
            rows = max(16, _GEMM_CHUNK // max(n * p * m, 1))
            for a in range(0, x.size, rows):
                np.matmul(G[a : a + rows], R, out=H[a : a + rows])
            H += self.D.ravel()
            return H.reshape(x.size, p, m)
        T, F = self.T, x.size
        X = np.empty((n, m, F), complex)
        for i in range(n - 1, -1, -1):
            acc = np.repeat(self.right[i][:, None], F, axis=1).astype(complex)
            if i < n - 1:
                acc = acc + (T[i, i + 1 :] @ X[i + 1 :].reshape(n - 1 - i, m * F)).reshape(m, F)
            X[i] = acc / (x - T[i, i])
        H = (self.left @ X.reshape(n, m * F)).reshape(p, m, F)
        return np.moveaxis(H, -1, 0) + self.D

    def response(self, omega: np.ndarray) -> np.ndarray:
        """Frequency response at ``omega`` (rad/s), shape (len(omega), p, m)."""
        return self.evaluate(self.variable(omega))

    def sub(self, rows, cols) -> Resolvent:
        """The same factorization restricted to outputs ``rows`` and inputs ``cols``."""
        rows, cols = list(rows), list(cols)
        return Resolvent(
            self.method,
            self.lam,
            self.left[rows],
            self.right[:, cols],
            self.T,
            self.D[np.ix_(rows, cols)],
            self.dt,
        )

    def diag_points(self, omega: np.ndarray, j: np.ndarray) -> np.ndarray:
        """``H[omega_k, j_k, j_k]`` for paired arrays ``omega`` (rad/s) and ``j`` (indices)."""
        omega = np.atleast_1d(np.asarray(omega, float))
        j = np.broadcast_to(np.asarray(j, int), omega.shape)
        if self.method == "eig":
            x = self.variable(omega)
            G = 1.0 / (x[:, None] - self.lam[None, :])
            jj = np.arange(self.D.shape[1])
            Rd = self.left[jj].T * self.right[:, jj]  # (n, m): residues of the diagonal
            return np.einsum("kn,nk->k", G, Rd[:, j]) + self.D[j, j]
        out = np.empty(omega.size, complex)
        for jv in np.unique(j):
            sel = j == jv
            out[sel] = self.entry(omega[sel], int(jv), int(jv))
        return out

    def entry(self, omega: np.ndarray, i: int, j: int) -> np.ndarray:
        """One entry ``H[:, i, j]`` at ``omega`` (rad/s), cheaper than :meth:`response`."""
        x = self.variable(np.atleast_1d(omega))
        if self.method == "eig":
            r = self.left[i] * self.right[:, j]
            return (1.0 / (x[:, None] - self.lam[None, :])) @ r + self.D[i, j]
        sub = Resolvent(
            "schur",
            self.lam,
            self.left[[i]],
            self.right[:, [j]],
            self.T,
            self.D[[i]][:, [j]],
            self.dt,
        )
        return sub.evaluate(x)[:, 0, 0]


def resolvent(A, B, C, D, dt: float = 0.0, method: str = "auto") -> Resolvent:
    """Factorize a (balanced) system for fast evaluation; see :class:`Resolvent`."""
    if method not in ("auto", "eig", "schur"):
        raise InputError("method", f"expected 'auto', 'eig' or 'schur'; got {method!r}")
    if method in ("auto", "eig"):
        lam, V = np.linalg.eig(A)
        cond = np.linalg.cond(V)
        if method == "eig" or (np.isfinite(cond) and cond < EIG_COND_LIMIT):
            return Resolvent("eig", lam, C @ V, np.linalg.solve(V, B), None, D, dt)
    Tr, Zr = sla.schur(A, output="real")
    T, Z = sla.rsf2csf(Tr, Zr)
    return Resolvent("schur", np.diag(T).copy(), C @ Z, Z.conj().T @ B, T, D, dt)


def resolvent_at(fam: SpeedFamily, speed: float, inputs, outputs, method="auto") -> Resolvent:
    """:class:`Resolvent` of ``fam`` at ``speed`` (rad/s) from ``inputs`` to ``outputs``."""
    A, B, C, D = fam.at(speed)
    ii, oo = fam.idx_in(inputs), fam.idx_out(outputs)
    return resolvent(A, B[:, ii], C[oo], D[np.ix_(oo, ii)], fam.dt, method)


def direct_response(A, B, C, D, x: np.ndarray) -> np.ndarray:
    """Reference: solve ``(x I - A) X = B`` at every ``x`` (dense LU), shape (F, p, m)."""
    x = np.atleast_1d(np.asarray(x, complex))
    n = A.shape[0]
    M = x[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (x.size, *B.shape)))
    return np.einsum("pj,fjm->fpm", C, X) + D


def participation(V: np.ndarray) -> np.ndarray:
    """Normalized participation factors |w_ik v_ik| (state i, mode k), columns summing to 1.

    Invariant to diagonal state scaling, so balancing does not change them.
    """
    W = np.linalg.inv(V)
    P = np.abs(np.swapaxes(W, -1, -2) * V)
    return P / np.maximum(P.sum(axis=-2, keepdims=True), 1e-300)
