"""A log format outside uhp, for tests/test_log_formats.py: tab-separated values (``.tsv``).

The whole of a new format: this module and one line, ``register(FORMAT)``.  It uses only what
:mod:`uhp.logs.formats` exports, and the standard library for the file itself (no pandas
parser): a header line of names, one line per row, cells that are numbers read with Python's
correctly rounded ``float``, and the shortest exact ``repr`` on writing, so that floats round
trip to the bit.  Its one option, ``comment`` (a map's ``[tsv] comment = "#"``), skips the
lines that start with it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from uhp.logs.formats import LogFormat, LogFormatError, ReadOptions, check_unique


def _cell(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _frame(names: list[str], rows: list[list[str]], path: Path, first: int) -> pd.DataFrame:
    for k, r in enumerate(rows):
        if len(r) != len(names):
            raise LogFormatError(
                f"{path}: row {first + k + 1} has {len(r)} cells, the header {len(names)}"
            )
    cols = {}
    for j, name in enumerate(names):
        values = [_cell(r[j]) for r in rows]
        numeric = all(isinstance(v, float) for v in values)
        cols[name] = pd.Series(values, dtype=float if numeric else object)
    return pd.DataFrame(cols, columns=names)


def _lines(path: Path, comment: str | None) -> Iterator[str]:
    with open(path, encoding="utf-8") as f:
        for line in f:
            if comment and line.startswith(comment):
                continue
            yield line.rstrip("\n")


def _text(v: object) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    text = str(v)
    if "\t" in text or "\n" in text:
        raise ValueError(f"a cell holds a tab or a line end: {text!r}")
    return text


class _Appender:
    def __init__(self, path: Path) -> None:
        self.path, self.first = path, True

    def write(self, *parts: pd.DataFrame) -> None:
        df = pd.concat([p.reset_index(drop=True) for p in parts], axis=1)
        try:
            lines = ["\t".join(_text(v) for v in row) for row in df.itertuples(index=False)]
        except ValueError as exc:
            raise LogFormatError(f"{self.path}: cannot write as TSV: {exc}") from exc
        with open(self.path, "w" if self.first else "a", encoding="utf-8") as f:
            if self.first:
                f.write("\t".join(map(str, df.columns)) + "\n")
            f.writelines(line + "\n" for line in lines)
        self.first = False

    def close(self) -> None:
        pass  # each chunk closes the file


class TsvFormat(LogFormat):
    """Tab-separated values with a header line."""

    name = "tsv"
    extensions = (".tsv",)
    writable = True
    has_options = True

    def parse_options(self, table: Mapping[str, Any]) -> dict[str, Any]:
        unknown = set(table) - {"comment"}
        if unknown:
            raise ValueError(f"unknown option(s) {', '.join(sorted(unknown))} (expected comment)")
        return dict(table)

    def row_count(self, path: Path, options: ReadOptions) -> int | None:
        return sum(1 for _ in _lines(path, options.of(self).get("comment"))) - 1

    def read_chunks(
        self, path: Path, rows: int | None, options: ReadOptions
    ) -> Iterator[pd.DataFrame]:
        lines = _lines(path, options.of(self).get("comment"))
        names = next(lines, "").split("\t")
        check_unique(names, path)
        block: list[list[str]] = []
        done = 0
        for line in lines:
            block.append(line.split("\t"))
            if rows is not None and len(block) == rows:
                yield _frame(names, block, path, done)
                done, block = done + len(block), []
        if block or done == 0:
            yield _frame(names, block, path, done)

    def write(self, df: pd.DataFrame, path: Path) -> None:
        writer = _Appender(path)
        writer.write(df)

    def chunk_writer(self, path: Path) -> _Appender:
        return _Appender(path)


FORMAT = TsvFormat()
