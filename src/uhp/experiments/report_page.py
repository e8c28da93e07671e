"""The one HTML page builder of the reports (``uhp validate``, ``uhp control``, ``uhp study``).

A report is a :class:`Page`: headings, paragraphs, tables made from rows, and Matplotlib
figures, on one skeleton with one stylesheet (:data:`CSS`).  Text is escaped here and nowhere
else; numbers in tables are formatted by :func:`number` (also for the Markdown tables of
:func:`markdown_table`, so a report's ``.md`` and its page show the same digits).  Every figure
is checked before it is saved: an axes that shows no data (nothing drawn in data coordinates
with a finite point; a reference line alone does not count) is refused
(:class:`EmptyAxesError`), so a page never shows an empty panel.  Figures are saved beside the
page as PNG (shown) and SVG (linked), without dates, so the same input writes the same bytes;
every file is written to a temporary name and renamed, so a reader never sees half a file.

The pages use no scripts and no external resources: they open from the disk.
"""

from __future__ import annotations

import html
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "CSS",
    "DPI",
    "FIGURE_DIR",
    "Cell",
    "EmptyAxesError",
    "Num",
    "Page",
    "axes_without_data",
    "escape",
    "markdown_table",
    "new_figure",
    "number",
    "panel_grid",
    "write_atomic",
]

#: The stylesheet of every report page.
CSS = """
body { font-family: sans-serif; max-width: 72em; margin: 1em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.fail td { background: #fde0dc; font-weight: bold; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
.note { font-size: 0.9em; color: #444; }
"""
DPI = 110  #: PNG resolution of every figure (an 11 in wide figure is about 1200 px)
FIGURE_DIR = "figures"  #: the figures' folder, beside the page
MISSING = "–"  #: a number that is not finite, or no value


def escape(x: object) -> str:
    """``str(x)`` with ``& < > " '`` escaped for HTML text and attribute values."""
    return html.escape(str(x), quote=True)


def number(value: float | None, unit: str = "", *, missing: str = MISSING) -> str:
    """``value`` to three significant digits, with ``unit``; ``missing`` if None or not
    finite."""
    if value is None or not math.isfinite(value):
        return missing
    return f"{value:.3g} {unit}".strip()


class Num(NamedTuple):
    """A table cell holding a number with its unit (formatted by :func:`number`, right-aligned)."""

    value: float | None
    unit: str = ""


Cell = str | int | float | Num | None


def _cell(c: Cell, missing: str) -> tuple[str, bool]:
    """A cell's text and whether it is a number (right-aligned)."""
    if isinstance(c, Num):
        return number(c.value, c.unit, missing=missing), True
    if c is None:
        return missing, False
    if isinstance(c, bool):
        return ("yes" if c else "no"), False
    if isinstance(c, int | np.integer):  # a count: every digit
        return str(int(c)), True
    if isinstance(c, float | np.floating):
        return number(float(c), missing=missing), True
    return str(c), False


def markdown_table(head: Sequence[str], rows: Iterable[Sequence[Cell]], *,
                   missing: str = MISSING) -> str:  # fmt: skip
    """A Markdown (GitHub) table: the cells as :class:`Page.table` shows them, ``|`` escaped."""

    def line(cells: Iterable[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    lines = [line(head), "|" + "---|" * len(head)]
    lines += [line(_cell(c, missing)[0] for c in r) for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# figures


class EmptyAxesError(ValueError):
    """A figure has an axes that shows no data."""


def _shows_data(ax: Axes) -> bool:
    """Whether something is drawn in the axes' data coordinates, with a finite point.

    A line from ``axhline``/``axvline`` (one coordinate in axes units) marks a value but is no
    data: an axes with only such lines counts as empty.
    """
    data = ax.transData

    def in_data(*transforms) -> bool:
        return any(t.contains_branch(data) for t in transforms)

    for line in ax.lines:
        if line.get_visible() and in_data(line.get_transform()):
            xy = np.asarray(line.get_xydata(), dtype=float)
            if xy.size and np.isfinite(xy).all(axis=-1).any():
                return True
    for patch in ax.patches:
        if patch.get_visible() and in_data(patch.get_transform()):
            if np.isfinite(patch.get_extents().get_points()).all():
                return True
    for coll in ax.collections:
        if coll.get_visible() and in_data(coll.get_transform(), coll.get_offset_transform()):
            if np.isfinite(coll.get_datalim(data).get_points()).all():
                return True
    return any(im.get_visible() for im in ax.images)


def axes_without_data(fig: Figure) -> list[str]:
    """The visible axes of ``fig`` that show no data, each named by its title (or its place)."""
    return [
        ax.get_title() or ax.get_ylabel() or f"axes {i + 1}"
        for i, ax in enumerate(fig.axes)
        if ax.get_visible() and not _shows_data(ax)
    ]


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` × ``height`` [in] at :data:`DPI`, laid out by Matplotlib's
    constrained layout, made without :mod:`matplotlib.pyplot` (no display needed)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def panel_grid(n: int, cols: int, width: float, height: float) -> tuple[Figure, list[Axes]]:
    """A figure with exactly ``n`` axes on a grid of ``cols`` columns (fewer if ``n`` is
    smaller), ``width`` [in] wide and ``height`` [in] per row; the grid's spare cells have no
    axes.  ``n`` must be at least 1."""
    if n < 1:
        raise ValueError("a figure needs at least one panel")
    cols = min(cols, n)
    rows = math.ceil(n / cols)
    fig = new_figure(width, height * rows)
    axes = list(fig.subplots(rows, cols, squeeze=False).ravel())
    for ax in axes[n:]:
        ax.remove()
    return fig, axes[:n]


# ---------------------------------------------------------------------------------------------
# files


def write_atomic(path: Path, write: Callable[[Path], object] | str) -> Path:
    """Write ``path`` through a temporary file in its folder, then rename it over ``path``.

    ``write`` is the text (UTF-8) or a function that writes the file it is given.
    """
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        if isinstance(write, str):
            tmp.write_text(write, encoding="utf-8")
        else:
            write(tmp)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide the page from a web server
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _save_figure(fig: Figure, path: Path, fmt: str) -> None:
    # no date in the files: the same figure writes the same bytes
    metadata = {"Date": None} if fmt == "svg" else {"Software": None}
    write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, metadata=metadata))


# ---------------------------------------------------------------------------------------------
# the page


class Page:
    """An HTML report page under construction in ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        Where the page and its ``figures/`` folder go; created if needed.
    title : str
        The page's title (the browser tab).

    Notes
    -----
    :attr:`paths` collects what has been written: ``"<figure>.png"``, ``"<figure>.svg"`` as
    each figure is added, ``"html"`` when the page is written.
    """

    def __init__(self, out_dir: str | Path, title: str) -> None:
        self.out_dir = Path(out_dir)
        self.title = title
        self.parts: list[str] = []
        self.paths: dict[str, Path] = {}
        self.out_dir.mkdir(parents=True, exist_ok=True)

    def heading(self, text: str, level: int = 2) -> None:
        """An ``<h1>``…``<h6>`` heading."""
        self.parts.append(f"<h{level}>{escape(text)}</h{level}>")

    def paragraph(self, text: str, *, note: bool = False) -> None:
        """A paragraph of plain text (``note``: in the smaller grey of the notes)."""
        cls = ' class="note"' if note else ""
        self.parts.append(f"<p{cls}>{escape(text)}</p>")

    def bullets(self, items: Iterable[str]) -> None:
        """A bulleted list of plain text."""
        self.parts.append("<ul>" + "".join(f"<li>{escape(i)}</li>" for i in items) + "</ul>")

    def table(
        self,
        head: Sequence[str],
        rows: Iterable[Sequence[Cell]],
        *,
        row_classes: Sequence[str | None] | None = None,
        missing: str = MISSING,
    ) -> None:
        """A table: a header row, then one row per item of ``rows``.

        Cells are text, numbers (:func:`number`; an integer as it is; right-aligned),
        :class:`Num` (a number with its unit) or None (``missing``).  ``row_classes`` gives
        each row a CSS class (``"fail"`` highlights it) or None.
        """
        out = ["<tr>" + "".join(f"<th>{escape(h)}</th>" for h in head) + "</tr>"]
        for i, r in enumerate(rows):
            cls = row_classes[i] if row_classes is not None else None
            tr = f'<tr class="{escape(cls)}">' if cls else "<tr>"
            cells = []
            for c in r:
                text, is_num = _cell(c, missing)
                td = '<td class="num">' if is_num else "<td>"
                cells.append(f"{td}{escape(text)}</td>")
            out.append(tr + "".join(cells) + "</tr>")
        self.parts.append("<table>\n" + "\n".join(out) + "\n</table>")

    def fields(self, items: Mapping[str, object]) -> None:
        """A two-column table of names (as header cells) and values, e.g. what a run was."""
        rows = [f"<tr><th>{escape(k)}</th><td>{escape(v)}</td></tr>" for k, v in items.items()]
        self.parts.append("<table>\n" + "\n".join(rows) + "\n</table>")

    def figure(self, name: str, fig: Figure, caption: str) -> None:
        """Check ``fig`` (:func:`axes_without_data`), save it as ``figures/<name>.png`` and
        ``.svg`` and show the PNG, linked to the SVG, with ``caption``.

        Raises
        ------
        EmptyAxesError
            If an axes of ``fig`` shows no data (nothing is written then).
        """
        empty = axes_without_data(fig)
        if empty:
            raise EmptyAxesError(f"figure {name}: no data in {', '.join(map(repr, empty))}")
        (self.out_dir / FIGURE_DIR).mkdir(exist_ok=True)
        links = {}
        for fmt in ("png", "svg"):
            path = self.out_dir / FIGURE_DIR / f"{name}.{fmt}"
            _save_figure(fig, path, fmt)
            self.paths[f"{name}.{fmt}"] = path
            links[fmt] = escape(f"{FIGURE_DIR}/{name}.{fmt}")
        self.parts.append(
            f'<figure id="{escape(name)}"><a href="{links["svg"]}"><img src="{links["png"]}" '
            f'alt="{escape(name)}"></a><figcaption><b>{escape(name)}</b>: {escape(caption)} '
            f'(<a href="{links["svg"]}">SVG</a>)</figcaption></figure>'
        )

    def html(self) -> str:
        """The whole page."""
        body = "\n".join(self.parts)
        return (
            '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f"<title>{escape(self.title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
            f"{body}\n</body>\n</html>\n"
        )

    def write(self, name: str = "report.html") -> Path:
        """Write the page as ``out_dir/name`` (atomically); its path, also ``paths["html"]``."""
        self.paths["html"] = write_atomic(self.out_dir / name, self.html())
        return self.paths["html"]
