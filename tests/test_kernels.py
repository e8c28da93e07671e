"""The compiled kernels: series atan2, the SIMD passes against the exact scalar path, the table of
compiled variants, and the flag bits."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from conftest import NOMINAL, random_workspace
from uhp.estimators import online_kernels as OK
from uhp.model import drive
from uhp.model import kernels as K
from uhp.model.constants import model
from uhp.model.flags import INVALIDATING, Flag

OK_SPACES = (OK.exact, OK.inline, None)  # (the online step has no SIMD variants)


def test_atan2_series_is_exact_to_rounding_in_its_range_and_nan_outside():
    rng = np.random.default_rng(31)
    x = rng.uniform(0.01, 2.0, 20_000)
    t = rng.uniform(-K.ATAN_T_MAX, K.ATAN_T_MAX, x.size)
    y = t * x
    ref = np.arctan2(y, x)
    fast = np.array([K.atan2_fast(a, b) for a, b in zip(y, x, strict=True)])
    series = np.array([K.atan2_series(a, b) for a, b in zip(y, x, strict=True)])
    ulp = np.spacing(np.abs(ref))
    assert np.max(np.abs(fast - ref) / ulp) <= 2.0
    assert np.max(np.abs(series - ref) / ulp) <= 2.0
    # beyond |y| <= 0.3 x, or x <= 0: the fast one falls back, the series one says NaN
    for yy, xx in [(0.31, 1.0), (-0.31, 1.0), (0.1, -1.0), (1.0, 0.0), (-2.0, -3.0)]:
        assert K.atan2_fast(yy, xx) == np.arctan2(yy, xx)
        assert np.isnan(K.atan2_series(yy, xx))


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
        rd = K.exact.drive_row(X[i], Y[i], Z[i], q1[i], q2[i], c)
        rp = K.exact.pantograph_row(X[i], Y[i], Z[i], c)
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
        x, y, z, f, _ = K.solve_one(q1[i], q2[i], nA[i], nB[i], model(p), K.SOLVE_TOL, K.MAX_ITER)
        assert f == 0
        assert max(abs(X[i] - x), abs(Y[i] - y), abs(Z[i] - z)) <= 1e-14


# ---------------------------------------------------------------------------------------------
# the compiled variants: one table, public names by kind


def test_every_variant_of_the_table_is_the_formula_compiled_with_its_kinds_callees():
    for table, spaces in ((K.VARIANTS, (K.exact, K.inline, K.simd)), (OK.VARIANTS, OK_SPACES)):
        for formula, kinds in table.items():
            for kind in K.KINDS:
                v = getattr(spaces[K.KINDS.index(kind)], formula.__name__, None)
                assert (v is not None) == (kind in kinds), (formula.__name__, kind)
                if v is None:
                    continue
                assert v.py_func.__code__ is formula.__code__  # the formula once
                assert (
                    v.py_func.__qualname__
                    == formula.__qualname__
                    + {K.EXACT: "", K.INLINE: "_inline", K.SIMD: "_simd"}[kind]
                )  # (Numba's cache is keyed on it: one entry per variant)
                assert (v.targetoptions.get("inline") == "always") == (kind != K.EXACT)
    g = {kind: getattr(K, kind) for kind in K.KINDS}
    # a variant calls its own kind, else (exact, inline) the other exact one
    assert K.simd.drive_row.py_func.__globals__["cable_at"] is g["simd"].cable_at
    assert K.simd.drive_row.py_func.__globals__["atan2"] is K.atan2_series
    assert K.simd.dynamics_row.py_func.__globals__["sin"] is K.sin_series
    assert K.exact.dynamics_row.py_func.__globals__["sin"] is np.sin
    assert K.exact.eom_terms.py_func.__globals__["gravity_terms"] is K.inline.gravity_terms
    assert K.inline.eom_terms.py_func.__globals__["mass_terms"] is K.inline.mass_terms
    assert K.exact.cable_at.py_func.__globals__["atan2"] is K.atan2_fast
    # the table's exceptions: the online chain's fast rows are the SIMD ones
    chain = K.exact.chain_fast.py_func.__globals__
    assert chain["drive_row"] is K.simd.drive_row and chain["chain_sample"] is K.exact.chain_sample
    # the online step's callees of uhp.model.kernels are that module's variants
    assert OK.exact.online_step.py_func.__globals__["chain_fast"] is K.exact.chain_fast
    assert OK.exact.track.py_func.__globals__["biquad"] is OK.inline.biquad


def test_a_table_whose_formula_calls_a_formula_without_a_usable_variant_is_refused():
    with pytest.raises(ValueError, match="the simd variant of newton_step calls cable_at"):
        K.compile_variants({K.newton_step: (K.SIMD,), K.cable_at: (K.EXACT,)}, "t")
    with pytest.raises(ValueError, match="cable_at calls cable, which has no exact or inline"):
        K.compile_variants({K.newton_step: (K.EXACT,), K.cable_at: (K.EXACT,)}, "t")


# ---------------------------------------------------------------------------------------------
# flag bits: Flag's, never literals

#: What each kernel module binds of :class:`Flag` (module-level ints, which Numba and the C
#: translator read as constants).
FLAG_INTS = {
    K: ("NON_FINITE_INPUT", "SPRING_OVER_RANGE", "OUTSIDE_WORKSPACE", "NOT_CONVERGED",
        "SLACK_CABLE"),
    OK: ("DERIVATIVE_UNAVAILABLE", "OBSERVER_TRANSIENT", "TIME_GAP", "TIME_REPEAT",
         "TIME_BACKWARDS", "TIME_JITTER", "NON_FINITE_TIME"),
}  # fmt: skip


def test_the_kernels_flag_constants_are_the_flag_members():
    for module, names in FLAG_INTS.items():
        for name in names:
            value = getattr(module, name)
            assert type(value) is int and value == Flag[name], (module.__name__, name)
        assert module.INVALIDATING == INVALIDATING and type(module.INVALIDATING) is int


def _literal(node: ast.expr) -> bool:
    """An integer expression with no name in it (``8``, ``4 | 0``, ``1 << 3``)."""
    parts = list(ast.walk(node))
    named = any(isinstance(n, (ast.Name, ast.Attribute, ast.Call)) for n in parts)
    return not named and any(isinstance(n, ast.Constant) and type(n.value) is int for n in parts)


def flag_literals(source: str) -> list[str]:
    """Integer literals used as flag bits in ``source``: assigned to a name of a :class:`Flag`
    member (with or without a leading underscore), or an operand of ``|``, ``&``, ``^``."""
    members = {f.name for f in Flag} | {"INVALIDATING"}
    found = []
    for node in ast.walk(ast.parse(source)):
        pairs = []
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Tuple) and isinstance(node.value, ast.Tuple):
                    pairs += list(zip(target.elts, node.value.elts, strict=False))
                else:
                    pairs.append((target, node.value))
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            pairs.append((node.target, node.value))
        for target, value in pairs:
            if (
                isinstance(target, ast.Name)
                and target.id.lstrip("_") in members
                and _literal(value)
            ):
                found.append((node.lineno, ast.unparse(node)))
        ops = []
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.BitOr, ast.BitAnd, ast.BitXor)):
            ops = [node.left, node.right]
        elif isinstance(node, ast.AugAssign) and isinstance(node.op, (ast.BitOr, ast.BitAnd)):
            ops = [node.value]
        if any(isinstance(o, ast.Constant) and type(o.value) is int and o.value for o in ops):
            found.append((node.lineno, ast.unparse(node)))
    return [f"{line}: {text}" for line, text in sorted(found, key=lambda hit: hit[0])]


def test_no_flag_bit_is_an_integer_literal():
    """Every flag bit of the package comes from an IntFlag (``Flag``; the twin's ``Fault``):
    the kernels' module-level ints are derived from its members, nowhere is a bit written out."""
    root = Path(K.__file__).resolve().parents[1]
    found = [
        f"{path.relative_to(root)}:{hit}"
        for path in sorted(root.rglob("*.py"))
        if path != root / "model" / "flags.py"  # (where the members are defined)
        for hit in flag_literals(path.read_text(encoding="utf-8"))
    ]
    assert not found, "flag bits written as literals:\n" + "\n".join(found)


def test_the_literal_scan_finds_flag_literals():
    assert flag_literals("_NOT_CONVERGED = 8\nOUTSIDE_WORKSPACE = 4 | 0\n") == [
        "1: _NOT_CONVERGED = 8",
        "2: OUTSIDE_WORKSPACE = 4 | 0",
        "2: 4 | 0",
    ]
    assert flag_literals("f = f | 2\nbits &= 16\nok = (flags & 4) == 0\n") == [
        "1: f | 2",
        "2: bits &= 16",
        "3: flags & 4",
    ]
    assert flag_literals("A, TIME_GAP = 0, 128\nINVALIDATING: int = 1 | 4\n") == [
        "1: A, TIME_GAP = (0, 128)",
        "2: INVALIDATING: int = 1 | 4",
        "2: 1 | 4",
    ]
    clean = "X = int(Flag.X)\nf = f | X\nn = a & b\nSKIP = 0\nINVALIDATING = A | B\n"
    assert flag_literals(clean) == []
