"""The full nonlinear equation of motion about the hinge (the seed's eq. 2), for the ODE tier.

With the spin held at psi' = omega (an ideal spin motor), the case turning at
Omega = Omega_X X + Omega_Y Y and its specific force f = (f_X, f_Y, f_Z) in case axes
(docs/equations.md derives it from Euler's equation about the hinge):

.. math::
    B\\ddot\\theta = -k\\theta - c\\dot\\theta - (C - A)(\\omega^2 - \\Omega_1^2)\\sin\\theta\\cos\\theta
        - B(\\dot\\Omega\\cdot y') + [B + (C - A)\\cos 2\\theta]\\,\\omega\\,\\Omega_1
        + m x_c f_z - m z_c f_x + m^2 (c_z - c_r) f_x f_z

    \\Omega_1 = \\Omega_X\\cos\\psi + \\Omega_Y\\sin\\psi, \\quad
    \\dot\\Omega\\cdot y' = -\\dot\\Omega_X\\sin\\psi + \\dot\\Omega_Y\\cos\\psi,

    f_x = (f_X\\cos\\psi + f_Y\\sin\\psi)\\cos\\theta - f_Z\\sin\\theta, \\quad
    f_z = (f_X\\cos\\psi + f_Y\\sin\\psi)\\sin\\theta + f_Z\\cos\\theta .

The last term is the hinge's translational compliance: under its load -m f the mass centre
moves to (x_c - c_r m f_x, ., z_c - c_z m f_z), which the unbalance torque m x f_z - m z f_x
takes exactly (docs/equations.md, "Hinge compliance").

Nothing is linearised: the softening (C - A) omega^2 sin(theta) cos(theta) at large theta, the
Omega_1^2 and cos(2 theta) turn-rate terms and the parametric unbalance terms
(m x_c f_perp sin(theta), m z_c f_Z sin(theta)) that the analytic tier drops are all here.
"""

from __future__ import annotations

from numba import njit

#: below this |theta| [rad] sin and cos come from their Taylor series to theta^12 (error < 3e-18)
SMALL_ANGLE = 0.25
_S3, _S5, _S7, _S9, _S11 = (-1 / 6, 1 / 120, -1 / 5040, 1 / 362880, -1 / 39916800)
_C2, _C4, _C6, _C8, _C10, _C12 = (-1 / 2, 1 / 24, -1 / 720, 1 / 40320, -1 / 3628800, 1 / 479001600)


@njit(cache=True, inline="always")
def small_angle_trig(th):
    """sin(theta), cos(theta) by Taylor series to theta^11 and theta^12: for |theta| <=
    0.25 the error is below 3e-18, and the loop over samples vectorises (no library call).

    Parameters
    ----------
    th : float
        theta [rad].

    Returns
    -------
    s, c : float
        [-].
    """
    t2 = th * th
    s = th * (1.0 + t2 * (_S3 + t2 * (_S5 + t2 * (_S7 + t2 * (_S9 + t2 * _S11)))))
    c = 1.0 + t2 * (_C2 + t2 * (_C4 + t2 * (_C6 + t2 * (_C8 + t2 * (_C10 + t2 * _C12)))))
    return s, c


@njit(cache=True, inline="always")
def hinge_acceleration(th, dth, sth, cth, cps, sps, force, rate, gyro):
    """theta'' from eq. (2).

    Parameters
    ----------
    th, dth : float
        theta [rad] and theta' [rad/s].
    sth, cth : float
        sin and cos of theta [-].
    cps, sps : float
        cos and sin of the spin angle psi [-].
    force : tuple of float
        (f_X, f_Y, f_Z), the specific force in case axes [m/s^2].
    rate : tuple of float
        (Omega_X, Omega_Y) the case's turn rate [rad/s] and (Omega_X', Omega_Y') its
        derivative [rad/s^2], in that order.
    gyro : tuple of float
        (B [kg m^2], 1 / B [1/(kg m^2)], C - A [kg m^2], the hinge's stiffness k [N m/rad],
        its damping c [N m s/rad], m x_c [kg m], m z_c [kg m], the spin rate psi' [rad/s] (omega,
        or with the spin hunting its value at the point; eq. 2 has no psi'' term about the hinge),
        m^2 (c_z - c_r) [kg^2 m/N], the compliance's anisoelastic torque per f_x f_z).

    Returns
    -------
    float
        theta'' [rad/s^2].
    """
    fX, fY, fZ = force
    OX, OY, dOX, dOY = rate
    B, iB, CmA, k, c, mxc, mzc, w, aniso = gyro
    o1 = OX * cps + OY * sps
    ody = dOY * cps - dOX * sps
    fperp = fX * cps + fY * sps
    fx = fperp * cth - fZ * sth
    fz = fperp * sth + fZ * cth
    c2 = 1.0 - 2.0 * sth * sth
    torque = (-k * th - c * dth - CmA * (w * w - o1 * o1) * sth * cth - B * ody
              + (B + CmA * c2) * w * o1 + mxc * fz - mzc * fx + aniso * fx * fz)
    return torque * iB
