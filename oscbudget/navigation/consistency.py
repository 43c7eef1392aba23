"""The filter's consistency over a run: each sample's NEES and squared errors summed per
block (check_sums, block_totals), then tested over the independent samples (sample_tests) and
summarised for summary.json (consistency).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats

from oscbudget.ins.kalman import nees_bounds
from oscbudget.navigation.plan import NavPlan

#: confidence of the NEES bounds
NEES_CONFIDENCE = 0.95


#: how far the mean NEES may lie from the number of assessed states, relatively, before the
#: filter is inconsistent: its sigma right to about 5 %. A filter whose model of the gyro comes
#: from a pilot ensemble (pilot_model) is right to a few per cent, and a test of exactness would
#: fail it at enough samples (transport-aided: 3 % at 1,000, p = 0.003)
NEES_TOLERANCE = 0.10


#: check_sums' entries the run keeps the largest of over its samples, not the sum
LARGEST = ("nees_avg_max",)


def epoch_band(per_epoch: np.ndarray, confidence: float) -> tuple[list[float], float]:
    """The band the fraction of epochs inside their bounds keeps for a consistent filter:
    the central `confidence` interval of a binomial proportion over E_eff epochs, each inside
    with probability `confidence`. Successive epochs' ensemble NEES are correlated (the same
    samples, errors that change slowly), so the epochs count as E_eff = E (1 - rho) / (1 +
    rho) independent ones, rho the lag-1 autocorrelation of the per-epoch NEES (an AR(1)
    series' effective size; rho clipped to [0, 0.98]). E_eff is not a whole number, so the
    proportion is taken as the Beta distribution with the binomial's mean and variance,
    Beta(c (E_eff - 1), (1 - c) (E_eff - 1)), which it approaches for large E_eff without
    its steps.

    Parameters
    ----------
    per_epoch : numpy.ndarray
        The ensemble mean NEES at each assessed epoch (E,) [-].
    confidence : float
        Each epoch's probability of lying inside its bounds [-].

    Returns
    -------
    band : list of float
        [low, high] of the fraction [-].
    e_eff : float
        The effective number of epochs [-].
    """
    e = per_epoch.size
    rho = 0.0
    if e > 2 and np.std(per_epoch) > 0:
        x = per_epoch - per_epoch.mean()
        rho = float(np.clip(np.dot(x[1:], x[:-1]) / np.dot(x, x), 0.0, 0.98))
    e_eff = max(1.0, e * (1.0 - rho) / (1.0 + rho))
    if e_eff <= 1.0 + 1e-9:
        return [0.0, 1.0], e_eff
    a = 0.5 * (1.0 - confidence)
    dist = stats.beta(confidence * (e_eff - 1.0), (1.0 - confidence) * (e_eff - 1.0))
    return [float(dist.ppf(a)), float(dist.ppf(1.0 - a))], e_eff


def windows(p: NavPlan) -> np.ndarray:
    """The stretches of the assessed epochs the consistency test judges apart: the whole
    run, then each outage (a run of scheduled fixes not taken), where a filter that is right
    on average may be optimistic.

    Parameters
    ----------
    p : NavPlan
        The run's navigation plan.

    Returns
    -------
    numpy.ndarray
        (W, E) bool, row 0 every assessed epoch [-].
    """
    e = p.assess.size
    rows = [np.ones(e, dtype=bool)]
    if p.design is not None and p.design.fixes and e:
        gap = ~p.design.fixes[0].taken[p.assess]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], gap.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            row = np.zeros(e, dtype=bool)
            row[a:b] = True
            rows.append(row)
    return np.array(rows)


def check_sums(nees: np.ndarray, nse: np.ndarray, nse_free: np.ndarray,
               stretches: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per sample, what the run's consistency adds up over samples. A sample's sums depend
    on its own values only, so the run's totals do not depend on how it is cut into chunks.

    Parameters
    ----------
    nees : numpy.ndarray
        (n, E) per assessed epoch [-].
    nse, nse_free : numpy.ndarray
        (n, E, s) the squared errors over the variance per assessed state, aided and
        unaided [-].
    stretches : numpy.ndarray, optional
        (W, E) bool, the stretches the test judges (windows); the whole run if not given [-].

    Returns
    -------
    dict
        nees (n, E); nees_avg, nees_avg_sq (n, W) each sample's NEES averaged over each
        stretch, and its square (the test over samples), and nees_avg_max the same, whose
        largest the run keeps (LARGEST); se, se_free (n, s) the finite ones
        summed over epochs; se_n, se_free_n (n, s) how many there were [-].
    """
    if stretches is None:
        stretches = np.ones((1, nees.shape[1]), dtype=bool)
    avg = (nees @ stretches.T) / np.maximum(stretches.sum(axis=1), 1)
    out = {"nees": nees, "nees_avg": avg, "nees_avg_sq": avg * avg, "nees_avg_max": avg}
    for key, a in (("se", nse), ("se_free", nse_free)):
        fin = np.isfinite(a)
        out[key] = np.where(fin, a, 0.0).sum(axis=1)
        out[f"{key}_n"] = fin.sum(axis=1).astype(float)
    return out


def mean_test(total: float, total_sq: float, n: int, expected: float, level: float) -> dict:
    """Student's t test of a mean over n independent samples from the sums of their values
    and squares: is the mean `expected`? With its two-sided (1 - level) interval.

    Parameters
    ----------
    total, total_sq : float
        Sum of the values and of their squares [-].
    n : int
        Samples, at least 2 [-].
    expected : float
        The mean under the hypothesis [-].
    level : float
        The test's size [-].

    Returns
    -------
    dict
        mean, ci [low, high], p_value [-].
    """
    mean = total / n
    var = max(0.0, (total_sq - n * mean * mean) / (n - 1))
    se = math.sqrt(var / n)
    if se == 0.0:
        return {"mean": mean, "ci": [mean, mean], "p_value": 1.0 if mean == expected else 0.0}
    half = float(stats.t.ppf(1.0 - level / 2.0, n - 1)) * se
    p = 2.0 * float(stats.t.sf(abs(mean - expected) / se, n - 1))
    return {"mean": mean, "ci": [mean - half, mean + half], "p_value": p}


def largest_nees(n: int, s: int, level: float) -> float:
    """The value c that no sample's NEES averaged over epochs exceeds, for a consistent filter
    with Gaussian errors, but with probability at most `level` over n samples, whatever the
    errors' correlation from epoch to epoch. Each epoch's NEES is chi^2(s), so their average a
    lies below chi^2(s) in convex order (Jensen), and for every x < c
    P(a > c) <= E[(a - x)+] / (c - x) <= E[(chi^2_s - x)+] / (c - x), with
    E[(chi^2_s - x)+] = s Q_{s+2}(x) - x Q_s(x) (Q the chi^2 survival function); c solves
    n min_x of that = level.

    Parameters
    ----------
    n, s : int
        Samples and assessed states [-].
    level : float
        The chance a consistent filter's largest average passes c [-].

    Returns
    -------
    float
        c [-].
    """
    def excess(c: float) -> float:
        x = np.linspace(0.0, c, 2000, endpoint=False)
        stop = s * stats.chi2.sf(x, s + 2) - x * stats.chi2.sf(x, s)
        return math.log(n * float(np.min(stop / (c - x)))) - math.log(level)

    hi = 2.0 * s
    while excess(hi) > 0:
        hi *= 2.0
    return float(optimize.brentq(excess, float(s), hi, xtol=1e-6 * s))


def block_totals(sums: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The totals of one block's check_sums over its samples, as a run takes them over its
    chunks: sums, and the largest for LARGEST.

    Parameters
    ----------
    sums : dict
        check_sums' entries [-].

    Returns
    -------
    dict
        [-].
    """
    return {k: (v.max(axis=0) if k in LARGEST else v.sum(axis=0)) for k, v in sums.items()}


def sample_tests(totals: dict[str, np.ndarray], n: int, s: int) -> list[dict]:
    """The tests over the samples of each stretch (windows: the run, then each outage, where
    a filter right on average may be optimistic). Sample i's NEES averaged over a stretch has
    the mean s (the assessed states) for a consistent filter, whatever the correlation of its
    errors from epoch to epoch (white, slowly varying, or a constant per sample), so Student's
    t interval of the samples' mean (scipy.stats.t) holds its size without a model of that
    correlation; a stretch fails when it lies wholly outside s (1 +- NEES_TOLERANCE),
    significantly and by more than the tolerance, or when one sample's average passes
    largest_nees (a few samples far off their covariance, as an unmodelled vibration rectifies
    in some, widen the t interval until it cannot fail). The 2W tests share 1 -
    NEES_CONFIDENCE (Bonferroni); p_value is the test of exactly s, a figure.

    Parameters
    ----------
    totals : dict
        check_sums' entries over the run's samples (nees_avg, nees_avg_sq, nees_avg_max) [-].
    n, s : int
        Samples (at least 2) and assessed states [-].

    Returns
    -------
    list of dict
        Per stretch: stretch, level, mean, ci, p_value, largest, largest_bound [-].
    """
    avg, avg_sq = np.atleast_1d(totals["nees_avg"]), np.atleast_1d(totals["nees_avg_sq"])
    top = np.atleast_1d(totals["nees_avg_max"])
    level = (1.0 - NEES_CONFIDENCE) / (2 * avg.size)
    cap = largest_nees(n, s, level)
    return [{"stretch": "all epochs" if w == 0 else f"outage {w}", "level": level,
             **mean_test(float(avg[w]), float(avg_sq[w]), n, float(s), level),
             "largest": float(top[w]), "largest_bound": cap} for w in range(avg.size)]


def consistency(p: NavPlan, totals: dict[str, np.ndarray], n: int) -> dict:
    """The filter's consistency over the whole run, for summary.json, from the sums over
    the run's n samples of check_sums. The verdict is sample_tests', over the samples (which
    are independent; the epochs are not): consistent when no stretch fails. The per-epoch
    figures stay: at each epoch the ensemble mean NEES against its chi^2(N s) / N bounds, the
    fraction of epochs inside, and the binomial band that fraction keeps over the effective
    epochs (epoch_band). Per state: the Monte-Carlo RMS error over the covariance's sigma,
    aided and unaided (1 for a consistent filter; above 1 an optimistic one).

    Parameters
    ----------
    p : NavPlan
        The run's navigation plan.
    totals : dict
        check_sums' entries summed over the run's samples [-].
    n : int
        The run's samples [-].

    Returns
    -------
    dict
        The verdict and its figures.
    """
    s = totals["se"].size
    if n < 2:
        return {"assessed": False, "reason": "one sample: the test over samples needs two or more"}
    lo, hi = nees_bounds(s, n, NEES_CONFIDENCE)
    per_epoch = totals["nees"] / n
    mean = float(per_epoch.mean())
    names = [p.model.names[i] for i in p.nees_states]
    inside = float(np.mean((per_epoch >= lo) & (per_epoch <= hi)))
    band, e_eff = epoch_band(per_epoch, NEES_CONFIDENCE)
    tests = sample_tests(totals, n, s)
    cap, level = tests[0]["largest_bound"], tests[0]["level"]

    def ratio(key: str) -> dict:
        return {nm: (float(np.sqrt(t / c)) if c else None)
                for nm, t, c in zip(names, totals[key], totals[f"{key}_n"], strict=True)}

    return {
        "assessed": True,
        "states": names,
        "dof": s,
        "samples": n,
        "epochs": int(per_epoch.size),
        "confidence": NEES_CONFIDENCE,
        "nees_bounds": [lo, hi],
        "epochs_inside_bounds": inside,
        "epochs_inside_band": band,
        "effective_epochs": e_eff,
        "consistent": all(t["ci"][0] <= s * (1 + NEES_TOLERANCE) and t["ci"][1] >= s * (1 - NEES_TOLERANCE)
                          and t["largest"] <= cap for t in tests),
        "test": "Student's t interval over the samples of each sample's NEES averaged over the stretch's epochs, "
                f"the run and each outage sharing {1.0 - NEES_CONFIDENCE:.0%}: inconsistent where one lies wholly "
                f"outside {s} (the assessed states) +- {NEES_TOLERANCE:.0%}, or where one sample's average passes "
                f"{cap:.3g} (a consistent filter's, with Gaussian errors, but with the chance {level:.2g})",
        "tolerance": NEES_TOLERANCE,
        "stretches": tests,
        "epochs_consistent": bool(inside >= band[0]),
        "nees_mean": mean,
        "time_average_inside": bool(lo <= mean <= hi),
        "mc_rms_over_sigma": ratio("se"),
        "unaided_mc_rms_over_sigma": ratio("se_free"),
        "filter": {"states": list(p.model.names) + [f"gyro_error_pc{k + 1}"
                                                    for k in range(p.components - len(p.accel_names))]
                   + list(p.accel_names),
                   "process_noise": "accelerometer velocity random walk (Van Loan); the gyro's error is its pilot "
                                    "ensemble's mean plus principal components as random constants of unit variance"
                                    + ("; the gyro's error terms as states (gyro_*): random constants, Gauss-Markov, "
                                       "random walk and white noise, each noise through its Van Loan covariance"
                                       if p.errors is not None else ""),
                   "pilot": p.pilot},
    }
