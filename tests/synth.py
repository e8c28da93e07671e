"""Exact synthetic sensor data for the force estimators (test helper, no sensor noise).

Choose the Pantograph's motion ``q(t)`` and the user's force ``F_Cn(t)``; the dynamics then
fix the generalised force the drive must supply, ``J_Trᵀ F_Tr = M q̈ + C q̇ + G + c J_Trᵀ F_Cn``,
and the drum angles ``q_m`` that make the springs supply it (a Newton solve per sample).  The
upper springs at that ``(P_Tr, q_m)`` are the "sensor" readings.  The motors are not modelled:
this is the kinematically and statically exact log of a trajectory, not a simulation.
"""

from __future__ import annotations

import numpy as np

from uhp import drive
from uhp import dynamics as dy
from uhp import pantograph as pg


def circle(t, A=0.12, f=0.2):
    """``q = A (sin wt, cos wt)`` with exact derivatives (a circle of ~0.12 l3 at P_Tr)."""
    w = 2 * np.pi * f
    s, c = np.sin(w * t), np.cos(w * t)
    q = A * np.stack([s, c], -1)
    return q, A * w * np.stack([c, -s], -1), -(w**2) * q


def solve_drums(p, q, F_Tr_needed_Q, iters=8):
    """Drum angles with ``J_Trᵀ F_Tr,span(P_Tr, q_m) = Q`` (vectorised Newton, FD Jacobian)."""
    P = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    J = pg.J_Tr(p, q[:, 0], q[:, 1])

    def G(qm):
        return np.einsum("nij,ni->nj", J, drive.drive_state(p, P, qm).F_Tr)

    # linear guess: x = n_SA - r q1 with n ~ 0 gives q1 ~ -x / r, q2 ~ y / r
    qm = np.stack([-P[:, 0], P[:, 1]], -1) / p.drive.r_p1
    h = 1e-7
    for _ in range(iters):
        res = G(qm) - F_Tr_needed_Q
        Jm = np.stack([(G(qm + h * e) - G(qm - h * e)) / (2 * h) for e in np.eye(2)], -1)
        qm = qm - np.linalg.solve(Jm, res[..., None])[..., 0]
    assert np.max(np.abs(G(qm) - F_Tr_needed_Q)) < 1e-9
    return qm


def synthetic(p, t, F_Cn, traj=circle):
    """Sensor log and truth for motion ``traj(t)`` under the user's force ``F_Cn`` (N, 3)."""
    q, qd, qdd = traj(t)
    Q = dy.inverse_dynamics(p, q, qd, qdd) + p.c * np.einsum(
        "nij,ni->nj", pg.J_Tr(p, q[:, 0], q[:, 1]), F_Cn
    )
    qm = solve_drums(p, q, Q)
    P = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    n = drive.spring_elongations(p, P, qm)
    e = (P - [0.0, 0.0, p.pantograph.l3]) / p.pantograph.l3
    F_t = F_Cn - np.sum(F_Cn * e, -1, keepdims=True) * e
    return {"t": t, "q_m": qm, "n_SA": n[:, 0], "n_SB": n[:, 1], "q": q, "q_dot": qd, "F_Cn_t": F_t}
