"""Navigation statistics of a horizontal position error, as an inertial-system review reads
them (Titterton and Weston, Appendix B): CEP50 (the circular error probable, the median radial
error), CEP95 (R95), DRMS and 2DRMS, and the CEP rate, each with its 95 % interval.

The radial error of a sample is r = sqrt(N^2 + E^2) of its signed north and east errors on a
two_axis platform, and |x| on a single_axis one (config.metrics.RADIAL names the metrics).

* **CEP50, CEP95** are the 50th and 95th percentiles of r (numpy's linear interpolation, as
  every percentile in summary.json), with the distribution-free order-statistic interval of
  analyses.stats (the count of samples below the true percentile is binomial).
* **DRMS** = sqrt(mean(r^2)), **2DRMS** twice it. Their interval is that of the mean square,
  a scaled chi-square matched to its first two moments (Satterthwaite and Patnaik): with
  m = mean(r^2) and s^2 the samples' variance of r^2, nu = 2 N m^2 / s^2 degrees of freedom
  and MS in [nu m / chi2_nu(1 - a/2), nu m / chi2_nu(a/2)], then the square root of each end.
  For a normal error of equal sigmas r^2 / sigma^2 is chi-square with 2 degrees of freedom,
  nu = 2 N exactly and the interval is exact; for any error with a finite fourth moment it
  is right as N grows. Why not the plain normal interval on the mean: r^2 is skewed
  (exponential for the textbook case), and at N = 1000 the normal interval misses above 3.5 %
  of the time where 2.5 % is meant, against 2.3 % for this one (measured, 4,000 repetitions).
  nu is estimated from the samples, so the interval is not exact even for a normal error of
  equal sigmas (where nu = 2 N would be): at small N the variance of r^2 is underestimated as
  often as not, and the upper bound falls short. Hence MIN_SAMPLES: below 50 samples no DRMS
  interval is given (null, with a note) and a gate on it is inconclusive. Measured wrong-pass
  rate of a one-sided 0.95 gate with the limit at the true DRMS (20,000 repetitions, +/-0.3 %),
  5 % meant: equal-sigma normal errors 11.2 % at N = 5, 8.4 % at 10, 6.8 % at 20, 6.4 % at 30,
  5.8 % at 50, 5.3 % at 100; a t-distribution of 5 degrees of freedom per axis (heavier
  tails) 17.6, 14.8, 13.9, 12.8, 11.1 and 10.7 %, so the minimum does not make the interval
  hold for heavy tails: it is not distribution-free (about 93 % two-sided coverage at N = 1000).
* **CEP rate**: the least-squares slope of CEP50(t) over the unaided part of the mission
  (`fit_window`), CEP50(t) taken over all the run's samples at the CEP epochs
  (config.metrics.radial_epochs). Its interval is normal, slope +/- z se, with se the bootstrap
  standard error: RATE_RESAMPLES resamples (with replacement) of the first
  min(N, RATE_SAMPLES) samples' radial histories, CEP50(t) and its slope recomputed for each,
  the spread scaled by sqrt(m / N) to the run's N samples (the slope is a linear combination
  of sample medians, whose standard error falls as 1 / sqrt(N)). Normal because a gate then
  takes its bound at any confidence from (slope, se), which summary.json keeps; the
  resamples are drawn from the run's own stream, SeedSequence(seed, spawn_key=(0, 6, j)),
  j the metric's place in RADIAL, never from global state. Below MIN_SAMPLES there is no se
  (null, with a note): the bootstrap of a median over few rows undercovers (a gate with the
  limit at the true rate, CEP50(t) = sqrt(2 ln 2) sigma t with Rayleigh slopes, passed
  wrongly, 5 % meant, 400 repetitions each, +/-1.1 %: 5.8 % at N = 5, 7.5 % at 10, 8.3 % at
  20, 6.2 % at 30, 5.0 % at 50; 19.5 % at N = 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import stats as sps

from oscbudget.analyses.stats import quantile_bounds, quantile_ci
from oscbudget.config.metrics import RADIAL, STATISTICS
from oscbudget.config.profile import fix_epochs
from oscbudget.config.schema import Aiding
from oscbudget.sampling import streams

#: the two-sided confidence of every interval in summary.json
CONFIDENCE = 0.95
#: the samples whose histories the CEP rate's bootstrap resamples, at most
RATE_SAMPLES = 2000
#: the CEP rate's bootstrap resamples
RATE_RESAMPLES = 300
#: the fewest CEP epochs a fit takes
FIT_EPOCHS = 3
#: the fewest samples the DRMS, 2DRMS and CEP-rate intervals are given at (module docstring:
#: below it they undercover, and a gate on them passes wrongly too often); fewer: no interval
MIN_SAMPLES = 50
#: why a DRMS or CEP-rate interval is null below MIN_SAMPLES
FEW_SAMPLES = (f"no interval below {MIN_SAMPLES} samples: the asymptotic interval undercovers there (a gate with the "
               "limit at the true value would pass wrongly more often than its confidence allows)")

#: how summary.json says what the radial error is
RADIAL_TWO_AXIS = "sqrt(north^2 + east^2)"
RADIAL_SINGLE_AXIS = "|x| (single_axis)"
INTERVALS = ("95 % two-sided: cep50 and cep95 distribution-free (order statistics); drms and twice_drms from "
             "the mean square's scaled chi-square (Satterthwaite-Patnaik, nu = 2 N mean(r^2)^2 / var(r^2) estimated, "
             f"so not exact; none below {MIN_SAMPLES} samples); cep_rate normal, slope +/- 1.96 se, se the bootstrap standard "
             f"error of the least-squares slope of CEP50(t) ({RATE_RESAMPLES} resamples of the first "
             f"{RATE_SAMPLES} samples' histories, scaled by sqrt(m / N); none below {MIN_SAMPLES} samples)")


class History(Protocol):
    """Each radial metric's error per sample at the CEP epochs, read an epoch at a time.

    t : (G,) the epochs' times [s];  n : the samples [-]."""

    t: np.ndarray
    n: int

    def epoch(self, metric: str, g: int) -> np.ndarray:
        """The metric's radial error of every sample at epoch g, (n,) [m]."""

    def head(self, metric: str, m: int) -> np.ndarray:
        """The first m samples' radial errors at every epoch, (m, G) [m]."""


def radial_error(north: np.ndarray, east: np.ndarray | None = None) -> np.ndarray:
    """The radial horizontal error: sqrt(north^2 + east^2), or |north| with one channel.

    Parameters
    ----------
    north : numpy.ndarray
        The north (or single_axis) position error, signed [m].
    east : numpy.ndarray, optional
        The east position error, signed [m].

    Returns
    -------
    numpy.ndarray
        [m].
    """
    north = np.asarray(north, dtype=float)
    return np.abs(north) if east is None else np.hypot(north, np.asarray(east, dtype=float))


def percentile(r: np.ndarray, q: float) -> float:
    """The q-th percentile of r, linear interpolation (np.percentile's default) [r's unit]."""
    return float(np.percentile(np.asarray(r, dtype=float), q))


def drms_bounds(r: np.ndarray, confidence: float) -> tuple[float, float | None, float | None]:
    """The DRMS of radial errors and its one-sided bounds, each at `confidence`, from the
    mean square's scaled chi-square (module docstring).

    Parameters
    ----------
    r : numpy.ndarray
        The radial errors [m].
    confidence : float
        Each bound's one-sided confidence (0.975 for a two-sided 95 % interval) [-].

    Returns
    -------
    drms, lower, upper : float, float or None, float or None
        [m]; the bounds None with fewer than MIN_SAMPLES samples.
    """
    r2 = np.square(np.asarray(r, dtype=float))
    n = r2.size
    ms = float(r2.mean())
    value = math.sqrt(ms)
    if n < MIN_SAMPLES:
        return value, None, None
    s2 = float(r2.var(ddof=1))
    if ms == 0.0 or s2 == 0.0:  # every sample alike: no spread, the mean square is known
        return value, value, value
    nu = 2.0 * n * ms * ms / s2
    lower = nu * ms / float(sps.chi2.ppf(confidence, nu))
    upper = nu * ms / float(sps.chi2.ppf(1.0 - confidence, nu))
    return value, math.sqrt(lower), math.sqrt(upper)


def _entry(value: float | None, ci: tuple[float | None, float | None], unit: str, n: int | None = None) -> dict:
    """{value, ci, unit}, and for a DRMS entry of fewer than MIN_SAMPLES samples the note why ci is null."""
    entry = {"value": value, "ci": list(ci), "unit": unit}
    if n is not None and n < MIN_SAMPLES:
        entry["note"] = FEW_SAMPLES
    return entry


def radial_statistics(r: np.ndarray) -> dict[str, dict]:
    """cep50, cep95, drms and twice_drms of radial errors, each {value, ci, unit} with its
    95 % interval (module docstring).

    Parameters
    ----------
    r : numpy.ndarray
        The radial errors of the samples [m].

    Returns
    -------
    dict
        statistic -> {value, ci: [low, high] (None where the samples are too few), unit} [m].
    """
    r = np.asarray(r, dtype=float)
    drms, lo, hi = drms_bounds(r, 1.0 - (1.0 - CONFIDENCE) / 2.0)
    return {
        "cep50": _entry(percentile(r, 50.0), quantile_ci(r, 0.50, CONFIDENCE), "m"),
        "cep95": _entry(percentile(r, 95.0), quantile_ci(r, 0.95, CONFIDENCE), "m"),
        "drms": _entry(drms, (lo, hi), "m", r.size),
        "twice_drms": _entry(2.0 * drms, (None if lo is None else 2.0 * lo, None if hi is None else 2.0 * hi), "m",
                             r.size),
    }


def cep_curve(history: History, metric: str) -> dict[str, list]:
    """CEP50(t) of a radial metric over all the samples, with its 95 % distribution-free
    interval at each CEP epoch.

    Parameters
    ----------
    history : History
        The run's radial errors at the CEP epochs.
    metric : str
        A radial metric (config.metrics.RADIAL).

    Returns
    -------
    dict
        t [s], cep50, lo, hi [m] (lists over the epochs; lo, hi None where the samples are
        too few).
    """
    cep, lo, hi = [], [], []
    for g in range(history.t.size):
        v = history.epoch(metric, g)
        cep.append(percentile(v, 50.0))
        a, b = quantile_ci(v, 0.5, CONFIDENCE)
        lo.append(a)
        hi.append(b)
    return {"t": [float(x) for x in history.t], "cep50": cep, "lo": lo, "hi": hi}


def least_squares_line(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The least-squares line y = intercept + slope t.

    Parameters
    ----------
    t : numpy.ndarray
        (G,) [s].
    y : numpy.ndarray
        (G,) or (B, G) [m]: one line per row.

    Returns
    -------
    slope, intercept : float or numpy.ndarray
        [m/s], [m].
    """
    t = np.asarray(t, dtype=float)
    tc = t - t.mean()
    y = np.asarray(y, dtype=float)
    slope = (y @ tc) / float(tc @ tc)
    intercept = y.mean(axis=-1) - slope * t.mean()
    return slope, intercept


def fit_window(metric: str, t_out: np.ndarray, aiding: Aiding | None) -> tuple[float, float] | None:
    """The unaided part of the mission over which the CEP rate is fitted, (from, to) [s].

    Unaided systems (ins.*, conventional.*) are unaided throughout: the whole mission. The
    aided solution (nav.aided_*) is unaided only through an outage: its CEP rate is that of
    the longest stretch without fixes that holds an outage, from the fix before it (or t = 0)
    up to the output time before the next fix (or the mission's end). The stretch before the
    first fix and those between fixes on schedule are not fitted, whatever the mission's
    length, so an aided run without an outage has no CEP rate (None).

    Parameters
    ----------
    metric : str
        A radial metric (config.metrics.RADIAL).
    t_out : numpy.ndarray
        The run's output times (K + 1,) [s].
    aiding : Aiding or None
        The profile's ins.aiding.

    Returns
    -------
    tuple of float or None
        [s].
    """
    t_out = np.asarray(t_out, dtype=float)
    if not metric.startswith("nav.aided_"):
        return float(t_out[0]), float(t_out[-1])
    if aiding is None:
        return None
    taken = np.zeros(t_out.size, dtype=bool)
    for fix in (aiding.position_fix, aiding.velocity_fix):
        if fix is not None:
            taken |= fix_epochs(t_out, fix.every, aiding.outages)[1]
    marks = np.flatnonzero(taken)
    starts = np.concatenate([[0], marks])  # a free stretch begins at t = 0 or at a fix
    ends = np.concatenate([marks - 1, [t_out.size - 1]])  # ... and lasts to the output before the next fix
    a, b = t_out[starts], t_out[ends]
    # only a stretch through an outage: the one before the first fix, or between fixes on
    # schedule, is how long the schedule leaves the solution free, not an unaided spell
    through = np.zeros(a.size, dtype=bool)
    for lo, hi in aiding.outages:
        through |= (a <= hi + 1e-9) & (b >= lo - 1e-9)
    if not through.any():
        return None
    length = np.where(through, b - a, -np.inf)
    longest = int(np.argmax(length))
    return float(a[longest]), float(b[longest])


@dataclass(frozen=True)
class Rate:
    """The CEP rate of one metric: the slope of CEP50(t) over the fit window and its
    bootstrap standard error.

    slope [m/s], intercept [m], se [m/s] (None where the samples are too few: fewer than MIN_SAMPLES),
    window (from, to) [s], epochs : the CEP epochs fitted [-], n : the samples [-]."""

    slope: float
    intercept: float
    se: float | None
    window: tuple[float, float]
    epochs: int
    n: int

    def bounds(self, confidence: float) -> tuple[float | None, float | None]:
        """The one-sided bounds on the rate, each at `confidence`: slope -/+ z se.

        Parameters
        ----------
        confidence : float
            [-].

        Returns
        -------
        lower, upper : float or None
            [m/s].
        """
        if self.se is None:
            return None, None
        z = float(sps.norm.ppf(confidence))
        return self.slope - z * self.se, self.slope + z * self.se


def rate_stream(seed: int, metric: str) -> np.random.Generator:
    """The CEP rate's bootstrap stream of a metric (sampling.streams.cep_rate):
    SeedSequence(seed, spawn_key=(0, 6, j)), j its place in config.metrics.RADIAL.

    Parameters
    ----------
    seed : int
        The run's seed.
    metric : str
        A radial metric.

    Returns
    -------
    numpy.random.Generator
    """
    return streams.cep_rate(seed, list(RADIAL).index(metric))


def cep_rate(t: np.ndarray, cep50: np.ndarray, head: np.ndarray, n: int, window: tuple[float, float],
             rng: np.random.Generator) -> Rate | None:
    """The CEP rate: the least-squares slope of CEP50(t) over the epochs in the window, and
    its bootstrap standard error from the first samples' histories (module docstring).

    Parameters
    ----------
    t : numpy.ndarray
        (G,) the CEP epochs [s].
    cep50 : numpy.ndarray
        (G,) CEP50 at each, over all the samples [m].
    head : numpy.ndarray
        (m, G) the first m samples' radial errors at each epoch [m].
    n : int
        The samples CEP50 is taken over [-].
    window : tuple of float
        (from, to) [s].
    rng : numpy.random.Generator
        The bootstrap's stream (rate_stream).

    Returns
    -------
    Rate or None
        None where the window holds fewer than FIT_EPOCHS epochs.
    """
    t = np.asarray(t, dtype=float)
    inside = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if inside.sum() < FIT_EPOCHS:
        return None
    tw = t[inside]
    slope, intercept = least_squares_line(tw, np.asarray(cep50, dtype=float)[inside])
    h = np.asarray(head, dtype=float)[:, inside]
    m = h.shape[0]
    se = None
    if m >= 2 and n >= MIN_SAMPLES:
        medians = _resampled_medians(h, rng)
        slopes, _ = least_squares_line(tw, medians)
        se = float(np.std(slopes, ddof=1)) * math.sqrt(m / n)
    return Rate(float(slope), float(intercept), se, (float(tw[0]), float(tw[-1])), int(inside.sum()), int(n))


def _resampled_medians(h: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(RATE_RESAMPLES, G) the median of each epoch's column of h (m, G) over resamples of
    its rows with replacement: each resample is the rows' multiplicities (a multinomial
    count), and its median per column the smallest value whose count reaches half, from one
    sort of each column (the lower median of an even count: a bootstrap's spread does not
    see the difference)."""
    m = h.shape[0]
    order = np.argsort(h, axis=0, kind="stable")
    ranked = np.take_along_axis(h, order, axis=0)
    cols = np.arange(h.shape[1])
    out = np.empty((RATE_RESAMPLES, h.shape[1]))
    for b in range(RATE_RESAMPLES):
        counts = np.bincount(rng.integers(0, m, m), minlength=m)
        k = np.argmax(np.cumsum(counts[order], axis=0) >= (m + 1) // 2, axis=0)
        out[b] = ranked[k, cols]
    return out


def rate_of(history: History, metric: str, t_out: np.ndarray, aiding: Aiding | None, seed: int,
            cep50: np.ndarray | None = None) -> Rate | None:
    """The CEP rate of one radial metric of a run (cep_rate over fit_window).

    Parameters
    ----------
    history : History
        The run's radial errors at the CEP epochs.
    metric : str
        A radial metric.
    t_out : numpy.ndarray
        The run's output times [s].
    aiding : Aiding or None
        The profile's ins.aiding.
    seed : int
        The run's seed.
    cep50 : numpy.ndarray, optional
        CEP50(t) where it is taken already [m].

    Returns
    -------
    Rate or None
        None where the metric has no unaided stretch of FIT_EPOCHS epochs.
    """
    window = fit_window(metric, t_out, aiding)
    if window is None:
        return None
    if cep50 is None:
        cep50 = np.array([percentile(history.epoch(metric, g), 50.0) for g in range(history.t.size)])
    m = min(history.n, RATE_SAMPLES)
    return cep_rate(history.t, cep50, history.head(metric, m), history.n, window, rate_stream(seed, metric))


def navigation_statistics(final: Callable[[str], np.ndarray], names: list[str], history: History | None,
                          t_out: np.ndarray, aiding: Aiding | None, seed: int,
                          two_axis: bool) -> tuple[dict, dict]:
    """summary.json's navigation_statistics and cep_history: each radial metric the run has.

    Parameters
    ----------
    final : callable
        final(metric) -> the radial metric over the samples [m].
    names : list of str
        The run's metrics.
    history : History or None
        The run's radial errors at the CEP epochs (None: the run kept none; no CEP(t), no rate).
    t_out : numpy.ndarray
        The run's output times [s].
    aiding : Aiding or None
        The profile's ins.aiding.
    seed : int
        The run's seed.
    two_axis : bool
        The platform has north and east channels.

    Returns
    -------
    navigation_statistics, cep_history : dict
        metric -> {cep50, cep95, drms, twice_drms, cep_rate: {value, ci, unit}, radial,
        intervals}; metric -> {t, cep50, lo, hi, unit, fit} [SI].
    """
    stats: dict[str, dict] = {}
    curves: dict[str, dict] = {}
    for metric in RADIAL:
        if metric not in names:
            continue
        entry = radial_statistics(final(metric))
        rate, curve = None, None
        if history is not None:
            curve = cep_curve(history, metric)
            rate = rate_of(history, metric, t_out, aiding, seed, np.array(curve["cep50"]))
        entry["cep_rate"] = rate_entry(rate, metric, history is not None)
        stats[metric] = {**entry, "radial": RADIAL_TWO_AXIS if two_axis else RADIAL_SINGLE_AXIS,
                         "intervals": INTERVALS}
        if curve is not None:
            fit = None if rate is None else {"from": rate.window[0], "to": rate.window[1], "slope": rate.slope,
                                             "intercept": rate.intercept}
            curves[metric] = {**curve, "unit": "m", "fit": fit}
    return stats, curves


def rate_entry(rate: Rate | None, metric: str, kept: bool = True) -> dict:
    """navigation_statistics' cep_rate: {value, ci, unit, se}, and where there is none, why.

    Parameters
    ----------
    rate : Rate or None
        The metric's CEP rate.
    metric : str
        Its metric.
    kept : bool
        Whether the run kept the radial history.

    Returns
    -------
    dict
        [m/s].
    """
    if rate is None:
        why = ("the aided solution has no outage of 3 CEP epochs or more (its CEP rate is fitted over an outage only)"
               if kept and metric.startswith("nav.aided_") else "the run kept no radial history")
        return {"value": None, "ci": [None, None], "unit": "m/s", "se": None, "note": why}
    lo, hi = rate.bounds(1.0 - (1.0 - CONFIDENCE) / 2.0)
    entry = {"value": rate.slope, "ci": [lo, hi], "unit": "m/s", "se": rate.se,
             "window": list(rate.window), "epochs": rate.epochs}
    if rate.se is None:
        entry["note"] = FEW_SAMPLES
    return entry


def statistic_bounds(statistic: str, r: np.ndarray, confidence: float) -> tuple[float, float | None, float | None]:
    """A statistic of radial errors (not cep_rate) and its one-sided bounds at `confidence`:
    the percentiles' distribution-free (analyses.stats.quantile_bounds), the DRMS's from the
    mean square's chi-square.

    Parameters
    ----------
    statistic : str
        cep50, cep95, drms or twice_drms (config.metrics.STATISTICS).
    r : numpy.ndarray
        The radial errors [m].
    confidence : float
        Each bound's one-sided confidence [-].

    Returns
    -------
    estimate, lower, upper : float, float or None, float or None
        [m].
    """
    spec = STATISTICS[statistic]
    if spec.percentile is not None:
        lo, hi = quantile_bounds(r, spec.percentile / 100.0, confidence)
        return percentile(r, spec.percentile), lo, hi
    value, lo, hi = drms_bounds(r, confidence)
    k = 2.0 if statistic == "twice_drms" else 1.0
    return k * value, None if lo is None else k * lo, None if hi is None else k * hi


def mean_square_spread(r: np.ndarray) -> tuple[float, float]:
    """The mean square of radial errors and the standard deviation of r^2 over the samples,
    for the samples a DRMS limit needs.

    Parameters
    ----------
    r : numpy.ndarray
        [m].

    Returns
    -------
    mean, std : float
        [m^2].
    """
    r2 = np.square(np.asarray(r, dtype=float))
    return float(r2.mean()), float(r2.std(ddof=1)) if r2.size > 1 else 0.0

