"""Files written whole or not at all: by temp file beside the target, fsync and rename, so a
reader (a resume, a CI job, a person) never sees half of one, whatever moment the writer
dies at."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import ClassVar, NoReturn


def not_finite(token: str) -> NoReturn:
    """json.loads' parse_constant for the files oscbudget writes, which hold no NaN or
    Infinity: one there was put there by hand.

    Parameters
    ----------
    token : str
        NaN, Infinity or -Infinity.

    Raises
    ------
    ValueError
        Always: the token is refused.
    """
    raise ValueError(f"{token} in it: a non-finite number, which oscbudget never writes")


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write data to path atomically: a temporary file beside it, then a rename.

    Parameters
    ----------
    path : str or Path
        The file.
    data : bytes or str
        Its content (text as UTF-8).

    Returns
    -------
    Path
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def write_named(path: str | Path, data: bytes | str, append: bool = False) -> Path:
    """Write data to a path the user named (--json, --junit, GITHUB_STEP_SUMMARY): whole or
    not at all where it is a file (write_atomic; with append, added to its end), to the file
    a symlink names (the link stays a link), and straight into a device or a pipe
    (/dev/stdout, /dev/null: renaming over one would replace it; a pipe nobody reads is
    refused, not waited on). A folder is refused; errors are OSErrors with their reason.

    Parameters
    ----------
    path : str or Path
        The path given.
    data : bytes or str
        Its content (text as UTF-8).
    append : bool
        Add to the end of the file instead of replacing it.

    Returns
    -------
    Path
        Where it was written.
    """
    import errno
    import stat

    raw = data.encode() if isinstance(data, str) else data
    target = Path(os.path.realpath(path))
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, "it is a folder", str(path))
    if mode is not None and not stat.S_ISREG(mode):
        flags = os.O_WRONLY | (os.O_NONBLOCK if stat.S_ISFIFO(mode) else 0)
        try:
            fd = os.open(target, flags)
        except OSError as exc:
            if exc.errno == errno.ENXIO:
                raise OSError(errno.ENXIO, "no process reads the pipe", str(path)) from None
            raise
        os.set_blocking(fd, True)
        with open(fd, "wb") as fh:
            fh.write(raw)
        return target
    if append:
        with open(target, "ab") as fh:
            fh.write(raw)
        return target
    return write_atomic(target, raw)


class FolderLock:
    """An exclusive OS lock (flock) on a results folder, for one process at a time: a second
    run into the same folder is refused instead of mixing its chunks with the first's.

    The lock file stands beside the folder, `.NAME.lock`, not inside it (the folder is swapped
    by rename, which would give a second process another file to lock), beside the folder
    itself: its path with every symlink resolved, so that two paths to one folder (a link,
    `..`) take one lock. It holds the holder's
    pid and command line, and its holder deletes it on release, while still holding it; a
    process that locked a file since deleted (it opened it before the delete) sees that the
    path no longer names its file and tries again. The OS releases the lock when the process
    ends, however it ends (the file then stays, and the next run takes it over).

    A lock taken with ``reentrant=True`` may be taken again by the same thread (a count,
    released with the last holder): `oscbudget run` holds it for the whole command, and the
    run it makes through oscbudget.api takes it again. Any other second taking, in this
    process or another, is refused.
    """

    #: the locks this process holds: lock file -> [descriptor, holders, thread, re-entrant]
    _held: ClassVar[dict[Path, list[int]]] = {}

    def __init__(self, folder: str | Path, reentrant: bool = False) -> None:
        folder = Path(os.path.realpath(folder))
        self.folder = folder
        self.path = folder.parent / f".{folder.name}.lock"
        self.reentrant = reentrant
        self._fd: int | None = None

    def holder(self, wait: float = 2.0) -> str:
        """What the lock file says of its holder.

        A holder writes its line just after it takes the lock, so a process refused in that
        instant finds the file empty (or, in principle, half written): it reads again until
        the line is whole (it ends with a newline), for at most wait seconds.

        Parameters
        ----------
        wait : float
            How long to wait for a whole line [s].

        Returns
        -------
        str
            'pid command', or '?'.
        """
        import time

        deadline = time.monotonic() + wait
        text = ""
        while True:
            try:
                text = self.path.read_text(errors="replace")
            except OSError:
                return "?"
            if text.endswith("\n") or time.monotonic() >= deadline:
                return text.strip() or "?"
            time.sleep(0.01)

    def acquire(self) -> FolderLock:
        """Take the lock; raise BlockingIOError (held by another process) or OSError.

        Returns
        -------
        FolderLock
            self.
        """
        import fcntl
        import sys
        import threading

        if self._fd is not None:
            return self
        held = FolderLock._held.get(self.path)
        if held is not None:  # this process holds it already
            if not (held[3] and held[2] == threading.get_ident()):
                raise BlockingIOError(f"{self.folder} is locked by this process")
            held[1] += 1
            self._fd = held[0]
            return self
        self.folder.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(100):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {' '.join(sys.argv)}\n".encode())
                self._fd = fd
                FolderLock._held[self.path] = [fd, 1, threading.get_ident(), self.reentrant]
                return self
            os.close(fd)  # the file was deleted by its last holder after this process opened it
        raise OSError(f"could not take the lock {self.path}")

    def release(self) -> None:
        """Release the lock and remove its file (while still holding it, so that no
        second holder loses its file).
        """
        if self._fd is None:
            return
        self._fd = None
        held = FolderLock._held.get(self.path)
        if held is None:
            return
        held[1] -= 1
        if held[1] > 0:  # another holder in this process keeps it
            return
        del FolderLock._held[self.path]
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(held[0])  # closing the descriptor releases the flock

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


#: the marker of a folder oscbudget writes results into: the names it wrote there
MARKER = ".oscbudget.json"
#: the run's finished chunks (oscbudget.montecarlo.chunks), kept beside its results
CHUNKS = ".chunks"


def owned(folder: str | Path) -> set[str] | None:
    """The names oscbudget wrote in folder, from its marker (a folder is ours only if
    it says so).

    Parameters
    ----------
    folder : str or Path
        The folder.

    Returns
    -------
    set of str or None
        None where there is no marker, or it cannot be read.
    """
    try:
        data = json.loads((Path(folder) / MARKER).read_text())
        return {str(n) for n in data["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None


def mark(folder: str | Path, names: list[str]) -> None:
    """Add names to folder's marker (written whole, write_atomic).

    Parameters
    ----------
    folder : str or Path
        The results folder.
    names : list of str
        The files oscbudget wrote there.
    """
    from oscbudget import __version__

    have = owned(folder) or set()
    write_atomic(Path(folder) / MARKER, json.dumps({"oscbudget": __version__, "files": sorted(have | set(names))},
                                                   indent=2) + "\n")


def strangers(folder: str | Path, names: set[str]) -> list[str]:
    """Entries of folder oscbudget did not write: not in names, not the marker, the chunk
    folder or what a writer that died leaves (.NAME.tmp, .report-*).

    Parameters
    ----------
    folder : str or Path
        The folder.
    names : set of str
        What the marker says oscbudget wrote.

    Returns
    -------
    list of str
    """
    out = []
    for e in Path(folder).iterdir():
        n = e.name
        if n in names or n in (MARKER, CHUNKS) or (n.startswith(".") and n.endswith(".tmp")) \
                or n.startswith(".report-"):
            continue
        out.append(n + ("/" if e.is_dir() else ""))
    return sorted(out)
