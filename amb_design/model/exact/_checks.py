"""Input checks shared by the exact routines (typed errors naming the field)."""

from __future__ import annotations

import numpy as np

from ...errors import InputError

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
