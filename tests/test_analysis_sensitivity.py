"""ISO 14839-3 sensitivity: peaks against independent computations, zones."""

import control as ct
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import amb_design as amb
from amb_design.analysis import iso_zone, loop_system, sensitivity

GRID = np.logspace(-1, 4.5, 3000)  # rad/s


def _independent_peak(design, speed, channel):
    """1 / min |1 + L(jw)|: python-control's response of L (its own realization) on a grid,
    then a bounded scalar minimization between the neighbours of the grid minimum."""
    L = loop_system(design, speed, channel)
    r = np.abs(1.0 + ct.frequency_response(L, GRID).complex.ravel())
    i = int(np.argmin(r))
    res = minimize_scalar(
        lambda lw: abs(1.0 + complex(L(1j * np.exp(lw)))),
        bounds=(np.log(GRID[max(i - 1, 0)]), np.log(GRID[min(i + 1, GRID.size - 1)])),
        method="bounded",
        options={"xatol": 1e-10},
    )
    return 1.0 / min(res.fun, r[i])


@pytest.mark.parametrize("rpm", [0.0, 3000.0, 6000.0])
@pytest.mark.parametrize("channel", ["xu", "yd"])
def test_peak_equals_one_over_min_return_difference(seed, rpm, channel):
    s = sensitivity(seed, speeds=[rpm * amb.RPM])
    j = amb.CHANNELS.index(channel)
    ref = _independent_peak(seed, rpm * amb.RPM, channel)
    assert s.peak[0, j] == pytest.approx(ref, rel=1e-6)


@pytest.mark.parametrize("rpm", [0.0, 6000.0])
def test_peak_matches_python_control_stability_margin(seed, rpm):
    L = loop_system(seed, rpm * amb.RPM, "xu")
    sm = ct.stability_margins(L)[2]  # min distance of the Nyquist curve to -1
    s = sensitivity(seed, speeds=[rpm * amb.RPM])
    assert s.peak[0, 0] == pytest.approx(1.0 / sm, rel=1e-6)


@pytest.mark.parametrize("kD", [0.02, 0.015, 0.01, 0.004])
def test_detuned_design_lands_in_the_zone_its_peak_says(seed, kD):
    d = seed.updated({"controller.kD": kD})
    speeds = np.array([0.0, 3000.0, 6000.0]) * amb.RPM
    s = sensitivity(d, speeds=speeds)
    w = s.worst
    ref = _independent_peak(d, speeds[2], "xu")  # symmetric design: channels alike
    assert w["peak"] == pytest.approx(ref, rel=1e-6)
    assert w["zone"] == iso_zone(ref)
    a, b, c = d.limits.sensitivity_zones
    expect = "A" if ref < a else "B" if ref < b else "C" if ref < c else "D"
    assert w["zone"] == expect
    if kD <= 0.01:
        assert w["zone"] == "D"


def test_seed_zones_by_speed_range(seed):
    s = sensitivity(seed, speeds=np.linspace(0, 3000, 4) * amb.RPM)
    assert s.worst["zone"] == "A"  # 1.96 at 3000 rpm
    s = sensitivity(seed, speeds=np.linspace(0, 6000, 7) * amb.RPM)
    # the precession mode at 6000 rpm takes the seed PID out of zone A (peak 3.53)
    assert s.worst["zone"] == "B" == iso_zone(s.worst["peak"])
    assert s.worst["speed_rpm"] == pytest.approx(6000.0)
    assert np.all(np.diff(s.peak[1:, 0]) > 0)  # grows with speed once precession dominates


def test_zone_limits_come_from_the_design(seed):
    d = seed.updated({"limits.sensitivity_zones": [1.2, 1.4, 1.6]})
    s = sensitivity(d, speeds=[0.0])
    assert s.limits == (1.2, 1.4, 1.6)
    assert s.worst["zone"] == "C"  # peak 1.53 in [1.4, 1.6)


def test_iso_zone_boundaries():
    assert [iso_zone(x) for x in (0.5, 2.999, 3.0, 3.999, 4.0, 4.999, 5.0, np.inf)] == [
        "A",
        "A",
        "B",
        "B",
        "C",
        "C",
        "D",
        "D",
    ]


def test_unstable_design_is_zone_d_with_no_finite_peak(seed):
    import json

    s = sensitivity(seed.updated({"controller.kP": 0.3}), speeds=[0.0])
    assert s.worst["zone"] == "D"
    d = s.to_dict()
    json.dumps(d)
    assert d["worst"]["peak"] is None and d["stable"] is False


def test_plot_and_dict(seed):
    import json

    from matplotlib.figure import Figure

    s = sensitivity(seed, speeds=np.linspace(0, 6000, 5) * amb.RPM)
    assert isinstance(s.plot(), Figure) and isinstance(s.plot_vs_speed(), Figure)
    d = s.to_dict()
    json.dumps(d)
    assert set(d["channels"]["xu"]) == {"peak", "peak_db", "freq_hz", "speed_rpm", "zone"}
    assert d["worst"]["peak_db"] == pytest.approx(20 * np.log10(d["worst"]["peak"]))
