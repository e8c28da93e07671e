"""``uhp validate``: the paper's protocol and its four validation experiments on the digital
twin, scored against the paper (docs/validation.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import __version__
from ..model.params import nominal
from .common import BadInput, Formatter, duration, load_parameters, output_dir, progress, truth_seed

__all__ = ["add_parser", "cmd_validate"]


_EPILOG_VALIDATE = """\
Runs the paper's protocol on the digital twin (spec §7, paper §5).  A truth robot is drawn
around --truth-params (default: the built-in nominal set) with the spec's seeded tolerances
(--truth-seed), and logged through the spec §6 sensors.  First the identification logs a lab
records (known weights pulling the handle with the drums held, a tension meter on a cable, the
motors with the Pantograph locked, the cables unhooked and the handle moved by hand, a
calibration jig, a sweep of the workspace, the Pantograph moved through its force sensor;
docs/identification.md) are simulated on it and identified (uhp identify), starting from
--params (default: the nominal set); then the four validation experiments (kinematics, drive,
pantograph, whole) are estimated with the identified set and with --params, side by side.
--no-identify skips the identification and estimates with --params alone; the truth robot is
still drawn around --truth-params, never around --params (so an identified file given with
--params is judged against the robot it was identified on only with the same --truth-params
and --truth-seed).  Prints one row per paper result (the paper's figure, uhp against the
simulated reference sensor as the paper measured, uhp against the truth, and whether the paper
is beaten) and writes, in DIR: table.md, table.csv, identified.toml, logs/<experiment>.parquet,
figures/*.png and *.svg, report.html.

examples:
  uhp validate
  uhp validate --truth-seed 3 --out runs/seed3
  uhp validate --no-identify --truth-seed none
  uhp validate --params identified.toml --no-identify --truth-seed 0
"""


def cmd_validate(args: argparse.Namespace) -> int:
    """``uhp validate``: the protocol on the twin, the table printed and written with the
    report; return the exit status (0; bad input raises :class:`~uhp.cli.common.BadInput`)."""
    import time

    from ..experiments import validation
    from ..experiments.protocol import run_protocol
    from ..experiments.validation_report import write_report
    from ..identify import IdentificationError, annex
    from ..model.params import dump_params

    out = output_dir(args.out)  # written beside, its files renamed in when all are whole
    p, p_source = load_parameters(args.params)
    if args.truth_params is None or str(args.truth_params) == "nominal":
        base, base_source = nominal(), "the built-in nominal set (spec §5)"
    else:
        base, base_source = load_parameters(args.truth_params)
    seed = "none (no tolerances)" if args.truth_seed is None else args.truth_seed
    print(
        f"truth robot: {base_source} with the spec's tolerances, truth seed {seed}\n"
        + (
            f"estimators: identified on the twin's protocol logs, starting from {p_source}; "
            f"beside them: {p_source}"
            if args.identify
            else f"estimators: {p_source} (no identification)"
        ),
        flush=True,
    )
    t0 = time.perf_counter()
    try:
        res = run_protocol(
            p, args.truth_seed, truth_base=base, identify=args.identify,
            duration=args.duration, progress=progress,
        )  # fmt: skip
    except IdentificationError as exc:
        raise BadInput(f"the protocol's identification failed: {exc}") from exc
    meta = {
        "truth robot": f"{base_source} with the seeded tolerances",
        "truth seed": seed,
        "parameters (estimators)": "identified on the protocol's logs"
        if args.identify
        else p_source,
        "prior / nominal column": p_source if args.identify else "–",
        "command": " ".join(["uhp", *sys.argv[1:]]) if sys.argv else "uhp validate",
        "uhp version": __version__,
        "simulation, identification and estimation time": f"{time.perf_counter() - t0:.1f} s",
    }
    p_main = p if res.identification is None else res.identification.params
    nominal_results = None if res.identified is None else res.nominal
    try:
        with out as tmp:
            table, paths = validation.write_validation(res.main, tmp, nominal_results)
            paths.update(write_report(res.main, table, p_main, tmp, meta=meta))
            if res.identification is not None:
                paths["identified"] = tmp / "identified.toml"
                text = dump_params(p_main, annex(res.identification))
                paths["identified"].write_text(text, encoding="utf-8")
    except OSError as exc:
        raise BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
    paths = out.final_of(paths)
    _print_validation(table, args, paths)
    print(f"time: {time.perf_counter() - t0:.1f} s")
    return 0


def _print_validation(table, args: argparse.Namespace, paths: dict) -> None:
    """The table and its verdicts (identified and nominal), and the files written."""
    from ..experiments import validation

    print(validation.table_markdown(table))
    in_paper = ~table["quantity"].str.contains("not in the paper")
    columns = [("beats_paper", "identified" if args.identify else "uhp")]
    if "nominal_beats_paper" in table.columns:
        columns.append(("nominal_beats_paper", "nominal"))
    print()
    for col, label in columns:
        paper = table.loc[in_paper, col].dropna()
        extra = table.loc[~in_paper, col].dropna()
        print(
            f"{label}: paper results beaten: {int(paper.sum())} of {len(paper)}; "
            f"further targets met: {int(extra.sum())} of {len(extra)}"
        )
    written = [
        paths["table_md"],
        paths["table_csv"],
        *([paths["identified"]] if "identified" in paths else []),
    ]
    print(
        "wrote: "
        + ", ".join(str(w) for w in written)
        + f", {args.out}/logs/, {args.out}/figures/, {paths.get('html', args.out / 'report.html')}"
    )


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp validate``."""
    val = verbs.add_parser(
        "validate",
        help="run the paper's four validation experiments on the digital twin",
        description="Run the paper's four validation experiments on the digital twin.",
        epilog=_EPILOG_VALIDATE,
        formatter_class=Formatter,
    )
    val.add_argument(
        "--params", type=Path, metavar="FILE",
        help="prior parameter set: the identification's start and the nominal column "
        "(default: the built-in nominal set)",
    )  # fmt: skip
    val.add_argument(
        "--truth-seed",
        type=truth_seed,
        default=0,
        metavar="N",
        help="seed of the truth robot's tolerances and the sensor noise ('none': nominal robot)",
    )
    val.add_argument(
        "--out", type=Path, default=Path("uhp-validation"), metavar="DIR",
        help="output directory (default: uhp-validation)",
    )  # fmt: skip
    val.add_argument(
        "--truth-params", type=Path, metavar="FILE",
        help="parameter set the truth robot is drawn around (default, or 'nominal': the "
        "built-in nominal set); never the --params set unless given here",
    )  # fmt: skip
    val.add_argument(
        "--no-identify",
        dest="identify",
        action="store_false",
        help="skip the protocol's identification: estimate with --params alone",
    )
    val.add_argument(
        "--duration", type=duration, default=20.0, metavar="S",
        help="seconds logged per experiment (default 20, the paper's four 5 s periods)",
    )  # fmt: skip
    val.set_defaults(func=cmd_validate)
