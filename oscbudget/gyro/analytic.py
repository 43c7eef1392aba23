"""Analytic tier: the exact solution of the linearised hinge equation, demodulated.

Between two events (segment boundaries, ramp ends, CSV rows) the forcing over B is a sum of
real terms Re[(alpha + beta s) e^{i Omega t}], s = t - t_j the time into the piece:

* axial unbalance     m x_c a_z / B                         (Omega = 0)
* lateral unbalance  -m z_c (a_x cos wt + a_y sin wt) / B   = Re[-m z_c (a_x - i a_y)/B e^{iwt}]
* sine vibration      the same products with a sinusoid, at Omega = nu, nu + w, nu - w

Each real term is split into its two halves at +Omega and -Omega. The particular solution of
q' = lam q + b f for a half (alpha + beta s) e^{i nu t} is (d0 + d1 s) e^{i nu t} with

    d1 = b beta / (i nu - lam),   d0 = (b alpha - d1) / (i nu - lam),

and the homogeneous part H_j e^{lam s} takes up the continuity of q (theta and theta')
at every event: this is how a step or a ramp excites the transient at p.

The instrument multiplies theta = 2 Re q by 2 e^{-i w t} and low-passes. The ideal low-pass
of this tier passes every component within w/2 of the carrier, so the demodulated amplitude
is a sum of terms (c0 + c1 s) e^{kappa s}: the homogeneous one with kappa = lam - i w, and
one per half near the carrier, kappa = i (nu - w) or -i (nu + w). Dividing by the calibrated
complex scale factor gives the indicated error W = X - i Y about the case axes.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _add_term(m, kap, c0, c1, k, a0, a1):
    """Append the term (a0 + a1 s) e^{k s}, or merge it into a term with the same exponent."""
    for j in range(1, m):
        if kap[j] == k:
            c0[j] += a0
            c1[j] += a1
            return m
    kap[m] = k
    c0[m] = a0
    c1[m] = a1
    return m + 1


@njit(cache=True)
def oscillogyro_piece(t0, L, lam, omega, b, inv_gain, ra, rb, rw, nr, q_start, steady,
                      kap, c0, c1):
    """Terms of the indicated error over one piece, and q at the piece end.

    t0, L : piece start [s] and length [s];  lam, omega, b : modal constants (GyroConstants)
    inv_gain : 1 / calibrated scale factor;  ra, rb, rw : real forcing terms (alpha [1/s^2],
    beta [1/s^3], Omega [rad/s]), first nr used;  q_start : modal coordinate at t0;
    steady : if True the piece starts in its own steady state (no transient).
    Fills kap, c0, c1 (term 0 is the homogeneous one) and returns (n_terms, q_end).
    """
    cut = 0.5 * omega
    m = 1
    sum_p0 = 0.0j
    sum_pl = 0.0j
    for r in range(nr):
        for half in range(2):
            if half == 0:
                al = 0.5 * ra[r]
                be = 0.5 * rb[r]
                nu = rw[r]
            else:
                al = 0.5 * np.conj(ra[r])
                be = 0.5 * np.conj(rb[r])
                nu = -rw[r]
            if al == 0 and be == 0:
                continue
            den = 1j * nu - lam
            d1 = b * be / den
            d0 = (b * al - d1) / den
            ph0 = np.exp(1j * nu * t0)
            sum_p0 += d0 * ph0
            sum_pl += (d0 + d1 * L) * ph0 * np.exp(1j * nu * L)
            if abs(nu - omega) < cut:
                k = 1j * (nu - omega)
                ph = np.exp(k * t0)
                m = _add_term(m, kap, c0, c1, k, 2.0 * d0 * ph * inv_gain, 2.0 * d1 * ph * inv_gain)
            if abs(nu + omega) < cut:
                k = -1j * (nu + omega)
                ph = np.exp(k * t0)
                m = _add_term(m, kap, c0, c1, k, 2.0 * np.conj(d0) * ph * inv_gain, 2.0 * np.conj(d1) * ph * inv_gain)
    h = 0.0j if steady else q_start - sum_p0
    kap[0] = lam - 1j * omega
    c0[0] = 2.0 * h * np.exp(-1j * omega * t0) * inv_gain
    c1[0] = 0.0j
    return m, h * np.exp(lam * L) + sum_pl


@njit(cache=True)
def conventional_piece(t0, w0, w1, cvc, cvk, nc, kap, c0, c1):
    """Terms of a spinning-wheel gyro's drift over one piece.

    w0, w1 : baseband drift W = X - i Y at the piece start [rad/s] and its slope [rad/s^2];
    cvc, cvk : vibration drift terms, coefficient at t = 0 [rad/s] and exponent [1/s].
    Returns the number of terms.
    """
    kap[0] = 0.0j
    c0[0] = w0
    c1[0] = w1
    for k in range(nc):
        kap[k + 1] = cvk[k]
        c0[k + 1] = cvc[k] * np.exp(cvk[k] * t0)
        c1[k + 1] = 0.0j
    return nc + 1


def vibration_terms(axes, amplitude, nu, phase, omega, mxB, mzB):
    """Real forcing terms of sine vibrations, two slots per vibration.

    axes : sequence of 'x' | 'y' | 'z';  amplitude [m/s^2], nu [rad/s], phase [rad] :
    lists of ndarrays (n,);  omega, mxB, mzB : ndarrays (n,). The vibration is
    a(t) = amplitude sin(nu t + phase) along the case axis. Returns (alpha (n, 2V) complex
    [1/s^2], Omega (n, 2V) [rad/s]) with the forcing Re[alpha e^{i Omega t}] over B:

    * z:  m x_c a / B                          -> Omega = nu
    * x: -m z_c a cos(wt) / B = halves at nu + w and nu - w
    * y: -m z_c a sin(wt) / B = halves at nu - w and nu + w
    """
    n = omega.size
    alpha = np.zeros((n, 2 * len(axes)), np.complex128)
    freq = np.zeros((n, 2 * len(axes)))
    for k, axis in enumerate(axes):
        e = np.exp(1j * phase[k])
        A = amplitude[k]
        if axis == "z":
            alpha[:, 2 * k] = mxB * (-1j * A * e)
            freq[:, 2 * k] = nu[k]
            freq[:, 2 * k + 1] = nu[k]
        elif axis == "x":
            alpha[:, 2 * k] = -mzB * 0.5 * A * (-1j * e)
            alpha[:, 2 * k + 1] = -mzB * 0.5 * A * (-1j * e)
            freq[:, 2 * k] = nu[k] + omega
            freq[:, 2 * k + 1] = nu[k] - omega
        else:
            alpha[:, 2 * k] = -mzB * 0.5 * A * e
            alpha[:, 2 * k + 1] = mzB * 0.5 * A * e
            freq[:, 2 * k] = nu[k] - omega
            freq[:, 2 * k + 1] = nu[k] + omega
    return alpha, freq


def conventional_vibration_terms(axes, amplitude, nu, phase, mxH, mzH):
    """Drift terms of a spinning-wheel gyro under sine vibration: coefficient at t = 0
    [rad/s] and exponent [1/s], two per vibration (e^{+i nu t} and e^{-i nu t}).

    The drift W = X - i Y responds to the specific force as -m z_c (a_x - i a_y)/H and
    -i m x_c a_z / H (the unbalance torque m x_c a_z drives the platform axis Y).
    """
    n = mxH.size
    coef = np.zeros((n, 2 * len(axes)), np.complex128)
    kap = np.zeros((n, 2 * len(axes)), np.complex128)
    for k, axis in enumerate(axes):
        g = {"z": -1j * mxH, "x": -mzH + 0j, "y": 1j * mzH}[axis]
        A = amplitude[k]
        coef[:, 2 * k] = g * A * np.exp(1j * phase[k]) / 2j
        coef[:, 2 * k + 1] = -g * A * np.exp(-1j * phase[k]) / 2j
        kap[:, 2 * k] = 1j * nu[k]
        kap[:, 2 * k + 1] = -1j * nu[k]
    return coef, kap
