"""The absolute scales: force-sensor gains, spring sums and pretension from known references.

The motor and Pantograph fits see only products: the motor fit ``g (k_upper + k_lower)`` per
drum (the torque gain times the spring sum), the Pantograph fit the force sensor's reading
against the drive's force, so a common scale of the springs, the force sensor's gains and
``k_t`` cannot be told apart from those logs (docs/identification.md).  Two procedures a lab
carries out fix them (:mod:`uhp.twin.procedures` simulates both):

* **Known weights, drums held** (columns ``F_known_x/y/z``): weights of known mass hung over a
  pulley pull the handle horizontally (and straight down), the drives hold the drums at 0.  At
  each rest the force sensor reads the weight: its gain per axis (:func:`force_gains`); and
  the springs balance it through the Pantograph, ``J_Trᵀ (F_Tr(P_Tr; s, T0) - c F_known) =
  G(q)`` at the pose the potentiometers give: the absolute spring sum of each drum
  (:func:`spring_scales`).  With the motor fit's ``g × spring sum`` that is the torque gain,
  hence ``k_t`` (:func:`apply_scales` then :func:`uhp.identify.motor.apply_motor`).
* **Tension meter at rest** (column ``T_meter_A``): ``T0 = T_A - k_A n_A`` (:func:`pretension`).

:func:`identify_scales` runs both; every estimate carries a standard error that includes the
references' own uncertainty (weights, meter, the prior's pretension and gravity), and the
static fit's scaled regressor is reported with its singular values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ..model import drive, pantograph
from ..model import dynamics as dy
from ..model.params import Params
from ..model.sensors import POT_BOW_MAX, POT_RANGE
from .motor import IdentificationError, require_columns

__all__ = [
    "FORCE_COLUMNS",
    "KNOWN_FORCE_COLUMNS",
    "MIN_HOLD_ROWS",
    "MIN_SINGULAR_RATIO",
    "TENSION_COLUMN",
    "ForceGains",
    "Holds",
    "ScaleIdentification",
    "SpringFit",
    "apply_scales",
    "correct_force",
    "force_gains",
    "identify_scales",
    "inclinometer_bias",
    "is_tension_log",
    "is_weight_log",
    "lever_se",
    "pretension",
    "spring_scales",
    "torque_constant_se",
    "weight_holds",
]

KNOWN_FORCE_COLUMNS = ("F_known_x", "F_known_y", "F_known_z")  #: [N] the weights' known force
TENSION_COLUMN = "T_meter_A"  #: [N] a tension meter's reading of cable A at rest
FORCE_COLUMNS = ("F_Cn_x", "F_Cn_y", "F_Cn_z")
MIN_HOLD_ROWS = 200  #: fewest settled rows of a hold that count (0.2 s at 1 kHz)
#: [-] Uniform half-width of a known force's error (the weights' masses and the pulley's
#: friction: :data:`uhp.twin.scenarios.KNOWN_WEIGHT_MASS_ERROR`).
KNOWN_FORCE_ERROR = 1.0e-3
#: [N] Uniform half-width of the tension meter's error
#: (:data:`uhp.twin.procedures.TENSION_METER_ACCURACY`).
TENSION_METER_ACCURACY = 0.5
#: [-] Relative standard uncertainty of the prior's gravity (the bodies' CAD values: masses
#: ±5 %, CM offsets ±5 mm: ±2.9 % on ``S[0]``, :func:`uhp.identify.pantograph.gravity_prior`).
GRAVITY_PRIOR_REL = 0.029
#: [-] Relative standard uncertainty of a prior ``T0`` (spec §6: ±10 %, uniform).
T0_PRIOR_REL = 0.10 / math.sqrt(3.0)
#: [m] Standard uncertainty of a Pantograph length (spec §6: ±0.5 mm, uniform): the lever
#: ``c = L_C / l3`` from the handle to ``P_Tr`` scales the known force as the drive sees it.
LENGTH_SE = 0.5e-3 / math.sqrt(3.0)
#: The static fit's smallest scaled singular value must be at least this share of its
#: largest (a full set of holds gives ≈ 0.6; pulls along one axis leave the other drum's
#: spring sum to second-order terms, ≈ 0.01).
MIN_SINGULAR_RATIO = 0.05
#: [m] Least error of ``P_Tr`` at the unloaded rests from the potentiometers (the bows' fit
#: leaves ≈ 2 µm on the twin, more than its standard error says).
POSE_FLOOR = 5e-6
_SPRING_TOL = 0.02  # spec §6: k_S ±2 %: the scale of the static fit's spring columns
_DRUM_COLUMNS = ("q_m1", "q_m2", "n_SA", "n_SB")


def is_weight_log(log: pd.DataFrame) -> bool:
    """Whether ``log`` is a known-weights log (it has :data:`KNOWN_FORCE_COLUMNS`)."""
    return set(KNOWN_FORCE_COLUMNS) <= set(log.columns)


def is_tension_log(log: pd.DataFrame) -> bool:
    """Whether ``log`` carries a tension meter's reading (:data:`TENSION_COLUMN`)."""
    return TENSION_COLUMN in log.columns


class Holds(NamedTuple):
    """The settled rests of known-weights logs, one row per hold (``H`` holds), SI units."""

    q_m: np.ndarray  #: (H, 2) mean drum angles [rad]
    n_S: np.ndarray  #: (H, 2) mean potentiometer readings n_SA, n_SB [m]
    F_meas: np.ndarray  #: (H, 3) mean force-sensor reading [N]
    F_known: np.ndarray  #: (H, 3) the known force on the handle [N]
    rows: np.ndarray  #: (H,) samples averaged
    incl: np.ndarray  #: (H, 2) mean inclinometer readings incl_x, incl_y [rad] (NaN: none)


class ForceGains(NamedTuple):
    """The force sensor's gains per world axis from the known weights (NaN: axis not pulled)."""

    gain: np.ndarray  #: (3,) reading / force [-]
    gain_se: np.ndarray  #: (3,) standard errors (with the weights' error) [-]
    offset: np.ndarray  #: (3,) reading without force [N]


class SpringFit(NamedTuple):
    """The static balance's fit (:func:`spring_scales`)."""

    scale: np.ndarray  #: (2,) factor on the prior's spring sums k_A + k_C, k_B + k_D [-]
    bow: np.ndarray  #: (2,) potentiometer bows of n_SA, n_SB [m]
    covariance: np.ndarray  #: (5, 5) of (scale_1, scale_2, bow_A, bow_B, T0) [-, m, N]
    singular_values: np.ndarray  #: (4,) of the scaled Jacobian (module docstring) [N·m]
    rms_residual: float  #: [N·m] over both coordinates of every hold


def weight_holds(logs: pd.DataFrame | Sequence[pd.DataFrame]) -> Holds:
    """Average each settled hold of known-weights logs (:data:`KNOWN_FORCE_COLUMNS`).

    A hold is a run of consecutive rows with finite, identical ``F_known_*`` and finite
    ``q_m``, ``n_S`` and ``F_Cn``, of at least :data:`MIN_HOLD_ROWS` rows.

    Raises
    ------
    IdentificationError
        A column is missing, or fewer than three holds.
    """
    frames = [logs] if isinstance(logs, pd.DataFrame) else list(logs)
    cols = _DRUM_COLUMNS + FORCE_COLUMNS + KNOWN_FORCE_COLUMNS
    parts = []
    for log in frames:
        require_columns(log, cols, "the known-weights fit")
        x = log[list(cols)].to_numpy(float)
        ok = np.all(np.isfinite(x), axis=1)
        Fk = x[:, -3:]
        new = np.ones(len(x), dtype=bool)
        new[1:] = ~ok[1:] | ~ok[:-1] | np.any(Fk[1:] != Fk[:-1], axis=1)
        run = np.cumsum(new)
        incl = np.full((len(x), 2), np.nan)
        if {"incl_x", "incl_y"} <= set(log.columns):
            incl = log[["incl_x", "incl_y"]].to_numpy(float)
        g = pd.DataFrame(np.hstack([x, incl])[ok]).groupby(run[ok])
        means, sizes = g.mean().to_numpy(), g.size().to_numpy()
        parts.append((means[sizes >= MIN_HOLD_ROWS], sizes[sizes >= MIN_HOLD_ROWS]))
    m = np.concatenate([a for a, _ in parts])
    if len(m) < 3:
        raise IdentificationError(
            f"the known-weights fit needs at least 3 settled holds of {MIN_HOLD_ROWS} rows "
            f"with finite F_known_x/y/z, found {len(m)}"
        )
    rows = np.concatenate([n for _, n in parts])
    return Holds(m[:, 0:2], m[:, 2:4], m[:, 4:7], m[:, 7:10], rows, m[:, 10:12])


def force_gains(holds: Holds) -> ForceGains:
    """The force sensor's gain and offset per world axis: ``F_meas = gain F_known + offset``.

    Least squares over the holds, per axis; an axis without two different known forces gets
    NaN.  The standard error adds the known forces' own error (:data:`KNOWN_FORCE_ERROR`,
    uniform, fully correlated over the holds: the conservative case) to the fit's.
    """
    gain, se, off = np.full(3, np.nan), np.full(3, np.nan), np.full(3, np.nan)
    for a in range(3):
        x, y = holds.F_known[:, a], holds.F_meas[:, a]
        if np.ptp(x) <= 0.0 or len(x) < 3:
            continue
        A = np.stack([x, np.ones_like(x)], axis=-1)
        sol, *_ = np.linalg.lstsq(A, y, rcond=None)
        r = y - A @ sol
        cov = (r @ r) / (len(x) - 2) * np.linalg.inv(A.T @ A)
        gain[a], off[a] = sol
        se[a] = math.sqrt(cov[0, 0] + (sol[0] * KNOWN_FORCE_ERROR) ** 2 / 3.0)
    return ForceGains(gain, se, off)


def _pots_true(n_meas: np.ndarray, bow: float) -> np.ndarray:
    """Invert the potentiometer's bow ``ñ = n + b (1 - (n/R)²)`` (spec §6) [m]."""
    n0 = n_meas - bow
    return n_meas - bow * (1.0 - (n0 / POT_RANGE) ** 2)


def _with(p: Params, scale: np.ndarray, T0: float, g_scale: float = 1.0) -> Params:
    """``p`` with each drum's springs scaled, pretension ``T0`` and gravity scaled."""
    k = np.asarray(p.drive.k_S, dtype=float) * np.asarray(scale, dtype=float)[[0, 1, 0, 1]]
    d = dataclasses.replace(p.drive, k_S=tuple(float(v) for v in k), T0=float(T0))
    pp = p.pantograph
    if g_scale != 1.0:
        pp = dataclasses.replace(pp, g=pp.g * g_scale)
    return dataclasses.replace(p, drive=d, pantograph=pp)


def _balance(
    p: Params, holds: Holds, scale, bow, T0: float, f_scale: float = 1.0, g_scale: float = 1.0
) -> np.ndarray:
    """Static balance ``J_Trᵀ (F_Tr - c F_known) - G(q)`` of every hold, (2 H,) [N·m]."""
    ps = _with(p, scale, T0, g_scale)
    nA = _pots_true(holds.n_S[:, 0], bow[0])
    nB = _pots_true(holds.n_S[:, 1], bow[1])
    P = drive.solve_transmission_point(ps, holds.q_m, nA, nB, errors="flag").P_Tr
    q = np.stack(pantograph.plane_angles(ps, P), axis=-1)
    F = drive.drive_state(ps, P, holds.q_m, form="gradient").F_Tr
    r = dy.generalised_force(ps, q, F, f_scale * holds.F_known) - dy.gravity(ps, q)
    return r.ravel()


def spring_scales(holds: Holds, p: Params, T0_se: float) -> SpringFit:
    """Each drum's absolute spring sum from the static balance of the known-weight holds.

    Unknowns: the factors ``s_j`` on ``p``'s spring sums (``k_A, k_C`` scaled by ``s_1``,
    ``k_B, k_D`` by ``s_2``; the upper/lower split is ``p``'s) and the two potentiometers'
    bows (spec §6 shape), by nonlinear least squares on :func:`_balance` (the pose from the
    potentiometers and encoders, the drive's gradient-form force, ``p``'s geometry, ``T0`` and
    bodies).  The covariance is the fit's (residual scatter) plus the propagated uncertainty of
    ``T0`` (``T0_se``), of the prior's gravity (:data:`GRAVITY_PRIOR_REL`) and of the known
    forces (:data:`KNOWN_FORCE_ERROR`) with the lever's (:func:`lever_se`).  The Jacobian's
    columns are scaled by the spec's tolerances (2 % on ``s``, the bow's 60 µm) for its
    singular values.

    Raises
    ------
    IdentificationError
        The holds do not determine the four unknowns (a drum never loaded) or the fit fails.
    """
    T0 = p.drive.T0
    tol = np.array([_SPRING_TOL, _SPRING_TOL, POT_BOW_MAX, POT_BOW_MAX])

    def fun(z: np.ndarray) -> np.ndarray:
        x = z * tol
        return _balance(p, holds, 1.0 + x[:2], x[2:], T0)

    sol = least_squares(fun, np.zeros(4), method="lm", x_scale=1.0)
    J = sol.jac
    sv = np.linalg.svd(J, compute_uv=False)
    if not (np.all(np.isfinite(sol.fun)) and sv[-1] > MIN_SINGULAR_RATIO * sv[0]):
        raise IdentificationError(
            "the known-weights holds do not determine both drums' spring sums and the "
            f"potentiometer bows (singular values {np.array2string(sv, precision=3)} N m): "
            "pull along both x and y"
        )
    dof = max(J.shape[0] - J.shape[1], 1)
    sigma2 = float(sol.fun @ sol.fun) / dof
    Jp = np.linalg.pinv(J)
    cov_z = sigma2 * np.linalg.inv(J.T @ J)
    z = sol.x
    x = z * tol
    base = sol.fun
    sens = []  # d z / d(reference): T0 [N], gravity [-], known force [-]
    for kw, h in (({"T0": T0 + 1.0}, 1.0), ({"g_scale": 1.01}, 0.01), ({"f_scale": 1.001}, 1e-3)):
        args = {"T0": T0, **kw}
        dr = (_balance(p, holds, 1.0 + x[:2], x[2:], **args) - base) / h
        sens.append(-Jp @ dr)
    sd = (T0_se, GRAVITY_PRIOR_REL, math.hypot(KNOWN_FORCE_ERROR / math.sqrt(3.0), lever_se(p)))
    for dz, s in zip(sens, sd, strict=True):
        cov_z = cov_z + s * s * np.outer(dz, dz)
    cov = np.zeros((5, 5))
    cov[:4, :4] = cov_z * np.outer(tol, tol)
    cov[:4, 4] = cov[4, :4] = sens[0] * tol * T0_se**2
    cov[4, 4] = T0_se**2
    rms = float(np.sqrt(np.mean(base**2)))
    return SpringFit(1.0 + x[:2], x[2:], cov, sv, rms)


def inclinometer_bias(
    holds: Holds, p: Params, bow: np.ndarray, bow_se: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The inclinometer's biases ``(incl_x, incl_y)`` [rad] from the unloaded holds.

    At rest without a weight the pose from the potentiometers (bows corrected) and encoders is
    known to micrometres (:func:`uhp.model.drive.solve_transmission_point`), so each axis's bias is
    its mean reading less the bar's tilt there (spec §6: ``incl_y = alpha``, ``incl_x =
    -phi1``); the standard error counts the scatter over the holds and the bows' error over
    ``l3``.  NaN without inclinometer columns or unloaded holds.
    """
    rest = np.all(holds.F_known == 0.0, axis=1) & np.all(np.isfinite(holds.incl), axis=1)
    if not rest.any():
        return np.full(2, np.nan), np.full(2, np.nan)
    nA = _pots_true(holds.n_S[rest, 0], bow[0])
    nB = _pots_true(holds.n_S[rest, 1], bow[1])
    P = drive.solve_transmission_point(p, holds.q_m[rest], nA, nB, errors="flag").P_Tr
    alpha, phi1 = pantograph.plane_angles(p, P)
    b = holds.incl[rest] - np.stack([-phi1, alpha], axis=-1)
    scatter = b.std(axis=0, ddof=1) / math.sqrt(len(b)) if len(b) > 1 else np.zeros(2)
    # n_SB moves phi1 (incl_x): the bows' errors, at least POSE_FLOOR, over l3
    pose = np.maximum(np.asarray(bow_se[::-1], dtype=float), POSE_FLOOR) / p.pantograph.l3
    return b.mean(axis=0), np.hypot(scatter, pose)


def lever_se(p: Params) -> float:
    """Relative standard uncertainty of the lever ``c = (l4 + d1 + l7) / l3`` [-] from the
    lengths' tolerance (:data:`LENGTH_SE` each): ``F_known`` enters the balance as ``c F``."""
    return math.hypot(LENGTH_SE / p.pantograph.l3, math.sqrt(3.0) * LENGTH_SE / p.L_C)


def torque_constant_se(
    ident: ScaleIdentification, drum: int, products_rel_se: float, k_t: float
) -> float:
    """Standard error of drum ``drum``'s (0, 1) ``k_t = k_t_reported r² K / (g K)`` [N·m/A]
    with its spring sum ``K`` of ``ident`` and the motor fit's product's relative standard
    error ``products_rel_se`` (of ``g (k_upper + k_lower)``) [-]."""
    i = ident.names.index(f"drive.spring_sum_{drum + 1}")
    return k_t * math.hypot(ident.std[i] / ident.values[i], products_rel_se)


def pretension(
    logs: pd.DataFrame | Sequence[pd.DataFrame],
    p: Params,
    bow_A: float = 0.0,
    bow_A_se: float = POT_BOW_MAX / math.sqrt(3.0),
) -> tuple[float, float]:
    """``T0`` from a tension meter on cable A at rest: ``T0 = T_A - k_A n_A`` [N].

    ``T_A`` is the mean of :data:`TENSION_COLUMN`, ``n_A`` the mean potentiometer reading
    ``n_SA`` corrected by its bow ``bow_A`` [m] (from :func:`spring_scales`; default 0 with the
    spec's ±60 µm as its uncertainty).  The standard error counts the meter's accuracy
    (:data:`TENSION_METER_ACCURACY`, uniform), its noise over the rows and the bow's
    uncertainty times ``k_A``.

    Returns
    -------
    T0, T0_se : float
        [N].

    Raises
    ------
    IdentificationError
        A column is missing or no row is finite.
    """
    frames = [logs] if isinstance(logs, pd.DataFrame) else list(logs)
    T, n = [], []
    for log in frames:
        require_columns(log, ("n_SA", TENSION_COLUMN), "the tension-meter fit")
        x = log[["n_SA", TENSION_COLUMN]].to_numpy(float)
        ok = np.all(np.isfinite(x), axis=1)
        n.append(x[ok, 0])
        T.append(x[ok, 1])
    Tm, nm = np.concatenate(T), np.concatenate(n)
    if Tm.size == 0:
        raise IdentificationError(f"no row has a finite {TENSION_COLUMN} and n_SA")
    k_A = p.drive.k_S[0]
    T0 = float(np.mean(Tm) - k_A * np.mean(_pots_true(nm, bow_A)))
    var = TENSION_METER_ACCURACY**2 / 3.0 + np.var(Tm) / Tm.size + (k_A * bow_A_se) ** 2
    return T0, math.sqrt(var)


@dataclass(frozen=True)
class ScaleIdentification:
    """Result of :func:`identify_scales` (SI units; ``*_se`` standard errors).

    Attributes
    ----------
    force_gain, force_gain_se, force_offset : (3,) arrays
        The force sensor's gain per world axis [-] and its reading without force [N]; NaN
        without a known-weights log (or for an axis not pulled).
    spring_sums, spring_sums_se : (2,) arrays
        ``k_A + k_C`` and ``k_B + k_D`` [N/m]; NaN without a known-weights log.
    spring_scale : (2,) array
        The same as factors on the prior's sums [-].
    pot_bow, pot_bow_se : (2,) arrays
        The potentiometers' bows (``n_SA``, ``n_SB``) [m].
    incl_bias, incl_bias_se : (2,) arrays
        The inclinometer's biases of ``incl_x``, ``incl_y`` [rad] from the unloaded holds
        (:func:`inclinometer_bias`; NaN without them).
    T0, T0_se : float
        Pretension [N]: the tension meter's, else the prior's with the spec's ±10 %.
    T0_measured : bool
        Whether a tension-meter log gave ``T0``.
    names, values, std : tuple of str, (n,) arrays
        The identified parameters with dotted names (``drive.T0``, ``drive.spring_sum_1``,
        ``drive.spring_sum_2``, ``force_sensor.gain_x`` ...), values and standard errors.
    corr : (n, n) array
        Their correlation matrix.
    provenance : dict
        Dotted parameter-file name -> the procedure that produced it.
    singular_values : (4,) array
        Of the static fit's scaled Jacobian (:func:`spring_scales`) [N·m]; empty without one.
    holds : int
        Settled holds used.
    rms_residual : float
        Of the static balance [N·m] (NaN without one).
    notes : tuple of str
    """

    force_gain: np.ndarray
    force_gain_se: np.ndarray
    force_offset: np.ndarray
    spring_sums: np.ndarray
    spring_sums_se: np.ndarray
    spring_scale: np.ndarray
    pot_bow: np.ndarray
    pot_bow_se: np.ndarray
    incl_bias: np.ndarray
    incl_bias_se: np.ndarray
    T0: float
    T0_se: float
    T0_measured: bool
    names: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    corr: np.ndarray
    provenance: dict[str, str] = field(default_factory=dict)
    singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    holds: int = 0
    rms_residual: float = math.nan
    notes: tuple[str, ...] = ()


def _covariance_table(
    T0: tuple[float, float], fit: SpringFit | None, sums0: np.ndarray, gains: ForceGains | None
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """Dotted names, values, standard errors and correlation of the identified scales."""
    names, values = ["drive.T0"], [T0[0]]
    cov = np.array([[T0[1] ** 2]])
    if fit is not None:
        names += ["drive.spring_sum_1", "drive.spring_sum_2"]
        values += list(sums0 * fit.scale)
        idx = [4, 0, 1]
        sc = np.array([1.0, sums0[0], sums0[1]])
        cov = fit.covariance[np.ix_(idx, idx)] * np.outer(sc, sc)
    if gains is not None:
        ok = np.isfinite(gains.gain)
        names += [f"force_sensor.gain_{a}" for a, k in zip("xyz", ok, strict=True) if k]
        values += list(gains.gain[ok])
        n0 = cov.shape[0]
        big = np.zeros((n0 + int(ok.sum()),) * 2)
        big[:n0, :n0] = cov
        big[n0:, n0:] = np.diag(gains.gain_se[ok] ** 2)
        cov = big
    std = np.sqrt(np.diag(cov))
    corr = cov / np.outer(std, std)
    return tuple(names), np.array(values), std, corr


def identify_scales(
    weight_logs: Sequence[pd.DataFrame], tension_logs: Sequence[pd.DataFrame], p: Params
) -> ScaleIdentification:
    """The absolute scales from known-weights and tension-meter logs (module docstring).

    Either list may be empty (not both).  ``T0`` comes from the tension meter
    (:func:`pretension`), else stays ``p``'s with the spec's ±10 %; the known weights give the
    force sensor's gains (:func:`force_gains`) and, with that ``T0``, each drum's spring sum
    and the potentiometers' bows (:func:`spring_scales`), and the bow of ``n_SA`` then refines
    ``T0`` (a second pass).

    Parameters
    ----------
    weight_logs, tension_logs : sequences of DataFrame
        Logs with :data:`KNOWN_FORCE_COLUMNS`, with :data:`TENSION_COLUMN`.
    p : Params
        Geometry, bodies (gravity) and the prior spring constants and ``T0``; identify the
        motors first (their drum radius).

    Returns
    -------
    ScaleIdentification

    Raises
    ------
    IdentificationError
        No log, or a log that cannot be used (the message says why).
    """
    weights, tension = list(weight_logs), list(tension_logs)
    if not weights and not tension:
        raise IdentificationError("the absolute scales need a known-weights or tension log")
    T0 = (p.drive.T0, T0_PRIOR_REL * p.drive.T0)
    if tension:
        T0 = pretension(tension, p)
    fit, gains, holds, notes = None, None, None, []
    bow, bow_se = np.full(2, np.nan), np.full(2, np.nan)
    ib = (np.full(2, np.nan), np.full(2, np.nan))
    if weights:
        holds = weight_holds(weights)
        gains = force_gains(holds)
        for _ in range(2 if tension else 1):
            fit = spring_scales(holds, _with(p, np.ones(2), T0[0]), T0[1])
            bow, bow_se = fit.bow, np.sqrt(np.diag(fit.covariance)[2:4])
            if tension:
                T0 = pretension(tension, p, bow[0], bow_se[0])
        ib = inclinometer_bias(holds, p, bow, bow_se)
        notes.append(
            "spring sums from the static balance of the known weights; their standard errors "
            "include T0's, the prior gravity's (±2.9 %), the weights' (±0.1 %) and the lever "
            "c's (lengths ±0.5 mm) uncertainty"
        )
    if not tension:
        notes.append("T0 not measured (no tension-meter log): the prior's, ±10 %")
    k = np.asarray(p.drive.k_S, dtype=float)
    sums0 = np.array([k[0] + k[2], k[1] + k[3]])
    names, values, std, corr = _covariance_table(T0, fit, sums0, gains)
    prov = {}
    if tension:
        prov["drive.T0"] = "tension meter (cable A at rest)"
    if fit is not None:
        prov["drive.k_S"] = "known weights (each drum's spring sum); Pantograph fit (the split)"
        for drum in ("drum1", "drum2"):
            prov[f"motor.{drum}.k_t"] = (
                "motor fit's g x spring sum over the known weights' spring sum of the drum"
            )
    nan2 = np.full(2, np.nan)
    return ScaleIdentification(
        force_gain=gains.gain if gains else np.full(3, np.nan),
        force_gain_se=gains.gain_se if gains else np.full(3, np.nan),
        force_offset=gains.offset if gains else np.full(3, np.nan),
        spring_sums=sums0 * fit.scale if fit else nan2,
        spring_sums_se=sums0 * np.sqrt(np.diag(fit.covariance)[:2]) if fit else nan2,
        spring_scale=fit.scale if fit else nan2, pot_bow=bow, pot_bow_se=bow_se,
        incl_bias=ib[0], incl_bias_se=ib[1],
        T0=float(T0[0]), T0_se=float(T0[1]), T0_measured=bool(tension), names=names,
        values=values, std=std, corr=corr, provenance=prov,
        singular_values=fit.singular_values if fit else np.zeros(0),
        holds=0 if holds is None else len(holds.rows),
        rms_residual=fit.rms_residual if fit else math.nan, notes=tuple(notes),
    )  # fmt: skip


def apply_scales(p: Params, ident: ScaleIdentification) -> Params:
    """``p`` with the identified spring sums (``p``'s upper/lower split kept) and ``T0``.

    What was not identified (NaN sums; ``T0`` without a tension meter) stays ``p``'s.  Apply
    this before :func:`uhp.identify.motor.apply_motor`, which then turns the motor fit's
    ``g × spring sum`` into ``k_t`` with these sums.
    """
    d = p.drive
    k = np.asarray(d.k_S, dtype=float)
    if np.all(np.isfinite(ident.spring_sums)):
        sums = np.array([k[0] + k[2], k[1] + k[3]])
        k = k * (ident.spring_sums / sums)[[0, 1, 0, 1]]
    T0 = ident.T0 if ident.T0_measured else d.T0
    new = dataclasses.replace(d, k_S=tuple(float(v) for v in k), T0=float(T0))
    return dataclasses.replace(p, drive=new)


def correct_force(log: pd.DataFrame, ident: ScaleIdentification) -> pd.DataFrame:
    """A copy of ``log`` with ``F_Cn_*`` divided by the identified gains (axes with one)."""
    out = log.copy()
    for a, g in zip("xyz", ident.force_gain, strict=True):
        if np.isfinite(g) and f"F_Cn_{a}" in out.columns:
            out[f"F_Cn_{a}"] = out[f"F_Cn_{a}"].to_numpy(float) / g
    return out
