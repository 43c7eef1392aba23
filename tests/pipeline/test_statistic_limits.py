"""Limits on navigation statistics: read from a profile or a limits file in nmi and nmi/h,
bad ones refused with their key and line (an unknown statistic, one beside a percentile, one
on a metric that has none, a bound of the wrong dimension), the JSON Schema agreeing; and
judged on samples of a known distribution: pass, fail and inconclusive where they should be."""

from __future__ import annotations

import math

import jsonschema
import numpy as np
import pytest
import yaml

from oscbudget import gating
from oscbudget.analyses import navigation as nav
from oscbudget.config import jsonschema as profile_schema
from oscbudget.config.profile import read_limits

SIGMA = 1000.0  # [m] per axis
TRUE = {"cep50": SIGMA * math.sqrt(2 * math.log(2)), "cep95": SIGMA * math.sqrt(-2 * math.log(0.05)),
        "drms": math.sqrt(2) * SIGMA, "twice_drms": 2 * math.sqrt(2) * SIGMA}


def limits(text: str):
    return read_limits("limits.yaml", "limits:\n" + text)


def test_a_statistic_limit_reads_nmi_and_nmi_per_hour():
    got, problems = limits("  - {metric: ins.position_error_final, statistic: cep50, max: 1 nmi}\n"
                           "  - {metric: nav.aided_position_error_final, statistic: cep_rate, max: 0.8 nmi/h,\n"
                           "     confidence: 0.95}\n"
                           "  - {metric: conventional.position_error_final, statistic: twice_drms, min: 10 m, max: 2 nmi}\n")
    assert problems == []
    a, b, c = got
    assert (a.statistic, a.percentile, a.max, a.min, a.line) == ("cep50", 50.0, 1852.0, None, 2)
    assert (b.statistic, b.percentile, b.confidence) == ("cep_rate", None, 0.95)
    assert b.max == pytest.approx(0.8 * 1852.0 / 3600.0, rel=1e-15)
    assert (c.statistic, c.percentile, c.min, c.max) == ("twice_drms", None, 10.0, 3704.0)
    assert limits("  - {metric: ins.position_error_final, percentile: 95, max: 1 nmi}\n")[0][0].statistic is None


BAD = [
    ("  - {metric: ins.position_error_final, statistic: cep99, max: 1 nmi}\n",
     "limits[0].statistic", 2, "expected one of cep50, cep95, drms, twice_drms, cep_rate, got 'cep99'; did you mean"),
    ("  - {metric: ins.position_error_final, statistic: cep50, percentile: 50, max: 1 nmi}\n",
     "limits[0]", 2, "give percentile or statistic, not both"),
    ("  - {metric: ins.tilt_peak, statistic: drms, max: 1 mrad}\n",
     "limits[0].statistic", 2, "drms is a statistic of a horizontal radial error; ins.tilt_peak has none"),
    ("  - {metric: ins.position_error_peak, statistic: cep50, max: 1 nmi}\n",
     "limits[0].statistic", 2, "ins.position_error_peak has none"),
    ("  - {metric: gyro.angle_error_peak, percentile: 95, max: 1 nmi}\n",
     "limits[0].max", 2, "expected angle [rad], e.g. '20 urad' or '1 arcsec', got '1 nmi' which is [length]"),
    ("  - {metric: ins.position_error_final, statistic: cep_rate, max: 1 nmi}\n",
     "limits[0].max", 2, "expected length rate [m/s]"),
    ("  - {metric: ins.position_error_final, statistic: cep50, max: 0.8 nmi/h}\n",
     "limits[0].max", 2, "expected length [m]"),
    ("  - {metric: ins.position_error_final, max: 1 nmi}\n",
     "limits[0].percentile", 2, "required key is missing (or give statistic"),
]


@pytest.mark.parametrize(("text", "path", "line", "message"), BAD, ids=[b[3][:40] for b in BAD])
def test_a_bad_statistic_limit_is_refused_with_its_key_and_line(text, path, line, message):
    got, problems = limits(text)
    assert got == ()
    assert [(p.path, p.line) for p in problems] == [(path, line)]
    assert message in problems[0].message


def test_the_json_schema_takes_the_good_statistic_limits_and_refuses_the_bad_ones():
    schema = profile_schema.profile_schema()["properties"]["limits"]
    ok = yaml.safe_load("[{metric: ins.position_error_final, statistic: cep50, max: 1 nmi},"
                        " {metric: ins.position_error_final, statistic: cep_rate, max: 0.8 nmi/h}]")
    jsonschema.validate(ok, schema)
    for text, *_ in BAD[:4]:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(yaml.safe_load(text.replace("  - ", "- ", 1)), schema)


def _normal(n: int, seed: int) -> np.ndarray:
    x = np.random.default_rng(seed).standard_normal((n, 2)) * SIGMA
    return nav.radial_error(x[:, 0], x[:, 1])


@pytest.mark.parametrize("statistic", list(TRUE))
def test_a_statistic_passes_fails_and_is_inconclusive_around_its_true_value(statistic):
    r = _normal(3000, 3)
    truth = TRUE[statistic]

    def judged(**bounds):
        return gating.judge_statistic(r, metric="ins.position_error_final", statistic=statistic, confidence=0.9,
                                      **{"max": None, "min": None, **bounds})
    assert judged(max=1.15 * truth).verdict == gating.PASS
    assert judged(max=0.85 * truth).verdict == gating.FAIL
    assert judged(min=0.85 * truth).verdict == gating.PASS
    assert judged(min=1.15 * truth).verdict == gating.FAIL
    assert judged(min=0.85 * truth, max=1.15 * truth).verdict == gating.PASS
    near = judged(max=1.005 * truth)  # 0.5 % off: 3000 samples cannot tell
    assert near.verdict == gating.INCONCLUSIVE and near.needed > 3000
    assert near.statistic == statistic and near.unit == "m"
    assert near.lower < near.estimate < near.upper


def test_the_samples_an_undecided_drms_limit_asks_for_decide_it_about_nine_times_in_ten():
    # a run whose DRMS estimate sits on the truth (this seed: 0.02 % off), a limit 0.4 % above it
    limit = 1.004 * TRUE["drms"]
    v = gating.judge_statistic(_normal(20_000, 5), metric="m", statistic="drms", max=limit, min=None, confidence=0.9)
    assert v.verdict == gating.INCONCLUSIVE and v.needed > 20_000
    passed = sum(gating.judge_statistic(_normal(v.needed, 100 + s), metric="m", statistic="drms", max=limit, min=None,
                                        confidence=0.9).verdict == gating.PASS for s in range(100))
    assert 80 <= passed <= 99  # 90 % by the normal approximation; 3 binomial sigma is 9


def test_a_percentile_statistic_is_judged_as_that_percentile():
    r = _normal(500, 4)
    for statistic, q in (("cep50", 50.0), ("cep95", 95.0)):
        a = gating.judge_statistic(r, metric="ins.position_error_final", statistic=statistic, max=2.0 * SIGMA,
                                   min=None, confidence=0.9)
        b = gating.judge(r, metric="ins.position_error_final", unit="m", percentile=q, max=2.0 * SIGMA, min=None,
                         confidence=0.9)
        assert (a.estimate, a.lower, a.upper, a.verdict, a.needed, a.percentile) == \
            (b.estimate, b.lower, b.upper, b.verdict, b.needed, q)
        assert a.spec == f"{statistic.upper()} <= 2000" and b.spec == f"P{q:g} <= 2000"


def test_a_cep_rate_limit_is_judged_from_the_rate_and_its_standard_error():
    rate = nav.Rate(slope=0.30, intercept=0.0, se=0.01, window=(0.0, 7200.0), epochs=64, n=1000)
    z = 1.2815515655446004  # one-sided 0.9

    def judged(**bounds):
        return gating.judge_statistic(None, metric="ins.position_error_final", statistic="cep_rate", confidence=0.9,
                                      rate=rate, **{"max": None, "min": None, **bounds})
    v = judged(max=0.35)
    assert v.verdict == gating.PASS and v.unit == "m/s" and v.samples == 1000
    assert (v.lower, v.upper) == pytest.approx((0.30 - z * 0.01, 0.30 + z * 0.01), rel=1e-12)
    assert judged(max=0.28).verdict == gating.FAIL
    near = judged(max=0.305)
    assert near.verdict == gating.INCONCLUSIVE
    # se at N is 0.01 sqrt(1000 / N): the bound clears 0.305 nine times in ten at N = 1000 ((z_0.9 + z_0.9) 0.01 / 0.005)^2
    assert near.needed == math.ceil(1000 * (2 * z * 0.01 / 0.005) ** 2)
    assert judged(max=0.30).needed is None  # on the estimate: no run decides it


@pytest.mark.parametrize("statistic", ["drms", "twice_drms"])
def test_below_the_minimum_samples_a_drms_limit_is_inconclusive_and_asks_for_the_minimum_at_least(statistic):
    # hostile 35 items 5 and 9: no interval below nav.MIN_SAMPLES, and never "about 2 samples" at N = 1
    for n in (1, 2, 10, nav.MIN_SAMPLES - 1):
        r = np.hypot(*np.random.default_rng(n).normal(0, SIGMA, (2, n)))
        far = 100.0 * TRUE[statistic]  # a limit the estimate is far inside: still not a pass
        v = gating.judge_statistic(r, metric="ins.position_error_final", statistic=statistic, max=far, min=None,
                                   confidence=0.95)
        assert v.verdict == gating.INCONCLUSIVE and (v.lower, v.upper) == (None, None)
        assert v.needed is not None and v.needed >= nav.MIN_SAMPLES
        assert f"at least {v.needed} samples are needed" in v.message() and "about" not in v.message()
    r = np.hypot(*np.random.default_rng(0).normal(0, SIGMA, (2, nav.MIN_SAMPLES)))
    assert gating.judge_statistic(r, metric="ins.position_error_final", statistic=statistic,
                                  max=100.0 * TRUE[statistic], min=None, confidence=0.95).verdict == gating.PASS


def test_a_cep_rate_without_an_interval_is_inconclusive_and_asks_for_the_minimum():
    rate = nav.Rate(slope=0.30, intercept=0.0, se=None, window=(0.0, 7200.0), epochs=64, n=2)
    v = gating.judge_statistic(None, metric="ins.position_error_final", statistic="cep_rate", max=100.0, min=None,
                               confidence=0.95, rate=rate)
    assert v.verdict == gating.INCONCLUSIVE and v.needed == nav.MIN_SAMPLES


def test_a_cep_rate_limit_with_no_rate_is_inconclusive_with_its_reason_and_the_others_are_judged():
    # hostile 35 item 8: an aided run with no outage has no CEP rate; the gate goes on
    r = np.hypot(*np.random.default_rng(3).normal(0, SIGMA, (2, 100)))
    specs = [{"metric": "nav.aided_position_error_final", "statistic": "cep_rate", "percentile": None, "max": 1.0,
              "min": None, "confidence": 0.9, "line": 3, "source": "limits.yaml"},
             {"metric": "nav.aided_position_error_final", "statistic": "cep50", "percentile": 50.0, "max": 1e6,
              "min": None, "confidence": 0.9, "line": 4, "source": "limits.yaml"}]
    got = gating._judged(specs, lambda m: r, {"nav.aided_position_error_final": "m"}, 1.0, rates=lambda m: None)
    assert [v.verdict for v in got] == [gating.INCONCLUSIVE, gating.PASS]
    assert got[0].needed is None and "outage" in got[0].note and "outage" in got[0].message()
    assert got[0].samples == 100
    assert gating.as_json(got, [], 0.05)["limits"][0]["estimate"] is None  # NaN is written as null
    assert "⚠️ inconclusive |" in gating.markdown(got, [], 0.05, "p")  # no "(~None samples)"
    assert b"outage" in gating.junit(got, [], 0.05, "p")


def test_limit_parsing_quirks_are_refused_or_read_plainly():
    # hostile 35 item 15
    got, problems = limits("  - {metric: ins.position_error_final, statistic: cep50, max: -1 nmi}\n")
    assert got == () and [(p.path, p.line) for p in problems] == [("limits[0].max", 2)]
    assert "never negative" in problems[0].message
    got, problems = limits("  - {metric: ins.position_error_final, statistic: cep50, max: 1 NM}\n")
    assert got == () and [(p.path, p.line) for p in problems] == [("limits[0].max", 2)]
    assert "unknown unit 'NM'" in problems[0].message and "write nmi" in problems[0].message
    # the statistics are read case-insensitively: CEP50 is cep50
    got, problems = limits("  - {metric: ins.position_error_final, statistic: CEP50, max: 1 nmi}\n"
                           "  - {metric: ins.position_error_final, statistic: DRMS, max: 1 nmi}\n")
    assert problems == [] and [g.statistic for g in got] == ["cep50", "drms"] and got[0].percentile == 50.0
    # statistic: null beside a percentile is read as absent
    got, problems = limits("  - {metric: ins.position_error_final, statistic: null, percentile: 95, max: 1 nmi}\n")
    assert problems == [] and (got[0].statistic, got[0].percentile) == (None, 95.0)
    got, problems = limits("  - {metric: ins.position_error_final, statistic: null, max: 1 nmi}\n")
    assert got == () and "required key is missing" in problems[0].message
    # a cep_rate may be bounded below zero (a CEP that must shrink), a percentile limit as before
    got, problems = limits("  - {metric: ins.position_error_final, statistic: cep_rate, max: -0.1 nmi/h}\n")
    assert problems == [] and got[0].max < 0
