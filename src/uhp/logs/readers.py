"""Reading a log file of any registered format, whole or in chunks (:mod:`uhp.logs.formats`).

The readers return the file's columns as they are (names, values, order): naming and units are
the map's business (:mod:`uhp.logs.logmap`), the spec §8 checks :mod:`uhp.logs.files`'s.  The
format is chosen by the file's extension; what it does is its module's (CSV, Parquet, TDMS,
MAT: docs/logs.md).  Here are what every format shares: a missing file or a directory is named
as such, and whatever a format's library raises on a corrupt file becomes one line
``FILE: cannot read as FORMAT: reason`` (:class:`LogFormatError`).  Duplicated column names
are refused in every format.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from .formats import (
    FORMATS,
    LogFormat,
    LogFormatError,
    ReadOptions,
    TableInfo,
    format_of,
    log_format,
    one_line,
)

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "FORMATS",
    "LogFormatError",
    "ReadOptions",
    "TableInfo",
    "iter_tables",
    "log_format",
    "one_line",
    "read_table",
    "row_count",
    "table_info",
]


def _check_file(path: Path, fmt: LogFormat) -> None:
    # pyarrow's messages for these name only the path: say what is wrong.
    if not path.exists():
        raise LogFormatError(f"{path}: cannot read as {fmt.label}: No such file")
    if path.is_dir():
        raise LogFormatError(f"{path}: cannot read as {fmt.label}: Is a directory")


@contextmanager
def _one_line(path: Path, fmt: LogFormat) -> Iterator[None]:
    """A format library's error as :class:`LogFormatError` ``FILE: cannot read as FORMAT``."""
    try:
        yield
    except LogFormatError:
        raise
    except Exception as exc:  # pandas' ParserError, a bad encoding, pyarrow's ArrowInvalid,
        # npTDMS' and SciPy's ValueErrors; h5py and npTDMS raise bare Exceptions on some files
        raise LogFormatError(f"{path}: cannot read as {fmt.label}: {one_line(exc)}") from exc


def iter_tables(
    path: str | Path, rows: int | None = None, options: ReadOptions | None = None
) -> Iterator[pd.DataFrame]:
    """The file's columns as DataFrames of at most ``rows`` rows each (one when None).

    Parameters
    ----------
    path : str or Path
        A log of a registered format (:data:`FORMATS`; a format that is not chunked, as MAT,
        gives one table).
    rows : int, optional
        Rows per table (the last may have fewer).
    options : ReadOptions, optional
        The formats' own options (the TDMS group) and the log's name of the time column.

    Raises
    ------
    LogFormatError
        Unknown extension, unreadable or corrupt file, duplicated column names, channels
        logged at different rates.
    """
    path = Path(path)
    fmt = format_of(path)
    _check_file(path, fmt)
    with _one_line(path, fmt):
        yield from fmt.read_chunks(path, rows, options or ReadOptions())


def table_info(path: str | Path, options: ReadOptions | None = None) -> TableInfo:
    """What :func:`iter_tables` will add or should say about ``path`` (a time column it makes,
    a cut-off last CSV row), read cheaply from the file's header, tail or metadata."""
    path = Path(path)
    fmt = format_of(path)
    _check_file(path, fmt)
    with _one_line(path, fmt):
        return fmt.info(path, options or ReadOptions())


def row_count(path: str | Path, options: ReadOptions | None = None) -> int | None:
    """Rows of the log from its metadata (Parquet, TDMS); None when the format or the file
    cannot tell (CSV, MAT, a corrupt file or an unknown extension)."""
    path = Path(path)
    try:
        fmt = format_of(path)
    except LogFormatError:
        return None
    return fmt.row_count(path, options or ReadOptions())


def read_table(path: str | Path, options: ReadOptions | None = None) -> pd.DataFrame:
    """The whole file's columns as one DataFrame (see :func:`iter_tables`)."""
    path = Path(path)
    fmt = format_of(path)
    _check_file(path, fmt)
    with _one_line(path, fmt):
        return fmt.read(path, options or ReadOptions())
