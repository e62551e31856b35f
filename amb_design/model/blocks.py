"""A small, fast interconnection of named state-space blocks (matrix level).

``control.interconnect`` does the same with more generality; the closed loop is rebuilt at
hundreds of speeds, so the toolkit assembles the matrices itself and the tests check the result
against ``control.interconnect`` (``tests/test_closed_loop.py``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Block", "Connected", "connect"]


@dataclass(frozen=True)
class Block:
    """A state-space block with named signals. ``D``-only blocks have ``A`` of shape (0, 0)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...] = ()

    @staticmethod
    def static(D: np.ndarray, inputs: Sequence[str], outputs: Sequence[str]) -> Block:
        D = np.atleast_2d(np.asarray(D, float))
        return Block(
            np.zeros((0, 0)),
            np.zeros((0, D.shape[1])),
            np.zeros((D.shape[0], 0)),
            D,
            tuple(inputs),
            tuple(outputs),
        )


@dataclass(frozen=True)
class Connected:
    """The interconnection's matrices and signal names.

    ``U``, ``V`` give every block input as a function of the state and the exogenous inputs,
    ``u = U x + V w`` (rows named by ``block_inputs``): with them a block's own ``A``, ``B`` can
    be swapped without connecting again (``A_cl = A + B U``, ``B_cl = B V`` with ``A``, ``B``
    the blocks' matrices side by side), since the loop's algebra involves ``C`` and ``D`` only.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]
    U: np.ndarray | None = None
    V: np.ndarray | None = None
    block_inputs: tuple[str, ...] = ()


def connect(
    blocks: Sequence[Block],
    wiring: Mapping[str, Mapping[str, float]],
    exogenous: Sequence[str],
    outputs: Sequence[str],
) -> Connected:
    """Connect blocks: every block input is a weighted sum of block outputs and exogenous inputs.

    Parameters
    ----------
    blocks : sequence of Block
        Signal names must be unique across blocks.
    wiring : mapping
        ``{block_input: {signal: gain, ...}}``; a signal is a block output or an exogenous input.
        Unlisted block inputs are zero.
    exogenous : sequence of str
        The interconnection's inputs.
    outputs : sequence of str
        The interconnection's outputs: block outputs or exogenous inputs (passed through).
    """
    nx = sum(b.A.shape[0] for b in blocks)
    ins = [n for b in blocks for n in b.inputs]
    outs = [n for b in blocks for n in b.outputs]
    if len(set(ins)) != len(ins) or len(set(outs)) != len(outs):
        raise ValueError("block signal names must be unique")
    iu = {n: k for k, n in enumerate(ins)}
    iy = {n: k for k, n in enumerate(outs)}
    iw = {n: k for k, n in enumerate(exogenous)}
    A = np.zeros((nx, nx))
    B = np.zeros((nx, len(ins)))
    C = np.zeros((len(outs), nx))
    D = np.zeros((len(outs), len(ins)))
    states: list[str] = []
    r = c = k = 0
    for b in blocks:
        n, m, p = b.A.shape[0], len(b.inputs), len(b.outputs)
        A[k : k + n, k : k + n] = b.A
        B[k : k + n, c : c + m] = b.B
        C[r : r + p, k : k + n] = b.C
        D[r : r + p, c : c + m] = b.D
        states += list(b.states) or [f"x{k + j}" for j in range(n)]
        k, c, r = k + n, c + m, r + p
    Q = np.zeros((len(ins), len(outs)))
    R = np.zeros((len(ins), len(exogenous)))
    for u, terms in wiring.items():
        if u not in iu:
            raise ValueError(f"wiring names an unknown block input {u!r}")
        for sig, g in terms.items():
            if sig in iy:
                Q[iu[u], iy[sig]] += g
            elif sig in iw:
                R[iu[u], iw[sig]] += g
            else:
                raise ValueError(f"wiring of {u!r} names an unknown signal {sig!r}")
    # y = C x + D (Q y + R w)  ->  y = L (C x + D R w),  L = (I - D Q)^-1
    L = np.linalg.inv(np.eye(len(outs)) - D @ Q)
    Cy = L @ C
    Dy = L @ D @ R
    Acl = A + B @ Q @ Cy  # (B Q) Cy: the order of the products keeps structural zeros exact
    Bcl = B @ (Q @ Dy + R)
    U = Q @ Cy  # block inputs u = U x + V w
    V = Q @ Dy + R
    Co = np.zeros((len(outputs), nx))
    Do = np.zeros((len(outputs), len(exogenous)))
    for j, name in enumerate(outputs):
        if name in iy:
            Co[j] = Cy[iy[name]]
            Do[j] = Dy[iy[name]]
        elif name in iw:
            Do[j, iw[name]] = 1.0
        else:
            raise ValueError(f"unknown output signal {name!r}")
    return Connected(
        Acl, Bcl, Co, Do, tuple(exogenous), tuple(outputs), tuple(states), U, V, tuple(ins)
    )
