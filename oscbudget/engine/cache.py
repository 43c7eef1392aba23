"""numba's on-disk cache of the package's kernels, kept true to their sources.

numba caches each compiled function by the file it is written in, and takes a cached kernel
as valid while that one file is unchanged. A kernel inlines functions and freezes constants
from other modules (engine.gyro_ode.hinge_acceleration into engine.ode, engine.schuler into
both tiers' engines, gyro.demod.DROP into engine.gyro_analytic and engine.vibration): after a change to one of those
alone (an edit, a `git pull` into an editable install), numba would load the old kernel,
with the old physics, and say nothing. So the sources of the modules whose code ends up in
kernels (KERNEL_SOURCES, not every file: an edit of the CLI costs no recompile) are hashed,
and where the hash is not the one the cache was made from, the cached kernels of those
modules are deleted; numba then compiles them afresh.

The guard, `keep_cache_true`, runs when oscbudget.engine, the package that holds every
kernel module, is imported: before any of its modules is, and so before any kernel is first
called (numba reads its cache at a kernel's first call). It looks where numba
keeps the cache (`cache_dir`: under NUMBA_CACHE_DIR when that is set, else the
``__pycache__`` beside each source, else numba's user-wide cache) and deletes there only the
index (.nbi) and data (.nbc) files numba names after these modules: never another project's
cache in a shared NUMBA_CACHE_DIR.

numba also keeps, per process, the helpers it compiles for its own operations (a complex
division, an integer power) and links them into every function that uses them, whatever
that function's fastmath: a helper first compiled inside a function with fastmath
"contract" carried its fused multiply-adds into the analytic tier compiled after it, so the
tier's last bits depended on what the process had compiled first (and the kernel so compiled
went into the cache). No kernel of the package sets fastmath (oscbudget.engine says why), and
nothing in the CLI's process compiles a fastmath function, so a run of the CLI never meets
this; a library user's own fastmath code can. `keep_fastmath_apart` gives each fastmath
setting its own helpers; since it patches a class of numba's for the whole process, it is
installed only when the user asks for portable bits (oscbudget.portable_bits).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

#: the package's folder, as numba sees its files (absolute, links not resolved)
PACKAGE = Path(os.path.abspath(__file__)).parent.parent
#: the modules whose code ends up in compiled kernels, relative to the package: those that
#: define njit functions (all in engine/) and those whose names the kernels read (gyro/demod:
#: DROP)
KERNEL_SOURCES = (
    "engine/analytic.py",
    "engine/expoly.py",
    "engine/gyro_analytic.py",
    "engine/gyro_ode.py",
    "engine/ode.py",
    "engine/platform.py",
    "engine/schuler.py",
    "engine/seeding.py",
    "engine/vibration.py",
    "gyro/demod.py",
)
#: the file, in each folder of the cache, that holds the hash of the sources it was made from
MARKER = "numba-source.sha256"


def source_hash(package: Path = PACKAGE, sources: Sequence[str] = KERNEL_SOURCES) -> str:
    """The SHA-256 of the kernels' sources, by path and content.

    Parameters
    ----------
    package : Path
        The package's folder.
    sources : sequence of str
        The sources, relative to it.

    Returns
    -------
    str
        The hex digest.
    """
    h = hashlib.sha256()
    for rel in sorted(sources):
        h.update(rel.encode())
        h.update(b"\0")
        h.update((package / rel).read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def cache_dir(source: Path) -> Path | None:
    """The folder numba keeps the cached kernels of one source file in.

    numba's locators in their order (numba.core.caching): NUMBA_CACHE_DIR (numba's
    config.CACHE_DIR) joined with the source's folder's name and the SHA-1 of its path; else
    the ``__pycache__`` beside the source, where it can be made and written; else the same
    subfolder of numba's user-wide cache. A NUMBA_CACHE_LOCATOR_CLASSES of the user's own is
    not followed.

    Parameters
    ----------
    source : Path
        The module's file.

    Returns
    -------
    Path or None
        None where numba can write no cache for it.
    """
    from numba.core import config
    from numba.misc.appdirs import AppDirs

    folder = os.path.dirname(os.path.abspath(source))
    subpath = f"{os.path.basename(folder)}_{hashlib.sha1(folder.encode()).hexdigest()}"
    root = config.CACHE_DIR  # type: ignore[attr-defined]  # numba sets its config at import
    if root:
        return Path(root, subpath)
    for place in (Path(folder, "__pycache__"), Path(AppDirs(appname="numba", appauthor=False).user_cache_dir, subpath)):
        try:
            place.mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=place).close()
        except OSError:
            continue
        return place
    return None


def keep_cache_true(package: Path = PACKAGE, sources: Sequence[str] = KERNEL_SOURCES) -> bool:
    """Delete the cached kernels of the sources where they are not what the cache was made
    from.

    In each folder of the cache (one per source folder), a marker holds the hash of the
    sources (`source_hash`); where it differs or is missing, numba's files of these modules
    there (``<module>.<function>-<line>.pyXY.nbi`` and ``....<n>.nbc``) are deleted and the
    marker is written. Where a folder cannot be written, it is left alone.

    Parameters
    ----------
    package : Path
        The package's folder.
    sources : sequence of str
        The modules whose code ends up in kernels, relative to it.

    Returns
    -------
    bool
        Whether cached kernels were deleted.
    """
    digest = source_hash(package, sources)
    places: dict[Path, list[str]] = {}
    for rel in sources:
        place = cache_dir(package / rel)
        if place is not None:
            places.setdefault(place, []).append(Path(rel).stem)
    deleted = False
    for place, stems in places.items():
        marker = place / MARKER
        try:
            if marker.read_text() == digest:
                continue
        except OSError:
            pass
        try:
            for stem in stems:
                for p in place.glob(f"{stem}.*.nb[ic]"):
                    p.unlink(missing_ok=True)
                    deleted = True
            tmp = marker.with_name(f"{marker.name}.{os.getpid()}.tmp")
            tmp.write_text(digest)
            os.replace(tmp, marker)
        except OSError:
            continue
    return deleted


def keep_fastmath_apart() -> None:
    """numba's helpers for its own operations compiled apart for each fastmath setting.

    numba's compile_subroutine caches a helper by its code and signature in a dict its
    target contexts share, so a helper compiled under one function's fastmath flags was
    linked into functions compiled later without them. Here a target context made for a
    fastmath setting other than its parent's gets that setting's own dict (one per setting,
    so kernels of the same setting still share their helpers). It patches numba's
    BaseContext for the whole process, so it is installed only under OSCBUDGET_PORTABLE_BITS
    (oscbudget.portable_bits), before anything is compiled; idempotent.
    """
    from numba.core.base import BaseContext

    if getattr(BaseContext.subtarget, "_keeps_fastmath_apart", False):
        return
    plain = BaseContext.subtarget
    apart: dict[tuple[int, frozenset[str]], tuple[dict, dict]] = {}

    def flags(ctx: BaseContext) -> frozenset[str]:
        return frozenset(getattr(ctx.fastmath, "flags", ()))  # False, or numba's FastMathOptions

    def subtarget(self: BaseContext, **kws: object) -> BaseContext:
        obj = plain(self, **kws)
        if flags(obj) != flags(self) and obj.cached_internal_func is self.cached_internal_func:
            key = (id(self.cached_internal_func), flags(obj))
            # the parent's dict is held beside its own so its id is not reused
            obj.cached_internal_func = apart.setdefault(key, (self.cached_internal_func, {}))[1]
        return obj

    subtarget._keeps_fastmath_apart = True  # type: ignore[attr-defined]
    BaseContext.subtarget = subtarget  # type: ignore[method-assign]
