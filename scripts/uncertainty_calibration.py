"""Calibration of ``uhp estimate --uncertainty`` over many truth robots.

Per truth seed (one draw of the spec §6 tolerances each): the validation experiments' twin
logs (:func:`uhp.twin.logs.simulate_log`, the scenarios of :mod:`uhp.experiments.validation`, spec
sensors, tremor and noise seeded by the truth seed as ``uhp validate`` does), estimated with the
nominal set, the standard uncertainty from the spec's tolerance covariance
(:func:`uhp.estimators.uncertainty.tolerance_covariance`) and sensor noise.  ``P_Cn`` is judged on
the kinematics and whole-system logs, ``F_Tr`` and ``F_Cn_est`` on the Pantograph and whole-system
logs, against the truth: ``true_P_Cn``, ``true_F_Tr`` and the tangential part of ``true_F_Cn`` at
the true pose (as :func:`uhp.experiments.validation.force_series`).  Every row with a finite
estimate counts, the differentiator's one-sided ends included.

Printed, per column: the fraction of samples within 2 standard uncertainties (target
[88 %, 99.5 %]), the mean uncertainty over the RMS error (target <= 2.5), the RMS error, the
mean uncertainty and each part's RMS, pooled over all seeds; and the spread of the per-seed
fractions.

With ``--identified`` each seed's set is instead the one the paper's protocol identifies on
that truth robot (:func:`uhp.experiments.protocol.identify_on_twin`, what ``uhp validate`` estimates
with), and its uncertainty the identified file's ``[covariance]`` (:func:`uhp.identify.annex`)
completed by the tolerances of what it does not identify.

    PYTHONPATH=src python scripts/uncertainty_calibration.py --seeds 0:200
    PYTHONPATH=src python scripts/uncertainty_calibration.py --seeds 1000:1100   # tuning seeds
    PYTHONPATH=src python scripts/uncertainty_calibration.py --seeds 0:100 --identified
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from uhp.estimators import uncertainty as U
from uhp.experiments.validation import force_series
from uhp.logs.files import estimate_frame
from uhp.model.flags import INVALIDATING
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.truth import truth_params

#: Which logs judge which columns (by the first index of the column's block in ESTIMATED).
JUDGED = {"kinematics": (0,), "pantograph": (3, 6), "whole": (0, 3, 6)}
PARTS = ("sensor", "bow", "parameters", "model")


def truth_of(p, log) -> np.ndarray:
    """``(N, 9)`` true values of :data:`uhp.estimators.uncertainty.ESTIMATED` (tangential
    ``F_Cn``)."""
    f = force_series(p, log)
    P = log[[f"true_P_Cn_{a}" for a in "xyz"]].to_numpy(float)
    F = log[[f"true_F_Tr_{a}" for a in "xyz"]].to_numpy(float)
    return np.column_stack([P, F, f.F_Cn_true])


def identified(seed: int):
    """The protocol's identified set on truth seed ``seed``, its covariance (the estimates'
    parameters only: the motors do not enter them), and the truth robot."""
    from uhp.experiments.protocol import identify_on_twin
    from uhp.identify import annex

    robot = truth_params(nominal(), seed)
    ident = identify_on_twin(nominal(), robot, seed)
    table = annex(ident)["covariance"]
    keep = [i for i, n in enumerate(table["names"]) if not n.startswith("motor.")]
    own = U.ParameterCovariance(
        tuple(table["names"][i] for i in keep),
        np.asarray(table["std"])[keep],
        np.asarray(table["corr"])[np.ix_(keep, keep)],
    )
    # the unmodelled joint damping as the lab knows it: what the Pantograph fit found per log
    damping = np.nanmean(np.atleast_2d(ident.pantograph.damping), axis=0)
    damping = np.where(np.isfinite(damping), np.maximum(damping, 0.0), 0.0)
    return ident.params, own.merged(U.tolerance_covariance(ident.params)), robot, damping


def one_seed(seed: int, identify: bool = False) -> dict:
    """Sums over one seed's logs, per column: n, within 2 sigma, err², sigma, parts²."""
    if identify:
        p, cov, robot, damping = identified(seed)
    else:  # the nominal set knows no joint damping
        p = nominal()
        cov = U.tolerance_covariance(p)
        robot = truth_params(p, seed)
        damping = 0.0
    acc = {k: np.zeros(9) for k in ("n", "in2", "err2", "sd", *PARTS)}
    for name, blocks in JUDGED.items():
        log = simulate_log(name, robot, SPEC_SENSORS, seed=seed)
        est = estimate_frame(p, log)
        log = log.join(est)
        parts = U.uncertainty_parts(
            p, log["t"].to_numpy(), log[["q_m1", "q_m2"]].to_numpy(),
            log["n_SA"].to_numpy(), log["n_SB"].to_numpy(), covariance=cov,
            joint_damping=damping,
        )  # fmt: skip
        err = est[list(U.ESTIMATED)].to_numpy(float) - truth_of(p, log)
        sd = parts.std
        good = np.isfinite(err) & np.isfinite(sd)
        good &= ((est["flag"].to_numpy() & int(INVALIDATING)) == 0)[:, None]
        mask = np.zeros(9, dtype=bool)
        for b in blocks:
            mask[b : b + 3] = True
        good &= mask[None, :]
        acc["n"] += good.sum(0)
        acc["in2"] += (good & (np.abs(err) <= 2 * sd)).sum(0)
        acc["err2"] += np.where(good, err, 0.0).__pow__(2).sum(0)
        acc["sd"] += np.where(good, sd, 0.0).sum(0)
        for k in PARTS:
            acc[k] += np.where(good, getattr(parts, k), 0.0).sum(0)
    return {k: v.tolist() for k, v in acc.items()}


def table(results: dict[int, dict], what: str = "nominal set, spec §6 tolerance covariance") -> str:
    tot = {k: np.sum([r[k] for r in results.values()], axis=0) for k in results[min(results)]}
    frac = np.array([np.array(r["in2"]) / np.maximum(r["n"], 1) for r in results.values()])
    lines = [
        f"{len(results)} truth seeds ({min(results)}-{max(results)}), {what}, spec §6 sensors",
        "",
        "| column | samples | within 2σ | mean σ / RMS error | RMS error | mean σ | per-seed "
        "within 2σ: 5 % / median / 95 % | RMS of the parts: sensor, bow, parameters, model |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, col in enumerate(U.ESTIMATED):
        n = tot["n"][i]
        unit, s = ("mm", 1e3) if col.startswith("P_Cn") else ("N", 1.0)
        rms = np.sqrt(tot["err2"][i] / n)
        msd = tot["sd"][i] / n
        q = np.percentile(frac[:, i], [5, 50, 95])
        parts = ", ".join(f"{s * np.sqrt(tot[k][i] / n):.3g}" for k in PARTS)
        lines.append(
            f"| {col} | {int(n)} | {100 * tot['in2'][i] / n:.1f} % | {msd / rms:.2f} | "
            f"{s * rms:.3g} {unit} | {s * msd:.3g} {unit} | "
            f"{100 * q[0]:.0f} / {100 * q[1]:.0f} / {100 * q[2]:.0f} % | {parts} {unit} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0:200", help="start:stop of the truth seeds")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--cache", type=Path, help="JSON file of per-seed sums (reused, extended)")
    ap.add_argument("--identified", action="store_true", help="each seed's identified set")
    args = ap.parse_args()
    a, b = (int(x) for x in args.seeds.split(":"))
    results: dict[int, dict] = {}
    if args.cache and args.cache.exists():
        results = {int(k): v for k, v in json.loads(args.cache.read_text()).items()}
    todo = [s for s in range(a, b) if s not in results]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = pool.map(one_seed, todo, [args.identified] * len(todo))
        for seed, r in zip(todo, runs, strict=True):
            results[seed] = r
            if args.cache:
                args.cache.write_text(json.dumps(results))
    results = {s: results[s] for s in range(a, b)}
    what = (
        "the protocol's identified set per seed, its [covariance] and the tolerances of the rest"
        if args.identified
        else "nominal set, spec §6 tolerance covariance"
    )
    print(table(results, what))
    print(f"\n({len(todo)} seeds computed in {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
