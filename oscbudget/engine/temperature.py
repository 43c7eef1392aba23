"""The instrument's temperature (motion.temperature, gyro.temperature_coefficients): what a
change dT from the calibration's temperature does to the gyro's constants, per sample.

    c -> c (1 + k_d dT)          so zeta p -> zeta p (1 + k_d dT), p unchanged
    k -> k (1 + k_s dT)          so p^2 -> p^2 + k k_s dT / B (the rotor detunes)
    x_c -> x_c + k_x dT,  z_c -> z_c + k_z dT

The calibration stays at dT = 0: the reading is U(T) / G(0). The ODE tier takes the maps in
eq. (2) at each stage (engine.ode); the analytic tier holds each piece at one temperature,
its midpoint's, with ramps cut so that no piece spans more than DT_PIECE (split_temperature).
The hinge compliance (gyro.compliance) is left at its calibration value. docs/equations.md,
"Temperature", has the closed forms the tests check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: the largest change of temperature within one of the analytic tier's pieces [K]: each piece
#: is held at its midpoint's, so a reading's error is at most |dU/dT| DT_PIECE / 2 (for OG3 in
#: rate mode 12 ppm of the rate and 0.011 deg of its axis, at -2400 ppm/K and -2.27 deg/K)
DT_PIECE = 0.01


@dataclass(frozen=True)
class TemperatureTerms:
    """Per sample (n,): damping, stiffness [1/K], x_c, z_c [m/K] and scale_factor [1/K]
    (gyro.temperature_coefficients), drawn; active where the mission leaves the calibration's
    temperature and some coefficient is given."""

    damping: np.ndarray
    stiffness: np.ndarray
    x_c: np.ndarray
    z_c: np.ndarray
    scale_factor: np.ndarray
    active: bool

    def ode(self, g: dict[str, np.ndarray], cdamp: np.ndarray) -> np.ndarray:
        """engine.ode.Gyro.tc (n, 4): dc/dT, dk/dT, d(m x_c)/dT, d(m z_c)/dT."""
        n = cdamp.size
        cols = (self.damping * cdamp, self.stiffness * g["stiffness"], g["mass"] * self.x_c, g["mass"] * self.z_c)
        return np.ascontiguousarray(np.stack([np.broadcast_to(c, (n,)) for c in cols], axis=1), dtype=float)

    def analytic(self, g: dict[str, np.ndarray], zeta_p: np.ndarray) -> np.ndarray:
        """engine.analytic.Gyro.tco (n, 4): d(zeta p)/dT, d(p^2)/dT, d(m x_c / B)/dT, d(m z_c / B)/dT."""
        n = zeta_p.size
        cols = (self.damping * zeta_p, self.stiffness * g["stiffness"] / g["B"], g["mass"] * self.x_c / g["B"],
                g["mass"] * self.z_c / g["B"])
        return np.ascontiguousarray(np.stack([np.broadcast_to(c, (n,)) for c in cols], axis=1), dtype=float)


def modal_at(lam: np.ndarray, mxB: np.ndarray, mzB: np.ndarray, tco: np.ndarray,
             dT: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The modal constants at a temperature change (engine.analytic._modal_at, in numpy).

    Parameters
    ----------
    lam : numpy.ndarray
        The calibration's modal eigenvalue -zeta p + i p_d (n,) [1/s].
    mxB, mzB : numpy.ndarray
        m x_c / B, m z_c / B there (n,) [1/m].
    tco : numpy.ndarray
        TemperatureTerms.analytic (n, 4).
    dT : float or numpy.ndarray
        The change [K].

    Returns
    -------
    lam, b, mxB, mzB : numpy.ndarray
        At dT: the eigenvalue [1/s], the modal gain -i / (2 p_d) [s], the offsets over B [1/m].
    """
    zp = -lam.real + tco[:, 0] * dT
    pd = np.sqrt(np.abs(lam) ** 2 + tco[:, 1] * dT - zp**2)
    return -zp + 1j * pd, -0.5j / pd, mxB + tco[:, 2] * dT, mzB + tco[:, 3] * dT


def split_temperature(tp: np.ndarray, lev: np.ndarray, dt_piece: float = DT_PIECE) -> tuple[np.ndarray, np.ndarray]:
    """The analytic tier's pieces: each piece whose temperature ramps is cut into pieces
    spanning at most dt_piece [K] each, and every piece held at its midpoint's temperature
    (column 6 that, column 7 zero). The force stays exact (linear within each piece).

    Parameters
    ----------
    tp : numpy.ndarray
        (rows, n_pieces + 1) boundaries [s].
    lev : numpy.ndarray
        (rows, n_pieces, 8) with the temperature in columns 6, 7 (sampling.mission.with_temperature).

    Returns
    -------
    tp, lev : numpy.ndarray
        The cut pieces, the same number for every row.
    """
    rows = max(tp.shape[0], lev.shape[0])
    tp_b = np.broadcast_to(tp, (rows, tp.shape[1]))
    lev_b = np.broadcast_to(lev, (rows, *lev.shape[1:]))
    L = np.diff(tp_b, axis=1)
    cuts = np.maximum(1, np.ceil(np.abs(lev_b[..., 7]) * L / dt_piece - 1e-9).astype(np.int64)).max(axis=0)
    n_new = int(cuts.sum())
    new_tp = np.empty((rows, n_new + 1))
    new_lev = np.empty((rows, n_new, lev.shape[2]))
    k = 0
    for j, m in enumerate(cuts):
        f = np.arange(m) / m
        s0 = L[:, j, None] * f[None, :]  # each sub-piece's start into the piece
        new_tp[:, k:k + m] = tp_b[:, j, None] + s0
        for c in (0, 2, 4):
            new_lev[:, k:k + m, c] = lev_b[:, j, None, c] + lev_b[:, j, None, c + 1] * s0
            new_lev[:, k:k + m, c + 1] = lev_b[:, j, None, c + 1]
        mid = s0 + 0.5 * L[:, j, None] / m
        new_lev[:, k:k + m, 6] = lev_b[:, j, None, 6] + lev_b[:, j, None, 7] * mid
        new_lev[:, k:k + m, 7] = 0.0
        k += m
    new_tp[:, -1] = tp_b[:, -1]
    return np.ascontiguousarray(new_tp), np.ascontiguousarray(new_lev)


#: Gauss-Legendre nodes on each part of an output interval within one temperature piece
#: (error_moments): exact for a polynomial of degree below 2 * GL_NODES (dT's own moments, of
#: degree n_mom + 1), to rounding for the rate gyro's D(0) / D(T) - 1, whose pole in dT lies
#: |D / (dD/dT)| away (25 K for OG3), far beyond any part's span
GL_NODES = 8


def rate_gain_ratio(D0: np.ndarray, dD: np.ndarray, dT: np.ndarray) -> np.ndarray:
    """A rate gyro's reading of a steady case rate at dT over its calibration's, less one:
    G_r(T) / G_r(0) - 1 = D(0) / D(T) - 1, with D(T) = p^2(T) - omega^2 + 2 i zeta p(T) omega
    = D(0) + dD dT exactly (p^2 and zeta p are linear in dT).

    Parameters
    ----------
    D0 : numpy.ndarray
        D at calibration (n,) [1/s^2], complex.
    dD : numpy.ndarray
        dD/dT = k k_s / B + 2 i omega zeta p k_d (n,) [1/(s^2 K)], complex.
    dT : numpy.ndarray
        (P,) [K].

    Returns
    -------
    numpy.ndarray
        (n, P) [-], complex: a scale (its real part) and a turn of the reading (its phase).
    """
    x = dD[:, None] * dT[None, :]
    return -x / (D0[:, None] + x)


def temperature_at(pieces: tuple[np.ndarray, np.ndarray, np.ndarray], t: np.ndarray) -> np.ndarray:
    """dT at the times t, from the pieces (sampling.mission.temperature_pieces: each piece's
    start [s], dT there [K] and slope [K/s]; the last held on).

    Parameters
    ----------
    pieces : tuple of numpy.ndarray
        (t0, dT0, slope).
    t : numpy.ndarray
        [s].

    Returns
    -------
    numpy.ndarray
        [K].
    """
    t0, v0, sl = pieces
    k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, t0.size - 1)
    return v0[k] + sl[k] * (t - t0[k])


def error_moments(q: Callable[[np.ndarray], np.ndarray], pieces: tuple[np.ndarray, np.ndarray, np.ndarray],
                  t: np.ndarray, n_mom: int, integrate: bool) -> tuple[np.ndarray, np.ndarray]:
    r"""A reading error e(t) = q(dT(t)) (a drift), or its integral from t = 0 (a displacement
    gyro's angle), at the output times and its moments per output interval,

        m_n = \int_0^L (L - \tau)^n / n! e(t_k + \tau) d\tau,

    as the platform's step takes them (ins.linear). Each interval is cut at the temperature's
    breaks, and each part integrated by Gauss-Legendre (GL_NODES): exact where q is linear in
    dT (a reading scale factor k_sf dT), to rounding for rate_gain_ratio. The integral's
    moments follow from the drift's: with E(t) = \int_0^t e,

        m_n[E] = E(t_k) L^(n+1) / (n+1)! + m_(n+1)[e],

    (exchange the order of integration), E(t_k) the sum of the earlier intervals' m_0[e].

    Parameters
    ----------
    q : callable
        dT (P,) [K] -> (n, P) the error per unit of the rate it scales [-].
    pieces : tuple of numpy.ndarray
        sampling.mission.temperature_pieces.
    t : numpy.ndarray
        The output times (K + 1,) [s].
    n_mom : int
        Moments per interval [-].
    integrate : bool
        The integral of q(dT(t)) instead of q itself.

    Returns
    -------
    at_t : numpy.ndarray
        (n, K + 1) e at t [-] (or [s], integrated).
    moments : numpy.ndarray
        (n, K, n_mom) [s^(n+1)] (or [s^(n+2)]).
    """
    K = t.size - 1
    cuts = np.unique(np.concatenate([t, pieces[0][(pieces[0] > t[0]) & (pieces[0] < t[-1])]]))
    lo, hi = cuts[:-1], cuts[1:]
    k = np.clip(np.searchsorted(t, lo, side="right") - 1, 0, K - 1)
    L = t[k + 1] - t[k]
    starts = np.flatnonzero(np.diff(k, prepend=-1))
    x, w = np.polynomial.legendre.leggauss(GL_NODES)
    need = n_mom + 1 if integrate else n_mom
    fact = np.cumprod(np.concatenate([[1.0], np.arange(1.0, need + 1)]))
    mom = None
    for xj, wj in zip(x, w, strict=True):
        s = lo + 0.5 * (xj + 1.0) * (hi - lo)  # the node in each part
        qv = q(temperature_at(pieces, s))
        u = L - (s - t[k])  # L - tau
        if mom is None:
            mom = np.zeros((qv.shape[0], K, need), np.result_type(qv, float))
        for n in range(need):
            mom[:, :, n] += np.add.reduceat(qv * (0.5 * wj * (hi - lo) * u**n / fact[n]), starts, axis=1)
    assert mom is not None
    at = q(temperature_at(pieces, t))
    if not integrate:
        return at, mom
    E = np.concatenate([np.zeros((mom.shape[0], 1), mom.dtype), np.cumsum(mom[:, :, 0], axis=1)], axis=1)
    dt = np.diff(t)
    return E, np.stack([E[:, :-1] * (dt ** (n + 1) / fact[n + 1]) + mom[:, :, n + 1] for n in range(n_mom)], axis=2)
