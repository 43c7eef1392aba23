"""Percentile confidence bounds from order statistics: coverage as stated."""

from __future__ import annotations

import numpy as np
from scipy import stats as sps

from oscbudget.analyses.stats import describe, quantile_ci


def test_p95_interval_covers_the_true_p95_as_often_as_stated():
    # 2000 repetitions of N = 200 normal samples: coverage >= 95 % minus 3 Monte-Carlo sigma
    rng = np.random.default_rng(2024)
    truth = sps.norm.ppf(0.95)
    reps = 2000
    hits = 0
    for _ in range(reps):
        lo, hi = quantile_ci(rng.standard_normal(200), 0.95, 0.95)
        hits += lo <= truth <= hi
    cover = hits / reps
    assert cover >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / reps)
    assert cover <= 0.995  # not vacuous


def test_too_few_samples_have_no_upper_bound():
    lo, hi = quantile_ci(np.arange(20.0), 0.95, 0.95)
    assert hi is None and lo is not None


def test_describe_matches_numpy():
    x = np.random.default_rng(1).lognormal(size=1000)
    d = describe("ins.position_error_peak", x)
    assert d["p95"] == np.percentile(x, 95) and d["unit"] == "m"
    assert d["p95_ci"][0] <= d["p95"] <= d["p95_ci"][1]


def test_order_bounds_are_the_ranks_a_search_over_every_rank_finds():
    # the ranks from the binomial's quantile against the definition applied to every rank
    from scipy import stats as sps

    from oscbudget.analyses.stats import order_bounds

    for n in (1, 2, 10, 44, 45, 59, 60, 299, 1000, 4321):
        for q in (0.5, 0.9, 0.95, 0.99):
            for c in (0.5, 0.9, 0.95, 0.99):
                k = np.arange(1, n + 1)
                up = np.flatnonzero(sps.binom.cdf(k - 1, n, q) >= c)
                lo = np.flatnonzero(sps.binom.sf(k - 1, n, q) >= c)
                want = (int(k[lo[-1]]) if lo.size else None, int(k[up[0]]) if up.size else None)
                assert order_bounds(n, q, c) == want, (n, q, c)


def test_a_constant_metrics_mean_is_never_outside_its_range():
    from oscbudget.analyses.stats import describe

    v = np.full(7, 0.1 + 0.2)  # a sum that rounds: its mean by pairwise sums can miss by one ulp
    for x in (v, np.full(1000, 1e-7 / 3), np.full(3, 2.0 / 3.0)):
        d = describe("ins.tilt_peak", x)
        assert d["min"] <= d["mean"] <= d["max"]


def test_order_bounds_for_many_sample_counts_are_order_bounds_one_at_a_time():
    from oscbudget.analyses.stats import order_bounds, order_bounds_many

    for q, c in ((0.95, 0.9), (0.99, 0.95), (0.5, 0.99), (0.05, 0.9)):
        ns = np.arange(1, 700)
        lo, up = order_bounds_many(ns, q, c)
        for n, a, b in zip(ns, lo, up, strict=True):
            want = order_bounds(int(n), q, c)
            assert (a or None, b or None) == want, (n, q, c)
