"""The interaction-control exercises of CONTROL.md §5 on the twin, and their metrics.

Each exercise runs one law of :mod:`uhp.control` with one feedback source on a truth robot
(:func:`uhp.twin.truth.truth_params`) with the spec's sensors in the loop, a user of CONTROL.md
§4, a 3 s pre-roll and a 20 s logged window; its metrics are computed against the twin's true
signals, tangentially (CONTROL.md §0).  :func:`run_all` runs every exercise and feedback and
returns the rows of ``table.csv`` (``exercise, law, feedback, fault, metric, value, unit``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
from scipy.signal import butter, filtfilt

from ..control import (
    EXERCISES,
    FAULTS,
    FEEDBACKS,
    Admittance,
    AssistAsNeeded,
    ForceLoop,
    Impedance,
    InteractionController,
    Mode,
    PathReference,
    Transparency,
)
from ..control.describing import LoopNoise, estimate_noise
from ..model.params import Params
from ..model.sensors import SPEC_SENSORS, SensorConfig
from ..twin.physics import TRUTH_COLUMNS
from ..twin.scenarios import PREROLL
from ..twin.sensors import LOG_COLUMNS, loop_sensors
from ..twin.simulator import Fault as TorqueFault
from ..twin.simulator import SimResult, simulate
from ..twin.truth import TruthRobot
from ..twin.users import (
    UserModel,
    drifting_user,
    leading_user,
    passive_user,
    rigid_contact_user,
)
from .report_page import markdown_table

__all__ = [
    "DT",
    "EXERCISES",
    "FAULTS",
    "ExerciseRun",
    "Fault",
    "loop_noise",
    "run_all",
    "run_exercise",
    "run_fault",
    "stability_sweep",
]

DT = 1e-3  #: [s] control period
DURATION = 20.0  #: [s] logged window of an exercise (CONTROL.md §5)
TUNNEL = 0.010  #: [m] the assist tunnel's radius
FIT_CUTOFF = 2.0  #: [Hz] low-pass of the admittance exercise's fit (below its position loop)


@dataclass
class ExerciseRun:
    """One run: what it was, its metrics, and the log (truth, readings, controller)."""

    exercise: str
    law: str
    feedback: str
    fault: str
    metrics: list[tuple[str, float, str]]
    log: pd.DataFrame = field(repr=False)
    notes: list[str] = field(default_factory=list)
    sweep: list[tuple[float, float, bool]] = field(default_factory=list)  #: coupled stability

    def rows(self) -> list[dict[str, object]]:
        """The run's rows of ``table.csv``."""
        head = dict(exercise=self.exercise, law=self.law, feedback=self.feedback, fault=self.fault)
        return [dict(head, metric=m, value=v, unit=u) for m, v, u in self.metrics]


# ---------------------------------------------------------------------------------------------
# the loop


@dataclass(frozen=True)
class Fault:
    """A fault injected at ``t`` [s] (CONTROL.md §3): ``nan-pot`` (NaN ``n_SA`` for
    ``duration``; one sample by default), ``stuck-pot`` (``n_SA`` frozen for ``duration``),
    ``encoder-jump`` (``q_m1`` steps by ``size`` rad and stays), ``push-60N`` (60 N more from
    the user, ramped in over 0.2 s and held 0.5 s, along ``+x``)."""

    kind: str
    t: float = 1.0
    duration: float = DT
    size: float = 0.2


class _Injector:
    """Wraps a controller: corrupts its readings as a fault would (the twin's sensors are
    untouched, so the log keeps the true readings)."""

    def __init__(self, ctrl: InteractionController, fault: Fault | None) -> None:
        self.ctrl, self.fault = ctrl, fault
        self.wants_truth = ctrl.wants_truth
        self._frozen = math.nan

    def reset(self, p: Params) -> None:
        self.ctrl.reset(p)

    def step(self, t: float, r: dict, truth: dict | None = None):
        f = self.fault
        if f is not None and t >= f.t - 1e-9:
            on = t < f.t + f.duration - 1e-9
            if f.kind == "nan-pot" and on:
                r["n_SA"] = math.nan
            elif f.kind == "stuck-pot" and on:
                self._frozen = r["n_SA"] if math.isnan(self._frozen) else self._frozen
                r["n_SA"] = self._frozen
            elif f.kind == "encoder-jump":
                r["q_m1"] += f.size
        return self.ctrl.step(t, r, truth) if self.wants_truth else self.ctrl.step(t, r)


def _with_push(user: UserModel, fault: Fault | None) -> Callable:
    if fault is None or fault.kind != "push-60N":
        return user.signals

    def signals(t: np.ndarray):
        P, V, F = user.signals(t)
        s = np.clip((t - fault.t) / 0.2, 0.0, 1.0)
        s = np.where(t > fault.t + 0.7, np.clip(1.0 - (t - fault.t - 0.7) / 0.2, 0, 1), s)
        F = F.copy()
        F[:, 0] += 60.0 * s
        return P, V, F

    return signals


def simulate_control(
    robot: TruthRobot,
    ctrl: InteractionController,
    user: UserModel,
    n: int,
    *,
    t0: float,
    seed: int = 0,
    sensors: SensorConfig = SPEC_SENSORS,
    fault: Fault | None = None,
) -> tuple[SimResult, pd.DataFrame]:
    """Run ``ctrl`` on the truth robot with ``user`` for ``n`` periods from ``t0`` [s]; the
    result and the log (``true_*`` signals, readings, the controller's internal signals)."""
    rng = np.random.default_rng(seed)
    n_pre = min(max(round(-t0 / DT), 0), n)
    S = loop_sensors(sensors, rng, n, n_pre, robot)
    res = simulate(
        robot.params, np.zeros(8), n, dt=DT, controller=_Injector(ctrl, fault), user=user.arm,
        user_signals=_with_push(user, fault), sensors=S, t0=t0,
        joint_damping=robot.joint_damping,
    )  # fmt: skip
    cols = {name: res.readings[:, i] for i, name in enumerate(LOG_COLUMNS)}
    cols.update({f"true_{k}": res.truth[:, i] for i, k in enumerate(TRUTH_COLUMNS) if k != "t"})
    cols.update({f"true_tau_m{j + 1}": res.tau_m[:, j] for j in range(2)})
    cols.update({f"ctrl_{k}": v for k, v in ctrl.log().items() if k != "t"})
    return res, pd.DataFrame(cols)


# ---------------------------------------------------------------------------------------------
# signals of a run


def _true(res: SimResult, name: str) -> np.ndarray:
    return np.stack([res.true(f"{name}_{a}") for a in "xyz"], 1)


def _radial(p_true: Params, P: np.ndarray) -> np.ndarray:
    d = P - np.array([0.0, 0.0, p_true.pantograph.l3])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _tang(v: np.ndarray, e: np.ndarray) -> np.ndarray:
    return v - np.sum(v * e, 1, keepdims=True) * e


def _felt(res: SimResult, robot: TruthRobot) -> np.ndarray:
    """The true tangential force of the robot on the user ``F_h = -F_Cn`` (N, 3) [N]."""
    P = _true(res, "P_Cn")
    return _tang(-_true(res, "F_Cn"), _radial(robot.params, P))


def _ctrl(log: pd.DataFrame, name: str) -> np.ndarray:
    return np.stack([log[f"ctrl_{name}_{a}"].to_numpy() for a in "xyz"], 1)


def path_reference(p: Params, n: int, t0: float, seed: int = 0) -> PathReference:
    """The guidance path: the leading user's intended path without tremor, ramped in from the
    rest point over the pre-roll (``-t0``), on the handle's sphere (CONTROL.md §0, §4)."""
    t = t0 + DT * np.arange(n)
    P, V, _ = leading_user(p, seed, preroll=max(-t0, 0.0)).signals(t)
    return PathReference(t0, DT, P, V)


def _norms(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=1)


def _fit(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.linalg.lstsq(X, y, rcond=None)[0]


# ---------------------------------------------------------------------------------------------
# the exercises


def _grid(duration: float, preroll: float) -> tuple[int, float]:
    return round((preroll + duration) / DT), -preroll


def _make(p: Params, law, feedback: str, closed: bool = True) -> InteractionController:
    return InteractionController(p, law, feedback=feedback,
                                 force_loop=ForceLoop() if closed else None)  # fmt: skip


def _window(res: SimResult) -> np.ndarray:
    return res.t >= -1e-9


def guidance(p, robot, feedback, *, closed=True, duration=DURATION, preroll=PREROLL, seed=0):
    """Impedance guidance of the passive user along the path (CONTROL.md §5 ``guidance``)."""
    n, t0 = _grid(duration, preroll)
    ref = path_reference(p, n, t0, seed)
    law = Impedance(ref)
    ctrl = _make(p, law, feedback, closed)
    res, log = simulate_control(robot, ctrl, passive_user(robot.params), n, t0=t0, seed=seed)
    k = _window(res)
    P = _true(res, "P_Cn")
    e = _radial(robot.params, P)
    dev, dev_rate = _tang(ref.P - P, e)[k], _tang(ref.V - _true(res, "P_Cn_dot"), e)[k]
    F, F_des = _felt(res, robot)[k], _ctrl(log, "F_h_des")[k]
    pos, ferr = 1e3 * _norms(dev), _norms(F - F_des)
    KB = _fit(np.column_stack([dev.ravel(), dev_rate.ravel()]), F.ravel())
    metrics = [
        ("position_error_mean", float(np.mean(pos)), "mm"),
        ("position_error_max", float(np.max(pos)), "mm"),
        ("force_error_mean", float(np.mean(ferr)), "N"),
        ("force_error_max", float(np.max(ferr)), "N"),
        ("stiffness_error", float(100.0 * (KB[0] - law.K_v) / law.K_v), "%"),
        # the larger drum's: the estimate's noise makes it chatter (docs/control.md §4)
        ("drum_torque_rms", float(np.max(np.sqrt(np.mean(res.tau_m[k] ** 2, axis=0)))), "N m"),
    ]
    for j, a in enumerate("xyz"):
        log[f"ref_P_Cn_{a}"] = ref.P[:, j]
    name = "impedance" if closed else "impedance-open"
    return ExerciseRun("guidance", name, feedback, "", metrics, log)


def transparency(p, robot, feedback, *, duration=DURATION, preroll=PREROLL, seed=0):
    """Zero-force control with the leading user (CONTROL.md §5 ``transparency``)."""
    n, t0 = _grid(duration, preroll)
    ctrl = _make(p, Transparency(), feedback)
    res, log = simulate_control(robot, ctrl, leading_user(robot.params, seed), n, t0=t0,
                                seed=seed)  # fmt: skip
    f = _norms(_felt(res, robot)[_window(res)])
    metrics = [("felt_force_rms", float(np.sqrt(np.mean(f**2))), "N"),
               ("felt_force_max", float(np.max(f)), "N")]  # fmt: skip
    return ExerciseRun("transparency", "transparency", feedback, "", metrics, log)


def admittance(p, robot, feedback, *, duration=DURATION, preroll=PREROLL, seed=0):
    """The virtual mass-damper led by the user (CONTROL.md §5 ``admittance``): the mass and
    damping fitted from the true force on the handle and the true motion (below
    :data:`FIT_CUTOFF`)."""
    n, t0 = _grid(duration, preroll)
    law = Admittance(np.array([0.0, 0.0, p.pantograph.l3]), p.L_C, dt=DT)
    ctrl = _make(p, law, feedback, closed=False)
    res, log = simulate_control(robot, ctrl, leading_user(robot.params, seed), n, t0=t0,
                                seed=seed)  # fmt: skip
    k = _window(res)
    P = _true(res, "P_Cn")
    e = _radial(robot.params, P)
    V = _tang(_true(res, "P_Cn_dot"), e)
    A = np.gradient(V, DT, axis=0)
    F_user = _tang(_true(res, "F_Cn"), e)
    # fitted below the position loop's bandwidth (about 3 Hz with K_p = 1000 N/m on the arm and
    # the bar), where the admittance is what the user feels: zero-phase low-pass at 2 Hz
    b, a = butter(4, FIT_CUTOFF * 2 * DT)
    # a position-dependent force error (a centring stiffness: the pretension's, gravity's)
    # would pass for mass on the circle (a = -ω² x); the figure-eight's two frequencies tell
    # them apart, so the fit has a stiffness and an offset too
    X = _tang(P - P[k][0], e)
    V, A, F_user, X = (filtfilt(b, a, x, axis=0)[k] for x in (V, A, F_user, X))
    ones = np.tile(np.eye(3), (A.shape[0], 1))
    MB = _fit(np.column_stack([A.ravel(), V.ravel(), X.ravel(), ones]), F_user.ravel())
    f = _norms(_felt(res, robot)[k])
    metrics = [
        ("mass_error", float(100.0 * (MB[0] - law.M_v) / law.M_v), "%"),
        ("damping_error", float(100.0 * (MB[1] - law.B_v) / law.B_v), "%"),
        ("felt_force_rms", float(np.sqrt(np.mean(f**2))), "N"),
        ("apparent_stiffness", float(MB[2]), "N/m"),
    ]
    return ExerciseRun("admittance", "admittance", feedback, "", metrics, log)


def assist(p, robot, feedback, *, duration=DURATION, preroll=PREROLL, seed=0):
    """Assist-as-needed with the drifting user (CONTROL.md §5 ``assist``)."""
    n, t0 = _grid(duration, preroll)
    law = AssistAsNeeded(path_reference(p, n, t0, seed), radius=TUNNEL)
    ctrl = _make(p, law, feedback)
    res, log = simulate_control(robot, ctrl, drifting_user(robot.params, seed), n, t0=t0,
                                seed=seed)  # fmt: skip
    k = np.flatnonzero(_window(res))
    P = _true(res, "P_Cn")
    d = np.array([law.nearest(float(res.t[i]), P[i])[0] for i in k])
    inside = d <= TUNNEL
    f = _norms(_felt(res, robot)[k][inside])
    rms = float(np.sqrt(np.mean(f**2))) if f.size else math.nan
    metrics = [("time_outside_tunnel", float(np.count_nonzero(~inside) * DT), "s"),
               ("felt_force_rms", rms, "N")]  # fmt: skip
    return ExerciseRun("assist", "assist", feedback, "", metrics, log)


# ---------------------------------------------------------------------------------------------
# coupled stability: a force pulse on the rigid contact, K_v swept

PULSE = (5.0, 0.050, 2.0)  #: [N], [s], [s]: the tangential pulse's size, length and time
STABLE_P2P = 0.5e-3  #: [m] peak-to-peak handle motion in the last 5 s of a stable response
K_RANGE = (50.0, 3000.0)  #: [N/m] the sweep's range (CONTROL.md §5)


def _holding(p: Params, arm, pulse: bool) -> UserModel:
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    size, length, at = PULSE

    def signals(t: np.ndarray):
        F = np.zeros((t.size, 3))
        if pulse:
            F[:, 0] = np.where((t >= at) & (t < at + length), size, 0.0)
        return np.tile(rest, (t.size, 1)), np.zeros((t.size, 3)), F

    return UserModel("holding", arm, signals)


def pulse_response(p, robot, feedback, K_v, *, seed=0, end=8.0, pulse=True,
                   sensors=SPEC_SENSORS):  # fmt: skip
    """The response to the pulse (none if not ``pulse``) with stiffness ``K_v`` [N/m] and the
    ``sensors``: (stable, peak-to-peak [m], saturated, tripped, log)."""
    n, t0 = _grid(end, 0.5)
    ref = PathReference(t0, DT, np.tile([0.0, 0.0, p.pantograph.l3 + p.L_C], (n, 1)),
                        np.zeros((n, 3)))  # fmt: skip
    ctrl = _make(p, Impedance(ref, K_v=K_v, B_v=10.0), feedback)
    user = rigid_contact_user(robot.params)
    res, log = simulate_control(robot, ctrl, _holding(robot.params, user.arm, pulse), n, t0=t0,
                                seed=seed, sensors=sensors)  # fmt: skip
    last = res.t >= end - 5.0
    P = _true(res, "P_Cn")[last]
    p2p = float(np.max(np.ptp(P, axis=0))) if np.all(np.isfinite(P)) else math.inf
    sat = bool(np.any(res.faults[last]) or np.any(log["ctrl_force_capped"].to_numpy()[last]))
    mode = log["ctrl_safety_mode"].to_numpy()[res.t >= 0.0]
    tripped = bool(np.any(mode == int(Mode.PASSIVE)))
    return (p2p < STABLE_P2P and not sat and not tripped), p2p, sat, tripped, log


def stability_sweep(p, robot, feedback, *, seed=0, rel_tol=0.05, end=8.0, trials=None):
    """The largest stable ``K_v`` in :data:`K_RANGE` by bisection (geometric); returns
    (K_max [N/m], censored, log of the last unstable run or None).  ``trials``, a list, gets
    ``(K_v, peak-to-peak [m], stable)`` of every run."""
    trials = [] if trials is None else trials
    lo, hi = K_RANGE
    stable, p2p, *_ = pulse_response(p, robot, feedback, hi, seed=seed, end=end)
    trials.append((hi, p2p, stable))
    if stable:
        return hi, True, None
    bad_log = None
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        stable, p2p, *_, log = pulse_response(p, robot, feedback, mid, seed=seed, end=end)
        trials.append((mid, p2p, stable))
        if stable:
            lo = mid
        else:
            hi, bad_log = mid, log
    return lo, False, bad_log


def loop_noise(p: Params, feedback: str, sensors: SensorConfig = SPEC_SENSORS) -> LoopNoise:
    """The errors the linearised loop's inputs carry with ``sensors`` on ``feedback``
    (:func:`uhp.control.describing.estimate_noise`: the online estimator's position error,
    measured on it; the encoder's quantisation; the force sensor's noise on ``sensor``)."""
    counts = sensors.encoder_cpt * sensors.encoder_edges * sensors.encoder_gear
    pot_step = 2.0 * sensors.pot_range / 2**sensors.adc_bits if sensors.pot_quantise else 0.0
    enc_step = 2.0 * math.pi / counts if sensors.encoder_quantise else 0.0
    noise = estimate_noise(p, pot_std=sensors.pot_noise_std, pot_step=pot_step, enc_step=enc_step)
    eta = 0.0 if feedback == "truth" else noise.eta  # truth: the twin's own position
    n_F = sensors.force_noise_std if feedback == "sensor" else 0.0
    return replace(noise, eta=eta, n_F=n_F)


def coupled_stability(p, robot, feedback, *, seed=0):
    """CONTROL.md §5 ``coupled_stability``: the sweep on the twin, the linearised loop's
    small-signal limit, and the sweep's figure predicted without the twin (the linearised loop
    with the torque and force limits on the sweep's criterion, and where the estimate's noise
    alone would cross it: :mod:`uhp.control.describing`)."""
    from ..control.describing import predicted_limit
    from ..control.linear import linear_stability_limit

    trials: list[tuple[float, float, bool]] = []
    K, censored, log = stability_sweep(p, robot, feedback, seed=seed, trials=trials)
    K_lin, _ = linear_stability_limit(p, feedback, K_range=K_RANGE)
    K_pred, _, _, K_noise = predicted_limit(p, feedback, loop_noise(p, feedback), K_range=K_RANGE)
    run = ExerciseRun("coupled_stability", "impedance", feedback, "",
                      [("max_stable_stiffness", K, "N/m"),
                       ("linear_stable_stiffness", K_lin, "N/m"),
                       ("predicted_stable_stiffness", K_pred, "N/m"),
                       ("noise_stable_stiffness", K_noise, "N/m")],
                      log if log is not None else pd.DataFrame())  # fmt: skip
    run.sweep = trials
    if censored:
        run.notes.append(f"{feedback}: stable at the top of the range (censored = true)")
    return run


# ---------------------------------------------------------------------------------------------
# safety: the fault injections


def run_fault(p, robot, feedback, fault: Fault, *, seed=0, preroll=1.0, after=1.5):
    """One fault on the impedance law (closed force loop): the sensor faults during the
    passive user's guidance, the push against the leading arm holding the rest point (the
    passive arm would let the push carry the handle into the end stops)."""
    n, t0 = _grid(fault.t + after, preroll)
    if fault.kind == "push-60N":
        rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
        ref = PathReference(t0, DT, np.tile(rest, (n, 1)), np.zeros((n, 3)))
        user = _holding(robot.params, leading_user(robot.params).arm, False)
    else:
        ref, user = path_reference(p, n, t0, seed), passive_user(robot.params)
    ctrl = _make(p, Impedance(ref), feedback)
    res, log = simulate_control(robot, ctrl, user, n, t0=t0, seed=seed, fault=fault)
    return res, log


def fault_metrics(res: SimResult, log: pd.DataFrame, fault: Fault) -> list[tuple]:
    """``max_commanded_force`` (over the logged window), ``time_to_passive`` (from the
    injection; NaN: no trip), ``time_to_zero_torque``
    (from the injection until the torque is zero), ``slack_cable`` (periods with a slack
    cable), ``non_finite_torque`` (periods)."""
    after = res.t >= fault.t - 1e-9
    F = _ctrl(log, "F_h_cmd")
    logged = res.t >= 0.0
    fmax = float(np.nanmax(_norms(F[logged]))) if np.any(np.isfinite(F[logged])) else 0.0
    mode = log["ctrl_safety_mode"].to_numpy()
    passive = np.flatnonzero(after & (mode == int(Mode.PASSIVE)))
    ttp = float(res.t[passive[0]] - fault.t) if passive.size else math.nan
    zero = np.flatnonzero(after & (np.max(np.abs(res.tau_m), 1) == 0.0))
    not_finite = (res.faults[after] & TorqueFault.NON_FINITE_TORQUE) != 0
    ttz = float(res.t[zero[0]] - fault.t) if zero.size else math.nan
    return [
        ("max_commanded_force", fmax, "N"),
        ("time_to_passive", ttp, "s"),
        ("time_to_zero_torque", ttz, "s"),
        ("slack_cable", float(np.count_nonzero(res.true("slack")[after])), "periods"),
        ("non_finite_torque", float(np.count_nonzero(not_finite)), "periods"),
    ]


SPEC_FAULTS = {
    "nan-pot": Fault("nan-pot"),
    "stuck-pot": Fault("stuck-pot", duration=0.5),
    "encoder-jump": Fault("encoder-jump"),
    "push-60N": Fault("push-60N"),
}


def safety(p, robot, feedback, *, seed=0, faults: Iterable[str] = FAULTS):
    """CONTROL.md §5 ``safety``: each fault of :data:`SPEC_FAULTS`."""
    runs = []
    for name in faults:
        fault = SPEC_FAULTS[name]
        res, log = run_fault(p, robot, feedback, fault, seed=seed)
        runs.append(ExerciseRun("safety", "impedance", feedback, name,
                                fault_metrics(res, log, fault), log))  # fmt: skip
    return runs


# ---------------------------------------------------------------------------------------------
# all of them


def run_exercise(name: str, p: Params, robot: TruthRobot, feedback: str, *, seed: int = 0):
    """The runs of one exercise with one feedback (a list of :class:`ExerciseRun`)."""
    if name == "guidance":
        return [guidance(p, robot, feedback, seed=seed),
                guidance(p, robot, feedback, closed=False, seed=seed)]  # fmt: skip
    one = {"transparency": transparency, "admittance": admittance, "assist": assist,
           "coupled_stability": coupled_stability}  # fmt: skip
    if name in one:
        return [one[name](p, robot, feedback, seed=seed)]
    if name == "safety":
        return safety(p, robot, feedback, seed=seed)
    raise ValueError(f"unknown exercise {name!r} (expected one of {', '.join(EXERCISES)})")


def run_all(
    p: Params,
    robot: TruthRobot,
    *,
    exercises: Iterable[str] = EXERCISES,
    feedbacks: Iterable[str] = ("virtual", "sensor", "truth"),
    seed: int = 0,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[ExerciseRun]:
    """Every exercise with every feedback (:func:`run_exercise`), in that order."""
    jobs = [(e, f) for e in exercises for f in feedbacks]
    runs: list[ExerciseRun] = []
    for i, (e, f) in enumerate(jobs):
        if progress is not None:
            progress(i, len(jobs), f"{e}/{f}")
        runs.extend(run_exercise(e, p, robot, f, seed=seed))
    if progress is not None:
        progress(len(jobs), len(jobs), "")
    return runs


def table(runs: Iterable[ExerciseRun]) -> pd.DataFrame:
    """The rows of ``table.csv`` (CONTROL.md §5)."""
    rows = [r for run in runs for r in run.rows()]
    return pd.DataFrame(rows, columns=["exercise", "law", "feedback", "fault", "metric",
                                       "value", "unit"])  # fmt: skip


def comparison(tab: pd.DataFrame) -> tuple[list[str], list[list[object]]]:
    """The comparison table's header and rows: one row per exercise, law, fault and metric,
    one column per feedback (CONTROL.md §5's headline comparison); NaN where a feedback has no
    value."""
    keys = ["exercise", "law", "fault", "metric", "unit"]
    cols = [f for f in FEEDBACKS if f in set(tab["feedback"])]
    rows: list[list[object]] = []
    for key, group in tab.groupby(keys, sort=False):
        by = dict(zip(group["feedback"], group["value"], strict=True))
        rows.append([*map(str, key), *(float(by.get(c, np.nan)) for c in cols)])
    return keys + cols, rows


def table_markdown(tab: pd.DataFrame) -> str:
    """The comparison table (:func:`comparison`) in Markdown, ``n/a`` where there is no
    value."""
    return markdown_table(*comparison(tab), missing="n/a")


def write_control(runs: list[ExerciseRun], out_dir, meta: dict[str, object]) -> dict[str, object]:
    """Write ``table.csv``, ``table.md`` and the logs (``logs/*.parquet``) into ``out_dir``."""
    from pathlib import Path

    out = Path(out_dir)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    tab = table(runs)
    tab.to_csv(out / "table.csv", index=False)
    notes = [n for run in runs for n in run.notes]
    head = [f"* {k}: {v}" for k, v in meta.items()]
    md = "\n".join(["# uhp control", "", *head, "", table_markdown(tab), "",
                    *(f"* {n}" for n in notes)])  # fmt: skip
    (out / "table.md").write_text(md + "\n", encoding="utf-8")
    logs = []
    for run in runs:
        if run.log.empty:
            continue
        name = "_".join(x for x in (run.exercise, run.law, run.feedback, run.fault) if x)
        path = out / "logs" / f"{name}.parquet"
        run.log.to_parquet(path, index=False)
        logs.append(path)
    return {"table_csv": out / "table.csv", "table_md": out / "table.md", "logs": logs,
            "table": tab}  # fmt: skip


def feedforward_error(p: Params, robot: TruthRobot, res: SimResult) -> np.ndarray:
    """The handle force the controller's feedforward leaves out, from the twin's truth (N, 3)
    [N]: the robot's force on the user is ``F_h = F_h,cmd + F_err`` with

    ``c J_Trᵀ F_err = M q̈ + C q̇ + G_true - G_model - J_Trᵀ (F_Tr,true - F_Tr,model)``

    (the equation of motion, spec §3, with the set point solve of :mod:`uhp.control.sea`):
    the bar's inertia (not compensated), gravity's and the drive's model errors (pretension,
    spring rates, geometry) at the true state.  With a proportional force loop of gain ``K_f``
    on a perfect force measurement, transparency leaves ``F_err / (1 + K_f)``.
    """
    from ..model import drive
    from ..model import dynamics as dy
    from ..model import pantograph as pg

    tp = robot.params
    q = np.stack([res.true("alpha"), res.true("phi1")], 1)
    qd = np.stack([res.true("alpha_dot"), res.true("phi1_dot")], 1)
    qdd = np.gradient(qd, DT, axis=0)
    P_Tr, q_m = _true(res, "P_Tr"), np.stack([res.true("q_m1"), res.true("q_m2")], 1)
    Q = (np.einsum("nij,nj->ni", dy.mass_matrix(tp, q), qdd)
         + np.einsum("nij,nj->ni", dy.coriolis(tp, q, qd), qd)
         + dy.gravity(tp, q) - dy.gravity(p, q))  # fmt: skip
    dF = (drive.drive_state(tp, P_Tr, q_m, form="gradient").F_Tr
          - drive.drive_state(p, P_Tr, q_m, form="gradient").F_Tr)  # fmt: skip
    J = pg.J_Tr(tp, q[:, 0], q[:, 1])
    Q = Q - np.einsum("nji,nj->ni", J, dF)
    F = np.einsum(
        "nij,nj->ni", J, np.linalg.solve(np.einsum("nji,njk->nik", J, J), Q[..., None])[..., 0]
    )
    return F / tp.c
