"""The structured scaling of a loop under feedforward mismatch, shared by the continuous and
the sampled scenario responses.

The true loop differs from the believed one by row and column scalings: 1/Jd on the
tilt-acceleration rows (``beta_dot``, ``alpha_dot``), Ki on the coil-current columns (the
amplifier states) of the tilt and translation rows, 1/tau_w on the amplifier rows, Jp*Omega on
the gyroscopic terms. So ``A_s = sum_f phi_f(s) M_f`` with six fixed matrices
(:func:`split`, :func:`factors`); for the eq21 base the bearing torque's factor (1 + Jd/JD)
follows Jd. Applied to the continuous closed loop (continuous design) or to the held
continuous part of a sampled loop (plant and amplifier, before the hold is discretized).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..design import CHANNELS

__all__ = ["clean", "factors", "invariant_subspace", "split"]


def clean(M: np.ndarray, rows) -> np.ndarray | None:
    """M with round-off outside ``rows`` zeroed; None if M has real entries outside them."""
    M = np.array(M, float)
    out = np.delete(M, rows, axis=0)
    big = np.abs(M).max()
    if big > 0 and np.abs(out).max() > 1e-12 * big:
        return None
    keep = np.zeros(M.shape[0], bool)
    keep[list(rows)] = True
    M[~keep] = 0.0
    return M


def invariant_subspace(B0: np.ndarray, mats: Sequence[np.ndarray], tol: float = 1e-9):
    """Orthonormal basis of the smallest subspace containing B0's columns, invariant under all
    ``mats``."""

    def add(Q, cols, scale):
        if Q.shape[1]:
            cols = cols - Q @ (Q.T @ cols)
            cols = cols - Q @ (Q.T @ cols)
        U, s, _ = np.linalg.svd(cols, full_matrices=False)
        keep = s > tol * scale
        return np.hstack([Q, U[:, keep]]) if keep.any() else Q

    n = B0.shape[0]
    B0 = B0 / np.maximum(np.linalg.norm(B0, axis=0), 1e-300)
    Q = add(np.zeros((n, 0)), B0, 1.0)
    while True:
        before = Q.shape[1]
        for M in mats:
            Q = add(Q, M @ Q, max(np.linalg.norm(M, 2), 1e-300))
        if Q.shape[1] == before or Q.shape[1] == n:
            return Q


def rows(states: Sequence[str]) -> tuple[list[int], list[int], list[int]]:
    """Indices of the tilt-acceleration rows R, translation-acceleration rows Rt and amplifier
    states P."""
    st = list(states)
    R = [st.index("beta_dot"), st.index("alpha_dot")]
    Rt = [st.index("x_dot"), st.index("y_dot")]
    P = [st.index(f"amp_{c}") for c in CHANNELS]
    return R, Rt, P


def split(A0: np.ndarray, A1: np.ndarray, states: Sequence[str]) -> list[np.ndarray]:
    """``[M0, M1, M2, M3, M4, G, GP, GO]`` with ``A0 = M0 + ... + M4`` and ``A1 = G + GP +
    GO`` (the speed part times the reference speed), scaled per scenario by :func:`factors`:
    ``G`` the gyroscopic terms (tilt rows), ``GP`` a speed-dependent controller's terms in the
    amplifier rows (cross-feedback or gain schedule: scaled by the speed and 1/tau_w), ``GO``
    its terms in other rows (a Pade delay's: scaled by the speed). ``GP`` and ``GO`` are zero
    for a plain PID.

    Raises RuntimeError when the loop's structure is not the expected one (speed terms in the
    translation rows)."""
    R, Rt, P = rows(states)
    n = A0.shape[0]
    notP = [j for j in range(n) if j not in P]

    def part(r, c):
        M = np.zeros((n, n))
        M[np.ix_(r, c)] = A0[np.ix_(r, c)]
        return M

    M1, M2, M3 = part(R, P), part(R, notP), part(Rt, P)
    M4 = part(P, list(range(n)))
    M0 = A0 - M1 - M2 - M3 - M4
    G = np.zeros((n, n))
    G[R] = A1[R]
    GP = np.zeros((n, n))
    GP[P] = A1[P]
    GO = A1 - G - GP
    _, Rt, _ = rows(states)
    big = np.abs(A1).max()
    if big > 0 and np.abs(GO[Rt]).max() > 1e-12 * big:
        raise RuntimeError("speed terms in the translation rows: model structure changed")
    GO[np.abs(GO) <= 1e-12 * big] = 0.0
    return [M0, M1, M2, M3, M4, G, GP, GO]


def factors(JdJD: float, eq21: bool, fJp, fJd, fKi, ftau, fW):
    """Per scenario: the weights ``phi (S, 6)`` of :func:`split`'s matrices and the factor of
    the rate input (the gyroscopic disturbance), from the true/believed factors."""
    e = (1.0 + fJd * JdJD) / (1.0 + JdJD) if eq21 else np.ones_like(fJd)
    phi = np.stack(
        [
            np.ones_like(fJd),
            fKi * e / fJd,
            e / fJd,
            fKi,
            1.0 / ftau,
            fJp * fW / fJd,
            fW / ftau,
            fW * np.ones_like(fJd),
        ],
        axis=1,
    )
    return phi, fJp * fW * e / fJd
