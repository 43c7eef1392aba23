"""The gate: the budget's limits as a check that fails a build only when the evidence says so.

A limit is `{metric, percentile, max | min, confidence}` (both max and min for a two-sided
spec). Its verdict comes from distribution-free one-sided bounds on the percentile at the
limit's confidence (stats.quantile_bounds): a max limit *passes* when the upper bound is
below it, *fails* when the lower bound is above it, and is *inconclusive* otherwise, with
the number of samples that would decide it at the current estimate. A min limit mirrors
this; a two-sided one needs both sides to pass. A limit may name a navigation statistic of a
radial metric in place of a percentile (`statistic: cep50`, config.metrics.STATISTICS),
judged the same way from that statistic's one-sided bounds (`judge_statistic`): cep50 and
cep95 are the P50 and P95, judged as those; drms and twice_drms by the mean square's
chi-square bounds, cep_rate by its bootstrap standard error (analyses.navigation). `run --gate --until-decided` grows the run at
a fixed schedule (`looks`) and judges each look at its share of 1 - confidence (`spending`,
`until_decided`: the derivation is there), so that the looks together keep the verdict at
the limit's confidence.

Against a baseline run, each gated metric's percentile is compared: the relative change with
a bootstrap interval, and a two-sample test of the percentile itself (the samples of each run
beyond the pooled percentile, compared by Fisher's exact test, one-sided the worse way; a
Kolmogorov-Smirnov test looks at the whole distribution and misses a tail that spreads about
an unchanged centre: p = 0.10 against 0.006 for 5,000 normal samples spread 5 % wider). A metric regresses only when it moved the worse way by more than the
tolerance *and* the move is significant (the interval excludes zero and the test rejects
equality at 5 %), so two runs of one design with different seeds do not fail, and a real
shift does once there are samples enough to see it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.etree import ElementTree as ET

import numpy as np
from scipy import stats as sps

from oscbudget.analyses import navigation
from oscbudget.analyses.stats import METRICS, order_bounds, order_bounds_many
from oscbudget.config.fields import MAX_SAMPLES
from oscbudget.config.metrics import STATISTICS

if TYPE_CHECKING:
    from oscbudget.config.schema import Limit, MissionProfile
    from oscbudget.results.folder import ResultsFolder

PASS, FAIL, INCONCLUSIVE = "pass", "fail", "inconclusive"
EXIT_CODES = {PASS: 0, FAIL: 1, INCONCLUSIVE: 3}
#: significance of the regression test and the bootstrap interval
ALPHA = 0.05
BOOTSTRAP = 2000
BOOTSTRAP_SEED = 20261213


@dataclass(frozen=True)
class LimitVerdict:
    """One limit judged: the estimate of the percentile, its one-sided bounds at the
    limit's confidence, the margin (positive: inside the limit) and the verdict.

    Attributes
    ----------
    metric : str
        The metric's name (DESIGN.md).
    unit : str
        Its SI unit.
    percentile : float or None
        The percentile limited, 0 to 100 [-] (a statistic's own for cep50 and cep95; None for
        drms, twice_drms and cep_rate).
    max, min : float or None
        The limit's upper and lower bound, where given [SI].
    confidence : float
        The confidence the limit was judged at (a look's share of it, for a run grown
        until decided) [-].
    line : int or None
        The limit's line in its file.
    source : str
        Where the limit comes from, for messages.
    samples : int
        The samples judged [-].
    estimate : float
        The percentile's estimate from the samples [SI].
    lower, upper : float or None
        The percentile's one-sided distribution-free bounds at the confidence (None where
        the samples are too few for one) [SI].
    margin : float
        How far the estimate is inside the limit (negative: outside) [SI].
    verdict : str
        ``"pass"``, ``"fail"`` or ``"inconclusive"``.
    needed : int or None
        For an inconclusive limit, the samples that would decide it 9 times in 10 (None:
        no run of up to 100,000,000 samples would) [-].
    statistic : str or None
        The navigation statistic limited (config.metrics.STATISTICS), None for a percentile.
    note : str or None
        Why a limit that could not be judged is inconclusive (a cep_rate without a rate or an
        interval), in place of the samples that would decide it.
    """

    metric: str
    unit: str
    percentile: float | None
    max: float | None
    min: float | None
    confidence: float
    line: int | None
    source: str
    samples: int
    estimate: float
    lower: float | None
    upper: float | None
    margin: float
    verdict: str
    needed: int | None  # samples that would decide an inconclusive limit 9 times in 10 (None: none would)
    statistic: str | None = None
    note: str | None = None

    @property
    def spec(self) -> str:
        """The limit as text: ``P95 <= 2000``, ``CEP50 <= 1852``."""
        parts = [f"<= {self.max:.4g}" if self.max is not None else "", f">= {self.min:.4g}" if self.min is not None else ""]
        what = STATISTICS[self.statistic].label if self.statistic else f"P{self.percentile:g}"
        return f"{what} " + " and ".join(p for p in parts if p)

    def message(self) -> str:
        """The verdict in one line, with its numbers and the limit's line.

        Returns
        -------
        str
            The metric, the limit, the estimate, its bounds, the margin and the verdict; for
            an inconclusive one, the samples that would decide it.
        """
        lo = "-" if self.lower is None else f"{self.lower:.4g}"
        hi = "-" if self.upper is None else f"{self.upper:.4g}"
        where = f"{self.source} line {self.line}" if self.line else self.source
        text = (f"{self.metric} {self.spec} {self.unit}: estimate {self.estimate:.4g}, {self.confidence:g} one-sided "
                f"bounds [{lo}, {hi}] from {self.samples} samples, margin {self.margin:.4g}: {self.verdict.upper()} "
                f"(limit at {where})")
        if self.verdict == INCONCLUSIVE and self.note:
            text += f"; {self.note}"
        elif self.verdict == INCONCLUSIVE:
            text += (f"; at least {self.needed} samples are needed: {navigation.FEW_SAMPLES}"
                     if self.needed and self.statistic in NO_INTERVAL_BELOW and self.samples < navigation.MIN_SAMPLES
                     else f"; about {self.needed} samples would decide it (9 times in 10)" if self.needed
                     else f"; no run of up to {MAX_SAMPLES:,} samples (the most a run takes) would decide it 9 times "
                          "in 10: the estimate sits too close to the limit")
        return text


def judge(values: np.ndarray, *, metric: str, unit: str, percentile: float, max: float | None, min: float | None,
          confidence: float, line: int | None = None, source: str = "the profile", count_needed: bool = True) -> LimitVerdict:
    """The verdict of one limit on the samples of its metric: pass where the percentile's
    one-sided bound at the limit's confidence lies inside the limit, fail where the other
    bound lies outside, inconclusive otherwise, with the samples that would decide it.

    Parameters
    ----------
    values : numpy.ndarray
        The metric over the samples [SI].
    metric : str
        Its name.
    unit : str
        Its SI unit.
    percentile : float
        The limit's percentile, 0 < percentile < 100 [-].
    max, min : float or None
        The limit's bounds [SI].
    confidence : float
        The confidence a pass or a fail needs [-].
    line : int, optional
        The limit's line in its file.
    source : str
        Where the limit comes from.
    count_needed : bool
        Count the samples that would decide an inconclusive limit (False: needed is None,
        for a look that is not the last).

    Returns
    -------
    LimitVerdict
    """
    v = np.asarray(values, dtype=float)
    p = percentile / 100.0
    xs = np.sort(v)  # once, for the bounds and for the limit's level
    est = float(np.percentile(xs, percentile))
    rank_lo, rank_hi = _ranks(xs.size, p, confidence)
    lo = float(xs[rank_lo - 1]) if rank_lo else None
    hi = float(xs[rank_hi - 1]) if rank_hi else None
    if xs.size > 1:  # the limit's level in the empirical distribution, interpolated as np.percentile is
        def level(x: float) -> float:
            return float(np.interp(x, xs, np.linspace(0.0, 1.0, xs.size)))
    else:  # one sample: the empirical distribution's step
        def level(x: float) -> float:
            return 1.0 if x >= xs[0] else 0.0
    sides = []  # (passes, fails, margin, the limit's level in the empirical distribution, upper side)
    if max is not None:
        sides.append((hi is not None and hi < max, lo is not None and lo > max, max - est, level(max), True))
    if min is not None:
        sides.append((lo is not None and lo > min, hi is not None and hi < min, est - min, level(min), False))
    if any(f for _, f, _, _, _ in sides):
        verdict = FAIL
    elif all(ok for ok, _, _, _, _ in sides):
        verdict = PASS
    else:
        verdict = INCONCLUSIVE
    margin = float(np.min([m for _, _, m, _, _ in sides]))
    needed = None
    if verdict == INCONCLUSIVE and count_needed:
        needed = _samples_to_decide(p, confidence, [(f, up) for ok, _, _, f, up in sides if not ok])
    return LimitVerdict(metric, unit, percentile, max, min, confidence, line, source, int(v.size), est, lo, hi, margin,
                   verdict, needed)


def judge_statistic(values: np.ndarray | None, *, metric: str, statistic: str, max: float | None,
                    min: float | None, confidence: float, line: int | None = None, source: str = "the profile",
                    count_needed: bool = True, rate: navigation.Rate | None = None) -> LimitVerdict:
    """The verdict of one limit on a navigation statistic of a radial metric
    (config.metrics.STATISTICS), from the statistic's one-sided bounds at the limit's
    confidence as `judge` takes a percentile's: pass where the bound lies inside the limit,
    fail where the other bound lies outside, inconclusive otherwise.

    cep50 and cep95 are the P50 and P95 and are judged as those (`judge`: distribution-free).
    drms and twice_drms take the mean square's chi-square bounds (analyses.navigation.
    drms_bounds), cep_rate slope -/+ z se (analyses.navigation.Rate): both asymptotic, not
    distribution-free. The samples that would decide an inconclusive one come from the
    normal approximation of the estimate: its standard error falls as 1 / sqrt(N), so N =
    ((z_c + z_0.9) sd / |limit - estimate|)^2 (sd: of r^2 against the limit's mean square for
    the DRMS, sqrt(N) se for the rate).

    Parameters
    ----------
    values : numpy.ndarray or None
        The radial metric over the samples [m] (not read for cep_rate).
    metric : str
        Its name (config.metrics.RADIAL).
    statistic : str
        cep50, cep95, drms, twice_drms or cep_rate.
    max, min : float or None
        The limit's bounds [SI: m, or m/s for cep_rate].
    confidence : float
        The confidence a pass or a fail needs [-].
    line : int, optional
        The limit's line in its file.
    source : str
        Where the limit comes from.
    count_needed : bool
        Count the samples that would decide an inconclusive limit.
    rate : analyses.navigation.Rate, optional
        The metric's CEP rate (needed for cep_rate).

    Returns
    -------
    LimitVerdict
    """
    spec = STATISTICS[statistic]
    if spec.percentile is not None:
        v = judge(np.asarray(values, dtype=float), metric=metric, unit=spec.unit, percentile=spec.percentile, max=max,
                  min=min, confidence=confidence, line=line, source=source, count_needed=count_needed)
        return dataclasses.replace(v, statistic=statistic)
    if statistic == "cep_rate":
        assert rate is not None
        n, est = rate.n, rate.slope
        lo, hi = rate.bounds(confidence)
        spread = (rate.se or 0.0) * math.sqrt(n)

        def gap(limit: float) -> tuple[float, float]:
            return abs(limit - est), spread
    else:
        r = np.asarray(values, dtype=float)
        n = int(r.size)
        est, lo, hi = navigation.statistic_bounds(statistic, r, confidence)
        ms, sd = navigation.mean_square_spread(r)
        k = 2.0 if statistic == "twice_drms" else 1.0

        def gap(limit: float) -> tuple[float, float]:  # in the mean square, whose spread is sd
            return abs((limit / k) ** 2 - ms), sd
    verdict, margin, open_sides = _verdict(est, lo, hi, max, min)
    needed = None
    if verdict == INCONCLUSIVE and count_needed:
        needed = _samples_by_spread([gap(b) for b in open_sides], confidence, n)
    return LimitVerdict(metric, spec.unit, spec.percentile, max, min, confidence, line, source, n, est, lo, hi,
                        margin, verdict, needed, statistic)


def _verdict(est: float, lo: float | None, hi: float | None, max: float | None,
             min: float | None) -> tuple[str, float, list[float]]:
    """A limit's verdict from an estimate's one-sided bounds, as `judge` decides it; its
    margin, and the bounds of the limit not passed yet."""
    sides = []  # (passes, fails, margin, the limit's bound)
    if max is not None:
        sides.append((hi is not None and hi < max, lo is not None and lo > max, max - est, max))
    if min is not None:
        sides.append((lo is not None and lo > min, hi is not None and hi < min, est - min, min))
    if any(f for _, f, _, _ in sides):
        verdict = FAIL
    elif all(ok for ok, _, _, _ in sides):
        verdict = PASS
    else:
        verdict = INCONCLUSIVE
    return verdict, float(np.min([m for _, _, m, _ in sides])), [b for ok, _, _, b in sides if not ok]


#: the statistics given no interval below analyses.navigation.MIN_SAMPLES
NO_INTERVAL_BELOW = ("drms", "twice_drms", "cep_rate")


def _samples_by_spread(gaps: list[tuple[float, float]], confidence: float, n: int) -> int | None:
    """The samples at which an estimate of standard error sd / sqrt(N) clears each
    (gap, sd) with probability DECIDE_POWER at one-sided `confidence`: ((z_c + z_p) sd /
    gap)^2, at least n + 1 (the limit is undecided at n) and at least
    analyses.navigation.MIN_SAMPLES (no interval is given below it; at N = 1 the spread is
    unknown and that minimum is the count); None where a gap is zero or the count passes
    MAX_SAMPLES."""
    z = float(sps.norm.ppf(confidence) + sps.norm.ppf(DECIDE_POWER))
    worst = max(n + 1, navigation.MIN_SAMPLES)
    for g, sd in gaps:
        if g <= 0:
            return None
        need = (z * sd / g) ** 2
        if need > MAX_SAMPLES:
            return None
        worst = max(worst, math.ceil(need))
    return worst


#: the bounds' ranks, remembered: a sequential gate and its simulation ask for the same few
_ranks = functools.lru_cache(maxsize=1024)(order_bounds)

#: the probability with which the samples the gate asks for decide a limit
DECIDE_POWER = 0.9


def _samples_to_decide(p: float, confidence: float, sides: list[tuple[float, bool]]) -> int | None:
    """Samples with which the one-sided bound would clear the limit with probability
    DECIDE_POWER, if the distribution is as estimated: exactly, from the binomial. The limit
    sits at level f of the empirical CDF (interpolated as np.percentile interpolates), so at N
    samples the count B below it is Binomial(N, f). Where f > p the upper bound x_(u) must fall
    below the limit, B >= u(N); where f < p the lower bound x_(l) must rise above it,
    B <= l(N) - 1 (u, l the ranks of stats.order_bounds). Where f = 1 (the limit beyond every
    sample) that is Wilks' N; f = p decides never, nor a count past MAX_SAMPLES (None)."""
    worst = 0
    for f, _ in sides:
        need = None if f == p else _decide(p, confidence, f)
        if need is None:
            return None
        worst = max(worst, need)
    return worst


def _decide(p: float, confidence: float, f: float, cap: int = MAX_SAMPLES) -> int | None:
    """The fewest N at which P(the bound clears the limit at level f) >= DECIDE_POWER. The
    probability climbs with N but steps up and down with the bound's integer rank, so a
    doubling search and a bisection find where it climbs through DECIDE_POWER, and every N in
    the DECIDE_WINDOW below that is looked at for the first that reaches it. None where even
    cap samples (the most a run takes) would not."""

    def power(ns: np.ndarray) -> np.ndarray:
        lo, up = order_bounds_many(ns, p, confidence)
        if f > p:
            return np.where(up > 0, sps.binom.sf(up - 1, ns, f), 0.0)
        return np.where(lo > 0, sps.binom.cdf(lo - 1, ns, f), 0.0)

    def ok(n: int) -> bool:
        return bool(power(np.array([n]))[0] >= DECIDE_POWER)

    n = 1
    while not ok(n):
        if n >= cap:
            return None
        n = min(2 * n, cap)
    a, b = n // 2, n
    while b - a > 1:
        m = (a + b) // 2
        a, b = (a, m) if ok(m) else (m, b)
    ns = np.arange(max(1, b - DECIDE_WINDOW), b + 1)
    return int(ns[np.flatnonzero(power(ns) >= DECIDE_POWER)[0]])


#: how far below the bisection's N the first N that decides is looked for (the rank's steps
#: repeat every 1 / (1 - p) samples or so: 20 at P95, 100 at P99)
DECIDE_WINDOW = 1000


#: --until-decided's default cap, in multiples of the run's samples (five looks: N, 2N, .. 16N)
GROWTH = 16


def looks(first: int, cap: int) -> list[int]:
    """The sample counts at which `run --gate --until-decided` judges the limits: the run's
    own, doubled at each look, and the cap last. The schedule is fixed before any sample is
    seen, which the error bound of `until_decided` needs.

    Parameters
    ----------
    first : int
        The run's samples [-].
    cap : int
        The most samples the run may grow to [-].

    Returns
    -------
    list of int
        Increasing sample counts, the last `max(first, cap)`.
    """
    ns = [first]
    while ns[-1] < cap:
        ns.append(min(2 * ns[-1], cap))
    return ns


def spending(schedule: Sequence[int]) -> list[float]:
    """The share of each limit's error allowance 1 - confidence spent at each look: the
    linear alpha-spending function alpha(t) = alpha t of Lan and DeMets over the information
    fraction t = n / cap, so look k spends (n_k - n_(k-1)) / cap, the first n_1 / cap, and
    the shares sum to one. The late looks, where a close limit is decided, get the most.

    Parameters
    ----------
    schedule : sequence of int
        The looks' sample counts, increasing (from `looks`).

    Returns
    -------
    list of float
        One share per look [-], summing to 1.
    """
    cap = schedule[-1]
    return [(b - a) / cap for a, b in zip([0, *schedule[:-1]], schedule, strict=True)]


def until_decided(draw: Callable[[int], Mapping[str, np.ndarray]], limits: Sequence[Mapping[str, Any]],
                  schedule: Sequence[int], count_needed: bool = True, earliest: int = 0) -> tuple[int, list[LimitVerdict]]:
    """Judge the limits at each look of the schedule until every one is pass or fail, or
    the last look is reached.

    At look k a limit of confidence c is judged (`judge`) at confidence
    1 - (1 - c) s_k, s_k its share from `spending`. Why the verdict keeps the limit's
    confidence: a wrong pass needs the percentile's upper bound below the limit while the
    true percentile is at or above it. At one look that happens with probability at most
    (1 - c) s_k (the bound's distribution-free coverage), so over all the looks, whatever
    the look the run stops at, with probability at most the sum, (1 - c) sum_k s_k = 1 - c
    (Boole's inequality; a wrong fail likewise, by the lower bound). The stopping depends on
    the data and the bound still holds, since the stopped look's verdict is one of the
    looks' verdicts; what it needs is a schedule fixed in advance. Every limit is judged
    at every look, and the run stops when all are decided at the same look, so the verdicts
    returned are those `judge` gives on that look's samples.

    A statistic limit is judged at each look as `judge_statistic` judges it: cep50 and cep95
    are percentiles and keep the bound above exactly; drms, twice_drms and cep_rate have
    asymptotic bounds (a chi-square, a bootstrap standard error), so the bound holds as far
    as those do. A cep_rate needs the run's own CEP history, which the metrics of a run
    (montecarlo.run.Metrics) carry.

    Parameters
    ----------
    draw : callable
        draw(n) -> {metric: values}, at least n values each: the run grown to n samples.
    limits : sequence of mapping
        Each with the keys of `judge` (metric, unit, percentile, max, min, confidence, line,
        source), and statistic where one is limited.
    schedule : sequence of int
        The looks (from `looks`).
    count_needed : bool
        At the last look, count the samples that would decide an inconclusive limit.
    earliest : int
        The first look taken (a run resumed with more samples than the looks before it
        holds them already: it is not cut back to them). The looks before it are not
        taken and their shares go unspent, which keeps the bound above: it sums over the
        looks taken.

    Returns
    -------
    tuple of (int, list of LimitVerdict)
        The look the run stopped at (its index in schedule) and its verdicts.
    """
    shares = spending(schedule)
    earliest = min(earliest, len(schedule) - 1)
    for k, (n, share) in enumerate(zip(schedule, shares, strict=True)):
        if k < earliest:
            continue
        values = draw(n)
        last = k == len(schedule) - 1
        rates = _rates_of(values, n)
        column = functools.partial(_first, values, n)
        verdicts = [_judge_spec(lim, column, spent(lim["confidence"], share), rates, count_needed=last and count_needed)
                    for lim in limits]
        if last or all(v.verdict != INCONCLUSIVE for v in verdicts):
            return k, verdicts
    raise AssertionError("unreachable: the last look returns")


def _first(values: Mapping[str, np.ndarray], n: int, name: str) -> np.ndarray:
    """A metric's first n samples."""
    return np.asarray(values[name])[:n]


def _judge_spec(spec: Mapping[str, Any], column: Callable[[str], np.ndarray], confidence: float,
                rates: Callable[[str], navigation.Rate | None] | None, count_needed: bool = True) -> LimitVerdict:
    """One limit (limit_specs' keywords, with the unit) judged at `confidence`: `judge` for a
    percentile, `judge_statistic` for a statistic (its CEP rate from `rates`; ResultsError
    where the results have none)."""
    statistic = spec.get("statistic")
    line, source = spec.get("line"), spec.get("source", "the profile")
    if not statistic:
        return judge(column(spec["metric"]), metric=spec["metric"], unit=spec["unit"], percentile=spec["percentile"],
                     max=spec.get("max"), min=spec.get("min"), confidence=confidence, line=line, source=source,
                     count_needed=count_needed)
    rate = None
    if statistic == "cep_rate":
        from oscbudget.errors import ResultsError

        where = f"{source} line {line}" if line else source
        if rates is None:
            raise ResultsError(f"{where}: a cep_rate limit needs the run's CEP history, which these results do not "
                               "carry (a results folder written by this oscbudget, or the run itself, do)")
        rate = rates(spec["metric"])
        if rate is None:  # no fit window: no run of this profile decides it
            why = ("no CEP rate: the aided solution has no outage of 3 CEP epochs or more (its CEP rate is fitted "
                   "over an outage only)" if spec["metric"].startswith("nav.aided_") else
                   "no CEP rate: the results have too few CEP epochs")
            return LimitVerdict(spec["metric"], STATISTICS[statistic].unit, None, spec.get("max"), spec.get("min"),
                                confidence, line, source, int(np.asarray(column(spec["metric"])).size), math.nan,
                                None, None, math.nan, INCONCLUSIVE, None,
                                statistic, why)
    return judge_statistic(None if rate is not None else column(spec["metric"]), metric=spec["metric"],
                           statistic=statistic, max=spec.get("max"), min=spec.get("min"), confidence=confidence,
                           line=line, source=source, count_needed=count_needed, rate=rate)


def _rates_of(metrics: Mapping[str, np.ndarray], n: int | None = None) -> Callable[[str], navigation.Rate | None] | None:
    """The CEP rate of each radial metric of a run's metrics (montecarlo.run.Metrics carries
    the run's radial history), over its first n samples where that is all of them; None
    for a plain mapping, or one of more samples than are judged."""
    from oscbudget.montecarlo.run import Metrics

    if not isinstance(metrics, Metrics) or metrics.radial is None or (n is not None and metrics.radial.n != n):
        return None
    return metrics.radial.rate


def spent(confidence: float, share: float) -> float:
    """The confidence a look that spends `share` of the limit's allowance judges at.

    Parameters
    ----------
    confidence : float
        The limit's [-].
    share : float
        The look's share of 1 - confidence (from `spending`) [-].

    Returns
    -------
    float
        1 - (1 - confidence) share [-]; the limit's own where share is 1 (one look).
    """
    return confidence if share == 1.0 else 1.0 - (1.0 - confidence) * share


@dataclass(frozen=True)
class Regression:
    """One gated metric against the baseline's."""

    metric: str
    percentile: float
    new: float
    old: float
    change: float              # relative change of the percentile, new / old - 1
    change_ci: tuple[float, float]
    pvalue: float              # the one-sided exceedance test (Fisher)
    worse: bool                # moved the way its limit forbids
    beyond: bool               # by more than the tolerance
    regressed: bool            # beyond it, and significantly

    def message(self, tolerance: float) -> str:
        """The comparison in one line: regressed (beyond the tolerance and significant),
        beyond it but not significant, within it, or no worse.

        Parameters
        ----------
        tolerance : float
            The allowed relative change [-].

        Returns
        -------
        str
        """
        lo, hi = self.change_ci
        if self.regressed:
            verdict = f"REGRESSED beyond {tolerance:.1%}"
        elif self.beyond:
            verdict = (f"beyond {tolerance:.1%} but not significant (the interval or the test does not rule out "
                       "no change): not a regression")
        elif self.worse:
            verdict = f"within {tolerance:.1%}"
        else:
            verdict = "no worse"
        return (f"{self.metric} P{self.percentile:g}: {self.old:.4g} -> {self.new:.4g}, change {_change(self.change)} "
                f"(95 % bootstrap [{_change(lo)}, {_change(hi)}], exceedance test p = {self.pvalue:.3g}): {verdict}")


def _change(x: float) -> str:
    """A relative change as the messages show it; unbounded where the baseline's is zero."""
    return f"{x:+.2%}" if math.isfinite(x) else ("unbounded (from 0)" if x > 0 else "undefined")


def compare(new: np.ndarray, old: np.ndarray, *, metric: str, percentile: float, upward_is_worse: bool,
            tolerance: float) -> Regression:
    """The relative change of a percentile between two runs, with its bootstrap interval
    (BOOTSTRAP resamples of both, fixed seed; _bootstrap draws them exactly without
    resampling), and the exceedance test: how many of each run's samples lie beyond the
    pooled percentile, by Fisher's exact test, one-sided.

    Parameters
    ----------
    new, old : numpy.ndarray
        The metric over each run's samples [SI].
    metric : str
        Its name.
    percentile : float
        [-].
    upward_is_worse : bool
        A rise is a regression (a max limit), else a fall.
    tolerance : float
        The allowed relative change [-].

    Returns
    -------
    Regression
    """
    new = np.asarray(new, dtype=float)
    old = np.asarray(old, dtype=float)
    q_new, q_old = np.percentile(new, percentile), np.percentile(old, percentile)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    bn, bo = _bootstrap(new, percentile, rng), _bootstrap(old, percentile, rng)
    rel, change = _relative(bn, bo), float(_relative(np.array([q_new]), np.array([q_old]))[0])
    # the interval's ends are resampled values themselves (no interpolation between an unbounded one and another)
    lo, hi = (float(x) for x in np.quantile(rel, [ALPHA / 2, 1 - ALPHA / 2], method="inverted_cdf"))
    cut = np.percentile(np.concatenate([new, old]), percentile)
    # at or beyond the pooled percentile, the worse way: a metric that is not dispersed sits
    # on the cut in every sample, and counting strictly beyond it would see no change at all
    a, b = (int(np.sum(x >= cut if upward_is_worse else x <= cut)) for x in (new, old))
    table_ = [[a, new.size - a], [b, old.size - b]]
    pvalue = float(sps.fisher_exact(table_, alternative="greater").pvalue)  # more of the new run the worse side
    signed = change if upward_is_worse else -change
    significant = (lo > 0 if upward_is_worse else hi < 0) and pvalue < ALPHA
    return Regression(metric, percentile, float(q_new), float(q_old), change, (lo, hi), pvalue, signed > 0,
                      signed > tolerance, bool(significant and signed > tolerance))


def _upward_is_worse(limit: Mapping[str, Any], before: np.ndarray) -> bool:
    """Which way a limit's percentile regresses: toward its max, or its min; a two-sided
    limit toward the bound the baseline's percentile is nearer (the margin that binds)."""
    if limit["min"] is None:
        return True
    if limit["max"] is None:
        return False
    q = float(np.percentile(before, limit["percentile"]))
    return limit["max"] - q <= q - limit["min"]


def _relative(new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """new / old - 1, where a baseline of zero gives no change (both zero) or an unbounded
    one (+inf or -inf, the way new moved)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(old != 0, new / old - 1.0, np.where(new != 0, np.copysign(np.inf, new), 0.0))


def _bootstrap(x: np.ndarray, percentile: float, rng: np.random.Generator) -> np.ndarray:
    """BOOTSTRAP resampled values of the percentile of x, without resampling: a resample's
    k-th smallest value is at most x_(j) exactly when k of its N draws are, which happens
    with the probability that the k-th of N uniforms is at most j / N. So with
    U ~ Beta(k, N - k + 1) the resampled order statistic is x_(ceil(N U)), k the rank the
    percentile falls on. One sort, then O(BOOTSTRAP): memory and time flat in N."""
    xs = np.sort(x)
    n = xs.size
    k = int(round(percentile / 100.0 * (n - 1))) + 1
    u = rng.beta(k, n - k + 1, BOOTSTRAP)
    return xs[np.clip(np.ceil(n * u).astype(np.int64) - 1, 0, n - 1)]


def overall(verdicts: list[LimitVerdict], regressions: list[Regression]) -> str:
    """The gate's verdict: fail if any limit fails or a metric regressed, else
    inconclusive if any limit is, else pass.

    Parameters
    ----------
    verdicts : list of LimitVerdict
        The limits judged.
    regressions : list of Regression
        The baseline comparisons.

    Returns
    -------
    str
        PASS, FAIL or INCONCLUSIVE.
    """
    if any(v.verdict == FAIL for v in verdicts) or any(r.regressed for r in regressions):
        return FAIL
    if any(v.verdict == INCONCLUSIVE for v in verdicts):
        return INCONCLUSIVE
    return PASS


def table(verdicts: list[LimitVerdict]) -> str:
    """The console table.

    Parameters
    ----------
    verdicts : list of LimitVerdict
        The limits judged.

    Returns
    -------
    str
        A plain-text table, one row a line.
    """
    head = f"{'limit':52s} {'estimate':>10s} {'bounds':>23s} {'margin':>11s} {'verdict':>13s}"
    rows = [head, "-" * len(head)]
    for v in verdicts:
        lo = "-" if v.lower is None else f"{v.lower:.4g}"
        hi = "-" if v.upper is None else f"{v.upper:.4g}"
        note = f"  (~{v.needed} samples)" if v.verdict == INCONCLUSIVE and v.needed else ""
        rows.append(f"{v.metric + ' ' + v.spec:52s} {v.estimate:10.4g} {'[' + lo + ', ' + hi + ']':>23s} "
                    f"{v.margin:11.4g} {v.verdict.upper():>13s}{note}")
    return "\n".join(rows)


def markdown(verdicts: list[LimitVerdict], regressions: list[Regression], tolerance: float, name: str) -> str:
    """The table appended to GITHUB_STEP_SUMMARY.

    Parameters
    ----------
    verdicts : list of LimitVerdict
        The limits judged.
    regressions : list of Regression
        The baseline comparisons.
    tolerance : float
        The allowed relative change against the baseline [-].
    name : str
        The profile's name.

    Returns
    -------
    str
    """
    lines = [f"### oscbudget gate: {markdown_text(name)}", "", "| limit | estimate | bounds | margin | verdict |",
             "|---|---:|---|---:|---|"]
    for v in verdicts:
        lo = "-" if v.lower is None else f"{v.lower:.4g}"
        hi = "-" if v.upper is None else f"{v.upper:.4g}"
        open_mark = f"⚠️ inconclusive (~{v.needed} samples)" if v.needed else "⚠️ inconclusive"
        mark = {PASS: "✅ pass", FAIL: "❌ fail", INCONCLUSIVE: open_mark}[v.verdict]
        lines.append(f"| `{v.metric}` {v.spec} {v.unit} | {v.estimate:.4g} | [{lo}, {hi}] | {v.margin:.4g} | {mark} |")
    if regressions:
        lines += ["", f"Against the baseline (tolerance {tolerance:.1%}):", "", "| metric | baseline | now | change | 95 % CI | test p | |",
                  "|---|---:|---:|---:|---|---:|---|"]
        for r in regressions:
            lines.append(f"| `{r.metric}` P{r.percentile:g} | {r.old:.4g} | {r.new:.4g} | {r.change:+.2%} | "
                         f"[{r.change_ci[0]:+.2%}, {r.change_ci[1]:+.2%}] | {r.pvalue:.3g} | "
                         f"{'❌ regressed' if r.regressed else '✅'} |")
    return "\n".join(lines) + "\n"


def junit(verdicts: list[LimitVerdict], regressions: list[Regression], tolerance: float, name: str) -> bytes:
    """JUnit XML: one testcase per limit (and per baseline comparison); a failed limit is
    a <failure>, an inconclusive one an <error type="inconclusive">, each with the numbers
    and the line of the limit.

    Parameters
    ----------
    verdicts : list of LimitVerdict
        The limits judged.
    regressions : list of Regression
        The baseline comparisons.
    tolerance : float
        The allowed relative change against the baseline [-].
    name : str
        The test suite's name (the profile's).

    Returns
    -------
    bytes
        The XML document.
    """
    name = xml_text(name)
    suite = ET.Element("testsuite", name="oscbudget gate", tests=str(len(verdicts) + len(regressions)),
                       failures=str(sum(v.verdict == FAIL for v in verdicts) + sum(r.regressed for r in regressions)),
                       errors=str(sum(v.verdict == INCONCLUSIVE for v in verdicts)), skipped="0")
    for v in verdicts:
        case = ET.SubElement(suite, "testcase", classname=name, name=f"{v.metric} {v.spec}")
        if v.verdict == FAIL:
            ET.SubElement(case, "failure", type="limit", message=v.message()).text = v.message()
        elif v.verdict == INCONCLUSIVE:
            ET.SubElement(case, "error", type="inconclusive", message=v.message()).text = v.message()
        else:
            ET.SubElement(case, "system-out").text = v.message()
    for r in regressions:
        case = ET.SubElement(suite, "testcase", classname=name, name=f"regression {r.metric} P{r.percentile:g}")
        if r.regressed:
            ET.SubElement(case, "failure", type="regression", message=r.message(tolerance)).text = r.message(tolerance)
        else:
            ET.SubElement(case, "system-out").text = r.message(tolerance)
    root = ET.Element("testsuites")
    root.append(suite)
    for e in root.iter():  # a message carries the limits file's name: any text, made XML's
        e.attrib = {k: xml_text(v) for k, v in e.attrib.items()}
        e.text = None if e.text is None else xml_text(e.text)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def markdown_text(text: str) -> str:
    """text as Markdown shows it, never read as markup: HTML's special characters escaped,
    and Markdown's own (a table's |, emphasis, links, code) behind a backslash.

    Parameters
    ----------
    text : str
        Any text (a profile's name).

    Returns
    -------
    str
    """
    import html

    return re.sub(r"([\\`*_{}\[\]()#+!|~-])", r"\\\1", html.escape(xml_text(text), quote=False))


#: characters XML 1.0 cannot hold, not even escaped (the C0 controls but tab, newline, return)
_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def xml_text(text: str) -> str:
    """text with every character XML 1.0 cannot hold written as its code point (U+001B).

    Parameters
    ----------
    text : str
        Any text.

    Returns
    -------
    str
    """
    return _NOT_XML.sub(lambda m: f"U+{ord(m.group()):04X}", text)


def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def as_json(verdicts: list[LimitVerdict], regressions: list[Regression], tolerance: float) -> dict:
    """The verdicts for summary.json (non-finite numbers as null).

    Parameters
    ----------
    verdicts : list of LimitVerdict
        The limits judged.
    regressions : list of Regression
        The baseline comparisons.
    tolerance : float
        The allowed relative change against the baseline [-].

    Returns
    -------
    dict
    """
    return _finite({
        "verdict": overall(verdicts, regressions),
        "exit_code": EXIT_CODES[overall(verdicts, regressions)],
        "limits": [{**asdict(v), "message": v.message()} for v in verdicts],
        "baseline": [{**asdict(r), "change_ci": list(r.change_ci), "message": r.message(tolerance)} for r in regressions]
        or None,
        "tolerance": tolerance if regressions else None,
    })


def limit_specs(limits: Sequence[Limit], source: str) -> list[dict]:
    """The limits as `judge`'s keywords (all but the unit, which the results know).

    Parameters
    ----------
    limits : sequence of Limit
        The profile's or a limits file's.
    source : str
        Where they come from, for messages.

    Returns
    -------
    list of dict
        metric, percentile, statistic, max, min, confidence, line, source.
    """
    return [{"metric": lim.metric, "percentile": lim.percentile, "statistic": lim.statistic, "max": lim.max,
             "min": lim.min, "confidence": lim.confidence, "line": lim.line, "source": source} for lim in limits]


@dataclass(frozen=True)
class Verdict:
    """The gate's verdict on a run: each limit's, each comparison with a baseline's, and
    the whole: pass when every limit passes and nothing regressed, fail when any limit fails
    or anything regressed, inconclusive otherwise.

    Attributes
    ----------
    name : str
        The profile's name.
    limits : list of LimitVerdict
        Each limit judged, in the order given.
    regressions : list of Regression
        Each comparison with the baseline.
    warnings : list of str
        What the gate noticed but did not judge (a baseline of another profile, a verdict
        that could not be recorded).
    tolerance : float
        The allowed relative change against the baseline [-].
    """

    name: str
    limits: list[LimitVerdict]
    regressions: list[Regression]
    warnings: list[str]
    tolerance: float

    @property
    def verdict(self) -> str:
        """``"pass"``, ``"fail"`` or ``"inconclusive"``."""
        return overall(self.limits, self.regressions)

    @property
    def passed(self) -> bool:
        """Whether every limit passed and nothing regressed."""
        return self.verdict == PASS

    @property
    def exit_code(self) -> int:
        """The command line's exit code: 0 pass, 1 fail, 3 inconclusive."""
        return EXIT_CODES[self.verdict]

    def __str__(self) -> str:
        return table(self.limits) + f"\ngate: {self.verdict.upper()}"


def _judged(specs: Sequence[Mapping[str, Any]], column: Callable[[str], np.ndarray], units: Mapping[str, str],
            share: float, rates: Callable[[str], navigation.Rate | None] | None = None) -> list[LimitVerdict]:
    """Each limit (limit_specs' keywords) judged on its metric's samples at its share of
    1 - confidence (a statistic's CEP rate from `rates`); ResultsError for a metric the
    results do not have."""
    from oscbudget.errors import ResultsError

    verdicts = []
    for s in specs:
        if s["metric"] not in units:
            raise ResultsError(f"{s['source']} line {s['line']}: metric {s['metric']} is not in these results "
                               "(nav.* needs ins.aiding, *_north/_east a two_axis platform)")
        verdicts.append(_judge_spec({**s, "unit": units[s["metric"]]}, column, spent(s["confidence"], share), rates))
    return verdicts


def _summary_rates(summary: Mapping[str, Any]) -> Callable[[str], navigation.Rate | None] | None:
    """The CEP rates a results folder's summary.json holds (navigation_statistics), as
    analyses.navigation.Rate; None where it holds none (an older oscbudget's folder)."""
    stats = summary.get("navigation_statistics")
    if not stats:
        return None

    def rate(metric: str) -> navigation.Rate | None:
        entry = (stats.get(metric) or {}).get("cep_rate") or {}
        if entry.get("value") is None:
            return None
        fit = ((summary.get("cep_history") or {}).get(metric) or {}).get("fit") or {}
        a, b = entry.get("window") or (math.nan, math.nan)
        return navigation.Rate(float(entry["value"]), float(fit.get("intercept", math.nan)), entry.get("se"),
                               (float(a), float(b)), int(entry.get("epochs") or 0), int(summary["samples"]))
    return rate


def _against(specs: Sequence[Mapping[str, Any]], column: Callable[[str], np.ndarray], sha256: str,
             baseline: str | Path, tolerance: float) -> tuple[list[Regression], list[str]]:
    """Each gated (metric, percentile) compared with the baseline folder's, and what was
    not compared."""
    from oscbudget.results.folder import ResultsFolder

    old = ResultsFolder(baseline)
    old.require()
    old_summary = old.summary()
    warnings, regressions = [], []
    if old_summary["profile"]["sha256"] != sha256:
        warnings.append(f"the baseline {baseline} ran a different profile (sha256 {old_summary['profile']['sha256'][:12]}"
                        f" against {sha256[:12]}): the comparison is of two designs")
    seen = set()
    for s in specs:
        if s["percentile"] is None:  # drms, twice_drms, cep_rate: the comparison is of percentiles; one warning a limit
            warnings.append(f"{s['metric']} {STATISTICS[s['statistic']].label} is not compared with the baseline "
                            "(the comparison is of percentiles; cep50 and cep95 are compared as P50 and P95)")
            continue
        key = (s["metric"], s["percentile"])
        if key in seen:
            continue
        seen.add(key)
        if s["metric"] not in old_summary["metrics"]:
            warnings.append(f"the baseline has no {s['metric']}; not compared")
            continue
        before = old.column(s["metric"])
        regressions.append(compare(column(s["metric"]), before, metric=s["metric"], percentile=s["percentile"],
                                   upward_is_worse=_upward_is_worse(s, before), tolerance=tolerance))
    return regressions, warnings


def unit_of(metric: str) -> str:
    """A metric's SI unit, as summary.json gives it ("" for one the registry does not name).

    Parameters
    ----------
    metric : str
        The metric's name.

    Returns
    -------
    str
        Its unit.
    """
    return METRICS[metric].unit if metric in METRICS else ""


def judge_run(profile: MissionProfile, metrics: Mapping[str, np.ndarray], limits: Sequence[Limit], source: str,
              baseline: str | Path | None = None, tolerance: float = 0.05,
              sequential: Mapping[str, Any] | None = None) -> Verdict:
    """Judge limits on a run's samples in memory, and compare with a baseline folder.

    Parameters
    ----------
    profile : MissionProfile
        The profile as run.
    metrics : mapping of str to numpy.ndarray
        Each metric's samples [SI].
    limits : sequence of Limit
        The limits.
    source : str
        Where they come from, for messages.
    baseline : str or Path, optional
        A results folder to compare with.
    tolerance : float
        The allowed relative change against the baseline [-].
    sequential : mapping, optional
        The looks of a run grown until decided: each limit is judged at its share.

    Returns
    -------
    Verdict
    """
    from oscbudget.errors import ResultsError

    specs = limit_specs(limits, source)
    if not specs:
        raise ResultsError("no limits to gate: give them in the profile's limits: list or as limits")
    units = {k: unit_of(k) for k in metrics}
    share = 1.0 if sequential is None else float(sequential["share"])
    verdicts = _judged(specs, lambda k: np.asarray(metrics[k]), units, share, _rates_of(metrics))
    regressions, warnings = ([], []) if baseline is None else \
        _against(specs, lambda k: np.asarray(metrics[k]), profile.sha256, baseline, tolerance)
    return Verdict(profile.name, verdicts, regressions, warnings, tolerance)


def gate_results(outdir: str | Path, limits: Sequence[Limit] | None = None, limits_source: str | None = None,
                 baseline: str | Path | None = None,
                 tolerance: float = 0.05, sequential: Mapping[str, Any] | None = None) -> Verdict:
    """Judge the limits on the samples in outdir, and compare with a baseline folder.
    Writes the verdicts into outdir/summary.json (the folder's record); raises ResultsError
    for a folder without results or a limit on a metric the results do not have.

    Parameters
    ----------
    outdir : str or Path
        The results folder.
    limits : sequence of Limit, optional
        Limits from a limits file; None: the profile's, as saved in summary.json.
    limits_source : str, optional
        The limits file's name, for messages.
    baseline : str or Path, optional
        A results folder to compare with.
    tolerance : float
        The allowed relative change against the baseline [-].
    sequential : mapping, optional
        The looks of `run --gate --until-decided` (looks, share, ..): each limit is judged at
        the confidence its share gives (`spent`), and the looks are recorded with the verdicts.

    Returns
    -------
    Verdict
    """
    from oscbudget.errors import ResultsError
    from oscbudget.results.folder import ResultsFolder

    frame = ResultsFolder(outdir)
    frame.require()
    summary = frame.summary()
    specs: list[dict[str, Any]]
    if limits is None:
        specs = [dict(lim, source=f"profile {summary['profile']['source']}") for lim in summary.get("limits", [])]
    else:
        specs = limit_specs(limits, limits_source or "the limits file")
    if not specs:
        raise ResultsError("no limits to gate: give them in the profile's limits: list or with --limits FILE")
    share = 1.0 if sequential is None else float(sequential["share"])
    verdicts = _judged(specs, frame.column, {k: v["unit"] for k, v in summary["metrics"].items()}, share,
                       _summary_rates(summary))
    regressions, warnings = ([], []) if baseline is None else \
        _against(specs, frame.column, summary["profile"]["sha256"], baseline, tolerance)
    return record_verdict(frame, Verdict(summary["profile"]["name"], verdicts, regressions, warnings, tolerance),
                          sequential)


def record_verdict(folder: ResultsFolder, verdict: Verdict, sequential: Mapping[str, Any] | None = None) -> Verdict:
    """Keep the verdicts in the folder's summary.json (its ``gate``), as ``oscbudget gate``
    does; a folder that cannot be written keeps its summary, and the verdict says so in
    its warnings.

    Parameters
    ----------
    folder : ResultsFolder
        The results the verdict judged.
    verdict : Verdict
        The gate's verdict.
    sequential : mapping, optional
        The looks of a run grown until decided, recorded with the verdicts.

    Returns
    -------
    Verdict
        The verdict, with a warning where it could not be recorded.
    """
    from oscbudget.results.folder import SUMMARY

    try:  # a gate judges results it may not write: the verdict stands, its record is skipped
        record = as_json(verdict.limits, verdict.regressions, verdict.tolerance)
        folder.record("gate", record if sequential is None else {**record, "until_decided": _finite(dict(sequential))})
    except OSError as exc:
        return dataclasses.replace(verdict, warnings=[*verdict.warnings, f"the verdicts are not recorded in "
                                                      f"{folder.file(SUMMARY)} ({exc.strerror or exc})"])
    return verdict
