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

ROOT = Path(__file__).resolve().parents[2]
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


# --- what a careless or hostile user of the API tried (each case once found broken or checked)

def _limit(max_="2 km", percentile=95):
    return [{"metric": "ins.position_error_peak", "percentile": percentile, "max": max_}]


def test_a_checkpointed_run_refuses_columns_another_run_replaced(tmp_path):
    first = oscbudget.run(OG1, samples=12, seed=1, checkpoint=tmp_path / "ck")
    own = first.samples.copy()
    oscbudget.run(OG1, samples=12, seed=2, checkpoint=tmp_path / "ck")  # the same folder, another seed
    with pytest.raises(oscbudget.ResultsError, match="replaced or removed after it ran"):
        first.metrics  # noqa: B018
    assert first.samples.equals(own)  # made before: kept
    assert not own.equals(oscbudget.run(OG1, samples=12, seed=2).samples)


def test_a_checkpoint_another_process_holds_is_refused(tmp_path):
    import subprocess
    import sys

    folder = tmp_path / "busy"
    code = (f"from oscbudget.results.files import FolderLock; FolderLock({str(folder)!r}).acquire(); "
            "print('held', flush=True); import time; time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(oscbudget.ResultsError, match="in use by another oscbudget process"):
            oscbudget.run(OG1, samples=2, checkpoint=folder)
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()


def test_the_lock_is_reentrant_in_a_process_and_released_by_its_last_holder(tmp_path):
    import subprocess
    import sys

    from oscbudget.results.files import FolderLock

    folder = tmp_path / "f"
    probe = [sys.executable, "-c", f"from oscbudget.results.files import FolderLock; FolderLock({str(folder)!r}).acquire()"]
    outer = FolderLock(folder, reentrant=True).acquire()
    inner = FolderLock(folder).acquire()  # the command's lock, then its run's
    inner.release()
    assert subprocess.run(probe, capture_output=True).returncode != 0  # still held by outer
    outer.release()
    assert subprocess.run(probe, capture_output=True).returncode == 0
    plain = FolderLock(folder).acquire()  # taken without reentrant: a second taking is refused, here too
    with pytest.raises(BlockingIOError):
        FolderLock(folder).acquire()
    plain.release()


def test_the_gate_of_a_written_run_judges_its_own_samples(tmp_path):
    a = oscbudget.run(OG1, samples=50, seed=3)
    a.write(tmp_path / "g")
    oscbudget.run(OG1, samples=120, seed=9).write(tmp_path / "g")  # another run over it
    v = oscbudget.gate(a, _limit())
    assert v.limits[0].samples == 50
    assert v.limits[0].estimate == oscbudget.gate(oscbudget.run(OG1, samples=50, seed=3), _limit()).limits[0].estimate
    assert any("no longer holds this run" in w for w in v.warnings)
    assert "gate" not in json.loads((tmp_path / "g" / "summary.json").read_text())  # not recorded in another's


@pytest.mark.parametrize("tolerance", [float("nan"), float("inf"), -1, 100, "5", "five", None, True])
def test_a_tolerance_that_would_hide_a_regression_is_refused(tolerance, tmp_path):
    run = oscbudget.run(OG1, samples=10, seed=1)
    run.write(tmp_path / "base")
    with pytest.raises(oscbudget.RunError, match="tolerance"):
        oscbudget.gate(run, _limit(), baseline=tmp_path / "base", tolerance=tolerance)


def test_a_tolerance_as_a_per_cent_or_a_fraction():
    assert oscbudget.api.tolerance_of("5%") == oscbudget.api.tolerance_of(0.05) == 0.05
    assert oscbudget.api.tolerance_of("0.05") == 0.05 and oscbudget.api.tolerance_of(5) == 5.0  # 500 % as a number


def test_a_run_grown_until_decided_is_gated_on_the_limits_it_judged():
    limits = [{"metric": "ins.position_error_peak", "percentile": 50, "max": "100 km"}]
    run = oscbudget.run(ROOT / "profiles" / "fighter-climb.yaml", samples=20, until_decided=True, limits=limits,
                        max_samples=80)
    v = oscbudget.gate(run)
    assert [(lim.percentile, lim.max) for lim in v.limits] == [(50.0, 100e3)]  # not the profile's own P95 <= 2 km
    share, c = run.sequential["share"], oscbudget.api._limits(limits, None)[0][0].confidence
    assert share < 1 and v.limits[0].confidence == pytest.approx(1 - (1 - c) * share, rel=1e-12)  # its look's share


def test_editing_the_summary_changes_nothing_the_run_writes(tmp_path):
    run = oscbudget.run(OG1, samples=6, seed=1)
    p95 = run.summary["metrics"]["ins.position_error_peak"]["p95"]
    run.summary["metrics"]["ins.position_error_peak"]["p95"] = -1.0
    run.summary["hacked"] = True
    run.write(tmp_path / "w")
    written = json.loads((tmp_path / "w" / "summary.json").read_text())
    assert "hacked" not in written and written["metrics"]["ins.position_error_peak"]["p95"] == p95


def test_arguments_run_would_ignore_are_refused():
    with pytest.raises(oscbudget.RunError, match="gate\\(run, limits\\)"):
        oscbudget.run(OG1, samples=5, limits="no-such-file.yaml")
    with pytest.raises(oscbudget.RunError, match="give checkpoint"):
        oscbudget.run(OG1, samples=5, resume=True)
    with pytest.raises(oscbudget.RunError, match="scheduler"):
        oscbudget.run(OG1, samples=5, scheduler=123)


def test_a_report_into_a_folder_emptied_since_writes_the_results_again(tmp_path):
    run = oscbudget.run(OG1, samples=4, seed=1)
    run.write(tmp_path / "r")
    shutil.rmtree(tmp_path / "r")
    html, pdf = run.report()
    assert html.is_file() and pdf.is_file() and (tmp_path / "r" / "samples.parquet").is_file()


def test_profile_text_that_is_empty_or_cr_only_is_read_as_text():
    with pytest.raises(oscbudget.ProfileError, match="empty"):
        oscbudget.load_profile("")
    with pytest.raises(oscbudget.ProfileError, match="empty"):
        oscbudget.load_profile("   ")
    text = OG1.read_text()
    assert oscbudget.load_profile(text.replace("\n", "\r")).gyro == oscbudget.load_profile(OG1).gyro
    with pytest.raises(TypeError, match="expected a path or the YAML text"):
        oscbudget.load_profile(text.encode())


def test_limits_in_any_form_a_user_would_give():
    from oscbudget.config.schema import Limit

    run = oscbudget.run(OG1, samples=20, seed=1)
    (one,) = oscbudget.api._limits(_limit(), None)[0]
    assert isinstance(one, Limit) and one.max == 2000.0
    as_text = "limits:\n  - {metric: ins.position_error_peak, percentile: 95, max: 2 km}\n"
    for given in (one, [one], (one,), _limit()[0], as_text, [one, _limit("3 km")[0]]):
        assert oscbudget.gate(run, given).limits[0].max == 2000.0, given
    with pytest.raises(oscbudget.ProfileError, match=r"limits\[1\]: expected a mapping"):
        oscbudget.gate(run, [one, "P95 < 2 km"])
    with pytest.raises(oscbudget.ProfileError, match=r"limits\[1\]\.percentile"):
        oscbudget.gate(run, [_limit()[0], {"metric": "ins.position_error_peak", "percentile": 0.95, "max": "2 km"}])
    with pytest.raises(TypeError, match="expected a Run or a results folder"):
        oscbudget.gate(run.profile, _limit())


def test_a_checkpoint_that_cannot_be_written_is_refused_before_the_run(tmp_path, monkeypatch):
    import errno
    import tempfile

    from oscbudget.results import folder

    (tmp_path / "ro").mkdir()

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(folder.tempfile, "TemporaryFile", read_only)
    with pytest.raises(oscbudget.ResultsError, match="cannot be written \\(Read-only file system\\)"):
        oscbudget.run(OG1, samples=2, checkpoint=tmp_path / "ro")
    monkeypatch.setattr(folder.tempfile, "TemporaryFile", tempfile.TemporaryFile)
    assert list((tmp_path / "ro").iterdir()) == []
