"""Run-time guards: a drawn sample that breaks the physics, a NaN, a segment drawn out of order."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import G0, gyro_spec, profile

from oscbudget.cli import cli
from oscbudget.config.schema import Dist
from oscbudget.errors import NumericalError, ProfileError
from oscbudget.montecarlo.run import _guard, simulate
from oscbudget.sampling import SampleSet


def test_a_drawn_sample_that_breaks_the_physics_is_named():
    d = Dist("normal", {"mean": 6.32e-6, "sd": 1e-7}, "gyro.A", 5)
    prof = profile(gyro_spec("OG1", A=d), [{"until": 1.0, "a_z": G0}])
    values = {"gyro.A": np.array([6.3e-6, 2e-4, 6.4e-6])}  # sample 11 has B + C - A < 0
    with pytest.raises(ProfileError) as info:
        simulate(prof, SampleSet(index=np.array([10, 11, 12]), values=values))
    text = str(info.value)
    assert "gyro.A (line 5): sample 11 violates" in text and "B + C - A" in text


def test_nan_stops_the_run_with_the_sample_and_its_inputs():
    prof = profile(gyro_spec("OG1"), [{"until": 1.0, "a_z": G0}])
    s = SampleSet(index=np.array([3, 4]), values={"gyro.x_c": np.array([1e-6, 2e-6])})
    with pytest.raises(NumericalError, match=r"sample 4 \(gyro.x_c=2e-06\)"):
        _guard(prof, s, {"ins.tilt_peak": np.array([1.0, np.nan])})


def test_a_segment_drawn_out_of_order_is_an_error_and_nothing_is_written(tmp_path):
    text = """
name: dispersed end overlaps the next segment
gyro: {preset: OG1}
motion:
  duration: 20 s
  segments:
    - {until: {dist: uniform, low: 5 s, high: 15 s}, a_z: 1 g}
    - {until: 12 s, a_z: 4 g}
    - {until: 20 s, a_z: 1 g}
run: {samples: 200}
"""
    path = tmp_path / "p.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["run", str(path), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    assert "motion.segments[1].until" in r.stderr and "sample" in r.stderr
