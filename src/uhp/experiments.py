"""The paper's four validation experiments (Section 5, spec §7) on the digital twin.

Each experiment simulates the *truth* robot (nominal parameters with seeded tolerances,
:mod:`uhp.twin.truth`), logs it through the spec §6 sensors (:mod:`uhp.twin.sensors`), runs the
estimators on the sensor log with the *nominal* parameters, and measures the paper's figures
twice: against the simulated reference sensor (the paper's protocol: inclinometer, force
sensor, potentiometers) and against the truth that only the twin knows.

Scenarios (spec §7 defaults; 20 s = four 5 s periods at 1 kHz, after a 3 s unlogged pre-roll
in which every reference ramps in smoothly from the static equilibrium):

* ``kinematics``: drums follow ``q_m = 3.5 (sin, cos)(2πt/5)`` rad, nobody at the handle.
* ``drive``: Pantograph locked at ``P0``, ``q_m = 2.5 (sin(2πt/5), sin(2πt/5 + π/3))`` rad.
* ``pantograph``: drums held at 0; a firm arm (1.5 kg, 1500 N/m, 30 N·s/m) drives the handle
  round a 90 mm circle at 0.2 Hz, then a figure-eight, with 8-12 Hz tremor.
* ``whole``: drums as in ``kinematics``; the arm (1.5 kg, 400 N/m, 20 N·s/m) holds the origin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
import pandas as pd
from scipy.optimize import root

from . import drive, pantograph
from . import dynamics as dy
from .differentiator import OFFLINE_SPAN, Differentiator, differentiate
from .flags import INVALIDATING
from .io import estimate_log
from .params import Params
from .twin.simulator import Controller, User, simulate

__all__ = [
    "EDGE",
    "EXPERIMENTS",
    "EXTRA",
    "PAPER",
    "ExperimentResult",
    "ForceSeries",
    "PositionSeries",
    "Scenario",
    "SpringSeries",
    "force_series",
    "metrics",
    "position_series",
    "run_all",
    "run_experiment",
    "scenario",
    "simulate_log",
    "spring_series",
    "static_equilibrium",
    "table_markdown",
    "true_signals",
    "validation_table",
    "write_validation",
]

ExperimentName = Literal["kinematics", "drive", "pantograph", "whole"]
EXPERIMENTS: tuple[ExperimentName, ...] = ("kinematics", "drive", "pantograph", "whole")

PERIOD = 5.0  # s, the paper's sinusoids
DURATION = 20.0  # s, four periods
PREROLL = 3.0  # s, unlogged ramp-in
DT = 1e-3  # s, 1 kHz
TREMOR_AMPLITUDE = 0.25  # N per sine and axis (spec §7)
TREMOR_BAND = (8.0, 12.0)  # Hz
CIRCLE_RADIUS = 0.090  # m, the pantograph experiment's reference at P_Cn
CIRCLE_FREQUENCY = 0.2  # Hz
FIRM_ARM = User(mass=1.5, stiffness=1500.0, damping=30.0)
HOLDING_ARM = User(mass=1.5, stiffness=400.0, damping=20.0)


@dataclass(frozen=True)
class Scenario:
    """Inputs of one experiment, sampled at the control rate from the start of the pre-roll.

    Attributes
    ----------
    name : str
    t : (N,) times [s]; negative during the pre-roll, logged from 0
    q_m_ref, q_m_dot_ref : (N, 2) drum references [rad, rad/s]
    P_ref, V_ref : (N, 3) user's reference path at the handle [m, m/s]
    F_ext : (N, 3) tremor force [N]
    user : User
    pantograph_locked : bool
    """

    name: str
    t: np.ndarray
    q_m_ref: np.ndarray
    q_m_dot_ref: np.ndarray
    P_ref: np.ndarray
    V_ref: np.ndarray
    F_ext: np.ndarray
    user: User = field(default_factory=User)
    pantograph_locked: bool = False
    controller: Controller = field(default_factory=Controller)


def _ramp(t: np.ndarray, preroll: float) -> tuple[np.ndarray, np.ndarray]:
    """Smoothstep from 0 at ``-preroll`` to 1 at 0, and its derivative."""
    s = np.clip((t + preroll) / preroll, 0.0, 1.0)
    return s * s * (3 - 2 * s), np.where((s > 0) & (s < 1), 6 * s * (1 - s) / preroll, 0.0)


def _sines(t: np.ndarray, amps: tuple[float, float], phase: tuple[float, float]):
    w = 2 * np.pi / PERIOD
    q = np.stack([amps[0] * np.sin(w * t + phase[0]), amps[1] * np.sin(w * t + phase[1])], -1)
    qd = np.stack(
        [amps[0] * w * np.cos(w * t + phase[0]), amps[1] * w * np.cos(w * t + phase[1])], -1
    )
    return q, qd


def _reference_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal offset of the pantograph experiment's path: circle (0-10 s), figure-eight."""
    w = 2 * np.pi * CIRCLE_FREQUENCY
    R = CIRCLE_RADIUS
    circle = t < 10.0
    P = np.where(
        circle[:, None],
        np.stack([R * np.cos(w * t), R * np.sin(w * t)], -1),
        np.stack([R * np.cos(w * t), 0.5 * R * np.sin(2 * w * t)], -1),
    )
    V = np.where(
        circle[:, None],
        np.stack([-R * w * np.sin(w * t), R * w * np.cos(w * t)], -1),
        np.stack([-R * w * np.sin(w * t), R * w * np.cos(2 * w * t)], -1),
    )
    return P, V


def _tremor(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Two sines of 0.25 N per axis at seeded frequencies in 8-12 Hz and seeded phases."""
    f = rng.uniform(*TREMOR_BAND, size=(3, 2))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 2))
    return TREMOR_AMPLITUDE * np.sum(np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]), -1)


def scenario(
    name: ExperimentName,
    p: Params,
    *,
    duration: float = DURATION,
    preroll: float = PREROLL,
    dt: float = DT,
    seed: int = 0,
) -> Scenario:
    """The inputs of experiment ``name`` (module docstring), from ``-preroll`` to ``duration``."""
    n = round((duration + preroll) / dt)
    t = -preroll + dt * np.arange(n)
    r, rd = _ramp(t, preroll)
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    zeros2, zeros3 = np.zeros((n, 2)), np.zeros((n, 3))
    P_ref = np.broadcast_to(rest, (n, 3)).copy()
    V_ref = zeros3.copy()
    F_ext = zeros3.copy()
    user = User()
    locked = False
    rng = np.random.default_rng(seed)
    if name in ("kinematics", "whole"):
        q, qd = _sines(t, (3.5, 3.5), (0.0, np.pi / 2))
    elif name == "drive":
        q, qd = _sines(t, (2.5, 2.5), (0.0, np.pi / 3))
        locked = True
    elif name == "pantograph":
        q, qd = zeros2, zeros2
    else:
        raise ValueError(f"unknown experiment {name!r} (expected one of {EXPERIMENTS})")
    q_ref = r[:, None] * q
    q_dot_ref = r[:, None] * qd + rd[:, None] * q
    if name == "pantograph":
        off, voff = _reference_path(t)
        P_ref[:, :2] += r[:, None] * off
        V_ref[:, :2] = r[:, None] * voff + rd[:, None] * off
        user = FIRM_ARM
    if name == "whole":
        user = HOLDING_ARM
    if name in ("pantograph", "whole"):
        F_ext = r[:, None] * _tremor(t, rng)
    return Scenario(name, t, q_ref, q_dot_ref, P_ref, V_ref, F_ext, user, locked)


def static_equilibrium(p: Params, user: User | None = None) -> np.ndarray:
    """Pantograph pose ``(alpha, phi1)`` at rest on the springs with the drums at 0 [rad].

    Gravity against the gradient-form spring force (with ``d1 != 0`` the rest pose ``P0`` is
    not an equilibrium, spec §3), the user's arm at its reference (no force at ``P_Cn`` = rest).
    """
    q_m = np.zeros(2)
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    user = user or User()

    def residual(q: np.ndarray) -> np.ndarray:
        P = pantograph.P_Tr_from_angles(p, q[0], q[1])
        F = drive.drive_state(p, P, q_m, form="gradient").F_Tr
        F_Cn = user.stiffness * (rest - pantograph.contact_from_transmission(p, P))
        return dy.generalised_force(p, q, F, F_Cn) - dy.gravity(p, q)

    sol = root(residual, np.zeros(2), tol=1e-13)
    if np.max(np.abs(residual(sol.x))) > 1e-9:  # N m; hybr may stop short of tol at rounding
        raise RuntimeError(f"no static equilibrium of the Pantograph: {sol.message}")
    return sol.x


def true_signals(p: Params, sc: Scenario, joint_damping: float, substeps: int = 2) -> pd.DataFrame:
    """Simulate scenario ``sc`` on robot ``p`` and return the true signals from ``t = 0``.

    Columns (SI): ``t``, ``q_m1``, ``q_m2``, ``q_m1_dot``, ``q_m2_dot``, ``tau_m1``, ``tau_m2``,
    ``alpha``, ``phi1``, ``alpha_dot``, ``phi1_dot``, ``P_Tr_x/y/z``, ``P_Cn_x/y/z``,
    ``n_SA..n_SD``, ``F_Tr_x/y/z`` (gradient form, what acts on the Pantograph),
    ``F_Cn_x/y/z`` (the user's force on the handle).
    """
    x0 = np.zeros(8)
    if not sc.pantograph_locked:
        x0[:2] = static_equilibrium(p, sc.user)
    res = simulate(
        p, x0, len(sc.t), dt=float(sc.t[1] - sc.t[0]), substeps=substeps,
        q_m_ref=sc.q_m_ref, q_m_dot_ref=sc.q_m_dot_ref, controller=sc.controller, user=sc.user,
        P_ref=sc.P_ref, V_ref=sc.V_ref, F_ext=sc.F_ext, joint_damping=joint_damping,
        pantograph_locked=sc.pantograph_locked, t0=float(sc.t[0]),
    )  # fmt: skip
    keep = sc.t >= -1e-12
    x = res.x[keep]
    q, qm = x[:, 0:2], x[:, 4:6]
    P = pantograph.P_Tr_from_angles(p, q[:, 0], q[:, 1])
    st = drive.drive_state(p, P, qm, form="gradient")
    out = {"t": np.round(res.t[keep], 12) + 0.0}  # (+ 0.0: no "-0.0" at the start)
    out.update(q_m1=qm[:, 0], q_m2=qm[:, 1], q_m1_dot=x[:, 6], q_m2_dot=x[:, 7])
    out.update(tau_m1=res.tau_m[keep, 0], tau_m2=res.tau_m[keep, 1])
    out.update(alpha=q[:, 0], phi1=q[:, 1], alpha_dot=x[:, 2], phi1_dot=x[:, 3])
    C = pantograph.contact_from_transmission(p, P)
    for name, arr in (("P_Tr", P), ("P_Cn", C), ("F_Tr", st.F_Tr), ("F_Cn", res.F_Cn[keep])):
        for j, a in enumerate("xyz"):
            out[f"{name}_{a}"] = arr[:, j]
    for j, s in enumerate("ABCD"):
        out[f"n_S{s}"] = st.n_S[:, j]
    return pd.DataFrame(out)


# ---------------------------------------------------------------------------------------------
# metrics

#: The paper's published figures (Section 5) and what they are measured on.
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
    p: Params, log: pd.DataFrame, k_true: np.ndarray, k_t_reported: float | None = None
) -> SpringSeries:
    """Upper-spring forces from the motor torque against ``k n``, per sample (metric ``F_S``).

    Eq 19 and the torque map at ``P_Tr = P0`` (``n_C = -n_A``):
    ``F_SA = k_A tau_S1 / (r (k_A + k_C))``; ``k_true`` (4,) are the spring constants that
    make the truth [N/m].  The logged torque is what the drive reports with its torque constant
    ``k_t_reported`` (default: ``p``'s); with ``p.motor.k_t`` the motor's own (identified)
    constant, the drum torque is ``tau_m p.motor.k_t / k_t_reported``.
    """
    good = _good(log)
    t = log["t"].to_numpy()
    d = differentiate(t, log[["q_m1", "q_m2"]].to_numpy(), Differentiator(), valid=good)
    good = _good(log, EDGE)
    scale = 1.0 if k_t_reported is None else p.motor.k_t / k_t_reported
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
    JtJ_inv = np.linalg.inv(np.swapaxes(J, 1, 2) @ J)
    rhs = Q + p.c * np.einsum("nij,ni->nj", J, F_meas)
    F_ref = np.einsum("nij,njk,nk->ni", J, JtJ_inv, rhs)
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


def _stats(err: np.ndarray) -> tuple[float, float]:
    err = err[np.isfinite(err)]
    return (float(err.mean()), float(err.max())) if err.size else (math.nan, math.nan)


def metrics(
    p: Params,
    name: ExperimentName,
    log: pd.DataFrame,
    k_true: np.ndarray,
    k_t_reported: float | None = None,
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
    k_t_reported: float | None = None  #: torque constant the logged ``tau_m`` is reported with


def simulate_log(
    name: ExperimentName | Scenario,
    truth_robot,
    sensor_config,
    *,
    seed: int = 0,
    duration: float = DURATION,
    noise_seed: int | None = None,
) -> pd.DataFrame:
    """The sensor log of experiment ``name`` on ``truth_robot`` (spec §8 columns) with the
    true signals in ``true_*`` columns; no estimates (see :func:`run_experiment`).

    ``name`` may also be a :class:`Scenario` of one's own (e.g. an identification
    excitation); ``duration`` is then the scenario's own.  ``seed`` draws the scenario's
    tremor and, unless ``noise_seed`` is given, the sensor noise.
    """
    from .twin.sensors import apply_sensors

    if isinstance(name, Scenario):
        sc = name
        stream = len(EXPERIMENTS) + sum(map(ord, sc.name))  # its own noise stream
    else:
        sc = scenario(name, truth_robot.params, duration=duration, seed=seed)
        stream = EXPERIMENTS.index(name)
    tru = true_signals(truth_robot.params, sc, truth_robot.joint_damping)
    rng = np.random.default_rng([seed if noise_seed is None else noise_seed, stream])
    true_for_sensors = {
        "t": tru["t"].to_numpy(),
        "q_m": tru[["q_m1", "q_m2"]].to_numpy(),
        "n_SA": tru["n_SA"].to_numpy(),
        "n_SB": tru["n_SB"].to_numpy(),
        "tau_m": tru[["tau_m1", "tau_m2"]].to_numpy(),
        "alpha": tru["alpha"].to_numpy(),
        "phi1": tru["phi1"].to_numpy(),
        "F_Cn": tru[["F_Cn_x", "F_Cn_y", "F_Cn_z"]].to_numpy(),
    }
    sensed = pd.DataFrame(apply_sensors(true_for_sensors, rng, sensor_config, DT, truth_robot))
    return pd.concat([sensed, tru.drop(columns=["t"]).add_prefix("true_")], axis=1)


def run_experiment(
    name: ExperimentName,
    p: Params,
    truth_robot,
    sensor_config,
    *,
    seed: int = 0,
    duration: float = DURATION,
) -> ExperimentResult:
    """Run experiment ``name`` on ``truth_robot`` and estimate with the nominal ``p``.

    ``truth_robot`` is a :class:`uhp.twin.truth.TruthRobot`; ``sensor_config`` a
    :class:`uhp.twin.sensors.SensorConfig`.
    """
    log = simulate_log(name, truth_robot, sensor_config, seed=seed, duration=duration)
    true_cols = [c for c in log.columns if c.startswith("true_")]
    est, _ = estimate_log(p, log.drop(columns=true_cols))
    full = pd.concat([est, log[true_cols]], axis=1)
    k_true = np.asarray(truth_robot.params.drive.k_S)
    m = metrics(p, name, full, k_true, truth_robot.k_t_nominal)
    return ExperimentResult(name, full, m, truth_robot.params, truth_robot.k_t_nominal)


#: Rows of the validation table that the paper does not report: the contact force (target 1 N).
EXTRA: dict[str, tuple[str, float, str]] = {
    "pantograph.F_Cn.mean": ("F_Cn error, mean (not in the paper; target)", 1.0, "N"),
    "pantograph.F_Cn.max": ("F_Cn error, max (not in the paper)", math.nan, "N"),
    "whole.F_Cn.mean": ("F_Cn error, mean (not in the paper; target)", 1.0, "N"),
    "whole.F_Cn.max": ("F_Cn error, max (not in the paper)", math.nan, "N"),
}


def validation_table(results: dict[str, ExperimentResult]) -> pd.DataFrame:
    """One row per paper result (and the contact-force rows): the paper's figure, uhp's
    against the reference sensor (the paper's protocol) and against the truth, and pass/fail.

    Columns: ``experiment``, ``quantity``, ``unit``, ``paper``, ``uhp_reference``,
    ``uhp_truth``, ``beats_paper`` (``uhp_reference < paper``; None where there is no target),
    values in display units (mm for positions, N for forces).
    """
    rows = []
    for key, (what, target, unit) in {**PAPER, **EXTRA}.items():
        name, metric = key.split(".", 1)
        if name not in results:
            continue
        m = results[name].metrics[metric]
        scale, shown = (1e3, "mm") if unit == "m" else (1.0, unit)
        paper = target * scale
        ref, tru = m["reference"] * scale, m["truth"] * scale
        ok = bool(ref < paper) if np.isfinite(paper) else None
        rows.append(
            {"experiment": name, "quantity": what, "unit": shown, "paper": paper,
             "uhp_reference": ref, "uhp_truth": tru, "beats_paper": ok}
        )  # fmt: skip
    return pd.DataFrame(rows)


def table_markdown(table: pd.DataFrame) -> str:
    """The validation table as Markdown (figures to three significant digits)."""
    head = (
        "| experiment | quantity | paper | uhp vs reference sensor | uhp vs truth | beats paper |"
    )
    lines = [head, "|---|---|---|---|---|---|"]
    for r in table.itertuples():
        paper = "–" if not np.isfinite(r.paper) else f"{r.paper:.3g} {r.unit}"
        verdict = "–" if r.beats_paper is None else ("yes" if r.beats_paper else "**no**")
        lines.append(
            f"| {r.experiment} | {r.quantity} | {paper} | {r.uhp_reference:.3g} {r.unit} "
            f"| {r.uhp_truth:.3g} {r.unit} | {verdict} |"
        )
    return "\n".join(lines)


def run_all(
    p: Params,
    truth_seed: int | None = 0,
    *,
    truth_base: Params | None = None,
    sensor_config=None,
    duration: float = DURATION,
    progress=None,
) -> dict[str, ExperimentResult]:
    """All four experiments, estimated with ``p``, on the truth robot of ``truth_seed``.

    The truth robot is ``truth_base`` (default ``p``) with the seeded tolerances (None: no
    tolerances).  To judge identified parameters, estimate with them and keep the truth robot
    of the set they were identified from: ``run_all(p_identified, seed, truth_base=p_nominal)``.
    ``sensor_config`` defaults to the spec §6 sensors; ``progress(i, n, name)`` is called
    before each experiment and once at the end (``i == n``).
    """
    from .twin.sensors import SPEC_SENSORS
    from .twin.truth import truth_params

    robot = truth_params(p if truth_base is None else truth_base, truth_seed)
    cfg = SPEC_SENSORS if sensor_config is None else sensor_config
    seed = 0 if truth_seed is None else int(truth_seed)
    out: dict[str, ExperimentResult] = {}
    for i, name in enumerate(EXPERIMENTS):
        if progress is not None:
            progress(i, len(EXPERIMENTS), name)
        out[name] = run_experiment(name, p, robot, cfg, seed=seed, duration=duration)
    if progress is not None:
        progress(len(EXPERIMENTS), len(EXPERIMENTS), "done")
    return out


def write_validation(
    results: dict[str, ExperimentResult],
    p: Params,
    out_dir,
    *,
    meta: dict,
) -> tuple[pd.DataFrame, dict[str, object]]:
    """Write the validation table (Markdown, CSV), the logs (Parquet) and the report.

    Returns the table and the paths written (``table_md``, ``table_csv``, ``logs``,
    and those of :func:`uhp.report.write_report`).
    """
    from pathlib import Path

    from .io import write_log
    from .report import write_report

    out = Path(out_dir)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    table = validation_table(results)
    md = out / "table.md"
    md.write_text(table_markdown(table) + "\n", encoding="utf-8")
    csv = out / "table.csv"
    table.to_csv(csv, index=False)
    logs = {}
    for name, r in results.items():
        logs[name] = out / "logs" / f"{name}.parquet"
        write_log(r.log, logs[name])
    paths: dict[str, object] = {"table_md": md, "table_csv": csv, "logs": logs}
    paths.update(write_report(results, table, p, out, meta=meta))  # results carry the truth
    return table, paths
