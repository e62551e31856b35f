"""Nyquist encirclements of each channel's loop agree with the closed-loop eigenvalues."""

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import LoopResponse, loop_responses, nyquist_stability

CASES = [
    ({}, 0.0),
    ({}, 3000.0),
    ({}, 60000.0),  # nutation unstable
    ({"controller.kP": 0.3}, 0.0),  # too little stiffness against Kh
    ({"controller.Ts": 1e-4}, 3000.0),
    ({"controller.Ts": 1e-4}, 60000.0),
]


@pytest.mark.filterwarnings("ignore::amb_design.errors.SpeedWarning")  # above the range on purpose
@pytest.mark.parametrize(("changes", "rpm"), CASES)
@pytest.mark.parametrize(("channel", "loop"), [("xu", "sensor"), ("yd", "input")])
def test_encirclements_agree_with_eigenvalues(seed, changes, rpm, channel, loop):
    d = seed.updated(changes) if changes else seed
    r = nyquist_stability(d, rpm * amb.RPM, channel, loop)
    # the eigenvalues of the full closed loop, from the model directly
    cl = amb.closed_loop(d, rpm * amb.RPM)
    p = cl.poles()
    n_unst = (
        int(np.sum(np.abs(p) > 1 + 1e-12)) if cl.isdtime(strict=True) else int(np.sum(p.real > 0))
    )
    assert r.closed_loop_unstable == r.eig_unstable == n_unst
    assert r.stable == (n_unst == 0)
    assert r.open_loop_unstable >= 1  # an AMB channel alone is unstable (negative stiffness)


def test_loop_plots(seed):
    from matplotlib.figure import Figure

    lr = loop_responses(seed, speeds=[0.0, 3000 * amb.RPM], freqs=np.logspace(-1, 4.5, 300))
    assert isinstance(lr, LoopResponse)
    assert isinstance(lr.plot(), Figure)
    assert isinstance(lr.plot_bode(channel="yd", loop="input"), Figure)
    assert isinstance(lr.plot_nyquist(channel="xu", speed=3000 * amb.RPM), Figure)
    d = lr.to_dict()
    assert d["peak_sigma_max"] >= max(d["peak_S"].values())
