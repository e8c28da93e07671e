"""The fused sensor-to-estimate chain against the composition of the NumPy model functions."""

from __future__ import annotations

import numpy as np

from conftest import D1_ZERO, NOMINAL, on_sphere, random_workspace
from fd import central_jacobian
from uhp.estimators.estimate import estimate_kinematics
from uhp.model import drive, pantograph
from uhp.model.flags import INVALIDATING, Flag

FIELDS = ("P_Tr", "n_S", "T", "F_Tr", "tau_S", "alpha", "phi1", "phi2", "phi3", "P_H", "P_Cn")


def _composed(p, q, nA, nB):
    sol = drive.solve_transmission_point(p, q, nA, nB)
    ds = drive.drive_state(p, sol.P_Tr, q)
    pk = pantograph.pantograph_kinematics(p, sol.P_Tr)
    return {
        "P_Tr": sol.P_Tr, "n_S": ds.n_S, "T": ds.T, "F_Tr": ds.F_Tr, "tau_S": ds.tau_S,
        "alpha": pk.alpha, "phi1": pk.phi1, "phi2": pk.phi2, "phi3": pk.phi3,
        "P_H": pk.P_H, "P_Cn": pk.P_Cn,
    }  # fmt: skip


def test_fused_chain_equals_composition_of_model_functions():
    for p in (NOMINAL, D1_ZERO):
        P, q = random_workspace(p, 20_000, seed=21, q_max=2.0)
        n = drive.spring_elongations(p, P, q)
        keep = np.all(np.abs(n) <= p.drive.n_max, axis=-1)
        P, q, n = P[keep], q[keep], n[keep]
        est = estimate_kinematics(p, q, n[:, 0], n[:, 1])
        assert np.all(est.flags == 0)
        ref = _composed(p, q, n[:, 0], n[:, 1])
        # The two paths solve independently to ~1e-15 m; every field is then held to what
        # that position difference can cause: lengths 1e-13 m, angles 1e-12 rad, tensions
        # and forces k·1e-13 m ≈ 1e-9 N, torques r_p1 times that.
        atol = {"T": 1e-9, "F_Tr": 1e-9, "tau_S": 1e-11}
        for name in FIELDS:
            np.testing.assert_allclose(
                getattr(est, name), ref[name], rtol=1e-12, atol=atol.get(name, 1e-13), err_msg=name
            )
        np.testing.assert_allclose(est.n_S, n, atol=1e-14)  # measured springs reproduced
        np.testing.assert_allclose(est.P_Tr, P, atol=1e-12)


def test_estimated_f_tr_is_the_springs_energy_gradient_and_the_drive_balances_power():
    """The estimator's F_Tr is -∂U_s/∂P_Tr by finite differences of the spring energy alone
    (no formula of the estimator), and so, with tau_S = +∂U_s/∂q_m, the drive's power
    balances: dU_s/dt = tau_S·q̇_m - F_Tr·Ṗ_Tr along a motion.  The span form of the spec's
    estimators (-Σ T l̂) fails both by up to 0.2 N (docs/model.md, "Span or gradient form")."""
    p = NOMINAL
    P, q = random_workspace(p, 2000, seed=22, q_max=2.0)
    n = drive.spring_elongations(p, P, q)
    keep = np.all(np.abs(n) <= p.drive.n_max, axis=-1)
    P, q, n = P[keep], q[keep], n[keep]
    est = estimate_kinematics(p, q, n[:, 0], n[:, 1])
    P_est = np.asarray(est.P_Tr)

    # 1e-6 m: truncation ~1e-9 N, rounding ~1e-8 N
    F_fd = -central_jacobian(lambda X: _spring_energy(p, X, q), P_est, 1e-6)
    np.testing.assert_allclose(est.F_Tr, F_fd, atol=1e-6)
    span = drive.transmission_force_span(p, P_est, np.asarray(est.T))
    assert np.abs(span - F_fd).max() > 0.05  # what the test would see with the span form
    # Power along a straight motion of the estimated P_Tr and the drums (central difference
    # over ±h of a linear path: error O(h²) of the energy's third derivative).
    h, dP, dq = 1e-6, np.array([0.3, -0.2, 0.1]), np.array([0.4, 0.7])
    e_plus = _spring_energy(p, P_est + h * dP, q + h * dq)
    dU_dt = (e_plus - _spring_energy(p, P_est - h * dP, q - h * dq)) / (2 * h)
    power = np.asarray(est.tau_S) @ dq - np.asarray(est.F_Tr) @ dP
    np.testing.assert_allclose(power, dU_dt, atol=1e-6)


def _spring_energy(p, P, q):
    return drive.spring_energy(p, drive.spring_elongations(p, P, q))


def test_scalar_and_batched_shapes():
    p = NOMINAL
    e0 = estimate_kinematics(p, [0.3, -0.2], 0.004, -0.002)
    assert e0.P_Tr.shape == (3,) and e0.n_S.shape == (4,) and e0.alpha.shape == ()
    e2 = estimate_kinematics(p, np.tile([0.3, -0.2], (2, 3, 1)), np.full((2, 3), 0.004), -0.002)
    assert e2.P_Cn.shape == (2, 3, 3) and e2.flags.shape == (2, 3)
    np.testing.assert_array_equal(e2.P_Cn[1, 2], e0.P_Cn)


def test_every_flag_names_its_cause_and_spoils_only_its_row():
    p = NOMINAL
    r = p.r_Tr_max
    # Good rows around each bad one, so a leak into neighbours would show.
    q_edge = [-1.05 * r / p.drive.r_p1, 0.0]  # drum follows, so the springs stay small
    P_edge = on_sphere(p, np.array([1.05 * r, 0.0]))  # on the sphere, beyond the disc
    n_edge = drive.spring_elongations(p, P_edge, q_edge)
    # At x_Tr = 40 mm, n_SB + n_SD ~ +7 mm (second-order span growth): n_SB = -26.8 mm is in
    # its stroke while the computed n_SD = +34 mm is not.
    q_low = [-4.0, -3.0]
    n_low = drive.spring_elongations(p, on_sphere(p, np.array([0.04, 0.0])), q_low)
    assert abs(n_low[1]) < p.drive.n_max < abs(n_low[3])
    assert np.all(np.abs(n_edge) < p.drive.n_max)
    cases = [
        ([0.0, 0.0], 0.0, 0.0, 0),
        ([np.nan, 0.0], 0.0, 0.0, Flag.NON_FINITE_INPUT),
        ([0.0, 0.0], np.inf, 0.0, Flag.NON_FINITE_INPUT),
        ([0.0, 0.0], 0.031, 0.0, Flag.SPRING_OVER_RANGE),
        ([-20.0, 0.0], 0.029, 0.0, Flag.OUTSIDE_WORKSPACE),
        (q_edge, n_edge[0], n_edge[1], Flag.OUTSIDE_WORKSPACE),
        (q_low, n_low[0], n_low[1], Flag.SPRING_OVER_RANGE),
        ([0.0, 0.0], 0.0, 0.0, 0),
    ]
    rows = []
    for c in cases:
        rows += [([0.1, 0.1], 0.001, 0.001, 0), c]
    q = np.array([r_[0] for r_ in rows])
    nA = np.array([r_[1] for r_ in rows])
    nB = np.array([r_[2] for r_ in rows])
    want = np.array([int(r_[3]) for r_ in rows])
    est = estimate_kinematics(p, q, nA, nB)
    np.testing.assert_array_equal(est.flags, want)
    bad = (want & int(INVALIDATING)) != 0
    for name in FIELDS:
        v = getattr(est, name).reshape(len(rows), -1)
        assert np.all(np.isnan(v[bad])), name
        assert np.all(np.isfinite(v[~bad])), name
    # the neighbours are exactly what they are alone
    alone = estimate_kinematics(p, [0.1, 0.1], 0.001, 0.001)
    np.testing.assert_array_equal(est.P_Cn[0::2], np.broadcast_to(alone.P_Cn, est.P_Cn[0::2].shape))


def test_slack_without_over_range_keeps_estimates():
    """T0 = 0: any compressed spring is slack; the row is kept and flagged."""
    import dataclasses

    p = dataclasses.replace(NOMINAL, drive=dataclasses.replace(NOMINAL.drive, T0=0.0))
    est = estimate_kinematics(p, [0.1, 0.0], 0.001, 0.0)  # T_C < 0
    assert est.flags == Flag.SLACK_CABLE
    assert np.all(np.isfinite(est.F_Tr))
