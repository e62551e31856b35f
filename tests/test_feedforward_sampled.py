"""Feedforward in a sampled loop and on the coupled base, and the engine pieces they use.

Independent references: the sampled responses of the fast path (structured scaling of the held
part, batched discretization and closure, reduced loop, closed form per segment, channels
delayed by whole samples) against ``amb.simulate`` of the true design with the discrete
compensator in series (the family's loop, every sample, python-control series); the
compensator against the continuous one (its frequency response, delayed by its latency); the
gyro's exact fractional delay against the delayed ramp's period means; the coupled base's
derived torque channel against a strongly coupled base (small JD).
"""

import dataclasses

import numpy as np
import pytest

import amb_design as amb
from amb_design.feedforward import (
    TimeGrid,
    certify,
    coupled_response,
    feedforward_compensator,
    mismatch_set,
    robust_lambda,
    scenario_responses,
    sensor_model,
    tradeoff_curve,
)
from amb_design.feedforward.compensator import latency_samples, sampled_gyro
from amb_design.model import closed_loop_family, discretize, propagate_segments

TS = 1e-4  # s: the sampled seed, 10 kHz, one sample of computation delay


@pytest.fixture(scope="module")
def seed():
    return amb.load_design()


@pytest.fixture(scope="module")
def sampled(seed):
    return seed.updated({"controller.Ts": TS, "controller.delay_samples": 1})


def _short(axis="x"):
    """Maneuver A after 0.5 s of rest (the same shape, 3.5 s earlier: faster to run)."""
    return amb.maneuver_A(axis, start=0.5, reverse=6.5)


def _brisk(axis="x"):
    """A brisk rest-to-rest maneuver (1 rad/s^2 to 0.1 rad/s, 0.8 s): every sample of it is
    simulated directly at 10 kHz (a shift register makes the direct run a plain loop)."""
    return amb.rate_profile(1.0, 0.1, start=0.05, reverse=0.3, axis=axis)


BRISK_GRID = TimeGrid(tail=0.3)  # s of rest after the maneuver


# --------------------------------------------------------------------------------------------
# engine pieces
# --------------------------------------------------------------------------------------------
def _near_defective(n, rng, continuous):
    """A stable (n, n) matrix with a near-defective pair: eigenvalues d +- sqrt(1e-14), their
    eigenvectors 1e-7 apart, kappa_1 far beyond the engine's 1e5."""
    A = 0.1 * rng.standard_normal((n, n))
    d = -2.0 if continuous else 0.9
    A[:, :2] = 0.0
    A[:2, :2] = [[d, 1.0], [1e-14, d]]
    if continuous:
        A[2:, 2:] -= 3 * np.eye(n - 2)
    else:
        A[2:, 2:] *= 0.5
    return A


_SEGS = [(0.5, 0.0, 2.0), (0.3, 1.0, -1.0), (0.02, 0.7, 0.0), (1.0, 0.7, 0.5)]
_PIECES = [
    [(0.0, 0.01, 10), (0.1, 0.05, 8)],
    [(0.0, 0.02, 15)],
    [(0.0, 0.01, 2)],
    [(0.0, 0.1, 10)],
]


def _grid_times():
    t, ts = 0.0, []
    for (L, _, _), pcs in zip(_SEGS, _PIECES, strict=True):
        ts += [t + a + h * j for a, h, c in pcs for j in range(c)]
        t += L
    return np.array([*ts, t])


def _recurrence(A, B, C, dt):
    """Outputs at the grid of ``_SEGS``/``_PIECES`` by the plain recurrence
    ``x[k+1] = A x[k] + B [r[k], a[k]]`` (a second method: no modes, no powers)."""
    S, n = A.shape[0], A.shape[1]
    u = np.vstack(
        [
            np.column_stack([r + a * dt * np.arange(round(L / dt)), np.full(round(L / dt), a)])
            for L, r, a in _SEGS
        ]
    )
    x, X = np.zeros((S, n)), [np.zeros((S, n))]
    for k in range(u.shape[0]):
        x = np.einsum("sij,sj->si", A, x) + np.einsum("sij,j->si", B, u[k])
        X.append(x)
    idx = np.round(_grid_times() / dt).astype(int)
    return np.einsum("pn,ksn->spk", C, np.array(X)[idx])


def test_discrete_segments_against_the_recurrence():
    rng = np.random.default_rng(0)
    n, S, dt = 4, 2, 0.01
    Ac = rng.standard_normal((S, n, n)) - 3 * np.eye(n)
    Bc = rng.standard_normal((S, n, 2))
    C = rng.standard_normal((3, n))
    Phi, G, _ = discretize(Ac, Bc, dt, "zoh")
    Y, _ = propagate_segments(Phi, G, C, _SEGS, _PIECES, dt=dt)
    Yd = _recurrence(Phi, G, C, dt)
    assert np.abs(Y - Yd).max() / np.abs(Yd).max() < 1e-12  # rounding over 183 steps


def test_near_defective_discrete_systems_against_the_recurrence():
    """A batch with one near-defective system: it takes the transition-matrix route, the others
    the closed form; all against the plain recurrence."""
    from amb_design.model.engine import eigen

    rng = np.random.default_rng(1)
    n, dt = 4, 0.01
    A = np.stack([0.2 * rng.standard_normal((n, n)), _near_defective(n, rng, False)])
    assert list(eigen(A).ok) == [True, False]
    B = rng.standard_normal((2, n, 2))
    C = rng.standard_normal((3, n))
    Y, _ = propagate_segments(A, B, C, _SEGS, _PIECES, dt=dt)
    Yd = _recurrence(A, B, C, dt)
    assert np.abs(Y - Yd).max() / np.abs(Yd).max() < 1e-12  # rounding over 183 steps


def test_near_defective_continuous_system_against_lsim():
    """Continuous, near-defective: against scipy.signal.lsim, exact for an input linear between
    its samples (the rate; the acceleration column is zero here, its jumps are not linear)."""
    import scipy.signal as sig

    rng = np.random.default_rng(2)
    n = 4
    A = _near_defective(n, rng, True)
    B = np.zeros((n, 2))
    B[:, 0] = rng.standard_normal(n)
    C = rng.standard_normal((3, n))
    Y, _ = propagate_segments(A[None], B[None], C, _SEGS, _PIECES)
    t = _grid_times()
    knots = np.cumsum([0.0, *(L for L, _, _ in _SEGS)])
    fine = 0.01 * np.arange(round(knots[-1] / 0.01) + 1)  # the grid's times and every knot
    seg = np.clip(np.searchsorted(knots, fine, side="right") - 1, 0, len(_SEGS) - 1)
    r_fine = np.array(
        [_SEGS[k][1] + _SEGS[k][2] * (x - knots[k]) for k, x in zip(seg, fine, strict=True)]
    )
    _, yl, _ = sig.lsim((A, B[:, :1], C, np.zeros((3, 1))), r_fine, fine, interp=True)
    Yl = yl[np.round(t / 0.01).astype(int)].T
    assert np.abs(Y[0] - Yl).max() / np.abs(Yl).max() < 1e-9  # lsim's expm per step, 182 steps


def test_transition_route_agrees_with_the_closed_form():
    """Two methods on well-conditioned systems, both inputs: modes (closed form) and transition
    matrices of the augmented state (what near-defective systems take)."""
    from amb_design.model.propagate import _propagate_transition

    rng = np.random.default_rng(3)
    n, S = 5, 3
    A = rng.standard_normal((S, n, n)) - 3 * np.eye(n)
    B = rng.standard_normal((S, n, 2))
    C = np.broadcast_to(rng.standard_normal((2, n)), (S, 2, n))
    Y, _ = propagate_segments(A, B, C, _SEGS, _PIECES)
    Yt = _propagate_transition(A, B, C, _SEGS, _PIECES, 0.0)
    assert np.abs(Y - Yt).max() / np.abs(Y).max() < 1e-11  # rounding of two exact forms


def test_batched_and_modal_discretization_agree_with_one_at_a_time():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((5, 6, 6)) - 2 * np.eye(6)
    B = rng.standard_normal((5, 6, 3))
    P, G, _ = discretize(A, B, 0.05, "zoh")
    Pm, Gm, _ = discretize(A, B, 0.05, "zoh", algorithm="modal")
    for s in range(5):
        p1, g1, _ = discretize(A[s], B[s], 0.05, "zoh")
        assert np.allclose(P[s], p1, rtol=0, atol=1e-14) and np.allclose(G[s], g1, atol=1e-14)
    # modal: eigenvector conditioning times rounding
    assert np.abs(Pm - P).max() < 1e-12 and np.abs(Gm - G).max() < 1e-12


def test_sampled_loop_batched_closure_is_the_family(sampled):
    fam = closed_loop_family(sampled)
    loop = fam.sampled_loop
    speeds = np.array([0.0, 200.0, 419.0])
    A, B = zip(*(loop.held(w) for w in speeds), strict=True)
    Phi, Gam, _ = discretize(np.array(A), np.array(B), TS, "zoh")
    Acl, Bcl = loop.close(Phi, Gam)
    for k, w in enumerate(speeds):
        A1, B1, *_ = fam.at(w)
        assert np.abs(Acl[k] - A1).max() <= 1e-12 * np.abs(A1).max()
        assert np.abs(Bcl[k] - B1).max() <= 1e-12 * np.abs(B1).max()


# --------------------------------------------------------------------------------------------
# the sampled compensator
# --------------------------------------------------------------------------------------------
def test_sampled_compensator_is_the_continuous_one_delayed(seed, sampled):
    """At frequencies well below Nyquist the discrete compensator (from the held rate) is the
    continuous one times z^-latency (Tustin's warping is (w Ts)^2/12)."""
    Kc = feedforward_compensator(seed, lam=1.0)
    Kd = feedforward_compensator(sampled, lam=1.0)
    lat = latency_samples(sampled)
    assert lat == 2 and Kd.dt == TS
    w = 2 * np.pi * np.array([0.5, 5.0, 20.0])
    hc = np.array([Kc(1j * x)[0, 0] for x in w])
    hd = np.array([Kd(np.exp(1j * x * TS))[0, 0] for x in w]) * np.exp(1j * w * TS * lat)
    # the 2 kHz amplifier inverse and 50 Hz derivative, Tustin at 10 kHz: <= 1e-3 at 20 Hz
    assert np.abs(hd / hc - 1).max() < 2e-3


@pytest.mark.parametrize("delay", [0.0, 0.37e-4, 1.0e-4, 2.63e-4])
def test_gyro_fractional_delay_is_exact_on_a_piecewise_linear_rate(delay):
    """The sampled gyro's output is the period mean of the rate delayed by ``delay``."""
    sens = sensor_model(amb.load_design())
    A, B, C, D, shift = sampled_gyro(sens, TS, delay)
    k = np.arange(60)
    t0 = k * TS

    def rate(t):  # piecewise linear, kinks on the grid: ramp up, then down
        return np.where(t < 30 * TS, 5.0 * t, 5.0 * 60 * TS - 5.0 * t)

    def mean(t):  # exact period mean of a piecewise-linear rate (kinks on the grid)
        return 0.5 * (rate(t) + rate(t + TS))

    acc = np.where(k < 30, 5.0, -5.0)
    u = np.column_stack([mean(t0), acc])
    x = np.zeros(A.shape[0])
    y = []
    for j in range(k.size):
        y.append((C @ x + D @ u[j])[0])
        x = A @ x + B @ u[j]
    y = np.concatenate([np.zeros(shift), np.array(y)])[: k.size]
    want = np.where(t0 - delay >= 0, 0.5 * (rate(t0 - delay) + rate(t0 - delay + TS)), 0.0)
    want[(t0 - delay < 0) & (t0 - delay + TS > 0)] = np.nan  # the start: rate 0 before 0
    ok = ~np.isnan(want)
    # the mean over a period straddling the kink is exact only away from it
    ok &= np.abs(t0 - delay - 30 * TS) >= TS
    assert np.abs(y[ok] - want[ok]).max() < 1e-15


# --------------------------------------------------------------------------------------------
# the sampled seed: lambda, responses, robust design
# --------------------------------------------------------------------------------------------
def test_sampled_seed_lambda_halves_and_cancels(seed, sampled):
    """lambda = 0.5 halves the tilt, lambda = 1 leaves under 1 % of it, as in the continuous
    design (maneuver A about x, 3000 rpm); the ratios from the fast path and from the direct
    simulation agree."""
    out = {}
    for d in (seed, sampled):
        sc = mismatch_set(d, n=0, vertices=False, nominal=True)
        c = tradeoff_curve(d, amb.maneuver_A("x"), [0.0, 0.5, 1.0], scenarios=sc)
        out[d.controller.Ts] = c.nominal_peak_tilt_rad / c.nominal_peak_tilt_rad[0]
    for r in out.values():
        assert r[1] == pytest.approx(0.5, abs=1e-3)  # measured 0.50007 / 0.50009
        assert r[2] < 0.01  # measured 4.4e-4 continuous, 7.0e-4 sampled
    peaks = [
        amb.simulate(
            sampled, _short(), feedforward=feedforward_compensator(sampled, lam=lm)
        ).summary()["peak_tilt_deg"]
        for lm in (0.0, 0.5, 1.0)
    ]
    assert peaks[1] / peaks[0] == pytest.approx(0.5, abs=1e-3)
    assert peaks[2] / peaks[0] < 0.01


@pytest.fixture(scope="module")
def sampled_lag(sampled):
    """The sampled seed with a 200 Hz gyro, to exercise the gyro's lag too."""
    return sampled.updated({"feedforward.gyro_bandwidth_hz": 200.0})


@pytest.mark.parametrize("which", ["sampled", "sampled_lag"])
def test_sampled_fast_responses_against_direct_simulation(request, which):
    d = request.getfixturevalue(which)
    sc = mismatch_set(d, n=2, seed=3, vertices=False)
    prof = _brisk()
    rs = scenario_responses(d, prof, sc, currents=True, grid=BRISK_GRID)
    W = d.speed.nominal
    idx = np.round(rs.t / TS).astype(int)
    for s in range(len(sc)):
        scn = sc.scenario(s)
        td = d.with_params({k: scn[k] for k in ("Jp", "Ki", "amp_time_constant")})
        sens = dataclasses.replace(
            sensor_model(d), gyro_scale=scn["gyro_scale"], gyro_delay=scn["gyro_delay"]
        )
        for g in [(0.0, 0.0), (0.7, 1.3)]:
            K = feedforward_compensator(d, W, gains={"rate": g[0], "accel": g[1]}, sensors=sens)
            m = amb.simulate(td, prof, W * scn["speed"], feedforward=K, t_end=rs.t[-1] + 1e-9)
            y = np.vstack([m.beta, m.alpha, m.current[:, 0]])[:, idx]
            ye = rs.response(g)[s][[0, 1, 2]]
            err = np.abs(ye - y).max(axis=1) / np.abs(rs.Y[s, 0, :3]).max(axis=1)
            # tilts: rounding of 1.6e5 steps; current: the direct run's translation part,
            # rounding leakage ~1e-7 that the reduced loop (tilt only) does not carry
            assert err[:2].max() < 1e-8 and err[2] < 1e-6, (scn, g, err)


def test_sampled_robust_lambda_and_certificate(seed, sampled):
    prof = amb.maneuver_A("x")
    sc = mismatch_set(sampled, n=12, seed=5)
    r = robust_lambda(sampled, prof, scenarios=sc)
    rc = robust_lambda(seed, prof, scenarios=sc)
    assert r.status == "optimal"
    # 10 kHz with two samples of latency is close to continuous: the same lambda to 1e-3
    assert r.lam == pytest.approx(rc.lam, rel=1e-3)
    sup = sc.union(mismatch_set(sampled, n=20, seed=7, vertices=False))
    c = certify(r, sampled, prof, scenarios=sup)
    assert c.worst_peak_tilt_rad >= r.worst * (1 - 1e-9) and c.n == len(sup)


# --------------------------------------------------------------------------------------------
# the coupled base
# --------------------------------------------------------------------------------------------
def test_coupled_base_torque_channel_is_the_derived_one(seed):
    """With JD = 0.5 kg m^2 (Jd/JD = 4.7 %) the bearing torque a centred rotor needs,
    -Jp W JD/(JD + Jd) thetadot + Jd T/(JD + Jd), differs from the prescribed base's
    -Jp W thetadot + Jd thetaddot by that much: the derived channel cancels the tilt 30 times
    better than the prescribed coefficient on the same signals (rate gain (JD + Jd)/JD), and
    what it leaves is the 2 kHz amplifier inverse's lag (ten times less at 20 kHz)."""
    JD, Jd = 0.5, seed.rotor.Jd
    d = seed.updated({"base.model": "coupled", "base.JD": JD})
    prof = _short()
    p = {lm: coupled_response(d, prof, lam=lm, t_end=8.5).peak_tilt for lm in (0.0, 0.5, 1.0)}
    naive = coupled_response(
        d, prof, gains={"rate": (JD + Jd) / JD, "accel": 1.0}, t_end=8.5
    ).peak_tilt
    fast = coupled_response(d, prof, lam=1.0, t_end=8.5, inversion_bandwidth=2 * np.pi * 2e4)
    assert p[1.0] / p[0.0] < 5e-3  # measured 2.9e-3
    assert naive > 10 * p[1.0]  # measured 8.9e-2
    assert fast.peak_tilt < 0.2 * p[1.0]  # measured 2.9e-4 of the uncompensated
    # lambda = 0.5: the small base feels the compensator's reaction (0.519 measured)
    assert p[0.5] / p[0.0] == pytest.approx(0.5, rel=0.05)


def test_coupled_base_nominal_lambda_halves_and_cancels(seed):
    d = seed.updated({"base.model": "coupled"})
    p = {lm: coupled_response(d, _short(), lam=lm, t_end=8.5).peak_tilt for lm in (0, 0.5, 1)}
    assert p[0.5] / p[0] == pytest.approx(0.5, abs=1e-3)  # measured 0.50037
    assert p[1] / p[0] < 1e-3  # measured 9.8e-5


def test_coupled_base_with_attitude_loop_and_sampled(seed):
    d = seed.updated(
        {"base.model": "coupled", "base.attitude_bandwidth_hz": 0.5, "controller.Ts": 5e-4}
    )
    prof = amb.maneuver_A("x", start=0.2, reverse=5.2)
    r0 = coupled_response(d, prof, lam=0.0, t_end=6.0)
    r1 = coupled_response(d, prof, lam=1.0, t_end=6.0)
    assert r1.t[1] == pytest.approx(5e-4) and np.abs(r0.base_rate).max() > 0.05
    assert r1.peak_tilt < 0.02 * r0.peak_tilt  # a 2 kHz loop, 3 samples of latency
