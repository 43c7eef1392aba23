"""Stored numbers of what every example profile gives at its own seed and 24 samples, and the
messages of the bad-input corpus: the oracle of tests/pipeline/test_stored_numbers.py.

`python tests/stored_numbers.py > tests/data/numbers.json` regenerates them; do that only for a
change that is meant to move a number, and say so in the commit. (Not tests/numbers.py: on
sys.path that name would hide the standard library's numbers module, which numpy imports.)
Per profile (profiles/*.yaml) it keeps

- samples: every column of samples.parquet, all 24 values (JSON floats are written by repr,
  which round-trips a double exactly);
- summary: the leaves of summary.json's metrics, budget, tier_agreement, consistency,
  platform_loop and limits that are numbers, booleans or null, flattened to dotted paths
  (`metrics.ins.tilt_peak.p95`, `budget.rows[3].sigma.ins.tilt_peak`); their strings (units,
  labels, the test's description) are text, not numbers, and are not kept;
- traces: per array of traces.npz (a complex one as its .real and .imag) its shape, dtype,
  count of NaNs, first and last value, min, max, the sum of |x| and the sum of x^2 (enough
  to catch a change, not every value).

The bad-input corpus (tests/data/bad) is kept as the exact messages `read_profile` reports.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

# the bit-for-bit instruction path (OpenBLAS, numpy and numba asked for AVX2 code) the numbers
# were stored on, opted into before oscbudget, and through it numpy, loads
os.environ["OSCBUDGET_PORTABLE_BITS"] = "1"

import oscbudget  # noqa: E402, F401 - before numpy: it picks the instruction path

# isort: split
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PROFILES = sorted((ROOT / "profiles").glob("*.yaml"))
BAD = ROOT / "tests" / "data" / "bad"
SAMPLES = 24
SUMMARY_KEYS = ("metrics", "budget", "tier_agreement", "consistency", "platform_loop", "limits",
                "navigation_statistics", "cep_history")


def _leaves(x: Any, path: str) -> dict[str, Any]:
    """The leaves of a JSON tree that are numbers, booleans or null, by dotted path (list
    items as [i])."""
    if isinstance(x, dict):
        out: dict[str, Any] = {}
        for k, v in x.items():
            for p, leaf in _leaves(v, f"{path}.{k}").items():
                if p in out:
                    raise ValueError(f"two leaves of summary.json flatten to {p}")
                out[p] = leaf
        return out
    if isinstance(x, list):
        return {p: leaf for i, v in enumerate(x) for p, leaf in _leaves(v, f"{path}[{i}]").items()}
    if isinstance(x, str):
        return {}
    return {path: x}


def _float(x: np.floating) -> float | None:
    return None if np.isnan(x) else float(x)


def _trace(a: np.ndarray) -> dict[str, Any]:
    """What is kept of one real array of traces.npz."""
    flat = a.ravel()
    finite = flat[~np.isnan(flat)]
    return {
        "shape": list(a.shape),
        "dtype": str(a.dtype),
        "nan": int(flat.size - finite.size),
        "first": _float(flat[0]) if flat.size else None,
        "last": _float(flat[-1]) if flat.size else None,
        "min": float(finite.min()) if finite.size else None,
        "max": float(finite.max()) if finite.size else None,
        "abs_sum": float(np.abs(finite).sum()),
        "sq_sum": float(np.square(finite).sum()),
    }


def _column(values: np.ndarray) -> list[Any]:
    if values.dtype.kind == "f":
        return [None if np.isnan(v) else float(v) for v in values]
    return values.tolist()


def run_numbers(profile: Path) -> dict[str, Any]:
    """The numbers `oscbudget run PROFILE --samples 24` gives, run in this process on one
    thread (`--workers 1`; the results do not depend on it, see the thread tests)."""
    import numba
    from click.testing import CliRunner

    from oscbudget.cli import cli

    threads = numba.get_num_threads()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "out"
            r = CliRunner().invoke(cli, ["run", str(profile), "-o", str(out), "--samples", str(SAMPLES),
                                          "--workers", "1", "--no-report", "-q"])
            if r.exit_code != 0:
                raise RuntimeError(f"{profile.name}: exit {r.exit_code}\n{r.output}")
            table = pq.read_table(out / "samples.parquet")
            samples = {c: _column(table[c].to_numpy()) for c in table.column_names}
            summary_json = json.loads((out / "summary.json").read_text())
            summary: dict[str, Any] = {}
            for k in SUMMARY_KEYS:
                summary.update(_leaves(summary_json.get(k), k))
            traces = {}
            if (out / "traces.npz").exists():
                with np.load(out / "traces.npz") as z:
                    for k in z.files:
                        a = z[k]
                        if a.dtype.kind == "c":
                            traces[f"{k}.real"] = _trace(a.real)
                            traces[f"{k}.imag"] = _trace(a.imag)
                        else:
                            traces[k] = _trace(a)
    finally:
        numba.set_num_threads(threads)
    return {"samples": samples, "summary": summary, "traces": traces}


def bad_messages() -> dict[str, list[str]]:
    """Every problem `read_profile` reports on each profile of the bad-input corpus, as
    path:line: message."""
    from oscbudget.config import read_profile

    out = {}
    for f in sorted(BAD.iterdir()):
        if f.suffix not in (".yaml", ".yml"):
            continue
        _, problems = read_profile(f)
        out[f.name] = [f"{p.path}:{p.line}: {p.message}" for p in problems]
    return out


if __name__ == "__main__":
    json.dump({"runs": {p.name: run_numbers(p) for p in PROFILES}, "bad": bad_messages()},
              sys.stdout, indent=1, sort_keys=True, allow_nan=False)
    print()
