"""Spin-motor hunting: the spin rate's oscillation psi' = omega0 (1 + h sin(nu t)) and what it
does to the reading (docs/equations.md, "Spin hunting"). Pure functions, vectorised over
samples, SI.

With psi = omega0 t + psi0 - (omega0 h / nu) cos(nu t), eq. (2) sees the spin in three places
only (it has no psi'' term about the hinge): the stiffness (C - A) psi'^2, the gyroscopic
[B + (C - A) cos 2 theta] psi' Omega_1, and the trig of psi. The complex envelope
Theta = z e^{-i psi} of the linearised equation then obeys exactly

.. math::
    \\Theta'' + (2i\\psi' + 2\\zeta p)\\Theta' + (p_k^2 + \\kappa\\psi'^2 - \\psi'^2
        + 2i\\zeta p\\psi' + i\\psi'')\\Theta = f(t),

p_k^2 = k / B, kappa = (C - A) / B, with f = (B + C - A) psi' W / B for a case rate W and
f = -m z_c (f_X - i f_Y) / B for the lateral unbalance (the forcing the analytic tier carries:
it does not scale with psi'). Hunting is parametric: it multiplies what is read,

.. math:: R(t) = R_0 + R_+ e^{i\\nu t} + R_- e^{-i\\nu t},

relative to the unhunted reading. To first order in h (k2 = (A + B - C) / B,
D(w) = p^2 - w^2 + 2 i zeta p w, sigma = 1 for a rate, 0 for the unbalance):

.. math::
    R_\\pm = h\\,[\\pm Q/(2i) - i\\omega_0\\nu/2] / D(\\omega_0 \\pm \\nu), \\quad
    Q = 2k_2\\omega_0^2 - 2i\\zeta p\\omega_0 + \\sigma D(\\omega_0),

and the mean to second order,

.. math::
    R_0 - 1 = -[P_1 - k_2\\omega_0^2 h^2/2] / D(\\omega_0), \\quad
    P_1 = -i\\omega_0 h\\nu (R_+ + R_-)/2 + ih(-k_2\\omega_0^2 + i\\zeta p\\omega_0)(R_+ - R_-).

A demodulator referenced to the drive (the clock, psi_c = omega0 t + psi0) instead of the shaft
reads the envelope turned by e^{i eta}, eta = psi - psi_c = -beta_h cos(nu t), beta_h = omega0 h / nu:
R_0 gains (J_0(beta_h) - 1) - i beta_h (R_+ + R_-)/2 and R_+- gain -i beta_h / 2.

These are the bar's response, before the demodulator's low-pass, which passes the components
at +-nu by H(+-i nu) (gyro.demod.response; 0.99 at 1 Hz on OG3): `read_ratios` applies it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.special import jv

from oscbudget.gyro.demod import filter_modes, response

#: the demodulator's reference: the shaft angle psi (a spin pick-off) or the drive's psi_c
REFERENCES = ("shaft", "drive")


def _d(p: Any, zeta: Any, w: Any) -> Any:
    """D(w) = p^2 - w^2 + 2 i zeta p w [1/s^2]."""
    return p**2 - w**2 + 2j * zeta * p * w


def dp_domega(A: Any, B: Any, C: Any, p: Any, omega: Any) -> Any:
    """How the natural frequency follows the spin rate, dp/domega = (C - A) omega / (B p)
    (from p^2 = k/B + (C - A) omega^2 / B).

    Parameters
    ----------
    A, B, C : numeric
        The bar's moments of inertia [kg m^2].
    p : numeric
        The natural frequency [rad/s].
    omega : numeric
        The spin rate [rad/s].

    Returns
    -------
    numeric
        dp/domega [-] (0.587 for OG3).
    """
    return (C - A) * omega / (B * p)


def detuning_swing(A: Any, B: Any, C: Any, p: Any, omega: Any, h: Any) -> Any:
    """The detuning p - omega's swing for a spin-rate swing omega h: (dp/domega - 1) omega h.

    Parameters
    ----------
    A, B, C : numeric
        The bar's moments of inertia [kg m^2].
    p, omega : numeric
        The natural frequency and the spin rate [rad/s].
    h : numeric
        The hunting's amplitude, a fraction of the spin rate [-].

    Returns
    -------
    numeric
        [rad/s] (-0.0456 rad/s for OG3 at h = 0.05 %; not the 0.065 rad/s of p alone).
    """
    return (dp_domega(A, B, C, p, omega) - 1.0) * omega * h


def ratios(A: Any, B: Any, C: Any, p: Any, zeta: Any, omega: Any, h: Any, nu: Any, reference: str = "shaft",  # noqa: PLR0913  (the gyro's constants, as gyro.params takes them)
           forcing: str = "rate") -> tuple[Any, Any, Any]:
    """R_0, R_+, R_-: the reading's factor under hunting, before the demodulator's low-pass
    (the module docstring's closed forms; R_+- exact to first order in h, R_0 to second).

    Parameters
    ----------
    A, B, C : numeric
        The bar's moments of inertia [kg m^2].
    p, zeta : numeric
        The natural frequency [rad/s] and the damping ratio [-].
    omega : numeric
        The mean spin rate omega0 [rad/s].
    h : numeric
        The hunting's amplitude, a fraction of omega0 [-].
    nu : numeric
        Its angular frequency [rad/s], > 0.
    reference : str
        "shaft" or "drive" (REFERENCES).
    forcing : str
        "rate" (the gyroscopic forcing, proportional to psi') or "unbalance" (a forcing that
        does not follow the spin rate: the lateral unbalance's g-drift).

    Returns
    -------
    R0, Rp, Rm : numeric
        [-], complex.
    """
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    sigma = {"rate": 1.0, "unbalance": 0.0}[forcing]
    k2 = (A + B - C) / B
    zp = zeta * p
    d0 = _d(p, zeta, omega)
    q = 2 * k2 * omega**2 - 2j * zp * omega + sigma * d0
    rp = h * (q / 2j - 0.5j * omega * nu) / _d(p, zeta, omega + nu)
    rm = h * (-q / 2j - 0.5j * omega * nu) / _d(p, zeta, omega - nu)
    p1 = -0.5j * omega * h * nu * (rp + rm) + 1j * h * (-k2 * omega**2 + 1j * zp * omega) * (rp - rm)
    r0 = 1.0 - (p1 - 0.5 * k2 * omega**2 * h**2) / d0
    if reference == "drive":
        bh = omega * h / nu
        r0 = r0 + (jv(0, bh) - 1.0) - 0.5j * bh * (rp + rm)
        rp = rp - 0.5j * bh
        rm = rm - 0.5j * bh
    return r0, rp, rm


def read_ratios(A: Any, B: Any, C: Any, p: Any, zeta: Any, omega: Any, h: Any, nu: Any, reference: str = "shaft",  # noqa: PLR0913  (the gyro's constants, as gyro.params takes them)
                forcing: str = "rate") -> tuple[Any, Any, Any]:
    """ratios as the instrument reads them: R_+- through the demodulator's low-pass,
    H(+-i nu) / H(0) (H(0) = 1), the steady state's (gyro.demod).

    Parameters and returns as ratios.
    """
    r0, rp, rm = ratios(A, B, C, p, zeta, omega, h, nu, reference, forcing)
    poles, res = filter_modes(omega)
    nu_ = np.asarray(nu, dtype=float)
    return r0, rp * response(1j * nu_, poles, res), rm * response(-1j * nu_, poles, res)


def envelope_ratios(A: Any, B: Any, C: Any, p: Any, zeta: Any, omega: Any, h: Any, nu: Any,  # noqa: PLR0913  (the gyro's constants, as gyro.params takes them)
                    reference: str = "shaft", n_max: int = 40) -> np.ndarray:
    """The envelope (Bessel) form, not perturbative in the detuning's swing eps = delta Delta
    (accurate to O(nu / 2 omega); for eps / nu large, where the perturbative form fails):
    with a0 = zeta p - i Delta0, Delta0 = (p^2 - omega^2) / (2 omega), beta = eps / nu,

    .. math::
        R_q = a_0 \\sum_n (-i)^{q-n} J_{q-n}(\\gamma)\\, i^n J_n(\\beta) / (a_0 + in\\nu),

    gamma = beta for the shaft reference, beta + omega h / nu for the drive. Before the
    demodulator's low-pass, as ratios.

    Parameters
    ----------
    A, B, C, p, zeta, omega, h, nu, reference
        As ratios (arrays broadcast together, shape S).
    n_max : int
        The harmonics kept, -n_max .. n_max.

    Returns
    -------
    numpy.ndarray
        R_q for q = -2 .. 2 (last index q + 2), shape S + (5,) [-], complex.
    """
    a0 = np.asarray(zeta * p - 1j * (p**2 - omega**2) / (2 * omega))[..., None]
    dd = (C - A) / B - 1.0 - (p**2 - omega**2) / (2 * omega**2)
    beta = np.asarray(dd * omega * h / nu, dtype=float)[..., None]
    gam = beta + (np.asarray(omega * h / nu, dtype=float)[..., None] if reference == "drive" else 0.0)
    nu_ = np.asarray(nu, dtype=float)[..., None]
    n = np.arange(-n_max, n_max + 1)
    inner = 1j**n * jv(n, beta) / (a0 + 1j * n * nu_)
    return np.stack([a0[..., 0] * np.sum((-1j) ** (q - n) * jv(q - n, gam) * inner, axis=-1) for q in range(-2, 3)],
                    axis=-1)


#: the reading's harmonics of the hunting's frequency the tiers carry, -Q_HARMONICS .. Q_HARMONICS
Q_HARMONICS = 2
#: beyond this |eps / nu| (the detuning's swing over the hunting's frequency) harmonics takes
#: the envelope form, where the perturbative one's error grows as h (derive36 4.4: 4-9 % at 0.46)
ENVELOPE_BETA = 0.2


def harmonics(A: Any, B: Any, C: Any, p: Any, zeta: Any, omega: Any, h: Any, nu: Any, reference: str = "shaft",  # noqa: PLR0913  (the gyro's constants, as gyro.params takes them)
              forcing: str = "rate") -> np.ndarray:
    """The reading's factor as the analytic tier applies it, sum_q R_q e^{i q nu t} for
    q = -2 .. 2: per sample the perturbative form (ratios; R_+-2 = 0) where |eps / nu| <=
    ENVELOPE_BETA, else the envelope form; through the demodulator's low-pass, H(i q nu).

    Parameters and the arrays as ratios (shape (n,)).

    Returns
    -------
    numpy.ndarray
        (n, 5) [-], complex.
    """
    args = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (A, B, C, p, zeta, omega, h, nu)))
    A_, B_, C_, p_, z_, w_, h_, nu_ = (np.atleast_1d(x) for x in args)
    r0, rp, rm = ratios(A_, B_, C_, p_, z_, w_, h_, nu_, reference, forcing)
    out = np.zeros(w_.shape + (2 * Q_HARMONICS + 1,), np.complex128)
    out[:, 1], out[:, 2], out[:, 3] = rm, r0, rp
    beta = np.abs(detuning_swing(A_, B_, C_, p_, w_, h_) / nu_)
    big = beta > ENVELOPE_BETA
    if np.any(big):
        out[big] = envelope_ratios(A_[big], B_[big], C_[big], p_[big], z_[big], w_[big], h_[big], nu_[big], reference)
    poles, res = filter_modes(w_)
    for k, q in enumerate(range(-Q_HARMONICS, Q_HARMONICS + 1)):
        if q:
            out[:, k] *= response(1j * q * nu_, poles, res)
    return out


def loop_response(poles: np.ndarray, resid: np.ndarray, omega: Any, s: Any) -> np.ndarray:
    """The closed platform loop's drift W per unit of an envelope forcing S e^{s t} of the
    hinge (the forcing Re[S e^{(i omega + s) t}] over B), T_f(s) = (1/2) sum_j rho_j /
    (i omega + s - lam_j), from the loop's modes (gyro.loop.LoopModes: the map from the forcing
    f/B to Y = W e^{i omega t}); the half at e^{-i omega t} reaches W at -2 omega and is left.

    Parameters
    ----------
    poles, resid : numpy.ndarray
        lam_j and rho_j (n, N) [1/s].
    omega : numeric
        The spin rate (n,) [rad/s].
    s : numeric
        The envelope's frequency (n,) or scalar [1/s], complex.

    Returns
    -------
    numpy.ndarray
        (n,) [s], complex (type-2: T_f(0) = -1 / (K omega), the whole forcing nulled).
    """
    om = np.asarray(omega, dtype=float)[..., None]
    sj = np.asarray(s, dtype=np.complex128)[..., None]
    return 0.5 * np.sum(resid / (1j * om + sj - poles), axis=-1)


def closed_ratios(A: Any, B: Any, C: Any, p: Any, zeta: Any, omega: Any, h: Any, nu: Any,  # noqa: PLR0913  (the gyro's constants, as ratios, and the loop's three responses)
                  tf: tuple[Any, Any, Any], reference: str = "shaft") -> tuple[Any, Any, Any]:
    """R_0, R_+, R_-: the servoed platform's drift under hunting over the unhunted drift, for a
    constant unbalance forcing f_u (docs/equations.md, "Spin hunting", the loop closed). R_+-
    exact to first order in h, R_0 to second.

    With psi' = omega + phi, the envelope operator is L_0 + L_1 + L_2, L_1 Theta = 2 i phi
    Theta' + (-2 k2 omega phi + 2 i zeta p phi + i phi') Theta, L_2 Theta = -k2 phi^2 Theta, and
    the forcing f_u + K psi' W - i W' (the servo's W turns the case: its gyroscopic forcing
    follows psi', the unbalance's does not). Order by order, with the loop's T_f (loop_response)
    carrying any extra envelope forcing S to the drift, per unit of the unhunted drift W_0 =
    T_f(0) f_u:

    * Theta_0 = (1 / T_f(0) + K omega) / D(omega) (0 for the type-2 servo, which nulls the pick-off);
    * S_1 = -phi L_1-coefficient Theta_0 + K phi W_0, W_1 = T_f(+-i nu) S_1 at +-nu, and the rotor's
      Theta_1 = (S_1 + (K omega +- nu) W_1) / D(omega +- nu);
    * the mean S_2 = -(L_1 Theta_1 + L_2 Theta_0 - K phi W_1)'s mean, W_2 = T_f(0) S_2.

    With the drive's reference the demodulator reads e^{i eta} Theta: its extra pick-off e_d,
    i eta Theta_0 at +-nu and (i eta Theta_1 - eta^2 Theta_0 / 2)'s mean, is the forcing
    D(omega + s) e_d. The type-2 loop's Theta_0 = 0 leaves S_1 = K phi W_0 only: the mean moves
    at second order, and the drift wobbles by about h |T_f(i nu) K omega| / 2 each side.

    Parameters
    ----------
    A, B, C, p, zeta, omega, h, nu, reference
        As ratios (arrays (n,)).
    tf : tuple of numeric
        T_f(0), T_f(i nu), T_f(-i nu) (loop_response) (n,) [s], complex.

    Returns
    -------
    R0, Rp, Rm : numeric
        [-], complex; the demodulator's low-pass is inside T_f.
    """
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    t0, tp, tm = tf
    K = (B + C - A) / B
    k2 = (A + B - C) / B
    zp = zeta * p
    th0 = (1.0 / t0 + K * omega) / _d(p, zeta, omega)
    ap, am = omega * h / 2j, -omega * h / 2j  # phi = omega h sin(nu t) = ap e^{i nu t} + am e^{-i nu t}
    bh = omega * h / nu                        # eta = psi - psi_c = -bh cos(nu t)
    drive = 1.0 if reference == "drive" else 0.0

    def ell(sig: Any, s: Any) -> Any:  # L_1's coefficient for phi at e^{sig t} on Theta at e^{s t}
        return 2j * s - 2 * k2 * omega + 2j * zp + 1j * sig

    s1p = -ap * ell(1j * nu, 0.0) * th0 + K * ap
    s1m = -am * ell(-1j * nu, 0.0) * th0 + K * am
    w1p = tp * (s1p + drive * _d(p, zeta, omega + nu) * (-0.5j * bh) * th0)
    w1m = tm * (s1m + drive * _d(p, zeta, omega - nu) * (-0.5j * bh) * th0)
    th1p = (s1p + (K * omega + nu) * w1p) / _d(p, zeta, omega + nu)
    th1m = (s1m + (K * omega - nu) * w1m) / _d(p, zeta, omega - nu)
    s2 = (-(ap * ell(1j * nu, -1j * nu) * th1m + am * ell(-1j * nu, 1j * nu) * th1p)
          + k2 * 2 * ap * am * th0 + K * (ap * w1m + am * w1p))
    e2 = -0.5j * bh * (th1p + th1m) + (jv(0, bh) - 1.0) * th0  # the drive's pick-off, its mean
    r0 = 1.0 + t0 * (s2 + drive * _d(p, zeta, omega) * e2)
    return r0, w1p, w1m


def wobble(rp: Any, rm: Any) -> Any:
    """The oscillating part's amplitude, max over a cycle of |R_+ e^{i nu t} + R_- e^{-i nu t}|
    = |R_+| + |R_-|: with R_+- mostly imaginary, the output axis's rotation at nu [rad per rad].

    Parameters
    ----------
    rp, rm : numeric
        R_+ and R_- [-], complex.

    Returns
    -------
    numeric
        [-].
    """
    return np.abs(rp) + np.abs(rm)
