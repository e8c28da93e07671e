"""Derivatives of sampled signals for the force estimators: Savitzky-Golay polynomial fits.

A Savitzky-Golay differentiator fits a polynomial of degree ``polyorder`` by least squares to
``window`` consecutive samples and returns the fit's value and derivatives at one point of the
window.  It is exact for signals that are polynomials of degree ``<= polyorder`` inside the
window, and averages the noise of the others.

* **Offline (zero phase)**: the fit is evaluated at the window's centre; no delay, no phase
  error.  Near a log's ends (and around gaps) the window is the first or last ``window``
  samples of the run.  The default for log files.
* **Causal (online)**: the fit is evaluated at the newest sample of a window of past samples
  only, so it can run in a control loop.  Its nominal delay is zero (the fit is exact to order
  ``polyorder`` at the newest sample), at the price of a larger noise gain than the centred fit
  (:meth:`Differentiator.noise_gain`).  For the first samples of a run the window is what is
  there, and at least ``polyorder + 1`` samples are needed.

Samples are taken in the order given and must be uniform in time: rows with non-finite values,
and steps of ``t`` that differ from the median step by more than 1 % (gaps, repeats, steps
back), split the signal into runs that are differentiated separately; rows of runs too short
to fit are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.signal import lfilter, savgol_coeffs, savgol_filter

__all__ = ["Derivatives", "Differentiator", "differentiate", "runs", "sample_period"]

# A step in t that differs from the median step by more than this fraction is a gap.
_GAP_RTOL = 0.01


@dataclass(frozen=True)
class Differentiator:
    """Savitzky-Golay differentiator settings.

    Attributes
    ----------
    window : int
        Samples per fit (odd for the offline fit).  The default, 41 samples (41 ms at 1 kHz),
        keeps the acceleration noise of the spec's sensors (§6) near 0.1 N of contact force
        while following the experiments' 0.2 Hz motions to well below 0.01 N.
    polyorder : int
        Degree of the fitted polynomial (>= 2 so that the second derivative exists).
    causal : bool
        Evaluate at the newest sample of a past-only window (online) instead of the centre.
    """

    window: int = 41
    polyorder: int = 3
    causal: bool = False

    def __post_init__(self) -> None:
        if self.polyorder < 2:
            raise ValueError(
                f"polyorder must be >= 2 for a second derivative, got {self.polyorder}"
            )
        if self.window <= self.polyorder:
            raise ValueError(f"window ({self.window}) must exceed polyorder ({self.polyorder})")
        if not self.causal and self.window % 2 == 0:
            raise ValueError(f"the offline (centred) window must be odd, got {self.window}")

    @property
    def min_samples(self) -> int:
        """Fewest samples a fit uses (half a window, and more than ``polyorder``)."""
        return max(self.polyorder + 1, self.window // 2 + 1)

    def coefficients(self, deriv: int, dt: float, n: int | None = None) -> np.ndarray:
        """FIR coefficients (dot-product order: oldest sample first) for ``deriv``.

        ``n`` shortens the window (start of a causal run).
        """
        n = self.window if n is None else n
        order = min(self.polyorder, n - 1)
        pos = n - 1 if self.causal else n // 2
        return savgol_coeffs(n, order, deriv=deriv, delta=dt, pos=pos, use="dot")

    def noise_gain(self, deriv: int, dt: float) -> float:
        """Standard deviation of the output per unit white-noise standard deviation of the input."""
        return float(np.sqrt(np.sum(self.coefficients(deriv, dt) ** 2)))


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


def runs(valid: np.ndarray, t: np.ndarray, dt: float) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges of consecutive valid rows on a uniform time grid."""
    valid = np.asarray(valid, dtype=bool) & np.isfinite(t)
    step_ok = np.abs(np.diff(t) - dt) <= _GAP_RTOL * dt
    breaks = np.flatnonzero(~(valid[1:] & valid[:-1] & step_ok)) + 1
    out = []
    for a, b in zip(np.r_[0, breaks], np.r_[breaks, valid.size], strict=True):
        if b > a and valid[a]:
            out.append((int(a), int(b)))
    return out


def _causal(x: np.ndarray, diff: Differentiator, deriv: int, dt: float) -> np.ndarray:
    n = x.shape[0]
    y = np.full(x.shape, np.nan)
    w = diff.window
    if n >= w:
        h = diff.coefficients(deriv, dt)[::-1]  # convolution order: newest sample first
        y[w - 1 :] = lfilter(h, [1.0], x, axis=0)[w - 1 :]
    for k in range(min(w - 1, n)):  # start of the run: all the samples there are
        m = k + 1
        if m >= diff.min_samples:
            y[k] = diff.coefficients(deriv, dt, m) @ x[:m]
    return y


def _offline(x: np.ndarray, diff: Differentiator, deriv: int, dt: float) -> np.ndarray:
    n = x.shape[0]
    w = min(diff.window, n if n % 2 else n - 1)
    if w < diff.min_samples:
        return np.full(x.shape, np.nan)
    return savgol_filter(x, w, diff.polyorder, deriv=deriv, delta=dt, axis=0, mode="interp")


def differentiate(
    t: np.ndarray,
    x: np.ndarray,
    diff: Differentiator = Differentiator(),
    valid: np.ndarray | None = None,
) -> Derivatives:
    """Smoothed ``x`` and its first two derivatives along the sample axis (axis 0).

    Parameters
    ----------
    t : (N,) array
        Sample times [s]; steps that differ from the median positive step by more than 1 %
        are gaps.
    x : (N, ...) array
        Signal (SI units); rows with a non-finite entry are gaps.
    diff : Differentiator
    valid : (N,) bool array, optional
        Rows to use (others are treated as gaps).

    Returns
    -------
    Derivatives
        ``x`` [unit], ``x_dot`` [unit/s], ``x_ddot`` [unit/s²]; NaN on gaps and on runs too
        short to fit (``available`` is False there).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = sample_period(t)
    ok = np.all(np.isfinite(x.reshape(x.shape[0], -1)), axis=1)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool)
    out = [np.full(x.shape, np.nan) for _ in range(3)]
    apply = _causal if diff.causal else _offline
    for a, b in runs(ok, t, dt):
        for k in range(3):
            out[k][a:b] = apply(x[a:b], diff, k, dt)
    avail = np.all(np.isfinite(out[2].reshape(x.shape[0], -1)), axis=1)
    return Derivatives(out[0], out[1], out[2], avail)
