"""The report's navigation page: the review board's statistics (CEP, DRMS, the CEP rate) in
nautical miles and metres, the north/east scatter of the final errors with their error
ellipses, CEP over the mission, and the Schuler and Foucault oscillations of one traced sample.

The numbers come from summary.json's `navigation_statistics` and `cep_history` and from the
signed final errors of samples.parquet (`*.position_final_north` / `_east`); this module
computes only what the page draws from them: the error ellipses (`error_ellipse`) and the
two periods (`schuler_period`, `foucault_period`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from oscbudget.ins.linear import EARTH_RATE
from oscbudget.report import figures

#: the international nautical mile [m]
NMI = 1852.0
#: the statistics of summary.json's navigation_statistics, in the table's order, with their names
STATISTICS = (("cep50", "CEP50"), ("cep95", "CEP95 (R95)"), ("drms", "DRMS"), ("twice_drms", "2DRMS"),
              ("cep_rate", "CEP rate"))
#: each radial metric and its signed (north, east) columns of samples.parquet (two_axis)
SIGNED = {
    "ins.position_error_final": ("ins.position_final_north", "ins.position_final_east"),
    "conventional.position_error_final": ("conventional.position_final_north", "conventional.position_final_east"),
    "nav.aided_position_error_final": ("nav.aided_position_final_north", "nav.aided_position_final_east"),
}
#: the systems' names on the page
SYSTEMS = {"ins": "oscillogyro, unaided", "conventional": "conventional gyro, unaided", "nav": "oscillogyro, aided"}
#: the error ellipses drawn: probability inside [-]
ELLIPSE_P = (0.50, 0.95)
#: the most samples the scatter draws (the ellipses use every sample)
SCATTER_POINTS = 3000
#: the fewest samples the scatter and its ellipses are drawn of (a covariance of 2 is one direction)
MIN_SCATTER = 3


def chi2_scale(p: float) -> float:
    """The scale k of the error ellipse holding probability p of a two-dimensional normal
    error: its squared Mahalanobis distance is chi-square with 2 degrees of freedom, whose
    distribution function is 1 - exp(-k^2 / 2), so

    .. math:: k = \\sqrt{-2 \\ln(1 - p)}

    (1.1774 at p = 0.5, 2.4477 at p = 0.95).

    Parameters
    ----------
    p : float
        The probability inside, 0 < p < 1 [-].

    Returns
    -------
    float
        The semi-axes in sigmas along each eigen-axis [-].
    """
    return math.sqrt(-2.0 * math.log1p(-p))


@dataclass(frozen=True)
class Ellipse:
    """The error ellipses of a set of north/east errors, from their mean and covariance.

    Attributes
    ----------
    centre : numpy.ndarray
        (2,) the samples' mean, (north, east) [m].
    sigma : tuple of float
        The standard deviations along the major and the minor eigen-axis [m].
    axes : numpy.ndarray
        (2, 2) the unit eigenvectors as columns, major first, each (north, east) [-].
    azimuth : float
        The major axis's direction from north toward east, in [0, pi) [rad].
    """

    centre: np.ndarray
    sigma: tuple[float, float]
    axes: np.ndarray
    azimuth: float

    @property
    def spread(self) -> bool:
        """Whether the errors spread at all: False where the major sigma is zero, or a few
        rounding errors of the mean (every sample's error the same: nothing dispersed, no
        noise), when there is no ellipse to draw."""
        return self.sigma[0] > 1e-9 * float(np.max(np.abs(self.centre)))

    @property
    def round(self) -> bool:
        """Whether the two sigmas are equal (to 1e-9): the covariance is a multiple of the
        identity, every direction an eigen-axis, and the azimuth means nothing."""
        return self.sigma[0] - self.sigma[1] <= 1e-9 * self.sigma[0]

    def semi_axes(self, p: float) -> tuple[float, float]:
        """The semi-axes of the ellipse holding probability p of a normal error.

        Parameters
        ----------
        p : float
            [-].

        Returns
        -------
        major, minor : float
            [m].
        """
        k = chi2_scale(p)
        return k * self.sigma[0], k * self.sigma[1]

    def outline(self, p: float, points: int = 181) -> np.ndarray:
        """The ellipse of probability p as a closed curve.

        Parameters
        ----------
        p : float
            [-].
        points : int
            Points along it.

        Returns
        -------
        numpy.ndarray
            (points, 2) (north, east) [m].
        """
        a, b = self.semi_axes(p)
        th = np.linspace(0.0, 2.0 * np.pi, points)
        return self.centre + np.outer(a * np.cos(th), self.axes[:, 0]) + np.outer(b * np.sin(th), self.axes[:, 1])


def error_ellipse(north: np.ndarray, east: np.ndarray) -> Ellipse:
    """The error ellipse of north/east errors: the eigen-decomposition of their sample
    covariance (divisor N - 1) about their mean.

    .. math:: C = V \\,\\mathrm{diag}(\\sigma_1^2, \\sigma_2^2)\\, V^T, \\quad \\sigma_1 \\ge \\sigma_2

    The ellipse of probability p has the semi-axes k sigma_1 and k sigma_2 along V's columns,
    k = chi2_scale(p), for a normal error; for another it is the normal error's of the same
    covariance.

    Parameters
    ----------
    north, east : numpy.ndarray
        (N,) the signed errors, N >= 2 [m].

    Returns
    -------
    Ellipse
        Where every error is the same, sigma is (0, 0) (spread False); where the sigmas are
        equal (round True), the azimuth is that of numpy's eigenvector, not of the errors.
    """
    x = np.column_stack([np.asarray(north, dtype=float), np.asarray(east, dtype=float)])
    cov = np.cov(x, rowvar=False)
    values, vectors = np.linalg.eigh(cov)  # ascending
    values = np.clip(values, 0.0, None)  # a rounding error's negative on a degenerate set
    major, minor = vectors[:, 1], vectors[:, 0]
    if major[0] < 0 or (major[0] == 0 and major[1] < 0):
        major = -major
    minor = np.array([-major[1], major[0]])  # right-handed in (north, east): east of north by +90 deg
    azimuth = math.atan2(major[1], major[0]) % math.pi
    return Ellipse(x.mean(axis=0), (math.sqrt(values[1]), math.sqrt(values[0])), np.column_stack([major, minor]),
                   azimuth)


def schuler_period(gravity: float, radius: float, latitude: float = 0.0, earth_rate: float = EARTH_RATE) -> float:
    """The period of the two-axis platform's free oscillation (ins.linear's model: the
    Foucault pendulum z'' - 2 i Omega sin L z' + W_s^2 z = 0):

    .. math:: T_S = 2\\pi / \\sqrt{g / R + (\\Omega \\sin L)^2}

    84.3 min at 52 deg; 2 pi sqrt(R / g) = 84.4 min, the Schuler period, at the equator.

    Parameters
    ----------
    gravity : float
        [m/s^2].
    radius : float
        [m].
    latitude : float
        [rad].
    earth_rate : float
        [rad/s].

    Returns
    -------
    float
        [s].
    """
    return 2.0 * math.pi / math.sqrt(gravity / radius + (earth_rate * math.sin(latitude)) ** 2)


def foucault_period(latitude: float, earth_rate: float = EARTH_RATE) -> float:
    """The period in which the Schuler oscillation's plane turns once, 2 pi / (Omega |sin L|):
    33.85 h at 45 deg, infinite at the equator.

    Parameters
    ----------
    latitude : float
        [rad].
    earth_rate : float
        [rad/s].

    Returns
    -------
    float
        [s] (inf at L = 0).
    """
    s = abs(math.sin(latitude))
    return math.inf if s == 0 else 2.0 * math.pi / (earth_rate * s)


def _cells(entry: dict | None, rate: bool) -> dict:
    """A statistic's value and interval in nmi (nmi/h) and m (m/h)."""
    from oscbudget.report.content import num  # content imports this module

    entry = entry or {}
    v, ci = entry.get("value"), entry.get("ci") or [None, None]
    per_m = 3600.0 if rate else 1.0

    def fmt(x: float | None, k: float) -> str:
        return num(None if x is None else x * k)

    out = {}
    for key, k in (("nmi", per_m / NMI), ("m", per_m)):
        out[key] = fmt(v, k)
        out[f"{key}_ci"] = f"[{fmt(ci[0], k)}, {fmt(ci[1], k)}]"
    out["unit_nmi"], out["unit_m"] = ("nmi/h", "m/h") if rate else ("nmi", "m")
    return out


def system_of(metric: str) -> str:
    """A radial metric's system as the page names it ('oscillogyro, unaided', ...).

    Parameters
    ----------
    metric : str
        e.g. ins.position_error_final.

    Returns
    -------
    str
    """
    return SYSTEMS.get(metric.split(".", 1)[0], metric)


def columns_wanted(summary: dict) -> list[str]:
    """The columns of samples.parquet the page reads: each radial metric of the run's
    navigation statistics, and its signed pair where the run has one.

    Parameters
    ----------
    summary : dict
        summary.json.

    Returns
    -------
    list of str
    """
    names = list(summary.get("navigation_statistics") or {})
    return names + [c for n in names for c in SIGNED.get(n, ())]


def _ins_value(profile: dict, key: str) -> float:
    """An ins key of the run's profile in SI (its declared default where it is not given or
    cannot be read: the value the run used)."""
    from oscbudget.config import fields
    from oscbudget.config.units import UnitProblem, to_si

    default = float(fields.key(fields.INS, key).default)
    raw = ((profile or {}).get("ins") or {}).get(key)
    if raw is None:
        return default
    try:
        return to_si(raw, fields.key(fields.INS, key).kind)
    except UnitProblem:
        return default


def page(summary: dict, frame: Any, tr: dict | None, profile_text: str) -> tuple[dict | None, dict[str, str]]:
    """What the navigation page shows, and its figures.

    Parameters
    ----------
    summary : dict
        summary.json [SI].
    frame : pandas.DataFrame
        The samples' columns, holding columns_wanted(summary) where the run has them [SI].
    tr : dict or None
        traces.npz.
    profile_text : str
        The profile as it ran (its ins.latitude, gravity and earth_radius).

    Returns
    -------
    view : dict or None
        None where the run has no horizontal position metric; else 'shown' and, when shown,
        the table's rows and the figures' captions, otherwise 'reason'.
    figs : dict
        Figure name -> SVG (nav_scatter, nav_cep and, two_axis, nav_schuler), '' where it is
        not drawn (its note then says why).
    """
    if "ins.position_error_final" not in summary["metrics"]:
        return None, {}
    stats = summary.get("navigation_statistics")
    if not stats:
        return {"shown": False, "reason": (
            "This results folder's summary.json has no navigation_statistics (it was written by an oscbudget before "
            "they were added), so the navigation page (CEP, DRMS, the CEP rate, the error ellipses) is left out: "
            "run the profile again to have it.")}, {}
    two_axis = summary.get("ins_model") == "two_axis"
    rows = []
    for metric, entry in stats.items():
        for key, label in STATISTICS:
            rows.append({"metric": metric, "system": system_of(metric), "statistic": label, "first": key == "cep50",
                         **_cells(entry.get(key), key == "cep_rate")})
    said = [f"The radial error is {r}." for r in dict.fromkeys(e.get("radial") for e in stats.values()) if r]
    said += [str(i) for i in dict.fromkeys(e.get("intervals") for e in stats.values()) if i]
    view: dict[str, Any] = {"shown": True, "two_axis": two_axis, "rows": rows, "method": " ".join(said)}
    figs: dict[str, str] = {}
    figs["nav_scatter"], view["scatter_note"] = _scatter(summary, frame, two_axis)
    figs["nav_cep"], view["cep_note"] = _cep(summary)
    if two_axis:
        figs["nav_schuler"], view["schuler_note"] = _schuler(tr, profile_text)
    return view, figs


def _scatter(summary: dict, frame: Any, two_axis: bool) -> tuple[str, str]:
    """two_axis: the signed final errors' scatter with the ellipses and the CEP circle, per
    system; single_axis: a histogram of |x| with CEP50 and CEP95."""
    stats = summary["navigation_statistics"]
    if not two_axis:
        bars = [(system_of(m), frame[m].to_numpy(), stats[m]["cep50"]["value"], stats[m]["cep95"]["value"])
                for m in stats if m in frame]
        if not bars:
            return "", "samples.parquet holds none of the radial errors, so their histogram is left out."
        return figures.radial_histogram(bars), (
            "The radial error of the single-axis loop is |x|: its histogram over the samples, with CEP50 (the median) "
            "and CEP95 from summary.json.")
    panels: list[dict] = []
    missing, few = [], 0
    for m in stats:
        pair = SIGNED.get(m)
        if pair is None or not all(c in frame for c in pair):
            missing.append(m)
            continue
        north, east = frame[pair[0]].to_numpy(), frame[pair[1]].to_numpy()
        if north.size < MIN_SCATTER:
            few = north.size
            continue
        panels.append({"title": system_of(m), "north": north[:SCATTER_POINTS], "east": east[:SCATTER_POINTS],
                       "samples": north.size, "ellipse": error_ellipse(north, east),
                       "cep50": stats[m]["cep50"]["value"]})
    if few:
        return "", (f"The run has {few} sample{'s' if few != 1 else ''}: the scatter of the final errors and their "
                    f"error ellipses need {MIN_SCATTER} at least (a covariance of fewer is no estimate), so they are "
                    "not drawn. The statistics above are the run's.")
    note = ("Each sample's signed final error, north against east (the first "
            f"{SCATTER_POINTS} samples drawn where there are more; the ellipses use every sample). The 50 % and 95 % "
            "error ellipses are those of a normal error with the samples' mean and covariance: semi-axes "
            f"{chi2_scale(0.5):.4f} and {chi2_scale(0.95):.4f} sigma along the covariance's eigen-axes (drawn), "
            "centred at the samples' mean. The CEP circle has the radius CEP50 of summary.json and is centred at the "
            "true position (the origin): half the samples lie inside it.")
    if missing:
        note += (" samples.parquet has no signed north/east pair of " + ", ".join(missing) + " (a run before they "
                 "were added), so no scatter of it is drawn.")
    if not panels:
        return "", ("samples.parquet has no signed north/east pair of " + ", ".join(missing) + " (a run before they "
                    "were added), so the scatter of the final errors and their error ellipses are not drawn.")
    if any(not p["ellipse"].spread for p in panels):
        note += (" Where every sample's final error is the same (nothing dispersed and no noise), there is no spread: "
                 "no ellipse is drawn, and the panel says so.")
    return figures.error_scatter(panels), note


def _cep(summary: dict) -> tuple[str, str]:
    """CEP(t) with its band and the fitted rate, per system."""
    hist = summary.get("cep_history") or {}
    stats = summary["navigation_statistics"]
    panels = []
    for m, h in hist.items():
        rate = (stats.get(m) or {}).get("cep_rate") or {}
        panels.append({"title": system_of(m), "t": np.asarray(h["t"], dtype=float),
                       "cep50": np.asarray(h["cep50"], dtype=float),
                       "lo": np.asarray([np.nan if v is None else v for v in h["lo"]], dtype=float),
                       "hi": np.asarray([np.nan if v is None else v for v in h["hi"]], dtype=float),
                       "fit": h.get("fit"), "rate": rate.get("value"), "rate_ci": rate.get("ci")})
    if not panels:
        return "", "summary.json holds no cep_history, so CEP over the mission is not drawn."
    return figures.cep_history(panels), (
        "CEP50 over the mission from all the run's samples at each epoch of a fixed grid, with its distribution-free "
        "95 % interval (the band), and the least-squares line whose slope is the CEP rate, over the span it was "
        "fitted on.")


def _schuler(tr: dict | None, profile_text: str) -> tuple[str, str]:
    """The Schuler and Foucault oscillations of one traced sample's unaided position error."""
    if tr is None or "nav_position" not in tr:
        return "", "The folder holds no traces of the two-axis platform, so the Schuler and Foucault figure is left out."
    import yaml

    try:
        profile = yaml.safe_load(profile_text) if profile_text else {}
    except yaml.YAMLError:
        profile = {}
    profile = profile if isinstance(profile, dict) else {}
    lat = _ins_value(profile, "latitude")
    ts = schuler_period(_ins_value(profile, "gravity"), _ins_value(profile, "earth_radius"), lat)
    tf = foucault_period(lat)
    pos = np.asarray(tr["nav_position"], dtype=float)  # (samples, times, (north, east))
    final = np.hypot(pos[:, -1, 0], pos[:, -1, 1])
    i = int(np.argsort(final)[(final.size - 1) // 2])  # the traced sample of median final error
    svg = figures.schuler_foucault(np.asarray(tr["t"], dtype=float), pos[i, :, 0], pos[i, :, 1], i, ts, tf,
                                   math.degrees(lat))
    return svg, (f"Sample {i}'s unaided position error (the traced sample of median final error). The free "
                 "oscillation of a local-level platform is the Schuler oscillation, period "
                 "2 pi / sqrt(g / R + (Omega sin L)^2), in a plane that turns at Omega sin L (clockwise seen from "
                 "above in the northern hemisphere): the Foucault period 2 pi / (Omega sin L). The markers are "
                 "multiples of each period from the start; a period longer than the mission (the Foucault period, "
                 "or the Schuler period on a short mission) is said so on the figure.")
