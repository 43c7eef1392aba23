"""The hinge's translational compliance in the analytic tier: the anisoelastic torque as
forcing terms of the linearised hinge equation (docs/equations.md, "Hinge compliance").

Under its load -m f the rotor's mass centre, in bar axes, moves from (x_c, ., z_c) to
(x_c - c_r m f_x, ., z_c - c_z m f_z). The hinge torque m x f_z - m z f_x gains

.. math::
    \\tau_a = m^2 (c_z - c_r) f_x f_z
        \\approx \\mathrm{Re}[m^2 \\Delta c\\, f_Z (f_X - i f_Y) e^{i\\psi}],
    \\quad \\Delta c = c_z - c_r,

the lateral unbalance's torque -m z_c (f_X - i f_Y) e^{i psi} with -m z_c replaced by
m^2 Delta c f_Z. Over B its factor is k_B = m^2 Delta c / B [s^2/m^2]. The ODE tier takes the
exact f_x f_z (engine.gyro_ode.hinge_acceleration); here it is cut into the analytic tier's
forcing terms Re[(alpha + beta s) e^{i Omega t}] (engine.gyro_analytic):

* **static x static**: the piece's own slot at omega, -m z_c / B -> -m z_c / B + k_B f_Z.
  Within a ramp the product of two linear forces is quadratic in s; the piece's forcing is
  its chord (engine.analytic._piece_terms), and pieces where both forces ramp are cut
  (split_ramps) so that the chord is within CHORD_RTOL of the product's size.
* **static x line**: each sine line's forcing at omega +- nu times k_B and the piece's
  other force, f_Z(s) for a lateral line, f_X(s) - i f_Y(s) for an axial one: linear in s
  within a piece, so exact (line_units gives the lines' unit terms).
* **line x line**: an axial line times a lateral line, at omega +- nu_z +- nu_l, constant
  over the mission (line_products); at nu_z = nu_l it holds the rectification
  (m^2 Delta c / H)(a_z a_l / 2) cos(phi_z - phi_l). Only between the profile's sine lines:
  a random vibration's realisation (64 lines a window) would make thousands of pairs, and
  independent axes' products have no mean. The tiers' judge allows for what is left out
  (omitted_torque).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from oscbudget.engine.bundles import FORCE_AXES

#: the chord of the product of two ramps within a piece is within this fraction of the
#: product's scale over the mission (split_ramps)
CHORD_RTOL = 1e-4


def k_over_b(mass: np.ndarray, axial: np.ndarray, radial: np.ndarray, B: np.ndarray) -> np.ndarray:
    """k_B = m^2 (c_z - c_r) / B, the anisoelastic torque over B per f_Z f_perp.

    Parameters
    ----------
    mass : numpy.ndarray
        The bar's mass m (n,) [kg].
    axial, radial : numpy.ndarray
        The compliances c_z, c_r (n,) [m/N].
    B : numpy.ndarray
        The bar's moment of inertia about the hinge (n,) [kg m^2].

    Returns
    -------
    numpy.ndarray
        (n,) [s^2/m^2].
    """
    return np.asarray(mass) ** 2 * (np.asarray(axial) - np.asarray(radial)) / np.asarray(B)


def _unit(axis: str, a: np.ndarray, ph: np.ndarray, nu: np.ndarray, omega: np.ndarray,
          up: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The line c a sin(nu t + ph) e^{i psi} as two terms (alpha, Omega): c = -i for a line
    along y (its share of f_X - i f_Y), 1 otherwise; e^{i psi} = up e^{i omega t}."""
    c = -1j if axis == "y" else 1.0
    e = np.exp(1j * ph)
    return ((c * a * e * up / 2j, omega + nu), (-c * a * np.conj(e) * up / 2j, omega - nu))


def line_units(axes: Sequence[str], amp: Sequence[np.ndarray], nu: Sequence[np.ndarray],
               phase: Sequence[np.ndarray], omega: np.ndarray,
               psi0: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every line's unit terms for the static x line products: a lateral line's
    a sin(nu t + phase) e^{i psi} (times k_B f_Z(s) in the piece), an axial line's the same
    (times k_B (f_X(s) - i f_Y(s))), two terms per line.

    Parameters
    ----------
    axes : sequence of str
        x, y or z per line (rx, ry, an angular vibration's, carry no force).
    amp, nu, phase : sequence of numpy.ndarray
        (n,) per line [m/s^2, rad/s, rad].
    omega : numpy.ndarray
        The spin rate (n,) [rad/s].
    psi0 : numpy.ndarray or float
        The spin phase (n,) [rad].

    Returns
    -------
    alpha : numpy.ndarray
        (n, 2V) complex [m/s^2].
    Omega : numpy.ndarray
        (n, 2V) [rad/s].
    axial : numpy.ndarray
        (2V,) int64: 1 where the term multiplies f_Z (a lateral line), 0 where it multiplies
        f_X - i f_Y (an axial line).
    """
    n = np.asarray(omega).size
    up = np.exp(1j * np.asarray(psi0, dtype=float)) * np.ones(n)
    alpha = np.zeros((n, 2 * len(axes)), np.complex128)
    freq = np.zeros((n, 2 * len(axes)))
    flag = np.zeros(2 * len(axes), np.int64)
    for k, axis in enumerate(axes):
        if axis not in FORCE_AXES:  # an angular vibration's line: no force, its terms stay zero
            continue
        for h, (al, om) in enumerate(_unit(axis, amp[k], phase[k], nu[k], omega, up)):
            alpha[:, 2 * k + h] = al
            freq[:, 2 * k + h] = om
            flag[2 * k + h] = 0 if axis == "z" else 1
    return alpha, freq, flag


def line_products(axes: Sequence[str], amp: Sequence[np.ndarray], nu: Sequence[np.ndarray],
                  phase: Sequence[np.ndarray], omega: np.ndarray, kB: np.ndarray,
                  psi0: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The forcing terms of each axial line times each lateral line, k_B f_Z (f_X - i f_Y)
    e^{i psi} with f_Z = a_z sin(nu_z t + phi_z) and f_X - i f_Y = c a_l sin(nu_l t + phi_l):
    four terms a pair, at omega +- nu_z +- nu_l.

    Parameters
    ----------
    axes : sequence of str
        x, y or z per line (rx, ry, an angular vibration's, carry no force).
    amp, nu, phase : sequence of numpy.ndarray
        (n,) per line [m/s^2, rad/s, rad].
    omega : numpy.ndarray
        The spin rate (n,) [rad/s].
    kB : numpy.ndarray
        m^2 (c_z - c_r) / B (n,) [s^2/m^2].
    psi0 : numpy.ndarray or float
        The spin phase (n,) [rad].

    Returns
    -------
    alpha : numpy.ndarray
        (n, 4 P) complex [1/s^2], P the pairs.
    Omega : numpy.ndarray
        (n, 4 P) [rad/s].
    """
    n = np.asarray(omega).size
    up = np.exp(1j * np.asarray(psi0, dtype=float)) * np.ones(n)
    zs = [k for k, a in enumerate(axes) if a == "z"]
    ls = [k for k, a in enumerate(axes) if a in ("x", "y")]
    alpha = np.zeros((n, 4 * len(zs) * len(ls)), np.complex128)
    freq = np.zeros(alpha.shape)
    col = 0
    for kz in zs:
        # a_z sin(nu_z t + phi_z) = (a_z / 2i)(e^{i(nu_z t + phi_z)} - e^{-i(nu_z t + phi_z)})
        ez = np.exp(1j * phase[kz])
        halves_z = ((amp[kz] * ez / 2j, nu[kz]), (-amp[kz] * np.conj(ez) / 2j, -nu[kz]))
        for kl in ls:
            for al, om in _unit(axes[kl], amp[kl], phase[kl], nu[kl], omega, up):
                for az, oz in halves_z:
                    alpha[:, col] = kB * az * al
                    freq[:, col] = om + oz
                    col += 1
    return alpha, freq


def split_ramps(tp: np.ndarray, lev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pieces where f_Z and the lateral force both ramp, cut into equal parts so that the
    product's chord is within CHORD_RTOL of its scale: on a piece whose forces change by
    d_Z and d_perp, the product f_Z f_perp leaves its chord over a part of 1/n of the piece
    by |d_Z d_perp| / (4 n^2) at most; the scale is the larger of the greatest |f_Z f_perp|
    at the piece ends over the mission and, per piece, |d_Z d_perp| / 4 (a quadratic of
    leading coefficient c on [0, 1] reaches |c| / 8: the scale is within twice the product's
    largest magnitude). One count per piece for every sample (the samples' tp may differ).
    The analytic tier's pieces only: it takes no case turn rates.

    Parameters
    ----------
    tp : numpy.ndarray
        (n or 1, n_pieces + 1) boundaries [s].
    lev : numpy.ndarray
        (n or 1, n_pieces, 6) a_z, a_z', a_x, a_x', a_y, a_y' [m/s^2, m/s^3].

    Returns
    -------
    tp, lev : numpy.ndarray
        As given where no piece is cut; else with each cut piece's parts, (n, ...) unless
        both were shared (1, ...).
    """
    L = np.diff(tp, axis=1)
    lz = lev[..., 0]
    lp = lev[..., 2] - 1j * lev[..., 4]
    dz = lev[..., 1] * L
    dp = (lev[..., 3] - 1j * lev[..., 5]) * L
    c = np.abs(dz * dp)
    if not np.any(c > 0):
        return tp, lev
    ends = np.maximum(np.abs(lz * lp), np.abs((lz + dz) * (lp + dp)))
    scale = np.maximum(np.max(ends, axis=-1, keepdims=True), 0.25 * c)
    with np.errstate(invalid="ignore", divide="ignore"):
        need = np.where(c > 0, np.sqrt(c / (4.0 * CHORD_RTOL * scale)), 0.0)
    counts = np.maximum(1, np.ceil(np.max(need, axis=0) - 1e-9)).astype(int)
    if np.all(counts == 1):
        return tp, lev
    n_s = max(tp.shape[0], lev.shape[0])
    tp_b = np.broadcast_to(tp, (n_s, tp.shape[1]))
    lev_b = np.broadcast_to(lev, (n_s, *lev.shape[1:]))
    new_tp, new_lev = [tp_b[:, :1]], []
    for j, k in enumerate(counts):
        t0, t1 = tp_b[:, j:j + 1], tp_b[:, j + 1:j + 2]
        ends_j = t0 + (t1 - t0) * (np.arange(1, k + 1) / k)[None, :]
        ends_j[:, -1] = t1[:, 0]  # the piece's own end, bit for bit
        new_tp.append(ends_j)
        off = (t1 - t0) * (np.arange(k) / k)[None, :]  # (n, k) the parts' starts into the piece
        part = np.repeat(lev_b[:, j:j + 1, :], k, axis=1)
        for q in (0, 2, 4):
            part[..., q] = lev_b[:, j:j + 1, q] + lev_b[:, j:j + 1, q + 1] * off
        new_lev.append(part)
    out_tp = np.ascontiguousarray(np.concatenate(new_tp, axis=1))
    out_lev = np.ascontiguousarray(np.concatenate(new_lev, axis=1))
    return out_tp, out_lev


def omitted_torque(mmdc: np.ndarray, axes: Sequence[str], amp: Sequence[np.ndarray], n_sine: int) -> np.ndarray:
    """A bound on the anisoelastic torque the analytic tier leaves out: the products of line
    pairs with a random vibration's line in them (line_products takes the sine lines'
    pairs only), m^2 |Delta c| (S_z S_perp - S_z,sine S_perp,sine), S the sums of the lines'
    amplitudes along the spin axis and across it.

    Parameters
    ----------
    mmdc : numpy.ndarray
        m^2 (c_z - c_r) (n,) [kg^2 m/N].
    axes : sequence of str
        Each line's case axis, the profile's sine lines first.
    amp : sequence of numpy.ndarray
        Each line's amplitude (n,) [m/s^2].
    n_sine : int
        How many of the lines are the profile's sine lines [-].

    Returns
    -------
    numpy.ndarray
        (n,) [N m].
    """
    n = np.asarray(mmdc).size
    sums = {key: np.zeros(n) for key in ("z", "p", "zs", "ps")}
    for k, (axis, a) in enumerate(zip(axes, amp, strict=True)):
        if axis not in FORCE_AXES:
            continue
        side = "z" if axis == "z" else "p"
        sums[side] = sums[side] + np.abs(a)
        if k < n_sine:
            sums[side + "s"] = sums[side + "s"] + np.abs(a)
    return np.abs(mmdc) * (sums["z"] * sums["p"] - sums["zs"] * sums["ps"])


class ComplianceTerms(NamedTuple):
    """A block's hinge compliance for the tiers: mmdc (n,) m^2 (c_z - c_r) [kg^2 m/N] (the
    ODE tier's torque per f_x f_z); kB (n,) that over B [s^2/m^2]; xu, xw (n, nx), xz (nx,)
    the lines' unit terms for the static x line products (line_units; nx = 0 where no sample
    has unequal compliances); ra, rw (n, 4 P) the sine lines' products (line_products);
    omitted (n,) the bound on the products left out (omitted_torque) [N m]."""

    mmdc: np.ndarray
    kB: np.ndarray
    xu: np.ndarray
    xw: np.ndarray
    xz: np.ndarray
    ra: np.ndarray
    rw: np.ndarray
    omitted: np.ndarray

    @property
    def active(self) -> bool:
        return bool(np.any(self.mmdc != 0))


def compliance_terms(mass: np.ndarray, B: np.ndarray, axial: np.ndarray, radial: np.ndarray, omega: np.ndarray,
                     psi0: np.ndarray, lines: tuple[Sequence[str], Sequence[np.ndarray], Sequence[np.ndarray],
                                                    Sequence[np.ndarray]],
                     n_sine: int) -> ComplianceTerms:
    """The block's ComplianceTerms.

    Parameters
    ----------
    mass, B : numpy.ndarray
        The bar's mass [kg] and inertia about the hinge [kg m^2] (n,).
    axial, radial : numpy.ndarray
        c_z and c_r (n,) [m/N].
    omega, psi0 : numpy.ndarray
        The spin rate [rad/s] and phase [rad] (n,).
    lines : tuple
        (axes, amp, nu, phase) every line, the profile's sine lines first, then a random
        vibration's realisation [-, m/s^2, rad/s, rad].
    n_sine : int
        How many of the lines are the profile's sine lines [-].

    Returns
    -------
    ComplianceTerms
    """
    n = omega.size
    mmdc = np.asarray(mass) ** 2 * (np.asarray(axial) - np.asarray(radial)) * np.ones(n)
    kB = mmdc / B
    axes, amp, nu, ph = lines
    if not np.any(mmdc != 0):
        z = np.zeros((n, 0))
        return ComplianceTerms(mmdc, kB, z.astype(np.complex128), z, np.zeros(0, np.int64),
                               z.astype(np.complex128), z, np.zeros(n))
    xu, xw, xz = line_units(axes, amp, nu, ph, omega, psi0)
    ra, rw = line_products(axes[:n_sine], amp[:n_sine], nu[:n_sine], ph[:n_sine], omega, kB, psi0)
    return ComplianceTerms(mmdc, kB, xu, xw, xz, ra, rw, omitted_torque(mmdc, axes, amp, n_sine))


def steady_forcing(c: ComplianceTerms, mzB: np.ndarray, lev0: np.ndarray,
                   vib: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """What a steady start at t = 0 takes of the compliance, for the solvers that take the
    lateral slot as -m z_c / B and the lines as constant terms (engine.gyro_analytic
    .linear_steady_state, gyro.loop.steady_state): m z_c / B less k_B f_Z(0), and the
    vibration's terms with the static x line products at the force held at t = 0.

    Parameters
    ----------
    c : ComplianceTerms
        The block's.
    mzB : numpy.ndarray
        m z_c / B (n,) [1/m].
    lev0 : numpy.ndarray
        (n or 1, 6) the first piece's a_z, a_z', a_x, a_x', a_y, a_y' [m/s^2, m/s^3].
    vib : tuple
        (ra, rw) the vibration's terms (n, nv) [1/s^2, rad/s].

    Returns
    -------
    mzB_eff : numpy.ndarray
        (n,) [1/m].
    vib : tuple
        (ra, rw) with the static x line products after the given ones.
    """
    if not c.active:
        return mzB, vib
    az = lev0[:, 0]
    ap = lev0[:, 2] - 1j * lev0[:, 4]
    by = np.where(c.xz[None, :] == 1, az[:, None], ap[:, None])
    ra = np.concatenate([vib[0], c.kB[:, None] * by * c.xu], axis=1)
    rw = np.concatenate([vib[1], c.xw], axis=1)
    return np.ascontiguousarray(mzB - c.kB * az), (np.ascontiguousarray(ra), np.ascontiguousarray(rw))
