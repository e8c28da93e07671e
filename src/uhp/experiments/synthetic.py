"""Exact synthetic sensor data from a prescribed motion and user force (no simulation).

Choose the Pantograph's motion ``q(t) = (alpha, phi1)`` with its derivatives and the user's
force on the handle ``F_Cn(t)``; the dynamics then fix the generalised force the drive must
supply, ``J_Trᵀ F_Tr = M q̈ + C q̇ + G + c J_Trᵀ F_Cn`` (spec §3), and the drum angles ``q_m``
that make the springs supply it (a Newton solve per sample).  The upper springs at that
``(P_Tr, q_m)`` are the potentiometer readings.  The motors are not modelled: this is the
kinematically and dynamically exact log of a trajectory, for examples and for testing the
estimators to rounding, not the digital twin.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model import drive
from ..model import dynamics as dy
from ..model import pantograph as pg
from ..model.params import Params

__all__ = ["SyntheticLog", "circle", "drum_angles_for", "synthetic_log"]

_NEWTON_STEPS = 8
_FD_STEP = 1e-7  # rad, for the Jacobian of J_Trᵀ F_Tr in q_m (it is nearly linear)
_RESIDUAL_MAX = 1e-9  # N m


def circle(t: np.ndarray, amplitude: float, frequency: float):
    """``q = A (sin wt, cos wt)`` [rad] with its exact first and second derivatives."""
    w = 2 * np.pi * frequency
    s, c = np.sin(w * np.asarray(t, float)), np.cos(w * np.asarray(t, float))
    q = amplitude * np.stack([s, c], -1)
    return q, amplitude * w * np.stack([c, -s], -1), -(w**2) * q


def drum_angles_for(p: Params, q: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Drum angles ``q_m`` (N, 2) [rad] at which ``J_Trᵀ F_Tr(P_Tr(q), q_m) = Q`` [N m].

    Vectorised Newton from ``q_m = (-x_Tr, y_Tr) / r_p1`` (the springs' rest lengths).

    Raises
    ------
    RuntimeError
        No drum angles supply ``Q`` (to 1e-9 N m) at some sample.
    """
    q = np.asarray(q, float)
    P = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    J = pg.J_Tr(p, q[:, 0], q[:, 1])

    def supplied(qm: np.ndarray) -> np.ndarray:
        return np.einsum("nij,ni->nj", J, drive.drive_state(p, P, qm).F_Tr)

    qm = np.stack([-P[:, 0], P[:, 1]], -1) / p.drive.r_p1
    h = _FD_STEP
    for _ in range(_NEWTON_STEPS):
        res = supplied(qm) - Q
        Jm = np.stack(
            [(supplied(qm + h * e) - supplied(qm - h * e)) / (2 * h) for e in np.eye(2)], -1
        )
        qm = qm - np.linalg.solve(Jm, res[..., None])[..., 0]
    worst = np.max(np.abs(supplied(qm) - Q), axis=-1)
    if not np.all(worst < _RESIDUAL_MAX):
        i = int(np.argmax(~(worst < _RESIDUAL_MAX)))
        raise RuntimeError(f"no drum angles supply the needed force at sample {i}")
    return qm


class SyntheticLog(NamedTuple):
    """Sensor signals and truth of :func:`synthetic_log` (SI units)."""

    q_m: np.ndarray  #: (N, 2) drum angles [rad]
    n_SA: np.ndarray  #: (N,) upper spring A [m]
    n_SB: np.ndarray  #: (N,) upper spring B [m]
    P_Tr: np.ndarray  #: (N, 3) true transmission point [m]
    F_Tr: np.ndarray  #: (N, 3) true transmission force (gradient form) [N]
    F_Cn_t: np.ndarray  #: (N, 3) tangential part of the user's force [N]


def synthetic_log(
    p: Params, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray, F_Cn: np.ndarray
) -> SyntheticLog:
    """The exact sensor readings of motion ``(q, q̇, q̈)`` (N, 2) under user force ``F_Cn`` (N, 3)."""
    q = np.asarray(q, float)
    J = pg.J_Tr(p, q[:, 0], q[:, 1])
    Q = dy.inverse_dynamics(p, q, q_dot, q_ddot) + p.c * np.einsum("nij,ni->nj", J, F_Cn)
    qm = drum_angles_for(p, q, Q)
    P = pg.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    st = drive.drive_state(p, P, qm)
    e = (P - [0.0, 0.0, p.pantograph.l3]) / p.pantograph.l3
    F_t = F_Cn - np.sum(F_Cn * e, -1, keepdims=True) * e
    return SyntheticLog(qm, st.n_S[:, 0], st.n_S[:, 1], P, st.F_Tr, F_t)
