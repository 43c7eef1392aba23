"""`oscbudget allocate`'s folder: allocated.yaml, allocation.json and the report page.

The page shows each tolerance now and allowed, each limit's estimate before (today's
spreads), at the floor (the named tolerances at nominal) and after (the verification run),
the verification run's gate table, and every iteration of the search. Each file is written
by temp file and rename. The folder is new, empty, or an earlier allocation's (its files
replaced; its runs' chunks, in runs/, kept for --resume).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

from oscbudget.errors import ResultsError
from oscbudget.report import render_pair, write_pair
from oscbudget.report.content import display_unit, shown
from oscbudget.results.files import write_atomic

if TYPE_CHECKING:  # the study sits above the report: it calls write_allocation with itself
    from oscbudget.studies.allocate import Allocation

ALLOCATION = "allocation.json"
ALLOCATED = "allocated.yaml"
#: the runs' checkpoints inside the folder, one per stage
RUNS = "runs"


def refused(out: Path) -> str:
    """Why out may not take an allocation ('' where it may): a folder holding anything but
    an earlier allocation's files.

    Parameters
    ----------
    out : Path
        The folder.

    Returns
    -------
    str
    """
    real = Path(os.path.realpath(out))
    if real.is_dir() and any(real.iterdir()) and not (real / ALLOCATION).is_file() \
            and {e.name for e in real.iterdir()} - {RUNS}:
        return "exists and holds no earlier allocation (nothing in it is touched)"
    if real.exists() and not real.is_dir():
        return "is a file"
    return ""


def write_allocation(allocation: Allocation, outdir: str | Path, templates: str | Path | None = None) -> list[Path]:
    """Write allocation.json, allocated.yaml (none for a floor) and report.html / report.pdf.

    Parameters
    ----------
    allocation : Allocation
        What `oscbudget.api.allocate` found.
    outdir : str or Path
        The folder (`refused` says which may not).
    templates : str or Path, optional
        A folder with allocate.html.j2 and allocate.typ.j2 to use instead of the shipped ones.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ResultsError
        The folder may not be written, or a template fails.
    """
    out = Path(outdir)
    why = refused(out)
    if why:
        raise ResultsError(f"{out} {why}; choose another -o")
    text = json.dumps(allocation.as_dict(), indent=2, allow_nan=False) + "\n"
    html, typ = render_pair("allocate", context(allocation), templates)  # before anything is written
    try:
        out.mkdir(parents=True, exist_ok=True)
        written = [write_atomic(out / ALLOCATION, text)]
        if allocation.text is not None:
            written.append(write_atomic(out / ALLOCATED, allocation.text))
        elif (out / ALLOCATED).exists():
            (out / ALLOCATED).unlink()  # an earlier allocation's: not this one's answer
        written += list(write_pair(out, "report", html, typ, {}))
    except OSError as exc:
        raise ResultsError(f"{out}: cannot write the allocation there ({exc.strerror or exc})") from None
    return written


def context(a: Allocation) -> dict:
    """What the templates show, in the report's display units (content.SCALES)."""
    d = a.as_dict()
    rows = []
    for key, e in d["inputs"].items():
        rows.append({"key": key, "label": e["label"], "spread": e["spread"], "line": e["line"], "cost": f"{e['cost']:g}",
                     "now": e["as_written"]["now"], "allowed": e["as_written"]["allowed"] or "-",
                     "ratio": "-" if e["ratio"] is None else f"{e['ratio']:.3g}"})
    limits = []
    for lim in d["limits"]:
        u = lim["unit"]

        def est(j: dict | None, unit: str = u) -> str:
            return "-" if not j else f"{shown(j['estimate'], unit)} ({j['verdict']})"
        limits.append({"metric": lim["metric"], "spec": _spec(lim, u), "unit": display_unit(u),
                       "before": est(lim["before"]), "floor": est(lim.get("floor")), "after": est(lim.get("after"))})
    ver = d["verification"]
    gate_rows = []
    for v in (ver or {}).get("limits", []):
        u = v["unit"]
        lim = next(x for x in d["limits"] if x["metric"] == v["metric"] and x["spec"] == v["spec"])
        gate_rows.append({"metric": v["metric"], "spec": _spec(lim, u), "unit": display_unit(u),
                          "estimate": shown(v["estimate"], u),
                          "bounds": f"[{'-' if v['lower'] is None else shown(v['lower'], u)}, "
                                    f"{'-' if v['upper'] is None else shown(v['upper'], u)}]",
                          "confidence": f"{v['confidence']:.4g}", "samples": v["samples"], "verdict": v["verdict"]})
    steps = []
    for i, it in enumerate(d["iterations"]):
        what = {"today": "run at today's spreads", "floor": "floor: the named tolerances at nominal",
                "search": "search on the samples, reweighted", "draw": "samples drawn again",
                "verify": "verification run"}[it["stage"]]
        detail = []
        if "t" in it:
            detail.append(f"t = {it['t']:.4g}")
        if "samples" in it:
            detail.append(f"{it['samples']} samples, seed {it['seed']}")
        if "effective_samples" in it:
            detail.append(f"effective samples {it['effective_samples']:.0f}: {it['outcome']}")
        if "verdict" in it:
            detail.append(it["verdict"].upper())
        steps.append({"n": i + 1, "what": what, "detail": "; ".join(detail)})
    return {"name": a.profile.name, "source": a.profile.source, "status": a.status, "message": a.message(),
            "limits_source": d["limits_source"], "rows": rows, "limits": limits, "gate": gate_rows,
            "verification": ver, "steps": steps, "skipped": d["skipped"], "rule": d["rule"],
            "floor": [f["message"] for f in (d["floor"] or {}).get("limits", [])]}


def _spec(lim: dict, unit: str) -> str:
    """A limit as text in the report's display unit: ``P95 <= 104.5`` (the unit beside it)."""
    what = lim["statistic"].upper() if lim.get("statistic") else f"P{lim['percentile']:g}"
    sides = [f"<= {shown(lim['max'], unit)}" if lim["max"] is not None else "",
             f">= {shown(lim['min'], unit)}" if lim["min"] is not None else ""]
    return f"{what} " + " and ".join(x for x in sides if x)
