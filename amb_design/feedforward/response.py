"""Fast exact responses of many mismatch scenarios to a piecewise-linear rate maneuver.

For each scenario the true closed loop (``A_s``) is driven by the base motion and by each
compensator channel (built from the *believed* design, seen through the *true* gyro); the tilt
and current responses are affine in the channel gains::

    y_s(t; g) = r0_s(t) + sum_k g_k r_ks(t).

How it is made fast, and exact at the grid points:

1. *Structured scaling.* The true closed loop differs from the believed one by row/column
   scalings (1/Jd on the tilt-acceleration rows, Ki on the coil-current columns, 1/tau_w on the
   amplifier rows, Jp*Omega on the gyroscopic terms), so ``A_s = sum_f phi_f(s) M_f`` with six
   fixed matrices; checked against a rebuild with ``Design.with_params`` on construction.
2. *Reduction.* The smallest subspace containing the inputs and invariant under every ``M_f`` (for
   the symmetric seed rotor: the tilt subsystem, 10 of 20 states) carries the whole response.
3. *Modal closed form.* Per scenario and channel the cascade [closed loop <- compensator chain]
   is diagonalized (batched) and propagated in closed form over the maneuver's segments by the
   engine's :func:`~amb_design.model.propagate.propagate_segments` (on each segment the rate is
   linear and the acceleration constant), exact at the grid points.

The time grid is dense just after each breakpoint (where the modes ring) and coarse elsewhere:
``fine`` spacing for ``fine_window`` s, ``medium`` for ``medium_window`` s, then ``coarse``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._repr import short_repr
from ..design import CHANNELS, Design
from ..errors import InputError
from ..model import closed_loop_family
from ..model.engine import balancing_scale
from ..model.propagate import propagate_segments
from ..model.speedcheck import speed_checked
from . import structure
from .compensator import (
    BASIS,
    SensorModel,
    _chain,
    _check_affine,
    _check_basis,
    channel_vectors,
)
from .mismatch import MismatchSet

__all__ = ["ResponseSet", "TimeGrid", "scenario_responses"]

_AXES = ("x", "y")


@short_repr
@dataclass(frozen=True)
class TimeGrid:
    """Spacing of the evaluation grid after each breakpoint (s)."""

    fine: float = 5e-4
    fine_window: float = 0.03
    medium: float = 3e-3
    medium_window: float = 0.3
    coarse: float = 0.03
    tail: float = 2.0

    def pieces(self, L: float, dt: float = 0.0) -> list[tuple[float, float, int]]:
        """Uniform pieces (tau0, h, count) covering [0, L) of a segment of length L; with
        ``dt > 0`` (a sampled loop) steps and offsets are whole samples (each step rounded to
        the nearest, at least one sample)."""
        if dt:
            Ls = round(L / dt)
            out = []
            t0 = 0
            for h, w in (
                (self.fine, self.fine_window),
                (self.medium, self.medium_window),
                (self.coarse, math.inf),
            ):
                hs = max(1, round(h / dt))
                end = Ls if math.isinf(w) else min(Ls, round(w / dt))
                if end > t0:
                    cnt = -(-(end - t0) // hs)
                    out.append((t0, hs, cnt))
                    t0 += cnt * hs
                if t0 >= Ls:
                    break
            return [(a * dt, b * dt, c) for a, b, c in out]
        out = []
        t0 = 0.0
        for h, w in (
            (self.fine, self.fine_window),
            (self.medium, self.medium_window),
            (self.coarse, math.inf),
        ):
            end = min(L, w)
            if end > t0:
                cnt = math.ceil((end - t0) / h - 1e-9)
                out.append((t0, h, cnt))
                t0 = t0 + cnt * h
            if t0 >= L:
                break
        return out


@short_repr
@dataclass(frozen=True)
class ResponseSet:
    """Responses of a scenario set, affine in the channel gains.

    Attributes
    ----------
    t : (T,) ndarray
        Grid (s).
    outputs : tuple of str
        ``beta, alpha`` (rad) and, when asked, ``i_xu ... i_yd`` (A).
    basis : tuple of str
        Channel names; index 0 of ``Y``'s second axis is the uncompensated response.
    Y : (S, K+1, p, T) ndarray
        ``Y[:, 0]`` = r0, ``Y[:, k+1]`` = r_k.
    scenarios : MismatchSet
    cond_max : float
        Largest kappa_1 of the eigenvector matrices met (precision indicator; the engine refuses
        1e5 and above, see :mod:`amb_design.model.engine`).
    n_reduced : int
        States of the reduced closed loop (of the discrete loop, for a sampled design).
    speeds : (S,) ndarray
        The rotor speed each scenario's compensator believes (rad/s).
    """

    t: np.ndarray
    outputs: tuple[str, ...]
    basis: tuple[str, ...]
    Y: np.ndarray
    scenarios: MismatchSet
    cond_max: float
    n_reduced: int
    speeds: np.ndarray | None = None

    def response(self, gains) -> np.ndarray:
        """(S, p, T) responses at gains ``g``: length K, or (S, K) one row per scenario."""
        g = np.asarray(gains, float)
        if g.ndim == 2:
            return self.Y[:, 0] + np.einsum("sk,skpt->spt", g, self.Y[:, 1:])
        return self.Y[:, 0] + np.einsum("k,skpt->spt", g, self.Y[:, 1:])

    def index(self, name: str) -> int:
        return self.outputs.index(name)


# --------------------------------------------------------------------------------------------
class _Model:
    """Believed design + structured scaling + reduction, for one speed and maneuver axes."""

    def __init__(
        self,
        design: Design,
        speed: float,
        axes: Sequence[str],
        basis,
        sensors,
        inversion_bandwidth,
        lead_time,
        vary_delay,
        outputs,
    ):
        _check_affine(design)
        if design.notch.enable:
            raise InputError(
                "notch.enable",
                "the feedforward's mismatch responses scale the loop's parts by the believed "
                "parameters and do not model the speed-tracking notch; evaluate the feedforward "
                "on the design without it (notch.enable = false)",
            )
        self.design, self.speed, self.basis = design, float(speed), basis
        self.sensors = sensors
        fam = closed_loop_family(design)
        st = list(fam.states)
        R, _, P = structure.rows(st)
        A0_, A1_, B0_, B1_ = _affine_parts(fam, self.speed)
        comps = structure.split(A0_, A1_ * self.speed, st)
        M0, A1 = comps[0], sum(comps[5:])
        ins = list(fam.inputs)
        Bcols = {}
        for a in axes:
            cr, ca = ins.index(f"thetadot_{a}"), ins.index(f"thetaddot_{a}")
            Bcols[a] = (structure.clean(B1_[:, [cr]] * self.speed, R), B0_[:, ca].copy())
            if Bcols[a][0] is None or np.abs(B0_[:, cr]).max() > 1e-12 * np.abs(B1_).max():
                raise RuntimeError("rate input at zero speed: model structure changed")
        dam = [ins.index(f"d_amp_{c}") for c in CHANNELS]
        Bd = B0_[:, dam]
        Bd = structure.clean(Bd, P)
        if Bd is None:
            raise RuntimeError("d_amp enters outside the amplifier rows: model structure changed")
        outs = list(fam.outputs)
        C = fam.at(self.speed)[2][[outs.index(o) for o in outputs]]
        Bcols = {a: (b[0][:, 0], b[1]) for a, b in Bcols.items()}
        # channel vectors (believed), per axis: d_amp per unit basis signal
        self.V = {a: channel_vectors(design, speed, sensors, basis, a) for a in axes}
        # balance the nominal closed loop, then find the joint invariant subspace
        Anom = sum(comps[1:5], M0) + A1
        sc = balancing_scale(Anom)
        Si = 1.0 / sc
        cb = [Si[:, None] * M * sc[None, :] for M in comps]
        starts = []
        for a in axes:
            starts += [Si * Bcols[a][0], Si * Bcols[a][1]]
            starts += list((Si[:, None] * Bd @ self.V[a]).T)
        Q = structure.invariant_subspace(np.array(starts).T, cb)
        self.n_red = Q.shape[1]
        self.Ar = np.array([Q.T @ M @ Q for M in cb])  # (6, r, r)
        self.Br = {a: (Q.T @ (Si * Bcols[a][0]), Q.T @ (Si * Bcols[a][1])) for a in axes}
        self.Bdr = Q.T @ (Si[:, None] * Bd)  # (r, 4)
        self.Cr = (C * sc[None, :]) @ Q  # (p, r)
        self.JdJD = design.rotor.Jd / design.base.JD
        self.eq21 = design.base.model == "eq21"
        self.chain = _chain(
            design,
            sensors,
            basis,
            inversion_bandwidth=inversion_bandwidth,
            tau_believed=design.amplifier.time_constant,
            lead_time=lead_time,
            vary_delay=vary_delay,
        )
        self._check(design, fam)

    def factors(self, fJp, fJd, fKi, ftau, fW):
        return structure.factors(self.JdJD, self.eq21, fJp, fJd, fKi, ftau, fW)

    def reduced(self, fJp, fJd, fKi, ftau, fW):
        """(S, r, r) A, dict axis -> (S, r) rate and (r,) accel columns, (S, r, 4) Bd."""
        phi, prate = self.factors(fJp, fJd, fKi, ftau, fW)
        A = np.einsum("sf,fij->sij", phi, self.Ar)
        Bw = {a: (prate[:, None] * self.Br[a][0][None, :], self.Br[a][1]) for a in self.Br}
        Bd = self.Bdr[None, :, :] / ftau[:, None, None]
        return A, Bw, Bd

    def _check(self, design, fam):
        """The structured scaling against a rebuild of the perturbed design (eigenvalues)."""
        f = dict(Jp=1.07, Jd=0.93, Ki=1.11, amp_time_constant=1.21)
        fW = 1.03
        d2 = design.with_params(f)
        A2, *_ = closed_loop_family(d2).at(self.speed * fW)
        A, _, _ = self.reduced(*(np.array([v]) for v in (1.07, 0.93, 1.11, 1.21, fW)))
        ev_full = np.linalg.eigvals(A2)
        ev_red = np.linalg.eigvals(A[0])
        scale = np.abs(ev_full).max()
        for lam in ev_red:
            if np.abs(ev_full - lam).min() > 1e-7 * scale + 1e-9:
                raise RuntimeError(
                    "structured scaling of the closed loop does not match a rebuild with "
                    "Design.with_params: the model's structure changed"
                )


def _affine_parts(fam, speed: float):
    """``(A0, A1, B0, B1)`` of the continuous family's affine formula at ``speed`` (rad/s):
    the family's, or that of the gain schedule's band holding ``speed`` (a mismatched speed
    ``speed * fW`` is evaluated with that band's formula, extended linearly)."""
    if fam.A0 is not None:
        return fam.A0, fam.A1, fam.B0, fam.B1
    if fam.bands:
        return fam.bands[fam._band(speed)][2:6]
    raise InputError("family", "a sampled loop is not affine in speed")


def _segments(profile, axes, tail):
    """(t_m, L_m, rate_m (2,), accel_m (2,)) for each segment from the first motion."""
    t = np.asarray(profile.times, float)
    r = np.asarray(profile.rates, float)
    if np.any(r[0] != 0):
        raise InputError("profile", "the rate must start at zero (the rotor starts at rest)")
    segs = []
    for m in range(len(t) - 1):
        L = t[m + 1] - t[m]
        a = (r[m + 1] - r[m]) / L
        segs.append((t[m], L, r[m], a))
    segs.append((t[-1], float(tail), r[-1], np.zeros(2)))
    # skip the quiescent start
    k = 0
    while k < len(segs) and not np.any(segs[k][2]) and not np.any(segs[k][3]):
        k += 1
    return segs[k:]


@speed_checked()
def scenario_responses(
    design: Design,
    profile,
    scenarios: MismatchSet,
    *,
    speed=None,
    basis: Sequence[str] = ("rate", "accel"),
    sensors: SensorModel | None = None,
    inversion_bandwidth: float | None = None,
    lead_time: float = 1e-3,
    currents: bool = False,
    grid: TimeGrid | None = None,
    combined_gains=None,
    chunk: int = 128,
) -> ResponseSet:
    """Tilt (and current) responses of every scenario, per compensator channel.

    Parameters
    ----------
    design : Design
        The believed design (continuous or sampled controller; prescribed or eq21 base).
    profile : RateProfile
        Piecewise-linear base rates (``times``, ``rates`` (K, 2) rad/s), starting at rest.
    scenarios : MismatchSet
    speed : float or (S,) array, optional
        Nominal rotor speed (rad/s) the compensator believes, one for all scenarios or one per
        scenario (an operating envelope: the structured scaling carries any speed, and the
        rate channels' responses scale with it); the design's nominal speed by default.
    basis, sensors, inversion_bandwidth, lead_time
        As in :func:`~amb_design.feedforward.feedforward_compensator`.
    currents : bool
        Also return the control currents ``i_xu ... i_yd`` (A).
    grid : TimeGrid, optional
    combined_gains : (K,) or (S, K) array, optional
        If given, return only the response at these gains, the same for every scenario or one
        row per scenario (``Y`` has K+1 = 1 entry: the combined closed loop; one
        eigen-decomposition per scenario instead of K+1).
    chunk : int
        Scenarios per batch (memory).

    Returns
    -------
    ResponseSet
    """
    from .compensator import sensor_model

    basis = _check_basis(basis)
    S = len(scenarios)
    if speed is None:
        W = np.full(S, design.speed.nominal)
    else:
        W = np.asarray(speed, float)
        W = np.full(S, float(W)) if W.ndim == 0 else W
        if W.shape != (S,) or not (np.all(np.isfinite(W) & (W >= 0)) and np.any(W > 0)):
            raise InputError(
                "speed",
                f"expected a speed > 0 rad/s, or one >= 0 per scenario ({S}) not all 0; got "
                f"{np.array2string(W, threshold=4)}",
            )
    W0 = float(W.max()) if S else design.speed.nominal
    rho = W / W0  # the compensator's belief and the plant's speed, relative to the model's
    sensors = sensor_model(design) if sensors is None else sensors
    wb = (
        design.feedforward.inversion_bandwidth
        if inversion_bandwidth is None
        else float(inversion_bandwidth)
    )
    grid = TimeGrid() if grid is None else grid
    rates = np.asarray(profile.rates, float)
    axes = [a for j, a in enumerate(_AXES) if np.any(rates[:, j] != 0)]
    if not axes:
        raise InputError("profile", "the profile has no motion")
    outputs = ("beta", "alpha") + (tuple(f"i_{c}" for c in CHANNELS) if currents else ())
    K = len(basis)
    # the rate channels' signals scale with the believed speed: per-scenario channel factors
    R = np.ones((S, K))
    for k, b in enumerate(basis):
        if BASIS[b][0] == "rate":
            R[:, k] = rho
    G = None
    if combined_gains is not None:
        G = np.asarray(combined_gains, float)
        G = np.broadcast_to(G, (S, K)) if G.ndim == 1 else G
        if G.shape != (S, K):
            raise InputError(
                "combined_gains", f"expected {K} gains or ({S}, {K}); got {np.shape(G)}"
            )
        G = G * R
    fJp = scenarios.column("Jp", 1.0)
    fJd = scenarios.column("Jd", 1.0)
    fKi = scenarios.column("Ki", 1.0)
    ftau = scenarios.column("amp_time_constant", 1.0)
    fW = scenarios.column("speed", 1.0) * rho
    gsc = scenarios.column("gyro_scale", 1.0) * sensors.gyro_scale
    gdl = scenarios.column("gyro_delay", sensors.gyro_delay)
    vary_delay = "gyro_delay" in scenarios.names or sensors.gyro_delay > 0
    nch = 1 if G is not None else K + 1
    p = len(outputs)
    ax_idx = {a: j for j, a in enumerate(_AXES)}
    if design.controller.sampled:
        from .sampled import SampledModel, cascades, propagate_at, sample_segments

        model = SampledModel(design, W0, axes, basis, sensors, wb, lead_time, outputs)
        Ts = model.Ts
        t_first = _first_motion(profile)
        t_first = math.floor(t_first / Ts + 1e-9) * Ts
        segs = sample_segments(profile, t_first, Ts, grid.tail)
        idx, start = [], 0
        for L, _, _ in segs:
            for tau0, h, cnt in grid.pieces(L, Ts):
                idx.append(start + round(tau0 / Ts) + round(h / Ts) * np.arange(cnt))
            start += round(L / Ts)
        idx = np.concatenate([*idx, [start]]).astype(int)
        t_all = t_first + idx * Ts
        Y = np.zeros((S, nch, p, t_all.size))
        cmax = 1.0
        lat = model.latency
        # scenarios in order of their total delay (whole samples), so that a batch holds as
        # few delays as possible: each delay is one propagation
        shift_all = model.gyro(gdl, gsc)[4] + lat
        order = np.argsort(shift_all, kind="stable")
        batches = []
        for sh in np.unique(shift_all):
            members = order[shift_all[order] == sh]
            batches += [members[i : i + chunk] for i in range(0, members.size, chunk)]
        for sl in batches:
            gy = model.gyro(gdl[sl], gsc[sl])
            sh = int(gy[4][0]) + lat
            for a in axes:
                j = ax_idx[a]
                loop = model.closed(a, fJp[sl], fJd[sl], fKi[sl], ftau[sl], fW[sl])
                pieces = [(L, r[j], acc[j]) for L, r, acc in segs]
                systems = cascades(model, loop, gy, None if G is None else G[sl])
                y0 = None
                if G is not None:  # the base motion's response is not delayed
                    y0, cond = propagate_at(loop[0], loop[1], loop[3], pieces, idx, Ts)
                    cmax = max(cmax, cond)
                for c, (Ac, Bc, Cc) in enumerate(systems):
                    base = c == 0 and G is None  # the channels wait for latency and delay
                    y, cond = propagate_at(Ac, Bc, Cc, pieces, idx - (0 if base else sh), Ts)
                    cmax = max(cmax, cond)
                    Y[sl, c] += y if y0 is None else y + y0
        n_red = model.n_red
    else:
        model = _Model(design, W0, axes, basis, sensors, wb, lead_time, vary_delay, outputs)
        segs = _segments(profile, axes, grid.tail)
        tt, plan = [], []
        for t0, L, _, _ in segs:
            pcs = grid.pieces(L)
            plan.append(pcs)
            for tau0, h, cnt in pcs:
                tt.append(t0 + tau0 + h * np.arange(cnt))
        t_all = np.concatenate([*tt, np.array([segs[-1][0] + segs[-1][1]])])
        Y = np.zeros((S, nch, p, t_all.size))
        cmax = 1.0
        for s0 in range(0, S, chunk):
            sl = slice(s0, min(S, s0 + chunk))
            A, Bw, Bd = model.reduced(fJp[sl], fJd[sl], fKi[sl], ftau[sl], fW[sl])
            for a in axes:
                j = ax_idx[a]
                u_rate = np.array([sg[2][j] for sg in segs])
                u_acc = np.array([sg[3][j] for sg in segs])
                systems = _cascades(
                    model, a, A, Bw[a], Bd, gdl[sl], gsc[sl], None if G is None else G[sl]
                )
                pieces = [(sg[1], r, a) for sg, r, a in zip(segs, u_rate, u_acc, strict=True)]
                for c, (Ac, Bc, Cc) in enumerate(systems):
                    y, cond = propagate_segments(Ac, Bc, Cc, pieces, plan)
                    Y[sl, c] += y
                    cmax = max(cmax, cond)
        n_red = model.n_red
    if G is None:
        Y[:, 1:] *= R[:, :, None, None]
    return ResponseSet(t_all, outputs, basis, Y, scenarios, float(cmax), n_red, W)


def _first_motion(profile) -> float:
    """Time of the first breakpoint after which the rate moves (s)."""
    t = np.asarray(profile.times, float)
    r = np.asarray(profile.rates, float)
    for m in range(len(t) - 1):
        if np.any(r[m] != 0) or np.any(r[m + 1] != r[m]):
            return float(t[m])
    return float(t[-1])


def _cascades(model: _Model, axis, A, Bw, Bd, delays, scales, combined):
    """[(A, B (S,n,2), C)] per channel: index 0 uncompensated, k+1 channel k."""
    ns, r, _ = A.shape
    ch = model.chain
    if ch.has_delay:
        inv = 1.0 / np.maximum(delays, 1e-6)
        Af = ch.A0[None] + inv[:, None, None] * ch.A1[None]
        Bf = ch.B0[None, :, :2] + inv[:, None, None] * ch.B1[None, :, :2]
    else:
        Af = np.broadcast_to(ch.A0, (ns, *ch.A0.shape)).copy()
        Bf = np.broadcast_to(ch.B0[:, :2], (ns, ch.B0.shape[0], 2)).copy()
    Bf = Bf.copy()
    Bf[:, :, 0] *= scales[:, None]
    Df = np.broadcast_to(ch.D[:, :2], (ns, *ch.D[:, :2].shape)).copy()
    Df[:, :, 0] *= scales[:, None]
    nf = Af.shape[1]
    V = model.V[axis]  # (4, K)
    bdv = np.einsum("sri,ik->srk", Bd, V)  # (S, r, K)
    Bw0 = np.stack([Bw[0], np.broadcast_to(Bw[1], Bw[0].shape)], axis=2)  # (S, r, 2)
    Cr = model.Cr
    out = []

    def cascade(coup_C, coup_D, base_B):
        n = r + nf
        Ac = np.zeros((ns, n, n))
        Ac[:, :r, :r] = A
        Ac[:, :r, r:] = coup_C
        Ac[:, r:, r:] = Af
        Bc = np.zeros((ns, n, 2))
        Bc[:, :r] = base_B + coup_D
        Bc[:, r:] = Bf
        Cc = np.zeros((Cr.shape[0], n))
        Cc[:, :r] = Cr
        return Ac, Bc, Cc

    if combined is not None:
        bdg = bdv * np.asarray(combined, float)[:, None, :]
        cC = np.einsum("srk,kf->srf", bdg, ch.C)
        cD = np.einsum("srk,skj->srj", bdg, Df)
        out.append(cascade(cC, cD, Bw0))
        return out
    out.append((A, Bw0, Cr))
    for k in range(V.shape[1]):
        cC = bdv[:, :, k, None] * ch.C[k][None, None, :]
        cD = bdv[:, :, k, None] * Df[:, k, None, :]
        out.append(cascade(cC, cD, 0.0))
    return out
