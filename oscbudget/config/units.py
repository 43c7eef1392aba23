"""Quantities with units, read the way an INS engineer writes them, converted to SI.

Two traps of pint's default registry are closed here, by the dimension a field expects:
in an acceleration field `g` is standard gravity and `mg`, `ug`, `µg` are milli- and micro-g
(pint alone reads them as grams); in an angular-rate field `Hz` means cycles per second,
2 pi rad/s (pint treats rad as dimensionless, so `70 Hz` would silently be 70 rad/s).

The navigator's units are pint's own and need no rewriting: `nmi` is the international
nautical mile, 1852 m exactly, and `nmi/h` (the knot, `kn`) 1852/3600 m/s, in which a review
reads CEP and the CEP rate (a limit `{statistic: cep_rate, max: 0.8 nmi/h}`).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Any

import pint

#: each dimension a profile key may have: its pint dimensionality ("-": none), the powers of an
#: angle its units may carry (pint counts the radian as dimensionless, so `20 arcsec` would
#: read as a ratio and `100 ppm` as an angle), the SI unit shown to users, an example; columns
#: apart by two spaces or more. A bare number is SI in every field.
_DIMENSIONS = """
dimension             pint dimensionality                     angle  SI unit         example
length                [length]                                0      m               '3 um'
mass                  [mass]                                  0      kg              '33.1 g'
time                  [time]                                  0      s               '10 s'
inertia               [mass] * [length] ** 2                  0      kg m^2          '69.76e-6 kg*m^2'
stiffness             [mass] * [length] ** 2 / [time] ** 2    -1 0   N m/rad         '0.446 N*m/rad'
torque                [mass] * [length] ** 2 / [time] ** 2    0      N m             '1e-4 N*m' or '5 gf*cm'
compliance            [time] ** 2 / [mass]                    0      m/N             '1e-7 m/N' or '0.1 um/N'
temperature_change    [temperature]                           0      K               '5 K' or '500 mK'
per_temperature       1 / [temperature]                       0      1/K             '-2.5e-4 /K', '0.24 %/K' or '-2400 ppm/K'
length_per_temperature  [length] / [temperature]              0      m/K             '10 nm/K'
acceleration          [length] / [time] ** 2                  0      m/s^2           '4 g' or '50 ug'
acceleration_psd      [length] ** 2 / [time] ** 3             0      (m/s^2)^2/Hz    '0.002 g^2/Hz'
acceleration_density  [length] / [time] ** 1.5                0      m/s^2/sqrt(Hz)  '20 ug/sqrt(Hz)'
angular_rate_psd      1 / [time]                              2      (rad/s)^2/Hz    '1e-10 (rad/s)^2/Hz' or '0.01 (deg/h)^2/Hz'
length_rate           [length] / [time]                       0      m/s             '0.5 m/s'
angle_random_walk     1 / [time] ** 0.5                       1 0    rad/sqrt(s)     '0.005 deg/sqrt(h)' or '0.3 deg/h/sqrt(Hz)'
rate_random_walk      1 / [time] ** 1.5                       1 0    rad/s^1.5       '0.01 deg/h/sqrt(h)'
angular_rate          1 / [time]                              1 0    rad/s           '438.57 rad/s', '70 Hz' or '0.01 deg/h'
angle                 -                                       1      rad             '20 urad' or '1 arcsec'
dimensionless         -                                       0      -               a plain number like 1.3e-3, or '100 ppm'
percentile            -                                       0      %               95 or '95%'
fraction              -                                       0      -               0.9 or '90%'
"""
#: dimension name -> (pint dimensionality string, SI unit shown to users, example)
DIMENSIONS: dict[str, tuple[str, str, str]] = {}
#: dimension name -> the powers of an angle its units may carry
ANGLE_POWERS: dict[str, tuple[int, ...]] = {}
for _row in _DIMENSIONS.strip().splitlines()[1:]:
    _name, _pint, _angle, _si, _example = re.split(r"\s{2,}", _row.strip())
    DIMENSIONS[_name] = ("" if _pint == "-" else _pint, _si, _example)
    ANGLE_POWERS[_name] = tuple(int(a) for a in _angle.split())

_G_TOKEN = re.compile(r"(?<![A-Za-z_])(m|u|µ|μ)?g(?![A-Za-z_0-9])")
_SQRT = re.compile(r"sqrt\(([^()]*)\)")
_G_PREFIX = {None: "", "m": "1e-3*", "u": "1e-6*", "µ": "1e-6*", "μ": "1e-6*"}
#: the base units a profile's quantities are made of (pint's count, bit and the like are not)
_BASES = {"meter", "gram", "second", "radian", "kelvin"}
#: a percentile or a fraction written with a per-cent sign: '95%', '95 %', '95 percent'
_PER_CENT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(?:%|percent)\s*$")


#: standard gravity [m/s^2]: what `g` means in an acceleration field, and every "per g"
G0 = 9.80665


class UnitProblem(ValueError):
    """A value could not be read as a quantity of the expected dimension."""


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    return pint.UnitRegistry()


def _rewrite(text: str, dimension: str) -> str:
    g_field = dimension in ("acceleration", "acceleration_psd", "acceleration_density")  # per Hz: Hz stays 1/s there
    text = text.replace("µ", "u").replace("μ", "u") if not g_field else text
    text = _SQRT.sub(r"(\1)**0.5", text)
    if g_field:
        text = _G_TOKEN.sub(lambda m: f"({_G_PREFIX[m.group(1)]}g0)", text)
    return text


def expectation(dimension: str) -> str:
    """What a field of a dimension expects, for messages.

    Parameters
    ----------
    dimension : str
        A key of DIMENSIONS.

    Returns
    -------
    str
        e.g. "expected length [m], e.g. '3 um'".
    """
    _, unit, example = DIMENSIONS[dimension]
    return f"expected {dimension.replace('_', ' ')} [{unit}], e.g. {example}"


def to_si(value: object, dimension: str) -> float:
    """Convert a YAML scalar (number or string with unit) to a finite float in SI. A bare
    number is taken as SI (a percentile as per cent, a fraction as itself). Raises
    UnitProblem with a message naming the expectation.

    Parameters
    ----------
    value : object
        The YAML scalar.
    dimension : str
        A key of DIMENSIONS.

    Returns
    -------
    float
        [SI].
    """
    if isinstance(value, bool) or value is None:
        raise UnitProblem(f"{expectation(dimension)}, got {value!r}")
    if isinstance(value, (int, float)):
        try:
            number = float(value)
        except OverflowError:  # a YAML integer of hundreds of digits
            raise UnitProblem(f"{expectation(dimension)}, got a number too large for a float") from None
        if dimension in ("percentile", "fraction"):
            _check_share(number, dimension, per_cent=False)
    elif isinstance(value, str):
        number = _parse(value, dimension)
    else:
        raise UnitProblem(f"{expectation(dimension)}, got a {type(value).__name__}")
    if not math.isfinite(number):
        raise UnitProblem(f"{expectation(dimension)}, got a non-finite value {value!r}")
    return number


def _check_share(number: float, dimension: str, per_cent: bool) -> None:
    """A percentile or a confidence given one way only: a percentile is in per cent (a bare
    0.95 would be P0.95, not P95), a confidence a fraction (a bare 90 is not 90 %)."""
    if dimension == "percentile" and not per_cent and 0 < number < 1:
        raise UnitProblem(f"a percentile is in per cent: {number:g} would be P{number:g}, not P{100 * number:g}; "
                          f"write {100 * number:g} (or '{100 * number:g}%') for P{100 * number:g}, or "
                          f"'{number:g}%' for P{number:g}")
    if dimension == "fraction" and not per_cent and number >= 1:
        raise UnitProblem(f"a confidence is a fraction below 1 or a per cent: write {number / 100:g} or "
                          f"'{number:g}%', got {number:g}")


@lru_cache(maxsize=4096)
def _parse(text: str, dimension: str) -> float:
    """A string with its unit, in SI: 'number unit' by the unit's factor where the unit is
    names alone (found once per unit and dimension, _factor: a profile of 35,000 segments
    read 70,000 values), anything else by pint; each text once."""
    simple = _SIMPLE.match(text)
    if simple and dimension not in ("percentile", "fraction") and _NAMES_ONLY.match(_rewrite(simple.group(2), dimension)):
        try:
            base, turns = _factor(simple.group(2), dimension)
            return float(simple.group(1)) * base * turns
        except UnitProblem:
            pass  # said again below, of the text as given
    base, turns = _read(text, dimension)
    return base * turns


@lru_cache(maxsize=1024)
def _factor(unit: str, dimension: str) -> tuple[float, float]:
    """One of unit in SI, as _read finds it (pint multiplies a magnitude by this same factor,
    so 'x unit' is x times it to the bit), and its cycles' 2 pi."""
    return _read(f"1 {unit}", dimension)


#: a unit of names alone, which pint turns into one factor that multiplies the magnitude (no
#: number inside it, as the rewritten 'mg' has, whose product pint takes in another order)
_NAMES_ONLY = re.compile(r"^[A-Za-z_ ]+(?:\s*[*/]\s*[A-Za-z_]+)*\s*$")
#: a plain number, then its unit (no operator between them)
_SIMPLE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s+([A-Za-zµμ°%(][^*^]*?)\s*$")


def _read(text: str, dimension: str) -> tuple[float, float]:  # noqa: C901  (one refusal after another, each with its own message: a flat run of guards, not nesting)
    """A string in SI by pint, checked for its kind: its value without the 2 pi of a
    frequency unit's cycles, and that 2 pi (1 where there is none)."""
    if dimension in ("percentile", "fraction"):
        m = _PER_CENT.match(text)
        if m is None:
            try:
                number = float(text)
            except ValueError:
                raise UnitProblem(f"{expectation(dimension)}, got {text!r}") from None
            _check_share(number, dimension, per_cent=False)
            return number, 1.0
        number = float(m.group(1))
        return (number if dimension == "percentile" else number / 100.0), 1.0
    odd = _ODD_CHARACTER.search(text)
    if odd:  # pint would skip it: '300 ∞' read as 300
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}: {odd.group()!r} is no part of a number or a unit")
    rewritten = _rewrite(text.strip(), dimension)
    if "temperature" in dimension and _OFFSET_TEMPERATURE.search(rewritten):
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}: a temperature in degC or degF is a point on a "
                          "scale, not a change; write the change in K (a change of 1 degC is 1 K, of 1 degF 5/9 K)")
    power = _power_problem(rewritten)
    if power:  # pint raises integers to their powers exactly: 9**9**9 would take hours
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}: {power}")
    ureg = registry()
    try:
        q: Any = ureg.Quantity(rewritten)
        if not isinstance(q, pint.Quantity):
            q = ureg.Quantity(q)
        number = float(q.to_base_units().magnitude)
    except OverflowError:  # '2**1024 um': pint's integer arithmetic, then too large for a float
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}, too large for a float") from None
    except pint.errors.UndefinedUnitError as exc:  # a unit pint does not know: name it, and the navigator's
        names = ", ".join(repr(u) for u in (exc.unit_names if isinstance(exc.unit_names, tuple | list)
                                            else (exc.unit_names,)))
        hint = ("; write nmi for the nautical mile (1852 m) and nmi/h or kn for the knot"
                if re.search(r"NM|nmile|naut", text, flags=re.IGNORECASE) else "")
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}: unknown unit {names}{hint}") from None
    except Exception as exc:  # pint raises many types for junk; all mean "cannot read"
        raise UnitProblem(f"{expectation(dimension)}, got {text!r} ({type(exc).__name__})") from None
    if not math.isfinite(number):  # 'nan' or 'inf' in quotes: pint reads them as plain numbers
        raise UnitProblem(f"{expectation(dimension)}, got a non-finite value {text!r}")
    if not dict(q.unit_items()):  # a plain number in a string, or units that cancel ('1e-4 m/m')
        if dimension != "dimensionless" and re.search(r"[A-Za-z%]", _NUMBER.sub("", rewritten)):
            raise UnitProblem(f"{expectation(dimension)}, got {text!r}, whose units cancel to a plain ratio")
        return number, 1.0
    want = DIMENSIONS[dimension][0]
    if q.dimensionality != ureg.get_dimensionality(want):
        raise UnitProblem(f"{expectation(dimension)}, got {text!r} which is {q.dimensionality}")
    angle, ratio, cycles, other = _unit_kinds(q)
    if other:
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}: pint reads {other} there, which is no unit of "
                          "a gyro's quantities")
    if ratio and dimension not in ("dimensionless", "per_temperature") and angle == 0:  # '100 ppm*rad' is an angle
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}: {ratio} is a ratio, not a unit of "
                          f"{dimension.replace('_', ' ')}")
    if angle not in ANGLE_POWERS[dimension]:
        raise UnitProblem(f"{expectation(dimension)}, got {text!r}, " + (
            "an angle: this field is a ratio (a plain number, or in ppm or %)" if dimension == "dimensionless" else
            "which is not an angle" if dimension == "angle" else f"an angle to the power {angle:g}"))
    if dimension == "angular_rate" and angle == 0 and cycles:
        return number, (2.0 * math.pi) ** cycles  # Hz, mHz, kHz, hertz: cycles a second
    return number, 1.0


#: the temperature units with an offset (pint's degC, degF and their spellings): refused in a
#: temperature change, whose zero is the calibration's temperature, not the scale's
_OFFSET_TEMPERATURE = re.compile(r"deg_?C|deg_?F|°\s*[CF]|celsius|fahrenheit|degree_[CF]|\b[CF]\b", re.IGNORECASE)

#: what a number with its unit may be written with (pint's own syntax; anything else it skips)
_ODD_CHARACTER = re.compile("[^A-Za-z0-9 .,+\\-*/^()_%µμ°'\"\t]")
#: a number literal, its exponent included
_NUMBER = re.compile(r"\d*\.?\d+(?:[eE][-+]?\d+)?")
#: a power operator and what follows it
_POWER = re.compile(r"(\*\*|\^)\s*")
#: an exponent oscbudget takes: a number, or a fraction in parentheses, up to MAX_EXPONENT
_EXPONENT = re.compile(r"\(?\s*([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)(?:\s*/\s*(\d*\.?\d+))?\s*\)?")
MAX_EXPONENT = 100.0


def _power_problem(text: str) -> str | None:
    """Why a power in text is refused: its exponent is not a plain number (or fraction)
    up to MAX_EXPONENT, or is itself raised to a power. None where every power is fine."""
    for m in _POWER.finditer(text):
        e = _EXPONENT.match(text, m.end())
        if e is None:
            return "an exponent must be a number, like ^2 or ^(1/2)"
        value = float(e.group(1)) / (float(e.group(2)) if e.group(2) else 1.0)
        if abs(value) > MAX_EXPONENT:
            return f"an exponent of {value:g} is past any unit's (at most {MAX_EXPONENT:g})"
        if _POWER.match(text, e.end()):
            return "a power of a power (a ** b ** c) is no unit"
    return None


def _unit_kinds(q: Any) -> tuple[float, str, float, str]:
    """What a quantity's units are made of: the power of an angle they carry (degree,
    arcsecond and rpm are radians to pint), the name of a ratio unit among them (ppm,
    percent: dimensionless with no base), the power of a frequency unit of the hertz
    family (mHz, Hz, kHz: cycles a second), and the name of any unit made of other bases
    (pint's count, as in 'cps')."""
    ureg = registry()
    angle, cycles, ratio, other = 0.0, 0.0, "", ""
    for name, power in q.unit_items():
        root = dict(ureg.Quantity(1.0, name).to_root_units().unit_items())
        angle += power * root.get("radian", 0)
        if not root:
            ratio = ratio or name
        if set(root) - _BASES:
            other = other or name
        if any(unit == "hertz" for _, unit, _ in ureg.parse_unit_name(name)):
            cycles += power
    return angle, ratio, cycles, other
