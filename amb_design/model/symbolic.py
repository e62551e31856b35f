"""Symbolic Lagrange derivation of the rotor on a rotating base (sympy), independent of the
numeric plant, used to check it.

The derivation keeps the kinematics exact (rotation matrices, no small-angle truncation of the
kinetic energy) and linearizes the *equations of motion* at the end, by Jacobians at rest. That
order matters: truncating the kinetic energy first (as the seed does, its Eq. 8) drops terms that
are second order in the energy but first order in the equations, e.g. the ``Jp*Omega*thetadot_y``
term of the free base's equation.

Frames: base angles ``theta_x`` (about X) then ``theta_y`` (about the new y); rotor relative to the
base: ``beta`` about y, then ``alpha`` about the new x, then spin ``phi`` about the rotor axis, with
``phidot = Omega`` held constant by the motor. The rotor centre sits at ``r + (x, y, 0)`` in the
base frame, ``r`` being the pivot offset from the spacecraft centre of mass (held fixed in
inertial space). Bearing forces act between stator and rotor; their virtual work is
``F . delta d`` with ``d = Tm q``, so ``Q = Tm^T F``.

Requires sympy (a test dependency).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SymbolicModel", "derive", "numeric_accelerations"]


@dataclass(frozen=True)
class SymbolicModel:
    """Linearized equations ``E(v) = 0`` with ``E`` linear in the small quantities ``v``.

    Attributes
    ----------
    equations : sympy.Matrix
        One row per coordinate (x, beta, y, alpha[, theta_x, theta_y]).
    coords : tuple of sympy.Symbol
        Coordinates; ``d_<name>`` and ``dd_<name>`` are their rates and accelerations.
    inputs : tuple of sympy.Symbol
        Bearing forces F_xu.., base rates/accelerations (prescribed) or base torques (free).
    params : tuple of sympy.Symbol
        m, Jp, Jd, JD, Omega, l_mu, l_md, rx, ry, rz.
    free_base : bool
    """

    equations: object
    coords: tuple
    rates: tuple
    accels: tuple
    inputs: tuple
    params: tuple
    free_base: bool


def _rx(a):
    import sympy as sp

    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def _ry(a):
    import sympy as sp

    return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])


def derive(free_base: bool = False) -> SymbolicModel:
    """Derive the linearized equations of motion.

    Parameters
    ----------
    free_base : bool
        False: the base's body rates ``p_x, p_y`` (rad/s) and their derivatives are prescribed
        inputs. True: the base angles are coordinates of a rigid base of inertia ``JD`` driven by
        attitude torques ``T_x, T_y`` (N m).

    Returns
    -------
    SymbolicModel
    """
    import sympy as sp

    m, Jp, Jd, JD, W = sp.symbols("m J_p J_d J_D Omega", real=True)
    l_mu, l_md, rx, ry, rz = sp.symbols("l_mu l_md r_x r_y r_z", real=True)
    names = ["x", "beta", "y", "alpha"] + (["theta_x", "theta_y"] if free_base else [])
    q = sp.symbols(names, real=True)
    dq = sp.symbols(["d_" + n for n in names], real=True)
    ddq = sp.symbols(["dd_" + n for n in names], real=True)
    x, beta, y, alpha = q[:4]
    dx, dbeta, dy, dalpha = dq[:4]

    if free_base:
        thy = q[5]
        dthx, dthy = dq[4], dq[5]
        # body angular velocity of R = Rx(thx) Ry(thy)
        w_base = _ry(thy).T * sp.Matrix([dthx, 0, 0]) + sp.Matrix([0, dthy, 0])
    else:
        px, py = sp.symbols("p_x p_y", real=True)  # prescribed body rates
        w_base = sp.Matrix([px, py, 0])

    # rotor frame 2 (before spin): R_rel = Ry(beta) Rx(alpha)
    w1 = _ry(beta).T * w_base + sp.Matrix([0, dbeta, 0])
    w2 = _rx(alpha).T * w1 + sp.Matrix([dalpha, 0, 0])
    T_rot = (
        sp.Rational(1, 2) * Jd * (w2[0] ** 2 + w2[1] ** 2)
        + sp.Rational(1, 2) * Jp * (w2[2] + W) ** 2
    )

    # translation: rotor centre at p = r + (x, y, 0) in the base frame; v = p' + w x p
    pvec = sp.Matrix([rx + x, ry + y, rz])
    v = sp.Matrix([dx, dy, 0]) + w_base.cross(pvec)
    T_tr = sp.Rational(1, 2) * m * (v.T * v)[0]
    T = T_rot + T_tr
    if free_base:
        T += sp.Rational(1, 2) * JD * (w_base[0] ** 2 + w_base[1] ** 2)

    F = sp.symbols("F_xu F_xd F_yu F_yd", real=True)
    Q = [
        F[0] + F[1],
        l_mu * F[0] - l_md * F[1],
        F[2] + F[3],
        l_md * F[3] - l_mu * F[2],
    ]
    inputs = list(F)
    if free_base:
        Tx, Ty = sp.symbols("T_x T_y", real=True)
        Q += [Tx, Ty]
        inputs += [Tx, Ty]
        time_dep = []
    else:
        pdx, pdy = sp.symbols("pd_x pd_y", real=True)
        inputs += [px, py, pdx, pdy]
        time_dep = [(px, pdx), (py, pdy)]

    eqs = []
    for i in range(len(q)):
        dTdq = sp.diff(T, dq[i])
        ddt = sum(
            sp.diff(dTdq, q[j]) * dq[j] + sp.diff(dTdq, dq[j]) * ddq[j] for j in range(len(q))
        )
        ddt += sum(sp.diff(dTdq, s) * sd for s, sd in time_dep)
        eqs.append(ddt - sp.diff(T, q[i]) - Q[i])

    # linearize at rest: E ~ sum dE/dv|0 * v over every small quantity v
    small = [*q, *dq, *ddq, *inputs]
    at0 = dict.fromkeys(small, 0)
    lin = []
    for e in eqs:
        terms = [sp.diff(e, s).subs(at0) * s for s in small]
        lin.append(sp.simplify(sp.Add(*terms) + e.subs(at0)))
    return SymbolicModel(
        equations=sp.Matrix(lin),
        coords=tuple(q),
        rates=tuple(dq),
        accels=tuple(ddq),
        inputs=tuple(inputs),
        params=(m, Jp, Jd, JD, W, l_mu, l_md, rx, ry, rz),
        free_base=free_base,
    )


def numeric_accelerations(model: SymbolicModel, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations as an affine map of (coordinates, rates, inputs), numerically.

    Parameters
    ----------
    model : SymbolicModel
    values : dict
        Parameter values by name: m, J_p, J_d, J_D, Omega, l_mu, l_md, r_x, r_y, r_z (SI).

    Returns
    -------
    (Aq, Bu) : ndarray
        ``accels = Aq @ [coords, rates] + Bu @ inputs``.
    """
    sub = {p: values[str(p)] for p in model.params}
    E = model.equations.subs(sub)
    acc = list(model.accels)
    Mq = np.array(E.jacobian(acc).tolist(), dtype=float)
    Kq = np.array(E.jacobian([*model.coords, *model.rates]).tolist(), dtype=float)
    Bq = np.array(E.jacobian(list(model.inputs)).tolist(), dtype=float)
    Minv = np.linalg.inv(Mq)
    return -Minv @ Kq, -Minv @ Bq
