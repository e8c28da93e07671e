"""Parquet (``.parquet``, ``.pq``): pyarrow, read by record batches, written by a
``ParquetWriter`` on a second thread while the next chunk is estimated.

A stored index that is not a plain range is data: read whole, it becomes leading column(s).
One file has one schema: a chunk whose column types differ from the first chunk's raises
:class:`~uhp.logs.formats.base.NeedsWhole` (the log is then written whole).
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from .base import LogFormat, LogFormatError, NeedsWhole, ReadOptions, check_unique, one_line

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["FORMAT", "WRITE_OPTIONS", "ParquetFormat"]

#: ParquetWriter options of chunked writing (``uhp estimate``, and the benchmark's I/O floor):
#: no dictionary encoding (float columns do not repeat), Snappy compression.
WRITE_OPTIONS: dict[str, object] = {"use_dictionary": False, "compression": "snappy"}


def _arrow_write_errors() -> tuple[type[Exception], ...]:
    import pyarrow as pa

    return (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError)


class _Writer:
    """Writes chunks to one Parquet file; the first chunk's column types are the schema."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.pq: object | None = None
        self.schema: object | None = None
        self.pool: ThreadPoolExecutor | None = None
        self.pending: Future | None = None

    def write(self, *parts: pd.DataFrame) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            # One conversion per part instead of one concatenated frame: the estimates' block
            # goes to pyarrow without a copy into a 39-column frame first.
            tables = [pa.Table.from_pandas(x, preserve_index=False) for x in parts]
            table = pa.Table.from_arrays(
                [c for t in tables for c in t.columns],
                names=[n for t in tables for n in t.column_names],
            )
            if self.pq is None:
                self.schema = table.schema.remove_metadata()
                self.pq = pq.ParquetWriter(self.path, self.schema, **WRITE_OPTIONS)
            table = table.cast(self.schema)
        except _arrow_write_errors() as exc:
            raise NeedsWhole("a pass-through column changes type along the log") from exc
        # Encoded and written on a second thread while the next chunk is estimated (pyarrow
        # releases the GIL); at most one chunk waits, so memory stays bounded.
        self._wait()
        if self.pool is None:
            self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="uhp-writer")
        self.pending = self.pool.submit(self.pq.write_table, table)  # type: ignore[attr-defined]

    def _wait(self) -> None:
        if self.pending is not None:
            pending, self.pending = self.pending, None
            pending.result()  # the writer's error, if any, is raised here

    def close(self) -> None:
        try:
            self._wait()
        finally:
            if self.pool is not None:
                self.pool.shutdown()
                self.pool = None
            if self.pq is not None:
                self.pq.close()  # type: ignore[attr-defined]
                self.pq = None


class ParquetFormat(LogFormat):
    """Apache Parquet through pyarrow."""

    name = "parquet"
    extensions = (".parquet", ".pq")
    writable = True

    def row_count(self, path: Path, options: ReadOptions) -> int | None:
        import pyarrow.parquet as pq

        try:
            return int(pq.ParquetFile(path).metadata.num_rows)
        except Exception:  # a corrupt file: the reader says what is wrong
            return None

    def read_chunks(
        self, path: Path, rows: int | None, options: ReadOptions
    ) -> Iterator[pd.DataFrame]:
        import pandas as pd
        import pyarrow.parquet as pq

        f = pq.ParquetFile(path)
        check_unique(f.schema_arrow.names, path)
        if rows is None:
            df = f.read().to_pandas()
            # A stored index is data, so it becomes leading column(s).
            yield df.reset_index(drop=isinstance(df.index, pd.RangeIndex))
            return
        # One row group at a time: iter_batches over the whole file keeps what it has read
        # (its memory grows some 30 MB per million rows), over one row group it does not.
        for group in range(f.num_row_groups):
            for batch in f.iter_batches(batch_size=rows, row_groups=[group]):
                yield batch.to_pandas()

    def write(self, df: pd.DataFrame, path: Path) -> None:
        try:
            df.to_parquet(path, index=False)
        except _arrow_write_errors() as exc:
            raise LogFormatError(f"{path}: cannot write as {self.label}: {one_line(exc)}") from exc

    def chunk_writer(self, path: Path) -> _Writer:
        return _Writer(path)


FORMAT = ParquetFormat()
