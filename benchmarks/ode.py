"""Throughput and accuracy of the ODE tier against the scipy loop a user would write.

    python benchmarks/ode.py [--samples 1000] [--baseline 3]

The case: OG1 displacement gyro from rest, a_z = 1 g, stepped to 4 g at 1 s, 10 s in all,
output every 0.1 s. Prints, in one run on this machine:

* sample-seconds of simulated time per wall second for (i) a per-sample loop of
  scipy.integrate.solve_ivp DOP853 at rtol 1e-8 with atol scaled to each state (the same
  equations: eq. 2, the demodulator's low-pass, the Schuler loop; a few samples timed), and
  (ii) oscbudget's ODE gyro stage on --samples samples, 1 and 2 threads (what a run costs:
  the kernel, the analytic tier beside it as a check, the set-up), and the ratios; the
  kernel alone is timed too, and its flops are counted from that time;
* the same for run.ode_tolerance 1e-6, 1e-8 and 1e-10 (the step the pilot chose, and the
  pilot's own time);
* the accuracy of each against a tight reference (DOP853, rtol 1e-13): the largest error of
  the indicated error W over the output times, relative to its peak;
* the compile (or cache load) time apart, and the kernel's flops per step against the
  machine's peak at the clock the cores run at (measured by a chain of dependent adds; a
  virtual machine's /proc/cpuinfo gives the host's nominal clock), so the distance to the
  limit shows;
* the bytes a step moves through the kernel's lane arrays against what one core moves in
  passes of the same shape over a working set of a block's size: not what stops it
  (benchmarks/kernel_profile.py counts its instructions: that is).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

import oscbudget  # noqa: F401 - first: under OSCBUDGET_PORTABLE_BITS=1 it pins the CPU paths before numpy loads

# isort: split
import numba
import numpy as np
from scipy.integrate import solve_ivp

from oscbudget.config.presets import DAMPING, PRESETS
from oscbudget.config.schema import GyroSpec, InsSpec, MissionProfile, MotionSpec, RunSpec, Segment
from oscbudget.engine.gyro_ode import hinge_acceleration
from oscbudget.engine.ode import LANES, N_STAGES, RK_A, RK_B, STEP_PHASE
from oscbudget.engine.ode import integrate as ode_integrate
from oscbudget.gyro.demod import DEMOD_ORDER, filter_modes
from oscbudget.gyro.params import gyro_constants
from oscbudget.montecarlo import tiers
from oscbudget.montecarlo.run import simulate
from oscbudget.montecarlo.tiers import output_times, resolve_step, step_phase
from oscbudget.sampling import SampleSet

G0 = 9.80665
R = 6_371_000.0
DURATION = 10.0
STEP_AT = 1.0
OUT = 0.1
#: the reference's rtol: tight enough to judge a tolerance of 1e-10
REF_RTOL = 1e-13


def case() -> MissionProfile:
    t = PRESETS["OG1"]
    z = DAMPING["displacement"]
    spec = GyroSpec(preset="OG1", mode="displacement", A=t["A"], B=t["B"], C=t["C"], spin_rate=t["spin_rate"],
                    mass=t["mass"], stiffness=t["stiffness"], damping_ratio=z, x_c=t["x_c"], z_c=0.0)
    segs = (Segment(until=STEP_AT, a_x=0.0, a_y=0.0, a_z=G0, ramp=0.0),
            Segment(until=DURATION, a_x=0.0, a_y=0.0, a_z=4 * G0, ramp=0.0))
    return MissionProfile(
        name="ODE benchmark", source="<benchmark>", sha256="", text="", gyro=spec,
        motion=MotionSpec(duration=DURATION, start="rest", segments=segs, table=None, vibration=()),
        ins=InsSpec(model="single_axis", earth_radius=R, gravity=G0, latitude=0.0, initial_tilt=0.0,
                    accelerometer_bias=0.0, platform_loop="open"),  # the system the scipy loop below writes
        run=RunSpec(samples=1, seed=0, model="ode", output_step=OUT, design="random", budget_samples=1000),
    )


def scipy_solution(prof: MissionProfile, rtol: float, t_eval: np.ndarray):
    """The same system for solve_ivp (what a user would write), integrated piece by piece."""
    g = prof.gyro
    c = gyro_constants(g.A, g.B, g.C, g.stiffness, g.spin_rate, g.mass, g.damping_ratio, g.x_c, g.z_c, g.mode)
    poles, res = (x[0] for x in filter_modes(np.array([g.spin_rate])))
    nf = poles.size
    cdamp = 2 * g.damping_ratio * g.B * float(c.p)
    inv_gain = 1 / complex(c.gain)
    acc = hinge_acceleration.py_func

    def rhs(t, y, fz):
        th, dth = y[0], y[1]
        cps, sps = math.cos(g.spin_rate * t), math.sin(g.spin_rate * t)
        a = acc(th, dth, math.sin(th), math.cos(th), cps, sps, (0.0, 0.0, fz), (0.0, 0.0, 0.0, 0.0),
                (g.B, 1 / g.B, g.C - g.A, g.stiffness, cdamp, g.mass * g.x_c, 0.0, g.spin_rate, 0.0))
        z = y[2:2 + nf] + 1j * y[2 + nf:2 + 2 * nf]
        dz = poles * z + res * (2 * th * complex(cps, -sps))
        w = z.sum() * inv_gain
        S, v, bc = y[2 + 2 * nf:]
        return np.concatenate([[dth, a], dz.real, dz.imag, [v, G0 * (bc - w.imag), -v / R]])

    scale = g.mass * g.x_c * 4 * G0 / (g.B * float(c.p) ** 2)
    atol = rtol * np.concatenate([[scale, scale * float(c.p)], np.full(2 * nf, scale), [1e-9, 1e-9, scale]])
    y = np.zeros(5 + 2 * nf)
    out = []
    for a, b, fz in ((0.0, STEP_AT, G0), (STEP_AT, DURATION, 4 * G0)):
        te = t_eval[(t_eval >= a) & (t_eval < b)] if b < DURATION else t_eval[t_eval >= a]
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol, t_eval=te, args=(fz,))
        out.append(sol.y)
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol, args=(fz,)).y[:, -1] if (
            sol.t.size == 0 or sol.t[-1] != b) else sol.y[:, -1]
    Y = np.concatenate(out, axis=1)
    return (Y[2:2 + nf] + 1j * Y[2 + nf:2 + 2 * nf]).sum(axis=0) * inv_gain


def flops_per_step(nf: int = DEMOD_ORDER, nv: int = 0) -> int:
    """Floating-point operations per sample and step, counted from the kernel's loops
    (an FMA counts 2): the stages, the low-pass modes, the hinge update, the step's end."""
    nnz_a = int(np.count_nonzero(RK_A))
    nnz_b = int(np.count_nonzero(RK_B))
    per_stage = (6            # theta, theta' from the step's start (2 x 2 propagator)
                 + 12 + 6     # force components; spin phasor at the stage
                 + 26         # sin, cos of theta by their series
                 + 3 + 4      # stage time; turn rates
                 + 38 + 4     # eq. (2); its nonlinear part
                 + 5 * nv)    # vibration lines
    stages = N_STAGES * per_stage + 4 * nnz_a
    lowpass = nf * (6 + 4 * nnz_b)
    update = 6 + 4 * nnz_b + 6 * (1 + nv)
    step_end = 12 * nf + 24 + 8 * 5 + 25 + 20
    return stages + lowpass + update + step_end


def bytes_per_step(nf: int = DEMOD_ORDER) -> int:
    """Bytes each sample's step reads and writes in the kernel's lane arrays (8 per double),
    counted from its passes with the loop open and no vibration line (the benchmark's case):
    every pass reads and writes its arrays afresh, so this is the traffic the step moves
    between the core and its caches."""
    nq = [int(np.count_nonzero(RK_A[st, :st])) for st in range(N_STAGES)]
    nb = int(np.count_nonzero(RK_B))
    pairs = sum((q - 1) // 2 for q in nq if q > 1)
    tails = sum(1 for q in nq if q > 1 and q % 2 == 0)
    state = (N_STAGES * 8 + 3 * sum(1 for q in nq if q > 0)  # Ec, theta, theta', the first term
             + pairs * 10 + tails * 7)                         # the passes of two terms, of one
    point = N_STAGES * 28          # _stage_point: 27 arrays read, g written
    advance = nf * (6 + 3 * nb) + 8 + 3 * nb + 9  # the modes; the hinge; the phasors and t
    step_end = (6 * nf + 9) + 30 + 18 + 10        # the reading; the platform; the peaks; the ends
    return 8 * (state + point + advance + step_end)


#: the working set of the streaming probe: as large as a block's lane arrays at 128 lanes
PROBE_BYTES = 512 * 1024


# the probes are not cached: numba's cache names the module a function was compiled in, and
# kernel_profile.py imports this file as the module "ode"; loading such a cache in `python
# benchmarks/ode.py` imported "ode" again, whose own timer then took tiers.integrate's calls
@numba.njit
def _passes(a, reps):
    """Passes over the rows of a (rows, lanes), one row to a pass, as the kernel's passes go:
    every lane's running sum is loaded, updated by a multiply and an add and stored."""
    lanes = a.shape[1]
    acc = np.zeros(lanes)
    for _ in range(reps):
        for r in range(a.shape[0]):
            for ln in range(lanes):
                acc[ln] = acc[ln] * 0.999 + a[r, ln]
    return acc.sum()


def stream_rate(lanes: int = LANES) -> float:
    """Bytes a second one core moves in passes over a PROBE_BYTES working set of (rows,
    lanes) (the row read, the running sum read and written: 24 bytes a lane and row)."""
    a = np.random.default_rng(0).random((PROBE_BYTES // (8 * lanes), lanes))
    reps = max(1, int(2e8 // a.size))
    _passes(a, 1)
    t0 = time.perf_counter()
    _passes(a, reps)
    return 24 * a.size * reps / (time.perf_counter() - t0)


#: the latency in cycles of a dependent double-precision add, by the CPU's vendor (AMD Zen 1-4: 3;
#: Intel since Skylake: 4), which turns the time of a chain of them into the clock
ADD_LATENCY = {"AuthenticAMD": 3, "GenuineIntel": 4}


@numba.njit
def _add_chain(n, c):
    """n adds, each waiting for the last (no fastmath, so the compiler may not reorder them)."""
    x = 0.0
    for _ in range(n):
        x = x + c
    return x


def clock_ghz() -> tuple[float, float]:
    """(the clock the cores run at, measured, GHz; /proc/cpuinfo's "cpu MHz", GHz). A virtual
    machine's cpuinfo gives the host's nominal clock, not the boost the core runs at; the
    measure is the time of a chain of dependent adds at the vendor's add latency (0 where
    the vendor is not known)."""
    nominal, vendor = 0.0, ""
    try:
        with open("/proc/cpuinfo") as f:
            text = f.read()
        mhz = [float(ln.split(":")[1]) for ln in text.splitlines() if ln.startswith("cpu MHz")]
        nominal = max(mhz) / 1000 if mhz else 0.0
        vendor = next((ln.split(":")[1].strip() for ln in text.splitlines() if ln.startswith("vendor_id")), "")
    except OSError:
        pass
    if vendor not in ADD_LATENCY:
        return 0.0, nominal
    n = 50_000_000
    _add_chain(10, 1e-9)
    best = min(_timed(_add_chain, n) for _ in range(5))
    return ADD_LATENCY[vendor] * n / best / 1e9, nominal


def _timed(f, n):
    t0 = time.perf_counter()
    f(n, 1e-9)
    return time.perf_counter() - t0


def machine_peak() -> tuple[float, float, int, float]:
    """(GHz, peak GFLOP/s with 256-bit FMA, cores, cpuinfo's GHz): 2 FMA units x 4 doubles x 2
    flops per cycle, at the measured clock (cpuinfo's where it cannot be measured)."""
    measured, nominal = clock_ghz()
    ghz = measured or nominal
    cores = os.cpu_count() or 1
    return ghz, ghz * 16 * cores, cores, nominal


#: seconds spent in the compiled kernel itself (engine.ode.integrate), summed over its calls
KERNEL_SECONDS = [0.0]


def _timed_integrate(*args):
    t0 = time.perf_counter()
    ode_integrate(*args)
    KERNEL_SECONDS[0] += time.perf_counter() - t0


tiers.integrate = _timed_integrate  # the gyro stage calls the kernel by this name


def kernel_rate(prof: MissionProfile, samples: int, threads: int) -> tuple[float, float, float]:
    """(sample-s/s of the gyro stage, of the kernel alone, seconds of the step's choice) for a
    run of the profile on so many threads. The stage is what a run costs (the kernel, the
    analytic tier beside it as a check, the set-up); the choice for run.ode_tolerance
    (resolve_step) is timed apart."""
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    many = dataclasses.replace(prof, run=dataclasses.replace(prof.run, samples=samples))
    t0 = time.perf_counter()
    many = resolve_step(many)
    t1 = time.perf_counter()
    KERNEL_SECONDS[0] = 0.0
    simulate(many, SampleSet(index=np.arange(samples), values={}))
    return samples * DURATION / (time.perf_counter() - t1), samples * DURATION / KERNEL_SECONDS[0], t1 - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--baseline", type=int, default=3, help="samples timed for the scipy loop")
    args = ap.parse_args()
    prof = case()
    t_out = output_times(DURATION, OUT)

    t0 = time.perf_counter()
    simulate(prof, SampleSet(index=np.arange(1), values={}))
    compile_s = time.perf_counter() - t0

    ref = scipy_solution(prof, REF_RTOL, t_out)
    peak = np.max(np.abs(ref))
    ref_err = np.max(np.abs(scipy_solution(prof, 1e-11, t_out) - ref)) / peak

    t0 = time.perf_counter()
    for _ in range(args.baseline):
        base = scipy_solution(prof, 1e-8, t_out)
    base_rate = args.baseline * DURATION / (time.perf_counter() - t0)
    err_base = np.max(np.abs(base - ref)) / peak

    p = float(gyro_constants(prof.gyro.A, prof.gyro.B, prof.gyro.C, prof.gyro.stiffness, prof.gyro.spin_rate,
                             prof.gyro.mass, prof.gyro.damping_ratio, 0, 0, "displacement").p)
    fastest = max(p, prof.gyro.spin_rate)
    fl = flops_per_step()
    ghz, peak_gf, cores, nominal = machine_peak()
    print(f"case: OG1 displacement, 1 g -> 4 g at {STEP_AT:g} s, {DURATION:g} s; fixed step {STEP_PHASE} rad of "
          f"max(p, omega): {fastest / STEP_PHASE:.0f} steps per simulated second; {LANES} samples per block")
    print(f"errors are of the reading W at the output times, relative to its peak, against DOP853 at rtol "
          f"{REF_RTOL:g} (which differs from rtol 1e-11 by {ref_err:.1e})")
    print(f"compile or cache load (first call): {compile_s:.1f} s")
    print(f"scipy solve_ivp DOP853 rtol 1e-8, per-sample loop: {base_rate:10.2f} sample-s/s   "
          f"error {err_base:.1e}")
    open_alone = {}
    for tol in (None, 1e-6, 1e-8, 1e-10):
        run = dataclasses.replace(prof, run=dataclasses.replace(prof.run, ode_tolerance=tol))
        chosen = resolve_step(run)
        phase = step_phase(chosen)
        mine = simulate(chosen, SampleSet(index=np.arange(1), values={}), histories=True).histories.w[0]
        err = np.max(np.abs(mine - ref)) / peak
        setting = "fixed step" if tol is None else f"ode_tolerance {tol:g}"
        for threads in (1, 2):
            rate, alone, pilot = kernel_rate(run, args.samples, threads)
            if tol is None:
                open_alone[threads] = alone
            if tol is None and threads == 1:
                step_1 = 1.0 / (alone * math.ceil(OUT * fastest / phase - 1e-9) / OUT)  # [s] a sample and step
            gf = alone * math.ceil(OUT * fastest / phase - 1e-9) / OUT * fl / 1e9  # whole steps per output step
            share = f"   {gf / peak_gf:.0%} of the 256-bit peak" if ghz else ""
            print(f"oscbudget kernel, {threads} thread(s), {setting} (step {phase:.2f} rad), {args.samples} samples: "
                  f"{rate:10.0f} sample-s/s {rate / base_rate:7.0f}x   error {err:.1e}   kernel alone "
                  f"{alone:.0f} sample-s/s ({alone / base_rate:.0f}x), {gf:.1f} GFLOP/s{share}"
                  + (f"   (choosing the step: {pilot:.2f} s, "
                     f"{pilot / (pilot + args.samples * DURATION / rate):.0%} of the run)" if tol else ""))
    # the same case on the servoed platform, a profile's default: the servo's sums over the
    # low-pass modes at every stage, beside the open loop's kernel of this run
    servoed = dataclasses.replace(prof, ins=dataclasses.replace(prof.ins, platform_loop="closed"))
    kernel_rate(servoed, 8, 1)  # its first call takes the servo's set-up apart from the timing
    for threads in (1, 2):
        alone = kernel_rate(servoed, args.samples, threads)[1]
        print(f"servoed platform (the default), {threads} thread(s), fixed step, {args.samples} samples: kernel alone "
              f"{alone:.0f} sample-s/s ({alone / base_rate:.0f}x), {alone / open_alone[threads]:.2f} of the open "
              f"loop's")
    print(f"kernel: about {fl} flops per sample and step (counted from its loops; an FMA counts 2)")
    by = bytes_per_step()
    stream = stream_rate()
    print(f"memory: about {by} bytes read and written per sample and step (counted from its passes); one core "
          f"moves {stream / 1e9:.0f} GB/s in such passes over {PROBE_BYTES // 1024} KB (a block's arrays at "
          f"{LANES} lanes, beyond L1): at that rate the traffic alone takes {by / stream * 1e9:.0f} ns a sample and "
          f"step, the fixed step on 1 thread takes {step_1 * 1e9:.0f} ns"
          + (f", its flops at one core's 256-bit FMA peak {fl / (peak_gf / cores):.0f} ns" if ghz else ""))
    if ghz:
        print(f"machine: {cores} cores at {ghz:.2f} GHz (measured by a chain of dependent adds; /proc/cpuinfo says "
              f"{nominal:.2f}), peak {peak_gf:.0f} GFLOP/s with 256-bit FMA "
              f"({2 * peak_gf:.0f} with 512-bit)")
        limit = peak_gf * 1e9 / (fastest / STEP_PHASE * fl)
        print(f"at that peak the kernel could do {limit:.0f} sample-s/s at the fixed step "
              f"({limit / base_rate:.0f}x the baseline)")


if __name__ == "__main__":
    main()
