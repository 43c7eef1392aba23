"""The gyro, ins, run and limits sections of a profile read by their declarations
(config.fields), with the rules that tie their keys together: a preset's defaults, the
platform's choices, the fixes' schedule, a limit's bounds. The motion section is
config.motion's."""

from __future__ import annotations

from dataclasses import replace

from oscbudget.config import fields as F
from oscbudget.config.distributions import on_the_circle
from oscbudget.config.metrics import METRICS, RADIAL, STATISTICS
from oscbudget.config.presets import PRESETS, preset_damping
from oscbudget.config.reader import Reader, did_you_mean
from oscbudget.config.schema import (
    Aiding,
    Compliance,
    Dist,
    FixSpec,
    GyroErrors,
    GyroSpec,
    InsSpec,
    Limit,
    Param,
    RunSpec,
    ServoSpec,
    SpinHunting,
    TemperatureCoefficients,
)
from oscbudget.config.yamltree import YNode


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
    assert node is not None  # the section was read from it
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
        elif k.default is F.ON_THE_CIRCLE:
            values[k.name] = on_the_circle(f"gyro.{k.name}", node.line)
        elif k.default is not F.FROM_PRESET:
            values[k.name] = k.default
        elif preset is not None and preset not in PRESETS:
            pass  # the unknown preset is the problem already reported
        else:
            r.error(f"gyro.{k.name}", node.line if node else None,
                    "required (or give gyro.preset: OG1, OG2 or OG3 to take it from the seed's Table 1)")
    if len(values) < len(F.GYRO_PARAMETERS) + 1:
        return None
    cm = r.section(m.get("compliance"), "gyro.compliance", F.COMPLIANCE) or {}
    comp = {k.name: r.value(cm, "gyro.compliance", k) for k in F.COMPLIANCE}
    tm = r.section(m.get("temperature_coefficients"), "gyro.temperature_coefficients", F.TEMPERATURE_COEFFICIENTS) or {}
    tc = {k.name: r.value(tm, "gyro.temperature_coefficients", k) for k in F.TEMPERATURE_COEFFICIENTS}
    return GyroSpec(preset=preset, mode=mode, **values, errors=gyro_errors(r, m.get("errors")),
                    compliance=Compliance(**comp), temperature_coefficients=TemperatureCoefficients(**tc),
                    spin_hunting=spin_hunting(r, m.get("spin_hunting")))


def spin_hunting(r: Reader, node: YNode | None) -> SpinHunting | None:
    """The gyro.spin_hunting section (SpinHunting), None where absent (a steady spin rate).

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).

    Returns
    -------
    SpinHunting or None
    """
    if node is None:
        return None
    m = r.section(node, "gyro.spin_hunting", F.SPIN_HUNTING) or {}
    v = {k.name: r.value(m, "gyro.spin_hunting", k) for k in F.SPIN_HUNTING}
    if v["amplitude"] is None or v["frequency"] is None:
        return None  # reported: required
    if v["phase"] is F.ON_THE_CIRCLE:  # a motor's hunt is not synchronised to the mission, as the spin phase
        v["phase"] = on_the_circle("gyro.spin_hunting.phase", node.line)
    return SpinHunting(**v)


#: the case input axes, and each one's misalignments (toward the other input axis, the spin axis)
AXES = ("x", "y")
TOWARD = {"x": ("xy", "xz"), "y": ("yx", "yz")}


def _per_axis(v: Param, suffixes: tuple[str, ...]) -> tuple[Param, ...]:
    """A value for each of suffixes: a number for all, a distribution each its own draw."""
    if isinstance(v, Dist):
        return tuple(replace(v, path=f"{v.path}.{s}") for s in suffixes)
    return tuple(float(v) for _ in suffixes)


def gyro_errors(r: Reader, node: YNode | None) -> GyroErrors | None:
    """The gyro.errors section: each term for both case input axes (GyroErrors), a
    turn-on bias given as a number made the zero-mean normal it stands for.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode or None
        The section (None: absent).

    Returns
    -------
    GyroErrors or None
        None where the section is absent.
    """
    if node is None:
        return None
    m = r.section(node, "gyro.errors", F.GYRO_ERRORS) or {}
    v = {k.name: r.value(m, "gyro.errors", k) for k in F.GYRO_ERRORS if k.quantity}
    on = v["turn_on_bias"]
    if not isinstance(on, Dist) and on < 0:
        r.error("gyro.errors.turn_on_bias", m["turn_on_bias"].line, "a number is a 1-sigma bias and must be >= 0; "
                "give a distribution for anything else")
    elif not isinstance(on, Dist) and on > 0:
        on = Dist("normal", {"mean": 0.0, "sd": float(on)}, "gyro.errors.turn_on_bias", m["turn_on_bias"].line)
    sigma, tau = 0.0, 0.0
    bm = r.section(m.get("bias_instability"), "gyro.errors.bias_instability", F.BIAS_INSTABILITY)
    if bm and "sigma" in bm and "correlation_time" in bm:
        sigma = r.value(bm, "gyro.errors.bias_instability", F.key(F.BIAS_INSTABILITY, "sigma"))
        tau = r.value(bm, "gyro.errors.bias_instability", F.key(F.BIAS_INSTABILITY, "correlation_time"))
        sigma, tau = (0.0, 0.0) if sigma is None or tau is None else (sigma, tau)
    return GyroErrors(axes=AXES, bias=_per_axis(v["bias"], AXES), turn_on_bias=_per_axis(on, AXES),
                      scale_factor=_per_axis(v["scale_factor"], AXES),
                      scale_factor_asymmetry=_per_axis(v["scale_factor_asymmetry"], AXES),
                      misalignment=_per_axis(v["misalignment"], TOWARD["x"] + TOWARD["y"]),
                      arw=v["arw"], rrw=v["rrw"], bias_instability=sigma, correlation_time=float(tau),
                      quantisation=float(v["quantisation"]))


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
                   accelerometer_scale_factor_east=east(v["accelerometer_scale_factor"]),
                   accelerometer_misalignment_east=east(v["accelerometer_misalignment"]),
                   aiding=aiding(r, m.get("aiding"), duration, step),
                   servo=servo(r, m.get("servo"), v["platform_loop"] == "closed", v["servo_bandwidth"]))


def servo(r: Reader, node: YNode | None, closed: bool, bandwidth: float | None) -> ServoSpec:
    """The ins.servo section: its law first (it decides which keys may be given), then the
    integral corner, the inertia and the gimbal torques.

    Parameters
    ----------
    r : Reader
        The profile's reader (problems are recorded on it).
    node : YNode or None
        The section.
    closed : bool
        Whether the platform loop is closed (only then is there a servo).
    bandwidth : float or None
        ins.servo_bandwidth [rad/s], None for the default.

    Returns
    -------
    ServoSpec
    """
    m = r.section(node, "ins.servo", F.SERVO) or {}
    if m and not closed:
        r.error("ins.servo", node.line if node is not None else None, "only a closed platform loop has a servo")
    kind = r.value(m, "ins.servo", F.key(F.SERVO, "type"))
    v = {k.name: r.value(m, "ins.servo", k) for k in F.SERVO if k.quantity}
    if kind == "proportional":
        for name in ("integral_corner", "inertia", "torque_x", "torque_y"):
            if name in m:
                r.error(f"ins.servo.{name}", m[name].line, "a proportional servo commands the platform's rate and has "
                        "no torque motor or inertia: give type: type-2 for this key")
    corner = v["integral_corner"]
    if corner is not None and bandwidth is not None and corner >= bandwidth:
        r.error("ins.servo.integral_corner", m["integral_corner"].line, f"must lie below the bandwidth "
                f"(ins.servo_bandwidth, {bandwidth:.4g} rad/s), got {corner:.4g} rad/s")
    return ServoSpec(kind=kind, **v)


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
    if duration is not None and duration / step > F.MAX_OUTPUT_STEPS:
        r.error("run.output_step", line_of(m, "output_step", node), f"{duration:g} s at {step:g} s is "
                f"{duration / step:.3g} output steps, more than the {F.MAX_OUTPUT_STEPS:.0e} a run takes: give a "
                "longer run.output_step")
    elif duration is not None and step > duration:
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


#: the statistics that are lengths, never negative (a cep_rate may fall)
NON_NEGATIVE = ("cep50", "cep95", "drms", "twice_drms")


def limit(r: Reader, item: YNode, path: str) -> Limit | None:
    """One limit: a known metric, its percentile or navigation statistic (statistic, on a
    radial metric: config.metrics.STATISTICS), max or min in the metric's unit (a cep_rate's
    in a length rate: m/s, nmi/h).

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
    if m is None or "metric" not in m:
        return None
    name = m["metric"].value
    if not isinstance(name, str) or name not in METRICS:
        r.error(f"{path}.metric", m["metric"].line, f"unknown metric {name!r}{did_you_mean(name, list(METRICS))}")
        return None
    if "statistic" in m and m["statistic"].value is None:  # `statistic: null` (or empty) is read as absent
        m = {k: v for k, v in m.items() if k != "statistic"}
    if "statistic" in m and isinstance(m["statistic"].value, str) and m["statistic"].value.lower() in STATISTICS:
        # CEP50, DRMS as a review writes them: the statistics are read case-insensitively
        m = {**m, "statistic": YNode(m["statistic"].value.lower(), m["statistic"].line)}
    if "percentile" in m and "statistic" in m:
        r.error(path, m["statistic"].line, f"give percentile or statistic, not both: {m['statistic'].value} is its own "
                "estimate (cep50 is P50, cep95 P95; drms, twice_drms and cep_rate are no percentile)")
        return None
    if "percentile" not in m and "statistic" not in m:
        r.error(f"{path}.percentile", item.line, "required key is missing (or give statistic: "
                f"{', '.join(STATISTICS)}, on {', '.join(RADIAL)})")
        return None
    statistic = None
    if "statistic" in m:
        statistic = r.choice(m["statistic"], f"{path}.statistic", tuple(STATISTICS), None)
        if statistic is None:
            return None
        if name not in RADIAL:
            r.error(f"{path}.statistic", m["statistic"].line, f"{statistic} is a statistic of a horizontal radial error; "
                    f"{name} has none (the radial errors are {', '.join(RADIAL)})")
            return None
        pct = STATISTICS[statistic].percentile
    else:
        pct = r.read(m["percentile"], f"{path}.percentile", F.key(F.LIMIT, "percentile"))
        if pct is None:
            return None
    confidence = F.key(F.LIMIT, "confidence")
    conf = r.read(m["confidence"], f"{path}.confidence", confidence) if "confidence" in m else confidence.default
    dimension = STATISTICS[statistic].dimension if statistic else METRICS[name].dimension
    bounds = {k: r.number(m[k], f"{path}.{k}", dimension) for k in ("max", "min") if k in m}
    if not bounds:
        r.error(path, item.line, "give max, min or both")
        return None
    if conf is None or any(b is None for b in bounds.values()):
        return None
    hi, lo = bounds.get("max"), bounds.get("min")
    if statistic in NON_NEGATIVE and hi is not None and hi < 0:
        r.error(f"{path}.max", m["max"].line, f"{statistic} is a length, never negative: a max of {hi:g} m could "
                "only fail")
        return None
    if hi is not None and lo is not None and not lo < hi:
        r.error(path, item.line, f"min must be below max, got min {lo:g} and max {hi:g}")
        return None
    return Limit(metric=name, percentile=None if pct is None else float(pct), max=hi, min=lo, confidence=float(conf),
                 line=item.line, statistic=statistic)
