"""Files written whole or not at all: by temp file beside the target, fsync and rename, so a
reader (a resume, a CI job, a person) never sees half of one, whatever moment the writer
dies at."""

from __future__ import annotations

import os
from pathlib import Path


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write data (text as UTF-8) to path atomically; returns the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path
