"""Sensitivity of the metrics to the drawn inputs, from the run's own samples: Spearman rank
correlations, signed and of the input's distance from its median, and first-order Sobol'
indices with their intervals (indices), from the same samples without a design of their own.

A peak is a magnitude: it grows with an input's distance from its median either way, which a
signed correlation does not see (z_c with mean 0, say). So the correlation of that distance
is computed too; the report shows the stronger of the two, marked |d| when it is the
distance's.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import stats as sps


def rank_correlations(inputs: list[str], outputs: list[str],
                      column: Callable[[str], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Spearman's rho of each input with each output, signed and folded (of the input's
    distance from its median), a column read at a time: a run of 1e6 samples holds a few
    columns of ranks, not a copy of the frame.

    Parameters
    ----------
    inputs, outputs : list of str
        Column names.
    column : callable
        column(name) -> the column's values over the samples [any unit].

    Returns
    -------
    signed, folded : numpy.ndarray
        (len(inputs), len(outputs)) [-], NaN where a column is constant.
    """
    y = [_centred_ranks(column(h)) for h in outputs]
    signed, folded = np.empty((len(inputs), len(outputs))), np.empty((len(inputs), len(outputs)))
    for i, name in enumerate(inputs):
        x = column(name)
        for rho, v in ((signed, x), (folded, np.abs(x - np.median(x)))):
            r = _centred_ranks(v)
            rho[i] = [_correlation(r, ry) for ry in y]
    return signed, folded


def _centred_ranks(v: np.ndarray) -> np.ndarray:
    r = sps.rankdata(v)
    return r - r.mean()


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's correlation of two centred columns (Spearman's of the ranks)."""
    den = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b) / den if den > 0 else math.nan


#: half-samples drawn for a first-order index's interval, and the interval's confidence.
#: A half's estimate differs from the whole's by about the whole's own error (the half's
#: variance, 2 v, less the whole's, v, as the halves overlap the whole), so the whole's
#: estimate plus or minus the halves' spread times the normal quantile is the interval.
#: Halves, not the bootstrap's resamples with replacement: a resample's repeated values sit
#: next to each other in rank and pair with themselves, which biases a rank-neighbour
#: estimator upward.
HALVES, INDEX_CONFIDENCE = 200, 0.95


def first_order(x: np.ndarray, y: np.ndarray) -> float:
    """The first-order Sobol' index of y on x from the given sample: the rank estimator of
    Gamboa, Klein and Lagnoux (2022). Sorted by x, each y is paired with the y of the next
    rank (the last with the first); the pairs' covariance over y's variance estimates
    Var(E[y | x]) / Var(y), consistently whatever the model, with no design of its own.

    Parameters
    ----------
    x, y : numpy.ndarray
        (N,) the input and the output over the samples [any unit].

    Returns
    -------
    float
        [-]; NaN where y is constant.
    """
    return float(_estimates(np.argsort(x, kind="stable"), y[:, None])[0])


#: the samples the indices are estimated over (the run's first ones): their 95 % intervals
#: are about +-0.03 wide there, and each index costs HALVES sorts of its input
INDEX_SAMPLES = 10_000


def _estimates(order: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """first_order for every output column of Y (n, n_out) at once, the inputs' order given."""
    return _neighbour_ratio(Y[order], axis=0)


def _neighbour_ratio(ys: np.ndarray, axis: int) -> np.ndarray:
    """The covariance of rank neighbours over the variance, along axis of ys sorted by the input."""
    m = ys.mean(axis=axis)
    var = np.mean(ys * ys, axis=axis) - m * m
    cov = np.mean(ys * np.roll(ys, -1, axis=axis), axis=axis) - m * m
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(var > 0, cov / np.where(var > 0, var, 1.0), np.nan)


def _halves(n: int, seed: int) -> np.ndarray | None:
    """HALVES random halves of n samples as a (HALVES, n) mask, shared by every input and
    output (None below 8 samples, too few to halve)."""
    if n < 8:
        return None
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,)))
    keys = rng.random((HALVES, n))
    return keys < np.partition(keys, n // 2, axis=1)[:, n // 2 : n // 2 + 1]


def _half_estimates(order: np.ndarray, halves: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """first_order of every output on each half (HALVES, n_out): a half sorted by the input
    is the whole's order with the others left out, so no half is sorted again."""
    out = np.empty((halves.shape[0], Y.shape[1]))
    for lo in range(0, halves.shape[0], 25):  # 25 halves at a time: (25, n / 2, n_out) values
        mask = halves[lo:lo + 25][:, order]
        pick = np.broadcast_to(order, mask.shape)[mask].reshape(mask.shape[0], -1)
        out[lo:lo + 25] = _neighbour_ratio(Y[pick], axis=1)
    return out


def _num(v: float) -> float | None:
    """A finite value as a float, else None (JSON's null)."""
    return float(v) if math.isfinite(v) else None


def indices(inputs: list[str], outputs: list[str], column: Callable[[str], np.ndarray], seed: int) -> dict:
    """Every output's sensitivity to every input from the run's own samples (at most
    INDEX_SAMPLES of them): Spearman's rho, signed and of the input's distance from its
    median, and the first-order Sobol' index (first_order) with its interval
    (the spread of HALVES random halves' estimates, the halves shared by the outputs).

    Parameters
    ----------
    inputs, outputs : list of str
        Column names.
    column : callable
        column(name) -> its values over the samples [any unit].
    seed : int
        The halves' stream.

    Returns
    -------
    dict
        output -> input -> rank_correlation, rank_correlation_of_distance, first_order,
        first_order_ci [-] (None where it cannot be had), and the estimator's name and the
        samples under "method".
    """
    Y = np.stack([column(h)[:INDEX_SAMPLES] for h in outputs], axis=1)
    n = Y.shape[0]
    signed, folded = rank_correlations(inputs, outputs, lambda name: column(name)[:INDEX_SAMPLES])
    z = float(sps.norm.ppf(0.5 + INDEX_CONFIDENCE / 2))
    halves = _halves(n, seed)
    out: dict = {h: {} for h in outputs}
    for i, name in enumerate(inputs):
        x = column(name)[:INDEX_SAMPLES]
        order = np.argsort(x, kind="stable")
        est = _estimates(order, Y)
        lo = hi = np.full(len(outputs), np.nan)
        if halves is not None:
            sd = np.std(_half_estimates(order, halves, Y), axis=0, ddof=1)
            lo, hi = est - z * sd, est + z * sd
        for j, h in enumerate(outputs):
            out[h][name] = {"rank_correlation": _num(signed[i, j]), "rank_correlation_of_distance": _num(folded[i, j]),
                            "first_order": _num(est[j]), "first_order_ci": [_num(lo[j]), _num(hi[j])]}
    return {"method": {"first_order": "rank estimator of Gamboa, Klein and Lagnoux (2022) on the given sample; "
                                      f"{INDEX_CONFIDENCE:.0%} interval from {HALVES} random halves",
                       "samples": n},
            "metrics": out}
