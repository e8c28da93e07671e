"""Estimating a log file of any length in bounded memory (``uhp estimate``).

The file is read in chunks by its format (:mod:`uhp.logs.formats`: pyarrow record batches,
pandas' chunked CSV reader, TDMS channel ranges), each chunk converted to SI
(:mod:`uhp.logs.logmap`), estimated by :func:`uhp.logs.files.estimate_frame` over the chunk with
an overlap of :func:`overlap_rows` samples (at least a full differentiator window) on each side,
and written at once by the output's format (pyarrow's ``ParquetWriter``, CSV appended).  The
kinematic estimates are per sample; the offline, zero-phase differentiator's output at a row
depends only on the run around it within one window, so with that overlap the chunked output
equals the whole log's (tested to ``1e-12 (1 + |x|)``).  The sample period is taken from the
log's first window and checked in every later one.

Processed in memory as a whole instead, with a note that says why: input or output of a format
that is not chunked (``.mat``), the causal paths (``--causal``, ``--force momentum``,
``--velocity tracking``, whose filters carry state along the log), the online estimator
(``--online``, the same), a log that goes back in time (it is estimated in time order), and
rows the output's format cannot append (:class:`~uhp.logs.formats.NeedsWhole`: a pass-through
column whose type changes along a CSV, as Parquet needs one schema).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from ..estimators.differentiator import Differentiator, sample_period
from ..estimators.uncertainty import UNCERTAINTY_COLUMNS, ParameterCovariance, tolerance_covariance
from ..model.flags import Flag, flag_counts
from ..model.params import Params
from . import files as uhp_io
from .formats import ChunkWriter, LogFormat, LogFormatError, NeedsWhole, format_of, writer_of
from .formats.parquet import WRITE_OPTIONS
from .logmap import Converter, LogMap, check_plausible
from .readers import iter_tables, read_table, row_count, table_info

__all__ = ["CHUNK_ROWS", "PARQUET_OPTIONS", "EstimateRun", "estimate_file", "overlap_rows"]

#: Rows read per chunk (some 30 MB of estimates; the peak RSS stays near 0.5-1 GiB).
CHUNK_ROWS = 131_072
#: ParquetWriter options of ``uhp estimate`` (and of the benchmark's I/O floor): no
#: dictionary encoding (float columns do not repeat), Snappy compression (the Parquet
#: format's :data:`uhp.logs.formats.parquet.WRITE_OPTIONS`).
PARQUET_OPTIONS: dict[str, object] = WRITE_OPTIONS


@dataclass
class EstimateRun:
    """What :func:`estimate_file` did: rows, flags, notes for the user."""

    rows: int = 0
    counts: dict[Flag, int] = field(default_factory=lambda: dict.fromkeys(Flag, 0))
    coerced: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    chunked: bool = True
    flagged: int = 0  #: rows with any flag

    def add(self, flags: np.ndarray) -> None:
        """Count the flags of rows just written."""
        for f, n in flag_counts(flags).items():
            self.counts[f] += n
        self.flagged += int(np.count_nonzero(flags))
        self.rows += flags.size


def overlap_rows(dt: float) -> int:
    """Rows of context on each side of a chunk: twice the offline differentiator's window at
    sample period ``dt`` [s] (a full window suffices; the second is margin for a period a
    little shorter later in the log)."""
    return 2 * Differentiator().samples(dt) + 2


@dataclass
class _Options:
    p: Params
    force: Literal["inverse-dynamics", "momentum"] | None
    causal: bool
    gain: float
    velocity: Literal["savgol", "tracking"]
    gap_tolerance: float
    online: bool = False
    uncertainty: bool | ParameterCovariance = False

    def estimate(self, si: pd.DataFrame) -> pd.DataFrame:
        if self.online:
            return uhp_io.estimate_frame_online(
                self.p, si, force=self.force or "momentum", gain=self.gain,
                gap_tolerance=self.gap_tolerance,
            )  # fmt: skip
        return uhp_io.estimate_frame(
            self.p, si, force=self.force, causal=self.causal, gain=self.gain,
            velocity=self.velocity, gap_tolerance=self.gap_tolerance,
            uncertainty=self.uncertainty,
        )  # fmt: skip


def _base(raw: pd.DataFrame, si: pd.DataFrame, conv: Converter) -> pd.DataFrame:
    """The input columns written out: as read (a map), or the coerced spec log (no map);
    columns with an estimate's name are left out (the new estimate replaces them)."""
    base = si if conv.logmap.is_identity() else raw
    return base.drop(columns=_replaced(base))


def _replaced(df: pd.DataFrame) -> list[str]:
    # (the rates are the online estimator's outputs: names reserved like the estimates')
    out = (*uhp_io.ESTIMATE_COLUMNS, *uhp_io.RATE_COLUMNS, *UNCERTAINTY_COLUMNS)
    return [c for c in df.columns if c in out]


def _replaced_note(df: pd.DataFrame) -> list[str]:
    names = _replaced(df)
    if not names:
        return []
    return [f"replaced existing column(s) {', '.join(map(str, names))} with new estimates"]


def _check_window(t: np.ndarray, dt0: float | None, tol: float, row: int, src: str) -> float:
    """The window's sample period, refused when it differs from the log's first."""
    finite = t[np.isfinite(t)]
    if np.any(np.diff(finite) < 0):
        raise NeedsWhole(f"{src} goes back in time near row {row}")
    try:
        dt = sample_period(t)
    except ValueError:
        return dt0 if dt0 is not None else np.nan
    if dt0 is not None and np.isfinite(dt0) and abs(dt - dt0) > tol * dt0:
        raise LogFormatError(
            f"{src}: rows from {row}: sample period {dt:.6g} s, the log started at "
            f"{dt0:.6g} s (more than --gap-tolerance {tol:g} apart): the rate changed, "
            "resample the log to one rate"
        )
    return dt


class _Stream:
    """The chunk pipeline of :func:`estimate_file` (one pass over the file)."""

    def __init__(self, opts: _Options, conv: Converter, writer: ChunkWriter, src: str) -> None:
        self.opts, self.conv, self.writer, self.src = opts, conv, writer, src
        self.raw: pd.DataFrame | None = None  # buffered rows (raw and SI), from row `start`
        self.si: pd.DataFrame | None = None
        self.start = 0  # global row of the buffer's first row
        self.done = 0  # global row of the next row to write
        self.dt0: float | None = None
        self.W = 0
        self.run = EstimateRun()

    def feed(self, raw: pd.DataFrame) -> None:
        if self.raw is None:
            tname = self.conv.logmap.name("t")
            if tname in raw.columns:
                self.conv = self.conv.anchored(uhp_io.time_values(raw[tname]))
        si = uhp_io.apply_map(raw, self.conv, self.src)
        for k, v in si.attrs.get("coerced", {}).items():
            self.run.coerced[k] = self.run.coerced.get(k, 0) + v
        if self.raw is None:
            check_plausible(si, self.opts.p, self.conv.logmap, self.src)
            self.run.notes += _replaced_note(si if self.conv.logmap.is_identity() else raw)
            self.raw, self.si = raw, si
        else:
            self.raw = pd.concat([self.raw, raw], ignore_index=True)
            self.si = pd.concat([self.si, si], ignore_index=True)
        if self.dt0 is None:
            t = self.si["t"].to_numpy(float)
            try:
                self.dt0 = sample_period(t)
                self.W = overlap_rows(self.dt0)
            except ValueError:
                pass
        if self.dt0 is not None:
            self._emit(final=False)

    def _emit(self, final: bool) -> None:
        end = self.start + len(self.si)
        stop = end if final else end - self.W
        if stop <= self.done:
            return
        a, b = max(self.start, self.done - self.W), min(end, stop + self.W)
        win = self.si.iloc[a - self.start : b - self.start].reset_index(drop=True)
        t = win["t"].to_numpy(float)
        _check_window(t, self.dt0, self.opts.gap_tolerance, a, self.src)
        est = self.opts.estimate(win).iloc[self.done - a : stop - a]
        core = slice(self.done - self.start, stop - self.start)
        base = _base(self.raw.iloc[core], self.si.iloc[core], self.conv)
        self.writer.write(base, est)
        self.run.add(est["flag"].to_numpy())
        self.done = stop
        keep = max(0, self.done - self.W - self.start)
        self.raw = self.raw.iloc[keep:].reset_index(drop=True)
        self.si = self.si.iloc[keep:].reset_index(drop=True)
        self.start += keep

    def finish(self) -> EstimateRun:
        if self.si is None:
            raise LogFormatError(f"{self.src}: the log has no rows")
        self._emit(final=True)
        if self.run.rows == 0:  # a header without rows: an output without rows, all columns
            est = self.opts.estimate(self.si)
            self.writer.write(_base(self.raw, self.si, self.conv), est)
        return self.run


def _in_memory(path: Path, out: Path, opts: _Options, conv: Converter, src: str) -> EstimateRun:
    raw = read_table(path, conv.logmap.read_options())
    tname = conv.logmap.name("t")
    if tname in raw.columns:
        conv = conv.anchored(uhp_io.time_values(raw[tname]))
    si = uhp_io.apply_map(raw, conv, src)
    check_plausible(si, opts.p, conv.logmap, src)
    frame = pd.concat([_base(raw, si, conv), opts.estimate(si)], axis=1)
    uhp_io.write_log(frame, out)
    run = EstimateRun(chunked=False, coerced=dict(si.attrs.get("coerced", {})))
    run.notes += _replaced_note(si if conv.logmap.is_identity() else raw)
    run.add(frame["flag"].to_numpy())
    return run


def estimate_file(
    p: Params,
    path: str | Path,
    out: str | Path,
    *,
    logmap: LogMap | None = None,
    force: Literal["inverse-dynamics", "momentum"] | None = "inverse-dynamics",
    causal: bool = False,
    gain: float = uhp_io.MOMENTUM_GAIN,
    velocity: Literal["savgol", "tracking"] = "savgol",
    gap_tolerance: float = uhp_io.GAP_TOLERANCE,
    online: bool = False,
    uncertainty: bool | ParameterCovariance = False,
    chunk_rows: int = CHUNK_ROWS,
    progress: Callable[[int, int], None] | None = None,
) -> EstimateRun:
    """Estimate the log file ``path`` and write it with the estimates to ``out``.

    The output has the log's columns as they were (a map) or the spec log with coerced
    required columns (no map), then :data:`uhp.logs.files.ESTIMATE_COLUMNS` in SI, same rows, same
    order: the same as :func:`uhp.logs.files.estimate_log` on the whole log (``online``: the columns
    of :func:`uhp.logs.files.estimate_log_online`, the log row by row through the online estimator).
    Processed in chunks of
    ``chunk_rows`` when it can be (see the module docstring), else in memory (``notes`` says
    why).  ``uncertainty``: also the standard uncertainties after the estimates (see
    :func:`uhp.logs.files.estimate_frame`; each row's depends only on its differentiator window, so
    the chunks' equal the whole log's too).

    Raises
    ------
    LogFormatError, MapError
        Unreadable log, missing columns, implausible units, a sample period that changes.
    """
    path, out = Path(path), Path(out)
    if online and uncertainty is not False:
        raise LogFormatError(f"{path}: the online estimator gives no uncertainty (batch only)")
    if uncertainty is True:  # the tolerances around p, computed once for every chunk
        uncertainty = tolerance_covariance(p)
    opts = _Options(p, force, causal, gain, velocity, gap_tolerance, online, uncertainty)
    conv = Converter(logmap or LogMap(), p)
    info = table_info(path, conv.logmap.read_options())
    if info.made_time:
        conv = Converter(uhp_io.without_time(conv.logmap), p)
    fout = writer_of(out)
    why = _whole_reason(format_of(path), fout, opts)
    run: EstimateRun | None = None
    if why is None:
        try:
            run = _chunked(path, fout.chunk_writer(out), opts, conv, chunk_rows, progress)
        except NeedsWhole as exc:
            why = str(exc)
    if run is None:
        run = _in_memory(path, out, opts, conv, str(path))
        run.notes.append(f"processed in memory as a whole: {why}")
    run.notes[:0] = list(info.notes)
    return run


def _whole_reason(fin: LogFormat, fout: LogFormat, opts: _Options) -> str | None:
    for fmt in (fin, fout):
        if not fmt.chunked:
            how = "read and written" if fmt.writable else "read"
            return f"{fmt.extensions[0]} files are {how} whole"
    if opts.online:
        return "the online estimator takes the log row by row, its state along the whole log"
    if opts.force is not None and (
        opts.causal or opts.force == "momentum" or opts.velocity == "tracking"
    ):
        return "the causal estimators carry their filters' state along the log"
    return None


def _chunked(
    path: Path,
    writer: ChunkWriter,
    opts: _Options,
    conv: Converter,
    rows: int,
    progress: Callable[[int, int], None] | None,
) -> EstimateRun:
    stream = _Stream(opts, conv, writer, str(path))
    options = conv.logmap.read_options()
    total = row_count(path, options)
    try:
        for raw in iter_tables(path, rows, options):
            stream.feed(raw)
            if progress is not None and total:
                progress(min(stream.done, total), total)
        run = stream.finish()
    finally:
        writer.close()
    if progress is not None and total:
        progress(total, total)
    return run
