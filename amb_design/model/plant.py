"""The speed-dependent rigid-rotor plant with gyroscopic coupling and base motion.

Coordinates (``docs/seed-reading.md``, "Coordinates, positions and signs"):
``q = [x, beta, y, alpha]``, the rotor relative to the stator/base; ``beta`` tilts about y,
``alpha`` about x. Bearing forces are linearized per channel (xu, xd, yu, yd):
``F = Ki*i + Kh*d`` with ``d = Tm q``, and act on the rotor through ``H = Tm^T`` (virtual
work).

Equations, rotor rows, for the default *prescribed* base (body rates are inputs)::

    m x''      = F_x + f_x - m a_x
    Jd beta''  - Jp*Omega*alpha' = M_beta  + Jp*Omega*thetadot_x - Jd*thetaddot_y + t_beta
    m y''      = F_y + f_y - m a_y
    Jd alpha'' + Jp*Omega*beta'  = M_alpha - Jp*Omega*thetadot_y - Jd*thetaddot_x + t_alpha

with ``a = thetaddot x r`` for a pivot offset r (linear part; the centripetal part, quadratic
in the rates, enters through the ``accel_x``/``accel_y`` inputs, see
:func:`amb_design.maneuver.centripetal_acceleration`). The ``eq21`` variant scales the bearing
torques by ``(1 + Jd/JD)`` and the rate term to ``(Jp + Jd*Jp/JD)*Omega``, with no
acceleration term (seed Eq. 21). The ``coupled`` variant adds the base angles as coordinates:
``JD thetaddot_x = T_x - M_alpha + r_z F_y``, ``JD thetaddot_y = T_y - M_beta - r_z F_x``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import CHANNELS, Design
from ..errors import InputError
from .speedcheck import speed_checked

ct = lazy_module("control")

__all__ = [
    "MechanicalModel",
    "bearing_transform",
    "check_speed",
    "mechanical_model",
    "plant_at",
    "sensor_transform",
]

Q_NAMES = ("x", "beta", "y", "alpha")


def _transform(l_u: float, l_d: float) -> np.ndarray:
    # rows xu, xd, yu, yd; columns x, beta, y, alpha
    return np.array(
        [
            [1.0, l_u, 0.0, 0.0],
            [1.0, -l_d, 0.0, 0.0],
            [0.0, 0.0, 1.0, -l_u],
            [0.0, 0.0, 1.0, l_d],
        ]
    )


def bearing_transform(design: Design) -> np.ndarray:
    """Tm: bearing displacements (xu, xd, yu, yd) = Tm @ [x, beta, y, alpha] (m per m or rad)."""
    return _transform(design.bearings.l_mu, design.bearings.l_md)


def sensor_transform(design: Design) -> np.ndarray:
    """Ts: sensor-plane displacements (xu, xd, yu, yd) = Ts @ [x, beta, y, alpha]."""
    return _transform(design.sensors.l_su, design.sensors.l_sd)


@short_repr
@dataclass(frozen=True)
class MechanicalModel:
    """Second-order matrices of the rotor (and base) at one speed.

    ``M qa'' + G qa' + K qa = Bi i + Bw w``, where ``qa`` is ``q`` (prescribed/eq21) or
    ``[q, theta_x, theta_y]`` (coupled) and ``w`` the exogenous inputs named in ``w_names``.
    Terms proportional to base rates/accelerations are in ``Bw`` (and, for the prescribed base,
    in ``Bw_dot`` multiplying nothing: rates and accelerations are separate inputs).

    Attributes
    ----------
    M, G, K : ndarray
        Mass (kg, kg m^2), gyroscopic (N s/m, N m s) and stiffness (N/m, N m/rad) matrices.
    Bi : ndarray
        Coil-current input matrix (N/A, N m/A).
    Bw : ndarray
        Exogenous input matrix.
    coords : tuple of str
    w_names : tuple of str
    """

    M: np.ndarray
    G: np.ndarray
    K: np.ndarray
    Bi: np.ndarray
    Bw: np.ndarray
    coords: tuple[str, ...]
    w_names: tuple[str, ...]


def check_speed(speed, field: str = "speed") -> float:
    """A rotor speed (rad/s) as a float, or a typed error naming it.

    Raises
    ------
    InputError
        If ``speed`` is not a real, finite number (a string, NaN, inf, complex...).
    """
    if isinstance(speed, bool) or not isinstance(speed, numbers.Real):
        raise InputError(
            field,
            f"expected a rotor speed in rad/s (a real number); got {type(speed).__name__} "
            f"{speed!r}",
        )
    w = float(speed)
    if not math.isfinite(w):
        raise InputError(field, f"expected a finite rotor speed in rad/s; got {w}")
    return w


@speed_checked()
def mechanical_model(design: Design, speed: float) -> MechanicalModel:
    """Second-order rotor (and base) matrices at rotor speed ``speed`` (rad/s).

    Parameters
    ----------
    design : Design
    speed : float
        Rotor spin speed Omega (rad/s); its sign is the spin direction.
    """
    W = check_speed(speed)
    r, b = design.rotor, design.bearings
    m, Jp, Jd = r.mass, r.Jp, r.Jd
    JD = design.base.JD
    rz = design.base.pivot_offset[2]
    Tm = bearing_transform(design)
    H = Tm.T  # generalized forces from bearing forces
    Ki, Kh = np.diag(b.Ki), np.diag(b.Kh)
    model = design.base.model

    # rotor force terms: H (Ki i + Kh Tm q)
    Kq = -H @ Kh @ Tm
    Bi = H @ Ki
    scale = np.ones(4)
    if model == "eq21":
        scale[[1, 3]] = 1.0 + Jd / JD
    Kq = scale[:, None] * Kq
    Bi = scale[:, None] * Bi

    ext = ["force_x", "torque_beta", "force_y", "torque_alpha", "accel_x", "accel_y"]
    if model == "coupled":
        coords = (*Q_NAMES, "theta_x", "theta_y")
        n = 6
        M = np.zeros((n, n))
        G = np.zeros((n, n))
        K = np.zeros((n, n))
        M[:4, :4] = np.diag([m, Jd, m, Jd])
        # rotor rows: inertial coupling to the base (columns theta_x = 4, theta_y = 5)
        M[1, 5] = Jd
        M[3, 4] = Jd
        M[0, 5] = m * rz
        M[2, 4] = -m * rz
        # base inertia plus the rotor mass carried axially at the pivot offset (parallel axis)
        rx, ry = design.base.pivot_offset[:2]
        M[4, 4] = JD + m * ry**2
        M[5, 5] = JD + m * rx**2
        M[4, 5] = M[5, 4] = -m * rx * ry
        G[1, 3] = -Jp * W
        G[1, 4] = -Jp * W
        G[3, 1] = Jp * W
        G[3, 5] = Jp * W
        K[:4, :4] = Kq
        Bi_full = np.zeros((n, 4))
        Bi_full[:4] = Bi
        # base rows: minus the bearing torque on the rotor, plus moments of the
        # translational reaction at the pivot offset
        Fq = Kh @ Tm  # bearing force from displacement, per channel
        Mb = H[[3, 1]]  # rows M_alpha, M_beta
        Fx = np.array([1.0, 1.0, 0.0, 0.0])
        Fy = np.array([0.0, 0.0, 1.0, 1.0])
        react = np.vstack([-Mb[0] + rz * Fy, -Mb[1] - rz * Fx])  # per channel force -> base torque
        K[4:, :4] = -react @ Fq
        Bi_full[4:] = react @ Ki
        w_names = (*ext, "base_torque_x", "base_torque_y", "theta_cmd_x", "theta_cmd_y")
        Bw = np.zeros((n, len(w_names)))
        Bw[0, 0] = Bw[1, 1] = Bw[2, 2] = Bw[3, 3] = 1.0
        Bw[0, 4] = -m
        Bw[2, 5] = -m
        Bw[4, 6] = Bw[5, 7] = 1.0
        # optional PD attitude loop on the base: T = J*(wn^2 (cmd - theta) - 2 z wn thetadot)
        wn, zeta = design.base.attitude_bandwidth, design.base.attitude_damping
        if wn > 0:
            Jtot = JD + Jd
            K[4, 4] += Jtot * wn**2
            K[5, 5] += Jtot * wn**2
            G[4, 4] += 2 * zeta * wn * Jtot
            G[5, 5] += 2 * zeta * wn * Jtot
            Bw[4, 8] = Bw[5, 9] = Jtot * wn**2
        return MechanicalModel(M, G, K, Bi_full, Bw, coords, w_names)

    M = np.diag([m, Jd, m, Jd])
    G = np.zeros((4, 4))
    G[1, 3] = -Jp * W
    G[3, 1] = Jp * W
    w_names = (*ext, "thetadot_x", "thetadot_y", "thetaddot_x", "thetaddot_y")
    Bw = np.zeros((4, len(w_names)))
    Bw[0, 0] = Bw[1, 1] = Bw[2, 2] = Bw[3, 3] = 1.0
    Bw[0, 4] = -m
    Bw[2, 5] = -m
    if model == "eq21":
        g = (Jp + Jd * Jp / JD) * W
        Bw[1, 6] = g
        Bw[3, 7] = -g
    else:
        Bw[1, 6] = Jp * W
        Bw[3, 7] = -Jp * W
        Bw[1, 9] = -Jd
        Bw[3, 8] = -Jd
        # pivot offset, linear part: a_x = rz*thetaddot_y, a_y = -rz*thetaddot_x
        Bw[0, 9] = -m * rz
        Bw[2, 8] = m * rz
    return MechanicalModel(M, G, Kq, Bi, Bw, Q_NAMES, w_names)


@speed_checked()
def plant_at(design: Design, speed: float) -> ct.StateSpace:
    """The open-loop rotor plant at rotor speed ``speed``, a python-control system.

    A pure function of the design and the speed.

    Parameters
    ----------
    design : Design
    speed : float
        Rotor speed Omega (rad/s).

    Returns
    -------
    control.StateSpace
        Inputs: coil control currents ``i_xu, i_xd, i_yu, i_yd`` (A) and the exogenous inputs
        (``force_x`` N, ``torque_beta`` N m, ..., ``accel_x`` m/s^2, and ``thetadot_x`` rad/s,
        ``thetaddot_x`` rad/s^2 ... or ``base_torque_x`` N m for the coupled base).
        Outputs: ``x, beta, y, alpha`` (m, rad), their rates ``v_*``, bearing displacements
        ``xu, xd, yu, yd`` (m), sensor-plane displacements ``s_xu ...`` (m), and for the
        coupled base ``theta_x, theta_y, thetadot_x, thetadot_y``.

    Examples
    --------
    >>> import amb_design as amb
    >>> P = amb.plant_at(amb.load_design(), 314.16)
    >>> P.input_labels[:4]
    ['i_xu', 'i_xd', 'i_yu', 'i_yd']
    """
    A, B, C, D, inputs, outputs, states = plant_matrices(design, speed)
    return ct.ss(
        A, B, C, D, inputs=list(inputs), outputs=list(outputs), states=list(states), name="plant"
    )


def plant_matrices(design: Design, speed: float):
    """The matrices and signal names of :func:`plant_at`, without building a python-control system.

    The one construction of the open-loop plant: :func:`plant_at` wraps it, and the closed-loop
    assembly reads it directly (so a run that never hands a system to the user need not import
    python-control).

    Returns
    -------
    tuple
        ``(A, B, C, D, inputs, outputs, states)``, SI units, names as :func:`plant_at`.
    """
    mm = mechanical_model(design, speed)
    n = len(mm.coords)
    Minv = np.linalg.inv(mm.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ mm.K, -Minv @ mm.G]])
    B = np.vstack([np.zeros((n, 4 + len(mm.w_names))), Minv @ np.hstack([mm.Bi, mm.Bw])])
    Tm, Tsn = bearing_transform(design), sensor_transform(design)
    C_rows = [np.hstack([np.eye(n)[:4], np.zeros((4, n))])]
    C_rows.append(np.hstack([np.zeros((4, n)), np.eye(n)[:4]]))
    C_rows.append(np.hstack([Tm, np.zeros((4, 2 * n - 4))]))
    C_rows.append(np.hstack([Tsn, np.zeros((4, 2 * n - 4))]))
    out = [*Q_NAMES, *(f"v_{q}" for q in Q_NAMES), *CHANNELS, *(f"s_{c}" for c in CHANNELS)]
    if n == 6:
        C_rows.append(np.eye(2 * n)[[4, 5, 10, 11]])
        out += ["theta_x", "theta_y", "thetadot_x", "thetadot_y"]
    C = np.vstack(C_rows)
    states = [*mm.coords, *(f"{c}_dot" for c in mm.coords)]
    inputs = (*(f"i_{c}" for c in CHANNELS), *mm.w_names)
    return A, B, C, np.zeros((C.shape[0], B.shape[1])), inputs, tuple(out), tuple(states)
