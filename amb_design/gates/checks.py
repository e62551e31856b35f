"""The gate groups: stability, sensitivity zone, margins, damping, maneuvers, feedforward."""

from __future__ import annotations

import math

from ..design import RPM, Design
from .core import ZONES, GateResult, gate

__all__ = ["GROUPS"]


def _analysis(design: Design) -> dict:
    from ..analysis import analyze

    return analyze(design).to_dict()


_CACHE: dict = {}


def _cached_analysis(design: Design) -> dict:
    key = (id(design), design.sha256)
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = _analysis(design)
    return _CACHE[key]


def stability_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    out, notes = [], []
    if not g.stable:
        return out, ["gate 'stable' disabled in [gates]"]
    a = _cached_analysis(design)
    st = a["stability"]
    fu = st.get("first_unstable_speed_rpm")
    out.append(
        gate(
            "stable_over_speed_range",
            "stable" if st["stable"] else "unstable",
            "==",
            "stable",
            where=(
                f"first unstable at {fu:.0f} rpm"
                if fu is not None
                else f"{design.speed.min_rpm:.0f}-{design.speed.max_rpm:.0f} rpm"
            ),
        )
    )
    if design.uncertainty:
        from ..analysis import worst_case

        wc = worst_case(design).to_dict()
        out.append(
            gate(
                "stable_over_uncertainty_box",
                "stable" if wc.get("stable", False) else "unstable",
                "==",
                "stable",
                where=str(wc.get("worst_params", "")),
                detail=f"checked on {wc.get('n_checked', 0)} samples",
            )
        )
    return out, notes


def sensitivity_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    a = _cached_analysis(design)
    w = a["sensitivity"]["worst"]
    limit = design.gates.max_zone
    res = GateResult(
        "sensitivity_zone",
        ZONES.index(w["zone"]) <= ZONES.index(limit),
        w["zone"],
        limit,
        "<=",
        where=(f"channel {w.get('channel', '?')}, {w['freq_hz']:.0f} Hz, {w['speed_rpm']:.0f} rpm"),
        detail=f"|S| = {w['peak']:.3f} ({w['peak_db']:.2f} dB)",
    )
    return [res], []


def margin_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    a = _cached_analysis(design)
    mg = a["margins"]
    out = []
    for key, lim, unit in (
        ("gain_margin_db", g.min_gain_margin_db, "dB"),
        ("phase_margin_deg", g.min_phase_margin_deg, "deg"),
        ("disk_margin", g.min_disk_margin, ""),
    ):
        if lim is None:
            continue
        vals = {ch: (v.get(key) if v.get(key) is not None else math.inf) for ch, v in mg.items()}
        ch = min(vals, key=vals.get)
        where = f"channel {ch}"
        if "speed_rpm" in mg[ch]:
            where += f", {mg[ch]['speed_rpm']:.0f} rpm"
        out.append(gate(f"min_{key}", float(vals[ch]), ">=", float(lim), unit, where))
    if g.min_damping_ratio is not None:
        st = a["stability"]
        where = ""
        modes = a.get("modes", [])
        if modes:
            m = min(modes, key=lambda r: r["damping_ratio"])
            where = f"{m['freq_hz']:.1f} Hz {m['whirl']} mode, {m['speed_rpm']:.0f} rpm"
        out.append(
            gate(
                "min_damping_ratio",
                float(st["min_damping_ratio"]),
                ">=",
                float(g.min_damping_ratio),
                where=where,
            )
        )
    return out, []


def maneuver_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    if g.max_displacement_fraction is None and g.max_current_fraction is None:
        return [], ["maneuver gates disabled in [gates]"]
    from ..maneuver import maneuver_peaks

    out = []
    notes = []
    for name in g.maneuvers:
        peaks = maneuver_peaks(design, name)  # worst over the speed range
        if g.max_displacement_fraction is not None:
            frac = peaks["peak_bearing_displacement"] / design.bearings.clearance
            out.append(
                gate(
                    f"maneuver_{name}_displacement",
                    float(frac),
                    "<=",
                    float(g.max_displacement_fraction),
                    "of clearance",
                    where=(
                        f"{peaks['displacement_channel']}, t = {peaks['displacement_time']:.2f} s, "
                        f"{peaks['speed'] / RPM:.0f} rpm"
                    ),
                    detail=f"{peaks['peak_bearing_displacement'] * 1e6:.1f} um of "
                    f"{design.bearings.clearance * 1e6:.0f} um",
                )
            )
        if g.max_current_fraction is not None:
            frac = peaks["peak_coil_current"] / design.bearings.max_current
            out.append(
                gate(
                    f"maneuver_{name}_current",
                    float(frac),
                    "<=",
                    float(g.max_current_fraction),
                    "of max current",
                    where=(
                        f"{peaks['current_channel']}, t = {peaks['current_time']:.2f} s, "
                        f"{peaks['speed'] / RPM:.0f} rpm"
                    ),
                    detail=f"{peaks['peak_coil_current']:.3f} A of "
                    f"{design.bearings.max_current:.3f} A",
                )
            )
    return out, notes


def feedforward_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    lim = design.gates.max_ff_worst_tilt_deg
    if lim is None:
        return [], []
    from ..feedforward import robust_lambda

    r = robust_lambda(design).to_dict()
    return [
        gate(
            "feedforward_worst_case_tilt",
            float(r["certified_worst_deg"]),
            "<=",
            float(lim),
            "deg",
            where=f"lambda = {r['lambda']:.3f}",
            detail=f"certified on {r.get('n_certify', '?')} scenarios",
        )
    ], []


GROUPS = [
    ("stability", stability_gates),
    ("sensitivity", sensitivity_gates),
    ("margins", margin_gates),
    ("maneuvers", maneuver_gates),
    ("feedforward", feedforward_gates),
]
