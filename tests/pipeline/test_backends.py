"""Backends: the same numbers in this process, in worker processes and on a Dask cluster,
whatever the chunk size."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.errors import WorkerLost
from oscbudget.montecarlo.execution import Dask, Processes
from oscbudget.montecarlo.run import run_budget, with_overrides
from oscbudget.results import write

ROOT = Path(__file__).resolve().parents[2]


def same(a, b):
    assert a.metrics.keys() == b.metrics.keys() and a.inputs.keys() == b.inputs.keys()
    for k in a.metrics:
        assert np.array_equal(a.metrics[k], b.metrics[k]), k
    for k in a.inputs:
        assert np.array_equal(a.inputs[k], b.inputs[k]), k
    assert a.consistency == b.consistency


@pytest.fixture(scope="module")
def profiles():
    return {"og2": with_overrides(load_profile(ROOT / "profiles" / "og2-rate.yaml"), samples=120),
            "aided": with_overrides(load_profile(ROOT / "profiles" / "transport-aided.yaml"), samples=60)}


@pytest.mark.slow
def test_processes_and_dask_give_the_numbers_of_this_process(profiles):
    from distributed import Client, LocalCluster

    ref = {k: run_budget(p) for k, p in profiles.items()}
    for k, p in profiles.items():
        same(ref[k], run_budget(p, chunk=7))
    # each map spawns its workers (a few seconds each, the most of this test's time): 2 workers
    # on one profile at another chunk size, 4 on the other (more workers than the CI's cores)
    same(ref["og2"], run_budget(profiles["og2"], backend=Processes(2), chunk=11))
    same(ref["aided"], run_budget(profiles["aided"], backend=Processes(4)))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        backend = Dask(client=client)
        assert backend.workers == 2
        for k, p in profiles.items():
            same(ref[k], run_budget(p, backend=backend))


@pytest.mark.slow
def test_workers_on_the_command_line_change_nothing_in_the_results(tmp_path):
    out = {}
    for w in ("1", "2"):
        folder = tmp_path / f"w{w}"
        args = ["run", str(ROOT / "profiles" / "og1-step.yaml"), "-o", str(folder), "--samples", "80", "-q",
                "--no-report", "--workers", w]
        assert CliRunner().invoke(cli, args).exit_code == 0
        out[w] = folder
    # 2 workers cut the run into chunks of 10, 1 into one chunk: the same file, byte for byte
    assert (out["1"] / "samples.parquet").read_bytes() == (out["2"] / "samples.parquet").read_bytes()
    a, b = (json.loads((out[w] / "summary.json").read_text()) for w in ("1", "2"))
    for s in (a, b):  # what may differ: how long it took, and when
        s.pop("runtime_s"), s.pop("provenance")
    assert a == b


def test_samples_parquet_is_the_same_file_for_any_chunk_size(tmp_path, monkeypatch, profiles):
    # row groups of 50 rows, so that the 120 samples cross two row-group boundaries, neither
    # of them at a chunk's edge for chunks of 7, 11 or 120
    monkeypatch.setattr(write, "ROW_GROUP", 50)
    files = []
    for chunk in (7, 11, 120):
        out = tmp_path / f"c{chunk}"
        write.write_results(run_budget(profiles["og2"], chunk=chunk), out)
        files.append((out / "samples.parquet").read_bytes())
    assert files[0] == files[1] == files[2]
    meta = pq.ParquetFile(tmp_path / "c7" / "samples.parquet").metadata
    assert [meta.row_group(i).num_rows for i in range(meta.num_row_groups)] == [50, 50, 20]
    frame = pd.read_parquet(tmp_path / "c7" / "samples.parquet")
    ref = run_budget(profiles["og2"])
    assert np.array_equal(frame["sample"], np.arange(120))
    for k, v in ref.metrics.items():
        assert np.array_equal(frame[k], v), k
    for k, v in ref.inputs.items():
        assert np.array_equal(frame[f"input.{k}"], v), k


def _die_on_the_second_task(shared, task):
    if task == 1:
        os._exit(1)  # as a kill or the out-of-memory killer would end it
    return task


def test_a_worker_that_dies_is_reported_not_waited_for():
    with pytest.raises(WorkerLost, match="worker process died"):
        list(Processes(2).map(_die_on_the_second_task, None, [0, 1, 2, 3]))
