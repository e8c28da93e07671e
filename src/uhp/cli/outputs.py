"""Outputs that are never half-written, and verbs that end in one line when interrupted.

Every verb that writes declares its output at its start (:func:`output_file`,
:func:`output_dir`), then writes it under a hidden temporary name beside the target, in the
same directory and with the same extension (``.OUT.partial-<pid>.parquet``; a directory
``.DIR.partial-<pid>``), inside ``with output as tmp:``.  Only when the block ends without an
error or a signal is the temporary renamed onto the target (:func:`os.replace`, atomic on one
file system; a directory that exists already gets each new file renamed into it, the files it
has of its own are kept); otherwise the temporary is removed and a file already at the target
is left as it was.

:func:`handle_signals`, around a verb (:func:`uhp.cli.main`), turns SIGINT and SIGTERM into
:class:`Interrupted` in the main thread.  Whatever exception then ends the verb, it is the
interruption: a Python signal handler's exception that lands while compiled code runs
(a Numba kernel's dispatcher, pyarrow, pandas) can surface as a ``SystemError`` ("returned a
result with an exception set", the interruption its cause) or as the library's own error
(pyarrow's ``OSError`` from a writer closed mid-row-group), or be swallowed by a destructor.
:func:`interruption` gives the one line (``interrupted: OUT not written``) and the exit status,
128 + the signal's number (130 SIGINT, 143 SIGTERM).  Nothing is renamed onto a target after a
signal, even one whose exception a library swallowed.

Light on purpose (the standard library only): :mod:`uhp.cli.common` imports it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import stat
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType, TracebackType
from typing import TypeVar

__all__ = [
    "SIGNALS",
    "Interrupted",
    "Output",
    "bar_open",
    "handle_signals",
    "interruption",
    "output_dir",
    "output_file",
    "real_names",
    "signalled",
]

T = TypeVar("T")

#: The signals that end a verb with one line: Ctrl-C, and a service manager's or ``kill``'s stop.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (raised in the main thread by :func:`handle_signals`).

    A :class:`KeyboardInterrupt`, so that what stops cleanly on Ctrl-C (the study's loop over
    its Dask tasks, which cancels them) does the same on SIGTERM.

    Attributes
    ----------
    signum : int
        The signal's number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    def __reduce__(self) -> tuple[type, tuple[int]]:
        return type(self), (self.signum,)


class _State:
    """What :func:`handle_signals` saw in this run of a verb."""

    def __init__(self) -> None:
        self.signum: int | None = None  #: the first signal received
        self.deferred = 0  #: depth of the sections that a signal must not break (:func:`_calm`)
        self.pending = False  #: a signal arrived in such a section
        self.outputs: list[Output] = []  #: every output declared, in order
        self.line_open = False  #: a progress bar waits for the end of its line (stderr)
        self.reported = False  #: :func:`interruption` has printed its line


_STATE = _State()


def _handler(signum: int, frame: FrameType | None) -> None:
    if _STATE.signum is None:
        _STATE.signum = signum
    if _STATE.deferred:
        _STATE.pending = True
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def _calm(raise_pending: bool = True) -> Iterator[None]:
    """A section that a signal does not break (a rename, a clean-up): its signal is raised at
    the end of the section (``raise_pending``), or only recorded."""
    _STATE.deferred += 1
    try:
        yield
    finally:
        _STATE.deferred -= 1
    if not _STATE.deferred and _STATE.pending:
        _STATE.pending = False
        if raise_pending:
            raise Interrupted(_STATE.signum or signal.SIGINT)


def _discard_unwritten() -> None:
    for out in _STATE.outputs:
        if not out.written:
            out._discard()


def _unraisable(previous):
    """A ``sys.unraisablehook`` that keeps quiet about an :class:`Interrupted` a destructor or
    callback swallowed, and raises the signal again so that it lands in the verb's code."""

    def hook(info) -> None:
        if isinstance(info.exc_value, Interrupted):
            signal.raise_signal(info.exc_value.signum)
            return
        previous(info)

    return hook


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` meanwhile (in the main thread; a signal
    ignored at the start, as in a ``nohup`` or a shell's background job, stays ignored).

    On exit every temporary an output left is removed (a signal meanwhile raises
    :class:`Interrupted` after that), and the handlers are restored.
    """
    global _STATE
    _STATE = _State()
    previous: dict[int, object] = {}
    hook = sys.unraisablehook
    if threading.current_thread() is threading.main_thread():
        for sig in SIGNALS:
            old = signal.getsignal(sig)
            if old is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, _handler)
        sys.unraisablehook = _unraisable(hook)
    try:
        yield
    finally:
        try:
            with _calm():  # also after a verb that returned: a temporary a bug left goes
                _discard_unwritten()
        finally:
            for sig, old in previous.items():
                signal.signal(sig, signal.SIG_DFL if old is None else old)  # type: ignore[arg-type]
            sys.unraisablehook = hook


def signalled() -> int | None:
    """The number of the signal that arrived during the verb, None without one."""
    return _STATE.signum


def bar_open(open_: bool) -> None:
    """Say whether a progress bar on stderr waits for the end of its line (:func:`interruption`
    ends it first)."""
    _STATE.line_open = open_


def interruption() -> int:
    """Print the one line of an interrupted verb on stderr; return its exit status.

    ``interrupted: OUT not written`` (each output declared and not renamed onto its target;
    ``nothing written`` before any), ``interrupted: OUT written`` for one whose rename was done
    when the signal came.  The exit status is 128 + the signal's number.  Printed once,
    however many signals came.
    """
    signum = int(_STATE.signum or signal.SIGINT)
    with _calm(raise_pending=False):
        _discard_unwritten()
    if _STATE.reported:
        return 128 + signum
    todo = [o for o in _STATE.outputs if not o.written]
    if todo:
        what = ", ".join(
            f"{o.final} not written" + (f" ({o.note})" if o.note else "") for o in todo
        )
    elif _STATE.outputs:
        what = ", ".join(f"{o.final} written" for o in _STATE.outputs)
    else:
        what = "nothing written"
    start = ""
    if _STATE.line_open:  # end the progress bar: erase it on a terminal, else end its line
        start = "\r\033[K" if sys.stderr.isatty() else "\n"
    _STATE.reported = True
    with contextlib.suppress(OSError, ValueError):
        print(f"{start}interrupted: {what}", file=sys.stderr, flush=True)
    return 128 + signum


def real_names(text: str) -> str:
    """``text`` (an error message) with each output's temporary name replaced by its target."""
    for out in _STATE.outputs:
        text = text.replace(str(out.path), str(out.final))
    return text


class Output:
    """A verb's output, written beside its target and renamed onto it when whole.

    Made by :func:`output_file` and :func:`output_dir`, at the verb's start: from then on an
    interruption names it.  ``with output as tmp:`` gives the temporary path to write (a
    directory: created); on leaving the block without an error it is renamed onto
    :attr:`final`, else removed.

    Attributes
    ----------
    final : Path
        The target, as the user named it.
    target : Path
        What is renamed onto: ``final``, or where it points (a symbolic link; a directory's
        real path).
    path : Path
        The temporary beside ``target``.
    directory : bool
        A directory of outputs rather than one file.
    note : str
        Said after ``not written`` when the verb is interrupted.
    written : bool
        The temporary has been renamed onto the target.
    """

    def __init__(self, final: Path, *, directory: bool, note: str = "") -> None:
        self.final, self.directory, self.note = Path(final), directory, note
        self.written = False
        # Beside the file the name points to (a symbolic link stays one); for a directory,
        # beside the real one, so that its files are renamed within one file system.
        real = self.final.resolve() if directory or self.final.is_symlink() else self.final
        if not real.name:
            raise OSError(errno.EISDIR, "cannot write over the root directory", str(final))
        self.target = real
        stem, suffix = (real.name, "") if directory else (real.stem, real.suffix)
        self.path = real.with_name(f".{stem}.partial-{os.getpid()}{suffix}")
        _STATE.outputs.append(self)

    def __enter__(self) -> Path:
        if self.directory:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            shutil.rmtree(self.path, ignore_errors=True)  # a dead process's, with this pid
            self.path.mkdir()
        return self.path

    def __exit__(
        self, typ: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        with _calm():
            if typ is None and _STATE.signum is None:
                try:
                    self._commit()
                except BaseException:
                    self._discard()
                    raise
                return
            self._discard()
        if typ is None:  # the block ended, but a signal came whose exception was swallowed
            raise Interrupted(_STATE.signum or signal.SIGINT)

    def final_of(self, obj: T) -> T:
        """``obj`` with each path in the temporary (itself or a file in it; also in dicts,
        lists and tuples) replaced by its name once renamed; anything else as it is."""
        if isinstance(obj, Path):
            if obj == self.path:
                return self.final  # type: ignore[return-value]
            if obj.is_relative_to(self.path):
                return self.final / obj.relative_to(self.path)  # type: ignore[return-value]
            return obj
        if isinstance(obj, dict):
            return {k: self.final_of(v) for k, v in obj.items()}  # type: ignore[return-value]
        if isinstance(obj, (list, tuple)):
            return type(obj)(self.final_of(v) for v in obj)  # type: ignore[return-value]
        return obj

    def _commit(self) -> None:
        if not self.directory:
            if self.target.exists():  # the new file gets the old one's permissions
                os.chmod(self.path, stat.S_IMODE(self.target.stat().st_mode))
            os.replace(self.path, self.target)
        elif not self.target.exists():
            os.replace(self.path, self.target)
        else:
            _merge(self.path, self.target)
            shutil.rmtree(self.path, ignore_errors=True)
        self.written = True

    def _discard(self) -> None:
        if self.directory:
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()


def _merge(src: Path, dst: Path) -> None:
    """Rename every file of ``src`` onto its name in ``dst`` (subdirectories merged alike)."""
    for entry in sorted(src.iterdir()):
        there = dst / entry.name
        if entry.is_dir() and not entry.is_symlink() and there.is_dir():
            _merge(entry, there)
        else:
            os.replace(entry, there)


def output_file(final: Path) -> Output:
    """The output file ``final`` of a verb (written as ``.NAME.partial-<pid>.EXT`` beside it,
    the extension kept: the format is chosen by it)."""
    return Output(final, directory=False)


def output_dir(final: Path, note: str = "") -> Output:
    """The output directory ``final`` of a verb (written as ``.NAME.partial-<pid>`` beside it;
    into an existing directory, each file renamed in, the others kept); ``note`` is said after
    ``not written`` when interrupted."""
    return Output(final, directory=True, note=note)
