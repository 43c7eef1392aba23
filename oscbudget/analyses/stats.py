"""Statistics over samples: moments, percentiles and distribution-free confidence bounds.

Percentiles are numpy's default (linear interpolation between order statistics). The
confidence interval on a percentile comes from order statistics alone: the number of
samples below the true p-quantile is Binomial(N, p), so [x_(l), x_(u)] with
l = F^-1(alpha/2) and u = F^-1(1 - alpha/2) + 1 covers it with probability >= 1 - alpha.
Where N is too small for a bound to exist it is None.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy import stats as sps

from oscbudget.config.metrics import METRICS


def quantile_ci(values: np.ndarray, q: float, confidence: float = 0.95) -> tuple[float | None, float | None]:
    """A distribution-free two-sided confidence interval on the q-quantile.

    Parameters
    ----------
    values : numpy.ndarray
        The samples [any unit].
    q : float
        The quantile, 0 < q < 1 [-].
    confidence : float
        The interval's two-sided confidence [-].

    Returns
    -------
    low, high : float or None
        The order statistics that bound it [the values' unit]; None where the samples are too
        few for that side.
    """
    xs = np.sort(np.asarray(values, dtype=float))
    n = xs.size
    a = 1.0 - confidence
    lo = int(sps.binom.ppf(a / 2, n, q))          # 1-based rank of the lower bound
    hi = int(sps.binom.ppf(1 - a / 2, n, q)) + 1  # 1-based rank of the upper bound
    low = float(xs[lo - 1]) if lo >= 1 else None
    high = float(xs[hi - 1]) if hi <= n else None
    return low, high


def describe(name: str, values: np.ndarray) -> dict:
    """The summary.json entry of one metric.

    Parameters
    ----------
    name : str
        A metric name (config.metrics.METRICS).
    values : numpy.ndarray
        Its values over the samples [SI].

    Returns
    -------
    dict
        unit, mean, std, min, max, p50, p95, p99 and p95_ci [SI].
    """
    v = np.asarray(values, dtype=float)
    p50, p95, p99 = np.percentile(v, [50, 95, 99])
    lo, hi = float(v.min()), float(v.max())
    return {
        "unit": METRICS[name].unit,
        "mean": min(max(float(v.mean()), lo), hi),  # a constant's mean can round one ulp outside it
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
        "p50": float(p50),
        "p95": float(p95),
        "p99": float(p99),
        "p95_ci": list(quantile_ci(v, 0.95, 0.95)),
    }


def summarize(metrics: Mapping[str, np.ndarray]) -> dict[str, dict]:
    """The summary.json entries of every metric.

    Parameters
    ----------
    metrics : Mapping
        Metric name -> values over the samples [SI].

    Returns
    -------
    dict
        Metric name -> describe's entry.
    """
    return {name: describe(name, v) for name, v in metrics.items()}


def quantile_bounds(values: np.ndarray, q: float, confidence: float) -> tuple[float | None, float | None]:
    """One-sided distribution-free bounds on the q-quantile, each at `confidence`:
    lower = x_(l) with P(x_(l) <= xi_q) >= c, upper = x_(u) with P(x_(u) >= xi_q) >= c.

    With B ~ Binomial(N, q) the number of samples below xi_q, P(x_(k) >= xi_q) = P(B <= k - 1)
    and P(x_(k) <= xi_q) = P(B >= k): u is the smallest k with the first >= c, l the largest
    with the second >= c.

    Parameters
    ----------
    values : numpy.ndarray
        The samples [any unit].
    q : float
        The quantile [-].
    confidence : float
        Each bound's one-sided confidence [-].

    Returns
    -------
    lower, upper : float or None
        [the values' unit]; None where N is too small for such a bound.
    """
    v = np.asarray(values, dtype=float)
    lo, up = order_bounds(v.size, q, confidence)
    return (_order_statistic(v, lo) if lo else None), (_order_statistic(v, up) if up else None)


def order_bounds(n: int, q: float, confidence: float) -> tuple[int | None, int | None]:
    """The 1-based ranks (l, u) of quantile_bounds: found from the binomial's quantile
    and checked against its CDF at the neighbouring ranks, so no CDF over all N ranks is
    formed (a few evaluations at N = 1e6).

    Parameters
    ----------
    n : int
        The number of samples [-].
    q : float
        The quantile [-].
    confidence : float
        Each bound's one-sided confidence [-].

    Returns
    -------
    l, u : int or None
        The ranks [-], None where there is no bound.
    """
    def up_ok(k: int) -> bool:
        return sps.binom.cdf(k - 1, n, q) >= confidence

    def lo_ok(k: int) -> bool:
        return sps.binom.sf(k - 1, n, q) >= confidence

    u = int(min(max(sps.binom.ppf(confidence, n, q) + 1, 1), n + 1))
    while u > 1 and up_ok(u - 1):
        u -= 1
    while u <= n and not up_ok(u):
        u += 1
    low = int(min(max(sps.binom.ppf(1.0 - confidence, n, q), 0), n))
    while low < n and lo_ok(low + 1):
        low += 1
    while low >= 1 and not lo_ok(low):
        low -= 1
    return (low if low >= 1 else None), (u if u <= n else None)


def order_bounds_many(ns: np.ndarray, q: float, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """order_bounds for many sample counts at once (the same neighbouring-rank checks,
    vectorised, one step each way).

    Parameters
    ----------
    ns : numpy.ndarray
        The numbers of samples [-].
    q : float
        The quantile [-].
    confidence : float
        Each bound's one-sided confidence [-].

    Returns
    -------
    l, u : numpy.ndarray
        The ranks [-], 0 where there is no bound.
    """
    n = np.asarray(ns, dtype=np.int64)
    u = np.clip(sps.binom.ppf(confidence, n, q) + 1, 1, n + 1).astype(np.int64)
    u = np.where((u > 1) & (sps.binom.cdf(u - 2, n, q) >= confidence), u - 1, u)
    u = np.where((u <= n) & (sps.binom.cdf(u - 1, n, q) < confidence), u + 1, u)
    low = np.clip(sps.binom.ppf(1.0 - confidence, n, q), 0, n).astype(np.int64)
    low = np.where((low < n) & (sps.binom.sf(low, n, q) >= confidence), low + 1, low)
    low = np.where((low >= 1) & (sps.binom.sf(low - 1, n, q) < confidence), low - 1, low)
    return np.where(low >= 1, low, 0), np.where(u <= n, u, 0)


def _order_statistic(v: np.ndarray, k: int) -> float:
    """The k-th smallest value (1-based), by partition rather than a full sort."""
    return float(np.partition(v, k - 1)[k - 1])


def wilks_samples(p: float, confidence: float) -> int:
    """The fewest samples whose largest value bounds the p-quantile from above with the
    given confidence (first order, one-sided): n >= ln(1 - c) / ln(p).

    Parameters
    ----------
    p : float
        The quantile [-].
    confidence : float
        The bound's confidence [-].

    Returns
    -------
    int
        n [-].
    """
    return int(np.ceil(np.log(1.0 - confidence) / np.log(p) - 1e-12))


class OrderedSum:
    """A sum over samples taken one sample at a time in sample order, across the chunks a run
    is cut into: numpy's pairwise sum of each chunk would round differently for another chunk
    size, this does not. add(rows) with rows (n, ...) one row per sample."""

    def __init__(self) -> None:
        self.total: np.ndarray | None = None

    def add(self, rows: np.ndarray) -> None:
        """Add one row per sample, in sample order.

        Parameters
        ----------
        rows : numpy.ndarray
            (n, ...) [any unit].
        """
        rows = np.asarray(rows, dtype=float)
        head = np.zeros((1,) + rows.shape[1:]) if self.total is None else self.total[None]
        self.total = np.cumsum(np.concatenate([head, rows]), axis=0)[-1]


class Largest:
    """The largest value over samples, across the chunks a run is cut into (OrderedSum's
    counterpart for a maximum). add(rows) with rows (n, ...) one row per sample."""

    def __init__(self) -> None:
        self.total: np.ndarray | None = None

    def add(self, rows: np.ndarray) -> None:
        """Take in one row per sample.

        Parameters
        ----------
        rows : numpy.ndarray
            (n, ...) [any unit].
        """
        top = np.max(np.asarray(rows, dtype=float), axis=0)
        self.total = top if self.total is None else np.maximum(self.total, top)
