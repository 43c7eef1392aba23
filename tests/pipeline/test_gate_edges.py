"""The gate on what a careless or hostile week gives it: a tolerance given as a bare number,
a change beyond the tolerance that is not significant, a baseline that is identically zero,
one sample, a limit no run can decide, a step summary that cannot be written, control
characters in the names a JUnit file carries. The oracles: Wilks' N in closed form,
ln(1 - c) / ln(p); the binomial's own tail; XML's character rules."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from oscbudget import gating as gate
from oscbudget.cli import cli
from oscbudget.config import load_profile
from oscbudget.config.fields import MAX_SAMPLES
from oscbudget.montecarlo.run import run_budget, with_overrides
from oscbudget.results.write import write_results

ROOT = Path(__file__).resolve().parents[2]
OG1 = ROOT / "profiles" / "og1-step.yaml"


def invoke(*args, env=None):
    return CliRunner().invoke(cli, [str(a) for a in args], env=env, catch_exceptions=False)


@pytest.fixture(scope="module")
def og1(tmp_path_factory):
    out = tmp_path_factory.mktemp("og1") / "res"
    write_results(run_budget(with_overrides(load_profile(OG1), samples=200)), out)
    return out


def _limits(tmp_path, body):
    f = tmp_path / "limits.yaml"
    f.write_text(f"limits:\n  - {body}\n")
    return f


# ----------------------------------------------------------------------------- the tolerance


@pytest.mark.parametrize("text, fraction", [("5%", 0.05), ("0.05", 0.05), ("12.5 %", 0.125), ("0", 0.0)])
def test_a_tolerance_is_a_per_cent_or_a_fraction(og1, tmp_path, text, fraction):
    lim = _limits(tmp_path, "{metric: ins.position_error_peak, percentile: 95, max: 1 km}")
    r = invoke("gate", og1, "--limits", lim, "--baseline", og1, "--tolerance", text)
    assert r.exit_code == 0, r.output
    assert json.loads((og1 / "summary.json").read_text())["gate"]["tolerance"] == pytest.approx(fraction)


@pytest.mark.parametrize("text", ["5", "1", "50"])
def test_a_bare_tolerance_of_one_or_more_is_refused(og1, tmp_path, text):
    """`--tolerance 5` was 500 %: a regression of +890 % read 'within'."""
    r = invoke("gate", og1, "--baseline", og1, "--tolerance", text)
    assert r.exit_code == 2 and f"write {text}% for {text} per cent" in r.stderr, r.output


# ----------------------------------------------------------------------------- the regression's line


def test_a_change_beyond_the_tolerance_that_is_not_significant_is_not_called_within():
    rng = np.random.default_rng(5)
    old = rng.standard_normal(200)
    new = 1.06 * old
    r = gate.compare(new, old, metric="m", percentile=95, upward_is_worse=True, tolerance=0.05)
    assert r.change > 0.05 and not r.regressed  # 200 samples cannot show 6 %
    assert r.beyond and "beyond 5.0% but not significant" in r.message(0.05) and "within" not in r.message(0.05)
    small = gate.compare(1.01 * old, old, metric="m", percentile=95, upward_is_worse=True, tolerance=0.05)
    assert "within 5.0%" in small.message(0.05)
    better = gate.compare(0.5 * old, old, metric="m", percentile=95, upward_is_worse=True, tolerance=0.05)
    assert better.message(0.05).endswith("no worse")


def test_a_baseline_that_is_identically_zero_compares():
    """An IndexError before: every bootstrap ratio was inf or nan."""
    zero, some = np.zeros(300), np.abs(np.random.default_rng(2).standard_normal(300))
    grew = gate.compare(some, zero, metric="m", percentile=95, upward_is_worse=True, tolerance=0.05)
    assert math.isinf(grew.change) and grew.regressed and "unbounded (from 0)" in grew.message(0.05)
    same = gate.compare(zero, zero, metric="m", percentile=95, upward_is_worse=True, tolerance=0.05)
    assert same.change == 0.0 and not same.regressed and not same.worse
    fell = gate.compare(zero, some, metric="m", percentile=95, upward_is_worse=True, tolerance=0.05)
    assert fell.change == -1.0 and not fell.worse


def test_a_zero_baseline_through_the_cli(og1, tmp_path):
    """A results folder whose metric is identically zero as the baseline: a verdict, no traceback."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    base = tmp_path / "base"
    write_results(run_budget(with_overrides(load_profile(OG1), samples=50)), base)
    t = pq.read_table(base / "samples.parquet")
    i = t.schema.get_field_index("ins.position_error_peak")
    pq.write_table(t.set_column(i, "ins.position_error_peak", pa.array(np.zeros(t.num_rows))), base / "samples.parquet")
    lim = _limits(tmp_path, "{metric: ins.position_error_peak, percentile: 95, max: 1 km}")
    r = invoke("gate", og1, "--limits", lim, "--baseline", base)
    assert r.exit_code in (0, 1) and "change unbounded (from 0)" in r.output and "gate: " in r.output, r.output


# ----------------------------------------------------------------------------- samples to decide


def test_one_sample_far_inside_asks_for_wilks_n():
    """N = 1 said 'the estimate sits on the limit' at 0.47 against 100. Wilks: the least N
    whose maximum bounds P95 at 0.9 is ln(0.1) / ln(0.95) = 44.9, so 45 decide it surely."""
    v = gate.judge(np.array([0.47]), metric="m", unit="m", percentile=95, max=100.0, min=None, confidence=0.9)
    assert v.verdict == gate.INCONCLUSIVE and v.needed == math.ceil(math.log(0.1) / math.log(0.95)) == 45
    assert "45 samples would decide it" in v.message()
    low = gate.judge(np.array([0.47]), metric="m", unit="m", percentile=5, max=None, min=1e-3, confidence=0.9)
    assert low.needed == 45  # the mirror: the minimum bounds P5 from below


def test_a_limit_no_run_can_decide_says_so_and_names_the_most_a_run_takes():
    """'about 1000000000 samples would decide it', past the tool's own 1e8."""
    assert gate._samples_to_decide(0.95, 0.9, [(0.95 + 1e-6, True)]) is None
    assert gate._samples_to_decide(0.95, 0.9, [(0.99, True)]) < MAX_SAMPLES
    x = np.random.default_rng(3).standard_normal(1000)
    v = gate.judge(x, metric="m", unit="-", percentile=95, max=float(np.percentile(x, 95)) + 1e-9, min=None,
                   confidence=0.9)
    assert v.verdict == gate.INCONCLUSIVE and v.needed is None
    assert f"no run of up to {MAX_SAMPLES:,} samples" in v.message()


# ----------------------------------------------------------------------------- the step summary, JUnit


@pytest.mark.parametrize("where", ["missing/folder/summary.md", "."])
def test_a_step_summary_that_cannot_be_written_is_a_warning_and_the_verdict_stands(og1, tmp_path, where):
    """GITHUB_STEP_SUMMARY naming a missing folder or a folder: exit 4 after printing PASS."""
    lim = _limits(tmp_path, "{metric: ins.position_error_peak, percentile: 95, max: 1 km}")
    r = invoke("gate", og1, "--limits", lim, env={"GITHUB_STEP_SUMMARY": str(tmp_path / where)})
    assert r.exit_code == 0 and "warning: GITHUB_STEP_SUMMARY" in r.stderr and "gate: PASS" in r.output, r.output


def test_control_characters_never_reach_the_junit_file_or_the_terminal(tmp_path):
    """A name with ESC and NUL made the JUnit file malformed XML and reached the terminal raw:
    the profile refuses it, and a JUnit file of old results holds only XML's characters."""
    f = tmp_path / "p.yaml"
    f.write_text(OG1.read_text().replace("name: OG1 4 g step (the seed's case, dispersed)",
                                         'name: "OG1 \\e[31mred\\0"'))
    r = invoke("validate", f)
    assert r.exit_code == 2 and "name (line 3): holds a control character (U+001B)" in r.stderr, r.output
    v = gate.judge(np.ones(3), metric="m", unit="m", percentile=50, max=2.0, min=None, confidence=0.5,
                   source="limits \x1b[31m\x00.yaml")
    xml = gate.junit([v], [], 0.05, "OG1 \x1b[31mred\x00")
    root = ET.fromstring(xml)  # well-formed
    text = xml.decode()
    assert "\x1b" not in text and "\x00" not in text and "U+001B" in text and root.find("testsuite") is not None


# ----------------------------------------------------------------------------- what a second look found


def test_a_metric_that_is_not_dispersed_doubling_is_a_regression():
    """Every sample of an undispersed metric sits on the pooled percentile: counted strictly
    beyond it the exceedance test saw no change (p = 1) in a doubling, and the gate passed."""
    r = gate.compare(np.full(200, 72.6), np.full(200, 36.3), metric="m", percentile=95, upward_is_worse=True,
                     tolerance=0.05)
    assert r.regressed and r.pvalue < 1e-50 and r.message(0.05).endswith("REGRESSED beyond 5.0%")
    same = gate.compare(np.full(200, 36.3), np.full(200, 36.3), metric="m", percentile=95, upward_is_worse=True,
                        tolerance=0.05)
    assert not same.regressed and same.pvalue == 1.0


def test_a_two_sided_limit_regresses_toward_the_bound_that_binds():
    """A two-sided limit was compared upward only: a fall toward its min read 'no worse'."""
    base = 50.0 + np.random.default_rng(8).standard_normal(2000)
    spec = {"metric": "m", "percentile": 95, "min": 10.0, "max": 1000.0}
    assert not gate._upward_is_worse(spec, base)  # P95 ~ 52: 42 above min, 948 below max
    assert gate._upward_is_worse({**spec, "min": None}, base)
    assert gate._upward_is_worse({**spec, "max": 60.0}, base)  # 8 below max binds
    fell = gate.compare(0.5 * base, base, metric="m", percentile=95, upward_is_worse=gate._upward_is_worse(spec, base),
                        tolerance=0.05)
    assert fell.worse and fell.regressed


@pytest.mark.parametrize("text, words", [("1000%", None), ("inf", "from 0% to 1000%"), ("1e400", "from 0% to 1000%"),
                                          ("nan", "from 0% to 1000%"), ("-5%", "from 0% to 1000%"), ("-0", None)])
def test_a_tolerance_out_of_range_says_the_range(og1, tmp_path, text, words):
    lim = _limits(tmp_path, "{metric: ins.position_error_peak, percentile: 95, max: 1 km}")
    r = invoke("gate", og1, "--limits", lim, "--baseline", og1, "--tolerance", text)
    if words is None:
        assert r.exit_code in (0, 1, 3) and "-0.0%" not in r.output, r.output
    else:
        assert r.exit_code == 2 and words in r.stderr, r.output


def test_the_step_summary_shows_a_name_as_text():
    """A name's | and <script> went into the Markdown raw."""
    v = gate.judge(np.ones(3), metric="m", unit="m", percentile=50, max=2.0, min=None, confidence=0.5)
    md = gate.markdown([v], [], 0.05, "<script>x</script> | a | *b*")
    head = md.splitlines()[0]
    assert "<script>" not in head and "&lt;script&gt;" in head and "\\|" in head and "\\*b\\*" in head


def test_no_file_option_writes_over_an_input_or_a_result(og1, tmp_path):
    """--junit and GITHUB_STEP_SUMMARY replaced the limits file and summary.json."""
    lim = _limits(tmp_path, "{metric: ins.position_error_peak, percentile: 95, max: 1 km}")
    before = lim.read_text()
    r = invoke("gate", og1, "--limits", lim, "--junit", lim)
    assert r.exit_code == 2 and "which this command reads" in r.stderr and lim.read_text() == before
    summary = (og1 / "summary.json").read_text()
    r = invoke("gate", og1, "--limits", lim, "--junit", og1 / "summary.json")
    assert r.exit_code == 2 and "of the results in" in r.stderr and (og1 / "summary.json").read_text() == summary
    r = invoke("gate", og1, "--limits", lim, env={"GITHUB_STEP_SUMMARY": str(og1 / "samples.parquet")})
    assert r.exit_code == 0 and "is not appended" in r.stderr, r.output
    r = invoke("datasheet", OG1, "--samples", 4, "--json", OG1)
    assert r.exit_code == 2 and "which this command reads" in r.stderr
    r = invoke("run", OG1, "-o", tmp_path / "res", "--samples", 4, "--gate", "--junit", OG1)
    assert r.exit_code == 2 and not (tmp_path / "res").exists()


def test_a_pipe_nobody_reads_is_refused_not_waited_on(og1, tmp_path):
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    lim = _limits(tmp_path, "{metric: ins.position_error_peak, percentile: 95, max: 1 km}")
    r = invoke("gate", og1, "--limits", lim, "--junit", fifo)
    assert r.exit_code == 2 and "no process reads the pipe" in r.stderr
    r = invoke("gate", og1, "--limits", lim, env={"GITHUB_STEP_SUMMARY": str(fifo)})
    assert r.exit_code == 0 and "no process reads the pipe" in r.stderr


def test_the_datasheet_as_json_on_standard_output(tmp_path):
    r = invoke("datasheet", OG1, "--samples", 4, "--json", "-")
    assert r.exit_code == 0 and json.loads(r.stdout)["samples"] == 4 and not (Path.cwd() / "-").exists()
