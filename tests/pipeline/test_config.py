"""Profiles: every example is valid; every bad one gives its key path, line and expectation."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from oscbudget.config import load_profile, read_profile
from oscbudget.config.units import UnitProblem, to_si
from oscbudget.errors import ProfileError

ROOT = Path(__file__).resolve().parents[2]
BAD = Path(__file__).resolve().parents[1] / "data" / "bad"
EXAMPLES = sorted((ROOT / "profiles").glob("*.yaml"))


def test_there_are_at_least_four_examples():
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_profiles_are_valid(path):
    profile = load_profile(path)
    assert profile.name and len(profile.sha256) == 64


@pytest.mark.parametrize("text,dimension,expected", [
    ("4 g", "acceleration", 4 * 9.80665),
    ("1 mg", "acceleration", 9.80665e-3),
    ("50 ug", "acceleration", 50e-6 * 9.80665),
    ("50 µg", "acceleration", 50e-6 * 9.80665),
    ("9.81 m/s^2", "acceleration", 9.81),
    ("70 Hz", "angular_rate", 70 * 2 * math.pi),
    ("4000 rpm", "angular_rate", 4000 * 2 * math.pi / 60),
    ("0.01 deg/h", "angular_rate", 0.01 * math.pi / 180 / 3600),
    ("438.57 rad/s", "angular_rate", 438.57),
    ("20 urad", "angle", 20e-6),
    ("1 arcsec", "angle", math.pi / 180 / 3600),
    ("30 deg", "angle", math.pi / 6),
    ("3 um", "length", 3e-6),
    ("6371 km", "length", 6.371e6),
    ("69.76e-6 kg*m^2", "inertia", 69.76e-6),
    ("0.446 N*m/rad", "stiffness", 0.446),
    ("10 min", "time", 600.0),
    ("20 ug/sqrt(Hz)", "acceleration_density", 20e-6 * 9.80665),
    ("2e-4 m/s^2/sqrt(Hz)", "acceleration_density", 2e-4),
    ("1e-6", "length", 1e-6),   # YAML 1.1 reads 1e-6 as a string; still SI
    (2.5, "time", 2.5),
])
def test_units_are_read_the_way_an_ins_engineer_writes_them(text, dimension, expected):
    assert to_si(text, dimension) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("text,dimension", [("4 g", "length"), ("3 kg", "length"), ("big", "time"),
                                            ("nan", "time"), ("inf s", "time"), (True, "time"),
                                            ("0.1 deg/sqrt(h)", "angular_rate")])
def test_wrong_units_are_errors(text, dimension):
    with pytest.raises(UnitProblem, match="expected"):
        to_si(text, dimension)


CASES = {
    "unknown_key.yaml": [("gyro.x_cc", 4, "did you mean 'x_c'")],
    "wrong_dimension.yaml": [("gyro.x_c", 4, "expected length"), ("motion.segments[0].a_z", 8, "expected acceleration")],
    "negative_inertia.yaml": [("gyro.A", 4, "must be > 0")],
    "b_plus_c_minus_a.yaml": [("gyro.A", 4, "B + C - A must be > 0")],
    "samples_zero.yaml": [("run.samples", 7, "whole number from 1")],
    "segment_order.yaml": [("motion.segments[1].until", 7, "not after it starts")],
    "duplicate_key.yaml": [("name", 2, "duplicate key")],
    "python_tag.yaml": [("name", 1, "not allowed")],
    "empty.yaml": [("<file>", 1, "empty")],
    "alias_bomb.yaml": [(None, None, "alias bomb")],
    "binary.yaml": [("<file>", None, "not UTF-8")],
    "nan_value.yaml": [("gyro.x_c", 2, "non-finite")],
    "csv_not_monotonic.yaml": [("motion.file (not_monotonic.csv)", 4, "increase strictly")],
    "csv_missing.yaml": [("motion.file", 3, "cannot read")],
    "csv_device.yaml": [("motion.file", 5, "is not a regular file")],
    "csv_twice.yaml": [("motion.file (twice.csv)", 1, "column a_z is given twice (columns 2 and 3)")],
    "csv_not_a_table.yaml": [("motion.file (secret.csv)", 1, "column 1 of the header is not a known column")],
    "huge_samples.yaml": [("run.samples", 4, "whole number")],
    "inertia_can_go_negative.yaml": [("gyro.A", 4, "lies at or below 0")],
    "dist_is_a_list.yaml": [("gyro.A.dist", 4, "unknown distribution"), ("limits[0].metric", 7, "unknown metric")],
    "psd_not_increasing.yaml": [("motion.vibration[0].psd[1][0]", 7, "increase strictly")],
    "psd_wrong_unit.yaml": [("motion.vibration[0].amplitude", 7, "a random vibration takes psd"),
                            ("motion.vibration[0].psd[0][1]", 8, "expected acceleration psd")],
    "aiding_not_on_grid.yaml": [("ins.aiding.position_fix.every", 9, "whole multiple of run.output_step"),
                                ("ins.aiding.velocity_fix.sigma", 10, "must be > 0")],
    "aiding_outage_backwards.yaml": [("ins.aiding.outages[0]", 11, "start must be before end"),
                                     ("ins.aiding.outages[1].end", 12, "required")],
    "two_axis_keys.yaml": [("ins.gyro_x_axis", 7, "only a two_axis platform"),
                           ("ins.accelerometer_noise", 8, "expected acceleration density"),
                           ("ins.aiding.positon_fix", 9, "did you mean 'position_fix'"),
                           ("run.output_step", 10, "at most 60 s")],
    "samples_not_a_number.yaml": [("run.samples", 6, "whole number")],
    "gyro_is_a_list.yaml": [("gyro", 2, "expected a mapping")],
    "spin_rate_wrong_dimension.yaml": [("gyro.spin_rate", 4, "expected angular rate")],
    "duration_is_a_length.yaml": [("motion.duration", 4, "expected time")],
    "infinite_sd.yaml": [("gyro.x_c.sd", 4, "non-finite")],
    "zero_inertia.yaml": [("gyro.B", 4, "must be > 0")],
    "sd_negative.yaml": [("gyro.x_c", 4, "sd must be >= 0")],
    "low_above_high.yaml": [("gyro.damping_ratio", 4, "low must be below high")],
    "gsd_below_one.yaml": [("gyro.x_c", 4, "gsd")],
    "damping_not_below_one.yaml": [("gyro.damping_ratio", 4, "must be < 1")],
    "output_step_too_long.yaml": [("run.output_step", 6, "longer than motion.duration")],
    "default_step_too_long.yaml": [("run.output_step", 6, "the default output step, 1 s, is longer")],
    "latitude_beyond_pole.yaml": [("ins.latitude", 6, "must be <= 90 deg, got")],
    "vibration_bad_axis_and_frequency.yaml": [("motion.vibration[0].axis", 7, "x, y, z"),
                                              ("motion.vibration[1].frequency", 8, "must be > 0")],
    "psd_one_point.yaml": [("motion.vibration[0].psd", 7, "pairs")],
    "segments_and_file.yaml": [("motion", 4, "exactly one of")],
    "top_level_list.yaml": [("<root>", 1, "expected a mapping")],
    "unknown_section.yaml": [("platform", 6, "unknown key")],
    "empty_name.yaml": [("name", 1, "non-empty string")],
    "limit_percentile_100.yaml": [("limits[0].percentile", 7, "must be <= 99.999")],
    "fix_sigma_zero.yaml": [("ins.aiding.position_fix.sigma", 8, "must be > 0")],
    "ins_model_unknown.yaml": [("ins.model", 6, "did you mean 'two_axis'")],
    "csv_no_time.yaml": [("motion.file (no_time.csv)", 1, "no 't' column")],
    "csv_not_a_number.yaml": [("motion.file (not_a_number.csv)", 3, "not a number")],
    "csv_nan.yaml": [("motion.file (nan_row.csv)", 3, "not finite")],
    "csv_empty.yaml": [("motion.file (empty.csv)", 1, "empty")],
    "csv_wrong_unit.yaml": [("motion.file (wrong_unit.csv)", 1, "expected acceleration")],
    "deep_nesting.yaml": [("gyro.x_c.mean", 2, "got a dict")],
    "loop_keys.yaml": [("ins.platform_loop", 7, "did you mean 'closed'"), ("ins.servo_bandwidth", 8, "expected angular rate")],
    "servo_on_open_loop.yaml": [("ins.servo_bandwidth", 8, "only a closed platform loop")],
    "servo_unstable.yaml": [("ins.servo_bandwidth", 7, "unstable at 31.42 rad/s")],
    "servo_negative.yaml": [("ins.servo_bandwidth", 7, "must be > 0")],
    "servo_distribution.yaml": [("ins.servo_bandwidth", 7, "a fixed value is needed here")],
    "rates_closed_loop.yaml": [("ins.platform_loop", 7, "set ins.platform_loop: open")],
    "many_problems.yaml": [("gyro.preset", 3, "did you mean 'OG3'"), ("gyro.mode", 4, "did you mean 'rate'"),
                           ("gyro.damping_ratio", 5, "sd must be >= 0"), ("motion.vibration[0].axis", 11, "x, y, z"),
                           ("run.seed", 12, "whole number"), ("run.design", 12, "random, sobol"),
                           ("limits[0].metric", 14, "did you mean 'ins.position_error_peak'")],
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_profiles_name_the_key_the_line_and_the_expectation(name):
    profile, problems = read_profile(BAD / name)
    assert profile is None
    for path, line, text in CASES[name]:
        hits = [p for p in problems if text in p.message and (path is None or p.path == path)]
        assert hits, f"{name}: no problem at {path} with {text!r} in {[str(p) for p in problems]}"
        if line is not None:
            assert hits[0].line == line
    if name == "many_problems.yaml":
        assert len(problems) == len(CASES[name])  # every problem at once, nothing cascading


def test_every_bad_file_is_covered():
    assert {p.name for p in BAD.glob("*.yaml")} == set(CASES)


def test_load_profile_raises_a_value_error_with_every_problem():
    with pytest.raises(ProfileError) as info:
        load_profile(BAD / "many_problems.yaml")
    assert isinstance(info.value, ValueError) and len(info.value.problems) == 7


def test_the_bad_input_corpus_is_large():
    assert len(list(BAD.glob("*.yaml"))) >= 40 and len(list(BAD.glob("*.csv"))) >= 5


def test_an_error_about_a_file_does_not_print_its_content():
    _, problems = read_profile(BAD / "csv_not_a_table.yaml")
    assert problems and not any("root" in str(p) for p in problems)
