"""SEA drive system (paper §3, spec §2): cables, springs, forward solve, forces, Eq 19.

Conventions (spec §1-2): ``P_Tr`` is ``(..., 3)`` in the world frame with origin ``P0``;
``q_m = (q_m1, q_m2)`` is ``(..., 2)`` drum angles; spring elongations ``n_S = (n_SA, n_SB, n_SC,
n_SD)`` are ``(..., 4)``, tension-positive and zero at rest.  Cables are indexed
``A, B, C, D = 0, 1, 2, 3``.  Leading axes are samples: one code path serves one sample and a
million.

The drive knows nothing of the Pantograph; the two meet only at ``P_Tr`` (see
:mod:`uhp.estimators.estimate`).  The one Pantograph fact the forward solve needs, the sphere of
radius ``l3`` about ``P_E`` on which ``P_Tr`` lies (Eq 9), is a parameter of the solve.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from . import kernels as K
from .constants import CABLE_AXIS, model
from .flags import Flag, describe_flags
from .params import Params

__all__ = [
    "CABLES",
    "CableGeometry",
    "DriveSolution",
    "DriveSolveError",
    "DriveState",
    "cable_angles",
    "cable_geometry",
    "drive_state",
    "motor_acceleration",
    "motor_friction",
    "motor_torque_from_current",
    "motor_torque_required",
    "motor_values",
    "solve_transmission_point",
    "spring_elongations",
    "spring_energy",
    "spring_jacobian",
    "spring_torques",
    "spring_torques_from_motor",
    "tensions",
    "transmission_force_gradient",
    "transmission_force_span",
]

CABLES = ("A", "B", "C", "D")
_S_AXIS = np.array(CABLE_AXIS)  # world axis of each cable's in-plane coordinate (uhp.model)


class DriveSolveError(ValueError):
    """The forward drive solve failed for a sample (not converged, or off the sphere)."""


def _table(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model's cable table as (4,) arrays: centre ``s_c``, radius ``r``, side σ."""
    m = model(p)
    return np.array(m.cable_s_c), np.array(m.cable_r), np.array(m.cable_sigma)


class CableGeometry(NamedTuple):
    """Geometry of the four cables at ``P_Tr`` (arrays with leading sample axes).

    Attributes
    ----------
    P_i : (..., 4, 3)
        Tangent points on the pulleys [m] (Eqs 4, 6-8, 12-14, 16 as corrected in spec §2).
    l : (..., 4, 3)
        Span vectors ``l_i = P_Tr - P_i`` [m] (Eqs 1, 10).
    length : (..., 4)
        Span lengths ``|l_i|`` [m] (Eqs 2, 11).
    wrap : (..., 4)
        Wrap angles ``vartheta_i = sigma_i theta_i`` [rad], positive for more wrap.
    grad : (..., 4, 3)
        ``∂(|l_i| + r_i vartheta_i)/∂P_Tr`` = ``∂n_i/∂P_Tr`` [-], exact.
    """

    P_i: np.ndarray
    l: np.ndarray
    length: np.ndarray
    wrap: np.ndarray
    grad: np.ndarray


def cable_geometry(p: Params, P_Tr: np.ndarray) -> CableGeometry:
    """Tangent points, spans, wrap angles and length gradients of all four cables (spec §2).

    Parameters
    ----------
    p : Params
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].  Any point outside the pulleys is accepted (the formulas do
        not need the sphere), which is what finite-difference checks use.

    Returns
    -------
    CableGeometry
    """
    P = np.asarray(P_Tr, dtype=float)
    s_c, r, sigma = _table(p)
    s_axis, u_axis = _S_AXIS, 1 - _S_AXIS
    s, u = P[..., s_axis], P[..., u_axis]  # (..., 4)
    z = P[..., 2:3]
    L, wrap, ts, tz, gs, gz, gu = K.cable(s, z, u, s_c, r, sigma)
    shape = np.broadcast_shapes(s.shape, z.shape)
    P_i = np.zeros((*shape, 3))
    grad = np.zeros((*shape, 3))
    idx = np.arange(4)
    P_i[..., idx, s_axis] = ts
    P_i[..., 2] = tz
    grad[..., idx, s_axis] = gs
    grad[..., idx, u_axis] = gu
    grad[..., 2] = gz
    return CableGeometry(P_i=P_i, l=P[..., None, :] - P_i, length=L, wrap=wrap, grad=grad)


def spring_elongations(p: Params, P_Tr: np.ndarray, q_m: np.ndarray) -> np.ndarray:
    """Spring elongations ``n_S(P_Tr, q_m)``, Eqs 3 and 15 as corrected in spec §2.

    ``n_i = |l_i| + r_i vartheta_i + s_i r_p1 q_mj - L0_i``.

    Parameters
    ----------
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].
    q_m : array_like, shape (..., 2)
        Drum angles [rad].

    Returns
    -------
    n_S : ndarray, shape (..., 4)
        ``(n_SA, n_SB, n_SC, n_SD)`` [m], tension-positive.
    """
    return _elongations(p, cable_geometry(p, P_Tr), q_m)


def _elongations(p: Params, g: CableGeometry, q_m: np.ndarray) -> np.ndarray:
    m = model(p)
    q = np.asarray(q_m, dtype=float)
    q1, q2 = q[..., 0], q[..., 1]
    n = [K.elongation(j, g.length[..., j], g.wrap[..., j], q1, q2, m) for j in range(4)]
    return np.stack(n, axis=-1)


def spring_jacobian(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    """``∂n_S/∂P_Tr``, shape (..., 4, 3) [-]; ``∂n_S/∂q_m`` is the constant ``s_i r_p1``."""
    return cable_geometry(p, P_Tr).grad


def spring_energy(p: Params, n_S: np.ndarray) -> np.ndarray:
    """Spring potential ``U_s = Σ (T0 n_i + ½ k_i n_i²)`` [J] (spec §2), shape (...)."""
    n = np.asarray(n_S, dtype=float)
    return np.sum(p.drive.T0 * n + 0.5 * np.asarray(p.drive.k_S) * n * n, axis=-1)


def tensions(p: Params, n_S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cable tensions ``T_i = T0 + k_i n_i`` [N] and the slack flag (spec §1).

    Returns
    -------
    T : ndarray, shape (..., 4)
    flags : ndarray of int, shape (...)
        :attr:`Flag.SLACK_CABLE` where some ``T_i <= 0``.  The linear model is kept there
        (a real cable would carry 0 N), so that ``T0 = 0`` reproduces the paper's form.
    """
    n, m = np.asarray(n_S, dtype=float), model(p)
    T = np.stack([K.tension(j, n[..., j], m) for j in range(4)], axis=-1)
    flags = np.where(np.any(T <= 0.0, axis=-1), int(Flag.SLACK_CABLE), 0)
    return T, flags


def transmission_force_span(p: Params, P_Tr: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Transmission force, span form: ``F_Tr = -Σ T_i l̂_i`` [N] (Eqs 24-27, corrected).

    Every cable pulls ``P_Tr`` towards its own tangent point.  The spec's estimators used it;
    uhp's use the gradient form (:func:`transmission_force_gradient`): with the spring torques
    ``tau_S = +∂U_s/∂q_m``, only that form balances the drive's power (docs/model.md).  Kept
    for comparison with the paper.  Shape (..., 3).
    """
    return _span_force(cable_geometry(p, P_Tr), T)


def _span_force(g: CableGeometry, T: np.ndarray) -> np.ndarray:
    lhat = g.l / g.length[..., None]
    return -np.einsum("...i,...ij->...j", np.asarray(T, dtype=float), lhat)


def transmission_force_gradient(p: Params, P_Tr: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Transmission force, gradient form: ``F_Tr = -∂U_s/∂P_Tr = -Σ T_i ∂n_i/∂P_Tr`` [N].

    Exact energy gradient: the estimators, the identification and the simulators use it (it
    conserves energy).  It differs from the span form only through the out-of-plane part of
    the spans; see spec §2.  Shape (..., 3).
    """
    return _gradient_force(cable_geometry(p, P_Tr), T)


def _gradient_force(g: CableGeometry, T: np.ndarray) -> np.ndarray:
    return -np.einsum("...i,...ij->...j", np.asarray(T, dtype=float), g.grad)


def spring_torques(p: Params, T: np.ndarray) -> np.ndarray:
    """Spring torques on the drums, ``tau_S1 = r_p1 (T_A - T_C)``, ``tau_S2 = r_p1 (T_B - T_D)``.

    Eqs 20-23 as corrected in spec §2 (errata 5-6): equal to ``+∂U_s/∂q_m``.  [N·m], (..., 2).
    """
    T = np.asarray(T, dtype=float)
    return np.stack(K.spring_torques(*np.moveaxis(T, -1, 0), model(p)), axis=-1)


def cable_angles(p: Params, P_Tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cable azimuths ``beta_i`` and elevations ``delta_i`` [rad], Eqs 17-18 with ``atan2``.

    ``beta`` is measured in the xy-plane from each cable's SEA axis: ``beta_A = atan2(l_Ay,
    l_Ax)``, ``beta_B = atan2(l_Bx, -l_By)``, ``beta_C = atan2(l_Cy, -l_Cx)``, ``beta_D =
    atan2(l_Dx, l_Dy)``; ``delta_i = atan2(l_iz, |l_i,xy|)``.  Both (..., 4).
    """
    l = cable_geometry(p, P_Tr).l
    lx, ly, lz = l[..., 0], l[..., 1], l[..., 2]
    beta = np.stack(
        [
            np.arctan2(ly[..., 0], lx[..., 0]),
            np.arctan2(lx[..., 1], -ly[..., 1]),
            np.arctan2(ly[..., 2], -lx[..., 2]),
            np.arctan2(lx[..., 3], ly[..., 3]),
        ],
        axis=-1,
    )
    delta = np.arctan2(lz, np.hypot(lx, ly))
    return beta, delta


class DriveSolution(NamedTuple):
    """Result of :func:`solve_transmission_point`.

    Attributes
    ----------
    P_Tr : ndarray, shape (..., 3)
        Transmission point [m]; NaN where ``flags`` is non-zero.
    flags : ndarray of int, shape (...)
        :class:`~uhp.model.flags.Flag` bits: ``NON_FINITE_INPUT``, ``NOT_CONVERGED``,
        ``OUTSIDE_WORKSPACE`` (no solution on the lower hemisphere).
    iterations : ndarray of int, shape (...)
        Newton iterations used.
    """

    P_Tr: np.ndarray
    flags: np.ndarray
    iterations: np.ndarray


def solve_transmission_point(
    p: Params,
    q_m: np.ndarray,
    n_SA: np.ndarray,
    n_SB: np.ndarray,
    *,
    errors: Literal["raise", "flag"] = "raise",
    tol: float = K.SOLVE_TOL,
    max_iter: int = K.MAX_ITER,
) -> DriveSolution:
    """Forward drive kinematics ``(q_m1, q_m2, n_SA, n_SB) -> P_Tr`` (Eqs 5-9, spec §2).

    Solves ``n_A(P_Tr, q_m) = n_SA``, ``n_B(P_Tr, q_m) = n_SB`` for ``(x_Tr, y_Tr)`` with
    ``z_Tr = l3 - sqrt(l3² - x² - y²)`` (Eq 9) by Newton's method with the analytic Jacobian,
    from the linear guess ``x = n_SA - r_p1 q_m1``, ``y = r_p1 q_m2 - n_SB`` (plus the
    second-order span correction).  The loop is
    compiled (Numba) and runs per sample without Python overhead; steps that would leave the
    sphere are halved.

    Parameters
    ----------
    q_m : array_like, shape (..., 2)
        Drum angles [rad].
    n_SA, n_SB : array_like, shape (...)
        Measured upper spring elongations [m].
    errors : {"raise", "flag"}
        ``"raise"``: raise :class:`DriveSolveError` naming the first failed sample.
        ``"flag"``: return NaN and flags for failed samples.
    tol : float
        Convergence threshold [m] on the position error predicted from the quadratic
        convergence of the last two Newton steps.
    max_iter : int
        Iteration limit; a sample that needs more is ``NOT_CONVERGED``.

    Returns
    -------
    DriveSolution
    """
    q = np.asarray(q_m, dtype=float)
    a, b = np.broadcast_arrays(np.asarray(n_SA, dtype=float), np.asarray(n_SB, dtype=float))
    shape = np.broadcast_shapes(q.shape[:-1], a.shape)
    q = np.broadcast_to(q, (*shape, 2)).reshape(-1, 2)
    a = np.broadcast_to(a, shape).ravel()
    b = np.broadcast_to(b, shape).ravel()
    P, flags, its = K.solve_drive(
        K.kernel_array(q[:, 0]),
        K.kernel_array(q[:, 1]),
        K.kernel_array(a),
        K.kernel_array(b),
        model(p),
        tol,
        max_iter,
    )
    P = P.reshape(*shape, 3)
    flags = flags.reshape(shape)
    its = its.reshape(shape)
    if errors == "raise" and np.any(flags):
        i = int(np.flatnonzero(flags.ravel())[0])
        if len(shape) == 1:
            where = f"sample {i}"
        elif shape:
            where = f"sample {tuple(int(j) for j in np.unravel_index(i, shape))}"
        else:
            where = "the sample"
        raise DriveSolveError(
            f"forward drive solve failed at {where}: "
            f"{describe_flags(int(flags.ravel()[i]))} (q_m = {q[i].tolist()}, "
            f"n_SA = {float(a[i])!r}, n_SB = {float(b[i])!r}); "
            f"{int(np.count_nonzero(flags))} sample(s) failed"
        )
    return DriveSolution(P_Tr=P, flags=flags, iterations=its)


class DriveState(NamedTuple):
    """Drive statics at one configuration (see :func:`drive_state`)."""

    P_Tr: np.ndarray  #: (..., 3) transmission point [m]
    n_S: np.ndarray  #: (..., 4) spring elongations [m]
    T: np.ndarray  #: (..., 4) tensions [N]
    F_Tr: np.ndarray  #: (..., 3) transmission force on the Pantograph [N]
    tau_S: np.ndarray  #: (..., 2) spring torques on the drums [N m]
    flags: np.ndarray  #: (...) SLACK_CABLE and SPRING_OVER_RANGE bits


def drive_state(
    p: Params,
    P_Tr: np.ndarray,
    q_m: np.ndarray,
    *,
    form: Literal["span", "gradient"] = "gradient",
) -> DriveState:
    """Springs, tensions, ``F_Tr`` and ``tau_S`` at ``(P_Tr, q_m)`` (spec §2).

    Parameters
    ----------
    form : {"span", "gradient"}
        Which transmission force: the energy gradient (the default: what the estimators, the
        identification and the simulators use, the force whose work the springs' energy and
        ``tau_S`` balance), or the span form of the spec's estimators (``-Σ T_i l̂_i``).
    """
    g = cable_geometry(p, P_Tr)  # once: elongations and force share it
    n = _elongations(p, g, q_m)
    T, flags = tensions(p, n)
    over = np.any(np.abs(n) > p.drive.n_max, axis=-1)
    flags = flags | np.where(over, int(Flag.SPRING_OVER_RANGE), 0)
    F = _span_force(g, T) if form == "span" else _gradient_force(g, T)
    return DriveState(
        P_Tr=np.asarray(P_Tr, float), n_S=n, T=T, F_Tr=F, tau_S=spring_torques(p, T), flags=flags
    )


# ---------------------------------------------------------------------------------------------
# Motor dynamics, Eq 19 at the drum: I_m q̈ + B_m q̇ + F_c tanh(c_f q̇) = tau_m - tau_S


def motor_values(p: Params, name: str, drum: int | None = None) -> np.ndarray | float:
    """One motor parameter ``name`` of :class:`~uhp.model.params.MotorParams`: of drum ``drum`` (0
    or 1), or both drums' as a (2,) array that broadcasts over a last axis of drums."""
    if drum is not None:
        return float(getattr(p.motors[drum], name))
    return np.array([getattr(m, name) for m in p.motors], dtype=float)


def motor_torque_from_current(p: Params, i: np.ndarray, drum: int | None = None) -> np.ndarray:
    """Drum torque from motor current, ``tau_m = N·eta·k_t·i`` [N·m] (spec §2; ``i`` in A).

    ``i`` has the drums on its last axis, or is drum ``drum``'s (as every function here).
    """
    gain = motor_values(p, "N_gear", drum) * motor_values(p, "eta_gear", drum)
    return gain * motor_values(p, "k_t", drum) * np.asarray(i, dtype=float)


def motor_friction(p: Params, q_m_dot: np.ndarray, drum: int | None = None) -> np.ndarray:
    """Friction torque at the drum ``B_m q̇ + F_c tanh(c_f q̇)`` [N·m] (Eq 19)."""
    w = np.asarray(q_m_dot, dtype=float)
    B_m, F_c, c_f = (motor_values(p, n, drum) for n in ("B_m", "F_c", "c_f"))
    return B_m * w + F_c * np.tanh(c_f * w)


def motor_torque_required(
    p: Params,
    q_m_dot: np.ndarray,
    q_m_ddot: np.ndarray,
    tau_S: np.ndarray,
    drum: int | None = None,
) -> np.ndarray:
    """Motor drum torque that produces a given motion against the springs (Eq 19) [N·m]."""
    I_m = motor_values(p, "I_m", drum)
    return I_m * np.asarray(q_m_ddot, dtype=float) + motor_friction(p, q_m_dot, drum) + tau_S


def spring_torques_from_motor(
    p: Params,
    tau_m: np.ndarray,
    q_m_dot: np.ndarray,
    q_m_ddot: np.ndarray,
    drum: int | None = None,
) -> np.ndarray:
    """Spring torque on the drums estimated from the motor torque and motion (Eq 19) [N·m]."""
    return (
        np.asarray(tau_m, dtype=float)
        - motor_values(p, "I_m", drum) * np.asarray(q_m_ddot, dtype=float)
        - motor_friction(p, q_m_dot, drum)
    )


def motor_acceleration(
    p: Params,
    q_m_dot: np.ndarray,
    tau_m: np.ndarray,
    tau_S: np.ndarray,
    drum: int | None = None,
) -> np.ndarray:
    """Drum acceleration from Eq 19 (forward motor dynamics) [rad/s²]."""
    net = np.asarray(tau_m, dtype=float) - tau_S - motor_friction(p, q_m_dot, drum)
    return net / motor_values(p, "I_m", drum)
