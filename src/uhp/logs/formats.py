"""Log formats by file extension, and the one-line error of a log that cannot be read.

Kept apart from the readers (:mod:`uhp.logs.readers`, which load pandas and pyarrow) so that the
command line can name a format and catch :class:`LogFormatError` without loading them:
``uhp --help`` and every argument error stay quick.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

__all__ = ["FORMATS", "WRITABLE", "Format", "LogFormatError", "log_format", "one_line"]

Format = Literal["csv", "parquet", "tdms", "mat"]
#: Log formats by file extension (case-insensitive).
FORMATS: dict[str, Format] = {
    ".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".tdms": "tdms", ".mat": "mat",
}  # fmt: skip
#: Formats :func:`uhp.logs.files.write_log` writes.
WRITABLE: tuple[Format, ...] = ("csv", "parquet", "mat")


class LogFormatError(ValueError):
    """A log cannot be read or written: unknown extension, unreadable or corrupt file, or a
    missing required column.  The message is one line and names the file and the reason."""


def log_format(path: str | Path) -> Format:
    """The log format chosen by the extension of ``path`` (case-insensitive).

    Raises
    ------
    LogFormatError
        The extension is none of :data:`FORMATS`.
    """
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        known = ", ".join(FORMATS)
        raise LogFormatError(
            f"{path}: unknown log format {path.suffix or '(no extension)'!r} (expected {known})"
        )
    return fmt


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (the OS reason alone for an OSError)."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror  # the file name is in the caller's message already
    text = " ".join(str(exc).split())
    return text or type(exc).__name__
