"""numba's cache is kept true to the kernels' sources (oscbudget.engine.cache): a kernel whose
inlined callee changed in another file is compiled afresh, not loaded stale; an edit of a
module outside the kernels deletes nothing; only the package's own cache files go."""

from __future__ import annotations

import ast
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core import config

from oscbudget.engine import cache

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


def _subfolder(folder: Path) -> str:
    """numba's subfolder of NUMBA_CACHE_DIR for the sources in folder (numba.core.caching's
    get_suitable_cache_subpath: the folder's name and the SHA-1 of its absolute path)."""
    path = os.path.abspath(folder)
    return f"{os.path.basename(path)}_{hashlib.sha1(path.encode()).hexdigest()}"


def _index(stem: str, function: str, line: int) -> str:
    """numba's name for a function's index file: <module>.<qualname>-<line>.pyXY<abiflags>.nbi."""
    return f"{stem}.{function}-{line}.py{sys.version_info[0]}{sys.version_info[1]}{sys.abiflags}.nbi"


def _data(stem: str, function: str, line: int, n: int) -> str:
    """numba's name for a function's n-th data file (one per compiled signature)."""
    return _index(stem, function, line).removesuffix(".nbi") + f".{n}.nbc"


def _toy(root: Path, add: int, guarded: bool) -> Path:
    pkg = root / "pkg"
    pkg.mkdir(exist_ok=True)
    init = "from pathlib import Path\nfrom oscbudget.engine.cache import keep_cache_true\n"
    guard = "keep_cache_true(Path(__file__).parent, ('kernel.py', 'callee.py'))\n"
    (pkg / "__init__.py").write_text(init + (guard if guarded else ""))
    (pkg / "kernel.py").write_text(KERNEL)
    (pkg / "callee.py").write_text(CALLEE.format(add=add))
    return pkg


RUN = [sys.executable, "-c", "from pkg.kernel import k; print(k(1))"]


def _env(root: Path, cache_dir: str = "") -> dict[str, str]:
    return {"PATH": "", "PYTHONPATH": f"{root}:{cache.PACKAGE.parent}", "NUMBA_CACHE_DIR": cache_dir}


def _run(root: Path, cache_dir: str = "") -> int:
    r = subprocess.run(RUN, cwd=root, capture_output=True, text=True, check=True, env=_env(root, cache_dir))
    return int(r.stdout.strip())


@pytest.mark.slow
@pytest.mark.parametrize("guarded", [False, True])
@pytest.mark.parametrize("in_cache_dir", [False, True])
def test_a_changed_callee_is_compiled_afresh_only_with_the_guard(tmp_path, guarded, in_cache_dir):
    pkg = _toy(tmp_path, 1, guarded)
    cache_root = str(tmp_path / "cache") if in_cache_dir else ""
    assert _run(tmp_path, cache_root) == 2
    # the kernel was cached, under the names and in the folder the fake caches below use
    place = Path(cache_root, _subfolder(pkg)) if in_cache_dir else pkg / "__pycache__"
    assert (place / _index("kernel", "k", 5)).exists() and (place / _data("kernel", "k", 5, 1)).exists()
    (pkg / "callee.py").write_text(CALLEE.format(add=10))  # the kernel's own file unchanged
    # without the guard numba loads the kernel compiled with the old callee: the hazard is real
    assert _run(tmp_path, cache_root) == (11 if guarded else 2)


@pytest.mark.slow
def test_two_processes_starting_at_once_after_a_change_both_get_the_new_kernel(tmp_path):
    # both see the stale marker and clear the cache; neither fails, and each runs the new code
    _toy(tmp_path, 1, True)
    assert _run(tmp_path) == 2
    (tmp_path / "pkg" / "callee.py").write_text(CALLEE.format(add=10))
    procs = [subprocess.Popen(RUN, cwd=tmp_path, env=_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert [int(o.strip()) for o, _ in outs] == [11, 11]
    assert _run(tmp_path) == 11  # and the cache they left is true


def _copy(tmp_path: Path) -> Path:
    """The package's sources, without its caches."""
    pkg = tmp_path / "src" / "oscbudget"
    shutil.copytree(cache.PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return pkg


def _fake_caches(pkg: Path, cache_dir: Path | None) -> tuple[set[Path], set[Path]]:
    """Fake cache files, named as numba names them: (the kernel modules' own, the others).

    The others: the modules' .pyc files, a cache of a module outside the kernels and, in a
    shared NUMBA_CACHE_DIR, another project's, of a module of the same name (ode)."""
    def place(folder: Path) -> Path:
        return cache_dir / _subfolder(folder) if cache_dir else folder / "__pycache__"

    ours = set()
    for rel in ("engine/ode.py", "engine/analytic.py", "engine/gyro_ode.py", "engine/gyro_analytic.py",
                "engine/platform.py", "engine/schuler.py", "engine/expoly.py", "engine/seeding.py", "engine/vibration.py"):
        where, stem = place((pkg / rel).parent), Path(rel).stem
        ours |= {where / _index(stem, "_kernel", 12), where / _data(stem, "_kernel", 12, 1),
                 where / _data(stem, "_kernel", 12, 2), where / _index(stem, "outer.locals.inner", 40)}
    others = {pkg / "__pycache__" / "cli.cpython-311.pyc", pkg / "engine" / "__pycache__" / "ode.cpython-311.pyc",
              place(pkg / "gyro") / _index("loop", "poles", 30), place(pkg / "gyro") / _data("loop", "poles", 30, 1)}
    if cache_dir:
        other = cache_dir / _subfolder(pkg.parents[1] / "other" / "project")
        others |= {other / _index("ode", "_kernel", 12), other / _data("ode", "_kernel", 12, 1),
                   pkg / "engine" / "__pycache__" / _index("ode", "_kernel", 12)}  # numba does not look there now
    for p in ours | others:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"cache")
    return ours, others


def _left(files: set[Path]) -> set[Path]:
    return {p for p in files if p.exists()}


@pytest.mark.parametrize("in_cache_dir", [False, True])
def test_only_an_edit_of_a_kernels_source_deletes_and_only_the_packages_kernels(tmp_path, monkeypatch, in_cache_dir):
    cache_dir = tmp_path / "cache" if in_cache_dir else None
    monkeypatch.setattr(config, "CACHE_DIR", str(cache_dir) if cache_dir else "")
    pkg = _copy(tmp_path)
    ours, others = _fake_caches(pkg, cache_dir)
    assert cache.keep_cache_true(pkg) is True  # no marker yet: taken as stale
    assert _left(ours) == set() and _left(others) == others
    ours, others = _fake_caches(pkg, cache_dir)
    assert cache.keep_cache_true(pkg) is False  # made from these sources
    (pkg / "cli.py").write_text((pkg / "cli.py").read_text() + "# --help says more\n")
    (pkg / "gyro" / "loop.py").write_text((pkg / "gyro" / "loop.py").read_text() + "\n")
    assert cache.keep_cache_true(pkg) is False
    assert _left(ours) == ours and _left(others) == others
    # the kernels of engine.gyro_analytic and engine.vibration freeze its DROP
    (pkg / "gyro" / "demod.py").write_text((pkg / "gyro" / "demod.py").read_text() + "\n")
    assert cache.keep_cache_true(pkg) is True
    assert _left(ours) == set() and _left(others) == others


def test_a_folder_that_cannot_be_written_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "CACHE_DIR", "")
    pkg = _copy(tmp_path)
    ours, others = _fake_caches(pkg, None)

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "unlink", refuse)
    assert cache.keep_cache_true(pkg) is False  # no exception
    assert _left(ours) == ours


def test_the_hash_covers_the_kernels_sources_by_path_and_content(tmp_path):
    pkg = tmp_path / "p"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "a.py").write_text("x = 1\n")
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "b.py").write_text("y = 1\n")
    h0 = cache.source_hash(pkg, ["sub/a.py"])
    h1 = cache.source_hash(pkg, ["a.py"])
    (pkg / "a.py").write_text("x = 1 \n")
    h2 = cache.source_hash(pkg, ["a.py"])
    (pkg / "b.py").write_text("y = 2\n")  # not a kernel's source
    assert len({h0, h1, h2}) == 3 and cache.source_hash(pkg, ["a.py"]) == h2


def _kernel_modules() -> dict[str, tuple[list[ast.FunctionDef], set[str]]]:
    """Every module of the package with njit functions: its path relative to the package ->
    (the functions, the modules of the package whose names the functions read)."""
    found = {}
    for path in sorted(cache.PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        kernels = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
                   and any("njit" in ast.unparse(d) for d in n.decorator_list)]
        if not kernels:
            continue
        imported = {}  # a name bound at module level -> the module it comes from
        for node in tree.body:
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("oscbudget"):
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    is_module = (cache.PACKAGE.parent / full.replace(".", "/")).with_suffix(".py").exists()
                    imported[a.asname or a.name] = full if is_module else node.module
        read = {imported[n.id] for k in kernels for n in ast.walk(k) if isinstance(n, ast.Name) and n.id in imported}
        found[path.relative_to(cache.PACKAGE).as_posix()] = (kernels, read)
    return found


def _source(module: str) -> str:
    return module.removeprefix("oscbudget.").replace(".", "/") + ".py"


def test_the_guard_hashes_every_module_whose_code_the_kernels_hold():
    modules = _kernel_modules()
    assert {"engine/ode.py", "engine/analytic.py", "engine/gyro_ode.py", "engine/schuler.py"} <= set(modules)  # the audit sees them
    # every kernel module is the engine's, so the guard oscbudget.engine runs comes before any
    assert all(m.startswith("engine/") for m in modules), sorted(modules)
    needed = set(modules) | {_source(m) for _, read in modules.values() for m in read}
    assert "gyro/demod.py" in needed  # DROP, a constant frozen into engine.gyro_analytic's kernels
    assert needed == set(cache.KERNEL_SOURCES)


@pytest.mark.parametrize("module", sorted(m for m, (_, read) in _kernel_modules().items()
                                          if {_source(r) for r in read} - {m}))
def test_a_module_whose_kernels_read_another_checks_the_cache_when_imported_alone(tmp_path, module):
    # numba reads a kernel's cache at its first call: the check must come with the import. A
    # stale cache file of the module, in a cache with no marker, is gone after importing the
    # module alone (without portable bits, which import the guard with the package)
    stem = Path(module).stem
    place = tmp_path / _subfolder((cache.PACKAGE / module).parent)
    place.mkdir()
    stale = place / _index(stem, "_kernel", 12)
    stale.write_bytes(b"cache")
    name = "oscbudget." + module.removesuffix(".py").replace("/", ".")
    env = {k: v for k, v in os.environ.items() if k != "OSCBUDGET_PORTABLE_BITS"}
    subprocess.run([sys.executable, "-c", f"import {name}"], env=dict(env, NUMBA_CACHE_DIR=str(tmp_path)), check=True)
    assert not stale.exists() and (place / cache.MARKER).exists()


# A process compiles a function with fastmath "contract" (a user's, a benchmark's probe), then
# the analytic tier's phi functions (no fastmath), each in a numba cache of its own; their bits
# and the contract flags in their LLVM code are compared with a process that compiles the
# phi functions alone (the oracle: a process where nothing else was compiled).
PHI = """
import oscbudget
import numpy as np
from numba import njit
from oscbudget.engine.expoly import phi_functions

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


def _phi_process(tmp_path: Path, name: str, first: bool, portable: bool) -> tuple[int, int]:
    env = {k: v for k, v in os.environ.items() if k != "OSCBUDGET_PORTABLE_BITS"}
    env = dict(env, NUMBA_CACHE_DIR=str(tmp_path / name), **({"OSCBUDGET_PORTABLE_BITS": "1"} if portable else {}))
    code = PHI.format(first=first)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    flags, total = out.split()
    return int(flags), int(total)


def test_a_fastmath_kernel_compiled_first_leaves_the_analytic_tiers_bits_alone_under_portable_bits(tmp_path):
    alone_flags, alone = _phi_process(tmp_path, "alone", first=False, portable=True)
    after_flags, after = _phi_process(tmp_path, "after", first=True, portable=True)
    assert alone_flags == 0 and after_flags == 0
    assert after == alone
    # numba, unpatched (the default: oscbudget patches nothing), links the kernel's contract
    # helpers into the phi functions; when a numba release no longer does, this fails and
    # keep_fastmath_apart can go
    bare_flags, _ = _phi_process(tmp_path, "bare", first=True, portable=False)
    assert bare_flags > 0


def test_the_fastmath_guard_installs_once():
    from numba.core.base import BaseContext

    installed = BaseContext.subtarget  # conftest asks for portable bits: installed at import
    assert installed._keeps_fastmath_apart
    cache.keep_fastmath_apart()  # a second call wraps nothing again
    assert BaseContext.subtarget is installed


def test_no_kernel_sets_fastmath():
    # under fastmath "contract" LLVM fuses multiply-adds where the code's shape lets it, so a
    # change of shape with the same operations in the same order moves the last bits (the
    # ODE kernel's servo sums, taken in a pass of their own, did); without it they cannot move
    kernels = {k.name: (path, " ".join(ast.unparse(d) for d in k.decorator_list))
               for path, (ks, _) in _kernel_modules().items() for k in ks}
    assert "_integrate_range" in kernels and "_sample" in kernels  # the audit sees both tiers' kernels
    fast = {n: path for n, (path, deco) in kernels.items() if "fastmath" in deco}
    assert not fast, fast
