"""Fast frequency responses agree with direct solves of (x I - A) X = B."""

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import frequency_responses, loop_responses
from amb_design.analysis.loopmetrics import AMP_IN, AMP_OUT, SENSOR_IN, SENSOR_OUT
from amb_design.errors import InputError
from amb_design.model import closed_loop_family, direct_response, factorize, frequency_grid

INS = (*SENSOR_IN, *AMP_IN)
OUTS = (*SENSOR_OUT, *AMP_OUT)


def _rel_err_per_response(H, Hd):
    """max |H - Hd| over frequency divided by each response's peak |Hd| (SISO entries)."""
    peak = np.max(np.abs(Hd), axis=0)
    err = np.max(np.abs(H - Hd), axis=0)
    mask = peak > 1e-12 * peak.max()
    return np.max(err[mask] / peak[mask])


@pytest.mark.parametrize("method", ["auto", "eig", "schur"])
@pytest.mark.parametrize(
    "changes",
    [{}, {"controller.Ts": 1e-4, "controller.delay_samples": 1}, {"controller.kD": 0.005}],
)
def test_fast_response_matches_direct_solve(seed, method, changes):
    d = seed.updated(changes) if changes else seed
    speeds = np.array([0.0, 3000.0, 6000.0]) * amb.RPM
    w = frequency_grid(d, 400)
    fam = closed_loop_family(d)
    H = frequency_responses(d, speeds, w, INS, OUTS, method=method, family=fam)
    ii, oo = fam.input_index(INS), fam.output_index(OUTS)
    for k, sp in enumerate(speeds):
        A, B, C, D = fam.balanced(sp)
        x = np.exp(1j * w * fam.dt) if fam.dt else 1j * w
        Hd = direct_response(A, B[:, ii], C[oo], D[np.ix_(oo, ii)], x)
        assert _rel_err_per_response(H[k], Hd) < 1e-9


def test_balanced_agrees_with_python_control_on_balanced_system(seed):
    fam = closed_loop_family(seed)
    A, B, C, D = fam.balanced(3000 * amb.RPM)
    ii, oo = fam.input_index(SENSOR_IN), fam.output_index(SENSOR_OUT)
    sys = ct.ss(A, B[:, ii], C[oo], D[np.ix_(oo, ii)])
    w = np.logspace(0, 4.5, 300)
    ref = np.moveaxis(ct.frequency_response(sys, w).complex, -1, 0)
    mine = factorize(A, B[:, ii], C[oo], D[np.ix_(oo, ii)]).block(0, w)
    assert _rel_err_per_response(mine, ref) < 1e-9


def test_unbalanced_matrices_give_the_same_response(seed):
    # balancing is a similarity: the direct solve on the raw matrices agrees (loosely, since
    # the raw realization is badly scaled)
    fam = closed_loop_family(seed)
    A, B, C, D = fam.at(3000 * amb.RPM)
    ii, oo = fam.input_index(SENSOR_IN), fam.output_index(SENSOR_OUT)
    w = np.logspace(0, 4, 50)
    raw = direct_response(A, B[:, ii], C[oo], D[np.ix_(oo, ii)], 1j * w)
    fast = frequency_responses(seed, [3000 * amb.RPM], w, SENSOR_IN, SENSOR_OUT, family=fam)[0]
    assert _rel_err_per_response(fast, raw) < 1e-6


def test_loop_responses_consistency(seed):
    lr = loop_responses(seed, speeds=[0.0, 6000 * amb.RPM], freqs=np.logspace(0, 4, 200))
    # sigma_max of the 4x4 sensitivity bounds every diagonal entry
    assert np.all(lr.sigma_max >= np.abs(lr.S).max(axis=2) * (1 - 1e-12))
    # S = 1/(1+L) by construction; L -> 0 at high frequency, S -> 1
    np.testing.assert_allclose(np.abs(lr.S[:, -1]), 1.0, atol=0.05)
    # the symmetric seed: the four channels have the same |S|
    np.testing.assert_allclose(np.abs(lr.S[..., 0]), np.abs(lr.S[..., 3]), rtol=1e-8)


def test_frequency_responses_rejects_bad_input(seed):
    with pytest.raises(InputError, match="freqs"):
        frequency_responses(seed, [0.0], [-1.0, 2.0], SENSOR_IN, SENSOR_OUT)
    with pytest.raises(InputError, match="signal"):
        frequency_responses(seed, [0.0], [1.0, 2.0], ["nope"], SENSOR_OUT)
    ds = seed.updated({"controller.Ts": 1e-4})
    with pytest.raises(InputError, match="Nyquist"):
        frequency_responses(ds, [0.0], [1.0, 1e6], SENSOR_IN, SENSOR_OUT)
    with pytest.raises(InputError, match="method"):
        frequency_responses(seed, [0.0], [1.0, 2.0], SENSOR_IN, SENSOR_OUT, method="lu")
