"""The whole `oscbudget run` against its Monte Carlo, and the budget table before and after
its rows were interpolated.

    python benchmarks/report.py [--samples 10000] [--profile profiles/fighter-climb.yaml] [--figure PNG]

In one process, after a warm-up that compiles or loads the kernels, times each step
`oscbudget run` takes (the Monte Carlo; the budget table by contributor; the datasheet; the
traces; the results files with the sensitivity indices; both reports), prints their sum over
the Monte Carlo, then times the budget table as the first release made it (every row a
one-at-a-time run of budget_samples samples, computed here sample by sample) for the ratio
of the two tables, and the worst difference between their rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import oscbudget  # noqa: F401 - first: under OSCBUDGET_PORTABLE_BITS=1 it pins the CPU paths before numpy loads

# isort: split
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from oscbudget.config import load_profile  # noqa: E402
from oscbudget.montecarlo.run import run_budget, simulate, with_overrides  # noqa: E402
from oscbudget.report import write_report  # noqa: E402
from oscbudget.results.write import write_results  # noqa: E402
from oscbudget.sampling import SampleSet, draw  # noqa: E402
from oscbudget.studies.breakdown import INTERPOLATION_TOLERANCE, SIGMA_FLOOR, budget_table, contributors  # noqa: E402
from oscbudget.studies.datasheet import REPORT_SAMPLES, datasheet  # noqa: E402
from oscbudget.studies.traces import traces  # noqa: E402


def sampled_rows(prof, names):
    """Every row's one-at-a-time run sample by sample (the first release's table): key -> sigma."""
    n = max(2, min(prof.run.samples, prof.run.budget_samples))
    full = draw(prof, 0, n)
    quiet = dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, random=()))
    nominal = {d.path: np.full(n, d.nominal()) for d in prof.dispersed()}
    out = {}
    for c in contributors(prof):
        values = {k: (full.values[k] if k in c.paths else v) for k, v in nominal.items()}
        m = simulate(prof if c.source == "random_vibration" else quiet, SampleSet(full.index, values),
                     noise=frozenset({c.source} if c.source else ())).metrics
        out[c.key] = {k: float(np.std(m[k], ddof=1)) for k in names}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--profile", default=str(ROOT / "profiles" / "fighter-climb.yaml"))
    ap.add_argument("--figure", default=None, help="draw the breakdown, before and after, into this PNG")
    args = ap.parse_args()
    prof = with_overrides(load_profile(args.profile), samples=args.samples)
    small = with_overrides(prof, samples=4)  # compile or load the kernels, import the libraries first
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm"
        write_results(run_budget(small), warm, budget=budget_table(small), traces=traces(small),
                      datasheet=datasheet(small, 4, rate_table=False))
        write_report(warm)
    t: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "res"
        t0 = time.perf_counter()
        result = run_budget(prof)
        t["Monte Carlo"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        table = budget_table(prof, everything=result.metrics)
        t["budget table"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sheet = datasheet(prof, min(prof.run.samples, REPORT_SAMPLES), rate_table=prof.run.model == "ode")
        t["datasheet"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        tr = traces(prof)
        t["traces"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_results(result, out, budget=table, datasheet=sheet, traces=tr)
        t["files and indices"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_report(out)
        t["reports"] = time.perf_counter() - t0
    whole = sum(t.values())
    print(f"{prof.name}: N = {args.samples}, {prof.run.model} tier")
    print("  " + ", ".join(f"{k} {v:.1f} s" for k, v in t.items()))
    print(f"whole run {whole:.1f} s = {whole / t['Monte Carlo']:.2f} x its Monte Carlo")
    t0 = time.perf_counter()
    before = sampled_rows(prof, table["metrics"])
    t_before = time.perf_counter() - t0
    worst = 0.0
    for row in table["rows"]:
        for k, sd in before[row["key"]].items():
            tol = max(INTERPOLATION_TOLERANCE * sd, SIGMA_FLOOR * table["totals"][k]["sigma"])
            worst = max(worst, abs(row["sigma"][k] - sd) / tol if tol > 0 else 0.0)
    ran = sum(r["ran"] for r in table["rows"])
    print(f"budget table: {t['budget table']:.1f} s ({ran} samples run) against {t_before:.1f} s sampled row by row "
          f"({len(table['rows'])} rows x {table['samples']}); the rows differ by at most {worst:.2f} of their tolerance "
          f"(the larger of {INTERPOLATION_TOLERANCE:.0%} of the row and {SIGMA_FLOOR:g} of the metric's sigma)")
    print(f"whole run before: {whole - t['budget table'] + t_before:.1f} s = "
          f"{(whole - t['budget table'] + t_before) / t['Monte Carlo']:.2f} x its Monte Carlo")
    if args.figure:
        draw_breakdown(t, t_before, prof.name, args.samples, args.figure)


def draw_breakdown(t: dict[str, float], t_before: float, name: str, samples: int, path: str) -> None:
    """Two stacked bars: the whole run step by step, with the budget table sampled row by row
    (before) and interpolated (now)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 2.7), constrained_layout=True)
    bars = {"before (table row by row)": {**t, "budget table": t_before}, "now": t}
    colours = dict(zip(t, plt.get_cmap("tab10").colors, strict=False))
    for y, steps in enumerate(bars.values()):
        left = 0.0
        for step, seconds in steps.items():
            ax.barh(y, seconds, left=left, color=colours[step], label=step if y == 0 else None)
            left += seconds
        ax.text(left + 0.3, y, f"{left:.1f} s = {left / t['Monte Carlo']:.2f} x the Monte Carlo", va="center",
                fontsize=8)
    ax.set_yticks(range(len(bars)), list(bars))
    ax.invert_yaxis()
    ax.set_xlabel("seconds")
    ax.set_xlim(0, 1.35 * max(sum(v.values()) for v in bars.values()))
    ax.set_title(f"oscbudget run {name}, {samples} samples: where the time goes", fontsize=9)
    ax.legend(fontsize=7, ncol=6, loc="upper center", bbox_to_anchor=(0.5, -0.35), frameon=False)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
