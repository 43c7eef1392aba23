"""A temperature change must leave the gyro a gyro: damping c (1 + k_d dT) > 0, hinge
stiffness k (1 + k_s dT) > 0 and the rotor underdamped, p(T)^2 = p^2 + (k / B) k_s dT above
(zeta p (1 + k_d dT))^2, wherever the mission's dT goes (gyro.checks.temperature_limits).
Before the check, a -500 K step with +0.24 %/K ran to a finite but meaningless number (a
rotor with negative damping) and 1e6 K with -2.5e-4 /K stopped on a non-finite metric
without naming the key. Each boundary here is computed by hand from the profile's numbers,
and the test puts the mission just inside it and just past it (1 % either side)."""

from __future__ import annotations

import math

import pytest
from click.testing import CliRunner

from oscbudget.api import OscBudgetWarning, load_profile, run
from oscbudget.cli import cli
from oscbudget.config.presets import PRESETS
from oscbudget.errors import ProfileError

_PROFILE = """
name: limits
gyro: {preset: OG3, mode: rate, z_c: 0.3 um, damping_ratio: %(zeta)s, temperature_coefficients: {%(tc)s}}
motion:
  duration: 4 s
  segments: [{until: 4 s, a_x: 1 g}]
%(temperature)s
run: {samples: 4, output_step: 0.5 s}
ins: {platform_loop: open}
"""


def _write(tmp_path, tc, temperature, zeta="1.3e-3", csv=None):
    if csv is not None:
        (tmp_path / "m.csv").write_text(csv)
    p = tmp_path / "p.yaml"
    p.write_text(_PROFILE % {"tc": tc, "temperature": temperature, "zeta": zeta})
    return p


def _step(dT):
    return f"  temperature: [{{until: 4 s, dT: {dT!r} K}}]"


def _refused(path):
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    return e.value


# (coefficients, the dT where the condition reaches zero, by hand, the key, the words)
_BOUNDS = [
    # 1 + k_d dT = 0 at dT = -1 / 0.0024
    ("damping: 0.24 %/K", -1 / 0.0024, "damping", "the damping c (1 + k_d dT) must stay > 0"),
    # 1 + k_s dT = 0 at dT = 1 / 2.5e-4 (OG3's p^2 = (k + (C - A) omega^2) / B stays positive there)
    ("stiffness: -2.5e-4 /K", 1 / 2.5e-4, "stiffness", "the hinge stiffness k (1 + k_s dT) must stay > 0"),
]


@pytest.mark.parametrize("tc, edge, key, words", _BOUNDS)
def test_a_coefficient_is_refused_just_past_its_edge_and_taken_just_inside(tmp_path, tc, edge, key, words):
    load_profile(_write(tmp_path, tc, _step(0.99 * edge)))
    err = _refused(_write(tmp_path, tc, _step(1.01 * edge)))
    problem = next(p for p in err.problems if p.path == f"gyro.temperature_coefficients.{key}")
    assert words in problem.message and "at the nominal values" in problem.message
    assert problem.line == 3  # the coefficients' line of the profile


def test_a_rotor_damped_past_critical_by_the_heat_is_refused(tmp_path):
    # zeta = 0.5 at calibration, k_d = 1 %/K: zeta p (1 + k_d dT) = p at 1 + k_d dT = 2, dT = 100 K
    tc = "damping: 1 %/K"
    load_profile(_write(tmp_path, tc, _step(99.0), zeta="0.5"))
    err = _refused(_write(tmp_path, tc, _step(101.0), zeta="0.5"))
    assert "underdamped" in str(err) and "gyro.temperature_coefficients.damping" in str(err)


def test_the_stiffness_that_lets_the_rotor_fall_below_its_damping_is_named(tmp_path):
    # the rotor's own frequency falls to its calibration's damping, p(T)^2 = (zeta p)^2, at
    # (k / B) k_s dT = -(1 - zeta^2) p^2: with zeta = 0.9 that comes before k itself reaches zero
    g = PRESETS["OG3"]
    A, B, C, k, w = (g[x] for x in ("A", "B", "C", "stiffness", "spin_rate"))
    p2 = (k + (C - A) * w**2) / B
    ks = -2.5e-4
    edge = -(1 - 0.9**2) * p2 / (k / B * ks)
    assert edge < 1 / -ks  # the underdamped edge comes first here
    load_profile(_write(tmp_path, f"stiffness: {ks} /K", _step(0.99 * edge), zeta="0.9"))
    err = _refused(_write(tmp_path, f"stiffness: {ks} /K", _step(1.01 * edge), zeta="0.9"))
    assert "underdamped" in str(err) and "gyro.temperature_coefficients.stiffness" in str(err)


def test_the_csv_columns_range_is_checked_too(tmp_path):
    edge = -1 / 0.0024
    csv = "t [s],a_x [g],dT [K]\n0,1,0\n2,1,%r\n4,1,0\n"
    text = "  file: m.csv"
    path = _write(tmp_path, "damping: 0.24 %/K", text, csv=csv % (0.99 * edge))
    path.write_text(path.read_text().replace("  segments: [{until: 4 s, a_x: 1 g}]\n", ""))
    load_profile(path)
    (tmp_path / "m.csv").write_text(csv % (1.01 * edge))
    assert "gyro.temperature_coefficients.damping" in str(_refused(path))


def test_a_drawn_coefficient_past_the_edge_stops_the_run_naming_its_sample_and_writes_nothing(tmp_path):
    # normal(0.24, 5) %/K at dT = -30 K: a draw below -1 / 30 = -3.33 %/K has P = 0.27 per
    # sample, so 64 samples hold one with certainty 1 - 0.73^64 > 1 - 1e-8
    path = _write(tmp_path, "damping: {dist: normal, mean: 0.24 %/K, sd: 5 %/K}", _step(-30.0))
    path.write_text(path.read_text().replace("samples: 4", "samples: 64"))
    prof = load_profile(path)  # the nominal is physical
    out = tmp_path / "out"
    with pytest.raises(ProfileError) as e, pytest.warns(OscBudgetWarning, match="outside what a real gyro"):
        run(prof, checkpoint=out)
    msg = str(e.value)
    assert "gyro.temperature_coefficients.damping" in msg and "sample" in msg and "bound the distribution" in msg
    assert next(p for p in e.value.problems).line == 3
    assert not (out / "summary.json").exists()
    # the command line: exit 2 with the key, and no folder at all
    r = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "cli"), "--no-report", "-q"])
    assert r.exit_code == 2 and "gyro.temperature_coefficients.damping" in r.output
    assert not (tmp_path / "cli").exists()


def test_the_check_leaves_a_physical_mission_alone(tmp_path):
    # 5 K with the coefficients is far inside every edge: taken, and run
    path = _write(tmp_path, "damping: 0.24 %/K, stiffness: -2.5e-4 /K", _step(5.0))
    r = run(load_profile(path))
    assert math.isfinite(float(r.metrics["gyro.rate_error_peak"].max()))
