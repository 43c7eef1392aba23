"""`oscbudget compare`: two results folders side by side, as comparison.json and a report.

Each folder is read without its lock (a reader writes nothing: two compares may share a folder,
and a compare may run beside a gate or a report), checked as every reader of a results folder
checks it (folder.ResultsFolder) and for a run's results swapped in while it was read (refused),
and the headline metrics both runs have are
compared: each run's mean, P50 and P95 with their intervals, and the difference B - A of each
with its 95 % interval, paired where the runs share their random numbers (the rules and the
intervals: oscbudget.analyses.compare).

A comparison is written into a folder of its own, never into a run's results (nor inside a
results folder, whose next run would find a stranger there): comparison.json, report.html and
report.pdf, staged beside the folder and swapped in whole (folder.ResultsFolder.staged), so the
folder holds the old comparison or the new, never half of one. The folder must be new, empty
or an earlier comparison (which is replaced).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from oscbudget.analyses import compare as stats
from oscbudget.errors import ResultsError
from oscbudget.report import pdf_missing, render_pair, write_pair
from oscbudget.report.content import SCALES, budget_view, display_unit, num, shown, shown_metrics
from oscbudget.report.figures import WIDTH, bins, svg
from oscbudget.results.files import FolderLock, owned, write_atomic
from oscbudget.results.folder import PROFILE, RESULT_FILES, ResultsFolder

COMPARISON = "comparison.json"
#: the files a comparison writes
FILES = (COMPARISON, "report.html", "report.pdf")
#: the two runs' colours in every figure
COLOURS = {"A": "tab:blue", "B": "tab:orange"}


@dataclass(frozen=True)
class Side:
    """One run of a comparison, as read from its results folder.

    Attributes
    ----------
    path : Path
        The folder, as given.
    summary : dict
        Its summary.json [SI].
    draws : Draws
        What decides the numbers its samples drew.
    values : dict
        The compared metrics over its samples, name -> (n,) [SI].
    limited : pandas.DataFrame
        The columns its budget table's limits name [SI].
    """

    path: Path
    summary: dict
    draws: stats.Draws
    values: dict[str, np.ndarray]
    limited: pd.DataFrame


@contextmanager
def _reading(path: Path) -> Iterator[ResultsFolder]:
    """The results folder at path, read without its lock: compare writes nothing there, so two
    compares sharing a folder, or a compare beside a gate or a report, do not refuse each
    other (files.FolderLock is exclusive only). A run writes its results beside the folder and
    swaps them in whole (folder.ResultsFolder.staged), so what is read is the results before
    the run or after it; a swap while it is read (the folder then names another directory) is
    refused, as is a folder whose samples.parquet and summary.json disagree (Comparison's
    sides check their counts)."""
    ResultsFolder(path).require()
    real = Path(os.path.realpath(path))
    before = _identity(real)
    yield ResultsFolder(path)
    if _identity(real) != before:
        raise ResultsError(f"{path} was replaced while it was read (a run swapped its results in): compare again")


def _identity(folder: Path) -> tuple[int, int] | None:
    """The folder's directory (device, inode), None where it is gone: a swap gives another."""
    try:
        st = folder.stat()
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _random_sources(folder: ResultsFolder) -> tuple[tuple[str, ...] | None, str]:
    """The random sources of the profile the folder keeps (profile.yaml read back), or None
    and why not (a motion file the folder does not keep, no profile.yaml)."""
    from oscbudget.config.profile import read_profile

    text = folder.profile_text()
    if not text:
        return None, f"{folder.path} keeps no {PROFILE}"
    prof, problems = read_profile(folder.file(PROFILE), text)
    if prof is None or problems:
        first = problems[0] if problems else "it is not a profile"
        return None, f"its {PROFILE} cannot be read back: {first}"
    return prof.random_sources, ""


def compare_folders(a: str | Path, b: str | Path, *, pair: bool = True) -> Comparison:
    """Read two results folders and compare their headline metrics.

    Parameters
    ----------
    a, b : str or Path
        The results folders of runs A and B.
    pair : bool
        Use the paired intervals where the runs share their random numbers; False for the
        two-sample intervals always.

    Returns
    -------
    Comparison
    """
    pa_, pb_ = Path(a), Path(b)
    with ExitStack() as stack:
        fa, fb = stack.enter_context(_reading(pa_)), stack.enter_context(_reading(pb_))
        sa, sb = fa.summary(), fb.summary()
        ca, cb = fa.column_names(), fb.column_names()
        heads = shown_metrics(sa) + [m for m in shown_metrics(sb) if m not in shown_metrics(sa)]
        common = [m for m in heads if m in sa["metrics"] and m in sb["metrics"] and m in ca and m in cb]
        if not common:
            raise ResultsError(f"{a} and {b} have no headline metric in common ({a}: {', '.join(shown_metrics(sa))}; "
                               f"{b}: {', '.join(shown_metrics(sb))})")
        sides = [_side(f, p, s, names, common, label) for f, p, s, names, label in
                 ((fa, pa_, sa, ca, "A"), (fb, pb_, sb, cb, "B"))]
    return Comparison(*sides, pair=pair)


def _side(folder: ResultsFolder, path: Path, summary: dict, names: list[str], common: list[str], label: str) -> Side:
    """One run's part of the comparison: its draws, its compared columns (as many as its
    summary says it has samples) and its budget's limited columns."""
    values = {m: folder.column(m) for m in common}
    n = int(summary["samples"])
    for m, v in values.items():
        if v.size != n:
            raise ResultsError(f"{folder.file('samples.parquet')} holds {v.size} samples of {m} where summary.json "
                               f"says {n}: the folder is not whole; run again to rebuild it")
    sources, unknown = _random_sources(folder)
    draws = stats.Draws(name=label, seed=int(summary["seed"]), samples=n, design=str(summary.get("design", "random")),
                        inputs=tuple(c.removeprefix("input.") for c in names if c.startswith("input.")),
                        sha256=str(summary["profile"]["sha256"]), random_sources=sources, unknown=unknown)
    limited = [lim["metric"] for lim in (summary.get("budget") or {}).get("limits", []) if lim["metric"] in names]
    return Side(path, summary, draws, values, folder.columns(sorted(set(limited))))


class Comparison:
    """Two runs side by side: for each headline metric both have, A's and B's mean, P50 and
    P95 with their intervals, and the difference B - A of each with its 95 % interval.

    The difference is paired when the runs share their random numbers (the same seed, sample
    count and draws: oscbudget.analyses.compare says exactly which), else the two-sample one.

    Parameters
    ----------
    a, b : Side
        The two runs, as read from their folders.
    pair : bool
        Use the paired intervals where the runs pair; False for the two-sample ones always.

    Attributes
    ----------
    paired : bool
        Whether the differences' intervals are the paired ones.
    why : str
        Why, in one sentence.
    metrics : dict
        Metric name -> {unit, a, b, difference}, each of a, b and difference
        {mean, p50, p95: {value, ci}}, ci the interval's low and high bounds (None where the
        samples are too few for one) [SI].
    """

    def __init__(self, a: Side, b: Side, *, pair: bool = True) -> None:
        self._a, self._b = a, b
        shares, why = stats.pairing(a.draws, b.draws)
        self.paired = shares and pair
        self.why = why if pair or not shares else why[:-1] + "; the two-sample intervals were asked for instead."
        self.no_interval = stats.too_few(min(a.draws.samples, b.draws.samples))
        ma, mb = a.summary.get("ins_model"), b.summary.get("ins_model")
        self.axes_note = (f"The runs' INS models differ (A {ma}, B {mb}): a radial error (ins.position_error_*, "
                          "nav.*) is |x| on single_axis and sqrt(N^2 + E^2) on two_axis, so A's and B's radial metrics "
                          "measure different things and their difference is not a design change alone."
                          if ma != mb else "")
        self.metrics = {m: {"unit": a.summary["metrics"][m]["unit"], "a": stats.own(a.values[m]),
                            "b": stats.own(b.values[m]),
                            "difference": stats.difference(a.values[m], b.values[m], self.paired)}
                        for m in a.values}

    def __repr__(self) -> str:
        return (f"<oscbudget.Comparison {self._a.path} vs {self._b.path}: {len(self.metrics)} metrics, "
                f"{'paired' if self.paired else 'unpaired'}>")

    def as_dict(self) -> dict:
        """The content of comparison.json.

        Returns
        -------
        dict
            {paired, why, confidence, intervals, no_interval, axes_note, a, b, metrics} [SI]:
            no_interval the sentences saying which differences have no interval and why,
            axes_note a sentence where the runs' INS models differ ('' where not).
        """
        from oscbudget import __version__

        return {"oscbudget_version": __version__, "paired": self.paired, "why": self.why,
                "confidence": stats.CONFIDENCE,
                "intervals": {"each": stats.OWN_INTERVALS,
                              "difference": stats.PAIRED_INTERVALS if self.paired else stats.UNPAIRED_INTERVALS},
                "no_interval": self.no_interval, "axes_note": self.axes_note,
                "a": _run_entry(self._a), "b": _run_entry(self._b), "metrics": self.metrics}

    def table(self) -> str:
        """The comparison as the command line prints it: a line per metric and statistic [SI].

        Returns
        -------
        str
            A plain-text table, one row a line.
        """
        head = (f"{'metric':32s} {'unit':6s} {'stat':5s} {'A':>11s} {'B':>11s} {'B - A':>11s} "
                f"{'B - A 95% CI':>25s}")
        lines = [f"A: {self._a.path}   B: {self._b.path}",
                 f"{'paired' if self.paired else 'unpaired'}: {self.why}",
                 *[f"note: {t}" for t in (*self.no_interval, self.axes_note) if t], head, "-" * len(head)]
        for name, m in self.metrics.items():
            for s in stats.STATISTICS:
                d = m["difference"][s]
                ci = f"[{_g(d['ci'][0])}, {_g(d['ci'][1])}]"
                lines.append(f"{name:32s} {m['unit']:6s} {s.upper():5s} {m['a'][s]['value']:11.4g} "
                             f"{m['b'][s]['value']:11.4g} {d['value']:11.4g} {ci:>25s}")
        return "\n".join(lines)

    def write(self, outdir: str | Path, templates: str | Path | None = None) -> Path:
        """Write comparison.json, report.html and report.pdf into a folder of their own, all
        three or none (staged and swapped in whole).

        Parameters
        ----------
        outdir : str or Path
            The folder: new, empty, or an earlier comparison (replaced); never a run's
            results folder, nor a folder inside one.
        templates : str or Path, optional
            A folder with compare.html.j2 and compare.typ.j2 to use instead of the shipped ones.

        Returns
        -------
        Path
            The folder.

        Raises
        ------
        ResultsError
            The folder may not be written, or a template fails.
        """
        out = Path(outdir)
        refused = _refused(out)
        if refused:
            raise ResultsError(f"{out} {refused}; choose another -o")
        text = json.dumps(self.as_dict(), indent=2, allow_nan=False) + "\n"
        html, typ, files = self.render(templates)  # before anything is written: a failing template leaves nothing
        lock = FolderLock(out)
        try:
            lock.acquire()
        except BlockingIOError:
            raise ResultsError(f"{out} is in use by another oscbudget process (pid and command: {lock.holder()}); "
                               "wait for it to finish, or choose another -o") from None
        except OSError as exc:
            raise ResultsError(f"cannot write beside {out}: {exc.strerror or exc}; choose a folder you can write "
                               "in") from None
        try:
            with ResultsFolder(out).staged() as stage:
                write_atomic(stage / COMPARISON, text)
                write_pair(stage, "report", html, typ, files)
        except ResultsError:
            raise
        except OSError as exc:
            raise ResultsError(f"{out}: cannot write the comparison there ({exc.strerror or exc})") from None
        finally:
            lock.release()
        return out

    def render(self, templates: str | Path | None = None) -> tuple[str, str, dict[str, str]]:
        """The comparison's report as text: the HTML, the typst source and its figure files.

        Parameters
        ----------
        templates : str or Path, optional
            A folder with compare.html.j2 and compare.typ.j2 to use instead of the shipped ones.

        Returns
        -------
        html, typ : str
            The HTML and the typst source.
        files : dict
            Figure file name -> SVG.
        """
        ctx = self._context()
        html, typ = render_pair("compare", ctx, templates)
        return html, typ, {f"{k}.svg": v for k, v in ctx["figures"].items() if v}

    def _context(self) -> dict:
        """What the templates show, in the report's display units (content.SCALES)."""
        names = list(self.metrics)
        runs = {"A": _run_view(self._a), "B": _run_view(self._b)}
        missing = pdf_missing("".join(r["name"] + r["path"] for r in runs.values()))
        return {
            "runs": runs, "paired": self.paired, "why": self.why, "num": num,
            "intervals": self.as_dict()["intervals"], "no_interval": self.no_interval,
            "axes_note": self.axes_note, "rows": [self._row(m) for m in names],
            "figures": _figures(self._a, self._b, names, self.paired),
            "pdf_note": (f"The PDF's fonts have no glyph for {len(missing)} character(s) of the names: each is written "
                         "as its code point; report.html shows them as written.") if missing else "",
        }

    def _row(self, name: str) -> dict:
        """One metric's lines of the report's table: each statistic of A, of B, and B - A."""
        m = self.metrics[name]
        u = m["unit"]
        lines = []
        for s in stats.STATISTICS:
            d = m["difference"][s]
            lo, hi = d["ci"]
            base = m["a"][s]["value"]
            lines.append({"stat": "mean" if s == "mean" else s.upper(), "a": _with_ci(m["a"][s], u),
                          "b": _with_ci(m["b"][s], u), "d": shown(d["value"], u),
                          "d_ci": f"[{shown(lo, u)}, {shown(hi, u)}]",
                          "rel": f"{100 * d['value'] / base:+.3g} %" if base else "-",
                          "verdict": ("B higher" if lo is not None and lo > 0 else
                                      "B lower" if hi is not None and hi < 0 else "not resolved")})
        return {"metric": name, "unit": display_unit(u), "lines": lines}


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def _with_ci(entry: dict, unit: str) -> str:
    lo, hi = entry["ci"]
    return f"{shown(entry['value'], unit)} [{shown(lo, unit)}, {shown(hi, unit)}]"


def _run_entry(side: Side) -> dict:
    """A run as comparison.json names it."""
    s = side.summary
    return {"folder": Path(os.path.realpath(side.path)).name, "path": str(side.path),
            "profile": {"name": s["profile"]["name"], "sha256": s["profile"]["sha256"]},
            "seed": s["seed"], "samples": s["samples"], "design": s.get("design"), "model": s.get("model"),
            "ins_model": s.get("ins_model")}


def _run_view(side: Side) -> dict:
    """A run as the report shows it: its entry and its budget table (content's view)."""
    entry = _run_entry(side)
    return {**entry, "name": entry["profile"]["name"], "sha256": entry["profile"]["sha256"],
            "budget": budget_view(side.summary, side.limited) if side.summary.get("budget") else None}


def _refused(out: Path) -> str:
    """Why out may not take a comparison ('' where it may): a run's results folder, a folder
    inside one or inside an earlier comparison (which could then not be replaced: it would hold
    a stranger), or a folder of anything but an earlier comparison."""
    real = Path(os.path.realpath(out))
    for folder in (real, *real.parents):
        if ResultsFolder(folder).holds_results() or (owned(folder) or set()) & set(RESULT_FILES[:4]):
            return ("is a run's results folder" if folder == real else f"is inside the results folder {folder}") + \
                ": a comparison is written into a folder of its own"
        if folder != real and (folder / COMPARISON).is_file():
            return (f"is inside the earlier comparison {folder}, which could then not be replaced: a comparison is "
                    "written into a folder of its own")
    if real.is_dir() and any(real.iterdir()) and not (real / COMPARISON).is_file():
        return "exists and holds no earlier comparison (nothing in it is touched)"
    return ""


def _figures(a: Side, b: Side, names: list[str], paired: bool) -> dict[str, str]:
    """The overlaid figures: each metric's two histograms on one axis, the two running P95s,
    and, paired, each sample of B against the same sample of A."""
    panels = []
    for m in names:
        scale, unit = SCALES.get(a.summary["metrics"][m]["unit"], (1.0, a.summary["metrics"][m]["unit"]))
        panels.append((m, unit, a.values[m] * scale, b.values[m] * scale))
    return {"histograms": histograms(panels), "convergence": convergence(panels),
            "pairs": pairs(panels) if paired else ""}


def _grid(n: int, height: float) -> tuple[Figure, list[Axes]]:
    cols = min(3, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH, height * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def histograms(panels: list[tuple[str, str, np.ndarray, np.ndarray]]) -> str:
    """Each metric's histograms of A and B on one axis (the same bins), with their P95s.

    Parameters
    ----------
    panels : list of tuple
        (name, unit, A's values, B's values), in the unit shown.

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = _grid(len(panels), 2.1)
    for ax, (name, unit, va, vb) in zip(axes, panels, strict=True):
        both = np.concatenate([va, vb])
        edges = np.histogram_bin_edges(both, **bins(both))
        for label, v in (("A", va), ("B", vb)):
            ax.hist(v, bins=list(edges), color=COLOURS[label], alpha=0.45, histtype="stepfilled", label=label)
            p95 = float(np.percentile(v, 95))
            ax.axvline(p95, color=COLOURS[label], lw=1.0, ls="--", label=f"{label} P95 {p95:.3g}")
        ax.set(xlabel=f"{name} [{unit}]", ylabel="samples")
        ax.legend(fontsize=6)
    return svg(fig)


def convergence(panels: list[tuple[str, str, np.ndarray, np.ndarray]], q: float = 0.95) -> str:
    """Each metric's running P95 of A and of B against the samples N, with its
    distribution-free 95 % interval.

    Parameters
    ----------
    panels : list of tuple
        (name, unit, A's values, B's values), in the unit shown.
    q : float
        The quantile [-].

    Returns
    -------
    str
        The SVG figure.
    """
    from oscbudget.analyses.stats import quantile_ci

    fig, axes = _grid(len(panels), 2.1)
    for ax, (name, unit, va, vb) in zip(axes, panels, strict=True):
        for label, v in (("A", va), ("B", vb)):
            ns = np.unique(np.geomspace(min(20, v.size), v.size, 40).astype(int))
            est = [np.percentile(v[:n], 100 * q) for n in ns]
            bounds = [quantile_ci(v[:n], q, 0.95) for n in ns]
            lo = [np.nan if x is None else x for x, _ in bounds]
            hi = [np.nan if x is None else x for _, x in bounds]
            ax.fill_between(ns, lo, hi, color=COLOURS[label], alpha=0.18, lw=0)
            ax.plot(ns, est, color=COLOURS[label], lw=1.0, label=label)
        ax.set(xscale="log", xlabel="samples N", ylabel=f"P95 [{unit}]", title=name)
        ax.xaxis.set_minor_formatter(NullFormatter())  # matplotlib's minor labels in mathtext overlap
        ax.title.set_fontsize(7)
        ax.legend(fontsize=6)
    return svg(fig)


def pairs(panels: list[tuple[str, str, np.ndarray, np.ndarray]]) -> str:
    """Each sample of B against the same sample of A (paired runs), with the line B = A.

    Parameters
    ----------
    panels : list of tuple
        (name, unit, A's values, B's values), in the unit shown.

    Returns
    -------
    str
        The SVG figure.
    """
    fig, axes = _grid(len(panels), 2.3)
    for ax, (name, unit, va, vb) in zip(axes, panels, strict=True):
        ax.scatter(va, vb, s=2, color="tab:purple", alpha=0.5, lw=0)
        lo, hi = float(min(va.min(), vb.min())), float(max(va.max(), vb.max()))
        ax.plot([lo, hi], [lo, hi], color="k", lw=0.6, ls="--", label="B = A")
        ax.set(xlabel=f"A, sample i [{unit}]", ylabel=f"B, sample i [{unit}]", title=name)
        ax.title.set_fontsize(7)
        ax.legend(fontsize=6)
    return svg(fig)
