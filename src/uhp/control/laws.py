"""Interaction laws of CONTROL.md §2: a handle force set point from the feedback, tangential.

Every law reads one :class:`Feedback` (the handle's position and velocity, the force the robot
is measured to apply to the user, the bar's radial direction) and returns the handle force set
point ``F_h,des`` (robot on user) [N] as a tangential 3-vector.  The references are
:class:`PathReference` tables (a rig's path is a table too).  The closed force loop is the
controller's (:mod:`uhp.control.controller`), not the law's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = [
    "Admittance",
    "AssistAsNeeded",
    "Feedback",
    "Impedance",
    "PathReference",
    "Transparency",
    "tangential",
]


class Feedback(NamedTuple):
    """What a law sees in one period (all world frame, SI).

    Attributes
    ----------
    P_Cn, V_Cn : (3,) handle position [m] and velocity [m/s]
    F_h : (3,) force of the robot on the user, tangential [N] (``-F_Cn`` as measured)
    e : (3,) unit radial direction of the handle's sphere at ``P_Cn`` (from ``P_E``)
    """

    P_Cn: np.ndarray
    V_Cn: np.ndarray
    F_h: np.ndarray
    e: np.ndarray


def tangential(v: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The part of ``v`` (3,) in the tangent plane of unit normal ``e`` (CONTROL.md §0)."""
    return v - (v @ e) * e


@dataclass(frozen=True)
class PathReference:
    """A reference path on the handle's sphere sampled on a uniform grid.

    Attributes
    ----------
    t0 : float
        Time of the first row [s].
    dt : float
        Row spacing [s].
    P, V : (N, 3) arrays
        Position [m] and velocity [m/s]; held at the ends outside the table.
    """

    t0: float
    dt: float
    P: np.ndarray
    V: np.ndarray

    def index(self, t: float) -> int:
        """The row at (the nearest grid time to) ``t``, clipped to the table."""
        k = round((t - self.t0) / self.dt)
        return min(max(k, 0), self.P.shape[0] - 1)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(P_ref, V_ref)`` at ``t``."""
        k = self.index(t)
        return self.P[k], self.V[k]


@dataclass(frozen=True)
class Impedance:
    """``F_h,des = K_v (P_ref - P_Cn) + B_v (V_ref - V_Cn)``, tangential (CONTROL.md §2.1).

    Attributes
    ----------
    reference : PathReference
    K_v : float
        [N/m]; 300 carries a passive arm (50 N/m) along a 90 mm path with a few mm of lag.
    B_v : float
        [N·s/m].
    """

    reference: PathReference
    K_v: float = 300.0
    B_v: float = 10.0
    name: str = "impedance"

    def reset(self) -> None:
        """Stateless."""

    def force(self, t: float, fb: Feedback) -> np.ndarray:
        """The set point ``F_h,des`` (3,) [N]."""
        P, V = self.reference.at(t)
        return tangential(self.K_v * (P - fb.P_Cn) + self.B_v * (V - fb.V_Cn), fb.e)


@dataclass(frozen=True)
class Transparency:
    """``F_h,des = 0``: the user leads (CONTROL.md §2.2); with the closed force loop."""

    name: str = "transparency"

    def reset(self) -> None:
        """Stateless."""

    def force(self, t: float, fb: Feedback) -> np.ndarray:
        """Zero (3,) [N]."""
        return np.zeros(3)


@dataclass
class Admittance:
    """A virtual mass-damper driven by the user's force, tracked by a stiff position loop.

    ``M_v x'' + B_v x' = F_Cn,meas`` in the tangent plane (CONTROL.md §2.3), integrated by
    semi-implicit Euler at the control period; ``x`` is kept on the handle's sphere (radial
    projection about ``P_E``), and ``F_h,des = K_p (x - P_Cn) + B_p (x' - V_Cn)``.

    Attributes
    ----------
    P_E : (3,) the centre of the handle's sphere [m]
    radius : float, ``L_C`` [m]
    M_v, B_v : float, [kg], [N·s/m]
    K_p, B_p : float
        The position loop [N/m], [N·s/m]: 1000 N/m, a third of the coupled-stability limit
        measured with ``B_v = 10`` (docs/control.md).
    dt : float, control period [s]
    """

    P_E: np.ndarray
    radius: float
    M_v: float = 2.0
    B_v: float = 20.0
    K_p: float = 1000.0
    B_p: float = 20.0
    dt: float = 1e-3
    name: str = "admittance"
    _x: np.ndarray | None = field(default=None, init=False, repr=False)
    _v: np.ndarray = field(default_factory=lambda: np.zeros(3), init=False, repr=False)

    def reset(self) -> None:
        """Forget the virtual state: it starts at the handle, at rest."""
        self._x, self._v = None, np.zeros(3)

    def force(self, t: float, fb: Feedback) -> np.ndarray:
        """The set point ``F_h,des`` (3,) [N]; advances the virtual mass by one period."""
        if self._x is None:
            self._x = fb.P_Cn.copy()
        F_user = -fb.F_h  # the user's force on the handle
        a = (tangential(F_user, fb.e) - self.B_v * self._v) / self.M_v
        self._v = tangential(self._v + self.dt * a, fb.e)
        d = self._x + self.dt * self._v - self.P_E
        self._x = self.P_E + self.radius * d / np.linalg.norm(d)
        return tangential(self.K_p * (self._x - fb.P_Cn) + self.B_p * (self._v - fb.V_Cn), fb.e)


@dataclass(frozen=True)
class AssistAsNeeded:
    """Zero force inside a tunnel about the path, a spring to it outside (CONTROL.md §2.4).

    ``d`` is the distance from ``P_Cn`` to the nearest point of the path within ``±window`` of
    the moving target; outside the tunnel ``F_h,des = (K_v (d - radius) - B_v v_a) u`` with
    ``u`` towards that point and ``v_a = V_Cn · u`` the approach speed.

    Attributes
    ----------
    reference : PathReference
    radius : float, tunnel radius [m]
    K_v, B_v : float, [N/m], [N·s/m]
    window : float, [s]
    """

    reference: PathReference
    radius: float = 0.010
    K_v: float = 300.0
    B_v: float = 10.0
    window: float = 0.5
    name: str = "assist"

    def reset(self) -> None:
        """Stateless."""

    def nearest(self, t: float, P_Cn: np.ndarray) -> tuple[float, np.ndarray]:
        """Distance [m] and the nearest path point (3,) within the window."""
        ref = self.reference
        k, w = ref.index(t), round(self.window / ref.dt)
        seg = ref.P[max(k - w, 0) : k + w + 1]
        d2 = np.sum((seg - P_Cn) ** 2, axis=1)
        i = int(np.argmin(d2))
        return float(np.sqrt(d2[i])), seg[i]

    def force(self, t: float, fb: Feedback) -> np.ndarray:
        """The set point ``F_h,des`` (3,) [N]."""
        d, X = self.nearest(t, fb.P_Cn)
        if d <= self.radius:
            return np.zeros(3)
        u = (X - fb.P_Cn) / d
        v_a = float(fb.V_Cn @ u)
        return tangential((self.K_v * (d - self.radius) - self.B_v * v_a) * u, fb.e)
