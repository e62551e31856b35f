"""Hostile design files: the loader answers every mutation of the seed with a DesignError naming
a field, or accepts it; what it accepts, dump_design writes so that load_design reads it back
equal. Seeded and bounded (derandomize=True, fixed example counts): a few seconds."""

from __future__ import annotations

import copy
import datetime
import math
import tomllib
from importlib import resources

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import amb_design as amb
from amb_design import design as dm
from amb_design.errors import DesignError

SEED_TEXT = resources.files("amb_design.presets").joinpath("seed_table1.toml").read_text()
SEED = tomllib.loads(SEED_TEXT)


def _paths(tbl, prefix=()):
    for k, v in tbl.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))


PATHS = sorted(_paths(SEED))
FIELDS = [".".join(p) for p in PATHS]

# values a mutation may put anywhere: extremes, wrong types, deep nesting, odd strings
nested = st.recursive(st.integers(-3, 3), lambda c: st.lists(c, max_size=3), max_leaves=12)
HOSTILE = st.one_of(
    st.integers(),
    st.sampled_from([10**20, -(10**20), 10**400, 10**5000, -(10**5000), 2**63, 0, -1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 5e-324, 1e-300, 1e13, 0.0, -0.0]),
    st.text(max_size=30),
    st.sampled_from(["", "\x00", "\n", "1.0", "nan", "\u202e", "a" * 20000, "é" * 50]),
    st.booleans(),
    nested,
    st.lists(st.floats(allow_nan=True), max_size=5),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
    st.just(datetime.date(1979, 5, 27)),
    st.builds(lambda d: d, st.integers(20, 60).map(lambda n: _deep(n))),
)


def _deep(n):
    v = [1.0]
    for _ in range(n):
        v = [v]
    return v


def _set(raw, path, value):
    node = raw
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _delete(raw, path):
    node = raw
    for p in path[:-1]:
        node = node.get(p) if isinstance(node, dict) else None
    if isinstance(node, dict):  # an earlier mutation may have replaced a table by a value
        node.pop(path[-1], None)


mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), HOSTILE),
    st.tuples(st.just("del"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from(PATHS), HOSTILE),
)


def _named_field(exc: DesignError) -> None:
    """A DesignError that names a field of the file (or the file itself), on one line."""
    assert isinstance(exc, DesignError)
    text = str(exc)
    assert exc.field and text.startswith(exc.field + ": "), text[:300]
    assert "\n" not in text and len(text) < 2000, text[:300]


def _round_trip(d: amb.Design, tmp_path_factory) -> None:
    p = amb.dump_design(d, tmp_path_factory.mktemp("rt") / "d.toml")
    back = amb.load_design(p)
    assert back == d
    assert back.raw == d.raw


@settings(
    max_examples=200,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(muts=st.lists(mutation, min_size=1, max_size=3))
def test_mutated_seed_is_refused_naming_a_field_or_accepted(muts, tmp_path_factory):
    raw = copy.deepcopy(SEED)
    for kind, path, value in muts:
        try:
            if kind == "set":
                _set(raw, path, value)
            elif kind == "del":
                _delete(raw, path)
            else:  # an extra key beside an existing one
                _set(raw, (*path[:-1], f"{path[-1]}_x"), value)
        except (KeyError, TypeError):  # an earlier mutation removed or replaced the table
            pass
    try:
        d = amb.design_from_dict(raw)
    except DesignError as exc:
        _named_field(exc)
        return
    _round_trip(d, tmp_path_factory)  # accepted: it must survive dump and load


# text-level mutations reach the TOML reader itself (integer digits, nesting, bytes)
TOKENS = [
    "9" * 5000,
    "-" + "9" * 4301,
    "[" * 3000 + "1" + "]" * 3000,
    "[" * 50 + "1" + "]" * 50,
    "nan",
    "-inf",
    "1e999",
    "0x7fffffffffffffff",
    "1_000_000",
    '"\\u0000"',
    '"\\u202e"',
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "true",
    '"' + "x" * 20000 + '"',
    "[1, 2, 3]",
    "",
    "=",
]


@settings(
    max_examples=120,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    line=st.integers(0, SEED_TEXT.count("\n")),
    token=st.sampled_from(TOKENS),
    garbage=st.one_of(st.none(), st.binary(max_size=8), st.text(max_size=8)),
)
def test_mutated_seed_file_is_refused_naming_a_field_or_accepted(
    line, token, garbage, tmp_path_factory
):
    lines = SEED_TEXT.split("\n")
    ln = lines[line]
    if "=" in ln and not ln.lstrip().startswith("#"):
        key = ln.split("=", 1)[0]
        lines[line] = f"{key}= {token}"
    data = "\n".join(lines).encode()
    if isinstance(garbage, bytes):
        data = data[:200] + garbage + data[200:]
    elif isinstance(garbage, str):
        data = data + garbage.encode("utf-8", "surrogatepass")
    f = tmp_path_factory.mktemp("fz") / "d.toml"
    f.write_bytes(data)
    try:
        d = amb.load_design(f)
    except DesignError as exc:
        _named_field(exc)
        return
    _round_trip(d, tmp_path_factory)


# accepted designs of every shape round-trip (strings with every kind of character)
texts = st.text(alphabet=st.characters(exclude_categories=("Cs",)), max_size=40)


@settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    name=st.text(
        alphabet=st.characters(exclude_categories=("Cc", "Cs")), min_size=1, max_size=30
    ).filter(lambda s: s.strip() and not any(0x202A <= ord(c) <= 0x2069 for c in s)),
    description=texts,
    mass=st.floats(0.01, 1e4),
    kI=st.one_of(st.just(0), st.floats(0.0, 10.0)),
    ts=st.sampled_from([0.0, 1e-5, 1.25e-4, 1e-3, 0.01]),
    chans=st.booleans(),
    seed_int=st.integers(0, 2**63 - 1),
    gate_off=st.booleans(),
    cross=st.one_of(st.none(), st.floats(-1e-3, 1e-3)),
    sched=st.one_of(st.none(), st.lists(st.floats(1.0, 30.0), min_size=2, max_size=4)),
)
def test_every_accepted_design_round_trips(
    tmp_path_factory, name, description, mass, kI, ts, chans, seed_int, gate_off, cross, sched
):
    raw = copy.deepcopy(SEED)
    raw["name"], raw["description"] = name, description
    raw["rotor"]["mass"] = mass
    raw["controller"]["kI"] = kI
    raw["controller"]["Ts"] = ts
    raw["feedforward"]["seed"] = seed_int
    if chans:
        raw["controller"]["channels"] = {"xd": {"kP": 16.0}, "yu": {"kD": 0.021, "N": 9e3}}
    raw["gates"] = {"min_disk_margin": False} if gate_off else {"maneuvers": ["B"]}
    if cross is not None:
        raw["controller"]["cross"] = {"kD": cross, "kP": -0.5 * cross}
    if sched is not None:
        raw["controller"].setdefault("channels", {}).get("xd", {}).pop("kP", None)
        raw["controller"]["schedule"] = {
            "speed_rpm": [1000.0 * k for k in range(len(sched))],
            "kP": sched,
        }
    d = amb.design_from_dict(raw)
    _round_trip(d, tmp_path_factory)


def test_toml_strings_are_escaped():
    text = dm._toml_string('a"b\\c\n\t\r\x00\x1f\x7f é')
    assert "\n" not in text and "\x00" not in text and "\x7f" not in text
    assert tomllib.loads(f"k = {text}")["k"] == 'a"b\\c\n\t\r\x00\x1f\x7f é'


# --------------------------------------------------------------------------------------------
# unit slips and bounds: a field-named error that says which unit the key expects
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {"bearings.clearance_um": 0.00025},
            r"bearings.clearance_um: expects micrometres; got 0.00025",
        ),
        ({"bearings.clearance_um": 2.5e5}, r"bearings.clearance_um: expects micrometres"),
        ({"controller.Ts": 100}, r"controller.Ts: expects seconds; got 100"),
        ({"controller.Ts": 1e-8}, r"controller.Ts: must be 0 \(continuous\) or >= 1e-07 s"),
        ({"controller.delay": 300e-6 * 1e6}, r"controller.delay: expects seconds"),
        ({"amplifier.time_constant": 71.0}, r"amplifier.time_constant: expects seconds"),
        ({"bearings.l_mu": 20.0}, r"bearings.l_mu: expects metres; got 20"),
        ({"sensors.l_sd": 24.0}, r"sensors.l_sd: expects metres"),
        ({"feedforward.gyro_delay": 2.0}, r"feedforward.gyro_delay: expects seconds"),
        ({"controller.pade_order": 11}, r"controller.pade_order: must be <= 10"),
        ({"controller.Ts": 1e-3, "controller.delay_samples": 21}, r"delay_samples: must be <= 20"),
        ({"controller.Ts": 1e-3, "controller.delay_samples": 11}, r"delay_samples \* Ts"),
        ({"speed.max_rpm": 1e6}, r"speed.max_rpm: must be <= 200000 rpm"),
        ({"feedforward.n_certify": 10**7}, r"feedforward.n_certify: must be <= 50000"),
        ({"controller.delay": 1e-2}, r"uncertainty.delay: controller.delay \+ the box"),
        ({"amplifier.time_constant": 0.09}, r"uncertainty.amp_time_constant: the box takes"),
        ({"feedforward.n_scenarios": 10**5}, r"feedforward.n_scenarios: must be <= 5000"),
        ({"feedforward.seed": 2**64}, r"feedforward.seed: must be <="),
        ({"rotor.mass": 10**400}, r"rotor.mass: must be finite"),
        ({"rotor.mass": 1e300}, r"rotor.mass: must be at most 1e\+12"),
        ({"rotor.mass": 1e-300}, r"rotor.mass: must be >= 1e-12"),
        ({"rotor.Jd": -0.02}, r"rotor.Jd: must be > 0 kg m\^2; got -0.02"),
        ({"rotor.Jd": "0.02"}, r"rotor.Jd: expected a number \(kg m\^2\); got string '0.02'"),
        ({"uncertainty.delay": [0, 1.0]}, r"uncertainty.delay: expects seconds"),
        ({"gates.maneuvers": ["A", "C"]}, r"gates.maneuvers: expected names from"),
        ({"name": "x\ny"}, r"name: must not hold control"),
        ({"description": "x" * 20000}, r"description: a string of at most 10000"),
    ],
)
def test_unit_slips_and_bounds_name_the_field(seed, changes, match):
    with pytest.raises(DesignError, match=match) as info:
        seed.updated(changes)
    _named_field(info.value)


def test_the_seed_and_common_digital_controllers_stay_accepted(seed):
    for ts in (1e-3, 1.25e-4, 5e-5, 1e-5):
        d = seed.updated({"controller.Ts": ts, "controller.delay_samples": 1})
        assert d.controller.Ts == ts
    assert seed.updated({"bearings.clearance_um": 1.0}).bearings.clearance == pytest.approx(1e-6)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"\xff\xfe[rotor]\n", r"design: .* is not UTF-8 \(byte 0, line 1\)"),
        (b"name = 'a'\nmass = 1\n\xc3\x28\n", r"not UTF-8 \(byte \d+, line 3\)"),
        (b"[rotor]\nmass = " + b"9" * 5000 + b"\n", r"design: .*not a readable design"),
        (b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", r"design: .*(nested too deep|not valid)"),
        (b"x = 1\n" * 200_000, r"larger than 1048576 bytes"),
        (b"[rotor\n", r"not valid TOML"),
    ],
)
def test_unreadable_files_are_design_errors(tmp_path, data, match):
    f = tmp_path / "d.toml"
    f.write_bytes(data)
    with pytest.raises(DesignError, match=match) as info:
        amb.load_design(f)
    _named_field(info.value)


def test_a_utf8_bom_is_accepted(tmp_path, seed):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + SEED_TEXT.encode())
    assert amb.load_design(f) == seed


def test_with_params_refuses_huge_integers(seed):
    with pytest.raises(DesignError, match=r"uncertainty\.Ki: expected a finite number"):
        seed.with_params({"Ki": 10**400})
    assert math.isfinite(seed.with_params({"Ki": 1}).bearings.Ki[0])
