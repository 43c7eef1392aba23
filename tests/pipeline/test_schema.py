"""The profile's keys are declared once (config.fields): the reader, the JSON Schema and the
report labels all come from the declarations. The schema is checked with jsonschema (an
independent validator) against the example profiles and against misspelt and ill-shaped
ones; the declarations against the dataclasses and the physics that read them."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import jsonschema
import pytest
import yaml
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.config import fields as F
from oscbudget.config import schema as S
from oscbudget.config.jsonschema import profile_schema
from oscbudget.ins.linear import MOUNTS

ROOT = Path(__file__).resolve().parents[2]
PROFILES = sorted((ROOT / "profiles").glob("*.yaml")) + [ROOT / "tests" / "data" / "rate_table.yaml"]
VALIDATOR = jsonschema.Draft202012Validator(profile_schema())


def _doc(name):
    return yaml.safe_load((ROOT / "profiles" / name).read_text())


def _errors(doc):
    return [e.message for e in VALIDATOR.iter_errors(doc)]


def test_the_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(profile_schema())


@pytest.mark.parametrize("path", PROFILES, ids=lambda p: p.stem)
def test_every_example_profile_validates(path):
    assert _errors(yaml.safe_load(path.read_text())) == []


@pytest.mark.parametrize("where, bad", [
    (("gyro",), "spin_rat"),            # a misspelt key
    (("ins",), "platform_lop"),
    (("run",), "sample"),
    ((), "limit"),
])
def test_a_misspelt_key_does_not_validate(where, bad):
    doc = _doc("fighter-climb.yaml")
    node = doc
    for k in where:
        node = node.setdefault(k, {})
    node[bad] = 1
    errors = _errors(doc)
    assert any(e.startswith("Additional properties are not allowed") and repr(bad) in e for e in errors), errors


@pytest.mark.parametrize("edit", [
    lambda d: d["run"].__setitem__("model", "odee"),                        # not a choice
    lambda d: d["run"].__setitem__("samples", 0),                           # below its bound
    lambda d: d["run"].__setitem__("samples", 2.5),                         # not whole
    lambda d: d["gyro"].__setitem__("x_c", {"dist": "normal", "mean": 1}),  # sd missing
    lambda d: d["gyro"].__setitem__("x_c", {"dist": "gauss", "mean": 1, "sd": 1}),
    lambda d: d["gyro"].__setitem__("spin_rate", -3.0),                     # SI number out of bounds
    lambda d: d.pop("motion"),                                              # required section
    lambda d: d["gyro"].pop("preset"),                                      # then A, B, C ... are required
])
def test_an_ill_shaped_profile_does_not_validate(edit):
    doc = copy.deepcopy(_doc("fighter-climb.yaml"))
    edit(doc)
    assert _errors(doc)


@pytest.mark.parametrize("statistic, valid", [("cep50", True), ("CEP50", True), ("DRMS", True), ("cep51", False)])
def test_a_statistic_validates_in_either_case_as_the_reader_takes_it(tmp_path, statistic, valid):
    from oscbudget.api import load_profile
    from oscbudget.errors import ProfileError

    doc = _doc("transport-aided.yaml")
    doc["limits"] = [{"metric": "ins.position_error_final", "statistic": statistic, "max": "1 km"}]
    assert (_errors(doc) == []) == valid
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:  # the reader, the other judge: the same verdict
        load_profile(path)
        read = True
    except ProfileError:
        read = False
    assert read == valid


def test_the_schema_command_prints_the_schema():
    r = CliRunner().invoke(cli, ["schema"], catch_exceptions=False)
    assert r.exit_code == 0
    assert json.loads(r.output) == profile_schema()


def _dataclass_fields(cls):
    return {f.name for f in dataclasses.fields(cls)}


@pytest.mark.parametrize("keys, cls, extra", [
    (F.GYRO, S.GyroSpec, set()),
    (F.SEGMENT, S.Segment, set()),
    (F.RUN, S.RunSpec, {"step_phase", "step_error"}),  # chosen for ode_tolerance (tiers.resolve_step)
    (F.INS, S.InsSpec, {"initial_tilt_east", "accelerometer_bias_east", "accelerometer_scale_factor_east",
                        "accelerometer_misalignment_east"}),
    (F.GYRO_ERRORS, S.GyroErrors, {"axes", "correlation_time"}),
    (F.COMPLIANCE, S.Compliance, set()),
    (F.TEMPERATURE_COEFFICIENTS, S.TemperatureCoefficients, set()),
    (F.TEMPERATURE, S.TemperatureSegment, set()),
    (F.SPIN_HUNTING, S.SpinHunting, set()),
    (F.LIMIT, S.Limit, {"line"}),
])
def test_each_declared_key_is_a_field_of_its_dataclass(keys, cls, extra):
    assert set(F.names(keys)) | extra == _dataclass_fields(cls)


def test_the_mounts_declared_are_the_platform_model_s():
    assert F.key(F.INS, "gyro_x_axis").choices == MOUNTS


def test_every_dispersible_gyro_and_ins_key_has_a_report_label():
    for section in (F.GYRO, F.INS):
        for k in section:
            assert k.dispersible == bool(k.label), k.name


def test_the_dispersed_parameters_follow_the_declared_order():
    from oscbudget.config import load_profile

    p = load_profile(ROOT / "profiles" / "fighter-climb.yaml")
    paths = [d.path for d in p.dispersed()]
    gyro = [x.removeprefix("gyro.") for x in paths if x.startswith("gyro.")]
    assert gyro == [n for n in F.names(F.GYRO) if n in gyro]
    assert len(paths) == len(set(paths))
