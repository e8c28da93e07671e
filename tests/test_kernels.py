"""The compiled kernels: series atan2, and the SIMD passes against the exact scalar path."""

from __future__ import annotations

import numpy as np

from conftest import NOMINAL, random_workspace
from uhp.model import drive
from uhp.model import kernels as K
from uhp.model.constants import model


def test_atan2_series_is_exact_to_rounding_in_its_range_and_nan_outside():
    rng = np.random.default_rng(31)
    x = rng.uniform(0.01, 2.0, 20_000)
    t = rng.uniform(-K._ATAN_T_MAX, K._ATAN_T_MAX, x.size)
    y = t * x
    ref = np.arctan2(y, x)
    fast = np.array([K._atan2_fast(a, b) for a, b in zip(y, x, strict=True)])
    series = np.array([K._atan2_series(a, b) for a, b in zip(y, x, strict=True)])
    ulp = np.spacing(np.abs(ref))
    assert np.max(np.abs(fast - ref) / ulp) <= 2.0
    assert np.max(np.abs(series - ref) / ulp) <= 2.0
    # beyond |y| <= 0.3 x, or x <= 0: the fast one falls back, the series one says NaN
    for yy, xx in [(0.31, 1.0), (-0.31, 1.0), (0.1, -1.0), (1.0, 0.0), (-2.0, -3.0)]:
        assert K._atan2_fast(yy, xx) == np.arctan2(yy, xx)
        assert np.isnan(K._atan2_series(yy, xx))


def test_simd_passes_equal_the_exact_scalar_rows():
    p = NOMINAL
    c = model(p)
    P, q = random_workspace(p, 300, seed=32, q_max=2.0)
    X, Y, Z = (np.ascontiguousarray(P[:, j]) for j in range(3))
    q1, q2 = np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1])
    d_out = [np.empty(len(X)) for _ in range(12)]
    K._drive_pass(q1, q2, X, Y, Z, *d_out, c)
    p_out = [np.empty(len(X)) for _ in range(11)]
    K._pantograph_pass(X, Y, Z, *p_out, c)
    for i in range(len(X)):
        rd = K._drive_row(X[i], Y[i], Z[i], q1[i], q2[i], c)
        rp = K._pantograph_row(X[i], Y[i], Z[i], c)
        np.testing.assert_allclose([o[i] for o in d_out], rd, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose([o[i] for o in p_out], rp, rtol=1e-14, atol=1e-15)


def test_fast_solve_agrees_with_scalar_solve_and_declines_what_it_cannot_do():
    p = NOMINAL
    P, q = random_workspace(p, 5000, seed=33, q_max=3.0)
    n = drive.spring_elongations(p, P, q)
    nA, nB = n[:, 0].copy(), n[:, 1].copy()
    nA[:3] = [np.nan, 0.029, 0.0]
    q = q.copy()
    q[1] = [-20.0, 0.0]  # off the sphere
    q1, q2 = q[:, 0].copy(), q[:, 1].copy()
    X, Y, Z = np.empty(5000), np.empty(5000), np.empty(5000)
    ok = np.empty(5000, dtype=bool)
    K._solve_fast(q1, q2, nA, nB, model(p), K.SOLVE_TOL, X, Y, Z, ok)
    assert not ok[0] and not ok[1]
    assert ok[3:].mean() > 0.99
    for i in np.flatnonzero(ok)[:500]:
        x, y, z, f, _ = K._solve_one(q1[i], q2[i], nA[i], nB[i], model(p), K.SOLVE_TOL, K.MAX_ITER)
        assert f == 0
        assert max(abs(X[i] - x), abs(Y[i] - y), abs(Z[i] - z)) <= 1e-14
