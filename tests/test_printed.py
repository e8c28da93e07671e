"""The paper's printed formulas (uhp.model.printed) against the corrected model and independent
checks.

Two kinds of test.  Those that *measure an erratum* assert that the printed form is wrong by at
least a stated amount at a stated pose (the threshold sits just below the size measured by
``scripts/errata_table.py``, so a printed form that silently became the corrected one fails).
Those that *check the correction* construct the quantity independently of the model's formula:
the cable length from a convex hull and from a constrained minimisation, tangent points from
Eqs 6-8 solved as a circle-line intersection, the projection factor from the span vector.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar
from scipy.spatial import ConvexHull

from conftest import NOMINAL, angles, drum, fractions, on_sphere, workspace_xy
from uhp.model import drive, pantograph, printed

P_MAX = NOMINAL.r_Tr_max  # workspace radius at P_Tr, 46.875 mm
ZERO_Q = np.zeros(2)

# Per-cable constants of spec §2's table, written out here rather than taken from the model.
_d = NOMINAL.drive
S_AXIS = (0, 1, 0, 1)  # in-plane coordinate s: x for A, C; y for B, D
U_AXIS = (1, 0, 1, 0)  # out-of-plane coordinate
S_C = (-_d.l1, _d.l1, _d.l2, -_d.l2)  # pulley centre's s
RAD = (_d.r_p1, _d.r_p1, _d.r_p2, _d.r_p2)
SIGMA = (1, -1, -1, 1)  # +1 when P_Tr is on the +s side of the pulley
L0 = (_d.l1, _d.l1, _d.l2, _d.l2)


def _P(x: float, y: float) -> np.ndarray:
    return on_sphere(NOMINAL, np.array([x, y]))


def _in_plane(i: int, P: np.ndarray) -> tuple[np.ndarray, float]:
    """``d = (s - s_c, z + r)`` of ``P_Tr`` relative to cable ``i``'s pulley, and ``u``."""
    return np.array([P[S_AXIS[i]] - S_C[i], P[2] + RAD[i]]), float(P[U_AXIS[i]])


# ----------------------------------------------------------------- independent cable lengths


def hull_cable_length(i: int, P: np.ndarray, n_poly: int = 200_000) -> float:
    """Length of cable ``i`` from a fixed point of its pulley to an in-plane ``P_Tr``.

    The taut cable over a convex pulley is the upper boundary of the convex hull of the pulley
    and ``P_Tr``; the pulley is a regular polygon of ``n_poly`` vertices and the fixed point is
    the pulley's far side (the leftmost point for A and D, the rightmost for B and C, a
    quarter turn from the rest tangent point at the top).  No tangent formula is used.  The
    polygon shortens the arc by ``r·(pi/2)·(2 pi/n_poly)²/24`` ≈ 1e-12 m and misplaces the
    departure point by less than an edge, which changes the length at second order only.
    """
    r, sig = RAD[i], SIGMA[i]
    t = 2.0 * np.pi * np.arange(n_poly) / n_poly
    d, u = _in_plane(i, P)
    assert u == 0.0, "the hull construction is planar"
    pts = np.vstack([np.stack([r * np.sin(t), r * np.cos(t)], axis=-1), d])  # centre at 0
    v = list(ConvexHull(pts).vertices)  # counter-clockwise in (s, z)
    i_far = 3 * n_poly // 4 if sig > 0 else n_poly // 4  # s = -r or s = +r
    i_P = n_poly
    # counter-clockwise from the right-hand end over the top to the left-hand end
    start, stop = (i_P, i_far) if sig > 0 else (i_far, i_P)
    k, m = v.index(start), v.index(stop)
    path = pts[np.roll(v, -k)[: (m - k) % len(v) + 1]]  # the hull's vertices, start to stop
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=-1)))


def shortest_cable(i: int, P: np.ndarray) -> tuple[float, float]:
    """Wrap angle and length of cable ``i`` by minimising its path length (scipy).

    The path is the arc from the rest tangent point (the pulley top, ``theta = 0``) to the
    departure angle ``theta``, of signed length ``r sigma theta``, and then the straight span to
    ``P_Tr`` (3D).  Unconstrained, this length has no minimum: unwrapping always shortens it
    (its derivative in ``sigma theta`` is ``r (1 - sigma d·e'(theta)/|span|) >= 0``) while the
    straight part cuts into the pulley.  The taut cable is the shortest path that does not: the
    span must leave the rim outwards, ``g = (P_Tr - P(theta))·e(theta) >= 0``.  That condition
    enters as an exact penalty ``M·max(0, -g)`` (exact because ``M = 10`` exceeds the
    multiplier, ``|dlength/dtheta| / |dg/dtheta| <= 2 r / rho ≈ 0.1``), and the penalised length
    is minimised by golden-section search from the bracket ``(-0.5, 0, 0.5)`` rad (the tangent
    points are within ±0.04 rad; the function is unimodal there).  Golden section, unlike
    Brent, does not stall where the length is flat on the feasible side.

    Returns
    -------
    wrap : float
        ``sigma theta`` at the minimum [rad].
    length : float
        Minimum path length minus its rest value ``L0`` [m]: the spring elongation at
        ``q_m = 0`` if the corrected formula is right.
    """
    r, sig = RAD[i], SIGMA[i]
    d, u = _in_plane(i, P)

    def path(t: float) -> float:
        e = np.array([np.sin(t), np.cos(t)])
        return r * sig * t + float(np.hypot(np.linalg.norm(d - r * e), u))

    def penalised(t: float) -> float:
        g = d[0] * np.sin(t) + d[1] * np.cos(t) - r
        return path(t) + 10.0 * max(0.0, -g)

    res = minimize_scalar(penalised, bracket=(-0.5, 0.0, 0.5), method="golden",
                          options={"xtol": 1e-12})  # fmt: skip
    assert res.success
    return sig * float(res.x), path(float(res.x)) - L0[i]


@pytest.mark.parametrize("i", range(4), ids="ABCD")
@pytest.mark.parametrize("s", [-P_MAX, -0.02, 0.0, 0.013, P_MAX])
def test_corrected_spring_length_matches_convex_hull(i, s):
    """Cable in its pulley plane (the other coordinate 0): model n = hull length, exactly.

    Tolerance 1e-10 m: the polygon's error is ~1e-12 m, the printed error at these poses is
    2 r theta ≈ 0.1-1 mm.  At s = 0 (P0) both are zero.
    """
    P = _P(s, 0.0) if S_AXIS[i] == 0 else _P(0.0, s)
    r = RAD[i]
    n_hull = hull_cable_length(i, P) - r * np.pi / 2 - L0[i]
    n_model = drive.spring_elongations(NOMINAL, P, ZERO_Q)[i]
    assert abs(n_model - n_hull) < 1e-10
    if s != 0.0:
        wrap = drive.cable_geometry(NOMINAL, P).wrap[i]
        assert abs(wrap) > 1e-3  # z_Tr > 0 moves the tangent point: the wrap term matters
        # the printed forms of A (Eq 3) and C (Eq 15) have the opposite wrap sign
        n_pr = printed.spring_elongations_printed(NOMINAL, P, ZERO_Q)[i]
        if i in (0, 2):
            assert abs(n_pr - n_hull) > 1.9 * r * abs(wrap)


@settings(max_examples=25)
@given(fractions, angles)
def test_corrected_spring_length_is_the_shortest_cable(rho, th):
    """Anywhere in the workspace (3D spans): model n and wrap = shortest cable.

    Tolerance on the length 1e-13 m (measured over 6000 cables: 2e-16 m), far below the
    printed errors (2 r theta, up to 1 mm).  The angle is pinned by the length only as well as
    the length varies with it: with the span ``u`` out of the pulley plane the slope beyond
    the tangent point is ``r (1 - rho/|l|)``, so for ``|u| >= 1 mm`` the angle is found to
    1e-9 rad (tolerance 1e-8); in the plane the length is flat to third order, ``~0.02 m/rad³
    · dtheta³``, and the angle is resolved only to ~1e-5 rad (tolerance 1e-4).
    """
    P = on_sphere(NOMINAL, workspace_xy(rho, th))
    n_model = drive.spring_elongations(NOMINAL, P, ZERO_Q)
    wrap_model = drive.cable_geometry(NOMINAL, P).wrap
    for i in range(4):
        wrap, n_min = shortest_cable(i, P)
        assert abs(n_min - n_model[i]) < 1e-13
        tol = 1e-8 if abs(P[U_AXIS[i]]) >= 1e-3 else 1e-4
        assert abs(wrap - wrap_model[i]) < tol


def test_wrap_sign_by_minimisation_at_a_raised_pose():
    """Erratum 1 (sign of the wrap term), cable A, at the pose of its largest printed error.

    With ``z_Tr = 5.6 mm`` the tangent point moves away from ``P_Tr`` (less wrap,
    ``theta_A = -0.027 rad``); the shortest cable agrees with ``+theta_A`` and not with the
    printed ``-theta_A``, which is 0.548 mm off (threshold 0.5 mm).
    """
    P = _P(-P_MAX, 0.0)
    wrap, n_min = shortest_cable(0, P)
    assert wrap < -0.02
    assert abs(n_min - drive.spring_elongations(NOMINAL, P, ZERO_Q)[0]) < 1e-13
    assert abs(n_min - printed.spring_elongations_printed(NOMINAL, P, ZERO_Q)[0]) > 0.5e-3


# ------------------------------------------------------------- erratum 1-3: spring lengths


def test_printed_eq3_cable_A_is_wrong_where_theta_is_not_zero():
    """Erratum 1: at P_Tr = (-46.9, 0, 5.57) mm the printed n_SA is 0.548 mm off (> 0.5 mm);
    at the rest pose (theta_A = 0) it is right."""
    P = _P(-P_MAX, 0.0)
    assert P[2] > 5e-3
    q = np.array([0.7, -1.2])
    err = printed.spring_elongations_printed(NOMINAL, P, q) - drive.spring_elongations(
        NOMINAL, P, q
    )
    assert abs(err[0]) > 0.5e-3
    rest = printed.spring_elongations_printed(NOMINAL, np.zeros(3), ZERO_Q)
    np.testing.assert_allclose(rest, 0.0, atol=1e-15)


@given(fractions, angles, drum, drum)
def test_printed_spring_lengths_differ_by_exactly_one_erratum_each(rho, th, q1, q2):
    """A: -2 r_p1 theta_A; B: none (Eq 3 is right for B); C: +2 r_p2 theta_C; D: through
    |P_Tr + P_D| only.  Rounding level 1e-15 m."""
    p = NOMINAL
    P = on_sphere(p, workspace_xy(rho, th))
    q = np.array([q1, q2])
    n, n_pr = drive.spring_elongations(p, P, q), printed.spring_elongations_printed(p, P, q)
    g = drive.cable_geometry(p, P)
    theta = g.wrap * np.array(SIGMA)  # the paper's theta_i
    # theta_printed works from P_i - centre: rounding of s_c (0.25 m) over r (0.01 m), 6e-15
    np.testing.assert_allclose(printed.theta_printed(p, P), theta, rtol=0, atol=2e-14)
    assert abs(n_pr[0] - n[0] + 2 * p.drive.r_p1 * theta[0]) < 1e-15
    assert abs(n_pr[1] - n[1]) < 1e-15
    assert abs(n_pr[2] - n[2] - 2 * p.drive.r_p2 * theta[2]) < 1e-15
    l_D_printed = np.linalg.norm(P + g.P_i[3])
    assert abs(n_pr[3] - n[3] - (l_D_printed - g.length[3])) < 1e-15


def test_printed_eq15_cable_C_is_wrong():
    """Erratum 2: at P_Tr = (+46.9, 0, 5.57) mm, n_SC is 1.09 mm off (threshold 1 mm)."""
    P = _P(P_MAX, 0.0)
    err = printed.spring_elongations_printed(NOMINAL, P, ZERO_Q) - drive.spring_elongations(
        NOMINAL, P, ZERO_Q
    )
    assert abs(err[2]) > 1.0e-3


def test_printed_eq11_cable_D_is_far_off():
    """Erratum 3: l_D = P_Tr + P_D.  At y_Tr = +46.9 mm n_SD is 93.7 mm off (> 10 mm; ≈ 2 y)."""
    P = _P(0.0, P_MAX)
    err = printed.spring_elongations_printed(NOMINAL, P, ZERO_Q) - drive.spring_elongations(
        NOMINAL, P, ZERO_Q
    )
    assert abs(err[3]) > 90e-3


@given(fractions, angles)
def test_printed_eq11_error_is_the_parallelogram_term(rho, th):
    """|a + b| - |a - b| = 4 a·b / (|a + b| + |a - b|) with a = P_Tr, b = P_D ≈ (0, -l2, 0):
    the printed n_SD is off by ≈ -2 y_Tr (1e-15 m).  Since (|a + b| + |a - b|)² <= 4(|a|² +
    |b|²), the error is at least 2|a·b| / sqrt(|a|² + |b|²) ≈ 1.95 |y_Tr|: beyond |y_Tr| =
    5.5 mm it exceeds 10 mm."""
    P = on_sphere(NOMINAL, workspace_xy(rho, th))
    err = printed.spring_elongations_printed(NOMINAL, P, ZERO_Q)[3]
    err -= drive.spring_elongations(NOMINAL, P, ZERO_Q)[3]
    P_D = drive.cable_geometry(NOMINAL, P).P_i[3]
    expected = 4 * (P @ P_D) / (np.linalg.norm(P + P_D) + np.linalg.norm(P - P_D))
    assert abs(err - expected) < 1e-15
    if abs(P[1]) > 5.5e-3:
        assert abs(err) > 10e-3


def _tangent_points_eqs_6_8(i: int, P: np.ndarray) -> np.ndarray:
    """Eqs 6-8 / 12-14 solved directly: ``|a| = r`` and ``a·(d - a) = 0`` give ``a·d = r²``,
    ``a = (r²/D²) d ± (r rho/D²) (d_z, -d_s)``; the upper tangent is the one with larger z."""
    d, _ = _in_plane(i, P)
    r = RAD[i]
    D2 = d @ d
    rho = np.sqrt(D2 - r * r)
    perp = np.array([d[1], -d[0]])
    cands = [(r * r / D2) * d + sgn * (r * rho / D2) * perp for sgn in (1.0, -1.0)]
    a = max(cands, key=lambda c: c[1])
    out = np.zeros(3)
    out[S_AXIS[i]] = S_C[i] + a[0]
    out[2] = a[1] - r
    return out


@given(fractions, angles)
def test_printed_tangent_points_are_the_models(rho, th):
    """The module takes P_i from the model because Eqs 6-8, 12-14 coincide with spec §2: the
    circle-line intersection of those equations gives the same points (to 1e-15 m)."""
    P = on_sphere(NOMINAL, workspace_xy(rho, th))
    P_i = drive.cable_geometry(NOMINAL, P).P_i
    for i in range(4):
        np.testing.assert_allclose(_tangent_points_eqs_6_8(i, P), P_i[i], atol=1e-15)


def test_printed_forward_solve_misplaces_the_handle():
    """Erratum 1 at the handle: the printed Eqs 3-9 fed with true readings put P_Cn 1.92 mm
    off at (-45.7, 10.5) mm (threshold 1.8 mm), and they invert their own readings exactly."""
    p = NOMINAL
    P = _P(-45.7e-3, 10.5e-3)
    q = np.array([0.4, -0.3])
    n = drive.spring_elongations(p, P, q)
    P_pr = printed.solve_transmission_point_printed(p, q, n[0], n[1])
    assert p.c * np.linalg.norm(P_pr - P) > 1.8e-3
    n_pr = printed.spring_elongations_printed(p, P, q)
    P_back = printed.solve_transmission_point_printed(p, q, n_pr[0], n_pr[1])
    np.testing.assert_allclose(P_back, P, atol=1e-13)


# -------------------------------------------------------------- errata 4-6: forces, torques


@given(fractions, angles, drum, drum)
def test_printed_eq27_reverses_the_lower_cables(rho, th, q1, q2):
    """Erratum 4: Eq 27 = span form with T = k n for A, B and T = -k n for C, D (1e-9 N)."""
    p = NOMINAL
    P = on_sphere(p, workspace_xy(rho, th))
    n = drive.spring_elongations(p, P, np.array([q1, q2]))
    kn = np.asarray(p.drive.k_S) * n
    expected = drive.transmission_force_span(p, P, kn * np.array([1.0, 1.0, -1.0, -1.0]))
    np.testing.assert_allclose(printed.transmission_force_printed(p, P, n), expected, atol=1e-9)


def test_printed_eq27_error_size():
    """Erratum 4: at P0 with n_SC = n_SD = 30 mm (the lower springs at full stroke) the printed
    force is off by 2 k n sqrt(2) = 339 N (threshold 330 N; the workspace maximum is 384 N)."""
    p = NOMINAL
    n = np.array([0.0, 0.0, 0.03, 0.03])
    err = printed.transmission_force_printed(p, np.zeros(3), n)
    err -= drive.transmission_force_span(p, np.zeros(3), np.asarray(p.drive.k_S) * n)
    assert np.linalg.norm(err) > 330.0


def test_printed_eq23_torque_is_a_sum_not_a_difference():
    """Erratum 5: at P0 (factor 1) with n_SA = -30 mm, n_SC = +30 mm the printed torque is 0
    and the spring torque r_p1 (T_A - T_C) is -2.4 N·m: off by the full scale (> 2.3 N·m).
    Eq 20 read with magnitudes is 4.8 N·m off there."""
    p = NOMINAL
    n = np.array([-0.03, 0.0, 0.03, 0.0])
    tau = drive.spring_torques(p, np.asarray(p.drive.k_S) * n)
    tau23 = printed.spring_torques_printed(p, np.zeros(3), n)
    tau20 = printed.spring_torques_printed(p, np.zeros(3), n, form="eq20")
    assert abs(tau23[0] - tau[0]) > 2.3
    assert abs(tau20[0] - tau[0]) > 4.7
    with pytest.raises(ValueError, match="form"):
        printed.spring_torques_printed(p, np.zeros(3), n, form="eq21")


@given(fractions, angles)
def test_projection_factor_is_the_span_projection_on_the_sea_plane(rho, th):
    """Erratum 6: Eq 23's factor equals |l̂| projected on the SEA plane (xz for A, C; yz for
    B, D), computed here from the span vectors (1e-12)."""
    p = NOMINAL
    P = on_sphere(p, workspace_xy(rho, th))
    l = drive.cable_geometry(p, P).l
    lhat = l / np.linalg.norm(l, axis=-1, keepdims=True)
    proj = np.array([np.hypot(lhat[i, S_AXIS[i]], lhat[i, 2]) for i in range(4)])
    np.testing.assert_allclose(printed.projection_factor(p, P), proj, atol=1e-12)


def test_projection_factor_size_at_the_workspace_edge():
    """Erratum 6: at (0, +46.9) mm cable A's factor is 1 - 1.71 % (threshold 1.5 %); on the
    SEA axis (y = 0) it is 1."""
    f = printed.projection_factor(NOMINAL, _P(0.0, P_MAX))
    assert 1.0 - f[0] > 0.015
    assert abs(printed.projection_factor(NOMINAL, _P(-P_MAX, 0.0))[0] - 1.0) < 1e-15


@given(fractions, angles)
def test_printed_arctan_equals_atan2_in_the_workspace(rho, th):
    """Erratum 8 has no effect inside the workspace: every denominator is positive (1e-14)."""
    p = NOMINAL
    P = on_sphere(p, workspace_xy(rho, th))
    b, d = drive.cable_angles(p, P)
    bp, dp = printed.cable_angles_printed(p, P)
    np.testing.assert_allclose(bp, b, atol=1e-14)
    np.testing.assert_allclose(dp, d, atol=1e-14)


# ------------------------------------------------------------- errata 10-13: Pantograph


@given(fractions, angles)
def test_printed_eq29_forms_agree_only_with_l5_equal_l3_plus_l4(rho, th):
    """Erratum 10: the first form of Eq 29 is the model's P_Cn when l5 = l3 + l4 (1e-15 m), and
    a 1 mm error in l5 moves P_Cn by 1 mm·|P_E - P_Tr|/l3 = 1 mm."""
    p = NOMINAL
    pp = p.pantograph
    P = on_sphere(p, workspace_xy(rho, th))
    model = pantograph.contact_from_transmission(p, P)
    np.testing.assert_allclose(printed.contact_point_printed(p, P), model, atol=1e-15)
    off = printed.contact_point_printed(p, P, l5=pp.l3 + pp.l4 + 1e-3)
    assert abs(np.linalg.norm(off - model) - 1e-3) < 1e-12


@given(fractions, angles)
def test_printed_eq35_flips_phi1(rho, th):
    """Erratum 12 (unsigned w): the printed phi1 is exactly -phi1 (1e-15 rad)."""
    P = on_sphere(NOMINAL, workspace_xy(rho, th))
    _, phi1 = pantograph.plane_angles(NOMINAL, P)
    assert abs(printed.phi1_printed(NOMINAL, P) + phi1) < 1e-15


def test_printed_eq35_error_size():
    """At y_Tr = 46.9 mm the printed phi1 is 2·13.55° = 27.1° off (threshold 27°)."""
    P = _P(0.0, P_MAX)
    _, phi1 = pantograph.plane_angles(NOMINAL, P)
    assert np.degrees(abs(printed.phi1_printed(NOMINAL, P) - phi1)) > 27.0


@given(fractions, angles)
def test_printed_eq36_and_eq38_are_far_off_everywhere(rho, th):
    """Errata 11-12: phi2 with +l10 is 37.9-52.5° off over the workspace (threshold 37°);
    phi3 without parentheses 25.5-27.4° off (threshold 25°).  Restoring the parentheses of
    Eq 38 gives the model's phi3 (1e-12 rad): the parentheses are the whole erratum."""
    p = NOMINAL
    pp = p.pantograph
    P = on_sphere(p, workspace_xy(rho, th))
    stt = pantograph.pantograph_kinematics(p, P)
    H = pantograph.fourbar(p, stt.phi1).H
    assert np.degrees(abs(printed.phi2_printed(p, H) - stt.phi2)) > 37.0
    assert np.degrees(abs(printed.phi3_printed(p, P, H) - stt.phi3)) > 25.0
    rho_w = np.hypot(P[0], pp.l3 - P[2])
    phi3_paren = np.arctan((pp.l3 * H[1] - p.L_G * rho_w) / (pp.l3 * H[0] + p.L_G * P[1]))
    assert abs(phi3_paren - stt.phi3) < 1e-12


def _omega_spec(alpha, alpha_dot, rate):
    """Spec §3: omega = alpha' e_y + rate n, n = e_w x e_y = (-cos alpha, 0, sin alpha)."""
    n = np.array([-np.cos(alpha), 0.0, np.sin(alpha)])
    return alpha_dot * np.array([0.0, 1.0, 0.0]) + rate * n


@given(st.floats(-0.25, 0.25), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_printed_omega_is_the_spec_omega_at_minus_alpha(alpha, alpha_dot, phi_dot, phi3_dot):
    """Erratum 13: the printed omega of E1-E3, E5 is the spec's at (-alpha, -alpha'); E4's
    (printed with +phi3') is the spec's (with -phi3') at (-alpha, -alpha', -phi3').  Where
    alpha' != 0 the printed omega is wrong by at least 2|alpha'|."""
    w = printed.omega_printed(alpha, alpha_dot, phi_dot)
    np.testing.assert_allclose(w, _omega_spec(-alpha, -alpha_dot, phi_dot), atol=1e-15)
    w4 = printed.omega_printed(alpha, alpha_dot, phi3_dot)
    np.testing.assert_allclose(w4, _omega_spec(-alpha, -alpha_dot, phi3_dot), atol=1e-15)
    err = np.linalg.norm(w - _omega_spec(alpha, alpha_dot, phi_dot))
    assert err >= 2.0 * abs(alpha_dot) - 1e-12


# --------------------------------------------------------------------------- housekeeping


def test_printed_functions_broadcast_over_samples():
    """Leading sample axes of any shape, as in the model modules."""
    p = NOMINAL
    P = np.stack([_P(0.01, -0.02), _P(-0.03, 0.01), _P(0.0, 0.04)]).reshape(3, 1, 3)
    q = np.linspace(-1, 1, 10).reshape(1, 5, 2)
    n = printed.spring_elongations_printed(p, P, q)
    assert n.shape == (3, 5, 4)
    np.testing.assert_array_equal(n[1, 2], printed.spring_elongations_printed(p, P[1, 0], q[0, 2]))
    assert printed.transmission_force_printed(p, P, n).shape == (3, 5, 3)
    assert printed.spring_torques_printed(p, P, n).shape == (3, 5, 2)
    assert printed.phi1_printed(p, P).shape == (3, 1)


def test_nothing_in_the_package_imports_printed():
    """The printed formulas are never used by the model."""
    src = Path(printed.__file__).parent
    for path in sorted(src.glob("**/*.py")):
        if path.name == "printed.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""] + [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            assert not any(n.split(".")[-1] == "printed" for n in names), path
