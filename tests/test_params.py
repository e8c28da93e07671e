"""Parameter set: loading, round trip, derived quantities, and every validation error."""

from __future__ import annotations

import copy
import dataclasses
import math

import pytest

from conftest import D1_ZERO, NOMINAL
from uhp.model.params import (
    PARAM_UNITS,
    PLAUSIBLE,
    ParameterError,
    check_plausible,
    derived_quantities,
    dump_params,
    load_annex,
    load_params,
    nominal,
    nominal_d1_zero,
    params_from_dict,
    params_to_dict,
    with_motors,
)


def test_nominal_values_and_derived():
    p = NOMINAL
    assert p.drive.k_S == (4000.0, 4000.0, 4000.0, 4000.0)
    assert p.pantograph.I_E[0] == (9.0e-5, 1.25e-2, 1.25e-2)
    assert p.c == pytest.approx(3.2, rel=1e-12)
    # spec §5 "Derived": 150 mm at P_Cn <-> 46.9 mm at P_Tr, tilt <= 13.6 deg, z_Tr <= 5.6 mm
    d = derived_quantities(p)
    assert d["r_Tr_max"][0] == pytest.approx(0.0469, abs=5e-5)
    assert math.degrees(d["tilt_max"][0]) == pytest.approx(13.6, abs=0.05)
    assert d["z_Tr_max"][0] == pytest.approx(0.0056, abs=5e-5)
    assert d["F_Cn_max"][0] == pytest.approx(60.0)
    assert d["F_Tr_max"][0] == pytest.approx(192.0)
    assert d["F_S_max"][0] == pytest.approx(120.0)


def test_d1_zero_variant_keeps_c_and_is_a_parallelogram():
    pp = D1_ZERO.pantograph
    assert pp.d1 == 0.0
    assert D1_ZERO.c == pytest.approx(3.2, rel=1e-12)
    assert pp.l9 == pytest.approx(pp.l4 + pp.l6) and pp.l8 == pytest.approx(pp.l10)


def test_params_are_immutable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        NOMINAL.drive.l1 = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO])
def test_toml_round_trip(tmp_path, p):
    f = tmp_path / "p.toml"
    f.write_text(dump_params(p))
    assert load_params(f) == p


def test_workspace_table_is_optional():
    d = params_to_dict(NOMINAL)
    del d["workspace"]
    assert params_from_dict(d) == NOMINAL


def _modified(path: str, value) -> dict:
    d = copy.deepcopy(params_to_dict(NOMINAL))
    sec, key = path.split(".")
    if value is _DELETE:
        del d[sec][key]
    else:
        d[sec][key] = value
    return d


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "name", "words"),
    [
        ("drive.l1", 0.0, "drive.l1", "positive"),
        ("pantograph.l8", -0.25, "pantograph.l8", "positive"),
        ("drive.n_max", -0.01, "drive.n_max", "positive"),
        ("drive.r_p1", 0.30, "drive.r_p1", "not smaller than its distance"),
        ("drive.r_p2", 0.19, "drive.r_p2", "reaches into the workspace"),
        ("pantograph.l8", 0.05, "pantograph.l8", "cannot close"),
        ("pantograph.l9", 0.95, "pantograph.l8", "cannot close"),
        ("pantograph.m", [0.6, -0.5, 0.7, 0.3, 0.45], "pantograph.m[1]", "negative"),
        (
            "pantograph.I_E",
            [[9e-5, 1.25e-2, 1.25e-2], [7.5e-5, 0.0, 9.4e-4]] + [[1e-4, 1e-3, 1e-3]] * 3,
            "pantograph.I_E[1]",
            "not positive definite",
        ),
        (
            "pantograph.I_E",
            [[1e-5, 1e-5, 1e-2]] + [[1e-4, 1e-3, 1e-3]] * 4,
            "pantograph.I_E[0]",
            "triangle inequality",
        ),
        ("drive.k_S", [4000.0, 0.0, 4000.0, 4000.0], "drive.k_S[1]", "positive"),
        ("drive.k_S", [4000.0, 4000.0, 4000.0], "drive.k_S", "list of 4"),
        ("drive.T0", -1.0, "drive.T0", "negative"),
        ("drive.l2", "0.2", "drive.l2", "number"),
        ("drive.l2", float("nan"), "drive.l2", "finite"),
        ("motor.eta_gear", 1.2, "motor.eta_gear", "(0, 1]"),
        ("motor.I_m", 1e-3, "motor.I_m", "below the rotor"),
        ("motor.B_m", -0.1, "motor.B_m", "negative"),
        ("pantograph.d1", -0.01, "pantograph.d1", "negative"),
        ("workspace.r_Cn", 0.7, "workspace.r_Cn", "beyond the sphere"),
        ("drive.l7", 0.3, "drive.l7", "unknown key"),
        ("motor.k_t", _DELETE, "motor.k_t", "missing key"),
    ],
)
def test_validation_names_parameter_and_reason(path, value, name, words):
    with pytest.raises(ParameterError) as exc:
        params_from_dict(_modified(path, value))
    assert exc.value.name == name
    assert words in exc.value.reason
    assert str(exc.value).startswith(name)


def test_unknown_and_missing_sections():
    d = params_to_dict(NOMINAL)
    d["sensor"] = {}  # (a typo of the optional [sensors] table, which an empty one is)
    with pytest.raises(ParameterError, match="sensor: unknown section"):
        params_from_dict(d)
    d = {**params_to_dict(NOMINAL), "sensors": {}}
    assert params_from_dict(d) == NOMINAL
    d = params_to_dict(NOMINAL)
    del d["motor"]
    with pytest.raises(ParameterError, match="motor: missing section"):
        params_from_dict(d)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        load_params(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[drive\nl1 = ")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_params(bad)


def test_replace_is_validated():
    with pytest.raises(ParameterError, match=r"drive\.r_p1"):
        dataclasses.replace(NOMINAL, drive=dataclasses.replace(NOMINAL.drive, r_p1=0.5))


def test_sequences_are_frozen_to_tuples():
    d = dataclasses.replace(NOMINAL.drive, k_S=[1000.0, 2000.0, 3000.0, 4000.0])
    assert d.k_S == (1000.0, 2000.0, 3000.0, 4000.0)
    assert hash(dataclasses.replace(NOMINAL, drive=d)) != hash(NOMINAL)


def test_every_parameter_has_a_unit():
    names = {f"{sec}.{k}" for sec, table in params_to_dict(NOMINAL).items() for k in table}
    assert names == set(PARAM_UNITS)


@pytest.mark.parametrize(
    ("section", "key", "factor", "unit"),
    [
        ("pantograph", "l3", 1e3, "mm"),
        ("drive", "r_p1", 1e3, "mm"),
        ("drive", "k_S", 1e-3, "N/mm"),
        ("pantograph", "m", 1e3, "g"),
        ("motor", "k_t", 1e3, "mN m/A"),
        ("motor", "F_c", 1e3, "mN m"),
    ],
)
def test_implausible_units_are_named(section, key, factor, unit):
    """A value written in another unit (mm, g, N/mm, ...) is refused naming the parameter and
    the unit it was probably written in, even where the set's own checks would fail first."""
    d = params_to_dict(nominal())
    v = d[section][key]
    d[section][key] = [x * factor for x in v] if isinstance(v, list) else v * factor
    with pytest.raises(ParameterError, match=f"probably in {unit}$") as info:
        params_from_dict(d)
    assert info.value.name == f"{section}.{key}"


def test_plausible_ranges_hold_the_shipped_sets():
    for p in (nominal(), nominal_d1_zero()):
        check_plausible(p)
    assert set(PLAUSIBLE) <= set(PARAM_UNITS)


def _motor_dict(**drums) -> dict:
    d = copy.deepcopy(params_to_dict(NOMINAL))
    for drum, values in drums.items():
        d["motor"][drum] = values
    return d


def test_each_drum_has_its_own_motor(tmp_path):
    """``[motor]`` serves both drums; ``[motor.drum2]`` overrides drum 2's values only."""
    p = params_from_dict(_motor_dict(drum2={"I_m": 0.011, "k_t": 0.031}))
    assert p.motors[0] == NOMINAL.motors[0]
    assert (p.motors[1].I_m, p.motors[1].k_t) == (0.011, 0.031)
    assert p.motors[1].B_m == NOMINAL.motors[0].B_m
    # the dump keeps the shared values in [motor] and writes what differs per drum
    text = dump_params(p)
    assert "[motor.drum1]" in text and "[motor.drum2]" in text
    path = tmp_path / "drums.toml"
    path.write_text(text)
    assert load_params(path) == p
    assert "[motor.drum" not in dump_params(NOMINAL)  # one motor for both: one table
    q = with_motors(NOMINAL, 0, F_c=0.2)
    assert q.motors[0].F_c == 0.2 and q.motors[1] == NOMINAL.motors[1]


@pytest.mark.parametrize(
    ("drums", "name"),
    [
        ({"drum2": {"I_m": -1.0}}, "motor.drum2.I_m"),
        ({"drum1": {"eta_gear": 1.5}}, "motor.drum1.eta_gear"),
        ({"drum2": {"torque": 1.0}}, "motor.drum2.torque"),
        ({"drum3": {"I_m": 0.01}}, "motor.drum3"),
        ({"drum2": {"k_t": 30.2}}, "motor.drum2.k_t"),  # implausible: mN m/A
    ],
)
def test_a_bad_drum_motor_is_named(drums, name):
    with pytest.raises(ParameterError) as err:
        params_from_dict(_motor_dict(**drums))
    assert err.value.name == name


def test_annex_tables_are_passed_over_and_read_back(tmp_path):
    annex = {
        "provenance": {"drive.T0": "tension meter", "motor.drum1.k_t": "pulley weight"},
        "covariance": {"names": ["drive.T0", "drive.l1"], "std": [0.3, 1e-4],
                       "corr": [[1.0, 0.1], [0.1, 1.0]]},
    }  # fmt: skip
    path = tmp_path / "identified.toml"
    path.write_text(dump_params(NOMINAL, annex))
    assert load_params(path) == NOMINAL
    assert load_annex(path) == annex
    path.write_text(dump_params(NOMINAL))
    assert load_annex(path) == {"provenance": {}, "covariance": {}}
    with pytest.raises(ValueError, match="annex"):
        dump_params(NOMINAL, {"extra": {}})
