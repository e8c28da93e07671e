"""``uhp simulate``: one experiment (spec §7), identification excitation or absolute-scale
procedure on the digital twin, written as a sensor log with the true signals (docs/twin.md)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..logs import formats
from .common import (
    MAX_DURATION,
    BadInput,
    Formatter,
    load_parameters,
    output_file,
    truth_seed,
)

__all__ = ["add_parser", "cmd_simulate"]


_EPILOG_SIMULATE = """\
Simulates one experiment of spec §7 on the digital twin and writes its sensor log (spec §8
columns) with the true signals in true_* columns, for use with `uhp estimate`.

examples:
  uhp simulate whole --duration 20 --out whole.parquet
  uhp simulate pantograph --duration 5 --out p.csv --truth-seed 2
  uhp simulate known-weights --duration 160 --out w.parquet --truth-seed 2 --robot-sensors
  uhp simulate tension-meter --duration 5 --out t.parquet --truth-seed 2 --robot-sensors
  uhp simulate cables-unhooked --duration 40 --out u.parquet --truth-seed 2 --robot-sensors
  uhp simulate calibration-jig --duration 39 --out jig.parquet   # 13 points, 3 s each
  uhp simulate pot-sweep --duration 120 --out pots.parquet --backlash 0.3

--robot-sensors gives every log of a truth seed the same sensor errors (one physical set of
sensors), so that the force-sensor calibration of known-weights carries over to the others.
--backlash gives the truth robot's gears that play at the drum (the encoders read the motor
side; default 0, the spec's robot).
"""


def cmd_simulate(args: argparse.Namespace) -> int:
    """``uhp simulate SCENARIO --duration S --out LOG``: write the log; return the exit status
    (0; bad input raises :class:`~uhp.cli.common.BadInput`)."""
    from ..logs import files as uhp_io
    from ..model.sensors import BACKLASH_MAX, SPEC_SENSORS
    from ..twin import scenarios
    from ..twin.logs import simulate_log
    from ..twin.procedures import PROCEDURES, procedure_log, robot_sensor_errors
    from ..twin.truth import truth_params

    formats.writer_of(args.out)  # refuse a bad output before any work
    if not (0 < args.duration <= MAX_DURATION):  # also NaN and inf
        raise BadInput(
            f"--duration must be positive and at most {MAX_DURATION:g} s, got {args.duration}"
        )
    if args.noise_seed is not None and not 0 <= args.noise_seed < 2**63:
        raise BadInput(f"--noise-seed must be a non-negative integer, got {args.noise_seed}")
    if not 0.0 <= args.backlash <= math.degrees(BACKLASH_MAX):  # also NaN and inf
        raise BadInput(
            f"--backlash must be in [0, {math.degrees(BACKLASH_MAX):g}] degrees at the drum, "
            f"got {args.backlash}"
        )
    out = output_file(args.out)  # written beside, renamed when whole
    p, p_source = load_parameters(args.params)
    robot = truth_params(p, args.truth_seed, backlash=math.radians(args.backlash))
    seed = 0 if args.truth_seed is None else args.truth_seed
    excitations = {
        "excite-motor": scenarios.motor_excitation,
        "excite-pantograph": scenarios.pantograph_excitation,
        "excite-workspace": scenarios.workspace_excitation,
        "calibration-jig": scenarios.calibration_jig,
        "pot-sweep": scenarios.pot_sweep,
    }
    scenario = args.scenario
    err = robot_sensor_errors(seed, SPEC_SENSORS) if args.robot_sensors else None
    kw = {"seed": seed, "duration": args.duration, "noise_seed": args.noise_seed}
    try:
        if scenario in PROCEDURES:
            log = procedure_log(scenario, robot, SPEC_SENSORS, sensor_errors=err, **kw)
        else:
            if scenario in excitations:
                scenario = excitations[scenario](robot.params, duration=args.duration, seed=seed)
            log = simulate_log(scenario, robot, SPEC_SENSORS, sensor_errors=err, **kw)
    except ValueError as exc:  # e.g. a duration too short for an excitation's sweep
        raise BadInput(f"{args.scenario}: --duration {args.duration:g} s: {exc}") from exc
    try:
        with out as path:
            uhp_io.write_log(log, path)
    except OSError as exc:
        raise BadInput(f"{args.out}: cannot write: {exc.strerror or exc}") from exc
    print(f"scenario: {args.scenario}, {args.duration:g} s at 1 kHz ({len(log)} rows)")
    gears = f", backlash {args.backlash:g}° at the drums" if args.backlash else ""
    print(f"robot: truth seed {args.truth_seed} of {p_source}{gears}")
    print(f"output: {args.out}")
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``uhp simulate``."""
    sim = verbs.add_parser(
        "simulate",
        help="simulate one experiment and write its sensor log",
        description="Simulate one experiment on the digital twin and write its sensor log.",
        epilog=_EPILOG_SIMULATE,
        formatter_class=Formatter,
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
            "known-weights",
            "tension-meter",
            "cables-unhooked",
            "calibration-jig",
            "pot-sweep",
        ),
        metavar="SCENARIO",
        help="kinematics, drive, pantograph, whole (spec §7), the identification "
        "excitations excite-motor (Pantograph locked), excite-pantograph (the user moves the "
        "handle), excite-workspace (the drums sweep the workspace, nobody at the handle) and "
        "calibration-jig (the handle clamped to a jig's 13 points in turn, --duration shared "
        "among them; the log's jig_x, jig_y give the points), pot-sweep (Pantograph locked, each "
        "drum in turn swept slowly up and down across its upper spring's potentiometer range: "
        "the potentiometers' calibration against the encoders; about 40 s at least), or the "
        "absolute-scale procedures "
        "known-weights (weights pull the handle, drums held; adds F_known_x/y/z), tension-meter "
        "(at rest; adds T_meter_A) and cables-unhooked (a hand moves the handle, the drive's "
        "cables off the transmission point; adds cables_hooked = 0)",
    )
    sim.add_argument(
        "--duration", type=float, required=True, metavar="S",
        help=f"seconds to log (at most {MAX_DURATION:g})",
    )  # fmt: skip
    sim.add_argument(
        "--out", type=Path, required=True, metavar="LOG",
        help=f"log ({formats.extension_list(writable=True, sep='/')})",
    )  # fmt: skip
    sim.add_argument("--params", type=Path, metavar="FILE", help="parameter file (TOML)")
    sim.add_argument(
        "--truth-seed", type=truth_seed, default=0, metavar="N",
        help="seed of the truth robot (and of the noise, unless --noise-seed)",
    )  # fmt: skip
    sim.add_argument("--noise-seed", type=int, metavar="N", help="seed of the sensor noise")
    sim.add_argument(
        "--robot-sensors", action="store_true",
        help="the truth robot's one set of sensor errors (the same in every log of the seed, "
        "so that a calibration log carries over), instead of a set drawn for this log",
    )  # fmt: skip
    sim.add_argument(
        "--backlash", type=float, default=0.0, metavar="DEG",
        help="backlash of each drum's gear at the drum [degrees] (default 0: none); the "
        "encoders, on the motor side, read it on the flank of the motor torque",
    )  # fmt: skip
    sim.set_defaults(func=cmd_simulate)
