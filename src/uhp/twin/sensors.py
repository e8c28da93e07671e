"""Sensor models of the digital twin (spec §6): the true signals sampled at 1 kHz through the
readings of :mod:`uhp.model.sensors`, with drawn errors and noise.

Each model maps the true signal (samples on the leading axis) to what the sensor reports, using
a :class:`~uhp.model.sensors.SensorConfig` (the datasheet) and a ``numpy.random.Generator``:
:func:`encoder`, :func:`potentiometer`, :func:`motor_torque`, :func:`inclinometer`,
:func:`force_sensor` (the datasheet's numbers are in :mod:`uhp.model.sensors`).

The errors fixed for one physical sensor (potentiometer bows, inclinometer biases, force
gains) are a :class:`~uhp.model.sensors.SensorErrors`, drawn once by
:func:`draw_sensor_errors`; each model draws its own if none is given.  Bands ("≤ x") are
uniform in ``±x``; noise is Gaussian and white.  :func:`apply_sensors` turns a dict of true
signals into the log columns of spec §8; :func:`loop_sensors` and :func:`sense_row` sample them
inside the simulator's loop.

A truth robot with backlash (:attr:`~uhp.twin.truth.TruthRobot.backlash`, off by default) adds
the gear's play to what the encoders see (:func:`~uhp.model.sensors.gear_play` of the torque
held over the period before the sample, the torque the gear carries at the sample's time).

Every draw is made whatever the configuration (a disabled error is scaled by zero), so turning
one error off leaves the other errors of a seed unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports)
from ..model import sensors as MS
from ..model.sensors import (
    GEAR_PLAY_TORQUE_WIDTH,
    SAMPLE_PERIOD,
    SPEC_SENSORS,
    SensorConfig,
    SensorErrors,
    bar_tilts,
    encoder_reading,
    first_order_lag,
    force_reading,
    gear_play,
    inclinometer_reading,
    lag_coefficients,
    potentiometer_reading,
    torque_reading,
)
from .truth import TruthRobot

__all__ = [
    "LOG_COLUMNS",
    "InclinometerReading",
    "LoopSensors",
    "apply_sensors",
    "draw_sensor_errors",
    "encoder",
    "force_sensor",
    "ideal_loop_sensors",
    "inclinometer",
    "loop_sensors",
    "measure_torque",
    "motor_torque",
    "potentiometer",
    "sense_row",
]

#: The log columns of spec §8 that :func:`apply_sensors` writes, in order.
LOG_COLUMNS = (
    "t", "q_m1", "q_m2", "n_SA", "n_SB", "tau_m1", "tau_m2",
    "incl_x", "incl_y", "F_Cn_x", "F_Cn_y", "F_Cn_z",
)  # fmt: skip


def draw_sensor_errors(rng: np.random.Generator, config: SensorConfig) -> SensorErrors:
    """Draw the fixed errors of one sensor set, uniform in their bands (spec §6).

    Seven uniform draws in ``[-1, 1)``, in this order: the two potentiometer bows
    (``n_SA``, ``n_SB``), the two inclinometer biases (``x``, ``y``), the three force gains
    (``x, y, z``); each is scaled by its band of ``config``.
    """
    u = rng.uniform(-1.0, 1.0, 7)
    return SensorErrors(
        pot_bow=config.pot_bow_max * u[0:2],
        incl_bias=config.incl_bias_max * u[2:4],
        force_gain=1.0 + config.force_gain_error_max * u[4:7],
    )


def encoder(q_m_true: np.ndarray, config: SensorConfig = SPEC_SENSORS) -> np.ndarray:
    """Drum angle from the motor encoder: ``q_m`` rounded to the count grid [rad] (spec §6).

    Parameters
    ----------
    q_m_true : array_like, shape (...)
        True drum angles [rad] (any shape, e.g. ``(N, 2)``), zero at the count origin.
    config : SensorConfig
        ``encoder_step = 2π / 52 000`` rad nominal; no rounding if ``encoder_quantise`` is off.

    Returns
    -------
    ndarray, shape (...)
        Measured drum angles [rad].  The encoder has no noise: it is deterministic.
    """
    q = np.asarray(q_m_true, dtype=float)
    return encoder_reading(q, config.encoder_step, config.encoder_quantise)


def potentiometer(
    n_true: np.ndarray,
    rng: np.random.Generator,
    config: SensorConfig = SPEC_SENSORS,
    bow: float | None = None,
) -> np.ndarray:
    """Spring elongation from a linear potentiometer and its 12-bit ADC (spec §6).

    The chain is: static bow ``b·(1 - (n/R)²)`` (``R = pot_range``, ``|b| <= 0.1 %`` of the
    span ``2R`` = 60 µm, fixed per sensor), plus white noise (σ = 20 µm), saturation at
    ``±R`` and mid-tread quantisation ``LSB·round(n/LSB)`` with ``LSB = 2R / 2**12`` =
    14.6 µm and codes ``-2048 .. 2047`` (so 0 is a code and the range is ``[-R, R - LSB]``).

    Parameters
    ----------
    n_true : array_like, shape (N,) or (...)
        True elongation of one spring [m]; samples on the leading axis.
    rng : numpy.random.Generator
        Source of the noise (one normal per sample, always drawn) and of the bow if ``bow`` is
        None (one uniform, drawn first).
    config : SensorConfig
    bow : float, optional
        The sensor's bow amplitude ``b`` [m]; drawn uniform in ``±config.pot_bow_max`` if None.

    Returns
    -------
    ndarray, same shape as ``n_true``
        Measured elongation [m].
    """
    n = np.asarray(n_true, dtype=float)
    if bow is None:
        bow = config.pot_bow_max * rng.uniform(-1.0, 1.0)
    noise = rng.standard_normal(n.shape)
    return potentiometer_reading(n, bow, noise, *_pot_constants(config))


def _pot_constants(config: SensorConfig) -> tuple[float, float, float, float, bool]:
    """``R, std, lsb, half_codes, quantise`` of :func:`potentiometer_reading`."""
    half_codes = float(2 ** (config.adc_bits - 1))
    return config.pot_range, config.pot_noise_std, config.adc_step, half_codes, config.pot_quantise


def motor_torque(
    tau_m_true: np.ndarray,
    rng: np.random.Generator,
    config: SensorConfig,
    robot: TruthRobot,
) -> np.ndarray:
    """Drum torque as the drive reports it, from the measured motor current (spec §2, §6).

    The motor draws ``i = tau_true / (N·eta·k_t_true)``; the drive measures ``i`` with white
    noise (σ = 10 mA) and reports ``tau_m = N·eta·k_t_nominal·i_measured``.  The reported
    torque is thus ``(k_t_nominal / k_t_true)·tau_true`` plus noise of σ
    ``N·eta·k_t_nominal·10 mA`` (≈ 6.4 mN·m nominal): a ``k_t`` error is a gain error.

    Parameters
    ----------
    tau_m_true : array_like, shape (...)
        True drum torque of the motors [N·m], e.g. ``(N, 2)``.
    rng : numpy.random.Generator
        Source of the current noise (one normal per element).
    config : SensorConfig
    robot : TruthRobot
        Supplies ``k_t_true``, ``k_t_nominal`` and ``N_gear``, ``eta_gear`` (no tolerance).
        The gain error comes from the robot, not from the config: the nominal robot
        (``truth_params(p, None)``) has none.

    Returns
    -------
    ndarray, same shape as ``tau_m_true``
        Reported drum torque [N·m].
    """
    tau = np.asarray(tau_m_true, dtype=float)
    noise = rng.standard_normal(tau.shape)
    # N·eta·k_t_nom·(tau/(N·eta·k_t_true) + i_noise), arranged so that equal k_t give tau exactly.
    scale = _current_noise_torque(robot, config)
    return torque_reading(tau, robot.k_t_gain, scale, noise)


def _current_noise_torque(robot: TruthRobot, config: SensorConfig) -> np.ndarray:
    """Each drum's reported-torque noise ``N·eta·k_t_nominal·σ_i`` (2,) [N·m]."""
    N_eta = np.array([m.N_gear * m.eta_gear for m in robot.params.motors])
    return N_eta * np.asarray(robot.k_t_nominal) * config.current_noise_std


class InclinometerReading(NamedTuple):
    """The two inclinometer axes [rad], each ``(N,)`` (spec §6 conventions)."""

    incl_x: np.ndarray  #: rotation about world x, ``-asin(ê_y)`` (= -phi1)
    incl_y: np.ndarray  #: rotation about world y, ``atan2(ê_x, ê_z)`` (= alpha)


def inclinometer(
    alpha: np.ndarray,
    phi1: np.ndarray,
    dt: float,
    rng: np.random.Generator,
    config: SensorConfig = SPEC_SENSORS,
    bias: np.ndarray | None = None,
) -> InclinometerReading:
    """Two-axis inclinometer on the actuated bar (spec §6).

    The bar direction ``ê = (P_E - P_Tr)/l3 = (cos phi1 sin alpha, sin phi1, cos phi1 cos
    alpha)`` (spec §3) gives the true tilts ``incl_y = atan2(ê_x, ê_z)`` (= alpha) and
    ``incl_x = -asin(ê_y)`` (= -phi1).  Each axis then passes a first-order lag (20 ms,
    :func:`first_order_lag`, starting at its first true value), gets its bias (uniform in
    ±0.05°, fixed per sensor) and white noise (σ = 0.01°), added after the lag because it is
    electrical.

    Parameters
    ----------
    alpha, phi1 : array_like, shape (N,)
        True Pantograph coordinates [rad], uniformly sampled.
    dt : float
        Sample period [s].
    rng : numpy.random.Generator
        Source of the bias if ``bias`` is None (two uniforms, drawn first: x then y) and of the
        noise (normals of shape ``(N, 2)``).
    config : SensorConfig
    bias : array_like, shape (2,), optional
        Biases of ``(incl_x, incl_y)`` [rad].

    Returns
    -------
    InclinometerReading
        ``incl_x``, ``incl_y`` [rad], each ``(N,)``.
    """
    a, f = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(phi1, float))
    true = np.stack(bar_tilts(a, f), -1)
    if bias is None:
        bias = config.incl_bias_max * rng.uniform(-1.0, 1.0, 2)
    noise = rng.standard_normal(true.shape)
    out = first_order_lag(true, dt, config.incl_time_constant)
    out = inclinometer_reading(out, np.asarray(bias, float), config.incl_noise_std, noise)
    return InclinometerReading(incl_x=out[..., 0], incl_y=out[..., 1])


def force_sensor(
    F_Cn_true: np.ndarray,
    rng: np.random.Generator,
    config: SensorConfig = SPEC_SENSORS,
    gain: np.ndarray | None = None,
) -> np.ndarray:
    """Handle force from the 6-axis force sensor, world frame (spec §6).

    ``F_measured = gain ⊙ F_true + noise`` per axis, with gains ``1 + e``, ``|e| <= 1 %``
    (fixed per sensor) and white noise σ = 0.04 N.

    Parameters
    ----------
    F_Cn_true : array_like, shape (..., 3)
        True force of the user on the handle [N].
    rng : numpy.random.Generator
        Source of the gains if ``gain`` is None (three uniforms, drawn first) and of the noise.
    config : SensorConfig
    gain : array_like, shape (3,), optional
        The sensor's per-axis gains [-].

    Returns
    -------
    ndarray, shape (..., 3)
        Measured force [N].
    """
    F = np.asarray(F_Cn_true, dtype=float)
    if gain is None:
        gain = 1.0 + config.force_gain_error_max * rng.uniform(-1.0, 1.0, 3)
    noise = rng.standard_normal(F.shape)
    return force_reading(F, np.asarray(gain, float), config.force_noise_std, noise)


def _sample_period(t: np.ndarray | None, dt: float | None) -> float:
    if t is not None and t.size > 1:
        steps = np.diff(t)
        h = float(np.median(steps)) if dt is None else dt
        # Uniform sampling within 1e-6 of a period (the lag's discretisation assumes it).
        if not np.all(np.abs(steps - h) <= 1e-6 * h):
            raise ValueError(
                f"samples are not uniformly spaced at dt = {h} s (the sensors sample "
                "synchronously at a fixed rate)"
            )
        return h
    return SAMPLE_PERIOD if dt is None else dt


def apply_sensors(
    truth: Mapping[str, np.ndarray],
    rng: np.random.Generator,
    config: SensorConfig = SPEC_SENSORS,
    dt: float | None = None,
    robot: TruthRobot | None = None,
    *,
    errors: SensorErrors | None = None,
) -> dict[str, np.ndarray]:
    """Map true signals to the measured log columns of spec §8.

    Parameters
    ----------
    truth : mapping of str to ndarray
        True signals, N samples each: ``t`` (N,) [s], ``q_m`` (N, 2) [rad], ``n_SA``, ``n_SB``
        (N,) [m]; optional ``tau_m`` (N, 2) [N·m], ``alpha`` and ``phi1`` (N,) [rad] (both or
        neither), ``F_Cn`` (N, 3) [N].  Absent optional signals give no columns.
    rng : numpy.random.Generator
        The only source of randomness.  The sensor errors are drawn first (unless ``errors``
        is given), then one independent child generator per channel in the fixed order
        encoder, ``n_SA``, ``n_SB``, torque, inclinometer, force (``Generator.spawn``); so a
        channel's noise does not depend on which other channels are present.
    config : SensorConfig
    dt : float, optional
        Sample period [s]; inferred from ``t`` if None.  ``t`` must be uniformly spaced.
    robot : TruthRobot, optional
        Needed for ``tau_m`` (``k_t_true``, ``k_t_nominal``, ``N·eta``).  With backlash, the
        encoders read ``q_m`` plus the play of the torque ``tau_m`` of the row before (zero
        before the first row), which then must be given.
    errors : SensorErrors, optional
        The fixed sensor errors; drawn by :func:`draw_sensor_errors` if None.

    Returns
    -------
    dict of str to ndarray
        ``t, q_m1, q_m2, n_SA, n_SB`` and, when their true signals are given, ``tau_m1,
        tau_m2``, ``incl_x, incl_y``, ``F_Cn_x, F_Cn_y, F_Cn_z``; each (N,), SI units, in the
        order of :data:`LOG_COLUMNS`.

    Raises
    ------
    KeyError
        A required signal is missing.
    ValueError
        Shapes disagree, ``t`` is not uniform, ``tau_m`` is given without ``robot``, or a
        robot with backlash comes without ``tau_m``.
    """
    for key in ("t", "q_m", "n_SA", "n_SB"):
        if key not in truth:
            raise KeyError(f"true signal {key!r} is missing")
    t = np.asarray(truth["t"], dtype=float)
    N = t.shape[0]

    def get(key: str, shape: tuple[int, ...]) -> np.ndarray:
        v = np.asarray(truth[key], dtype=float)
        if v.shape != (N, *shape):
            raise ValueError(f"true signal {key!r} has shape {v.shape}, expected {(N, *shape)}")
        return v

    if errors is None:
        errors = draw_sensor_errors(rng, config)
    enc_rng, a_rng, b_rng, tau_rng, incl_rng, force_rng = rng.spawn(6)
    del enc_rng  # the encoder is deterministic; kept so the channel order is fixed
    h = _sample_period(t, dt)

    q_m = get("q_m", (2,))
    if robot is not None and any(robot.backlash):
        if "tau_m" not in truth:
            raise ValueError("a robot with backlash needs tau_m (the play follows the torque)")
        tau_gear = np.concatenate([np.zeros((min(N, 1), 2)), get("tau_m", (2,))[:-1]])
        q_m = q_m + gear_play(tau_gear, np.asarray(robot.backlash), GEAR_PLAY_TORQUE_WIDTH)
    q = encoder(q_m, config)
    out: dict[str, np.ndarray] = {
        "t": t.copy(),
        "q_m1": q[:, 0],
        "q_m2": q[:, 1],
        "n_SA": potentiometer(get("n_SA", ()), a_rng, config, bow=float(errors.pot_bow[0])),
        "n_SB": potentiometer(get("n_SB", ()), b_rng, config, bow=float(errors.pot_bow[1])),
    }
    if "tau_m" in truth:
        if robot is None:
            raise ValueError("tau_m needs the robot (k_t_true, k_t_nominal, N·eta)")
        tau = motor_torque(get("tau_m", (2,)), tau_rng, config, robot)
        out["tau_m1"], out["tau_m2"] = tau[:, 0], tau[:, 1]
    if ("alpha" in truth) != ("phi1" in truth):
        raise ValueError("the inclinometer needs both alpha and phi1")
    if "alpha" in truth:
        incl = inclinometer(
            get("alpha", ()), get("phi1", ()), h, incl_rng, config, bias=errors.incl_bias
        )
        out["incl_x"], out["incl_y"] = incl.incl_x, incl.incl_y
    if "F_Cn" in truth:
        F = force_sensor(get("F_Cn", (3,)), force_rng, config, gain=errors.force_gain)
        out["F_Cn_x"], out["F_Cn_y"], out["F_Cn_z"] = F[:, 0], F[:, 1], F[:, 2]
    return out


# ---------------------------------------------------------------------------------------------
# In-loop sampling: the same models, sample by sample inside the simulator (controller hook)

#: Index of each reading in a row of :data:`LOG_COLUMNS` (the simulator's readings record).
R_T, R_Q1, R_Q2, R_NA, R_NB, R_TAU1, R_TAU2, R_IX, R_IY, R_FX, R_FY, R_FZ = range(12)


class LoopSensors(NamedTuple):
    """Everything :func:`sense_row` needs for a run of ``N`` samples (built by
    :func:`loop_sensors`): the fixed errors, the constants of each model, and the standard
    normal noise of every sample, pre-drawn so that a run's readings do not depend on what a
    controller does."""

    enc_step: float
    enc_quantise: bool
    pot: tuple[float, float, float, float, bool]  #: :func:`_pot_constants`
    bow: tuple[float, float]  #: potentiometer bows of n_SA, n_SB [m]
    tau_gain: tuple[float, float]  #: k_t_nominal / k_t_true per drum [-]
    tau_scale: tuple[float, float]  #: N eta k_t_nominal sigma_i per drum [N m]
    lag: tuple[float, float, float]  #: :func:`lag_coefficients`
    incl_bias: tuple[float, float]  #: [rad]
    incl_std: float  #: [rad]
    force_gain: tuple[float, float, float]  #: [-]
    force_std: float  #: [N]
    noise_nA: np.ndarray  #: (N,)
    noise_nB: np.ndarray  #: (N,)
    noise_tau: np.ndarray  #: (N, 2)
    noise_incl: np.ndarray  #: (N, 2)
    noise_F: np.ndarray  #: (N, 3)
    backlash: tuple[float, float] = (0.0, 0.0)  #: gear backlash of each drum [rad]
    play_width: float = GEAR_PLAY_TORQUE_WIDTH  #: :func:`gear_play`'s ``tau_w`` [N m]


def loop_sensors(
    config: SensorConfig,
    rng: np.random.Generator,
    n_rows: int,
    n_preroll: int = 0,
    robot: TruthRobot | None = None,
    *,
    dt: float = SAMPLE_PERIOD,
    errors: SensorErrors | None = None,
) -> LoopSensors:
    """The sensors of one run, for :func:`uhp.twin.simulator.simulate`'s loop.

    The streams are those of :func:`apply_sensors`: the fixed errors are drawn from ``rng``
    first (unless given), then one child generator per channel (``Generator.spawn``, in the
    order encoder, ``n_SA``, ``n_SB``, torque, inclinometer, force) draws the noise of the
    ``n_rows - n_preroll`` logged samples; the ``n_preroll`` samples before them draw theirs
    from a second set of children, so that the logged window's noise is the same whatever the
    pre-roll.  Without ``robot`` the torque reading has no gain error (``k_t`` nominal) and
    the gears no backlash.
    """
    if errors is None:
        errors = draw_sensor_errors(rng, config)
    n_log = n_rows - n_preroll
    if n_preroll < 0 or n_log < 0:
        raise ValueError(f"need 0 <= n_preroll <= n_rows, got {n_preroll} and {n_rows}")
    logged = rng.spawn(6)[1:]
    pre = rng.spawn(6)[1:]

    def draw(i: int, shape: tuple[int, ...]) -> np.ndarray:
        before = pre[i].standard_normal((n_preroll, *shape))
        return np.concatenate([before, logged[i].standard_normal((n_log, *shape))])

    if robot is None:
        gain, scale = np.ones(2), np.zeros(2)
    else:
        gain, scale = robot.k_t_gain, _current_noise_torque(robot, config)
    return LoopSensors(
        enc_step=config.encoder_step,
        enc_quantise=config.encoder_quantise,
        pot=_pot_constants(config),
        bow=(float(errors.pot_bow[0]), float(errors.pot_bow[1])),
        tau_gain=(float(gain[0]), float(gain[1])),
        tau_scale=(float(scale[0]), float(scale[1])),
        lag=lag_coefficients(dt, config.incl_time_constant),
        incl_bias=(float(errors.incl_bias[0]), float(errors.incl_bias[1])),
        incl_std=config.incl_noise_std,
        force_gain=tuple(float(g) for g in errors.force_gain),
        force_std=config.force_noise_std,
        noise_nA=draw(0, ()),
        noise_nB=draw(1, ()),
        noise_tau=draw(2, (2,)),
        noise_incl=draw(3, (2,)),
        noise_F=draw(4, (3,)),
        backlash=(0.0, 0.0) if robot is None else robot.backlash,
    )


def ideal_loop_sensors(n_rows: int) -> LoopSensors:
    """Perfect in-loop sensors for ``n_rows`` samples: the readings are the true signals."""
    z1, z2, z3 = np.zeros(n_rows), np.zeros((n_rows, 2)), np.zeros((n_rows, 3))
    return LoopSensors(
        enc_step=1.0, enc_quantise=False, pot=(1.0, 0.0, 1.0, 1.0, False), bow=(0.0, 0.0),
        tau_gain=(1.0, 1.0), tau_scale=(0.0, 0.0), lag=(0.0, 1.0, 0.0), incl_bias=(0.0, 0.0),
        incl_std=0.0,
        force_gain=(1.0, 1.0, 1.0), force_std=0.0, noise_nA=z1, noise_nB=z1.copy(),
        noise_tau=z2, noise_incl=z2.copy(), noise_F=z3,
    )  # fmt: skip


@numba.njit(cache=True, inline="always")
def sense_row(k, q1, q2, nA, nB, alpha, phi1, F, tau_prev, g1, g2, lag, S, out):
    """Readings of sample ``k`` into ``out`` (:data:`LOG_COLUMNS` order, ``t`` left to the
    caller) from the true signals at the sample's time.

    ``F`` (3,) is the true handle force, ``tau_prev`` (2,) the torque reading of the previous
    period, ``(g1, g2)`` the true torque held over it (through the gears; 0 before the first:
    only a robot with backlash uses it), ``lag`` (4,) the inclinometer state ``(y_x, y_y,
    u_x, u_y)`` of the previous sample, updated here (NaN before the first sample: the lag
    starts at its steady state).
    """
    # (without backlash q is left alone, not given a signed zero: the default run's bits)
    if S.backlash[0] != 0.0:
        q1 = q1 + MS.inline.gear_play(g1, S.backlash[0], S.play_width)
    if S.backlash[1] != 0.0:
        q2 = q2 + MS.inline.gear_play(g2, S.backlash[1], S.play_width)
    out[R_Q1] = MS.inline.encoder_reading(q1, S.enc_step, S.enc_quantise)
    out[R_Q2] = MS.inline.encoder_reading(q2, S.enc_step, S.enc_quantise)
    R, std, lsb, half, quant = S.pot
    out[R_NA] = MS.inline.potentiometer_reading(
        nA, S.bow[0], S.noise_nA[k], R, std, lsb, half, quant
    )
    out[R_NB] = MS.inline.potentiometer_reading(
        nB, S.bow[1], S.noise_nB[k], R, std, lsb, half, quant
    )
    out[R_TAU1] = tau_prev[0]
    out[R_TAU2] = tau_prev[1]
    ux, uy = MS.inline.bar_tilts(alpha, phi1)
    if np.isnan(lag[0]):
        lag[0], lag[1], lag[2], lag[3] = ux, uy, ux, uy
    a, b0, b1 = S.lag
    lag[0] = MS.inline.lag_step(lag[0], ux, lag[2], a, b0, b1)
    lag[1] = MS.inline.lag_step(lag[1], uy, lag[3], a, b0, b1)
    lag[2], lag[3] = ux, uy
    out[R_IX] = MS.inline.inclinometer_reading(
        lag[0], S.incl_bias[0], S.incl_std, S.noise_incl[k, 0]
    )
    out[R_IY] = MS.inline.inclinometer_reading(
        lag[1], S.incl_bias[1], S.incl_std, S.noise_incl[k, 1]
    )
    for j in range(3):
        out[R_FX + j] = MS.inline.force_reading(F[j], S.force_gain[j], S.force_std, S.noise_F[k, j])


@numba.njit(cache=True, inline="always")
def measure_torque(k, tau1, tau2, S):
    """The drive's report of the torque ``(tau1, tau2)`` held over period ``k`` [N·m]."""
    return (
        MS.inline.torque_reading(tau1, S.tau_gain[0], S.tau_scale[0], S.noise_tau[k, 0]),
        MS.inline.torque_reading(tau2, S.tau_gain[1], S.tau_scale[1], S.noise_tau[k, 1]),
    )
