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
