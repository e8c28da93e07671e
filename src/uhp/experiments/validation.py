"""The paper's four validation experiments (paper §5, spec §7) as metrics and tables.

Each experiment simulates the *truth* robot (nominal parameters with seeded tolerances,
:mod:`uhp.twin.truth`) on its scenario (:func:`uhp.twin.scenarios.scenario`), logs it through
the spec §6 sensors (:func:`uhp.twin.logs.simulate_log`), runs the estimators on the sensor log
with the *nominal* parameters, and measures the paper's figures twice: against the simulated
reference sensor (the paper's protocol: inclinometer, force sensor, potentiometers) and
against the truth that only the twin knows.

* :data:`PAPER`, :data:`EXTRA`: the paper's published figures and the further targets.
* :func:`position_series`, :func:`spring_series`, :func:`force_series`: the per-sample errors,
  the single source of :func:`metrics` and of the report's figures
  (:mod:`uhp.experiments.validation_report` draws them; this module does not import the report).
* :func:`run_experiment`, :func:`run_all`: experiments to :class:`ExperimentResult`.
* :func:`validation_table`, :func:`table_markdown`, :func:`write_validation`: the table and
  the files (``uhp validate`` then writes the report with
  :func:`uhp.experiments.validation_report.write_report`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from ..estimators.differentiator import OFFLINE_SPAN, Differentiator, differentiate
from ..logs.files import estimate_log, write_log
from ..model import drive, pantograph
from ..model import dynamics as dy
from ..model.flags import INVALIDATING
from ..model.params import Params
from ..model.sensors import SPEC_SENSORS, SensorConfig
from ..model.tolerances import SPEC_TOLERANCES, Tolerances
from ..twin.logs import simulate_log
from ..twin.scenarios import DURATION, EXPERIMENTS, ExperimentName
from ..twin.truth import TruthRobot, truth_params

__all__ = [
    "EDGE",
    "EXTRA",
    "PAPER",
    "ExperimentResult",
    "ForceSeries",
    "PositionSeries",
    "SpringSeries",
    "estimate_experiment",
    "experiment_log",
    "force_series",
    "metrics",
    "position_series",
    "run_all",
    "run_all_sets",
    "run_experiment",
    "spring_series",
    "table_markdown",
    "validation_table",
    "write_validation",
]

# ---------------------------------------------------------------------------------------------
# targets

#: The paper's published figures (paper §5) and what they are measured on.
PAPER: dict[str, tuple[str, float, str]] = {
    "kinematics.P_Cn.mean": ("P_Cn position error, mean", 3.0e-3, "m"),
    "kinematics.P_Cn.max": ("P_Cn position error, max", 6.0e-3, "m"),
    "drive.F_S.mean": ("upper spring force error, mean", 2.0, "N"),
    "pantograph.F_Tr.mean": ("F_Tr error, mean", 5.0, "N"),
    "pantograph.F_Tr.max": ("F_Tr error, max (10 % of 192 N)", 19.2, "N"),
    "whole.P_Cn.mean": ("P_Cn position error, mean", 3.0e-3, "m"),
    "whole.P_Cn.max": ("P_Cn position error, max", 10.0e-3, "m"),
    "whole.F_Tr.mean": ("F_Tr error, mean (10 % of 192 N)", 19.2, "N"),
}


#: Rows of the validation table that the paper does not report: the contact force (target 1 N).
EXTRA: dict[str, tuple[str, float, str]] = {
    "pantograph.F_Cn.mean": ("F_Cn error, mean (not in the paper; target)", 1.0, "N"),
    "pantograph.F_Cn.max": ("F_Cn error, max (not in the paper)", math.nan, "N"),
    "whole.F_Cn.mean": ("F_Cn error, mean (not in the paper; target)", 1.0, "N"),
    "whole.F_Cn.max": ("F_Cn error, max (not in the paper)", math.nan, "N"),
}


# ---------------------------------------------------------------------------------------------
# per-sample series: the single source of the metrics and of the report's figures


XYZ = ("x", "y", "z")


def _cols(log: pd.DataFrame, stem: str, axes: Sequence[str] = XYZ) -> np.ndarray:
    return log[[f"{stem}_{a}" for a in axes]].to_numpy(dtype=float)


#: Rows this close to a log's ends [s] are left out of the force metrics: there the offline
#: differentiator (of the estimate and of the force-sensor reference alike) fits one-sided
#: windows, several times noisier (half its window span).
EDGE = 0.5 * OFFLINE_SPAN


def _good(log: pd.DataFrame, edge: float = 0.0) -> np.ndarray:
    """Rows with valid kinematics, at least ``edge`` seconds from the log's ends."""
    good = (log["flag"].to_numpy() & int(INVALIDATING)) == 0
    if edge > 0:
        t = log["t"].to_numpy()
        good &= (t >= t[0] + edge - 1e-12) & (t <= t[-1] - edge + 1e-12)
    return good


def _masked(err: np.ndarray, good: np.ndarray) -> np.ndarray:
    return np.where(good, err, np.nan)


def _tangential(p: Params, q: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Part of ``F`` (N, 3) normal to the actuated bar at ``q = (alpha, phi1)`` (N, 2)."""
    P = pantograph.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    e = (P - [0.0, 0.0, p.pantograph.l3]) / p.pantograph.l3
    return F - np.sum(F * e, -1, keepdims=True) * e


class PositionSeries(NamedTuple):
    """``P_Cn`` per sample [m]: estimate, inclinometer reference, truth, and the errors."""

    est: np.ndarray  #: (N, 3)
    ref: np.ndarray  #: (N, 3) from the inclinometer
    true: np.ndarray  #: (N, 3)
    err_ref: np.ndarray  #: (N,) horizontal |est - ref|, NaN on flagged rows
    err_true: np.ndarray  #: (N,) horizontal |est - true|, NaN on flagged rows


def position_series(p: Params, log: pd.DataFrame) -> PositionSeries:
    """``P_Cn``: estimate against the inclinometer and the truth, per sample (metric ``P_Cn``).

    The log is :attr:`ExperimentResult.log` (sensors, estimates, ``true_*`` columns).
    """
    good = _good(log)
    est = _cols(log, "P_Cn")
    # inclinometer reference: incl_y = alpha, incl_x = -phi1 (spec §6)
    P_Tr_inc = pantograph.P_Tr_from_angles(p, log["incl_y"].to_numpy(), -log["incl_x"].to_numpy())
    ref = pantograph.contact_from_transmission(p, P_Tr_inc)
    true = _cols(log, "true_P_Cn")
    err_ref = np.linalg.norm((est - ref)[:, :2], axis=1)
    err_true = np.linalg.norm((est - true)[:, :2], axis=1)
    return PositionSeries(est, ref, true, _masked(err_ref, good), _masked(err_true, good))


class SpringSeries(NamedTuple):
    """Upper-spring forces ``(F_SA, F_SB)`` per sample [N] and their absolute errors."""

    est: np.ndarray  #: (N, 2) from the motor torque
    ref: np.ndarray  #: (N, 2) nominal k times the potentiometer reading
    true: np.ndarray  #: (N, 2) spring constant times true elongation
    err_ref: np.ndarray  #: (N, 2) |est - ref|, NaN on flagged rows
    err_true: np.ndarray  #: (N, 2) |est - true|, NaN on flagged rows


def spring_series(
    p: Params,
    log: pd.DataFrame,
    k_true: np.ndarray,
    k_t_reported: float | tuple[float, float] | None = None,
) -> SpringSeries:
    """Upper-spring forces from the motor torque against ``k n``, per sample (metric ``F_S``).

    Eq 19 and the torque map at ``P_Tr = P0`` (``n_C = -n_A``):
    ``F_SA = k_A tau_S1 / (r (k_A + k_C))``; ``k_true`` (4,) are the spring constants that
    make the truth [N/m].  The logged torque is what the drive reports with its torque constant
    ``k_t_reported`` (default: ``p``'s; one value or one per drum); with drum ``j``'s own
    (identified) constant ``p.motors[j].k_t``, its drum torque is ``tau_m k_t / k_t_reported``.
    """
    good = _good(log)
    t = log["t"].to_numpy()
    d = differentiate(t, log[["q_m1", "q_m2"]].to_numpy(), Differentiator(), valid=good)
    good = _good(log, EDGE)
    k_t_rep = drive.motor_values(p, "k_t") if k_t_reported is None else k_t_reported
    scale = drive.motor_values(p, "k_t") / np.asarray(k_t_rep)
    tau_S = drive.spring_torques_from_motor(
        p, scale * log[["tau_m1", "tau_m2"]].to_numpy(), d.x_dot, d.x_ddot
    )
    k = np.asarray(p.drive.k_S)
    r = p.drive.r_p1
    est = np.stack(
        [k[0] * tau_S[:, 0] / (r * (k[0] + k[2])), k[1] * tau_S[:, 1] / (r * (k[1] + k[3]))], -1
    )
    ref = np.stack([k[0] * log["n_SA"].to_numpy(), k[1] * log["n_SB"].to_numpy()], -1)
    true = np.stack(
        [k_true[0] * log["true_n_SA"].to_numpy(), k_true[1] * log["true_n_SB"].to_numpy()], -1
    )
    g2 = good[:, None]
    return SpringSeries(
        est,
        ref,
        true,
        np.where(g2, np.abs(est - ref), np.nan),
        np.where(g2, np.abs(est - true), np.nan),
    )


class ForceSeries(NamedTuple):
    """Tangential ``F_Tr`` and ``F_Cn`` per sample [N] and the errors (NaN on flagged rows)."""

    F_Tr_est: np.ndarray  #: (N, 3) drive model, at the smoothed estimated pose
    F_Tr_ref: np.ndarray  #: (N, 3) force sensor + Pantograph dynamics
    F_Tr_true: np.ndarray  #: (N, 3)
    F_Tr_err_ref: np.ndarray  #: (N,) |F_Tr_est - F_Tr_ref|
    F_Tr_err_true: np.ndarray  #: (N,) |estimate at the true pose - F_Tr_true|
    F_Cn_est: np.ndarray  #: (N, 3) uhp's tangential contact force
    F_Cn_ref: np.ndarray  #: (N, 3) force sensor, tangential part at the estimated pose
    F_Cn_true: np.ndarray  #: (N, 3)
    F_Cn_err_ref: np.ndarray  #: (N,)
    F_Cn_err_true: np.ndarray  #: (N,)


def force_series(p: Params, log: pd.DataFrame) -> ForceSeries:
    """Tangential ``F_Tr`` and ``F_Cn`` against the reference and the truth (metrics ``F_Tr``,
    ``F_Cn``), per sample.

    ``F_Tr`` from the force sensor and the dynamics is the tangential force with
    ``J_Trᵀ F_Tr = Q + c J_Trᵀ F_Cn`` at the smoothed estimated pose.
    """
    good = _good(log)
    t = log["t"].to_numpy()
    q_est = log[["alpha", "phi1"]].to_numpy()
    d = differentiate(t, q_est, Differentiator(), valid=good)
    good = _good(log, EDGE)
    F_meas = _cols(log, "F_Cn")
    Q = dy.inverse_dynamics(p, d.x, d.x_dot, d.x_ddot)
    J = pantograph.J_Tr(p, d.x[:, 0], d.x[:, 1])
    rhs = Q + p.c * np.einsum("nij,ni->nj", J, F_meas)
    # the tangential force with these generalised components: J (JᵀJ)⁻¹ rhs = J⁺ᵀ rhs
    F_ref = np.einsum("nji,nj->ni", pantograph.J_Tr_pinv(p, d.x[:, 0], d.x[:, 1]), rhs)
    F_Tr = _cols(log, "F_Tr")
    F_est = _tangential(p, d.x, F_Tr)
    q_true = log[["true_alpha", "true_phi1"]].to_numpy()
    F_true = _tangential(p, q_true, _cols(log, "true_F_Tr"))
    F_est_t = _tangential(p, q_true, F_Tr)
    Fc_est = _cols(log, "F_Cn_est")
    Fc_true = _tangential(p, q_true, _cols(log, "true_F_Cn"))
    Fc_ref = _tangential(p, q_est, F_meas)

    def err(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _masked(np.linalg.norm(a - b, axis=1), good)

    return ForceSeries(
        F_est, F_ref, F_true, err(F_est, F_ref), err(F_est_t, F_true),
        Fc_est, Fc_ref, Fc_true, err(Fc_est, Fc_ref), err(Fc_est, Fc_true),
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# metrics and experiments


def _stats(err: np.ndarray) -> tuple[float, float]:
    err = err[np.isfinite(err)]
    return (float(err.mean()), float(err.max())) if err.size else (math.nan, math.nan)


def metrics(
    p: Params,
    name: ExperimentName,
    log: pd.DataFrame,
    k_true: np.ndarray,
    k_t_reported: float | tuple[float, float] | None = None,
) -> dict:
    """The paper's figures for one experiment, against the reference sensors and the truth.

    ``log`` is the experiment's log (sensors, estimates with the nominal parameters ``p``,
    ``true_*`` columns); ``k_true`` the truth robot's spring constants; ``k_t_reported`` the
    torque constant the drive reports ``tau_m`` with (see :func:`spring_series`).  Returns
    ``{"<quantity>.<stat>": {"reference": value, "truth": value}}`` in SI units for the
    quantities of :data:`PAPER` and the contact force ``F_Cn`` (tangential part), which the
    paper does not report; statistics over the rows with valid kinematics, and for the
    differentiated quantities (``F_S``, ``F_Tr``, ``F_Cn``) at least :data:`EDGE` from the
    log's ends.
    """
    out: dict[str, dict[str, float]] = {}

    def put(key: str, ref: np.ndarray, tru: np.ndarray) -> None:
        (rm, rx), (tm, tx) = _stats(np.ravel(ref)), _stats(np.ravel(tru))
        out[f"{key}.mean"] = {"reference": rm, "truth": tm}
        out[f"{key}.max"] = {"reference": rx, "truth": tx}

    if name in ("kinematics", "whole", "pantograph"):
        s = position_series(p, log)
        put("P_Cn", s.err_ref, s.err_true)
    if name in ("pantograph", "whole"):
        f = force_series(p, log)
        put("F_Tr", f.F_Tr_err_ref, f.F_Tr_err_true)
        put("F_Cn", f.F_Cn_err_ref, f.F_Cn_err_true)
    if name == "drive":
        d = spring_series(p, log, np.asarray(k_true, dtype=float), k_t_reported)
        put("F_S", d.err_ref, d.err_true)
    return out


@dataclass(frozen=True)
class ExperimentResult:
    """One experiment: its log (sensors, estimates and ``true_*`` columns), metrics, and the
    truth robot's parameters."""

    name: str
    log: pd.DataFrame
    metrics: dict
    truth: Params | None = None
    #: torque constant(s) the logged ``tau_m`` is reported with [N·m/A]
    k_t_reported: float | tuple[float, float] | None = None


def experiment_log(
    name: ExperimentName,
    truth_robot: TruthRobot,
    sensor_config: SensorConfig,
    *,
    seed: int = 0,
    duration: float = DURATION,
) -> pd.DataFrame:
    """The twin's log of experiment ``name`` on ``truth_robot`` (sensors and ``true_*``).

    ``seed`` seeds the tremor and the sensor noise (:func:`uhp.twin.logs.simulate_log`);
    ``duration`` is the logged duration [s].
    """
    return simulate_log(name, truth_robot, sensor_config, seed=seed, duration=duration)


def estimate_experiment(
    name: ExperimentName, p: Params, log: pd.DataFrame, truth_robot: TruthRobot
) -> ExperimentResult:
    """Estimate experiment ``name``'s log (:func:`experiment_log`) with ``p`` and score it."""
    true_cols = [c for c in log.columns if c.startswith("true_")]
    est, _ = estimate_log(p, log.drop(columns=true_cols))
    full = pd.concat([est, log[true_cols]], axis=1)
    k_true = np.asarray(truth_robot.params.drive.k_S)
    m = metrics(p, name, full, k_true, truth_robot.k_t_nominal)
    return ExperimentResult(name, full, m, truth_robot.params, truth_robot.k_t_nominal)


def run_experiment(
    name: ExperimentName,
    p: Params,
    truth_robot: TruthRobot,
    sensor_config: SensorConfig,
    *,
    seed: int = 0,
    duration: float = DURATION,
) -> ExperimentResult:
    """Run experiment ``name`` on ``truth_robot`` and estimate with ``p``.

    Parameters
    ----------
    name : {"kinematics", "drive", "pantograph", "whole"}
    p : Params
        The parameter set the estimators use.
    truth_robot : TruthRobot
        The robot simulated (:func:`uhp.twin.truth.truth_params`).
    sensor_config : SensorConfig
        Its sensors (e.g. :data:`uhp.model.sensors.SPEC_SENSORS`).
    seed : int
        Seed of the tremor and the sensor noise (:func:`uhp.twin.logs.simulate_log`).
    duration : float
        Logged duration [s].

    Returns
    -------
    ExperimentResult
        The log with the estimates and the ``true_*`` columns, and :func:`metrics`.
    """
    log = experiment_log(name, truth_robot, sensor_config, seed=seed, duration=duration)
    return estimate_experiment(name, p, log, truth_robot)


# ---------------------------------------------------------------------------------------------
# tables and files


def validation_table(
    results: Mapping[str, ExperimentResult],
    nominal: Mapping[str, ExperimentResult] | None = None,
) -> pd.DataFrame:
    """One row per paper result (and the contact-force rows): the paper's figure, uhp's
    against the reference sensor (the paper's protocol) and against the truth, and pass/fail.

    Columns: ``experiment``, ``quantity``, ``unit``, ``paper``, ``uhp_reference``,
    ``uhp_truth``, ``beats_paper`` (``uhp_reference < paper``; None where there is no target),
    values in display units (mm for positions, N for forces).  With ``nominal`` (the same
    experiments estimated with the nominal set, beside identified ``results``), also
    ``nominal_reference``, ``nominal_truth`` and ``nominal_beats_paper``.
    """
    rows = []
    for key, (what, target, unit) in {**PAPER, **EXTRA}.items():
        name, metric = key.split(".", 1)
        if name not in results:
            continue
        scale, shown = (1e3, "mm") if unit == "m" else (1.0, unit)
        paper = target * scale
        row = {"experiment": name, "quantity": what, "unit": shown, "paper": paper}
        for prefix, res in (("uhp", results), ("nominal", nominal)):
            if res is None:
                continue
            m = res[name].metrics[metric]
            ref, tru = m["reference"] * scale, m["truth"] * scale
            ok = bool(ref < paper) if np.isfinite(paper) else None
            beats = "beats_paper" if prefix == "uhp" else "nominal_beats_paper"
            row |= {f"{prefix}_reference": ref, f"{prefix}_truth": tru, beats: ok}
        rows.append(row)
    return pd.DataFrame(rows)


def _verdict(ok: object) -> str:
    return "–" if ok is None else ("yes" if ok else "**no**")


def table_markdown(table: pd.DataFrame) -> str:
    """The validation table as Markdown (figures to three significant digits); with the
    nominal columns of :func:`validation_table`, both sets side by side."""
    both = "nominal_reference" in table.columns
    if both:
        head = (
            "| experiment | quantity | paper | identified: vs reference / vs truth | beats paper "
            "| nominal: vs reference / vs truth | beats paper |"
        )
    else:
        head = (
            "| experiment | quantity | paper | uhp vs reference sensor | uhp vs truth "
            "| beats paper |"
        )
    lines = [head, "|---|---|---|---|---|" + ("---|---|" if both else "---|")]
    for r in table.itertuples():
        u = r.unit
        paper = "–" if not np.isfinite(r.paper) else f"{r.paper:.3g} {u}"
        if both:
            cells = (
                f"{r.uhp_reference:.3g} / {r.uhp_truth:.3g} {u} | {_verdict(r.beats_paper)} | "
                f"{r.nominal_reference:.3g} / {r.nominal_truth:.3g} {u} | "
                f"{_verdict(r.nominal_beats_paper)}"
            )
        else:
            cells = f"{r.uhp_reference:.3g} {u} | {r.uhp_truth:.3g} {u} | {_verdict(r.beats_paper)}"
        lines.append(f"| {r.experiment} | {r.quantity} | {paper} | {cells} |")
    return "\n".join(lines)


def run_all(
    p: Params,
    truth_seed: int | None = 0,
    *,
    truth_base: Params | None = None,
    sensor_config: SensorConfig | None = None,
    duration: float = DURATION,
    progress: Callable[[int, int, str], object] | None = None,
    tolerances: Tolerances = SPEC_TOLERANCES,
    robot: TruthRobot | None = None,
) -> dict[str, ExperimentResult]:
    """All four experiments, estimated with ``p``, on the truth robot of ``truth_seed``.

    The truth robot is ``truth_base`` (default ``p``) with the seeded ``tolerances`` (default
    spec §6; ``truth_seed`` None: no tolerances), or ``robot`` if given (then ``truth_seed``
    only seeds the tremor and the sensors).  To judge identified parameters, estimate with
    them and keep the truth robot of the set they were identified from:
    ``run_all(p_identified, seed, truth_base=p_nominal)`` (:func:`run_all_sets` estimates
    several sets on the same logs; :mod:`uhp.experiments.protocol` runs the paper's protocol).
    ``sensor_config`` defaults to the spec §6 sensors; ``progress(i, n, name)`` is called
    before each experiment and once at the end (``i == n``).  Also ``uhp.run_validation``.

    Returns
    -------
    dict of str to ExperimentResult
        Keyed by experiment name, in the order of :data:`uhp.twin.scenarios.EXPERIMENTS`.
    """
    if robot is None:
        robot = truth_params(p if truth_base is None else truth_base, truth_seed, tolerances)
    sets = run_all_sets(
        {"p": p}, robot, truth_seed, sensor_config=sensor_config, duration=duration,
        progress=progress,
    )  # fmt: skip
    return sets["p"]


def run_all_sets(
    sets: Mapping[str, Params],
    robot: TruthRobot,
    truth_seed: int | None = 0,
    *,
    sensor_config: SensorConfig | None = None,
    duration: float = DURATION,
    progress: Callable[[int, int, str], object] | None = None,
) -> dict[str, dict[str, ExperimentResult]]:
    """The four experiments on ``robot``, each log simulated once and estimated with every
    parameter set of ``sets`` (e.g. identified and nominal): ``{set name: {experiment:
    result}}``.  ``truth_seed`` seeds the tremor and the sensors; the rest as :func:`run_all`.
    """
    cfg = SPEC_SENSORS if sensor_config is None else sensor_config
    seed = 0 if truth_seed is None else int(truth_seed)
    out: dict[str, dict[str, ExperimentResult]] = {key: {} for key in sets}
    for i, name in enumerate(EXPERIMENTS):
        if progress is not None:
            progress(i, len(EXPERIMENTS), name)
        log = experiment_log(name, robot, cfg, seed=seed, duration=duration)
        for key, p in sets.items():
            out[key][name] = estimate_experiment(name, p, log, robot)
    if progress is not None:
        progress(len(EXPERIMENTS), len(EXPERIMENTS), "done")
    return out


def write_validation(
    results: Mapping[str, ExperimentResult],
    out_dir: str | Path,
    nominal: Mapping[str, ExperimentResult] | None = None,
) -> tuple[pd.DataFrame, dict[str, object]]:
    """Write the validation table (Markdown, CSV) and the logs (Parquet) to ``out_dir``.

    The report (figures and HTML) is :func:`uhp.experiments.validation_report.write_report` of the
    same results and table, which draws on this module (``uhp validate`` writes both).

    Parameters
    ----------
    results : mapping of str to ExperimentResult
        From :func:`run_all` or :func:`run_experiment`.
    out_dir : str or Path
        Created if needed; existing files of the same names are replaced.
    nominal : mapping of str to ExperimentResult, optional
        The same logs estimated with the nominal set (the table's nominal columns; the logs
        written are those of ``results``).

    Returns
    -------
    table : DataFrame
        :func:`validation_table` of ``results`` (and ``nominal``).
    paths : dict
        ``table_md``, ``table_csv`` (Path) and ``logs`` (dict of experiment name to Path).
    """
    out = Path(out_dir)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    table = validation_table(results, nominal)
    md = out / "table.md"
    md.write_text(table_markdown(table) + "\n", encoding="utf-8")
    csv = out / "table.csv"
    table.to_csv(csv, index=False)
    logs = {}
    for name, r in results.items():
        logs[name] = out / "logs" / f"{name}.parquet"
        write_log(r.log, logs[name])
    return table, {"table_md": md, "table_csv": csv, "logs": logs}
