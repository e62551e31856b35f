"""The synchronous gates: steady-state unbalance and runout response over the speed range, and a
maneuver on top of it (``[gates]`` keys ``max_sync_displacement_fraction`` (default 0.3, on),
``max_sync_current_fraction`` and ``max_maneuver_sync_current_fraction`` (default off: the
seed's Table 1 unbalance needs 1.28 times its assumed 0.5 A range at 3000 rpm)).

The maxima over the speed range are searched on a grid of ``SYNC_SPEEDS`` speeds and refined
(bounded Brent) between the grid neighbours of the worst one: the response is smooth in speed
where the loop is stable, but a search is a lower bound on the maximum, and the gate says so.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from ..design import CHANNELS, RPM, Design
from .results import GateResult, gate

__all__ = ["SYNC_SPEEDS", "synchronous_gates"]

#: Grid of the synchronous gates over the speed range.
SYNC_SPEEDS = 201


def _worst(design: Design, metric: str):
    """(value, speed) of the largest ``metric`` over the speed range: grid, then refinement."""
    from ..analysis.synchronous import sync_response

    sp = design.speed
    grid = np.union1d(np.linspace(sp.min, sp.max, SYNC_SPEEDS), [sp.nominal])
    r = sync_response(design, grid)

    def value(resp):
        if metric == "displacement":
            return resp.displacement_peak
        return resp.current_peak.max(axis=1)

    v = value(r)
    k = int(np.argmax(v))
    best, w_best = float(v[k]), float(grid[k])
    if np.isfinite(best) and 0 < k < grid.size - 1:
        res = minimize_scalar(
            lambda w: -float(value(sync_response(design, [w]))[0]),
            bounds=(float(grid[k - 1]), float(grid[k + 1])),
            method="bounded",
            options={"xatol": 1e-6 * (sp.max - sp.min)},
        )
        if -res.fun > best:
            best, w_best = float(-res.fun), float(res.x)
    return best, w_best, r


def synchronous_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    """The synchronous gates of ``design.gates`` (see the module docstring)."""
    from ..maneuver.limits import current_limit

    g = design.gates
    keys = (
        g.max_sync_displacement_fraction,
        g.max_sync_current_fraction,
        g.max_maneuver_sync_current_fraction,
    )
    if all(k is None for k in keys):
        return [], ["synchronous gates disabled in [gates]"]
    out: list[GateResult] = []
    notes = []
    what = f"grid of {SYNC_SPEEDS} speeds, worst refined: a lower bound on the maximum"
    lim_a = current_limit(design)
    if g.max_sync_displacement_fraction is not None:
        x, w, _ = _worst(design, "displacement")
        out.append(
            gate(
                "sync_displacement",
                float(x / design.bearings.clearance),
                "<=",
                float(g.max_sync_displacement_fraction),
                "of clearance",
                where=f"{w / RPM:.0f} rpm (ISO 14839-2, larger of sensor and bearing planes)",
                detail=(
                    f"{x * 1e6:.1f} um of {design.bearings.clearance * 1e6:.0f} um; {what}"
                    if math.isfinite(x)
                    else f"unstable at {w / RPM:.0f} rpm: no steady 1X orbit; {what}"
                ),
            )
        )
    if g.max_sync_current_fraction is not None:
        i, w, r = _worst(design, "current")
        k = int(np.argmin(np.abs(r.speeds - w)))
        from ..model.ties import argworst

        ch = CHANNELS[argworst(r.current_peak[k])] if np.isfinite(i) else "?"
        out.append(
            gate(
                "sync_current",
                float(i / lim_a) if lim_a > 0 else math.inf,
                "<=",
                float(g.max_sync_current_fraction),
                "of linear range",
                where=f"channel {ch}, {w / RPM:.0f} rpm",
                detail=(
                    f"{i:.3f} A of {lim_a:.3f} A; {what}"
                    if math.isfinite(i)
                    else f"unstable at {w / RPM:.0f} rpm: no steady 1X current; {what}"
                ),
            )
        )
    if g.max_maneuver_sync_current_fraction is not None:
        from ..analysis.synchronous import maneuver_plus_synchronous

        for name in g.maneuvers:
            m = maneuver_plus_synchronous(design, name)
            out.append(
                gate(
                    f"maneuver_{name}_plus_sync_current",
                    float(m["fraction"]),
                    "<=",
                    float(g.max_maneuver_sync_current_fraction),
                    "of linear range",
                    where=f"{m['channel']}, {m['speed_rpm']:.0f} rpm",
                    detail=f"|i_sync| {m['sync_a']:.3f} A + max |i_maneuver| "
                    f"{m['maneuver_a']:.3f} A (exact peak when the 1X phase is free)",
                )
            )
    return out, notes
