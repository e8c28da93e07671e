"""The digital twin's simulator: motors, springs, Pantograph, user, in one compiled loop.

State ``x = (alpha, phi1, alpha', phi1', q_m1, q_m2, q_m1', q_m2')`` (rad, rad/s).  Physics:

* **Drive** (spec §2): four springs with pretension, ``T_i = T0 + k_i n_i``, acting on the
  Pantograph by the *gradient form* ``F_Tr = -∂U_s/∂P_Tr`` and on the drums by
  ``tau_S = +∂U_s/∂q_m``, so that the spring energy ``U_s`` balances exactly.
* **Motors** (Eq 19): ``I_m q̈_m + B_m q̇_m + F_c tanh(c_f q̇_m) = tau_m - tau_S``, with
  ``tau_m`` from a PD position loop on ``q_m`` at the control rate (1 kHz), held constant over
  each period (zero-order hold) and saturated at ``tau_max``; or ``tau_m = 0`` (uncontrolled).
* **Pantograph** (spec §3): ``M q̈ + C q̇ + G = J_Trᵀ (F_Tr + J_xᵀ F_Cn) - D q̇`` with the
  truth robot's unmodelled joint damping ``D``; optionally locked at ``P_Tr = P0``.
* **User** (spec §7): an arm impedance on the handle, ``F_Cn = K (P_ref - P_Cn) + B (Ṗ_ref -
  Ṗ_Cn) + F_ext``, whose mass ``m_arm`` moves with the handle (added to ``M``: ``½ m_arm
  |Ṗ_Cn|²`` with ``Ṗ_Cn = -c J_Tr q̇``); ``P_ref``, ``Ṗ_ref`` and ``F_ext`` (e.g. tremor) are
  sampled at the control rate and held over each period.

Integrator: classical fixed-step RK4 with ``substeps`` steps per control period (default 2,
i.e. 0.5 ms at 1 kHz).  The fastest continuous dynamics are the Coulomb friction's
``F_c c_f / I_m ≈ 770 1/s`` (``h λ ≈ 0.4``) and the springs' ~30 rad/s, inside RK4's stability
region (2.8) with a wide margin; the tests check that halving the step changes the result by
less than a stated bound (fourth-order convergence: 1e-11 rad, 5e-7 rad/s in the drum rates
over 5 s) and that the undamped, uncontrolled system conserves energy (3e-9 J of ~10 J).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .. import _kernels as K
from ..dynamics import _mass_consts
from ..params import Params

__all__ = ["Controller", "SimResult", "User", "simulate", "state_energy"]


@dataclass(frozen=True)
class Controller:
    """PD position loop on the drum angles at the control rate (spec §7).

    Attributes
    ----------
    Kp : float
        Proportional gain [N·m/rad].
    Kd : float
        Derivative gain [N·m·s/rad].
    tau_max : float
        Saturation of the drum torque [N·m] (the motor's peak torque at the drum).
    """

    Kp: float = 200.0
    Kd: float = 2.0
    tau_max: float = 4.0


@dataclass(frozen=True)
class User:
    """The user's arm as an impedance on the handle (spec §7).

    Attributes
    ----------
    mass : float
        Arm mass moving with the handle [kg].
    stiffness : float
        Stiffness towards the reference path [N/m].
    damping : float
        Damping towards the reference velocity [N·s/m].
    """

    mass: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0


@dataclass(frozen=True)
class SimResult:
    """Sampled trajectory of :func:`simulate`, one row per control period.

    Attributes
    ----------
    t : (N,) times [s]
    x : (N, 8) state at ``t`` (see the module docstring)
    tau_m : (N, 2) drum torque applied from ``t`` to ``t + dt`` [N·m]
    F_Cn : (N, 3) force of the user on the handle at ``t`` [N]: the arm's impedance force less
        the arm's own inertia, ``F_imp - m_arm P̈_Cn`` (what a force sensor there measures)
    """

    t: np.ndarray
    x: np.ndarray
    tau_m: np.ndarray
    F_Cn: np.ndarray


@numba.njit(cache=True)
def _rhs(x, tau1, tau2, Pr, Vr, Fe, d, mk, uc, out):
    """Time derivative of the state into ``out`` (module docstring); returns the force on the
    handle."""
    a, f, ad, fd, q1, q2, w1, w2 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    l1, l2, r1, r2, kA, kB, kC, kD, T0 = d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8]
    I_m, B_m, F_c, c_f, l3, L_C, g = d[9], d[10], d[11], d[12], d[13], d[14], d[15]
    m_arm, K_arm, B_arm, D_joint, locked = uc[0], uc[1], uc[2], uc[3], uc[4]
    sa, ca, s1, c1 = np.sin(a), np.cos(a), np.sin(f), np.cos(f)
    x_ = -l3 * c1 * sa
    y_ = -l3 * s1
    z_ = l3 - l3 * c1 * ca
    # springs: gradient form on P_Tr, and the drum torques (spec §2)
    Fx = 0.0
    Fy = 0.0
    Fz = 0.0
    TA = TB = TC = TD = 0.0
    for j in range(4):
        xz = j == 0 or j == 2
        s = x_ if xz else y_
        u = y_ if xz else x_
        s_c = (-l1, l1, l2, -l2)[j]
        r = (r1, r1, r2, r2)[j]
        sig = (1.0, -1.0, -1.0, 1.0)[j]
        L, wr, _, _, gs, gz, gu = K._cable(s, z_, u, s_c, r, sig)
        if j == 0:
            T = T0 + kA * (L + r * wr + r1 * q1 - l1)
            TA = T
        elif j == 1:
            T = T0 + kB * (L + r * wr + r1 * q2 - l1)
            TB = T
        elif j == 2:
            T = T0 + kC * (L + r * wr - r1 * q1 - l2)
            TC = T
        else:
            T = T0 + kD * (L + r * wr - r1 * q2 - l2)
            TD = T
        if xz:
            Fx -= T * gs
            Fy -= T * gu
        else:
            Fx -= T * gu
            Fy -= T * gs
        Fz -= T * gz
    tS1 = r1 * (TA - TC)
    tS2 = r1 * (TB - TD)
    out[4] = w1
    out[5] = w2
    out[6] = (tau1 - tS1 - B_m * w1 - F_c * np.tanh(c_f * w1)) / I_m
    out[7] = (tau2 - tS2 - B_m * w2 - F_c * np.tanh(c_f * w2)) / I_m
    # J_Tr columns (spec §3) and the handle's position and velocity (Eq 29, 39)
    cc = L_C / l3
    ja0, ja2 = -l3 * c1 * ca, l3 * c1 * sa
    jf0, jf1, jf2 = l3 * s1 * sa, -l3 * c1, l3 * s1 * ca
    Cx, Cy, Cz = -cc * x_, -cc * y_, l3 + L_C - cc * z_
    Vx = -cc * (ja0 * ad + jf0 * fd)
    Vy = -cc * (jf1 * fd)
    Vz = -cc * (ja2 * ad + jf2 * fd)
    Ux = K_arm * (Pr[0] - Cx) + B_arm * (Vr[0] - Vx) + Fe[0]
    Uy = K_arm * (Pr[1] - Cy) + B_arm * (Vr[1] - Vy) + Fe[1]
    Uz = K_arm * (Pr[2] - Cz) + B_arm * (Vr[2] - Vz) + Fe[2]
    if locked != 0.0:
        out[0] = out[1] = out[2] = out[3] = 0.0
        return Ux, Uy, Uz
    M_a, M_p, dM_a, dM_p, S, dS, _ = K._mass_terms(s1, c1, mk)
    # the arm's mass at the handle: ½ m c² l3² (cos² phi1 α̇² + φ̇1²)
    ma = m_arm * cc * cc * l3 * l3
    M_a += ma * c1 * c1
    M_p += ma
    dM_a += -2.0 * ma * c1 * s1
    # generalised forces: J_Trᵀ (F_Tr - c F_Cn) - D q̇
    Gx, Gy, Gz = Fx - cc * Ux, Fy - cc * Uy, Fz - cc * Uz
    Qa = ja0 * Gx + ja2 * Gz - D_joint * ad
    Qf = jf0 * Gx + jf1 * Gy + jf2 * Gz - D_joint * fd
    out[0] = ad
    out[1] = fd
    add = (Qa - dM_a * ad * fd + g * sa * S) / M_a
    fdd = (Qf - 0.5 * dM_p * fd * fd + 0.5 * dM_a * ad * ad - g * ca * dS) / M_p
    out[2] = add
    out[3] = fdd
    # What a force sensor at the handle measures is the arm's force minus the arm's own inertia:
    # F_Cn = F_imp - m_arm P̈_Cn, with P̈_Cn = -c (J_Tr q̈ + J̇_Tr q̇) (spec §3 second derivatives)
    Ax = ja0 * add + jf0 * fdd + l3 * (c1 * sa * (ad * ad + fd * fd) + 2.0 * s1 * ca * ad * fd)
    Ay = jf1 * fdd + l3 * s1 * fd * fd
    Az = ja2 * add + jf2 * fdd + l3 * (c1 * ca * (ad * ad + fd * fd) - 2.0 * s1 * sa * ad * fd)
    k_in = m_arm * cc
    return Ux + k_in * Ax, Uy + k_in * Ay, Uz + k_in * Az


@numba.njit(cache=True)
def _run(x0, qref, wref, Pref, Vref, Fext, dt, substeps, ctrl, d, mk, uc):
    N = qref.shape[0]
    X = np.empty((N, 8))
    TAU = np.empty((N, 2))
    FCN = np.empty((N, 3))
    x = x0.copy()
    xs = np.empty(8)  # stage state
    k1, k2, k3, k4 = np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    h = dt / substeps
    Kp, Kd, tmax, on = ctrl[0], ctrl[1], ctrl[2], ctrl[3]
    for k in range(N):
        X[k] = x
        t1 = t2 = 0.0
        if on != 0.0:
            t1 = Kp * (qref[k, 0] - x[4]) + Kd * (wref[k, 0] - x[6])
            t2 = Kp * (qref[k, 1] - x[5]) + Kd * (wref[k, 1] - x[7])
            t1 = min(max(t1, -tmax), tmax)
            t2 = min(max(t2, -tmax), tmax)
        TAU[k, 0] = t1
        TAU[k, 1] = t2
        Pr, Vr, Fe = Pref[k], Vref[k], Fext[k]
        # the first stage at the period's start also gives the logged force on the handle
        FCN[k, 0], FCN[k, 1], FCN[k, 2] = _rhs(x, t1, t2, Pr, Vr, Fe, d, mk, uc, k1)
        for j in range(substeps):
            if j > 0:
                _rhs(x, t1, t2, Pr, Vr, Fe, d, mk, uc, k1)
            for i in range(8):
                xs[i] = x[i] + 0.5 * h * k1[i]
            _rhs(xs, t1, t2, Pr, Vr, Fe, d, mk, uc, k2)
            for i in range(8):
                xs[i] = x[i] + 0.5 * h * k2[i]
            _rhs(xs, t1, t2, Pr, Vr, Fe, d, mk, uc, k3)
            for i in range(8):
                xs[i] = x[i] + h * k3[i]
            _rhs(xs, t1, t2, Pr, Vr, Fe, d, mk, uc, k4)
            for i in range(8):
                x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return X, TAU, FCN


def _consts(p: Params, user: User, joint_damping: float, locked: bool):
    dr, mo, pp = p.drive, p.motor, p.pantograph
    d = (
        dr.l1, dr.l2, dr.r_p1, dr.r_p2, *dr.k_S, dr.T0,
        mo.I_m, mo.B_m, mo.F_c, mo.c_f, pp.l3, p.L_C, pp.g,
    )  # fmt: skip
    uc = (user.mass, user.stiffness, user.damping, float(joint_damping), float(locked))
    return tuple(float(v) for v in d), _mass_consts(p), tuple(float(v) for v in uc)


def simulate(
    p: Params,
    x0: np.ndarray,
    n_steps: int,
    *,
    dt: float = 1e-3,
    substeps: int = 2,
    q_m_ref: np.ndarray | None = None,
    q_m_dot_ref: np.ndarray | None = None,
    controller: Controller | None = Controller(),
    user: User = User(),
    P_ref: np.ndarray | None = None,
    V_ref: np.ndarray | None = None,
    F_ext: np.ndarray | None = None,
    joint_damping: float = 0.0,
    pantograph_locked: bool = False,
    t0: float = 0.0,
) -> SimResult:
    """Simulate the robot for ``n_steps`` control periods from state ``x0`` (module docstring).

    Parameters
    ----------
    p : Params
        The robot simulated (the truth robot in the experiments).
    x0 : (8,) array
        Initial state.
    n_steps : int
        Control periods to simulate; the result has ``n_steps`` rows, at ``t0 + k dt``.
    dt : float
        Control and logging period [s].
    substeps : int
        RK4 steps per control period.
    q_m_ref, q_m_dot_ref : (n_steps, 2) arrays, optional
        Drum angle and rate references of the PD loop [rad, rad/s] (default 0).
    controller : Controller or None
        None: no motor torque at all (uncontrolled drums).
    user : User
        Arm impedance on the handle (default: nobody).
    P_ref, V_ref : (n_steps, 3) arrays, optional
        User's reference position [m] and velocity [m/s] of the handle (default: the rest
        position of ``P_Cn``, at rest).
    F_ext : (n_steps, 3) array, optional
        Extra force of the user on the handle, e.g. tremor [N].
    joint_damping : float
        Viscous damping on both Pantograph coordinates [N·m·s/rad].
    pantograph_locked : bool
        Hold the Pantograph at ``P_Tr = P0`` (``x0``'s Pantograph part must be 0).
    """
    n = int(n_steps)
    if n < 1 or substeps < 1 or not dt > 0:
        raise ValueError("need n_steps >= 1, substeps >= 1 and dt > 0")
    x0 = np.asarray(x0, dtype=float).reshape(8)
    if pantograph_locked and np.any(x0[:4] != 0.0):
        raise ValueError("a locked Pantograph starts (and stays) at P_Tr = P0: x0[:4] must be 0")

    def arr(a: np.ndarray | None, k: int, fill: np.ndarray) -> np.ndarray:
        if a is None:
            return np.ascontiguousarray(np.broadcast_to(fill, (n, k)), dtype=float)
        a = np.asarray(a, dtype=float)
        if a.shape != (n, k):
            raise ValueError(f"expected shape {(n, k)}, got {a.shape}")
        return np.ascontiguousarray(a)

    rest_Cn = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    qref = arr(q_m_ref, 2, np.zeros(2))
    wref = arr(q_m_dot_ref, 2, np.zeros(2))
    Pref = arr(P_ref, 3, rest_Cn)
    Vref = arr(V_ref, 3, np.zeros(3))
    Fext = arr(F_ext, 3, np.zeros(3))
    c = controller or Controller()
    ctrl = (float(c.Kp), float(c.Kd), float(c.tau_max), 0.0 if controller is None else 1.0)
    d, mk, uc = _consts(p, user, joint_damping, pantograph_locked)
    X, TAU, FCN = _run(x0, qref, wref, Pref, Vref, Fext, float(dt), int(substeps), ctrl, d, mk, uc)
    t = t0 + dt * np.arange(n)
    return SimResult(t=t, x=X, tau_m=TAU, F_Cn=FCN)


def state_energy(p: Params, x: np.ndarray, user_mass: float = 0.0) -> np.ndarray:
    """Total mechanical energy of states ``x`` (..., 8) [J]: kinetic (Pantograph, arm, drums)
    plus gravitational plus spring energy.  Conserved when nothing dissipates or drives."""
    from .. import drive
    from .. import dynamics as dy
    from .. import pantograph as pg

    x = np.asarray(x, dtype=float)
    q, qd, qm, wm = x[..., 0:2], x[..., 2:4], x[..., 4:6], x[..., 6:8]
    P = pg.P_Tr_from_angles(p, q[..., 0], q[..., 1])
    J = pg.J_Tr(p, q[..., 0], q[..., 1])
    V_Cn = -p.c * np.einsum("...ij,...j->...i", J, qd)
    kin = dy.kinetic_energy(p, q, qd) + 0.5 * user_mass * np.sum(V_Cn**2, -1)
    kin = kin + 0.5 * p.motor.I_m * np.sum(wm**2, -1)
    U_s = drive.spring_energy(p, drive.spring_elongations(p, P, qm))
    return kin + dy.gravity_energy(p, q) + U_s
