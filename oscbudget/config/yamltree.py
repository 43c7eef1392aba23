"""Safe YAML to a tree of nodes that remember their line, for errors that point at it.

Only the plain YAML types are accepted: mappings, sequences, strings, numbers, booleans and
null. Tags that construct objects, duplicate keys and alias blow-ups are errors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import yaml

from oscbudget.errors import Problem

_STANDARD_TAGS = {
    "tag:yaml.org,2002:" + t for t in ("str", "int", "float", "bool", "null", "map", "seq", "timestamp")
}
#: libyaml's safe loader where PyYAML was built with it (2.5x faster on a long profile), else
#: PyYAML's own: the same nodes and marks
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: the most values aliases may repeat (an anchor's value used again counts its nodes each
#: time): a profile's own values are bounded by its size, an alias bomb's grow exponentially
MAX_ALIASED = 100_000


@dataclass
class YNode:
    """A YAML value with the (1-based) line it starts on.

    value is a dict[str, YNode], a list[YNode] or a plain scalar.
    """

    value: Any
    line: int


class YamlProblem(Exception):
    def __init__(self, problem: Problem) -> None:
        super().__init__(str(problem))
        self.problem = problem


def parse_yaml(text: str) -> YNode:
    """Compose text with the safe loader and convert it to YNodes, each with its line.
    Raises YamlProblem, or RecursionError for a document nested too deeply.

    Parameters
    ----------
    text : str
        The YAML document.

    Returns
    -------
    YNode
    """
    try:
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.MarkedYAMLError as exc:
        if "maximum nesting depth" in str(exc.problem):  # libyaml's own limit: what PyYAML's recursion hits
            raise RecursionError(exc.problem) from None
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        raise YamlProblem(Problem("<file>", line, f"not valid YAML: {exc.problem}")) from None
    except yaml.YAMLError as exc:
        raise YamlProblem(Problem("<file>", None, f"not valid YAML: {exc}")) from None
    if root is None:
        raise YamlProblem(Problem("<file>", 1, "the file is empty; expected a mapping with name, gyro and motion"))
    return _convert(root, "<root>", _Budget(), yaml.constructor.SafeConstructor())


class _Budget:
    """The nodes seen, and how many more an alias may repeat."""

    def __init__(self) -> None:
        self.seen: set[int] = set()
        self.aliased = MAX_ALIASED


def _convert(node: yaml.Node, path: str, budget: _Budget, ctor: yaml.constructor.SafeConstructor) -> YNode:
    line = node.start_mark.line + 1
    if id(node) in budget.seen:  # an alias: the anchor's node again
        budget.aliased -= 1
        if budget.aliased < 0:
            raise YamlProblem(Problem(path, line, f"aliases repeat more than {MAX_ALIASED} values (an alias bomb?); "
                                      "write the values out"))
    else:
        budget.seen.add(id(node))
    if node.tag not in _STANDARD_TAGS:
        raise YamlProblem(Problem(path, line, f"tag {node.tag!r} is not allowed; plain YAML values only"))
    if isinstance(node, yaml.MappingNode):
        out: dict[str, YNode] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise YamlProblem(Problem(path, key_node.start_mark.line + 1, "mapping keys must be plain strings"))
            key = str(key_node.value)
            if key == "<<":
                raise YamlProblem(Problem(path, key_node.start_mark.line + 1, "merge keys (<<) are not supported"))
            if key in out:
                raise YamlProblem(Problem(_join(path, key), key_node.start_mark.line + 1,
                                          f"duplicate key (first on line {out[key].line})"))
            out[key] = _convert(value_node, _join(path, key), budget, ctor)
        return YNode(out, line)
    if isinstance(node, yaml.SequenceNode):
        return YNode([_convert(v, f"{path}[{i}]", budget, ctor) for i, v in enumerate(node.value)], line)
    try:
        value = ctor.construct_object(node)
    except yaml.YAMLError as exc:
        raise YamlProblem(Problem(path, line, f"cannot read value: {exc}")) from None
    lone = _SURROGATE.search(value) if isinstance(value, str) else None
    if lone:  # a "\ud800" escape: no character at all
        raise YamlProblem(Problem(path, line, f"holds a lone surrogate (U+{ord(lone.group()):04X}), which is no "
                                  "character: it cannot be written as text"))
    return YNode(value, line)


_SURROGATE = re.compile("[\ud800-\udfff]")


def _join(path: str, key: str) -> str:
    return key if path == "<root>" else f"{path}.{key}"
