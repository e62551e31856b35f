"""Design-file keys of the unbalance, the sensor runout, the notch and the synchronous gates:
typed errors naming the field, unit slips, the older rotor keys, and the dump/load round trip."""

from __future__ import annotations

import math

import pytest

import amb_design as amb
from amb_design.design import RPM
from amb_design.errors import DesignError

SEED = amb.load_design()

FULL = {
    "unbalance.position": 0.01,
    "unbalance.couple": 2.8e-5,
    "unbalance.couple_phase_deg": 90.0,
    "runout.xu.harmonics": [1, 2],
    "runout.xu.amplitude_um": [10.0, 2.0],
    "runout.xu.phase_deg": [0.0, 45.0],
    "runout.yd.amplitude_um": 5.0,
    "notch.enable": True,
    "notch.harmonics": [1, 2],
    "notch.gain": 5.0,
    "notch.placement": "series",
    "notch.fraction": 0.8,
    "notch.schedule": "inverse",
    "notch.on_rpm": 700.0,
    "notch.off_rpm": 5000.0,
    "notch.schedule_rpm": [700.0, 2000.0, 4000.0],
    "gates.max_sync_current_fraction": 1.0,
    "gates.max_sync_displacement_fraction": False,
}


def test_seed_reads_table1_unbalance_as_static_at_the_centre():
    ub = SEED.unbalance
    assert (ub.mass, ub.radius, ub.phase, ub.position, ub.couple) == (0.028, 0.05, 0.0, 0.0, 0.0)
    assert SEED.rotor.unbalance_mass == 0.028  # the older attribute stays
    assert not SEED.notch.enable and SEED.runout == ()
    g = SEED.gates
    assert g.max_sync_displacement_fraction == 0.3
    assert g.max_sync_current_fraction is None and g.max_maneuver_sync_current_fraction is None


def test_every_new_key_is_read_in_si_units():
    d = SEED.updated(FULL)
    assert d.unbalance.couple_phase == pytest.approx(math.pi / 2)
    assert [(r.channel, r.harmonic, r.amplitude) for r in d.runout] == [
        ("xu", 1, 1e-5),
        ("xu", 2, 2e-6),
        ("yd", 1, 5e-6),
    ]
    assert d.runout[1].phase == pytest.approx(math.pi / 4)
    n = d.notch
    assert n.harmonics == (1, 2) and n.gain == 5.0 and n.fraction == 0.8
    assert n.on_speed == pytest.approx(700 * RPM) and n.off_speed == pytest.approx(5000 * RPM)
    assert n.schedule_speeds == pytest.approx((700 * RPM, 2000 * RPM, 4000 * RPM))
    assert d.gates.max_sync_displacement_fraction is None


def test_new_tables_survive_dump_and_load(tmp_path):
    d = SEED.updated(FULL)
    back = amb.load_design(amb.dump_design(d, tmp_path / "d.toml"))
    assert back == d and back.raw == d.raw


def test_with_params_keeps_the_nominal_notch_table():
    d = SEED.updated({"notch.enable": True})
    v = d.with_params({"Ki": 1.1})
    assert v.notch_basis is d and v.with_params({"Kh": 1.1}).notch_basis is d
    assert SEED.with_params({"Ki": 1.1}).notch_basis is None


_BAD = [
    ("unbalance.mass", 0.01, r"unbalance\.mass: the static unbalance is given twice"),
    ("unbalance.radius", -1.0, r"unbalance\.radius: the static unbalance is given twice"),
    ("unbalance.position", 50.0, r"unbalance\.position: expects metres"),
    ("unbalance.couple", -1e-5, r"unbalance\.couple: must be >= 0"),
    ("unbalance.spin", 1.0, r"unbalance\.spin: unknown key"),
    ("runout.zz.amplitude_um", 1.0, r"runout\.zz: unknown key"),
    ("runout.xu.amplitude_um", 2e4, r"runout\.xu\.amplitude_um: expects micrometres"),
    ("runout.xu.amplitude_um", -1.0, r"runout\.xu\.amplitude_um: must be >= 0"),
    ("runout.xu.harmonics", [0], r"runout\.xu\.harmonics: expected 1 to"),
    ("runout.xu.phase_deg", [0.0, 1.0], r"runout\.xu: harmonics, amplitude_um and phase_deg"),
    ("notch.enable", 1, r"notch\.enable: expected true or false"),
    ("notch.placement", "shunt", r"notch\.placement: expected one of"),
    ("notch.schedule", "phase", r"notch\.schedule: expected one of"),
    ("notch.gain", 0.0, r"notch\.gain: must be > 0"),
    ("notch.gain", 1e5, r"notch\.gain: must be <= 10000"),
    ("notch.fraction", 1.5, r"notch\.fraction: must be <= 1"),
    ("notch.harmonics", [1, 1], r"notch\.harmonics: expected 1 to 4 different"),
    ("notch.harmonics", [1, 2, 3, 4, 5], r"notch\.harmonics: expected 1 to 4"),
    ("notch.on_rpm", 0.0, r"notch\.on_rpm: must be > 0 rpm"),
    ("notch.schedule_rpm", [2000.0, 1000.0], r"notch\.schedule_rpm: expected increasing"),
    ("gates.max_sync_current_fraction", -1.0, r"gates\.max_sync_current_fraction: must be >= 0"),
]


@pytest.mark.parametrize(("key", "value", "match"), _BAD, ids=[f"{k}={v!r}" for k, v, _ in _BAD])
def test_bad_values_are_refused_naming_the_field(key, value, match):
    changes = {key: value}
    if key in ("runout.xu.phase_deg", "runout.xu.harmonics"):
        changes["runout.xu.amplitude_um"] = 1.0
    with pytest.raises(DesignError, match=match):
        SEED.updated(changes)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"notch.placement": "parallel", "notch.fraction": 0.5}, r"notch\.fraction: applies"),
        ({"notch.on_rpm": 2000.0, "notch.off_rpm": 1000.0}, r"notch\.off_rpm: must be >"),
        (
            {"notch.on_rpm": 1000.0, "notch.schedule_rpm": [500.0, 2000.0]},
            r"notch\.schedule_rpm: expected speeds in \[notch\.on_rpm",
        ),
    ],
)
def test_inconsistent_notch_settings_are_refused(changes, match):
    with pytest.raises(DesignError, match=match):
        SEED.updated(changes)


def test_unbalance_table_replaces_the_rotor_keys():
    raw = SEED.to_dict()
    for k in ("unbalance_mass", "unbalance_radius", "unbalance_phase_deg"):
        raw["rotor"].pop(k)
    raw["unbalance"] = {"mass": 0.028, "radius": 0.05, "phase_deg": 0.0}
    d = amb.design_from_dict(raw)
    assert d.unbalance == SEED.unbalance
