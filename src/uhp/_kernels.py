"""Elementwise formulas shared by the NumPy API and the compiled (Numba) kernels.

Each formula is written once, as plain arithmetic on NumPy-compatible values: called with
arrays it broadcasts (the public API in :mod:`uhp.drive` and :mod:`uhp.pantograph`), and
compiled with :func:`numba.njit` it serves the per-sample loops below, which NumPy cannot make
fast enough (an iterative solve with per-sample convergence).  No formula is duplicated.

The formulas call :func:`atan2` by name.  For NumPy it is :func:`numpy.arctan2`; the compiled
copies (:func:`_compiled`) bind it to :func:`_atan2_fast`, which is exact to rounding and four
times cheaper for the small angles that dominate here (wraps, tilts), and falls back to the
library function elsewhere.
"""

from __future__ import annotations

import types

import numba
import numpy as np

MAX_ITER = 30
SOLVE_TOL = 1e-14  # m: predicted position error after the last Newton step, see _solve_one
# Flag bits (mirrors uhp.flags.Flag; plain ints because Numba kernels cannot see enums).
_NON_FINITE_INPUT = 1
_OUTSIDE_WORKSPACE = 4
_NOT_CONVERGED = 8


atan2 = np.arctan2

# Taylor coefficients of atan(t) = t Σ (-1)^k t^(2k) / (2k + 1), k = 0..12.  For |t| <= 1/4 the
# first omitted term is t^27 / 27 < 2.1e-18, below half an ulp of atan(t): the series is exact
# to rounding there.
_ATAN_COEF = tuple((-1.0) ** k / (2 * k + 1) for k in range(13))
_ATAN_T_MAX = 0.25


@numba.njit(cache=True)
def _atan2_fast(y, x):
    """``atan2(y, x)``: a series for ``x > 0, |y| <= x/4``, the library function otherwise."""
    if x > 0.0 and abs(y) <= _ATAN_T_MAX * x:
        t = y / x
        t2 = t * t
        acc = _ATAN_COEF[12]
        for k in range(11, -1, -1):
            acc = acc * t2 + _ATAN_COEF[k]
        return t * acc
    return np.arctan2(y, x)


def _compiled(func):
    """A Numba-compiled copy of ``func`` whose ``atan2`` is :func:`_atan2_fast`."""
    g = dict(func.__globals__)
    g["atan2"] = _atan2_fast
    clone = types.FunctionType(func.__code__, g, func.__name__, func.__defaults__)
    clone.__qualname__ = func.__qualname__
    return numba.njit(cache=True)(clone)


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


_cable = _compiled(cable)


@numba.njit(cache=True)
def _solve_one(q1, q2, nA, nB, l1, r1, l3, tol, max_iter):
    """Newton solve of ``n_A = n_SA``, ``n_B = n_SB`` on the sphere (Eqs 5-9) for one sample.

    Returns ``(x, y, z, flag, iterations)``.  Newton converges quadratically: after a full
    step ``s_k`` the error is about ``C s_k²``, and ``C ≈ s_k / s_(k-1)²`` is measured from the
    last two steps (about 3 1/m for the nominal robot).  The solve stops when four times that
    prediction is below ``tol``, so it needs no extra iteration just to see a tiny step; in the
    nominal workspace that is two iterations for most samples and three for the rest.
    """
    if not (np.isfinite(q1) and np.isfinite(q2) and np.isfinite(nA) and np.isfinite(nB)):
        return np.nan, np.nan, np.nan, _NON_FINITE_INPUT, 0
    l3sq = l3 * l3
    # Linear guess (spec §2) with the second-order span-length correction of the other axis.
    x0 = nA - r1 * q1
    y0 = r1 * q2 - nB
    x = x0 - 0.5 * y0 * y0 / l1
    y = y0 + 0.5 * x0 * x0 / l1
    rr0 = x * x + y * y
    if rr0 >= 0.25 * l3sq:  # keep the guess well inside the sphere
        sc = 0.5 * l3 / np.sqrt(rr0)
        x *= sc
        y *= sc
    it = 0
    s_prev = np.inf
    while it < max_iter:
        it += 1
        h = np.sqrt(l3sq - x * x - y * y)
        z = l3 - h
        LA, wA, _, _, gsA, gzA, guA = _cable(x, z, y, -l1, r1, 1.0)
        LB, wB, _, _, gsB, gzB, guB = _cable(y, z, x, l1, r1, -1.0)
        fA = LA + r1 * wA + r1 * q1 - l1 - nA
        fB = LB + r1 * wB + r1 * q2 - l1 - nB
        # chain rule through z(x, y) on the sphere: dz/dx = x/h, dz/dy = y/h
        J11 = gsA + gzA * x / h
        J12 = guA + gzA * y / h
        J21 = guB + gzB * x / h
        J22 = gsB + gzB * y / h
        det = J11 * J22 - J12 * J21
        dx = (J22 * fA - J12 * fB) / det
        dy = (J11 * fB - J21 * fA) / det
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
    flag = _OUTSIDE_WORKSPACE if x * x + y * y > 0.99 * l3sq else _NOT_CONVERGED
    return np.nan, np.nan, np.nan, flag, it


@numba.njit(cache=True)
def solve_drive(q1, q2, nA, nB, l1, r1, l3, tol, max_iter):
    """:func:`_solve_one` over arrays of samples."""
    N = q1.shape[0]
    P = np.empty((N, 3))
    flags = np.zeros(N, dtype=np.int64)
    its = np.zeros(N, dtype=np.int64)
    for k in range(N):
        x, y, z, f, i = _solve_one(q1[k], q2[k], nA[k], nB[k], l1, r1, l3, tol, max_iter)
        P[k, 0] = x
        P[k, 1] = y
        P[k, 2] = z
        flags[k] = f
        its[k] = i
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


def fourbar_rates(phi1, phi2, phi3, L_G, l8, l9):
    """``dphi2/dphi1`` and ``dphi3/dphi1`` from the derivative of the loop closure.

    Closure ``L_G (sin phi1, cos phi1) + l8 (cos phi3, sin phi3) = (l10, 0) + l9 (sin phi2,
    cos phi2)``; its derivative gives ``phi2' = L_G cos(phi1 + phi3) / (l9 cos(phi2 + phi3))``
    and ``phi3' = L_G sin(phi1 - phi2) / (l8 cos(phi2 + phi3))``, singular where the bars
    ``P_I P_H`` and ``P_H P_G`` are aligned (the closure limit).
    """
    c23 = np.cos(phi2 + phi3)
    return L_G * np.cos(phi1 + phi3) / (l9 * c23), L_G * np.sin(phi1 - phi2) / (l8 * c23)


_fourbar_sc = _compiled(fourbar_sc)
_SPRING_OVER_RANGE = 2
_SLACK_CABLE = 16
_INVALIDATING = _NON_FINITE_INPUT | _SPRING_OVER_RANGE | _OUTSIDE_WORKSPACE | _NOT_CONVERGED


@numba.njit(cache=True)
def _nan_row(i, *arrays):
    for a in arrays:
        a[i, :] = np.nan


@numba.njit(cache=True)
def kinematic_chain(
    q1, q2, nA, nB,
    l1, l2, r1, r2, k, n_max, T0,
    l3, L_G, L_C, l8, l9, l10, r_Tr_max, tol, max_iter,
):  # fmt: skip
    """Fused sensor-to-estimate chain of :func:`uhp.estimate.estimate_kinematics`, per sample.

    The same formulas as the NumPy API (:func:`cable`, :func:`fourbar`, :func:`_solve_one`),
    composed in one pass so that no intermediate array is written: ``P_Tr`` (Eqs 5-9), the four
    cables (spec §2), tensions, span-form ``F_Tr``, ``tau_S``, ``alpha``/``phi1`` (Eqs 34-35),
    the four-bar and ``P_H`` (Eqs 30-38), ``P_Cn`` (Eq 29).  Rows with an invalidating flag are
    NaN.
    """
    N = q1.shape[0]
    P = np.empty((N, 3))
    nS = np.empty((N, 4))
    T = np.empty((N, 4))
    F = np.empty((N, 3))
    tau = np.empty((N, 2))
    ang = np.empty((N, 4))
    PH = np.empty((N, 3))
    PC = np.empty((N, 3))
    flags = np.zeros(N, dtype=np.int64)
    c = L_C / l3
    # cable table (spec §2): in-plane axis is x for A, C and y for B, D
    s_c = (-l1, l1, l2, -l2)
    rad = (r1, r1, r2, r2)
    sig = (1.0, -1.0, -1.0, 1.0)
    s_m = (1.0, 1.0, -1.0, -1.0)
    L0 = (l1, l1, l2, l2)
    nt = np.empty(4)
    Tt = np.empty(4)
    for i in range(N):
        f = 0
        if abs(nA[i]) > n_max or abs(nB[i]) > n_max:  # NaN compares False; inf is excluded below
            f |= _SPRING_OVER_RANGE
        x, y, z, fs, _ = _solve_one(q1[i], q2[i], nA[i], nB[i], l1, r1, l3, tol, max_iter)
        if fs == _NON_FINITE_INPUT:
            f = fs
        else:
            f |= fs
        if fs != 0:
            flags[i] = f
            _nan_row(i, P, nS, T, F, tau, ang, PH, PC)
            continue
        if x * x + y * y > (r_Tr_max * (1.0 + 1e-12)) ** 2:
            f |= _OUTSIDE_WORKSPACE
        Fx = 0.0
        Fy = 0.0
        Fz = 0.0
        for j in range(4):
            xz = j == 0 or j == 2
            s = x if xz else y
            u = y if xz else x
            L, w, ts, tz, _, _, _ = _cable(s, z, u, s_c[j], rad[j], sig[j])
            qj = q1[i] if xz else q2[i]
            n = L + rad[j] * w + s_m[j] * r1 * qj - L0[j]
            t = T0 + k[j] * n
            nt[j] = n
            Tt[j] = t
            if abs(n) > n_max:
                f |= _SPRING_OVER_RANGE
            if t <= 0.0:
                f |= _SLACK_CABLE
            # span form: -T l̂ with l = P_Tr - P_i, P_i = (ts, 0, tz) or (0, ts, tz)
            a = t / L
            if xz:
                Fx -= a * (x - ts)
                Fy -= a * y
            else:
                Fx -= a * x
                Fy -= a * (y - ts)
            Fz -= a * (z - tz)
        # Eqs 34-35; the bar direction gives sin/cos of alpha and phi1 without trigonometry.
        rho = np.sqrt(x * x + (l3 - z) * (l3 - z))
        alpha = _atan2_fast(-x, l3 - z)
        phi1 = _atan2_fast(-y, rho)
        sa = -x / rho
        ca = (l3 - z) / rho
        _, _, yH, wH, phi2, phi3, h2 = _fourbar_sc(-y / l3, rho / l3, L_G, l8, l9, l10)
        if not h2 > 0.0:
            f |= _OUTSIDE_WORKSPACE
        flags[i] = f
        if f & _INVALIDATING:
            _nan_row(i, P, nS, T, F, tau, ang, PH, PC)
            continue
        P[i, 0] = x
        P[i, 1] = y
        P[i, 2] = z
        for j in range(4):
            nS[i, j] = nt[j]
            T[i, j] = Tt[j]
        F[i, 0] = Fx
        F[i, 1] = Fy
        F[i, 2] = Fz
        tau[i, 0] = r1 * (Tt[0] - Tt[2])
        tau[i, 1] = r1 * (Tt[1] - Tt[3])
        ang[i, 0] = alpha
        ang[i, 1] = phi1
        ang[i, 2] = phi2
        ang[i, 3] = phi3
        PH[i, 0] = wH * sa
        PH[i, 1] = yH
        PH[i, 2] = l3 + wH * ca
        PC[i, 0] = -c * x
        PC[i, 1] = -c * y
        PC[i, 2] = -c * z + l3 + L_C
    return P, nS, T, F, tau, ang, PH, PC, flags
