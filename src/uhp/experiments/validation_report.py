"""Figures in the style of the paper's Figs 15-19 and the HTML validation report.

:func:`figures` draws, from the results of :func:`uhp.experiments.validation.run_experiment`, one
figure per validation figure of the paper (paper §5) and one the paper does not have:

* ``fig15_kinematics``: ``x_Cn``, ``y_Cn`` estimated from ``q_m, n_SA, n_SB`` against the
  inclinometer reference and the truth, and the horizontal position error below.
* ``fig16_drive``: ``F_SA``, ``F_SB`` from the motor torque (Eq 19 and the torque map) against
  ``k·n`` from the potentiometers and the truth; the error below.
* ``fig17_pantograph``: the tangential ``F_Tr`` from the drive model against ``F_Tr`` from the
  force sensor and the Pantograph dynamics, and the truth; the error below.
* ``fig18_whole_position``, ``fig19_whole_force``: the same for the whole-system test.
* ``contact_force``: the tangential ``F_Cn`` estimate against the force sensor and the truth,
  in the pantograph and whole-system tests.

Every error is computed as :func:`uhp.experiments.validation.metrics` computes it, per sample, on
the full log (the figures draw the same series: :func:`uhp.experiments.validation.position_series`,
:func:`~uhp.experiments.validation.spring_series`, :func:`~uhp.experiments.validation.force_series`;
this module imports :mod:`uhp.experiments.validation`, never the other way round); only the plotted
lines are thinned to at most :data:`MAX_PLOT_POINTS` points.
The metric values in the titles are those of the results.  :func:`write_report` saves the
figures as PNG and SVG and writes a self-contained HTML page with the validation table, through
:class:`uhp.experiments.report_page.Page` (the pages' one builder).

Figures are :class:`matplotlib.figure.Figure` objects made without :mod:`matplotlib.pyplot`,
so nothing needs a display (they render with the Agg and SVG backends).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..model.params import Params
from ..twin.scenarios import EXPERIMENTS
from .report_page import Num, Page, axes_without_data, new_figure, number
from .validation import (
    EXTRA,
    PAPER,
    ExperimentResult,
    force_series,
    position_series,
    spring_series,
)

__all__ = ["FIGURES", "MAX_PLOT_POINTS", "figures", "write_report"]

#: Figure names and what they show (the HTML captions), in report order.
FIGURES: dict[str, str] = {
    "fig15_kinematics": "Paper Fig 15, kinematics test: contact point P_Cn estimated from the "
    "drum angles and the upper-spring potentiometers, against the inclinometer and the truth.",
    "fig16_drive": "Paper Fig 16, drive test: upper-spring forces F_SA, F_SB estimated from "
    "the motor torques (Eq 19 and the torque map), against k·n from the potentiometers and the "
    "truth.",
    "fig17_pantograph": "Paper Fig 17, pantograph test: tangential transmission force F_Tr "
    "from the drive model, against F_Tr from the force sensor and the Pantograph dynamics, and "
    "the truth.",
    "fig18_whole_position": "Paper Fig 18, whole-system test: contact point P_Cn, against the "
    "inclinometer and the truth.",
    "fig19_whole_force": "Paper Fig 19, whole-system test: tangential F_Tr from the drive "
    "model, against the force sensor and the Pantograph dynamics, and the truth.",
    "contact_force": "Not in the paper: tangential contact force F_Cn estimated by uhp, "
    "against the force sensor and the truth, in the pantograph and whole-system tests.",
}

MAX_PLOT_POINTS = 2000  #: points per plotted line at most (the data are never thinned)
MM = 1e3  #: [mm/m] positions are shown in mm
FIG_WIDTH = 11.0  # in
PANEL_HEIGHT = 2.3  # in, per row of panels
TITLE_HEIGHT = 0.6  # in, for the three-line title
CONTACT_COLUMN_WIDTH = FIG_WIDTH / 1.5  # in, per experiment in the contact-force figure
XYZ = ("x", "y", "z")

# One look for each source of a signal, in every figure.
_EST = {"color": "C0", "lw": 1.3}
_REF = {"color": "C1", "lw": 1.0, "ls": "--"}
_TRUE = {"color": "k", "lw": 0.8, "ls": ":"}
_TARGET = {"color": "C3", "lw": 0.9, "alpha": 0.7}
_GRID_ALPHA = 0.3


def _spring_constants(
    result: ExperimentResult, p: Params, truth: Params | None
) -> tuple[np.ndarray, str]:
    """The truth's spring constants and the label of the truth line.

    From the result's truth robot, else ``truth``, else the nominal ones stand in (and the
    label says so).
    """
    if result.truth is not None:
        return np.asarray(result.truth.drive.k_S, dtype=float), "truth"
    if truth is not None:
        return np.asarray(truth.drive.k_S, dtype=float), "truth"
    return np.asarray(p.drive.k_S, dtype=float), "true n × nominal k (true k not given)"


# ---------------------------------------------------------------------------------------------
# drawing


def _envelope(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At most about :data:`MAX_PLOT_POINTS` points of ``y(t)`` that keep its extremes.

    The samples are split into bins; each bin keeps its smallest and its largest value, in
    time order (the line drawn spans the same range as the full one, so a maximum quoted in a
    title is visible in the plot).  NaN samples stay NaN (gaps) where a bin has no other.
    """
    k = math.ceil(2 * t.size / MAX_PLOT_POINTS)  # samples per bin, two kept from each
    if k <= 2:
        return t, y
    m = t.size // k * k
    bins = y[:m].reshape(-1, k)
    lo = np.argmin(np.where(np.isnan(bins), np.inf, bins), axis=1)
    hi = np.argmax(np.where(np.isnan(bins), -np.inf, bins), axis=1)
    start = k * np.arange(bins.shape[0])
    idx = np.stack([start + np.minimum(lo, hi), start + np.maximum(lo, hi)], -1).ravel()
    idx = np.concatenate([idx, np.arange(m, t.size)])  # the last partial bin, whole
    return t[idx], y[idx]


def _metric_text(result: ExperimentResult, quantity: str, reference: str) -> str:
    """``"vs <reference>: mean …, max … (paper: …)\\nvs truth: mean …, max …"``."""
    m = result.metrics
    scale, unit = (MM, "mm") if quantity == "P_Cn" else (1.0, "N")
    parts = []
    for against, label in (("reference", f"vs {reference}"), ("truth", "vs truth")):
        mean = m[f"{quantity}.mean"][against] * scale
        mx = m[f"{quantity}.max"][against] * scale
        parts.append(f"{label}: mean {number(mean, unit)}, max {number(mx, unit)}")
    paper = []
    for stat in ("mean", "max"):
        key = f"{result.name}.{quantity}.{stat}"
        if key in PAPER:
            paper.append(f"{stat} < {number(PAPER[key][1] * scale, unit)}")
    if paper:
        parts[0] += f" (paper: {', '.join(paper)})"
    return "\n".join(parts)


Target = tuple[str, float, str]  # label, value [SI], line style


def _targets(name: str, quantity: str) -> list[Target]:
    """The paper's (and the extra) targets of one quantity: mean dashed, max dotted."""
    out = []
    for stat, ls in (("mean", "--"), ("max", ":")):
        key = f"{name}.{quantity}.{stat}"
        entry = {**PAPER, **EXTRA}.get(key)
        if entry is not None and np.isfinite(entry[1]):
            out.append((f"{'paper' if key in PAPER else 'target'}: {stat}", entry[1], ls))
    return out


Trace = tuple[str, np.ndarray, dict[str, Any]]


def _draw(
    ax: Axes, t: np.ndarray, traces: Sequence[Trace], ylabel: str, legend: bool = True
) -> None:
    for label, y, style in traces:
        ax.plot(*_envelope(t, y), label=label, **style)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=_GRID_ALPHA)
    if legend:  # beside the panel, where it hides no data
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)


def _draw_targets(ax: Axes, targets: Sequence[Target], scale: float) -> None:
    for label, value, ls in targets:
        ax.axhline(value * scale, ls=ls, label=label, **_TARGET)


def _stacked(
    title: str,
    t: np.ndarray,
    panels: Sequence[tuple[str, Sequence[Trace]]],
    errors: Sequence[Trace],
    error_label: str,
    targets: Sequence[Target] = (),
    target_scale: float = 1.0,
) -> Figure:
    """Signal panels over one error panel, sharing the time axis."""
    n = len(panels) + 1
    fig = new_figure(FIG_WIDTH, PANEL_HEIGHT * n + TITLE_HEIGHT)
    axes = fig.subplots(n, 1, sharex=True)
    for ax, (ylabel, traces) in zip(axes[:-1], panels, strict=True):
        _draw(ax, t, traces, ylabel)
    _draw_targets(axes[-1], targets, target_scale)
    _draw(axes[-1], t, errors, error_label)
    axes[-1].set_ylim(bottom=0.0)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_xlim(t[0], t[-1])
    fig.suptitle(title, fontsize="medium")
    return fig


def _position_figure(p: Params, result: ExperimentResult, fig_no: int, test: str) -> Figure:
    s = position_series(p, result.log)
    t = result.log["t"].to_numpy()
    panels = [
        (
            f"{a}_Cn [mm]",
            [
                ("truth", s.true[:, j] * MM, _TRUE),
                ("uhp estimate (q_m, n_SA, n_SB)", s.est[:, j] * MM, _EST),
                ("inclinometer (reference)", s.ref[:, j] * MM, _REF),
            ],
        )
        for j, a in enumerate(("x", "y"))
    ]
    errors = [
        ("vs inclinometer", s.err_ref * MM, _EST),
        ("vs truth", s.err_true * MM, {**_TRUE, "color": "C2", "ls": "-"}),
    ]
    title = (
        f"Fig {fig_no} ({test} test): contact point P_Cn\n"
        f"horizontal error {_metric_text(result, 'P_Cn', 'inclinometer')}"
    )
    return _stacked(title, t, panels, errors, "|ΔP_Cn,xy| [mm]", _targets(result.name, "P_Cn"), MM)


def _transmission_figure(p: Params, result: ExperimentResult, fig_no: int, test: str) -> Figure:
    s = force_series(p, result.log)
    t = result.log["t"].to_numpy()
    panels = [
        (
            f"F_Tr,{a} [N]",
            [
                ("truth", s.F_Tr_true[:, j], _TRUE),
                ("drive model (n_SA, n_SB, q_m)", s.F_Tr_est[:, j], _EST),
                ("force sensor + Pantograph dynamics", s.F_Tr_ref[:, j], _REF),
            ],
        )
        for j, a in enumerate(("x", "y"))
    ]
    errors = [
        ("vs force sensor + dynamics", s.F_Tr_err_ref, _EST),
        ("vs truth", s.F_Tr_err_true, {**_TRUE, "color": "C2", "ls": "-"}),
    ]
    title = (
        f"Fig {fig_no} ({test} test): tangential transmission force F_Tr\n"
        f"error {_metric_text(result, 'F_Tr', 'force sensor + dynamics')}"
    )
    return _stacked(title, t, panels, errors, "|ΔF_Tr| [N]", _targets(result.name, "F_Tr"))


def _drive_figure(p: Params, result: ExperimentResult, truth: Params | None) -> Figure:
    k_true, truth_label = _spring_constants(result, p, truth)
    s = spring_series(p, result.log, k_true, result.k_t_reported)
    t = result.log["t"].to_numpy()
    panels = [
        (
            f"F_S{spring} [N]",
            [
                (truth_label, s.true[:, j], _TRUE),
                ("uhp estimate (τ_m, q_m; Eq 19)", s.est[:, j], _EST),
                ("k·n (potentiometer, reference)", s.ref[:, j], _REF),
            ],
        )
        for j, spring in enumerate("AB")
    ]
    errors = [
        ("A vs potentiometer", s.err_ref[:, 0], _EST),
        ("B vs potentiometer", s.err_ref[:, 1], {**_EST, "color": "C4"}),
        ("A vs truth", s.err_true[:, 0], {**_TRUE, "color": "C0"}),
        ("B vs truth", s.err_true[:, 1], {**_TRUE, "color": "C4"}),
    ]
    title = (
        "Fig 16 (drive test): upper-spring forces, Pantograph locked at P0\n"
        f"error {_metric_text(result, 'F_S', 'potentiometer')}"
    )
    return _stacked(title, t, panels, errors, "|ΔF_S| [N]", _targets(result.name, "F_S"))


def _contact_figure(p: Params, results: Mapping[str, ExperimentResult]) -> Figure:
    names = [n for n in ("pantograph", "whole") if n in results]
    fig = new_figure(CONTACT_COLUMN_WIDTH * max(1, len(names)), 3 * PANEL_HEIGHT + TITLE_HEIGHT)
    axes = fig.subplots(3, len(names), sharex="col", squeeze=False)
    for col, name in enumerate(names):
        r = results[name]
        s = force_series(p, r.log)
        t = r.log["t"].to_numpy()
        for j, a in enumerate(("x", "y")):
            traces = [
                ("truth", s.F_Cn_true[:, j], _TRUE),
                ("uhp estimate", s.F_Cn_est[:, j], _EST),
                ("force sensor", s.F_Cn_ref[:, j], _REF),
            ]
            _draw(axes[j, col], t, traces, f"F_Cn,{a} [N]", legend=False)
        ax = axes[2, col]
        _draw_targets(ax, _targets(name, "F_Cn"), 1.0)
        errors = [
            ("vs force sensor", s.F_Cn_err_ref, _EST),
            ("vs truth", s.F_Cn_err_true, {**_TRUE, "color": "C2", "ls": "-"}),
        ]
        _draw(ax, t, errors, "|ΔF_Cn| [N]", legend=False)
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel("t [s]")
        ax.set_xlim(t[0], t[-1])
        text = _metric_text(r, "F_Cn", "force sensor")
        axes[0, col].set_title(f"{name} test\n{text}", fontsize="small")
    handles: dict[str, Any] = {}
    for ax in axes[[0, 2], 0]:  # one legend for the figure: signals, then errors and targets
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    fig.legend(
        list(handles.values()), list(handles), loc="outside lower center",
        ncols=len(handles), fontsize="small", frameon=False,
    )  # fmt: skip
    fig.suptitle("Tangential contact force F_Cn (not in the paper)", fontsize="medium")
    return fig


def figures(
    results: Mapping[str, ExperimentResult], p: Params, *, truth: Params | None = None
) -> dict[str, Figure]:
    """The figures of the paper's Figs 15-19 and of the contact force, from the results.

    Parameters
    ----------
    results : mapping of experiment name to ExperimentResult
        From :func:`uhp.experiments.validation.run_experiment` (any subset of the four experiments).
    p : Params
        The nominal parameter set the estimates were made with.
    truth : Params, optional
        The truth robot's parameters (``TruthRobot.params``): only its spring constants are
        used, for the truth line of Fig 16 (the log has the true elongations but not the true
        ``k_S``) when the results do not carry it.  Without either the nominal ``k_S``
        stands in and the line says so; the titles always show the results' metrics.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        Keyed by the names of :data:`FIGURES`, in that order, for the experiments present.
        Positions in mm, forces in N, time in s.
    """
    out: dict[str, Figure] = {}
    if "kinematics" in results:
        out["fig15_kinematics"] = _position_figure(p, results["kinematics"], 15, "kinematics")
    if "drive" in results:
        out["fig16_drive"] = _drive_figure(p, results["drive"], truth)
    if "pantograph" in results:
        out["fig17_pantograph"] = _transmission_figure(p, results["pantograph"], 17, "pantograph")
    if "whole" in results:
        out["fig18_whole_position"] = _position_figure(p, results["whole"], 18, "whole-system")
        out["fig19_whole_force"] = _transmission_figure(p, results["whole"], 19, "whole-system")
    if "pantograph" in results or "whole" in results:
        out["contact_force"] = _contact_figure(p, results)
    return out


# ---------------------------------------------------------------------------------------------
# HTML

TABLE_HEAD = ["experiment", "quantity", "paper", "uhp vs reference sensor", "uhp vs truth",
              "beats paper"]  # fmt: skip


def _verdict(value: object) -> bool | None:
    """``beats_paper`` as a bool, None where there is no target (None or NaN)."""
    return None if value is None or pd.isna(value) else bool(value)


def _summary(table: pd.DataFrame) -> str:
    """How many of the paper's results and of the further targets are beaten."""
    extra = {what for what, _, _ in EXTRA.values()}
    verdicts = [(_verdict(r.beats_paper), r.quantity in extra) for r in table.itertuples()]
    paper = [ok for ok, is_extra in verdicts if ok is not None and not is_extra]
    targets = [ok for ok, is_extra in verdicts if ok is not None and is_extra]
    summary = f"{sum(paper)} of the paper's {len(paper)} results beaten"
    if targets:
        summary += f", {sum(targets)} of {len(targets)} further targets met"
    n_fail = len(paper) + len(targets) - sum(paper) - sum(targets)
    return summary + (f"; {n_fail} not (highlighted)." if n_fail else ".")


def _validation_table(page: Page, table: pd.DataFrame) -> None:
    rows, classes = [], []
    for r in table.itertuples():
        ok = _verdict(r.beats_paper)
        rows.append([r.experiment, r.quantity, Num(r.paper, r.unit), Num(r.uhp_reference, r.unit),
                     Num(r.uhp_truth, r.unit), ok])  # fmt: skip
        classes.append("fail" if ok is False else None)
    page.table(TABLE_HEAD, rows, row_classes=classes)


def write_report(
    results: Mapping[str, ExperimentResult],
    table: pd.DataFrame,
    p: Params,
    out_dir: Path,
    *,
    meta: Mapping[str, object],
    truth: Params | None = None,
) -> dict[str, Path]:
    """Write the figures (PNG and SVG) to ``out_dir/figures`` and ``out_dir/report.html``.

    Parameters
    ----------
    results : mapping of experiment name to ExperimentResult
    table : DataFrame
        :func:`uhp.experiments.validation.validation_table` of ``results``.
    p : Params
        The nominal parameter set the estimates were made with.
    out_dir : Path
        Created if needed; existing files of the same names are replaced.
    meta : mapping
        What the run was (shown in a table as given): e.g. parameters source, truth seed,
        command line, uhp version, run time.
    truth : Params, optional
        The truth robot's parameters, for Fig 16's truth line (see :func:`figures`).

    Returns
    -------
    dict of str to Path
        ``"html"``: the report; ``"<figure>.png"``, ``"<figure>.svg"``: each figure file.
        The HTML links the PNGs relatively (``figures/<figure>.png``) and uses no scripts or
        external resources (:class:`uhp.experiments.report_page.Page`).
    """
    names = [n for n in EXPERIMENTS if n in set(table["experiment"])] if len(table) else []
    page = Page(out_dir, "uhp validation report")
    page.heading("uhp validation: the paper's four experiments on the digital twin", 1)
    page.paragraph(
        f"Experiments: {', '.join(names)}. The truth robot differs from the parameter set by "
        "the spec's seeded tolerances; its signals pass through the simulated sensors and are "
        "estimated with the parameter set. Every quantity is measured twice: against the "
        "simulated reference sensor (inclinometer, force sensor, potentiometers: the paper's "
        "protocol, comparable with the paper's numbers) and against the truth, which only the "
        "twin knows. The paper's figures are those of paper §5 (Figs 15-19)."
    )
    page.heading("Run")
    page.fields(meta)
    page.heading("Validation table")
    page.paragraph(
        f'{_summary(table)} Positions in mm, forces in N; "beats paper" compares uhp against '
        "the reference sensor with the paper's figure."
    )
    _validation_table(page, table)
    page.paragraph(
        'Rows marked "–" have no target in the paper. Highlighted rows do not beat the paper.',
        note=True,
    )
    page.heading("Figures")
    page.paragraph(
        f"Time in s, positions in mm, forces in N. The plotted lines are thinned to at most "
        f"{MAX_PLOT_POINTS} points; every error and metric is computed on the full log.",
        note=True,
    )
    not_drawn = []
    for name, fig in figures(results, p, truth=truth).items():
        empty = axes_without_data(fig)  # e.g. a run too short for the differentiator's window
        if empty:
            not_drawn.append(f"{name} (no data in {', '.join(empty)})")
            continue
        page.figure(name, fig, FIGURES[name])
    if not_drawn:
        page.paragraph(f"Not drawn, for want of data in this run: {'; '.join(not_drawn)}.")
    page.write("report.html")
    return page.paths
