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

import numpy as np
from scipy.signal import lfilter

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
    "SensorConfig",
    "SensorErrors",
    "apply_sensors",
    "draw_sensor_errors",
    "encoder",
    "first_order_lag",
    "force_sensor",
    "inclinometer",
    "motor_torque",
    "potentiometer",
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
    if not config.encoder_quantise:
        return q.copy()
    step = config.encoder_step
    return np.round(q / step) * step


def _bow_shape(n: np.ndarray, half_range: float) -> np.ndarray:
    """Unit bow ``1 - (n/R)²``: zero at both ends of the span, 1 at mid-span [-].

    The deviation from the line through the end points (end-point nonlinearity); outside the
    range it is held at its end value 0 (the output saturates there anyway).
    """
    x = np.clip(n / half_range, -1.0, 1.0)
    return 1.0 - x * x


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
    R = config.pot_range
    out = n + bow * _bow_shape(n, R) + config.pot_noise_std * noise
    if config.pot_quantise:
        lsb = config.adc_step
        half_codes = 2 ** (config.adc_bits - 1)
        codes = np.clip(np.round(out / lsb), -half_codes, half_codes - 1)
        out = codes * lsb
    return out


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
    mo = robot.params.motor
    N_eta = mo.N_gear * mo.eta_gear
    noise = rng.standard_normal(tau.shape)
    # N·eta·k_t_nom·(tau/(N·eta·k_t_true) + i_noise), arranged so that equal k_t give tau exactly.
    return robot.k_t_gain * tau + N_eta * robot.k_t_nominal * config.current_noise_std * noise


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
    a = math.exp(-dt / tau)
    g = (tau / dt) * (1.0 - a)
    b = np.array([1.0 - g, g - a])
    den = np.array([1.0, -a])
    # Direct form II transposed state for steady state at y = u = u[0]: z = y - b0 u = b1 u + a y.
    zi = ((b[1] + a) * x[0])[None, ...]
    y, _ = lfilter(b, den, x, axis=0, zi=zi)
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
    cf = np.cos(f)
    e = np.stack([cf * np.sin(a), np.sin(f), cf * np.cos(a)], axis=-1)
    true = np.stack(
        [-np.arcsin(np.clip(e[..., 1], -1.0, 1.0)), np.arctan2(e[..., 0], e[..., 2])], -1
    )
    if bias is None:
        bias = config.incl_bias_max * rng.uniform(-1.0, 1.0, 2)
    noise = rng.standard_normal(true.shape)
    out = first_order_lag(true, dt, config.incl_time_constant)
    out = out + np.asarray(bias, float) + config.incl_noise_std * noise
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
    return np.asarray(gain, float) * F + config.force_noise_std * noise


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
