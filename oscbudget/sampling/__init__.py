"""Draw every dispersed parameter of a profile, reproducibly per sample index.

Sample i's uniforms come from its own stream, SeedSequence(seed, spawn_key=(i,)), or from
row i of one scrambled Sobol' sequence (scipy.stats.qmc) seeded by the run's seed; each is
mapped through the parameter's inverse CDF. Either way a sample's inputs depend only on the
seed and its index, never on how the run is cut into chunks or threads.

The Saltelli design (run.design: saltelli) draws the run's samples as the random design does:
they are its matrix A. Row i of its matrix B is sample streams.SALTELLI_B + i, drawn the
same way, so it has inputs and random realisations of its own; A_B^j is A with factor j's
column from B (saltelli_rows). A factor is a dispersed input, or every random source at
once (RANDOM_SOURCES): A's inputs with B's realisations.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from oscbudget.config.schema import Dist, MissionProfile, Param
from oscbudget.sampling import streams

_EPS = 2.0**-54


@dataclass(frozen=True)
class SampleSet:
    """Drawn values for a contiguous block of sample indices.

    index : ndarray (n,) of sample indices;  values : key path -> ndarray (n,) in SI.
    """

    index: np.ndarray
    values: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.index.size)

    def slice(self, start: int, stop: int) -> SampleSet:
        """The samples at positions start .. stop - 1 of this block.

        Parameters
        ----------
        start, stop : int
            Positions in the block [-].

        Returns
        -------
        SampleSet
        """
        return SampleSet(self.index[start:stop], {k: v[start:stop] for k, v in self.values.items()})

    def get(self, param: Param) -> np.ndarray:
        """The per-sample values of a parameter, constant or dispersed.

        Parameters
        ----------
        param : float or Dist
            The parameter [SI].

        Returns
        -------
        numpy.ndarray
            (n,) [SI].
        """
        if isinstance(param, Dist):
            return self.values[param.path]
        return np.full(self.index.size, float(param))


def uniforms(design: str, seed: int, start: int, stop: int, dims: int) -> np.ndarray:
    """Uniforms in (0, 1) for sample indices start .. stop - 1, each sample's from its
    own stream (random) or from its row of one scrambled Sobol' sequence (sobol).

    Parameters
    ----------
    design : str
        random or sobol (saltelli draws as random does).
    seed : int
        The run's seed.
    start, stop : int
        The sample indices [-].
    dims : int
        The dispersed inputs [-].

    Returns
    -------
    numpy.ndarray
        (stop - start, dims) [-].
    """
    n = stop - start
    if dims == 0:
        return np.empty((n, 0))
    if design == "sobol":
        engine = qmc.Sobol(d=dims, scramble=True, seed=streams.sobol_scramble(seed))
        if start:
            engine.fast_forward(start)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # balance needs n = 2^k; blocks are fine
            u = engine.random(n)
    else:
        u = streams.inputs(seed, np.arange(start, stop, dtype=np.uint64), dims)
    return np.clip(u + _EPS, _EPS, 1.0 - _EPS)


def draw(profile: MissionProfile, start: int, stop: int) -> SampleSet:
    """Draw the dispersed parameters of samples start .. stop - 1.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    start, stop : int
        The sample indices [-].

    Returns
    -------
    SampleSet
        [SI].
    """
    dists = profile.dispersed()
    u = uniforms(profile.run.design, profile.run.seed, start, stop, len(dists))
    values = {d.path: np.asarray(d.ppf(u[:, j]), dtype=float) for j, d in enumerate(dists)}
    return SampleSet(index=np.arange(start, stop), values=values)


#: the Saltelli design's factor for every per-sample random source at once (a random
#: vibration's realisation, the noises): its rows run A's inputs with B's realisations
RANDOM_SOURCES = "random_sources"


def saltelli_factors(profile: MissionProfile) -> list[str]:
    """The Saltelli design's factors: each dispersed input by its key path, then
    RANDOM_SOURCES where the profile draws any (MissionProfile.random_sources).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    list of str
        In the order the report shows them.
    """
    return [d.path for d in profile.dispersed()] + ([RANDOM_SOURCES] if profile.random_sources else [])


def saltelli_rows(profile: MissionProfile, A: SampleSet) -> list[tuple[str, SampleSet]]:
    """The Saltelli design's rows for the samples of A (drawn by draw, contiguous): ("B", B)
    and for each factor j (saltelli_factors) (j, A_B^j), A with j's column from B; none
    where nothing is dispersed or random.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    A : SampleSet
        The run's samples start .. stop - 1.

    Returns
    -------
    list of (str, SampleSet)
        [SI].
    """
    factors = saltelli_factors(profile)
    if not factors or not len(A):
        return []
    start = streams.SALTELLI_B + int(A.index[0])
    B = draw(profile, start, start + len(A))
    rows = [("B", B)]
    for j in factors:
        if j == RANDOM_SOURCES:
            rows.append((j, SampleSet(B.index, A.values)))
        else:
            rows.append((j, SampleSet(A.index, {**A.values, j: B.values[j]})))
    return rows
