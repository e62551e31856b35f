"""The electromechanical chain and the closed loop at a rotor speed.

Per bearing channel (decentralized), as in the seed's Fig. 3::

    sensor ks (V/m) -> ADC Kad (counts/V) -> controller u = -K(s) e (counts)
        -> [delay] -> amplifier Kw/(tau_w s + 1) (A) -> coil current -> rotor

Disturbances enter additively at each channel's sensor signal (``d_sensor_*``, m) and at each
amplifier input (``d_amp_*``, counts): the ISO 14839-3 sensitivity at the sensor is the map
``d_sensor_xu -> sensor_xu``; the input sensitivity at the amplifier, ``d_amp_xu -> amp_in_xu``.

With ``controller.Ts > 0`` the controller runs sampled: the sensor signal is sampled, the PID
is discretized (Tustin by default), ``delay_samples`` whole samples of computation delay follow,
and a zero-order hold drives the amplifier. The closed loop is then the *exact* discrete-time
equivalent at the sampling instants for inputs held constant over each period.
"""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.signal as ss

from ..design import CHANNELS, Design
from ..errors import InputError
from .blocks import Block, connect
from .plant import plant_at
from .speedcheck import speed_checked

__all__ = ["closed_loop", "controller_block", "counts_per_metre"]

_FEEDBACK_OUTPUTS = (
    "x",
    "beta",
    "y",
    "alpha",
    "xu",
    "xd",
    "yu",
    "yd",
    *(f"sensor_{c}" for c in CHANNELS),
    *(f"i_{c}" for c in CHANNELS),
    *(f"amp_in_{c}" for c in CHANNELS),
    *(f"F_{c}" for c in CHANNELS),
    "M_beta",
    "M_alpha",
)


def counts_per_metre(design: Design) -> float:
    """Sensor-plus-ADC gain ks*Kad (counts/m)."""
    return design.sensors.ks * design.sensors.adc_gain


def _pid_block(design: Design) -> Block:
    """Decentralized PID, input ADC counts e, output v with u = -v (counts).

    States are scaled to metres of sensor displacement (integral in m s, filter in m), which
    keeps the realization well conditioned.
    """
    c = counts_per_metre(design)
    As, Bs, Cs, Ds, names = [], [], [], [], []
    for ch, g in zip(CHANNELS, design.controller.channels, strict=True):
        a, b, cc, d = [], [], [], g.kP
        if g.kI > 0:
            a.append(0.0)
            b.append(1.0 / c)
            cc.append(g.kI * c)
            names.append(f"pid_int_{ch}")
        if g.kD > 0:
            a.append(-g.N)
            b.append(g.N / c)
            cc.append(-g.kD * g.N * c)
            d += g.kD * g.N
            names.append(f"pid_der_{ch}")
        As.append(np.diag(a) if a else np.zeros((0, 0)))
        Bs.append(np.array(b).reshape(-1, 1))
        Cs.append(np.array(cc).reshape(1, -1))
        Ds.append(np.array([[d]]))
    return Block(
        sla.block_diag(*As) if names else np.zeros((0, 0)),
        sla.block_diag(*Bs) if names else np.zeros((0, 4)),
        sla.block_diag(*Cs) if names else np.zeros((4, 0)),
        sla.block_diag(*Ds),
        tuple(f"e_{c}" for c in CHANNELS),
        tuple(f"v_{c}" for c in CHANNELS),
        tuple(names),
    )


def _lti_block(K: ct.LTI, design: Design) -> Block:
    """A user controller (counts -> counts, u = -K e): SISO (used per channel) or 4x4."""
    if not isinstance(K, ct.LTI):
        raise InputError(
            "controller", f"expected a python-control LTI system; got {type(K).__name__}"
        )
    Kss = ct.ss(K)
    if (Kss.ninputs, Kss.noutputs) == (1, 1):
        A = sla.block_diag(*[Kss.A] * 4)
        B = sla.block_diag(*[Kss.B] * 4)
        C = sla.block_diag(*[Kss.C] * 4)
        D = sla.block_diag(*[Kss.D] * 4)
    elif (Kss.ninputs, Kss.noutputs) == (4, 4):
        A, B, C, D = Kss.A, Kss.B, Kss.C, Kss.D
    else:
        raise InputError(
            "controller",
            f"expected a SISO or 4x4 system (inputs xu, xd, yu, yd in counts); got "
            f"{Kss.noutputs}x{Kss.ninputs}",
        )
    sampled = design.controller.sampled
    if sampled and Kss.isctime(strict=True):
        A, B, C, D = _discretize_ctrl(A, B, C, D, design)
    elif sampled and not np.isclose(Kss.dt, design.controller.Ts):
        raise InputError("controller", f"discrete controller dt = {Kss.dt} s differs from Ts")
    elif not sampled and Kss.isdtime(strict=True):
        raise InputError(
            "controller", "a discrete-time controller needs a design with controller.Ts > 0"
        )
    return Block(
        np.asarray(A, float),
        np.asarray(B, float),
        np.asarray(C, float),
        np.asarray(D, float),
        tuple(f"e_{c}" for c in CHANNELS),
        tuple(f"v_{c}" for c in CHANNELS),
        tuple(f"k{j}" for j in range(A.shape[0])),
    )


def _discretize_ctrl(A, B, C, D, design: Design):
    if A.shape[0] == 0:
        return A, B, C, D
    method = {"tustin": "bilinear", "zoh": "zoh", "backward": "backward_diff"}[
        design.controller.discretization
    ]
    Ad, Bd, Cd, Dd, _ = ss.cont2discrete((A, B, C, D), design.controller.Ts, method=method)
    return Ad, Bd, Cd, Dd


def controller_block(design: Design, controller: ct.LTI | None = None) -> Block:
    """The feedback controller as a block (inputs ``e_*`` counts, outputs ``v_*``; u = -v).

    Continuous for a continuous design, discretized for a sampled one.
    """
    if controller is not None:
        return _lti_block(controller, design)
    blk = _pid_block(design)
    if design.controller.sampled:
        A, B, C, D = _discretize_ctrl(blk.A, blk.B, blk.C, blk.D, design)
        blk = Block(A, B, C, D, blk.inputs, blk.outputs, blk.states)
    return blk


def _amplifier_block(design: Design) -> Block:
    tau, Kw = design.amplifier.time_constant, design.amplifier.gain
    return Block(
        -np.eye(4) / tau,
        np.eye(4) * Kw / tau,
        np.eye(4),
        np.zeros((4, 4)),
        tuple(f"a_{c}" for c in CHANNELS),
        tuple(f"i_{c}" for c in CHANNELS),
        tuple(f"amp_{c}" for c in CHANNELS),
    )


def _delay_block(T: float, order: int, names_in, names_out) -> Block:
    num, den = ct.pade(T, order)
    s1 = ct.ss(ct.tf(num, den))
    return Block(
        sla.block_diag(*[s1.A] * 4),
        sla.block_diag(*[s1.B] * 4),
        sla.block_diag(*[s1.C] * 4),
        sla.block_diag(*[s1.D] * 4),
        tuple(names_in),
        tuple(names_out),
        tuple(f"pade_{c}_{k}" for c in CHANNELS for k in range(s1.nstates)),
    )


def _wire_to_amplifier(design: Design, blocks: list, wiring: dict, source: dict) -> None:
    """Wire each channel's controller signal ``source[c] = (signal, gain)`` to the amplifier
    input, through the continuous Padé delay block when ``controller.delay > 0``."""
    if design.controller.delay > 0:
        blocks.append(
            _delay_block(
                design.controller.delay,
                design.controller.pade_order,
                [f"dl_in_{c}" for c in CHANNELS],
                [f"dl_out_{c}" for c in CHANNELS],
            )
        )
        for c, (sig, g) in source.items():
            wiring[f"dl_in_{c}"] = {sig: g}
            wiring[f"ua_{c}"] = {f"dl_out_{c}": 1.0}
    else:
        for c, (sig, g) in source.items():
            wiring[f"ua_{c}"] = {sig: g}


def _mech_block(design: Design, speed: float) -> Block:
    P = plant_at(design, speed)
    return Block(
        P.A, P.B, P.C, P.D, tuple(P.input_labels), tuple(P.output_labels), tuple(P.state_labels)
    )


def _output_block(design: Design) -> Block:
    """Static outputs: measured sensor signals, bearing forces and torques."""
    b = design.bearings
    Tm_T = np.array(
        [[1, 1, 0, 0], [b.l_mu, -b.l_md, 0, 0], [0, 0, 1, 1], [0, 0, -b.l_mu, b.l_md]], float
    )
    ins = [
        *(f"s_{c}" for c in CHANNELS),
        *(f"ds_{c}" for c in CHANNELS),
        *(f"bi_{c}" for c in CHANNELS),
        *(f"bd_{c}" for c in CHANNELS),
    ]
    outs = [
        *(f"sensor_{c}" for c in CHANNELS),
        *(f"F_{c}" for c in CHANNELS),
        "M_beta",
        "M_alpha",
    ]
    D = np.zeros((len(outs), len(ins)))
    D[0:4, 0:4] = np.eye(4)
    D[0:4, 4:8] = np.eye(4)
    Ki, Kh = np.diag(b.Ki), np.diag(b.Kh)
    D[4:8, 8:12] = Ki
    D[4:8, 12:16] = Kh
    F = D[4:8]
    D[8] = Tm_T[1] @ F
    D[9] = Tm_T[3] @ F
    return Block.static(D, ins, outs)


def _parts(design: Design, speed: float, controller: ct.LTI | None):
    """Blocks, wiring and signal names of the loop at ``speed`` (rad/s)."""
    mech = _mech_block(design, speed)
    ctrl = controller_block(design, controller)
    amp = _amplifier_block(design)
    mm_w = [n for n in mech.inputs if not n.startswith("i_")]
    coupled = design.base.model == "coupled"
    outb = _output_block(design)
    exo = [*mm_w, *(f"d_sensor_{c}" for c in CHANNELS), *(f"d_amp_{c}" for c in CHANNELS)]
    outputs = list(_FEEDBACK_OUTPUTS)
    if coupled:
        outputs += ["theta_x", "theta_y", "thetadot_x", "thetadot_y"]
    cpm = counts_per_metre(design)
    wiring: dict[str, dict[str, float]] = {}
    for c in CHANNELS:
        wiring[f"i_{c}"] = {f"i_{c}": 1.0}
        wiring[f"s_{c}"] = {f"s_{c}": 1.0}
        wiring[f"ds_{c}"] = {f"d_sensor_{c}": 1.0}
        wiring[f"bi_{c}"] = {f"i_{c}": 1.0}
        wiring[f"bd_{c}"] = {c: 1.0}
        wiring[f"e_{c}"] = {f"sensor_{c}": cpm}
    for n in mm_w:
        wiring[n] = {n: 1.0}
    amp_in_blk = Block.static(
        np.hstack([np.eye(4), np.eye(4)]),
        [*(f"ua_{c}" for c in CHANNELS), *(f"da_{c}" for c in CHANNELS)],
        [f"amp_in_{c}" for c in CHANNELS],
    )
    for c in CHANNELS:
        wiring[f"a_{c}"] = {f"amp_in_{c}": 1.0}
        wiring[f"da_{c}"] = {f"d_amp_{c}": 1.0}
    return mech, ctrl, amp, outb, amp_in_blk, mm_w, exo, outputs, cpm, wiring


def _continuous_part(design: Design, speed: float, parts):
    """The held continuous part of a sampled loop (plant, amplifier, continuous delay)."""
    mech, _, amp, outb, amp_in_blk, mm_w, _, outputs, _, wiring = parts
    cont_exo = [*mm_w, *(f"d_sensor_{c}" for c in CHANNELS), *(f"hold_{c}" for c in CHANNELS)]
    cwiring = {k: v for k, v in wiring.items() if not k.startswith(("e_", "ua_", "da_"))}
    blocks = [mech, amp, outb, amp_in_blk]
    _wire_to_amplifier(design, blocks, cwiring, {c: (f"hold_{c}", 1.0) for c in CHANNELS})
    # d_amp is held like the DAC output: add it to the held signal
    for c in CHANNELS:
        cwiring[f"da_{c}"] = {}
    cont_out = [*outputs, *(f"sensor_{c}" for c in CHANNELS if f"sensor_{c}" not in outputs)]
    return connect(blocks, cwiring, cont_exo, cont_out), cont_exo, cont_out


def sampled_closer(design: Design, controller: ct.LTI | None):
    """A function ``speed -> (A, B, C, D, inputs, outputs, states, Ts)`` of a sampled design's
    exact discrete loop. The continuous part is affine in speed (assembled once, at speeds 0
    and 1); each call only takes the matrix exponential of the hold and closes the loop."""
    parts = _parts(design, 0.0, controller)
    con0, cont_exo, cont_out = _continuous_part(design, 0.0, parts)
    con1, _, _ = _continuous_part(design, 1.0, _parts(design, 1.0, controller))
    A1, B1 = con1.A - con0.A, con1.B - con0.B
    ctrl, exo, outputs, cpm = parts[1], parts[6], parts[7], parts[8]
    Ts = design.controller.Ts
    n, m = con0.A.shape[0], con0.B.shape[1]
    nd = design.controller.delay_samples
    extra = []
    dwiring: dict[str, dict[str, float]] = {}
    for s in cont_exo:
        if not s.startswith("hold_"):
            dwiring["pc_" + s] = {s: 1.0}
    for c in CHANNELS:
        dwiring[f"e_{c}"] = {f"po_sensor_{c}": cpm}
    if nd > 0:
        # shift register u_{k-nd}, per channel
        Ash = np.diag(np.ones(nd - 1), -1)
        Bsh = np.zeros((nd, 1))
        Bsh[0, 0] = 1.0
        Csh = np.zeros((1, nd))
        Csh[0, -1] = 1.0
        extra.append(
            Block(
                sla.block_diag(*[Ash] * 4),
                sla.block_diag(*[Bsh] * 4),
                sla.block_diag(*[Csh] * 4),
                np.zeros((4, 4)),
                tuple(f"sh_in_{c}" for c in CHANNELS),
                tuple(f"sh_out_{c}" for c in CHANNELS),
                tuple(f"delay_{c}_{k}" for c in CHANNELS for k in range(nd)),
            )
        )
        for c in CHANNELS:
            dwiring[f"sh_in_{c}"] = {f"v_{c}": -1.0}
            dwiring[f"pc_hold_{c}"] = {f"sh_out_{c}": 1.0, f"d_amp_{c}": 1.0}
    else:
        for c in CHANNELS:
            dwiring[f"pc_hold_{c}"] = {f"v_{c}": -1.0, f"d_amp_{c}": 1.0}
    d_out = ["po_" + o for o in outputs]

    def close(speed: float):
        Mx = np.zeros((n + m, n + m))
        Mx[:n, :n] = (con0.A + speed * A1) * Ts
        Mx[:n, n:] = (con0.B + speed * B1) * Ts
        E = sla.expm(Mx)
        plant_d = Block(
            E[:n, :n],
            E[:n, n:],
            con0.C,
            con0.D,
            tuple("pc_" + s for s in cont_exo),
            tuple("po_" + s for s in cont_out),
            con0.states,
        )
        # amp_in seen by the loop includes d_amp (held): the amp_in output of the plant block
        # already carries hold_*, which is u + d_amp here.
        con_d = connect([plant_d, ctrl, *extra], dwiring, exo, d_out)
        return (
            con_d.A,
            con_d.B,
            con_d.C,
            con_d.D,
            con_d.inputs,
            tuple(o[3:] for o in con_d.outputs),
            con_d.states,
            Ts,
        )

    return close


def assemble(design: Design, speed: float, controller: ct.LTI | None):
    """Return (A, B, C, D, inputs, outputs, states, dt) of the closed loop at ``speed`` (rad/s).

    Continuous: the interconnection of the blocks; sampled: the exact zero-order-hold
    equivalent of the continuous part, then closed through the discrete controller
    (:func:`sampled_closer`).
    """
    if design.controller.sampled:
        return sampled_closer(design, controller)(speed)
    mech, ctrl, amp, outb, amp_in_blk, _, exo, outputs, _, wiring = _parts(
        design, speed, controller
    )
    blocks = [mech, amp, outb, ctrl, amp_in_blk]
    _wire_to_amplifier(design, blocks, wiring, {c: (f"v_{c}", -1.0) for c in CHANNELS})
    con = connect(blocks, wiring, exo, outputs)
    return con.A, con.B, con.C, con.D, con.inputs, con.outputs, con.states, 0.0


@speed_checked()
def closed_loop(design: Design, speed: float, controller: ct.LTI | None = None) -> ct.StateSpace:
    """The closed loop at rotor speed ``speed`` (rad/s), with named signals.

    Parameters
    ----------
    design : Design
    speed : float
        Rotor speed Omega (rad/s).
    controller : control.LTI, optional
        Replaces the design's PID: a SISO system (used on every channel) or a 4x4 one, from ADC
        counts (xu, xd, yu, yd) to amplifier-input counts, with the sign convention of the PID:
        ``u = -K e``. Continuous systems are discretized when the design is sampled.

    Returns
    -------
    control.StateSpace
        Continuous, or discrete with ``dt = Ts`` for a sampled design. Inputs: base motion
        (``thetadot_x, thetadot_y`` rad/s, ``thetaddot_x, thetaddot_y`` rad/s^2; or
        ``base_torque_x/y`` N m for the coupled base), ``force_x/y`` (N), ``torque_beta/alpha``
        (N m), ``accel_x/y`` (m/s^2, base translational acceleration at the rotor centre),
        ``d_sensor_*`` (m) and ``d_amp_*`` (counts). Outputs: ``x, beta, y, alpha``; bearing
        displacements ``xu, xd, yu, yd`` (m); measured sensor signals ``sensor_*`` (m, including
        ``d_sensor``); control currents ``i_*`` (A, without bias); amplifier inputs
        ``amp_in_*`` (counts); bearing forces ``F_*`` (N); bearing torques ``M_beta, M_alpha``
        (N m); and for the coupled base ``theta_x, theta_y, thetadot_x, thetadot_y``.

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design("seed_table1")
    >>> cl = amb.closed_loop(d, speed=3000 * 2 * 3.141592653589793 / 60)
    >>> cl.nstates, bool(max(cl.poles().real) < 0)
    (20, True)
    >>> G = cl["beta", "thetadot_x"]          # tilt response to a base rate
    """
    A, B, C, D, inputs, outputs, states, dt = assemble(design, speed, controller)
    return ct.ss(
        A,
        B,
        C,
        D,
        dt,
        inputs=list(inputs),
        outputs=list(outputs),
        states=list(states),
        name="closed_loop",
    )
