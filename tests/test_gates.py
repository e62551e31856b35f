"""CI gates: the seed passes; designs made to fail each gate are caught and the gate named."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

import amb_design as amb
from amb_design.gates.__main__ import main


def _write(tmp_path, design, name="d.toml"):
    return str(amb.dump_design(design, tmp_path / name))


def _run(tmp_path, path, capsys):
    junit = tmp_path / "gates.xml"
    code = main(["--design", path, "--junit", str(junit), "--json", str(tmp_path / "g.json")])
    out = capsys.readouterr().out
    return code, out, junit


def _failed(tmp_path):
    data = json.loads((tmp_path / "g.json").read_text())
    return {g["name"] for g in data["gates"] if not g["passed"]}


def test_seed_passes_its_gates(tmp_path, capsys):
    code, out, junit = _run(tmp_path, "seed_table1", capsys)
    assert code == 0, out
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuite"
    n = int(root.get("tests"))
    assert n == len(root.findall("testcase")) >= 10
    assert root.get("failures") == "0"
    assert out.count("PASS") == n
    assert "summary: all" in out
    # the mark by which a later run may replace these files (tests/test_gates_output.py)
    (prop,) = root.findall("properties/property")
    assert prop.get("name") == "generator" and prop.get("value").startswith("amb_design ")
    assert json.loads((tmp_path / "g.json").read_text())["generator"].startswith("amb_design ")


# each case: design changes, the gate that must fail
CASES = [
    pytest.param({"controller.kP": 0.3}, "stable_over_speed_range", id="kP-cannot-hold-Kh"),
    pytest.param({"controller.kD": 0.004}, "min_damping_ratio", id="kD-too-small"),
    pytest.param({"controller.delay": 3.0e-4}, "min_phase_margin_deg", id="delay-eats-phase"),
    pytest.param({"bearings.clearance_um": 60.0}, "maneuver_B_displacement", id="clearance-for-B"),
    pytest.param({"bearings.max_current": 0.8}, "maneuver_B_current", id="current-for-B"),
    pytest.param({"gates.max_zone": "A", "controller.kD": 0.006}, "sensitivity_zone", id="zone"),
]


#: what a case about another gate does not need: the uncertainty box (its search) and the
#: maneuver runs; each case keeps the gate it is about and the rest of the gates
NO_BOX = {"uncertainty": {}}
NO_MANEUVERS = {"gates.max_displacement_fraction": False, "gates.max_current_fraction": False}


def _lean(changes: dict, gate: str) -> dict:
    extra = {} if "box" in gate else dict(NO_BOX)
    if not gate.startswith("maneuver_"):
        extra |= NO_MANEUVERS
    return extra | changes


@pytest.mark.parametrize(("changes", "gate"), CASES)
def test_design_made_to_fail_names_the_gate(tmp_path, capsys, seed, changes, gate):
    path = _write(tmp_path, seed.updated(_lean(changes, gate)))
    code, out, junit = _run(tmp_path, path, capsys)
    assert code == 1, out
    assert gate in _failed(tmp_path), out
    line = next(x for x in out.splitlines() if gate in x)
    assert line.startswith("FAIL")
    root = ET.parse(junit).getroot()
    assert int(root.get("failures")) == len(_failed(tmp_path)) >= 1


def test_broken_design_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rotor]\nmass = -1\n")
    assert main(["--design", str(bad)]) == 2
    assert "cannot evaluate" in capsys.readouterr().err


def test_disabled_gate_is_not_run(tmp_path, capsys, seed):
    d = seed.updated(
        {"gates.max_displacement_fraction": False, "gates.max_current_fraction": False}
    )
    code, out, _ = _run(tmp_path, _write(tmp_path, d), capsys)
    assert code == 0
    assert "maneuver_" not in out


def test_command_line_exit_status(tmp_path, seed):
    path = _write(tmp_path, seed.updated(NO_BOX | {"controller.kP": 0.3}))
    r = subprocess.run(
        [sys.executable, "-m", "amb_design.gates", "--design", path],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 1
    assert "FAIL  stable_over_speed_range" in r.stdout


LIMIT_CASES = [
    # an older file's one-sided key sets both sides
    pytest.param({"gates.min_gain_margin_db": 40.0}, "min_gain_margin_down_db", id="gain-margin"),
    pytest.param({"gates.min_gain_margin_up_db": 32.0}, "min_gain_margin_up_db", id="gain-up"),
    pytest.param({"gates.min_multiloop_disk_margin": 0.2}, "min_multiloop_disk_margin", id="ml"),
    pytest.param({"gates.min_disk_margin": 0.5}, "min_disk_margin", id="disk-margin"),
    pytest.param({"uncertainty.Kh": [1.0, 40.0]}, "stable_over_uncertainty_box", id="box-unstable"),
    pytest.param(
        # few scenarios: a limit far below what any lambda reaches fails on any set
        {
            "gates.max_ff_worst_tilt_deg": 1e-4,
            "feedforward.n_scenarios": 50,
            "feedforward.n_certify": 200,
        },
        "feedforward_worst_case_tilt",
        id="ff",
    ),
]


@pytest.mark.parametrize(("changes", "gate"), LIMIT_CASES)
def test_each_remaining_gate_can_fail(tmp_path, capsys, seed, changes, gate):
    code, out, _ = _run(tmp_path, _write(tmp_path, seed.updated(_lean(changes, gate))), capsys)
    assert code == 1, out
    assert gate in _failed(tmp_path), out


def test_solver_failure_exits_2(tmp_path, capsys, seed, monkeypatch):
    from amb_design import SolverFailure
    from amb_design.feedforward import robust as rb

    def boom(*a, **k):
        raise SolverFailure("Clarabel failed: test", status="solver_error")

    monkeypatch.setattr(rb, "robust_lambda", boom)
    monkeypatch.setattr("amb_design.feedforward.robust_lambda", boom)
    path = _write(
        tmp_path, seed.updated(NO_BOX | NO_MANEUVERS | {"gates.max_ff_worst_tilt_deg": 1.0})
    )
    assert main(["--design", path]) == 2
    assert "SolverFailure" in capsys.readouterr().err


@pytest.mark.parametrize(
    "changes",
    [
        # sampled loops (8 kHz and 1 kHz) are gated in test_sampled_grid.py
        {"base.model": "coupled", "base.attitude_bandwidth_hz": 0.5},
        {"base.model": "eq21"},
    ],
    ids=["coupled", "eq21"],
)
def test_gates_evaluate_every_kind_of_design(tmp_path, capsys, seed, changes):
    code, out, _ = _run(tmp_path, _write(tmp_path, seed.updated(changes)), capsys)
    assert code in (0, 1), out  # evaluated, whatever the verdict
    assert "summary:" in out
    for gate in ("sensitivity_zone", "min_gain_margin_down_db", "min_phase_margin_deg"):
        assert gate in out, out


def test_gates_at_a_stable_speed_report_their_value_when_the_top_speed_is_unstable(seed):
    """A slow derivative filter with the range raised to 8000 rpm: unstable from about 4800 rpm
    up, stable at the nominal 3000 rpm. The maneuver gates (nominal and top speed) report the
    nominal speed's value and fail for the top speed; the feedforward gate (nominal speed)
    is defined and reports its value; gates over the whole range stay not defined."""
    from amb_design.analysis import max_growth
    from amb_design.gates import checks
    from amb_design.model import closed_loop_family

    # no box: the worst case over it is not what this test is about (and costs seconds)
    d = seed.updated({"controller.N": 300.0, "speed.max_rpm": 8000.0, "uncertainty": {}})
    g = max_growth(closed_loop_family(d), [d.speed.nominal, d.speed.max])
    assert g[0] < 0 < g[1]  # the premise, from the eigenvalues: stable at 3000, not at 8000
    (stab,), _ = checks.stability_gates(d)
    assert not stab.passed and stab.measured == "unstable"
    (zone,), _ = checks.sensitivity_gates(d)
    assert zone.measured == "unstable" and "not defined" in zone.detail
    man, notes = checks.maneuver_gates(d)
    assert {r.name for r in man} >= {"maneuver_A_displacement", "maneuver_A_current"}
    for r in man:
        assert isinstance(r.measured, float) and r.measured > 0, r
        assert not r.passed and "unstable at 8000 rpm" in r.detail, r
        assert "3000 rpm" in r.where
    assert any("unstable at 8000 rpm" in n for n in notes)
    # the same numbers as the stable design restricted to the nominal speed
    ref, _ = checks.maneuver_gates(d.updated({"speed.max_rpm": 3000.0}))
    for r, q in zip(man, ref, strict=True):
        assert r.name == q.name and r.measured == pytest.approx(q.measured, rel=1e-9)
    # few scenarios: only whether the gate is evaluated matters here
    small = {"feedforward.n_scenarios": 50, "feedforward.n_certify": 50}
    (ff,), _ = checks.feedforward_gates(d.updated({"gates.max_ff_worst_tilt_deg": 1.0, **small}))
    assert isinstance(ff.measured, float) and ff.passed, ff


def test_maneuver_speeds_rpm_names_where_the_maneuvers_are_flown(seed):
    """[gates] maneuver_speeds_rpm: the maneuver gates fly the maneuvers there (and say so)
    instead of at the nominal and top speeds; values outside the speed range are refused.
    At 2000 rpm the gyroscopic torque is 2/3 of the nominal 3000 rpm's, so the peak current
    is lower than the default run's (which includes 4000 rpm)."""
    from amb_design.errors import DesignError
    from amb_design.gates.checks import maneuver_gates

    d = seed.updated({"gates.maneuver_speeds_rpm": [2000.0], "gates.maneuvers": ["A"]})
    assert d.gates.maneuver_speeds == (pytest.approx(2000.0 * amb.RPM),)
    (_disp, cur), _ = maneuver_gates(d)
    assert "2000 rpm (the design's maneuver_speeds_rpm)" in cur.basis
    assert "2000 rpm" in cur.where
    (_, cur0), _ = maneuver_gates(seed.updated({"gates.maneuvers": ["A"]}))
    assert cur.measured < cur0.measured
    for bad in ([9000.0], [], "3000", [float("nan")]):
        with pytest.raises(DesignError) as e:
            seed.updated({"gates.maneuver_speeds_rpm": bad})
        assert e.value.field == "gates.maneuver_speeds_rpm"
