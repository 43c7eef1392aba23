"""What the ODE kernel's instructions are, counted one by one: the profile that says what holds it.

    python benchmarks/kernel_profile.py [--samples 256] [--loop open|closed] [--asm FILE]

This machine's virtual CPU has no hardware counters (`perf stat` says "not supported"), so the
kernel is run on the benchmark's case (benchmarks/ode.py) under valgrind's callgrind, which
counts every instruction executed, the same count however busy the machine is. The kernel's
machine code is read from the process and disassembled with objdump, and each instruction's
count is put beside what it is. Prints, per sample and step:

* the instructions executed, and how many are 4-wide floating point (a ymm multiply, add,
  ...), scalar floating point (one lane's), moves and shuffles, integer work (addresses, loop
  counters) and branches; how many read or write memory, and how many of those the stack
  (spilled registers, base pointers reloaded);
* the floating-point operations those do (4 a vector instruction, 1 a scalar): a check on the
  flops benchmarks/ode.py counts from the source;
* how many of them miss a simulated 32 KB L1 (callgrind's cache model, Zen 4's sizes);
* the code still run a lane at a time: straight-line blocks with no 4-wide instruction
  executed once (or k times) per sample and step, each with its share of the instructions;
* the same kernel timed natively, and its instructions a cycle at the clock measured as
  benchmarks/ode.py measures it;
* the bound that sets: the instructions a cycle that half the 256-bit FMA peak (8 flops a
  cycle) would need at this instruction count, against what the kernel sustains and the 6
  a Zen 4 core can dispatch at most.

Takes three to six minutes (callgrind is some 50 times slower than the kernel). Needs
valgrind and objdump (binutils).
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

#: the dispatch width of the core this was measured on (AMD Zen 4: 6 macro-ops a cycle)
DISPATCH = 6
#: the caches simulated: Zen 4's L1 data cache and L2, per core (size, ways, line)
L1D, L2 = "32768,8,64", "1048576,8,64"
#: flops a cycle at half the 256-bit FMA peak: 2 units x 4 doubles x 2 flops / 2
HALF_PEAK = 8

_FP = ("add", "sub", "mul", "div", "fmadd", "fmsub", "fnmadd", "fnmsub", "max", "min", "sqrt", "and", "xor",
       "or", "blend", "cmp", "round")
_MOVE = ("vmov", "vbroadcast", "vperm", "vunpck", "vinsert", "vextract", "vshuf", "vgather", "vmaskmov")


def instruction_costs(callgrind_out: str) -> dict[str, collections.Counter]:
    """Self cost per instruction address of each event (Ir, and with --cache-sim=yes Dr, Dw,
    D1mr, D1mw, ...) from a callgrind file written with --dump-instr=yes: positions "instr
    line", compressed (0x.., +n, -n, *), trailing zero costs left out. The line after a
    calls= line is a call's inclusive cost and is not the caller's own."""
    events: list[str] = []
    cost: dict[str, collections.Counter] = {}
    cur = 0
    after_call = False
    for line in callgrind_out.splitlines():
        if line.startswith("events:"):
            events = line.split()[1:]
            cost = {e: collections.Counter() for e in events}
            continue
        if line.startswith("calls="):
            after_call = True
            continue
        if not line or line[0] not in "0123456789+-*":
            continue
        parts = line.split()
        p = parts[0]
        if p.startswith("0x"):
            cur = int(p, 16)
        elif p[0] in "+-":
            step = int(p[1:], 0)
            cur += step if p[0] == "+" else -step
        elif p != "*":
            continue
        if after_call:
            after_call = False
            continue
        for e, c in zip(events, parts[2:], strict=False):  # trailing zeros left out
            cost[e][cur] += int(c)
    return cost


def disassembly(objdump_text: str) -> dict[int, tuple[str, str]]:
    """{offset: (mnemonic, operands)} from `objdump -D -b binary` output."""
    out = {}
    for line in objdump_text.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(\S+)\s*(.*)", line)
        if m:
            out[int(m.group(1), 16)] = (m.group(2), m.group(3))
    return out


def kind(mnemonic: str, operands: str) -> str:
    """The class of an AT&T-syntax x86 instruction: 'vector FP', 'scalar FP', 'move', 'branch', 'integer'."""
    if mnemonic.startswith("j"):
        return "branch"
    if mnemonic.startswith(_MOVE):
        return "move"
    if mnemonic.startswith("v") and any(k in mnemonic for k in _FP) and ("xmm" in operands or "ymm" in operands):
        return "vector FP" if "ymm" in operands else "scalar FP"
    return "integer"


def mix(cost: collections.Counter, code: dict[int, tuple[str, str]]) -> dict[str, int]:
    """Instructions executed by class, and those with a memory operand, on the stack or not."""
    out: collections.Counter = collections.Counter()
    for a, c in cost.items():
        mn, ops = code[a]
        k = kind(mn, ops)
        out[k] += c
        if k in ("vector FP", "scalar FP"):
            lanes = 4 if k == "vector FP" else 1
            fused = "fmadd" in mn or "fmsub" in mn
            out["FP lane-ops"] += c * lanes * (2 if fused else 1)
            out["FMA"] += c * lanes * fused
        if "(" in ops:
            out["stack operand" if "(%rsp)" in ops or "(%rbp)" in ops else "other memory operand"] += c
    return dict(out)


def lane_at_a_time(cost: collections.Counter, code: dict[int, tuple[str, str]], sample_steps: int,
                   least: float = 0.004) -> list[tuple[int, int, float, int, int]]:
    """Straight-line runs of instructions with no 4-wide operation (no ymm register) executed
    at least once per sample and step: code a lane at a time. (offset, instructions, times
    per sample and step, scalar FP instructions, executed), each at least `least` of the
    total, largest first."""
    total = sum(cost.values())
    runs: list[list] = []
    prev = -1
    for a in sorted(code):
        c = cost.get(a, 0)
        if runs and c == runs[-1][2] and c > 0 and runs[-1][1][-1] == prev:
            runs[-1][1].append(a)
        elif c > 0:
            runs.append([a, [a], c])
        prev = a
    out = []
    for start, addrs, c in runs:
        if c < sample_steps or len(addrs) * c < least * total or any("ymm" in code[a][1] for a in addrs):
            continue
        scalar = sum(1 for a in addrs if kind(*code[a]) == "scalar FP")
        out.append((start, len(addrs), c / sample_steps, scalar, len(addrs) * c))
    return sorted(out, key=lambda r: -r[4])


def _child(samples: int, loop: str, code_file: str) -> None:
    """Under callgrind: run the benchmark's case through the kernel and write its machine code."""
    import oscbudget  # noqa: F401 - first: under OSCBUDGET_PORTABLE_BITS=1 it pins the CPU paths before numba loads

    # isort: split
    import dataclasses

    import numba
    import numpy as np

    sys.path.insert(0, str(Path(__file__).parent))
    import ode as bench

    from oscbudget.engine import ode as kernel
    from oscbudget.montecarlo import tiers
    from oscbudget.montecarlo.run import simulate
    from oscbudget.sampling import SampleSet

    numba.set_num_threads(1)
    prof = bench.case()
    prof = dataclasses.replace(prof, ins=dataclasses.replace(prof.ins, platform_loop=loop),
                               run=dataclasses.replace(prof.run, samples=samples))
    calls = []
    tiers.integrate = lambda *a: calls.append(a) or bench.ode_integrate(*a)
    simulate(prof, SampleSet(index=np.arange(samples), values={}))
    bench.ode_integrate(*calls[0])  # a second run: the kernel's own cost is then most of its count
    d = kernel._integrate_range
    cres = d.overloads[d.signatures[0]]
    entry = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    end = entry
    with open("/proc/self/maps") as f:
        for line in f:
            lo, hi = (int(x, 16) for x in line.split()[0].split("-"))
            if lo <= entry < hi:
                end = min(hi, entry + (4 << 20))
    with open(code_file, "wb") as f:
        f.write(ctypes.string_at(entry, end - entry))
    with open(code_file + ".entry", "w") as f:
        f.write(f"{entry} {len(calls) + 1}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--loop", choices=("open", "closed"), default="open")
    ap.add_argument("--asm", metavar="FILE", help="write the kernel's disassembly there, each instruction with its count")
    ap.add_argument("--_child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._child:
        _child(args.samples, args.loop, args._child)
        return
    import dataclasses
    import math

    sys.path.insert(0, str(Path(__file__).parent))
    import ode as bench

    from oscbudget.gyro.params import gyro_constants

    # timed first, natively: this compiles the kernel into numba's cache if it is not there,
    # which the run under callgrind then loads (compiling under it would take half an hour)
    prof = dataclasses.replace(bench.case(), ins=dataclasses.replace(bench.case().ins, platform_loop=args.loop))
    bench.kernel_rate(prof, 8, 1)  # the first call's set-up (compiling or loading, the servo's) apart
    alone = max(bench.kernel_rate(prof, args.samples, 1)[1] for _ in range(3))
    ghz, _, _, nominal = bench.machine_peak()
    with tempfile.TemporaryDirectory() as tmp:
        code_file, cg = os.path.join(tmp, "code.bin"), os.path.join(tmp, "callgrind.out")
        subprocess.run(["valgrind", "--tool=callgrind", "--dump-instr=yes", "--cache-sim=yes", f"--D1={L1D}",
                        f"--LL={L2}", f"--callgrind-out-file={cg}",
                        sys.executable, __file__, "--samples", str(args.samples), "--loop", args.loop,
                        "--_child", code_file], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        entry, runs = (int(x) for x in Path(code_file + ".entry").read_text().split())
        asm = subprocess.run(["objdump", "-D", "-b", "binary", "-mi386:x86-64", code_file], check=True,
                             capture_output=True, text=True).stdout
        events = instruction_costs(Path(cg).read_text())
        size = os.path.getsize(code_file)
    every = events["Ir"]
    code = disassembly(asm)
    def kernel_part(c: collections.Counter) -> collections.Counter:
        return collections.Counter({a - entry: v for a, v in c.items() if 0 <= a - entry < size and a - entry in code})

    cost = kernel_part(every)
    if args.asm:
        with open(args.asm, "w") as f:
            for a in sorted(code):
                f.write(f"{a:8x} {cost.get(a, 0):12d}  {code[a][0]} {code[a][1]}\n")
    data = {e: sum(kernel_part(events[e]).values()) for e in ("Dr", "Dw", "D1mr", "D1mw")}
    g = prof.gyro
    p = float(gyro_constants(g.A, g.B, g.C, g.stiffness, g.spin_rate, g.mass, g.damping_ratio, 0, 0, g.mode).p)
    per_second = math.ceil(bench.OUT * max(p, g.spin_rate) / bench.STEP_PHASE - 1e-9) / bench.OUT
    sample_steps = runs * args.samples * round(bench.DURATION * per_second)
    total = sum(cost.values())
    m = mix(cost, code)
    n = total / sample_steps
    print(f"ODE kernel, {args.loop} loop, benchmark case, {args.samples} samples x {runs} runs, fixed step: "
          f"{total:,} instructions in the kernel ({total / sum(every.values()):.0%} of the process's), "
          f"{n:.0f} a sample and step")
    for k in ("vector FP", "scalar FP", "move", "integer", "branch"):
        print(f"  {k:22s} {m.get(k, 0) / sample_steps:7.0f} a sample and step  {m.get(k, 0) / total:6.1%}")
    for k in ("other memory operand", "stack operand"):
        print(f"  {k:22s} {m.get(k, 0) / sample_steps:7.0f} a sample and step  {m.get(k, 0) / total:6.1%}")
    print(f"  data: {data['Dr'] / sample_steps:.0f} reads and {data['Dw'] / sample_steps:.0f} writes a sample and step, "
          f"{(data['D1mr'] + data['D1mw']) / sample_steps:.0f} of them missing a 32 KB L1 (simulated), "
          f"{64 * (data['D1mr'] + data['D1mw']) / sample_steps:.0f} bytes from L2")
    fl = round(m.get("FP lane-ops", 0) / sample_steps)
    print(f"  floating-point lane operations: {fl} a sample and step, {m.get('FMA', 0)} of them fused"
          + (f" (benchmarks/ode.py counts {bench.flops_per_step()} flops from the source)" if args.loop == "open" else ""))
    print("code run a lane at a time (executed k times per sample and step):")
    slow = lane_at_a_time(cost, code, sample_steps)
    for start, length, k, scalar, executed in slow[:12]:
        print(f"  +{start:#07x}: {length:3d} instructions x {k:g}, {scalar:2d} scalar FP, {executed / total:5.1%}")
    print(f"  in all: {sum(r[4] for r in slow) / total:.1%} of the kernel's instructions")
    need = fl / HALF_PEAK
    cycles = ghz / (alone * per_second) * 1e9
    print(f"time: the same kernel run here, 1 thread, best of 3: {1e9 / (alone * per_second):.0f} ns a sample and step, "
          f"{cycles:.0f} cycles at the clock measured, {ghz:.2f} GHz (cpuinfo: {nominal:.2f}): "
          f"{n / cycles:.2f} instructions a cycle")
    print(f"bound: half the 256-bit FMA peak is {need:.0f} cycles a sample and step for its {fl} flops. At "
          f"{n:.0f} instructions that needs {n / need:.1f} instructions a cycle, against the {n / cycles:.2f} measured "
          f"and the {DISPATCH} Zen 4 can dispatch at most ({n / DISPATCH:.0f} cycles); at the measured rate, the "
          f"instructions would have to fall to {need * n / cycles:.0f} a sample and step")

if __name__ == "__main__":
    main()
