"""The gate: verdicts on distributions whose percentile is known, the bounds' coverage,
JUnit, exit codes, the step summary, and regression against a baseline."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from junitparser import Error, Failure, JUnitXml
from scipy import stats as sps

from oscbudget import gating as gate
from oscbudget.analyses.stats import quantile_bounds
from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.montecarlo.run import run_budget, with_overrides
from oscbudget.results.write import write_results

ROOT = Path(__file__).resolve().parents[2]
OG2 = ROOT / "profiles" / "og2-rate.yaml"
Z95 = sps.norm.ppf(0.95)  # the true P95 of a standard normal


def normal(n, seed):
    return np.random.default_rng(seed).standard_normal(n)


def verdict(values, **kw):
    spec = {"metric": "m", "unit": "-", "percentile": 95.0, "max": None, "min": None, "confidence": 0.9, **kw}
    return gate.judge(values, **spec)


def test_pass_fail_and_inconclusive_where_the_true_percentile_is_known():
    x = normal(2000, 1)
    assert verdict(x, max=2.0).verdict == gate.PASS           # true P95 1.645, 0.35 below
    assert verdict(x, max=1.3).verdict == gate.FAIL
    near = verdict(x, max=Z95 + 0.01)                         # 0.6 % above the truth: 2000 cannot tell
    assert near.verdict == gate.INCONCLUSIVE and near.needed > 2000
    assert verdict(x, min=1.3).verdict == gate.PASS and verdict(x, min=2.0).verdict == gate.FAIL
    both = verdict(x, min=1.3, max=2.0)
    assert both.verdict == gate.PASS and both.margin == pytest.approx(min(2.0 - both.estimate, both.estimate - 1.3))
    assert verdict(x, min=1.3, max=1.5).verdict == gate.FAIL
    # a 59-sample run can pass P95 at 0.95 only with its maximum (Wilks); 58 cannot pass at all
    assert verdict(normal(59, 2), max=1e9, confidence=0.95).verdict == gate.PASS
    assert verdict(normal(58, 2), max=1e9, confidence=0.95).verdict == gate.INCONCLUSIVE


def test_the_bounds_cover_the_true_percentile_at_their_confidence():
    # 2000 repetitions of N = 200: each one-sided bound holds in >= c of them, within 3 standard
    # errors (sqrt(c (1 - c) / 2000) = 0.0067 at c = 0.9)
    reps, n, c = 2000, 200, 0.9
    lo_ok = hi_ok = 0
    for r in range(reps):
        lo, hi = quantile_bounds(normal(n, 100 + r), 0.95, c)
        lo_ok += lo <= Z95
        hi_ok += hi >= Z95
    se = np.sqrt(c * (1 - c) / reps)
    assert lo_ok / reps >= c - 3 * se and hi_ok / reps >= c - 3 * se
    # so a limit at the true percentile passes (or fails) in at most 1 - c of the repetitions
    passes = sum(verdict(normal(n, 5000 + r), max=Z95).verdict == gate.PASS for r in range(500))
    assert passes / 500 <= (1 - c) + 3 * np.sqrt(c * (1 - c) / 500)


def _fewest_deciding(p, confidence, f, top):
    """Brute force, apart from gate and stats: the fewest N <= top at which the one-sided
    upper bound on the p-quantile (at the given confidence, the smallest rank u with
    P(Binomial(N, p) <= u - 1) >= confidence) lies below a limit at level f of the
    distribution with probability >= 0.9, i.e. P(Binomial(N, f) >= u) >= 0.9."""
    ns = np.arange(1, top + 1)
    u = sps.binom.ppf(confidence, ns, p) + 1           # smallest u with cdf(u - 1) >= confidence
    power = np.where(u <= ns, sps.binom.sf(u - 1, ns, f), 0.0)
    return int(ns[np.argmax(power >= 0.9)]) if np.any(power >= 0.9) else None


def test_the_samples_it_asks_for_decide_the_limit():
    # true P95 = 1.645, limit at the true P96 (1.751): at N = 300 mostly inconclusive. The
    # number asked for at the truth is the brute-force fewest N with power 0.9 (about
    # (z_0.9 + z_0.9)^2 p (1 - p) / 0.01^2 = 3120 in the normal approximation)
    limit = sps.norm.ppf(0.96)
    need = gate._samples_to_decide(0.95, 0.9, [(0.96, True)])
    assert need == _fewest_deciding(0.95, 0.9, 0.96, 6000)
    runs = [verdict(normal(300, 7 + r), max=limit) for r in range(21)]
    assert sum(v.verdict == gate.INCONCLUSIVE and v.needed is not None for v in runs) >= 10
    # each run asks for what its own estimate of the limit's level f calls for
    for v, r in zip(runs, range(21), strict=True):
        if v.verdict == gate.INCONCLUSIVE and v.needed:
            xs = np.sort(normal(300, 7 + r))
            f = float(np.interp(limit, xs, np.linspace(0.0, 1.0, xs.size)))
            if f > 0.95:
                assert v.needed == _fewest_deciding(0.95, 0.9, f, 4 * v.needed), r
    # with the number asked for at the truth, the gate passes 9 times in 10: over 60
    # repetitions at least 48 (3 binomial standard deviations below 54), and never fails
    decided = [verdict(normal(need, 900 + r), max=limit).verdict for r in range(60)]
    assert decided.count(gate.PASS) >= 48 and gate.FAIL not in decided


def test_regression_needs_a_real_and_significant_change():
    base = normal(5000, 11)
    same = normal(5000, 12)
    r = gate.compare(same, base, metric="m", percentile=95, upward_is_worse=True, tolerance=0.02)
    assert not r.regressed and r.change_ci[0] < 0 < r.change_ci[1]
    shifted = 1.05 * normal(5000, 13)
    r = gate.compare(shifted, base, metric="m", percentile=95, upward_is_worse=True, tolerance=0.02)
    # the change is the ratio of the two runs' P95s (np.percentile here), less one; its
    # interval covers the true 5 % and excludes 0
    assert r.change == pytest.approx(np.percentile(shifted, 95) / np.percentile(base, 95) - 1, rel=1e-12)
    assert r.regressed and r.change_ci[0] > 0 and r.change_ci[0] < 0.05 < r.change_ci[1]
    # the same shift with few samples is not significant, and a shift the good way never fails
    few = gate.compare(1.05 * normal(200, 14), normal(200, 15), metric="m", percentile=95, upward_is_worse=True,
                       tolerance=0.02)
    assert not few.regressed
    better = gate.compare(0.9 * normal(5000, 16), base, metric="m", percentile=95, upward_is_worse=True, tolerance=0.0)
    assert not better.regressed and not better.worse


# ----------------------------------------------------------------------------- through the CLI


def _results(tmp_path, name, prof):
    out = tmp_path / name
    write_results(run_budget(prof), out)
    return out


def _limits_file(tmp_path, text):
    path = tmp_path / "limits.yaml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def og2(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("og2")
    return _results(tmp, "res", with_overrides(load_profile(OG2), samples=400))


def test_exit_codes_junit_summary_and_step_summary(og2, tmp_path):
    frame_p95 = json.loads((og2 / "summary.json").read_text())["metrics"]["ins.position_error_peak"]["p95"]
    text = (f"limits:\n"
            f"  - {{metric: ins.position_error_peak, percentile: 95, max: {2 * frame_p95}, confidence: 0.9}}\n"
            f"  - {{metric: ins.position_error_peak, percentile: 95, max: {0.5 * frame_p95}, confidence: 0.9}}\n"
            f"  - {{metric: ins.position_error_peak, percentile: 95, max: {1.001 * frame_p95}, confidence: 0.9}}\n")
    limits = _limits_file(tmp_path, text)
    step = tmp_path / "step.md"
    junit = tmp_path / "gate.xml"
    r = CliRunner().invoke(cli, ["gate", str(og2), "--limits", str(limits), "--junit", str(junit)],
                           env={"GITHUB_STEP_SUMMARY": str(step)})
    assert r.exit_code == 1, r.output  # one fails: fail wins over inconclusive
    assert "PASS" in r.output and "FAIL" in r.output and "INCONCLUSIVE" in r.output
    suite = next(iter(JUnitXml.fromfile(str(junit))))
    cases = list(suite)
    assert len(cases) == 3
    kinds = [type(c.result[0]).__name__ if c.result else "pass" for c in cases]
    assert kinds == ["pass", "Failure", "Error"]
    fail = cases[1].result[0]
    assert isinstance(fail, Failure) and "line 3" in fail.message and f"{0.5 * frame_p95:.4g}" in fail.message
    assert isinstance(cases[2].result[0], Error) and "samples would decide" in cases[2].result[0].message
    md = step.read_text()
    assert md.startswith("### oscbudget gate") and md.count("| `ins.position_error_peak`") == 3
    g = json.loads((og2 / "summary.json").read_text())["gate"]
    assert g["verdict"] == "fail" and g["exit_code"] == 1 and [x["verdict"] for x in g["limits"]] == [
        "pass", "fail", "inconclusive"]
    # pass alone exits 0, inconclusive alone exits 3
    for body, code in ((f"{2 * frame_p95}", 0), (f"{1.001 * frame_p95}", 3)):
        lim = _limits_file(tmp_path, f"limits:\n  - {{metric: ins.position_error_peak, percentile: 95, max: {body}}}\n")
        assert CliRunner().invoke(cli, ["gate", str(og2), "--limits", str(lim)]).exit_code == code


def test_bad_gate_input_exits_2_with_the_key_and_line(og2, tmp_path):
    bad = _limits_file(tmp_path, "limits:\n  - {metric: ins.positon_error_peak, percentile: 95, max: 1 km}\n"
                                 "  - {metric: ins.tilt_peak, percentile: 95, max: 1 urad, min: 2 urad}\n")
    r = CliRunner().invoke(cli, ["gate", str(og2), "--limits", str(bad)])
    assert r.exit_code == 2 and "did you mean 'ins.position_error_peak'" in r.output and "(line 2)" in r.output
    assert "min must be below max" in r.output and "(line 3)" in r.output
    aided = _limits_file(tmp_path, "limits:\n  - {metric: nav.aided_position_error_peak, percentile: 95, max: 1 km}\n")
    r = CliRunner().invoke(cli, ["gate", str(og2), "--limits", str(aided)])
    assert r.exit_code == 2 and "not in these results" in r.output
    r = CliRunner().invoke(cli, ["gate", str(tmp_path / "none")])
    assert r.exit_code == 2 and "no oscbudget results" in r.output
    r = CliRunner().invoke(cli, ["gate", str(og2), "--baseline", str(og2), "--tolerance", "lots"])
    assert r.exit_code == 2 and "--tolerance" in r.output


def test_run_gate_in_one_command(tmp_path):
    junit = tmp_path / "j.xml"
    r = CliRunner().invoke(cli, ["run", str(ROOT / "profiles" / "transport-aided.yaml"), "-o", str(tmp_path / "t"),
                                 "--samples", 80, "--no-report", "-q", "--gate", "--junit", str(junit)])
    # the example's limits: aided P95 <= 150 m and unaided P95 <= 20 km, both far inside (at 80
    # samples the upper 0.9-bounds are about 61 m and 8.8 km; 45 samples are the fewest that pass)
    assert r.exit_code == 0, r.output
    assert "gate: PASS" in r.output and len(list(next(iter(JUnitXml.fromfile(str(junit)))))) == 2


@pytest.mark.slow
def test_baseline_same_design_passes_and_a_real_5_percent_shift_fails(tmp_path):
    # og2-rate's errors are linear in its sources (x_c, z_c, tilt, bias): scaling their spreads
    # by 1.05 shifts every navigation metric by 5 %
    text = OG2.read_text()
    shifted = (text.replace("nominal: 3 um, tol: 1.5 um", "nominal: 3.15 um, tol: 1.575 um")
                   .replace("nominal: 0 um, tol: 0.5 um", "nominal: 0 um, tol: 0.525 um")
                   .replace("sd: 10 urad", "sd: 10.5 urad").replace("sd: 30 ug", "sd: 31.5 ug"))
    assert shifted.count("1.575 um") == 1 and shifted.count("0.525 um") == 1 and "10.5 urad" in shifted
    (tmp_path / "b.yaml").write_text(shifted)
    n = 16_000  # the P95's standard error is then 1 %, so a 5 % shift stands out
    base = _results(tmp_path, "base", with_overrides(load_profile(OG2), samples=n, seed=21))
    again = _results(tmp_path, "again", with_overrides(load_profile(OG2), samples=n, seed=22))
    moved = _results(tmp_path, "moved", with_overrides(load_profile(tmp_path / "b.yaml"), samples=n, seed=23))
    lim = _limits_file(tmp_path, "limits:\n  - {metric: ins.position_error_final, percentile: 95, max: 10 km}\n")
    r = CliRunner().invoke(cli, ["gate", str(again), "--limits", str(lim), "--baseline", str(base), "--tolerance", "2%"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["gate", str(moved), "--limits", str(lim), "--baseline", str(base), "--tolerance", "2%"])
    assert r.exit_code == 1 and "REGRESSED" in r.output, r.output
    assert "different profile" in r.output  # the profile hash differs: a warning, not an error
    g = json.loads((moved / "summary.json").read_text())["gate"]["baseline"][0]
    # the change is that of the two folders' P95s, read here from their samples; the true
    # shift is 5 % in every input that enters linearly, so in the metric: its interval covers it
    q = [np.percentile(pd.read_parquet(d / "samples.parquet")["ins.position_error_final"], 95) for d in (moved, base)]
    assert g["change"] == pytest.approx(q[0] / q[1] - 1, rel=1e-12) and g["regressed"]
    assert g["change_ci"][0] < 0.05 < g["change_ci"][1]


def test_the_example_ci_job_uses_real_options():
    import shlex

    import yaml

    job = yaml.safe_load((ROOT / "examples" / "ci" / "oscbudget-gate.yml").read_text())["jobs"]["budget"]
    commands = [shlex.split(s["run"]) for s in job["steps"] if str(s.get("run", "")).startswith("oscbudget")]
    assert [c[1] for c in commands] == ["run", "gate"]
    for c in commands:
        command = cli.commands[c[1]]
        known = {o for p in command.params for o in getattr(p, "opts", [])}
        assert {a for a in c[2:] if a.startswith("-")} <= known, c
    assert (ROOT / commands[0][2]).exists()


def test_the_order_statistic_bootstrap_is_the_resampling_bootstrap():
    # the exact shortcut against brute-force resampling of 600 samples: the 2.5, 50 and
    # 97.5 % points of the bootstrapped P95 agree to the resampling's own scatter (3 %)
    x = normal(600, 31)
    rng = np.random.default_rng(5)
    brute = np.percentile(x[rng.integers(0, x.size, (4000, x.size))], 95, axis=1)
    fast = gate._bootstrap(x, 95, np.random.default_rng(6))
    for q in (2.5, 50, 97.5):
        assert np.percentile(fast, q) == pytest.approx(np.percentile(brute, q), rel=0.03)


def test_the_samples_asked_for_are_the_exact_binomials():
    """A limit beyond every one of 40 samples: no upper bound exists below Wilks' 45 samples,
    and 45 decide it (the normal approximation asked for 125). In general the smallest N at
    which the bound clears the limit 9 times in 10, found here by a plain scan over N."""
    from oscbudget.analyses.stats import order_bounds

    v = verdict(normal(40, 3), max=100.0)
    assert v.verdict == gate.INCONCLUSIVE and v.needed == 45
    for f in (0.97, 0.99, 0.93):
        n = 1
        while True:
            lo, up = order_bounds(n, 0.95, 0.9)
            ok = (sps.binom.sf(up - 1, n, f) if up else 0.0) if f > 0.95 else (sps.binom.cdf(lo - 1, n, f) if lo else 0.0)
            if ok >= 0.9:
                break
            n += 1
        assert gate._samples_to_decide(0.95, 0.9, [(f, True)]) == n, f
