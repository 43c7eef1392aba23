"""The platform loop's figures the docs quote (docs/physics.md, docs/datasheet.md) are what the tool computes
(they were once another quantity's: "68 %" and "45 degrees" for OG1, where |F| is 0.72 and the
turn 136 degrees). The figures come from the datasheet's coefficients, the analytic tier in a
steady lateral force: the servoed g-drift over the instrument's is F, the final-value
theorem's share (checked against both tiers in test_platform_loop and test_servo): with the
proportional law the type-1 loop's standing share, with the type-2 servo the whole."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile

from oscbudget.config.schema import ServoSpec
from oscbudget.sampling import SampleSet
from oscbudget.studies import datasheet

ROOT = Path(__file__).resolve().parents[2]


def _share(preset, mode, kind):
    g = gyro_spec(preset, mode, x_c=0.0, z_c=0.3e-6)
    prof = profile(g, [{"until": 2.0, "a_z": G0}], start="steady", step=0.1, platform_loop="closed",
                   servo=ServoSpec(kind=kind))
    d = {c.key: c.values[0] for c in datasheet.coefficients(prof, SampleSet(index=np.arange(1), values={}),
                                                             rate_table=False)}
    return complex(d["platform_g_drift"], d["platform_g_drift_cross"]) / d["g_drift_x"]


@pytest.mark.parametrize("preset, mode, kind, size, turn, quoted", [
    ("OG1", "displacement", "proportional", 0.72, 136, ["for OG1 0.72 turned by 136°", "0.72 at 12 rad/s"]),
    ("OG2", "displacement", "proportional", 0.99, 57, ["OG2: 0.99 turned by 57°"]),
    ("OG1", "rate", "proportional", 0.71, 135, ["for OG1 at 12 rad/s 0.71 of it, turned by 135 degrees"]),
    ("OG1", "displacement", "type-2", 1.0, 0, ["whole error, F = 1"]),
    ("OG3", "rate", "type-2", 1.0, 0, ["whole error, F = 1"]),
])
def test_the_quoted_loop_shares_are_the_tools(preset, mode, kind, size, turn, quoted):
    f = _share(preset, mode, kind)
    assert abs(f) == pytest.approx(size, abs=0.005)
    assert abs(math.degrees(np.angle(f))) == pytest.approx(turn, abs=0.5)
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    docs = "\n".join(p.read_text(encoding="utf-8") for p in pages)
    for text in quoted:
        assert text in docs, text
