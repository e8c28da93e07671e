"""The package's public face: ``import uhp`` names, lazily loaded, and the README's example."""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import uhp

README = Path(__file__).resolve().parents[1] / "README.md"
#: What ``import uhp`` must not load (the heavy dependencies and the package's own modules).
HEAVY = ("numba", "pandas", "matplotlib", "scipy")

EXPECTED = {
    "Params": "uhp.model.params",
    "nominal": "uhp.model.params",
    "load_params": "uhp.model.params",
    "dump_params": "uhp.model.params",
    "estimate_kinematics": "uhp.estimators.estimate",
    "estimate_contact_force": "uhp.estimators.estimate",
    "Flag": "uhp.model.flags",
    "OnlineEstimator": "uhp.estimators.online",
    "simulate": "uhp.twin.simulator",
    "simulate_log": "uhp.twin.logs",
    "scenario": "uhp.twin.scenarios",
    "motor_excitation": "uhp.twin.scenarios",
    "pantograph_excitation": "uhp.twin.scenarios",
    "workspace_excitation": "uhp.twin.scenarios",
    "truth_params": "uhp.twin.truth",
    "SPEC_SENSORS": "uhp.twin.sensors",
}


def _run(code: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return out.stdout


def test_import_uhp_loads_nothing_heavy():
    """In a fresh interpreter: ``import uhp`` loads none of :data:`HEAVY` and no submodule but
    :mod:`uhp._moved` (standard library only), whose finder it installs for the old paths."""
    loaded = json.loads(_run("import json, sys, uhp; print(json.dumps(sorted(sys.modules)))"))
    heavy = [m for m in loaded if m.split(".")[0] in HEAVY]
    assert not heavy, heavy
    assert [m for m in loaded if m.startswith("uhp")] == ["uhp", "uhp._moved"]


def test_the_command_line_loads_nothing_heavy_for_help_and_argument_errors():
    """``uhp --help`` and a bad argument are answered before any of :data:`HEAVY` is loaded
    (pandas alone was 0.3 s of ``uhp --help``): the verbs import them when they run."""
    code = (
        "import json, sys\nfrom uhp.cli import main\ntry:\n    main(['--help'])\n"
        "except SystemExit:\n    pass\nprint(json.dumps(sorted(sys.modules)))"
    )
    loaded = json.loads(_run(code).splitlines()[-1])
    heavy = [m for m in loaded if m.split(".")[0] in HEAVY]
    assert not heavy, heavy


def test_a_name_loads_its_module_only_when_used():
    code = (
        "import json, sys, uhp; before = 'uhp.model.params' in sys.modules; p = uhp.nominal(); "
        "print(json.dumps([before, 'uhp.model.params' in sys.modules, 'numba' in sys.modules]))"
    )
    assert json.loads(_run(code)) == [False, True, False]


def test_every_public_name_is_listed_and_is_its_modules_object():
    assert set(uhp.__all__) == {*EXPECTED, "run_validation", "__version__"}
    assert set(uhp.__all__) <= set(dir(uhp))
    for name, module in EXPECTED.items():
        assert getattr(uhp, name) is getattr(importlib.import_module(module), name)
    from uhp.experiments import validation

    assert uhp.run_validation is validation.run_all
    assert isinstance(uhp.__version__, str)


def test_an_unknown_name_raises_the_usual_attribute_error():
    with pytest.raises(AttributeError, match=r"^module 'uhp' has no attribute 'no_such_name'$"):
        uhp.no_such_name  # noqa: B018
    assert not hasattr(uhp, "_private_thing")


@pytest.mark.parametrize("doc", [README, README.parent / "docs" / "twin.md"], ids=lambda d: d.name)
def test_the_documented_python_examples_run(doc):
    """Every ``python`` block of the README (it asserts its own result: the twin's position
    error below the paper's) and of docs/twin.md (the controller hook's example), each in a
    fresh interpreter."""
    blocks = re.findall(r"^```python\n(.*?)^```$", doc.read_text("utf-8"), re.M | re.S)
    assert blocks, f"no python block in {doc.name}"
    for block in blocks:
        assert "import uhp" in block
        _run(block)
