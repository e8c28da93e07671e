"""Pantograph dynamics in ``q = (alpha, phi1)`` (paper §4.2, spec §3 "Dynamics").

Lagrangian model ``M(q) q̈ + C(q, q̇) q̇ + G(q) = J_Trᵀ (F_Tr + J_xᵀ F_Cn)`` of the five bodies
E1..E5, derived by hand from the plane-π kinematics of :mod:`uhp.model.pantograph`:

* A point of π with plane coordinates ``(y, w)`` (functions of ``phi1`` only) moves with
  ``v = ẏ e_y + ẇ e_w - w α̇ n`` (``n = e_w × e_y``), three orthogonal parts, so
  ``|v|² = ẏ² + ẇ² + w² α̇²``.
* A bar whose axis makes the in-plane angle ``psi`` with ``+w`` (towards ``+y``) turns with
  ``ω = α̇ e_y + ψ̇ n``; in its principal frame (axis, in-plane normal, ``n``) that is
  ``(α̇ sin psi, α̇ cos psi, ψ̇)``.  ``psi = phi1`` for E1-E3, ``phi2`` for E5 and
  ``pi/2 - phi3`` for E4 (hence E4's rate ``-phi3'``, erratum 13).

So the kinetic energy is ``½ M_alpha(phi1) α̇² + ½ M_phi(phi1) φ̇1²``: ``M`` is diagonal, with

``M_alpha = Σ m_i w_i² + Σ (I_a,i sin² psi_i + I_b,i cos² psi_i)``,
``M_phi = Σ m_i (y_i'² + w_i'²) + Σ I_n,i psi_i'²``  (``'`` = d/dphi1),

and the potential is ``U_g = g cos(alpha) Σ m_i w_i`` (height ``l3 + w cos alpha``).  The four-bar
enters through ``phi2(phi1)``, ``phi3(phi1)`` and their first two derivatives, from the loop
closure (:func:`fourbar_derivatives`).

Body centres of mass (spec §5), as plane coordinates: E1, E2, E3 on the actuated bar at
``s (sin phi1, cos phi1)`` with ``s = -l3 + lcm1``, ``l4 + d1 - lcm2``, ``l4 + d1 + lcm3``;
E4 at ``P_G + (l8 - lcm4)(cos phi3, sin phi3)`` (``lcm4`` from ``P_H`` towards ``P_G``); E5 at
``P_I + lcm5 (sin phi2, cos phi2)``.

Shapes: ``q``, ``q̇`` are ``(..., 2)``; ``M`` and ``C`` are ``(..., 2, 2)``; forces in the world
frame are ``(..., 3)``.  SI units.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import kernels as K
from . import pantograph as pg
from .constants import model
from .flags import Flag
from .params import Params

__all__ = [
    "FourBarDerivatives",
    "InverseDynamics",
    "MassMatrixTerms",
    "coriolis",
    "forward_dynamics",
    "fourbar_derivatives",
    "generalised_force",
    "gravity",
    "gravity_energy",
    "inverse_dynamics",
    "inverse_dynamics_and_contact_force",
    "kinetic_energy",
    "mass_matrix",
    "mass_matrix_terms",
    "tangential_contact_force",
    "tangential_form",
]


class FourBarDerivatives(NamedTuple):
    """``phi2``, ``phi3`` and their first two derivatives with respect to ``phi1``."""

    phi2: np.ndarray
    phi3: np.ndarray
    d_phi2: np.ndarray
    d_phi3: np.ndarray
    dd_phi2: np.ndarray
    dd_phi3: np.ndarray
    flags: np.ndarray


def fourbar_derivatives(p: Params, phi1: np.ndarray) -> FourBarDerivatives:
    """Four-bar angles and their derivatives in ``phi1``, from the loop closure.

    The closure ``L_G (sin phi1, cos phi1) + l8 (cos phi3, sin phi3) = (l10, 0) + l9 (sin phi2,
    cos phi2)`` differentiated once gives :func:`uhp.model.pantograph.fourbar_rates`; once more,
    ``A (phi2'', phi3'') = -b`` with the same matrix ``A = [[-l9 cos phi2, -l8 sin phi3],
    [l9 sin phi2, l8 cos phi3]]`` and ``b = L_G (-sin phi1, -cos phi1) - l8 phi3'² (cos phi3,
    sin phi3) + l9 phi2'² (sin phi2, cos phi2)``.
    """
    pp = p.pantograph
    f = np.asarray(phi1, dtype=float)
    fb = pg.fourbar(p, f)
    d2, d3, dd2, dd3 = K.fourbar_derivatives_sc(
        np.sin(f), np.cos(f), np.sin(fb.phi2), np.cos(fb.phi2), np.sin(fb.phi3), np.cos(fb.phi3),
        p.L_G, pp.l8, pp.l9,
    )  # fmt: skip
    return FourBarDerivatives(fb.phi2, fb.phi3, d2, d3, dd2, dd3, fb.flags)


class MassMatrixTerms(NamedTuple):
    """``M_alpha``, ``M_phi``, the mass moment ``S = Σ m_i w_i`` and their phi1-derivatives."""

    M_alpha: np.ndarray
    M_phi: np.ndarray
    dM_alpha: np.ndarray
    dM_phi: np.ndarray
    S: np.ndarray
    dS: np.ndarray
    flags: np.ndarray


def mass_matrix_terms(p: Params, phi1: np.ndarray) -> MassMatrixTerms:
    """The scalar functions of ``phi1`` that make ``M``, ``C`` and ``G`` (module docstring).

    Computed by :func:`uhp.model.kernels.mass_terms` from ``sin phi1`` and ``cos phi1`` (the
    four-bar's angles enter through their sines and cosines, from the bar directions).
    """
    f = np.asarray(phi1, dtype=float)
    with np.errstate(invalid="ignore"):
        M_a, M_p, dM_a, dM_p, S, dS, h2 = K.mass_terms(np.sin(f), np.cos(f), model(p))
    flags = np.where(h2 > 0.0, 0, int(Flag.OUTSIDE_WORKSPACE))
    return MassMatrixTerms(M_a, M_p, dM_a, dM_p, S, dS, flags)


def mass_matrix(p: Params, q: np.ndarray) -> np.ndarray:
    """``M(q) = diag(M_alpha(phi1), M_phi(phi1))`` [kg·m²], shape (..., 2, 2) (Eqs 42-49)."""
    t = mass_matrix_terms(p, np.asarray(q, float)[..., 1])
    M = np.zeros((*t.M_alpha.shape, 2, 2))
    M[..., 0, 0] = t.M_alpha
    M[..., 1, 1] = t.M_phi
    return M


def coriolis(p: Params, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
    """Christoffel-form ``C(q, q̇)`` [kg·m²/s], shape (..., 2, 2), with ``Ṁ - 2C`` skew.

    ``C = [[½ M_alpha' φ̇1, ½ M_alpha' α̇], [-½ M_alpha' α̇, ½ M_phi' φ̇1]]``.
    """
    q, qd = np.asarray(q, float), np.asarray(q_dot, float)
    t = mass_matrix_terms(p, q[..., 1])
    ad, fd = qd[..., 0], qd[..., 1]
    C = np.empty((*np.broadcast_shapes(t.M_alpha.shape, ad.shape), 2, 2))
    C[..., 0, 0] = 0.5 * t.dM_alpha * fd
    C[..., 0, 1] = 0.5 * t.dM_alpha * ad
    C[..., 1, 0] = -0.5 * t.dM_alpha * ad
    C[..., 1, 1] = 0.5 * t.dM_phi * fd
    return C


def gravity_energy(p: Params, q: np.ndarray) -> np.ndarray:
    """Gravitational energy ``U_g = g cos(alpha) Σ m_i w_i`` [J], zero-referenced at ``z = l3``."""
    q = np.asarray(q, float)
    t = mass_matrix_terms(p, q[..., 1])
    return p.pantograph.g * np.cos(q[..., 0]) * t.S


def gravity(p: Params, q: np.ndarray) -> np.ndarray:
    """``G(q) = ∂U_g/∂q = (-g sin(alpha) S, g cos(alpha) S')`` [N·m], shape (..., 2)."""
    q = np.asarray(q, float)
    *_, G_a, G_f, _ = _eom(p, q, np.zeros_like(q))
    return np.stack([G_a, G_f], axis=-1)


def kinetic_energy(p: Params, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
    """``½ q̇ᵀ M(q) q̇`` [J]."""
    qd = np.asarray(q_dot, float)
    t = mass_matrix_terms(p, np.asarray(q, float)[..., 1])
    return 0.5 * (t.M_alpha * qd[..., 0] ** 2 + t.M_phi * qd[..., 1] ** 2)


def generalised_force(
    p: Params, q: np.ndarray, F_Tr: np.ndarray, F_Cn: np.ndarray | None = None
) -> np.ndarray:
    """``Q = J_Trᵀ (F_Tr + J_xᵀ F_Cn) = J_Trᵀ (F_Tr - c F_Cn)`` [N·m], shape (..., 2).

    ``F_Tr`` is the drive's force on the bar at ``P_Tr``, ``F_Cn`` the user's force on the
    handle at ``P_Cn`` (world frame, N).  Their components along the bar do no work.
    """
    q = np.asarray(q, float)
    F = np.asarray(F_Tr, float)
    if F_Cn is not None:
        F = F - p.c * np.asarray(F_Cn, float)
    J = pg.J_Tr(p, q[..., 0], q[..., 1])
    return np.einsum("...ij,...i->...j", J, F)


def _eom(p: Params, q: np.ndarray, q_dot: np.ndarray):
    """``M`` diagonal, ``C q̇`` and ``G`` from :func:`uhp.model.kernels.eom_terms` (arrays)."""
    a, f = q[..., 0], q[..., 1]
    with np.errstate(invalid="ignore"):
        return K.eom_terms(
            np.sin(a), np.cos(a), np.sin(f), np.cos(f), q_dot[..., 0], q_dot[..., 1], model(p), 0.0
        )


def forward_dynamics(
    p: Params,
    q: np.ndarray,
    q_dot: np.ndarray,
    F_Tr: np.ndarray,
    F_Cn: np.ndarray | None = None,
    Q_extra: np.ndarray | None = None,
) -> np.ndarray:
    """``q̈ = M⁻¹ (Q - C q̇ - G)`` [rad/s²], shape (..., 2); ``Q_extra`` adds joint torques."""
    q, qd = np.asarray(q, float), np.asarray(q_dot, float)
    M_a, M_p, C_a, C_f, G_a, G_f, _ = _eom(p, q, qd)
    Q = generalised_force(p, q, F_Tr, F_Cn)
    if Q_extra is not None:
        Q = Q + Q_extra
    return np.stack([(Q[..., 0] - C_a - G_a) / M_a, (Q[..., 1] - C_f - G_f) / M_p], axis=-1)


def inverse_dynamics(p: Params, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
    """``M q̈ + C q̇ + G`` [N·m], shape (..., 2): the generalised force a motion needs."""
    q, qd, qdd = (np.asarray(v, float) for v in (q, q_dot, q_ddot))
    M_a, M_p, C_a, C_f, G_a, G_f, _ = _eom(p, q, qd)
    return np.stack([M_a * qdd[..., 0] + C_a + G_a, M_p * qdd[..., 1] + C_f + G_f], axis=-1)


def tangential_contact_force(
    p: Params, q: np.ndarray, F_Tr: np.ndarray, Q_needed: np.ndarray
) -> np.ndarray:
    """Tangential part of the user's force ``F_Cn`` that balances the dynamics [N], (..., 3).

    From ``J_Trᵀ (F_Tr - c F_Cn) = Q_needed`` (``Q_needed = M q̈ + C q̇ + G``):
    ``J_Trᵀ F_Cn = (J_Trᵀ F_Tr - Q_needed) / c``, and the force in the tangent plane with those
    generalised components is ``J_Tr (J_Trᵀ J_Tr)⁻¹ J_Trᵀ F_Cn``.  The component along the bar
    is taken by the joint at ``P_E`` and is unobservable from the drive (spec §3).
    """
    q = np.asarray(q, float)
    J = pg.J_Tr(p, q[..., 0], q[..., 1])
    Qc = (np.einsum("...ij,...i->...j", J, np.asarray(F_Tr, float)) - Q_needed) / p.c
    a, f = q[..., 0], q[..., 1]
    F = K.tangent_force(
        np.sin(a), np.cos(a), np.sin(f), np.cos(f), Qc[..., 0], Qc[..., 1], p.pantograph.l3
    )
    return np.stack(F, axis=-1)


class TangentialForm(NamedTuple):
    """The paper's 3×3 form on the tangent plane (spec §3): ``P_t F_Tr = D P̈ + C_P Ṗ + G_P
    - P_t J_xᵀ F_Cn``."""

    D: np.ndarray  #: (..., 3, 3) [kg]
    C_P: np.ndarray  #: (..., 3, 3) [kg/s]
    G_P: np.ndarray  #: (..., 3) [N]
    P_t: np.ndarray  #: (..., 3, 3) projector onto the tangent plane


def tangential_form(p: Params, q: np.ndarray, q_dot: np.ndarray) -> TangentialForm:
    """``D = J⁺ᵀ M J⁺``, ``C_P = J⁺ᵀ (C - M J⁺ J̇_Tr) J⁺``, ``G_P = J⁺ᵀ G`` (Eqs 52-54 corrected).

    ``J⁺ = (J_Trᵀ J_Tr)⁻¹ J_Trᵀ``; the form holds for the tangential part only (the component
    along the bar is taken by the joint at ``P_E``).
    """
    q, qd = np.asarray(q, float), np.asarray(q_dot, float)
    a, f = q[..., 0], q[..., 1]
    J = pg.J_Tr(p, a, f)
    Jd = pg.J_Tr_dot(p, a, f, qd[..., 0], qd[..., 1])
    Jp = pg.J_Tr_pinv(p, a, f)  # (..., 2, 3)
    JpT = np.swapaxes(Jp, -1, -2)
    M = mass_matrix(p, q)
    C = coriolis(p, q, qd)
    D = JpT @ M @ Jp
    C_P = JpT @ (C - M @ Jp @ Jd) @ Jp
    G_P = np.einsum("...ij,...j->...i", JpT, gravity(p, q))
    return TangentialForm(D=D, C_P=C_P, G_P=G_P, P_t=J @ Jp)


class InverseDynamics(NamedTuple):
    """Result of :func:`inverse_dynamics_and_contact_force` (SI units)."""

    M: np.ndarray  #: (..., 2) diagonal of M: (M_alpha, M_phi) [kg m²]
    C_qd: np.ndarray  #: (..., 2) C q̇ [N m]
    G: np.ndarray  #: (..., 2) gravity [N m]
    Q: np.ndarray  #: (..., 2) M q̈ + C q̇ + G [N m]
    F_Cn: np.ndarray  #: (..., 3) tangential contact force [N]
    flags: np.ndarray  #: (...) OUTSIDE_WORKSPACE where the four-bar cannot close


def inverse_dynamics_and_contact_force(
    p: Params, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray, F_Tr: np.ndarray
) -> InverseDynamics:
    """``M``, ``C q̇``, ``G``, ``Q = M q̈ + C q̇ + G`` and the tangential ``F_Cn`` in one pass.

    The same model as :func:`mass_matrix`, :func:`coriolis`, :func:`gravity`,
    :func:`inverse_dynamics` and :func:`tangential_contact_force`, fused and compiled
    (:func:`uhp.model.kernels.inverse_dynamics_batch`) for long logs and control loops.

    Parameters
    ----------
    q, q_dot, q_ddot : (..., 2) arrays
        ``(alpha, phi1)`` [rad] and its derivatives.
    F_Tr : (..., 3) array
        Force of the drive on the Pantograph [N].
    """
    arrs = [np.asarray(v, dtype=float) for v in (q, q_dot, q_ddot, F_Tr)]
    shape = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
    cols = []
    for a in arrs:
        a = np.broadcast_to(a, (*shape, a.shape[-1])).reshape(-1, a.shape[-1])
        cols += [np.ascontiguousarray(a[:, j]) for j in range(a.shape[1])]
    OUT, bad = K.inverse_dynamics_batch(*cols, model(p))

    def rows(name: str) -> np.ndarray:
        i, j = K.INVERSE_ROWS[name]
        return OUT[i:j].T.reshape((*shape, j - i))

    flags = np.where(bad, int(Flag.OUTSIDE_WORKSPACE), 0).reshape(shape)
    return InverseDynamics(**{name: rows(name) for name in K.INVERSE_ROWS}, flags=flags)
