"""The ODE benchmark runs (it had broken silently once, when RunSpec gained a field) and prints
what the README's Speed section is drawn from, with each tolerance's error within it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_the_ode_benchmark_prints_every_setting_and_each_meets_its_tolerance():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "ode.py"), "--samples", "8", "--baseline", "1"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    lines = [line for line in out.splitlines() if line.startswith("oscbudget kernel")]
    line = re.compile(r"oscbudget kernel, (\d) thread\(s\), (fixed step|ode_tolerance (\S+)) \(step ([\d.]+) rad\), "
                      r"8 samples: +\d+ sample-s/s +\d+x +error (\S+) +kernel alone \d+ sample-s/s \(\d+x\), [\d.]+ GFLOP/s"
                      r"( +\d+% of the 256-bit peak)?")
    seen = []
    for text in lines:
        m = line.match(text)
        assert m, text
        seen.append((m.group(1), m.group(2)))
        if m.group(3):  # the reading's error, against DOP853 at rtol 1e-13, within the tolerance asked for
            assert float(m.group(5)) <= float(m.group(3)), text
    assert seen == [(t, s) for s in ("fixed step", "ode_tolerance 1e-06", "ode_tolerance 1e-08", "ode_tolerance 1e-10")
                    for t in ("1", "2")]
    # the servoed platform's kernel beside the open loop's
    servoed = re.findall(r"^servoed platform \(the default\), ([12]) thread\(s\), fixed step, 8 samples: kernel alone "
                         r"\d+ sample-s/s \(\d+x\), [\d.]+ of the open loop's$", out, re.M)
    assert servoed == ["1", "2"], out
    # the bound beside the flops: the bytes a step moves, and what one core moves in such passes
    assert re.search(r"^memory: about \d+ bytes read and written per sample and step .* moves \d+ GB/s .* "
                     r"takes \d+ ns a sample and step, the fixed step on 1 thread takes \d+ ns", out, re.M), out


@pytest.mark.slow
def test_the_analytic_benchmark_prints_every_case_and_the_random_vibration_ratio():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "analytic.py"), "--samples", "40", "--repeat", "1"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    row = re.compile(r"^(.+?) +([12]) +(\d+) +[\d.]+ +([\d.e+]+) +\d+ +\d+ MB$")
    seen = {(m.group(1), m.group(2)): int(m.group(3)) for m in map(row.match, out.splitlines()) if m}
    cases = ("segments, dispersed", "segments, dispersed, open loop", "segments + 70 Hz vibration", "random vibration")
    assert set(seen) == {(c, t) for c in cases for t in ("1", "2")}, out
    assert seen["random vibration", "1"] == 20 and seen["segments, dispersed", "1"] == 40  # N / 50, at least 20
    for t in ("1 thread", "2 threads"):
        assert re.search(rf"^random vibration, {t}: \d+x the time a point of 'segments, dispersed' takes", out, re.M), out


def test_every_benchmark_imports_oscbudget_before_numpy_and_numba():
    # imported after them, oscbudget can no longer ask for the one instruction path, and the
    # benchmark times code compiled for this host, not what a run runs
    import ast

    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        names = []
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import):
                names += [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names.append(node.module.split(".")[0])
        heavy = [k for k, n in enumerate(names) if n in ("numpy", "numba", "scipy", "pandas")]
        if heavy:
            assert "oscbudget" in names and names.index("oscbudget") < heavy[0], path.name
