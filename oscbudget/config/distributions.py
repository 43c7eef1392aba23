"""A dispersed parameter and its maths: nominal value, mean and standard deviation, CDF and
inverse CDF. Parameters are in SI except the dimensionless gsd and sigma. The profile reader
(config) makes them; sampling draws from them; the navigation filter takes their moments."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

#: the parameters each kind takes, in the order a profile lists them
KINDS: dict[str, tuple[str, ...]] = {
    "normal": ("mean", "sd"),
    "uniform": ("low", "high"),
    "truncnormal": ("mean", "sd", "low", "high"),
    "lognormal": ("median", "gsd"),
    "tolerance": ("nominal", "tol", "sigma"),
}
#: the parameters that keep no unit (the rest take the dispersed value's)
DIMENSIONLESS = ("gsd", "sigma")
#: the tolerance kind's sigma when the profile gives none: tol is a 3-sigma bound
TOLERANCE_SIGMA = 3.0


@dataclass(frozen=True)
class Dist:
    """A dispersed parameter: kind (one of KINDS), params [SI], and where the profile gives
    it (key path, line)."""

    kind: str
    params: dict[str, float]
    path: str
    line: int

    def nominal(self) -> float:
        """The value when nothing is dispersed: the mean of a normal, the middle of a
        uniform, the median of a lognormal, the nominal of a tolerance.

        Returns
        -------
        float
            [SI].
        """
        p = self.params
        if self.kind == "normal":
            return p["mean"]
        if self.kind == "uniform":
            return 0.5 * (p["low"] + p["high"])
        if self.kind == "truncnormal":
            return min(max(p["mean"], p["low"]), p["high"])
        if self.kind == "lognormal":
            return p["median"]
        return p["nominal"]

    def mean_sd(self) -> tuple[float, float]:
        """The distribution's mean and standard deviation.

        Returns
        -------
        mean, sd : float
            [SI].
        """
        p = self.params
        if self.kind == "normal":
            return p["mean"], p["sd"]
        if self.kind == "uniform":
            return 0.5 * (p["low"] + p["high"]), (p["high"] - p["low"]) / math.sqrt(12.0)
        if self.kind == "truncnormal":
            a, b = (p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"]
            t = stats.truncnorm(a, b, loc=p["mean"], scale=p["sd"])
            return float(t.mean()), float(t.std())
        if self.kind == "lognormal":
            s2 = math.log(p["gsd"]) ** 2
            mean = p["median"] * math.exp(0.5 * s2)
            return mean, mean * math.sqrt(math.expm1(s2))
        return p["nominal"], p["tol"] / p["sigma"]

    def prob_below(self, x: float) -> float:
        """P(X <= x).

        Parameters
        ----------
        x : float
            [SI].

        Returns
        -------
        float
            [-].
        """
        p = self.params
        if self.kind == "uniform":
            return float(np.clip((x - p["low"]) / (p["high"] - p["low"]), 0.0, 1.0))
        if self.kind == "truncnormal":
            a, b = (p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"]
            return float(stats.truncnorm.cdf(x, a, b, loc=p["mean"], scale=p["sd"]))
        if self.kind == "lognormal":
            return 0.0 if x <= 0 else float(special.ndtr(np.log(x / p["median"]) / np.log(p["gsd"])))
        mid = self.nominal()
        sd = p["sd"] if self.kind == "normal" else p["tol"] / p["sigma"]
        return float(x >= mid) if sd == 0 else float(special.ndtr((x - mid) / sd))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF.

        Parameters
        ----------
        u : numpy.ndarray
            Probabilities in (0, 1) [-].

        Returns
        -------
        numpy.ndarray
            Values shaped as u [SI].
        """
        p = self.params
        if self.kind == "normal":
            return p["mean"] + p["sd"] * special.ndtri(u)
        if self.kind == "uniform":
            return p["low"] + (p["high"] - p["low"]) * u
        if self.kind == "truncnormal":
            a = (p["low"] - p["mean"]) / p["sd"]
            b = (p["high"] - p["mean"]) / p["sd"]
            return stats.truncnorm.ppf(u, a, b, loc=p["mean"], scale=p["sd"])
        if self.kind == "lognormal":
            return p["median"] * p["gsd"] ** special.ndtri(u)
        return p["nominal"] + p["tol"] / p["sigma"] * special.ndtri(u)


#: a profile value: fixed [SI] or dispersed
Param = float | Dist


def on_the_circle(path: str, line: int) -> Dist:
    """A phase's default: uniform over a turn, [0, 2 pi) [rad] (the spin phase, a line's, the
    hunt's), where the profile gives none.

    Parameters
    ----------
    path : str
        The key path.
    line : int
        The profile line it is charged to.

    Returns
    -------
    Dist
    """
    return Dist("uniform", {"low": 0.0, "high": 2 * math.pi}, path, line)


def nominal(x: Param) -> float:
    """A parameter's nominal value, fixed or dispersed (Dist.nominal).

    Parameters
    ----------
    x : float or Dist
        The parameter [SI].

    Returns
    -------
    float
        [SI].
    """
    return x.nominal() if isinstance(x, Dist) else float(x)


def problem(kind: str, p: dict[str, float]) -> str | None:
    """What is wrong with a kind's parameters, or None.

    Parameters
    ----------
    kind : str
        One of KINDS.
    p : dict
        Its parameters [SI, gsd and sigma dimensionless].

    Returns
    -------
    str or None
        The message.
    """
    if kind in ("normal", "truncnormal") and p["sd"] < 0:
        return f"sd must be >= 0, got {p['sd']:g}"
    if kind == "truncnormal" and p["sd"] == 0:
        return "truncnormal needs sd > 0"
    if kind in ("uniform", "truncnormal") and not p["low"] < p["high"]:
        return f"low must be below high, got low {p['low']:g} and high {p['high']:g}"
    if kind == "lognormal" and not p["median"] > 0:
        return f"median must be > 0, got {p['median']:g}"
    if kind == "lognormal" and not p["gsd"] >= 1:
        return f"gsd (geometric standard deviation) must be >= 1, got {p['gsd']:g}"
    if kind == "tolerance" and p["tol"] < 0:
        return f"tol must be >= 0, got {p['tol']:g}"
    if kind == "tolerance" and not p["sigma"] > 0:
        return f"sigma must be > 0, got {p['sigma']:g}"
    return None
