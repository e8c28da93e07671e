"""The digital twin's simulator: the robot, its user and its sensors, one control period at a time.

:func:`simulate` runs the physics of :mod:`uhp.twin.physics` (state ``x = (alpha, phi1, alpha',
phi1', q_m1, q_m2, q_m1', q_m2')``, rad and rad/s) and, at the start of every control period,
samples the true signals through the sensor models (:func:`uhp.twin.sensors.sense_row`), so a
controller sees what a real one sees.  The drum torque comes from one of:

* nothing (the drums are free: zero torque);
* a :class:`DrivePD`: the motor drive's own position loop on the *true* drum state (a drive's
  internal loop, as the paper's experiments use; compiled);
* a **controller** through the hook, called once per period with that period's sensor readings
  (a mapping keyed by :data:`uhp.twin.sensors.LOG_COLUMNS`: ``t, q_m1 ... F_Cn_z`` sampled at the
  period's start, and ``tau_m1, tau_m2`` as measured over the previous period, 0 at the first):

  - a plain Python object with ``reset(p)`` (``p`` the :class:`~uhp.model.params.Params`) and
    ``step(t, readings) -> (tau_m1, tau_m2)``;
  - a compiled one: a Numba jitclass instance with ``reset(m)`` (``m`` the
    :class:`~uhp.model.Model`) and ``step(t, readings) -> (tau_m1, tau_m2)`` with ``readings``
    a float64 array in :data:`~uhp.twin.sensors.LOG_COLUMNS` order (index constants
    ``uhp.twin.sensors.R_*``), stepped inside the compiled loop.

  A controller whose ``wants_truth`` attribute is true (a "truth feedback" bound) receives a
  second record, the true signals of :data:`uhp.twin.physics.TRUTH_COLUMNS`, as
  ``step(t, readings, truth)``; any other never sees them.

The torque is held over the period (zero-order hold), saturated at the drive's peak
``tau_peak``; a non-finite torque becomes zero torque and a :class:`Fault` in the result.

Integrator: classical fixed-step RK4 with ``substeps`` steps per control period (default 2,
i.e. 0.5 ms at 1 kHz).  The fastest continuous dynamics are the Coulomb friction's
``F_c c_f / I_m ≈ 770 1/s`` (``h λ ≈ 0.4``), the springs' ~30 rad/s and the end stops' ~200
rad/s, inside RK4's stability region (2.8) with a wide margin; the tests check that halving the
step changes the result by less than a stated bound and that the undamped, uncontrolled system
conserves energy.  The user's reference path, velocity and force are evaluated at every RK4
stage's time when given as functions of time (precomputed before the loop).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from ..model.constants import model
from ..model.params import Params
from .physics import N_SPRING, N_TRUTH, TRUTH_COLUMNS, TwinConstants, rhs, rk4_period, truth_row
from .physics import with_torque as _with_torque
from .sensors import (
    LOG_COLUMNS,
    R_TAU1,
    R_TAU2,
    LoopSensors,
    ideal_loop_sensors,
    measure_torque,
    sense_row,
)

__all__ = [
    "TAU_PEAK",
    "DrivePD",
    "EndStop",
    "Fault",
    "SimResult",
    "StageSignals",
    "User",
    "simulate",
    "stage_signals",
    "state_energy",
]

TAU_PEAK = 4.0  #: [N·m] the drive's peak torque at the drum (CONTROL.md §3)

Signal = np.ndarray | Callable[[np.ndarray], np.ndarray] | None
UserSignals = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class DrivePD:
    """The motor drive's own PD position loop on the true drum state (spec §7).

    ``tau_m = Kp (q_m,ref - q_m) + Kd (q̇_m,ref - q̇_m)`` at the control rate, on the drive's
    internal (true) angle and rate: what the paper's experiments command.  A controller of
    one's own goes through :func:`simulate`'s ``controller`` hook instead.

    Attributes
    ----------
    Kp : float
        Proportional gain [N·m/rad].
    Kd : float
        Derivative gain [N·m·s/rad].
    """

    Kp: float = 200.0
    Kd: float = 2.0


@dataclass(frozen=True)
class User:
    """The user's arm as an impedance on the handle (spec §7, CONTROL.md §4).

    Attributes
    ----------
    mass : float
        Arm mass moving with the handle [kg].
    stiffness : float
        Stiffness towards the reference path [N/m].
    damping : float
        Damping towards the reference velocity [N·s/m].
    """

    mass: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0


@dataclass(frozen=True)
class EndStop:
    """Stiff, damped end stops at the workspace boundary (CONTROL.md §4).

    Attributes
    ----------
    radius : float or None
        Horizontal distance of the handle from its rest point where the stop begins [m];
        None: the parameter set's workspace radius ``r_Cn`` (150 mm nominal).
    stiffness : float
        [N/m]; 50 kN/m stops an arm-loaded handle within a few mm at a normal speed.
    damping : float
        [N·s/m] (about a third of critical for the handle with an arm).
    """

    radius: float | None = None
    stiffness: float = 5.0e4
    damping: float = 300.0


class Fault(enum.IntFlag):
    """What the simulator did to a period's torque (:attr:`SimResult.faults`)."""

    NON_FINITE_TORQUE = 1  #: the controller returned NaN or inf: zero torque was applied
    TORQUE_SATURATED = 2  #: clipped at the drive's peak torque


@dataclass(frozen=True)
class SimResult:
    """Sampled trajectory of :func:`simulate`, one row per control period, at ``t``.

    Attributes
    ----------
    t : (N,) times [s]
    x : (N, 8) state (module docstring)
    tau_m : (N, 2) drum torque applied from ``t`` to ``t + dt`` [N·m]
    F_Cn : (N, 3) force of the user on the handle [N]: the arm's impedance force less the arm's
        own inertia, ``F_imp - m_arm P̈_Cn`` (what a force sensor there measures)
    readings : (N, 12) sensor readings in :data:`~uhp.twin.sensors.LOG_COLUMNS` order, as a log
        keeps them: row k's ``tau_m1, tau_m2`` report the torque held from ``t_k`` (which the
        controller receives at ``k + 1``)
    truth : (N, len(TRUTH_COLUMNS)) true signals (:data:`uhp.twin.physics.TRUTH_COLUMNS`)
    faults : (N,) :class:`Fault` bits per period
    """

    t: np.ndarray
    x: np.ndarray
    tau_m: np.ndarray
    F_Cn: np.ndarray
    readings: np.ndarray
    truth: np.ndarray
    faults: np.ndarray

    def true(self, name: str) -> np.ndarray:
        """One true signal by its name in :data:`~uhp.twin.physics.TRUTH_COLUMNS`."""
        return self.truth[:, _column(TRUTH_COLUMNS, name, "true signal")]

    def reading(self, name: str) -> np.ndarray:
        """One sensor reading by its name in :data:`~uhp.twin.sensors.LOG_COLUMNS`."""
        return self.readings[:, _column(LOG_COLUMNS, name, "reading")]


def _column(names: tuple[str, ...], name: str, what: str) -> int:
    if name not in names:
        raise KeyError(f"no {what} named {name!r}; expected one of {', '.join(names)}")
    return names.index(name)


# Fault's bits as plain ints, which the compiled loop can see
_NON_FINITE = int(Fault.NON_FINITE_TORQUE)
_SATURATED = int(Fault.TORQUE_SATURATED)


class _Record(NamedTuple):
    X: np.ndarray  # (N, 8)
    TAU: np.ndarray  # (N, 2)
    FCN: np.ndarray  # (N, 3)
    RD: np.ndarray  # (N, 12)
    TR: np.ndarray  # (N, N_TRUTH)
    FAULT: np.ndarray  # (N,) int64


class _Work(NamedTuple):
    w: np.ndarray  # (5, 8) RK4 stages and stage state
    sp: np.ndarray  # (N_SPRING,) springs
    lag: np.ndarray  # (4,) inclinometer state
    tau_prev: np.ndarray  # (2,) last torque reading


# ---------------------------------------------------------------------------------------------
# one period: sense, then apply the torque


@numba.njit(cache=True, inline="always")
def _sense(k, t, x, U, m, tw, S, wk, rec):
    """Sample ``k`` of state ``x``: the true handle force and springs (:func:`rhs` with zero
    torque, into the first RK4 stage), the true signals and the sensor readings."""
    F = rhs(x, 0.0, 0.0, U[k, 0], m, tw, wk.sp, wk.w[0])
    rec.X[k] = x
    rec.FCN[k, 0], rec.FCN[k, 1], rec.FCN[k, 2] = F
    truth_row(t, x, rec.FCN[k], wk.sp, m, tw, rec.TR[k])
    rec.RD[k, 0] = t
    g1, g2 = (rec.TAU[k - 1, 0], rec.TAU[k - 1, 1]) if k > 0 else (0.0, 0.0)  # through the gears
    sense_row(k, x[4], x[5], wk.sp[0], wk.sp[1], x[0], x[1], rec.FCN[k], wk.tau_prev, g1, g2,
              wk.lag, S, rec.RD[k])  # fmt: skip


@numba.njit(cache=True, inline="always")
def _apply(k, t1, t2, x, U, h, tau_peak, m, tw, S, wk, rec):
    """Hold the torque ``(t1, t2)`` over period ``k`` (non-finite -> 0, saturation), report it,
    and integrate the period."""
    fault = 0
    if not (np.isfinite(t1) and np.isfinite(t2)):
        t1 = t1 if np.isfinite(t1) else 0.0
        t2 = t2 if np.isfinite(t2) else 0.0
        fault |= _NON_FINITE
    if abs(t1) > tau_peak or abs(t2) > tau_peak:
        t1 = min(max(t1, -tau_peak), tau_peak)
        t2 = min(max(t2, -tau_peak), tau_peak)
        fault |= _SATURATED
    rec.TAU[k, 0], rec.TAU[k, 1] = t1, t2
    rec.FAULT[k] = fault
    wk.tau_prev[0], wk.tau_prev[1] = measure_torque(k, t1, t2, S)
    rec.RD[k, R_TAU1], rec.RD[k, R_TAU2] = wk.tau_prev[0], wk.tau_prev[1]
    _with_torque(wk.w[0], t1, t2, x, wk.sp, m)
    rk4_period(x, t1, t2, U[k], h, m, tw, wk.w, wk.sp)


# ---------------------------------------------------------------------------------------------
# the loops: drive PD, Python hook (a generator), compiled controller


@numba.njit(cache=True)
def _run_free(x, t, U, h, tau_peak, m, tw, S, wk, rec):
    for k in range(t.shape[0]):
        _sense(k, t[k], x, U, m, tw, S, wk, rec)
        _apply(k, 0.0, 0.0, x, U, h, tau_peak, m, tw, S, wk, rec)


@numba.njit(cache=True)
def _run_pd(x, t, qref, wref, Kp, Kd, U, h, tau_peak, m, tw, S, wk, rec):
    for k in range(t.shape[0]):
        _sense(k, t[k], x, U, m, tw, S, wk, rec)
        t1 = Kp * (qref[k, 0] - x[4]) + Kd * (wref[k, 0] - x[6])
        t2 = Kp * (qref[k, 1] - x[5]) + Kd * (wref[k, 1] - x[7])
        _apply(k, t1, t2, x, U, h, tau_peak, m, tw, S, wk, rec)


@numba.njit(cache=True)
def _run_hooked(x, t, tau_in, U, h, tau_peak, m, tw, S, wk, rec):
    """A generator: yields ``k`` after sensing sample ``k``; the caller then writes the
    period's torque into ``tau_in`` before asking for the next."""
    for k in range(t.shape[0]):
        _sense(k, t[k], x, U, m, tw, S, wk, rec)
        yield k
        _apply(k, tau_in[0], tau_in[1], x, U, h, tau_peak, m, tw, S, wk, rec)


@numba.njit
def _run_compiled(ctrl, x, t, U, h, tau_peak, m, tw, S, wk, rec):
    for k in range(t.shape[0]):
        _sense(k, t[k], x, U, m, tw, S, wk, rec)
        t1, t2 = ctrl.step(t[k], rec.RD[k])
        _apply(k, t1, t2, x, U, h, tau_peak, m, tw, S, wk, rec)


@numba.njit
def _run_compiled_truth(ctrl, x, t, U, h, tau_peak, m, tw, S, wk, rec):
    for k in range(t.shape[0]):
        _sense(k, t[k], x, U, m, tw, S, wk, rec)
        t1, t2 = ctrl.step(t[k], rec.RD[k], rec.TR[k])
        _apply(k, t1, t2, x, U, h, tau_peak, m, tw, S, wk, rec)


def _step_python(controller: Any, gen, t: np.ndarray, tau_in: np.ndarray, rec: _Record) -> None:
    wants_truth = bool(getattr(controller, "wants_truth", False))
    for k in gen:
        readings = dict(zip(LOG_COLUMNS, rec.RD[k].tolist(), strict=True))
        if wants_truth:
            truth = dict(zip(TRUTH_COLUMNS, rec.TR[k].tolist(), strict=True))
            out = controller.step(float(t[k]), readings, truth)
        else:
            out = controller.step(float(t[k]), readings)
        try:
            tau_in[0], tau_in[1] = out
        except (TypeError, ValueError):
            raise TypeError(
                f"controller.step must return two drum torques (tau_m1, tau_m2), got {out!r}"
            ) from None


# ---------------------------------------------------------------------------------------------
# inputs


def _stage_inputs(
    n: int,
    substeps: int,
    dt: float,
    t0: float,
    signals: tuple[Signal, Signal, Signal] | UserSignals,
    rest: np.ndarray,
) -> np.ndarray:
    """``U[k, i]`` (n, 2 substeps + 1, 9), a read-only view: ``P_ref, Ṗ_ref, F_ext`` at the
    start (``i = 2j``), middle and end (``i = 2j + 2``) of RK4 step ``j`` of period ``k``.

    Functions of time are evaluated once on the grid of half steps (the end of a step is the
    start of the next); ``(n, 3)`` arrays are held over each period (one row per period, which
    its stages share); None is the rest point (``P_ref``) or zero.  ``signals`` may also be one
    function of time giving all three.
    """
    width = 2 * substeps + 1
    fills = (rest, np.zeros(3), np.zeros(3))
    held = not callable(signals) and not isinstance(signals, StageSignals)
    if held and not any(callable(sig) for sig in signals):
        rows = np.concatenate(
            [_rows(sig, n, 3) if sig is not None else np.tile(fill, (n, 1))
             for sig, fill in zip(signals, fills, strict=True)], axis=1,
        )  # fmt: skip
        return np.broadcast_to(rows[:, None, :], (n, width, 9))
    if isinstance(signals, StageSignals):
        same = (
            (signals.n, signals.substeps) == (n, substeps)
            and math.isclose(signals.dt, dt, rel_tol=1e-9)
            and math.isclose(signals.t0, t0, rel_tol=0.0, abs_tol=1e-9 * dt)
        )
        if not same:
            raise ValueError(
                f"the stage signals are for {signals.n} periods of {signals.dt} s with "
                f"{signals.substeps} substeps from t0 = {signals.t0}, not {n}, {dt}, "
                f"{substeps}, {t0}"
            )
        fine = signals.values
    else:
        if not callable(signals) and any(sig is not None and not callable(sig) for sig in signals):
            raise ValueError("give the user's signals all as functions of time or all as arrays")
        fine = stage_signals(signals, n, dt=dt, substeps=substeps, t0=t0, rest=rest).values
    step = fine.strides[0]
    return np.lib.stride_tricks.as_strided(
        fine, shape=(n, width, 9), strides=(2 * substeps * step, step, fine.strides[1]),
        writeable=False,
    )  # fmt: skip


class StageSignals(NamedTuple):
    """The user's signals sampled once on a run's grid of half RK4 steps (:func:`stage_signals`):
    what :func:`simulate` reads at every stage, precomputed (e.g. once per scenario)."""

    n: int  #: control periods
    dt: float  #: control period [s]
    substeps: int  #: RK4 steps per period
    t0: float  #: time of the first period [s]
    values: np.ndarray  #: (2 substeps n + 1, 9) ``P_ref, Ṗ_ref, F_ext`` at ``t0 + i dt / 2s``


def stage_signals(
    signals: UserSignals | tuple[Signal, Signal, Signal],
    n: int,
    *,
    dt: float = 1e-3,
    substeps: int = 2,
    t0: float = 0.0,
    rest: np.ndarray | None = None,
) -> StageSignals:
    """Evaluate the user's signals at every stage time of a run of ``n`` periods.

    Parameters
    ----------
    signals : function of time, or three functions of time (or None)
        ``t (M,) -> (P_ref, V_ref, F_ext)``, each ``(M, 3)`` [m, m/s, N]; or one function per
        signal, None standing for ``rest`` (``P_ref``) or zero.
    n, dt, substeps, t0
        The run's grid, as :func:`simulate` takes them.
    rest : (3,) array, optional
        ``P_ref`` where its function is None [m] (default the origin).
    """
    ts = t0 + (0.5 * dt / substeps) * np.arange(2 * substeps * n + 1)
    fills = (np.zeros(3) if rest is None else np.asarray(rest, float), np.zeros(3), np.zeros(3))
    if callable(signals):
        values = [np.asarray(v, dtype=float) for v in signals(ts)]
    else:
        values = [np.broadcast_to(fill, (ts.size, 3)) if sig is None else
                  np.asarray(sig(ts), dtype=float) for sig, fill in
                  zip(signals, fills, strict=True)]  # fmt: skip
    for v in values:
        if v.shape != (ts.size, 3):
            raise ValueError(f"a signal function must return shape (M, 3), got {v.shape}")
    fine = np.ascontiguousarray(np.concatenate(values, axis=1))
    return StageSignals(int(n), float(dt), int(substeps), float(t0), fine)


def _rows(a: np.ndarray | None, n: int, k: int, fill: float = 0.0) -> np.ndarray:
    if a is None:
        return np.full((n, k), fill)
    a = np.asarray(a, dtype=float)
    if a.shape != (n, k):
        raise ValueError(f"expected shape {(n, k)}, got {a.shape}")
    return np.ascontiguousarray(a)


# ---------------------------------------------------------------------------------------------
# the public entry point


def simulate(
    p: Params,
    x0: np.ndarray,
    n_steps: int,
    *,
    dt: float = 1e-3,
    substeps: int = 2,
    position_loop: DrivePD | None = None,
    q_m_ref: np.ndarray | None = None,
    q_m_dot_ref: np.ndarray | None = None,
    controller: Any = None,
    user: User = User(),
    P_ref: Signal = None,
    V_ref: Signal = None,
    F_ext: Signal = None,
    user_signals: UserSignals | StageSignals | None = None,
    joint_damping: float = 0.0,
    pantograph_locked: bool = False,
    cables_unhooked: bool = False,
    end_stop: EndStop | None = EndStop(),
    sensors: LoopSensors | None = None,
    tau_peak: float = TAU_PEAK,
    t0: float = 0.0,
) -> SimResult:
    """Simulate the robot for ``n_steps`` control periods from state ``x0`` (module docstring).

    Parameters
    ----------
    p : Params
        The robot simulated (the truth robot in the experiments).
    x0 : (8,) array
        Initial state.
    n_steps : int
        Control periods; the result has ``n_steps`` rows, at ``t0 + k dt``.
    dt : float
        Control and logging period [s].
    substeps : int
        RK4 steps per control period.
    position_loop : DrivePD, optional
        The drive's own PD loop on the true drum state towards ``q_m_ref``, ``q_m_dot_ref``
        ((n_steps, 2) [rad, rad/s], default 0).
    controller : object, optional
        A controller through the hook (module docstring).  With neither, the drums are free.
    user : User
        Arm impedance on the handle (default: nobody).
    P_ref, V_ref, F_ext : function of time or (n_steps, 3) array, optional
        The user's reference position [m] and velocity [m/s] of the handle and extra force
        (e.g. tremor) [N]: a function ``f(t) -> (M, 3)`` is evaluated at every RK4 stage's
        time; an array is held over each period.  Defaults: the rest position of ``P_Cn``, 0.
    user_signals : function of time or StageSignals, optional
        Instead of the three: ``t (M,) -> (P_ref, V_ref, F_ext)``, each ``(M, 3)``, evaluated
        once at all the stage times; or those values precomputed for this run's grid
        (:func:`stage_signals`, e.g. :meth:`uhp.twin.scenarios.Scenario.stage_signals`).
    joint_damping : float
        Viscous damping on both Pantograph coordinates [N·m·s/rad].
    pantograph_locked : bool
        Hold the Pantograph at ``P_Tr = P0`` (``x0``'s Pantograph part must be 0).
    cables_unhooked : bool
        The drive's cables taken off the transmission point: no drive force on the
        Pantograph, no spring torque on the drums (:mod:`uhp.twin.physics`).
    end_stop : EndStop or None
        End stops at the workspace boundary (None: none).
    sensors : LoopSensors, optional
        The sensors sampled in the loop (:func:`uhp.twin.sensors.loop_sensors`, at least
        ``n_steps`` rows); default perfect sensors (:func:`uhp.twin.sensors.ideal_loop_sensors`).
    tau_peak : float
        Saturation of the drum torque [N·m].
    t0 : float
        Time of the first row [s].
    """
    n = int(n_steps)
    if n < 1 or substeps < 1 or not dt > 0:
        raise ValueError("need n_steps >= 1, substeps >= 1 and dt > 0")
    if position_loop is not None and controller is not None:
        raise ValueError("give a position_loop or a controller, not both")
    if position_loop is None and (q_m_ref is not None or q_m_dot_ref is not None):
        raise ValueError("q_m_ref and q_m_dot_ref are the references of a position_loop")
    x = np.array(x0, dtype=float).reshape(8)
    if pantograph_locked and np.any(x[:4] != 0.0):
        raise ValueError("a locked Pantograph starts (and stays) at P_Tr = P0: x0[:4] must be 0")
    S = ideal_loop_sensors(n) if sensors is None else sensors
    if S.noise_nA.shape[0] < n:
        raise ValueError(f"the sensors have {S.noise_nA.shape[0]} samples, fewer than {n}")
    m = model(p)
    stop = end_stop or EndStop(radius=math.inf)
    tw = TwinConstants(
        m_arm=float(user.mass), K_arm=float(user.stiffness), B_arm=float(user.damping),
        D_joint=float(joint_damping), locked=bool(pantograph_locked),
        r_stop=float(p.workspace.r_Cn if stop.radius is None else stop.radius),
        K_stop=float(stop.stiffness), D_stop=float(stop.damping),
        unhooked=bool(cables_unhooked),
    )  # fmt: skip
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    signals = (P_ref, V_ref, F_ext) if user_signals is None else user_signals
    if user_signals is not None and not (P_ref is None and V_ref is None and F_ext is None):
        raise ValueError("give user_signals or P_ref, V_ref, F_ext, not both")
    U = _stage_inputs(n, int(substeps), float(dt), float(t0), signals, rest)
    t = t0 + dt * np.arange(n)
    rec = _Record(
        np.empty((n, 8)), np.empty((n, 2)), np.empty((n, 3)), np.empty((n, len(LOG_COLUMNS))),
        np.empty((n, N_TRUTH)), np.zeros(n, dtype=np.int64),
    )  # fmt: skip
    wk = _Work(np.empty((5, 8)), np.empty(N_SPRING), np.full(4, np.nan), np.zeros(2))
    h, peak = float(dt) / int(substeps), float(tau_peak)
    if position_loop is not None:
        qref, wref = _rows(q_m_ref, n, 2), _rows(q_m_dot_ref, n, 2)
        pl = position_loop
        _run_pd(x, t, qref, wref, float(pl.Kp), float(pl.Kd), U, h, peak, m, tw, S, wk, rec)
    elif controller is None:
        _run_free(x, t, U, h, peak, m, tw, S, wk, rec)
    elif getattr(controller, "_numba_type_", None) is not None:  # a jitclass instance
        controller.reset(m)
        run = _run_compiled_truth if getattr(controller, "wants_truth", False) else _run_compiled
        run(controller, x, t, U, h, peak, m, tw, S, wk, rec)
    else:
        controller.reset(p)
        tau_in = np.zeros(2)
        gen = _run_hooked(x, t, tau_in, U, h, peak, m, tw, S, wk, rec)
        _step_python(controller, gen, t, tau_in, rec)
    return SimResult(t, rec.X, rec.TAU, rec.FCN, rec.RD, rec.TR, rec.FAULT)


def state_energy(
    p: Params, x: np.ndarray, user_mass: float = 0.0, end_stop: EndStop | None = EndStop()
) -> np.ndarray:
    """Total mechanical energy of states ``x`` (..., 8) [J]: kinetic (Pantograph, arm, drums),
    gravitational, spring (a slack cable stores nothing more: ``U_i = T0 n + ½ k n²`` while
    ``T0 + k n > 0``, ``-T0² / 2k`` beyond) and end-stop energy.  Conserved when nothing
    dissipates or drives."""
    from ..model import drive
    from ..model import dynamics as dy
    from ..model import pantograph as pg

    x = np.asarray(x, dtype=float)
    q, qd, qm, wm = x[..., 0:2], x[..., 2:4], x[..., 4:6], x[..., 6:8]
    P = pg.P_Tr_from_angles(p, q[..., 0], q[..., 1])
    J = pg.J_Tr(p, q[..., 0], q[..., 1])
    V_Cn = -p.c * np.einsum("...ij,...j->...i", J, qd)
    kin = dy.kinetic_energy(p, q, qd) + 0.5 * user_mass * np.sum(V_Cn**2, -1)
    kin = kin + 0.5 * np.sum(drive.motor_values(p, "I_m") * wm**2, -1)
    n = drive.spring_elongations(p, P, qm)
    T0, k = p.drive.T0, np.asarray(p.drive.k_S)
    U_s = np.sum(np.where(T0 + k * n > 0.0, T0 * n + 0.5 * k * n * n, -(T0**2) / (2 * k)), -1)
    U_stop = 0.0
    if end_stop is not None:
        r = p.workspace.r_Cn if end_stop.radius is None else end_stop.radius
        C = pg.contact_from_transmission(p, P)
        pen = np.maximum(np.hypot(C[..., 0], C[..., 1]) - r, 0.0)
        U_stop = 0.5 * end_stop.stiffness * pen**2
    return kin + dy.gravity_energy(p, q) + U_s + U_stop
