"""The package's shape: its import graph, private names, layers and function lengths.

Everything is read from the source with :mod:`ast` (no module is imported, so nothing depends
on import side effects or on what happens to be loaded): every module of ``uhp`` found by
:func:`pkgutil.iter_modules` (recursively, which unlike ``walk_packages`` imports no package),
every ``import`` and ``from ... import`` statement anywhere in it (module level, inside
functions, relative or absolute), and every ``module._name`` attribute access through a name
bound to a ``uhp`` module.
"""

from __future__ import annotations

import ast
import pkgutil
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import uhp

PACKAGE_DIR = Path(uhp.__file__).parent
#: The compiled kernels (the formulas once, and their compiled variants under public names).
KERNELS = "uhp.model.kernels"
#: Private names another module may still use, as (importer, module, name).  Temporary only.
ALLOWED_PRIVATE: set[tuple[str, str, str]] = set()  # none today
#: The package's layers: each package, and the packages it may import (itself included).
#: What runs on a rig (the model, the estimators, logs, the exported C, identification,
#: control, assessment) never imports the simulator.  ``uhp.assess`` (assessment) has no module yet:
#: its rule stands for the package to come.
INFRASTRUCTURE = {"uhp", "uhp._jit_cache", "uhp._moved", "uhp.data"}
RIG = {"uhp.model", "uhp.estimators", "uhp.logs"}
LAYERS: dict[str, set[str]] = {
    "uhp.model": {"uhp.model"},
    "uhp.estimators": {"uhp.model", "uhp.estimators"},
    "uhp.logs": RIG,
    "uhp.export": {"uhp.model", "uhp.estimators", "uhp.export"},
    "uhp.twin": {"uhp.model", "uhp.twin"},
    "uhp.identify": RIG | {"uhp.identify"},
    "uhp.control": RIG | {"uhp.control"},
    "uhp.assess": RIG | {"uhp.assess"},
    "uhp.experiments": RIG
    | {"uhp.export", "uhp.twin", "uhp.identify", "uhp.control", "uhp.assess"}
    | {"uhp.experiments"},
    "uhp.cli": set(),  # the command line may import every layer
}
#: Within the model layer (params -> drive, pantograph -> dynamics): the parameter
#: set and the model's constants import no other physics.
MODEL_BASE = ("uhp.model.params", "uhp.model.constants", "uhp.model.flags")
MAX_FUNCTION_LINES = 120


# ---------------------------------------------------------------------------------------------
# reading a package


@dataclass
class Module:
    name: str
    path: Path
    is_package: bool
    tree: ast.Module
    imports: dict[str, int] = field(default_factory=dict)  #: imported module -> first line
    private: list[str] = field(default_factory=list)  #: "line: what", private uses


def find_modules(package_dir: Path, package: str) -> dict[str, Module]:
    """Every module of ``package`` (a directory with ``__init__.py``), parsed, not imported."""
    out: dict[str, Module] = {}

    def visit(directory: Path, name: str) -> None:
        init = directory / "__init__.py"
        out[name] = Module(name, init, True, ast.parse(init.read_text("utf-8"), str(init)))
        for info in pkgutil.iter_modules([str(directory)]):
            child = f"{name}.{info.name}"
            if info.ispkg:
                visit(directory / info.name, child)
            else:
                path = directory / f"{info.name}.py"
                if path.exists():  # (a compiled extension has no source to read)
                    out[child] = Module(child, path, False, ast.parse(path.read_text("utf-8")))

    visit(package_dir, package)
    return out


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _base(mod: Module, node: ast.ImportFrom) -> str:
    """The module a ``from ... import`` statement imports from, made absolute."""
    if node.level == 0:
        return node.module or ""
    parts = mod.name.split(".")
    if not mod.is_package:
        parts = parts[:-1]
    parts = parts[: len(parts) - (node.level - 1)]
    return ".".join(parts + ([node.module] if node.module else []))


def analyse(modules: dict[str, Module], package: str) -> None:
    """Fill in each module's intra-package imports and its uses of other modules' private
    names (``from X import _name``, ``X._name``)."""
    root = package + "."
    for mod in modules.values():
        bound: dict[str, str] = {}  # local name -> uhp module it refers to
        for node in ast.walk(mod.tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name == package or a.name.startswith(root):
                        mod.imports.setdefault(a.name, node.lineno)
                        if a.asname:
                            bound[a.asname] = a.name
                        else:
                            bound[a.name.split(".")[0]] = package
            elif isinstance(node, ast.ImportFrom):
                base = _base(mod, node)
                if base != package and not base.startswith(root):
                    continue
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    if sub in modules:  # a submodule: "from . import drive"
                        mod.imports.setdefault(sub, node.lineno)
                        bound[a.asname or a.name] = sub
                        continue
                    mod.imports.setdefault(base, node.lineno)
                    if _is_private(a.name) and base != mod.name:
                        mod.private.append(f"{node.lineno}: from {base} import {a.name}")
        for node in ast.walk(mod.tree):
            if isinstance(node, ast.Attribute) and _is_private(node.attr):
                target = _module_of(node.value, bound, modules)
                if target is not None and target != mod.name:
                    mod.private.append(f"{node.lineno}: {target}.{node.attr}")


def _module_of(node: ast.expr, bound: dict[str, str], modules: dict[str, Module]) -> str | None:
    """The uhp module an expression names (``dy``, ``uhp.twin.simulator``), or None."""
    if isinstance(node, ast.Name):
        return bound.get(node.id)
    if isinstance(node, ast.Attribute):
        parent = _module_of(node.value, bound, modules)
        if parent is not None and f"{parent}.{node.attr}" in modules:
            return f"{parent}.{node.attr}"
    return None


def find_cycles(modules: dict[str, Module]) -> list[list[str]]:
    """One cycle per strongly connected component of the import graph that has one."""
    graph = {m: [t for t in mod.imports if t in modules and t != m] for m, mod in modules.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def connect(v: str) -> None:  # Tarjan
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return [_cycle_in(graph, set(comp)) for comp in components]


def _cycle_in(graph: dict[str, list[str]], comp: set[str]) -> list[str]:
    """A cycle through the component's first module: ``[a, b, ..., a]``."""
    start = min(comp)
    paths = {start: [start]}
    frontier = [start]
    while frontier:  # breadth first: the shortest cycle back to start
        nxt = []
        for v in frontier:
            for w in graph[v]:
                if w == start:
                    return [*paths[v], start]
                if w in comp and w not in paths:
                    paths[w] = [*paths[v], w]
                    nxt.append(w)
        frontier = nxt
    raise AssertionError("a strongly connected component without a cycle")


def reachable(modules: dict[str, Module], start: str) -> dict[str, list[str]]:
    """Every module ``start`` imports directly or through others, with one import chain."""
    chains = {start: [start]}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in modules[v].imports:
                if w in modules and w not in chains:
                    chains[w] = [*chains[v], w]
                    nxt.append(w)
        frontier = nxt
    del chains[start]
    return chains


def long_functions(modules: dict[str, Module], limit: int) -> list[str]:
    out = []
    for mod in modules.values():
        for node in ast.walk(mod.tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out.append(f"{mod.name}.{node.name} (line {node.lineno}): {n} lines")
    return out


@pytest.fixture(scope="module")
def modules() -> dict[str, Module]:
    mods = find_modules(PACKAGE_DIR, "uhp")
    analyse(mods, "uhp")
    return mods


# ---------------------------------------------------------------------------------------------
# the checks


def test_every_module_is_seen(modules):
    """The walk finds the package's modules, subpackages included (else the checks are void)."""
    for name in ("uhp", "uhp.cli", "uhp.cli.simulate", "uhp.model.drive", "uhp.twin.simulator",
                 "uhp.identify.motor"):  # fmt: skip
        assert name in modules
    assert "uhp.model.params" in modules["uhp.model.drive"].imports
    assert (
        "uhp.model.dynamics" in modules["uhp.experiments.validation"].imports
    )  # "from . import dynamics as dy"
    assert "uhp.twin.logs" in modules["uhp.cli.simulate"].imports  # imported inside a function
    assert "uhp.cli.simulate" in modules["uhp.cli"].imports  # "from . import simulate"
    assert "uhp.logs.formats" in modules["uhp.cli.simulate"].imports  # "from ..logformat import"


def test_no_import_cycles(modules):
    cycles = find_cycles(modules)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def _target_and_name(use: str) -> tuple[str, str]:
    """``("uhp.model.dynamics", "_mass_consts")`` of ``"34: from uhp.model.dynamics import
    _mass_consts"`` or of ``"12: uhp.model.dynamics._mass_consts"``."""
    what = use.split(": ", 1)[1].removeprefix("from ").replace(" import ", ".")
    target, name = what.rsplit(".", 1)
    return target, name


def test_no_private_names_of_other_modules(modules):
    found = [
        f"{mod.name}:{use}"
        for mod in modules.values()
        for use in mod.private
        if (mod.name, *_target_and_name(use)) not in ALLOWED_PRIVATE
    ]
    assert not found, "private names of other modules:\n" + "\n".join(found)


def test_the_allow_list_is_still_needed(modules):
    """An entry of :data:`ALLOWED_PRIVATE` that no module uses any more is removed."""
    used = {(mod.name, *_target_and_name(use)) for mod in modules.values() for use in mod.private}
    assert ALLOWED_PRIVATE <= used, f"stale allow-list entries: {ALLOWED_PRIVATE - used}"


def layer_of(name: str) -> str | None:
    """The package of :data:`LAYERS` that module ``name`` belongs to (None: infrastructure)."""
    if name in INFRASTRUCTURE:
        return None
    if name == "uhp.__main__":  # ``python -m uhp``: the command line
        return "uhp.cli"
    parts = name.split(".")
    return ".".join(parts[:2])


def layer_violations(modules: dict[str, Module]) -> list[str]:
    """Every import of a module of another package that its layer's rule does not allow."""
    found = []
    for name, mod in sorted(modules.items()):
        here = layer_of(name)
        if here is None or not LAYERS.get(here):
            continue
        for target, line in mod.imports.items():
            there = layer_of(target) if (target in modules or target == "uhp") else None
            if there is not None and there not in LAYERS[here]:
                found.append(f"{name}:{line} imports {target} ({here} may not import {there})")
    return found


def test_every_module_is_in_a_layer(modules):
    """No module outside the layer packages (the root holds only the infrastructure)."""
    stray = [m for m in modules if layer_of(m) is not None and layer_of(m) not in LAYERS]
    assert not stray, f"modules outside the layers of LAYERS: {stray}"


def test_layers_import_only_what_their_rule_allows(modules):
    found = layer_violations(modules)
    assert not found, "imports across the layers:\n" + "\n".join(found)


def test_nothing_that_runs_on_a_rig_imports_the_twin(modules):
    """Also through another module: the estimators, logs, the export, identification, control
    and assessment reach no module of :mod:`uhp.twin`, at any depth."""
    for name in modules:
        if layer_of(name) in ("uhp.twin", "uhp.experiments", "uhp.cli", None):
            continue
        for target, chain in reachable(modules, name).items():
            assert not target.startswith("uhp.twin"), " -> ".join(chain)


@pytest.mark.parametrize("base", MODEL_BASE)
def test_the_model_base_imports_no_physics(modules, base):
    physics = ("uhp.model.drive", "uhp.model.pantograph", "uhp.model.dynamics", KERNELS)
    for target, chain in reachable(modules, base).items():
        assert target not in physics, " -> ".join(chain)


def test_drive_and_pantograph_meet_only_at_P_Tr(modules):
    """Neither imports the other (directly or through another module): the estimator joins
    them."""
    assert "uhp.model.pantograph" not in reachable(modules, "uhp.model.drive")
    assert "uhp.model.drive" not in reachable(modules, "uhp.model.pantograph")


def test_functions_are_shorter_than_the_house_limit(modules):
    offenders = long_functions(modules, MAX_FUNCTION_LINES)
    assert not offenders, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(offenders)


def test_the_cli_verbs_share_only_common(modules):
    """Each verb's module of :mod:`uhp.cli` imports, of the CLI, only :mod:`uhp.cli.common`:
    what two verbs share lives there, not in one of them."""
    verbs = [m for m in modules if m.startswith("uhp.cli.") and m.rsplit(".", 1)[1] not in
             ("common", "__main__")]  # fmt: skip
    assert {"uhp.cli.params", "uhp.cli.estimate", "uhp.cli.study"} <= set(verbs)
    found = [
        f"{name} imports {target}"
        for name in verbs
        for target in modules[name].imports
        if (target == "uhp.cli" or target.startswith("uhp.cli.")) and target != "uhp.cli.common"
    ]
    assert not found, "\n".join(found)


# ---------------------------------------------------------------------------------------------
# the checks can fail


def _fake_package(root: Path, files: dict[str, str]) -> dict[str, Module]:
    pkg = root / "fakepkg"
    for rel, text in files.items():
        path = pkg / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    mods = find_modules(pkg, "fakepkg")
    analyse(mods, "fakepkg")
    return mods


def test_the_checks_find_a_cycle_private_names_and_long_functions(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    mods = _fake_package(
        tmp_path,
        {
            "__init__.py": "",
            "a.py": """
                def f():
                    from .sub import b  # function level, relative
                    return b._hidden + b.public
            """,
            "sub/__init__.py": "",
            "sub/b.py": """
                import fakepkg.a
                from ..a import _secret
                public = 1
            """,
            "c.py": f"def long():\n{body}\n",
            "d.py": "from . import c\n",
        },
    )
    assert find_cycles(mods) == [["fakepkg.a", "fakepkg.sub.b", "fakepkg.a"]]
    assert mods["fakepkg.a"].private == ["4: fakepkg.sub.b._hidden"]
    assert mods["fakepkg.sub.b"].private == ["3: from fakepkg.a import _secret"]
    assert long_functions(mods, MAX_FUNCTION_LINES) == [
        f"fakepkg.c.long (line 1): {MAX_FUNCTION_LINES + 1} lines"
    ]
    assert list(reachable(mods, "fakepkg.d")) == ["fakepkg.c"]


def test_the_layer_check_finds_an_import_across_layers(tmp_path):
    """An estimator that imports the twin (the case the rule exists for) is reported."""
    mods = _fake_package(
        tmp_path,
        {
            "__init__.py": "",
            "estimators/__init__.py": "",
            "estimators/e.py": "from ..twin import t\n",
            "twin/__init__.py": "",
            "twin/t.py": "from ..model import m\n",
            "model/__init__.py": "",
            "model/m.py": "",
        },
    )
    renamed = {n.replace("fakepkg", "uhp", 1): m for n, m in mods.items()}
    for m in renamed.values():
        m.imports = {k.replace("fakepkg", "uhp", 1): v for k, v in m.imports.items()}
    assert layer_violations(renamed) == [
        "uhp.estimators.e:1 imports uhp.twin.t (uhp.estimators may not import uhp.twin)"
    ]
