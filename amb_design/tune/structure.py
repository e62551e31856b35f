"""The tuned controller structure: the gain vector, its frequency response (affine in the
gains) and the design it writes.

The structure is the design file's ``[controller]``: shared PID gains ``kP, kI (1/s), kD (s)``
on every channel (``N`` fixed) and, optionally, the tilt cross-feedback ``[controller.cross]``
scaled by the rotor speed W (``cross_kP`` s/rad, ``cross_kD`` s^2/rad). At a fixed speed the
4x4 controller frequency response ``K(jw; k) = sum_j k_j B_j(jw, W)`` is linear in the gains
``k``; this module holds the basis ``B_j``.

Sign convention (the PID's, :mod:`amb_design.model.chain`): the controller maps ADC counts ``e``
to ``v`` and the amplifier receives ``u = -v``; the loop's output sensitivity is
``S = (I + G K)^-1`` with ``G`` the plant from ``u`` to ``e`` (counts/count).
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from ..errors import DesignError

__all__ = ["GAINS", "STRUCTURES", "basis", "cross_matrix", "gains_of", "structure_gains"]

#: Names of the tunable gains, in the order of the gain vector.
GAINS = ("kP", "kI", "kD", "cross_kP", "cross_kD")
#: Structure name -> the gains it tunes.
STRUCTURES = {"pid": ("kP", "kI", "kD"), "pid+cross": GAINS}


def structure_gains(structure: str) -> tuple[str, ...]:
    """The gain names tuned by ``structure`` (``"pid"`` or ``"pid+cross"``)."""
    if structure not in STRUCTURES:
        raise DesignError(
            "goals.structure", f"expected one of {list(STRUCTURES)}; got {structure!r}"
        )
    return STRUCTURES[structure]


def cross_matrix() -> np.ndarray:
    """The 4x4 cross-feedback pattern X (channels xu, xd, yu, yd): ``v += W c(s) X e``.

    ``e_tx = (e_xu - e_xd)/2``, ``e_ty = (e_yu - e_yd)/2``; ``c_x = W c e_ty`` goes to
    ``v_xu += c_x, v_xd -= c_x``; ``c_y = -W c e_tx`` to ``v_yu += c_y, v_yd -= c_y``.
    """
    a_x = np.array([0.5, -0.5, 0.0, 0.0])
    a_y = np.array([0.0, 0.0, 0.5, -0.5])
    b_x = np.array([1.0, -1.0, 0.0, 0.0])
    b_y = np.array([0.0, 0.0, 1.0, -1.0])
    return np.outer(b_x, a_y) - np.outer(b_y, a_x)


def basis(omega, speed: float, N: float) -> np.ndarray:
    """The controller's frequency response per gain: shape (5, len(omega), 4, 4), complex.

    ``K(jw) = sum_j k_j B_j(jw)`` with ``k = (kP, kI, kD, cross_kP, cross_kD)`` in the units
    of :data:`GAINS`, ``speed`` W (rad/s), derivative filter corner ``N`` (rad/s).
    """
    s = 1j * np.asarray(omega, float)
    one = np.ones_like(s)
    filt = N * s / (s + N)
    eye = np.eye(4)
    X = cross_matrix() * float(speed)
    out = np.empty((5, s.size, 4, 4), complex)
    out[0] = one[:, None, None] * eye
    out[1] = (1.0 / s)[:, None, None] * eye
    out[2] = filt[:, None, None] * eye
    out[3] = one[:, None, None] * X
    out[4] = filt[:, None, None] * X
    return out


def gains_of(design: Design) -> np.ndarray:
    """The gain vector (:data:`GAINS`) of a design with shared gains on all channels.

    Raises
    ------
    DesignError
        When the channels' gains differ (the tuner tunes shared gains) or the controller is
        sampled (the tuner works on the continuous loop).
    """
    ch = design.controller.channels
    if any(g != ch[0] for g in ch[1:]):
        raise DesignError(
            "controller",
            "the tuner tunes shared gains; this design sets different gains per channel",
        )
    if design.controller.sampled:
        raise DesignError(
            "controller.Ts",
            f"the tuner works on a continuous controller; got Ts = {design.controller.Ts:g} s",
        )
    g = ch[0]
    cross = getattr(design.controller, "cross", None)
    ckp = float(getattr(cross, "kP", 0.0) or 0.0) if cross is not None else 0.0
    ckd = float(getattr(cross, "kD", 0.0) or 0.0) if cross is not None else 0.0
    return np.array([g.kP, g.kI, g.kD, ckp, ckd], float)
