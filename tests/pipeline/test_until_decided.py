"""`run --gate --until-decided`: the run grown look by look until every limit decides, each look
judged at its share of the limit's 1 - confidence (gate.spending) so that a wrong verdict stays
as rare as the limit's confidence allows.

The error rates are measured by simulation on samples whose true percentile is known (an
exponential's P95 is ln 20), and bounded exactly by a binomial random walk that does not use
the gate's code: at the limit's percentile the count of samples below the limit is a sum of
Bernoulli(p) draws, and a look passes when it reaches the upper bound's rank.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import stats as sps

from oscbudget import gating as gate
from oscbudget.cli import cli

ROOT = Path(__file__).resolve().parents[2]
P95 = math.log(20.0)  # the exponential's 95th percentile
ALPHA = 0.05
REPS = 2000
#: the simulation's allowance above ALPHA: three binomial standard deviations of REPS runs
SLACK = 3.0 * math.sqrt(ALPHA * (1 - ALPHA) / REPS)


def _rates(true_over_limit: float, spend=gate.spending, reps: int = REPS, first: int = 200, cap: int = 3200):
    """The share of runs ending in pass, fail, inconclusive, and the mean samples used, for a
    P95 max limit that the true P95 exceeds by the factor true_over_limit."""
    rng = np.random.default_rng(int(true_over_limit * 1000))
    schedule = gate.looks(first, cap)
    limit = [{"metric": "m", "unit": "m", "percentile": 95.0, "max": P95 / true_over_limit, "min": None,
              "confidence": 1 - ALPHA}]
    counts = {gate.PASS: 0, gate.FAIL: 0, gate.INCONCLUSIVE: 0}
    used = 0
    original = gate.spending
    gate.spending = spend
    try:
        for _ in range(reps):
            x = rng.exponential(size=cap)
            k, (v,) = gate.until_decided(lambda n, x=x: {"m": x}, limit, schedule, count_needed=False)
            counts[v.verdict] += 1
            used += schedule[k]
    finally:
        gate.spending = original
    return {key: c / reps for key, c in counts.items()}, used / reps


def _naive(schedule):
    return [1.0] * len(schedule)


def test_the_schedule_doubles_to_the_cap_and_spends_all_of_alpha():
    assert gate.looks(100, 1600) == [100, 200, 400, 800, 1600]
    assert gate.looks(100, 1000) == [100, 200, 400, 800, 1000]
    assert gate.looks(100, 100) == [100]
    shares = gate.spending([100, 200, 400, 800, 1600])
    assert shares == [1 / 16, 1 / 16, 1 / 8, 1 / 4, 1 / 2]
    assert math.isclose(sum(gate.spending([7, 14, 28, 50])), 1.0, rel_tol=1e-15)
    assert gate.spent(0.95, 1.0) == 0.95 and math.isclose(gate.spent(0.95, 0.25), 0.9875, rel_tol=1e-15)


def test_one_look_is_the_plain_gate():
    x = np.random.default_rng(3).exponential(size=500)
    spec = {"metric": "m", "unit": "m", "percentile": 95.0, "max": 3.2, "min": None, "confidence": 0.9}
    k, (v,) = gate.until_decided(lambda n: {"m": x}, [spec], gate.looks(500, 400))
    assert k == 0 and v == gate.judge(x, **spec)


@pytest.mark.parametrize(("true_over_limit", "wrong"), [(1.0, gate.PASS), (1.0, gate.FAIL), (1.05, gate.PASS),
                                                         (0.95, gate.FAIL)])
def test_a_wrong_verdict_is_no_likelier_than_the_limits_confidence_allows(true_over_limit, wrong):
    # at the limit both verdicts are wrong; 5 % above it a pass is, 5 % below it a fail is.
    # Tolerance: ALPHA plus three binomial standard deviations of REPS runs (0.0646)
    rates, _ = _rates(true_over_limit)
    assert rates[wrong] <= ALPHA + SLACK, rates


def test_looking_again_without_spending_breaks_the_bound():
    # the oracle's power: judging every look at the full confidence passes a limit the true P95
    # sits on far more often than 5 % (about 13 % over five looks), and the test above would see it
    rates, _ = _rates(1.0, spend=_naive)
    assert rates[gate.PASS] > ALPHA + SLACK, rates


def test_the_gate_decides_a_limit_5_percent_off_often_and_a_clear_one_at_once():
    above, n_above = _rates(1.05, reps=400)
    below, n_below = _rates(0.95, reps=400)
    # at 3,200 samples the P95's 0.975-bounds are about +-4.4 % wide: about half the runs decide
    assert above[gate.FAIL] > 0.3 and below[gate.PASS] > 0.3, (above, below)
    # a limit 30 % clear at 1,000 samples: its first look, at 1/16 of alpha (confidence 0.9969),
    # puts the bound at the 0.969-quantile, 3.47 against the limit's 4.28: passed at once
    clear, used = _rates(0.7, reps=100, first=1000, cap=16000)
    assert clear[gate.PASS] == 1.0 and used == 1000


def _crossing_probability(shares, schedule, p=0.95, alpha=ALPHA):
    """P(some look passes) for a limit at the true p-quantile, exactly: B_n ~ the count of the
    n samples below the limit, a binomial random walk; look k passes when B_(n_k) >= u_k,
    u_k the smallest rank whose binomial CDF reaches the look's confidence (independent of
    gate.judge and stats.order_bounds: a direct search of the CDF)."""
    alive = np.array([1.0])  # the distribution of B over the paths that have not passed yet
    crossed, last = 0.0, 0
    for n, share in zip(schedule, shares, strict=True):
        step = sps.binom.pmf(np.arange(n - last + 1), n - last, p)
        alive = np.convolve(alive, step)
        c = 1 - alpha * share
        cdf = sps.binom.cdf(np.arange(n + 1), n, p)  # P(B <= k - 1) at index k - 1
        u = int(np.flatnonzero(cdf >= c)[0]) + 1  # the 1-based rank of the upper bound
        if u <= n:
            crossed += alive[u:].sum()  # B >= u: the u-th smallest is below the limit
            alive[u:] = 0.0
        last = n
    return crossed


def test_the_bound_holds_exactly_on_the_binomial_walk():
    # the pass side's exact error over the looks (no simulation noise): within 5 % with the
    # spending, and beyond it without
    schedule = gate.looks(200, 3200)
    exact = _crossing_probability(gate.spending(schedule), schedule)
    assert exact <= ALPHA, exact
    assert _crossing_probability(_naive(schedule), schedule) > ALPHA + 0.03
    rates, _ = _rates(1.0, reps=REPS)
    # the simulation agrees with the walk (every look counts once the walk has crossed, the
    # simulated run stops at a fail first: so it passes no more often), within 3 sd
    assert rates[gate.PASS] <= exact + 3 * math.sqrt(exact * (1 - exact) / REPS)


def _cli(out: Path, *more: str):
    return CliRunner().invoke(cli, ["run", str(ROOT / "profiles" / "og2-rate.yaml"), "-o", str(out), "--no-report",
                                    "-q", *more])


@pytest.fixture(scope="module")
def grown(tmp_path_factory):
    """og2-rate grown from 100 samples until decided, uninterrupted: the folder (one run for
    the tests below, which each check it against another way to the same samples)."""
    out = tmp_path_factory.mktemp("grown") / "seq"
    r = _cli(out, "--samples", "100", "--gate", "--until-decided")
    assert r.exit_code == 1, r.output
    return out


def test_the_run_grows_until_decided_and_is_the_single_run_of_its_size(grown, tmp_path):
    # og2-rate's P95 <= 93 m at 0.9 is about 8 % over (P95 100 m on its first 800 samples): undecided
    # at 100 .. 400 samples, failed at 800
    s = json.loads((grown / "summary.json").read_text())
    record = s["gate"]["until_decided"]
    assert record["looks"] == [100, 200, 400, 800, 1600] and record["stopped_at"] == 800 and record["decided"]
    (limit,) = s["gate"]["limits"]
    assert limit["samples"] == 800 and math.isclose(limit["confidence"], 1 - 0.1 * 0.25, rel_tol=1e-12)
    assert s["samples"] == 800
    assert _cli(tmp_path / "one", "--samples", "800").exit_code == 0
    assert (grown / "samples.parquet").read_bytes() == (tmp_path / "one" / "samples.parquet").read_bytes()
    # resumed on a folder whose run was stopped at its 400-sample look: the looks before it are
    # judged on its first samples, and the run grows on from there to the same verdict
    r = _cli(tmp_path / "one", "--samples", "100", "--gate", "--until-decided", "--resume")
    assert r.exit_code == 1 and "stopped at 800" in r.output, r.output  # the finished run is its own last look
    # a run grown plainly past the looks (the 800-sample run grown to 1,600, which test_grow
    # checks is the single run of that size): it is not cut back, the looks before its samples
    # are not taken (their shares unspent) and the first at or past them judges it at its own share
    shutil.copytree(tmp_path / "one", tmp_path / "more")
    assert _cli(tmp_path / "more", "--samples", "1600", "--resume").exit_code == 0
    assert json.loads((tmp_path / "more" / "summary.json").read_text())["samples"] == 1600
    r = _cli(tmp_path / "more", "--samples", "100", "--gate", "--until-decided", "--resume")
    assert r.exit_code == 1 and "stopped at 1600" in r.output, r.output
    (limit,) = json.loads((tmp_path / "more" / "summary.json").read_text())["gate"]["limits"]
    assert limit["samples"] == 1600 and math.isclose(limit["confidence"], 1 - 0.1 * 0.5, rel_tol=1e-12)
    assert _cli(tmp_path / "four", "--samples", "400").exit_code == 0
    r = _cli(tmp_path / "four", "--samples", "100", "--gate", "--until-decided", "--resume")
    assert r.exit_code == 1, r.output
    assert (tmp_path / "four" / "samples.parquet").read_bytes() == (tmp_path / "one" / "samples.parquet").read_bytes()


def test_the_options_are_refused_where_they_make_no_sense(tmp_path):
    r = _cli(tmp_path / "a", "--until-decided")
    assert r.exit_code == 2 and "with --gate" in r.output
    r = _cli(tmp_path / "b", "--gate", "--max-samples", "500")
    assert r.exit_code == 2 and "--until-decided" in r.output
    r = _cli(tmp_path / "c", "--samples", "300", "--gate", "--until-decided", "--max-samples", "200")
    assert r.exit_code == 2 and "below the run's 300 samples" in r.output
    limits = tmp_path / "aided.yaml"  # a metric og2-rate's unaided run does not give
    limits.write_text("limits:\n  - {metric: nav.aided_position_error_peak, percentile: 95, max: 1 m, confidence: 0.9}\n")
    r = _cli(tmp_path / "d", "--samples", "5", "--gate", "--until-decided", "--limits", str(limits))
    assert r.exit_code == 2 and "not in this run's results" in r.output, r.output
    r = _cli(tmp_path / "e", "--samples", "5", "--gate", "--until-decided", "--limits", str(tmp_path / "none.yaml"))
    assert r.exit_code == 2
    assert not any((tmp_path / x).exists() for x in "acde")  # refused before anything ran or was written
    help_text = CliRunner().invoke(cli, ["run", "--help"]).output
    assert f"default {gate.GROWTH} x" in help_text.replace("\n", " ")


@pytest.mark.slow
def test_a_signal_mid_growth_then_resume_gives_the_uninterrupted_verdict_and_files(grown, tmp_path):
    # hostile: Ctrl-C while the run grows to its second look (200 samples, 2 workers, chunks of
    # 13, each about 59 kB, so a worker may be killed half-way through sending one: the pool once
    # waited for the rest for ever); the same command with --resume finishes that look from the
    # chunks kept and goes on. The chunk across sample 150 (139 .. 152) is held
    # (helpers.held_run): the signal comes while the run waits on it half-way through that look
    # and the other worker sends the chunks after it, however loaded the machine
    import os
    import signal
    import time

    from helpers import held_run

    out = tmp_path / "cut"
    args = ["run", ROOT / "profiles" / "og2-rate.yaml", "-o", out, "--samples", "100", "--no-report", "-q", "--gate",
            "--until-decided", "--workers", "2"]
    proc = held_run(args, 150, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                    preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    meta = out / ".chunks" / "run.json"

    def ends():
        return sorted(int(f.stem.split("-")[2]) for f in (out / ".chunks").glob("chunk-*.npz"))

    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if meta.exists() and '"samples": 200' in meta.read_text() and ends() and ends()[-1] == 139:
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and not (out / "summary.json").exists()
    assert ends()[-1] == 139  # the chunks before the held one, and none after it
    r = _cli(out, "--samples", "100", "--gate", "--until-decided", "--resume")
    assert r.exit_code == 1 and "stopped at 800" in r.output, r.output
    assert (out / "samples.parquet").read_bytes() == (grown / "samples.parquet").read_bytes()
    a, b = (json.loads((d / "summary.json").read_text())["gate"] for d in (out, grown))
    assert a["until_decided"] == b["until_decided"] and a["limits"] == b["limits"]
