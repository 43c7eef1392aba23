"""The error budget by contributor.

A contributor is a dispersed input (the two channels of an initial tilt or a bias are one
contributor), or a random source the run draws per sample: a random vibration's
realisation, the accelerometer noise, the fixes' noise. Its 1-sigma contribution to a metric
is the metric's standard deviation over a one-at-a-time run: the same samples, with the same
draws of that contributor, every other input at its nominal value and every other source
off. So each row is computed, not fitted. The RSS of the rows equals the full Monte-Carlo
sigma only where the contributors add linearly; where interaction or a peak's nonlinearity
breaks that, the row is flagged.

A one-at-a-time run of a single dispersed input is a function of that one value, so its row
is not run sample by sample: the metrics are computed at a few of the samples (the least and
greatest value, the quartiles, then midpoints) and interpolated monotonically (PCHIP) in
between, each interval halved until the value computed at its midpoint lies within
INTERPOLATION_TOLERANCE of the row's sigma (or SIGMA_FLOOR of the metric's full sigma)
of the one interpolated there. Then the
interpolant is within that of the run at every sample the checks bound, and so is the row's
sigma (the standard deviation's triangle inequality). An input that enters linearly (a tilt,
a bias, x_c in the linear regime) is proved so by its first four midpoints: nine samples.
Several channels (a tilt on two axes), a noise and a random vibration are run sample by
sample, over the run's first budget_samples samples.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from oscbudget.config.fields import labels
from oscbudget.config.schema import Dist, MissionProfile
from oscbudget.montecarlo.run import nav_plan, simulate
from oscbudget.montecarlo.tiers import headline_metrics
from oscbudget.navigation.plan import NavPlan
from oscbudget.sampling import SampleSet, draw

#: a computed midpoint within this fraction of the row's sigma of the interpolated one closes
#: its interval: 1 %, below the 2.2 % standard error of a sigma from 1,000 samples
INTERPOLATION_TOLERANCE = 0.01
#: ... or within this fraction of the metric's full sigma, where that is larger: a row of 1e-3
#: of the full sigma holds 1e-6 of its variance, and its roughness (the grid of output
#: points under a segment's timing) is not worth running sample by sample
SIGMA_FLOOR = 1e-3
#: the samples a single input's interpolation starts from: the least, the quartiles, the greatest
FIRST_NODES = 5
#: the RSS of the rows and the full sigma disagree beyond this fraction: flagged
RSS_TOLERANCE = 0.10

LABELS = labels()
#: the rows of the random sources a sample draws (MissionProfile.random_sources)
SOURCE_LABELS = {"random_vibration": "random vibration (each sample's realisation)",
                 "accelerometer_noise": "accelerometer noise", "gyro_arw": "gyro angle random walk",
                 "gyro_bias_instability": "gyro bias instability", "gyro_rrw": "gyro rate random walk",
                 "fix_noise": "fix noise"}


@dataclass(frozen=True)
class Contributor:
    key: str
    label: str
    paths: tuple[str, ...]
    source: str | None = None  # "random_vibration" | "accelerometer_noise" | "fix_noise"


def contributors(profile: MissionProfile) -> list[Contributor]:
    """The budget table's rows: each dispersed input (the two channels of a tilt or a bias
    as one), and each random source the run draws per sample.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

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
    for source in profile.random_sources:  # a noise's row draws its coefficient too, where that is dispersed
        c = noises.get(source)
        out.append(Contributor(source, SOURCE_LABELS[source], (c.path,) if isinstance(c, Dist) else (), source))
    return out


def _term(path: str) -> str:
    """The row a dispersed input belongs to: the channels of a tilt or a bias, and the case
    axes of a gyro error term, are one row."""
    path = path.removesuffix(".east_channel")
    head, _, tail = path.rpartition(".")
    return head if path.startswith("gyro.errors.") and tail in ("x", "y", "xy", "xz", "yx", "yz") else path


def budget_table(profile: MissionProfile, progress: Callable[[int], None] | None = None,
                 everything: Mapping[str, np.ndarray] | None = None) -> dict:
    """The budget table for summary.json: per contributor its 1-sigma contribution to
    each headline metric and its share of their sum of variances; the RSS of the rows beside
    the full Monte-Carlo sigma over the same samples, flagged where they disagree.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    progress : callable, optional
        progress(1) after each contributor's row.
    everything : mapping of str to numpy.ndarray, optional
        The run's own metrics (BudgetResult.metrics): their first samples are the full
        sigma's, not run again.

    Returns
    -------
    dict
        samples, metrics, rows (each with the samples it ran), totals, limits, note, rule [SI].
    """
    n = max(2, min(profile.run.samples, profile.run.budget_samples))  # two at least: a standard deviation
    full = draw(profile, 0, n)
    plan = nav_plan(profile) if profile.navigated else None
    names = headline_metrics(profile)
    if everything is None or profile.run.samples < n:  # a run of one sample: the table runs two
        everything = simulate(profile, full, plan=plan).metrics
    total = {k: np.asarray(everything[k][:n], dtype=float) for k in names}
    scale = {k: float(np.max(np.abs(total[k]))) for k in names}
    floor = {k: max(SIGMA_FLOOR * float(np.std(total[k], ddof=1)), 1e-9 * scale[k]) for k in names}
    found = _rows(profile, full, plan, names, floor, progress)
    rows: list[dict[str, Any]] = []
    for c in contributors(profile):
        m, ran = found[c.key]
        # a contribution below the metric's rounding (1e-9 of its size) is none: 0, not 3e-22
        rows.append({"key": c.key, "label": c.label, "ran": ran, "sigma": {
            k: (sd if (sd := float(np.std(m[k], ddof=1))) > 1e-9 * scale[k] else 0.0) for k in names}})
    return _table(profile, n, names, rows, total, scale)


def _table(profile: MissionProfile, n: int, names: list[str], rows: list[dict[str, Any]],
           total: dict[str, np.ndarray], scale: dict[str, float]) -> dict:
    """The shares, the totals against the full sigma, the limits and the rule around the rows."""
    var = {k: sum(r["sigma"][k] ** 2 for r in rows) for k in names}
    for r in rows:
        r["share"] = {k: (r["sigma"][k] ** 2 / var[k] if var[k] > 0 else 0.0) for k in names}
    totals = {}
    for k in names:
        sigma = float(np.std(total[k], ddof=1))
        # a metric constant but for rounding (nothing that reaches it is dispersed) has no spread to split
        if sigma <= 1e-9 * scale[k]:
            sigma = 0.0
        rss = float(np.sqrt(var[k]))
        diff = abs(rss - sigma) / sigma if sigma > 0 else 0.0
        totals[k] = {"rss": rss, "sigma": sigma, "rss_over_sigma": rss / sigma if sigma > 0 else None,
                     "flag": bool(diff > RSS_TOLERANCE)}
    limits = []
    for lim in profile.limits:  # a percentile's (cep50 and cep95 are the radial error's): drms and the rate are not
        if lim.metric in names and lim.percentile is not None:
            limits.append({"metric": lim.metric, "percentile": lim.percentile, "statistic": lim.statistic,
                           "max": lim.max, "min": lim.min})
    note = None if rows else "nothing is dispersed: every sample is the same, and there is no spread to split"
    return {"samples": n, "metrics": names, "rows": rows, "totals": totals, "limits": limits, "note": note,
            "rule": f"one-at-a-time runs over the first {n} samples: a single dispersed input computed at the "
                    f"samples its interpolation needs (PCHIP in its value, each interval checked at its midpoint "
                    f"to {INTERPOLATION_TOLERANCE:.0%} of the row's sigma), every other contributor at each "
                    f"sample; flagged where the RSS of the rows and the full sigma differ by more than "
                    f"{RSS_TOLERANCE:.0%}"}


Metrics = dict[str, np.ndarray]


def _rows(profile: MissionProfile, full: SampleSet, plan: NavPlan | None, names: list[str],
          floor: dict[str, float], progress: Callable[[int], None] | None) -> dict[str, tuple[Metrics, int]]:
    """Each contributor's one-at-a-time metrics over the samples, and how many it ran."""
    quiet = dataclasses.replace(profile, motion=dataclasses.replace(profile.motion, random=()))
    nominal = {d.path: np.full(len(full), d.nominal()) for d in profile.dispersed()}
    single = [c for c in contributors(profile) if c.source is None and len(c.paths) == 1]
    out = _interpolated(quiet, full, nominal, single, (plan, names, floor), progress)
    for c in contributors(profile):
        if c.key in out:
            continue
        values = {k: (full.values[k] if k in c.paths else v) for k, v in nominal.items()}
        prof = profile if c.source == "random_vibration" else quiet
        noise = frozenset({c.source} if c.source else ())
        m = simulate(prof, SampleSet(full.index, values), plan=plan, noise=noise).metrics
        out[c.key] = ({k: m[k] for k in names}, len(full))
        if progress:
            progress(1)
    return out


def _interpolated(quiet: MissionProfile, full: SampleSet, nominal: dict[str, np.ndarray], single: list[Contributor],
                  setting: tuple[NavPlan | None, list[str], dict[str, float]],
                  progress: Callable[[int], None] | None) -> dict[str, tuple[Metrics, int]]:
    """The rows of single dispersed inputs by adaptive interpolation (the module's rule;
    floor: each metric's least tolerance, SIGMA_FLOOR of its full sigma):
    each round guesses every open interval's midpoint from the points known, computes the
    midpoints of every contributor as one block, and closes the intervals guessed right."""
    plan, names, floor = setting
    n = len(full)
    order = {c.key: np.argsort(full.values[c.paths[0]], kind="stable") for c in single}
    x = {c.key: full.values[c.paths[0]][order[c.key]] for c in single}  # each input's values, sorted
    known: dict[str, dict[int, np.ndarray]] = {c.key: {} for c in single}  # sorted position -> metrics
    first = [int(v) for v in np.unique(np.round(np.linspace(0, n - 1, FIRST_NODES)))]
    _compute(quiet, full, nominal, single, order, {c.key: first for c in single}, known, plan, names)
    intervals = {c.key: [(a, b) for a, b in zip(first[:-1], first[1:], strict=True) if b - a > 1] for c in single}
    while any(intervals.values()):
        mids = {key: [(a + b) // 2 for a, b in v] for key, v in intervals.items()}
        guess = {key: _fit(x[key], known[key], mids[key]) for key in mids}
        _compute(quiet, full, nominal, single, order, mids, known, plan, names)
        for key, v in intervals.items():
            sd = np.std(_fit(x[key], known[key], None), axis=0, ddof=1)
            tol = np.maximum(INTERPOLATION_TOLERANCE * sd, [floor[k] for k in names])
            still: list[tuple[int, int]] = []
            for (a, b), m, g in zip(v, mids[key], guess[key], strict=True):
                if not np.all(np.abs(known[key][m] - g) <= tol):
                    still += [(lo, hi) for lo, hi in ((a, m), (m, b)) if hi - lo > 1]
            intervals[key] = still
    out = {}
    for c in single:
        f = _fit(x[c.key], known[c.key], None)
        back = np.empty(n, dtype=np.int64)
        back[order[c.key]] = np.arange(n)
        out[c.key] = ({k: f[back, j] for j, k in enumerate(names)}, len(known[c.key]))
        if progress:
            progress(1)
    return out


def _fit(x: np.ndarray, known: dict[int, np.ndarray], at: list[int] | None) -> np.ndarray:
    """The metrics at sorted positions at (None: all), interpolated by PCHIP in the input's
    value x (sorted) through the known positions, exact at those."""
    pos = np.array(sorted(known))
    F = np.array([known[int(q)] for q in pos])
    where = np.arange(x.size) if at is None else np.asarray(at, dtype=np.int64)
    xs, first = np.unique(x[pos], return_index=True)  # an input's tied values give the same metrics
    if xs.size < 2:
        f = np.repeat(F[:1], where.size, axis=0)
    else:
        f = PchipInterpolator(xs, F[first], axis=0)(x[where])
    hit = np.searchsorted(pos, where)
    exact = (hit < pos.size) & (pos[np.minimum(hit, pos.size - 1)] == where)
    f[exact] = F[hit[exact]]
    return f


def _compute(quiet: MissionProfile, full: SampleSet, nominal: dict[str, np.ndarray], single: list[Contributor],  # noqa: PLR0913  (the breakdown's working tables, from its one caller _interpolated; a candidate for one dataclass)
             order: dict[str, np.ndarray], ask: dict[str, list[int]], known: dict[str, dict[int, np.ndarray]],
             plan: NavPlan | None, names: list[str]) -> None:
    """Run the asked sorted positions of every single input's one-at-a-time run as one block
    (each its sample's value of that input, everything else nominal and quiet) into known."""
    rows = [(c, q, int(order[c.key][q])) for c in single for q in ask.get(c.key, ())]
    if not rows:
        return
    values = {k: np.full(len(rows), v[0]) for k, v in nominal.items()}
    for r, (c, _, j) in enumerate(rows):
        values[c.paths[0]][r] = full.values[c.paths[0]][j]
    index = np.array([full.index[j] for _, _, j in rows], dtype=np.int64)
    m = simulate(quiet, SampleSet(index, values), plan=plan, noise=frozenset()).metrics
    F = np.stack([np.asarray(m[k], dtype=float) for k in names], axis=1)
    for r, (c, q, _) in enumerate(rows):
        known[c.key][q] = F[r]
