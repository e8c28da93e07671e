"""Geometry calibration: the lengths and pulley radii that ``P_Cn`` is sensitive to.

The estimate of the handle's position, ``(q_m, n_SA, n_SB) -> P_Tr -> P_Cn``
(:func:`uhp.estimators.estimate.estimate_kinematics`), depends on the drive's ``l1`` and ``r_p1``
(the upper cables' pulley: the potentiometers measure cables A and B only), on ``l3`` (the sphere of
``P_Tr``) and on ``L_C = l4 + d1 + l7`` (``P_Cn = P_E + L_C ê``); nothing else of the
geometry enters it, nor the bar's tilt.  Three kinds of log give a position reference:

* **the locked Pantograph** (``locked=``: the motor excitation, ``uhp simulate
  excite-motor``): ``P_Tr = 0`` while the drums move, so the potentiometers against the
  encoders give ``r_p1`` (the slope the motor fit measures too);

* **the inclinometer** on the actuated bar over a workspace sweep (any log with ``incl_x``,
  ``incl_y`` and a free Pantograph, e.g. ``uhp simulate excite-workspace``): the bar's
  direction ``ê`` through its 20 ms lag (spec §6), with a bias per axis and log.  It sees the
  drive's ``P_Tr`` over ``l3`` (so ``r_p1``, ``l3`` and, weakly, ``l1``) but not ``L_C``;
* **a calibration jig** (a log with the columns ``jig_x``, ``jig_y``: the stated horizontal
  position of the jig's point [m] on the rows where the handle is clamped to it, NaN elsewhere;
  ``uhp simulate calibration-jig``): ``P_Cn`` itself at known points, to the jig's accuracy,
  so ``L_C / l3`` and, with the inclinometer, ``L_C``.

:func:`identify_geometry` fits them together by linearised (Gauss-Newton) least squares, with the
potentiometers' bows ``b (1 - (n/R)²)`` (spec §6; ``b`` per sensor and log, ``|b| <= 60 µm``)
and the inclinometer's biases (per axis and log) and time constant as nuisance parameters, and
the parameter set's values as a prior of the spec's tolerances (uniform bands: σ = band/√3),
so that what the logs cannot see stays at the prior and says so.  The identifiability analysis
(singular values of the regressor scaled by the prior's σ, each standard error against its
tolerance, the combinations that are not identifiable and why) is in the result's ``notes``.
The sensitivities are forward finite differences of the estimator itself (:data:`FD_STEP` of
each prior σ, :func:`sensitivities`), checked against a quarter of that step in the tests.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from ..estimators.estimate import estimate_kinematics
from ..model.flags import INVALIDATING
from ..model.params import ParameterError, Params
from ..model.sensors import (
    INCL_BIAS_MAX,
    INCL_NOISE_STD,
    INCL_TIME_CONSTANT,
    POT_BOW_MAX,
    POT_NOISE_STD,
    POT_RANGE,
    first_order_lag,
)
from ..model.tolerances import JIG_ACCURACY, LENGTH_TOL, PULLEY_RADIUS_TOL
from .motor import IdentificationError, require_columns

__all__ = [
    "FD_STEP",
    "GEOMETRY_NAMES",
    "IDENTIFIED_SHARE",
    "INCL_BLOCK",
    "JIG_COLUMNS",
    "L_C_NAMES",
    "NOT_CLAIMED",
    "GeometryCalibration",
    "identify_geometry",
    "is_jig_log",
    "sensitivities",
    "with_geometry",
]

#: Every geometry parameter the fit carries (dotted names of the parameter file).
GEOMETRY_NAMES = (
    "drive.l1", "drive.l2", "drive.r_p1", "drive.r_p2", "pantograph.l3", "pantograph.l4",
    "pantograph.d1", "pantograph.l6", "pantograph.l7", "pantograph.l8", "pantograph.l9",
    "pantograph.l10",
)  # fmt: skip
#: The lengths whose sum ``L_C`` (P_E to the handle) enters ``P_Cn``; only the sum is seen.
L_C_NAMES = ("pantograph.l4", "pantograph.d1", "pantograph.l7")
#: Columns that mark a calibration-jig log: the stated horizontal position of the jig point
#: [m] on the clamped rows, NaN elsewhere.
JIG_COLUMNS = ("jig_x", "jig_y")
#: A parameter counts as identified when its standard error is below this share of its prior
#: σ (the data, not the prior, determine it).
IDENTIFIED_SHARE = 0.2
#: Inclinometer residuals are averaged over blocks of this many samples (20 ms at 1 kHz) before
#: fitting, so that the rows are close to independent for the standard errors.
INCL_BLOCK = 20
#: Parameters fitted (with their prior) but never reported as identified, whatever their
#: standard error.  ``l1`` reaches ``P_Tr`` only through the cable geometry's second-order
#: terms (``y² / 2 l1``: 1.3 µm at 40 mm per 0.1 mm of ``l1``), the size of the encoder's
#: quantisation at the drum (±0.6 µm) and of other µm effects; over seeds 0-7 its errors lean
#: to one side (mean +1.0 standard error) and reach 2.7 of them, and it moves ``P_Cn`` by
#: less than 25 µm over its whole tolerance.  No accuracy is claimed for it.
NOT_CLAIMED = ("drive.l1",)
#: Finite-difference step of the sensitivities, as a share of each parameter's prior σ.
FD_STEP = 0.05
#: Smallest σ of a block's residual, as a share of the spec sensor's noise over a block: it
#: keeps the weights finite on noiseless data and lets better sensors count fully.
WEIGHT_FLOOR = 0.01
#: Prior σ of the inclinometer's time constant [s] (the spec states 20 ms, no tolerance).
LAG_PRIOR_STD = 5e-3
#: Gauss-Newton (chord) iterations: after the third the estimates move by < 1e-3 σ.
ITERATIONS = 4
#: Rows after an invalid estimate left out of the inclinometer residuals [s]: five time
#: constants of the lag restarted there.
LAG_GAP = 5 * INCL_TIME_CONSTANT


def _uniform_std(band: float) -> float:
    return band / math.sqrt(3.0)


def _prior_std(name: str) -> float:
    """Prior σ of a geometry parameter [m]: its spec §6 tolerance band as a uniform."""
    radius = name.endswith(("r_p1", "r_p2"))
    return _uniform_std(PULLEY_RADIUS_TOL if radius else LENGTH_TOL)


def with_geometry(p: Params, values: dict[str, float]) -> Params:
    """``p`` with the geometry parameters ``values`` (dotted names of :data:`GEOMETRY_NAMES`)
    replaced, validated.

    Raises
    ------
    uhp.model.params.ParameterError
        The values make an invalid set (e.g. a four-bar that does not close).
    """
    sections = {"drive": {}, "pantograph": {}}
    for name, v in values.items():
        sec, field = name.split(".")
        sections[sec][field] = float(v)
    return dataclasses.replace(
        p,
        drive=dataclasses.replace(p.drive, **sections["drive"]),
        pantograph=dataclasses.replace(p.pantograph, **sections["pantograph"]),
    ).validated()


def is_jig_log(log: pd.DataFrame) -> bool:
    """Whether ``log`` is a calibration-jig log: it has :data:`JIG_COLUMNS` with a finite row."""
    if not set(JIG_COLUMNS) <= set(log.columns):
        return False
    return bool(np.isfinite(log[list(JIG_COLUMNS)].to_numpy(float)).all(axis=1).any())


# ---------------------------------------------------------------------------------------------
# the data of one log


class _Log(NamedTuple):
    name: str
    q_m: np.ndarray  # (N, 2) rad
    n: np.ndarray  # (N, 2) m, as logged
    dt: float  # s
    incl: np.ndarray | None  # (N, 2) rad (incl_x, incl_y), or None
    windows: list[tuple[np.ndarray, np.ndarray]]  # jig: (row indices, stated (x, y) [m])
    locked: bool  # the Pantograph locked at P0: the reference is P_Tr = 0


def _jig_windows(log: pd.DataFrame) -> list[tuple[np.ndarray, np.ndarray]]:
    """Runs of consecutive rows with the same finite stated jig point."""
    xy = log[list(JIG_COLUMNS)].to_numpy(float)
    ok = np.isfinite(xy).all(axis=1)
    change = np.ones(len(xy), bool)
    change[1:] = ~ok[:-1] | np.any(xy[1:] != xy[:-1], axis=1)
    starts = np.flatnonzero(change & ok)
    out = []
    for a in starts:
        b = a + 1
        while b < len(xy) and ok[b] and not change[b]:
            b += 1
        out.append((np.arange(a, b), xy[a].copy()))
    return out


def _read(name: str, log: pd.DataFrame, locked: bool = False) -> _Log:
    require_columns(log, ("t", "q_m1", "q_m2", "n_SA", "n_SB"), "the geometry calibration")
    t = log["t"].to_numpy(float)
    steps = np.diff(t[np.isfinite(t)])
    dt = float(np.median(steps)) if steps.size else math.nan
    if not (dt > 0 and np.all(np.abs(steps - dt) <= 1e-6 * dt)):
        raise IdentificationError(
            f"{name}: the geometry calibration needs uniformly sampled rows (the inclinometer's "
            "lag is modelled per sample)"
        )
    incl = None
    if {"incl_x", "incl_y"} <= set(log.columns) and not locked:  # (a locked bar does not tilt)
        incl = log[["incl_x", "incl_y"]].to_numpy(float)
    windows = _jig_windows(log) if is_jig_log(log) else []
    if incl is None and not windows and not locked:
        raise IdentificationError(
            f"{name}: a geometry log needs the inclinometer (incl_x, incl_y) or the jig "
            f"columns ({', '.join(JIG_COLUMNS)})"
        )
    return _Log(
        name,
        log[["q_m1", "q_m2"]].to_numpy(float),
        log[["n_SA", "n_SB"]].to_numpy(float),
        dt,
        incl,
        windows,
        locked,
    )


# ---------------------------------------------------------------------------------------------
# the unknowns and the residuals


class _Layout(NamedTuple):
    """The unknowns: the geometry, then per log its two bows (and two biases), then the lag."""

    names: tuple[str, ...]
    prior: np.ndarray  # values of the prior
    std: np.ndarray  # prior σ
    own: list[np.ndarray]  # per log: indices of its own nuisance unknowns (bows, biases)
    lag: int | None  # index of the inclinometer's time constant


def _layout(p: Params, logs: list[_Log], fixed: dict[str, float]) -> _Layout:
    names: list[str] = list(GEOMETRY_NAMES)
    prior = [float(getattr(getattr(p, n.split(".")[0]), n.split(".")[1])) for n in names]
    std = [fixed.get(n, _prior_std(n)) for n in names]
    own = []
    bow_std = _uniform_std(POT_BOW_MAX)
    for g in logs:
        start = len(names)
        names += [f"{g.name}: bow n_SA", f"{g.name}: bow n_SB"]
        prior += [0.0, 0.0]
        std += [bow_std, bow_std]
        if g.incl is not None:
            names += [f"{g.name}: bias incl_x", f"{g.name}: bias incl_y"]
            prior += [0.0, 0.0]
            std += [_uniform_std(INCL_BIAS_MAX)] * 2
        own.append(np.arange(start, len(names)))
    lag = None
    if any(g.incl is not None for g in logs):
        lag = len(names)
        names.append("inclinometer time constant")
        prior.append(INCL_TIME_CONSTANT)
        std.append(LAG_PRIOR_STD)
    return _Layout(tuple(names), np.array(prior), np.array(std), own, lag)


class _Estimate(NamedTuple):
    tilt: np.ndarray  # (N, 2) the bar's true tilts (incl_x, incl_y) = (-phi1, alpha), filled
    valid: np.ndarray  # (N,) bool
    P_Cn: np.ndarray  # (N, 2) horizontal handle position [m]
    P_Tr: np.ndarray  # (N, 2) horizontal transmission point [m]


def _estimate(p: Params, g: _Log, bow: np.ndarray) -> _Estimate:
    """The estimator on ``g`` with the potentiometers' bows taken out (spec §6's shape)."""
    n = g.n
    for _ in range(2):  # n_meas = n + b (1 - (n/R)²) inverted: the second pass leaves O(b³/R²)
        n = g.n - bow * (1.0 - (np.clip(n, -POT_RANGE, POT_RANGE) / POT_RANGE) ** 2)
    e = estimate_kinematics(p, g.q_m, n[:, 0], n[:, 1])
    valid = (e.flags & int(INVALIDATING)) == 0
    tilt = np.stack([-e.phi1, e.alpha], axis=-1)
    if not valid.any():
        tilt[:] = 0.0  # (nothing is fitted on such a log)
    elif not valid.all():  # the lag runs through invalid rows: fill them (they are not fitted)
        idx = np.arange(len(tilt))
        for j in range(2):
            tilt[:, j] = np.interp(idx, idx[valid], tilt[valid, j])
    return _Estimate(tilt, valid, e.P_Cn[:, :2], e.P_Tr[:, :2])


class _Masks(NamedTuple):
    blocks: np.ndarray  # (len // INCL_BLOCK,) bool: the inclinometer blocks fitted
    windows: list[np.ndarray]  # jig windows' rows with a valid estimate


def _masks(g: _Log, est: _Estimate) -> _Masks:
    """Rows fitted (fixed at the prior, so that the residual keeps its length)."""
    ok = est.valid.copy()
    gap = round(LAG_GAP / g.dt)
    for i in np.flatnonzero(~est.valid):  # the lag's memory of a filled row
        ok[i : i + gap] = False
    ok[:gap] = False  # the lag's unknown state at the log's start
    nb = len(ok) // INCL_BLOCK
    if g.incl is None and not g.locked:
        blocks = np.zeros(nb, bool)
    else:
        if g.incl is not None:
            ok &= np.isfinite(g.incl).all(axis=1)
        blocks = ok[: nb * INCL_BLOCK].reshape(nb, INCL_BLOCK).all(axis=1)
    windows = [w[est.valid[w]] for w, _ in g.windows]
    return _Masks(blocks, windows)


def _residual(g: _Log, m: _Masks, est: _Estimate, bias, tau: float) -> tuple[np.ndarray, ...]:
    """Raw residuals, measured minus predicted, per block of :data:`INCL_BLOCK` rows (M, 2):
    the inclinometer's [rad] or, for a locked log, ``P_Tr``'s horizontal position against 0
    [m]; and jig points (W, 2) [m] (stated position minus the estimate's mean over the
    window)."""
    incl = np.zeros((0, 2))
    if m.blocks.any():
        nb = len(m.blocks) * INCL_BLOCK
        if g.locked:
            e = -est.P_Tr[:nb]
        else:
            e = g.incl[:nb] - first_order_lag(est.tilt[:nb], g.dt, tau) - bias
        incl = e.reshape(-1, INCL_BLOCK, 2).mean(axis=1)[m.blocks]
    jig = np.array([xy - est.P_Cn[w].mean(axis=0) for w, (_, xy) in zip(m.windows, g.windows,
                                                                         strict=True)])  # fmt: skip
    return incl, jig.reshape(-1, 2)


class _Problem(NamedTuple):
    p: Params
    logs: list[_Log]
    lay: _Layout
    masks: list[_Masks]
    jig_std: list[np.ndarray]  # per log, per jig window: σ of its mean per axis [m]


def _geometry(prob: _Problem, x: np.ndarray) -> Params:
    n = len(GEOMETRY_NAMES)
    try:
        return with_geometry(prob.p, dict(zip(GEOMETRY_NAMES, x[:n], strict=True)))
    except ParameterError as exc:
        raise IdentificationError(f"geometry calibration left the valid parameters: {exc}") from exc


def _log_residual(
    prob: _Problem, i: int, x: np.ndarray, p_g: Params, est: _Estimate | None = None
) -> np.ndarray:
    """Log ``i``'s raw residual vector at the unknowns ``x`` (geometry ``p_g``; ``est`` the
    estimate at them if known: biases and the lag do not change it)."""
    g, own = prob.logs[i], prob.lay.own[i]
    tau = x[prob.lay.lag] if prob.lay.lag is not None else 0.0
    bias = x[own[2:4]] if g.incl is not None else None
    est = _estimate(p_g, g, x[own[:2]]) if est is None else est
    incl, jig = _residual(g, prob.masks[i], est, bias, tau)
    return np.concatenate([incl.ravel(), jig.ravel()])


def _residuals(prob: _Problem, x: np.ndarray) -> list[np.ndarray]:
    """Every log's raw residual vector at the unknowns ``x`` (the function fitted)."""
    p_g = _geometry(prob, x)
    return [_log_residual(prob, i, x, p_g) for i in range(len(prob.logs))]


def _jacobian(prob: _Problem, x: np.ndarray, step: float = FD_STEP) -> list[np.ndarray]:
    """Per log, ``∂r/∂x`` (rows of its residual, every unknown) by forward differences of
    ``step`` prior σ (the residual is linear in the geometry and the bows to ~1e-4 over such
    a step: a length's over 200 mm), central ones for the lag's time constant; a log's own
    nuisance moves only its residual, and its biases and the lag leave the estimate as it
    is."""
    lay = prob.lay
    p_x = _geometry(prob, x)
    base = [_estimate(p_x, g, x[own[:2]]) for g, own in zip(prob.logs, lay.own, strict=True)]
    r0 = [_log_residual(prob, i, x, p_x, e) for i, e in enumerate(base)]
    J = [np.zeros((len(r), len(x))) for r in r0]
    n_geo = len(GEOMETRY_NAMES)
    for j in range(len(x)):
        reuse = j == lay.lag
        if j < n_geo:
            logs = range(len(prob.logs))
        elif reuse:
            logs = [i for i, g in enumerate(prob.logs) if g.incl is not None]
        else:
            logs = [i for i, own in enumerate(lay.own) if j in own]
            reuse = all(j in lay.own[i][2:] for i in logs)  # a bias
        up, down = x.copy(), x.copy()
        up[j] += step * lay.std[j]
        if j == lay.lag:  # curved (exp(-dt/tau)) and cheap: central, one-sided at tau = 0
            down[j] = max(x[j] - step * lay.std[j], 0.0)
        p_up = p_x if j >= n_geo else _geometry(prob, up)
        for i in logs:
            e = base[i] if reuse else None
            r_down = r0[i] if down[j] == x[j] else _log_residual(prob, i, down, p_x, e)
            r_up = _log_residual(prob, i, up, p_up, e)
            J[i][:, j] = (r_up - r_down) / (up[j] - down[j])
    return J


def sensitivities(
    logs: Sequence[tuple[str, pd.DataFrame]],
    p: Params,
    *,
    locked: Sequence[tuple[str, pd.DataFrame]] = (),
    step: float = FD_STEP,
) -> tuple[tuple[str, ...], np.ndarray]:
    """The regressor of :func:`identify_geometry` at ``p``: the residuals' derivatives by the
    unknowns, by forward differences of ``step`` prior σ (for checking the step).

    Returns
    -------
    names : tuple of str
        The unknowns: :data:`GEOMETRY_NAMES`, then each log's bows (and biases), then the
        inclinometer's time constant.
    J : (rows, len(names)) ndarray
        Residual units (rad or m) per unknown's unit (m, rad or s).
    """
    prob = _problem(logs, locked, p, {}, JIG_ACCURACY)
    return prob.lay.names, np.concatenate(_jacobian(prob, prob.lay.prior.copy(), step))


def _weights(prob: _Problem, res: list[np.ndarray]) -> list[np.ndarray]:
    """Per log, 1/σ of each residual row: the inclinometer's (or the locked ``P_Tr``'s) per
    axis from the residuals' RMS (at least :data:`WEIGHT_FLOOR` of the spec's noise), the
    jig's from its accuracy and the window's scatter."""
    out = []
    for g, m, r, js in zip(prob.logs, prob.masks, res, prob.jig_std, strict=True):
        nb = int(m.blocks.sum())
        incl = r[: 2 * nb].reshape(nb, 2)
        noise = POT_NOISE_STD if g.locked else INCL_NOISE_STD
        floor = WEIGHT_FLOOR * noise / math.sqrt(INCL_BLOCK)
        s = np.maximum(np.sqrt(np.mean(incl**2, axis=0)), floor) if nb else np.ones(2)
        out.append(np.concatenate([np.tile(1.0 / s, nb), 1.0 / js.ravel()]))
    return out


def _problem(
    logs: Sequence[tuple[str, pd.DataFrame]],
    locked: Sequence[tuple[str, pd.DataFrame]],
    p: Params,
    fixed: dict[str, float],
    accuracy: float,
) -> _Problem:
    """The logs read, the unknowns laid out and the rows fitted (at the prior ``p``)."""
    data = [_read(name, log) for name, log in logs]
    data += [_read(name, log, locked=True) for name, log in locked]
    lay = _layout(p, data, fixed)
    masks, jig_std = [], []
    for g in data:
        est = _estimate(p, g, np.zeros(2))
        m = _masks(g, est)
        masks.append(m)
        # a window's mean: the jig's placement (uniform) and the scatter of its samples, taken
        # as correlated over a block (the estimate's noise is white, the fixture's is not)
        scatter = [est.P_Cn[w].var(axis=0) / max(len(w) / INCL_BLOCK, 1.0) for w in m.windows]
        jig_std.append(np.sqrt(_uniform_std(accuracy) ** 2 + np.array(scatter).reshape(-1, 2)))
    if not any(len(m.windows) for m in masks) and not any(m.blocks.any() for m in masks):
        raise IdentificationError("the geometry logs have no valid rows to fit")
    return _Problem(p, data, lay, masks, jig_std)


class _Fit(NamedTuple):
    x: np.ndarray  # the unknowns
    covariance: np.ndarray  # their posterior covariance
    A: np.ndarray  # whitened regressor scaled by the prior σ (rows: data only)
    residuals: list[np.ndarray]  # raw, per log
    weights: list[np.ndarray]


def _gauss_newton(prob: _Problem) -> _Fit:
    """Gauss-Newton on ``|W r(x)|² + |(x - prior)/σ|²`` in prior-scaled unknowns.

    The sensitivities are computed once, at the prior (a chord method): over a tolerance
    band they change by a fraction of a percent (lengths of 0.5 mm against 200 mm), so the
    iteration, which evaluates the residual exactly each time, converges to the same minimum
    at that rate.  The weights are re-estimated from the residuals at every step (at the
    prior they carry the geometry's misfit)."""
    lay = prob.lay
    x = lay.prior.copy()
    J = np.concatenate(_jacobian(prob, x)) * lay.std
    res = _residuals(prob, x)
    for _ in range(ITERATIONS):
        w = np.concatenate(_weights(prob, res))
        A = w[:, None] * J
        z = (x - lay.prior) / lay.std
        H = A.T @ A + np.eye(len(x))
        x = x + lay.std * np.linalg.solve(H, -(A.T @ (w * np.concatenate(res)) + z))
        if lay.lag is not None:  # (a sensor without lag: the step may overshoot past 0)
            x[lay.lag] = max(x[lay.lag], 0.0)
        res = _residuals(prob, x)
    W = _weights(prob, res)
    A = np.concatenate(W)[:, None] * J
    cov_z = np.linalg.inv(A.T @ A + np.eye(len(x)))
    return _Fit(x, cov_z * np.outer(lay.std, lay.std), A, res, W)


# ---------------------------------------------------------------------------------------------
# the result and its identifiability analysis


@dataclass(frozen=True)
class GeometryCalibration:
    """Result of :func:`identify_geometry` (lengths in m).

    Attributes
    ----------
    names : tuple of str
        :data:`GEOMETRY_NAMES`: every geometry parameter fitted (dotted names).
    values, std : (n,) ndarray
        Calibrated values and their standard errors [m]; a parameter the logs do not see keeps
        the parameter set's value and the prior's σ (its tolerance over √3).
    covariance : (n, n) ndarray
        Their covariance [m²] (after the nuisance parameters).
    prior, tolerance : (n,) ndarray
        The parameter set's values and the tolerance band half-widths (spec §6) [m].
    identified : tuple of str
        Names whose standard error is below :data:`IDENTIFIED_SHARE` of the prior σ.
    L_C, L_C_std : float
        ``L_C = l4 + d1 + l7`` and its standard error [m]: identified as a sum only (the split
        follows the prior, equal shares).
    L_C_identified : bool
    singular_values : ndarray
        Of the whitened regressor with every unknown scaled by its prior σ, geometry and
        nuisance; 0 is a direction no log sees, < 1 one the prior determines more than the data.
    geometry_singular_values : (k,) ndarray
        The same for the ``k`` geometry parameters that some log sees, after the nuisance
        parameters are fitted (square roots of the eigenvalues of the Schur complement of the
        information), with ``geometry_directions`` their unit vectors (columns) over ``names``
        (zero on the parameters no log sees).
    geometry_directions : (n, k) ndarray
    nuisance, nuisance_std : dict of str to float
        Bows [m] and biases [rad] per log, the inclinometer's time constant [s].
    rms : dict of str to dict of str to float
        Residual RMS per log over its blocks: ``"inclinometer"`` [rad] or, for a locked log,
        ``"lock"`` (``P_Tr`` against 0) [m]; and ``"jig"``, the jig's points [m] (NaN where the
        log has none).
    params : Params
        The parameter set with the calibrated geometry.
    notes : tuple of str
        The identifiability analysis in words.
    """

    names: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    prior: np.ndarray
    tolerance: np.ndarray
    identified: tuple[str, ...]
    L_C: float
    L_C_std: float
    L_C_identified: bool
    singular_values: np.ndarray
    geometry_singular_values: np.ndarray
    geometry_directions: np.ndarray
    nuisance: dict[str, float]
    nuisance_std: dict[str, float]
    rms: dict[str, dict[str, float]]
    params: Params
    notes: tuple[str, ...]

    @property
    def provenance(self) -> dict[str, str]:
        """The procedure behind each parameter the calibration changed (for the identified
        file's ``[provenance]`` table): identified, the split of ``L_C``, or fitted without an
        accuracy claim; the parameters no log sees are not listed (they keep the set's)."""
        out = {}
        for n, v, v0 in zip(self.names, self.values, self.prior, strict=True):
            if n in self.identified:
                out[n] = "geometry calibration (jig, inclinometer, locked drums)"
            elif n in L_C_NAMES and self.L_C_identified:
                out[n] = "geometry calibration: the sum l4 + d1 + l7 (split by the prior)"
            elif v != v0:
                out[n] = "geometry calibration, no accuracy claimed (prior-dominated)"
        return out

    def covariance_table(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """``(names, std, corr)`` of the parameters in :meth:`provenance` (for the identified
        file's ``[covariance]`` table): standard errors [m] and their correlation matrix,
        which carries the ``L_C`` sum's being known better than its parts."""
        keep = [i for i, n in enumerate(self.names) if n in self.provenance]
        C = self.covariance[np.ix_(keep, keep)]
        std = np.sqrt(np.diag(C))
        return tuple(self.names[i] for i in keep), std, C / np.outer(std, std)

    def table(self) -> pd.DataFrame:
        """One row per parameter: value, prior, standard error, tolerance, identified [m]."""
        return pd.DataFrame(
            {
                "value": self.values,
                "prior": self.prior,
                "std": self.std,
                "tolerance": self.tolerance,
                "identified": [n in self.identified for n in self.names],
            },
            index=pd.Index(self.names, name="parameter"),
        )


def _direction(v: np.ndarray, names: Sequence[str]) -> str:
    """A unit vector as ``0.71 l4 - 0.71 d1`` (components above 0.2)."""
    v = v * np.sign(v[np.argmax(np.abs(v))])
    parts = [f"{c:+.2f} {n.split('.')[-1]}" for c, n in zip(v, names, strict=True) if abs(c) > 0.2]
    return " ".join(parts).lstrip("+")


def _schur(A: np.ndarray, n_geo: int, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values and directions (n_geo, k) of the ``k`` geometry parameters some log
    sees, after the nuisance (prior-scaled units)."""
    Ag, An = A[:, :n_geo][:, seen], A[:, n_geo:]
    Ngg = Ag.T @ Ag
    if An.shape[1]:
        Ngn = Ag.T @ An
        Ngg = Ngg - Ngn @ np.linalg.solve(An.T @ An + np.eye(An.shape[1]), Ngn.T)
    w, V = np.linalg.eigh(0.5 * (Ngg + Ngg.T))
    order = np.argsort(w)[::-1]
    directions = np.zeros((n_geo, seen.sum()))
    directions[seen] = V[:, order]
    return np.sqrt(np.clip(w[order], 0.0, None)), directions


def _notes(cal: dict, std: np.ndarray, prior_std: np.ndarray, seen: np.ndarray) -> list[str]:
    names = GEOMETRY_NAMES
    notes = []
    s, V = cal["geometry_singular_values"], cal["geometry_directions"]
    notes.append(
        "singular values of the geometry that the logs see (prior-scaled, after the "
        "nuisance): " + ", ".join(f"{v:.3g}" for v in s)
    )
    unseen = [n for n, ok in zip(names, seen, strict=True) if not ok]
    never = [n.split(".")[-1] for n in unseen if n not in L_C_NAMES]
    if never:
        notes.append(
            f"not identifiable: {', '.join(never)} enter neither P_Cn nor the bar's tilt (the "
            "lower cables' pulleys and the four-bar), so no position reference sees them; "
            "kept at the parameter set's values"
        )
    if any(n in L_C_NAMES for n in unseen):
        notes.append(
            "not identifiable from these logs: l4, d1, l7 enter P_Cn (as their sum L_C) but not "
            "the bar's tilt, and only a calibration-jig log sees P_Cn; kept at the parameter "
            "set's values"
        )
    for k in np.flatnonzero(s < 1.0):
        notes.append(
            f"not identifiable: the combination {_direction(V[:, k], names)} (singular value "
            f"{s[k]:.2g}): the prior holds it"
            + (" (only l4 + d1 + l7 enters P_Cn)" if np.abs(V[[5, 6, 8], k]).sum() > 1.0 else "")
        )
    for n, v, se, ps in zip(names, cal["values"], std, prior_std, strict=True):
        verdict = "identified" if se < IDENTIFIED_SHARE * ps else "not identified (prior)"
        if n in NOT_CLAIMED:
            verdict = "fitted, no accuracy claimed (µm-level sensitivity, NOT_CLAIMED)"
        notes.append(
            f"{n} = {1e3 * v:.4f} mm ± {1e6 * se:.2g} µm (tolerance ±{1e6 * ps * math.sqrt(3):.0f}"
            f" µm): {verdict}"
        )
    return notes


def identify_geometry(
    logs: Sequence[tuple[str, pd.DataFrame]],
    p: Params,
    *,
    locked: Sequence[tuple[str, pd.DataFrame]] = (),
    prior_std: dict[str, float] | None = None,
    jig_accuracy: float = JIG_ACCURACY,
) -> GeometryCalibration:
    """Calibrate the geometry of ``p`` from logs with a position reference (module docstring).

    Parameters
    ----------
    logs : sequence of (name, DataFrame)
        Spec §8 logs: inclinometer logs with a free Pantograph (``incl_x``, ``incl_y``; e.g.
        ``uhp simulate excite-workspace``) and calibration-jig logs (:data:`JIG_COLUMNS`;
        ``uhp simulate calibration-jig``); a jig log's inclinometer is used too.  Without a jig
        log ``L_C`` is not identifiable (the notes say so).
    p : Params
        The parameter set calibrated; its geometry is the prior.
    locked : sequence of (name, DataFrame)
        Logs with the Pantograph locked at ``P0`` (``uhp simulate excite-motor``): a position
        reference too, ``P_Tr = 0`` while the drums move, which gives the drum radius ``r_p1``
        from the potentiometers against the encoders (the motor fit's radius, here fitted
        with the rest of the geometry).
    prior_std : dict of str to float, optional
        Prior σ [m] by dotted name instead of the tolerance's.
    jig_accuracy : float
        Half-width of the jig's points' errors per horizontal axis [m] (uniform).

    Returns
    -------
    GeometryCalibration
        Its ``params`` is ``p`` with the calibrated geometry.

    Raises
    ------
    IdentificationError
        No log with a position reference, rows not uniformly sampled, or a fit that leaves
        the valid parameter sets.
    """
    if not logs and not locked:
        raise IdentificationError("the geometry calibration needs at least one log")
    prob = _problem(logs, locked, p, dict(prior_std or {}), jig_accuracy)
    fit = _gauss_newton(prob)
    n = len(GEOMETRY_NAMES)
    lay = prob.lay
    std = np.sqrt(np.diag(fit.covariance))
    a = np.array([name in L_C_NAMES for name in GEOMETRY_NAMES], float)
    L_C_std = float(np.sqrt(a @ fit.covariance[:n, :n] @ a))
    seen = np.linalg.norm(fit.A[:, :n], axis=0) > 1e-9 * max(np.linalg.norm(fit.A), 1.0)
    s_geo, V_geo = _schur(fit.A, n, seen)
    identified = tuple(
        name for name, se, ps in zip(GEOMETRY_NAMES, std[:n], lay.std[:n], strict=True)
        if se < IDENTIFIED_SHARE * ps and name not in NOT_CLAIMED
    )  # fmt: skip
    L_C_ok = L_C_std < IDENTIFIED_SHARE * float(np.sqrt(a @ lay.std[:n] ** 2))
    parts = {"values": fit.x[:n], "geometry_singular_values": s_geo, "geometry_directions": V_geo}
    notes = _notes(parts, std[:n], lay.std[:n], seen)
    notes.append(
        f"L_C = l4 + d1 + l7 = {1e3 * (a @ fit.x[:n]):.4f} mm ± {1e6 * L_C_std:.2g} µm: "
        + ("identified" if L_C_ok else "not identified (needs a jig log)")
    )
    rms = {}
    for g, m, r in zip(prob.logs, prob.masks, fit.residuals, strict=True):
        nb = 2 * int(m.blocks.sum())
        rms[g.name] = {
            "lock" if g.locked else "inclinometer": (
                float(np.sqrt(np.mean(r[:nb] ** 2))) if nb else math.nan
            ),
            "jig": float(np.sqrt(np.mean(r[nb:] ** 2))) if len(r) > nb else math.nan,
        }
    return GeometryCalibration(
        names=GEOMETRY_NAMES, values=fit.x[:n], std=std[:n], covariance=fit.covariance[:n, :n],
        prior=lay.prior[:n], tolerance=lay.std[:n] * math.sqrt(3.0), identified=identified,
        L_C=float(a @ fit.x[:n]), L_C_std=L_C_std, L_C_identified=bool(L_C_ok),
        singular_values=np.linalg.svd(fit.A, compute_uv=False),
        geometry_singular_values=s_geo, geometry_directions=V_geo,
        nuisance={k: float(v) for k, v in zip(lay.names[n:], fit.x[n:], strict=True)},
        nuisance_std={k: float(v) for k, v in zip(lay.names[n:], std[n:], strict=True)},
        rms=rms, params=_geometry(prob, fit.x), notes=tuple(notes),
    )  # fmt: skip
