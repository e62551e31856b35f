"""Design files: loading, round trip, and every class of bad input."""

import copy
import math
import tomllib
from importlib import resources

import pytest

import amb_design as amb
from amb_design import DesignError


@pytest.fixture(scope="module")
def raw():
    data = resources.files("amb_design.presets").joinpath("seed_table1.toml").read_bytes()
    return tomllib.loads(data.decode())


def test_seed_reads_table1_in_si(seed):
    assert seed.rotor.Jp == 0.0458 and seed.rotor.Jd == 0.0237
    assert seed.bearings.Ki == (125.0,) * 4 and seed.bearings.Kh == (5.0e4,) * 4
    assert seed.sensors.ks == 8000.0  # V/m: 8 V/mm
    assert seed.bearings.clearance == pytest.approx(250e-6)
    assert seed.speed.nominal == pytest.approx(3000 * 2 * math.pi / 60)
    # the reading page's per-channel proportional stiffness
    assert seed.loop_gain_per_m[0] == pytest.approx(1.82e6, rel=2e-3)


def test_seed_states_assumed_mass():
    text = resources.files("amb_design.presets").joinpath("seed_table1.toml").read_text()
    mass_line = next(line for line in text.splitlines() if line.startswith("mass"))
    assert "ASSUMED" in mass_line


def test_round_trip(tmp_path, seed):
    p = amb.dump_design(seed, tmp_path / "copy.toml")
    again = amb.load_design(p)
    assert again == seed  # frozen dataclasses compare by value (raw and source excluded)


def test_updated_revalidates(seed):
    d = seed.updated({"controller.kP": 20.0, "controller.channels.xu.kD": 0.03})
    assert [g.kP for g in d.controller.channels] == [20.0] * 4
    assert d.controller.channels[0].kD == 0.03 and d.controller.channels[1].kD == 0.02
    with pytest.raises(DesignError, match=r"controller.kP"):
        seed.updated({"controller.kP": -1.0})


def test_designs_are_immutable(seed):
    with pytest.raises(AttributeError):
        seed.rotor.Jp = 1.0


def _set(raw, path, value):
    node = raw
    *head, last = path.split(".")
    for k in head:
        node = node[k]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value


_DELETE = object()

BAD = [
    # missing keys
    ("rotor.Jd", _DELETE, r"rotor\.Jd: missing"),
    ("bearings", _DELETE, r"bearings: missing table"),
    ("sensors.ks", _DELETE, r"sensors\.ks: missing"),
    ("controller.kP", _DELETE, r"controller\.kP: missing"),
    # unknown keys
    ("rotor.Jz", 1.0, r"rotor\.Jz: unknown key 'Jz'"),
    ("controller.kp", 15.0, r"controller\.kp: unknown key"),
    ("colour", "red", r"colour: unknown key"),
    # wrong types
    ("rotor.Jp", "0.0458", r"rotor\.Jp: expected a number \(kg m\^2\); got str"),
    ("bearings.Ki", True, r"bearings\.Ki: expected a number"),
    ("controller.delay_samples", 1.5, r"controller\.delay_samples: expected a whole number"),
    ("base.model", "floating", r"base\.model: expected one of"),
    # zero / negative / NaN / infinite
    ("rotor.Jd", -0.02, r"rotor\.Jd: must be > 0 kg m\^2; got -0\.02"),
    ("rotor.mass", 0.0, r"rotor\.mass: must be > 0 kg; got 0"),
    ("amplifier.time_constant", float("nan"), r"amplifier\.time_constant: must be finite"),
    ("sensors.adc_gain", float("inf"), r"sensors\.adc_gain: must be finite"),
    ("bearings.Kh", -5.0e4, r"bearings\.Kh: must be > 0 N/m"),
    ("bearings.clearance_um", 0.0, r"bearings\.clearance_um: must be > 0 um"),
    # sensors or bearings on the same side of the centre
    ("bearings.l_md", -0.02, r"bearings\.l_md: must be > 0 m .*same side"),
    ("sensors.l_su", -0.024, r"sensors\.l_su: must be > 0 m .*same side"),
    # maximum current below the bias
    ("bearings.max_current", 0.2, r"bearings\.max_current: must be >= bearings\.bias_current"),
    # speed range empty or negative
    ("speed.max_rpm", 0.0, r"speed\.max_rpm: must be > speed\.min_rpm .*empty"),
    ("speed.min_rpm", -100.0, r"speed\.min_rpm: must be >= 0 rpm; got -100"),
    ("speed.nominal_rpm", 9000.0, r"speed\.nominal_rpm: must lie in \[0, 4000\] rpm"),
    # unit slips a value gives away
    ("speed.max_rpm", 418.879, r"speed\.max_rpm: expects rpm; got 418\.879, .*rad/s given\?"),
    ("sensors.ks", 8.0, r"sensors\.ks: expects V/m; got 8 \(.*V/mm given\? 8 V/mm is 8000 V/m"),
    # per-channel tables and boxes
    ("bearings.Ki", {"xu": 125.0, "xd": 125.0, "yu": 125.0}, r"bearings\.Ki\.yd: missing"),
    ("uncertainty", {"Ki": [1.1, 0.9]}, r"uncertainty\.Ki: low must be <= high"),
    ("uncertainty", {"Kq": [0.9, 1.1]}, r"uncertainty\.Kq: unknown parameter"),
    ("controller.delay_samples", 2, r"controller\.delay_samples: needs a sampling period"),
]


@pytest.mark.parametrize(
    ("path", "value", "match"), BAD, ids=[b[0] + ":" + repr(b[1])[:12] for b in BAD]
)
def test_bad_input_names_field_value_and_expectation(raw, path, value, match):
    bad = copy.deepcopy(raw)
    _set(bad, path, value)
    with pytest.raises(DesignError, match=match) as info:
        amb.design_from_dict(bad)
    assert info.value.field.startswith(path.split(".")[0])
    if path in ("speed.max_rpm", "sensors.ks", "speed.nominal_rpm"):
        assert info.value.field == path  # the field that holds the slip, not its neighbour


@pytest.mark.parametrize(
    ("max_rpm", "nominal_rpm", "field"),
    [
        (418.879, 3000.0, "speed.max_rpm"),  # 4000 rpm in rad/s: max_rpm slipped
        (314.16, 3000.0, "speed.max_rpm"),  # 3000 rpm in rad/s, the nominal speed itself
        (4000.0, 9000.0, "speed.nominal_rpm"),  # 4000 rad/s would be 38 000 rpm: nominal
        (2000.0, 3000.0, "speed.nominal_rpm"),  # 2000 rad/s = 19 000 rpm: not a slip of max
    ],
)
def test_a_speed_range_below_its_nominal_speed_blames_the_slipped_field(
    raw, max_rpm, nominal_rpm, field
):
    bad = copy.deepcopy(raw)
    bad["speed"].update(max_rpm=max_rpm, nominal_rpm=nominal_rpm)
    with pytest.raises(DesignError) as info:
        amb.design_from_dict(bad)
    assert info.value.field == field, str(info.value)


def test_sensor_sensitivity_bound_is_the_documented_one(seed):
    from amb_design.design import MIN_KS

    assert seed.updated({"sensors.ks": MIN_KS}).sensors.ks == MIN_KS  # the bound is accepted
    with pytest.raises(DesignError, match=r"sensors\.ks: expects V/m"):
        seed.updated({"sensors.ks": MIN_KS * (1 - 1e-9)})


def test_bad_files(tmp_path):
    with pytest.raises(DesignError, match="no design file"):
        amb.load_design(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[rotor\nmass = 1")
    with pytest.raises(DesignError, match="not valid TOML"):
        amb.load_design(bad)
    with pytest.raises(DesignError, match="unknown preset"):
        amb.load_design("no_such_preset")


def test_with_params_rejects_unknown(seed):
    with pytest.raises(DesignError, match="unknown parameter 'Kx'"):
        seed.with_params({"Kx": 1.0})
    d = seed.with_params({"Ki": 1.1, "delay": 1e-4})
    assert d.bearings.Ki[0] == pytest.approx(137.5) and d.controller.delay == 1e-4


def test_with_params_survives_dump_and_update(tmp_path, seed):
    d = seed.with_params({"Ki": 0.9, "Kh": 1.2, "delay": 5e-5})
    assert d.sha256 != seed.sha256
    again = amb.load_design(amb.dump_design(d, tmp_path / "p.toml"))
    assert again == d
    assert again.bearings.Ki[0] == pytest.approx(112.5) and again.controller.delay == 5e-5
    assert d.updated({"controller.kP": 16.0}).bearings.Kh[0] == pytest.approx(6.0e4)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"Ki": -1.0}, "uncertainty.Ki: a factor must be > 0"),
        ({"Ki": float("nan")}, "uncertainty.Ki: expected a finite number"),
        ({"delay": -1e-5}, "uncertainty.delay: an added delay must be >= 0 s"),
        ({"Ki": "1.1"}, "uncertainty.Ki: expected a finite number"),
    ],
)
def test_with_params_rejects_bad_values(seed, values, match):
    with pytest.raises(DesignError, match=match):
        seed.with_params(values)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None)
@given(
    kP=st.floats(5.0, 50.0),
    kD=st.floats(0.0, 0.1),
    l_md=st.floats(0.005, 0.1),
    ks=st.floats(100.0, 1e5),
    rpm=st.floats(0.0, 4000.0),
)
def test_any_valid_change_round_trips_through_toml(tmp_path_factory, kP, kD, l_md, ks, rpm):
    seed = amb.load_design("seed_table1")
    d = seed.updated(
        {
            "controller.kP": kP,
            "controller.kD": kD,
            "bearings.l_md": l_md,
            "sensors.ks": ks,
            "speed.nominal_rpm": rpm,
        }
    )
    p = amb.dump_design(d, tmp_path_factory.mktemp("h") / "d.toml")
    assert amb.load_design(p) == d


def test_gain_margin_defaults_are_what_zone_a_guarantees_on_each_side(seed):
    """|S| < 3 means |1 + L| >= 1/3: the loop gain may scale by [3/4, 3/2] before 1 + L can
    vanish, i.e. 2.50 dB down and 3.52 dB up (not one number for both sides)."""
    import math

    g = seed.gates
    assert g.min_gain_margin_down_db == pytest.approx(20 * math.log10(4 / 3), rel=1e-12)
    assert g.min_gain_margin_up_db == pytest.approx(20 * math.log10(3 / 2), rel=1e-12)
    assert g.min_phase_margin_deg == pytest.approx(math.degrees(2 * math.asin(1 / 6)))
    assert g.min_disk_margin == pytest.approx(1 / 3.5)
    # the seed accepts a smaller multiloop margin and zone B over its box (its comments say why)
    assert g.min_multiloop_disk_margin == 0.05
    assert g.box.max_zone == "B"
    # zone B over the box: the box margin defaults follow |S| < 4
    assert g.box.min_gain_margin_down_db == pytest.approx(20 * math.log10(5 / 4), rel=1e-12)
    assert g.box.min_phase_margin_deg == pytest.approx(math.degrees(2 * math.asin(1 / 8)))
    assert g.box.min_multiloop_disk_margin == 0.05  # set in [gates]: carries to the box


def test_an_older_file_one_sided_gain_margin_sets_both_sides(seed):
    g = seed.updated({"gates.min_gain_margin_db": 6.0}).gates
    assert g.min_gain_margin_down_db == g.min_gain_margin_up_db == 6.0
    assert g.box.min_gain_margin_down_db == 6.0
    off = seed.updated({"gates.min_gain_margin_db": False}).gates
    assert off.min_gain_margin_down_db is None and off.min_gain_margin_up_db is None


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {"gates.min_gain_margin_db": 6.0, "gates.min_gain_margin_up_db": 3.0},
            r"gates.min_gain_margin_db: sets both sides .* min_gain_margin_up_db, not both",
        ),
        ({"gates.min_gain_margin_db": -1.0}, r"gates.min_gain_margin_db"),
        ({"gates.box.max_zone": "E"}, r"gates.box.max_zone"),
        ({"gates.box.min_damping_ratio": 0.1}, r"gates.box"),
    ],
)
def test_gate_limits_are_validated(seed, changes, match):
    with pytest.raises(DesignError, match=match):
        seed.updated(changes)


def test_gate_defaults_are_what_zone_a_guarantees_from_one_place():
    """Gates() and BoxGates() defaults are zone_margins(3.0) (ISO 14839-3 zone A), checked
    against the closed forms |1 + L| >= 1/3 gives."""
    import math

    from amb_design.design import BoxGates, Gates, zone_margins

    closed = {
        "min_gain_margin_down_db": 20 * math.log10(4 / 3),
        "min_gain_margin_up_db": 20 * math.log10(3 / 2),
        "min_phase_margin_deg": math.degrees(2 * math.asin(1 / 6)),
        "min_disk_margin": 1 / 3.5,
        "min_multiloop_disk_margin": 1 / 3.5,
    }
    assert set(zone_margins(3.0)) == set(closed)
    for cls in (Gates, BoxGates):
        g = cls()
        for k, v in closed.items():
            assert getattr(g, k) == pytest.approx(v, rel=1e-12), (cls.__name__, k)
