"""Numba's on-disk cache is keyed on every source a kernel imports (uhp._jit_cache).

The failure it prevents was seen in CI: kernels of ``_online_kernels.py`` cached by an older
install, whose ``_kernels.py`` had another Model layout, were loaded after an upgrade (Numba keys
a kernel on its own file only), and every online estimate came out NaN.
"""

from __future__ import annotations

import ast
import importlib
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core.registry import CPUDispatcher

import uhp
from uhp._jit_cache import imported_files, sources_digest
from uhp.model.kernels import Variants

KERNEL = """\
import numba
from pathlib import Path

from uhp._jit_cache import install

install(Path(__file__).parent)

from .constants import GAIN


@numba.njit(cache=True)
def f(x):
    return GAIN * x
"""


def _run(root: Path, cache_dir: Path | None) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), *sys.path])}
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    code = "from pkg.kernel import f; print(f(1.0))"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True, check=True
    )
    return done.stdout.strip()


@pytest.mark.parametrize("where", ["__pycache__", "NUMBA_CACHE_DIR"])
def test_a_cached_kernel_is_recompiled_when_a_module_it_imports_changes(tmp_path, where):
    # The kernel's own file is unchanged between the runs; only the constant it froze changes.
    # Both of Numba's locations: beside the source, and the user's cache directory.
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "kernel.py").write_text(KERNEL)
    (pkg / "constants.py").write_text("GAIN = 2.0\n")
    cache = tmp_path / "cache" if where == "NUMBA_CACHE_DIR" else None
    assert _run(tmp_path, cache) == "2.0"
    index = (cache or pkg / "__pycache__").rglob("kernel.f-*.nbi")
    assert len(list(index)) == 1  # the kernel was cached there, and only there
    (pkg / "constants.py").write_text("GAIN = 3.0\n")
    assert _run(tmp_path, cache) == "3.0"


def test_the_digest_follows_the_imports_transitively(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("from .sub.c import X\n")
    (pkg / "sub" / "c.py").write_text("X = 1\n")
    (pkg / "unrelated.py").write_text("Y = 1\n")
    before = sources_digest.__wrapped__(pkg / "a.py", pkg)
    (pkg / "unrelated.py").write_text("Y = 2\n")
    assert sources_digest.__wrapped__(pkg / "a.py", pkg) == before
    (pkg / "sub" / "c.py").write_text("X = 2\n")
    assert sources_digest.__wrapped__(pkg / "a.py", pkg) != before


def test_every_cached_uhp_kernel_is_keyed_on_its_imports():
    # Imports every module of uhp, then checks each compiled function that Numba caches on disk.
    # (Reads Numba's private ``_cache``: this is the check that a Numba release which changes
    # the hook fails here rather than serving stale kernels.)
    for info in pkgutil.walk_packages(uhp.__path__, "uhp."):
        if info.name.rpartition(".")[2] != "__main__":  # uhp.__main__, uhp.cli.__main__ run the CLI
            importlib.import_module(info.name)
    # The compiled variants of the formulas live in their tables' namespaces (kernels.exact, ...).
    spaces = {
        value.__name__: value
        for name, module in list(sys.modules.items())
        if name == "uhp" or name.startswith("uhp.")
        for value in vars(module).values()
        if isinstance(value, Variants)
    }
    namespaces = {**{n: m for n, m in sys.modules.items() if n.split(".")[0] == "uhp"}, **spaces}
    cached = {
        (name, attr): type(value._cache._impl.locator).__module__
        for name, module in namespaces.items()
        for attr, value in vars(module).items()
        if isinstance(value, CPUDispatcher) and type(value._cache).__name__ != "NullCache"
    }
    assert len(cached) > 100
    assert ("uhp.model.kernels.simd", "drive_row") in cached
    assert ("uhp.estimators.online_kernels.exact", "online_step") in cached
    assert {k: v for k, v in cached.items() if v != "uhp._jit_cache"} == {}


def _ast_imports(path, root):
    """The reference: the uhp modules that ``path`` imports, read by ``ast`` (slower)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes())):
        if isinstance(node, ast.ImportFrom) and (node.level or node.module.startswith("uhp")):
            base = path.parent.joinpath(*[".."] * (node.level - 1)) if node.level else root.parent
            dotted = node.module or ""
            names = [dotted] + [f"{dotted}.{a.name}" if dotted else a.name for a in node.names]
        elif isinstance(node, ast.Import):
            base, names = root.parent, [a.name for a in node.names]
        else:
            continue
        for n in names:
            stem = base.joinpath(*n.split(".")) if n else base
            found |= {f.resolve() for f in (stem.with_suffix(".py"), stem / "__init__.py")
                      if f.is_file() and f.resolve().is_relative_to(root)}  # fmt: skip
    return found


def test_the_import_scan_finds_what_python_s_parser_finds():
    root = Path(uhp.__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        assert set(imported_files(path.resolve(), root)) == _ast_imports(path, root), path
