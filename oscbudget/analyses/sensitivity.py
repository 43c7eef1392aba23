"""Sensitivity of the metrics to the drawn inputs, from the run's own samples: Spearman rank
correlations, signed and of the input's distance from its median, and first-order Sobol'
indices with their intervals (indices), from the same samples without a design of their own;
or, from the Saltelli design's rows (run.design: saltelli), first- and total-order indices
with bootstrap intervals (saltelli).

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

from oscbudget.sampling import streams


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
    keys = streams.halves(seed).random((HALVES, n))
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


#: the bootstrap's resamples for the Saltelli design's intervals, and the rows whose
#: Poisson(1) weights are drawn at a time (a fixed block: the weights depend on the seed and
#: the number of samples alone, never on how the run was cut into chunks)
RESAMPLES, WEIGHT_ROWS = 200, 8192


def saltelli(fA: np.ndarray, fB: np.ndarray, fAB: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """First- and total-order Sobol' indices of each factor from the Saltelli design's rows:

        V    = the variance of f over the rows of A and B together
        S_j  = mean(f(B) (f(A_B^j) - f(A))) / V           (Saltelli et al. 2010, their (b))
        ST_j = mean((f(A) - f(A_B^j))^2) / (2 V)          (Jansen 1999)

    f is centred on its mean over A and B first, which leaves every expectation as it is and
    takes the mean's square out of S_j's variance. The intervals are the estimates plus or
    minus the normal quantile times the spread of RESAMPLES Poisson-bootstrap estimates (each
    row weighted by a Poisson(1) draw, as a resample with replacement weights it by a
    binomial one, drawn a block of rows at a time).

    Parameters
    ----------
    fA, fB : numpy.ndarray
        (N,) the output on the rows of A and of B [any unit].
    fAB : numpy.ndarray
        (N, k) the output on the rows of A_B^j, column j for factor j [any unit].
    seed : int
        The bootstrap's stream (streams.bootstrap).

    Returns
    -------
    dict
        first_order, total_order (k,) and their intervals first_order_ci, total_order_ci
        (k, 2) [-]; NaN where f is constant, the intervals NaN below 8 rows.
    """
    n, k = fAB.shape
    c = (fA.sum() + fB.sum()) / (2 * n)
    rng = streams.bootstrap(seed)
    sums = np.zeros((RESAMPLES + 1, 5 + 2 * k))
    for lo in range(0, n, WEIGHT_ROWS):
        a, b = fA[lo:lo + WEIGHT_ROWS] - c, fB[lo:lo + WEIGHT_ROWS] - c
        D = fAB[lo:lo + WEIGHT_ROWS] - fA[lo:lo + WEIGHT_ROWS, None]
        T = np.column_stack([np.ones_like(a), a, b, a * a, b * b, b[:, None] * D, D * D])
        w = np.vstack([np.ones((1, a.size)), rng.poisson(1.0, (RESAMPLES, a.size))])
        sums += w @ T
    W = sums[:, 0]  # a resample of a few rows may weigh them all 0: its estimates are NaN, left out
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (sums[:, 1] + sums[:, 2]) / (2 * W)
        V = (sums[:, 3] + sums[:, 4]) / (2 * W) - mean * mean
        good = V > 1e-24 * np.maximum((sums[:, 3] + sums[:, 4]) / (2 * W), 1e-300)
        V = np.where(good, V, np.nan)[:, None]
        S = sums[:, 5:5 + k] / W[:, None] / V
        ST = sums[:, 5 + k:] / (2 * W[:, None]) / V
    z = float(sps.norm.ppf(0.5 + INDEX_CONFIDENCE / 2))
    out = {}
    for name, est in (("first_order", S), ("total_order", ST)):
        with np.errstate(invalid="ignore", divide="ignore"):
            sd = np.nanstd(est[1:], axis=0, ddof=1) if n >= 8 and good[0] else np.full(k, np.nan)
        out[name] = est[0]
        out[f"{name}_ci"] = np.column_stack([est[0] - z * sd, est[0] + z * sd])
    return out


def saltelli_indices(found: dict, factors: list[str], rows: Callable[[str], tuple], seed: int) -> dict:
    """found (indices) with its first-order indices replaced by the Saltelli design's and the
    total-order ones added (saltelli), over all the design's rows; a factor that is not one
    of found's inputs (the random sources') is added to them without rank correlations.

    Parameters
    ----------
    found : dict
        What indices gave.
    factors : list of str
        The design's factors, in the order of rows' columns.
    rows : callable
        rows(metric) -> (f(A), f(B), f(A_B^j)): (N,), (N,), (N, len(factors)) [any unit].
    seed : int
        The bootstrap's stream.

    Returns
    -------
    dict
        As found, with total_order and total_order_ci beside first_order and first_order_ci.
    """
    n = 0
    for h, by_input in found["metrics"].items():
        fA, fB, fAB = rows(h)
        n = fA.size
        est = saltelli(fA, fB, fAB, seed)
        for i, j in enumerate(factors):
            entry = by_input.setdefault(j, {"rank_correlation": None, "rank_correlation_of_distance": None})
            for key in ("first_order", "total_order"):
                entry[key] = _num(est[key][i])
                entry[f"{key}_ci"] = [_num(v) for v in est[f"{key}_ci"][i]]
    found["method"] = {**found["method"], "design": "saltelli", "saltelli_samples": n, "factors": factors,
                       "first_order": "Saltelli et al. (2010) on the Saltelli design's rows A, B and A_B^j; "
                                      f"{INDEX_CONFIDENCE:.0%} interval from {RESAMPLES} Poisson-bootstrap resamples",
                       "total_order": "Jansen (1999) on the rows A and A_B^j; the same interval"}
    return found
