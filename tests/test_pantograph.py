"""Pantograph kinematics (spec §3): closure, branches, parallelogram case, Jacobians, inverses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from conftest import D1_ZERO, NOMINAL, angles, fractions, on_sphere, random_workspace, workspace_xy
from fd import central_jacobian, rel_err
from uhp.model import pantograph as pg
from uhp.model.flags import Flag


def _P_E(p):
    return np.array([0.0, 0.0, p.pantograph.l3])


@given(fractions, angles)
def test_angles_round_trip(rho, th):
    for p in (NOMINAL, D1_ZERO):
        P = on_sphere(p, workspace_xy(rho, th, p))
        a, f = pg.plane_angles(p, P)
        np.testing.assert_allclose(pg.P_Tr_from_angles(p, a, f), P, atol=1e-15)


@given(fractions, angles)
def test_fourbar_closes_on_the_far_branch(rho, th):
    """Loop closure (Eq 32) to 1e-12 in 3D, joints in the plane π, P_H beyond line P_I-P_G."""
    for p in (NOMINAL, D1_ZERO):
        pp = p.pantograph
        P = on_sphere(p, workspace_xy(rho, th, p))
        s = pg.pantograph_kinematics(p, P)
        assert s.flags == 0
        P_I = np.array([0.0, pp.l10, pp.l3])
        assert abs(np.linalg.norm(s.P_H - s.P_G) - pp.l8) <= 1e-12
        assert abs(np.linalg.norm(s.P_H - P_I) - pp.l9) <= 1e-12
        # P_G on the bar beyond P_E, at L_G from it
        e = (_P_E(p) - P) / pp.l3
        np.testing.assert_allclose(s.P_G, _P_E(p) + p.L_G * e, atol=1e-14)
        # every joint in the plane π: normal n = e_w x e_y = (-cos a, 0, sin a)
        n = np.array([-np.cos(s.alpha), 0.0, np.sin(s.alpha)])
        for X in (P, s.P_G, s.P_H, P_I):
            assert abs(np.dot(X - _P_E(p), n)) <= 1e-14
        # branch: P_H and P_E on opposite sides of the line P_I-P_G, within the plane
        side_H = np.dot(np.cross(P_I - s.P_G, s.P_H - s.P_G), n)
        side_E = np.dot(np.cross(P_I - s.P_G, _P_E(p) - s.P_G), n)
        assert side_H * side_E < 0
        # angle definitions: H = I + l9 (sin phi2, cos phi2) = G + l8 (cos phi3, sin phi3) in (y, w)
        fb = pg.fourbar(p, s.phi1)
        np.testing.assert_allclose(
            fb.H, [pp.l10 + pp.l9 * np.sin(s.phi2), pp.l9 * np.cos(s.phi2)], atol=1e-14
        )
        np.testing.assert_allclose(
            fb.H, fb.G + pp.l8 * np.array([np.cos(s.phi3), np.sin(s.phi3)]), atol=1e-14
        )


@given(fractions, angles)
def test_parallelogram_when_d1_is_zero(rho, th):
    p = D1_ZERO
    s = pg.pantograph_kinematics(p, on_sphere(p, workspace_xy(rho, th, p)))
    assert abs(s.phi2 - s.phi1) <= 1e-14
    assert abs(s.phi3) <= 1e-14


def test_rest_pose():
    for p in (NOMINAL, D1_ZERO):
        s = pg.pantograph_kinematics(p, np.zeros(3))
        assert s.alpha == 0.0 and s.phi1 == 0.0
        np.testing.assert_allclose(s.P_Cn, [0.0, 0.0, p.pantograph.l3 + p.L_C], atol=1e-15)
    assert pg.pantograph_kinematics(D1_ZERO, np.zeros(3)).phi3 == pytest.approx(0.0, abs=1e-15)


def test_contact_point_and_inverse_round_trip():
    """P_Cn is on the bar line beyond P_E at L_C (Eq 28), and both inverses return P_Tr."""
    for p in (NOMINAL, D1_ZERO):
        P, _ = random_workspace(p, 5000, seed=11)
        C = pg.contact_from_transmission(p, P)
        e = (_P_E(p) - P) / p.pantograph.l3
        np.testing.assert_allclose(C, _P_E(p) + p.L_C * e, atol=1e-14)
        P_back, flags = pg.transmission_from_contact(p, C)
        assert np.all(flags == 0)
        assert np.max(np.abs(P_back - P)) <= 1e-12
        P_xy, flags = pg.transmission_from_contact_xy(p, C[:, :2])
        assert np.all(flags == 0)
        assert np.max(np.abs(P_xy - P)) <= 1e-12
        assert np.max(np.abs(pg.contact_from_transmission(p, P_back) - C)) <= 1e-12


@given(fractions, angles)
def test_contact_round_trip_anywhere_in_workspace(rho, th):
    """P_Cn -> P_Tr -> P_Cn, starting from a contact point drawn over the whole disc."""
    for p in (NOMINAL, D1_ZERO):
        xy = workspace_xy(rho, th, p) * -p.c  # horizontal handle position inside r_Cn
        P, flags = pg.transmission_from_contact_xy(p, xy)
        assert flags == 0
        C = pg.contact_from_transmission(p, P)
        np.testing.assert_allclose(C[:2], xy, atol=1e-15)
        P2, flags = pg.transmission_from_contact(p, C)
        assert flags == 0 and np.max(np.abs(P2 - P)) <= 1e-12
        assert np.max(np.abs(pg.contact_from_transmission(p, P2) - C)) <= 1e-12


def test_inverse_flags_unreachable_contact_points():
    p = NOMINAL
    C = pg.contact_from_transmission(p, np.zeros(3)) + [0.0, 0.0, 0.01]  # 1 cm above its sphere
    _, flags = pg.transmission_from_contact(p, C)
    assert flags == Flag.OUTSIDE_WORKSPACE
    _, flags = pg.transmission_from_contact_xy(p, [[0.0, 0.0], [0.7, 0.0]])  # 0.7 m > c l3
    np.testing.assert_array_equal(flags, [0, Flag.OUTSIDE_WORKSPACE])


def test_workspace_flags():
    p = NOMINAL
    r = p.r_Tr_max
    P = on_sphere(p, np.array([[0.0, 0.0], [r * 0.999, 0.0], [0.0, -r * 1.01]]))
    P_off = np.array([[0.01, 0.0, 0.01]])  # not on the sphere
    np.testing.assert_array_equal(pg.workspace_flags(p, P), [0, 0, Flag.OUTSIDE_WORKSPACE])
    assert pg.workspace_flags(p, P_off)[0] == Flag.OUTSIDE_WORKSPACE


def test_fourbar_that_cannot_close_is_flagged():
    p = NOMINAL
    # |P_G - P_I| grows as phi1 goes negative: at -1.2 rad it exceeds l8 + l9.
    fb = pg.fourbar(p, np.array([0.0, -1.2]))
    np.testing.assert_array_equal(fb.flags, [0, Flag.OUTSIDE_WORKSPACE])
    assert np.all(np.isnan(fb.H[1])) and np.all(np.isfinite(fb.H[0]))


# ----------------------------------------------------------------------------- Jacobians


def test_J_x_matches_finite_differences():
    p = NOMINAL
    P, _ = random_workspace(p, 200, seed=12)
    J_fd = central_jacobian(lambda X: pg.contact_from_transmission(p, X), P, 1e-6)
    assert rel_err(np.broadcast_to(pg.J_x(p), J_fd.shape), J_fd, floor=1.0) <= 1e-9


def _random_q(p, n, seed):
    P, _ = random_workspace(p, n, seed=seed)
    return np.stack(pg.plane_angles(p, P), axis=-1)


def test_J_Tr_matches_finite_differences():
    p = NOMINAL
    q = _random_q(p, 300, 13)
    J = pg.J_Tr(p, q[:, 0], q[:, 1])
    J_fd = central_jacobian(lambda Q: pg.P_Tr_from_angles(p, Q[..., 0], Q[..., 1]), q, 1e-6)
    assert rel_err(J, J_fd, floor=1e-2) <= 1e-7


def test_J_Tr_dot_matches_finite_differences_in_time():
    p = NOMINAL
    q = _random_q(p, 300, 14)
    qd = np.random.default_rng(14).normal(0, 2.0, q.shape)
    Jd = pg.J_Tr_dot(p, q[:, 0], q[:, 1], qd[:, 0], qd[:, 1])
    dt = 1e-6
    qp, qm = q + qd * dt, q - qd * dt
    Jd_fd = (pg.J_Tr(p, qp[:, 0], qp[:, 1]) - pg.J_Tr(p, qm[:, 0], qm[:, 1])) / (2 * dt)
    assert rel_err(Jd, Jd_fd, floor=1e-2) <= 1e-7


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO], ids=["nominal", "d1_zero"])
def test_passive_jacobian_matches_finite_differences(p):
    q = _random_q(p, 300, 15)

    def passive(Q):
        fb = pg.fourbar(p, Q[..., 1])
        return np.stack([Q[..., 0], Q[..., 1], fb.phi2, fb.phi3], axis=-1)

    J, flags = pg.passive_jacobian(p, q[:, 1])
    assert np.all(flags == 0)
    assert rel_err(J, central_jacobian(passive, q, 1e-6), floor=1e-2) <= 1e-7


def test_passive_jacobian_in_P_Tr_on_the_tangent_plane():
    """Eq 41: q̇_na = J_qna Ṗ_Tr for tangent Ṗ_Tr; a radial Ṗ_Tr moves no joint."""
    p = NOMINAL
    q = _random_q(p, 300, 16)
    qd = np.random.default_rng(16).normal(0, 1.0, q.shape)
    P = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    v = np.einsum("nij,nj->ni", pg.J_Tr(p, q[:, 0], q[:, 1]), qd)  # tangent velocity
    J, flags = pg.passive_jacobian_P(p, P)
    assert np.all(flags == 0)
    dt = 1e-6

    def passive_at(Q):
        s = pg.pantograph_kinematics(p, pg.P_Tr_from_angles(p, Q[:, 0], Q[:, 1]))
        return np.stack([s.alpha, s.phi1, s.phi2, s.phi3], axis=-1)

    rates_fd = (passive_at(q + qd * dt) - passive_at(q - qd * dt)) / (2 * dt)
    assert rel_err(np.einsum("nij,nj->ni", J, v), rates_fd, floor=1e-2) <= 1e-7
    radial = P - [0.0, 0.0, p.pantograph.l3]
    assert np.max(np.abs(np.einsum("nij,nj->ni", J, radial))) <= 1e-12
