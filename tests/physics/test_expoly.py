"""The phi functions and step moments against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy.integrate import quad

from oscbudget.engine.expoly import phi_functions, step_coefficients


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


@njit
def _phi_all_terms(z, kmax, out):
    """phi_functions' series branch as it was, every one of its terms added (the reference for
    the stop once the terms fall below half an ulp of the sum)."""
    term = 1.0 / math.gamma(kmax + 1.0) + 0.0j
    acc = term
    for j in range(1, 34):
        term = term * z / (j + kmax)
        acc += term
    out[kmax] = acc
    for k in range(kmax - 1, -1, -1):
        out[k] = 1.0 / math.gamma(k + 1.0) + z * out[k + 1]


def test_the_series_stops_early_with_the_same_bits():
    # where it stops adding terms the sum cannot change: 20,000 arguments inside the series'
    # radius, from 1e-12 to 2 in size and of every phase (pure real and pure imaginary among
    # them), for every kmax the tiers use, give exactly the bits of the sum of all 34 terms
    rng = np.random.default_rng(3)
    size = 10.0 ** rng.uniform(-12, np.log10(1.999), 20_000)
    zs = size * np.exp(1j * rng.uniform(-np.pi, np.pi, size.size))
    zs[:4] = [0.5, -1.5j, 1e-7, -1.2]
    got, want = np.zeros(10, np.complex128), np.zeros(10, np.complex128)
    for kmax in (2, 6, 7, 9):
        for z in zs:
            phi_functions(complex(z), kmax, got)
            _phi_all_terms(complex(z), kmax, want)
            assert got[:kmax + 1].tobytes() == want[:kmax + 1].tobytes(), (z, kmax)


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
