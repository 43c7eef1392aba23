"""The gyro's datasheet error terms (IEEE Std 813 and 952) as states of the platform's error
model, so that the platform takes them exactly and the filter can carry them.

Per carried case input axis a, the indicated rate error is

    e_a = c_a + g_a + r_a + w_a,     alpha_a' = e_a        (the indicated angle)
    c_a' = 0                         a random constant: bias, turn-on bias, and the scale
                                     factor and misalignment on the platform's steady rate
    g_a' = -g_a / T + w_g            bias instability, first-order Gauss-Markov, stationary
                                     from t = 0: E[g^2] = sigma^2, w_g of intensity 2 sigma^2 / T
    r_a' = w_r                       rate random walk, w_r of intensity K^2
    w_a                              angle random walk, white of intensity N^2

N^2 and K^2 are two-sided densities, the standard's (IEEE Std 952, annex C): the Allan
variance of the reading is N^2 / tau and K^2 tau / 3, and 1 deg/sqrt(h) is 60 deg/h/sqrt(Hz).
A vendor's one-sided density is sqrt(2) larger for the same noise.

The terms are drifts in the standard's model equation (IEEE Std 1431/813): output = input
rate + drift. A platform servoed to null the gyro's output turns at minus its drift, so -e
enters psi' through the model's input map G, which takes the platform's drift (the tiers' W
times navigation.flight.platform_sign). A displacement gyro read open loop offsets the tilt by
minus its indicated angle, so there -alpha enters as the model's u_d. The servo's own dynamics (its bandwidth, tens of rad/s
against the Schuler loop's 1.2e-3 rad/s) are not in the error terms' path.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from oscbudget.ins.linear import LinearIns, gyro_inputs

#: the noise sources, in the order their draws are taken
SOURCES = ("gyro_arw", "gyro_bias_instability", "gyro_rrw")


@dataclass(frozen=True)
class ErrorStates:
    """Where the error terms sit in an augmented LinearIns: per carried axis (axes) the
    indices of c, g (empty without bias instability), r (empty without rate random walk)
    and alpha; first, the first of them (the base model's dimension); rate_mode, whether the
    gyro's output is a drift (else a displacement gyro's angle)."""

    axes: tuple[str, ...]
    const: tuple[int, ...]
    markov: tuple[int, ...]
    walk: tuple[int, ...]
    angle: tuple[int, ...]
    first: int
    rate_mode: bool = True

    @property
    def block(self) -> list[int]:
        """Every error state, in order."""
        return sorted(self.const + self.markov + self.walk + self.angle)


def axis_map(channels: int, mount: str, axes: tuple[str, ...]) -> np.ndarray:
    """How an indicated error about each case axis reaches the model's inputs.

    Parameters
    ----------
    channels : int
        The model's channels, 1 or 2 [-].
    mount : str
        Where the case's X axis points.
    axes : tuple of str
        The carried case axes ('x', 'y').

    Returns
    -------
    numpy.ndarray
        (n_u, n_axes) [-].
    """
    unit = {"x": 1.0 + 0.0j, "y": -1.0j}  # W = X - i Y of a unit error about each axis
    return np.stack([gyro_inputs(np.array([unit[a]]), channels, mount)[0] for a in axes], axis=1)


def augment(model: LinearIns, rate_mode: bool, mount: str, axes: tuple[str, ...], correlation_time: float,
            walk: bool) -> tuple[LinearIns, ErrorStates]:
    """The model with the error states appended (module docstring).

    Parameters
    ----------
    model : LinearIns
        The platform model.
    rate_mode : bool
        The gyro's output is a drift the platform integrates (else a displacement gyro's
        angle, which offsets the tilt).
    mount : str
        Where the case's X axis points.
    axes : tuple of str
        The carried case axes.
    correlation_time : float
        The Gauss-Markov bias's; 0: none [s].
    walk : bool
        Carry a rate random walk.

    Returns
    -------
    LinearIns
        The augmented model.
    ErrorStates
        Where the states are.
    """
    d0, na = model.dim, len(axes)
    per = 2 + (correlation_time > 0) + walk
    d = d0 + per * na
    M = axis_map(len(model.channels), mount, axes)
    F = np.zeros((d, d))
    F[:d0, :d0] = model.F
    tilt = np.zeros((model.tilt.shape[0], d))
    tilt[:, :d0] = model.tilt
    names = list(model.names)
    idx: dict[str, list[int]] = {"c": [], "g": [], "r": [], "a": []}
    k = d0
    for j, ax in enumerate(axes):
        mine = {"c": k, "a": k + per - 1}
        if correlation_time > 0:
            mine["g"] = k + 1
        if walk:
            mine["r"] = k + 1 + (correlation_time > 0)
        for kind, s in sorted(mine.items(), key=lambda kv: kv[1]):  # the names in the states' order
            idx[kind].append(s)
            names.append(f"gyro_{ {'c': 'bias', 'g': 'markov', 'r': 'walk', 'a': 'angle'}[kind]}_{ax}")
        into = -(model.G @ M[:, j])  # the platform turns at minus the drift
        for kind in ("c", "g", "r"):
            if kind in mine:
                F[mine["a"], mine[kind]] = 1.0
                if rate_mode:
                    F[:d0, mine[kind]] = into
        if "g" in mine:
            F[mine["g"], mine["g"]] = -1.0 / correlation_time
        if not rate_mode:
            F[:d0, mine["a"]] = into
            tilt[:, mine["a"]] = -(model.tilt_gyro @ M[:, j])
        k += per
    G = np.zeros((d, model.G.shape[1]))
    G[:d0] = model.G
    states = ErrorStates(axes, tuple(idx["c"]), tuple(idx["g"]), tuple(idx["r"]), tuple(idx["a"]), d0, rate_mode)
    return replace(model, F=F, G=G, names=tuple(names), tilt=tilt), states


def unit_intensity(model: LinearIns, states: ErrorStates, source: str, rate_mode: bool, mount: str) -> np.ndarray:
    """A noise source's continuous intensity Qc at unit coefficient (N = 1, sigma = 1,
    K = 1), every axis its own realisation.

    Parameters
    ----------
    model : LinearIns
        The platform model.
    states : ErrorStates
        Where the error states are.
    source : str
        One of SOURCES.
    rate_mode : bool
        The gyro's output is a drift the platform integrates.
    mount : str
        Where the case's X axis points.

    Returns
    -------
    numpy.ndarray
        (d, d) [per unit coefficient^2].
    """
    d = model.dim
    Q = np.zeros((d, d))
    if source == "gyro_arw":
        M = axis_map(len(model.channels), mount, states.axes)
        for j, a in enumerate(states.angle):
            v = np.zeros(d)
            v[a] = 1.0
            if rate_mode:
                v[: states.first] = model.G[: states.first] @ M[:, j]
            Q += np.outer(v, v)
    elif source == "gyro_bias_instability":
        tau = -1.0 / model.F[states.markov[0], states.markov[0]]
        for g in states.markov:
            Q[g, g] = 2.0 / tau
    else:
        for r in states.walk:
            Q[r, r] = 1.0
    return Q


def platform_rates(latitude: float, mount: str, earth_rate: float) -> dict[str, float]:
    """The steady inertial rate of a level, north-pointing platform at rest, about the
    gyro's case axes: Earth rate, (Omega cos L, 0, -Omega sin L) in NED, with the case's X
    axis pointing `mount` and Z up.

    Parameters
    ----------
    latitude : float
        [rad].
    mount : str
        Where the case's X axis points.
    earth_rate : float
        [rad/s].

    Returns
    -------
    dict
        'x', 'y', 'z' -> the rate about that case axis [rad/s].
    """
    north, east = earth_rate * np.cos(latitude), 0.0
    M = axis_map(2, mount, ("x", "y"))  # (north, east) = M (x, y), M a rotation
    x, y = M.T @ np.array([north, east])
    return {"x": float(x), "y": float(y), "z": float(earth_rate * np.sin(latitude))}
