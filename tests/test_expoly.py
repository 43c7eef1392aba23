"""The phi functions and step moments against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from oscbudget.expoly import phi_functions, step_coefficients


def phi_reference(z: complex, k: int) -> complex:
    """phi_k(z) = sum_j z^j / (j + k)!, summed to convergence (fine for |z| <= 12)."""
    total, term, j = 0j, 1 / math.factorial(k), 0
    while abs(term) > 1e-20 * max(abs(total), 1e-300) or j < 5:
        total += term
        j += 1
        term = term * z / (j + k)
    return total


@pytest.mark.parametrize("z", [1e-9j, 0.3 + 0.1j, -1.9 + 0.5j, 1.99j, 2.01j, -3.0 + 4.0j, -0.5 - 10.0j, 5.0])
def test_phi_functions_on_both_sides_of_the_branch(z):
    out = np.zeros(10, np.complex128)
    phi_functions(complex(z), 9, out)
    for k in range(10):
        ref = phi_reference(complex(z), k)
        assert abs(out[k] - ref) <= 1e-12 * abs(ref), k


@pytest.mark.parametrize("kappa,L", [(-0.5 + 25.9j, 1.0), (0.0, 10.0), (1.25j, 0.3), (-1e-4 + 1e-3j, 7.0)])
def test_step_moments_are_the_weighted_integrals(kappa, L):
    # m_n = int_0^L (L - t)^n / n! (c0 + c1 t) e^{kappa t} dt, against adaptive quadrature (1e-9)
    nmom = 5
    E = np.zeros(1, np.complex128)
    P = np.zeros(nmom, np.complex128)
    Q = np.zeros(nmom, np.complex128)
    step_coefficients(complex(kappa), L, nmom, E, P, Q, np.zeros(nmom + 2, np.complex128))
    c0, c1 = 0.7 - 0.2j, -0.3 + 1.1j
    assert E[0] == pytest.approx(np.exp(kappa * L), rel=1e-13)
    for n in range(nmom):
        def f(t, part, n=n):
            v = (L - t) ** n / math.factorial(n) * (c0 + c1 * t) * np.exp(kappa * t)
            return v.real if part == 0 else v.imag
        ref = quad(f, 0, L, args=(0,), limit=400, epsabs=0, epsrel=1e-11)[0] + \
            1j * quad(f, 0, L, args=(1,), limit=400, epsabs=0, epsrel=1e-11)[0]
        got = c0 * P[n] + c1 * Q[n]
        assert abs(got - ref) <= 1e-9 * abs(ref), n
