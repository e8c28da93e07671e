"""Print the validation table of ``uhp validate`` for several truth seeds (docs/validation.md).

Runs :func:`uhp.experiments.protocol.run_protocol` for each seed (what ``uhp validate --truth-seed
N`` runs: the twin's identification logs, the identification, the four experiments estimated with
the identified and the nominal set) and prints each Markdown table, then one summary table per
set of every row's figures across seeds.  ``--no-identify``: the nominal set alone, about 3 s
per seed (about 8 s with the identification).

    python scripts/validation_seeds.py                      # seeds 0 1 2 3
    python scripts/validation_seeds.py 0 1 2 3 4 5 6 7
    python scripts/validation_seeds.py 0 7 --no-identify --none   # also the nominal robot
"""

from __future__ import annotations

import argparse

from uhp.experiments import validation as va
from uhp.experiments.protocol import run_protocol
from uhp.model.params import nominal


def _summary(tables: dict, prefix: str, beats: str, title: str) -> None:
    first = next(iter(tables.values()))
    print(f"### {title}: against the reference sensor / against the truth, every seed\n")
    print(f"| experiment | quantity | paper | {' | '.join(tables)} |")
    print("|---|---|---|" + "---|" * len(tables))
    for i, r in first.iterrows():
        paper = "–" if r.paper != r.paper else f"{r.paper:.3g} {r.unit}"
        vals = []
        for t in tables.values():
            row = t.iloc[i]
            ok = row[beats]
            mark = "" if ok is None or ok != ok or ok else " **(no)**"
            vals.append(f"{row[prefix + '_reference']:.3g}{mark} / {row[prefix + '_truth']:.3g}")
        print(f"| {r.experiment} | {r.quantity} | {paper} | " + " | ".join(vals) + " |")
    print()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seeds", nargs="*", type=int, default=[0, 1, 2, 3])
    ap.add_argument("--none", action="store_true", help="also the nominal robot and ideal sensors")
    ap.add_argument("--no-identify", dest="identify", action="store_false")
    a = ap.parse_args(argv)
    p = nominal()
    tables = {}
    for seed in a.seeds:
        res = run_protocol(p, seed, identify=a.identify)
        nominal_results = None if res.identified is None else res.nominal
        tables[f"seed {seed}"] = va.validation_table(res.main, nominal_results)
    if a.none:
        from uhp.model.sensors import IDEAL_SENSORS

        tables["nominal robot, ideal sensors"] = va.validation_table(
            va.run_all(p, None, sensor_config=IDEAL_SENSORS)
        )
    for name, t in tables.items():
        print(f"### {name}\n\n{va.table_markdown(t)}\n")
    identified = {k: t for k, t in tables.items() if "nominal_reference" in t}
    if identified:
        _summary(identified, "uhp", "beats_paper", "identified")
        _summary(identified, "nominal", "nominal_beats_paper", "nominal")
    else:
        _summary(tables, "uhp", "beats_paper", "nominal")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
