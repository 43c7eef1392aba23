"""Memory read from the process's own limits (ulimit -v, the cgroup), not the machine's
physical memory alone: a run that cannot fit is refused before its Monte Carlo with exit 2,
and the datasheet's Allan deviation is made a block of samples at a time, so its memory does
not grow with --samples. The oracles: the limits set here, and tracemalloc's count of what
numpy allocated."""

from __future__ import annotations

import resource
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

import oscbudget.montecarlo.memory as memory
from oscbudget.config import load_profile
from oscbudget.montecarlo.run import with_overrides
from oscbudget.sampling import draw
from oscbudget.studies.datasheet import allan_deviation

ROOT = Path(__file__).resolve().parents[2]


def test_the_least_of_the_machine_the_rlimits_and_the_cgroup(monkeypatch, tmp_path):
    monkeypatch.setattr(memory, "_machine", lambda: 24e9)
    monkeypatch.setattr(memory, "_cgroup", lambda: memory.UNKNOWN)
    monkeypatch.setattr(memory, "_mapped", lambda: 1e9)
    monkeypatch.setattr(resource, "getrlimit", lambda which: (4_000_000_000, resource.RLIM_INFINITY)
                        if which == resource.RLIMIT_AS else (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
    assert memory.available() == pytest.approx(3e9)  # ulimit -v 4 GB, 1 GB mapped already
    monkeypatch.setattr(memory, "_cgroup", lambda: 2e9)
    assert memory.available() == 2e9


@pytest.mark.parametrize("v2, v1, room", [
    (("max", "100"), None, memory.UNKNOWN),
    (("3000000000", "1000000000"), None, 2e9),
    (None, ("9223372036854771712", "5"), memory.UNKNOWN),  # v1's "no limit"
    (None, ("2000000000", "500000000"), 1.5e9),
])
def test_the_cgroup_limit_less_its_usage(monkeypatch, tmp_path, v2, v1, room):
    files = {}
    if v2:
        files["/sys/fs/cgroup/memory.max"], files["/sys/fs/cgroup/memory.current"] = v2
    if v1:
        files["/sys/fs/cgroup/memory/memory.limit_in_bytes"], files["/sys/fs/cgroup/memory/memory.usage_in_bytes"] = v1

    def read_text(self, *a, **kw):
        if str(self) in files:
            return files[str(self)]
        raise FileNotFoundError(str(self))

    monkeypatch.setattr(Path, "read_text", read_text)
    assert memory._cgroup() == room


def _run_limited(args, limit_bytes, cwd):
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    return subprocess.run([sys.executable, "-c", "from oscbudget.cli import main; main()", *map(str, args)],
                          cwd=cwd, capture_output=True, text=True, timeout=600, preexec_fn=limit, check=False)


@pytest.mark.slow
def test_a_year_long_two_axis_mission_under_ulimit_is_refused_before_the_monte_carlo(tmp_path):
    """One sample's histories of a year at 1 s are 6.3 GB: under a 3 GB address-space limit
    the run was an unforeseen MemoryError (exit 4) after the check read 24 GB of RAM."""
    f = tmp_path / "year.yaml"
    f.write_text("name: a year\ngyro: {preset: OG1}\nmotion:\n  duration: 365 d\n  segments:\n"
                 "    - {until: 365 d, a_z: 1 g}\nins: {model: two_axis, latitude: 45 deg}\n"
                 "run: {samples: 2, seed: 1, output_step: 1 s}\n")
    r = _run_limited(["run", f, "-o", tmp_path / "res", "--no-report", "-q"], 3 * 2**30, tmp_path)
    assert r.returncode == 2, r.stderr
    assert "one sample's navigation histories need 6.31 GB" in r.stderr and "ulimit -v" in r.stderr
    assert not (tmp_path / "res").exists()


def test_the_datasheets_allan_deviation_is_the_same_in_blocks_and_bounded(monkeypatch):
    """A run of 20,000 samples held every history at once (5.4 GB for og3-navigator). In
    blocks the numbers are those of one block, bit for bit, and numpy's peak allocation
    stays near one block's whatever the samples."""
    from oscbudget.montecarlo import run

    prof = with_overrides(load_profile(ROOT / "profiles" / "og3-navigator.yaml"), samples=12)
    samples = draw(prof, 0, 12)
    whole = allan_deviation(prof, samples)
    monkeypatch.setattr(run, "memory_available", lambda: 2 * 3 * 3601 * 800)  # room for about 3 samples
    peaks = []
    for n in (3, 12):
        tracemalloc.start()
        blocks = allan_deviation(prof, samples.slice(0, n))
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert blocks == whole
    assert peaks[1] < 1.5 * peaks[0], peaks  # four times the samples, not four times the memory
