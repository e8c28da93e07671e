"""Elementwise formulas shared by the NumPy API and the compiled (Numba) kernels.

Each formula is written once, as plain arithmetic on NumPy-compatible values: called with
arrays it broadcasts (the public API in :mod:`uhp.model.drive` and :mod:`uhp.model.pantograph`), and
compiled with :func:`numba.njit` it serves the per-sample loops below, which NumPy cannot make
fast enough (an iterative solve with per-sample convergence).  No formula is duplicated.

The formulas call :func:`atan2` (and each other) by name.  For NumPy, ``atan2`` is
:func:`numpy.arctan2`.  Their compiled variants are built from one table, :data:`VARIANTS`
(:func:`compile_variants`), and reached by kind and formula name, ``exact.cable_at``,
``inline.cable_at``, ``simd.cable_at``:

* :data:`exact`: ``atan2`` is :func:`atan2_fast`, exact to rounding, four times cheaper than
  the library for the small angles that dominate here (wraps, tilts); a compiled function that
  its callers call (compiled once, which keeps the estimators' compile short);
* :data:`inline`: the same arithmetic inlined where it is called: for the twin's right-hand side
  (:mod:`uhp.twin.physics`), which calls a dozen formulas per evaluation and would otherwise
  copy the model (passed by value) into each call;
* :data:`simd`: ``atan2``, ``sin`` and ``cos`` are the branch-free series
  (:func:`atan2_series`, :func:`sin_series`, :func:`cos_series`), inlined, so that LLVM
  vectorises the loops over samples; they return NaN outside their range, and every row whose
  fast result is not finite and unflagged is recomputed by the exact path.

A variant calls the variants of its own kind of the formulas it calls (an exact formula one
that only has an inline variant inlines it), unless :data:`VARIANTS` names another kind.

Every constant comes from the model ``m`` (:class:`uhp.model.Model`, a NamedTuple that Numba
passes by value and reads by field name): the cable table, the Pantograph's lengths and the
body constants are data there, never literals here.  The flag bits are
:class:`uhp.model.flags.Flag`'s, as plain ints (:data:`NON_FINITE_INPUT`, ...).
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from . import flags
from .constants import CABLE_AXIS
from .flags import Flag

MAX_ITER = 30
SOLVE_TOL = 1e-14  # m: predicted position error after the last Newton step, see solve_one
# The flag bits of uhp.model.flags.Flag as module-level ints: a compiled kernel reads an int
# global as a constant, but types an IntFlag member as an enum, which has no bitwise operators
# and does not mix with ints; and the C translator (uhp.export.codegen) inlines ints only.
NON_FINITE_INPUT = int(Flag.NON_FINITE_INPUT)
SPRING_OVER_RANGE = int(Flag.SPRING_OVER_RANGE)
OUTSIDE_WORKSPACE = int(Flag.OUTSIDE_WORKSPACE)
NOT_CONVERGED = int(Flag.NOT_CONVERGED)
SLACK_CABLE = int(Flag.SLACK_CABLE)
INVALIDATING = int(flags.INVALIDATING)


atan2 = np.arctan2

# Taylor coefficients of atan(t) = t Σ (-1)^k t^(2k) / (2k + 1), k = 0..15.  For |t| <= 0.3
# (17 degrees, beyond every small angle of the nominal workspace: the largest is phi2 at 15
# degrees) the first omitted term is t^33 / 33 < 2e-19, far below half an ulp of atan(t): the
# series is exact to rounding there.
_ATAN_COEF = tuple((-1.0) ** k / (2 * k + 1) for k in range(16))
ATAN_T_MAX = 0.3


@numba.njit(cache=True, inline="always", error_model="numpy")
def _atan_series(t):
    """``atan(t)`` for ``|t| <= 0.3`` by the series in ``u = t²``, in Estrin's scheme.

    Pairs, then pairs of pairs with ``u²``, ``u⁴``, ``u⁸``: four levels of independent
    multiply-adds instead of Horner's chain of fifteen, so one sample (the twin's cables, the
    scalar fallback, the online step) waits a quarter as long; in a SIMD loop it costs a few
    multiplies more.
    """
    c = _ATAN_COEF
    u = t * t
    u2 = u * u
    u4 = u2 * u2
    q0 = (c[0] + c[1] * u) + (c[2] + c[3] * u) * u2
    q1 = (c[4] + c[5] * u) + (c[6] + c[7] * u) * u2
    q2 = (c[8] + c[9] * u) + (c[10] + c[11] * u) * u2
    q3 = (c[12] + c[13] * u) + (c[14] + c[15] * u) * u2
    return t * ((q0 + q1 * u4) + (q2 + q3 * u4) * (u4 * u4))


@numba.njit(cache=True, error_model="numpy")
def atan2_fast(y, x):
    """``atan2(y, x)``: :func:`_atan_series` for ``x > 0, |y| <= 0.3 x``, else the library's."""
    if x > 0.0 and abs(y) <= ATAN_T_MAX * x:
        return _atan_series(y / x)
    return np.arctan2(y, x)


@numba.njit(cache=True, inline="always", error_model="numpy")
def atan2_series(y, x):
    """Branch-free ``atan2`` for ``x > 0, |y| <= 0.3 x``; NaN elsewhere (caller falls back)."""
    ok = x > 0.0 and abs(y) <= ATAN_T_MAX * x
    a = _atan_series(y / x)
    return a if ok else np.nan


sin = np.sin
cos = np.cos

# Taylor series of sin and cos for |x| <= 1/2 (29 degrees, beyond any angle of the workspace):
# the first omitted terms, x^17/17! and x^18/18!, are below 1e-20.
_SIN_COEF = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(8))
_COS_COEF = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(9))
TRIG_X_MAX = 0.5


@numba.njit(cache=True, inline="always", error_model="numpy")
def sin_series(x):
    """Branch-free ``sin`` for ``|x| <= 1/2``; NaN elsewhere (the caller falls back)."""
    x2 = x * x
    c = _SIN_COEF
    acc = c[7]
    acc = acc * x2 + c[6]
    acc = acc * x2 + c[5]
    acc = acc * x2 + c[4]
    acc = acc * x2 + c[3]
    acc = acc * x2 + c[2]
    acc = acc * x2 + c[1]
    acc = acc * x2 + c[0]
    return x * acc if abs(x) <= TRIG_X_MAX else np.nan


@numba.njit(cache=True, inline="always", error_model="numpy")
def cos_series(x):
    """Branch-free ``cos`` for ``|x| <= 1/2``; NaN elsewhere (the caller falls back)."""
    x2 = x * x
    c = _COS_COEF
    acc = c[8]
    acc = acc * x2 + c[7]
    acc = acc * x2 + c[6]
    acc = acc * x2 + c[5]
    acc = acc * x2 + c[4]
    acc = acc * x2 + c[3]
    acc = acc * x2 + c[2]
    acc = acc * x2 + c[1]
    acc = acc * x2 + c[0]
    return acc if abs(x) <= TRIG_X_MAX else np.nan


# ---------------------------------------------------------------------------------------------
# The compiled variants (module docstring): their kinds, and how a table of formulas becomes them

EXACT, INLINE, SIMD = "exact", "inline", "simd"
#: The kinds of compiled variant, in the order of :class:`Compiled`'s fields.
KINDS = (EXACT, INLINE, SIMD)
# The callee a variant of each kind calls: the first of these kinds that the callee has.
_CALLEE_KINDS = {EXACT: (EXACT, INLINE), INLINE: (INLINE, EXACT), SIMD: (SIMD,)}
# What each kind binds the formulas' library names to.
_LIBRARY = {
    EXACT: {"atan2": atan2_fast},
    INLINE: {"atan2": atan2_fast},
    SIMD: {"atan2": atan2_series, "sin": sin_series, "cos": cos_series},
}
# The NumPy error model everywhere (no zero-division branches, which would stop vectorisation);
# the inline and SIMD kinds are inlined where they are called.
_JIT = {
    EXACT: numba.njit(cache=True, error_model="numpy"),
    INLINE: numba.njit(cache=True, inline="always", error_model="numpy"),
    SIMD: numba.njit(cache=True, inline="always", error_model="numpy"),
}


class Variants(types.ModuleType):
    """The compiled variants of one kind (:data:`KINDS`), by formula name: ``simd.drive_row``.

    A module object, so that a compiled caller resolves ``simd.drive_row`` when it is compiled
    (Numba reads a module's attributes as constants, and inlines an ``inline="always"`` callee
    reached through one) and the C translator (:mod:`uhp.export.codegen`) follows it as it
    follows ``np.sqrt``.  :func:`compile_variants` fills it; nothing else writes to it.
    """

    def __init__(self, name: str, kind: str):
        super().__init__(name, f"The {kind} compiled variants of {name.rpartition('.')[0]}.")
        self.kind = kind

    def of(self, formula: Callable) -> Any:
        """The variant of ``formula`` (a plain function) here, or None."""
        found = vars(self).get(formula.__name__)
        py = getattr(found, "py_func", None)
        return found if py is not None and py.__code__ is formula.__code__ else None


class Compiled(NamedTuple):
    """The variants of a table by kind (:func:`compile_variants`)."""

    exact: Variants
    inline: Variants
    simd: Variants


def compile_variants(
    table: Mapping[Callable, Any], module: str, using: Sequence[Variants] = ()
) -> Compiled:
    """Numba-compiled variants of formulas, built from one table (module docstring).

    Each variant is a copy of the formula (its code, once) whose global names are rebound in a
    copy of its globals: ``atan2`` (and for SIMD ``sin``, ``cos``) to the kind's, and each
    formula it calls to that formula's variant of the same kind (:data:`_CALLEE_KINDS`).  Its
    ``__qualname__`` is the formula's with ``_inline`` or ``_simd`` appended (Numba's cache is
    keyed on it).

    Parameters
    ----------
    table : mapping
        For each formula (a plain function), the kinds to build: a tuple of :data:`KINDS`, or a
        mapping from kind to ``{global name: kind}`` naming the callees that take another kind
        than the caller's (the online chain's fast rows).
    module : str
        The module whose formulas these are: the namespaces are ``module.exact``, ...
    using : sequence of Variants
        Other tables' variants, for formulas of other modules that these formulas call.

    Returns
    -------
    Compiled

    Raises
    ------
    ValueError
        A formula calls a function that has no compiled variant of a kind it can call.
    """
    out = Compiled(*(Variants(f"{module}.{kind}", kind) for kind in KINDS))

    def kinds_of(f: Callable) -> tuple[str, ...]:
        if f in table:
            return tuple(table[f])
        return tuple(ns.kind for ns in using if ns.of(f) is not None)

    def build(f: Callable, kind: str) -> Any:
        space = getattr(out, kind)
        done = space.of(f)
        if done is not None:
            return done
        spec = table[f]
        calls = spec.get(kind, {}) if isinstance(spec, Mapping) else {}
        g = {**f.__globals__, **_LIBRARY[kind]}
        for name in f.__code__.co_names:
            callee = g.get(name)
            if not isinstance(callee, types.FunctionType):
                continue  # (a library function, a compiled kernel, a constant, an attribute)
            has = kinds_of(callee)
            want = calls.get(name) or next((k for k in _CALLEE_KINDS[kind] if k in has), None)
            if want not in has:
                raise ValueError(
                    f"the {kind} variant of {f.__qualname__} calls {callee.__qualname__}, "
                    f"which has no {want or ' or '.join(_CALLEE_KINDS[kind])} variant"
                )
            if callee in table:
                g[name] = build(callee, want)
            else:
                g[name] = next(ns.of(callee) for ns in using if ns.kind == want and ns.of(callee))
        clone = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__)
        clone.__qualname__ = f.__qualname__ + ("" if kind == EXACT else f"_{kind}")
        compiled = _JIT[kind](clone)
        setattr(space, f.__name__, compiled)
        return compiled

    for f, spec in table.items():
        for kind in spec:
            build(f, kind)
    return out


def cable(s, z, u, s_c, r, sigma):
    """Geometry of one cable in its pulley plane (spec §2: tangent point, span, wrap).

    In-plane coordinate ``s``, height ``z``, out-of-plane coordinate ``u`` of ``P_Tr``; pulley
    centre ``(s_c, -r)``, radius ``r``, side ``sigma``.  With ``d = (s - s_c, z + r)``,
    ``D = |d|``, ``psi = atan2(d_s, d_z)``, ``gamma = acos(r / D)``, the upper tangent is at
    ``theta = psi - sigma gamma``; its sine and cosine follow from the angle-difference
    identities, so only the wrap angle costs an ``atan2``.

    Returns
    -------
    L : span length ``|l_i|`` (Eq 2, 11)
    wrap : wrap angle ``vartheta = sigma theta`` [rad]
    ts, tz : tangent point ``(s, z)`` (Eqs 4, 6-8, 12-14, 16 corrected)
    gs, gz, gu : gradient of ``L + r·wrap`` with respect to ``(s, z, u)`` of ``P_Tr``
    """
    ds = s - s_c
    dz = z + r
    inv_D2 = 1.0 / (ds * ds + dz * dz)
    rho = np.sqrt(ds * ds + dz * dz - r * r)  # in-plane tangent length
    L = np.sqrt(rho * rho + u * u)
    ct = (dz * r + sigma * ds * rho) * inv_D2  # cos(theta)
    st = (ds * r - sigma * dz * rho) * inv_D2  # sin(theta)
    wrap = sigma * atan2(st, ct)
    ts = s_c + r * st
    tz = r * ct - r
    # d L/d d = d/L; d(r·wrap)/d d = sigma r (d_z, -d_s)/D² - r² d/(D² rho)
    a = 1.0 / L - r * r * inv_D2 / rho
    gs = ds * a + sigma * r * dz * inv_D2
    gz = dz * a - sigma * r * ds * inv_D2
    gu = u / L
    return L, wrap, ts, tz, gs, gz, gu


def cable_at(j, x, y, z, m):
    """:func:`cable` for cable ``j`` (0..3 = A..D) of model ``m`` at ``P_Tr = (x, y, z)``.

    The cable's pulley plane is :data:`uhp.model.CABLE_AXIS` (``s = x, u = y`` for A and C,
    ``s = y, u = x`` for B and D); its centre, radius and side are the model's cable table.
    """
    s, u = (x, y) if CABLE_AXIS[j] == 0 else (y, x)  # (one call: it is inlined)
    return cable(s, z, u, m.cable_s_c[j], m.cable_r[j], m.cable_sigma[j])


def elongation(j, L, wrap, q1, q2, m):
    """Spring elongation of cable ``j``, ``n = |l| + r vartheta + s_m r_p1 q_m - L0`` [m].

    Eqs 3 and 15 as corrected in spec §2; ``L``, ``wrap`` from :func:`cable_at`; the drum is
    ``q1`` for A and C, ``q2`` for B and D (:data:`uhp.model.CABLE_AXIS`).
    """
    q = q1 if CABLE_AXIS[j] == 0 else q2
    # the geometric part first: it cancels against L0 exactly, so the drum's term keeps its digits
    return (L + m.cable_r[j] * wrap - m.cable_L0[j]) + m.cable_s_m[j] * m.r_p1 * q


def tension(j, n, m):
    """Cable tension ``T = T0 + k_j n`` [N] (linear; the twin clips it at 0, spec §1)."""
    return m.T0 + m.k_S[j] * n


def to_world(j, vs, vz, vu):
    """World ``(x, y, z)`` of a vector given in cable ``j``'s plane coordinates ``(s, z, u)``."""
    if CABLE_AXIS[j] == 0:
        return vs, vu, vz
    return vu, vs, vz


def newton_step(x, y, q1, q2, nA, nB, m):
    """One Newton step of the forward drive solve (Eqs 5-9), from the iterate ``(x, y)``.

    Residuals ``n_A(P_Tr, q_m) - n_SA`` and ``n_B(P_Tr, q_m) - n_SB`` with
    ``z = l3 - sqrt(l3² - x² - y²)`` (Eq 9), and the analytic Jacobian through the chain rule
    ``dz/dx = x/h``, ``dz/dy = y/h``.  Returns the step ``(dx, dy)`` to subtract.
    """
    l3 = m.l3
    h = np.sqrt(l3 * l3 - x * x - y * y)
    z = l3 - h
    LA, wA, _, _, gsA, gzA, guA = cable_at(0, x, y, z, m)
    LB, wB, _, _, gsB, gzB, guB = cable_at(1, x, y, z, m)
    fA = elongation(0, LA, wA, q1, q2, m) - nA
    fB = elongation(1, LB, wB, q1, q2, m) - nB
    # d n / d(x, y) through z(x, y); cable A's s is x, cable B's s is y
    J11 = gsA + gzA * x / h
    J12 = guA + gzA * y / h
    J21 = guB + gzB * x / h
    J22 = gsB + gzB * y / h
    det = J11 * J22 - J12 * J21
    return (J22 * fA - J12 * fB) / det, (J11 * fB - J21 * fA) / det


def initial_guess(q1, q2, nA, nB, m):
    """Linear guess of spec §2 with the second-order span correction of the other axis."""
    r1 = m.r_p1
    x0 = nA - r1 * q1
    y0 = r1 * q2 - nB
    return x0 - 0.5 * y0 * y0 / m.l1, y0 + 0.5 * x0 * x0 / m.l1


@numba.njit(cache=True, error_model="numpy")
def solve_one(q1, q2, nA, nB, m, tol, max_iter):
    """Newton solve of ``n_A = n_SA``, ``n_B = n_SB`` on the sphere (Eqs 5-9) for one sample.

    Returns ``(x, y, z, flag, iterations)``.  Newton converges quadratically: after a full
    step ``s_k`` the error is about ``C s_k²``, and ``C ≈ s_k / s_(k-1)²`` is measured from the
    last two steps (about 3 1/m for the nominal robot).  The solve stops when four times that
    prediction is below ``tol``, so it needs no extra iteration just to see a tiny step; in the
    nominal workspace that is two iterations for most samples and three for the rest.
    """
    if not (np.isfinite(q1) and np.isfinite(q2) and np.isfinite(nA) and np.isfinite(nB)):
        return np.nan, np.nan, np.nan, NON_FINITE_INPUT, 0
    l3 = m.l3
    l3sq = l3 * l3
    x, y = inline.initial_guess(q1, q2, nA, nB, m)
    rr0 = x * x + y * y
    if rr0 >= 0.25 * l3sq:  # keep the guess well inside the sphere
        sc = 0.5 * l3 / np.sqrt(rr0)
        x *= sc
        y *= sc
    it = 0
    s_prev = np.inf
    while it < max_iter:
        it += 1
        dx, dy = exact.newton_step(x, y, q1, q2, nA, nB, m)
        if not (np.isfinite(dx) and np.isfinite(dy)):
            break
        lam = 1.0
        while (x - lam * dx) ** 2 + (y - lam * dy) ** 2 >= l3sq and lam > 1e-12:
            lam *= 0.5
        x -= lam * dx
        y -= lam * dy
        step = abs(dx) + abs(dy)
        if lam == 1.0:
            # (s_prev is infinite after the first or a damped step: no estimate of C yet)
            predicted = 4.0 * step**3 / (s_prev * s_prev) if s_prev < 1.0 else np.inf
            if step <= tol or (step < 1e-6 and predicted <= tol):
                return x, y, l3 - np.sqrt(l3sq - x * x - y * y), 0, it
            s_prev = step
        else:
            s_prev = np.inf
    # Pressed against the sphere's rim: the data ask for a pose off the sphere.
    flag = OUTSIDE_WORKSPACE if x * x + y * y > 0.99 * l3sq else NOT_CONVERGED
    return np.nan, np.nan, np.nan, flag, it


_FAST_STEPS = 3  # Newton steps of the SIMD pass (two reach 1e-11 m, the third rounding)


def solve_fast_sample(q1, q2, nA, nB, m, tol):
    """The fast forward solve of one sample: three undamped Newton steps (SIMD variant).

    Returns ``(x, y, z, ok)``; ``ok`` where the convergence test of :func:`solve_one`
    accepts the third step; the others (non-finite, off the sphere, slow) go to the scalar
    solve.
    """
    l3 = m.l3
    x, y = initial_guess(q1, q2, nA, nB, m)
    dx, dy = newton_step(x, y, q1, q2, nA, nB, m)
    x -= dx
    y -= dy
    dx, dy = newton_step(x, y, q1, q2, nA, nB, m)
    x -= dx
    y -= dy
    s2 = abs(dx) + abs(dy)
    dx, dy = newton_step(x, y, q1, q2, nA, nB, m)
    x -= dx
    y -= dy
    s3 = abs(dx) + abs(dy)
    z = l3 - np.sqrt(l3 * l3 - x * x - y * y)
    conv = (s3 <= tol) | ((s3 < 1e-6) & (s2 < 1.0) & (4.0 * s3 * s3 * s3 <= tol * s2 * s2))
    return x, y, z, conv & np.isfinite(z)


@numba.njit(cache=True, error_model="numpy")
def _solve_fast(q1, q2, nA, nB, m, tol, X, Y, Z, ok):
    """SIMD pass of the forward solve (:func:`solve_fast_sample` for every sample)."""
    for i in range(q1.shape[0]):
        X[i], Y[i], Z[i], ok[i] = simd.solve_fast_sample(q1[i], q2[i], nA[i], nB[i], m, tol)


@numba.njit(cache=True, error_model="numpy")
def solve_drive(q1, q2, nA, nB, m, tol, max_iter):
    """Forward solve over arrays: the SIMD pass, then :func:`solve_one` where it declines."""
    N = q1.shape[0]
    X = np.empty(N)
    Y = np.empty(N)
    Z = np.empty(N)
    ok = np.empty(N, dtype=np.bool_)
    _solve_fast(q1, q2, nA, nB, m, tol, X, Y, Z, ok)
    if max_iter < _FAST_STEPS:  # the caller allows fewer steps than the fast pass takes
        ok[:] = False
    P = np.empty((N, 3))
    flags = np.zeros(N, dtype=np.int64)
    its = np.full(N, _FAST_STEPS, dtype=np.int64)
    for k in range(N):
        if not ok[k]:
            X[k], Y[k], Z[k], flags[k], its[k] = solve_one(
                q1[k], q2[k], nA[k], nB[k], m, tol, max_iter
            )
        P[k, 0] = X[k]
        P[k, 1] = Y[k]
        P[k, 2] = Z[k]
    return P, flags, its


def fourbar(phi1, L_G, l8, l9, l10):
    """In-plane four-bar of :func:`fourbar_sc` at the actuated-bar angle ``phi1``."""
    return fourbar_sc(np.sin(phi1), np.cos(phi1), L_G, l8, l9, l10)


def fourbar_sc(s1, c1, L_G, l8, l9, l10):
    """In-plane four-bar (spec §3, Eqs 30-33, 36-37 corrected), from ``sin phi1, cos phi1``.

    ``P_G = L_G (sin phi1, cos phi1)`` and ``P_I = (l10, 0)`` in plane coordinates ``(y, w)``;
    ``P_H`` is the intersection of ``|H - G| = l8`` and ``|H - I| = l9`` on the side of the line
    ``G -> I`` away from ``P_E``.  With ``u = (I - G)/|I - G|`` the side of ``P_E`` is
    ``cross(u, E - G) = -l10 w_G / |I - G| < 0`` for every ``|phi1| < pi/2``, so the far branch
    is always ``H = G + a u + h (-u_w, u_y)``.  ``h`` is NaN where the four-bar cannot close.

    ``phi3`` is Eq 37, ``atan((w_G - w_H)/(y_G - y_H))``, written as ``atan2(w_H - w_G, y_H -
    y_G)``: the same angle while ``y_H > y_G`` (the transverse bar points towards ``+y`` from
    ``P_G``, as it does in ARM mode), and continuous beyond.

    Returns
    -------
    yG, wG, yH, wH, phi2, phi3, h2
        ``h2 = h²`` is positive exactly where the four-bar closes.
    """
    yG = L_G * s1
    wG = L_G * c1
    dy = l10 - yG
    dw = -wG
    d2 = dy * dy + dw * dw
    d = np.sqrt(d2)
    a = (l8 * l8 - l9 * l9 + d2) / (2.0 * d)
    h2 = l8 * l8 - a * a
    h = np.sqrt(h2)
    uy = dy / d
    uw = dw / d
    yH = yG + a * uy - h * uw
    wH = wG + a * uw + h * uy
    phi2 = atan2(yH - l10, wH)  # Eq 36 with -l10 (erratum 11)
    phi3 = atan2(wH - wG, yH - yG)  # Eq 37
    return yG, wG, yH, wH, phi2, phi3, h2


def fourbar_solve_sc(sn2, cs2, sn3, cs3, b0, b1, l8, l9):
    """``(phi2^(k), phi3^(k))`` from the k-th derivative of the loop closure, ``A u + b = 0``.

    Closure ``L_G (sin phi1, cos phi1) + l8 (cos phi3, sin phi3) = (l10, 0) + l9 (sin phi2,
    cos phi2)``; every order has the same matrix ``A = [[-l9 cos phi2, -l8 sin phi3],
    [l9 sin phi2, l8 cos phi3]]``, ``det A = -l8 l9 cos(phi2 + phi3)``, singular where the
    bars ``P_I P_H`` and ``P_H P_G`` are aligned (the closure limit).  From the sines and
    cosines of ``phi2``, ``phi3``.
    """
    c23 = cs2 * cs3 - sn2 * sn3
    return (cs3 * b0 + sn3 * b1) / (l9 * c23), -(sn2 * b0 + cs2 * b1) / (l8 * c23)


def fourbar_derivatives_sc(s1, c1, sn2, cs2, sn3, cs3, L_G, l8, l9):
    """``phi2'``, ``phi3'``, ``phi2''``, ``phi3''`` (d/dphi1) from the sines and cosines.

    First order ``b = L_G (cos phi1, -sin phi1)``: ``phi2' = L_G cos(phi1 + phi3) / (l9
    cos(phi2 + phi3))``, ``phi3' = L_G sin(phi1 - phi2) / (l8 cos(phi2 + phi3))``; second order
    ``b = L_G (-sin phi1, -cos phi1) - l8 phi3'² (cos phi3, sin phi3) + l9 phi2'² (sin phi2,
    cos phi2)`` (:func:`fourbar_solve_sc`).
    """
    p2, p3 = fourbar_solve_sc(sn2, cs2, sn3, cs3, L_G * c1, -L_G * s1, l8, l9)
    b0 = -L_G * s1 - l8 * p3 * p3 * cs3 + l9 * p2 * p2 * sn2
    b1 = -L_G * c1 - l8 * p3 * p3 * sn3 + l9 * p2 * p2 * cs2
    pp2, pp3 = fourbar_solve_sc(sn2, cs2, sn3, cs3, b0, b1, l8, l9)
    return p2, p3, pp2, pp3


def fourbar_rates(phi1, phi2, phi3, L_G, l8, l9):
    """``dphi2/dphi1`` and ``dphi3/dphi1`` at the angles (:func:`fourbar_derivatives_sc`)."""
    s1, c1 = np.sin(phi1), np.cos(phi1)
    sn2, cs2, sn3, cs3 = np.sin(phi2), np.cos(phi2), np.sin(phi3), np.cos(phi3)
    return fourbar_solve_sc(sn2, cs2, sn3, cs3, L_G * c1, -L_G * s1, l8, l9)


N_OUT = 26  # rows of kinematic_chain's output block: 11 drive, 12 Pantograph, 3 of P_Tr
#: Where each estimate sits in :func:`kinematic_chain`'s output block: ``(first, last + 1)`` rows
#: (the drive's and the Pantograph's rows in the order :func:`drive_row` and
#: :func:`pantograph_row` return them, then ``tau_S`` and ``P_Tr``).
CHAIN_ROWS = {
    "n_S": (0, 4), "T": (4, 8), "F_Tr": (8, 11),
    "alpha": (11, 12), "phi1": (12, 13), "phi2": (13, 14), "phi3": (14, 15),
    "P_H": (15, 18), "P_Cn": (18, 21), "tau_S": (21, 23), "P_Tr": (23, 26),
}  # fmt: skip
#: The same for :func:`inverse_dynamics_batch`'s block.
INVERSE_ROWS = {"M": (0, 2), "C_qd": (2, 4), "G": (4, 6), "Q": (6, 8), "F_Cn": (8, 11)}


def spring_torques(TA, TB, TC, TD, m):
    """Spring torques on the drums ``tau_S1 = r_p1 (T_A - T_C)``, ``tau_S2 = r_p1 (T_B - T_D)``.

    Eqs 20-23 as corrected in spec §2 (errata 5-6), ``+∂U_s/∂q_m`` with the motor signs of the
    cable table (A and C wind on drum 1, B and D on drum 2) [N·m].
    """
    r = m.r_p1
    return r * (TA - TC), r * (TB - TD)


def contact_point(x, y, z, m):
    """Handle ``P_Cn = -c P_Tr + (0, 0, l3 + L_C)`` [m] (Eqs 28-29) from ``P_Tr = (x, y, z)``."""
    c = m.c
    return -c * x, -c * y, m.l3 + m.L_C - c * z


def P_Tr_at(sa, ca, s1, c1, l3):
    """``P_Tr = P_E - l3 (cos phi1 sin alpha, sin phi1, cos phi1 cos alpha)`` [m] (spec §3)."""
    return -l3 * c1 * sa, -l3 * s1, l3 - l3 * c1 * ca


def drive_row(x, y, z, q1, q2, m):
    """Drive estimates at a solved ``P_Tr = (x, y, z)`` for drum angles ``(q1, q2)``.

    Four cables of model ``m`` (spec §2, Eqs 3, 15 corrected), tensions ``T0 + k n``, the
    gradient-form ``F_Tr = -Σ T_i ∂n_i/∂P_Tr`` (the force of the springs' energy, whose other
    gradient is ``tau_S``: the drive's power balances; docs/model.md, "Span or gradient form"),
    and the row's flag bits (spring over range, slack cable) as a float, which keeps the result
    a homogeneous tuple.
    """
    LA, wA, _, _, gsA, gzA, guA = cable_at(0, x, y, z, m)
    LB, wB, _, _, gsB, gzB, guB = cable_at(1, x, y, z, m)
    LC, wC, _, _, gsC, gzC, guC = cable_at(2, x, y, z, m)
    LD, wD, _, _, gsD, gzD, guD = cable_at(3, x, y, z, m)
    nA = elongation(0, LA, wA, q1, q2, m)
    nB = elongation(1, LB, wB, q1, q2, m)
    nC = elongation(2, LC, wC, q1, q2, m)
    nD = elongation(3, LD, wD, q1, q2, m)
    TA, TB, TC, TD = tension(0, nA, m), tension(1, nB, m), tension(2, nC, m), tension(3, nD, m)
    # ∂n_i/∂P_Tr in the world (the wrap's part keeps the arc in the pulley plane)
    xA, yA, zA = to_world(0, gsA, gzA, guA)
    xB, yB, zB = to_world(1, gsB, gzB, guB)
    xC, yC, zC = to_world(2, gsC, gzC, guC)
    xD, yD, zD = to_world(3, gsD, gzD, guD)
    Fx = -(TA * xA + TB * xB + TC * xC + TD * xD)
    Fy = -(TA * yA + TB * yB + TC * yC + TD * yD)
    Fz = -(TA * zA + TB * zB + TC * zC + TD * zD)
    n_max = m.n_max
    over = (abs(nA) > n_max) | (abs(nB) > n_max) | (abs(nC) > n_max) | (abs(nD) > n_max)
    slack = (TA <= 0.0) | (TB <= 0.0) | (TC <= 0.0) | (TD <= 0.0)
    bits = float(SPRING_OVER_RANGE * over | SLACK_CABLE * slack)
    return nA, nB, nC, nD, TA, TB, TC, TD, Fx, Fy, Fz, bits


def pantograph_row(x, y, z, m):
    """Pantograph estimates at ``P_Tr = (x, y, z)``.

    ``alpha``, ``phi1`` (Eqs 34-35, from the bar direction, so that their sines and cosines need
    no trigonometry), the four-bar and ``P_H`` (Eqs 30-38), ``P_Cn`` (Eq 29), and the flag bit
    ``OUTSIDE_WORKSPACE`` (beyond the disc, or no closure) as a float.
    """
    l3, L_G, l8, l9, l10, r_max = m.l3, m.L_G, m.l8, m.l9, m.l10, m.r_Tr_max
    rho = np.sqrt(x * x + (l3 - z) * (l3 - z))
    alpha = atan2(-x, l3 - z)
    phi1 = atan2(-y, rho)
    _, _, yH, wH, phi2, phi3, h2 = fourbar_sc(-y / l3, rho / l3, L_G, l8, l9, l10)
    Cx, Cy, Cz = contact_point(x, y, z, m)
    outside = (x * x + y * y > (r_max * (1.0 + 1e-12)) ** 2) | ~(h2 > 0.0)
    return (
        alpha, phi1, phi2, phi3, -wH * x / rho, yH, l3 + wH * (l3 - z) / rho,
        Cx, Cy, Cz, float(OUTSIDE_WORKSPACE * outside),
    )  # fmt: skip


# The SIMD passes take each output row as its own argument: LLVM vectorises a loop only while
# it can check the arrays for overlap cheaply, which holds up to about a dozen of them, so the
# chain is split into a drive pass (12 outputs), a Pantograph pass (11) and the torques (2).


@numba.njit(cache=True, error_model="numpy")
def _drive_pass(q1, q2, X, Y, Z, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, bits, m):
    for i in range(q1.shape[0]):
        r = simd.drive_row(X[i], Y[i], Z[i], q1[i], q2[i], m)
        o0[i], o1[i], o2[i], o3[i], o4[i], o5[i] = r[0], r[1], r[2], r[3], r[4], r[5]
        o6[i], o7[i], o8[i], o9[i], o10[i], bits[i] = r[6], r[7], r[8], r[9], r[10], r[11]


@numba.njit(cache=True, error_model="numpy")
def _pantograph_pass(X, Y, Z, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, bits, m):
    for i in range(X.shape[0]):
        r = simd.pantograph_row(X[i], Y[i], Z[i], m)
        o0[i], o1[i], o2[i], o3[i], o4[i], o5[i] = r[0], r[1], r[2], r[3], r[4], r[5]
        o6[i], o7[i], o8[i], o9[i], bits[i] = r[6], r[7], r[8], r[9], r[10]


@numba.njit(cache=True, error_model="numpy")
def _torque_pass(TA, TB, TC, TD, tau1, tau2, m):
    for i in range(TA.shape[0]):
        tau1[i], tau2[i] = simd.spring_torques(TA[i], TB[i], TC[i], TD[i], m)


@numba.njit(cache=True, error_model="numpy")
def kinematic_chain(q1, q2, nA, nB, m, tol, max_iter):
    """Fused sensor-to-estimate chain of :func:`uhp.estimators.estimate.estimate_kinematics`.

    The forward solve (:func:`_solve_fast`, then :func:`solve_one` where it declines),
    :func:`drive_row` and :func:`pantograph_row` for every sample, in SIMD passes over the
    samples.  Rows that a fast pass declines (bad input, any flag, an angle beyond the series)
    are recomputed by the exact scalar path; rows with an invalidating flag are NaN.

    Returns
    -------
    OUT : (N_OUT, N) array
        Rows 0-10 are :func:`drive_row`'s estimates, 11-20 :func:`pantograph_row`'s, 21-22
        ``tau_S``, 23-25 ``P_Tr``.
    flags : (N,) int64
    """
    N = q1.shape[0]
    OUT = np.empty((N_OUT, N))
    ok = np.empty(N, dtype=np.bool_)
    bits_d = np.empty(N)
    bits_p = np.empty(N)
    X, Y, Z = OUT[23], OUT[24], OUT[25]
    _solve_fast(q1, q2, nA, nB, m, tol, X, Y, Z, ok)
    if max_iter < _FAST_STEPS:  # the caller allows fewer steps than the fast pass takes
        ok[:] = False
    o = OUT
    _drive_pass(
        q1,
        q2,
        X,
        Y,
        Z,
        o[0],
        o[1],
        o[2],
        o[3],
        o[4],
        o[5],
        o[6],
        o[7],
        o[8],
        o[9],
        o[10],
        bits_d,
        m,
    )
    _pantograph_pass(
        X, Y, Z, o[11], o[12], o[13], o[14], o[15], o[16], o[17], o[18], o[19], o[20], bits_p, m
    )
    _torque_pass(o[4], o[5], o[6], o[7], o[21], o[22], m)
    flags = np.zeros(N, dtype=np.int64)
    for i in range(N):
        check = o[0, i] + o[1, i] + o[2, i] + o[3, i] + o[11, i] + o[12, i] + o[13, i] + o[14, i]
        if ok[i] and bits_d[i] == 0.0 and bits_p[i] == 0.0 and np.isfinite(check + o[15, i]):
            continue
        r = exact.chain_sample(q1[i], q2[i], nA[i], nB[i], m, tol, max_iter)
        for j in range(N_OUT):
            o[j, i] = r[j]
        flags[i] = int(r[N_OUT])
    return OUT, flags


def chain_sample(q1, q2, nA, nB, m, tol, max_iter):
    """The whole kinematic chain for one sample, exact scalar path (spec §8).

    The forward solve (:func:`solve_one`), :func:`drive_row`, :func:`pantograph_row` and
    :func:`spring_torques`, in the order of :data:`CHAIN_ROWS`, then the flag bits as a float
    (a homogeneous tuple); an invalidating flag makes every estimate NaN.  The fallback of
    :func:`kinematic_chain` and the online step (:mod:`uhp.estimators.online_kernels`) in one place.
    """
    x, y, z, f, _ = solve_one(q1, q2, nA, nB, m, tol, max_iter)
    nan = np.nan
    if f != 0:
        if f != NON_FINITE_INPUT and (abs(nA) > m.n_max or abs(nB) > m.n_max):
            f = f | SPRING_OVER_RANGE
        return (
            nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan,
            nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, float(f),
        )  # fmt: skip
    n_A, n_B, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, bd = drive_row(x, y, z, q1, q2, m)
    al, f1, f2, f3, Hx, Hy, Hz, Cx, Cy, Cz, bp = pantograph_row(x, y, z, m)
    tau1, tau2 = spring_torques(TA, TB, TC, TD, m)
    f = int(bd) | int(bp)
    if f & INVALIDATING:
        return (
            nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan,
            nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, float(f),
        )  # fmt: skip
    return (
        n_A, n_B, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, al, f1, f2, f3, Hx, Hy, Hz,
        Cx, Cy, Cz, tau1, tau2, x, y, z, float(f),
    )  # fmt: skip


def chain_fast(q1, q2, nA, nB, m, tol, max_iter):
    """:func:`kinematic_chain` for one sample, the same arithmetic: the SIMD variants first.

    The fast solve (:func:`solve_fast_sample`) and rows; where the batch would decline them
    (not converged in three steps, any flag, a non-finite result), :func:`chain_sample`.  The
    online step calls this, so that it equals the batch chain bit for bit.
    """
    x, y, z, ok = solve_fast_sample(q1, q2, nA, nB, m, tol)
    if ok and max_iter >= _FAST_STEPS:
        n_A, n_B, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, bd = drive_row(x, y, z, q1, q2, m)
        al, f1, f2, f3, Hx, Hy, Hz, Cx, Cy, Cz, bp = pantograph_row(x, y, z, m)
        tau1, tau2 = spring_torques(TA, TB, TC, TD, m)
        check = n_A + n_B + n_C + n_D + al + f1 + f2 + f3
        if bd == 0.0 and bp == 0.0 and np.isfinite(check + Hx):
            return (
                n_A, n_B, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, al, f1, f2, f3, Hx, Hy, Hz,
                Cx, Cy, Cz, tau1, tau2, x, y, z, 0.0,
            )  # fmt: skip
    return chain_sample(q1, q2, nA, nB, m, tol, max_iter)


# ---------------------------------------------------------------------------------------------
# Pantograph dynamics: four-bar derivatives and body kinematics (see uhp.model.dynamics)


def mass_terms(s1, c1, m):
    """``M_alpha``, ``M_phi``, their phi1-derivatives, ``S = Σ m w`` and ``S'``
    (uhp.model.dynamics).

    From ``sin phi1, cos phi1`` only: the four-bar's ``P_H`` (:func:`fourbar_sc`), and the
    sines and cosines of ``phi2`` and ``phi3`` from the bars' directions (``H = I + l9 (sin
    phi2, cos phi2) = G + l8 (cos phi3, sin phi3)``), so no trigonometric call is needed.
    ``m`` is the :class:`uhp.model.Model`.  Also returns ``h2``, positive where the four-bar
    closes.
    """
    L_G, l8, l9, l10 = m.L_G, m.l8, m.l9, m.l10
    sA, sB, sC, l84, lcm5 = m.s_E1, m.s_E2, m.s_E3, m.l84, m.lcm5
    m1, m2, m3, m4, m5 = m.m_E
    Ia1, Ib1, In1, Ia2, Ib2, In2, Ia3, Ib3, In3, Ia4, Ib4, In4, Ia5, Ib5, In5 = m.I_E
    yG, wG, yH, wH, _, _, h2 = fourbar_sc(s1, c1, L_G, l8, l9, l10)  # (angles unused)
    sn2, cs2 = (yH - l10) / l9, wH / l9
    cs3, sn3 = (yH - yG) / l8, (wH - wG) / l8
    p2, p3, pp2, pp3 = fourbar_derivatives_sc(s1, c1, sn2, cs2, sn3, cs3, L_G, l8, l9)
    # E1-E3 on the actuated bar at s (sin phi1, cos phi1): psi = phi1, psi' = 1
    ms = m1 * sA + m2 * sB + m3 * sC
    mss = m1 * sA * sA + m2 * sB * sB + m3 * sC * sC
    Iab = Ia1 + Ia2 + Ia3
    Ibb = Ib1 + Ib2 + Ib3
    # E4 at G + l84 (cos phi3, sin phi3), psi = pi/2 - phi3
    w4 = wG + l84 * sn3
    dy4 = L_G * c1 - l84 * sn3 * p3
    dw4 = -L_G * s1 + l84 * cs3 * p3
    ddy4 = -L_G * s1 - l84 * (cs3 * p3 * p3 + sn3 * pp3)
    ddw4 = -L_G * c1 + l84 * (cs3 * pp3 - sn3 * p3 * p3)
    # E5 at I + lcm5 (sin phi2, cos phi2), psi = phi2
    w5 = lcm5 * cs2
    dy5 = lcm5 * cs2 * p2
    dw5 = -lcm5 * sn2 * p2
    ddy5 = lcm5 * (cs2 * pp2 - sn2 * p2 * p2)
    ddw5 = -lcm5 * (cs2 * p2 * p2 + sn2 * pp2)
    M_a = (
        mss * c1 * c1 + m4 * w4 * w4 + m5 * w5 * w5
        + Iab * s1 * s1 + Ibb * c1 * c1
        + Ia4 * cs3 * cs3 + Ib4 * sn3 * sn3 + Ia5 * sn2 * sn2 + Ib5 * cs2 * cs2
    )  # fmt: skip
    M_p = (
        mss + m4 * (dy4 * dy4 + dw4 * dw4) + m5 * (dy5 * dy5 + dw5 * dw5)
        + (In1 + In2 + In3) + In4 * p3 * p3 + In5 * p2 * p2
    )  # fmt: skip
    dM_a = 2.0 * (
        -mss * c1 * s1 + m4 * w4 * dw4 + m5 * w5 * dw5
        + (Iab - Ibb) * s1 * c1
        - (Ia4 - Ib4) * cs3 * sn3 * p3 + (Ia5 - Ib5) * sn2 * cs2 * p2
    )  # fmt: skip
    dM_p = 2.0 * (
        m4 * (dy4 * ddy4 + dw4 * ddw4) + m5 * (dy5 * ddy5 + dw5 * ddw5)
        + In4 * p3 * pp3 + In5 * p2 * pp2
    )  # fmt: skip
    S = ms * c1 + m4 * w4 + m5 * w5
    dS = -ms * s1 + m4 * dw4 + m5 * dw5
    return M_a, M_p, dM_a, dM_p, S, dS, h2


def J_Tr_columns(sa, ca, s1, c1, l3):
    """Non-zero entries of ``J_Tr = ∂P_Tr/∂(alpha, phi1)`` (spec §3) from the sines and cosines.

    Columns ``(-l3 c1 ca, 0, l3 c1 sa)`` and ``(l3 s1 sa, -l3 c1, l3 s1 ca)``, orthogonal with
    norms ``l3 cos phi1`` and ``l3``; returns ``ja_x, ja_z, jf_x, jf_y, jf_z`` [m/rad].
    """
    return -l3 * c1 * ca, l3 * c1 * sa, l3 * s1 * sa, -l3 * c1, l3 * s1 * ca


def tangent_force(sa, ca, s1, c1, Q_a, Q_f, l3):
    """The force in the tangent plane at ``P_Tr`` with generalised components ``(Q_a, Q_f)``.

    ``F = J_Tr (J_Trᵀ J_Tr)⁻¹ Q`` with ``J_Trᵀ J_Tr = diag(l3² cos² phi1, l3²)`` (the
    tangent-plane pseudo-inverse); ``J_Trᵀ F = Q``.  Returns ``(F_x, F_y, F_z)`` [N].
    """
    qa = Q_a / (l3 * l3 * c1 * c1)
    qf = Q_f / (l3 * l3)
    return (
        l3 * (s1 * sa * qf - c1 * ca * qa),
        -l3 * c1 * qf,
        l3 * (c1 * sa * qa + s1 * ca * qf),
    )


def eom_terms(sa, ca, s1, c1, ad, fd, m, m_h):
    """``M``, ``C q̇`` and ``G`` of the Pantograph in ``q = (alpha, phi1)`` (spec §3).

    The Lagrangian of :mod:`uhp.model.dynamics` (diagonal ``M = diag(M_alpha, M_phi)``, Christoffel
    ``C q̇ = (M_alpha' α̇ φ̇1, ½ M_phi' φ̇1² - ½ M_alpha' α̇²)``, ``G = (-g sin(alpha) S, g
    cos(alpha) S')``) with an optional point mass ``m_h`` [kg] at the handle ``P_Cn`` (a
    user's arm in the twin; 0 for the robot alone): ``½ m_h c² l3² (cos² phi1 α̇² + φ̇1²)``.
    From the sines and cosines of ``alpha`` and ``phi1`` and the rates [rad/s].  Returns
    ``M_alpha, M_phi, (C q̇)_alpha, (C q̇)_phi, G_alpha, G_phi, h2`` (``h2 > 0`` where the
    four-bar closes).  Inverse dynamics is ``Q = M q̈ + C q̇ + G``, forward ``q̈ = (Q - C q̇ -
    G) / M``: both read these terms, so the equations of motion stand here once.
    """
    M_a, M_p, dM_a, dM_p, S, dS, h2 = mass_terms(s1, c1, m)
    ma = m_h * m.c * m.c * m.l3 * m.l3
    M_a = M_a + ma * c1 * c1
    M_p = M_p + ma
    dM_a = dM_a - 2.0 * ma * c1 * s1
    C_a = dM_a * ad * fd
    C_f = 0.5 * dM_p * fd * fd - 0.5 * dM_a * ad * ad
    G_a, G_f = gravity_terms(sa, ca, S, dS, m.g)
    return M_a, M_p, C_a, C_f, G_a, G_f, h2


def gravity_terms(sa, ca, S, dS, g):
    """``G = ∂U_g/∂q = (-g sin(alpha) S, g cos(alpha) S')`` [N·m] (:func:`mass_terms`' ``S``)."""
    return -g * sa * S, g * ca * dS


def momentum_terms(sa, ca, s1, c1, ad, fd, Fx, Fy, Fz, m):
    """Generalised momentum ``p = M q̇`` and ``β = J_Trᵀ F_Tr + Cᵀ q̇ - G`` (momentum observer).

    ``ṗ = J_Trᵀ (F_Tr - c F_Cn) + Cᵀ q̇ - G`` (``Ṁ = C + Cᵀ``), so the observer
    ``r = K (p - ∫ (β + r) dt)`` follows the user's generalised force ``-c J_Trᵀ F_Cn``
    (:func:`uhp.estimators.estimate.estimate_contact_force`).  Christoffel ``C = [[½ M_alpha' φ̇1,
    ½ M_alpha' α̇], [-½ M_alpha' α̇, ½ M_phi' φ̇1]]`` (:func:`uhp.model.dynamics.coriolis`); the robot
    alone (no point mass at the handle).  Returns ``p_alpha, p_phi, β_alpha, β_phi``.
    """
    M_a, M_p, dM_a, dM_p, S, dS, _ = mass_terms(s1, c1, m)
    G_a, G_f = gravity_terms(sa, ca, S, dS, m.g)
    jax, jaz, jfx, jfy, jfz = J_Tr_columns(sa, ca, s1, c1, m.l3)
    CT_a = 0.5 * dM_a * fd * ad - 0.5 * dM_a * ad * fd
    CT_f = 0.5 * dM_a * ad * ad + 0.5 * dM_p * fd * fd
    beta_a = jax * Fx + jaz * Fz + CT_a - G_a
    beta_f = jfx * Fx + jfy * Fy + jfz * Fz + CT_f - G_f
    return M_a * ad, M_p * fd, beta_a, beta_f


def contact_velocity(sa, ca, s1, c1, ad, fd, m):
    """Handle velocity ``Ṗ_Cn = -c J_Tr q̇`` [m/s] (Eq 29 differentiated) from the rates."""
    jax, jaz, jfx, jfy, jfz = J_Tr_columns(sa, ca, s1, c1, m.l3)
    c = m.c
    return -c * (jax * ad + jfx * fd), -c * (jfy * fd), -c * (jaz * ad + jfz * fd)


def dynamics_row(a, f, ad, fd, add, fdd, m):
    """``M``, ``C q̇``, ``G`` and ``Q = M q̈ + C q̇ + G`` at one sample (:func:`eom_terms`).

    Returns ``M_alpha, M_phi, (C q̇)_alpha, (C q̇)_phi, G_alpha, G_phi, Q_alpha, Q_phi, bad``
    with ``bad = 1.0`` where the four-bar cannot close.
    """
    M_a, M_p, C_a, C_f, G_a, G_f, h2 = eom_terms(sin(a), cos(a), sin(f), cos(f), ad, fd, m, 0.0)
    bad = 0.0 if h2 > 0.0 else 1.0
    return M_a, M_p, C_a, C_f, G_a, G_f, M_a * add + C_a + G_a, M_p * fdd + C_f + G_f, bad


def contact_row(a, f, Fx, Fy, Fz, Q_a, Q_f, m):
    """Tangential ``F_Cn`` from ``J_Trᵀ (F_Tr - c F_Cn) = Q`` (:func:`tangent_force`).

    ``J_Trᵀ F_Cn = (J_Trᵀ F_Tr - Q) / c``, as :func:`uhp.model.dynamics.tangential_contact_force`.
    """
    sa, ca, s1, c1 = sin(a), cos(a), sin(f), cos(f)
    jax, jaz, jfx, jfy, jfz = J_Tr_columns(sa, ca, s1, c1, m.l3)
    qa = (jax * Fx + jaz * Fz - Q_a) / m.c
    qf = (jfx * Fx + jfy * Fy + jfz * Fz - Q_f) / m.c
    return tangent_force(sa, ca, s1, c1, qa, qf, m.l3)


@numba.njit(cache=True, error_model="numpy")
def _dynamics_pass(a, f, ad, fd, add, fdd, o0, o1, o2, o3, o4, o5, o6, o7, ok, m):
    for i in range(a.shape[0]):
        r = simd.dynamics_row(a[i], f[i], ad[i], fd[i], add[i], fdd[i], m)
        o0[i], o1[i], o2[i], o3[i] = r[0], r[1], r[2], r[3]
        o4[i], o5[i], o6[i], o7[i] = r[4], r[5], r[6], r[7]
        ok[i] = (r[8] == 0.0) & np.isfinite(r[0] + r[1] + r[6] + r[7])


@numba.njit(cache=True, error_model="numpy")
def _contact_pass(a, f, Fx, Fy, Fz, Q_a, Q_f, o0, o1, o2, m):
    for i in range(a.shape[0]):
        r = simd.contact_row(a[i], f[i], Fx[i], Fy[i], Fz[i], Q_a[i], Q_f[i], m)
        o0[i], o1[i], o2[i] = r[0], r[1], r[2]


# What contact_force_sample tries first: for NumPy the formulas themselves, compiled the SIMD
# variants (series sin/cos) that inverse_dynamics_batch runs.
fast_dynamics_row = dynamics_row
fast_contact_row = contact_row


def contact_force_sample(a, f, ad, fd, add, fdd, Fx, Fy, Fz, m):
    """Tangential ``F_Cn`` by inverse dynamics for one sample, as
    :func:`inverse_dynamics_batch` computes it: the SIMD rows, else the exact ones.

    Returns ``(F_x, F_y, F_z)`` [N], NaN where the four-bar cannot close.
    """
    M_a, M_p, _, _, _, _, Q_a, Q_f, bad = fast_dynamics_row(a, f, ad, fd, add, fdd, m)
    if bad == 0.0 and np.isfinite(M_a + M_p + Q_a + Q_f):
        cx, cy, cz = fast_contact_row(a, f, Fx, Fy, Fz, Q_a, Q_f, m)
        if np.isfinite(cx + cy + cz):
            return cx, cy, cz
    _, _, _, _, _, _, Q_a, Q_f, bad = dynamics_row(a, f, ad, fd, add, fdd, m)
    cx, cy, cz = contact_row(a, f, Fx, Fy, Fz, Q_a, Q_f, m)
    if bad != 0.0 and np.isfinite(f):
        return np.nan, np.nan, np.nan
    return cx, cy, cz


@numba.njit(cache=True, error_model="numpy")
def momentum_terms_batch(a, f, ad, fd, Fx, Fy, Fz, m):
    """:func:`momentum_terms` over arrays, compiled (the online step's arithmetic).

    Returns a (4, N) array ``p_alpha, p_phi, β_alpha, β_phi``.
    """
    out = np.empty((4, a.shape[0]))
    for i in range(a.shape[0]):
        sa, ca, s1, c1 = np.sin(a[i]), np.cos(a[i]), np.sin(f[i]), np.cos(f[i])
        r = exact.momentum_terms(sa, ca, s1, c1, ad[i], fd[i], Fx[i], Fy[i], Fz[i], m)
        out[0, i], out[1, i], out[2, i], out[3, i] = r[0], r[1], r[2], r[3]
    return out


@numba.njit(cache=True, error_model="numpy")
def inverse_dynamics_batch(a, f, ad, fd, add, fdd, Fx, Fy, Fz, m):
    """``M``, ``C q̇``, ``G``, ``Q`` and the tangential ``F_Cn`` for arrays of samples.

    SIMD passes (:func:`dynamics_row`, :func:`contact_row` with series ``sin``/``cos``), then the
    exact scalar rows wherever a pass declined (angle beyond the series, non-finite input).

    Returns
    -------
    OUT : (11, N) array
        ``M_alpha, M_phi, (C q̇)_a, (C q̇)_f, G_a, G_f, Q_a, Q_f, F_x, F_y, F_z``.
    bad : (N,) bool, where the four-bar cannot close (OUT is NaN there).
    """
    N = a.shape[0]
    OUT = np.empty((11, N))
    ok = np.empty(N, dtype=np.bool_)
    o = OUT
    _dynamics_pass(a, f, ad, fd, add, fdd, o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], ok, m)
    _contact_pass(a, f, Fx, Fy, Fz, o[6], o[7], o[8], o[9], o[10], m)
    bad = np.zeros(N, dtype=np.bool_)
    for i in range(N):
        if ok[i] and np.isfinite(o[8, i] + o[9, i] + o[10, i]):
            continue
        r = exact.dynamics_row(a[i], f[i], ad[i], fd[i], add[i], fdd[i], m)
        for j in range(8):
            o[j, i] = r[j]
        c3 = exact.contact_row(a[i], f[i], Fx[i], Fy[i], Fz[i], r[6], r[7], m)
        o[8, i], o[9, i], o[10, i] = c3[0], c3[1], c3[2]
        if r[8] != 0.0 and np.isfinite(f[i]):  # (NaN inputs give NaN, not a closure failure)
            bad[i] = True
            o[:, i] = np.nan
    return OUT, bad


def kernel_array(x: np.ndarray) -> np.ndarray:
    """``x`` as the one array type every kernel is compiled for: float64, C-contiguous and
    writeable (a read-only view, e.g. from ``np.broadcast_to`` or a DataFrame, would compile
    each kernel a second time: seconds on a first run)."""
    return np.require(x, np.float64, ("C", "W"))


# ---------------------------------------------------------------------------------------------
# The compiled variants of every formula: the one table, and the three namespaces built from it

ALL = KINDS
# The online step's chain (chain_fast) runs the batch chain's SIMD rows, then the exact fallback;
# one sample of inverse dynamics (contact_force_sample) the same way.
_FAST_ROWS = dict.fromkeys(
    ("solve_fast_sample", "drive_row", "pantograph_row", "spring_torques"), SIMD
)
#: The compiled variants of each formula of this module (:func:`compile_variants`): their kinds,
#: or by kind the callees that take another kind than the caller's.
VARIANTS: dict[Callable, Any] = {
    cable: ALL,
    cable_at: ALL,
    elongation: ALL,
    tension: ALL,
    to_world: ALL,
    newton_step: (EXACT, SIMD),
    initial_guess: (INLINE, SIMD),
    solve_fast_sample: (SIMD,),
    fourbar_sc: ALL,
    fourbar_solve_sc: (INLINE, SIMD),
    fourbar_derivatives_sc: ALL,
    spring_torques: ALL,
    contact_point: ALL,
    P_Tr_at: (EXACT, INLINE),
    drive_row: (EXACT, SIMD),
    pantograph_row: (EXACT, SIMD),
    chain_sample: (EXACT,),
    chain_fast: {EXACT: _FAST_ROWS},
    mass_terms: ALL,
    gravity_terms: (INLINE, SIMD),
    eom_terms: ALL,
    J_Tr_columns: ALL,
    momentum_terms: (EXACT,),
    contact_velocity: (EXACT,),
    tangent_force: (INLINE, SIMD),
    dynamics_row: (EXACT, SIMD),
    contact_row: (EXACT, SIMD),
    contact_force_sample: {EXACT: {"fast_dynamics_row": SIMD, "fast_contact_row": SIMD}},
}
exact, inline, simd = compile_variants(VARIANTS, __name__)
