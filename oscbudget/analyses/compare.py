"""Two runs side by side: each run's mean, P50 and P95 with their intervals, and the difference
B - A of each with its 95 % interval, paired where the runs share their random numbers.

When two runs pair (common random numbers)
-------------------------------------------
A sample's numbers come from streams keyed by the run's seed and the sample's index
(oscbudget.sampling.streams): sample i's uniforms for the dispersed inputs are the first doubles
of stream (i,), the j-th dispersed input (in the profile's sampling order, the order of the
``input.*`` columns of samples.parquet) taking the j-th double; its random vibration
realisations come from streams (i, 1, k) and its accelerometer, gyro and fix noises from stream
(i, 2). Sample i of run A and sample i of run B therefore saw the same numbers when

1. the seeds are the same;
2. the sample counts are the same (sample i of one run has a partner in the other);
3. the inputs are drawn the same way: each sample from its own stream (the random design, and
   the Saltelli design, whose samples are drawn as the random design's), or both from one
   scrambled Sobol' sequence (whose scrambling depends on the number of inputs, so that both
   runs must disperse the same inputs in the same order);
4. every dispersed input both runs have sits at the same position in both (the stream's first
   doubles do not depend on how many are drawn, so an input dispersed in one run only and
   placed after the shared ones leaves them their numbers, one placed before them does not),
   and they share at least one dispersed input or random source;
5. they draw the same random sources (by name, in order: random vibration, accelerometer
   noise, the gyro's noises, fix noise), so that each noise stream is consumed for the same
   purposes; two runs of one profile (the same sha256) do.

A changed distribution (a spread doubled, a mean moved) keeps the pairing: the same uniform is
mapped through another inverse CDF. So does a changed mission, noise level or time grid: the
noise streams give the same numbers, taken for other epochs or scaled otherwise, so the pairs
are less alike. Either way the paired interval stays valid, since the pairs (a_i, b_i) are
independent of one another and identically distributed; what pairing buys is the correlation
between a_i and b_i, which takes the common part of their scatter out of the difference.
(A Sobol' design's samples are not independent draws; the intervals treat them as if they
were, as summary.json's do.)

How the intervals are made (95 %)
----------------------------------
Each run on its own: the mean's t-interval; P50 and P95 distribution-free, from order
statistics (oscbudget.analyses.stats.quantile_ci, as in summary.json).

The difference B - A, paired: the mean's t-interval of the differences d_i = b_i - a_i (n - 1
degrees of freedom); P50 and P95 from RESAMPLES bootstrap resamples that draw the sample
indices with replacement once for both runs (so each resample keeps the pairs). Unpaired:
Welch's two-sample t-interval (Welch-Satterthwaite degrees of freedom) for the mean; for P50
and P95, RESAMPLES bootstrap resamples of each run drawn independently. The resampled indices
come from numpy's PCG64 seeded with SeedSequence(BOOTSTRAP_SEED): the first of its two spawned
streams draws A's indices (and, paired, B's), the second B's when unpaired. Nothing else is
random, so a comparison is a function of its two runs alone.

A percentile's interval is the bias-corrected and accelerated (BCa) one of the resampled
differences P_q(B*) - P_q(A*) (Efron 1987; _bca): the resamples' quantiles at levels moved by
the share of resamples below the difference (the bias) and by the jackknife's skewness (the
acceleration; the leave-one-out percentiles in closed form, _left_out). The plain percentile
interval (the 2.5 and 97.5 % points) undercovers a tail quantile's difference at any n: a P95
is set by the few largest samples, which a resample repeats or leaves out. Below MIN_SAMPLES
(of the smaller run) a percentile's difference gets no interval (null), and comparison.json and
the report say why. The minimums were measured on a known case: A exponential, B = 1.1 A paired
(true differences 0.1 ln 2 and 0.1 ln 20), and A, B independent exponentials unpaired (true
difference 0), the share of 95 % intervals that missed the truth over 400 comparisons at 20 and
50 samples (its standard error about 1.1 points) and 1000 at 100 to 400 (0.7 points); the plain
percentile interval's in brackets (400 comparisons, 1000 at 400):

=====  ============  ===============  ==============  ==============
n      P50 paired    P95 paired       P50 unpaired    P95 unpaired
=====  ============  ===============  ==============  ==============
20     5.5 (5.5) %   40.5 (37.8) %    3.2 (3.5) %     12.2 (7.2) %
50     3.5 (3.5) %   8.8 (12.8) %     4.8 (4.3) %     7.8 (5.0) %
100    4.8 (5.0) %   6.7 (13.3) %     4.2 (3.7) %     6.5 (2.5) %
200    4.7 (3.7) %   6.4 (6.8) %      4.0 (4.3) %     5.7 (3.7) %
400    5.2 (5.4) %   5.7 (8.0) %      5.3 (4.7) %     6.2 (3.7) %
=====  ============  ===============  ==============  ==============

So P50 is given from 20 samples and P95 from 100 (MIN_SAMPLES), where the miss rate is within
COVERAGE_TOLERANCE (3 points) of the 5 % meant; the plain percentile interval needed 400 for
P95 and still missed 7 to 8 % paired. The mean's t-interval needs 2 samples. A run compared
with itself gives differences of exactly 0, with intervals [0, 0] wherever an interval is
given (the mean from 2 samples, the percentiles from their minimums) and null below, as for
any two runs: the rule depends on the sample count alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

from oscbudget.analyses.stats import quantile_ci

#: the intervals' two-sided confidence
CONFIDENCE = 0.95
#: the bootstrap's resamples for the percentiles' differences
RESAMPLES = 2000
#: the bootstrap's seed: fixed, so that a comparison depends on its two runs alone
BOOTSTRAP_SEED = 20261224
#: the statistics compared, and the percentile of each but the mean
STATISTICS = ("mean", "p50", "p95")
PERCENTILES = (50.0, 95.0)
#: the fewest samples (of the smaller run) at which a percentile's difference gets a bootstrap
#: interval: below, its measured coverage falls short of CONFIDENCE by more than
#: COVERAGE_TOLERANCE (the module's docstring)
MIN_SAMPLES = {50.0: 20, 95.0: 100}
#: how far below CONFIDENCE a difference's measured coverage may fall at MIN_SAMPLES
COVERAGE_TOLERANCE = 0.03
#: values resampled per block of the bootstrap (a block of resamples times the samples): memory
#: stays near 32 MB a run whatever the sample count
BLOCK = 1 << 22

PAIRED_INTERVALS = (f"B - A: the mean's t-interval of the paired differences b_i - a_i; P50 and P95 from {RESAMPLES} "
                    "paired bootstrap resamples (the sample indices drawn with replacement, the same for A and B), "
                    f"their BCa interval; PCG64 seeded with SeedSequence({BOOTSTRAP_SEED})")
UNPAIRED_INTERVALS = (f"B - A: Welch's two-sample t-interval for the mean; P50 and P95 from {RESAMPLES} bootstrap "
                      "resamples of each run drawn independently, their BCa interval; PCG64 seeded with "
                      f"SeedSequence({BOOTSTRAP_SEED})")
OWN_INTERVALS = "each run: the mean's t-interval; P50 and P95 distribution-free, from order statistics"


@dataclass(frozen=True)
class Draws:
    """What decides which numbers a run's samples drew (the module's docstring, 1 to 5).

    Attributes
    ----------
    name : str
        How messages name the run ("A", "B").
    seed : int
        The run's seed [-].
    samples : int
        Its sample count [-].
    design : str
        random, saltelli or sobol.
    inputs : tuple of str
        The dispersed inputs' key paths, in sampling order.
    sha256 : str
        The profile's hash: two runs of one profile draw the same random sources.
    random_sources : tuple of str or None
        The random sources (MissionProfile.random_sources); None where they are not known.
    unknown : str
        Why they are not known ('' where they are).
    """

    name: str
    seed: int
    samples: int
    design: str
    inputs: tuple[str, ...]
    sha256: str
    random_sources: tuple[str, ...] | None = None
    unknown: str = ""


def _drawing(design: str) -> str:
    """How a design draws its samples: the Saltelli design's samples are the random design's."""
    return "sobol" if design == "sobol" else "random"


def pairing(a: Draws, b: Draws) -> tuple[bool, str]:
    """Whether sample i of run A and of run B saw the same numbers (the module's rules 1 to 5),
    and why, in one sentence.

    Parameters
    ----------
    a, b : Draws
        The two runs.

    Returns
    -------
    paired : bool
    why : str
    """
    if a.seed != b.seed:
        return False, f"The seeds differ ({a.seed} and {b.seed}), so sample i of A and of B drew independent numbers."
    if a.samples != b.samples:
        return False, f"The sample counts differ ({a.samples} and {b.samples}): not every sample has a partner."
    if _drawing(a.design) != _drawing(b.design):
        return False, (f"The inputs are drawn differently ({a.design} and {b.design} designs), so sample i of A and "
                       "of B took other uniforms.")
    if a.sha256 != b.sha256:
        for r in (a, b):
            if r.random_sources is None:
                return False, (f"The profiles differ and {r.name}'s random sources are not known ({r.unknown}), so "
                               "whether its noise streams are consumed as the other's cannot be told.")
        if a.random_sources != b.random_sources:
            return False, (f"The random sources differ ({_listed(a.random_sources)} and {_listed(b.random_sources)}), "
                           "so the noise streams are consumed for other purposes.")
    if _drawing(a.design) == "sobol" and a.inputs != b.inputs:
        return False, ("A Sobol' sequence is scrambled by its dimension and the runs disperse other inputs, so every "
                       "sample took other uniforms.")
    shared = [k for k in a.inputs if k in b.inputs]
    moved = [k for k in shared if a.inputs.index(k) != b.inputs.index(k)]
    if moved:
        k = moved[0]
        return False, (f"{k} is dispersed input {a.inputs.index(k) + 1} of A and {b.inputs.index(k) + 1} of B, so it "
                       "took another uniform (as do the inputs after it).")
    if not shared and (a.inputs or b.inputs) and not a.random_sources:
        return False, "The runs share no dispersed input and no random source: nothing of theirs drew the same numbers."
    if a.inputs == b.inputs:
        inputs = f"the same {len(shared)} dispersed inputs in the same order"
    else:
        inputs = f"their {len(shared)} shared dispersed inputs at the same positions"
    if a.random_sources is None or b.random_sources is None:  # one profile (rule 5), not read back
        noise = " and one profile's random sources"
    else:
        noise = f" and the same random sources ({_listed(a.random_sources)})" if a.random_sources else ""
    return True, (f"The same seed ({a.seed}), the same {a.samples} samples drawn the same way, {inputs}{noise}: "
                  "sample i of A and of B drew the same numbers.")


def _listed(names: tuple[str, ...] | None) -> str:
    return ", ".join(names) if names else "none"


def _t(df: float) -> float:
    return float(sps.t.ppf(0.5 + CONFIDENCE / 2, df))


def mean_interval(values: np.ndarray) -> list[float | None]:
    """The t-interval on the mean of values, at CONFIDENCE.

    Parameters
    ----------
    values : numpy.ndarray
        (n,) [any unit].

    Returns
    -------
    list
        [low, high] [the values' unit]; [None, None] with fewer than 2 values.
    """
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return [None, None]
    m = float(np.mean(v))
    half = _t(v.size - 1) * float(np.std(v, ddof=1)) / np.sqrt(v.size)
    return [m - half, m + half]


def own(values: np.ndarray) -> dict[str, dict]:
    """One run's mean, P50 and P95, each with its interval at CONFIDENCE (the mean's
    t-interval, the percentiles' distribution-free one).

    Parameters
    ----------
    values : numpy.ndarray
        A metric over the run's samples (n,) [SI].

    Returns
    -------
    dict
        {mean, p50, p95: {value, ci: [low, high]}} [SI]; a bound is None where the samples
        are too few for it.
    """
    v = np.asarray(values, dtype=float)
    out = {"mean": {"value": float(np.mean(v)), "ci": mean_interval(v)}}
    for name, q in zip(STATISTICS[1:], PERCENTILES, strict=True):
        out[name] = {"value": float(np.percentile(v, q)), "ci": list(quantile_ci(v, q / 100, CONFIDENCE))}
    return out


def difference(a: np.ndarray, b: np.ndarray, paired: bool) -> dict[str, dict]:
    """The difference B - A of the mean, P50 and P95, each with its interval at CONFIDENCE:
    paired, from the differences b_i - a_i and a bootstrap that resamples the pairs; or
    unpaired, Welch's interval and independent bootstraps (the module's docstring).

    Parameters
    ----------
    a, b : numpy.ndarray
        A metric over each run's samples, (n_a,) and (n_b,) [SI]; paired, n_a = n_b and
        a[i], b[i] the same sample.
    paired : bool
        Whether the samples pair.

    Returns
    -------
    dict
        {mean, p50, p95: {value, ci: [low, high]}} [SI]; the ci's bounds None with fewer than 2
        samples (the mean) or MIN_SAMPLES (a percentile).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if paired and a.size != b.size:
        raise ValueError(f"paired samples must be as many: {a.size} and {b.size}")
    value = float(np.mean(b)) - float(np.mean(a))
    if min(a.size, b.size) < 2:
        ci: list[float | None] = [None, None]
    elif paired:
        half = _t(a.size - 1) * float(np.std(b - a, ddof=1)) / np.sqrt(a.size)
        ci = [value - half, value + half]
    else:
        ci = _welch(a, b, value)
    out = {"mean": {"value": value, "ci": ci}}
    n = min(a.size, b.size)
    resampled = _bootstrap(a, b, paired) if n >= min(MIN_SAMPLES.values()) else None
    for j, (name, q) in enumerate(zip(STATISTICS[1:], PERCENTILES, strict=True)):
        d = float(np.percentile(b, q)) - float(np.percentile(a, q))
        bounds: list[float | None] = [None, None]
        if resampled is not None and n >= MIN_SAMPLES[q]:
            bounds = _bca(resampled[:, j], d, _jackknife(a, b, q, paired))
        out[name] = {"value": d, "ci": bounds}
    return out


def _bca(resampled: np.ndarray, value: float, jack: np.ndarray) -> list[float | None]:
    """The bias-corrected and accelerated (BCa) interval at CONFIDENCE from the resampled
    differences, the difference itself and its jackknife values (Efron 1987): the bias z0 =
    Phi^-1 of the share of resamples below the value (ties half), the acceleration a =
    sum(u^3) / (6 sum(u^2)^1.5), u = mean(jack) - jack, and the resamples' quantiles at
    Phi(z0 + (z0 + z) / (1 - a (z0 + z))) for z = Phi^-1(0.025), Phi^-1(0.975). Resamples
    that do not scatter give [value, value]."""
    if np.ptp(resampled) == 0.0:
        return [value, value]
    r = resampled.size
    share = (np.count_nonzero(resampled < value) + 0.5 * np.count_nonzero(resampled == value)) / r
    z0 = sps.norm.ppf(np.clip(share, 0.5 / r, 1 - 0.5 / r))
    u = jack.mean() - jack
    su2 = float(np.sum(u**2))
    acc = float(np.sum(u**3)) / (6 * su2**1.5) if su2 > 0 else 0.0
    z = sps.norm.ppf([0.5 - CONFIDENCE / 2, 0.5 + CONFIDENCE / 2])
    levels = sps.norm.cdf(z0 + (z0 + z) / (1 - acc * (z0 + z)))
    return [float(x) for x in np.quantile(resampled, levels)]


def _jackknife(a: np.ndarray, b: np.ndarray, q: float, paired: bool) -> np.ndarray:
    """The jackknife values of P_q(B) - P_q(A), each sample left out in turn: paired, the
    pair (n,); unpaired, each of A's and then each of B's, the other run whole (n_a + n_b,)."""
    if paired:
        return _left_out(b, q) - _left_out(a, q)
    return np.concatenate([np.percentile(b, q) - _left_out(a, q), _left_out(b, q) - np.percentile(a, q)])


def _left_out(x: np.ndarray, q: float) -> np.ndarray:
    """P_q of x with each of its values left out in turn (n,), in O(n log n): numpy's linear
    interpolation at h = (n - 2) q / 100 of the n - 1 values left, whose k-th is sorted x's
    k-th where the value left out ranks above k, and its (k + 1)-th where not."""
    order = np.argsort(x, kind="stable")
    s = x[order]
    n = s.size
    h = (n - 2) * q / 100.0
    k = int(np.floor(h))
    f = h - k
    rank = np.arange(n)
    lo = np.where(rank > k, s[k], s[min(k + 1, n - 1)])
    hi = np.where(rank > k + 1, s[min(k + 1, n - 1)], s[min(k + 2, n - 1)])
    out = np.empty(n)
    out[order] = lo + f * (hi - lo)
    return out


def too_few(samples: int) -> list[str]:
    """Why the differences of a comparison whose smaller run has samples samples lack an
    interval, a sentence for each statistic that does (MIN_SAMPLES; the mean's needs 2).

    Parameters
    ----------
    samples : int
        The smaller run's sample count [-].

    Returns
    -------
    list of str
    """
    out = ["the mean's difference has no interval below 2 samples"] if samples < 2 else []
    for name, q in zip(STATISTICS[1:], PERCENTILES, strict=True):
        if samples < MIN_SAMPLES[q]:
            out.append(f"the {name.upper()} difference has no interval below {MIN_SAMPLES[q]} samples (the smaller "
                       f"run has {samples}): there its bootstrap interval was measured to cover the true difference "
                       f"less often than {100 * (CONFIDENCE - COVERAGE_TOLERANCE):g} % of the time")
    return out


def _welch(a: np.ndarray, b: np.ndarray, value: float) -> list[float | None]:
    """Welch's interval on mean(b) - mean(a), centred on value."""
    va, vb = float(np.var(a, ddof=1)) / a.size, float(np.var(b, ddof=1)) / b.size
    se2 = va + vb
    if se2 == 0.0:  # neither run scatters: the difference is known exactly
        return [value, value]
    df = se2 ** 2 / ((va ** 2 / (a.size - 1) if va else 0.0) + (vb ** 2 / (b.size - 1) if vb else 0.0))
    half = _t(df) * np.sqrt(se2)
    return [value - half, value + half]


def _bootstrap(a: np.ndarray, b: np.ndarray, paired: bool) -> np.ndarray:
    """RESAMPLES resampled differences P_q(B*) - P_q(A*), (RESAMPLES, len(PERCENTILES)): A's
    indices from the first stream of SeedSequence(BOOTSTRAP_SEED), B's the same (paired) or
    from the second, a block of resamples at a time."""
    first, second = (np.random.default_rng(s) for s in np.random.SeedSequence(BOOTSTRAP_SEED).spawn(2))
    block = max(1, min(RESAMPLES, BLOCK // max(a.size, b.size)))
    out = []
    for start in range(0, RESAMPLES, block):
        k = min(block, RESAMPLES - start)
        ia = first.integers(0, a.size, (k, a.size))
        ib = ia if paired else second.integers(0, b.size, (k, b.size))
        out.append(_percentiles(b[ib]) - _percentiles(a[ia]))
    return np.concatenate(out)


def _percentiles(rows: np.ndarray) -> np.ndarray:
    """PERCENTILES of each row (numpy's linear interpolation between the order statistics
    around (n - 1) q / 100), (rows, len(PERCENTILES)): the rows partitioned in place at those
    order statistics only, a third of np.percentile's time on large resamples."""
    n = rows.shape[1]
    h = (n - 1) * np.asarray(PERCENTILES) / 100.0
    lo = np.floor(h).astype(np.int64)
    hi = np.minimum(lo + 1, n - 1)
    rows.partition(np.unique(np.concatenate([lo, hi])), axis=1)
    below, above = rows[:, lo], rows[:, hi]
    return below + (h - lo) * (above - below)
