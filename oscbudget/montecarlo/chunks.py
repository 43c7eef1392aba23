"""Where a run's finished chunks live until its results are written: on disk, so a run that
is killed can be resumed without recomputing them, or in memory for a run made through the
Python API.

A chunk's results are its per-sample columns, by kind: "in" (the drawn inputs), "m" (the
metrics), "ag" (the tiers' agreement, ODE runs), "nav" (the filter's per-sample
consistency sums, aided runs), "sa" (the Saltelli design's rows' metrics,
budget.saltelli_column) and "cep" (each radial metric's error at each CEP epoch,
radial_column, for CEP(t)). A run never holds more than one chunk of them at a time;
columns are read back one at a time (`column`) and whole chunks in order (`load`).

ChunkStore writes each chunk to OUTDIR/.chunks/ as it finishes (files.write_atomic), so a chunk file is either whole or absent whatever moment the run dies at. run.json
there names the run (profile sha256, seed, samples, tier, design, output step, chunk size,
oscbudget version, chunk file format); a resume continues only a run of the same name, and
grows it when asked for more samples. The folder stays beside a finished run's results
(folder.ResultsFolder.staged carries it over), so that run can be grown later: a sample's
results depend on its index alone, so the chunks of samples 0 .. M - 1 and new ones from M
on give what one run of N samples gives, bit for bit.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from oscbudget import __version__
from oscbudget.config.schema import MissionProfile
from oscbudget.errors import ResultsError
from oscbudget.results.files import CHUNKS, mark, not_finite, owned, write_atomic

FOLDER = CHUNKS
#: the layout of a chunk file; a partial run written in another layout is not resumed
#: the chunk files' format: 3 holds each chunk's sample span, checked on load; 4 the "cep" columns
FORMAT = 4
KINDS = ("in", "m", "ag", "nav", "sa", "cep")
#: the entry of a chunk file that holds its sample span (start, stop)
SPAN = "meta:span"
#: a chunk's results: kind -> column name -> ndarray (n, ...)
Chunk = dict[str, dict[str, np.ndarray]]


def radial_column(metric: str, epoch: int) -> str:
    """The "cep" column of a radial metric's error at the epoch-th CEP epoch
    (config.metrics.radial_epochs).

    Parameters
    ----------
    metric : str
        A radial metric (config.metrics.RADIAL).
    epoch : int
        The epoch's position among the CEP epochs [-].

    Returns
    -------
    str
    """
    return f"{metric}@{epoch}"


def identity(profile: MissionProfile, chunk: int) -> dict:
    """What names a run for its chunks (a resume continues only a run of the same name).

    Parameters
    ----------
    profile : MissionProfile
        The validated profile.
    chunk : int
        Samples per chunk [-].

    Returns
    -------
    dict
        The profile's sha256, seed, samples, tier, design, output step, chunk size,
        oscbudget's version and the chunk file format.
    """
    r = profile.run
    return {"sha256": profile.sha256, "seed": r.seed, "samples": r.samples, "model": r.model, "design": r.design,
            "output_step": r.output_step, "chunk": chunk, "oscbudget_version": __version__, "format": FORMAT}


class Store(Protocol):
    """Where a run's finished chunks go (MemoryStore, or ChunkStore on disk for --resume)."""

    def begin(self, profile: MissionProfile, chunk: int, resume: bool) -> int:
        """Start (or, with resume, continue) a run; refuse to continue a run of another
        profile, seed or set-up.

        Parameters
        ----------
        profile : MissionProfile
            The run's profile.
        chunk : int
            The chunk size asked for [-].
        resume : bool
            Continue the chunks the store holds.

        Returns
        -------
        int
            The chunk size to use (a resumed run's own) [-].
        """

    def held(self) -> list[tuple[int, int]]:
        """The spans (start, stop) of the finished chunks held, in sample order.

        Returns
        -------
        list of (int, int)
            [-].
        """

    def load(self, start: int, stop: int) -> Chunk:
        """The chunk of samples start .. stop - 1.

        Parameters
        ----------
        start, stop : int
            The chunk's sample indices [-].

        Returns
        -------
        Chunk
            kind -> column -> values [SI].
        """

    def save(self, start: int, stop: int, chunk: Chunk) -> None:
        """Keep a finished chunk (on disk: whole or absent, whenever the run dies).

        Parameters
        ----------
        start, stop : int
            The chunk's sample indices [-].
        chunk : Chunk
            kind -> column -> values [SI].
        """

    def column(self, kind: str, name: str, tasks: list[tuple[int, int]]) -> np.ndarray:
        """One column over the chunks, in their order.

        Parameters
        ----------
        kind : str
            in, m, ag, nav, sa or cep.
        name : str
            The column.
        tasks : list of (int, int)
            The chunks, in sample order.

        Returns
        -------
        numpy.ndarray
            [SI].
        """


class MemoryStore:
    """The chunks of a run made through the API, held in memory."""

    def __init__(self) -> None:
        self._chunks: dict[tuple[int, int], Chunk] = {}

    def begin(self, profile: MissionProfile, chunk: int, resume: bool) -> int:
        """As `Store.begin`."""
        if not resume:
            self._chunks.clear()
        return chunk

    def held(self) -> list[tuple[int, int]]:
        """As `Store.held`."""
        return sorted(self._chunks)

    def load(self, start: int, stop: int) -> Chunk:
        """As `Store.load`."""
        return self._chunks[(start, stop)]

    def save(self, start: int, stop: int, chunk: Chunk) -> None:
        """As `Store.save`."""
        self._chunks[(start, stop)] = chunk

    def column(self, kind: str, name: str, tasks: list[tuple[int, int]]) -> np.ndarray:
        """As `Store.column`."""
        return np.concatenate([self._chunks[t][kind][name] for t in tasks])


#: chunk files a ChunkStore keeps open for reading columns (ChunkStore.column)
OPEN_FILES = 64


class ChunkStore:
    """The finished chunks of one run in outdir/.chunks. Reading a column keeps up to
    OPEN_FILES chunk files open, so that a summary, which reads every column of every chunk,
    parses each file's index once rather than once a column (an .npz holds a few hundred
    arrays); a file replaced since (another run, a resume) is opened again."""

    def __init__(self, outdir: str | Path) -> None:
        self.path = Path(outdir) / FOLDER
        #: (start, stop) -> (the file's inode, mtime and size when opened, its handle, its arrays)
        self._reading: dict[tuple[int, int], tuple[tuple[int, int, int], Any, Any]] = {}

    def begin(self, profile: MissionProfile, chunk: int, resume: bool) -> int:
        """As `Store.begin`."""
        want = identity(profile, chunk)
        meta = self.path / "run.json"
        if resume and meta.exists():
            have = self._meta(meta)
            diff = [k for k in want if k not in ("chunk", "samples") and have.get(k) != want[k]]
            if diff:
                differ = "differs" if len(diff) == 1 else "differ"
                raise ResultsError(f"{self.path.parent} holds a run of another set-up (its {', '.join(diff)} {differ}); "
                                   "run without --resume (resume=False) to start again, or choose another folder")
            if int(have["samples"]) > want["samples"]:
                raise ResultsError(f"{self.path.parent} holds a run of {have['samples']} sample"
                                   f"{'' if int(have['samples']) == 1 else 's'}; --resume finishes or "
                                   f"grows it (--samples {have['samples']} or more), it does not shrink it: its first "
                                   f"{want['samples']} samples are the first rows of samples.parquet")
            if int(have["samples"]) < want["samples"]:  # grown: samples M .. N - 1 are added to the chunks held
                write_atomic(meta, json.dumps({**have, "samples": want["samples"]}, indent=2) + "\n")
            return int(have["chunk"])
        if resume and not meta.exists():
            raise ResultsError(f"{self.path.parent} holds no partial run to resume, nor a finished run's chunks to "
                               f"grow ({FOLDER} is absent); run without --resume")
        if self.path.exists():
            for f in self.path.iterdir():
                f.unlink()
        self.path.mkdir(parents=True, exist_ok=True)
        if owned(self.path.parent) is None:  # the folder is oscbudget's from its first chunk on
            mark(self.path.parent, [])
        write_atomic(meta, json.dumps(want, indent=2) + "\n")
        return chunk

    def _meta(self, meta: Path) -> dict:
        """run.json, whole: a ResultsError where it is cut short, edited or not a run's
        (its samples and chunk whole numbers a run can have)."""
        from oscbudget.config.fields import MAX_SAMPLES

        def counts(key: str, value: object) -> int:
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SAMPLES:
                raise ValueError(f"{key} is {value!r}, not a count from 1 to {MAX_SAMPLES}")
            return value

        try:
            have = json.loads(meta.read_text(), parse_constant=not_finite)
            if not isinstance(have, dict):
                raise ValueError("not a mapping")
            counts("samples", have["samples"]), counts("chunk", have["chunk"])
            return have
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            raise ResultsError(f"{meta} cannot be read ({type(exc).__name__}: {exc}): it is not the run's own record "
                               "(cut short or edited), so its chunks cannot be trusted; run without --resume to "
                               "start again") from None

    def samples(self) -> int | None:
        """The samples of the run the store holds (finished or not; None: no run).

        Returns
        -------
        int or None
            [-].
        """
        meta = self.path / "run.json"
        try:
            return int(json.loads(meta.read_text())["samples"])
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def _file(self, start: int, stop: int) -> Path:
        return self.path / f"chunk-{start:012d}-{stop:012d}.npz"

    def held(self) -> list[tuple[int, int]]:
        """As `Store.held`."""
        spans = []
        for f in self.path.glob("chunk-*-*.npz"):
            _, a, b = f.stem.split("-")
            spans.append((int(a), int(b)))
        return sorted(spans)

    def load(self, start: int, stop: int) -> Chunk:
        """As `Store.load`."""
        parts: Chunk = {k: {} for k in KINDS}
        with self._open(start, stop) as z:
            span = tuple(int(x) for x in z[SPAN]) if SPAN in z.files else None
            for key in z.files:
                if key != SPAN:
                    kind, name = key.split(":", 1)
                    parts[kind][name] = z[key]
        rows = {len(v) for kind in ("in", "m", "ag", "sa", "cep") for v in parts[kind].values()}
        if span != (start, stop) or rows - {stop - start}:
            raise ResultsError(f"the chunk file {self._file(start, stop)} holds samples {span} in {sorted(rows)} "
                               f"rows where its name says {start} .. {stop - 1}: it was renamed or copied; delete it "
                               "and run the same command with --resume to compute its samples again")
        return parts

    @contextmanager
    def _open(self, start: int, stop: int) -> Iterator[Any]:
        """A chunk file's arrays; a damaged file (cut short, overwritten) is a ResultsError
        that names it and says how to have it computed again."""
        path = self._file(start, stop)
        try:  # the file opened here, so it is closed whatever np.load makes of it
            with open(path, "rb") as fh, np.load(fh) as z:
                yield z
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise ResultsError(f"the chunk file {path} is damaged ({type(exc).__name__}: {exc}); delete it and run "
                               "the same command with --resume to compute its samples again") from None

    def save(self, start: int, stop: int, chunk: Chunk) -> None:
        """As `Store.save`."""
        arrays = {f"{kind}:{name}": v for kind, cols in chunk.items() for name, v in cols.items()}
        arrays[SPAN] = np.array([start, stop], dtype=np.int64)
        buf = io.BytesIO()
        try:
            np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
        except ValueError as exc:  # Ctrl-C inside zipfile's write: its close then masks the interrupt
            if isinstance(exc.__context__, KeyboardInterrupt):
                raise exc.__context__ from None
            raise
        write_atomic(self._file(start, stop), buf.getvalue())

    def column(self, kind: str, name: str, tasks: list[tuple[int, int]]) -> np.ndarray:
        """As `Store.column`."""
        parts = []
        for t in tasks:
            path = self._file(*t)
            try:
                parts.append(self._reader(t)[f"{kind}:{name}"])
            except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
                self._forget(t)
                raise ResultsError(f"the chunk file {path} is damaged ({type(exc).__name__}: {exc}); delete it and "
                                   "run the same command with --resume to compute its samples again") from None
        return np.concatenate(parts)

    def _reader(self, task: tuple[int, int]) -> Any:
        """The chunk file's arrays, kept open (OPEN_FILES, the oldest closed first) while the
        file on disk is the one opened."""
        st = self._file(*task).stat()
        key = (st.st_ino, st.st_mtime_ns, st.st_size)
        held = self._reading.get(task)
        if held is not None and held[0] == key:
            return held[2]
        self._forget(task)
        if len(self._reading) >= OPEN_FILES:
            self._forget(next(iter(self._reading)))
        fh = open(self._file(*task), "rb")  # noqa: SIM115  (kept open across calls; closed by _forget)
        try:
            z = np.load(fh)
        except BaseException:
            fh.close()
            raise
        self._reading[task] = (key, fh, z)
        return z

    def _forget(self, task: tuple[int, int]) -> None:
        """Close a chunk file kept open for reading, if it is."""
        held = self._reading.pop(task, None)
        if held is not None:
            held[2].close()
            held[1].close()

    def close(self) -> None:
        """Close the chunk files kept open for reading columns."""
        for task in list(self._reading):
            self._forget(task)

    def __del__(self) -> None:
        self.close()

    def done(self) -> int:
        """How many finished chunks the store holds.

        Returns
        -------
        int
            [-].
        """
        return len(list(self.path.glob("chunk-*.npz")))
