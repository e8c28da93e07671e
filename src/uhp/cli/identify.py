"""``uhp identify``: motor, geometry and Pantograph parameters, and the absolute scales, from
logs, written as a complete parameter file (docs/identification.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..logs import formats
from ..logs.logmap import LogMap
from .common import BadInput, Formatter, load_optional_map, load_parameters, output_file

__all__ = ["add_parser", "cmd_identify"]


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
(docs/identification.md, "Absolute scales").  A potentiometer sweep (Pantograph locked, each
drum in turn across its potentiometer: `uhp simulate pot-sweep`) calibrates the potentiometers'
nonlinearity against the encoders, first (docs/identification.md, "Potentiometers").
The motor fit is validated on the second locked
log, the Pantograph fit (all its other logs) on the last of its logs; a kind with one log on
the last 30 % of it.  Writes a complete, valid parameter file: identified values replace those
of --params.

examples:
  uhp identify motor1.parquet motor2.parquet --what motor -o identified.toml
  uhp identify m1.parquet m2.parquet w1.parquet p1.parquet p2.parquet -o identified.toml
  uhp identify m1.parquet m2.parquet w1.parquet p1.parquet p2.parquet jig.parquet -o id.toml
  uhp identify pots.parquet --what potentiometers -o identified.toml
"""


def cmd_identify(args: argparse.Namespace) -> int:
    """``uhp identify LOG... -o PARAMS.toml``: identify, print the estimates and their
    validation, write the set; return the exit status (0; bad input raises
    :class:`~uhp.cli.common.BadInput`)."""
    from ..identify import IdentificationError, annex, identify_logs
    from ..model.params import dump_params

    if args.output.suffix.lower() != ".toml":
        raise BadInput(f"{args.output}: the parameter file must end in .toml")
    out = output_file(args.output)  # written beside, renamed when whole
    p, p_source = load_parameters(args.params)
    logmap = load_optional_map(args.map)
    from ..logs import files as uhp_io

    logs = [(str(path), uhp_io.read_log(path, logmap, p)) for path in args.logs]
    _check_logs(logs, p, logmap, args.what)
    try:
        res = identify_logs(logs, p, args.what)
    except IdentificationError as exc:
        raise BadInput(f"cannot identify: {exc}") from exc
    print(f"starting parameters: {p_source}")
    if res.potentiometers is not None:
        _print_potentiometers(res.potentiometers)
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
    with out as path:
        path.write_text(dump_params(res.params, annex(res)), encoding="utf-8")
    print(f"\nwrote {args.output} (a complete, valid parameter set)")
    return 0


def _check_logs(logs, p, logmap, what) -> None:
    """Each log's plausibility (raises), and a note for each log no stage of ``what`` uses."""
    from ..identify import geometry_logs, is_locked, is_pot_sweep, stages
    from ..identify.scales import is_tension_log, is_weight_log
    from ..identify.unhooked import is_unhooked_log
    from ..logs.logmap import check_plausible

    kinds = stages(what, logs, p)
    with_reference = {n for n, _ in geometry_logs(logs, p)} if "geometry" in kinds else set()
    for name, log in logs:
        check_plausible(log, p, logmap or LogMap(), name)
        if is_weight_log(log) or is_tension_log(log) or is_unhooked_log(log):
            continue
        if is_pot_sweep(log, p):
            if "potentiometers" not in kinds:
                print(f"note: {name}: not used: a potentiometer sweep (--what potentiometers)")
            continue
        forced = {"F_Cn_x", "F_Cn_y", "F_Cn_z"} <= set(log.columns)
        if not is_locked(log, p) and not forced and name not in with_reference:
            print(
                f"note: {name}: not used: neither taken with the Pantograph locked at P0 (motor "
                "identification) nor carrying F_Cn_x/y/z (Pantograph identification) nor a "
                "position reference (geometry)"
            )


def _print_potentiometers(maps) -> None:
    """Each potentiometer's map: its order, residual, nonlinearity and calibrated range."""
    print("\npotentiometers (static nonlinearity against the encoders, Pantograph locked):")
    for name, fit in maps:
        lo, hi = fit.x_range
        gap = ""
        if len(fit.offsets) == 2:  # the two flanks of the gear: the backlash at the drum
            a = sorted(fit.offsets.values())
            gap = f", backlash branches {(a[1] - a[0]) * 1e6:.1f} µm apart"
        print(
            f"  {name}: order {fit.order}, residual RMS {fit.residual_rms * 1e6:.1f} µm, "
            f"nonlinearity {fit.map.nonlinearity() * 1e6:.1f} µm over x in [{lo:.2f}, {hi:.2f}]"
            f" ({lo * fit.map.R * 1e3:.1f} to {hi * fit.map.R * 1e3:.1f} mm){gap}"
        )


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


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp identify``."""
    ide = verbs.add_parser(
        "identify",
        help="identify motor, geometry and Pantograph parameters from logs",
        description="Identify motor, geometry and Pantograph parameters from logs.",
        epilog=_EPILOG_IDENTIFY,
        formatter_class=Formatter,
    )
    ide.add_argument(
        "logs", nargs="+", type=Path, metavar="LOG",
        help=f"logs ({formats.extension_list(sep='/')})",
    )  # fmt: skip
    ide.add_argument(
        "--what", choices=("potentiometers", "motor", "geometry", "pantograph", "all"),
        default="all",
        help="what to identify (all: motor and pantograph, geometry when a calibration-jig "
        "log is given, potentiometers when a pot-sweep log is)",
    )  # fmt: skip
    ide.add_argument("-o", "--output", type=Path, required=True, metavar="PARAMS.toml")
    ide.add_argument("--params", type=Path, metavar="FILE", help="starting parameter set")
    ide.add_argument(
        "--map", type=Path, metavar="MAP.toml", help="the logs' column names and units"
    )
    ide.set_defaults(func=cmd_identify)
