"""The mission profile: read a YAML file by its declarations (config.fields, config.sections),
check what ties the sections together and the nominal gyro's physics, collect every problem,
and freeze the result (config.schema)."""

from __future__ import annotations

import hashlib
import unicodedata
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from oscbudget.config import fields as F
from oscbudget.config import sections
from oscbudget.config.motion import motion as read_motion
from oscbudget.config.reader import OUT_OF_RANGE, Reader
from oscbudget.config.schema import (
    Aiding,
    Dist,
    GyroErrors,
    GyroSpec,
    InsSpec,
    Limit,
    MissionProfile,
    MotionSpec,
    nominal,
)
from oscbudget.config.sections import line_of
from oscbudget.config.table import MAX_FILE_BYTES
from oscbudget.config.units import G0
from oscbudget.config.yamltree import YamlProblem, YNode, parse_yaml
from oscbudget.errors import Problem, ProfileError
from oscbudget.gyro.checks import check_gyro_physics, loop_instability, nominal_constants, temperature_limits
from oscbudget.gyro.demod import reading_band
from oscbudget.gyro.loop import make_servo, stiffness

#: longest output step of the navigation layer: its step series is exact to (W_s L)^5 / 120 [s]
MAX_NAV_STEP = 60.0


def _yaml_file(path: Path, what: str, deep: str, *, empty: str | None = None,
               text: str | None = None) -> tuple[bytes, Any, list[Problem]]:
    """A YAML file's bytes and tree, or the problem that stops it being read: it cannot be
    read, is over MAX_FILE_BYTES, is empty (where empty says what was expected), is not
    UTF-8 or not YAML, or nests too deeply.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        What the messages call it ("the profile").
    deep : str
        What it is too deeply nested to be.
    empty : str, optional
        What was expected, where an empty file is a problem.
    text : str, optional
        The file's text, given in place of reading it.

    Returns
    -------
    raw : bytes
        The file's bytes (empty where it could not be read).
    root : YNode or None
        Its tree.
    problems : list of Problem
        Empty where it was read.
    """
    try:
        raw = path.read_bytes() if text is None else text.encode("utf-8", "surrogateescape")
    except OSError as exc:
        return b"", None, [Problem(str(path), None, f"cannot read {what}: {exc.strerror}")]
    except UnicodeEncodeError:
        return b"", None, [Problem("<text>", None, f"{what} is not text (a lone surrogate)")]
    if len(raw) > MAX_FILE_BYTES:
        return raw, None, [Problem(str(path), None, f"{what} is larger than 5 MB")]
    if empty is not None and not raw.strip():
        return raw, None, [Problem("<file>", 1, f"{what} is empty; {empty}")]
    try:
        return raw, parse_yaml(raw.decode("utf-8")), []
    except UnicodeDecodeError:
        return raw, None, [Problem("<file>", None, f"{what} is not UTF-8 text")]
    except YamlProblem as exc:
        return raw, None, [exc.problem]
    except RecursionError:
        return raw, None, [Problem("<file>", None, f"nested too deeply to be {deep}")]


#: the bidirectional controls (embeddings, overrides, isolates, marks): they reorder the text
#: around them on a terminal, so a name could show as another
_BIDI = {0x200E, 0x200F, *range(0x202A, 0x202F), *range(0x2066, 0x206A)}


def _not_in_a_name(c: str) -> bool:
    """A control character (C0, C1), a line or paragraph separator, or a bidirectional
    control: what a one-line name shown on a terminal and in a JUnit file cannot hold."""
    return unicodedata.category(c) in ("Cc", "Cs", "Zl", "Zp") or ord(c) in _BIDI


def _turns_the_axes(e: GyroErrors) -> bool:
    """Whether any scale-factor or misalignment term is given."""
    return any(isinstance(p, Dist) or p != 0.0 for p in (*e.scale_factor, *e.scale_factor_asymmetry, *e.misalignment))


def _check_aided_rate(r: Reader, limits: tuple[Limit, ...], aiding: Aiding | None, entries: list) -> None:
    """Refuse a cep_rate limit on the aided solution where the aiding has no outage: its CEP
    rate is fitted over an outage only (analyses.navigation.fit_window), so it has none."""
    if aiding is None or aiding.outages:
        return
    for lim in limits:
        if lim.statistic == "cep_rate" and lim.metric.startswith("nav.aided_"):
            i = next((k for k, e in enumerate(entries) if e.line == lim.line), 0)
            r.error(f"limits[{i}].statistic", lim.line, f"{lim.metric} has no CEP rate: ins.aiding has no outage, "
                    "and the aided solution's CEP rate is fitted over an outage only (add one to ins.aiding.outages, "
                    "or limit its cep50 or drms)")


def read_profile(path: str | Path, text: str | None = None) -> tuple[MissionProfile | None, list[Problem]]:
    """Read and validate a profile.

    Parameters
    ----------
    path : str or Path
        The YAML file; with text, the name the profile is known by (a motion file it
        names is found beside it).
    text : str, optional
        The profile's YAML text, given in place of reading the file.

    Returns
    -------
    profile : MissionProfile or None
        None where there is any problem.
    problems : list of Problem
        Every problem found, with its key path and line.
    """
    path = Path(path)
    raw, root, problems = _yaml_file(path, "the profile", "a profile (hundreds of levels)", text=text)
    if problems:
        return None, problems
    text = raw.decode("utf-8")
    r = Reader()
    top = r.section(root, "<root>", F.ROOT)
    if top is None:
        return None, r.problems
    r.problems = [Problem(p.path.replace("<root>.", ""), p.line, p.message) for p in r.problems]
    name = top.get("name")
    if name is not None and not (isinstance(name.value, str) and name.value.strip()):
        r.error("name", name.line, "expected a non-empty string")
    elif name is not None and any(_not_in_a_name(c) for c in name.value):
        c = next(c for c in name.value if _not_in_a_name(c))
        r.error("name", name.line, f"holds a control character (U+{ord(c):04X}), which a terminal, a JUnit file "
                "and a report would each show otherwise; a name is one line of text")
    gyro = sections.gyro(r, top.get("gyro"))
    motion = read_motion(r, top.get("motion"), path.parent)
    run = sections.run(r, top.get("run"), motion.duration if motion else None)
    ins = sections.ins(r, top.get("ins"), motion.duration if motion else None, run.output_step)
    limits = sections.limits(r, top.get("limits"))
    _check_aided_rate(r, limits, ins.aiding, top["limits"].value if "limits" in top else [])
    if ins.closed and motion is not None and motion.table is not None and motion.table.has_rates:
        r.error("ins.platform_loop", line_of(top["ins"].value, "platform_loop", top["ins"]) if "ins" in top else None,
                "the motion file's rate_x, rate_y turn the gyro's case, which a servoed platform isolates from the "
                "vehicle; set ins.platform_loop: open to apply them to the case (a rate-table test)")
    if gyro is not None and gyro.errors is not None and 0 < gyro.errors.correlation_time < run.output_step:
        bi = top["gyro"].value["errors"].value["bias_instability"].value["correlation_time"]
        r.error("gyro.errors.bias_instability.correlation_time", bi.line,
                f"shorter than run.output_step ({run.output_step:g} s), got {gyro.errors.correlation_time:g} s: a "
                "bias that wanders faster than the platform's step is white noise; give it as gyro.errors.arw "
                "(N = sigma sqrt(2 T))")
    if (gyro is not None and gyro.errors is not None and motion is not None and motion.table is not None
            and motion.table.has_rates and _turns_the_axes(gyro.errors)):
        e = top["gyro"].value["errors"]
        key = next(k for k in ("scale_factor", "scale_factor_asymmetry", "misalignment") if k in e.value)
        r.error(f"gyro.errors.{key}", e.value[key].line,
                "the scale factor and misalignment act on the platform's steady rate only; with the motion "
                "file's rate_x, rate_y turning the case (a rate table) they would miss the table's rate: not "
                "modelled, leave them out of a rate-table profile")
    if gyro is not None and gyro.errors is not None and ins.model != "two_axis":
        gyro = replace(gyro, errors=gyro.errors.carried(("y",)))  # the single channel reads the Y axis
    if (ins.navigated or (gyro is not None and gyro.errors is not None)) and run.output_step > MAX_NAV_STEP:
        node = top["run"].value["output_step"]
        r.error("run.output_step", node.line, f"at most {MAX_NAV_STEP:g} s with a two_axis platform, aiding, "
                f"accelerometer noise or gyro.errors (the platform's step is exact to 2e-8 there), got "
                f"{run.output_step:g} s")
    if gyro is not None:
        g = top["gyro"].value
        nominal_gyro = {k: nominal(getattr(gyro, k)) for k in F.GYRO_PARAMETERS}
        for key, message, _ in check_gyro_physics(nominal_gyro):
            r.error(f"gyro.{key}", line_of(g, key, top["gyro"]), message + " at the nominal values")
    if gyro is not None and ins is not None and ins.closed:
        _check_loop(r, top, nominal_gyro, gyro.mode, ins, motion)
    _check_temperature_range(r, top, gyro, motion)
    _check_hunting(r, top, gyro)
    if gyro is not None and motion is not None:
        _check_angular_lines(r, motion, nominal_gyro["spin_rate"], top["motion"].value.get("vibration"))
    if r.problems or gyro is None or motion is None or name is None:
        return None, r.problems
    profile = MissionProfile(
        name=str(name.value).strip(), source=str(path), sha256=profile_hash(raw, motion), text=text,
        gyro=gyro, motion=motion, ins=ins, run=run, limits=limits, warnings=tuple(str(w) for w in r.warnings),
    )
    return profile, []


def _check_temperature_range(r: Reader, top: dict[str, YNode], gyro: GyroSpec | None, motion: MotionSpec | None) -> None:
    """Refuse temperature coefficients whose nominal values leave the gyro unphysical
    somewhere in motion.temperature's range (gyro.checks.temperature_limits); the budget
    checks every drawn sample the same way."""
    if gyro is None or motion is None or not motion.has_temperature or r.problems:
        return
    tc = gyro.temperature_coefficients
    nominal_gyro = {k: nominal(getattr(gyro, k)) for k in F.GYRO_PARAMETERS}
    c = nominal_constants(nominal_gyro, gyro.mode)
    node = top["gyro"].value["temperature_coefficients"] if "temperature_coefficients" in top["gyro"].value else None
    for key, message, _ in temperature_limits(c.zeta, c.p, nominal_gyro["stiffness"] / nominal_gyro["B"],
                                              nominal(tc.damping), nominal(tc.stiffness), motion.temperature_range):
        line = line_of(node.value, key, node) if node is not None else top["gyro"].line
        r.error(f"gyro.temperature_coefficients.{key}", line, message + " at the nominal values")


def _check_hunting(r: Reader, top: dict[str, YNode], gyro: GyroSpec | None) -> None:
    """Refuse the spin's hunting where it is not modelled: a hunting frequency at or above half
    the spin rate (the closed forms and the analytic tier take the reading as slow against it,
    gyro.hunting). Both platform loops are modelled (gyro.hunting.closed_ratios closed)."""
    if gyro is None or gyro.spin_hunting is None:
        return
    node = top["gyro"].value["spin_hunting"]
    m = node.value
    nu = nominal(gyro.spin_hunting.frequency)
    w = nominal(gyro.spin_rate)
    if nu is not None and w is not None and nu >= 0.5 * w:
        r.error("gyro.spin_hunting.frequency", m["frequency"].line if "frequency" in m else node.line,
                f"at least half the spin rate ({0.5 * w / (2 * np.pi):.4g} Hz), got {nu / (2 * np.pi):.4g} Hz: a "
                "spin motor hunts at a few Hz, far below its speed")


def _check_angular_lines(r: Reader, motion: MotionSpec, omega: float, entries: Any) -> None:
    """Refuse an angular sine line the instrument reads as the motion it is: within
    gyro.demod.reading_band() of zero frequency (at the nominal spin), the case's own slow
    turn, which the indicated error (the reading less the mission's rate) would count whole.
    An angular vibration is a disturbance read through the spin's modulation, chiefly the
    steady rate a line at twice the spin rate rectifies to (docs/physics.md)."""
    if omega is None or entries is None or r.problems:  # every entry read: motion.vibration holds each sine
        return
    band = reading_band() * omega
    lines = iter(motion.vibration)
    for i, node in enumerate(entries.value):
        if node.value["type"].value != "sine":
            continue
        v = next(lines)
        f = v.frequency
        inside = f.prob_below(band) > OUT_OF_RANGE if isinstance(f, Dist) else f < band
        if v.kind != "force" and inside:
            r.error(f"motion.vibration[{i}].frequency", node.line,
                    f"an angular vibration at {nominal(f) / (2 * np.pi):.4g} Hz"
                    f"{' (or some of its draws)' if isinstance(f, Dist) else ''} lies within the gyro's "
                    f"reading band (below {band / (2 * np.pi):.4g} Hz, {reading_band():.2f} of the spin rate): the gyro reads it as "
                    "the case's turn it is, not as an error; give a slow turn as rate_x, rate_y columns of motion.file "
                    "(run.model: ode), and angular vibration near twice the spin rate, where it rectifies")


def run_problems(profile: MissionProfile) -> list[Problem]:
    """What `run` refuses in a profile as it stands, beyond reading it (with the command
    line's overrides applied, run checks again): `validate` refuses all of it too.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    list of Problem
    """
    out = []
    table = profile.motion.table
    if table is not None and (np.any(table.rate_x) or np.any(table.rate_y)) and profile.run.model == "analytic":
        out.append(Problem("motion.file", None, "the rate_x, rate_y columns (case turn rates) are integrated by the "
                                              "ODE tier only; run with --model ode (or run.model: ode)"))
    tc = profile.gyro.temperature_coefficients
    if profile.motion.has_temperature and tc.given:
        out += temperature_problems(profile, tc)
    return out


def temperature_problems(profile: MissionProfile, tc: Any) -> list[Problem]:
    """What a run with motion.temperature cannot take of gyro.temperature_coefficients: a
    direct scale-factor coefficient with the motion file's rate_x, rate_y turning the case
    (it acts on the platform's steady rate only, as gyro.errors.scale_factor, and would miss
    the table's). The damping's and the stiffness's every tier takes, open loop and closed
    with either servo (the analytic tier's closed loop follows them piece by piece)."""
    out = []
    def given(v: Any) -> bool:
        return isinstance(v, Dist) or v != 0

    def line(v: Any) -> int | None:
        return v.line if isinstance(v, Dist) else None

    table = profile.motion.table
    if given(tc.scale_factor) and table is not None and table.has_rates:
        out.append(Problem("gyro.temperature_coefficients.scale_factor", line(tc.scale_factor),
                           "the direct scale-factor temperature coefficient acts on the platform's steady rate "
                           "only; with the motion file's rate_x, rate_y turning the case (a rate table) it would "
                           "miss the table's rate: not modelled, leave it out of a rate-table profile"))
    return out


def fix_epochs(t: np.ndarray, every: float, outages: tuple[tuple[float, float], ...]) -> tuple[np.ndarray, np.ndarray]:
    """The fixes of one kind on the output times: scheduled every `every` seconds from the
    first step on, taken where no outage holds (both ends of an outage included).

    Parameters
    ----------
    t : numpy.ndarray
        The output times (K + 1,) [s].
    every : float
        The fixes' interval [s].
    outages : tuple of (float, float)
        (start, end) of each outage [s].

    Returns
    -------
    scheduled, taken : numpy.ndarray
        (K + 1,) bool [-].
    """
    q = t / every
    sched = (np.abs(q - np.round(q)) <= 1e-9 * np.maximum(1.0, q)) & (t > 0)
    out = np.zeros_like(sched)
    for a, b in outages:
        out |= (t >= a - 1e-9) & (t <= b + 1e-9)
    return sched, sched & ~out


def warnings_for(profile: MissionProfile) -> list[str]:
    """What a run may do, but an engineer would want to hear of before trusting it.

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.

    Returns
    -------
    list of str
        The warnings.
    """
    out = list(profile.warnings)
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
                   f"({a / G0:.3g} g), beyond {LINEAR_DEFLECTION:g} rad where the analytic tier's linear "
                   "equation holds: run with --model ode (the full eq. (2))")
    if profile.run.model == "analytic" and profile.run.ode_tolerance is not None:
        out.append("run.ode_tolerance sets the ODE tier's step, and this run is of the analytic tier: it has no "
                   "effect (run.model: ode or --model ode uses it)")
    return out


#: the deflection [rad] beyond which the linear analytic tier is not to be trusted (sin theta
#: departs from theta by 0.04 % at 0.05 rad; the softening then shifts p by 0.1 %)
LINEAR_DEFLECTION = 0.05


def profile_hash(raw: bytes, motion: MotionSpec) -> str:
    """sha256 of the profile's bytes and of every file it reads (motion.file), so that a
    run, a resume and a gate's baseline tell an edited CSV from the one a run used. A
    profile that reads no file keeps the hash of its own bytes.

    Parameters
    ----------
    raw : bytes
        The profile file's bytes.
    motion : MotionSpec
        Its motion (its table holds the CSV's own sha256).

    Returns
    -------
    str
        The hex digest.
    """
    table = motion.table
    if table is None:
        return hashlib.sha256(raw).hexdigest()
    h = hashlib.sha256(raw)
    h.update(b"\0motion.file\0" + table.path.encode() + b"\0" + table.sha256.encode())
    return h.hexdigest()


def read_limits(path: str | Path, text: str | None = None) -> tuple[tuple[Limit, ...], list[Problem]]:
    """Read a limits file: a YAML mapping whose one key `limits` is a list in the
    profile's format.

    Parameters
    ----------
    path : str or Path
        The file; with text, the name the limits are known by.
    text : str, optional
        The limits' YAML text, given in place of reading the file.

    Returns
    -------
    limits : tuple of Limit
        Empty where there is any problem.
    problems : list of Problem
        Every problem found, with its key path and line.
    """
    expected = "expected `limits:` and a list of {metric, percentile, max | min, confidence}"
    _, root, problems = _yaml_file(Path(path), "the limits file", f"a limits file; {expected}", empty=expected,
                                   text=text)
    if problems:
        return (), problems
    r = Reader()
    top = r.section(root, "<root>", F.LIMITS_FILE)
    limits = sections.limits(r, top.get("limits")) if top else ()
    problems = [Problem(p.path.replace("<root>.", ""), p.line, p.message) for p in r.problems]
    return (limits if not problems else ()), problems


#: the largest platform angle a constant gimbal torque may leave [rad]: the platform and the
#: Schuler loop are linear in the tilt, good to its square (1e-2 of it here), and the pick-off
#: angle of the transient stays within the hinge's small angles (tests/physics/test_servo.py)
MAX_TORQUE_ANGLE = 1e-2


def _servo_lines(top: dict) -> tuple[dict, Any]:
    """The ins.servo mapping and its node (empty and None where absent)."""
    m = top["ins"].value if "ins" in top else {}
    node = m.get("servo") if isinstance(m, dict) else None
    return (node.value if node is not None and isinstance(node.value, dict) else {}), node


def _check_loop(r: Reader, top: dict, nominal_gyro: dict[str, float], mode: str, ins: InsSpec,
                motion: MotionSpec | None) -> None:
    """Refuse a servo whose integral corner is not below its bandwidth, and, once the rest of
    the profile is sound, one whose loop is unstable with the nominal gyro or whose gimbal
    torque turns the platform beyond MAX_TORQUE_ANGLE (T / S, gyro.loop.stiffness, over the
    torque's 0.1 % .. 99.9 % range), each at the key to blame and its line; warn where a
    constant torque under a steady start leaves no error."""
    sm, snode = _servo_lines(top)
    sv = make_servo(ins.servo.kind, nominal_gyro["spin_rate"], ins.servo_bandwidth, ins.servo.integral_corner,
                    ins.servo.inertia)
    if sv.states and sv.integral_corner >= sv.bandwidth:
        r.error("ins.servo.integral_corner", line_of(sm, "integral_corner", snode),
                f"the integral corner ({sv.integral_corner:.4g} rad/s) must lie below the bandwidth "
                f"({sv.bandwidth:.4g} rad/s{'' if ins.servo_bandwidth is not None else ', the default'})")
        return
    if r.problems:
        return
    why = loop_instability(nominal_gyro, mode, sv)
    if why:
        m = top["ins"].value if "ins" in top else {}
        line = (line_of(sm, "integral_corner", snode) if why[0] == "ins.servo.integral_corner"
                else line_of(m, "servo_bandwidth", top.get("ins")))
        r.error(why[0], line, why[1])
        return
    if not sv.states:
        return
    stiff = abs(complex(stiffness(nominal_constants(nominal_gyro, mode), sv)[0]))
    for axis in ("x", "y"):
        t = getattr(ins.servo, f"torque_{axis}")
        reach = (float(np.max(np.abs(t.ppf(np.array([1e-3, 1 - 1e-3]))))) if isinstance(t, Dist) else abs(t))
        line = line_of(sm, f"torque_{axis}", snode)
        if reach / stiff > MAX_TORQUE_ANGLE:
            r.error(f"ins.servo.torque_{axis}", line, f"{reach:.3g} N m turns the platform by {reach / stiff:.3g} "
                    f"rad against the loop's stiffness {stiff:.3g} N m/rad, beyond the {MAX_TORQUE_ANGLE:g} rad "
                    "the linear platform holds: a smaller torque, or a stiffer loop (inertia, bandwidth)")
        elif reach > 0 and motion is not None and motion.start == "steady":
            r.warnings.append(Problem(f"ins.servo.torque_{axis}", line, "a constant gimbal torque under "
                                      "motion.start: steady is in the loop's steady state at t = 0, with the platform "
                                      "aligned under it, and leaves no error: give motion.start: rest for its onset"))


def load_profile(path: str | Path, text: str | None = None) -> MissionProfile:
    """Read and validate a profile; raise ProfileError listing every problem.

    Parameters
    ----------
    path : str or Path
        The YAML file; with text, the name the profile is known by (a motion file it
        names is found beside it).
    text : str, optional
        The profile's YAML text, given in place of reading the file.

    Returns
    -------
    MissionProfile
        The profile, validated.
    """
    profile, problems = read_profile(path, text)
    if problems or profile is None:
        raise ProfileError(problems, source=str(path))
    return profile
