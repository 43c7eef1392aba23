"""Digests of what every example profile gives at a fixed seed: the columns of
samples.parquet, the numbers of summary.json (metrics, budget, tier agreement, filter
consistency) and traces.npz. `python tests/digest.py` prints them as JSON; the stored copy in
tests/data/digests.json was taken before the code's layout was redrawn (issue 15), so
test_digests.py fails on any change of a number, however small."""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import oscbudget  # noqa: F401 - first: it picks numpy's one instruction path before numpy loads

# isort: split
import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent
PROFILES = sorted((ROOT / "profiles").glob("*.yaml"))
SAMPLES = 24
SUMMARY_KEYS = ("metrics", "budget", "tier_agreement", "consistency", "platform_loop", "limits")


def _sha(parts: list[bytes]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(len(p).to_bytes(8, "little") + p)
    return h.hexdigest()[:32]


def digest(profile: Path) -> dict[str, str]:
    from click.testing import CliRunner

    from oscbudget.cli import cli

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        r = CliRunner().invoke(cli, ["run", str(profile), "-o", str(out), "--samples", str(SAMPLES),
                                      "--no-report", "-q"])
        if r.exit_code != 0:
            raise RuntimeError(f"{profile.name}: exit {r.exit_code}\n{r.output}")
        table = pq.read_table(out / "samples.parquet")
        cols = [c.encode() + b"\0" + str(table[c].type).encode() + b"\0"
                + np.ascontiguousarray(table[c].to_numpy()).tobytes() for c in table.column_names]
        summary = json.loads((out / "summary.json").read_text())
        parts = {k: _sha([json.dumps(summary.get(k), sort_keys=True).encode()]) for k in SUMMARY_KEYS}
        traces = {}
        if (out / "traces.npz").exists():
            with np.load(out / "traces.npz") as z:
                traces = {k: z[k] for k in sorted(z.files)}
        return {"samples.parquet": _sha(cols), **{f"summary.{k}": v for k, v in parts.items()},
                "traces.npz": _sha([k.encode() + b"\0" + np.ascontiguousarray(v).tobytes() for k, v in traces.items()])}


def all_digests() -> dict[str, dict[str, str]]:
    return {p.name: digest(p) for p in PROFILES}


BAD = ROOT / "tests" / "data" / "bad"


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
    json.dump({"runs": all_digests(), "bad": bad_messages()}, sys.stdout, indent=1, sort_keys=True)
    print()
