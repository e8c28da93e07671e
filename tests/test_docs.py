"""Every citation in the repository resolves to a file and a section of it that exist.

The convention is docs/spec/README.md's: ``spec §N`` is a section of docs/spec/MODEL.md,
``CONTROL.md §N`` one of docs/spec/CONTROL.md, ``PATH §N`` one of the Markdown file ``PATH``
(from the citing file's folder or from the repository root), ``paper §N`` and ``Eq N`` a section
and an equation of the paper (whose table of contents docs/spec/README.md gives), and a section
sign with a number but no document's name, in a Markdown file, a section of that file.  Sections
are the numbers of the Markdown headings (``## 6. Sensors``, ``### 10.3 Calibration``), and
``spec §4.6`` is also item 6 of a numbered list directly under heading 4.  A chain
(``spec §2, §7``, ``spec §2-3``, ``CONTROL.md §2 and §3``) cites each number.  Besides: the
paths ``docs/...``, ``tests/...``, ``scripts/...``, ``benchmarks/...``, ``src/...`` named in
the text exist, so do the targets of relative Markdown links and the upper-case Markdown file
names, and nothing cites an issue tracker (a reader of the repository cannot see it).

The checker reads the text only (nothing is imported); the tests at the end run it on a small
tree of broken citations to show that it reports each kind.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: What is checked: these folders (recursively) and files, relative to the root.
TREES = ("src", "tests", "docs", "scripts", "benchmarks")
FILES = ("README.md",)
SUFFIXES = {".py", ".md", ".toml"}
SPEC_README = Path("docs/spec/README.md")
#: The document names that are not paths: what each stands for.
ALIASES = {"spec": Path("docs/spec/MODEL.md"), "control.md": Path("docs/spec/CONTROL.md")}
PAPER = "paper"
SECTION_SIGN = "\u00a7"

# A document name: an alias, the paper, or a Markdown path.
_DOC = r"(?<![\w/.-])(?P<doc>[Ss]pec|paper|[\w./-]*\w\.md)"
# Between a name and its section: blanks, or a line break with a comment's marker.
_GAP = r"(?:[ \t]|\n[ \t]*(?:#:?[ \t]*)?)+"
_NUM = r"\d+(?:\.\d+)*"
_ONE = rf"{SECTION_SIGN}[ \t]?{_NUM}(?:[ \t]?[-–][ \t]?{_NUM})?"
_CHAIN = rf"{_ONE}(?:[ \t]*(?:,|;|/|\band\b|\bor\b)[ \t]*{_ONE})*"
CITED = re.compile(rf"{_DOC}{_GAP}(?P<chain>{_CHAIN})")
BARE = re.compile(rf"(?P<chain>{_CHAIN})")
NUMBERS = re.compile(_NUM)
EQUATIONS = re.compile(r"\bEqs?\.?[ \t]?(?P<nums>\d+(?:[ \t]*(?:,|-|–|\band\b|\bor\b)[ \t]*\d+)*)")
SECTION_WORD = re.compile(r"\b[Ss]ections?[ \t\n]+\d")
ISSUE = re.compile(
    r"\bissues?[ \t\n#]*\d+|\b(?:the|this|that)[ \t\n]+(?:[\w-]+[ \t\n]+)?issue(?:'s)?\b"
    r"|[(]issue\b|\bissue:|(?:^|[\s(\[])#\d+\b(?!;)",
    re.IGNORECASE,
)
PATH = re.compile(r"(?<![\w/.-])(?:docs|tests|scripts|benchmarks|src)/[\w./-]*\w(?![\w*{<])")
UPPER_MD = re.compile(r"(?<![\w/.-])[A-Z][A-Z_]+\.md\b")
LINK = re.compile(r"\]\((?P<target>[^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}[ \t]+(?P<num>\d+(?:\.\d+)*)?")
LIST_ITEM = re.compile(r"^(?P<num>\d+)\.[ \t]")
FENCE = re.compile(r"^[ \t]*(```|~~~)")


@dataclass(frozen=True)
class Problem:
    """One citation that does not resolve: where it is and why."""

    path: str
    line: int
    text: str
    reason: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: {self.text!r}: {self.reason}"


def markdown_sections(text: str) -> set[str]:
    """The section numbers of a Markdown text: its headings' and its numbered lists' items.

    A heading ``## 6. Sensors`` or ``### 10.3 Calibration`` gives ``6`` or ``10.3``; an item
    ``4.`` of a numbered list at the start of a line under the numbered heading ``2`` gives
    ``2.4``.  Fenced code is skipped.
    """
    found: set[str] = set()
    current: str | None = None
    fenced = False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        heading = HEADING.match(line)
        if heading:
            current = heading["num"]
            if current:
                found.add(current)
            continue
        item = LIST_ITEM.match(line)
        if item and current:
            found.add(f"{current}.{item['num']}")
    return found


def paper_contents(root: Path) -> tuple[set[str], int]:
    """The paper's section numbers and its last equation number, from docs/spec/README.md.

    The README's section "The paper" has a table whose first column is each section's number
    and a sentence "Its equations are numbered 1 to N".
    """
    text = (root / SPEC_README).read_text(encoding="utf-8")
    part = re.split(r"^## (?:\d+\. )?The paper", text, maxsplit=1, flags=re.MULTILINE)[-1]
    part = part.split("\n## ", 1)[0]
    sections = set(re.findall(r"^\|[ \t]*(\d+(?:\.\d+)*)[ \t]*\|", part, re.MULTILINE))
    last = re.search(r"equations are numbered 1 to (\d+)", part)
    if not sections or last is None:
        raise AssertionError(f"{SPEC_README}: no table of the paper's sections or equations")
    return sections, int(last[1])


def checked_files(root: Path) -> Iterator[Path]:
    """Every file the convention applies to, relative to ``root``."""
    for name in FILES:
        if (root / name).is_file():
            yield Path(name)
    for tree in TREES:
        for path in sorted((root / tree).rglob("*")):
            if path.suffix in SUFFIXES and path.is_file() and "__pycache__" not in path.parts:
                yield path.relative_to(root)


class Checker:
    """Resolves the citations of the files under one root (the repository, or a test's tree)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.paper_sections, self.paper_equations = paper_contents(root)
        self._sections: dict[Path, set[str] | None] = {}

    def sections(self, path: Path) -> set[str] | None:
        """The section numbers of the Markdown file ``path`` (from the root); None if absent."""
        if path not in self._sections:
            full = self.root / path
            self._sections[path] = (
                markdown_sections(full.read_text(encoding="utf-8")) if full.is_file() else None
            )
        return self._sections[path]

    def document(self, name: str, citing: Path) -> Path | None:
        """The file a document name stands for, from the root; None if there is none."""
        alias = ALIASES.get(name.lower())
        if alias is not None:
            return alias
        for base in (citing.parent, Path()):
            candidate = Path(os.path.normpath(base / name))
            if (self.root / candidate).is_file():
                return candidate
        return None

    def resolve(self, doc: str | None, chain: str, citing: Path) -> str | None:
        """Why the chain of sections ``chain`` of ``doc`` does not resolve; None if it does."""
        numbers = NUMBERS.findall(chain)
        if doc is not None and doc.lower() == PAPER:
            available, where = self.paper_sections, f"the paper ({SPEC_README})"
        else:
            if doc is None:
                if citing.suffix != ".md":
                    return "a bare section outside Markdown: name the document (spec, ...)"
                target: Path | None = citing
            else:
                target = self.document(doc, citing)
            if target is None:
                return f"no file {doc!r} in the repository"
            found = self.sections(target)
            if found is None:
                return f"no file {target}"
            available, where = found, str(target)
        missing = [n for n in numbers if n not in available]
        if missing:
            return f"{where} has no {SECTION_SIGN}{', '.join(missing)}"
        return None

    def check_file(self, path: Path) -> list[Problem]:
        """Every problem of one file (``path`` from the root)."""
        text = (self.root / path).read_text(encoding="utf-8")
        problems: list[Problem] = []

        def report(start: int, snippet: str, reason: str) -> None:
            line = text.count("\n", 0, start) + 1
            problems.append(Problem(str(path), line, snippet, reason))

        taken: list[tuple[int, int]] = []
        for m in CITED.finditer(text):
            taken.append(m.span("chain"))
            reason = self.resolve(m["doc"], m["chain"], path)
            if reason:
                report(m.start(), m[0], reason)
        for m in BARE.finditer(text):
            if any(a <= m.start() < b for a, b in taken):
                continue
            reason = self.resolve(None, m["chain"], path)
            if reason:
                report(m.start(), m[0], reason)
        last = self.paper_equations
        for m in EQUATIONS.finditer(text):
            if any(not 1 <= int(n) <= last for n in re.findall(r"\d+", m["nums"])):
                report(m.start(), m[0], f"the paper's equations are 1 to {last}")
        for m in SECTION_WORD.finditer(text):
            report(m.start(), m[0], f"write {SECTION_SIGN}N after the document's name")
        for m in ISSUE.finditer(text):
            report(m.start(), m[0].strip(), "an issue tracker's reference: say what it means")
        for m in PATH.finditer(text):
            if not (self.root / m[0].rstrip(".")).exists():
                report(m.start(), m[0], "no such path in the repository")
        for m in UPPER_MD.finditer(text):
            if self.document(m[0], path) is None and m[0].lower() not in ALIASES:
                report(m.start(), m[0], "no such file in the repository")
        if path.suffix == ".md":
            for m in LINK.finditer(text):
                target = m["target"].split("#", 1)[0]
                if not target or re.match(r"[a-z]+:", target):
                    continue
                if not (self.root / path.parent / target).exists():
                    report(m.start(), m[0], "the link's target does not exist")
        return problems

    def check(self, files: Iterable[Path]) -> list[Problem]:
        """Every problem of ``files`` (from the root)."""
        return [problem for path in files for problem in self.check_file(path)]


def test_every_citation_resolves() -> None:
    problems = Checker(ROOT).check(checked_files(ROOT))
    assert not problems, "\n".join(map(str, problems))


# ---------------------------------------------------------------------------------------------
# the checker can fail: a small tree of citations, each line good or broken by one cause

S, EQ, SEC, ISS, DOCS = SECTION_SIGN, "Eq", "Section", "issue", "docs"
CITED_FILE = Path("src", "cited.py")
#: (line, broken?) of a Python file in the test tree; the model spec there has headings 1 and 2
#: and a numbered list of two items under 2.
LINES = [
    (f"spec {S}2, {S}1-2 and spec {S}2.1", False),
    (f"spec\n# {S}1", False),
    (f"paper {S}4.2 and {EQ}s 1-54", False),
    (f"see {DOCS}/spec/README.md {S}2", False),
    (f"spec {S}3", True),  # no heading 3
    (f"spec {S}2.3", True),  # the list under 2 has two items
    (f"spec {S}1, {S}7", True),  # a chain: the second is missing
    (f"CONTROL.md {S}1", True),  # the tree has no control spec
    (f"{DOCS}/nothing.md {S}1", True),
    (f"the sensors ({S}1)", True),  # no document named, outside Markdown
    (f"paper {S}7", True),
    (f"{EQ} 55", True),
    (f"paper {SEC} 3", True),
    (f"as {ISS} 14 asks", True),
    (f"({ISS.title()} #{12})", True),
    (f"the {ISS}'s target", True),
    (f"fixed in #{12}", True),
    (f"{DOCS}/missing.md", True),
    (f"{'STYLE'}.md", True),
]


def _tree(root: Path) -> Path:
    """A repository with docs/spec (the real README, a small model spec) and one cited file."""
    (root / "docs" / "spec").mkdir(parents=True)
    (root / SPEC_README).write_text((ROOT / SPEC_README).read_text(encoding="utf-8"))
    (root / ALIASES["spec"]).write_text(
        "# Model\n\n## 1. Frame\ntext\n\n## 2. Drive\n1. first\n2. second\n\n```\n## 3. code\n```\n"
    )
    text = "".join(f"# {line}\n" for line, _ in LINES)
    (root / "src").mkdir()
    (root / CITED_FILE).write_text(text)
    return root


def test_markdown_sections_reads_headings_and_numbered_lists():
    text = "## 1. A\n1. x\n### 1.2 B\n## C\n3. y\n```\n## 4. in code\n```\n## 5 D\n2. z\n"
    assert markdown_sections(text) == {"1", "1.1", "1.2", "5", "5.2"}


def test_the_checker_reports_each_broken_citation_and_no_good_one(tmp_path):
    root = _tree(tmp_path)
    problems = Checker(root).check([CITED_FILE])
    first_line, line_of = 1, []
    for line, _ in LINES:
        line_of.append(first_line)
        first_line += line.count("\n") + 1
    reported = {p.line for p in problems}
    expected = {n for n, (_, broken) in zip(line_of, LINES, strict=True) if broken}
    assert reported == expected, "\n".join(map(str, problems))


def test_a_renumbered_heading_breaks_the_repositorys_citations(tmp_path):
    """The real citations are resolved: renumber spec §2 in a copy and drive.py's break."""
    (tmp_path / "docs" / "spec").mkdir(parents=True)
    for path in [*(ROOT / "docs").glob("*.md"), *(ROOT / "docs" / "spec").glob("*.md")]:
        text = path.read_text(encoding="utf-8")
        (tmp_path / path.relative_to(ROOT)).write_text(text, encoding="utf-8")
    model = Path("src/uhp/model/drive.py")
    (tmp_path / model).parent.mkdir(parents=True)
    (tmp_path / model).write_text((ROOT / model).read_text(encoding="utf-8"), encoding="utf-8")
    checker = Checker(tmp_path)
    assert checker.check([model]) == []
    spec = tmp_path / ALIASES["spec"]
    spec.write_text(spec.read_text(encoding="utf-8").replace("## 2. SEA", "## 9. SEA"))
    broken = Checker(tmp_path).check([model])
    assert broken and all(p.reason.endswith(f"has no {SECTION_SIGN}2") for p in broken)


def test_the_control_help_names_the_repositorys_file():
    """``uhp control --help`` cites the control spec by its path in the repository."""
    text = (ROOT / "src" / "uhp" / "cli" / "control.py").read_text(encoding="utf-8")
    assert "(docs/spec/CONTROL.md)" in text and (ROOT / "docs/spec/CONTROL.md").is_file()


@pytest.mark.parametrize("path", ["docs/spec/MODEL.md", "docs/spec/CONTROL.md"])
def test_the_spec_marks_where_uhp_departs(path):
    """The copies in the repository carry their notes on the code's departures."""
    assert "**uhp**" in (ROOT / path).read_text(encoding="utf-8")
