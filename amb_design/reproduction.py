"""Reproduce the seed paper's Sections 4-5 side by side, and say where and why numbers differ.

:func:`reproduce` runs every case behind a number the paper states (``seed_paper.PAPER_NUMBERS``)
under the default prescribed base and under the paper's Eq. (21) variant, and checks the paper's
qualitative findings (``seed_paper.FINDINGS``) on the results. Nothing is tuned: the design is
the seed preset as ``docs/seed-reading.md`` settles it.

Examples
--------
>>> import amb_design as amb
>>> from amb_design.reproduction import reproduce
>>> rep = reproduce(amb.load_design("seed_table1"))          # doctest: +SKIP
>>> all(f.holds["prescribed"] for f in rep.findings)         # doctest: +SKIP
True
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field

import numpy as np

from ._repr import short_repr
from .design import RPM, Design
from .seed_paper import FINDINGS, PAPER_NUMBERS, PaperNumber

__all__ = ["GAP_EXPLANATIONS", "Finding", "Reproduction", "Row", "reproduce"]

MODELS = ("prescribed", "eq21")
REVERSAL_S = 10.0  # the seed's maneuvers reverse at 10 s

#: The physics behind each kind of gap, quoted by the table and the report.
GAP_EXPLANATIONS: dict[str, str] = {
    "tilt": (
        "Absolute tilts are far below the paper's. With Table 1 read in SI units the tilt "
        "stiffness is k = 2 l_m (k_p l_s - Kh l_m) = 1.7e3 N m/rad (k_p = ks Kad kP Kw Ki = "
        "1.82e6 N/m), so the gyroscopic torque Jp Omega thetadot = 1.44 N m of maneuver A at "
        "3000 rpm tilts the rotor by about 1.44/1.7e3 = 8e-4 rad = 0.05 deg before the integral "
        "action takes it back. The paper's 0.74 deg would be 0.26 mm at the bearing (l_m = 20 mm), "
        "beyond any magnetic-bearing gap: no consistent unit reading of Table 1 found so far gives "
        "it (docs/seed-reading.md). Ratios between cases (speed doubling, A vs B) are what "
        "compares."
    ),
    "current": (
        "Currents are far above the paper's. Carrying Jp Omega thetadot = 1.44 N m with a "
        "differential pair at l_m = 20 mm and Ki = 125 N/A takes Jp Omega thetadot / (2 l_m Ki) "
        "= 0.29 A: the 0.006-0.015 A the paper reports would produce 20-50x less torque than the "
        "gyroscopic torque it must balance."
    ),
    "time": (
        "Our first-phase tilt peaks at the end of the acceleration ramp (5.0 s for A, 4.5 s for "
        "B), where the gyroscopic torque stops growing; the paper's peaks come 0.3-0.5 s earlier, "
        "inside the ramp."
    ),
    "JD": (
        "Under the prescribed base (the default) the base inertia JD cannot enter: the rates "
        "are given, whatever inertia the base has. The paper's Eq. (21) variant makes JD enter "
        "through (1 + Jd/JD) on the bearing torque and (Jp + Jd Jp/JD) Omega on the disturbance; "
        "but Jp + Jd Jp/JD = Jp (1 + Jd/JD), so the factor cancels in the steady torque balance: "
        "Eq. (21) itself predicts the same steady current for C and D, and a tilt that differs "
        "only through the transient. The paper's reported 0.006 -> 0.007 A (x1.26) does not "
        "follow from its own equation."
    ),
    "text": (
        "The paper's own text is inconsistent in places: it calls 0.45 -> 0.98 deg a '77.36% "
        "increase' (it is 118%), and quotes a first-phase peak of 0.75 deg in 4.2 and 0.74 deg "
        "in 4.3 for the same case."
    ),
}


@dataclass(frozen=True)
class Row:
    """One paper number next to ours (``ours``/``ratio`` keyed by base model)."""

    number: PaperNumber
    ours: dict
    ratio: dict
    gap: str


@dataclass(frozen=True)
class Finding:
    """One qualitative finding of the paper and whether it holds here, per base model."""

    key: str
    text: str
    holds: dict
    evidence: dict


@short_repr
@dataclass(frozen=True)
class Reproduction:
    """The reproduction of the seed's Sections 4-5."""

    rows: tuple[Row, ...]
    findings: tuple[Finding, ...]
    runs: dict = field(repr=False)

    def to_dict(self) -> dict:
        """Plain JSON-able dict (numbers in the paper's units)."""
        return {
            "rows": [
                {
                    "key": r.number.key,
                    "section": r.number.section,
                    "figure": r.number.figure,
                    "quantity": r.number.quantity,
                    "unit": r.number.unit,
                    "paper": r.number.value,
                    "ours": r.ours,
                    "ratio": r.ratio,
                    "gap": r.gap,
                }
                for r in self.rows
            ],
            "findings": [
                {"key": f.key, "text": f.text, "holds": f.holds, "evidence": f.evidence}
                for f in self.findings
            ],
        }

    def _range_note(self, gap: str) -> str:
        if gap == "JD":  # a mix of tilts and currents: the relation C vs D is the point
            return ""
        rows = [x for x in self.rows if x.gap == gap and x.ratio["prescribed"] not in (None, 0)]
        main = [x.ratio["prescribed"] for x in rows if x.number.measure != "peak_cross_current"]
        if not main:
            return ""
        note = f" Measured here, ours/paper (prescribed base): {min(main):.3g} to {max(main):.3g}"
        cross = [x.ratio["prescribed"] for x in rows if x.number.measure == "peak_cross_current"]
        if cross:
            note += (
                f"; the cross-axis coupling current alone comes close ({cross[0]:.3g}), being "
                "small in both"
            )
        return note + "."

    def to_markdown(self) -> str:
        """The table, the findings and the explanation of the gaps, as markdown."""
        lines = [
            "| sec. | fig. | quantity | unit | paper | ours (prescribed base) | ratio | "
            "ours (Eq. 21 variant) | ratio | gap |",
            "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
        ]
        for r in self.rows:
            n = r.number
            lines.append(
                f"| {n.section} | {n.figure} | {n.quantity} | {n.unit} | {n.value:g} | "
                + " | ".join(f"{_g(r.ours[m])} | {_g(r.ratio[m])}" for m in MODELS)
                + f" | {r.gap} |"
            )
        lines += [
            "",
            "| finding | holds (prescribed) | holds (Eq. 21) | evidence |",
            "| --- | --- | --- | --- |",
        ]
        for f in self.findings:
            ev = "; ".join(f"{k}: {v}" for k, v in f.evidence.items())
            lines.append(
                f"| {f.text} | {_yn(f.holds['prescribed'])} | {_yn(f.holds['eq21'])} | {ev} |"
            )
        lines += ["", "## Why the numbers differ", ""]
        lines += [f"- **{k}**: {v}{self._range_note(k)}" for k, v in GAP_EXPLANATIONS.items()]
        return "\n".join(lines) + "\n"

    def to_html(self) -> str:
        """The same, as HTML for the report."""
        e = html.escape
        head = (
            "<tr><th class='l'>sec.</th><th class='l'>fig.</th><th class='l'>quantity</th>"
            "<th>unit</th><th>paper</th><th>ours (prescribed)</th><th>ratio</th>"
            "<th>ours (Eq. 21)</th><th>ratio</th></tr>"
        )
        body = "".join(
            f"<tr><td class='l'>{r.number.section}</td><td class='l'>{r.number.figure}</td>"
            f"<td class='l'>{e(r.number.quantity)}</td><td>{r.number.unit}</td>"
            f"<td>{r.number.value:g}</td>"
            + "".join(f"<td>{_g(r.ours[m])}</td><td>{_g(r.ratio[m])}</td>" for m in MODELS)
            + "</tr>"
            for r in self.rows
        )
        fhead = (
            "<tr><th class='l'>finding</th><th>prescribed</th><th>Eq. 21</th>"
            "<th class='l'>evidence</th></tr>"
        )
        fbody = "".join(
            f"<tr><td class='l'>{e(f.text)}</td>"
            + "".join(
                f"<td class='{'pass' if f.holds[m] else 'fail'}'>{_yn(f.holds[m])}</td>"
                for m in MODELS
            )
            + f"<td class='l'>{e('; '.join(f'{k}: {v}' for k, v in f.evidence.items()))}</td></tr>"
            for f in self.findings
        )
        gaps = "".join(
            f"<li><b>{e(k)}</b>: {e(v + self._range_note(k))}</li>"
            for k, v in GAP_EXPLANATIONS.items()
        )
        return (
            "<p>Every number the paper states in Sections 4.2-5, next to this toolkit's value for "
            "the seed design under the default prescribed base and under the paper's Eq. (21) "
            "variant; ratio = ours / paper. Maneuvers about x; 'peak' is the first-phase peak "
            "(before the 10 s reversal) unless the quantity says otherwise; currents are the "
            "x-channel control current (no bias).</p>"
            f"<table>{head}{body}</table><h3>The paper's findings</h3>"
            f"<table>{fhead}{fbody}</table><h3>Why the numbers differ</h3><ul>{gaps}</ul>"
        )

    def plot(self, ax=None):
        """Ratio ours/paper of every nonzero paper number, log scale, per base model; each row
        named in words (section, figure, quantity)."""
        import matplotlib.pyplot as plt

        from ._plot import fix_margins, legend_below, plain_log

        rows = [r for r in self.rows if r.number.value != 0]
        own = ax is None
        fig = plt.figure(figsize=(10.0, 1.6 + 0.24 * len(rows))) if own else ax.figure
        ax = fig.add_subplot(111) if own else ax
        y = np.arange(len(rows))
        for k, m in enumerate(MODELS):
            v = [r.ratio[m] if r.ratio[m] and r.ratio[m] > 0 else np.nan for r in rows]
            ax.scatter(
                v,
                y + 0.15 * (k - 0.5),
                label=f"{m} base" if m != "eq21" else "Eq. (21) base",
                s=18,
                zorder=3,
            )
        ax.axvline(1.0, color="k", lw=0.8)
        ax.set_xscale("log")
        labels = [
            f"\u00a7{r.number.section} Fig. {r.number.figure}: {r.number.quantity} "
            f"({r.number.unit})"
            for r in rows
        ]
        ax.set_yticks(y, labels, fontsize=7)
        ax.set_ylim(len(rows) - 0.5, -0.5)
        plain_log(ax.xaxis)
        ax.set_xlabel("ratio ours / paper (-)")
        zero = [r for r in self.rows if r.number.value == 0]
        ax.set_title(
            "The seed paper's numbers against this toolkit (1 = agreement)"
            + (
                f"\nnot drawn: {len(zero)} row(s) where the paper gives 0 (no ratio; see the table)"
                if zero
                else ""
            ),
            fontsize=10,
        )
        ax.grid(True, axis="x", which="both", alpha=0.3)
        if own:
            fix_margins(fig, left=4.3, right=0.3, top=0.6 if zero else 0.4, bottom=0.95)
        legend_below(ax, ncol=2)
        return fig


def _g(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.3g}"


def _yn(b: bool) -> str:
    return "yes" if b else "NO"


def _case_design(design: Design, model: str, jd_case: str) -> Design:
    changes = {"base.model": model}
    if jd_case == "D":  # Jd/JD = 0.2, i.e. (1 + Jd/JD) = 1.2 (paper Section 4.5)
        changes["base.JD"] = design.rotor.Jd / 0.2
    return design.updated(changes)


def _run(design: Design, case: dict, model: str, dt: float | None = None):
    from .feedforward import feedforward_compensator
    from .maneuver import maneuver_A, maneuver_B, simulate

    d = _case_design(design, model, case["JD_case"])
    speed = case["speed_rpm"] * RPM
    prof = (maneuver_A if case["maneuver"] == "A" else maneuver_B)(case["axis"])
    ff = None
    if case["lam"]:
        ff = feedforward_compensator(d, speed, lam=case["lam"])
    return simulate(d, prof, speed=speed, feedforward=ff, dt=dt)


def _measure(r, measure: str) -> float:
    t = r.t
    early = t < REVERSAL_S
    late = ~early
    beta, alpha = np.abs(r.beta), np.abs(r.alpha)
    ix, iy = np.abs(r.current[:, 0]), np.abs(r.current[:, 2])
    if measure == "peak_tilt":
        return math.degrees(beta[early].max())
    if measure == "peak_tilt_late":
        return math.degrees(beta[late].max())
    if measure == "time_of_peak":
        return float(t[early][int(np.argmax(beta[early]))])
    if measure == "peak_cross_tilt":
        return math.degrees(alpha.max())
    if measure == "peak_current":
        return float(ix[early].max())
    if measure == "peak_cross_current":
        return float(iy[early].max())
    if measure == "steady_current":
        st = r.steady
        return abs(st["i_xu"]) if st else float("nan")
    raise ValueError(f"unknown measure {measure!r}")


def _gap(n: PaperNumber) -> str:
    if n.key.startswith("s45"):
        return "JD"
    if n.unit == "deg":
        return "tilt"
    if n.unit == "A":
        return "current"
    return "time"


def reproduce(design: Design, quick: bool = False) -> Reproduction:
    """Run the paper's cases under both base models and compare.

    Parameters
    ----------
    design : Design
        The seed design (``load_design("seed_table1")``); other designs run the same cases.
    quick : bool
        Sample the runs on a 1 ms grid instead of the default step (the runs stay exact at the
        grid points; sampled peaks move by well under 1 %).

    Returns
    -------
    Reproduction
    """
    runs: dict = {}

    def get(case: dict, model: str):
        key = (tuple(sorted(case.items())), model)
        if key not in runs:
            runs[key] = _run(design, case, model, 1e-3 if quick else None)
        return runs[key]

    rows = []
    for n in PAPER_NUMBERS:
        ours, ratio = {}, {}
        for m in MODELS:
            v = _measure(get(n.case, m), n.measure)
            ours[m] = v
            ratio[m] = v / n.value if n.value else None
        rows.append(Row(n, ours, ratio, _gap(n)))

    def val(key: str, model: str) -> float:
        return next(r.ours[model] for r in rows if r.number.key == key)

    base = {"maneuver": "A", "axis": "x", "speed_rpm": 3000.0, "JD_case": "C", "lam": 0.0}
    findings = []
    for key, text in FINDINGS:
        holds, ev = {}, {}
        for m in MODELS:
            if key == "B_tilts_more_than_A":
                a, b = val("s43_A_first", m), val("s43_B_first", m)
                holds[m], ev[m] = b > a, f"B/A = {b / a:.3f}"
            elif key == "tilt_grows_with_speed":
                a, b = val("s44_2000_tilt", m), val("s44_4000_tilt", m)
                holds[m], ev[m] = b > a, f"4000/2000 rpm = {b / a:.3f}"
            elif key == "JD_barely_changes_tilt":
                c, d = val("s45_C_tilt", m), val("s45_D_tilt", m)
                rel = abs(d - c) / c
                holds[m], ev[m] = rel < 0.05, f"|D - C|/C = {rel:.4f}"
            elif key == "JD_raises_current":
                c, d = val("s45_C_current", m), val("s45_D_current", m)
                holds[m], ev[m] = d > c * (1 + 1e-6), f"D/C = {d / c:.3f}"
            elif key == "lambda_half_halves":
                r0, r5 = val("s5_lam0_tilt", m), val("s5_lam05_tilt", m)
                holds[m], ev[m] = abs(r5 / r0 - 0.5) < 0.02, f"ratio {r5 / r0:.4f}"
            elif key == "lambda_one_cancels":
                r0, r1 = val("s5_lam0_tilt", m), val("s5_lam1_tilt", m)
                holds[m], ev[m] = r1 / r0 < 0.01, f"ratio {r1 / r0:.2e}"
            elif key == "single_axis_barely_moves_other":
                r = get(base, m)
                cross = _measure(r, "peak_cross_tilt") / math.degrees(np.abs(r.beta).max())
                holds[m], ev[m] = cross < 0.1, f"peak |alpha|/peak |beta| = {cross:.4f}"
        findings.append(Finding(key, text, holds, ev))
    return Reproduction(tuple(rows), tuple(findings), runs)
