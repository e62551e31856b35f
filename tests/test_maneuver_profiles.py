"""Rate profiles: the seed's maneuvers, consistency of rate/accel/angle, CSV input checks."""

import math

import numpy as np
import pytest

from amb_design.errors import InputError
from amb_design.maneuver import (
    RateProfile,
    centripetal_acceleration,
    maneuver_A,
    maneuver_B,
    profile_from_csv,
    rate_profile,
)


def test_maneuver_A_breakpoints():
    p = maneuver_A("x")
    np.testing.assert_allclose(p.times, [0, 4, 5, 10, 12, 17, 18])
    np.testing.assert_allclose(p.rates[:, 0], [0, 0, 0.1, 0.1, -0.1, -0.1, 0])
    assert not np.any(p.rates[:, 1])
    assert p.duration == 18.0


@pytest.mark.parametrize("make", [maneuver_A, maneuver_B])
@pytest.mark.parametrize("axis", ["x", "y", "both"])
def test_profile_ends_at_zero_rate_and_angle(make, axis):
    p = make(axis)
    assert np.allclose(p.rate(p.duration), 0.0)
    assert np.max(np.abs(p.angle([p.duration, p.duration + 5.0]))) < 1e-12


@pytest.mark.parametrize("accel", [0.1, 0.2, 0.37])
def test_accel_is_derivative_and_angle_is_integral(accel):
    p = rate_profile(accel, 0.1, axis="both")
    t = np.union1d(np.linspace(0.0, p.duration + 1.0, 40001), p.times)
    r = p.rate(t)
    # derivative of the rate at midpoints equals accel there (piecewise linear)
    mid = 0.5 * (t[1:] + t[:-1])
    np.testing.assert_allclose(np.diff(r, axis=0) / np.diff(t)[:, None], p.accel(mid), atol=1e-9)
    # angle = trapezoidal integral of the (piecewise-linear) rate, exact up to breakpoints
    ang = np.concatenate(
        [[[0.0, 0.0]], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t)[:, None], axis=0)]
    )
    np.testing.assert_allclose(p.angle(t), ang, atol=1e-6)
    assert np.max(np.abs(p.accel(t))) == pytest.approx(accel)


def test_B_reversal_ends_at_11s():
    p = maneuver_B()
    assert 11.0 in p.times and p.duration == 17.0


def test_superposition_of_profiles():
    s = maneuver_A("x") + maneuver_A("y")
    np.testing.assert_allclose(s.rates, maneuver_A("both").rates)
    np.testing.assert_allclose(maneuver_A().scaled(2.0).rates, 2 * maneuver_A().rates)


def test_centripetal_components():
    # offset along x, rate about y: a = w x (w x r) = -wy^2 rx along x
    a = centripetal_acceleration(np.array([[0.0, 0.5]]), (2.0, 0.0, 0.0))
    np.testing.assert_allclose(a, [[-0.5, 0.0]])
    # offset along z only: no radial component
    assert not np.any(centripetal_acceleration(np.array([[0.3, 0.2]]), (0, 0, 1.0)))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"accel": 0.0}, "accel"),
        ({"accel": -1.0}, "accel"),
        ({"peak_rate": math.nan}, "peak_rate"),
        ({"reverse": 4.5}, "reverse"),
        ({"start": -1.0}, "start"),
        ({"axis": "z"}, "axis"),
    ],
)
def test_rate_profile_rejects(kw, match):
    args = {"accel": 0.1, "peak_rate": 0.1}
    args.update(kw)
    with pytest.raises(InputError, match=match):
        rate_profile(**args)


def test_profile_rejects_non_increasing_times():
    with pytest.raises(InputError, match="increase strictly"):
        RateProfile(np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))


# ---- CSV --------------------------------------------------------------------------------
def _write(tmp_path, text, name="m.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_csv_rates_deg(tmp_path):
    f = _write(tmp_path, "# a comment\ntime_s, rate_x_deg_s, rate_y_deg_s\n0,0,0\n1,10,-5\n3,0,0\n")
    p = profile_from_csv(f)
    np.testing.assert_allclose(p.rate(1.0), [[math.radians(10), math.radians(-5)]])
    np.testing.assert_allclose(p.accel(0.5), [[math.radians(10), math.radians(-5)]])
    assert "linear" in p.method


def test_csv_angles_spline(tmp_path):
    t = np.linspace(0, 4, 81)
    ang = 0.2 * np.sin(t)  # rad
    rows = "\n".join(f"{a * 1e3:.6f},{b:.12f},{-b:.12f}" for a, b in zip(t, ang, strict=True))
    f = _write(tmp_path, "time_ms,angle_x_rad,angle_y_rad\n" + rows + "\n")
    p = profile_from_csv(f)
    tt = np.array([1.0, 2.0, 3.0])  # s (the file's time column is in ms)
    np.testing.assert_allclose(p.rate(tt)[:, 0], 0.2 * np.cos(tt), rtol=1e-5)
    assert "spline" in p.method


def test_csv_angles_deg_roundtrip(tmp_path):
    t = np.linspace(0, 2, 201)
    ang = np.degrees(0.05 * t**2)
    rows = "\n".join(f"{a:.6f},{b:.12f},0" for a, b in zip(t, ang, strict=True))
    p = profile_from_csv(_write(tmp_path, "time_s,angle_x_deg,angle_y_deg\n" + rows + "\n"))
    # a quadratic is reproduced by the spline: rate 0.1 t
    np.testing.assert_allclose(p.rate([0.5, 1.5])[:, 0], [0.05, 0.15], rtol=1e-9)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time_s,rate_x_rad_s,rate_y_rad_s\n0,0,0\n2,0,0\n1,0,0\n", r"line 4.*increase"),
        ("time_s,rate_x_rad_s,rate_y_rad_s\n0,0,0\n1,nan,0\n", r"line 3.*rate_x_rad_s.*finite"),
        ("time_s,rate_x_rad_s,rate_y_rad_s\n0,0,0\n1,inf,0\n", "finite"),
        ("time_s,rate_x_rad_s,rate_y_rad_s\n0,0,0\n1,abc,0\n", r"line 3.*expected a number"),
        ("time_s,rate_x_rpm,rate_y_rpm\n0,0,0\n1,0,0\n", r"unknown unit 'rpm'"),
        ("time_h,rate_x_rad_s,rate_y_rad_s\n0,0,0\n1,0,0\n", "unknown time unit"),
        ("t,rate_x_rad_s,rate_y_rad_s\n0,0,0\n1,0,0\n", "time_<unit>"),
        ("time_s,rate_x_rad_s\n0,0\n1,0\n", "3 columns"),
        ("time_s,rate_x_rad_s,angle_y_rad\n0,0,0\n1,0,0\n", "mixed"),
        ("time_s,speed_x_rad_s,rate_y_rad_s\n0,0,0\n1,0,0\n", "column 2"),
        ("time_s,rate_x_rad_s,rate_y_rad_s\n0,0,0\n", "at least 2"),
        ("time_s,angle_x_rad,angle_y_rad\n0,0,0\n1,0,0\n2,0,0\n", "at least 4"),
        ("time_s,rate_x_rad_s,rate_y_rad_s\n0,0,0\n1,0\n", r"line 3.*3 values"),
        ("time_s,rate_x_rad_s,rate_y_rad_s\n-1,0,0\n1,0,0\n", ">= 0"),
        ("", "empty"),
    ],
)
def test_csv_rejects(tmp_path, text, match):
    f = _write(tmp_path, text)
    with pytest.raises(InputError, match=match):
        profile_from_csv(f)


def test_csv_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        profile_from_csv(tmp_path / "nope.csv")
