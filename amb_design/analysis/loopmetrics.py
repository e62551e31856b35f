"""The per-speed numbers of every channel's loop: peak |S| and the margins, exact in frequency.

Every view that reports a sensitivity peak or a loop margin (``sensitivity``, ``margins``,
``analyze``, ``worst_case``, the tuning view, the gates and the report) reads it from
:func:`loop_metrics`, so the same design and speed give the same numbers to the last bit
wherever they are shown.

For the loop ``L_c = 1/S_c - 1`` of channel c broken at its sensor (ISO 14839-3) or at its
amplifier input, with the other loops closed, at each speed and over ALL frequencies (the
exact methods of :mod:`amb_design.model.exact.loops`, started from the design's search grid):

* **peak** ``max_w |S_c|`` and its frequency: the two-step Hamiltonian method, proved to
  within a relative 2e-9 (the norm lies in ``[peak, peak (1 + 2e-9)]``);
* **gain margins on both sides**: the loop-gain factors at which a closed-loop pole reaches
  the stability boundary (``1 + k L(jw) = 0`` at a phase crossover, the imaginary zeros of
  ``L(s) - L(-s)``; the unstable count checked between candidates): ``gain_lower`` the
  nearest below 1 (0 if none; AMB loops are open-loop unstable so it exists),
  ``gain_upper`` the nearest above 1 (inf if none); ``gain_margin_down_db`` =
  ``-20 log10(lower)``, ``gain_margin_up_db`` = ``20 log10(upper)``, ``gain_margin_db`` the
  smaller (python-control's nearest-to-0-dB choice as a positive distance);
* **phase margin**: ``angle(L) + 180 deg`` wrapped to (-180, 180] at each gain crossover
  (``|L| = 1``: the imaginary eigenvalues of the Hamiltonian of L at gamma = 1), the one of
  smallest magnitude (signed), and its frequency;
* **delay margin**: ``min mod(angle(L) + pi, 2 pi)/w_c`` over the gain crossovers;
* **disk margin** (skew ``sigma``): ``1/max_w |S + (sigma - 1)/2|`` (Hamiltonian) and its
  gain and phase margins (:func:`disk_gain_phase`, the formulas of ``control.disk_margins``).

Where the closed loop is unstable the peak is inf and every margin 0 (gain factors 1): not
defined. A free base's rigid-body modes (eigenvalues at zero) are the only modes set aside.

The search grid (:func:`amb_design.model.search_grid`) and the peak refinement
(:func:`amb_design.model.search.peak_search`) only give the starting point of the Hamiltonian
iteration; they cannot change a number beyond the stated tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._repr import short_repr
from ..design import CHANNELS, Design
from ..errors import InputError
from ..model import ClosedLoopFamily, eigen, factorize, search_grid
from ..model.exact.loops import SisoStack
from ..model.search import peak_search
from .modes import growth_rates
from .rigid import RIGID_TOL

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


METHOD = (
    "exact over frequency at each speed: peaks by the two-step Hamiltonian method (relative "
    "tolerance 2e-9), gain crossovers as imaginary Hamiltonian eigenvalues, phase crossovers "
    "as imaginary zeros of L(s) - L(-s), gain margins from the unstable count between the "
    "loop gains where a pole reaches the boundary"
)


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
        Nearest of the two sides (dB), and the destabilizing gain factors above / below 1.
    gain_margin_down_db, gain_margin_up_db : ndarray (S, 4) or None
        The two sides (dB, >= 0; inf when there is none).
    gain_down_omega, gain_up_omega : ndarray (S, 4) or None
        Frequency (rad/s) of the closed-loop pole on the boundary at those gains (0 for a real
        pole; nan for none).
    phase_margin_deg, phase_margin_omega, delay_margin_s, delay_margin_omega : ndarray or None
        None when computed without margins.
    method : str
        What was computed (exact over frequency).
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
    gain_margin_down_db: np.ndarray | None = None
    gain_margin_up_db: np.ndarray | None = None
    gain_down_omega: np.ndarray | None = None
    gain_up_omega: np.ndarray | None = None
    delay_margin_omega: np.ndarray | None = None
    channels: tuple[str, ...] = CHANNELS
    method: str = METHOD


def loop_metrics(
    fam: ClosedLoopFamily,
    speeds: np.ndarray,
    loop: str = "sensor",
    skew: float = 0.0,
    *,
    margins: bool = True,
    disk: bool = True,
    exact: bool = True,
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
        Also the gain, phase and delay margins.
    disk : bool
        Also the disk margins (a second H-infinity norm unless ``skew`` is 1); 0 when False.
    exact : bool
        False: the peaks from the search grid and its refinement alone (a lower bound, used to
        rank the points of a search, never as a verdict); needs ``margins=False``.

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
    if not exact and margins:
        raise InputError("exact", "the grid-only peaks (exact=False) need margins=False")
    speeds = np.atleast_1d(np.asarray(speeds, float))
    S, J = speeds.size, len(CHANNELS)
    A = fam.A_stack(speeds)
    e = eigen(A)
    growth = growth_rates(fam, e.lam, e.V)
    stable = growth <= 0
    T = fam.scale
    ii, oo = fam.input_index(list(ins)), fam.output_index(list(outs))
    Bf = fam.B_stack(speeds)  # affine, banded (notch) or rebuilt per speed (sampled)
    Bb = Bf[:, :, ii] / T[None, :, None]
    Cb, Db = fam.outputs_at(speeds, oo, ii)
    res = factorize(A, Bb, Cb, Db, fam.dt, eig=e)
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
            gain_margin_down_db=np.zeros((S, J)),
            gain_margin_up_db=np.zeros((S, J)),
            gain_down_omega=nan.copy(),
            gain_up_omega=nan.copy(),
            delay_margin_omega=nan.copy(),
        )
    ks = np.flatnonzero(stable)
    if ks.size:
        stack = (A, Bb, Cb, Db)
        images = fam.channel_images
        reps = np.array(sorted(set(images)))
        _search(
            fam.design, fam.to_s(e.lam[ks]), res, ks, reps, skew, margins, disk, out, stack, exact,
            rigid=RIGID_TOL if fam.free_base else 0.0,
        )  # fmt: skip
        for j, i in enumerate(images):  # channels equal by the rotation symmetry
            if i != j:
                for arr in out.values():
                    arr[:, j] = arr[:, i]
    method = METHOD if exact else "search: grid maximum refined by two zooms (a lower bound)"
    return LoopMetrics(speeds, loop, float(skew), stable, growth, **out, method=method)


def _search(
    design: Design, s, res, ks, reps, skew, want_margins, want_disk, out, stack, exact=True,
    rigid=0.0,
) -> None:  # fmt: skip
    """Fill ``out`` at the stable speed indices ``ks`` for the channels ``reps``: the grid
    seeds, the exact methods of :class:`amb_design.model.exact.loops.SisoStack` decide."""
    W = search_grid(design, s)  # (K, F)
    K, F = W.shape
    J = reps.size
    kk = np.repeat(ks, J)  # pair q = (speed ks[q // J], channel reps[q % J])
    jj = np.tile(reps, K)
    Wp = np.repeat(W, J, axis=0)  # (Q, F)
    Sq = res.entries(kk, jj, jj)  # exact S_c at any frequency

    def evaluate(rows, w):
        return res.entries(kk[rows], jj[rows], jj[rows])(np.asarray(w, float))

    A, B, C, D = stack
    if C.ndim == 3:  # per speed (a speed-dependent controller feeds the outputs)
        Cq, Dq = C[kk, jj, :], D[kk, jj, jj]
    else:
        Cq, Dq = C[jj, :], D[jj, jj]
    stk = SisoStack(A[kk], B[kk, :, jj], Cq, Dq, res.dt, evaluate, rigid=rigid)
    with np.errstate(divide="ignore", invalid="ignore"):
        Sg = res.diagonal(ks, W)[:, :, reps].transpose(0, 2, 1).reshape(K * J, F)  # (Q, F)
        pk, wpk = peak_search(lambda w: np.abs(Sq(w)), Wp, np.abs(Sg))
        if exact:
            pk, wpk, _ = stk.peaks(0.0, wpk, pk)
        c = 0.5 * (skew - 1.0)
        dpk = None
        if want_disk:
            dpk = pk
            if skew != 1.0:
                dpk, wd = peak_search(lambda w: np.abs(Sq(w) + c), Wp, np.abs(Sg + c))
                if exact:
                    dpk, _, _ = stk.peaks(c, wd, dpk)
    r, col = kk, jj
    out["peak"][r, col] = pk
    out["peak_omega"][r, col] = wpk
    if dpk is not None:
        alpha = 1.0 / dpk
        out["disk_margin"][r, col] = alpha
        dg = np.array([disk_gain_phase(a, skew) for a in alpha]).reshape(-1, 2)
        out["disk_gain_margin_db"][r, col] = dg[:, 0]
        out["disk_phase_margin_deg"][r, col] = dg[:, 1]
    if want_margins:
        k_down, k_up, w_down, w_up = stk.gain_margins()
        pm, wpm, tau, wtau = stk.phase_margins()
        with np.errstate(divide="ignore"):
            down_db = np.where(k_down > 0, -20 * np.log10(np.maximum(k_down, 1e-300)), np.inf)
            up_db = np.where(np.isfinite(k_up), 20 * np.log10(k_up), np.inf)
        out["gain_margin_db"][r, col] = np.minimum(down_db, up_db)
        out["gain_margin_down_db"][r, col] = down_db + 0.0
        out["gain_margin_up_db"][r, col] = up_db
        out["gain_upper"][r, col] = k_up
        out["gain_lower"][r, col] = k_down
        out["gain_down_omega"][r, col] = w_down
        out["gain_up_omega"][r, col] = w_up
        out["phase_margin_deg"][r, col] = pm
        out["phase_margin_omega"][r, col] = wpm
        out["delay_margin_s"][r, col] = tau
        out["delay_margin_omega"][r, col] = wtau
