"""Which eigenvalues of a closed loop are rigid-body modes: only a free base's, only at zero."""

from __future__ import annotations

import numpy as np

from ..model import ClosedLoopFamily

__all__ = ["RIGID_TOL", "rigid_body"]

#: An eigenvalue of a free base's closed loop is a rigid-body mode (at zero) when
#: ``|s| <= RIGID_TOL * max|s|``: the structural zeros come out of LAPACK at or near rounding
#: (``n eps ||A||`` ~ 1e-12 of the largest eigenvalue), while the slowest real mode, the
#: nutation of the seed at 100 rpm, is at 2.5e-7 of it.
RIGID_TOL = 1e-10


def rigid_body(fam: ClosedLoopFamily, s: np.ndarray) -> np.ndarray:
    """Which continuous-equivalent eigenvalues ``s`` (S, n) are rigid-body modes: for a free
    base the ones at zero (``|s| <= RIGID_TOL max|s|`` per speed); none otherwise."""
    s = np.atleast_2d(s)
    if not fam.free_base:
        return np.zeros(s.shape, bool)
    mag = np.abs(s)
    return mag <= RIGID_TOL * np.max(mag, axis=1, keepdims=True)
