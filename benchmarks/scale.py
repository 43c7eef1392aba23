"""Memory and speed at scale: the whole `oscbudget run --gate` of a 1-hour analytic mission.

    python benchmarks/scale.py [--samples 100000 1000000] [--speedup 20000]

For each N, in a fresh process: the Monte Carlo, the budget table, the traces, the results
files, the report and the gate, with the peak resident memory (the run must stay well under
2 GB at N = 1e6). Then the speed-up of 2 worker processes against 1 on the same samples.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from analytic import PROFILE as ANALYTIC_PROFILE  # noqa: E402

#: the analytic benchmark's mission (benchmarks/analytic.py), with a limit to gate
PROFILE = ANALYTIC_PROFILE.replace("name: benchmark,", "name: scale,") + (
    "limits:\n  - {metric: ins.position_error_peak, percentile: 95, max: 20 km, confidence: 0.9}\n")

CHILD = textwrap.dedent("""
    import json, resource, sys, time
    from pathlib import Path
    from oscbudget import gating as gate
    from oscbudget.studies.breakdown import budget_table
    from oscbudget.studies.traces import traces
    from oscbudget.montecarlo.run import run_budget, with_overrides
    from oscbudget.montecarlo.chunks import ChunkStore
    from oscbudget.config import load_profile
    from oscbudget.montecarlo.execution import Processes
    from oscbudget.report import write_report
    from oscbudget.results.write import write_results
    path, n, out, workers = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4])
    prof = with_overrides(load_profile(path), samples=n)
    t = {}
    t0 = time.perf_counter()
    backend = Processes(workers) if workers > 1 else None
    if workers == 1:
        import numba
        numba.set_num_threads(1)
    store = ChunkStore(out) if out.name != "none" else None  # as `oscbudget run`: chunks on disk
    result = run_budget(prof, backend=backend, store=store)
    t["monte_carlo"] = time.perf_counter() - t0
    if out.name != "none":
        t0 = time.perf_counter()
        table = budget_table(prof, everything=result.metrics)
        t["budget_table"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_results(result, out, budget=table, traces=traces(prof))
        write_report(out)
        t["files_and_report"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        g = gate.gate_results(out)
        t["gate"] = time.perf_counter() - t0
        t["verdict"] = g.verdict
    t["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t["children_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps(t))
""")


def child(path: Path, n: int, out: Path | str, workers: int) -> dict:
    done = subprocess.run([sys.executable, "-c", CHILD, str(path), str(n), str(out), str(workers)],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--speedup", type=int, default=20_000, help="samples of the 1 against 2 worker comparison")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scale.yaml"
        path.write_text(PROFILE)
        child(path, 4, "none", 1)  # compile or load the kernels first
        rss = {}
        for n in args.samples:
            r = child(path, n, Path(tmp) / f"res{n}", 0)
            rss[n] = r["peak_rss_mb"]
            print(f"N = {n:>9,}: Monte Carlo {r['monte_carlo']:.0f} s, budget table {r['budget_table']:.0f} s, files "
                  f"and report {r['files_and_report']:.1f} s, gate {r['gate']:.2f} s ({r['verdict']}); "
                  f"peak RSS {r['peak_rss_mb']:.0f} MB", flush=True)
        if len(rss) > 1:
            (n0, m0), (n1, m1) = min(rss.items()), max(rss.items())
            print(f"peak RSS at N = {n1:,} over N = {n0:,}: {m1 / m0:.2f} for {n1 / n0:g}x the samples")
        one = child(path, args.speedup, "none", 1)
        two = child(path, args.speedup, "none", 2)
        print(f"N = {args.speedup:,}: 1 worker {one['monte_carlo']:.1f} s, 2 worker processes {two['monte_carlo']:.1f} s: "
              f"speed-up {one['monte_carlo'] / two['monte_carlo']:.2f}x (workers' peak RSS "
              f"{two['children_peak_rss_mb']:.0f} MB each)")


if __name__ == "__main__":
    main()
