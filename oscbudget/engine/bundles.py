"""The named bundles the engines' kernels take and write (numba takes a NamedTuple of arrays
and scalars as one argument; each kernel binds the members it uses once per call)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Outputs(NamedTuple):
    """What an engine writes, per sample: metrics (ns, 5) in metrics.ENGINE_COLUMNS order;
    when their second axis is not empty, the histories at the output times (the indicated
    error W (ns, n_out) complex, the tilt, v and S (ns, n_out)); and when hist_m
    (ns, n_out - 1, N_LIN_MOMENTS) is not empty, the moments of W over each output interval
    about its end (the input of the INS layer, ins.linear)."""

    metrics: np.ndarray
    hist_w: np.ndarray
    hist_tilt: np.ndarray
    hist_v: np.ndarray
    hist_s: np.ndarray
    hist_m: np.ndarray


class Platform(NamedTuple):
    """The single-axis Schuler loop: gravity [m/s^2] and radius [m]; tilt0 and bias (ns,) the
    initial tilt [rad] and accelerometer bias [m/s^2]."""

    gravity: float
    radius: float
    tilt0: np.ndarray
    bias: np.ndarray


#: a vibration line's axis, by its index in Mission.vaxis: the specific force along the case
#: x, y, z, or the case's angular rate about x, y (sampling.mission.line_axis)
LINE_AXES = ("x", "y", "z", "rx", "ry")
#: the lines that carry a specific force (the first three); rx, ry load the rotor with none
FORCE_AXES = LINE_AXES[:3]


class Mission(NamedTuple):
    """The mission in pieces: tp (ns or 1, n_pieces + 1) piece boundaries [s]; lev (ns or 1,
    n_pieces, 6) a_z, a_z', a_x, a_x', a_y, a_y' at each piece start [m/s^2] and slopes
    [m/s^3]; rates (ns or 1, n_pieces, 4) Omega_X, Omega_X', Omega_Y, Omega_Y' [rad/s,
    rad/s^2] (the ODE tier's); vaxis (nv,) 0, 1, 2 for the specific force along x, y, z and
    3, 4 for the case's angular rate about x, y (LINE_AXES), and vamp, vnu, vph (ns,
    nv) the sine lines a = amp sin(nu t + ph) [m/s^2 or rad/s, rad/s, rad] (the ODE tier's); ra, rw (ns, nvib)
    the lines' forcing terms (alpha over B [1/s^2], Omega [rad/s]; the analytic tier's)."""

    tp: np.ndarray
    lev: np.ndarray
    rates: np.ndarray
    vaxis: np.ndarray
    vamp: np.ndarray
    vnu: np.ndarray
    vph: np.ndarray
    ra: np.ndarray
    rw: np.ndarray
