"""The command line end to end: results files, exit codes, reproducibility, atomic output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.stats as sps
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.config.metrics import METRICS
from oscbudget.montecarlo.run import run_budget, with_overrides

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "profiles" / "og1-step.yaml"
BAD = Path(__file__).resolve().parents[1] / "data" / "bad"
DESIGN_METRICS = {"gyro.angle_error_peak", "gyro.decay_time", "ins.tilt_peak", "ins.velocity_error_peak",
                  "ins.position_error_peak", "ins.position_error_final"}


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_run_writes_summary_and_samples(tmp_path):
    out = tmp_path / "res"
    r = invoke("run", PROFILE, "-o", out, "--samples", 64, "--seed", 5)
    assert r.exit_code == 0, r.output
    assert "ins.position_error_peak" in r.output and "P95" in r.output
    summary = json.loads((out / "summary.json").read_text())
    for key in ("oscbudget_version", "profile", "seed", "samples", "model", "metrics"):
        assert key in summary
    assert summary["seed"] == 5 and summary["samples"] == 64 and summary["model"] == "analytic"
    assert summary["profile"]["sha256"] == load_profile(PROFILE).sha256
    assert DESIGN_METRICS <= set(summary["metrics"])
    m = summary["metrics"]["ins.position_error_peak"]
    for key in ("unit", "mean", "std", "min", "max", "p50", "p95", "p99", "p95_ci"):
        assert key in m
    assert m["unit"] == "m" and m["min"] <= m["p50"] <= m["p95"] <= m["p99"] <= m["max"]
    frame = pd.read_parquet(out / "samples.parquet")
    assert len(frame) == 64
    assert "input.gyro.x_c" in frame and set(summary["metrics"]) <= set(frame.columns)
    assert np.percentile(frame["ins.position_error_peak"], 95) == pytest.approx(m["p95"], rel=1e-12)
    assert set(summary["metrics"]) <= set(METRICS)


def test_same_seed_same_numbers_whatever_the_chunking():
    prof = with_overrides(load_profile(PROFILE), samples=50, seed=9)
    a = run_budget(prof, chunk=50)
    b = run_budget(prof, chunk=7)
    for k in a.metrics:
        assert np.array_equal(a.metrics[k], b.metrics[k]), k
    c = run_budget(with_overrides(prof, seed=10), chunk=50)
    assert not np.array_equal(a.metrics["ins.position_error_peak"], c.metrics["ins.position_error_peak"])


def test_validate_bad_profile_exits_2_with_key_and_line():
    r = invoke("validate", BAD / "wrong_dimension.yaml")
    assert r.exit_code == 2
    assert "gyro.x_c (line 4): expected length" in r.stderr and "Traceback" not in r.output


def test_run_on_a_bad_profile_writes_nothing(tmp_path):
    out = tmp_path / "never"
    r = invoke("run", BAD / "many_problems.yaml", "-o", out)
    assert r.exit_code == 2 and not out.exists()
    assert not list(tmp_path.iterdir())


def test_a_folder_that_is_not_results_is_never_replaced(tmp_path):
    (tmp_path / "mine.txt").write_text("precious")
    r = invoke("run", PROFILE, "-o", tmp_path, "--samples", 4)
    assert r.exit_code == 2 and "not an oscbudget results folder" in r.stderr
    assert (tmp_path / "mine.txt").read_text() == "precious" and len(list(tmp_path.iterdir())) == 1


def test_results_are_replaced_whole(tmp_path):
    out = tmp_path / "res"
    assert invoke("run", PROFILE, "-o", out, "--samples", 8, "-q").exit_code == 0
    assert invoke("run", PROFILE, "-o", out, "--samples", 16, "-q").exit_code == 0
    assert json.loads((out / "summary.json").read_text())["samples"] == 16
    assert len(pd.read_parquet(out / "samples.parquet")) == 16
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]  # no staging left behind


@pytest.mark.parametrize("args", [["--model", "stiff"], ["--scheduler", "tcp://127.0.0.1:8786"], ["--samples", "0"]])
def test_unavailable_or_bad_options_exit_2(args, tmp_path):
    r = CliRunner().invoke(cli, ["run", str(PROFILE), "-o", str(tmp_path / "x"), *args])
    assert r.exit_code == 2 and not (tmp_path / "x").exists()


def test_python_dash_m_and_help():
    r = subprocess.run([sys.executable, "-m", "oscbudget", "--help"], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "oscillogyro" in r.stdout
    for cmd in ("run", "validate", "paper"):
        assert cmd in r.stdout


def test_run_with_the_ode_tier_reports_the_tiers_agreement(tmp_path):
    out = tmp_path / "ode"
    r = CliRunner().invoke(cli, ["run", str(ROOT / "tests" / "data" / "rate_table.yaml"), "-o", str(out), "--samples", "16"])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "ode"
    assert summary["tier_agreement"] == {"compared": False,
                                         "reason": "the analytic tier takes no turn rates (rate_x, rate_y)"}
    # the example ODE profile, on its servoed platform: the tiers compared, and agreeing
    r = CliRunner().invoke(cli, ["run", str(ROOT / "profiles" / "og1-turn-ode.yaml"), "-o", str(tmp_path / "cl"),
                                 "--samples", "16", "--no-report"])
    assert r.exit_code == 0, r.output
    agreement = json.loads((tmp_path / "cl" / "summary.json").read_text())["tier_agreement"]
    assert agreement["compared"] and agreement["agree"], agreement
    r = CliRunner().invoke(cli, ["run", str(PROFILE), "-o", str(tmp_path / "step"), "--samples", "16",
                                 "--model", "ode"])
    assert r.exit_code == 0, r.output
    agreement = json.loads((tmp_path / "step" / "summary.json").read_text())["tier_agreement"]
    assert agreement["compared"] and agreement["agree"]
    assert set(agreement["metrics"]) == {"gyro.angle_error_peak", "ins.tilt_peak", "ins.velocity_error_peak",
                                         "ins.position_error_peak", "ins.position_error_final"}
    # the analytic tier refuses the turn rates with a message, not a traceback
    r = CliRunner().invoke(cli, ["run", str(ROOT / "tests" / "data" / "rate_table.yaml"), "-o", str(tmp_path / "a"),
                                 "--model", "analytic"])
    assert r.exit_code == 2 and "ODE tier only" in r.output and not (tmp_path / "a").exists()


def test_an_aided_two_axis_run_reports_the_filter(tmp_path):
    out = tmp_path / "aided"
    r = invoke("run", ROOT / "profiles" / "transport-aided.yaml", "-o", out, "--samples", 200)
    assert r.exit_code == 0, r.output
    assert "Kalman filter: mean NEES over 200 samples against 6 states: all epochs" in r.output
    assert "outage 1" in r.output and "per epoch inside its 95% bounds" in r.output
    assert r.output.rstrip().splitlines()[-2].endswith(": consistent")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ins_model"] == "two_axis"
    c = summary["consistency"]
    assert c["assessed"] and c["samples"] == 200 and c["dof"] == 6
    # the bounds of the mean NEES over 200 samples of 6 states: chi-square with 1200 degrees
    # of freedom over 200, at 2.5 % and 97.5 % (scipy here)
    assert c["nees_bounds"] == pytest.approx([sps.chi2.ppf(0.025, 1200) / 200, sps.chi2.ppf(0.975, 1200) / 200],
                                             rel=1e-12)
    names = set(summary["metrics"])
    assert {"nav.aided_position_error_peak", "nav.aided_position_error_final", "nav.nees_mean",
            "nav.aided_position_error_peak_north", "ins.position_error_peak_east"} <= names
    assert names <= set(METRICS)
    frame = pd.read_parquet(out / "samples.parquet")
    assert "input.ins.initial_tilt.east_channel" in frame
    m = summary["metrics"]
    assert m["nav.aided_position_error_peak"]["p95"] < m["ins.position_error_peak"]["p95"] / 20


@pytest.mark.parametrize("path", sorted(BAD.glob("*.yaml")), ids=lambda p: p.name)
def test_every_bad_profile_exits_2_with_a_message_and_writes_nothing(path, tmp_path):
    out = tmp_path / "res"
    r = CliRunner().invoke(cli, ["run", str(path), "-o", str(out), "-q"])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    problems = [line for line in r.output.splitlines()[1:] if line.strip()]
    assert problems and all("(line" in line or ":" in line for line in problems)
    assert not out.exists() and list(tmp_path.iterdir()) == []
