"""The calibrated scale factors, derived from the model, checked by simulating the turn."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import constants, gyro_spec
from scipy.integrate import solve_ivp

from oscbudget.gyro.params import displacement_gain, rate_gain


def _turn_response(g, rate, t_end, t_eval):
    """theta(t) of the linear equation under a turn about case Y at rate(t) (and its derivative),
    forcing (B + C - A) omega phi' sin(wt) - B phi'' cos(wt) over B; DOP853, tight tolerance."""
    c = constants(g)
    w, p, z, K = g.spin_rate, c.p, g.damping_ratio, c.K

    def rhs(t, y):
        r, dr = rate(t)
        f = K * w * r * np.sin(w * t) - dr * np.cos(w * t)
        return [y[1], f - 2 * z * p * y[1] - p * p * y[0], r]

    return solve_ivp(rhs, (0, t_end), [0, 0, 0], method="DOP853", rtol=1e-11, atol=1e-16,
                     t_eval=t_eval, max_step=2 * np.pi / w / 20)


def _demod(t, theta, w):
    n = int(round(2 * np.pi / w / (t[1] - t[0])))
    ker = np.ones(n) / n
    d = 2 * theta * np.exp(-1j * w * t)
    return np.convolve(np.convolve(d, ker, mode="same"), ker, mode="same")


def test_displacement_gain_is_the_slow_turn_response():
    # tuned OG3, zeta = 1e-5: turn about Y ramped smoothly in over 0.05 s. The demodulated
    # amplitude follows G_d * W with W = -i phi_Y; G_d = -i K omega / (2 p_d), magnitude
    # (B+C-A)/(2B) = 0.79 here, not the seed's 1. Tolerance 5e-3 (average leakage, decay).
    g = gyro_spec("OG3", tuned=True, damping_ratio=1e-5)
    c = constants(g)
    T = 2 * np.pi / g.spin_rate
    t = np.arange(0, 1.0, T / 64)
    r0 = 0.01

    def rate(tt):
        s = np.clip(tt / 0.05, 0, 1)
        return r0 * (3 * s * s - 2 * s**3), (r0 * 6 * (s - s * s) / 0.05 if tt < 0.05 else 0.0)

    sol = _turn_response(g, rate, 1.0, t)
    theta_env = _demod(t, sol.y[0], g.spin_rate)
    phi = sol.y[2]
    sel = (t > 0.3) & (t < 0.95)
    ratio = theta_env[sel] / (-1j * phi[sel])
    G_d = displacement_gain(c.K, g.spin_rate, c.b)
    assert np.max(np.abs(ratio - G_d)) <= 5e-3 * abs(G_d)
    assert abs(G_d) == pytest.approx((g.B + g.C - g.A) / (2 * g.B), rel=1e-6)


@pytest.mark.parametrize("preset,tuned", [("OG3", True), ("OG1", False)])
def test_rate_gain_is_the_steady_rate_response(preset, tuned):
    # steady rate about Y (zeta = 0.02 to settle quickly): fitted steady amplitude vs G_r W,
    # 1e-6 relative; tuned, G_r tends to the seed's eq. (10), -i K / (2 zeta omega)
    g = gyro_spec(preset, "rate", tuned=tuned, damping_ratio=0.02)
    c = constants(g)
    w = g.spin_rate
    r0 = 0.01
    t_end = 40 / (g.damping_ratio * c.p)
    t_fit = np.linspace(t_end - 10 * 2 * np.pi / w, t_end, 2001)
    sol = _turn_response(g, lambda tt: (r0, 0.0), t_end, t_fit)
    (re, im), *_ = np.linalg.lstsq(np.column_stack([np.cos(w * t_fit), -np.sin(w * t_fit)]), sol.y[0], rcond=None)
    G_r = rate_gain(c.K, w, c.lam, c.b)
    assert re + 1j * im == pytest.approx(G_r * (-1j * r0), rel=1e-6)
    if tuned:
        assert G_r == pytest.approx(-1j * c.K / (2 * g.damping_ratio * w), rel=3 * g.damping_ratio)
