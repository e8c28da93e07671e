"""``uhp params show`` and ``uhp params check``: a parameter set with its units, or whether a
file is a valid set."""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..model.calibration import POT_TABLES
from ..model.params import Params, derived_quantities
from .common import PARAMETER_UNITS, Formatter, load_parameters

__all__ = ["add_parser", "cmd_params_check", "cmd_params_show"]

_SECTIONS = ("drive", "motor", "pantograph", "workspace")


def _fmt_value(v: object) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return repr(v)


def _print_params(p: Params, source: str) -> None:
    print(f"parameters: {source}")
    tables = [(sec, sec, getattr(p, sec)) for sec in _SECTIONS if sec != "motor"]
    names = ("motor",) if p.motors[0] == p.motors[1] else ("motor.drum1", "motor.drum2")
    tables[1:1] = [(name, "motor", m) for name, m in zip(names, p.motors, strict=False)]
    for name, sec, obj in tables:
        print(f"[{name}]")
        for f in fields(obj):
            unit = PARAMETER_UNITS.get(f"{sec}.{f.name}", "?")
            print(f"  {f.name:<9} = {_fmt_value(getattr(obj, f.name)):<24} [{unit}]")
    _print_sensors(p)
    print("derived quantities:")
    for name, (value, unit, what) in derived_quantities(p).items():
        print(f"  {name:<11} = {value:<10.6g} [{unit}]  {what}")


def _print_sensors(p: Params) -> None:
    """The ``[sensors]`` calibration, if the set has one: each calibrated potentiometer's map."""
    cal = p.sensors
    for name, pmap, on in zip(POT_TABLES, cal.pot, cal.calibrated, strict=True):
        if not on:
            continue
        std = np.sqrt(np.diagonal(np.asarray(pmap.cov, dtype=float).reshape(len(pmap.c), -1)))
        print(f"[sensors.{name}]  (K = {pmap.order}; corrected: n = reading - h(reading/R))")
        print(f"  {'c':<9} = {_fmt_value(pmap.c):<24} [m]  c_2 .. c_K of h(x)")
        print(f"  {'c_std':<9} = {_fmt_value(tuple(float(v) for v in std)):<24} [m]")
        print(f"  {'x range':<9} = [{pmap.x_lo:.4g}, {pmap.x_hi:.4g}]{'':<10} [-]  x = reading/R")
        print(f"  {'R':<9} = {pmap.R!r:<24} [m]")
        print(f"  {'nonlin.':<9} = {pmap.nonlinearity():<24.4g} [m]  from the chord")


def cmd_params_show(args: argparse.Namespace) -> int:
    """``uhp params show [FILE] [--d1-zero]``: print the set; return the exit status (0)."""
    p, source = load_parameters(args.file, args.d1_zero)
    _print_params(p, source)
    return 0


def cmd_params_check(args: argparse.Namespace) -> int:
    """``uhp params check FILE``: print "ok" and return 0; a bad file raises
    :class:`~uhp.cli.common.BadInput`."""
    load_parameters(args.file)  # a bad file is reported by main
    print("ok")
    return 0


_EPILOG_PARAMS = """\
examples:
  uhp params show                 the built-in nominal set of spec §5, with units
  uhp params check my_robot.toml  "ok", or the offending parameter and why (exit 1)
"""


_EPILOG_SHOW = """\
example:
  uhp params show                 the built-in nominal set of spec §5
  uhp params show --d1-zero       the shipped d1 = 0 variant
  uhp params show my_robot.toml   a parameter file (TOML, spec §5 layout)
"""


_EPILOG_CHECK = """\
example:
  uhp params check my_robot.toml  prints "ok", or the offending parameter and why (exit 1)
"""


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp params show`` and ``uhp params check``."""
    params = verbs.add_parser(
        "params", help="show or check a parameter set", description="Show or check a "
        "parameter set (TOML, spec §5).", formatter_class=Formatter, epilog=_EPILOG_PARAMS
    )  # fmt: skip
    params_verbs = params.add_subparsers(dest="action", required=True, metavar="ACTION")
    show = params_verbs.add_parser(
        "show",
        help="print every parameter with its unit, and the derived quantities",
        description="Print every parameter with its unit, and the derived quantities.",
        epilog=_EPILOG_SHOW,
        formatter_class=Formatter,
    )
    src = show.add_mutually_exclusive_group()
    src.add_argument("file", nargs="?", type=Path, metavar="FILE", help="parameter file (TOML)")
    src.add_argument("--d1-zero", action="store_true", help="the shipped d1 = 0 variant")
    show.set_defaults(func=cmd_params_show)
    check = params_verbs.add_parser(
        "check",
        help="validate a parameter file",
        description="Validate a parameter file: print 'ok', or the reason and exit 1.",
        epilog=_EPILOG_CHECK,
        formatter_class=Formatter,
    )
    check.add_argument("file", type=Path, metavar="FILE", help="parameter file (TOML)")
    check.set_defaults(func=cmd_params_check)
