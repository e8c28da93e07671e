"""Numba's on-disk cache of uhp's kernels, keyed on every source a kernel depends on.

Numba keys a cached kernel on the source file that defines it, and on nothing else: a kernel of
``_online_kernels.py`` compiled against an older ``_kernels.py`` (another layout of the
:class:`~uhp.model.Model`, another formula it inlines, a constant it froze) is loaded unchanged
from ``__pycache__`` after an upgrade that edited only ``_kernels.py``, and returns wrong numbers
without an error.  ``pip`` does not remove Numba's ``.nbi``/``.nbc`` files when it replaces a
package, so an upgraded install meets exactly that case (seen in CI: every online estimate NaN
and flagged outside the workspace, from kernels cached by the previous version).

:func:`install` makes Numba key each kernel of a package also on a digest of the sources of
every module of that package which the kernel's module imports, transitively
(:func:`sources_digest`): editing any of them invalidates the cache.  Each module that compiles
with ``cache=True`` imports this module before its first decorator.

The hook goes through Numba's cache locators (``CacheImpl._locator_classes``, documented in
Numba's developer notes on caching); ``tests/test_jit_cache.py`` checks that every cached uhp
kernel goes through it, so a Numba release that changes the hook fails the tests instead of
serving stale kernels.
"""

from __future__ import annotations

import functools
import hashlib
import re
import warnings
from pathlib import Path

from numba.core import caching

__all__ = ["imported_files", "install", "sources_digest"]

_UHP = Path(__file__).resolve().parent
# Numba's locators that find a writable directory for a source file, in Numba's order (public
# names since Numba 0.60, underscored before).
_BASES = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")


def _module_file(package_dir: Path, dotted: str) -> Path | None:
    """The source file of module ``dotted`` under ``package_dir`` (a module or a package)."""
    base = package_dir.joinpath(*dotted.split(".")) if dotted else package_dir
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


# ``from .a import b`` / ``from .. import (b, c)`` / ``from uhp.a import b`` / ``import uhp.a``,
# at any indentation (imports inside functions count).  A regex, not ``ast``: parsing every
# module a kernel imports took 0.2-0.4 s per import of a kernel module; a match inside a string
# can only add a dependency (one more file that invalidates the cache), never lose one.
_FROM = re.compile(r"^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([^\n]*)", re.M)


@functools.cache
def imported_files(path: Path, root: Path) -> frozenset[Path]:
    """The files under ``root`` (a package directory) that the module at ``path`` imports."""
    text = path.read_text(encoding="utf-8")
    found: set[Path | None] = set()
    for dots, dotted, names in _FROM.findall(text):
        if dots:
            anchor = path.parent.joinpath(*[".."] * (len(dots) - 1))
        elif dotted.split(".")[0] == root.name:
            anchor = root.parent
        else:
            continue
        found.add(_module_file(anchor, dotted))
        names = re.sub(r"#[^\n]*", "", names).strip().strip("()")
        for name in re.findall(r"\w+(?=\s*(?:as\s+\w+\s*)?(?:,|$))", names.strip()):
            # each imported name that is a module (``from . import _kernels``)
            found.add(_module_file(anchor, f"{dotted}.{name}" if dotted else name))
    for names in _IMPORT.findall(text):
        names = re.sub(r"#[^\n]*", "", names).strip()
        for name in re.findall(r"[\w.]+(?=\s*(?:as\s+\w+\s*)?(?:,|$))", names):
            if name.split(".")[0] == root.name:
                found.add(_module_file(root.parent, name))
    return frozenset(
        f.resolve() for f in found if f is not None and f.resolve().is_relative_to(root)
    )


@functools.cache
def sources_digest(path: Path, root: Path = _UHP) -> str:
    """SHA-256 over the source of the module at ``path`` and of every module under ``root``
    that it imports, transitively (read from the files, not from ``sys.modules``).

    Parameters
    ----------
    path
        A module's source file, under ``root``.
    root
        The package directory whose modules count as dependencies (default: uhp's).

    Returns
    -------
    str
        The hex digest; it changes when any of those files changes.
    """
    root = root.resolve()
    todo, seen = [path.resolve()], set()
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo.extend(imported_files(f, root) - seen)
    h = hashlib.sha256()
    for f in sorted(seen):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


class _KeyedOnImports:
    """Mixin for a Numba cache locator: the source stamp also holds :func:`sources_digest`."""

    root: Path = _UHP
    digest: str = ""

    @classmethod
    def from_function(cls, py_func, py_file):
        path = Path(py_file).resolve()
        if not path.is_relative_to(cls.root):
            return None  # another package's function: Numba's own locators take it
        locator = super().from_function(py_func, py_file)
        if locator is not None:
            locator.digest = sources_digest(path, cls.root)
        return locator

    def get_source_stamp(self):
        return (super().get_source_stamp(), self.digest)


def _cache_impl() -> type | None:
    return getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)


@functools.cache
def install(root: Path = _UHP) -> bool:
    """Make Numba key the cached kernels of the package at ``root`` on :func:`sources_digest`.

    Idempotent.  Returns whether the hook is in place; if this Numba has no hook, warns once
    (its cache may then serve kernels compiled against older sources) and returns ``False``.
    """
    impl = _cache_impl()
    bases = [getattr(caching, n, None) or getattr(caching, "_" + n, None) for n in _BASES]
    hooks = getattr(impl, "_locator_classes", None)
    if not isinstance(hooks, list) or None in bases:
        warnings.warn(
            "uhp: this Numba's cache cannot be keyed on uhp's sources; after an upgrade, delete "
            "the .nbi/.nbc files in uhp's __pycache__ directories",
            RuntimeWarning,
            stacklevel=2,
        )
        return False
    ours = [
        type(
            f"Keyed{b.__name__.lstrip('_')}",
            (_KeyedOnImports, b),
            {"root": root.resolve(), "__module__": __name__},
        )
        for b in bases
    ]
    hooks[:0] = ours
    return True


install()
