"""Report section: unbalance and runout at steady state, ISO 14839-2, the speed-tracking notch.

Fills ``metrics["synchronous"]``: at the nominal speed, the peak synchronous control current
(``current_a``, A) and displacement (``displacement_um``, the ISO 14839-2 quantity) with the
design's own controller, and ``notch`` with the same keys for the design with its
speed-tracking notch added (:func:`amb_design.analysis.synchronous.synchronous`).
"""

from __future__ import annotations

import numpy as np

from ..design import CHANNELS, RPM
from .page import Context, Figure, Section, esc, fmt, table

__all__ = ["section_synchronous"]

ZONE_CLASS = {"A": "zoneA", "B": "zoneB", "C": "zoneC", "D": "zoneD"}


def _sources_text(d) -> str:
    ub = d.unbalance
    parts = []
    if ub.static > 0:
        legacy = any(k.startswith("unbalance_") for k in d.raw.get("rotor", {}))
        parts.append(
            f"a static unbalance {ub.mass * 1e3:.4g} g at {ub.radius * 1e3:.4g} mm "
            f"({ub.static * 1e3:.4g} g m, eccentricity "
            f"{ub.static / d.rotor.mass * 1e6:.0f} &micro;m "
            f"of the {d.rotor.mass:g} kg rotor) at {ub.position * 1e3:.4g} mm from the centre"
            + (
                " (the file's <code>rotor.unbalance_*</code> keys; for the seed this reads "
                "Table 1's 'unbalanced torque mass / slewing radius' as a static unbalance at "
                "the rotor centre, <code>docs/seed-reading.md</code> gives the other reading)"
                if legacy
                else ""
            )
        )
    if ub.couple > 0:
        parts.append(f"a couple unbalance {ub.couple * 1e6:.4g} g mm^2 (kg m^2 x 1e6)")
    for r in d.runout:
        parts.append(
            f"{r.amplitude * 1e6:.4g} &micro;m of {r.harmonic}X runout on the {r.channel} sensor"
        )
    if not parts:
        return "The design states no unbalance and no runout: every response below is zero."
    return "Sources: " + "; ".join(parts) + "."


def _nulled_notch(summary: dict) -> dict:
    """The notch row of a synchronous ``summary`` with what the notch nulls exactly (the
    current in series, the orbit in parallel) as 0 against the own controller's row, not
    rounding noise."""
    from ..analysis.synchronous import nulled

    out = dict(summary["notch"])
    for key in ("current_a", "current_fraction", "displacement_um"):
        out[key] = nulled(out[key], summary[key])
    return out


def _tradeoff(ctx: Context, speed: float):
    """Rows (label, current, fraction, displacement, zone, stable at that speed) of the
    alternatives at one speed, and the rigid-rotor bound text."""
    from ..analysis.synchronous import (
        displacement_zone,
        notch_design,
        nulled,
        sync_response,
        without_notch,
    )
    from ..maneuver.limits import current_limit
    from ..model import closed_loop_family

    d = ctx.design
    lim = current_limit(d)
    base = without_notch(d)
    variants = [
        ("own controller", base),
        ("notch, series (current nulling)", notch_design(base, placement="series", fraction=1.0)),
        ("notch, series, fraction 0.5", notch_design(base, placement="series", fraction=0.5)),
        (
            f"notch, parallel (displacement nulling), gain {min(d.notch.gain, 2.0):g} 1/s",
            notch_design(base, placement="parallel", fraction=1.0, gain=min(d.notch.gain, 2.0)),
        ),
    ]
    rows = []
    for label, v in variants:
        r = sync_response(v, [speed])
        ev = np.linalg.eigvals(closed_loop_family(v).at(speed)[0])
        fam = closed_loop_family(v)
        s = fam.to_s(ev)
        x = float(r.displacement_peak[0])
        i = float(np.abs(r.current).sum(axis=0)[0].max())
        if rows:  # a current (or orbit) the notch nulls exactly prints as 0, not rounding
            i, x = nulled(i, rows[0][1]), nulled(x, rows[0][3])
        rows.append((label, i, i / lim, x, displacement_zone(x, d), bool(s.real.max() < 0)))
    bound = ""
    b, ub = d.bearings, d.unbalance
    sym = b.l_mu == b.l_md and len(set(b.Ki)) == 1 and len(set(b.Kh)) == 1
    if sym and ub.static > 0 and ub.couple == 0 and ub.position == 0 and not d.runout:
        F = ub.static * speed**2
        K = d.rotor.mass * speed**2 + 2 * b.Kh[0]
        xA = d.limits.displacement_zones[0] * b.clearance
        i_min = max(0.0, F - K * xA) / (2 * b.Ki[0])
        e_ok = xA * K / (d.rotor.mass * speed**2)
        bound = (
            f"<p>The force balance of the rigid rotor at 1X, 2 Ki I = -F - (m W^2 + 2 Kh) X, "
            f"ties current to displacement for any controller: with the orbit held in zone A "
            f"(X = {xA * 1e6:.0f} &micro;m against the force) the least current at "
            f"{speed / RPM:.0f} rpm is (F - (m W^2 + 2 Kh) X)/(2 Ki) = <b>{i_min:.3f} A</b> "
            f"({i_min / lim:.2f} of the range). Current nulling keeps zone A only for an "
            f"eccentricity m_u r/m below {e_ok * 1e6:.0f} &micro;m at this speed; this rotor's is "
            f"{ub.static / d.rotor.mass * 1e6:.0f} &micro;m: it must be balanced before the notch "
            f"can be used.</p>"
        )
    return rows, bound


def section_synchronous(ctx: Context) -> Section:
    from ..analysis.synchronous import (
        maneuver_plus_synchronous,
        notch_study,
        nulled,
        synchronous,
        without_notch,
    )

    d = ctx.design
    quick = ctx.options.quick
    sp = np.union1d(np.linspace(d.speed.min, d.speed.max, 41 if quick else 201), ctx.speeds)
    sp = np.union1d(sp, [d.speed.nominal])
    res = synchronous(d, sp)
    nom = res.summary()

    nom = {**nom, "notch": _nulled_notch(nom)}
    m = {
        "speed_rpm": nom["speed_rpm"],
        "current_a": nom["current_a"],
        "displacement_um": nom["displacement_um"],
        "zone": nom["zone"],
        "current_fraction": nom["current_fraction"],
        "notch": {
            "current_a": nom["notch"]["current_a"],
            "displacement_um": nom["notch"]["displacement_um"],
            "zone": nom["notch"]["zone"],
            "current_fraction": nom["notch"]["current_fraction"],
            "certified_stable": None,
            "sensitivity_peak": None,
            "sensitivity_zone": None,
        },
    }
    speeds = sorted({d.speed.nominal, d.speed.max})
    rows = []
    for w in speeds:
        s = res.summary(w)
        sn = _nulled_notch(s)
        for label, r in (("own controller", s), ("with notch", sn)):
            rows.append(
                (
                    fmt(w / RPM, ".0f"),
                    label,
                    fmt(r["current_a"], ".3g"),
                    (
                        fmt(r["current_fraction"], ".2f"),
                        "" if r["current_fraction"] <= 1 else "zoneD",
                    ),
                    fmt(r["displacement_um"], ".1f"),
                    (_zone_text(r["zone"], r["displacement_um"], d), ZONE_CLASS[r["zone"]]),
                    fmt(r["force_n"], ".1f"),
                )
            )
    body = (
        f"<p>{_sources_text(d)} Steady-state response at the rotor's own frequency, from the "
        "closed loop (controller, amplifier, delay"
        + (", sampling" if d.controller.sampled else "")
        + ") evaluated at s = j n W for the same W (one linear solve per speed). Displacement: "
        "the larger of the rotor's orbit radii at the sensor and bearing planes; ISO 14839-2 "
        "judges the displacement at the machine's sensors against the backup clearance Cmin "
        f"(here {d.bearings.clearance * 1e6:.0f} &micro;m, at the bearing planes), "
        "zones A/B/C/D at "
        + "/".join(f"{z:g}" for z in d.limits.displacement_zones)
        + " of it. Current against the linear range min(bias, max - bias) = "
        f"{res.current_limit:.3f} A. The notch is the design's <code>[notch]</code> "
        f"({d.notch.placement}, gain {d.notch.gain:g} 1/s, harmonics "
        f"{', '.join(str(h) for h in d.notch.harmonics)}X), switched on at "
        f"{_on_rpm(d):.0f} rpm.</p>"
        + table(
            [
                "speed (rpm)",
                "loop",
                "current (A)",
                "of range",
                "displacement (&micro;m)",
                "zone",
                "bearing force (N)",
            ],
            rows,
            left=2,
        )
    )
    if res.notch is not None:
        over = res.notch.displacement_peak > d.bearings.clearance
        if np.any(over):
            w0 = float(res.notch.speeds[int(np.flatnonzero(over)[0])])
            body += (
                f"<p class='fail'>With the notch the 1X orbit exceeds the "
                f"{d.bearings.clearance * 1e6:.0f} &micro;m backup clearance from "
                f"{w0 / RPM:.0f} rpm "
                + _largest_text(res.notch.displacement_peak)
                + ": the rotor would touch down. A linear model says nothing beyond "
                "that point.</p>"
            )
    own_z, n_z = nom["zone"], nom["notch"]["zone"]
    if not np.isfinite(nom["notch"]["current_a"]):  # the loop with the notch: unstable here
        body += (
            f"<p class='fail'>With the notch the closed loop is unstable at "
            f"{nom['speed_rpm']:.0f} rpm: no steady 1X response is defined there. The "
            "alternatives at the nominal speed:</p>"
        )
    elif n_z > own_z:
        body += (
            f"<p class='fail'>With the notch the 1X control current is gone "
            f"({nom['notch']['current_a']:.2g} A at {nom['speed_rpm']:.0f} rpm, from "
            f"{nom['current_a']:.3f} A) and the rotor whirls about its inertia axis, pushed out "
            "by the negative stiffness: "
            f"{nom['notch']['displacement_um']:.1f} &micro;m (zone {n_z}) against "
            f"{nom['displacement_um']:.1f} &micro;m (zone {own_z}) without it. The notch trades "
            "current for displacement; the alternatives at the nominal speed:</p>"
        )
    trows, bound = _tradeoff(ctx, d.speed.nominal)
    body += table(
        ["loop", "current (A)", "of range", "displacement (&micro;m)", "zone", "stable here"],
        [
            (
                esc(lab),
                fmt(i, ".3g"),
                fmt(f, ".2f"),
                fmt(x * 1e6, ".1f"),
                (_zone_text(z, x * 1e6, d), ZONE_CLASS[z]),
                "yes" if st else ("no", "zoneD"),
            )
            for lab, i, f, x, z, st in trows
        ],
    )
    body += bound
    if not d.runout:
        probe = _runout_probe(d)
        pr = synchronous(probe, [d.speed.nominal]).summary()
        i_own = float(_channel(probe, "own"))
        i_n = float(_channel(probe, "notch"))
        i_n = nulled(i_n, i_own) if np.isfinite(i_own) else i_n

        def amps(x, spec):
            return f"{x:{spec}} A" if np.isfinite(x) else "unstable (not defined)"

        body += (
            f"<p>Runout probe: 10 &micro;m of 1X runout on the xu sensor alone at "
            f"{d.speed.nominal_rpm:.0f} rpm costs i_xu = {amps(i_own, '.4f')} (worst channel "
            f"{pr['current_channel']} {amps(pr['current_a'], '.4f')}) with the own controller "
            "and "
            + (
                amps(i_n, ".2g")
                if i_n or not np.isfinite(i_n)
                else "0 A (below 1e-9 of it: rounding)"
            )
            + (
                " with the notch (current nulling removes the runout's current too; "
                "the rotor does not move).</p>"
                if d.notch.placement == "series"
                else f" with the notch ({esc(d.notch.placement)} placement).</p>"
            )
        )
        m["runout_probe_xu_10um_a"] = {"own": i_own, "notch": i_n}
    figs = [
        Figure(
            "synchronous_displacement",
            "Peak 1X displacement vs speed with and without the notch, ISO 14839-2 zones",
            lambda: res.plot(),
        ),
        Figure(
            "synchronous_current",
            "Peak 1X control current vs speed with and without the notch, and the linear range",
            lambda: res.plot_current(),
        ),
    ]
    if quick:
        body += (
            "<p class='note'>The notch's stability certificate, sensitivity and whirl modes, "
            "and the maneuvers on top of the synchronous load, are not computed with --quick."
            "</p>"
        )
    else:
        st = notch_study(d, speeds=ctx.speeds)
        c = st.certificate
        so, sn = st.sensitivity_own, st.sensitivity_notch
        m["notch"].update(
            certified_stable=bool(c.stable),
            sensitivity_peak=sn["peak"],
            sensitivity_zone=sn["zone"],
        )
        sch = st.schedule
        body += (
            f"<p><b>The notch in the loop.</b> Rotation T(W) = -M(jW)^-1 of the loop seen by the "
            f"filter ({sch.schedule}), exact at {sch.breakpoints.size} breakpoints ("
            + ", ".join(f"{w / RPM:.0f}" for w in sch.breakpoints)
            + f" rpm) and linear in speed between them, held above; off below "
            f"{sch.on_speed / RPM:.0f} rpm (1.5 times the free-rotor critical speed "
            + ", ".join(f"{w / RPM:.0f}" for w in sch.criticals)
            + f" rpm, or 10 % of the top speed). Stability with the notch from 0 to "
            f"{c.speed_max / RPM:.0f} rpm: "
            + (
                f"<span class='pass'>stable</span> ({c.bound}, {c.n_bands} speed bands)"
                if c.stable
                else f"<span class='fail'>UNSTABLE</span> from {_rpm_text(c.first_unstable_speed)}"
                f" rpm ({c.bound})"
            )
            + f". Worst ISO 14839-3 sensitivity over the range: {_peak_text(so)} without, "
            f"{_peak_text(sn)} with the notch. Smallest loop-at-a-time margins (loops broken at "
            "the sensors) without / with: "
            + _margins_text(st.margins_own, st.margins_notch)
            + ". The notch's own poles sit near the 1X line and move the whirl modes (figure).</p>"
        )
        m["notch"]["margins"] = dict(st.margins_notch)
        m["margins_own"] = dict(st.margins_own)
        figs.append(
            Figure(
                "notch_campbell",
                "Whirl modes without and with the notch, and the notch's poles",
                lambda: st.plot(),
            )
        )
        figs.append(
            Figure(
                "notch_schedule",
                "The notch's phase schedule: eigen-phases of the exact rotation and of its table",
                lambda: st.plot_schedule(),
            )
        )
        mrows = []
        mm = {}
        from ..analysis.modes import max_growth
        from ..model import closed_loop_family

        base = without_notch(d)
        at = np.unique([d.speed.nominal, d.speed.max])
        flown = bool(np.all(max_growth(closed_loop_family(base), at) < 0))
        for name in d.gates.maneuvers if flown else ():  # an unstable loop: no peak defined
            r = maneuver_plus_synchronous(base, name)  # own controller, as the table says
            mm[name] = {k: r[k] for k in ("current_a", "sync_a", "maneuver_a", "fraction")}
            mrows.append(
                (
                    name,
                    esc(r["channel"]),
                    fmt(r["speed_rpm"], ".0f"),
                    fmt(r["sync_a"], ".3f"),
                    fmt(r["maneuver_a"], ".3f"),
                    (fmt(r["current_a"], ".3f"), "" if r["fraction"] <= 1 else "zoneD"),
                    fmt(r["fraction"], ".2f"),
                )
            )
        m["maneuver_plus_sync"] = mm
        if not flown:
            body += (
                "<p class='fail'>Maneuvers on top of the synchronous load: not defined, the "
                "closed loop (own controller) is unstable at "
                + " or ".join(f"{w / RPM:.0f}" for w in at)
                + " rpm.</p>"
            )
        else:
            body += (
                "<p>Maneuvers on top of the synchronous load (own controller): |i_sync| + "
                "max |i_maneuver| per channel, the exact peak of the sum when the 1X phase "
                "relative to the maneuver is free.</p>"
                + table(
                    [
                        "maneuver",
                        "channel",
                        "rpm",
                        "sync (A)",
                        "maneuver (A)",
                        "sum (A)",
                        "of range",
                    ],
                    mrows,
                    left=2,
                )
            )
    ctx.metrics["synchronous"] = _finite(m)
    return Section(
        "synchronous",
        "Unbalance and runout: synchronous response, ISO 14839-2, speed-tracking notch",
        body,
        figs,
    )


def _on_rpm(d) -> float:
    from ..analysis.synchronous import notch_design
    from ..model import notch_schedule

    return notch_schedule(notch_design(d)).on_speed / RPM


def _channel(design, which: str) -> float:
    from ..analysis.synchronous import notch_design, sync_response, without_notch

    # "own": the controller without the notch, as in the tables above
    v = without_notch(design) if which == "own" else notch_design(design)
    return float(sync_response(v, [design.speed.nominal]).current_peak[0, CHANNELS.index("xu")])


def _runout_probe(d):
    """``d`` without unbalance and with 10 um of 1X runout on the xu sensor."""
    from ..design import design_from_dict

    raw = d.to_dict()
    for k in ("unbalance_mass", "unbalance_radius", "unbalance_phase_deg"):
        raw.get("rotor", {}).pop(k, None)
    raw.pop("unbalance", None)
    raw["runout"] = {"xu": {"harmonics": [1], "amplitude_um": [10.0], "phase_deg": [0.0]}}
    return design_from_dict(raw, source=d.source or d.name)


def _largest_text(x) -> str:
    """``(largest 251.3 µm on the speeds evaluated)``; where the loop is unstable at some of
    them the orbit is not defined there, and the text says so instead of printing inf."""
    x = np.asarray(x, float)
    fin = x[np.isfinite(x)]
    big = f"largest {fin.max() * 1e6:.1f} &micro;m" if fin.size else "no finite orbit"
    if fin.size < x.size:
        big += f" where stable; unstable, so not defined, at {x.size - fin.size} of them"
    return f" ({big} on the speeds evaluated)"


def _peak_text(p: dict) -> str:
    """A worst ISO 14839-3 peak in words, or "unstable (not defined) at ..." for inf."""
    if p.get("peak") is None or not np.isfinite(p["peak"]):
        return f"unstable, not defined (zone D; at {p['speed_rpm']:.0f} rpm)"
    return (
        f"{p['peak']:.3f} (zone {p['zone']}, {p['channel']}, {p['freq_hz']:.1f} Hz, "
        f"{p['speed_rpm']:.0f} rpm)"
    )


def _margins_text(own: dict, notch: dict) -> str:
    """``disk 0.397 / 0.414, gain 31.2 / 12.8 dB, phase 23.6 / 24.6 deg``; a loop unstable
    somewhere on the speeds has no margins there (its disk margin is 0): said so."""

    def one(m):
        if not m or not m.get("disk_margin"):
            return None
        return m

    o, n = one(own), one(notch)
    parts = []
    for key, name, spec, unit in (
        ("disk_margin", "disk", ".3f", ""),
        ("gain_margin_db", "gain", ".1f", " dB"),
        ("phase_margin_deg", "phase", ".1f", " deg"),
    ):
        a = "unstable" if o is None else format(o[key], spec)
        b = "unstable" if n is None else format(n[key], spec)
        parts.append(f"{name} {a} / {b}{unit}")
    out = ", ".join(parts)
    if o is None or n is None:
        out += " (unstable: the loop is unstable at some speed, where no margin is defined)"
    return out


def _rpm_text(w) -> str:
    return fmt(None if w is None else w / RPM, ".0f")


def _finite(x):
    """JSON-ready: non-finite numbers (an unstable loop has no steady state) become None."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, float | np.floating):
        return float(x) if np.isfinite(x) else None
    return x


def _zone_text(z: str, x_um: float, d) -> str:
    return f"{z} (contact)" if x_um >= d.bearings.clearance * 1e6 else z
