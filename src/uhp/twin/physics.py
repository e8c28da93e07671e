"""The twin's physics, compiled: the right-hand side of the robot with its user and end stops,
the true signals of a state, and one control period of RK4 (used by :mod:`uhp.twin.simulator`).

State ``x = (alpha, phi1, alpha', phi1', q_m1, q_m2, q_m1', q_m2')`` (rad, rad/s).

* **Drive** (spec §2): the estimator's cable kernels (:mod:`uhp.model.kernels`) on the model's cable
  table; a cable cannot push, so the twin's tension is ``max(0, T0 + k n)`` (the estimators keep
  the linear law and flag ``SLACK_CABLE``).  It acts on the Pantograph by the *gradient form*
  ``F_Tr = -Σ T_i ∂n_i/∂P_Tr`` and on the drums by ``tau_S = ∂U_s/∂q_m``, so the spring energy
  ``U_s`` balances exactly (:func:`uhp.twin.simulator.state_energy`).
* **Cables unhooked** (:attr:`TwinConstants.unhooked`, the absolute-scale procedure of
  :mod:`uhp.identify.unhooked`): the cables taken off the transmission point, so the drive
  exerts no force on the Pantograph nor torque on the drums, and the springs hang slack at
  their free length (``n_i = -T0/k_i``, ``T_i = 0``, what the potentiometers then read).
* **Motors** (Eq 19): ``I_m q̈_m + B_m q̇_m + F_c tanh(c_f q̇_m) = tau_m - tau_S``, ``tau_m`` held
  over the control period (a motor drive's zero-order hold).
* **Pantograph** (spec §3): :func:`uhp.model.kernels.eom_terms`, ``M q̈ + C q̇ + G = J_Trᵀ (F_Tr -
  c (F_Cn + F_stop)) - D q̇`` with the truth robot's unmodelled joint damping ``D``; optionally
  locked at ``P_Tr = P0``.
* **User** (spec §7, CONTROL.md §4): an arm impedance on the handle, ``F_Cn = K (P_ref - P_Cn) +
  B (Ṗ_ref - Ṗ_Cn) + F_ext``, whose mass moves with the handle (a point mass at ``P_Cn`` in
  :func:`~uhp.model.kernels.eom_terms`).  ``P_ref``, ``Ṗ_ref`` and ``F_ext`` arrive evaluated at
  each RK4 stage's time (:func:`rk4_period`), so a moving reference adds no spurious damping.
* **End stops** at the workspace boundary: beyond the horizontal radius ``r_stop`` of the
  handle from its rest point, a stiff, damped radial spring pushes back, ``F_stop = -(K_s δ +
  D_s δ̇) ê_r`` (only pushing); the force sensor does not see it (it acts on the structure).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from ..model import kernels as K

__all__ = [
    "N_SPRING",
    "N_TRUTH",
    "TRUTH_COLUMNS",
    "TwinConstants",
    "drum_acceleration",
    "rhs",
    "rk4_period",
    "springs",
    "truth_row",
    "unhooked_springs",
    "with_torque",
]

#: The true signals of one state, in the order of :func:`truth_row` (CONTROL.md §1's truth).
TRUTH_COLUMNS = (
    "t", "q_m1", "q_m2", "q_m1_dot", "q_m2_dot", "alpha", "phi1", "alpha_dot", "phi1_dot",
    "P_Tr_x", "P_Tr_y", "P_Tr_z", "P_Cn_x", "P_Cn_y", "P_Cn_z",
    "P_Cn_dot_x", "P_Cn_dot_y", "P_Cn_dot_z", "F_Cn_x", "F_Cn_y", "F_Cn_z",
    "n_SA", "n_SB", "n_SC", "n_SD", "T_A", "T_B", "T_C", "T_D",
    "F_Tr_x", "F_Tr_y", "F_Tr_z", "slack", "end_stop",
)  # fmt: skip
N_TRUTH = len(TRUTH_COLUMNS)


class TwinConstants(NamedTuple):
    """What the twin adds to the model (:class:`uhp.model.Model`), SI units."""

    m_arm: float  #: arm mass moving with the handle [kg]
    K_arm: float  #: arm stiffness towards the reference [N/m]
    B_arm: float  #: arm damping towards the reference velocity [N s/m]
    D_joint: float  #: joint damping on both Pantograph coordinates [N m s/rad]
    locked: bool  #: Pantograph held at P_Tr = P0
    r_stop: float  #: end-stop radius of the handle about its rest point [m] (inf: none)
    K_stop: float  #: end-stop stiffness [N/m]
    D_stop: float  #: end-stop damping [N s/m]
    unhooked: bool = False  #: cables off the transmission point: no drive force (docstring)


@numba.njit(cache=True, inline="always")
def _cable_pull(j, P, q1, q2, m):
    """Elongation and tension (a cable cannot push) of cable ``j``, and ``∂n_j/∂P_Tr``."""
    L, wr, _, _, gs, gz, gu = K.inline.cable_at(j, P[0], P[1], P[2], m)
    n = K.inline.elongation(j, L, wr, q1, q2, m)
    T = max(0.0, K.inline.tension(j, n, m))
    gx, gy, gzw = K.inline.to_world(j, gs, gz, gu)
    return n, T, gx, gy, gzw


#: Length of the spring record :func:`springs` fills: ``n_S`` (4), ``T`` (4), ``tau_S`` (2),
#: gradient-form ``F_Tr`` (3).
N_SPRING = 13


@numba.njit(cache=True, inline="always")
def springs(P, q1, q2, m, out):
    """The four cables at ``P_Tr`` and drum angles ``(q1, q2)`` into ``out`` (:data:`N_SPRING`:
    elongations, tensions, ``tau_S``, gradient-form ``F_Tr``, spec §2); returns ``F_Tr`` and
    ``tau_S``."""
    nA, TA, ax, ay, az = _cable_pull(0, P, q1, q2, m)
    nB, TB, bx, by, bz = _cable_pull(1, P, q1, q2, m)
    nC, TC, cx, cy, cz = _cable_pull(2, P, q1, q2, m)
    nD, TD, dx, dy, dz = _cable_pull(3, P, q1, q2, m)
    out[0], out[1], out[2], out[3] = nA, nB, nC, nD
    out[4], out[5], out[6], out[7] = TA, TB, TC, TD
    Fx = -(TA * ax + TB * bx + TC * cx + TD * dx)
    Fy = -(TA * ay + TB * by + TC * cy + TD * dy)
    Fz = -(TA * az + TB * bz + TC * cz + TD * dz)
    tS1, tS2 = K.inline.spring_torques(TA, TB, TC, TD, m)
    out[8], out[9], out[10], out[11], out[12] = tS1, tS2, Fx, Fy, Fz
    return Fx, Fy, Fz, tS1, tS2


@numba.njit(cache=True, inline="always")
def unhooked_springs(m, out):
    """The spring record of :func:`springs` with the cables off the transmission point: free
    lengths ``n_i = -T0/k_i``, no tension, torque or force; returns ``F_Tr`` and ``tau_S``."""
    for i in range(4):
        out[i] = -m.T0 / m.k_S[i]
    for i in range(4, N_SPRING):
        out[i] = 0.0
    return 0.0, 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True, inline="always")
def drum_acceleration(tau, tau_S, w, m, j):
    """Eq 19 at drum ``j`` (0, 1): ``q̈_m = (tau_m - tau_S - B_m q̇_m - F_c tanh(c_f q̇_m)) /
    I_m``."""
    return (tau - tau_S - m.B_m[j] * w - m.F_c[j] * np.tanh(m.c_f[j] * w)) / m.I_m[j]


@numba.njit(cache=True, inline="always")
def _end_stop(Cx, Cy, Vx, Vy, tw):
    """Horizontal end-stop force on the handle (module docstring) [N]."""
    d = np.sqrt(Cx * Cx + Cy * Cy)
    if not d > tw.r_stop:
        return 0.0, 0.0
    ex, ey = Cx / d, Cy / d
    push = -(tw.K_stop * (d - tw.r_stop) + tw.D_stop * (Vx * ex + Vy * ey))
    push = min(push, 0.0)  # a stop pushes, it never pulls
    return push * ex, push * ey


@numba.njit(cache=True)
def rhs(x, tau1, tau2, u, m, tw, sp, out):
    """Time derivative of the state into ``out``; returns the force of the user on the handle.

    ``u`` (9,) is the user's ``P_ref``, ``Ṗ_ref`` and ``F_ext`` at this time; ``sp``
    (:data:`N_SPRING`) receives the springs of :func:`springs`.  The returned force is what a
    force sensor at the handle measures: the arm's impedance force less the arm's own inertia,
    ``F_imp - m_arm P̈_Cn`` with ``P̈_Cn = -c (J_Tr q̈ + J̇_Tr q̇)``.
    """
    a, f, ad, fd, q1, q2, w1, w2 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    sa, ca, s1, c1 = np.sin(a), np.cos(a), np.sin(f), np.cos(f)
    P = K.inline.P_Tr_at(sa, ca, s1, c1, m.l3)
    if tw.unhooked:
        Fx, Fy, Fz, tS1, tS2 = unhooked_springs(m, sp)
    else:
        Fx, Fy, Fz, tS1, tS2 = springs(P, q1, q2, m, sp)
    out[4] = w1
    out[5] = w2
    out[6] = drum_acceleration(tau1, tS1, w1, m, 0)
    out[7] = drum_acceleration(tau2, tS2, w2, m, 1)
    # the handle's position and velocity (Eqs 29, 39): Ṗ_Cn = -c J_Tr q̇
    cc = m.c
    jax, jaz, jfx, jfy, jfz = K.inline.J_Tr_columns(sa, ca, s1, c1, m.l3)
    Cx, Cy, Cz = K.inline.contact_point(P[0], P[1], P[2], m)
    Vx = -cc * (jax * ad + jfx * fd)
    Vy = -cc * (jfy * fd)
    Vz = -cc * (jaz * ad + jfz * fd)
    Ux = tw.K_arm * (u[0] - Cx) + tw.B_arm * (u[3] - Vx) + u[6]
    Uy = tw.K_arm * (u[1] - Cy) + tw.B_arm * (u[4] - Vy) + u[7]
    Uz = tw.K_arm * (u[2] - Cz) + tw.B_arm * (u[5] - Vz) + u[8]
    if tw.locked:
        out[0] = out[1] = out[2] = out[3] = 0.0
        return Ux, Uy, Uz
    Sx, Sy = _end_stop(Cx, Cy, Vx, Vy, tw)
    M_a, M_p, C_a, C_f, G_a, G_f, _ = K.inline.eom_terms(sa, ca, s1, c1, ad, fd, m, tw.m_arm)
    # generalised forces: J_Trᵀ (F_Tr - c (F_Cn + F_stop)) - D q̇
    Gx, Gy, Gz = Fx - cc * (Ux + Sx), Fy - cc * (Uy + Sy), Fz - cc * Uz
    Qa = jax * Gx + jaz * Gz - tw.D_joint * ad
    Qf = jfx * Gx + jfy * Gy + jfz * Gz - tw.D_joint * fd
    out[0] = ad
    out[1] = fd
    add = (Qa - C_a - G_a) / M_a
    fdd = (Qf - C_f - G_f) / M_p
    out[2] = add
    out[3] = fdd
    l3 = m.l3
    Ax = jax * add + jfx * fdd + l3 * (c1 * sa * (ad * ad + fd * fd) + 2.0 * s1 * ca * ad * fd)
    Ay = jfy * fdd + l3 * s1 * fd * fd
    Az = jaz * add + jfz * fdd + l3 * (c1 * ca * (ad * ad + fd * fd) - 2.0 * s1 * sa * ad * fd)
    k_in = tw.m_arm * cc
    return Ux + k_in * Ax, Uy + k_in * Ay, Uz + k_in * Az


@numba.njit(cache=True, inline="always")
def truth_row(t, x, F, sp, m, tw, out):
    """The true signals of state ``x`` at time ``t`` into ``out`` (:data:`TRUTH_COLUMNS`);
    ``F`` (3,) is the user's force on the handle and ``sp`` the springs, both as :func:`rhs`
    returned and filled them at ``x``."""
    a, f, ad, fd = x[0], x[1], x[2], x[3]
    sa, ca, s1, c1 = np.sin(a), np.cos(a), np.sin(f), np.cos(f)
    P = K.inline.P_Tr_at(sa, ca, s1, c1, m.l3)
    out[0] = t
    out[1], out[2], out[3], out[4] = x[4], x[5], x[6], x[7]
    out[5], out[6], out[7], out[8] = a, f, ad, fd
    out[9], out[10], out[11] = P[0], P[1], P[2]
    out[12], out[13], out[14] = K.inline.contact_point(P[0], P[1], P[2], m)
    jax, jaz, jfx, jfy, jfz = K.inline.J_Tr_columns(sa, ca, s1, c1, m.l3)
    out[15] = -m.c * (jax * ad + jfx * fd)
    out[16] = -m.c * (jfy * fd)
    out[17] = -m.c * (jaz * ad + jfz * fd)
    out[18], out[19], out[20] = F[0], F[1], F[2]
    for i in range(8):
        out[21 + i] = sp[i]  # n_S, T
    out[29], out[30], out[31] = sp[10], sp[11], sp[12]
    slack = (sp[4] <= 0.0) | (sp[5] <= 0.0) | (sp[6] <= 0.0) | (sp[7] <= 0.0)
    out[32] = 1.0 if slack else 0.0
    d2 = out[12] * out[12] + out[13] * out[13]
    out[33] = 1.0 if d2 > tw.r_stop * tw.r_stop else 0.0


@numba.njit(cache=True, inline="always")
def with_torque(k1, tau1, tau2, x, sp, m):
    """Turn a derivative that :func:`rhs` evaluated with zero drum torque (to sense before the
    controller acts) into the one with ``(tau1, tau2)``: only the drums' rows depend on it."""
    k1[6] = drum_acceleration(tau1, sp[8], x[6], m, 0)
    k1[7] = drum_acceleration(tau2, sp[9], x[7], m, 1)


@numba.njit(cache=True)
def rk4_period(x, tau1, tau2, U, h, m, tw, w, sp):
    """Advance ``x`` in place over one control period: ``U.shape[0] // 2`` classical RK4 steps
    of ``h`` with the torque held, the user's inputs ``U[i]`` (9,) at the half steps (the start,
    middle and end of step ``j`` are ``i = 2j, 2j + 1, 2j + 2``).  ``w`` (5, 8) is scratch
    (four stages and the stage state) whose row 0 must hold the derivative at ``x`` with this
    torque on entry (the period's first stage, evaluated by the caller when it sensed the
    state); ``sp`` is spring scratch."""
    k1, k2, k3, k4, xs = w[0], w[1], w[2], w[3], w[4]
    for j in range(U.shape[0] // 2):
        if j > 0:
            rhs(x, tau1, tau2, U[2 * j], m, tw, sp, k1)
        for i in range(8):
            xs[i] = x[i] + 0.5 * h * k1[i]
        rhs(xs, tau1, tau2, U[2 * j + 1], m, tw, sp, k2)
        for i in range(8):
            xs[i] = x[i] + 0.5 * h * k2[i]
        rhs(xs, tau1, tau2, U[2 * j + 1], m, tw, sp, k3)
        for i in range(8):
            xs[i] = x[i] + h * k3[i]
        rhs(xs, tau1, tau2, U[2 * j + 2], m, tw, sp, k4)
        for i in range(8):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
