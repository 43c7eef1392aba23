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
import pandas as pd
import pytest
from click.testing import CliRunner

from oscbudget.budget import run_budget, with_overrides
from oscbudget.chunks import FOLDER, ChunkStore
from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.errors import ResultsError
from oscbudget.execution import InProcess

ROOT = Path(__file__).resolve().parent.parent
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
    # transport-aided's blocks hold ~350 samples (its gyro histories): 1400 samples are 4 chunks
    args = [sys.executable, "-m", "oscbudget", "run", str(AIDED), "--samples", "1400", "--no-report", "-q"]
    cut = tmp_path / "cut"
    proc = subprocess.Popen([*args, "-o", str(cut)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    chunks = cut / FOLDER
    deadline = time.time() + 300
    while time.time() < deadline and len(list(chunks.glob("chunk-*.npz"))) < 2 and proc.poll() is None:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(chunks.glob("chunk-*.npz"))
    assert 2 <= len(done) < 4 and not (cut / "summary.json").exists()
    r = subprocess.run([*args, "-o", str(cut), "--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert not chunks.exists()  # finished: the partial run is gone with the swap
    whole = tmp_path / "whole"
    assert subprocess.run([*args, "-o", str(whole)], capture_output=True, timeout=600).returncode == 0
    pd.testing.assert_frame_equal(pd.read_parquet(cut / "samples.parquet"), pd.read_parquet(whole / "samples.parquet"),
                                  check_exact=True)
    a, b = (_strip(json.loads((d / "summary.json").read_text())) for d in (cut, whole))
    assert a == b  # (that the kept chunks are read, not recomputed, the API test counts)
