"""The analysis's per-speed numbers are exact over frequency: ``loop_metrics`` (the batched
Hamiltonian and pencil methods every view reads) against the one-system routines of
``amb_design.model.exact``, a dense frequency grid, python-control, and the closed-loop
eigenvalues at the gains the margins name."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import loop_metrics
from amb_design.analysis.loopmetrics import SENSOR_IN, SENSOR_OUT
from amb_design.model import exact as ex
from amb_design.model import frequency_band

SPEED = 4000 * amb.RPM
CASES = {
    "seed": {},
    # the lower gain margin's phase crossover at 0.32 rad/s
    "low_gain": {"controller.kP": 0.6, "controller.kI": 0.002},
    # the peak at 8.9 kHz, between the old gate grid's end and the new band's
    "high_bandwidth": {
        "sensors.ks": 8e6,
        "controller.kD": 0.001,
        "controller.N": 1e6,
        "amplifier.time_constant": 1e-6,
        "controller.delay": 2e-5,
    },
    "sampled": {"controller.Ts": 1e-4, "controller.delay_samples": 1},
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request, seed):
    d = seed.updated(CASES[request.param])
    fam = amb.closed_loop_family(d)
    lm = loop_metrics(fam, np.array([SPEED]))
    A, B, C, D = fam.select(SPEED, SENSOR_IN, SENSOR_OUT)
    j = 1  # channel xd (xu is the same by the up/down symmetry of these designs)
    S = (A, B[:, [j]], C[[j]], D[[j]][:, [j]])
    return request.param, d, fam, lm, S, j


def _dense(S, dt, band, n=40000):
    A, B, C, D = S
    w = np.geomspace(band[0], band[1], n)
    x = np.exp(1j * w * dt) if dt else 1j * w
    lam, V = np.linalg.eig(A)
    r = (C @ V)[0] * np.linalg.solve(V, B)[:, 0]
    return w, (r[None, :] / (x[:, None] - lam[None, :])).sum(axis=1) + D[0, 0]


def test_peak_is_the_hamiltonian_norm_and_no_grid_point_exceeds_it(case):
    _, d, fam, lm, S, j = case
    pk = lm.peak[0, j]
    ref = ex.peak_sensitivity(*S, fam.dt)
    # both are within 2e-9 of the norm (the stated tolerance of each method)
    assert pk == pytest.approx(ref.norm, rel=5e-9)
    _w, s = _dense(S, fam.dt, frequency_band(d))
    # no frequency of a 40 000-point grid beats it by more than rounding (1e-12 relative)
    assert np.max(np.abs(s)) <= pk * (1 + 1e-12)
    # and the grid comes close to it (a smooth peak; the grid spacing is 4e-4 relative)
    assert np.max(np.abs(s)) >= pk * (1 - 1e-5)


def test_disk_margin_matches_the_one_system_routine(case):
    _, _d, fam, lm, S, j = case
    ref = ex.disk_margin(*S, fam.dt)
    assert lm.disk_margin[0, j] == pytest.approx(ref.alpha, rel=5e-9)


def test_gain_margins_are_where_a_closed_loop_pole_reaches_the_boundary(case):
    """Independent of both methods: the closed loop with the loop gain scaled by k is stable
    just inside the two margins and unstable just outside (eigenvalues of A_L - k b c)."""
    _, _d, fam, lm, S, j = case
    AL, bL, cL, dL = ex.loop_from_sensitivity(*S)
    assert abs(dL[0, 0]) < 1e-12  # the sensitivity has D = 1: L strictly proper

    def unstable(k):
        lam = np.linalg.eigvals(AL - k / (1 + k * dL[0, 0]) * bL @ cL)
        return bool(np.any((np.abs(lam) > 1) if fam.dt else (lam.real > 0)))

    lo, hi = lm.gain_lower[0, j], lm.gain_upper[0, j]
    assert 0 < lo < 1 < hi
    # 1e-6 relative: the margins are accurate to ~1e-10, the counts flip within rounding
    assert unstable(lo * (1 - 1e-6)) and not unstable(lo * (1 + 1e-6))
    assert not unstable(1.0)
    if np.isfinite(hi):
        assert unstable(hi * (1 + 1e-6)) and not unstable(hi * (1 - 1e-6))
    g = ex.gain_margins(AL, bL, cL, dL, fam.dt)
    assert lo == pytest.approx(g.k_down, rel=1e-8)
    assert hi == pytest.approx(g.k_up, rel=1e-8)
    assert lm.gain_margin_down_db[0, j] == pytest.approx(-20 * np.log10(lo), rel=1e-12)


def test_phase_and_delay_margins_match_the_one_system_routine(case):
    _, _d, fam, lm, S, j = case
    p = ex.phase_margins(*ex.loop_from_sensitivity(*S), fam.dt)
    assert lm.phase_margin_deg[0, j] == pytest.approx(p.phase_margin_deg, abs=1e-7)
    assert lm.delay_margin_s[0, j] == pytest.approx(p.delay_margin_s, rel=1e-8)
    assert lm.phase_margin_omega[0, j] == pytest.approx(p.w_phase, rel=1e-8)


def test_continuous_margins_match_python_control(case):
    """python-control's stability_margins on the same loop, built by python-control from the
    closed loop's named signals, as frequency-response data on a dense grid (its state-space
    polynomial route overflows on this 20-state loop)."""
    name, d, _fam, lm, _S, j = case
    if name not in ("seed", "low_gain"):
        pytest.skip("two continuous cases suffice (python-control's FRD route is slow)")
    Ssys = amb.closed_loop(d, SPEED)["sensor_xd", "d_sensor_xd"]
    L = ct.ss(*ex.loop_from_sensitivity(Ssys.A, Ssys.B, Ssys.C, Ssys.D))
    gm, pm, *_ = ct.stability_margins(ct.frd(L, np.geomspace(*frequency_band(d), 3000)))
    # python-control reports the gain margin nearest 0 dB and the phase margin of smallest
    # magnitude, interpolated between grid points (relative spacing 5e-3): 1e-2 dB / 1e-2 deg
    assert abs(20 * np.log10(gm)) == pytest.approx(lm.gain_margin_db[0, j], abs=1e-2)
    assert pm == pytest.approx(lm.phase_margin_deg[0, j], abs=1e-2)


def test_one_speed_alone_or_in_a_batch_gives_the_same_bits(case):
    _, _d, fam, lm, _S, _j = case
    both = loop_metrics(fam, np.array([0.0, SPEED]))
    for key in ("peak", "gain_margin_down_db", "gain_margin_up_db", "phase_margin_deg"):
        np.testing.assert_array_equal(getattr(both, key)[1], getattr(lm, key)[0], key)
