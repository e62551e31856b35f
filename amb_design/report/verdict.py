"""The report's verdict: the gates of ``python -m amb_design.gates``, run on the design, as the
table the report opens with (failing cells marked), and the seed's identity by content hash."""

from __future__ import annotations

import hashlib
import math
from importlib import resources

from ..design import Design, list_presets
from .page import Context, Section, esc, table

__all__ = ["preset_of", "section_verdict"]


def _preset_hashes() -> dict[str, str]:
    root = resources.files("amb_design.presets")
    return {
        name: hashlib.sha256(root.joinpath(f"{name}.toml").read_bytes()).hexdigest()
        for name in list_presets()
    }


def preset_of(design: Design) -> str | None:
    """The preset ``design`` IS (its content hash equals that preset file's SHA-256), or None.

    A copy of a preset that keeps its name but changes anything is a user's design: not the
    seed (no seed title, no paper reproduction, its own output folder).

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.report.verdict import preset_of
    >>> preset_of(amb.load_design("seed_table1"))
    'seed_table1'
    >>> print(preset_of(amb.load_design().updated({"controller.kD": 0.03})))
    None
    """
    for name, h in _preset_hashes().items():
        if design.sha256 == h:
            return name
    return None


def _gates(ctx: Context):
    if "gates" not in ctx.cache:
        from ..gates import evaluate_gates

        ctx.cache["gates"] = evaluate_gates(ctx.design)
    return ctx.cache["gates"]


def _cell(g) -> str:
    from ..gates.results import GateResult

    u = f" {esc(g.unit)}" if g.unit else ""
    return f"{esc(GateResult.fmt(g.measured))}{u}"


def section_verdict(ctx: Context) -> Section:
    """The gates' table and the overall PASS/FAIL (the report opens with it)."""
    rep = _gates(ctx)
    rows = []
    for g in rep.gates:
        status = ("PASS", "pass") if g.passed else ("FAIL", "fail")
        lim = f"{esc(g.op)} {esc(g.limit if isinstance(g.limit, str) else g.fmt(g.limit))}"
        rows.append(
            (
                esc(g.name),
                status,
                (_cell(g), "" if g.passed else "failcell"),
                lim + (f" {esc(g.unit)}" if g.unit else ""),
                esc(g.where),
                esc(g.detail),
                esc(g.basis),
            )
        )
    ctx.metrics["gates"] = {
        "passed": bool(rep.passed),
        "n_failed": len(rep.failed),
        "gates": [
            {
                "name": g.name,
                "passed": bool(g.passed),
                "measured": _plain(g.measured),
                "limit": _plain(g.limit),
                "unit": g.unit,
                "where": g.where,
                "detail": g.detail,
                "basis": g.basis,
                "group": g.group,
            }
            for g in rep.gates
        ],
        "notes": list(rep.notes),
    }
    verdict = (
        f'<p class="verdict pass">PASS: all {len(rep.gates)} gates pass</p>'
        if rep.passed
        else f'<p class="verdict fail">FAIL: {len(rep.failed)} of {len(rep.gates)} gates fail '
        f"({esc(', '.join(g.name for g in rep.failed))})</p>"
    )
    notes = "".join(f"<li>{esc(n)}</li>" for n in rep.notes)
    body = (
        verdict
        + "<p>The gates of <code>python -m amb_design.gates</code> on this design file (its "
        "<code>[gates]</code> limits). Stability over the speed range is proved by the speed "
        "certificate (continuous designs); peaks and margins are exact over all frequencies "
        "and searched over speed and over the uncertainty box: a FAIL there is a "
        "counterexample, a PASS is not proved between the points evaluated.</p>"
        + table(
            ["gate", "verdict", "measured", "limit", "where", "detail", "basis"],
            rows,
            text=(4, 5, 6),
        )
        + (f"<ul class='note'>{notes}</ul>" if notes else "")
    )
    return Section("verdict", "Verdict: the gates", body)


def _plain(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
