"""The type-2 platform servo (gyro.loop.Servo): a torque motor on the platform's inertia
driven through a proportional-integral compensator, and the gimbal's disturbance torques.

Oracles, each independent of the modal solution under test:
* closed forms: the instrument's g-drift -m z_c / H_eff, which a loop with integral action
  takes on whole (the final-value theorem: the servo's gain is unbounded at DC); a tuned
  rotor's step angle phi_0 = 2 m x_c a / ((B + C - A) p^2), which the platform keeps whole;
* the stiffness against a constant gimbal torque, T / S with S = J omega_m omega_i
  (1 + beta P_0), against the platform angle int W dt of the tiers' histories (trapezoid);
* the ODE tier, which integrates the servo's states at every Runge-Kutta stage in the case
  frame (no modal decomposition, no carrying by e^{i psi});
* the proportional law, which must give what it gave before this servo existed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, profile, run_one

from oscbudget.config.profile import load_profile
from oscbudget.config.schema import ServoSpec
from oscbudget.errors import ProfileError
from oscbudget.gyro import loop
from oscbudget.montecarlo.run import simulate
from oscbudget.montecarlo.tiers import servo
from oscbudget.sampling import draw

BASE = """name: servo keys
gyro: {{preset: OG3, mode: displacement}}
motion:
  duration: 10 s
  segments: [{{until: 10 s, a_z: 1 g}}]
ins:
  model: single_axis
  {ins}
run: {{samples: 4}}
"""


def write_profile(tmp_path, ins):
    f = tmp_path / "p.yaml"
    f.write_text(BASE.format(ins=ins))
    return f


def closed(g, segments, kind="type-2", torque=(0.0, 0.0), inertia=0.02, **kw):
    return profile(g, segments, platform_loop="closed",
                   servo=ServoSpec(kind=kind, inertia=inertia, torque_x=torque[0], torque_y=torque[1]), **kw)


def platform_angle(r, step):
    """int W dt by the trapezoid on the output grid (W changes on 1 / omega_i and 1 / beta;
    at 10 ms the rule is good to ~(beta h)^2 / 12, 1e-3 of a change at most)."""
    w = r.histories.w[0]
    return np.concatenate([[0], np.cumsum(0.5 * (w[1:] + w[:-1]) * step)])


@pytest.mark.parametrize("name", ["OG1", "OG2", "OG3"])
@pytest.mark.parametrize("mode", ["displacement", "rate"])
def test_default_servo_is_stable_with_its_stated_margin(name, mode):
    """Every preset in both modes closes a stable type-2 loop at its defaults, and the
    design's numbers are what Servo states: integral corner beta / 10, motor corner 10 beta,
    margin 60 deg - 2 atan(1 / 10) = 48.58 deg (to 1e-12)."""
    g = gyro_spec(name, mode)
    sv = loop.make_servo("type-2", g.spin_rate)
    assert not loop.unstable(loop.loop_modes(constants(g, 1), sv)).size
    assert sv.integral_corner == pytest.approx(sv.bandwidth / 10, rel=1e-12)
    assert sv.motor_corner == pytest.approx(10 * sv.bandwidth, rel=1e-12)
    assert math.degrees(sv.phase_margin) == pytest.approx(60 - 2 * math.degrees(math.atan(0.1)), rel=1e-12)


@pytest.mark.parametrize("name", ["OG1", "OG3"])
@pytest.mark.parametrize("mode", ["displacement", "rate"])
def test_servoed_g_drift_is_the_instruments_along_the_force(name, mode):
    """A lateral force's steady drift through the type-2 loop is the instrument's
    -m z_c f / H_eff, about the force's axis, to 1e-6 (the issue asks 10 %): the integrator
    leaves no standing error, where the proportional law keeps |F| = 0.72 of it turned by
    136 deg for OG1. Analytic tier, steady start, the drift read at 1 s."""
    g = dataclasses.replace(gyro_spec(name, mode), x_c=0.0, z_c=0.3e-6)
    c = constants(g)
    r = run_one(closed(g, [{"until": 1.0, "a_x": G0}], start="steady"))
    w = -r.histories.w[0, -1]  # the gyro drift that turns the platform so: about X, about -Y
    d = -g.mass * g.z_c * G0 / float(c.H)
    assert w.real == pytest.approx(d, rel=1e-6)
    assert abs(w.imag) < 1e-6 * abs(d)


def test_proportional_law_keeps_its_numbers():
    """type: proportional is the law before the type-2 servo: OG1 displacement over a
    Schuler period after a 1 g step from rest keeps 0.5216 m (README's closed-loop table,
    stored before the change; to 1e-4)."""
    g = gyro_spec("OG1", "displacement")
    period = 2 * math.pi * math.sqrt(6_371_000.0 / G0)
    r = run_one(closed(g, [{"until": period, "a_z": G0}], kind="proportional", step=1.0), histories=False)
    assert float(r.metrics["ins.position_error_peak"][0]) == pytest.approx(0.5216, rel=1e-4)


def test_tuned_step_stays_whole_on_the_platform():
    """OG3 (tuned), a 1 g axial step from rest: with integral action the platform keeps the
    rotor's whole step angle phi_0 = 2 m x_c a / ((B + C - A) p^2) (the proportional law keeps
    beta / (beta + zeta p) of it). Analytic tier, 60 s (60 / (1 / omega_i) = 36 time constants),
    the platform angle's magnitude to 2e-3 (the trapezoid and what the spring takes)."""
    g = gyro_spec("OG3", "displacement")
    c = constants(g)
    r = run_one(closed(g, [{"until": 60.0, "a_z": G0}]))
    eps = platform_angle(r, 0.01)[-1]
    phi0 = 2 * g.mass * g.x_c * G0 / ((g.B + g.C - g.A) * float(c.p) ** 2)
    assert abs(eps) == pytest.approx(phi0, rel=2e-3)


@pytest.mark.parametrize("name, one_phase", [("OG1", 1e-4), ("OG3", 2e-2)])
def test_gimbal_torque_leaves_the_stiffness_angle(name, one_phase):
    """A constant gimbal torque T about X from rest: the pick-off returns to zero and the
    platform settles at T / S (gyro.loop.stiffness, the final-value theorem in the
    demodulated frame). The torque's onset also rings the bar at twice the spin, which the
    baseband theorem leaves out: it adds a share that turns with e^{-2 i psi0}, 1.2 % for the
    tuned OG3 whose bar is resonant there, 2e-5 for OG1. So each phase is held to one_phase,
    and the mean over four quarter-turn phases, where that share cancels, to 1.5e-3 (the
    trapezoid at 1 ms on the motor's 16 ms transient). Analytic tier, 60 s."""
    g = dataclasses.replace(gyro_spec(name, "displacement"), x_c=0.0)
    T = 1e-4
    got = []
    for psi0 in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
        prof = closed(dataclasses.replace(g, spin_phase=psi0), [{"until": 60.0, "a_z": G0}], torque=(T, 0.0),
                      step=1e-3)
        r = run_one(prof)
        got.append(platform_angle(r, 1e-3)[-1])
        assert abs(r.histories.w[0, -1]) < 1e-9 * abs(got[-1])  # no standing drift
    expect = T / complex(loop.stiffness(constants(g, 1), servo(prof))[0])
    assert max(abs(x - expect) for x in got) < one_phase * abs(expect)
    assert abs(np.mean(got) - expect) < 1.5e-3 * abs(expect)


@pytest.mark.slow
def test_gimbal_torque_tiers_agree():
    """The torque's transient from rest, OG1 displacement (detuned): the ODE tier's platform
    drift history against the analytic tier's, to 1e-4 of its peak; and a steady start holds
    W = 0 in both (to 1e-9 of that peak)."""
    g = dataclasses.replace(gyro_spec("OG1", "displacement"), x_c=0.0)
    prof = closed(g, [{"until": 4.0, "a_z": G0}], torque=(1e-4, -0.5e-4), step=0.05)
    ode = dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))
    wa = run_one(prof).histories.w[0]
    wo = run_one(ode).histories.w[0]
    peak = np.abs(wa).max()
    assert np.abs(wo - wa).max() < 1e-4 * peak
    for p in (prof, ode):
        steady = dataclasses.replace(p, motion=dataclasses.replace(p.motion, start="steady"))
        assert np.abs(run_one(steady).histories.w[0]).max() < 1e-9 * peak


@pytest.mark.parametrize("ins, key, words", [
    ("platform_loop: open\n  servo: {type: type-2}", "ins.servo", "only a closed platform loop"),
    ("servo: {type: proportional, torque_x: 1e-4 N*m}", "ins.servo.torque_x", "no torque motor"),
    ("servo: {type: proportional, integral_corner: 1 rad/s}", "ins.servo.integral_corner", "no torque motor"),
    ("servo_bandwidth: 2 rad/s\n  servo: {integral_corner: 3 rad/s}", "ins.servo.integral_corner", "below the bandwidth"),
    ("servo: {integral_corner: 50 rad/s}", "ins.servo.integral_corner", "below the bandwidth"),
    ("servo: {torque_x: 1e-4 rad}", "ins.servo.torque_x", "expected torque"),
    ("servo: {inertia: -1 kg*m^2}", "ins.servo.inertia", "must be >= 1e-09"),
    ("servo: {type: type-3}", "ins.servo.type", "type-2"),
    # a hostile pass: values that overflowed the stiffness (exit 4) or left the linear platform
    ("servo: {integral_corner: 1e-320 rad/s}", "ins.servo.integral_corner", "must be >= 1e-06 rad/s"),
    ("servo: {inertia: 1e-12 kg*m^2}", "ins.servo.inertia", "must be >= 1e-09"),
    ("servo: {inertia: 1e-320 kg*m^2}", "ins.servo.inertia", "must be >= 1e-09"),
    ("servo: {torque_x: 1e6 N*m}", "ins.servo.torque_x", "turns the platform by"),
    ("servo: {torque_x: -1e6 N*m}", "ins.servo.torque_x", "turns the platform by"),
    ("servo: {inertia: 1e-8 kg*m^2, torque_y: 1e-4 N*m}", "ins.servo.torque_y", "beyond the 0.01 rad"),
    ("servo: {torque_y: {dist: normal, mean: 0 N*m, sd: 1 N*m}}", "ins.servo.torque_y", "3.09 N m turns"),
])
def test_servo_keys_refused_with_the_key(tmp_path, ins, key, words):
    """Each bad servo key is refused naming it, its line and what was expected."""
    path = write_profile(tmp_path, ins=ins)
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    problems = [p for p in e.value.problems if p.path == key]
    assert problems, [str(p) for p in e.value.problems]
    assert problems[0].line is not None and words in problems[0].message


def test_gimbal_torque_is_dispersed_in_gf_cm(tmp_path):
    """A torque in gram-force centimetres reads as N m (5 gf*cm = 4.903e-4 N m) and may be
    dispersed: it is a factor of the run."""
    path = write_profile(tmp_path, ins="servo: {torque_x: 5 gf*cm, torque_y: {dist: normal, mean: 0 N*m, sd: 1e-4 N*m}}")
    p = load_profile(path)
    assert p.ins.servo.torque_x == pytest.approx(5 * 9.80665e-5, rel=1e-9)
    assert [d.path for d in p.dispersed()][-1] == "ins.servo.torque_y"


def test_every_problem_is_listed_with_a_corner_above_the_default_bandwidth(tmp_path):
    """An integral corner above the default bandwidth is listed beside the profile's other
    problems (it was said only once the rest was clean)."""
    f = tmp_path / "p.yaml"
    f.write_text(BASE.format(ins="servo: {integral_corner: 20 rad/s}").replace("run: {samples: 4}",
                                                                                  "run: {samples: 4, sampels: 3}"))
    with pytest.raises(ProfileError) as e:
        load_profile(f)
    assert {p.path for p in e.value.problems} == {"run.sampels", "ins.servo.integral_corner"}


def test_a_torque_under_a_steady_start_is_warned_of(tmp_path):
    """A constant gimbal torque under start: steady is in the loop's steady state and leaves
    no error: the profile says so as a warning (the run goes ahead)."""
    f = write_profile(tmp_path, ins="servo: {torque_x: 1e-4 N*m}")
    f.write_text(f.read_text().replace("duration: 10 s", "duration: 10 s\n  start: steady"))
    p = load_profile(f)
    assert any("ins.servo.torque_x" in w and "steady" in w for w in p.warnings)


def test_an_unstable_sample_blames_the_integral_corner_when_the_default_is_stable(tmp_path):
    """A dispersed spin rate with the integral corner next to the bandwidth: one sample's loop
    goes unstable, and the error names ins.servo.integral_corner (it named the bandwidth, a
    key the profile did not give)."""
    f = tmp_path / "p.yaml"
    f.write_text(BASE.format(ins="servo: {integral_corner: 11.99 rad/s}")
                 .replace("{preset: OG3, mode: displacement}",
                          "{preset: OG1, mode: displacement, spin_rate: {dist: normal, mean: 438.57 rad/s, sd: 40 rad/s}}")
                 .replace("samples: 4", "samples: 64, seed: 1"))
    prof = load_profile(f)
    with pytest.raises(ProfileError) as e:
        simulate(prof, draw(prof, 0, 64))
    assert e.value.problems[0].path == "ins.servo.integral_corner"


@pytest.mark.slow
def test_tiers_agree_at_the_largest_torque_the_profile_takes():
    """A torque near the 0.01 rad the reader allows (OG1, 0.015 N m: 8.1 mrad): the pick-off
    stays within the hinge's small angles, and the ODE tier's platform angle peak is the
    analytic tier's to 1e-5 (seen: 1.2e-7)."""
    g = dataclasses.replace(gyro_spec("OG1", "displacement"), x_c=0.0)
    prof = closed(g, [{"until": 1.0, "a_z": G0}, {"until": 3.0, "a_z": 4 * G0}], torque=(0.015, 0.0), step=0.5)
    ode = dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))
    a, o = (float(run_one(p, histories=False).metrics["gyro.angle_error_peak"][0]) for p in (prof, ode))
    assert a == pytest.approx(8.147e-3, rel=1e-3)
    assert o == pytest.approx(a, rel=1e-5)
