"""uhp.experiments.report_page and the three reports on it, in a real browser.

The helper: escaping, number cells, Markdown tables, atomic writes, and the refusal of a figure
with an axes that shows no data.  The control report's figures: only what was run, one panel
per run.  Then each report (``uhp validate``'s, ``uhp control``'s, ``uhp study``'s), made
with short runs, is opened in headless Chromium (driven over the DevTools protocol on a pipe,
no extra Python package) and checked in the rendered DOM: its tables are ``<table>`` elements
(no Markdown in ``<pre>``), and every figure is an ``<img>`` that loaded, at the PNG's size.
Without Chromium the browser tests skip, except in CI (``CI`` set), where they fail.
"""

from __future__ import annotations

import fcntl
import json
import os
import select
import shutil
import signal
import struct
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from uhp.experiments import control_report, exercises, study, study_report, validation_report
from uhp.experiments import report_page as rp
from uhp.experiments import validation as va
from uhp.model.params import nominal
from uhp.twin.scenarios import EXPERIMENTS
from uhp.twin.sensors import SPEC_SENSORS
from uhp.twin.truth import truth_params

P = nominal()
ROBOT = truth_params(P, 0)
SHORT = 1.0  # [s] per validation experiment and study seed: the metrics are defined
SEEDS = 6  # the sensitivity fits need 5 (uhp.experiments.study.MIN_SEEDS_FOR_FIT)
CONTROL_WINDOW, CONTROL_PREROLL = 2.0, 0.5  # [s]: short guidance and transparency runs
FEEDBACKS = ("virtual", "sensor")
CHROMIUM = shutil.which("chromium")
# Without the background-networking flags Chromium tries the network (closed here).
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
BROWSER_TIMEOUT = 120.0  # [s] per DevTools command: a loaded machine starts Chromium slowly


# ---------------------------------------------------------------------------------------------
# the helper


def test_text_is_escaped_and_numbers_formatted(tmp_path):
    page = rp.Page(tmp_path, "a <title>")
    page.heading("<h> & 'q'")
    page.paragraph('say "x" < y')
    page.table(["name", "value"], [["<b>", 1.23456], ["n", rp.Num(2e-3, "mm")],
                                   ["nan", float("nan")], ["count", 12345], ["ok", True]],
               row_classes=[None, "fail", None, None, None])  # fmt: skip
    text = page.html()
    assert "<title>a &lt;title&gt;</title>" in text
    assert "<h2>&lt;h&gt; &amp; &#x27;q&#x27;</h2>" in text
    assert "<p>say &quot;x&quot; &lt; y</p>" in text
    assert '<tr><td>&lt;b&gt;</td><td class="num">1.23</td></tr>' in text
    assert '<tr class="fail"><td>n</td><td class="num">0.002 mm</td></tr>' in text
    assert '<td class="num">–</td>' in text and '<td class="num">12345</td>' in text
    assert "<td>yes</td>" in text
    assert rp.number(float("inf"), "N", missing="n/a") == "n/a" and rp.number(3.0, "N") == "3 N"


def test_markdown_table_shows_the_same_cells():
    md = rp.markdown_table(["a", "b|c"], [["x", rp.Num(1.5, "N")], ["y", float("nan")]])
    assert md.splitlines() == ["| a | b\\|c |", "|---|---|", "| x | 1.5 N |", "| y | – |"]


def test_write_atomic_replaces_whole_or_not_at_all(tmp_path):
    path = tmp_path / "page.html"
    rp.write_atomic(path, "old")

    def broken(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        rp.write_atomic(path, broken)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["page.html"]  # no temporary file left
    rp.write_atomic(path, "new")
    assert path.read_text() == "new" and oct(path.stat().st_mode & 0o777) == "0o644"


def _one_axes(draw) -> Figure:
    fig = rp.new_figure(3.0, 2.0)
    draw(fig.subplots())
    return fig


@pytest.mark.parametrize(
    "draw",
    [
        lambda ax: None,
        lambda ax: ax.axhline(1.0),  # a threshold alone is no data
        lambda ax: ax.axvline(1.0),
        lambda ax: ax.plot([np.nan, np.nan], [1.0, 2.0]),  # nothing finite to see
        lambda ax: ax.plot([]),
    ],
    ids=["nothing", "axhline", "axvline", "nan-line", "empty-line"],
)
def test_a_figure_with_an_empty_axes_is_refused(draw, tmp_path):
    fig = _one_axes(lambda ax: (ax.set_title("the panel"), draw(ax)))
    assert rp.axes_without_data(fig) == ["the panel"]
    page = rp.Page(tmp_path, "t")
    with pytest.raises(rp.EmptyAxesError, match="figure f: no data in 'the panel'"):
        page.figure("f", fig, "caption")
    assert not list(tmp_path.rglob("f.*")) and page.paths == {}


@pytest.mark.parametrize(
    "draw",
    [
        lambda ax: ax.plot([0.0, 1.0], [1.0, np.nan]),
        lambda ax: ax.semilogy([1.0, 2.0], [1.0, 10.0]),
        lambda ax: ax.hist([1.0, 2.0, 2.5], histtype="step"),
        lambda ax: ax.barh(["a", "b"], [0.2, 0.5]),
        lambda ax: ax.scatter([1.0], [2.0]),
        lambda ax: ax.fill_between([0.0, 1.0], [0.0, 1.0]),
        lambda ax: ax.imshow(np.eye(3)),
    ],
    ids=["line", "semilogy", "hist", "barh", "scatter", "fill", "image"],
)
def test_a_figure_with_data_in_every_axes_is_saved(draw, tmp_path):
    fig = _one_axes(draw)
    assert rp.axes_without_data(fig) == []
    page = rp.Page(tmp_path, "t")
    page.figure("f", fig, "caption")
    assert set(page.paths) == {"f.png", "f.svg"}
    assert '<img src="figures/f.png" alt="f">' in page.html()


def test_panel_grid_has_exactly_the_panels_asked_for():
    fig, axes = rp.panel_grid(5, 2, 6.0, 2.0)
    assert len(axes) == 5 and fig.axes == axes
    fig, axes = rp.panel_grid(2, 3, 6.0, 2.0)  # fewer than a row: no spare cell
    assert len(axes) == 2 and axes[0].get_subplotspec().get_gridspec().ncols == 2


# ---------------------------------------------------------------------------------------------
# the control report's figures: what was run, nothing else


@pytest.fixture(scope="module")
def control_runs() -> list[exercises.ExerciseRun]:
    """``uhp control --exercise guidance,transparency --feedback virtual,sensor``, short."""
    kw = {"duration": CONTROL_WINDOW, "preroll": CONTROL_PREROLL}
    runs = []
    for f in FEEDBACKS:
        runs += [exercises.guidance(P, ROBOT, f, **kw),
                 exercises.guidance(P, ROBOT, f, closed=False, **kw)]  # fmt: skip
    return runs + [exercises.transparency(P, ROBOT, f, **kw) for f in FEEDBACKS]


def _sweep_run(feedback: str) -> exercises.ExerciseRun:
    """A coupled-stability run as the report reads it: its sweep and limits (made up)."""
    K = [100.0, 300.0, 1000.0, 3000.0]
    sweep = [(k, 1e-4 * (1 + i) ** 3, 1e-4 * (1 + i) ** 3 < exercises.STABLE_P2P)
             for i, k in enumerate(K)]  # fmt: skip
    metrics = [("max_stable_stiffness", 1000.0, "N/m"), ("linear_stable_stiffness", 2000.0, "N/m"),
               ("predicted_stable_stiffness", float("nan"), "N/m")]  # fmt: skip
    return exercises.ExerciseRun("coupled_stability", "impedance", feedback, "", metrics,
                                 pd.DataFrame(), sweep=sweep)  # fmt: skip


def test_control_figures_are_those_of_the_exercises_run(control_runs):
    figs = control_report.figures(control_runs)
    assert list(figs) == ["paths", "forces", "felt_force"]  # no sweep: it was not run
    assert len(figs["paths"].axes) == len(FEEDBACKS)  # one panel per guidance run, no more
    assert [ax.get_title() for ax in figs["paths"].axes] == [f"guidance, {f}" for f in FEEDBACKS]
    for name, fig in figs.items():
        assert rp.axes_without_data(fig) == [], name
    figs = control_report.figures([_sweep_run("virtual"), _sweep_run("truth")])
    assert list(figs) == ["stiffness_sweep"]
    assert rp.axes_without_data(figs["stiffness_sweep"]) == []
    assert control_report.figures([]) == {}


# ---------------------------------------------------------------------------------------------
# the three reports, made small


@pytest.fixture(scope="module")
def validation_page(tmp_path_factory) -> Path:
    results = {
        n: va.run_experiment(n, P, ROBOT, SPEC_SENSORS, seed=0, duration=SHORT) for n in EXPERIMENTS
    }
    out = tmp_path_factory.mktemp("validation")
    meta = {"command": "uhp validate", "truth seed": 0}
    table = va.validation_table(results)
    return validation_report.write_report(results, table, P, out, meta=meta, truth=ROBOT.params)[
        "html"
    ]


@pytest.fixture(scope="module")
def control_page(control_runs, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("control")
    meta = {"command": "uhp control --exercise guidance,transparency --feedback virtual,sensor"}
    tab = exercises.write_control(control_runs, out, meta)["table"]
    return control_report.write_control_report(control_runs, tab, out, meta)["html"]


@pytest.fixture(scope="module")
def study_page(tmp_path_factory) -> Path:
    """A study of a few seeds, as :func:`uhp.experiments.study.study` writes it (without the
    Dask cluster and the one-at-a-time check; the nominal set, a second per seed: the page is
    the same with the protocol, tests/test_study.py)."""
    options = study.StudyOptions(duration=SHORT, identify=False)
    rows = [{"seed": s, **study.run_seed(s, options), "wall_s": 0.0, "worker": "local"}
            for s in range(SEEDS)]  # fmt: skip
    table = pd.DataFrame(rows)
    summary = study.summarise(table)
    sens = study.sensitivity(table, study.deviation_band(options))
    oat = pd.DataFrame(columns=study.OAT_COLUMNS)
    out = tmp_path_factory.mktemp("study")
    meta = {"seeds": f"0:{SEEDS} ({SEEDS})", "failed": 0}
    return study_report.write_study_report(out, table, summary, sens, oat, {}, meta)["html"]


# ---------------------------------------------------------------------------------------------
# headless Chromium over the DevTools protocol (--remote-debugging-pipe: JSON messages ending
# in NUL, read by Chromium on its fd 3, written on its fd 4)


def _above(fd: int, low: int = 10) -> int:
    """A copy of ``fd`` numbered at least ``low`` (so that neither is 3 or 4), closed on exec."""
    return fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, low)


class Chromium:
    """One headless Chromium; :meth:`evaluate` loads a page and returns a script's value."""

    def __init__(self, exe: str) -> None:
        self.profile = tempfile.mkdtemp(prefix="uhp-chromium-")
        cmd_r, self.cmd_w = os.pipe()
        self.res_r, res_w = os.pipe()
        ends = [_above(cmd_r), _above(res_w)]
        os.close(cmd_r)
        os.close(res_w)
        args = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}",
                "--remote-debugging-pipe", "about:blank"]  # fmt: skip
        # posix_spawn puts the pipes on Chromium's fds 3 and 4 (a preexec_fn is unsafe in a
        # process with threads); Python's own descriptors are not inherited
        self.pid = os.posix_spawn(exe, args, os.environ, file_actions=[
            (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
            (os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0),
            (os.POSIX_SPAWN_OPEN, 2, os.devnull, os.O_WRONLY, 0),
            (os.POSIX_SPAWN_DUP2, ends[0], 3),
            (os.POSIX_SPAWN_DUP2, ends[1], 4),
        ])  # fmt: skip
        for fd in ends:  # Chromium's now: its exit closes the answers' pipe
            os.close(fd)
        self.buffer = b""
        self.next_id = 0
        self.events: list[dict] = []

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.res_r], [], [], left)[0]:
                raise TimeoutError("Chromium did not answer")
            chunk = os.read(self.res_r, 1 << 16)
            if not chunk:
                raise RuntimeError("Chromium exited")
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def send(self, method: str, session: str | None = None, **params) -> dict:
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params}
        if session is not None:
            msg["sessionId"] = session
        os.write(self.cmd_w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + BROWSER_TIMEOUT
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]
            self.events.append(reply)

    def _wait_event(self, method: str, session: str) -> None:
        deadline = time.monotonic() + BROWSER_TIMEOUT
        while True:
            for i, e in enumerate(self.events):
                if e.get("method") == method and e.get("sessionId") == session:
                    del self.events[i]
                    return
            self.events.append(self._read(deadline))

    def evaluate(self, page: Path, expression: str) -> object:
        """Open ``page``, wait for its load event (images included), evaluate ``expression``
        (a JavaScript expression with a JSON value) and close the page."""
        target = self.send("Target.createTarget", url="about:blank")["targetId"]
        session = self.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        try:
            self.send("Page.enable", session)
            self.send("Page.navigate", session, url=page.resolve().as_uri())
            self._wait_event("Page.loadEventFired", session)
            result = self.send("Runtime.evaluate", session, expression=expression,
                               returnByValue=True)  # fmt: skip
        finally:
            self.send("Target.closeTarget", targetId=target)
        if "exceptionDetails" in result:
            raise RuntimeError(f"the probe failed: {result['exceptionDetails']}")
        return result["result"]["value"]

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except (RuntimeError, TimeoutError, OSError):
            pass  # it closes as it answers, or is already gone
        deadline = time.monotonic() + 30.0
        while os.waitpid(self.pid, os.WNOHANG) == (0, 0):
            if time.monotonic() > deadline:
                os.kill(self.pid, signal.SIGKILL)
                os.waitpid(self.pid, 0)
                break
            time.sleep(0.1)
        os.close(self.cmd_w)
        os.close(self.res_r)
        shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed, and CI is set: .ci/run installs it")
        pytest.skip("chromium is not installed (apt-get install chromium); with CI set this "
                    "test fails instead of skipping")  # fmt: skip
    b = Chromium(CHROMIUM)
    yield b
    b.close()


#: What the page shows once loaded, read from the rendered DOM.
PROBE = """(() => ({
  tables: [...document.querySelectorAll("table")].map(t => ({
    head: [...t.rows[0].cells].map(c => c.tagName + ":" + c.textContent),
    widths: [...t.rows].map(r => r.cells.length),
  })),
  pre: [...document.querySelectorAll("pre")].map(p => p.textContent),
  pipe_lines: document.body.innerText.split("\\n").filter(l => /^\\s*\\|.*\\|\\s*$/.test(l)),
  images: [...document.images].map(i => ({src: i.getAttribute("src"), complete: i.complete,
                                          width: i.naturalWidth, height: i.naturalHeight})),
  figures: document.querySelectorAll("figure").length,
}))()"""


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


def check_rendered(browser: Chromium, page: Path, figures: set[str], n_tables: int) -> dict:
    """The page's tables are HTML tables with a header row and no ragged rows, no Markdown
    table shows as text, and each of ``figures`` is an image that loaded at its PNG's size."""
    dom = browser.evaluate(page, PROBE)
    assert len(dom["tables"]) == n_tables, dom["tables"]
    for t in dom["tables"]:
        assert len(t["widths"]) >= 1 and len(set(t["widths"])) == 1, t
        assert t["head"][0].startswith("TH:"), t
    assert not [p for p in dom["pre"] if "|" in p], dom["pre"]
    assert dom["pipe_lines"] == []
    shown = {Path(i["src"]).stem for i in dom["images"]}
    assert shown == figures and dom["figures"] == len(figures) == len(dom["images"])
    for img in dom["images"]:
        assert img["complete"] and img["width"] > 0 and img["height"] > 0, img
        assert (img["width"], img["height"]) == _png_size(page.parent / img["src"]), img
    on_disk = {p.stem for p in (page.parent / rp.FIGURE_DIR).glob("*.png")}
    assert on_disk == figures  # and no figure written that the page does not show
    return dom


def test_validation_report_in_a_browser(browser, validation_page):
    dom = check_rendered(browser, validation_page, set(validation_report.FIGURES), 2)
    assert dom["tables"][1]["head"][0] == "TH:experiment"


def test_control_report_in_a_browser(browser, control_page):
    """The control report of guidance and transparency: its comparison table, the path of
    each feedback, the forces; no sweep figure (not run) and no empty panel."""
    dom = check_rendered(browser, control_page, {"paths", "forces", "felt_force"}, 2)
    table = dom["tables"][1]
    assert table["head"] == [f"TH:{h}" for h in ["exercise", "law", "fault", "metric", "unit",
                                                 *FEEDBACKS]]  # fmt: skip
    assert len(table["widths"]) == 1 + 6 * 2 + 2  # guidance's 6 metrics per law, transparency's 2


def test_study_report_in_a_browser(browser, study_page):
    check_rendered(browser, study_page, set(study_report.FIGURES), 4)


def test_study_figures_leave_out_what_has_no_data(tmp_path):
    """A metric no seed has a value of gets no histogram; one constant over the seeds (its
    fits' R² undefined) no sensitivity panel (only metrics against the truth get one); the
    report is written all the same."""
    seeds = np.arange(SEEDS)
    table = pd.DataFrame({
        "seed": seeds,
        "kinematics.P_Cn.mean.reference": 1e-3 * (1 + seeds % 3),
        "kinematics.P_Cn.mean.truth": np.full(SEEDS, 5e-4),  # constant: R² is NaN
        "kinematics.P_Cn.max.reference": np.full(SEEDS, np.nan),  # never computed
        "kinematics.P_Cn.max.truth": np.full(SEEDS, np.nan),
        "dev_l3": 1e-4 * (seeds - 2),  # both signs: the fit has a magnitude term
    })  # fmt: skip
    summary = study.summarise(table)
    sens = study.sensitivity(table, {"dev_l3": 1e-3})
    r2 = dict(zip(sens["metric"], sens["r2"].to_numpy(dtype=float), strict=True))
    assert np.isfinite(r2["kinematics.P_Cn.mean.reference"])
    assert np.isnan(r2["kinematics.P_Cn.mean.truth"])
    figs = study_report.figures(table, summary, sens)
    assert list(figs) == ["histograms"]
    assert [ax.get_title() for ax in figs["histograms"].axes] == ["kinematics: P_Cn.mean"]
    oat = pd.DataFrame(columns=study.OAT_COLUMNS)
    paths = study_report.write_study_report(tmp_path, table, summary, sens, oat, {}, {})
    assert set(paths) == {"summary_md", "html", "histograms.png", "histograms.svg"}
