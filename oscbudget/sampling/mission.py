"""A sampled mission as arrays: piece boundaries and the specific force in each piece.

A piece is an interval over which each specific-force component is linear in time. Segments
give one piece each, plus one for a ramp into the level; a CSV table gives one piece per row
interval. Pieces are the same in number for every sample (a ramp of zero length is a piece
of zero length), so the arrays are rectangular.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oscbudget.config.schema import Dist, MotionSpec, RandomVibration, Segment, Vibration
from oscbudget.engine.vibration import psd_at, reading_windows
from oscbudget.errors import Problem, ProfileError
from oscbudget.sampling import SampleSet, streams


@dataclass(frozen=True)
class MissionArrays:
    """tp : (n or 1, n_pieces + 1) boundaries [s];  lev : (n or 1, n_pieces, 6) with
    a_z, a_z', a_x, a_x', a_y, a_y' at each piece start [m/s^2] and slopes [m/s^3];
    rates : (n or 1, n_pieces, 4) the case turn rate Omega_X, Omega_X', Omega_Y, Omega_Y' at
    each piece start [rad/s] and slopes [rad/s^2] (zero unless a CSV gives rate columns)."""

    tp: np.ndarray
    lev: np.ndarray
    rates: np.ndarray


def mission_arrays(motion: MotionSpec, samples: SampleSet, source: str) -> MissionArrays:
    """The mission of each sample as pieces of linear specific force and turn rate, every
    piece boundary (segment ends, ramp ends, CSV rows) at its sample's drawn time.

    Parameters
    ----------
    motion : MotionSpec
        The profile's motion section.
    samples : SampleSet
        The block's drawn inputs.
    source : str
        The profile's file, named by a drawn segment that cannot be flown.

    Returns
    -------
    MissionArrays
        tp [s], lev [m/s^2, m/s^3] and rates [rad/s, rad/s^2] per piece (see the class).
    """
    if motion.table is not None:
        tab = motion.table
        keep = np.searchsorted(tab.t, motion.duration, side="left") + 1
        t = tab.t[:keep].copy()
        comps = [getattr(tab, k)[:keep].copy() for k in ("a_z", "a_x", "a_y", "rate_x", "rate_y")]
        if t[-1] > motion.duration:  # cut the last interval at the mission's end
            f = (motion.duration - t[-2]) / (t[-1] - t[-2])
            for c in comps:
                c[-1] = c[-2] + f * (c[-1] - c[-2])
            t[-1] = motion.duration
        dt = np.diff(t)
        both = np.empty((1, t.size - 1, 10))
        for k, c in enumerate(comps):
            both[0, :, 2 * k] = c[:-1]
            both[0, :, 2 * k + 1] = np.diff(c) / dt
        out = MissionArrays(tp=t[None, :], lev=np.ascontiguousarray(both[..., :6]),
                            rates=np.ascontiguousarray(both[..., 6:]))
        return with_temperature(out, temperature_pieces(motion))

    n = len(samples)
    segs = motion.segments or ()
    bounds = [np.zeros(n)]
    rows = []
    prev = [np.zeros(n)] * 3
    for i, s in enumerate(segs):
        until = samples.get(s.until)
        ramp = samples.get(s.ramp)
        start = bounds[-1]
        _check_segment(source, i, s, start, until, ramp, samples)
        level = [samples.get(s.a_z), samples.get(s.a_x), samples.get(s.a_y)]
        if isinstance(s.ramp, Dist) or float(s.ramp) > 0:
            safe = np.where(ramp > 0, ramp, 1.0)
            rows.append([(p, np.where(ramp > 0, (lv - p) / safe, 0.0)) for p, lv in zip(prev, level, strict=True)])
            bounds.append(np.minimum(start + ramp, motion.duration))
        rows.append([(lv, np.zeros(n)) for lv in level])
        bounds.append(np.minimum(until, motion.duration))
        prev = level
    bounds[-1] = np.full(n, motion.duration)
    tp = np.stack(bounds, axis=1)
    lev = np.empty((n, len(rows), 6))
    for j, row in enumerate(rows):
        for k, (v0, v1) in enumerate(row):
            lev[:, j, 2 * k] = v0
            lev[:, j, 2 * k + 1] = v1
    return with_temperature(MissionArrays(tp=tp, lev=lev, rates=np.zeros((1, lev.shape[1], 4))),
                            temperature_pieces(motion))


def temperature_pieces(motion: MotionSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The instrument's temperature change from its calibration as pieces linear in time:
    from motion.temperature's segments (a ramp from the last level, 0 K before the first; the
    last level held to the end) or the table's dT column (linear between rows).

    Parameters
    ----------
    motion : MotionSpec
        The profile's motion section.

    Returns
    -------
    (t0, dT0, slope) or None
        Each piece's start [s] (the first 0), its dT there [K] and its slope [K/s]; None
        where the mission stays at the calibration's temperature (nothing changes).
    """
    if not motion.has_temperature:
        return None
    if motion.temperature is None:
        tab = motion.table
        assert tab is not None and tab.dT is not None
        t, v = tab.t, tab.dT
        return t[:-1].copy(), v[:-1].copy(), np.diff(v) / np.diff(t)
    starts, levels, slopes = [], [], []
    prev_until, prev_dT = 0.0, 0.0
    for s in motion.temperature:
        if s.ramp > 0:
            starts.append(prev_until)
            levels.append(prev_dT)
            slopes.append((s.dT - prev_dT) / s.ramp)
        starts.append(prev_until + s.ramp)
        levels.append(s.dT)
        slopes.append(0.0)
        prev_until, prev_dT = s.until, s.dT
    return np.asarray(starts), np.asarray(levels), np.asarray(slopes)


def with_temperature(m: MissionArrays, temp: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> MissionArrays:
    """The mission with the temperature's change in lev's columns 6 and 7 (dT [K] at each
    piece's start and its slope [K/s]), the pieces cut at the temperature's own breaks; the
    mission unchanged (six columns) where temp is None.

    Parameters
    ----------
    m : MissionArrays
        The mission's force (and rate) pieces.
    temp : tuple or None
        temperature_pieces.

    Returns
    -------
    MissionArrays
    """
    if temp is None:
        return m
    t0, v0, sl = temp
    rows = max(m.tp.shape[0], m.lev.shape[0])
    tp_b = np.broadcast_to(m.tp, (rows, m.tp.shape[1]))
    end = tp_b[:, -1:]
    cuts = np.broadcast_to(t0[None, 1:], (rows, t0.size - 1))
    cuts = np.minimum(cuts, end)  # a break past the mission's end: a piece of no length there
    new = np.sort(np.concatenate([tp_b, cuts], axis=1), axis=1, kind="stable")
    if rows == 1:
        new = np.unique(new)[None, :]
    starts = new[:, :-1]
    lev_b = np.broadcast_to(m.lev, (rows, *m.lev.shape[1:]))
    rates_b = np.broadcast_to(m.rates, (rows if m.rates.shape[0] > 1 else 1, *m.rates.shape[1:]))
    n_new = starts.shape[1]
    lev = np.empty((rows, n_new, 8))
    rates = np.empty((rates_b.shape[0], n_new, 4))
    for r in range(rows):
        p = np.clip(np.searchsorted(tp_b[r], starts[r], side="right") - 1, 0, lev_b.shape[1] - 1)
        ds = starts[r] - tp_b[r, p]
        for c in (0, 2, 4):
            lev[r, :, c] = lev_b[r, p, c] + lev_b[r, p, c + 1] * ds
            lev[r, :, c + 1] = lev_b[r, p, c + 1]
        if r < rates.shape[0]:
            for c in (0, 2):
                rates[r, :, c] = rates_b[r, p, c] + rates_b[r, p, c + 1] * ds
                rates[r, :, c + 1] = rates_b[r, p, c + 1]
        k = np.clip(np.searchsorted(t0, starts[r], side="right") - 1, 0, t0.size - 1)
        lev[r, :, 6] = v0[k] + sl[k] * (starts[r] - t0[k])
        lev[r, :, 7] = sl[k]
    return MissionArrays(tp=np.ascontiguousarray(new), lev=lev, rates=rates)


def _check_segment(source: str, i: int, s: Segment, start: np.ndarray, until: np.ndarray,
                   ramp: np.ndarray, samples: SampleSet) -> None:
    """A drawn segment must end after it starts and ramp for less than its length."""
    path = f"motion.segments[{i}]"
    checks = (
        ("until", until <= start, lambda k: f"an end of {until[k]:g} s, not after the segment's start ({start[k]:g} s)"),
        ("ramp", ramp >= until - start, lambda k: f"a ramp of {ramp[k]:g} s, not shorter than its segment "
                                                  f"({until[k] - start[k]:g} s)"),
    )
    for key, bad, what in checks:
        hits = np.nonzero(bad)[0]
        if hits.size:
            k = hits[0]
            src = getattr(s, key)
            raise ProfileError([Problem(f"{path}.{key}", src.line if isinstance(src, Dist) else None,
                                        f"{streams.sample_name(samples.index[k])} drew {what(k)}; narrow the distributions")],
                               source)


#: lines per window of a random vibration's realisation
RANDOM_LINES = 64


def line_axis(axis: str, kind: str) -> str:
    """A line's axis as the engines take it: x, y, z for a specific force along the case
    axis; rx, ry for the case's angular rate about x or y (an angular vibration)."""
    return axis if kind == "force" else "r" + axis


def sine_lines(vibration: tuple[Vibration, ...],
               samples: SampleSet) -> tuple[list[str], list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """The profile's sine vibrations as the engines' lines, amplitude sin(nu t + phase) per
    sample: a specific force [m/s^2] (axis x, y, z) or an angular rate [rad/s] (rx, ry). An
    angle theta0 sin(nu t + phi) is the rate nu theta0 sin(nu t + phi + pi / 2).

    Parameters
    ----------
    vibration : tuple of Vibration
        motion.vibration's sine lines.
    samples : SampleSet
        The block's drawn inputs.

    Returns
    -------
    axes : list of str
        Each line's axis (line_axis).
    amplitude, nu, phase : list of numpy.ndarray
        Each line's (n,) amplitude [m/s^2 or rad/s], frequency [rad/s] and phase [rad].
    """
    axes, amp, nus, phs = [], [], [], []
    for v in vibration:
        a, nu, ph = samples.get(v.amplitude), samples.get(v.frequency), samples.get(v.phase)
        if v.kind == "angle":
            a, ph = a * nu, ph + 0.5 * np.pi
        axes.append(line_axis(v.axis, v.kind))
        amp.append(a)
        nus.append(nu)
        phs.append(ph)
    return axes, amp, nus, phs


def random_lines(random: tuple[RandomVibration, ...], seed: int, samples: SampleSet,
                 omega: np.ndarray) -> tuple[list[str], list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """One realisation per sample of every random vibration, as sine lines.

    In each window the instrument reads (reading_windows), RANDOM_LINES lines in equal bins:
    the frequency uniform within its bin, the phase uniform, the amplitude sqrt(2 S(nu) df)
    with df the bin's width in Hz, so that the mean square and, over the frequency draw, the
    mean square through any transfer function come out as the PSD's integral. Sample i draws
    from its own stream (streams.random_vibration), so the realisation depends on the sample
    index only.

    Parameters
    ----------
    random : tuple of RandomVibration
        The profile's random vibrations (motion.vibration's PSDs).
    seed : int
        The run's seed.
    samples : SampleSet
        The block's drawn inputs.
    omega : numpy.ndarray
        The spin rate per sample (n,) [rad/s].

    Returns
    -------
    axes : list of str
        Each line's axis (line_axis).
    amplitude, nu, phase : list of numpy.ndarray
        Each line's (n,) amplitude [m/s^2 or rad/s], frequency [rad/s] and phase [rad].
    """
    axes, amp, nus, phs = [], [], [], []
    for k, rv in enumerate(random):
        u = streams.random_vibration(seed, samples.index, k, (2, len(reading_windows(rv, omega)), RANDOM_LINES))
        for w, (lo, hi) in enumerate(reading_windows(rv, omega)):
            width = (hi - lo) / RANDOM_LINES
            for line in range(RANDOM_LINES):
                nu = lo + (line + u[:, 0, w, line]) * width
                axes.append(line_axis(rv.axis, rv.kind))
                amp.append(np.sqrt(2.0 * psd_at(rv, nu) * width / (2.0 * np.pi)))
                nus.append(nu)
                phs.append(2.0 * np.pi * u[:, 1, w, line])
    return axes, amp, nus, phs


def force_moments(m: MissionArrays, t: np.ndarray, n_mom: int) -> np.ndarray:
    """The moments of the specific force over each output interval, exactly (the force is
    linear within each piece): m_n = int_0^L (L - tau)^n / n! f(t_k + tau) d tau.

    On a part [a, b] of an interval where f = f_a + s (tau - a), with U = L - tau,
    int U^n / n! (f_a + s (L - a - U)) dU over [L - b, L - a], which is
    (f_a + s (L - a)) [U^(n+1) / (n+1)!] - s (n + 1) [U^(n+2) / (n+2)!].

    Parameters
    ----------
    m : MissionArrays
        The block's missions (one row, or one per sample).
    t : numpy.ndarray
        The output times (K + 1,) [s].
    n_mom : int
        Moments per interval [-].

    Returns
    -------
    numpy.ndarray
        (rows, K, n_mom, 3) of a_x, a_y, a_z [m/s^2 s^(n+1)]; one row where every sample's
        mission is the same.
    """
    K = t.size - 1
    # samples whose missions are the same (nothing of the motion dispersed) are done once
    flat = np.concatenate([m.tp, m.lev.reshape(m.lev.shape[0], -1)], axis=1)
    distinct, which = np.unique(flat, axis=0, return_inverse=True)
    out = np.zeros((distinct.shape[0], K, n_mom, 3))
    fact = np.cumprod(np.concatenate([[1.0], np.arange(1.0, n_mom + 3)]))  # 0! .. (n_mom + 2)!
    n_tp = m.tp.shape[1]
    for r, row in enumerate(distinct):
        tp, lev = row[:n_tp], row[n_tp:].reshape(m.lev.shape[1:])
        cuts = np.unique(np.concatenate([t, tp[(tp > t[0]) & (tp < t[-1])]]))
        lo, hi = cuts[:-1], cuts[1:]
        k = np.clip(np.searchsorted(t, lo, side="right") - 1, 0, K - 1)  # nondecreasing, every k present
        p = np.clip(np.searchsorted(tp, lo, side="right") - 1, 0, lev.shape[0] - 1)
        f0 = lev[p][:, [2, 4, 0]] + lev[p][:, [3, 5, 1]] * (lo - tp[p])[:, None]  # a_x, a_y, a_z at lo
        slope = lev[p][:, [3, 5, 1]]
        L = (t[k + 1] - t[k])
        ua, ub = L - (lo - t[k]), L - (hi - t[k])
        starts = np.flatnonzero(np.diff(k, prepend=-1))
        for n in range(n_mom):
            first = (ua ** (n + 1) - ub ** (n + 1)) / fact[n + 1]
            second = (n + 1) * (ua ** (n + 2) - ub ** (n + 2)) / fact[n + 2]
            part = (f0 + slope * ua[:, None]) * first[:, None] - slope * second[:, None]
            out[r, :, n] = np.add.reduceat(part, starts, axis=0)
    return out if out.shape[0] == 1 else out[which.ravel()]
