"""``uhp study``: the validation over many truth robots drawn with the tolerances, one Dask
task per seed (docs/study.md)."""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
from pathlib import Path

from .. import __version__
from .common import (
    PROG,
    BadInput,
    Formatter,
    Interrupted,
    load_parameters,
    output_dir,
    positive_float,
    positive_int,
    progress,
    seed_range,
    signalled,
)

__all__ = ["add_parser", "cmd_study"]


_EPILOG_STUDY = """\
Runs, for every truth seed of A:B (half-open: 0:200 is 200 seeds), what
`uhp validate --truth-seed S` runs and reports first, with the same options: by default the
paper's protocol (the identification logs simulated on the truth robot and identified,
starting from --params, then the four experiments estimated with the identified set; about
8 s of CPU per seed); with --no-identify the experiments estimated with --params alone (as
`uhp validate --no-identify`; under a second per seed).  One Dask task per seed: on a local
cluster of one single-threaded worker per core (--workers N), or on an existing Dask cluster
(--scheduler tcp://HOST:PORT; its workers need uhp installed).  Each seed's result is written
to DIR/seeds/ as it completes; rerunning with the same DIR skips the seeds done (Ctrl-C keeps
them and writes no aggregates); a failed task is retried once, then reported with its error.
Writes, in DIR: per_seed.parquet (one row per seed: every metric against the reference sensor
and the truth, every drawn deviation dev_<name>, wall_s, worker), summary.csv and summary.md
(median, 95th percentile, worst and pass rate per metric), sensitivity.csv (which deviation
drives each metric), one_at_a_time.csv (the top ones checked by runs with only that
deviation), failures.csv, figures/*.png and *.svg, study.html.

tolerance file (TOML; fields of uhp.model.tolerances.Tolerances, SI units, relative bands as
fractions; the fields left out keep spec §6's values):
  [tolerances]
  length = 0.0001      # machine every length to +-0.1 mm
  k_t = 0.01           # a 1 % torque constant

examples:
  uhp study --seeds 0:8
  uhp study --seeds 0:200 --no-identify --out runs/nominal200
  uhp study --seeds 0:200 --workers 2 --out runs/study200
  uhp study --seeds 0:200 --tolerances tight.toml --out runs/tight
  uhp study --seeds 0:1000 --scheduler tcp://10.0.0.5:8786 --out runs/cluster
"""


def _study_options(args: argparse.Namespace) -> tuple[object, str, str]:
    from ..experiments import study
    from ..model.tolerances import SPEC_TOLERANCES

    p, p_source = load_parameters(args.params)
    try:
        if args.tolerances is not None:
            tol, tol_source = study.load_tolerances(args.tolerances), str(args.tolerances)
        elif args.tolerance_scale is not None:
            tol = study.scale_tolerances(args.tolerance_scale)
            tol_source = f"spec §6 x {args.tolerance_scale:g}"
        else:
            tol, tol_source = SPEC_TOLERANCES, "spec §6"
    except ValueError as exc:
        raise BadInput(str(exc)) from exc
    options = study.StudyOptions(
        params=p, tolerances=tol, duration=args.duration, identify=args.identify
    )
    return options, p_source, tol_source


def cmd_study(args: argparse.Namespace) -> int:
    """``uhp study``: run the study, print the paper's metrics' pass rates; return the exit
    status (0; 1 if seeds failed; bad input raises :class:`~uhp.cli.common.BadInput`, an
    interruption :class:`~uhp.cli.outputs.Interrupted`)."""
    if args.scheduler is not None and args.workers is not None:
        raise BadInput("--workers is for the local cluster: with --scheduler, start the workers")
    if args.check_top < 0:
        raise BadInput(f"--check-top must be >= 0, got {args.check_top}")
    return _run_study(args)


def _run_study(args: argparse.Namespace) -> int:
    from ..experiments import study

    # The aggregates are written beside and renamed in when all are whole; the seeds' results
    # go to DIR/seeds/ one whole file each, as they come, and stay when interrupted.
    kept = f"the seeds done are kept in {args.out / study.SEEDS_DIR}/: rerun to resume"
    out = output_dir(args.out, note=kept)
    options, p_source, tol_source = _study_options(args)
    meta = {"parameters": p_source, "tolerance source": tol_source,
            "command": " ".join(["uhp", *sys.argv[1:]]), "uhp version": __version__}  # fmt: skip
    try:
        with study.open_client(args.scheduler, args.workers) as client, out as tmp:
            res = study.study(
                client, args.seeds, args.out, options, check_top=args.check_top,
                progress=lambda i, n, _: progress(i, n, "seeds"), meta=meta, into=tmp,
            )  # fmt: skip
            if res.run.interrupted:  # the study stopped its tasks: none of its aggregates
                raise Interrupted(signalled() or signal.SIGINT)
    except ValueError as exc:  # a directory of another study
        raise BadInput(str(exc)) from exc
    res = dataclasses.replace(res, paths=out.final_of(res.paths))
    run = res.run
    paper = res.summary[res.summary["in_paper"] & (res.summary["against"] == "reference")]
    print(f"seeds done: {len(run.table)} of {len(run.seeds)} ({run.skipped} from an earlier "
          f"run); failed: {len(run.failures)}")  # fmt: skip
    for r in paper.itertuples():
        print(f"  {r.experiment:<10} {r.quantity:<34} pass rate {100 * r.pass_rate:5.1f} %, "
              f"median {r.median:.3g} {r.unit}, worst {r.worst:.3g} {r.unit}")  # fmt: skip
    for seed, error in sorted(run.failures.items()):
        print(f"  seed {seed} failed: {error}")
    print(f"wrote: {res.paths['per_seed.parquet']}, {res.paths['summary_md']}, "
          f"{res.paths['html']} and the rest in {args.out}/")  # fmt: skip
    if run.failures:
        print(f"{PROG}: error: {len(run.failures)} seeds failed (errors in {args.out}/failures.csv"
              "; rerun to retry them)", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp study``."""
    st = verbs.add_parser(
        "study",
        help="Monte Carlo of the validation over the tolerances, on Dask",
        description="How accurate will the robot be? The validation over many truth robots.",
        epilog=_EPILOG_STUDY,
        formatter_class=Formatter,
    )
    st.add_argument(
        "--seeds", type=seed_range, default=range(0, 200), metavar="A:B",
        help="truth seeds A..B-1 (default 0:200)",
    )  # fmt: skip
    st.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    tol = st.add_mutually_exclusive_group()
    tol.add_argument("--tolerances", type=Path, metavar="FILE", help="tolerance file (TOML)")
    tol.add_argument(
        "--tolerance-scale", type=float, metavar="X", help="every band of spec §6 times X"
    )
    st.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT"
    )
    st.add_argument(
        "--workers", type=positive_int, metavar="N",
        help="local cluster's workers (default: one per core)",
    )  # fmt: skip
    st.add_argument(
        "--out", type=Path, default=Path("uhp-study"), metavar="DIR",
        help="output directory (default: uhp-study)",
    )  # fmt: skip
    st.add_argument(
        "--duration", type=positive_float, default=20.0, metavar="S",
        help="seconds logged per experiment (default 20, as uhp validate)",
    )  # fmt: skip
    st.add_argument(
        "--no-identify", dest="identify", action="store_false",
        help="skip the protocol's identification: estimate with --params alone",
    )  # fmt: skip
    st.add_argument(
        "--check-top", type=int, default=1, metavar="K",
        help="one-at-a-time runs for the top K robot deviations of each metric (0: none)",
    )  # fmt: skip
    st.set_defaults(func=cmd_study)
