"""The instrument's demodulator: pick-off times the spin reference, then a low-pass filter.

The pick-off signal theta(t) is multiplied by 2 cos(psi) and 2 sin(psi), i.e. the complex
u = 2 theta e^{-i psi}, and low-passed. The baseband part of u is the envelope the gyro
reports; the rest sits at -omega (a static deflection), near -2 omega (the other half of
every oscillation near the carrier) and wherever vibration puts it.

The filter is a Bessel (maximally flat group delay) low-pass of order DEMOD_ORDER with its
-3 dB point at omega * DEMOD_BANDWIDTH. Why that choice:

* Bessel keeps the shape of a transient: its step response overshoots by 0.34 % (a
  Butterworth of the same order rings by 16 %), so an envelope that jumps at a force step is
  read as a jump, not inflated by the electronics.
* Order 8 at omega / 6 passes the static component at |H(i omega)| = 1.1e-4 and the 2 omega
  component at 4.5e-7: below DROP, so the analytic tier may leave them out.
* The price is the passband: a detuned gyro's beat at Delta = p_d - omega is read at
  |H(i Delta)| (OG1: -4.1 %), with a group delay of 19 / omega (OG1: 44 ms). Both tiers model
  the filter exactly, so this is a property of the instrument, not a disagreement.

The filter is applied in modal (partial-fraction) form, H(s) = sum_k r_k / (s - s_k): each
mode obeys z_k' = s_k z_k + r_k u and the output is sum_k z_k. H(0) = 1, so the calibrated
scale factors (defined by steady, baseband responses) are unchanged by it.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

#: order of the Bessel low-pass
DEMOD_ORDER = 8
#: -3 dB bandwidth of the low-pass as a fraction of the spin rate
DEMOD_BANDWIDTH = 1.0 / 6.0
#: the analytic tier leaves out components that the filter passes at less than this
DROP = 2e-4


def _prototype() -> tuple[np.ndarray, np.ndarray]:
    """Poles and residues of the Bessel low-pass with its -3 dB point at 1 rad/s."""
    b, a = signal.bessel(DEMOD_ORDER, 1.0, analog=True, norm="mag", output="ba")
    r, p, k = signal.residue(b, a)
    assert k.size == 0 or np.all(k == 0)
    return p.astype(np.complex128), r.astype(np.complex128)


_POLES, _RESIDUES = _prototype()


def filter_modes(omega: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Poles and residues of the demodulator's low-pass, per sample.

    Parameters
    ----------
    omega : numeric
        The spin rate (n,) [rad/s].

    Returns
    -------
    poles, residues : numpy.ndarray
        s_k and r_k (n, DEMOD_ORDER) [1/s], complex.
    """
    wc = np.asarray(omega, dtype=float)[..., None] * DEMOD_BANDWIDTH
    return _POLES * wc, _RESIDUES * wc


def reading_band() -> float:
    """The offset from the carrier beyond which the low-pass passes a component at
    less than DROP: what the instrument can read of a vibration spectrum.

    Returns
    -------
    float
        The offset as a fraction of omega [-].
    """
    x = np.linspace(0.0, 3.0, 30001)
    h = np.abs(response(1j * x / DEMOD_BANDWIDTH, _POLES, _RESIDUES))
    return float(x[np.argmax(h < DROP)])


def group_delay(omega: np.ndarray | float) -> np.ndarray:
    """The low-pass's group delay at zero frequency, -H'(0)/H(0) = sum_k r_k / s_k^2
    (H(0) = 1), about 19 / omega.

    Parameters
    ----------
    omega : numeric
        The spin rate (n,) [rad/s].

    Returns
    -------
    numpy.ndarray
        tau_d (n,) [s].
    """
    poles, res = filter_modes(omega)
    return np.sum(res / poles**2, axis=-1).real


def response(s: np.ndarray | float, poles: np.ndarray, residues: np.ndarray) -> np.ndarray:
    """The filter's transfer function H(s) = sum_k r_k / (s - s_k).

    Parameters
    ----------
    s : numeric
        Complex frequencies [1/s].
    poles, residues : numpy.ndarray
        s_k and r_k (..., n_f) [1/s] (filter_modes).

    Returns
    -------
    numpy.ndarray
        H(s) [-], complex, shaped as s.
    """
    return np.sum(residues / (np.asarray(s)[..., None] - poles), axis=-1)
