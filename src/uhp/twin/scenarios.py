"""What the twin is asked to do: the paper's four experiments and the identification excitations.

A :class:`Scenario` holds the references of one run (drums, the user's path at the handle, the
tremor force), sampled at the control rate from the start of an unlogged pre-roll in which
every reference ramps in smoothly from the static equilibrium (:func:`ramp`).
:func:`uhp.twin.logs.simulate_log` turns one into a sensor log.

The paper's experiments (paper §5; spec §7 defaults: 20 s = four 5 s periods at 1 kHz after a
3 s pre-roll), :func:`scenario`:

* ``kinematics``: drums follow ``q_m = 3.5 (sin, cos)(2πt/5)`` rad, nobody at the handle.
* ``drive``: Pantograph locked at ``P0``, ``q_m = 2.5 (sin(2πt/5), sin(2πt/5 + π/3))`` rad.
* ``pantograph``: drums held at 0; a firm arm (1.5 kg, 1500 N/m, 30 N·s/m) drives the handle
  round a 90 mm circle at 0.2 Hz, then a figure-eight, with 8-12 Hz tremor.
* ``whole``: drums as in ``kinematics``; the arm (1.5 kg, 400 N/m, 20 N·s/m) holds the origin.

The identification excitations (:mod:`uhp.identify` fits their logs, and needs nothing of this
module):

* :func:`motor_excitation`: Pantograph locked, a chirp then slow reversals of the drums
  (Eq 19: ``I_m``, ``B_m``, ``F_c``, ``c_f``, torque gain).
* :func:`pantograph_excitation`: the firm arm on a multi-sine path, the drums on slow sines
  (the Pantograph's base inertial parameters and the force sensor's gain).
* :func:`workspace_excitation`: a drum spiral over the whole workspace, nobody at the handle
  (the pretension ``T0`` apart from gravity).
* :func:`calibration_jig`: the handle clamped to the points of a calibration jig in turn (the
  geometry calibration, :mod:`uhp.identify.geometry`).
* :func:`pot_sweep`: Pantograph locked, each drum in turn swept slowly up and down across its
  upper spring's potentiometer range (the potentiometers' static nonlinearity against the
  drum encoders).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..model import drive, pantograph
from ..model.drive import motor_torque_required
from ..model.params import Params
from ..model.sensors import POT_RANGE
from ..model.tolerances import JIG_ACCURACY
from .simulator import DrivePD, StageSignals, User, stage_signals

__all__ = [
    "CIRCLE_FREQUENCY",
    "CIRCLE_RADIUS",
    "DT",
    "DURATION",
    "EXPERIMENTS",
    "FIRM_ARM",
    "HOLDING_ARM",
    "JIG_CLAMP",
    "JIG_MOVE_SHARE",
    "JIG_POINTS",
    "JIG_SETTLE",
    "KNOWN_WEIGHTS",
    "KNOWN_WEIGHT_HOLD_MIN",
    "KNOWN_WEIGHT_MASS_ERROR",
    "KNOWN_WEIGHT_SETTLE",
    "KNOWN_WEIGHT_TRANSITION",
    "MOTOR_EXCITATION_BLEND",
    "MOTOR_EXCITATION_F_MAX",
    "MOTOR_EXCITATION_F_MIN",
    "MOTOR_EXCITATION_Q_MAX",
    "MOTOR_EXCITATION_SLOW_ACCELERATION",
    "MOTOR_EXCITATION_SLOW_FREQUENCY",
    "MOTOR_EXCITATION_SWEEP_SHARE",
    "MOTOR_EXCITATION_SWEEP_START",
    "MOTOR_EXCITATION_TAU_MAX",
    "PANTOGRAPH_EXCITATION_DRUMS",
    "PANTOGRAPH_EXCITATION_PATH",
    "PERIOD",
    "POT_SWEEP_INERTIA_SHARE",
    "POT_SWEEP_SHARE",
    "POT_SWEEP_TAU_MAX",
    "PREROLL",
    "TREMOR_AMPLITUDE",
    "TREMOR_BAND",
    "UNHOOKED_PATH",
    "WORKSPACE_SWEEP_FAST",
    "WORKSPACE_SWEEP_FREQUENCIES",
    "WORKSPACE_SWEEP_RADIUS",
    "ExperimentName",
    "Scenario",
    "calibration_jig",
    "holding_drum_angles",
    "known_weight_forces",
    "known_weights",
    "motor_excitation",
    "pantograph_excitation",
    "pot_sweep",
    "pot_sweep_range",
    "ramp",
    "reference_path",
    "scenario",
    "sine_phases",
    "sines",
    "sum_of_sines",
    "sum_of_sines_at",
    "tension_rest",
    "tremor",
    "tremor_at",
    "tremor_parameters",
    "unhooked_excitation",
    "workspace_excitation",
]

ExperimentName = Literal["kinematics", "drive", "pantograph", "whole"]
#: The paper's four experiments, in the paper's (and the validation table's) order.
EXPERIMENTS: tuple[ExperimentName, ...] = ("kinematics", "drive", "pantograph", "whole")

PERIOD = 5.0  #: [s] the paper's sinusoids
DURATION = 20.0  #: [s] logged duration of an experiment: four periods
PREROLL = 3.0  #: [s] unlogged ramp-in before ``t = 0``
DT = 1e-3  #: [s] control and sample period (1 kHz)
TREMOR_AMPLITUDE = 0.25  #: [N] per sine and axis (spec §7)
TREMOR_BAND = (8.0, 12.0)  #: [Hz] band of the tremor's frequencies
CIRCLE_RADIUS = 0.090  #: [m] the pantograph experiment's reference at ``P_Cn``
CIRCLE_FREQUENCY = 0.2  #: [Hz] its revolution rate
#: The pantograph experiment's arm: it drives the handle along its path.
FIRM_ARM = User(mass=1.5, stiffness=1500.0, damping=30.0)
#: The whole-system experiment's arm: it holds the handle at the origin.
HOLDING_ARM = User(mass=1.5, stiffness=400.0, damping=20.0)


@dataclass(frozen=True)
class Scenario:
    """Inputs of one run, sampled at the control rate from the start of the pre-roll.

    Attributes
    ----------
    name : str
        Also selects the run's sensor-noise stream (:func:`uhp.twin.logs.simulate_log`).
    t : (N,) ndarray
        Times [s]; negative during the pre-roll, logged from 0.
    q_m_ref, q_m_dot_ref : (N, 2) ndarray
        Drum references [rad, rad/s].
    P_ref, V_ref : (N, 3) ndarray
        The user's reference path at the handle [m, m/s].
    F_ext : (N, 3) ndarray
        Tremor force [N].
    user : User
        The arm at the handle (default: nobody).
    pantograph_locked : bool
        The Pantograph held at ``P0`` (the drive experiment).
    position_loop : DrivePD
        The drive's own position loop that follows ``q_m_ref`` (:mod:`uhp.twin.simulator`).
    user_signals : function of time, optional
        ``t (M,) -> (P_ref, V_ref, F_ext)``, each ``(M, 3)``: the same signals as the arrays at
        any time, which the simulator evaluates at every integration stage (the arrays are
        these at ``t``).  None: the arrays are held over each period.
    cables_unhooked : bool
        The drive's cables taken off the transmission point (:func:`unhooked_excitation`).
    extra_columns : mapping of str to (N,) ndarray
        Columns the log carries beside the sensors', one value per row of ``t`` (e.g. the
        known point of a calibration jig, :func:`calibration_jig`); the logged rows of each
        go into the log (:func:`uhp.twin.logs.simulate_log`).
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
    position_loop: DrivePD = field(default_factory=DrivePD)
    user_signals: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
    cables_unhooked: bool = False
    extra_columns: Mapping[str, np.ndarray] = field(default_factory=dict)

    def stage_signals(self, substeps: int = 2) -> StageSignals | None:
        """:attr:`user_signals` at every stage time of this scenario's run with ``substeps``
        RK4 steps a period (:func:`uhp.twin.simulator.stage_signals`), computed once per
        scenario and substeps (like the arrays, which are the signals at ``t``); None when
        the signals are held."""
        if self.user_signals is None:
            return None
        cache = self.__dict__.setdefault("_stage_cache", {})  # (frozen: beside the fields)
        if substeps not in cache:
            dt = float(self.t[1] - self.t[0])
            cache[substeps] = stage_signals(
                self.user_signals, len(self.t), dt=dt, substeps=substeps, t0=float(self.t[0])
            )
        return cache[substeps]


# ---------------------------------------------------------------------------------------------
# building blocks


def ramp(t: np.ndarray, preroll: float) -> tuple[np.ndarray, np.ndarray]:
    """Smoothstep ramp-in from 0 at ``t = -preroll`` to 1 at ``t = 0``, and its rate.

    ``s = clip((t + preroll) / preroll, 0, 1)``, ``r = s² (3 - 2 s)``, so ``r`` and ``ṙ`` are
    continuous and ``ṙ = 0`` at both ends: a reference ``r x`` starts from rest.

    Parameters
    ----------
    t : (N,) ndarray
        Times [s].
    preroll : float
        Duration of the ramp [s].

    Returns
    -------
    r : (N,) ndarray
        The ramp [-].
    r_dot : (N,) ndarray
        Its rate [1/s].
    """
    s = np.clip((t + preroll) / preroll, 0.0, 1.0)
    return s * s * (3 - 2 * s), np.where((s > 0) & (s < 1), 6 * s * (1 - s) / preroll, 0.0)


def sines(
    t: np.ndarray,
    amplitudes: tuple[float, float],
    phases: tuple[float, float],
    period: float = PERIOD,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's drum sinusoids ``q_j = A_j sin(2π t / period + φ_j)`` and their rates.

    Parameters
    ----------
    t : (N,) ndarray
        Times [s].
    amplitudes : (2,) floats
        ``A_j`` per drum [rad].
    phases : (2,) floats
        ``φ_j`` per drum [rad].
    period : float
        [s], default :data:`PERIOD`.

    Returns
    -------
    q, q_dot : (N, 2) ndarray
        [rad, rad/s].
    """
    w = 2 * np.pi / period
    A, ph = amplitudes, phases
    q = np.stack([A[0] * np.sin(w * t + ph[0]), A[1] * np.sin(w * t + ph[1])], -1)
    qd = np.stack([A[0] * w * np.cos(w * t + ph[0]), A[1] * w * np.cos(w * t + ph[1])], -1)
    return q, qd


def sum_of_sines(
    t: np.ndarray, spec: Sequence[Sequence[tuple[float, float]]], rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Per axis, ``Σ amp sin(2π f t + φ)`` and its rate, with seeded phases.

    Parameters
    ----------
    t : (N,) ndarray
        Times [s].
    spec : sequence of sequences of ``(f [Hz], amp)``
        ``spec[axis]`` lists that axis' sines; ``amp`` in the signal's unit.
    rng : numpy.random.Generator
        Draws the phases ``φ`` uniformly in ``[0, 2π)``, in the order of ``spec``.

    Returns
    -------
    x, x_dot : (N, len(spec)) ndarray
        The signal and its rate (unit of ``amp``, and per second).
    """
    return sum_of_sines_at(t, spec, sine_phases(spec, rng))


def sine_phases(
    spec: Sequence[Sequence[tuple[float, float]]], rng: np.random.Generator
) -> list[list[float]]:
    """The phases of :func:`sum_of_sines`, uniform in ``[0, 2π)``, drawn in the order of
    ``spec`` [rad]."""
    return [[float(rng.uniform(0.0, 2.0 * np.pi)) for _ in terms] for terms in spec]


def sum_of_sines_at(
    t: np.ndarray, spec: Sequence[Sequence[tuple[float, float]]], phases: Sequence[Sequence[float]]
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sum_of_sines` with given ``phases`` (:func:`sine_phases`), at any times ``t``."""
    x, v = np.zeros((t.size, len(spec))), np.zeros((t.size, len(spec)))
    for ax, terms in enumerate(spec):
        for (f, amp), ph in zip(terms, phases[ax], strict=True):
            w = 2.0 * np.pi * f
            x[:, ax] += amp * np.sin(w * t + ph)
            v[:, ax] += amp * w * np.cos(w * t + ph)
    return x, v


def reference_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal offset of the pantograph experiment's path at ``P_Cn``, and its velocity.

    A circle of :data:`CIRCLE_RADIUS` at :data:`CIRCLE_FREQUENCY` for ``t < 10`` s, then a
    figure-eight ``R (cos ωt, ½ sin 2ωt)`` (spec §7).

    Parameters
    ----------
    t : (N,) ndarray
        Times [s].

    Returns
    -------
    P, V : (N, 2) ndarray
        Offset [m] and velocity [m/s] in ``(x, y)``.
    """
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


def tremor(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The user's tremor (spec §7): per axis two sines of :data:`TREMOR_AMPLITUDE`.

    Frequencies uniform in :data:`TREMOR_BAND`, phases uniform in ``[0, 2π)``, drawn from
    ``rng`` (frequencies first, shape ``(3, 2)``, then phases).

    Parameters
    ----------
    t : (N,) ndarray
        Times [s].
    rng : numpy.random.Generator

    Returns
    -------
    (N, 3) ndarray
        Force at the handle [N].
    """
    return tremor_at(t, *tremor_parameters(rng))


def tremor_parameters(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The frequencies [Hz] and phases [rad] of :func:`tremor`, each ``(3, 2)`` (axis, sine)."""
    f = rng.uniform(*TREMOR_BAND, size=(3, 2))
    return f, rng.uniform(0, 2 * np.pi, size=(3, 2))


def tremor_at(t: np.ndarray, f: np.ndarray, ph: np.ndarray) -> np.ndarray:
    """:func:`tremor` with given frequencies and phases (:func:`tremor_parameters`) [N]."""
    # axis by axis on contiguous arrays, in place (3.5 times faster than one (N, 3, 2) pass, and
    # the same values): the twin evaluates it at every integration stage
    out = np.empty((t.size, 3))
    arg = np.empty(t.size)
    acc = np.empty(t.size)
    for axis in range(3):
        for i in range(2):
            np.multiply(2 * np.pi * f[axis, i], t, out=arg)
            arg += ph[axis, i]
            np.sin(arg, out=arg)
            if i == 0:
                acc[:] = arg
            else:
                acc += arg
        np.multiply(acc, TREMOR_AMPLITUDE, out=out[:, axis])
    return out


def _rest(p: Params) -> np.ndarray:
    """``P_Cn`` at the rest pose [m]: the user's reference when nobody moves."""
    return np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])


def _time_grid(
    duration: float, dt: float, preroll: float = PREROLL
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times from the pre-roll's start [s], the ramp-in and its rate (:func:`ramp`)."""
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration!r} s")
    t = -preroll + dt * np.arange(round((duration + preroll) / dt))
    return (t, *ramp(t, preroll))


def _ramped(r: np.ndarray, rd: np.ndarray, x: np.ndarray, v: np.ndarray):
    """``r x`` and its rate ``r v + ṙ x`` (a signal faded in by the ramp ``r``)."""
    return r[:, None] * x, r[:, None] * v + rd[:, None] * x


def _user_signals(
    rest: np.ndarray,
    preroll: float,
    path: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    trem: tuple[np.ndarray, np.ndarray] | None = None,
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The user's ``(P_ref, V_ref, F_ext)`` at any times: the rest point plus the ramped
    horizontal ``path`` offset (and its rate), and the ramped tremor of parameters ``trem``."""

    def signals(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        r, rd = ramp(t, preroll)
        P = np.broadcast_to(rest, (t.size, 3))  # (read-only views where nothing moves)
        V = F = np.broadcast_to(np.zeros(3), (t.size, 3))
        if path is not None:
            off, voff = path(t)
            P = P.copy()
            P[:, :2] += r[:, None] * off
            V = np.zeros((t.size, 3))
            V[:, :2] = r[:, None] * voff + rd[:, None] * off
        if trem is not None:
            F = tremor_at(t, *trem)
            F *= r[:, None]
        return P, V, F

    return signals


# ---------------------------------------------------------------------------------------------
# the paper's experiments


def scenario(
    name: ExperimentName,
    p: Params,
    *,
    duration: float = DURATION,
    preroll: float = PREROLL,
    dt: float = DT,
    seed: int = 0,
) -> Scenario:
    """The inputs of the paper's experiment ``name`` (module docstring; spec §7).

    Parameters
    ----------
    name : {"kinematics", "drive", "pantograph", "whole"}
    p : Params
        Sets the handle's rest position (the user's reference).
    duration : float
        Logged duration [s].
    preroll : float
        Unlogged ramp-in [s] before ``t = 0``.
    dt : float
        Control period [s].
    seed : int
        Seed of the tremor (pantograph and whole).

    Returns
    -------
    Scenario
        From ``t = -preroll`` to ``duration`` (exclusive), named ``name``.
    """
    n = round((duration + preroll) / dt)
    t = -preroll + dt * np.arange(n)
    r, rd = ramp(t, preroll)
    locked = False
    if name in ("kinematics", "whole"):
        q, qd = sines(t, (3.5, 3.5), (0.0, np.pi / 2))
    elif name == "drive":
        q, qd = sines(t, (2.5, 2.5), (0.0, np.pi / 3))
        locked = True
    elif name == "pantograph":
        q, qd = np.zeros((n, 2)), np.zeros((n, 2))
    else:
        raise ValueError(f"unknown experiment {name!r} (expected one of {EXPERIMENTS})")
    q_ref = r[:, None] * q
    q_dot_ref = r[:, None] * qd + rd[:, None] * q
    path = reference_path if name == "pantograph" else None
    with_tremor = name in ("pantograph", "whole")
    trem = tremor_parameters(np.random.default_rng(seed)) if with_tremor else None
    user = {"pantograph": FIRM_ARM, "whole": HOLDING_ARM}.get(name, User())
    signals = _user_signals(_rest(p), preroll, path, trem)
    P_ref, V_ref, F_ext = (np.array(a) for a in signals(t))  # (own, writeable arrays)
    moving = path is not None or trem is not None  # (else constant: held is exact and cheaper)
    return Scenario(name, t, q_ref, q_dot_ref, P_ref, V_ref, F_ext, user, locked,
                    user_signals=signals if moving else None)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# identification excitation of the motors (uhp.identify.motor)

#: Motor excitation (:func:`motor_excitation`), sweep phase: logarithmic chirp from
#: ``MOTOR_EXCITATION_F_MIN`` to ``MOTOR_EXCITATION_F_MAX`` [Hz] at constant velocity amplitude,
#: over this share of the log; its sweep rate rises from 0 with this time constant [s] (so that
#: the reference has a continuous velocity).
MOTOR_EXCITATION_F_MIN = 0.2
MOTOR_EXCITATION_F_MAX = 3.0
MOTOR_EXCITATION_SWEEP_SHARE = 0.6
MOTOR_EXCITATION_SWEEP_START = 1.0
#: Slow-reversal phase: frequency [Hz] and acceleration amplitude [rad/s²] of its sinusoid.
MOTOR_EXCITATION_SLOW_FREQUENCY = 1.0
MOTOR_EXCITATION_SLOW_ACCELERATION = 2.0
#: Duration [s] of the smoothstep blend from the sweep to the slow reversals.
MOTOR_EXCITATION_BLEND = 1.0
#: Largest drum angle of the excitation [rad]: springs within ±22 mm, inside the ±25 mm of the
#: drive experiment with room for the drum-radius tolerance and the loop's tracking error.
MOTOR_EXCITATION_Q_MAX = 2.2
#: Largest drum torque the excitation may need [N·m]: the motor's continuous rating at the drum
#: (spec §7), well below the position loop's 4 N·m saturation.
MOTOR_EXCITATION_TAU_MAX = 2.4


def motor_excitation(p: Params, duration: float = 20.0, seed: int = 0) -> Scenario:
    """An identification excitation of the drums with the Pantograph locked at ``P0``.

    Each drum runs two phases, blended over :data:`MOTOR_EXCITATION_BLEND` by a smoothstep:

    1. **Sweep** (the first :data:`MOTOR_EXCITATION_SWEEP_SHARE` of the log): a logarithmic
       chirp from :data:`MOTOR_EXCITATION_F_MIN` (0.2 Hz) to :data:`MOTOR_EXCITATION_F_MAX`
       (3 Hz) at constant velocity amplitude ``V = MOTOR_EXCITATION_Q_MAX · 2π f_min``
       (2.8 rad/s): the angle amplitude ``V/ω`` falls from 2.2 rad (springs at ±22 mm) to
       0.15 rad while the acceleration amplitude ``V ω`` rises from 3.5 to 53 rad/s².  Every
       cycle sweeps the speed from 0 to 2.8 rad/s (``B_m`` against ``F_c``), and the
       frequencies pass the drum-on-springs resonance ``sqrt(K / I_m) / 2π ≈ 1.4 Hz``, so
       ``q̈`` is not proportional to ``q`` (``I_m``; a single sinusoid cannot tell the inertia
       from the springs).
    2. **Slow reversals** (the rest): a sinusoid of :data:`MOTOR_EXCITATION_SLOW_FREQUENCY`
       (1 Hz) whose acceleration amplitude is only :data:`MOTOR_EXCITATION_SLOW_ACCELERATION`
       (2 rad/s²: angle ±0.05 rad, speed ±0.32 rad/s = 16/c_f): two reversals a second, each
       crossing the friction's transition ``|q̇| < 1/c_f`` in ``2/(c_f |q̈|)`` = 20 ms
       (``c_f``; the sweep's fast reversals are too short for that, see
       :data:`uhp.identify.motor.TRANSITION_MIN_TIME`).

    In 20 s that makes about 40 reversals per drum, half of them slow.  The drums get
    independent seeded phases; the references ramp in over the unlogged pre-roll as in the
    experiments (:func:`ramp`), and the sweep rate itself rises smoothly from 0 (time constant
    :data:`MOTOR_EXCITATION_SWEEP_START`), so the reference velocity has no step.  A torque
    check with the model of ``p`` (Eq 19 at ``P0``) scales the motion down if it would need
    more than :data:`MOTOR_EXCITATION_TAU_MAX` (the nominal set needs at most 1.9 N·m, so it
    never does).

    Parameters
    ----------
    p : Params
        The parameter set whose rest pose and model size the motion.
    duration : float
        Logged duration [s], after the 3 s pre-roll.
    seed : int
        Seed of the drums' phases.

    Returns
    -------
    Scenario
        Named ``"excitation"``, ``pantograph_locked=True``, nobody at the handle, at
        :data:`DT`; run it with :func:`uhp.twin.logs.simulate_log`.
    """
    T_A = MOTOR_EXCITATION_SWEEP_SHARE * duration
    if not T_A > MOTOR_EXCITATION_SWEEP_START + MOTOR_EXCITATION_BLEND:
        raise ValueError(f"duration {duration!r} s is too short for the sweep")
    n = round((duration + PREROLL) / DT)
    t = -PREROLL + DT * np.arange(n)
    ph = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, (2, 2))  # (phase, drum)

    # 1. sweep: ω = ω0 exp(β σ(t)), with σ' rising from 0 at t = 0 (constant before) and σ held
    #    once the blend has faded the sweep out
    tau_s = MOTOR_EXCITATION_SWEEP_START
    t_end = T_A + 0.5 * MOTOR_EXCITATION_BLEND

    def sigma(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, 0.0, t_end)
        return x - tau_s * (-np.expm1(-x / tau_s))

    w0, w1 = 2.0 * np.pi * MOTOR_EXCITATION_F_MIN, 2.0 * np.pi * MOTOR_EXCITATION_F_MAX
    beta = math.log(w1 / w0) / float(sigma(np.array(T_A)))
    w = w0 * np.exp(beta * sigma(t))
    sigma_dot = np.where((t > 0.0) & (t < t_end), -np.expm1(-np.clip(t, 0.0, None) / tau_s), 0.0)
    phase = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * DT)])  # ∫ω dt
    amp = MOTOR_EXCITATION_Q_MAX * w0 / w
    amp_dot = -beta * sigma_dot * amp
    arg = phase[:, None] + ph[0][None, :]
    q_a = amp[:, None] * np.sin(arg)
    qd_a = amp_dot[:, None] * np.sin(arg) + (amp * w)[:, None] * np.cos(arg)
    # 2. slow reversals
    wb = 2.0 * np.pi * MOTOR_EXCITATION_SLOW_FREQUENCY
    A_b = MOTOR_EXCITATION_SLOW_ACCELERATION / wb**2
    arg_b = wb * t[:, None] + ph[1][None, :]
    q_b = A_b * np.sin(arg_b)
    qd_b = A_b * wb * np.cos(arg_b)
    # blend from the sweep to the slow reversals, centred on T_A
    s, sd = ramp(t - t_end, MOTOR_EXCITATION_BLEND)
    s, sd = s[:, None], sd[:, None]
    q = (1.0 - s) * q_a + s * q_b
    qd = (1.0 - s) * qd_a + s * qd_b + sd * (q_b - q_a)

    # the torque the motion needs (Eq 19, the model of p at P0); a check, so q̈ numerically
    k = p.drive.k_S
    K = p.drive.r_p1**2 * np.array([k[0] + k[2], k[1] + k[3]])
    need = motor_torque_required(p, qd, np.gradient(qd, DT, axis=0), K * q)
    peak = float(np.max(np.abs(need)))
    gain = min(1.0, MOTOR_EXCITATION_TAU_MAX / peak) if peak > 0.0 else 1.0
    r, rd = ramp(t, PREROLL)
    zeros3 = np.zeros((n, 3))
    return Scenario(
        name="excitation",
        t=t,
        q_m_ref=gain * r[:, None] * q,
        q_m_dot_ref=gain * (r[:, None] * qd + rd[:, None] * q),
        P_ref=np.broadcast_to(_rest(p), (n, 3)).copy(),
        V_ref=zeros3.copy(),
        F_ext=zeros3.copy(),
        pantograph_locked=True,
    )


# ---------------------------------------------------------------------------------------------
# identification excitations of the Pantograph (uhp.identify.pantograph)

#: Reference path of :func:`pantograph_excitation` at the handle, per horizontal axis:
#: ``(frequency [Hz], amplitude [m])``.  Three sines 1.4-1.8 octaves apart with amplitudes halving
#: from one to the next, so that the fastest dominates the accelerations (RMS 1.5-2.3 m/s² at the
#: handle, 2.3-3.6 rad/s² in ``q``: 15 times the paper's experiment) and the slowest the excursion
#: (``P_Cn`` within ≈ 80 mm of the 150 mm workspace, ``|q|`` ≤ 0.1 rad); the axes' frequencies
#: differ, so ``alpha`` and ``phi1`` are decorrelated.
PANTOGRAPH_EXCITATION_PATH = (
    ((0.25, 0.050), (0.90, 0.025), (2.30, 0.012)),
    ((0.29, 0.050), (1.05, 0.025), (2.70, 0.012)),
)
#: Drum references of :func:`pantograph_excitation`, per drum ``(frequency [Hz], amplitude
#: [rad])``: slow sines that move the springs' rest point, so that the user's force is not a
#: function of the pose (which makes a force-sensor gain error indistinguishable from gravity);
#: with the path the springs stay within ≈ 27 mm of their 30 mm stroke.
PANTOGRAPH_EXCITATION_DRUMS = (((0.13, 0.8), (0.47, 0.5)), ((0.16, 0.8), (0.58, 0.5)))


def pantograph_excitation(
    p: Params, duration: float = 20.0, seed: int = 0, *, dt: float = DT
) -> Scenario:
    """A richer user motion for the Pantograph's identification.

    Built like ``scenario("pantograph", ...)`` (the firm arm, 1.5 kg, 1500 N/m, 30 N·s/m;
    tremor; a 3 s unlogged ramp-in), with the arm following a multi-sine path
    (:data:`PANTOGRAPH_EXCITATION_PATH`) and the drums following slow sines
    (:data:`PANTOGRAPH_EXCITATION_DRUMS`) instead of being held at 0.  Phases are seeded.

    Parameters
    ----------
    p : Params
        Sets the rest position of the handle.
    duration : float
        Logged duration [s] after the pre-roll.
    seed : int
        Seed of the phases and of the tremor.
    dt : float
        Control (and sample) period [s]; :func:`uhp.twin.logs.simulate_log` logs at 1 kHz, a
        shorter period serves :func:`uhp.twin.logs.true_signals` (twin caveat).

    Returns
    -------
    Scenario
        Named ``"pantograph-excitation"``; run it with :func:`uhp.twin.logs.simulate_log`.
    """
    t, r, rd = _time_grid(duration, dt)
    rng = np.random.default_rng(seed)
    path_phases = sine_phases(PANTOGRAPH_EXCITATION_PATH, rng)
    q_ref, q_dot_ref = _ramped(r, rd, *sum_of_sines(t, PANTOGRAPH_EXCITATION_DRUMS, rng))

    def path(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return sum_of_sines_at(tt, PANTOGRAPH_EXCITATION_PATH, path_phases)

    signals = _user_signals(_rest(p), PREROLL, path, tremor_parameters(rng))
    P_ref, V_ref, F_ext = (np.array(a) for a in signals(t))  # (own, writeable arrays)
    return Scenario("pantograph-excitation", t, q_ref, q_dot_ref, P_ref, V_ref, F_ext, FIRM_ARM,
                    user_signals=signals)  # fmt: skip


#: Drum sweep of :func:`workspace_excitation`: the drums' references are a spiral ``ρ(t) (cos θ,
#: sin θ)`` with ``ρ = WORKSPACE_SWEEP_RADIUS (0.55 + 0.45 sin(2π f_ρ t))`` [rad] and ``θ = 2π
#: f_θ t`` (:data:`WORKSPACE_SWEEP_FREQUENCIES` = ``(f_ρ, f_θ)`` [Hz]), so ``P_Tr`` covers the
#: disc out to ≈ 95 % of the workspace's 46.9 mm in one ``1/f_ρ`` ≈ 14 s, plus
#: :data:`WORKSPACE_SWEEP_FAST` (per drum ``(frequency [Hz], amplitude [rad])``) for the
#: accelerations.  Nobody touches the handle.
WORKSPACE_SWEEP_RADIUS = 4.4
WORKSPACE_SWEEP_FREQUENCIES = (0.07, 0.2)
WORKSPACE_SWEEP_FAST = (((1.3, 0.25), (2.9, 0.12)), ((1.5, 0.25), (3.1, 0.12)))


def workspace_excitation(
    p: Params, duration: float = 40.0, seed: int = 0, *, dt: float = DT
) -> Scenario:
    """A drum sweep over the whole workspace, nobody at the handle.

    It separates the drive's pretension from gravity (:mod:`uhp.identify.pantograph`,
    "Pretension"): the pretension's centring force and gravity's stiffness agree to second
    order in the pose and differ by ≈ 3 % of the pretension's part at the workspace's edge,
    which only a sweep of the whole disc sees.  The drums follow :data:`WORKSPACE_SWEEP_RADIUS`
    etc. after a 3 s unlogged ramp-in; phases are seeded.  Like every log for
    :func:`uhp.identify.pantograph.identify_pantograph` it needs the handle's force sensor
    (which then reads only its noise).

    Parameters
    ----------
    p : Params
        Sets the rest position of the handle (the sweep itself is in drum angles).
    duration : float
        Logged duration [s] after the pre-roll (40 s: about three turns of the spiral's radius).
    seed : int
        Seed of the phases.
    dt : float
        Control (and sample) period [s].

    Returns
    -------
    Scenario
        Named ``"workspace-excitation"``; run it with :func:`uhp.twin.logs.simulate_log`.
    """
    t, r, rd = _time_grid(duration, dt)
    n = t.size
    rng = np.random.default_rng(seed)
    f_rho, f_theta = WORKSPACE_SWEEP_FREQUENCIES
    ph_rho, ph_theta = rng.uniform(0.0, 2.0 * np.pi, 2)
    w_rho, w_theta = 2.0 * np.pi * f_rho, 2.0 * np.pi * f_theta
    rho = WORKSPACE_SWEEP_RADIUS * (0.55 + 0.45 * np.sin(w_rho * t + ph_rho))
    rho_d = WORKSPACE_SWEEP_RADIUS * 0.45 * w_rho * np.cos(w_rho * t + ph_rho)
    th = w_theta * t + ph_theta
    q = np.stack([rho * np.cos(th), rho * np.sin(th)], axis=-1)
    qd = np.stack(
        [rho_d * np.cos(th) - rho * w_theta * np.sin(th),
         rho_d * np.sin(th) + rho * w_theta * np.cos(th)], axis=-1,
    )  # fmt: skip
    fast, fast_d = sum_of_sines(t, WORKSPACE_SWEEP_FAST, rng)
    q_ref, q_dot_ref = _ramped(r, rd, q + fast, qd + fast_d)
    P_ref = np.tile(_rest(p), (n, 1))
    zeros = np.zeros((n, 3))
    return Scenario("workspace-excitation", t, q_ref, q_dot_ref, P_ref, zeros, zeros.copy())


#: The calibration jig of :func:`calibration_jig`: the handle's horizontal positions ``(x, y)``
#: [m] of its points, in the order visited: the centre, four at 60 mm and eight at 120 mm
#: (80 % of the 150 mm contact workspace), where ``P_Cn`` is most sensitive to the lengths.
JIG_POINTS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    *((0.060 * math.cos(a), 0.060 * math.sin(a)) for a in np.radians([45, 135, 225, 315])),
    *((0.120 * math.cos(a), 0.120 * math.sin(a)) for a in np.radians(np.arange(0, 360, 45))),
)
#: The fixture that clamps the handle to a jig point: stiff and well damped, its moving part
#: light (at 2e5 N/m a 1 N residual force deflects it by 5 µm, a quarter of the jig's
#: accuracy; its ≈ 85 Hz stays well inside the integrator's stability at 1 kHz x 2).
JIG_CLAMP = User(mass=0.5, stiffness=2.0e5, damping=200.0)
#: Share of each point's time spent moving to it (the rest holds it), and the time after
#: arriving before the log marks the point as clamped [s].
JIG_MOVE_SHARE = 1.0 / 3.0
JIG_SETTLE = 0.5


def holding_drum_angles(p: Params, xy_Cn: np.ndarray) -> np.ndarray:
    """Drum angles that hold the free Pantograph in static equilibrium with the handle at
    ``xy_Cn`` (horizontal, on the handle's sphere), nobody touching it [rad], shape (2,).

    The springs' gradient-form force balances gravity in the bar's two coordinates (the same
    balance as :func:`uhp.twin.logs.static_equilibrium`, solved for ``q_m`` instead of the
    pose): what a lab commands so that inserting the jig's pin needs no force.
    """
    from scipy.optimize import root

    from ..model import drive, pantograph
    from ..model import dynamics as dy

    P_Tr, flags = pantograph.transmission_from_contact_xy(p, np.asarray(xy_Cn, float))
    if flags:
        raise ValueError(f"jig point {tuple(xy_Cn)} m is outside the handle's reach")
    q = np.array(pantograph.plane_angles(p, P_Tr))

    def residual(q_m: np.ndarray) -> np.ndarray:
        F = drive.drive_state(p, P_Tr, q_m, form="gradient").F_Tr
        return dy.generalised_force(p, q, F) - dy.gravity(p, q)

    guess = np.array([-P_Tr[0], P_Tr[1]]) / p.drive.r_p1  # the drive's linear guess, n = 0
    sol = root(residual, guess, tol=1e-12)
    if np.max(np.abs(residual(sol.x))) > 1e-8:  # N m
        raise ValueError(f"no drum angles hold the handle at {tuple(xy_Cn)} m: {sol.message}")
    return sol.x


def _jig_schedule(t: np.ndarray, T: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per time: the point index ``k`` moved to or held, the smoothstep ``s`` of the move from
    point ``k - 1`` (1 once there) and its rate [1/s]; the pre-roll moves to point 0."""
    k = np.clip(np.floor(t / T).astype(int), -1, n - 1)
    move = JIG_MOVE_SHARE * T
    tau = np.where(k < 0, t + PREROLL, t - k * T)
    span = np.where(k < 0, PREROLL, move)
    u = np.clip(tau / span, 0.0, 1.0)
    s = u * u * (3 - 2 * u)
    sd = np.where((u > 0) & (u < 1), 6 * u * (1 - u) / span, 0.0)
    return np.maximum(k, 0), s, sd


def calibration_jig(
    p: Params,
    duration: float = 39.0,
    seed: int = 0,
    *,
    points: Sequence[tuple[float, float]] = JIG_POINTS,
    accuracy: float = JIG_ACCURACY,
    dt: float = DT,
    hold_params: Params | None = None,
) -> Scenario:
    """The handle clamped to the points of a calibration jig in turn (geometry calibration).

    The drums move the handle from point to point (a smoothstep over the first third of each
    point's ``duration / len(points)``) and then hold it at the angles of
    :func:`holding_drum_angles`, computed with the lab's parameter set ``hold_params``; a stiff
    fixture (:data:`JIG_CLAMP`) clamps the handle to the
    point throughout, so the log sees the drive's sensors at known handle positions.  Each
    point really lies within ``±accuracy`` of its stated position (uniform per axis, drawn
    from ``seed``); the log's ``jig_x, jig_y`` columns give the *stated* position on the rows
    where the handle is clamped and settled (:data:`JIG_SETTLE` after arriving), NaN elsewhere:
    that is how any log marks jig rows (:mod:`uhp.identify.geometry`).

    Parameters
    ----------
    p : Params
        The robot whose handle the fixture clamps (the twin's truth robot): the handle's sphere
        through the jig's points is the real one.
    duration : float
        Logged duration [s], shared equally by the points (3 s each by default).
    seed : int
        Seed of the points' placement errors.
    points : sequence of (x, y)
        The jig's stated points [m], :data:`JIG_POINTS` by default.
    accuracy : float
        Half-width of the points' placement errors [m].
    dt : float
        Control (and sample) period [s].
    hold_params : Params, optional
        The set the lab computes the holding drum angles with (it knows its own set, not the
        truth robot's: the fixture takes the small difference); default ``p``.

    Returns
    -------
    Scenario
        Named ``"calibration-jig"`` with the columns ``jig_x``, ``jig_y`` [m].
    """
    xy = np.asarray(points, float)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise ValueError(f"points must be a sequence of (x, y) pairs, got shape {xy.shape}")
    T = duration / len(xy)
    if T * (1.0 - JIG_MOVE_SHARE) <= JIG_SETTLE:
        raise ValueError(f"{duration:g} s leaves no settled time at {len(xy)} jig points")
    t = _time_grid(duration, dt)[0]
    true_xy = xy + accuracy * np.random.default_rng(seed).uniform(-1.0, 1.0, xy.shape)
    lab = p if hold_params is None else hold_params
    q_hold = np.array([holding_drum_angles(lab, c) for c in xy])  # at the stated points
    rest = np.zeros((1, 2))
    q_from = np.concatenate([rest, q_hold[:-1]])
    xy_from = np.concatenate([rest, true_xy[:-1]])

    def at(tt: np.ndarray) -> tuple[np.ndarray, ...]:
        k, s, sd = _jig_schedule(np.asarray(tt, float), T, len(xy))
        first = tt < 0
        q0 = np.where(first[:, None], 0.0, q_from[k])
        x0 = np.where(first[:, None], 0.0, xy_from[k])
        dq, dx = q_hold[k] - q0, true_xy[k] - x0
        return q0 + s[:, None] * dq, sd[:, None] * dq, x0 + s[:, None] * dx, sd[:, None] * dx

    def handle(c: np.ndarray) -> np.ndarray:
        from ..model import pantograph

        return pantograph.contact_from_transmission(
            p, pantograph.transmission_from_contact_xy(p, c)[0]
        )

    def signals(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tt = np.asarray(tt, float)
        c, cd = at(tt)[2:]
        h = 1e-6  # the sphere's z rate by a central difference (error near 1e-12 m/s)
        V = np.concatenate([cd, (handle(at(tt + h)[2])[:, 2:] - handle(at(tt - h)[2])[:, 2:])
                            / (2 * h)], axis=-1)  # fmt: skip
        return handle(c), V, np.zeros((tt.size, 3))

    q_ref, q_dot_ref = at(t)[:2]
    P_ref, V_ref, F_ext = (np.array(a) for a in signals(t))
    k = np.clip(np.floor(t / T).astype(int), 0, len(xy) - 1)
    clamped = (t >= 0) & (t - k * T >= JIG_MOVE_SHARE * T + JIG_SETTLE)
    cols = {f"jig_{a}": np.where(clamped, xy[k, i], np.nan) for i, a in enumerate("xy")}
    return Scenario("calibration-jig", t, q_ref, q_dot_ref, P_ref, V_ref, F_ext, JIG_CLAMP,
                    user_signals=signals, extra_columns=cols)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# absolute-scale procedures (uhp.identify.scales)

#: The holds of :func:`known_weights`, in order: ``(direction, mass [kg])`` of the weight on the
#: handle, ``direction`` a world axis and sign (``"+x"``: a weight hung over a pulley pulls the
#: handle towards ``+x``; ``"-z"``: hung straight down), mass 0 for an unloaded hold.  Three
#: weights (1, 2 and 4 kg) along each horizontal direction, two straight down; unloaded holds
#: between directions.  4 kg pulls ≈ 39 N at the handle, ≈ 126 N at ``P_Tr``: ≈ 14 mm of the
#: springs' 30 mm stroke, 1.3 N·m of holding torque.
KNOWN_WEIGHTS = (
    ("+x", 0.0), ("+x", 1.0), ("+x", 2.0), ("+x", 4.0), ("-x", 0.0), ("-x", 1.0),
    ("-x", 2.0), ("-x", 4.0), ("+y", 0.0), ("+y", 1.0), ("+y", 2.0), ("+y", 4.0),
    ("-y", 0.0), ("-y", 1.0), ("-y", 2.0), ("-y", 4.0), ("-z", 0.0), ("-z", 1.0),
    ("-z", 2.0), ("-z", 0.0),
)  # fmt: skip
#: [-] Half-width of the uniform error of a weight's known force (one draw per weight): its
#: mass (OIML class M3, ≤ 0.05 %) and the pulley's friction after tapping (≤ 0.05 %).
KNOWN_WEIGHT_MASS_ERROR = 1.0e-3
KNOWN_WEIGHT_TRANSITION = 2.0  #: [s] a weight is hung or taken off over this time
#: [s] then left to settle before its hold is recorded (the twin's Pantograph, damped by its
#: joints' 0.02 N·m·s/rad alone, rings on the springs for seconds)
KNOWN_WEIGHT_SETTLE = 2.0
KNOWN_WEIGHT_HOLD_MIN = 5.0  #: [s] shortest hold (transition, settling and 1 s recorded)
_AXES = {"x": 0, "y": 1, "z": 2}


def known_weight_forces(
    t: np.ndarray, duration: float, seed: int = 0, g: float = 9.81
) -> tuple[np.ndarray, np.ndarray]:
    """The true force of :data:`KNOWN_WEIGHTS` on the handle and the force a lab records.

    The holds share ``duration`` equally from ``t = 0``; each begins with a smoothstep
    transition (:data:`KNOWN_WEIGHT_TRANSITION`) from the previous hold's force.

    Parameters
    ----------
    t : (N,) ndarray
        Times [s] (the pre-roll, ``t < 0``, is unloaded).
    duration : float
        Logged duration [s]; at least ``len(KNOWN_WEIGHTS) * KNOWN_WEIGHT_HOLD_MIN``.
    seed : int
        Draws each weight's error (uniform within :data:`KNOWN_WEIGHT_MASS_ERROR`).
    g : float
        Local gravity [m/s²].

    Returns
    -------
    F_true : (N, 3) ndarray
        Force of the weights on the handle [N] (the twin's ``F_ext``).
    F_known : (N, 3) ndarray
        The labelled masses times ``g`` along their direction [N], NaN while a weight is hung
        or taken off and settles (the first :data:`KNOWN_WEIGHT_TRANSITION` +
        :data:`KNOWN_WEIGHT_SETTLE` of each hold) and in the pre-roll.

    Raises
    ------
    ValueError
        ``duration`` too short for the holds.
    """
    n_h = len(KNOWN_WEIGHTS)
    if not duration >= n_h * KNOWN_WEIGHT_HOLD_MIN:
        raise ValueError(
            f"the {n_h} holds of the known weights need at least "
            f"{n_h * KNOWN_WEIGHT_HOLD_MIN:g} s, got {duration!r} s"
        )
    masses = sorted({m for _, m in KNOWN_WEIGHTS if m > 0})
    err = KNOWN_WEIGHT_MASS_ERROR * np.random.default_rng([seed, 14]).uniform(-1, 1, len(masses))
    label = np.zeros((n_h, 3))
    true = np.zeros((n_h, 3))
    for h, (direction, mass) in enumerate(KNOWN_WEIGHTS):
        if mass > 0:
            axis, sign = _AXES[direction[1]], 1.0 if direction[0] == "+" else -1.0
            label[h, axis] = sign * mass * g
            true[h, axis] = label[h, axis] * (1.0 + err[masses.index(mass)])
    hold = duration / n_h
    k = np.clip(np.floor(t / hold).astype(int), 0, n_h - 1)
    s = np.clip((t - k * hold) / KNOWN_WEIGHT_TRANSITION, 0.0, 1.0)
    r = (s * s * (3 - 2 * s))[:, None]
    prev = np.where((k > 0)[:, None], true[np.maximum(k - 1, 0)], 0.0)
    F_true = np.where((t >= 0)[:, None], prev + r * (true[k] - prev), 0.0)
    settled = (t - k * hold) >= KNOWN_WEIGHT_TRANSITION + KNOWN_WEIGHT_SETTLE
    F_known = np.where((settled & (t >= 0))[:, None], label[k], np.nan)
    return F_true, F_known


def known_weights(p: Params, duration: float = 160.0, seed: int = 0, *, dt: float = DT) -> Scenario:
    """Known weights on the handle, the drums held at 0 (docs/identification.md, known weights).

    The drives hold the drums at ``q_m = 0`` (their position loop) and nobody touches the
    handle but the weights of :data:`KNOWN_WEIGHTS`, hung over a pulley so that they pull
    horizontally (or straight down); :func:`known_weight_forces` gives the force.  At rest the
    handle's force sensor reads the weight (its gain), and the springs balance it (their
    absolute scale).  The weights' own inertia is left out: only the rests are used.

    Parameters
    ----------
    p : Params
        Sets the rest position of the handle.
    duration : float
        Logged duration [s], shared by the holds.
    seed : int
        Draws the weights' errors.
    dt : float
        Control period [s].

    Returns
    -------
    Scenario
        Named ``"known-weights"``.
    """
    t, _, _ = _time_grid(duration, dt)
    F_ext, _ = known_weight_forces(t, duration, seed, p.pantograph.g)
    n = t.size
    zeros = np.zeros((n, 2))
    P_ref = np.tile(_rest(p), (n, 1))
    return Scenario("known-weights", t, zeros, zeros.copy(), P_ref, np.zeros((n, 3)), F_ext)


def tension_rest(p: Params, duration: float = 5.0, seed: int = 0, *, dt: float = DT) -> Scenario:
    """The robot at rest, the drums held at 0, nobody at the handle: the log of a tension
    meter's reading on cable A (:func:`uhp.twin.procedures.procedure_log` adds it).

    Parameters
    ----------
    p : Params
        Sets the rest position of the handle.
    duration : float
        Logged duration [s].
    seed : int
        Unused (the run is deterministic; the meter's error is the log's).
    dt : float
        Control period [s].

    Returns
    -------
    Scenario
        Named ``"tension-meter"``.
    """
    del seed
    t, _, _ = _time_grid(duration, dt)
    n = t.size
    zeros = np.zeros((n, 3))
    q = np.zeros((n, 2))
    P_ref = np.tile(_rest(p), (n, 1))
    return Scenario("tension-meter", t, q, q.copy(), P_ref, zeros, zeros.copy())


#: The hand's path of :func:`unhooked_excitation`, per horizontal axis ``(frequency [Hz],
#: amplitude [m])`` at the handle: slow sines out to ≤ 95 mm per axis, ≤ 135 mm from the rest
#: point (the tilts that gravity's shape needs, clear of the 150 mm end stops, which the force
#: sensor does not see), the fastest at 1.3 Hz (its accelerations, ≈ 1 m/s²), where the
#: inclinometer's 20 ms lag is a 9° phase.
UNHOOKED_PATH = (
    ((0.11, 0.055), (0.43, 0.028), (1.10, 0.012)),
    ((0.13, 0.055), (0.47, 0.028), (1.30, 0.012)),
)


def unhooked_excitation(
    p: Params, duration: float = 40.0, seed: int = 0, *, dt: float = DT
) -> Scenario:
    """The Pantograph moved slowly by hand with the drive's cables unhooked.

    The cables are taken off the transmission point (no pretension, no spring force: the
    twin's ``cables_unhooked``), the drums held at 0, and a firm hand (the firm arm, 1.5 kg,
    1500 N/m, 30 N·s/m, with tremor) moves the handle through the force sensor along the
    multi-sine path :data:`UNHOOKED_PATH` (seeded phases) after a 3 s ramp-in.  Only gravity,
    inertia and the joints' damping act against the hand: what the Pantograph's
    identification sees without the pretension (:mod:`uhp.identify.unhooked`).

    Parameters
    ----------
    p : Params
        Sets the rest position of the handle.
    duration : float
        Logged duration [s].
    seed : int
        Seed of the phases and of the tremor.
    dt : float
        Control period [s].

    Returns
    -------
    Scenario
        Named ``"cables-unhooked"``.
    """
    t, _, _ = _time_grid(duration, dt)
    rng = np.random.default_rng([seed, 16])
    phases = sine_phases(UNHOOKED_PATH, rng)

    def path(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return sum_of_sines_at(tt, UNHOOKED_PATH, phases)

    signals = _user_signals(_rest(p), PREROLL, path, tremor_parameters(rng))
    P_ref, V_ref, F_ext = (np.array(a) for a in signals(t))
    q = np.zeros((t.size, 2))
    return Scenario("cables-unhooked", t, q, q.copy(), P_ref, V_ref, F_ext, FIRM_ARM,
                    user_signals=signals, cables_unhooked=True)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# the potentiometers' static calibration against the drum encoders

#: Share of each spring's usable elongation (stroke, potentiometer range, taut cable) that
#: :func:`pot_sweep` covers: a 10 % margin for the PD's tracking error (≤ 12 mrad, 0.1 mm at
#: the spring) and the truth robot's offsets at ``P0``, clear of the ADC's saturation.
POT_SWEEP_SHARE = 0.9
#: Largest inertial torque ``I_m |q̈|`` of :func:`pot_sweep`, as a share of the Coulomb
#: friction ``F_c``: the motor torque is then the spring load plus friction to within a few
#: per cent, so the gear's flank (its backlash) switches where that quasi-static torque does.
POT_SWEEP_INERTIA_SHARE = 0.1
#: [N·m] Largest quasi-static drum torque :func:`pot_sweep` may need (the motor excitation's
#: bound, :data:`MOTOR_EXCITATION_TAU_MAX`, under the drive's 4 N·m peak).
POT_SWEEP_TAU_MAX = MOTOR_EXCITATION_TAU_MAX


def pot_sweep_range(p: Params, pot_range: float = POT_RANGE) -> np.ndarray:
    """Drum angles ``[q_lo, q_hi]`` of each drum's :func:`pot_sweep`, shape (2, 2) [rad].

    With the Pantograph locked at ``P0``, drum ``j``'s springs are affine in its angle,
    ``n_i = n_i0 + s_i r_p1 q_mj`` (spec §2, :func:`uhp.model.drive.spring_elongations`; the
    other drum's springs do not move).  Each of them must stay inside its stroke ``|n| <=
    n_max`` and taut, ``T0 + k_i n_i > 0``; the sensed upper springs (A of drum 1, B of drum
    2) also inside the potentiometer's range ``|n| <= pot_range``.  The range is where all of
    them keep :data:`POT_SWEEP_SHARE` of these limits (nominally ``n_max = pot_range = 30 mm``
    bind, ``T0/k = 32.5 mm`` does not: ``±2.7 rad``, ``±27 mm`` at the potentiometer).

    Parameters
    ----------
    p : Params
        The robot (its ``P0`` offsets ``n_i0``, ``r_p1``, ``n_max``, ``T0``, ``k_S``).
    pot_range : float
        The potentiometers' range ``±pot_range`` [m] (:data:`uhp.model.sensors.POT_RANGE`).

    Raises
    ------
    ValueError
        A drum has no such range around ``q_m = 0`` (a robot strained beyond them at rest).
    """
    P0 = pantograph.P_Tr_from_angles(p, 0.0, 0.0)
    n0 = drive.spring_elongations(p, P0, np.zeros(2))
    slope = drive.spring_elongations(p, P0, np.eye(2)) - n0  # (drum, spring): s_i r_p1 or 0
    k = np.asarray(p.drive.k_S)
    hi = np.full(4, p.drive.n_max)
    lo = -np.minimum(p.drive.n_max, p.drive.T0 / k)
    hi[:2], lo[:2] = np.minimum(hi[:2], pot_range), np.maximum(lo[:2], -pot_range)
    out = np.empty((2, 2))
    for j in range(2):
        moves = slope[j] != 0.0
        ends = (POT_SWEEP_SHARE * np.stack([lo, hi]) - n0)[:, moves] / slope[j, moves]
        out[j] = np.max(np.min(ends, axis=0)), np.min(np.max(ends, axis=0))
        if not out[j, 0] < 0.0 < out[j, 1]:
            raise ValueError(f"drum {j + 1} has no sweep range about q_m = 0: {out[j]} rad")
    return out


def _legs(q_range: np.ndarray) -> list[tuple[int, float, float]]:
    """``(drum, from, to)`` of :func:`pot_sweep`: each drum up, down, up and home in turn."""
    legs = []
    for j, (lo, hi) in enumerate(q_range):
        legs += [(j, 0.0, hi), (j, hi, lo), (j, lo, hi), (j, hi, 0.0)]
    return legs


def pot_sweep(
    p: Params,
    duration: float = 120.0,
    seed: int = 0,
    *,
    dt: float = DT,
    pot_range: float = POT_RANGE,
) -> Scenario:
    """A slow sweep of each upper spring across its potentiometer's range, Pantograph locked.

    The potentiometers' static calibration against the drum encoders: with the Pantograph
    locked at ``P0`` each upper spring's elongation is affine in its own drum's angle
    (:func:`pot_sweep_range`), so a slow sweep of the drum maps ``n_SA`` (``n_SB``) against
    ``q_m1`` (``q_m2``).  Drum 1 goes from 0 up to ``q_hi``, down to ``q_lo``, up to ``q_hi``
    and home to 0 while drum 2 holds at 0, then drum 2 does the same: each direction covers
    the whole range on its own, so the gear's backlash (:attr:`~uhp.twin.truth.TruthRobot.
    backlash`), whose flank follows the motor torque, sits on one branch per direction but
    where the torque ``K q ± F_c`` changes sign (``q ≈ ∓F_c / K``, ``∓0.19 rad`` nominal).

    Each leg is a smoothstep (:func:`ramp`'s shape) whose duration is proportional to its
    length, all legs sharing the duration after the 3 s pre-roll (drums at rest).  The speed
    only has to keep the dynamics out of the motor torque: the elongations are kinematic
    (affine in ``q_m``, whatever the speed), but the flank is set by the torque, and the
    inertial part ``I_m q̈`` is at most :data:`POT_SWEEP_INERTIA_SHARE` of ``F_c`` (the
    120 s default: ``|q̇| <= 0.4`` rad/s, ``I_m |q̈| <= 1.6`` mN·m against ``F_c = 150`` mN·m,
    ``B_m |q̇| <= 8`` mN·m; about 400 samples per millimetre of spring at the fastest).

    Parameters
    ----------
    p : Params
        The robot: the range (:func:`pot_sweep_range`) and the torque check (Eq 19).
    duration : float
        Logged duration [s]; at least what keeps ``I_m |q̈|`` within its share of ``F_c``
        (39 s nominal).
    seed : int
        Unused (the run is deterministic but for the sensors' noise, which is the log's).
    dt : float
        Control period [s].
    pot_range : float
        The potentiometers' range [m].

    Returns
    -------
    Scenario
        Named ``"pot-sweep"``, ``pantograph_locked=True``, nobody at the handle.

    Raises
    ------
    ValueError
        The duration is too short for a slow sweep, or the sweep needs more than
        :data:`POT_SWEEP_TAU_MAX`.
    """
    del seed
    t, _, _ = _time_grid(duration, dt)
    q_range = pot_sweep_range(p, pot_range)
    legs = _legs(q_range)
    length = np.array([abs(b - a) for _, a, b in legs])
    speed = length.sum() / duration  # [rad/s] every leg's mean speed
    qdd_max = POT_SWEEP_INERTIA_SHARE * min(m.F_c / m.I_m for m in p.motors)
    shortest = float(np.sqrt(6.0 * length.sum() ** 2 / (qdd_max * length.min())))
    if duration < shortest:
        raise ValueError(
            f"too fast a sweep (I_m q̈ beyond {POT_SWEEP_INERTIA_SHARE:.0%} of F_c): "
            f"need a duration of at least {shortest:.3g} s"
        )
    q, qd = np.zeros((t.size, 2)), np.zeros((t.size, 2))
    start = 0.0
    for (j, a, b), L in zip(legs, length, strict=True):
        T = L / speed
        inside = (t >= start) & (t < start + T)
        u = (t[inside] - start) / T
        q[inside, j] = a + (b - a) * u * u * (3.0 - 2.0 * u)
        qd[inside, j] = (b - a) * 6.0 * u * (1.0 - u) / T
        q[t >= start + T, j] = b
        start += T
    P0 = np.broadcast_to(pantograph.P_Tr_from_angles(p, 0.0, 0.0), (t.size, 3))
    tau_S = drive.drive_state(p, P0, q).tau_S
    need = motor_torque_required(p, qd, np.gradient(qd, dt, axis=0), tau_S)
    if np.max(np.abs(need)) > POT_SWEEP_TAU_MAX:
        raise ValueError(
            f"the sweep needs {np.max(np.abs(need)):.3g} N·m, more than {POT_SWEEP_TAU_MAX} N·m"
        )
    n = t.size
    P_ref = np.tile(_rest(p), (n, 1))
    zeros = np.zeros((n, 3))
    return Scenario("pot-sweep", t, q, qd, P_ref, zeros, zeros.copy(), pantograph_locked=True)
