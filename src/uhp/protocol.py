"""The paper's protocol on the digital twin: identify, then validate (paper §5).

The paper validated its models with identified parameters: "the distance parameters of the UHP
were experimentally identified, while the motor-pulley parameters (Eq 19) were identified using
the Grey-box procedure".  :func:`run_protocol` does the same on a truth robot of the twin:

1. the identification and calibration logs a lab records (:data:`PROCEDURES`: the motors with
   the Pantograph locked, a sweep of the workspace by the drums, the Pantograph moved through
   its force sensor), simulated on the truth robot with the same physical sensors as the
   experiments but their own noise;
2. :func:`uhp.identify.identify_logs` on them, starting from the prior set (the nominal one);
3. the four experiments (:mod:`uhp.validation`), each log simulated once and estimated with the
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

from .identify import IdentifyResult, identify_logs
from .identify.pantograph import base_parameters
from .params import Params
from .twin.logs import simulate_log
from .twin.scenarios import (
    Scenario,
    motor_excitation,
    pantograph_excitation,
    workspace_excitation,
)
from .twin.sensors import SPEC_SENSORS, SensorConfig
from .twin.truth import SPEC_TOLERANCES, Tolerances, TruthRobot, truth_params
from .validation import DURATION, ExperimentResult, run_all_sets

__all__ = [
    "PROCEDURES",
    "Procedure",
    "ProtocolResult",
    "identify_on_twin",
    "parameter_errors",
    "protocol_logs",
    "run_protocol",
]


@dataclass(frozen=True)
class Procedure:
    """One identification procedure of the protocol: a scenario and how many logs of it.

    Attributes
    ----------
    name : str
        The logs' name stem (``motor1``, ``motor2``, ...), which the identification reports.
    scenario : callable
        ``scenario(p, seed) -> Scenario``: the excitation, designed with the prior set ``p``
        (what a lab knows before it identifies).
    runs : int
        Logs recorded (each with its own sensor noise); where a kind has two, the last
        validates the fit (:func:`uhp.identify.identify_logs`).
    """

    name: str
    scenario: Callable[[Params, int], Scenario]
    runs: int


#: The procedures of the protocol, in the order a lab carries them out (docs/identification.md).
PROCEDURES: tuple[Procedure, ...] = (
    Procedure("motor", lambda p, s: motor_excitation(p, duration=20.0, seed=s), 2),
    Procedure("workspace", lambda p, s: workspace_excitation(p, duration=40.0, seed=s), 1),
    Procedure("pantograph", lambda p, s: pantograph_excitation(p, duration=20.0, seed=s), 2),
)


def _noise_seed(seed: int, procedure: int, run: int) -> int:
    """A noise stream of its own for every log of the protocol (never an experiment's)."""
    return 1000 * (seed + 1) + 10 * (procedure + 1) + run


def protocol_logs(
    p: Params,
    robot: TruthRobot,
    seed: int = 0,
    *,
    sensor_config: SensorConfig = SPEC_SENSORS,
    procedures: tuple[Procedure, ...] = PROCEDURES,
) -> list[tuple[str, pd.DataFrame]]:
    """The protocol's logs on ``robot``: ``(name, log)`` with the spec §8 columns only (the
    twin's ``true_*`` columns dropped: a lab has none).

    Parameters
    ----------
    p : Params
        The prior set the excitations are designed with.
    robot : TruthRobot
        The robot simulated.
    seed : int
        The truth seed: it seeds each scenario and, with the procedure and run, the noise.
    """
    out = []
    for k, proc in enumerate(procedures):
        sc = proc.scenario(p, seed)
        for run in range(1, proc.runs + 1):
            log = simulate_log(
                sc, robot, sensor_config, seed=seed, noise_seed=_noise_seed(seed, k, run)
            )
            out.append((f"{proc.name}{run}", log.drop(columns=_true_columns(log))))
    return out


def _true_columns(log: pd.DataFrame) -> list[str]:
    return [c for c in log.columns if c.startswith("true_")]


def identify_on_twin(
    p: Params,
    robot: TruthRobot,
    seed: int = 0,
    *,
    sensor_config: SensorConfig = SPEC_SENSORS,
) -> IdentifyResult:
    """:func:`uhp.identify.identify_logs` (``what="all"``) on :func:`protocol_logs`."""
    return identify_logs(protocol_logs(p, robot, seed, sensor_config=sensor_config), p, "all")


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
        ident = identify_on_twin(p, robot, seed, sensor_config=sensor_config)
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


def _motor_rows(ident: IdentifyResult, truth: Params, prior: Params) -> list[tuple]:
    rows = []
    for j, est in enumerate(ident.motor.motors):
        got = ident.params.motors[j]
        for name in ("I_m", "B_m", "F_c", "c_f", "k_t"):
            se = getattr(est, f"{name}_se")
            rows.append(
                (f"motor.drum{j + 1}.{name}", getattr(truth.motors[j], name),
                 getattr(prior.motors[j], name), getattr(got, name), se)
            )  # fmt: skip
    r_se = float(np.hypot(*(m.r_p1_se for m in ident.motor.motors)) / 2.0)
    rows.append(("drive.r_p1", truth.drive.r_p1, prior.drive.r_p1, ident.params.drive.r_p1, r_se))
    return rows


def _pantograph_rows(ident: IdentifyResult, truth: Params, prior: Params) -> list[tuple]:
    pi = ident.pantograph
    rows = [("drive.T0", truth.drive.T0, prior.drive.T0, ident.params.drive.T0, pi.pretension_se)]
    for i in range(4):
        rows.append(
            (f"drive.k_S[{i}]", truth.drive.k_S[i], prior.drive.k_S[i],
             ident.params.drive.k_S[i], float(pi.spring_split_se[i % 2]))
        )  # fmt: skip
    b_true, b_prior = base_parameters(truth), base_parameters(prior)
    for k, name in enumerate(pi.names):
        if pi.excited[k]:
            rows.append((name, b_true[k], b_prior[k], pi.base[k], pi.base_se[k]))
    return rows


def parameter_errors(ident: IdentifyResult, robot: TruthRobot, prior: Params) -> pd.DataFrame:
    """Every parameter the protocol identifies, against the truth robot, beside the prior's
    error: the test of issue 14 (docs/identification.md).

    Columns: ``name``, ``truth``, ``prior``, ``identified``, ``se`` (the fit's standard error),
    ``prior_error``, ``identified_error`` (absolute, in the parameter's unit) and
    ``discriminates``: ``identified_error <= max(prior_error / 2, 2 se)``, the bound that the
    prior itself does not meet where it is off.  The Pantograph's base parameters
    (:func:`uhp.identify.pantograph.base_parameters`) are listed where the logs excite them.
    """
    rows = []
    if ident.motor is not None:
        rows += _motor_rows(ident, robot.params, prior)
    if ident.pantograph is not None:
        rows += _pantograph_rows(ident, robot.params, prior)
    df = pd.DataFrame(rows, columns=["name", "truth", "prior", "identified", "se"])
    df["prior_error"] = (df["prior"] - df["truth"]).abs()
    df["identified_error"] = (df["identified"] - df["truth"]).abs()
    bound = np.maximum(0.5 * df["prior_error"], 2.0 * df["se"].fillna(0.0))
    df["discriminates"] = df["identified_error"] <= bound
    return df
