"""SEA drive (spec §2): round trips, Jacobians, energy gradients, reference values, flags."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given

from conftest import NOMINAL, angles, drum, fractions, on_sphere, random_workspace, workspace_xy
from fd import central_jacobian, rel_err
from uhp.model import drive
from uhp.model.flags import Flag
from uhp.twin.truth import truth_params

P0 = np.zeros(3)


def with_T0(p, T0):
    return dataclasses.replace(p, drive=dataclasses.replace(p.drive, T0=T0))


# ----------------------------------------------------------------------------- round trips


@given(fractions, angles, drum, drum)
def test_forward_solve_round_trip_anywhere_in_workspace(rho, th, q1, q2):
    """P_Tr, q_m -> n_SA, n_SB -> P_Tr; Newton's fixed point is exact to rounding."""
    p = NOMINAL
    P = on_sphere(p, workspace_xy(rho, th))
    q = np.array([q1, q2])
    n = drive.spring_elongations(p, P, q)
    sol = drive.solve_transmission_point(p, q, n[0], n[1])
    assert sol.flags == 0
    assert np.max(np.abs(sol.P_Tr - P)) <= 1e-12


def test_forward_solve_round_trip_batch_and_shapes():
    p = NOMINAL
    P, q = random_workspace(p, 200_000, seed=1, q_max=3.5)
    n = drive.spring_elongations(p, P, q)
    sol = drive.solve_transmission_point(p, q, n[:, 0], n[:, 1])
    assert np.max(np.abs(sol.P_Tr - P)) <= 1e-12
    assert sol.iterations.max() <= 6
    # Leading sample axes of any shape, and a scalar sample, through the same code path.
    s2 = drive.solve_transmission_point(
        p, q[:6].reshape(2, 3, 2), n[:6, 0].reshape(2, 3), n[:6, 1].reshape(2, 3)
    )
    assert s2.P_Tr.shape == (2, 3, 3)
    np.testing.assert_array_equal(s2.P_Tr.reshape(6, 3), sol.P_Tr[:6])
    s0 = drive.solve_transmission_point(p, q[0], n[0, 0], n[0, 1])
    assert s0.P_Tr.shape == (3,) and s0.flags.shape == ()
    np.testing.assert_array_equal(s0.P_Tr, sol.P_Tr[0])


def test_solution_satisfies_closure_equations():
    """The solved P_Tr is on the sphere (Eq 9) and reproduces the measured springs (Eq 5)."""
    p = NOMINAL
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, (5000, 2))
    nA = rng.uniform(-0.02, 0.02, 5000)
    nB = rng.uniform(-0.02, 0.02, 5000)
    sol = drive.solve_transmission_point(p, q, nA, nB, errors="flag")
    ok = sol.flags == 0
    assert ok.mean() > 0.99
    l3 = p.pantograph.l3
    r = np.linalg.norm(sol.P_Tr[ok] - [0, 0, l3], axis=-1)
    assert np.max(np.abs(r - l3)) <= 1e-15 * 10 * l3 / 0.2 + 1e-16
    n = drive.spring_elongations(p, sol.P_Tr[ok], q[ok])
    assert np.max(np.abs(n[:, 0] - nA[ok])) <= 1e-14
    assert np.max(np.abs(n[:, 1] - nB[ok])) <= 1e-14


# ----------------------------------------------------------------------------- geometry


def test_tangent_points_are_tangent():
    """Independent of the formula: P_i is on its pulley circle, in the pulley plane, and the
    radius to P_i is perpendicular to the in-plane span (Eqs 6-8, 12-14)."""
    p = NOMINAL
    P, _ = random_workspace(p, 2000, seed=2)
    P = P + np.random.default_rng(2).normal(0, 0.01, P.shape)  # off the sphere too
    g = drive.cable_geometry(p, P)
    d = p.drive
    centres = np.array(
        [[-d.l1, 0, -d.r_p1], [0, d.l1, -d.r_p1], [d.l2, 0, -d.r_p2], [0, -d.l2, -d.r_p2]]
    )
    radii = np.array([d.r_p1, d.r_p1, d.r_p2, d.r_p2])
    rad = g.P_i - centres
    np.testing.assert_allclose(
        np.linalg.norm(rad, axis=-1), np.broadcast_to(radii, (2000, 4)), rtol=1e-12
    )
    u_axis = [1, 0, 1, 0]
    assert np.all(rad[..., np.arange(4), u_axis] == 0.0)
    span_inplane = g.l.copy()
    span_inplane[..., np.arange(4), u_axis] = 0.0
    cos = np.sum(rad * span_inplane, -1) / (radii * np.linalg.norm(span_inplane, axis=-1))
    assert np.max(np.abs(cos)) < 1e-12
    # upper tangent: the span leaves the top half of the pulley, towards P_Tr
    assert np.all(rad[..., 2] > 0)
    np.testing.assert_allclose(g.length, np.linalg.norm(g.l, axis=-1), rtol=1e-14)


def test_rest_pose_is_zero():
    p = NOMINAL
    n = drive.spring_elongations(p, P0, [0.0, 0.0])
    np.testing.assert_allclose(n, 0.0, atol=1e-16)
    g = drive.cable_geometry(p, P0)
    np.testing.assert_allclose(g.wrap, 0.0, atol=1e-16)
    beta, delta = drive.cable_angles(p, P0)
    np.testing.assert_allclose(beta, 0.0, atol=1e-16)
    np.testing.assert_allclose(delta, 0.0, atol=1e-16)
    T, flags = drive.tensions(p, n)
    np.testing.assert_allclose(T, p.drive.T0)
    assert flags == 0
    for form in ("span", "gradient"):
        s = drive.drive_state(p, P0, [0.0, 0.0], form=form)
        np.testing.assert_allclose(s.F_Tr, 0.0, atol=1e-12)
        np.testing.assert_allclose(s.tau_S, 0.0, atol=1e-15)


def test_reference_values_without_pretension():
    """Worked by hand: at P0, q_m1 = 0.1 rad winds 1 mm into A and out of C (r_p1 = 10 mm)."""
    p = with_T0(NOMINAL, 0.0)
    s = drive.drive_state(p, P0, [0.1, 0.0])
    np.testing.assert_allclose(s.n_S, [0.001, 0.0, -0.001, 0.0], atol=1e-15)
    np.testing.assert_allclose(s.F_Tr, [-8.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.tau_S, [0.08, 0.0], atol=1e-14)
    assert s.flags == Flag.SLACK_CABLE  # T_C = -4 N: the linear model's cable would push
    s = drive.drive_state(p, P0, [0.0, 0.1])
    np.testing.assert_allclose(s.F_Tr, [0.0, 8.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.tau_S, [0.0, 0.08], atol=1e-14)


def test_motor_signs_with_pretension():
    """q_m1 > 0 pulls P_Tr towards -x, q_m2 > 0 towards +y (spec §1), with T0 too."""
    p = NOMINAL
    F = drive.drive_state(p, P0, [0.5, 0.0]).F_Tr
    assert F[0] < 0 and abs(F[1]) < 1e-9
    F = drive.drive_state(p, P0, [0.0, 0.5]).F_Tr
    assert F[1] > 0 and abs(F[0]) < 1e-9


def test_cable_angles_reconstruct_span_directions():
    """Eqs 17-18: the unit spans rebuilt from (beta, delta) with each cable's axis convention."""
    p = NOMINAL
    P, _ = random_workspace(p, 3000, seed=4)
    beta, delta = drive.cable_angles(p, P)
    g = drive.cable_geometry(p, P)
    lhat = g.l / g.length[..., None]
    cb, sb, cd, sd = np.cos(beta), np.sin(beta), np.cos(delta), np.sin(delta)
    rebuilt = np.stack(
        [
            np.stack([cb[:, 0] * cd[:, 0], sb[:, 0] * cd[:, 0], sd[:, 0]], -1),
            np.stack([sb[:, 1] * cd[:, 1], -cb[:, 1] * cd[:, 1], sd[:, 1]], -1),
            np.stack([-cb[:, 2] * cd[:, 2], sb[:, 2] * cd[:, 2], sd[:, 2]], -1),
            np.stack([sb[:, 3] * cd[:, 3], cb[:, 3] * cd[:, 3], sd[:, 3]], -1),
        ],
        axis=1,
    )
    np.testing.assert_allclose(rebuilt, lhat, atol=1e-14)
    assert np.max(np.abs(beta)) < np.pi / 2  # every cable runs along its SEA axis


# ----------------------------------------------------------------------------- derivatives


def test_spring_jacobian_matches_finite_differences():
    p = NOMINAL
    P, q = random_workspace(p, 500, seed=5)
    P = P + np.random.default_rng(5).normal(0, 0.005, P.shape)  # the formula holds off-sphere
    J = drive.spring_jacobian(p, P)
    J_fd = central_jacobian(lambda X: drive.spring_elongations(p, X, q), P, 1e-6)
    assert rel_err(J, J_fd, floor=1e-3) <= 1e-7


def test_spring_torque_is_energy_gradient_in_q_m():
    """tau_S = +∂U_s/∂q_m (spec §2), by finite differences of the spring energy."""
    p = NOMINAL
    P, q = random_workspace(p, 500, seed=6)

    def U(Q):
        return drive.spring_energy(p, drive.spring_elongations(p, P, Q))

    tau_fd = central_jacobian(U, q, 1e-6)
    tau = drive.drive_state(p, P, q).tau_S
    assert rel_err(tau, tau_fd, floor=1e-2) <= 1e-7


def test_gradient_force_is_minus_energy_gradient_in_P_Tr():
    p = NOMINAL
    P, q = random_workspace(p, 500, seed=7)

    def U(X):
        return drive.spring_energy(p, drive.spring_elongations(p, X, q))

    F_fd = -central_jacobian(U, P, 1e-6)
    F = drive.drive_state(p, P, q, form="gradient").F_Tr
    assert rel_err(F, F_fd, floor=1.0) <= 1e-7


def _in_stroke(p, P, q):
    n = drive.spring_elongations(p, P, q)
    return np.all(np.abs(n) <= p.drive.n_max, axis=-1)


@pytest.mark.parametrize("T0", [0.0, 130.0])
def test_span_form_close_to_gradient_form(T0):
    """Span form within 1 N of the gradient form in the nominal workspace (spec §2); they
    coincide when P_Tr is in a cable's pulley plane (that is what fixes the wrap sign)."""
    p = with_T0(NOMINAL, T0)
    P, q = random_workspace(p, 100_000, seed=8, q_max=4.0)
    ok = _in_stroke(p, P, q)
    P, q = P[ok], q[ok]
    Fs = drive.drive_state(p, P, q, form="span").F_Tr
    Fg = drive.drive_state(p, P, q, form="gradient").F_Tr
    assert np.max(np.linalg.norm(Fs - Fg, axis=-1)) <= 1.0
    # In-plane poses (y = 0 for the x cables): per-cable span direction == length gradient.
    Px = on_sphere(p, np.stack([np.linspace(-0.04, 0.04, 9), np.zeros(9)], -1))
    g = drive.cable_geometry(p, Px)
    np.testing.assert_allclose(
        g.grad[:, [0, 2]], (g.l / g.length[..., None])[:, [0, 2]], atol=1e-14
    )


# ----------------------------------------------------------------------------- bad input


def test_non_finite_inputs_are_flagged_per_sample():
    p = NOMINAL
    q = np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0], [0.0, np.inf]])
    nA = np.array([0.0, 0.0, np.nan, 0.0])
    nB = np.zeros(4)
    sol = drive.solve_transmission_point(p, q, nA, nB, errors="flag")
    np.testing.assert_array_equal(sol.flags, [0, 1, 1, 1])
    assert np.all(np.isnan(sol.P_Tr[1:])) and np.all(sol.P_Tr[0] == 0.0)


def test_unreachable_pose_is_flagged_and_raises_naming_the_sample():
    p = NOMINAL
    # n_SA 29 mm with the drum unwound by 20 rad asks for x_Tr ~ +0.23 m: beyond l3 = 0.2 m.
    q = np.array([[0.0, 0.0], [-20.0, 0.0]])
    sol = drive.solve_transmission_point(p, q, [0.0, 0.029], [0.0, 0.0], errors="flag")
    assert sol.flags[0] == 0
    assert sol.flags[1] == Flag.OUTSIDE_WORKSPACE
    assert np.all(np.isnan(sol.P_Tr[1]))
    with pytest.raises(drive.DriveSolveError, match=r"sample 1.*OUTSIDE_WORKSPACE"):
        drive.solve_transmission_point(p, q, [0.0, 0.029], [0.0, 0.0])


def test_iteration_limit_is_not_converged():
    p = NOMINAL
    sol = drive.solve_transmission_point(p, [0.3, 0.2], 0.01, 0.003, errors="flag", max_iter=1)
    assert sol.flags == Flag.NOT_CONVERGED


def test_slack_flag():
    p = NOMINAL
    T, flags = drive.tensions(p, [[0.0, 0.0, 0.0, 0.0], [0.0, -0.0326, 0.0, 0.0]])
    np.testing.assert_array_equal(flags, [0, Flag.SLACK_CABLE])
    assert T[1, 1] < 0


# ----------------------------------------------------------------------------- motor, Eq 19


def test_motor_model_eq19():
    p = NOMINAL
    mo = p.motors[0]
    np.testing.assert_allclose(
        drive.motor_torque_from_current(p, [1.0, -2.0]),
        [mo.N_gear * mo.eta_gear * mo.k_t, -2 * mo.N_gear * mo.eta_gear * mo.k_t],
    )
    rng = np.random.default_rng(9)
    w, acc, tau_S = rng.normal(0, 3, (3, 1000, 2))
    tau_m = drive.motor_torque_required(p, w, acc, tau_S)
    np.testing.assert_allclose(drive.motor_acceleration(p, w, tau_m, tau_S), acc, atol=1e-12)
    np.testing.assert_allclose(drive.spring_torques_from_motor(p, tau_m, w, acc), tau_S, atol=1e-12)
    # friction: odd, viscous + Coulomb; at standstill none, at speed B w + F_c sign(w)
    f = drive.motor_friction(p, np.array([-10.0, 0.0, 10.0]), drum=0)
    np.testing.assert_allclose(f, [-(mo.B_m * 10 + mo.F_c), 0.0, mo.B_m * 10 + mo.F_c], rtol=1e-12)


def test_each_drum_uses_its_own_motor():
    """A last axis of drums takes each drum's motor; ``drum=j`` takes drum j's alone."""
    p = truth_params(NOMINAL, 3).params
    assert p.motors[0] != p.motors[1]
    rng = np.random.default_rng(4)
    w, acc, tau_S = rng.normal(0, 3, (3, 50, 2))
    both = drive.motor_torque_required(p, w, acc, tau_S)
    for j, mo in enumerate(p.motors):
        fr = mo.B_m * w[:, j] + mo.F_c * np.tanh(mo.c_f * w[:, j])
        np.testing.assert_allclose(both[:, j], mo.I_m * acc[:, j] + fr + tau_S[:, j], rtol=1e-13)
        one = drive.motor_torque_required(p, w[:, j], acc[:, j], tau_S[:, j], drum=j)
        np.testing.assert_array_equal(one, both[:, j])
        amps = drive.motor_torque_from_current(p, 1.0, drum=j)
        assert amps == pytest.approx(mo.N_gear * mo.eta_gear * mo.k_t, rel=1e-15)
