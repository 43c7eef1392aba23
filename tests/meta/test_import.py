"""`import oscbudget` changes nothing in the user's process; OSCBUDGET_PORTABLE_BITS=1 asks for
the one instruction path the stored numbers were made on."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

OURS = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")


def _avx2() -> bool:
    if not sys.platform.startswith("linux") or platform.machine() != "x86_64":
        return False
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            text = fh.read()
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), [])
    return {"avx2", "fma"} <= set(flags)


AVX2 = pytest.mark.skipif(not _avx2(), reason="the pinned path is that of x86-64 Linux with AVX2 and FMA")


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in (*OURS, "OSCBUDGET_PORTABLE_BITS")}
    return {**env, **extra}


def _python(code: str, env: dict[str, str]) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    return json.loads(out.splitlines()[-1])


# the environment before and after importing the package, its CLI and its kernels, and whether
# numba's BaseContext was patched (oscbudget.engine.cache.keep_fastmath_apart)
IMPORTS = """
import json, os
before = dict(os.environ)
{first}
import oscbudget, oscbudget.cli, oscbudget.engine.analytic, oscbudget.engine.ode, oscbudget.montecarlo.tiers
from numba.core.base import BaseContext
after = dict(os.environ)
print(json.dumps({{"changed": {{k: [before.get(k), after.get(k)] for k in set(before) | set(after)
                               if before.get(k) != after.get(k)}},
                  "patched": getattr(BaseContext.subtarget, "_keeps_fastmath_apart", False)}}))
"""


def test_importing_the_package_changes_nothing_in_the_process():
    got = _python(IMPORTS.format(first=""), _clean_env())
    assert got == {"changed": {}, "patched": False}


@AVX2
def test_portable_bits_sets_the_four_variables_and_keeps_fastmath_apart():
    got = _python(IMPORTS.format(first=""), _clean_env(OSCBUDGET_PORTABLE_BITS="1"))
    assert got["patched"] is True
    changed = {k: after for k, (before, after) in got["changed"].items()}
    assert set(changed) == set(OURS)
    assert changed["OPENBLAS_CORETYPE"] == "Haswell"
    assert changed["NUMBA_CPU_NAME"] == "haswell" and changed["NUMBA_CPU_FEATURES"] == ""
    assert "AVX512_SPR" in changed["NPY_DISABLE_CPU_FEATURES"].split()


# what numpy and numba took from the variables: numpy's dispatch with none of the disabled
# targets on, numba's compile target
TAKEN = """
import json, os, oscbudget
from numpy._core._multiarray_umath import __cpu_features__ as f
from numba.core import config
off = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").split()
print(json.dumps([os.environ.get("OPENBLAS_CORETYPE"), bool(off) and not any(f.get(t, False) for t in off),
                  config.CPU_NAME, config.CPU_FEATURES]))
"""


@AVX2
def test_numpy_and_numba_take_the_pinned_path_and_a_users_setting_wins():
    assert _python(TAKEN, _clean_env(OSCBUDGET_PORTABLE_BITS="1")) == ["Haswell", True, "haswell", ""]
    own = _clean_env(OSCBUDGET_PORTABLE_BITS="1", OPENBLAS_CORETYPE="Prescott", NUMBA_CPU_NAME="skylake-avx512")
    assert _python(TAKEN, own) == ["Prescott", True, "skylake-avx512", None]
    assert _python(TAKEN, _clean_env()) == [None, False, None, None]  # not asked: numpy's and numba's own choice


def test_portable_bits_after_numpy_has_no_effect_on_the_environment():
    # numpy and OpenBLAS read their settings when they load: too late to ask for them
    got = _python(IMPORTS.format(first="import numpy"), _clean_env(OSCBUDGET_PORTABLE_BITS="1"))
    assert got["changed"] == {}


@AVX2
def test_this_test_process_runs_on_the_pinned_path():
    # conftest asks for it before numpy loads, in every xdist worker: the stored numbers' path
    from numba.core import config

    assert os.environ["OSCBUDGET_PORTABLE_BITS"] == "1"
    assert os.environ["OPENBLAS_CORETYPE"] == "Haswell" and config.CPU_NAME == "haswell"
