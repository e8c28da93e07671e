"""The paper's formulas as printed, kept only to measure the errata; never used by the model.

Each function here evaluates one equation of the source paper exactly as it is printed, so that
``scripts/errata_table.py`` and ``tests/test_printed.py`` can measure how far the printed form
is from the corrected model of :mod:`uhp.model.drive` and :mod:`uhp.model.pantograph` (spec §4).
Nothing in the package imports this module, and nothing should: the model lives elsewhere.

Where the paper's definition of an intermediate quantity coincides with the spec (the tangent
points of Eqs 6-8, 12-14, the spans of Eq 1, the cable angles of Eqs 17-18 inside the
workspace, the four-bar's ``P_H`` of Eq 32), the model's own function supplies it, so that each
function below differs from the model only by the printed error it names.  Every docstring says
exactly what is "as printed".

Conventions and shapes are those of :mod:`uhp.model.drive` (``P_Tr`` ``(..., 3)``, ``q_m``
``(..., 2)``, ``n_S`` ``(..., 4)`` ordered ``A, B, C, D``) and :mod:`uhp.model.pantograph`
(angles ``(...)``, plane coordinates ``(y, w)`` with signed ``w``).  SI units.
"""

from __future__ import annotations

import numpy as np

from . import drive
from .params import Params

__all__ = [
    "cable_angles_printed",
    "contact_point_printed",
    "omega_printed",
    "phi1_printed",
    "phi2_printed",
    "phi3_printed",
    "projection_factor",
    "solve_transmission_point_printed",
    "spring_elongations_printed",
    "spring_torques_printed",
    "theta_printed",
    "transmission_force_printed",
]


def theta_printed(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    """Tangent angles ``theta_i`` of Eqs 4 and 16, as printed (plain ``arctan``).

    ``theta_A = arctan((x_A + l1)/(z_A + r_p1))``, ``theta_B = arctan((y_B - l1)/(z_B +
    r_p1))``, ``theta_C = arctan((x_C - l2)/(z_C + r_p2))``, ``theta_D = arctan((y_D +
    l2)/(z_D + r_p2))``: the angle of the radius to the tangent point ``P_i``, measured from
    ``+z`` towards the pulley plane's ``+s`` axis (``s = x`` for A, C; ``s = y`` for B, D).
    ``P_i`` is the upper solution of Eqs 6-8, 12-14 (radius ⊥ span), which the spec keeps: it is
    taken from :func:`uhp.model.drive.cable_geometry`.  The plain ``arctan`` (erratum 8) equals the
    spec's ``atan2`` wherever ``z_i + r_i > 0``, i.e. for every upper tangent point.

    Parameters
    ----------
    p : Params
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].

    Returns
    -------
    theta : ndarray, shape (..., 4)
        ``(theta_A, theta_B, theta_C, theta_D)`` [rad].  The spec's wrap angle is
        ``vartheta_i = sigma_i theta_i`` with ``sigma = (+1, -1, -1, +1)``.
    """
    d = p.drive
    P_i = drive.cable_geometry(p, P_Tr).P_i
    s = np.stack([P_i[..., 0, 0], P_i[..., 1, 1], P_i[..., 2, 0], P_i[..., 3, 1]], axis=-1)
    s_c = np.array([-d.l1, d.l1, d.l2, -d.l2])
    r = np.array([d.r_p1, d.r_p1, d.r_p2, d.r_p2])
    return np.arctan((s - s_c) / (P_i[..., 2] + r))


def spring_elongations_printed(p: Params, P_Tr: np.ndarray, q_m: np.ndarray) -> np.ndarray:
    """Spring elongations of Eqs 3 and 15 as printed, with the span ``l_D`` of Eqs 10-11.

    As printed::

        n_SA = l_A + (q_m1 - theta_A) r_p1 - l1          (Eq 3;  erratum 1: -theta_A)
        n_SB = l_B + (q_m2 - theta_B) r_p1 - l1          (Eq 3;  correct)
        n_SC = l_C - q_m1 r_p1 + theta_C r_p2 - l2       (Eq 15; erratum 2: +theta_C r_p2)
        n_SD = l_D - q_m2 r_p1 + theta_D r_p2 - l2       (Eq 15; correct sign, but
               l_D = |P_Tr + P_D|                         Eqs 10-11, erratum 3)

    with ``theta_i`` from :func:`theta_printed` (Eqs 4, 16) and ``l_A, l_B, l_C = |P_Tr - P_i|``
    (Eqs 1-2, 10-11, which the spec keeps).  Each cable thus carries at most one printed error:
    ``n_SB`` equals the model's, ``n_SA - n_SA,model = -2 r_p1 theta_A``,
    ``n_SC - n_SC,model = 2 r_p2 theta_C``, and ``n_SD`` differs through ``|P_Tr + P_D|``.

    Parameters
    ----------
    p : Params
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].
    q_m : array_like, shape (..., 2)
        Drum angles [rad].

    Returns
    -------
    n_S : ndarray, shape (..., 4)
        ``(n_SA, n_SB, n_SC, n_SD)`` as printed [m].
    """
    d = p.drive
    P = np.asarray(P_Tr, dtype=float)
    q = np.asarray(q_m, dtype=float)
    g = drive.cable_geometry(p, P)
    th = theta_printed(p, P)
    l_D = np.linalg.norm(P + g.P_i[..., 3, :], axis=-1)  # Eq 10: l_D = P_Tr + P_D
    r1, r2 = d.r_p1, d.r_p2
    return np.stack(
        np.broadcast_arrays(
            g.length[..., 0] + (q[..., 0] - th[..., 0]) * r1 - d.l1,
            g.length[..., 1] + (q[..., 1] - th[..., 1]) * r1 - d.l1,
            g.length[..., 2] - q[..., 0] * r1 + th[..., 2] * r2 - d.l2,
            l_D - q[..., 1] * r1 + th[..., 3] * r2 - d.l2,
        ),
        axis=-1,
    )


def solve_transmission_point_printed(
    p: Params,
    q_m: np.ndarray,
    n_SA: np.ndarray,
    n_SB: np.ndarray,
    *,
    iterations: int = 8,
    step: float = 1e-7,
) -> np.ndarray:
    """``P_Tr`` from the sensors through the printed Eqs 3-9 (Eq 5 with erratum 1).

    Solves the printed ``n_SA(P_Tr, q_m) = n_SA``, ``n_SB(P_Tr, q_m) = n_SB`` of
    :func:`spring_elongations_printed` on the sphere of Eq 9 (lower branch) by a fixed number
    of vectorised Newton steps with a central-difference Jacobian in ``(x_Tr, y_Tr)``, from the
    spec's linear guess.  This is what an implementation of the printed paper would estimate;
    fed with the readings of the corrected model it shows erratum 1 at ``P_Tr`` and ``P_Cn``.

    Parameters
    ----------
    q_m : array_like, shape (..., 2)
        Drum angles [rad].
    n_SA, n_SB : array_like, shape (...)
        Upper spring elongations [m].
    iterations : int
        Newton steps; the printed equations are as smooth as the model's, and 8 steps from the
        linear guess reach rounding level in the workspace.
    step : float
        Finite-difference step [m]; the Jacobian error it leaves, of order ``step²``, only
        slows convergence and does not bias the root.

    Returns
    -------
    P_Tr : ndarray, shape (..., 3)
        [m]; NaN where the iteration leaves the sphere.
    """
    l3 = p.pantograph.l3
    r1 = p.drive.r_p1
    q = np.asarray(q_m, dtype=float)
    target = np.stack(np.broadcast_arrays(np.asarray(n_SA, float), np.asarray(n_SB, float)), -1)
    xy = np.stack([target[..., 0] - r1 * q[..., 0], r1 * q[..., 1] - target[..., 1]], axis=-1)

    def on_sphere(v: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            z = l3 - np.sqrt(l3 * l3 - np.sum(v * v, axis=-1))
        return np.concatenate([v, z[..., None]], axis=-1)

    def residual(v: np.ndarray) -> np.ndarray:
        return spring_elongations_printed(p, on_sphere(v), q)[..., :2] - target

    eye = np.eye(2) * step
    for _ in range(iterations):
        f = residual(xy)
        J = np.stack([(residual(xy + e) - residual(xy - e)) / (2 * step) for e in eye], -1)
        xy = xy - np.linalg.solve(J, f[..., None])[..., 0]
    return on_sphere(xy)


def cable_angles_printed(p: Params, P_Tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cable azimuths and elevations of Eqs 17-18 as printed (plain ``arctan``).

    ``beta_A = arctan(y_Tr/(x_Tr - x_A))``, ``beta_B = arctan(x_Tr/(y_B - y_Tr))``,
    ``beta_C = arctan(y_Tr/(x_C - x_Tr))``, ``beta_D = arctan(x_Tr/(y_Tr - y_D))``,
    ``delta_i = arctan((z_Tr - z_i)/|l_i,xy|)``, with the tangent points ``P_i`` of
    :func:`uhp.model.drive.cable_geometry` (Eqs 17-18 use ``P_Tr - P_D``, as the spec does).  The
    plain ``arctan`` (erratum 8) agrees with the spec's ``atan2`` wherever the denominators are
    positive, which they are throughout the workspace.

    Returns
    -------
    beta, delta : ndarray, shape (..., 4)
        [rad], ordered ``A, B, C, D``.
    """
    P = np.asarray(P_Tr, dtype=float)
    P_i = drive.cable_geometry(p, P).P_i
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    xA, yB, xC, yD = P_i[..., 0, 0], P_i[..., 1, 1], P_i[..., 2, 0], P_i[..., 3, 1]
    beta = np.stack(
        [np.arctan(y / (x - xA)), np.arctan(x / (yB - y)), np.arctan(y / (xC - x)),
         np.arctan(x / (y - yD))],
        axis=-1,
    )  # fmt: skip
    l = P[..., None, :] - P_i
    delta = np.arctan((z[..., None] - P_i[..., 2]) / np.hypot(l[..., 0], l[..., 1]))
    return beta, delta


def transmission_force_printed(p: Params, P_Tr: np.ndarray, n_S: np.ndarray) -> np.ndarray:
    """Transmission force of Eq 27 as printed: ``F_Tr = Σ k_i n_i v_i`` with Eq 26's ``v_i``.

    As printed (erratum 4: the signs of ``v_C`` and ``v_D``; no pretension, erratum 7)::

        v_A = (-cos b_A cos d_A, -sin b_A cos d_A, -sin d_A)
        v_B = (-sin b_B cos d_B,  cos b_B cos d_B, -sin d_B)
        v_C = (-cos b_C cos d_C,  sin b_C cos d_C,  sin d_C)
        v_D = ( sin b_D cos d_D,  cos b_D cos d_D,  sin d_D)

    with ``b_i, d_i`` the ``beta_i, delta_i`` of :func:`cable_angles_printed`.  In terms of the
    span directions, ``v_A = -l̂_A`` and ``v_B = -l̂_B`` (correct: a cable pulls ``P_Tr`` towards
    its tangent point) but ``v_C = +l̂_C`` and ``v_D = +l̂_D``.

    Parameters
    ----------
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].
    n_S : array_like, shape (..., 4)
        Spring elongations [m] (pass the model's to isolate erratum 4).

    Returns
    -------
    F_Tr : ndarray, shape (..., 3)
        [N]; compare with :func:`uhp.model.drive.transmission_force_span` at ``T = k n``
        (``T0 = 0``).
    """
    b, dl = cable_angles_printed(p, P_Tr)
    cb, sb, cd, sd = np.cos(b), np.sin(b), np.cos(dl), np.sin(dl)
    A, B, C, D = 0, 1, 2, 3
    v = np.stack(
        [
            np.stack([-cb[..., A] * cd[..., A], -sb[..., A] * cd[..., A], -sd[..., A]], -1),
            np.stack([-sb[..., B] * cd[..., B], cb[..., B] * cd[..., B], -sd[..., B]], -1),
            np.stack([-cb[..., C] * cd[..., C], sb[..., C] * cd[..., C], sd[..., C]], -1),
            np.stack([sb[..., D] * cd[..., D], cb[..., D] * cd[..., D], sd[..., D]], -1),
        ],
        axis=-2,
    )  # (..., 4, 3)
    kn = np.asarray(p.drive.k_S) * np.asarray(n_S, dtype=float)
    return np.einsum("...i,...ij->...j", kn, v)


def projection_factor(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    """The fleet-angle projection factor of Eq 23, ``sqrt(cos²beta cos²delta + sin²delta)``.

    It is the length of the projection of the unit span onto the SEA plane (xz for A and C,
    yz for B and D) when ``beta`` is measured from the SEA axis, as in Eqs 17-18.  The spec drops
    it (erratum 6): it is not an energy gradient.

    Returns
    -------
    f : ndarray, shape (..., 4)
        Factor for ``A, B, C, D`` [-]; Eq 23 applies it to A and B only.
    """
    b, dl = cable_angles_printed(p, P_Tr)
    return np.sqrt(np.cos(b) ** 2 * np.cos(dl) ** 2 + np.sin(dl) ** 2)


def spring_torques_printed(
    p: Params, P_Tr: np.ndarray, n_S: np.ndarray, *, form: str = "eq23"
) -> np.ndarray:
    """Spring torques on the drums, Eqs 20-23 as printed (errata 5 and 6).

    ``form="eq23"`` (Eq 23, signed ``n`` as printed)::

        tau_S1 = k_A n_SA r_p1 f_A + k_C n_SC r_p1,   tau_S2 = k_B n_SB r_p1 f_B + k_D n_SD r_p1

    ``form="eq20"`` (Eq 20 read literally, a sum of magnitudes of the SEA-plane projections of
    Eq 21's forces ``k n u_i``, with ``|u_C,xz| = |u_D,yz| = 1`` from Eq 22)::

        tau_S1 = |k_A n_SA| r_p1 f_A + |k_C n_SC| r_p1,   and likewise for motor 2

    with ``f`` the :func:`projection_factor`.  The model's torque is ``r_p1 (T_A - T_C)``.

    Parameters
    ----------
    P_Tr : array_like, shape (..., 3)
        Transmission point [m] (for the factor).
    n_S : array_like, shape (..., 4)
        Spring elongations [m].
    form : {"eq23", "eq20"}

    Returns
    -------
    tau_S : ndarray, shape (..., 2)
        [N·m].
    """
    if form not in ("eq23", "eq20"):
        raise ValueError(f"form must be 'eq23' or 'eq20', got {form!r}")
    F = np.asarray(p.drive.k_S) * np.asarray(n_S, dtype=float)
    if form == "eq20":
        F = np.abs(F)
    f = projection_factor(p, P_Tr)
    r = p.drive.r_p1
    return np.stack(
        [r * (F[..., 0] * f[..., 0] + F[..., 2]), r * (F[..., 1] * f[..., 1] + F[..., 3])], -1
    )


def contact_point_printed(p: Params, P_Tr: np.ndarray, l5: float | None = None) -> np.ndarray:
    """Contact point by the first printed form of Eq 29: ``P_Tr + (l5 + d1 + l7)/l3 (-x_Tr,
    -y_Tr, l3 - z_Tr)``.

    The second printed form, ``-(l4 + d1 + l7)/l3 P_Tr + (0, 0, l5 + d1 + l7)``, is the
    model's :func:`uhp.model.pantograph.contact_from_transmission`; the two agree only if
    ``l5 = l3 + l4`` (erratum 10).  The parameter set has no ``l5``.

    Parameters
    ----------
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].
    l5 : float, optional
        ``P_Tr`` to the slider base [m]; default ``l3 + l4``.

    Returns
    -------
    P_Cn : ndarray, shape (..., 3)
        [m].
    """
    pp = p.pantograph
    l5 = pp.l3 + pp.l4 if l5 is None else l5
    P = np.asarray(P_Tr, dtype=float)
    e = np.array([0.0, 0.0, pp.l3]) - P  # (-x_Tr, -y_Tr, l3 - z_Tr)
    return P + (l5 + pp.d1 + pp.l7) / pp.l3 * e


def phi1_printed(p: Params, P_Tr: np.ndarray) -> np.ndarray:
    """Actuated-bar angle of Eq 35 as printed: ``phi1 = arctan(y_Tr / sqrt(x_Tr² + (l3 -
    z_Tr)²))``.

    The printed first form ``arctan((y_E - y_Tr)/(w_E - w_Tr))`` is right with a signed ``w``
    (``w_Tr < 0``), but the last form substitutes the unsigned ``w = +sqrt(x² + (l3 - z)²)``
    (erratum 12), which flips the sign: the result is ``-phi1`` of the model.

    Returns
    -------
    phi1 : ndarray, shape (...)
        [rad].
    """
    P = np.asarray(P_Tr, dtype=float)
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    return np.arctan(y / np.sqrt(x * x + (p.pantograph.l3 - z) ** 2))


def phi2_printed(p: Params, H: np.ndarray) -> np.ndarray:
    """Parallel-bar angle of Eq 36 as printed: ``phi2 = arctan((y_H + l10) / w_H)``.

    Eq 30 puts ``P_I`` at ``y = +l10``, so the angle of ``P_H - P_I`` needs ``y_H - l10``
    (erratum 11).  ``w_H = sqrt(x_H² + (l3 - z_H)²)`` is positive for every closed four-bar,
    so the signed and unsigned forms agree here.

    Parameters
    ----------
    H : array_like, shape (..., 2)
        ``P_H`` in plane coordinates ``(y, w)`` [m], e.g. :attr:`uhp.model.pantograph.FourBar.H`.

    Returns
    -------
    phi2 : ndarray, shape (...)
        [rad].
    """
    H = np.asarray(H, dtype=float)
    return np.arctan((H[..., 0] + p.pantograph.l10) / H[..., 1])


def phi3_printed(p: Params, P_Tr: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Transverse-bar angle of Eq 38 as printed, without its parentheses (erratum 12).

    As printed::

        phi3 = arctan((l3 w_H - l4 - d1 - l6 sqrt(x_Tr² + (l3 - z_Tr)²))
                      / (l3 y_H + l4 + d1 + l6 y_Tr))

    where Eq 37 needs ``(l3 w_H - (l4 + d1 + l6) rho) / (l3 y_H + (l4 + d1 + l6) y_Tr)`` with
    ``rho = sqrt(x_Tr² + (l3 - z_Tr)²)``.

    Parameters
    ----------
    P_Tr : array_like, shape (..., 3)
        Transmission point [m].
    H : array_like, shape (..., 2)
        ``P_H`` in plane coordinates ``(y, w)`` [m].

    Returns
    -------
    phi3 : ndarray, shape (...)
        [rad].
    """
    pp = p.pantograph
    P = np.asarray(P_Tr, dtype=float)
    H = np.asarray(H, dtype=float)
    rho = np.sqrt(P[..., 0] ** 2 + (pp.l3 - P[..., 2]) ** 2)
    num = pp.l3 * H[..., 1] - pp.l4 - pp.d1 - pp.l6 * rho
    den = pp.l3 * H[..., 0] + pp.l4 + pp.d1 + pp.l6 * P[..., 1]
    return np.arctan(num / den)


def omega_printed(alpha: np.ndarray, alpha_dot: np.ndarray, phi_dot: np.ndarray) -> np.ndarray:
    """Angular velocity of Eqs 47-49 as printed: ``(-phi' cos alpha, -alpha', -phi' sin alpha)``.

    The same form is printed for E1-E3 (``phi' = phi1'``), E4 (``phi3'``) and E5
    (``phi2'``).  The spec's is ``alpha' e_y + phi_i' n`` with ``n = (-cos alpha, 0, sin
    alpha)``, the in-plane rate being ``phi1'``, ``phi2'`` and ``-phi3'`` (E4).  The printed
    form is the spec's evaluated at ``(-alpha, -alpha')`` (erratum 13); for E4 it also has the
    opposite sign of ``phi3'``.

    Parameters
    ----------
    alpha, alpha_dot : array_like, shape (...)
        Plane tilt [rad] and its rate [rad/s].
    phi_dot : array_like, shape (...)
        In-plane rate of the body's printed angle [rad/s].

    Returns
    -------
    omega : ndarray, shape (..., 3)
        [rad/s], world frame.
    """
    a, ad, fd = np.broadcast_arrays(
        np.asarray(alpha, float), np.asarray(alpha_dot, float), np.asarray(phi_dot, float)
    )
    return np.stack([-fd * np.cos(a), -ad, -fd * np.sin(a)], axis=-1)
