"""The code base stays ruff clean (lint is part of the suite, so CI enforces it)."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str] | None:
    """This interpreter's ruff (the [test] extra installs it beside pytest, also when the
    environment's ``bin`` is not on ``PATH``), else the one on ``PATH``."""
    if importlib.util.find_spec("ruff") is not None:
        return [sys.executable, "-m", "ruff"]
    ruff = shutil.which("ruff")
    return None if ruff is None else [ruff]


def test_ruff_clean():
    ruff = _ruff()
    if ruff is None:
        pytest.skip("ruff is not installed (it is in the [test] extra)")
    paths = [
        str(ROOT / d) for d in ("src", "tests", "scripts", "benchmarks") if (ROOT / d).exists()
    ]
    res = subprocess.run([*ruff, "check", *paths], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
