"""A linearised analysis of the coupled-stability loop (CONTROL.md §5 ``coupled_stability``).

One tangential axis at the rest pose, sampled exactly at the control period: the handle (the
Pantograph's apparent mass ``m_bar = M_alpha(0) / (c l3)²`` and the arm's mass on the arm's
stiffness and damping), one drum on its two springs (``k_tors = (k_A + k_C) r_p1²`` against
the deflection ``δ = q_m - q_kin(x)`` from the angle that keeps the springs' stretch while the
handle moves, ``q_kin = x / (c r_p1)``; the drive's force at the handle is ``K_F δ - K_c x``
with ``K_F = k_tors / (c r_p1)`` and the centring stiffness ``K_c`` of the pretension's
turning cables less gravity's, :func:`centring_stiffness`), the zero-order hold, and every
filter of the controller as it runs: the estimator's tracking filter for the rates, the
momentum observer (``virtual``, stepped as the estimator steps it), the force loop's filter
and integral, the encoder's rate filter, the set point solve (which compensates ``K_c`` at the
estimated position through the drum), the PD and its feedforward.  Linearised: the Coulomb
friction is taken as cancelled by its feedforward (it is, while the drum follows its set
point's rate), the viscous friction as modelled.  The loop is stable when the spectral radius
of its one-period map is below 1; :func:`linear_stability_limit` bisects ``K_v`` for it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from ..estimators.differentiator import TrackingFilter
from ..model import drive
from ..model import dynamics as dy
from ..model import pantograph as pg
from ..model.params import Params
from .controller import DEFAULT_FORCE_LOOP, DEFAULT_SEA, OBSERVER_GAIN, ForceLoop
from .sea import SEAGains

__all__ = [
    "ARM",
    "INPUTS",
    "N_STATE",
    "LoopMatrices",
    "centring_stiffness",
    "closed_loop_map",
    "linear_stability_limit",
    "loop_matrices",
    "plant_matrices",
    "spectral_radius",
]

_X, _V, _Q, _QD, _W1, _W2, _E, _I, _FO, _QP, _QDM, _VP, _FEP = range(13)
_N = 13
N_STATE = _N  #: the linearised loop's states: handle, drum, filters
#: the inputs after the states in :class:`LoopMatrices`: the position estimate's error [m],
#: the encoder's [rad], the force sensor's [N], an external tangential force on the handle [N]
INPUTS = ("eta", "e_q", "n_F", "F_ext")
_ETA, _EQ, _FN, _FX = range(_N, _N + 4)
_S = _N + 4
#: the rigid contact's arm (CONTROL.md §4): mass [kg], stiffness [N/m], damping [N·s/m]
ARM = (1.5, 2000.0, 20.0)
#: the state slots by name (the handle's position and rate, the drum's angle and rate, the
#: force loop's integral)
SLOTS = {"x": _X, "v": _V, "q": _Q, "q_dot": _QD, "i": _I}


def _e(i: int) -> np.ndarray:
    v = np.zeros(_S)
    v[i] = 1.0
    return v


def centring_stiffness(p: Params, h: float = 1e-6) -> float:
    """The handle's tangential stiffness [N/m] along ``x`` at the rest pose with the drums held
    at zero: ``-∂Q_alpha/∂alpha / (c l3)²`` of the drive's and gravity's generalised force
    ``Q_alpha = (J_Trᵀ F_Tr)_alpha - G_alpha`` (gradient-form ``F_Tr``, spec §2-3), by a
    central difference of ``h`` [rad].  It is the springs' series stiffness ``K_F g_k`` plus
    the pretension's geometric stiffness (the cables' tension turning with them) less
    gravity's negative stiffness."""

    def Q_alpha(a: float) -> float:
        a_, f_ = np.array(a), np.array(0.0)
        P = pg.P_Tr_from_angles(p, a_, f_)
        T, _ = drive.tensions(p, drive.spring_elongations(p, P, np.zeros(2)))
        F = drive.transmission_force_gradient(p, P, T)
        return float(pg.J_Tr(p, a_, f_)[:, 0] @ F - dy.gravity(p, np.array([a, 0.0]))[0])

    return -(Q_alpha(h) - Q_alpha(-h)) / (2.0 * h) / (p.c * p.pantograph.l3) ** 2


def plant_matrices(p: Params, arm: tuple[float, float, float], dt: float):
    """The handle and the drum, ``z = (x, v, q, q')``, over ``dt`` [s] of zero-order-held drum
    torque and external force on the handle: ``((Phi (4, 4), Gam (4,) per N·m, Gam_F (4,) per
    N), constants)``; ``arm`` as in :func:`loop_matrices`."""
    pp, d = p.pantograph, p.drive
    c, r = p.c, d.r_p1
    m_bar = float(dy.mass_matrix(p, np.zeros(2))[0, 0]) / (c * pp.l3) ** 2
    m_tot = m_bar + arm[0]
    k_tors = (d.k_S[0] + d.k_S[2]) * r * r
    g_k = 1.0 / (c * r)
    K_F = k_tors * g_k
    K_c = centring_stiffness(p) - K_F * g_k
    I_m, B_m = p.motors[0].I_m, p.motors[0].B_m  # drum 1 (cables A, C)
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(K_F * g_k + K_c + arm[1]) / m_tot, -arm[2] / m_tot, K_F / m_tot, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [k_tors * g_k / I_m, 0.0, -k_tors / I_m, -B_m / I_m],
    ])  # fmt: skip
    B = np.array([[0.0, 0.0], [0.0, 1.0 / m_tot], [0.0, 0.0], [1.0 / I_m, 0.0]])
    Maug = np.zeros((6, 6))
    Maug[:4, :4], Maug[:4, 4:] = A * dt, B * dt
    E = expm(Maug)
    consts = dict(m_bar=m_bar, m_tot=m_tot, k_tors=k_tors, g_k=g_k, K_F=K_F, K_c=K_c, B_m=B_m)
    return (E[:4, :4], E[:4, 4], E[:4, 5]), consts


class LoopMatrices(NamedTuple):
    """The linearised loop split at its nonlinearities: for the state and inputs ``s`` (the
    :data:`N_STATE` states, then the inputs of :data:`INPUTS`), the commanded handle force is
    ``F_cmd = f_cmd @ s`` [N], the drum torque ``tau = tau_s @ s + tau_F F_cmd`` [N·m], the
    force loop's next integral ``i_row @ s`` [N] and the next state ``A @ s + b_tau tau``.
    Without limits, the one-period map is ``A + outer(b_tau, tau_s + tau_F f_cmd)``."""

    A: np.ndarray  #: (N_STATE, N_STATE + len(INPUTS)) the map at zero torque
    b_tau: np.ndarray  #: (N_STATE,) the torque's column [1/(N·m)]
    f_cmd: np.ndarray  #: (N_STATE + len(INPUTS),) the commanded force's row
    tau_s: np.ndarray  #: (N_STATE + len(INPUTS),) the torque's row beside F_cmd
    tau_F: float  #: [N·m/N] the torque per newton of commanded force
    i_row: np.ndarray  #: (N_STATE + len(INPUTS),) the integral's row (anti-windup)
    qd_des: np.ndarray  #: (N_STATE + len(INPUTS),) the drum rate set point's row [rad/s]

    def linear_map(self) -> np.ndarray:
        """The one-period map on the states and inputs, no limits (N_STATE, N_STATE + 4)."""
        return self.A + np.outer(self.b_tau, self.tau_s + self.tau_F * self.f_cmd)


def loop_matrices(
    p: Params,
    K_v: float,
    feedback: str,
    *,
    B_v: float = 10.0,
    arm: tuple[float, float, float] = ARM,
    force_loop: ForceLoop | None = DEFAULT_FORCE_LOOP,
    sea: SEAGains = DEFAULT_SEA,
    observer_gain: float = OBSERVER_GAIN,
    dt: float = 1e-3,
) -> LoopMatrices:
    """The linearised loop (module docstring) with its inputs: the position estimate's error
    ``eta`` [m] (``virtual`` and ``sensor``: the online estimator's, which also makes its drive
    force ``K_F (q_meas - g_k x_est)``), the encoder's error ``e_q`` [rad], the force sensor's
    noise ``n_F`` [N] (``sensor``) and an external tangential force ``F_ext`` [N] on the
    handle; ``arm`` is (mass [kg], stiffness [N/m], damping [N·s/m]) of the rigid contact;
    the other keywords are the controller's (:class:`uhp.control.InteractionController`)."""
    (Phi, Gam, Gam_F), k = plant_matrices(p, arm, dt)
    x_m = _e(_X) + (0.0 if feedback == "truth" else _e(_ETA))  # the position fed back
    q_m = _e(_Q) + _e(_EQ)  # the encoder's reading
    _, b_v, _, a = TrackingFilter().coefficients(dt)
    w = x_m - a[1] * _e(_W1) - a[2] * _e(_W2)  # the filter's state at k (direct form II)
    v_hat = b_v[0] * w + b_v[1] * _e(_W1) + b_v[2] * _e(_W2)
    v_fb = _e(_V) if feedback == "truth" else v_hat
    F_drive = k["K_F"] * (_e(_Q) - k["g_k"] * _e(_X)) - k["K_c"] * _e(_X)
    xdd = (F_drive - arm[1] * _e(_X) - arm[2] * _e(_V) + _e(_FX)) / k["m_tot"]
    a_o = math.exp(-observer_gain * dt)
    F_est = k["K_F"] * (q_m - k["g_k"] * x_m) - k["K_c"] * x_m  # the estimator's drive force
    # the generalised-momentum observer as the estimator steps it (its momentum's difference,
    # the drive force's trapezoid: uhp.estimators.online_kernels.observe)
    u_obs = 0.5 * (F_est + _e(_FEP)) - k["m_bar"] * (v_hat - _e(_VP)) / dt
    F_obs = a_o * _e(_FO) + (1.0 - a_o) * u_obs
    F_meas = F_obs if feedback == "virtual" else F_drive - k["m_bar"] * xdd + _e(_FN)
    F_des = -K_v * x_m - B_v * v_fb
    if force_loop is None:
        e_new, i_new, F_cmd = np.zeros(_S), np.zeros(_S), F_des
    else:
        a_f = math.exp(-2.0 * math.pi * force_loop.cutoff * dt)
        e_new = a_f * _e(_E) + (1.0 - a_f) * (F_des - F_meas)
        i_new = _e(_I) + force_loop.K_i * dt * e_new
        F_cmd = F_des + force_loop.K_f * e_new + i_new
    qd_des = k["g_k"] * v_fb
    a_r = math.exp(-dt / sea.rate_time_constant)
    qdm = a_r * _e(_QDM) + (1.0 - a_r) * (q_m - _e(_QP)) / dt
    # tau = tau_S(q_des) + B_m qd_des + Kp (q_des - q_m) + Kd (qd_des - qdm), q_des = g_k x_m
    # + F_cmd / K_F: the part in F_cmd is tau_F F_cmd
    # (tau_S(q_des) = k_tors F_cmd / K_F: the springs' deflection at the set point)
    tau_s = k["B_m"] * qd_des + sea.Kp * (k["g_k"] * x_m - q_m) + sea.Kd * (qd_des - qdm)
    tau_s = tau_s + (k["k_tors"] + sea.Kp) * k["K_c"] / k["K_F"] * x_m
    A = np.zeros((_N, _S))
    A[:4, :4] = Phi
    A[:4] += np.outer(Gam_F, _e(_FX))
    A[_W1], A[_W2], A[_E], A[_I] = w, _e(_W1), e_new, i_new
    A[_FO] = F_obs if feedback == "virtual" else 0.0
    A[_QP], A[_QDM] = q_m, qdm
    A[_VP], A[_FEP] = v_hat, F_est
    b_tau = np.zeros(_N)
    b_tau[:4] = Gam
    tau_F = (k["k_tors"] + sea.Kp) / k["K_F"]
    return LoopMatrices(A, b_tau, F_cmd, tau_s, tau_F, i_new, qd_des)


def closed_loop_map(p: Params, K_v: float, feedback: str, **kw) -> np.ndarray:
    """The one-period map (N_STATE x N_STATE) of the linearised loop on its states (module
    docstring; keywords as :func:`loop_matrices`)."""
    return loop_matrices(p, K_v, feedback, **kw).linear_map()[:, :_N]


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
