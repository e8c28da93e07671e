"""``uhp estimate``: every sample of a log (spec §8) estimated, in chunks, into a log with the
estimates appended (docs/logs.md, docs/estimators.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..logs import formats
from ..logs.logmap import GAP_TOLERANCE, LogMap, map_tables
from ..model.flags import Flag
from ..model.params import ParameterError, Params
from .common import (
    BadInput,
    Formatter,
    finite_positive,
    fraction,
    load_optional_map,
    load_parameters,
    output_file,
    progress,
)

__all__ = ["PROGRESS_ROWS", "add_parser", "cmd_estimate"]

#: Rows from which ``uhp estimate`` shows a progress bar (about 2 s of work).
PROGRESS_ROWS = 1_000_000


def _summary(n_in: int, out_rows: int, counts: dict[Flag, int], n_flagged: int) -> list[str]:
    lines = [
        f"rows read: {n_in}, rows written: {out_rows}",
        f"rows flagged: {n_flagged} ({n_in - n_flagged} good)",
    ]
    width = max(len(f.name or "") for f in Flag)
    lines += [f"  {f.name:<{width}}  {counts[f]}" for f in Flag]
    return lines


def cmd_estimate(args: argparse.Namespace) -> int:
    """``uhp estimate LOG -o OUT`` (or ``--example``): estimate, write, print the summary;
    return the exit status (0; bad input raises :class:`~uhp.cli.common.BadInput`)."""
    from ..logs import files as uhp_io
    from ..logs import stream

    formats.writer_of(args.output)  # refuse a bad output before any work
    if not args.output.parent.is_dir():
        raise BadInput(f"{args.output}: cannot write: No such directory")
    if args.online and (args.causal or args.velocity != "savgol" or args.force == "none"):
        raise BadInput(
            "--online is causal with its own velocity (the tracking filter) and a force "
            "estimator: leave out --causal, --velocity and --force none"
        )
    args.force = args.force or ("momentum" if args.online else "inverse-dynamics")
    out = output_file(args.output)  # written beside, renamed when whole
    p, p_source = load_parameters(args.params)
    unc = _uncertainty(args, p)
    logmap = load_optional_map(args.map)
    force = None if args.force == "none" else args.force

    def progress_rows(i: int, n: int) -> None:
        if n >= PROGRESS_ROWS:
            progress(i, n, "estimate")

    gain = uhp_io.MOMENTUM_GAIN if args.observer_gain is None else args.observer_gain

    def run(path: Path, dest: Path) -> stream.EstimateRun:
        return stream.estimate_file(
            p, path, dest, logmap=logmap, force=force, causal=args.causal,
            gain=gain, velocity=args.velocity, gap_tolerance=args.gap_tolerance,
            online=args.online, uncertainty=unc, progress=progress_rows,
        )  # fmt: skip

    try:
        with out as dest:
            if args.example:
                with uhp_io.example_log() as path:
                    res = run(path, dest)
                source = f"shipped synthetic example ({uhp_io.EXAMPLE_LOG})"
            else:
                res = run(args.log, dest)
                source = str(args.log)
    except OSError as exc:  # the readers report input errors as LogFormatError
        raise BadInput(f"{args.output}: cannot write: {exc.strerror or exc}") from exc
    _print_estimate(args, res, source, p_source, logmap)
    return 0


def _uncertainty(args: argparse.Namespace, p: Params):
    """``uhp estimate --uncertainty``: the parameters' covariance (False without the option);
    ``args.uncertainty_source`` says where it came from."""
    if not args.uncertainty:
        return False
    if args.online or args.force == "momentum" or args.velocity == "tracking":
        raise BadInput(
            "--uncertainty is propagated through the batch inverse-dynamics estimator with a "
            "Savitzky-Golay differentiator: leave out --online, --force momentum and "
            "--velocity tracking"
        )
    from ..estimators import uncertainty as unc

    tol = unc.tolerance_covariance(p)
    args.uncertainty_source = "spec §6 tolerances around the parameter set"
    if args.params is None:
        return tol
    try:
        cov = unc.read_covariance(args.params)
        if cov is not None:
            unc.check_covariance(p, cov)
    except ParameterError as exc:
        msg = str(exc) if str(args.params) in str(exc) else f"{args.params}: {exc}"
        raise BadInput(msg) from exc
    if cov is None:
        return tol
    args.uncertainty_source = (
        f"the [covariance] of {args.params} ({len(cov.names)} parameters), spec §6 "
        "tolerances for the others"
    )
    return cov.merged(tol)


def _print_estimate(
    args: argparse.Namespace, res: object, source: str, p_source: str, logmap: LogMap | None
) -> None:
    print(f"input: {source}")
    print(f"parameters: {p_source}")
    if logmap is not None:
        print(f"map: {logmap.source}")
    for line in _summary(res.rows, res.rows, res.counts, res.flagged):  # type: ignore[attr-defined]
        print(line)
    for col, n in res.coerced.items():  # type: ignore[attr-defined]
        # NaN in q_m or n_S is flagged NON_FINITE_INPUT, a NaN time NON_FINITE_TIME (its row
        # keeps its kinematics; the derivatives skip it)
        flag = "flagged NON_FINITE_INPUT"
        if col == (logmap or LogMap()).name("t"):
            flag = "flagged NON_FINITE_TIME"
        print(f"note: {n} non-numeric cell(s) in {col} read as NaN ({flag})")
    for note in res.notes:  # type: ignore[attr-defined]
        print(f"note: {note}")
    if args.force == "none":
        print("contact force: not estimated (F_Cn_est_x/y/z are NaN)")
    else:
        how = "offline, zero-phase"
        if args.online:
            how = "online: one sample at a time, tracking filter; with the rates"
        elif args.causal or args.force == "momentum":
            how = "causal, " + (
                "tracking filter" if args.velocity == "tracking" else "Savitzky-Golay"
            )
        print(
            f"contact force: {args.force} ({how}); F_Cn_est_x/y/z is the tangential part, the "
            "component along the bar is unobservable from the drive"
        )
    if args.uncertainty:
        print(
            "uncertainty: one standard uncertainty of P_Cn, F_Tr, F_Cn_est in *_std columns "
            f"(spec §6 sensors; parameters: {args.uncertainty_source})"
        )
    print(f"output: {args.output}")


_EPILOG_ESTIMATE = """\
Reads a log (CSV, Parquet, LabVIEW TDMS or MATLAB .mat; spec §8 columns t, q_m1, q_m2, n_SA,
n_SB in SI, or a rig's own names and units through --map; other columns pass through),
estimates P_Tr, n_SC, n_SD, T_A..T_D, F_Tr, tau_S, alpha, phi1..3, P_H, P_Cn, the user's
contact force F_Cn_est (its tangential part: the component along the bar is
unobservable from the drive) and a per-row flag, and writes the log with these columns
appended (format by the extension of OUT: {out}).  Bad rows are kept,
with NaN estimates and a flag naming the cause.  Logs of any length are processed in chunks in
bounded memory; a log whose values cannot be SI is refused, naming the column and its probable
unit.

The contact force comes from inverse dynamics on an offline, zero-phase Savitzky-Golay
differentiator (default), the same with the causal differentiator (--causal, as online), or a
generalised-momentum observer (--force momentum, causal, time constant 1/--observer-gain).

examples:
  uhp estimate --example -o example_estimates.csv
  uhp estimate run1.parquet -o run1_estimates.parquet --params my_robot.toml
  uhp estimate run1.csv -o online.csv --force momentum --observer-gain 100
  uhp estimate rig.tdms -o rig_estimates.parquet --map rig_map.toml
"""


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp estimate``."""
    est = verbs.add_parser(
        "estimate",
        help="estimate every sample of a log",
        description="Estimate the kinematics, drive forces and contact force of a log.",
        epilog=_EPILOG_ESTIMATE.format(
            out=formats.extension_list(writable=True, sep=", ", every=True)
        ),
        formatter_class=Formatter,
    )
    inp = est.add_mutually_exclusive_group(required=True)
    inp.add_argument(
        "log", nargs="?", type=Path, metavar="LOG",
        help=f"input log ({formats.extension_list(sep='/')})",
    )  # fmt: skip
    inp.add_argument("--example", action="store_true", help="use the shipped synthetic log")
    est.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="output log")
    est.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    est.add_argument(
        "--force",
        choices=("inverse-dynamics", "momentum", "none"),
        default=None,
        help="contact-force estimator (default: inverse-dynamics; momentum with --online)",
    )
    est.add_argument(
        "--online",
        action="store_true",
        help="what the robot would have estimated live: the online estimator, row by row "
        "(causal, tracking filter, rates alpha_dot, phi1_dot, P_Cn_dot_*; docs/estimators.md)",
    )
    est.add_argument(
        "--causal", action="store_true", help="inverse dynamics with the causal differentiator"
    )
    est.add_argument(
        "--velocity",
        choices=("savgol", "tracking"),
        default="savgol",
        help="causal derivatives (--causal, momentum): the causal Savitzky-Golay fit (default) "
        "or the control-grade tracking filter (20 Hz Butterworth, docs/estimators.md)",
    )
    est.add_argument(
        "--observer-gain",
        type=finite_positive,
        default=None,
        metavar="K",
        help="momentum-observer gain [1/s] (default: uhp.estimators.estimate.MOMENTUM_GAIN, 300)",
    )
    est.add_argument(
        "--uncertainty",
        action="store_true",
        help="add a standard uncertainty column beside each component of P_Cn, F_Tr and "
        "F_Cn_est (P_Cn_x_std ... F_Cn_est_z_std), from the spec §6 sensor noise and the "
        "parameters' covariance (the [covariance] table of --params, else the spec §6 "
        "tolerances); batch inverse dynamics only (docs/estimators.md §10)",
    )
    est.add_argument(
        "--map", type=Path, metavar="MAP.toml",
        help="the log's column names and units (TOML: "
        f"{', '.join(f'[{t}]' for t in map_tables())}; docs/logs.md)",
    )  # fmt: skip
    est.add_argument(
        "--gap-tolerance", type=fraction, default=GAP_TOLERANCE, metavar="R",
        help="a step of t more than this fraction off the sample period is a gap (default "
        f"{GAP_TOLERANCE:g}: 1 %%; host timestamps that jitter need more)",
    )  # fmt: skip
    est.set_defaults(func=cmd_estimate)
