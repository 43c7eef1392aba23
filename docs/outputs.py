"""The command outputs README.md and the docs show, written by running the commands.

Each block sits between `<!-- output: NAME -->` and `<!-- /output -->` in its page, as a
console block whose first line is `$ COMMAND` (after the commands that set it up, where the
page shows them) and whose rest is what the command prints (or the part of it the page
quotes). The commands run in a scratch folder with the repository's profiles/ linked in, so
a command reads and writes just as the page shows it; a file the page shows (a limits file)
is taken from the page itself.

    python docs/outputs.py              # run every block's command and rewrite the blocks
    python docs/outputs.py run gate     # only those blocks
    python docs/outputs.py --check      # exit 1, with a diff, where a block is not what its command prints

tests/meta/test_docs_site.py checks the README's block against its command on every test run; the
others take minutes (the ODE tier compiles, a 4,000-sample run) and are regenerated here.
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: a run's first line ends with its wall time, which no two runs share
_RUN_TIME = re.compile(r"^(.*, )\d+(?:\.\d+)? s$", re.MULTILINE)


def _whole(text: str) -> str:
    return text


def _table(first: str) -> Callable[[str], str]:
    """The part of an output from the line that starts with `first` to the next blank line,
    without rules of dashes."""

    def part(text: str) -> str:
        lines = text.splitlines()
        start = next(i for i, line in enumerate(lines) if line.startswith(first))
        end = next((i for i in range(start + 1, len(lines)) if not lines[i].strip()), len(lines))
        return "\n".join(ln for ln in lines[start:end] if not set(ln) <= {"-"}) + "\n"

    return part


def _head_tail(head: int, tail: int) -> Callable[[str], str]:
    """The first `head` and last `tail` lines of an output, `...` between them."""

    def part(text: str) -> str:
        lines = text.splitlines()
        if len(lines) <= head + tail:
            return text
        return "\n".join([*lines[:head], "...", *lines[-tail:]]) + "\n"

    return part


def _fenced(page: str, heading: str, language: str) -> str:
    """The first fenced block of a language after a heading of a page: a file the page shows."""
    text = (ROOT / page).read_text(encoding="utf-8")
    after = text[text.index(heading):]
    m = re.search(rf"```{language}\n(.*?)```", after, re.DOTALL)
    assert m is not None, (page, heading)
    return m.group(1)


@dataclass(frozen=True)
class Block:
    """One quoted output: the page it is in, the command shown, the commands run before it
    (oscbudget's, or a shell's), whether the page shows them, the files they read (name,
    text), and the part of the output the page quotes."""

    page: str
    command: str
    setup: tuple[str, ...] = ()
    part: Callable[[str], str] = field(default=_whole)
    show_setup: bool = False
    files: tuple[tuple[str, str], ...] = ()


BLOCKS: dict[str, Block] = {
    "run": Block("README.md", "oscbudget run profiles/fighter-climb.yaml --samples 200 --no-report"),
    "datasheet": Block("docs/datasheet.md", "oscbudget datasheet profiles/og1-turn-ode.yaml", part=_table("coefficient ")),
    "allan": Block("docs/datasheet.md", "oscbudget datasheet profiles/og3-navigator.yaml", part=_table("term ")),
    "sources": Block("docs/datasheet.md", "oscbudget datasheet profiles/og3-sources.yaml", part=_table("coefficient ")),
    "gate": Block("docs/gate.md", "oscbudget gate results/fighter-climb",
                  setup=("oscbudget run profiles/fighter-climb.yaml --no-report -q",)),
    "gate-statistics": Block("docs/gate.md", "oscbudget gate results/transport-aided --limits limits.yaml",
                             setup=("oscbudget run profiles/transport-aided.yaml --no-report -q",),
                             files=(("limits.yaml", _fenced("docs/gate.md", "## Limits on navigation statistics",
                                                            "yaml")),)),
    "compare": Block("docs/compare.md", "oscbudget compare results/og1 results/og1-wide",
                     setup=("oscbudget run profiles/og1-step.yaml -o results/og1 --samples 400 --no-report -q",
                            "sed 's/sd: 1 um}/sd: 2 um}/' profiles/og1-step.yaml > og1-wide.yaml",
                            "oscbudget run og1-wide.yaml -o results/og1-wide --samples 400 --no-report -q"),
                     show_setup=True, part=_head_tail(7, 2)),
}


def _oscbudget(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    args = shlex.split(command)
    env = {**os.environ, "COLUMNS": "200"}
    if args[0] != "oscbudget":  # a shell's (the page shows it as a user would type it)
        return subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True, timeout=60)
    return subprocess.run([sys.executable, "-m", "oscbudget", *args[1:]], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=3600)


def produce(block: Block) -> str:
    """What the block should hold: `$ COMMAND` and the quoted part of what it prints.

    Parameters
    ----------
    block : Block
        The quoted output.

    Returns
    -------
    str
        The block's lines, each ending in a newline.
    """
    with tempfile.TemporaryDirectory(prefix="oscbudget-outputs-") as tmp:
        cwd = Path(tmp)
        (cwd / "profiles").symlink_to(ROOT / "profiles", target_is_directory=True)
        for name, text in block.files:
            (cwd / name).write_text(text, encoding="utf-8")
        for command in block.setup:
            done = _oscbudget(command, cwd)
            if done.returncode != 0:
                raise RuntimeError(f"{command}: exit {done.returncode}\n{done.stderr}")
        done = _oscbudget(block.command, cwd)
        if done.returncode not in (0, 1, 3):  # a gate's verdict is an output too
            raise RuntimeError(f"{block.command}: exit {done.returncode}\n{done.stderr}")
    shown = "".join(f"$ {c}\n" for c in block.setup) if block.show_setup else ""
    return shown + f"$ {block.command}\n" + block.part(done.stdout)


def _span(text: str, name: str) -> tuple[int, int]:
    """The start and end of the block's console text inside its page."""
    m = re.search(rf"<!-- output: {re.escape(name)} -->\n```console\n(.*?)```\n<!-- /output -->", text, re.DOTALL)
    if m is None:
        raise KeyError(f"no block '<!-- output: {name} -->' with a console fence in it")
    return m.start(1), m.end(1)


def shown(name: str) -> str:
    """The block as its page shows it now.

    Parameters
    ----------
    name : str
        A key of BLOCKS.

    Returns
    -------
    str
    """
    text = (ROOT / BLOCKS[name].page).read_text(encoding="utf-8")
    a, b = _span(text, name)
    return text[a:b]


def comparable(text: str) -> str:
    """A block without what changes from run to run (a run's wall time).

    Parameters
    ----------
    text : str
        A block's text.

    Returns
    -------
    str
    """
    return _RUN_TIME.sub(r"\1<time> s", text)


def write(name: str, content: str) -> None:
    """Put content in the block's place in its page.

    Parameters
    ----------
    name : str
        A key of BLOCKS.
    content : str
        The block's new text.
    """
    path = ROOT / BLOCKS[name].page
    text = path.read_text(encoding="utf-8")
    a, b = _span(text, name)
    path.write_text(text[:a] + content + text[b:], encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"blocks to do (default all: {', '.join(BLOCKS)})")
    parser.add_argument("--check", action="store_true", help="compare instead of rewriting")
    ns = parser.parse_args(argv)
    stale = 0
    for name in ns.names or BLOCKS:
        now = produce(BLOCKS[name])
        if ns.check:
            if comparable(now) != comparable(shown(name)):
                stale += 1
                sys.stdout.writelines(difflib.unified_diff(shown(name).splitlines(True), now.splitlines(True),
                                                           f"{name} (shown)", f"{name} (now)"))
        else:
            write(name, now)
            print(f"{name}: {BLOCKS[name].page}")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
