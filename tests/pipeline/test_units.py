"""Units read by the dimension a field expects, and nothing else: every frequency unit of the
hertz family is cycles in an angular-rate field, an angle is not a ratio (pint counts the
radian as dimensionless), a percentile and a confidence are each given one way, a number too
large for a float is a message, and a value past what a real instrument has is a warning.
The oracles are the units' definitions written out here (2 pi rad a cycle, pi/180 a degree,
1e-6 a ppm)."""

from __future__ import annotations

import math

import pytest
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.config import read_profile
from oscbudget.config.units import UnitProblem, to_si

TWO_PI = 2.0 * math.pi
DEG = math.pi / 180.0


@pytest.mark.parametrize("text, rad_s", [
    ("0.5 Hz", 0.5 * TWO_PI), ("500 mHz", 0.5 * TWO_PI), ("0.5 hertz", 0.5 * TWO_PI), ("1 GHz", 1e9 * TWO_PI),
    ("2 kHz", 2e3 * TWO_PI), ("1 MHz", 1e6 * TWO_PI), ("3000 rpm", 3000 * TWO_PI / 60), ("1 cycle/s", TWO_PI),
    ("1/s", 1.0), ("438.57 rad/s", 438.57), ("0.01 deg/h", 0.01 * DEG / 3600), ("10 deg/s", 10 * DEG),
])
def test_every_frequency_unit_is_cycles_in_an_angular_rate_field(text, rad_s):
    assert to_si(text, "angular_rate") == pytest.approx(rad_s, rel=1e-12)


def test_a_bandwidth_in_a_noise_density_is_not_cycles():
    """In 'deg/h/sqrt(Hz)' the Hz is a bandwidth: 60 deg/h/sqrt(Hz) = 1 deg/sqrt(h), no 2 pi."""
    assert to_si("60 deg/h/sqrt(Hz)", "angle_random_walk") == pytest.approx(to_si("1 deg/sqrt(h)", "angle_random_walk"))


@pytest.mark.parametrize("text, dimension, words", [
    ("20 arcsec", "dimensionless", "an angle"),      # a scale factor in arcsec
    ("1 deg", "dimensionless", "an angle"),
    ("3 mrad", "dimensionless", "an angle"),
    ("100 ppm", "angle", "ppm is a ratio"),         # a misalignment in ppm
    ("5 %", "angle", "percent is a ratio"),
    ("10 %/s", "angular_rate", "percent is a ratio"),
    ("1 cps", "angular_rate", "counts_per_second"),  # pint's counts per second, no unit of a gyro
    ("1 deg", "length", "dimensionless"),
    ("1 um/deg", "length", "an angle to the power -1"),
    ("0.4 N*m/rad^2", "stiffness", "an angle to the power -2"),
])
def test_an_angle_is_not_a_ratio_nor_a_ratio_an_angle(text, dimension, words):
    with pytest.raises(UnitProblem, match=words):
        to_si(text, dimension)


@pytest.mark.parametrize("text, dimension, si", [
    ("100 ppm", "dimensionless", 1e-4), ("5 %", "dimensionless", 0.05), ("1.3e-3", "dimensionless", 1.3e-3),
    ("20 arcsec", "angle", 20 * DEG / 3600), ("20 urad", "angle", 20e-6), ("1e-3", "angle", 1e-3),
    ("0.446 N*m/rad", "stiffness", 0.446), ("0.446 N*m", "stiffness", 0.446),
])
def test_the_right_kind_reads_as_before(text, dimension, si):
    assert to_si(text, dimension) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize("value", [10**400, "2**1024 um", "1e400 um", "9" * 400 + " um", "10**308 * 10 um"])
def test_a_number_too_large_for_a_float_is_a_message(value):
    with pytest.raises(UnitProblem, match="too large|non-finite|an exponent of"):
        to_si(value, "length")


@pytest.mark.parametrize("text, words", [
    ("9**9**9 Hz", "a power of a power"),          # pint raised 9 to 9**9 exactly: validate hung
    ("10**10**10 m", "a power of a power"),
    ("2**(9**9) m", "a power of a power"),
    ("3 m**1000", "an exponent of 1000"),
    ("3 m**x", "an exponent must be a number"),
])
def test_a_power_that_would_take_hours_is_refused_at_once(text, words):
    with pytest.raises(UnitProblem, match=words):
        to_si(text, "length")


@pytest.mark.parametrize("text, dimension", [
    ("300 ∞", "angular_rate"), ("300 rad/s ∞", "angular_rate"), ("300 rad/s ½", "angular_rate"),  # pint skipped them
    ("0.0001 m/m", "angle"), ("0.0001 dimensionless", "angle"), ("1e-4 s/s", "angle"),  # units that cancel
])
def test_what_pint_would_skip_or_cancel_is_refused(text, dimension):
    with pytest.raises(UnitProblem, match="no part of a number or a unit|cancel to a plain ratio"):
        to_si(text, dimension)


@pytest.mark.parametrize("text, dimension, si", [("100 ppm*rad", "angle", 1e-4), ("0.5 m/m", "dimensionless", 0.5),
                                                 ("1 °", "angle", DEG), ("3 µm", "length", 3e-6),
                                                 ("1 m^-2 * m^3", "length", 1.0), ("2e3", "length", 2e3)])
def test_what_is_an_angle_a_ratio_or_a_length_still_reads(text, dimension, si):
    assert to_si(text, dimension) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize("value, p", [(95, 95.0), ("95%", 95.0), ("95 %", 95.0), ("95 percent", 95.0), ("99.9%", 99.9),
                                      ("0.5%", 0.5), (1, 1.0)])
def test_a_percentile_is_in_per_cent(value, p):
    assert to_si(value, "percentile") == p


@pytest.mark.parametrize("value", [0.95, "0.95", 0.5])
def test_a_bare_percentile_below_one_is_refused_naming_both_readings(value):
    with pytest.raises(UnitProblem, match=r"in per cent.*write 95|write 50"):
        to_si(value, "percentile")


@pytest.mark.parametrize("value, c", [(0.9, 0.9), ("90%", 0.9), ("99.5 %", 0.995), ("0.95", 0.95)])
def test_a_confidence_is_a_fraction_or_a_per_cent(value, c):
    assert to_si(value, "fraction") == pytest.approx(c, rel=1e-15)


@pytest.mark.parametrize("value", [90, "90", 1])
def test_a_bare_confidence_of_one_or_more_is_refused(value):
    with pytest.raises(UnitProblem, match="a confidence is a fraction"):
        to_si(value, "fraction")


BASE = """\
name: units
gyro:
  preset: OG1
  {gyro}
motion:
  duration: 60 s
  segments:
    - {{until: 60 s, a_z: 1 g}}
ins:
  {ins}
run: {{samples: 20, seed: 1}}
{limits}
"""


def _read(tmp_path, gyro="mode: displacement", ins="model: single_axis", limits=""):
    f = tmp_path / "p.yaml"
    f.write_text(BASE.format(gyro=gyro, ins=ins, limits=limits))
    return read_profile(f)


def test_a_limit_at_95_per_cent_is_p95_and_its_confidence_90_per_cent_is_0_9(tmp_path):
    """The issue's case: `percentile: 95%` beside `confidence: 90%` read P0.95 and passed a
    design whose P95 was far over its limit."""
    prof, problems = _read(tmp_path, limits="limits:\n  - {metric: ins.position_error_peak, percentile: 95%, max: 1 m, "
                                            "confidence: 90%}")
    assert not problems, problems
    assert prof.limits[0].percentile == 95.0 and prof.limits[0].confidence == pytest.approx(0.9)


def test_a_limit_at_0_95_is_refused_with_its_line(tmp_path):
    _, problems = _read(tmp_path, limits="limits:\n  - {metric: ins.position_error_peak, percentile: 0.95, max: 1 m}")
    assert [(p.path, p.line) for p in problems] == [("limits[0].percentile", 13)]
    assert "write 95" in problems[0].message


def test_servo_bandwidth_in_millihertz_is_cycles(tmp_path):
    """`servo_bandwidth: 500 mHz` ran at 0.5 rad/s where `0.5 Hz` gave pi rad/s."""
    a, _ = _read(tmp_path, ins="servo_bandwidth: 500 mHz")
    b, _ = _read(tmp_path, ins="servo_bandwidth: 0.5 Hz")
    assert a.ins.servo_bandwidth == b.ins.servo_bandwidth == pytest.approx(math.pi, rel=1e-12)


@pytest.mark.parametrize("gyro, ins, key", [
    ("errors: {scale_factor: 20 arcsec}", "model: single_axis", "gyro.errors.scale_factor"),
    ("errors: {misalignment: 100 ppm}", "model: single_axis", "gyro.errors.misalignment"),
    ("mode: displacement", "accelerometer_scale_factor: 1 deg", "ins.accelerometer_scale_factor"),
    ("mode: displacement", "accelerometer_misalignment: 50 ppm", "ins.accelerometer_misalignment"),
    ("mode: displacement", "initial_tilt: 3 %", "ins.initial_tilt"),
])
def test_a_field_of_the_wrong_kind_is_refused_naming_the_key(tmp_path, gyro, ins, key):
    _, problems = _read(tmp_path, gyro=gyro, ins=ins)
    assert [p.path for p in problems] == [key], problems


@pytest.mark.parametrize("gyro, ins, key, words", [
    ("errors: {scale_factor: 50}", "model: single_axis", "gyro.errors.scale_factor", "write '50 ppm'"),
    ("errors: {bias: 1e6 deg/h}", "model: single_axis", "gyro.errors.bias", "above"),
    ("x_c: 3", "model: single_axis", "gyro.x_c", "a bare number is in SI units (m)"),
    ("mode: displacement", "earth_radius: 6371", "ins.earth_radius", "below"),
    ("mode: displacement", "accelerometer_bias: 0.5 g", "ins.accelerometer_bias", "above"),
    ("mode: displacement", "initial_tilt: {dist: normal, mean: 0 rad, sd: 1 deg}", "ins.initial_tilt",
     "0.1 % .. 99.9 % range"),
])
def test_a_value_past_what_a_real_instrument_has_runs_with_a_warning(tmp_path, gyro, ins, key, words):
    prof, problems = _read(tmp_path, gyro=gyro, ins=ins)
    assert not problems and prof is not None
    warned = [w for w in prof.warnings if w.startswith(key)]
    assert warned and words in warned[0], prof.warnings


def test_validate_prints_the_warning_and_the_example_profiles_have_none(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(BASE.format(gyro="errors: {scale_factor: 50}", ins="model: single_axis", limits=""))
    r = CliRunner().invoke(cli, ["validate", str(f)], catch_exceptions=False)
    assert r.exit_code == 0 and "warning: gyro.errors.scale_factor (line 4)" in r.stderr
    from pathlib import Path

    from oscbudget.config import load_profile
    for p in sorted((Path(__file__).resolve().parents[2] / "profiles").glob("*.yaml")):
        assert load_profile(p).warnings == (), p


@pytest.mark.parametrize("unit", ["um", "s", "min", "h", "deg/h", "deg/s", "rad/s", "Hz", "mHz", "kHz", "rpm", "arcsec",
                                  "urad", "deg", "ppm", "m/s", "kg", "g", "mg", "ug", "N*m/rad", "kg*m^2", "deg/sqrt(h)",
                                  "g^2/Hz", "ug/sqrt(Hz)", "m/s^2", "deg/h/sqrt(h)"])
def test_a_units_factor_read_once_gives_pints_own_bits(unit):
    """'x unit' is read as x times the unit's factor, found once per unit (a 35,000-segment
    profile read in 20 s, 2.8 s so): it must give pint's number to the bit, the oracle being
    pint's own reading of each text (units._read)."""
    import random

    from oscbudget.config import units

    rng = random.Random(unit)
    for dimension in units.DIMENSIONS:
        try:
            units._read(f"1 {unit}", dimension)
        except UnitProblem:
            continue
        for _ in range(50):
            x = rng.choice([rng.uniform(-1e3, 1e3), 10 ** rng.uniform(-12, 12), rng.randint(0, 10000)])
            text = f"{x!r} {unit}"
            base, turns = units._read(text, dimension)
            assert units._parse(text, dimension) == base * turns, (text, dimension)


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "nan rad", "inf deg"])
@pytest.mark.parametrize("dimension", ["angle", "dimensionless", "length"])
def test_a_quoted_non_finite_number_is_called_so(text, dimension):
    # 'nan' in quotes reached pint as a plain number and was refused as "units that cancel"
    with pytest.raises(UnitProblem, match="non-finite"):
        to_si(text, dimension)
