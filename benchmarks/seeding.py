"""The per-sample random streams: seeded in Python, as numpy does it one sample at a time,
against oscbudget.engine.seeding's compiled block; and what drawing costs of a run.

    python benchmarks/seeding.py [--samples 20000]

Prints, in one run on this machine:

* microseconds per stream for a sample's input uniforms (7 of them), a random vibration's
  uniforms (2 x 3 windows x 64 lines) and the navigation noise's Generator, each way, and
  the ratio (the numbers are checked equal as they are timed);
* for the analytic benchmark mission (benchmarks/analytic.py's profile) on 1 and 2 threads,
  and the fighter-climb profile: the share of a run that the inputs' drawing takes (the
  time of sampling.draw over the whole run_budget), which issue 18 bounds at 5 %.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import oscbudget  # noqa: F401 - first: under OSCBUDGET_PORTABLE_BITS=1 it pins the CPU paths before numpy loads

# isort: split
import numba
import numpy as np

from oscbudget.config import load_profile
from oscbudget.montecarlo.run import run_budget, with_overrides
from oscbudget.sampling import draw, streams

ROOT = Path(__file__).resolve().parent.parent


def _python(seed: int, index: np.ndarray, rest: tuple[int, ...], shape: tuple[int, ...]) -> np.ndarray:
    out = np.empty((index.size, *shape))
    for row, i in enumerate(index):
        out[row] = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(i), *rest))).random(shape)
    return out


def _timed(fn, *args) -> tuple[float, object]:
    t0 = time.perf_counter()
    r = fn(*args)
    return time.perf_counter() - t0, r


def streams_table(n: int) -> None:
    index = np.arange(n)
    print(f"{'stream':40s} {'python us':>10s} {'compiled us':>12s} {'ratio':>7s}")
    for label, rest, shape, fast in (
            ("inputs, 7 uniforms", (), (7,), lambda: streams.inputs(3, index, 7)),
            ("random vibration, 2 x 3 x 64 uniforms", (1, 0), (2, 3, 64),
             lambda: streams.random_vibration(3, index, 0, (2, 3, 64)))):
        m = max(1, n // 10)  # the Python loop on a tenth of the samples
        slow, want = _timed(_python, 3, index[:m], rest, shape)
        fast()  # the first call's page faults and cache load apart
        quick, got = _timed(fast)
        assert np.array_equal(np.asarray(got)[:m], want)
        print(f"{label:40s} {slow / m * 1e6:10.2f} {quick / n * 1e6:12.3f} {slow / m / (quick / n):7.0f}x")
    m = max(1, n // 10)
    slow, _ = _timed(lambda: [np.random.default_rng(np.random.SeedSequence(3, spawn_key=(int(i), 2)))
                              for i in index[:m]])
    quick, _ = _timed(lambda: [g.random() for g in streams.navigation_noise(3, index)])
    print(f"{'navigation noise, its Generator':40s} {slow / m * 1e6:10.2f} {quick / n * 1e6:12.3f} "
          f"{slow / m / (quick / n):7.0f}x")


def shares(n: int) -> None:
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from analytic import PROFILE

    tmp = ROOT / "benchmarks" / ".profiles"
    tmp.mkdir(exist_ok=True)
    (tmp / "mission.yaml").write_text(PROFILE)
    cases = [("analytic benchmark mission, 1 h", tmp / "mission.yaml"),
             ("fighter-climb", ROOT / "profiles" / "fighter-climb.yaml")]
    print(f"\n{'run':34s} {'threads':>7s} {'N':>7s} {'run s':>7s} {'drawing s':>10s} {'share':>7s} "
          f"{'python s':>9s} {'share':>7s}")
    for label, path in cases:
        prof = with_overrides(load_profile(path), samples=n)
        run_budget(with_overrides(prof, samples=2))  # compile or load the cache
        for threads in (1, 2):
            numba.set_num_threads(threads)
            whole, _ = _timed(run_budget, prof)
            drawing, _ = _timed(draw, prof, 0, n)
            m = max(1, n // 10)  # numpy's per-sample seeding, as the inputs were drawn before, on a tenth
            slow = _timed(_python, prof.run.seed, np.arange(m), (), (len(prof.dispersed()),))[0] * n / m
            print(f"{label:34s} {threads:7d} {n:7d} {whole:7.2f} {drawing:10.3f} {drawing / whole:7.1%} "
                  f"{slow:9.2f} {slow / whole:7.1%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20_000)
    args = ap.parse_args()
    streams_table(args.samples)
    shares(args.samples)


if __name__ == "__main__":
    main()
