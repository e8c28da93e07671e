"""The code base stays ruff clean (lint is part of the suite, so CI enforces it)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed (it is in the [test] extra)")
    paths = [
        str(ROOT / d) for d in ("src", "tests", "scripts", "benchmarks") if (ROOT / d).exists()
    ]
    res = subprocess.run([ruff, "check", *paths], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
