"""Stability over the continuous speed range: the certificate finds what a grid of speeds
misses; a free base's only rigid-body modes are at zero; the nutation they become is named."""

from __future__ import annotations

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import campbell, first_unstable_speed, nutation_mode, speed_stability
from amb_design.model import speed_grid

RPM = amb.RPM

#: A real design unstable only between grid speeds (found by a random search of the seed's
#: controller, amplifier, delay and axial geometry with the certificate, then a sweep of the
#: delay to the edge of the window): the nutation (forward tilt) rises through the forward
#: translation mode at 164 Hz near 3330 rpm; the non-collocated lower sensor (40 mm against the
#: bearing's 25 mm) couples them, and in the veering the 109.4 us loop delay leaves one of them
#: negatively damped for 24 rpm.
WINDOW = {
    "controller.kP": 21.0,
    "controller.kD": 0.0075,
    "controller.N": 24000.0,
    "amplifier.time_constant": 1.67e-4,
    "controller.delay": 1.094e-4,
    "sensors.l_su": 0.026,
    "sensors.l_sd": 0.040,
    "bearings.l_mu": 0.026,
    "bearings.l_md": 0.025,
    "rotor.Jd": 0.0197,
}


@pytest.fixture(scope="module")
def window(seed):
    d = seed.updated(WINDOW)
    return d, speed_stability(d)


def _growth(d, speeds):
    fam = amb.closed_loop_family(d)
    return np.max(np.linalg.eigvals(fam.A_stack(np.atleast_1d(speeds))).real, axis=1)


def test_certificate_finds_the_window_every_view_grid_misses(window):
    d, st = window
    assert not st.stable and st.proved and st.bound == "exact"
    ((lo, hi, n),) = st.unstable_intervals
    assert n == 2  # a complex pair
    assert 3300 < lo / RPM < hi / RPM < 3347  # between the grid speeds of 41 and 50
    assert (hi - lo) / RPM < 40
    assert st.first_unstable_speed == pytest.approx(lo, rel=1e-12)
    # the grids of the gates (21), the report (41) and the library default (50) are stable
    for n_speeds in (21, 41, 50):
        assert np.all(_growth(d, speed_grid(d, n_speeds)) < 0), n_speeds
    # independent check with the eigenvalues: unstable inside, stable just outside (the
    # crossings are accurate to ~1e-9 relative; 1e-6 is far from both)
    assert _growth(d, 0.5 * (lo + hi))[0] > 0
    assert np.all(_growth(d, [lo * (1 - 1e-6), hi * (1 + 1e-6)]) < 0)
    assert np.all(_growth(d, [lo * (1 + 1e-6), hi * (1 - 1e-6)]) > 0)
    assert st.crossing_frequencies / (2 * np.pi) == pytest.approx([164.0, 164.6], abs=0.1)


def test_first_unstable_speed_is_the_certificate(window, seed):
    d, st = window
    assert first_unstable_speed(d) == st.first_unstable_speed
    assert first_unstable_speed(seed) is None
    # a grid search would have reported a stable design
    assert campbell(d, speeds=speed_grid(d, 41)).stable


def test_sampled_design_is_searched_and_says_so(seed):
    st = speed_stability(seed.updated({"controller.Ts": 1e-3, "controller.delay_samples": 1}))
    assert not st.stable and not st.proved and st.bound == "lower bound"
    assert "searched" in st.statement
    assert st.first_unstable_speed == 0.0


@pytest.fixture(scope="module")
def free(seed):
    return seed.updated({"base.model": "coupled"})


def test_free_base_rigid_body_modes_are_only_the_zeros(free):
    st = speed_stability(free)
    assert st.n_rigid == 2  # the base attitude: zero at every speed (deflated)
    assert not st.stable and st.proved
    ((lo, hi, n),) = st.unstable_intervals
    assert (lo, hi, n) == (free.speed.min, free.speed.max, 2)


def test_nutation_is_named_and_matches_the_rigid_gyrostat(free):
    """The slow whole-spacecraft nutation of JD = 125 kg m^2: Jp Omega / (JD + Jd) rad/s for the
    rotor locked to the base; the finite bearing stiffness and the controller's integral action
    move it by 0.1 % and make it grow."""
    m = nutation_mode(free, 3000 * RPM)
    H = free.rotor.Jp * 3000 * RPM
    assert m.estimate == pytest.approx(H / (free.base.JD + free.rotor.Jd), rel=1e-12)
    assert m.frequency == pytest.approx(m.estimate, rel=2e-3)
    assert m.base_participation > 0.99
    assert m.unstable and 1e-5 < m.growth < 1e-4
    # the growth is far above what rounding can move the eigenvalue by: first-order
    # perturbation bound kappa * eps * ||A|| (kappa from the left/right eigenvectors)
    fam = amb.closed_loop_family(free)
    import scipy.linalg as sla

    A = fam.balanced(3000 * RPM)[0]
    lam, vl, vr = sla.eig(A, left=True, right=True)
    i = int(np.argmin(np.abs(lam - m.eigenvalue)))
    kappa = 1 / abs(vl[:, i].conj() @ vr[:, i])
    assert m.growth > 1e3 * kappa * np.finfo(float).eps * np.linalg.norm(A, 2)
    assert "nutation" in m.statement and "GROWS" in m.statement


def test_an_attitude_loop_keeps_the_base_stable(seed):
    d = seed.updated({"base.model": "coupled", "base.attitude_bandwidth_hz": 0.5})
    st = speed_stability(d)
    assert st.stable and st.n_rigid == 0


# --------------------------------------------------------------------------------------------
# piecewise-affine families (the speed-tracking notch): the certificate band by band
# --------------------------------------------------------------------------------------------
def test_banded_certificate_finds_a_jump_at_a_band_edge_and_a_crossing_inside():
    """Analytic: band 1 (W < 500) is a stable focus (damping -2); band 2 has damping
    -1 + 1e-3 W: stable on [500, 1000), the pair crosses at W = 1000 (frequency 10 rad/s);
    band 3 (from 1500) jumps to damping +1: two growing eigenvalues from 1500 on. No pencil
    sees a jump; the band edges must."""
    from amb_design.model.exact import banded_speed_certificate, speed_certificate

    R = np.array([[0.0, 10.0], [-10.0, 0.0]])
    Z = np.zeros((2, 2))
    bands = [
        (-np.inf, 500.0, R - 2 * np.eye(2), Z),
        (500.0, 1500.0, R - np.eye(2), 1e-3 * np.eye(2)),
        (1500.0, np.inf, R + np.eye(2), Z),
    ]
    c = banded_speed_certificate(bands, 0.0, 2000.0)
    assert not c.stable and c.bound == "exact"
    # 1e-9: the certificate's Newton-refined crossing of an exactly linear damping
    assert c.first_unstable_speed == pytest.approx(1000.0, rel=1e-9)
    assert c.crossing_frequencies[0] == pytest.approx(10.0, rel=1e-9)
    iv = c.unstable_intervals
    # one stretch of two growing eigenvalues from the crossing on (the jump at 1500 keeps the
    # count at 2, so the stretches merge), and the band edge is an interval edge, exactly
    assert iv == [(pytest.approx(1000.0, rel=1e-9), 2000.0, 2)]
    assert 1500.0 in c.interval_edges.tolist()
    # one band: the same object as the affine certificate
    one = banded_speed_certificate(bands[:1], 0.0, 400.0)
    ref = speed_certificate(bands[0][2], bands[0][3], 0.0, 400.0)
    assert one.stable and ref.stable and np.array_equal(one.interval_edges, ref.interval_edges)


def test_banded_certificate_refuses_a_gap():
    from amb_design.errors import InputError
    from amb_design.model.exact import banded_speed_certificate

    A = -np.eye(2)
    with pytest.raises(InputError, match="bands"):
        banded_speed_certificate([(-np.inf, 1.0, A, A * 0), (2.0, np.inf, A, A * 0)], 0.0, 3.0)


def test_an_undecidable_interval_takes_its_neighbours_count_across_a_non_crossing():
    """The unstable count changes only where an eigenvalue crosses the axis. An interval whose
    count cannot be decided (a real part within rounding throughout, marked -1) takes its
    neighbour's across a candidate where no real part changes sign, and is refused across a
    true crossing. Analytic pair: Re(lambda) = 1e-3 (W - c), Im = +-10."""
    from amb_design.errors import SolverFailure
    from amb_design.model.exact.speed import _propagate_counts

    R = np.array([[0.0, 10.0], [-10.0, 0.0]])
    edges = np.array([0.0, 1.0, 2.0])
    for c, expect in ((-5.0, [2, 2]), (1.0, None)):  # crossing at W = c: outside, at the edge
        B0, B1 = R - 1e-3 * c * np.eye(2), 1e-3 * np.eye(2)
        if expect is None:
            with pytest.raises(SolverFailure, match="cannot decide"):
                _propagate_counts(B0, B1, edges, np.array([-1, 2]), 2.0)
        else:
            assert _propagate_counts(B0, B1, edges, np.array([-1, 2]), 2.0).tolist() == expect


def test_a_counterexample_that_overrides_the_certificate_fills_the_unstable_intervals(
    seed, monkeypatch
):
    """The override branch (a growing eigenvalue at a speed where the certificate counted
    none): the certificate of a design unstable at every speed (kP too small to hold the
    negative stiffness) is made to say 'stable' (counts 0, no crossing). The eigenvalues
    then decide: unstable, and the intervals name the stretches, each holding the speeds
    found growing, consistent with first_unstable_speed."""
    import dataclasses

    from amb_design.analysis import stability as stab

    real = stab.banded_speed_certificate

    def blind(bands, lo, hi):
        c = real(bands, lo, hi)
        return dataclasses.replace(
            c,
            stable=True,
            first_unstable_speed=None,
            crossing_speeds=np.zeros(0),
            crossing_frequencies=np.zeros(0),
            crossing_changes=np.zeros(0, int),
            interval_unstable=np.zeros_like(c.interval_unstable),
        )

    monkeypatch.setattr(stab, "banded_speed_certificate", blind)
    d = seed.updated({"controller.kP": 0.3})
    r = stab.speed_stability(d)
    assert not r.stable and "exact counterexample" in r.method
    assert r.unstable_intervals, "an unstable result names where"
    lo, hi, n = r.unstable_intervals[0]
    assert lo <= r.first_unstable_speed <= hi and n >= 1
    for a, b, k in r.unstable_intervals:
        assert d.speed.min <= a < b <= d.speed.max and k >= 1
        g, _ = stab._growth_at(stab.closed_loop_family(d), [0.5 * (a + b)])
        assert g[0] > 0  # independent check: the eigenvalues grow inside each interval
    assert "UNSTABLE in" in r.statement and "growing" in r.statement


def test_sampled_search_evaluates_the_schedule_breakpoints(seed):
    """A sampled loop is searched over speed; a feature of the gain schedule narrower than the
    grid (kD dropped to 0 on 2104-2106 rpm, 1 rpm wide against a 10 rpm grid) lies between its
    breakpoints, which the search evaluates: found unstable there (the continuous twin of the
    same design is PROVED unstable on the same stretch)."""
    sched = {
        "controller.schedule.speed_rpm": [0.0, 2104.0, 2105.0, 2106.0, 4000.0],
        "controller.schedule.kD": [0.02, 0.02, 0.0, 0.02, 0.02],
    }
    d = seed.updated({**sched, "controller.Ts": 1e-4})
    st = speed_stability(d)
    assert not st.stable and st.bound == "lower bound"
    assert 2104.0 * amb.RPM < st.first_unstable_speed < 2106.0 * amb.RPM
    cont = speed_stability(seed.updated(sched))
    assert not cont.stable and cont.proved
    assert 2104.0 * amb.RPM < cont.first_unstable_speed < 2106.0 * amb.RPM
