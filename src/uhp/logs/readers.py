"""Log file formats: CSV, Parquet, LabVIEW TDMS and MATLAB ``.mat``, whole or in chunks.

The readers return the file's columns as they are (names, values, order): naming and units are
the map's business (:mod:`uhp.logs.logmap`), the spec §8 checks :mod:`uhp.logs.files`'s.

* CSV (``.csv``): pandas' C parser, floats read exactly; a cut-off last row is reported.
* Parquet (``.parquet``, ``.pq``): pyarrow, read by record batches.
* TDMS (``.tdms``, npTDMS): the channels of one group (``group``, optional when the file has
  one).  When the group has no time channel, the time comes from the waveform properties:
  a column ``t`` [s] = ``wf_start_offset + i wf_increment`` (seconds since ``wf_start_time``).
  Channels of different lengths or waveform increments were logged at different rates: they
  are refused, not resampled.
* MAT (``.mat``): v5 through SciPy, v7.3 (HDF5) through h5py; one variable per column (or one
  struct whose fields are the columns), all of one length.  Read whole.

Duplicated column names are refused in every format.
"""

from __future__ import annotations

import csv
import io as _stdio
import logging
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from .formats import FORMATS, WRITABLE, LogFormatError, log_format, one_line

__all__ = [
    "FORMATS",
    "WRITABLE",
    "LogFormatError",
    "TableInfo",
    "iter_tables",
    "log_format",
    "one_line",
    "read_table",
    "row_count",
    "table_info",
    "write_mat",
]

# pandas >= 3 parses floats exactly by default (and deprecates the option); older versions
# need the round-trip parser, since their default "high" converter may miss the last bit.
CSV_READ_OPTIONS: dict[str, str] = (
    {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
)


@dataclass(frozen=True)
class TableInfo:
    """What a reader learnt about a file beyond its columns.

    Attributes
    ----------
    waveform_time : bool
        The ``t`` column was made from TDMS waveform properties (already in seconds).
    notes : tuple of str
        Things the user should know (e.g. a cut-off last CSV row).
    """

    waveform_time: bool = False
    notes: tuple[str, ...] = ()


def _check_unique(names: list[str], path: Path) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise LogFormatError(f"{path}: column {n!r} appears more than once")
        seen.add(n)


def _check_file(path: Path, fmt: str) -> None:
    # pyarrow's messages for these name only the path: say what is wrong.
    if not path.exists():
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: No such file")
    if path.is_dir():
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: Is a directory")


# ---------------------------------------------------------------------------------------------
# CSV


def _csv_header(path: Path) -> list[str]:
    with open(path, encoding="utf-8", newline="") as f:
        return next(csv.reader([f.readline()]), [])


def _csv_tail_note(path: Path, n_cols: int) -> tuple[str, ...]:
    """A note when the file's last line is cut off (no newline and too few fields)."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        f.seek(max(0, size - 65536))
        tail = f.read()
    if not tail or tail.endswith(b"\n"):
        return ()
    last = tail.rsplit(b"\n", 1)[-1].decode("utf-8", "replace")
    fields = next(csv.reader(_stdio.StringIO(last)), [])
    if len(fields) >= n_cols:
        return ()
    with open(path, "rb") as f:
        rows = sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
    return (
        f"{path}: the last row (row {rows}) is truncated: {len(fields)} of {n_cols} fields, "
        "no line end (its missing cells are NaN, flagged NON_FINITE_INPUT)",
    )


def _csv_chunks(path: Path, rows: int | None) -> Iterator[pd.DataFrame]:
    header = _csv_header(path)
    _check_unique(header, path)
    if rows is None:
        yield pd.read_csv(path, **CSV_READ_OPTIONS)
        return
    with pd.read_csv(path, chunksize=rows, **CSV_READ_OPTIONS) as reader:
        yield from reader


# ---------------------------------------------------------------------------------------------
# Parquet


def _parquet_chunks(path: Path, rows: int | None) -> Iterator[pd.DataFrame]:
    import pyarrow.parquet as pq

    f = pq.ParquetFile(path)
    _check_unique(f.schema_arrow.names, path)
    if rows is None:
        df = f.read().to_pandas()
        # A stored index is data, so it becomes leading column(s).
        yield df.reset_index(drop=isinstance(df.index, pd.RangeIndex))
        return
    # One row group at a time: iter_batches over the whole file keeps what it has read (its
    # memory grows some 30 MB per million rows), over one row group it does not.
    for group in range(f.num_row_groups):
        for batch in f.iter_batches(batch_size=rows, row_groups=[group]):
            yield batch.to_pandas()


# ---------------------------------------------------------------------------------------------
# TDMS


def _tdms_group(tdms: object, group: str | None, path: Path) -> object:
    groups = tdms.groups()  # type: ignore[attr-defined]
    names = [g.name for g in groups]
    if group is None:
        if len(groups) != 1:
            raise LogFormatError(
                f"{path}: the file has {len(groups)} groups ({', '.join(names) or 'none'}): "
                "name one in the map's [tdms] group"
            )
        return groups[0]
    if group not in names:
        raise LogFormatError(
            f"{path}: no TDMS group {group!r} (the file has {', '.join(names) or 'none'})"
        )
    return tdms[group]  # type: ignore[index]


def _tdms_layout(
    grp: object, path: Path, time_name: str, said: list[str] | None = None
) -> tuple[list, int, float | None]:
    """The group's channels, their common length, and the waveform increment when the time
    comes from the waveform properties (None when there is a time channel).  ``said``:
    npTDMS' warnings on opening (a cut-off file explains channels of different lengths)."""
    chans = list(grp.channels())  # type: ignore[attr-defined]
    if not chans:
        raise LogFormatError(f"{path}: TDMS group {grp.name!r} has no channels")  # type: ignore[attr-defined]
    lengths = {c.name: len(c) for c in chans}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}: {v}" for k, v in lengths.items())
        why = "logged at different rates, resample them to one rate first"
        if said:
            why = f"the file is cut off (npTDMS: {said[0]})"
        raise LogFormatError(f"{path}: channels have different lengths ({desc}): {why}")
    if any(c.name == time_name for c in chans):
        return chans, len(chans[0]), None
    incs = {c.name: c.properties.get("wf_increment") for c in chans}
    if any(v is None for v in incs.values()):
        missing = ", ".join(k for k, v in incs.items() if v is None)
        raise LogFormatError(
            f"{path}: no time channel {time_name!r} and no waveform timing (wf_increment) "
            f"on {missing}"
        )
    if len({float(v) for v in incs.values()}) > 1:
        desc = ", ".join(f"{k}: {float(v):g} s" for k, v in incs.items())
        raise LogFormatError(
            f"{path}: channels have different waveform increments ({desc}): logged at "
            "different rates, resample them to one rate first"
        )
    dt = float(next(iter(incs.values())))
    if not (dt > 0 and math.isfinite(dt)):
        raise LogFormatError(f"{path}: waveform increment wf_increment = {dt!r} s is not positive")
    return chans, len(chans[0]), dt


class _Collect(logging.Handler):
    """Keeps npTDMS' warnings (a cut-off last segment, ...) as notes instead of stderr noise."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.notes: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.notes.append(" ".join(record.getMessage().split()))


@contextmanager
def _nptdms_quiet() -> Iterator[_Collect]:
    # npTDMS gives each of its module loggers its own stderr handler (nptdms.log).
    from nptdms.log import log_manager

    handler = _Collect()
    loggers = list(log_manager.loggers.values())
    for log in loggers:
        log.removeHandler(log_manager.console_handler)
        log.addHandler(handler)
    try:
        yield handler
    finally:
        for log in loggers:
            log.removeHandler(handler)
            log.addHandler(log_manager.console_handler)


def _tdms_chunks(
    path: Path, rows: int | None, group: str | None, time_name: str
) -> Iterator[pd.DataFrame]:
    from nptdms import TdmsFile

    with _nptdms_quiet(), TdmsFile.open(path) as tdms:  # table_info says what it warns
        grp = _tdms_group(tdms, group, path)
        chans, n, dt = _tdms_layout(grp, path, time_name)
        start = float(chans[0].properties.get("wf_start_offset", 0.0)) if dt else 0.0
        step = n if rows is None else rows
        for a in range(0, max(n, 1), max(step, 1)):
            b = min(n, a + step)
            data: dict[str, np.ndarray] = {}
            if dt is not None:
                data["t"] = start + np.arange(a, b) * dt
            for c in chans:
                data[c.name] = np.asarray(c.read_data(a, b - a))
            yield pd.DataFrame(data)


# ---------------------------------------------------------------------------------------------
# MAT


def _mat_columns(items: dict[str, np.ndarray], path: Path) -> pd.DataFrame:
    cols: dict[str, np.ndarray] = {}
    for name, v in items.items():
        v = np.asarray(v)
        if v.ndim > 2 or (v.ndim == 2 and min(v.shape) > 1):
            raise LogFormatError(
                f"{path}: variable {name!r} has shape {v.shape}: a log needs one vector per column"
            )
        v = v.reshape(-1)
        if v.dtype == object:  # a cell array of strings
            v = np.array([x.reshape(-1)[0] if np.size(x) else "" for x in v], dtype=object)
        cols[name] = v
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}: {v}" for k, v in lengths.items())
        raise LogFormatError(
            f"{path}: variables have different lengths ({desc}): logged at different rates, "
            "resample them to one rate first"
        )
    return pd.DataFrame(cols)


def _read_mat_v5(path: Path) -> dict[str, np.ndarray]:
    import scipy.io

    data = scipy.io.loadmat(path, squeeze_me=False, struct_as_record=True)
    items = {k: v for k, v in data.items() if not k.startswith("__")}
    if len(items) == 1:
        (v,) = items.values()
        if v.dtype.names:  # one struct: its fields are the columns
            return {f: v[f].reshape(-1)[0] for f in v.dtype.names}
    return items


def _read_mat_v73(path: Path) -> dict[str, np.ndarray]:
    import h5py

    with h5py.File(path, "r") as f:
        nodes = {k: f[k] for k in f if not k.startswith("#")}
        if len(nodes) == 1 and isinstance(next(iter(nodes.values())), h5py.Group):
            nodes = dict(next(iter(nodes.values())).items())  # one struct
        return {k: np.asarray(v) for k, v in nodes.items() if isinstance(v, h5py.Dataset)}


def _read_mat(path: Path) -> pd.DataFrame:
    with open(path, "rb") as f:
        head = f.read(520)
    if head[512:520] == b"\x89HDF\r\n\x1a\n":
        items = _read_mat_v73(path)
    else:
        items = _read_mat_v5(path)
    if not items:
        raise LogFormatError(f"{path}: no variables")
    return _mat_columns(items, path)


def write_mat(df: pd.DataFrame, path: Path) -> None:
    """Write ``df`` as a MAT v5 file: one column vector per column (text as cell arrays)."""
    import scipy.io

    data = {}
    for name in df.columns:
        col = df[name]
        data[str(name)] = (
            col.to_numpy(dtype=float, na_value=np.nan)
            if pd.api.types.is_numeric_dtype(col.dtype) and not pd.api.types.is_bool_dtype(col)
            else col.astype(str).to_numpy(dtype=object)
        )
    scipy.io.savemat(path, data, oned_as="column", do_compression=False)


# ---------------------------------------------------------------------------------------------
# the public face


def iter_tables(
    path: str | Path,
    rows: int | None = None,
    *,
    tdms_group: str | None = None,
    time_name: str = "t",
) -> Iterator[pd.DataFrame]:
    """The file's columns as DataFrames of at most ``rows`` rows each (one when None).

    Parameters
    ----------
    path : str or Path
        A log of a format of :data:`FORMATS` (MAT files are always one table).
    rows : int, optional
        Rows per table (the last may have fewer).
    tdms_group : str, optional
        TDMS group (needed when the file has several).
    time_name : str
        The time channel's name in a TDMS group; without one, ``t`` [s] is made from the
        waveform properties.

    Raises
    ------
    LogFormatError
        Unknown extension, unreadable or corrupt file, duplicated column names, channels
        logged at different rates.
    """
    path = Path(path)
    fmt = log_format(path)
    _check_file(path, fmt)
    try:
        if fmt == "csv":
            yield from _csv_chunks(path, rows)
        elif fmt == "parquet":
            yield from _parquet_chunks(path, rows)
        elif fmt == "tdms":
            yield from _tdms_chunks(path, rows, tdms_group, time_name)
        else:
            yield _read_mat(path)
    except LogFormatError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError, pa.ArrowException) as exc:
        # The parsers' own errors (pandas' ParserError, a bad encoding, pyarrow's
        # ArrowInvalid, npTDMS' and SciPy's ValueErrors on a corrupt file).
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: {one_line(exc)}") from exc
    except Exception as exc:  # h5py and npTDMS raise bare Exceptions on some corrupt files
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: {one_line(exc)}") from exc


def table_info(
    path: str | Path, *, tdms_group: str | None = None, time_name: str = "t"
) -> TableInfo:
    """What :func:`iter_tables` will add or should say about ``path`` (waveform time, a cut-off
    last CSV row), read cheaply from the file's header and tail."""
    path = Path(path)
    fmt = log_format(path)
    _check_file(path, fmt)
    try:
        if fmt == "csv":
            return TableInfo(notes=_csv_tail_note(path, len(_csv_header(path))))
        if fmt == "tdms":
            from nptdms import TdmsFile

            with _nptdms_quiet() as said, TdmsFile.open(path) as tdms:
                grp = _tdms_group(tdms, tdms_group, path)
                wf = _tdms_layout(grp, path, time_name, said.notes)[2] is not None
            notes = tuple(f"{path}: npTDMS: {n}" for n in said.notes)
            return TableInfo(waveform_time=wf, notes=notes)
    except LogFormatError:
        raise
    except Exception as exc:  # as in iter_tables: corrupt files raise what their library likes
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: {one_line(exc)}") from exc
    return TableInfo()


def row_count(path: str | Path, *, tdms_group: str | None = None) -> int | None:
    """Rows of a Parquet or TDMS log from its metadata (None for CSV and MAT, or when the
    file cannot tell)."""
    path = Path(path)
    fmt = log_format(path)
    try:
        if fmt == "parquet":
            import pyarrow.parquet as pq

            return int(pq.ParquetFile(path).metadata.num_rows)
        if fmt == "tdms":
            from nptdms import TdmsFile

            with _nptdms_quiet(), TdmsFile.open(path) as tdms:
                chans = list(_tdms_group(tdms, tdms_group, path).channels())  # type: ignore[attr-defined]
                return len(chans[0]) if chans else 0
    except Exception:
        return None
    return None


def read_table(
    path: str | Path, *, tdms_group: str | None = None, time_name: str = "t"
) -> pd.DataFrame:
    """The whole file's columns as one DataFrame (see :func:`iter_tables`)."""
    tables = list(iter_tables(path, None, tdms_group=tdms_group, time_name=time_name))
    return tables[0] if len(tables) == 1 else pd.concat(tables, ignore_index=True)
