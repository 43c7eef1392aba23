"""Sampling: a sample's inputs depend on the seed and its index only."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from oscbudget.config import load_profile
from oscbudget.montecarlo.run import with_overrides
from oscbudget.sampling import draw, uniforms

PROFILE = Path(__file__).resolve().parents[2] / "profiles" / "fighter-climb.yaml"


@pytest.mark.parametrize("design", ["random", "sobol"])
def test_chunking_does_not_change_draws(design):
    whole = uniforms(design, 3, 0, 100, 5)
    parts = np.vstack([uniforms(design, 3, 0, 37, 5), uniforms(design, 3, 37, 64, 5), uniforms(design, 3, 64, 100, 5)])
    assert np.array_equal(whole, parts)
    assert np.all((whole > 0) & (whole < 1))
    assert not np.array_equal(whole, uniforms(design, 4, 0, 100, 5))


def test_sobol_is_stratified():
    # scrambled Sobol' in base 2: 1024 points put exactly 32 in each of 32 equal bins per axis
    u = uniforms("sobol", 1, 0, 1024, 4)
    for d in range(4):
        assert np.all(np.histogram(u[:, d], bins=32, range=(0, 1))[0] == 32)


def test_drawn_parameters_follow_their_distributions():
    # gyro.x_c ~ normal(3 um, 1 um): mean within 4 standard errors, sd within 5 %
    prof = with_overrides(load_profile(PROFILE), samples=20000)
    x = draw(prof, 0, 20000).values["gyro.x_c"]
    assert abs(x.mean() - 3e-6) < 4 * 1e-6 / np.sqrt(x.size)
    assert x.std() == pytest.approx(1e-6, rel=0.05)
    u = draw(prof, 0, 20000).values["gyro.damping_ratio"]
    assert u.min() >= 1.0e-3 and u.max() <= 1.6e-3


def test_every_dispersed_parameter_is_drawn_in_profile_order():
    prof = load_profile(PROFILE)
    names = list(draw(prof, 0, 3).values)
    assert names == [d.path for d in prof.dispersed()]
    assert names[0] == "gyro.A" and "motion.vibration[0].phase" in names
    # the same seed draws the same values on every call; another seed draws others
    assert np.array_equal(draw(prof, 5, 9).values["gyro.x_c"], draw(prof, 5, 9).values["gyro.x_c"])
    other = dataclasses.replace(prof, run=dataclasses.replace(prof.run, seed=prof.run.seed + 1))
    assert not np.any(draw(prof, 5, 9).values["gyro.x_c"] == draw(other, 5, 9).values["gyro.x_c"])
