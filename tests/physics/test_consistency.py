"""The filter's consistency verdict: a test over the independent samples (navigation.consistency.consistency).

Oracles: simulated filters whose errors are Gaussian with exactly the filter's covariance
(consistent by construction) and with a known excess, their per-epoch NEES drawn here; the
false-alarm rate is judged against the binomial spread of the simulation itself."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from oscbudget.ins.linear import two_axis_model
from oscbudget.navigation.consistency import (
    NEES_TOLERANCE,
    block_totals,
    check_sums,
    consistency,
    largest_nees,
    windows,
)
from oscbudget.navigation.plan import NavPlan

S, E = 6, 100  # assessed states, assessed epochs


def _plan():
    m = two_axis_model(9.80665, 6_371_000.0, 0.5, True)
    return NavPlan(model=m, model_cv=m, steps=[], steps_cv=[], which=np.zeros(0, dtype=np.int64),
                              t=np.zeros(1), mount="east", roots=[], design=None, cov=None, filter_arrays=None,
                              components=0, pilot={}, assess=np.arange(E), nees_states=np.arange(S), seed=0,
                              priors=(), priors_cv=(), aligned=False)


def _nees(rng, n, kind, scale=1.0):
    """Per-sample, per-epoch NEES of errors with covariance `scale` times the filter's: white
    from epoch to epoch, AR(1) with lag correlation 0.95, constant per sample, or half each."""
    if kind == "white":
        e = rng.standard_normal((n, E, S))
    elif kind == "persistent":
        e = np.repeat(rng.standard_normal((n, 1, S)), E, axis=1)
    elif kind == "ar1":
        e = np.empty((n, E, S))
        e[:, 0] = rng.standard_normal((n, S))
        for t in range(1, E):
            e[:, t] = 0.95 * e[:, t - 1] + np.sqrt(1 - 0.95**2) * rng.standard_normal((n, S))
    else:
        e = np.sqrt(0.5) * (np.repeat(rng.standard_normal((n, 1, S)), E, axis=1) + rng.standard_normal((n, E, S)))
    return scale * np.sum(e * e, axis=2)


def _verdict(nees, stretches=None):
    n = nees.shape[0]
    ones = np.ones((n, E, S))
    sums = check_sums(nees, ones, ones, stretches)
    return consistency(_plan(), block_totals(sums), n)


@pytest.mark.parametrize("kind", ["white", "ar1", "persistent", "mixed"])
def test_a_consistent_filter_fails_at_most_5_per_cent_of_the_time(kind):
    # 600 runs of 50 samples: the verdict fails at most 5 % of them, within the simulation's
    # spread (the count below Binomial(600, 0.05)'s 99th percentile, 43)
    rng = np.random.default_rng({"white": 1, "ar1": 2, "persistent": 3, "mixed": 4}[kind])
    runs = 600
    fails = sum(not _verdict(_nees(rng, 50, kind))["consistent"] for _ in range(runs))
    assert fails <= stats.binom.ppf(0.99, runs, 0.05), fails


@pytest.mark.parametrize("kind", ["white", "persistent"])
def test_a_filter_twice_optimistic_fails_at_200_samples(kind):
    # its errors' covariance twice the filter's: mean NEES 2 s. Failed in every one of 200
    # runs of 200 samples (the interval's half-width is below 0.3 s even for persistent errors)
    rng = np.random.default_rng(5)
    assert all(not _verdict(_nees(rng, 200, kind, scale=2.0))["consistent"] for _ in range(200))


def test_a_filter_off_by_less_than_the_tolerance_passes_and_says_by_how_much():
    # 4 % too optimistic (sigma 2 % low) at 4,000 samples: significant (p < 1e-3), within the
    # 10 % tolerance, so consistent; the interval says 1.04 s
    rng = np.random.default_rng(6)
    c = _verdict(_nees(rng, 4000, "white", scale=1.04))
    t = c["stretches"][0]
    assert c["consistent"] and t["p_value"] < 1e-3
    assert t["ci"][0] <= 1.04 * S <= t["ci"][1]
    assert c["tolerance"] == NEES_TOLERANCE == 0.10


def test_an_outage_is_judged_on_its_own_epochs():
    # NEES 20 % low for 75 epochs and 60 % high over a 25-epoch outage: the run's average
    # (s exactly) passes, the outage's stretch fails; without the outage's stretch the
    # verdict would pass it
    rng = np.random.default_rng(7)
    nees = _nees(rng, 400, "white")
    nees[:, :60] *= 0.8
    nees[:, 85:] *= 0.8
    nees[:, 60:85] *= 1.6
    gap = np.zeros(E, dtype=bool)
    gap[60:85] = True
    c = _verdict(nees, np.array([np.ones(E, dtype=bool), gap]))
    whole, outage = c["stretches"]
    assert whole["ci"][0] <= S <= whole["ci"][1]
    assert outage["ci"][0] > 1.1 * S and not c["consistent"]
    assert _verdict(nees)["consistent"]


def test_the_outage_stretches_come_from_the_fix_schedule():
    from oscbudget.ins.kalman import Fix

    taken = np.ones(E + 1, dtype=bool)
    taken[10:20] = False
    taken[50:51] = False
    fix = Fix("position", (0, 1), 10.0, np.ones(E + 1, dtype=bool), taken)
    design = dataclasses.make_dataclass("D", ["fixes"])((fix,))
    plan = dataclasses.replace(_plan(), design=design, assess=np.arange(1, E + 1))
    w = windows(plan)
    assert w.shape == (3, E) and w[0].all()
    assert np.flatnonzero(w[1]).tolist() == list(range(9, 19)) and np.flatnonzero(w[2]).tolist() == [49]


def test_one_sample_is_not_assessed():
    c = _verdict(_nees(np.random.default_rng(8), 1, "white"))
    assert not c["assessed"] and "two or more" in c["reason"]


@pytest.mark.parametrize("n,level", [(50, 0.0125), (400, 0.00625), (10_000, 0.0125)])
def test_the_largest_samples_bound_holds_for_errors_constant_per_sample(n, level):
    # the largest of n chi^2(s) (errors constant per sample: each average is chi^2(s) itself)
    # passes largest_nees with a chance of at most `level`: 1 - (1 - Q_s(c))^n; and the bound,
    # made for any correlation, is within 40 % of that case's own quantile
    c = largest_nees(n, S, level)
    assert 1 - (1 - stats.chi2.sf(c, S)) ** n <= level
    assert c <= 1.4 * stats.chi2.isf(level / n, S)


UNMODELLED = """
  vibration:
    - {axis: z, type: random, psd: [[20 Hz, 2e-6 g^2/Hz], [100 Hz, 2e-6 g^2/Hz]]}
"""


@pytest.mark.slow
def test_an_unmodelled_vibration_fails_and_the_shipped_aided_profiles_pass(tmp_path):
    # the case: transport-aided's OG3 rate gyro under a random vibration along the
    # spin axis that the filter does not model, 200 samples. Most samples are near their
    # covariance, a few far off (the line that rectifies): the mean's interval is wide
    # ([3.4, 15.3] over 6 states) but one sample's average NEES (457) passes the bound (31),
    # so it fails; og3-navigator at 200 samples passes (transport-aided: test_kalman)
    from oscbudget.config import load_profile
    from oscbudget.montecarlo.run import run_budget, with_overrides

    root = Path(__file__).resolve().parents[2] / "profiles"
    text = (root / "transport-aided.yaml").read_text()
    marker = "    - {until: 2 h, a_z: 1 g, a_x: -0.1 g, ramp: 20 s}          # descent\n"
    assert marker in text
    (tmp_path / "p.yaml").write_text(text.replace(marker, marker + UNMODELLED.lstrip("\n")))
    c = run_budget(with_overrides(load_profile(tmp_path / "p.yaml"), samples=200)).consistency
    whole = c["stretches"][0]
    assert not c["consistent"] and whole["largest"] > whole["largest_bound"], c["stretches"]
    c = run_budget(with_overrides(load_profile(root / "og3-navigator.yaml"), samples=200)).consistency
    assert c["consistent"], c["stretches"]
