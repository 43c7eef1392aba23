"""Streaming: a run holds one chunk or one column at a time, never the whole run, and its
sums over samples do not depend on how it was cut into chunks."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np

from oscbudget.analyses.stats import OrderedSum
from oscbudget.config import load_profile
from oscbudget.montecarlo.run import run_budget, with_overrides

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


_MEASURE = """
import gc, json, sys, tracemalloc
from pathlib import Path
from oscbudget.results import write
from oscbudget.montecarlo.run import run_budget, with_overrides
from oscbudget.montecarlo.chunks import ChunkStore
from oscbudget.config import load_profile
write.ROW_GROUP = 2000
tmp = Path(sys.argv[1])
base = load_profile(tmp / "p.yaml")
peaks = {}
for n in (500, 12_000, 32_000):  # the first warms the caches and kernels up
    out = tmp / f"n{n}"
    r = run_budget(with_overrides(base, samples=n), chunk=1000, store=ChunkStore(out))
    gc.collect()
    tracemalloc.start()
    write.write_results(r, out)
    peaks[n] = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert (out / ".chunks" / "run.json").exists()  # the chunks stay, for growing the run
print(json.dumps({"columns": 1 + len(r.inputs) + len(r.metrics), "peaks": peaks}))
"""


def test_writing_the_results_holds_a_few_columns_not_the_run(tmp_path):
    # Python and numpy allocations (tracemalloc) while the results are written from the run's
    # chunks on disk, at 12,000 and 32,000 samples (both beyond the 10,000 the sensitivity
    # indices read, whose halves take about 27 MB there). Held whole, the run's 18 columns
    # would add 17 x 8 B per added sample; the bound allows 5. Measured in a plain
    # interpreter: under pytest's assertion-rewriting import hook, tracemalloc saw 3.8 MB more
    # at 32,000 samples than at 12,000 (and none with --assert=plain), which is not the writer's.
    (tmp_path / "p.yaml").write_text(PROFILE)
    r = subprocess.run([sys.executable, "-c", _MEASURE, str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    found = json.loads(r.stdout.strip().splitlines()[-1])
    peaks = {int(k): v for k, v in found["peaks"].items()}
    assert found["columns"] == 18
    assert peaks[32_000] - peaks[12_000] < 5 * 8 * 20_000, peaks


def _long(days: float):
    import dataclasses

    p = load_profile(Path(__file__).resolve().parents[2] / "profiles" / "og1-step.yaml")
    seg = p.motion.segments
    return dataclasses.replace(p, motion=dataclasses.replace(
        p.motion, duration=days * 86400.0, segments=(*seg[:-1], dataclasses.replace(seg[-1], until=days * 86400.0))))


def test_the_reports_traces_are_thinned_while_computed():
    """The report's traces of a 10-day mission at 1 s output (864,000 points) are computed at
    the traced times only: peak traced memory under 40 MB and within 1.5x of a 1-day mission's
    (at full resolution they took 80 bytes a sample-point, 7 GB), and the values at those
    times are the full-resolution run's (to 1e-9 of their peak: the tiers are exact at any
    output time, whatever the step)."""
    from oscbudget.montecarlo.run import simulate
    from oscbudget.navigation.flight import platform_sign
    from oscbudget.sampling import draw
    from oscbudget.studies.traces import TRACE_POINTS, traces

    peaks = {}
    for days in (1.0, 10.0):
        tracemalloc.start()
        tr = traces(_long(days))
        peaks[days] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert tr["t"].size <= TRACE_POINTS + 1 and tr["w"].shape == (100, tr["t"].size)
    assert peaks[10.0] < 40e6 and peaks[10.0] < 1.5 * peaks[1.0], peaks
    short = _long(0.05)  # 4,320 points: every 3rd is traced
    tr = traces(short)
    full = simulate(short, draw(short, 0, 100), histories=True).histories
    idx = np.searchsorted(full.t, tr["t"])
    assert np.allclose(full.t[idx], tr["t"])
    # the traced drift is in the standard's sign: the reading open loop, minus the platform's rate closed
    drift = -platform_sign(short.ins.closed) * full.w
    for key, h in (("w", drift), ("position", full.position), ("tilt", full.tilt)):
        assert np.max(np.abs(tr[key] - h[:, idx])) <= 1e-9 * np.max(np.abs(h)), key


def test_a_run_that_cannot_fit_says_so_before_the_monte_carlo(tmp_path, monkeypatch):
    """With the navigation layer one sample's histories grow with the mission: where one would
    not fit in memory the run stops before its first chunk, naming the need and the machine."""
    from oscbudget.errors import ProfileError
    from oscbudget.montecarlo import run

    prof = load_profile(Path(__file__).resolve().parents[2] / "profiles" / "transport-aided.yaml")
    monkeypatch.setattr(run, "memory_available", lambda: 1e6)  # a process that may take 1 MB
    called = []
    monkeypatch.setattr(run, "_run_chunk", lambda *a: called.append(a))
    import pytest

    with pytest.raises(ProfileError, match=r"one sample's navigation histories need .* GB \(3601 output steps\)"):
        run_budget(with_overrides(prof, samples=4))
    assert not called
