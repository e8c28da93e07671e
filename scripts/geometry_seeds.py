"""The geometry calibration over truth seeds (docs/identification.md, "Geometry calibration").

Per seed, the logs of the protocol's motor and geometry steps on the truth robot (spec
sensors): two excite-motor logs (the drum radius), one excite-workspace sweep (the
inclinometer) and one calibration-jig log; ``identify_logs(..., what=("motor", "geometry"))``;
then each calibrated parameter against the truth with the nominal set's error beside it, and
``uhp validate``'s ``P_Cn`` rows (kinematics and whole, mean error against the truth) with the
nominal set, the calibrated one and the truth robot's own parameters (the floor that the
sensors of the validation logs leave).  Prints Markdown tables and the time per seed.

    python scripts/geometry_seeds.py 0 1 2 3 4 5 6 7
"""

from __future__ import annotations

import sys
import time

import numpy as np

from uhp.experiments import validation as va
from uhp.identify import identify_logs
from uhp.identify.geometry import GEOMETRY_NAMES
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.scenarios import calibration_jig, motor_excitation, workspace_excitation
from uhp.twin.truth import truth_params

SHOWN = ("drive.l1", "drive.r_p1", "pantograph.l3")


def logs_for(p, seed: int):
    """The truth robot of ``seed`` and its motor, workspace and jig logs (no true_* columns)."""
    robot = truth_params(p, seed)
    out = []
    for kind, sc, noises in (
        ("motor", motor_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
        ("workspace", workspace_excitation(robot.params, duration=40.0, seed=seed), (1,)),
        ("jig", calibration_jig(robot.params, seed=seed, hold_params=p), (3,)),
    ):
        for n in noises:
            log = simulate_log(sc, robot, SPEC_SENSORS, seed=seed, noise_seed=10 * seed + n)
            out.append((f"{kind}{n}", log.drop(columns=[c for c in log if c.startswith("true_")])))
    return robot, out


def value(p, name: str) -> float:
    sec, field = name.split(".")
    return float(getattr(getattr(p, sec), field))


def p_cn_rows(p_est, robot, seed: int) -> str:
    cells = []
    for name in ("kinematics", "whole"):
        m = va.run_experiment(name, p_est, robot, SPEC_SENSORS, seed=seed).metrics
        cells.append(f"{1e3 * m['P_Cn.mean']['truth']:.3f}")
    return " / ".join(cells)


def main(seeds: list[int]) -> None:
    p = nominal()
    head = " | ".join(f"{n.split('.')[1]} [µm]" for n in SHOWN)
    rows, val, times = [], [], []
    for seed in seeds:
        t0 = time.perf_counter()
        robot, logs = logs_for(p, seed)
        t1 = time.perf_counter()
        res = identify_logs(logs, p, ("motor", "geometry"))
        t2 = time.perf_counter()
        cal, t = res.geometry, robot.params
        cells = []
        for name in SHOWN:
            i = GEOMETRY_NAMES.index(name)
            err, nom = cal.values[i] - value(t, name), value(p, name) - value(t, name)
            cells.append(f"{1e6 * err:+.1f} ± {1e6 * cal.std[i]:.1f} ({1e6 * nom:+.1f})")
        e_LC, nom_LC = 1e6 * (cal.L_C - t.L_C), 1e6 * (p.L_C - t.L_C)
        cells.append(f"{e_LC:+.1f} ± {1e6 * cal.L_C_std:.1f} ({nom_LC:+.1f})")
        rows.append(f"| {seed} | " + " | ".join(cells) + " |")
        val.append(
            f"| {seed} | {p_cn_rows(p, robot, seed)} | {p_cn_rows(res.params, robot, seed)} | "
            f"{p_cn_rows(t, robot, seed)} |"
        )
        times.append((t1 - t0, t2 - t1))
    print("identified minus truth ± standard error (nominal minus truth):\n")
    print(f"| seed | {head} | L_C = l4 + d1 + l7 [µm] |")
    print("|---|" + "---|" * (len(SHOWN) + 1))
    print("\n".join(rows))
    print("\nP_Cn position error against the truth, mean, kinematics / whole [mm]:\n")
    print("| seed | nominal set | calibrated (motor + geometry) | truth robot's parameters |")
    print("|---|---|---|---|")
    print("\n".join(val))
    sim, fit = np.array(times).T
    print(
        f"\nper seed: simulating the four logs {np.mean(sim):.1f} s, identify_logs (motor + "
        f"geometry) {np.mean(fit):.1f} s (mean over {len(seeds)} seeds)"
    )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [0, 1])
