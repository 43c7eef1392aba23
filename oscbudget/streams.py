"""Every random stream of a run, in one registry. Each is a numpy Generator on PCG64 seeded
by SeedSequence(run.seed, spawn_key=KEY): a sample's draws depend on the seed and its index
only, never on how the run is cut into chunks, threads or workers, and no two streams share
a key. A new stream takes a new key here (the first entry after the sample index, or a new
constant), and never reuses one: that would correlate what must be independent.

    key             what it draws                                       module
    (i,)            sample i's uniforms for the dispersed inputs        sampling
    (i, 1, k)       sample i's realisation of the k-th random vibration mission
    (i, 2)          sample i's accelerometer and fix noise              navigation
    (0, 3)          the pilot ensemble of the navigation filter's model navigation
    (0, 4)          the random halves of the first-order indices' interval sensitivity
    (0, 5)          the bootstrap weights of the Saltelli design's indices sensitivity
    (B + i, ...)    the Saltelli design's B row i: every stream of a sample,  sampling
                    at index SALTELLI_B + i, which no run reaches
    (no key, seed)  the scrambling of the Sobol' design                 sampling
"""

from __future__ import annotations

import numpy as np

from oscbudget.docstrings import shared

RANDOM_VIBRATION = 1
NAVIGATION_NOISE = 2
PILOT = (0, 3)
HALVES = (0, 4)
BOOTSTRAP = (0, 5)
#: the index of the Saltelli design's B row 0: far above any run's samples (MAX_SAMPLES, 1e8),
#: so a B row's inputs and realisations are independent of every sample's, and of each other's
SALTELLI_B = 2**62


@shared
def inputs(seed: int, i: int) -> np.random.Generator:
    """Sample i's stream for the uniforms of its dispersed inputs, key (i,).

    {sections: seed i -> generator}
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(i),)))


@shared
def random_vibration(seed: int, i: int, k: int) -> np.random.Generator:
    """Sample i's stream for its realisation of the k-th random vibration, key (i, 1, k).

    Parameters
    ----------
    {shared: seed i}
    k : int
        The random vibration's index in the profile.

    Returns
    -------
    numpy.random.Generator
        The stream, independent of every other.
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(i), RANDOM_VIBRATION, int(k))))


@shared
def navigation_noise(seed: int, i: int) -> np.random.Generator:
    """Sample i's stream for its accelerometer noise and fix noise, key (i, 2).

    {sections: seed i -> generator}
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(i), NAVIGATION_NOISE)))


@shared
def pilot(seed: int) -> np.random.Generator:
    """The stream that scrambles the pilot ensemble's Sobol' sequence, key (0, 3).

    {sections: seed -> generator}
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=PILOT))


@shared
def sobol_scramble(seed: int) -> np.random.Generator:
    """The stream that scrambles the run's Sobol' design (the seed itself, no key).

    {sections: seed -> generator}
    """
    return np.random.default_rng(seed)


@shared
def halves(seed: int) -> np.random.Generator:
    """The stream of the random halves that give the first-order indices their interval, key (0, 4).

    {sections: seed -> generator}
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=HALVES))


@shared
def bootstrap(seed: int) -> np.random.Generator:
    """The stream of the Saltelli design's bootstrap weights, key (0, 5).

    {sections: seed -> generator}
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=BOOTSTRAP))
