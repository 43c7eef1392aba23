"""Exit codes as the contract says them: 2 and a message for what a user can mend, 4 and a
traceback file for what nobody foresaw, never a traceback or a gate's 1 in their place."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from oscbudget.cli import cli

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "profiles" / "og2-rate.yaml"  # it has a limit


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("res") / "r"
    r = invoke("run", PROFILE, "-o", out, "--samples", 100, "--no-report", "-q")
    assert r.exit_code == 0, r.output
    return out


def _copy(results, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(results, dst)
    return dst


def _no_traceback(r):
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert "Traceback" not in r.output


@pytest.mark.parametrize("cut", [10, 300, -2])
def test_gate_on_a_truncated_summary_is_exit_2(results, tmp_path, cut):
    d = _copy(results, tmp_path)
    text = (d / "summary.json").read_text()
    (d / "summary.json").write_text(text[:cut])
    r = invoke("gate", d)
    assert r.exit_code == 2 and "summary.json cannot be read" in r.stderr and "not whole" in r.stderr, r.output
    _no_traceback(r)


@pytest.mark.parametrize("keep", [0, 1000, "half"])
def test_gate_on_a_truncated_samples_file_is_exit_2(results, tmp_path, keep):
    d = _copy(results, tmp_path)
    data = (d / "samples.parquet").read_bytes()
    (d / "samples.parquet").write_bytes(data[: len(data) // 2 if keep == "half" else keep])
    r = invoke("gate", d)
    assert r.exit_code == 2 and "samples.parquet cannot be read" in r.stderr, r.output
    _no_traceback(r)


def test_gate_on_a_summary_with_nan_is_exit_2(results, tmp_path):
    d = _copy(results, tmp_path)
    s = json.loads((d / "summary.json").read_text())
    s["metrics"]["ins.position_error_peak"]["p95"] = float("nan")
    (d / "summary.json").write_text(json.dumps(s))  # json writes NaN; oscbudget never does
    r = invoke("gate", d)
    assert r.exit_code == 2 and "non-finite" in r.stderr, r.output


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_a_non_finite_sample_is_never_gated_as_a_pass(results, tmp_path, value):
    d = _copy(results, tmp_path)
    t = pq.read_table(d / "samples.parquet")
    col = t.column("ins.position_error_peak").to_numpy().copy()
    col[3] = value
    t = t.set_column(t.schema.get_field_index("ins.position_error_peak"), "ins.position_error_peak", pa.array(col))
    pq.write_table(t, d / "samples.parquet")
    r = invoke("gate", d, "--limits", _limits(tmp_path, "1e12 m"))  # a limit every finite sample passes
    assert r.exit_code == 2 and "1 non-finite value(s)" in r.stderr, r.output


def _limits(tmp_path, mx):
    f = tmp_path / "limits.yaml"
    f.write_text(f"limits:\n  - {{metric: ins.position_error_peak, percentile: 95, max: {mx}}}\n")
    return f


def test_a_gate_judges_results_it_may_not_write(results, tmp_path, monkeypatch):
    """The verdict stands (exit 0 here), a warning says it is not recorded."""
    import oscbudget.results.folder

    d = _copy(results, tmp_path)

    def refuse(path, data):
        raise PermissionError(13, "Read-only file system", str(path))

    monkeypatch.setattr(oscbudget.results.folder, "write_atomic", refuse)
    r = invoke("gate", d, "--limits", _limits(tmp_path, "1e12 m"))
    assert r.exit_code == 0 and "the verdicts are not recorded" in r.stderr and "gate: PASS" in r.output, r.output


def test_a_run_where_nothing_can_be_written_is_exit_2(tmp_path):
    r = invoke("run", PROFILE, "-o", "/proc/self/oscbudget-results", "--samples", 4, "--no-report")
    assert r.exit_code == 2 and "cannot write beside" in r.stderr, r.output
    _no_traceback(r)


def test_a_profile_nested_5000_levels_deep_is_exit_2(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text("name: deep\ngyro: " + "{a: " * 5000 + "1" + "}" * 5000 + "\nmotion: {duration: 1 s}\n")
    for cmd in ("validate", "run"):
        r = invoke(cmd, p)
        assert r.exit_code == 2 and "nested too deeply" in r.stderr, r.output
        _no_traceback(r)


def test_a_scheduler_that_is_not_an_address_is_exit_2(tmp_path):
    r = invoke("run", PROFILE, "-o", tmp_path / "o", "--samples", 4, "--scheduler", "notaurl", "--no-report")
    assert r.exit_code == 2 and "tcp://host:port" in r.stderr, r.output
    assert not (tmp_path / "o").exists()


def test_one_sample_runs_and_keeps_its_chunk_for_growing(tmp_path):
    p = tmp_path / "one.yaml"
    p.write_text("name: one sample\ngyro: {preset: OG3, x_c: {dist: normal, mean: 3 um, sd: 1 um}}\n"
                 "motion:\n  duration: 10 s\n  segments: [{until: 10 s, a_z: 1 g}]\nrun: {samples: 1}\n")
    out = tmp_path / "o"
    r = invoke("run", p, "-o", out, "-q")
    assert r.exit_code == 0, r.output
    assert [f.name for f in sorted((out / ".chunks").glob("chunk-*"))] == ["chunk-000000000000-000000000001.npz"]
    s = json.loads((out / "summary.json").read_text())
    assert s["samples"] == 1 and s["metrics"]["gyro.angle_error_peak"]["std"] == 0.0
    assert all(np.isfinite(v["sigma"]) for v in s["budget"]["totals"].values())


def test_an_unforeseen_failure_is_exit_4_with_its_traceback_in_a_file(tmp_path):
    code = ("import oscbudget.montecarlo.run as b\n"
            "def boom(*a, **k):\n    raise ZeroDivisionError('planted')\n"
            "b.run_budget = boom\n"
            "from oscbudget.cli import main\nmain()\n")
    r = subprocess.run([sys.executable, "-c", code, "run", str(PROFILE), "-o", str(tmp_path / "o"), "--samples", "4"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 4, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("error: an unforeseen failure (ZeroDivisionError: planted)") and "Traceback" not in r.stderr
    path = Path(line.split("its traceback is in ")[1].split(";")[0])
    assert "ZeroDivisionError: planted" in path.read_text()
    path.unlink()


def test_a_users_template_runs_in_the_sandbox(results, tmp_path):
    """--templates renders in jinja2's sandbox: the classic escape to os.popen is refused with
    exit 2, and runs nothing."""
    tpl = tmp_path / "tpl"
    tpl.mkdir()
    for name in ("report.html.j2", "report.typ.j2"):
        shutil.copy(ROOT / "reports" / "templates" / name, tpl / name)
    canary = tmp_path / "ran"
    (tpl / "report.html.j2").write_text("{{ lipsum.__globals__['os'].popen('touch " + str(canary) + "').read() }}")
    d = _copy(results, tmp_path)
    r = invoke("report", d, "--templates", tpl)
    assert r.exit_code == 2 and "sandbox" in r.stderr, r.output
    assert not canary.exists()


def test_report_says_it_cannot_write_when_it_cannot_write(results, tmp_path, monkeypatch):
    import oscbudget.report as report

    d = _copy(results, tmp_path)

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(report, "write_pair", refuse)
    r = invoke("report", d)
    assert r.exit_code == 2 and "cannot write the report there (Permission denied)" in r.stderr, r.output
    assert "cannot be read" not in r.stderr


def test_an_empty_limits_file_is_told_what_a_limits_file_holds(results, tmp_path):
    f = tmp_path / "empty.yaml"
    f.write_text("\n")
    r = invoke("gate", results, "--limits", f)
    assert r.exit_code == 2 and "the limits file is empty; expected `limits:`" in r.stderr, r.output
    assert "gyro" not in r.stderr


def test_validate_refuses_what_run_refuses(tmp_path):
    """Turn rates for the analytic tier: run refuses them, so validate does (exit 2)."""
    p = tmp_path / "p.yaml"
    shutil.copy(ROOT / "tests" / "data" / "turn_rates.csv", tmp_path / "turn_rates.csv")
    p.write_text("name: rates, analytic\ngyro: {preset: OG1, mode: rate}\nmotion:\n  duration: 40 s\n"
                 "  file: turn_rates.csv\nins: {platform_loop: open}\n")
    for cmd in ("validate", "run"):
        r = invoke(cmd, p, *(("-o", tmp_path / "o", "--no-report") if cmd == "run" else ()))
        assert r.exit_code == 2 and "ODE tier only" in r.stderr, (cmd, r.output)


@pytest.mark.parametrize("case", ["outage", "nonlinear"])
def test_warnings_an_engineer_wants_before_trusting_a_run(tmp_path, case):
    """A whole-mission outage (aided is then unaided) and an acceleration that takes the bar
    far outside the analytic tier's linear range are said by validate and by run."""
    p = tmp_path / "p.yaml"
    if case == "outage":
        p.write_text("name: blind\ngyro: {preset: OG3}\nmotion:\n  duration: 10 min\n  segments: [{until: 10 min, "
                     "a_z: 1 g}]\nins:\n  aiding:\n    position_fix: {every: 60 s, sigma: 10 m}\n"
                     "    outages: [{start: 0 s, end: 10 min}]\nrun: {samples: 4}\n")
        want = "no fix is taken"
    else:
        p.write_text("name: crushed\ngyro: {preset: OG3}\nmotion:\n  duration: 1 s\n  segments: [{until: 1 s, "
                     "a_z: 1e30 g}]\nrun: {samples: 2, output_step: 0.1 s}\n")
        want = "run with --model ode"
    r = invoke("validate", p)
    assert r.exit_code == 0 and want in r.stderr, r.output
    r = invoke("run", p, "-o", tmp_path / "o", "--no-report", "-q")
    assert want in r.stderr, r.output


def test_a_run_with_nothing_dispersed_says_so_and_flags_no_interaction(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("name: nothing dispersed\ngyro: {preset: OG3, spin_phase: 0 deg}\nmotion:\n  duration: 10 s\n  start: rest\n"
                 "  segments: [{until: 10 s, a_z: 1 g}]\nrun: {samples: 8}\n")
    out = tmp_path / "o"
    r = invoke("run", p, "-o", out, "-q")
    assert r.exit_code == 0, r.output
    b = json.loads((out / "summary.json").read_text())["budget"]
    assert b["note"].startswith("nothing is dispersed") and not any(t["flag"] for t in b["totals"].values())
    assert "nothing is dispersed" in (out / "report.html").read_text()


def _main_with(args, close_stdout=False):
    """oscbudget's real entry point (main, as the console script runs it) in a child process:
    its exit code and stderr; close_stdout: its reader goes away at once."""
    cmd = [sys.executable, "-c", "from oscbudget.cli import main; main()", *args]
    if not close_stdout:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
        return r.returncode, r.stderr
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as p:
        p.stdout.close()
        err = p.stderr.read().decode()
        p.wait(timeout=120)
    return p.returncode, err


def test_a_reader_that_goes_away_is_128_plus_sigpipe_not_a_gate_failure():
    # click ends a broken pipe with exit 1, which is a gate's "fail"; oscbudget gives 141 like a
    # Unix tool, and no traceback
    code, err = _main_with(["schema"], close_stdout=True)
    assert code == 128 + signal.SIGPIPE and "Traceback" not in err, err


def test_usage_errors_are_2_and_help_is_0_through_the_entry_point():
    assert _main_with(["bogus"])[0] == 2
    assert _main_with(["run"])[0] == 2
    assert _main_with(["--version"])[0] == 0


def test_an_output_that_cannot_be_written_is_exit_2_with_a_message():
    # stdout on a full disk (/dev/full): a place oscbudget cannot write, not an unforeseen failure
    cmd = [sys.executable, "-c", "from oscbudget.cli import main; main()", "schema"]
    with open("/dev/full", "w") as full:
        r = subprocess.run(cmd, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120, check=False)
    assert r.returncode == 2 and "cannot write the output: No space left on device" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("limit, code, verdict", [("max: 1 km", 0, "pass"), ("max: 1 mm", 1, "fail")])
def test_run_gate_with_a_limits_file_judges_the_run_it_writes(tmp_path, limit, code, verdict):
    """`run --gate --limits FILE` without --until-decided: the run is written, then gated
    against the file's limits (the file once reached the run itself, which refused it)."""
    f = tmp_path / "limits.yaml"
    f.write_text(f"limits:\n  - {{metric: ins.position_error_peak, percentile: 95, {limit}}}\n")
    out = tmp_path / "r"
    r = invoke("run", ROOT / "profiles" / "og1-step.yaml", "-o", out, "--samples", 60, "--gate", "--limits", f,
               "--no-report", "-q")
    assert r.exit_code == code, r.output
    _no_traceback(r)
    gate = json.loads((out / "summary.json").read_text())["gate"]
    assert gate["verdict"] == verdict and [v["metric"] for v in gate["limits"]] == ["ins.position_error_peak"]
