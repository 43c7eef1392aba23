"""Analytic tier: the exact solution of the linearised hinge equation, demodulated.

Between two events (segment boundaries, ramp ends, CSV rows) the forcing over B is a sum of
real terms Re[(alpha + beta s) e^{i Omega t}], s = t - t_j the time into the piece:

* axial unbalance     m x_c a_z / B                         (Omega = 0)
* lateral unbalance  -m z_c (a_x cos wt + a_y sin wt) / B   = Re[-m z_c (a_x - i a_y)/B e^{iwt}]
* sine vibration      the same products with a sinusoid, at Omega = nu, nu + w, nu - w

Each real term is split into its two halves at +Omega and -Omega. The particular solution of
q' = lam q + b f for a half (alpha + beta s) e^{i nu t} is (d0 + d1 s) e^{i nu t} with

    d1 = b beta / (i nu - lam),   d0 = (b alpha - d1) / (i nu - lam),

and the homogeneous part H_j e^{lam s} takes up the continuity of q (theta and theta')
at every event: this is how a step or a ramp excites the transient at p.

The instrument multiplies theta = 2 Re q by 2 e^{-i w t} and low-passes (gyro.demod). Each
filter input is a term (a0 + a1 s) e^{kappa s}: kappa = lam - i w and conj(lam) - i w for the
homogeneous part, i (nu - w) and -i (nu + w) for each half of the forcing. The filter, in
modal form z_k' = s_k z_k + r_k u, passes each in steady state as its own term; its modes'
homogeneous terms e^{s_k s} take up the continuity of the filter state at an event, which is
how the electronics' settling after a step is carried. Components the filter passes at less
than DROP (a static deflection at -w, the other half of the carrier at -2 w) are left out of
the output, but not of the filter state: their settling after an event is read.
Dividing by the calibrated complex scale factor gives the indicated error W = X - i Y about
the case axes, a sum of terms (c0 + c1 s) e^{kappa s}.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit

from oscbudget.gyro.demod import DROP


@njit(cache=True)
def _add_term(m, kap, c0, c1, k, a0, a1):
    """Append the term (a0 + a1 s) e^{k s}, or merge it into a term with the same exponent."""
    for j in range(m):
        if kap[j] == k:
            c0[j] += a0
            c1[j] += a1
            return m
    kap[m] = k
    c0[m] = a0
    c1[m] = a1
    return m + 1


@njit(cache=True, inline="always")
def _half(alpha, beta, freq, half):
    """One half of the real term Re[(alpha + beta s) e^{i freq t}]: (alpha/2, beta/2, freq) or
    its conjugate's (conj(alpha)/2, conj(beta)/2, -freq)."""
    if half == 0:
        return 0.5 * alpha, 0.5 * beta, freq
    return 0.5 * np.conj(alpha), 0.5 * np.conj(beta), -freq


@njit(cache=True, inline="always")
def _steady_modes(k, a0, a1, L, poles, resid, p0, pl):
    o0 = 0.0j
    o1 = 0.0j
    ekl = np.exp(k * L)
    for j in range(poles.size):
        den = k - poles[j]
        e1 = resid[j] * a1 / den
        e0 = (resid[j] * a0 - e1) / den
        o0 += e0
        o1 += e1
        p0[j] += e0
        pl[j] += (e0 + e1 * L) * ekl
    return o0, o1


@njit(cache=True, inline="always")
def _transfer(k, poles, resid):
    h = 0.0j
    for j in range(poles.size):
        h += resid[j] / (k - poles[j])
    return h


@njit(cache=True)
def _filtered(m, terms, k, a0, a1, L, filt, scratch, inv_gain):
    """Pass the filter input (a0 + a1 s) e^{k s} through the demodulator's low-pass (modes
    filt = (fp, fr)) in steady state: add its share of the filter state at the piece's start
    and end (scratch = (pz0, pzl)), and its output term into terms = (kap, c0, c1) unless the
    filter passes it at less than DROP. The state
    keeps every component, so the settling after an event is right even for those left out:
    a step in a static deflection is read for a while, though the deflection is not."""
    fp, fr = filt
    o0, o1 = _steady_modes(k, a0, a1, L, fp, fr, scratch[0], scratch[1])
    if abs(_transfer(k, fp, fr)) < DROP:
        return m
    return _add_term(m, terms[0], terms[1], terms[2], k, o0 * inv_gain, o1 * inv_gain)


@njit(cache=True)
def oscillogyro_piece(t0, L, modal, inv_gain, forcing, filt, q_start, z, steady, terms, scratch):
    """Terms of the indicated error over one piece, and q and the filter state at its end.

    Parameters
    ----------
    t0, L : float
        The piece's start and length [s].
    modal : tuple
        (lam [1/s], omega [rad/s], b [s]): the modal constants (GyroConstants), complex.
    inv_gain : complex
        1 / the calibrated scale factor [-].
    forcing : tuple
        (ra, rb, rw, nr): the real forcing terms alpha [1/s^2], beta [1/s^3], Omega [rad/s]
        (numpy.ndarray) and how many are used [-].
    filt : tuple
        (fp, fr): the low-pass's poles and residues [1/s] (numpy.ndarray, complex).
    q_start : complex
        The modal coordinate at t0 [rad].
    z : numpy.ndarray
        The filter's state at t0, overwritten with it at t0 + L [rad], complex.
    steady : bool
        The piece starts in its own steady state (no transient of the gyro or the filter).
    terms : tuple
        (kap, c0, c1), filled with the terms' exponents [1/s] and coefficients
        (c0 + c1 s) e^{kap s} [rad or rad/s, per s] (numpy.ndarray, complex).
    scratch : tuple
        (pz0, pzl): scratch of fp's size [rad] (numpy.ndarray, complex).

    Returns
    -------
    n_terms : int
        [-].
    q_end : complex
        The modal coordinate at t0 + L [rad].
    """
    lam, omega, b = modal
    ra, rb, rw, nr = forcing
    fp = filt[0]
    kap, c0, c1 = terms
    pz0, pzl = scratch
    m = 0
    sum_p0 = 0.0j
    sum_pl = 0.0j
    for j in range(fp.size):
        pz0[j] = 0.0
        pzl[j] = 0.0
    for r in range(nr):
        for half in range(2):
            al, be, nu = _half(ra[r], rb[r], rw[r], half)
            if al == 0 and be == 0:
                continue
            den = 1j * nu - lam
            d1 = b * be / den
            d0 = (b * al - d1) / den
            ph0 = np.exp(1j * nu * t0)
            sum_p0 += d0 * ph0
            sum_pl += (d0 + d1 * L) * ph0 * np.exp(1j * nu * L)
            # the filter input 2 theta e^{-i omega t} = 2 (q + conj q) e^{-i omega t}
            k = 1j * (nu - omega)
            ph = np.exp(k * t0)
            m = _filtered(m, terms, k, 2.0 * d0 * ph, 2.0 * d1 * ph, L, filt, scratch, inv_gain)
            k = -1j * (nu + omega)
            ph = np.exp(k * t0)
            m = _filtered(m, terms, k, 2.0 * np.conj(d0) * ph, 2.0 * np.conj(d1) * ph, L, filt, scratch, inv_gain)
    h = 0.0j if steady else q_start - sum_p0
    if h != 0:
        ph = 2.0 * np.exp(-1j * omega * t0)
        m = _filtered(m, terms, lam - 1j * omega, h * ph, 0.0j, L, filt, scratch, inv_gain)
        m = _filtered(m, terms, np.conj(lam) - 1j * omega, np.conj(h) * ph, 0.0j, L, filt, scratch, inv_gain)
    # the filter's own transient takes up the continuity of its state
    for j in range(fp.size):
        hz = 0.0j if steady else z[j] - pz0[j]
        if hz != 0:
            kap[m] = fp[j]
            c0[m] = hz * inv_gain
            c1[m] = 0.0j
            m += 1
        z[j] = hz * np.exp(fp[j] * L) + pzl[j]
    return m, h * np.exp(lam * L) + sum_pl


@njit(cache=True)
def closed_loop_piece(t0, L, spin, loop, filt, forcing, torque, y, steady, terms, scratch):
    """Terms of the platform's drift W = X - i Y over one piece with the loop closed
    (gyro.loop), and the loop's modal state at its end.

    The forcing over B, Re[(alpha + beta s) e^{i nu t}] per real term, is split into its
    halves at +nu and -nu; each half (a0 + a1 s) e^{i nu s} passes through the loop's modes
    y_j' = lam_j y_j + rho_j f in steady state, and the output Y = sum_j y_j = W e^{i psi},
    psi = omega t + psi0 the rotor's angle, gives the drift term at i nu - i omega, left out where the demodulator passes that offset
    from the carrier at less than DROP, exactly as the open loop leaves it out of the
    reading; the modes' own terms e^{lam_j s} take up the continuity of y at the piece's
    start (none with steady).

    Parameters
    ----------
    t0, L : float
        The piece's start and length [s].
    spin : tuple
        (omega [rad/s], e^{i psi0} [-]): the spin rate and the rotor's angle at t = 0, so
        that W = Y e^{-i (omega t + psi0)}.
    loop : tuple
        (poles, resid): the loop's lam_j and rho_j [1/s] (numpy.ndarray, complex).
    filt : tuple
        (fp, fr): the low-pass's poles and residues [1/s] (numpy.ndarray, complex).
    forcing : tuple
        (ra, rb, rw, nr): the real forcing terms alpha [1/s^2], beta [1/s^3], Omega [rad/s]
        (numpy.ndarray) and how many are used [-].
    torque : numpy.ndarray
        (2, N) the gimbal torque's forcing of each mode, at e^{i omega t} and e^{-i omega t}
        (LoopModes.torque times (T / J) e^{i psi0} and its conjugate) [rad/s^2], complex;
        zeros without a torque.
    y : numpy.ndarray
        The modal state at t0, overwritten with it at t0 + L [rad/s], complex.
    steady : bool
        The piece starts in its own steady state.
    terms : tuple
        (kap, c0, c1), filled with the terms' exponents [1/s] and coefficients
        (c0 + c1 s) e^{kap s} [rad or rad/s, per s] (numpy.ndarray, complex).
    scratch : tuple
        (py0, pyl): scratch of the poles' size [rad/s] (numpy.ndarray, complex).

    Returns
    -------
    int
        The number of terms [-].
    """
    poles, resid = loop
    omega, e_psi0 = spin
    fp, fr = filt
    ra, rb, rw, nr = forcing
    kap, c0, c1 = terms
    py0, pyl = scratch
    m = 0
    n = poles.size
    for j in range(n):
        py0[j] = 0.0
        pyl[j] = 0.0
    out = np.exp(-1j * omega * t0) * np.conj(e_psi0)
    for r in range(nr):
        for half in range(2):
            al, be, nu = _half(ra[r], rb[r], rw[r], half)
            if al == 0 and be == 0:
                continue
            k = 1j * nu
            ph = np.exp(k * t0)
            a0 = al * ph
            a1 = be * ph
            o0, o1 = _steady_modes(k, a0, a1, L, poles, resid, py0, pyl)
            ko = k - 1j * omega
            if abs(_transfer(ko, fp, fr)) >= DROP:
                m = _add_term(m, kap, c0, c1, ko, o0 * out, o1 * out)
    for half in range(2):  # the torque's halves, constant at +-omega: per mode its own forcing
        k = 1j * omega if half == 0 else -1j * omega
        ph = np.exp(k * t0)
        ekl = np.exp(k * L)
        o0 = 0.0j
        for j in range(n):
            e0 = torque[half, j] * ph / (k - poles[j])
            o0 += e0
            py0[j] += e0
            pyl[j] += e0 * ekl
        ko = k - 1j * omega
        if o0 != 0 and abs(_transfer(ko, fp, fr)) >= DROP:
            m = _add_term(m, kap, c0, c1, ko, o0 * out, 0.0j)
    for j in range(n):
        hj = 0.0j if steady else y[j] - py0[j]
        if hj != 0:
            kap[m] = poles[j] - 1j * omega
            c0[m] = hj * out
            c1[m] = 0.0j
            m += 1
        y[j] = hj * np.exp(poles[j] * L) + pyl[j]
    return m


@njit(cache=True)
def conventional_piece(t0, w0, w1, cvc, cvk, nc, kap, c0, c1):
    """Terms of a spinning-wheel gyro's drift over one piece.

    Parameters
    ----------
    t0 : float
        The piece's start [s].
    w0, w1 : complex
        The baseband drift W = X - i Y at the piece's start [rad/s] and its slope [rad/s^2].
    cvc, cvk : numpy.ndarray
        The vibration drift terms: coefficient at t = 0 [rad/s] and exponent [1/s], complex.
    nc : int
        How many [-].
    kap, c0, c1 : numpy.ndarray
        Filled with the terms' exponents [1/s] and coefficients (c0 + c1 s) e^{kap s}
        [rad or rad/s, per s], complex.

    Returns
    -------
    int
        The number of terms [-].
    """
    kap[0] = 0.0j
    c0[0] = w0
    c1[0] = w1
    for k in range(nc):
        kap[k + 1] = cvk[k]
        c0[k + 1] = cvc[k] * np.exp(cvk[k] * t0)
        c1[k + 1] = 0.0j
    return nc + 1


def vibration_terms(axes: Sequence[str], amplitude: Sequence[np.ndarray], nu: Sequence[np.ndarray],
                    phase: Sequence[np.ndarray], omega: np.ndarray, mxB: np.ndarray,
                    mzB: np.ndarray, K: np.ndarray, psi0: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Real forcing terms of sine vibrations, two slots per vibration. The vibration is
    a(t) = amplitude sin(nu t + phase) along the case axis, and the forcing over B
    Re[alpha e^{i Omega t}]: along z m x_c a / B (Omega = nu); along x -m z_c a cos(psi) / B,
    halves at nu + w and nu - w; along y -m z_c a sin(psi) / B, halves at nu - w and nu + w;
    psi = w t + psi0 the rotor's angle, so that the half at nu + w carries e^{i psi0} and the
    half at nu - w e^{-i psi0}.

    An angular vibration, the case's rate Omega(t) = amplitude sin(nu t + phase) about x
    (rx) or y (ry), forces through eq. (2)'s turn terms, linearised Re[(K w W - i W')
    e^{i psi}] with W = Omega_X - i Omega_Y: the same halves as the lateral force's, with the
    weight K w + nu at nu + w and K w - nu at nu - w in place of -m z_c / B (W' = i nu W
    for each half). The half at nu - w of a line at nu = 2 w is at w, where a steady rate
    forces: the instrument reads it as the steady rate kappa amplitude, kappa = (K w - 2 w) /
    (2 K w) = (C - A - B) / (2 (B + C - A)), in a direction set by phase - 2 psi0 (docs/physics.md).

    Parameters
    ----------
    axes : sequence of str
        x, y or z per vibration of the specific force; rx or ry per angular vibration.
    amplitude : sequence of numpy.ndarray
        (n,) per vibration [m/s^2, or rad/s for rx, ry].
    nu : sequence of numpy.ndarray
        (n,) per vibration [rad/s].
    phase : sequence of numpy.ndarray
        (n,) per vibration [rad].
    omega : numpy.ndarray
        The spin rate (n,) [rad/s].
    mxB, mzB : numpy.ndarray
        m x_c / B and m z_c / B (n,) [1/m].
    K : numpy.ndarray
        (B + C - A) / B (n,) [-].
    psi0 : numpy.ndarray or float
        The spin phase (n,) [rad].

    Returns
    -------
    alpha : numpy.ndarray
        (n, 2V) complex [1/s^2].
    Omega : numpy.ndarray
        (n, 2V) [rad/s].
    """
    n = omega.size
    alpha = np.zeros((n, 2 * len(axes)), np.complex128)
    freq = np.zeros((n, 2 * len(axes)))
    up = np.exp(1j * np.asarray(psi0, dtype=float))  # the half at nu + w
    for k, axis in enumerate(axes):
        e = np.exp(1j * phase[k])
        A = amplitude[k]
        # the weights of the halves at nu + w and nu - w
        w_up, w_down = (K * omega + nu[k], K * omega - nu[k]) if axis in ("rx", "ry") else (-mzB, -mzB)
        if axis == "z":
            alpha[:, 2 * k] = mxB * (-1j * A * e)
            freq[:, 2 * k] = nu[k]
            freq[:, 2 * k + 1] = nu[k]
        elif axis in ("x", "rx"):
            alpha[:, 2 * k] = w_up * 0.5 * A * (-1j * e) * up
            alpha[:, 2 * k + 1] = w_down * 0.5 * A * (-1j * e) * np.conj(up)
            freq[:, 2 * k] = nu[k] + omega
            freq[:, 2 * k + 1] = nu[k] - omega
        else:
            alpha[:, 2 * k] = w_down * 0.5 * A * e * np.conj(up)
            alpha[:, 2 * k + 1] = -w_up * 0.5 * A * e * up
            freq[:, 2 * k] = nu[k] - omega
            freq[:, 2 * k + 1] = nu[k] + omega
    return alpha, freq


def conventional_drift(mzH: np.ndarray | float, f_x: np.ndarray | float, f_y: np.ndarray | float) -> Any:
    """The drift W = X - i Y of the conventional contrast, a two-axis spinning-wheel
    gyro with the oscillogyro's H_eff and its mass-centre offsets on the spinning part.

    Only the offset along the spin axis, z_c, drifts: under a force f across the axis its
    torque T = -m r_c x f = m z_c (f_Y X - f_X Y) precesses the wheel, T = omega_p x H, at
    omega_p = (m z_c / H)(f_X X + f_Y Y), 90 deg from the torque, about the force's own
    axis. A radial offset x_c on a wheel turns with it: a rotating unbalance, whose torque
    averages to nothing in the case, so it gives no drift (nor does f_Z, along r_c = z_c Z).

    Parameters
    ----------
    mzH : numeric
        m z_c / H [1/(m/s)].
    f_x, f_y : numeric
        The specific force across the spin axis [m/s^2].

    Returns
    -------
    numeric
        W [rad/s], complex.
    """
    return mzH * (f_x - 1j * f_y)


def conventional_vibration_terms(axes: Sequence[str], amplitude: Sequence[np.ndarray], nu: Sequence[np.ndarray],
                                 phase: Sequence[np.ndarray], mzH: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drift terms of the conventional contrast (conventional_drift) under sine
    vibration, two per lateral vibration (e^{+i nu t} and e^{-i nu t}); vibration along the
    spin axis gives none, and has no terms (a random vibration's 64 axial lines would
    otherwise be 128 zero terms the analytic tier steps through). Nor does an angular
    vibration (rx, ry): the wheel is symmetric about its spin axis, so nothing of a case
    rate at 2 w is rectified; it would read the case's turn as its motion.

    Parameters
    ----------
    axes : sequence of str
        x, y or z per vibration.
    amplitude : sequence of numpy.ndarray
        (n,) per vibration [m/s^2].
    nu : sequence of numpy.ndarray
        (n,) per vibration [rad/s].
    phase : sequence of numpy.ndarray
        (n,) per vibration [rad].
    mzH : numpy.ndarray
        m z_c / H (n,) [1/(m/s)].

    Returns
    -------
    coefficient : numpy.ndarray
        At t = 0 (n, 2V) [rad/s], complex; V the lateral vibrations.
    exponent : numpy.ndarray
        (n, 2V) [1/s], complex.
    """
    n = mzH.size
    lateral = [k for k, axis in enumerate(axes) if axis in ("x", "y")]
    coef = np.zeros((n, 2 * len(lateral)), np.complex128)
    kap = np.zeros((n, 2 * len(lateral)), np.complex128)
    for j, k in enumerate(lateral):
        g = conventional_drift(mzH, 1.0, 0.0) if axes[k] == "x" else conventional_drift(mzH, 0.0, 1.0)
        A = amplitude[k]
        coef[:, 2 * j] = g * A * np.exp(1j * phase[k]) / 2j
        coef[:, 2 * j + 1] = -g * A * np.exp(-1j * phase[k]) / 2j
        kap[:, 2 * j] = 1j * nu[k]
        kap[:, 2 * j + 1] = -1j * nu[k]
    return coef, kap


@njit(cache=True)
def linear_steady_state(lam, omega, b, K, mxB, mzB, spin, lev0, rates0, ra_vib, rw_vib, filt):
    """The linear steady state at t = 0 under the force and the case rate there, held (a
    ramp or a CSV row's slope starts at t = 0, it has not been ramping since long), and the
    vibration, per sample: the modal coordinate q (theta = 2 Re q, theta' = 2 Re(lam q)),
    the demodulator low-pass's modes in the case frame zeta_k = z_k e^{i psi0} (every
    component; engine.ode carries them so), the mean demodulated reading u
    (the components the filter all but stops left out: what an alignment averaged over many
    spin periods sees), and ms, the mean square of that reading over time. The turn forcing
    is Re[(K omega W - i W') e^{i omega t}], W = Omega_X - i Omega_Y.

    Parameters
    ----------
    lam, omega, b, K, mxB, mzB : numpy.ndarray
        (n,) as GyroConstants [1/s, rad/s, s, -, 1/m, 1/m].
    spin : numpy.ndarray
        (n,) e^{i psi0}, the rotor's angle at t = 0 [-], complex.
    lev0 : numpy.ndarray
        (n or 1, 6) the first piece's a_z, a_z', a_x, a_x', a_y, a_y' [m/s^2, m/s^3].
    rates0 : numpy.ndarray
        (n or 1, 4) its Omega_X, Omega_X', Omega_Y, Omega_Y' [rad/s, rad/s^2].
    ra_vib, rw_vib : numpy.ndarray
        (n, nv) the vibration forcing terms [1/s^2, rad/s].
    filt : tuple
        (fp, fr): the low-pass's poles and residues (n, nf) [1/s] (numpy.ndarray, complex).

    Returns
    -------
    q : numpy.ndarray
        (n,) [rad], complex.
    z : numpy.ndarray
        (n, nf) [rad], complex.
    u : numpy.ndarray
        (n,) [rad], complex.
    ms : numpy.ndarray
        (n,) [rad^2].
    """
    n = lam.size
    nv = ra_vib.shape[1]
    fp, fr = filt
    nf = fp.shape[1]
    q = np.zeros(n, np.complex128)
    z = np.zeros((n, nf), np.complex128)
    u = np.zeros(n, np.complex128)
    ms = np.zeros(n)
    ra = np.zeros(nv + 2, np.complex128)
    rb = np.zeros(nv + 2, np.complex128)
    rw = np.zeros(nv + 2)
    nmax = 2 + 4 * (nv + 2) + nf
    kap = np.zeros(nmax, np.complex128)
    c0 = np.zeros(nmax, np.complex128)
    c1 = np.zeros(nmax, np.complex128)
    pz0 = np.zeros(nf, np.complex128)
    pzl = np.zeros(nf, np.complex128)
    s = 1 if lev0.shape[0] > 1 else 0
    sr = 1 if rates0.shape[0] > 1 else 0
    for i in range(n):
        j = i * s
        jr = i * sr
        w0 = rates0[jr, 0] - 1j * rates0[jr, 2]
        ra[0] = mxB[i] * lev0[j, 0]
        ra[1] = (-mzB[i] * (lev0[j, 2] - 1j * lev0[j, 4]) + K[i] * omega[i] * w0) * spin[i]
        rw[1] = omega[i]
        for k in range(nv):
            ra[k + 2] = ra_vib[i, k]
            rw[k + 2] = rw_vib[i, k]
        zi = z[i]
        m, q[i] = oscillogyro_piece(0.0, 0.0, (lam[i], omega[i], b[i]), 1.0, (ra, rb, rw, nv + 2), (fp[i], fr[i]),
                                    0.0j, zi, True, (kap, c0, c1), (pz0, pzl))
        u[i] = c0[:m].sum() * np.conj(spin[i])  # the reference turns with the rotor
        for j in range(m):
            ms[i] += c0[j].real ** 2 + c0[j].imag ** 2
    return q, z, u, ms
