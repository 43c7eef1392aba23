"""A motion file: a CSV of t, a_x, a_y, a_z (and rate_x, rate_y, dT), units in the header's
brackets, read into SI with every row checked (the line of the first bad one named)."""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path

import numpy as np

from oscbudget.config.reader import Reader, did_you_mean
from oscbudget.config.schema import MotionTable
from oscbudget.config.units import UnitProblem, to_si
from oscbudget.config.yamltree import YNode

#: the largest profile or motion file read [bytes]
MAX_FILE_BYTES = 5_000_000

_CSV_COLUMNS = {"t": "time", "a_x": "acceleration", "a_y": "acceleration", "a_z": "acceleration",
                "rate_x": "angular_rate", "rate_y": "angular_rate", "dT": "temperature_change"}


def _raw(r: Reader, node: YNode, base_dir: Path) -> bytes | None:
    """The file's bytes: a regular file of bounded size, checked before reading (not a device
    that never ends)."""
    path = (base_dir / node.value).resolve()
    try:
        if not path.is_file():
            r.error("motion.file", node.line, f"{node.value!r} is not a regular file" if path.exists()
                    else f"cannot read {node.value!r}: No such file or directory")
            return None
        if path.stat().st_size > MAX_FILE_BYTES:
            r.error("motion.file", node.line, f"{node.value!r} is larger than {MAX_FILE_BYTES // 1_000_000} MB")
            return None
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        r.error("motion.file", node.line, f"cannot read {node.value!r}: {exc.strerror}")
        return None
    if len(raw) > MAX_FILE_BYTES:
        r.error("motion.file", node.line, f"{node.value!r} is larger than {MAX_FILE_BYTES // 1_000_000} MB")
        return None
    return raw


def _header(r: Reader, where: str, header: list[str]) -> dict[str, tuple[int, float]] | None:
    """Each known column's index and scale to SI, from the header row."""
    cols: dict[str, tuple[int, float]] = {}
    for j, cell in enumerate(header):
        name, _, unit = cell.strip().partition("[")
        name = name.strip()
        if name not in _CSV_COLUMNS:
            hint = did_you_mean(name, list(_CSV_COLUMNS), prefix="")
            hint = hint and hint + " "
            # the file's content is not echoed (it may be any file): its column j, by number
            r.error(where, 1, f"column {j + 1} of the header is not a known column; {hint}expected t, a_x, a_y, a_z "
                            "(and rate_x, rate_y, dT) with units in brackets, like 't [s],a_z [g]' or 'dT [K]'")
            return None
        if name in cols:
            r.error(where, 1, f"column {name} is given twice (columns {cols[name][0] + 1} and {j + 1}); give it once")
            return None
        scale = 1.0
        if unit:
            try:
                scale = to_si("1 " + unit.rstrip("] "), _CSV_COLUMNS[name])
            except UnitProblem as exc:
                r.error(where, 1, f"column {name}: {exc}")
                return None
        cols[name] = (j, scale)
    if "t" not in cols:
        r.error(where, 1, "no 't' column")
        return None
    return cols


def _columns(r: Reader, where: str, rows: list[list[str]],
             cols: dict[str, tuple[int, float]]) -> dict[str, list[float]] | None:
    """The data rows, column by column in SI (blank rows skipped)."""
    data: dict[str, list[float]] = {k: [] for k in cols}
    for ln, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(rows[0]):
            r.error(where, ln, f"expected {len(rows[0])} values, got {len(row)}")
            return None
        for k, (j, scale) in cols.items():
            try:
                x = float(row[j]) * scale
            except ValueError:
                r.error(where, ln, f"column {k}: {row[j]!r} is not a number")
                return None
            if not math.isfinite(x):
                r.error(where, ln, f"column {k}: {row[j]!r} is not finite")
                return None
            data[k].append(x)
    return data


def read_table(r: Reader, node: YNode, base_dir: Path, duration: float | None) -> MotionTable | None:
    """Read motion.file into SI, every problem (with its line) reported in r.

    Parameters
    ----------
    r : Reader
        Collects every problem.
    node : YNode
        motion.file's value.
    base_dir : Path
        Where a relative path is.
    duration : float or None
        The mission's length [s].

    Returns
    -------
    MotionTable or None
    """
    where = f"motion.file ({node.value})"
    raw = _raw(r, node, base_dir)
    if raw is None:
        return None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        r.error("motion.file", node.line, f"{node.value!r} is not UTF-8 text")
        return None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        r.error(where, 1, "the file is empty; expected a header like 't [s], a_x [g], a_y [g], a_z [g]'")
        return None
    cols = _header(r, where, rows[0])
    if cols is None:
        return None
    data = _columns(r, where, rows, cols)
    if data is None:
        return None
    t = np.asarray(data["t"])
    if t.size < 2:
        r.error(where, 2, "needs at least two rows of data")
        return None
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        r.error(where, int(bad[0]) + 3, f"t must increase strictly; {t[bad[0] + 1]:g} s follows {t[bad[0]]:g} s")
        return None
    if t[0] != 0.0:
        r.error(where, 2, f"t must start at 0 s, got {t[0]:g} s")
        return None
    if duration is not None and t[-1] < duration * (1 - 1e-12):
        r.error(where, len(rows), f"the table ends at {t[-1]:g} s, before motion.duration ({duration:g} s)")
        return None
    zeros = np.zeros_like(t)
    arr = {k: np.asarray(data[k]) if k in data else zeros for k in ("a_x", "a_y", "a_z", "rate_x", "rate_y")}
    for a in (t, *arr.values()):
        a.setflags(write=False)
    dT = np.asarray(data["dT"]) if "dT" in data else None  # the temperature's change [K]
    if dT is not None:
        dT.setflags(write=False)
    return MotionTable(path=str(node.value), t=t, has_rates="rate_x" in data or "rate_y" in data,
                       sha256=hashlib.sha256(raw).hexdigest(), **arr, dT=dT)
