"""Streaming: a run holds one chunk or one column at a time, never the whole run, and its
sums over samples do not depend on how it was cut into chunks."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np

from oscbudget import results
from oscbudget.budget import run_budget, with_overrides
from oscbudget.chunks import ChunkStore
from oscbudget.config import load_profile
from oscbudget.stats import OrderedSum

PROFILE = """\
name: streaming
gyro:
  preset: OG1
  mode: rate
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.3 um}
  damping_ratio: {dist: uniform, low: 1.0e-3, high: 1.6e-3}
motion:
  duration: 5 s
  segments:
    - {until: 5 s, a_z: 1 g}
ins:
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
run: {samples: 1000, seed: 1, output_step: 1 s}
"""


def test_an_ordered_sum_is_the_same_for_any_cut_of_the_samples():
    rows = np.random.default_rng(3).lognormal(0.0, 3.0, size=(10_007, 4))  # wide range: rounding shows
    totals = []
    for cut in (1, 7, 1000, 10_007):
        s = OrderedSum()
        for i in range(0, rows.shape[0], cut):
            s.add(rows[i:i + cut])
        totals.append(s.total)
    for t in totals[1:]:
        assert np.array_equal(t, totals[0])
    seq = np.zeros(4)
    for r in rows:  # one sample at a time, by definition
        seq = seq + r
    assert np.array_equal(totals[0], seq)
    np.testing.assert_allclose(totals[0], rows.sum(axis=0), rtol=1e-12)


def test_writing_the_results_holds_a_few_columns_not_the_run(tmp_path, monkeypatch):
    # Python and numpy allocations (tracemalloc) while the results are written from the run's
    # chunks on disk, at 8,000 and 32,000 samples. Held whole, the run's 17 columns would
    # add 17 x 8 B per added sample; the bound allows 5.
    monkeypatch.setattr(results, "ROW_GROUP", 2000)
    path = tmp_path / "p.yaml"
    path.write_text(PROFILE)
    base = load_profile(path)
    peaks = {}
    for n in (500, 8000, 32_000):  # the first warms the caches and kernels up
        out = tmp_path / f"n{n}"
        r = run_budget(with_overrides(base, samples=n), chunk=1000, store=ChunkStore(out))
        columns = 1 + len(r.inputs) + len(r.metrics)
        tracemalloc.start()
        results.write_results(r, out)
        peaks[n] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert not (Path(out) / ".chunks").exists()  # the chunks go when the results are in
    assert columns == 17
    assert peaks[32_000] - peaks[8000] < 5 * 8 * 24_000, peaks
