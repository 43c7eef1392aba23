"""The platform loop (gyro.loop): the platform servoed to null its gyro's pick-off.

Oracles, each independent of the modal solution under test:
* the envelope closed forms derived in gyro.loop's docstring (the step error the platform
  keeps, eps(inf) = (theta_c / G_d) beta / (beta + zeta p - i Delta), and the lateral drift);
* the ODE tier, which integrates the full eq. (2) with the case turning at the servo's rate
  (its own Lawson-RK stages, no modal decomposition);
* the Schuler loop's closed form for a constant tilt, S = R phi (1 - cos W t);
* the open loop, where the same reading decays at zeta p.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, profile, run_one

from oscbudget.config.schema import ServoSpec
from oscbudget.errors import ProfileError
from oscbudget.gyro.loop import default_servo_bandwidth, servo_gain
from oscbudget.gyro.params import rate_gain
from oscbudget.montecarlo.run import simulate
from oscbudget.montecarlo.tiers import servo_bandwidth
from oscbudget.sampling import SampleSet


def closed(g, segments, beta=None, **kw):
    """The proportional law (type: proportional), whose closed forms these tests check; the
    type-2 servo's are in tests/physics/test_servo.py."""
    return profile(g, segments, platform_loop="closed", servo_bandwidth=beta, servo=ServoSpec(kind="proportional"), **kw)


def platform_angle(r, step):
    """eps(t) = int W dt of the drift history by the trapezoid (the history is at 10 ms; the
    drift changes on 1/beta, so the rule is good to ~(beta h)^2/12 ~ 3e-5 of a change)."""
    w = r.histories.w[0]
    return np.concatenate([[0], np.cumsum(0.5 * (w[1:] + w[:-1]) * step)])


def follow(c, beta):
    """The fraction of the open loop's error the servoed platform takes on, by the final-value
    theorem on the loop W = -(beta_c / G_d) H(s) (U + M(s) W): in the demodulated frame the
    pick-off's baseband response to a case rate W is M(s) W with M(0) = G_r (the rate scale
    factor, both mechanical modes), H(0) = 1, so W(0) = -beta_c U(0) / (G_d + beta_c G_r)."""
    bc = servo_gain(c, beta)
    return bc * c_rate_gain(c) / (c.gain_d + bc * c_rate_gain(c))


def c_rate_gain(c):
    return rate_gain(c.K, c.omega, c.lam, c.b)


def step_error(g, a, beta):
    """The platform angle an axial step a leaves, complex (X - i Y): int W = W(s = 0) =
    -beta_c U(0) / (G_d + beta_c G_r), U(s) the Laplace transform of the demodulated
    amplitude the step gives open loop, U(0) = 2 (m x_c a / B) sum over both modes of
    b / ((i omega - lam) i omega). Tuned, with beta_c = beta: phi_0 beta / (beta + zeta p)."""
    c = constants(g)
    w, lam, b = g.spin_rate, c.lam, c.b
    u0 = 2 * g.mass * g.x_c * a / g.B * (b / ((1j * w - lam) * 1j * w) + np.conj(b) / ((1j * w - np.conj(lam)) * 1j * w))
    return -u0 / c_rate_gain(c) * follow(c, beta)


def test_tuned_platform_keeps_the_step_error_closed_and_loses_it_open():
    g = gyro_spec("OG3", tuned=True, x_c=3e-6)
    c = constants(g)
    phi0 = 2 * g.mass * g.x_c * G0 / ((g.B + g.C - g.A) * c.p**2)
    assert phi0 == pytest.approx(6.50e-7, rel=2e-3)  # the number
    r = run_one(closed(g, [{"until": 20.0, "a_z": G0}], beta=2.0))
    eps = platform_angle(r, 0.01)
    want = step_error(g, G0, 2.0)
    assert abs(want) == pytest.approx(phi0 * 2.0 / (2.0 + c.zeta * c.p), rel=1e-5)  # the tuned envelope
    # exact but for the trapezoid of eps and what the analytic tier leaves out (DROP): 1e-5
    assert abs(eps[-1]) == pytest.approx(abs(want), rel=1e-5)
    assert abs(eps[-1]) == pytest.approx(6.43e-7, rel=1e-3)  # the independent check
    assert r.metrics["gyro.angle_error_peak"][0] == pytest.approx(abs(eps).max(), rel=1e-3)
    # open loop the reading decays at zeta p: after 3 decay constants below 6 % of phi0
    t3 = 3 / (c.zeta * c.p)
    ro = run_one(profile(g, [{"until": t3, "a_z": G0}], step=1.0, platform_loop="open"))
    assert abs(ro.histories.w[0, -1]) < 0.06 * phi0
    rc = run_one(closed(g, [{"until": t3, "a_z": G0}], beta=2.0, step=1.0))
    # single axis: all of it on Y, the tilt of a constant angle turned by the Schuler loop, cos(W t)
    ws = np.sqrt(G0 / 6_371_000.0)
    assert abs(rc.histories.tilt[0, -1]) == pytest.approx(abs(want) * np.cos(ws * t3), rel=1e-3)


def test_closed_loop_hardly_depends_on_damping_once_the_servo_is_fast():
    beta = default_servo_bandwidth(PRESET_OG3_SPIN)
    out = {}
    for z in (1e-4, 1e-3):
        g = gyro_spec("OG3", tuned=True, x_c=3e-6, damping_ratio=z)
        r = run_one(closed(g, [{"until": 5.0, "a_z": G0}]))
        out[z] = abs(platform_angle(r, 0.01)[-1])
        assert out[z] == pytest.approx(abs(step_error(g, G0, beta)), rel=1e-5)
    # a 10x damping moves the kept error by zeta p / beta: under 4 % at the default servo
    assert abs(out[1e-3] / out[1e-4] - 1) < 0.04
    # open loop at 20 s the same two readings differ by e^{-0.9 p 1e-3 * 20}: a factor 50
    ro = {z: abs(run_one(profile(gyro_spec("OG3", tuned=True, x_c=3e-6, damping_ratio=z),
                                 [{"until": 20.0, "a_z": G0}], step=0.1, platform_loop="open")).histories.w[0, -1])
          for z in (1e-4, 1e-3)}
    assert ro[1e-4] / ro[1e-3] > 30


PRESET_OG3_SPIN = 220.9
DAMPING_RATE = 1.3e-3


def test_detuned_loop_keeps_the_fraction_the_servo_outruns_the_beat():
    """OG1 beats at Delta = -25.9 rad/s: the residual spring pulls the rotor back toward the
    case at the beat, and the platform keeps |beta_c / (beta_c + zeta p - i Delta)| of the step."""
    g = gyro_spec("OG1", x_c=3e-6)
    c = constants(g)
    assert c.lam.imag - g.spin_rate == pytest.approx(-25.9, abs=0.05)
    for beta in (6.0, 12.0):
        r = run_one(closed(g, [{"until": 4.0, "a_z": G0}], beta=beta))
        eps = platform_angle(r, 0.01)[-1]
        want = step_error(g, G0, beta)
        # the trapezoid of a history that beats at 38 rad/s at 10 ms: 2e-5
        assert abs(eps) == pytest.approx(abs(want), rel=1e-4)
        assert np.angle(eps / want) == pytest.approx(0.0, abs=1e-4)
    # the fraction of the open loop's initial error kept: 0.08 at 2 rad/s (the spring pulls
    # the rotor back long before the platform follows), 0.68 at the default 12 rad/s; the
    # envelope's |beta_c / (beta_c + zeta p - i Delta)| says 0.75 there (it drops the conjugate
    # mode's share of G_r)
    initial = g.mass * g.x_c * G0 / (g.B * c.p**2) / abs(c.gain_d)
    assert abs(step_error(g, G0, 2.0)) / initial == pytest.approx(0.075, abs=0.005)
    assert abs(step_error(g, G0, default_servo_bandwidth(g.spin_rate))) / initial == pytest.approx(0.68, abs=0.01)


def test_lateral_unbalance_drift_is_followed():
    """z_c under a lateral force: the rotor precesses at m z_c a / H and the platform follows,
    times the loop's follow fraction beta_c G_r / (G_d + beta_c G_r) (the servo's finite DC
    gain), tuned beta / (beta + zeta p); a detuned gyro (OG2) too."""
    for name, tuned in (("OG3", True), ("OG2", False)):
        g = gyro_spec(name, mode="rate", tuned=tuned, z_c=0.5e-6)
        c = constants(g)
        beta = 6.0
        r = run_one(closed(g, [{"until": 4.0, "a_x": G0}], beta=beta))
        drift = r.histories.w[0, -1]
        want = g.mass * g.z_c * G0 / c.H * abs(follow(c, beta))
        assert abs(drift) == pytest.approx(want, rel=1e-5)
    assert abs(follow(constants(gyro_spec("OG3", mode="rate", tuned=True)), beta)) == pytest.approx(
        beta / (beta + DAMPING_RATE * 220.9), rel=1e-4)
    # the metric is the peak, which the loop's step response overshoots on its way in
    assert r.metrics["gyro.rate_error_peak"][0] == pytest.approx(np.abs(r.histories.w[0]).max(), rel=1e-3)
    assert r.metrics["gyro.rate_error_peak"][0] > abs(drift)


def test_schuler_period_position_error_is_that_of_the_kept_tilt():
    """A constant tilt phi gives S = R phi (1 - cos W t): 2 R phi at half a Schuler period."""
    g = gyro_spec("OG3", tuned=True, x_c=3e-6)
    R = 6_371_000.0
    half = np.pi / np.sqrt(G0 / R)
    r = run_one(closed(g, [{"until": half, "a_z": G0}], step=1.0), histories=False)
    phi = abs(step_error(g, G0, default_servo_bandwidth(g.spin_rate)))
    assert r.metrics["ins.position_error_peak"][0] == pytest.approx(2 * R * phi, rel=2e-3)
    ro = run_one(profile(g, [{"until": half, "a_z": G0}], step=1.0, platform_loop="open"), histories=False)
    assert ro.metrics["ins.position_error_peak"][0] < 0.05 * r.metrics["ins.position_error_peak"][0]


def ode(prof):
    return dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["og3-step", "og1-detuned", "og2-rate-ramp", "og3-vibration", "og1-steady",
                                  "og3-schuler"])
def test_ode_tier_judges_the_closed_loop(case):
    """The two tiers agree with the servo in the loop, as they do open loop (TIER_RTOL plus
    the ripple floor, tiers.judge, the run's own rule), on every metric."""
    if case == "og3-step":
        prof = closed(gyro_spec("OG3", tuned=True, x_c=3e-6, z_c=0.3e-6),
                      [{"until": 0.5, "a_z": 0.0}, {"until": 3.0, "a_z": G0, "a_x": 0.5 * G0}])
    elif case == "og1-detuned":
        prof = closed(gyro_spec("OG1", x_c=3e-6), [{"until": 3.0, "a_z": 4 * G0}], beta=3.0)
    elif case == "og2-rate-ramp":
        prof = closed(gyro_spec("OG2", mode="rate", x_c=3e-6, z_c=0.5e-6),
                      [{"until": 1.0, "a_z": G0}, {"until": 3.0, "a_z": 2 * G0, "a_y": 0.3 * G0, "ramp": 0.7}])
    elif case == "og3-vibration":
        prof = closed(gyro_spec("OG3", tuned=True, x_c=3e-6, z_c=0.3e-6), [{"until": 2.0, "a_z": G0}],
                      vibration=[{"axis": "z", "amplitude": 0.3 * G0, "frequency": 221.5},
                                 {"axis": "x", "amplitude": 0.2 * G0, "frequency": 3.0}])
    elif case == "og3-schuler":  # a whole Schuler period, where the final position nearly cancels
        prof = closed(gyro_spec("OG3", x_c=3e-6), [{"until": 2 * np.pi / np.sqrt(G0 / 6_371_000.0), "a_z": G0}],
                      step=1.0)
    else:
        prof = closed(gyro_spec("OG1", x_c=3e-6, z_c=0.3e-6), [{"until": 1.0, "a_z": G0, "a_y": 0.2 * G0},
                                                               {"until": 3.0, "a_z": 4 * G0}], start="steady")
    r = simulate(ode(prof), SampleSet(index=np.arange(1), values={}))
    for name, v in r.agreement.items():
        assert v[0] <= 1.0, (name, v[0])
    assert r.metrics[next(iter(r.metrics))][0] > 0


def test_servo_too_fast_for_the_demodulator_is_refused():
    g = gyro_spec("OG3", tuned=True, x_c=3e-6)
    with pytest.raises(ProfileError, match="unstable at 20 rad/s"):
        run_one(closed(g, [{"until": 1.0, "a_z": G0}], beta=20.0))


def test_default_servo_keeps_a_60_degree_margin():
    """beta tau_d = pi / 6 at the default, tau_d the low-pass's group delay (about 19 / omega):
    the loop's phase at crossover, -90 deg - beta tau_d, is 60 deg from -180 deg."""
    b = default_servo_bandwidth(220.9)
    assert b == pytest.approx(220.9 / 36.4, rel=2e-3)
    g = gyro_spec("OG3", tuned=True)
    assert servo_bandwidth(closed(g, [{"until": 1.0}])) == pytest.approx(b)
    # still stable at twice the default (margin about 30 deg), unstable at 3.4 times it (below 0)
    run_one(closed(g, [{"until": 0.1, "a_z": G0}], beta=2 * b))
    with pytest.raises(ProfileError):
        run_one(closed(g, [{"until": 0.1, "a_z": G0}], beta=3.4 * b))


def test_a_sample_whose_loop_is_unstable_stops_the_run_with_exit_2_and_writes_nothing(tmp_path):
    """The nominal loop passes the profile check; a dispersed spin rate takes some samples'
    loops past their limit: the run says which sample, exits 2, and leaves no results folder."""
    from click.testing import CliRunner

    from oscbudget.cli import cli

    prof = tmp_path / "p.yaml"
    prof.write_text("name: dispersed spin\ngyro:\n  preset: OG3\n  spin_rate: {dist: uniform, low: 150 rad/s, "
                    "high: 300 rad/s}\nmotion:\n  duration: 2 s\n  segments: [{until: 2 s, a_z: 1 g}]\n"
                    "ins:\n  servo_bandwidth: 15 rad/s\nrun: {samples: 64}\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["run", str(prof), "-o", str(out), "--no-report"])
    assert r.exit_code == 2, r.output
    assert "ins.servo_bandwidth" in r.output and "unstable at 15 rad/s" in r.output and "Traceback" not in r.output
    assert not out.exists()


@pytest.mark.parametrize("axis", ["x", "y"])
def test_conventional_contrast_precesses_90_degrees_from_its_torque(axis):
    """The wheel gyro of the contrast: its pendulosity m z_c under a force across the spin axis
    has the torque T = -m z_c Z x f and precesses about the force's own axis (T = omega_p x H);
    the servoed oscillogyro with the same z_c, from eq. (2) through its loop, drifts the same
    way, times the loop's follow fraction F: two derivations, one axis and sign."""
    g = gyro_spec("OG3", mode="rate", tuned=True, x_c=0.0, z_c=0.5e-6)
    c = constants(g)
    seg = {"until": 4.0, "a_z": G0, f"a_{axis}": 0.3 * G0}
    r = run_one(closed(g, [seg], beta=6.0))
    d = g.mass * g.z_c * 0.3 * G0 / c.H
    # the wheel: about +X for f_X, about +Y for f_Y (W = X - i Y)
    want = d if axis == "x" else -1j * d
    assert r.conventional.w[0, -1] == pytest.approx(want, rel=1e-12)
    assert r.histories.w[0, -1] == pytest.approx(want * follow(c, 6.0), rel=1e-5)
    # the single-axis platform is about Y: it sees the f_Y case only
    seen = r.metrics["conventional.tilt_peak"][0]
    assert (seen > 0.9 * d * 4.0) if axis == "y" else (seen < 1e-6 * d * 4.0)


def test_a_radial_offset_on_a_wheel_gives_no_drift():
    """x_c on a wheel is a rotating unbalance: under any force, and under axial vibration, the
    contrast's drift is zero, while the oscillogyro's bar takes m x_c a_z through its hinge."""
    g = gyro_spec("OG3", tuned=True, x_c=3e-6, z_c=0.0)
    r = run_one(closed(g, [{"until": 2.0, "a_z": 4 * G0, "a_x": G0}],
                       vibration=[{"axis": "z", "amplitude": 0.5 * G0, "frequency": 221.0}]))
    assert r.metrics["conventional.drift_peak"][0] == 0.0
    assert r.metrics["gyro.angle_error_peak"][0] > 1e-6


def test_a_servo_far_slower_than_the_damping_keeps_almost_nothing_and_the_tiers_still_agree():
    """beta = 1e-6 rad/s against zeta p = 0.04 1/s and OG1's beat: F -> beta_c G_r / G_d, 4e-8
    of the open loop's error; the ODE tier agrees with the analytic tier on it."""
    g = gyro_spec("OG1", x_c=3e-6)
    c = constants(g)
    prof = closed(g, [{"until": 20.0, "a_z": G0}], beta=1e-6, step=0.1)
    r = simulate(ode(prof), SampleSet(index=np.arange(1), values={}))
    assert abs(follow(c, 1e-6)) == pytest.approx(3.7e-8, rel=0.05)
    for name, v in r.agreement.items():
        assert v[0] <= 1.0, (name, v[0])
