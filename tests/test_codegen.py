"""uhp.export.codegen: the kernels translated to C compile cleanly and agree with the Python
kernels.

Every translation is compiled with the house flags (``-Werror``), loaded with :mod:`ctypes`
through small wrappers written here (flat ``double`` inputs, a ``double *out``), and compared,
sample by sample, with the Numba-compiled kernel and with the plain Python/NumPy function on
the same sample.  Tolerance ``1e-12 (1 + |x|)`` per output: both sides evaluate the same
operations in the same order (no contraction on either side), so they differ only where a
library function does (C's ``atan2`` against the kernels' series, exact to rounding both, and
libm's ``sin``/``cos`` against Numba's, which calls libm): an ulp or two of each intermediate,
amplified at most by the conditioning of the few formulas that subtract (the Newton solve
cancels to 1e-14 m).  Flags and integer outputs must be identical.
"""

from __future__ import annotations

import ctypes
import inspect
import math
import os
import re
import shutil
import subprocess
import sys
import types

import numpy as np
import pytest

from conftest import D1_ZERO, NOMINAL, random_workspace
from uhp.export.codegen import (
    CodegenError,
    c_functions,
    c_initialiser,
    c_name,
    c_program,
    c_struct,
)
from uhp.model import drive
from uhp.model import kernels as K
from uhp.model.constants import Model, model

CC = shutil.which("cc")
NO_CC = "no C compiler found (shutil.which('cc') is None)"
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
FLAG_SETS = {"default": FLAGS, "no-contraction": [*FLAGS, "-ffp-contract=off"]}
PARAMS = (NOMINAL, D1_ZERO)
MODELS = tuple(model(p) for p in PARAMS)
PARAM_TYPES = {"m": "const uhp_model *", "max_iter": "long"}
STRUCTS = {"uhp_model": MODELS[0]}
ENTRIES = (
    K.solve_one,
    K.exact.drive_row,
    K.exact.pantograph_row,
    K.exact.spring_torques,
    K.exact.eom_terms,
    K.exact.dynamics_row,
    K.exact.contact_row,
    K.inline.tangent_force,
    K.exact.fourbar_derivatives_sc,
)


# ---------------------------------------------------------------------------------------------
# building: the translation, wrappers with flat arguments, the compiler, ctypes


SIGNATURE = re.compile(r"^static (\w+) (\w+)\((.*)\)$", re.MULTILINE)


def signatures(source: str) -> dict[str, tuple[str, list[tuple[str, str]]]]:
    """``name -> (return type, [(C type, name), ...])`` of every function in ``source``."""
    out = {}
    for result, name, params in SIGNATURE.findall(source):
        pairs = []
        for param in params.split(", "):
            ctype, pname = re.match(r"(.*?)\s*(\w+)$", param).groups()
            pairs.append((ctype.strip(), pname))
        out[name] = (result, pairs)
    return out


def wrapper(cname: str, signature: tuple[str, list[tuple[str, str]]]) -> str:
    """``void w_<cname>(int which, const double *in, double *out)`` calling ``cname``.

    The model is ``MODELS[which]``; scalar parameters are ``in[0], in[1], ...`` in order; the
    outputs (the return value or the ``ret*`` pointers) are ``out[0], out[1], ...``.
    """
    result, params = signature
    args, decls, outs = [], [], []
    k = 0
    for ctype, pname in params:
        if "uhp_model" in ctype:
            args.append("&MODELS[which]")
        elif ctype.endswith("*") and pname.startswith("ret"):
            decls.append(f"    {ctype[:-1].strip()} {pname};")
            args.append(f"&{pname}")
            outs.append(f"    out[{len(outs)}] = (double){pname};")
        else:
            args.append(f"({ctype})in[{k}]")
            k += 1
    call = f"{cname}({', '.join(args)})"
    body = [f"    out[0] = (double){call};"] if result != "void" else [f"    {call};", *outs]
    head = f"void w_{cname}(int which, const double *in, double *out)\n{{"
    return "\n".join([head, *decls, "    (void)which;", "    (void)in;", *body, "}"]) + "\n"


def c_file(entries, param_types=PARAM_TYPES, structs=STRUCTS, **kw) -> tuple[str, object]:
    program = c_program(entries, param_types=param_types, structs=structs, **kw)
    sigs = signatures(program.source)
    models = ",\n    ".join(c_initialiser(m) for m in MODELS)
    parts = ["#include <math.h>\n", c_struct(MODELS[0], "uhp_model")]
    if "uhp_model *" in program.source:
        parts.append(f"static const uhp_model MODELS[{len(MODELS)}] = {{\n    {models}\n}};\n")
    parts.append(program.source)
    parts += [wrapper(program.c_name(e), sigs[program.c_name(e)]) for e in entries]
    return "\n".join(parts), program


def compile_c(source: str, directory, flags=FLAGS, name: str = "kernels") -> ctypes.CDLL:
    """Compile ``source`` into a shared library in ``directory`` and load it (skip without cc)."""
    if CC is None:
        pytest.skip(NO_CC)
    c = directory / f"{name}.c"
    so = directory / f"{name}.so"
    c.write_text(source)
    cmd = [CC, *flags, "-shared", "-fPIC", "-o", str(so), str(c), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return ctypes.CDLL(str(so))


class Kernels:
    """The compiled wrappers: ``call(entry, inputs (N, k), n_out, which)`` -> (N, n_out)."""

    def __init__(self, lib: ctypes.CDLL, program):
        self.lib = lib
        self.program = program

    def call(self, entry, inputs, n_out: int, which: int = 0) -> np.ndarray:
        f = getattr(self.lib, f"w_{self.program.c_name(entry)}")
        f.restype = None
        f.argtypes = [
            ctypes.c_int,
            ctypes.POINTER(ctypes.c_double),
            ctypes.POINTER(ctypes.c_double),
        ]
        inputs = np.ascontiguousarray(np.atleast_2d(inputs), dtype=float)
        out = np.full((len(inputs), n_out), -12345.0)
        dp = ctypes.POINTER(ctypes.c_double)
        for row, res in zip(inputs, out, strict=True):
            f(which, row.ctypes.data_as(dp), res.ctypes.data_as(dp))
        return out


@pytest.fixture(scope="module", params=sorted(FLAG_SETS))
def kernels(request, tmp_path_factory) -> Kernels:
    source, program = c_file(ENTRIES)
    directory = tmp_path_factory.mktemp(f"codegen-{request.param}")
    return Kernels(compile_c(source, directory, FLAG_SETS[request.param]), program)


def assert_agree(c: np.ndarray, ref, what: str, exact: tuple[int, ...] = ()) -> None:
    """Per output ``|c - ref| <= 1e-12 (1 + |ref|)``, NaN where ``ref`` is; ``exact`` columns equal.

    (The tolerance's reason is in the module docstring.)
    """
    ref = np.asarray(ref, dtype=float).reshape(c.shape)
    nan = np.isnan(ref)
    assert np.array_equal(np.isnan(c), nan), (what, np.argwhere(np.isnan(c) != nan)[:5])
    bad = ~nan & ~(np.abs(c - ref) <= 1e-12 * (1.0 + np.abs(ref)))
    assert not bad.any(), (what, np.argwhere(bad)[:5], c[bad][:5], ref[bad][:5])
    for j in exact:
        assert np.array_equal(c[:, j], ref[:, j], equal_nan=True), (what, j)


def rows(func, inputs, m) -> np.ndarray:
    """``func(*row, m)`` (a Numba kernel or the plain Python function) for every input row."""
    with np.errstate(invalid="ignore"):  # (NaN where the four-bar cannot close)
        return np.array([[float(v) for v in func(*(float(x) for x in row), m)] for row in inputs])


# ---------------------------------------------------------------------------------------------
# samples over the workspace, with the ones that flag


def drive_samples(p, n: int, seed: int) -> np.ndarray:
    """``(x, y, z, q1, q2)`` over the workspace; then over range, slack, NaN input."""
    P, q = random_workspace(p, n, seed=seed, q_max=1.5)
    X = np.column_stack([P, q])
    extra = [
        [*P[0], 30.0, 0.0],  # spring over range
        [*P[1], 0.0, -40.0],  # over range and slack
        [np.nan, *P[2, 1:], *q[2]],  # non-finite input
    ]
    return np.vstack([X, extra])


def pantograph_samples(p, n: int, seed: int) -> np.ndarray:
    """``P_Tr`` over the workspace; then beyond its disc, where the four-bar cannot close, NaN."""
    P, _ = random_workspace(p, n, seed=seed)
    r = p.r_Tr_max
    l3 = p.pantograph.l3
    beyond = [1.01 * r, 0.0, l3 - math.sqrt(l3 * l3 - (1.01 * r) ** 2)]
    far = [0.0, 0.9 * l3, l3 - math.sqrt(l3 * l3 - (0.9 * l3) ** 2)]  # (no closure, nominal)
    return np.vstack([P, beyond, far, [np.nan, 0.0, 0.0]])


def solve_samples(p, n: int, seed: int) -> np.ndarray:
    """``(q1, q2, nA, nB, tol, max_iter)`` of poses in the workspace, then every failure."""
    P, q = random_workspace(p, n, seed=seed, q_max=3.0)
    el = drive.spring_elongations(p, P, q)
    X = np.column_stack([q, el[:, 0], el[:, 1], np.full(n, K.SOLVE_TOL), np.full(n, K.MAX_ITER)])
    X[0, 2] = np.nan  # non-finite input
    X[1, :4] = [0.0, 0.0, 0.5, 0.0]  # half a metre of spring: off the sphere, outside
    X[2, 5] = 1  # one iteration allowed: not converged
    X[3, 5] = 1
    return X


def angle_samples(p, n: int, seed: int) -> np.ndarray:
    """``(alpha, phi1, phi2, phi3)`` of poses over the workspace (pantograph_row)."""
    P, _ = random_workspace(p, n, seed=seed)
    out = rows(K.exact.pantograph_row, P, model(p))
    return out[:, :4]


# ---------------------------------------------------------------------------------------------
# the kernels in C against the compiled and the Python kernels


@pytest.mark.parametrize("which", [0, 1])
def test_forward_solve_agrees_and_flags_identically(kernels, which):
    p, m = PARAMS[which], MODELS[which]
    X = solve_samples(p, 400, seed=40 + which)
    c = kernels.call(K.solve_one, X, 5, which)
    ref = np.array(
        [[float(v) for v in K.solve_one(*map(float, r[:4]), m, float(r[4]), int(r[5]))] for r in X]
    )
    assert_agree(c, ref, "solve_one", exact=(3, 4))
    assert list(c[:4, 3]) == [1, 4, 8, 8]  # non-finite, outside, not converged (twice)
    assert (c[4:, 3] == 0).all() and set(c[4:, 4]) >= {2.0, 3.0}


@pytest.mark.parametrize("which", [0, 1])
def test_drive_row_agrees_with_numba_and_numpy(kernels, which):
    m = MODELS[which]
    X = drive_samples(PARAMS[which], 300, seed=50 + which)
    c = kernels.call(K.exact.drive_row, X, 12, which)
    assert_agree(c, rows(K.exact.drive_row, X, m), "_drive_row", exact=(11,))
    assert_agree(c, rows(K.drive_row, X, m), "drive_row", exact=(11,))
    assert (c[-3:-1, 11] > 0).all() and (c[:-3, 11] == 0).mean() > 0.5


@pytest.mark.parametrize("which", [0, 1])
def test_pantograph_row_agrees_with_numba_and_numpy(kernels, which):
    m = MODELS[which]
    X = pantograph_samples(PARAMS[which], 300, seed=60 + which)
    c = kernels.call(K.exact.pantograph_row, X, 11, which)
    assert_agree(c, rows(K.exact.pantograph_row, X, m), "_pantograph_row", exact=(10,))
    assert_agree(c, rows(K.pantograph_row, X, m), "pantograph_row", exact=(10,))
    assert list(c[-3:, 10]) == [4.0, 4.0, 4.0] and (c[:-3, 10] == 0).all()


def test_spring_torques_agree(kernels):
    rng = np.random.default_rng(70)
    T = rng.uniform(-50.0, 400.0, (200, 4))
    c = kernels.call(K.exact.spring_torques, T, 2)
    assert_agree(c, rows(K.exact.spring_torques, T, MODELS[0]), "_spring_torques")
    assert_agree(c, rows(K.spring_torques, T, MODELS[0]), "spring_torques")


def dynamics_samples(p, n: int, seed: int) -> np.ndarray:
    """``(alpha, phi1, rates, accelerations)`` over the workspace; then no closure, NaN."""
    rng = np.random.default_rng(seed)
    ang = angle_samples(p, n, seed)
    X = np.column_stack([ang[:, 0], ang[:, 1], rng.uniform(-3.0, 3.0, (n, 4))])
    no_closure = [0.1, -1.5, 1.0, -1.0, 2.0, 3.0]  # (for the nominal set; d1_zero closes)
    return np.vstack([X, no_closure, [np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]])


@pytest.mark.parametrize("which", [0, 1])
def test_eom_terms_and_dynamics_row_agree(kernels, which):
    m = MODELS[which]
    rng = np.random.default_rng(80 + which)
    D = dynamics_samples(PARAMS[which], 300, seed=80 + which)
    c = kernels.call(K.exact.dynamics_row, D, 9, which)
    assert_agree(c, rows(K.exact.dynamics_row, D, m), "_dynamics_row", exact=(8,))
    assert_agree(c, rows(K.dynamics_row, D, m), "dynamics_row", exact=(8,))
    assert c[-2, 8] == (1.0 if which == 0 else 0.0) and (c[:-2, 8] == 0.0).all()
    a, f = D[:, 0], D[:, 1]
    E = np.column_stack([np.sin(a), np.cos(a), np.sin(f), np.cos(f), D[:, 2:4]])
    E = np.column_stack([E, rng.uniform(0.0, 3.0, len(E))])  # the handle's mass m_h

    def with_mh(func):
        return lambda sa, ca, s1, c1, ad, fd, mh, m: func(sa, ca, s1, c1, ad, fd, m, mh)

    ce = kernels.call(K.exact.eom_terms, E, 7, which)
    assert_agree(ce, rows(with_mh(K.exact.eom_terms), E, m), "_eom_terms")
    assert_agree(ce, rows(with_mh(K.eom_terms), E, m), "eom_terms")


@pytest.mark.parametrize("which", [0, 1])
def test_contact_row_and_tangent_force_agree(kernels, which):
    m = MODELS[which]
    rng = np.random.default_rng(90 + which)
    ang = angle_samples(PARAMS[which], 300, seed=90 + which)
    X = np.column_stack([ang[:, :2], rng.uniform(-60.0, 60.0, (300, 5))])
    c = kernels.call(K.exact.contact_row, X, 3, which)
    assert_agree(c, rows(K.exact.contact_row, X, m), "_contact_row")
    assert_agree(c, rows(K.contact_row, X, m), "contact_row")
    a, f = ang[:, 0], ang[:, 1]
    T = np.column_stack([np.sin(a), np.cos(a), np.sin(f), np.cos(f), X[:, 2:4], np.full(300, m.l3)])
    ct = kernels.call(K.inline.tangent_force, T, 3, which)
    assert_agree(ct, [K.inline.tangent_force(*r) for r in T], "_tangent_force")
    assert_agree(ct, [K.tangent_force(*map(float, r)) for r in T], "tangent_force")


def test_fourbar_derivatives_agree(kernels):
    m = MODELS[0]
    ang = angle_samples(NOMINAL, 300, seed=100)
    s1, c1 = np.sin(ang[:, 1]), np.cos(ang[:, 1])
    X = np.column_stack(
        [s1, c1, np.sin(ang[:, 2]), np.cos(ang[:, 2]), np.sin(ang[:, 3]), np.cos(ang[:, 3])]
    )
    X = np.column_stack([X, np.tile([m.L_G, m.l8, m.l9], (300, 1))])
    c = kernels.call(K.exact.fourbar_derivatives_sc, X, 4)
    assert_agree(c, [K.exact.fourbar_derivatives_sc(*r) for r in X], "_fourbar_derivatives_sc")
    assert_agree(c, [K.fourbar_derivatives_sc(*map(float, r)) for r in X], "python")


# ---------------------------------------------------------------------------------------------
# the subset's rules on small kernels of their own (Python semantics where C's differ)

WEIGHTS = (1.5, -2.0, 3.25)
LIMIT = 7


def toy_loops(n, x):
    """Loops, early exits, integer division and remainder with Python's signs."""
    acc = 0.0
    k = 0
    for i in range(n):
        if i % 3 == 0:
            continue
        acc += x * i
        k += (i - LIMIT) // 2 + (LIMIT - i) % 4
    for i in range(n, -n, -2):
        acc -= WEIGHTS[i % 3]
    j = 0
    while True:
        j += 1
        if j > n:
            break
        elif j == LIMIT:
            k -= 1
        else:
            pass
    return acc, k, j


def toy_scalars(a, b):
    """Swaps, conditional unpacking, chains, min/max, powers, casts, bits, library calls."""
    lo, hi = (a, b) if a < b else (b, a)
    lo, hi = hi, lo
    q = int(a * 3.0) // 3 - int(b) % 4
    e = a**3 - abs(b) ** 0 + max(a, b) - min(lo, hi) + (a - b) ** 2 + abs(q)
    flag = (a > 0.0) | ~(b > 0.0)
    t = 0.0 < a < 1.0 or not b > -1.0
    bits = (q & 6) | (q << 2) ^ ~q
    big = (1 << 40) + 100000 * (100000 + flag) - LIMIT**8  # (beyond C's int: in long)
    return e, q, flag, t, float(q) / 2, q / 4, hi - lo, math.atan2(a, b), np.hypot(a, b), bits + big


def toy_single(a, b):
    """One value: the caller uses it in an expression; int arguments type the parameter."""
    return a * b if a > b else np.nan


def toy_unused(a, b):
    return a


def toy_caller(x):
    y = toy_single(x, 2) + toy_single(3, x)
    k = 0.5  # (a double: the call's integer slot goes through a temporary)
    e, k, f, _, _, _, _, _, _, _ = toy_scalars(x, -x)
    return y + e + k, f, toy_unused(x, 1.0)


def toy_names(double, y0):
    """Names that are C's (keywords, <math.h>) or the translator's own."""
    long = double * 2.0
    char = long + y0
    ret0, unused_double, tmp0, uhp_toy_unused = char, 1.0, 2.0, 3.0
    return char + ret0 + unused_double + tmp0 + uhp_toy_unused + toy_unused(y0, 0.0), ret0


def toy_step(s, out, x):
    """A state array and an output array (the online estimator's shape)."""
    s[LIMIT - 7] += x
    s[1] = max(s[1], x)
    if not np.isfinite(x):
        return None
    for i in range(math.floor(s[2]), 2):  # (math.floor is an int, as in Python)
        out[i] = s[i] * 2.0 + math.copysign(1.0, x)


def test_toy_kernels_follow_python(tmp_path):
    entries = [toy_loops, toy_scalars, toy_caller, toy_names]
    source, program = c_file(entries, param_types={"n": "long"})
    kernels = Kernels(compile_c(source, tmp_path), program)
    assert "static double uhp_toy_single(double a, long b)" not in source  # (b: int and double)
    assert "static double uhp_toy_single(double a, double b)" in source
    rng = np.random.default_rng(110)
    ab = np.vstack([rng.uniform(-5.0, 5.0, (300, 2)), [[0.5, 0.5], [-0.0, 0.0], [2.0, -1.0]]])
    with np.errstate(invalid="ignore"):
        ref = [toy_scalars(*r) for r in ab]
        assert_agree(kernels.call(toy_scalars, ab, 10), ref, "toy_scalars", exact=(1, 2, 3, 9))
        ref = [toy_caller(r[0]) for r in ab]
        assert_agree(kernels.call(toy_caller, ab[:, :1], 3), ref, "toy_caller", exact=(1,))
    assert_agree(kernels.call(toy_names, ab, 2), [toy_names(*r) for r in ab], "toy_names")
    nx = np.column_stack([np.arange(-2, 40), rng.uniform(-1.0, 1.0, 42)])
    ref = [toy_loops(int(n), x) for n, x in nx]
    assert_agree(kernels.call(toy_loops, nx, 3), ref, "toy_loops", exact=(1, 2))


def test_the_types_follow_the_rules():
    source = c_functions([toy_scalars], param_types={})
    head = re.search(r"static void uhp_toy_scalars\((.*)\)", source).group(1)
    # e double, q long, flag and t bool (int), two doubles, ..., bits long
    assert head.endswith(
        "double *ret0, long *ret1, int *ret2, int *ret3, double *ret4, double *ret5, "
        "double *ret6, double *ret7, double *ret8, long *ret9"
    ), head
    assert "a * a * a" in source and "pow(" not in source
    assert "uhp_floordiv(" in source and "uhp_mod(" in source
    assert "(long)(a * 3.0)" in source and "!(b > 0.0)" in source and "~q" in source


# ---------------------------------------------------------------------------------------------
# names, clones, determinism, and what is refused


def test_clones_with_other_bindings_get_their_own_names_and_equal_clones_share_one(tmp_path):
    program = c_program(
        [K.exact.dynamics_row, K.simd.dynamics_row, K.exact.cable_at, K.simd.cable_at],
        param_types={**PARAM_TYPES, "j": "long"},
        structs=STRUCTS,
    )
    names = [program.c_name(f) for f in (K.exact.dynamics_row, K.simd.dynamics_row)]
    assert names == ["uhp_dynamics_row", "uhp_dynamics_row_2"]
    assert c_name(K.exact.dynamics_row) == names[0]
    assert "uhp_sin_series(" in program.source  # (the SIMD clone's sine is the series)
    # the SIMD cable differs only by its atan2, which is C's atan2 in both: one function
    assert program.c_name(K.exact.cable_at) == program.c_name(K.simd.cable_at) == "uhp_cable_at"
    assert program.source.count("static void uhp_cable(") == 1
    # NumPy's function (atan2 = np.arctan2) and its compiled clone are one C function too
    both = c_program([K.drive_row, K.exact.drive_row], param_types=PARAM_TYPES)
    assert both.c_name(K.drive_row) == both.c_name(K.exact.drive_row) == "uhp_drive_row"
    assert both.source.count("static void uhp_drive_row(") == 1
    source, program = c_file([K.exact.dynamics_row, K.simd.dynamics_row])
    kernels = Kernels(compile_c(source, tmp_path), program)
    D = dynamics_samples(NOMINAL, 200, seed=120)
    exact = kernels.call(K.exact.dynamics_row, D, 9)
    series = kernels.call(K.simd.dynamics_row, D, 9)
    inside = np.all(np.abs(D[:, :2]) <= K.TRIG_X_MAX, axis=1)  # the series' range
    assert inside.sum() > 100
    assert_agree(series[inside], exact[inside], "series sin/cos", exact=(8,))
    assert np.isnan(series[~inside & np.isfinite(D[:, 0]), 0]).all()


#: A namespace of kernels, a module object as ``uhp.model.kernels.exact`` is.
TOYS = types.ModuleType("toys")
TOYS.toy_single = toy_single
TOYS.toy_unused = toy_unused


def toy_by_attribute(x):
    return TOYS.toy_single(x, 2.0) + TOYS.toy_unused(x, 1.0), toy_unused(x, 0.0)


def test_a_kernel_reached_through_a_namespace_is_translated_where_it_is_called():
    program = c_program([toy_by_attribute], param_types={})
    assert [program.c_name(f) for f in (toy_single, toy_unused)] == [
        "uhp_toy_single",
        "uhp_toy_unused",
    ]
    assert program.source.count("static double uhp_toy_unused(") == 1  # (by name or not: one)
    # every function named, the callees first in the order the caller calls them
    order = re.findall(r"^static \w+ (\w*)\(", program.source, re.MULTILINE)
    assert order == ["uhp_toy_single", "uhp_toy_unused", "uhp_toy_by_attribute"]
    assert "uhp_toy_single(x, 2.0) + uhp_toy_unused(x, 1.0)" in program.source


def test_the_output_is_deterministic():
    """The same text in-process, twice, and in fresh interpreters with other hash seeds."""
    code = (
        "from uhp.model import kernels as K; from uhp.export.codegen import c_functions; "
        "import sys; sys.stdout.write(c_functions([K.solve_one, K.exact.drive_row, "
        "K.exact.pantograph_row, K.exact.dynamics_row], "
        "param_types={'m': 'const uhp_model *', 'max_iter': 'long'}))"
    )
    first = c_functions(
        [K.solve_one, K.exact.drive_row, K.exact.pantograph_row, K.exact.dynamics_row],
        param_types=PARAM_TYPES,
    )
    assert first == c_functions(
        [K.solve_one, K.exact.drive_row, K.exact.pantograph_row, K.exact.dynamics_row],
        param_types=PARAM_TYPES,
    )
    for seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
        )
        assert out.stdout == first


def bad_list(x):
    y = [x, x]
    return y[0]


def bad_keeps_tuple(x):
    r = toy_scalars(x, x)
    return r[0]


def bad_loop_variable(n):
    for i in range(n):  # noqa: B007
        pass
    return i


def bad_try(x):
    try:
        return 1.0 / x
    except ZeroDivisionError:
        return 0.0


def bad_and_of_doubles(x, y):
    return x and y


@pytest.mark.parametrize(
    ("func", "line", "what"),
    [
        (bad_list, 1, "List"),
        (bad_keeps_tuple, 1, "keeping a returned tuple"),
        (bad_loop_variable, 3, "loop variable i"),
        (bad_try, 1, "Try"),
        (bad_and_of_doubles, 1, "and/or of non-booleans"),
    ],
)
def test_a_construct_outside_the_subset_is_refused_with_function_and_line(func, line, what):
    with pytest.raises(CodegenError) as err:
        c_functions([func], param_types={"n": "long"})
    first = inspect.getsourcelines(func)[1]
    message = str(err.value)
    assert func.__qualname__ in message and f"test_codegen.py:{first + line}" in message, message
    assert what in message and "outside the C subset" in message, message


def test_struct_and_initialiser_round_trip_the_model(tmp_path):
    """Every field of the model read back from the C initialiser, by name, bit for bit."""
    m = MODELS[0]
    fields = []
    for name in Model._fields:
        value = getattr(m, name)
        fields += (
            [f"M.{name}[{i}]" for i in range(len(value))]
            if isinstance(value, tuple)
            else [f"M.{name}"]
        )
    source = "\n".join(
        [
            "#include <math.h>",
            c_struct(Model, "uhp_model") if False else c_struct(m, "uhp_model"),
            f"static const uhp_model M = {c_initialiser(m)};",
            "void dump(double *out)\n{",
            *[f"    out[{i}] = {f};" for i, f in enumerate(fields)],
            "}",
        ]
    )
    lib = compile_c(source, tmp_path)
    out = np.zeros(len(fields))
    lib.dump(out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    flat = [v for name in Model._fields for v in np.atleast_1d(getattr(m, name))]
    assert out.tolist() == flat
    with pytest.raises(CodegenError, match="I_E"):
        c_struct(Model, "uhp_model")  # (a tuple[float, ...] field needs a value for its length)


def test_array_parameters_are_read_and_written_in_place(tmp_path):
    source = c_functions([toy_step], param_types={"s": "double *", "out": "double *"})
    assert "static void uhp_toy_step(double *s, double *out, double x)" in source
    wrapped = (
        "#include <math.h>\n" + source + "void step(double *s, double *out, double x)\n"
        "{\n    uhp_toy_step(s, out, x);\n}\n"
    )
    lib = compile_c(wrapped, tmp_path)
    lib.step.argtypes = [ctypes.POINTER(ctypes.c_double)] * 2 + [ctypes.c_double]
    s, out = np.array([1.0, -3.0, 0.0]), np.zeros(2)
    s_py, out_py = s.copy(), out.copy()
    dp = ctypes.POINTER(ctypes.c_double)
    for x in (0.5, -4.0, np.nan, 2.0):
        lib.step(s.ctypes.data_as(dp), out.ctypes.data_as(dp), x)
        toy_step(s_py, out_py, x)
        np.testing.assert_array_equal(s, s_py)
        np.testing.assert_array_equal(out, out_py)
    with pytest.raises(CodegenError, match="storing into s"):
        c_functions([toy_step], param_types={"s": "const double *", "out": "double *"})
