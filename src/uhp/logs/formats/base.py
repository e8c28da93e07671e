"""What a log format is to uhp: the :class:`LogFormat` a format module implements, what it is
given (:class:`ReadOptions`) and gives back (:class:`TableInfo`), and its errors.

Light on purpose (the standard library only): the registry (:mod:`uhp.logs.formats`) loads
every format module when ``uhp --help`` builds its parser, so a format loads its library
(pandas, pyarrow, npTDMS, h5py, SciPy) inside the methods that read or write.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "ChunkWriter",
    "LogFormat",
    "LogFormatError",
    "NeedsWhole",
    "ReadOptions",
    "TableInfo",
    "check_unique",
    "one_line",
]


class LogFormatError(ValueError):
    """A log cannot be read or written: unknown extension, unreadable or corrupt file, or a
    missing required column.  The message is one line and names the file and the reason."""


class NeedsWhole(Exception):
    """Chunks cannot give the whole log's answer (e.g. a column whose type changes along the
    log, for a format with one schema per file): process the log as a whole.  The message
    says why, for the user's note."""


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (the OS reason alone for an OSError)."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror  # the file name is in the caller's message already
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def check_unique(names: list[str], path: Path) -> None:
    """Refuse a column name that appears twice (pandas would rename the second and read the
    first under that name)."""
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise LogFormatError(f"{path}: column {n!r} appears more than once")
        seen.add(n)


@dataclass(frozen=True)
class ReadOptions:
    """What reading a log takes beyond its path.

    Attributes
    ----------
    formats : dict of str to dict
        Each format's own options, by format name: the map's table of that name, as
        :meth:`LogFormat.parse_options` made it (e.g. ``{"tdms": {"group": "Sensors"}}``).
    time_name : str
        The log's name of the time column ``t`` (a format that makes the time itself, as TDMS
        from waveform properties, does so when the file has no column of that name).
    """

    formats: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    time_name: str = "t"

    def of(self, fmt: LogFormat) -> Mapping[str, Any]:
        """The options of format ``fmt`` (empty when none are given)."""
        return self.formats.get(fmt.name, {})


@dataclass(frozen=True)
class TableInfo:
    """What a reader learnt about a file beyond its columns.

    Attributes
    ----------
    made_time : bool
        The reader made the time column ``t`` itself, in seconds (TDMS waveform properties):
        the map's ``t`` entries do not apply to it.
    notes : tuple of str
        Things the user should know (e.g. a cut-off last CSV row).
    """

    made_time: bool = False
    notes: tuple[str, ...] = ()


class ChunkWriter(Protocol):
    """Writes a log chunk after chunk (:meth:`LogFormat.chunk_writer`)."""

    def write(self, *parts: pd.DataFrame) -> None:
        """Append rows: the columns of ``parts`` (the same rows each) side by side.

        Raises
        ------
        NeedsWhole
            These rows cannot follow the earlier ones in this format (the file is written
            whole instead).
        """

    def close(self) -> None:
        """Finish the file (also after an error: release what is open)."""


class LogFormat(ABC):
    """A log file format: a subclass per format, one instance registered
    (:func:`uhp.logs.formats.register`).

    Readers return the file's columns as they are (names, values, order): naming and units are
    the map's business (:mod:`uhp.logs.logmap`).  The readers' errors need not be caught:
    :mod:`uhp.logs.readers` turns what a library raises into a one-line
    :class:`LogFormatError` (``FILE: cannot read as CSV: reason``); a format raises
    :class:`LogFormatError` itself for what it can say better.

    Attributes
    ----------
    name : str
        Short lower-case name (``"csv"``): messages name the format by it in upper case, and a
        map's table of that name holds the format's options.
    extensions : tuple of str
        File extensions, lower case with the dot (matched case-insensitively); help texts
        name the first.
    writable : bool
        :meth:`write` (and, when :attr:`chunked`, :meth:`chunk_writer`) are implemented.
    chunked : bool
        :meth:`read_chunks` reads bounded chunks (and :meth:`chunk_writer` writes them);
        False: the file is read (and written) whole, and ``uhp estimate`` says so.
    has_options : bool
        A map may carry the format's options in a table ``[name]`` (:meth:`parse_options`).
    """

    name: str = ""
    extensions: tuple[str, ...] = ()
    writable: bool = False
    chunked: bool = True
    has_options: bool = False

    @property
    def label(self) -> str:
        """The format's name in messages (``CSV``)."""
        return self.name.upper()

    def parse_options(self, table: Mapping[str, Any]) -> dict[str, Any]:
        """This format's options from its map table ``[name]`` (when :attr:`has_options`).

        Raises
        ------
        ValueError
            An option is invalid (one-line message; the map names itself and the table).
        """
        raise NotImplementedError(f"{self.label} takes no options")

    def info(self, path: Path, options: ReadOptions) -> TableInfo:
        """What :meth:`read_chunks` will add or should say about ``path``, read cheaply (its
        header, tail or metadata).  Default: nothing."""
        return TableInfo()

    def row_count(self, path: Path, options: ReadOptions) -> int | None:
        """Rows of the log from the file's metadata, None when it cannot tell cheaply (for a
        progress bar: errors are for the readers to raise)."""
        return None

    @abstractmethod
    def read_chunks(
        self, path: Path, rows: int | None, options: ReadOptions
    ) -> Iterator[pd.DataFrame]:
        """The file's columns as DataFrames of at most ``rows`` rows each (one table when
        None; always one when not :attr:`chunked`), in file order."""

    def read(self, path: Path, options: ReadOptions) -> pd.DataFrame:
        """The whole file's columns as one DataFrame with a default ``RangeIndex``."""
        import pandas as pd

        tables = list(self.read_chunks(path, None, options))
        return tables[0] if len(tables) == 1 else pd.concat(tables, ignore_index=True)

    def write(self, df: pd.DataFrame, path: Path) -> None:
        """Write ``df`` whole to ``path`` (its index is not written), when :attr:`writable`.

        Raises
        ------
        LogFormatError
            The frame cannot be stored in this format.
        OSError
            The file cannot be written.
        """
        raise NotImplementedError(f"{self.label} is not writable")

    def chunk_writer(self, path: Path) -> ChunkWriter:
        """A writer of ``path`` chunk after chunk, when :attr:`writable` and :attr:`chunked`."""
        raise NotImplementedError(f"{self.label} is not written in chunks")
