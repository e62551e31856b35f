"""Robust feedforward: affine structure, LP vs grid search, certification, typed errors."""

import dataclasses

import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import LimitError, SolverFailure
from amb_design.feedforward import (
    certify,
    feedforward_closed_loop,
    feedforward_compensator,
    mismatch_set,
    robust_gains,
    robust_lambda,
    scenario_responses,
    sensor_model,
    tradeoff_curve,
)
from amb_design.maneuver.profiles import maneuver_A
from amb_design.model import simulate_lti


@pytest.fixture(scope="module")
def design():
    return amb.load_design()


@pytest.fixture(scope="module")
def prof():
    return maneuver_A()


def _sim(design, prof, sc, gains, t_eval):
    """Independent: python-control system of the true plant + believed compensator, simulated
    with the maneuver package's exact simulator on a uniform 0.5 ms grid."""
    W = design.speed.nominal
    keys = ("Jp", "Jd", "Ki", "amp_time_constant")
    td = design.with_params({k: sc[k] for k in keys if k in sc})
    sens = dataclasses.replace(
        sensor_model(design),
        gyro_scale=sc.get("gyro_scale", 1.0),
        gyro_delay=sc.get("gyro_delay", 0.0),
    )
    K = feedforward_compensator(design, W, gains=gains, sensors=sens)
    S = feedforward_closed_loop(design, W * sc.get("speed", 1.0), K, true_design=td)
    h = 5e-4
    t = np.arange(0.0, t_eval[-1] + h / 2, h)
    ins = list(S.input_labels)
    u = np.zeros((t.size, len(ins)))
    u[:, ins.index("thetadot_x")] = prof.rate(t)[:, 0]
    u[:, ins.index("thetaddot_x")] = prof.accel(t)[:, 0]
    meth = ["zoh" if n.startswith("thetaddot") else "foh" for n in ins]
    rows = [S.output_labels.index(n) for n in ("beta", "alpha", "i_xu")]
    y = simulate_lti(
        np.asarray(S.A),
        np.asarray(S.B),
        np.asarray(S.C)[rows],
        np.asarray(S.D)[rows],
        t,
        u,
        method=meth,
    )
    on = np.abs(np.round(t_eval / h) * h - t_eval) < 1e-9
    idx = np.round(t_eval[on] / h).astype(int)
    return on, y[idx].T


@pytest.mark.parametrize("gains", [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.7, 1.3)])
def test_affine_structure_against_direct_simulation(design, prof, gains):
    sc = mismatch_set(design, n=2, seed=3, vertices=False)
    rs = scenario_responses(design, prof, sc, currents=True)
    for s in range(len(sc)):
        on, y = _sim(design, prof, sc.scenario(s), {"rate": gains[0], "accel": gains[1]}, rs.t)
        ye = rs.response(gains)[s][[0, 1, 2]][:, on]
        scale = np.abs(rs.Y[s, 0, :3]).max(axis=1, keepdims=True)
        assert np.abs(ye - y).max(axis=1) / scale[:, 0] == pytest.approx(0, abs=1e-7)


@pytest.mark.parametrize("model", ["prescribed", "eq21"])
def test_structured_scaling_with_jd_and_eq21(design, prof, model):
    d = design.updated({"base.model": model, "base.JD": 0.5})
    ranges = {"Jd": (0.8, 1.2), "Jp": (0.9, 1.1), "speed": (0.95, 1.05)}
    sc = mismatch_set(d, ranges=ranges, n=1, seed=13, vertices=False)
    rs = scenario_responses(d, prof, sc)
    on, y = _sim(d, prof, sc.scenario(0), {"rate": 0.9, "accel": 1.1}, rs.t)
    ye = rs.response([0.9, 1.1])[0][[0, 1]][:, on]
    scale = np.abs(rs.Y[0, 0, :2]).max()
    assert np.abs(ye - y[:2]).max() / scale < 1e-7


def test_combined_equals_superposition(design, prof):
    sc = mismatch_set(design, n=3, seed=4)
    g = [0.9, 1.1]
    a = scenario_responses(design, prof, sc).response(g)
    b = scenario_responses(design, prof, sc, combined_gains=g).Y[:, 0]
    assert np.abs(a - b).max() / np.abs(a).max() < 1e-8


def test_lp_matches_grid_search(design, prof):
    ranges = {"Jp": (0.9, 1.05), "gyro_delay": (0.0, 1e-3)}
    sc = mismatch_set(design, ranges=ranges, n=3, seed=5)
    r = robust_lambda(design, prof, scenarios=sc)
    rs = scenario_responses(design, prof, sc)
    lams = np.linspace(0.8, 1.25, 9001)
    Y0 = rs.Y[:, 0]
    Y1 = rs.Y[:, 1] + rs.Y[:, 2]
    worst = np.array([np.abs(Y0 + lm * Y1).max() for lm in lams])
    k = np.argmin(worst)
    assert r.lam == pytest.approx(lams[k], abs=1e-4)
    assert r.worst == pytest.approx(worst[k], rel=5e-4)  # grid step 5e-5 in lambda
    assert r.worst <= worst[k] * (1 + 1e-7)


def test_certified_worst_not_below_optimized_on_superset(design, prof):
    sc = mismatch_set(design, n=20, seed=6)
    r = robust_gains(design, prof, basis=("rate", "accel"), scenarios=sc)
    sup = sc.union(mismatch_set(design, n=50, seed=7, vertices=False))
    c = certify(r, design, prof, scenarios=sup)
    assert c.worst_peak_tilt_rad >= r.worst * (1 - 1e-9)
    assert c.n == len(sc) + 50


def test_optimum_beats_seed_lambdas(design, prof):
    sc = mismatch_set(design, n=20, seed=8)
    r = robust_lambda(design, prof, scenarios=sc)
    c = tradeoff_curve(design, prof, [0.0, 0.5, 1.0, r.lam], scenarios=sc, robust=r)
    assert c.worst_peak_tilt_rad[3] == pytest.approx(r.worst, rel=1e-9)
    assert c.worst_peak_tilt_rad[3] <= c.worst_peak_tilt_rad[:3].min() * (1 + 1e-9)
    # by linearity the nominal curve at lambda = 0.5 is half of lambda = 0 (up to the residual)
    assert c.nominal_peak_tilt_rad[1] == pytest.approx(0.5 * c.nominal_peak_tilt_rad[0], rel=1e-2)


def test_rms_objective(design, prof):
    sc = mismatch_set(design, n=10, seed=9)
    r = robust_lambda(design, prof, scenarios=sc, objective="rms")
    assert r.status == "optimal" and 0.8 < r.lam < 1.2


def test_infeasible_current_limit_raises_limit_error(design, prof):
    sc = mismatch_set(design, n=5, seed=10)
    with pytest.raises(LimitError, match="current_limit"):
        robust_lambda(design, prof, scenarios=sc, current_limit=0.05)
    with pytest.raises(LimitError, match="current_limit"):
        robust_lambda(design, prof, scenarios=sc, current_limit=0.05, objective="current")


def test_feasible_current_limit_is_respected(design, prof):
    sc = mismatch_set(design, n=5, seed=11)
    r = robust_lambda(design, prof, scenarios=sc, current_limit=0.7)
    assert r.worst_peak_current <= 0.7 * (1 + 1e-6)


def test_solver_failure_is_typed():
    assert issubclass(SolverFailure, RuntimeError)
    assert issubclass(LimitError, ValueError)


def test_plots(design, prof):
    import matplotlib.pyplot as plt

    sc = mismatch_set(design, n=4, seed=12)
    r = robust_lambda(design, prof, scenarios=sc)
    fig, ax = plt.subplots()
    assert r.plot(ax=ax) is fig
    c = tradeoff_curve(design, prof, [0.0, 0.5, 1.0], scenarios=sc, robust=r)
    assert c.plot() is not None
    assert set(r.to_dict()) >= {"gains", "worst_scenario", "status", "solver", "solve_time_s"}
    plt.close("all")
