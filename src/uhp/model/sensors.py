"""The sensors of the UHP (spec §6): their datasheet and the formulas of their readings.

A rig and the digital twin have the same sensors, so what the estimators, the identification
and the uncertainty need to know of them lives here, in the model layer: the numbers of the
datasheet (:class:`SensorConfig`, :data:`SPEC_SENSORS`), the fixed errors of one physical set
(:class:`SensorErrors`) and the formula of each reading as a function of the true signal and
of its errors (``*_reading``, :func:`first_order_lag`).  The twin draws the errors and the noise
and samples the true signals through these formulas (:mod:`uhp.twin.sensors`).

==================  ======================================================================
signal              reading (spec §6)
==================  ======================================================================
``q_m1, q_m2``      :func:`encoder_reading`: 500 CPT quadrature (2000 counts/rev at the
                    motor) x 26 at the drum = 52 000 counts/rev, rounded to the count grid
``n_SA, n_SB``      :func:`potentiometer_reading`: static bow ≤ 0.1 % of the 60 mm span, white
                    noise σ = 20 µm, saturation at ±30 mm, 12-bit ADC
``tau_m1, tau_m2``  :func:`torque_reading`: current ``tau / (N·eta·k_t_true)`` plus noise
                    σ = 10 mA, reported as ``N·eta·k_t_nominal·i`` (the ``k_t`` gain error)
``incl_x, incl_y``  :func:`inclinometer_reading` of :func:`bar_tilts` through
                    :func:`first_order_lag`: lag 20 ms, bias ≤ 0.05° per axis, noise σ = 0.01°
``F_Cn_x/y/z``      :func:`force_reading`: gain error ≤ 1 % per axis, noise σ = 0.04 N
==================  ======================================================================

Bands ("≤ x") are uniform in ``±x``; noise is Gaussian and white.  A lab's calibration of the
potentiometers' bow (:class:`PotentiometerMap`, :func:`pot_correction`, the parameter set's
:class:`SensorCalibration`) is in :mod:`uhp.model.calibration`, which needs no compiler; it is
re-exported here with the potentiometers' range and bow (:data:`POT_RANGE`, :data:`POT_BOW_MAX`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports)
from .calibration import (
    POT_BOW_MAX,
    POT_MAP_MAX_ORDER,
    POT_MAP_NONLINEARITY_MAX,
    POT_NONLINEARITY_FS,
    POT_RANGE,
    PotentiometerMap,
    SensorCalibration,
    check_potentiometer_map,
    pot_correction,
)
from .kernels import INLINE, compile_variants

__all__ = [
    "ADC_BITS",
    "BACKLASH_MAX",
    "CURRENT_NOISE_STD",
    "ENCODER_CPT",
    "ENCODER_EDGES",
    "ENCODER_GEAR",
    "FORCE_GAIN_ERROR_MAX",
    "FORCE_NOISE_STD",
    "GEAR_PLAY_TORQUE_WIDTH",
    "IDEAL_SENSORS",
    "INCL_BIAS_MAX",
    "INCL_NOISE_STD",
    "INCL_TIME_CONSTANT",
    "POT_BOW_MAX",
    "POT_MAP_MAX_ORDER",
    "POT_MAP_NONLINEARITY_MAX",
    "POT_NOISE_STD",
    "POT_NONLINEARITY_FS",
    "POT_RANGE",
    "SAMPLE_PERIOD",
    "SPEC_SENSORS",
    "VARIANTS",
    "PotentiometerMap",
    "SensorCalibration",
    "SensorConfig",
    "SensorErrors",
    "bar_tilts",
    "check_potentiometer_map",
    "encoder_reading",
    "first_order_lag",
    "force_reading",
    "gear_play",
    "inclinometer_reading",
    "inline",
    "lag_coefficients",
    "lag_step",
    "pot_correction",
    "potentiometer_reading",
    "torque_reading",
]

# Spec §6 numbers, SI units.
SAMPLE_PERIOD = 1e-3  #: [s] all sensors sampled synchronously at 1 kHz
ENCODER_CPT = 500  #: [counts/rev] motor encoder cycles per turn of the motor
ENCODER_EDGES = 4  #: [-] quadrature decoding: 4 edges per cycle -> 2000 counts/rev at the motor
ENCODER_GEAR = 26.0  #: [-] gearhead, motor turns per drum turn (x26 at the drum)
# (the potentiometers' range and bow, POT_RANGE and POT_BOW_MAX, are in uhp.model.calibration)
ADC_BITS = 12  #: [bit] potentiometer ADC
POT_NOISE_STD = 20e-6  #: [m] potentiometer white noise σ = 20 µm
CURRENT_NOISE_STD = 10e-3  #: [A] motor current noise σ = 10 mA
INCL_NOISE_STD = math.radians(0.01)  #: [rad] inclinometer noise σ = 0.01°
INCL_BIAS_MAX = math.radians(0.05)  #: [rad] inclinometer bias ≤ 0.05° per axis
INCL_TIME_CONSTANT = 0.020  #: [s] inclinometer first-order lag, 20 ms
FORCE_NOISE_STD = 0.04  #: [N] force sensor noise σ = 0.04 N per axis
FORCE_GAIN_ERROR_MAX = 0.01  #: [-] force sensor gain error ≤ 1 % per axis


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


# ---------------------------------------------------------------------------------------------
# The sensor formulas, written once as elementwise arithmetic: the NumPy models below call them
# on arrays, and the simulator's loop calls their compiled variants (:data:`inline`) sample by
# sample (:func:`uhp.twin.sensors.sense_row`).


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


# ---------------------------------------------------------------------------------------------
# The gear's backlash as the motor encoder sees it (an option of the twin's truth robot,
# :attr:`uhp.twin.truth.TruthRobot.backlash`; the spec's robot has none).

#: [rad] The largest backlash at the drum a twin accepts, 2°: twice the order of a small
#: planetary gearhead's catalogue no-load backlash (about 1° at its output), beyond any gear
#: one would calibrate a robot with.
BACKLASH_MAX = math.radians(2.0)
#: [N·m] Torque width ``tau_w`` of :func:`gear_play`'s switch between the flanks.  A modelling
#: width, not a measured property: small against the 2 N·m a potentiometer sweep spans and the
#: drive's 0.15 N·m of Coulomb friction, of the order of the torque reading's noise (6.4 mN·m),
#: so a slow sweep (torque rate ~0.2 N·m/s) crosses the gap in ~2 tau_w / 0.2 N·m/s = 50 ms.
GEAR_PLAY_TORQUE_WIDTH = 5e-3


def gear_play(tau, b, tau_w):
    """Play of the gear at the drum, ``delta = (b/2) tanh(tau/tau_w)`` [rad].

    The motor encoder reads the motor side of the gear: ``q_enc = q_m + delta``, with the play
    ``delta`` on the flank the torque through the gear pushes against (``+b/2`` while the motor
    drives the drum forwards, ``tau > 0``; ``-b/2`` backwards), crossing the gap when the
    torque changes sign.  The quasi-static play is set-valued at ``tau = 0``; the ``tanh``
    of width ``tau_w`` (:data:`GEAR_PLAY_TORQUE_WIDTH`) makes it a smooth function of the
    torque alone, so it has no state and the NumPy and compiled paths agree sample by sample.

    Parameters
    ----------
    tau : array_like
        Torque through the gear at the drum [N·m] (at slow speeds, the motor torque).
    b : float or array_like
        Backlash at the drum [rad], ``>= 0``; ``0`` gives ``delta = 0`` (signed zero).
    tau_w : float
        Torque width of the switch [N·m], ``> 0``.

    Returns
    -------
    ndarray or float
        ``delta`` [rad], within ``[-b/2, b/2]``.
    """
    return 0.5 * b * np.tanh(tau / tau_w)


#: The compiled variants of the sensor formulas (:func:`uhp.model.kernels.compile_variants`):
#: inlined into the simulator's loop (``inline.encoder_reading``, ...).
VARIANTS = {
    f: (INLINE,)
    for f in (encoder_reading, potentiometer_reading, pot_correction, torque_reading, lag_step,
              bar_tilts, inclinometer_reading, force_reading, gear_play)
}  # fmt: skip
_, inline, _ = compile_variants(VARIANTS, __name__)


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
            y_prev = inline.lag_step(y_prev, u[k, j], u_prev, a, b0, b1)
            y[k, j] = y_prev
            u_prev = u[k, j]
    return y
