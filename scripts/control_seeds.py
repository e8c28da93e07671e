"""Print the comparison tables of ``uhp control`` for several truth seeds (docs/control.md).

Runs :func:`uhp.experiments.exercises.run_all` (every exercise, every feedback) with the controllers
on ``--params`` (default the nominal set) on the truth robots of each seed, prints each seed's
Markdown table, then every seed's table (``virtual / sensor / truth``), with
``coupled_stability`` the sweep against the prediction per feedback and seed
(:func:`stability_summary`), and the headline: ``virtual`` against ``sensor`` per seed for the
goals of CONTROL.md §5.  About a minute per seed.

    python scripts/control_seeds.py                      # seeds 0 1 2 3
    python scripts/control_seeds.py 0 --params identified.toml
    python scripts/control_seeds.py --identified --exercise guidance,transparency
    python scripts/control_seeds.py --exercise coupled_stability,safety

``--identified`` identifies each seed's robot first by the paper's protocol on its twin logs
(:func:`uhp.experiments.protocol.identify_on_twin`, what ``uhp control`` does by default), and runs
the controllers on that set.
"""

from __future__ import annotations

import argparse

import pandas as pd

from uhp.experiments import exercises as ex
from uhp.model.params import load_params, nominal
from uhp.twin.truth import truth_params

HEADLINE = (
    ("guidance", "impedance", "position_error_mean", 1.0),
    ("guidance", "impedance", "force_error_mean", 0.5),
    ("transparency", "transparency", "felt_force_rms", 0.5),
)


def combined(tables: dict) -> str:
    """One table: a row per exercise, law, fault and metric, a column per seed with ``virtual /
    sensor / truth`` (docs/control.md; the slack and non-finite counts, always 0, and
    ``time_to_zero_torque`` left out)."""
    keys = ["exercise", "law", "fault", "metric", "unit"]
    skip = {"slack_cable", "non_finite_torque", "time_to_zero_torque"}
    lines = ["| " + " | ".join(keys + [f"seed {s}" for s in tables]) + " |",
             "|" + "---|" * (len(keys) + len(tables))]  # fmt: skip
    first = next(iter(tables.values()))
    for key, _ in first.groupby(keys, sort=False):
        if key[3] in skip:
            continue
        cells = []
        for t in tables.values():
            rows = t[(t[keys] == pd.Series(key, index=keys)).all(axis=1)]
            v = dict(zip(rows.feedback, rows.value, strict=True))
            cells.append(" / ".join("n/a" if pd.isna(v.get(f, float("nan"))) else f"{v[f]:.3g}"
                                    for f in ("virtual", "sensor", "truth")))  # fmt: skip
        lines.append("| " + " | ".join([*map(str, key), *cells]) + " |")
    return "\n".join(lines)


STABILITY = (
    ("sweep (`max_stable_stiffness`)", "max_stable_stiffness"),
    ("predicted (`predicted_stable_stiffness`)", "predicted_stable_stiffness"),
    ("small-signal limit (`linear_stable_stiffness`)", "linear_stable_stiffness"),
    ("noise alone reaches 0.5 mm (`noise_stable_stiffness`)", "noise_stable_stiffness"),
)


def stability_summary(tables: dict) -> str:
    """docs/control.md's coupled-stability table: per feedback, each metric of
    :data:`STABILITY` on every seed (one figure if the seeds agree), and the sweep over the
    prediction per seed; empty without the exercise."""
    seeds = " / ".join(map(str, tables))
    cols = [f"{head}, seeds {seeds}" for head, _ in STABILITY[:2]] + ["sweep / predicted"]
    lines = ["| feedback | " + " | ".join(cols + [h for h, _ in STABILITY[2:]]) + " |",
             "|---|" + "---|" * (len(STABILITY) + 1)]  # fmt: skip
    for fb in ("virtual", "sensor", "truth"):
        got = {m: [] for _, m in STABILITY}
        for t in tables.values():
            rows = t[(t.exercise == "coupled_stability") & (t.feedback == fb)]
            for m in got:
                got[m].extend(rows[rows.metric == m].value.tolist())
        if len(got["max_stable_stiffness"]) != len(tables):
            continue
        cells = []
        for _, m in STABILITY:
            v = [f"{x:.0f}" for x in got[m]]
            cells.append(v[0] if len(set(v)) == 1 else " / ".join(v))
        swept, predicted = got["max_stable_stiffness"], got["predicted_stable_stiffness"]
        ratios = [a / b for a, b in zip(swept, predicted, strict=True)]
        cells.insert(2, " / ".join(f"{r:.2f}" for r in ratios))
        lines.append(f"| `{fb}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) if len(lines) > 2 else ""


def _identified(seed: int):
    """The parameter set the paper's protocol identifies on truth seed ``seed`` (what ``uhp
    validate`` and ``uhp control`` use by default)."""
    from uhp.experiments.protocol import identify_on_twin
    from uhp.twin.truth import truth_params

    return identify_on_twin(nominal(), truth_params(nominal(), seed), seed).params


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seeds", nargs="*", type=int, default=[0, 1, 2, 3])
    ap.add_argument("--params", help="the controllers' parameter set (default nominal)")
    ap.add_argument("--exercise", default=",".join(ex.EXERCISES))
    ap.add_argument("--identified", action="store_true", help="identify each seed's robot first")
    a = ap.parse_args(argv)
    p = nominal() if a.params is None else load_params(a.params)
    tables = {}
    for seed in a.seeds:
        if a.identified:
            p = _identified(seed)
        runs = ex.run_all(p, truth_params(nominal(), seed), exercises=a.exercise.split(","),
                          seed=seed)  # fmt: skip
        tables[seed] = ex.table(runs)
        print(f"### truth seed {seed}\n\n{ex.table_markdown(tables[seed])}\n", flush=True)
    print("### every seed: virtual / sensor / truth\n")
    print(combined(tables) + "\n")
    summary = stability_summary(tables)
    if summary:
        print("### coupled stability: the sweep against the prediction\n")
        print(summary + "\n")
    print("### virtual against sensor (goal: within the stated difference)\n")
    print("| exercise | metric | goal | " + " | ".join(f"seed {s}" for s in tables) + " |")
    print("|---|---|---|" + "---|" * len(tables))
    for exercise, law, metric, goal in HEADLINE:
        cells = []
        for t in tables.values():
            rows = t[(t.exercise == exercise) & (t.law == law) & (t.metric == metric)]
            if rows.empty:
                cells.append("n/a")
                continue
            v = dict(zip(rows.feedback, rows.value, strict=True))
            d = v["virtual"] - v["sensor"]
            cells.append(f"{v['virtual']:.3g} vs {v['sensor']:.3g} ({d:+.2f})")
        print(f"| {exercise} | {metric} | {goal} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
