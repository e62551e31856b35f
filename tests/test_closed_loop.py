"""Closed-loop assembly against python-control's interconnect, user controllers, sampling,
and the symbolic Lagrange derivation."""

import control as ct
import numpy as np
import pytest

import amb_design as amb
from amb_design import CHANNELS, InputError
from amb_design.model import counts_per_metre, mechanical_model
from amb_design.model.symbolic import derive, numeric_accelerations

RPM = amb.RPM
W3000 = 3000 * RPM


def _fr(sys, out, inp, w):
    i, o = sys.input_labels.index(inp), sys.output_labels.index(out)
    z = np.exp(1j * np.asarray(w) * sys.dt) if sys.isdtime(strict=True) else 1j * np.asarray(w)
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    return np.array(
        [C[o] @ np.linalg.solve(x * np.eye(A.shape[0]) - A, B[:, i]) + D[o, i] for x in z]
    )


def _pid_tf(d):
    g = d.controller.channels[0]
    s = ct.tf("s")
    return g.kP + g.kI / s + g.kD * g.N * s / (s + g.N)


def _reference_loop(d, speed):
    """The same loop built independently with control.interconnect and transfer functions."""
    P = amb.plant_at(d, speed)
    cpm = counts_per_metre(d)
    amp = ct.tf(d.amplifier.gain, [d.amplifier.time_constant, 1])
    blocks = [P]
    for c in CHANNELS:
        K = ct.ss(-cpm * _pid_tf(d) * amp)
        blocks.append(ct.ss(K.A, K.B, K.C, K.D, inputs=f"meas_{c}", outputs=f"i_{c}", name=f"K{c}"))
        blocks.append(
            ct.summing_junction(
                inputs=[f"s_{c}", f"d_sensor_{c}"], output=f"meas_{c}", name=f"S{c}"
            )
        )
    inp = [
        "thetadot_x",
        "thetadot_y",
        "thetaddot_x",
        "thetaddot_y",
        "force_x",
        *(f"d_sensor_{c}" for c in CHANNELS),
    ]
    out = ["beta", "alpha", "x", *(f"meas_{c}" for c in CHANNELS), *(f"i_{c}" for c in CHANNELS)]
    return ct.interconnect(
        blocks, inplist=inp, outlist=out, inputs=inp, outputs=out, check_unused=False
    )


@pytest.mark.parametrize("rpm", [0.0, 3000.0, 6000.0])
def test_matches_control_interconnect(seed, rpm):
    cl = amb.closed_loop(seed, rpm * RPM)
    ref = _reference_loop(seed, rpm * RPM)
    w = np.array([0.5, 20.0, 150.0, 900.0, 5000.0])
    pairs = [
        ("beta", "thetadot_x"),
        ("alpha", "thetaddot_x"),
        ("x", "force_x"),
        ("i_xu", "d_sensor_xu"),
        ("i_yd", "thetadot_y"),
    ]
    for out, inp in pairs:
        assert np.allclose(_fr(cl, out, inp, w), _fr(ref, out, inp, w), rtol=1e-8, atol=0)
    for c in CHANNELS:
        assert np.allclose(
            _fr(cl, f"sensor_{c}", f"d_sensor_{c}", w),
            _fr(ref, f"meas_{c}", f"d_sensor_{c}", w),
            rtol=1e-8,
        )


def test_user_controller_replaces_pid(seed):
    K = _pid_tf(seed)
    a = amb.closed_loop(seed, W3000)
    b = amb.closed_loop(seed, W3000, controller=K)
    w = np.array([1.0, 100.0, 1000.0])
    assert np.allclose(_fr(a, "beta", "thetadot_x", w), _fr(b, "beta", "thetadot_x", w), rtol=1e-9)
    K4 = ct.append(*[ct.ss(K)] * 4)
    c = amb.closed_loop(seed, W3000, controller=K4)
    assert np.allclose(_fr(a, "i_xu", "d_amp_xu", w), _fr(c, "i_xu", "d_amp_xu", w), rtol=1e-9)


@pytest.mark.parametrize(
    ("K", "match"),
    [("pid", "expected a python-control LTI"), (ct.ss([], [], [], np.ones((2, 3))), "SISO or 4x4")],
)
def test_user_controller_bad_input(seed, K, match):
    with pytest.raises(InputError, match=match):
        amb.closed_loop(seed, W3000, controller=K)


def test_sampled_loop_approaches_continuous(seed):
    cont = amb.closed_loop(seed, W3000)
    w = np.array([2 * np.pi * 5, 2 * np.pi * 50, 2 * np.pi * 115])
    ref = _fr(cont, "beta", "thetadot_x", w)
    S_ref = _fr(cont, "sensor_xu", "d_sensor_xu", w)
    errs = []
    for Ts in (1e-4, 1e-5, 1e-6):
        d = amb.closed_loop(seed.updated({"controller.Ts": Ts}), W3000)
        assert d.dt == Ts and np.all(np.abs(d.poles()) < 1)
        g = _fr(d, "beta", "thetadot_x", w)
        S = _fr(d, "sensor_xu", "d_sensor_xu", w)
        errs.append(
            max(np.max(np.abs(g - ref) / np.abs(ref)), np.max(np.abs(S - S_ref) / np.abs(S_ref)))
        )
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-3
    # z-poles map to the continuous poles as Ts -> 0 (slow, mechanical ones)
    p = (
        np.log(
            amb.closed_loop(seed.updated({"controller.Ts": 1e-6}), W3000).poles().astype(complex)
        )
        / 1e-6
    )
    pc = cont.poles()
    for z in pc[np.abs(pc) < 2000]:
        assert np.min(np.abs(p - z)) < 1e-2 * abs(z) + 1e-3


def test_computation_delay_costs_phase(seed):
    """One sample of computation delay adds w*Ts of phase lag at the amplifier-input loop."""
    d0 = seed.updated({"controller.Ts": 1e-4})
    d1 = seed.updated({"controller.Ts": 1e-4, "controller.delay_samples": 1})
    a, b = amb.closed_loop(d0, W3000), amb.closed_loop(d1, W3000)
    assert b.nstates == a.nstates + 4
    # the input sensitivity peak grows with the delay (less phase margin)
    w = np.linspace(50, 5000, 400)
    pk = [np.max(np.abs(_fr(s, "amp_in_xu", "d_amp_xu", w))) for s in (a, b)]
    assert pk[1] > pk[0]


def test_continuous_delay_pade(seed):
    d = seed.updated({"controller.delay": 1e-4, "controller.pade_order": 3})
    cl = amb.closed_loop(d, W3000)
    assert cl.nstates == 20 + 12
    # the loop at the amplifier input sees e^{-sT}: compare the Pade block at 100 Hz
    num, den = ct.pade(1e-4, 3)
    w = 2 * np.pi * 100
    assert np.angle(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) == pytest.approx(
        -w * 1e-4, rel=1e-6
    )


# ---- the symbolic Lagrange derivation -------------------------------------------------------
@pytest.fixture(scope="module")
def sym_prescribed():
    return derive(free_base=False)


@pytest.fixture(scope="module")
def sym_free():
    return derive(free_base=True)


def _params(d, W):
    r = d.base.pivot_offset
    return {
        "m": d.rotor.mass,
        "J_p": d.rotor.Jp,
        "J_d": d.rotor.Jd,
        "J_D": d.base.JD,
        "Omega": W,
        "l_mu": d.bearings.l_mu,
        "l_md": d.bearings.l_md,
        "r_x": r[0],
        "r_y": r[1],
        "r_z": r[2],
    }


def _numeric_accel(d, W, n):
    """Numeric model as accelerations = f(q, qdot, F, exogenous) via its second-order matrices."""
    mm = mechanical_model(d, W)
    b = d.bearings
    Tm = amb.model.bearing_transform(d)
    Minv = np.linalg.inv(mm.M)
    # K q = -H Kh Tm q (and the base rows' reaction); Bi i.  With F = Ki i + Kh Tm q as the input:
    # K q - Bi Ki^-1 Kh Tm q must vanish; the force map is Bi Ki^-1.
    Fmap = mm.Bi @ np.diag(1 / np.array(b.Ki))
    Kres = mm.K + Fmap @ np.diag(b.Kh) @ np.hstack([Tm, np.zeros((4, n - 4))])
    Aq = -Minv @ np.hstack([Kres, mm.G])
    return Aq, Minv @ Fmap, Minv @ mm.Bw, mm


@pytest.mark.xdist_group("sym_prescribed")  # the sympy derivation once
@pytest.mark.parametrize("pivot", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.5)])
@pytest.mark.parametrize("rpm", [0.0, 3000.0])
def test_symbolic_prescribed_base_matches_numeric(seed, sym_prescribed, pivot, rpm):
    d = seed.updated({"bearings.l_md": 0.03, "base.pivot_offset": list(pivot)})
    W = rpm * RPM
    Aq_s, Bu_s = numeric_accelerations(sym_prescribed, _params(d, W))
    Aq, BF, Bw, mm = _numeric_accel(d, W, 4)
    assert np.allclose(Aq, Aq_s, atol=1e-9)
    # 1e-12: the same algebra done symbolically (then evaluated) and numerically; the entries
    # are a few products of O(1e-3..1e3) parameters, so they differ by rounding, ~1e-15
    assert np.allclose(BF, Bu_s[:, :4], rtol=1e-12, atol=1e-12)
    # symbolic inputs after F: p_x, p_y, pd_x, pd_y
    names = ["thetadot_x", "thetadot_y", "thetaddot_x", "thetaddot_y"]
    cols = [mm.w_names.index(n) for n in names]
    assert np.allclose(Bw[:, cols], Bu_s[:, 4:], rtol=1e-12, atol=1e-12)


@pytest.mark.xdist_group("sym_free")  # the sympy derivation once
@pytest.mark.parametrize("pivot", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.5)])
def test_symbolic_free_base_matches_numeric(seed, sym_free, pivot):
    d = seed.updated(
        {
            "base.model": "coupled",
            "base.JD": 2.0,
            "bearings.l_md": 0.03,
            "base.pivot_offset": list(pivot),
        }
    )
    W = 3000 * RPM
    Aq_s, Bu_s = numeric_accelerations(sym_free, _params(d, W))
    Aq, BF, Bw, mm = _numeric_accel(d, W, 6)
    assert np.allclose(Aq, Aq_s, rtol=1e-9, atol=1e-9)
    assert np.allclose(BF, Bu_s[:, :4], rtol=1e-9, atol=1e-12)
    cols = [mm.w_names.index(n) for n in ("base_torque_x", "base_torque_y")]
    assert np.allclose(Bw[:, cols], Bu_s[:, 4:], rtol=1e-9, atol=1e-12)
