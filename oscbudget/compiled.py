"""numba's on-disk cache of the compiled kernels, kept true to the source.

numba caches each compiled function by the file it is written in, and takes a cached kernel
as valid while that one file is unchanged. A kernel inlines functions from other modules
(gyro.ode.hinge_acceleration into engine.ode, ins.schuler into both engines): after a change
to one of those alone (an edit, a `git pull` into an editable install), numba would load the
old kernel, with the old physics, and say nothing. So at import the package's source is
hashed, and when the hash is not the one the cache was made from, every cached kernel of the
package is deleted first; numba then compiles them afresh.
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
