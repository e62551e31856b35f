"""Maneuver envelope: the allowed amplitude brackets the limit in direct simulations."""

import json

import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import InputError
from amb_design.maneuver import maneuver_envelope, maneuver_peaks, rate_profile, simulate

W3000 = 3000 * amb.RPM


@pytest.fixture(scope="module")
def design():
    return amb.load_design("seed_table1")


def _ok(design, w, a, start=4.0, hold=5.0):
    p = rate_profile(a, w, start=start, reverse=start + w / a + hold, axis="x")
    r = simulate(design, p, speed=W3000)
    lim_d = design.limits.displacement_zones[0] * design.bearings.clearance
    from amb_design.maneuver import current_limit

    return r.radial.max() <= lim_d and np.abs(r.current).max() <= current_limit(design)


@pytest.mark.parametrize("kind", ["rate", "accel"])
def test_envelope_brackets_direct_simulation(design, kind):
    # a small clearance makes the displacement the binding limit for some cases
    env = maneuver_envelope(design, speeds=[W3000], kind=kind, axes=("x",), rtol=1e-4)
    v = env.at_nominal["x"]
    assert np.isfinite(v) and v > 0
    if kind == "rate":
        assert _ok(design, 0.998 * v, 0.1)
        assert not _ok(design, 1.002 * v, 0.1)
    else:
        assert _ok(design, 0.1, 0.99 * v)
        assert not _ok(design, 0.1, 1.01 * v)


@pytest.mark.parametrize(
    ("changes", "axis", "M"),
    [({}, "x", 8000), ({}, "both", 5000), ({"controller.Ts": 125e-6}, "x", 9000)],
    ids=["continuous_x", "continuous_both", "sampled_x"],
)
def test_superposition_equals_a_direct_simulation(design, changes, axis, M):
    """The envelope's peaks (six shifted copies of one step response, no new run) are the
    peaks of simulate() of the same maneuver: two independent paths (closed form per mode /
    the sampled recurrence against the full profile's modal recurrence) agree to rounding."""
    from amb_design.maneuver import current_limit
    from amb_design.maneuver.envelope import TAIL, _Basis, _grid_step, _superposed_peaks

    d = design.updated(changes)
    hold, w = 5.0, 0.15
    h = _grid_step(d, W3000, None, hold)
    K, tail = round(hold / h), round(TAIL / h)
    n = 4 * M + 2 * K + tail + 1
    basis = _Basis(d, W3000, h, n)
    pd, pi = _superposed_peaks(basis.get(axis, n), M, K, tail)
    a = w / (M * h)  # the acceleration on the grid
    p = rate_profile(a, w, start=4.0, reverse=4.0 + M * h + K * h, axis=axis)
    r = simulate(d, p, speed=W3000, dt=h)
    # 1e-9: the two paths differ by rounding only (cancellation in six shifted copies of
    # responses that grow linearly in time costs a few digits of the 16)
    assert a * pd == pytest.approx(r.radial.max(), rel=1e-9)
    assert a * pi == pytest.approx(np.abs(r.current).max(), rel=1e-9)
    assert a * pi < 10 * current_limit(d)  # a meaningful size, not a vanishing response


def test_envelope_shape(design):
    speeds = np.array([0.0, 3000.0, 6000.0]) * amb.RPM
    env = maneuver_envelope(design, speeds=speeds, kind="rate", axes=("x", "both"))
    # no gyroscopic torque at standstill: only the (small) Jd*thetaddot term -> cap
    assert env.allowed["x"][0] == np.inf and env.limiting["x"][0] == "cap"
    # faster rotor -> less agility (the gyroscopic torque grows with speed)
    assert env.allowed["x"][1] > env.allowed["x"][2]
    # a combined maneuver can only be worse than a single-axis one
    assert np.all(env.allowed["both"] <= env.allowed["x"] * (1 + 1e-3))
    json.dumps(env.to_dict())
    # one run per speed and axis x/y (lengthened at most once for the cap), no run per trial
    assert env.n_runs <= 2 * 2 * speeds.size
    assert env.n_evaluations > env.n_runs
    fig = env.plot()
    assert fig.axes
    import matplotlib.pyplot as plt

    plt.close(fig)
    assert "ManeuverEnvelope" in env._repr_html_()


def test_envelope_current_limit_scales_with_bias(design):
    # the binding limit is the control current; its bound min(i0, Imax - i0) sets the rate
    e1 = maneuver_envelope(design, speeds=[W3000], axes=("x",))
    d2 = design.updated({"bearings.bias_current": 0.25})
    e2 = maneuver_envelope(d2, speeds=[W3000], axes=("x",))
    if e1.limiting["x"][0] == e2.limiting["x"][0] == "current":
        # the peak current is not exactly linear in the rate at fixed acceleration (the ramp
        # time changes), so compare with a loose bound only
        ratio = e2.at_nominal["x"] / e1.at_nominal["x"]
        assert ratio == pytest.approx(0.25 / e1.current_limit, rel=0.1)


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"kind": "jerk"}, "kind"), ({"axes": ("z",)}, "axes"), ({"accel": 0.0}, "accel")],
)
def test_envelope_rejects(design, kw, match):
    with pytest.raises(InputError, match=match):
        maneuver_envelope(design, speeds=[W3000], **kw)


def test_maneuver_peaks(design):
    p = maneuver_peaks(design, "A", speeds=[W3000], axes=("x",))
    r = simulate(design, rate_profile(0.1, 0.1), speed=W3000)
    assert p["peak_bearing_displacement_m"] == pytest.approx(r.radial.max())
    assert p["peak_coil_current_a"] == pytest.approx(
        design.bearings.bias_current + np.abs(r.current).max()
    )
    with pytest.raises(InputError):
        maneuver_peaks(design, "C")
