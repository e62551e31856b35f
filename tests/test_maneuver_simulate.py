"""The LTI simulator: exactness against a plain loop, analytic solutions and forced_response."""

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design.errors import InputError
from amb_design.maneuver import discretize, simulate_lti


def _stable(rng, n, m, p):
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("method", ["foh", "zoh"])
def test_modal_equals_loop(seed, method):
    rng = np.random.default_rng(seed)
    A, B, C, D = _stable(rng, 6, 2, 3)
    t = np.linspace(0.0, 5.0, 2001)
    u = rng.standard_normal((t.size, 2))
    x0 = rng.standard_normal(6)
    ym = simulate_lti(A, B, C, D, t, u, x0=x0, method=method, algorithm="modal")
    yl = simulate_lti(A, B, C, D, t, u, x0=x0, method=method, algorithm="loop")
    assert np.max(np.abs(ym - yl)) <= 1e-10 * np.max(np.abs(yl))


def test_closed_loop_modal_equals_loop(seed):
    fam = amb.closed_loop_family(seed)
    A, B, C, D = fam.at(3000 * amb.RPM)
    t = np.arange(20001) * 1e-4
    u = np.zeros((t.size, B.shape[1]))
    u[:, fam.input_index("thetadot_x")] = np.interp(t, [0, 0.2, 1.0], [0, 0.1, 0.1])
    u[:, fam.input_index("thetaddot_x")] = np.where(t < 0.2, 0.5, 0.0)
    hold = ["zoh" if n.startswith("thetaddot") else "foh" for n in fam.inputs]
    ym = simulate_lti(A, B, C, D, t, u, method=hold, algorithm="modal")
    yl = simulate_lti(A, B, C, D, t, u, method=hold, algorithm="loop")
    peak = np.max(np.abs(yl), axis=0)
    live = peak > 1e-12 * np.max(peak[[fam.output_index(o) for o in ("beta", "alpha")]])
    live &= np.array([o not in ("x", "y") for o in fam.outputs])
    assert np.max(np.abs(ym - yl)[:, live] / peak[live]) <= 1e-9


@pytest.mark.parametrize("method", ["foh", "zoh"])
def test_first_order_analytic(method):
    # x' = -a x + u: ramp (FOH) and step (ZOH) responses in closed form
    a = 3.0
    t = np.linspace(0.0, 2.0, 41)
    if method == "foh":
        u = t.copy()  # ramp, exact under FOH
        exact = t / a - (1 - np.exp(-a * t)) / a**2
    else:
        u = np.ones_like(t)
        exact = (1 - np.exp(-a * t)) / a
    y = simulate_lti([[-a]], [[1.0]], [[1.0]], [[0.0]], t, u, method=method)
    # the hold is exact for this input: only rounding of exp() and of 40 steps separates the
    # closed form from the run (~1e-16 relative); y crosses no zero after t = 0, atol covers it
    np.testing.assert_allclose(y[:, 0], exact, rtol=1e-12, atol=1e-15)


def test_matches_forced_response_short():
    rng = np.random.default_rng(5)
    A, B, C, D = _stable(rng, 5, 2, 2)
    sys = ct.ss(A, B, C, D)
    t = np.linspace(0.0, 3.0, 601)
    u = np.column_stack([np.sin(3 * t), (t > 1).astype(float)])
    y = simulate_lti(A, B, C, D, t, u, method="foh")
    yr = ct.forced_response(sys, T=t, U=u.T).outputs.T
    assert np.max(np.abs(y - yr)) <= 1e-10 * np.max(np.abs(yr))


def test_seed_closed_loop_matches_forced_response(seed):
    cl = amb.closed_loop(seed, 3000 * amb.RPM)
    t = np.arange(5001) * 1e-4
    u = np.zeros((t.size, cl.ninputs))
    u[:, cl.input_labels.index("thetadot_x")] = np.interp(t, [0, 0.1, 0.5], [0, 0.1, 0.1])
    y = simulate_lti(cl.A, cl.B, cl.C, cl.D, t, u)
    yr = ct.forced_response(cl, T=t, U=u.T).outputs.T
    k = [cl.output_labels.index(o) for o in ("beta", "alpha", "xu", "i_xu", "i_yu", "M_beta")]
    assert np.max(np.abs(y[:, k] - yr[:, k]) / np.max(np.abs(yr[:, k]), axis=0)) <= 1e-9


def test_discrete_matches_forced_response():
    rng = np.random.default_rng(3)
    A, B, C, D = _stable(rng, 4, 1, 2)
    sysd = ct.sample_system(ct.ss(A, B, C, D), 0.01)
    t = np.arange(300) * 0.01
    u = rng.standard_normal(t.size)
    y = simulate_lti(sysd.A, sysd.B, sysd.C, sysd.D, t, u, dt=0.01)
    yr = ct.forced_response(sysd, T=t, U=u).outputs.T
    np.testing.assert_allclose(y, yr, rtol=1e-10, atol=1e-12 * np.max(np.abs(yr)))


def test_discretize_zoh_matches_scipy():
    import scipy.signal as ss

    rng = np.random.default_rng(1)
    A, B, C, D = _stable(rng, 4, 2, 1)
    Phi, G0, G1 = discretize(A, B, 0.05, "zoh")
    Ad, Bd, *_ = ss.cont2discrete((A, B, C, D), 0.05, method="zoh")
    # two evaluations of the same matrix exponential (Pade with scaling and squaring) of an
    # O(1) matrix: they agree to ~1e-15; 1e-12 / 1e-14 leave room for another LAPACK
    np.testing.assert_allclose(Phi, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(G0, Bd, rtol=1e-12, atol=1e-14)
    assert not np.any(G1)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"t": np.array([0.0, 0.1, 0.3])}, "uniform"),
        ({"t": np.array([0.0])}, "at least 2"),
        ({"method": "cubic"}, "foh"),
        ({"u": np.full(11, np.nan)}, "non-finite"),
        ({"dt": 0.5}, "must equal"),
        ({"algorithm": "fast"}, "algorithm"),
    ],
)
def test_bad_arguments(kw, match):
    args = {"t": np.linspace(0, 1, 11), "u": np.ones(11)}
    args.update(kw)
    if args["u"].shape[0] != args["t"].shape[0] and "u" not in kw:
        args["u"] = np.ones(args["t"].shape[0])
    with pytest.raises(InputError, match=match):
        simulate_lti([[-1.0]], [[1.0]], [[1.0]], [[0.0]], **args)
