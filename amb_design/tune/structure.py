"""The tuned controller structure: the gain vector, its frequency response (affine in the
gains) and the design it writes.

The structure is the design file's ``[controller]``: shared PID gains ``kP, kI (1/s), kD (s)``
on every channel (``N`` fixed) and, optionally, the tilt cross-feedback ``[controller.cross]``
scaled by the rotor speed W (``cross_kP`` s/rad, ``cross_kD`` s^2/rad; its sign convention is
:class:`amb_design.design.CrossGains`'). At a fixed speed the 4x4 controller frequency
response ``K(jw; k) = sum_j k_j B_j(jw, W)`` is linear in the gains ``k``; the basis ``B_j``
is the chain's own controller block of unit-gain designs (nothing of the controller is
re-implemented here).

Sign convention (the PID's, :mod:`amb_design.model.chain`): the controller maps ADC counts ``e``
to ``v`` and the amplifier receives ``u = -v``; the loop's output sensitivity is
``S = (I + G K)^-1`` with ``G`` the plant from ``u`` to ``e`` (counts/count).
"""

from __future__ import annotations

import numpy as np

from ..design import Design
from ..errors import DesignError

__all__ = ["GAINS", "STRUCTURES", "basis", "gains_of", "structure_gains", "unit_designs"]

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


def unit_designs(design: Design) -> list[Design]:
    """The design at the gains ``b = (1, 0, 0, 0, 0)`` and at ``b + e_j`` for the other gains
    (all channels, filters ``N`` kept; kP must stay > 0 in a design): the controller is
    linear in the gains, so ``K(b)`` and the differences ``K(b + e_j) - K(b)`` are the basis of
    :func:`basis`. A design without ``[controller.cross]`` gets one with its channels' ``N``."""
    N = design.controller.channels[0].N
    cross = design.controller.cross
    out = []
    for j in range(len(GAINS)):
        v = np.eye(len(GAINS))[0] + (np.eye(len(GAINS))[j] if j else 0.0)
        out.append(
            design.updated(
                {
                    "controller.kP": v[0],
                    "controller.kI": v[1],
                    "controller.kD": v[2],
                    "controller.cross.kP": v[3],
                    "controller.cross.kD": v[4],
                    "controller.cross.N": cross.N if cross is not None else N,
                }
            )
        )
    return out


def basis(units: list[Design], omega, speed: float) -> np.ndarray:
    """The controller's frequency response per gain: shape (5, len(omega), 4, 4), complex.

    ``K(jw) = sum_j k_j B_j(jw)`` with ``k`` in the units of :data:`GAINS` at ``speed`` W
    (rad/s): differences of the chain's own controller block
    (:func:`amb_design.model.controller_block`) of each of the :func:`unit_designs`,
    evaluated by the engine's direct response.
    """
    from ..model import controller_block, direct_response

    s = 1j * np.asarray(omega, float)
    out = []
    for d in units:
        blk = controller_block(d, speed=float(speed))
        out.append(direct_response(blk.A, blk.B, blk.C, blk.D, s))
    out = np.stack(out)
    out[1:] -= out[0]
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
    if design.controller.type != "pid" or design.controller.schedule is not None:
        raise DesignError(
            "controller",
            "the tuner tunes the constant gains of a pid (with or without [controller.cross]); "
            "this design has a schedule or a user system",
        )
    g = ch[0]
    cross = design.controller.cross
    ckp, ckd = (cross.kP, cross.kD) if cross is not None else (0.0, 0.0)
    return np.array([g.kP, g.kI, g.kD, ckp, ckd], float)
