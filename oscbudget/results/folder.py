"""A results folder: the one type that knows its files and their schema. The writer (results)
fills it, the report and the gate read it, the gate records its verdicts in it.

    OUTDIR/
      summary.json      the run's numbers (SI), what the report and the gate read
      samples.parquet   a `sample` column, input.<key path> per drawn input, then the metrics
      traces.npz        histories of the first samples, for the report's figures
      profile.yaml      the profile as it ran
      report.html, report.pdf
      .oscbudget.json   the marker: which files oscbudget wrote (files.MARKER)

Every read checks what it reads and says what is wrong with the folder (ResultsError), never
a traceback; every write goes by temp file and rename, or by a staging folder swapped in whole.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from oscbudget.errors import ResultsError
from oscbudget.results.files import CHUNKS, MARKER, mark, not_finite, owned, strangers, write_atomic

SUMMARY = "summary.json"
SAMPLES = "samples.parquet"
PROFILE = "profile.yaml"
TRACES = "traces.npz"
#: the files a run (and its report) writes
RESULT_FILES = (SUMMARY, SAMPLES, PROFILE, TRACES, "report.html", "report.pdf")
#: what every reader of summary.json relies on: top-level keys, and keys of profile
SUMMARY_KEYS = ("profile", "seed", "samples", "model", "metrics")
PROFILE_KEYS = ("name", "sha256", "source")

_BROKEN = "it is not whole (truncated, or edited); run again to rebuild the results"


class ResultsFolder:
    """The results folder at path: read what a run wrote, and write it whole."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"ResultsFolder({str(self.path)!r})"

    def file(self, name: str) -> Path:
        """The path of one of the folder's files.

        Parameters
        ----------
        name : str
            SUMMARY, SAMPLES, PROFILE, TRACES or a report's name.

        Returns
        -------
        Path
        """
        return self.path / name

    # ------------------------------------------------------------------ reading

    def holds_results(self) -> bool:
        """Whether the folder holds a run's summary.json and samples.parquet.

        Returns
        -------
        bool
        """
        return self.file(SUMMARY).is_file() and self.file(SAMPLES).is_file()

    def require(self) -> None:
        """Raise ResultsError unless the folder holds a run's results."""
        if not self.holds_results():
            raise ResultsError(f"{self.path} holds no oscbudget results ({SUMMARY} and {SAMPLES})")

    def summary(self) -> dict[str, Any]:
        """summary.json, checked for what its readers rely on (SUMMARY_KEYS, PROFILE_KEYS);
        ResultsError where it is missing, truncated, edited or holds a non-finite number.

        Returns
        -------
        dict
            The summary [SI].
        """
        path = self.file(SUMMARY)
        if not path.is_file():
            raise ResultsError(f"{self.path} holds no oscbudget results (no {SUMMARY})")
        try:
            summary = json.loads(path.read_text(), parse_constant=not_finite)
            missing = [k for k in SUMMARY_KEYS if k not in summary]
            missing += [f"profile.{k}" for k in PROFILE_KEYS if k not in summary["profile"]]
            if missing:
                raise KeyError(", ".join(missing))
            if not isinstance(summary["metrics"], dict):
                raise TypeError("metrics is not a mapping")
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            raise ResultsError(f"{path} cannot be read ({type(exc).__name__}: {exc}): {_BROKEN}") from None
        return summary

    def column_names(self) -> list[str]:
        """The columns of samples.parquet.

        Returns
        -------
        list of str
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            return list(pq.read_schema(self.file(SAMPLES)).names)
        except (OSError, pa.ArrowException) as exc:
            raise self._broken_samples(exc) from None

    def column(self, name: str) -> np.ndarray:
        """One metric's values over the samples: finite floats, else ResultsError.

        Parameters
        ----------
        name : str
            The column.

        Returns
        -------
        numpy.ndarray
            (N,) [SI].
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            v = np.asarray(pq.read_table(self.file(SAMPLES), columns=[name]).column(0).to_numpy(), dtype=float)
        except (OSError, pa.ArrowException, KeyError, ValueError) as exc:
            raise self._broken_samples(exc) from None
        bad = np.count_nonzero(~np.isfinite(v))
        if bad:
            raise ResultsError(f"{self.file(SAMPLES)}: {name} has {bad} non-finite value(s) (NaN or inf) in {v.size} "
                               "samples; such results cannot be gated: run again to rebuild them")
        return v

    def columns(self, names: list[str]) -> Any:
        """The named columns, read a column at a time (Arrow's copies of a whole frame would
        double its memory).

        Parameters
        ----------
        names : list of str
            The columns.

        Returns
        -------
        pandas.DataFrame
            [SI].
        """
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            file = pq.ParquetFile(self.file(SAMPLES))
            return pd.DataFrame({c: file.read(columns=[c]).column(0).to_numpy() for c in names}, copy=False)
        except (OSError, pa.ArrowException) as exc:
            raise self._broken_samples(exc) from None

    def _broken_samples(self, exc: Exception) -> ResultsError:
        first = str(exc).splitlines()[0] if str(exc) else ""
        return ResultsError(f"{self.file(SAMPLES)} cannot be read ({type(exc).__name__}: {first}): {_BROKEN}")

    def traces(self) -> dict[str, np.ndarray] | None:
        """The traces, read whole (the file closed), or None if the run kept none;
        ResultsError where the file is cut short or is not the run's.

        Returns
        -------
        dict or None
            Name -> array [SI].
        """
        import zipfile

        path = self.file(TRACES)
        if not path.exists():
            return None
        try:  # the file opened here, so that it is closed whatever np.load makes of it
            with open(path, "rb") as fh, np.load(fh) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise ResultsError(f"{path} cannot be read ({type(exc).__name__}): {_BROKEN}") from None

    def profile_text(self) -> str:
        """The profile as it ran ('' where the run kept none).

        Returns
        -------
        str
        """
        return self.file(PROFILE).read_text() if self.file(PROFILE).exists() else ""

    # ------------------------------------------------------------------ writing

    @property
    def real(self) -> Path:
        """The folder itself: its path with every symlink resolved. A run writes there (a
        link named by -o stays a link, its folder is swapped), and its lock and staging
        folder stand beside it."""
        return Path(os.path.realpath(self.path))

    def check_writable(self) -> None:
        """A folder oscbudget may write into: new, empty, or marked as its own (files.MARKER)
        and holding nothing it did not write; and one that can be swapped whole, not a
        mount point (its staging folder beside it would be on another filesystem). Anything
        else is refused and left as it is."""
        out = self.real
        if not out.exists():
            return
        if not out.is_dir():
            raise ResultsError(f"{self.path} exists and is not a folder; choose another -o")
        if os.stat(out).st_dev != os.stat(out.parent).st_dev:
            raise ResultsError(f"{self.path} is a mount point (another filesystem than {out.parent}): its results "
                               "cannot be swapped in whole from beside it; give a folder inside it, e.g. "
                               f"{self.path / 'results'}")
        try:  # a read-only mount, or permissions that refuse this user: found before the run, not after it
            with tempfile.TemporaryFile(dir=out):
                pass
        except OSError as exc:
            raise ResultsError(f"{self.path} cannot be written ({exc.strerror or exc}); choose another folder") from None
        if not any(out.iterdir()):
            return
        names = owned(out)
        if names is None and (out / MARKER).exists():
            raise ResultsError(f"{self.path}/{MARKER} is not oscbudget's marker (damaged or edited), so what in the "
                               "folder is oscbudget's is not known; nothing in it is touched: choose another -o")
        if names is None:
            raise ResultsError(f"{self.path} exists and is not an oscbudget results folder (it has no {MARKER}); "
                               "nothing in it is touched: choose another -o")
        foreign = strangers(out, names)
        if foreign:
            shown = ", ".join(foreign[:6]) + (f" and {len(foreign) - 6} more" if len(foreign) > 6 else "")
            raise ResultsError(f"{self.path} holds files oscbudget did not write ({shown}); they are kept: move them "
                               "out of the results folder, or choose another -o")

    @contextmanager
    def staged(self) -> Iterator[Path]:
        """A staging folder beside this one to write the results into; on leaving the block
        it is marked and swapped in whole (the old results, if any, removed after), or on an
        error removed, leaving the folder as it was.

        Yields
        ------
        Path
            The staging folder.
        """
        out = self.real
        self.check_writable()
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.parent))
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        try:
            yield stage
            mark(stage, sorted(p.name for p in stage.iterdir() if p.name != MARKER))
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(stage, 0o777 & ~umask)  # mkdtemp makes it 0700; the results folder follows the umask
            self.check_writable()  # again, just before the swap: nothing of anyone else's is replaced
            if (out / CHUNKS).is_dir():  # the run's chunks stay with its results, so it can be grown
                os.replace(out / CHUNKS, stage / CHUNKS)
            if out.exists():
                os.replace(out, old)
            os.replace(stage, out)
        except BaseException:
            _put_back(out, old, stage)
            shutil.rmtree(stage, ignore_errors=True)
            raise
        shutil.rmtree(old, ignore_errors=True)

    def claim(self, names: list[str]) -> None:
        """Add names to the folder's marker. A folder of results that lost its marker (an
        artifact upload drops dotfiles) is marked with its results' own files as well, so
        that the next run into it knows them as its own.

        Parameters
        ----------
        names : list of str
            The files oscbudget just wrote there.
        """
        if owned(self.path) is None and self.holds_results():
            self.summary()  # a summary.json oscbudget wrote, or ResultsError
            names = [*names, *(n for n in RESULT_FILES if self.file(n).exists())]
        mark(self.path, names)

    def record(self, key: str, value: Any) -> None:
        """Set one top-level entry of summary.json (the gate's verdicts), by temp file and rename.

        Parameters
        ----------
        key : str
            The entry.
        value : object
            Its JSON-able value.
        """
        summary = self.summary()
        summary[key] = value
        write_atomic(self.file(SUMMARY), json.dumps(summary, indent=2, allow_nan=False) + "\n")


def _put_back(out: Path, old: Path, stage: Path) -> None:
    """Undo a swap that failed part way: the old folder back in its place, and the run's
    chunks back in it."""
    if not out.exists() and old.is_dir():
        os.replace(old, out)
    if (stage / CHUNKS).is_dir() and out.is_dir() and not (out / CHUNKS).exists():
        os.replace(stage / CHUNKS, out / CHUNKS)
