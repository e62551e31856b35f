"""Stability margins per channel over speed: classical, disk (loop at a time) and multiloop.

Loop at a time, for the loop ``L_c = 1/S_c - 1`` of channel c broken at its sensor (or at its
amplifier input) with the other loops closed:

* **gain margins**: at each phase crossover (``L`` real negative, found on the grid and refined
  with :func:`scipy.optimize.brentq`) the loop gain factor ``k = -1/L`` that puts the Nyquist
  curve through -1. AMB loops are open-loop unstable, so there are factors below 1 (how much the
  gain may *drop*) and above 1 (how much it may *rise*). ``gain_margin_db`` is the smaller of
  ``20 log10(upper)`` and ``-20 log10(lower)``, i.e. the distance in dB to the nearest one (this
  is python-control's ``stability_margins`` choice, nearest to 0 dB, expressed as a positive
  distance).
* **phase margin**: ``angle(L) + 180 deg`` wrapped to (-180, 180] at each gain crossover
  (``|L| = 1``), the one of smallest magnitude.
* **delay margin**: the smallest extra loop delay ``tau = mod(angle(L) + pi, 2 pi) / w_c`` over
  the gain crossovers.
* **disk margin** (skew ``sigma``, python-control's convention): ``alpha = 1/max_w |S + (sigma
  - 1)/2|``; with ``sigma = 1`` it is ``1/max|S|``, the ISO 14839-3 quantity; the default
  ``sigma = 0`` is the balanced disk. Disk-based gain and phase margins follow from ``alpha``
  as in ``control.disk_margins``.

Multiloop (simultaneous, independent disk perturbations in all four sensor loops) goes beyond
python-control, whose MIMO ``disk_margins`` needs slycot's ``ab13md``: here ``alpha >= 1/mu``
with ``mu`` bounded above by ``min_D sigma_max(D M D^-1)``, ``M = S + (sigma - 1)/2 I``, D
diagonal positive. D comes from Osborne balancing at every grid frequency (vectorized), then is
polished by BFGS on ``log D`` (``log sigma_max(e^X M e^-X)`` is convex in X) where the bound is
largest, until the largest bound is a polished one. ``disk_margin_unstructured =
1/max sigma_max(M)`` (no scaling) is also given. Both are lower bounds of the true multiloop
disk margin on the frequency grid.

At a speed where the closed loop is unstable every margin is reported as 0 (no margin).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.optimize import minimize

from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ._core import (
    AMP_IN,
    AMP_OUT,
    SENSOR_IN,
    SENSOR_OUT,
    Resolvent,
    blas1,
    check_omega,
    check_speeds,
    default_omega,
    default_speeds,
    resolvent,
    speed_family,
)
from .modes import _axes, max_growth

__all__ = ["MarginsResult", "SisoMargins", "disk_gain_phase", "margins", "siso_margins"]


def disk_gain_phase(alpha: float, skew: float = 0.0) -> tuple[float, float]:
    """Disk-based gain margin (dB) and phase margin (deg) of a disk margin ``alpha``.

    Same formulas as ``control.disk_margins`` (real-axis intercepts of the disk).

    Examples
    --------
    >>> from amb_design.analysis import disk_gain_phase
    >>> [round(x, 2) for x in disk_gain_phase(0.5, 0.0)]
    [4.44, 28.07]
    """
    a, s = float(alpha), float(skew)
    with np.errstate(divide="ignore", invalid="ignore"):
        gmin = (1 - 0.5 * a * (1 - s)) / (1 + 0.5 * a * (1 + s))
        gmax = (1 + 0.5 * a * (1 - s)) / (1 - 0.5 * a * (1 + s))
        if gmax <= 0:
            gmax = np.inf
        gm = 20 * np.log10(min(1 / gmin if gmin > 0 else np.inf, gmax))
        if np.isinf(gmax):
            pm = 90.0
        else:
            c = (1 + gmin * gmax) / (gmin + gmax)
            pm = float(np.degrees(np.arccos(c))) if abs(c) < 1 else np.inf
    return float(gm) if np.isfinite(gm) else np.inf, float(pm)


@dataclass(frozen=True)
class SisoMargins:
    """Margins of one SISO loop at one speed (see :func:`siso_margins`).

    Attributes
    ----------
    gain_margin_db : float
        Distance (dB, >= 0) to the nearest destabilizing gain factor; inf if none.
    gain_upper, gain_lower : float
        Nearest destabilizing factors above 1 (inf if none) and below 1 (0 if none).
    gain_crossings : ndarray
        Phase-crossover frequencies (rad/s).
    phase_margin_deg : float
        Signed phase margin of smallest magnitude (deg); inf if |L| never crosses 1.
    w_phase : float
        Its gain-crossover frequency (rad/s).
    delay_margin_s : float
        Smallest destabilizing extra delay (s); inf if no gain crossover.
    disk_margin : float
        alpha for the given skew.
    disk_gain_margin_db, disk_phase_margin_deg : float
    peak_s : float
        max |S| (refined).
    """

    gain_margin_db: float
    gain_upper: float
    gain_lower: float
    gain_crossings: np.ndarray
    phase_margin_deg: float
    w_phase: float
    delay_margin_s: float
    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    peak_s: float
    skew: float = 0.0


def _illinois(f, a, b, fa, fb, xtol=1e-12, iters=80):
    """Vectorized Illinois (modified regula falsi) on brackets [a, b] with fa*fb <= 0."""
    a, b, fa, fb = (np.array(v, dtype=float) for v in (a, b, fa, fb))
    for _ in range(iters):
        den = fb - fa
        with np.errstate(divide="ignore", invalid="ignore"):
            c = b - fb * (b - a) / den
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        c = np.where(np.isfinite(c) & (c > lo) & (c < hi), c, 0.5 * (a + b))
        fc = f(c)
        same = np.signbit(fc) == np.signbit(fb)
        a, fa = np.where(same, a, b), np.where(same, 0.5 * fa, fb)
        b, fb = c, fc
        if np.all((np.abs(b - a) <= xtol * np.abs(b)) | (fc == 0)):
            break
    return b


def _zoom_max(f, omega, vals):
    """Refine the maxima of several sampled curves by two zooms of 65 points.

    ``vals`` is (F, J); ``f(w, cols)`` evaluates curve ``cols[k]`` at ``w[k]``.
    Returns (peak (J,), omega_peak (J,)).
    """
    F, J = vals.shape
    i = np.argmax(vals, axis=0)
    best = vals[i, np.arange(J)].astype(float)
    wbest = omega[i].astype(float)
    lo = omega[np.maximum(i - 1, 0)]
    hi = omega[np.minimum(i + 1, F - 1)]
    cols = np.repeat(np.arange(J), 65)
    for _ in range(2):
        w = np.exp(np.linspace(np.log(lo), np.log(hi), 65).T)  # (J, 65)
        m = f(w.ravel(), cols).reshape(J, 65)
        k = np.argmax(m, axis=1)
        mk = m[np.arange(J), k]
        better = mk > best
        best = np.where(better, mk, best)
        wbest = np.where(better, w[np.arange(J), k], wbest)
        lo = w[np.arange(J), np.maximum(k - 1, 0)]
        hi = w[np.arange(J), np.minimum(k + 1, 64)]
    return best, wbest


def _margins_many(res: Resolvent, omega, chans, S_grid, skew) -> list[SisoMargins]:
    """Margins of the loops ``L_j = 1/S_j - 1`` for the diagonal entries ``chans`` of ``res``,
    all crossings of all loops refined together (one evaluation per iteration)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return _margins_many_impl(res, omega, chans, S_grid, skew)


def _margins_many_impl(res, omega, chans, S_grid, skew):
    chans = np.asarray(chans, int)
    J = chans.size
    Lg = 1.0 / S_grid - 1.0  # (F, J)

    def L_at(w, cols):
        return 1.0 / res.diag_points(w, chans[cols]) - 1.0

    # phase crossovers: Im L changes sign with Re L < 0 at one end
    im = Lg.imag
    i, jj = np.nonzero(np.signbit(im[:-1]) != np.signbit(im[1:]))
    keep = (Lg[i, jj].real < 0) | (Lg[i + 1, jj].real < 0)
    i, jj = i[keep], jj[keep]
    wpc = np.zeros(0)
    Lpc = np.zeros(0, complex)
    if i.size:
        wpc = _illinois(
            lambda w: L_at(w, jj).imag, omega[i], omega[i + 1], im[i, jj], im[i + 1, jj]
        )
        Lpc = L_at(wpc, jj)
    # gain crossovers: log|L| changes sign
    lm = np.log(np.abs(Lg))
    gi, gj = np.nonzero(np.signbit(lm[:-1]) != np.signbit(lm[1:]))
    wgc = np.zeros(0)
    Lgc = np.zeros(0, complex)
    if gi.size:
        wgc = _illinois(
            lambda w: np.log(np.abs(L_at(w, gj))),
            omega[gi],
            omega[gi + 1],
            lm[gi, gj],
            lm[gi + 1, gj],
        )
        Lgc = L_at(wgc, gj)
    # disk margin and peak |S|
    c = 0.5 * (skew - 1.0)
    peak_m, _ = _zoom_max(
        lambda w, cols: np.abs(res.diag_points(w, chans[cols]) + c), omega, np.abs(S_grid + c)
    )
    if skew == 1.0:
        peak_s = peak_m
    else:
        peak_s, _ = _zoom_max(
            lambda w, cols: np.abs(res.diag_points(w, chans[cols])), omega, np.abs(S_grid)
        )
    out = []
    for j in range(J):
        sel = (jj == j) & (Lpc.real < 0) if i.size else np.zeros(0, bool)
        gains = list(-1.0 / Lpc[sel].real) if i.size else []
        wp = list(wpc[sel]) if i.size else []
        if res.dt:  # the Nyquist frequency: L is real there
            Ln = L_at(np.array([np.pi / res.dt]), np.array([j]))[0]
            if Ln.real < 0 and abs(Ln.imag) <= 1e-9 * abs(Ln):
                gains.append(-1.0 / Ln.real)
                wp.append(np.pi / res.dt)
        g = np.asarray(gains)
        up = float(g[g > 1].min()) if np.any(g > 1) else np.inf
        lo = float(g[g < 1].max()) if np.any(g < 1) else 0.0
        with np.errstate(divide="ignore"):
            gm_db = float(min(20 * np.log10(up), -20 * np.log10(lo)))
        gsel = gj == j
        if np.any(gsel):
            ang = np.angle(Lgc[gsel])
            wc = wgc[gsel]
            pm = (ang + 2 * np.pi) % (2 * np.pi) - np.pi  # angle(L) + pi wrapped to [-pi, pi)
            taus = ((ang + np.pi) % (2 * np.pi)) / wc
            kk = int(np.argmin(np.abs(pm)))
            pm_deg, w_pm, tau = float(np.degrees(pm[kk])), float(wc[kk]), float(taus.min())
        else:
            pm_deg, w_pm, tau = np.inf, np.nan, np.inf
        alpha = 1.0 / peak_m[j]
        dgm, dpm = disk_gain_phase(alpha, skew)
        out.append(
            SisoMargins(
                gm_db,
                up,
                lo,
                np.asarray(wp),
                pm_deg,
                w_pm,
                tau,
                alpha,
                dgm,
                dpm,
                float(peak_s[j]),
                skew,
            )
        )
    return out


def siso_margins(
    res: Resolvent,
    omega: np.ndarray,
    j: int = 0,
    skew: float = 0.0,
    S_grid: np.ndarray | None = None,
) -> SisoMargins:
    """Margins of the loop ``L = 1/S - 1`` where ``S = res[:, j, j]`` is a sensitivity.

    Crossings are located on the grid ``omega`` (rad/s) and refined by a vectorized Illinois
    (regula falsi) iteration on the exact response to a relative 1e-12 in frequency; the disk
    margin's maximum is refined by two zooms between the grid neighbours.
    """
    Sg = res.entry(omega, j, j) if S_grid is None else S_grid
    return _margins_many(res, omega, [j], Sg[:, None], skew)[0]


def _osborne(M: np.ndarray, iters: int = 20) -> np.ndarray:
    """Diagonal scalings d (..., n) balancing row and column norms of M (..., n, n)."""
    A = np.abs(M)
    n = A.shape[-1]
    d = np.ones(A.shape[:-1])
    off = ~np.eye(n, dtype=bool)
    for _ in range(iters):
        B = A * d[..., :, None] / d[..., None, :]
        r = np.sqrt(np.sum(np.where(off, B, 0) ** 2, axis=-1))
        cn = np.sqrt(np.sum(np.where(off, B, 0) ** 2, axis=-2))
        ok = (r > 0) & (cn > 0)
        d = d * np.where(ok, np.sqrt(np.where(ok, cn, 1) / np.where(ok, r, 1)), 1.0)
    return d / d[..., :1]


def _smax(M):
    ev = np.linalg.eigvalsh(np.conj(np.swapaxes(M, -1, -2)) @ M)
    return np.sqrt(np.maximum(ev[..., -1], 0.0))


def _scaled(M, d):
    return M * d[..., :, None] / d[..., None, :]


def _polish(M: np.ndarray, d0: np.ndarray) -> float:
    """min over D of sigma_max(D M D^-1), BFGS on log d (first entry fixed)."""

    def f(x):
        d = np.exp(np.concatenate([[0.0], x]))
        return float(np.log(_smax(_scaled(M, d))))

    x0 = np.log(d0[1:] / d0[0])
    r = minimize(f, x0, method="BFGS", options={"gtol": 1e-7, "maxiter": 200})
    return float(np.exp(min(r.fun, f(x0))))


def mu_lower_bound(M: np.ndarray, n_starts: int = 4, seed: int = 0) -> float:
    """Lower bound of the complex diagonal mu of M: max over diagonal unitary U of rho(M U).

    For complex scalar blocks ``mu(M) = max_U rho(M U)`` (the maximum is not always found, so
    this is a lower bound); Nelder-Mead over the phases from ``n_starts`` seeded starts.
    """
    n = M.shape[0]
    rng = np.random.default_rng(seed)

    def f(th):
        U = np.exp(1j * np.concatenate([[0.0], th]))
        return -float(np.max(np.abs(np.linalg.eigvals(M * U[None, :]))))

    best = -f(np.zeros(n - 1))
    for _ in range(n_starts):
        r = minimize(
            f,
            rng.uniform(0, 2 * np.pi, n - 1),
            method="Nelder-Mead",
            options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 2000},
        )
        best = max(best, -float(r.fun))
    return best


def multiloop_bound(Mg: np.ndarray, max_polish: int = 20):
    """Per-speed upper bounds of max_w mu(M) for M in Mg (S, F, n, n).

    Returns (D-scaled bound (S,), unscaled bound (S,), frequency index of the D-scaled
    maximum (S,)).

    The unscaled bound is max_w sigma_max(M). Exact singular values are computed only where
    they can matter (``sigma_max <= ||M||_F`` prunes the rest). The D-scaled bound uses Osborne
    scaling on the candidates that can reach the maximum, then BFGS polishes at the largest
    entries until the overall maximum is a polished value (or ``max_polish`` polishes).
    """
    nS, nF = Mg.shape[:2]
    fro = np.sqrt(np.sum(Mg.real**2 + Mg.imag**2, axis=(2, 3)))
    bound = fro.copy()  # a valid upper bound of sigma_max everywhere; exact where computed
    exact = np.zeros((nS, nF), bool)

    def make_exact(mask):
        k, f = np.nonzero(mask & ~exact)
        if k.size:
            bound[k, f] = _smax(Mg[k, f])
            exact[k, f] = True

    def top_mask(vals, m):
        t = np.zeros((nS, nF), bool)
        np.put_along_axis(t, np.argsort(vals, axis=1)[:, -min(m, nF) :], True, axis=1)
        return t

    make_exact(top_mask(fro, 32))
    thr = np.max(np.where(exact, bound, -np.inf), axis=1)
    make_exact(fro >= thr[:, None])
    un_max = np.max(np.where(exact, bound, -np.inf), axis=1)
    # D-scaled: Osborne where the (unscaled) bound can reach the provisional maximum
    ub = bound.copy()
    scaled = np.zeros((nS, nF), bool)

    def make_scaled(mask):
        k, f = np.nonzero(mask & ~scaled)
        if k.size:
            M = Mg[k, f]
            ub[k, f] = np.minimum(_smax(_scaled(M, _osborne(M))), bound[k, f])
            scaled[k, f] = True

    make_scaled(top_mask(np.where(exact, bound, 0.0), 32))
    thr = np.max(np.where(scaled, ub, -np.inf), axis=1)
    make_scaled(bound >= thr[:, None])
    per_speed = ub.max(axis=1)
    polished = np.zeros((nS, nF), bool)
    for _ in range(max_polish):
        k = int(np.argmax(per_speed))
        f = int(np.argmax(ub[k]))
        if polished[k, f]:
            break
        M = Mg[k, f]
        ub[k, f] = min(ub[k, f], _polish(M, _osborne(M)))
        polished[k, f] = True
        per_speed[k] = ub[k].max()
    return per_speed, un_max, np.argmax(ub, axis=1)


@dataclass(frozen=True)
class MarginsResult:
    """Margins over speed (see :func:`margins`).

    Attributes
    ----------
    speeds : ndarray (S,)
        rad/s.
    loop : str
        ``"sensor"`` (ISO arrangement) or ``"input"`` (broken at the amplifier input).
    skew : float
        Disk-margin skew.
    gain_margin_db, phase_margin_deg, delay_margin_s, disk_margin : ndarray (S, 4)
        Loop at a time (phase margin signed; its magnitude is what counts).
    gain_upper, gain_lower : ndarray (S, 4)
        Destabilizing gain factors above / below 1.
    disk_gain_margin_db, disk_phase_margin_deg : ndarray (S, 4)
    multiloop_disk_margin : ndarray (S,)
        Lower bound of the simultaneous disk margin of all four loops (D-scaled mu bound).
    multiloop_disk_margin_unstructured : ndarray (S,)
        1 / max sigma_max(S + (skew - 1)/2 I) (more conservative).
    stable : ndarray (S,) bool
    multiloop_disk_margin_upper : float
        An upper bound of the true multiloop disk margin, 1/mu_lower at the worst speed and
        frequency (:func:`mu_lower_bound`); with ``multiloop_disk_margin.min()`` it brackets
        the true value (on the grid).
    """

    speeds: np.ndarray
    loop: str
    skew: float
    gain_margin_db: np.ndarray
    gain_upper: np.ndarray
    gain_lower: np.ndarray
    phase_margin_deg: np.ndarray
    delay_margin_s: np.ndarray
    disk_margin: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_phase_margin_deg: np.ndarray
    multiloop_disk_margin: np.ndarray
    multiloop_disk_margin_unstructured: np.ndarray
    stable: np.ndarray
    channels: tuple[str, ...] = CHANNELS
    multiloop_disk_margin_upper: float = np.inf

    def channel_summary(self, channel: str) -> dict:
        """Worst over speeds of one channel: {gain_margin_db, phase_margin_deg, delay_margin_s,
        disk_margin, disk_gain_margin_db, disk_phase_margin_deg, and the speeds (rpm) where the
        gain, phase and disk margins are smallest}."""
        j = self.channels.index(channel)
        kg = int(np.argmin(self.gain_margin_db[:, j]))
        kp = int(np.argmin(np.abs(self.phase_margin_deg[:, j])))
        kd = int(np.argmin(self.disk_margin[:, j]))
        return {
            "gain_margin_db": _f(self.gain_margin_db[kg, j]),
            "gain_margin_speed_rpm": float(self.speeds[kg] / RPM),
            "gain_upper": _f(np.min(self.gain_upper[:, j])),
            "gain_lower": _f(np.max(self.gain_lower[:, j])),
            "phase_margin_deg": _f(self.phase_margin_deg[kp, j]),
            "phase_margin_speed_rpm": float(self.speeds[kp] / RPM),
            "delay_margin_s": _f(np.min(self.delay_margin_s[:, j])),
            "disk_margin": _f(self.disk_margin[kd, j]),
            "disk_margin_speed_rpm": float(self.speeds[kd] / RPM),
            "disk_gain_margin_db": _f(np.min(self.disk_gain_margin_db[:, j])),
            "disk_phase_margin_deg": _f(np.min(self.disk_phase_margin_deg[:, j])),
        }

    @property
    def worst(self) -> dict:
        """Worst over channels and speeds of each margin (and the multiloop bounds)."""
        return {
            "gain_margin_db": _f(np.min(self.gain_margin_db)),
            "phase_margin_deg": _f(np.min(np.abs(self.phase_margin_deg))),
            "delay_margin_s": _f(np.min(self.delay_margin_s)),
            "disk_margin": _f(np.min(self.disk_margin)),
            "multiloop_disk_margin": _f(np.min(self.multiloop_disk_margin)),
            "multiloop_disk_margin_unstructured": _f(
                np.min(self.multiloop_disk_margin_unstructured)
            ),
        }

    def to_dict(self) -> dict:
        """Plain dict: ``loop``, ``skew``, ``speeds_rpm``, ``channels``: {c: channel_summary},
        ``worst`` (see :attr:`worst`), ``multiloop``: {disk_margin (D-scaled lower bound, worst
        over speeds), disk_margin_unstructured, speed_rpm, disk_gain_margin_db,
        disk_phase_margin_deg}, ``multiloop_disk_margin`` per speed, ``stable``.
        Infinite margins are None."""
        k = int(np.argmin(self.multiloop_disk_margin))
        return {
            "loop": self.loop,
            "skew": float(self.skew),
            "speeds_rpm": [float(x) for x in self.speeds / RPM],
            "channels": {c: self.channel_summary(c) for c in self.channels},
            "worst": self.worst,
            "multiloop": {
                "disk_margin": _f(self.multiloop_disk_margin[k]),
                "disk_margin_unstructured": _f(self.multiloop_disk_margin_unstructured.min()),
                "disk_margin_upper": _f(self.multiloop_disk_margin_upper),
                "speed_rpm": float(self.speeds[k] / RPM),
                "disk_gain_margin_db": _f(
                    disk_gain_phase(self.multiloop_disk_margin[k], self.skew)[0]
                ),
                "disk_phase_margin_deg": _f(
                    disk_gain_phase(self.multiloop_disk_margin[k], self.skew)[1]
                ),
            },
            "multiloop_disk_margin": [_f(x) for x in self.multiloop_disk_margin],
            "stable": bool(np.all(self.stable)),
        }

    def _repr_html_(self) -> str:
        def g(x, spec):
            return "-" if x is None else format(x, spec)

        rows = "".join(
            f"<tr><td>{c}</td><td>{g(r['gain_margin_db'], '.2f')}</td>"
            f"<td>{g(r['phase_margin_deg'], '.2f')}</td>"
            f"<td>{g(None if r['delay_margin_s'] is None else r['delay_margin_s'] * 1e6, '.0f')}"
            f"</td><td>{g(r['disk_margin'], '.3f')}</td></tr>"
            for c, r in ((c, self.channel_summary(c)) for c in self.channels)
        )
        return (
            f"<b>Margins ({self.loop} loops)</b><table><tr><th>ch</th><th>GM dB</th>"
            f"<th>PM deg</th><th>delay margin us</th><th>disk</th></tr>{rows}</table>"
        )

    def plot(self, ax=None):
        """Gain margin (dB), phase margin (deg) and disk margin (x100) vs speed, per channel."""
        fig, ax = _axes(ax)
        rpm = self.speeds / RPM
        for j, c in enumerate(self.channels):
            ax.plot(rpm, self.gain_margin_db[:, j], "-", color=f"C{j}", label=f"GM dB {c}")
            ax.plot(
                rpm, np.abs(self.phase_margin_deg[:, j]), "--", color=f"C{j}", label=f"PM deg {c}"
            )
            ax.plot(rpm, 100 * self.disk_margin[:, j], ":", color=f"C{j}", label=f"100 disk {c}")
        ax.plot(rpm, 100 * self.multiloop_disk_margin, "k-.", label="100 disk multiloop")
        ax.set_xlabel("speed (rpm)")
        ax.set_ylabel("margin")
        ax.set_title(f"margins, loops broken at {self.loop}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", ncol=2)
        return fig


def _f(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


@blas1
def margins(
    design: Design,
    speeds=None,
    freqs=None,
    *,
    loop: str = "sensor",
    skew: float = 0.0,
    controller: ct.LTI | None = None,
    max_polish: int = 20,
) -> MarginsResult:
    """Loop-at-a-time and multiloop margins of every channel over speed.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds (rad/s); default 50 over ``design.speed``.
    freqs : array_like, optional
        Angular frequencies (rad/s) of the search grid; default 2000 log-spaced.
    loop : {"sensor", "input"}
        Where each loop is broken.
    skew : float
        Disk-margin skew (0 balanced, 1 = 1/max|S|).
    controller : control.LTI, optional
    max_polish : int
        BFGS polishes of the multiloop D-scaling.

    Returns
    -------
    MarginsResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import margins
    >>> m = margins(amb.load_design(), speeds=[0.0])
    >>> m.gain_margin_db.shape
    (1, 4)
    >>> bool(m.phase_margin_deg[0, 0] > 30)
    True
    """
    if loop not in ("sensor", "input"):
        raise InputError("loop", f"expected 'sensor' or 'input'; got {loop!r}")
    if not (isinstance(skew, int | float) and -1.0 <= skew <= 1.0):
        raise InputError("skew", f"expected a number in [-1, 1]; got {skew!r}")
    speeds = default_speeds(design) if speeds is None else check_speeds(speeds)
    omega = default_omega(design) if freqs is None else check_omega(freqs, design)
    fam = speed_family(design, controller, speed_ref=float(np.max(np.abs(speeds))))
    ins, outs = (SENSOR_IN, SENSOR_OUT) if loop == "sensor" else (AMP_IN, AMP_OUT)
    ii, oo = fam.idx_in(ins), fam.idx_out(outs)
    g = max_growth(fam, speeds)
    acc = _MarginsAccumulator(speeds, omega, g, loop, skew)
    for k, w in enumerate(speeds):
        A, B, C, D = fam.at(w)
        res = resolvent(A, B[:, ii], C[oo], D[np.ix_(oo, ii)], fam.dt)
        acc.add(k, res, res.response(omega), 0)
    return acc.result(max_polish)


class _MarginsAccumulator:
    """Collects per-speed margins (so :func:`analyze` can share one factorization per speed)."""

    names = ("gm", "gu", "gl", "pm", "dm", "disk", "dgm", "dpm")

    def __init__(self, speeds, omega, growth, loop, skew):
        nS = speeds.size
        self.speeds, self.omega, self.g, self.loop, self.skew = speeds, omega, growth, loop, skew
        self.arr = {k: np.zeros((nS, 4)) for k in self.names}
        self.M = np.empty((nS, omega.size, 4, 4), complex)

    def add(self, k: int, res: Resolvent, H: np.ndarray, offset: int) -> None:
        """Speed index k; ``H`` the response on the grid; the loop block starts at ``offset``."""
        blk = slice(offset, offset + 4)
        self.M[k] = H[:, blk, blk] + 0.5 * (self.skew - 1.0) * np.eye(4)
        if self.g[k] > 0:
            self.arr["gu"][k] = 1.0
            self.arr["gl"][k] = 1.0
            return
        chans = offset + np.arange(4)
        ms = _margins_many(res, self.omega, chans, H[:, chans, chans], self.skew)
        for j, m in enumerate(ms):
            vals = (
                m.gain_margin_db,
                m.gain_upper,
                m.gain_lower,
                m.phase_margin_deg,
                m.delay_margin_s,
                m.disk_margin,
                m.disk_gain_margin_db,
                m.disk_phase_margin_deg,
            )
            for key, v in zip(self.names, vals, strict=True):
                self.arr[key][k, j] = v

    def result(self, max_polish: int) -> MarginsResult:
        ub, un, fidx = multiloop_bound(self.M, max_polish)
        g, arr = self.g, self.arr
        upper = np.inf
        if np.all(g <= 0):
            k = int(np.argmax(ub))
            upper = 1.0 / mu_lower_bound(self.M[k, fidx[k]])
        return MarginsResult(
            speeds=self.speeds,
            loop=self.loop,
            skew=float(self.skew),
            gain_margin_db=arr["gm"],
            gain_upper=arr["gu"],
            gain_lower=arr["gl"],
            phase_margin_deg=arr["pm"],
            delay_margin_s=arr["dm"],
            disk_margin=arr["disk"],
            disk_gain_margin_db=arr["dgm"],
            disk_phase_margin_deg=arr["dpm"],
            multiloop_disk_margin=np.where(g > 0, 0.0, 1.0 / ub),
            multiloop_disk_margin_unstructured=np.where(g > 0, 0.0, 1.0 / un),
            multiloop_disk_margin_upper=float(upper) if np.all(g <= 0) else 0.0,
            stable=g <= 0,
        )
