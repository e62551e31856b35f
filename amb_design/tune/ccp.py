"""The convex-concave procedure on frequency-domain sensitivity constraints.

At fixed plants ``G`` (counts/count, ``S = (I + G K)^-1``) the controller ``K = sum_j k_j B_j``
is linear in the gains. The ISO 14839-3 constraint of channel ``i``, ``|S_ii| <= Ms``, reads
``|z_i(k)| >= 1/Ms`` with ``z_i = 1/S_ii = 1 + L_i``. Linearized at the iterate ``k0``
(Hast, Astrom, Bernhardsson, Boyd, "PID design by convex-concave optimization", ECC 2013),

    Re(conj(z_i0) z_i(k)) / |z_i0| >= 1/Ms,

is linear in ``k``. For a SISO loop ``z`` is affine in ``k`` and the step keeps the original
constraint (``|z| >= Re(conj(z0) z)/|z0|``); with the other channels closed at the same shared
gains ``z_i`` is a linear-fractional function of ``k``, and the first-order expansion
``z_i(k0) + grad z_i (k - k0)`` stands in for it inside a trust region, each step accepted only
where the exact ``|S|`` at every point holds. Phase 1 (the start violates ``Ms``) maximizes the
smallest ``|z|``; phase 2 minimizes the objective with ``|z| >= 1/Ms``. The subproblem is a
linear (or second-order cone) program solved by Clarabel through cvxpy.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

__all__ = ["Block", "Step", "ccp"]


@dataclass
class Block:
    """One fixed plant: frequencies, plant response and controller basis there.

    G : (F, n, n) complex, plant u -> e; B : (nk, F, n, n) complex, controller basis;
    Gd : (F, n) complex or None, open-loop response of ``e`` to the maneuver input (its
    closed-loop compliance ``S Gd`` enters the objective); proj : (p, n) rows taken of it;
    ref : float, the objective's normalization at this block; tag: what the block is.
    """

    G: np.ndarray
    B: np.ndarray
    Gd: np.ndarray | None = None
    proj: np.ndarray | None = None
    ref: float = 1.0
    tag: object = None
    ms: float | None = None  # this block's own |S| bound (default: the run's Ms)


@dataclass
class Step:
    """One iteration's record."""

    iteration: int
    phase: int
    gains: tuple[float, ...]
    peak_s: float
    objective: float
    trust: float
    accepted: bool
    n_points: int


def _K(B: np.ndarray, k: np.ndarray) -> np.ndarray:
    nk = B.shape[0]
    return (np.asarray(k, complex) @ B.reshape(nk, -1)).reshape(B.shape[1:])


def sensitivity(block, k: np.ndarray) -> np.ndarray:
    """Output sensitivity S (F, n, n) of a block at gains k (the last one is kept: the
    steps ask it several times at the same gains)."""
    key = np.asarray(k, float).tobytes()
    memo = block.__dict__.setdefault("_memo", {})
    if memo.get("key") != key:
        K = _K(block.B, k)
        n = block.G.shape[-1]
        memo["key"], memo["S"] = key, np.linalg.inv(np.eye(n) + block.G @ K)
    return memo["S"]


def peak(blocks: list[Block], k: np.ndarray, Ms: float = 1.0) -> float:
    """Largest |S_ii| over the blocks' points and channels, each block's relative to its own
    bound as ``|S| Ms / ms``."""
    return max(
        float(np.max(np.abs(np.diagonal(sensitivity(b, k), axis1=-2, axis2=-1))))
        * (Ms / b.ms if b.ms else 1.0)
        for b in blocks
    )


def _rows(block: Block, k: np.ndarray):
    """Linearized |z_i| rows: value |z0| (m,) and gradient a (m, nk) of Re(conj z0 z)/|z0|."""
    S = sensitivity(block, k)
    GS = block.G  # (F, n, n)
    n = S.shape[-1]
    Sii = np.diagonal(S, axis1=-2, axis2=-1)  # (F, n)
    z0 = 1.0 / Sii
    # dS_ii/dk_j = -[S G B_j S]_ii
    SG = S @ GS
    d = np.stack([np.diagonal(SG @ Bj @ S, axis1=-2, axis2=-1) for Bj in block.B], -1)  # F,n,nk
    grad = d / (Sii**2)[..., None]
    a = np.real(np.conj(z0)[..., None] * grad) / np.abs(z0)[..., None]
    return np.abs(z0).reshape(-1), a.reshape(-1, len(block.B)), n


def _compliance(block: Block, k: np.ndarray):
    """Tilt compliance q = proj S Gd (p,) and its Jacobian (p, nk), normalized by ref."""
    S = sensitivity(block, k)[0]
    G, Gd, P = block.G[0], block.Gd[0], block.proj
    q = P @ S @ Gd
    J = np.stack([-(P @ S @ G @ Bj[0] @ S @ Gd) for Bj in block.B], -1)
    return q / block.ref, J / block.ref


@dataclass
class TimePeak:
    """A time response written through the frequency response: ``y(t_n) = Re(C Q)`` with
    ``Q(jw_k) = proj S(jw_k) Gd(jw_k) U`` on the frequencies of a periodic (FFT) grid, ``C``
    (T, F) the inverse-transform coefficients times the input's spectrum. Linear in ``Q``,
    so its first-order expansion in the gains is exact to first order.

    G : (F, n, n), B : (nk, F, n, n), Gd : (F, n), proj : (p, n), C : (T, F) complex;
    ref : normalization (the start's peak).
    """

    G: np.ndarray
    B: np.ndarray
    Gd: np.ndarray
    proj: np.ndarray
    C: np.ndarray
    ref: float = 1.0

    def response(self, k: np.ndarray) -> np.ndarray:
        """y (T, p) at gains k (unnormalized)."""
        S = sensitivity(self, k)
        Q = np.einsum("pi,fij,fj->fp", self.proj, S, self.Gd)
        return np.real(self.C @ Q)

    def lin(self, k: np.ndarray):
        """Normalized y (T*p,) and its Jacobian (T*p, nk)."""
        S = sensitivity(self, k)
        SGd = np.einsum("fij,fj->fi", S, self.Gd)
        Q = SGd @ self.proj.T
        SG = S @ self.G
        J = []
        for Bj in self.B:
            dQ = -np.einsum("fij,fj->fi", SG @ Bj, SGd) @ self.proj.T
            J.append(np.real(self.C @ dQ).reshape(-1))
        return np.real(self.C @ Q).reshape(-1) / self.ref, np.stack(J, -1) / self.ref


def objective_value(obj_blocks: list, linear: np.ndarray | None, k: np.ndarray) -> float:
    """The objective at k: the largest normalized compliance norm or time peak, or
    ``linear @ k``."""
    if linear is not None:
        return float(linear @ k)
    return max(
        float(np.max(np.abs(b.lin(k)[0])))
        if hasattr(b, "lin")
        else float(np.linalg.norm(_compliance(b, k)[0]))
        for b in obj_blocks
    )


@dataclass
class _State:
    k: np.ndarray
    trust: float
    history: list = field(default_factory=list)


def ccp(
    blocks: list[Block],
    k0: np.ndarray,
    free: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    scale: np.ndarray,
    Ms: float,
    *,
    obj_blocks: list[Block] | None = None,
    linear: np.ndarray | None = None,
    max_iter: int = 40,
    trust: float = 0.5,
    tol: float = 1e-4,
    slack: float = 2e-3,
    history: list | None = None,
    progress=None,
    stable=None,
) -> tuple[np.ndarray, list[Step]]:
    """Run convex-concave steps from ``k0`` until the objective stalls.

    Parameters
    ----------
    blocks : list of Block
        The sensitivity constraint points.
    k0 : (nk,) ndarray
        Start; gains not ``free`` stay there.
    lower, upper, scale : (nk,) ndarray
        Bounds and the trust region's scale per gain (the step is
        ``|k_j - k0_j| <= trust * max(|k0_j|, scale_j)``).
    Ms : float
        Required largest |S|; a step is feasible up to ``Ms (1 + slack)`` (the expansion of a
        closed-around channel's ``z_i`` is first order: a step to the linear boundary
        overshoots it by second-order terms).
    obj_blocks, linear
        Objective: minimize the largest normalized compliance norm over ``obj_blocks``, or
        ``linear @ k``.
    stable : callable, optional
        ``stable(k) -> bool``, an exact (eigenvalue) check of the closed loop a step must
        pass too: |S| bounded on a grid of frequencies cannot see a pole that crosses the
        axis between them.

    Returns
    -------
    k : ndarray
    history : list of Step
    """
    hist = history if history is not None else []
    k = np.array(k0, float)
    nk = k.size
    obj = objective_value(obj_blocks or [], linear, k)
    pk = peak(blocks, k, Ms)
    # per-row bound 1/ms and its scale Ms/ms (phase 1 maximizes the smallest scaled |z|)
    bound = np.concatenate(
        [np.full(b.G.shape[0] * b.G.shape[-1], 1.0 / (b.ms or Ms)) for b in blocks]
    )
    rel = bound * Ms
    it0 = len(hist)
    for it in range(max_iter):
        phase = 1 if pk > Ms * (1 + slack) else 2
        zs, As = [], []
        for b in blocks:
            z, a, _ = _rows(b, k)
            zs.append(z)
            As.append(a)
        z = np.concatenate(zs)
        A = np.concatenate(As)
        x = cp.Variable(nk)
        dk = x - k
        width = trust * np.maximum(np.abs(k), scale)
        cons = [cp.abs(dk) <= width, x >= lower, x <= upper]
        fixed = ~np.asarray(free, bool)
        if fixed.any():
            cons.append(x[np.flatnonzero(fixed)] == k[fixed])
        if phase == 1:
            g = cp.Variable()
            cons.append(cp.multiply(1.0 / rel, z + A @ dk) >= g)
            prob = cp.Problem(cp.Maximize(g), cons)
        else:
            cons.append(z + A @ dk >= bound)
            if linear is not None:
                prob = cp.Problem(cp.Minimize(linear @ x), cons)
            else:
                t = cp.Variable()
                for b in obj_blocks:
                    if hasattr(b, "lin"):
                        y, Y = b.lin(k)
                        cons.append(cp.abs(y + Y @ dk) <= t)
                        continue
                    q, J = _compliance(b, k)
                    qr = np.concatenate([q.real, q.imag])
                    Jr = np.concatenate([J.real, J.imag])
                    cons.append(cp.norm(qr + Jr @ dk, 2) <= t)
                prob = cp.Problem(cp.Minimize(t), cons)
        try:
            with warnings.catch_warnings():  # "inaccurate" is judged below by the exact check
                warnings.simplefilter("ignore")
                prob.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            prob = None
        if prob is None or prob.status not in ("optimal", "optimal_inaccurate") or x.value is None:
            trust *= 0.5
            hist.append(Step(it0 + it, phase, tuple(k), pk, obj, trust, False, z.size))
            if trust < 1e-4:
                break
            continue
        kn = np.where(fixed, k, np.clip(x.value, lower, upper))
        pn = peak(blocks, kn, Ms)
        on = objective_value(obj_blocks or [], linear, kn)
        if phase == 1:
            ok = pn < pk
        else:
            # better, or back inside Ms from the slack band
            ok = pn <= Ms * (1 + slack) and (
                on <= obj + 1e-12 * max(abs(obj), 1.0) or pn < min(pk, Ms) or pk > Ms
            )
        if ok and stable is not None and not stable(kn):
            ok = False
        gain = (obj - on) / max(abs(obj), 1e-300) if phase == 2 else (pk - pn) / pk
        if ok:
            k, pk, obj = kn, pn, on
            trust = min(trust * 1.5, 2.0)
        else:
            trust *= 0.5
        hist.append(Step(it0 + it, phase, tuple(float(v) for v in k), pk, obj, trust, ok, z.size))
        if progress:
            progress(hist[-1])
        if phase == 2 and ok and abs(gain) < tol:
            break
        if trust < 1e-4:
            break
    return k, hist
