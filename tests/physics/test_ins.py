"""The Schuler loop against its closed forms, and its exactness for fast gyro transients."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile, run_one, step_reading
from scipy.integrate import solve_ivp

from oscbudget.engine.gyro_analytic import conventional_vibration_terms

R = 6_371_000.0
W = np.sqrt(G0 / R)
PERIOD = 2 * np.pi / W

# The single-axis Schuler loop's closed forms (Britting, Titterton and Weston): position error
# [m] under a constant gyro drift d [rad/s], an initial tilt a0 [rad], an accelerometer bias eps.


def drift_position_error(t, d):
    return R * d * (t - np.sin(W * t) / W)


def tilt_position_error(t, a0):
    return R * a0 * (1.0 - np.cos(W * t))


def bias_position_error(t, eps):
    return eps / W**2 * (1.0 - np.cos(W * t))


def test_a_tilted_platform_returns_level_after_84_4_minutes():
    # the loop run from an initial tilt alone: its position error R a0 (1 - cos W t) comes
    # back to zero after one Schuler period, the textbook 84.4 minutes for g = 9.80665 m/s^2
    # and R = 6371 km (to the 0.05 min the textbook rounds to; the output step is 1 s)
    g = gyro_spec("OG3", x_c=0.0)
    h = run_one(profile(g, [{"until": 6000.0, "a_z": G0}], start="steady", step=1.0, tilt=20e-6)).histories
    late = h.t > 3000.0
    back = h.t[late][np.argmin(h.position[0][late])]
    assert back / 60 == pytest.approx(84.4, abs=0.05)


def test_constant_drift_gives_R_d_t_minus_sin():
    # the conventional gyro under a constant force across its spin axis, along Y, drifts at
    # d = m z_c a_y / H about Y (its pendulosity's torque about X precesses it about Y)
    g = gyro_spec("OG3", x_c=0.0, z_c=1e-7)
    res = run_one(profile(g, [{"until": 2 * PERIOD, "a_z": G0, "a_y": G0}], start="steady", step=10.0))
    H = (g.B + g.C - g.A) * g.spin_rate
    d = g.mass * 1e-7 * G0 / H
    h = res.conventional
    expected = drift_position_error(h.t, d)
    assert np.max(np.abs(h.position[0] - expected)) <= 1e-9 * np.max(np.abs(expected))
    assert res.metrics["conventional.drift_peak"][0] == pytest.approx(d, rel=1e-12)


def test_the_conventional_gyro_drifts_with_a_lateral_line_and_not_with_an_axial_one():
    # its drift is m z_c / H (a_x - i a_y) (conventional_drift, worked by hand): a line
    # a_x = A sin(nu t + p) across the spin axis gives W = m z_c A sin(nu t + p) / H at every
    # output time (1e-11 of its amplitude: the phase is carried by 2000 products of the step's
    # e^{i nu h}, about 2000 roundings); one along the axis gives none, so the contrast's
    # histories and metrics are those of the mission without it, bit for bit
    g = gyro_spec("OG3", x_c=0.0, z_c=1e-7)
    H = (g.B + g.C - g.A) * g.spin_rate
    segs = [{"until": 20.0, "a_z": G0}]
    line = {"amplitude": 3.0, "frequency": 2 * np.pi * 37.0, "phase": 0.4}
    lateral = run_one(profile(g, segs, start="steady", step=0.01, vibration=[{"axis": "x", **line}])).conventional
    amp = g.mass * 1e-7 * line["amplitude"] / H
    want = amp * np.sin(line["frequency"] * lateral.t + line["phase"])
    assert np.max(np.abs(lateral.w[0] - want)) <= 1e-11 * amp
    plain = run_one(profile(g, segs, start="steady", step=0.01))
    axial = run_one(profile(g, segs, start="steady", step=0.01, vibration=[{"axis": "z", **line}]))
    for name in ("w", "tilt", "velocity", "position"):
        assert np.array_equal(getattr(axial.conventional, name), getattr(plain.conventional, name)), name
    for name, v in plain.metrics.items():
        if name.startswith("conventional."):
            assert np.array_equal(axial.metrics[name], v), name
    # and the axial line is not stepped through as zero terms (a random vibration's 64 axial
    # lines were 128 of them, 15x the contrast's time a point)
    one = np.ones(1)
    coef, _ = conventional_vibration_terms(["z", "x", "z"], [one] * 3, [one] * 3, [0 * one] * 3, 1e-3 * one)
    assert coef.shape == (1, 2)


@pytest.mark.parametrize("kind", ["tilt", "bias"])
def test_initial_tilt_and_accelerometer_bias(kind):
    g = gyro_spec("OG3", x_c=0.0)
    a0, e = 20e-6, 50e-6 * G0
    prof = profile(g, [{"until": 1.5 * PERIOD, "a_z": G0}], start="steady", step=5.0,
                   tilt=a0 if kind == "tilt" else 0.0, bias=e if kind == "bias" else 0.0)
    h = run_one(prof).histories
    expected = tilt_position_error(h.t, a0) if kind == "tilt" else bias_position_error(h.t, e)
    assert np.max(np.abs(h.position[0] - expected)) <= 1e-9 * np.max(np.abs(expected))
    # the velocity error changes sign first at half a Schuler period (to one output step)
    first = h.t[np.argmax(h.velocity[0][1:] * h.velocity[0][:-1] < 0) + 1]
    assert first == pytest.approx(PERIOD / 2, abs=5.0)


def test_fast_transient_is_integrated_exactly():
    # OG1 displacement (detuned: the indicated error turns at -26 rad/s, far faster than a
    # 10 s output step). Oracle: the Schuler ODE driven by the closed-form eq. (6) envelope,
    # read through the demodulator (helpers.step_reading),
    # integrated by DOP853 with steps of at most 10 ms while the transient lasts (e^-30 after 15 s;
    # its beat is 0.24 s, the demodulator's fastest mode ~20 ms; 1 ms steps agree to 1e-10),
    # freely after. Tolerance 1e-7 of the largest position error.
    g = gyro_spec("OG1", damping_ratio=5e-3)
    a = 4 * G0
    prof = profile(g, [{"until": 600.0, "a_z": a}], step=10.0)
    res = run_one(prof)

    def u(t):  # Im(W): minus the indicated angle error about Y (W = X - i Y), in closed form:
        return np.imag(step_reading(g, a, t))  # the platform at minus it (IEEE Std 1431)

    def rhs(t, y):
        S, v, bc = y
        return [v, G0 * (bc + u(t)), -v / R]

    fast = solve_ivp(rhs, (0, 20.0), [0, 0, 0], method="DOP853", rtol=1e-12, atol=1e-20, max_step=1e-2)
    t = res.histories.t
    slow = solve_ivp(rhs, (20.0, 600.0), fast.y[:, -1], method="DOP853", rtol=1e-12, atol=1e-20,
                     t_eval=t[t >= 20.0])
    expected = slow.y[0]
    got = res.histories.position[0][t >= 20.0]
    assert np.max(np.abs(got - expected)) <= 1e-7 * np.max(np.abs(expected))


@pytest.mark.parametrize("mode", ["displacement", "rate"])
def test_metrics_do_not_depend_on_the_output_step(mode):
    # a transient far shorter than the coarse output step: peaks within PEAK_RTOL (1e-3),
    # the final position error within 1e-9
    g = gyro_spec("OG1", mode, z_c=0.3e-6)
    segs = [{"until": 10.0, "a_z": G0, "a_x": 0.2 * G0}, {"until": 13.7, "a_z": 4 * G0, "ramp": 0.05},
            {"until": 300.0, "a_z": G0}]
    vib = [{"axis": "z", "amplitude": 0.2 * G0, "frequency": 0.995 * g.spin_rate, "phase": 1.0}]
    runs = [run_one(profile(g, segs, start="steady", step=s, vibration=vib, tilt=1e-6), histories=False).metrics
            for s in (0.01, 1.0, 7.0, 30.0)]
    for m in runs[1:]:
        for k, v in m.items():
            if k.endswith("final"):
                assert v[0] == pytest.approx(runs[0][k][0], rel=1e-9), k
            else:
                assert v[0] == pytest.approx(runs[0][k][0], rel=1e-3), k


def test_tilt_peak_includes_the_jump_at_a_step():
    # displacement mode, steady start, a 10 g step at t = 5 s: the tilt jumps by the gyro's
    # indicated error at once; with a 10 s output step the peak must still see it (1e-3)
    # (only the Y component reaches the platform; its share depends on the spin phase
    # omega t at the step, since the transient starts wherever the bar is)
    g = gyro_spec("OG3", x_c=3e-6)
    segs = [{"until": 5.0, "a_z": G0}, {"until": 10.0, "a_z": 11 * G0}]
    fine = run_one(profile(g, segs, start="steady", step=0.001))
    coarse = run_one(profile(g, segs, start="steady", step=10.0), histories=False).metrics
    assert coarse["ins.tilt_peak"][0] == pytest.approx(fine.metrics["ins.tilt_peak"][0], rel=1e-3)
    y_after = np.max(np.abs(fine.histories.w[0].imag))
    assert y_after > 1e-7 and fine.metrics["ins.tilt_peak"][0] >= 0.999 * y_after


def test_the_conventional_contrast_flies_the_same_noisy_accelerometers_on_a_single_axis():
    # the conventional gyro's contrast flies the oscillogyro's platform: with no drift in
    # either gyro the two see the same accelerometer noise, so every navigation metric is
    # the same sample for sample (a two_axis run always did this; single_axis kept the
    # engines' noise-free contrast, its conventional.* bit-identical with and without the noise)
    from oscbudget.api import load_profile
    from oscbudget.api import run as run_api

    text = """
name: contrast
gyro: {preset: OG1, mode: displacement, x_c: 0 um, z_c: 0 um}
motion: {duration: 300 s, segments: [{until: 300 s, a_z: 1 g, a_y: 0.5 g}]}
ins: {model: single_axis, accelerometer_noise: 100 ug/sqrt(Hz)}
run: {samples: 8, seed: 2, output_step: 1 s}
"""
    m = run_api(load_profile(text)).metrics
    for what in ("tilt_peak", "velocity_error_peak", "position_error_peak", "position_error_final"):
        assert np.all(m[f"ins.{what}"] > 0), what
        np.testing.assert_allclose(m[f"conventional.{what}"], m[f"ins.{what}"], rtol=1e-9, err_msg=what)
