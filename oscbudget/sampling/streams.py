"""Every random stream of a run, in one registry. Each is a numpy Generator on PCG64 seeded
by SeedSequence(run.seed, spawn_key=KEY): a sample's draws depend on the seed and its index
only, never on how the run is cut into chunks, threads or workers, and no two streams share
a key. The per-sample streams are seeded for a block of samples at once in compiled code
(oscbudget.engine.seeding), bit for bit as numpy seeds them. A new stream takes a new key here (the first entry after the sample index, or a new
constant), and never reuses one: that would correlate what must be independent.

    key             what it draws                                       module
    (i,)            sample i's uniforms for the dispersed inputs        sampling
    (i, 1, k)       sample i's realisation of the k-th random vibration mission
    (i, 2)          sample i's accelerometer and fix noise              navigation
    (0, 3)          the pilot ensemble of the navigation filter's model navigation
    (0, 4)          the random halves of the first-order indices' interval sensitivity
    (0, 5)          the bootstrap weights of the Saltelli design's indices sensitivity
    (0, 6, j)       the CEP rate's bootstrap of the j-th radial metric  analyses.navigation
    (B + i, ...)    the Saltelli design's B row i: every stream of a sample,  sampling
                    at index SALTELLI_B + i, which no run reaches
    (no key, seed)  the scrambling of the Sobol' design                 sampling
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from oscbudget.engine import seeding

RANDOM_VIBRATION = 1
NAVIGATION_NOISE = 2
PILOT = (0, 3)
HALVES = (0, 4)
BOOTSTRAP = (0, 5)
CEP_RATE = (0, 6)
#: the index of the Saltelli design's B row 0: far above any run's samples (MAX_SAMPLES, 1e8),
#: so a B row's inputs and realisations are independent of every sample's, and of each other's
SALTELLI_B = 2**62


def _keyed(seed: int, key: tuple[int, ...]) -> np.random.Generator:
    """The run's one stream of a key (not per sample)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def _keys(index: np.ndarray, *rest: int) -> np.ndarray:
    """The spawn keys (i, *rest) of the samples index, (n, 1 + len(rest)) uint64."""
    index = np.asarray(index, dtype=np.uint64)
    return np.column_stack([index, *(np.full(index.size, r, dtype=np.uint64) for r in rest)])


def inputs(seed: int, index: np.ndarray, dims: int) -> np.ndarray:
    """Each sample's uniforms for its dispersed inputs, key (i,): its stream's first dims
    doubles, seeded in compiled code (seeding) and bit for bit numpy's.

    Parameters
    ----------
    seed : int
        The run's seed.
    index : numpy.ndarray
        (n,) the sample indices [-].
    dims : int
        The uniforms per sample [-].

    Returns
    -------
    numpy.ndarray
        (n, dims) in [0, 1) [-].
    """
    return seeding.doubles(seed, _keys(index), (dims,))


def random_vibration(seed: int, index: np.ndarray, k: int, shape: tuple[int, ...]) -> np.ndarray:
    """Each sample's uniforms for its realisation of the k-th random vibration, key (i, 1, k).

    Parameters
    ----------
    seed : int
        The run's seed.
    index : numpy.ndarray
        (n,) the sample indices [-].
    k : int
        The random vibration's index in the profile.
    shape : tuple of int
        Each sample's draw.

    Returns
    -------
    numpy.ndarray
        (n, *shape) in [0, 1) [-].
    """
    return seeding.doubles(seed, _keys(index, RANDOM_VIBRATION, k), shape)


def navigation_noise(seed: int, index: np.ndarray) -> Iterator[np.random.Generator]:
    """Each sample's stream for its accelerometer noise and fix noise, key (i, 2), in turn:
    a Generator at the stream's seeded state (seeding.generators), whose normals are numpy's;
    one Generator, set to each sample's state in turn, so each is valid until the next.

    Parameters
    ----------
    seed : int
        The run's seed.
    index : numpy.ndarray
        (n,) the sample indices [-].

    Yields
    ------
    numpy.random.Generator
        The stream, independent of every other.
    """
    yield from seeding.generators(seeding.states(seed, _keys(index, NAVIGATION_NOISE)))


def pilot(seed: int) -> np.random.Generator:
    """The stream that scrambles the pilot ensemble's Sobol' sequence, key (0, 3).

    Parameters
    ----------
    seed : int
        The run's seed.

    Returns
    -------
    numpy.random.Generator
        The stream, independent of every other.
    """
    return _keyed(seed, PILOT)


def sobol_scramble(seed: int) -> np.random.Generator:
    """The stream that scrambles the run's Sobol' design (the seed itself, no key).

    Parameters
    ----------
    seed : int
        The run's seed.

    Returns
    -------
    numpy.random.Generator
        The stream, independent of every other.
    """
    return np.random.default_rng(seed)


def halves(seed: int) -> np.random.Generator:
    """The stream of the random halves that give the first-order indices their interval, key (0, 4).

    Parameters
    ----------
    seed : int
        The run's seed.

    Returns
    -------
    numpy.random.Generator
        The stream, independent of every other.
    """
    return _keyed(seed, HALVES)


def bootstrap(seed: int) -> np.random.Generator:
    """The stream of the Saltelli design's bootstrap weights, key (0, 5).

    Parameters
    ----------
    seed : int
        The run's seed.

    Returns
    -------
    numpy.random.Generator
        The stream, independent of every other.
    """
    return _keyed(seed, BOOTSTRAP)


def cep_rate(seed: int, j: int) -> np.random.Generator:
    """The stream of the CEP rate's bootstrap of the j-th radial metric, key (0, 6, j).

    Parameters
    ----------
    seed : int
        The run's seed.
    j : int
        The metric's place in config.metrics.RADIAL.

    Returns
    -------
    numpy.random.Generator
        The stream, independent of every other.
    """
    return _keyed(seed, (*CEP_RATE, j))


def sample_name(i: int) -> str:
    """How a message names sample index i: "sample i", or for the Saltelli design's B rows
    (SALTELLI_B + j) "the Saltelli design's row j of B".

    Parameters
    ----------
    i : int
        The sample index [-].

    Returns
    -------
    str
    """
    i = int(i)
    return f"the Saltelli design's row {i - SALTELLI_B} of B" if i >= SALTELLI_B else f"sample {i}"
