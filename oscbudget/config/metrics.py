"""The stable metric names (DESIGN.md): reports, gates and tests read them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str        # SI unit as written in summary.json
    dimension: str   # dimension name of config.units, for limits
    meaning: str


#: the single-axis platform's metrics, with the oscillogyro (ins.*) and with the conventional gyro
_PLATFORM = (
    ("tilt_peak", "rad", "angle", "largest platform tilt"),
    ("velocity_error_peak", "m/s", "length_rate", "largest horizontal velocity error"),
    ("position_error_peak", "m", "length", "largest horizontal position error over the mission"),
    ("position_error_final", "m", "length", "horizontal position error at the end of the mission"),
)

METRICS: dict[str, Metric] = {m.name: m for m in (
    Metric("gyro.angle_error_peak", "rad", "angle",
           "largest indicated two-axis angle error (displacement mode; closed loop: the platform angle the gyro gives)"),
    Metric("gyro.rate_error_peak", "rad/s", "angular_rate",
           "largest indicated two-axis rate error (rate mode; closed loop: the platform drift the gyro gives)"),
    Metric("gyro.angle_noise_rms", "rad", "angle",
           "expected RMS of the indicated angle error from random vibration, in closed form from the PSD"),
    Metric("gyro.rate_noise_rms", "rad/s", "angular_rate",
           "expected RMS of the indicated rate error (open loop) or of the platform's drift (closed loop) "
           "from random vibration, in closed form from the PSD"),
    Metric("gyro.decay_time", "s", "time", "ln(20) / (zeta p): the transient's 5 % time"),
    *(Metric(f"ins.{what}", unit, dim, meaning) for what, unit, dim, meaning in _PLATFORM),
    *(Metric(f"ins.{what}_{ch}", unit, dim, f"{meaning}, {ch} channel (two_axis)")
      for ch in ("north", "east")
      for what, unit, dim, meaning in (
          ("velocity_error_peak", "m/s", "length_rate", "largest velocity error"),
          ("position_error_peak", "m", "length", "largest position error"),
          ("position_error_final", "m", "length", "position error at the end of the mission"))),
    Metric("nav.aided_position_error_peak", "m", "length",
           "largest horizontal position error after Kalman-filter aiding (truth less the filter's estimate)"),
    Metric("nav.aided_position_error_final", "m", "length",
           "horizontal position error after aiding at the end of the mission"),
    *(Metric(f"nav.aided_position_error_{what}_{ch}", "m", "length", f"{meaning}, {ch} channel (two_axis)")
      for ch in ("north", "east")
      for what, meaning in (("peak", "largest aided position error"),
                            ("final", "aided position error at the end of the mission"))),
    *(Metric(f"{prefix}position_final_{ch}", "m", "length",
             f"{who}'s {ch} position error at the end of the mission, signed (ins.linear's error state "
             f"r_{ch[0].upper()}, positive {ch}; two_axis): "
             f"{prefix}position_error_final is sqrt(north^2 + east^2) of this pair")
      for prefix, who in (("ins.", "the unaided platform"), ("nav.aided_", "the aided solution"),
                          ("conventional.", "the conventional gyro's platform"))
      for ch in ("north", "east")),
    Metric("nav.nees_mean", "-", "dimensionless",
           "the sample's normalised estimation error squared, averaged over the fix epochs (the ensemble "
           "mean equals the number of assessed states for a consistent filter; bounds in summary.json)"),
    Metric("conventional.drift_peak", "rad/s", "angular_rate",
           "largest drift of a spinning-wheel gyro with the same H and mass-centre offsets (its pendulosity "
           "m z_c under the force across its spin axis; a radial offset on a wheel is a rotating unbalance)"),
    *(Metric(f"conventional.{what}", unit, dim, f"{meaning}, with the conventional gyro")
      for what, unit, dim, meaning in _PLATFORM),
)}



#: the horizontal radial errors at the mission's end, each with its signed (north, east) pair
#: (two_axis; a single_axis platform's radial error is |x|, and it has no pair): the metrics the
#: navigation statistics (analyses.navigation) are made of, and whose errors the run keeps at
#: the CEP epochs (radial_epochs) for CEP(t)
RADIAL = {
    "ins.position_error_final": ("ins.position_final_north", "ins.position_final_east"),
    "conventional.position_error_final": ("conventional.position_final_north", "conventional.position_final_east"),
    "nav.aided_position_error_final": ("nav.aided_position_final_north", "nav.aided_position_final_east"),
}


@dataclass(frozen=True)
class Statistic:
    """A navigation statistic of a radial metric (RADIAL), which a limit may name
    (`statistic:`) in place of a percentile.

    name : its key;  label : how a table names it;  dimension : its bound's (config.units);
    unit : its SI unit in summary.json;  percentile : the percentile it is [%], None for one
    that is not;  meaning : one line for an engineer."""

    name: str
    label: str
    dimension: str
    unit: str
    percentile: float | None
    meaning: str


STATISTICS: dict[str, Statistic] = {s.name: s for s in (
    Statistic("cep50", "CEP50", "length", "m", 50.0,
              "circular error probable: the median radial error, the radius holding half the samples"),
    Statistic("cep95", "CEP95", "length", "m", 95.0, "the radius holding 95 % of the samples (R95)"),
    Statistic("drms", "DRMS", "length", "m", None, "the root-mean-square radial error, sqrt(mean(north^2 + east^2))"),
    Statistic("twice_drms", "2DRMS", "length", "m", None, "twice the DRMS"),
    Statistic("cep_rate", "CEP rate", "length_rate", "m/s", None,
              "the least-squares slope of CEP50(t) over the mission's unaided part (nmi/h is the usual unit)"),
)}

#: the most epochs at which the run keeps each sample's radial error, for CEP(t)
RADIAL_EPOCHS = 64


def radial_epochs(n_times: int) -> np.ndarray:
    """The output indices at which each sample's radial errors are kept for CEP(t): at most
    RADIAL_EPOCHS of them, as evenly spread over the output grid as whole indices allow,
    from t = 0 to the mission's end (the last output time) inclusive.

    Parameters
    ----------
    n_times : int
        The output times, K + 1 [-].

    Returns
    -------
    numpy.ndarray
        Increasing output indices, int64, the last n_times - 1 [-].
    """
    g = min(RADIAL_EPOCHS, n_times)
    return np.unique(np.round(np.linspace(0, n_times - 1, g)).astype(np.int64))


#: the columns the engines (engine.analytic, engine.ode) and the platform kernel write, in order
ENGINE_COLUMNS = ("gyro_peak", "tilt_peak", "velocity_peak", "position_peak", "position_final")


def engine_metric_names(gyro_metric: str, system: str = "ins") -> tuple[str, ...]:
    """The result names of ENGINE_COLUMNS, in order: the gyro's peak, then the
    platform's tilt, velocity and position.

    Parameters
    ----------
    gyro_metric : str
        gyro.angle_error_peak, gyro.rate_error_peak or conventional.drift_peak.
    system : str
        'ins' or 'conventional'.

    Returns
    -------
    tuple of str
    """
    return (gyro_metric, f"{system}.tilt_peak", f"{system}.velocity_error_peak", f"{system}.position_error_peak",
            f"{system}.position_error_final")
