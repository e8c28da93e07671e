"""``uhp export-mjcf`` and ``uhp export-c``: the Pantograph as an MJCF (MuJoCo) model, and the
online estimator as a C library (docs/deploy.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import BadInput, Formatter, finite_positive, load_parameters, output_dir, output_file

__all__ = ["add_parser", "cmd_export_c", "cmd_export_mjcf"]


def cmd_export_c(args: argparse.Namespace) -> int:
    """``uhp export-c OUTDIR`` (or ``--params-struct FILE``): write (and with ``--check``
    compile) the C library, or print a set's initialiser; return the exit status (0)."""
    from ..estimators.estimate import MOMENTUM_GAIN
    from ..estimators.online import online_config
    from ..export.cestimator import c_sources_for
    from ..export.clib import CFLAGS, CLibraryError, build, params_initialiser
    from ..model.constants import model

    gain = MOMENTUM_GAIN if args.observer_gain is None else args.observer_gain
    try:
        cfg = online_config(dt=args.dt, force=args.force, gain=gain)
    except ValueError as exc:
        raise BadInput(str(exc)) from exc
    if args.params_struct is not None:
        p, source = load_parameters(args.params_struct)
        print(f"/* uhp_params of {source}, for uhp_set_params (uhp export-c --params-struct) */")
        print(params_initialiser(model(p), cfg), end="")
        return 0
    if args.outdir is None:
        raise BadInput("export-c: give OUTDIR (or --params-struct FILE to print a set)")
    out = output_dir(args.outdir)  # written beside, its files renamed in when all are whole
    p, source = load_parameters(args.params)
    provenance = str(args.params.resolve()) if args.params else source
    files = c_sources_for(p, cfg, provenance)
    lib = None
    try:
        with out as tmp:
            (tmp / "uhp_estimator.h").write_text(files.header, encoding="utf-8")
            (tmp / "uhp_estimator.c").write_text(files.source, encoding="utf-8")
            if args.check:
                lib = out.final_of(build(files, tmp / "build"))
    except OSError as exc:
        raise BadInput(f"{args.outdir}: cannot write: {exc.strerror or exc}") from exc
    except CLibraryError as exc:
        raise BadInput(str(exc)) from exc
    print(f"wrote {args.outdir / 'uhp_estimator.h'} and {args.outdir / 'uhp_estimator.c'}")
    print(f"parameters: {source}; settings: dt {cfg.dt:g} s, force {args.force}")
    if lib is not None:
        print(f"compiled with {' '.join(CFLAGS)}: {lib}")
    return 0


def cmd_export_mjcf(args: argparse.Namespace) -> int:
    """``uhp export-mjcf OUT.xml``: write the MJCF model, print what it holds; return the exit
    status (0)."""
    out: Path = args.output
    if out.suffix.lower() != ".xml":  # also keeps a slip from overwriting a .toml parameter file
        raise BadInput(f"{out}: the output must be an .xml file (MJCF)")
    staged = output_file(out)  # written beside, renamed when whole
    p, p_source = load_parameters(args.params)
    from ..export import mjcf

    xml = mjcf.pantograph_mjcf(p, tendons=not args.no_tendons)
    try:
        with staged as path:
            path.write_text(xml, encoding="utf-8")
    except OSError as exc:
        raise BadInput(f"{out}: cannot write: {exc.strerror or exc}") from exc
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


_EPILOG_EXPORT_MJCF = """\
Writes an MJCF (MuJoCo XML) model of the Pantograph built from the parameter set (SI units):
the actuated bar E1-E3 (one body) on two hinges at P_E (alpha about y, then phi1), E4 hinged
to it at P_G, E5 on two hinges at P_I, and a connect equality that closes the four-bar at P_H
(5 hinges - 3 = 2 DoF); masses, centres of mass and inertias of spec §5; gravity -g e_z; sites
P_Tr and P_Cn on the bar.  qpos0 is the rest pose.  Unless --no-tendons, the four cables A-D
are passive spatial tendons from P_Tr over their pulleys.  Writing needs no MuJoCo; loading
does (pip install 'uhp[mujoco]').  In Python: uhp.export.mjcf.pantograph_mjcf,
uhp.export.mjcf.load_model.

examples:
  uhp export-mjcf uhp.xml
  uhp export-mjcf robot.xml --params my_robot.toml --no-tendons
"""


def _add_export_mjcf(verbs: argparse._SubParsersAction) -> None:
    """``uhp export-mjcf``."""
    exp = verbs.add_parser(
        "export-mjcf",
        help="write an MJCF (MuJoCo) model of the Pantograph",
        description="Write an MJCF (MuJoCo XML) model of the Pantograph.",
        epilog=_EPILOG_EXPORT_MJCF,
        formatter_class=Formatter,
    )
    exp.add_argument("output", type=Path, metavar="OUT.xml", help="MJCF file to write")
    exp.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    exp.add_argument("--no-tendons", action="store_true", help="leave out the four cables")
    exp.set_defaults(func=cmd_export_mjcf)


def _add_export_c(verbs: argparse._SubParsersAction) -> None:
    """``uhp export-c``."""
    exp = verbs.add_parser(
        "export-c",
        help="write the online estimator as a C library",
        description="Write uhp_estimator.h and uhp_estimator.c: the online estimator in C99 "
        "(nothing but <math.h>, no allocation, no global state), generated from uhp's kernels, "
        "with a parameter set baked in (docs/deploy.md).",
        formatter_class=Formatter,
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
        "--dt", type=finite_positive, default=1e-3, metavar="S", help="loop period (default 1e-3)"
    )
    exp.add_argument(
        "--force",
        choices=("momentum", "inverse-dynamics"),
        default="momentum",
        help="contact-force estimator (default: momentum)",
    )
    exp.add_argument(
        "--observer-gain",
        type=finite_positive,
        default=None,
        metavar="K",
        help="momentum-observer gain [1/s] (default: uhp.estimators.estimate.MOMENTUM_GAIN, 300)",
    )
    exp.add_argument(
        "--check", action="store_true", help="also compile it here (OUTDIR/build) as a check"
    )
    exp.set_defaults(func=cmd_export_c)


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp export-mjcf`` and ``uhp export-c``, in that order."""
    _add_export_mjcf(verbs)
    _add_export_c(verbs)
