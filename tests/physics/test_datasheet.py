"""The datasheet (oscbudget.studies.datasheet, `oscbudget datasheet`): each derived coefficient
against an independent solution."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import G0, gyro_spec, harmonic_balance_error, profile, run_one, step_reading

from oscbudget.cli import cli
from oscbudget.config.schema import RunSpec, ServoSpec
from oscbudget.sampling import SampleSet
from oscbudget.studies import datasheet

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.parametrize("loop", ["open", "closed", "proportional"])
def test_the_g_sensitive_drift_is_what_the_ode_tier_reads(loop):
    # OG1 in rate mode with only a z_c offset, in the steady state of a force across the spin
    # axis (a_x = 1 g, a_y = 0.5 g) and along it (a_z = 1 g): the ODE tier integrates eq. (2)
    # in full, nothing of the closed form; its reading (open loop) or the platform drift it
    # gives (servoed) at the end of 2 s, about X and about Y, is D f_X and D f_Y with the
    # datasheet's D = -m z_c / H_eff. Tolerance 2e-3 of D g: the demodulator's ripple and the
    # nonlinear terms are far below it.
    g = gyro_spec("OG1", "rate", x_c=0.0, z_c=5e-6)
    kind = "proportional" if loop == "proportional" else "type-2"
    prof = profile(g, [{"until": 2.0, "a_x": G0, "a_y": 0.5 * G0, "a_z": G0}], start="steady", step=0.1,
                   platform_loop="open" if loop == "open" else "closed", servo=ServoSpec(kind=kind))
    prof = dataclasses.replace(prof, run=RunSpec(samples=1, seed=0, model="ode", output_step=0.1, design="random", budget_samples=1000))
    w = run_one(prof).histories.w[0, -1]
    d = {c.key: c.values[0] for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}))}
    D = d["g_drift_x"]
    assert D == pytest.approx(-g.mass * g.z_c / ((g.B + g.C - g.A) * g.spin_rate), rel=1e-12)
    # the drift about X and about Y (W = X - i Y) of forces f_X and f_Y: open loop D f each;
    # servoed, the platform's direct coefficient P and cross coefficient Q, a drift about X of
    # P f_X - Q f_Y and about Y of Q f_X + P f_Y (a rotation, the loop being axisymmetric)
    # P, Q are stated as gyro drifts (IEEE Std 1431): the platform turns at minus them
    P, Q = (d["platform_g_drift"], d["platform_g_drift_cross"]) if loop != "open" else (D, 0.0)
    fx, fy = G0, 0.5 * G0
    w = -w if loop != "open" else w
    assert abs(w.real - (P * fx - Q * fy)) < 2e-3 * abs(D * G0)
    assert abs(-w.imag - (Q * fx + P * fy)) < 2e-3 * abs(D * G0)
    if loop == "proportional":  # the type-1 law does not hand the instrument's coefficient on unchanged
        assert abs(complex(P, Q)) < 0.9 * abs(D) and abs(Q) > 0.2 * abs(D)
    if loop == "closed":  # the type-2 servo's integrator hands it on whole, along the force
        assert P == pytest.approx(D, rel=1e-6) and abs(Q) < 1e-6 * abs(D)


def test_the_axial_step_peak_is_the_one_the_run_of_that_step_gives():
    # the coefficient is the peak of a 1 g a_z step from rest through the profile's loop: the
    # same run made by hand gives the same number (the x_c transient, nothing else)
    g = gyro_spec("OG3", "displacement")
    prof = profile(g, [{"until": 1.0, "a_z": 2 * G0}], step=0.1)
    c = {x.key: x for x in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}))}
    peak, duration = datasheet._axial_step(prof, SampleSet(index=np.arange(1), values={}), c["decay_time"].values)
    by_hand = profile(g, [{"until": duration, "a_z": G0}], step=duration / 20)
    assert c["axial_step_peak"].values[0] == pytest.approx(
        run_one(by_hand, histories=False).metrics["gyro.angle_error_peak"][0], rel=1e-9)
    # and the physics, apart from the kernel: the peak of the closed-form reading (eq. 6 over
    # the calibrated gain, through the demodulator, helpers.step_reading) on a 0.1 ms grid;
    # tolerance 1.5e-3, the kernel's peak search being good to PEAK_RTOL = 1e-3
    t = np.arange(0.0, duration, 1e-4)
    assert c["axial_step_peak"].values[0] == pytest.approx(np.max(np.abs(step_reading(g, G0, t))), rel=1.5e-3)
    assert c["decay_time"].values[0] == pytest.approx(np.log(20) / (g.damping_ratio * _p(g)), rel=1e-12)


def _p(g):
    return np.sqrt(g.stiffness / g.B + (g.C - g.A) * g.spin_rate**2 / g.B)


def test_the_command_prints_a_unit_on_every_line_and_writes_the_same_numbers(tmp_path):
    out = tmp_path / "sheet.json"
    r = CliRunner().invoke(cli, ["datasheet", str(ROOT / "profiles" / "og1-step.yaml"), "--samples", "40",
                                 "--json", str(out)])
    assert r.exit_code == 0, r.output
    sheet = json.loads(out.read_text())
    rows = sheet["coefficients"]
    assert sheet["samples"] == 40 and {"g_drift_x", "axial_step_peak", "scale_factor"} <= set(rows)
    for key, row in rows.items():
        line = next(x for x in r.output.splitlines() if x.startswith(key + " "))
        assert row["unit"] in line and f"{row['nominal']:.4g}" in line


def test_a_bad_profile_is_exit_2_with_its_problem(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ngyro: {preset: OG9}\n")
    r = CliRunner().invoke(cli, ["datasheet", str(bad)])
    assert r.exit_code == 2 and "gyro.preset" in r.output and "Traceback" not in r.output


def test_a_run_carries_its_datasheet_into_summary_and_both_reports(tmp_path):
    # the run's summary.json holds the datasheet `oscbudget datasheet` prints for the same
    # profile and sample count, and the HTML and PDF reports show it
    prof = ROOT / "profiles" / "og1-step.yaml"
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(tmp_path / "r"), "--samples", "24"])
    assert r.exit_code == 0, r.output
    ran = json.loads((tmp_path / "r" / "summary.json").read_text())["datasheet"]
    r = CliRunner().invoke(cli, ["datasheet", str(prof), "--samples", "24", "--json", str(tmp_path / "d.json")])
    assert r.exit_code == 0, r.output
    assert ran == json.loads((tmp_path / "d.json").read_text())
    html = (tmp_path / "r" / "report.html").read_text()
    assert "The gyro as its datasheet" in html and ran["coefficients"]["g_drift_x"]["label"] in html
    assert (tmp_path / "r" / "report.pdf").stat().st_size > 0


def test_one_sample_and_an_unwritable_json_are_handled(tmp_path):
    # N = 1: the percentiles are the one value, their intervals cannot be had (null in JSON)
    r = CliRunner().invoke(cli, ["datasheet", str(ROOT / "profiles" / "og1-step.yaml"), "--samples", "1",
                                 "--json", str(tmp_path / "one.json")])
    assert r.exit_code == 0, r.output
    row = json.loads((tmp_path / "one.json").read_text())["coefficients"]["g_drift_x"]
    assert row["p05"] == row["p50"] == row["p95"] and row["p95_ci"] == [None, None]
    r = CliRunner().invoke(cli, ["datasheet", str(ROOT / "profiles" / "og1-step.yaml"), "--samples", "2",
                                 "--json", str(tmp_path / "no" / "such" / "dir.json")])
    assert r.exit_code == 2 and "--json" in r.output and "Traceback" not in r.output


def test_a_loop_that_cannot_be_stable_is_a_profile_error_not_a_traceback(tmp_path):
    bad = tmp_path / "slow.yaml"
    text = (ROOT / "profiles" / "og1-turn-ode.yaml").read_text().replace("file: og1-turn.csv",
                                                                         "segments: [{until: 40 s, a_z: 1 g}]")
    bad.write_text(text.replace("  model: single_axis\n", "  model: single_axis\n  servo_bandwidth: 900 rad/s\n"))
    r = CliRunner().invoke(cli, ["datasheet", str(bad), "--samples", "4"])
    assert r.exit_code == 2 and "servo_bandwidth" in r.output and "Traceback" not in r.output


def test_the_rate_sweep_reads_as_harmonic_balance_predicts():
    # a tuned OG3 rate gyro on the datasheet's rate table: at each sweep rate the ODE tier's
    # error, scale-factor error + i cross-axis coupling, against harmonic balance (helpers)
    # within 0.5 % of its size (they agree to 0.16 % at every rate: the first harmonic's
    # truncation); and the nonlinearity against the least-squares line through the harmonic-
    # balance readings, within 3 %
    g = gyro_spec("OG3", "rate", tuned=True)
    prof = profile(g, [{"until": 10.0}], step=1.0)
    rows = {c.key: c.values[0] for c in datasheet.rate_response(prof, SampleSet(index=np.arange(1), values={}))}
    rates = datasheet.sweep_rates(prof)
    hb = np.array([1 + harmonic_balance_error(g, om) / (-1j * om) for om in rates])
    for j, want in enumerate(hb - 1):
        got = rows[f"scale_factor_error_{j + 1}"] + 1j * rows[f"cross_coupling_{j + 1}"]
        assert abs(got - want) <= 5e-3 * abs(want), (j, got, want)
    out = rates * hb.real
    assert 0.04 < rows["scale_factor_nonlinearity"] < 0.05  # 4.5 % of full scale at a swing of 0.06 rad
    slope = rates @ out / (rates @ rates)
    assert rows["scale_factor_nonlinearity"] == pytest.approx(np.max(np.abs(out - slope * rates)) / (slope * rates[-1]),
                                                              rel=0.03)
    assert datasheet.rate_response(dataclasses.replace(prof, gyro=gyro_spec("OG3", "displacement")),
                                   SampleSet(index=np.arange(1), values={})) == []


@pytest.mark.slow
@pytest.mark.parametrize("case", ["axial-open", "lateral-open", "axial-closed"])
def test_vibration_rectification_is_the_steady_reading_the_ode_tier_gives(case):
    # a sine at the rectifying frequency (axial at omega, lateral at 2 omega) of 0.05 g: the ODE
    # tier, which integrates eq. (2) and the demodulator apart from the closed form, reads a
    # steady error once the start's transient has gone (rate mode, zeta p = 0.57 /s: 40 s is 23
    # time constants); its magnitude over the amplitude against the datasheet's coefficient.
    # Tolerance 2 %: the reading keeps the line's ripple at 2 omega that the low-pass passes
    axis, loop = case.split("-")
    axis = "z" if axis == "axial" else "x"
    g = gyro_spec("OG1", "rate", z_c=2e-6)
    k = 1.0 if axis == "z" else 2.0
    amp = 0.05 * G0
    prof = profile(g, [{"until": 40.0, "a_z": G0}], start="rest", step=0.5, platform_loop=loop,
                   vibration=[{"axis": axis, "amplitude": amp, "frequency": k * g.spin_rate}])
    d = {c.key: c for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}))}
    coef = d["rectification_axial" if axis == "z" else "rectification_lateral"].values[0]
    ode = dataclasses.replace(prof, run=RunSpec(samples=1, seed=0, model="ode", output_step=0.5, design="random", budget_samples=1000))
    w = run_one(ode).histories.w[0]
    tail = w[-20:]  # the last 10 s
    assert np.std(np.abs(tail)) < 0.02 * np.mean(np.abs(tail))  # steady: rectified
    assert np.mean(np.abs(tail)) == pytest.approx(coef * amp, rel=0.02)


@pytest.mark.parametrize("duration", ["1 s", "2 s", "10 s"])
def test_a_mission_too_short_for_an_allan_deviation_says_so(tmp_path, duration):
    """The Allan deviation of a one-step mission raised ZeroDivisionError (exit 4) in the
    datasheet and after a run; two steps gave a 'bias instability' read from one point."""
    from click.testing import CliRunner

    from oscbudget.cli import cli

    f = tmp_path / "short.yaml"
    f.write_text(f"name: short\ngyro:\n  preset: OG1\n  errors: {{bias: 0.01 deg/h, arw: 0.002 deg/sqrt(h)}}\n"
                 f"motion:\n  duration: {duration}\n  segments:\n    - {{until: {duration}, a_z: 1 g}}\n"
                 "run: {samples: 5, output_step: 1 s}\n")
    r = CliRunner().invoke(cli, ["datasheet", str(f)], catch_exceptions=False)
    assert r.exit_code == 0 and "no Allan deviation: the mission's" in r.output and "too few" in r.output, r.output
    r = CliRunner().invoke(cli, ["run", str(f), "-o", str(tmp_path / "res"), "-q"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
