"""The absolute-scale procedures through ``identify_logs`` on twin logs of truth seeds 0-7.

Per seed, one physical set of sensors (one draw of the fixed sensor errors) for every log:
the logs of ``scripts/identification_seeds.py`` (two excite-motor, one excite-workspace, two
excite-pantograph) plus a known-weights log and a tension-meter log
(:mod:`uhp.twin.procedures`); the identified parameters against the truth robot's, beside the
nominal set's error, with standard errors; the held-out predictions, nominal against
identified.  Prints Markdown tables (docs/identification.md, "Absolute scales").

    python scripts/scales_seeds.py 0 1 2 3 4 5 6 7
"""

from __future__ import annotations

import sys
import time

import numpy as np

from uhp.identify import identify_logs
from uhp.identify import pantograph as ip
from uhp.identify.motor import validate_motor
from uhp.identify.pantograph import validate_pantograph
from uhp.identify.scales import correct_force, torque_constant_se
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.procedures import procedure_log, robot_sensor_errors
from uhp.twin.scenarios import motor_excitation, pantograph_excitation, workspace_excitation
from uhp.twin.truth import truth_params

WEIGHTS_DURATION = 160.0  #: [s] known-weights log
TENSION_DURATION = 5.0  #: [s] tension-meter log
UNHOOKED_DURATION = 40.0  #: [s] cables-unhooked log


def sensor_errors(seed: int):
    """The fixed errors of the robot's one set of sensors (its own stream)."""
    return robot_sensor_errors(seed, SPEC_SENSORS)


def logs_for(p, seed: int, scales: bool = True):
    """Truth robot, its sensor errors and its logs (names as identification_seeds.py)."""
    robot = truth_params(p, seed)
    err = sensor_errors(seed)
    out = []
    for kind, sc, noises in (
        ("motor", motor_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
        ("workspace", workspace_excitation(robot.params, duration=40.0, seed=seed), (1,)),
        ("pantograph", pantograph_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
    ):
        for n in noises:
            log = simulate_log(
                sc, robot, SPEC_SENSORS, seed=seed, noise_seed=10 * seed + n, sensor_errors=err
            )
            out.append((f"{kind}{n}", log))
    if scales:
        for name, dur, n in (
            ("known-weights", WEIGHTS_DURATION, 3),
            ("tension-meter", TENSION_DURATION, 4),
            ("cables-unhooked", UNHOOKED_DURATION, 5),
        ):
            log = procedure_log(
                name, robot, SPEC_SENSORS, duration=dur, seed=seed, noise_seed=10 * seed + n,
                sensor_errors=err,
            )  # fmt: skip
            out.append((name, log))
    clean = [(n, g.drop(columns=[c for c in g if c.startswith("true_")])) for n, g in out]
    return robot, err, clean


def sums(q) -> np.ndarray:
    """The spring sums k_A + k_C, k_B + k_D [N/m]."""
    k = q.drive.k_S
    return np.array([k[0] + k[2], k[1] + k[3]])


def rel(a: float, b: float) -> float:
    return 100.0 * (a / b - 1.0)


def seed_row(p, seed: int) -> dict:
    """Every figure of one seed."""
    robot, err, logs = logs_for(p, seed)
    t0 = time.perf_counter()
    res = identify_logs(logs, p, "all")
    t_fit = time.perf_counter() - t0
    t, g, sc = robot.params, res.params, res.scales
    names = list(res.pantograph.names)
    est = dict(zip(names, res.pantograph.base, strict=True))
    se = dict(zip(names, res.pantograph.base_se, strict=True))
    tru = dict(zip(names, ip.base_parameters(t), strict=True))
    nom = dict(zip(names, ip.base_parameters(p), strict=True))
    row = {"seed": seed, "fit_s": t_fit}
    row["T0"] = (g.drive.T0 - t.drive.T0, res.T0_se, p.drive.T0 - t.drive.T0)
    for n in ("S[0]", "S[2]", "M_alpha[0]", "M_phi[0]"):
        row[n] = (rel(est[n], tru[n]), 100 * se[n] / abs(tru[n]), rel(nom[n], tru[n]))
    for j in range(2):
        row[f"sum{j + 1}"] = (
            rel(sums(g)[j], sums(t)[j]), 100 * sc.spring_sums_se[j] / sums(t)[j],
            rel(sums(p)[j], sums(t)[j]),
        )  # fmt: skip
    for a in range(3):
        row[f"gain_{'xyz'[a]}"] = (
            100 * (sc.force_gain[a] - err.force_gain[a]), 100 * sc.force_gain_se[a],
            100 * (1.0 - err.force_gain[a]),
        )  # fmt: skip
    for j, m in enumerate(res.motor.motors):
        gk, tk = g.motors[j].k_t, t.motors[j].k_t
        k_se = 100 * torque_constant_se(sc, j, m.products_se[3] / m.products[3], gk) / tk
        row[f"k_t_{j + 1}"] = (rel(gk, tk), k_se, rel(p.motors[j].k_t, tk))
    vm, vp = res.validation["motor"], res.validation["pantograph"]
    mval, pval = logs[1][1], logs[4][1]
    row["motor"] = (
        validate_motor(mval, p, k_t_reported=robot.k_t_nominal),
        vm["identified"],
    )
    row["pantograph"] = (validate_pantograph(pval, p), vp["identified"],
                         validate_pantograph(correct_force(pval, sc), p))  # fmt: skip
    return row


def main(seeds: list[int]) -> None:
    p = nominal()
    cols = ("T0", "S[0]", "S[2]", "M_alpha[0]", "M_phi[0]", "sum1", "sum2", "gain_x",
            "gain_y", "gain_z", "k_t_1", "k_t_2")  # fmt: skip
    print("identified error ± standard error (nominal error); T0 in N, gains in % points, "
          "the rest in %")  # fmt: skip
    print("| seed | " + " | ".join(cols) + " | motor held-out nominal → identified [mN·m] | "
          "Pantograph held-out nominal → identified [N·m] | fit [s] |")  # fmt: skip
    print("|---" * (len(cols) + 4) + "|")
    for seed in seeds:
        r = seed_row(p, seed)
        cells = [f"{r[c][0]:+.2f} ± {r[c][1]:.2f} ({r[c][2]:+.2f})" for c in cols]
        m, pv = r["motor"], r["pantograph"]
        print(
            f"| {seed} | " + " | ".join(cells) + f" | {1e3 * m[0]:.1f} → {1e3 * m[1]:.1f} | "
            f"{pv[0]:.3f} → {pv[1]:.3f} | {r['fit_s']:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [0, 1])
