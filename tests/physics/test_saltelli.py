"""First- and total-order Sobol' indices from the Saltelli design (run.design: saltelli):
the estimators against the closed forms of the Ishigami function, a linear model and a
product, their intervals' coverage; then what a run of the design gives: the random
design's samples as its matrix A, exact zeros where an input cannot act, agreement with the
given-data estimator and the one-at-a-time table, growth bit for bit, and small runs."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from oscbudget.analyses.sensitivity import saltelli
from oscbudget.cli import cli

ROOT = Path(__file__).resolve().parents[2]


def _design(f, A, B):
    """f on the rows of A, B and each A_B^j (column j of A from B), built here, not by the code under test."""
    fAB = np.column_stack([f(np.where(np.arange(A.shape[1]) == j, B, A)) for j in range(A.shape[1])])
    return f(A), f(B), fAB


def ishigami(X, a=7.0, b=0.1):
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def ishigami_indices(a=7.0, b=0.1):
    # Ishigami and Homma (1990); Sobol' and Levitan (1999) for the total ones:
    # V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2, V_1 = (1 + b pi^4/5)^2 / 2, V_2 = a^2/8, V_3 = 0,
    # V_13 = 8 b^2 pi^8 / 225 the only interaction
    V = a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5
    V1, V2, V13 = (1 + b * math.pi**4 / 5) ** 2 / 2, a**2 / 8, 8 * b**2 * math.pi**8 / 225
    return np.array([V1, V2, 0.0]) / V, np.array([V1 + V13, V2, V13]) / V


def test_the_ishigami_indices_first_and_total():
    # 16,384 rows on [-pi, pi]^3: S = 0.314, 0.442, 0 and ST = 0.558, 0.442, 0.244 in closed
    # form; each estimate within 0.04 of it (the estimators' standard deviations there are
    # 0.004 - 0.011, measured over 200 repetitions) and each interval narrower than 0.1
    rng = np.random.default_rng(5)
    A, B = (rng.uniform(-math.pi, math.pi, (16_384, 3)) for _ in range(2))
    got = saltelli(*_design(ishigami, A, B), seed=1)
    S, ST = ishigami_indices()
    np.testing.assert_allclose(got["first_order"], S, atol=0.04)
    np.testing.assert_allclose(got["total_order"], ST, atol=0.04)
    for key in ("first_order_ci", "total_order_ci"):
        assert np.all(np.diff(got[key], axis=1) < 0.1), got[key]


def test_the_intervals_cover_the_ishigami_indices_at_their_confidence():
    # 100 independent designs of 1,024 rows: the 600 intervals (S and ST of three inputs) hold
    # their closed-form index in 95 % of them, within 3 binomial sigmas (0.027)
    S, ST = ishigami_indices()
    hits = []
    for rep in range(100):
        rng = np.random.default_rng(1000 + rep)
        A, B = (rng.uniform(-math.pi, math.pi, (1024, 3)) for _ in range(2))
        got = saltelli(*_design(ishigami, A, B), seed=rep)
        for key, truth in (("first_order_ci", S), ("total_order_ci", ST)):
            lo, hi = got[key].T
            hits += list((lo <= truth) & (truth <= hi))
    assert abs(np.mean(hits) - 0.95) < 3 * math.sqrt(0.95 * 0.05 / len(hits)), np.mean(hits)


def test_a_linear_model_has_equal_first_and_total_indices():
    # y = x1 + 2 x2 + 3 x3, standard normal inputs: S_i = ST_i = a_i^2 / 14 = 0.071, 0.286,
    # 0.643; at 8,192 rows each within 0.03 and inside its interval's reach (half-width + 0.01)
    a = np.array([1.0, 2.0, 3.0])
    rng = np.random.default_rng(7)
    A, B = rng.standard_normal((8192, 3)), rng.standard_normal((8192, 3))
    got = saltelli(*_design(lambda X: X @ a, A, B), seed=2)
    truth = a**2 / np.sum(a**2)
    for key in ("first_order", "total_order"):
        np.testing.assert_allclose(got[key], truth, atol=0.03)
        half = np.diff(got[f"{key}_ci"], axis=1)[:, 0] / 2
        assert np.all(np.abs(got[key] - truth) <= half + 0.01), (key, got[key], half)


def test_a_product_is_all_interaction():
    # y = x1 x2 + x3, standard normal: Var = 2, V_1 = V_2 = 0, V_12 = 1, V_3 = 1, so
    # S = 0, 0, 0.5 and ST = 0.5, 0.5, 0.5; at 8,192 rows each within 0.04
    rng = np.random.default_rng(9)
    A, B = rng.standard_normal((8192, 3)), rng.standard_normal((8192, 3))
    got = saltelli(*_design(lambda X: X[:, 0] * X[:, 1] + X[:, 2], A, B), seed=3)
    np.testing.assert_allclose(got["first_order"], [0.0, 0.0, 0.5], atol=0.04)
    np.testing.assert_allclose(got["total_order"], [0.5, 0.5, 0.5], atol=0.04)


def test_a_constant_output_and_too_few_rows_have_no_interval():
    f = np.ones(20)
    got = saltelli(f, f, np.ones((20, 2)), seed=0)
    assert np.all(np.isnan(got["first_order"])) and np.all(np.isnan(got["total_order_ci"]))
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((5, 2)), rng.standard_normal((5, 2))
    got = saltelli(*_design(lambda X: X[:, 0], A, B), seed=0)
    assert np.all(np.isfinite(got["total_order"])) and np.all(np.isnan(got["total_order_ci"]))


# --- runs of the design ---------------------------------------------------------------------

def _profile(tmp_path: Path, name: str, design: str) -> Path:
    """The example profile with run.design set (written beside the test's results)."""
    text = (ROOT / "profiles" / f"{name}.yaml").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("run: {"))
    out = tmp_path / f"{name}-{design}.yaml"
    out.write_text(text.replace(line, line.removesuffix("}") + f", design: {design}}}"))
    return out


def _run(profile: Path, out: Path, samples: int, *more: str):
    return CliRunner().invoke(cli, ["run", str(profile), "-o", str(out), "--samples", str(samples), "-q", *more])


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def og2(tmp_path_factory):
    """og2-rate at 600 samples, the Saltelli design and the random one."""
    tmp = tmp_path_factory.mktemp("og2")
    for design in ("saltelli", "random"):
        r = _run(_profile(tmp, "og2-rate", design), tmp / design, 600, *(("--no-report",) if design == "random" else ()))
        assert r.exit_code == 0, r.output
    return tmp


def test_the_designs_samples_are_the_random_designs(og2):
    # the matrix A is the random design's draw: the same samples and metrics, bit for bit
    a, b = (pq.read_table(og2 / d / "samples.parquet") for d in ("saltelli", "random"))
    assert a.column_names == b.column_names
    for c in a.column_names:
        assert np.array_equal(a[c].to_numpy(), b[c].to_numpy()), c
    assert _summary(og2 / "saltelli")["metrics"] == _summary(og2 / "random")["metrics"]


def test_an_input_that_cannot_act_has_indices_of_exactly_zero(og2):
    # og2-rate's rate error is set by z_c (its budget table gives z_c all but 1.2e-6 of the
    # variance, x_c and the spin rate the rest) and not reached by the platform's inputs (their
    # shares are 0): their A_B^j rows give f(A) itself, so both their indices are 0 to rounding
    # (1e-12); x_c's and the spin rate's total indices lie below 1e-4; and z_c's first- and
    # total-order indices are 1 within their intervals' reach
    s = _summary(og2 / "saltelli")
    share = {r["key"]: r["share"]["gyro.rate_error_peak"] for r in s["budget"]["rows"]}
    assert share["gyro.z_c"] == pytest.approx(1.0, abs=1e-5)
    row = s["sensitivity"]["gyro.rate_error_peak"]
    for name in ("ins.initial_tilt", "ins.accelerometer_bias"):
        assert share[name] == 0.0
        assert abs(row[name]["total_order"]) < 1e-12 and abs(row[name]["first_order"]) < 1e-12, (name, row[name])
    for name in ("gyro.x_c", "gyro.spin_rate"):
        assert 0 <= row[name]["total_order"] < 1e-4, (name, row[name])
    for key in ("first_order", "total_order"):  # within 1.5 half-widths (2.9 sigma) of 1
        lo, hi = row["gyro.z_c"][f"{key}_ci"]
        assert abs(row["gyro.z_c"][key] - 1.0) <= 1.5 * (hi - lo) / 2, (key, row["gyro.z_c"])


def test_the_designs_indices_agree_with_the_given_data_estimator(og2):
    # the same 600 samples: Saltelli's first-order index and the rank estimator's (the random
    # design's run) estimate the same S_i; they differ by at most 1.5 times the root sum
    # square of their 95 % half-widths (a 2.9-sigma test of two independent estimates; they
    # share A, so it is looser than that), for every metric and input; and S <= ST within
    # the intervals, as V_i <= V_Ti for every model, to an absolute 1e-5 of the variance
    # beside them: there the first-order estimator's difference of products has a bias its
    # bootstrap interval does not cover (x_c on og2-rate's tilt peak: S = 1.5e-6, its
    # interval [1.4e-7, 2.8e-6], against ST = 1.7e-10), and no budget reads an index that small
    sal, given = (_summary(og2 / d)["sensitivity"] for d in ("saltelli", "random"))
    assert "Saltelli" in _summary(og2 / "saltelli")["sensitivity_method"]["first_order"]
    compared = 0
    for metric, row in sal.items():
        for name, e in row.items():
            g = given[metric][name]
            h1, h2 = ((ci[1] - ci[0]) / 2 for ci in (e["first_order_ci"], g["first_order_ci"]))
            assert abs(e["first_order"] - g["first_order"]) <= 1.5 * math.hypot(h1, h2) + 1e-9, (metric, name, e, g)
            h3 = (e["total_order_ci"][1] - e["total_order_ci"][0]) / 2
            assert e["first_order"] <= e["total_order"] + h1 + h3 + 1e-5, (metric, name, e)
            compared += 1
    assert compared == 30  # five headline metrics, six dispersed inputs (the spin phase among them)


def test_the_designs_indices_agree_with_the_one_at_a_time_table(og2):
    # a contributor's one-at-a-time share of an additive metric is V_i / V = S_i = ST_i; og2's
    # ins.tilt_peak is a peak, not additive (the table's RSS is 1.6x its sigma there), so the
    # comparison is of order: the contributors ranked by share and by total index agree on
    # the largest, for every headline metric, and a contributor without share has ST below
    # 1e-4: the spin phase turns the rotor's response to a step against the lateral
    # forcing's, an interaction alone (3.4e-6 of the rate error's variance), which one at a
    # time cannot show
    s = _summary(og2 / "saltelli")
    for metric, row in s["sensitivity"].items():
        share = {r["key"]: r["share"][metric] for r in s["budget"]["rows"]}
        assert max(share, key=share.get) == max(row, key=lambda k: row[k]["total_order"]), metric
        for name, sh in share.items():
            if sh == 0.0:
                assert abs(row[name]["total_order"]) < 1e-4, (metric, name)


def test_the_report_shows_both_indices_and_says_how(og2):
    html = (og2 / "saltelli" / "report.html").read_text()
    assert "ST " in html and "S1 " in html and "Jansen" in html and "Saltelli et al." in html
    assert (og2 / "saltelli" / "report.pdf").stat().st_size > 0


def test_the_random_sources_are_one_factor_and_held_in_the_inputs_rows(tmp_path):
    # transport-aided draws accelerometer and fix noise per sample. Its factor random_sources
    # has indices but no rank correlation; x_c barely reaches any metric there (its table row
    # is 0 to 1e-9 of each metric), so its total index lies below 1e-6 for the noise-driven
    # aided errors too: its A_B^j rows keep A's realisations (were they B's, x_c's total index
    # would be the random sources' own, above 0.5), and only the random sources' rows take B's
    out = tmp_path / "r"
    r = _run(_profile(tmp_path, "transport-aided", "saltelli"), out, 40, "--no-report")
    assert r.exit_code == 0, r.output
    s = _summary(out)
    assert s["design"] == "saltelli" and s["sensitivity_method"]["factors"][-1] == "random_sources"
    for metric, row in s["sensitivity"].items():
        e = row["random_sources"]
        assert e["rank_correlation"] is None and e["total_order"] is not None, metric
        assert abs(row["gyro.x_c"]["total_order"]) < 1e-6, (metric, row["gyro.x_c"])
    fix = s["sensitivity"]["nav.aided_position_error_final"]["random_sources"]
    assert fix["total_order"] > 0.5, fix  # the fixes' noise sets the aided error at the end


def test_a_saltelli_run_grows_bit_for_bit(tmp_path):
    from test_grow import _same_results

    prof = _profile(tmp_path, "og2-rate", "saltelli")
    assert _run(prof, tmp_path / "grown", 37, "--no-report").exit_code == 0
    r = _run(prof, tmp_path / "grown", 90, "--no-report", "--resume")
    assert r.exit_code == 0, r.output
    assert _run(prof, tmp_path / "single", 90, "--no-report", "--workers", "2").exit_code == 0
    _same_results(tmp_path / "grown", tmp_path / "single")
    assert _summary(tmp_path / "grown")["sensitivity"]["gyro.rate_error_peak"]["gyro.z_c"]["total_order"] > 0.5


@pytest.mark.parametrize(("samples", "intervals"), [(1, None), (5, False), (9, True)])
def test_a_small_saltelli_run_says_what_it_can(tmp_path, samples, intervals):
    # one sample: no sensitivity at all; five: indices without intervals; nine: both
    out = tmp_path / "r"
    r = _run(_profile(tmp_path, "og2-rate", "saltelli"), out, samples)
    assert r.exit_code == 0, r.output
    sens = _summary(out)["sensitivity"]
    if intervals is None:
        assert sens is None
        return
    e = sens["ins.position_error_peak"]["gyro.z_c"]
    assert e["total_order"] is not None and (None not in e["total_order_ci"]) == intervals


def test_a_killed_saltelli_run_resumes_with_its_design_rows_whole(tmp_path):
    # killed after two of five chunks, resumed on another chunk size: the chunks kept carry
    # their B and A_B^j rows, only the missing three are computed, and every row's metric is
    # the uninterrupted run's, bit for bit
    from test_resume import Crashing

    from oscbudget.config import load_profile
    from oscbudget.montecarlo.chunks import ChunkStore
    from oscbudget.montecarlo.run import run_budget

    prof = load_profile(_profile(tmp_path, "og2-rate", "saltelli"))
    prof = dataclasses.replace(prof, run=dataclasses.replace(prof.run, samples=50))
    whole = run_budget(prof, chunk=17)
    store = ChunkStore(tmp_path / "out")
    with pytest.raises(KeyboardInterrupt):
        run_budget(prof, chunk=10, backend=Crashing(2), store=store)
    counting = Crashing(10**9)
    again = run_budget(prof, chunk=999, backend=counting, store=store, resume=True)
    assert counting.computed == 3
    assert whole.design is not None and again.design is not None and len(whole.design) == 7 * 5  # (B + 6) x 5
    for k in whole.design:
        assert np.array_equal(whole.design[k], again.design[k]), k


def test_a_saltelli_run_with_nothing_dispersed_or_random_has_no_design_rows():
    # a gyro built in code, nothing dispersed and no noise: no factors, so no B or A_B^j rows
    # are run and the summary has no sensitivity, as a random run of it has none
    from helpers import G0, gyro_spec, profile

    from oscbudget.montecarlo.run import run_budget
    from oscbudget.results.write import sensitivity

    prof = profile(gyro_spec("OG1", "rate"), [{"until": 20.0, "a_z": G0}], step=1.0)
    prof = dataclasses.replace(prof, run=dataclasses.replace(prof.run, samples=12, design="saltelli"))
    result = run_budget(prof)
    assert result.design is None
    assert sensitivity(result) == {"sensitivity": None, "sensitivity_method": None}
