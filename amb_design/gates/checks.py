"""The gate groups: stability, sensitivity zone, margins, damping, the uncertainty box,
maneuvers, feedforward.

Every number is read from the typed results of :func:`amb_design.analysis.analyze` (the same
objects ``amb.sensitivity``, ``amb.margins``, the tuning view and the report read), never from a
``to_dict()``. Each line says what it rests on (its ``basis``):

* stability over the speed range: PROVED over the continuous range by the speed certificate
  (a continuous design), or searched (a sampled design);
* peaks and margins at a speed: exact over all frequencies (Hamiltonian and pencil methods);
  over speed: the grid of :data:`GATE_SPEEDS` speeds with the worst refined between its
  neighbours - a search, so the worst it finds is a counterexample (a FAIL is certain, a PASS
  is not proved between the speeds it evaluated);
* the multiloop disk margin: the proved lower bound at the worst speed found, with the
  counterexample's upper bound;
* over the uncertainty box: a search (vertices, a local ascent, seeded random points), every
  value exact at its parameter vector and speed: a counterexample when it fails.
"""

from __future__ import annotations

import math

import numpy as np

from ..design import RPM, Design
from .results import ZONES, GateResult, gate
from .synchronous import synchronous_gates

__all__ = ["GATE_PLOT_FREQS", "GATE_SPEEDS", "GROUPS", "gate_analysis"]


#: Speeds of the gate analysis: the library's speed grid over the design's range (both ends
#: exact); the worst of each number is then refined between grid neighbours. The frequencies
#: are all frequencies (exact methods); the plotting grid below only carries the responses and
#: the multiloop grid estimates that choose the speed of the exact multiloop bounds.
GATE_SPEEDS = 21
GATE_PLOT_FREQS = 200

_CACHE: dict = {}


def gate_analysis(design: Design):
    """The :class:`~amb_design.analysis.AnalysisResult` the gates read (memoized for the
    design object): :data:`GATE_SPEEDS` speeds, the worst case over the box when there is one."""
    key = (design.sha256, id(design))
    hit = _CACHE.get("key")
    if hit is not None and hit[0] == key and hit[1] is design:
        return hit[2]
    from ..analysis import analyze
    from ..model import frequency_grid, speed_grid

    r = analyze(
        design,
        speeds=speed_grid(design, GATE_SPEEDS),
        freqs=frequency_grid(design, GATE_PLOT_FREQS),
        input_loops=False,
        worst_case_check=bool(design.uncertainty),
    )
    _CACHE["key"] = (key, design, r)
    return r


def _unstable(design: Design) -> bool:
    return not gate_analysis(design).stable


def _unstable_speeds(design: Design, speeds) -> list[float]:
    """The ``speeds`` (rad/s) at which the closed loop has a growing mode (its eigenvalues
    there; rigid-body modes of a free base set aside). A gate evaluated at given speeds is
    defined at the others even when the loop is unstable elsewhere in the range."""
    if not _unstable(design):
        return []
    from ..analysis import max_growth
    from ..model import closed_loop_family

    w = np.asarray(sorted(speeds), float)
    g = max_growth(closed_loop_family(design), w)
    return [float(x) for x, gx in zip(w, g, strict=True) if not gx < 0]


def _unstable_at_note(bad: list[float]) -> str:
    return (
        f"closed loop unstable at {', '.join(_rpm(w) for w in bad)}: not simulated there (its "
        "response grows without bound), so the gate fails; the value is the stable speeds'"
    )


def _fail_for(res: GateResult, bad: list[float]) -> GateResult:
    """``res`` failed because the loop is unstable at the speeds ``bad`` of the gate."""
    if not bad:
        return res
    note = _unstable_at_note(bad)
    return GateResult(
        res.name, False, res.measured, res.limit, res.op, res.unit, res.where,
        f"{res.detail}; {note}" if res.detail else note, res.basis, res.group,
    )  # fmt: skip


def _unstable_fail(
    name: str, limit, op: str, unit: str = "", group="nominal", where=""
) -> GateResult:
    return GateResult(
        name,
        False,
        "unstable",
        limit,
        op,
        unit,
        where=where,
        detail="closed loop unstable: not defined",
        group=group,
    )


def _defaults(design: Design) -> dict:
    """The default limits (what zone A implies; ``Gates`` documents them)."""
    from ..design import zone_margins

    return zone_margins(design.limits.sensitivity_zones[0])


def _looser(res: GateResult, default) -> GateResult:
    """Note on a passing gate whose limit the design file loosened below the default, when
    the default is not met."""
    if default is None or not res.passed or isinstance(res.measured, str):
        return res
    met = res.measured >= default if res.op == ">=" else res.measured <= default
    if met:
        return res
    note = f"the design file's limit; the default {default:.4g} is not met"
    detail = f"{res.detail}; {note}" if res.detail else note
    return GateResult(
        res.name, res.passed, res.measured, res.limit, res.op, res.unit, res.where, detail,
        res.basis, res.group,
    )  # fmt: skip


def _rpm(w: float) -> str:
    return f"{w / RPM:.6g} rpm"


def _over_speed_basis(n: int) -> str:
    return f"exact over frequency; searched over speed: {n} speeds + refinement"


# --------------------------------------------------------------------------------------------
def stability_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    if not g.stable:
        return [], ["gate 'stable' disabled in [gates]"]
    a = gate_analysis(design)
    st = a.stability
    notes = []
    if st.stable:
        where = f"{st.speed_min / RPM:.0f}-{st.speed_max / RPM:.0f} rpm"
        n = st.crossing_speeds.size
        detail = f"largest real part {st.max_growth:.3g} 1/s" + (
            f"; {n} touch(es) of the axis" if n else ""
        )
    else:
        iv = st.unstable_intervals
        where = (
            ", ".join(f"{lo / RPM:.6g}-{hi / RPM:.6g} rpm" for lo, hi, _ in iv)
            if iv
            else f"first unstable at {_rpm(st.first_unstable_speed)}"
        )
        detail = (
            f"growth {st.max_growth:.3g} 1/s at {_rpm(st.worst_speed)}, "
            f"{st.worst_frequency / (2 * np.pi):.4g} Hz"
        )
    if st.n_rigid:
        free = design.base.model == "coupled" and design.base.attitude_bandwidth == 0.0
        what = "rigid-body mode(s) of the free base" if free else "mode(s)"
        detail += f"; {st.n_rigid} {what} at zero at every speed set aside"
    if st.nutation is not None:
        notes.append(st.nutation.statement)
        if not st.stable and st.nutation.unstable:
            detail += "; the whole-spacecraft nutation grows"
    basis = (
        "PROVED over the continuous speed range (speed certificate)"
        if st.proved
        else "searched: dense speed grid + refinement (a lower bound on the instability)"
    )
    out = [
        gate(
            "stable_over_speed_range",
            "stable" if st.stable else "unstable",
            "==",
            "stable",
            where=where,
            detail=detail,
            basis=basis,
        )
    ]
    if not a.campbell.stable and st.stable:  # cannot happen for a certificate; a search can
        notes.append("a grid speed of the Campbell sweep is unstable although the search is not")
    return out, notes


def sensitivity_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    limit = design.gates.max_zone
    a = gate_analysis(design)
    if _unstable(design):
        return [_unstable_fail("sensitivity_zone", limit, "<=")], []
    w = a.over_speed.peak
    zone = _zone(design, w.value)
    res = gate(
        "sensitivity_zone",
        zone,
        "<=",
        limit,
        where=w.where,
        detail=f"|S| = {w.value:.4f} ({20 * math.log10(w.value):.2f} dB)",
        basis=_over_speed_basis(w.n_speeds),
    )
    return [_zone_pass(res, zone, limit)], []


def _zone(design: Design, peak: float) -> str:
    from ..analysis import iso_zone

    return iso_zone(peak, design.limits.sensitivity_zones)


def _zone_pass(res: GateResult, zone: str, limit: str) -> GateResult:
    ok = ZONES.index(zone) <= ZONES.index(limit)
    return GateResult(
        res.name, ok, zone, limit, "<=", "", res.where, res.detail, res.basis, res.group
    )


#: (gate name, analysis quantity, unit) of the loop-at-a-time margin gates.
MARGINS = (
    ("min_gain_margin_down_db", "gain_margin_down_db", "dB"),
    ("min_gain_margin_up_db", "gain_margin_up_db", "dB"),
    ("min_phase_margin_deg", "phase_margin_deg", "deg"),
    ("min_disk_margin", "disk_margin", ""),
)


def margin_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    a = gate_analysis(design)
    out = []
    unstable = _unstable(design)
    for name, q, unit in MARGINS:
        lim = getattr(g, name)
        if lim is None:
            continue
        if unstable:
            out.append(_unstable_fail(name, lim, ">=", unit))
            continue
        w = a.over_speed[q]
        val = abs(w.value) if q == "phase_margin_deg" else w.value
        detail = ""
        if q.startswith("gain_margin"):
            k = 10 ** (-val / 20) if q.endswith("down_db") else 10 ** (val / 20)
            detail = f"loop gain x{k:.4g} puts a closed-loop pole on the axis"
        res = gate(
            name,
            float(val),
            ">=",
            float(lim),
            unit,
            w.where + " (loop broken at the sensor)",
            detail,
            _over_speed_basis(w.n_speeds),
        )
        out.append(_looser(res, _defaults(design).get(name)))
    lim = g.min_multiloop_disk_margin
    if lim is not None:
        ml = a.margins.multiloop
        if unstable or ml is None:
            out.append(_unstable_fail("min_multiloop_disk_margin", lim, ">="))
        else:
            res = _multiloop_gate(
                "min_multiloop_disk_margin",
                ml.alpha_lower,
                ml.alpha_upper,
                ml.speed,
                ml.frequency_upper,
                lim,
                ml.n_speeds,
                "nominal",
            )
            out.append(_looser(res, _defaults(design)["min_multiloop_disk_margin"]))
    if g.min_damping_ratio is not None:
        if unstable:
            out.append(_unstable_fail("min_damping_ratio", g.min_damping_ratio, ">="))
        else:
            c = a.campbell
            from ..model.ties import argworst  # (lazy: the gates refuse bad input first)

            k = argworst(c.min_damping, largest=False)  # ties: the first speed
            zeta = float(c.min_damping[k])
            where = f"{c.speeds[k] / RPM:.0f} rpm"
            if c.labels:
                j = argworst(c.damping_ratio[k], largest=False)
                if abs(c.damping_ratio[k, j] - zeta) <= 1e-12 * max(abs(zeta), 1.0):
                    where = f"{c.labels[j]} mode {c.freq_hz[k, j]:.1f} Hz, " + where
            out.append(
                gate(
                    "min_damping_ratio",
                    zeta,
                    ">=",
                    float(g.min_damping_ratio),
                    where=where,
                    basis=f"eigenvalues at {c.speeds.size} grid speeds (searched over speed)",
                )
            )
    return out, []


def _multiloop_gate(name, lower, upper, speed, freq, lim, n_speeds, group, params=None):
    """Pass only when the PROVED lower bound meets the limit; a counterexample below it fails
    for certain; bounds straddling the limit fail as not proved."""
    if lower >= lim:
        detail = f"proved >= {lower:.5g} at that speed; counterexample <= {upper:.5g}"
    elif upper < lim:
        detail = f"a destabilizing perturbation of size {upper:.5g} < limit: fails for certain"
    else:
        detail = f"bounds [{lower:.5g}, {upper:.5g}] straddle the limit: not proved"
    where = (
        f"{params}; " if params else ""
    ) + f"{speed / RPM:.6g} rpm, {freq / (2 * np.pi):.4g} Hz"
    basis = "proved at that speed over frequency; " + (
        "searched over the box at the speed of its smallest disk margin"
        if group == "box"
        else f"searched over speed ({n_speeds} speeds)"
    )
    return GateResult(
        name, bool(lower >= lim), float(lower), float(lim), ">=", "", where, detail, basis, group
    )


# --------------------------------------------------------------------------------------------
def box_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    if not design.uncertainty:
        return [], []
    gb = design.gates.box
    a = gate_analysis(design)
    wc = a.worst_case
    out = []
    if wc is None:  # the nominal loop is unstable: the box is not searched
        names = [("stable_over_uncertainty_box", "stable", "==", "")] * bool(gb.stable)
        names += [("sensitivity_zone_box", gb.max_zone, "<=", "")]
        names += [(n + "_box", getattr(gb, n), ">=", u) for n, _, u in MARGINS]
        names += [("min_multiloop_disk_margin_box", gb.min_multiloop_disk_margin, ">=", "")]
        for n, lim, op, u in names:
            if lim is not None:
                r = _unstable_fail(n, lim, op, u, group="box")
                out.append(
                    GateResult(r.name, False, "unstable", lim, op, u, "",
                               "nominal closed loop unstable: box not searched", "", "box")
                )  # fmt: skip
        return out, []
    basis = (
        f"searched over the box: {wc.n_evaluations} points ({wc.n_vertices} vertices, an "
        f"ascent, {wc.n_check} random), exact at the point found"
    )
    if gb.stable:
        if wc.unstable_params is not None:
            from ..analysis.uncertainty import format_params  # as every other box line

            p = format_params(wc.unstable_params)
            out.append(
                gate(
                    "stable_over_uncertainty_box",
                    "unstable",
                    "==",
                    "stable",
                    where=f"{p}; {_rpm(wc.unstable_speed)}",
                    detail=f"growth {wc.unstable_growth:.3g} 1/s"
                    + ("; by the speed certificate" if wc.unstable_proved else ""),
                    basis=basis,
                    group="box",
                )
            )
        else:
            out.append(
                gate(
                    "stable_over_uncertainty_box",
                    "stable",
                    "==",
                    "stable",
                    where=f"{wc.n_evaluations} points",
                    detail=f"largest real part {wc.max_growth:.3g} 1/s; certified over the "
                    f"continuous speed range at {wc.n_certified} points, at the search speeds "
                    "elsewhere",
                    basis=basis,
                    group="box",
                )
            )
    items = wc.items
    unstable = wc.unstable_params is not None or not math.isfinite(wc.worst_peak)
    if "peak" in items:
        w = items["peak"]
        if unstable:
            out.append(_unstable_fail("sensitivity_zone_box", gb.max_zone, "<=", group="box"))
        else:
            zone = _zone(design, w.value)
            res = gate(
                "sensitivity_zone_box",
                zone,
                "<=",
                gb.max_zone,
                where=w.where,
                detail=f"|S| = {w.value:.4f} (nominal {w.nominal:.4f})",
                basis=basis,
                group="box",
            )
            res = _zone_pass(res, zone, gb.max_zone)
            if res.passed and zone > "A" and gb.max_zone != design.gates.max_zone:
                res = GateResult(
                    res.name, True, zone, gb.max_zone, "<=", "", res.where,
                    res.detail + f"; the design file's [gates.box] limit; zone "
                    f"{design.gates.max_zone} (the nominal limit) is not met",
                    res.basis, "box",
                )  # fmt: skip
            out.append(res)
    for name, q, unit in MARGINS:
        lim = getattr(gb, name)
        if lim is None or q not in items:
            continue
        bname = name + "_box"
        if unstable:
            out.append(_unstable_fail(bname, lim, ">=", unit, group="box"))
            continue
        w = items[q]
        val = abs(w.value) if q == "phase_margin_deg" else w.value
        nom = abs(w.nominal) if q == "phase_margin_deg" else w.nominal
        res = gate(
            bname,
            float(val),
            ">=",
            float(lim),
            unit,
            w.where,
            f"nominal {nom:.4g}{' ' + unit if unit else ''}; exact at {w.n_points} point(s)",
            basis,
            group="box",
        )
        out.append(_looser(res, _defaults(design).get(name)))
    lim = gb.min_multiloop_disk_margin
    if lim is not None and "multiloop_disk_margin" in items:
        w = items["multiloop_disk_margin"]
        from ..analysis.uncertainty import format_params

        p = format_params(w.params)
        res = _multiloop_gate(
            "min_multiloop_disk_margin_box",
            w.value,
            w.upper,
            w.speed,
            w.frequency,
            lim,
            len(wc.speeds),
            "box",
            p,
        )
        out.append(_looser(res, _defaults(design)["min_multiloop_disk_margin"]))
    elif lim is not None and unstable:
        out.append(_unstable_fail("min_multiloop_disk_margin_box", lim, ">=", group="box"))
    return out, []


# --------------------------------------------------------------------------------------------
def _axes(design: Design) -> tuple[str, ...]:
    """One axis suffices for an x/y-symmetric design (the model's rotation symmetry)."""
    from ..model import closed_loop_family

    return ("x",) if closed_loop_family(design).channel_images == (0, 1, 0, 1) else ("x", "y")


#: Most output samples a maneuver gate run asks for (the run itself refuses more than
#: ``amb_design.maneuver.response.MAX_SAMPLES``); a finer default step is coarsened to fit.
MANEUVER_SAMPLES = 2_000_000


def _maneuver_dt(design: Design, name: str, speeds) -> tuple[float | None, str]:
    """The output step of a gate's maneuver run and a note when it is coarser than the default
    (the runs are exact at every step; a coarser step samples the peaks more sparsely, so a
    sampled peak is a lower bound on the true one)."""
    from ..maneuver import default_dt, maneuver_A, maneuver_B

    if design.controller.sampled:
        return None, ""
    prof = (maneuver_A if name == "A" else maneuver_B)("x")
    dt = min(default_dt(design, s, prof) for s in speeds)
    t_end = float(prof.duration) + 4.0  # the run of maneuver.simulate (profile + 4 s)
    if t_end / dt <= MANEUVER_SAMPLES:
        return None, ""
    coarse = 1e-3
    for h in (1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5):
        if t_end / h <= MANEUVER_SAMPLES and np.allclose(prof.times / h, np.round(prof.times / h)):
            coarse = h
    return coarse, (
        f"output step {coarse:g} s (the default {dt:g} s, 40 samples per period of the fastest "
        f"lightly damped mode, would need {t_end / dt:.3g} samples): peaks sampled more "
        "sparsely, a lower bound"
    )


def maneuver_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    g = design.gates
    if g.max_displacement_fraction is None and g.max_current_fraction is None:
        return [], ["maneuver gates disabled in [gates]"]
    from ..maneuver import maneuver_peaks

    out = []
    notes = []
    # gyroscopic torque grows with speed: the nominal and the top speed govern, unless the
    # design names the speeds it maneuvers at ([gates] maneuver_speeds_rpm)
    own = g.maneuver_speeds is not None
    all_speeds = (
        list(g.maneuver_speeds) if own else sorted({design.speed.nominal, design.speed.max})
    )
    bad = _unstable_speeds(design, all_speeds)
    speeds = [w for w in all_speeds if w not in bad]
    if not speeds:
        for name in g.maneuvers:
            if g.max_displacement_fraction is not None:
                out.append(
                    _unstable_fail(
                        f"maneuver_{name}_displacement",
                        g.max_displacement_fraction,
                        "<=",
                        group="maneuver",
                    )
                )
            if g.max_current_fraction is not None:
                out.append(
                    _unstable_fail(
                        f"maneuver_{name}_current", g.max_current_fraction, "<=", group="maneuver"
                    )
                )
        return out, ["maneuvers not simulated: the closed loop is unstable"]
    basis = (
        f"simulated at {', '.join(_rpm(w) for w in speeds)} (the design's maneuver_speeds_rpm)"
        if own
        else "simulated at the nominal and the top speed"
    )
    if bad:
        basis = f"simulated at {', '.join(_rpm(w) for w in speeds)} (stable there)"
        notes.append(f"maneuvers: {_unstable_at_note(bad)}")
    for name in g.maneuvers:
        # the default step (maneuver.default_dt): Ts for a sampled design, else 40 samples per
        # period of the fastest lightly damped mode, so sampled peaks are within 0.3 %
        dt, note = _maneuver_dt(design, name, speeds)
        if note:
            notes.append(f"maneuver {name}: {note}")
        peaks = maneuver_peaks(design, name, speeds=speeds, axes=_axes(design), dt=dt)
        if g.max_displacement_fraction is not None:
            frac = peaks["peak_bearing_displacement_m"] / design.bearings.clearance
            out.append(
                _fail_for(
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
                        basis=basis,
                        group="maneuver",
                    ),
                    bad,
                )
            )
        if g.max_current_fraction is not None:
            from ..maneuver import current_limit

            lim_a = current_limit(design)
            ctrl = peaks["peak_coil_current_a"] - design.bearings.bias_current
            out.append(
                _fail_for(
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
                        basis=basis,
                        group="maneuver",
                    ),
                    bad,
                )
            )
    return out, notes


def feedforward_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    lim = design.gates.max_ff_worst_tilt_deg
    if lim is None:
        return [], []
    from ..feedforward import robust_lambda
    from ..maneuver import maneuver_A

    if _unstable_speeds(design, [design.speed.nominal]):  # evaluated at the nominal speed
        return [
            _unstable_fail(
                "feedforward_worst_case_tilt", lim, "<=", "deg", group="feedforward",
                where=f"maneuver A about x, nominal speed {_rpm(design.speed.nominal)}",
            )
        ], []  # fmt: skip
    n = design.feedforward.n_certify
    r = robust_lambda(design, maneuver_A("x"), certify_n=n)
    cert = r.certification
    lam = "the robust compensator" if r.lam is None else f"robust lambda = {r.lam:.4f}"
    return [
        gate(
            "feedforward_worst_case_tilt",
            math.degrees(cert.worst_peak_tilt_rad),
            "<=",
            float(lim),
            "deg",
            where=f"{lam}, maneuver A about x, nominal speed",
            detail=f"certified on {cert.n} fresh scenarios; optimized over {r.n_scenarios}",
            basis="sampled scenarios (a lower bound on the worst case)",
            group="feedforward",
        )
    ], []


def feedforward_envelope_gates(design: Design) -> tuple[list[GateResult], list[str]]:
    """``max_ff_envelope_tilt_deg``: the certified worst peak tilt of one lambda over the
    design's speed range x maneuvers A and B x its mismatch box (the typed
    :class:`~amb_design.feedforward.DesignEnvelope` the report shows)."""
    lim = design.gates.max_ff_envelope_tilt_deg
    if lim is None:
        return [], []
    if _unstable(design):
        return [
            _unstable_fail("feedforward_envelope_tilt", lim, "<=", "deg", group="feedforward")
        ], []
    from ..feedforward import design_envelope

    env = design_envelope(design)
    e, c = env.envelope, env.envelope.certification
    lo, hi = e.speed_range
    return [
        gate(
            "feedforward_envelope_tilt",
            math.degrees(c.worst_peak_tilt_rad),
            "<=",
            float(lim),
            "deg",
            where=(
                f"{c.worst['speed_rpm']:.0f} rpm, maneuver {c.worst['maneuver']}; envelope "
                f"{lo / RPM:.0f}-{hi / RPM:.0f} rpm x {', '.join(c.profiles)}, lambda = "
                f"{e.lam(hi):.4f}"
            ),
            detail=(
                f"certified on {c.n} fresh points per maneuver; peak current "
                f"{c.worst_peak_current:.3f} A"
            ),
            basis="sampled speeds and scenarios (a lower bound on the worst case)",
            group="feedforward",
        )
    ], []


GROUPS = [
    ("stability", stability_gates),
    ("sensitivity", sensitivity_gates),
    ("margins", margin_gates),
    ("uncertainty box", box_gates),
    ("maneuvers", maneuver_gates),
    ("feedforward", feedforward_gates),
    ("feedforward", feedforward_envelope_gates),
    ("synchronous", synchronous_gates),
]
