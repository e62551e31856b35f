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

import numpy as np
import scipy.linalg as sla

from .._lazy import lazy_module
from ..design import CHANNELS, Design
from ..errors import InputError
from .blocks import Block, connect
from .engine import balancing_scale
from .plant import plant_matrices
from .speedcheck import speed_checked

ct = lazy_module("control")
ss = lazy_module("scipy.signal")

__all__ = [
    "SampledLoop",
    "closed_loop",
    "controller_block",
    "counts_per_metre",
    "discretize_filter",
    "notch_loop_map",
    "notch_schedule",
    "sampled_closer",
]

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


def _pid_block(design: Design, speed: float = 0.0, segment: int | None = None) -> Block:
    """Decentralized PID, input ADC counts e, output v with u = -v (counts), with the
    speed-scaled tilt cross-feedback of ``controller.cross`` and the gains of
    ``controller.schedule`` at ``speed`` (rad/s; ``segment``: the affine formula of that
    schedule band, :meth:`~amb_design.design.GainSchedule.value`).

    States are scaled to metres of sensor displacement (integral in m s, filter in m), which
    keeps the realization well conditioned. The state set does not depend on the speed (an
    integral or filter state is kept when its gain is non-zero at any breakpoint), so ``A``
    and ``B`` are speed independent and ``C``, ``D`` are affine in the speed on each schedule
    band: the closed loop stays (piecewise) affine.

    Cross-feedback (:class:`~amb_design.design.CrossGains`): with ``e_tx = (e_xu - e_xd)/2``,
    ``e_ty = (e_yu - e_yd)/2`` and ``D(s) = N s/(s + N)``, ``c_x = -W (kP + kD D) e_ty``,
    ``c_y = +W (kP + kD D) e_tx``; ``v_xu += c_x``, ``v_xd -= c_x``, ``v_yu += c_y``,
    ``v_yd -= c_y``. Positive ``kD`` counteracts the gyroscopic coupling.
    """
    c = counts_per_metre(design)
    ctrl = design.controller
    chans, cross = ctrl.gains_at(speed, segment)
    sch = ctrl.schedule

    def ever(k: str, j: int) -> bool:
        if sch is not None and sch.has(k):
            return any(v > 0 for v in sch.values(k))
        return getattr(ctrl.channels[j], k) > 0

    As, Bs, Cs, Ds, names = [], [], [], [], []
    for j, (ch, g) in enumerate(zip(CHANNELS, chans, strict=True)):
        a, b, cc, d = [], [], [], g.kP
        if ever("kI", j):
            a.append(0.0)
            b.append(1.0 / c)
            cc.append(g.kI * c)
            names.append(f"pid_int_{ch}")
        if ever("kD", j):
            a.append(-g.N)
            b.append(g.N / c)
            cc.append(-g.kD * g.N * c)
            d += g.kD * g.N
            names.append(f"pid_der_{ch}")
        As.append(np.diag(a) if a else np.zeros((0, 0)))
        Bs.append(np.array(b).reshape(-1, 1))
        Cs.append(np.array(cc).reshape(1, -1))
        Ds.append(np.array([[d]]))
    A = sla.block_diag(*As) if names else np.zeros((0, 0))
    B = sla.block_diag(*Bs) if names else np.zeros((0, 4))
    C = sla.block_diag(*Cs) if names else np.zeros((4, 0))
    D = sla.block_diag(*Ds)
    if cross is not None:
        W = float(speed)
        # differential errors (counts) from e; the outputs' pattern from c_x, c_y
        Ed = np.array([[0.5, -0.5, 0.0, 0.0], [0.0, 0.0, 0.5, -0.5]])  # e_tx, e_ty
        # [c_x, c_y] = W * R @ f(e_t), R = [[0, -1], [1, 0]] (c_x from e_ty, c_y from e_tx)
        R = np.array([[0.0, -1.0], [1.0, 0.0]])
        Out = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
        G = W * Out @ R  # (4, 2): v per unit f(e_tx), f(e_ty)
        D = D + (cross.kP + cross.kD * cross.N) * (G @ Ed)
        if cross.kD != 0.0 or (sch is not None and sch.has("cross_kD")):
            # filter states z_t (m): z' = -N z + (N/c) e_t; D(s) e_t = N e_t - N c z
            A = sla.block_diag(A, -cross.N * np.eye(2))
            B = np.vstack([B, (cross.N / c) * Ed])
            C = np.hstack([C, -cross.kD * cross.N * c * G])
            names += ["cross_der_tx", "cross_der_ty"]
    return Block(
        A,
        B,
        C,
        D,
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
    return discretize_filter(design, A, B, C, D)


def controller_block(
    design: Design,
    controller: ct.LTI | None = None,
    speed: float = 0.0,
    segment: int | None = None,
) -> Block:
    """The feedback controller as a block (inputs ``e_*`` counts, outputs ``v_*``; u = -v).

    Continuous for a continuous design, discretized for a sampled one. ``controller``
    replaces the design's; a design of ``controller.type`` ``"ss"`` or ``"tf"`` uses its own
    user system. ``speed`` (rad/s) and ``segment`` matter for a PID with cross-feedback or a
    gain schedule (:func:`_pid_block`).
    """
    if controller is None and design.controller.type != "pid":
        controller = design.controller.lti()
    if controller is not None:
        return _lti_block(controller, design)
    blk = _pid_block(design, speed, segment)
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


def pade_delay(T: float, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State-space (A, B, C, D) of the diagonal Padé approximant of ``exp(-s T)`` of ``order``.

    The coefficients are those of :func:`control.pade` (Golub and Van Loan, *Matrix
    Computations*, the diagonal Padé approximant ``Dpq(z)`` with ``p = q = order``); the
    realization is the controllable companion form of :func:`scipy.signal.tf2ss`. Written out
    here (a few lines) so that assembling a loop needs neither python-control nor
    ``scipy.signal`` at run time: the gates never hand a system to the user, and those two
    imports cost more than the seed's whole speed certificate. ``tests/test_model_physics.py``
    checks it against both.

    Parameters
    ----------
    T : float
        Delay (s), > 0.
    order : int
        Numerator and denominator degree, >= 1.
    """
    n = int(order)
    num = np.zeros(n + 1)
    den = np.zeros(n + 1)
    num[-1] = den[-1] = 1.0
    cn = cd = 1.0
    for k in range(1, n + 1):
        cn *= -T * (n - k + 1) / (2 * n - k + 1) / k
        cd *= T * (n - k + 1) / (2 * n - k + 1) / k
        num[n - k] = cn
        den[n - k] = cd
    num, den = num / den[0], den / den[0]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (num[1:] - num[0] * den[1:]).reshape(1, n)
    D = np.array([[num[0]]])
    return A, B, C, D


def _delay_block(T: float, order: int, names_in, names_out) -> Block:
    A, B, C, D = pade_delay(T, order)
    return Block(
        sla.block_diag(*[A] * 4),
        sla.block_diag(*[B] * 4),
        sla.block_diag(*[C] * 4),
        sla.block_diag(*[D] * 4),
        tuple(names_in),
        tuple(names_out),
        tuple(f"pade_{c}_{k}" for c in CHANNELS for k in range(A.shape[0])),
    )


def _wire_to_amplifier(design: Design, blocks: list, wiring: dict, source: dict) -> None:
    """Wire each channel's controller signal ``source[c] = (signal, gain)`` (or a dict of
    ``{signal: gain}`` terms) to the amplifier input, through the continuous Padé delay block
    when ``controller.delay > 0``."""
    source = {c: (v if isinstance(v, dict) else {v[0]: v[1]}) for c, v in source.items()}
    if design.controller.delay > 0:
        blocks.append(
            _delay_block(
                design.controller.delay,
                design.controller.pade_order,
                [f"dl_in_{c}" for c in CHANNELS],
                [f"dl_out_{c}" for c in CHANNELS],
            )
        )
        for c, terms in source.items():
            wiring[f"dl_in_{c}"] = dict(terms)
            wiring[f"ua_{c}"] = {f"dl_out_{c}": 1.0}
    else:
        for c, terms in source.items():
            wiring[f"ua_{c}"] = dict(terms)


def _mech_block(design: Design, speed: float) -> Block:
    return Block(*plant_matrices(design, speed))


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


def _parts(design: Design, speed: float, controller: ct.LTI | None, segment: int | None = None):
    """Blocks, wiring and signal names of the loop at ``speed`` (rad/s)."""
    mech = _mech_block(design, speed)
    ctrl = controller_block(design, controller, speed, segment)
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


class SampledLoop:
    """A sampled design's loop: its held continuous part, affine in speed, and the closure.

    The continuous part (plant, amplifier, continuous delay) is ``x' = (A0 + W A1) x +
    (B0 + W B1) u`` with inputs ``held_inputs`` (the exogenous inputs and ``hold_*``, the DAC
    output held over each period); the exact zero-order-hold equivalent over ``Ts``
    (:func:`~amb_design.model.propagate.discretize`) is closed through the discrete controller
    and the ``delay_samples`` shift register. The closure is affine in the discretized part
    ``(Phi, Gam)`` (the loop's algebra involves only its ``C`` and ``D``), so :meth:`close`
    closes a whole stack of continuous parts at once (a mismatch set) with one connection,
    made here. Calling the object with a speed gives the closed loop
    ``(A, B, C, D, inputs, outputs, states, Ts)``.

    Attributes
    ----------
    A0, A1 : (n, n) ndarray
    B0, B1 : (n, m) ndarray
    held_inputs, held_states : tuple of str
    Ts : float
        Sampling period (s).
    inputs, outputs, states : tuple of str
        Names of the closed loop's signals (as :func:`closed_loop`).
    """

    def __init__(self, design: Design, controller: ct.LTI | None, notch=None):
        from .propagate import discretize

        self._discretize = discretize
        parts = _parts(design, 0.0, controller)
        con0, cont_exo, cont_out = _continuous_part(design, 0.0, parts)
        con1, _, _ = _continuous_part(design, 1.0, _parts(design, 1.0, controller))
        self.A0, self.B0 = con0.A, con0.B
        self.A1, self.B1 = con1.A - con0.A, con1.B - con0.B
        self.held_inputs = tuple(cont_exo)
        self.held_states = tuple(con0.states)
        ctrl, exo, outputs, cpm = parts[1], parts[6], parts[7], parts[8]
        self.Ts = design.controller.Ts
        n, m = con0.A.shape[0], con0.B.shape[1]
        nd = design.controller.delay_samples
        extra = []
        dwiring: dict[str, dict[str, float]] = {}
        for sig in cont_exo:
            if not sig.startswith("hold_"):
                dwiring["pc_" + sig] = {sig: 1.0}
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
            ctrl_out = "sh_in_{c}"
        else:
            for c in CHANNELS:
                dwiring[f"pc_hold_{c}"] = {f"v_{c}": -1.0, f"d_amp_{c}": 1.0}
            ctrl_out = "pc_hold_{c}"
        if notch is not None:
            from .notch import wire_notch

            src = {c: dwiring[ctrl_out.format(c=c)] for c in CHANNELS}
            for c, terms in wire_notch(design, dwiring, "po_sensor_{c}", cpm, src).items():
                dwiring[ctrl_out.format(c=c)] = terms
        # the closure with the plant's (Phi, Gam) zero: the controller and shift-register rows,
        # the outputs, and the map from the loop's state and inputs to the plant's inputs
        plant0 = Block(
            np.zeros((n, n)),
            np.zeros((n, m)),
            con0.C,
            con0.D,
            tuple("pc_" + sig for sig in cont_exo),
            tuple("po_" + sig for sig in cont_out),
            con0.states,
        )
        # amp_in seen by the loop includes d_amp (held): the amp_in output of the plant block
        # already carries hold_*, which is u + d_amp here.
        self._notch = notch
        # a PID with cross-feedback or a gain schedule changes with the speed: rebuilt per call
        self._varies = controller is None and design.controller.speed_dependent
        if notch is not None or self._varies:
            # the speed-tracking notch's block depends on the speed's band: connected per call
            self._design, self._plant0 = design, plant0
            self._blocks, self._wiring, self._exo = [ctrl, *extra], dwiring, exo
            self._d_out = ["po_" + o for o in outputs]
            from .notch import notch_block

            self._notch_block = notch_block
            blocks = [plant0, ctrl, *extra]
            if notch is not None:
                blocks.append(notch_block(design, notch.band_at(0.0), 0.0, self.Ts))
        else:
            blocks = [plant0, ctrl, *extra]
        con = connect(blocks, dwiring, exo, ["po_" + o for o in outputs])
        self._n, self._m = n, m
        self._A, self._B, self.C, self.D = con.A, con.B, con.C, con.D
        self._U, self._V = con.U[:m], con.V[:m]  # the plant block's inputs come first
        self.inputs = tuple(con.inputs)
        self.outputs = tuple(o[3:] for o in con.outputs)
        self.states = tuple(con.states)

    def held(self, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """Continuous part ``(A, B)`` at ``speed`` (rad/s)."""
        return self.A0 + speed * self.A1, self.B0 + speed * self.B1

    def close(
        self,
        Phi: np.ndarray,
        Gam: np.ndarray,
        held_inputs=None,
        inputs=None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closed-loop ``(A, B)`` of discretized continuous parts, batched.

        Parameters
        ----------
        Phi : (..., n, n) ndarray
        Gam : (..., n, k) ndarray
            Input matrix of the held inputs ``held_inputs`` (all of them by default); an input
            left out must not be driven by the loop (the ``hold_*`` inputs must be given).
        inputs : sequence of str, optional
            Closed-loop input columns to return (all by default); each must reach the plant
            only through ``held_inputs``.

        Returns
        -------
        (A (..., N, N), B (..., N, len(inputs)))
        """
        if self._notch is not None:
            raise InputError(
                "notch.enable",
                "the batched closure does not model the speed-tracking notch (its block "
                "changes with the speed's band); call the loop with a speed instead",
            )
        if self._varies:
            raise InputError(
                "controller",
                "the batched closure does not model a speed-dependent controller (cross-"
                "feedback or gain schedule); call the loop with a speed instead",
            )
        n = self._n
        hi = list(self.held_inputs) if held_inputs is None else list(held_inputs)
        rows = [self.held_inputs.index(h) for h in hi]
        left = [j for j in range(self._m) if j not in rows]
        cols = (
            list(range(len(self.inputs)))
            if inputs is None
            else [self.inputs.index(i) for i in inputs]
        )
        if left and (np.any(self._U[left]) or np.any(self._V[np.ix_(left, cols)])):
            raise InputError(
                "held_inputs", "an input the loop or the asked inputs drive is left out"
            )
        Phi = np.asarray(Phi, float)
        Gam = np.asarray(Gam, float)
        lead = np.broadcast_shapes(Phi.shape[:-2], Gam.shape[:-2])
        A = np.broadcast_to(self._A, (*lead, *self._A.shape)).copy()
        B = np.broadcast_to(self._B[:, cols], (*lead, self._B.shape[0], len(cols))).copy()
        A[..., :n, :n] += Phi
        A[..., :n, :] += Gam @ self._U[rows]
        B[..., :n, :] += Gam @ self._V[np.ix_(rows, cols)]
        return A, B

    def __call__(self, speed: float):
        Phi, Gam, _ = self._discretize(*self.held(speed), self.Ts, "zoh")
        if self._notch is None and not self._varies:
            A, B = self.close(Phi, Gam)
            return A, B, self.C, self.D, self.inputs, self.outputs, self.states, self.Ts
        p0 = self._plant0
        plant_d = Block(Phi, Gam, p0.C, p0.D, p0.inputs, p0.outputs, p0.states)
        blocks = list(self._blocks)
        if self._varies:
            blocks[0] = controller_block(self._design, None, float(speed))
        if self._notch is not None:
            blocks.append(
                self._notch_block(self._design, self._notch.band_at(speed), speed, self.Ts)
            )
        con = connect([plant_d, *blocks], self._wiring, self._exo, self._d_out)
        outs = tuple(o[3:] for o in con.outputs)
        return con.A, con.B, con.C, con.D, con.inputs, outs, con.states, self.Ts


def sampled_closer(design: Design, controller: ct.LTI | None, notch=None) -> SampledLoop:
    """A sampled design's loop, :class:`SampledLoop`: called with a speed it gives
    ``(A, B, C, D, inputs, outputs, states, Ts)`` of the exact discrete loop. The continuous
    part is affine in speed (assembled once, at speeds 0 and 1); each call only takes the
    matrix exponential of the hold and closes the loop. ``notch`` (a
    :class:`~amb_design.model.notch.NotchSchedule`) adds the discrete speed-tracking notch of
    its band at each speed."""
    return SampledLoop(design, controller, notch)


def discretize_filter(design: Design, A, B, C, D):
    """A continuous software filter (controller, feedforward) discretized the way the design's
    controller is (``controller.discretization``, period ``controller.Ts``)."""
    if np.asarray(A).shape[0] == 0:
        return A, B, C, D
    method = {"tustin": "bilinear", "zoh": "zoh", "backward": "backward_diff"}[
        design.controller.discretization
    ]
    Ad, Bd, Cd, Dd, _ = ss.cont2discrete((A, B, C, D), design.controller.Ts, method=method)
    return Ad, Bd, Cd, Dd


def assemble(design: Design, speed: float, controller: ct.LTI | None, notch=None, segment=None):
    """Return (A, B, C, D, inputs, outputs, states, dt) of the closed loop at ``speed`` (rad/s).

    Continuous: the interconnection of the blocks; sampled: the exact zero-order-hold
    equivalent of the continuous part, then closed through the discrete controller
    (:func:`sampled_closer`). ``notch``: a :class:`~amb_design.model.notch.NotchBand`
    (continuous; its rotation ``T0 + speed T1`` is used as is, so two assemblies give the
    band's affine parts) or a :class:`~amb_design.model.notch.NotchSchedule` (sampled); None
    for the loop without the speed-tracking notch.
    """
    if design.controller.sampled:
        return sampled_closer(design, controller, notch)(speed)
    return assemble_bands(design, speed, controller, [notch], segment)[0]


def assemble_bands(
    design: Design, speed: float, controller: ct.LTI | None, bands, segment: int | None = None
) -> list:
    """:func:`assemble` (continuous) once per notch band of ``bands`` (None for no notch),
    building the plant and controller blocks once (``segment``: the gain schedule's band
    whose affine formula the controller uses, :func:`_pid_block`)."""
    mech, ctrl, amp, outb, amp_in_blk, _, exo, outputs, cpm, wiring0 = _parts(
        design, speed, controller, segment
    )
    out = []
    for notch in bands:
        wiring = {k: dict(v) for k, v in wiring0.items()}
        blocks = [mech, amp, outb, ctrl, amp_in_blk]
        source = {c: {f"v_{c}": -1.0} for c in CHANNELS}
        if notch is not None:
            from .notch import notch_block, wire_notch

            blocks.append(notch_block(design, notch, speed))
            source = wire_notch(design, wiring, "sensor_{c}", cpm, source)
        _wire_to_amplifier(design, blocks, wiring, source)
        con = connect(blocks, wiring, exo, outputs)
        out.append((con.A, con.B, con.C, con.D, con.inputs, con.outputs, con.states, 0.0))
    return out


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
        With ``notch.enable`` the speed-tracking notch of the band holding ``speed`` is in the
        loop (states ``notch1x_xu_1`` ...; :mod:`amb_design.model.notch`).

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design("seed_table1")
    >>> cl = amb.closed_loop(d, speed=3000 * 2 * 3.141592653589793 / 60)
    >>> cl.nstates, bool(max(cl.poles().real) < 0)
    (20, True)
    >>> G = cl["beta", "thetadot_x"]          # tilt response to a base rate
    """
    notch = None
    if design.notch.enable:
        notch = notch_schedule(design, controller)
        if not design.controller.sampled:
            notch = notch.band_at(speed)
    A, B, C, D, inputs, outputs, states, dt = assemble(design, speed, controller, notch)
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


# --------------------------------------------------------------------------------------------
# the speed-tracking notch's schedule: the loop it closes around (amb_design.model.notch)
# --------------------------------------------------------------------------------------------
def notch_loop_map(design: Design, controller: ct.LTI | None = None):
    """``M(speeds, h)``: the map from the filter output to its input with the notch absent,
    (S, 4, 4) complex, at ``j h W`` (continuous) or ``e^{j h W Ts}`` (sampled)."""
    nt = design.notch
    cpm = counts_per_metre(design)
    sampled = design.controller.sampled
    if sampled:
        closer = sampled_closer(design, controller)
        A0 = None
        *_, ins, outs, _, Ts = closer(0.0)
    else:
        A0, B0, C, D, ins, outs, _, _ = assemble(design, 0.0, controller)
        A1, B1, *_ = assemble(design, 1.0, controller)
        A1, B1 = A1 - A0, B1 - B0
        Ts = 0.0
    varies = controller is None and design.controller.speed_dependent
    inj = "d_sensor_{c}" if nt.placement == "series" else "d_amp_{c}"
    ii = [list(ins).index(inj.format(c=c)) for c in CHANNELS]
    oo = [list(outs).index(f"sensor_{c}") for c in CHANNELS]

    def M(speeds, h):
        speeds = np.atleast_1d(np.asarray(speeds, float))
        out = np.empty((speeds.size, 4, 4), complex)
        for k, w in enumerate(speeds):
            if A0 is None:
                A, B, C_, D_, *_ = closer(float(w))
                x = np.exp(1j * h * w * Ts)
            elif varies:  # a scheduled or cross-fed PID: the loop at this speed, exactly
                A, B, C_, D_, *_ = assemble(design, float(w), controller)
                x = 1j * h * w
            else:
                A, B, C_, D_ = A0 + w * A1, B0 + w * B1, C, D
                x = 1j * h * w
            Tb = balancing_scale(A)
            Ab = A * (Tb[None, :] / Tb[:, None])
            X = np.linalg.solve(x * np.eye(A.shape[0]) - Ab, B[:, ii] / Tb[:, None])
            G = (C_[oo] * Tb[None, :]) @ X + D_[np.ix_(oo, ii)]
            if nt.placement == "series":
                out[k] = -(nt.fraction * G + (1.0 - nt.fraction) * np.eye(4))
            else:
                out[k] = -cpm * G
        return out

    return M, Ts


def notch_schedule(design: Design, controller: ct.LTI | None = None):
    """The speed-tracking notch of ``design`` over speed: switch-on speed, breakpoints, bands
    (:class:`~amb_design.model.notch.NotchSchedule`; the method is in
    :mod:`amb_design.model.notch`).

    Parameters
    ----------
    design : Design
        ``design.notch`` gives the filter; the loop it closes around is the design's (or
        ``controller``'s) without the notch, or its ``notch_basis``'s (the nominal design of
        a :meth:`~amb_design.Design.with_params` variant: the table stays the nominal one).
    controller : control.LTI, optional
        Replaces the design's PID (as :func:`closed_loop`).

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.model.chain import notch_schedule
    >>> s = notch_schedule(amb.load_design().updated({"notch.enable": True}))
    >>> round(s.on_speed / amb.RPM), len(s.bands) > 2
    (609, True)
    """
    from .notch import build_schedule

    basis = design.notch_basis or design
    key = (id(basis), id(controller))
    hit = _SCHEDULES.get(key)
    if hit is not None and hit[0] is basis and hit[1] is controller and hit[2] == design.notch:
        return hit[3]
    M, Ts = notch_loop_map(basis, controller)
    out = build_schedule(design, M, Ts)
    _SCHEDULES[key] = (basis, controller, design.notch, out)
    while len(_SCHEDULES) > 8:
        _SCHEDULES.pop(next(iter(_SCHEDULES)))
    return out


#: The last few schedules, keyed by the (immutable) basis design and controller objects: the
#: uncertainty box's designs share their nominal design's table (``Design.notch_basis``).
_SCHEDULES: dict = {}
