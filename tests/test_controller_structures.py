"""Controller structures of the design file (``[controller.cross]``, ``[controller.schedule]``,
``type = "ss"`` and ``"tf"``): each checked against something outside its code path: the plain
PID it must reduce to, the gyroscopic moment it must cancel (derived here from the rigid-rotor
equations, not from the controller's realization), an independent eigenvalue sweep, and the
PID's own transfer function written by hand."""

from __future__ import annotations

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import speed_stability
from amb_design.errors import DesignError

RPM = amb.RPM


def _eig(design, speed):
    return np.sort_complex(np.linalg.eigvals(amb.closed_loop(design, speed).A))


def _same_spectrum(a, b, rtol):
    """Every eigenvalue of ``a`` has one of ``b`` within ``rtol`` of the spectral radius."""
    scale = np.abs(b).max()
    assert a.shape == b.shape
    gap = np.abs(a[:, None] - b[None, :]).min(axis=1)
    assert gap.max() <= rtol * scale, gap.max() / scale


def _tilt(design, speed):
    """Tilt-band eigenvalues (upper half plane, 1 to 10 000 rad/s), sorted by frequency."""
    ev = np.linalg.eigvals(amb.closed_loop(design, speed).A)
    ev = ev[(np.abs(ev) > 1.0) & (np.abs(ev) < 1e4) & (ev.imag > 0)]
    return ev[np.argsort(ev.imag)]


# ---- (a) zero cross gains / a constant schedule are the plain PID --------------------------
@pytest.mark.parametrize("rpm", [0.0, 2500.0, 4000.0])
def test_zero_cross_and_flat_schedule_are_the_plain_pid(seed, rpm):
    # W * 0 adds exact zeros and a schedule whose breakpoints hold one value interpolates to
    # that value exactly (v + t (v - v)): the matrices agree to rounding, not merely close
    W = rpm * RPM
    A = amb.closed_loop(seed, W).A
    cross = seed.updated({"controller.cross.kP": 0.0, "controller.cross.kD": 0.0})
    flat = seed.updated(
        {
            "controller.schedule.speed_rpm": [500.0, 3000.0],
            "controller.schedule.kP": [15.0, 15.0],
            "controller.schedule.kD": [0.02, 0.02],
        }
    )
    for d in (cross, flat):
        fam = amb.closed_loop_family(d)
        for M in (amb.closed_loop(d, W).A, fam.at(W)[0]):
            assert M.shape == A.shape
            np.testing.assert_allclose(M, A, rtol=0, atol=1e-13 * np.abs(A).max())


# ---- (b) the cross-feedback cancels the gyroscopic coupling -------------------------------
def _kD_star(d):
    """Cross kD whose derivative moment equals the gyroscopic moment Jp W rate (static chain).

    Tilt beta read by the sensors: e_xu - e_xd = ks Kad (l_su + l_sd) beta, so e_tx =
    ks Kad lbar_s beta; a command c on xu (and -c on xd) is a current -Kw c (+Kw c), forces
    -Ki Kw c (+Ki Kw c) and the moment -Ki Kw (l_mu + l_md) c. With c_x = -W kD e_ty' and
    e_ty = -ks Kad lbar_s alpha, M_beta = -Ki Kw (l_mu + l_md) ks Kad lbar_s kD W alpha';
    cancelling Jd beta'' - Jp W alpha' = M_beta needs kD = Jp / (Ki Kw ks Kad lbar_s (l_mu +
    l_md)). The alpha equation gives the same kD.
    """
    r, b, s, a = d.rotor, d.bearings, d.sensors, d.amplifier
    lbar_s = 0.5 * (s.l_su + s.l_sd)
    return r.Jp / (b.Ki[0] * a.gain * s.ks * s.adc_gain * lbar_s * (b.l_mu + b.l_md))


def test_cross_feedback_cancels_the_gyroscopic_split(seed):
    # a near-ideal chain (amplifier lag 1 us, derivative filters at 1e6 rad/s): the residual
    # of the cancellation is the lag, Jp W (tau + 1/N) / Jd ~ 0.8 % at 20 000 rpm
    d = seed.updated({"amplifier.time_constant": 1e-6, "controller.N": 1e6})
    W = 20000 * RPM
    nut = d.rotor.Jp * W / d.rotor.Jd  # nutation frequency of the free gyro (rad/s)
    rest = _tilt(d, 0.0)
    k = _kD_star(d)
    with pytest.warns(amb.SpeedWarning):
        plain = _tilt(d, W)
        cross = _tilt(d.updated({"controller.cross.kD": k}), W)
        wrong = _tilt(d.updated({"controller.cross.kD": -k}), W)
    # without cross-feedback the tilt pair splits: nutation near Jp W/Jd, precession far below
    assert plain[-1].imag == pytest.approx(nut, rel=0.02)
    assert plain[0].imag < 0.1 * rest[0].imag
    # with it, the tilt modes are those at rest (3 %: the 0.8 % lag residual, with margin)
    _same_spectrum(cross, rest, 0.03)
    # the opposite sign doubles the coupling: nutation near 2 Jp W/Jd, precession halved
    assert wrong[-1].imag == pytest.approx(2 * nut, rel=0.02)
    assert wrong[0].imag == pytest.approx(0.5 * plain[0].imag, rel=0.02)


def test_cross_feedback_on_the_seed_chain_is_approximate(seed):
    # the seed's chain lags (tau_w 71 us, filter 100 us): Jp W (tau + 1/N)/Jd ~ 0.7 at
    # 20 000 rpm, so the cancellation moves the damping; the frequencies stay near rest (25 %)
    W = 20000 * RPM
    rest = _tilt(seed, 0.0)
    with pytest.warns(amb.SpeedWarning):
        cross = _tilt(seed.updated({"controller.cross.kD": _kD_star(seed)}), W)
    tilt_rest = np.abs(rest[0])  # the tilt pair (the slower of the two rigid pairs at rest)
    tilt = np.sort(np.abs(cross))[:2]
    assert np.all(np.abs(tilt / tilt_rest - 1) < 0.25), tilt / tilt_rest


# ---- (c) gain schedule ----------------------------------------------------------------------
SCHED = {
    "controller.schedule.speed_rpm": [0.0, 1000.0, 4000.0],
    "controller.schedule.kP": [15.0, 18.0, 12.0],
    "controller.schedule.kD": [0.02, 0.03, 0.015],
}


@pytest.mark.parametrize("cross", [{}, {"controller.cross.kD": 2e-4}], ids=["pid", "cross"])
@pytest.mark.parametrize("rpm", [1000.0, 2500.0, 4000.0, 5000.0])
def test_schedule_is_the_pid_of_the_interpolated_gains(seed, rpm, cross):
    d = seed.updated({**SCHED, **cross})
    W = rpm * RPM
    sp = SCHED["controller.schedule.speed_rpm"]
    kP = float(np.interp(rpm, sp, SCHED["controller.schedule.kP"]))  # constant outside
    kD = float(np.interp(rpm, sp, SCHED["controller.schedule.kD"]))
    plain = seed.updated({"controller.kP": kP, "controller.kD": kD, **cross})
    ref = _eig(plain, W)
    _same_spectrum(_eig(d, W), ref, 1e-10)  # rounding of the interpolation only
    fam = amb.closed_loop_family(d)
    _same_spectrum(np.linalg.eigvals(fam.at(W)[0]), ref, 1e-10)  # the banded family


def test_schedule_certificate_agrees_with_eigenvalues(seed):
    # kP falls from 15 to 0.5 between 1000 and 4000 rpm: the loop loses stability on the way
    d = seed.updated(
        {"controller.schedule.speed_rpm": [0.0, 1000.0, 4000.0],
         "controller.schedule.kP": [15.0, 15.0, 0.5]}
    )  # fmt: skip
    st = speed_stability(d)
    assert not st.stable and st.proved and st.bound == "exact"
    w = st.first_unstable_speed
    assert 1000 * RPM < w < 4000 * RPM
    # a dense sweep of closed_loop eigenvalues brackets it ...
    grid = np.linspace(0.0, d.speed.max, 201)
    g = np.array([_eig(d, x).real.max() for x in grid])
    j = int(np.flatnonzero(g > 0)[0])
    assert grid[j - 1] < w <= grid[j]
    # ... and just around it (crossings accurate to ~1e-9 relative; 1e-6 is far from both)
    assert _eig(d, w * (1 - 1e-6)).real.max() < 0 < _eig(d, w * (1 + 1e-6)).real.max()
    # the same point of the (speed, kP) boundary: the plain PID with kP(w) crosses at w too
    kP = float(np.interp(w / RPM, [0.0, 1000.0, 4000.0], [15.0, 15.0, 0.5]))
    st2 = speed_stability(seed.updated({"controller.kP": kP}))
    assert st2.first_unstable_speed == pytest.approx(w, rel=1e-6)


def test_sampled_cross_feedback_follows_the_continuous_loop(seed):
    # a fast sampled loop (10 us: the hold's half-sample delay is 5 us against the chain's
    # 170 us of lag) has the continuous loop's tilt modes; the cross term, rebuilt at each speed
    # of the sampled family, moves them far from the plain PID's (nutation 4100 rad/s)
    W = 20000 * RPM
    cont = seed.updated({"controller.cross.kD": _kD_star(seed)})
    samp = cont.updated({"controller.Ts": 1e-5})
    with pytest.warns(amb.SpeedWarning):
        ref = _tilt(cont, W)
        fam = amb.closed_loop_family(samp)
    s = fam.to_s(np.linalg.eigvals(fam.at(W)[0]))
    s = s[(np.abs(s) > 1.0) & (np.abs(s) < 1e4) & (s.imag > 0)]
    # the modes slower than 300 rad/s: moduli to 2 % (the 5 us hold delay's phase is 0.2 %);
    # real parts to 6 1/s: the chain's 170 us of lag moves them by ~140 1/s at this speed (the
    # cancellation's residual), so the hold's 5 us more moves them by ~4 1/s
    s, ref = np.sort_complex(s[np.abs(s) < 300]), np.sort_complex(ref[np.abs(ref) < 300])
    assert s.size == ref.size == 2
    np.testing.assert_allclose(np.abs(s), np.abs(ref), rtol=0.02)
    np.testing.assert_allclose(s.real, ref.real, atol=6.0)


def test_series_notch_with_a_speed_dependent_controller_stays_affine(seed):
    # the notch's rotation moves to its input side for a speed-dependent controller (else the
    # series notch's speed-linear output would meet the controller's speed-linear gains): the
    # same filter, so a zero cross gain (which switches the realization) changes nothing ...
    d0 = seed.updated({"notch.enable": True})
    dz = d0.updated({"controller.cross.kD": 0.0})
    dc = d0.updated({"controller.cross.kD": 2e-4})
    for rpm in (700.0, 3900.0):
        W = rpm * RPM
        _same_spectrum(_eig(dz, W), _eig(d0, W), 1e-12)
        g0 = amb.closed_loop(d0, W)["sensor_xu", "d_sensor_xu"](300j)
        gz = amb.closed_loop(dz, W)["sensor_xu", "d_sensor_xu"](300j)
        assert abs(gz - g0) <= 1e-10 * abs(g0)
        # ... and the banded family of the cross design is its loop at every speed
        A = amb.closed_loop(dc, W).A
        fam = amb.closed_loop_family(dc)
        np.testing.assert_allclose(fam.at(W)[0], A, rtol=0, atol=1e-11 * np.abs(A).max())


# ---- (d) ss and tf with the PID's own realization --------------------------------------------
def _pid_tf(g):
    """kP + kI/s + kD N s/(s + N) over the common denominator s (s + N)."""
    kP, kI, kD, N = g.kP, g.kI, g.kD, g.N
    return [kP + kD * N, kP * N + kI, kI * N], [1.0, N, 0.0]


def _pid_ss(g):
    """States: the integral of e and the filter N/(s + N) e (counts)."""
    kP, kI, kD, N = g.kP, g.kI, g.kD, g.N
    return [[0.0, 0.0], [0.0, -N]], [[1.0], [N]], [[kI, -kD * N]], [[kP + kD * N]]


def _user(seed, kind, changes=()):
    raw = seed.updated(dict(changes)).to_dict()
    c = raw["controller"]
    g = seed.controller.channels[0]
    for k in ("kP", "kI", "kD", "N"):
        c.pop(k)
    c["type"] = kind
    if kind == "tf":
        c["num"], c["den"] = _pid_tf(g)
    elif kind == "ss":
        c["A"], c["B"], c["C"], c["D"] = _pid_ss(g)
    else:  # 4x4 state space: the SISO PID on each channel, block diagonal
        A, B, C, D = (np.array(M) for M in _pid_ss(g))
        Z = np.zeros((2, 2))
        c["type"] = "ss"
        c["A"] = np.block([[A if i == j else Z for j in range(4)] for i in range(4)]).tolist()
        c["B"] = np.kron(np.eye(4), B).tolist()
        c["C"] = np.kron(np.eye(4), C).tolist()
        c["D"] = np.kron(np.eye(4), D).tolist()
    return amb.design_from_dict(raw)


@pytest.mark.parametrize("kind", ["tf", "ss", "ss4"])
@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_user_controller_with_the_pid_realization_is_the_pid(seed, kind, sampled):
    ch = {"controller.Ts": 1e-4, "controller.delay_samples": 1} if sampled else {}
    pid = seed.updated(ch)
    d = _user(seed, kind, ch)
    assert d.controller.type == ("tf" if kind == "tf" else "ss")
    for rpm in (0.0, 3000.0):
        W = rpm * RPM
        ev, ref = _eig(d, W), _eig(pid, W)
        # another realization of the same loop (PID states in metres, these in counts): the
        # eigenvalues agree to the conditioning of the balanced problem, far below 1e-7
        _same_spectrum(ev, ref, 1e-7)
    if not sampled:
        assert speed_stability(d).stable


# ---- (e) loader errors -------------------------------------------------------------------------
def _user_raw(seed, kind, **c):
    """The seed's file dict with its PID replaced by a user controller of ``kind``."""
    raw = seed.to_dict()
    for k in ("kP", "kI", "kD", "N"):
        raw["controller"].pop(k)
    raw["controller"].update(type=kind, **c)
    return raw


def _tf(seed, **c):
    return _user_raw(seed, "tf", **c)


def _ss(seed, **c):
    return _user_raw(seed, "ss", **c)


S = "controller.schedule"
BAD_PID = [
    ({"controller.type": "lqr"}, "controller.type"),
    ({"controller.cross.kD": float("nan")}, "controller.cross.kD"),
    ({"controller.cross.N": -1.0}, "controller.cross.N"),
    ({"controller.cross.kI": 1.0}, "controller.cross.kI"),
    ({f"{S}.kP": [15.0, 16.0]}, f"{S}.speed_rpm"),
    ({f"{S}.speed_rpm": [0.0], f"{S}.kP": [15.0]}, f"{S}.speed_rpm"),
    ({f"{S}.speed_rpm": [0.0, 3000.0, 3000.0], f"{S}.kP": [1.0, 2.0, 3.0]}, f"{S}.speed_rpm"),
    ({f"{S}.speed_rpm": [0.0, 3000.0], f"{S}.kP": [15.0]}, f"{S}.kP"),
    ({f"{S}.speed_rpm": [0.0, 3000.0], f"{S}.kD": [0.02, -0.01]}, f"{S}.kD"),
    ({f"{S}.speed_rpm": [0.0, 3000.0], f"{S}.kI": [0.5, float("inf")]}, f"{S}.kI"),
    ({f"{S}.speed_rpm": [0.0, 3000.0]}, S),
    ({f"{S}.speed_rpm": [0.0, 3000.0], f"{S}.kN": [1.0, 2.0]}, f"{S}.kN"),
    (
        {
            f"{S}.speed_rpm": [0.0, 3000.0],
            f"{S}.kD": [0.02, 0.03],
            "controller.channels.xu.kD": 0.02,
        },
        "controller.channels.xu.kD",
    ),
    (
        {
            "controller.cross.kD": 1e-4,
            f"{S}.speed_rpm": [0.0, 3000.0],
            f"{S}.cross_kD": [0.0, 1e-4],
        },
        f"{S}.cross_kD",
    ),
    ({f"{S}.speed_rpm": [0.0, 3000.0], f"{S}.cross_kP": [0.0, 1e-4]}, f"{S}.cross_kP"),
    ({"controller.num": [1.0]}, "controller.num"),
]


@pytest.mark.parametrize(("changes", "field"), BAD_PID)
def test_bad_pid_structures_name_the_field(seed, changes, field):
    with pytest.raises(DesignError) as e:
        seed.updated(changes)
    assert e.value.field == field, str(e.value)


BAD_USER = [
    (lambda s: _tf(s, num=[1.0, 2.0, 3.0], den=[1.0, 1.0]), "controller.num", "improper"),
    (lambda s: _tf(s, num=[1.0], den=[0.0, 1.0, 1.0]), "controller.den", "leading"),
    (lambda s: _tf(s, num=[1.0], den=[1.0, -5.0]), "controller.den", "unstable"),
    (lambda s: _tf(s, num=[1.0], den=[1.0, float("nan")]), "controller.den", "finite"),
    (lambda s: _tf(s, num=[1.0]), "controller.den", "missing"),
    (
        lambda s: _tf(s, num=[1.0], den=np.poly(-np.arange(1.0, 12.0)).tolist()),  # 4 x 11
        "controller.den",
        "at most 40",
    ),
    (lambda s: _tf(s, num=[1.0], den=[1.0, 1.0], kP=1.0), "controller.kP", "type"),
    (lambda s: _tf(s, num=[1.0], den=[1.0, 1.0], cross={"kD": 1.0}), "controller.cross", "pid"),
    (lambda s: _ss(s, A=[[-1.0]], B=[[1.0]], C=[[1.0]]), "controller.D", "missing"),
    (lambda s: _ss(s, A=[[-1.0]], B=[[1.0]], C=[[1.0]], D=[[1.0, 2.0]]), "controller.D", "1x1"),
    (lambda s: _ss(s, A=[[-1.0, 0.0]], B=[[1.0]], C=[[1.0]], D=[[1.0]]), "controller.A", "shape"),
    (lambda s: _ss(s, A=[[2.0]], B=[[1.0]], C=[[1.0]], D=[[1.0]]), "controller.A", "unstable"),
    (lambda s: _ss(s, A=[[-1.0]], B=[[1.0], [1.0]], C=[[1.0]], D=[[1.0]]), "controller.B", "shape"),
    (
        lambda s: _ss(s, A=(-np.eye(11)).tolist(), B=[[1.0]] * 11, C=[[1.0] * 11], D=[[1.0]]),
        "controller.A",
        "at most 40",
    ),
    (lambda s: _ss(s, A="eye", B=[[1.0]], C=[[1.0]], D=[[1.0]]), "controller.A", "matrix"),
    # a double integrator grows like t: a repeated pole on the axis (tf), a Jordan block (ss)
    (lambda s: _tf(s, num=[15.0], den=[1.0, 0.0, 0.0]), "controller.den", "repeated"),
    (
        lambda s: _ss(s, A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]], D=[[1.0]]),
        "controller.A",
        "repeated",
    ),
]


@pytest.mark.parametrize(("make", "field", "match"), BAD_USER)
def test_bad_user_controllers_name_the_field(seed, make, field, match):
    with pytest.raises(DesignError, match=match) as e:
        amb.design_from_dict(make(seed))
    assert e.value.field == field, str(e.value)


def test_structures_round_trip_and_update(seed, tmp_path):
    d = seed.updated({"controller.cross.kD": 3e-4, **SCHED})
    assert d.controller.cross.kD == 3e-4 and d.controller.cross.N == d.controller.channels[0].N
    assert d.updated({"controller.schedule.kP": [10.0, 11.0, 12.0]}).controller.schedule.values(
        "kP"
    ) == (10.0, 11.0, 12.0)
    # four channel integrators side by side: a repeated pole at 0 with four eigenvectors, fine
    four = _ss(
        seed,
        A=np.zeros((4, 4)).tolist(),
        B=np.eye(4).tolist(),
        C=np.eye(4).tolist(),
        D=np.eye(4).tolist(),
    )
    assert amb.design_from_dict(four).controller.type == "ss"
    for x in (d, _user(seed, "tf"), _user(seed, "ss4")):
        assert amb.load_design(amb.dump_design(x, tmp_path / "d.toml")) == x


# ---- (f) gates and report on a cross and a tf design --------------------------------------------
def test_report_lists_the_controller_structure(seed):
    from amb_design.report.build import _controller_tables

    html = _controller_tables(seed.updated({"controller.cross.kD": 3e-4, **SCHED}).controller)
    assert "cross-feedback" in html and "Gain schedule" in html and "4000" in html
    assert "user transfer function" in _controller_tables(_user(seed, "tf").controller)
    assert "4x4" in _controller_tables(_user(seed, "ss4").controller)


@pytest.mark.parametrize("which", ["cross", "tf"])
def test_gates_run_on_a_cross_and_a_tf_design(seed, tmp_path, capsys, which):
    from amb_design.gates.__main__ import main

    base = seed.updated(
        {"speed.max_rpm": 2000.0, "speed.nominal_rpm": 2000.0, "gates.maneuvers": []}
    )
    d = base.updated({"controller.cross.kD": 2e-4}) if which == "cross" else _user(base, "tf")
    path = amb.dump_design(d, tmp_path / "d.toml")
    assert main(["--design", str(path)]) in (0, 1)
    out = capsys.readouterr().out
    assert "summary:" in out and "stable_over_speed_range" in out and "PROVED" in out


@pytest.mark.parametrize("which", ["cross", "sched", "tf"])
def test_tuning_view_evaluates_every_structure_and_refuses_absent_gains(seed, which):
    from amb_design.errors import InputError
    from amb_design.tuning import evaluate, tuned_design

    d = {
        "cross": lambda: seed.updated({"controller.cross.kD": 2e-4}),
        "sched": lambda: seed.updated(SCHED),
        "tf": lambda: _user(seed, "tf"),
    }[which]()
    r = evaluate(d, speeds=np.linspace(0.0, d.speed.max, 5), maneuver=None)
    assert np.isfinite(r.channel_summary("xu")["peak"]) and r.zones["xu"] in "AB"
    if which == "cross":
        assert tuned_design(d, {"kD": 0.025}).controller.cross == d.controller.cross
    else:  # a scheduled kP, or no kP at all: the slider has nothing to set
        with pytest.raises(InputError, match=r"values\.kP"):
            tuned_design(d, {"kP": 20.0})


def test_a_huge_cross_gain_is_evaluated_not_refused_as_non_affine(seed):
    """kD = 1e3 s^2/rad puts entries of ~1e16 in the loop; its affine parts then reproduce the
    direct assembly to ~1e-9 of the largest entry (rounding, not a product of speed terms):
    the family is built and the certificate proves it unstable."""
    from amb_design.analysis import speed_stability

    d = seed.updated({"controller.cross.kD": 1e3})
    st = speed_stability(d)
    assert not st.stable and st.proved
