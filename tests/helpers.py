"""Profiles built in code, for tests that need exact control of every input."""

from __future__ import annotations

import numpy as np

from oscbudget.budget import simulate
from oscbudget.config.presets import DAMPING, PRESETS
from oscbudget.config.profile import GyroSpec, InsSpec, MissionProfile, MotionSpec, RunSpec, Segment, Vibration
from oscbudget.gyro.demod import DROP, filter_modes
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
            tilt=0.0, bias=0.0, radius=6_371_000.0, samples=1, seed=0, platform_loop="open",
            **ins) -> MissionProfile:
    """A profile built in code. The platform loop is open by default here, unlike a profile's:
    the oracle tests of the gyro tiers check the reading itself, the seed's picture."""
    segs = tuple(Segment(until=s.get("until", duration), a_x=s.get("a_x", 0.0), a_y=s.get("a_y", 0.0),
                         a_z=s.get("a_z", 0.0), ramp=s.get("ramp", 0.0)) for s in segments)
    duration = duration or segs[-1].until
    vib = tuple(Vibration(axis=v["axis"], amplitude=v["amplitude"], frequency=v["frequency"],
                          phase=v.get("phase", 0.0)) for v in vibration)
    return MissionProfile(
        name="test", source="<test>", sha256="", text="", gyro=gyro,
        motion=MotionSpec(duration=duration, start=start, segments=segs, table=None, vibration=vib),
        ins=InsSpec(**{"model": "single_axis", "earth_radius": radius, "gravity": G0, "latitude": 0.0,
                       "initial_tilt": tilt, "accelerometer_bias": bias, "platform_loop": platform_loop, **ins}),
        run=RunSpec(samples=samples, seed=seed, model="analytic", output_step=step, design="random"),
    )


def run_one(prof: MissionProfile, histories=True):
    return simulate(prof, SampleSet(index=np.arange(1), values={}), histories=histories)


def constants(g: GyroSpec):
    return gyro_constants(g.A, g.B, g.C, g.stiffness, g.spin_rate, g.mass, g.damping_ratio, g.x_c, g.z_c, g.mode)


def through_filter(coef, kappa, t, omega):
    """The demodulator low-pass's output for the input coef e^{kappa t} switched on at t = 0
    with the filter at rest: coef [H(kappa) e^{kappa t} - sum_k r_k e^{s_k t} / (kappa - s_k)]
    (each mode z_k' = s_k z_k + r_k u from z_k(0) = 0)."""
    poles, res = filter_modes(np.array([omega]))
    poles, res = poles[0], res[0]
    t = np.asarray(t)[..., None]
    z = res / (kappa - poles) * (np.exp(kappa * t) - np.exp(poles * t))
    return coef * z.sum(axis=-1)


def step_reading(g: GyroSpec, a, t):
    """Closed form of the indicated error W(t) after a step a_z = a at t = 0 from rest.

    theta = theta_s + 2 Re(h e^{lam t}) (the seed's eq. 6), so the demodulator's input
    2 theta e^{-i w t} is four exponentials switched on at t = 0; each goes through the
    low-pass (through_filter), and the steady part of the two that the analytic tier leaves
    out of its output (|H| < DROP: the static deflection at -w and the conjugate half of the
    carrier near -2 w) is taken off again, their settling kept. Divided by the scale factor.
    """
    c = constants(g)
    w = g.spin_rate
    theta_s = g.mass * g.x_c * a / (g.B * c.p**2)
    lam = c.lam
    h = -theta_s / 2 * (1 + 1j * lam.real / lam.imag)  # theta(0) = theta'(0) = 0
    poles, resid = filter_modes(np.array([w]))
    out = 0
    for coef, kappa, dropped in ((2 * theta_s, -1j * w, True), (2 * h, lam - 1j * w, False),
                                 (2 * np.conj(h), np.conj(lam) - 1j * w, True)):
        out = out + through_filter(coef, kappa, t, w)
        if dropped:
            H = np.sum(resid[0] / (kappa - poles[0]))
            assert abs(H) < DROP
            out = out - H * coef * np.exp(kappa * np.asarray(t))
    return out / c.gain
