"""The navigation statistics (analyses.navigation) against closed forms: a two-dimensional
normal error of equal sigmas has CEP50 = sigma sqrt(2 ln 2) = 1.1774 sigma, CEP95 =
sigma sqrt(-2 ln 0.05) = 2.4477 sigma and DRMS = sqrt(2) sigma (r / sigma is Rayleigh); each
95 % interval covers its true value within 3 binomial sigma of 95 % over repeated draws; and
the CEP rate recovers a known linear growth of CEP50(t) with an interval that covers it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from oscbudget.analyses import navigation as nav
from oscbudget.config.metrics import RADIAL, RADIAL_EPOCHS, radial_epochs
from oscbudget.config.schema import Aiding, FixSpec
from oscbudget.sampling import streams

SIGMA = 3.0
TRUE = {"cep50": SIGMA * math.sqrt(2 * math.log(2)), "cep95": SIGMA * math.sqrt(-2 * math.log(0.05)),
        "drms": math.sqrt(2) * SIGMA, "twice_drms": 2 * math.sqrt(2) * SIGMA}


def within_three_binomial_sigma(hits: int, reps: int, p: float = 0.95) -> bool:
    return abs(hits / reps - p) <= 3 * math.sqrt(p * (1 - p) / reps)


def test_the_closed_forms_and_the_statistics_agree_on_a_large_sample():
    rng = np.random.default_rng(35)
    x = rng.standard_normal((200_000, 2)) * SIGMA
    r = nav.radial_error(x[:, 0], x[:, 1])
    got = nav.radial_statistics(r)
    assert TRUE["cep50"] == pytest.approx(1.1774 * SIGMA, rel=1e-4)
    for k, truth in TRUE.items():
        assert got[k]["value"] == pytest.approx(truth, rel=0.01), k
        lo, hi = got[k]["ci"]
        assert lo < got[k]["value"] < hi and hi - lo < 0.03 * truth
    # the definitions: CEP50 the median radial error, DRMS the root of the mean square
    assert got["cep50"]["value"] == np.median(np.hypot(x[:, 0], x[:, 1]))
    assert got["drms"]["value"] == pytest.approx(math.sqrt(np.mean(x[:, 0] ** 2 + x[:, 1] ** 2)), rel=1e-13)
    assert got["twice_drms"]["value"] == 2 * got["drms"]["value"]


def test_each_interval_covers_its_true_value_95_percent_of_the_time():
    rng = np.random.default_rng(7)
    reps, n = 800, 400
    hits = dict.fromkeys(TRUE, 0)
    for _ in range(reps):
        x = rng.standard_normal((n, 2)) * SIGMA
        got = nav.radial_statistics(nav.radial_error(x[:, 0], x[:, 1]))
        for k, truth in TRUE.items():
            lo, hi = got[k]["ci"]
            hits[k] += lo <= truth <= hi
    for k, h in hits.items():
        assert within_three_binomial_sigma(h, reps), (k, h / reps)


def test_the_drms_interval_is_the_exact_chi_square_one_when_the_spread_is_that_of_a_normal_error():
    # r^2 / sigma^2 ~ chi-square(2): nu = 2 N when the samples' var(r^2) is 4 sigma^4, ms^2 = 4 sigma^4
    from scipy import stats as sps

    r = np.sqrt(np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.5]) * 2.0)  # mean(r^2) = 3.666..
    r2 = r ** 2
    nu = 2 * r.size * r2.mean() ** 2 / r2.var(ddof=1)
    value, lo, hi = nav.drms_bounds(r, 0.975)
    assert value == pytest.approx(math.sqrt(r2.mean()), rel=1e-15)
    assert lo == pytest.approx(math.sqrt(nu * r2.mean() / sps.chi2.ppf(0.975, nu)), rel=1e-12)
    assert hi == pytest.approx(math.sqrt(nu * r2.mean() / sps.chi2.ppf(0.025, nu)), rel=1e-12)
    assert nav.drms_bounds(np.full(5, 2.0), 0.975) == (2.0, 2.0, 2.0)  # no spread: known
    assert nav.drms_bounds(np.array([2.0]), 0.975)[1:] == (None, None)


def _linear_growth(rng, n, t):
    """Radial errors that grow linearly from an offset: r_i(t) = |v_i| (t + 600 s), v_i a
    2-D normal velocity error of sigma 0.01 m/s, so CEP50(t) = 0.01 sqrt(2 ln 2) (t + 600)."""
    v = rng.standard_normal((n, 2)) * 0.01
    return np.hypot(v[:, :1], v[:, 1:]) * (t + 600.0)


def test_the_cep_rate_recovers_a_known_linear_growth_and_its_interval_covers_it():
    t = np.linspace(0.0, 3600.0, 12)
    slope = 0.01 * math.sqrt(2 * math.log(2))
    rng = np.random.default_rng(11)
    reps, n = 300, 300
    hits = 0
    for rep in range(reps):
        h = _linear_growth(rng, n, t)
        rate = nav.cep_rate(t, np.percentile(h, 50, axis=0), h, n, (0.0, 3600.0), np.random.default_rng(rep))
        lo, hi = rate.bounds(0.975)
        hits += lo <= slope <= hi
    assert within_three_binomial_sigma(hits, reps), hits / reps
    # on many samples: the slope and the intercept of the line, and the standard error of N samples from the
    # first 2000's bootstrap: here the slope is the median of |v| (a Rayleigh of sigma 0.01 m/s), whose
    # asymptotic standard error is 1 / (2 f(median) sqrt(N)) = sigma / (sqrt(2 ln 2) sqrt(N))
    n_big = 40_000
    big = _linear_growth(np.random.default_rng(3), n_big, t)
    rate = nav.cep_rate(t, np.percentile(big, 50, axis=0), big[:2000], n_big, (0.0, 3600.0),
                        np.random.default_rng(0))
    assert rate.slope == pytest.approx(slope, rel=0.02)
    assert rate.intercept == pytest.approx(600 * slope, rel=0.02)
    assert rate.se == pytest.approx(0.01 / (math.sqrt(2 * math.log(2)) * math.sqrt(n_big)), rel=0.25)


def test_the_rate_is_fitted_over_the_window_only_and_needs_three_epochs():
    t = np.arange(0.0, 10.0)
    cep = np.where(t < 5, 0.0, 3.0 * (t - 5))  # flat, then 3 m/s
    head = np.tile(cep, (4, 1))
    rate = nav.cep_rate(t, cep, head, 4, (5.0, 9.0), np.random.default_rng(0))
    assert rate.slope == pytest.approx(3.0, rel=1e-12) and rate.window == (5.0, 9.0) and rate.epochs == 5
    assert rate.se == 0.0  # every sample alike: no spread
    assert nav.cep_rate(t, cep, head, 4, (7.5, 9.0), np.random.default_rng(0)) is None


def test_the_aided_solution_is_fitted_over_its_longest_stretch_without_fixes():
    t = np.arange(0.0, 7201.0, 2.0)
    fixes = FixSpec(every=60.0, sigma=10.0, line=1)
    aiding = Aiding(position_fix=fixes, velocity_fix=None, outages=((3600.0, 4800.0),))
    # the fixes at 3600 and 4800 are dropped: free from the fix at 3540 to the output before 4860
    assert nav.fit_window("nav.aided_position_error_final", t, aiding) == (3540.0, 4858.0)
    assert nav.fit_window("ins.position_error_final", t, aiding) == (0.0, 7200.0)
    assert nav.fit_window("conventional.position_error_final", t, None) == (0.0, 7200.0)
    on_schedule = Aiding(position_fix=fixes, velocity_fix=None, outages=())
    a, b = nav.fit_window("nav.aided_position_error_final", t, on_schedule)
    assert b - a == 58.0  # one fix interval: no CEP epochs to fit (radial_epochs are ~114 s apart here)
    epochs = t[radial_epochs(t.size)]
    assert np.sum((epochs >= a) & (epochs <= b)) < nav.FIT_EPOCHS


def test_the_cep_epochs_span_the_mission_on_the_output_grid():
    for n in (1, 2, 10, 64, 65, 601, 3601):
        e = radial_epochs(n)
        assert e[0] == 0 and e[-1] == n - 1 and e.size == min(n, RADIAL_EPOCHS)
        assert np.all(np.diff(e) > 0) and e.dtype == np.int64


def test_the_rate_streams_are_new_keys_of_the_registry_one_per_metric():
    seed = 5
    draws = [nav.rate_stream(seed, m).random(3) for m in RADIAL]
    direct = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0, 6, 0))).random(3)
    assert np.array_equal(draws[0], direct)
    assert streams.CEP_RATE not in (streams.PILOT, streams.HALVES, streams.BOOTSTRAP)
    others = [streams.pilot(seed).random(3), streams.halves(seed).random(3), streams.bootstrap(seed).random(3)]
    assert len({tuple(d) for d in draws + others}) == len(draws) + len(others)
