"""--out only ever removes what amb_design wrote; replacement is atomic; errors and signals
leave nothing behind; a SIGKILL leftover is cleared by the next run.

The report here is the real command line and writer with tiny sections (tests/_tiny_report.py),
so each run takes well under a second in-process; signal tests run a real subprocess and send
it real signals while it writes (the test-only delay hook AMB_DESIGN_TEST_WRITE_DELAY makes the
writer sleep between figures, so the signal lands mid-write deterministically).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import amb_design as amb
from amb_design import _output
from amb_design.errors import InputError
from amb_design.report import build
from amb_design.report.__main__ import main

HERE = Path(__file__).resolve().parent
TINY = HERE / "_tiny_report.py"
ROOT = HERE.parent


@pytest.fixture
def tiny(monkeypatch):
    """make_report with only the tiny section (writer, marker and CLI are the real ones)."""
    import _tiny_report

    monkeypatch.setattr(build, "SECTIONS", [("tiny", _tiny_report._tiny_section)])
    monkeypatch.setattr(build, "_register_optional_sections", lambda: None)
    monkeypatch.setattr(build, "load_schema", dict)  # tiny metrics: no analysis keys
    monkeypatch.setattr(
        build, "QUICK_FIGURES", tuple(f"tiny_{k}" for k in range(_tiny_report.N_FIGURES))
    )
    monkeypatch.delenv("AMB_DESIGN_TEST_WRITE_DELAY", raising=False)


def _run(out, *extra) -> int:
    return main(["--quick", "--no-progress", "--out", str(out), *extra])


def _hidden(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _err_lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


# --------------------------------------------------------------------------------------------
# what --out may and may not replace
# --------------------------------------------------------------------------------------------
def test_report_writes_its_marker_listing_its_files(tiny, tmp_path):
    out = tmp_path / "rep"
    assert _run(out) == 0
    marker = json.loads((out / _output.MARKER).read_text())
    assert marker["tool"] == "amb_design" and marker["kind"] == "report"
    assert marker["design"] == "seed_table1" and marker["version"] == amb.__version__
    assert marker["files"] == sorted(p.name for p in out.iterdir() if p.name != _output.MARKER)
    assert {"index.html", "metrics.json", "tiny_0.png"} <= set(marker["files"])
    assert _hidden(tmp_path) == []


def test_unmarked_folder_is_never_replaced(tiny, tmp_path, capsys):
    out = tmp_path / "thesis"
    (out / "data").mkdir(parents=True)
    (out / "thesis.tex").write_text("years of work")
    (out / "data" / "x.csv").write_text("1,2\n")
    assert _run(out) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("error: --out:")
    assert "holds no amb_design report" in lines[0]
    assert (out / "thesis.tex").read_text() == "years of work"
    assert (out / "data" / "x.csv").exists()
    assert _hidden(tmp_path) == []


def test_report_folder_with_foreign_files_is_not_replaced(tiny, tmp_path, capsys):
    out = tmp_path / "rep"
    assert _run(out) == 0
    (out / "notes.txt").write_text("mine")
    assert _run(out) == 2
    assert "'notes.txt'" in _err_lines(capsys)[-1]
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("kind", ["file", "symlink_to_folder", "symlink_to_report", "dangling"])
def test_file_or_symlink_is_never_replaced(tiny, tmp_path, capsys, kind):
    target = tmp_path / "out"
    if kind == "file":
        target.write_text("keep me")
    elif kind == "symlink_to_folder":
        (tmp_path / "real").mkdir()
        target.symlink_to(tmp_path / "real")
    elif kind == "symlink_to_report":
        assert _run(tmp_path / "real") == 0
        target.symlink_to(tmp_path / "real")
    else:
        target.symlink_to(tmp_path / "nowhere")
    before = os.lstat(target)
    capsys.readouterr()
    assert _run(target) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("error: --out:")
    after = os.lstat(target)
    assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)
    if kind == "file":
        assert target.read_text() == "keep me"
    assert not any(".amb_design-" in n for n in _hidden(tmp_path))


@pytest.mark.parametrize("rel", [".", "..", "{cwd}"])
def test_current_folder_and_its_parents_are_never_replaced(tiny, tmp_path, monkeypatch, rel):
    work = tmp_path / "checkout"
    (work / ".git").mkdir(parents=True)
    monkeypatch.chdir(work)
    with pytest.raises(InputError, match="holds the current working folder"):
        build.make_report("seed_table1", out=rel.format(cwd=work), quick=True)
    assert (work / ".git").is_dir()
    assert _hidden(work) == [".git"] and _hidden(tmp_path) == []


def test_checkout_is_not_replaced_even_from_elsewhere(tiny, tmp_path, monkeypatch):
    work = tmp_path / "checkout"
    (work / ".git").mkdir(parents=True)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="holds no amb_design report"):
        build.make_report("seed_table1", out=work, quick=True)
    assert (work / ".git").is_dir()


def test_mount_point_is_never_replaced(tiny):
    mnt = next((p for p in ("/proc", "/sys", "/dev") if os.path.ismount(p)), None)
    if mnt is None:
        pytest.skip("no mount point to try")
    with pytest.raises(InputError, match="mount point"):
        build.make_report("seed_table1", out=mnt, quick=True)


@pytest.mark.parametrize(
    ("name", "folder"),
    [
        ("/some/absolute/path", "some_absolute_path"),
        ("..", "design"),
        ("a/../../b", "a_.._.._b"),
    ],
)
def test_default_folder_is_a_sanitized_name_inside_reports(
    tiny, tmp_path, monkeypatch, seed, name, folder
):
    monkeypatch.chdir(tmp_path)
    rep = build.make_report(seed.updated({"name": name}), quick=True)
    assert rep.out_dir == tmp_path / "reports" / (folder + "-quick")  # --quick: its own folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]
    assert sorted(p.name for p in (tmp_path / "reports").iterdir()) == [folder + "-quick"]


@pytest.mark.parametrize(
    ("name", "folder"),
    [
        (".", "design"),
        ("...", "design"),
        ("~/x y", "x_y"),
        ("-rf", "rf"),
        ("Rotor München", "Rotor_Munchen"),
        ("\x00", "design"),
        ("\n\r\t", "design"),
        ("a\x1bb", "a_b"),
        ("/" * 300, "design"),
        ("é" * 100, "e" * 64),
        ("\u202e", "design"),
        ("", "design"),
    ],
)
def test_safe_name_is_one_plain_component(name, folder):
    s = _output.safe_name(name)
    assert s == folder
    assert s and len(s) <= _output.SAFE_NAME_MAX
    assert s not in (".", "..") and not s.startswith((".", "-"))
    assert all(c.isascii() and (c.isalnum() or c in "._-") for c in s)


# --------------------------------------------------------------------------------------------
# atomic replacement, errors, leftovers
# --------------------------------------------------------------------------------------------
def _watch(path: Path, stop: threading.Event, seen: list):
    while not stop.is_set():
        seen.append(path.is_file())


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_replacing_a_report_is_atomic(tiny, tmp_path, seed, monkeypatch, exchange):
    out = tmp_path / "rep"
    # a user's design replaces a user's report (a preset's report is never replaced by
    # another design: test_report.py)
    build.make_report(seed.updated({"name": "first"}), out=out, quick=True)
    first = (out / "metrics.json").read_text()
    if not exchange:
        monkeypatch.setattr(_output, "_renameat2", lambda *a: False)
    stop, seen = threading.Event(), []
    th = threading.Thread(target=_watch, args=(out / "index.html", stop, seen))
    th.start()
    try:
        build.make_report(seed.updated({"name": "second"}), out=out, quick=True)
    finally:
        stop.set()
        th.join()
    assert json.loads((out / "metrics.json").read_text())["design"]["name"] == "second"
    assert first != (out / "metrics.json").read_text()
    assert _hidden(tmp_path) == []
    if exchange and _output._renameat2 is not None and sys.platform.startswith("linux"):
        # one renameat2(RENAME_EXCHANGE): the report never disappears, even for a poll
        assert seen and all(seen), f"{seen.count(False)} of {len(seen)} polls saw no report"


def test_error_while_writing_keeps_the_old_report_and_no_hidden_folder(
    tiny, tmp_path, seed, monkeypatch
):
    out = tmp_path / "rep"
    build.make_report(seed, out=out, quick=True)
    before = _snapshot(out)

    def boom(fig, fmt, dpi=110):
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(build, "figure_bytes", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        build.make_report(seed, out=out, quick=True)
    assert _snapshot(out) == before
    assert _hidden(tmp_path) == []


def test_missing_parents_made_for_a_failed_run_are_removed(tiny, tmp_path, seed, monkeypatch):
    monkeypatch.setattr(build, "figure_bytes", lambda *a, **k: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        build.make_report(seed, out=tmp_path / "a" / "b" / "rep", quick=True)
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_leftovers_of_a_dead_run_are_cleared_and_nothing_else(tiny, tmp_path, seed):
    host, pid = _output._host_tag(), _dead_pid()
    stale = tmp_path / f".rep.amb_design-{host}-{pid}-abc123"
    stale.mkdir()
    (stale / _output.MARKER).write_text(json.dumps({"tool": "amb_design", "kind": "x"}))
    (stale / "campbell.png").write_bytes(b"partial")
    empty = tmp_path / f".other.amb_design-{host}-{pid}-xyz"
    empty.mkdir()
    # look-alikes that are not ours: no marker, another host, a live process
    foreign = tmp_path / f".rep.amb_design-{host}-{pid}-mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("x")
    other_host = tmp_path / f".rep.amb_design-00000000-{pid}-abc"
    other_host.mkdir()
    alive = tmp_path / f".rep.amb_design-{host}-{os.getppid()}-abc"
    alive.mkdir()
    build.make_report(seed, out=tmp_path / "rep", quick=True)
    assert not stale.exists() and not empty.exists()
    assert (foreign / "thesis.tex").exists() and other_host.exists() and alive.exists()


# --------------------------------------------------------------------------------------------
# real signals to a real process
# --------------------------------------------------------------------------------------------
def _start(out: Path, script=(str(TINY),), delay="0.3", extra=()) -> subprocess.Popen:
    env = dict(os.environ, AMB_DESIGN_TEST_WRITE_DELAY=delay, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    cmd = [sys.executable, *script, "--quick", "--no-progress", "--out", str(out), *extra]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_hidden(parent: Path, proc: subprocess.Popen, timeout: float = 60.0) -> Path:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        hid = [p for p in parent.iterdir() if p.name.startswith(".") and ".amb_design-" in p.name]
        if hid and (hid[0] / "index.html").exists() is False and any(hid[0].glob("*.png")):
            return hid[0]  # writing: at least one figure written, the page not yet
        if proc.poll() is not None:
            raise AssertionError(f"finished before it was signalled: {proc.communicate()}")
        time.sleep(0.01)
    proc.kill()
    proc.communicate()  # reap it: a live child would warn (ResourceWarning) in a later test
    raise AssertionError("no hidden folder appeared")


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_mid_write_leaves_old_report_and_no_hidden_folder(tiny, tmp_path, seed, sig, code):
    out = tmp_path / "rep"
    build.make_report(seed, out=out, quick=True)
    before = _snapshot(out)
    proc = _start(out)
    _wait_for_hidden(tmp_path, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert f"interrupted by {sig.name}" in err and "no report was written" in err
    assert _snapshot(out) == before
    assert _hidden(tmp_path) == []


def test_sigkill_leftover_is_cleared_by_the_next_run(tiny, tmp_path, seed):
    out = tmp_path / "rep"
    proc = _start(out)
    left = _wait_for_hidden(tmp_path, proc)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert left.is_dir() and not out.exists()  # what SIGKILL leaves: nothing can clean up
    build.make_report(seed, out=out, quick=True)
    assert not left.exists() and _hidden(tmp_path) == []
    assert (out / "index.html").is_file()


def test_a_preset_report_written_meanwhile_is_not_replaced(tiny, tmp_path, seed, monkeypatch):
    """The preset rule is checked again just before the swap: a preset's report that another
    run put in the folder while this user's report was built stays (hostile-tester race)."""
    out = tmp_path / "rep"
    user = seed.updated({"name": "userd"})
    build.make_report(user, out=out, quick=True)
    real = build.figure_bytes

    def meanwhile(fig, fmt, dpi=110):  # another run finishes the seed's report into `out`
        m = out / ".amb_design-report"
        mk = json.loads(m.read_text())
        if mk["design"] != "seed_table1":
            m.write_text(json.dumps({**mk, "design": "seed_table1", "preset": True}))
        return real(fig, fmt, dpi=dpi)

    monkeypatch.setattr(build, "figure_bytes", meanwhile)
    before = _snapshot(out)
    with pytest.raises(InputError, match="holds the report of the preset 'seed_table1'"):
        build.make_report(user, out=out, quick=True)
    after = _snapshot(out)  # the "other run's" marker, and its files untouched
    assert json.loads(after.pop(".amb_design-report"))["design"] == "seed_table1"
    before.pop(".amb_design-report")
    assert after == before
    assert _hidden(tmp_path) == []
