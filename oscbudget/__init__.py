"""oscbudget: Monte-Carlo error budgets for the oscillogyro in an inertial navigation system.

Importing the package changes nothing in the process: no environment variable is set and no
other library is patched. A run's last bits depend on the machine (OpenBLAS, numpy and numba
pick their kernels by the CPU) and, in a process that compiles numba functions of its own with
fastmath, on what was compiled first. Where the same bits are wanted everywhere (the test
suite's stored numbers, a result to be reproduced on another machine), set the environment
variable ``OSCBUDGET_PORTABLE_BITS=1`` before Python starts (or in ``os.environ`` before the
first ``import oscbudget``); it is read when oscbudget is imported, and has no effect when
numpy was imported before oscbudget (numpy and OpenBLAS read their settings when they load).
`portable_bits` says what it does.
"""

import os
import sys
from typing import TYPE_CHECKING

#: the environment variable that asks for the same bits on every x86-64 machine with AVX2
PORTABLE_BITS = "OSCBUDGET_PORTABLE_BITS"

__version__ = "0.1.0"


def portable_bits() -> bool:
    """Ask numpy, OpenBLAS and numba for the AVX2 path, and numba for helpers kept apart per
    fastmath setting, when ``OSCBUDGET_PORTABLE_BITS=1``.

    On an x86-64 Linux machine with AVX2 and FMA, with numpy not yet loaded, this sets (each
    unless the user set it already; the two NUMBA_CPU_ ones unless either is set):

    - ``OPENBLAS_CORETYPE=Haswell``: OpenBLAS picks its kernels by the CPU, and a Sapphire
      Rapids server sums a matrix product in another order than a laptop;
    - ``NPY_DISABLE_CPU_FEATURES`` to numpy's AVX-512 targets: numpy's sin, cos and exp are
      other ones where it finds AVX-512 (a run of fighter-climb is within 2 % as fast
      without them);
    - ``NUMBA_CPU_NAME=haswell``, ``NUMBA_CPU_FEATURES=""``: numba compiles for the CPU it
      runs on, and LLVM forms other FMAs for a Rocket Lake than for a Haswell (the kernels
      use 256-bit vectors either way).

    and installs `oscbudget.engine.cache.keep_fastmath_apart` (which imports numba), so that a
    fastmath function compiled elsewhere in the process cannot lend its fused helpers to the
    package's kernels. Without the variable nothing of this is done.

    Returns
    -------
    bool
        Whether the variable asked for it (the CPU settings are made only where they apply).
    """
    if os.environ.get(PORTABLE_BITS) != "1":
        return False
    if "numpy" not in sys.modules and sys.platform.startswith("linux") and _avx2_and_fma():
        os.environ.setdefault("OPENBLAS_CORETYPE", "Haswell")
        os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", _avx512_targets())
        if "NUMBA_CPU_NAME" not in os.environ and "NUMBA_CPU_FEATURES" not in os.environ:
            # numba's kernels for Haswell, AVX2 and FMA (the features the name implies)
            os.environ["NUMBA_CPU_NAME"] = "haswell"
            os.environ["NUMBA_CPU_FEATURES"] = ""
    from oscbudget.engine.cache import keep_fastmath_apart

    keep_fastmath_apart()
    return True


def _avx2_and_fma() -> bool:
    """Whether /proc/cpuinfo lists both AVX2 and FMA.

    Returns
    -------
    bool
        False where the file cannot be read.
    """
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            flags = next((line.split(":", 1)[1].split() for line in fh if line.startswith("flags")), [])
    except OSError:
        return False
    return {"avx2", "fma"} <= set(flags)


def _avx512_targets() -> str:
    """numpy's names for its AVX-512 dispatch targets (renamed in numpy 2.4), without
    importing it.

    Returns
    -------
    str
        The names, space-separated; empty where numpy's version cannot be read.
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(x) for x in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return ""
    if (major, minor) >= (2, 4):
        return "X86_V4 AVX512_ICL AVX512_SPR"
    return "AVX512F AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"


portable_bits()  # first, before anything below loads numpy

# The public API (oscbudget.api), loaded on first use: `oscbudget --help` does not wait for
# pint, scipy and pandas. The names are imported here for type checkers and the docs.
if TYPE_CHECKING:
    from oscbudget.api import OscBudgetWarning, Profile, Run, allocate, compare, gate, load_profile, run
    from oscbudget.errors import NumericalError, OscBudgetError, ProfileError, ResultsError, RunError
    from oscbudget.gating import LimitVerdict, Verdict
    from oscbudget.report.compare import Comparison
    from oscbudget.studies.allocate import Allocation

_PUBLIC = {
    "load_profile": "oscbudget.api", "run": "oscbudget.api", "gate": "oscbudget.api", "Run": "oscbudget.api",
    "Profile": "oscbudget.api", "OscBudgetWarning": "oscbudget.api", "compare": "oscbudget.api",
    "allocate": "oscbudget.api", "Allocation": "oscbudget.studies.allocate",
    "Comparison": "oscbudget.report.compare", "Verdict": "oscbudget.gating",
    "LimitVerdict": "oscbudget.gating", "OscBudgetError": "oscbudget.errors", "ProfileError": "oscbudget.errors",
    "ResultsError": "oscbudget.errors", "RunError": "oscbudget.errors", "NumericalError": "oscbudget.errors",
}
__all__ = ["Allocation", "Comparison", "LimitVerdict", "NumericalError", "OscBudgetError", "OscBudgetWarning", "Profile",
           "ProfileError", "ResultsError", "Run", "RunError", "Verdict", "allocate", "compare", "gate", "load_profile",
           "portable_bits", "run"]


def __getattr__(name: str) -> object:
    """The public API's names, imported when first asked for."""
    if name in _PUBLIC:
        import importlib

        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'oscbudget' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_PUBLIC])
