"""The error budget by contributor.

A contributor is a dispersed input (the two channels of an initial tilt or a bias are one
contributor), or a random source the run draws per sample: a random vibration's
realisation, the accelerometer noise, the fixes' noise. Its 1-sigma contribution to a metric
is the metric's standard deviation over a one-at-a-time run: the same samples, with the same
draws of that contributor, every other input at its nominal value and every other source
off. So each row is computed, not fitted. The RSS of the rows equals the full Monte-Carlo
sigma only where the contributors add linearly; where interaction or a peak's nonlinearity
breaks that, the row is flagged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from oscbudget.budget import nav_plan, simulate
from oscbudget.config.fields import labels
from oscbudget.config.schema import Dist, MissionProfile
from oscbudget.docstrings import shared
from oscbudget.metrics import engine_metric_names
from oscbudget.sampling import SampleSet, draw
from oscbudget.tiers import first_metric

#: samples of each one-at-a-time run (the first ones of the run, with their own draws)
BUDGET_SAMPLES = 1000
#: the RSS of the rows and the full sigma disagree beyond this fraction: flagged
RSS_TOLERANCE = 0.10

LABELS = labels()
NOISE_LABELS = {"gyro_arw": "gyro angle random walk", "gyro_bias_instability": "gyro bias instability",
                "gyro_rrw": "gyro rate random walk"}


@dataclass(frozen=True)
class Contributor:
    key: str
    label: str
    paths: tuple[str, ...]
    source: str | None = None  # "random_vibration" | "accelerometer_noise" | "fix_noise"


@shared
def contributors(profile: MissionProfile) -> list[Contributor]:
    """The budget table's rows: each dispersed input (the two channels of a tilt or a bias
    as one), and each random source the run draws per sample.

    Parameters
    ----------
    {shared: profile}

    Returns
    -------
    list of Contributor
    """
    noises = profile.gyro.errors.noises if profile.gyro.errors is not None else {}
    coefficient = {c.path: name for name, c in noises.items() if isinstance(c, Dist)}
    groups: dict[str, list[str]] = {}
    for d in profile.dispersed():
        if d.path not in coefficient:
            groups.setdefault(_term(d.path), []).append(d.path)
    out = [Contributor(k, LABELS.get(k, k), tuple(v)) for k, v in groups.items()]
    if profile.motion.random:
        out.append(Contributor("random_vibration", "random vibration (each sample's realisation)", (),
                               "random_vibration"))
    if profile.ins.accelerometer_noise > 0:
        out.append(Contributor("accelerometer_noise", "accelerometer noise", (), "accelerometer_noise"))
    for name, c in noises.items():  # a noise's row draws its coefficient too, where that is dispersed
        out.append(Contributor(name, NOISE_LABELS[name], (c.path,) if isinstance(c, Dist) else (), name))
    if profile.ins.aiding is not None:
        out.append(Contributor("fix_noise", "fix noise", (), "fix_noise"))
    return out


def _term(path: str) -> str:
    """The row a dispersed input belongs to: the channels of a tilt or a bias, and the case
    axes of a gyro error term, are one row."""
    path = path.removesuffix(".east_channel")
    head, _, tail = path.rpartition(".")
    return head if path.startswith("gyro.errors.") and tail in ("x", "y", "xy", "xz", "yx", "yz") else path


@shared
def headline_metrics(profile: MissionProfile) -> list[str]:
    """The metrics the budget table and the report lead with.

    {sections: profile -> names}
    """
    names = list(engine_metric_names(first_metric(profile)))
    if profile.ins.aiding is not None:
        names += ["nav.aided_position_error_peak", "nav.aided_position_error_final"]
    return names


@shared
def budget_table(profile: MissionProfile, progress: Callable[[int], None] | None = None) -> dict:
    """The budget table for summary.json: per contributor its 1-sigma contribution to
    each headline metric and its share of their sum of variances; the RSS of the rows beside
    the full Monte-Carlo sigma over the same samples, flagged where they disagree.

    Parameters
    ----------
    {shared: profile}
    progress : callable, optional
        progress(1) after each contributor's run.

    Returns
    -------
    dict
        samples, metrics, rows, totals, limits, note, rule [SI].
    """
    n = max(2, min(profile.run.samples, BUDGET_SAMPLES))  # two at least: a standard deviation needs them
    full = draw(profile, 0, n)
    plan = nav_plan(profile) if profile.navigated else None
    names = headline_metrics(profile)
    quiet = dataclasses.replace(profile, motion=dataclasses.replace(profile.motion, random=()))
    nominal = {d.path: np.full(n, d.nominal()) for d in profile.dispersed()}
    everything = simulate(profile, full, plan=plan).metrics
    scale = {k: float(np.max(np.abs(everything[k]))) for k in names}
    rows: list[dict[str, Any]] = []
    for c in contributors(profile):
        values = {k: (full.values[k] if k in c.paths else v) for k, v in nominal.items()}
        prof = profile if c.source == "random_vibration" else quiet
        noise = frozenset({c.source} if c.source else ())
        m = simulate(prof, SampleSet(full.index, values), plan=plan, noise=noise).metrics
        # a contribution below the metric's rounding (1e-9 of its size) is none: 0, not 3e-22
        rows.append({"key": c.key, "label": c.label, "sigma": {
            k: (sd if (sd := float(np.std(m[k], ddof=1))) > 1e-9 * scale[k] else 0.0) for k in names}})
        if progress:
            progress(1)
    var = {k: sum(r["sigma"][k] ** 2 for r in rows) for k in names}
    for r in rows:
        r["share"] = {k: (r["sigma"][k] ** 2 / var[k] if var[k] > 0 else 0.0) for k in names}
    totals = {}
    for k in names:
        sigma = float(np.std(everything[k], ddof=1))
        # a metric constant but for rounding (nothing that reaches it is dispersed) has no spread to split
        if sigma <= 1e-9 * scale[k]:
            sigma = 0.0
        rss = float(np.sqrt(var[k]))
        diff = abs(rss - sigma) / sigma if sigma > 0 else 0.0
        totals[k] = {"rss": rss, "sigma": sigma, "rss_over_sigma": rss / sigma if sigma > 0 else None,
                     "flag": bool(diff > RSS_TOLERANCE)}
    limits = []
    for lim in profile.limits:
        if lim.metric in names:
            limits.append({"metric": lim.metric, "percentile": lim.percentile, "max": lim.max, "min": lim.min})
    note = None if rows else "nothing is dispersed: every sample is the same, and there is no spread to split"
    return {"samples": n, "metrics": names, "rows": rows, "totals": totals, "limits": limits, "note": note,
            "rule": f"one-at-a-time runs of the first {n} samples with their own draws; flagged where the RSS of "
                    f"the rows and the full sigma differ by more than {RSS_TOLERANCE:.0%}"}
