"""The design report: command, schema, sections and figures, all-or-nothing output."""

import json
from html.parser import HTMLParser

import jsonschema
import numpy as np
import pytest

import amb_design as amb
from amb_design.report import load_schema
from amb_design.report.__main__ import main

SECTION_IDS = [
    "verdict",
    "summary",
    "design",
    "assumptions",
    "modes",
    "loops",
    "sensitivity",
    "margins",
    "maneuvers",
    "envelope",
    "synchronous",
    "feedforward",
    "reproduction",
    "sign-off",
]
FIGURES = [
    "campbell",
    "damping",
    "root_locus",
    "bode_loops",
    "nyquist_loops",
    "sensitivity",
    "sensitivity_vs_speed",
    "margins",
    "worst_case",
    "maneuver_A",
    "maneuver_B",
    "envelope",
    "synchronous_displacement",
    "synchronous_current",
    "notch_campbell",
    "notch_schedule",
    "feedforward_tradeoff",
    "reproduction",
]


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.imgs, self.scripts, self.links = set(), [], 0, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag == "script":
            self.scripts += 1
        if tag == "link":
            self.links.append(a.get("href"))


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    """The default report of the seed design (what the README's first command makes). Each
    figure is checked against the figure rules as it is drawn (in whichever process draws it):
    the findings go to ``figure-rules.jsonl`` beside the report."""
    from _figure_rules import problems

    import amb_design.report.build as build

    base = tmp_path_factory.mktemp("rep")
    out, log = base / "seed", base / "figure-rules.jsonl"
    draw = build._render

    def checked(f, quick):
        found = problems(f.figure())
        with open(log, "a") as fh:  # one line per figure: appends from two processes interleave
            fh.write(json.dumps({"name": f.name, "problems": found}) + "\n")
        draw(f, quick)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(build, "_render", checked)
        assert main(["--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("repq") / "seed"
    assert main(["--quick", "--out", str(out), "--no-progress"]) == 0
    return out


#: the tests that read the full report run on one xdist worker (``--dist loadgroup``): the
#: module fixture, ~35 s, is then built once, not once per worker
FULL = pytest.mark.xdist_group("full_report")


@pytest.mark.parametrize("which", [pytest.param("full_report", marks=FULL), "quick_report"])
def test_metrics_validate_against_the_shipped_schema(request, which):
    m = json.loads((request.getfixturevalue(which) / "metrics.json").read_text())
    jsonschema.validate(m, load_schema())
    assert m["schema_version"] == "1.0"
    assert m["design"]["name"] == "seed_table1"
    assert m["stability"]["stable"] is True
    assert set(m["maneuvers"]) == {"A", "B"}
    sy = m["synchronous"]
    assert sy["current_a"] > 0.6 and sy["notch"]["current_a"] < 0.05  # the seed's 1X load
    wc = m["feedforward"]["worst_case_peak_tilt_deg"]
    assert wc["robust"] <= wc["1"] + 1e-12 and wc["1"] < wc["0.5"] < wc["none"]


@FULL
def test_every_figure_follows_the_figure_rules(full_report):
    """A title; one quantity and its unit per axis, Hz on frequency axes; nothing drawn past
    the figure's edge; legends outside the axes; zone labels inside (tests/_figure_rules.py)."""
    log = full_report.parent / "figure-rules.jsonl"
    found = {r["name"]: r["problems"] for r in map(json.loads, log.read_text().splitlines())}
    assert sorted(found) == sorted(FIGURES)
    assert {k: v for k, v in found.items() if v} == {}


@FULL
def test_the_committed_report_is_what_the_code_writes(full_report):
    """reports/seed_table1/ is what the README's first command writes now: the same files, the
    same metrics.json and page text byte for byte, the same marker; the figures' bytes too
    when the committed ones were drawn by this matplotlib version (another version rasterizes
    differently: README, "Committed outputs")."""
    import re
    from pathlib import Path

    import matplotlib

    committed = Path(__file__).resolve().parents[1] / "reports" / "seed_table1"
    names = sorted(p.name for p in committed.iterdir())
    assert sorted(p.name for p in full_report.iterdir()) == names
    assert (full_report / "metrics.json").read_bytes() == (committed / "metrics.json").read_bytes()

    def page(folder):  # the page without its embedded figures
        return re.sub(r"data:image/png;base64,[^\"]*", "PNG", (folder / "index.html").read_text())

    assert page(full_report) == page(committed)
    mk_new = json.loads((full_report / ".amb_design-report").read_text())
    mk_old = json.loads((committed / ".amb_design-report").read_text())
    drawn_by = mk_old.pop("matplotlib", None)
    mk_new.pop("matplotlib")
    assert mk_new == mk_old
    if drawn_by == matplotlib.__version__:
        figures = [n for n in names if n.endswith((".png", ".svg", ".html"))]
        assert [
            n for n in figures if (full_report / n).read_bytes() != (committed / n).read_bytes()
        ] == []


@pytest.mark.parametrize(
    "changes",
    [
        {"controller.kD": 0.0002},  # unstable at every speed: nothing defined to draw
        {"controller.channels.xu.kP": 17.0},  # channels that differ: several panels
    ],
    ids=["unstable", "one_channel_differs"],
)
def test_figures_of_other_designs_follow_the_figure_rules(tmp_path, seed, changes, monkeypatch):
    """The rules on two designs unlike the seed (the --quick figures, in this process)."""
    from _figure_rules import problems

    import amb_design.report.build as build

    found = {}
    draw = build._render

    def checked(f, quick):
        found[f.name] = problems(f.figure())
        draw(f, quick)

    monkeypatch.setattr(build, "_render", checked)
    d = seed.updated({"uncertainty": {}, **changes})
    build.make_report(d, out=tmp_path / "r", quick=True, workers=1)
    # an unstable loop flies no maneuver and gets no feedforward: fewer figures
    assert "campbell" in found and set(found) <= set(build.QUICK_FIGURES)
    assert {k: v for k, v in found.items() if v} == {}


@FULL
def test_index_html_has_every_section_and_figure(full_report):
    p = _Collect()
    p.feed((full_report / "index.html").read_text())
    for s in SECTION_IDS:
        assert s in p.ids, s
    for f in FIGURES:
        assert f"fig-{f}" in p.ids, f
        assert (full_report / f"{f}.png").stat().st_size > 1000
        assert (full_report / f"{f}.svg").read_text().lstrip().startswith("<?xml")
    # self-contained: figures embedded, no scripts, no external links
    assert all(src.startswith("data:image/png;base64,") for src in p.imgs)
    assert len(p.imgs) == len(FIGURES)
    assert p.scripts == 0 and not p.links


def test_quick_report_is_png_only_but_complete(quick_report):
    p = _Collect()
    p.feed((quick_report / "index.html").read_text())
    # the quick report renders the key figures only and skips the long computations, saying so
    from amb_design.report.build import QUICK_FIGURES

    assert all(s in p.ids for s in SECTION_IDS)
    assert {f"fig-{f}" for f in QUICK_FIGURES} <= p.ids
    assert sorted(x.stem for x in quick_report.glob("*.png")) == sorted(QUICK_FIGURES)
    text = (quick_report / "index.html").read_text()
    assert "Not rerun with --quick" in text
    assert "Worst case over the uncertainty box" in text  # the gates' box search, as in full
    assert "Not computed with --quick" in text
    assert not list(quick_report.glob("*.svg"))


def test_same_design_same_options_same_metrics_bytes(quick_report, tmp_path, monkeypatch):
    # the gates computed again too (not the seed's GateReport tests/conftest.py keeps)
    import amb_design.gates as gates_pkg
    from amb_design.gates import core

    real = getattr(core.evaluate_gates, "__wrapped__", core.evaluate_gates)
    monkeypatch.setattr(core, "evaluate_gates", real)
    monkeypatch.setattr(gates_pkg, "evaluate_gates", real)
    out = tmp_path / "again"
    assert main(["--quick", "--out", str(out), "--no-progress"]) == 0
    assert (out / "metrics.json").read_bytes() == (quick_report / "metrics.json").read_bytes()


def test_snapping_moves_data_coordinates_only():
    """snap_data puts data coordinates on the grid (lines, axvline x, bars, spans' data sides,
    texts in data coordinates) and leaves axes coordinates alone (a span's full width, a
    label placed in axes fractions), whatever the axis' span."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from amb_design._output import SNAP_REL, snap_data

    fig = Figure()
    ax = fig.add_subplot()
    x = np.linspace(0.0, 1e6, 7) * (1 + 1e-13)  # a wide axis: a grid step of 10
    ax.plot(x, x**0.5)
    ax.axvline(123456.789)
    span = ax.axhspan(100.3, 400.7)  # x in axes fractions 0..1
    ax.text(0.5, 0.5, "note", transform=ax.transAxes)
    ax.text(250000.123, 200.0, "at data")
    snap_data(fig)
    q = 10.0  # the power of ten at or below 1.37 * 1e-5 * the x span
    assert SNAP_REL == 1e-5
    assert np.all(np.asarray(ax.get_lines()[0].get_xdata()) % q == 0)
    assert ax.get_lines()[1].get_xdata()[0] == 123460.0
    assert (span.get_x(), span.get_width()) == (0.0, 1.0)
    assert ax.texts[0].get_position() == (0.5, 0.5)
    assert ax.texts[1].get_position()[0] == 250000.0


@FULL
def test_another_blas_kernel_writes_the_same_bytes(full_report, tmp_path):
    """What a second machine would do, emulated: the same report in a process whose OpenBLAS
    runs another kernel (no FMA, other blocking: last-bit differences throughout). Every file
    is the same bytes, figures included (the tie rule, 6-digit metrics, figures snapped to a
    1e-5 grid before drawing, axes edges on quarter pixels)."""
    import os
    import subprocess
    import sys

    out = tmp_path / "prescott"
    env = {**os.environ, "OPENBLAS_CORETYPE": "Prescott"}
    cmd = [sys.executable, "-m", "amb_design.report", "--out", str(out)]
    subprocess.run([*cmd, "--no-progress"], env=env, check=True, capture_output=True)
    names = sorted(p.name for p in full_report.iterdir())
    assert sorted(p.name for p in out.iterdir()) == names
    assert [n for n in names if (out / n).read_bytes() != (full_report / n).read_bytes()] == []


def test_bad_design_exits_nonzero_and_writes_nothing(tmp_path, capsys, seed):
    raw = seed.to_dict()
    raw["rotor"]["Jd"] = -0.02
    bad = tmp_path / "bad.toml"
    amb.dump_design(seed, bad)
    bad.write_text(bad.read_text().replace("Jd = 0.0237", "Jd = -0.02"))
    out = tmp_path / "out"
    assert main(["--design", str(bad), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "rotor.Jd" in err and "-0.02" in err
    assert not out.exists()
    assert not any(tmp_path.glob(".out.*"))


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for opt in ("--design", "--out", "--speeds", "--quick"):
        assert opt in text


def test_bad_speeds_are_rejected(tmp_path, capsys):
    assert main(["--speeds", "-5", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "speeds" in capsys.readouterr().err


@pytest.mark.parametrize(
    "changes",
    [
        # the sampled seed (10 kHz, one sample of computation delay; issue 16); a 1 kHz loop
        # is reported in test_sampled_grid.py
        {"controller.Ts": 1e-4, "controller.delay_samples": 1},
        {"base.model": "coupled", "base.attitude_bandwidth_hz": 0.5},
        {"base.model": "eq21"},
        # a speed-dependent controller: its C, D change with speed (amp_in rows)
        {"controller.cross.kD": 2e-4},
        # once refused with exit 2: a free base (rigid-body modes at zero in the gain counts
        # and at s = 0 of the synchronous solve), a parallel notch (the trade-off table asked
        # it for a series fraction), no computation delay at 10 kHz (a near-defective mode in
        # one certification scenario)
        {"base.model": "coupled"},
        {"notch.enable": True, "notch.placement": "parallel", "notch.gain": 2.0},
        {"controller.Ts": 1e-4},
    ],
    ids=[
        "sampled_100us",
        "coupled",
        "eq21",
        "cross_feedback",
        "free_base",
        "parallel_notch",
        "sampled_no_delay",
    ],
)
def test_quick_report_on_every_kind_of_design(tmp_path, seed, changes, quick_report):
    # without the uncertainty box: the gates' search over it on each kind of design is run by
    # tests/test_gates.py (coupled, eq21) and tests/test_sampled_grid.py (sampled), and the
    # report's box section by the seed's reports here; this test is about the sections
    # every kind of design gets
    path = amb.dump_design(seed.updated({"uncertainty": {}} | changes), tmp_path / "d.toml")
    out = tmp_path / "out"
    assert main(["--quick", "--design", str(path), "--out", str(out), "--no-progress"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(m, load_schema())
    # the feedforward section has the continuous design's metrics keys, sampled or not
    ref = json.loads((quick_report / "metrics.json").read_text())["feedforward"]
    ff = m["feedforward"]
    if changes.get("notch.enable"):  # the feedforward does not model the notch: said, skipped
        assert ff["lambda"] is None
        return
    if changes.get("base.model") == "coupled" and "base.attitude_bandwidth_hz" not in changes:
        assert m["stability"]["stable"] is False  # the free base: its nutation grows
        assert ff["lambda"] is None
        return
    if changes.get("base.model") == "coupled":  # no robust design: the nominal tilts only
        assert ff["lambda"] is None and ff["envelope"] is None
        assert ff["nominal_peak_tilt_deg"]["1"] < 1e-2 * ff["nominal_peak_tilt_deg"]["none"]
        return
    assert set(ff) == set(ref) and set(ff["envelope"]) == set(ref["envelope"])
    wc, nom = ff["worst_case_peak_tilt_deg"], ff["nominal_peak_tilt_deg"]
    assert wc["robust"] <= wc["1"] + 1e-12 and wc["1"] < wc["0.5"] < wc["none"]
    assert (
        nom["0.5"] == pytest.approx(0.5 * nom["none"], rel=1e-2) and nom["1"] < 0.01 * nom["none"]
    )


@FULL
def test_design_section_lists_what_the_file_assumes(full_report, tmp_path, seed):
    text = (full_report / "index.html").read_text()
    assert "Values the design file marks ASSUMED" in text
    for key in ("rotor.mass", "bearings.bias_current", "uncertainty", "feedforward.mismatch"):
        assert f'<td class="l">{key}</td>' in text, key
    from amb_design.report.build import _assumed_lines

    f = tmp_path / "mine.toml"
    f.write_text(
        amb.dump_design(seed, tmp_path / "x.toml")
        .read_text()
        .replace("mass = 5.0", "mass = 7.5  # kg, ASSUMED from CAD\n    # to be weighed")
    )
    rows = _assumed_lines(amb.load_design(f))
    assert rows == [("rotor.mass", "7.5", "kg, ASSUMED from CAD to be weighed")]


@FULL
def test_the_report_opens_with_the_verdict_and_shows_the_box(full_report):
    text = (full_report / "index.html").read_text()
    first = text.index("<section")
    assert text[first:].startswith('<section id="verdict">')
    # 20: main's 19 and the synchronous displacement gate (on by default)
    assert '<p class="verdict pass">PASS: all 20 gates pass</p>' in text
    assert text.index('id="verdict"') < text.index('id="summary"')
    m = json.loads((full_report / "metrics.json").read_text())
    assert m["gates"]["passed"] is True and len(m["gates"]["gates"]) == 20
    summary = text[text.index('id="summary"') :].split("</pre>")[0]
    assert "VERDICT        PASS" in summary
    assert "box (search)   worst |S| 3.081 (zone B)" in summary
    assert "multiloop      disk margin 0.1014 (proved" in summary
    assert "Worst case over the uncertainty box" in text


def test_an_unstable_design_still_gets_its_report_with_verdict_fail(tmp_path):
    """1 ms sampling with one sample of delay: unstable. Exit 0, verdict FAIL, the undefined
    numbers say so (null in metrics.json), no time response simulated."""
    seed = amb.load_design()
    d = seed.updated({"controller.Ts": 1e-3, "controller.delay_samples": 1})
    path = amb.dump_design(d, tmp_path / "unstable.toml")
    out = tmp_path / "out"
    assert main(["--quick", "--design", str(path), "--out", str(out), "--no-progress"]) == 0
    text = (out / "index.html").read_text()
    assert '<p class="verdict fail">FAIL:' in text
    assert "unstable: not defined" in text
    assert "Not simulated: the closed loop is unstable" in text
    assert 'class="failcell"' in text
    m = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(m, load_schema())
    assert m["gates"]["passed"] is False
    assert m["sensitivity"]["worst"]["peak"] is None
    assert m["margins"]["xu"]["gain_margin_down_db"] is None


def test_a_copy_named_like_the_seed_is_not_the_seed(tmp_path, seed):
    from amb_design import InputError
    from amb_design._output import report_dir
    from amb_design.report.build import default_out, make_report
    from amb_design.report.verdict import preset_of

    # no box: its search is not what this test is about
    copy = seed.updated({"controller.kD": 0.021, "uncertainty": {}})
    assert copy.name == "seed_table1" and preset_of(copy) is None
    assert preset_of(seed) == "seed_table1"
    assert default_out(seed).as_posix() == "reports/seed_table1"
    assert default_out(seed, quick=True).as_posix() == "reports/seed_table1-quick"
    assert default_out(copy).as_posix() == f"reports/seed_table1-{copy.sha256[:8]}"
    # a folder holding the preset's report is not replaced by the copy's (refused up front)
    folder = tmp_path / "seed_report"
    with report_dir(folder, design="seed_table1", version="0") as tmp:
        (tmp / "index.html").write_text("the seed's")
    with pytest.raises(InputError, match="holds the report of the preset"):
        make_report(copy, out=folder, quick=True)
    assert (folder / "index.html").read_text() == "the seed's"
    # its own report: not titled the preset, no paper reproduction
    rep = make_report(copy, out=tmp_path / "copy", quick=True)
    text = (rep.out_dir / "index.html").read_text()
    assert 'Not the preset "seed_table1"' in text
    assert "Only for the seed design itself" in text
    # the copy's own report says so in its marker, so the copy may replace it (a marker with
    # "preset": true, or an older one without the key, is the preset's: refused above)
    marker = json.loads((rep.out_dir / ".amb_design-report").read_text())
    assert marker["design"] == "seed_table1" and marker["preset"] is False
    again = make_report(copy, out=tmp_path / "copy", quick=True)
    assert again.out_dir == rep.out_dir


@pytest.mark.parametrize(
    ("changes", "quick", "announced"),
    [
        ({"controller.kD": 0.021}, True, False),  # a user's own design: no reproduction
        ({"controller.kD": 0.021}, False, False),
        ({}, True, False),  # the seed with --quick: its reproduction is not rerun
    ],
    ids=["own-quick", "own-full", "seed-quick"],
)
def test_progress_announces_the_seed_reproduction_only_when_it_runs(
    tmp_path, seed, monkeypatch, changes, quick, announced
):
    """The real progress lines and numbering, with the expensive sections replaced by a tiny
    one (the reproduction section is the real one: where it does not run it is a note)."""
    import io
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    import _tiny_report

    from amb_design.report import build
    from amb_design.report.sections import section_reproduction

    monkeypatch.setattr(
        build,
        "SECTIONS",
        [("tiny", _tiny_report._tiny_section), ("seed reproduction", section_reproduction)],
    )
    monkeypatch.setattr(build, "_register_optional_sections", lambda: None)
    monkeypatch.setattr(build, "load_schema", dict)
    monkeypatch.setattr(
        build, "QUICK_FIGURES", tuple(f"tiny_{k}" for k in range(_tiny_report.N_FIGURES))
    )
    err = io.StringIO()
    design = seed.updated(changes) if changes else seed
    build.make_report(design, out=tmp_path / "r", quick=quick, progress=True, stream=err, workers=1)
    steps = [ln for ln in err.getvalue().splitlines() if ln.startswith("report: [")]
    assert ("seed reproduction" in err.getvalue()) is announced
    assert steps and steps[0].startswith("report: [1/1] tiny")  # numbered among the run steps
    assert "Reproduction of the seed paper" in (tmp_path / "r" / "index.html").read_text()


def test_the_seed_full_report_announces_its_reproduction(seed):
    """The one case where the reproduction runs (the seed, not --quick) keeps its step."""
    from types import SimpleNamespace

    from amb_design.report import build

    items = [(1, "tiny", None), (2, "seed reproduction", None)]
    ctx = SimpleNamespace(design=seed, options=SimpleNamespace(quick=False))
    assert build._steps(ctx, items) == {1: "[1/2]", 2: "[2/2]"}
    ctx.options.quick = True
    assert build._steps(ctx, items) == {1: "[1/1]"}
