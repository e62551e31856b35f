"""Report sections built on the analysis, maneuver and feedforward packages.

Each section takes the run's :class:`~amb_design.report.build.Context`, fills its part of
``ctx.metrics`` and returns a :class:`~amb_design.report.build.Section` (HTML and figures).
"""

from __future__ import annotations

import numpy as np

from ..design import CHANNELS, RPM
from .page import Context, Figure, Section, esc, fmt, table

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
    ``speeds`` (rad/s): the library's grids (:func:`amb_design.model.frequency_grid`), the worst
    case over the uncertainty box unless ``quick``."""
    from ..analysis import analyze
    from ..model import frequency_grid

    return analyze(
        design,
        speeds=speeds,
        freqs=frequency_grid(design, REPORT_PLOT_FREQS[1 if quick else 0]),
        worst_case_check=bool(design.uncertainty) and not quick,
        n_check=100,
    )


# --------------------------------------------------------------------------------------------
def section_modes(ctx: Context) -> Section:
    a = _analysis(ctx)
    c = a.campbell
    cd = c.to_dict()
    ctx.metrics["modes"] = [
        {k: r[k] for k in ("speed_rpm", "freq_hz", "damping_ratio", "whirl", "label")}
        for r in cd["modes"]
    ]
    st = cd["stability"]
    ctx.metrics["stability"] = {
        "stable": bool(st["stable"]),
        "min_damping_ratio": float(st["min_damping_ratio"]),
        "first_unstable_speed_rpm": st["first_unstable_speed_rpm"],
        "max_real_part": float(st["max_real_part"]),
    }
    fu = st["first_unstable_speed_rpm"]
    # table of modes at a few speeds
    rows = []
    want = sorted({ctx.speeds[0], ctx.design.speed.nominal, ctx.speeds[-1]})
    for sp in want:
        k = int(np.argmin(np.abs(c.speeds - sp)))
        rpm = float(c.speeds[k] / RPM)
        for r in cd["modes"]:
            if abs(r["speed_rpm"] - rpm) < 1e-6:
                rows.append(
                    (
                        fmt(rpm, ".0f"),
                        esc(r["label"]),
                        fmt(r["freq_hz"], ".2f"),
                        fmt(r["damping_ratio"], ".3f"),
                        esc(r["whirl"]),
                    )
                )
    verdict = (
        '<p class="pass">Stable at every analysed speed</p>'
        if st["stable"]
        else f'<p class="fail">Unstable; first unstable speed {fmt(fu, ".0f")} rpm</p>'
    )
    body = (
        verdict
        + "<p>Closed-loop eigenvalues with the full controller, amplifier"
        + (" and sampling" if ctx.design.controller.sampled else "")
        + f" dynamics at {len(c.speeds)} speeds; whirl direction from the eigenvectors, modes "
        f"tracked across speed. Minimum damping ratio {fmt(st['min_damping_ratio'], '.3f')}; "
        f"largest real part {fmt(st['max_real_part'], '.3g')} 1/s (the controller's integral "
        "action sits closest to the axis). First unstable speed up to the range's top: "
        f"{'none' if fu is None else fmt(fu, '.0f') + ' rpm'}.</p>"
        + table(["speed (rpm)", "mode", "frequency (Hz)", "damping ratio", "whirl"], rows, left=2)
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
        Figure(
            "nyquist_input_loops",
            f"Nyquist plots of the four loops broken at the amplifier input, {rpm:.0f} rpm",
            nyquist("input"),
        ),
    ]
    body = (
        "<p>Each bearing channel's loop is broken at its sensor signal with the other three "
        "loops closed (the ISO 14839-3 arrangement) and at its amplifier input; each loop's "
        "margins are in the margins section and in metrics.json.</p>"
    )
    return Section("loops", "Loops: Bode and Nyquist", body, figs)


def section_sensitivity(ctx: Context) -> Section:
    a = _analysis(ctx)
    s = a.sensitivity
    sd = s.to_dict()
    m = {}
    rows = []
    for ch in CHANNELS:
        r = sd["channels"][ch]
        m[ch] = {k: r[k] for k in ("peak", "peak_db", "freq_hz", "speed_rpm", "zone")}
        rows.append(
            (
                ch,
                fmt(r["peak"], ".3f"),
                fmt(r["peak_db"], ".2f"),
                fmt(r["freq_hz"], ".1f"),
                fmt(r["speed_rpm"], ".0f"),
                (r["zone"], ZONE_CLASS[r["zone"]]),
            )
        )
    w = sd["worst"]
    m["worst"] = {k: w[k] for k in ("peak", "peak_db", "freq_hz", "speed_rpm", "zone")}
    m["worst"]["channel"] = w.get("channel")
    ctx.metrics["sensitivity"] = m
    lim = ctx.design.limits.sensitivity_zones
    body = (
        f"<p>Peak |S| of each channel over frequency and the speed range; ISO 14839-3 zones "
        f"A &lt; {lim[0]:g}, B &lt; {lim[1]:g}, C &lt; {lim[2]:g}, else D. Worst: "
        + (
            f"<b>zone {w['zone']}</b>, |S| = {w['peak']:.3f} ({w['peak_db']:.2f} dB) in channel "
            f"{esc(w.get('channel'))} at {w['freq_hz']:.1f} Hz, {w['speed_rpm']:.0f} rpm.</p>"
            if w["peak"] is not None
            else f"<b>zone D</b>: the closed loop is unstable at {fmt(w['speed_rpm'], '.0f')} rpm, "
            "so no sensitivity peak exists there.</p>"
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
    from ..analysis.uncertainty import format_params

    a = _analysis(ctx)
    md = a.margins.to_dict()
    out = {}
    rows = []
    for ch in CHANNELS:
        r = md["channels"][ch]
        out[ch] = {
            "gain_margin_db": r.get("gain_margin_db"),
            "phase_margin_deg": r.get("phase_margin_deg"),
            "delay_margin_s": r.get("delay_margin_s"),
            "disk_margin": r.get("disk_margin"),
        }
        rows.append(
            (
                ch,
                fmt(r.get("gain_margin_db"), ".2f"),
                fmt(r.get("phase_margin_deg"), ".2f"),
                fmt(None if r.get("delay_margin_s") is None else r["delay_margin_s"] * 1e6, ".0f"),
                fmt(r.get("disk_margin"), ".3f"),
                fmt(r.get("disk_gain_margin_db"), ".2f"),
                fmt(r.get("disk_phase_margin_deg"), ".2f"),
            )
        )
    ctx.metrics["margins"] = out
    extra = ""
    ml = md.get("multiloop") or md.get("worst", {}).get("multiloop")
    if isinstance(ml, dict) and ml.get("disk_margin") is not None:
        extra = (
            f"<p>Multiloop disk margin (all four channels at once): {ml['disk_margin']:.3f}.</p>"
        )
    body = (
        "<p>Loop-at-a-time margins, each the worst over the speed range, loops broken at the "
        "sensor. Disk margins are balanced (skew 0); python-control's <code>disk_margins</code> "
        "gives the same SISO number.</p>"
        + table(
            [
                "channel",
                "GM (dB)",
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
    figs = [Figure("margins", "Gain and phase margins vs speed", lambda: a.margins.plot())]
    wc = a.worst_case
    if wc is not None:
        w = wc.to_dict()
        wf = w["worst_found"]
        body += (
            "<h3>Worst case over the uncertainty box</h3>"
            f"<p>{esc(w['statement'])}.</p>"
            + table(
                ["", "|S| peak", "zone", "parameters (factors of nominal; delay in &micro;s)"],
                [
                    ("nominal", _peak_cell(w["nominal_peak"]), "", ""),
                    (
                        "worst found (search)",
                        _peak_cell(wf["peak"]),
                        (wf["zone"], ZONE_CLASS[wf["zone"]]),
                        esc(format_params(wf["params"])),
                    ),
                    (
                        f"worst of {w['checked_on']} random points",
                        _peak_cell(w["check_worst_peak"]),
                        "",
                        esc(format_params(w["check_worst_params"])),
                    ),
                ],
                text=(3,),
            )
        )
        figs.append(
            Figure("worst_case", "Sensitivity peaks over the uncertainty box", lambda: wc.plot())
        )
        ctx.metrics["worst_case"] = {
            "worst_found_peak": wf["peak"],
            "worst_found_zone": wf["zone"],
            "worst_found_params": wf["params"],
            "checked_on": w["checked_on"],
            "check_worst_peak": w["check_worst_peak"],
            "all_stable": w["stability"]["all_stable"],
        }
    elif ctx.design.uncertainty:
        body += "<p class='note'>Worst case over the uncertainty box skipped (--quick).</p>"
    return Section("margins", "Margins (and worst case over the uncertainty box)", body, figs)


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
    from ..errors import InputError
    from ..feedforward import robust_lambda, tradeoff_curve
    from ..maneuver import maneuver_A

    d = ctx.design
    if d.controller.sampled or d.base.model == "coupled":
        ctx.metrics["feedforward"] = {
            "lambda": None,
            "worst_case_peak_tilt_deg": {"none": None, "0.5": None, "1": None, "robust": None},
        }
        return Section(
            "feedforward",
            "Feedforward of base motion",
            "<p class='note'>Not available for sampled designs or the coupled base yet.</p>",
        )
    prof = maneuver_A("x")
    n_cert = 500 if ctx.options.quick else d.feedforward.n_certify
    scen = None
    if ctx.options.quick:
        from ..feedforward import mismatch_set

        scen = mismatch_set(d, n=36, seed=d.feedforward.seed)  # plus the 64 vertices
    try:
        rob = robust_lambda(d, prof, certify_n=n_cert, scenarios=scen)
    except InputError as exc:
        return Section("feedforward", "Feedforward of base motion", f"<p>{esc(exc)}</p>")
    lams = np.round(np.linspace(0.0, 1.2, 13 if ctx.options.quick else 61), 6)
    tc = tradeoff_curve(d, prof, lams=lams, robust=rob, scenarios=scen)
    lam = np.asarray(tc.lam)
    worst = np.asarray(tc.worst_peak_tilt_rad)
    nominal = np.asarray(tc.nominal_peak_tilt_rad)

    def at(v, arr):
        return float(np.degrees(np.interp(v, lam, arr)))

    r = rob.to_dict()
    cert = r.get("certification") or {}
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
    body = (
        "<p>The seed's compensator (Section 5): coil currents from H Ki Gw G_FC = W with a rate "
        "channel (Jp&Omega;&theta;&#775;) and an acceleration channel (Jd&theta;&#776;), scaled "
        "by lambda, amplifier lag inverted by a proper filter. Lambda chosen by a linear program "
        f"(cvxpy, solver {esc(r['solver'])}, status {esc(r['status'])}) to minimize the worst "
        f"peak tilt over {r['n_scenarios']} mismatch scenarios (maneuver A about x, "
        f"{d.speed.nominal_rpm:.0f} rpm); certified on {cert.get('n', 0)} fresh scenarios: "
        f"worst {fmt(cert.get('worst_peak_tilt_deg'), '.4g')} deg against "
        f"{fmt(r['worst_peak_tilt_deg'], '.4g')} deg optimized.</p>"
        + table(["compensator", "nominal peak tilt (deg)", "worst-case peak tilt (deg)"], rows)
        + f"<p class='note'>Worst scenario: {esc(r['worst_scenario'])}.</p>"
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

    if ctx.design.name != "seed_table1":
        return Section(
            "reproduction",
            "Reproduction of the seed paper",
            "<p class='note'>Only for the seed design.</p>",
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
    ("feedforward", section_feedforward),
    ("seed reproduction", section_reproduction),
]
