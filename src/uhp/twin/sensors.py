"""Sensor models of the digital twin (spec §6), sampled synchronously at 1 kHz.

Each model maps the true signal (samples on the leading axis) to what the sensor reports, using
a :class:`SensorConfig` (the spec's numbers) and a ``numpy.random.Generator``:

==================  ======================================================================
signal              model (spec §6)
==================  ======================================================================
``q_m1, q_m2``      :func:`encoder`: 500 CPT quadrature (2000 counts/rev at the motor) x 26
                    at the drum = 52 000 counts/rev, rounded to the count grid
``n_SA, n_SB``      :func:`potentiometer`: static bow ≤ 0.1 % of the 60 mm span, white noise
                    σ = 20 µm, saturation at ±30 mm, 12-bit ADC
``tau_m1, tau_m2``  :func:`motor_torque`: current ``tau / (N·eta·k_t_true)`` plus noise
                    σ = 10 mA, reported as ``N·eta·k_t_nominal·i`` (the ``k_t`` gain error)
``incl_x, incl_y``  :func:`inclinometer`: first-order lag 20 ms, bias ≤ 0.05° per axis, noise
                    σ = 0.01°
``F_Cn_x/y/z``      :func:`force_sensor`: gain error ≤ 1 % per axis, noise σ = 0.04 N
==================  ======================================================================

The errors fixed for one physical sensor (potentiometer bows, inclinometer biases, force
gains) are a :class:`SensorErrors`, drawn once by :func:`draw_sensor_errors`; each model draws
its own if none is given.  Bands ("≤ x") are uniform in ``±x``; noise is Gaussian and white.
:func:`apply_sensors` turns a dict of true signals into the log columns of spec §8.

Every draw is made whatever the configuration (a disabled error is scaled by zero), so turning
one error off leaves the other errors of a seed unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from .truth import TruthRobot

__all__ = [
    "ADC_BITS",
    "CURRENT_NOISE_STD",
    "ENCODER_CPT",
    "ENCODER_EDGES",
    "ENCODER_GEAR",
    "FORCE_GAIN_ERROR_MAX",
    "FORCE_NOISE_STD",
    "IDEAL_SENSORS",
    "INCL_BIAS_MAX",
    "INCL_NOISE_STD",
    "INCL_TIME_CONSTANT",
    "LOG_COLUMNS",
    "POT_NOISE_STD",
    "POT_NONLINEARITY_FS",
    "POT_RANGE",
    "SAMPLE_PERIOD",
    "SPEC_SENSORS",
    "InclinometerReading",
    "LoopSensors",
    "SensorConfig",
    "SensorErrors",
    "apply_sensors",
    "draw_sensor_errors",
    "encoder",
    "first_order_lag",
    "force_sensor",
    "ideal_loop_sensors",
    "inclinometer",
    "loop_sensors",
    "measure_torque",
    "motor_torque",
    "potentiometer",
    "sense_row",
]

# Spec §6 numbers, SI units.
SAMPLE_PERIOD = 1e-3  #: [s] all sensors sampled synchronously at 1 kHz
ENCODER_CPT = 500  #: [counts/rev] motor encoder cycles per turn of the motor
ENCODER_EDGES = 4  #: [-] quadrature decoding: 4 edges per cycle -> 2000 counts/rev at the motor
ENCODER_GEAR = 26.0  #: [-] gearhead, motor turns per drum turn (x26 at the drum)
POT_RANGE = 0.030  #: [m] linear potentiometer range ±30 mm (span 60 mm = "FS")
ADC_BITS = 12  #: [bit] potentiometer ADC
POT_NOISE_STD = 20e-6  #: [m] potentiometer white noise σ = 20 µm
POT_NONLINEARITY_FS = 1e-3  #: [-] static nonlinearity ±0.1 % FS (FS = 60 mm span: ≤ 60 µm)
CURRENT_NOISE_STD = 10e-3  #: [A] motor current noise σ = 10 mA
INCL_NOISE_STD = math.radians(0.01)  #: [rad] inclinometer noise σ = 0.01°
INCL_BIAS_MAX = math.radians(0.05)  #: [rad] inclinometer bias ≤ 0.05° per axis
INCL_TIME_CONSTANT = 0.020  #: [s] inclinometer first-order lag, 20 ms
FORCE_NOISE_STD = 0.04  #: [N] force sensor noise σ = 0.04 N per axis
FORCE_GAIN_ERROR_MAX = 0.01  #: [-] force sensor gain error ≤ 1 % per axis

#: The log columns of spec §8 that :func:`apply_sensors` writes, in order.
LOG_COLUMNS = (
    "t", "q_m1", "q_m2", "n_SA", "n_SB", "tau_m1", "tau_m2",
    "incl_x", "incl_y", "F_Cn_x", "F_Cn_y", "F_Cn_z",
)  # fmt: skip


@dataclass(frozen=True)
class SensorConfig:
    """Sensor specifications (defaults: spec §6).  All values SI.

    Attributes
    ----------
    encoder_cpt : int
        Encoder cycles per motor turn [counts/rev].
    encoder_edges : int
        Counts per cycle (4 for quadrature) [-].
    encoder_gear : float
        Motor turns per drum turn [-].
    encoder_quantise : bool
        Round the drum angle to the count grid.
    pot_range : float
        Potentiometer range ``±pot_range`` [m]; its span ``2·pot_range`` is the full scale.
    adc_bits : int
        Potentiometer ADC resolution [bit].
    pot_quantise : bool
        Saturate at the range and quantise to the ADC grid.
    pot_noise_std : float
        Potentiometer white noise σ [m].
    pot_nonlinearity : float
        Largest static bow as a fraction of the span [-].
    current_noise_std : float
        Motor current noise σ [A].
    incl_noise_std : float
        Inclinometer noise σ per axis [rad].
    incl_bias_max : float
        Inclinometer bias band ``±incl_bias_max`` per axis [rad].
    incl_time_constant : float
        Inclinometer first-order lag [s]; 0 means no lag.
    force_noise_std : float
        Force sensor noise σ per axis [N].
    force_gain_error_max : float
        Force sensor gain error band ``±force_gain_error_max`` per axis [-].
    """

    encoder_cpt: int = ENCODER_CPT
    encoder_edges: int = ENCODER_EDGES
    encoder_gear: float = ENCODER_GEAR
    encoder_quantise: bool = True
    pot_range: float = POT_RANGE
    adc_bits: int = ADC_BITS
    pot_quantise: bool = True
    pot_noise_std: float = POT_NOISE_STD
    pot_nonlinearity: float = POT_NONLINEARITY_FS
    current_noise_std: float = CURRENT_NOISE_STD
    incl_noise_std: float = INCL_NOISE_STD
    incl_bias_max: float = INCL_BIAS_MAX
    incl_time_constant: float = INCL_TIME_CONSTANT
    force_noise_std: float = FORCE_NOISE_STD
    force_gain_error_max: float = FORCE_GAIN_ERROR_MAX

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool):
                continue
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"SensorConfig.{f.name} must be finite and >= 0, got {v!r}")
        for name in ("encoder_cpt", "encoder_edges", "encoder_gear", "pot_range", "adc_bits"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SensorConfig.{name} must be positive")

    @classmethod
    def noiseless(cls, quantise: bool = False) -> SensorConfig:
        """Every error off: no noise, bias, bow, gain error or lag.

        Parameters
        ----------
        quantise : bool
            Keep the encoder and ADC quantisation (and the ADC's saturation); without it the
            sensors report the true signals exactly.
        """
        return cls(
            encoder_quantise=quantise,
            pot_quantise=quantise,
            pot_noise_std=0.0,
            pot_nonlinearity=0.0,
            current_noise_std=0.0,
            incl_noise_std=0.0,
            incl_bias_max=0.0,
            incl_time_constant=0.0,
            force_noise_std=0.0,
            force_gain_error_max=0.0,
        )

    @property
    def encoder_counts_per_rev(self) -> float:
        """Counts per drum turn, ``cpt · edges · gear`` (52 000 nominal) [counts/rev]."""
        return self.encoder_cpt * self.encoder_edges * self.encoder_gear

    @property
    def encoder_step(self) -> float:
        """Drum angle of one count, ``2π / counts_per_rev`` [rad]."""
        return 2.0 * math.pi / self.encoder_counts_per_rev

    @property
    def adc_step(self) -> float:
        """Potentiometer LSB, ``2·pot_range / 2**adc_bits`` (14.6 µm nominal) [m]."""
        return 2.0 * self.pot_range / 2**self.adc_bits

    @property
    def pot_bow_max(self) -> float:
        """Largest bow, ``pot_nonlinearity · 2·pot_range`` (60 µm nominal) [m]."""
        return self.pot_nonlinearity * 2.0 * self.pot_range


#: The sensors of spec §6.
SPEC_SENSORS = SensorConfig()
#: Perfect sensors: they report the true signals (the twin's zero-error test).
IDEAL_SENSORS = SensorConfig.noiseless()


class SensorErrors(NamedTuple):
    """The errors fixed for one set of physical sensors (drawn by :func:`draw_sensor_errors`).

    Attributes
    ----------
    pot_bow : ndarray, shape (2,)
        Bow amplitudes of the ``n_SA``, ``n_SB`` potentiometers [m] (signed, ``|.| <=
        pot_bow_max``).
    incl_bias : ndarray, shape (2,)
        Inclinometer biases of ``incl_x``, ``incl_y`` [rad].
    force_gain : ndarray, shape (3,)
        Force sensor gains ``1 + error`` per world axis [-].
    """

    pot_bow: np.ndarray
    incl_bias: np.ndarray
    force_gain: np.ndarray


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


# ---------------------------------------------------------------------------------------------
# The sensor formulas, written once as elementwise arithmetic: the NumPy models below call them
# on arrays, and the simulator's loop calls their compiled copies (``_c`` suffix) sample by
# sample (:func:`sense_row`).


def encoder_reading(q: np.ndarray, step: float, quantise: bool) -> np.ndarray:
    """Encoder count grid: ``step·round(q/step)`` [rad], or ``q`` unquantised (spec §6)."""
    return np.round(q / step) * step if quantise else q + 0.0


def potentiometer_reading(n, bow, noise, R, std, lsb, half_codes, quantise):
    """Potentiometer chain of :func:`potentiometer` for standard-normal ``noise`` [m]."""
    x = np.minimum(np.maximum(n / R, -1.0), 1.0)
    out = n + bow * (1.0 - x * x) + std * noise
    if quantise:
        codes = np.minimum(np.maximum(np.round(out / lsb), -half_codes), half_codes - 1.0)
        out = codes * lsb
    return out


def torque_reading(tau, gain, scale, noise):
    """Reported drum torque ``gain·tau + scale·noise`` [N·m] (:func:`motor_torque`)."""
    return gain * tau + scale * noise


def lag_coefficients(dt: float, tau: float) -> tuple[float, float, float]:
    """``(a, b0, b1)`` of the exact first-order-hold lag ``y[k] = a y[k-1] + b0 u[k] + b1
    u[k-1]`` (:func:`first_order_lag`); ``(0, 1, 0)`` for ``tau = 0`` (no lag)."""
    if tau == 0.0:
        return 0.0, 1.0, 0.0
    a = math.exp(-dt / tau)
    g = (tau / dt) * (1.0 - a)
    return a, 1.0 - g, g - a


def lag_step(y_prev, u, u_prev, a, b0, b1):
    """One step of the lag of :func:`lag_coefficients` (in the order of the transposed direct
    form, so that a loop of it and :func:`scipy.signal.lfilter` agree to rounding)."""
    return b0 * u + (b1 * u_prev + a * y_prev)


def bar_tilts(alpha, phi1):
    """True inclinometer angles ``(incl_x, incl_y) = (-asin(ê_y), atan2(ê_x, ê_z))`` [rad] of
    the bar direction ``ê = (cos phi1 sin alpha, sin phi1, cos phi1 cos alpha)`` (spec §6)."""
    cf = np.cos(phi1)
    ey = np.minimum(np.maximum(np.sin(phi1), -1.0), 1.0)
    return -np.arcsin(ey), np.arctan2(cf * np.sin(alpha), cf * np.cos(alpha))


def inclinometer_reading(lagged, bias, std, noise):
    """Inclinometer axis: the lagged tilt plus its bias and white noise [rad]
    (:func:`inclinometer`)."""
    return lagged + bias + std * noise


def force_reading(F, gain, std, noise):
    """Force sensor ``gain·F + std·noise`` per axis [N] (:func:`force_sensor`)."""
    return gain * F + std * noise


_JIT = numba.njit(cache=True, inline="always")
encoder_reading_c = _JIT(encoder_reading)
potentiometer_reading_c = _JIT(potentiometer_reading)
torque_reading_c = _JIT(torque_reading)
lag_step_c = _JIT(lag_step)
bar_tilts_c = _JIT(bar_tilts)
inclinometer_reading_c = _JIT(inclinometer_reading)
force_reading_c = _JIT(force_reading)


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


def first_order_lag(u: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order lag ``tau·ẏ + y = u`` on uniformly sampled ``u``, discretised exactly.

    Exact for an input that is linear between samples (first-order hold):
    ``y[k] = a·y[k-1] + b0·u[k] + b1·u[k-1]`` with ``a = exp(-dt/tau)``,
    ``b0 = 1 - (tau/dt)(1 - a)``, ``b1 = (tau/dt)(1 - a) - a``.  The initial state is the
    steady state at ``u[0]`` (``y[0] = u[0]``), so a constant input gives no start transient.

    Parameters
    ----------
    u : array_like, shape (N, ...)
        Input samples, time on the leading axis.
    dt : float
        Sample period [s].
    tau : float
        Time constant [s]; ``0`` returns a copy of ``u``.

    Returns
    -------
    ndarray, shape (N, ...)
    """
    x = np.asarray(u, dtype=float)
    if tau == 0.0 or x.shape[0] == 0:
        return x.copy()
    flat = np.ascontiguousarray(x.reshape(x.shape[0], -1))
    return _lag_filter(flat, *lag_coefficients(dt, tau)).reshape(x.shape)


@numba.njit(cache=True)
def _lag_filter(u, a, b0, b1):
    """:func:`lag_step` over the rows of ``u`` (N, k), from the steady state at ``u[0]``."""
    y = np.empty_like(u)
    for j in range(u.shape[1]):
        y_prev = u_prev = u[0, j]  # steady state at the first sample: no start transient
        for k in range(u.shape[0]):
            y_prev = lag_step_c(y_prev, u[k, j], u_prev, a, b0, b1)
            y[k, j] = y_prev
            u_prev = u[k, j]
    return y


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
        Needed for ``tau_m`` (``k_t_true``, ``k_t_nominal``, ``N·eta``).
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
        Shapes disagree, ``t`` is not uniform, or ``tau_m`` is given without ``robot``.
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

    q = encoder(get("q_m", (2,)), config)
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
    pre-roll.  Without ``robot`` the torque reading has no gain error (``k_t`` nominal).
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
def sense_row(k, q1, q2, nA, nB, alpha, phi1, F, tau_prev, lag, S, out):
    """Readings of sample ``k`` into ``out`` (:data:`LOG_COLUMNS` order, ``t`` left to the
    caller) from the true signals at the sample's time.

    ``F`` (3,) is the true handle force, ``tau_prev`` (2,) the torque reading of the previous
    period, ``lag`` (4,) the inclinometer state ``(y_x, y_y, u_x, u_y)`` of the previous
    sample, updated here (NaN before the first sample: the lag starts at its steady state).
    """
    out[R_Q1] = encoder_reading_c(q1, S.enc_step, S.enc_quantise)
    out[R_Q2] = encoder_reading_c(q2, S.enc_step, S.enc_quantise)
    R, std, lsb, half, quant = S.pot
    out[R_NA] = potentiometer_reading_c(nA, S.bow[0], S.noise_nA[k], R, std, lsb, half, quant)
    out[R_NB] = potentiometer_reading_c(nB, S.bow[1], S.noise_nB[k], R, std, lsb, half, quant)
    out[R_TAU1] = tau_prev[0]
    out[R_TAU2] = tau_prev[1]
    ux, uy = bar_tilts_c(alpha, phi1)
    if np.isnan(lag[0]):
        lag[0], lag[1], lag[2], lag[3] = ux, uy, ux, uy
    a, b0, b1 = S.lag
    lag[0] = lag_step_c(lag[0], ux, lag[2], a, b0, b1)
    lag[1] = lag_step_c(lag[1], uy, lag[3], a, b0, b1)
    lag[2], lag[3] = ux, uy
    out[R_IX] = inclinometer_reading_c(lag[0], S.incl_bias[0], S.incl_std, S.noise_incl[k, 0])
    out[R_IY] = inclinometer_reading_c(lag[1], S.incl_bias[1], S.incl_std, S.noise_incl[k, 1])
    for j in range(3):
        out[R_FX + j] = force_reading_c(F[j], S.force_gain[j], S.force_std, S.noise_F[k, j])


@numba.njit(cache=True, inline="always")
def measure_torque(k, tau1, tau2, S):
    """The drive's report of the torque ``(tau1, tau2)`` held over period ``k`` [N·m]."""
    return (
        torque_reading_c(tau1, S.tau_gain[0], S.tau_scale[0], S.noise_tau[k, 0]),
        torque_reading_c(tau2, S.tau_gain[1], S.tau_scale[1], S.noise_tau[k, 1]),
    )
