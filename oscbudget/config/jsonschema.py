"""A JSON Schema (draft 2020-12) of the profile, drawn from the declarations in config.fields,
so that an editor completes keys, shows each key's meaning and flags a misspelt one.

It checks what a key-by-key reading can: the keys, their kinds, choices, whole numbers, the
bounds of a number given in SI (a uniform's or a truncated normal's ends among them), a
percentile's and a confidence's forms, and the shape of a distribution. What ties keys
together (a preset's defaults, segments against the duration, a limit's units), a value with
a unit, and how much of an unbounded distribution lies past a bound, are checked by
`oscbudget validate`, which also reads units, and so are what only the YAML shows (a
duplicate key, a merge key, which validate refuses). Where both look, they agree
(tests/cli/test_validate_agrees.py).
"""

from __future__ import annotations

from typing import Any

from oscbudget.config import fields as F
from oscbudget.config.distributions import DIMENSIONLESS, KINDS
from oscbudget.config.metrics import RADIAL
from oscbudget.config.units import DIMENSIONS

QUANTITY_DOC = "a number in SI, or a string with its unit, like '3 um', '4 g' or '0.01 deg/h'"


def profile_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a mission profile.

    Returns
    -------
    dict
    """
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://oscbudget.invalid/profile.schema.json",
        "title": "oscbudget mission profile",
        "description": "A gyro design with its build tolerances, a mission's motion, the platform and the run.",
        "type": "object",
        **_members(F.ROOT),
        "$defs": {"distribution": _distribution()},
    }


def _members(keys: tuple[F.Key, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {"properties": {k.name: _node(k) for k in keys}, "additionalProperties": False}
    required = [k.name for k in keys if k.required]
    if required:
        out["required"] = required
    preset = [k.name for k in keys if k.default is F.FROM_PRESET]
    if preset:
        out["if"] = {"not": {"required": ["preset"]}}
        out["then"] = {"required": preset}
    return out


def _node(k: F.Key) -> dict[str, Any]:
    doc = k.doc
    if k.default is not None and k.default not in (F.REQUIRED, F.FROM_PRESET) and k.kind != F.SECTION:
        doc += f" (default {k.default:g} SI)" if isinstance(k.default, float) else f" (default {k.default})"
    node: dict[str, Any] = {"description": doc}
    if k.kind == F.CHOICE:
        node["enum"] = list(k.choices)
    elif k.kind == F.INTEGER:
        node.update(type="integer", minimum=k.lo, maximum=k.hi)
    elif k.kind == F.TEXT:
        node.update(type="string", minLength=1)
    elif k.kind == F.FILE:
        node.update(type="string", minLength=1)
    elif k.kind == F.SECTION:
        node.update(type="object", **_members(k.items))
    elif k.kind == F.LIST:
        item = {"type": "object", **_members(k.items)}
        if k.items is F.LIMIT:  # a limit gives max, min or both, and a percentile or a statistic of a radial metric
            item["allOf"] = [{"anyOf": [{"required": ["max"]}, {"required": ["min"]}]},
                             {"oneOf": [{"required": ["percentile"]}, {"required": ["statistic"]}]},
                             {"if": {"required": ["statistic"]}, "then": {"properties": {"metric": {"enum": list(RADIAL)}}}}]
            # the reader takes a statistic in any case (CEP50 as a review writes it): both cases here
            stat = item["properties"]["statistic"]
            stat["enum"] = [*stat["enum"], *(s.upper() for s in stat["enum"])]
        node.update(type="array", items=item, **({"minItems": 1} if k.nonempty else {}))
    elif k.kind == F.PSD:
        pair = {"type": "array", "minItems": 2, "maxItems": 2, "items": _quantity(None, lo=0.0, lo_open=True)}
        node.update(type="array", minItems=2, items=pair)
    elif k.kind == F.METRIC_VALUE:
        node.update(_quantity(None))
    else:
        q = _quantity(k.kind, k.lo, k.lo_open, k.hi, k.hi_open)
        node.update({"anyOf": [q, _bounded_distribution(k)]} if k.dispersible else q)
    return node


#: a percentile or a confidence in per cent, '95%', '95 %', '95 percent', or a number in a string
#: (which the reader takes as the number, its range checked by validate)
PER_CENT = r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*(%|percent)?\s*$"


def _quantity(dimension: str | None, lo: float | None = None, lo_open: bool = False,
              hi: float | None = None, hi_open: bool = False) -> dict[str, Any]:
    number: dict[str, Any] = {"type": "number"}
    if dimension == "percentile":  # a bare number is in per cent, and one below 1 is refused (config.units)
        lo, lo_open = max(lo or 0.0, 1.0), False
    if lo is not None:
        number["exclusiveMinimum" if lo_open else "minimum"] = lo
    if hi is not None:
        number["exclusiveMaximum" if hi_open else "maximum"] = hi
    unit = f" [{DIMENSIONS[dimension][1]}]" if dimension else ""
    if dimension in ("percentile", "fraction"):
        return {"anyOf": [number, {"type": "string", "pattern": PER_CENT}],
                "description": f"a number{unit} or a per cent like '95%'"}
    return {"anyOf": [number, {"type": "string", "minLength": 1}], "description": QUANTITY_DOC + unit}


def _bounded_distribution(k: F.Key) -> dict[str, Any]:
    """A distribution whose ends (a uniform's, a truncated normal's), where given in SI, lie
    within the key's bounds."""
    if k.lo is None and k.hi is None:
        return {"$ref": "#/$defs/distribution"}
    end = _quantity(None, k.lo, False, k.hi, False)  # an open bound may be an end: it is drawn with probability 0
    ends = {"low": end, "high": end}
    return {"allOf": [{"$ref": "#/$defs/distribution"},
                      {"if": {"properties": {"dist": {"enum": ["uniform", "truncnormal"]}}, "required": ["dist"]},
                       "then": {"properties": ends}}]}


def _distribution() -> dict[str, Any]:
    kinds = []
    for kind, params in KINDS.items():
        props: dict[str, Any] = {"dist": {"const": kind}}
        for p in params:  # gsd >= 1 and sigma > 0 (distributions.problem)
            if p in DIMENSIONLESS:
                props[p] = _quantity("dimensionless", 1.0) if p == "gsd" else _quantity("dimensionless", 0.0, True)
            else:
                props[p] = _quantity(None)
        required = ["dist", *(p for p in params if not (kind == "tolerance" and p == "sigma"))]
        kinds.append({"type": "object", "properties": props, "required": required, "additionalProperties": False})
    return {"description": "a dispersed value: dist and its parameters (tolerance: nominal +/- tol at sigma standard deviations, sigma 3 if not given)",
            "oneOf": kinds}
