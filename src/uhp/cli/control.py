"""``uhp control``: the interaction-control exercises on the digital twin, each law on the
virtual sensors, the force sensor and the truth (docs/control.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import __version__
from ..model.params import nominal
from .common import (
    BadInput,
    Formatter,
    csv_choice,
    load_parameters,
    output_dir,
    progress,
    truth_seed,
)

__all__ = ["add_parser", "cmd_control"]


_EPILOG_CONTROL = """\
Runs the interaction-control exercises of CONTROL.md §5 (guidance, transparency, admittance,
assist, coupled_stability, safety) on the digital twin, each law on each feedback source
(virtual: the online estimator alone; sensor: the handle's force sensor; truth: the twin's true
signals, the bound), and prints the comparison table.  The controllers use the set uhp
validate estimates with: identified by the paper's protocol on the twin's logs of the truth
robot (--no-identify: the built-in nominal set), or --params; the truth robot is drawn around
--truth-params (default: the nominal set) with the spec's tolerances (--truth-seed).  Writes
DIR/table.csv, DIR/table.md and DIR/logs/*.parquet (the true signals, the readings and the
controller's set points, feedback and safety mode), DIR/figures/ and DIR/report.html.

examples:
  uhp control
  uhp control --exercise guidance,transparency --feedback virtual,sensor --truth-seed 2
  uhp control --params identified.toml --out control-identified
"""


def cmd_control(args: argparse.Namespace) -> int:
    """``uhp control``: run the exercises, print the table, write it with the logs and the
    report; return the exit status (0; bad input raises :class:`~uhp.cli.common.BadInput`)."""
    import time

    from ..experiments import exercises as ex
    from ..experiments.control_report import write_control_report
    from ..twin.truth import truth_params

    out = output_dir(args.out)  # written beside, its files renamed in when all are whole
    p, p_source = load_parameters(args.params)
    if args.truth_params is None:
        base, base_source = nominal(), "built-in nominal (spec §5)"
    else:
        base, base_source = load_parameters(args.truth_params)
    robot = truth_params(base, args.truth_seed)
    seed = 0 if args.truth_seed is None else args.truth_seed
    if args.params is None and args.identify:  # what uhp validate estimates with
        from ..experiments.protocol import identify_on_twin
        from ..identify import IdentificationError

        try:
            p = identify_on_twin(p, robot, seed).params
        except IdentificationError as exc:
            raise BadInput(f"the protocol's identification failed: {exc}") from exc
        p_source = "identified on the twin's protocol logs of the truth robot (uhp validate's)"
    seed_text = "none (nominal robot)" if args.truth_seed is None else args.truth_seed
    print(f"controllers: {p_source}; truth robot: {base_source} with the spec's tolerances, "
          f"seed {seed_text}")  # fmt: skip
    t0 = time.perf_counter()
    runs = ex.run_all(p, robot, exercises=args.exercise, feedbacks=args.feedback, seed=seed,
                      progress=progress)  # fmt: skip
    meta = {"controllers' parameters": p_source,
            "truth robot": f"{base_source} with the spec's tolerances, seed {seed_text}",
            "command": " ".join(["uhp", *sys.argv[1:]]) if sys.argv else "uhp control",
            "uhp version": __version__,
            "simulation time": f"{time.perf_counter() - t0:.1f} s"}  # fmt: skip
    try:
        with out as tmp:
            paths = ex.write_control(runs, tmp, meta)
            paths.update(write_control_report(runs, paths["table"], tmp, meta))
    except OSError as exc:
        raise BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
    paths = out.final_of(paths)
    print(ex.table_markdown(paths["table"]))
    for run in runs:
        for note in run.notes:
            print(f"note: {note}")
    print(f"wrote: {paths['table_md']}, {paths['table_csv']}, {args.out}/logs/, "
          f"{args.out}/figures/, {paths['html']}")  # fmt: skip
    print(f"time: {time.perf_counter() - t0:.1f} s")
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp control``."""
    from ..control import EXERCISES, FEEDBACKS, HEADLINE_FEEDBACKS

    ctl = verbs.add_parser(
        "control",
        help="interaction control on the virtual sensors, against the force sensor (twin)",
        description="Interaction-control exercises on the digital twin (docs/spec/CONTROL.md).",
        epilog=_EPILOG_CONTROL,
        formatter_class=Formatter,
    )
    ctl.add_argument(
        "--no-identify",
        dest="identify",
        action="store_false",
        help="without --params, the controllers use the nominal set instead of the set the "
        "paper's protocol identifies on the truth robot",
    )
    ctl.add_argument(
        "--exercise", type=csv_choice(EXERCISES, "exercise"), default=list(EXERCISES),
        metavar="A,B,...", help=f"exercises to run (default all: {','.join(EXERCISES)})",
    )  # fmt: skip
    ctl.add_argument(
        "--feedback", type=csv_choice(FEEDBACKS, "feedback"), default=list(HEADLINE_FEEDBACKS),
        metavar="F,...", help=f"feedback sources, of {','.join(FEEDBACKS)} (default "
        f"{','.join(HEADLINE_FEEDBACKS)})",
    )  # fmt: skip
    ctl.add_argument(
        "--truth-seed", type=truth_seed, default=0, metavar="N",
        help="seed of the truth robot's tolerances and the sensor noise ('none': nominal robot)",
    )  # fmt: skip
    ctl.add_argument("--params", type=Path, metavar="FILE", help="controllers' parameter file")
    ctl.add_argument(
        "--truth-params", type=Path, metavar="FILE",
        help="parameter set the truth robot is drawn around (default: the built-in nominal)",
    )  # fmt: skip
    ctl.add_argument(
        "--out", type=Path, default=Path("uhp-control"), metavar="DIR",
        help="output directory (default: uhp-control)",
    )  # fmt: skip
    ctl.set_defaults(func=cmd_control)
