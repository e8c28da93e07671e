"""The ``uhp`` command (thin: it parses arguments and calls the library).

Verbs::

    uhp params show [FILE] [--d1-zero]   every parameter with its unit, and derived quantities
    uhp params check FILE                validate a parameter file: "ok" or the reason
    uhp estimate LOG -o OUT [--params FILE]
    uhp estimate --example -o OUT        estimate every sample of a log (spec §8)
    uhp export-mjcf OUT.xml [--params FILE] [--no-tendons]
                                         MJCF (MuJoCo) model of the Pantograph
    uhp validate [--params FILE] [--truth-seed N] [--out DIR]
                                         the paper's four experiments on the digital twin
    uhp simulate SCENARIO --duration S --out LOG [--params FILE] [--truth-seed N]
                                         one experiment's sensor log (and true_* columns)

Bad input ends with one line ``uhp: error: ...`` on stderr and a non-zero exit status (1; 2 for
a malformed command line), never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path

import numpy as np

from . import __version__, mjcf
from . import io as uhp_io
from .estimate import MOMENTUM_GAIN
from .flags import Flag
from .params import (
    PARAM_UNITS,
    ParameterError,
    Params,
    derived_quantities,
    load_params,
    nominal,
)
from .params import nominal_d1_zero as _nominal_d1_zero

__all__ = ["PARAMETER_UNITS", "build_parser", "main"]

PROG = "uhp"

#: SI unit of every parameter, by dotted name (``-`` for dimensionless).
PARAMETER_UNITS = PARAM_UNITS  # the parameter set's own table (uhp.params)

_SECTIONS = ("drive", "motor", "pantograph", "workspace")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keep the hand-formatted examples of the epilogs."""


def _fmt_value(v: object) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return repr(v)


def _print_params(p: Params, source: str) -> None:
    print(f"parameters: {source}")
    for sec in _SECTIONS:
        obj = getattr(p, sec)
        print(f"[{sec}]")
        for f in fields(obj):
            unit = PARAMETER_UNITS.get(f"{sec}.{f.name}", "?")
            print(f"  {f.name:<9} = {_fmt_value(getattr(obj, f.name)):<24} [{unit}]")
    print("derived quantities:")
    for name, (value, unit, what) in derived_quantities(p).items():
        print(f"  {name:<11} = {value:<10.6g} [{unit}]  {what}")


class _BadInput(Exception):
    """Bad input, reported by :func:`main` as one line ``uhp: error: <message>``."""


def _load(path: Path | None, d1_zero: bool = False) -> tuple[Params, str]:
    if path is not None:
        try:
            return load_params(path), str(path)
        except ParameterError as exc:
            # Name the file, unless the error already is about the file itself.
            msg = str(exc) if exc.name == str(path) else f"{path}: {exc}"
            raise _BadInput(msg) from exc
    if d1_zero:
        return _nominal_d1_zero(), "built-in nominal, d1 = 0 variant (spec §5)"
    return nominal(), "built-in nominal (spec §5)"


def _cmd_params_show(args: argparse.Namespace) -> int:
    p, source = _load(args.file, args.d1_zero)
    _print_params(p, source)
    return 0


def _cmd_params_check(args: argparse.Namespace) -> int:
    _load(args.file)  # a bad file is reported by main
    print("ok")
    return 0


def _summary(n_in: int, out_rows: int, counts: dict[Flag, int], n_flagged: int) -> list[str]:
    lines = [
        f"rows read: {n_in}, rows written: {out_rows}",
        f"rows flagged: {n_flagged} ({n_in - n_flagged} good)",
    ]
    width = max(len(f.name or "") for f in Flag)
    lines += [f"  {f.name:<{width}}  {counts[f]}" for f in Flag]
    return lines


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def _cmd_estimate(args: argparse.Namespace) -> int:
    uhp_io.log_format(args.output)  # refuse a bad output name before doing any work
    p, p_source = _load(args.params)
    if args.example:
        with uhp_io.example_log() as path:
            df = uhp_io.read_log(path)
        source = f"shipped synthetic example ({uhp_io.EXAMPLE_LOG})"
    else:
        df = uhp_io.read_log(args.log)
        source = str(args.log)
    if args.online and (args.causal or args.velocity != "savgol" or args.force == "none"):
        raise _BadInput(
            "--online is causal with its own velocity (the tracking filter) and a force "
            "estimator: leave out --causal, --velocity and --force none"
        )
    args.force = args.force or ("momentum" if args.online else "inverse-dynamics")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", uhp_io.ReplacedColumnsWarning)
        if args.online:
            out, counts = uhp_io.estimate_log_online(
                p, df, force=args.force, gain=args.observer_gain
            )
        else:
            force = None if args.force == "none" else args.force
            out, counts = uhp_io.estimate_log(
                p, df, force=force, causal=args.causal, gain=args.observer_gain,
                velocity=args.velocity,
            )  # fmt: skip
    try:
        uhp_io.write_log(out, args.output)
    except OSError as exc:
        raise _BadInput(f"{args.output}: cannot write: {exc.strerror or exc}") from exc

    print(f"input: {source}")
    print(f"parameters: {p_source}")
    n_flagged = int((out["flag"].to_numpy() != 0).sum())
    for line in _summary(len(df), len(out), counts, n_flagged):
        print(line)
    for col, n in df.attrs.get("coerced", {}).items():
        print(f"note: {n} non-numeric cell(s) in {col} read as NaN (flagged NON_FINITE_INPUT)")
    for w in caught:
        print(f"note: {w.message}")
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
    print(f"output: {args.output}")
    return 0


def _cmd_export_c(args: argparse.Namespace) -> int:
    from .clib import CFLAGS, CLibraryError, build, params_initialiser
    from .model import model
    from .online import c_sources_for, online_config

    try:
        cfg = online_config(dt=args.dt, force=args.force, gain=args.observer_gain)
    except ValueError as exc:
        raise _BadInput(str(exc)) from exc
    if args.params_struct is not None:
        p, source = _load(args.params_struct)
        print(f"/* uhp_params of {source}, for uhp_set_params (uhp export-c --params-struct) */")
        print(params_initialiser(model(p), cfg), end="")
        return 0
    if args.outdir is None:
        raise _BadInput("export-c: give OUTDIR (or --params-struct FILE to print a set)")
    p, source = _load(args.params)
    provenance = str(args.params.resolve()) if args.params else source
    files = c_sources_for(p, cfg, provenance)
    try:
        args.outdir.mkdir(parents=True, exist_ok=True)
        (args.outdir / "uhp_estimator.h").write_text(files.header, encoding="utf-8")
        (args.outdir / "uhp_estimator.c").write_text(files.source, encoding="utf-8")
    except OSError as exc:
        raise _BadInput(f"{args.outdir}: cannot write: {exc.strerror or exc}") from exc
    print(f"wrote {args.outdir / 'uhp_estimator.h'} and {args.outdir / 'uhp_estimator.c'}")
    print(f"parameters: {source}; settings: dt {cfg.dt:g} s, force {args.force}")
    if args.check:
        try:
            lib = build(files, args.outdir / "build")
        except CLibraryError as exc:
            raise _BadInput(str(exc)) from exc
        print(f"compiled with {' '.join(CFLAGS)}: {lib}")
    return 0


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    out: Path = args.output
    if out.suffix.lower() != ".xml":  # also keeps a slip from overwriting a .toml parameter file
        raise _BadInput(f"{out}: the output must be an .xml file (MJCF)")
    p, p_source = _load(args.params)
    xml = mjcf.pantograph_mjcf(p, tendons=not args.no_tendons)
    try:
        out.write_text(xml, encoding="utf-8")
    except OSError as exc:
        raise _BadInput(f"{out}: cannot write: {exc.strerror or exc}") from exc
    print(f"parameters: {p_source}")
    print(
        "model: bar E1-E3 on a universal joint at P_E, E4 hinged at P_G, E5 on a universal "
        "joint at P_I, connect at P_H (5 hinges - 3 = 2 DoF)"
    )
    print(f"qpos: {', '.join(mjcf.JOINT_NAMES)} (qpos0 = rest pose)")
    tendons = "none" if args.no_tendons else ", ".join(mjcf.CABLE_NAMES) + " over the pulleys"
    print(f"tendons: {tendons}")
    print(f"output: {out}  (load: mujoco.MjModel.from_xml_path({str(out)!r}))")
    return 0


_EPILOG_MAIN = """\
examples:
  uhp validate
  uhp params show
  uhp estimate --example -o example_estimates.csv
  uhp <verb> --help
"""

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

_EPILOG_ESTIMATE = """\
Reads a log (CSV or Parquet, spec §8 columns t, q_m1, q_m2, n_SA, n_SB; other columns pass
through), estimates P_Tr, n_SC, n_SD, T_A..T_D, F_Tr, tau_S, alpha, phi1..3, P_H, P_Cn, the
user's contact force F_Cn_est (its tangential part: the component along the bar is
unobservable from the drive) and a per-row flag, and writes the log with these columns
appended (format by the extension of OUT: .csv, .parquet, .pq).  Bad rows are kept, with NaN
estimates and a flag naming the cause.

The contact force comes from inverse dynamics on an offline, zero-phase Savitzky-Golay
differentiator (default), the same with the causal differentiator (--causal, as online), or a
generalised-momentum observer (--force momentum, causal, time constant 1/--observer-gain).

examples:
  uhp estimate --example -o example_estimates.csv
  uhp estimate run1.parquet -o run1_estimates.parquet --params my_robot.toml
  uhp estimate run1.csv -o online.csv --force momentum --observer-gain 100
"""


_EPILOG_EXPORT_MJCF = """\
Writes an MJCF (MuJoCo XML) model of the Pantograph built from the parameter set (SI units):
the actuated bar E1-E3 (one body) on two hinges at P_E (alpha about y, then phi1), E4 hinged
to it at P_G, E5 on two hinges at P_I, and a connect equality that closes the four-bar at P_H
(5 hinges - 3 = 2 DoF); masses, centres of mass and inertias of spec §5; gravity -g e_z; sites
P_Tr and P_Cn on the bar.  qpos0 is the rest pose.  Unless --no-tendons, the four cables A-D
are passive spatial tendons from P_Tr over their pulleys.  Writing needs no MuJoCo; loading
does (pip install 'uhp[mujoco]').  In Python: uhp.mjcf.pantograph_mjcf, uhp.mjcf.load_model.

examples:
  uhp export-mjcf uhp.xml
  uhp export-mjcf robot.xml --params my_robot.toml --no-tendons
"""


_EPILOG_VALIDATE = """\
Runs the paper's four validation experiments (kinematics, drive, pantograph, whole; spec §7)
on the digital twin: a truth robot that differs from the parameter set by the spec's seeded
tolerances, logged through the spec §6 sensors, estimated with the parameter set.  Prints one
row per paper result (the paper's figure, uhp against the simulated reference sensor as the
paper measured, uhp against the truth, and whether the paper is beaten) and writes, in DIR:
table.md, table.csv, logs/<experiment>.parquet, figures/*.png and *.svg, report.html.

examples:
  uhp validate
  uhp validate --truth-seed 3 --out runs/seed3
  uhp validate --params my_robot.toml --truth-seed none
  uhp validate --params identified.toml --truth-params nominal --truth-seed 0
"""

_EPILOG_SIMULATE = """\
Simulates one experiment of spec §7 on the digital twin and writes its sensor log (spec §8
columns) with the true signals in true_* columns, for use with `uhp estimate`.

examples:
  uhp simulate whole --duration 20 --out whole.parquet
  uhp simulate pantograph --duration 5 --out p.csv --truth-seed 2
"""


def _truth_seed(text: str) -> int | None:
    if text.lower() == "none":
        return None
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer or 'none': {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def _progress(i: int, n: int, name: str) -> None:
    width = 24
    done = width * i // n
    end = "\n" if i == n else ""
    label = "done" if i == n else f"running {name}"
    print(
        f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label:<20}",
        end=end,
        file=sys.stderr,
        flush=True,
    )


def _cmd_validate(args: argparse.Namespace) -> int:
    import time

    from . import validation
    from .report import write_report

    p, p_source = _load(args.params)
    if args.truth_params is None:
        base, base_source = p, p_source
    elif str(args.truth_params) == "nominal":
        base, base_source = nominal(), "built-in nominal (spec §5)"
    else:
        base, base_source = _load(args.truth_params)
    t0 = time.perf_counter()
    results = validation.run_all(
        p, args.truth_seed, truth_base=base, duration=args.duration, progress=_progress
    )
    meta = {
        "parameters (estimators)": p_source,
        "truth robot": f"{base_source} with the seeded tolerances",
        "truth seed": "none (nominal robot)" if args.truth_seed is None else args.truth_seed,
        "command": " ".join(["uhp", *sys.argv[1:]]) if sys.argv else "uhp validate",
        "uhp version": __version__,
        "simulation and estimation time": f"{time.perf_counter() - t0:.1f} s",
    }
    try:
        table, paths = validation.write_validation(results, args.out)
        paths.update(write_report(results, table, p, args.out, meta=meta))  # results: the truth
    except OSError as exc:
        raise _BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
    print(validation.table_markdown(table))
    in_paper = ~table["quantity"].str.contains("not in the paper")
    paper = table.loc[in_paper, "beats_paper"].dropna()
    extra = table.loc[~in_paper, "beats_paper"].dropna()
    print(
        f"\npaper results beaten: {int(paper.sum())} of {len(paper)}; "
        f"further targets met: {int(extra.sum())} of {len(extra)}"
    )
    print(f"parameters: {p_source}; truth robot: {base_source}, seed {meta['truth seed']}")
    print(
        f"wrote: {paths['table_md']}, {paths['table_csv']}, {args.out}/logs/, "
        f"{args.out}/figures/, {paths.get('html', args.out / 'report.html')}"
    )
    print(f"time: {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .twin import scenarios
    from .twin.logs import simulate_log
    from .twin.sensors import SPEC_SENSORS
    from .twin.truth import truth_params

    uhp_io.log_format(args.out)
    if not args.duration > 0:
        raise _BadInput(f"--duration must be positive, got {args.duration}")
    p, p_source = _load(args.params)
    robot = truth_params(p, args.truth_seed)
    seed = 0 if args.truth_seed is None else args.truth_seed
    excitations = {
        "excite-motor": scenarios.motor_excitation,
        "excite-pantograph": scenarios.pantograph_excitation,
        "excite-workspace": scenarios.workspace_excitation,
    }
    scenario = args.scenario
    if scenario in excitations:
        scenario = excitations[scenario](robot.params, duration=args.duration, seed=seed)
    log = simulate_log(
        scenario, robot, SPEC_SENSORS, seed=seed, duration=args.duration, noise_seed=args.noise_seed
    )
    try:
        uhp_io.write_log(log, args.out)
    except OSError as exc:
        raise _BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
    print(f"scenario: {args.scenario}, {args.duration:g} s at 1 kHz ({len(log)} rows)")
    print(f"robot: truth seed {args.truth_seed} of {p_source}")
    print(f"output: {args.out}")
    return 0


_EPILOG_IDENTIFY = """\
Identifies parameters from logs (CSV or Parquet, spec §8 columns): the motors' Eq 19
(I_m, B_m, F_c, c_f), torque gain and drum radius from logs with the Pantograph locked at P0
(`uhp simulate excite-motor` on the twin), and the Pantograph's base inertial parameters, the
pretension T0 and the spring split from logs with the handle's force sensor and a free
Pantograph (`uhp simulate excite-workspace` separates T0 from gravity, `uhp simulate
excite-pantograph` adds the user's force).  The motor fit is validated on the second locked
log, the Pantograph fit (all its other logs) on the last of its logs; a kind with one log on
the last 30 % of it.  Writes a complete, valid parameter file: identified values replace those
of --params.

examples:
  uhp identify motor1.parquet motor2.parquet --what motor -o identified.toml
  uhp identify m1.parquet m2.parquet w1.parquet p1.parquet p2.parquet -o identified.toml
"""


def _cmd_identify(args: argparse.Namespace) -> int:
    from .identify import IdentificationError, identify_logs
    from .params import dump_params

    if args.output.suffix.lower() != ".toml":
        raise _BadInput(f"{args.output}: the parameter file must end in .toml")
    p, p_source = _load(args.params)
    logs = [(str(path), uhp_io.read_log(path)) for path in args.logs]
    try:
        res = identify_logs(logs, p, args.what)
    except IdentificationError as exc:
        raise _BadInput(f"cannot identify: {exc}") from exc
    print(f"starting parameters: {p_source}")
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
    print("\nvalidation on data not used for fitting (RMS prediction error):")
    for kind, v in res.validation.items():
        unit = "N m" if kind == "motor" else "N m (generalised force)"
        print(
            f"  {kind}: {v['identified']:.4g} {unit} with the identified set, "
            f"{v['before']:.4g} before, on {v['log']}"
        )
    args.output.write_text(dump_params(res.params), encoding="utf-8")
    print(f"\nwrote {args.output} (a complete, valid parameter set)")
    return 0


def _add_params(verbs: argparse._SubParsersAction) -> None:
    """``uhp params show`` and ``uhp params check``."""
    params = verbs.add_parser(
        "params", help="show or check a parameter set", description="Show or check a "
        "parameter set (TOML, spec §5).", formatter_class=_Formatter, epilog=_EPILOG_PARAMS
    )  # fmt: skip
    params_verbs = params.add_subparsers(dest="action", required=True, metavar="ACTION")
    show = params_verbs.add_parser(
        "show",
        help="print every parameter with its unit, and the derived quantities",
        description="Print every parameter with its unit, and the derived quantities.",
        epilog=_EPILOG_SHOW,
        formatter_class=_Formatter,
    )
    src = show.add_mutually_exclusive_group()
    src.add_argument("file", nargs="?", type=Path, metavar="FILE", help="parameter file (TOML)")
    src.add_argument("--d1-zero", action="store_true", help="the shipped d1 = 0 variant")
    show.set_defaults(func=_cmd_params_show)
    check = params_verbs.add_parser(
        "check",
        help="validate a parameter file",
        description="Validate a parameter file: print 'ok', or the reason and exit 1.",
        epilog=_EPILOG_CHECK,
        formatter_class=_Formatter,
    )
    check.add_argument("file", type=Path, metavar="FILE", help="parameter file (TOML)")
    check.set_defaults(func=_cmd_params_check)


def _add_estimate(verbs: argparse._SubParsersAction) -> None:
    """``uhp estimate``."""
    est = verbs.add_parser(
        "estimate",
        help="estimate every sample of a log",
        description="Estimate the kinematics, drive forces and contact force of a log.",
        epilog=_EPILOG_ESTIMATE,
        formatter_class=_Formatter,
    )
    inp = est.add_mutually_exclusive_group(required=True)
    inp.add_argument("log", nargs="?", type=Path, metavar="LOG", help="input log (.csv/.parquet)")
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
        type=_positive_float,
        default=MOMENTUM_GAIN,
        metavar="K",
        help=f"momentum-observer gain [1/s] (default {MOMENTUM_GAIN:g})",
    )
    est.set_defaults(func=_cmd_estimate)


def _add_export_mjcf(verbs: argparse._SubParsersAction) -> None:
    """``uhp export-mjcf``."""
    exp = verbs.add_parser(
        "export-mjcf",
        help="write an MJCF (MuJoCo) model of the Pantograph",
        description="Write an MJCF (MuJoCo XML) model of the Pantograph.",
        epilog=_EPILOG_EXPORT_MJCF,
        formatter_class=_Formatter,
    )
    exp.add_argument("output", type=Path, metavar="OUT.xml", help="MJCF file to write")
    exp.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    exp.add_argument("--no-tendons", action="store_true", help="leave out the four cables")
    exp.set_defaults(func=_cmd_export_mjcf)


def _add_export_c(verbs: argparse._SubParsersAction) -> None:
    """``uhp export-c``."""
    exp = verbs.add_parser(
        "export-c",
        help="write the online estimator as a C library",
        description="Write uhp_estimator.h and uhp_estimator.c: the online estimator in C99 "
        "(nothing but <math.h>, no allocation, no global state), generated from uhp's kernels, "
        "with a parameter set baked in (docs/deploy.md).",
        formatter_class=_Formatter,
    )
    exp.add_argument("outdir", nargs="?", type=Path, metavar="OUTDIR", help="directory to write")
    exp.add_argument("--params", type=Path, metavar="FILE", help="parameter set to bake in")
    exp.add_argument(
        "--params-struct",
        type=Path,
        metavar="FILE",
        help="print FILE's set as a C initialiser of uhp_params (for uhp_set_params) instead",
    )
    exp.add_argument(
        "--dt", type=_positive_float, default=1e-3, metavar="S", help="loop period (default 1e-3)"
    )
    exp.add_argument(
        "--force",
        choices=("momentum", "inverse-dynamics"),
        default="momentum",
        help="contact-force estimator (default: momentum)",
    )
    exp.add_argument(
        "--observer-gain",
        type=_positive_float,
        default=MOMENTUM_GAIN,
        metavar="K",
        help=f"momentum-observer gain [1/s] (default {MOMENTUM_GAIN:g})",
    )
    exp.add_argument(
        "--check", action="store_true", help="also compile it here (OUTDIR/build) as a check"
    )
    exp.set_defaults(func=_cmd_export_c)


def _add_validate(verbs: argparse._SubParsersAction) -> None:
    """``uhp validate``."""
    val = verbs.add_parser(
        "validate",
        help="run the paper's four validation experiments on the digital twin",
        description="Run the paper's four validation experiments on the digital twin.",
        epilog=_EPILOG_VALIDATE,
        formatter_class=_Formatter,
    )
    val.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    val.add_argument(
        "--truth-seed",
        type=_truth_seed,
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
        help="parameter set the truth robot is drawn around ('nominal' for the built-in set; "
        "default: the --params set). Use it to judge identified parameters.",
    )  # fmt: skip
    val.add_argument(
        "--duration", type=_positive_float, default=20.0, metavar="S",
        help="seconds logged per experiment (default 20, the paper's four 5 s periods)",
    )  # fmt: skip
    val.set_defaults(func=_cmd_validate)


_EPILOG_CONTROL = """\
Runs the interaction-control exercises of CONTROL.md §5 (guidance, transparency, admittance,
assist, coupled_stability, safety) on the digital twin, each law on each feedback source
(virtual: the online estimator alone; sensor: the handle's force sensor; truth: the twin's true
signals, the bound), and prints the comparison table.  The controllers use --params (default:
the built-in nominal set, which uhp validate estimates with); the truth robot is drawn around
--truth-params (default: the nominal set) with the spec's tolerances (--truth-seed).  Writes
DIR/table.csv, DIR/table.md and DIR/logs/*.parquet (the true signals, the readings and the
controller's set points, feedback and safety mode), DIR/figures/ and DIR/report.html.

examples:
  uhp control
  uhp control --exercise guidance,transparency --feedback virtual,sensor --truth-seed 2
  uhp control --params identified.toml --out control-identified
"""


def _csv_choice(choices: tuple[str, ...], what: str):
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


def _cmd_control(args: argparse.Namespace) -> int:
    import time

    from . import exercises as ex
    from .control_report import write_control_report
    from .twin.truth import truth_params

    p, p_source = _load(args.params)
    if args.truth_params is None:
        base, base_source = nominal(), "built-in nominal (spec §5)"
    else:
        base, base_source = _load(args.truth_params)
    robot = truth_params(base, args.truth_seed)
    seed = 0 if args.truth_seed is None else args.truth_seed
    seed_text = "none (nominal robot)" if args.truth_seed is None else args.truth_seed
    print(f"controllers: {p_source}; truth robot: {base_source} with the spec's tolerances, "
          f"seed {seed_text}")  # fmt: skip
    t0 = time.perf_counter()
    runs = ex.run_all(p, robot, exercises=args.exercise, feedbacks=args.feedback, seed=seed,
                      progress=_progress)  # fmt: skip
    meta = {"controllers' parameters": p_source,
            "truth robot": f"{base_source} with the spec's tolerances, seed {seed_text}",
            "command": " ".join(["uhp", *sys.argv[1:]]) if sys.argv else "uhp control",
            "uhp version": __version__,
            "simulation time": f"{time.perf_counter() - t0:.1f} s"}  # fmt: skip
    try:
        paths = ex.write_control(runs, args.out, meta)
        paths.update(write_control_report(runs, paths["table"], args.out, meta))
    except OSError as exc:
        raise _BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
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
    from .control.controller import FEEDBACKS, HEADLINE_FEEDBACKS
    from .exercises import EXERCISES

    ctl = verbs.add_parser(
        "control",
        help="interaction control on the virtual sensors, against the force sensor (twin)",
        description="Interaction-control exercises on the digital twin (CONTROL.md).",
        epilog=_EPILOG_CONTROL,
        formatter_class=_Formatter,
    )
    ctl.add_argument(
        "--exercise", type=_csv_choice(EXERCISES, "exercise"), default=list(EXERCISES),
        metavar="A,B,...", help=f"exercises to run (default all: {','.join(EXERCISES)})",
    )  # fmt: skip
    ctl.add_argument(
        "--feedback", type=_csv_choice(FEEDBACKS, "feedback"), default=list(HEADLINE_FEEDBACKS),
        metavar="F,...", help=f"feedback sources, of {','.join(FEEDBACKS)} (default "
        f"{','.join(HEADLINE_FEEDBACKS)})",
    )  # fmt: skip
    ctl.add_argument(
        "--truth-seed", type=_truth_seed, default=0, metavar="N",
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


def _add_simulate(verbs: argparse._SubParsersAction) -> None:
    """``uhp simulate``."""
    sim = verbs.add_parser(
        "simulate",
        help="simulate one experiment and write its sensor log",
        description="Simulate one experiment on the digital twin and write its sensor log.",
        epilog=_EPILOG_SIMULATE,
        formatter_class=_Formatter,
    )
    sim.add_argument(
        "scenario",
        choices=(
            "kinematics",
            "drive",
            "pantograph",
            "whole",
            "excite-motor",
            "excite-pantograph",
            "excite-workspace",
        ),
        metavar="SCENARIO",
        help="kinematics, drive, pantograph, whole (spec §7), or the identification "
        "excitations excite-motor (Pantograph locked), excite-pantograph (the user moves the "
        "handle) and excite-workspace (the drums sweep the workspace, nobody at the handle)",
    )
    sim.add_argument("--duration", type=float, required=True, metavar="S", help="seconds to log")
    sim.add_argument("--out", type=Path, required=True, metavar="LOG", help="log (.csv/.parquet)")
    sim.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    sim.add_argument(
        "--truth-seed", type=_truth_seed, default=0, metavar="N",
        help="seed of the truth robot (and of the noise, unless --noise-seed)",
    )  # fmt: skip
    sim.add_argument("--noise-seed", type=int, metavar="N", help="seed of the sensor noise")
    sim.set_defaults(func=_cmd_simulate)


def _add_identify(verbs: argparse._SubParsersAction) -> None:
    """``uhp identify``."""
    ide = verbs.add_parser(
        "identify",
        help="identify motor and Pantograph parameters from logs",
        description="Identify motor and Pantograph parameters from logs.",
        epilog=_EPILOG_IDENTIFY,
        formatter_class=_Formatter,
    )
    ide.add_argument("logs", nargs="+", type=Path, metavar="LOG", help="logs (.csv/.parquet)")
    ide.add_argument(
        "--what", choices=("motor", "pantograph", "all"), default="all", help="what to identify"
    )
    ide.add_argument("-o", "--output", type=Path, required=True, metavar="PARAMS.toml")
    ide.add_argument("--params", type=Path, metavar="FILE", help="starting parameter set")
    ide.set_defaults(func=_cmd_identify)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``uhp`` command."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Universal Haptic Pantograph (ARM mode) model: parameters and estimators.",
        epilog=_EPILOG_MAIN,
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    _add_params(verbs)
    _add_estimate(verbs)
    _add_export_mjcf(verbs)
    _add_export_c(verbs)
    _add_validate(verbs)
    _add_simulate(verbs)
    _add_identify(verbs)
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
    except (_BadInput, uhp_io.LogFormatError, OSError) as exc:
        if isinstance(exc, OSError) and exc.filename is not None:
            msg = f"{exc.filename}: {exc.strerror or exc}"
        else:
            msg = str(exc)
        print(f"{PROG}: error: {' '.join(msg.split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
