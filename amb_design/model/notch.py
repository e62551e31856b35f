"""The speed-tracking generalized notch (unbalance force rejection) in the controller chain.

Herzog, Buhler, Gahler, Larsonneur, "Unbalance compensation using generalized notch filters in
the multivariable feedback of magnetic bearings", IEEE Trans. Control Syst. Technol. 4(5), 1996.

Structure (per harmonic ``n`` of the rotor speed ``W`` and per bearing channel ``c``)
---------------------------------------------------------------------------------------
Two filter states ``q = (q1, q2)`` with state matrix ``n W J``, ``J = [[0, 1], [-1, 0]]``::

    q' = n W J q + [2 eps, 0]^T z_c          (z_c the filter input, counts)
    w_i = sum_c Re T[i, c] q1_c + Im T[i, c] q2_c       (w the filter output, counts)

so ``F_ic(s) = 2 eps (Re T s - Im T n W) / (s^2 + n^2 W^2)``, which near ``s = j n W`` is
``eps T_ic / (s - j n W)``: a resonator with its poles on ``+-j n W`` and a complex output
matrix ``T`` (the "input rotation": for one channel ``T = |T| e^{j theta}``). The state matrix is
affine in ``W``; so is the output matrix as long as ``T(W)`` is (see the schedule below), and
the closed loop stays a member of the speed family ``A0 + W A1`` on each speed band.

Placement
    * ``series`` (current nulling): the controller sees ``e - w``, the filter is fed by
      ``z = fraction * e - w``. In steady state the filter input has no nX part, so the
      controller input is ``(1 - fraction) e`` at nX: with ``fraction = 1`` no nX control
      current flows (unbalance force rejection), for any stable ``eps``.
    * ``parallel`` (displacement nulling): the filter is fed by the sensor signal ``e`` and
      its output is added to the controller's: infinite loop gain at nX, so the sensor signal
      has no nX part.

The phase schedule (the classic condition, in matrix form)
    Break the loop at the filter: without the notch, the injection ``w`` reaches the filter
    input through ``z = M(s) w``, with ``M = -(fraction S + (1 - fraction) I)`` (series; ``S``
    the 4x4 sensitivity at the sensor, ``d_sensor -> sensor``) or ``M = -ks Kad G`` (parallel;
    ``G`` the map ``d_amp -> sensor``). Closed around the filter, the poles solve
    ``det(I - F(s) M(s)) = 0``; near ``j n W`` to first order in ``eps``::

        s = j n W + eps * lambda_k(T M(j n W)).

    ``T(W) = -M(j n W)^-1`` (schedule ``"inverse"``) puts every notch pole at ``j n W - eps``:
    straight into the left half-plane at every speed. For one channel this is the textbook
    condition ``theta = -arg S(j W)`` (with the magnitude ``1/|S|``). The per-channel rule
    ``T = diag(-1/M_cc)`` (schedule ``"diagonal"``) ignores the coupling between channels; on
    the seed its translation notch poles leave into the right half-plane (the eigenvalues of
    ``S(jW)`` span 165 deg of phase at 3000 rpm while ``S_cc`` has 8.6 deg). Sampled
    controllers use the exact discrete resonator ``expm(n W Ts J)`` (poles exactly on
    ``e^{+-j n W Ts}``) with input ``[2 eps Ts, 0]``, and ``T = -e^{j n W Ts} M(e^{j n W Ts})^-1``
    moves the poles radially inward, to ``e^{j n W Ts} (1 - eps Ts)``.

    ``T(W)`` is exact at breakpoints and linear in ``W`` between them (a lookup table a DSP
    interpolates), held constant above the last; so on each band the loop is affine in ``W``
    and the exact speed certificate applies band by band
    (:func:`amb_design.analysis.speed_stability`, via
    :func:`amb_design.model.exact.banded_speed_certificate`; the schedule:
    :func:`amb_design.model.chain.notch_schedule`). The default breakpoints are
    adaptive: starting from the switch-on speed and the top of the design's range, a band is
    halved until ``|mu - 1| <= 0.5`` for every first-order factor ``mu`` of
    ``T_pwl(W) T_exact(W)^-1`` at 8 interior speeds (at most 64 bands).

Switch-on speed
    At standstill the filter is two integrators per channel (one of them uncontrollable):
    no loop with it is asymptotically stable; and where the current-nulled rotor (rotor, the
    negative stiffness ``Kh``, no control current) resonates at nX, ``M`` is singular and no
    rotation exists. The notch is therefore switched on at ``on_speed`` (default
    ``max(0.1 * max speed, 1.5 * the highest such "free-rotor critical" below the top)``;
    :func:`free_rotor_criticals`); below it (and above ``off_speed``) its states are kept but
    disconnected and decay at ``-eps``, so the state vector is the same at every speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..design import CHANNELS, Design
from .blocks import Block

__all__ = [
    "NotchBand",
    "NotchSchedule",
    "build_schedule",
    "exact_rotation",
    "free_rotor_criticals",
    "notch_block",
    "notch_state_names",
    "wire_notch",
]

J2 = np.array([[0.0, 1.0], [-1.0, 0.0]])
_ADAPT_POINTS = 8
_ADAPT_TOL = 0.5
_MAX_BANDS = 64


@dataclass(frozen=True)
class NotchBand:
    """One speed band of the notch schedule: ``T(W) = T0 + W T1`` on ``[lo, hi)`` (rad/s).

    Attributes
    ----------
    lo, hi : float
        Band edges (rad/s).
    active : bool
        False below the switch-on and above the switch-off speed (states disconnected).
    T0, T1 : ndarray (H, 4, 4) complex
        Input rotation per harmonic, affine in speed (T1 in 1/(rad/s)).
    """

    lo: float
    hi: float
    active: bool
    T0: np.ndarray
    T1: np.ndarray

    def T(self, speed: float) -> np.ndarray:
        """The rotation matrices (H, 4, 4) at ``speed`` (rad/s)."""
        return self.T0 + float(speed) * self.T1


@dataclass(frozen=True)
class NotchSchedule:
    """The notch of a design resolved over speed (see the module docstring).

    Attributes
    ----------
    harmonics : tuple of int
    gain : float
        ``eps`` (1/s).
    placement, schedule : str
    fraction : float
    on_speed, off_speed : float
        rad/s (``off_speed`` inf for none).
    breakpoints : ndarray (K,)
        Speeds (rad/s) where ``T`` is exact.
    T_break : ndarray (K, H, 4, 4) complex
        ``T`` at the breakpoints.
    bands : tuple of NotchBand
        Covering the whole real line, in increasing order.
    criticals : ndarray
        Free-rotor critical speeds (rad/s) considered for the default switch-on speed.
    sampled : bool
    """

    harmonics: tuple[int, ...]
    gain: float
    placement: str
    schedule: str
    fraction: float
    on_speed: float
    off_speed: float
    breakpoints: np.ndarray
    T_break: np.ndarray
    bands: tuple[NotchBand, ...]
    criticals: np.ndarray
    sampled: bool

    def band_at(self, speed: float) -> NotchBand:
        """The band containing ``speed`` (rad/s)."""
        w = float(speed)
        for b in self.bands:
            if b.lo <= w < b.hi:
                return b
        return self.bands[-1]

    def band_index(self, speeds) -> np.ndarray:
        """Index of the band of each speed (rad/s)."""
        his = np.array([b.hi for b in self.bands[:-1]])
        return np.searchsorted(his, np.asarray(speeds, float), side="right")


def notch_state_names(harmonics) -> tuple[str, ...]:
    """State names of the filter, harmonic-major: ``notch1x_xu_1``, ``notch1x_xu_2``, ..."""
    return tuple(f"notch{h}x_{c}_{k}" for h in harmonics for c in CHANNELS for k in (1, 2))


# --------------------------------------------------------------------------------------------
# the filter block and its wiring
# --------------------------------------------------------------------------------------------
def notch_block(design: Design, band: NotchBand, speed: float, Ts: float = 0.0) -> Block:
    """The filter at ``speed`` (rad/s): inputs ``nf_z_*``, outputs ``nf_w_*`` (counts).

    Continuous (``Ts = 0``) or the exact discrete resonator of a sampled controller.
    """
    nt = design.notch
    hs = nt.harmonics
    eps = nt.gain
    H = len(hs)
    n = 8 * H
    names = notch_state_names(hs)
    ins = tuple(f"nf_z_{c}" for c in CHANNELS)
    outs = tuple(f"nf_w_{c}" for c in CHANNELS)
    if not band.active:
        a = math.exp(-eps * Ts) if Ts else -eps
        return Block(
            a * np.eye(n), np.zeros((n, 4)), np.zeros((4, n)), np.zeros((4, 4)), ins, outs, names
        )
    T = band.T(speed)
    A = np.zeros((n, n))
    B = np.zeros((n, 4))
    C = np.zeros((4, n))
    # With a speed-dependent controller (cross-feedback, gain schedule) the rotation goes to
    # the input side: C, which a series notch feeds into the controller's speed-linear D,
    # stays constant, and the loop stays affine in speed. The two realizations have the same
    # transfer function: with P_ij = Re T_ij I + Im T_ij J2 (commuting with J2, so with R),
    # the states u_i = sum_j P_ij x_j obey u_i' = R u_i + sum_j P_ij [g, 0]^T z_j and give
    # w_i = [1, 0] u_i = sum_j [Re T_ij, Im T_ij] x_j.
    on_input = design.controller.speed_dependent
    for k, h in enumerate(hs):
        R = sla.expm(h * speed * Ts * J2) if Ts else h * speed * J2
        g = 2.0 * eps * (Ts if Ts else 1.0)
        for j in range(4):
            r = 8 * k + 2 * j
            A[r : r + 2, r : r + 2] = R
            if on_input:  # state pair r belongs to output channel j
                B[r, :] = g * T[k, j, :].real
                B[r + 1, :] = -g * T[k, j, :].imag
                C[j, r] = 1.0
            else:  # state pair r belongs to input channel j
                B[r, j] = g
                C[:, r] = T[k, :, j].real
                C[:, r + 1] = T[k, :, j].imag
    return Block(A, B, C, np.zeros((4, 4)), ins, outs, names)


def wire_notch(design: Design, wiring: dict, sensor: str, cpm: float, source: dict) -> dict:
    """Wire the filter into a loop's ``wiring`` (changed in place) and return the amplifier
    source terms.

    ``sensor`` is the name pattern of the measured sensor signal (``"sensor_{c}"`` or
    ``"po_sensor_{c}"``); ``source[c]`` the terms ``{signal: gain}`` that drive channel c's
    amplifier (or delay) input. Series: the controller input ``e_c`` becomes
    ``cpm*sensor - w`` and the filter input ``fraction*cpm*sensor - w``. Parallel: the filter
    input is ``cpm*sensor`` and ``-w`` joins the amplifier terms (added to the controller
    output, whose sign the amplifier terms carry).
    """
    nt = design.notch
    out = {}
    for c in CHANNELS:
        s = sensor.format(c=c)
        terms = dict(source[c])
        if nt.placement == "series":
            wiring[f"e_{c}"] = {s: cpm, f"nf_w_{c}": -1.0}
            wiring[f"nf_z_{c}"] = {s: nt.fraction * cpm, f"nf_w_{c}": -1.0}
        else:
            wiring[f"nf_z_{c}"] = {s: cpm}
            terms[f"nf_w_{c}"] = terms.get(f"nf_w_{c}", 0.0) - 1.0
        out[c] = terms
    return out


# --------------------------------------------------------------------------------------------
# the schedule
# --------------------------------------------------------------------------------------------
def free_rotor_criticals(design: Design, harmonic: int = 1) -> np.ndarray:
    """Rotor speeds (rad/s, > 0) at which the rotor without control current (inertia,
    gyroscopics and the negative stiffness ``Kh`` only) has a free response at ``harmonic``
    times the speed: the real positive ``W`` with ``det(-(nW)^2 M + j n W G(W) + K) = 0``.

    Current nulling at nX leaves exactly that rotor at nX, so the nX response of a current-
    nulled loop is unbounded there, and the loop seen by the notch is singular.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.model.notch import free_rotor_criticals
    >>> [round(float(w) / amb.RPM, 1) for w in free_rotor_criticals(amb.load_design())]
    [406.3]
    """
    from .plant import mechanical_model

    m0, m1 = mechanical_model(design, 0.0), mechanical_model(design, 1.0)
    h = float(harmonic)
    G0, G1 = m0.G, m1.G - m0.G
    P = -(h**2) * m0.M + 1j * h * G1
    R = 1j * h * G0
    K = m0.K.astype(complex)
    n = K.shape[0]
    # W^2 P + W R + K = 0, linearized: [[0, I], [-K, -R]] v = W [[I, 0], [0, P]] v
    Aq = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -R]])
    Bq = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), P]])
    lam = sla.eigvals(Aq, Bq)
    lam = lam[np.isfinite(lam)]
    tol = 1e-8 * max(1.0, float(np.abs(lam).max(initial=0.0)))
    w = lam.real[(np.abs(lam.imag) <= tol) & (lam.real > tol)]
    return np.unique(np.round(w, 9))


def exact_rotation(M: np.ndarray, z0: np.ndarray, schedule: str = "inverse") -> np.ndarray:
    """The rotation that cancels ``M`` (S, 4, 4): ``-z0 M^-1`` (``"inverse"``) or the
    per-channel rule ``-z0/M_cc`` (``"diagonal"``); ``z0`` (S,) is 1 (continuous) or
    ``e^{j n W Ts}`` (sampled)."""
    if schedule == "diagonal":
        d = np.einsum("sii->si", M)
        out = np.zeros_like(M)
        idx = np.arange(4)
        out[:, idx, idx] = -z0[:, None] / d
        return out
    return -z0[:, None, None] * np.linalg.inv(M)


def build_schedule(design: Design, M, Ts: float) -> NotchSchedule:
    """The notch of ``design`` over speed from the loop it closes around.

    Parameters
    ----------
    design : Design
        ``design.notch`` gives the filter.
    M : callable
        ``M(speeds, h)`` (S, 4, 4) complex: the map from the filter output to its input with
        the notch absent, at ``j h W`` (continuous) or ``exp(j h W Ts)`` (sampled); see
        :func:`amb_design.model.chain.notch_schedule`, which builds it.
    Ts : float
        0 (continuous) or the sampling period (s).

    Returns
    -------
    NotchSchedule
    """
    nt = design.notch
    hs = nt.harmonics
    H = len(hs)
    top_range = design.speed.max
    crit = np.unique(np.concatenate([free_rotor_criticals(design, h) * 1.0 for h in hs]))
    if nt.on_speed is not None:
        on = nt.on_speed
    elif nt.schedule_speeds:
        on = nt.schedule_speeds[0]
    else:
        below = crit[crit <= top_range]
        on = max(0.1 * top_range, 1.5 * float(below.max()) if below.size else 0.0)
    off = nt.off_speed

    def exact(speeds):
        speeds = np.atleast_1d(np.asarray(speeds, float))
        out = np.empty((speeds.size, H, 4, 4), complex)
        for k, h in enumerate(hs):
            z0 = np.exp(1j * h * speeds * Ts) if Ts else np.ones(speeds.size, complex)
            out[:, k] = exact_rotation(M(speeds, h), z0, nt.schedule)
        return out

    if nt.schedule_speeds:
        bps = np.array(nt.schedule_speeds, float)
        Tb = exact(bps)
    else:
        top = min(off, max(top_range, 1.25 * on))
        if not top > on:
            top = on * 1.25
        bps, Tb = _adaptive(exact, on, top)
    bands = [
        NotchBand(-math.inf, on, False, np.zeros((H, 4, 4), complex), np.zeros((H, 4, 4), complex))
    ]
    zero = np.zeros((H, 4, 4), complex)
    if bps[0] > on:  # hold the first breakpoint's rotation down to the switch-on speed
        bands.append(NotchBand(on, float(bps[0]), True, Tb[0], zero))
    for k in range(bps.size - 1):
        a, b = float(bps[k]), float(bps[k + 1])
        T1 = (Tb[k + 1] - Tb[k]) / (b - a)
        bands.append(NotchBand(a, b, True, Tb[k] - a * T1, T1))
    if bps[-1] < off:
        bands.append(NotchBand(float(bps[-1]), off, True, Tb[-1], zero))
    if math.isfinite(off):
        bands.append(NotchBand(off, math.inf, False, zero, zero))
    return NotchSchedule(
        harmonics=hs,
        gain=nt.gain,
        placement=nt.placement,
        schedule=nt.schedule,
        fraction=nt.fraction,
        on_speed=float(on),
        off_speed=float(off),
        breakpoints=bps,
        T_break=Tb,
        bands=tuple(bands),
        criticals=crit,
        sampled=bool(Ts),
    )


def _adaptive(exact, lo: float, hi: float):
    """Breakpoints in [lo, hi] where the linear interpolation of ``T`` stays within the
    first-order tolerance of the exact rotation (see the module docstring)."""
    pts = {lo: exact([lo])[0], hi: exact([hi])[0]}
    todo = [(lo, hi)]
    f = np.arange(1, _ADAPT_POINTS + 1) / (_ADAPT_POINTS + 1)
    while todo and len(pts) <= _MAX_BANDS:
        nxt = []
        for a, b in todo:
            W = a + f * (b - a)
            Te = exact(W)
            Tp = pts[a][None] + f[:, None, None, None] * (pts[b] - pts[a])[None]
            # first-order factors: eigenvalues of T_pwl T_exact^-1, per speed and harmonic
            mu = np.linalg.eigvals(Tp @ np.linalg.inv(Te))
            if np.all(np.abs(mu - 1.0) <= _ADAPT_TOL):
                continue
            m = 0.5 * (a + b)
            pts[m] = exact([m])[0]
            nxt += [(a, m), (m, b)]
        todo = nxt
    bps = np.array(sorted(pts))
    return bps, np.stack([pts[w] for w in bps])
