"""The two-axis platform with Earth rate (ins.linear) against closed forms, an independently
written phi-angle model, and the engines' single-axis loop."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import G0, gyro_spec, profile
from scipy.integrate import quad_vec, solve_ivp

from oscbudget.ins.linear import EARTH_RATE, discretise, gyro_inputs, single_axis_model, two_axis_model, van_loan
from oscbudget.montecarlo.run import simulate
from oscbudget.navigation.flight import fly_truth, platform_sign
from oscbudget.navigation.plan import N_MOMENTS
from oscbudget.sampling import SampleSet

R = 6_371_000.0
W = np.sqrt(G0 / R)


def free_flight(model, L, K, x0, u=None):
    """States every L seconds from x0 under a constant gyro error u = (u_N, u_E) (the
    moments of a constant; W = X - i Y with the case's X east, Y north)."""
    step = discretise(model, L, 0.0, N_MOMENTS)
    mom = np.array([L ** (n + 1) / np.prod(np.arange(1, n + 2)) for n in range(N_MOMENTS)])
    w = 0.0 if u is None else u[1] - 1j * u[0]
    wm = np.broadcast_to(mom * w, (1, K, N_MOMENTS)).astype(np.complex128)
    _, x = fly_truth(model, [step], np.zeros(K, dtype=np.int64), x0[None, :], wm, keep=True)
    return np.arange(K + 1) * L, x[0]


def test_schuler_oscillation_per_channel_without_earth_rate():
    # initial tilt a0 about east: r_N = R a0 (1 - cos W t); about north: r_E = -R a0 (1 - cos W t)
    m = two_axis_model(G0, R, np.radians(45), rate_mode=True, earth_rate=0.0)
    a0 = 20e-6
    x0 = np.zeros(9)
    x0[5], x0[4] = a0, a0
    t, x = free_flight(m, 30.0, 400, x0)
    ref = R * a0 * (1 - np.cos(W * t))
    assert np.max(np.abs(x[:, 0] - ref)) <= 1e-9 * ref.max()
    assert np.max(np.abs(x[:, 1] + ref)) <= 1e-9 * ref.max()
    # the period: the first return of the position error to zero after its peak, 84.4 min
    back = t[1:][np.flatnonzero(np.diff(np.sign(np.diff(x[:, 0]))) > 0)[0]]
    assert back / 60 == pytest.approx(84.4, abs=0.5)
    # accelerometer biases: r = (b / W^2)(1 - cos W t) in each channel
    x0 = np.zeros(9)
    x0[7], x0[8] = 50e-6 * G0, -30e-6 * G0
    t, x = free_flight(m, 30.0, 400, x0)
    for c in (0, 1):
        ref = x0[7 + c] / W**2 * (1 - np.cos(W * t))
        assert np.max(np.abs(x[:, c] - ref)) <= 1e-9 * np.abs(ref).max()


def test_foucault_the_oscillation_plane_turns_at_earth_rate_times_sin_latitude():
    # z = r_N + i r_E from an initial north velocity error: z = e^{i Os t} v0 sin(W' t) / W',
    # W'^2 = W^2 + Os^2, Os = Omega sin L: the plane turns through pi in half the Foucault period
    lat = np.radians(45)
    m = two_axis_model(G0, R, lat, rate_mode=True)
    os_ = EARTH_RATE * np.sin(lat)
    foucault = 2 * np.pi / os_
    assert foucault / 3600 == pytest.approx(33.85, abs=0.01)
    x0 = np.zeros(9)
    x0[2] = 1.0
    t, x = free_flight(m, 60.0, int(foucault / 60) + 60, x0)
    wp = np.sqrt(W**2 + os_**2)
    ref = np.exp(1j * os_ * t) * np.sin(wp * t) / wp
    z = x[:, 0] + 1j * x[:, 1]
    assert np.max(np.abs(z - ref)) <= 1e-8 / W
    # the plane's azimuth: Os t, from north through east to north again after T_F / 2
    big = np.abs(np.sin(wp * t)) > 0.5
    azimuth = np.angle(z[big] / np.sin(wp * t[big]))
    assert np.max(np.abs(np.angle(np.exp(1j * (azimuth - os_ * t[big]))))) <= 1e-7
    assert t[big][-1] >= 0.99 * foucault


def phi_model(lat, rate_mode, drift=(0.0, 0.0), bias=(0.0, 0.0)):
    """The same platform in the phi-angle form (tilt against the true vertical, Schuler
    feedback through the transport rate and the Earth-rate error of a wrong latitude), written
    out from Titterton & Weston's equations for a stationary local-level platform."""
    Om, sl, cl = EARTH_RATE, np.sin(lat), np.cos(lat)

    def f(_, y):
        rn, re, vn, ve, pn, pe, pd = y
        dl = rn / R
        return [vn, ve,
                G0 * pe - 2 * Om * sl * ve + bias[0],
                -G0 * pn + 2 * Om * sl * vn + bias[1],
                -Om * sl * pe + ve / R - Om * sl * dl + drift[0],
                Om * sl * pn + Om * cl * pd - vn / R + drift[1],
                -Om * cl * pe - ve * np.tan(lat) / R - Om * cl * dl]
    return f


def test_psi_model_equals_the_phi_angle_model():
    # constant drift, bias and an initial tilt at 30 deg latitude over 8 h: position, velocity
    # and tilt (phi = psi + position-error angle) of the two formulations agree to 1e-8
    lat = np.radians(30)
    drift = np.array([0.01, -0.02]) * np.pi / 180 / 3600  # 0.01, -0.02 deg/h about north, east
    bias = np.array([30e-6, -50e-6]) * G0
    tilt = np.array([10e-6, -15e-6])
    m = two_axis_model(G0, R, lat, rate_mode=True)
    x0 = np.zeros(9)
    x0[4:6], x0[7:9] = tilt, bias
    t, x = free_flight(m, 60.0, 480, x0, u=drift)
    sol = solve_ivp(phi_model(lat, True, drift, bias), (0, t[-1]), [0, 0, 0, 0, *tilt, 0.0], t_eval=t,
                    rtol=1e-12, atol=1e-14, method="DOP853")
    y = sol.y.T
    phi = x @ m.tilt.T
    assert np.max(np.abs(x[:, :2] - y[:, :2])) <= 1e-8 * np.max(np.abs(y[:, :2]))
    assert np.max(np.abs(x[:, 2:4] - y[:, 2:4])) <= 1e-8 * np.max(np.abs(y[:, 2:4]))
    assert np.max(np.abs(phi - y[:, 4:6])) <= 1e-8 * np.max(np.abs(y[:, 4:6]))


def test_constant_drift_textbook_growth():
    # zero Earth rate: a drift about east grows the north error as R d (t - sin(W t) / W);
    # with Earth rate psi turns with the Earth: psi(t) = [I sin(Om t)/Om + (t - sin(Om t)/Om) u u^T
    # - (1 - cos(Om t))/Om [u x]] eps, u the Earth's axis (Rodrigues, integrated)
    d = 0.01 * np.pi / 180 / 3600
    m0 = two_axis_model(G0, R, np.radians(50), rate_mode=True, earth_rate=0.0)
    t, x = free_flight(m0, 10.0, 1000, np.zeros(9), u=np.array([0.0, d]))
    ref = R * d * (t - np.sin(W * t) / W)
    assert np.max(np.abs(x[:, 0] - ref)) <= 1e-9 * ref.max()

    lat = np.radians(50)
    m = two_axis_model(G0, R, lat, rate_mode=True)
    eps = np.array([d, -0.5 * d])
    t, x = free_flight(m, 60.0, 1440, np.zeros(9), u=eps)  # 24 h
    uax = np.array([np.cos(lat), 0.0, -np.sin(lat)])
    ux = np.array([[0, -uax[2], uax[1]], [uax[2], 0, -uax[0]], [-uax[1], uax[0], 0]])
    e3 = np.array([eps[0], eps[1], 0.0])
    Om = EARTH_RATE
    for k in (1, 36, 72, 144):
        tk = t[k]
        M = (np.eye(3) * np.sin(Om * tk) / Om + (tk - np.sin(Om * tk) / Om) * np.outer(uax, uax)
             - (1 - np.cos(Om * tk)) / Om * ux)
        assert np.allclose(x[k, 4:7], M @ e3, rtol=0, atol=1e-10 * np.abs(M @ e3).max())


def test_van_loan_against_quadrature():
    m = two_axis_model(G0, R, np.radians(40), rate_mode=False)
    Qc = np.zeros((9, 9))
    Qc[2, 2] = Qc[3, 3] = (20e-6 * G0) ** 2
    L = 120.0
    from scipy.linalg import expm
    ref, _ = quad_vec(lambda s: expm(m.F * s) @ Qc @ expm(m.F * s).T, 0, L, epsabs=0, epsrel=1e-12)
    Qd = van_loan(m.F, Qc, L)
    assert np.max(np.abs(Qd - ref)) <= 1e-9 * np.max(np.abs(ref))
    # the velocity's share: q int_0^L cos^2(W s) ds of a Schuler oscillator (Earth rate adds
    # terms of order Omega / W = 6e-2 times smaller still: 1e-3)
    assert Qd[2, 2] == pytest.approx(Qc[2, 2] * (L / 2 + np.sin(2 * W * L) / (4 * W)), rel=1e-3)


@pytest.mark.parametrize("mode", ["displacement", "rate"])
def test_reduces_to_the_single_axis_loop(mode):
    # at zero Earth rate, with the case's Y axis east (X south), the north channel driven by
    # the gyro's moments is the engines' single-axis Schuler loop, state for state; the
    # single-axis model in ins.linear is the same loop again
    g = gyro_spec("OG1", mode=mode, x_c=3e-6)
    prof = profile(g, [{"until": 20.0, "a_z": G0}, {"until": 600.0, "a_z": 4 * G0, "a_x": 0.5 * G0, "ramp": 0.3}],
                   start="steady", step=0.5, tilt=15e-6, bias=40e-6 * G0)
    b = simulate(prof, SampleSet(index=np.arange(1), values={}), histories=True, moments=True, navigate=False)
    h = b.histories
    sign = platform_sign(prof.ins.closed)  # open loop: the platform turns at minus the reading
    w, w_moments = sign * h.w, sign * h.w_moments
    K = h.t.size - 1
    for model, mount in ((two_axis_model(G0, R, 0.3, mode == "rate", earth_rate=0.0), "south"),
                         (single_axis_model(G0, R, mode == "rate"), "")):
        nc = len(model.channels)
        u_out = gyro_inputs(w[0][:, None], nc, mount or "east")[:, 0]
        x0 = np.zeros((1, model.dim))
        north = model.pos[0]
        psi = 5 if nc == 2 else 2
        x0[0, psi] = 15e-6 - (u_out[0, -1] if mode == "displacement" else 0.0)
        x0[0, 7 if nc == 2 else 3] = 40e-6 * G0
        step = discretise(model, 0.5, 0.0, N_MOMENTS)
        _, x = fly_truth(model, [step], np.zeros(K, dtype=np.int64), x0, w_moments, w, mount or "east",
                         keep=True)
        x = x[0]  # the one sample
        tilt = x @ model.tilt.T + u_out @ model.tilt_gyro.T
        scale = np.max(np.abs(h.position[0]))
        assert np.max(np.abs(x[:, north] - h.position[0])) <= 1e-7 * scale
        assert np.max(np.abs(x[:, model.vel[0]] - h.velocity[0])) <= 1e-7 * np.max(np.abs(h.velocity[0]))
        assert np.max(np.abs(tilt[:, -1] - h.tilt[0])) <= 1e-7 * np.max(np.abs(h.tilt[0]))


def test_output_step_does_not_change_the_two_axis_position():
    # the moments carry every transient between output points exactly: 0.1 s and 5 s output
    # steps give the same final position (detuned OG1, a 0.2 s ramp, vibration near omega)
    g = gyro_spec("OG1", mode="displacement", x_c=3e-6, z_c=0.5e-6)
    finals = []
    for step in (0.1, 5.0):
        prof = profile(g, [{"until": 3.7, "a_z": G0}, {"until": 400.0, "a_z": 3 * G0, "a_y": G0, "ramp": 0.2}],
                       start="steady", step=step, tilt=10e-6,
                       vibration=[{"axis": "z", "amplitude": 0.1 * G0, "frequency": 430.0}],
                       model="two_axis", latitude=np.radians(45))
        b = simulate(prof, SampleSet(index=np.arange(1), values={}))
        finals.append((b.metrics["ins.position_error_final_north"][0], b.metrics["ins.position_error_final_east"][0]))
    assert np.allclose(finals[0], finals[1], rtol=1e-8, atol=0)
