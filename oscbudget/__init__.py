"""oscbudget: Monte-Carlo error budgets for the oscillogyro in an inertial navigation system."""

import os
import sys


def _one_instruction_path() -> None:
    """The same bits on every x86-64 machine with AVX2 and FMA: OpenBLAS picks its kernels
    by the CPU (a Sapphire Rapids server sums a matrix product in another order than a
    laptop), numpy its sin, cos and exp (AVX-512 ones where it finds them) and numba compiles
    for the CPU it runs on (LLVM forms other FMAs for a Rocket Lake than for a Haswell), so a
    profile and seed gave other last bits on another machine. Asked for before numpy loads,
    all three take the AVX2 path everywhere: OpenBLAS's Haswell kernels, numpy without its
    AVX-512 targets (a run of fighter-climb is within 2 % as fast), numba's kernels compiled
    for Haswell (the kernels use 256-bit vectors either way). A user's own setting wins; where
    numpy is loaded already (a program that imported it first) nothing changes."""
    if "numpy" in sys.modules or not sys.platform.startswith("linux"):
        return
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            flags = next((line.split(":", 1)[1].split() for line in fh if line.startswith("flags")), [])
    except OSError:
        return
    if {"avx2", "fma"} <= set(flags):
        os.environ.setdefault("OPENBLAS_CORETYPE", "Haswell")
        os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", _avx512_targets())
        if "NUMBA_CPU_NAME" not in os.environ and "NUMBA_CPU_FEATURES" not in os.environ:
            # numba's kernels for Haswell, AVX2 and FMA (the features the name implies)
            os.environ["NUMBA_CPU_NAME"] = "haswell"
            os.environ["NUMBA_CPU_FEATURES"] = ""


def _avx512_targets() -> str:
    """numpy's names for its AVX-512 dispatch targets (renamed in numpy 2.4), without
    importing it."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(x) for x in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return ""
    if (major, minor) >= (2, 4):
        return "X86_V4 AVX512_ICL AVX512_SPR"
    return "AVX512F AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"


_one_instruction_path()

from oscbudget.compiled import keep_cache_true  # noqa: E402  (numpy loads here, after the setting)

__version__ = "0.1.0"

keep_cache_true()  # before any kernel is loaded from numba's cache (oscbudget.compiled)
