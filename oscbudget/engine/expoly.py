"""Exact integrals of exponential-polynomial signals, the numerics under both model layers.

Every signal the analytic tier produces is, between two events, a sum of terms
(c0 + c1 s) exp(kappa s). Its weighted moments over a step of length L,

.. math:: m_n = \\int_0^L \\frac{(L-\\tau)^n}{n!}\\,(c_0 + c_1\\tau)\\,e^{\\kappa\\tau}\\,d\\tau ,

follow in closed form from the phi functions
:math:`\\varphi_k(z) = \\sum_j z^j/(j+k)!` (so :math:`\\varphi_0 = e^z`), because
:math:`\\int_0^L e^{\\kappa\\tau}(L-\\tau)^n/n!\\,d\\tau = L^{n+1}\\varphi_{n+1}(\\kappa L)`.
Nothing here knows about gyros or platforms.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: highest moment index the INS step uses, plus one for rate-mode integration
N_MOMENTS = 7
_TAYLOR_RADIUS = 2.0
_TAYLOR_TERMS = 34
#: 2^-54: a number below this fraction of x is less than half an ulp of x
_HALF_ULP = 2.0**-54


@njit(cache=True)
def phi_functions(z, kmax, out):
    """Fill out[0..kmax] with phi_0(z) .. phi_kmax(z) for complex z. Small |z|: the
    Taylor series for phi_kmax, then the stable downward recurrence phi_k = 1/k! + z phi_{k+1};
    large |z|: upward phi_{k+1} = (phi_k - 1/k!) / z. Relative accuracy about 1e-13 for
    kmax <= 9.

    Parameters
    ----------
    z : complex
        The argument [-].
    kmax : int
        The highest index [-].
    out : numpy.ndarray
        (kmax + 1,) complex, overwritten [-].
    """
    if abs(z) < _TAYLOR_RADIUS:
        term = 1.0 / math.gamma(kmax + 1.0) + 0.0j
        acc = term
        for j in range(1, _TAYLOR_TERMS):
            term = term * z / (j + kmax)
            # the terms shrink (|z| / (j + kmax) < 1): once one is below half an ulp of both
            # parts of the sum, adding it or any after it leaves the sum's bits as they are
            if abs(term.real) + abs(term.imag) <= _HALF_ULP * min(abs(acc.real), abs(acc.imag)):
                break
            acc += term
        out[kmax] = acc
        for k in range(kmax - 1, -1, -1):
            out[k] = 1.0 / math.gamma(k + 1.0) + z * out[k + 1]
    else:
        out[0] = np.exp(z)
        for k in range(0, kmax):
            out[k + 1] = (out[k] - 1.0 / math.gamma(k + 1.0)) / z


@njit(cache=True)
def step_coefficients(kappa, L, nmom, E, P, Q, work):
    """Coefficients for one step of length L of the term (c0 + c1 s) e^{kappa s}: the
    moment of the term over the step is m_n = c0 P[n] + c1 Q[n] (c0, c1 at the step's
    start), and at its end c0 <- (c0 + c1 L) E, c1 <- c1 E.

    Parameters
    ----------
    kappa : complex
        The exponent [1/s].
    L : float
        The step [s].
    nmom : int
        Moments wanted [-].
    E : numpy.ndarray
        (1,) complex, overwritten with e^{kappa L} [-].
    P, Q : numpy.ndarray
        (nmom,) complex, overwritten [s^(n+1), s^(n+2)].
    work : numpy.ndarray
        (nmom + 2,) complex scratch [-].
    """
    phi_functions(kappa * L, nmom + 1, work)
    E[0] = work[0]
    Lp = L
    for n in range(nmom):
        Lp1 = Lp * L  # L^(n+2)
        P[n] = Lp * work[n + 1]
        Q[n] = Lp1 * (work[n + 1] - (n + 1) * work[n + 2])
        Lp = Lp1


@njit(cache=True, inline="always")
def append_moments(acc, m, L):
    """Extend moments over an interval by the step that follows it:
    M_n = m_n + sum_{k=0}^{n} L^(n-k)/(n-k)! M_k^old, from (t + L - tau)^n / n! =
    sum_k L^(n-k)/(n-k)! (t - tau)^k / k!. Exact.

    Parameters
    ----------
    acc : numpy.ndarray
        m_n of a signal over [a, t] about t, overwritten with its moments over [a, t + L]
        about t + L [unit s^(n+1)], complex.
    m : numpy.ndarray
        Its moments over [t, t + L] about t + L [unit s^(n+1)], complex.
    L : float
        The step [s].
    """
    for n in range(acc.size - 1, -1, -1):
        s = m[n] + acc[n]
        f = 1.0
        for j in range(1, n + 1):  # j = n - k
            f *= L / j
            s += f * acc[n - j]
        acc[n] = s
