"""Figures and the HTML report of ``uhp control`` (the runs of :mod:`uhp.experiments.exercises`).

Figures (PNG, ``DIR/figures/``): the handle's path against the target per feedback
(``guidance``), the handle force against its set point, the felt force in ``transparency``, the
stiffness sweep (peak-to-peak response against ``K_v``, with the linearised loop's limit and the
prediction of :mod:`uhp.control.describing`), and the fault responses (torque and safety mode
around each injection).  ``DIR/report.html`` shows them with the comparison table.
"""

from __future__ import annotations

import html
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .exercises import STABLE_P2P, ExerciseRun, table_markdown

__all__ = ["write_control_report"]

_COLOURS = {"virtual": "C0", "sensor": "C1", "truth": "C2"}


def _legend(ax, **kw) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _pick(runs, exercise, law=None):
    return [r for r in runs if r.exercise == exercise and (law is None or r.law == law)]


def _t(log: pd.DataFrame) -> np.ndarray:
    return log["t"].to_numpy()


def _paths(runs, ax_row) -> None:
    for ax, run in zip(ax_row, _pick(runs, "guidance", "impedance"), strict=False):
        L = run.log
        k = _t(L) >= 0
        ax.plot(1e3 * L["ref_P_Cn_x"][k], 1e3 * L["ref_P_Cn_y"][k], "k--", lw=1, label="target")
        ax.plot(1e3 * L["true_P_Cn_x"][k], 1e3 * L["true_P_Cn_y"][k],
                color=_COLOURS.get(run.feedback, "C3"), lw=1, label="handle (true)")  # fmt: skip
        ax.set_title(f"guidance, {run.feedback}")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_aspect("equal")
        _legend(ax, fontsize=7)


def _forces(runs, ax) -> None:
    for run in _pick(runs, "guidance", "impedance"):
        L = run.log
        k = _t(L) >= 0
        F_des = np.hypot(L["ctrl_F_h_des_x"], L["ctrl_F_h_des_y"])[k]
        F = np.hypot(L["true_F_Cn_x"], L["true_F_Cn_y"])[k]
        c = _COLOURS.get(run.feedback, "C3")
        ax.plot(_t(L)[k], F, color=c, lw=0.8, label=f"{run.feedback}: true |F_h|")
        ax.plot(_t(L)[k], F_des, color=c, lw=0.8, ls="--", label=f"{run.feedback}: set point")
    ax.set_title("guidance: handle force against its set point (horizontal)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[N]")
    _legend(ax, fontsize=7, ncol=3)


def _felt(runs, ax) -> None:
    for run in _pick(runs, "transparency"):
        L = run.log
        k = _t(L) >= 0
        F = np.hypot(L["true_F_Cn_x"], L["true_F_Cn_y"])[k]
        ax.plot(_t(L)[k], F, color=_COLOURS.get(run.feedback, "C3"), lw=0.8, label=run.feedback)
    ax.set_title("transparency: felt force (horizontal, true)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[N]")
    _legend(ax, fontsize=7)


def _sweep(runs, ax) -> None:
    for run in _pick(runs, "coupled_stability"):
        if not run.sweep:
            continue
        K, p2p, _ = (np.array(v) for v in zip(*sorted(run.sweep), strict=True))
        c = _COLOURS.get(run.feedback, "C3")
        ax.semilogy(K, 1e3 * p2p, "o-", color=c, ms=3, lw=0.8, label=run.feedback)
        metrics = {m: v for m, v, _ in run.metrics}
        for name, ls in (("linear_stable_stiffness", ":"), ("predicted_stable_stiffness", "-.")):
            if name in metrics:
                ax.axvline(metrics[name], color=c, ls=ls, lw=1)
    ax.axhline(1e3 * STABLE_P2P, color="k", lw=0.8, ls="--", label="stable below")
    ax.set_title("stiffness sweep (dotted: linearised loop's limit; dash-dot: predicted)",
                 fontsize=9)  # fmt: skip
    ax.set_xlabel("K_v [N/m]")
    ax.set_ylabel("peak-to-peak, last 5 s [mm]")
    _legend(ax, fontsize=7)


def _faults(runs, axes) -> None:
    done = [r for r in _pick(runs, "safety") if r.feedback == "virtual"] or _pick(runs, "safety")
    for ax, run in zip(axes, done, strict=False):
        L = run.log
        t = _t(L)
        k = (t > 0.8) & (t < 1.6)
        ax.plot(t[k], L["true_tau_m1"][k], lw=0.8, label="tau_m1 [N m]")
        ax.plot(t[k], L["true_tau_m2"][k], lw=0.8, label="tau_m2 [N m]")
        ax.plot(t[k], L["ctrl_safety_mode"][k], "k", lw=0.8, label="mode (0 active, 2 passive)")
        ax.set_title(f"fault {run.fault} ({run.feedback}) at t = 1 s")
        ax.set_xlabel("t [s]")
        _legend(ax, fontsize=6)


def write_control_report(runs: list[ExerciseRun], tab: pd.DataFrame, out_dir,
                         meta: dict[str, object]) -> dict[str, Path]:  # fmt: skip
    """Write the figures and ``report.html`` into ``out_dir``; their paths."""
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    plots = (
        ("paths", (1, 3), lambda axs: _paths(runs, axs)),
        ("forces", (1, 1), lambda axs: _forces(runs, axs[0])),
        ("felt_force", (1, 1), lambda axs: _felt(runs, axs[0])),
        ("stiffness_sweep", (1, 1), lambda axs: _sweep(runs, axs[0])),
        ("faults", (1, 4), lambda axs: _faults(runs, axs)),
    )
    for name, (nr, nc), draw in plots:
        fig, axs = plt.subplots(nr, nc, figsize=(4.2 * nc if nc > 1 else 9, 3.6), squeeze=False)
        draw(list(axs.ravel()))
        fig.tight_layout()
        paths[name] = fig_dir / f"{name}.png"
        fig.savefig(paths[name], dpi=90)
        plt.close(fig)
    rows = "".join(
        f"<li>{html.escape(str(k))}: {html.escape(str(v))}</li>" for k, v in meta.items()
    )
    imgs = "".join(
        f'<h2>{html.escape(n)}</h2><img src="figures/{p.name}">' for n, p in paths.items()
    )
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>uhp control</title></head>"
            f"<body><h1>uhp control</h1><ul>{rows}</ul><h2>table</h2><pre>"
            f"{html.escape(table_markdown(tab))}</pre>{imgs}</body></html>")  # fmt: skip
    paths["html"] = out / "report.html"
    paths["html"].write_text(page, encoding="utf-8")
    return paths
