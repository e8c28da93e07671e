"""The ``uhp`` command (thin: it parses arguments and calls the library).

Verbs::

    uhp params show [FILE] [--d1-zero]   every parameter with its unit, and derived quantities
    uhp params check FILE                validate a parameter file: "ok" or the reason
    uhp estimate LOG -o OUT [--params FILE] [--map MAP.toml] [--gap-tolerance R]
    uhp estimate --example -o OUT        estimate every sample of a log (spec §8): CSV,
                                         Parquet, TDMS or MAT in, in chunks (docs/logs.md)
    uhp identify LOG... -o PARAMS.toml [--map MAP.toml]
                                         motor and Pantograph parameters from logs
    uhp export-mjcf OUT.xml [--params FILE] [--no-tendons]
                                         MJCF (MuJoCo) model of the Pantograph
    uhp export-c OUTDIR [--params FILE] [--dt S] [--force F] [--check]
    uhp export-c --params-struct FILE    the online estimator as a C library (docs/deploy.md)
    uhp validate [--params FILE] [--truth-seed N] [--out DIR]
                                         the paper's four experiments on the digital twin
    uhp simulate SCENARIO --duration S --out LOG [--params FILE] [--truth-seed N]
                                         one experiment's sensor log (and true_* columns)
    uhp study [--seeds A:B] [--tolerances FILE | --tolerance-scale X] [--scheduler ADDRESS]
              [--workers N] [--out DIR]  the validation over many truth robots, on Dask
    uhp control [--exercise A,B,...] [--feedback F,...] [--truth-seed N] [--out DIR]
                                         interaction control on the twin (docs/control.md)

Bad input ends with one line ``uhp: error: ...`` on stderr and a non-zero exit status (1; 2 for
a malformed command line), never a traceback.  Every output is written beside its target
under a hidden temporary name and renamed onto it when whole; SIGINT (Ctrl-C) and SIGTERM end a
verb with one line ``interrupted: OUT not written`` and exit status 130 and 143, its temporary
removed and a file already at OUT left as it was (:mod:`uhp.cli.outputs`).

Layout: this module builds the parser (:func:`build_parser`) and runs it (:func:`main`); each
verb's parser (``add_parser``), handler (``cmd_<verb>``) and printing live in its own module,
:mod:`uhp.cli.params`, :mod:`~uhp.cli.estimate`, :mod:`~uhp.cli.export` (``export-mjcf`` and
``export-c``), :mod:`~uhp.cli.validate`, :mod:`~uhp.cli.simulate`, :mod:`~uhp.cli.identify`,
:mod:`~uhp.cli.study` and :mod:`~uhp.cli.control`; what they share (the help formatter,
:class:`~uhp.cli.common.BadInput`, the parameter-file loader, the argument types, the progress
bar) is in :mod:`uhp.cli.common`, the outputs and the signals in :mod:`uhp.cli.outputs`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .. import __version__
from ..logs.formats import LogFormatError
from ..logs.logmap import MapError
from . import control, estimate, export, identify, outputs, params, simulate, study, validate
from .common import PARAMETER_UNITS, PROG, BadInput, Formatter

# The estimators, the twin, SciPy's signal, Numba's kernels and Matplotlib are imported by the
# commands that need them, so that `uhp --help`, `uhp params` and usage errors answer at once.

__all__ = ["PARAMETER_UNITS", "build_parser", "main"]


_EPILOG_MAIN = """\
examples:
  uhp validate
  uhp params show
  uhp estimate --example -o example_estimates.csv
  uhp <verb> --help
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``uhp`` command."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Universal Haptic Pantograph (ARM mode) model: parameters and estimators.",
        epilog=_EPILOG_MAIN,
        formatter_class=Formatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    params.add_parser(verbs)
    estimate.add_parser(verbs)
    export.add_parser(verbs)
    validate.add_parser(verbs)
    simulate.add_parser(verbs)
    identify.add_parser(verbs)
    study.add_parser(verbs)
    control.add_parser(verbs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``uhp`` command; return the exit status (0 ok, 1 bad input, 2 bad usage; 130 or
    143 interrupted by SIGINT or SIGTERM: one line, no output left half-written,
    :mod:`uhp.cli.outputs`)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors: argparse has printed them
        return exc.code if isinstance(exc.code, int) else 2
    try:
        with outputs.handle_signals():
            try:
                return _run(args)
            except KeyboardInterrupt:  # Interrupted, or a library's own on SIGINT
                return outputs.interruption()
    except KeyboardInterrupt:  # a second signal while the first was reported
        return outputs.interruption()


def _run(args: argparse.Namespace) -> int:
    """The verb's handler, its bad input reported as one line (status 1)."""
    try:
        status = args.func(args)
    except Exception as exc:
        if outputs.signalled() is not None:  # how an interruption surfaced (module docstring)
            raise outputs.Interrupted(outputs.signalled()) from exc  # type: ignore[arg-type]
        if isinstance(exc, BrokenPipeError):  # `uhp params show | head`: the reader left
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes at exit
            return 0
        if not isinstance(exc, (BadInput, LogFormatError, MapError, OSError)):
            raise
        if isinstance(exc, OSError) and exc.filename is not None:
            msg = f"{exc.filename}: {exc.strerror or exc}"
        else:
            msg = str(exc)
        print(f"{PROG}: error: {' '.join(outputs.real_names(msg).split())}", file=sys.stderr)
        return 1
    if outputs.signalled() is not None:  # its exception swallowed on the way
        raise outputs.Interrupted(outputs.signalled())  # type: ignore[arg-type]
    return status
