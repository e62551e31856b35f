"""Build the design report: sections of HTML and figures, and the metrics they measure."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .. import __version__
from .._output import (
    canonical_json,
    decimate_lines,
    figure_bytes,
    png_data_uri,
    report_dir,
    safe_name,
    snap_data,
)
from .._plot import RASTER_DPI
from .._repr import short_repr
from ..design import RPM, Design, list_presets, load_design
from .page import QUICK_FIGURES, Context, ReportOptions, Section, esc, fmt, fmt3, micro, table
from .sections import SECTIONS as ANALYSIS_SECTIONS
from .verdict import preset_of, section_verdict

__all__ = ["SCHEMA_VERSION", "Report", "ReportOptions", "load_schema", "make_report"]

SCHEMA_VERSION = "1.0"

_RC = {"legend.loc": "upper right", "path.simplify_threshold": 0.5}
#: Resolution of the PNG figures (full and --quick alike: an 8 in figure is 880 px wide).
FIGURE_DPI = RASTER_DPI


def _jsonschema():
    """``jsonschema``, imported without its optional IRI format checker: where
    ``rfc3987-syntax`` is installed (JupyterLab pulls it in) importing it compiles some forty
    grammars, about 4 s of CPU per report. The report validates structure, not formats, so the
    checker is never used; the module stays importable for everything else."""
    import sys

    if "jsonschema" in sys.modules or "rfc3987_syntax" in sys.modules:
        import jsonschema

        return jsonschema
    sys.modules["rfc3987_syntax"] = None  # an ImportError for jsonschema's optional import
    try:
        import jsonschema
    finally:
        del sys.modules["rfc3987_syntax"]
    return jsonschema


def load_schema() -> dict:
    """The JSON schema of ``metrics.json`` shipped with the package."""
    text = resources.files("amb_design.report").joinpath("metrics.schema.json").read_text()
    return json.loads(text)


@short_repr
@dataclass(frozen=True)
class Report:
    """A finished report.

    Attributes
    ----------
    out_dir : pathlib.Path
        Where ``index.html``, ``metrics.json`` and the figures were written.
    metrics : dict
        The content of ``metrics.json``.
    summary : str
        The one-screen summary printed at the end.
    figures : tuple of str
        Figure names (each written as ``<name>.png`` and ``<name>.svg``).
    seconds : float
        Wall time of the run.
    """

    out_dir: Path
    metrics: dict
    summary: str
    figures: tuple[str, ...]
    seconds: float


# --------------------------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------------------------


def _controller_tables(c) -> str:
    """The controller's structure as HTML: the PID gains per channel (with the cross-feedback
    and the schedule when present), or the user system's size and poles."""
    if c.type == "pid":
        out = table(
            ["channel", "kP", "kI (1/s)", "kD (s)", "N (rad/s)"],
            [
                (ch, fmt(g.kP), fmt(g.kI), fmt(g.kD), fmt(g.N))
                for ch, g in zip(("xu", "xd", "yu", "yd"), c.channels, strict=True)
            ],
        )
        if c.cross is not None:
            x = c.cross
            out += (
                "<p>Tilt cross-feedback, scaled by the rotor speed W (positive kD opposes "
                "the gyroscopic coupling):</p>"
            ) + table(
                ["kP (s/rad)", "kD (s<sup>2</sup>/rad)", "N (rad/s)"],
                [(fmt(x.kP), fmt(x.kD), fmt(x.N))],
            )
        if c.schedule is not None:
            sch = c.schedule
            names = [n for n, _ in sch.gains]
            out += "<p>Gain schedule (linear between breakpoints, constant outside):</p>" + table(
                ["speed (rpm)", *names],
                [
                    (fmt(w / RPM, ".6g"), *(fmt(sch.values(n)[j]) for n in names))
                    for j, w in enumerate(sch.speeds)
                ],
            )
        return out
    K = c.lti()
    poles = np.linalg.eigvals(K.A) if K.nstates else np.zeros(0)
    kind = "state space" if c.type == "ss" else "transfer function"
    shape = f"{K.noutputs}x{K.ninputs}"
    return table(
        ["controller", "size", "states", "slowest / fastest pole (rad/s)"],
        [
            (
                esc(f"user {kind}"),
                esc(shape + (" (on every channel)" if shape == "1x1" else "")),
                str(c.n_states),
                (
                    fmt(float(np.min(np.abs(poles))), ".4g")
                    + " / "
                    + fmt(float(np.max(np.abs(poles))), ".4g")
                )
                if poles.size
                else "static",
            )
        ],
    )


def section_design(ctx: Context) -> Section:
    d = ctx.design
    r, b, s, a, c = d.rotor, d.bearings, d.sensors, d.amplifier, d.controller
    rows = [
        ("rotor mass m", fmt(r.mass, ".4g", "kg")),
        ("polar moment Jp", fmt(r.Jp, ".4g", "kg m<sup>2</sup>")),
        ("transverse moment Jd", fmt(r.Jd, ".4g", "kg m<sup>2</sup>")),
        ("Jp / Jd", fmt(r.Jp / r.Jd, ".4g")),
        ("current stiffness Ki (xu, xd, yu, yd)", ", ".join(fmt(x, ".4g") for x in b.Ki) + " N/A"),
        ("negative stiffness Kh", ", ".join(fmt(x, ".4g") for x in b.Kh) + " N/m"),
        ("bearing planes l_mu, l_md", f"{fmt(b.l_mu * 1e3, '.4g')}, {fmt(b.l_md * 1e3, '.4g')} mm"),
        ("sensor planes l_su, l_sd", f"{fmt(s.l_su * 1e3, '.4g')}, {fmt(s.l_sd * 1e3, '.4g')} mm"),
        ("backup-bearing clearance", fmt(b.clearance * 1e6, ".4g", "&micro;m")),
        (
            "bias / maximum coil current",
            f"{fmt(b.bias_current, '.4g')} / {fmt(b.max_current, '.4g')} A",
        ),
        ("sensor ks, ADC Kad", f"{fmt(s.ks, '.4g')} V/m, {fmt(s.adc_gain, '.5g')} counts/V"),
        (
            "amplifier Kw, tau_w",
            f"{fmt(a.gain, '.4g')} A/count, {fmt(a.time_constant * 1e6, '.4g')} &micro;s",
        ),
        (
            "proportional stiffness ks Kad kP Kw Ki",
            fmt(d.loop_gain_per_m[0], ".4g", "N/m") if c.type == "pid" else "n/a (user controller)",
        ),
        (
            "speed range (nominal)",
            f"{fmt(d.speed.min_rpm, '.5g')} to {fmt(d.speed.max_rpm, '.5g')} rpm "
            f"({fmt(d.speed.nominal_rpm, '.5g')})",
        ),
        ("base model, JD", f"{esc(d.base.model)}, {fmt(d.base.JD, '.4g')} kg m<sup>2</sup>"),
        ("pivot offset", ", ".join(fmt(x, ".3g") for x in d.base.pivot_offset) + " m"),
    ]
    gains = _controller_tables(c)
    kind = {
        "pid": "decentralized PID",
        "ss": f"user state space, {c.n_states} states",
        "tf": f"user transfer function per channel, {c.n_states} states",
    }[c.type]
    ctrl = (
        f"Controller: {esc(kind)} on ADC counts, "
        + (
            f"sampled at Ts = {fmt(c.Ts * 1e6, '.4g')} &micro;s with {c.delay_samples} sample(s) "
            f"of computation delay ({esc(c.discretization)} discretization)"
            if c.sampled
            else "continuous-time"
        )
        + (
            f", extra loop delay {fmt(c.delay * 1e6, '.4g')} &micro;s "
            f"(Pad&eacute; order {c.pade_order})"
            if c.delay
            else ""
        )
        + "."
    )
    unc = ""
    if d.uncertainty:
        unc = "<h3>Uncertainty box</h3>" + table(
            ["parameter", "low", "high", "meaning"],
            [
                (k, fmt(lo), fmt(hi), "s" if k == "delay" else "factor of nominal")
                for k, (lo, hi) in d.uncertainty.items()
            ],
            text=(3,),
        )
    assumed = _assumed_lines(d)
    if assumed:
        unc += "<h3>Values the design file marks ASSUMED</h3>" + table(
            ["key", "value", "the file's note"], assumed, text=(2,)
        )
    body = table(["quantity", "value"], rows) + f"<p>{ctrl}</p>" + gains + unc
    return Section("design", "Design summary (units stated)", body)


def _assumed_lines(d: Design) -> list[tuple[str, str, str]]:
    """(key, value, comment) of every line of the design file whose comment says ASSUMED."""
    import re

    text = ""
    if d.source.startswith("preset:"):
        name = d.source.split(":", 1)[1]
        text = resources.files("amb_design.presets").joinpath(f"{name}.toml").read_text()
    elif d.source and Path(d.source).is_file():
        text = Path(d.source).read_text(encoding="utf-8", errors="replace")
    out: list[list[str]] = []
    table_name, last, header = "", None, False
    for line in text.splitlines():
        m = re.match(r"\s*\[([^\]]+)\]", line)
        if m:
            table_name, last, header = m.group(1), None, True
            continue
        c = re.match(r"\s*#(.*)$", line)
        if c:
            note = c.group(1).strip()
            if last is not None:  # continuation of a key's comment
                last[2] += " " + note
            elif header and "ASSUMED" in note:  # a whole table is assumed
                last = [table_name, "(the whole table)", note]
                out.append(last)
            continue
        header = False
        m = re.match(r"\s*([A-Za-z_]\w*)\s*=\s*([^#]+?)\s*#(.*)$", line)
        if m and "ASSUMED" in m.group(3):
            key = f"{table_name}.{m.group(1)}" if table_name else m.group(1)
            last = [key, m.group(2), m.group(3).strip()]
            out.append(last)
        elif line.strip():
            last = None
    return [(esc(k), esc(v), esc(n)) for k, v, n in out]


def section_assumptions(ctx: Context) -> Section:
    d = ctx.design
    base = {
        "prescribed": "Prescribed base motion (default): the spacecraft's body rates and angular "
        "accelerations are inputs; the relative tilts see "
        "W_beta = +Jp&Omega;&theta;&#775;x &minus; Jd&theta;&#776;y and "
        "W_alpha = &minus;Jp&Omega;&theta;&#775;y &minus; Jd&theta;&#776;x.",
        "eq21": "The seed paper's Eq. (21) variant: bearing torques scaled by (1 + Jd/JD), "
        "disturbance (Jp + Jd Jp/JD)&Omega;&theta;&#775;, no acceleration term.",
        "coupled": "Coupled free base of inertia JD, driven by attitude torques (and an optional "
        "PD attitude loop) and by the bearing reaction.",
    }[d.base.model]
    items = [
        "Rigid rotor, 4 DOF q = [x, &beta;, y, &alpha;] relative to the stator; &beta; about y, "
        "&alpha; about x; gyroscopic coupling Jp&Omega;; gravity and air friction neglected "
        "(space).",
        "Bearings linearized per channel: F = Ki i + Kh d; decentralized control per bearing "
        "channel (xu, xd, yu, yd) through sensor ks, ADC Kad, PID with incomplete derivative, "
        "amplifier Kw/(&tau;s+1).",
        base,
        "Controller dynamics are kept in every eigenvalue and response (not frozen equivalent "
        "stiffness and damping).",
        "The design file follows how this project reads the seed paper "
        "(<code>docs/seed-reading.md</code> in the repository); values marked ASSUMED in the "
        "file are not from the paper.",
    ]
    return Section(
        "assumptions",
        "Model assumptions",
        "<ul>" + "".join(f"<li>{i}</li>" for i in items) + "</ul>",
    )


SECTIONS: list[tuple[str, Callable[[Context], Section]]] = [
    ("verdict (gates)", section_verdict),
    ("design summary", section_design),
    ("model assumptions", section_assumptions),
]

#: Sections that simulate the closed loop in time: not run for an unstable design.
TIME_SECTIONS = ("maneuvers A/B", "maneuver envelope", "feedforward")
_TIME_TITLES = {
    "maneuvers A/B": ("maneuvers", "Maneuvers A and B with limits"),
    "maneuver envelope": ("envelope", "Maneuver envelope"),
    "feedforward": ("feedforward", "Feedforward of base motion"),
}


def _run_section(name: str, fn, ctx: Context) -> Section:
    """Run a section; a time-domain section of an unstable design says so instead."""
    if name in TIME_SECTIONS:
        from .sections import _analysis

        a = _analysis(ctx)
        if not a.stable:
            sid, title = _TIME_TITLES[name]
            return Section(
                sid,
                title,
                "<p class='fail'>Not simulated: the closed loop is unstable "
                f"({esc(a.stability.statement)}); a time response is not defined.</p>",
            )
    return fn(ctx)


def _register_optional_sections() -> None:
    """Add the analysis, maneuver, feedforward and reproduction sections."""
    for name, fn in ANALYSIS_SECTIONS:
        if all(n != name for n, _ in SECTIONS):
            SECTIONS.append((name, fn))


# --------------------------------------------------------------------------------------------
# driver
# --------------------------------------------------------------------------------------------
def _defaults_for_missing(metrics: dict) -> None:
    """Fill keys a section could not compute with explicit nulls, so the schema still holds."""
    metrics.setdefault("modes", [])
    metrics.setdefault(
        "stability",
        {"stable": False, "min_damping_ratio": None, "first_unstable_speed_rpm": None},
    )
    metrics.setdefault("sensitivity", {})
    metrics.setdefault("margins", {})
    metrics.setdefault("maneuvers", {})
    metrics.setdefault(
        "feedforward",
        {
            "lambda": None,
            "worst_case_peak_tilt_deg": {"none": None, "0.5": None, "1": None, "robust": None},
        },
    )


def make_report(
    design: Design | str = "seed_table1",
    out: str | Path | None = None,
    speeds_rpm: Sequence[float] | None = None,
    quick: bool = False,
    progress: bool = False,
    stream=None,
    workers: int | None = 1,
) -> Report:
    """Make the design report: ``index.html``, ``metrics.json`` and figures in ``out``.

    Parameters
    ----------
    design : Design or str
        A design or a preset name / TOML path.
    out : path, optional
        Output folder; default ``reports/<name>``, ``<name>`` the design name made safe as a
        folder name (:func:`amb_design._output.safe_name`: one path component, never hidden).
        Written all-or-nothing: built in a hidden folder beside it and renamed into place at
        the end. An existing folder is replaced only when it holds an earlier report (its
        ``.amb_design-report`` marker) and nothing else; files, links, mount points and the
        current working folder are never replaced (``InputError`` on ``out``, raised before
        anything is computed).
    speeds_rpm : sequence of float, optional
        Speeds of the sweeps (rpm); default a grid over the design's speed range.
    quick : bool
        A fast look: coarser grids, smaller scenario sets, no maneuver envelope and no rerun
        of the seed paper's cases, and only the key figures (``QUICK_FIGURES``), as PNG. The
        gates (the verdict, the worst case over the box) run as in a full report.
    progress : bool
        Print each section's time to ``stream`` (default stderr) as it finishes.
    workers : int or None
        Processes (1 or 2): with 2 the feedforward and the reproduction (``SIDE_LANE``) run in
        a forked child beside the other sections, and the figures are drawn by two processes
        (:mod:`amb_design.report.lanes`; Linux; the results are the same). None: 2 where two
        cores are free, else 1. The command line uses None.

    Returns
    -------
    Report

    Raises
    ------
    DesignError
        For a bad design, before anything is computed or written.
    InputError
        For bad ``speeds_rpm`` or an ``out`` that must not be replaced, before anything is
        computed.
    """
    t0 = time.perf_counter()
    d = design if isinstance(design, Design) else load_design(design)
    if speeds_rpm is not None:
        speeds_rpm = check_speeds_rpm(speeds_rpm)
    opts = ReportOptions(speeds_rpm=speeds_rpm, quick=quick)
    ctx = Context(d, opts, opts.speed_grid(d))
    stream = stream or sys.stderr
    out = Path(out) if out is not None else default_out(d, quick)
    writer = report_dir(
        out,
        design=d.name,
        version=__version__,
        guard=lambda m: _refuse_preset_folder(m, out, d),
        extra={"preset": preset_of(d) == d.name, "matplotlib": _matplotlib_version()},
    )
    writer.vet()  # refuse a target that must not be replaced before computing anything
    import warnings

    from ..errors import SpeedWarning

    with warnings.catch_warnings():
        # speeds here come from rpm (--speeds), never a unit slip; a speed beyond the range is
        # said on the page and in the summary
        warnings.simplefilter("ignore", SpeedWarning)
        return _compute_and_write(ctx, d, quick, progress, stream, writer, t0, workers)


def _matplotlib_version() -> str:
    """The version that draws the figures (their bytes depend on it; the marker records it)."""
    import matplotlib

    return matplotlib.__version__


def default_out(design: Design, quick: bool = False) -> Path:
    """``reports/<name>``, the name made safe; a design that takes a preset's name without
    being that preset (its content hash differs) gets ``reports/<name>-<first 8 hex of its
    SHA-256>``: a user's design never writes over a preset's report. A ``quick`` report goes
    to ``<that>-quick``: it never replaces the full report (the committed seed report).

    Examples
    --------
    >>> import amb_design as amb
    >>> str(default_out(amb.load_design("seed_table1")))
    'reports/seed_table1'
    >>> str(default_out(amb.load_design("seed_table1"), quick=True))
    'reports/seed_table1-quick'
    >>> d = amb.load_design().updated({"controller.kD": 0.03})
    >>> str(default_out(d)) == f"reports/seed_table1-{d.sha256[:8]}"
    True
    """
    name = safe_name(design.name)
    # a name that only LOOKS like a preset's once made safe ("seed_table1.", "seed_table1 ")
    # takes that preset's folder name too: the same rule
    twin = {safe_name(p): p for p in list_presets()}.get(name)
    if twin is not None and preset_of(design) != twin:
        name = f"{name}-{design.sha256[:8]}"
    return Path("reports") / (f"{name}-quick" if quick else name)


def _refuse_preset_folder(marker: dict, target, design: Design) -> None:
    """A folder holding a preset's report is replaced only by that preset's report (checked
    when the target is vetted and again just before the swap)."""
    from ..errors import InputError

    marker = marker or {}
    old = marker.get("design")
    # the marker says whether that report was of the preset itself ("preset"); a marker
    # without the key (an older version's) is taken to be the preset's
    if old in list_presets() and marker.get("preset", True) and preset_of(design) != old:
        raise InputError(
            "out",
            f"{str(target)!r} holds the report of the preset {old!r}; this design is "
            "not that preset (its content differs), and a user's design never replaces a "
            "preset's report; give another --out",
        )


#: Most speeds ``--speeds`` may list (each costs an eigen- and frequency sweep).
MAX_SPEEDS = 400


def check_speeds_rpm(speeds_rpm: Sequence[float]) -> tuple[float, ...]:
    """Validated, sorted, unique speeds (rpm): 1 to ``MAX_SPEEDS`` finite values in
    [0, ``amb_design.design.MAX_SPEED_RPM``]. Raises ``InputError`` on ``speeds``."""
    from ..design import MAX_SPEED_RPM
    from ..errors import InputError

    try:
        sp = np.asarray(list(speeds_rpm), float).ravel()
    except (TypeError, ValueError, OverflowError):
        raise InputError("speeds", "expected numbers (rpm)") from None
    if sp.size == 0 or sp.size > MAX_SPEEDS:
        raise InputError("speeds", f"expected 1 to {MAX_SPEEDS} speeds (rpm); got {sp.size}")
    bad = sp[~(np.isfinite(sp) & (sp >= 0) & (sp <= MAX_SPEED_RPM))]
    if bad.size:
        raise InputError(
            "speeds",
            f"expected finite speeds in [0, {MAX_SPEED_RPM:g}] rpm; got {float(bad[0]):g}",
        )
    return tuple(float(x) for x in np.unique(sp))


#: Sections a second process computes (with their figures) when two cores are free: the
#: longest ones that share nothing with the analysis.
SIDE_LANE = ("feedforward", "seed reproduction")
#: Fewest figures worth a second process for drawing.
_MIN_SPLIT_FIGURES = 4


def _workers(workers: int | None) -> int:
    """1 or 2 processes: ``workers`` if given (capped), else 2 where fork works and two cores
    are free to this process."""
    from .lanes import available_cores, can_fork

    if not can_fork():
        return 1
    if workers is None:
        return 2 if available_cores() >= 2 else 1
    return max(1, min(2, int(workers)))


def _render(f, quick: bool) -> None:
    """Draw a report figure to PNG (and SVG unless ``quick``) bytes, in place."""
    import matplotlib.pyplot as plt

    from .._plot import mark_lone_points, note_empty_axes

    fig = f.figure()
    mark_lone_points(fig)  # a curve over one speed
    note_empty_axes(fig)  # an unstable loop: nothing defined to draw
    snap_data(fig)  # same bytes on every machine (before thinning: near-ties become ties)
    decimate_lines(fig)
    f.png = figure_bytes(fig, "png", dpi=FIGURE_DPI)
    f.svg = None if quick else figure_bytes(fig, "svg")
    plt.close(fig)  # a no-op for a Figure pyplot does not know
    f.fig = None


def _rendered(figs, quick: bool) -> list:
    """(png, svg) of each figure (drawn in this process)."""
    out = []
    for f in figs:
        _render(f, quick)
        out.append((f.png, f.svg))
    return out


def _announced(name: str, ctx: Context) -> bool:
    """Whether the progress lines announce the step ``name``: the seed paper's reproduction
    only when it runs (the seed's own design, not --quick); otherwise its section is a note."""
    if name != "seed reproduction":
        return True
    from .verdict import preset_of

    return preset_of(ctx.design) == "seed_table1" and not ctx.options.quick


def _steps(ctx: Context, items) -> dict[int, str]:
    """``{number: "[i/n]"}`` of the announced steps among ``items`` ((number, name, fn), ...)."""
    shown = [k for k, name, _ in items if _announced(name, ctx)]
    return {k: f"[{i}/{len(shown)}]" for i, k in enumerate(shown, 1)}


def _run_sections(ctx, items, steps, quick, progress, stream, render: bool):
    """Compute the sections ``items`` ((number, name, fn), ...); with ``render`` also draw
    their figures. --quick keeps only the key figures. ``steps`` (from :func:`_steps`) numbers
    the progress lines; a step it leaves out runs without a line."""
    out = []
    for k, name, fn in items:
        ts = time.perf_counter()
        sec = _run_section(name, fn, ctx)
        if quick:
            sec.figures = [f for f in sec.figures if f.name in QUICK_FIGURES]
        if render:
            for f in sec.figures:
                _render(f, quick)
        if progress and k in steps:
            print(
                f"report: {steps[k]} {name} {time.perf_counter() - ts:.1f} s",
                file=stream,
                flush=True,
            )
        out.append((k, sec))
    return out


def _side_lane(ctx, items, steps, quick, progress, stream):
    """In the child: the side sections with their figures, and the metrics they wrote."""
    import matplotlib

    before = dict(ctx.metrics)
    with matplotlib.rc_context(_RC):
        secs = _run_sections(ctx, items, steps, quick, progress, stream, render=True)
    delta = {k: v for k, v in ctx.metrics.items() if k not in before or v is not before[k]}
    return secs, delta


def _compute_and_write(ctx, d, quick, progress, stream, writer, t0, workers=1) -> Report:
    import contextlib

    import matplotlib
    from jinja2 import Environment, select_autoescape

    from .lanes import Forked

    _register_optional_sections()

    ctx.metrics.update(
        schema_version=SCHEMA_VERSION,
        design={"name": d.name, "sha256": d.sha256, "source": d.source, "base_model": d.base.model},
        options={
            "quick": quick,
            "speeds_rpm": None if ctx.options.speeds_rpm is None else list(ctx.options.speeds_rpm),
        },
        speeds_rpm=[float(x) for x in ctx.speeds / RPM],
    )
    items = [(k, name, fn) for k, (name, fn) in enumerate(SECTIONS, 1)]
    steps = _steps(ctx, items)
    jobs = _workers(workers)
    side = [it for it in items if it[1] in SIDE_LANE] if jobs > 1 else []
    main = [it for it in items if it not in side]
    done: dict[int, Section] = {}
    tw = time.perf_counter()
    # Report figures: fixed legend placement (the "best" search over long time series costs
    # seconds per figure), fixed margins (no layout engine). Restored on exit.
    with contextlib.ExitStack() as stack:
        stack.enter_context(matplotlib.rc_context(_RC))
        lane = (
            stack.enter_context(Forked(_side_lane, ctx, side, steps, quick, progress, stream))
            if side
            else None
        )
        done.update(_run_sections(ctx, main, steps, quick, progress, stream, render=False))
        figs = [f for k in sorted(done) for f in done[k].figures]
        tf = time.perf_counter()
        if jobs > 1 and len(figs) >= _MIN_SPLIT_FIGURES:
            # the second half of the drawing in a child forked now (it has the results)
            helper = stack.enter_context(Forked(_rendered, figs[1::2], quick))
            _rendered(figs[0::2], quick)
            for f, (png, svg) in zip(figs[1::2], helper.result(), strict=True):
                f.png, f.svg, f.fig = png, svg, None
        else:
            _rendered(figs, quick)
        t_draw = time.perf_counter() - tf
        if lane is not None:
            secs, delta = lane.result()
            done.update(secs)
            ctx.metrics.update(delta)
        if progress:
            kinds = "PNG" if quick else "PNG and SVG"
            total = sum(len(s.figures) for s in done.values())
            beside = f", {total - len(figs)} drawn beside" if total > len(figs) else ""
            print(
                f"report: {total} figures ({kinds}): {len(figs)} drawn in {t_draw:.1f} s{beside}",
                file=stream,
                flush=True,
            )
    sections = [done[k] for k in sorted(done)]
    _defaults_for_missing(ctx.metrics)

    jsonschema = _jsonschema()
    jsonschema.validate(json.loads(canonical_json(ctx.metrics)), load_schema())
    summary = summary_text(ctx)

    names = []
    with writer as tmp:
        num = 0
        for s in sections:
            for f in s.figures:
                writer.pause()  # test-only delay hook; no-op unless the test sets it
                num += 1
                f.number = num
                (tmp / f"{f.name}.png").write_bytes(f.png)
                if f.svg is not None:  # --quick: PNG only
                    (tmp / f"{f.name}.svg").write_bytes(f.svg)
                f.uri = png_data_uri(f.png)
                names.append(f.name)
        (tmp / "metrics.json").write_text(canonical_json(ctx.metrics))
        env = Environment(autoescape=select_autoescape(["html"]))
        tpl = env.from_string(
            resources.files("amb_design.report").joinpath("template.html.j2").read_text()
        )
        preset = preset_of(d)
        for sec in sections:  # the page writes "19.7 µm" where the terminal lines say "um"
            sec.html = micro(sec.html)
        page = tpl.render(
            design=d,
            preset=preset,
            preset_name_taken=d.name in list_presets() and preset is None,
            version=__version__,
            options_text=json.dumps(ctx.metrics["options"], sort_keys=True),
            summary=micro(summary),
            sections=sections,
            schema_version=SCHEMA_VERSION,
            svg=not quick,
        )
        (tmp / "index.html").write_text(page, encoding="utf-8")
    if progress:
        print(
            f"report: written in {time.perf_counter() - tw:.1f} s ({jobs} process"
            f"{'es' if jobs > 1 else ''})",
            file=stream,
            flush=True,
        )
    return Report(writer.target, ctx.metrics, summary, tuple(names), time.perf_counter() - t0)


def summary_text(ctx: Context) -> str:
    """The one-screen summary: the verdict, stability, the worst |S| and margins, the worst
    case over the box, the multiloop margin, maneuvers, feedforward; a failing line is
    marked ``[FAIL]``."""
    m = ctx.metrics
    d = ctx.design
    und = "unstable: not defined"
    spr = m["speeds_rpm"]
    at = (
        f"1 speed, {spr[0]:.0f} rpm"
        if len(spr) == 1
        else f"{len(spr)} speeds {spr[0]:.0f}-{spr[-1]:.0f} rpm"
    )
    lines = [f"design {d.name}  (base model {d.base.model}, {at})"]
    rep = ctx.cache.get("gates")
    failed = set()
    if rep is not None:
        failed = {g.name for g in rep.failed}
        lines.append(
            f"VERDICT        {'PASS' if rep.passed else 'FAIL'}: "
            + (
                f"all {len(rep.gates)} gates pass"
                if rep.passed
                else f"{len(rep.failed)} of {len(rep.gates)} gates fail: "
                + ", ".join(g.name for g in rep.failed)
            )
        )
        lo, hi = m["speeds_rpm"][0], m["speeds_rpm"][-1]
        rlo, rhi = d.speed.min_rpm, d.speed.max_rpm
        if lo < rlo - 1e-9 * max(1.0, abs(rlo)) or hi > rhi + 1e-9 * max(1.0, abs(rhi)):
            lines.append(
                f"               (the gates judge the design's range {rlo:.0f}-{rhi:.0f} rpm; "
                f"the lines below cover {lo:.0f}-{hi:.0f} rpm, beyond what is gated)"
            )

    def mark(*names):
        return "  [FAIL]" if failed.intersection(names) else ""

    st = m.get("stability", {})
    if st:
        fu = st.get("first_unstable_speed_rpm")
        dz = st.get("min_damping_ratio")
        how = "proved" if st.get("proved") else "searched"
        verdict = (
            f"STABLE over the design's range ({how}), UNSTABLE at analysed speeds beyond it"
            if st.get("stable_over_range") and not st.get("stable")
            else f"{'STABLE' if st.get('stable') else 'UNSTABLE'} over the range ({how})"
        )
        lines.append(
            f"stability      {verdict}; min damping ratio "
            + (fmt3(dz) if dz is not None else und)
            + (f"; first unstable at {fu:.6g} rpm" if fu is not None else "")
            + mark("stable_over_speed_range")
        )
    if "nutation" in m:
        lines.append(f"nutation       {m['nutation']['statement']}")
    sens = m.get("sensitivity", {})
    if "worst" in sens:
        w = sens["worst"]
        if w["peak"] is None:
            lines.append(f"sensitivity    worst zone D: {und}" + mark("sensitivity_zone"))
        else:
            lines.append(
                f"sensitivity    worst zone {w['zone']}: |S| = {w['peak']:.3f} "
                f"({w['peak_db']:.1f} dB) at {w['freq_hz']:.0f} Hz, {w['speed_rpm']:.0f} rpm"
                + mark("sensitivity_zone")
            )
    mg = m.get("margins", {})
    if mg:

        def worst(key):
            vals = [v.get(key) for v in mg.values()]
            if any(x is None for x in vals):
                return None
            return min(abs(x) for x in vals)

        parts = []
        for key, lab, spec, unit in (
            ("gain_margin_down_db", "GM down", ".1f", " dB"),
            ("gain_margin_up_db", "GM up", ".1f", " dB"),
            ("phase_margin_deg", "PM", ".1f", " deg"),
            ("disk_margin", "disk margin", ".3f", ""),
        ):
            v = worst(key)
            parts.append(f"{lab} {format(v, spec) + unit if v is not None else und}")
        lines.append(
            "margins        min "
            + ", ".join(parts)
            + mark(
                "min_gain_margin_down_db",
                "min_gain_margin_up_db",
                "min_phase_margin_deg",
                "min_disk_margin",
            )
        )
    ml = m.get("multiloop")
    if ml is not None:
        lines.append(
            f"multiloop      disk margin {ml['disk_margin_lower']:.4f} (proved at "
            f"{ml['speed_rpm']:.0f} rpm; a perturbation of {ml['disk_margin_upper']:.4f} "
            "destabilizes)" + mark("min_multiloop_disk_margin")
        )
    elif mg:
        lines.append(f"multiloop      {und}" + mark("min_multiloop_disk_margin"))
    wc = m.get("worst_case")
    if wc:
        from ..analysis.uncertainty import format_params

        items = wc.get("items", {})
        pk = wc.get("worst_found_peak")
        box = (
            f"worst |S| {pk:.3f} (zone {wc['worst_found_zone']}) at "
            + format_params(wc["worst_found_params"])
            + f", {wc['worst_found_speed_rpm']:.0f} rpm"
            if pk is not None
            else "UNSTABLE inside the box"
        )
        if "multiloop_disk_margin" in items and items["multiloop_disk_margin"]["value"]:
            box += f"; multiloop {items['multiloop_disk_margin']['value']:.4f}"
        lines.append(
            f"box (search)   {box}"
            + mark(*(g for g in failed if g.endswith("_box") or g == "stable_over_uncertainty_box"))
        )
    elif d.uncertainty:
        lines.append("box (search)   not searched" + (" (--quick)" if ctx.options.quick else ""))
    for name, man in m.get("maneuvers", {}).items():
        fail = mark(f"maneuver_{name}_displacement", f"maneuver_{name}_current")
        status = man.get("limit_status")
        if status == "ok" and fail:  # this run is within limits, the gate's other speed is not
            status = f"ok at {man['speed_rpm']:.0f} rpm; its gate fails at another speed"
        lines.append(
            f"maneuver {name:<5} peak tilt {man['peak_tilt_deg']:.4f} deg at "
            f"{man['time_of_peak_s']:.2f} s, bearing {man['peak_bearing_displacement_um']:.1f} um, "
            f"current {man['peak_current_a']:.3f} A" + (f"  [{status}]" if status else "") + fail
        )
    ff = m.get("feedforward", {})
    if ff.get("lambda") is not None:
        wc = ff["worst_case_peak_tilt_deg"]
        lines.append(
            f"feedforward    robust lambda {ff['lambda']:.3f}; worst-case peak tilt (deg): none "
            f"{wc['none']:.4g}, 0.5 {wc['0.5']:.4g}, 1 {wc['1']:.4g}, robust {wc['robust']:.4g}"
        )
    return "\n".join(lines)
