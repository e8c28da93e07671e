"""Gravity and inertia of the Pantograph with the drive's cables unhooked (no pretension).

With the cables on, the pretension's centring force and gravity agree to second order in the
pose and only a workspace sweep's shape separates them (docs/identification.md); the
Pantograph's gravity then leans on a CAD prior.  With the cables taken off the transmission
point the drive exerts nothing, and a hand moving the handle slowly through the force sensor
balances only gravity, inertia and the joints' damping:

    ``-c J_Trᵀ F_Cn = Y(q, q̇, q̈) θ + D q̇``

with the pose from the bar's inclinometer alone (``alpha = incl_y``, ``phi1 = -incl_x``, spec
§6), whose bias ``b_alpha`` and first-order lag ``τ`` are nuisance parameters: the true pose
is ``q = (y - b) + τ ẏ`` (the lag inverted exactly).  The bias of ``phi1`` is not
identifiable: the base parameters are Taylor coefficients in ``phi1``, and a shifted ``phi1``
is the same polynomial with other coefficients, so it stays 0 and moves the leading terms by
their odd neighbours times ``b / phi_w`` (≤ 0.05° against the workspace edge's 13.6°: a few
0.01 %, measured).  For given ``(b, τ)`` the problem is linear in
``θ`` (the base parameters of :func:`uhp.identify.pantograph.base_map`) and ``D``; the three
nonlinear parameters are fitted around it (variable projection, :func:`identify_unhooked`).

The log is recognised by a column ``cables_hooked`` equal to 0 (:func:`is_unhooked_log`), the
lab's note; :mod:`uhp.twin.procedures` simulates it.  The force sensor must be tared (zero
reading with nothing on the handle) and, for the absolute scale, calibrated
(:mod:`uhp.identify.scales`: its gains).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from scipy.signal import butter, sosfiltfilt

from ..model import dynamics as dy
from ..model.params import Params
from . import pantograph as ip
from .motor import IdentificationError, require_columns
from .scales import LENGTH_SE

__all__ = [
    "HOOKED_COLUMN",
    "REQUIRED_COLUMNS",
    "UnhookedIdentification",
    "identify_unhooked",
    "is_unhooked_log",
]

HOOKED_COLUMN = "cables_hooked"  #: 0: the drive's cables were off the transmission point
REQUIRED_COLUMNS = ("t", "incl_x", "incl_y", "F_Cn_x", "F_Cn_y", "F_Cn_z")
CUTOFF = 5.0  #: [Hz] zero-phase low-pass of the pose and force (the path ≤ 1.3 Hz, tremor 8-12 Hz)
FILTER_ORDER = 4  #: of that Butterworth filter (forwards and backwards)
DECIMATE = 20  #: keep every 20th filtered row (50 Hz: five times the cutoff)
EDGE_TIME = 1.0  #: [s] trimmed at each end (the filter's transients)
MIN_DURATION = 10.0  #: [s] of usable rows
BIAS_SCALE = math.radians(0.05)  #: [rad] the spec's inclinometer bias bound (fit scale)
LAG_SCALE = 0.020  #: [s] the spec's inclinometer lag (fit scale and start)


def is_unhooked_log(log: pd.DataFrame) -> bool:
    """Whether ``log`` was taken with the cables unhooked (:data:`HOOKED_COLUMN` is 0)."""
    if HOOKED_COLUMN not in log.columns:
        return False
    v = pd.to_numeric(log[HOOKED_COLUMN], errors="coerce").to_numpy(float)
    return bool(v.size) and bool(np.all(v == 0.0))


@dataclass(frozen=True)
class UnhookedIdentification:
    """Result of :func:`identify_unhooked` (SI units; ``*_se`` standard errors).

    Attributes
    ----------
    names : tuple of str
        Base parameters (:func:`uhp.identify.pantograph.base_map`).
    base, base_se : (n_base,) arrays
        Their estimates [kg·m², kg·m].
    covariance : (n_base, n_base) array
        With the force gains' and the lever's uncertainty added (module constants).
    incl_bias, incl_bias_se : (2,) arrays
        Inclinometer biases in ``(alpha, phi1)`` [rad] (``incl_y``'s and ``-incl_x``'s); that
        of ``phi1`` is held at 0 (not identifiable, module docstring; its error NaN).
    lag, lag_se : float
        The inclinometer's first-order lag [s].
    damping : (2,) array
        Viscous joint damping on ``(alpha, phi1)`` [N·m·s/rad].
    singular_values : (n,) array
        Of the linear part's column-scaled regressor (base, damping), largest first [-].
    rms_residual : float
        [N·m], both coordinates.
    duration : float
        Usable duration [s].
    """

    names: tuple[str, ...]
    base: np.ndarray
    base_se: np.ndarray
    covariance: np.ndarray
    incl_bias: np.ndarray
    incl_bias_se: np.ndarray
    lag: float
    lag_se: float
    damping: np.ndarray
    singular_values: np.ndarray
    rms_residual: float
    duration: float


class _Signals(NamedTuple):
    y: np.ndarray  # (N, 2) filtered inclinometer pose [rad]
    yd: np.ndarray
    ydd: np.ndarray
    yddd: np.ndarray
    F: np.ndarray  # (N, 3) filtered force [N]
    duration: float


def _signals(logs: Sequence[pd.DataFrame], gain: np.ndarray) -> _Signals:
    """Filtered, differentiated, decimated pose and force of the logs (module constants)."""
    parts = []
    for log in logs:
        require_columns(log, REQUIRED_COLUMNS, "the unhooked-cables fit")
        x = log[list(REQUIRED_COLUMNS)].to_numpy(float)
        if not np.all(np.isfinite(x)):
            raise IdentificationError("the unhooked-cables fit needs finite rows throughout")
        dt = float(np.median(np.diff(x[:, 0])))
        sos = butter(FILTER_ORDER, CUTOFF, fs=1.0 / dt, output="sos")
        y = sosfiltfilt(sos, np.stack([x[:, 2], -x[:, 1]], axis=-1), axis=0)
        d = [y]
        for _ in range(3):
            d.append(np.gradient(d[-1], dt, axis=0))
        F = sosfiltfilt(sos, x[:, 3:6] / gain, axis=0)
        trim = round(EDGE_TIME / dt)
        keep = slice(trim, len(x) - trim, DECIMATE)
        parts.append([a[keep] for a in (*d, F)] + [max(len(x) - 2 * trim, 0) * dt])
    duration = round(sum(p[-1] for p in parts), 9)  # (no rounding error below MIN_DURATION)
    if duration < MIN_DURATION:
        raise IdentificationError(
            f"the unhooked-cables logs have {duration:.4g} s of usable rows, fewer than the "
            f"{MIN_DURATION:g} s the fit needs"
        )
    cat = [np.concatenate([p[k] for p in parts]) for k in range(5)]
    return _Signals(*cat, duration=duration)


def _linear(p: Params, s: _Signals, bias: np.ndarray, lag: float):
    """The linear problem at ``(bias, lag)``: design (2N, n), target (2N,), column names."""
    q = s.y - bias + lag * s.yd
    qd = s.yd + lag * s.ydd
    qdd = s.ydd + lag * s.yddd
    Q = dy.generalised_force(p, q, np.zeros(3), s.F)
    Y = ip.regressor(p, q, qd, qdd)
    N = q.shape[0]
    D = np.zeros((N, 2, 2))
    D[:, 0, 0], D[:, 1, 1] = qd[:, 0], qd[:, 1]
    A = np.concatenate([Y, D], axis=-1)
    return A.reshape(2 * N, -1), Q.reshape(2 * N)


def _project(A: np.ndarray, b: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least squares ``(solution, weighted residual)``; ``w`` per row."""
    sol, *_ = np.linalg.lstsq(A * w[:, None], b * w, rcond=None)
    return sol, (b - A @ sol) * w


def identify_unhooked(
    logs: pd.DataFrame | Sequence[pd.DataFrame],
    p: Params,
    force_gain: np.ndarray | None = None,
    force_gain_se: np.ndarray | None = None,
    incl_bias: np.ndarray | None = None,
    incl_bias_se: np.ndarray | None = None,
) -> UnhookedIdentification:
    """Identify the Pantograph's base parameters from unhooked-cables logs (module docstring).

    Parameters
    ----------
    logs : DataFrame or sequence of DataFrames
        Logs with :data:`REQUIRED_COLUMNS` at a uniform rate, the cables unhooked, a hand
        moving the handle (e.g. :func:`uhp.twin.scenarios.unhooked_excitation`).
    p : Params
        Geometry and ``g``.
    force_gain, force_gain_se : (3,) arrays, optional
        The force sensor's gains per world axis and their standard errors
        (:class:`uhp.identify.scales.ScaleIdentification`); default 1, and then the spec's
        ±1 % (uniform) as their uncertainty.
    incl_bias, incl_bias_se : (2,) arrays, optional
        The inclinometer's biases of ``(incl_x, incl_y)`` measured elsewhere
        (:func:`uhp.identify.scales.inclinometer_bias`, from the known weights' rests) and
        their standard errors [rad]: both are then held (and their errors propagated);
        default: ``alpha``'s fitted, ``phi1``'s 0 within the spec's ±0.05°.

    Returns
    -------
    UnhookedIdentification

    Raises
    ------
    IdentificationError
        A column is missing, a row is not finite, or the logs are too short.
    """
    frames = [logs] if isinstance(logs, pd.DataFrame) else list(logs)
    gain = np.ones(3) if force_gain is None else np.asarray(force_gain, dtype=float)
    gain_se = np.full(3, 0.01 / math.sqrt(3.0)) if force_gain_se is None else force_gain_se
    s = _signals(frames, gain)
    N = s.y.shape[0]
    w = np.ones(2 * N)

    if incl_bias is None:  # alpha's bias fitted; phi1's held at 0 within the spec's bound
        b0, b_se, fit_b = np.zeros(2), np.array([np.nan, BIAS_SCALE / math.sqrt(3.0)]), True
    else:  # in (alpha, phi1): alpha = incl_y, phi1 = -incl_x
        b0 = np.array([incl_bias[1], -incl_bias[0]], dtype=float)
        b_se, fit_b = np.asarray(incl_bias_se, dtype=float)[::-1].copy(), False

    def unpack(z: np.ndarray) -> tuple[np.ndarray, float]:
        """``(bias, lag)`` of the nonlinear parameters ``z`` (scaled)."""
        bias = b0 + (np.array([z[0] * BIAS_SCALE, 0.0]) if fit_b else 0.0)
        return bias, z[-1] * LAG_SCALE

    def residual(z: np.ndarray) -> np.ndarray:
        A, b = _linear(p, s, *unpack(z))
        return _project(A, b, w)[1]

    z = np.array([0.0, 1.0]) if fit_b else np.array([1.0])
    for _ in range(2):  # the second pass with each coordinate weighted by its residual
        sol = least_squares(residual, z, method="lm", x_scale=1.0)
        z = sol.x
        r = sol.fun.reshape(N, 2) / w.reshape(N, 2)
        w = np.tile(1.0 / np.sqrt(np.mean(r**2, axis=0)), N)
    inflate = N / (2.0 * CUTOFF * s.duration)
    dof = sol.fun.size - len(ip.base_map(p).names) - 2 - z.size
    z_se = np.sqrt(
        np.diag(float(sol.fun @ sol.fun) / dof * inflate * np.linalg.inv(sol.jac.T @ sol.jac))
    )
    bias, lag = unpack(z)
    if fit_b:
        b_se[0] = z_se[0] * BIAS_SCALE
    return _result(p, s, w, (bias, b_se), (lag, z_se[-1] * LAG_SCALE), (gain, gain_se))


def _result(p, s, w, bias_, lag_, gains) -> UnhookedIdentification:
    """Covariances (filtered rows: ``2 cutoff duration`` independent samples per coordinate),
    the scale uncertainty of the force's gain and lever, and what the nuisances' errors
    leave (each shifted by its standard error, the linear part refitted)."""
    (bias, b_se), (lag, lag_se), (gain, gain_se) = bias_, lag_, gains
    A, b = _linear(p, s, bias, lag)
    theta, res = _project(A, b, w)
    N = s.y.shape[0]
    inflate = N / (2.0 * CUTOFF * s.duration)
    sigma2 = float(res @ res) / (res.size - A.shape[1]) * inflate
    Aw = A * w[:, None]
    cov = sigma2 * np.linalg.inv(Aw.T @ Aw)
    nb = len(ip.base_map(p).names)
    th = theta[:nb]
    # the hand's generalised force scales with the force gain and the handle's lever L_C =
    # l4 + d1 + l7 (three lengths of the spec's tolerance)
    lever = math.sqrt(3.0) * LENGTH_SE / p.L_C
    scale_rel = math.hypot(float(np.mean(gain_se[:2] / gain[:2])), lever)
    cov_b = cov[:nb, :nb] + scale_rel**2 * np.outer(th, th)
    for db, dl in (((b_se[0], 0.0), 0.0), ((0.0, b_se[1]), 0.0), ((0.0, 0.0), lag_se)):
        d = _project(*_linear(p, s, bias + np.array(db), lag + dl), w)[0][:nb] - th
        cov_b = cov_b + np.outer(d, d)
    norms = np.linalg.norm(Aw, axis=0)
    sv = np.linalg.svd(Aw / norms, compute_uv=False)
    return UnhookedIdentification(
        names=ip.base_map(p).names, base=th, base_se=np.sqrt(np.diag(cov_b)),
        covariance=cov_b, incl_bias=bias, incl_bias_se=b_se,
        lag=float(lag), lag_se=float(lag_se), damping=theta[nb : nb + 2],
        singular_values=sv,
        rms_residual=float(np.sqrt(np.mean((b - A @ theta) ** 2))), duration=s.duration,
    )  # fmt: skip
