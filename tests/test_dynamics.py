"""Pantograph dynamics (spec §3): M, C, G against independent 3D constructions, energy, forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import D1_ZERO, NOMINAL, random_workspace
from fd import central_jacobian, rel_err
from uhp.model import drive
from uhp.model import dynamics as dy
from uhp.model import pantograph as pg


def _random_q(p, n, seed):
    P, _ = random_workspace(p, n, seed=seed)
    return np.stack(pg.plane_angles(p, P), axis=-1)


# ----------------------------------------------------------------------------- 3D bodies


def bodies_3d(p, q):
    """Centres of mass and body frames of E1..E5 built from the 3D joint positions alone.

    Independent of uhp.model.dynamics: only the Pantograph's position problem is used.  Returns
    ``X`` (..., 5, 3) and ``R`` (..., 5, 3, 3) with columns (bar axis, in-plane normal, plane
    normal), the principal frame of spec §5's inertias.
    """
    pp = p.pantograph
    P_Tr = pg.P_Tr_from_angles(p, q[..., 0], q[..., 1])
    s = pg.pantograph_kinematics(p, P_Tr)
    P_E = np.array([0.0, 0.0, pp.l3])
    P_I = np.array([0.0, pp.l10, pp.l3])
    e = (P_E - P_Tr) / pp.l3
    top = pp.l4 + pp.d1
    X = np.stack(
        [
            P_Tr + pp.lcm[0] * e,
            P_E + (top - pp.lcm[1]) * e,
            P_E + (top + pp.lcm[2]) * e,
            s.P_H + pp.lcm[3] * (s.P_G - s.P_H) / pp.l8,
            P_I + pp.lcm[4] * (s.P_H - P_I) / pp.l9,
        ],
        axis=-2,
    )
    n = np.cross(e, [0.0, 1.0, 0.0])
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    axes = [e, e, e, (s.P_G - s.P_H) / pp.l8, (s.P_H - P_I) / pp.l9]
    R = np.stack([np.stack([a, np.cross(n, a), n], axis=-1) for a in axes], axis=-3)
    return X, R


def kinetic_energy_3d(p, q, qd, h=1e-6):
    """Σ ½ m v² + ½ ωᵀ I ω from finite-differenced 3D positions and rotation matrices."""
    pp = p.pantograph
    Xp, Rp = bodies_3d(p, q + h * qd)
    Xm, Rm = bodies_3d(p, q - h * qd)
    _, R0 = bodies_3d(p, q)
    v = (Xp - Xm) / (2 * h)
    Rdot = (Rp - Rm) / (2 * h)
    W = Rdot @ np.swapaxes(R0, -1, -2)  # skew(ω) in the world frame
    omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
    omega_body = np.einsum("...ji,...j->...i", R0, omega)
    m = np.asarray(pp.m)
    I_E = np.asarray(pp.I_E)
    return 0.5 * np.sum(m * np.sum(v * v, -1) + np.sum(I_E * omega_body**2, -1), axis=-1)


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO], ids=["nominal", "d1_zero"])
def test_mass_matrix_against_3d_kinetic_energy(p):
    q = _random_q(p, 200, 41)
    M = dy.mass_matrix(p, q)
    # polarisation: three directions give M_aa, M_ff and the (zero) cross term
    for qd, want in [
        ([1.0, 0.0], M[:, 0, 0]),
        ([0.0, 1.0], M[:, 1, 1]),
        ([1.0, 1.0], M[:, 0, 0] + M[:, 1, 1] + 2 * M[:, 0, 1]),
    ]:
        K3 = kinetic_energy_3d(p, q, np.asarray(qd))
        assert rel_err(0.5 * want, K3, floor=1e-6) <= 1e-8
    np.testing.assert_array_equal(M[:, 0, 1], 0.0)


def test_rotation_frames_are_orthonormal_and_rates_match_the_spec():
    """E4 turns at -phi3' about n and E5 at phi2' (spec §3, erratum 13), from 3D frames."""
    p = NOMINAL
    q = _random_q(p, 50, 42)
    _, R = bodies_3d(p, q)
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14
    )
    h = 1e-6
    qd = np.array([0.0, 1.0])
    _, Rp = bodies_3d(p, q + h * qd)
    _, Rm = bodies_3d(p, q - h * qd)
    W = ((Rp - Rm) / (2 * h)) @ np.swapaxes(R, -1, -2)
    omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
    n = R[:, 0, :, 2]
    rate = np.einsum("bkj,bj->bk", omega, n)  # in-plane rate of each body about n
    fd = dy.fourbar_derivatives(p, q[:, 1])
    np.testing.assert_allclose(rate[:, 0], 1.0, atol=1e-8)
    np.testing.assert_allclose(rate[:, 3], -fd.d_phi3, atol=1e-8)
    np.testing.assert_allclose(rate[:, 4], fd.d_phi2, atol=1e-8)


def test_gravity_is_the_gradient_of_the_3d_potential():
    p = NOMINAL
    q = _random_q(p, 200, 43)
    m = np.asarray(p.pantograph.m)

    def U3(Q):
        X, _ = bodies_3d(p, Q)
        return p.pantograph.g * np.sum(m * X[..., 2], axis=-1)

    # U3 carries the constant g l3 Σ m ≈ 5 J: its rounding over 2h = 2e-6 is ~1e-9 N m
    assert rel_err(dy.gravity(p, q), central_jacobian(U3, q, 1e-6), floor=0.1) <= 1e-7
    # the potential itself, up to the constant g l3 Σ m
    np.testing.assert_allclose(
        dy.gravity_energy(p, q) + p.pantograph.g * p.pantograph.l3 * m.sum(), U3(q), rtol=1e-13
    )
    # spec §3: with d1 != 0, P0 is not a gravitational equilibrium, G_phi(0) ≈ 0.013 N m
    assert dy.gravity(p, np.zeros(2))[1] == pytest.approx(0.013, abs=5e-4)
    assert dy.gravity(D1_ZERO, np.zeros(2))[1] == pytest.approx(0.0, abs=1e-14)


def test_coriolis_from_the_lagrangian_and_skew_symmetry():
    """C q̇ = Ṁ q̇ - ½ ∂(q̇ᵀ M q̇)/∂q (Lagrange), and Ṁ - 2C is skew-symmetric."""
    p = NOMINAL
    q = _random_q(p, 200, 44)
    qd = np.random.default_rng(44).normal(0, 1.5, q.shape)
    h = 1e-6
    Mdot = (dy.mass_matrix(p, q + h * qd) - dy.mass_matrix(p, q - h * qd)) / (2 * h)
    dK = central_jacobian(lambda Q: dy.kinetic_energy(p, Q, qd), q, 1e-6)
    want = np.einsum("nij,nj->ni", Mdot, qd) - dK
    C = dy.coriolis(p, q, qd)
    # rounding of the finite-differenced M (~0.4 kg m², h = 1e-6) is ~1e-10
    assert rel_err(np.einsum("nij,nj->ni", C, qd), want, floor=1e-2) <= 1e-7
    N = Mdot - 2 * C
    assert np.max(np.abs(N + np.swapaxes(N, -1, -2))) <= 1e-9


def test_fourbar_second_derivatives_match_finite_differences():
    for p in (NOMINAL, D1_ZERO):
        f = _random_q(p, 200, 45)[:, 1]
        d = dy.fourbar_derivatives(p, f)
        h = 1e-6
        dp, dm = dy.fourbar_derivatives(p, f + h), dy.fourbar_derivatives(p, f - h)
        np.testing.assert_allclose(d.dd_phi2, (dp.d_phi2 - dm.d_phi2) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(d.dd_phi3, (dp.d_phi3 - dm.d_phi3) / (2 * h), atol=1e-7)


def test_generalised_force_does_the_virtual_work():
    """Q·q̇ = F_Tr·Ṗ_Tr + F_Cn·Ṗ_Cn, with the point velocities by finite differences."""
    p = NOMINAL
    rng = np.random.default_rng(46)
    q = _random_q(p, 100, 46)
    qd = rng.normal(0, 1.0, q.shape)
    F_Tr, F_Cn = rng.normal(0, 50, (2, 100, 3))
    h = 1e-6

    def points(Q):
        P = pg.P_Tr_from_angles(p, Q[:, 0], Q[:, 1])
        return P, pg.contact_from_transmission(p, P)

    (Pp, Cp), (Pm, Cm) = points(q + h * qd), points(q - h * qd)
    power = np.sum(F_Tr * (Pp - Pm), -1) / (2 * h) + np.sum(F_Cn * (Cp - Cm), -1) / (2 * h)
    Q = dy.generalised_force(p, q, F_Tr, F_Cn)
    assert rel_err(np.sum(Q * qd, -1), power, floor=1e-2) <= 1e-7


def test_forward_and_inverse_dynamics_are_inverse():
    p = NOMINAL
    rng = np.random.default_rng(47)
    q = _random_q(p, 300, 47)
    qd = rng.normal(0, 1.0, q.shape)
    F_Tr, F_Cn = rng.normal(0, 50, (2, 300, 3))
    qdd = dy.forward_dynamics(p, q, qd, F_Tr, F_Cn)
    np.testing.assert_allclose(
        dy.inverse_dynamics(p, q, qd, qdd), dy.generalised_force(p, q, F_Tr, F_Cn), atol=1e-10
    )


def test_tangential_form_equals_the_two_coordinate_form():
    """P_t F_Tr = D P̈ + C_P Ṗ + G_P - P_t J_xᵀ F_Cn on any motion that satisfies the dynamics."""
    p = NOMINAL
    rng = np.random.default_rng(48)
    q = _random_q(p, 300, 48)
    qd, qdd = rng.normal(0, 1.0, (2, *q.shape))
    F_Cn = rng.normal(0, 30, (300, 3))
    J = pg.J_Tr(p, q[:, 0], q[:, 1])
    Jd = pg.J_Tr_dot(p, q[:, 0], q[:, 1], qd[:, 0], qd[:, 1])
    # an F_Tr that produces this motion: J_Trᵀ (F_Tr - c F_Cn) = M q̈ + C q̇ + G
    Q = dy.inverse_dynamics(p, q, qd, qdd)
    F_Tr = np.einsum("nij,njk,nk->ni", J, np.linalg.inv(np.swapaxes(J, 1, 2) @ J), Q) + p.c * F_Cn
    F_Tr = F_Tr + rng.normal(0, 20, (300, 1)) * (
        pg.P_Tr_from_angles(p, q[:, 0], q[:, 1]) - [0, 0, p.pantograph.l3]
    )
    tf = dy.tangential_form(p, q, qd)
    P_dd = np.einsum("nij,nj->ni", J, qdd) + np.einsum("nij,nj->ni", Jd, qd)
    P_d = np.einsum("nij,nj->ni", J, qd)
    rhs = (
        np.einsum("nij,nj->ni", tf.D, P_dd)
        + np.einsum("nij,nj->ni", tf.C_P, P_d)
        + tf.G_P
        + p.c * np.einsum("nij,nj->ni", tf.P_t, F_Cn)
    )
    np.testing.assert_allclose(np.einsum("nij,nj->ni", tf.P_t, F_Tr), rhs, atol=1e-9)
    # P_t is the projector onto the sphere's tangent plane: symmetric, idempotent, kills the bar
    np.testing.assert_allclose(tf.P_t, np.swapaxes(tf.P_t, 1, 2), atol=1e-15)
    np.testing.assert_allclose(tf.P_t @ tf.P_t, tf.P_t, atol=1e-15)


def test_tangential_contact_force_recovers_the_tangential_part():
    p = NOMINAL
    rng = np.random.default_rng(49)
    q = _random_q(p, 300, 49)
    F_Tr, F_Cn = rng.normal(0, 40, (2, 300, 3))
    Q_needed = dy.generalised_force(p, q, F_Tr, F_Cn)  # what the motion needs
    est = dy.tangential_contact_force(p, q, F_Tr, Q_needed)
    P_Tr = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    e = (P_Tr - [0.0, 0.0, p.pantograph.l3]) / p.pantograph.l3
    F_t = F_Cn - np.sum(F_Cn * e, -1, keepdims=True) * e  # tangential part, by geometry
    np.testing.assert_allclose(est, F_t, atol=1e-10)
    assert np.max(np.abs(np.sum(est * e, -1))) <= 1e-10  # nothing along the bar


def test_fused_inverse_dynamics_equals_the_model_functions():
    """The compiled one-pass kernel against mass_matrix, coriolis, gravity, inverse_dynamics and
    tangential_contact_force; tilts up to 0.7 rad also exercise its exact scalar fallback."""
    p = NOMINAL
    rng = np.random.default_rng(50)
    n = 3000
    q = np.stack([rng.uniform(-0.7, 0.7, n), rng.uniform(-0.3, 0.3, n)], -1)
    qd, qdd = rng.normal(0, 1.0, (2, n, 2))
    F_Tr = rng.normal(0, 50, (n, 3))
    r = dy.inverse_dynamics_and_contact_force(p, q, qd, qdd, F_Tr)
    assert np.all(r.flags == 0)
    M = dy.mass_matrix(p, q)
    np.testing.assert_allclose(r.M, np.stack([M[:, 0, 0], M[:, 1, 1]], -1), rtol=1e-13)
    np.testing.assert_allclose(
        r.C_qd, np.einsum("nij,nj->ni", dy.coriolis(p, q, qd), qd), atol=1e-13
    )
    np.testing.assert_allclose(r.G, dy.gravity(p, q), rtol=1e-13, atol=1e-14)
    Q = dy.inverse_dynamics(p, q, qd, qdd)
    np.testing.assert_allclose(r.Q, Q, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(r.F_Cn, dy.tangential_contact_force(p, q, F_Tr, Q), atol=1e-11)
    # bad rows: NaN input stays NaN without a flag; a four-bar that cannot close is flagged
    q[0, 0] = np.nan
    q[1, 1] = -1.3
    r = dy.inverse_dynamics_and_contact_force(p, q, qd, qdd, F_Tr)
    assert np.all(np.isnan(r.F_Cn[:2])) and r.flags[0] == 0 and r.flags[1] != 0
    assert np.all(np.isfinite(r.F_Cn[2:]))


# ----------------------------------------------------------------------------- energy


def _simulate(p, q0, qd0, force, T=1.0):
    def rhs(_t, x):
        q, qd = x[:2], x[2:]
        return np.concatenate([qd, dy.forward_dynamics(p, q, qd, force(q))])

    return solve_ivp(
        rhs, (0, T), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-14,
        dense_output=False, t_eval=np.linspace(0, T, 201),
    )  # fmt: skip


def test_free_pantograph_conserves_energy():
    """Undamped, no drive: K + U_g constant (the free Pantograph is top-heavy, so start near
    the top; it stays inside the workspace for the 1 s)."""
    p = NOMINAL
    sol = _simulate(p, np.array([2e-3, -1e-3]), np.array([0.01, 0.02]), lambda q: np.zeros(3))
    assert sol.success
    q, qd = sol.y[:2].T, sol.y[2:].T
    E = dy.kinetic_energy(p, q, qd) + dy.gravity_energy(p, q)
    assert np.max(np.abs(np.abs(q[:, 0]))) > 0.01  # it really moved
    assert np.max(np.abs(E - E[0])) <= 1e-9


@pytest.mark.parametrize("T0", [0.0, 130.0])
def test_pantograph_on_locked_springs_conserves_energy(T0):
    """Coupled to the springs with the drums locked at 0 (gradient form): K + U_g + U_s."""
    import dataclasses

    p = dataclasses.replace(NOMINAL, drive=dataclasses.replace(NOMINAL.drive, T0=T0))
    q_m = np.zeros(2)

    def F_Tr(q):
        P = pg.P_Tr_from_angles(p, q[0], q[1])
        return drive.drive_state(p, P, q_m, form="gradient").F_Tr

    sol = _simulate(p, np.array([0.12, -0.08]), np.array([-0.5, 0.8]), F_Tr)
    assert sol.success
    q, qd = sol.y[:2].T, sol.y[2:].T
    P = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    U_s = drive.spring_energy(p, drive.spring_elongations(p, P, q_m))
    E = dy.kinetic_energy(p, q, qd) + dy.gravity_energy(p, q) + U_s
    assert np.ptp(q[:, 0]) > 0.1  # it oscillated through the workspace
    assert np.max(np.abs(E - E[0])) <= 1e-9


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO])
def test_momentum_terms_are_the_dynamics_modules_p_and_beta(p):
    """The observer's kernel against the model functions composed independently: ``p = M q̇``
    (:func:`dy.mass_matrix`), ``β = J_Trᵀ F_Tr + Cᵀ q̇ - G`` (:func:`dy.generalised_force`,
    the Christoffel matrix of :func:`dy.coriolis`, :func:`dy.gravity`)."""
    from uhp.model import kernels as K
    from uhp.model.constants import model

    rng = np.random.default_rng(61)
    q = _random_q(p, 400, 61)
    qd = rng.normal(size=q.shape)
    F = rng.normal(scale=30.0, size=(len(q), 3))
    sa, ca, s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0]), np.sin(q[:, 1]), np.cos(q[:, 1])
    got = K.momentum_terms(sa, ca, s1, c1, qd[:, 0], qd[:, 1], *F.T, model(p))
    mom = np.einsum("nij,nj->ni", dy.mass_matrix(p, q), qd)
    CT = np.einsum("nji,nj->ni", dy.coriolis(p, q, qd), qd)
    beta = dy.generalised_force(p, q, F) + CT - dy.gravity(p, q)
    np.testing.assert_allclose(np.stack(got[:2], -1), mom, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.stack(got[2:], -1), beta, rtol=1e-11, atol=1e-11)
    # and the compiled array version is the same arithmetic
    batch = K.momentum_terms_batch(*(np.ascontiguousarray(c) for c in (*q.T, *qd.T, *F.T)),
                                   model(p))  # fmt: skip
    np.testing.assert_allclose(batch.T, np.stack(got, -1), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO])
def test_contact_velocity_is_the_time_derivative_of_the_contact_point(p):
    """``Ṗ_Cn = -c J_Tr q̇`` against finite differences of ``P_Cn(q(t))`` along a motion."""
    from uhp.model import kernels as K
    from uhp.model.constants import model

    q0 = _random_q(p, 50, 62)
    rng = np.random.default_rng(62)
    qd = rng.normal(scale=0.5, size=q0.shape)
    h = 1e-6

    def P_Cn(q):
        return pg.contact_from_transmission(p, pg.P_Tr_from_angles(p, q[:, 0], q[:, 1]))

    fd = (P_Cn(q0 + h * qd) - P_Cn(q0 - h * qd)) / (2 * h)
    sa, ca, s1, c1 = np.sin(q0[:, 0]), np.cos(q0[:, 0]), np.sin(q0[:, 1]), np.cos(q0[:, 1])
    got = np.stack(K.contact_velocity(sa, ca, s1, c1, qd[:, 0], qd[:, 1], model(p)), -1)
    np.testing.assert_allclose(got, fd, rtol=1e-6, atol=1e-9)
