"""CSV (``.csv``): pandas' C parser, floats read exactly, chunked; a cut-off last row is said.

Written with the shortest exact floats (pandas' ``repr``), NaN as an empty cell, ``\\n`` line
ends on every platform, so that reading back gives the same bits.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from .base import LogFormat, ReadOptions, TableInfo, check_unique

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["FORMAT", "CsvFormat", "read_options"]


def read_options() -> dict[str, str]:
    """``pandas.read_csv`` options that read floats exactly: pandas >= 3 does by default (and
    deprecates the option); older versions need the round-trip parser, since their default
    "high" converter may miss the last bit."""
    import pandas as pd

    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def _header(path: Path) -> list[str]:
    with open(path, encoding="utf-8", newline="") as f:
        return next(csv.reader([f.readline()]), [])


def _tail_note(path: Path, n_cols: int) -> tuple[str, ...]:
    """A note when the file's last line is cut off (no newline and too few fields)."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        f.seek(max(0, size - 65536))
        tail = f.read()
    if not tail or tail.endswith(b"\n"):
        return ()
    last = tail.rsplit(b"\n", 1)[-1].decode("utf-8", "replace")
    fields = next(csv.reader(io.StringIO(last)), [])
    if len(fields) >= n_cols:
        return ()
    with open(path, "rb") as f:
        rows = sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
    return (
        f"{path}: the last row (row {rows}) is truncated: {len(fields)} of {n_cols} fields, "
        "no line end (its missing cells are NaN, flagged NON_FINITE_INPUT)",
    )


class _Appender:
    """Appends chunks to a CSV file, the header with the first."""

    def __init__(self, path: Path) -> None:
        self.path, self.first = path, True

    def write(self, *parts: pd.DataFrame) -> None:
        import pandas as pd

        df = pd.concat([p.reset_index(drop=True) for p in parts], axis=1)
        df.to_csv(
            self.path, index=False, lineterminator="\n", header=self.first,
            mode="w" if self.first else "a",
        )  # fmt: skip
        self.first = False

    def close(self) -> None:
        """Nothing stays open between chunks."""


class CsvFormat(LogFormat):
    """Comma-separated values with a header row."""

    name = "csv"
    extensions = (".csv",)
    writable = True

    def info(self, path: Path, options: ReadOptions) -> TableInfo:
        return TableInfo(notes=_tail_note(path, len(_header(path))))

    def read_chunks(
        self, path: Path, rows: int | None, options: ReadOptions
    ) -> Iterator[pd.DataFrame]:
        import pandas as pd

        check_unique(_header(path), path)
        if rows is None:
            yield pd.read_csv(path, **read_options())
            return
        with pd.read_csv(path, chunksize=rows, **read_options()) as reader:
            yield from reader

    def write(self, df: pd.DataFrame, path: Path) -> None:
        df.to_csv(path, index=False, lineterminator="\n")

    def chunk_writer(self, path: Path) -> _Appender:
        return _Appender(path)


FORMAT = CsvFormat()
