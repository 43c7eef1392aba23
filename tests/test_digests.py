"""The same profile and seed give the same bits: every example profile's samples.parquet,
summary.json numbers and traces.npz, and every message of the bad-input corpus, against
digests stored before the layout was redrawn (tests/digest.py made them; rerun it only for a
change that is meant to change a number, and say so in the commit)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import digest  # noqa: E402

STORED = json.loads((Path(__file__).resolve().parent / "data" / "digests.json").read_text())


def test_every_example_profile_is_pinned():
    assert sorted(STORED["runs"]) == [p.name for p in digest.PROFILES]


@pytest.mark.slow
@pytest.mark.parametrize("profile", digest.PROFILES, ids=lambda p: p.stem)
def test_a_profile_gives_the_bits_it_gave(profile):
    assert digest.digest(profile) == STORED["runs"][profile.name]


def test_the_bad_input_corpus_gives_the_messages_it_gave():
    now = digest.bad_messages()
    assert sorted(now) == sorted(STORED["bad"])
    for name, messages in STORED["bad"].items():
        assert now[name] == messages, name


def _avx2() -> bool:
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), [])
    return {"avx2", "fma"} <= set(flags)


@pytest.mark.skipif(not _avx2(), reason="the one instruction path is that of x86-64 with AVX2 and FMA")
def test_oscbudget_asks_for_one_instruction_path_before_numpy_loads():
    # the digests above were stored on an AVX2 machine: on an AVX-512 one (OpenBLAS's
    # SkylakeX kernels, numpy's AVX-512 sin) every profile gave other last bits until this
    import os
    import subprocess

    # and on a Rocket Lake numba's kernels gave other last bits (LLVM forms other FMAs) until
    # numba too was asked for Haswell's code
    probe = ("import os, oscbudget; from numpy._core._multiarray_umath import __cpu_features__ as f; "
             "from numba.core import config; "
             "off = os.environ['NPY_DISABLE_CPU_FEATURES'].split(); "
             "print(os.environ['OPENBLAS_CORETYPE'], bool(off) and not any(f.get(t, False) for t in off), "
             "config.CPU_NAME, repr(config.CPU_FEATURES))")
    ours = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")
    env = {k: v for k, v in os.environ.items() if k not in ours}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split() == ["Haswell", "True", "haswell", "''"], out
    env["OPENBLAS_CORETYPE"] = "Prescott"  # a user's own setting wins
    env["NUMBA_CPU_NAME"] = "skylake-avx512"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split()[0] == "Prescott", out
    assert out.split()[2:] == ["skylake-avx512", "None"], out
