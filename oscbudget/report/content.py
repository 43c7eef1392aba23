"""What a report says, from a results folder: one dictionary that both templates render, so
the HTML and the PDF hold the same numbers."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from oscbudget.analyses.sensitivity import rank_correlations
from oscbudget.analyses.stats import wilks_samples
from oscbudget.config.metrics import STATISTICS
from oscbudget.report import figures, navigation
from oscbudget.results.folder import TRACES, ResultsFolder

#: display scale per SI unit: (factor, unit shown)
SCALES = {"rad": (1e6, "urad"), "rad/s": (180 / math.pi * 3600, "deg/h"), "m": (1.0, "m"), "m/s": (1.0, "m/s"),
          "s": (1.0, "s"), "-": (1.0, "-")}


def num(x: float | None) -> str:
    """The one number format of both reports: 4 significant digits.

    Parameters
    ----------
    x : float or None
        [any unit].

    Returns
    -------
    str
        '-' for None or a non-finite value.
    """
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.4g}"


def shown(x: float | None, unit_si: str) -> str:
    """A value in its display unit (SCALES: one per quantity, in every table and figure
    of the report; summary.json stays SI).

    Parameters
    ----------
    x : float or None
        [SI].
    unit_si : str
        Its SI unit.

    Returns
    -------
    str
    """
    return num(None if x is None else x * SCALES.get(unit_si, (1.0, unit_si))[0])


def display_unit(unit_si: str) -> str:
    """The unit a quantity is shown in, in every table and figure of the report.

    Parameters
    ----------
    unit_si : str
        Its SI unit.

    Returns
    -------
    str
        The unit's symbol as the report shows it.
    """
    return SCALES.get(unit_si, (1.0, unit_si))[1]


def _load(outdir: Path) -> tuple[dict, pd.DataFrame, Any, str]:
    """The summary, the samples' columns the report shows (the drawn inputs, the headline and
    limited metrics: not every column of a large run), the traces and the profile."""
    folder = ResultsFolder(outdir)
    summary = folder.summary()
    want = set(shown_metrics(summary)) | {lim["metric"] for lim in summary.get("limits", [])}
    want |= set(navigation.columns_wanted(summary))
    frame = folder.columns([c for c in folder.column_names() if c.startswith("input.") or c in want])
    return summary, frame, folder.traces(), folder.profile_text()


def context(outdir: str | Path) -> dict:
    """Everything the report's templates show, from the results folder.

    Parameters
    ----------
    outdir : str or Path
        The results folder.

    Returns
    -------
    dict
        In display units (SCALES).
    """
    summary, frame, tr, profile_text = _load(Path(outdir))
    # a limit on a percentile of the metric (cep50 and cep95 are the radial error's P50 and P95)
    # is drawn on its histogram and sets its Wilks count; drms and the CEP rate are not percentiles
    # (each metric's list: a metric may have several, a P95 and a cep50, all drawn)
    limits: dict[str, list[dict]] = {}
    for lim in summary.get("limits", []):
        if lim.get("percentile") is not None:
            limits.setdefault(lim["metric"], []).append(lim)
    headline = shown_metrics(summary)
    figures = _figures(summary, frame, tr, limits, headline)
    nav, nav_figures = navigation.page(summary, frame, tr, profile_text)
    figures.update(nav_figures)
    return {
        "summary": summary, "name": summary["profile"]["name"], "sha256": summary["profile"]["sha256"],
        "profile_text": profile_text, "provenance": summary.get("provenance", {}),
        "stats": _stats_rows(summary, limits, headline), "headline": headline,
        "sensitivity": _sensitivity(frame, headline, summary.get("sensitivity")), "sens_metrics": headline,
        "sens_method": summary.get("sensitivity_method"),
        "figures": figures, "budget": budget_view(summary, frame),
        "figures_note": "" if tr is not None else (f"The folder holds no {TRACES}, so the figures of the samples' "
                                                   "histories are left out."),
        "limits": [_limit_view(lim, summary, frame) for lim in summary.get("limits", [])],
        "consistency": summary.get("consistency"), "agreement": summary.get("tier_agreement"),
        "datasheet": summary.get("datasheet"), "ode_text": _ode_text(summary.get("ode_step")),
        "notes": summary.get("physics_notes", {}), "num": num, "navigation": nav,
    }


def _stats_rows(summary: dict, limits: dict[str, list[dict]], headline: list[str]) -> list[dict]:
    """The statistics table: each metric in its display unit, and whether the run has the
    samples (Wilks) for its limits' percentiles (the most demanding of them), or P95 at 95 %."""
    rows = []
    for name, m in summary["metrics"].items():
        need, p, c = max((wilks_samples(lim["percentile"] / 100, lim["confidence"]), lim["percentile"] / 100,
                          lim["confidence"]) for lim in limits.get(name) or [{"percentile": 95.0, "confidence": 0.95}])
        u = m["unit"]
        rows.append({
            "name": name, "unit": display_unit(u), "mean": shown(m["mean"], u), "std": shown(m["std"], u),
            "p50": shown(m["p50"], u), "p95": shown(m["p95"], u), "p99": shown(m["p99"], u),
            "ci": f"[{shown(m['p95_ci'][0], u)}, {shown(m['p95_ci'][1], u)}]",
            "wilks": need, "wilks_at": f"P{100 * p:g} at {c:g}", "enough": summary["samples"] >= need,
            "headline": name in headline,
        })
    return rows


def _figures(summary: dict, frame: pd.DataFrame, tr: Any, limits: dict[str, list[dict]], headline: list[str]) -> dict:
    """The report's figures (SVG): the traces', the headline metrics' histograms and
    convergence, and the contrast with the conventional gyro."""
    metrics = summary["metrics"]
    figs = dict.fromkeys(("gyro", "position", "contrast", "allan"), "")  # each drawn where the results allow
    if tr is not None:
        closed = (summary.get("platform_loop") or {}).get("loop") == "closed"
        unit_si = "rad/s" if closed else metrics[headline[0]]["unit"]  # closed: W is the platform's drift
        scale, unit = SCALES[unit_si]
        what = ("gyro drift (the platform turns at minus it)" if closed else
                ("indicated angle error" if unit_si == "rad" else "indicated rate error"))
        figs["gyro"] = figures.gyro_envelope(tr["t"], tr["w"], unit, scale, what)
        nav = "nav_position" in tr
        unaided = horizontal(tr["nav_position"]) if nav else np.abs(tr["position"])
        aided = horizontal(tr["nav_aided_error"]) if "nav_aided_error" in tr else None
        figs["position"] = figures.position_error(
            tr["t"], unaided, aided, tr["nav_sigma"] if "nav_sigma" in tr else None,
            None if nav else np.abs(tr["conventional_position"]),
            [tuple(o) for o in (summary.get("aiding") or {}).get("outages", [])])
    panels = []
    for name in headline:
        scale, unit = SCALES[metrics[name]["unit"]]
        marks = [((lim["max"] if lim.get("max") is not None else lim["min"]) * scale, lim["percentile"])
                 for lim in limits.get(name, []) if lim.get("max") is not None or lim.get("min") is not None]
        panels.append((frame[name].to_numpy() * scale, name, unit, marks))
    allan = (summary.get("datasheet") or {}).get("allan")
    if allan:
        figs["allan"] = figures.allan_deviation(allan)
    figs["histograms"] = figures.histograms(panels)
    figs["convergence"] = figures.convergence({n: frame[n].to_numpy() for n in headline[:3]})
    pairs = [(n.split(".", 1)[1], n, "conventional." + n.split(".", 1)[1]) for n in headline if n.startswith("ins.")]
    pairs = [(s, a, b) for s, a, b in pairs if b in metrics]
    if pairs:
        figs["contrast"] = figures.contrast([s for s, _, _ in pairs], [metrics[a]["unit"] for _, a, _ in pairs],
                                            [metrics[a]["p95"] for _, a, _ in pairs],
                                            [metrics[b]["p95"] for _, _, b in pairs])
    return figs


def horizontal(error: np.ndarray) -> np.ndarray:
    """The horizontal (radial) error of a trace of position errors: the length of its last
    axis, one channel (single_axis: |x|) or north and east.

    Parameters
    ----------
    error : numpy.ndarray
        (..., channels) [m].

    Returns
    -------
    numpy.ndarray
        (...) [m].
    """
    return np.sqrt(np.sum(np.square(error), axis=-1))


def budget_view(summary: dict, frame: pd.DataFrame) -> dict | None:
    """The budget table in display units, with the limits' cells."""
    metrics = summary["metrics"]
    budget = summary.get("budget")
    budget_view = None
    if budget:
        budget_view = {
            "samples": budget["samples"], "rule": budget["rule"], "metrics": budget["metrics"],
            "note": budget.get("note"),
            "units": [display_unit(metrics[m]["unit"]) for m in budget["metrics"]],
            "rows": [{"label": r["label"], "cells": [{"sigma": shown(r["sigma"][m], metrics[m]["unit"]),
                                                       "share": f"{100 * r['share'][m]:.1f} %"}
                                                      for m in budget["metrics"]]} for r in budget["rows"]],
            "totals": [{"rss": shown(budget["totals"][m]["rss"], metrics[m]["unit"]),
                        "sigma": shown(budget["totals"][m]["sigma"], metrics[m]["unit"]),
                        "flag": budget["totals"][m]["flag"]} for m in budget["metrics"]],
            "limits": [_limit_view(lim, summary, frame) for lim in budget.get("limits", [])],
        }
        by_metric = {lv["metric"]: lv for lv in budget_view["limits"]}
        budget_view["limit_cells"] = [
            {"text": f"{by_metric[m]['kind']} {by_metric[m]['bound']} at {by_metric[m]['statistic']}",
             "margin": by_metric[m]["margin"], "ok": by_metric[m]["ok"]} if m in by_metric else None
            for m in budget["metrics"]]
    return budget_view


def shown_metrics(summary: dict) -> list[str]:
    """The metrics the report's figures and sensitivity show: the budget table's (the run's
    montecarlo.tiers.headline_metrics when it was written), else the summary's first six."""
    metrics = summary["metrics"]
    return [m for m in (summary.get("budget") or {}).get("metrics", []) if m in metrics] or list(metrics)[:6]


def _sensitivity(frame: pd.DataFrame, headline: list[str], found: dict | None = None) -> list[dict]:
    """The rank correlations of each sampled input with each headline metric
    (sensitivity.rank_correlations), the stronger of the signed and the folded shown, the
    folded marked |d|; beside each, the first-order index and its interval that summary.json
    holds (found: its sensitivity), and the total-order one where the run had the Saltelli
    design, whose random sources' factor is a row of its own."""
    inputs = [c for c in frame.columns if c.startswith("input.") and frame[c].nunique() > 1]
    if not (inputs or found) or len(frame) < 3:
        return []
    signed, folded = rank_correlations(inputs, headline, lambda name: frame[name].to_numpy())
    names = [c.removeprefix("input.") for c in inputs]
    names += [k for k in (found or {}).get(headline[0], {}) if k not in names]
    out = []
    for i, name in enumerate(names):
        cells = []
        for j in range(len(headline)):
            a, b = (signed[i, j], folded[i, j]) if i < len(inputs) else (math.nan, math.nan)
            use_b = math.isfinite(b) and (not math.isfinite(a) or abs(b) > abs(a))
            v = b if use_b else a
            text = "-" if not math.isfinite(v) else (f"|d| {v:+.2f}" if use_b else f"{v:+.2f}")
            idx = ((found or {}).get(headline[j], {}).get(name)) or {}
            cells.append({"text": text, "strength": abs(v) if math.isfinite(v) else 0.0,
                          "first": _index_text(idx, "first_order", "S1"), "total": _index_text(idx, "total_order", "ST")})
        out.append({"input": name, "rho": cells})
    return out


def _index_text(idx: dict, key: str, label: str) -> str:
    """An index with its interval, as the sensitivity table shows it ('' where there is none)."""
    v, ci = idx.get(key), idx.get(f"{key}_ci") or [None, None]
    if v is None:
        return ""
    return f"{label} {v:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if None not in ci else f"{label} {v:.2f}"


def _limit_view(lim: dict, summary: dict, frame: pd.DataFrame) -> dict:
    """A limit beside the run's estimate of its statistic (a percentile, or a navigation
    statistic from summary.json's navigation_statistics) and the margin left."""
    name, stat = lim["metric"], lim.get("statistic")
    bound = lim.get("max") if lim.get("max") is not None else lim.get("min")
    metrics = summary["metrics"]
    if stat is None:
        label = f"P{lim['percentile']:g}"
        est = float(np.percentile(frame[name], lim["percentile"])) if name in frame else None
        u = metrics[name]["unit"] if name in metrics else ""
    else:
        label = STATISTICS[stat].label
        entry = ((summary.get("navigation_statistics") or {}).get(name) or {}).get(stat) or {}
        est = entry.get("value")
        u = entry.get("unit") or STATISTICS[stat].unit
    margin = None
    if est is not None and bound is not None:
        margin = (bound - est) if lim.get("max") is not None else (est - bound)
    return {"metric": name, "statistic": label, "percentile": lim.get("percentile"), "bound": shown(bound, u),
            "kind": "max" if lim.get("max") is not None else "min", "estimate": shown(est, u),
            "margin": shown(margin, u), "ok": None if margin is None else margin >= 0, "unit": display_unit(u)}


def _ode_text(step: dict | None) -> str:
    """What the report says of the ODE tier's step (summary.json's ode_step)."""
    if step is None:
        return ""
    head = f"The step is {step['phase_rad']:.3g} rad of each sample's fastest frequency"
    if step["tolerance"] is None:
        return (f"{head} (run.ode_tolerance not given): on the shipped and test cases this holds the reading to "
                "4e-9 to 4e-6 of its peak; run.ode_tolerance has the step measured and held to a tolerance.")
    return (f"{head}, the longest that held the reading within run.ode_tolerance = {step['tolerance']:g} of its "
            f"peak on the run's first {step['pilot_samples']} samples: {step['measured_error']:.2g} there, "
            "against the same samples at half the step.")
