"""LabVIEW TDMS (``.tdms``, npTDMS; read only): the channels of one group, chunked by channel
ranges.

The group is the format's option ``group`` (a map's ``[tdms] group``), optional when the file
has one.  When the group has no time channel (the map's name of ``t``), the time comes from
the waveform properties: a column ``t`` [s] = ``wf_start_offset + i wf_increment`` (seconds
since ``wf_start_time``).  Channels of different lengths or waveform increments were logged at
different rates: they are refused, not resampled.  npTDMS' warnings (a cut-off last segment)
become notes instead of stderr noise.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .base import LogFormat, LogFormatError, ReadOptions, TableInfo

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["FORMAT", "TdmsFormat"]


def _group(tdms: object, group: str | None, path: Path) -> object:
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


def _layout(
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
def _quiet() -> Iterator[_Collect]:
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


class TdmsFormat(LogFormat):
    """LabVIEW's TDMS: one group's channels are the columns."""

    name = "tdms"
    extensions = (".tdms",)
    has_options = True

    def parse_options(self, table: Mapping[str, Any]) -> dict[str, Any]:
        """``group``: the group of the log's channels (any value, as text); other keys are
        not read."""
        return {} if "group" not in table else {"group": str(table["group"])}

    def info(self, path: Path, options: ReadOptions) -> TableInfo:
        from nptdms import TdmsFile

        with _quiet() as said, TdmsFile.open(path) as tdms:
            grp = _group(tdms, options.of(self).get("group"), path)
            made = _layout(grp, path, options.time_name, said.notes)[2] is not None
        notes = tuple(f"{path}: npTDMS: {n}" for n in said.notes)
        return TableInfo(made_time=made, notes=notes)

    def row_count(self, path: Path, options: ReadOptions) -> int | None:
        from nptdms import TdmsFile

        try:
            with _quiet(), TdmsFile.open(path) as tdms:
                chans = list(_group(tdms, options.of(self).get("group"), path).channels())  # type: ignore[attr-defined]
                return len(chans[0]) if chans else 0
        except Exception:  # a corrupt file: the reader says what is wrong
            return None

    def read_chunks(
        self, path: Path, rows: int | None, options: ReadOptions
    ) -> Iterator[pd.DataFrame]:
        import numpy as np
        import pandas as pd
        from nptdms import TdmsFile

        with _quiet(), TdmsFile.open(path) as tdms:  # info says what it warns
            grp = _group(tdms, options.of(self).get("group"), path)
            chans, n, dt = _layout(grp, path, options.time_name)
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


FORMAT = TdmsFormat()
