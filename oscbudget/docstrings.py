"""Parameters that many functions take the same way, described once.

A numpydoc Parameters section may name them on one line, ``{shared: profile samples}``, and
a docstring may give both its sections so, ``{sections: seed i -> generator}`` (the
parameters, then the result from RETURNS, or given in place as ``-> type: what it is``);
names of the form ``name=key`` take key's text. :func:`shared` expands those lines when the
module is imported, so ``help()``, numpydoc's validator and the reference see the full text.
A class that implements a protocol takes its methods' docstrings from the protocol with
:func:`implements`.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable[..., object])
C = TypeVar("C", bound=type)

def _table(text: str) -> dict[str, tuple[str, str]]:
    """name -> (type, description) from numpydoc entries, "name : type" and its line of text."""
    lines = text.strip().splitlines()
    return {name: (typ, desc.strip()) for (name, typ), desc in
            ((head.split(" : ", 1), desc) for head, desc in zip(lines[::2], lines[1::2], strict=True))}


#: each shared parameter described once, as numpydoc writes it
PARAMETERS = _table("""
profile : MissionProfile
    The validated profile.
result : BudgetResult
    A finished run.
tau : numpy.ndarray
    (T,) the averaging times [s].
avar : numpy.ndarray
    (..., T) an Allan variance curve [rad^2/s^2].
dof : numpy.ndarray
    (T,) each point's equivalent degrees of freedom (allan.edf) [-].
samples : SampleSet
    The block's drawn inputs.
r : Reader
    Collects every problem.
node : YNode or None
    The section (None: absent).
duration : float or None
    The mission's length [s].
step : float
    The output step [s].
lo : float, optional
    The least value [SI].
lo_open : bool
    lo itself is excluded.
hi : float, optional
    The greatest value [SI].
verdicts : list of Verdict
    The limits judged.
regressions : list of Regression
    The baseline comparisons.
tolerance : float
    The allowed relative change against the baseline [-].
inp : GyroInputs
    The block's inputs.
keep : bool
    Keep the histories.
moments : bool
    Keep W's moments over each output interval (with keep).
seed : int
    The run's seed.
i : int
    The sample index.
axes : sequence of str
    x, y or z per vibration.
amplitude : sequence of numpy.ndarray
    (n,) per vibration [m/s^2].
nu : sequence of numpy.ndarray
    (n,) per vibration [rad/s].
phase : sequence of numpy.ndarray
    (n,) per vibration [rad].
q : float
    The quantile [-].
confidence : float
    Each bound's one-sided confidence [-].
outdir : str or Path
    The results folder.
templates : str or Path, optional
    Templates to use instead of the shipped ones.
K : numpy.ndarray
    (B + C - A) / B [-].
omega : numpy.ndarray
    The spin rate [rad/s].
model : LinearIns
    The platform model.
steps : list of Step
    Its distinct exact steps.
gravity : float
    [m/s^2].
radius : float
    [m].
rep : dict
    reproduce()'s result.
summary : dict
    summary.json.
const : GyroConstants
    The gyro per sample.
beta : float
    The servo's bandwidth [rad/s].
path : str or Path
    The YAML file.
node_value : YNode
    The value.
key_path : str
    Its key path.
dimension : str
    A config.units dimension.
omega_n : numeric
    The spin rate (n,) [rad/s].
unit_si : str
    Its SI unit.
mode : str
    displacement or rate.
docstring : str
    The docstring.
package : Path
    The package's folder.
span : int
    The chunk's sample indices [-].
node_opt : YNode or None
    The value (None: absent).
msg_path : str
    Its key path, for messages.
""")

#: the results that {sections: ... -> name} names
RETURNS = _table("""
generator : numpy.random.Generator
    The stream, independent of every other.
metric : str
    The metric's name.
table : str
    A plain-text table, one row a line.
names : list of str
    In the order the report shows them.
markdown : str
    Markdown.
""")

_LINE = re.compile(r"^(?P<indent>[ \t]*)\{shared: (?P<names>[\w=, ]+)\}[ \t]*$", re.MULTILINE)
_SECTIONS = re.compile(r"^(?P<indent>[ \t]*)\{sections: (?P<names>[\w=, ]*)-> (?P<ret>[^:}]+)(: (?P<desc>[^}]+))?\}[ \t]*$",
                       re.MULTILINE)


def _entries(indent: str, names: list[str], table: dict[str, tuple[str, str]]) -> str:
    """numpydoc entries: a parameter's name may be given as name=key, taking key's text."""
    out = []
    for n in names:
        name, _, key = n.partition("=")
        typ, desc = table[key or name]
        out.append(f"{indent}{name.replace(',', ', ')} : {typ}\n{indent}    {desc}")
    return "\n".join(out)


def expand(doc: str) -> str:
    """A docstring with its ``{shared: a b}`` lines replaced by the parameters' entries.

    {sections: doc=docstring -> str: The docstring, expanded.}

    Raises
    ------
    KeyError
        For a name PARAMETERS does not describe.
    """
    def sections(m: re.Match[str]) -> str:
        ind = m["indent"]
        typ, desc = (m["ret"], m["desc"]) if m["desc"] else RETURNS[m["ret"]]
        params = f"{ind}Parameters\n{ind}----------\n{_entries(ind, m['names'].split(), PARAMETERS)}\n\n" if (
            m["names"].strip()) else ""
        return f"{params}{ind}Returns\n{ind}-------\n{ind}{typ}\n{ind}    {desc}"
    doc = _SECTIONS.sub(sections, doc)
    return _LINE.sub(lambda m: _entries(m["indent"], m["names"].split(), PARAMETERS), doc)


def shared(fn: F) -> F:
    """Decorator: expand fn's docstring (put it below @njit, so the compiled function's
    docstring is the expanded one).

    Parameters
    ----------
    fn : callable
        A function whose docstring names shared parameters.

    Returns
    -------
    callable
        fn, its docstring expanded.
    """
    if fn.__doc__:
        fn.__doc__ = expand(fn.__doc__)
    return fn


def implements(protocol: type) -> Callable[[C], C]:
    """Class decorator: each method without a docstring takes the protocol's method's.

    Parameters
    ----------
    protocol : type
        The protocol the class implements.

    Returns
    -------
    callable
        The decorator.
    """
    def apply(cls: C) -> C:
        for name, fn in vars(cls).items():
            base = getattr(protocol, name, None)
            if callable(fn) and fn.__doc__ is None and base is not None and base.__doc__:
                fn.__doc__ = base.__doc__
        return cls
    return apply


expand.__doc__ = expand(expand.__doc__ or "")  # its own docstring names its parameter so
