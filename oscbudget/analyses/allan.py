"""Allan deviation of a gyro's indicated angle (IEEE Std 952, annex C), vectorised over
samples, with equivalent-degrees-of-freedom intervals and the standard's noise terms read
from it.

The reading is the indicated angle x at the output times, step tau_0; the overlapping Allan
variance at tau = m tau_0 is

    sigma^2(tau) = sum_i (x_{i+2m} - 2 x_{i+m} + x_i)^2 / (2 tau^2 (P - 2m)),   P points.

Its terms (the standard's model, two-sided densities):

    quantisation Q    3 Q^2 / tau^2          angle random walk N     N^2 / tau
    bias instability  B^2 2 ln 2 / pi        rate random walk K      K^2 tau / 3

and a first-order Gauss-Markov bias of sigma and correlation time T (what gyro.errors'
bias_instability is) has, from the structure function D(s) = 2 sigma^2 T (s - T (1 - e^{-s/T}))
of its angle, sigma^2(tau) = (4 D(tau) - D(2 tau)) / (2 tau^2)
= sigma^2 T / tau^2 (2 tau - 3 T + 4 T e^{-tau/T} - T e^{-2 tau/T}): a bump, not the flat floor
of flicker noise, its top 0.6174 sigma at tau = 1.893 T. The floor B a datasheet quotes is
read as the curve's minimum over sqrt(2 ln 2 / pi) = 0.664.

The intervals come from Greenhall's equivalent degrees of freedom (allantools.edf_greenhall)
for the noise type the curve's local slope shows.
"""

from __future__ import annotations

import math

import allantools
import numpy as np
from scipy import optimize, stats

#: sqrt(2 ln 2 / pi): the Allan deviation of flicker rate noise over its coefficient B
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
#: the top of a Gauss-Markov bias's Allan deviation over its sigma, and where it is over T
MARKOV_TOP, MARKOV_TOP_AT = 0.617364, 1.892611
#: the noise terms read from a curve, in the order fit returns them
TERMS = ("quantisation", "arw", "bias_instability", "rrw")


def octave_factors(points: int) -> np.ndarray:
    """The averaging factors m = 1, 2, 4, ... with at least 4 m + 1 points.

    Parameters
    ----------
    points : int
        The reading's points P [-].

    Returns
    -------
    numpy.ndarray
        m [-].
    """
    top = max((points - 1) // 4, 1)
    return 2 ** np.arange(int(math.log2(top)) + 1)


def overlapping_avar(x: np.ndarray, tau0: float, ms: np.ndarray) -> np.ndarray:
    """The overlapping Allan variance of angle readings (module docstring).

    Parameters
    ----------
    x : numpy.ndarray
        (..., P) the indicated angle at the output times [rad].
    tau0 : float
        Their step [s].
    ms : numpy.ndarray
        The averaging factors [-].

    Returns
    -------
    numpy.ndarray
        (..., len(ms)) [rad^2/s^2].
    """
    P = x.shape[-1]
    out = np.empty(x.shape[:-1] + (len(ms),))
    for j, m in enumerate(ms):
        m = int(m)
        d2 = x[..., 2 * m:] - 2.0 * x[..., m:P - m] + x[..., :P - 2 * m]
        # summed in order along each reading (a running sum): np.mean's order depends on the
        # array's shape, so a reading's value would depend on the block it was read in
        total = np.cumsum(d2 * d2, axis=-1)[..., -1]
        out[..., j] = total / d2.shape[-1] / (2.0 * (m * tau0) ** 2)
    return out


def markov_avar(tau: np.ndarray, sigma: float, T: float) -> np.ndarray:
    """A first-order Gauss-Markov rate's Allan variance (module docstring).

    Parameters
    ----------
    tau : numpy.ndarray
        [s].
    sigma : float
        Its standard deviation [rad/s].
    T : float
        Its correlation time [s].

    Returns
    -------
    numpy.ndarray
        [rad^2/s^2].
    """
    tau = np.asarray(tau, dtype=float)
    return sigma**2 * T / tau**2 * (2 * tau - 3 * T + 4 * T * np.exp(-tau / T) - T * np.exp(-2 * tau / T))


def model_avar(tau: np.ndarray, q: float = 0.0, n: float = 0.0, b: float = 0.0, k: float = 0.0) -> np.ndarray:
    """The standard's model of the Allan variance from its four terms (module docstring).

    Parameters
    ----------
    tau : numpy.ndarray
        [s].
    q, n, b, k : float
        Quantisation [rad], angle random walk [rad/sqrt(s)], bias instability [rad/s], rate
        random walk [rad/s^1.5].

    Returns
    -------
    numpy.ndarray
        [rad^2/s^2].
    """
    tau = np.asarray(tau, dtype=float)
    return 3 * q**2 / tau**2 + n**2 / tau + b**2 * FLICKER_FLOOR**2 + k**2 * tau / 3


def fit(tau: np.ndarray, avar: np.ndarray, dof: np.ndarray) -> np.ndarray:
    """The four terms read from an Allan variance curve: non-negative least squares on the
    misfit of model_avar over each point's standard error, avar sqrt(2 / dof).

    Parameters
    ----------
    tau : numpy.ndarray
        (T,) the averaging times [s].
    avar : numpy.ndarray
        (..., T) an Allan variance curve [rad^2/s^2].
    dof : numpy.ndarray
        (T,) each point's equivalent degrees of freedom (allan.edf) [-].

    Returns
    -------
    numpy.ndarray
        (..., 4) Q [rad], N [rad/sqrt(s)], B [rad/s], K [rad/s^1.5] (TERMS).
    """
    basis = np.stack([3 / tau**2, 1 / tau, np.full_like(tau, FLICKER_FLOOR**2), tau / 3], axis=1)
    flat = avar.reshape(-1, tau.size)
    out = np.zeros((flat.shape[0], 4))
    for i, a in enumerate(flat):
        if not np.all(np.isfinite(a)) or np.all(a <= 0):
            continue
        w = np.sqrt(dof / 2.0) / np.where(a > 0, a, np.max(a))
        scale = np.max(basis * w[:, None], axis=0)  # each column of order 1: NNLS is not scale-free
        c, _ = optimize.nnls(basis * w[:, None] / scale, a * w)
        out[i] = np.sqrt(c / scale)
    return out.reshape(avar.shape[:-1] + (4,))


def read_terms(tau: np.ndarray, avar: np.ndarray, dof: np.ndarray) -> np.ndarray:
    """The standard's terms as a datasheet reads them from a curve: Q, N and K from the fit
    (fit), B from the curve's floor, its minimum Allan deviation over FLICKER_FLOOR (IEEE
    Std 952's reading of the flat part; of a Gauss-Markov bias's bump it reads the curve where
    the white noise meets the bump).

    Parameters
    ----------
    tau : numpy.ndarray
        (T,) the averaging times [s].
    avar : numpy.ndarray
        (..., T) an Allan variance curve [rad^2/s^2].
    dof : numpy.ndarray
        (T,) each point's equivalent degrees of freedom (allan.edf) [-].

    Returns
    -------
    numpy.ndarray
        (..., 4) in TERMS' order [SI].
    """
    out = fit(tau, avar, dof)
    out[..., 2] = np.sqrt(np.min(avar, axis=-1)) / FLICKER_FLOOR
    return out


def noise_alpha(tau: np.ndarray, adev: np.ndarray) -> np.ndarray:
    """The power-law noise type at each tau from the curve's local log-log slope s: alpha =
    -2 s - 1 rounded to a type the Allan variance tells apart (white rate 0, flicker -1, rate
    random walk -2; steeper than -1/2, white angle noise, 2).

    Parameters
    ----------
    tau, adev : numpy.ndarray
        (T,) [s], [rad/s].

    Returns
    -------
    numpy.ndarray
        (T,) alpha [-].
    """
    if tau.size < 2:
        return np.zeros(tau.size)
    s = np.gradient(np.log(np.maximum(adev, 1e-300)), np.log(tau))
    mu = np.clip(np.round(2 * s), -2, 1)
    return np.where(mu <= -2, 2, -mu - 1).astype(int)


def edf(alpha: np.ndarray, ms: np.ndarray, points: int) -> np.ndarray:
    """Greenhall's equivalent degrees of freedom of the overlapping Allan variance.

    Parameters
    ----------
    alpha : numpy.ndarray
        (T,) the noise type at each tau [-].
    ms : numpy.ndarray
        (T,) the averaging factors [-].
    points : int
        The reading's points [-].

    Returns
    -------
    numpy.ndarray
        (T,) [-].
    """
    return np.array([allantools.edf_greenhall(alpha=int(a), d=2, m=int(m), N=int(points), overlapping=True,
                                              modified=False) for a, m in zip(alpha, ms, strict=True)])


def interval(adev: np.ndarray, dof: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """The two-sided interval on an Allan deviation from its degrees of freedom: avar dof /
    chi^2(dof) at each end.

    Parameters
    ----------
    adev : numpy.ndarray
        (..., T) [rad/s].
    dof : numpy.ndarray
        (T,) [-].
    confidence : float
        [-].

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Low and high ends [rad/s].
    """
    a = 0.5 * (1.0 - confidence)
    return (adev * np.sqrt(dof / stats.chi2.ppf(1.0 - a, dof)), adev * np.sqrt(dof / stats.chi2.ppf(a, dof)))
