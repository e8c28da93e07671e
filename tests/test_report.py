"""The figures and the HTML report: files valid, links whole, errors as the metrics compute them."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uhp.experiments import validation as va
from uhp.experiments import validation_report as report
from uhp.model import params
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.scenarios import EXPERIMENTS
from uhp.twin.truth import truth_params

DURATION = 6.0  # s: over one 5 s period, and short enough to keep the module under ~10 s
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SVG_ROOT = "{http://www.w3.org/2000/svg}svg"
# The private series redo metrics() step by step with the same functions: equal to rounding.
MIRROR_RTOL = 1e-12

P = params.nominal()
ROBOT = truth_params(P, 0)


@pytest.fixture(scope="module")
def results() -> dict[str, va.ExperimentResult]:
    return {
        n: va.run_experiment(n, P, ROBOT, SPEC_SENSORS, seed=0, duration=DURATION)
        for n in EXPERIMENTS
    }


@pytest.fixture(scope="module")
def written(results, tmp_path_factory) -> tuple[Path, dict[str, Path]]:
    out = tmp_path_factory.mktemp("report")
    meta = {"parameters": "nominal (built in)", "truth seed": 0, "command": "uhp validate"}
    table = va.validation_table(results)
    return out, report.write_report(results, table, P, out, meta=meta, truth=ROBOT.params)


def test_every_figure_is_written_as_valid_png_and_svg(written):
    out, paths = written
    assert set(paths) == {f"{n}.{fmt}" for n in report.FIGURES for fmt in ("png", "svg")} | {"html"}
    for name in report.FIGURES:
        png, svg = out / "figures" / f"{name}.png", out / "figures" / f"{name}.svg"
        assert paths[f"{name}.png"] == png and paths[f"{name}.svg"] == svg
        assert png.read_bytes()[: len(PNG_MAGIC)] == PNG_MAGIC
        assert ET.parse(svg).getroot().tag == SVG_ROOT


def test_html_shows_experiments_table_figures_and_meta_without_external_urls(written):
    out, paths = written
    text = paths["html"].read_text(encoding="utf-8")
    assert paths["html"] == out / "report.html"
    for name in EXPERIMENTS:
        assert name in text
    assert "paper" in text
    assert "uhp validate" in text  # the meta
    for png in (out / "figures").glob("*.png"):
        assert f'src="figures/{png.name}"' in text
    linked = re.findall(r'(?:src|href)="([^"]+)"', text)
    assert linked and all((out / link).is_file() for link in linked)
    assert "http://" not in text and "https://" not in text
    assert "<script" not in text.lower()


def test_rows_that_do_not_beat_the_paper_are_highlighted(tmp_path):
    rows = [
        {"experiment": "kinematics", "quantity": "P_Cn position error, mean", "unit": "mm",
         "paper": 3.0, "uhp_reference": 2.0, "uhp_truth": 0.5, "beats_paper": True},
        {"experiment": "drive", "quantity": "upper spring force error, mean", "unit": "N",
         "paper": 2.0, "uhp_reference": 2.5, "uhp_truth": 2.4, "beats_paper": False},
        {"experiment": "whole", "quantity": "F_Cn error, max (not in the paper)", "unit": "N",
         "paper": float("nan"), "uhp_reference": 1.5, "uhp_truth": 1.6, "beats_paper": None},
    ]  # fmt: skip
    paths = report.write_report({}, pd.DataFrame(rows), P, tmp_path, meta={})
    text = paths["html"].read_text(encoding="utf-8")
    fail = re.findall(r'<tr class="fail">(.*?)</tr>', text)
    assert len(fail) == 1 and "drive" in fail[0] and "2.5 N" in fail[0]
    assert "1 of the paper&#x27;s 2 results beaten" in text


def test_plotted_errors_are_the_metrics_per_sample(results):
    """The series the figures draw reproduce metrics() (mean and max) on the full log."""

    def check(series: np.ndarray, metric: dict, against: str) -> None:
        assert np.nanmean(series) == pytest.approx(metric["mean"][against], rel=MIRROR_RTOL)
        assert np.nanmax(series) == pytest.approx(metric["max"][against], rel=MIRROR_RTOL)

    def stats(r: va.ExperimentResult, key: str) -> dict:
        return {s: r.metrics[f"{key}.{s}"] for s in ("mean", "max")}

    for name in ("kinematics", "pantograph", "whole"):
        r = results[name]
        s = va.position_series(P, r.log)
        check(s.err_ref, stats(r, "P_Cn"), "reference")
        check(s.err_true, stats(r, "P_Cn"), "truth")
    for name in ("pantograph", "whole"):
        r = results[name]
        s = va.force_series(P, r.log)
        check(s.F_Tr_err_ref, stats(r, "F_Tr"), "reference")
        check(s.F_Tr_err_true, stats(r, "F_Tr"), "truth")
        check(s.F_Cn_err_ref, stats(r, "F_Cn"), "reference")
        check(s.F_Cn_err_true, stats(r, "F_Cn"), "truth")
    r = results["drive"]
    s = va.spring_series(P, r.log, np.asarray(ROBOT.params.drive.k_S))
    check(s.err_ref, stats(r, "F_S"), "reference")
    check(s.err_true, stats(r, "F_S"), "truth")


def test_titles_show_the_metric_values(results):
    figs = report.figures(results, P, truth=ROBOT.params)
    assert list(figs) == list(report.FIGURES)
    m = results["kinematics"].metrics["P_Cn.mean"]
    title = figs["fig15_kinematics"].get_suptitle()
    assert f"{m['reference'] * 1e3:.3g} mm" in title and f"{m['truth'] * 1e3:.3g} mm" in title
    m = results["drive"].metrics["F_S.mean"]
    assert f"{m['reference']:.3g} N" in figs["fig16_drive"].get_suptitle()


def test_envelope_keeps_the_extremes_and_bounds_the_points():
    t = np.arange(20_001) * 1e-3
    y = np.sin(7 * t)
    y[12_345] = 5.0  # a one-sample spike that plain every-nth thinning would drop
    y[3] = np.nan
    tt, yy = report._envelope(t, y)
    assert yy.size <= report.MAX_PLOT_POINTS + 2 * t.size / report.MAX_PLOT_POINTS
    assert np.nanmax(yy) == 5.0 and np.nanmin(yy) == np.nanmin(y)
    assert np.all(np.diff(tt) > 0)  # still a time series


def test_importing_and_drawing_needs_no_display():
    """The three reports draw without pyplot (no display, no global figure state)."""
    code = (
        "import sys; import uhp.experiments.validation_report, uhp.experiments.control_report, "
        "uhp.experiments.study_report; "
        "from matplotlib.figure import Figure; "
        "f = Figure(); f.subplots().plot([0, 1]); import io; f.savefig(io.BytesIO()); "
        "assert 'matplotlib.pyplot' not in sys.modules"
    )
    env = {"PATH": "", "MPLBACKEND": ""}  # no DISPLAY, no backend preference
    if "PYTHONPATH" in os.environ:  # the code under test, not another installed copy
        env["PYTHONPATH"] = os.environ["PYTHONPATH"]
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
