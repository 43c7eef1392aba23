"""The reader's tools: walk the YAML tree by the keys config.fields declares, convert each
value to SI, and collect every problem (key path, line, what was expected, a did-you-mean)
instead of raising at the first."""

from __future__ import annotations

import difflib
import math
from typing import Any

import numpy as np

from oscbudget.config.distributions import DIMENSIONLESS, KINDS, TOLERANCE_SIGMA, Dist, Param, problem
from oscbudget.config.fields import CHOICE, FROM_PRESET, INTEGER, REQUIRED, Key, names
from oscbudget.config.units import DIMENSIONS, UnitProblem, expectation, to_si
from oscbudget.config.yamltree import YNode
from oscbudget.errors import Problem

#: probability a distribution may put outside a parameter's range before it is an error
OUT_OF_RANGE = 1e-9


def did_you_mean(word: object, options: tuple[str, ...] | list[str], prefix: str = "; ") -> str:
    """"; did you mean 'x'?" for the closest option, or "".

    Parameters
    ----------
    word : object
        What was given.
    options : tuple or list of str
        What may be given.
    prefix : str
        Put before the hint.

    Returns
    -------
    str
    """
    close = difflib.get_close_matches(str(word), list(options), n=1)
    return f"{prefix}did you mean '{close[0]}'?" if close else ""


#: the unit a bound or value is shown in, per SI value, where an engineer would not write SI
_SHOWN = {"angle": ("deg", math.degrees(1.0)),
          "angle_random_walk": ("deg/sqrt(h)", math.degrees(1.0) * 60.0),
          "rate_random_walk": ("deg/h/sqrt(h)", math.degrees(1.0) * 3600.0 * 60.0)}


def _shown(v: float, dimension: str) -> str:
    """A bound or value as the user wrote its kind: an angle in degrees, a rate in rad/s and
    deg/h, a gyro's noise in deg/sqrt(h) and deg/h/sqrt(h), a ratio also in ppm, the rest
    in SI."""
    if dimension == "angular_rate":  # a drift in deg/h too
        return f"{v:g} rad/s" + (f" ({math.degrees(v) * 3600.0:.4g} deg/h)" if 0 < abs(v) < 1.0 else "")
    if dimension in _SHOWN:
        unit, scale = _SHOWN[dimension]
        return f"{v * scale:g} {unit}"
    if dimension == "dimensionless":
        return f"{v:g}" + (f" ({v * 1e6:g} ppm)" if 0 < abs(v) < 1 or abs(v) > 1e3 else "")
    if dimension in ("percentile", "fraction"):
        return f"{v:g}"
    return f"{v:g} {DIMENSIONS[dimension][1]}"


class Reader:
    """Walks the YAML tree; every check appends a Problem instead of raising."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []
        #: values a run takes but an engineer would want to hear of (past a key's usual magnitude)
        self.warnings: list[Problem] = []

    def error(self, path: str, line: int | None, message: str) -> None:
        """Record a problem.

        Parameters
        ----------
        path : str
            The key path.
        line : int or None
            The line.
        message : str
            What was expected.
        """
        self.problems.append(Problem(path, line, message))

    def mapping(self, node: YNode | None, path: str, allowed: tuple[str, ...],
                required: tuple[str, ...] = ()) -> dict[str, YNode] | None:
        """A mapping's children, its unknown keys (with a did-you-mean) and missing required
        keys reported.

        Parameters
        ----------
        node : YNode or None
            The value (None: absent).
        path : str
            Its key path, for messages.
        allowed : tuple of str
            The keys it may hold.
        required : tuple of str
            The keys it must hold.

        Returns
        -------
        dict or None
            Key -> YNode; None where absent or not a mapping.
        """
        if node is None:
            return None
        if not isinstance(node.value, dict):
            self.error(path, node.line, f"expected a mapping with keys {', '.join(allowed)}")
            return None
        for key, child in node.value.items():
            if key not in allowed:
                hint = did_you_mean(key, allowed) or f"; allowed: {', '.join(allowed)}"
                self.error(f"{path}.{key or repr(key)}", child.line, f"unknown key{hint}")
        for key in required:
            if key not in node.value:
                self.error(f"{path}.{key}", node.line, "required key is missing")
        return node.value

    def quantity(self, node: YNode, path: str, key: Key, dimension: str | None = None) -> Param | None:
        """A quantity in SI by its declaration, or a distribution where the key is
        dispersible; its bounds checked (a distribution's by how much it puts beyond them,
        OUT_OF_RANGE), and a warning where it lies past the key's usual magnitude.

        Parameters
        ----------
        node : YNode
            The value.
        path : str
            Its key path.
        key : Key
            Its declaration: dimension, bounds, usual magnitude, whether it may be dispersed.
        dimension : str, optional
            A dimension other than the declared (a limit's: its metric's).

        Returns
        -------
        float or Dist or None
            [SI]; None where it is bad (the problem reported).
        """
        dimension = dimension or key.kind
        lo, hi = key.lo, key.hi
        if isinstance(node.value, dict):
            if not key.dispersible:
                self.error(path, node.line, f"a fixed value is needed here, not a distribution; {expectation(dimension)}")
                return None
            d = self.distribution(node, path, dimension)
            if d is None:
                return None
            below = d.prob_below(lo) if lo is not None else 0.0
            above = 1.0 - d.prob_below(hi) if hi is not None else 0.0
            for outside, side, bound, is_open in ((below, "at or below", lo, key.lo_open),
                                                  (above, "at or above", hi, key.hi_open)):
                if outside > OUT_OF_RANGE:
                    assert bound is not None
                    limit = "<" if bound is hi else ">"
                    self.error(path, node.line, f"{outside:.2g} of the {d.kind} distribution lies {side} "
                               f"{_shown(bound, dimension)}, where the value must be "
                               f"{limit if is_open else limit + '='} {_shown(bound, dimension)}; narrow it or bound "
                               "it (truncnormal, uniform)")
                    return None
            if key.usual is not None:
                lo_q, hi_q = (float(x) for x in d.ppf(np.array([1e-3, 1 - 1e-3])))
                far = lo_q if abs(lo_q) > abs(hi_q) else hi_q
                self._unusual(node, path, key, dimension, abs(far), f"its 0.1 % .. 99.9 % range reaches "
                              f"{_shown(far, dimension)}")
            return d
        try:
            v = to_si(node.value, dimension)
        except UnitProblem as exc:
            self.error(path, node.line, str(exc))
            return None
        if lo is not None and (v < lo or (key.lo_open and v <= lo)):
            self.error(path, node.line, f"must be {'>' if key.lo_open else '>='} {_shown(lo, dimension)}, got "
                       f"{_shown(v, dimension)}")
            return None
        if hi is not None and (v > hi or (key.hi_open and v >= hi)):
            self.error(path, node.line, f"must be {'<' if key.hi_open else '<='} {_shown(hi, dimension)}, got "
                       f"{_shown(v, dimension)}")
            return None
        if key.usual is not None:
            self._unusual(node, path, key, dimension, abs(v), f"it is {_shown(v, dimension)}")
        return v

    def _unusual(self, node: YNode, path: str, key: Key, dimension: str, size: float, what: str) -> None:
        """A warning where a value's magnitude lies outside the key's usual range (a bare
        number is SI: the hint says so where one was given)."""
        assert key.usual is not None
        least, most = key.usual
        if least <= size <= most:
            return
        bare = isinstance(node.value, (int, float)) or (
            isinstance(node.value, dict) and any(isinstance(c.value, (int, float)) for k, c in node.value.items()
                                                 if k not in DIMENSIONLESS and k != "dist"))
        hint = ""
        if bare and dimension == "dimensionless":
            hint = f"; a bare number is a plain ratio, not ppm: write '{size:g} ppm' if that is meant"
        elif bare:
            hint = f"; a bare number is in SI units ({DIMENSIONS[dimension][1]}): write its unit, e.g. {DIMENSIONS[dimension][2]}"
        where = f"above {_shown(most, dimension)}" if size > most else f"below {_shown(least, dimension)}"
        self.warnings.append(Problem(path, node.line, f"{what}, in magnitude {where}, outside what a real gyro, "
                                     f"platform or mission has{hint}"))

    def number(self, node: YNode, path: str, dimension: str, *, lo: float | None = None,
               lo_open: bool = False) -> float | None:
        """A fixed value (no distribution) in SI, or None where it is bad (the problem
        reported).

        Parameters
        ----------
        node : YNode
            The value.
        path : str
            Its key path.
        dimension : str
            A key of config.units.DIMENSIONS.
        lo : float, optional
            The least value [SI].
        lo_open : bool
            lo itself is excluded.

        Returns
        -------
        float or None
            [SI].
        """
        v = self.quantity(node, path, Key(path, dimension, "", lo=lo, lo_open=lo_open))
        return None if v is None else float(v)  # type: ignore[arg-type]  # not dispersible: never a Dist

    def distribution(self, node: YNode, path: str, dimension: str) -> Dist | None:
        """A distribution: its kind, its parameters in SI, their consistency.

        Parameters
        ----------
        node : YNode
            The mapping with `dist`.
        path : str
            Its key path.
        dimension : str
            The dispersed value's dimension.

        Returns
        -------
        Dist or None
        """
        m: dict[str, YNode] = node.value
        kind_node = m.get("dist")
        if kind_node is None:
            self.error(f"{path}.dist", node.line, f"a distribution needs 'dist', one of {', '.join(KINDS)}")
            return None
        kind = kind_node.value
        if not isinstance(kind, str) or kind not in KINDS:
            hint = did_you_mean(kind, list(KINDS))
            self.error(f"{path}.dist", kind_node.line, f"unknown distribution {kind!r}, expected one of {', '.join(KINDS)}{hint}")
            return None
        keys = KINDS[kind]
        self.mapping(node, path, ("dist",) + keys, required=keys if kind != "tolerance" else keys[:2])
        params: dict[str, float] = {}
        ok = True
        for key in keys:
            child = m.get(key)
            if child is None:
                if kind == "tolerance" and key == "sigma":
                    params["sigma"] = TOLERANCE_SIGMA
                    continue
                ok = False
                continue
            dim = "dimensionless" if key in DIMENSIONLESS else dimension
            try:
                params[key] = to_si(child.value, dim)
            except UnitProblem as exc:
                self.error(f"{path}.{key}", child.line, str(exc))
                ok = False
        if not ok:
            return None
        bad = problem(kind, params)
        if bad:
            self.error(path, node.line, bad)
            return None
        return Dist(kind, params, path, node.line)

    def choice(self, node: YNode | None, path: str, options: tuple[str, ...], default: Any) -> Any:
        """One of options (a did-you-mean where it is not).

        Parameters
        ----------
        node : YNode or None
            The value (None: absent).
        path : str
            Its key path, for messages.
        options : tuple of str
            The choices.
        default : object
            Where absent or bad.

        Returns
        -------
        str or object
        """
        if node is None:
            return default
        if node.value not in options:
            hint = did_you_mean(node.value, options)
            self.error(path, node.line, f"expected one of {', '.join(options)}, got {node.value!r}{hint}")
            return default
        return str(node.value)

    def integer(self, node: YNode | None, path: str, default: Any, lo: int, hi: int) -> Any:
        """A whole number from lo to hi.

        Parameters
        ----------
        node : YNode or None
            The value (None: absent).
        path : str
            Its key path, for messages.
        default : object
            Where absent or bad.
        lo, hi : int
            The bounds [-].

        Returns
        -------
        int or object
        """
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

    def section(self, node: YNode | None, path: str, keys: tuple[Key, ...]) -> dict[str, YNode] | None:
        """A mapping holding the declared keys (unknown and missing required ones
        reported).

        Parameters
        ----------
        node : YNode or None
            The section (None: absent).
        path : str
            Its key path.
        keys : tuple of Key
            Its declarations.

        Returns
        -------
        dict or None
        """
        return self.mapping(node, path, names(keys), required=tuple(k.name for k in keys if k.required))

    def read(self, node: YNode, path: str, key: Key, dimension: str | None = None) -> Any:
        """One value by its declaration, in SI; None where it is bad (the problem
        reported).

        Parameters
        ----------
        node : YNode
            The value.
        path : str
            Its key path.
        key : Key
            Its declaration.
        dimension : str, optional
            A dimension other than the declared (a limit's, the metric's).

        Returns
        -------
        object
            [SI].
        """
        if key.kind == CHOICE:
            return self.choice(node, path, key.choices, None)
        if key.kind == INTEGER:
            return self.integer(node, path, None, int(key.lo or 0), int(key.hi or 0))
        return self.quantity(node, path, key, dimension)

    def value(self, m: dict[str, YNode], path: str, key: Key) -> Any:
        """The key of mapping m read by its declaration; its default where absent or bad.

        Parameters
        ----------
        m : dict
            The section's children.
        path : str
            The section's key path.
        key : Key
            The declaration.

        Returns
        -------
        object
            [SI].
        """
        default = None if key.default is REQUIRED or key.default is FROM_PRESET else key.default
        if key.name not in m:
            return default
        v = self.read(m[key.name], f"{path}.{key.name}", key)
        return default if v is None else v
