"""The report of a tolerance study (``uhp study``): ``summary.md``, figures and ``study.html``.

Everything is drawn from the tables :mod:`uhp.experiments.study` computes (this module does not
import it): the per-seed table, :func:`uhp.experiments.study.summarise`,
:func:`uhp.experiments.study.sensitivity` and :func:`uhp.experiments.study.one_at_a_time`.

* ``histograms``: per metric, the distribution over the seeds of uhp's error against the
  reference sensor and against the truth, with the paper's figure (or target);
* ``sensitivity``: per metric with a target (against the truth), the deviations that explain
  most of its variance across the seeds.

Figures are made without :mod:`matplotlib.pyplot` and saved as PNG and SVG; the page is a
:class:`uhp.experiments.report_page.Page` (the reports' one builder).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .report_page import Cell, Num, Page, markdown_table, panel_grid, write_atomic

__all__ = ["FIGURES", "figures", "summary_markdown", "write_study_report"]

#: Figure names and their captions.
FIGURES: dict[str, str] = {
    "histograms": "Distribution over the seeds of uhp's error against the reference sensor "
    "and against the truth, per experiment and metric; the vertical line is the paper's "
    "figure or the target.",
    "sensitivity": "Fraction of each metric's variance across the seeds (against the truth) "
    "explained by one deviation (least squares on the standardised deviation and its "
    "magnitude): the eight largest per metric.",
}
TOP = 3  #: sensitivities listed per metric in the summary
BARS = 8  #: deviations per panel of the sensitivity figure
AGAINST = ("reference", "truth")  #: the errors' references, as in the per-seed table
_STYLE = {"reference": {"color": "C1"}, "truth": {"color": "k"}}


def _scale(unit: str) -> float:
    return 1e3 if unit == "mm" else 1.0


class _Panel(NamedTuple):
    """One histogram panel: its metric, unit, target [unit] and values [unit] per reference."""

    experiment: str
    metric: str
    unit: str
    goal: float
    values: dict[str, np.ndarray]


def _histogram_panels(table: pd.DataFrame, summary: pd.DataFrame) -> list[_Panel]:
    """A panel per metric of ``summary`` with a finite value in ``table`` (no empty panel)."""
    panels = []
    for experiment, metric in dict.fromkeys(zip(summary["experiment"], summary["metric"],
                                                strict=True)):  # fmt: skip
        rows = summary[(summary["experiment"] == experiment) & (summary["metric"] == metric)]
        unit, goal = rows["unit"].iloc[0], float(rows["target"].iloc[0])
        values = {}
        for against in AGAINST:
            col = f"{experiment}.{metric}.{against}"
            v = table[col].to_numpy(dtype=float) if col in table else np.empty(0)
            if np.isfinite(v).any():
                values[against] = v[np.isfinite(v)] * _scale(unit)
        if values:
            panels.append(_Panel(experiment, metric, unit, goal, values))
    return panels


def _histograms(panels: list[_Panel], n_robots: int) -> Figure:
    fig, axes = panel_grid(len(panels), 4, 12.0, 2.4)
    for ax, panel in zip(axes, panels, strict=True):
        for against, v in panel.values.items():
            ax.hist(v, bins=20, histtype="step", label=f"vs {against}", **_STYLE[against])
        if math.isfinite(panel.goal):
            ax.axvline(panel.goal, color="C3", lw=0.9, alpha=0.7, label="paper / target")
        ax.set_title(f"{panel.experiment}: {panel.metric}", fontsize=9)
        ax.set_xlabel(panel.unit, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"uhp study: errors over {n_robots} truth robots")
    return fig


def _sensitivity_figure(sens: pd.DataFrame, metrics: list[str]) -> Figure:
    fig, axes = panel_grid(len(metrics), 2, 12.0, 2.6)
    for ax, metric in zip(axes, metrics, strict=True):
        rows = sens[sens["metric"] == metric].nsmallest(BARS, "rank")[::-1]
        colours = ["C0" if abs(s) >= abs(m) else "C2"
                   for s, m in zip(rows["signed"], rows["magnitude"], strict=True)]  # fmt: skip
        ax.barh(rows["deviation"], rows["r2"], color=colours)
        ax.set_title(metric, fontsize=9)
        ax.set_xlabel("fraction of variance explained (blue: by sign, green: by magnitude)",
                      fontsize=7)  # fmt: skip
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3, axis="x")
    fig.suptitle("uhp study: which deviation drives each metric")
    return fig


def figures(table: pd.DataFrame, summary: pd.DataFrame, sens: pd.DataFrame) -> dict[str, Figure]:
    """The study's figures (:data:`FIGURES`), by name: the histograms of the metrics with a
    finite value, the sensitivity figure if ``sens`` has rows (none without data)."""
    out = {}
    panels = _histogram_panels(table, summary)
    if panels:
        out["histograms"] = _histograms(panels, len(table))
    with_target = summary[np.isfinite(summary["target"]) & (summary["against"] == "truth")]
    metrics = [f"{r.experiment}.{r.metric}.truth" for r in with_target.itertuples()]
    r2 = sens["r2"].to_numpy(dtype=float)  # (an empty table's column is of objects)
    metrics = [m for m in metrics if np.isfinite(r2[sens["metric"] == m]).any()]
    if metrics:
        out["sensitivity"] = _sensitivity_figure(sens, metrics)
    return out


# ---------------------------------------------------------------------------------------------
# tables as text


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.0f} %"


def _paper_rows(summary: pd.DataFrame) -> list[list[Cell]]:
    rows = []
    goal = summary[np.isfinite(summary["target"])]
    for (experiment, _), g in goal.groupby(["experiment", "metric"], sort=False):
        first = g.iloc[0]
        missing = pd.Series(math.nan, index=["median", "p95", "worst", "pass_rate"])
        ref, tru = (
            g[g["against"] == a].iloc[0] if (g["against"] == a).any() else missing
            for a in ("reference", "truth")
        )
        u = first["unit"]
        rows.append(
            [experiment, first["quantity"], Num(first["target"], u), Num(ref["median"], u),
             Num(ref["p95"], u), Num(ref["worst"], u), _pct(ref["pass_rate"]),
             Num(tru["median"], u), Num(tru["p95"], u), Num(tru["worst"], u),
             _pct(tru["pass_rate"])]
        )  # fmt: skip
    return rows


PAPER_HEAD = ["experiment", "quantity", "paper / target", "median vs ref", "p95 vs ref",
              "worst vs ref", "pass rate vs ref", "median vs truth", "p95 vs truth",
              "worst vs truth", "pass rate vs truth"]  # fmt: skip
ALL_HEAD = ["experiment", "metric", "against", "n", "median", "p95", "worst"]
SENS_HEAD = ["metric", "deviation", "rank", "R²", "per SD of the deviation (95 % CI)",
             "per SD of its magnitude (95 % CI)"]  # fmt: skip
OAT_HEAD = ["metric", "deviation", "one-at-a-time +band", "fit +band (95 % CI)",
            "one-at-a-time -band", "fit -band (95 % CI)"]  # fmt: skip


def _all_rows(summary: pd.DataFrame) -> list[list[Cell]]:
    return [
        [r.experiment, r.metric, r.against, int(r.n), Num(r.median, r.unit), Num(r.p95, r.unit),
         Num(r.worst, r.unit)]
        for r in summary.itertuples()
    ]  # fmt: skip


def _ci(v: float, lo: float, hi: float) -> str:
    return f"{v:+.3g} [{lo:+.3g}, {hi:+.3g}]"


def _sens_rows(sens: pd.DataFrame, metrics: list[str]) -> list[list[Cell]]:
    rows = []
    for metric in metrics:
        for r in sens[sens["metric"] == metric].nsmallest(TOP, "rank").itertuples():
            name = f"{r.deviation} (= {r.aliases})" if r.aliases else r.deviation
            rows.append(
                [metric, name, str(r.rank), f"{r.r2:.2f}",
                 _ci(r.signed, r.signed_lo, r.signed_hi),
                 _ci(r.magnitude, r.magnitude_lo, r.magnitude_hi)]
            )  # fmt: skip
    return rows


def _oat_rows(oat: pd.DataFrame) -> list[list[Cell]]:
    def pm(v: float, ci: float) -> str:
        return f"{v:+.3g} ± {ci:.2g}"

    return [
        [r.metric, r.deviation, f"{r.oat_plus:+.3g}", pm(r.fit_plus, r.fit_plus_ci),
         f"{r.oat_minus:+.3g}", pm(r.fit_minus, r.fit_minus_ci)]
        for r in oat.itertuples()
    ]  # fmt: skip


def _sens_metrics(summary: pd.DataFrame, sens: pd.DataFrame) -> list[str]:
    goal = summary[np.isfinite(summary["target"])]
    names = [f"{r.experiment}.{r.metric}.{r.against}" for r in goal.itertuples()]
    return [m for m in names if (sens["metric"] == m).any()]


def _failure_rows(failures: Mapping[int, str]) -> list[list[Cell]]:
    return [[str(seed), error] for seed, error in sorted(failures.items())]


def summary_markdown(
    summary: pd.DataFrame,
    sens: pd.DataFrame,
    oat: pd.DataFrame,
    failures: Mapping[int, str],
    meta: Mapping[str, object],
) -> str:
    """``summary.md``: the run, the paper's rows with pass rates, every metric, the top
    sensitivities, the one-at-a-time check and the failed seeds with their errors."""
    parts = [
        "# uhp study",
        "",
        markdown_table(["", ""], [[str(k), str(v)] for k, v in meta.items()]),
    ]
    parts += [
        "", "## The paper's rows and the further targets", "",
        "Pass rate: the fraction of the seeds done whose error is below the paper's figure "
        "(the target for the rows not in the paper). Positions in mm, forces in N.", "",
        markdown_table(PAPER_HEAD, _paper_rows(summary)),
        "", "## Every metric", "", markdown_table(ALL_HEAD, _all_rows(summary)),
    ]  # fmt: skip
    metrics = _sens_metrics(summary, sens)
    if metrics:
        parts += [
            "", f"## Sensitivities (top {TOP} per metric with a target)", "",
            "Each deviation fitted on its own (least squares of the metric on the standardised "
            "deviation and on its standardised magnitude); R² is the fraction of the metric's "
            "variance across the seeds it explains; the coefficients are the metric's change "
            "per standard deviation, SI units (m, N). \"a (= b)\": the draws of a and b are "
            "proportional over the seeds, so the fit cannot tell their effects apart (the "
            "one-at-a-time check can, for a robot deviation).", "",
            markdown_table(SENS_HEAD, _sens_rows(sens, metrics)),
        ]  # fmt: skip
    if len(oat):
        parts += [
            "", "## One-at-a-time check of the top robot deviations", "",
            "The change of the metric (SI units) from the nominal robot to the robot with only "
            "that deviation, at the edges of its band, against the sensitivity fit's.", "",
            markdown_table(OAT_HEAD, _oat_rows(oat)),
        ]  # fmt: skip
    parts += ["", "## Failed seeds", ""]
    if failures:
        parts.append(markdown_table(["seed", "error"], _failure_rows(failures)))
    else:
        parts.append("None.")
    return "\n".join(parts) + "\n"


def _study_page(
    out: Path,
    figs: Mapping[str, Figure],
    summary: pd.DataFrame,
    sens: pd.DataFrame,
    oat: pd.DataFrame,
    failures: Mapping[int, str],
    meta: Mapping[str, object],
) -> Page:
    page = Page(out, "uhp study")
    page.heading("uhp study: the paper's experiments over the truth robots the tolerances allow", 1)
    page.fields(meta)
    page.heading("The paper's rows and the further targets")
    page.paragraph(
        "Pass rate: the fraction of the seeds done whose error is below the paper's figure (the "
        "target for the rows not in the paper). Positions in mm, forces in N."
    )
    page.table(PAPER_HEAD, _paper_rows(summary))
    page.heading("Figures")
    for name, fig in figs.items():
        page.figure(name, fig, FIGURES[name])
    if not figs:
        page.paragraph("None: no seed has a finite metric.")
    page.heading("Sensitivities")
    sens_rows = _sens_rows(sens, _sens_metrics(summary, sens))
    if sens_rows:
        page.paragraph(
            "Each deviation fitted on its own: least squares of the metric on the standardised "
            "deviation and on its standardised magnitude, 95 % confidence intervals, SI units "
            "per standard deviation.",
            note=True,
        )
        page.table(SENS_HEAD, sens_rows)
    else:
        page.paragraph("None: too few seeds done for the fits.")
    page.heading("One-at-a-time check")
    if len(oat):
        page.table(OAT_HEAD, _oat_rows(oat))
    else:
        page.paragraph("Not run.")
    page.heading("Every metric")
    page.table(ALL_HEAD, _all_rows(summary))
    page.heading("Failed seeds")
    if failures:
        page.table(["seed", "error"], _failure_rows(failures))
    else:
        page.paragraph("None.")
    return page


def write_study_report(
    out_dir: str | Path,
    table: pd.DataFrame,
    summary: pd.DataFrame,
    sens: pd.DataFrame,
    oat: pd.DataFrame,
    failures: Mapping[int, str],
    meta: Mapping[str, object],
) -> dict[str, Path]:
    """Write ``summary.md``, the figures (``figures/*.png``, ``*.svg``) and ``study.html``.

    Returns
    -------
    dict of str to Path
        ``"summary_md"``, ``"html"`` and ``"<figure>.<png|svg>"``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {
        "summary_md": write_atomic(out / "summary.md",
                                   summary_markdown(summary, sens, oat, failures, meta)),
    }  # fmt: skip
    figs = figures(table, summary, sens) if len(table) else {}
    page = _study_page(out, figs, summary, sens, oat, failures, meta)
    page.write("study.html")
    return {**paths, **page.paths}
