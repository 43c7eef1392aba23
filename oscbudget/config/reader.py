"""The reader's tools: walk the YAML tree by the keys config.fields declares, convert each
value to SI, and collect every problem (key path, line, what was expected, a did-you-mean)
instead of raising at the first."""

from __future__ import annotations

import difflib
import math
from typing import Any

from oscbudget.config.fields import CHOICE, FROM_PRESET, INTEGER, REQUIRED, Key, names
from oscbudget.config.units import UnitProblem, expectation, to_si
from oscbudget.config.yamltree import YNode
from oscbudget.distributions import DIMENSIONLESS, KINDS, TOLERANCE_SIGMA, Dist, Param, problem
from oscbudget.docstrings import shared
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
_SHOWN = {"angle": ("deg", math.degrees(1.0)), "angular_rate": ("rad/s", 1.0),
          "angle_random_walk": ("deg/sqrt(h)", math.degrees(1.0) * 60.0),
          "rate_random_walk": ("deg/h/sqrt(h)", math.degrees(1.0) * 3600.0 * 60.0)}


def _shown(v: float, dimension: str) -> str:
    """A bound or value as the user wrote its kind: an angle in degrees, a rate in rad/s, a
    gyro's noise in deg/sqrt(h) and deg/h/sqrt(h), the rest in SI."""
    if dimension in _SHOWN:
        unit, scale = _SHOWN[dimension]
        return f"{v * scale:g} {unit}"
    return f"{v:g} (SI)"


class Reader:
    """Walks the YAML tree; every check appends a Problem instead of raising."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []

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

    @shared
    def mapping(self, node: YNode | None, path: str, allowed: tuple[str, ...],
                required: tuple[str, ...] = ()) -> dict[str, YNode] | None:
        """A mapping's children, its unknown keys (with a did-you-mean) and missing required
        keys reported.

        Parameters
        ----------
        {shared: node=node_opt path=msg_path}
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

    @shared
    def quantity(self, node: YNode, path: str, dimension: str, *, dist_ok: bool = True,
                 lo: float | None = None, lo_open: bool = False, hi: float | None = None) -> Param | None:
        """A quantity in SI, or a distribution where dist_ok; its range checked (a
        distribution by how much it puts outside, OUT_OF_RANGE).

        Parameters
        ----------
        {shared: node=node_value path=key_path dimension}
        dist_ok : bool
            A distribution may be given.
        {shared: lo lo_open hi}

        Returns
        -------
        float or Dist or None
            [SI]; None where it is bad (the problem reported).
        """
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

    @shared
    def number(self, node: YNode, path: str, dimension: str, *, lo: float | None = None, lo_open: bool = False,
               hi: float | None = None) -> float | None:
        """A fixed value (no distribution) in SI, or None where it is bad (the problem
        reported).

        Parameters
        ----------
        {shared: node=node_value path=key_path dimension}
        {shared: lo lo_open hi}

        Returns
        -------
        float or None
            [SI].
        """
        v = self.quantity(node, path, dimension, dist_ok=False, lo=lo, lo_open=lo_open, hi=hi)
        return None if v is None else float(v)  # type: ignore[arg-type]  # dist_ok=False: never a Dist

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

    @shared
    def choice(self, node: YNode | None, path: str, options: tuple[str, ...], default: Any) -> Any:
        """One of options (a did-you-mean where it is not).

        Parameters
        ----------
        {shared: node=node_opt path=msg_path}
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

    @shared
    def integer(self, node: YNode | None, path: str, default: Any, lo: int, hi: int) -> Any:
        """A whole number from lo to hi.

        Parameters
        ----------
        {shared: node=node_opt path=msg_path}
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

    @shared
    def section(self, node: YNode | None, path: str, keys: tuple[Key, ...]) -> dict[str, YNode] | None:
        """A mapping holding the declared keys (unknown and missing required ones
        reported).

        Parameters
        ----------
        {shared: node}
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
        return self.quantity(node, path, dimension or key.kind, dist_ok=key.dispersible, lo=key.lo,
                             lo_open=key.lo_open, hi=key.hi)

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
