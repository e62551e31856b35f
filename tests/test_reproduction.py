"""The seed paper's qualitative findings, checked on the reproduction (issue 8)."""

import math

import pytest

from amb_design.reproduction import reproduce
from amb_design.seed_paper import PAPER_NUMBERS


@pytest.fixture(scope="module")
def rep(seed):
    return reproduce(seed)


HOLD = [
    "B_tilts_more_than_A",
    "tilt_grows_with_speed",
    "JD_barely_changes_tilt",
    "lambda_half_halves",
    "lambda_one_cancels",
    "single_axis_barely_moves_other",
]


@pytest.mark.parametrize("model", ["prescribed", "eq21"])
@pytest.mark.parametrize("key", HOLD)
def test_paper_finding_holds(rep, key, model):
    f = next(f for f in rep.findings if f.key == key)
    assert f.holds[model], f.evidence[model]


def _val(rep, key, model):
    return next(r.ours[model] for r in rep.rows if r.number.key == key)


def test_tilt_roughly_doubles_with_speed(rep):
    """Gyroscopic torque is proportional to Omega; the loop changes little from 2000 to 4000 rpm."""
    r = _val(rep, "s44_4000_tilt", "prescribed") / _val(rep, "s44_2000_tilt", "prescribed")
    assert r == pytest.approx(2.0, rel=0.03)


def test_lambda_half_is_exactly_half_by_linearity(rep):
    r = _val(rep, "s5_lam05_tilt", "prescribed") / _val(rep, "s5_lam0_tilt", "prescribed")
    assert r == pytest.approx(0.5, rel=1e-3)


def test_base_inertia_cancels_from_steady_current_even_in_eq21(rep, seed):
    """(Jp + Jd Jp/JD) = Jp (1 + Jd/JD): Eq. (21)'s JD factor cancels in the steady balance.

    The paper reports x1.26 more current for case D; its own equation gives none.
    """
    f = next(f for f in rep.findings if f.key == "JD_raises_current")
    assert not f.holds["prescribed"] and not f.holds["eq21"]
    c, d = _val(rep, "s45_C_current", "eq21"), _val(rep, "s45_D_current", "eq21")
    assert d / c == pytest.approx(1.0, abs=2e-3)
    # and the steady current is the torque balance Jp*Omega*thetadot / (torque per ampere)
    W = 3000 * 2 * math.pi / 60
    per_amp = seed.bearings.Ki[0] * (seed.bearings.l_mu + seed.bearings.l_md)
    assert c == pytest.approx(seed.rotor.Jp * W * 0.1 / per_amp, rel=0.03)


def test_every_stated_number_is_in_the_table(rep):
    assert len(rep.rows) == len(PAPER_NUMBERS)
    md = rep.to_markdown()
    for n in PAPER_NUMBERS:
        assert n.quantity in md
    assert "Why the numbers differ" in md
