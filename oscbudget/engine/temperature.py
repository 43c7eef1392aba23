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
