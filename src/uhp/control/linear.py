"""A linearised analysis of the coupled-stability loop (CONTROL.md §5 ``coupled_stability``).

One tangential axis at the rest pose, sampled exactly at the control period: the handle (the
Pantograph's apparent mass ``m_bar = M_alpha(0) / (c l3)²`` and the arm's mass on the arm's
stiffness and damping), one drum on its two springs (``k_tors = (k_A + k_C) r_p1²`` against
the deflection ``δ = q_m - q_kin(x)`` from the angle that keeps the springs' stretch while the
handle moves, ``q_kin = x / (c r_p1)``; the drive's force at the handle is ``K_F δ`` with
``K_F = k_tors / (c r_p1)``), the zero-order hold, and every filter of the controller as it
runs: the estimator's tracking filter for the rates, the momentum observer (``virtual``), the
force loop's filter and integral, the encoder's rate filter, the set point solve, the PD and
its feedforward.  Linearised: the Coulomb friction is taken as cancelled by its feedforward
(it is, while the drum follows its set point's rate), the viscous friction as modelled, the
pretension's centring as cancelled by the set point solve.  The loop is stable when the
spectral radius of its one-period map is below 1; :func:`linear_stability_limit` bisects
``K_v`` for it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from .. import dynamics as dy
from ..differentiator import TrackingFilter
from ..estimate import MOMENTUM_GAIN
from ..params import Params
from .controller import DEFAULT_FORCE_LOOP, DEFAULT_SEA, ForceLoop
from .sea import SEAGains

__all__ = ["closed_loop_map", "linear_stability_limit", "spectral_radius"]

_X, _V, _Q, _QD, _W1, _W2, _E, _I, _FO, _QP, _QDM = range(11)
_N = 11


def _e(i: int) -> np.ndarray:
    v = np.zeros(_N)
    v[i] = 1.0
    return v


def _plant(p: Params, arm: tuple[float, float, float], dt: float):
    """The handle and the drum: ``z = (x, v, q, q')``, one period of ZOH torque."""
    pp, d = p.pantograph, p.drive
    c, r = p.c, d.r_p1
    m_bar = float(dy.mass_matrix(p, np.zeros(2))[0, 0]) / (c * pp.l3) ** 2
    m_tot = m_bar + arm[0]
    k_tors = (d.k_S[0] + d.k_S[2]) * r * r
    g_k = 1.0 / (c * r)
    K_F = k_tors * g_k
    I_m, B_m = p.motors[0].I_m, p.motors[0].B_m  # drum 1 (cables A, C)
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(K_F * g_k + arm[1]) / m_tot, -arm[2] / m_tot, K_F / m_tot, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [k_tors * g_k / I_m, 0.0, -k_tors / I_m, -B_m / I_m],
    ])  # fmt: skip
    B = np.array([0.0, 0.0, 0.0, 1.0 / I_m])
    Maug = np.zeros((5, 5))
    Maug[:4, :4], Maug[:4, 4] = A * dt, B * dt
    E = expm(Maug)
    consts = dict(m_bar=m_bar, m_tot=m_tot, k_tors=k_tors, g_k=g_k, K_F=K_F, B_m=B_m)
    return E[:4, :4], E[:4, 4], consts


def closed_loop_map(
    p: Params,
    K_v: float,
    feedback: str,
    *,
    B_v: float = 10.0,
    arm: tuple[float, float, float] = (1.5, 2000.0, 20.0),
    force_loop: ForceLoop | None = DEFAULT_FORCE_LOOP,
    sea: SEAGains = DEFAULT_SEA,
    dt: float = 1e-3,
) -> np.ndarray:
    """The one-period map (11 x 11) of the linearised loop (module docstring); ``arm`` is
    (mass [kg], stiffness [N/m], damping [N·s/m]) of the rigid contact."""
    Phi, Gam, k = _plant(p, arm, dt)
    _, b_v, b_a, a = TrackingFilter().coefficients(dt)
    w = _e(_X) - a[1] * _e(_W1) - a[2] * _e(_W2)  # the filter's state at k (direct form II)
    v_hat = b_v[0] * w + b_v[1] * _e(_W1) + b_v[2] * _e(_W2)
    a_hat = b_a[0] * w + b_a[1] * _e(_W1) + b_a[2] * _e(_W2)
    v_fb = _e(_V) if feedback == "truth" else v_hat
    F_drive = k["K_F"] * (_e(_Q) - k["g_k"] * _e(_X))
    xdd = (F_drive - arm[1] * _e(_X) - arm[2] * _e(_V)) / k["m_tot"]
    a_o = math.exp(-MOMENTUM_GAIN * dt)
    F_obs = a_o * _e(_FO) + (1.0 - a_o) * (F_drive - k["m_bar"] * a_hat)
    F_meas = F_obs if feedback == "virtual" else F_drive - k["m_bar"] * xdd
    F_des = -K_v * _e(_X) - B_v * v_fb
    if force_loop is None:
        e_new, i_new, F_cmd = np.zeros(_N), np.zeros(_N), F_des
    else:
        a_f = math.exp(-2.0 * math.pi * force_loop.cutoff * dt)
        e_new = a_f * _e(_E) + (1.0 - a_f) * (F_des - F_meas)
        i_new = _e(_I) + force_loop.K_i * dt * e_new
        F_cmd = F_des + force_loop.K_f * e_new + i_new
    q_des = k["g_k"] * _e(_X) + F_cmd / k["K_F"]
    qd_des = k["g_k"] * v_fb
    a_r = math.exp(-dt / sea.rate_time_constant)
    qdm = a_r * _e(_QDM) + (1.0 - a_r) * (_e(_Q) - _e(_QP)) / dt
    tau = (k["k_tors"] * F_cmd / k["K_F"] + k["B_m"] * qd_des + sea.Kp * (q_des - _e(_Q))
           + sea.Kd * (qd_des - qdm))  # fmt: skip
    T = np.zeros((_N, _N))
    T[:4, :4] = Phi
    T[:4] += np.outer(Gam, tau)
    T[_W1], T[_W2], T[_E], T[_I] = w, _e(_W1), e_new, i_new
    T[_FO] = F_obs if feedback == "virtual" else 0.0
    T[_QP], T[_QDM] = _e(_Q), qdm
    return T


def spectral_radius(T: np.ndarray) -> float:
    """The largest eigenvalue modulus of a one-period map (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(T))))


def linear_stability_limit(
    p: Params, feedback: str, *, K_range: tuple[float, float] = (50.0, 3000.0), **kw
) -> tuple[float, bool]:
    """The largest stable ``K_v`` [N/m] of the linearised loop in ``K_range`` by bisection,
    and whether it is censored (stable at the top)."""
    lo, hi = K_range
    if spectral_radius(closed_loop_map(p, hi, feedback, **kw)) < 1.0:
        return hi, True
    if spectral_radius(closed_loop_map(p, lo, feedback, **kw)) >= 1.0:
        return lo, False
    while hi / lo > 1.001:
        mid = math.sqrt(lo * hi)
        if spectral_radius(closed_loop_map(p, mid, feedback, **kw)) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo, False
