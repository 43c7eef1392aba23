"""Profiles built in code, for tests that need exact control of every input."""

from __future__ import annotations

import numpy as np

from oscbudget.budget import simulate
from oscbudget.config.presets import DAMPING, PRESETS
from oscbudget.config.profile import GyroSpec, InsSpec, MissionProfile, MotionSpec, RunSpec, Segment, Vibration
from oscbudget.gyro.params import gyro_constants, tuned_stiffness
from oscbudget.sampling import SampleSet

G0 = 9.80665


def gyro_spec(preset="OG3", mode="displacement", tuned=False, **over) -> GyroSpec:
    t = dict(PRESETS[preset])
    t.update(damping_ratio=DAMPING[mode], z_c=0.0)
    if tuned:
        t["stiffness"] = float(tuned_stiffness(t["A"], t["B"], t["C"], t["spin_rate"]))
    t.update(over)
    return GyroSpec(preset=preset, mode=mode, **t)


def profile(gyro: GyroSpec, segments, *, duration=None, start="rest", step=0.01, vibration=(),
            tilt=0.0, bias=0.0, radius=6_371_000.0) -> MissionProfile:
    segs = tuple(Segment(until=s.get("until", duration), a_x=s.get("a_x", 0.0), a_y=s.get("a_y", 0.0),
                         a_z=s.get("a_z", 0.0), ramp=s.get("ramp", 0.0)) for s in segments)
    duration = duration or segs[-1].until
    vib = tuple(Vibration(axis=v["axis"], amplitude=v["amplitude"], frequency=v["frequency"],
                          phase=v.get("phase", 0.0)) for v in vibration)
    return MissionProfile(
        name="test", source="<test>", sha256="", text="", gyro=gyro,
        motion=MotionSpec(duration=duration, start=start, segments=segs, table=None, vibration=vib),
        ins=InsSpec(model="single_axis", earth_radius=radius, gravity=G0, latitude=0.0,
                    initial_tilt=tilt, accelerometer_bias=bias),
        run=RunSpec(samples=1, seed=0, model="analytic", output_step=step, design="random"),
    )


def run_one(prof: MissionProfile, histories=True):
    return simulate(prof, SampleSet(index=np.arange(1), values={}), histories=histories)


def constants(g: GyroSpec):
    return gyro_constants(g.A, g.B, g.C, g.stiffness, g.spin_rate, g.mass, g.damping_ratio, g.x_c, g.z_c, g.mode)
