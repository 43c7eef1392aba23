"""Every example profile gives the numbers it gave: samples.parquet's columns, summary.json's
numbers and a summary of each traces.npz array, against tests/data/numbers.json (made by
tests/stored_numbers.py; regenerate it only for a change that is meant to move a number, and
say so in the commit); and the bad-input corpus gives the messages it gave, word for word.

A stored float and today's agree when |now - stored| <= max(RTOL |stored|, atol), RTOL = 1e-12,
where atol = RTOL x the largest magnitude among the numbers stored with it: its column of
samples.parquet; the first, last, min and max of its trace array; in summary.json one
metric's statistics (`metrics.<metric>.*`) or one leaf over a list's items
(`budget.rows[*].sigma.<metric>`). So a residual of 1e-30 where 0.0 was stored passes, and a
change of 1e-12 of its neighbours' size fails. The sums of |x| and of x^2 of a trace array are
compared at RTOL alone. Integers, booleans, nulls (a NaN in a column), shapes and dtypes are
compared exactly. A failure lists the first 20 numbers that moved (path, stored, now,
relative change) and how many moved.

The bit-for-bit invariances (chunks, threads, workers, resume, growth) are tested in their own
files; these numbers are for a refactor that must not move any number, on the same machine."""

from __future__ import annotations

import copy
import json
import math
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import stored_numbers  # noqa: E402  (sets OSCBUDGET_PORTABLE_BITS before oscbudget loads)

STORED = json.loads((Path(__file__).resolve().parents[1] / "data" / "numbers.json").read_text())
RTOL = 1e-12
SHOWN = 20
ABSENT = "(absent)"


class Pair(NamedTuple):
    """One stored leaf and today's, with the absolute tolerance its neighbours give it."""

    path: str
    stored: Any
    now: Any
    atol: float


def _scale(values: list[Any]) -> float:
    """The largest magnitude among the floats of `values` (0 if none)."""
    return max((abs(v) for v in values if isinstance(v, float) and math.isfinite(v)), default=0.0)


def _summary_group(path: str) -> str:
    """The numbers of summary.json that share a leaf's floor: its list indices as [*], and for
    a metric's statistics (`metrics.ins.tilt_peak.p95_ci[0]`) all of that metric's."""
    group = re.sub(r"\[\d+\]", "[*]", path)
    return group.rsplit(".", 1)[0] if group.startswith("metrics.") else group


def _keyed(prefix: str, stored: dict[str, Any], now: dict[str, Any], atol: dict[str, float]) -> Iterator[Pair]:
    for k in sorted(stored.keys() | now.keys()):
        yield Pair(f"{prefix}{k}", stored.get(k, ABSENT), now.get(k, ABSENT), atol.get(k, 0.0))


def pairs(stored: dict[str, Any], now: dict[str, Any]) -> Iterator[Pair]:
    """Every leaf of one profile's stored numbers beside today's (ABSENT where one side has
    none), with its absolute tolerance."""
    for col in sorted(stored["samples"].keys() | now["samples"].keys()):
        a, b = stored["samples"].get(col), now["samples"].get(col)
        path = f"samples.parquet:{col}"
        if a is None or b is None or len(a) != len(b):
            yield Pair(f"{path} (length)", ABSENT if a is None else len(a), ABSENT if b is None else len(b), 0.0)
            continue
        atol = RTOL * _scale(a)
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            yield Pair(f"{path}[{i}]", x, y, atol)

    groups: dict[str, list[Any]] = {}
    for k, v in stored["summary"].items():
        groups.setdefault(_summary_group(k), []).append(v)
    atol = {k: RTOL * _scale(groups[_summary_group(k)]) for k in stored["summary"]}
    yield from _keyed("summary.json:", stored["summary"], now["summary"], atol)

    for name in sorted(stored["traces"].keys() | now["traces"].keys()):
        a, b = stored["traces"].get(name), now["traces"].get(name)
        if a is None or b is None:
            yield Pair(f"traces.npz:{name}", ABSENT if a is None else "array", ABSENT if b is None else "array", 0.0)
            continue
        floor = RTOL * _scale([a[k] for k in ("first", "last", "min", "max")])
        yield from _keyed(f"traces.npz:{name}.", a, b, {k: floor for k in ("first", "last", "min", "max")})


def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def agrees(p: Pair) -> bool:
    """Floats within max(RTOL |stored|, atol); anything else equal and of the same type."""
    if _number(p.stored) and _number(p.now) and (isinstance(p.stored, float) or isinstance(p.now, float)):
        if math.isnan(p.stored) or math.isnan(p.now):
            return math.isnan(p.stored) and math.isnan(p.now)
        if math.isinf(p.stored) or math.isinf(p.now):
            return p.stored == p.now
        return abs(p.now - p.stored) <= max(RTOL * abs(p.stored), p.atol)
    return type(p.stored) is type(p.now) and p.stored == p.now


def relative(p: Pair) -> float:
    """|now - stored| / |stored| of two finite numbers (inf where stored is 0 and now is not;
    nan where either is not a finite number)."""
    if not (_number(p.stored) and _number(p.now)) or not (math.isfinite(p.stored) and math.isfinite(p.now)):
        return math.nan
    d = abs(p.now - p.stored)
    if d == 0:
        return 0.0
    return d / abs(p.stored) if p.stored else math.inf


def moved(stored: dict[str, Any], now: dict[str, Any]) -> list[Pair]:
    """The leaves that do not agree."""
    return [p for p in pairs(stored, now) if not agrees(p)]


def report(name: str, out: list[Pair]) -> str:
    """The first SHOWN of the leaves that moved, one a line, and their count."""
    lines = [f"{name}: {len(out)} stored numbers moved (RTOL {RTOL:g}); the first {min(len(out), SHOWN)}:",
             f"  {'path':<60} {'stored':>24} {'now':>24} {'relative':>10}"]
    for p in out[:SHOWN]:
        rel = relative(p)
        lines.append(f"  {p.path:<60} {p.stored!r:>24} {p.now!r:>24} {'' if math.isnan(rel) else f'{rel:.2e}':>10}")
    return "\n".join(lines)


def test_every_example_profile_is_pinned():
    assert sorted(STORED["runs"]) == [p.name for p in stored_numbers.PROFILES]


@pytest.mark.slow
@pytest.mark.parametrize("profile", stored_numbers.PROFILES, ids=lambda p: p.stem)
def test_a_profile_gives_the_numbers_it_gave(profile):
    out = moved(STORED["runs"][profile.name], stored_numbers.run_numbers(profile))
    assert not out, report(profile.name, out)


def test_the_bad_input_corpus_gives_the_messages_it_gave():
    now = stored_numbers.bad_messages()
    assert sorted(now) == sorted(STORED["bad"])
    for name, messages in STORED["bad"].items():
        assert now[name] == messages, name


def _a_run_with(path: str, change: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """A stored run and a copy with the leaf at `path` (section, key[, index]) replaced by
    change(leaf)."""
    stored = STORED["runs"]["og3-navigator.yaml"]
    now = copy.deepcopy(stored)
    section, key, *index = path
    where = now[section]
    if index:
        where, key = where[key], index[0]
    where[key] = change(where[key])
    return stored, now


# a sample's value, a percentile and a trace's sum of squares, with the paths a report gives them
MOVED = [(("samples", "ins.tilt_peak", 5), "samples.parquet:ins.tilt_peak[5]"),
         (("summary", "metrics.ins.position_error_peak.p95"), "summary.json:metrics.ins.position_error_peak.p95"),
         (("traces", "position", "sq_sum"), "traces.npz:position.sq_sum")]


@pytest.mark.parametrize(("leaf", "path"), MOVED, ids=[p for _, p in MOVED])
def test_a_number_moved_by_1e_9_is_reported_and_one_moved_by_1e_14_is_not(leaf, path):
    out = moved(*_a_run_with(leaf, lambda v: v * (1 + 1e-9)))
    assert [p.path for p in out] == [path]
    assert relative(out[0]) == pytest.approx(1e-9, rel=1e-3)
    text = report("og3-navigator.yaml", out)
    assert "1 stored numbers moved" in text and path in text and "1.00e-09" in text
    assert moved(*_a_run_with(leaf, lambda v: v * (1 + 1e-14))) == []


def test_a_residual_where_zero_was_stored_passes_within_its_neighbours_floor():
    leaf = ("summary", "metrics.gyro.decay_time.std")
    stored, now = _a_run_with(leaf, lambda v: v + 1e-30)
    assert stored["summary"]["metrics.gyro.decay_time.std"] == 0.0
    assert moved(stored, now) == []
    stored, now = _a_run_with(leaf, lambda v: v + 1e-9 * stored["summary"]["metrics.gyro.decay_time.mean"])
    assert [p.path for p in moved(stored, now)] == ["summary.json:metrics.gyro.decay_time.std"]


def test_an_integer_a_null_or_a_missing_leaf_is_reported_exactly():
    stored, now = _a_run_with(("samples", "sample", 3), lambda v: v + 1)
    assert [p.path for p in moved(stored, now)] == ["samples.parquet:sample[3]"]
    stored, now = _a_run_with(("summary", "metrics.ins.tilt_peak.p95"), lambda v: None)
    assert len(moved(stored, now)) == 1
    now = copy.deepcopy(stored)
    del now["summary"]["metrics.ins.tilt_peak.p95"]
    assert [(p.stored, p.now) for p in moved(stored, now)] == [(stored["summary"]["metrics.ins.tilt_peak.p95"], ABSENT)]
