"""The worst of each per-speed number over the speed range: the grid of speeds, then a local
refinement of the worst one.

Every per-speed number of :func:`~amb_design.analysis.loopmetrics.loop_metrics` is exact over
frequency. Over speed there is no such theorem to use for a peak or a margin (the speed
certificate covers stability only), so the worst over the continuous range is SEARCHED:

1. the worst of the grid speeds (and its channel);
2. a bounded maximization of the exact per-speed number of that channel between the grid
   neighbours of the worst speed: two zooms of :data:`ZOOM` interior speeds (batched: one
   engine call per zoom, shared by the numbers whose worst is in the same bracket).

The value found is attained at a speed of the range: for a peak it is a LOWER bound on the
supremum over the continuous range, for a margin an UPPER bound on its infimum (a
counterexample: a limit it violates is violated for certain). What was tried for an upper
bound on the peak over speed: the peak as a function of speed is the H-infinity norm of an LFT
in the speed (the gyroscopic terms ``W A1``, rank 2 to 4), so a structured small-gain bound
with a constant scaling over a speed interval ``|W - Wc| <= h`` is sound; but with a constant
scaling it only approaches the true value like ``sqrt(h)``, so a useful bound (1e-3) needs
~1e5 intervals over the seed's range - far beyond the 5 s a gate run may take. Not done.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._repr import short_repr
from ..design import RPM
from ..model import ClosedLoopFamily, argworst
from .loopmetrics import LoopMetrics, loop_metrics

__all__ = ["QUANTITIES", "OverSpeed", "SpeedWorst", "worst_over_speed"]

#: Per-speed numbers refined over speed: key -> (label, "max" or "min", unit, frequency key).
QUANTITIES = {
    "peak": ("peak |S|", "max", "", "peak_omega"),
    "disk_margin": ("disk margin", "min", "", None),
    "gain_margin_down_db": ("gain margin, gain decrease", "min", "dB", "gain_down_omega"),
    "gain_margin_up_db": ("gain margin, gain increase", "min", "dB", "gain_up_omega"),
    "phase_margin_deg": ("phase margin", "min", "deg", "phase_margin_omega"),
    "delay_margin_s": ("delay margin", "min", "s", "delay_margin_omega"),
}
#: Interior speeds of each zoom of the refinement (two zooms).
ZOOM = 6


@dataclass(frozen=True)
class SpeedWorst:
    """The worst of one per-speed number over the speed range (see the module).

    Attributes
    ----------
    quantity : str
        Key of the number in :class:`~amb_design.analysis.LoopMetrics` (e.g. ``"peak"``).
    label, unit : str
    worst : str
        ``"max"`` (a peak) or ``"min"`` (a margin).
    value : float
        The worst found (inf for a peak / 0 for a margin where the loop is unstable).
    speed : float
        Where (rad/s).
    channel : str
    frequency : float
        Where over frequency (rad/s; nan when not defined).
    grid_value, grid_speed : float
        The worst of the grid speeds and its speed (rad/s).
    n_speeds : int
        Grid speeds.
    refined : bool
        The refinement found a worse value off the grid.
    unstable : bool
        The loop is unstable at ``speed``: the number is not defined there.
    """

    quantity: str
    label: str
    unit: str
    worst: str
    value: float
    speed: float
    channel: str
    frequency: float
    grid_value: float
    grid_speed: float
    n_speeds: int
    refined: bool
    unstable: bool

    @property
    def bound(self) -> str:
        """What the value is over the continuous speed range."""
        side = (
            "lower bound on the largest" if self.worst == "max" else "upper bound on the smallest"
        )
        return (
            f"exact over frequency; over speed searched ({self.n_speeds} grid speeds, the worst "
            f"refined between its neighbours): a {side} value over the continuous range"
        )

    @property
    def where(self) -> str:
        """Channel, speed (rpm) and frequency (Hz) of the worst value."""
        s = f"channel {self.channel}, {self.speed / RPM:.6g} rpm"
        if np.isfinite(self.frequency):
            s += f", {self.frequency / (2 * np.pi):.4g} Hz"
        return s


@short_repr
@dataclass(frozen=True)
class OverSpeed:
    """The worst of every per-speed number over the speed range (see :func:`worst_over_speed`).

    Attributes
    ----------
    loop : str
        Where the loops are broken (``"sensor"`` or ``"input"``).
    items : dict of str to SpeedWorst
        By quantity key (:data:`QUANTITIES`).
    """

    loop: str
    items: dict

    def __getitem__(self, key: str) -> SpeedWorst:
        return self.items[key]

    def __contains__(self, key: str) -> bool:
        return key in self.items

    @property
    def peak(self) -> SpeedWorst:
        """The largest |S|."""
        return self.items["peak"]


def _worst_index(vals: np.ndarray, worst: str, key: str, tie_rule: bool = True):
    """(speed index, channel index) of the worst value. With ``tie_rule`` the location is
    picked by :mod:`amb_design.model.ties` (the first speed, then the first channel, among
    values within 1e-9 of the worst: where it is does not flip between machines), else the
    exact extreme (whose value is reported: the views agree to the last bit)."""
    v = np.abs(vals) if key == "phase_margin_deg" else vals
    if tie_rule:
        flat = argworst(v, largest=worst == "max")
    else:
        flat = int(np.argmax(v) if worst == "max" else np.argmin(v))
    return np.unravel_index(flat, v.shape)


def worst_over_speed(
    fam: ClosedLoopFamily,
    lm: LoopMetrics,
    quantities=tuple(QUANTITIES),
    refine: bool = True,
) -> OverSpeed:
    """The worst of each of ``quantities`` over the range of ``lm.speeds``, each refined by a
    bounded search of the exact per-speed number between the grid neighbours of its worst
    speed (see the module).

    The refinement is a zoom: :data:`ZOOM` equally spaced interior speeds of the bracket, then
    the same again between the neighbours of the best of them (so ``2 ZOOM`` exact evaluations
    per bracket, shared by the quantities whose worst lies in the same bracket: the seed's
    worst speeds are all its top speed).

    Parameters
    ----------
    fam : ClosedLoopFamily
    lm : LoopMetrics
        The per-speed numbers on a grid of speeds (increasing).
    quantities : sequence of str
        Keys of :data:`QUANTITIES`; the ones ``lm`` does not hold are skipped.
    refine : bool
        False: the grid worst only.

    Returns
    -------
    OverSpeed

    Examples
    --------
    >>> import numpy as np, amb_design as amb
    >>> from amb_design.analysis import loop_metrics, worst_over_speed
    >>> fam = amb.closed_loop_family(amb.load_design())
    >>> sp = np.linspace(0, 4000 * amb.RPM, 5)
    >>> w = worst_over_speed(fam, loop_metrics(fam, sp), ["peak"])
    >>> round(w.peak.value, 4), round(w.peak.speed / amb.RPM)
    (2.4598, 4000)
    """
    speeds = np.asarray(lm.speeds, float)
    keys = [q for q in quantities if q in QUANTITIES and getattr(lm, q, None) is not None]
    margins = any(q not in ("peak", "disk_margin") for q in keys)
    disk = "disk_margin" in keys or margins
    # the grid worst of each quantity
    grid = {}
    for key in keys:
        _, worst, _, fkey = QUANTITIES[key]
        vals = np.asarray(getattr(lm, key), float)
        k, j = _worst_index(vals, worst, key)  # where: the tie rule
        kx, jx = _worst_index(vals, worst, key, tie_rule=False)  # the value: the extreme
        f = float(getattr(lm, fkey)[k, j]) if fkey else np.nan
        grid[key] = (int(k), int(j), float(vals[kx, jx]), f)
    best = {
        q: (g[2], float(speeds[g[0]]), g[3], not bool(lm.stable[g[0]])) for q, g in grid.items()
    }
    ok = refine and speeds.size > 1 and bool(np.all(np.diff(speeds) > 0))
    if ok:
        brackets = {}
        for q, (k, _j, _, _) in grid.items():
            if lm.stable[k]:
                b = (float(speeds[max(k - 1, 0)]), float(speeds[min(k + 1, speeds.size - 1)]))
                brackets.setdefault(b, []).append(q)
        for (lo, hi), qs in brackets.items():
            for _ in range(2):
                sp = np.linspace(lo, hi, ZOOM + 2)[1:-1]
                m = loop_metrics(fam, sp, lm.loop, lm.skew, margins=margins, disk=disk)
                nxt = []
                for q in qs:
                    i, cand = _better(m, q, grid[q][1], best[q])
                    best[q] = cand
                    nxt.append(i)
                # zoom into the best of the first quantity's trial points (the others keep
                # the best they found; their brackets are the same on the seed)
                i = nxt[0]
                if i is None:
                    break
                lo, hi = (sp[i - 1] if i > 0 else lo), (sp[i + 1] if i < sp.size - 1 else hi)
    items = {}
    for key in keys:
        label, worst, unit, _ = QUANTITIES[key]
        k, j, gv, _ = grid[key]
        v, w, f, uns = best[key]
        items[key] = SpeedWorst(
            quantity=key,
            label=label,
            unit=unit,
            worst=worst,
            value=v,
            speed=w,
            channel=lm.channels[j],
            frequency=f,
            grid_value=gv,
            grid_speed=float(speeds[k]),
            n_speeds=int(speeds.size),
            refined=w != float(speeds[k]),
            unstable=uns,
        )
    return OverSpeed(lm.loop, items)


def _better(m: LoopMetrics, key: str, j: int, best):
    """(index of the worst trial speed or None, the better of it and ``best``)."""
    _, worst, _, fkey = QUANTITIES[key]
    vals = np.asarray(getattr(m, key), float)[:, j]
    cmp = np.abs(vals) if key == "phase_margin_deg" else vals
    unstable = ~np.asarray(m.stable, bool)
    if np.any(unstable):  # unstable between the grid speeds: the worst there is
        i = int(np.flatnonzero(unstable)[0])
        v = np.inf if worst == "max" else 0.0
        return i, (v, float(m.speeds[i]), np.nan, True)
    i = int(np.argmax(cmp) if worst == "max" else np.argmin(cmp))
    ref = abs(best[0]) if key == "phase_margin_deg" else best[0]
    if (cmp[i] > ref) if worst == "max" else (cmp[i] < ref):
        f = float(getattr(m, fkey)[i, j]) if fkey else np.nan
        return i, (float(vals[i]), float(m.speeds[i]), f, False)
    return i, best
