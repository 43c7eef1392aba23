"""numba's cache is kept true to the source (oscbudget.compiled): a kernel whose inlined
callee changed in another file is compiled afresh, not loaded stale."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from oscbudget import compiled

KERNEL = """
from numba import njit
from pkg.callee import f

@njit(cache=True)
def k(x):
    return f(x)
"""
CALLEE = """
from numba import njit

@njit(cache=True, inline="always")
def f(x):
    return x + {add}
"""


def _package(root: Path, add: int, guarded: bool) -> Path:
    pkg = root / "pkg"
    pkg.mkdir(exist_ok=True)
    init = "from pathlib import Path\nfrom oscbudget.compiled import keep_cache_true\n"
    (pkg / "__init__.py").write_text(init + ("keep_cache_true(Path(__file__).parent)\n" if guarded else ""))
    (pkg / "kernel.py").write_text(KERNEL)
    (pkg / "callee.py").write_text(CALLEE.format(add=add))
    return pkg


RUN = [sys.executable, "-c", "from pkg.kernel import k; print(k(1))"]


def _env(root: Path) -> dict[str, str]:
    return {"PATH": "", "PYTHONPATH": f"{root}:{Path(compiled.__file__).parents[1]}", "NUMBA_CACHE_DIR": ""}


def _run(root: Path) -> int:
    r = subprocess.run(RUN, cwd=root, capture_output=True, text=True, check=True, env=_env(root))
    return int(r.stdout.strip())


@pytest.mark.slow
@pytest.mark.parametrize("guarded", [False, True])
def test_a_changed_callee_is_compiled_afresh_only_with_the_guard(tmp_path, guarded):
    _package(tmp_path, 1, guarded)
    assert _run(tmp_path) == 2
    assert list((tmp_path / "pkg" / "__pycache__").glob("kernel.k-*.nbi"))  # the kernel was cached
    (tmp_path / "pkg" / "callee.py").write_text(CALLEE.format(add=10))  # the kernel's own file unchanged
    # without the guard numba loads the kernel compiled with the old callee: the hazard is real
    assert _run(tmp_path) == (11 if guarded else 2)


def test_the_marker_keeps_a_true_cache_and_drops_a_stale_one(tmp_path):
    pkg = tmp_path / "p"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    cached = pkg / "__pycache__" / "a.k-3.py311.nbi"
    cached.write_bytes(b"index")
    assert compiled.keep_cache_true(pkg) is True and not cached.exists()  # no marker yet: stale
    cached.write_bytes(b"index")
    assert compiled.keep_cache_true(pkg) is False and cached.exists()  # made from this source
    (pkg / "a.py").write_text("x = 2\n")
    assert compiled.keep_cache_true(pkg) is True and not cached.exists()


def test_a_folder_that_cannot_be_written_is_left_alone(tmp_path, monkeypatch):
    pkg = tmp_path / "p"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    cached = pkg / "__pycache__" / "a.k-3.py311.nbc"
    cached.write_bytes(b"code")

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "unlink", refuse)
    assert compiled.keep_cache_true(pkg) is False  # no exception: numba then caches elsewhere
    assert cached.exists()


def test_the_hash_covers_every_module_by_path_and_content(tmp_path):
    pkg = tmp_path / "p"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "a.py").write_text("x = 1\n")
    h0 = compiled.source_hash(pkg)
    (pkg / "sub" / "a.py").rename(pkg / "a.py")
    h1 = compiled.source_hash(pkg)
    (pkg / "a.py").write_text("x = 1 \n")
    assert len({h0, h1, compiled.source_hash(pkg)}) == 3


@pytest.mark.slow
def test_two_processes_starting_at_once_after_a_change_both_get_the_new_kernel(tmp_path):
    # both see the stale marker and clear the cache; neither fails, and each runs the new code
    _package(tmp_path, 1, True)
    assert _run(tmp_path) == 2
    (tmp_path / "pkg" / "callee.py").write_text(CALLEE.format(add=10))
    procs = [subprocess.Popen(RUN, cwd=tmp_path, env=_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert [int(o.strip()) for o, _ in outs] == [11, 11]
    assert _run(tmp_path) == 11  # and the cache they left is true


# A process compiles a function with fastmath "contract" (a user's, a benchmark's probe), then
# the analytic tier's phi functions (no fastmath), each in a numba cache of its own; their bits
# and the contract flags in their LLVM code are compared with a process that compiles the
# phi functions alone (the oracle: a process where nothing else was compiled).
PHI = """
import oscbudget
{guard}
import numpy as np
from numba import njit
from oscbudget.expoly import phi_functions

@njit(fastmath={{"contract"}})
def fused(z, w):
    return z / w + z * w ** 3

if {first}:
    fused(1.0 + 2.0j, 3.0 - 1.0j)
rng = np.random.default_rng(5)
out = np.empty(34, np.complex128)
bits = []
for z in rng.normal(size=200) * 3 + 1j * rng.normal(size=200) * 3:
    phi_functions(complex(z), 33, out)
    bits.append(out.copy())
sig = phi_functions.signatures[0]
print(phi_functions.inspect_llvm(sig).count(" contract "), np.array(bits).view(np.uint64).sum(dtype=np.uint64))
"""


def _phi_process(tmp_path: Path, name: str, first: bool, guard: bool) -> tuple[int, int]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / name))
    code = PHI.format(first=first, guard="import oscbudget.engine" if guard else "")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    flags, total = out.split()
    return int(flags), int(total)


def test_a_fastmath_kernel_compiled_first_leaves_the_analytic_tiers_bits_alone(tmp_path):
    alone_flags, alone = _phi_process(tmp_path, "alone", first=False, guard=True)
    after_flags, after = _phi_process(tmp_path, "after", first=True, guard=True)
    assert alone_flags == 0 and after_flags == 0
    assert after == alone
    # numba, unguarded, links the kernel's contract helpers into the phi functions; when a
    # numba release no longer does, this fails and keep_fastmath_apart can go
    bare_flags, bare = _phi_process(tmp_path, "bare", first=True, guard=False)
    assert bare_flags > 0 and bare != alone


def test_the_guard_installs_once():
    from numba.core.base import BaseContext

    import oscbudget.engine  # noqa: F401 - installs it

    installed = BaseContext.subtarget
    compiled.keep_fastmath_apart()  # a second call (another module, a reload) wraps nothing again
    assert BaseContext.subtarget is installed and installed._keeps_fastmath_apart


def _kernels() -> dict[str, tuple[Path, str]]:
    """Every compiled function of the package: name -> (module, decorator)."""
    import ast

    found = {}
    for path in sorted(Path(compiled.__file__).parent.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                deco = " ".join(ast.unparse(d) for d in node.decorator_list)
                if "njit" in deco:
                    found[node.name] = (path, deco)
    return found


def test_no_kernel_sets_fastmath():
    # under fastmath "contract" LLVM fuses multiply-adds where the code's shape lets it, so a
    # change of shape with the same operations in the same order moves the last bits (the
    # ODE kernel's servo sums, taken in a pass of their own, did); without it they cannot move
    kernels = _kernels()
    assert "_integrate_range" in kernels and "_sample" in kernels  # the audit sees both tiers' kernels
    fast = {n: str(path) for n, (path, deco) in kernels.items() if "fastmath" in deco}
    assert not fast, fast


@pytest.mark.parametrize("module", ["oscbudget.engine.analytic", "oscbudget.engine.ode"])
def test_either_engine_alone_installs_the_guard(module):
    code = f"import {module}\nfrom numba.core.base import BaseContext\n" \
           "print(getattr(BaseContext.subtarget, '_keeps_fastmath_apart', False))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "True"
