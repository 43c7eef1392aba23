"""Sensitivity of the metrics to the drawn inputs, from the run's own samples: Spearman rank
correlations, signed and of the input's distance from its median.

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
