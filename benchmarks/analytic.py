"""Throughput of the analytic tier plus the Schuler loop, against a plain Python loop.

    python benchmarks/analytic.py [--samples 100000] [--quick] [--repeat 3]

Prints (samples x output points) per second for a 1-hour mission at 1 s output (the platform
loop closed, the default, and open; with a sine line; with a broadband random vibration, on
N / 50 samples, and what a point of it costs against the mission without vibration), with 1
and 2 threads, beside the same formulas run as plain per-sample Python (numba's JIT
disabled, a few samples), and the peak resident memory
of runs of increasing N (chunked, so it stays flat). Each measurement runs in its own
process, the fastest of --repeat runs (a shared machine's noise only ever slows a run: on
the 2-core machine one run's ratio of random vibration to segments varied from 31x to 38x);
compile time is reported apart.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PROFILE = """\
name: benchmark, OG1 rate gyro, 1 h mission
gyro:
  preset: OG1
  mode: rate
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.3 um}
  damping_ratio: {dist: uniform, low: 1.0e-3, high: 1.6e-3}
motion:
  duration: 1 h
  segments:
    - {until: 60 s, a_z: 1 g}
    - {until: 120 s, a_z: {dist: normal, mean: 4 g, sd: 0.3 g}, a_x: 0.5 g, ramp: 2 s}
    - {until: 1800 s, a_z: 1 g, a_y: 0.2 g, ramp: 2 s}
    - {until: 1 h, a_z: 1 g, ramp: 2 s}
ins:
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
run: {samples: 1000, seed: 1, output_step: 1 s}
"""
VIBRATION = """\
  vibration:
    - {axis: z, type: sine, amplitude: 0.05 g, frequency: 70 Hz}
"""
#: a broadband random vibration (64 lines where the instrument reads, 2 g rms): the peak of
#: |W| lies inside the output steps, where the search must prove it, so it runs on fewer samples
RANDOM = """\
  vibration:
    - {axis: z, type: random, psd: [[20 Hz, 0.002 g^2/Hz], [2000 Hz, 0.002 g^2/Hz]]}
"""
RANDOM_SHARE = 50

CHILD = textwrap.dedent("""
    import json, resource, sys, time
    import numba
    from oscbudget.montecarlo.run import run_budget, with_overrides
    from oscbudget.montecarlo.tiers import output_times
    from oscbudget.config import load_profile
    path, n, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    numba.set_num_threads(threads)
    prof = load_profile(path)
    t0 = time.perf_counter()
    run_budget(with_overrides(prof, samples=2))       # compile or load the cache
    warm = time.perf_counter() - t0
    prof = with_overrides(prof, samples=n)
    t0 = time.perf_counter()
    run_budget(prof)
    dt = time.perf_counter() - t0
    points = n * output_times(prof.motion.duration, prof.run.output_step).size
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"seconds": dt, "points": points, "rate": points / dt, "warmup": warm, "rss_mb": rss}))
""")


def measure(profile: Path, n: int, threads: int, jit: bool = True, repeat: int = 1) -> dict:
    """The fastest of `repeat` runs of the profile, each in a process of its own."""
    env = dict(os.environ)
    if not jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    runs = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", CHILD, str(profile), str(n), str(threads)], env=env,
                             capture_output=True, text=True, check=True, cwd=ROOT)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return min(runs, key=lambda m: m["seconds"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--quick", action="store_true", help="10,000 samples, for a fast look")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each case, the fastest printed")
    args = ap.parse_args()
    n = 10_000 if args.quick else args.samples
    tmp = ROOT / "benchmarks" / ".profiles"
    tmp.mkdir(exist_ok=True)
    plain = tmp / "mission.yaml"
    plain.write_text(PROFILE)
    vib = tmp / "mission-vibration.yaml"
    vib.write_text(PROFILE.replace("ins:\n", VIBRATION + "ins:\n"))
    rand = tmp / "mission-random.yaml"
    rand.write_text(PROFILE.replace("ins:\n", RANDOM + "ins:\n"))
    open_loop = tmp / "mission-open.yaml"  # the seed's open platform loop, beside the default servoed one
    open_loop.write_text(PROFILE.replace("ins:\n", "ins:\n  platform_loop: open\n"))

    base = measure(plain, 2, 1, jit=False)
    print(f"baseline: plain Python loop over the same formulas, 2 samples: {base['rate']:.3g} points/s")
    print("(points = samples x output points; 1 h at 1 s = 3601 points per sample)\n")
    print(f"{'case':34s} {'threads':>7s} {'N':>8s} {'seconds':>8s} {'points/s':>10s} {'x baseline':>11s} {'peak RSS':>9s}")
    rates = {}
    for label, path, size in (("segments, dispersed", plain, n), ("segments, dispersed, open loop", open_loop, n),
                              ("segments + 70 Hz vibration", vib, n),
                              ("random vibration", rand, max(20, n // RANDOM_SHARE))):
        for threads in (1, 2):
            m = measure(path, size, threads, repeat=args.repeat)
            rates[label, threads] = m["rate"]
            print(f"{label:34s} {threads:7d} {size:8d} {m['seconds']:8.1f} {m['rate']:10.3g} "
                  f"{m['rate'] / base['rate']:11.0f} {m['rss_mb']:7.0f} MB")
    for threads in (1, 2):
        slow = rates["segments, dispersed", threads] / rates["random vibration", threads]
        print(f"random vibration, {threads} thread{'s' if threads > 1 else ''}: {slow:.0f}x the time a point of "
              f"'segments, dispersed' takes (the issue's aim: within 5x)")
    print("\nmemory as N grows (2 threads, segments):")
    for size in (n // 10, n):
        m = measure(plain, size, 2)
        print(f"  N = {size:8d}: peak RSS {m['rss_mb']:.0f} MB")
    print(f"\ncompile/cache load (first call): {m['warmup']:.1f} s")


if __name__ == "__main__":
    main()
