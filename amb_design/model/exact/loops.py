"""Exact numbers of many SISO loops at once: the per-speed peaks and margins the analysis reads.

The same mathematics as :func:`~amb_design.model.exact.hinf_norm`,
:func:`~amb_design.model.exact.phase_margins` and :func:`~amb_design.model.exact.gain_margins`,
batched over a stack of Q single-input single-output systems (every channel of every speed of a
closed-loop family) so that one LAPACK call serves them all; those one-system routines are the
reference the tests compare these with. Each system is a sensitivity ``S_q = (A_q, b_q, c_q,
d_q)`` (continuous, or sampled with period ``dt``), given with an exact evaluator of ``S_q`` at
any frequency (the engine's modal or Schur factorization).

Peaks (:meth:`SisoStack.peaks`)
    ``max_w |S_q(jw) + delta|`` over all frequencies by the two-step Hamiltonian method
    (Boyd-Balakrishnan; Bruinsma-Steinbuch): ``gamma`` is a singular value of ``G(jw)`` exactly
    when ``jw`` is an eigenvalue of the Hamiltonian ``H(gamma)``, so between consecutive
    imaginary eigenvalues ``|G| - gamma`` has one sign, decided by one evaluation at an interior
    point. Started from the largest value on a grid (and at 0 and infinity), ``gamma = (1 + 2
    rtol) lb`` is raised to the largest interior value until none exceeds it: then ``lb <=
    ||G||_inf <= gamma`` is proved. Sampled systems go through the bilinear map (exact on the
    unit circle).
Gain crossovers (:meth:`SisoStack.gain_crossovers`)
    ``|L(jw)| = 1`` for the loop ``L = 1/S - 1``: the imaginary eigenvalues of the Hamiltonian of
    L at gamma = 1 (L may be unstable), each verified on the exact ``L`` and polished on
    ``log|L|``.
Phase crossovers (:meth:`SisoStack.phase_crossovers`)
    ``Im L(jw) = 0``: the imaginary zeros of ``F(s) = L(s) - L(-s)`` (a pencil of size
    ``2n + 1``), verified and polished on ``Im L / |L|``.
Gain margins (:meth:`SisoStack.gain_margins`)
    With the loop gain scaled by k the closed loop has a pole at ``jw`` exactly when
    ``1 + k L(jw) = 0``: the candidates are ``k = -1/L`` at the phase crossovers with ``L < 0``
    (and at w = 0, at Nyquist for a sampled loop); the unstable count of the closed loop at one
    interior gain of each interval between candidates decides where the count changes. The
    margins are the ends of the stable interval that contains k = 1.

Where a count cannot be decided or an iteration does not settle, the system is handed to the
one-system routine (same answer, slower); nothing is guessed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...errors import SolverFailure
from ..blas import blas1
from .hinf import _IMAG_TOL, _ham_eigs, hinf_norm
from .margins import _K_MAX, _K_MIN, gain_margins
from .pencils import _EPS, _MERGE_TOL

__all__ = ["SisoStack"]

#: A crossover candidate is kept when the exact |L| is within this of 1 (relative), after
#: polishing: the Hamiltonian eigenvalues are accurate to ~1e-10 relative, a spurious one
#: (a pole of L on the axis, e.g. the integrator at 0) is far off.
_VERIFY_TOL = 1e-6
#: Most two-step iterations before a system is handed to :func:`hinf_norm`.
_MAX_ITER = 40


def _imag_freqs_rows(lam: np.ndarray) -> list[np.ndarray]:
    """Per row of eigenvalues (Q, N): the sorted, merged non-negative frequencies of the
    (near-)imaginary ones (the rule of :func:`~amb_design.model.exact.hinf._imag_freqs`)."""
    out = []
    fin = np.isfinite(lam)
    for q in range(lam.shape[0]):
        lq = lam[q][fin[q]]
        if lq.size == 0:
            out.append(np.zeros(0))
            continue
        floor = 1e-8 * max(float(np.max(np.abs(lq))), 1e-300)
        sel = np.abs(lq.real) <= _IMAG_TOL * np.maximum(np.abs(lq), floor)
        w = np.sort(np.abs(lq[sel].imag))
        if w.size:
            w = w[np.r_[True, np.diff(w) > 1e-13 * np.maximum(w[1:], floor)]]
        out.append(w)
    return out


def _pow2(x: np.ndarray) -> np.ndarray:
    return 2.0 ** np.round(np.log2(x))


@dataclass(frozen=True, eq=False)
class SisoStack:
    """Q SISO systems ``(A_q, b_q, c_q, d_q)`` with an exact evaluator (see the module).

    Attributes
    ----------
    A : ndarray (Q, n, n)
        State matrices (balanced coordinates are best).
    b, c : ndarray (Q, n)
        Input and output vectors.
    d : ndarray (Q,)
        Feedthroughs.
    dt : float
        0 for continuous; the sampling period (s) otherwise.
    evaluate : callable
        ``evaluate(rows, w)``: ``S_q(jw)`` (or ``S_q(exp(jw dt))``) for the systems ``rows``
        (R,) at physical frequencies ``w`` (R, Z) rad/s, complex (R, Z).
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    dt: float
    evaluate: Callable
    #: A free base's loops: closed-loop eigenvalues at zero (``|s| <= rigid * max|s|``, the
    #: base's rigid-body modes, at zero for every loop gain) are set aside in the gain counts
    #: (``amb_design.analysis.rigid.RIGID_TOL``); 0: none.
    rigid: float = 0.0

    # ---- continuous equivalents ------------------------------------------------------------
    def _ceq(self, A, b, c, d):
        """Continuous-equivalent realizations (bilinear map for a sampled stack)."""
        if not self.dt:
            return A, b, c, d
        a = 2.0 / self.dt
        n = A.shape[-1]
        eye = np.eye(n)
        F = A + eye
        X = np.linalg.solve(F, np.concatenate([A - eye, b[:, :, None]], axis=2))
        Ac = a * X[:, :, :n]
        Fb = X[:, :, n]
        Cc = np.sqrt(2 * a) * np.linalg.solve(np.swapaxes(F, 1, 2), c[:, :, None])[:, :, 0]
        return Ac, np.sqrt(2 * a) * Fb, Cc, d - np.einsum("qn,qn->q", c, Fb)

    def _to_phys(self, wc):
        wc = np.asarray(wc, float)
        return (2.0 / self.dt) * np.arctan(wc * self.dt / 2.0) if self.dt else wc

    def _nyquist(self) -> float:
        return float(np.pi / self.dt) if self.dt else np.inf

    # ---- Hamiltonian ---------------------------------------------------------------------------
    @staticmethod
    def _ham_freqs(A, b, c, d, gamma) -> list[np.ndarray]:
        """Non-negative frequencies of the imaginary eigenvalues of the Hamiltonians of
        ``(A, b, c, d)`` (continuous) at ``gamma`` (Q,)."""
        Q, n = b.shape
        r = gamma**2 - d**2
        ok = r > 1e-6 * gamma**2
        out: list = [None] * Q
        qi = np.flatnonzero(ok)
        if qi.size:
            nb = np.linalg.norm(b[qi], axis=1)
            nc = np.linalg.norm(c[qi], axis=1)
            f = np.where(
                (nb > 0) & (nc > 0),
                _pow2(np.sqrt(np.maximum(nc, 1e-300) / np.maximum(nb, 1e-300))),
                1.0,
            )
            bb, cc = b[qi] * f[:, None], c[qi] / f[:, None]
            rr, dd = r[qi], d[qi]
            H = np.empty((qi.size, 2 * n, 2 * n))
            H11 = A[qi] + (dd / rr)[:, None, None] * bb[:, :, None] * cc[:, None, :]
            H[:, :n, :n] = H11
            H[:, :n, n:] = bb[:, :, None] * bb[:, None, :] / rr[:, None, None]
            H[:, n:, :n] = -(gamma[qi] ** 2 / rr)[:, None, None] * cc[:, :, None] * cc[:, None, :]
            H[:, n:, n:] = -np.swapaxes(H11, 1, 2)
            for q, w in zip(qi, _imag_freqs_rows(np.linalg.eigvals(H)), strict=True):
                out[q] = w
        for q in np.flatnonzero(~ok):  # gamma close to |d|: the pencil form, no inverse of r
            lam = _ham_eigs(A[q], b[q][:, None], c[q][None, :], np.array([[d[q]]]), gamma[q])
            out[q] = _imag_freqs_rows(lam[None])[0]
        return out

    # ---- peaks -------------------------------------------------------------------------------
    def _golden(self, delta, w, v, lo, hi, iters: int = 30):
        """Golden-section ascent of ``|S_q + delta_q|`` on ``log w`` inside ``[lo, hi]`` (one
        bracket per system, vectorized); returns the better of the start and the end point."""
        rows = np.arange(w.size)
        g = 0.5 * (np.sqrt(5.0) - 1.0)
        a, b = np.log(lo), np.log(hi)

        def f(x):
            return np.abs(self.evaluate(rows, np.exp(x)[:, None])[:, 0] + delta)

        c = b - g * (b - a)
        e = a + g * (b - a)
        fc, fe = f(c), f(e)
        for _ in range(iters):
            left = fc >= fe
            b = np.where(left, e, b)
            a = np.where(left, a, c)
            c2 = np.where(left, b - g * (b - a), e)
            e2 = np.where(left, c, a + g * (b - a))
            fnew = f(np.where(left, c2, e2))
            fc, fe = np.where(left, fnew, fe), np.where(left, fc, fnew)
            c, e = c2, e2
        x = np.where(fc >= fe, c, e)
        fx = np.maximum(fc, fe)
        better = np.isfinite(fx) & (fx > v)
        return np.where(better, fx, v), np.where(better, np.exp(x), w)

    def peaks(self, delta, w0, v0, rtol: float = 1e-9):
        """``max_w |S_q + delta_q|`` over all frequencies (see the module).

        Parameters
        ----------
        delta : float or ndarray (Q,)
            Constant added to each S (0: the ISO peak; (skew - 1)/2: the disk margin).
        w0, v0 : ndarray (Q,)
            A frequency (rad/s) and the value ``|S + delta|`` there (a grid maximum): the start.
        rtol : float
            The norm lies in ``[peak, upper]``, ``upper = peak (1 + 2 rtol)``.

        Returns
        -------
        (peak (Q,), omega (Q,), upper (Q,))
            ``peak`` is attained at ``omega`` (rad/s; inf or the Nyquist frequency for a peak
            approached at the top); ``upper`` is proved.
        """
        Q = self.d.size
        delta = np.broadcast_to(np.asarray(delta, float), (Q,))
        A, b, c, d = self._ceq(self.A, self.b, self.c, self.d + delta)
        lb = np.asarray(v0, float).copy()
        wl = np.asarray(w0, float).copy()
        rows = np.arange(Q)
        # the ends: 0 and infinity (Nyquist for a sampled system)
        at0 = np.abs(self.evaluate(rows, np.zeros((Q, 1)))[:, 0] + delta)
        top = np.abs(d)
        for val, w in ((at0, 0.0), (top, self._nyquist())):
            better = np.isfinite(val) & (val > lb)
            lb[better], wl[better] = val[better], w
        # polish the start on the exact response (the Hamiltonian then usually confirms it
        # at once): a bracket of +-0.1 % around it, wider than the grid refinement's last zoom
        fin = (wl > 0) & np.isfinite(wl)
        if self.dt:
            fin &= wl < np.pi / self.dt
        if np.any(fin):
            q = np.flatnonzero(fin)
            hi = wl[q] * 1.001
            if self.dt:
                hi = np.minimum(hi, np.pi / self.dt)
            sub = SisoStack(
                self.A[q],
                self.b[q],
                self.c[q],
                self.d[q],
                self.dt,
                lambda r, w: self.evaluate(q[r], w),
                self.rigid,
            )
            lb[q], wl[q] = sub._golden(delta[q], wl[q], lb[q], wl[q] / 1.001, hi)
        upper = np.full(Q, np.nan)
        act = np.flatnonzero(lb > 0)
        upper[lb <= 0] = 0.0
        for _ in range(_MAX_ITER):
            if not act.size:
                break
            gam = (1.0 + 2.0 * rtol) * lb[act]
            freqs = self._ham_freqs(A[act], b[act], c[act], d[act], gam)
            mids, owner = [], []
            for i, ws in enumerate(freqs):
                if ws.size >= 2:
                    lo, hi = ws[:-1], ws[1:]
                    mids.append(np.where(lo > 0, np.sqrt(lo * hi), 0.5 * (lo + hi)))
                    owner.append(np.full(lo.size, i))
            done = np.ones(act.size, bool)
            if mids:
                m = np.concatenate(mids)
                o = np.concatenate(owner)
                wp = self._to_phys(m)
                vals = np.abs(self.evaluate(act[o], wp[:, None])[:, 0] + delta[act[o]])
                best = np.full(act.size, -np.inf)
                bw = np.zeros(act.size)
                np.maximum.at(best, o, vals)
                for i in np.unique(o):
                    j = np.flatnonzero((o == i) & (vals == best[i]))[0]
                    bw[i] = wp[j]
                up = best > gam
                q = act[up]
                lb[q], wl[q] = best[up], bw[up]
                if q.size:  # polish the new start between its two crossings
                    brk = np.array(
                        [
                            _bracket(freqs[i], self._to_phys, wp_)
                            for i, wp_ in zip(np.flatnonzero(up), bw[up], strict=True)
                        ]
                    )
                    sub = SisoStack(
                        self.A[q],
                        self.b[q],
                        self.c[q],
                        self.d[q],
                        self.dt,
                        lambda r, w, q=q: self.evaluate(q[r], w),
                        self.rigid,
                    )
                    top = np.pi / self.dt if self.dt else np.inf
                    lb[q], wl[q] = sub._golden(
                        delta[q], wl[q], lb[q], brk[:, 0], np.minimum(brk[:, 1], top)
                    )
                done = ~up
            upper[act[done]] = gam[done]
            act = act[~done]
        for q in act:  # did not settle: the one-system routine decides
            r = hinf_norm(
                self.A[q],
                self.b[q][:, None],
                self.c[q][None, :],
                np.array([[self.d[q] + delta[q]]]),
                self.dt,
                rtol=rtol,
            )
            lb[q], wl[q], upper[q] = r.norm, r.frequency, r.upper
        return lb, wl, upper

    # ---- the loop L = 1/S - 1 -----------------------------------------------------------------
    def loop(self):
        """Realizations of ``L_q = 1/S_q - 1`` (physical time): (A, b, c, d)."""
        di = 1.0 / self.d
        A = self.A - (di[:, None, None] * self.b[:, :, None]) * self.c[:, None, :]
        return A, self.b * di[:, None], -self.c * di[:, None], di - 1.0

    def L(self, rows, w):
        """Exact ``L = 1/S - 1`` of systems ``rows`` at physical frequencies ``w`` (R, Z)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / self.evaluate(rows, w) - 1.0

    def _polish(self, rows, w, g):
        """Refine roots ``w`` (one per row) of the real function ``g(rows, w)`` inside a
        bracket of +-1e-7 relative (Illinois); roots without a sign change stay."""
        from ..search import illinois

        if not rows.size:
            return w
        a = w * (1 - 1e-7)
        b = w * (1 + 1e-7)
        if self.dt:
            b = np.minimum(b, np.pi / self.dt)
        ga, gb = g(rows, a), g(rows, b)
        ok = np.isfinite(ga) & np.isfinite(gb) & (np.signbit(ga) != np.signbit(gb)) & (w > 0)
        out = w.copy()
        if np.any(ok):
            sel = np.flatnonzero(ok)
            out[sel] = illinois(
                lambda x: g(rows[sel], x), a[sel], b[sel], ga[sel], gb[sel], xtol=1e-15
            )
        return out

    def gain_crossovers(self) -> list[np.ndarray]:
        """Per system, every w > 0 (rad/s, sorted) with ``|L(jw)| = 1``."""
        Q = self.d.size
        A, b, c, d = self._ceq(*self.loop())
        freqs = self._ham_freqs(A, b, c, d, np.ones(Q))
        rows = np.concatenate(
            [np.full(f.size, q) for q, f in enumerate(freqs)] + [np.zeros(0, int)]
        )
        w = self._to_phys(np.concatenate([*freqs, np.zeros(0)]))
        keep = w > 0
        rows, w = rows[keep].astype(int), w[keep]
        if self.dt:
            keep = w < np.pi / self.dt
            rows, w = rows[keep], w[keep]

        def g(r, x):
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.log(np.abs(self.L(r, np.asarray(x, float)[:, None])[:, 0]))

        w = self._polish(rows, w, g)
        ok = np.abs(g(rows, w)) <= _VERIFY_TOL if rows.size else np.zeros(0, bool)
        return _split(rows[ok], w[ok], Q)

    def phase_crossovers(self) -> list[np.ndarray]:
        """Per system, every w > 0 (rad/s, sorted; below Nyquist if sampled) with
        ``Im L(jw) = 0``: the imaginary zeros of ``L(s) - L(-s)`` (continuous equivalent)."""
        import scipy.linalg as sla

        Q = self.d.size
        A, b, c, _ = self._ceq(*self.loop())
        n = A.shape[-1]
        N = 2 * n + 1
        E = np.zeros((N, N))
        E[: 2 * n, : 2 * n] = np.eye(2 * n)
        rows, ws = [], []
        for q in range(Q):
            nb, nc = np.linalg.norm(b[q]), np.linalg.norm(c[q])
            f = float(_pow2(np.sqrt(nc / nb))) if nb > 0 and nc > 0 else 1.0
            M = np.zeros((N, N))
            M[:n, :n] = A[q]
            M[n : 2 * n, n : 2 * n] = -A[q]
            M[:n, -1] = M[n : 2 * n, -1] = b[q] * f
            M[-1, :n] = M[-1, n : 2 * n] = c[q] / f
            al, be = sla.eig(M, E, right=False, homogeneous_eigvals=True)
            fin = np.abs(be) > 1e-10 * np.abs(al)
            lam = np.full(al.shape, np.inf, complex)
            lam[fin] = al[fin] / be[fin]
            w = _imag_freqs_rows(lam[None])[0]
            rows.append(np.full(w.size, q))
            ws.append(w)
        rows = np.concatenate(rows).astype(int)
        w = self._to_phys(np.concatenate(ws))
        keep = w > 0
        if self.dt:
            keep &= w < np.pi / self.dt
        rows, w = rows[keep], w[keep]

        def g(r, x):
            Lx = self.L(r, np.asarray(x, float)[:, None])[:, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                return Lx.imag / np.abs(Lx)

        w = self._polish(rows, w, g)
        ok = np.abs(g(rows, w)) <= _VERIFY_TOL if rows.size else np.zeros(0, bool)
        return _split(rows[ok], w[ok], Q)

    # ---- margins ------------------------------------------------------------------------------
    def phase_margins(self, crossings: list[np.ndarray] | None = None):
        """Phase and delay margins at the gain crossovers.

        Returns
        -------
        (pm_deg, w_pm, tau_s, w_tau) each (Q,)
            Smallest-magnitude phase margin (signed, deg; inf without crossover) and its
            crossover (rad/s; nan), smallest delay margin (s; inf) and its crossover.
        """
        Q = self.d.size
        wc = self.gain_crossovers() if crossings is None else crossings
        pm = np.full(Q, np.inf)
        wpm = np.full(Q, np.nan)
        tau = np.full(Q, np.inf)
        wtau = np.full(Q, np.nan)
        for q in range(Q):
            w = wc[q]
            if not w.size:
                continue
            ang = np.angle(self.L(np.full(w.size, q), w[:, None])[:, 0])
            p = np.degrees((ang + 2 * np.pi) % (2 * np.pi) - np.pi)
            p = np.where(p <= -180.0, p + 360.0, p)
            t = ((ang + np.pi) % (2 * np.pi)) / w
            k = int(np.argmin(np.abs(p)))
            j = int(np.argmin(t))
            pm[q], wpm[q], tau[q], wtau[q] = p[k], w[k], t[j], w[j]
        return pm, wpm, tau, wtau

    @blas1
    def gain_margins(self):
        """Gain margins on both sides (see the module).

        Returns
        -------
        (k_down, k_up, w_down, w_up) each (Q,)
            Loop-gain factors below / above 1 where the closed loop turns unstable (0 / inf
            when none within 1e-8 .. 1e8), and the frequency of the pole on the boundary there
            (rad/s; 0 for a real pole, the Nyquist frequency for z = -1, nan for none).
        """
        Q = self.d.size
        AL, bL, cL, dL = self.loop()
        pcs = self.phase_crossovers()
        cand_k: list[list[float]] = [[] for _ in range(Q)]
        cand_w: list[list[float]] = [[] for _ in range(Q)]
        rows = np.arange(Q)
        extra_w = [np.zeros(Q)]
        if self.dt:
            extra_w.append(np.full(Q, np.pi / self.dt))
        for wq in extra_w:
            Lx = self.L(rows, wq[:, None])[:, 0]
            real = np.isfinite(Lx) & (np.abs(Lx.imag) <= 1e-9 * np.abs(Lx))
            for q in np.flatnonzero(real & (Lx.real < 0)):
                cand_k[q].append(-1.0 / Lx.real[q])
                cand_w[q].append(wq[q])
        for q in range(Q):
            w = pcs[q]
            if w.size:
                Lx = self.L(np.full(w.size, q), w[:, None])[:, 0]
                neg = Lx.real < 0
                cand_k[q] += list(-1.0 / Lx.real[neg])
                cand_w[q] += list(w[neg])
            if not self.dt and dL[q] < 0:  # a pole through infinity, where 1 + k d = 0
                cand_k[q].append(-1.0 / dL[q])
                cand_w[q].append(np.inf)
        # intervals between the candidates, one interior gain each
        edges, wedges, pts, owner, slot = [], [], [], [], []
        for q in range(Q):
            k = np.asarray(cand_k[q], float)
            wk = np.asarray(cand_w[q], float)
            sel = np.isfinite(k) & (k > _K_MIN) & (k < _K_MAX)
            k, wk = k[sel], wk[sel]
            o = np.argsort(k)
            k, wk = k[o], wk[o]
            if k.size:
                keep = np.r_[True, np.diff(k) > _MERGE_TOL * k[1:]]
                k, wk = k[keep], wk[keep]
            e = np.r_[0.0, k, np.inf]
            edges.append(e)
            wedges.append(np.r_[np.nan, wk, np.nan])
            for i in range(e.size - 1):
                a, bb = e[i], e[i + 1]
                if a == 0.0 and np.isinf(bb):
                    p = 1.0
                elif a == 0.0:
                    p = 0.5 * bb
                elif np.isinf(bb):
                    p = 2.0 * a
                else:
                    p = np.sqrt(a * bb)
                pts.append(p)
                owner.append(q)
                slot.append(i)
        pts = np.asarray(pts)
        owner = np.asarray(owner, int)
        kap = pts / (1.0 + pts * dL[owner])
        Acl = AL[owner] - (kap[:, None, None] * bL[owner][:, :, None]) * cL[owner][:, None, :]
        lam = np.linalg.eigvals(Acl)
        x = np.abs(lam) - 1.0 if self.dt else lam.real
        if self.rigid:  # rigid-body modes: never counted, never in doubt
            mag = np.abs(lam)
            x = np.where(mag <= self.rigid * mag.max(axis=1, keepdims=True), -np.inf, x)
        noise = Acl.shape[-1] * _EPS * np.linalg.norm(Acl, axis=(1, 2))
        count = np.sum(x > 0, axis=1)
        clear = np.min(np.abs(x), axis=1) > 100 * noise
        k_down = np.zeros(Q)
        k_up = np.full(Q, np.inf)
        w_down = np.full(Q, np.nan)
        w_up = np.full(Q, np.nan)
        fallback = []
        start = 0
        for q in range(Q):
            e, we = edges[q], wedges[q]
            m = e.size - 1
            cq, okq = count[start : start + m], clear[start : start + m]
            start += m
            i1 = int(np.searchsorted(e, 1.0, side="right") - 1)
            near1 = np.any(np.abs(e[1:-1] - 1.0) <= _MERGE_TOL)
            if not np.all(okq) or cq[i1] != 0 or near1:
                fallback.append(q)
                continue
            lo = hi = i1
            while lo > 0 and cq[lo - 1] == 0:
                lo -= 1
            while hi < m - 1 and cq[hi + 1] == 0:
                hi += 1
            k_down[q], w_down[q] = e[lo], we[lo]
            k_up[q], w_up[q] = e[hi + 1], we[hi + 1]
        for q in fallback:
            g = gain_margins(AL[q], bL[q][:, None], cL[q][None, :], np.array([[dL[q]]]), self.dt)
            if not g.stable and self.rigid:  # the SISO route counts the rigid-body modes
                k_down[q], k_up[q] = np.nan, np.nan  # not decided here: said so, not guessed
                continue
            if not g.stable:
                raise SolverFailure(
                    f"gain margins: loop {q} is unstable at its nominal gain, but its sensitivity "
                    "was given as stable",
                    status="inconsistent",
                )
            k_down[q], k_up[q], w_down[q], w_up[q] = g.k_down, g.k_up, g.w_down, g.w_up
        return k_down, k_up, w_down, w_up


def _bracket(ws_c: np.ndarray, to_phys, w: float) -> tuple[float, float]:
    """The two consecutive crossings (continuous-equivalent ``ws_c``, mapped by ``to_phys``)
    around the physical frequency ``w``."""
    wp = to_phys(ws_c)
    i = int(np.searchsorted(wp, w))
    lo = wp[i - 1] if i > 0 else w / 2
    hi = wp[i] if i < wp.size else 2 * w
    return max(float(lo), w / 1e3), min(float(hi), w * 1e3)


def _split(rows: np.ndarray, w: np.ndarray, Q: int) -> list[np.ndarray]:
    out = []
    for q in range(Q):
        x = np.unique(w[rows == q])
        if x.size:
            x = x[np.r_[True, np.diff(x) > 1e-12 * x[1:]]]
        out.append(x)
    return out
