"""Front ends of the identification: the flight-log CSV, the command line, the README example."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import InputError
from amb_design.feedforward import (
    identify_lambda,
    synthetic_telemetry,
    telemetry_from_csv,
    telemetry_to_csv,
)
from amb_design.feedforward.__main__ import main

ROOT = Path(__file__).resolve().parents[1]
HEAD = "t_s,gyro_x_rad_s,gyro_y_rad_s,speed_rpm,i_xu_A,i_xd_A,i_yu_A,i_yd_A"


@pytest.fixture(scope="module")
def design():
    return amb.load_design()


@pytest.fixture(scope="module")
def log(design):
    """A short synthetic log: true Ki x1.07, Jp x0.96, noise, flown at lambda = 1."""
    prof = amb.maneuver_A("x", start=0.5, reverse=6.5)
    return synthetic_telemetry(
        design,
        {"Ki": 1.07, "Jp": 0.96},
        prof,
        1.0,
        t_end=8.5,
        noise={"gyro": 1e-4, "current": 2e-3},
        seed=1,
    )


@pytest.fixture(scope="module")
def log_csv(log, tmp_path_factory):
    return telemetry_to_csv(log, tmp_path_factory.mktemp("log") / "flight.csv", comment="test")


def test_round_trip_is_exact_and_identifies_the_same(design, log, log_csv):
    back = telemetry_from_csv(log_csv, lam=1.0)
    for k in ("t", "gyro", "speed", "current", "displacement"):
        assert np.array_equal(getattr(back, k), getattr(log, k)), k  # 17 digits: exact
    a, b = identify_lambda(design, log), identify_lambda(design, back)
    assert a.lam == b.lam


def test_units_bom_comments_and_column_order(tmp_path):
    f = tmp_path / "u.csv"
    text = (
        "# exported by the ground station\n"
        "i_yd_mA, disp_xu_um, gyro_y_deg_s, time_ms, gyro_x_deg_s, i_xu_mA, i_xd_mA, i_yu_mA,"
        " disp_xd_um, disp_yu_um, disp_yd_um\n"
        "\n"
        "1, 2, 0, 0, 0, 3, 4, 5, 6, 7, 8\n"
        "# a note\n"
        "1, 2, 0, 2, 0.5, 3, 4, 5, 6, 7, 8\n"
        "1, 2, 0, 4, 1.0, 3, 4, 5, 6, 7, 8\n"
    )
    f.write_bytes(text.encode("utf-8-sig"))
    tel = telemetry_from_csv(f, lam=0.5, speed=314.0, displacement_at="bearing")
    assert tel.dt == pytest.approx(2e-3) and tel.lam == 0.5
    assert tel.gyro[2, 0] == pytest.approx(np.pi / 180)
    assert tel.current[0].tolist() == pytest.approx([3e-3, 4e-3, 5e-3, 1e-3])
    assert tel.displacement[0].tolist() == pytest.approx([2e-6, 6e-6, 7e-6, 8e-6])
    assert tel.displacement_at == "bearing" and tel.name == "u.csv"


@pytest.mark.parametrize(
    "text, match",
    [
        (HEAD + "\n0,0,0,3000,0,0,0,x\n", r"line 2, column 'i_yd_A'.*number"),
        ("# c\n" + HEAD + "\n0,0,0,3000,0,0,0,0\n0,0,0,3000,0,0,0\n", r"line 4.*7"),
        (HEAD.replace("i_yd_A", "i_yd_kA") + "\n", r"column 'i_yd_kA'.*unit"),
        (HEAD.replace("i_yd_A", "temp_C") + "\n", r"column 'temp_C'.*unknown column"),
        (HEAD.replace(",i_yd_A", "") + "\n", r"current columns.*yd"),
        ("t_s,gyro_x_rad_s,speed_rpm,i_xu_A,i_xd_A,i_yu_A,i_yd_A\n", r"no gyro y"),
        ("t_s,gyro_x_rad_s,gyro_y_rad_s,speed_rpm\n", r"no measured signal"),
        (HEAD + "\n0,0,0,3000,0,0,0,0\n-1,0,0,3000,0,0,0,0\n", r"line 3.*time must be >= 0"),
        (HEAD + "\n0,0,0,3000,0,0,0,0\n0,0,0,3000,0,0,0,0\n", r"line 3.*increase"),
        (HEAD + "\n0,0,0,3000,0,0,0,0\n1,0,0,3000,0,0,0,0\n2,0,0,3000,0,0,0,200\n", "mA"),
    ],
)
def test_bad_logs_are_refused_naming_line_and_column(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        telemetry_from_csv(f, lam=1.0)


def test_speed_column_or_argument_not_both(tmp_path, log, log_csv):
    with pytest.raises(InputError, match="speed"):
        telemetry_from_csv(log_csv, lam=1.0, speed=300.0)
    with pytest.raises(InputError, match="exists"):
        telemetry_to_csv(log, log_csv)


def test_cli_json_never_replaces_a_file_it_did_not_write(log_csv, tmp_path, capsys):
    theirs = tmp_path / "notes.json"
    theirs.write_text('{"lambda": 0.9}\n')
    assert main(["identify", "--telemetry", str(log_csv), "--json", str(theirs)]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("error: --json: ") and "not written" in err[0]
    assert theirs.read_text() == '{"lambda": 0.9}\n'


def test_cli_identifies_and_writes_json(log_csv, tmp_path, capsys, design):
    out = tmp_path / "est.json"
    assert main(["identify", "--telemetry", str(log_csv), "--json", str(out)]) == 0
    assert main(["identify", "--telemetry", str(log_csv), "--json", str(out)]) == 0  # replaced
    text = capsys.readouterr().out
    est = json.loads(out.read_text())
    assert est["generator"].startswith("amb_design ")
    want = identify_lambda(design, telemetry_from_csv(log_csv, lam=1.0)).lam
    assert est["parameters"] == ["lambda"] and est["recommended"][0] == pytest.approx(want)
    assert "next to fly: lambda = " in text
    # two logs flown one after the other: the update across maneuvers
    assert (
        main(
            [
                "identify",
                "--telemetry",
                str(log_csv),
                "--telemetry",
                str(log_csv),
                "--lambda-applied",
                "1.0",
                "--lambda-applied",
                f"{want:.6f}",
            ]
        )
        == 0
    )
    assert "converged" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["identify", "--telemetry", "/nonexistent.csv"], r"^error: --telemetry: cannot read"),
        (
            [
                "identify",
                "--telemetry",
                "{log}",
                "--lambda-applied",
                "1",
                "--lambda-applied",
                "2",
                "--lambda-applied",
                "3",
            ],
            r"^error: --lambda-applied: give one value",
        ),
        (["identify", "--telemetry", "{log}", "--basis", "rate,jerk"], r"^error: .*basis"),
        (["identify", "--telemetry", "{log}", "--design", "nope"], r"^error: "),
    ],
)
def test_cli_user_errors_are_one_line_exit_2(log_csv, capsys, args, match):
    args = [a.replace("{log}", str(log_csv)) for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(match, err), err


def test_cli_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["identify"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--telemetry" in err and len(err.splitlines()) == 1


def test_readme_identification_example_runs(tmp_path, monkeypatch):
    """The README's identification example (its second Python block) runs as written."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.+?)\n```", text, flags=re.S)
    code = [b for b in blocks if "identify_lambda" in b]
    assert len(code) == 1
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code[0], "README.md", "exec"), ns)
    # the optimum of the true plant: lambda* = Jp/(gyro_scale Ki) factors, 0.96/(1.01*1.07)
    assert ns["est"].lam == pytest.approx(0.96 / (1.01 * 1.07), rel=0.01)
    assert ns["updater"].history.converged
    assert (tmp_path / "flight_A.csv").is_file()
