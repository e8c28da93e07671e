"""SEA force control (CONTROL.md §1): a handle force set point to drum set points and torques.

The drive's transmission force is affine in the drum angles at a fixed ``P_Tr``: every
elongation is ``n_i = n_i(P_Tr, 0) + s_i r_p1 q_mj`` (spec §2), so the gradient-form force
``F_Tr = -Σ T_i ∂n_i/∂P_Tr`` is ``F_0 + A q_m`` with ``A`` (3 x 2).  The drum set points that
give the Pantograph a desired generalised force ``Q`` are the solution of the 2 x 2 system
``J_Trᵀ (F_0 + A q_m) = Q`` (the tangential part of ``F_Tr``: the part along the bar is taken by
the joint at ``P_E``).  With the handle force ``F_h`` (robot on user, ``F_h = -F_Cn``) and the
equation of motion ``M q̈ + C q̇ + G = J_Trᵀ (F_Tr - c F_Cn)`` (spec §3), the static set point is
``Q = G - c J_Trᵀ F_h``.  The spring guard keeps every ``|n_i| <= n_max - 2 mm`` and ``T_i >=
20 N`` by clipping each drum's set point into the interval its two cables allow.

The drum's own loop is a PD on the encoder angle with the feedforward of Eq 19: the spring
torque at the set point, and the friction at the set point's rate, ``tau_m = tau_S(q_des) +
B_m q̇_des + F_c tanh(c_f q̇_des) + K_p (q_des - q_m) + K_d (q̇_des - q̇_m)``.  ``q̇_des`` is the
rate that keeps the springs' stretch while ``P_Tr`` moves (``ṅ_i = 0`` in the least-squares
sense over the drum's two cables, from the estimator's smooth rates), not a difference of the
noisy set point.

Everything here is compiled and reads the model as a float64 vector
(:func:`uhp.estimators.online_kernels.to_vector`), so that the same call serves a Python loop on a
rig and a compiled loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from ..estimators import online_kernels as OK
from ..model import kernels as K
from ..model.constants import CABLE_AXIS, model
from ..model.params import Params

__all__ = [
    "GUARD_STROKE_MARGIN",
    "GUARD_TENSION_MIN",
    "N_SETPOINT",
    "SEAGains",
    "drum_setpoints",
    "model_vector",
]

GUARD_STROKE_MARGIN = 0.002  #: [m] set points keep every |n| <= n_max - 2 mm (CONTROL.md §3)
GUARD_TENSION_MIN = 20.0  #: [N] set points keep every tension >= 20 N (CONTROL.md §3)
#: Entries of :func:`drum_setpoints`' output: ``q_des`` (2), ``q̇_des`` (2), ``tau_S`` at the
#: set point (2), the guard's clip (1 if it clipped, else 0), ``G`` (2).
N_SETPOINT = 9


@dataclass(frozen=True)
class SEAGains:
    """Gains of the drum loop (module docstring).

    Attributes
    ----------
    Kp : float
        [N·m/rad]; 200 with the drum's ``I_m = 9.7e-3 kg m²`` puts the loop at about 23 Hz,
        above the 1.4 Hz of the drum on its springs and ten times below the 1 kHz rate.
    Kd : float
        [N·m·s/rad]; 2 gives a damping ratio of about 0.7 on the encoder's rate.
    rate_time_constant : float
        [s] first-order filter of the encoder's difference (1 ms: the quantisation's 0.12
        rad/s steps are halved and the loop's phase at 23 Hz loses 8°).
    coulomb_feedforward : bool
        Feed the Coulomb part of Eq 19's friction forward at the set point's rate (the
        viscous part always is).
    """

    Kp: float = 200.0
    Kd: float = 2.0
    rate_time_constant: float = 1e-3
    coulomb_feedforward: bool = True


def model_vector(p: Params) -> np.ndarray:
    """The model of ``p`` as the float64 vector the compiled kernels read."""
    return OK.to_vector(model(p))


@numba.njit(cache=True)
def _guard_interval(j, n0, m):
    """The drum-angle interval in which cable ``j``'s elongation keeps the guard's limits."""
    n_hi = m.n_max - GUARD_STROKE_MARGIN
    n_lo = max(-n_hi, (GUARD_TENSION_MIN - m.T0) / m.k_S[j])
    s = m.cable_s_m[j] * m.r_p1
    a, b = (n_lo - n0) / s, (n_hi - n0) / s
    return min(a, b), max(a, b)


@numba.njit(cache=True)
def _setpoints(m, x, y, z, alpha, phi1, ad, fd, Fx, Fy, Fz, out):
    sa, ca, s1, c1 = np.sin(alpha), np.cos(alpha), np.sin(phi1), np.cos(phi1)
    jax, jaz, jfx, jfy, jfz = K.exact.J_Tr_columns(sa, ca, s1, c1, m.l3)
    _, _, _, _, S, dS, _ = K.exact.mass_terms(s1, c1, m)
    G_a, G_f = K.inline.gravity_terms(sa, ca, S, dS, m.g)
    c = m.c
    Q_a = G_a - c * (jax * Fx + jaz * Fz)  # Q = G - c J_Trᵀ F_h
    Q_f = G_f - c * (jfx * Fx + jfy * Fy + jfz * Fz)
    vx, vy, vz = jax * ad + jfx * fd, jfy * fd, jaz * ad + jfz * fd  # Ṗ_Tr = J_Tr q̇
    # J_Trᵀ F_0 and J_Trᵀ A, and each drum's rate at constant stretch
    b_a, b_f = 0.0, 0.0
    A = np.zeros((2, 2))
    n0 = np.empty(4)
    lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
    num, den = np.zeros(2), np.zeros(2)
    for j in range(4):
        L, wrap, _, _, gs, gz, gu = K.exact.cable_at(j, x, y, z, m)
        g_x, g_y, g_z = K.exact.to_world(j, gs, gz, gu)
        n0[j] = K.exact.elongation(j, L, wrap, 0.0, 0.0, m)
        T0j = K.exact.tension(j, n0[j], m)
        ga, gf = jax * g_x + jaz * g_z, jfx * g_x + jfy * g_y + jfz * g_z  # J_Trᵀ ∂n/∂P
        b_a -= T0j * ga
        b_f -= T0j * gf
        d = CABLE_AXIS[j]
        ks = m.k_S[j] * m.cable_s_m[j] * m.r_p1  # ∂T_j/∂q_md
        A[0, d] -= ks * ga
        A[1, d] -= ks * gf
        num[d] -= m.k_S[j] * m.cable_s_m[j] * (g_x * vx + g_y * vy + g_z * vz)
        den[d] += m.k_S[j] * m.r_p1
        a, b = _guard_interval(j, n0[j], m)
        lo[d], hi[d] = max(lo[d], a), min(hi[d], b)
    r_a, r_f = Q_a - b_a, Q_f - b_f
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    q1 = (r_a * A[1, 1] - A[0, 1] * r_f) / det
    q2 = (A[0, 0] * r_f - A[1, 0] * r_a) / det
    clipped = 0.0
    q = (q1, q2)
    for d in range(2):
        qd = q[d]
        if lo[d] > hi[d]:  # no angle keeps both cables: the middle of the two limits
            qd, clipped = 0.5 * (lo[d] + hi[d]), 1.0
        elif qd < lo[d] or qd > hi[d]:
            qd, clipped = min(max(qd, lo[d]), hi[d]), 1.0
        out[d] = qd
        out[2 + d] = num[d] / den[d]
    T = np.empty(4)
    for j in range(4):
        T[j] = K.exact.tension(j, n0[j] + m.cable_s_m[j] * m.r_p1 * out[CABLE_AXIS[j]], m)
    out[4], out[5] = K.exact.spring_torques(T[0], T[1], T[2], T[3], m)
    out[6] = clipped
    out[7], out[8] = G_a, G_f


@numba.njit(cache=True)
def drum_setpoints(P, x, y, z, alpha, phi1, alpha_dot, phi1_dot, Fx, Fy, Fz, out):
    """Drum set points for a handle force at an estimated pose (module docstring).

    Parameters
    ----------
    P : (n,) float64
        The model as a vector (:func:`model_vector`).
    x, y, z : float
        Estimated transmission point ``P_Tr`` [m].
    alpha, phi1 : float
        Estimated Pantograph angles [rad] (consistent with ``P_Tr``).
    alpha_dot, phi1_dot : float
        Their rates [rad/s] (for the set point's rate).
    Fx, Fy, Fz : float
        Handle force set point ``F_h`` (robot on user) [N], world frame; only its tangential
        part acts.
    out : (N_SETPOINT,) float64
        ``q_des`` [rad], ``q̇_des`` [rad/s], ``tau_S(q_des)`` [N·m], guard clip [-], ``G``
        [N·m] (see :data:`N_SETPOINT`).
    """
    _setpoints(OK.model_from_vector(P), x, y, z, alpha, phi1, alpha_dot, phi1_dot, Fx, Fy, Fz,
               out)  # fmt: skip
