"""Backends: the same numbers in this process, in worker processes and on a Dask cluster,
whatever the chunk size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from oscbudget.budget import run_budget, with_overrides
from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.execution import Dask, Processes

ROOT = Path(__file__).resolve().parent.parent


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
    # each map spawns its workers (a few seconds each): 2 workers on both profiles and another
    # chunk size, 4 workers on one
    two, four = Processes(2), Processes(4)
    same(ref["og2"], run_budget(profiles["og2"], backend=two, chunk=11))
    same(ref["aided"], run_budget(profiles["aided"], backend=two))
    same(ref["og2"], run_budget(profiles["og2"], backend=four))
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
    pd.testing.assert_frame_equal(pd.read_parquet(out["1"] / "samples.parquet"),
                                  pd.read_parquet(out["2"] / "samples.parquet"), check_exact=True)
    a, b = (json.loads((out[w] / "summary.json").read_text()) for w in ("1", "2"))
    for s in (a, b):  # what may differ: how long it took, and when
        s.pop("runtime_s"), s.pop("provenance")
    assert a == b
