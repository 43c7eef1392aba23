"""The budget table's cheap rows (breakdown): a single input's one-at-a-time run interpolated
from a few of its samples, against the same run computed sample by sample here."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from oscbudget.config import load_profile
from oscbudget.montecarlo.run import run_budget, simulate, with_overrides
from oscbudget.sampling import SampleSet, draw
from oscbudget.studies.breakdown import INTERPOLATION_TOLERANCE, SIGMA_FLOOR, budget_table, contributors

ROOT = Path(__file__).resolve().parents[2]


def _sampled(prof, key: str, names: list[str], n: int) -> dict[str, float]:
    """The row as the first release computed it: every sample run, the input at its drawn
    value, every other input nominal, every random source off (or on alone)."""
    c = next(c for c in contributors(prof) if c.key == key)
    full = draw(prof, 0, n)
    values = {d.path: (full.values[d.path] if d.path in c.paths else np.full(n, d.nominal())) for d in prof.dispersed()}
    quiet = dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, random=()))
    m = simulate(prof if c.source == "random_vibration" else quiet, SampleSet(full.index, values),
                 noise=frozenset({c.source} if c.source else ())).metrics
    return {k: float(np.std(m[k], ddof=1)) for k in names}


@pytest.mark.parametrize("name, n", [("fighter-climb", 400), ("missile-boost", 300), ("og2-rate", 300),
                                     ("transport-aided", 200)])
def test_interpolated_rows_are_the_sampled_rows_within_their_tolerance(name, n):
    # tolerance: 1 % of the row's sigma or 1e-3 of the metric's full sigma, whichever is
    # larger (the rule the checks hold at each interval's midpoint); seen at most 0.6 of it
    prof = with_overrides(load_profile(ROOT / "profiles" / f"{name}.yaml"), samples=n)
    table = budget_table(prof)
    single = {c.key for c in contributors(prof) if c.source is None and len(c.paths) == 1}
    assert single and (name != "transport-aided" or len(single) < len(table["rows"]))  # it has a two-channel tilt
    for row in table["rows"]:
        if row["key"] not in single:
            assert row["ran"] == n  # several channels, or a source: run sample by sample
            continue
        assert row["ran"] < n / 2, row["key"]
        ref = _sampled(prof, row["key"], table["metrics"], n)
        for k, sd in ref.items():
            tol = max(INTERPOLATION_TOLERANCE * sd, SIGMA_FLOOR * table["totals"][k]["sigma"])
            assert abs(row["sigma"][k] - sd) <= tol, (row["key"], k, row["sigma"][k], sd)


def test_a_linear_input_is_proved_so_in_nine_samples_and_its_row_is_exact():
    # the final position error is linear in x_c (analytic tier): the four midpoints of the
    # five first nodes land on the line, no interval is halved, and the row is the slope
    # times the drawn spread to rounding (1e-9)
    prof = with_overrides(load_profile(ROOT / "profiles" / "og3-tuned.yaml"), samples=500)
    table = budget_table(prof)
    row = next(r for r in table["rows"] if r["key"] == "gyro.x_c")
    assert row["ran"] == 9
    ref = _sampled(prof, "gyro.x_c", ["ins.position_error_final"], 500)["ins.position_error_final"]
    assert row["sigma"]["ins.position_error_final"] == pytest.approx(ref, rel=1e-9)


def test_the_full_sigma_is_the_runs_own_and_budget_samples_sets_the_rows():
    prof = with_overrides(load_profile(ROOT / "profiles" / "og2-rate.yaml"), samples=300)
    prof = dataclasses.replace(prof, run=dataclasses.replace(prof.run, budget_samples=120))
    result = run_budget(prof)
    given = budget_table(prof, everything=result.metrics)
    alone = budget_table(prof)
    assert given["samples"] == alone["samples"] == 120
    for k in given["metrics"]:
        assert given["totals"][k]["sigma"] == alone["totals"][k]["sigma"]  # bit for bit: the same samples
        assert given["totals"][k]["sigma"] == float(np.std(result.metrics[k][:120], ddof=1))
    assert [r["sigma"] for r in given["rows"]] == [r["sigma"] for r in alone["rows"]]
    assert max(r["ran"] for r in given["rows"]) <= 120


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_a_table_of_few_samples(n):
    # N = 1 still gives a table of two samples (a standard deviation needs them); 2, 3 and 6
    # are fewer than the first nodes: every sample is computed, none interpolated
    prof = with_overrides(load_profile(ROOT / "profiles" / "og2-rate.yaml"), samples=n)
    table = budget_table(prof)
    m = max(2, n)
    assert table["samples"] == m
    for row in table["rows"]:
        assert row["ran"] <= m
        if row["key"] == "gyro.x_c":
            ref = _sampled(prof, "gyro.x_c", table["metrics"], m)
            for k, sd in ref.items():
                assert row["sigma"][k] == pytest.approx(sd, rel=1e-9, abs=1e-9 * abs(sd) + 1e-300) or sd < 1e-12
