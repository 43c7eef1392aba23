"""The mission profile: read, validate every field (collecting every problem), freeze.

Every physical value becomes a float in SI or a `Dist` whose parameters are in SI.
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import io
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import special, stats

from oscbudget.config.presets import PRESETS, preset_damping
from oscbudget.config.units import UnitProblem, expectation, to_si
from oscbudget.config.yamltree import YamlProblem, YNode, parse_yaml
from oscbudget.errors import Problem, ProfileError
from oscbudget.gyro.demod import group_delay
from oscbudget.gyro.loop import default_servo_bandwidth, loop_modes, unstable
from oscbudget.gyro.params import gyro_constants
from oscbudget.ins.linear import MOUNTS
from oscbudget.metrics import METRICS

MAX_SAMPLES = 100_000_000
MAX_FILE_BYTES = 5_000_000
#: longest output step of the navigation layer: its step series is exact to (W_s L)^5 / 120 [s]
MAX_NAV_STEP = 60.0
#: probability a distribution may put outside a parameter's range before it is an error
OUT_OF_RANGE = 1e-9

_DIST_KEYS = {
    "normal": ("mean", "sd"),
    "uniform": ("low", "high"),
    "truncnormal": ("mean", "sd", "low", "high"),
    "lognormal": ("median", "gsd"),
    "tolerance": ("nominal", "tol", "sigma"),
}


@dataclass(frozen=True)
class Dist:
    """A dispersed parameter. params are in SI except the dimensionless gsd and sigma."""

    kind: str
    params: dict[str, float]
    path: str
    line: int

    def nominal(self) -> float:
        p = self.params
        return {
            "normal": lambda: p["mean"],
            "uniform": lambda: 0.5 * (p["low"] + p["high"]),
            "truncnormal": lambda: min(max(p["mean"], p["low"]), p["high"]),
            "lognormal": lambda: p["median"],
            "tolerance": lambda: p["nominal"],
        }[self.kind]()

    def mean_sd(self) -> tuple[float, float]:
        """The distribution's mean and standard deviation."""
        p = self.params
        if self.kind == "normal":
            return p["mean"], p["sd"]
        if self.kind == "uniform":
            return 0.5 * (p["low"] + p["high"]), (p["high"] - p["low"]) / math.sqrt(12.0)
        if self.kind == "truncnormal":
            a, b = (p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"]
            d = stats.truncnorm(a, b, loc=p["mean"], scale=p["sd"])
            return float(d.mean()), float(d.std())
        if self.kind == "lognormal":
            s2 = math.log(p["gsd"]) ** 2
            mean = p["median"] * math.exp(0.5 * s2)
            return mean, mean * math.sqrt(math.expm1(s2))
        return p["nominal"], p["tol"] / p["sigma"]

    def prob_below(self, x: float) -> float:
        """P(X <= x)."""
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
        """Inverse CDF at u in (0, 1)."""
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


Param = float | Dist


def nominal(x: Param) -> float:
    return x.nominal() if isinstance(x, Dist) else float(x)


@dataclass(frozen=True)
class GyroSpec:
    preset: str | None
    mode: str
    A: Param
    B: Param
    C: Param
    spin_rate: Param
    mass: Param
    stiffness: Param
    damping_ratio: Param
    x_c: Param
    z_c: Param


@dataclass(frozen=True)
class Segment:
    until: Param
    a_x: Param
    a_y: Param
    a_z: Param
    ramp: Param


@dataclass(frozen=True)
class MotionTable:
    """A sampled specific-force (and, optionally, case turn-rate) history from CSV, SI,
    linearly interpolated between rows. rate_x, rate_y are zero unless the file has them."""

    path: str
    t: np.ndarray
    a_x: np.ndarray
    a_y: np.ndarray
    a_z: np.ndarray
    rate_x: np.ndarray
    rate_y: np.ndarray
    has_rates: bool
    sha256: str = ""  # of the file's bytes: part of the profile's hash


@dataclass(frozen=True)
class RandomVibration:
    """Random vibration along a case axis from its one-sided PSD: breakpoints nu [rad/s] and
    psd [(m/s^2)^2/Hz], straight lines between them on log-log axes, nothing outside."""

    axis: str
    nu: tuple[float, ...]
    psd: tuple[float, ...]
    path: str


@dataclass(frozen=True)
class Vibration:
    axis: str
    amplitude: Param
    frequency: Param  # angular frequency [rad/s]
    phase: Param


@dataclass(frozen=True)
class MotionSpec:
    duration: float
    start: str
    segments: tuple[Segment, ...] | None
    table: MotionTable | None
    vibration: tuple[Vibration, ...]
    random: tuple[RandomVibration, ...] = ()


@dataclass(frozen=True)
class FixSpec:
    """Position or velocity fixes: one every `every` [s] (a multiple of the output step),
    each axis with white noise of standard deviation sigma [m or m/s]."""

    every: float
    sigma: float
    line: int


@dataclass(frozen=True)
class Aiding:
    position_fix: FixSpec | None
    velocity_fix: FixSpec | None
    outages: tuple[tuple[float, float], ...]  # no fixes with start <= t <= end [s]


@dataclass(frozen=True)
class InsSpec:
    """The platform. With two_axis, initial_tilt and accelerometer_bias are the north
    channel's; the east channel draws its own values from the same distributions
    (initial_tilt_east, accelerometer_bias_east, sample columns '... .east_channel')."""

    model: str
    earth_radius: float
    gravity: float
    latitude: float
    initial_tilt: Param
    accelerometer_bias: Param
    gyro_x_axis: str = "east"
    initial_tilt_east: Param = 0.0
    accelerometer_bias_east: Param = 0.0
    accelerometer_noise: float = 0.0  # velocity random walk N: sigma_v(t) = N sqrt(t) [m/s^1.5]
    aiding: Aiding | None = None
    #: closed: the platform is servoed to null the gyro's pick-off (gyro.loop); open: the
    #: seed's assumption, the platform held by something else while the gyro reads
    platform_loop: str = "closed"
    servo_bandwidth: float | None = None  # [rad/s]; None: gyro.loop.default_servo_bandwidth

    @property
    def closed(self) -> bool:
        return self.platform_loop == "closed"

    @property
    def navigated(self) -> bool:
        """Whether the INS layer (ins.linear, ins.kalman) runs beyond the engines' loop."""
        return self.model == "two_axis" or self.aiding is not None or self.accelerometer_noise > 0


@dataclass(frozen=True)
class RunSpec:
    samples: int
    seed: int
    model: str
    output_step: float
    design: str


@dataclass(frozen=True)
class Limit:
    metric: str
    percentile: float
    max: float | None
    min: float | None
    confidence: float
    line: int


@dataclass(frozen=True)
class MissionProfile:
    """A validated, frozen mission profile (SI throughout)."""

    name: str
    source: str
    sha256: str
    text: str
    gyro: GyroSpec
    motion: MotionSpec
    ins: InsSpec
    run: RunSpec
    limits: tuple[Limit, ...] = field(default=())

    @property
    def drift_output(self) -> bool:
        """Whether the gyro tiers hand the platform a drift, which it integrates: a rate gyro's
        reading with the loop open, or in either mode the servo's rate with the loop closed.
        Otherwise (a displacement gyro, open loop) an angle, which offsets the tilt."""
        return self.ins.closed or self.gyro.mode == "rate"

    def dispersed(self) -> list[Dist]:
        """Every dispersed parameter, in the profile's order (the sampling order)."""
        out: list[Dist] = []

        def add(*values: Param) -> None:
            out.extend(v for v in values if isinstance(v, Dist))

        g = self.gyro
        add(g.A, g.B, g.C, g.spin_rate, g.mass, g.stiffness, g.damping_ratio, g.x_c, g.z_c)
        for s in self.motion.segments or ():
            add(s.until, s.a_x, s.a_y, s.a_z, s.ramp)
        for v in self.motion.vibration:
            add(v.amplitude, v.frequency, v.phase)
        add(self.ins.initial_tilt, self.ins.accelerometer_bias,
            self.ins.initial_tilt_east, self.ins.accelerometer_bias_east)
        return out


# ----------------------------------------------------------------------------- reading


def _shown(v: float, dimension: str) -> str:
    """A bound or value as the user wrote its kind: an angle in degrees, the rest in SI."""
    if dimension == "angle":
        return f"{math.degrees(v):g} deg"
    return f"{v:g} (SI)"


class _Reader:
    """Walks the YAML tree; every check appends a Problem instead of raising."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []

    def error(self, path: str, line: int | None, message: str) -> None:
        self.problems.append(Problem(path, line, message))

    def mapping(self, node: YNode | None, path: str, allowed: tuple[str, ...],
                required: tuple[str, ...] = ()) -> dict[str, YNode] | None:
        if node is None:
            return None
        if not isinstance(node.value, dict):
            self.error(path, node.line, f"expected a mapping with keys {', '.join(allowed)}")
            return None
        for key, child in node.value.items():
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; allowed: {', '.join(allowed)}"
                self.error(f"{path}.{key or repr(key)}", child.line, f"unknown key{hint}")
        for key in required:
            if key not in node.value:
                self.error(f"{path}.{key}", node.line, "required key is missing")
        return node.value

    def quantity(self, node: YNode, path: str, dimension: str, *, dist_ok: bool = True,
                 lo: float | None = None, lo_open: bool = False, hi: float | None = None) -> Param | None:
        if isinstance(node.value, dict):
            if not dist_ok:
                self.error(path, node.line, f"a fixed value is needed here, not a distribution; {expectation(dimension)}")
                return None
            d = self.distribution(node, path, dimension)
            if d is not None and lo is not None and d.prob_below(lo) > OUT_OF_RANGE:
                self.error(path, node.line, f"{d.prob_below(lo):.2g} of the {d.kind} distribution lies at or below "
                           f"{lo:g} (SI), where the value must be {'>' if lo_open else '>='} {lo:g}; "
                           "narrow it or bound it (truncnormal, uniform)")
            return d
        try:
            v = to_si(node.value, dimension)
        except UnitProblem as exc:
            self.error(path, node.line, str(exc))
            return None
        if lo is not None and (v < lo or (lo_open and v <= lo)):
            self.error(path, node.line, f"must be {'>' if lo_open else '>='} {_shown(lo, dimension)}, got "
                       f"{_shown(v, dimension)}")
            return None
        if hi is not None and v > hi:
            self.error(path, node.line, f"must be <= {_shown(hi, dimension)}, got {_shown(v, dimension)}")
            return None
        return v

    def distribution(self, node: YNode, path: str, dimension: str) -> Dist | None:
        m: dict[str, YNode] = node.value
        kind_node = m.get("dist")
        if kind_node is None:
            self.error(f"{path}.dist", node.line, f"a distribution needs 'dist', one of {', '.join(_DIST_KEYS)}")
            return None
        kind = kind_node.value
        if not isinstance(kind, str) or kind not in _DIST_KEYS:
            close = difflib.get_close_matches(str(kind), list(_DIST_KEYS), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            self.error(f"{path}.dist", kind_node.line, f"unknown distribution {kind!r}, expected one of {', '.join(_DIST_KEYS)}{hint}")
            return None
        keys = _DIST_KEYS[kind]
        self.mapping(node, path, ("dist",) + keys, required=keys if kind != "tolerance" else keys[:2])
        params: dict[str, float] = {}
        ok = True
        for key in keys:
            child = m.get(key)
            if child is None:
                if kind == "tolerance" and key == "sigma":
                    params["sigma"] = 3.0
                    continue
                ok = False
                continue
            dim = "dimensionless" if key in ("gsd", "sigma") else dimension
            try:
                params[key] = to_si(child.value, dim)
            except UnitProblem as exc:
                self.error(f"{path}.{key}", child.line, str(exc))
                ok = False
        if not ok:
            return None
        bad = _dist_problem(kind, params)
        if bad:
            self.error(path, node.line, bad)
            return None
        return Dist(kind, params, path, node.line)

    def choice(self, node: YNode | None, path: str, options: tuple[str, ...], default: str) -> str:
        if node is None:
            return default
        if node.value not in options:
            close = difflib.get_close_matches(str(node.value), options, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            self.error(path, node.line, f"expected one of {', '.join(options)}, got {node.value!r}{hint}")
            return default
        return str(node.value)

    def integer(self, node: YNode | None, path: str, default: int, lo: int, hi: int) -> int:
        if node is None:
            return default
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not v.is_integer()):
            self.error(path, node.line, f"expected a whole number from {lo} to {hi}, got {v!r}")
            return default
        if not lo <= v <= hi:
            self.error(path, node.line, f"expected a whole number from {lo} to {hi}, got {int(v)}")
            return default
        return int(v)


def _dist_problem(kind: str, p: dict[str, float]) -> str | None:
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


# ----------------------------------------------------------------------------- sections

_GYRO_KEYS = ("preset", "mode", "A", "B", "C", "spin_rate", "mass", "stiffness", "damping_ratio", "x_c", "z_c")
_GYRO_DIMS = {"A": "inertia", "B": "inertia", "C": "inertia", "spin_rate": "angular_rate", "mass": "mass",
              "stiffness": "stiffness", "damping_ratio": "dimensionless", "x_c": "length", "z_c": "length"}
_POSITIVE = {"A", "B", "C", "spin_rate", "mass", "stiffness", "damping_ratio"}


def _gyro(r: _Reader, node: YNode | None) -> GyroSpec | None:
    m = r.mapping(node, "gyro", _GYRO_KEYS)
    if m is None:
        if node is None:
            r.error("gyro", None, "required section is missing")
        return None
    preset = None
    base: dict[str, Param] = {}
    if "preset" in m:
        preset = r.choice(m["preset"], "gyro.preset", tuple(PRESETS), "")
        base = dict(PRESETS.get(preset, {}))
    mode = r.choice(m.get("mode"), "gyro.mode", ("displacement", "rate"), "displacement")
    if preset in PRESETS:
        base["damping_ratio"] = preset_damping(mode)
    base.setdefault("z_c", 0.0)
    values: dict[str, Param] = {}
    for key, dim in _GYRO_DIMS.items():
        if key in m:
            v = r.quantity(m[key], f"gyro.{key}", dim, lo=0.0 if key in _POSITIVE else None,
                           lo_open=key in _POSITIVE, hi=1.0 if key == "damping_ratio" else None)
            if v is None:
                return None
            values[key] = v
        elif key in base:
            values[key] = base[key]
        elif preset is not None and preset not in PRESETS:
            pass  # the unknown preset is the problem already reported
        else:
            r.error(f"gyro.{key}", node.line if node else None,
                    "required (or give gyro.preset: OG1, OG2 or OG3 to take it from the seed's Table 1)")
    if len(values) < len(_GYRO_DIMS):
        return None
    dr = values["damping_ratio"]
    if nominal(dr) >= 1.0:
        r.error("gyro.damping_ratio", _line(m, "damping_ratio", node), "must be below 1 (an underdamped bar)")
    return GyroSpec(preset=preset, mode=mode, **values)  # type: ignore[arg-type]


def _line(m: dict[str, YNode], key: str, parent: YNode | None) -> int | None:
    return m[key].line if key in m else (parent.line if parent else None)


def check_gyro_physics(values: dict[str, Any]) -> list[tuple[str, str, int]]:
    """Physical consistency of one set (or arrays) of gyro parameters.

    Returns (key, message, index) for each violated condition; arrays are checked
    element-wise, index is the first failing element and the message names its values.
    """
    A, B, C = (np.asarray(values[k], dtype=float) for k in ("A", "B", "C"))
    k = np.asarray(values["stiffness"], dtype=float)
    w = np.asarray(values["spin_rate"], dtype=float)
    out: list[tuple[str, str, int]] = []
    checks = [
        ("A", A > 0, "moment of inertia A must be > 0"),
        ("B", B > 0, "moment of inertia B must be > 0"),
        ("C", C > 0, "moment of inertia C must be > 0"),
        ("A", B + C - A > 0, "B + C - A must be > 0: it is the effective angular momentum over omega"),
        ("C", A + B >= C, "a rigid body needs C <= A + B (triangle inequality of principal moments)"),
        ("B", A + C >= B, "a rigid body needs B <= A + C (triangle inequality of principal moments)"),
        ("stiffness", k / B + (C - A) * w**2 / B > 0, "p^2 = k/B + (C - A) omega^2 / B must be > 0 (the bar is unstable)"),
    ]
    for key, ok, message in checks:
        ok = np.atleast_1d(ok)
        if not ok.all():
            i = int(np.argmin(ok))
            vals = f"A={np.atleast_1d(A)[i]:.4g}, B={np.atleast_1d(B)[i]:.4g}, C={np.atleast_1d(C)[i]:.4g} kg m^2"
            out.append((key, f"{message} ({vals})", i))
    return out


_SEG_KEYS = ("until", "a_x", "a_y", "a_z", "ramp")
_VIB_KEYS = ("axis", "type", "amplitude", "frequency", "phase", "psd")


def _motion(r: _Reader, node: YNode | None, base_dir: Path) -> MotionSpec | None:
    m = r.mapping(node, "motion", ("duration", "start", "segments", "file", "vibration"), required=("duration",))
    if m is None:
        if node is None:
            r.error("motion", None, "required section is missing")
        return None
    duration = r.quantity(m["duration"], "motion.duration", "time", dist_ok=False, lo=0.0, lo_open=True) \
        if "duration" in m else None
    start = r.choice(m.get("start"), "motion.start", ("steady", "rest"), "steady")
    segments = table = None
    if ("segments" in m) == ("file" in m):
        r.error("motion", node.line if node else None, "give exactly one of 'segments' or 'file'")
    elif "segments" in m:
        segments = _segments(r, m["segments"], start, duration)
    elif isinstance(m["file"].value, str):
        table = _table(r, m["file"], base_dir, duration)
    else:
        r.error("motion.file", m["file"].line, "expected the path of a CSV file")
    vib: list[Vibration] = []
    rnd: list[RandomVibration] = []
    vnode = m.get("vibration")
    if vnode is not None:
        if not isinstance(vnode.value, list):
            r.error("motion.vibration", vnode.line, "expected a list of vibration entries")
        else:
            for i, v in enumerate(vnode.value):
                item = _vibration(r, v, f"motion.vibration[{i}]")
                if isinstance(item, RandomVibration):
                    rnd.append(item)
                elif item:
                    vib.append(item)
    if duration is None or (segments is None and table is None):
        return None
    return MotionSpec(duration=float(duration), start=start, segments=segments, table=table, vibration=tuple(vib),
                      random=tuple(rnd))


def _segments(r: _Reader, node: YNode, start: str, duration: float | None) -> tuple[Segment, ...] | None:
    if not isinstance(node.value, list) or not node.value:
        r.error("motion.segments", node.line, "expected a non-empty list of {until, a_x, a_y, a_z, ramp}")
        return None
    out: list[Segment] = []
    prev_until = 0.0
    for i, s in enumerate(node.value):
        path = f"motion.segments[{i}]"
        m = r.mapping(s, path, _SEG_KEYS, required=("until",))
        if m is None or "until" not in m:
            return None
        vals: dict[str, Param] = {}
        for key in _SEG_KEYS:
            if key not in m:
                vals[key] = 0.0
                continue
            dim = "time" if key in ("until", "ramp") else "acceleration"
            v = r.quantity(m[key], f"{path}.{key}", dim, lo=0.0 if dim == "time" else None,
                           lo_open=key == "until")
            if v is None:
                return None
            vals[key] = v
        until, ramp = nominal(vals["until"]), nominal(vals["ramp"])
        if until <= prev_until:
            r.error(f"{path}.until", m["until"].line,
                    f"segment ends at {until:g} s, not after it starts ({prev_until:g} s)")
        elif ramp >= until - prev_until:
            r.error(f"{path}.ramp", m["ramp"].line, f"ramp of {ramp:g} s is not shorter than the segment ({until - prev_until:g} s)")
        if i == 0 and start == "steady" and (isinstance(vals["ramp"], Dist) or ramp > 0):
            r.error(f"{path}.ramp", m["ramp"].line,
                    "the first segment cannot ramp with motion.start: steady (the gyro is already in it); use start: rest")
        prev_until = until
        out.append(Segment(**vals))  # type: ignore[arg-type]
    if duration is not None and prev_until < duration * (1 - 1e-12):
        r.error(f"motion.segments[{len(out) - 1}].until", node.value[-1].line,
                f"the last segment ends at {prev_until:g} s, before motion.duration ({duration:g} s)")
    return tuple(out)


def _vibration(r: _Reader, node: YNode, path: str) -> Vibration | RandomVibration | None:
    m = r.mapping(node, path, _VIB_KEYS, required=("axis", "type"))
    if m is None or "axis" not in m or "type" not in m:
        return None
    axis = r.choice(m["axis"], f"{path}.axis", ("x", "y", "z"), "z")
    kind = r.choice(m["type"], f"{path}.type", ("sine", "random"), "sine")
    if kind == "random":
        return _random_vibration(r, m, node, path, axis)
    for key in ("amplitude", "frequency"):
        if key not in m:
            r.error(f"{path}.{key}", node.line, "required for a sine vibration")
            return None
    if "psd" in m:
        r.error(f"{path}.psd", m["psd"].line, "psd belongs to type: random")
    amp = r.quantity(m["amplitude"], f"{path}.amplitude", "acceleration", lo=0.0)
    freq = r.quantity(m["frequency"], f"{path}.frequency", "angular_rate", lo=0.0, lo_open=True)
    phase: Param | None = Dist("uniform", {"low": 0.0, "high": 2 * math.pi}, f"{path}.phase", node.line)
    if "phase" in m:
        phase = r.quantity(m["phase"], f"{path}.phase", "angle")
    if amp is None or freq is None or phase is None:
        return None
    return Vibration(axis=axis, amplitude=amp, frequency=freq, phase=phase)


def _random_vibration(r: _Reader, m: dict[str, YNode], node: YNode, path: str, axis: str) -> RandomVibration | None:
    for key in ("amplitude", "frequency", "phase"):
        if key in m:
            r.error(f"{path}.{key}", m[key].line, "belongs to type: sine; a random vibration takes psd")
    expect = "a list of [frequency, PSD] pairs like [[20 Hz, 0.002 g^2/Hz], [2000 Hz, 0.002 g^2/Hz]]"
    if "psd" not in m or not isinstance(m["psd"].value, list) or len(m["psd"].value) < 2:
        r.error(f"{path}.psd", m["psd"].line if "psd" in m else node.line, f"expected {expect}")
        return None
    nus, psds = [], []
    for j, pair in enumerate(m["psd"].value):
        where = f"{path}.psd[{j}]"
        if not isinstance(pair.value, list) or len(pair.value) != 2:
            r.error(where, pair.line, f"expected a [frequency, PSD] pair; {expect}")
            return None
        nu = r.quantity(pair.value[0], f"{where}[0]", "angular_rate", dist_ok=False, lo=0.0, lo_open=True)
        s = r.quantity(pair.value[1], f"{where}[1]", "acceleration_psd", dist_ok=False, lo=0.0, lo_open=True)
        if nu is None or s is None:
            return None
        if nus and nu <= nus[-1]:
            r.error(f"{where}[0]", pair.line, "frequencies must increase strictly")
            return None
        nus.append(float(nu))
        psds.append(float(s))
    return RandomVibration(axis=axis, nu=tuple(nus), psd=tuple(psds), path=path)


_CSV_COLUMNS = {"t": "time", "a_x": "acceleration", "a_y": "acceleration", "a_z": "acceleration",
                "rate_x": "angular_rate", "rate_y": "angular_rate"}


def _table(r: _Reader, node: YNode, base_dir: Path, duration: float | None) -> MotionTable | None:
    path = (base_dir / node.value).resolve()
    where = f"motion.file ({node.value})"
    try:  # a regular file of bounded size, checked before reading (not a device that never ends)
        if not path.is_file():
            r.error("motion.file", node.line, f"{node.value!r} is not a regular file" if path.exists()
                    else f"cannot read {node.value!r}: No such file or directory")
            return None
        if path.stat().st_size > MAX_FILE_BYTES:
            r.error("motion.file", node.line, f"{node.value!r} is larger than {MAX_FILE_BYTES // 1_000_000} MB")
            return None
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        r.error("motion.file", node.line, f"cannot read {node.value!r}: {exc.strerror}")
        return None
    if len(raw) > MAX_FILE_BYTES:
        r.error("motion.file", node.line, f"{node.value!r} is larger than {MAX_FILE_BYTES // 1_000_000} MB")
        return None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        r.error("motion.file", node.line, f"{node.value!r} is not UTF-8 text")
        return None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        r.error(where, 1, "the file is empty; expected a header like 't [s], a_x [g], a_y [g], a_z [g]'")
        return None
    cols: dict[str, tuple[int, float]] = {}
    for j, cell in enumerate(rows[0]):
        name, _, unit = cell.strip().partition("[")
        name = name.strip()
        if name not in _CSV_COLUMNS:
            close = difflib.get_close_matches(name, list(_CSV_COLUMNS), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            # the file's content is not echoed (it may be any file): its column j, by number
            r.error(where, 1, f"column {j + 1} of the header is not a known column; {hint}expected t, a_x, a_y, a_z "
                            "(and rate_x, rate_y) with units in brackets, like 't [s],a_z [g]'")
            return None
        if name in cols:
            r.error(where, 1, f"column {name} is given twice (columns {cols[name][0] + 1} and {j + 1}); give it once")
            return None
        scale = 1.0
        if unit:
            try:
                scale = to_si("1 " + unit.rstrip("] "), _CSV_COLUMNS[name])
            except UnitProblem as exc:
                r.error(where, 1, f"column {name}: {exc}")
                return None
        cols[name] = (j, scale)
    if "t" not in cols:
        r.error(where, 1, "no 't' column")
        return None
    data = {k: [] for k in cols}
    for ln, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(rows[0]):
            r.error(where, ln, f"expected {len(rows[0])} values, got {len(row)}")
            return None
        for k, (j, scale) in cols.items():
            try:
                x = float(row[j]) * scale
            except ValueError:
                r.error(where, ln, f"column {k}: {row[j]!r} is not a number")
                return None
            if not math.isfinite(x):
                r.error(where, ln, f"column {k}: {row[j]!r} is not finite")
                return None
            data[k].append(x)
    t = np.asarray(data["t"])
    if t.size < 2:
        r.error(where, 2, "needs at least two rows of data")
        return None
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        r.error(where, int(bad[0]) + 3, f"t must increase strictly; {t[bad[0] + 1]:g} s follows {t[bad[0]]:g} s")
        return None
    if t[0] != 0.0:
        r.error(where, 2, f"t must start at 0 s, got {t[0]:g} s")
        return None
    if duration is not None and t[-1] < duration * (1 - 1e-12):
        r.error(where, len(rows), f"the table ends at {t[-1]:g} s, before motion.duration ({duration:g} s)")
        return None
    zeros = np.zeros_like(t)
    arr = {k: np.asarray(data[k]) if k in data else zeros for k in ("a_x", "a_y", "a_z", "rate_x", "rate_y")}
    for a in (t, *arr.values()):
        a.setflags(write=False)
    return MotionTable(path=str(node.value), t=t, has_rates="rate_x" in data or "rate_y" in data,
                       sha256=hashlib.sha256(raw).hexdigest(), **arr)


def _ins(r: _Reader, node: YNode | None, duration: float | None, step: float) -> InsSpec:
    m = r.mapping(node, "ins", ("model", "earth_radius", "gravity", "latitude", "initial_tilt",
                                "accelerometer_bias", "accelerometer_noise", "gyro_x_axis", "aiding",
                                "platform_loop", "servo_bandwidth")) or {}
    loop = r.choice(m.get("platform_loop"), "ins.platform_loop", ("closed", "open"), "closed")
    if "servo_bandwidth" in m and loop != "closed":
        r.error("ins.servo_bandwidth", m["servo_bandwidth"].line, "only a closed platform loop has a servo")
    model = r.choice(m.get("model"), "ins.model", ("single_axis", "two_axis"), "single_axis")
    mount = r.choice(m.get("gyro_x_axis"), "ins.gyro_x_axis", MOUNTS, "east")
    if "gyro_x_axis" in m and model != "two_axis":
        r.error("ins.gyro_x_axis", m["gyro_x_axis"].line, "only a two_axis platform has a north and an east axis")

    def q(key: str, dim: str, default: float, **kw: Any) -> Any:
        if key not in m:
            return default
        v = r.quantity(m[key], f"ins.{key}", dim, **kw)
        return default if v is None else v

    tilt = q("initial_tilt", "angle", 0.0)
    bias = q("accelerometer_bias", "acceleration", 0.0)

    def east(x: Param) -> Param:  # the east channel's own draw from the same distribution
        if model != "two_axis":
            return 0.0
        return replace(x, path=x.path + ".east_channel") if isinstance(x, Dist) else x

    return InsSpec(
        model=model,
        earth_radius=q("earth_radius", "length", 6_371_000.0, dist_ok=False, lo=0.0, lo_open=True),
        gravity=q("gravity", "acceleration", 9.80665, dist_ok=False, lo=0.0, lo_open=True),
        latitude=q("latitude", "angle", 0.0, dist_ok=False, lo=-math.pi / 2, hi=math.pi / 2),
        initial_tilt=tilt,
        accelerometer_bias=bias,
        gyro_x_axis=mount,
        initial_tilt_east=east(tilt),
        accelerometer_bias_east=east(bias),
        accelerometer_noise=q("accelerometer_noise", "acceleration_density", 0.0, dist_ok=False, lo=0.0),
        aiding=_aiding(r, m.get("aiding"), duration, step),
        platform_loop=loop,
        servo_bandwidth=q("servo_bandwidth", "angular_rate", None, dist_ok=False, lo=0.0, lo_open=True),
    )


def _aiding(r: _Reader, node: YNode | None, duration: float | None, step: float) -> Aiding | None:
    if node is None:
        return None
    m = r.mapping(node, "ins.aiding", ("position_fix", "velocity_fix", "outages"))
    if m is None:
        return None
    fixes: dict[str, FixSpec | None] = {}
    for key, dim in (("position_fix", "length"), ("velocity_fix", "length_rate")):
        fm = r.mapping(m.get(key), f"ins.aiding.{key}", ("every", "sigma"), required=("every", "sigma"))
        fixes[key] = None
        if not fm or "every" not in fm or "sigma" not in fm:
            continue
        every = r.quantity(fm["every"], f"ins.aiding.{key}.every", "time", dist_ok=False, lo=0.0, lo_open=True)
        sigma = r.quantity(fm["sigma"], f"ins.aiding.{key}.sigma", dim, dist_ok=False, lo=0.0, lo_open=True)
        if every is None or sigma is None:
            continue
        ratio = every / step
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            r.error(f"ins.aiding.{key}.every", fm["every"].line,
                    f"must be a whole multiple of run.output_step ({step:g} s), got {every:g} s")
            continue
        if duration is not None and every > duration:
            r.error(f"ins.aiding.{key}.every", fm["every"].line, f"longer than motion.duration ({duration:g} s)")
            continue
        fixes[key] = FixSpec(float(every), float(sigma), node.line if fm is None else m[key].line)
    known = ("position_fix", "velocity_fix", "outages")
    if "position_fix" not in m and "velocity_fix" not in m and all(k in known for k in m):
        r.error("ins.aiding", node.line, "give position_fix, velocity_fix or both")
    outages: list[tuple[float, float]] = []
    on = m.get("outages")
    if on is not None:
        if not isinstance(on.value, list):
            r.error("ins.aiding.outages", on.line, "expected a list of {start, end}")
        else:
            for i, item in enumerate(on.value):
                path = f"ins.aiding.outages[{i}]"
                om = r.mapping(item, path, ("start", "end"), required=("start", "end"))
                if not om or "start" not in om or "end" not in om:
                    continue
                a = r.quantity(om["start"], f"{path}.start", "time", dist_ok=False, lo=0.0)
                b = r.quantity(om["end"], f"{path}.end", "time", dist_ok=False, lo=0.0)
                if a is None or b is None:
                    continue
                if not a < b:
                    r.error(path, item.line, f"start must be before end, got {a:g} s and {b:g} s")
                    continue
                outages.append((float(a), float(b)))
    return Aiding(fixes.get("position_fix"), fixes.get("velocity_fix"), tuple(outages))


def _run(r: _Reader, node: YNode | None, duration: float | None) -> RunSpec:
    m = r.mapping(node, "run", ("samples", "seed", "model", "output_step", "design")) or {}
    model = r.choice(m.get("model"), "run.model", ("analytic", "ode"), "analytic")
    step = 1.0
    if "output_step" in m:
        v = r.quantity(m["output_step"], "run.output_step", "time", dist_ok=False, lo=0.0, lo_open=True)
        step = float(v) if v is not None else step
        if duration is not None and step > duration:
            r.error("run.output_step", m["output_step"].line, f"longer than motion.duration ({duration:g} s)")
    elif duration is not None and step > duration:
        r.error("run.output_step", node.line if node is not None else None,
                f"the default output step, {step:g} s, is longer than motion.duration ({duration:g} s): give "
                "run.output_step, a fraction of the mission")
    return RunSpec(
        samples=r.integer(m.get("samples"), "run.samples", 1000, 1, MAX_SAMPLES),
        seed=r.integer(m.get("seed"), "run.seed", 0, 0, 2**63 - 1),
        model=model,
        output_step=step,
        design=r.choice(m.get("design"), "run.design", ("random", "sobol"), "random"),
    )


def _limits(r: _Reader, node: YNode | None) -> tuple[Limit, ...]:
    if node is None:
        return ()
    if not isinstance(node.value, list):
        r.error("limits", node.line, "expected a list of {metric, percentile, max | min, confidence}")
        return ()
    out = []
    for i, item in enumerate(node.value):
        path = f"limits[{i}]"
        m = r.mapping(item, path, ("metric", "percentile", "max", "min", "confidence"), required=("metric", "percentile"))
        if m is None or "metric" not in m or "percentile" not in m:
            continue
        name = m["metric"].value
        if not isinstance(name, str) or name not in METRICS:
            close = difflib.get_close_matches(str(name), list(METRICS), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            r.error(f"{path}.metric", m["metric"].line, f"unknown metric {name!r}{hint}")
            continue
        dim = METRICS[name].dimension
        pct = r.quantity(m["percentile"], f"{path}.percentile", "dimensionless", dist_ok=False, lo=0.0, lo_open=True, hi=99.999)
        conf = r.quantity(m["confidence"], f"{path}.confidence", "dimensionless", dist_ok=False, lo=0.0, lo_open=True, hi=0.9999) \
            if "confidence" in m else 0.9
        bounds = {k: r.quantity(m[k], f"{path}.{k}", dim, dist_ok=False) for k in ("max", "min") if k in m}
        if not bounds:
            r.error(path, item.line, "give max, min or both")
            continue
        if pct is None or conf is None or any(v is None for v in bounds.values()):
            continue
        if "max" in bounds and "min" in bounds and not bounds["min"] < bounds["max"]:
            r.error(path, item.line, f"min must be below max, got min {bounds['min']:g} and max {bounds['max']:g}")
            continue
        out.append(Limit(metric=name, percentile=float(pct), max=bounds.get("max"), min=bounds.get("min"),
                         confidence=float(conf), line=item.line))
    return tuple(out)


def read_profile(path: str | Path) -> tuple[MissionProfile | None, list[Problem]]:
    """Read and validate a profile. Returns (profile or None, every problem found)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        return None, [Problem(str(path), None, f"cannot read the profile: {exc.strerror}")]
    if len(raw) > MAX_FILE_BYTES:
        return None, [Problem(str(path), None, "the profile is larger than 5 MB")]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None, [Problem("<file>", None, "the profile is not UTF-8 text")]
    try:
        root = parse_yaml(text)
    except YamlProblem as exc:
        return None, [exc.problem]
    except RecursionError:
        return None, [Problem("<file>", None, "nested too deeply to be a profile (hundreds of levels)")]
    r = _Reader()
    top = r.mapping(root, "<root>", ("name", "gyro", "motion", "ins", "run", "limits"), required=("name", "gyro", "motion"))
    if top is None:
        return None, r.problems
    r.problems = [Problem(p.path.replace("<root>.", ""), p.line, p.message) for p in r.problems]
    name = top.get("name")
    if name is not None and not (isinstance(name.value, str) and name.value.strip()):
        r.error("name", name.line, "expected a non-empty string")
    gyro = _gyro(r, top.get("gyro"))
    motion = _motion(r, top.get("motion"), path.parent)
    run = _run(r, top.get("run"), motion.duration if motion else None)
    ins = _ins(r, top.get("ins"), motion.duration if motion else None, run.output_step)
    limits = _limits(r, top.get("limits"))
    if ins.closed and motion is not None and motion.table is not None and motion.table.has_rates:
        r.error("ins.platform_loop", _line(top["ins"].value, "platform_loop", top["ins"]) if "ins" in top else None,
                "the motion file's rate_x, rate_y turn the gyro's case, which a servoed platform isolates from the "
                "vehicle; set ins.platform_loop: open to apply them to the case (a rate-table test)")
    if ins.navigated and run.output_step > MAX_NAV_STEP:
        node = top["run"].value["output_step"]
        r.error("run.output_step", node.line, f"at most {MAX_NAV_STEP:g} s with a two_axis platform, aiding or "
                f"accelerometer noise (the platform's step is exact to 2e-8 there), got {run.output_step:g} s")
    if gyro is not None:
        g = top["gyro"].value
        for key, message, _ in check_gyro_physics({k: nominal(getattr(gyro, k)) for k in _GYRO_DIMS}):
            r.error(f"gyro.{key}", _line(g, key, top["gyro"]), message + " at the nominal values")
    if gyro is not None and ins.closed and not r.problems:
        _check_loop(r, gyro, ins, top)
    if r.problems or gyro is None or motion is None or name is None:
        return None, r.problems
    profile = MissionProfile(
        name=str(name.value).strip(), source=str(path), sha256=profile_hash(raw, motion), text=text,
        gyro=gyro, motion=motion, ins=ins, run=run, limits=limits,
    )
    return profile, []


def _check_loop(r: _Reader, gyro: GyroSpec, ins: InsSpec, top: dict[str, YNode]) -> None:
    """The platform loop at the nominal gyro must be stable (a servo too fast for the
    demodulator's delay is refused here, before any sample runs)."""
    nom = {k: np.atleast_1d(float(nominal(getattr(gyro, k)))) for k in _GYRO_DIMS}
    const = gyro_constants(nom["A"], nom["B"], nom["C"], nom["stiffness"], nom["spin_rate"], nom["mass"],
                           nom["damping_ratio"], nom["x_c"], nom["z_c"], gyro.mode)
    default = default_servo_bandwidth(float(nom["spin_rate"][0]))
    beta = ins.servo_bandwidth or default
    if unstable(loop_modes(const, beta)).size:
        m = top["ins"].value if "ins" in top else {}
        r.error("ins.servo_bandwidth", _line(m, "servo_bandwidth", top.get("ins")),
                f"the platform loop is unstable at {beta:.4g} rad/s with the nominal gyro: the demodulator's delay "
                f"({float(group_delay(nom['spin_rate'])[0]) * 1e3:.3g} ms) allows about {default:.3g} rad/s for a 60 deg "
                "phase margin, and the loop goes unstable near three times that")


def run_problems(profile: MissionProfile) -> list[Problem]:
    """What `run` refuses in a profile as it stands, beyond reading it (with the command line's
    overrides applied, run checks again): `validate` refuses all of it too."""
    out = []
    table = profile.motion.table
    if table is not None and (np.any(table.rate_x) or np.any(table.rate_y)) and profile.run.model == "analytic":
        out.append(Problem("motion.file", None, "the rate_x, rate_y columns (case turn rates) are integrated by the "
                                              "ODE tier only; run with --model ode (or run.model: ode)"))
    return out


def fix_epochs(t: np.ndarray, every: float, outages: tuple[tuple[float, float], ...]) -> tuple[np.ndarray, np.ndarray]:
    """The fixes of one kind on the output times t (K + 1,): (scheduled, taken), bool arrays;
    scheduled every `every` seconds from the first step on, taken where no outage holds
    (both ends of an outage included)."""
    q = t / every
    sched = (np.abs(q - np.round(q)) <= 1e-9 * np.maximum(1.0, q)) & (t > 0)
    out = np.zeros_like(sched)
    for a, b in outages:
        out |= (t >= a - 1e-9) & (t <= b + 1e-9)
    return sched, sched & ~out


def warnings_for(profile: MissionProfile) -> list[str]:
    """What a run may do, but an engineer would want to hear of before trusting it."""
    out = []
    aid = profile.ins.aiding
    if aid is not None:
        t = np.arange(0.0, profile.motion.duration + 1e-9, profile.run.output_step)
        fixes = [f for f in (aid.position_fix, aid.velocity_fix) if f is not None]
        if not any(fix_epochs(t, f.every, aid.outages)[1].any() for f in fixes):
            out.append("ins.aiding: every scheduled fix falls inside an outage, so no fix is taken and the aided "
                       "errors are the unaided ones")
    g = profile.gyro
    levels = [abs(nominal(getattr(s, k))) for s in (profile.motion.segments or ()) for k in ("a_x", "a_y", "a_z")]
    if profile.motion.table is not None:
        tb = profile.motion.table
        levels += [float(np.max(np.abs(tb.a_x))), float(np.max(np.abs(tb.a_y))), float(np.max(np.abs(tb.a_z)))]
    a = max(levels, default=0.0)
    B, k, w = nominal(g.B), nominal(g.stiffness), nominal(g.spin_rate)
    p2 = k / B + (nominal(g.C) - nominal(g.A)) * w * w / B
    theta = nominal(g.mass) * (abs(nominal(g.x_c)) + abs(nominal(g.z_c))) * a / (B * p2) if p2 > 0 else 0.0
    if profile.run.model == "analytic" and theta > LINEAR_DEFLECTION:
        out.append(f"the bar's static deflection reaches {theta:.3g} rad at the largest specific force "
                   f"({a / 9.80665:.3g} g), beyond {LINEAR_DEFLECTION:g} rad where the analytic tier's linear "
                   "equation holds: run with --model ode (the full eq. (2))")
    return out


#: the deflection [rad] beyond which the linear analytic tier is not to be trusted (sin theta
#: departs from theta by 0.04 % at 0.05 rad; the softening then shifts p by 0.1 %)
LINEAR_DEFLECTION = 0.05


def profile_hash(raw: bytes, motion: MotionSpec) -> str:
    """sha256 of the profile's bytes and of every file it reads (motion.file), so that a run,
    a resume and a gate's baseline tell an edited CSV from the one a run used. A profile that
    reads no file keeps the hash of its own bytes."""
    table = motion.table
    if table is None:
        return hashlib.sha256(raw).hexdigest()
    h = hashlib.sha256(raw)
    h.update(b"\0motion.file\0" + table.path.encode() + b"\0" + table.sha256.encode())
    return h.hexdigest()


def read_limits(path: str | Path) -> tuple[tuple[Limit, ...], list[Problem]]:
    """Read a limits file: a YAML mapping whose one key `limits` is a list in the profile's
    format. Returns (limits, every problem found)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        return (), [Problem(str(path), None, f"cannot read the limits file: {exc.strerror}")]
    if len(raw) > MAX_FILE_BYTES:
        return (), [Problem(str(path), None, "the limits file is larger than 5 MB")]
    expected = "expected `limits:` and a list of {metric, percentile, max | min, confidence}"
    if not raw.strip():
        return (), [Problem("<file>", 1, f"the limits file is empty; {expected}")]
    try:
        root = parse_yaml(raw.decode("utf-8"))
    except UnicodeDecodeError:
        return (), [Problem("<file>", None, "the limits file is not UTF-8 text")]
    except YamlProblem as exc:
        return (), [exc.problem]
    except RecursionError:
        return (), [Problem("<file>", None, f"nested too deeply to be a limits file; {expected}")]
    r = _Reader()
    top = r.mapping(root, "<root>", ("limits",), required=("limits",))
    limits = _limits(r, top.get("limits")) if top else ()
    problems = [Problem(p.path.replace("<root>.", ""), p.line, p.message) for p in r.problems]
    return (limits if not problems else ()), problems


def load_profile(path: str | Path) -> MissionProfile:
    """Read and validate a profile; raise ProfileError listing every problem."""
    profile, problems = read_profile(path)
    if problems or profile is None:
        raise ProfileError(problems, source=str(path))
    return profile
