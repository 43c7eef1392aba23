"""Quantities with units, read the way an INS engineer writes them, converted to SI.

Two traps of pint's default registry are closed here, by the dimension a field expects:
in an acceleration field `g` is standard gravity and `mg`, `ug`, `µg` are milli- and micro-g
(pint alone reads them as grams); in an angular-rate field `Hz` means cycles per second,
2 pi rad/s (pint treats rad as dimensionless, so `70 Hz` would silently be 70 rad/s).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Any

import pint

#: each dimension a profile key may have: its pint dimensionality ("-": none), the SI unit shown
#: to users, an example; columns apart by two spaces or more
_DIMENSIONS = """
dimension             pint dimensionality                     SI unit         example
length                [length]                                m               '3 um'
mass                  [mass]                                  kg              '33.1 g'
time                  [time]                                  s               '10 s'
inertia               [mass] * [length] ** 2                  kg m^2          '69.76e-6 kg*m^2'
stiffness             [mass] * [length] ** 2 / [time] ** 2    N m/rad         '0.446 N*m/rad'
acceleration          [length] / [time] ** 2                  m/s^2           '4 g' or '50 ug'
acceleration_psd      [length] ** 2 / [time] ** 3             (m/s^2)^2/Hz    '0.002 g^2/Hz'
acceleration_density  [length] / [time] ** 1.5                m/s^2/sqrt(Hz)  '20 ug/sqrt(Hz)'
length_rate           [length] / [time]                       m/s             '0.5 m/s'
angle_random_walk     1 / [time] ** 0.5                       rad/sqrt(s)     '0.005 deg/sqrt(h)' or '0.3 deg/h/sqrt(Hz)'
rate_random_walk      1 / [time] ** 1.5                       rad/s^1.5       '0.01 deg/h/sqrt(h)'
angular_rate          1 / [time]                              rad/s           '438.57 rad/s', '70 Hz' or '0.01 deg/h'
angle                 -                                       rad             '20 urad' or '1 arcsec'
dimensionless         -                                       -               a plain number like 1.3e-3
"""
#: dimension name -> (pint dimensionality string, SI unit shown to users, example)
DIMENSIONS: dict[str, tuple[str, str, str]] = {
    name: ("" if pint_dims == "-" else pint_dims, si, example)
    for name, pint_dims, si, example in (re.split(r"\s{2,}", row.strip()) for row in _DIMENSIONS.strip().splitlines()[1:])
}

_G_TOKEN = re.compile(r"(?<![A-Za-z_])(m|u|µ|μ)?g(?![A-Za-z_0-9])")
_HZ_TOKEN = re.compile(r"(?<![A-Za-z_])(k|M)?Hz(?![A-Za-z_0-9])")
_SQRT = re.compile(r"sqrt\(([^()]*)\)")
_G_PREFIX = {None: "", "m": "1e-3*", "u": "1e-6*", "µ": "1e-6*", "μ": "1e-6*"}
_HZ_PREFIX = {None: "", "k": "1e3*", "M": "1e6*"}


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
    if dimension == "angular_rate":
        text = _HZ_TOKEN.sub(lambda m: f"({_HZ_PREFIX[m.group(1)]}2*pi/s)", text)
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
    number is taken as SI. Raises UnitProblem with a message naming the expectation.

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
        number = float(value)
    elif isinstance(value, str):
        number = _parse(value, dimension)
    else:
        raise UnitProblem(f"{expectation(dimension)}, got a {type(value).__name__}")
    if not math.isfinite(number):
        raise UnitProblem(f"{expectation(dimension)}, got a non-finite value {value!r}")
    return number


def _parse(text: str, dimension: str) -> float:
    ureg = registry()
    try:
        q: Any = ureg.Quantity(_rewrite(text.strip(), dimension))
    except Exception as exc:  # pint raises many types for junk; all mean "cannot read"
        raise UnitProblem(f"{expectation(dimension)}, got {text!r} ({type(exc).__name__})") from None
    if not isinstance(q, pint.Quantity):
        q = ureg.Quantity(q)
    if q.unitless:
        return float(q.to_base_units().magnitude)
    want = DIMENSIONS[dimension][0]
    have = q.dimensionality
    ok = have == ureg.get_dimensionality(want) if want else have == ureg.get_dimensionality("")
    if not ok:
        raise UnitProblem(f"{expectation(dimension)}, got {text!r} which is {have}")
    return float(q.to_base_units().magnitude)
