"""The module paths of uhp 0.1, kept working for one release: each old path loads its new
module under the old name too, with a :class:`DeprecationWarning` that names the new path.

One finder on :data:`sys.meta_path` (installed by ``import uhp``) serves every moved module,
so there is no stub file per old path.  The table :data:`MOVED` is the whole record of the
move into the layer packages; it goes in the release after next.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings
from pathlib import Path
from types import ModuleType

__all__ = ["MOVED", "install"]

_INIT = str(Path(__file__).with_name("__init__.py"))

#: Old module path -> new module path.
MOVED: dict[str, str] = {
    "uhp.params": "uhp.model.params",
    "uhp._kernels": "uhp.model.kernels",
    "uhp.drive": "uhp.model.drive",
    "uhp.pantograph": "uhp.model.pantograph",
    "uhp.dynamics": "uhp.model.dynamics",
    "uhp.flags": "uhp.model.flags",
    "uhp.printed": "uhp.model.printed",
    "uhp.estimate": "uhp.estimators.estimate",
    "uhp.online": "uhp.estimators.online",
    "uhp._online_kernels": "uhp.estimators.online_kernels",
    "uhp.differentiator": "uhp.estimators.differentiator",
    "uhp.uncertainty": "uhp.estimators.uncertainty",
    "uhp.logformat": "uhp.logs.formats",
    "uhp.readers": "uhp.logs.readers",
    "uhp.io": "uhp.logs.files",
    "uhp.logmap": "uhp.logs.logmap",
    "uhp.stream": "uhp.logs.stream",
    "uhp.codegen": "uhp.export.codegen",
    "uhp.clib": "uhp.export.clib",
    "uhp.mjcf": "uhp.export.mjcf",
    "uhp.exercises": "uhp.experiments.exercises",
    "uhp.protocol": "uhp.experiments.protocol",
    "uhp.validation": "uhp.experiments.validation",
    "uhp.study": "uhp.experiments.study",
    "uhp.synthetic": "uhp.experiments.synthetic",
    "uhp.report": "uhp.experiments.validation_report",
    "uhp.control_report": "uhp.experiments.control_report",
    "uhp.study_report": "uhp.experiments.study_report",
}


def _warn(old: str, new: str) -> None:
    """Warn at the first frame outside this module, uhp's ``__init__`` and importlib."""
    frame, level = sys._getframe(1), 2
    while frame is not None and (
        frame.f_code.co_filename in (__file__, _INIT) or "importlib" in frame.f_code.co_filename
    ):
        if not _bootstrap(frame.f_code.co_filename):  # (warnings skips those frames itself)
            level += 1
        frame = frame.f_back
    warnings.warn(
        f"{old} is now {new}; the old path goes in the next release",
        DeprecationWarning,
        stacklevel=level,
    )


def _bootstrap(filename: str) -> bool:
    return "importlib" in filename and "_bootstrap" in filename


class _Alias(importlib.abc.Loader):
    """Loads an old path as the new module itself (one module object, two names)."""

    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        _warn(spec.name, self.new)
        return importlib.import_module(self.new)

    def exec_module(self, module: ModuleType) -> None:
        pass  # the new module is executed already; nothing runs twice


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _Alias(new))


def moved_attribute(name: str) -> ModuleType | None:
    """``uhp.<name>`` for an old module name (``uhp.io`` after ``import uhp``), else None."""
    if f"uhp.{name}" not in MOVED:
        return None
    return importlib.import_module(f"uhp.{name}")  # through the finder: it warns, once


def install() -> None:
    """Put the finder on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
