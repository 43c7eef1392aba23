"""mkdocs hooks (mkdocs.yml's `hooks:`): pages drawn at build time from what they describe.

- profile.md: every key a profile may hold, from the declarations the reader and the JSON
  Schema are drawn from (oscbudget.config.fields), with the units, the distributions, the
  presets and the metric names a limit may use;
- changelog.md: CHANGELOG.md at the repository's root.

`python docs/hooks.py` prints the profile reference, as the site shows it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
#: where a page asks for the generated text
PROFILE_MARKER = "<!-- generated: profile reference -->"
CHANGELOG_MARKER = "<!-- generated: CHANGELOG.md -->"


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Put the generated text where a page's marker asks for it (mkdocs' page event).

    Parameters
    ----------
    markdown : str
        The page's Markdown.
    page, config, files
        mkdocs' page, configuration and files (unused).

    Returns
    -------
    str
        The Markdown with every marker replaced.
    """
    if PROFILE_MARKER in markdown:
        markdown = markdown.replace(PROFILE_MARKER, profile_reference())
    if CHANGELOG_MARKER in markdown:
        markdown = markdown.replace(CHANGELOG_MARKER, changelog())
    return markdown


def changelog() -> str:
    """CHANGELOG.md without its own title (the page has one).

    Returns
    -------
    str
    """
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    lines = text.splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    return "\n".join(lines).strip() + "\n"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _num(x: float) -> str:
    if x == 0:
        return "0"
    if abs(x) == math.pi / 2:
        return ("−" if x < 0 else "") + "π/2"
    return f"{x:.6g}".replace("-", "−")


def _kind(k: Any) -> str:
    from oscbudget.config import fields as F
    from oscbudget.config.units import DIMENSIONS

    if k.kind == F.CHOICE and len(k.choices) > 8:
        return "one of the [metric names](#metrics)" if k.name == "metric" else f"one of {len(k.choices)} names"
    if k.kind == F.CHOICE:
        return "one of " + ", ".join(f"`{c}`" for c in k.choices)
    if k.kind == F.INTEGER:
        return "whole number"
    if k.kind == F.TEXT:
        return "text"
    if k.kind == F.FILE:
        return "file, relative to the profile"
    if k.kind == F.SECTION:
        return "section (below)"
    if k.kind == F.LIST:
        return "list (below)" + (", not empty" if k.nonempty else "")
    if k.kind == F.PSD:
        return "[[frequency, PSD], ...], at least two"
    if k.kind == F.METRIC_VALUE:
        return "a value in the metric's unit"
    return f"{k.kind} [{DIMENSIONS[k.kind][1]}]"


def _default(k: Any) -> str:
    from oscbudget.config import fields as F
    from oscbudget.config.units import DIMENSIONS

    if k.default is F.REQUIRED:
        return "**required**"
    if k.default is F.FROM_PRESET:
        return "from `gyro.preset`; required without one"
    if k.default is F.ON_THE_CIRCLE:
        return "uniform over [0, 2π) per sample"
    if k.default is None:
        return "–"
    if isinstance(k.default, str):
        return f"`{k.default}`"
    if isinstance(k.default, float) and k.quantity:
        si = DIMENSIONS[k.kind][1]
        return _num(k.default) + ("" if si == "-" else f" {si}")
    return _num(k.default) if isinstance(k.default, float) else f"{k.default:,}"


def _bounds(k: Any) -> str:
    parts = []
    if k.lo is not None or k.hi is not None:
        lo = "−∞" if k.lo is None else _num(k.lo)
        hi = "∞" if k.hi is None else _num(k.hi)
        parts.append(("(" if k.lo_open or k.lo is None else "[") + f"{lo}, {hi}" +
                     (")" if k.hi_open or k.hi is None else "]"))
    if k.usual is not None:
        lo, hi = k.usual
        parts.append(f"warns beyond {_num(hi)}" if lo == 0 else f"warns outside {_num(lo)} … {_num(hi)}")
    return "; ".join(parts) or "–"


def _table(keys: tuple[Any, ...]) -> list[str]:
    out = ["| key | kind | default | bounds [SI] | dispersible | meaning |",
           "|---|---|---|---|:---:|---|"]
    for k in keys:
        out.append(f"| `{k.name}` | {_cell(_kind(k))} | {_cell(_default(k))} | {_cell(_bounds(k))} | "
                   f"{'yes' if k.dispersible else ''} | {_cell(k.doc)} |")
    return out


def sections() -> list[tuple[str, tuple[Any, ...]]]:
    """Every section and list item of a profile, as (key path, its keys), in declared order.

    A list's item is written `path[]`.

    Returns
    -------
    list of tuple
    """
    from oscbudget.config import fields as F

    out: list[tuple[str, tuple[Any, ...]]] = [("", F.ROOT)]

    def walk(keys: tuple[Any, ...], prefix: str) -> None:
        for k in keys:
            if k.kind in (F.SECTION, F.LIST):
                path = f"{prefix}{k.name}" + ("[]" if k.kind == F.LIST else "")
                out.append((path, k.items))
                walk(k.items, path + ".")

    walk(F.ROOT, "")
    return out


def profile_reference() -> str:
    """The profile reference: every key's table, then units, distributions, presets and metrics.

    Returns
    -------
    str
        Markdown.
    """
    from oscbudget.config.distributions import DIMENSIONLESS, KINDS, TOLERANCE_SIGMA
    from oscbudget.config.metrics import METRICS
    from oscbudget.config.presets import DAMPING, PRESETS
    from oscbudget.config.units import DIMENSIONS

    out: list[str] = []
    for path, keys in sections():
        if not path:
            out += ["## The top level", ""]
        else:
            what = "each item of the list" if path.endswith("[]") else "the section"
            out += [f"## `{path}`", "", f"The keys of {what} `{path.removesuffix('[]')}`.", ""]
        out += [*_table(keys), ""]

    out += ["## Units", "",
            "A quantity is a number in SI or a string with a unit, read by the dimension its key expects.", "",
            "| dimension | SI unit | example |", "|---|---|---|"]
    out += [f"| {name} | {_cell(si)} | {_cell(example)} |" for name, (_, si, example) in DIMENSIONS.items()]
    out += ["", "## Distributions", "",
            "A dispersible key takes a distribution instead of a value: `{dist: KIND, ...}` with its parameters "
            "in the key's unit" + f" ({', '.join(f'`{p}`' for p in DIMENSIONLESS)} without one).", "",
            "| dist | parameters |", "|---|---|"]
    out += [f"| `{kind}` | {', '.join(f'`{p}`' for p in params)} |" for kind, params in KINDS.items()]
    out += ["", f"`tolerance` is a datasheet's nominal ± tol at `sigma` standard deviations "
            f"({_num(TOLERANCE_SIGMA)} if not given).", ""]

    names = ("A", "B", "C", "spin_rate", "mass", "stiffness", "x_c")
    out += ["## Presets (`gyro.preset`)", "", "The seed paper's Table 1, in SI; the damping ratio is "
            + ", ".join(f"{_num(z)} in {mode} mode" for mode, z in DAMPING.items()) + ".", "",
            "| preset | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    out += [f"| {p} | " + " | ".join(_num(v[n]) for n in names) + " |" for p, v in PRESETS.items()]
    out += ["", "## Metrics", "",
            "The metrics of `summary.json` and the columns of `samples.parquet`, in SI; `limits[].metric` names "
            "one of them.", "",
            "| metric | unit | meaning |", "|---|---|---|"]
    out += [f"| `{m.name}` | {m.unit} | {_cell(m.meaning)} |" for m in METRICS.values()]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(profile_reference())
