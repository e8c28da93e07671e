"""Pantograph kinematics in ARM mode (paper §4.1, spec §3).

The actuated bar pivots about ``P_E = (0, 0, l3)``; ``P_Tr`` lies on the sphere of radius
``l3`` about it (lower hemisphere).  The bars move in the plane π through the y-line at
``P_E`` and ``e_w = (sin alpha, 0, cos alpha)``; a point of π is
``X = P_E + y e_y + w e_w`` with ``w`` signed (``w < 0`` below ``P_E``).  The generalised
coordinates are ``q = (alpha, phi1)``.

Shapes: ``P_Tr``, ``P_Cn``, ``P_H`` are ``(..., 3)``; angles are ``(...)``; Jacobians are
``(..., rows, cols)``.  SI units: m, rad.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import kernels as K
from .constants import model
from .flags import Flag
from .params import Params

__all__ = [
    "FourBar",
    "J_Tr",
    "J_Tr_dot",
    "J_Tr_pinv",
    "J_x",
    "P_Tr_from_angles",
    "PantographState",
    "contact_from_transmission",
    "fourbar",
    "fourbar_rates",
    "pantograph_kinematics",
    "passive_jacobian",
    "passive_jacobian_P",
    "plane_angles",
    "plane_to_world",
    "transmission_from_contact",
    "transmission_from_contact_xy",
    "workspace_flags",
]

# Relative tolerance for "P_Tr is on the sphere" in the inverse maps: well above the 1e-16
# rounding of a point computed on the sphere, well below any real departure (1 µm in 0.2 m).
_SPHERE_RTOL = 1e-9


def plane_angles(p: Params, P_Tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``alpha`` (Eq 34) and ``phi1`` (Eq 35, corrected sign) from ``P_Tr`` [rad].

    ``alpha = atan2(-x_Tr, l3 - z_Tr)``, ``phi1 = atan2(-y_Tr, sqrt(x_Tr² + (l3 - z_Tr)²))``.
    """
    P = np.asarray(P_Tr, dtype=float)
    x, y, zz = P[..., 0], P[..., 1], p.pantograph.l3 - P[..., 2]
    return np.arctan2(-x, zz), np.arctan2(-y, np.hypot(x, zz))


def P_Tr_from_angles(p: Params, alpha: np.ndarray, phi1: np.ndarray) -> np.ndarray:
    """``P_Tr = P_E - l3 (cos phi1 sin alpha, sin phi1, cos phi1 cos alpha)`` [m] (spec §3)."""
    a, f = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(phi1, float))
    P = K.P_Tr_at(np.sin(a), np.cos(a), np.sin(f), np.cos(f), p.pantograph.l3)
    return np.stack(P, axis=-1)


def plane_to_world(p: Params, alpha: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """World point ``P_E + y e_y + w e_w`` of plane coordinates ``(y, w)`` (Eq 33) [m]."""
    a, y, w = np.broadcast_arrays(
        np.asarray(alpha, float), np.asarray(y, float), np.asarray(w, float)
    )
    return np.stack([w * np.sin(a), y, p.pantograph.l3 + w * np.cos(a)], axis=-1)


class FourBar(NamedTuple):
    """In-plane four-bar solution (see :func:`fourbar`); angles in rad, points ``(y, w)`` in m."""

    G: np.ndarray  #: (..., 2) P_G in plane coordinates
    H: np.ndarray  #: (..., 2) P_H in plane coordinates
    phi2: np.ndarray  #: parallel-bar angle (Eq 36 corrected)
    phi3: np.ndarray  #: transverse-bar angle (Eq 37)
    flags: np.ndarray  #: OUTSIDE_WORKSPACE where the four-bar cannot close


def fourbar(p: Params, phi1: np.ndarray) -> FourBar:
    """Solve the four-bar for ``P_G``, ``P_H``, ``phi2``, ``phi3`` (Eqs 30-33, 36-38, spec §3).

    ``P_H`` is the intersection of the circles ``|H - G| = l8`` and ``|H - I| = l9`` (Eq 32)
    on the branch opposite to ``P_E`` across the line ``P_I``–``P_G``.  Where the circles do
    not meet (``|P_G - P_I|`` outside ``(|l9 - l8|, l8 + l9)``) the outputs are NaN and
    flagged ``OUTSIDE_WORKSPACE``.
    """
    pp = p.pantograph
    with np.errstate(invalid="ignore"):
        yG, wG, yH, wH, phi2, phi3, h2 = K.fourbar(
            np.asarray(phi1, float), p.L_G, pp.l8, pp.l9, pp.l10
        )
    bad = ~(h2 > 0.0)
    flags = np.where(bad, int(Flag.OUTSIDE_WORKSPACE), 0)
    return FourBar(
        G=np.stack([yG, wG], axis=-1),
        H=np.stack([yH, wH], axis=-1),
        phi2=phi2,
        phi3=phi3,
        flags=flags,
    )


def fourbar_rates(p: Params, phi1, phi2, phi3) -> tuple[np.ndarray, np.ndarray]:
    """``dphi2/dphi1``, ``dphi3/dphi1`` of the four-bar [-] (the rows of Eq 40 in ``q``)."""
    pp = p.pantograph
    return K.fourbar_rates(
        np.asarray(phi1, float),
        np.asarray(phi2, float),
        np.asarray(phi3, float),
        p.L_G,
        pp.l8,
        pp.l9,
    )


def contact_from_transmission(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    """Contact point ``P_Cn = -c P_Tr + (0, 0, l3 + L_C)`` [m] (Eqs 28-29, ``l5 = l3 + l4``)."""
    P = np.asarray(P_Tr, dtype=float)
    return np.stack(K.contact_point(P[..., 0], P[..., 1], P[..., 2], model(p)), axis=-1)


def J_x(p: Params) -> np.ndarray:
    """``J_x = ∂P_Cn/∂P_Tr = -c I₃`` (Eq 39), shape (3, 3)."""
    return -p.c * np.eye(3)


def _on_sphere_flags(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    l3 = p.pantograph.l3
    r = np.linalg.norm(P_Tr - np.array([0.0, 0.0, l3]), axis=-1)
    ok = (np.abs(r - l3) <= _SPHERE_RTOL * l3) & (P_Tr[..., 2] < l3)
    return np.where(ok, 0, int(Flag.OUTSIDE_WORKSPACE))


def transmission_from_contact(p: Params, P_Cn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of Eq 29: ``P_Tr = ((0, 0, l3 + L_C) - P_Cn) / c`` [m].

    Returns
    -------
    P_Tr : ndarray, shape (..., 3)
    flags : ndarray of int, shape (...)
        ``OUTSIDE_WORKSPACE`` where ``P_Cn`` is not on its sphere (radius ``L_C`` about ``P_E``,
        lower branch of ``P_Tr``), i.e. no pose of the bar reaches it.
    """
    P = np.asarray(P_Cn, dtype=float)
    top = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    P_Tr = (top - P) / p.c
    return P_Tr, _on_sphere_flags(p, P_Tr)


def transmission_from_contact_xy(p: Params, xy_Cn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P_Tr`` from the horizontal position of the handle ``(x_Cn, y_Cn)``, shape (..., 2).

    ``x_Tr = -x_Cn / c``, ``y_Tr = -y_Cn / c``, ``z_Tr`` from the sphere (Eq 9).  Flags
    ``OUTSIDE_WORKSPACE`` where the bar cannot reach (``|P_Tr,xy| >= l3``).
    """
    xy = np.asarray(xy_Cn, dtype=float) / -p.c
    l3 = p.pantograph.l3
    rr = l3 * l3 - np.sum(xy * xy, axis=-1)
    with np.errstate(invalid="ignore"):
        z = l3 - np.sqrt(rr)
    flags = np.where(rr > 0.0, 0, int(Flag.OUTSIDE_WORKSPACE))
    return np.concatenate([xy, z[..., None]], axis=-1), flags


def workspace_flags(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    """``OUTSIDE_WORKSPACE`` where ``P_Tr`` is off its sphere or beyond the workspace disc.

    The workspace is the disc ``|P_Cn,xy| <= r_Cn`` (paper §5), i.e.
    ``|P_Tr,xy| <= r_Cn / c``; parameter validation guarantees that the four-bar closes over it.
    """
    P = np.asarray(P_Tr, dtype=float)
    rxy = np.hypot(P[..., 0], P[..., 1])
    beyond = ~(rxy <= p.r_Tr_max * (1.0 + 1e-12))
    return _on_sphere_flags(p, P) | np.where(beyond, int(Flag.OUTSIDE_WORKSPACE), 0)


class PantographState(NamedTuple):
    """Pantograph configuration at ``P_Tr`` (see :func:`pantograph_kinematics`)."""

    alpha: np.ndarray  #: (...) plane tilt about y [rad] (Eq 34)
    phi1: np.ndarray  #: (...) actuated-bar angle [rad] (Eq 35)
    phi2: np.ndarray  #: (...) parallel-bar angle [rad] (Eq 36)
    phi3: np.ndarray  #: (...) transverse-bar angle [rad] (Eq 37)
    P_G: np.ndarray  #: (..., 3) joint G [m]
    P_H: np.ndarray  #: (..., 3) joint H [m] (Eq 33)
    P_Cn: np.ndarray  #: (..., 3) contact point [m] (Eq 29)
    flags: np.ndarray  #: (...) OUTSIDE_WORKSPACE where the four-bar cannot close


def pantograph_kinematics(p: Params, P_Tr: np.ndarray) -> PantographState:
    """Full Pantograph position problem from ``P_Tr`` (Eqs 29-38, corrected in spec §3).

    ``P_Tr`` should lie on the sphere; only its direction from ``P_E`` is used for the angles.
    """
    P = np.asarray(P_Tr, dtype=float)
    alpha, phi1 = plane_angles(p, P)
    fb = fourbar(p, phi1)
    return PantographState(
        alpha=alpha,
        phi1=phi1,
        phi2=fb.phi2,
        phi3=fb.phi3,
        P_G=plane_to_world(p, alpha, fb.G[..., 0], fb.G[..., 1]),
        P_H=plane_to_world(p, alpha, fb.H[..., 0], fb.H[..., 1]),
        P_Cn=contact_from_transmission(p, P),
        flags=fb.flags,
    )


def J_Tr(p: Params, alpha: np.ndarray, phi1: np.ndarray) -> np.ndarray:
    """``J_Tr = ∂P_Tr/∂(alpha, phi1)``, shape (..., 3, 2) [m/rad] (spec §3).

    Its columns are orthogonal, with norms ``l3 cos phi1`` and ``l3``.
    """
    a, f = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(phi1, float))
    jax, jaz, jfx, jfy, jfz = K.J_Tr_columns(
        np.sin(a), np.cos(a), np.sin(f), np.cos(f), p.pantograph.l3
    )
    col_a = np.stack([jax, np.zeros_like(a), jaz], axis=-1)
    col_f = np.stack([jfx, jfy, jfz], axis=-1)
    return np.stack([col_a, col_f], axis=-1)


def J_Tr_pinv(p: Params, alpha: np.ndarray, phi1: np.ndarray) -> np.ndarray:
    """Tangent-plane pseudo-inverse ``J_Tr⁺ = (J_Trᵀ J_Tr)⁻¹ J_Trᵀ``, shape (..., 2, 3) [rad/m].

    ``J_Trᵀ J_Tr = diag(l3² cos² phi1, l3²)`` (orthogonal columns), so ``J_Tr⁺`` maps a
    tangent vector at ``P_Tr`` to ``(α̇, φ̇1)`` and ignores the part along the bar; ``J_Tr
    J_Tr⁺`` is the projector onto the tangent plane.  Each row of ``J_Tr⁺`` is
    :func:`uhp.model.kernels.tangent_force` of a unit generalised component transposed.
    """
    a, f = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(phi1, float))
    sa, ca, sf, cf = np.sin(a), np.cos(a), np.sin(f), np.cos(f)
    one, zero = np.ones_like(a), np.zeros_like(a)
    l3 = p.pantograph.l3
    row_a = np.stack(K.tangent_force(sa, ca, sf, cf, one, zero, l3), axis=-1)
    row_f = np.stack(K.tangent_force(sa, ca, sf, cf, zero, one, l3), axis=-1)
    return np.stack([row_a, row_f], axis=-2)


def J_Tr_dot(
    p: Params, alpha: np.ndarray, phi1: np.ndarray, alpha_dot: np.ndarray, phi1_dot: np.ndarray
) -> np.ndarray:
    """Time derivative of :func:`J_Tr` along ``q̇ = (alpha_dot, phi1_dot)``.

    Shape (..., 3, 2) [m/(rad·s)].
    """
    a, f, ad, fd = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (alpha, phi1, alpha_dot, phi1_dot))
    )
    l3 = p.pantograph.l3
    ca, sa, cf, sf = np.cos(a), np.sin(a), np.cos(f), np.sin(f)
    zero = np.zeros_like(a)
    # second derivatives of P_Tr(alpha, phi1)
    P_aa = np.stack([l3 * cf * sa, zero, l3 * cf * ca], axis=-1)
    P_af = np.stack([l3 * sf * ca, zero, -l3 * sf * sa], axis=-1)
    P_ff = np.stack([l3 * cf * sa, l3 * sf, l3 * cf * ca], axis=-1)
    col_a = P_aa * ad[..., None] + P_af * fd[..., None]
    col_f = P_af * ad[..., None] + P_ff * fd[..., None]
    return np.stack([col_a, col_f], axis=-1)


def passive_jacobian(p: Params, phi1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Passive-joint Jacobian in ``q``: ``∂(alpha, phi1, phi2, phi3)/∂(alpha, phi1)``, (..., 4, 2).

    Eqs 40-41 are printed as derivatives with respect to ``P_Tr``, which is constrained to the
    sphere (erratum 14); in the two coordinates ``q`` they are well defined.  ``phi2`` and
    ``phi3`` depend on ``phi1`` only.

    Returns
    -------
    J : ndarray, shape (..., 4, 2)
    flags : ndarray of int
        ``OUTSIDE_WORKSPACE`` where the four-bar cannot close (J is NaN there).
    """
    f = np.asarray(phi1, float)
    fb = fourbar(p, f)
    d2, d3 = fourbar_rates(p, f, fb.phi2, fb.phi3)
    J = np.zeros((*f.shape, 4, 2))
    J[..., 0, 0] = 1.0
    J[..., 1, 1] = 1.0
    J[..., 2, 1] = d2
    J[..., 3, 1] = d3
    return J, fb.flags


def passive_jacobian_P(p: Params, P_Tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq 41 on the tangent plane: ``q̇_na = J_qna Ṗ_Tr`` for ``Ṗ_Tr`` tangent to the sphere.

    ``J_qna = passive_jacobian(q) · J_Tr⁺`` with ``J_Tr⁺ = (J_Trᵀ J_Tr)⁻¹ J_Trᵀ``; the
    component of ``Ṗ_Tr`` normal to the sphere (along the bar) is ignored, as it must be.

    Returns
    -------
    J : ndarray, shape (..., 4, 3) [rad/m]
    flags : ndarray of int
    """
    alpha, phi1 = plane_angles(p, P_Tr)
    Jq, flags = passive_jacobian(p, phi1)
    return Jq @ J_Tr_pinv(p, alpha, phi1), flags
