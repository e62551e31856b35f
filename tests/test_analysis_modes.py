"""Whirl modes over speed: asymptotes, whirl tags, tracking, stability, first unstable speed."""

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import campbell, eigen_sweep, first_unstable_speed
from amb_design.errors import InputError


def _tilt_stiffness(d):
    """Static closed-loop tilt stiffness 2 l_m l_s k_P - 2 l_m^2 Kh (N m/rad), by hand."""
    lm, ls = d.bearings.l_mu, d.sensors.l_su
    return 2 * lm * ls * d.loop_gain_per_m[0] - 2 * lm**2 * d.bearings.Kh[0]


@pytest.mark.filterwarnings("ignore::amb_design.errors.SpeedWarning")  # above the range on purpose
@pytest.mark.parametrize("rpm", [20000.0, -20000.0, 40000.0])
def test_high_speed_asymptotes_and_whirl_tags(seed, rpm):
    W = rpm * amb.RPM
    r = campbell(seed, speeds=[W])
    f = r.freq_hz[0]
    tags = list(r.whirl[0])
    jn = int(np.argmax(f))  # nutation: highest whirl frequency
    jp = int(np.argmin(f))  # precession: lowest
    nut = seed.rotor.Jp * abs(W) / seed.rotor.Jd / (2 * np.pi)
    prec = _tilt_stiffness(seed) / (seed.rotor.Jp * abs(W)) / (2 * np.pi)
    assert f[jn] == pytest.approx(nut, rel=0.03)
    assert f[jp] == pytest.approx(prec, rel=0.03)
    assert tags[jn] == "forward"
    assert tags[jp] == "backward"
    assert r.whirl_ratio[0, jn] > 0.9 and r.whirl_ratio[0, jp] < -0.9


def test_speed_sign_mirrors_absolute_whirl(seed):
    from scipy.optimize import linear_sum_assignment

    fam = amb.closed_loop_family(seed, speed_ref=3000 * amb.RPM)
    W = 3000 * amb.RPM
    a = eigen_sweep(fam, np.array([W]))
    b = eigen_sweep(fam, np.array([-W]))
    sa, sb = a.s[0], b.s[0]
    ra, rb = a.whirl_ratio[0], b.whirl_ratio[0]
    # Compare the two spectra as multisets, not by a sort: the x and y translation modes of the
    # symmetric rotor are degenerate (equal eigenvalues), so any sort key ties and rounding picks
    # the order. Match mode to mode by a minimum-cost assignment on eigenvalue distance
    # (relative to the mode's magnitude) plus whirl-ratio distance; the degenerate pair then
    # pairs forward with forward and backward with backward, whatever order eig returns.
    scale = np.maximum(np.abs(sa), 1.0)[:, None]
    cost = np.abs(sa[:, None] - sb[None, :]) / scale + np.abs(ra[:, None] - rb[None, :])
    ia, ib = linear_sum_assignment(cost)
    # 1e-9 relative: Omega -> -Omega mirrors the gyroscopic matrix exactly, so the spectra agree
    # to eig's backward error (~1e-13 relative for these semisimple, well-conditioned modes);
    # four orders of magnitude of margin for any BLAS.
    np.testing.assert_allclose(sa[ia], sb[ib], rtol=1e-9, atol=1e-9 * np.abs(sa).max())
    up = sa[ia].imag > 1.0
    # spin-relative tags agree; the absolute rotation sense (ratio * sign(Omega)) flips.
    # 1e-6: the ratio is a quotient of eigenvector components computed to ~1e-12; pure forward
    # or backward whirl of the degenerate pair is +-1 up to that rounding.
    np.testing.assert_allclose(ra[ia][up], rb[ib][up], atol=1e-6)


def test_standstill_frequencies_match_closed_loop_poles(seed):
    r = campbell(seed, speeds=[0.0])
    poles = amb.closed_loop(seed, 0.0).poles()
    wn = np.sort(np.abs(r.eigenvalues[0]) / (2 * np.pi))
    assert wn[0] == pytest.approx(43.06, abs=0.05)  # contract: standstill tilt 43.1 Hz
    assert wn[-1] == pytest.approx(148.4, abs=0.1)  # translation 148 Hz
    for s in r.eigenvalues[0]:
        assert np.min(np.abs(poles - s)) < 1e-6 * abs(s)
    # at standstill repeated modes are split into pure forward and backward whirl
    assert sorted(r.whirl[0]) == ["backward", "backward", "forward", "forward"]


def test_tracking_keeps_identity_over_a_fine_sweep(seed):
    speeds = np.linspace(0, 6000, 300) * amb.RPM
    r = campbell(seed, speeds=speeds)
    assert r.labels == (
        "backward tilt",
        "forward tilt",
        "backward translation",
        "forward translation",
    )
    f = r.freq_hz
    assert np.all(np.abs(np.diff(f, axis=0)) < 2.0)  # no jumps between branches (Hz)
    assert np.all(np.diff(f[:, 0]) < 0) and np.all(np.diff(f[:, 1]) > 0)  # precession down
    assert np.all(r.whirl[1:, 0] == "backward") and np.all(r.whirl[1:, 1] == "forward")
    assert r.stable and r.first_unstable_speed is None
    assert 0.0 < np.min(r.min_damping) < 0.2


def test_weak_proportional_gain_is_unstable_at_standstill(seed):
    weak = seed.updated({"controller.kP": 0.3})
    assert first_unstable_speed(weak) == 0.0
    r = campbell(weak, speeds=np.linspace(0, 3000, 5) * amb.RPM)
    assert not r.stable
    assert r.to_dict()["stability"]["first_unstable_speed_rpm"] == 0.0


@pytest.mark.filterwarnings("ignore::amb_design.errors.SpeedWarning")  # above the range on purpose
def test_first_unstable_speed_of_seed_nutation(seed):
    assert first_unstable_speed(seed) is None  # stable to 6000 rpm
    tol = 1.0
    w = first_unstable_speed(seed, speed_max=100000 * amb.RPM, tol_rpm=tol)
    assert 20000 * amb.RPM < w < 60000 * amb.RPM
    fam = amb.closed_loop_family(seed, speed_ref=w)
    from amb_design.analysis import max_growth

    # the certificate returns the crossing itself, where the growth rate is zero up to
    # rounding (|g| ~ 1e-12 of eigenvalues ~ 1e3 rad/s): check 1 rpm either side, not at w
    g = max_growth(fam, np.array([w - tol * amb.RPM, w, w + tol * amb.RPM]))
    assert g[0] < 0 < g[2]
    assert abs(g[1]) < 1e-6 * (g[2] - g[0])
    # the mode that goes unstable is the forward nutation
    r = campbell(seed, speeds=[w + 100 * amb.RPM])
    j = int(np.argmax(r.eigenvalues[0].real))
    assert r.eigenvalues[0, j].real > 0 and r.whirl[0, j] == "forward"


def test_sampled_design_maps_z_poles_to_s(seed):
    # a fast sampled controller: its whirl frequencies approach the continuous ones
    ds = seed.updated({"controller.Ts": 2e-5})
    rc = campbell(seed, speeds=[3000 * amb.RPM])
    rs = campbell(ds, speeds=[3000 * amb.RPM])
    assert rs.sampled
    np.testing.assert_allclose(rs.freq_hz, rc.freq_hz, rtol=0.02)
    z = np.linalg.eigvals(amb.closed_loop(ds, 3000 * amb.RPM).A)
    for s in rs.eigenvalues[0]:
        assert np.min(np.abs(z - np.exp(s * 2e-5))) < 1e-9


def test_free_base_only_modes_at_zero_are_rigid_body_modes(seed):
    """A coupled base without attitude loop: the base attitude (zero at every speed) and, at
    standstill, the free drift of the base rate are the rigid-body modes; the whole-spacecraft
    nutation they turn into when the rotor spins is a mode like any other (here it grows)."""
    dc = seed.updated({"base.model": "coupled"})
    r = campbell(dc, speeds=np.array([0.0, 3000.0]) * amb.RPM)
    assert r.base_mode[0].sum() == 4 and r.base_mode[1].sum() == 2
    assert np.all(np.abs(r.all_eigenvalues[r.base_mode]) < 1e-9)
    assert r.max_real[0] < 0 < r.max_real[1]
    assert not r.stable
    assert len(r.labels) == 4
    assert r.to_dict()["excluded_base_modes"] == int(r.base_mode.sum())


def test_plots_and_dict(seed):
    import json

    from matplotlib.figure import Figure

    r = campbell(seed, speeds=np.linspace(0, 6000, 8) * amb.RPM)
    for fig in (r.plot(), r.plot_damping(), r.plot_root_locus(all_poles=True)):
        assert isinstance(fig, Figure)
    fig = Figure()
    ax = fig.add_subplot(111)
    assert r.plot(ax) is fig
    d = r.to_dict()
    json.dumps(d)
    assert set(d["modes"][0]) >= {"speed_rpm", "freq_hz", "damping_ratio", "whirl"}
    assert set(d["stability"]) >= {"stable", "min_damping_ratio", "first_unstable_speed_rpm"}
    assert "Campbell" in r._repr_html_()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"tol_rpm": 0.0}, "tol_rpm"), ({"n_grid": 1}, "n_grid"), ({"speed_max": -1.0}, "speed")],
)
def test_first_unstable_speed_rejects_bad_input(seed, kwargs, match):
    with pytest.raises(InputError, match=match):
        first_unstable_speed(seed, **kwargs)


def test_campbell_rejects_bad_speeds(seed):
    with pytest.raises(InputError, match="speeds"):
        campbell(seed, speeds=[np.nan])
