"""summary.json's navigation_statistics and cep_history on real runs, against their definitions
computed here from the run's own files and states: CEP50 the median of sqrt(N^2 + E^2) of the
signed final errors in samples.parquet, CEP95 its P95, DRMS the root of mean(N^2 + E^2);
CEP(t) the median over every sample of the radial error at each CEP epoch (from the states of
the same samples flown again with their histories kept); the same numbers whatever the
chunking, and for a run grown by resuming. Then gates on each statistic of such a run: pass,
fail and inconclusive where they should be, from the folder (the CLI, JUnit, the step
summary) and from the run in memory (the API), and --until-decided with statistic limits."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner
from junitparser import Error, Failure, JUnitXml

import oscbudget
from oscbudget import gating
from oscbudget.api import Run
from oscbudget.cli import cli
from oscbudget.config.metrics import RADIAL, radial_epochs
from oscbudget.errors import ResultsError
from oscbudget.montecarlo.chunks import MemoryStore
from oscbudget.montecarlo.run import nav_plan, run_budget, simulate, with_overrides
from oscbudget.montecarlo.tiers import output_times, resolve_step
from oscbudget.results.write import navigation_summary, summary_dict, write_results
from oscbudget.sampling import draw

ROOT = Path(__file__).resolve().parents[2]
AIDED = ROOT / "profiles" / "transport-aided.yaml"   # two_axis, fixes every 60 s, a 20-minute outage
SINGLE = ROOT / "profiles" / "og1-step.yaml"         # single_axis, the engines' loop
N = 80
KNOT = 1852.0 / 3600.0
STATS = ("cep50", "cep95", "drms", "twice_drms", "cep_rate")


def _profile(path: Path, n: int):
    return with_overrides(oscbudget.load_profile(path), samples=n)


@pytest.fixture(scope="module")
def aided(tmp_path_factory):
    """A transport-aided run of N samples, in memory and written to a folder (no budget
    table: it is not what is tested here)."""
    result = run_budget(_profile(AIDED, N))
    out = tmp_path_factory.mktemp("aided") / "out"
    summary = write_results(result, out, summary=summary_dict(result))
    return result, out, summary


def test_the_statistics_are_their_definitions_on_samples_parquet(aided):
    _, out, summary = aided
    frame = pd.read_parquet(out / "samples.parquet")
    stats = summary["navigation_statistics"]
    assert sorted(stats) == sorted(RADIAL)
    for metric, (north, east) in RADIAL.items():
        n_, e_ = frame[north].to_numpy(), frame[east].to_numpy()
        r = np.sqrt(n_ ** 2 + e_ ** 2)
        s = stats[metric]
        assert s["radial"] == "sqrt(north^2 + east^2)"
        assert s["cep50"]["value"] == pytest.approx(np.median(r), rel=1e-12)
        assert s["cep50"]["value"] == np.median(frame[metric])  # the metric's own median, to the bit
        assert s["cep50"]["value"] == summary["metrics"][metric]["p50"]
        assert s["cep95"]["value"] == pytest.approx(np.percentile(r, 95), rel=1e-12)
        assert s["drms"]["value"] == pytest.approx(math.sqrt(np.mean(n_ ** 2 + e_ ** 2)), rel=1e-12)
        assert s["twice_drms"]["value"] == pytest.approx(2 * math.sqrt(np.mean(n_ ** 2 + e_ ** 2)), rel=1e-12)
        for k in STATS:
            lo, hi = s[k]["ci"]
            assert s[k]["unit"] == ("m/s" if k == "cep_rate" else "m")
            assert (lo is None or lo <= s[k]["value"]) and (hi is None or s[k]["value"] <= hi), (metric, k)
        # each signed column is the error whose magnitude the existing metric holds
        assert np.array_equal(np.abs(n_), frame[f"{metric}_north"]) if f"{metric}_north" in frame else True
        curve = summary["cep_history"][metric]
        assert curve["unit"] == "m" and curve["cep50"][-1] == s["cep50"]["value"]  # CEP(t) ends on CEP50
        assert all(lo <= c <= hi for lo, c, hi in zip(curve["lo"], curve["cep50"], curve["hi"], strict=True))


def test_cep_of_t_is_over_every_sample_at_the_cep_epochs(aided):
    result, _, summary = aided
    p = result.profile
    t = output_times(p.motion.duration, p.run.output_step)
    at = radial_epochs(t.size)
    plan = nav_plan(resolve_step(p))
    block = simulate(p, draw(p, 0, N), histories=True, plan=plan)
    x, xh = block.nav.histories["x"], block.nav.histories["xhat"]
    pos = list(plan.model.pos)
    truth = np.sqrt(np.sum(x[:, at][:, :, pos] ** 2, axis=2))
    aided_err = np.sqrt(np.sum((x[:, at][:, :, pos] - xh[:, at][:, :, pos]) ** 2, axis=2))
    for metric, r in (("ins.position_error_final", truth), ("nav.aided_position_error_final", aided_err)):
        curve = summary["cep_history"][metric]
        assert curve["t"] == pytest.approx(t[at], rel=1e-15)
        assert curve["cep50"] == pytest.approx(np.median(r, axis=0), rel=1e-12)
    # the unaided platform's rate: over the whole mission; the aided solution's: over the outage
    fits = {k: summary["cep_history"][k]["fit"] for k in RADIAL}
    assert (fits["ins.position_error_final"]["from"], fits["ins.position_error_final"]["to"]) == (0.0, 7200.0)
    assert 3540.0 <= fits["nav.aided_position_error_final"]["from"] < 3660.0
    assert 4740.0 < fits["nav.aided_position_error_final"]["to"] <= 4858.0
    ins = summary["cep_history"]["ins.position_error_final"]
    slope = np.polyfit(ins["t"], ins["cep50"], 1)[0]
    assert summary["navigation_statistics"]["ins.position_error_final"]["cep_rate"]["value"] == \
        pytest.approx(slope, rel=1e-9)


def test_the_statistics_do_not_depend_on_the_chunks_and_a_grown_run_gives_them_too(aided):
    result, _, summary = aided
    want = {"navigation_statistics": summary["navigation_statistics"], "cep_history": summary["cep_history"]}
    assert navigation_summary(run_budget(result.profile, chunk=17)) == want
    store = MemoryStore()
    run_budget(_profile(AIDED, 30), store=store, chunk=13)
    assert navigation_summary(run_budget(_profile(AIDED, N), store=store, resume=True, chunk=13)) == want


def test_a_single_axis_run_takes_its_radial_error_as_x_and_its_cep_of_t_from_the_engines():
    n = 120
    p = resolve_step(_profile(SINGLE, n))
    result = run_budget(p)
    got = navigation_summary(result)
    stats, curves = got["navigation_statistics"], got["cep_history"]
    assert sorted(stats) == ["conventional.position_error_final", "ins.position_error_final"]
    x = np.asarray(result.metrics["ins.position_error_final"])
    assert stats["ins.position_error_final"]["radial"] == "|x| (single_axis)"
    assert stats["ins.position_error_final"]["cep50"]["value"] == np.median(x)
    assert stats["ins.position_error_final"]["drms"]["value"] == pytest.approx(math.sqrt(np.mean(x ** 2)), rel=1e-12)
    h = simulate(p, draw(p, 0, n), histories=True).histories
    at = radial_epochs(h.position.shape[1])
    assert curves["ins.position_error_final"]["cep50"] == pytest.approx(np.median(np.abs(h.position[:, at]), axis=0),
                                                                         rel=1e-12)
    assert stats["ins.position_error_final"]["cep_rate"]["value"] > 0


# ---- gates on the statistics of the aided run


def _around(summary: dict, metric: str) -> list[dict]:
    """Limits on each statistic of a metric: one far above its interval (passes), one far
    below (fails), one on its estimate (inconclusive); cep_rate in nmi/h, the rest in nmi."""
    s = summary["navigation_statistics"][metric]
    out = []
    for k in STATS:
        v, (lo, hi) = s[k]["value"], s[k]["ci"]
        hi = hi if hi is not None else summary["metrics"][metric]["max"]
        unit, scale = ("nmi/h", KNOT) if k == "cep_rate" else ("nmi", 1852.0)
        for bound in (2.0 * hi, 0.5 * lo, v):
            out.append({"metric": metric, "statistic": k, "max": f"{bound / scale!r} {unit}"})
    return out


def test_a_gate_on_each_statistic_passes_fails_and_is_inconclusive_where_it_should(aided, tmp_path, monkeypatch):
    result, out, summary = aided
    metric = "ins.position_error_final"
    limits = _around(summary, metric)
    (tmp_path / "limits.yaml").write_text(yaml.safe_dump({"limits": limits}, sort_keys=False))
    step = tmp_path / "step.md"
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(step))
    r = CliRunner().invoke(cli, ["gate", str(out), "--limits", str(tmp_path / "limits.yaml"),
                                 "--junit", str(tmp_path / "gate.xml")])
    assert r.exit_code == 1, r.output  # a limit failed
    lines = r.output.splitlines()
    rows = lines[2:17]  # the table (then each failed and inconclusive limit's message)
    assert all(row.startswith(metric) for row in rows) and not lines[17].endswith(("PASS", "FAIL", "INCONCLUSIVE"))
    want = ["PASS", "FAIL", "INCONCLUSIVE"] * 5
    assert [row.split()[-1] if "samples)" not in row else row.split()[-3] for row in rows] == want
    for label, row in zip(("CEP50", "CEP95", "DRMS", "2DRMS", "CEP rate"), rows[::3], strict=True):
        assert f"{metric} {label} <= " in row
    xml = JUnitXml.fromfile(str(tmp_path / "gate.xml"))
    cases = [c for suite in xml for c in suite]
    kinds = [type(c.result[0]).__name__ if c.result else "pass" for c in cases]
    assert kinds == ["pass", Failure.__name__, Error.__name__] * 5
    assert "CEP rate <=" in cases[12].name and "m/s" in cases[13].result[0].message
    assert "line 41" in cases[13].result[0].message  # the limit's own line in the limits file
    text = step.read_text()
    assert text.count("✅ pass") == 5 and text.count("❌ fail") == 5 and text.count("⚠️ inconclusive") == 5
    recorded = json.loads((out / "summary.json").read_text())["gate"]["limits"]
    assert [v["statistic"] for v in recorded] == [k for k in STATS for _ in range(3)]
    assert [v["percentile"] for v in recorded[:6]] == [50.0] * 3 + [95.0] * 3

    # the run in memory (oscbudget.gate on a Run) judges every limit with the same numbers as its folder
    in_memory = oscbudget.gate(Run(result), limits=limits)
    from_folder = oscbudget.gate(out, limits=limits)
    for a, b in zip(in_memory.limits, from_folder.limits, strict=True):
        assert (a.verdict, a.statistic, a.unit) == (b.verdict, b.statistic, b.unit)
        assert a.estimate == pytest.approx(b.estimate, rel=1e-12)
        assert (a.lower, a.upper) == pytest.approx((b.lower, b.upper), rel=1e-12)


def test_an_inconclusive_statistic_says_how_many_samples_would_decide_it(aided):
    result, _, summary = aided
    s = summary["navigation_statistics"]["ins.position_error_final"]
    near = [{"metric": "ins.position_error_final", "statistic": k, "max": 1.02 * s[k]["value"]}
            for k in ("drms", "cep_rate")]
    v = oscbudget.gate(Run(result), limits=near)
    for lim in v.limits:
        assert lim.verdict == gating.INCONCLUSIVE and lim.needed > N
    assert v.limits[0].spec.startswith("DRMS <= ")


def test_until_decided_takes_statistic_limits(aided):
    _, _, summary = aided
    s = summary["navigation_statistics"]["ins.position_error_final"]
    limits = [{"metric": "ins.position_error_final", "statistic": "cep50", "max": "100 nmi"},
              {"metric": "ins.position_error_final", "statistic": "drms", "max": f"{0.3 * s['drms']['value']} m"},
              {"metric": "ins.position_error_final", "statistic": "cep_rate", "max": "50 nmi/h"}]
    run = oscbudget.run(AIDED, samples=N, until_decided=True, limits=limits)
    v = oscbudget.gate(run)
    assert [lim.verdict for lim in v.limits] == [gating.PASS, gating.FAIL, gating.PASS]
    assert run.sequential["stopped_at"] == N  # decided at the first look
    # a plain mapping of metrics carries no CEP history: a cep_rate limit is refused, with its line
    spec = {"metric": "ins.position_error_final", "statistic": "cep_rate", "percentile": None, "max": 1.0, "min": None,
            "confidence": 0.9, "line": 4, "source": "limits.yaml", "unit": "m"}
    with pytest.raises(ResultsError, match=r"limits.yaml line 4: a cep_rate limit needs the run's CEP history"):
        gating.until_decided(lambda n: {"ins.position_error_final": np.ones(n)}, [spec], [10])


def test_a_baseline_gate_warns_once_for_each_statistic_limit_it_does_not_compare(aided):
    # hostile 35 item 11: drms, twice_drms and cep_rate on one metric are three warnings, not one
    _, out, _ = aided
    metric = "ins.position_error_final"
    limits = [{"metric": metric, "statistic": k, "max": "1000 nmi" if k != "cep_rate" else "1000 nmi/h"}
              for k in ("drms", "twice_drms", "cep_rate", "cep50")]
    v = oscbudget.gate(out, limits=limits, baseline=out)
    not_compared = [w for w in v.warnings if "is not compared with the baseline" in w]
    assert len(not_compared) == 3
    for label in ("DRMS", "2DRMS", "CEP rate"):
        assert sum(f"{metric} {label} is not compared" in w for w in not_compared) == 1
    assert len(v.regressions) == 1  # cep50, as P50


def test_validation_refuses_an_aided_cep_rate_limit_where_the_aiding_has_no_outage():
    # hostile 35 item 7: with no outage the aided solution has no CEP rate, which the profile settles
    from oscbudget.config.profile import read_profile

    text = AIDED.read_text()
    no_outage = text.replace("    outages:\n      - {start: 60 min, end: 80 min}\n", "")
    assert no_outage != text
    rate_limit = "  - {metric: nav.aided_position_error_final, statistic: cep_rate, max: 1 nmi/h}\n"
    profile, problems = read_profile(AIDED, no_outage + rate_limit)
    assert profile is None and len(problems) == 1
    line = (no_outage + rate_limit).count("\n")
    assert (problems[0].path, problems[0].line) == ("limits[2].statistic", line)
    assert "no outage" in problems[0].message
    assert read_profile(AIDED, text + rate_limit)[1] == []  # with the outage it is valid
    # an unaided metric's rate, or the aided one's cep50, is fine without an outage
    other = "  - {metric: ins.position_error_final, statistic: cep_rate, max: 1 nmi/h}\n"
    assert read_profile(AIDED, no_outage + other)[1] == []
