"""Throughput of the navigation layer: the two-axis platform and the Kalman filter.

    python benchmarks/ins.py [--samples 10000] [--loop 20]

A 1-hour mission at 1 s output (3600 steps), two-axis platform with accelerometer noise,
position fixes every 60 s through an outage. Prints samples per second for

* the two-axis propagation: oscbudget's compiled pass over samples (engine.platform) against a
  per-sample Python loop of the same exact step in numpy;
* the filtering: one filterpy run for the shared covariance and gain (made once per run,
  reported apart), then every sample's estimate with that gain in the same compiled pass,
  against a per-sample loop that calls filterpy's KalmanFilter.predict/update for every
  sample, as one would without the shared gain;

both measured in this run, on the same gyro outputs (the gyro tier's own speed is
benchmarks/analytic.py's); then the whole run of N samples as `oscbudget run` does it, and
the peak resident memory.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import oscbudget  # noqa: F401 - first: under OSCBUDGET_PORTABLE_BITS=1 it pins the CPU paths before numpy loads

# isort: split
import numba
import numpy as np
from filterpy.kalman import KalmanFilter

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from oscbudget.config import load_profile  # noqa: E402
from oscbudget.ins.linear import gyro_inputs  # noqa: E402
from oscbudget.montecarlo.run import nav_plan, run_budget, simulate, with_overrides  # noqa: E402
from oscbudget.navigation.flight import _draws, _fly, initial_state  # noqa: E402
from oscbudget.navigation.plan import bytes_per_step  # noqa: E402
from oscbudget.sampling import SampleSet, draw  # noqa: E402

PROFILE = """\
name: benchmark, OG3 rate gyro, two-axis platform, aided, 1 h
gyro:
  preset: OG3
  mode: rate
  x_c: {dist: normal, mean: 3 um, sd: 1 um}
  z_c: {dist: normal, mean: 0 um, sd: 0.3 um}
motion:
  duration: 1 h
  segments:
    - {until: 60 s, a_z: 1 g}
    - {until: 120 s, a_z: 3 g, a_x: 0.5 g, ramp: 2 s}
    - {until: 1 h, a_z: 1 g, a_y: 0.1 g, ramp: 2 s}
ins:
  model: two_axis
  latitude: 45 deg
  initial_tilt: {dist: normal, mean: 0 rad, sd: 20 urad}
  accelerometer_bias: {dist: normal, mean: 0 m/s^2, sd: 50 ug}
  accelerometer_noise: 20 ug/sqrt(Hz)
  aiding:
    position_fix: {every: 60 s, sigma: 10 m}
    outages: [{start: 1200 s, end: 1800 s}]
run: {samples: 10000, seed: 1, output_step: 1 s}
"""


def per_sample_loop(prof, plan, s, w_mom, acc, fz, dp, filt: bool) -> float:
    """The same work one sample at a time: numpy matrix-vector steps for the platform and,
    with filt, a filterpy KalmanFilter per sample (predict every step, update at fixes)."""
    d = plan.model.dim
    design = plan.design
    step = plan.steps[0]
    gam = step.Gam.transpose(0, 2, 1).reshape(-1, d)
    root = plan.roots[0]
    u = gyro_inputs(w_mom, 2, plan.mount).reshape(len(s), plan.which.size, -1)
    rows = [np.cumsum(f.epochs) - 1 for f in design.fixes]
    t0 = time.perf_counter()
    for i in range(len(s)):
        x = np.zeros(d)
        x[5], x[4], x[7], x[8] = (s.values["ins.initial_tilt"][i], -s.values["ins.initial_tilt.east_channel"][i],
                                  s.values["ins.accelerometer_bias"][i], s.values["ins.accelerometer_bias.east_channel"][i])
        if filt:
            kf = KalmanFilter(dim_x=design.dim, dim_z=2)
            kf.x = design.x0[:, None].copy()
            kf.P = design.P0.copy()
        for k in range(plan.which.size):
            x = step.Phi @ x + u[i, k] @ gam + root @ acc[i, k]
            if filt:
                kf.predict(u=design.c[k][:, None], B=np.eye(design.dim), F=design.Phi[k], Q=design.Q[k])
                f = design.fixes[0]
                if f.taken[k + 1]:
                    z = x[list(f.rows)] + f.sigma * fz[i, 2 * rows[0][k + 1]:2 * rows[0][k + 1] + 2]
                    kf.update(z[:, None], R=np.eye(2) * f.sigma**2, H=np.eye(design.dim)[list(f.rows)])
    del dp
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--loop", type=int, default=20, help="samples timed in the per-sample loops")
    ap.add_argument("--chunk", type=int, default=0, help="samples per block (default: as run_budget sizes them)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ins.yaml"
        path.write_text(PROFILE)
        prof = load_profile(path)
    t0 = time.perf_counter()
    plan = nav_plan(prof)
    t_plan = time.perf_counter() - t0
    K = plan.which.size
    # one chunk of gyro outputs, reused for every chunk (the INS layer's work does not
    # depend on their values); the chunk size run_budget would use
    per_sample = plan.t.size * bytes_per_step(plan)
    B = int(min(args.samples, args.chunk or 4e8 // per_sample))
    s = draw(prof, 0, B)
    block = simulate(prof, s, plan=plan, histories=True)
    h = block.histories
    w_mom, w_out = h.w_moments, h.w
    n_chunks = -(-args.samples // B)
    t_prop = t_aided = t_draw = 0.0
    for c in range(n_chunks):
        sc = SampleSet(index=np.arange(c * B, (c + 1) * B), values=s.values)
        t0 = time.perf_counter()
        acc, fz, _, _ = _draws(sc, plan)
        t_draw += time.perf_counter() - t0
        x0 = initial_state(sc, plan.priors, plan.model, w_out[:, 0] if plan.aligned else None, plan.mount)
        dp = np.zeros((B, plan.components))
        t0 = time.perf_counter()
        _fly(plan.model, plan.steps, plan.which, x0, w_mom, w_out, plan.mount, (acc, plan.roots), False)
        t_prop += time.perf_counter() - t0
        t0 = time.perf_counter()
        _fly(plan.model, plan.steps, plan.which, x0, w_mom, w_out, plan.mount, (acc, plan.roots), False,
             filt=(plan.filter_arrays, dp, fz))
        t_aided += time.perf_counter() - t0
    t_filt = t_aided - t_prop
    n = n_chunks * B
    acc, fz, _, _ = _draws(draw(prof, 0, args.loop), plan)
    sl = draw(prof, 0, args.loop)
    t_loop_prop = per_sample_loop(prof, plan, sl, w_mom[: args.loop], acc, fz, None, False)
    t_loop_filt = per_sample_loop(prof, plan, sl, w_mom[: args.loop], acc, fz, None, True) - t_loop_prop
    t0 = time.perf_counter()
    run_budget(with_overrides(prof, samples=args.samples))
    t_run = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"1 h mission, {K} output steps, {plan.design.dim} filter states, N = {n} in chunks of {B}")
    print(f"filter covariance and gain, once per run (filterpy): {t_plan:.2f} s (includes the gyro shapes)")
    rows = [
        ("two-axis propagation", n / t_prop, args.loop / t_loop_prop),
        ("filtering (estimates + NEES)", n / t_filt, args.loop / t_loop_filt),
        ("both", n / t_aided, args.loop / (t_loop_prop + t_loop_filt)),
    ]
    print(f"{'':32s} {'oscbudget':>14s} {'per-sample loop':>16s} {'ratio':>8s}")
    for name, vec, loop in rows:
        print(f"{name:32s} {vec:11.0f} /s {loop:13.1f} /s {vec / loop:7.0f}x")
    print(f"noise draws (per-sample streams): {n / t_draw:.0f} samples/s; threads: {numba.get_num_threads()}")
    print(f"the whole run (run_budget: both gyro tiers' engines, the draws, the navigation layer): "
          f"{t_run:.1f} s, {args.samples / t_run:.0f} samples/s")
    print(f"peak RSS {rss:.0f} MB")


if __name__ == "__main__":
    main()
