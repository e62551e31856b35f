"""Scenario responses of a sampled design: the compensator inside the sampled loop.

The loop is the exact discrete equivalent of the family (:class:`amb_design.model.chain.
SampledLoop`): the held continuous part (plant, amplifier), scaled per mismatch scenario as in
:mod:`~amb_design.feedforward.structure`, discretized over ``Ts`` (one batched matrix
exponential, :func:`amb_design.model.discretize`) and closed through the discrete controller
and its computation delay (one batched closure, :meth:`SampledLoop.close`). The base motion
enters held over each period at the period's mean (the loop's input convention, as
:func:`amb_design.simulate` feeds a sampled design), the acceleration at its mean.

Per scenario and channel the cascade [loop <- software chain <- gyro] is a discrete system;
on each segment of the profile its inputs are linear in the sample index, so the engine's
:func:`~amb_design.model.propagate.propagate_segments` (``dt = Ts``) gives it in closed form at
the grid samples. The compensator's latency (the integrating gyro's period and the computation
delay, :func:`~amb_design.feedforward.compensator.latency_samples`) is a pure delay of whole
samples: its channels' responses are the undelayed ones ``latency`` samples later (the loop is
at rest before the first motion), so they are evaluated at the grid shifted back, and no
nilpotent shift register enters an eigen-decomposition.

Segments. A profile breakpoint on the sample grid starts a new segment; one inside a period
makes that period a one-sample segment of its exact mean rate and mean acceleration. So the
held inputs are exactly the period means of the piecewise-linear profile, whatever its
breakpoints.
"""

from __future__ import annotations

import math

import numpy as np

from ..design import CHANNELS, Design
from ..errors import InputError
from ..model import closed_loop_family
from ..model.engine import balancing_scale
from ..model.propagate import discretize, propagate_segments
from . import structure
from .compensator import (
    _check_affine,
    channel_vectors,
    latency_samples,
    sampled_gyro,
    software_chain,
)

__all__ = ["SampledModel", "sample_segments"]

#: Relative tolerance of the reduced loop's invariance. The structure decouples tilt from
#: translation exactly (symmetric bearings and sensors); the discretized loop carries rounding
#: of the matrix exponential and the eigen-decomposition, ~1e-8 of its norm in the balanced
#: coordinates, into the translation rows, which a tolerance of 1e-9 would keep as "excited".
_SUBSPACE_TOL = 1e-7


def sample_segments(profile, t_first: float, Ts: float, tail: float):
    """The held inputs of a sampled loop as segments of whole samples from ``t_first`` (a
    sample time before the first motion): ``[(length s, mean rate (2,), accel (2,))]``; on a
    segment the period means grow by ``accel*Ts`` per sample (see the module docstring)."""
    t = np.asarray(profile.times, float)
    r = np.asarray(profile.rates, float)
    k_end = math.ceil((t[-1] - t_first) / Ts - 1e-9)
    edges = (t - t_first) / Ts  # breakpoints in samples from t_first
    segs = []
    k = 0
    while k < k_end:
        tk = t_first + k * Ts
        # the period [k, k+1): does a breakpoint fall strictly inside it?
        inside = (edges > k + 1e-9) & (edges < k + 1 - 1e-9)
        if inside.any():
            ang = profile.angle(np.array([tk, tk + Ts]))
            rr = profile.rate(np.array([tk, tk + Ts]))
            segs.append((Ts, (ang[1] - ang[0]) / Ts, (rr[1] - rr[0]) / Ts))
            k += 1
            continue
        # a run of whole periods up to the next breakpoint (on or after k + 1)
        nxt = edges[edges >= k + 1 - 1e-9]
        stop = min(k_end, math.floor(nxt[0] + 1e-9)) if nxt.size else k_end
        stop = max(stop, k + 1)
        a = profile.accel(np.array([tk + 0.5 * Ts]))[0]
        r0 = profile.rate(np.array([tk + 0.5 * Ts]))[0]
        segs.append(((stop - k) * Ts, r0, a))
        k = stop
    segs.append((float(tail), r[-1], np.zeros(2)))
    return segs


class SampledModel:
    """Believed sampled design + structured scaling of its held part, at a reference speed."""

    def __init__(self, design: Design, speed, axes, basis, sensors, wb, lead_time, outputs):
        _check_affine(design)
        self.design, self.speed, self.basis, self.sensors = design, float(speed), basis, sensors
        fam = closed_loop_family(design)
        loop = fam.sampled_loop
        self.loop = loop
        self.Ts = loop.Ts
        st = list(loop.held_states)
        R, _, P = structure.rows(st)
        self.comps = structure.split(loop.A0, loop.A1 * self.speed, st)
        hi = list(loop.held_inputs)
        holds = [hi.index(f"hold_{c}") for c in CHANNELS]
        self.cols = {}
        for a in axes:
            cr, ca = hi.index(f"thetadot_{a}"), hi.index(f"thetaddot_{a}")
            rate = structure.clean(loop.B1[:, [cr]] * self.speed, R)
            if rate is None or np.any(loop.B0[:, cr]):
                raise RuntimeError("rate input at zero speed: model structure changed")
            self.cols[a] = (rate[:, 0], loop.B0[:, ca].copy())
        Bh = loop.B0[:, holds]
        self.Bh_P = np.zeros_like(Bh)
        self.Bh_P[P] = Bh[P]  # the amplifier rows scale with 1/tau_w
        self.Bh_rest = Bh - self.Bh_P
        outs = list(loop.outputs)
        oi = [outs.index(o) for o in outputs]
        self.C = loop.C[oi]
        ins = list(loop.inputs)
        self.held = {
            a: [f"thetadot_{a}", f"thetaddot_{a}", *(f"hold_{c}" for c in CHANNELS)] for a in axes
        }
        self.closed_inputs = {
            a: [f"thetadot_{a}", f"thetaddot_{a}", *(f"d_amp_{c}" for c in CHANNELS)] for a in axes
        }
        dcols = [ins.index(n) for a in axes for n in self.closed_inputs[a]]
        if np.any(loop.D[np.ix_(oi, dcols)]):  # pragma: no cover - the plant has no feedthrough
            raise RuntimeError("the outputs feed through from the inputs: model structure changed")
        self.V = {a: channel_vectors(design, speed, sensors, basis, a) for a in axes}
        self.JdJD = design.rotor.Jd / design.base.JD
        self.eq21 = design.base.model == "eq21"
        self.software = software_chain(
            design, sensors, basis, inversion_bandwidth=wb, lead_time=lead_time
        )
        self.latency = latency_samples(design)
        self._reduction = {}
        self._check(design)
        # the subspace the base motion and the channels excite, invariant for the nominal and
        # two perturbed loops (then checked again on every batch, see closed())
        one = np.ones(1)
        trial = [
            (1.0, 1.0, 1.0, 1.0, 1.0),
            (1.13, 0.87, 0.91, 1.29, 1.07),
            (0.9, 1.1, 1.12, 0.74, 0.95),
        ]
        for a in axes:
            mats, starts, sc = [], [], None
            for f in trial:
                Acl, Bw, BdV, _ = self.closed(a, *(v * one for v in f), reduce=False)
                if sc is None:
                    sc = balancing_scale(np.abs(Acl[0]))
                mats.append(Acl[0] * sc[None, :] / sc[:, None])
                starts.append(np.concatenate([Bw[0], BdV[0]], axis=1) / sc[:, None])
            Q = structure.invariant_subspace(np.hstack(starts), mats, _SUBSPACE_TOL)
            if Q.shape[1] < Acl.shape[1]:
                self._reduction[a] = (Q, sc)
        self.n_red = max((q.shape[1] for q, _ in self._reduction.values()), default=self.C.shape[1])

    # ---- per scenario --------------------------------------------------------------------
    def factors(self, fJp, fJd, fKi, ftau, fW):
        return structure.factors(self.JdJD, self.eq21, fJp, fJd, fKi, ftau, fW)

    def closed(self, axis, fJp, fJd, fKi, ftau, fW, reduce: bool = True):
        """Discrete closed loops per scenario: ``(A (S, r, r), Bw (S, r, 2), BdV (S, r, K),
        C (p, r))``, the base inputs (held rate, acceleration) and the channels' amplifier
        commands (d_amp along each channel's vector, counts), reduced to the subspace they
        excite when it checks invariant for every scenario (else full, ``r = N``)."""
        phi, prate = self.factors(fJp, fJd, fKi, ftau, fW)
        A = np.einsum("sf,fij->sij", phi, np.array(self.comps))
        rate, acc = self.cols[axis]
        S = A.shape[0]
        B = np.empty((S, A.shape[1], 6))
        B[:, :, 0] = prate[:, None] * rate[None, :]
        B[:, :, 1] = acc[None, :]
        B[:, :, 2:] = self.Bh_rest[None] + self.Bh_P[None] / ftau[:, None, None]
        Phi, Gam, _ = discretize(A, B, self.Ts, "zoh", algorithm="modal")
        Acl, Bcl = self.loop.close(Phi, Gam, self.held[axis], self.closed_inputs[axis])
        Bw, BdV = Bcl[:, :, :2], Bcl[:, :, 2:] @ self.V[axis]
        red = self._reduction.get(axis) if reduce else None
        if red is None:
            return Acl, Bw, BdV, self.C
        Q, sc = red
        Si = 1.0 / sc
        Ab = Acl * sc[None, None, :] / sc[None, :, None]
        AQ = Ab @ Q
        Ar = Q.T @ AQ
        Bb = np.concatenate([Bw, BdV], axis=2) * Si[None, :, None]
        Br = Q.T @ Bb
        # invariance and input residuals, relative (the subspace must hold for every scenario)
        ra = np.abs(AQ - Q @ Ar).max() / np.abs(Ab).max()
        rb = np.abs(Bb - Q @ Br).max() / max(np.abs(Bb).max(), 1e-300)
        if ra > _SUBSPACE_TOL or rb > _SUBSPACE_TOL:
            return Acl, Bw, BdV, self.C
        return Ar, Br[:, :, :2], Br[:, :, 2:], (self.C * sc[None, :]) @ Q

    def gyro(self, delays, scales):
        """The gyro per scenario (:func:`~amb_design.feedforward.compensator.sampled_gyro`)
        with the true scale: ``(A (g, g), B (S, g, 2), C (1, g), D (S, 1, 2), shift (S,))``."""
        A, B, C, D, shift = sampled_gyro(self.sensors, self.Ts, np.asarray(delays, float))
        sc = np.asarray(scales, float)[:, None, None]
        return A, B * sc, C, D * sc, shift

    def _check(self, design: Design):
        """The batched construction against a rebuild of the perturbed design's family."""
        f = dict(Jp=1.07, Jd=0.93, Ki=1.11, amp_time_constant=1.21)
        fW = 1.03
        A2, *_ = closed_loop_family(design.with_params(f)).at(self.speed * fW)
        axis = next(iter(self.cols))
        A, *_ = self.closed(
            axis, *(np.array([v]) for v in (1.07, 0.93, 1.11, 1.21, fW)), reduce=False
        )
        ev_full = np.linalg.eigvals(A2)
        ev = np.linalg.eigvals(A[0])
        if np.abs(np.sort_complex(ev_full) - np.sort_complex(ev)).max() > 1e-8:
            # the sorted comparison can pair differently on ties: match each eigenvalue
            for lam in ev:
                if np.abs(ev_full - lam).min() > 1e-8:
                    raise RuntimeError(
                        "structured scaling of the sampled loop does not match a rebuild with "
                        "Design.with_params: the model's structure changed"
                    )


def cascades(model: SampledModel, loop, gyro, combined):
    """[(A, B (S, n, 2), C)] per channel: index 0 the uncompensated loop, k+1 channel k (or
    one combined system at per-scenario gains ``combined`` (S, K)); ``loop`` is
    :meth:`SampledModel.closed`'s. The channels' responses are to be delayed by
    ``model.latency`` plus the gyro's whole samples of delay."""
    Acl, Bw, bdv, Cl = loop
    Ag, Bg, Cg, Dg, _ = gyro
    As, Bs, Cs, Ds = model.software
    S, N, _ = Acl.shape
    ng, ns = Ag.shape[0], As.shape[0]
    ideal = model.sensors.accel_source == "ideal"
    out = [(Acl, Bw, Cl)]
    n = N + ng + ns
    # the shared lower part: gyro, then the software reading it
    low_A = np.zeros((S, ng + ns, ng + ns))
    low_A[:, :ng, :ng] = Ag
    low_A[:, ng:, :ng] = Bs[:, [0]] @ Cg
    low_A[:, ng:, ng:] = As
    low_B = np.zeros((S, ng + ns, 2))
    low_B[:, :ng] = Bg
    low_B[:, ng:] = Bs[None, :, [0]] @ Dg
    if ideal:
        low_B[:, ng:, 1] += Bs[None, :, 1]
    # basis signals s = Cm x_low + Dm [rbar, a]
    K = Ds.shape[0]
    Cm = np.zeros((K, ng + ns))
    Cm[:, :ng] = Ds[:, [0]] @ Cg
    Cm[:, ng:] = Cs
    Dm = Ds[None, :, [0]] @ Dg  # (S, K, 2)
    if ideal:
        Dm[:, :, 1] += Ds[None, :, 1]

    def cascade(w):  # w (S, K) gains
        bg = bdv * w[:, None, :]
        Ac = np.zeros((S, n, n))
        Ac[:, :N, :N] = Acl
        Ac[:, :N, N:] = bg @ Cm
        Ac[:, N:, N:] = low_A
        Bc = np.zeros((S, n, 2))
        Bc[:, :N] = bg @ Dm
        Bc[:, N:] = low_B
        Cc = np.zeros((Cl.shape[0], n))
        Cc[:, :N] = Cl
        return Ac, Bc, Cc

    if combined is not None:
        return [cascade(combined)]
    for k in range(K):
        w = np.zeros((S, K))
        w[:, k] = 1.0
        out.append(cascade(w))
    return out


def propagate_at(A, B, C, segs, idx, Ts):
    """Outputs (S, p, len(idx)) of the discrete cascade at sample indices ``idx`` (from the
    segments' start; negative indices are before the first motion: zero)."""
    starts = np.concatenate([[0], np.cumsum([round(L / Ts) for L, _, _ in segs])])
    end = int(starts[-1])
    idx = np.asarray(idx, int)
    Y = np.zeros((A.shape[0], C.shape[-2], idx.size))
    inside = (idx >= 0) & (idx < end)
    want = idx[inside]
    order = np.argsort(want, kind="stable")
    w = want[order]
    pieces = []
    for m in range(len(segs)):
        sel = w[(w >= starts[m]) & (w < starts[m + 1])] - starts[m]
        pcs = []
        j = 0
        while j < sel.size:
            if j + 1 < sel.size:
                h = sel[j + 1] - sel[j]
                k = j + 1
                while k + 1 < sel.size and sel[k + 1] - sel[k] == h:
                    k += 1
                pcs.append((sel[j] * Ts, h * Ts, k - j + 1))
                j = k + 1
            else:
                pcs.append((sel[j] * Ts, Ts, 1))
                j += 1
        pieces.append(pcs)
    segs_d = [(round(L / Ts) * Ts, r, a) for L, r, a in segs]
    Yp, cond = propagate_segments(A, B, C, segs_d, pieces, dt=Ts)
    pos = np.flatnonzero(inside)[order]
    Y[:, :, pos] = Yp[:, :, :-1]
    Y[:, :, idx == end] = Yp[:, :, -1:]
    if np.any(idx > end):  # pragma: no cover - the grid ends with the last segment
        raise InputError("grid", "evaluation beyond the last segment")
    return Y, cond
