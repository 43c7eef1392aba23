"""Each section of a profile read by its declarations (config.fields), with the rules that tie
its keys together: a preset's defaults, the order of segments, a sine against a random
vibration, the fixes' schedule, a limit's bounds."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from oscbudget.config import fields as F
from oscbudget.config.presets import PRESETS, preset_damping
from oscbudget.config.reader import Reader, did_you_mean
from oscbudget.config.schema import (
    Aiding,
    Dist,
    FixSpec,
    GyroSpec,
    InsSpec,
    Limit,
    MotionSpec,
    Param,
    RandomVibration,
    RunSpec,
    Segment,
    Vibration,
    nominal,
)
from oscbudget.config.table import read_table
from oscbudget.config.yamltree import YNode
from oscbudget.metrics import METRICS

#: the gyro's physical parameters, in their declared order
GYRO_PARAMETERS = tuple(k.name for k in F.GYRO if k.quantity)


def line_of(m: dict[str, YNode], key: str, parent: YNode | None) -> int | None:
    """The line of key in mapping m, else of the mapping itself.

    Parameters
    ----------
    m : dict
        The mapping's children.
    key : str
        The key.
    parent : YNode or None
        The mapping.

    Returns
    -------
    int or None
    """
    return m[key].line if key in m else (parent.line if parent else None)


def gyro(r: Reader, node: YNode | None) -> GyroSpec | None:
    """The gyro section: a preset's defaults, then each parameter by its declaration.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).

    Returns
    -------
    GyroSpec or None
        None where a parameter is bad or missing.
    """
    m = r.section(node, "gyro", F.GYRO)
    if m is None:
        if node is None:
            r.error("gyro", None, "required section is missing")
        return None
    preset = None
    base: dict[str, Param] = {}
    if "preset" in m:
        preset = r.choice(m["preset"], "gyro.preset", tuple(PRESETS), "")
        base = dict(PRESETS.get(preset, {}))
    mode = r.value(m, "gyro", F.key(F.GYRO, "mode"))
    if preset in PRESETS:
        base["damping_ratio"] = preset_damping(mode)
    values: dict[str, Param] = {}
    for k in F.GYRO:
        if not k.quantity:
            continue
        if k.name in m:
            v = r.read(m[k.name], f"gyro.{k.name}", k)
            if v is None:
                return None
            values[k.name] = v
        elif k.name in base:
            values[k.name] = base[k.name]
        elif k.default is not F.FROM_PRESET:
            values[k.name] = k.default
        elif preset is not None and preset not in PRESETS:
            pass  # the unknown preset is the problem already reported
        else:
            r.error(f"gyro.{k.name}", node.line if node else None,
                    "required (or give gyro.preset: OG1, OG2 or OG3 to take it from the seed's Table 1)")
    if len(values) < len(GYRO_PARAMETERS):
        return None
    if nominal(values["damping_ratio"]) >= 1.0:
        r.error("gyro.damping_ratio", line_of(m, "damping_ratio", node), "must be below 1 (an underdamped bar)")
    return GyroSpec(preset=preset, mode=mode, **values)


def motion(r: Reader, node: YNode | None, base_dir: Path) -> MotionSpec | None:
    """The motion section: its duration, segments or CSV file, and vibration.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).
    base_dir : Path
        Where a relative motion.file is.

    Returns
    -------
    MotionSpec or None
    """
    m = r.section(node, "motion", F.MOTION)
    if m is None:
        if node is None:
            r.error("motion", None, "required section is missing")
        return None
    duration = r.read(m["duration"], "motion.duration", F.key(F.MOTION, "duration")) if "duration" in m else None
    start = r.value(m, "motion", F.key(F.MOTION, "start"))
    segs = table = None
    if ("segments" in m) == ("file" in m):
        r.error("motion", node.line if node else None, "give exactly one of 'segments' or 'file'")
    elif "segments" in m:
        segs = segments(r, m["segments"], start, duration)
    elif isinstance(m["file"].value, str):
        table = read_table(r, m["file"], base_dir, duration)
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
                item = vibration(r, v, f"motion.vibration[{i}]")
                if isinstance(item, RandomVibration):
                    rnd.append(item)
                elif item:
                    vib.append(item)
    if duration is None or (segs is None and table is None):
        return None
    return MotionSpec(duration=float(duration), start=start, segments=segs, table=table, vibration=tuple(vib),
                      random=tuple(rnd))


def segments(r: Reader, node: YNode, start: str, duration: float | None) -> tuple[Segment, ...] | None:
    """The segments: each ending after the last, a ramp shorter than its segment, none
    in the first with a steady start, the last reaching the mission's end.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode
        The list.
    start : str
        steady or rest.
    duration : float or None
        The mission's length [s].

    Returns
    -------
    tuple of Segment or None
    """
    if not isinstance(node.value, list) or not node.value:
        r.error("motion.segments", node.line, "expected a non-empty list of {until, a_x, a_y, a_z, ramp}")
        return None
    out: list[Segment] = []
    prev_until = 0.0
    for i, s in enumerate(node.value):
        path = f"motion.segments[{i}]"
        m = r.section(s, path, F.SEGMENT)
        if m is None or "until" not in m:
            return None
        vals: dict[str, Param] = {}
        for k in F.SEGMENT:
            v = r.read(m[k.name], f"{path}.{k.name}", k) if k.name in m else k.default
            if v is None:
                return None
            vals[k.name] = v
        until, ramp = nominal(vals["until"]), nominal(vals["ramp"])
        if until <= prev_until:
            r.error(f"{path}.until", m["until"].line,
                    f"segment ends at {until:g} s, not after it starts ({prev_until:g} s)")
        elif ramp >= until - prev_until:
            r.error(f"{path}.ramp", m["ramp"].line,
                    f"ramp of {ramp:g} s is not shorter than the segment ({until - prev_until:g} s)")
        if i == 0 and start == "steady" and (isinstance(vals["ramp"], Dist) or ramp > 0):
            r.error(f"{path}.ramp", m["ramp"].line,
                    "the first segment cannot ramp with motion.start: steady (the gyro is already in it); use start: rest")
        prev_until = until
        out.append(Segment(**vals))
    if duration is not None and prev_until < duration * (1 - 1e-12):
        r.error(f"motion.segments[{len(out) - 1}].until", node.value[-1].line,
                f"the last segment ends at {prev_until:g} s, before motion.duration ({duration:g} s)")
    return tuple(out)


def vibration(r: Reader, node: YNode, path: str) -> Vibration | RandomVibration | None:
    """One vibration entry: a sine line, or a random band (random_vibration).

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode
        The entry.
    path : str
        Its key path.

    Returns
    -------
    Vibration or RandomVibration or None
    """
    m = r.section(node, path, F.VIBRATION)
    if m is None or "axis" not in m or "type" not in m:
        return None
    axis = r.choice(m["axis"], f"{path}.axis", F.key(F.VIBRATION, "axis").choices, "z")
    kind = r.choice(m["type"], f"{path}.type", F.key(F.VIBRATION, "type").choices, "sine")
    if kind == "random":
        return random_vibration(r, m, node, path, axis)
    for name in ("amplitude", "frequency"):
        if name not in m:
            r.error(f"{path}.{name}", node.line, "required for a sine vibration")
            return None
    if "psd" in m:
        r.error(f"{path}.psd", m["psd"].line, "psd belongs to type: random")
    amp = r.read(m["amplitude"], f"{path}.amplitude", F.key(F.VIBRATION, "amplitude"))
    freq = r.read(m["frequency"], f"{path}.frequency", F.key(F.VIBRATION, "frequency"))
    phase: Param | None = Dist("uniform", {"low": 0.0, "high": 2 * math.pi}, f"{path}.phase", node.line)
    if "phase" in m:
        phase = r.read(m["phase"], f"{path}.phase", F.key(F.VIBRATION, "phase"))
    if amp is None or freq is None or phase is None:
        return None
    return Vibration(axis=axis, amplitude=amp, frequency=freq, phase=phase)


def random_vibration(r: Reader, m: dict[str, YNode], node: YNode, path: str, axis: str) -> RandomVibration | None:
    """A random vibration's PSD breakpoints, frequencies increasing.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    m : dict
        The entry's children.
    node : YNode
        The entry.
    path : str
        Its key path.
    axis : str
        Its case axis.

    Returns
    -------
    RandomVibration or None
    """
    for name in ("amplitude", "frequency", "phase"):
        if name in m:
            r.error(f"{path}.{name}", m[name].line, "belongs to type: sine; a random vibration takes psd")
    expect = "a list of [frequency, PSD] pairs like [[20 Hz, 0.002 g^2/Hz], [2000 Hz, 0.002 g^2/Hz]]"
    if "psd" not in m or not isinstance(m["psd"].value, list) or len(m["psd"].value) < 2:
        r.error(f"{path}.psd", m["psd"].line if "psd" in m else node.line, f"expected {expect}")
        return None
    nus: list[float] = []
    psds: list[float] = []
    for j, pair in enumerate(m["psd"].value):
        where = f"{path}.psd[{j}]"
        if not isinstance(pair.value, list) or len(pair.value) != 2:
            r.error(where, pair.line, f"expected a [frequency, PSD] pair; {expect}")
            return None
        nu = r.number(pair.value[0], f"{where}[0]", "angular_rate", lo=0.0, lo_open=True)
        s = r.number(pair.value[1], f"{where}[1]", "acceleration_psd", lo=0.0, lo_open=True)
        if nu is None or s is None:
            return None
        if nus and nu <= nus[-1]:
            r.error(f"{where}[0]", pair.line, "frequencies must increase strictly")
            return None
        nus.append(float(nu))
        psds.append(float(s))
    return RandomVibration(axis=axis, nu=tuple(nus), psd=tuple(psds), path=path)


def ins(r: Reader, node: YNode | None, duration: float | None, step: float) -> InsSpec:
    """The ins section: its choices first (they decide which keys may be given), then its quantities and aiding.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).
    duration : float or None
        The mission's length [s].
    step : float
        The output step [s].

    Returns
    -------
    InsSpec
    """
    m = r.section(node, "ins", F.INS) or {}
    v = {k.name: r.value(m, "ins", k) for k in F.INS if k.kind == F.CHOICE}  # the choices first: they
    if "servo_bandwidth" in m and v["platform_loop"] != "closed":           # decide which keys may be given
        r.error("ins.servo_bandwidth", m["servo_bandwidth"].line, "only a closed platform loop has a servo")
    if "gyro_x_axis" in m and v["model"] != "two_axis":
        r.error("ins.gyro_x_axis", m["gyro_x_axis"].line, "only a two_axis platform has a north and an east axis")
    v |= {k.name: r.value(m, "ins", k) for k in F.INS if k.quantity}

    def east(x: Param) -> Param:  # the east channel's own draw from the same distribution
        if v["model"] != "two_axis":
            return 0.0
        return replace(x, path=x.path + ".east_channel") if isinstance(x, Dist) else x

    return InsSpec(**v, initial_tilt_east=east(v["initial_tilt"]),
                   accelerometer_bias_east=east(v["accelerometer_bias"]),
                   aiding=aiding(r, m.get("aiding"), duration, step))


def aiding(r: Reader, node: YNode | None, duration: float | None, step: float) -> Aiding | None:
    """The aiding section: each fix kind's interval (a multiple of the output step) and noise, and the outages.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).
    duration : float or None
        The mission's length [s].
    step : float
        The output step [s].

    Returns
    -------
    Aiding or None
    """
    if node is None:
        return None
    m = r.section(node, "ins.aiding", F.AIDING)
    if m is None:
        return None
    fixes: dict[str, FixSpec | None] = {}
    for name in ("position_fix", "velocity_fix"):
        keys = F.key(F.AIDING, name).items
        path = f"ins.aiding.{name}"
        fm = r.section(m.get(name), path, keys)
        fixes[name] = None
        if not fm or "every" not in fm or "sigma" not in fm:
            continue
        every, sigma = (r.read(fm[k.name], f"{path}.{k.name}", k) for k in keys)
        if every is None or sigma is None:
            continue
        ratio = every / step
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            r.error(f"{path}.every", fm["every"].line,
                    f"must be a whole multiple of run.output_step ({step:g} s), got {every:g} s")
            continue
        if duration is not None and every > duration:
            r.error(f"{path}.every", fm["every"].line, f"longer than motion.duration ({duration:g} s)")
            continue
        fixes[name] = FixSpec(float(every), float(sigma), m[name].line)
    if "position_fix" not in m and "velocity_fix" not in m and all(k in F.names(F.AIDING) for k in m):
        r.error("ins.aiding", node.line, "give position_fix, velocity_fix or both")
    return Aiding(fixes.get("position_fix"), fixes.get("velocity_fix"), outages(r, m.get("outages")))


def outages(r: Reader, node: YNode | None) -> tuple[tuple[float, float], ...]:
    """The outages: each start before its end.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).

    Returns
    -------
    tuple of (float, float)
        (start, end) [s].
    """
    out: list[tuple[float, float]] = []
    if node is None:
        return ()
    if not isinstance(node.value, list):
        r.error("ins.aiding.outages", node.line, "expected a list of {start, end}")
        return ()
    for i, item in enumerate(node.value):
        path = f"ins.aiding.outages[{i}]"
        om = r.section(item, path, F.OUTAGE)
        if not om or "start" not in om or "end" not in om:
            continue
        a, b = (r.read(om[k.name], f"{path}.{k.name}", k) for k in F.OUTAGE)
        if a is None or b is None:
            continue
        if not a < b:
            r.error(path, item.line, f"start must be before end, got {a:g} s and {b:g} s")
            continue
        out.append((float(a), float(b)))
    return tuple(out)


def run(r: Reader, node: YNode | None, duration: float | None) -> RunSpec:
    """The run section, the output step against the mission's length.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).
    duration : float or None
        The mission's length [s].

    Returns
    -------
    RunSpec
    """
    m = r.section(node, "run", F.RUN) or {}
    v = {k.name: r.value(m, "run", k) for k in F.RUN}
    step = v["output_step"]
    if duration is not None and step > duration:
        if "output_step" in m:
            r.error("run.output_step", m["output_step"].line, f"longer than motion.duration ({duration:g} s)")
        else:
            r.error("run.output_step", node.line if node is not None else None,
                    f"the default output step, {step:g} s, is longer than motion.duration ({duration:g} s): give "
                    "run.output_step, a fraction of the mission")
    return RunSpec(**v)


def limits(r: Reader, node: YNode | None) -> tuple[Limit, ...]:
    """The limits list.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).

    Returns
    -------
    tuple of Limit
    """
    if node is None:
        return ()
    if not isinstance(node.value, list):
        r.error("limits", node.line, "expected a list of {metric, percentile, max | min, confidence}")
        return ()
    out = []
    for i, item in enumerate(node.value):
        lim = limit(r, item, f"limits[{i}]")
        if lim is not None:
            out.append(lim)
    return tuple(out)


def limit(r: Reader, item: YNode, path: str) -> Limit | None:
    """One limit: a known metric, its percentile, max or min in the metric's unit.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    item : YNode
        The entry.
    path : str
        Its key path.

    Returns
    -------
    Limit or None
    """
    m = r.section(item, path, F.LIMIT)
    if m is None or "metric" not in m or "percentile" not in m:
        return None
    name = m["metric"].value
    if not isinstance(name, str) or name not in METRICS:
        r.error(f"{path}.metric", m["metric"].line, f"unknown metric {name!r}{did_you_mean(name, list(METRICS))}")
        return None
    pct = r.read(m["percentile"], f"{path}.percentile", F.key(F.LIMIT, "percentile"))
    confidence = F.key(F.LIMIT, "confidence")
    conf = r.read(m["confidence"], f"{path}.confidence", confidence) if "confidence" in m else confidence.default
    bounds = {k: r.number(m[k], f"{path}.{k}", METRICS[name].dimension) for k in ("max", "min") if k in m}
    if not bounds:
        r.error(path, item.line, "give max, min or both")
        return None
    if pct is None or conf is None or any(b is None for b in bounds.values()):
        return None
    hi, lo = bounds.get("max"), bounds.get("min")
    if hi is not None and lo is not None and not lo < hi:
        r.error(path, item.line, f"min must be below max, got min {lo:g} and max {hi:g}")
        return None
    return Limit(metric=name, percentile=float(pct), max=hi, min=lo, confidence=float(conf), line=item.line)
