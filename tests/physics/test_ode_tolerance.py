"""run.ode_tolerance: the ODE tier's step chosen for an accuracy of the reading, judged
against a tight adaptive solution written out for scipy (helpers.ode_reference), against
each sample's own integration at a quarter of the step, and through the command line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from helpers import G0, gyro_spec, ode_reference, profile, run_one

from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.engine.ode import MAX_STEP_PHASE, STEP_PHASE
from oscbudget.errors import ProfileError
from oscbudget.montecarlo import tiers
from oscbudget.montecarlo.run import simulate
from oscbudget.montecarlo.tiers import resolve_step
from oscbudget.sampling import draw

ROOT = Path(__file__).resolve().parents[2]
SEGS = [{"until": 0.4, "a_z": G0, "a_x": 0.5 * G0}, {"until": 1.5, "a_z": 4 * G0, "a_y": -G0}]


def with_run(prof, **run):
    return dataclasses.replace(prof, run=dataclasses.replace(prof.run, **run))


def hard_case(preset, mode):
    """tests/physics/test_ode.py's hardest case: steps of 1 g -> 4 g with lateral force, z_c and axial
    vibration near omega, from rest."""
    g = gyro_spec(preset, mode, z_c=0.4e-6, damping_ratio=5e-3)
    vib = [{"axis": "z", "amplitude": 0.2 * G0, "frequency": 1.02 * g.spin_rate, "phase": 0.3}]
    return g, vib, with_run(profile(g, SEGS, vibration=vib, step=0.01), model="ode")


@pytest.mark.slow
@pytest.mark.parametrize("preset,mode", [("OG1", "displacement"), ("OG3", "rate")])
@pytest.mark.parametrize("tol", [1e-6, 1e-8, 1e-10])
def test_the_chosen_step_meets_the_tolerance_against_a_tight_adaptive_solution(preset, mode, tol):
    # The oracle: DOP853 at rtol 1e-13 (1e-11 where the tolerance is 1e-6 or 1e-8; the two
    # differ by 5e-10 of the peak here). The reading's error must be within the tolerance;
    # the step must not be needlessly short: its error is above 1/50 of the tolerance (a step
    # 0.6 of the chosen one would be 1/50 by h^8) unless it is the longest allowed; and the
    # error the pilot measured must be the true one within 30 %. The position error, which
    # the tolerance does not bound (the platform integrates the reading's cubic
    # interpolant), stays within 5 times it (2.2 times seen, OG1 at 1e-6).
    g, vib, prof = hard_case(preset, mode)
    chosen = resolve_step(with_run(prof, ode_tolerance=tol))
    res = run_one(chosen)
    W, S = ode_reference(g, SEGS, 1.5, res.histories.t, vib, rate_mode=mode == "rate",
                         rtol=1e-13 if tol < 1e-8 else 1e-11)
    err = np.max(np.abs(res.histories.w[0] - W)) / np.max(np.abs(W))
    assert err <= tol
    assert err >= tol / 50 or chosen.run.step_phase == MAX_STEP_PHASE
    assert chosen.run.step_error == pytest.approx(err, rel=0.3)
    assert np.max(np.abs(res.histories.position[0] - S)) <= 5 * tol * np.max(np.abs(S))


@pytest.mark.slow
def test_the_step_measured_on_the_first_samples_holds_for_the_others():
    # The shipped ODE profile (OG1 rate gyro turning through a 3 g pull-up for 40 s, x_c, z_c
    # and the damping dispersed): with ode_tolerance 1e-6, every one of 48 samples, not only
    # the 8 the step was measured on, reads within 1e-6 of its peak of the same sample
    # integrated at a quarter of the step (whose own error is 4^-8 of it). Here the fixed
    # step does not meet 1e-6 (4e-6 was measured): the chosen one is shorter.
    prof = with_run(load_profile(ROOT / "profiles" / "og1-turn-ode.yaml"), samples=48, ode_tolerance=1e-6)
    chosen = resolve_step(prof)
    samples = draw(prof, 0, 48)

    def error(phase):
        w, fine = (simulate(with_run(chosen, step_phase=ph), samples, histories=True, navigate=False).histories.w
                   for ph in (phase, phase / 4))
        return np.max(np.abs(w - fine), axis=1) / np.max(np.abs(fine), axis=1)

    assert np.max(error(chosen.run.step_phase)) <= 1e-6
    assert chosen.run.step_phase < STEP_PHASE and np.max(error(STEP_PHASE)) > 1e-6


def test_without_the_key_the_step_is_the_fixed_one_and_nothing_is_chosen(monkeypatch):
    # No pilot runs: the profile comes back as it was, and the kernel's step is STEP_PHASE.
    _, _, prof = hard_case("OG3", "rate")
    monkeypatch.setattr(tiers, "_pilot_reading", lambda *a: pytest.fail("a step was measured"))
    assert resolve_step(prof) is prof
    assert tiers.step_phase(prof) == STEP_PHASE
    analytic = with_run(prof, model="analytic", ode_tolerance=1e-6)
    assert resolve_step(analytic) is analytic


def test_a_tolerance_no_step_meets_is_refused_with_what_was_measured(monkeypatch):
    _, _, prof = hard_case("OG3", "rate")
    monkeypatch.setattr(tiers, "PILOT_TRIES", 1)
    with pytest.raises(ProfileError) as e:
        resolve_step(with_run(prof, ode_tolerance=1e-10))
    text = str(e.value)
    assert "run.ode_tolerance" in text and "1e-10 is not met" in text and "at 1.3 rad" in text


def _write(tmp_path, run_line, duration=None):
    src = (ROOT / "profiles" / "og1-turn-ode.yaml").read_text()
    (tmp_path / "og1-turn.csv").write_text((ROOT / "profiles" / "og1-turn.csv").read_text())
    text = src.replace("run: {samples: 256, seed: 3, model: ode, output_step: 0.5 s}", run_line)
    assert text != src
    if duration is not None:
        text = text.replace("duration: 40 s", f"duration: {duration}")
    path = tmp_path / "p.yaml"
    path.write_text(text)
    return path, text.splitlines().index(run_line.splitlines()[-1]) + 1


@pytest.mark.parametrize("value,expected", [("0", ">= 1e-11"), ("-1e-6", ">= 1e-11"), ("0.01", "<= 0.001"),
                                            ("tight", "expected dimensionless"), ("1e-6 s", "[time]")])
def test_a_bad_tolerance_is_refused_naming_the_key_and_its_line(tmp_path, value, expected):
    path, line = _write(tmp_path, f"run:\n  samples: 4\n  model: ode\n  ode_tolerance: {value}")
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    text = str(e.value)
    assert "run.ode_tolerance" in text and f"line {line}" in text and expected in text


@pytest.mark.slow
def test_through_the_command_line_the_step_is_chosen_once_and_the_numbers_do_not_depend_on_the_workers(tmp_path):
    # 12 samples of the shipped ODE profile with ode_tolerance 1e-6, in this process and on
    # 2 workers, and 1 sample: summary.json and the report say the step and its measured error; samples
    # 0 .. 11 are the same bit for bit on both, and sample 0 the same in the 1-sample run. The
    # mission is cut to its first 8 s (the pull-up's 3 g step at 5 s inside): the step's choice and
    # its independence of the workers do not need the rest, which took 4/5 of the test's time.
    path, _ = _write(tmp_path, "run: {samples: 12, seed: 3, model: ode, output_step: 0.5 s, ode_tolerance: 1e-6}",
                     duration="8 s")
    outs = {}
    for name, extra in (("one", []), ("two", ["--workers", "2", "--no-report"]), ("single", ["--samples", "1",
                                                                                          "--no-report"])):
        r = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / name), "-q", *extra])
        assert r.exit_code == 0, r.output
        outs[name] = tmp_path / name
    step = json.loads((outs["one"] / "summary.json").read_text())["ode_step"]
    assert step["tolerance"] == 1e-6 and step["pilot_samples"] == 8
    assert 0 < step["phase_rad"] <= MAX_STEP_PHASE and 0 < step["measured_error"] <= 1e-6
    html = (outs["one"] / "report.html").read_text()
    assert f"The step is {step['phase_rad']:.3g} rad of each sample" in html
    assert "run.ode_tolerance = 1e-06" in html
    assert json.loads((outs["two"] / "summary.json").read_text())["ode_step"] == step
    assert json.loads((outs["single"] / "summary.json").read_text())["ode_step"] == step
    a, b, c = (pd.read_parquet(outs[k] / "samples.parquet") for k in ("one", "two", "single"))
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(a.iloc[:1], c)


@pytest.mark.parametrize("run_line", ["run:\n  samples: 4\n  model: ode\n  ode_tolerance: 1e-10",
                                      "run: {samples: 4, model: ode, ode_tolerance: 1e-10}"])
def test_a_tolerance_no_step_meets_stops_the_command_before_anything_is_written(tmp_path, monkeypatch, run_line):
    # the refusal comes before the results folder is made: exit 2, the key (its line, in
    # block or inline form) and what was measured in the message, no traceback, and no folder
    monkeypatch.setattr(tiers, "PILOT_TRIES", 1)
    path, line = _write(tmp_path, run_line)
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["run", str(path), "-o", str(out), "-q"])
    assert r.exit_code == 2, r.output
    assert f"run.ode_tolerance (line {line}): 1e-10 is not met" in r.output and "Traceback" not in r.output
    assert not out.exists()


def test_a_tolerance_on_the_analytic_tier_is_warned_of(tmp_path):
    # the key is allowed there (--model ode may use it), but a run of the analytic tier says
    # that it does nothing; with --model ode it does not
    path, _ = _write(tmp_path, "run:\n  samples: 2\n  ode_tolerance: 1e-6")
    warned = "warning: run.ode_tolerance sets the ODE tier's step, and this run is of the analytic tier"
    r = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "a"), "-q", "--no-report"])
    assert r.exit_code == 0, r.output
    assert warned in r.output
    r = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "o"), "-q", "--no-report", "--model", "ode"])
    assert r.exit_code == 0, r.output
    assert warned not in r.output
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["ode_step"]["tolerance"] == 1e-6
