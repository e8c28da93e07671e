"""The users of CONTROL.md §4 for the twin: an arm impedance and what the arm intends.

Each :class:`UserModel` is an arm (:class:`~uhp.twin.simulator.User`: mass, stiffness,
damping) and its signals as a function of time, ``t -> (P_ref, V_ref, F_ext)`` (each ``(M,
3)``), which :func:`~uhp.twin.simulator.simulate` evaluates at every integration stage
(``user_signals=``).  Every signal ramps in over the unlogged pre-roll from the rest point
(:func:`uhp.twin.scenarios.ramp`), as in the paper's experiments.

* :func:`leading_user`: 1.5 kg, 400 N/m, 20 N·s/m on the user's own intended path, the
  pantograph experiment's circle (90 mm, 0.2 Hz) then figure-eight (spec §7), projected
  radially onto the handle's sphere (CONTROL.md §0), with tremor.
* :func:`passive_user`: a relaxed arm, 1.5 kg, 50 N/m, 5 N·s/m about the rest point.
* :func:`drifting_user`: the leading user whose intended path drifts off the target by a slow
  25 mm sinusoid (0.1 Hz) along the path's in-plane normal (radial on the circle).
* :func:`rigid_contact_user`: 1.5 kg, 2000 N/m, 20 N·s/m holding the rest point.

The handle moves on the sphere of radius ``L_C`` about ``P_E = (0, 0, l3)``; the horizontal
paths lie about 6 mm off it at 90 mm, so they are projected: ``P = P_E + L_C d / |d|`` with
``d = X - P_E``, and ``V = (L_C / |d|) (I - d̂ d̂ᵀ) Ẋ``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.params import Params
from .scenarios import PREROLL, ramp, reference_path, tremor_at, tremor_parameters
from .simulator import User

__all__ = [
    "DRIFT_AMPLITUDE",
    "DRIFT_FREQUENCY",
    "LEADING_ARM",
    "PASSIVE_ARM",
    "RIGID_ARM",
    "UserModel",
    "drifting_user",
    "leading_user",
    "passive_user",
    "rigid_contact_user",
    "sphere_projection",
]

LEADING_ARM = User(mass=1.5, stiffness=400.0, damping=20.0)  #: CONTROL.md §4
PASSIVE_ARM = User(mass=1.5, stiffness=50.0, damping=5.0)  #: CONTROL.md §4
RIGID_ARM = User(mass=1.5, stiffness=2000.0, damping=20.0)  #: CONTROL.md §4
DRIFT_AMPLITUDE = 0.025  #: [m] the drifting user's offset from the target path
DRIFT_FREQUENCY = 0.1  #: [Hz]

Signals = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class UserModel:
    """A user of the twin: the arm and its signals (module docstring).

    Attributes
    ----------
    name : str
    arm : User
        Mass [kg], stiffness [N/m] and damping [N·s/m] at the handle.
    signals : function of time
        ``t (M,) [s] -> (P_ref [m], V_ref [m/s], F_ext [N])``, each ``(M, 3)``.
    """

    name: str
    arm: User
    signals: Signals


def sphere_projection(p: Params, X: np.ndarray, X_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radial projection of points ``X`` (..., 3) [m] moving at ``X_dot`` [m/s] onto the
    handle's sphere (radius ``L_C`` about ``P_E``), and the projected velocity."""
    d = np.asarray(X, float) - np.array([0.0, 0.0, p.pantograph.l3])
    r = np.linalg.norm(d, axis=-1, keepdims=True)
    e = d / r
    Xd = np.asarray(X_dot, float)
    V = (p.L_C / r) * (Xd - np.sum(e * Xd, -1, keepdims=True) * e)
    return np.array([0.0, 0.0, p.pantograph.l3]) + p.L_C * e, V


def _rest(p: Params) -> np.ndarray:
    return np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])


def _holding(p: Params) -> Signals:
    def signals(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = np.asarray(t).size
        return np.tile(_rest(p), (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))

    return signals


def _drift(t: np.ndarray) -> np.ndarray:
    """Offset ``A sin(2π f t) n`` along the path's in-plane normal ``n = (V_y, -V_x)/|V|``."""
    V_path = reference_path(t)[1]
    n = np.stack([V_path[:, 1], -V_path[:, 0]], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return DRIFT_AMPLITUDE * np.sin(2 * np.pi * DRIFT_FREQUENCY * t)[:, None] * n


def _intended(t: np.ndarray, drift: bool) -> tuple[np.ndarray, np.ndarray]:
    """The horizontal offset of the intended path [m] and its velocity [m/s]."""
    off, voff = reference_path(t)
    if not drift:
        return off, voff
    # the drift's velocity by a central difference (n turns with the path, whose acceleration
    # the path functions do not give; a 1 µs step keeps the error near 1e-9 m/s)
    h = 1e-6
    return off + _drift(t), voff + (_drift(t + h) - _drift(t - h)) / (2 * h)


def _leading(p: Params, seed: int, preroll: float, drift: bool) -> Signals:
    trem = tremor_parameters(np.random.default_rng(seed))
    rest = _rest(p)

    def signals(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        r, rd = ramp(t, preroll)
        off, voff = _intended(t, drift)
        X = np.tile(rest, (t.size, 1))
        Xd = np.zeros((t.size, 3))
        X[:, :2] += r[:, None] * off
        Xd[:, :2] = r[:, None] * voff + rd[:, None] * off
        P, V = sphere_projection(p, X, Xd)
        return P, V, r[:, None] * tremor_at(t, *trem)

    return signals


def leading_user(p: Params, seed: int = 0, *, preroll: float = PREROLL) -> UserModel:
    """The leading user (module docstring); ``seed`` draws the tremor."""
    return UserModel("leading", LEADING_ARM, _leading(p, seed, preroll, drift=False))


def drifting_user(p: Params, seed: int = 0, *, preroll: float = PREROLL) -> UserModel:
    """The drifting user (module docstring); ``seed`` draws the tremor."""
    return UserModel("drifting", LEADING_ARM, _leading(p, seed, preroll, drift=True))


def passive_user(p: Params) -> UserModel:
    """The passive user: a relaxed arm about the rest point (module docstring)."""
    return UserModel("passive", PASSIVE_ARM, _holding(p))


def rigid_contact_user(p: Params) -> UserModel:
    """The rigid contact of the coupled-stability exercise (module docstring)."""
    return UserModel("rigid-contact", RIGID_ARM, _holding(p))
