"""Derivatives of sampled signals for the force estimators: Savitzky-Golay polynomial fits.

A Savitzky-Golay differentiator fits a polynomial of degree ``polyorder`` by least squares to
the samples of a window and returns the fit's value and derivatives at one point of it.  It is
exact for signals that are polynomials of degree ``<= polyorder`` inside the window, and
averages the noise of the others.  The window is given as a time span (so that one setting
serves 100 Hz and 1 kHz logs) or as a number of samples.

* **Offline (zero phase)**: the fit is evaluated at the window's centre; no delay, no phase
  error.  Near a log's ends (and around gaps) the window is the first or last window of the
  run.  The default for log files.
* **Causal (online)**: the fit is evaluated at the newest sample of a window of past samples
  only, so it can run in a control loop.  Its nominal delay is zero (the fit is exact to order
  ``polyorder`` at the newest sample), at the price of a larger noise gain than a centred fit
  of the same window (:meth:`Differentiator.noise_gain`).  The first ``window - 1`` samples of
  a run have no estimate: a past-only fit through fewer samples multiplies the noise.

Samples are taken in the order given and must be uniform in time.  The runs follow the
estimators' one semantics of bad samples (:func:`runs`, docs/estimators.md): a run continues
while each row used is one sample period after the previous one (within
:data:`GAP_TOLERANCE`); a longer step, a step back or an unusable row ends it; a shorter step
(a repeated time, jitter) is skipped.  Each run is differentiated separately; rows of runs too
short to fit are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.signal import lfilter, lfilter_zi, savgol_coeffs, savgol_filter

from ..model.flags import GAP_TOLERANCE
from .online_kernels import schedule

__all__ = [
    "GAP_TOLERANCE",
    "TRACKING_BANDWIDTH",
    "TRACKING_DAMPING",
    "Derivatives",
    "Differentiator",
    "TrackingFilter",
    "differentiate",
    "log_period",
    "runs",
    "sample_period",
]


# Defaults from the noise study in docs/estimators.md (spec §6 sensors, 1 kHz): window spans
# and polynomial orders.
OFFLINE_SPAN, OFFLINE_ORDER = 0.100, 5  # s: 101 samples at 1 kHz
CAUSAL_SPAN, CAUSAL_ORDER = 0.160, 2  # s: 161 samples at 1 kHz


@dataclass(frozen=True)
class Differentiator:
    """Savitzky-Golay differentiator settings.

    Attributes
    ----------
    span : float, optional
        Window length in time [s]; default 0.1 s offline, 0.16 s causal.  With the spec's
        sensors (spec §6) at 1 kHz they keep the contact-force noise near 0.23 N (offline) and
        0.27 N (causal) while following the experiments' motions (docs/estimators.md).
    window : int, optional
        Window length in samples; overrides ``span`` (odd for the offline fit).
    polyorder : int, optional
        Degree of the fitted polynomial (>= 2 so that the second derivative exists); default
        5 offline, 2 causal.
    causal : bool
        Evaluate at the newest sample of a past-only window (online) instead of the centre.
    """

    span: float | None = None
    window: int | None = None
    polyorder: int | None = None
    causal: bool = False

    def __post_init__(self) -> None:
        if self.polyorder is None:
            object.__setattr__(self, "polyorder", CAUSAL_ORDER if self.causal else OFFLINE_ORDER)
        if self.span is None and self.window is None:
            object.__setattr__(self, "span", CAUSAL_SPAN if self.causal else OFFLINE_SPAN)
        if self.polyorder < 2:
            raise ValueError(f"polyorder must be >= 2 (second derivative), got {self.polyorder}")
        if self.window is not None:
            if self.window <= self.polyorder:
                raise ValueError(f"window ({self.window}) must exceed polyorder ({self.polyorder})")
            if not self.causal and self.window % 2 == 0:
                raise ValueError(f"the offline (centred) window must be odd, got {self.window}")
        elif not self.span > 0:
            raise ValueError(f"span must be positive, got {self.span!r} s")

    def samples(self, dt: float) -> int:
        """Window length in samples at sample period ``dt`` [s] (odd offline)."""
        if self.window is not None:
            return self.window
        n = max(round(self.span / dt) + 1, self.polyorder + 2)
        return n if self.causal or n % 2 else n + 1

    def min_samples(self, dt: float) -> int:
        """Fewest samples a fit uses: the whole window when causal, half a window offline (a
        run shorter than the window is fitted with a window of its own length)."""
        w = self.samples(dt)
        return w if self.causal else max(self.polyorder + 1, w // 2 + 1)

    def coefficients(
        self, deriv: int, dt: float, n: int | None = None, pos: int | None = None
    ) -> np.ndarray:
        """FIR coefficients (dot-product order: oldest sample first) for ``deriv``; ``n``
        overrides the window length, ``pos`` the sample of the window the fit is evaluated at
        (default the newest when causal, else the centre; the offline fit's first and last
        ``n // 2`` rows of a run use the other positions of the run's first or last window)."""
        n = self.samples(dt) if n is None else n
        order = min(self.polyorder, n - 1)
        if pos is None:
            pos = n - 1 if self.causal else n // 2
        return savgol_coeffs(n, order, deriv=deriv, delta=dt, pos=pos, use="dot")

    def noise_gain(self, deriv: int, dt: float) -> float:
        """Standard deviation of the output per unit white-noise standard deviation of the input."""
        return float(np.sqrt(np.sum(self.coefficients(deriv, dt) ** 2)))


#: Defaults of :class:`TrackingFilter` (control-grade velocity): a Butterworth pair at 20 Hz.
TRACKING_BANDWIDTH = 20.0  # Hz
TRACKING_DAMPING = 1.0 / np.sqrt(2.0)
#: The residual of a (re)start transient below which the filter's output counts as settled.
_TRACKING_SETTLED = 1e-3


@dataclass(frozen=True)
class TrackingFilter:
    """Control-grade causal derivatives: a second-order state-variable (tracking) filter.

    The filter tracks the signal ``u`` with ``x'' = w² (u - x) - 2 z w x'`` (``w = 2π
    bandwidth``, ``z = damping``), so ``x``, ``x'`` and ``x''`` are the signal and its first two
    derivatives through the same low-pass ``L(s) = w² / (s² + 2 z w s + w²)``: the velocity is
    ``s L(s) u``, the acceleration ``s² L(s) u``, so both carry ``L``'s gain and phase relative
    to the true derivatives.  Discretised by the bilinear (Tustin) map at the sample period: a
    2nd-order IIR filter per output, causal, with no delay beyond ``L``'s own phase.

    With the defaults (Butterworth, 20 Hz) at 1 kHz, relative to the true derivative
    (:meth:`frequency_response`, ``tests/test_differentiator.py``): gain 0.998 and lag 20.7° at
    5 Hz; gain 0.94 and lag 53° at 12 Hz (the tremor band's top); gain below 1 at every
    frequency (a Butterworth never overshoots), so the tremor is never amplified nor turned
    into negative damping.  A (re)start from rest at the first sample settles in
    :meth:`settling_samples` (82 samples, 82 ms, to 0.1 %), which are reported as unavailable.
    The acceleration carries the same ``L``.

    Attributes
    ----------
    bandwidth : float
        Natural frequency of ``L`` [Hz].
    damping : float
        Damping ratio of ``L`` [-]; ``1/√2`` is the flattest gain without overshoot.
    """

    bandwidth: float = TRACKING_BANDWIDTH
    damping: float = TRACKING_DAMPING

    def __post_init__(self) -> None:
        if not (self.bandwidth > 0 and np.isfinite(self.bandwidth)):
            raise ValueError(f"bandwidth must be positive [Hz], got {self.bandwidth!r}")
        if not (self.damping > 0 and np.isfinite(self.damping)):
            raise ValueError(f"damping must be positive, got {self.damping!r}")

    def coefficients(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(b_x, b_v, b_a, a)``: the three numerators and the common denominator (3 taps each,
        ``a[0] = 1``) of the Tustin discretisation at ``dt`` [s] (``scipy.signal.lfilter``
        convention; ``b_v`` in 1/s, ``b_a`` in 1/s²)."""
        w = 2.0 * np.pi * self.bandwidth
        K = 2.0 / dt
        a = np.array(
            [K * K + 2 * self.damping * w * K + w * w, 2 * (w * w - K * K),
             K * K - 2 * self.damping * w * K + w * w]
        )  # fmt: skip
        b_x = w * w * np.array([1.0, 2.0, 1.0])
        b_v = w * w * K * np.array([1.0, 0.0, -1.0])
        b_a = w * w * K * K * np.array([1.0, -2.0, 1.0])
        return b_x / a[0], b_v / a[0], b_a / a[0], a / a[0]

    def frequency_response(self, f: np.ndarray, dt: float, deriv: int = 1) -> np.ndarray:
        """The estimate of the ``deriv``-th derivative over the true one at frequencies ``f``
        [Hz] (complex: gain ``abs``, lag ``-angle``), exact for the discrete filter."""
        b = self.coefficients(dt)[deriv]
        a = self.coefficients(dt)[3]
        z = np.exp(-1j * 2.0 * np.pi * np.asarray(f, float) * dt)
        H = (b[0] + b[1] * z + b[2] * z * z) / (1.0 + a[1] * z + a[2] * z * z)
        return H / (1j * 2.0 * np.pi * np.asarray(f, float)) ** deriv

    def settling_samples(self, dt: float) -> int:
        """Samples after a (re)start until a step's transient of the filter is below 0.1 %
        (computed from the filter's own step response)."""
        n = int(np.ceil(20.0 / (self.damping * 2 * np.pi * self.bandwidth * dt)))
        b_x, _, _, a = self.coefficients(dt)
        err = np.abs(lfilter(b_x, a, np.ones(n)) - 1.0)
        late = np.flatnonzero(err > _TRACKING_SETTLED)
        return int(late[-1] + 1) if late.size else 0

    def apply(self, x: np.ndarray, deriv: int, dt: float) -> np.ndarray:
        """The ``deriv``-th output over one run of samples ``x`` (N, ...), from rest at
        ``x[0]`` (the filter's steady state there); the first :meth:`settling_samples` rows are
        NaN (the restart's transient)."""
        b, a = self.coefficients(dt)[deriv], self.coefficients(dt)[3]
        zi = lfilter_zi(b, a).reshape((2,) + (1,) * (x.ndim - 1)) * x[0]
        y, _ = lfilter(b, a, x, axis=0, zi=zi)
        y[: self.settling_samples(dt)] = np.nan
        return y


class Derivatives(NamedTuple):
    """A signal's smoothed value and first two time derivatives (NaN where unavailable)."""

    x: np.ndarray
    x_dot: np.ndarray
    x_ddot: np.ndarray
    available: np.ndarray  #: (N,) bool: the row has all three


def sample_period(t: np.ndarray) -> float:
    """The median positive step of ``t`` [s] (the nominal sample period).

    Raises
    ------
    ValueError
        ``t`` is not 1-D, or has no two consecutive finite, increasing samples.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError("need a 1-D time vector")
    dt = np.diff(t)
    dt = dt[np.isfinite(dt) & (dt > 0)]
    if dt.size == 0:
        raise ValueError("time has no two consecutive finite, increasing samples")
    return float(np.median(dt))


def log_period(t: np.ndarray) -> float:
    """A log's sample period [s] as the estimators take it: :func:`sample_period` in time
    order (a log that goes back in time is estimated sorted).

    Raises
    ------
    ValueError
        No two consecutive finite, increasing samples.
    """
    t = np.asarray(t, dtype=float)
    return sample_period(np.sort(t) if np.any(np.diff(t) < 0) else t)


def runs(
    valid: np.ndarray, t: np.ndarray, dt: float, gap_tolerance: float = GAP_TOLERANCE
) -> list[np.ndarray]:
    """The rows of each run of a uniform time grid, in order (the estimators' semantics).

    A row is used if it is ``valid``, its time is finite, and it lies one period ``dt`` (within
    ``gap_tolerance · dt``) after the last row used: then it continues the run.  A longer step
    or a step back starts a new run; a shorter one (a repeat, jitter) is skipped
    (:func:`uhp.estimators.online_kernels.schedule`, the online estimator's own rule).

    Returns
    -------
    list of (n_k,) int arrays
        Row indices of each run, ascending.
    """
    t = np.ascontiguousarray(t, dtype=float)
    usable = np.ascontiguousarray(valid, dtype=np.bool_)
    run = schedule(t, usable, float(dt), float(gap_tolerance))
    used = np.flatnonzero(run >= 0)
    cuts = np.flatnonzero(np.diff(run[used])) + 1
    return np.split(used, cuts) if used.size else []


def _causal(x: np.ndarray, diff: Differentiator, deriv: int, dt: float) -> np.ndarray:
    n = x.shape[0]
    y = np.full(x.shape, np.nan)
    w = diff.samples(dt)
    if n >= w:
        h = diff.coefficients(deriv, dt)[::-1]  # convolution order: newest sample first
        y[w - 1 :] = lfilter(h, [1.0], x, axis=0)[w - 1 :]
    return y


def _offline(x: np.ndarray, diff: Differentiator, deriv: int, dt: float) -> np.ndarray:
    n = x.shape[0]
    w = min(diff.samples(dt), n if n % 2 else n - 1)
    if w < diff.min_samples(dt):
        return np.full(x.shape, np.nan)
    return savgol_filter(x, w, diff.polyorder, deriv=deriv, delta=dt, axis=0, mode="interp")


def _tracking(x: np.ndarray, diff: TrackingFilter, deriv: int, dt: float) -> np.ndarray:
    return diff.apply(x, deriv, dt)


def differentiate(
    t: np.ndarray,
    x: np.ndarray,
    diff: Differentiator | TrackingFilter = Differentiator(),
    valid: np.ndarray | None = None,
    *,
    dt: float | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
) -> Derivatives:
    """Smoothed ``x`` and its first two derivatives along the sample axis (axis 0).

    Parameters
    ----------
    t : (N,) array
        Sample times [s], split into runs by :func:`runs`.
    x : (N, ...) array
        Signal (SI units); rows with a non-finite entry are unusable.
    diff : Differentiator or TrackingFilter
        A Savitzky-Golay fit, or the control-grade tracking filter (each run restarts it from
        rest; its settling rows are NaN).
    valid : (N,) bool array, optional
        Rows to use (others are unusable).
    dt : float, optional
        The sample period [s]; default the median positive step of ``t``.
    gap_tolerance : float
        Relative tolerance of a step (:func:`runs`).

    Returns
    -------
    Derivatives
        ``x`` [unit], ``x_dot`` [unit/s], ``x_ddot`` [unit/s²]; NaN on unused rows and on runs
        too short to fit (``available`` is False there).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = sample_period(t) if dt is None else float(dt)
    ok = np.all(np.isfinite(x.reshape(x.shape[0], -1)), axis=1)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool)
    out = [np.full(x.shape, np.nan) for _ in range(3)]
    if isinstance(diff, TrackingFilter):
        apply = _tracking
    else:
        apply = _causal if diff.causal else _offline
    for rows in runs(ok, t, dt, gap_tolerance):
        for k in range(3):
            out[k][rows] = apply(x[rows], diff, k, dt)
    avail = np.all(np.isfinite(out[2].reshape(x.shape[0], -1)), axis=1)
    return Derivatives(out[0], out[1], out[2], avail)
