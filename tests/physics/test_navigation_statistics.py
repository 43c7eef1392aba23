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


def test_the_drms_interval_is_the_satterthwaite_chi_square_of_the_samples_nu():
    # nu = 2 N ms^2 / var(r^2), estimated from the samples (not the textbook 2 N)
    from scipy import stats as sps

    r = np.sqrt(np.tile([0.5, 1.0, 1.5, 2.0, 2.5, 3.5], 10) * 2.0)  # 60 samples, past MIN_SAMPLES
    r2 = r ** 2
    nu = 2 * r.size * r2.mean() ** 2 / r2.var(ddof=1)
    value, lo, hi = nav.drms_bounds(r, 0.975)
    assert value == pytest.approx(math.sqrt(r2.mean()), rel=1e-15)
    assert lo == pytest.approx(math.sqrt(nu * r2.mean() / sps.chi2.ppf(0.975, nu)), rel=1e-12)
    assert hi == pytest.approx(math.sqrt(nu * r2.mean() / sps.chi2.ppf(0.025, nu)), rel=1e-12)
    assert nav.drms_bounds(np.full(nav.MIN_SAMPLES, 2.0), 0.975) == (2.0, 2.0, 2.0)  # no spread: known
    assert nav.drms_bounds(np.array([2.0]), 0.975)[1:] == (None, None)


def test_no_drms_or_rate_interval_below_the_minimum_samples_and_the_entry_says_why():
    rng = np.random.default_rng(5)
    for n in (1, 2, 10, nav.MIN_SAMPLES - 1):
        r = np.hypot(*rng.normal(0, 1, (2, n)))
        got = nav.radial_statistics(r)
        for k in ("drms", "twice_drms"):
            assert got[k]["ci"] == [None, None] and str(nav.MIN_SAMPLES) in got[k]["note"]
        assert "note" not in got["cep50"]
    r = np.hypot(*rng.normal(0, 1, (2, nav.MIN_SAMPLES)))
    got = nav.radial_statistics(r)
    assert None not in got["drms"]["ci"] and "note" not in got["drms"]
    t = np.linspace(0.0, 100.0, 16)
    for n, has in ((nav.MIN_SAMPLES - 1, False), (nav.MIN_SAMPLES, True)):
        h = np.hypot(*rng.normal(0, 1, (2, n)))[:, None] * t[None, :]
        rate = nav.cep_rate(t, np.percentile(h, 50, axis=0), h, n, (0.0, 100.0), np.random.default_rng(0))
        entry = nav.rate_entry(rate, "ins.position_error_final")
        assert (rate.se is not None) == has and (entry["ci"][0] is not None) == has and ("note" in entry) != has


def _wrong_pass_rate_drms(n: int, reps: int, rng: np.random.Generator, df: float | None) -> float:
    """The share of runs of n samples whose one-sided 0.95 upper DRMS bound falls below the true DRMS
    (a gate with the limit there passes wrongly); normal (df None) or t(df) errors per axis, vectorised."""
    from scipy import stats as sps

    x = rng.standard_normal((reps, n, 2)) if df is None else rng.standard_t(df, (reps, n, 2))
    true = math.sqrt(2.0 if df is None else 2.0 * df / (df - 2.0))
    r2 = (x ** 2).sum(-1)
    ms, s2 = r2.mean(1), r2.var(1, ddof=1)
    nu = 2 * n * ms * ms / s2
    return float(np.mean(np.sqrt(nu * ms / sps.chi2.ppf(0.05, nu)) < true))


def test_the_drms_gate_passes_wrongly_near_its_allowed_rate_from_the_minimum_samples_on():
    # the measurement behind MIN_SAMPLES (module docstring): at MIN_SAMPLES, equal-sigma normal
    # errors, the wrong-pass rate is near 5 % (5.8 % measured); at 10 samples it is well above
    rng = np.random.default_rng(11)
    at_min = _wrong_pass_rate_drms(nav.MIN_SAMPLES, 8000, rng, None)
    assert 0.04 < at_min < 0.07, at_min
    assert _wrong_pass_rate_drms(10, 8000, rng, None) > 0.07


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
    n = nav.MIN_SAMPLES
    head = np.tile(cep, (n, 1))
    rate = nav.cep_rate(t, cep, head, n, (5.0, 9.0), np.random.default_rng(0))
    assert rate.slope == pytest.approx(3.0, rel=1e-12) and rate.window == (5.0, 9.0) and rate.epochs == 5
    assert rate.se == 0.0  # every sample alike: no spread
    assert nav.cep_rate(t, cep, head, n, (7.5, 9.0), np.random.default_rng(0)) is None


def test_the_aided_solution_is_fitted_over_its_longest_stretch_without_fixes():
    t = np.arange(0.0, 7201.0, 2.0)
    fixes = FixSpec(every=60.0, sigma=10.0, line=1)
    aiding = Aiding(position_fix=fixes, velocity_fix=None, outages=((3600.0, 4800.0),))
    # the fixes at 3600 and 4800 are dropped: free from the fix at 3540 to the output before 4860
    assert nav.fit_window("nav.aided_position_error_final", t, aiding) == (3540.0, 4858.0)
    assert nav.fit_window("ins.position_error_final", t, aiding) == (0.0, 7200.0)
    assert nav.fit_window("conventional.position_error_final", t, None) == (0.0, 7200.0)
    on_schedule = Aiding(position_fix=fixes, velocity_fix=None, outages=())
    assert nav.fit_window("nav.aided_position_error_final", t, on_schedule) is None  # no outage: no rate


def test_an_aided_run_without_an_outage_has_no_rate_on_a_short_mission_either():
    # hostile 35 item 7: 30 min, fixes every 60 s; the stretch before the first fix holds 3 CEP
    # epochs (~28.6 s apart) but is no outage
    t = np.arange(0.0, 1801.0, 2.0)
    fixes = FixSpec(every=60.0, sigma=10.0, line=1)
    epochs = t[radial_epochs(t.size)]
    assert np.sum(epochs <= 58.0) >= nav.FIT_EPOCHS  # the stretch would be fitted were it taken
    assert nav.fit_window("nav.aided_position_error_final", t, Aiding(fixes, None, ())) is None
    # an outage of 10-20 min is fitted, the early stretch not, though the outage is shorter than the mission
    got = nav.fit_window("nav.aided_position_error_final", t, Aiding(fixes, None, ((600.0, 1200.0),)))
    assert got == (540.0, 1258.0)
    assert "outage" in nav.rate_entry(None, "nav.aided_position_error_final")["note"]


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
