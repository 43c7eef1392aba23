"""Derived oscillogyro quantities: natural frequency, modal constants, scale factors.

Every function is vectorised over samples (any array shape) and works in SI.

The linearised equation about the hinge (the seed's eq. 3, parametric terms dropped) is

.. math::
    \\ddot\\theta + 2\\zeta p\\,\\dot\\theta + p^2\\theta = f(t) / B,
    \\qquad p^2 = k/B + (C - A)\\,\\omega^2 / B .

It is solved in modal form: with :math:`\\lambda = -\\zeta p + i p_d`,
:math:`p_d = p\\sqrt{1-\\zeta^2}` and :math:`b = -i/(2 p_d)`, the complex coordinate
:math:`q' = \\lambda q + b f/B` gives :math:`\\theta = 2\\,\\mathrm{Re}\\,q` exactly.
Demodulating against the spin reference multiplies by :math:`2e^{-i\\omega t}`; in the
rotating frame the homogeneous mode decays at :math:`\\mu = \\lambda - i\\omega`, i.e. it beats
at :math:`p_d - \\omega` (the detuning) and decays at :math:`\\zeta p`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

LN20 = float(np.log(20.0))


@dataclass(frozen=True)
class GyroConstants:
    """Per-sample modal constants, each an ndarray of shape (n_samples,).

    p : natural frequency [rad/s];  zeta : damping ratio [-];  omega : spin rate [rad/s]
    lam : modal eigenvalue lambda [1/s, complex];  mu : lambda - i omega [1/s, complex]
    b : modal input gain -i/(2 p_d) [s, complex]
    K : (B + C - A) / B [-];  H : effective angular momentum (B + C - A) omega [N m s]
    mxB, mzB : m x_c / B and m z_c / B [1/m]: unbalance torque per unit specific force, over B
    gain : calibrated complex scale factor, demodulated amplitude per unit indicated quantity
        (rad per rad in displacement mode, rad per rad/s in rate mode).
    gain_d : the displacement scale factor in either mode (the platform servo's, gyro.loop).
    """

    p: np.ndarray
    zeta: np.ndarray
    omega: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    b: np.ndarray
    K: np.ndarray
    H: np.ndarray
    mxB: np.ndarray
    mzB: np.ndarray
    gain: np.ndarray
    gain_d: np.ndarray


def natural_frequency(A: np.ndarray | float, B: np.ndarray | float, C: np.ndarray | float, stiffness: np.ndarray | float,
                      spin_rate: np.ndarray | float) -> np.ndarray:
    """Natural frequency of the oscillobar in the spinning gimbal.

    .. math:: p = \\sqrt{k/B + (C - A)\\,\\omega^2 / B}

    Parameters
    ----------
    A, B, C : numeric
        The bar's moments of inertia about its long, hinge and spin axes [kg m^2].
    stiffness : numeric
        The hinge's stiffness k [N m/rad].
    spin_rate : numeric
        The spin rate omega [rad/s].

    Returns
    -------
    numpy.ndarray
        p [rad/s], NaN where p^2 <= 0 (an unstable bar).
    """
    p2 = stiffness / B + (C - A) * spin_rate**2 / B
    with np.errstate(invalid="ignore"):
        return np.sqrt(np.where(p2 > 0, p2, np.nan))


def tuned_stiffness(A: np.ndarray | float, B: np.ndarray | float, C: np.ndarray | float, spin_rate: np.ndarray | float) -> Any:
    """The hinge stiffness that tunes the gyro (p = omega): k = (A + B - C) omega^2.

    Parameters
    ----------
    A, B, C : numeric
        The bar's moments of inertia [kg m^2].
    spin_rate : numeric
        The spin rate omega [rad/s].

    Returns
    -------
    numeric
        k [N m/rad].
    """
    return (A + B - C) * spin_rate**2


def decay_time(zeta: np.ndarray | float, p: np.ndarray | float) -> Any:
    """The transient's 5 % time, ln(20) / (zeta p) (the seed's eq. 12 with p for omega).

    Parameters
    ----------
    zeta : numeric
        The damping ratio [-].
    p : numeric
        The natural frequency [rad/s].

    Returns
    -------
    numeric
        The time [s].
    """
    return LN20 / (zeta * p)


def displacement_gain(K: np.ndarray, omega: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The calibrated displacement scale factor G_d.

    For a turn slow against the spin but fast against the envelope dynamics the
    demodulated amplitude grows as :math:`\\Theta' = b K \\omega W`, so
    :math:`G_d = -i K \\omega / (2 p_d)`; tuned, :math:`|G_d| = (B + C - A)/(2B)`.
    W = phi_X - i phi_Y is the complex turn angle about the case axes.

    Parameters
    ----------
    K : numpy.ndarray
        (B + C - A) / B [-].
    omega : numpy.ndarray
        The spin rate [rad/s].
    b : numpy.ndarray
        The modal input gain -i / (2 p_d) [s], complex.

    Returns
    -------
    numpy.ndarray
        G_d [rad/rad], complex.
    """
    return b * K * omega


def rate_gain(K: np.ndarray, omega: np.ndarray, lam: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The calibrated rate scale factor G_r: the steady demodulated amplitude per unit
    steady rate W = Omega_X - i Omega_Y, from the exact steady state of the linear equation
    under the gyroscopic forcing K omega Re(W e^{i omega t}).

    .. math:: G_r = K\\omega\\,[\\,b/(i\\omega - \\lambda) + \\bar b/(i\\omega - \\bar\\lambda)\\,]

    Tuned and lightly damped it tends to :math:`-iK/(2\\zeta\\omega)`, the seed's eq. (10).

    Parameters
    ----------
    K : numpy.ndarray
        (B + C - A) / B [-].
    omega : numpy.ndarray
        The spin rate [rad/s].
    lam : numpy.ndarray
        The modal eigenvalue -zeta p + i p_d [1/s], complex.
    b : numpy.ndarray
        The modal input gain [s], complex.

    Returns
    -------
    numpy.ndarray
        G_r [rad/(rad/s)], complex.
    """
    return K * omega * (b / (1j * omega - lam) + np.conj(b) / (1j * omega - np.conj(lam)))


def gyro_constants(A: np.ndarray | float, B: np.ndarray | float, C: np.ndarray | float, stiffness: np.ndarray | float, spin_rate: np.ndarray | float,  # noqa: PLR0913
                   mass: np.ndarray | float, damping_ratio: np.ndarray | float, x_c: np.ndarray | float, z_c: np.ndarray | float,
                   mode: str) -> GyroConstants:
    """Everything the tiers need of a gyro, per sample.

    Parameters
    ----------
    A, B, C : numeric
        The bar's moments of inertia [kg m^2].
    stiffness : numeric
        The hinge's stiffness [N m/rad].
    spin_rate : numeric
        The spin rate [rad/s].
    mass : numeric
        The bar's mass [kg].
    damping_ratio : numeric
        zeta [-].
    x_c, z_c : numeric
        The mass centre's offsets along the bar and along the spin axis [m].
    mode : str
        'displacement' or 'rate': which scale factor the gyro is calibrated with.

    Returns
    -------
    GyroConstants
        The modal constants (see the class).
    """
    A, B, C, k, w, m, z, xc, zc = (
        np.asarray(v, dtype=float) for v in (A, B, C, stiffness, spin_rate, mass, damping_ratio, x_c, z_c)
    )
    p = natural_frequency(A, B, C, k, w)
    pd = p * np.sqrt(1.0 - z**2)
    lam = -z * p + 1j * pd
    b = -1j / (2.0 * pd)
    K = (B + C - A) / B
    gain_d = displacement_gain(K, w, b)
    gain = gain_d if mode == "displacement" else rate_gain(K, w, lam, b)
    return GyroConstants(
        p=p, zeta=z, omega=w, lam=lam, mu=lam - 1j * w, b=b, K=K, H=(B + C - A) * w,
        mxB=m * xc / B, mzB=m * zc / B, gain=gain, gain_d=gain_d,
    )
