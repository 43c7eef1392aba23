"""What this process may still allocate: the least of the machine's available memory, its
own limits (ulimit -v and -d: RLIMIT_AS and RLIMIT_DATA, less what it maps already) and its
cgroup's (v2 memory.max, v1 memory.limit_in_bytes, less their usage). Blocks of samples are
sized from it, and a run that could not fit is refused before it starts."""

from __future__ import annotations

import os
from pathlib import Path

#: where the OS says nothing [bytes]
UNKNOWN = 1e18


def available() -> float:
    """The memory this process may still allocate [bytes]: the least of what the machine,
    the process's resource limits and its cgroup allow, each less what is in use.

    Returns
    -------
    float
        [bytes]; UNKNOWN where no source says.
    """
    return min(_machine(), _rlimits(), _cgroup())


def _kib(path: str, field: str) -> float | None:
    """A 'Field:  N kB' line of a /proc file, in bytes (None where there is none)."""
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(field + ":"):
                return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


def _machine() -> float:
    """MemAvailable of /proc/meminfo, else the physical memory."""
    free = _kib("/proc/meminfo", "MemAvailable")
    if free is not None:
        return free
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return UNKNOWN


def _rlimits() -> float:
    """The address-space and data limits less the process's mapped size."""
    try:
        import resource
    except ImportError:  # not on this platform
        return UNKNOWN
    mapped = _mapped()
    room = UNKNOWN
    for which in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
        soft, _ = resource.getrlimit(which)
        if soft != resource.RLIM_INFINITY:
            room = min(room, float(soft) - mapped)
    return max(room, 0.0)


def _mapped() -> float:
    """The process's virtual size (VmSize) [bytes]."""
    return _kib("/proc/self/status", "VmSize") or 0.0


def _cgroup() -> float:
    """The cgroup's memory limit less its usage (v2, else v1)."""
    for limit, usage in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                         ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            text = Path(limit).read_text().strip()
            if text == "max":
                return UNKNOWN
            cap = float(text)
            if cap >= 2.0**62:  # v1's "no limit"
                return UNKNOWN
            return max(cap - float(Path(usage).read_text().strip()), 0.0)
        except (OSError, ValueError):
            continue
    return UNKNOWN
