"""The gate groups: stability, sensitivity zone, margins, damping, maneuvers, feedforward."""

from __future__ import annotations

import itertools
import math

import numpy as np

from ..design import RPM, Design
from .results import ZONES, GateResult, gate

__all__ = ["GROUPS"]


#: Speeds of the gate analysis: the library's speed grid over the design's range (both ends
#: exact). The frequencies are the library's: every peak and crossing is searched on the
#: design's search grid (amb_design.model.search_grid) and refined, as in the report and the
#: analysis; the plotting grid below only carries the multiloop bounds, which no gate reads.
GATE_SPEEDS = 21
GATE_PLOT_FREQS = 200
BOX_SAMPLES = 16


def _analysis(design: Design):
    from ..analysis import analyze
    from ..model import frequency_grid, speed_grid

    return analyze(
        design,
        speeds=speed_grid(design, GATE_SPEEDS),
        freqs=frequency_grid(design, GATE_PLOT_FREQS),
        input_loops=False,
        worst_case_check=False,
    )


_CACHE: dict = {}


def _cached_analysis(design: Design) -> dict:
    key = (design.name, design.sha256, id(design))
    if key not in _CACHE:
        _CACHE.clear()
        r = _analysis(design)
        _CACHE[key] = (r, r.to_dict())
    return _CACHE[key][1]


def _box_points(box: dict, n: int, seed: int = 0) -> list[dict]:
    """Nominal, every vertex (up to 2^8) and ``n`` seeded random points of the box."""
    names = sorted(box)
    lo = np.array([box[k][0] for k in names])
    hi = np.array([box[k][1] for k in names])
    pts = [dict(zip(names, (lo + hi) / 2, strict=True))]
    if len(names) <= 8:
        for corner in itertools.product(*[(0, 1)] * len(names)):
            pts.append(
                {
                    k: (hi[i] if c else lo[i])
                    for i, (k, c) in enumerate(zip(names, corner, strict=True))
                }
            )
    rng = np.random.default_rng(seed)
    for u in rng.random((n, len(names))):
        pts.append(dict(zip(names, lo + u * (hi - lo), strict=True)))
    return pts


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
            detail=f"max real part {st['max_real_part']:.3g} 1/s",
        )
    )
    if design.uncertainty:
        from ..analysis import max_growth
        from ..model import closed_loop_family, speed_grid

        speeds = speed_grid(design, GATE_SPEEDS)
        worst, worst_p = -np.inf, None
        pts = _box_points(dict(design.uncertainty), BOX_SAMPLES)
        for p in pts:
            gr = float(np.max(max_growth(closed_loop_family(design.with_params(p)), speeds)))
            if gr > worst:
                worst, worst_p = gr, p
        out.append(
            gate(
                "stable_over_uncertainty_box",
                "stable" if worst < 0 else "unstable",
                "==",
                "stable",
                where="worst at " + ", ".join(f"{k}={v:.4g}" for k, v in worst_p.items()),
                detail=f"max real part {worst:.3g} 1/s over {len(pts)} points x "
                f"{len(speeds)} speeds",
            )
        )
    return out, notes


def _unstable(design: Design) -> bool:
    return not _cached_analysis(design)["stability"]["stable"]


def _unstable_fail(name: str, limit, op: str, unit: str = "") -> GateResult:
    return GateResult(name, False, "unstable", limit, op, unit, detail="closed loop unstable")


def _num(x, spec: str = ".0f") -> str:
    return "?" if x is None else format(x, spec)


def sensitivity_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    limit = design.gates.max_zone
    if _unstable(design):
        return [_unstable_fail("sensitivity_zone", limit, "<=")], []
    w = _cached_analysis(design)["sensitivity"]["worst"]
    res = GateResult(
        "sensitivity_zone",
        ZONES.index(w["zone"]) <= ZONES.index(limit),
        w["zone"],
        limit,
        "<=",
        where=(
            f"channel {w.get('channel', '?')}, {_num(w['freq_hz'])} Hz, {_num(w['speed_rpm'])} rpm"
        ),
        detail=f"|S| = {w['peak']:.3f} ({w['peak_db']:.2f} dB)",
    )
    return [res], []


def margin_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    a = _cached_analysis(design)
    mg = a["margins"]["channels"]
    out = []
    if _unstable(design):
        for key, lim, unit in (
            ("gain_margin_db", g.min_gain_margin_db, "dB"),
            ("phase_margin_deg", g.min_phase_margin_deg, "deg"),
            ("disk_margin", g.min_disk_margin, ""),
            ("damping_ratio", g.min_damping_ratio, ""),
        ):
            if lim is not None:
                out.append(_unstable_fail(f"min_{key}", lim, ">=", unit))
        return out, []
    for key, lim, unit in (
        ("gain_margin_db", g.min_gain_margin_db, "dB"),
        ("phase_margin_deg", g.min_phase_margin_deg, "deg"),
        ("disk_margin", g.min_disk_margin, ""),
    ):
        if lim is None:
            continue
        vals = {ch: (v[key] if v.get(key) is not None else math.inf) for ch, v in mg.items()}
        from ..model.ties import worst_key  # (lazy: the gates refuse bad input before SciPy)

        ch = worst_key(vals, largest=False)  # ties: first in CHANNELS order
        where = f"channel {ch} (loop broken at the sensor)"
        spd = mg[ch].get(key.rsplit("_", 1)[0] + "_speed_rpm") or mg[ch].get(
            key.replace("_db", "").replace("_deg", "") + "_speed_rpm"
        )
        if spd is not None:
            where += f", {spd:.0f} rpm"
        out.append(gate(f"min_{key}", float(vals[ch]), ">=", float(lim), unit, where))
    if g.min_damping_ratio is not None:
        st = a["stability"]
        where = ""
        modes = a.get("modes", [])
        if modes:
            from ..model.ties import worst_key

            m = worst_key(modes, key=lambda r: r["damping_ratio"], largest=False)
            where = f"{m['label']} mode {m['freq_hz']:.1f} Hz, {m['speed_rpm']:.0f} rpm"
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


def _axes(design: Design) -> tuple[str, ...]:
    """One axis suffices for an x/y-symmetric design (the model's rotation symmetry)."""
    ki, kh, ch = design.bearings.Ki, design.bearings.Kh, design.controller.channels
    sym = ki[0] == ki[2] and ki[1] == ki[3] and kh[0] == kh[2] and kh[1] == kh[3]
    sym = sym and ch[0] == ch[2] and ch[1] == ch[3]
    sym = sym and design.base.pivot_offset == (0.0, 0.0, 0.0)
    return ("x",) if sym else ("x", "y")


def maneuver_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    if g.max_displacement_fraction is None and g.max_current_fraction is None:
        return [], ["maneuver gates disabled in [gates]"]
    from ..maneuver import maneuver_peaks

    out = []
    notes = []
    if _unstable(design):
        for name in g.maneuvers:
            if g.max_displacement_fraction is not None:
                out.append(
                    _unstable_fail(
                        f"maneuver_{name}_displacement", g.max_displacement_fraction, "<="
                    )
                )
            if g.max_current_fraction is not None:
                out.append(_unstable_fail(f"maneuver_{name}_current", g.max_current_fraction, "<="))
        return out, ["maneuvers not simulated: the closed loop is unstable"]
    for name in g.maneuvers:
        # gyroscopic torque grows with speed: the nominal and the top speed govern
        speeds = sorted({design.speed.nominal, design.speed.max})
        # the default step (maneuver.default_dt): Ts for a sampled design, else 40 samples per
        # period of the fastest lightly damped mode, so sampled peaks are within 0.3 %
        peaks = maneuver_peaks(design, name, speeds=speeds, axes=_axes(design))
        if g.max_displacement_fraction is not None:
            frac = peaks["peak_bearing_displacement_m"] / design.bearings.clearance
            out.append(
                gate(
                    f"maneuver_{name}_displacement",
                    float(frac),
                    "<=",
                    float(g.max_displacement_fraction),
                    "of clearance",
                    where=(
                        f"{peaks['displacement_channel']}, "
                        f"t = {peaks['displacement_time_s']:.2f} s, "
                        f"{peaks['speed_rad_s'] / RPM:.0f} rpm"
                    ),
                    detail=f"{peaks['peak_bearing_displacement_m'] * 1e6:.1f} um of "
                    f"{design.bearings.clearance * 1e6:.0f} um",
                )
            )
        if g.max_current_fraction is not None:
            from ..maneuver import current_limit

            lim_a = current_limit(design)
            ctrl = peaks["peak_coil_current_a"] - design.bearings.bias_current
            out.append(
                gate(
                    f"maneuver_{name}_current",
                    float(ctrl / lim_a) if lim_a > 0 else math.inf,
                    "<=",
                    float(g.max_current_fraction),
                    "of linear range",
                    where=(
                        f"{peaks['current_channel']}, t = {peaks['current_time_s']:.2f} s, "
                        f"{peaks['current_speed_rad_s'] / RPM:.0f} rpm"
                    ),
                    detail=f"control {ctrl:.3f} A of {lim_a:.3f} A = min(bias, max - bias): "
                    f"coils {design.bearings.bias_current - ctrl:.3f} to "
                    f"{design.bearings.bias_current + ctrl:.3f} A in [0, "
                    f"{design.bearings.max_current:.3f}] A",
                )
            )
    return out, notes


def feedforward_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    lim = design.gates.max_ff_worst_tilt_deg
    if lim is None:
        return [], []
    from ..feedforward import robust_lambda
    from ..maneuver import maneuver_A

    if _unstable(design):
        return [_unstable_fail("feedforward_worst_case_tilt", lim, "<=", "deg")], []
    n = design.feedforward.n_certify
    r = robust_lambda(design, maneuver_A("x"), certify_n=n).to_dict()
    cert = r["certification"]
    return [
        gate(
            "feedforward_worst_case_tilt",
            float(cert["worst_peak_tilt_deg"]),
            "<=",
            float(lim),
            "deg",
            where=f"robust lambda = {r['lambda']:.4f}, maneuver A about x, nominal speed",
            detail=f"certified on {cert['n']} fresh scenarios; optimized over {r['n_scenarios']}",
        )
    ], []


GROUPS = [
    ("stability", stability_gates),
    ("sensitivity", sensitivity_gates),
    ("margins", margin_gates),
    ("maneuvers", maneuver_gates),
    ("feedforward", feedforward_gates),
]
