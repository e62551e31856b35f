"""amb_design.model.exact against independent answers: dense grids with local refinement,
eigenvalue bisection, python-control, closed-form textbook cases and synthetic families whose
crossings are known by construction."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.optimize import brentq, linear_sum_assignment, minimize_scalar

import amb_design as amb
from amb_design.errors import InputError
from amb_design.model import exact as ex

RPM = 2 * np.pi / 60
CH = ("xu", "xd", "yu", "yd")


# ------------------------------------------------------------------------------------------
# fixtures: real matrices from the public API (built once per module)
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    """The reference computations here are many small solves: one BLAS thread is several
    times faster on a loaded 2-core machine (the library's own functions do the same)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="module")
def seed_design():
    return amb.load_design("seed_table1")


@pytest.fixture(scope="module")
def seed_family(seed_design):
    return amb.closed_loop_family(seed_design)


def _sens(design, speed, ch="xu"):
    S = amb.closed_loop(design, speed)[f"sensor_{ch}", f"d_sensor_{ch}"]
    return S


@pytest.fixture(scope="module")
def low_gain_design(seed_design):
    return seed_design.updated({"controller.kP": 0.6, "controller.kI": 0.002})


@pytest.fixture(scope="module")
def sampled_design(seed_design):
    return seed_design.updated({"controller.Ts": 1e-4, "controller.delay_samples": 1})


def _fr(sys, x):
    """Frequency response of a StateSpace at the complex points x by batched solves of the
    definition C (x I - A)^-1 B + D (no code of amb_design.model.exact): (F, p, m)."""
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    x = np.atleast_1d(np.asarray(x))
    out = []
    for c in np.array_split(x, max(1, x.size // 4000)):
        X = np.linalg.solve(
            c[:, None, None] * np.eye(A.shape[0]) - A, np.broadcast_to(B, (c.size, *B.shape))
        )
        out.append(C @ X + D)
    return np.concatenate(out)


def _grid_peak(f, w):
    """Largest value of f on the grid w, the 10 highest local maxima refined by bounded
    Brent between their neighbours. Returns (peak, frequency)."""
    v = f(w)
    best, wbest = float(v.max()), float(w[np.argmax(v)])
    inner = np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])) + 1
    for i in inner[np.argsort(-v[inner])][:10]:
        r = minimize_scalar(
            lambda x: -f(np.array([x]))[0],
            bounds=(w[i - 1], w[i + 1]),
            method="bounded",
            options={"xatol": 1e-12 * w[i + 1]},
        )
        if -r.fun > best:
            best, wbest = float(-r.fun), float(r.x)
    return best, wbest


def _random_similarity(rng, n):
    """A well-conditioned random similarity (cond < 10)."""
    while True:
        T = np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n)
        if np.linalg.cond(T) < 10:
            return T


# ------------------------------------------------------------------------------------------
# building blocks
# ------------------------------------------------------------------------------------------


def test_bialternate_eigenvalues_are_pairwise_sums():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((7, 7))
    lam = np.linalg.eigvals(A)
    i, j = np.tril_indices(7, -1)
    want = lam[i] + lam[j]
    got = np.linalg.eigvals(ex.bialternate_sum(A))
    # match by an optimal assignment (sorting complex numbers would tie-break on equal real
    # parts); eigenvalues of a random 21 x 21 matrix are accurate to ~1e-13 absolute
    r, c = linear_sum_assignment(np.abs(got[:, None] - want[None, :]))
    np.testing.assert_allclose(got[r], want[c], atol=1e-10)


def test_bialternate_is_linear():
    rng = np.random.default_rng(1)
    A, B = rng.standard_normal((2, 5, 5))
    np.testing.assert_allclose(
        ex.bialternate_sum(A + 2.5 * B),
        ex.bialternate_sum(A) + 2.5 * ex.bialternate_sum(B),
        atol=1e-13,
    )


@pytest.mark.parametrize("dt", [1e-4, 0.05])
def test_bilinear_map_is_exact_on_the_unit_circle(dt):
    rng = np.random.default_rng(2)
    A = 0.8 * np.linalg.qr(rng.standard_normal((5, 5)))[0]
    B, C, D = rng.standard_normal((5, 2)), rng.standard_normal((3, 5)), rng.standard_normal((3, 2))
    Ac, Bc, Cc, Dc = ex.bilinear_to_continuous(A, B, C, D, dt)
    for theta in (0.01, 0.7, 2.0, 3.1):
        z = np.exp(1j * theta)
        wc = (2 / dt) * np.tan(theta / 2)
        Gd = C @ np.linalg.solve(z * np.eye(5) - A, B) + D
        Gc = Cc @ np.linalg.solve(1j * wc * np.eye(5) - Ac, Bc) + Dc
        np.testing.assert_allclose(Gc, Gd, rtol=1e-10, atol=1e-12)  # rounding of two solves


def test_loop_from_sensitivity_algebra(seed_design):
    """L = S^-1 - 1 as a realization equals 1/S(jw) - 1 evaluated point by point."""
    S = _sens(seed_design, 3000 * RPM)
    L = ct.ss(*ex.loop_from_sensitivity(S.A, S.B, S.C, S.D))
    w = np.geomspace(0.1, 1e5, 40)
    np.testing.assert_allclose(L(1j * w), 1 / S(1j * w) - 1, rtol=1e-8)  # conditioning of S^-1
    # the assembled D is 1 to rounding, so L is strictly proper to rounding
    assert np.all(np.abs(ex.loop_from_sensitivity(S.A, S.B, S.C, S.D)[3]) <= 1e-14)


# ------------------------------------------------------------------------------------------
# 1. speed certificate
# ------------------------------------------------------------------------------------------


def _window_family(rng):
    """An affine family unstable exactly on (1040, 1370) rpm (a pair) and above 15000 rpm
    (a real eigenvalue), hidden by a random similarity and a stable random block.

    Companion block s^3 + a2 s^2 + a1 s + a0 with a2 = a1 = P + u, a0 = P^2 + d^2 + 2 P u,
    u = W - Wm: Routh's a2 a1 - a0 = u^2 - d^2 < 0 exactly for |u| < d, all a_i > 0.
    """
    w1, w2, w3 = 1040 * RPM, 1370 * RPM, 15000 * RPM
    wm, dd, P = 0.5 * (w1 + w2), 0.5 * (w2 - w1), 400.0
    # a_i(W) = c_i + W e_i
    a2 = (P - wm, 1.0)
    a1 = (P - wm, 1.0)
    a0 = (P * P + dd * dd - 2 * P * wm, 2 * P)
    C0 = np.array([[0, 1, 0], [0, 0, 1], [-a0[0], -a1[0], -a2[0]]])
    C1 = np.array([[0, 0, 0], [0, 0, 0], [-a0[1], -a1[1], -a2[1]]])
    R0, R1 = np.array([[-1e-3 * w3]]), np.array([[1e-3]])  # real eigenvalue 1e-3 (W - w3)
    K = -3.0 * np.eye(4) + rng.standard_normal((4, 4))  # stable random block
    K -= (np.max(np.linalg.eigvals(K).real) + 1.0) * np.eye(4)
    K1 = 1e-4 * rng.standard_normal((4, 4))  # small speed dependence, stays stable
    A0 = np.zeros((8, 8))
    A1 = np.zeros((8, 8))
    A0[:3, :3], A1[:3, :3] = C0, C1
    A0[3:4, 3:4], A1[3:4, 3:4] = R0, R1
    A0[4:, 4:], A1[4:, 4:] = K, K1
    T = _random_similarity(rng, 8)
    Ti = np.linalg.inv(T)
    return T @ A0 @ Ti, T @ A1 @ Ti, (w1, w2, w3)


@pytest.mark.parametrize("method", ["auto", "qz"])
def test_certificate_finds_a_window_a_grid_misses(method):
    rng = np.random.default_rng(3)
    A0, A1, (w1, w2, w3) = _window_family(rng)
    lo, hi = 0.0, 20000 * RPM
    grid = np.linspace(lo, hi, 21)
    grid_unstable = [np.max(np.linalg.eigvals(A0 + w * A1).real) > 0 for w in grid]
    assert not any(grid_unstable[:15])  # the 21-speed grid sees nothing below 15000 rpm
    c = ex.speed_certificate(A0, A1, lo, hi, method=method)
    assert not c.stable and c.bound == "exact"
    # crossings by construction; 1e-8 relative: generalized eigenvalues of a conditioned
    # (cond T < 10) 8 x 8 family are accurate to ~1e-12
    np.testing.assert_allclose(c.crossing_speeds, [w1, w2, w3], rtol=1e-8)
    np.testing.assert_array_equal(c.crossing_changes, [2, -2, 1])
    assert c.first_unstable_speed == pytest.approx(w1, rel=1e-8)
    assert [(round(a / RPM), round(b / RPM), k) for a, b, k in c.unstable_intervals] == [
        (1040, 1370, 2),
        (15000, 20000, 1),
    ]
    # the Hopf frequency is sqrt(a1) at the crossing; the real eigenvalue crosses at 0
    np.testing.assert_allclose(
        c.crossing_frequencies,
        [np.sqrt(400 + w1 - 0.5 * (w1 + w2)), np.sqrt(400 + w2 - 0.5 * (w1 + w2)), 0.0],
        atol=1e-6,
    )


def test_certificate_counts_match_a_dense_grid():
    rng = np.random.default_rng(4)
    A0, A1, _ = _window_family(rng)
    c = ex.speed_certificate(A0, A1, 0.0, 20000 * RPM)
    w = np.linspace(0.0, 20000 * RPM, 1201)
    w = w[np.min(np.abs(w[:, None] - c.crossing_speeds[None, :]), axis=1) > 1e-6]
    grid = np.array([np.sum(np.linalg.eigvals(A0 + x * A1).real > 0) for x in w])
    k = np.searchsorted(c.interval_edges, w, side="right") - 1
    k = np.clip(k, 0, c.interval_unstable.size - 1)
    np.testing.assert_array_equal(c.interval_unstable[k], grid)


def test_seed_first_unstable_speed_matches_bisection(seed_family):
    f = seed_family
    c = ex.speed_certificate(f.A0, f.A1, 0.0, 60000 * RPM)
    assert not c.stable and c.crossing_speeds.size == 1
    g = lambda w: np.max(np.linalg.eigvals(f.A0 + w * f.A1).real)  # noqa: E731
    w_b = brentq(g, 50000 * RPM, 60000 * RPM, xtol=1e-9)
    # eigenvalue bisection to 1e-9 rad/s; the certificate's root ~1e-11 relative
    assert c.first_unstable_speed == pytest.approx(w_b, rel=1e-9)
    assert c.first_unstable_speed / RPM == pytest.approx(54760, abs=5)
    assert c.interval_unstable.tolist() == [0, 2]
    # a pair: the frequency on the axis is the imaginary part of the critical eigenvalue
    lam = np.linalg.eigvals(f.A0 + c.first_unstable_speed * f.A1)
    assert c.crossing_frequencies[0] == pytest.approx(
        abs(lam[np.argmin(abs(lam.real))].imag), rel=1e-9
    )
    # the seed's own range is certified stable
    ok = ex.speed_certificate(f.A0, f.A1, 0.0, 6000 * RPM)
    assert ok.stable and ok.first_unstable_speed is None and ok.n_deflated == 0


def test_seed_lowrank_and_qz_agree(seed_family):
    f = seed_family
    a = ex.speed_certificate(f.A0, f.A1, 0.0, 100000 * RPM, method="lowrank")
    b = ex.speed_certificate(f.A0, f.A1, 0.0, 100000 * RPM, method="qz")
    np.testing.assert_allclose(a.crossing_speeds, b.crossing_speeds, rtol=1e-9)
    np.testing.assert_array_equal(
        a.interval_unstable[a.interval_unstable > 0][:1],
        b.interval_unstable[b.interval_unstable > 0][:1],
    )


def test_coupled_base_rigid_modes_deflated_and_growth_kept(seed_design):
    """Free base, no attitude loop: two base-attitude eigenvalues are 0 at every speed (set
    aside), while the slow whole-spacecraft nutation pair grows and must be flagged."""
    d = seed_design.updated({"base.model": "coupled"})
    f = amb.closed_loop_family(d)
    c = ex.speed_certificate(f.A0, f.A1, 0.0, 6000 * RPM)
    assert c.n_deflated == 2
    assert not c.stable and c.first_unstable_speed == 0.0
    # independent: at sample speeds, eigenvalues that are not exactly 0 (|lambda| < 1e-9
    # where the structural zeros sit at ~1e-16) with Re > 0
    for w in (500 * RPM, 2000 * RPM, 4000 * RPM, 5900 * RPM):
        lam = np.linalg.eigvals(f.A0 + w * f.A1)
        grid = int(np.sum((lam.real > 0) & (np.abs(lam) > 1e-9)))
        k = np.searchsorted(c.interval_edges, w, side="right") - 1
        assert c.interval_unstable[k] == grid == 2


def test_deflation_is_only_for_exact_zeros():
    """A mode at -1e-7 at every speed is not a structural zero: it stays (and is stable);
    one at +1e-7 is unstable."""
    for sign, stable in ((-1.0, True), (1.0, False)):
        A0 = np.diag([sign * 1e-7, -1.0, -2.0])
        A1 = np.zeros((3, 3))
        A1[1, 2] = 1.0
        c = ex.speed_certificate(A0, A1, 0.0, 10.0)
        assert c.n_deflated == 0 and c.stable is stable


def test_real_crossing_only():
    A0 = np.diag([2.0, -3.0])
    A1 = np.diag([-1.0, 0.0])  # eigenvalue 2 - W: stable above W = 2
    c = ex.speed_certificate(A0, A1, 0.0, 5.0)
    np.testing.assert_allclose(c.crossing_speeds, [2.0], rtol=1e-12)
    assert c.first_unstable_speed == 0.0 and c.interval_unstable.tolist() == [1, 0]
    assert c.crossing_frequencies[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"w_lo": 1.0, "w_hi": 1.0}, "w_hi"),
        ({"w_lo": 0.0, "w_hi": np.inf}, "w_lo"),
        ({"A1": np.eye(3)}, "A1"),
        ({"A0": np.array([[np.nan, 0], [0, 1]])}, "A0"),
        ({"method": "fast"}, "method"),
    ],
)
def test_certificate_rejects_bad_input(kwargs, field):
    args = {"A0": -np.eye(2), "A1": np.eye(2), "w_lo": 0.0, "w_hi": 1.0, **kwargs}
    with pytest.raises(InputError) as err:
        ex.speed_certificate(**args)
    assert err.value.field == field


# ------------------------------------------------------------------------------------------
# 1b. sampled loops
# ------------------------------------------------------------------------------------------


def test_sampled_search_finds_a_narrow_bump_between_grid_points():
    w0 = 1234.5

    def Ad(w):
        r = 0.99 + 0.02 * np.exp(-(((w - w0) / 30.0) ** 2))  # rho > 1 only on |w - w0| < 25
        return r * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])

    r = ex.sampled_speed_search(Ad, 0.0, 3000.0, n_grid=31)  # spacing 100 > the window
    assert not np.any(r.rho > 1)  # the grid alone sees nothing
    assert r.unstable_found and r.bound == "lower bound"
    half = 30.0 * np.sqrt(np.log(2.0))  # where 0.99 + 0.02 exp(-x^2) = 1
    np.testing.assert_allclose(r.crossing_speeds, [w0 - half, w0 + half], rtol=1e-8)
    assert r.max_rho == pytest.approx(1.01, rel=1e-9)
    assert r.speed_max_rho == pytest.approx(w0, rel=1e-6)  # flat top: sqrt(xtol) accuracy


def test_sampled_seed_first_unstable_speed(sampled_design):
    f = amb.closed_loop_family(sampled_design)
    lo, hi = 15000 * RPM, 30000 * RPM
    r = ex.sampled_speed_search(lambda w: f.at(w)[0], lo, hi, n_grid=16)
    assert r.unstable_found
    w = r.first_unstable_speed
    rho = lambda x: np.max(np.abs(np.linalg.eigvals(f.at(x)[0])))  # noqa: E731
    # refined to xtol = 1e-9 of the range: rho is below 1 just before, above just after
    assert rho(w * (1 - 1e-6)) < 1 < rho(w * (1 + 1e-6))
    assert 20000 * RPM < w < 25000 * RPM


# ------------------------------------------------------------------------------------------
# 2. H-infinity norm
# ------------------------------------------------------------------------------------------


def test_hinf_second_order_closed_form():
    for zeta in (0.01, 0.1, 0.5):
        A = np.array([[-2 * zeta, -1.0], [1.0, 0.0]])
        r = ex.hinf_norm(A, [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]])
        peak = 1 / (2 * zeta * np.sqrt(1 - zeta**2))
        assert r.norm == pytest.approx(peak, rel=1e-9)  # rtol 1e-9 by construction
        assert r.norm <= r.upper <= r.norm * (1 + 2.1e-9)
        # frequency: sigma is flat at the peak, located to ~sqrt(1e-12) relative
        assert r.frequency == pytest.approx(np.sqrt(1 - 2 * zeta**2), rel=1e-5)


def test_hinf_peak_at_zero_and_at_infinity():
    r0 = ex.hinf_norm([[-1.0]], [[1.0]], [[2.0]], [[0.0]])  # 2/(s + 1)
    assert r0.norm == pytest.approx(2.0, rel=1e-12) and r0.frequency == 0.0
    rinf = ex.peak_sensitivity([[-1.0]], [[1.0]], [[-1.0]], [[1.0]])  # s/(s + 1)
    assert rinf.norm == pytest.approx(1.0, rel=1e-12) and rinf.frequency == np.inf
    rn = ex.hinf_norm([[-0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)  # 1/(z + 0.5), at z = -1
    assert rn.norm == pytest.approx(2.0, rel=1e-9) and rn.frequency == pytest.approx(np.pi / 0.1)


def test_hinf_random_mimo_against_a_dense_grid():
    rng = np.random.default_rng(5)
    n = 12
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.05) * np.eye(n)
    B, C, D = rng.standard_normal((n, 3)), rng.standard_normal((2, n)), rng.standard_normal((2, 3))
    r = ex.hinf_norm(A, B, C, D)
    G = ct.ss(A, B, C, D)
    f = lambda w: np.linalg.svd(_fr(G, 1j * w), compute_uv=False)[:, 0]  # noqa: E731
    g, wg = _grid_peak(f, np.r_[0.0, np.geomspace(1e-3, 1e3, 20000)])  # the peak is at 0
    assert r.norm == pytest.approx(g, rel=1e-8)  # refined grid peak, double-precision svd
    assert r.frequency == pytest.approx(wg, abs=1e-3)
    # the norm is attained where it says (sigma_max there by python-control)
    sv = np.linalg.svd(G(1j * r.frequency), compute_uv=False)[0]
    assert sv == pytest.approx(r.norm, rel=1e-12)


def test_seed_sensitivity_peak_against_a_dense_grid(seed_design):
    S = _sens(seed_design, 4000 * RPM)
    r = ex.peak_sensitivity(S.A, S.B, S.C, S.D)
    g, wg = _grid_peak(lambda w: np.abs(_fr(S, 1j * w)[:, 0, 0]), np.geomspace(1e-2, 1e6, 6000))
    assert r.norm == pytest.approx(g, rel=1e-8) and r.norm >= g * (1 - 1e-12)
    assert r.frequency == pytest.approx(wg, rel=1e-3)
    assert r.bound == "exact"


def test_sampled_sensitivity_peak_against_the_unit_circle(sampled_design):
    S = _sens(sampled_design, 3000 * RPM)
    r = ex.peak_sensitivity(S.A, S.B, S.C, S.D, S.dt)
    f = lambda w: np.abs(_fr(S, np.exp(1j * w * S.dt))[:, 0, 0])  # noqa: E731
    g, wg = _grid_peak(f, np.geomspace(1e-2, np.pi / S.dt, 6000))
    assert r.norm == pytest.approx(g, rel=1e-8)
    assert r.frequency == pytest.approx(wg, rel=1e-3)


def test_high_bandwidth_design_peak_beyond_the_gate_grid(seed_design):
    """Issue 17's high-bandwidth design: |S| = 4.58 at 8.9 kHz, above the gates' 5 kHz grid."""
    d = seed_design.updated(
        {
            "sensors.ks": 8e6,
            "controller.kD": 0.001,
            "controller.N": 1e6,
            "amplifier.time_constant": 1e-6,
            "controller.delay": 2e-5,
        }
    )
    S = _sens(d, 0.0)
    r = ex.peak_sensitivity(S.A, S.B, S.C, S.D)
    g, _ = _grid_peak(lambda w: np.abs(_fr(S, 1j * w)[:, 0, 0]), np.geomspace(1e3, 1e6, 3000))
    assert r.norm == pytest.approx(g, rel=1e-8)
    assert r.norm == pytest.approx(4.58, abs=0.01) and 8.5e3 < r.frequency / (2 * np.pi) < 9.3e3


def test_hinf_rejects_unstable_and_bad_shapes():
    with pytest.raises(InputError, match="stable"):
        ex.hinf_norm([[0.1]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(InputError, match="stable"):
        ex.hinf_norm([[1.1]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)
    with pytest.raises(InputError) as err:
        ex.hinf_norm(-np.eye(2), np.ones((3, 1)), np.ones((1, 2)), [[0.0]])
    assert err.value.field == "B"
    with pytest.raises(InputError) as err:
        ex.peak_sensitivity(-np.eye(2), np.ones((2, 2)), np.ones((1, 2)), np.zeros((1, 2)))
    assert err.value.field == "B"


@pytest.mark.parametrize("skew", [0.0, 1.0, -0.5])
def test_disk_margin_against_python_control(seed_design, skew):
    S = _sens(seed_design, 4000 * RPM)
    m = ex.disk_margin(S.A, S.B, S.C, S.D, skew=skew)
    L = ct.ss(*ex.loop_from_sensitivity(S.A, S.B, S.C, S.D))
    dm_grid = ct.disk_margins(L, np.geomspace(1e-1, 1e5, 500), skew=skew)[0]
    # the exact margin is never above a grid's (a grid can only miss the worst point) ...
    assert m.alpha <= dm_grid * (1 + 1e-12)
    # ... and a dense grid around the exact frequency agrees (spacing 4e-6 relative where the
    # curve is flat: error ~1e-11)
    wl = m.frequency * np.linspace(1 - 1e-3, 1 + 1e-3, 501)
    assert m.alpha == pytest.approx(ct.disk_margins(L, wl, skew=skew)[0], rel=1e-9)
    assert m.alpha_lower <= m.alpha
    if skew == 1.0:
        assert m.alpha == pytest.approx(1 / ex.peak_sensitivity(S.A, S.B, S.C, S.D).norm)


# ------------------------------------------------------------------------------------------
# 3. gain margins, 4. phase and delay margins
# ------------------------------------------------------------------------------------------


def _textbook_loop():
    """L = 50/((s - 1)(s + 4)(s + 6)). Routh on s^3 + 9 s^2 + 14 s + 50k - 24: stable for
    24/50 < k < 150/50, with a pole at 0 at the lower end and +-j sqrt(14) at the upper."""
    return ct.ss(ct.tf([50.0], np.polymul(np.polymul([1, -1], [1, 4]), [1, 6])))


def test_textbook_open_loop_unstable_margins():
    L = _textbook_loop()
    g = ex.gain_margins(L.A, L.B, L.C, L.D)
    assert g.stable
    assert g.k_down == pytest.approx(0.48, rel=1e-10) and g.w_down == pytest.approx(0, abs=1e-7)
    assert g.k_up == pytest.approx(3.0, rel=1e-10)
    assert g.w_up == pytest.approx(np.sqrt(14.0), rel=1e-10)
    assert g.gain_margin_down_db == pytest.approx(-20 * np.log10(0.48), rel=1e-10)
    assert g.gain_margin_up_db == pytest.approx(20 * np.log10(3.0), rel=1e-10)
    assert g.interval_unstable.tolist() == [1, 0, 2]
    # gain crossover: (w^2 + 1)(w^2 + 16)(w^2 + 36) = 2500, a cubic in w^2
    x = np.roots(np.polymul(np.polymul([1, 1], [1, 16]), [1, 36]) - np.r_[0, 0, 0, 2500])
    wc = np.sqrt(x[(abs(x.imag) < 1e-12) & (x.real > 0)].real)
    p = ex.phase_margins(L.A, L.B, L.C, L.D)
    np.testing.assert_allclose(p.crossover_frequencies, wc, rtol=1e-10)
    ph = -np.pi + np.arctan(wc) - np.arctan(wc / 4) - np.arctan(wc / 6)  # angle L(jw)
    np.testing.assert_allclose(p.phase_margins_deg, np.degrees(ph + np.pi), rtol=1e-10)
    assert p.delay_margin_s == pytest.approx((ph[0] + np.pi) / wc[0], rel=1e-10)
    # python-control on the same loop
    gm, pm, *_ = ct.stability_margins(L, returnall=True)
    gm = gm[gm < 1e6]  # python-control also lists a spurious crossover at w -> inf (k ~ 1e29)
    np.testing.assert_allclose(np.sort(gm), [0.48, 3.0], rtol=1e-6)
    np.testing.assert_allclose(pm, p.phase_margins_deg, rtol=1e-6)


@pytest.mark.parametrize("speed_rpm", [0.0, 4000.0])
def test_seed_gain_and_phase_margins_match_python_control(seed_design, speed_rpm):
    S = _sens(seed_design, speed_rpm * RPM)
    La = ex.loop_from_sensitivity(S.A, S.B, S.C, S.D)
    g = ex.gain_margins(*La)
    p = ex.phase_margins(*La)
    with np.errstate(all="ignore"):  # its transfer-function route overflows in polyval
        gm, pm, _, _, wgc, _ = ct.stability_margins(ct.ss(*La), returnall=True)
    # python-control finds every phase crossover on its own grid + refinement: ours are
    # the nearest ones on each side of 1 (1e-6: its polynomial root finding)
    assert g.k_down == pytest.approx(np.max(gm[gm < 1]), rel=1e-6)
    assert g.k_up == pytest.approx(np.min(gm[gm > 1]), rel=1e-6)
    np.testing.assert_allclose(np.sort(p.crossover_frequencies), np.sort(wgc), rtol=1e-6)
    np.testing.assert_allclose(
        p.phase_margins_deg[np.argsort(p.crossover_frequencies)], pm[np.argsort(wgc)], rtol=1e-6
    )


def test_low_gain_pid_lower_margin_binds(low_gain_design):
    """kP 0.6, kI 0.002 (issue 17): lower margin ~3.8 dB with its phase crossover below
    1 rad/s; the loop is unstable when the gain drops by 4 dB."""
    S = _sens(low_gain_design, 4000 * RPM)
    A_L, B_L, C_L, D_L = ex.loop_from_sensitivity(S.A, S.B, S.C, S.D)
    g = ex.gain_margins(A_L, B_L, C_L, D_L)
    assert g.stable and g.gain_margin_down_db == pytest.approx(3.80, abs=0.01)
    assert g.w_down < 1.0 and g.gain_margin_up_db > 30
    growth = lambda k: np.max(np.linalg.eigvals(A_L - k * B_L @ C_L).real)  # noqa: E731
    assert growth(g.k_down * (1 - 1e-4)) > 0 > growth(g.k_down * (1 + 1e-4))
    assert growth(g.k_up * (1 - 1e-4)) < 0 < growth(g.k_up * (1 + 1e-4))
    assert growth(10 ** (-4 / 20)) > 0


def _phase_crossovers_on_circle(Lf, dt, n=8000):
    """Gains -1/L at every theta in (0, pi) where Im L changes sign with Re L < 0 (grid +
    Brent), and L at Nyquist when real negative."""
    w = np.geomspace(1e-3, np.pi / dt * (1 - 1e-9), n)
    im = Lf(w).imag
    out = []
    for i in np.flatnonzero(np.signbit(im[:-1]) != np.signbit(im[1:])):
        x = brentq(lambda v: Lf(np.array([v]))[0].imag, w[i], w[i + 1], xtol=1e-12)
        Lx = Lf(np.array([x]))[0]
        if Lx.real < 0:
            out.append((-1 / Lx.real, x))
    return out


def test_sampled_gain_and_phase_margins_against_the_unit_circle(sampled_design):
    S = _sens(sampled_design, 3000 * RPM)
    La = ex.loop_from_sensitivity(S.A, S.B, S.C, S.D)
    g = ex.gain_margins(*La, dt=S.dt)
    Lss = ct.ss(*La, S.dt)
    Lf = lambda w: _fr(Lss, np.exp(1j * w * S.dt))[:, 0, 0]  # noqa: E731
    pc = _phase_crossovers_on_circle(Lf, S.dt)
    ks = np.array([k for k, _ in pc])
    assert g.stable
    assert g.k_down == pytest.approx(ks[ks < 1].max(), rel=1e-7)  # Brent to 1e-12 rad/s
    assert g.k_up == pytest.approx(ks[ks > 1].min(), rel=1e-7)
    # the spectral radius of the discrete closed loop changes side exactly there
    A_L, B_L, C_L = La[:3]
    rho = lambda k: np.max(np.abs(np.linalg.eigvals(A_L - k * B_L @ C_L)))  # noqa: E731
    assert rho(g.k_down * (1 - 1e-4)) > 1 > rho(g.k_down * (1 + 1e-4))
    assert rho(g.k_up * (1 - 1e-4)) < 1 < rho(g.k_up * (1 + 1e-4))
    # phase margins: |L| = 1 on the circle by grid + Brent
    p = ex.phase_margins(*La, dt=S.dt)
    w = np.geomspace(1e-3, np.pi / S.dt * (1 - 1e-9), 8000)
    lm = np.log(np.abs(Lf(w)))
    wc = [
        brentq(lambda v: np.log(abs(Lf(np.array([v]))[0])), w[i], w[i + 1], xtol=1e-12)
        for i in np.flatnonzero(np.signbit(lm[:-1]) != np.signbit(lm[1:]))
    ]
    np.testing.assert_allclose(p.crossover_frequencies, wc, rtol=1e-8)
    ang = np.angle(Lf(np.asarray(wc)))
    np.testing.assert_allclose(p.delay_margins_s, ((ang + np.pi) % (2 * np.pi)) / wc, rtol=1e-6)


def test_gain_margins_with_feedthrough_and_when_unstable():
    # L = (2 s + 6)/(s + 1) = 2 + 4/(s + 1): 1 + k L = 0 <=> (1 + 2k) s + (1 + 6k) = 0,
    # stable for all k > 0 -> no margins
    g = ex.gain_margins([[-1.0]], [[1.0]], [[4.0]], [[2.0]])
    assert g.stable and g.k_down == 0.0 and g.k_up == np.inf
    # L = (-s/2 + 1)/(s + 1) = -1/2 + 1.5/(s + 1): (1 - k/2) s + (1 + k) -> the pole goes
    # through infinity at k = 2 (ill-posed loop) and is unstable beyond
    g = ex.gain_margins([[-1.0]], [[1.0]], [[1.5]], [[-0.5]])
    assert g.stable and g.k_up == pytest.approx(2.0, rel=1e-12) and g.k_down == 0.0
    assert g.interval_unstable.tolist() == [0, 1] and g.w_up == np.inf
    # nominally unstable: k = 1 lies in an unstable interval
    L = _textbook_loop()
    g = ex.gain_margins(L.A, L.B, 0.2 * L.C, L.D)  # k = 1 here is k = 0.2 < 0.48 above
    assert not g.stable and g.k_down == g.k_up == 1.0 and g.gain_margin_down_db == 0.0


# ------------------------------------------------------------------------------------------
# 5. multiloop disk margin
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def seed_multiloop(seed_design):
    cl = amb.closed_loop(seed_design, 4000 * RPM)
    S = cl[[f"sensor_{c}" for c in CH], [f"d_sensor_{c}" for c in CH]]
    return S, ex.multiloop_disk_margin(S.A, S.B, S.C, S.D)


def test_seed_multiloop_bounds_and_counterexample(seed_multiloop):
    S, r = seed_multiloop
    assert r.alpha_lower <= r.alpha_upper
    assert r.alpha_upper == pytest.approx(r.alpha_lower, rel=1e-5)  # mu bound is tight here
    assert r.alpha_unscaled <= r.alpha_lower * (1 + 1e-12)
    # the counterexample, checked with the loop itself: det(I + L diag(f)) = 0 at jw
    Sw = S(1j * r.frequency_upper)
    Lw = np.linalg.inv(Sw) - np.eye(4)
    det = np.linalg.det(np.eye(4) + Lw @ np.diag(r.loop_multipliers))
    assert abs(det) <= 1e-8 * np.linalg.norm(Lw, 2) ** 4  # zero to rounding of a 4x4 det
    np.testing.assert_allclose(np.abs(r.perturbation), r.alpha_upper, rtol=1e-12)
    # the proved bound holds pointwise on a dense grid: sigma_max(D M D^-1) <= 1/alpha_lower
    w = np.geomspace(1e-2, 1e5, 3000)
    M = _fr(S, 1j * w) - 0.5 * np.eye(4)
    d = r.scaling
    sv = np.linalg.svd(M * d[None, :, None] / d[None, None, :], compute_uv=False)[:, 0]
    assert np.max(sv) <= 1 / r.alpha_lower * (1 + 1e-9)
    assert r.alpha_lower == pytest.approx(0.1014, abs=5e-4)  # issue 17: ~0.10 at 4000 rpm


def test_multiloop_scaling_matters_and_bounds_hold():
    """A coupled 3x3 loop where the unscaled bound is loose: the scaled bound improves on it,
    the counterexample bound stays above it, and random perturbations never beat the
    counterexample."""
    rng = np.random.default_rng(6)
    n = 9
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    B = rng.standard_normal((n, 3)) * np.array([1.0, 10.0, 0.1])
    C = rng.standard_normal((3, n)) * np.array([[1.0], [0.1], [10.0]])
    r = ex.multiloop_disk_margin(A, B, C, np.eye(3))
    assert r.alpha_unscaled < 0.9 * r.alpha_lower <= r.alpha_lower <= r.alpha_upper
    S = ct.ss(A, B, C, np.eye(3))
    Mw = S(1j * r.frequency_upper) - 0.5 * np.eye(3)
    assert abs(np.linalg.det(np.eye(3) - np.diag(r.perturbation) @ Mw)) < 1e-9
    # brute-force mu lower bound on a grid with random phases never exceeds 1/alpha_lower
    w = np.geomspace(1e-2, 1e2, 300)
    Mg = _fr(S, 1j * w) - 0.5 * np.eye(3)
    q = np.exp(1j * rng.uniform(-np.pi, np.pi, (100, 3)))
    rho = np.abs(np.linalg.eigvals(q[None, :, :, None] * Mg[:, None])).max()
    assert rho <= 1 / r.alpha_lower * (1 + 1e-9)
    assert rho <= 1 / r.alpha_upper * (1 + 1e-9)


def test_multiloop_rejects_non_square():
    with pytest.raises(InputError) as err:
        ex.multiloop_disk_margin(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), [[1.0]])
    assert err.value.field == "D"


def test_sampled_multiloop_bounds_and_counterexample(sampled_design):
    cl = amb.closed_loop(sampled_design, 3000 * RPM)
    S = cl[[f"sensor_{c}" for c in CH], [f"d_sensor_{c}" for c in CH]]
    r = ex.multiloop_disk_margin(S.A, S.B, S.C, S.D, S.dt)
    assert 0 < r.alpha_lower <= r.alpha_upper <= r.alpha_lower * (1 + 1e-4)
    # the counterexample on the unit circle, with the discrete loop itself
    Sz = _fr(S, [np.exp(1j * r.frequency_upper * S.dt)])[0]
    Lz = np.linalg.inv(Sz) - np.eye(4)
    det = np.linalg.det(np.eye(4) + Lz @ np.diag(r.loop_multipliers))
    assert abs(det) <= 1e-8 * np.linalg.norm(Lz, 2) ** 4
    # the proved bound holds on a dense grid of the unit circle
    w = np.linspace(1e-3, np.pi / S.dt, 4000)
    M = _fr(S, np.exp(1j * w * S.dt)) - 0.5 * np.eye(4)
    d = r.scaling
    sv = np.linalg.svd(M * d[None, :, None] / d[None, None, :], compute_uv=False)[:, 0]
    assert np.max(sv) <= 1 / r.alpha_lower * (1 + 1e-9)


def test_coupled_base_loop_margins_set_rigid_modes_aside(seed_design):
    """The free base's attitude is invisible to a bearing loop: set aside, and the growing
    nutation pair makes the loop unstable at every gain near 1 (not a solver failure)."""
    d = seed_design.updated({"base.model": "coupled"})
    S = _sens(d, 4000 * RPM)
    g = ex.gain_margins(*ex.loop_from_sensitivity(S.A, S.B, S.C, S.D))
    assert g.n_deflated == 2 and not g.stable and g.gain_margin_down_db == 0.0
    with pytest.raises(InputError, match="stable"):
        ex.peak_sensitivity(S.A, S.B, S.C, S.D)


def test_results_plot(seed_family):
    import matplotlib.pyplot as plt

    c = ex.speed_certificate(seed_family.A0, seed_family.A1, 0.0, 60000 * RPM)
    ax = c.plot()
    assert ax.get_xlabel() == "speed (rpm)"
    r = ex.sampled_speed_search(lambda w: np.diag([0.5, 0.9 + 1e-5 * w]), 0.0, 2e4, n_grid=11)
    assert r.plot(ax=plt.figure().gca()).get_ylabel() == "spectral radius"
    assert r.first_unstable_speed == pytest.approx(1e4, rel=1e-8)
    plt.close("all")
