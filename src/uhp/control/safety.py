"""The safety layer of CONTROL.md §3: sensor health, the hold and passive modes, the limits.

A software layer around every law and feedback; the e-stop, the drive's current limit and the
mechanical end stops are hardware functions that it does not replace (docs/control.md).

* **Screening the readings** (:meth:`SafetyLayer.screen`, before the estimator sees them): a
  non-finite or out-of-range encoder or potentiometer reading is replaced by the last good one
  (held over, so that one bad sample neither trips nor restarts the estimator's filters); an
  encoder jump (a step no drum can make in one period) latches a fault (the count is lost: the
  angle is wrong until the robot is homed again); a stuck potentiometer (a bit-identical
  reading for ``stuck_time`` while its drum turned enough to move it by two ADC steps) is a
  fault while it lasts.
* **Modes** (:meth:`SafetyLayer.update`): ``ACTIVE``; ``HOLD`` from the first bad sample, for
  at most ``hold`` (the controller holds the last good drum-angle set point); ``PASSIVE`` after
  that: the drum torque ramps from its last value to zero in ``ramp_out``; ``RAMP_IN`` after
  ``good_time`` of good samples (not after a latched fault): the law's torque is blended in
  over ``ramp_in``.  The layer starts ``PASSIVE`` at zero torque (the estimator's rates need a
  few dozen samples).
* **Limits**: the commanded handle force is capped at ``force_max`` (:meth:`cap_force`); the
  drum torque (:meth:`limit_torque`) by a rate limit, the peak, and the continuous rating (RMS
  over the last second above it caps the torque at it).  The spring guards are in the set
  point solve (:func:`uhp.control.sea.drum_setpoints`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Mode", "SafetyLayer", "SafetyLimits"]


class Mode(enum.IntEnum):
    """The safety layer's mode (logged as ``safety_mode``)."""

    ACTIVE = 0  #: the law's torque
    HOLD = 1  #: a bad sample: the last good drum-angle set point, at most ``hold``
    PASSIVE = 2  #: the torque ramps to zero and stays there
    RAMP_IN = 3  #: good again: the law's torque blended in


@dataclass(frozen=True)
class SafetyLimits:
    """Thresholds and times of the safety layer (CONTROL.md §3; SI units).

    Attributes
    ----------
    force_max : float
        Commanded handle force cap [N] (the paper's 20 N for patient safety).
    tau_peak, tau_rms : float
        Peak drum torque and continuous rating [N·m] (RMS over ``rms_window`` [s]).
    tau_rate : float
        Torque rate limit [N·m/s]: 1 N·m per period, which the drum PD's noise never reaches.
    hold, ramp_out, good_time, ramp_in : float
        [s] 20 ms, 80 ms (inside the spec's 100 ms), 50 ms, 100 ms.
    pot_range : float
        Potentiometer range [m] (±30 mm); a reading beyond it is out of range.
    encoder_jump : float
        [rad] a drum-angle step in one period that no drum can make: 0.05 rad/ms is 50 rad/s,
        above the drum's no-load speed (about 28 rad/s for the RE40 through 26:1).
    stuck_time : float
        [s] a bit-identical potentiometer reading this long (50 ms) ...
    stuck_drum_motion : float
        [rad] ... while its drum turned by this much (3 mrad: 30 µm of cable, two ADC steps).
    """

    force_max: float = 20.0
    tau_peak: float = 4.0
    tau_rms: float = 2.4
    rms_window: float = 1.0
    tau_rate: float = 1000.0
    hold: float = 0.020
    ramp_out: float = 0.080
    good_time: float = 0.050
    ramp_in: float = 0.100
    pot_range: float = 0.030
    encoder_jump: float = 0.05
    stuck_time: float = 0.050
    stuck_drum_motion: float = 3e-3


class SafetyLayer:
    """The safety layer's state for one controller (module docstring).

    Parameters
    ----------
    limits : SafetyLimits
    dt : float
        Control period [s].
    """

    def __init__(self, limits: SafetyLimits | None = None, *, dt: float = 1e-3) -> None:
        self.limits = SafetyLimits() if limits is None else limits
        self.dt = float(dt)
        self._window = max(round(self.limits.rms_window / dt), 1)
        self.reset()

    def reset(self) -> None:
        """Start ``PASSIVE`` at zero torque with no history."""
        self.mode = Mode.PASSIVE
        self.latched = False
        self._since = -math.inf  # time the mode was entered [s]
        self._good_since = math.nan
        self._last = None  # last good (q1, q2, nA, nB)
        self._stuck = [0, 0]
        self._stuck_q = [0.0, 0.0]
        self._tau_freeze = np.zeros(2)
        self._tau_prev = np.zeros(2)
        self._sq = np.zeros((self._window, 2))
        self._sq_sum = np.zeros(2)
        self._k = 0

    # -- readings ------------------------------------------------------------------------

    def screen(self, q1: float, q2: float, nA: float, nB: float) -> tuple[tuple, bool]:
        """Check one period's encoder and potentiometer readings.

        Returns
        -------
        (q1, q2, nA, nB) : the readings to use (the last good ones in place of bad ones)
        bad : bool
            The sample is bad (out of range, a jump, a stuck potentiometer, or a latched
            encoder fault).
        """
        lim, last = self.limits, self._last
        vals = (q1, q2, nA, nB)
        finite = all(math.isfinite(v) for v in vals)
        in_range = finite and abs(nA) <= lim.pot_range and abs(nB) <= lim.pot_range
        if last is not None and finite:
            if abs(q1 - last[0]) > lim.encoder_jump or abs(q2 - last[1]) > lim.encoder_jump:
                self.latched = True
        stuck = False
        if last is not None and in_range:
            for i, (n, n_prev, q) in enumerate(((nA, last[2], q1), (nB, last[3], q2))):
                if n == n_prev:
                    self._stuck[i] += 1
                else:
                    self._stuck[i], self._stuck_q[i] = 0, q
                moved = abs(q - self._stuck_q[i]) >= lim.stuck_drum_motion
                stuck |= self._stuck[i] * self.dt >= lim.stuck_time and moved
        if not in_range:
            if last is None:
                return (0.0, 0.0, 0.0, 0.0), True
            return last, True
        if not self.latched:
            self._last = vals
        return vals, stuck or self.latched

    # -- modes ---------------------------------------------------------------------------

    def update(self, t: float, bad: bool) -> Mode:
        """Advance the mode by one period at time ``t`` [s] given the sample's health."""
        lim, mode = self.limits, self.mode
        if bad:
            self._good_since = math.nan
        elif math.isnan(self._good_since):
            self._good_since = t
        if mode is Mode.ACTIVE and bad:
            self._enter(Mode.HOLD, t)
        elif mode is Mode.HOLD:
            if not bad:
                self._enter(Mode.ACTIVE, t)
            elif t - self._since >= lim.hold - 1e-9:
                self._enter_passive(t)
        elif mode is Mode.PASSIVE:
            good = not math.isnan(self._good_since) and t - self._good_since >= lim.good_time
            if good and not self.latched:
                self._enter(Mode.RAMP_IN, t)
        elif mode is Mode.RAMP_IN:
            if bad:
                self._enter_passive(t)
            elif t - self._since >= lim.ramp_in:
                self._enter(Mode.ACTIVE, t)
        return self.mode

    def _enter(self, mode: Mode, t: float) -> None:
        self.mode, self._since = mode, t

    def _enter_passive(self, t: float) -> None:
        self._tau_freeze = self._tau_prev.copy()
        self._enter(Mode.PASSIVE, t)

    def blend(self, t: float) -> float:
        """The weight of the law's torque in ``RAMP_IN`` (0 to 1), 1 when ``ACTIVE``."""
        if self.mode is Mode.RAMP_IN:
            return min(max((t - self._since) / self.limits.ramp_in, 0.0), 1.0)
        return 1.0 if self.mode is Mode.ACTIVE else 0.0

    def passive_torque(self, t: float) -> np.ndarray:
        """The torque of ``PASSIVE`` mode (2,) [N·m]: the frozen torque ramped to zero."""
        s = max(1.0 - (t - self._since) / self.limits.ramp_out, 0.0)
        return s * self._tau_freeze

    @property
    def last_torque(self) -> np.ndarray:
        """The torque of the previous period after the limits (2,) [N·m] (a copy)."""
        return self._tau_prev.copy()

    # -- limits --------------------------------------------------------------------------

    def cap_force(self, F: np.ndarray) -> tuple[np.ndarray, bool]:
        """The commanded handle force capped at ``force_max`` [N]; whether it was capped."""
        f = math.sqrt(float(F @ F))
        if f > self.limits.force_max:
            return F * (self.limits.force_max / f), True
        return F, False

    def limit_torque(self, tau: np.ndarray) -> np.ndarray:
        """Rate limit, peak and continuous rating on the drum torque (2,) [N·m]; a non-finite
        torque becomes the last one."""
        lim, prev = self.limits, self._tau_prev
        step = lim.tau_rate * self.dt
        i = self._k % self._window
        out = np.empty(2)
        for j in range(2):
            v = float(tau[j])
            if not math.isfinite(v):
                v = float(prev[j])
            v = min(max(v, prev[j] - step), prev[j] + step)
            rms = math.sqrt(max(self._sq_sum[j], 0.0) / self._window)
            cap = lim.tau_rms if rms > lim.tau_rms else lim.tau_peak
            v = min(max(v, -cap), cap)
            self._sq_sum[j] += v * v - self._sq[i, j]
            self._sq[i, j] = v * v
            out[j] = v
        self._k += 1
        self._tau_prev = out
        return out
