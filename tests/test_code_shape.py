"""The code stays readable by a newcomer: no function over 80 lines outside the compiled
kernels, no compiled kernel over 150, no function with more than 12 parameters (the
command-line commands aside, whose parameters are their options), no config module over 400
lines. Counted from the source with ast, docstrings included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "oscbudget"
MAX_LINES, MAX_KERNEL_LINES, MAX_PARAMS, MAX_CONFIG_MODULE = 80, 150, 12, 400


def _functions():
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}", node


FUNCTIONS = dict(_functions())


def _decorators(node):
    return [ast.unparse(d) for d in node.decorator_list]


def _compiled(node):
    return any(d.startswith(("njit", "numba.njit")) for d in _decorators(node))


def _command(node):
    return any(d.startswith(("cli.command", "click.")) for d in _decorators(node))


def _parameters(node):
    a = node.args
    return len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)


def test_every_function_is_short():
    long = [f"{name}: {f.end_lineno - f.lineno + 1} lines" for name, f in FUNCTIONS.items()
            if f.end_lineno - f.lineno + 1 > (MAX_KERNEL_LINES if _compiled(f) else MAX_LINES)]
    assert not long, long


def test_every_function_takes_few_parameters():
    many = [f"{name}: {_parameters(f)} parameters" for name, f in FUNCTIONS.items()
            if _parameters(f) > MAX_PARAMS and not _command(f)]
    assert not many, many


@pytest.mark.parametrize("path", sorted((PACKAGE / "config").glob("*.py")), ids=lambda p: p.name)
def test_a_config_module_is_short(path):
    assert len(path.read_text().splitlines()) <= MAX_CONFIG_MODULE


def test_the_checks_see_the_kernels():
    # the audit would pass vacuously if it missed the compiled kernels or the CLI commands
    compiled = [n for n, f in FUNCTIONS.items() if _compiled(f)]
    commands = [n for n, f in FUNCTIONS.items() if _command(f)]
    assert any("engine/ode.py" in n and "_integrate_range" in n for n in compiled)
    assert len(compiled) > 30 and len(commands) >= 4
