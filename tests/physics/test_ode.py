"""The ODE tier: its integrator, against a tight adaptive solution, against the analytic tier
in the linear regime, and the nonlinear effects the analytic tier leaves out."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numba
import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, harmonic_balance_error, ode_reference, profile, run_one

from oscbudget.config import load_profile
from oscbudget.config.schema import Dist, MotionSpec, MotionTable, ServoSpec
from oscbudget.engine.gyro_ode import small_angle_trig
from oscbudget.engine.ode import LANES, RK_A, RK_B, RK_C
from oscbudget.gyro import loop
from oscbudget.gyro.demod import DROP
from oscbudget.gyro.params import rate_gain
from oscbudget.montecarlo.run import simulate
from oscbudget.montecarlo.tiers import servo
from oscbudget.sampling import SampleSet, draw

ROOT = Path(__file__).resolve().parents[2]


def ode(prof):
    return dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="ode"))


def turning(g, duration, *, step, start, a_z=0.0, rate_x=0.0, rate_y=0.0):
    """The ODE tier's profile for a steady case turn (a two-row CSV table)."""
    t = np.array([0.0, duration])
    table = MotionTable(path="<test>", t=t, a_x=np.zeros(2), a_y=np.zeros(2), a_z=np.full(2, a_z),
                        rate_x=np.full(2, rate_x), rate_y=np.full(2, rate_y), has_rates=True)
    prof = profile(g, [{"until": duration}], step=step)
    return ode(dataclasses.replace(prof, motion=MotionSpec(duration=duration, start=start, segments=None,
                                                           table=table, vibration=())))


def first_metric(res):
    return res.metrics["gyro.angle_error_peak" if "gyro.angle_error_peak" in res.metrics else "gyro.rate_error_peak"]


def test_the_tableau_is_eighth_order_and_the_series_exact():
    # order conditions of the quadrature, sum b c^k = 1/(k+1) for k < 8 (1e-13), and row sums
    # of A equal to c: what the tableau read from scipy must satisfy
    for k in range(8):
        assert np.sum(RK_B * RK_C**k) == pytest.approx(1 / (k + 1), rel=1e-13, abs=1e-14)
    assert np.allclose(RK_A.sum(axis=1), RK_C, atol=1e-14)
    # the sin/cos series against the library to 1e-16 over its range (|theta| <= 0.25)
    x = np.linspace(-0.25, 0.25, 2001)
    s, c = small_angle_trig(x)
    assert np.max(np.abs(s - np.sin(x))) <= 1e-16 and np.max(np.abs(c - np.cos(x))) <= 2.3e-16


@pytest.mark.slow
@pytest.mark.parametrize("preset,mode", [("OG1", "displacement"), ("OG3", "rate")])
def test_matches_a_tight_adaptive_solution(preset, mode):
    # (a) steps of 1 g -> 4 g with lateral force, z_c and axial vibration near omega, from rest.
    # Tolerance: 1e-6 of the peak for the indicated error; 5e-6 for the position error, whose
    # input the kernel integrates by a cubic Hermite interpolant (4th order; the low-pass's
    # settling after each step, at |s_k| h ~ 0.45, is where it loses: 2.2e-6 seen for OG1)
    g = gyro_spec(preset, mode, z_c=0.4e-6, damping_ratio=5e-3)
    segs = [{"until": 0.4, "a_z": G0, "a_x": 0.5 * G0}, {"until": 1.5, "a_z": 4 * G0, "a_y": -G0}]
    vib = [{"axis": "z", "amplitude": 0.2 * G0, "frequency": 1.02 * g.spin_rate, "phase": 0.3}]
    res = run_one(ode(profile(g, segs, vibration=vib, step=0.01)))
    t = res.histories.t
    W, S = ode_reference(g, segs, 1.5, t, vib, rate_mode=mode == "rate")
    assert np.max(np.abs(res.histories.w[0] - W)) <= 1e-6 * np.max(np.abs(W))
    assert np.max(np.abs(res.histories.position[0] - S)) <= 5e-6 * np.max(np.abs(S))


@pytest.mark.slow
def test_matches_a_tight_adaptive_solution_with_the_platform_loop_closed():
    # the servoed platform: the case turns at the servo's W, which the kernel takes at every
    # stage from the low-pass modes' sums (_stage_modes), against scipy's DOP853 on the same
    # system written out from docs/equations.md (helpers.ode_reference with kappa). Steps of
    # 1 g -> 4 g with lateral force and z_c, from rest (OG1 beats at -26 rad/s under the servo).
    # At the default step (1.3 rad) the drift's error is 5.7e-7 of its peak (bound 1e-6); at
    # 0.6 rad 2.3e-9 (bound 1e-8): the 250-fold drop of an 8th-order method's truncation error
    # for a step 2.2 times shorter, so what is left is the kernel's step, not the oracle's
    g = gyro_spec("OG1", z_c=0.4e-6, damping_ratio=5e-3)
    segs = [{"until": 0.4, "a_z": G0, "a_x": 0.5 * G0}, {"until": 1.5, "a_z": 4 * G0, "a_y": -G0}]
    prof = ode(profile(g, segs, step=0.01, platform_loop="closed", servo=ServoSpec(kind="proportional")))
    kappa = complex(loop.loop_modes(constants(g, 1), servo(prof)).kappa[0])
    for step_phase, bound in ((None, 1e-6), (0.6, 1e-8)):
        run = dataclasses.replace(prof.run, step_phase=step_phase) if step_phase else prof.run
        res = run_one(dataclasses.replace(prof, run=run))
        W, _ = ode_reference(g, segs, 1.5, res.histories.t, kappa=kappa)
        assert np.max(np.abs(res.histories.w[0] - W)) <= bound * np.max(np.abs(W)), step_phase


def test_matches_a_tight_adaptive_solution_with_the_type_2_servo():
    # the type-2 servo (the default): its states (W, int e) integrated by the kernel's explicit
    # stages in the case frame, against scipy's DOP853 on the system written out from
    # docs/equations.md (helpers.ode_reference with servo), a gimbal torque on too. The
    # servo's integral gain comes from the static gain's closed form e^{i Delta tau_d} G_r / G_d,
    # not gyro.loop.static_gain's solve. The same case as above; bound 1e-6 of the peak.
    g = gyro_spec("OG1", z_c=0.4e-6, damping_ratio=5e-3)
    segs = [{"until": 0.4, "a_z": G0, "a_x": 0.5 * G0}, {"until": 1.5, "a_z": 4 * G0, "a_y": -G0}]
    torque = 2e-6 - 1e-6j  # T_X - i T_Y [N m]
    prof = ode(profile(g, segs, step=0.01, platform_loop="closed",
                       servo=ServoSpec(torque_x=torque.real, torque_y=-torque.imag, inertia=0.02)))
    sv = servo(prof)
    c = constants(g, 1)
    pick = complex(loop.servo_gain(c, 1.0)[0] / c.gain_d[0])
    p0 = pick * complex(rate_gain(c.K, c.omega, c.lam, c.b)[0])
    ref = {"beta": sv.bandwidth, "w_m": sv.motor_corner, "pick": pick, "torque": torque / 0.02,
           "k_i": sv.integral_corner * (1 / p0 + sv.bandwidth)}
    res = run_one(prof)
    W, _ = ode_reference(g, segs, 1.5, res.histories.t, servo=ref)
    assert np.max(np.abs(res.histories.w[0] - W)) <= 1e-6 * np.max(np.abs(W))


CASES = {
    "tuned displacement": (gyro_spec("OG3", "displacement", tuned=True), [{"until": 1.0, "a_z": G0},
                                                                         {"until": 20.0, "a_z": 4 * G0}], "rest"),
    "detuned displacement": (gyro_spec("OG1"), [{"until": 1.0, "a_z": G0}, {"until": 20.0, "a_z": 4 * G0, "ramp": 0.2}],
                             "steady"),
    "detuned rate": (gyro_spec("OG2", "rate"), [{"until": 1.0, "a_z": G0}, {"until": 20.0, "a_z": 4 * G0}], "steady"),
    "z_c lateral drift": (gyro_spec("OG3", "rate", tuned=True, z_c=1e-6),
                          [{"until": 2.0, "a_z": G0, "a_x": G0}, {"until": 20.0, "a_z": G0, "a_y": 2 * G0}], "steady"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_agrees_with_the_analytic_tier_in_the_linear_regime(case):
    # (b) the same samples through both tiers, judged by the run's own rule (tiers.TIER_RTOL:
    # 2e-3 of each metric, plus the bound on the ripple the analytic tier leaves out of its
    # reading for the gyro and tilt peaks). The run reports the comparison; here it must hold,
    # and the indicated error's history must agree to 1e-3 of its peak plus that ripple.
    g, segs, start = CASES[case]
    prof = profile(g, segs, start=start, step=0.05)
    a = run_one(prof)
    o = run_one(ode(prof))
    assert o.agreement is not None and a.agreement is None
    for name, ratio in o.agreement.items():
        assert ratio[0] <= 1.0, name
    w_a, w_o = a.histories.w[0], o.histories.w[0]
    c = constants(g)
    ripple = 2 * DROP * g.mass * g.x_c * 4 * G0 / (g.B * c.p**2) / abs(c.gain)
    assert np.max(np.abs(w_a - w_o)) <= 1e-3 * np.max(np.abs(w_a)) + ripple
    # a disagreement shows: the same comparison against a gyro with 1 % more x_c fails
    off = run_one(ode(profile(dataclasses.replace(g, x_c=1.01 * g.x_c, z_c=1.01 * g.z_c), segs, start=start,
                              step=0.05)))
    assert abs(first_metric(off)[0] - first_metric(a)[0]) > 2e-3 * first_metric(a)[0]


def test_agrees_with_the_analytic_tier_under_axial_vibration_near_omega():
    # (b) the rectification of axial vibration through x_c (tuned rate gyro, nu = omega + 2 zeta p)
    g = gyro_spec("OG3", "rate", tuned=True)
    c = constants(g)
    vib = [{"axis": "z", "amplitude": 0.5 * G0, "frequency": g.spin_rate + 2 * g.damping_ratio * c.p, "phase": 0.3}]
    o = run_one(ode(profile(g, [{"until": 5.0, "a_z": G0}], start="steady", step=0.05, vibration=vib)))
    for name, ratio in o.agreement.items():
        assert ratio[0] <= 1.0, name


def _beat(t, w, after, steady_part=False):
    """Rotation rate [rad/s] of the indicated error's transient after `after` seconds: the
    phase slope of W, or of dW/dt where W also holds a steady part."""
    if steady_part:
        w = np.diff(w) / np.diff(t)
        t = 0.5 * (t[1:] + t[:-1])
    keep = t > after
    return np.polyfit(t[keep], np.unwrap(np.angle(w[keep])), 1)[0]


@pytest.mark.parametrize("theta_s", [0.05, 0.2])
def test_large_deflection_softens_the_bar(theta_s):
    # (c) a static deflection theta_s large enough for sin(theta) cos(theta) to matter: the
    # transient beats at p_eff - omega, p_eff^2 = [k + (C - A) w^2 cos 2 theta_s
    # + m x_c a sin theta_s] / B (small oscillation about the equilibrium
    # k theta + (C - A) w^2 sin theta cos theta = m x_c a cos theta), not at p - omega.
    # From a steady start at 0.95 a, a 5 % step: the transient's own amplitude (5 % of theta_s)
    # adds to the shift only at second order. Tolerance 1 % of the shift.
    g = gyro_spec("OG1", damping_ratio=1e-3)
    c = constants(g)
    CmA, w = g.C - g.A, g.spin_rate

    def residual(th, a):
        return g.stiffness * th + CmA * w**2 * np.sin(th) * np.cos(th) - g.mass * g.x_c * a * np.cos(th)

    a = theta_s * g.B * c.p**2 / (g.mass * g.x_c)  # about theta_s
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if residual(mid, a) < 0 else (lo, mid)
    th_s = 0.5 * (lo + hi)
    p_eff = np.sqrt((g.stiffness + CmA * w**2 * np.cos(2 * th_s) + g.mass * g.x_c * a * np.sin(th_s)) / g.B)
    zeta_eff = g.damping_ratio * c.p / p_eff
    beat_nl = p_eff * np.sqrt(1 - zeta_eff**2) - w
    beat_lin = c.p * np.sqrt(1 - g.damping_ratio**2) - w
    res = run_one(ode(profile(g, [{"until": 0.5, "a_z": 0.95 * a}, {"until": 3.0, "a_z": a}], step=0.002,
                              start="steady")))
    got = _beat(res.histories.t, res.histories.w[0], 0.8)
    assert abs(beat_nl - beat_lin) > 0.01 * abs(beat_lin)  # the effect is there to be seen
    assert got == pytest.approx(beat_nl, abs=0.01 * abs(beat_nl - beat_lin))


def test_fast_turn_stiffens_the_bar_through_omega_1_squared():
    # (c) a steady turn Omega about X, Omega_1 = Omega cos(psi). Two (C - A) turn terms of eq. (2)
    # change the stiffness the transient sees, on average over the spin:
    #   (C - A)(w^2 - Omega_1^2) sin(theta) cos(theta)  ->  -(C - A) Omega^2 / (2B)
    #   (C - A) cos(2 theta) w Omega_1, linearised about the turn's own swing a cos(psi)
    #                                                   ->  +2 (C - A) a w Omega / B
    # so the transient beats at p_eff - omega with p_eff^2 = p^2 plus both. A bar with
    # C - A = -0.99 B and B + C - A = 0.01 B feels the turn strongly but swings little (the
    # gyroscopic forcing scales with B + C - A), keeping the Duffing term out of the way.
    # Tolerance 2 % of the shift (the 2 omega parts act at second order).
    B = 69.76e-6
    w = 438.57
    A, C = 2 * B, 1.01 * B
    k = B * (412.7**2) - (C - A) * w**2  # p = 412.7 rad/s, detuned like OG1
    g = gyro_spec("OG1", "rate", A=A, B=B, C=C, stiffness=k)
    c = constants(g)
    Om = 20.0
    a = (g.B + g.C - g.A) * w * Om / (g.B * (c.p**2 - w**2))  # the swing at omega (damping: O(zeta))
    p_eff = np.sqrt(c.p**2 - (g.C - g.A) * Om**2 / (2 * g.B) + 2 * (g.C - g.A) * a * w * Om / g.B)
    z_eff = g.damping_ratio * c.p / p_eff
    beat_nl = p_eff * np.sqrt(1 - z_eff**2) - w
    beat_lin = c.p * np.sqrt(1 - g.damping_ratio**2) - w
    prof = turning(g, 3.0, step=0.002, start="rest", a_z=G0, rate_x=Om)
    res = run_one(prof)
    got = _beat(res.histories.t, res.histories.w[0], 0.5, steady_part=True)
    assert abs(beat_nl - beat_lin) > 0.1
    assert got == pytest.approx(beat_nl, abs=0.02 * abs(beat_nl - beat_lin))
    with pytest.raises(ValueError, match="ODE tier only"):  # the analytic tier takes no turn rates
        run_one(dataclasses.replace(prof, run=dataclasses.replace(prof.run, model="analytic")))


def test_rate_gyro_scale_factor_saturates_as_harmonic_balance_predicts():
    # (c) a tuned rate gyro in a steady 0.01 rad/s turn swings its bar by 0.028 rad: the
    # softening (C - A) w^2 (sin theta cos theta - theta) ~ -(C - A) w^2 theta_a^2 theta / 2 (first
    # harmonic) detunes the resonance and the reading turns: its error is 8.5 % of the rate,
    # nearly all across the axis. Harmonic balance (iterated to a fixed point) predicts it;
    # tolerance 1 % of the error. An engineer budgets the two parts apart (IEEE Std 813's
    # model, per axis): the scale factor, the reading on the turn's axis over the rate, 0.9926
    # (0.74 % short), and the cross-axis coupling, the reading about X per unit rate about Y,
    # -0.085: the output turns by 4.9 deg while its magnitude falls only 0.38 %.
    g = gyro_spec("OG3", "rate", tuned=True)
    Om = 0.01
    W = -1j * Om  # a turn about Y
    err = harmonic_balance_error(g, Om)
    got = run_one(turning(g, 30.0, step=1.0, start="steady", rate_y=Om)).histories.w[0, -1]  # settled: 30 s is 8.6 time constants
    assert abs(err) > 0.05 * Om
    assert abs(got - err) <= 0.01 * abs(err)
    reading = (W + got) / W  # (Y + i X) / Omega: on the turn's axis and across it
    hb = (W + err) / W  # the same from harmonic balance
    assert reading.real == pytest.approx(0.9926, abs=2e-4)  # scale factor 0.74 % short
    assert reading.imag == pytest.approx(-0.0849, abs=5e-4)  # cross-axis coupling
    assert reading.real == pytest.approx(hb.real, abs=1e-3) and reading.imag == pytest.approx(hb.imag, abs=1e-3)
    assert np.degrees(np.angle(reading)) == pytest.approx(-4.89, abs=0.02)  # the output's rotation
    assert abs(reading) == pytest.approx(0.9962, abs=2e-4)  # its magnitude


def test_steady_rate_is_read_at_its_calibrated_scale_factor():
    # a rate gyro in a slow steady turn (1e-4 rad/s, 20 deg/h) reads it at its calibrated
    # scale factor: the indicated error (reading less the true rate) stays below 1e-4 of it
    # (the softening, which grows as the rate squared, is 1e-5 here)
    g = gyro_spec("OG3", "rate", tuned=True)
    Om = 1e-4
    res = run_one(turning(g, 8.0, step=0.1, start="steady", rate_y=Om))
    assert np.max(np.abs(res.histories.w[0])) <= 1e-4 * Om


@pytest.mark.parametrize("loop", ["closed", "open"])
def test_a_sample_gives_the_same_numbers_whatever_block_it_runs_in(tmp_path, loop):
    # reproducibility: every sample's arithmetic is its own (no quantity is shared across the
    # samples integrated in lockstep), so a sample run in a whole block of LANES, in the part
    # block after it, in a block of 8 or alone gives bit-identical metrics. The step's time is
    # dispersed, so the lanes' steps differ after it. The open loop takes the one-pass stages
    # (_stage_point), the servoed platform the stages with the modes
    n = LANES + 6
    text = (ROOT / "profiles" / "og1-step.yaml").read_text()
    text = text.replace("duration: 600 s", "duration: 15 s").replace(
        "- {until: 10 s, a_z: 1 g}", "- {until: {dist: uniform, low: 5 s, high: 9 s}, a_z: 1 g}").replace(
        "- {until: 60 s, a_z: 4 g}\n    - {until: 600 s, a_z: 1 g}", "- {until: 15 s, a_z: 4 g, ramp: 0.5 s}")
    (tmp_path / "p.yaml").write_text(text)
    prof = load_profile(tmp_path / "p.yaml")
    assert len(prof.motion.segments) == 2
    prof = dataclasses.replace(prof, ins=dataclasses.replace(prof.ins, platform_loop=loop),
                               run=dataclasses.replace(prof.run, model="ode", samples=n))
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # one thread: the whole run's first block holds LANES samples
    try:
        whole = simulate(prof, draw(prof, 0, n)).metrics
    finally:
        numba.set_num_threads(threads)
    for start, stop in ((0, 1), (5, 13), (LANES - 3, n)):
        part = simulate(prof, draw(prof, start, stop)).metrics
        for k, v in part.items():
            assert np.array_equal(v, whole[k][start:stop]), k


def test_a_large_angle_neighbour_does_not_change_a_samples_numbers():
    # one sample swung to 0.2 rad takes the library's sin and cos; its block-mates keep the
    # series, bit for bit the same as when they run without it
    g = dataclasses.replace(gyro_spec("OG1"), x_c=Dist("uniform", {"low": 0.0, "high": 1.0}, "gyro.x_c", 1))
    c = constants(gyro_spec("OG1"))
    big = 0.2 * g.B * c.p**2 / (g.mass * 4 * G0)
    prof = ode(profile(g, [{"until": 0.5, "a_z": G0}, {"until": 2.0, "a_z": 4 * G0}], step=0.1))
    xc = np.array([3e-6, big, 2e-6, 4e-6])
    both = simulate(prof, SampleSet(index=np.arange(4), values={"gyro.x_c": xc})).metrics
    alone = simulate(prof, SampleSet(index=np.array([0, 2, 3]), values={"gyro.x_c": xc[[0, 2, 3]]})).metrics
    for k, v in alone.items():
        assert np.array_equal(v, both[k][[0, 2, 3]]), k
    assert both["gyro.angle_error_peak"][1] > 1e3 * both["gyro.angle_error_peak"][0]
