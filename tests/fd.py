"""Shared finite-difference helper for the tests: central differences, vectorised over samples."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def central_jacobian(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """``∂f/∂x`` by central differences of step ``h``.

    ``x`` has shape ``(..., n)``; ``f(x)`` has shape ``(..., m)`` or ``(...)``.  Returns
    ``(..., m, n)`` (or ``(..., n)`` for a scalar-valued ``f``).  The truncation error is
    ``h²/6 · f'''``, so for the smooth maps here a step of 1e-6 in SI units leaves ~1e-12.
    """
    x = np.asarray(x, dtype=float)
    cols = []
    for j in range(x.shape[-1]):
        e = np.zeros(x.shape[-1])
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


def rel_err(a: np.ndarray, b: np.ndarray, floor: float) -> float:
    """Largest ``|a - b| / max(|b|, floor)`` (``floor`` avoids dividing by exact zeros)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), floor)))
