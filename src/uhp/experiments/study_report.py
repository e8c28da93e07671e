"""The report of a tolerance study (``uhp study``): ``summary.md``, figures and ``study.html``.

Everything is drawn from the tables :mod:`uhp.experiments.study` computes (this module does not
import it): the per-seed table, :func:`uhp.experiments.study.summarise`,
:func:`uhp.experiments.study.sensitivity` and :func:`uhp.experiments.study.one_at_a_time`.

* ``histograms``: per metric, the distribution over the seeds of uhp's error against the
  reference sensor and against the truth, with the paper's figure (or target);
* ``sensitivity``: per metric with a target (against the truth), the deviations that explain
  most of its variance across the seeds.

Figures are made without :mod:`matplotlib.pyplot` and saved as PNG and SVG.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .validation_report import CSS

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
DPI = 110
TOP = 3  #: sensitivities listed per metric in the summary
BARS = 8  #: deviations per panel of the sensitivity figure


def _scale(unit: str) -> float:
    return 1e3 if unit == "mm" else 1.0


def _panel_grid(n: int, cols: int, width: float, height: float) -> tuple[Figure, list]:
    rows = max(1, math.ceil(n / cols))
    fig = Figure(figsize=(width, height * rows), dpi=DPI, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, list(axes[:n])


def _histograms(table: pd.DataFrame, summary: pd.DataFrame) -> Figure:
    keys = list(dict.fromkeys(zip(summary["experiment"], summary["metric"], strict=True)))
    fig, axes = _panel_grid(len(keys), 4, 12.0, 2.4)
    for ax, (experiment, metric) in zip(axes, keys, strict=True):
        rows = summary[(summary["experiment"] == experiment) & (summary["metric"] == metric)]
        unit, goal = rows["unit"].iloc[0], float(rows["target"].iloc[0])
        for against, style in (("reference", {"color": "C1"}), ("truth", {"color": "k"})):
            col = f"{experiment}.{metric}.{against}"
            if col not in table:
                continue
            v = table[col].to_numpy(dtype=float)
            v = v[np.isfinite(v)] * _scale(unit)
            if v.size:
                ax.hist(v, bins=20, histtype="step", label=f"vs {against}", **style)
        if math.isfinite(goal):
            ax.axvline(goal, color="C3", lw=0.9, alpha=0.7, label="paper / target")
        ax.set_title(f"{experiment}: {metric}", fontsize=9)
        ax.set_xlabel(unit, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    if axes:
        axes[0].legend(fontsize=7)
    fig.suptitle(f"uhp study: errors over {len(table)} truth robots")
    return fig


def _sensitivity_figure(sens: pd.DataFrame, metrics: list[str]) -> Figure:
    fig, axes = _panel_grid(len(metrics), 2, 12.0, 2.6)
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
    """The study's figures (:data:`FIGURES`), by name; the sensitivity figure only if ``sens``
    has rows."""
    out = {"histograms": _histograms(table, summary)}
    with_target = summary[np.isfinite(summary["target"]) & (summary["against"] == "truth")]
    metrics = [f"{r.experiment}.{r.metric}.truth" for r in with_target.itertuples()]
    metrics = [m for m in metrics if (sens["metric"] == m).any()]
    if metrics:
        out["sensitivity"] = _sensitivity_figure(sens, metrics)
    return out


# ---------------------------------------------------------------------------------------------
# tables as text


def _g(x: float, unit: str = "") -> str:
    if not math.isfinite(x):
        return "–"
    return f"{x:.3g} {unit}".strip()


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.0f} %"


def _paper_rows(summary: pd.DataFrame) -> list[list[str]]:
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
            [experiment, first["quantity"], _g(first["target"], u), _g(ref["median"], u),
             _g(ref["p95"], u), _g(ref["worst"], u), _pct(ref["pass_rate"]),
             _g(tru["median"], u), _g(tru["p95"], u), _g(tru["worst"], u), _pct(tru["pass_rate"])]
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


def _all_rows(summary: pd.DataFrame) -> list[list[str]]:
    return [
        [r.experiment, r.metric, r.against, str(r.n), _g(r.median, r.unit), _g(r.p95, r.unit),
         _g(r.worst, r.unit)]
        for r in summary.itertuples()
    ]  # fmt: skip


def _ci(v: float, lo: float, hi: float) -> str:
    return f"{v:+.3g} [{lo:+.3g}, {hi:+.3g}]"


def _sens_rows(sens: pd.DataFrame, metrics: list[str]) -> list[list[str]]:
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


def _oat_rows(oat: pd.DataFrame) -> list[list[str]]:
    def pm(v: float, ci: float) -> str:
        return f"{v:+.3g} ± {ci:.2g}"

    return [
        [r.metric, r.deviation, f"{r.oat_plus:+.3g}", pm(r.fit_plus, r.fit_plus_ci),
         f"{r.oat_minus:+.3g}", pm(r.fit_minus, r.fit_minus_ci)]
        for r in oat.itertuples()
    ]  # fmt: skip


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _sens_metrics(summary: pd.DataFrame, sens: pd.DataFrame) -> list[str]:
    goal = summary[np.isfinite(summary["target"])]
    names = [f"{r.experiment}.{r.metric}.{r.against}" for r in goal.itertuples()]
    return [m for m in names if (sens["metric"] == m).any()]


def _failure_rows(failures: Mapping[int, str]) -> list[list[str]]:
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
    parts = ["# uhp study", "", _md_table(["", ""], [[str(k), str(v)] for k, v in meta.items()])]
    parts += [
        "", "## The paper's rows and the further targets", "",
        "Pass rate: the fraction of the seeds done whose error is below the paper's figure "
        "(the target for the rows not in the paper). Positions in mm, forces in N.", "",
        _md_table(PAPER_HEAD, _paper_rows(summary)),
        "", "## Every metric", "", _md_table(ALL_HEAD, _all_rows(summary)),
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
            _md_table(SENS_HEAD, _sens_rows(sens, metrics)),
        ]  # fmt: skip
    if len(oat):
        parts += [
            "", "## One-at-a-time check of the top robot deviations", "",
            "The change of the metric (SI units) from the nominal robot to the robot with only "
            "that deviation, at the edges of its band, against the sensitivity fit's.", "",
            _md_table(OAT_HEAD, _oat_rows(oat)),
        ]  # fmt: skip
    parts += ["", "## Failed seeds", ""]
    if failures:
        parts.append(_md_table(["seed", "error"], _failure_rows(failures)))
    else:
        parts.append("None.")
    return "\n".join(parts) + "\n"


def _e(x: object) -> str:
    return html.escape(str(x), quote=True)


def _html_table(head: list[str], rows: list[list[str]]) -> str:
    out = ["<tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    out += ["<tr>" + "".join(f"<td>{_e(c)}</td>" for c in r) + "</tr>" for r in rows]
    return "<table>\n" + "\n".join(out) + "\n</table>"


def _study_html(
    summary: pd.DataFrame,
    sens: pd.DataFrame,
    oat: pd.DataFrame,
    failures: Mapping[int, str],
    meta: Mapping[str, object],
    links: Mapping[str, tuple[str, str]],
) -> str:
    figs = [
        f'<figure id="{_e(name)}"><a href="{_e(svg)}"><img src="{_e(png)}" alt="{_e(name)}">'
        f"</a><figcaption><b>{_e(name)}</b>: {_e(FIGURES[name])} "
        f'(<a href="{_e(svg)}">SVG</a>)</figcaption></figure>'
        for name, (png, svg) in links.items()
    ]
    metrics = _sens_metrics(summary, sens)
    fail = _html_table(["seed", "error"], _failure_rows(failures)) if failures else "<p>None.</p>"
    oat_html = _html_table(OAT_HEAD, _oat_rows(oat)) if len(oat) else "<p>Not run.</p>"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>uhp study</title>
<style>{CSS}</style>
</head>
<body>
<h1>uhp study: the paper's experiments over the truth robots the tolerances allow</h1>
{_html_table(["", ""], [[str(k), str(v)] for k, v in meta.items()])}
<h2>The paper's rows and the further targets</h2>
<p>Pass rate: the fraction of the seeds done whose error is below the paper's figure (the
target for the rows not in the paper). Positions in mm, forces in N.</p>
{_html_table(PAPER_HEAD, _paper_rows(summary))}
<h2>Figures</h2>
{chr(10).join(figs)}
<h2>Sensitivities</h2>
<p class="note">Each deviation fitted on its own: least squares of the metric on the
standardised deviation and on its standardised magnitude, 95 % confidence intervals, SI units
per standard deviation.</p>
{_html_table(SENS_HEAD, _sens_rows(sens, metrics))}
<h2>One-at-a-time check</h2>
{oat_html}
<h2>Every metric</h2>
{_html_table(ALL_HEAD, _all_rows(summary))}
<h2>Failed seeds</h2>
{fail}
</body>
</html>
"""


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
    (out / "figures").mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {"summary_md": out / "summary.md"}
    paths["summary_md"].write_text(
        summary_markdown(summary, sens, oat, failures, meta), encoding="utf-8"
    )
    links: dict[str, tuple[str, str]] = {}
    if len(table):
        for name, fig in figures(table, summary, sens).items():
            for fmt in ("png", "svg"):
                path = out / "figures" / f"{name}.{fmt}"
                metadata = {"Date": None} if fmt == "svg" else {"Software": None}
                fig.savefig(path, format=fmt, metadata=metadata)
                paths[f"{name}.{fmt}"] = path
            links[name] = (f"figures/{name}.png", f"figures/{name}.svg")
    paths["html"] = out / "study.html"
    paths["html"].write_text(
        _study_html(summary, sens, oat, failures, meta, links), encoding="utf-8"
    )
    return paths
