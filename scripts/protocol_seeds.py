"""The protocol's identification over truth seeds: every identified parameter's error against
the prior (nominal) set's on the same seed, and the held-out predictions (docs/identification.md).

    python scripts/protocol_seeds.py 0 1 2 3 4 5 6 7
"""

from __future__ import annotations

import sys

import pandas as pd

from uhp.experiments.protocol import identify_on_twin, parameter_errors
from uhp.model.params import nominal
from uhp.twin.truth import truth_params


def main(seeds: list[int]) -> None:
    p = nominal()
    frames, held_out = [], []
    for seed in seeds:
        robot = truth_params(p, seed)
        ident = identify_on_twin(p, robot, seed)
        df = parameter_errors(ident, robot, p)
        df.insert(0, "seed", seed)
        frames.append(df)
        for kind, v in ident.validation.items():
            held_out.append((seed, kind, v["before"], v["identified"]))
    df = pd.concat(frames)
    pd.set_option("display.width", 200, "display.max_rows", 500)
    rel = df.assign(
        prior_pct=100 * df.prior_error / df.truth.abs(),
        ident_pct=100 * df.identified_error / df.truth.abs(),
        se_pct=100 * df.se / df.truth.abs(),
    )
    wide = rel.pivot(index="name", columns="seed", values="discriminates")
    print(
        "| parameter | seeds discriminating | prior error [%] (median) | identified error [%] "
        "(median, max) | 2 se [%] (median) |"
    )
    print("|---|---|---|---|---|")
    for name, g in rel.groupby("name", sort=False):
        print(
            f"| {name} | {int(wide.loc[name].sum())} of {len(seeds)} | "
            f"{g.prior_pct.median():.3g} | {g.ident_pct.median():.3g}, {g.ident_pct.max():.3g} "
            f"| {2 * g.se_pct.median():.3g} |"
        )
    print("\n| seed | held-out | nominal | identified |\n|---|---|---|---|")
    for seed, kind, before, after in held_out:
        print(f"| {seed} | {kind} | {before:.4g} | {after:.4g} |")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [0, 1])
