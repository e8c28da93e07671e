"""Log formats as plug-ins: one registry of :class:`~uhp.logs.formats.base.LogFormat` objects,
chosen by file extension.

Each format is one module of this package with a ``FORMAT`` object that says its extensions,
reads a file whole or in chunks, tells what it learns cheaply (:meth:`~LogFormat.info`,
:meth:`~LogFormat.row_count`), writes (where it can) and parses its own options from the map's
table of its name (TDMS: ``[tdms] group``).  Everything else (:mod:`uhp.logs.readers`,
:mod:`uhp.logs.files`, :mod:`uhp.logs.stream`, :mod:`uhp.logs.logmap`, the command line) asks
the registry and calls the object, so a new format is its module and one line: its name in
:data:`SHIPPED`, or ``register(MyFormat())`` from outside uhp (docs/logs.md).

Light on purpose (the format modules load pandas, pyarrow, npTDMS, h5py and SciPy only to read
or write): the command line names formats and catches :class:`LogFormatError` without them, so
``uhp --help`` and every argument error stay quick.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from .base import (
    ChunkWriter,
    LogFormat,
    LogFormatError,
    NeedsWhole,
    ReadOptions,
    TableInfo,
    check_unique,
    one_line,
)

__all__ = [
    "FORMATS",
    "SHIPPED",
    "WRITABLE",
    "ChunkWriter",
    "Format",
    "LogFormat",
    "LogFormatError",
    "NeedsWhole",
    "ReadOptions",
    "TableInfo",
    "check_unique",
    "extension_list",
    "format_of",
    "formats",
    "get",
    "log_format",
    "one_line",
    "register",
    "unregister",
    "writable",
    "writer_of",
]

#: The shipped formats' modules in this package (each has a ``FORMAT``), in the order the
#: messages list them.  A new shipped format: its module, and its name here.
SHIPPED: tuple[str, ...] = ("csv", "parquet", "tdms", "mat")

#: A format's name (``"csv"``), as :func:`log_format` gives it.
Format = str

_BY_NAME: dict[str, LogFormat] = {}
#: Format name by file extension (lower case), of every registered format; kept up to date
#: by :func:`register` and :func:`unregister`.
FORMATS: dict[str, str] = {}


def register(fmt: LogFormat) -> LogFormat:
    """Add ``fmt`` to the registry (after the formats already in it) and return it.

    Raises
    ------
    ValueError
        Its name or an extension is taken, or it declares what it does not implement
        (:attr:`~LogFormat.writable` without :meth:`~LogFormat.write`, ...).
    """
    cls = type(fmt)
    if not fmt.name or not fmt.extensions:
        raise ValueError(f"{cls.__name__}: a log format needs a name and extensions")
    if fmt.name in _BY_NAME:
        raise ValueError(f"a log format named {fmt.name!r} is registered already")
    for ext in fmt.extensions:
        if not ext.startswith(".") or ext != ext.lower():
            raise ValueError(f"{cls.__name__}: extension {ext!r} must be lower case with a dot")
        if ext in FORMATS:
            raise ValueError(f"{cls.__name__}: extension {ext} is {FORMATS[ext]}'s already")
    needs = [("write", fmt.writable), ("chunk_writer", fmt.writable and fmt.chunked)]
    needs.append(("parse_options", fmt.has_options))
    for method, needed in needs:
        if needed and getattr(cls, method) is getattr(LogFormat, method):
            raise ValueError(f"{cls.__name__}: declares {method} but does not implement it")
    _BY_NAME[fmt.name] = fmt
    FORMATS.update(dict.fromkeys(fmt.extensions, fmt.name))
    return fmt


def unregister(name: str) -> LogFormat:
    """Remove the format ``name`` from the registry and return it (a plug-in's tests)."""
    fmt = _BY_NAME.pop(name)
    for ext in fmt.extensions:
        del FORMATS[ext]
    return fmt


def formats() -> tuple[LogFormat, ...]:
    """The registered formats, in their order."""
    return tuple(_BY_NAME.values())


def writable() -> tuple[LogFormat, ...]:
    """The registered formats that can be written."""
    return tuple(f for f in _BY_NAME.values() if f.writable)


def get(name: str) -> LogFormat:
    """The registered format named ``name`` (KeyError when there is none)."""
    return _BY_NAME[name]


def format_of(path: str | Path) -> LogFormat:
    """The log format chosen by the extension of ``path`` (case-insensitive).

    Raises
    ------
    LogFormatError
        The extension is none of :data:`FORMATS`.
    """
    path = Path(path)
    name = FORMATS.get(path.suffix.lower())
    if name is None:
        known = ", ".join(FORMATS)
        raise LogFormatError(
            f"{path}: unknown log format {path.suffix or '(no extension)'!r} (expected {known})"
        )
    return _BY_NAME[name]


def log_format(path: str | Path) -> str:
    """The name of the log format chosen by the extension of ``path`` (see :func:`format_of`)."""
    return format_of(path).name


def writer_of(path: str | Path) -> LogFormat:
    """The format to write ``path`` in, by its extension.

    Raises
    ------
    LogFormatError
        Unknown extension, or a format that is read only (TDMS).
    """
    fmt = format_of(path)
    if not fmt.writable:
        raise LogFormatError(
            f"{path}: cannot write {fmt.label} (write {extension_list(writable=True)})"
        )
    return fmt


def extension_list(*, writable: bool = False, sep: str | None = None, every: bool = False) -> str:
    """The formats' extensions for a message or a help text.

    Parameters
    ----------
    writable : bool
        Only the formats that can be written.
    sep : str, optional
        Joins the extensions; default ``", "`` with ``" or "`` before the last.
    every : bool
        Every extension of each format (``.parquet, .pq``), not its first alone.
    """
    fmts = [f for f in _BY_NAME.values() if f.writable or not writable]
    exts = [e for f in fmts for e in (f.extensions if every else f.extensions[:1])]
    if sep is not None or len(exts) < 2:
        return (sep or ", ").join(exts)
    return f"{', '.join(exts[:-1])} or {exts[-1]}"


def __getattr__(name: str) -> object:
    # WRITABLE, the names of the writable formats (uhp 0.1's constant), computed when asked
    # so that it names the formats registered since.
    if name == "WRITABLE":
        return tuple(f.name for f in writable())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


for _module in SHIPPED:
    register(importlib.import_module(f"{__name__}.{_module}").FORMAT)
