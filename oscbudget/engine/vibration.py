"""Vibration in closed form: a random vibration's PSD (psd_at) and the windows the
instrument reads it in (reading_windows), the mean square of the steady reading of one sine
line (line_mean_square), the random vibration's expected RMS from its PSD
(vibration_noise_rms), and the bound on what the analytic tier leaves out of the reading
(ripple_bound), which the tiers' judge allows for.

Here, not beside the tiers, because line_mean_square's closed loop is a compiled kernel that
freezes the demodulator's DROP; nothing here reads the profile (a RandomVibration and the
mission's arrays are taken as they are)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from oscbudget.engine.gyro_analytic import linear_steady_state, vibration_terms
from oscbudget.gyro import loop
from oscbudget.gyro.demod import DROP, reading_band
from oscbudget.gyro.params import GyroConstants

if TYPE_CHECKING:
    from oscbudget.config.schema import RandomVibration
    from oscbudget.engine.compliance import ComplianceTerms
    from oscbudget.sampling.mission import MissionArrays


def psd_at(rv: RandomVibration, nu: np.ndarray) -> np.ndarray:
    """The one-sided PSD: straight lines on log-log axes between the breakpoints, zero
    outside them.

    Parameters
    ----------
    rv : RandomVibration
        The random vibration.
    nu : numpy.ndarray
        Angular frequencies [rad/s].

    Returns
    -------
    numpy.ndarray
        S(nu) [(m/s^2)^2/Hz], shaped as nu.
    """
    nu = np.asarray(nu, dtype=float)
    x, y = np.log(rv.nu), np.log(rv.psd)
    inside = (nu >= rv.nu[0]) & (nu <= rv.nu[-1])
    out = np.zeros_like(nu)
    out[inside] = np.exp(np.interp(np.log(nu[inside]), x, y))
    return out


def reading_windows(rv: RandomVibration, omega: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Where the instrument reads a vibration along rv.axis, per sample, cut to the PSD's
    band: axial vibration within reading_band() omega of omega; lateral, which the spin
    turns into nu +- omega, within that of 0 and of 2 omega; an angular one (rv.kind rate)
    within that of 2 omega only, where its lower sideband is read (near 0 the gyro reads
    the case's turn as it is: config.profile refuses an angular sine there).

    Parameters
    ----------
    rv : RandomVibration
        The random vibration.
    omega : numpy.ndarray
        The spin rate per sample (n,) [rad/s].

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        (lo, hi) (n,) per window [rad/s].
    """
    edge = reading_band() * omega
    centres = (2.0 * omega,) if rv.kind == "rate" else (omega,) if rv.axis == "z" else (0.0 * omega, 2.0 * omega)
    return [(np.clip(c - edge, rv.nu[0], rv.nu[-1]), np.clip(c + edge, rv.nu[0], rv.nu[-1])) for c in centres]


def line_mean_square(const: GyroConstants, fp: np.ndarray, fr: np.ndarray, axis: str, nu: np.ndarray,
                     modes: loop.LoopModes | None = None, phase: float = 0.0) -> np.ndarray:
    """M(nu): the time-mean |W|^2 of the steady reading of a unit sine vibration
    sin(nu t + phase) along `axis` (x, y, z; rx, ry an angular vibration of a unit rate: at
    nu = 0 and phase pi / 2 a steady unit rate), per sample and frequency: the analytic tier's terms through the low-pass and the
    scale factor, the squared magnitudes of its components summed. With the loop closed
    (modes), of the platform's drift: each half of the forcing at i nu_h through the loop's
    transfer sum_j rho_j / (i nu_h - lam_j), at i (nu_h - omega), left out where the
    demodulator passes it at less than DROP, as engine.gyro_analytic.closed_loop_piece does.

    Parameters
    ----------
    const : GyroConstants
        The block's gyros.
    fp, fr : numpy.ndarray
        The low-pass's poles and residues (n, n_f) [1/s].
    axis : str
        The case axis: x, y or z.
    nu : numpy.ndarray
        The frequencies (n, k) [rad/s].
    modes : LoopModes, optional
        The closed loop (None: open loop).
    phase : float
        The sine's phase [rad].

    Returns
    -------
    numpy.ndarray
        (n, k) [rad^2 or (rad/s)^2 per (m/s^2)^2, or per (rad/s)^2 for rx, ry].
    """
    n, k = nu.shape
    rep = np.repeat
    one = np.ones(n * k)
    ra, rw = vibration_terms([axis], [one], [nu.ravel()], [phase * one], rep(const.omega, k),
                             rep(const.mxB, k), rep(const.mzB, k), rep(const.K, k))
    if modes is not None:
        return _closed_loop_mean_square(ra, rw, modes.poles, modes.resid, fp, fr, const.omega, k).reshape(n, k)
    _, _, _, ms = linear_steady_state(rep(const.lam, k), rep(const.omega, k), rep(const.b, k), rep(const.K, k),
                                      rep(const.mxB, k), rep(const.mzB, k), one.astype(np.complex128),
                                      np.zeros((1, 6)), np.zeros((1, 4)),
                                      ra, rw, (rep(fp, k, axis=0), rep(fr, k, axis=0)))
    return ms.reshape(n, k) / np.abs(const.gain)[:, None] ** 2


@njit(cache=True, nogil=True)
def _closed_loop_mean_square(ra: np.ndarray, rw: np.ndarray, poles: np.ndarray, resid: np.ndarray, fp: np.ndarray,
                             fr: np.ndarray, omega: np.ndarray, k: int) -> np.ndarray:  # pragma: no cover - compiled
    """line_mean_square's closed loop, point by point (n k points, gyro i // k): each half
    of each forcing term through the loop's transfer, kept where the demodulator passes it at
    DROP or more. Compiled: numpy's version formed (n k, N) arrays for every half and took
    0.7 s of a 1,000-gyro datasheet."""
    out = np.zeros(ra.shape[0])
    nh = 2 * ra.shape[1]
    freq = np.zeros(nh)
    amp = np.zeros(nh, np.complex128)
    for i in range(ra.shape[0]):
        g = i // k
        m = 0  # the components at distinct frequencies: halves at one frequency add before squaring
        for r in range(ra.shape[1]):
            for half in range(2):
                a = 0.5 * ra[i, r] if half == 0 else 0.5 * np.conj(ra[i, r])
                f = rw[i, r] if half == 0 else -rw[i, r]
                s = 1j * f
                t = 0j
                for j in range(poles.shape[1]):
                    t += resid[g, j] / (s - poles[g, j])
                d = 0j
                for q in range(fp.shape[1]):
                    d += fr[g, q] / ((s - 1j * omega[g]) - fp[g, q])
                if abs(d) < DROP:
                    continue
                for q in range(m + 1):
                    if q == m:
                        freq[m] = f
                        amp[m] = t * a
                        m += 1
                        break
                    if freq[q] == f:
                        amp[q] += t * a
                        break
        for q in range(m):
            out[i] += abs(amp[q]) ** 2
    return out


def vibration_noise_rms(random: tuple[RandomVibration, ...], const: GyroConstants, fp: np.ndarray, fr: np.ndarray,
                        modes: loop.LoopModes | None = None,
                        beta: float = 0.0, n_grid: int = 1201) -> np.ndarray:
    """The random vibration's expected RMS of the indicated error, in steady state, per
    sample, from the PSD in closed form (the analytic counterpart of the realisations):
    E|W|^2 = sum over vibrations and reading windows of int 2 S(f) M(f) df, M from
    line_mean_square. Near the resonance (nu = p_d axially; p_d - omega and p_d + omega
    laterally, after the spin's modulation) M is a Lorentzian of half-width zeta p: the
    integral is taken in nu = nu_r + zeta p tan(t), uniform in t, which resolves it with
    n_grid points. With the loop closed, the drift's, whose resonance the servo widens to
    about zeta p + beta.

    Parameters
    ----------
    random : tuple of RandomVibration
        The profile's random vibrations.
    const : GyroConstants
        The block's gyros.
    fp, fr : numpy.ndarray
        The low-pass's poles and residues (n, n_f) [1/s].
    modes : LoopModes, optional
        The closed loop (None: open loop).
    beta : float
        The servo's bandwidth [rad/s].
    n_grid : int
        Points per reading window [-].

    Returns
    -------
    numpy.ndarray
        (n,) [rad or rad/s].
    """
    total = np.zeros(const.omega.size)
    t01 = (np.arange(n_grid) + 0.5) / n_grid
    width = -const.lam.real + (beta if modes is not None else 0.0)
    for rv in random:
        wins = reading_windows(rv, const.omega)
        if rv.kind == "rate":  # the lower sideband nu - omega at p_d
            res, axis = [const.lam.imag + const.omega], "r" + rv.axis
        else:
            res = [const.lam.imag] if rv.axis == "z" else [np.abs(const.lam.imag - const.omega),
                                                           const.lam.imag + const.omega]
            axis = rv.axis
        for (lo, hi), nu_r in zip(wins, res, strict=True):
            tlo, thi = np.arctan((lo - nu_r) / width), np.arctan((hi - nu_r) / width)
            tt = tlo[:, None] + (thi - tlo)[:, None] * t01[None, :]
            grid = nu_r[:, None] + width[:, None] * np.tan(tt)
            jac = width[:, None] / np.cos(tt) ** 2 * (thi - tlo)[:, None] / n_grid
            m = line_mean_square(const, fp, fr, axis, grid, modes)
            total += np.sum(2.0 * psd_at(rv, grid) * m * jac, axis=1) / (2.0 * np.pi)
    return np.sqrt(total)


def ripple_bound(g: dict[str, np.ndarray], const: GyroConstants, mis: MissionArrays, axes: Sequence[str],
                 amp: Sequence[np.ndarray], nu: Sequence[np.ndarray],
                 compliance: ComplianceTerms | None = None) -> np.ndarray:
    """A bound on what the analytic tier leaves out of the reading, per sample: the
    components the low-pass passes at less than DROP, chiefly the static deflection
    m (x_c a_z + z_c a_lat) / (B p^2) at -omega, twice over (2 theta e^{-i psi}), the hinge
    compliance's m^2 |c_z - c_r| a_z a_lat beside m z_c a_lat, and of an angular
    vibration's line the bar's swing at each sideband, A |K w +- nu| / (2 |D(nu +- w)|),
    D(W) = p^2 - W^2 + 2 i zeta p W, whose images at -2 w and beyond are dropped; and with
    a compliance, the line products it leaves out (engine.compliance.omitted_torque, those
    of a random vibration's lines), which may be read whole: their torque T at the hinge's
    resonance at most, theta = T / (B 2 zeta p^2), read as 2 theta.

    Parameters
    ----------
    g : dict
        The gyro's parameters per sample [SI].
    const : GyroConstants
        The block's gyros.
    mis : MissionArrays
        The mission's pieces.
    axes : sequence of str
        Each sine line's case axis.
    amp : sequence of numpy.ndarray
        Each sine line's amplitude (n,) [m/s^2, or rad/s for rx, ry].
    nu : sequence of numpy.ndarray
        Each sine line's frequency (n,) [rad/s].

    Returns
    -------
    numpy.ndarray
        (n,) [the indicated quantity's unit: rad or rad/s].
    """
    lev = mis.lev
    az = np.abs(lev[..., 0]).max(axis=1)
    alat = np.hypot(lev[..., 2], lev[..., 4]).max(axis=1)
    swing = np.zeros_like(az)
    p, zp, w = const.p, const.zeta * const.p, const.omega
    for axis, a, f in zip(axes, amp, nu, strict=True):
        if axis == "z":
            az = az + np.abs(a)
        elif axis in ("x", "y"):
            alat = alat + np.abs(a)
        else:
            for s in (1.0, -1.0):
                W = f + s * w
                swing = swing + 0.5 * np.abs(a) * np.abs(const.K * w + s * f) / np.abs(p**2 - W**2 + 2j * zp * W)
    theta = g["mass"] * (np.abs(g["x_c"]) * az + np.abs(g["z_c"]) * alat) / (g["B"] * const.p**2) + swing
    if compliance is None or not compliance.active:
        return 2.0 * DROP * theta / np.abs(const.gain)
    theta = theta + np.abs(compliance.mmdc) * az * alat / (g["B"] * const.p**2)
    omitted = compliance.omitted / (g["B"] * 2.0 * const.zeta * const.p**2)
    return 2.0 * (DROP * theta + omitted) / np.abs(const.gain)
