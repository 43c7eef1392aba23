"""oscbudget's Python interface (oscbudget.api): the README's notebook example runs as it
is written; a run in memory writes nothing and gives, once written, the samples.parquet
that `oscbudget run` writes for the same profile and seed; the gate judges a run in memory
as it judges its folder; bad arguments are refused with a message, not a traceback."""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import oscbudget
from oscbudget.cli import cli

ROOT = Path(__file__).resolve().parent.parent
OG1 = ROOT / "profiles" / "og1-step.yaml"


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.search(r"^## In Python\n+```python\n(.*?)^```", text, flags=re.S | re.M)
    assert found, "README.md has no ```python block after '## In Python'"
    return found.group(1)


def test_the_readmes_python_example_runs_as_written(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "profiles", tmp_path / "profiles")
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_readme_example(), "README.md", "exec"), {})  # noqa: S102 - the README's own code
    printed = out.getvalue().splitlines()
    assert printed[-1] == "True"  # the verdict: og1-step's P95 (about 180 m) is far inside 2 km
    p95 = float(printed[-2])
    summary = json.loads((tmp_path / "results" / "og1-step" / "summary.json").read_text())
    assert p95 == summary["metrics"]["ins.position_error_peak"]["p95"]
    written = pq.read_table(tmp_path / "results" / "og1-step" / "samples.parquet").to_pandas()
    assert float(np.percentile(written["ins.position_error_peak"], 95, method="linear")) == pytest.approx(p95,
                                                                                                    rel=0.05)
    for name in ("report.html", "report.pdf", "traces.npz", "profile.yaml"):
        assert (tmp_path / "results" / "og1-step" / name).is_file(), name


def test_a_run_in_memory_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = dict(os.environ)
    run = oscbudget.run(OG1, samples=8, seed=2)
    assert run.samples.shape[0] == 8 and run.budget["rows"] and run.datasheet and run.traces
    assert list(tmp_path.iterdir()) == [] and dict(os.environ) == before
    assert run.folder is None


def test_run_write_gives_the_samples_parquet_of_the_command(tmp_path):
    r = CliRunner().invoke(cli, ["run", str(OG1), "-o", str(tmp_path / "cli"), "--samples", "40", "--seed", "5",
                                 "--no-report", "-q"])
    assert r.exit_code == 0, r.output
    run = oscbudget.run(oscbudget.load_profile(OG1), samples=40, seed=5)
    run.write(tmp_path / "api")
    a, b = (pq.read_table(tmp_path / d / "samples.parquet") for d in ("cli", "api"))
    assert a.equals(b) and a.num_rows == 40
    assert run.samples.equals(a.to_pandas())  # Run.samples are the file's rows
    sa, sb = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("cli", "api"))
    for key in ("metrics", "budget", "datasheet", "sensitivity", "platform_loop", "samples", "seed"):
        assert sa[key] == sb[key], key
    assert set(sa) == set(run.summary)


def test_a_profile_as_text_is_the_profile_of_its_file(tmp_path, monkeypatch):
    text = OG1.read_text()
    from_text, from_file = oscbudget.load_profile(text), oscbudget.load_profile(OG1)
    assert from_text.sha256 == from_file.sha256 and from_text.gyro == from_file.gyro
    assert from_text.source == "<text>"
    with pytest.raises(oscbudget.ProfileError, match=r"gyro\.spin_rate \(line 3\)"):
        oscbudget.load_profile("name: x\ngyro:\n  spin_rate: fast\n")
    with pytest.raises(oscbudget.ProfileError, match="cannot read the profile"):
        oscbudget.load_profile(tmp_path / "nowhere.yaml")
    # a motion file named by a profile given as text is found in the current folder
    (tmp_path / "m.csv").write_text("t [s], a_x [g], a_y [g], a_z [g]\n0, 0, 0, 0\n10, 1, 0, 0\n")
    monkeypatch.chdir(tmp_path)
    prof = oscbudget.load_profile("name: csv\ngyro: {preset: OG1}\nmotion: {file: m.csv, duration: 10 s}\n")
    assert prof.motion.table is not None and prof.motion.duration == 10


def test_the_gate_judges_a_run_in_memory_as_it_judges_its_folder(tmp_path):
    limits = [{"metric": "ins.position_error_peak", "percentile": 95, "max": "150 m", "confidence": 0.9},
              {"metric": "gyro.decay_time", "percentile": 50, "max": "1 h"}]
    run = oscbudget.run(OG1, samples=60, seed=4)
    in_memory = oscbudget.gate(run, limits)
    run.write(tmp_path / "r")
    of_folder = oscbudget.gate(tmp_path / "r", limits)
    assert [v.estimate for v in in_memory.limits] == [v.estimate for v in of_folder.limits]
    assert [(v.lower, v.upper, v.verdict) for v in in_memory.limits] == \
        [(v.lower, v.upper, v.verdict) for v in of_folder.limits]
    assert in_memory.limits[1].verdict == "pass"
    # the verdict from the samples' own order statistics: P50 of the decay time far below 1 h
    assert in_memory.limits[1].estimate == pytest.approx(np.median(run.metrics["gyro.decay_time"]), rel=0.05)
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["gate"]["verdict"] == of_folder.verdict
    assert of_folder.exit_code == {"pass": 0, "fail": 1, "inconclusive": 3}[of_folder.verdict]
    assert of_folder.passed == (of_folder.verdict == "pass")


def test_limits_given_in_python_are_checked_as_a_profiles(tmp_path):
    run = oscbudget.run(OG1, samples=4, seed=1)
    with pytest.raises(oscbudget.ProfileError, match=r"limits\[0\]\.metric: unknown metric 'ins\.angle_error'"):
        oscbudget.gate(run, [{"metric": "ins.angle_error", "percentile": 95, "max": "1 mrad"}])
    with pytest.raises(oscbudget.ProfileError, match=r"limits\[0\]\.max"):
        oscbudget.gate(run, [{"metric": "ins.position_error_peak", "percentile": 95, "max": "2 furlongs/s"}])
    with pytest.raises(oscbudget.ResultsError, match="no limits to gate"):
        oscbudget.gate(run)  # og1-step has none


@pytest.mark.parametrize("kwargs, message", [
    ({"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "not both"),
    ({"max_samples": 100}, "max_samples caps until_decided"),
    ({"until_decided": True}, "until_decided judges limits"),
    ({"samples": 0}, "run.samples"),
    ({"samples": True}, "run.samples"),
    ({"seed": -1}, "run.seed"),
    ({"model": "exact"}, "run.model"),
    ({"workers": 0}, "workers"),
])
def test_arguments_that_cannot_run_are_refused(kwargs, message):
    with pytest.raises((oscbudget.RunError, oscbudget.ProfileError), match=message):
        oscbudget.run(OG1, **kwargs)


def test_one_sample_runs_and_is_written(tmp_path):
    run = oscbudget.run(OG1, samples=1, seed=9)
    assert run.samples.shape[0] == 1 and run.sensitivity is None
    run.write(tmp_path / "one")
    assert pq.read_table(tmp_path / "one" / "samples.parquet").num_rows == 1


def test_a_run_is_not_written_over_a_folder_that_is_not_oscbudgets(tmp_path):
    (tmp_path / "mine.txt").write_text("precious")
    run = oscbudget.run(OG1, samples=2, seed=1)
    with pytest.raises(oscbudget.ResultsError, match="not an oscbudget results folder"):
        run.write(tmp_path)
    with pytest.raises(oscbudget.ResultsError, match="not an oscbudget results folder"):
        oscbudget.run(OG1, samples=2, seed=1, checkpoint=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]
    with pytest.raises(ValueError, match="give the results folder"):
        run.report()


def test_progress_is_reported_by_stage():
    seen = []
    run = oscbudget.run(OG1, samples=10, seed=1, progress=lambda *a: seen.append(a))
    rows = run.budget["rows"]
    samples = [s for s in seen if s[0] == "samples"]
    budget = [s for s in seen if s[0] == "budget by contributor"]
    assert samples[-1] == ("samples", 10, 10) and [s[1] for s in samples] == sorted(s[1] for s in samples)
    assert budget and budget[-1][1] == budget[-1][2] == len(rows)  # a row per contributor


def test_the_public_names_are_the_documented_ones():
    assert {"load_profile", "run", "gate", "Run", "Verdict", "Profile"} <= set(oscbudget.__all__)
    importlib.import_module("oscbudget.gating")  # the module beside the function: oscbudget.gate stays the function
    assert callable(oscbudget.gate) and oscbudget.gate.__module__ == "oscbudget.api"
    for name in oscbudget.__all__:
        assert getattr(oscbudget, name) is not None, name
    with pytest.raises(AttributeError):
        oscbudget.no_such_thing  # noqa: B018
