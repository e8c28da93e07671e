"""Throughput of the batch kinematic chain against a per-sample ``fsolve`` port of the paper.

What is measured
----------------
``uhp.estimators.estimate.estimate_kinematics(p, q_m, n_SA, n_SB)`` on the nominal parameters
(``uhp.model.params.nominal()``): the whole sensor-to-estimate chain ``q_m, n_SA, n_SB -> P_Tr, n_S,
T, F_Tr, tau_S, alpha, phi1..3, P_H, P_Cn`` (spec §2-3, §8), for 10^6 samples by default.

The baseline, timed in the same run, is the straightforward port of the paper's MATLAB: a Python
loop over samples that, for each one, calls ``scipy.optimize.fsolve`` (default options, finite
difference Jacobian) on the three equations in ``(x, y, z)`` -- Eq 5 for cables A and B with the
spring formula of spec §2, and the sphere Eq 9 -- from the linear guess, and then evaluates the
lower springs, tensions, the gradient-form ``F_Tr`` that the estimators use (``∂n_i/∂P_Tr`` by
hand), ``tau_S``, ``alpha``, ``phi1``, the four-bar (``P_H``, ``phi2``, ``phi3``) and ``P_Cn``
with ``math``, written from the spec text.  It does
not call ``uhp.estimators.estimate`` or ``uhp.model.kernels``.  It is slow, so it runs over a random
subset of the samples (by default 20 000, under 2 s a call), timed like uhp.

Both sides are timed alike (``_timing.time_call``): one untimed warm-up call of the timed call
(for uhp it compiles or loads Numba's cache and touches the full-size outputs; for the baseline
it pays SciPy's first-call costs), then the median of ``--repeats`` timed calls.

Inputs: ``P_Tr`` uniform over the workspace disc ``|P_Tr,xy| <= p.r_Tr_max`` on the sphere;
``q_m`` uniform, per sample, in the interval that keeps all four springs inside their stroke
(``n_i`` is affine in ``q_mj`` with slope ``±r_p1``, so the interval is exact; a check with
``uhp.model.drive.spring_elongations`` rejects any sample that still lands outside); ``n_SA, n_SB``
from ``uhp.model.drive.spring_elongations``.  The RNG is seeded (``--seed``).

The script checks that the baseline and uhp agree on the subset (max ``|ΔP_Cn|`` <= 1e-6 m and
max ``|ΔF_Tr|`` <= 1e-4 N; the other outputs are printed too) and exits non-zero, without a
ratio line, when they do not.  Everything runs on one thread: ``NUMBA_NUM_THREADS``,
``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` and ``NUMEXPR_NUM_THREADS``
are set to 1 below, before NumPy, SciPy and Numba are imported.

The last line printed is ``ratio: X`` with ``X`` = uhp throughput / baseline throughput.
Targets: >= 2 M samples/s for uhp on one core, ratio >= 200.

Run it (about 20 s)::

    python benchmarks/kinematics.py
    python benchmarks/kinematics.py --n 100000 --baseline-n 2000  # quick, about 2 s
"""

from __future__ import annotations

import os

for _var in (
    "NUMBA_NUM_THREADS",
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
from _timing import time_call  # noqa: E402
from scipy.optimize import fsolve  # noqa: E402

from uhp.estimators.estimate import estimate_kinematics  # noqa: E402
from uhp.model.drive import spring_elongations  # noqa: E402
from uhp.model.params import Params, nominal  # noqa: E402

TARGET_THROUGHPUT = 2e6  # samples/s, one core
TARGET_RATIO = 200.0
TOL_P_CN = 1e-6  # m
TOL_F_TR = 1e-4  # N
MIN_BASELINE_TIME = 0.5  # s per call, for a baseline figure that timer and noise do not dominate


# ---------------------------------------------------------------------------------------------
# inputs


def draw_inputs(p: Params, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """``n`` valid samples: true ``P_Tr`` (n, 3), ``q_m`` (n, 2), ``n_SA``, ``n_SB`` (n,)."""
    l3, r = p.pantograph.l3, p.drive.r_p1
    n_max = p.drive.n_max * (1.0 - 1e-9)  # stay clear of the flag threshold by rounding
    P_out, q_out = [], []
    have = 0
    while have < n:
        m = n - have
        rad = p.r_Tr_max * np.sqrt(rng.random(m))
        th = rng.uniform(0.0, 2.0 * np.pi, m)
        x, y = rad * np.cos(th), rad * np.sin(th)
        P = np.stack([x, y, l3 - np.sqrt(l3 * l3 - x * x - y * y)], axis=-1)
        # n_i = g_i(P_Tr) + s_i r_p1 q_mj: A (+q1), C (-q1), B (+q2), D (-q2).
        g = spring_elongations(p, P, np.zeros((m, 2)))
        lo1 = np.maximum(-n_max - g[:, 0], g[:, 2] - n_max) / r
        hi1 = np.minimum(n_max - g[:, 0], g[:, 2] + n_max) / r
        lo2 = np.maximum(-n_max - g[:, 1], g[:, 3] - n_max) / r
        hi2 = np.minimum(n_max - g[:, 1], g[:, 3] + n_max) / r
        q = np.stack([rng.uniform(lo1, hi1), rng.uniform(lo2, hi2)], axis=-1)
        nS = spring_elongations(p, P, q)
        ok = (lo1 < hi1) & (lo2 < hi2) & np.all(np.abs(nS) < p.drive.n_max, axis=-1)
        P_out.append(P[ok])
        q_out.append(q[ok])
        have += int(ok.sum())
    P = np.concatenate(P_out)[:n]
    q = np.concatenate(q_out)[:n]
    nS = spring_elongations(p, P, q)
    return P, q, np.ascontiguousarray(nS[:, 0]), np.ascontiguousarray(nS[:, 1])


# ---------------------------------------------------------------------------------------------
# baseline: per-sample fsolve, written from spec §2-3 with `math`


def _cable_table(p: Params) -> list[tuple]:
    """Spec §2 table: (s axis, s_c, r, sigma, motor, s_i, L0, k) for A, B, C, D."""
    d = p.drive
    k = d.k_S
    return [
        (0, -d.l1, d.r_p1, +1.0, 0, +1.0, d.l1, k[0]),  # A: xz plane, actuated pulley
        (1, +d.l1, d.r_p1, -1.0, 1, +1.0, d.l1, k[1]),  # B: yz plane, actuated pulley
        (0, +d.l2, d.r_p2, -1.0, 0, -1.0, d.l2, k[2]),  # C: xz plane, idler
        (1, -d.l2, d.r_p2, +1.0, 1, -1.0, d.l2, k[3]),  # D: yz plane, idler
    ]


def _cable_py(cab: tuple, r_p1: float, P: tuple, q: tuple) -> tuple[float, tuple]:
    """Spring elongation ``n_i`` and span ``l_i = P_Tr - P_i`` of one cable (spec §2)."""
    axis, s_c, r, sigma, motor, s_i, L0, _ = cab
    s, z = P[axis], P[2]
    d_s, d_z = s - s_c, z + r
    D = math.hypot(d_s, d_z)
    theta = math.atan2(d_s, d_z) - sigma * math.acos(r / D)
    t_s = s_c + r * math.sin(theta)  # tangent point P_i in (s, z)
    t_z = -r + r * math.cos(theta)
    Pi = [0.0, 0.0, t_z]
    Pi[axis] = t_s
    l = (P[0] - Pi[0], P[1] - Pi[1], P[2] - Pi[2])
    L = math.sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2])
    n = L + r * sigma * theta + s_i * r_p1 * q[motor] - L0
    return n, l


def _cable_grad_py(cab: tuple, P: tuple) -> tuple[float, float, float]:
    """``∂n_i/∂P_Tr`` of one cable (spec §2, the gradient form's ``-Σ T_i ∂n_i/∂P_Tr``), by
    hand from ``n = |l| + r sigma theta``: ``|l|² = D² - r² + u²`` and ``theta = atan2(d_s,
    d_z) - sigma acos(r / D)`` in the pulley plane, ``u`` the out-of-plane coordinate."""
    axis, s_c, r, sigma = cab[:4]
    s, z, u = P[axis], P[2], P[1 - axis]
    d_s, d_z = s - s_c, z + r
    D2 = d_s * d_s + d_z * d_z
    rho = math.sqrt(D2 - r * r)
    L = math.sqrt(rho * rho + u * u)
    a = 1.0 / L - r * r / (D2 * rho)  # d|l|/dd = d/L, d(r sigma theta)/dd: the rest
    g_s = d_s * a + sigma * r * d_z / D2
    g_z = d_z * a - sigma * r * d_s / D2
    g = [0.0, 0.0, g_z]
    g[axis], g[1 - axis] = g_s, u / L
    return g[0], g[1], g[2]


def baseline_chain(p: Params, q_m: np.ndarray, n_SA: np.ndarray, n_SB: np.ndarray) -> dict:
    """The whole chain, sample by sample, with ``fsolve`` for ``P_Tr``.

    Returns arrays keyed ``P_Tr``, ``n_S``, ``F_Tr``, ``tau_S``, ``ang`` (``alpha, phi1, phi2,
    phi3``), ``P_H``, ``P_Cn``, and ``nfev``, the total number of ``fsolve`` evaluations.
    """
    d, pp = p.drive, p.pantograph
    cables = _cable_table(p)
    l3, r_p1, T0 = pp.l3, d.r_p1, d.T0
    L_G = pp.l4 + pp.d1 + pp.l6
    L_C = pp.l4 + pp.d1 + pp.l7
    c = L_C / l3
    l8, l9, l10 = pp.l8, pp.l9, pp.l10
    N = len(n_SA)
    out = {
        k: np.empty((N, m))
        for k, m in (("P_Tr", 3), ("n_S", 4), ("F_Tr", 3), ("tau_S", 2), ("ang", 4))
    }
    out["P_H"] = np.empty((N, 3))
    out["P_Cn"] = np.empty((N, 3))
    nfev = 0

    for i in range(N):
        q = (float(q_m[i, 0]), float(q_m[i, 1]))
        nA, nB = float(n_SA[i]), float(n_SB[i])

        def equations(v, q=q, nA=nA, nB=nB):
            P = (v[0], v[1], v[2])
            return [
                _cable_py(cables[0], r_p1, P, q)[0] - nA,  # Eq 5, cable A
                _cable_py(cables[1], r_p1, P, q)[0] - nB,  # Eq 5, cable B
                v[2] - (l3 - math.sqrt(l3 * l3 - v[0] * v[0] - v[1] * v[1])),  # Eq 9
            ]

        x0 = nA - r_p1 * q[0]  # linear guess (spec §2)
        y0 = r_p1 * q[1] - nB
        z0 = l3 - math.sqrt(l3 * l3 - x0 * x0 - y0 * y0)
        sol, info, ier, msg = fsolve(equations, [x0, y0, z0], full_output=True)
        if ier != 1:
            raise RuntimeError(f"baseline fsolve failed at sample {i}: {msg}")
        nfev += info["nfev"]
        P = (float(sol[0]), float(sol[1]), float(sol[2]))
        x, y, z = P

        # Lower springs, tensions, gradient-form F_Tr, tau_S (spec §2).
        F = [0.0, 0.0, 0.0]
        T = []
        for j, cab in enumerate(cables):
            n, _ = _cable_py(cab, r_p1, P, q)
            out["n_S"][i, j] = n
            t = T0 + cab[7] * n
            T.append(t)
            g = _cable_grad_py(cab, P)
            for a in range(3):
                F[a] -= t * g[a]
        tau1 = r_p1 * (T[0] - T[2])
        tau2 = r_p1 * (T[1] - T[3])

        # Pantograph (spec §3): plane angles, four-bar in plane coordinates (y, w), P_Cn.
        alpha = math.atan2(-x, l3 - z)
        phi1 = math.atan2(-y, math.sqrt(x * x + (l3 - z) ** 2))
        yG, wG = L_G * math.sin(phi1), L_G * math.cos(phi1)
        ey, ew = l10 - yG, 0.0 - wG  # G -> I
        dGI = math.hypot(ey, ew)
        a_ = (l8 * l8 - l9 * l9 + dGI * dGI) / (2.0 * dGI)
        h = math.sqrt(l8 * l8 - a_ * a_)
        my, mw = yG + a_ * ey / dGI, wG + a_ * ew / dGI
        side_E = ey * (0.0 - wG) - ew * (0.0 - yG)  # cross(I - G, E - G), E = (0, 0)
        for sgn in (1.0, -1.0):
            yH, wH = my - sgn * h * ew / dGI, mw + sgn * h * ey / dGI
            side_H = ey * (wH - wG) - ew * (yH - yG)
            if side_H * side_E < 0.0:  # the branch opposite to P_E across P_I-P_G
                break
        else:
            raise RuntimeError(f"baseline four-bar: no branch opposite to P_E at sample {i}")
        phi2 = math.atan2(yH - l10, wH)  # Eq 36 corrected
        phi3 = math.atan((wG - wH) / (yG - yH))  # Eq 37

        out["P_Tr"][i] = P
        out["F_Tr"][i] = F
        out["tau_S"][i] = (tau1, tau2)
        out["ang"][i] = (alpha, phi1, phi2, phi3)
        out["P_H"][i] = (wH * math.sin(alpha), yH, l3 + wH * math.cos(alpha))
        out["P_Cn"][i] = (-c * x, -c * y, -c * z + l3 + L_C)
    out["nfev"] = nfev
    return out


# ---------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="samples for uhp (default 1e6)")
    ap.add_argument(
        "--baseline-n", type=int, default=20_000, help="baseline subset (default 2e4, < 2 s a call)"
    )
    ap.add_argument(
        "--repeats", type=int, default=7, help="timed repeats, uhp and baseline (default 7)"
    )
    ap.add_argument("--seed", type=int, default=20240607)
    args = ap.parse_args(argv)
    if args.n < 1 or not 1 <= args.baseline_n <= args.n or args.repeats < 1:
        ap.error("need n >= 1, 1 <= baseline-n <= n and repeats >= 1")

    p = nominal()
    rng = np.random.default_rng(args.seed)
    P_true, q_m, n_SA, n_SB = draw_inputs(p, args.n, rng)
    print(f"samples: {args.n} (uhp), {args.baseline_n} (baseline subset); nominal parameters")
    print("threads: 1 (NUMBA/OMP/OPENBLAS/MKL/NUMEXPR_NUM_THREADS=1)")

    tu = time_call(lambda: estimate_kinematics(p, q_m, n_SA, n_SB), args.repeats)
    est = tu.result
    thr_uhp = args.n / tu.median
    bad = np.count_nonzero(est.flags)
    print(
        f"uhp: {tu.describe()} -> {thr_uhp / 1e6:.3f} M samples/s "
        f"({tu.median / args.n * 1e9:.0f} ns/sample)"
    )
    print(
        f"uhp: flagged samples {bad}; max |P_Tr - true| = {np.abs(est.P_Tr - P_true).max():.2e} m"
    )

    # Baseline on a random subset.
    idx = np.sort(rng.choice(args.n, size=args.baseline_n, replace=False))
    qs, nAs, nBs = q_m[idx], n_SA[idx], n_SB[idx]
    tb = time_call(lambda: baseline_chain(p, qs, nAs, nBs), args.repeats)
    base = tb.result
    thr_base = args.baseline_n / tb.median
    print(
        f"baseline, {args.baseline_n} samples: {tb.describe()} -> "
        f"{thr_base:.0f} samples/s ({tb.median / args.baseline_n * 1e6:.1f} us/sample, "
        f"{base['nfev'] / args.baseline_n:.1f} fsolve evaluations/sample)"
    )
    if tb.median < MIN_BASELINE_TIME:
        print(f"note: a baseline call took less than {MIN_BASELINE_TIME} s, its figure is noisy")

    # Agreement on the subset.
    ang_u = np.stack([est.alpha, est.phi1, est.phi2, est.phi3], axis=-1)[idx]
    rows = [  # name, unit, uhp, baseline
        ("P_Cn", "m", est.P_Cn[idx], base["P_Cn"]),
        ("F_Tr", "N", est.F_Tr[idx], base["F_Tr"]),
        ("P_Tr", "m", est.P_Tr[idx], base["P_Tr"]),
        ("n_S", "m", est.n_S[idx], base["n_S"]),
        ("tau_S", "N m", est.tau_S[idx], base["tau_S"]),
        ("alpha, phi1..3", "rad", ang_u, base["ang"]),
        ("P_H", "m", est.P_H[idx], base["P_H"]),
    ]
    diffs = {name: float(np.abs(u - b).max()) for name, _, u, b in rows}
    print("agreement uhp vs baseline (max abs difference on the subset):")
    for name, unit, _, _ in rows:
        print(f"  {name:>15}: {diffs[name]:.3e} {unit}")

    failures = []
    if bad:
        failures.append(f"uhp flagged {bad} of the valid input samples")
    # `not <=` so that NaN fails too.
    if not diffs["P_Cn"] <= TOL_P_CN:
        failures.append(f"max |dP_Cn| = {diffs['P_Cn']:.3e} m > {TOL_P_CN} m")
    if not diffs["F_Tr"] <= TOL_F_TR:
        failures.append(f"max |dF_Tr| = {diffs['F_Tr']:.3e} N > {TOL_F_TR} N")
    if failures:
        for f in failures:
            print(f"FAIL: {f}", file=sys.stderr)
        return 1

    ratio = thr_uhp / thr_base
    ok_thr = "met" if thr_uhp >= TARGET_THROUGHPUT else "NOT met"
    ok_ratio = "met" if ratio >= TARGET_RATIO else "NOT met"
    print(f"target >= {TARGET_THROUGHPUT / 1e6:.0f} M samples/s on one core: {ok_thr}")
    print(f"target ratio >= {TARGET_RATIO:.0f}: {ok_ratio}")
    print(f"ratio: {ratio:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
