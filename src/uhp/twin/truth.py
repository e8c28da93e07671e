"""The truth robot of the digital twin: the nominal robot with seeded tolerances (spec §6).

:func:`truth_params` draws one robot from a seed: the tolerances of :mod:`uhp.model.tolerances`
(uniform bands, the fixed order of :data:`~uhp.model.tolerances.DRAW_ORDER`) from one call
``numpy.random.default_rng(seed).uniform(-1, 1, N_DRAWS)`` (:func:`truth_draws`), so a seed
means the same robot forever (as long as NumPy keeps the PCG64 stream of
``Generator.uniform``), and setting one magnitude to zero leaves every other drawn value of that
seed unchanged.  A :class:`TruthRobot` holds the drawn parameter set and what the nominal model
does not know: the unmodelled joint damping, the true torque constants and, as an option, the
gears' backlash (off by default).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.params import Params
from ..model.sensors import BACKLASH_MAX
from ..model.tolerances import (
    N_DRAWS,
    SPEC_TOLERANCES,
    Tolerances,
    deviation_bands,
    params_from_draws,
)

__all__ = [
    "TruthRobot",
    "drawn_deviations",
    "truth_draws",
    "truth_from_draws",
    "truth_params",
]


@dataclass(frozen=True)
class TruthRobot:
    """A truth robot: the parameters the twin simulates, and what the nominal model does not know.

    Attributes
    ----------
    params : Params
        The true parameter set (validated); drum ``j``'s ``params.motors[j].k_t`` is
        ``k_t_true[j]``.
    joint_damping : float
        Unmodelled viscous damping on ``alpha`` and on ``phi1`` [N·m·s/rad]: the simulator adds
        the generalised torque ``-joint_damping · q̇`` to the Pantograph dynamics.
    k_t_true : (float, float)
        True motor torque constant of each drum [N·m/A]; the current is ``i = tau_m /
        (N·eta·k_t_true)``.
    k_t_nominal : (float, float)
        Torque constant the drive reports with, ``tau_m = N·eta·k_t_nominal·i`` [N·m/A], per
        drum; the ratio ``k_t_nominal / k_t_true`` is the "k_t gain error" of the torque signal.
    nominal : Params
        The nominal parameter set the robot was drawn from (what the estimators know).
    seed : int or None
        The seed it was drawn with; ``None`` for the nominal robot.
    backlash : (float, float)
        Backlash of each drum's gear, referred to the drum [rad], ``0 <= b <= BACKLASH_MAX``
        (2°); a single number is both drums'.  Default 0: the spec's robot (spec §2, §6) states
        no backlash, so the default twin has none and its logs are what they were; the option
        shows a calibration against the encoders robust to the tenths of a degree a real
        gearhead has.  It shows only where it is seen: the encoder reads the motor side,
        ``q_enc = q_m + delta`` with the play ``delta`` of
        :func:`uhp.model.sensors.gear_play` on the flank of the torque through the gear (the
        motor torque: the motor side's inertia and friction are left out, which at the slow
        speeds where backlash matters shift the switch by millinewton-metres).  The drums'
        dynamics stay rigid: the drum does not lose contact with the motor while the gear
        crosses its gap (a free flight of ``b`` against the springs' 0.8 N·m/rad and the
        friction, over in milliseconds), so the physics and the true signals do not change.
    """

    params: Params
    joint_damping: float
    k_t_true: tuple[float, float]
    k_t_nominal: tuple[float, float]
    nominal: Params
    seed: int | None = None
    backlash: tuple[float, float] | float = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name, p in (("k_t_true", self.params), ("k_t_nominal", self.nominal)):
            given = tuple(float(v) for v in getattr(self, name))
            if given != tuple(m.k_t for m in p.motors):
                raise ValueError(
                    f"{name} = {given} differs from the motors' k_t "
                    f"{tuple(m.k_t for m in p.motors)}"
                )
            object.__setattr__(self, name, given)
        if not (np.isfinite(self.joint_damping) and self.joint_damping >= 0.0):
            raise ValueError(f"joint_damping must be >= 0, got {self.joint_damping!r}")
        object.__setattr__(self, "backlash", _backlash_pair(self.backlash))

    @property
    def k_t_gain(self) -> np.ndarray:
        """Gain of each drum's reported torque, ``k_t_nominal / k_t_true`` (2,) [-] (1 without
        error)."""
        return np.asarray(self.k_t_nominal) / np.asarray(self.k_t_true)


def _backlash_pair(b: tuple[float, float] | float) -> tuple[float, float]:
    """``b`` as one backlash per drum [rad], checked (:attr:`TruthRobot.backlash`)."""
    try:
        values = np.atleast_1d(np.asarray(b, dtype=float))
    except (TypeError, ValueError):
        values = np.array([np.nan])
    if values.shape == (1,):
        values = np.repeat(values, 2)
    if values.shape != (2,) or not np.all((values >= 0.0) & (values <= BACKLASH_MAX)):
        raise ValueError(
            f"backlash must be one or two angles in [0, {BACKLASH_MAX:.6g}] rad "
            f"(0 to 2°) at the drum, got {b!r}"
        )
    return float(values[0]), float(values[1])


def truth_draws(seed: int) -> np.ndarray:
    """The seed's ``N_DRAWS`` uniform draws in ``[-1, 1)``, in :data:`DRAW_ORDER` (spec §6).

    One call ``numpy.random.default_rng(seed).uniform(-1, 1, N_DRAWS)``: the only randomness
    of a truth robot (:func:`truth_params` scales them by the tolerances).
    """
    return np.random.default_rng(seed).uniform(-1.0, 1.0, N_DRAWS)


def drawn_deviations(seed: int, tolerances: Tolerances = SPEC_TOLERANCES) -> dict[str, float]:
    """The drawn deviation of every drawn value of the seed's truth robot, by name.

    Each is the draw of :func:`truth_draws` times its band (:data:`GROUP_TOLERANCE`), exactly
    what :func:`truth_params` adds to the nominal value: in metres for the lengths, pulley
    radii and ``lcm`` (``d1`` is then reflected at zero, which only a ``d1 = 0`` variant ever
    does), and as a fraction of the nominal value for ``k_S``, ``T0``, the masses, the second
    moments, the two parts of ``I_m``, ``B_m``, ``F_c`` and ``k_t``.

    Returns
    -------
    dict of str to float
        Keyed by :data:`DEVIATION_NAMES`, in that order.
    """
    bands = deviation_bands(tolerances)
    return {
        name: float(u * band)
        for u, (name, band) in zip(truth_draws(seed), bands.items(), strict=True)
    }


def truth_params(
    p: Params,
    seed: int | None,
    tolerances: Tolerances = SPEC_TOLERANCES,
    *,
    backlash: tuple[float, float] | float = 0.0,
) -> TruthRobot:
    """Draw the truth robot for ``seed`` from the nominal parameter set ``p`` (spec §6).

    Parameters
    ----------
    p : Params
        Nominal parameter set.
    seed : int or None
        Seed of ``numpy.random.default_rng``.  ``None`` returns the nominal robot: ``params``
        is ``p`` itself, ``joint_damping = 0`` and ``k_t_true = k_t_nominal`` (for the twin's
        zero-error test).
    tolerances : Tolerances
        Band half-widths; default :data:`SPEC_TOLERANCES`.  :data:`NO_TOLERANCES` also gives the
        nominal robot (with ``seed`` recorded).
    backlash : float or (float, float)
        The gears' backlash at the drum [rad] (:attr:`TruthRobot.backlash`); not drawn, and
        0 by default (the spec's robot), so it leaves every drawn value of the seed unchanged.

    Returns
    -------
    TruthRobot
        Every drawn value lies in its band around the nominal one: each of the lengths of
        :data:`LENGTH_NAMES` within ``tolerances.length`` [m] (``d1`` reflected at 0), ``r_p1``
        and ``r_p2`` within ``tolerances.pulley_radius`` [m], ``lcm`` within
        ``tolerances.cm_offset`` [m], and ``k_S``, ``T0``, ``m``, ``I_E``, ``I_m`` (and
        ``J_rotor``), ``B_m``, ``F_c``, ``k_t`` within their relative bands.  Untouched:
        ``n_max``, ``N_gear``, ``eta_gear``, ``c_f``, ``g`` and the workspace.

    Raises
    ------
    uhp.model.params.ParameterError
        If the drawn set is invalid (only possible with tolerances far beyond spec §6).
    ValueError
        The backlash is not in ``[0, BACKLASH_MAX]``.
    """
    if seed is None:
        k_t_nom = tuple(m.k_t for m in p.motors)
        robot = TruthRobot(
            params=p, joint_damping=0.0, k_t_true=k_t_nom, k_t_nominal=k_t_nom, nominal=p
        )
    else:
        robot = truth_from_draws(p, truth_draws(seed), tolerances, seed=seed)
    return dataclasses.replace(robot, backlash=backlash)


def truth_from_draws(
    p: Params,
    draws: np.ndarray,
    tolerances: Tolerances = SPEC_TOLERANCES,
    *,
    seed: int | None = None,
) -> TruthRobot:
    """The truth robot of given uniform draws (what :func:`truth_params` does with a seed's).

    Parameters
    ----------
    p : Params
        Nominal parameter set.
    draws : (N_DRAWS,) array_like
        One value in ``[-1, 1]`` per draw of :data:`DRAW_ORDER` (:func:`truth_draws`); a zero
        leaves that value nominal, so draws that are all zero but one give the robot that
        differs from the nominal one by that one deviation (a one-at-a-time study).
    tolerances : Tolerances
        Band half-widths; default :data:`SPEC_TOLERANCES` (its ``joint_damping`` is kept).
    seed : int, optional
        Recorded in :attr:`TruthRobot.seed`.

    Returns
    -------
    TruthRobot
        As :func:`truth_params`.
    """
    true_p = params_from_draws(p, draws, tolerances)
    return TruthRobot(
        params=true_p,
        joint_damping=float(tolerances.joint_damping),
        k_t_true=tuple(m.k_t for m in true_p.motors),
        k_t_nominal=tuple(m.k_t for m in p.motors),
        nominal=p,
        seed=None if seed is None else int(seed),
    )
