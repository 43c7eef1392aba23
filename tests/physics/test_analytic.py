"""The analytic tier against closed forms and an independent numerical solution."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import G0, constants, gyro_spec, profile, run_one, step_reading, through_filter
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from scipy.integrate import solve_ivp

from oscbudget.gyro.demod import DROP, filter_modes
from oscbudget.gyro.params import LN20


def eq6_envelope(g, a, t):
    """The seed's eq. (6) for a step a_z = a from rest, demodulated: the component of
    -theta_i e^{-zeta p t} cos(p_d t - alpha) near the carrier is -theta_i e^{-i alpha} e^{mu t}."""
    c = constants(g)
    z = g.damping_ratio
    theta_i = g.mass * g.x_c * a / (g.B * c.p**2) / np.sqrt(1 - z * z)
    alpha = np.arctan(z / np.sqrt(1 - z * z))
    return -theta_i * np.exp(-1j * alpha) * np.exp(c.mu * t)


@pytest.mark.parametrize("preset,tuned", [("OG3", True), ("OG1", False), ("OG2", False)])
@pytest.mark.parametrize("mode", ["displacement", "rate"])
def test_step_response_is_the_seeds_eq6(preset, tuned, mode):
    # a_z step from rest: the closed-form reading (helpers.step_reading: eq. 6 through the
    # demodulator's low-pass) to 1e-9 of the peak, both sides being closed forms. Once the
    # low-pass has settled only the carrier term is left: eq. (6)'s envelope times H(mu).
    g = gyro_spec(preset, mode, tuned=tuned)
    res = run_one(profile(g, [{"until": 20.0, "a_z": 4 * G0}], step=0.05))
    c = constants(g)
    t = res.histories.t
    expected = step_reading(g, 4 * G0, t)
    got = res.histories.w[0]
    assert np.max(np.abs(got - expected)) <= 1e-9 * np.max(np.abs(expected))
    late = t > 1.0
    carrier = through_filter(eq6_envelope(g, 4 * G0, 0.0), c.mu, t[late], g.spin_rate) / c.gain
    assert np.max(np.abs(got[late] - carrier)) <= 1e-9 * np.max(np.abs(expected))


def test_tuned_error_stays_on_the_turn_axis_and_detuned_error_turns_at_p_d_minus_omega():
    tuned = gyro_spec("OG3", tuned=True)
    res = run_one(profile(tuned, [{"until": 100.0, "a_z": G0}], step=0.1))
    w = res.histories.w[0, res.histories.t > 0.5]  # once the low-pass has settled
    # about Y (W = X - iY) but for the phase alpha = atan(zeta / sqrt(1 - zeta^2)) of eq. (6)
    assert np.max(np.abs(w.real)) <= 1.01 * tuned.damping_ratio * np.max(np.abs(w))
    detuned = gyro_spec("OG1")
    res = run_one(profile(detuned, [{"until": 2.0, "a_z": G0}], step=0.001))
    settled = res.histories.t > 0.5  # the demodulator's low-pass has settled (its modes decay by e^-30)
    phase = np.unwrap(np.angle(res.histories.w[0, settled]))
    rate = np.polyfit(res.histories.t[settled], phase, 1)[0]
    c = constants(detuned)
    beat = c.p * np.sqrt(1 - detuned.damping_ratio**2) - detuned.spin_rate
    assert rate == pytest.approx(beat, rel=1e-9)
    assert abs(beat) > 20  # OG1 really is detuned: -25.9 rad/s


def test_decay_time_is_eq12_with_p():
    # once the low-pass has settled the envelope decays as e^{-zeta p t} (log slope, 1e-9), so it
    # falls to 5 % of its start in ln(20)/(zeta p); the metric is that closed form
    g = gyro_spec("OG1", damping_ratio=1e-3)
    res = run_one(profile(g, [{"until": 20.0, "a_z": G0}], step=0.01))
    settled = res.histories.t > 0.5
    slope = np.polyfit(res.histories.t[settled], np.log(np.abs(res.histories.w[0, settled])), 1)[0]
    c = constants(g)
    assert -slope == pytest.approx(1e-3 * c.p, rel=1e-9)
    assert res.metrics["gyro.decay_time"][0] == pytest.approx(LN20 / (1e-3 * c.p), rel=1e-12)
    assert LN20 / (1e-3 * c.p) > 1.05 * LN20 / (1e-3 * g.spin_rate)  # the seed's omega is 6 % off


@settings(max_examples=20, deadline=None)
@given(sx=st.floats(0.1, 10.0), sa=st.floats(0.1, 10.0))
def test_error_is_linear_in_x_c_and_a_z(sx, sa):
    # property: every oscillogyro metric scales with x_c * a_z (1e-9 relative)
    g0 = gyro_spec("OG1", x_c=3e-6)
    g1 = gyro_spec("OG1", x_c=3e-6 * sx)
    segs = [{"until": 5.0, "a_z": G0}, {"until": 30.0, "a_z": 4 * G0, "ramp": 0.3}]
    m0 = run_one(profile(g0, [dict(s, a_z=s["a_z"]) for s in segs], step=0.5), histories=False).metrics
    m1 = run_one(profile(g1, [dict(s, a_z=s["a_z"] * sa) for s in segs], step=0.5), histories=False).metrics
    for k in ("gyro.angle_error_peak", "ins.position_error_final"):
        assert m1[k][0] == pytest.approx(m0[k][0] * sx * sa, rel=1e-9)
    assert m1["ins.position_error_peak"][0] == pytest.approx(m0["ins.position_error_peak"][0] * sx * sa, rel=2e-3)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_z_c_gives_the_lateral_g_drift_m_zc_a_over_H(axis):
    # tuned rate gyro, steady start, 1 g lateral: drift -m z_c a / H_eff about the same axis
    # (the classic DTG unbalance drift); exact to O(zeta) = 1.3e-3, tolerance 2e-3
    g = gyro_spec("OG3", "rate", tuned=True, z_c=1e-6)
    res = run_one(profile(g, [{"until": 10.0, f"a_{axis}": G0}], start="steady", step=1.0))
    w = res.histories.w[0]
    H = (g.B + g.C - g.A) * g.spin_rate
    drift = -g.mass * 1e-6 * G0 / H
    rate_x, rate_y = w.real, -w.imag
    got, other = (rate_x, rate_y) if axis == "x" else (rate_y, rate_x)
    assert np.allclose(got, drift, rtol=2e-3)
    assert np.max(np.abs(other)) <= 2e-3 * abs(drift)


def test_lateral_steady_state_matches_a_numerical_solution():
    # independent check: integrate theta'' + 2 zeta p theta' + p^2 theta = -m z_c a_x cos(wt)/B
    # with DOP853 to steady state, fit theta = Re(Theta e^{iwt}), compare Theta (1e-6 relative)
    g = gyro_spec("OG1", "rate", z_c=1e-6, damping_ratio=0.02)
    c = constants(g)
    res = run_one(profile(g, [{"until": 1.0, "a_x": G0}], start="steady", step=0.5))
    theta_model = res.histories.w[0, 0] * c.gain
    w, p, z = g.spin_rate, c.p, g.damping_ratio
    f = -g.mass * 1e-6 * G0 / g.B

    def rhs(t, y):
        return [y[1], f * np.cos(w * t) - 2 * z * p * y[1] - p * p * y[0]]

    t_end = 40 / (z * p)
    t_fit = np.linspace(t_end - 10 * 2 * np.pi / w, t_end, 2001)
    sol = solve_ivp(rhs, (0, t_end), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-18, t_eval=t_fit)
    design = np.column_stack([np.cos(w * t_fit), -np.sin(w * t_fit)])
    (re, im), *_ = np.linalg.lstsq(design, sol.y[0], rcond=None)
    assert theta_model == pytest.approx(re + 1j * im, rel=1e-6)


def _demodulate(t, theta, w):
    """The instrument's demodulation of a sampled pick-off (uniform grid t, from rest):
    2 theta e^{-iwt} through the low-pass of gyro.demod, by scipy's lsim."""
    poles, res = filter_modes(np.array([w]))
    num, den = signal.invres(res[0], poles[0], [])
    u = 2 * theta * np.exp(-1j * w * t)
    sys = signal.lti(np.real(num), np.real(den))
    return signal.lsim(sys, u.real, t)[1] + 1j * signal.lsim(sys, u.imag, t)[1]


@pytest.mark.slow
@pytest.mark.parametrize("preset,tuned", [("OG3", True), ("OG1", False)])
def test_segments_ramps_lateral_and_vibration_against_a_numerical_solution(preset, tuned):
    # everything at once from rest: a_z step and ramp, lateral force, axial vibration near w.
    # Oracle: DOP853 on the linear equation, demodulated by scipy's lsim through the same
    # low-pass. Tolerance 2e-4 of the peak, the size of the components the analytic tier
    # leaves out of its output (DROP); seen: 5.5e-5. A book-keeping error would be of order 1
    # (leaving their settling out of the filter state gave 1e-2).
    g = gyro_spec(preset, "displacement", tuned=tuned, z_c=0.5e-6, damping_ratio=0.01)
    c = constants(g)
    w = g.spin_rate
    vib = [{"axis": "z", "amplitude": 0.3 * G0, "frequency": w * 1.01, "phase": 0.4}]
    segs = [{"until": 0.3, "a_z": G0, "a_x": 0.5 * G0}, {"until": 0.8, "a_z": 3 * G0, "a_y": -G0, "ramp": 0.1},
            {"until": 1.5, "a_z": 2 * G0}]
    T = 2 * np.pi / w
    dt = T / 64
    res = run_one(profile(g, segs, vibration=vib, step=dt))
    grid = np.abs(np.diff(res.histories.t) - dt) < 1e-12 * dt  # the output grid; the end is appended
    t = res.histories.t[:grid.size + 1][np.r_[True, grid]]
    model = res.histories.w[0, :t.size] * c.gain

    def rhs(tt, y):
        az = np.where(tt < 0.3, G0, np.where(tt < 0.4, G0 + (tt - 0.3) / 0.1 * 2 * G0, np.where(tt < 0.8, 3 * G0, 2 * G0)))
        ax = np.where(tt < 0.3, 0.5 * G0, np.where(tt < 0.4, 0.5 * G0 * (1 - (tt - 0.3) / 0.1), 0.0))
        ay = np.where(tt < 0.3, 0.0, np.where(tt < 0.4, -G0 * (tt - 0.3) / 0.1, np.where(tt < 0.8, -G0, 0.0)))
        az = az + 0.3 * G0 * np.sin(1.01 * w * tt + 0.4)
        f = (g.mass * g.x_c * az - g.mass * g.z_c * (ax * np.cos(w * tt) + ay * np.sin(w * tt))) / g.B
        return [y[1], f - 2 * g.damping_ratio * c.p * y[1] - c.p**2 * y[0]]

    sol = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-18, t_eval=t,
                    max_step=T / 20)
    num = _demodulate(t, sol.y[0], w)
    assert np.max(np.abs(num - model)) <= DROP * np.max(np.abs(model))


def test_axial_vibration_resonates_at_the_spin_rate():
    # tuned rate gyro, sine a_z at nu: steady indicated rate m x_c A / H at nu = omega
    # (rectification through x_c), falling as a Lorentzian of half-width zeta p off it
    g = gyro_spec("OG3", "rate", tuned=True)
    c = constants(g)
    H = (g.B + g.C - g.A) * g.spin_rate
    A = 0.5 * G0

    def drift(nu):
        vib = [{"axis": "z", "amplitude": A, "frequency": nu, "phase": 0.3}]
        return run_one(profile(g, [{"until": 1.0}], start="steady", step=0.5, vibration=vib),
                       histories=False).metrics["gyro.rate_error_peak"][0]

    width = g.damping_ratio * c.p
    at_res = drift(g.spin_rate)
    assert at_res == pytest.approx(g.mass * g.x_c * A / H, rel=2e-3)
    for k in (1.0, 10.0):
        assert drift(g.spin_rate + k * width) / at_res == pytest.approx(1 / np.sqrt(1 + k * k), rel=2e-2)
    assert drift(0.5 * g.spin_rate) < 1e-3 * at_res


@pytest.mark.parametrize("axis", ["x", "y"])
def test_lateral_vibration_at_twice_the_spin_rate_rectifies_through_z_c(axis):
    # tuned rate gyro, a_{x|y} = A sin(2 w t + phase): (a_x cos wt + a_y sin wt) has a component
    # of amplitude A/2 at w, so the steady drift is m z_c A / (2 H_eff) (tolerance 2e-3, O(zeta));
    # at 1.5 w the forcing sits 0.5 w off the carrier: a Lorentzian tail of about zeta p / (0.5 w)
    # (2.6e-3 here), bounded by 1e-2
    g = gyro_spec("OG3", "rate", tuned=True, x_c=0.0, z_c=1e-6)
    H = (g.B + g.C - g.A) * g.spin_rate
    A = 2 * G0

    def drift(nu):
        vib = [{"axis": axis, "amplitude": A, "frequency": nu, "phase": 0.7}]
        return run_one(profile(g, [{"until": 1.0}], start="steady", step=0.5, vibration=vib),
                       histories=False).metrics["gyro.rate_error_peak"][0]

    assert drift(2 * g.spin_rate) == pytest.approx(g.mass * 1e-6 * A / (2 * H), rel=2e-3)
    assert drift(1.5 * g.spin_rate) < 1e-2 * drift(2 * g.spin_rate)
