"""Identification through ``identify_logs`` on twin logs of several truth seeds (spec sensors).

Per seed: the logs of docs/identification.md (two excite-motor, one excite-workspace, two
excite-pantograph; the last of each kind validates), then the identified parameters against the
truth robot's.  Prints a Markdown table.

    python scripts/identification_seeds.py 0 1 2 3 4 5
"""

from __future__ import annotations

import sys

from uhp.identify import identify_logs
from uhp.identify import pantograph as ip
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.scenarios import motor_excitation, pantograph_excitation, workspace_excitation
from uhp.twin.truth import truth_params


def logs_for(p, seed: int):
    robot = truth_params(p, seed)
    out = []
    for kind, sc, noises in (
        ("motor", motor_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
        ("workspace", workspace_excitation(robot.params, duration=40.0, seed=seed), (1,)),
        ("pantograph", pantograph_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
    ):
        for n in noises:
            log = simulate_log(sc, robot, SPEC_SENSORS, seed=seed, noise_seed=10 * seed + n)
            out.append((f"{kind}{n}", log.drop(columns=[c for c in log if c.startswith("true_")])))
    return robot, out


def main(seeds: list[int]) -> None:
    p = nominal()
    base_n = ip.base_parameters(p)
    print(
        "| seed | T0 truth / identified [N] | M_alpha[0] | M_phi[0] | S[0] (nominal) | S[2] "
        "(nominal) | I_m | B_m | F_c | k_S error [%] | held-out motor / Pantograph, nominal → "
        "identified |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for seed in seeds:
        robot, logs = logs_for(p, seed)
        res = identify_logs(logs, p, "all")
        t, g = robot.params, res.params
        bt = ip.base_parameters(t)
        names = list(res.pantograph.names)

        est = dict(zip(names, res.pantograph.base, strict=True))
        tru = dict(zip(names, bt, strict=True))
        nomv = dict(zip(names, base_n, strict=True))
        rel = {n: f"{100 * (est[n] / tru[n] - 1):+.2f} %" for n in names}
        nom = {n: f"{100 * (nomv[n] / tru[n] - 1):+.1f} %" for n in names}

        mot = " | ".join(
            ", ".join(
                f"{100 * (getattr(gm, f) / getattr(tm, f) - 1):+.2f} %"
                for gm, tm in zip(g.motors, t.motors, strict=True)
            )
            for f in ("I_m", "B_m", "F_c")
        )
        k = ", ".join(
            f"{100 * (a / b - 1):+.2f}" for a, b in zip(g.drive.k_S, t.drive.k_S, strict=True)
        )
        vm, vp = res.validation["motor"], res.validation["pantograph"]
        print(
            f"| {seed} | {t.drive.T0:.2f} / {res.pantograph.pretension:.2f} ± "
            f"{res.pantograph.pretension_se:.2f} | {rel['M_alpha[0]']} | {rel['M_phi[0]']} | "
            f"{rel['S[0]']} ({nom['S[0]']}) | {rel['S[2]']} ({nom['S[2]']}) | {mot} | {k} | "
            f"{1e3 * vm['before']:.1f} → {1e3 * vm['identified']:.1f} mN·m; "
            f"{vp['before']:.3f} → {vp['identified']:.3f} N·m |"
        )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [0, 1])
