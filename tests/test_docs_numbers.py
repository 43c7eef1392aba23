"""The platform loop's figures the README and docs/equations.md quote are what the tool computes
(they were once another quantity's: "68 %" and "45 degrees" for OG1, where |F| is 0.72 and the
turn 136 degrees). The figures come from the datasheet's coefficients, the analytic tier in a
steady lateral force: the servoed g-drift over the instrument's is F, the final-value
theorem's share (checked against both tiers in test_platform_loop)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile

from oscbudget import datasheet
from oscbudget.sampling import SampleSet

ROOT = Path(__file__).resolve().parent.parent


def _share(preset, mode):
    g = gyro_spec(preset, mode, x_c=0.0, z_c=0.3e-6)
    prof = profile(g, [{"until": 2.0, "a_z": G0}], start="steady", step=0.1, platform_loop="closed")
    d = {c.key: c.values[0] for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}),
                                                             rate_table=False)}
    return complex(d["platform_g_drift"], d["platform_g_drift_cross"]) / d["g_drift_x"]


@pytest.mark.parametrize("preset, mode, size, turn, quoted", [
    ("OG1", "displacement", 0.72, 136, ["0.72 at its default 12 rad/s, turned by 136°"]),
    ("OG2", "displacement", 0.99, 57, ["0.99 at its default 8.1 rad/s", "turned by 57°"]),
    ("OG1", "rate", 0.71, 135, ["0.71\n  of it, turned by 135 degrees"]),
])
def test_the_quoted_loop_shares_are_the_tools(preset, mode, size, turn, quoted):
    f = _share(preset, mode)
    assert abs(f) == pytest.approx(size, abs=0.005)
    assert abs(math.degrees(np.angle(f))) == pytest.approx(turn, abs=0.5)
    readme = (ROOT / "README.md").read_text()
    for text in quoted:
        assert text in readme, text
