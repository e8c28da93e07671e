"""Figures and the HTML report of ``uhp control`` (the runs of :mod:`uhp.experiments.exercises`).

:func:`figures` draws, from the runs, only what was run (:data:`FIGURES`): the handle's path
against the target, one panel per feedback (``guidance``), the handle force against its set
point, the felt force in ``transparency``, the stiffness sweep (peak-to-peak response against
``K_v``, with the linearised loop's limit and the prediction of :mod:`uhp.control.describing`),
and the fault responses (torque and safety mode around each injection).
:func:`write_control_report` saves them as PNG and SVG in ``DIR/figures/`` and writes
``DIR/report.html`` with the comparison table (:func:`uhp.experiments.exercises.comparison`),
through :class:`uhp.experiments.report_page.Page` (the reports' one builder).  Figures are made
without :mod:`matplotlib.pyplot`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .exercises import STABLE_P2P, ExerciseRun, comparison
from .report_page import Page, new_figure, panel_grid

__all__ = ["FIGURES", "figures", "write_control_report"]

#: Figure names and their captions, in report order.
FIGURES: dict[str, str] = {
    "paths": "Guidance (impedance law, closed force loop) of the passive user: the handle's "
    "true path against the target, per feedback, in the horizontal plane.",
    "forces": "Guidance: the true horizontal handle force against the law's set point, per "
    "feedback.",
    "felt_force": "Transparency: the horizontal force the leading user feels (true), per feedback.",
    "stiffness_sweep": "Coupled stability: peak-to-peak handle motion in the last 5 s after a "
    "force pulse on the rigid contact, against the virtual stiffness K_v; dotted: the "
    "linearised loop's limit, dash-dot: the predicted limit, dashed: the stability threshold.",
    "faults": "Safety: the drum torques and the safety mode around each injected fault "
    "(CONTROL.md §3), injected at t = 1 s.",
}
_COLOURS = {"virtual": "C0", "sensor": "C1", "truth": "C2"}
PANEL_WIDTH = 4.2  # in, per panel of a row
PANEL_HEIGHT = 3.6  # in
WIDE = 9.0  # in, a figure of one panel
MM = 1e3  #: [mm/m]


def _legend(ax: Axes, **kw) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _pick(runs: Sequence[ExerciseRun], exercise: str, law: str | None = None) -> list:
    return [r for r in runs if r.exercise == exercise and (law is None or r.law == law)]


def _logged(log: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """The log's time [s] and the mask of the logged window (after the pre-roll)."""
    t = log["t"].to_numpy()
    return t, t >= 0


def _horizontal(log: pd.DataFrame, name: str) -> np.ndarray:
    return np.hypot(log[f"{name}_x"], log[f"{name}_y"]).to_numpy()


def _paths(runs: Sequence[ExerciseRun]) -> Figure:
    fig, axes = panel_grid(len(runs), 3, PANEL_WIDTH * min(3, len(runs)), PANEL_HEIGHT)
    for ax, run in zip(axes, runs, strict=True):
        L = run.log
        _, k = _logged(L)
        ax.plot(MM * L["ref_P_Cn_x"][k], MM * L["ref_P_Cn_y"][k], "k--", lw=1, label="target")
        ax.plot(MM * L["true_P_Cn_x"][k], MM * L["true_P_Cn_y"][k],
                color=_COLOURS.get(run.feedback, "C3"), lw=1, label="handle (true)")  # fmt: skip
        ax.set_title(f"guidance, {run.feedback}")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_aspect("equal")
        _legend(ax, fontsize=7)
    return fig


def _forces(runs: Sequence[ExerciseRun]) -> Figure:
    fig = new_figure(WIDE, PANEL_HEIGHT)
    ax = fig.subplots()
    for run in runs:
        t, k = _logged(run.log)
        c = _COLOURS.get(run.feedback, "C3")
        ax.plot(t[k], _horizontal(run.log, "true_F_Cn")[k], color=c, lw=0.8,
                label=f"{run.feedback}: true |F_h|")  # fmt: skip
        ax.plot(t[k], _horizontal(run.log, "ctrl_F_h_des")[k], color=c, lw=0.8, ls="--",
                label=f"{run.feedback}: set point")  # fmt: skip
    ax.set_title("guidance: handle force against its set point (horizontal)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[N]")
    _legend(ax, fontsize=7, ncol=3)
    return fig


def _felt(runs: Sequence[ExerciseRun]) -> Figure:
    fig = new_figure(WIDE, PANEL_HEIGHT)
    ax = fig.subplots()
    for run in runs:
        t, k = _logged(run.log)
        ax.plot(t[k], _horizontal(run.log, "true_F_Cn")[k],
                color=_COLOURS.get(run.feedback, "C3"), lw=0.8, label=run.feedback)  # fmt: skip
    ax.set_title("transparency: felt force (horizontal, true)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[N]")
    _legend(ax, fontsize=7)
    return fig


def _sweep(runs: Sequence[ExerciseRun]) -> Figure:
    fig = new_figure(WIDE, PANEL_HEIGHT)
    ax = fig.subplots()
    for run in runs:
        K, p2p, _ = (np.array(v) for v in zip(*sorted(run.sweep), strict=True))
        c = _COLOURS.get(run.feedback, "C3")
        ax.semilogy(K, MM * p2p, "o-", color=c, ms=3, lw=0.8, label=run.feedback)
        metrics = {m: v for m, v, _ in run.metrics}
        for name, ls in (("linear_stable_stiffness", ":"), ("predicted_stable_stiffness", "-.")):
            if np.isfinite(metrics.get(name, np.nan)):
                ax.axvline(metrics[name], color=c, ls=ls, lw=1)
    ax.axhline(MM * STABLE_P2P, color="k", lw=0.8, ls="--", label="stable below")
    ax.set_title("stiffness sweep (dotted: linearised loop's limit; dash-dot: predicted)",
                 fontsize=9)  # fmt: skip
    ax.set_xlabel("K_v [N/m]")
    ax.set_ylabel("peak-to-peak, last 5 s [mm]")
    _legend(ax, fontsize=7)
    return fig


def _faults(runs: Sequence[ExerciseRun]) -> Figure:
    fig, axes = panel_grid(len(runs), 2, 2 * PANEL_WIDTH, PANEL_HEIGHT)
    for ax, run in zip(axes, runs, strict=True):
        L = run.log
        t = L["t"].to_numpy()
        k = (t > 0.8) & (t < 1.6)
        ax.plot(t[k], L["true_tau_m1"][k], lw=0.8, label="tau_m1 [N m]")
        ax.plot(t[k], L["true_tau_m2"][k], lw=0.8, label="tau_m2 [N m]")
        ax.plot(t[k], L["ctrl_safety_mode"][k], "k", lw=0.8, label="mode (0 active, 2 passive)")
        ax.set_title(f"fault {run.fault} ({run.feedback}) at t = 1 s")
        ax.set_xlabel("t [s]")
        _legend(ax, fontsize=6)
    return fig


def figures(runs: Sequence[ExerciseRun]) -> dict[str, Figure]:
    """The figures of what was run (:data:`FIGURES`), by name, one panel per run drawn.

    ``paths`` and ``forces`` need a ``guidance`` run of the impedance law, ``felt_force`` a
    ``transparency`` run, ``stiffness_sweep`` a ``coupled_stability`` run with its sweep,
    ``faults`` a ``safety`` run (those on the virtual sensors if any, else all).
    """
    guided = [r for r in _pick(runs, "guidance", "impedance") if not r.log.empty]
    safety = [r for r in _pick(runs, "safety") if not r.log.empty]
    virtual = [r for r in safety if r.feedback == "virtual"]
    chosen: dict[str, tuple[Callable[[Sequence[ExerciseRun]], Figure], list]] = {
        "paths": (_paths, guided),
        "forces": (_forces, guided),
        "felt_force": (_felt, [r for r in _pick(runs, "transparency") if not r.log.empty]),
        "stiffness_sweep": (_sweep, [r for r in _pick(runs, "coupled_stability") if r.sweep]),
        "faults": (_faults, virtual or safety),
    }
    return {name: draw(some) for name, (draw, some) in chosen.items() if some}


def write_control_report(
    runs: list[ExerciseRun], tab: pd.DataFrame, out_dir: str | Path, meta: Mapping[str, object]
) -> dict[str, Path]:
    """Write the figures (:func:`figures`, ``figures/*.png`` and ``*.svg``) and
    ``report.html`` into ``out_dir``.

    Parameters
    ----------
    runs : list of ExerciseRun
        From :func:`uhp.experiments.exercises.run_all`.
    tab : DataFrame
        :func:`uhp.experiments.exercises.table` of ``runs``.
    out_dir : str or Path
        Created if needed; existing files of the same names are replaced.
    meta : mapping
        What the run was (shown in a table as given).

    Returns
    -------
    dict of str to Path
        ``"html"``: the report; ``"<figure>.png"``, ``"<figure>.svg"``: each figure file.
    """
    page = Page(out_dir, "uhp control")
    page.heading("uhp control: the interaction-control exercises on the digital twin", 1)
    page.paragraph(
        "Each law of CONTROL.md §5 runs on the twin's truth robot with each feedback source: "
        "virtual (the online estimator alone), sensor (the handle's force sensor), truth (the "
        "twin's true signals, the bound). The metrics are computed against the twin's true "
        "signals, tangentially."
    )
    page.heading("Run")
    page.fields(meta)
    page.heading("Comparison table")
    page.paragraph("One row per exercise, law, fault and metric; one column per feedback.")
    head, rows = comparison(tab)
    page.table(head, rows, missing="n/a")
    notes = [n for run in runs for n in run.notes]
    if notes:
        page.bullets(notes)
    figs = figures(runs)
    if figs:
        page.heading("Figures")
        for name, fig in figs.items():
            page.figure(name, fig, FIGURES[name])
    page.write("report.html")
    return page.paths
