"""The seed's single-axis vertical-indicating platform (its Fig. 4), in the time domain.

States: position error S [m], velocity error v [m/s], commanded-platform tilt b_c [rad].
Input: the gyro's indicated angle error phi_e about the platform axis [rad] (a displacement
gyro's angle error; for a rate gyro the integral of its rate error) and the accelerometer
error eps [m/s^2]. The platform tilt is beta = b_c + phi_e, and

    S' = v,   v' = g beta + eps,   b_c' = -v / R,        W_s = sqrt(g / R)

so S'' + W_s^2 S = g phi_e + eps after one more derivative: the Schuler oscillator, period
2 pi / W_s (84.4 min for R = 6371 km). Closed forms (zero initial state):

    constant drift d   (phi_e = d t):  S = R d (t - sin(W_s t) / W_s)
    initial tilt a0    (b_c(0) = a0):  S = R a0 (1 - cos W_s t)
    accelerometer bias eps:            S = eps / W_s^2 (1 - cos W_s t)

A step of length L is exact in the homogeneous part and, for the forced part, uses the
moments m_n = int_0^L (L - tau)^n / n! w(tau) d tau of the velocity input w = g phi_e + eps:
S_f = sum_k (-W_s^2)^k m_{2k+1}, v_f = sum_k (-W_s^2)^k m_{2k}, b_cf = -S_f / R, truncated
after m_3 (relative error below (W_s L)^4 / 120: 2e-10 for L = 10 s, 2e-14 for L = 1 s).
"""

from __future__ import annotations

import math

from numba import njit

#: moments of the velocity input that one step uses (m_0 .. m_3)
N_INS_MOMENTS = 4
#: longest step the truncated series is used for [s]
MAX_STEP = 10.0


@njit(cache=True, inline="always")
def schuler_trig(L, ws):
    """cos, sin and 1 - cos of W_s L, computed once per step length.

    Parameters
    ----------
    L : float
        The step [s].
    ws : float
        The Schuler frequency [rad/s].

    Returns
    -------
    c, s, one_minus_c : float
        [-].
    """
    return math.cos(ws * L), math.sin(ws * L), 2.0 * math.sin(0.5 * ws * L) ** 2


@njit(cache=True, inline="always")
def schuler_step(S, v, bc, L, ws, R, mw, c, s, one_minus_c):
    """Advance the single-axis loop by one exact step.

    Parameters
    ----------
    S, v, bc : float
        Position error [m], velocity error [m/s] and b_c [rad] at the step's start.
    L : float
        The step [s].
    ws : float
        The Schuler frequency [rad/s].
    R : float
        The Earth's radius [m].
    mw : numpy.ndarray
        The moments of the velocity input over the step, mw[0..3] [m/s s^n].
    c, s, one_minus_c : float
        The step's trigonometry (schuler_trig) [-].

    Returns
    -------
    S, v, bc : float
        At the step's end [m, m/s, rad].
    """
    return (schuler_position(S, v, bc, ws, R, mw, s, one_minus_c), schuler_velocity(v, bc, ws, R, mw, c, s),
            schuler_tilt(v, bc, ws, R, mw, c, s))


@njit(cache=True, inline="always")
def schuler_position(S, v, bc, ws, R, mw, s, one_minus_c):
    """schuler_step's S at the step's end, alone (a kernel over lanes takes each output in a
    pass of its own, so that each pass has few arrays).

    Parameters
    ----------
    S, v, bc : float
        At the step's start, as schuler_step's [m, m/s, rad].
    ws, R : float
        The Schuler frequency [rad/s] and the Earth's radius [m].
    mw : sequence of float
        The moments of the velocity input over the step, mw[0..3] [m/s s^n].
    s, one_minus_c : float
        The step's sine and 1 - cosine (schuler_trig) [-].

    Returns
    -------
    float
        S at the step's end [m].
    """
    w2 = -ws * ws
    s_f = mw[1] + w2 * mw[3]
    return S + v * s / ws + R * bc * one_minus_c + s_f


@njit(cache=True, inline="always")
def schuler_velocity(v, bc, ws, R, mw, c, s):
    """schuler_step's v at the step's end, alone.

    Parameters
    ----------
    v, bc : float
        At the step's start [m/s, rad].
    ws, R : float
        The Schuler frequency [rad/s] and the Earth's radius [m].
    mw : sequence of float
        The moments of the velocity input over the step, mw[0..3] [m/s s^n].
    c, s : float
        The step's cosine and sine (schuler_trig) [-].

    Returns
    -------
    float
        v at the step's end [m/s].
    """
    rw = R * ws
    w2 = -ws * ws
    v_f = mw[0] + w2 * mw[2]
    return v * c + rw * bc * s + v_f


@njit(cache=True, inline="always")
def schuler_tilt(v, bc, ws, R, mw, c, s):
    """schuler_step's b_c at the step's end, alone.

    Parameters
    ----------
    v, bc : float
        At the step's start [m/s, rad].
    ws, R : float
        The Schuler frequency [rad/s] and the Earth's radius [m].
    mw : sequence of float
        The moments of the velocity input over the step, mw[0..3] [m/s s^n].
    c, s : float
        The step's cosine and sine (schuler_trig) [-].

    Returns
    -------
    float
        b_c at the step's end [rad].
    """
    rw = R * ws
    w2 = -ws * ws
    s_f = mw[1] + w2 * mw[3]
    return bc * c - v * s / rw - s_f / R
