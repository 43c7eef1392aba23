"""Report generation against the run it reports.

    python benchmarks/report.py [--samples 10000] [--profile profiles/fighter-climb.yaml]

Times the run as `oscbudget run` makes it (the Monte Carlo, the budget table's one-at-a-time
runs, the traces, the results files) and then `oscbudget report` on its folder (both
templates, every figure, typst's PDF), each in this process, and prints the ratio.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from oscbudget.breakdown import budget_table  # noqa: E402
from oscbudget.budget import run_budget, with_overrides  # noqa: E402
from oscbudget.config import load_profile  # noqa: E402
from oscbudget.report import write_report  # noqa: E402
from oscbudget.results import write_results  # noqa: E402
from oscbudget.traces import traces  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--profile", default=str(ROOT / "profiles" / "fighter-climb.yaml"))
    args = ap.parse_args()
    prof = with_overrides(load_profile(args.profile), samples=args.samples)
    run_budget(with_overrides(prof, samples=4))  # compile or load the kernels first
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "res"
        t0 = time.perf_counter()
        result = run_budget(prof)
        t_mc = time.perf_counter() - t0
        table = budget_table(prof)
        t_table = time.perf_counter() - t0 - t_mc
        write_results(result, out, budget=table, traces=traces(prof))
        t_run = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_report(out)
        t_report = time.perf_counter() - t0
        size = (out / "report.html").stat().st_size / 1e6, (out / "report.pdf").stat().st_size / 1e6
    print(f"{prof.name}: N = {args.samples}")
    print(f"run: {t_run:.1f} s (Monte Carlo {t_mc:.1f} s, budget table {t_table:.1f} s, traces and files "
          f"{t_run - t_mc - t_table:.1f} s)")
    print(f"report (HTML {size[0]:.1f} MB + PDF {size[1]:.1f} MB): {t_report:.1f} s = {100 * t_report / t_run:.1f} % "
          f"of the run")


if __name__ == "__main__":
    main()
