"""Report sections built on the analysis, maneuver and feedforward packages.

Each section takes the run's :class:`~amb_design.report.build.Context`, fills its part of
``ctx.metrics`` and returns a :class:`~amb_design.report.build.Section` (HTML and figures).
"""

from __future__ import annotations

import numpy as np

from ..design import RPM
from .page import Context, Figure, Section, esc, fmt, fmt3, table
from .synchronous import section_synchronous

__all__ = ["SECTIONS", "report_analysis"]

ZONE_CLASS = {"A": "zoneA", "B": "zoneB", "C": "zoneC", "D": "zoneD"}


def _analysis(ctx: Context):
    if "analysis" not in ctx.cache:
        ctx.cache["analysis"] = report_analysis(ctx.design, ctx.speeds, ctx.options.quick)
    return ctx.cache["analysis"]


#: Frequencies of the report's plotted responses (full, quick). Peaks and margins do not depend
#: on them: the analysis searches the design's search grid (grid policy of amb_design.model).
REPORT_PLOT_FREQS = (2000, 400)


def report_analysis(design, speeds, quick: bool = False):
    """The :class:`~amb_design.analysis.AnalysisResult` a report of ``design`` shows at
    ``speeds`` (rad/s): the library's grids (:func:`amb_design.model.frequency_grid`). The
    worst case over the uncertainty box is the gates' (the verdict section's), not searched
    again."""
    from ..analysis import analyze
    from ..model import frequency_grid

    return analyze(
        design,
        speeds=speeds,
        freqs=frequency_grid(design, REPORT_PLOT_FREQS[1 if quick else 0]),
        worst_case_check=False,
    )


UNDEFINED = "unstable: not defined"


def _num(x, spec: str, unit: str = "") -> str:
    """A number for a table cell; an undefined one (None, or inf/0 where the loop is
    unstable) says so."""
    if x is None:
        return UNDEFINED
    return fmt(x, spec, unit)


def _f(x):
    x = float(x)
    return x if np.isfinite(x) else None


# --------------------------------------------------------------------------------------------
def section_modes(ctx: Context) -> Section:
    a = _analysis(ctx)
    c = a.campbell
    st = a.stability
    ctx.metrics["modes"] = [
        {
            "speed_rpm": float(c.speeds[k] / RPM),
            "freq_hz": float(c.freq_hz[k, j]),
            "damping_ratio": float(c.damping_ratio[k, j]),
            "whirl": str(c.whirl[k, j]),
            "label": lab,
        }
        for j, lab in enumerate(c.labels)
        for k in range(c.speeds.size)
    ]
    fu = st.first_unstable_speed
    ctx.metrics["stability"] = {
        "stable": bool(a.stable),
        "min_damping_ratio": _f(np.min(c.min_damping)),
        "first_unstable_speed_rpm": None if fu is None else float(fu / RPM),
        "max_real_part": _f(np.max(c.max_real)),
        "proved": bool(st.proved),
        "statement": st.statement,
        "stable_over_range": bool(st.stable),  # the certificate, the design's range only
    }
    if st.nutation is not None:
        ctx.metrics["nutation"] = {
            "speed_rpm": float(st.nutation.speed / RPM),
            "frequency_rad_s": float(st.nutation.frequency),
            "growth_1_s": float(st.nutation.growth),
            "estimate_rad_s": float(st.nutation.estimate),
            "statement": st.nutation.statement,
        }
    rows = []
    want = sorted({ctx.speeds[0], ctx.design.speed.nominal, ctx.speeds[-1]})
    # the analysed speeds nearest to those, each once (one --speeds value: one row set)
    for k in sorted({int(np.argmin(np.abs(c.speeds - sp))) for sp in want}):
        for j, lab in enumerate(c.labels):
            rows.append(
                (
                    fmt(c.speeds[k] / RPM, ".0f"),
                    esc(lab),
                    fmt(c.freq_hz[k, j], ".2f"),
                    fmt(abs(c.eigenvalues[k, j]) / (2 * np.pi), ".2f"),
                    fmt3(c.damping_ratio[k, j]),
                    esc(c.whirl[k, j]),
                )
            )
    verdict = (
        f'<p class="pass">{esc(st.statement)}</p>'
        if a.stable
        else f'<p class="fail">{esc(st.statement)}</p>'
    )
    if st.stable and not c.stable:
        verdict += '<p class="fail">An analysed grid speed is unstable.</p>'
    nut = ""
    if st.nutation is not None:
        nut = f"<p>{esc(st.nutation.statement)}.</p>"
    body = (
        verdict
        + nut
        + "<p>Closed-loop eigenvalues with the full controller, amplifier"
        + (" and sampling" if ctx.design.controller.sampled else "")
        + f" dynamics at {len(c.speeds)} speeds; whirl direction from the eigenvectors, modes "
        f"tracked across speed. Minimum damping ratio {fmt3(float(np.min(c.min_damping)))}"
        f"; largest real part {fmt(float(np.max(c.max_real)), '.3g')} 1/s. Stability over the "
        "whole speed range: "
        + (
            "the speed certificate (every speed where an eigenvalue reaches the imaginary axis, "
            "then one eigenvalue count per interval: a proof over the continuous range)"
            if st.proved
            else "a search (a dense speed grid with refinement; not a proof)"
        )
        + f"; first unstable speed: {'none' if fu is None else fmt(fu / RPM, '.6g') + ' rpm'}.</p>"
        + "<p>Damped natural frequency Im(s)/2&pi; (the Campbell diagram's), undamped "
        "|s|/2&pi;, damping ratio -Re(s)/|s|:</p>"
        + table(
            [
                "speed (rpm)",
                "mode",
                "damped Im(s)/2&pi; (Hz)",
                "undamped |s|/2&pi; (Hz)",
                "damping ratio",
                "whirl",
            ],
            rows,
            left=2,
        )
    )
    figs = [
        Figure(
            "campbell",
            "Campbell diagram: mode frequencies vs speed, with the 1x line",
            lambda: c.plot(),
        ),
        Figure("damping", "Damping ratio of each mode vs speed", lambda: c.plot_damping()),
        Figure(
            "root_locus",
            "Root locus over rotor speed (poles coloured by speed)",
            lambda: c.plot_root_locus(),
        ),
    ]
    return Section("modes", "Whirl modes over speed: Campbell, damping, root locus", body, figs)


def section_loops(ctx: Context) -> Section:
    a = _analysis(ctx)
    lp = a.loops
    sp = ctx.design.speed.nominal
    k = int(np.argmin(np.abs(lp.speeds - sp)))
    spk = float(lp.speeds[k])
    rpm = spk / RPM

    def bode():
        return lp.plot_bode(channel=None, speed=spk, loop="sensor")

    def nyquist(loop):
        return lambda: lp.plot_nyquist_channels(speed=spk, loop=loop)

    figs = [
        Figure(
            "bode_loops", f"Bode plots of the four loops broken at the sensor, {rpm:.0f} rpm", bode
        ),
        Figure(
            "nyquist_loops",
            f"Nyquist plots of the four loops broken at the sensor, {rpm:.0f} rpm",
            nyquist("sensor"),
        ),
    ]
    # one loop broken at a time, a decentralized controller's loop is the same cycle at either
    # break point (the same return ratio): the input-side figure is drawn only when it differs
    from .._plot import COINCIDE_RTOL

    Ls, Li = lp.L[k], lp.Li[k]
    fin = np.isfinite(Ls) & np.isfinite(Li)
    same = bool(
        np.array_equal(np.isfinite(Ls), np.isfinite(Li))
        and np.max(np.abs(Ls[fin] - Li[fin]), initial=0.0)
        <= COINCIDE_RTOL * np.max(np.abs(Ls[fin]), initial=0.0)
    )
    if not same:
        figs.append(
            Figure(
                "nyquist_input_loops",
                f"Nyquist plots of the four loops broken at the amplifier input, {rpm:.0f} rpm",
                nyquist("input"),
            )
        )
    body = (
        "<p>Each bearing channel's loop is broken at its sensor signal with the other three "
        "loops closed (the ISO 14839-3 arrangement) and at its amplifier input; each loop's "
        "margins are in the margins section and in metrics.json. "
        + (
            "Broken at the amplifier input, every loop's response equals the one broken at the "
            f"sensor (within {COINCIDE_RTOL:g}: one loop broken at a time, a decentralized "
            "loop is the same cycle at either point), so its Nyquist plot is not drawn again."
            if same
            else "The controller couples the channels, so the loops broken at the amplifier "
            "inputs differ from those broken at the sensors: both are drawn."
        )
        + "</p>"
    )
    return Section("loops", "Loops: Bode and Nyquist", body, figs)


def section_sensitivity(ctx: Context) -> Section:
    from ..analysis import iso_zone

    a = _analysis(ctx)
    s = a.sensitivity
    lim = ctx.design.limits.sensitivity_zones
    m = {}
    rows = []
    for j, ch in enumerate(s.channels):
        k = int(np.argmax(s.peak[:, j]))
        p = float(s.peak[k, j])
        fin = bool(np.isfinite(p))
        zone = iso_zone(p, lim)
        m[ch] = {
            "peak": p if fin else None,
            "peak_db": float(20 * np.log10(p)) if fin else None,
            "freq_hz": float(s.peak_omega[k, j] / (2 * np.pi)) if fin else None,
            "speed_rpm": float(s.speeds[k] / RPM),
            "zone": zone,
        }
        r = m[ch]
        rows.append(
            (
                ch,
                _num(r["peak"], ".3f"),
                _num(r["peak_db"], ".2f"),
                _num(r["freq_hz"], ".1f"),
                fmt(r["speed_rpm"], ".0f"),
                (zone, ZONE_CLASS[zone]),
            )
        )
    w = a.over_speed.peak
    fin = bool(np.isfinite(w.value)) and not w.unstable
    m["worst"] = {
        "peak": float(w.value) if fin else None,
        "peak_db": float(20 * np.log10(w.value)) if fin else None,
        "freq_hz": float(w.frequency / (2 * np.pi)) if fin else None,
        "speed_rpm": float(w.speed / RPM),
        "zone": iso_zone(w.value if fin else np.inf, lim),
        "channel": w.channel,
        "refined": bool(w.refined),
    }
    ctx.metrics["sensitivity"] = m
    wz = m["worst"]["zone"]
    body = (
        f"<p>Peak |S| of each channel over ALL frequencies (two-step Hamiltonian method, exact "
        f"to 2e-9) at each analysed speed; the worst over speed refined between the grid "
        f"neighbours of the worst speed (a search: a lower bound on the worst over the "
        f"continuous range). ISO 14839-3 zones A &lt; {lim[0]:g}, B &lt; {lim[1]:g}, C &lt; "
        f"{lim[2]:g}, else D. Worst: "
        + (
            f"<b>zone {wz}</b>, |S| = {w.value:.4f} ({20 * np.log10(w.value):.2f} dB) in channel "
            f"{esc(w.channel)} at {w.frequency / (2 * np.pi):.1f} Hz, {w.speed / RPM:.6g} rpm.</p>"
            if fin
            else f"<b>zone D</b>: {UNDEFINED} (the closed loop is unstable at "
            f"{w.speed / RPM:.0f} rpm, so no sensitivity peak exists there).</p>"
        )
        + table(["channel", "peak |S|", "dB", "at (Hz)", "at (rpm)", "zone"], rows)
    )
    figs = [
        Figure(
            "sensitivity",
            "Sensitivity |S| vs frequency at the speed of the worst peak, "
            "with the ISO 14839-3 zone limits",
            lambda: s.plot(),
        ),
        Figure(
            "sensitivity_vs_speed",
            "Peak sensitivity of each channel vs speed",
            lambda: s.plot_vs_speed(),
        ),
    ]
    return Section("sensitivity", "Sensitivity and ISO 14839-3 zones", body, figs)


def _peak_cell(p) -> str:
    """A sensitivity peak for a table: the number, or "unstable" where there is none (an
    unstable point has no finite |S| peak; its zone is D)."""
    return "unstable" if p is None or not np.isfinite(p) else fmt(p, ".3f")


def section_margins(ctx: Context) -> Section:
    a = _analysis(ctx)
    mg = a.margins
    out = {}
    rows = []
    keys = (
        ("gain_margin_db", ".2f", 1.0),
        ("gain_margin_down_db", ".2f", 1.0),
        ("gain_margin_up_db", ".2f", 1.0),
        ("phase_margin_deg", ".2f", 1.0),
        ("delay_margin_s", ".0f", 1e6),
        ("disk_margin", ".3f", 1.0),
        ("disk_gain_margin_db", ".2f", 1.0),
        ("disk_phase_margin_deg", ".2f", 1.0),
    )
    stable = np.asarray(mg.stable, bool)
    for j, ch in enumerate(mg.channels):
        r = {}
        for key, _, _ in keys:
            arr = getattr(mg, key)
            if arr is None:
                continue
            col = np.abs(arr[:, j]) if key == "phase_margin_deg" else arr[:, j]
            k = int(np.argmin(col))
            r[key] = None if not stable.all() else _f(arr[k, j])
        out[ch] = {
            k: r.get(k)
            for k in (
                "gain_margin_db",
                "gain_margin_down_db",
                "gain_margin_up_db",
                "phase_margin_deg",
                "delay_margin_s",
                "disk_margin",
            )
        }
        rows.append(
            (
                ch,
                *(
                    _num(None if r.get(k) is None else r[k] * sc, spec)
                    for k, spec, sc in keys
                    if k != "gain_margin_db"
                ),
            )
        )
    ctx.metrics["margins"] = out
    ml = mg.multiloop
    extra = ""
    if ml is not None:
        mult = ", ".join(
            f"{abs(x):.3f}/{np.degrees(np.angle(x)):.1f} deg" for x in ml.loop_multipliers
        )
        ctx.metrics["multiloop"] = {
            "disk_margin_lower": float(ml.alpha_lower),
            "disk_margin_upper": float(ml.alpha_upper),
            "speed_rpm": float(ml.speed / RPM),
            "frequency_hz": float(ml.frequency_upper / (2 * np.pi)),
            "statement": ml.bound,
        }
        extra = (
            f"<p>Multiloop disk margin (all four loops perturbed at once, independently): "
            f"<b>{ml.alpha_lower:.4f}</b> at {ml.speed / RPM:.6g} rpm, {esc(ml.bound)}; "
            f"disk-based gain margin {ml.gain_margin_db:.2f} dB, phase margin "
            f"{ml.phase_margin_deg:.2f} deg. The destabilizing perturbation (loop multipliers "
            f"{esc(mult)}) acts at {ml.frequency_upper / (2 * np.pi):.2f} Hz.</p>"
        )
    elif not stable.all():
        extra = f"<p>Multiloop disk margin: {UNDEFINED}.</p>"
    body = (
        "<p>Loop-at-a-time margins, each the worst over the analysed speeds, loops broken at the "
        "sensor, exact over frequency: gain margins on both sides as the loop gains at which a "
        "closed-loop pole reaches the axis (AMB loops are open-loop unstable, so the gain may "
        "neither drop nor rise too far), phase and delay margins at the exact gain crossovers, "
        "balanced disk margins (skew 0; python-control's <code>disk_margins</code> gives the "
        "same SISO number).</p>"
        + table(
            [
                "channel",
                "GM down (dB)",
                "GM up (dB)",
                "PM (deg)",
                "delay margin (&micro;s)",
                "disk margin",
                "disk GM (dB)",
                "disk PM (deg)",
            ],
            rows,
        )
        + extra
    )
    figs = [
        Figure(
            "margins",
            "Gain, phase and disk margins vs speed (loop at a time) and the multiloop disk margin",
            lambda: a.margins.plot(),
        )
    ]
    rep = ctx.cache.get("gates")
    wc = rep.analysis.worst_case if rep is not None and rep.analysis is not None else None
    if wc is not None:
        body += _worst_case_html(ctx, wc)
        figs.append(
            Figure("worst_case", "Sensitivity peaks over the uncertainty box", lambda: wc.plot())
        )
    elif ctx.design.uncertainty and rep is not None:
        body += (
            "<p class='note'>Worst case over the uncertainty box: not searched (the nominal "
            "closed loop is unstable).</p>"
        )
    elif ctx.design.uncertainty:
        body += "<p class='note'>Worst case over the uncertainty box skipped (--quick).</p>"
    return Section("margins", "Margins (and worst case over the uncertainty box)", body, figs)


def _worst_case_html(ctx: Context, wc) -> str:
    """The box search's table (the gates' numbers) and the metrics it writes."""
    rows = []
    for it in wc.items.values():
        val = abs(it.value) if it.quantity == "phase_margin_deg" else it.value
        nom = abs(it.nominal) if it.quantity == "phase_margin_deg" else it.nominal
        sc = 1e6 if it.quantity == "delay_margin_s" else 1.0
        if it.quantity == "multiloop_disk_margin" and not np.isfinite(nom):
            # the box search leaves the nominal's own to the nominal analysis (same code)
            nom = ctx.metrics.get("multiloop", {}).get("disk_margin_lower", np.nan)
        unit = "&micro;s" if it.quantity == "delay_margin_s" else esc(it.unit)
        # at a point where the closed loop is unstable a peak is infinite and a margin 0:
        # say "unstable" there rather than print the number
        gone = wc.unstable_params is not None and dict(it.params) == dict(wc.unstable_params)
        gone = gone and (not np.isfinite(val) or val == 0)
        rows.append(
            (
                esc(it.label) + (f" ({unit})" if unit else ""),
                fmt(nom * sc, ".4g") if np.isfinite(nom) else "&ndash;",
                ("unstable", "zoneD") if gone else fmt(val * sc, ".4g"),
                esc(it.where),
            )
        )
    wp = wc.worst_peak
    ctx.metrics["worst_case"] = {
        "worst_found_peak": _f(wp),
        "worst_found_zone": wc.zone,
        "worst_found_params": {k: float(v) for k, v in wc.worst_params.items()},
        "worst_found_speed_rpm": float(wc.worst_speed / RPM),
        "checked_on": int(wc.n_check),
        "n_evaluations": int(wc.n_evaluations),
        "check_worst_peak": _f(wc.check_worst_peak),
        "all_stable": bool(wc.all_stable),
        "items": {
            k: {"value": _f(v.value), "nominal": _f(v.nominal), "where": v.where}
            for k, v in wc.items.items()
        },
        "method": wc.method,
    }
    unstable = ""
    if wc.unstable_params is not None:
        from ..analysis.uncertainty import format_params

        p = format_params(wc.unstable_params)
        unstable = (
            f"<p class='fail'>Unstable inside the box: at {esc(p)}, {wc.unstable_speed / RPM:.6g}"
            f" rpm (growth {wc.unstable_growth:.3g} 1/s).</p>"
        )
    return (
        "<h3>Worst case over the uncertainty box</h3>"
        f"<p>{esc(wc.statement)}.</p>{unstable}"
        f"<p class='note'>{esc(wc.method)}. {esc(wc.bound)}.</p>"
        + table(
            ["number", "nominal", "worst found", "where (parameters as factors of nominal; speed)"],
            rows,
            text=(3,),
        )
    )


# --------------------------------------------------------------------------------------------
def section_maneuvers(ctx: Context) -> Section:
    from ..maneuver import current_limit, maneuver_A, maneuver_B, simulate

    d = ctx.design
    sp = d.speed.nominal
    res = {}
    rows = []
    figs = []
    for name, mk in (("A", maneuver_A), ("B", maneuver_B)):
        r = simulate(d, mk("x"), speed=sp)
        s = r.summary()
        res[name] = {
            "speed_rpm": s["speed_rpm"],
            "peak_tilt_deg": s["peak_tilt_deg"],
            "time_of_peak_s": s["time_of_peak_s"],
            "peak_bearing_displacement_um": s["peak_bearing_displacement_um"],
            "peak_current_a": s["peak_current_a"],
            "peak_coil_current_a": s["peak_coil_current_a"],
            "steady_current_a": s["steady_current_a"],
            "limit_status": s["limit_status"],
        }
        rows.append(
            (
                name,
                fmt(s["speed_rpm"], ".0f"),
                fmt(s["peak_tilt_deg"], ".4f"),
                fmt(s["time_of_peak_s"], ".2f"),
                fmt(s["peak_bearing_displacement_um"], ".1f"),
                fmt(100 * s["displacement_fraction_of_clearance"], ".1f"),
                fmt(s["peak_current_a"], ".3f"),
                fmt(s["steady_current_a"], ".3f"),
                (esc(s["limit_status"]), "pass" if r.ok else "fail"),
            )
        )
        figs.append(
            Figure(
                f"maneuver_{name}",
                f"Maneuver {name} about x at {sp / RPM:.0f} rpm: tilt, "
                "control currents and bearing displacement with limits",
                r.plot,  # bound now: each maneuver plots its own run
            )
        )
        if r.crossings:
            res[name]["crossings"] = [c.to_dict() for c in r.crossings]
    ctx.metrics["maneuvers"] = res
    lim = current_limit(d)
    body = (
        "<p>The seed's maneuvers (docs/seed-reading.md, 'Maneuvers A and B'): zero rate until 4 s, "
        "constant acceleration (A 0.1, B 0.2 rad/s<sup>2</sup>) to 0.1 rad/s, hold, reversal at "
        "10 s to -0.1 rad/s, then back to zero rate and zero angle. About x, prescribed base, "
        f"nominal speed. Limits: backup clearance {d.bearings.clearance * 1e6:.0f} &micro;m "
        f"(zones at {', '.join(f'{z:g}' for z in d.limits.displacement_zones)} of it), control "
        f"current {lim:.3f} A (both coils of a pair within [0, {d.bearings.max_current:g}] A "
        f"around the {d.bearings.bias_current:g} A bias).</p>"
        + table(
            [
                "maneuver",
                "speed (rpm)",
                "peak tilt (deg)",
                "at (s)",
                "bearing (&micro;m)",
                "% clearance",
                "peak current (A)",
                "steady current (A)",
                "limits",
            ],
            rows,
        )
    )
    return Section("maneuvers", "Maneuvers A and B with limits", body, figs)


def section_envelope(ctx: Context) -> Section:
    from ..maneuver import envelope_speeds, maneuver_envelope

    d = ctx.design
    if ctx.options.quick:
        return Section(
            "envelope",
            "Maneuver envelope",
            "<p class='note'>Not computed with --quick: see the full report.</p>",
        )
    if d.base.model == "coupled":
        ctx.metrics["envelope"] = None
        return Section(
            "envelope",
            "Maneuver envelope",
            "<p class='note'>The envelope scales a prescribed rate profile; with the coupled "
            "base the maneuver is a torque or attitude command, so there is none here.</p>",
        )
    # the grid's speeds and the nominal one, listed once when it is on the grid
    speeds = envelope_speeds(d, 9)
    axes = ("x", "both")
    # the default step (40 samples per period of the fastest lightly damped mode; Ts when
    # sampled): the peaks are exact at the grid points, within 0.3 % of the continuous ones
    env = maneuver_envelope(d, speeds=speeds, kind="rate", axes=axes)
    e = env.to_dict()
    k = int(np.argmin(np.abs(np.asarray(e["speeds_rpm"]) - d.speed.nominal_rpm)))
    nominal = {ax: e["allowed"][ax][k] for ax in axes}
    ctx.metrics["envelope"] = {
        "kind": "rate",
        "unit": "rad/s",
        "speeds_rpm": e["speeds_rpm"],
        "allowed": e["allowed"],
        "limiting": e.get("limiting"),
        "at_nominal": nominal,
    }
    words = {"x": "about x", "y": "about y", "both": "about x and y"}

    def cell(v):
        return f"&gt; {env.cap:g} (cap)" if v is None else fmt(v, ".4f")

    def why(ax, j):
        w = e["limiting"][ax][j]
        return "none below the cap" if w == "cap" else esc(w)

    rows = [
        (fmt(rpm, ".0f"), *(c for ax in axes for c in (cell(e["allowed"][ax][j]), why(ax, j))))
        for j, rpm in enumerate(e["speeds_rpm"])
    ]
    capped = any(w == "cap" for ax in axes for w in e["limiting"][ax])
    body = (
        "<p>The largest peak base rate (rad/s) of an A-shaped maneuver (acceleration "
        f"{env.accel:g} rad/s<sup>2</sup>, holds of 5 s) that keeps the radial bearing "
        f"displacement within {env.displacement_limit * 1e6:.4g} &micro;m (zone A/B) and the "
        f"control current within {env.current_limit:.3g} A, per rotor speed. Exact "
        "superposition of linear responses: one unit acceleration-step response per speed and "
        "axis, every trial rate's peaks from six shifted copies of it (saturation, which is "
        "not linear, begins at the current limit). At the nominal speed: "
        + ", ".join(
            f"{words[ax]}: {'&gt; ' + format(env.cap, 'g') if v is None else fmt(v, '.4f')} rad/s"
            for ax, v in nominal.items()
        )
        + ".</p>"
        + table(
            [
                "speed (rpm)",
                *(h for ax in axes for h in (f"allowed rate {words[ax]} (rad/s)", "limited by")),
            ],
            rows,
            text=tuple(range(2, 1 + 2 * len(axes), 2)),
        )
        + (
            f"<p class='note'>cap: the search stops at {env.cap:g} rad/s (ramps up to "
            f"{env.cap / env.accel:g} s at {env.accel:g} rad/s<sup>2</sup>); &gt; {env.cap:g} "
            "means no limit is reached below it (at standstill only the small "
            "J<sub>d</sub>&theta;&#776; torque acts: no gyroscopic torque).</p>"
            if capped
            else ""
        )
    )
    return Section(
        "envelope",
        "Maneuver envelope",
        body,
        [Figure("envelope", "Allowed maneuver rate vs rotor speed", lambda: env.plot())],
    )


def section_feedforward(ctx: Context) -> Section:
    import math

    from ..errors import InputError
    from ..feedforward import (
        coupled_response,
        design_envelope,
        format_scenario,
        mismatch_set,
        robust_lambda,
        tradeoff_curve,
    )
    from ..maneuver import maneuver_A

    d = ctx.design
    quick = ctx.options.quick
    prof = maneuver_A("x")
    loop = (
        f"the compensator runs in the sampled loop (Ts = {d.controller.Ts * 1e6:g} us: the gyro "
        f"sampled, {d.controller.delay_samples} sample(s) of computation delay, the DAC hold)"
        if d.controller.sampled
        else "continuous controller"
    )
    if d.base.model == "coupled":
        # the compensator reads the base the compensator moves: not affine in the gains, so no
        # robust design; the nominal cancellation from the exact closed loop
        W = d.speed.nominal
        tilt = {}
        for key, lm in (("none", 0.0), ("0.5", 0.5), ("1", 1.0)):
            tilt[key] = math.degrees(coupled_response(d, prof, lam=lm, speed=W).peak_tilt)
        ctx.metrics["feedforward"] = {
            "lambda": None,
            "worst_case_peak_tilt_deg": {"none": None, "0.5": None, "1": None, "robust": None},
            "nominal_peak_tilt_deg": {**tilt, "robust": None},
            "maneuver": "A about x (attitude torque or command)",
            "speed_rpm": d.speed.nominal_rpm,
            "acceleration_source": "the attitude controller's torque, T/(JD + Jd)",
            "envelope": None,
        }
        rows = [
            (lab, fmt(tilt[k], ".4g"))
            for lab, k in (
                ("none (lambda = 0)", "none"),
                ("lambda = 0.5", "0.5"),
                ("lambda = 1", "1"),
            )
        ]
        body = (
            "<p>Coupled base: the rotor relative to a base of inertia JD driven by an attitude "
            "torque T. The compensator cancels the bearing torque the centred rotor needs, "
            "-Jp&Omega; JD/(JD + Jd) &theta;&#775; + Jd T/(JD + Jd): the gyro's rate and the "
            f"torque the attitude controller commands ({esc(loop)}). Exact closed loop, "
            f"maneuver A about x, {d.speed.nominal_rpm:.0f} rpm.</p>"
            + table(["compensator", "peak tilt (deg)"], rows)
            + "<p class='note'>No robust lambda: the gyro reads the base's rate, which the "
            "compensator's own bearing torque moves, so the tilt is not affine in the gains "
            "(the robust design's premise).</p>"
        )
        return Section("feedforward", "Feedforward of base motion (coupled base)", body)
    n_cert = 500 if quick else d.feedforward.n_certify
    scen = mismatch_set(d, n=36, seed=d.feedforward.seed) if quick else None  # + 64 vertices
    try:
        rob = robust_lambda(d, prof, certify_n=n_cert, scenarios=scen)
    except InputError as exc:
        return Section("feedforward", "Feedforward of base motion", f"<p>{esc(exc)}</p>")
    lams = np.round(np.linspace(0.0, 1.2, 13 if quick else 61), 6)
    tc = tradeoff_curve(d, prof, lams=lams, robust=rob, scenarios=scen)
    env = design_envelope(d, quick=quick, single_point=rob)
    lam = np.asarray(tc.lam)
    worst = np.asarray(tc.worst_peak_tilt_rad)
    nominal = np.asarray(tc.nominal_peak_tilt_rad)

    def at(v, arr):
        return float(np.degrees(np.interp(v, lam, arr)))

    r = rob.to_dict()
    cert = r.get("certification") or {}
    e = env.to_dict()
    ctx.metrics["feedforward"] = {
        "lambda": float(rob.lam),
        "worst_case_peak_tilt_deg": {
            "none": at(0.0, worst),
            "0.5": at(0.5, worst),
            "1": at(1.0, worst),
            "robust": float(r["worst_peak_tilt_deg"]),
        },
        "nominal_peak_tilt_deg": {
            "none": at(0.0, nominal),
            "0.5": at(0.5, nominal),
            "1": at(1.0, nominal),
            "robust": r["nominal_peak_tilt_deg"],
        },
        "certified_worst_peak_tilt_deg": cert.get("worst_peak_tilt_deg"),
        "n_scenarios": r["n_scenarios"],
        "n_certify": cert.get("n"),
        "solver": r["solver"],
        "status": r["status"],
        "worst_scenario": r["worst_scenario"],
        "maneuver": "A about x",
        "speed_rpm": d.speed.nominal_rpm,
        "acceleration_source": "filtered derivative of the gyro rate",
        "envelope": e,
    }
    f = ctx.metrics["feedforward"]
    rows = [
        (
            lab,
            fmt(f["nominal_peak_tilt_deg"][k], ".4g"),
            fmt(f["worst_case_peak_tilt_deg"][k], ".4g"),
        )
        for lab, k in (
            ("none (lambda = 0)", "none"),
            ("lambda = 0.5", "0.5"),
            ("lambda = 1", "1"),
            (f"robust lambda = {rob.lam:.4f}", "robust"),
        )
    ]
    lo, hi = e["speed_range_rpm"]
    env_rows = [
        (
            f"envelope lambda = {e['lambda']:.4f}",
            fmt(e["certified_worst_peak_tilt_deg"], ".4g"),
            fmt(e["certified_worst_peak_current_A"], ".4g"),
        ),
        (
            f"single-point lambda = {e['single_point_lambda']:.4f}",
            fmt(e["single_point_worst_peak_tilt_deg"], ".4g"),
            fmt(e["single_point_worst_peak_current_A"], ".4g"),
        ),
    ]
    w = e["worst"]
    body = (
        "<p>The seed's compensator (Section 5): coil currents from H Ki Gw G_FC = W with a rate "
        "channel (Jp&Omega;&theta;&#775;) and an acceleration channel (Jd&theta;&#776;), scaled "
        f"by lambda, amplifier lag inverted by a proper filter; {esc(loop)}. Lambda chosen by a "
        f"linear program (cvxpy, solver {esc(r['solver'])}, status {esc(r['status'])}) to "
        f"minimize the worst peak tilt over {r['n_scenarios']} mismatch scenarios (maneuver A "
        f"about x, {d.speed.nominal_rpm:.0f} rpm); certified on {cert.get('n', 0)} fresh "
        f"scenarios: worst {fmt(cert.get('worst_peak_tilt_deg'), '.4g')} deg against "
        f"{fmt(r['worst_peak_tilt_deg'], '.4g')} deg optimized.</p>"
        + table(["compensator", "nominal peak tilt (deg)", "worst-case peak tilt (deg)"], rows)
        + "<p class='note'>Worst scenario (true over believed): "
        + f"{esc(format_scenario(r['worst_scenario']))}.</p>"
        + f"<p>Over the whole envelope, {lo:.0f}-{hi:.0f} rpm x maneuvers "
        f"{esc(', '.join(e['maneuvers']))} x the mismatch box ({e['n_scenarios']} scenarios "
        f"at each of {len(e['design_speeds_rpm'])} design speeds), one lambda by the same "
        f"linear program; both lambdas evaluated on one fresh sample of {e['n_certify']} "
        "points per maneuver (random speeds and scenarios, the box's vertices at both ends of "
        "the range; a sample's worst, a lower bound of the envelope's):</p>"
        + table(
            ["compensator", "certified worst peak tilt (deg)", "worst peak current (A)"], env_rows
        )
        + f"<p class='note'>Envelope's worst point: {w['speed_rpm']:.0f} rpm, maneuver "
        f"{esc(w['maneuver'])}, {esc(format_scenario(w['scenario']))}.</p>"
    )
    return Section(
        "feedforward",
        "Feedforward and the robust lambda",
        body,
        [
            Figure(
                "feedforward_tradeoff",
                "Worst-case and nominal peak tilt vs lambda, "
                "seed values 0, 0.5, 1 and the robust choice marked",
                lambda: tc.plot(),
            )
        ],
    )


def section_reproduction(ctx: Context) -> Section:
    from ..reproduction import reproduce
    from .verdict import preset_of

    if preset_of(ctx.design) != "seed_table1":
        return Section(
            "reproduction",
            "Reproduction of the seed paper",
            "<p class='note'>Only for the seed design itself (the preset's content, by its "
            "SHA-256): this design is not it.</p>",
        )
    if ctx.options.quick:
        return Section(
            "reproduction",
            "Reproduction of the seed paper's Sections 4-5",
            "<p class='note'>Not rerun with --quick: see the full report or "
            "<code>reports/seed_reproduction.md</code> "
            "(<code>python studies/reproduce_seed.py</code>).</p>",
        )
    rep = reproduce(ctx.design)
    ctx.metrics["reproduction"] = rep.to_dict()
    return Section(
        "reproduction",
        "Reproduction of the seed paper's Sections 4-5",
        rep.to_html(),
        [Figure("reproduction", "Paper vs this toolkit", lambda: rep.plot())],
    )


SECTIONS = [
    ("whirl modes", section_modes),
    ("loops", section_loops),
    ("sensitivity", section_sensitivity),
    ("margins", section_margins),
    ("maneuvers A/B", section_maneuvers),
    ("maneuver envelope", section_envelope),
    ("synchronous response", section_synchronous),
    ("feedforward", section_feedforward),
    ("seed reproduction", section_reproduction),
]
