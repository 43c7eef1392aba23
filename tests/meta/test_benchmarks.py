"""The ODE benchmark runs (it had broken silently once, when RunSpec gained a field) and prints
what the README's Speed section is drawn from, with each tolerance's error within it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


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
    # imported after them, oscbudget cannot pin the CPU paths that OSCBUDGET_PORTABLE_BITS=1 asks
    # for, and a benchmark run with it would time other code than a run with it runs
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


def _kernel_profile():
    import importlib.util

    spec = importlib.util.spec_from_file_location("kernel_profile", ROOT / "benchmarks" / "kernel_profile.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: callgrind's format as --dump-instr=yes --cache-sim=yes writes it: compressed positions, a
#: call's inclusive cost after its calls= line, trailing zero costs left out
_CALLGRIND = """\
version: 1
positions: instr line
events: Ir Dr Dw
fl=(1) ???
fn=(1) 0x1000
0x1000 0 4 1 1
+5 * 4 2
+4 * 4
calls=4 0x9000 0
* * 400 100 100
+4 * 8 0 8
-13 * 4
fn=(2) 0x9000
0x9000 0 400 100 100
"""

#: objdump -D -b binary lines at the same offsets (0x1000 is the entry)
_OBJDUMP = """\
       0:\tc5 fd 59 c1          \tvmulpd %ymm1,%ymm0,%ymm0
       5:\tc5 fb 58 04 24       \tvaddsd (%rsp),%xmm0,%xmm0
       9:\te8 00 00 00 00       \tcall   0x0
       d:\tc5 fb 59 c1          \tvmulsd %xmm1,%xmm0,%xmm0
      11:\tc4 e2 f9 a8 0f       \tvfmadd213sd (%rdi),%xmm0,%xmm1
"""


def test_the_kernel_profile_reads_callgrind_and_objdump_as_they_write():
    kp = _kernel_profile()
    ev = kp.instruction_costs(_CALLGRIND)
    # 0x1000 is counted twice (its line, and -13 from 0x100d back to it); the call's inclusive
    # 400 at 0x1009 is not 0x1009's own; 0x9000's 400 is its own
    assert dict(ev["Ir"]) == {0x1000: 8, 0x1005: 4, 0x1009: 4, 0x100D: 8, 0x9000: 400}
    assert {a: c for a, c in ev["Dr"].items() if c} == {0x1000: 1, 0x1005: 2, 0x9000: 100}
    assert ev["Dw"][0x100D] == 8 and ev["Dw"][0x1005] == 0 and ev["Dw"][0x1000] == 1
    code = kp.disassembly(_OBJDUMP)
    assert code[0x9] == ("call", "0x0") and code[0x11][0] == "vfmadd213sd" and len(code) == 5
    assert [kp.kind(*code[a]) for a in (0x0, 0x5, 0x9, 0xD, 0x11)] == [
        "vector FP", "scalar FP", "integer", "scalar FP", "scalar FP"]
    cost = {0x0: 8, 0x5: 4, 0x9: 4, 0xD: 8, 0x11: 2}
    m = kp.mix(cost, code)
    # 8 ymm multiplies of 4 lanes, 4 + 8 scalar, 2 scalar FMAs of 2 flops each
    assert m["FP lane-ops"] == 8 * 4 + 4 + 8 + 2 * 2 and m["FMA"] == 2
    assert m["stack operand"] == 4 and m["other memory operand"] == 2
    # a lane at a time: runs with no ymm register executed at least once per sample and step
    # (here 4): 0x5 .. 0x9 (4 times each, one scalar FP) counts; 0xd (8 times, 2 per sample
    # and step) starts its own run and takes 0x11 only if the count matches, which it does not
    runs = kp.lane_at_a_time(cost, code, sample_steps=4, least=0.0)
    assert sorted((r[0], r[1], r[2], r[3], r[4]) for r in runs) == [(0x5, 2, 1.0, 1, 8), (0xD, 1, 2.0, 1, 8)]


def test_the_ode_benchmark_times_the_kernel_after_a_run_that_imported_it_as_a_module():
    # kernel_profile.py imports benchmarks/ode.py as the module "ode". Its probes were cached
    # (numba cache=True) under that name, and loading them in `python benchmarks/ode.py`
    # imported "ode" a second time: that copy put its own timer on tiers.integrate, and the
    # script's own kernel timer stayed at 0 (ZeroDivisionError in kernel_rate)
    bench = ROOT / "benchmarks"
    as_module = (f"import sys; sys.path.insert(0, {str(bench)!r}); import numpy as np; import ode; "
                 "ode._add_chain(10, 1e-9); ode._passes(np.ones((2, 4)), 1)")
    subprocess.run([sys.executable, "-c", as_module], check=True, cwd=ROOT)
    as_script = (f"import runpy, sys; sys.path.insert(0, {str(bench)!r}); import numpy as np; "
                 f"g = runpy.run_path({str(bench / 'ode.py')!r}, run_name='script'); "
                 "g['_add_chain'](10, 1e-9); g['_passes'](np.ones((2, 4)), 1); "
                 "from oscbudget.montecarlo import tiers; "
                 "assert 'ode' not in sys.modules, 'benchmarks/ode.py was imported a second time'; "
                 "assert tiers.integrate is g['_timed_integrate']")
    r = subprocess.run([sys.executable, "-c", as_script], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.slow
def test_the_ins_benchmark_runs_and_prints_its_ratios():
    # it broke silently once, when the flight's private draws and noise arguments changed
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "ins.py"), "--samples", "200", "--loop", "2"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    for row in ("two-axis propagation", "filtering (estimates + NEES)", "both"):
        assert re.search(rf"^{re.escape(row)} +\d+ /s +[\d.]+ /s +\d+x$", out, re.M), out
    assert re.search(r"^the whole run .*: [\d.]+ s, \d+ samples/s$", out, re.M), out
