"""The public API's docstrings: what ``oscbudget.__all__`` exports (``load_profile``, ``run``,
``gate``, ``Run``, ``Verdict``, ...) and the public methods and properties of its classes, checked
with numpydoc's validator and for the units they quote. The rest of the package is internal and
not checked for form; the command-line commands are documented by their --help.

numpydoc's checks held, and why these:

* GL08: the object has a docstring.
* SS01, SS03: a summary, ending with a period.
* PR01, PR02, PR03: every parameter documented, none that does not exist, in the signature's
  order. A dataclass's constructor is its field list: its fields are checked under Attributes
  instead (the public dataclasses are returned to the user, not built by them).
* PR04, PR07, PR08, PR09: each parameter has a type and a description, starting with a capital and
  ending with a period.
* RT01, RT03: a function that returns a value has a Returns section, and it is described.
* YD01: a generator has a Yields section.

Not held: ES01 (an extended summary; a one-line property needs none), SA01 and EX01 (See Also,
Examples: the module's docstring and the README give the worked example), SS05 (an infinitive
verb; the project's summaries say what a thing is), SS06 and GL01/GL02 (the summary on one line,
the quotes on their own lines: the project wraps its docstrings at 120 columns).
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from functools import cached_property

import pint
import pytest
from numpydoc.docscrape import NumpyDocString
from numpydoc.validate import validate

import oscbudget

CHECKS = {"GL08", "SS01", "SS03", "PR01", "PR02", "PR03", "PR04", "PR07", "PR08", "PR09", "RT01", "RT03", "YD01"}
#: the parameter checks that, for a dataclass, the field check below replaces
CONSTRUCTOR = {"PR01", "PR02", "PR03"}
#: the units the public docstrings write in brackets: "-" dimensionless, "SI" the metric's own SI
#: unit; every other entry must be a unit pint knows (test_the_allowed_units_are_units)
UNITS = {"-", "SI", "s", "m", "rad", "rad/s", "m/s", "m/s^2"}
#: a unit in brackets after a space: "the wall time [s]" (not an index, "x[i]")
BRACKET = re.compile(r"(?<=\s)\[([^\]]+)\]")
#: a quantity's type: its description must give its unit
QUANTITY = re.compile(r"^(numeric|float|numpy\.ndarray|ndarray)\b")
#: what the brief names as the public face; __all__ must hold at least these
CORE = {"load_profile", "run", "gate", "Run", "Verdict"}


def _members(cls):
    """A class's own public methods and properties, name -> the function that holds the docstring
    (numpydoc validates them by name, and so sees a property as a property)."""
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, staticmethod | classmethod):
            attr = attr.__func__
        if isinstance(attr, property):
            yield name, attr.fget
        elif isinstance(attr, cached_property):
            yield name, attr.func
        elif inspect.isfunction(attr):
            yield name, attr


def _public():
    if not hasattr(oscbudget, "__all__"):
        return {}
    found = {}
    for name in oscbudget.__all__:
        obj = getattr(oscbudget, name)
        found[f"oscbudget.{name}"] = obj
        if inspect.isclass(obj):
            for mname, fn in _members(obj):
                found[f"oscbudget.{name}.{mname}"] = fn
    return found


PUBLIC = _public()
needs_all = pytest.mark.skipif(not hasattr(oscbudget, "__all__"),
                               reason="oscbudget.__all__ does not exist yet: the public API is what it exports")


def unit_problems(doc: str) -> list[str]:
    """What is wrong with a docstring's units: a bracket that is not an allowed unit, or a quantity
    (float, ndarray) in Parameters, Returns or Attributes whose description gives no unit."""
    problems = [f"[{u}] is not one of the units the public API uses" for u in BRACKET.findall(" " + doc)
                if u not in UNITS]
    parsed = NumpyDocString(doc)
    for section in ("Parameters", "Returns", "Attributes"):
        for p in parsed[section]:
            if (QUANTITY.search(p.type) or QUANTITY.search(p.name)) and not BRACKET.search(" " + " ".join(p.desc)):
                problems.append(f"{section} {p.name or p.type}: a quantity without its [unit]")
    return problems


@needs_all
def test_the_public_api_is_walked():
    # the checks would pass vacuously if the walk missed the API's functions and classes
    assert CORE <= set(oscbudget.__all__), CORE - set(oscbudget.__all__)
    assert any(name.startswith("oscbudget.Run.") for name in PUBLIC)


@needs_all
@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_numpydoc(name):
    obj = PUBLIC[name]
    checks = CHECKS - CONSTRUCTOR if dataclasses.is_dataclass(obj) else CHECKS
    errors = [(code, msg) for code, msg in validate(name)["errors"] if code in checks]
    assert not errors, errors


@needs_all
@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_units(name):
    assert not unit_problems(inspect.getdoc(PUBLIC[name]) or ""), unit_problems(inspect.getdoc(PUBLIC[name]))


@needs_all
@pytest.mark.parametrize("name", sorted(n for n, obj in PUBLIC.items() if dataclasses.is_dataclass(obj)))
def test_a_public_dataclass_describes_its_fields(name):
    obj = PUBLIC[name]
    described = {n.strip() for p in NumpyDocString(inspect.getdoc(obj) or "")["Attributes"] for n in p.name.split(",")}
    missing = [f.name for f in dataclasses.fields(obj) if f.name not in described]
    assert not missing, f"{name}: fields not under Attributes: {missing}"


def test_the_unit_check_refuses_what_it_should():
    good = "The time.\n\nParameters\n----------\nt : float\n    The time [s].\nk : float\n    A ratio [-].\n"
    assert unit_problems(good) == []
    # furlongs is a unit pint knows, but no quantity of the API is written in it
    assert unit_problems(good.replace("[s]", "[furlongs]")) == ["[furlongs] is not one of the units the public API uses"]
    assert unit_problems(good.replace(" [-]", "")) == ["Parameters k: a quantity without its [unit]"]
    assert unit_problems("The wall time [fortnight].") != []
    assert unit_problems("x[i] of the samples.") == []


def test_the_allowed_units_are_units():
    ureg = pint.UnitRegistry()
    for unit in UNITS - {"-", "SI"}:
        ureg.parse_units(unit.replace("^", "**"))  # raises for a name pint does not know
