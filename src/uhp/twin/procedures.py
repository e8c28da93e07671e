"""The absolute-scale procedures as logs a lab would write (:mod:`uhp.identify.scales`).

Each procedure is a twin scenario (:mod:`uhp.twin.scenarios`, the end of the module) whose
sensor log (:func:`uhp.twin.logs.simulate_log`) gets the columns the lab adds by hand or from
an extra instrument; these columns are what :func:`uhp.identify.identify_logs` recognises a
procedure's log by:

* ``known-weights`` (:func:`~uhp.twin.scenarios.known_weights`): ``F_known_x``, ``F_known_y``,
  ``F_known_z`` [N], the labelled weight on the handle times ``g`` along its direction, NaN
  while a weight is hung or taken off and settles.
* ``tension-meter`` (:func:`~uhp.twin.scenarios.tension_rest`): ``T_meter_A`` [N], a tension
  meter's reading of cable A (the sensed upper spring of drum 1) at rest: the true tension
  plus the meter's fixed error (uniform within :data:`TENSION_METER_ACCURACY`) and its
  reading noise (:data:`TENSION_METER_NOISE`).
* ``cables-unhooked`` (:func:`~uhp.twin.scenarios.unhooked_excitation`): ``cables_hooked``
  = 0 in every row, the lab's note that the drive's cables were off the transmission point
  (the potentiometers then read the slack springs, not the pose).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..model.sensors import SensorConfig, SensorErrors
from . import scenarios
from .logs import simulate_log
from .sensors import draw_sensor_errors
from .truth import TruthRobot

__all__ = [
    "PROCEDURES",
    "TENSION_METER_ACCURACY",
    "TENSION_METER_NOISE",
    "procedure_log",
    "procedure_scenario",
    "robot_sensor_errors",
]

#: The procedures' names (``uhp simulate NAME``).
PROCEDURES = ("known-weights", "tension-meter", "cables-unhooked")
#: [N] A tension meter's accuracy: its fixed error is uniform within ± this (a calibrated
#: three-roller cable tension meter of 200 N range, ±0.25 % of range).
TENSION_METER_ACCURACY = 0.5
#: [N] Standard deviation of its reading noise per sample (a digital meter logged at 1 kHz).
TENSION_METER_NOISE = 0.2


def robot_sensor_errors(seed: int, config: SensorConfig) -> SensorErrors:
    """The fixed errors of truth robot ``seed``'s one physical set of sensors (bows, biases,
    force gains), from a stream of their own: give them to every log of the robot
    (``simulate_log(..., sensor_errors=)``) so that a calibration carries over."""
    return draw_sensor_errors(np.random.default_rng([seed, 1414]), config)


def procedure_scenario(
    name: str, robot: TruthRobot, duration: float, seed: int
) -> scenarios.Scenario:
    """The scenario of procedure ``name`` (:data:`PROCEDURES`) on ``robot``.

    Raises
    ------
    ValueError
        An unknown name, or a duration the procedure cannot use.
    """
    if name == "known-weights":
        return scenarios.known_weights(robot.params, duration=duration, seed=seed)
    if name == "tension-meter":
        return scenarios.tension_rest(robot.params, duration=duration, seed=seed)
    if name == "cables-unhooked":
        return scenarios.unhooked_excitation(robot.params, duration=duration, seed=seed)
    raise ValueError(f"unknown procedure {name!r} (expected one of {PROCEDURES})")


def procedure_log(
    name: str,
    robot: TruthRobot,
    sensor_config: SensorConfig,
    *,
    duration: float,
    seed: int = 0,
    noise_seed: int | None = None,
    sensor_errors: SensorErrors | None = None,
) -> pd.DataFrame:
    """The log of procedure ``name`` on ``robot``, with the lab's columns (module docstring).

    Parameters
    ----------
    name : {"known-weights", "tension-meter", "cables-unhooked"}
    robot : TruthRobot
    sensor_config : SensorConfig
        The robot's sensors (the tension meter's errors are this module's constants).
    duration : float
        Logged duration [s].
    seed : int
        The truth seed: draws the weights' errors.
    noise_seed : int, optional
        Seed of the sensor noise (and of the tension meter's error) instead of ``seed``.
    sensor_errors : SensorErrors, optional
        The sensors' fixed errors (:func:`uhp.twin.logs.simulate_log`): give the robot's
        own, the same as for its other logs, for a calibration that carries over.

    Returns
    -------
    DataFrame
        As :func:`uhp.twin.logs.simulate_log`, plus the procedure's columns.
    """
    sc = procedure_scenario(name, robot, duration, seed)
    noise = seed if noise_seed is None else noise_seed
    log = simulate_log(
        sc, robot, sensor_config, seed=seed, noise_seed=noise, sensor_errors=sensor_errors
    )
    if name == "known-weights":
        _, F_known = scenarios.known_weight_forces(
            log["t"].to_numpy(), duration, seed, robot.params.pantograph.g
        )
        for i, axis in enumerate("xyz"):
            log[f"F_known_{axis}"] = F_known[:, i]
    elif name == "cables-unhooked":
        log["cables_hooked"] = 0.0
    else:
        rng = np.random.default_rng([noise, 15])
        bias = TENSION_METER_ACCURACY * rng.uniform(-1.0, 1.0)
        noise_T = TENSION_METER_NOISE * rng.standard_normal(len(log))
        log["T_meter_A"] = log["true_T_A"].to_numpy() + bias + noise_T
    return log
