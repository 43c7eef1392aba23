"""start: steady is the steady state under the mission's values at t = 0, held: a ramp, or a
CSV row's slope, starts at t = 0; it has not been ramping since long ago.

Oracles: with nothing acting at t = 0 the steady state is rest, so a steady start must give
exactly the rest start's numbers (both tiers, loop open and closed); and a rate gyro in a
steady turn reads its calibrated rate, so a steady start on a rate table reads no error at
t = 0 whatever the rate does next."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile, run_one

from oscbudget.config import load_profile
from oscbudget.gyro.demod import DROP
from oscbudget.montecarlo.run import simulate
from oscbudget.sampling import draw


def _ode(prof):
    return dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))


@pytest.mark.parametrize("loop", ["open", "closed"])
@pytest.mark.parametrize("model", ["analytic", "ode"])
def test_a_ramp_from_nothing_starts_steady_as_from_rest(loop, model):
    # the first segment ramps from 0 g: steady at t = 0 is the gyro at rest, so the two starts
    # read alike to rounding (1e-9 of the reading's peak); a ramp taken as running since long
    # ago (the old steady start) put a lag of the ramp's slope into the start, far from rest.
    # The platform differs by the alignment alone: a steady start levels it to the first
    # reading (here the left-out ripple's 2e-11 rad, loop open), which then stands as an initial
    # tilt d: R d (1 - cos(W_s t)) of position (the closed form), to 1e-9 of the peak.
    g = gyro_spec("OG3", "displacement", z_c=0.3e-6)
    segs = [{"until": 4.0, "a_z": 2 * G0, "a_x": G0, "ramp": 0.5}]
    runs = []
    for start in ("steady", "rest"):
        prof = profile(g, segs, start=start, step=0.05, platform_loop=loop)
        runs.append(run_one(_ode(prof) if model == "ode" else prof).histories)
    steady, rest = runs
    assert np.max(np.abs(rest.w[0])) > 0
    assert np.max(np.abs(steady.w[0] - rest.w[0])) <= 1e-9 * np.max(np.abs(rest.w[0]))
    d = steady.tilt[0, 0] - rest.tilt[0, 0]
    assert abs(d) <= DROP * np.max(np.abs(rest.w[0]))  # what the reading leaves out
    radius = 6_371_000.0
    aligned = rest.position[0] + radius * d * (1 - np.cos(np.sqrt(G0 / radius) * rest.t))
    assert np.max(np.abs(steady.position[0] - aligned)) <= 1e-9 * np.max(np.abs(rest.position[0]))


@pytest.mark.slow
def test_a_steady_start_on_a_rate_table_reads_no_error_at_first(tmp_path):
    # the case: a rate gyro under an angular vibration of 1e-4 rad/s at 20 Hz given as a
    # CSV of rate_y, steady start. At t = 0 it is in a steady turn at the first row's rate,
    # which the calibrated scale factor reads without error: |W(0)| below 1e-9 rad/s (the
    # nonlinear terms at that rate are far smaller). Taking the first row's slope as a ramp
    # since long ago read 0.146 rad/s.
    t = np.arange(0.0, 0.5 + 1e-9, 5e-4)
    rate = 1e-4 * np.cos(2 * np.pi * 20 * t)
    rows = "\n".join(f"{a:.6f},1,0,0,0,{r:.9e}" for a, r in zip(t, rate, strict=True))
    (tmp_path / "table.csv").write_text("t [s],a_z [g],a_x [g],a_y [g],rate_x [rad/s],rate_y [rad/s]\n" + rows + "\n")
    (tmp_path / "p.yaml").write_text(
        "name: rate table\ngyro: {preset: OG3, mode: rate}\nmotion: {duration: 0.5 s, start: steady, file: table.csv}\n"
        "ins: {model: single_axis, platform_loop: open}\nrun: {samples: 2, seed: 1, model: ode, output_step: 0.01 s}\n")
    prof = load_profile(tmp_path / "p.yaml")
    h = simulate(prof, draw(prof, 0, 2), histories=True).histories
    assert np.max(np.abs(h.w[:, 0])) < 1e-9
    assert np.max(np.abs(h.w)) > 1e-7  # the vibration is read afterwards (the gyro's response lags it)
