"""Growing a finished run (`run --resume --samples N`): samples M .. N - 1 added to the
chunks kept beside the results give, byte for byte, what one run of N samples gives."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from test_resume import Crashing

from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.montecarlo.chunks import FOLDER, ChunkStore
from oscbudget.montecarlo.run import run_budget, with_overrides

ROOT = Path(__file__).resolve().parents[2]


def _run(profile: Path, out: Path, samples: int, *more: str):
    return CliRunner().invoke(cli, ["run", str(profile), "-o", str(out), "--samples", str(samples), "--no-report",
                                    "-q", *more])


def _same_results(a: Path, b: Path) -> None:
    assert (a / "samples.parquet").read_bytes() == (b / "samples.parquet").read_bytes()
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for key in ("samples", "metrics", "budget", "sensitivity", "tier_agreement", "consistency", "limits"):
        assert sa.get(key) == sb.get(key), key


@pytest.mark.parametrize(("name", "first", "then"), [("og2-rate", 37, 90), ("og3-tuned", 50, 128),
                                                      ("transport-aided", 13, 30)])
def test_a_grown_run_is_a_single_run_byte_for_byte(tmp_path, name, first, then):
    # og3-tuned draws a Sobol' sequence (continued from row 50); transport-aided sums the
    # filter's consistency over samples (continued from sample 13)
    prof = ROOT / "profiles" / f"{name}.yaml"
    assert _run(prof, tmp_path / "grown", first).exit_code == 0
    assert (tmp_path / "grown" / FOLDER / "run.json").exists()  # the chunks stay with the results
    r = _run(prof, tmp_path / "grown", then, "--resume")
    assert r.exit_code == 0, r.output
    assert _run(prof, tmp_path / "single", then).exit_code == 0
    _same_results(tmp_path / "grown", tmp_path / "single")


def test_growth_computes_only_the_new_samples_and_survives_a_kill(tmp_path):
    prof = with_overrides(load_profile(ROOT / "profiles" / "og2-rate.yaml"), samples=45)
    store = ChunkStore(tmp_path / "out")
    run_budget(prof, chunk=20, store=store)  # chunks 0-20, 20-40, 40-45
    bigger = with_overrides(prof, samples=100)
    with pytest.raises(KeyboardInterrupt):  # killed after one new chunk
        run_budget(bigger, chunk=20, backend=Crashing(1), store=store, resume=True)
    counting = Crashing(10**9)
    grown = run_budget(bigger, chunk=20, backend=counting, store=store, resume=True)
    assert counting.computed == 2  # 65-85, 85-100: 45-65 was kept from the killed attempt
    assert store.held()[:3] == [(0, 20), (20, 40), (40, 45)]
    whole = run_budget(bigger, chunk=33)
    for k in whole.metrics:
        assert np.array_equal(whole.metrics[k], grown.metrics[k]), k


def test_a_run_is_not_shrunk_nor_grown_from_another_seed(tmp_path):
    prof = ROOT / "profiles" / "og2-rate.yaml"
    out = tmp_path / "out"
    assert _run(prof, out, 40).exit_code == 0
    before = (out / "samples.parquet").read_bytes()
    r = _run(prof, out, 30, "--resume")
    assert r.exit_code == 2 and "does not shrink it" in r.output
    r = _run(prof, out, 80, "--resume", "--seed", "5")
    assert r.exit_code == 2 and "another set-up (its seed differs)" in r.output
    assert (out / "samples.parquet").read_bytes() == before  # refused: the results as they were
    assert (out / FOLDER / "run.json").exists()


def test_the_chunks_gone_the_run_cannot_be_grown_and_says_so(tmp_path):
    import shutil

    prof = ROOT / "profiles" / "og2-rate.yaml"
    out = tmp_path / "out"
    assert _run(prof, out, 20).exit_code == 0
    shutil.rmtree(out / FOLDER)
    r = _run(prof, out, 40, "--resume")
    assert r.exit_code == 2 and "no partial run to resume" in r.output


def test_a_damaged_chunk_is_named_and_once_deleted_computed_again(tmp_path):
    # hostile: a chunk file cut short (a full disk elsewhere, a careless copy) under a finished run
    prof = ROOT / "profiles" / "og2-rate.yaml"
    assert _run(prof, tmp_path / "grown", 40).exit_code == 0
    before = (tmp_path / "grown" / "samples.parquet").read_bytes()
    (chunk,) = sorted((tmp_path / "grown" / FOLDER).glob("chunk-*.npz"))
    chunk.write_bytes(chunk.read_bytes()[:100])
    r = _run(prof, tmp_path / "grown", 70, "--resume")
    assert r.exit_code == 2 and f"the chunk file {chunk} is damaged" in r.output and "delete it" in r.output, r.output
    assert (tmp_path / "grown" / "samples.parquet").read_bytes() == before  # the results are untouched
    chunk.unlink()
    assert _run(prof, tmp_path / "grown", 70, "--resume").exit_code == 0
    assert _run(prof, tmp_path / "single", 70).exit_code == 0
    _same_results(tmp_path / "grown", tmp_path / "single")
