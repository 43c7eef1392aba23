"""The analytic tier's peak search where it is hardest: a broadband random vibration puts 64
incommensurate lines into the reading, whose |W| peaks many times inside every output step.
Every peak of a run at a 1 s output step is held against the largest value a dense reading of
the same run holds (0.25 ms output, its points advanced exactly, not searched): no lower than
PEAK_RTOL = 1e-3 under it, and no higher than the dense grid's own sampling error over it
(its chord error (kappa dt)^2 / 8 is 3e-5 of the peak here; 1e-4 is allowed)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile

from oscbudget.config.schema import RandomVibration
from oscbudget.montecarlo.run import simulate
from oscbudget.sampling import SampleSet

FLAT = RandomVibration(axis="z", nu=(2 * np.pi * 20, 2 * np.pi * 2000), psd=(0.002 * G0**2, 0.002 * G0**2),
                       path="motion.vibration[0]")
DENSE = 2.5e-4
SAMPLES = 3


def _run(mode, loop, step):
    g = gyro_spec("OG1", mode, x_c=3e-6, z_c=0.3e-6)
    segs = [{"until": 6.0, "a_z": G0}, {"until": 14.0, "a_z": 3 * G0, "a_x": 0.4 * G0, "ramp": 0.5},
            {"until": 20.0, "a_z": G0, "ramp": 0.5}]
    prof = profile(g, segs, start="steady", step=step, platform_loop=loop, tilt=2e-6, samples=SAMPLES, seed=5)
    prof = dataclasses.replace(prof, motion=dataclasses.replace(prof.motion, random=(FLAT,)))
    return simulate(prof, SampleSet(index=np.arange(SAMPLES), values={}), histories=step == DENSE)


def _dense_gyro_metric(res, name, integrated):
    if integrated:  # the servoed displacement gyro's metric, the platform angle, is not a history:
        return res.metrics[name]  # the dense run's own, its steps' ends 0.25 ms apart
    return np.max(np.abs(res.histories.w), axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("mode, loop", [("rate", "servoed"), ("rate", "open"), ("displacement", "servoed"),
                                        ("displacement", "open")])
def test_every_peak_is_within_its_tolerance_of_a_dense_reading(mode, loop):
    coarse = _run(mode, loop, 1.0).metrics
    dense = _run(mode, loop, DENSE)
    closed_displacement = mode == "displacement" and loop == "servoed"
    name = "gyro.rate_error_peak" if mode == "rate" else "gyro.angle_error_peak"
    h = dense.histories
    oracles = {name: _dense_gyro_metric(dense, name, closed_displacement),
               "ins.tilt_peak": np.max(np.abs(h.tilt), axis=1),
               "ins.velocity_error_peak": np.max(np.abs(h.velocity), axis=1),
               "ins.position_error_peak": np.max(np.abs(h.position), axis=1)}
    for key, want in oracles.items():
        got = coarse[key]
        assert np.all(got >= want * (1 - 1e-3)), (key, got / want - 1)
        assert np.all(got <= want * (1 + 1e-4)), (key, got / want - 1)


@pytest.mark.slow
def test_the_peak_lies_inside_the_output_steps_so_the_search_is_what_finds_it():
    # the oracle test above could not fail if the step ends alone held the peak: here they
    # fall short of it by far more than 1e-3
    dense = _run("rate", "servoed", DENSE)
    every = round(1.0 / DENSE)
    ends = np.max(np.abs(dense.histories.w[:, ::every]), axis=1)
    assert np.all(ends < _dense_gyro_metric(dense, "gyro.rate_error_peak", False) * (1 - 1e-2))
