"""The gates' --json and --junit files: an existing file is replaced only when an earlier
gates run wrote it (the generator mark inside it); anything else (someone's file, a link, a
folder) is refused with one line naming the option, before anything is computed; the write is
all-or-nothing and a signal while it runs leaves no temporary file.

Real files in a temporary folder and the real command line. The gate evaluation is replaced by
a stub returning a fixed report where a test is about the files, not the gates (the seed's real
run is in tests/test_gates.py): the writing path is the real one either way.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import amb_design as amb
from amb_design import _output
from amb_design.gates import core
from amb_design.gates.__main__ import main
from amb_design.gates.core import GateReport, GateResult

ROOT = Path(__file__).resolve().parent.parent


def _stub_report(passed=True, seconds=1.0):
    return GateReport("stub", (GateResult("g", passed, 1.0, 0.5, ">="),), seconds)


@pytest.fixture
def stub(monkeypatch):
    """evaluate_gates returns a fixed one-gate report; ``stub.calls`` counts the calls."""

    class S:
        calls = 0
        seconds = 1.0

    def fake(design, progress=None):
        S.calls += 1
        return _stub_report(seconds=S.seconds)

    monkeypatch.setattr(core, "evaluate_gates", fake)
    return S


def _err_lines(capsys):
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize(
    ("option", "content"),
    [
        ("--junit", '<testsuite name="pytest" tests="1"><testcase name="t"/></testsuite>\n'),
        ("--junit", "my notes, not XML\n"),
        ("--json", '{"design": "seed_table1", "gates": []}\n'),  # looks like ours: no mark
        ("--json", '["generator", "amb_design 0.1.0"]\n'),  # the mark, not as the key
        ("--json", ""),
    ],
)
def test_a_file_amb_design_did_not_write_is_never_replaced(tmp_path, capsys, stub, option, content):
    target = tmp_path / "results.out"
    target.write_text(content)
    code = main(["--design", "seed_table1", option, str(target)])
    lines = _err_lines(capsys)
    assert code == 2
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}: "), lines
    assert "not written by amb_design" in lines[0]
    assert target.read_text() == content
    assert stub.calls == 0  # refused before anything was computed
    assert _leftovers(tmp_path) == []


def test_links_and_folders_are_refused(tmp_path, capsys, stub):
    elsewhere = tmp_path / "elsewhere.json"
    (tmp_path / "gates.json").mkdir()
    (tmp_path / "dangling.json").symlink_to(tmp_path / "nowhere.json")
    # a link to a file the gates wrote is refused too: the link is not replaced, nor its target
    assert main(["--json", str(elsewhere)]) == 0
    (tmp_path / "link.json").symlink_to(elsewhere)
    before = elsewhere.read_bytes()
    capsys.readouterr()
    for name, why in [
        ("gates.json", "is a folder"),
        ("dangling.json", "dangling symbolic link"),
        ("link.json", "symbolic link"),
    ]:
        assert main(["--json", str(tmp_path / name)]) == 2
        (line,) = _err_lines(capsys)
        assert line.startswith("error: --json: ") and why in line, line
    assert (tmp_path / "gates.json").is_dir() and not (tmp_path / "nowhere.json").exists()
    assert elsewhere.read_bytes() == before and (tmp_path / "link.json").is_symlink()
    assert stub.calls == 1


def test_a_file_the_gates_wrote_is_replaced(tmp_path, capsys, stub):
    js, xml = tmp_path / "ci" / "g.json", tmp_path / "ci" / "g.xml"
    assert main(["--json", str(js), "--junit", str(xml)]) == 0
    first = json.loads(js.read_text())
    assert first["generator"] == f"amb_design {amb.__version__}"
    stub.seconds = 7.0
    assert main(["--json", str(js), "--junit", str(xml)]) == 0
    assert json.loads(js.read_text())["seconds"] == 7.0
    root = ET.parse(xml).getroot()
    assert root.get("time") == "7.000"
    (prop,) = root.findall("properties/property")
    assert (prop.get("name"), prop.get("value")) == ("generator", f"amb_design {amb.__version__}")
    assert _leftovers(js.parent) == []


def test_an_error_junit_file_is_ours_both_ways(tmp_path, capsys, seed, stub):
    """The exit-2 JUnit file (one error case) replaces, and is replaced by, a normal one."""
    bad = amb.dump_design(seed, tmp_path / "bad.toml")
    bad.write_text(bad.read_text().replace("Jd = 0.0237", "Jd = -0.02", 1))
    xml = tmp_path / "g.xml"
    assert main(["--junit", str(xml)]) == 0
    assert main(["--design", str(bad), "--junit", str(xml)]) == 2
    assert ET.parse(xml).getroot().get("errors") == "1"
    assert main(["--junit", str(xml)]) == 0
    assert ET.parse(xml).getroot().get("errors") == "0"


def test_a_refused_junit_gets_no_error_file_and_one_line(tmp_path, capsys, stub):
    xml = tmp_path / "theirs.xml"
    xml.write_text("<testsuite/>")
    assert main(["--junit", str(xml), "--json", str(tmp_path / "g.json")]) == 2
    assert len(_err_lines(capsys)) == 1
    assert xml.read_text() == "<testsuite/>" and not (tmp_path / "g.json").exists()


def test_missing_folders_are_made_and_removed_when_the_write_fails(
    tmp_path, capsys, stub, monkeypatch
):
    # like the report's --out: a missing parent is made
    assert main(["--junit", str(tmp_path / "a" / "b" / "g.xml")]) == 0
    assert (tmp_path / "a" / "b" / "g.xml").is_file()
    # a parent that cannot be made (a file is in the way)
    (tmp_path / "plain").write_text("x")
    capsys.readouterr()
    assert main(["--json", str(tmp_path / "plain" / "sub" / "g.json")]) == 2
    (line,) = _err_lines(capsys)
    assert line.startswith("error: --json: ") and "cannot be made" in line
    assert (tmp_path / "plain").read_text() == "x"
    # the final rename fails: the folders this run made are removed again, with the temporary

    def refuse(src, dst, flags):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(_output, "_renameat2", refuse)
    assert main(["--json", str(tmp_path / "c" / "d" / "g.json")]) == 2
    (line,) = _err_lines(capsys)
    assert line.startswith("error: --json: cannot write") and "Permission denied" in line
    assert not (tmp_path / "c").exists()


def test_the_ci_line_works_twice_in_a_row(tmp_path, monkeypatch, capsys, stub):
    """.ci/run's gates line in a fresh checkout (reports/ holds other files), twice: the
    second run replaces the file the first one wrote. (The gates are the stub: what is checked
    is the file; the seed's real JUnit output is checked in tests/test_gates.py.)"""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "maneuver_A_vs_B.md").write_text("committed\n")
    argv = ["--design", "seed_table1", "--junit", "reports/gates-junit.xml"]
    for seconds in (1.0, 2.0):
        stub.seconds = seconds
        assert main(argv) == 0
        root = ET.parse(tmp_path / "reports" / "gates-junit.xml").getroot()
        assert root.get("time") == f"{seconds:.3f}"  # this run's file
    assert sorted(os.listdir(tmp_path / "reports")) == ["gates-junit.xml", "maneuver_A_vs_B.md"]


def test_ci_junit_file_is_not_committed():
    """The CI line writes reports/gates-junit.xml; it is ignored by git, so a clean clone has
    none and the first run creates it."""
    r = subprocess.run(
        ["git", "check-ignore", "-q", "reports/gates-junit.xml"], cwd=ROOT, capture_output=True
    )
    if r.returncode == 128:
        pytest.skip("not a git checkout")
    assert r.returncode == 0


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_while_writing_leaves_the_earlier_file_and_no_temporary(tmp_path, seed, sig, code):
    bad = amb.dump_design(seed, tmp_path / "bad.toml")
    bad.write_text(bad.read_text().replace("Jd = 0.0237", "Jd = -0.02", 1))
    out = tmp_path / "out"
    out.mkdir()
    xml = out / "g.xml"
    xml.write_text(core.junit_error_xml("earlier", "earlier run"))
    before = xml.read_bytes()
    env = dict(os.environ, AMB_DESIGN_TEST_WRITE_DELAY="30")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "amb_design.gates", "--design", str(bad), "--junit", str(xml)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not _leftovers(out):  # the temporary file exists: the write is under way
        if proc.poll() is not None or time.monotonic() - t0 > 60:
            proc.kill()
            raise AssertionError(f"no temporary file appeared: {proc.communicate()}")
        time.sleep(0.01)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert xml.read_bytes() == before
    assert _leftovers(out) == []


def test_the_same_file_for_json_and_junit_is_refused_before_computing(tmp_path):
    """--json and --junit naming one file (directly, through '..', or as a hard link) would
    have the second write refuse the first's file after the whole computation: refused up
    front, exit 2, nothing written."""
    from amb_design.gates.__main__ import main

    (tmp_path / "sub").mkdir()
    assert main(["--json", str(tmp_path / "g.out"), "--junit", str(tmp_path / "sub/../g.out")]) == 2
    assert not (tmp_path / "g.out").exists()
