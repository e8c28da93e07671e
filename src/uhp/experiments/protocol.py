"""The paper's protocol on the digital twin: identify, then validate (paper §5).

The paper validated its models with identified parameters: "the distance parameters of the UHP
were experimentally identified, while the motor-pulley parameters (Eq 19) were identified using
the Grey-box procedure".  :func:`run_protocol` does the same on a truth robot of the twin:

1. the identification and calibration logs a lab records (:data:`PROCEDURES`: known weights
   pulling the handle with the drums held, a tension meter on a cable at rest, the motors with
   the Pantograph locked, the Pantograph moved by hand with the cables unhooked, the handle
   clamped to a calibration jig's points, a sweep of the workspace by the drums, the Pantograph
   moved through its force sensor; the potentiometers' sweep, :data:`POT_SWEEP_PROCEDURE`, on
   request), simulated on the truth robot through one physical set of sensors, each log with
   its own noise;
2. :func:`uhp.identify.identify_logs` on them, starting from the prior set (the nominal one);
3. the four experiments (:mod:`uhp.experiments.validation`), each log simulated once and estimated
with the
   identified set and with the prior, side by side.

The truth robot is drawn around the set given as ``truth_base`` (the built-in nominal set by
default), never around the identified set: estimating with a set and drawing the truth around
it would judge nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..estimators.uncertainty import parameter_values
from ..identify import IdentifyResult, annex, identify_logs
from ..identify.pantograph import base_parameters
from ..model.params import Params
from ..model.sensors import SPEC_SENSORS, SensorConfig, SensorErrors
from ..model.tolerances import SPEC_TOLERANCES, Tolerances
from ..twin.logs import simulate_log
from ..twin.procedures import procedure_log, robot_sensor_errors
from ..twin.scenarios import (
    Scenario,
    calibration_jig,
    motor_excitation,
    pantograph_excitation,
    pot_sweep,
    workspace_excitation,
)
from ..twin.truth import TruthRobot, truth_params
from .validation import DURATION, ExperimentResult, run_all_sets

__all__ = [
    "POT_SWEEP_DURATION",
    "POT_SWEEP_PROCEDURE",
    "PROCEDURES",
    "Procedure",
    "ProtocolResult",
    "identify_on_twin",
    "parameter_errors",
    "protocol_logs",
    "run_protocol",
]


#: [s] The potentiometers' sweep (:func:`uhp.twin.scenarios.pot_sweep`, designed with the prior
#: set): 1.5 times the slowest the prior set allows (38.8 s nominal, the inertial torque
#: ``I_m |q̈|`` within a tenth of ``F_c``), for a robot whose ``I_m`` and ``F_c`` are off their
#: nominal values.  The maps are no better at 120 s: over 5 truth seeds, 0.3° of backlash,
#: the fitted nonlinear part is within 0.56 µm (40 s), 0.87 µm (60 s), 0.47 µm (120 s) of the
#: twin's, the noise's floor (docs/identification.md, "Potentiometers").
POT_SWEEP_DURATION = 60.0


@dataclass(frozen=True)
class Procedure:
    """One identification procedure of the protocol: how its logs are made on the twin.

    Attributes
    ----------
    name : str
        The logs' name stem (``motor1``, ``motor2``, ...), which the identification reports.
    log : callable
        ``log(p, robot, seed, noise_seed, errors) -> DataFrame``: one log on ``robot`` with
        the sensors' fixed ``errors`` (one physical set for every log of a robot), the
        excitation designed with the prior set ``p`` where it needs one (what a lab knows
        before it identifies).
    runs : int
        Logs recorded (each with its own sensor noise); where a kind has two, the last
        validates the fit (:func:`uhp.identify.identify_logs`).
    """

    name: str
    log: Callable[[Params, TruthRobot, int, int, SensorErrors], pd.DataFrame]
    runs: int = 1


def _scenario_log(
    make: Callable[[Params, TruthRobot, int], Scenario],
) -> Callable[..., pd.DataFrame]:
    """A :attr:`Procedure.log` that simulates the scenario ``make(p, robot, seed)``."""

    def log(p: Params, robot: TruthRobot, seed: int, noise: int, errors: SensorErrors):
        sc = make(p, robot, seed)
        return simulate_log(
            sc, robot, SPEC_SENSORS, seed=seed, noise_seed=noise, sensor_errors=errors
        )

    return log


def _lab_log(name: str, duration: float) -> Callable[..., pd.DataFrame]:
    """A :attr:`Procedure.log` of one of :data:`uhp.twin.procedures.PROCEDURES` (the lab's
    own columns: known forces, a tension meter's reading, cables unhooked)."""

    def log(p: Params, robot: TruthRobot, seed: int, noise: int, errors: SensorErrors):
        return procedure_log(
            name, robot, SPEC_SENSORS, duration=duration, seed=seed, noise_seed=noise,
            sensor_errors=errors,
        )  # fmt: skip

    return log


#: The potentiometers' slow sweep with the Pantograph locked (a lab records it on the motors'
#: lock).  Not yet one of :data:`PROCEDURES`: the twin's validation experiments record through
#: sensors of their own (:func:`uhp.twin.logs.experiment_sensor_errors`), not through the
#: robot's one set that the protocol's logs use, so a map calibrated on the robot's
#: potentiometers would correct other potentiometers' readings.  ``protocol_logs(p, robot,
#: seed, procedures=PROCEDURES + (POT_SWEEP_PROCEDURE,))`` records it last (the other logs'
#: noise streams unchanged), and :func:`uhp.identify.identify_logs` calibrates it first.
POT_SWEEP_PROCEDURE = Procedure(
    "pot-sweep",
    _scenario_log(lambda p, r, s: pot_sweep(p, duration=POT_SWEEP_DURATION, seed=s)),
)

#: The procedures of the protocol, in the order a lab carries them out (docs/identification.md):
#: the absolute scales (known weights with the drums held, a tension meter at rest), the
#: motors with the Pantograph locked, the cables unhooked and the Pantograph moved by hand, the
#: handle clamped to a calibration jig's points, the drums sweeping the workspace, and the
#: Pantograph moved through its force sensor.
PROCEDURES: tuple[Procedure, ...] = (
    Procedure("known-weights", _lab_log("known-weights", 160.0)),
    Procedure("tension-meter", _lab_log("tension-meter", 5.0)),
    Procedure(
        "motor", _scenario_log(lambda p, r, s: motor_excitation(p, duration=20.0, seed=s)), 2
    ),
    Procedure("cables-unhooked", _lab_log("cables-unhooked", 40.0)),
    # the jig's pins fix the handle's x, y and leave its height free: the twin's clamp (a stiff
    # spring in 3-D) holds it on the real robot's own sphere; the lab computes the drum angles
    # that hold it there with its own (prior) set
    Procedure(
        "jig",
        _scenario_log(lambda p, r, s: calibration_jig(r.params, seed=s, hold_params=p)),
    ),
    Procedure(
        "workspace",
        _scenario_log(lambda p, r, s: workspace_excitation(p, duration=40.0, seed=s)),
    ),
    Procedure(
        "pantograph",
        _scenario_log(lambda p, r, s: pantograph_excitation(p, duration=20.0, seed=s)),
        2,
    ),
)


def _noise_seed(seed: int, procedure: int, run: int) -> int:
    """A noise stream of its own for every log of the protocol (never an experiment's)."""
    return 1000 * (seed + 1) + 10 * (procedure + 1) + run


def protocol_logs(
    p: Params,
    robot: TruthRobot,
    seed: int = 0,
    *,
    procedures: tuple[Procedure, ...] = PROCEDURES,
) -> list[tuple[str, pd.DataFrame]]:
    """The protocol's logs on ``robot``: ``(name, log)`` with the spec §8 columns and the lab's
    own (the twin's ``true_*`` columns dropped: a lab has none), all through one physical set
    of spec §6 sensors (:func:`uhp.twin.procedures.robot_sensor_errors` of ``seed``).

    Parameters
    ----------
    p : Params
        The prior set the excitations are designed with.
    robot : TruthRobot
        The robot simulated.
    seed : int
        The truth seed: it seeds each scenario, the sensors' fixed errors and, with the
        procedure and run, the noise.
    """
    errors = robot_sensor_errors(seed, SPEC_SENSORS)
    out = []
    for k, proc in enumerate(procedures):
        for run in range(1, proc.runs + 1):
            log = proc.log(p, robot, seed, _noise_seed(seed, k, run), errors)
            name = proc.name if proc.runs == 1 else f"{proc.name}{run}"
            out.append((name, log.drop(columns=_true_columns(log))))
    return out


def _true_columns(log: pd.DataFrame) -> list[str]:
    return [c for c in log.columns if c.startswith("true_")]


def identify_on_twin(p: Params, robot: TruthRobot, seed: int = 0) -> IdentifyResult:
    """:func:`uhp.identify.identify_logs` (``what="all"``) on :func:`protocol_logs`."""
    return identify_logs(protocol_logs(p, robot, seed), p, "all")


@dataclass(frozen=True)
class ProtocolResult:
    """What :func:`run_protocol` returns.

    Attributes
    ----------
    identified : dict of str to ExperimentResult or None
        The experiments estimated with the identified set (None with ``identify=False``).
    nominal : dict of str to ExperimentResult
        The same logs estimated with the prior set.
    identification : IdentifyResult or None
        The identification (its parameter set, fits, notes and held-out validations).
    robot : TruthRobot
        The truth robot.
    """

    identified: dict[str, ExperimentResult] | None
    nominal: dict[str, ExperimentResult]
    identification: IdentifyResult | None
    robot: TruthRobot

    @property
    def main(self) -> dict[str, ExperimentResult]:
        """The results the table leads with: the identified set's, else the prior's."""
        return self.nominal if self.identified is None else self.identified


def run_protocol(
    p: Params,
    truth_seed: int | None = 0,
    *,
    truth_base: Params | None = None,
    identify: bool = True,
    sensor_config: SensorConfig = SPEC_SENSORS,
    duration: float = DURATION,
    tolerances: Tolerances = SPEC_TOLERANCES,
    progress: Callable[[int, int, str], object] | None = None,
) -> ProtocolResult:
    """Identify on the twin's protocol logs, then run the four experiments (module docstring).

    Parameters
    ----------
    p : Params
        The prior set: the identification's start, and the nominal column's estimator.
    truth_seed : int or None
        The truth robot's seed (None: the robot is ``truth_base`` itself, without tolerances).
    truth_base : Params, optional
        The set the truth robot is drawn around; default ``p``.
    identify : bool
        False: no identification, the experiments with ``p`` alone.
    sensor_config : SensorConfig
        The experiments' sensors (the protocol's logs are the spec's, :func:`protocol_logs`).
    progress : callable, optional
        ``progress(i, n, what)`` before each step and once at the end.

    Raises
    ------
    uhp.identify.IdentificationError
        A fit fails (its message says why).
    """
    robot = truth_params(p if truth_base is None else truth_base, truth_seed, tolerances)
    seed = 0 if truth_seed is None else int(truth_seed)
    n = 5 if identify else 4
    ident = None
    sets = {"nominal": p}
    if identify:
        if progress is not None:
            progress(0, n, "identification")
        ident = identify_on_twin(p, robot, seed)
        sets = {"identified": ident.params, "nominal": p}

    def step(i: int, _n: int, what: str) -> None:
        if progress is not None:
            progress(i + n - 4, n, what)

    res = run_all_sets(
        sets, robot, truth_seed, sensor_config=sensor_config, duration=duration, progress=step
    )
    return ProtocolResult(res.get("identified"), res["nominal"], ident, robot)


# ---------------------------------------------------------------------------------------------
# how well the protocol identifies: every identified parameter against the prior's error


def _scalar_rows(ident: IdentifyResult, truth: Params, prior: Params) -> list[tuple]:
    """The identified scalar parameters with the standard errors the identified file records
    (:func:`uhp.identify.annex`)."""
    cov = annex(ident)["covariance"]
    names = cov["names"]
    values = [parameter_values(q, names) for q in (truth, prior, ident.params)]
    return list(zip(names, *values, cov["std"], strict=True))


def _base_rows(ident: IdentifyResult, truth: Params, prior: Params) -> list[tuple]:
    """The Pantograph's base parameters the logs excite."""
    pi = ident.pantograph
    b_true, b_prior = base_parameters(truth), base_parameters(prior)
    return [
        (name, b_true[k], b_prior[k], pi.base[k], pi.base_se[k])
        for k, name in enumerate(pi.names)
        if pi.excited[k]
    ]


def parameter_errors(ident: IdentifyResult, robot: TruthRobot, prior: Params) -> pd.DataFrame:
    """Every parameter the protocol identifies, against the truth robot, beside the prior's
    error: what the acceptance rule of docs/identification.md compares.

    Columns: ``name``, ``truth``, ``prior``, ``identified``, ``se`` (the standard error the
    identified file records, :func:`uhp.identify.annex`; the base parameters' from their fit),
    ``prior_error``, ``identified_error`` (absolute, in the parameter's unit) and
    ``discriminates``: ``identified_error <= max(prior_error / 2, 2 se)``, the bound that the
    prior itself does not meet where it is off.  The Pantograph's base parameters
    (:func:`uhp.identify.pantograph.base_parameters`) are listed where the logs excite them.
    """
    rows = _scalar_rows(ident, robot.params, prior)
    if ident.pantograph is not None:
        rows += _base_rows(ident, robot.params, prior)
    df = pd.DataFrame(rows, columns=["name", "truth", "prior", "identified", "se"])
    df["prior_error"] = (df["prior"] - df["truth"]).abs()
    df["identified_error"] = (df["identified"] - df["truth"]).abs()
    bound = np.maximum(0.5 * df["prior_error"], 2.0 * df["se"].fillna(0.0))
    df["discriminates"] = df["identified_error"] <= bound
    return df
