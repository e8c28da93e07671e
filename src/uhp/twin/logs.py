"""From a scenario to a log: the twin's robot simulated, its signals through the sensors.

:func:`true_signals` simulates a :class:`~uhp.twin.scenarios.Scenario` on a robot (from its
static equilibrium, :func:`static_equilibrium`) and returns what really happened;
:func:`simulate_log` passes that through the spec §6 sensors (:mod:`uhp.twin.sensors`) into a
spec §8 log, with the truth alongside in ``true_*`` columns.  Estimating such a log and
scoring the estimates is :mod:`uhp.experiments.validation`'s business.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import root

from ..model import drive, pantograph
from ..model import dynamics as dy
from ..model.params import Params
from ..model.sensors import SensorConfig, SensorErrors
from .scenarios import DURATION, EXPERIMENTS, ExperimentName, Scenario, scenario
from .sensors import LOG_COLUMNS, LoopSensors, draw_sensor_errors, loop_sensors
from .simulator import SimResult, User, simulate
from .truth import TruthRobot

__all__ = [
    "TRUE_COLUMNS",
    "experiment_sensor_errors",
    "run_scenario",
    "simulate_log",
    "static_equilibrium",
    "true_signals",
]


def static_equilibrium(
    p: Params, user: User | None = None, cables_unhooked: bool = False
) -> np.ndarray:
    """Pantograph pose ``(alpha, phi1)`` at rest on the springs with the drums at 0 [rad].

    Gravity against the gradient-form spring force (with ``d1 != 0`` the rest pose ``P0`` is
    not an equilibrium, spec §3), the user's arm at its reference (no force at ``P_Cn`` = rest);
    with ``cables_unhooked`` gravity against the arm alone.

    Parameters
    ----------
    p : Params
        The robot.
    user : User, optional
        The arm at the handle (its stiffness enters); default nobody.

    Returns
    -------
    (2,) ndarray
        ``(alpha, phi1)`` [rad].
    """
    q_m = np.zeros(2)
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    user = user or User()

    def residual(q: np.ndarray) -> np.ndarray:
        P = pantograph.P_Tr_from_angles(p, q[0], q[1])
        F = np.zeros(3) if cables_unhooked else drive.drive_state(p, P, q_m, form="gradient").F_Tr
        F_Cn = user.stiffness * (rest - pantograph.contact_from_transmission(p, P))
        return dy.generalised_force(p, q, F, F_Cn) - dy.gravity(p, q)

    sol = root(residual, np.zeros(2), tol=1e-13)
    if np.max(np.abs(residual(sol.x))) > 1e-9:  # N m; hybr may stop short of tol at rounding
        raise RuntimeError(f"no static equilibrium of the Pantograph: {sol.message}")
    return sol.x


def run_scenario(
    p: Params,
    sc: Scenario,
    joint_damping: float,
    *,
    sensors: LoopSensors | None = None,
    substeps: int = 2,
) -> SimResult:
    """Simulate scenario ``sc`` on robot ``p`` from its static equilibrium (all of its rows).

    The drums follow the scenario's references through its drive position loop; the user's
    signals are evaluated at every integration stage when the scenario gives them as functions
    of time (:attr:`Scenario.user_signals`), else held over each period.

    Parameters
    ----------
    p : Params
        The robot simulated (the truth robot's parameters).
    sc : Scenario
        The run; the control period is its sample spacing.
    joint_damping : float
        The Pantograph joints' viscous damping [N·m·s/rad] (``TruthRobot.joint_damping``).
    sensors : LoopSensors, optional
        The sensors sampled in the loop (default perfect ones).
    substeps : int
        Integrator steps per control period.
    """
    x0 = np.zeros(8)
    if not sc.pantograph_locked:
        x0[:2] = static_equilibrium(p, sc.user, sc.cables_unhooked)
    held = sc.user_signals is None
    return simulate(
        p, x0, len(sc.t), dt=float(sc.t[1] - sc.t[0]), substeps=substeps,
        position_loop=sc.position_loop, q_m_ref=sc.q_m_ref, q_m_dot_ref=sc.q_m_dot_ref,
        user=sc.user, P_ref=sc.P_ref if held else None, V_ref=sc.V_ref if held else None,
        F_ext=sc.F_ext if held else None, user_signals=sc.stage_signals(substeps),
        joint_damping=joint_damping, pantograph_locked=sc.pantograph_locked, sensors=sensors,
        t0=float(sc.t[0]), cables_unhooked=sc.cables_unhooked,
    )  # fmt: skip


#: The true signals of a log (``true_*`` columns), from :data:`uhp.twin.physics.TRUTH_COLUMNS`.
TRUE_COLUMNS = (
    "t", "q_m1", "q_m2", "q_m1_dot", "q_m2_dot", "tau_m1", "tau_m2",
    "alpha", "phi1", "alpha_dot", "phi1_dot",
    "P_Tr_x", "P_Tr_y", "P_Tr_z", "P_Cn_x", "P_Cn_y", "P_Cn_z",
    "F_Tr_x", "F_Tr_y", "F_Tr_z", "F_Cn_x", "F_Cn_y", "F_Cn_z",
    "n_SA", "n_SB", "n_SC", "n_SD",
    "P_Cn_dot_x", "P_Cn_dot_y", "P_Cn_dot_z", "T_A", "T_B", "T_C", "T_D", "slack", "end_stop",
)  # fmt: skip


def _logged(t: np.ndarray) -> np.ndarray:
    return t >= -1e-12


def _truth_frame(res: SimResult) -> pd.DataFrame:
    keep = _logged(res.t)
    out = {"t": np.round(res.t[keep], 12) + 0.0}  # (+ 0.0: no "-0.0" at the start)
    for name in TRUE_COLUMNS[1:]:
        if name in ("tau_m1", "tau_m2"):
            out[name] = res.tau_m[keep, int(name[-1]) - 1]
        else:
            out[name] = res.true(name)[keep]
    return pd.DataFrame(out)


def true_signals(p: Params, sc: Scenario, joint_damping: float, substeps: int = 2) -> pd.DataFrame:
    """Simulate scenario ``sc`` on robot ``p`` and return the true signals from ``t = 0``.

    Parameters as :func:`run_scenario`.

    Returns
    -------
    DataFrame
        Columns :data:`TRUE_COLUMNS` (SI): ``tau_m1, tau_m2`` the torque held from ``t``;
        ``F_Tr`` the gradient form (what acts on the Pantograph); ``F_Cn`` the user's force on
        the handle; ``T_A..T_D`` the tensions (0 for a slack cable, which ``slack`` marks);
        ``end_stop`` where the handle is against the end stops.
    """
    return _truth_frame(run_scenario(p, sc, joint_damping, substeps=substeps))


def _sensor_rng(name: ExperimentName | Scenario, seed: int) -> np.random.Generator:
    """The generator of a run's sensors: its fixed errors first, then its noise streams."""
    if isinstance(name, Scenario):
        stream = len(EXPERIMENTS) + sum(map(ord, name.name))  # its own noise stream
    else:
        stream = EXPERIMENTS.index(name)
    # [seed, 0] would be default_rng(seed) itself, the truth robot's draws (a trailing zero
    # word does not change a SeedSequence): stream numbers start at 1.
    return np.random.default_rng([seed, stream + 1])


def experiment_sensor_errors(
    name: ExperimentName | Scenario, seed: int, sensor_config: SensorConfig
) -> SensorErrors:
    """The fixed sensor errors (bows, biases, gains) of the log :func:`simulate_log` makes.

    Each run draws its own set, from the generator of its noise seed (``seed``, or
    ``noise_seed`` there) and of its experiment: these are exactly the errors of
    ``simulate_log(name, robot, sensor_config, seed=seed)`` (or ``noise_seed=seed``).
    """
    return draw_sensor_errors(_sensor_rng(name, seed), sensor_config)


def simulate_log(
    name: ExperimentName | Scenario,
    truth_robot: TruthRobot,
    sensor_config: SensorConfig,
    *,
    seed: int = 0,
    duration: float = DURATION,
    noise_seed: int | None = None,
    sensor_errors: SensorErrors | None = None,
) -> pd.DataFrame:
    """The sensor log of a run on ``truth_robot``, with the true signals in ``true_*`` columns.

    The sensors are sampled inside the simulation loop (what a controller would see); their
    noise over the logged window comes from the same streams whatever the pre-roll, whose
    samples draw from streams of their own (:func:`uhp.twin.sensors.loop_sensors`).

    Parameters
    ----------
    name : ExperimentName or Scenario
        One of the paper's experiments (:func:`uhp.twin.scenarios.scenario`) or a
        :class:`Scenario` of one's own (e.g. an identification excitation; ``duration`` is then
        the scenario's own).
    truth_robot : TruthRobot
        The robot simulated (:func:`uhp.twin.truth.truth_params`).
    sensor_config : SensorConfig
        The sensors (e.g. :data:`uhp.model.sensors.SPEC_SENSORS`).
    seed : int
        Draws the experiment's tremor and, unless ``noise_seed`` is given, the sensor noise.
    duration : float
        Logged duration of an experiment [s].
    noise_seed : int, optional
        Seed of the sensor noise instead of ``seed``.
    sensor_errors : SensorErrors, optional
        The sensors' fixed errors (bows, biases, gains); default: drawn for this run
        (:func:`experiment_sensor_errors`).  Give the same errors to every log of one robot
        to simulate one physical set of sensors, e.g. calibrated by one log and used in
        another (:mod:`uhp.identify.scales`).

    Returns
    -------
    DataFrame
        Spec §8 columns at the scenario's period from ``t = 0``, the scenario's
        :attr:`~uhp.twin.scenarios.Scenario.extra_columns`, then ``true_*`` (the columns of
        :func:`true_signals` but ``t``); no estimates
        (:func:`uhp.experiments.validation.run_experiment` adds them).
    """
    if isinstance(name, Scenario):
        sc = name
    else:
        sc = scenario(name, truth_robot.params, duration=duration, seed=seed)
    dt = float(sc.t[1] - sc.t[0])
    keep = _logged(sc.t)
    rng = _sensor_rng(name, seed if noise_seed is None else noise_seed)
    S = loop_sensors(
        sensor_config,
        rng,
        len(sc.t),
        int(np.count_nonzero(~keep)),
        truth_robot,
        dt=dt,
        errors=sensor_errors,
    )
    res = run_scenario(truth_robot.params, sc, truth_robot.joint_damping, sensors=S)
    sensed = pd.DataFrame(res.readings[keep], columns=list(LOG_COLUMNS))
    sensed["t"] = np.round(res.t[keep], 12) + 0.0
    for col, values in sc.extra_columns.items():  # e.g. a calibration jig's known points
        sensed[col] = np.asarray(values, float)[keep]
    tru = _truth_frame(res)
    return pd.concat([sensed, tru.drop(columns=["t"]).add_prefix("true_")], axis=1)
