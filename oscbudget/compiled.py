"""numba's on-disk cache of the compiled kernels, kept true to the source.

numba caches each compiled function by the file it is written in, and takes a cached kernel
as valid while that one file is unchanged. A kernel inlines functions from other modules
(gyro.ode.hinge_acceleration into engine.ode, ins.schuler into both engines): after a change
to one of those alone (an edit, a `git pull` into an editable install), numba would load the
old kernel, with the old physics, and say nothing. So at import the package's source is
hashed, and when the hash is not the one the cache was made from, every cached kernel of the
package is deleted first; numba then compiles them afresh.

numba also keeps, per process, the helpers it compiles for its own operations (a complex
division, an integer power) and links them into every function that uses them, whatever
that function's fastmath: a helper first compiled inside a function with fastmath
"contract" (the ODE kernel had it once) carried its fused multiply-adds into the analytic
tier compiled after it. So the analytic tier's last bits depended on what had been compiled
earlier in the process: og1-turn-ode's tier agreement differed between a fresh install and
one that had run an analytic profile first. No kernel of the package sets fastmath now
(oscbudget.engine says why); `keep_fastmath_apart` gives each fastmath setting its own
helpers, so that one compiled elsewhere in the process cannot reach them.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from oscbudget.docstrings import shared

PACKAGE = Path(__file__).resolve().parent
#: the file in the package's __pycache__ that holds the hash of the source the cache was made from
MARKER = "numba-source.sha256"


@shared
def source_hash(package: Path = PACKAGE) -> str:
    """The SHA-256 of every Python file of the package, by path and content.

    {sections: package -> str: The hex digest.}
    """
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


@shared
def keep_cache_true(package: Path = PACKAGE) -> bool:
    """Delete the package's cached kernels if its source is not what they were made from.

    Where the package's folder cannot be written (an install owned by another user), numba
    keeps its cache elsewhere and nothing is done here.

    {sections: package -> bool: Whether stale kernels were deleted.}
    """
    marker = package / "__pycache__" / MARKER
    digest = source_hash(package)
    try:
        if marker.read_text() == digest:
            return False
    except OSError:
        pass
    stale = list(package.rglob("__pycache__/*.nb[ic]"))
    try:
        for p in stale:
            p.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        tmp = marker.with_name(f"{marker.name}.{os.getpid()}.tmp")
        tmp.write_text(digest)
        os.replace(tmp, marker)
    except OSError:
        return False
    return bool(stale)


def keep_fastmath_apart() -> None:
    """numba's helpers for its own operations compiled apart for each fastmath setting.

    numba's compile_subroutine caches a helper by its code and signature in a dict its
    target contexts share, so a helper compiled under one kernel's fastmath flags was linked
    into functions compiled later without them. Here a target context made for a fastmath
    setting other than its parent's gets that setting's own dict (one per setting, so
    kernels of the same setting still share their helpers). Installed once, before the
    package's kernels are compiled (oscbudget.engine installs it); idempotent.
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
