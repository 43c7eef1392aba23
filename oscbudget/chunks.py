"""Finished chunks on disk, so a run that is killed can be resumed without recomputing them.

A run writes each chunk's results to OUTDIR/.chunks/ as it finishes, each file by temp file
and rename, so a chunk file is either whole or absent whatever moment the run dies at.
run.json there names the run (profile sha256, seed, samples, tier, design, output step,
chunk size, oscbudget version); a resume continues only a run of the same name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from oscbudget import __version__
from oscbudget.config.profile import MissionProfile
from oscbudget.errors import ResultsError

FOLDER = ".chunks"


def identity(profile: MissionProfile, chunk: int) -> dict:
    r = profile.run
    return {"sha256": profile.sha256, "seed": r.seed, "samples": r.samples, "model": r.model, "design": r.design,
            "output_step": r.output_step, "chunk": chunk, "oscbudget_version": __version__}


class ChunkStore:
    """The finished chunks of one run in outdir/.chunks."""

    def __init__(self, outdir: str | Path) -> None:
        self.path = Path(outdir) / FOLDER

    def begin(self, profile: MissionProfile, chunk: int, resume: bool) -> int:
        """Start (or, with resume, continue) the run; returns the chunk size to use. Refuses
        to continue a run of another profile, seed or set-up."""
        want = identity(profile, chunk)
        meta = self.path / "run.json"
        if resume and meta.exists():
            have = json.loads(meta.read_text())
            diff = [k for k in want if k != "chunk" and have.get(k) != want[k]]
            if diff:
                raise ResultsError(f"{self.path.parent} holds a partial run of another set-up ({', '.join(diff)} "
                                   "differ); run without --resume to start again, or choose another -o")
            return int(have["chunk"])
        if resume and not meta.exists():
            raise ResultsError(f"{self.path.parent} holds no partial run to resume; run without --resume")
        if self.path.exists():
            for f in self.path.iterdir():
                f.unlink()
        self.path.mkdir(parents=True, exist_ok=True)
        _write_atomic(meta, (json.dumps(want, indent=2) + "\n").encode())
        return chunk

    def _file(self, start: int, stop: int) -> Path:
        return self.path / f"chunk-{start:012d}-{stop:012d}.npz"

    def load(self, start: int, stop: int) -> tuple | None:
        f = self._file(start, stop)
        if not f.exists():
            return None
        with np.load(f) as z:
            parts: dict[str, dict[str, np.ndarray]] = {"in": {}, "m": {}, "ag": {}, "nav": {}}
            for key in z.files:
                kind, name = key.split(":", 1)
                parts[kind][name] = z[key]
        nav = tuple(parts["nav"][k] for k in ("nees", "nse", "nse_free")) if parts["nav"] else None
        return parts["in"], parts["m"], parts["ag"] or None, nav

    def save(self, start: int, stop: int, result: tuple) -> None:
        values, metrics, agreement, nav = result
        arrays = {f"in:{k}": v for k, v in values.items()}
        arrays.update({f"m:{k}": v for k, v in metrics.items()})
        arrays.update({f"ag:{k}": v for k, v in (agreement or {}).items()})
        if nav is not None:
            arrays.update(dict(zip(("nav:nees", "nav:nse", "nav:nse_free"), nav, strict=True)))
        f = self._file(start, stop)
        tmp = f.with_name(f".{f.name}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, f)

    def done(self) -> int:
        return len(list(self.path.glob("chunk-*.npz")))


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
