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
    uhp validate [--params FILE] [--truth-seed N] [--out DIR]
                                         the paper's four experiments on the digital twin
    uhp simulate SCENARIO --duration S --out LOG [--params FILE] [--truth-seed N]
                                         one experiment's sensor log (and true_* columns)
    uhp study [--seeds A:B] [--tolerances FILE | --tolerance-scale X] [--scheduler ADDRESS]
              [--workers N] [--out DIR]  the validation over many truth robots, on Dask

Bad input ends with one line ``uhp: error: ...`` on stderr and a non-zero exit status (1; 2 for
a malformed command line), never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import __version__
from ..logmap import LogMap, MapError
from ..params import nominal
from ..readers import LogFormatError
from . import estimate, export, params, simulate, validate
from .common import (
    PARAMETER_UNITS,
    PROG,
    BadInput,
    Formatter,
    csv_choice,
    load_optional_map,
    load_parameters,
    positive_float,
    positive_int,
    progress,
    seed_range,
    truth_seed,
)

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


_EPILOG_IDENTIFY = """\
Identifies parameters from logs (CSV or Parquet, spec §8 columns): the motors' Eq 19
(I_m, B_m, F_c, c_f), torque gain and drum radius from logs with the Pantograph locked at P0
(`uhp simulate excite-motor` on the twin), and the Pantograph's base inertial parameters, the
pretension T0 and the spring split from logs with the handle's force sensor and a free
Pantograph (`uhp simulate excite-workspace` separates T0 from gravity, `uhp simulate
excite-pantograph` adds the user's force), and the geometry (l1, r_p1, l3, L_C = l4 + d1 + l7)
from logs with a position reference: a calibration jig's (columns jig_x, jig_y: the stated
point on the clamped rows; `uhp simulate calibration-jig`) and the inclinometer's (incl_x,
incl_y, free Pantograph).  Logs with F_known_x/y/z (known weights, drums
held: `uhp simulate known-weights`) and with T_meter_A (a tension meter at rest: `uhp simulate
tension-meter`) fix the absolute scales: the spring sums, T0, the force sensor's gains (which
then correct the Pantograph logs) and with them k_t; logs with cables_hooked = 0 (`uhp
simulate cables-unhooked`) give the Pantograph's gravity without the pretension
(docs/identification.md, "Absolute scales").
The motor fit is validated on the second locked
log, the Pantograph fit (all its other logs) on the last of its logs; a kind with one log on
the last 30 % of it.  Writes a complete, valid parameter file: identified values replace those
of --params.

examples:
  uhp identify motor1.parquet motor2.parquet --what motor -o identified.toml
  uhp identify m1.parquet m2.parquet w1.parquet p1.parquet p2.parquet -o identified.toml
  uhp identify m1.parquet m2.parquet w1.parquet p1.parquet p2.parquet jig.parquet -o id.toml
"""


def _cmd_identify(args: argparse.Namespace) -> int:
    from ..identify import (
        IdentificationError,
        annex,
        geometry_logs,
        identify_logs,
        is_locked,
        stages,
    )
    from ..identify.scales import is_tension_log, is_weight_log
    from ..identify.unhooked import is_unhooked_log
    from ..logmap import check_plausible
    from ..params import dump_params

    if args.output.suffix.lower() != ".toml":
        raise BadInput(f"{args.output}: the parameter file must end in .toml")
    p, p_source = load_parameters(args.params)
    logmap = load_optional_map(args.map)
    from .. import io as uhp_io

    logs = [(str(path), uhp_io.read_log(path, logmap, p)) for path in args.logs]
    geometry = "geometry" in stages(args.what, logs)
    with_reference = {n for n, _ in geometry_logs(logs, p)} if geometry else set()
    for name, log in logs:
        check_plausible(log, p, logmap or LogMap(), name)
        if is_weight_log(log) or is_tension_log(log) or is_unhooked_log(log):
            continue
        forced = {"F_Cn_x", "F_Cn_y", "F_Cn_z"} <= set(log.columns)
        if not is_locked(log, p) and not forced and name not in with_reference:
            print(
                f"note: {name}: not used: neither taken with the Pantograph locked at P0 (motor "
                "identification) nor carrying F_Cn_x/y/z (Pantograph identification) nor a "
                "position reference (geometry)"
            )
    try:
        res = identify_logs(logs, p, args.what)
    except IdentificationError as exc:
        raise BadInput(f"cannot identify: {exc}") from exc
    print(f"starting parameters: {p_source}")
    if res.scales is not None:
        print("\nabsolute scales (known weights, tension meter): estimate ± standard error")
        for name, v, se in zip(res.scales.names, res.scales.values, res.scales.std, strict=True):
            print(f"  {name:<22} = {v:.6g} ± {se:.2g}")
        for note in res.scales.notes:
            print(f"  note: {note}")
    if res.unhooked is not None:
        u = res.unhooked
        print(
            "\ncables unhooked (gravity and inertia without the pretension): "
            + ", ".join(
                f"{n} = {v:.5g} ± {e:.2g}"
                for n, v, e in zip(u.names[:4], u.base[:4], u.base_se[:4], strict=True)
            )
            + f"; inclinometer bias(alpha) {np.degrees(u.incl_bias[0]):.3f}°, lag "
            f"{u.lag * 1e3:.1f} ± {u.lag_se * 1e3:.1f} ms"
        )
    if res.motor is not None:
        print("\nmotors (Eq 19), per drum: estimate ± standard error")
        t = res.motor.table()
        for drum, row in t.iterrows():
            print(
                f"  drum {drum}: I_m = {row.I_m:.5g} ± {row.I_m_se:.2g} kg m^2, "
                f"B_m = {row.B_m:.4g} ± {row.B_m_se:.2g} N m s/rad, "
                f"F_c = {row.F_c:.4g} ± {row.F_c_se:.2g} N m, c_f = {row.c_f:.3g} ± "
                f"{row.c_f_se:.2g} s/rad, k_t = {row.k_t:.4g} ± {row.k_t_se:.2g} N m/A, "
                f"r_p1 = {row.r_p1 * 1e3:.4g} ± {row.r_p1_se * 1e3:.2g} mm; "
                f"fit residual {row.rms_residual * 1e3:.3g} mN m"
            )
        for note in res.motor.notes:
            print(f"  note: {note}")
    if res.geometry is not None:
        _print_geometry(res.geometry)
    if res.pantograph is not None:
        pi = res.pantograph
        print("\nPantograph base parameters: estimate ± standard error")
        for name, unit, v, se, ex in zip(
            pi.names, pi.units, pi.base, pi.base_se, pi.excited, strict=True
        ):
            flag = "" if ex else "  (poorly excited)"
            print(f"  {name:<12} = {v: .6g} ± {se:.2g} {unit}{flag}")
        if np.isfinite(pi.pretension):
            print(f"  T0 (pretension) = {pi.pretension:.5g} ± {pi.pretension_se:.2g} N")
        if np.all(np.isfinite(pi.spring_split)):
            k = res.params.drive.k_S
            print(
                "  spring constants (each drum's split of its sum) = "
                + ", ".join(f"k_{c} {v:.5g}" for c, v in zip("ABCD", k, strict=True))
                + " N/m; split δ = "
                + ", ".join(
                    f"{v:+.4g} ± {e:.2g}"
                    for v, e in zip(pi.spring_split, pi.spring_split_se, strict=True)
                )
                + " N/m"
            )
        print(f"  fit residual {pi.rms_residual * 1e3:.3g} mN m over {pi.rows} rows")
        for note in pi.notes:
            print(f"  note: {note}")
    for note in res.notes:
        print(f"note: {note}")
    if res.validation:
        print("\nvalidation on data not used for fitting (RMS prediction error):")
    for kind, v in res.validation.items():
        unit = "N m" if kind == "motor" else "N m (generalised force)"
        print(
            f"  {kind}: {v['identified']:.4g} {unit} with the identified set, "
            f"{v['before']:.4g} before, on {v['log']}"
        )
    args.output.write_text(dump_params(res.params, annex(res)), encoding="utf-8")
    print(f"\nwrote {args.output} (a complete, valid parameter set)")
    return 0


def _print_geometry(cal) -> None:
    """The geometry calibration's estimates and its identifiability analysis."""
    print("\ngeometry (lengths and pulley radii): estimate ± standard error (tolerance)")
    changed = cal.provenance
    for name, v, se, tol in zip(cal.names, cal.values, cal.std, cal.tolerance, strict=True):
        verdict = "identified" if name in cal.identified else "prior"
        if verdict == "prior" and name in changed:
            verdict = "fitted, no accuracy claimed"
        print(f"  {name:<16} = {v * 1e3:.4f} ± {se * 1e6:.2g} µm (±{tol * 1e6:.0f} µm)  {verdict}")
    verdict = "identified" if cal.L_C_identified else "not identified"
    print(f"  L_C = l4 + d1 + l7 = {cal.L_C * 1e3:.4f} mm ± {cal.L_C_std * 1e6:.2g} µm  {verdict}")
    for log, rms in cal.rms.items():
        units = {"jig": "µm", "lock": "µm", "inclinometer": "µrad"}
        parts = [f"{k} {v * 1e6:.3g} {units[k]}" for k, v in rms.items() if np.isfinite(v)]
        print(f"  fit residual (RMS) on {log}: " + ", ".join(parts))
    for note in cal.notes:
        if note.startswith(("not identifiable", "singular")):
            print(f"  note: {note}")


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


def _cmd_control(args: argparse.Namespace) -> int:
    import time

    from .. import exercises as ex
    from ..control_report import write_control_report
    from ..twin.truth import truth_params

    p, p_source = load_parameters(args.params)
    if args.truth_params is None:
        base, base_source = nominal(), "built-in nominal (spec §5)"
    else:
        base, base_source = load_parameters(args.truth_params)
    robot = truth_params(base, args.truth_seed)
    seed = 0 if args.truth_seed is None else args.truth_seed
    if args.params is None and args.identify:  # what uhp validate estimates with
        from ..identify import IdentificationError
        from ..protocol import identify_on_twin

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
        paths = ex.write_control(runs, args.out, meta)
        paths.update(write_control_report(runs, paths["table"], args.out, meta))
    except OSError as exc:
        raise BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
    print(ex.table_markdown(paths["table"]))
    for run in runs:
        for note in run.notes:
            print(f"note: {note}")
    print(f"wrote: {paths['table_md']}, {paths['table_csv']}, {args.out}/logs/, "
          f"{args.out}/figures/, {paths['html']}")  # fmt: skip
    print(f"time: {time.perf_counter() - t0:.1f} s")
    return 0


def _add_control(verbs: argparse._SubParsersAction) -> None:
    """``uhp control``."""
    from ..control import EXERCISES, FEEDBACKS, HEADLINE_FEEDBACKS

    ctl = verbs.add_parser(
        "control",
        help="interaction control on the virtual sensors, against the force sensor (twin)",
        description="Interaction-control exercises on the digital twin (CONTROL.md).",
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
    ctl.set_defaults(func=_cmd_control)


def _add_identify(verbs: argparse._SubParsersAction) -> None:
    """``uhp identify``."""
    ide = verbs.add_parser(
        "identify",
        help="identify motor, geometry and Pantograph parameters from logs",
        description="Identify motor, geometry and Pantograph parameters from logs.",
        epilog=_EPILOG_IDENTIFY,
        formatter_class=Formatter,
    )
    ide.add_argument(
        "logs", nargs="+", type=Path, metavar="LOG", help="logs (.csv/.parquet/.tdms/.mat)"
    )
    ide.add_argument(
        "--what", choices=("motor", "geometry", "pantograph", "all"), default="all",
        help="what to identify (all: motor and pantograph, and geometry when a calibration-jig "
        "log is given)",
    )  # fmt: skip
    ide.add_argument("-o", "--output", type=Path, required=True, metavar="PARAMS.toml")
    ide.add_argument("--params", type=Path, metavar="FILE", help="starting parameter set")
    ide.add_argument(
        "--map", type=Path, metavar="MAP.toml", help="the logs' column names and units"
    )
    ide.set_defaults(func=_cmd_identify)


# ---------------------------------------------------------------------------------------------
# uhp study

_EPILOG_STUDY = """\
Runs, for every truth seed of A:B (half-open: 0:200 is 200 seeds), exactly what
`uhp validate --truth-seed S` runs with the same options, one Dask task per seed: on a local
cluster of one single-threaded worker per core (--workers N), or on an existing Dask cluster
(--scheduler tcp://HOST:PORT; its workers need uhp installed).  Each seed's result is written
to DIR/seeds/ as it completes; rerunning with the same DIR skips the seeds done (Ctrl-C leaves
a valid partial result); a failed task is retried once, then reported with its error.  Writes,
in DIR: per_seed.parquet (one row per seed: every metric against the reference sensor and the
truth, every drawn deviation dev_<name>, wall_s, worker), summary.csv and summary.md (median,
95th percentile, worst and pass rate per metric), sensitivity.csv (which deviation drives each
metric), one_at_a_time.csv (the top ones checked by runs with only that deviation), failures.csv,
figures/*.png and *.svg, study.html.

tolerance file (TOML; fields of uhp.twin.truth.Tolerances, SI units, relative bands as
fractions; the fields left out keep spec §6's values):
  [tolerances]
  length = 0.0001      # machine every length to +-0.1 mm
  k_t = 0.01           # a 1 % torque constant

examples:
  uhp study --seeds 0:8
  uhp study --seeds 0:200 --workers 2 --out runs/study200
  uhp study --seeds 0:200 --tolerances tight.toml --out runs/tight
  uhp study --seeds 0:1000 --scheduler tcp://10.0.0.5:8786 --out runs/cluster
"""


def _study_options(args: argparse.Namespace) -> tuple[object, str, str]:
    from .. import study
    from ..twin.truth import SPEC_TOLERANCES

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
    options = study.StudyOptions(params=p, tolerances=tol, duration=args.duration)
    return options, p_source, tol_source


def _cmd_study(args: argparse.Namespace) -> int:
    if args.scheduler is not None and args.workers is not None:
        raise BadInput("--workers is for the local cluster: with --scheduler, start the workers")
    if args.check_top < 0:
        raise BadInput(f"--check-top must be >= 0, got {args.check_top}")
    try:
        return _run_study(args)
    except KeyboardInterrupt:  # before the tasks ran or while the cluster stopped
        print(f"{PROG}: interrupted; rerun with --out {args.out} to resume", file=sys.stderr)
        return 130


def _run_study(args: argparse.Namespace) -> int:
    from .. import study

    options, p_source, tol_source = _study_options(args)
    meta = {"parameters": p_source, "tolerance source": tol_source,
            "command": " ".join(["uhp", *sys.argv[1:]]), "uhp version": __version__}  # fmt: skip
    try:
        with study.open_client(args.scheduler, args.workers) as client:
            res = study.study(
                client, args.seeds, args.out, options, check_top=args.check_top,
                progress=lambda i, n, _: progress(i, n, "seeds"), meta=meta,
            )  # fmt: skip
    except ValueError as exc:  # a directory of another study
        raise BadInput(str(exc)) from exc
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
    if run.interrupted:
        print(f"\n{PROG}: interrupted: partial result in {args.out}/ (rerun to resume)",
              file=sys.stderr)  # fmt: skip
        return 130
    if run.failures:
        print(f"{PROG}: error: {len(run.failures)} seeds failed (errors in {args.out}/failures.csv"
              "; rerun to retry them)", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _add_study(verbs: argparse._SubParsersAction) -> None:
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
        "--check-top", type=int, default=1, metavar="K",
        help="one-at-a-time runs for the top K robot deviations of each metric (0: none)",
    )  # fmt: skip
    st.set_defaults(func=_cmd_study)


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
    _add_identify(verbs)
    _add_study(verbs)
    _add_control(verbs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``uhp`` command; return the exit status (0 ok, 1 bad input, 2 bad usage)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors: argparse has printed them
        return exc.code if isinstance(exc.code, int) else 2
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. `uhp params show | head`: the reader left, not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes at exit
        return 0
    except (BadInput, LogFormatError, MapError, OSError) as exc:
        if isinstance(exc, OSError) and exc.filename is not None:
            msg = f"{exc.filename}: {exc.strerror or exc}"
        else:
            msg = str(exc)
        print(f"{PROG}: error: {' '.join(msg.split())}", file=sys.stderr)
        return 1
