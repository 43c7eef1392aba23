"""The suite runs with OSCBUDGET_PORTABLE_BITS=1, set here before anything imports oscbudget
or numpy (pytest imports this file first, in every xdist worker too): the suite's stored
numbers are those of the pinned path (numpy, OpenBLAS and numba on their AVX2 kernels,
oscbudget.portable_bits), so a machine with AVX-512 gives the same bits. Subprocesses the
tests start inherit it."""

import os

os.environ["OSCBUDGET_PORTABLE_BITS"] = "1"

import oscbudget  # noqa: E402, F401 - reads it, before any test module loads numpy
