"""First-order Sobol' indices from the given sample (oscbudget.analyses.sensitivity): the estimator
against the Ishigami function's and a linear model's closed forms, its intervals' coverage,
and what a run's summary.json and report carry."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from oscbudget.analyses.sensitivity import first_order, indices
from oscbudget.cli import cli

ROOT = Path(__file__).resolve().parents[2]


def ishigami(X, a=7.0, b=0.1):
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def ishigami_first_order(a=7.0, b=0.1):
    # Ishigami and Homma (1990): V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2,
    # V_1 = (1 + b pi^4/5)^2 / 2, V_2 = a^2/8, V_3 = 0
    V = a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5
    return np.array([(1 + b * math.pi**4 / 5) ** 2 / 2 / V, a**2 / 8 / V, 0.0])


def test_the_ishigami_indices_are_recovered_within_their_intervals():
    # 20,000 uniform samples on [-pi, pi]^3: S = 0.3139, 0.4424, 0 in closed form; each
    # estimate within its 95 % interval (and within 0.03), the interval narrower than 0.1
    X = np.random.default_rng(3).uniform(-math.pi, math.pi, (20_000, 3))
    cols = {"x1": X[:, 0], "x2": X[:, 1], "x3": X[:, 2], "y": ishigami(X)}
    got = indices(["x1", "x2", "x3"], ["y"], cols.__getitem__, seed=1)["metrics"]["y"]
    for name, want in zip(("x1", "x2", "x3"), ishigami_first_order(), strict=True):
        lo, hi = got[name]["first_order_ci"]
        assert lo <= want <= hi and hi - lo < 0.1, (name, got[name], want)
        assert got[name]["first_order"] == pytest.approx(want, abs=0.03)


def test_the_intervals_cover_a_linear_models_indices_at_their_confidence():
    # y = x1 + 2 x2 + 3 x3 with standard normal inputs: S_i = a_i^2 / 14. Over 120 independent
    # samples of 1,000, each 95 % interval holds its index in 95 % of them: the fraction over
    # the 360 intervals lies within 3 binomial sigmas (0.035) of 0.95
    a = np.array([1.0, 2.0, 3.0])
    truth = a**2 / np.sum(a**2)
    rng = np.random.default_rng(11)
    hits = []
    for rep in range(120):
        X = rng.standard_normal((1000, 3))
        cols = {f"x{i}": X[:, i] for i in range(3)} | {"y": X @ a}
        got = indices(["x0", "x1", "x2"], ["y"], cols.__getitem__, seed=rep)["metrics"]["y"]
        for i in range(3):
            lo, hi = got[f"x{i}"]["first_order_ci"]
            hits.append(lo <= truth[i] <= hi)
    assert abs(np.mean(hits) - 0.95) < 3 * math.sqrt(0.95 * 0.05 / len(hits)), np.mean(hits)


def test_a_constant_output_and_too_few_samples_have_no_index():
    x = np.arange(10.0)
    assert math.isnan(first_order(x, np.ones(10)))
    cols = {"x": x[:5], "y": x[:5] ** 2}
    got = indices(["x"], ["y"], cols.__getitem__, seed=0)["metrics"]["y"]["x"]
    assert got["first_order"] is not None and got["first_order_ci"] == [None, None]


def test_a_runs_summary_and_report_carry_the_indices_and_they_agree_with_the_budget_table(tmp_path):
    # og1-step at 2,000 samples: summary.json's sensitivity names every dispersed input for each
    # headline metric; x_c, the input that drives the angle error linearly, has S1 inside its
    # interval's reach of the budget table's one-at-a-time share (both estimate V_i / V for an
    # additive contributor; tolerance the interval's half-width plus 0.05 for the peak's
    # nonlinearity); the indices sum to at most about 1; the report shows them
    prof = ROOT / "profiles" / "og1-step.yaml"
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(tmp_path / "r"), "--samples", "2000", "-q"])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    sens = s["sensitivity"]  # DESIGN.md: metric -> input -> rank_correlation, first_order, first_order_ci
    method = s["sensitivity_method"]
    assert method["samples"] == 2000 and "Gamboa" in method["first_order"]
    metric = "gyro.angle_error_peak"
    row = sens[metric]
    assert set(row["gyro.x_c"]) >= {"rank_correlation", "first_order", "first_order_ci"}
    import pyarrow.parquet as pq

    drawn = [c.removeprefix("input.") for c in pq.read_table(tmp_path / "r" / "samples.parquet").column_names
             if c.startswith("input.")]
    assert "gyro.x_c" in row and set(row) <= set(drawn)
    share = {b["key"]: b["share"][metric] for b in s["budget"]["rows"]}
    xc = row["gyro.x_c"]
    lo, hi = xc["first_order_ci"]
    assert abs(xc["first_order"] - share["gyro.x_c"]) <= (hi - lo) / 2 + 0.05, (xc, share["gyro.x_c"])
    assert sum(v["first_order"] for v in row.values() if v["first_order"] is not None) < 1.1
    html = (tmp_path / "r" / "report.html").read_text()
    assert "S1 " in html and "Gamboa, Klein and" in html
