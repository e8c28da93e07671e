"""What the potentiometers' calibration gives once the experiments record through the robot's
own potentiometers: the true ``P_Cn`` and ``F_Cn`` mean errors per truth seed.

For each seed: the protocol's identified set (``uhp validate``'s, no potentiometer sweep) and
the same protocol with the sweep recorded last (``POT_SWEEP_PROCEDURE``: its maps go into the
set); then the kinematics, Pantograph and whole-system experiments, recorded through the robot's
one set of sensors (``robot_sensor_errors``, the protocol's; ``uhp validate``'s experiments
draw sensors of their own, docs/identification.md "Potentiometers"), estimated with both sets,
against the truth.  About 12 s per seed.

    PYTHONPATH=src python scripts/pot_calibration_gain.py 0 1 2 3 4 5 6 7
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uhp.experiments.protocol import POT_SWEEP_PROCEDURE, PROCEDURES, protocol_logs
from uhp.experiments.validation import estimate_experiment
from uhp.identify import identify_logs
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.procedures import robot_sensor_errors
from uhp.twin.truth import truth_params

EXPERIMENTS = ("kinematics", "pantograph", "whole")
METRICS = (("P_Cn.mean", 1e3, "mm"), ("F_Cn.mean", 1.0, "N"))


def one_seed(seed: int) -> dict[str, float]:
    """``{"experiment metric set": true error}`` of truth seed ``seed`` (SI units)."""
    p = nominal()
    robot = truth_params(p, seed)
    sets = {
        "identified": identify_logs(protocol_logs(p, robot, seed), p, "all").params,
        "with the sweep": identify_logs(
            protocol_logs(p, robot, seed, procedures=PROCEDURES + (POT_SWEEP_PROCEDURE,)),
            p, "all",
        ).params,
    }  # fmt: skip
    errors = robot_sensor_errors(seed, SPEC_SENSORS)
    row = {}
    for exp in EXPERIMENTS:
        log = simulate_log(exp, robot, SPEC_SENSORS, seed=seed, sensor_errors=errors)
        for name, q in sets.items():
            m = estimate_experiment(exp, q, log, robot).metrics
            for key, _, _ in METRICS:
                if key in m:
                    row[f"{exp} {key} {name}"] = float(m[key]["truth"])
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seeds", nargs="*", type=int, default=list(range(8)))
    seeds = ap.parse_args().seeds
    rows = {}
    for s in seeds:
        t0 = time.perf_counter()
        rows[s] = one_seed(s)
        print(f"seed {s} done in {time.perf_counter() - t0:.0f} s", flush=True)
    keys = list(rows[seeds[0]])
    print("\n| quantity | " + " | ".join(f"seed {s}" for s in seeds) + " | median |")
    print("|---|" + "---|" * (len(seeds) + 1))
    for k in keys:
        scale, unit = next((sc, u) for m, sc, u in METRICS if m in k)
        vals = [rows[s][k] * scale for s in seeds]
        cells = " | ".join(f"{v:.3g}" for v in vals)
        print(f"| {k} [{unit}] | {cells} | {np.median(vals):.3g} |")


if __name__ == "__main__":
    main()
