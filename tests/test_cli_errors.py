"""Both command lines: every user error is one line naming the option or field, exit 2, a
traceback only with --debug; an exit-2 gates run still writes a JUnit file with one error case;
JUnit is well formed for any design name."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from amb_design.gates.__main__ import main as gates_main
from amb_design.gates.core import GateReport, GateResult, junit_error_xml
from amb_design.report.__main__ import main as report_main


def _stderr_lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def _bad_design(tmp_path, seed, old, new):
    import amb_design as amb

    f = amb.dump_design(seed, tmp_path / f"bad_{abs(hash(new))}.toml")
    f.write_text(f.read_text().replace(old, new, 1))
    return str(f)


CASES = [
    # (arguments after the program, text the one line must hold)
    (["--speeds", "abc"], "--speeds"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["--design", "/no/such/file.toml"], "--design: no design file"),
    (["--design", "no_such_preset"], "--design: unknown preset"),
    (["--design", "{bad_jd}"], "rotor.Jd: must be > 0 kg m^2; got -0.02"),
    (["--design", "{bad_ts}"], "controller.Ts: expects seconds; got 100"),
    (["--design", "{bad_cl}"], "bearings.clearance_um: expects micrometres; got 0.00025"),
    (["--design", "{bad_toml}"], "--design: "),
]


@pytest.fixture
def files(tmp_path, seed):
    bad_toml = tmp_path / "broken.toml"
    bad_toml.write_bytes(b"[rotor\nmass = \xff\n")
    return {
        "bad_jd": _bad_design(tmp_path, seed, "Jd = 0.0237", "Jd = -0.02"),
        "bad_ts": _bad_design(tmp_path, seed, "Ts = 0.0", "Ts = 100"),
        "bad_cl": _bad_design(tmp_path, seed, "clearance_um = 250.0", "clearance_um = 0.00025"),
        "bad_toml": str(bad_toml),
    }


@pytest.mark.parametrize(("args", "expect"), CASES)
@pytest.mark.parametrize("cli", ["report", "gates"])
def test_user_errors_are_one_line_naming_the_option_or_field(
    tmp_path, capsys, files, cli, args, expect
):
    args = [a.format(**files) for a in args]
    if cli == "report":
        argv = [*args, "--out", str(tmp_path / "out"), "--no-progress"]
        run = report_main
    else:
        argv = [*args, "--junit", str(tmp_path / "g.xml")]
        run = gates_main
    capsys.readouterr()
    try:
        code = run(argv)
    except SystemExit as exc:  # argparse errors exit from parse_args
        code = exc.code
    lines = _stderr_lines(capsys)
    assert code == 2
    assert len(lines) == 1, lines
    assert expect in lines[0], lines[0]
    assert "Traceback" not in lines[0]
    assert not (tmp_path / "out").exists()


def test_internal_error_is_one_line_and_debug_adds_the_traceback(tmp_path, capsys, monkeypatch):
    import amb_design.report.build as build

    def boom(*a, **k):
        raise RuntimeError("something broke\nover two lines")

    monkeypatch.setattr(build, "make_report", boom)
    assert report_main(["--out", str(tmp_path / "o"), "--no-progress"]) == 2
    lines = _stderr_lines(capsys)
    assert len(lines) == 1 and "internal error (RuntimeError: something broke / over" in lines[0]
    assert report_main(["--out", str(tmp_path / "o"), "--no-progress", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and err.rstrip().count("\n") > 3


def test_gates_exit_2_writes_a_junit_file_with_one_error_case(tmp_path, capsys, files):
    junit = tmp_path / "ci" / "gates.xml"
    assert gates_main(["--design", files["bad_jd"], "--junit", str(junit)]) == 2
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuite"
    assert (root.get("tests"), root.get("errors"), root.get("failures")) == ("1", "1", "0")
    (case,) = root.findall("testcase")
    err = case.find("error")
    assert "rotor.Jd: must be > 0" in err.get("message")
    assert _stderr_lines(capsys)[0].startswith("error: rotor.Jd")


def test_gates_debug_prints_the_traceback(tmp_path, capsys, files):
    assert gates_main(["--design", files["bad_jd"], "--debug"]) == 2
    assert "Traceback (most recent call last)" in capsys.readouterr().err


def test_gates_refuse_to_write_junit_over_a_folder_or_link(tmp_path, capsys, files):
    (tmp_path / "dir.xml").mkdir()
    assert gates_main(["--design", files["bad_jd"], "--junit", str(tmp_path / "dir.xml")]) == 2
    assert "--junit" in capsys.readouterr().err
    link = tmp_path / "link.xml"
    link.symlink_to(tmp_path / "elsewhere.xml")
    assert gates_main(["--design", files["bad_jd"], "--junit", str(link)]) == 2
    assert link.is_symlink() and not (tmp_path / "elsewhere.xml").exists()


@pytest.mark.parametrize(
    "name", ["plain", "ctl\x01\x02\x1b[31m", "nul\x00", 'amp & <lt> "q"', "\ud800 lone", "\ufffe"]
)
def test_junit_is_well_formed_for_any_name(name):
    g = GateResult(name, False, 1.0, 2.0, ">=", where=f"at {name}", detail=name)
    rep = GateReport(name, (g,))
    for doc in (rep.junit_xml(), junit_error_xml(name, f"bad {name}")):
        root = ET.fromstring(doc.encode("utf-8", "surrogatepass"))
        assert root.tag == "testsuite"
        assert "amb_design.gates[" in root.get("name")


@pytest.mark.parametrize("cli", ["report", "gates"])
def test_help_states_the_design_default(capsys, cli):
    """Both commands run the seed when --design is not given, and --help says so."""
    import re

    run = report_main if cli == "report" else gates_main
    with pytest.raises(SystemExit) as exc:
        run(["--help"])
    assert exc.value.code == 0
    text = re.sub(r"\s+", " ", capsys.readouterr().out)
    block = text[text.rindex("--design NAME_OR_PATH") :]  # the option list, not the usage
    assert "(default: seed_table1)" in block.split("--", 2)[1], block[:200]
