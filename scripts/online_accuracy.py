"""What estimating online costs: the contact force online and offline on the four experiments.

For each truth seed and each of the paper's experiments (spec §7, ``uhp validate``'s logs), the
same sensor log is estimated four ways, all with the nominal parameter set:

* offline: ``uhp estimate`` (inverse dynamics on the zero-phase Savitzky-Golay fit);
* batch causal: ``uhp estimate --force momentum`` (the causal Savitzky-Golay rate);
* online momentum: ``uhp estimate --online`` (the tracking filter, the momentum observer);
* online inverse dynamics: ``uhp estimate --online --force inverse-dynamics``.

The error of the tangential contact force ``F_Cn`` against the truth and against the simulated
force sensor is :func:`uhp.experiments.validation.force_series`'s, on the rows each estimate has (a
causal estimate has none during its settling).  Prints a Markdown table of the mean over the
seeds of each run's mean error, and the worst run's.

    PYTHONPATH=src python scripts/online_accuracy.py --seeds 0:8
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from uhp.experiments import validation
from uhp.logs import files as uhp_io
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.scenarios import EXPERIMENTS
from uhp.twin.truth import truth_params

WAYS = {
    "offline": lambda p, log: uhp_io.estimate_log(p, log)[0],
    "batch causal (momentum)": lambda p, log: uhp_io.estimate_log(p, log, force="momentum")[0],
    "online momentum": lambda p, log: uhp_io.estimate_log_online(p, log)[0],
    "online inverse dynamics": lambda p, log: uhp_io.estimate_log_online(
        p, log, force="inverse-dynamics"
    )[0],
}


def errors(p, name: str, seed: int) -> dict[str, tuple[float, float, float]]:
    """Per way: mean |F_Cn error| against the truth and the reference sensor [N], and the
    fraction of rows with an estimate."""
    log = simulate_log(name, truth_params(p, seed), SPEC_SENSORS, seed=seed)
    true_cols = [c for c in log.columns if c.startswith("true_")]
    out = {}
    for way, run in WAYS.items():
        est = run(p, log.drop(columns=true_cols))
        full = pd.concat([est, log[true_cols]], axis=1)
        fs = validation.force_series(p, full)
        e_true, e_ref = fs.F_Cn_err_true, fs.F_Cn_err_ref
        have = np.isfinite(e_true)
        out[way] = (float(np.mean(e_true[have])), float(np.mean(e_ref[have])), have.mean())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0:8", help="half-open range A:B of truth seeds")
    args = ap.parse_args()
    a, b = (int(v) for v in args.seeds.split(":"))
    p = nominal()
    rows = []
    for name in EXPERIMENTS:
        per_way: dict[str, list[tuple[float, float, float]]] = {w: [] for w in WAYS}
        for seed in range(a, b):
            for way, e in errors(p, name, seed).items():
                per_way[way].append(e)
        for way, es in per_way.items():
            arr = np.array(es)
            rows.append((name, way, arr[:, 0].mean(), arr[:, 0].max(), arr[:, 1].mean(),
                         arr[:, 2].mean()))  # fmt: skip
    print(f"seeds {a}..{b - 1}, nominal parameter set; |F_Cn error| [N], mean over the seeds "
          "of each run's mean (worst run)")  # fmt: skip
    print("\n| experiment | estimator | vs truth | worst run | vs force sensor | rows with F |")
    print("|---|---|---|---|---|---|")
    for name, way, m, w, r, f in rows:
        print(f"| {name} | {way} | {m:.3f} | {w:.3f} | {r:.3f} | {100 * f:.1f} % |")


if __name__ == "__main__":
    main()
