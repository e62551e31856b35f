"""The per-speed numbers of every channel's loop: peak |S| and the margins, from one search.

Every view that reports a sensitivity peak or a loop margin (``sensitivity``, ``margins``,
``analyze``, ``worst_case``, the tuning view, the gates and the report) reads it from
:func:`loop_metrics`, so the same design and speed give the same numbers to the last bit
wherever they are shown.

For the loop ``L_c = 1/S_c - 1`` of channel c broken at its sensor (ISO 14839-3) or at its
amplifier input, with the other loops closed:

* **peak** ``max_w |S_c|`` and its frequency;
* **gain margins**: at each phase crossover (``Im L = 0`` with ``Re L < 0``) the gain factor
  ``k = -1/L``; ``gain_upper`` the nearest above 1 (inf if none), ``gain_lower`` the nearest
  below 1 (0 if none; AMB loops are open-loop unstable so it exists), ``gain_margin_db`` the
  smaller of ``20 log10(upper)`` and ``-20 log10(lower)`` (python-control's nearest-to-0-dB
  choice as a positive distance); for a sampled loop the Nyquist frequency counts where L is real;
* **phase margin**: ``angle(L) + 180 deg`` wrapped to [-180, 180) at each gain crossover
  (``|L| = 1``), the one of smallest magnitude (signed), and its frequency;
* **delay margin**: ``min mod(angle(L) + pi, 2 pi)/w_c`` over the gain crossovers;
* **disk margin** (skew ``sigma``): ``1/max_w |S + (sigma - 1)/2|`` and its gain and phase
  margins (:func:`disk_gain_phase`, the formulas of ``control.disk_margins``).

Where the closed loop is unstable the peak is inf and every margin 0 (gain factors 1).

The frequencies are searched on :func:`amb_design.model.search_grid` (the design's grid policy
plus points across each lightly damped mode at that speed) and refined on the exact response:
peaks by :func:`amb_design.model.search.peak_search`, crossings by
:func:`amb_design.model.search.crossing_search` (Illinois). Those two calls are where an exact
(Hamiltonian) method replaces the search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._repr import short_repr
from ..design import CHANNELS, Design
from ..errors import InputError
from ..model import ClosedLoopFamily, eigen, factorize, search_grid
from ..model.search import crossing_search, peak_search
from .modes import growth_rates

__all__ = ["LOOP_SIGNALS", "LoopMetrics", "disk_gain_phase", "loop_metrics"]

SENSOR_IN = tuple(f"d_sensor_{c}" for c in CHANNELS)
SENSOR_OUT = tuple(f"sensor_{c}" for c in CHANNELS)
AMP_IN = tuple(f"d_amp_{c}" for c in CHANNELS)
AMP_OUT = tuple(f"amp_in_{c}" for c in CHANNELS)
#: Where a loop is broken -> (disturbance inputs, measured outputs) of its sensitivity.
LOOP_SIGNALS = {"sensor": (SENSOR_IN, SENSOR_OUT), "input": (AMP_IN, AMP_OUT)}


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


def check_loop(loop) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(inputs, outputs) of the sensitivity of loops broken at ``loop``."""
    if loop not in LOOP_SIGNALS:
        raise InputError("loop", f"expected 'sensor' or 'input'; got {loop!r}")
    return LOOP_SIGNALS[loop]


@short_repr
@dataclass(frozen=True)
class LoopMetrics:
    """Peak |S| and loop-at-a-time margins of the four channels at each speed.

    Attributes
    ----------
    speeds : ndarray (S,)
        rad/s.
    loop : str
        ``"sensor"`` or ``"input"``.
    skew : float
        Disk-margin skew.
    stable : ndarray (S,) bool
    growth : ndarray (S,)
        Largest eigenvalue real part (1/s).
    peak, peak_omega : ndarray (S, 4)
        Refined max |S_c| (inf where unstable) and its frequency (rad/s; nan where unstable).
    disk_margin, disk_gain_margin_db, disk_phase_margin_deg : ndarray (S, 4)
    gain_margin_db, gain_upper, gain_lower : ndarray (S, 4) or None
    phase_margin_deg, phase_margin_omega, delay_margin_s : ndarray (S, 4) or None
        None when computed without margins.
    """

    speeds: np.ndarray
    loop: str
    skew: float
    stable: np.ndarray
    growth: np.ndarray
    peak: np.ndarray
    peak_omega: np.ndarray
    disk_margin: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_phase_margin_deg: np.ndarray
    gain_margin_db: np.ndarray | None = None
    gain_upper: np.ndarray | None = None
    gain_lower: np.ndarray | None = None
    phase_margin_deg: np.ndarray | None = None
    phase_margin_omega: np.ndarray | None = None
    delay_margin_s: np.ndarray | None = None
    channels: tuple[str, ...] = CHANNELS


def loop_metrics(
    fam: ClosedLoopFamily,
    speeds: np.ndarray,
    loop: str = "sensor",
    skew: float = 0.0,
    *,
    margins: bool = True,
    disk: bool = True,
) -> LoopMetrics:
    """Peak |S| and the loop margins of every channel at every speed (see the module).

    Parameters
    ----------
    fam : ClosedLoopFamily
    speeds : ndarray (S,)
        rad/s.
    loop : {"sensor", "input"}
    skew : float
        Disk-margin skew in [-1, 1].
    margins : bool
        Also the gain, phase and delay margins (crossing searches).
    disk : bool
        Also the disk margins (a second peak search unless ``skew`` is 1); 0 when False.

    Returns
    -------
    LoopMetrics

    Examples
    --------
    >>> import numpy as np, amb_design as amb
    >>> from amb_design.analysis.loopmetrics import loop_metrics
    >>> m = loop_metrics(amb.closed_loop_family(amb.load_design()), np.array([0.0]))
    >>> round(float(m.peak[0, 0]), 3), bool(m.stable[0])
    (1.53, True)
    """
    ins, outs = check_loop(loop)
    speeds = np.atleast_1d(np.asarray(speeds, float))
    S, J = speeds.size, len(CHANNELS)
    A = fam.A_stack(speeds)
    e = eigen(A)
    growth = growth_rates(fam, e.lam, e.V)
    stable = growth <= 0
    T = fam.scale
    ii, oo = fam.input_index(list(ins)), fam.output_index(list(outs))
    if fam.A0 is not None:
        Bf = fam.B0[None] + speeds[:, None, None] * fam.B1[None]
    else:
        Bf = np.stack([fam.at(w)[1] for w in speeds])
    res = factorize(
        A,
        Bf[:, :, ii] / T[None, :, None],
        (fam.C * T[None, :])[oo],
        fam.D[np.ix_(oo, ii)],
        fam.dt,
        eig=e,
    )
    nan = np.full((S, J), np.nan)
    out = {
        "peak": np.full((S, J), np.inf),
        "peak_omega": nan.copy(),
        "disk_margin": np.zeros((S, J)),
        "disk_gain_margin_db": np.zeros((S, J)),
        "disk_phase_margin_deg": np.zeros((S, J)),
    }
    if margins:
        out.update(
            gain_margin_db=np.zeros((S, J)),
            gain_upper=np.ones((S, J)),
            gain_lower=np.ones((S, J)),
            phase_margin_deg=np.zeros((S, J)),
            phase_margin_omega=nan.copy(),
            delay_margin_s=np.zeros((S, J)),
        )
    ks = np.flatnonzero(stable)
    if ks.size:
        _search(fam.design, fam.to_s(e.lam[ks]), res, ks, J, skew, margins, disk, out)
    return LoopMetrics(speeds, loop, float(skew), stable, growth, **out)


def _search(design: Design, s, res, ks, J, skew, want_margins, want_disk, out) -> None:
    """Fill ``out`` at the stable speed indices ``ks``."""
    W = search_grid(design, s)  # (K, F)
    K, F = W.shape
    kk = np.repeat(ks, J)  # pair q = (speed ks[q // J], channel q % J)
    jj = np.tile(np.arange(J), K)
    Wp = np.repeat(W, J, axis=0)  # (Q, F)
    Sq = res.entries(kk, jj, jj)  # exact S_c at any frequency
    with np.errstate(divide="ignore", invalid="ignore"):
        Sg = res.diagonal(ks, W)[:, :, :J].transpose(0, 2, 1).reshape(K * J, F)  # (Q, F)
        pk, wpk = peak_search(lambda w: np.abs(Sq(w)), Wp, np.abs(Sg))
        c = 0.5 * (skew - 1.0)
        dpk = None
        if want_disk:
            dpk = pk
            if skew != 1.0:
                dpk, _ = peak_search(lambda w: np.abs(Sq(w) + c), Wp, np.abs(Sg + c))
    r, col = ks.repeat(J), np.tile(np.arange(J), K)
    out["peak"][r, col] = pk
    out["peak_omega"][r, col] = wpk
    if dpk is not None:
        alpha = 1.0 / dpk
        out["disk_margin"][r, col] = alpha
        dg = np.array([disk_gain_phase(a, skew) for a in alpha]).reshape(-1, 2)
        out["disk_gain_margin_db"][r, col] = dg[:, 0]
        out["disk_phase_margin_deg"][r, col] = dg[:, 1]
    if want_margins:
        _crossings(res, kk, jj, Wp, Sg, Sq, r, col, out)


def _crossings(res, kk, jj, Wp, Sg, Sq, r, col, out) -> None:
    Q = kk.size
    with np.errstate(divide="ignore", invalid="ignore"):
        Lg = 1.0 / Sg - 1.0

        def L_of(rows):
            sub = res.entries(kk[rows], jj[rows], jj[rows])
            return lambda w: 1.0 / sub(w) - 1.0

        def im_L(rows):
            L = L_of(rows)
            return lambda w: L(w).imag

        def log_abs_L(rows):
            L = L_of(rows)
            return lambda w: np.log(np.abs(L(w)))

        # phase crossovers: Im L changes sign with Re L < 0 at one end
        rows, wpc = crossing_search(
            im_L,
            Wp,
            Lg.imag,
            keep=lambda q, i: (Lg[q, i].real < 0) | (Lg[q, i + 1].real < 0),
        )
        up = np.full(Q, np.inf)
        low = np.zeros(Q)
        if rows.size:
            Lpc = L_of(rows)(wpc)
            neg = Lpc.real < 0
            g = -1.0 / Lpc.real[neg]
            q = rows[neg]
            np.minimum.at(up, q[g > 1], g[g > 1])
            np.maximum.at(low, q[g < 1], g[g < 1])
        if res.dt:  # the Nyquist frequency: L is real there
            wn = np.full(Q, np.pi / res.dt)
            Ln = 1.0 / Sq(wn) - 1.0
            at = (Ln.real < 0) & (np.abs(Ln.imag) <= 1e-9 * np.abs(Ln))
            gn = np.where(at, -1.0 / Ln.real, np.nan)
            hi_n, lo_n = at & (gn > 1), at & (gn < 1)
            up[hi_n] = np.minimum(up[hi_n], gn[hi_n])
            low[lo_n] = np.maximum(low[lo_n], gn[lo_n])
        gm = np.minimum(20 * np.log10(up), -20 * np.log10(low))
        # gain crossovers: log|L| changes sign
        rows, wgc = crossing_search(log_abs_L, Wp, np.log(np.abs(Lg)))
        pm = np.full(Q, np.inf)
        wpm = np.full(Q, np.nan)
        tau = np.full(Q, np.inf)
        if rows.size:
            ang = np.angle(L_of(rows)(wgc))
            p = (ang + 2 * np.pi) % (2 * np.pi) - np.pi  # angle(L) + pi wrapped to [-pi, pi)
            taus = ((ang + np.pi) % (2 * np.pi)) / wgc
            np.minimum.at(tau, rows, taus)
            order = np.lexsort((np.abs(p), rows))  # by pair, then |pm|
            ro, po, wo = rows[order], p[order], wgc[order]
            first = np.ones(ro.size, bool)
            first[1:] = ro[1:] != ro[:-1]
            pm[ro[first]] = np.degrees(po[first])
            wpm[ro[first]] = wo[first]
    out["gain_margin_db"][r, col] = gm
    out["gain_upper"][r, col] = up
    out["gain_lower"][r, col] = low
    out["phase_margin_deg"][r, col] = pm
    out["phase_margin_omega"][r, col] = wpm
    out["delay_margin_s"][r, col] = tau
