"""Margins: python-control cross-checks, eigenvalue checks of the destabilizing perturbation."""

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import disk_gain_phase, loop_system, margins
from amb_design.analysis.robustness import _smax, multiloop_bound
from amb_design.errors import InputError

SPEEDS = np.array([0.0, 3000.0, 6000.0]) * amb.RPM


@pytest.fixture(scope="module")
def seed_margins(seed):
    return margins(seed, speeds=SPEEDS)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_against_python_control_stability_margins(seed, seed_margins, k):
    L = loop_system(seed, SPEEDS[k], "xu")
    gm, pm = ct.stability_margins(L)[:2]
    assert seed_margins.gain_margin_db[k, 0] == pytest.approx(abs(20 * np.log10(gm)), rel=1e-6)
    assert seed_margins.phase_margin_deg[k, 0] == pytest.approx(pm, rel=1e-6)
    GM = ct.stability_margins(L, returnall=True)[0]
    GM = GM[np.isfinite(GM) & (GM > 1e-6)]
    assert seed_margins.gain_upper[k, 0] == pytest.approx(GM[GM > 1].min(), rel=1e-6)
    assert seed_margins.gain_lower[k, 0] == pytest.approx(GM[GM < 1].max(), rel=1e-6)


@pytest.mark.parametrize("skew", [0.0, 1.0])
def test_disk_margin_against_python_control(seed, skew):
    m = margins(seed, speeds=SPEEDS[2:], skew=skew)
    L = loop_system(seed, SPEEDS[2], "xu")
    grid = np.logspace(-1, 4.5, 5000)
    dm, dgm, dpm = ct.disk_margins(L, grid, skew=skew)
    # ours is refined between grid points: never larger, and within the grid error
    assert m.disk_margin[0, 0] <= dm * (1 + 1e-9)
    assert m.disk_margin[0, 0] == pytest.approx(dm, rel=1e-3)
    assert m.disk_gain_margin_db[0, 0] == pytest.approx(dgm, rel=1e-3)
    assert m.disk_phase_margin_deg[0, 0] == pytest.approx(dpm, rel=1e-3)
    if skew == 1.0:  # the ISO quantity
        Lw = ct.frequency_response(L, grid).complex.ravel()
        assert m.disk_margin[0, 0] == pytest.approx(np.min(np.abs(1 + Lw)), rel=1e-4)


def _cl_unstable(A):
    return np.max(np.linalg.eigvals(A).real) > 0


@pytest.mark.parametrize("k", [0, 2])
def test_gain_margins_bracket_instability_by_eigenvalues(seed, seed_margins, k):
    L = loop_system(seed, SPEEDS[k], "xu")
    A, b, c = L.A, L.B, L.C
    for g, inside in (
        (seed_margins.gain_upper[k, 0], 0.99),
        (seed_margins.gain_upper[k, 0], 1.01),
        (seed_margins.gain_lower[k, 0], 1.01),
        (seed_margins.gain_lower[k, 0], 0.99),
    ):
        unstable = _cl_unstable(A - g * inside * b @ c)
        should = (inside > 1) if g > 1 else (inside < 1)
        assert unstable == should


@pytest.mark.parametrize("k", [0, 2])
def test_delay_margin_brackets_instability_by_eigenvalues(seed, seed_margins, k):
    L = loop_system(seed, SPEEDS[k], "xu")
    tau = seed_margins.delay_margin_s[k, 0]
    for f, expect in ((0.95, False), (1.05, True)):
        P = ct.ss(ct.tf(*ct.pade(f * tau, 9)))
        cl = ct.feedback(L * P, 1)
        assert (np.max(cl.poles().real) > 0) == expect


def test_margins_shrink_with_extra_delay_and_multiloop_is_tighter(seed, seed_margins):
    slow = margins(seed.with_params({"delay": 1e-4}), speeds=SPEEDS)
    assert np.all(np.abs(slow.phase_margin_deg) < np.abs(seed_margins.phase_margin_deg))
    assert np.all(slow.disk_margin < seed_margins.disk_margin)
    assert np.all(slow.delay_margin_s < seed_margins.delay_margin_s)
    m = seed_margins
    assert np.all(m.multiloop_disk_margin <= m.disk_margin.min(axis=1) * (1 + 1e-9))
    # the exact bracket at the worst speed: [proved lower bound, counterexample], valid and,
    # for the seed, tight; the grid estimate is close to it but NOT a bound (the plotting grid
    # misses the peak: on the seed at 4000 rpm it lies above the counterexample)
    ml = m.multiloop
    assert ml.alpha_lower <= ml.alpha_upper * (1 + 1e-9)
    assert ml.alpha_upper == pytest.approx(ml.alpha_lower, rel=1e-6)
    assert m.worst["multiloop_disk_margin"] == ml.alpha_lower
    assert m.multiloop_disk_margin_upper == ml.alpha_upper
    assert m.multiloop_disk_margin.min() == pytest.approx(ml.alpha_lower, rel=1e-2)
    assert np.all(m.multiloop_disk_margin >= m.multiloop_disk_margin_unstructured * (1 - 1e-12))


def test_multiloop_bound_is_a_valid_d_scaled_bound():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(2, 300, 4, 4)) + 1j * rng.normal(size=(2, 300, 4, 4))
    M[..., 0, :] *= 20.0  # badly scaled rows: D-scaling must help
    ub, un, _ = multiloop_bound(M)
    # the unstructured bound is the largest singular value, here by the same SVD route:
    # relative accuracy ~n*eps for the largest singular value; 1e-12 leaves a margin of 1e3
    np.testing.assert_allclose(un, _smax(M).max(axis=1), rtol=1e-12)
    assert np.all(ub < 0.8 * un)
    # a lower bound of mu: the spectral radius of M (for complex diagonal Delta)
    rho = np.max(np.abs(np.linalg.eigvals(M)), axis=-1).max(axis=1)
    assert np.all(ub >= rho * (1 - 1e-9))


def test_input_loops_and_unstable_design(seed):
    mi = margins(seed, speeds=SPEEDS[:1], loop="input")
    assert mi.loop == "input" and mi.gain_margin_db[0, 0] > 6
    bad = margins(seed.updated({"controller.kP": 0.3}), speeds=SPEEDS[:1])
    assert not bad.stable[0] and bad.disk_margin[0, 0] == 0.0
    assert bad.multiloop_disk_margin[0] == 0.0


def test_disk_gain_phase_formula():
    # balanced disk (skew 0): gain interval (1 - a/2)/(1 + a/2) .. (1 + a/2)/(1 - a/2)
    a = 0.5
    gm, pm = disk_gain_phase(a, 0.0)
    assert gm == pytest.approx(20 * np.log10((1 + a / 2) / (1 - a / 2)))
    assert pm == pytest.approx(np.degrees(2 * np.arctan(a / 2)))


def test_dict_and_plot(seed, seed_margins):
    import json

    from matplotlib.figure import Figure

    d = seed_margins.to_dict()
    json.dumps(d)
    assert set(d["channels"]["xu"]) >= {
        "gain_margin_db",
        "phase_margin_deg",
        "delay_margin_s",
        "disk_margin",
    }
    assert isinstance(seed_margins.plot(), Figure)


@pytest.mark.parametrize(("kw", "match"), [({"loop": "x"}, "loop"), ({"skew": 2.0}, "skew")])
def test_rejects_bad_input(seed, kw, match):
    with pytest.raises(InputError, match=match):
        margins(seed, speeds=[0.0], **kw)
