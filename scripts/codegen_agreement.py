"""How closely the kernels translated to C (``uhp.export.codegen``) agree with the Python kernels.

Compiles the entries of ``tests/test_codegen.py`` (its wrappers and its samples over the
workspace, with the ones that flag) and prints, per kernel and parameter set, the fraction of
outputs that are bit for bit equal and the largest ``|C - ref| / (1 + |ref|)``, against the
Numba-compiled kernel and against the plain Python function (NumPy, libm's ``atan2``).

Run: ``PYTHONPATH=src python scripts/codegen_agreement.py [N]`` (``N`` samples per test, 2000).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import test_codegen as T
from uhp.model import kernels as K


def agreement(c: np.ndarray, ref) -> tuple[float, float]:
    """Fraction of bit-equal outputs (NaN equal to NaN) and the largest relative difference."""
    ref = np.asarray(ref, float).reshape(c.shape)
    finite = ~np.isnan(ref)
    same = (c == ref) | (np.isnan(c) & np.isnan(ref))
    return same.mean(), float(np.max(np.abs(c - ref)[finite] / (1.0 + np.abs(ref[finite]))))


def solve_reference(X: np.ndarray, m) -> list[list[float]]:
    return [
        [float(v) for v in K.solve_one(*map(float, r[:4]), m, float(r[4]), int(r[5]))] for r in X
    ]


def main(n: int = 2000) -> None:
    source, program = T.c_file(T.ENTRIES)
    kernels = T.Kernels(T.compile_c(source, Path(tempfile.mkdtemp())), program)
    print("| kernel | set | against | outputs | bit-equal | max abs(C - ref)/(1 + abs(ref)) |")
    print("|---|---|---|---|---|---|")
    for w, (p, m) in enumerate(zip(T.PARAMS, T.MODELS, strict=True)):
        X = T.solve_samples(p, n, 40 + w)
        rows = [("solve_one", "numba", kernels.call(K.solve_one, X, 5, w), solve_reference(X, m))]
        for entry, plain, samples, n_out in (
            (K.exact.drive_row, K.drive_row, T.drive_samples(p, n, 50 + w), 12),
            (K.exact.pantograph_row, K.pantograph_row, T.pantograph_samples(p, n, 60 + w), 11),
            (K.exact.dynamics_row, K.dynamics_row, T.dynamics_samples(p, n, 80 + w), 9),
        ):
            c = kernels.call(entry, samples, n_out, w)
            rows.append((plain.__name__, "numba", c, T.rows(entry, samples, m)))
            rows.append((plain.__name__, "python", c, T.rows(plain, samples, m)))
        for name, against, c, ref in rows:
            same, worst = agreement(c, ref)
            print(f"| {name} | {w} | {against} | {c.size} | {same:.4f} | {worst:.1e} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
