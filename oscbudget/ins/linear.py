"""Platform error models as linear systems, discretised exactly at the output step.

Two models, both in the psi-angle form (the platform's attitude error psi is taken relative
to the *computed* navigation frame, so position errors feed back only through gravity):

single_axis  states S, v, psi, b (the seed's Fig. 4 as one channel):

    S' = v,   v' = g psi - W_s^2 S + b + g u_d,   psi' = u_r,   b' = 0

two_axis  a local-level, north-pointing platform at rest at latitude L, NED axes; states
r_N, r_E, v_N, v_E, psi_N, psi_E, psi_D, b_N, b_E:

    r' = v
    v_N' =  g psi_E - 2 Omega sin L v_E - W_s^2 r_N + b_N + g u_dE
    v_E' = -g psi_N + 2 Omega sin L v_N - W_s^2 r_E + b_E - g u_dN
    psi' = -Omega_ie x psi + u_r,      Omega_ie = Omega (cos L, 0, -sin L)

u_d is a displacement gyro's indicated angle error (an offset of the platform from the
frame the gyro holds, so it adds to the tilt but is not rotated by Earth rate), u_r a rate
gyro's indicated rate error (a drift), both about the north and east axes. In complex form
z = r_N + i r_E obeys z'' - 2 i Omega sin L z' + W_s^2 z = forcing: the Foucault pendulum.
Its free oscillation is the Schuler oscillation at sqrt(W_s^2 + (Omega sin L)^2) in a plane
that turns at exactly Omega sin L (the Foucault period 2 pi / (Omega sin L)). The platform
tilt against the true vertical is phi = psi + d_theta + u_d with the position-error angle
d_theta = (r_E / R, -r_N / R, .): the same model in the phi-angle form (tested).

A step of length L is exact in the homogeneous part (matrix exponential) and takes the
gyro input through its moments m_n = int_0^L (L - tau)^n / n! u(tau) d tau:

    x(L) = e^{F L} x(0) + sum_n F^n G m_n,   truncated after n = 4

(relative error about (W_s L)^5 / 120: 2e-8 at L = 60 s). White accelerometer noise enters
through the exact (Van Loan) covariance of the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

#: Earth's rotation rate (WGS 84) [rad/s]
EARTH_RATE = 7.292115e-5
#: the gyro case's X axis, pointing (its Y axis follows, right-handed with Z up)
MOUNTS = ("east", "north", "west", "south")


@dataclass(frozen=True)
class LinearIns:
    """A platform error model x' = F x + G u (+ white noise on the velocities).

    F : (d, d);  G : (d, n_u) for the gyro inputs about north and east (two_axis) or the
    one axis (single_axis);  names : (d,) state names;  pos, vel, psi, bias : state
    indices of the horizontal position, velocity, tilt and accelerometer bias, one per
    channel;  tilt : (n_c, d) map from the state to the platform tilt per channel (without
    a displacement gyro's offset, which `tilt_gyro` (n_c, n_u) adds);  radius [m].
    """

    F: np.ndarray
    G: np.ndarray
    names: tuple[str, ...]
    pos: tuple[int, ...]
    vel: tuple[int, ...]
    psi: tuple[int, ...]
    bias: tuple[int, ...]
    tilt: np.ndarray
    tilt_gyro: np.ndarray
    channels: tuple[str, ...]

    @property
    def dim(self) -> int:
        return self.F.shape[0]


def single_axis_model(gravity: float, radius: float, rate_mode: bool) -> LinearIns:
    """The seed's single-axis loop; the same loop as engine.schuler, in psi form.

    Parameters
    ----------
    gravity : float
        [m/s^2].
    radius : float
        [m].
    rate_mode : bool
        The gyro's output is a drift the platform integrates.

    Returns
    -------
    LinearIns
    """
    w2 = gravity / radius
    F = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-w2, 0.0, gravity, 1.0],
                  [0.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 0.0]])
    G = np.zeros((4, 1))
    G[2 if rate_mode else 1, 0] = 1.0 if rate_mode else gravity
    tilt = np.array([[-1.0 / radius, 0.0, 1.0, 0.0]])
    tg = np.array([[0.0 if rate_mode else 1.0]])
    return LinearIns(F, G, ("S", "v", "psi", "b"), (0,), (1,), (2,), (3,), tilt, tg, ("",))


def two_axis_model(gravity: float, radius: float, latitude: float, rate_mode: bool,
                   earth_rate: float = EARTH_RATE) -> LinearIns:
    """The local-level platform with Earth rate (module docstring); inputs u = (u_N, u_E).

    Parameters
    ----------
    gravity : float
        [m/s^2].
    radius : float
        [m].
    latitude : float
        [rad].
    rate_mode : bool
        The gyro's output is a drift the platform integrates.
    earth_rate : float
        [rad/s].

    Returns
    -------
    LinearIns
    """
    w2 = gravity / radius
    sl, cl = earth_rate * np.sin(latitude), earth_rate * np.cos(latitude)
    F = np.zeros((9, 9))
    F[0, 2] = F[1, 3] = 1.0
    F[2, 0] = F[3, 1] = -w2
    F[2, 5], F[3, 4] = gravity, -gravity
    F[2, 3], F[3, 2] = -2.0 * sl, 2.0 * sl
    F[2, 7] = F[3, 8] = 1.0
    om = np.array([cl, 0.0, -sl])
    F[4:7, 4:7] = -_cross(om)
    G = np.zeros((9, 2))
    if rate_mode:
        G[4, 0] = G[5, 1] = 1.0
    else:
        G[2, 1], G[3, 0] = gravity, -gravity
    tilt = np.zeros((2, 9))
    tilt[0, 4], tilt[0, 1] = 1.0, 1.0 / radius
    tilt[1, 5], tilt[1, 0] = 1.0, -1.0 / radius
    tg = np.zeros((2, 2)) if rate_mode else np.eye(2)
    names = ("r_N", "r_E", "v_N", "v_E", "psi_N", "psi_E", "psi_D", "b_N", "b_E")
    return LinearIns(F, G, names, (0, 1), (2, 3), (4, 5), (7, 8), tilt, tg, ("north", "east"))


def _cross(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def gyro_inputs(w_moments: np.ndarray, channels: int, mount: str = "east") -> np.ndarray:
    """The gyro's moments as the model's real inputs: for one channel the Y axis (-Im W,
    as the single-axis loop takes it), for two the errors about north and east with the
    case's X axis pointing `mount` (Y north for X east, ...).

    Parameters
    ----------
    w_moments : numpy.ndarray
        (..., n_mom) complex moments of W = X - i Y, the indicated error about the case axes
        [rad s^k].
    channels : int
        1 or 2 [-].
    mount : str
        Where the case's X axis points.

    Returns
    -------
    numpy.ndarray
        (..., n_mom, n_u) [rad s^k].
    """
    x, y = w_moments.real, -w_moments.imag
    if channels == 1:
        return y[..., None]
    north, east = {"east": (y, x), "north": (x, -y), "west": (-y, -x), "south": (-x, y)}[mount]
    return np.stack([north, east], axis=-1)


@dataclass(frozen=True)
class Step:
    """The exact step of a LinearIns over L [s]: x <- Phi x + sum_n Gam[n] u_n + noise,
    noise ~ N(0, Qd)."""

    Phi: np.ndarray
    Gam: np.ndarray
    Qd: np.ndarray


def discretise(model: LinearIns, L: float, accel_psd: float, n_moments: int) -> Step:
    """The exact step: Phi = e^{F L}; Gam[n] = F^n G; Qd by Van Loan's method from the
    white accelerometer noise on every velocity state.

    Parameters
    ----------
    model : LinearIns
        The platform model.
    L : float
        The step [s].
    accel_psd : float
        The noise's two-sided PSD [(m/s^2)^2 s].
    n_moments : int
        Moments of the input the step takes [-].

    Returns
    -------
    Step
    """
    F = model.F
    d = F.shape[0]
    Phi = expm(F * L)
    Gam = np.empty((n_moments, d, model.G.shape[1]))
    g = model.G
    for n in range(n_moments):
        Gam[n] = g
        g = F @ g
    Qc = np.zeros((d, d))
    for j in model.vel:
        Qc[j, j] = accel_psd
    return Step(Phi, Gam, van_loan(F, Qc, L))


def van_loan(F: np.ndarray, Qc: np.ndarray, L: float) -> np.ndarray:
    """Qd = int_0^L e^{F s} Qc e^{F^T s} ds, from one matrix exponential (Van Loan,
    1978): expm([[-F, Qc], [0, F^T]] L) = [[., Phi^-1 Qd], [0, Phi^T]].

    Parameters
    ----------
    F : numpy.ndarray
        (d, d) [1/s].
    Qc : numpy.ndarray
        (d, d) the white noise's intensity [SI^2 / s].
    L : float
        The step [s].

    Returns
    -------
    numpy.ndarray
        Qd (d, d) [SI^2].
    """
    d = F.shape[0]
    M = np.zeros((2 * d, 2 * d))
    M[:d, :d] = -F
    M[:d, d:] = Qc
    M[d:, d:] = F.T
    E = expm(M * L)
    phi_t = E[d:, d:]
    Qd = phi_t.T @ E[:d, d:]
    return 0.5 * (Qd + Qd.T)


def noise_factor(Qd: np.ndarray, rank: int | None = None) -> np.ndarray:
    """A square root S of a covariance, S S^T = Qd, from its `rank` largest
    eigen-directions.

    Parameters
    ----------
    Qd : numpy.ndarray
        (d, d) [SI^2].
    rank : int, optional
        Directions kept; None: all, 0: the numerical rank.

    Returns
    -------
    numpy.ndarray
        (d, rank) [SI].
    """
    lam, vec = np.linalg.eigh(Qd)
    lam = np.clip(lam, 0.0, None)
    if rank == 0:
        rank = int(np.sum(lam > 1e-12 * lam.max())) if lam.max() > 0 else 0
    keep = slice(lam.size - (lam.size if rank is None else rank), lam.size)
    return vec[:, keep] * np.sqrt(lam[keep])
