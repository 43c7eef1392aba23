"""Resume: a run stopped at any moment finishes with --resume, recomputing nothing it had
finished, with the numbers of an uninterrupted run; a folder of another run is refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import held_run

from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.errors import ResultsError
from oscbudget.montecarlo.chunks import FOLDER, ChunkStore
from oscbudget.montecarlo.execution import InProcess
from oscbudget.montecarlo.run import run_budget, with_overrides

ROOT = Path(__file__).resolve().parents[2]
AIDED = ROOT / "profiles" / "transport-aided.yaml"


class Crashing(InProcess):
    """Computes `before` chunks, then dies as a kill would."""

    def __init__(self, before: int) -> None:
        self.before = before
        self.computed = 0

    def map(self, fn, shared, tasks):
        for t in tasks:
            if self.computed == self.before:
                raise KeyboardInterrupt
            self.computed += 1
            yield fn(shared, t)


@pytest.mark.parametrize(("name", "samples", "chunk"), [("og2-rate.yaml", 90, 20), ("transport-aided.yaml", 40, 10)])
def test_resume_computes_only_what_is_missing_and_matches_an_uninterrupted_run(tmp_path, name, samples, chunk):
    # the aided profile: the filter's consistency sums over samples go on across the resume
    prof = with_overrides(load_profile(ROOT / "profiles" / name), samples=samples)
    whole = run_budget(prof, chunk=chunk)
    store = ChunkStore(tmp_path / "out")
    with pytest.raises(KeyboardInterrupt):
        run_budget(prof, chunk=chunk, backend=Crashing(2), store=store)
    assert store.done() == 2
    counting = Crashing(10**9)
    again = run_budget(prof, chunk=999, backend=counting, store=store, resume=True)  # the run's chunk size wins
    assert counting.computed == -(-samples // chunk) - 2
    for k in whole.metrics:
        assert np.array_equal(whole.metrics[k], again.metrics[k]), k
    for k in whole.inputs:
        assert np.array_equal(whole.inputs[k], again.inputs[k]), k
    assert whole.consistency == again.consistency


def test_a_partial_run_of_another_set_up_is_refused(tmp_path):
    prof = with_overrides(load_profile(ROOT / "profiles" / "og2-rate.yaml"), samples=40)
    store = ChunkStore(tmp_path / "out")
    with pytest.raises(KeyboardInterrupt):
        run_budget(prof, chunk=20, backend=Crashing(1), store=store)
    with pytest.raises(ResultsError, match="another set-up .*seed"):
        run_budget(with_overrides(prof, seed=99), chunk=20, store=store, resume=True)
    with pytest.raises(ResultsError, match="no partial run"):
        run_budget(prof, store=ChunkStore(tmp_path / "empty"), resume=True)
    r = CliRunner().invoke(cli, ["run", str(ROOT / "profiles" / "og2-rate.yaml"), "-o", str(tmp_path / "out"),
                                 "--samples", "40", "--seed", "99", "--resume", "-q"])
    assert r.exit_code == 2 and "another set-up" in r.output
    assert (tmp_path / "out" / FOLDER).exists()  # the refused folder is left as it was


def _strip(summary: dict) -> dict:
    summary.pop("runtime_s"), summary.pop("provenance")
    return summary


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_results(tmp_path):
    # 2 worker processes cut the 40 samples into 8 chunks of 5; the run's whole process group
    # (the run and its workers) is killed once 2 chunks are on disk, as a power loss would: the
    # third is held (helpers.held_run), so the run waits on it while its other worker goes on,
    # however loaded the machine, and exactly 2 are on disk
    args = ["run", str(AIDED), "--samples", "40", "--no-report", "-q"]
    cut = tmp_path / "cut"
    proc = held_run([*args, "--workers", "2", "-o", cut], 10, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                    start_new_session=True)
    chunks = cut / FOLDER
    deadline = time.time() + 300
    while time.time() < deadline and len(list(chunks.glob("chunk-*.npz"))) < 2 and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(chunks.glob("chunk-*.npz"))
    assert len(done) == 2 and not (cut / "summary.json").exists()
    command = [sys.executable, "-m", "oscbudget", *args]
    r = subprocess.run([*command, "-o", str(cut), "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert len(list(chunks.glob("chunk-*.npz"))) == 8  # finished: its chunks stay beside it, to grow it
    whole = tmp_path / "whole"  # one process, its own chunk size (the 40 samples in one)
    assert subprocess.run([*command, "-o", str(whole)], capture_output=True, timeout=600).returncode == 0
    assert (cut / "samples.parquet").read_bytes() == (whole / "samples.parquet").read_bytes()
    a, b = (_strip(json.loads((d / "summary.json").read_text())) for d in (cut, whole))
    assert a == b  # (that the kept chunks are read, not recomputed, the API test counts)


def _run_until_a_chunk(out: Path):
    """Start og2-rate with 2 workers in a session of its own; return once its first chunk is on
    disk: (its command without --workers, the process). 80 samples are 8 chunks of 10; the
    second is held (helpers.held_run), so the run is then waiting on it while its other worker
    goes on, with exactly 1 chunk kept, however loaded the machine."""
    args = ["run", str(ROOT / "profiles" / "og2-rate.yaml"), "--samples", "80", "--no-report", "-q", "-o", str(out)]
    # SIGINT at its default, as at a terminal: a command started in the background by a shell
    # without job control (`cmd &` in a script, as a CI runner may start the suite) inherits
    # SIGINT ignored, and the run then rightly does not stop on it
    proc = held_run([*args, "--workers", "2"], 10, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                    start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 300
    while time.time() < deadline and not list((out / FOLDER).glob("chunk-*.npz")) and proc.poll() is None:
        time.sleep(0.02)
    return [sys.executable, "-m", "oscbudget", *args], proc


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path):
    # Ctrl-C at a terminal interrupts the whole foreground group: the run and its workers
    out = tmp_path / "out"
    args, proc = _run_until_a_chunk(out)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert len(list((out / FOLDER).glob("chunk-*.npz"))) == 1
    assert "1 finished chunks are kept" in err and "--resume" in err
    assert not (out / "summary.json").exists()
    r = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (out / "summary.json").exists() and (out / FOLDER / "run.json").exists()


def test_resume_refuses_a_run_whose_motion_file_has_changed(tmp_path):
    """The profile's hash covers the CSV it reads: interrupt a run, edit the CSV, resume: the
    resume is refused (exit 2) instead of mixing chunks of two missions; the summary names
    the file's own hash."""
    csv = tmp_path / "m.csv"
    csv.write_text("t [s],a_z [g]\n0,1\n5,1\n5.5,3\n20,3\n")
    prof = tmp_path / "p.yaml"
    prof.write_text("name: csv mission\ngyro: {preset: OG3, x_c: {dist: normal, mean: 3 um, sd: 1 um}}\n"
                    "motion:\n  duration: 20 s\n  file: m.csv\nrun: {samples: 40, output_step: 0.5 s}\n")
    first = load_profile(prof).sha256
    out = tmp_path / "out"
    store = ChunkStore(out)
    with pytest.raises(KeyboardInterrupt):
        run_budget(load_profile(prof), chunk=10, backend=Crashing(2), store=store)
    assert store.done() == 2
    csv.write_text("t [s],a_z [g]\n0,1\n5,1\n5.5,4\n20,4\n")
    assert load_profile(prof).sha256 != first
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--resume", "--no-report"])
    assert r.exit_code == 2 and "holds a run of another set-up (its sha256 differs)" in r.output, r.output
    assert store.done() == 2  # the old chunks are kept for the old CSV
    csv.write_text("t [s],a_z [g]\n0,1\n5,1\n5.5,3\n20,3\n")  # the same file again: the resume goes on
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--resume", "--no-report"])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["profile"]["sha256"] == first and list(summary["profile"]["files"]) == ["m.csv"]


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "to_group"), [(signal.SIGTERM, False), (signal.SIGHUP, True)])
def test_sigterm_and_sighup_stop_like_ctrl_c_and_leave_no_process(tmp_path, sig, to_group):
    """SIGTERM sent to the run alone (what `timeout` and most CI runners do) or SIGHUP to its
    whole group (a closed terminal): workers stopped, chunks kept, the resume hint, exit
    128 + signum, no traceback, and no process of the run's group left; the resume finishes."""
    out = tmp_path / "out"
    args, proc = _run_until_a_chunk(out)
    (os.killpg if to_group else os.kill)(proc.pid, sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and signal.Signals(sig).name in err
    assert len(list((out / FOLDER).glob("chunk-*.npz"))) == 1
    assert "1 finished chunks are kept" in err and "--resume" in err
    deadline = time.time() + 10
    while True:  # the workers and multiprocessing's resource tracker are gone with the run
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        assert time.time() < deadline, "a process of the run's group survived it"
        time.sleep(0.05)
    r = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("damage", ["not json {", "[1, 2]", '{"samples": "many", "chunk": 4}', ""])
def test_a_run_record_that_is_not_a_runs_is_refused_on_resume_and_kept(tmp_path, damage):
    """A .chunks/run.json that is not JSON gave a JSONDecodeError (exit 4) on --resume."""
    out = tmp_path / "res"
    prof = ROOT / "profiles" / "og2-rate.yaml"
    assert CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--samples", "8", "--no-report",
                                    "-q"]).exit_code == 0
    (out / FOLDER / "run.json").write_text(damage)
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--samples", "16", "--resume", "--no-report", "-q"],
                           catch_exceptions=False)
    assert r.exit_code == 2 and "run.json cannot be read" in r.stderr and "run without --resume" in r.stderr, r.output
    assert (out / FOLDER / "run.json").read_text() == damage  # nothing of it is touched
    assert json.loads((out / "summary.json").read_text())["samples"] == 8


@pytest.mark.parametrize("edit", [{"chunk": -5}, {"chunk": 0}, {"samples": 1e400}, {"samples": 2.5}, {"chunk": True}])
def test_a_run_record_with_counts_no_run_has_is_refused(tmp_path, edit):
    """chunk -5 resumed a 40-sample run as the 20 it held, exit 0; chunk 0 and samples
    Infinity were exit 4."""
    out = tmp_path / "res"
    prof = ROOT / "profiles" / "og2-rate.yaml"
    assert CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--samples", "8", "--no-report",
                                    "-q"]).exit_code == 0
    meta = out / FOLDER / "run.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), **edit}))
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--samples", "16", "--resume", "--no-report", "-q"],
                           catch_exceptions=False)
    assert r.exit_code == 2 and "run.json cannot be read" in r.stderr, r.output


@pytest.mark.parametrize("how", ["renamed", "copied"])
def test_a_chunk_file_under_another_name_is_refused(tmp_path, how):
    """A chunk renamed 0-40 gave a '40-sample' run of 20 rows; one copied to 20-40 repeated
    samples 0-19 as 20-39: a chunk holds its span and is checked against its name."""
    out = tmp_path / "res"
    prof = ROOT / "profiles" / "og2-rate.yaml"
    assert CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--samples", "8", "--no-report",
                                    "-q"]).exit_code == 0
    (chunk,) = (out / FOLDER).glob("chunk-*.npz")
    other = out / FOLDER / ("chunk-000000000000-000000000016.npz" if how == "renamed" else
                            "chunk-000000000008-000000000016.npz")
    if how == "renamed":
        chunk.rename(other)
    else:
        other.write_bytes(chunk.read_bytes())
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--samples", "16", "--resume", "--no-report", "-q"],
                           catch_exceptions=False)
    assert r.exit_code == 2 and "it was renamed or copied" in r.stderr and other.name in r.stderr, r.output


def test_a_signal_stops_a_run_at_once_while_a_compiled_loop_runs(tmp_path):
    """SIGTERM and SIGINT waited for a compiled loop to return (a year of random vibration: a
    sample's loop takes minutes; an ODE run at 1e7 rad/s never ended under `timeout`): the
    loops run on threads the main thread only waits on, and a run stopped by a signal exits
    without waiting for them."""
    f = tmp_path / "year.yaml"
    f.write_text("name: a year of random vibration\ngyro: {preset: OG1}\nmotion:\n  duration: 365 d\n  segments:\n"
                 "    - {until: 365 d, a_z: 1 g}\n  vibration:\n"
                 "    - {axis: z, type: random, psd: [[20 Hz, 0.002 g^2/Hz], [2000 Hz, 0.002 g^2/Hz]]}\n"
                 "run: {samples: 2, seed: 1, output_step: 60 s}\n")
    for sig in (signal.SIGTERM, signal.SIGINT):
        out = tmp_path / f"res-{sig}"
        proc = subprocess.Popen([sys.executable, "-c", "from oscbudget.cli import main; main()", "run", str(f), "-o",
                                 str(out), "--no-report", "-q"], stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 300
        while not (out / FOLDER / "run.json").exists():  # the loop over samples has begun
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.1)
        time.sleep(2.0)
        sent = time.monotonic()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 128 + sig and time.monotonic() - sent < 10, (proc.returncode, err)
        assert "finished chunks are kept" in err
