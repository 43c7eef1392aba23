"""The motion section of a profile read by its declarations (config.fields), with the rules
that tie its keys together: segments or a CSV file, the order of segments and their ramps,
a sine line against a random vibration."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from oscbudget.config import fields as F
from oscbudget.config.distributions import DIMENSIONLESS, on_the_circle
from oscbudget.config.reader import Reader
from oscbudget.config.schema import (
    Dist,
    MotionSpec,
    Param,
    RandomVibration,
    Segment,
    TemperatureSegment,
    Vibration,
    nominal,
)
from oscbudget.config.table import read_table
from oscbudget.config.units import UnitProblem, to_si
from oscbudget.config.yamltree import YNode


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
    temp = None
    if "temperature" in m:
        if table is not None and table.dT is not None:
            r.error("motion.temperature", m["temperature"].line, "motion.file has a dT column already; give the "
                    "temperature one way")
        temp = temperature(r, m["temperature"])
    if duration is None or (segs is None and table is None):
        return None
    return MotionSpec(duration=float(duration), start=start, segments=segs, table=table, vibration=tuple(vib),
                      random=tuple(rnd), temperature=temp)


def temperature(r: Reader, node: YNode) -> tuple[TemperatureSegment, ...] | None:
    """motion.temperature's segments: each ending after the last, a ramp shorter than its
    segment; the last one's dT held to the mission's end.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode
        The list.

    Returns
    -------
    tuple of TemperatureSegment or None
    """
    if not isinstance(node.value, list) or not node.value:
        r.error("motion.temperature", node.line, "expected a non-empty list of {until, dT, ramp}, e.g. "
                "[{until: 600 s, dT: 5 K, ramp: 300 s}]")
        return None
    out: list[TemperatureSegment] = []
    prev = 0.0
    for i, s in enumerate(node.value):
        path = f"motion.temperature[{i}]"
        m = r.section(s, path, F.TEMPERATURE)
        if m is None or "until" not in m:
            return None
        vals = {k.name: r.value(m, path, k) for k in F.TEMPERATURE}
        if any(v is None for v in vals.values()):
            return None
        until, ramp = float(vals["until"]), float(vals["ramp"])
        if until <= prev:
            r.error(f"{path}.until", m["until"].line, f"segment ends at {until:g} s, not after it starts ({prev:g} s)")
            return None
        if ramp >= until - prev and ramp > 0:
            r.error(f"{path}.ramp", m["ramp"].line,
                    f"ramp of {ramp:g} s is not shorter than the segment ({until - prev:g} s)")
            return None
        out.append(TemperatureSegment(until=until, dT=float(vals["dT"]), ramp=ramp))
        prev = until
    return tuple(out)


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
    prev_until: float | None = 0.0  # None after a segment whose end could not be read
    whole = True
    for i, s in enumerate(node.value):  # every segment read, every problem reported
        path = f"motion.segments[{i}]"
        m = r.section(s, path, F.SEGMENT)
        if m is None or "until" not in m:
            whole, prev_until = False, None
            continue
        vals: dict[str, Param] = {}
        for k in F.SEGMENT:
            v = r.read(m[k.name], f"{path}.{k.name}", k) if k.name in m else k.default
            if v is not None:
                vals[k.name] = v
        if len(vals) < len(F.SEGMENT):
            whole = False
            prev_until = nominal(vals["until"]) if "until" in vals else None
            continue
        until, ramp = nominal(vals["until"]), nominal(vals["ramp"])
        if prev_until is None:
            pass
        elif until <= prev_until:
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
    if not whole:
        return None
    assert prev_until is not None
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
    kind = _amplitude_kind(m["amplitude"])
    if kind is None:
        r.error(f"{path}.amplitude", m["amplitude"].line, f"expected {_AMPLITUDES}, got {m['amplitude'].value!r}")
        return None
    if kind != "force" and axis == "z":
        r.error(f"{path}.axis", m["axis"].line, "an angular vibration about z, the spin axis, is not modelled (it "
                "turns the case about the rotor's own axis); give it about x or y")
        return None
    key = F.key(F.VIBRATION, "amplitude")
    if kind != "force":  # the usual magnitude of its own kind
        key = dataclasses.replace(key, usual=F.USUAL_ANGULAR_VIBRATION[kind])
    amp = r.read(m["amplitude"], f"{path}.amplitude", key, _DIMENSION[kind])
    freq = r.read(m["frequency"], f"{path}.frequency", F.key(F.VIBRATION, "frequency"))
    phase: Param | None = on_the_circle(f"{path}.phase", node.line)
    if "phase" in m:
        phase = r.read(m["phase"], f"{path}.phase", F.key(F.VIBRATION, "phase"))
    if amp is None or freq is None or phase is None:
        return None
    return Vibration(axis=axis, amplitude=amp, frequency=freq, phase=phase, kind=kind)


#: a sine's kind by its amplitude's dimension: a specific force, or an angular rate or angle
#: (an angular vibration of the case about the axis)
_DIMENSION = {"force": "acceleration", "rate": "angular_rate", "angle": "angle"}
_AMPLITUDES = ("an acceleration like '2 g' (a vibration along the axis), or an angular rate like '0.01 deg/s' or "
               "an angle like '1 urad' (an angular vibration about it)")


def _amplitude_kind(node: YNode) -> str | None:
    """What a sine's amplitude is, by the dimension its units have: force, rate or angle.
    A bare number is SI of a specific force, as before there were angular vibrations; a
    distribution is of the kind its quantities share. None where no kind reads them all."""
    value = node.value
    texts = [value] if isinstance(value, str) else (
        [v.value for k, v in value.items() if isinstance(v.value, str) and k != "dist" and k not in DIMENSIONLESS]
        if isinstance(value, dict) else [])
    if not texts:
        return "force"
    for kind, dimension in _DIMENSION.items():
        try:
            for t in texts:
                to_si(t, dimension)
        except UnitProblem:
            continue
        return kind
    return None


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
    expect = ("a list of [frequency, PSD] pairs like [[20 Hz, 0.002 g^2/Hz], [2000 Hz, 0.002 g^2/Hz]] (a vibration "
              "along the axis) or [[60 Hz, 1e-10 (rad/s)^2/Hz], [80 Hz, 1e-10 (rad/s)^2/Hz]] (an angular one about it)")
    if "psd" not in m or not isinstance(m["psd"].value, list) or len(m["psd"].value) < 2:
        r.error(f"{path}.psd", m["psd"].line if "psd" in m else node.line, f"expected {expect}")
        return None
    nus: list[float] = []
    psds: list[float] = []
    kind = _psd_kind(m["psd"].value)
    if kind == "rate" and axis == "z":
        r.error(f"{path}.axis", m["axis"].line, "an angular vibration about z, the spin axis, is not modelled (it "
                "turns the case about the rotor's own axis); give it about x or y")
        return None
    for j, pair in enumerate(m["psd"].value):
        where = f"{path}.psd[{j}]"
        if not isinstance(pair.value, list) or len(pair.value) != 2:
            r.error(where, pair.line, f"expected a [frequency, PSD] pair; {expect}")
            return None
        nu = r.number(pair.value[0], f"{where}[0]", "angular_rate", lo=0.0, lo_open=True)
        s = r.number(pair.value[1], f"{where}[1]", _PSD_DIMENSION[kind], lo=0.0, lo_open=True)
        if nu is None or s is None:
            return None
        if nus and nu <= nus[-1]:
            r.error(f"{where}[0]", pair.line, "frequencies must increase strictly")
            return None
        nus.append(float(nu))
        psds.append(float(s))
    return RandomVibration(axis=axis, nu=tuple(nus), psd=tuple(psds), path=path, kind=kind)


_PSD_DIMENSION = {"force": "acceleration_psd", "rate": "angular_rate_psd"}


def _psd_kind(pairs: list[YNode]) -> str:
    """A PSD's kind by its first level with a unit: rate where it reads as an angular rate's
    PSD, else force (whose reading then says what is wrong with each level)."""
    for pair in pairs:
        if isinstance(pair.value, list) and len(pair.value) == 2 and isinstance(pair.value[1].value, str):
            try:
                to_si(pair.value[1].value, "angular_rate_psd")
            except UnitProblem:
                return "force"
            return "rate"
    return "force"
