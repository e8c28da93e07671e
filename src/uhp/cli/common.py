"""What the verbs of the ``uhp`` command share: the help formatter, the bad-input exception
that :func:`uhp.cli.main` reports as one line, the parameter-file and map loaders, the argument
types, the progress bar, and the outputs written beside and renamed (:mod:`uhp.cli.outputs`).

Light on purpose (NumPy and the parameter set only): every verb's module imports it when
``uhp --help`` builds the parser.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..logs.logmap import LogMap, load_map
from ..model.params import PARAM_UNITS, ParameterError, Params, load_params, nominal
from ..model.params import nominal_d1_zero as _nominal_d1_zero
from . import outputs
from .outputs import Interrupted, output_dir, output_file, signalled

__all__ = [
    "MAX_DURATION",
    "PARAMETER_UNITS",
    "PROG",
    "BadInput",
    "Formatter",
    "Interrupted",
    "csv_choice",
    "duration",
    "finite_positive",
    "fraction",
    "load_optional_map",
    "load_parameters",
    "output_dir",
    "output_file",
    "positive_float",
    "positive_int",
    "progress",
    "seed_range",
    "signalled",
    "truth_seed",
]

PROG = "uhp"
#: Longest simulated log [s] (``uhp simulate``, ``uhp validate --duration``): an hour at 1 kHz.
MAX_DURATION = 3600.0

#: SI unit of every parameter, by dotted name (``-`` for dimensionless).
PARAMETER_UNITS = PARAM_UNITS  # the parameter set's own table (uhp.model.params)


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Keep the hand-formatted examples of the epilogs."""


class BadInput(Exception):
    """Bad input, reported by :func:`uhp.cli.main` as one line ``uhp: error: <message>``."""


def load_parameters(path: Path | None, d1_zero: bool = False) -> tuple[Params, str]:
    """The parameter set of a ``--params`` option, and where it came from.

    Parameters
    ----------
    path : Path or None
        Parameter file (TOML, spec §5); None for a built-in set.
    d1_zero : bool
        Without ``path``: the shipped d1 = 0 variant instead of the nominal set.

    Returns
    -------
    tuple of (Params, str)
        The set and its source, as the verbs print it.

    Raises
    ------
    BadInput
        The file cannot be read or is not a valid set (the message names the file).
    """
    if path is not None:
        try:
            return load_params(path), str(path)
        except ParameterError as exc:
            # Name the file, unless the error already is about the file itself.
            msg = str(exc) if exc.name == str(path) else f"{path}: {exc}"
            raise BadInput(msg) from exc
    if d1_zero:
        return _nominal_d1_zero(), "built-in nominal, d1 = 0 variant (spec §5)"
    return nominal(), "built-in nominal (spec §5)"


def load_optional_map(path: Path | None) -> LogMap | None:
    """The log map of a ``--map`` option (:func:`uhp.logs.logmap.load_map`), None without one."""
    return None if path is None else load_map(path)


def positive_float(text: str) -> float:
    """Argument type: a number > 0 (``inf`` included).

    Parameters
    ----------
    text : str
        The option's text.

    Returns
    -------
    float
        The value.

    Raises
    ------
    argparse.ArgumentTypeError
        Not a number, or not positive.
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def finite_positive(text: str) -> float:
    """Argument type: a finite number > 0 (:func:`positive_float`, ``inf`` refused)."""
    v = positive_float(text)
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return v


def duration(text: str) -> float:
    """Argument type: a duration [s], finite, positive and at most :data:`MAX_DURATION`."""
    v = finite_positive(text)
    if v > MAX_DURATION:
        raise argparse.ArgumentTypeError(f"at most {MAX_DURATION:g} s, got {text}")
    return v


def fraction(text: str) -> float:
    """Argument type: a fraction of a sample period, positive and below 0.5."""
    v = finite_positive(text)
    if not v < 0.5:
        raise argparse.ArgumentTypeError(f"must be below 0.5 (of a period), got {text}")
    return v


def truth_seed(text: str) -> int | None:
    """Argument type: a truth robot's seed, an integer >= 0, or ``none`` (None: the nominal
    robot, no tolerances)."""
    if text.lower() == "none":
        return None
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer or 'none': {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def seed_range(text: str) -> range:
    """Argument type: seeds ``A:B``, half-open, with 0 <= A < B."""
    start, sep, stop = text.partition(":")
    try:
        a, b = int(start), int(stop)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not A:B with integers A < B: {text!r}") from None
    if not sep or a < 0 or b <= a:
        raise argparse.ArgumentTypeError(f"need A:B with 0 <= A < B, got {text!r}")
    return range(a, b)


def positive_int(text: str) -> int:
    """Argument type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def csv_choice(choices: tuple[str, ...], what: str) -> Callable[[str], list[str]]:
    """Argument type: a comma-separated list of some of ``choices``.

    Parameters
    ----------
    choices : tuple of str
        The allowed items.
    what : str
        What an item is, for the error message ("exercise").

    Returns
    -------
    callable
        The type: text -> the list of items, in the order given.
    """

    def parse(text: str) -> list[str]:
        items = [x.strip() for x in text.split(",") if x.strip()]
        bad = [x for x in items if x not in choices]
        if bad or not items:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {', '.join(bad) or repr(text)} (expected some of "
                f"{','.join(choices)})"
            )
        return items

    return parse


def progress(i: int, n: int, name: str) -> None:
    """Draw the progress bar on stderr: ``i`` of ``n`` steps done, running ``name``.

    Parameters
    ----------
    i, n : int
        Steps done and in all; the bar ends its line at ``i == n``.
    name : str
        What is running.
    """
    width = 24
    done = width * i // n
    end = "\n" if i == n else ""
    label = "done" if i == n else f"running {name}"
    # an interruption ends the bar's line before its own: the line counts as open from before
    # a bar is drawn until after the last one has ended it (a signal between the two steps
    # must not append its line to the bar's)
    if i != n:
        outputs.bar_open(True)
    print(
        f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label:<20}",
        end=end,
        file=sys.stderr,
        flush=True,
    )
    if i == n:
        outputs.bar_open(False)
