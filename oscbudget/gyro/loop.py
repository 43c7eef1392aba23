"""The platform loop: a stabilised platform servoed to null its gyro's pick-off.

On a stabilised platform the gyro is what holds the platform: a servo turns the platform (the
gyro's case) so that the demodulated pick-off reads zero, and the case follows the rotor. The
servo modelled here drives the case's inertial rate, W = Omega_X - i Omega_Y about the case
axes, in proportion to the pick-off's demodulated angle:

.. math:: W = -\\beta e^{i\\Delta\\tau_d}\\, e^{-i\\psi} \\sum_k \\zeta_k / G_d ,

beta the servo bandwidth [rad/s], G_d the displacement scale factor (gyro.params), zeta_k the
demodulator's low-pass modes in the case frame (gyro.demod). The factor e^{i Delta tau_d} is
the servo's cross-coupling: a detuned rotor's free motion beats at Delta = p_d - omega, which
the demodulator's delay tau_d turns by Delta tau_d before the servo sees it; the servo turns
its gain back by as much (a rotation between its two axes, calibrated per instrument like G_d).
Without it OG1's beat (-25.9 rad/s) alone takes 65 deg of the loop's phase and no servo
bandwidth keeps even 30 deg of margin. In rate mode the same law reads
W = -beta (G_r / G_d) R, a rate-nulling servo of gain beta / (zeta p) on the rate reading R:
on a servoed platform the two modes are one loop, and the mode sets only the damping.

**The loop is linear and time-invariant in the case frame.** With Y = W e^{i omega t} the
turn forcing of the linearised hinge equation (docs/equations.md), Re[(K omega W - i W')
e^{i omega t}], is Re[(K - 1) omega Y - i Y'], and Y = kappa sum zeta_k with kappa = -beta/G_d;
the low-pass modes obey zeta_k' = (s_k + i omega) zeta_k + 2 r_k theta
(kappa = -beta e^{i Delta tau_d} / G_d with the cross-coupling). So

.. math::
    \\ddot\\theta + 2\\zeta p\\dot\\theta + p^2\\theta
        = \\mathrm{Re}\\Big[\\kappa\\sum_k (K\\omega - i s_k)\\,\\zeta_k\\Big]
          + \\mathrm{Re}\\Big[-2i\\kappa\\sum_k r_k\\Big]\\theta + f(t)/B ,

a real system of 2 + 2 n_f states x = (theta, theta', Re zeta_k, Im zeta_k) driven by the
forcing f/B of the unbalance and vibration alone. Diagonalised, x = V y, it is a bank of
first-order complex modes y_j' = lam_j y_j + (V^-1 e_theta')_j f/B with the output
Y = sum_j (C V)_j y_j: poles lam_j and residues rho_j = (C V)_j (V^-1 e_theta')_j, the same
form as the demodulator's own low-pass, so the analytic tier passes every piece of the
forcing through it exactly (gyro.analytic.closed_loop_piece).

**What the loop keeps** (the final-value theorem; docs/equations.md). In the demodulated
frame the pick-off's baseband response to a case rate W is M(s) W, M(0) = G_r the rate scale
factor; the servo closes W = -(beta_c / G_d) H(s) (U + M W), U the demodulated amplitude the
forcing gives open loop, H the low-pass with H(0) = 1. So, whatever the low-pass,

.. math:: \\int_0^\\infty W\\,dt = -\\frac{U(0)}{G_r}\\,F, \\qquad
          F = \\frac{\\beta_c G_r}{G_d + \\beta_c G_r}:

the servoed platform takes on F of the open loop's error. Tuned, F = beta / (beta + zeta p): the
rotor's displacement after a step, phi_0 = 2 m x_c a / ((B + C - A) p^2), stays on the platform
but for the share zeta p / beta the damping takes back before the platform follows, and a
lateral unbalance's drift m z_c a / H is followed by the same F. Detuned, F is about
beta_c / (beta_c + zeta p - i Delta): the residual spring pulls the rotor back toward the case at
the beat, and the platform keeps what a servo faster than |Delta| catches (|F| for OG1:
0.08 at 2 rad/s, 0.72 at its default 12 rad/s, arg F = -136 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oscbudget.docstrings import shared
from oscbudget.gyro.demod import filter_modes, group_delay
from oscbudget.gyro.params import GyroConstants

#: the phase the demodulator's delay may take at the servo's crossover: a 60 deg margin
SERVO_LAG = math.pi / 6.0
#: samples diagonalised at a time
BLOCK = 1024


def default_servo_bandwidth(spin_rate: float) -> float:
    """The default servo bandwidth: the fastest loop whose crossover keeps a 60 deg
    phase margin against the demodulator's delay, SERVO_LAG / tau_d (about omega / 36).

    The loop W -> pick-off -> low-pass -> servo is, well inside the low-pass's band, an
    integrator (the rotor's angle relative to the case) times the filter's delay e^{-s tau_d}
    times beta: it crosses over at beta with the phase -90 deg - beta tau_d.

    Parameters
    ----------
    spin_rate : float
        The nominal spin rate [rad/s].

    Returns
    -------
    float
        beta [rad/s].
    """
    return SERVO_LAG / float(group_delay(np.array([spin_rate]))[0])


@dataclass(frozen=True)
class LoopModes:
    """The closed loop per sample: poles lam_j [1/s] and residues rho_j [1/s] (n, N) of the
    map from the forcing f/B [1/s^2] to Y = W e^{i omega t} [rad/s]; kappa (n,) -beta_c / G_d;
    V, V_inv (n, N, N) its eigenvectors over x = (theta, theta', Re zeta_k, Im zeta_k), kept only
    when asked for (10 kB a sample: the ODE tier's steady start needs them)."""

    poles: np.ndarray
    resid: np.ndarray
    kappa: np.ndarray
    V: np.ndarray | None = None
    V_inv: np.ndarray | None = None


@shared
def servo_gain(const: GyroConstants, beta: float) -> np.ndarray:
    """beta_c = beta e^{i Delta tau_d} per sample: the servo's bandwidth with its
    cross-coupling (module docstring); Delta = p_d - omega, tau_d the low-pass's delay.

    Parameters
    ----------
    {shared: const beta}

    Returns
    -------
    numpy.ndarray
        beta_c (n,) [rad/s], complex.
    """
    return beta * np.exp(1j * (const.lam.imag - const.omega) * group_delay(const.omega))


def loop_matrix(const: GyroConstants, fp: np.ndarray, fr: np.ndarray,
                beta_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The real system matrix of the closed loop (module docstring) over
    x = (theta, theta', Re zeta_k, Im zeta_k).

    Parameters
    ----------
    const : GyroConstants
        The gyro per sample, with the displacement scale factor in gain_d.
    fp, fr : numpy.ndarray
        The low-pass's poles and residues (n, n_f) [1/s].
    beta_c : numpy.ndarray
        The servo's gain with its cross-coupling (n,) [rad/s], complex.

    Returns
    -------
    A : numpy.ndarray
        (n, N, N) [1/s and 1/s^2], N = 2 + 2 n_f.
    kappa : numpy.ndarray
        The servo's -beta_c / G_d (n,) [rad/s per rad], complex.
    """
    n, nf = fp.shape
    N = 2 + 2 * nf
    kappa = -beta_c / const.gain_d
    A = np.zeros((n, N, N))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -const.p**2 + (-2j * kappa * fr.sum(axis=1)).real
    A[:, 1, 1] = -2.0 * const.zeta * const.p
    c = kappa[:, None] * (const.K * const.omega)[:, None] - 1j * kappa[:, None] * fp
    mu = fp + 1j * const.omega[:, None]
    for k in range(nf):
        re, im = 2 + 2 * k, 3 + 2 * k
        A[:, 1, re] = c[:, k].real
        A[:, 1, im] = -c[:, k].imag
        A[:, re, re] = mu[:, k].real
        A[:, re, im] = -mu[:, k].imag
        A[:, im, re] = mu[:, k].imag
        A[:, im, im] = mu[:, k].real
        A[:, re, 0] = 2.0 * fr[:, k].real
        A[:, im, 0] = 2.0 * fr[:, k].imag
    return A, kappa


@shared
def loop_modes(const: GyroConstants, beta: float, vectors: bool = False) -> LoopModes:
    """Diagonalise the closed loop of every sample (module docstring), BLOCK samples at
    a time (the eigenvectors take 10 kB a sample).

    Parameters
    ----------
    {shared: const beta}
    vectors : bool
        Keep the eigenvectors (steady_state needs them).

    Returns
    -------
    LoopModes
        Poles and residues (n, N) [1/s], kappa, and with vectors the eigenvectors.
    """
    fp, fr = filter_modes(const.omega)
    n, nf = fp.shape
    N = 2 + 2 * nf
    A, kappa = loop_matrix(const, fp, fr, servo_gain(const, beta))
    lam = np.zeros((n, N), np.complex128)
    resid = np.zeros((n, N), np.complex128)
    keep = (np.zeros((n, N, N), np.complex128), np.zeros((n, N, N), np.complex128)) if vectors else None
    for lo in range(0, n, BLOCK):
        sl = slice(lo, min(n, lo + BLOCK))
        w, V = np.linalg.eig(A[sl])
        V_inv = np.linalg.inv(V)
        C = np.zeros((w.shape[0], N), np.complex128)
        C[:, 2::2] = kappa[sl, None]
        C[:, 3::2] = 1j * kappa[sl, None]
        lam[sl] = w
        resid[sl] = np.einsum("nk,nkj->nj", C, V) * V_inv[:, :, 1]
        if keep is not None:
            keep[0][sl], keep[1][sl] = V, V_inv
    return LoopModes(lam, resid, kappa, *(keep or (None, None)))


def unstable(modes: LoopModes) -> np.ndarray:
    """The samples whose closed loop has a pole with Re >= 0 (a servo too fast for the
    demodulator).

    Parameters
    ----------
    modes : LoopModes
        The closed loops (loop_modes).

    Returns
    -------
    numpy.ndarray
        Their indices [-].
    """
    return np.nonzero(modes.poles.real.max(axis=1) >= 0.0)[0]


def steady_state(modes: LoopModes, alpha: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """The closed loop's physical state at t = 0 in steady state under the real forcing
    sum_r Re[alpha_r e^{i nu_r t}] over B, held (a ramp starts at t = 0). Per mode the
    particular solution of y' = lam y + w f for a0 e^{k t} is w a0 / (k - lam) e^{k t}.

    Parameters
    ----------
    modes : LoopModes
        The closed loops, with their eigenvectors (loop_modes(..., vectors=True)).
    alpha : numpy.ndarray
        (n, R) [1/s^2], complex.
    nu : numpy.ndarray
        (n, R) [rad/s].

    Returns
    -------
    numpy.ndarray
        x (n, N) [rad, rad/s and rad].
    """
    if modes.V is None or modes.V_inv is None:
        raise ValueError("steady_state needs the loop's eigenvectors: loop_modes(..., vectors=True)")
    x = np.zeros(modes.poles.shape, np.complex128)
    w = modes.V_inv[:, :, 1][:, :, None]
    lam = modes.poles[:, :, None]
    for half in (0, 1):
        a0 = 0.5 * (alpha if half == 0 else np.conj(alpha))[:, None, :]
        k = 1j * (nu if half == 0 else -nu)[:, None, :]
        d0 = w * a0 / (k - lam)
        x += np.einsum("nij,nj->ni", modes.V, d0.sum(axis=2))
    return x.real
