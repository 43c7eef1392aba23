"""Docstrings: every public function and method of oscbudget carries numpydoc sections (every
parameter described, its unit in brackets where it is a quantity, a Returns section), checked
with numpydoc's own validator. The command-line commands are documented by their --help."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest
from numpydoc.docscrape import FunctionDoc
from numpydoc.validate import validate

import oscbudget

MODULES = [m.name for m in pkgutil.walk_packages(oscbudget.__path__, "oscbudget.") if not m.name.endswith("__main__")]
#: numpydoc's checks held: a docstring, every parameter documented, none unknown, in order, a Returns section
CHECKS = {"GL08", "PR01", "PR02", "PR03", "RT01"}
#: a quantity's description names its unit: [kg m^2], [rad/s], [-], [SI], [any unit] ...
UNIT = re.compile(r"\[[^\]]+\]")
QUANTITY = re.compile(r"^(numeric|float|numpy\.ndarray)\b")


def _public(module):
    m = importlib.import_module(module)
    for name, obj in inspect.getmembers(m):
        if name.startswith("_") or getattr(obj, "__module__", None) != module:
            continue
        if inspect.isfunction(obj) or hasattr(obj, "py_func"):
            yield f"{module}.{name}", obj
        elif inspect.isclass(obj):
            for mname, meth in vars(obj).items():
                if inspect.isfunction(meth) and not mname.startswith("_"):
                    yield f"{module}.{name}.{mname}", meth


OBJECTS = {name: obj for module in MODULES for name, obj in _public(module)}
FUNCTIONS = sorted(OBJECTS)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_numpydoc_sections(name):
    errors = [(code, msg) for code, msg in validate(name)["errors"] if code in CHECKS]
    returns = inspect.signature(getattr(OBJECTS[name], "py_func", OBJECTS[name])).return_annotation
    if returns in ("None", None):  # a function returning None needs no Returns section
        errors = [e for e in errors if e[0] != "RT01"]
    assert not errors, errors


@pytest.mark.parametrize("name", FUNCTIONS)
def test_every_quantity_has_its_unit(name):
    obj = OBJECTS[name]
    doc = FunctionDoc(getattr(obj, "py_func", obj))
    for section in ("Parameters", "Returns"):
        for p in doc[section]:
            if QUANTITY.search(p.type) or (section == "Returns" and QUANTITY.search(p.name)):
                assert UNIT.search(" ".join(p.desc)), f"{name}: {section} {p.name}: no [unit] in {p.desc}"


def test_every_module_is_walked():
    assert len(MODULES) > 50 and len(FUNCTIONS) > 200
