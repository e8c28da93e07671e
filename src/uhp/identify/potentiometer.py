"""Potentiometer calibration: the static nonlinearity of ``n_SA``, ``n_SB`` from a locked sweep.

Model
-----
With the Pantograph locked at ``P0`` each upper spring's elongation is affine in its own drum
angle, ``n_i = n_i0 + s_i r_p1 q_mj`` (spec §2), and the drum encoder (2π/52 000 rad, 1.2 µm
of cable at ``r_p1`` = 10 mm) is some 50 times finer than the potentiometer's static error
(≤ 60 µm, spec §6).  The gear between the motor's encoder and the drum has backlash: the
encoder-to-drum offset takes one of two values with the sign of the torque through the gear,
so a sweep has *branches* with an offset each.  The reading is then::

    n_read = a_branch + b·q + h(n_read / R) + noise,     h(x) = Σ_{k=2..K} c_k x^k

with ``R`` = :data:`~uhp.model.sensors.POT_RANGE`.  ``h`` is a function of the *reading*, so
that the correction :func:`uhp.model.sensors.pot_correction` is one evaluation, exact for the
fitted map.  (The twin's bow is a function of the true ``n``; taken on the reading instead,
one step errs by up to ``max|dh/dn|·max|h|``: 0.09 µm for the datasheet's bow, 0.8 µm at
three times it, 3.3 µm for a cubic of that size, against 20 µm of noise.  The fit takes the
inverse on the reading in, up to its order.)

Identifiability
---------------
Only the nonlinear part of the map is identifiable: a constant in ``h`` is one with the
offsets ``a`` (the geometry's ``n_i0``), a slope one with ``b`` (``r_p1``, the
potentiometer's gain, the cable's compliance).  The map is pinned at the potentiometer's
terminals, ``h(±1) = 0`` (:class:`uhp.model.sensors.PotentiometerMap`: the datasheet's
terminal-based linearity, the convention a parameter set's geometry reads the potentiometer
with): its basis ``ψ_k`` has no free ``x⁰`` and ``x¹`` terms.  A sweep covers ``|x| <= 0.9``
or so: the terminals are an extrapolation of the fitted polynomial, exact for a polynomial
shape of the chosen order.  For a shape that the polynomial cannot follow, the fitted ``h``
differs from the shape by more than an affine part: for ``40 µm·tanh(3x)`` by up to 6 µm of
non-affine difference (20 sweeps of 10 s; measured with the earlier mid-range pin, which
differs from this one by an affine part only); the affine part of such a difference goes into
the offsets and the slope of whatever is calibrated next with the map applied.

Method
------
Linear least squares in ``(a_branch..., b, c_2..c_K)``.  The order ``K`` (2 to
:data:`~uhp.model.sensors.POT_MAP_MAX_ORDER`) is the smallest whose held-out RMS is within
one standard error of the best.  The held-out samples are contiguous blocks along ``x``, not
random samples (so that an error correlated between neighbouring samples is not predicted by
its neighbours): ``FOLDS x BLOCKS_PER_FOLD`` blocks of equal count dealt to the folds in turn,
so that no fold is an end of the range alone (five plain blocks made each end block an
extrapolation, which chose K = 3 in 9 of 20 sweeps of the tests' quintic S-curve, missing it
by up to 28 µm).  On white noise, a random split chose the same orders.  The
coefficients' covariance is the least-squares one, ``s² (AᵀA)⁻¹`` with ``s`` the residual
RMS: it assumes white residuals (the potentiometer's noise is white, spec §6).  An error that
is not a function of ``x`` inflates ``s``: a 0.3° backlash left out (``branch=None``) leaves
33 µm instead of 20 µm on a sweep of both directions, whose map is still unbiased with standard
errors 1.6 times larger; a sweep that is not locked leaves far more and is refused
(:data:`RESIDUAL_RMS_MAX`).  An error that *is* a function of ``x`` is taken for the map, and
refused only when implausible (:func:`~uhp.model.sensors.check_potentiometer_map`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..model.calibration import pot_basis
from ..model.params import Params
from ..model.sensors import (
    POT_MAP_MAX_ORDER,
    POT_NOISE_STD,
    POT_RANGE,
    PotentiometerMap,
    check_potentiometer_map,
)
from .motor import IdentificationError, is_locked

__all__ = [
    "BLOCKS_PER_FOLD",
    "FOLDS",
    "HOLD_ANGLE",
    "MID_RANGE_MARGIN",
    "MIN_BRANCH_SAMPLES",
    "MIN_SPAN",
    "RESIDUAL_RMS_MAX",
    "SATURATION_X",
    "SWEEP_SHARE",
    "TORQUE_BAND",
    "PotentiometerIdentification",
    "PotentiometerMaps",
    "flank_rows",
    "identify_potentiometer",
    "is_pot_sweep",
    "potentiometer_maps",
    "sweep_rows",
]

#: Folds of the held-out choice of ``K``.
FOLDS = 5
#: Contiguous blocks along ``x`` per fold (module docstring).
BLOCKS_PER_FOLD = 4
#: Smallest span ``x_hi - x_lo`` [-] of a sweep: half the potentiometer's range.  A shorter
#: sweep leaves most readings outside the calibrated range.
MIN_SPAN = 1.0
#: The sweep must reach this far [-] past mid-range on each side: a sweep of one half of the
#: range extrapolates the map over the other half, to the far terminal.
MID_RANGE_MARGIN = 0.1
#: Fewest samples per branch: its offset then has a standard error of 20 µm/√500 < 1 µm.
MIN_BRANCH_SAMPLES = 500
#: Readings at ``|x| >= SATURATION_X`` are at the ADC's rail (clipped, they carry no map):
#: dropped and counted.
SATURATION_X = 0.999
#: Largest residual RMS [m] of a fit: twice the potentiometer's noise (20 µm, spec §6; the
#: 12-bit ADC adds 4 µm in quadrature).  A sweep that is not locked leaves millimetres; a
#: backlash left out (±26 µm at 0.3° on ``r_p1`` = 10 mm) leaves 33 µm, accepted.
RESIDUAL_RMS_MAX = 2.0 * POT_NOISE_STD


@dataclass(frozen=True)
class PotentiometerIdentification:
    """A fitted potentiometer map and how it was found (SI units).

    Attributes
    ----------
    map : PotentiometerMap
        The pinned nonlinearity with its covariance and calibrated range.
    order : int
        The chosen ``K``.
    held_out_rms : dict
        ``K -> `` held-out residual RMS [m] of each order tried.
    residual_rms : float
        RMS of the fit's residual at the chosen order [m].
    slope, slope_se : float
        ``b`` and its standard error [m/rad] (``s_i r_p1`` with the gain confounded).
    offsets : dict
        Branch label ``-> a_branch`` [m] (label None for a sweep without branches).
    n_samples : dict
        Branch label ``->`` samples fitted.
    n_dropped : int
        Rows left out as not finite (reading, angle or label).
    n_saturated : int
        Rows left out at the ADC's rail (:data:`SATURATION_X`).
    """

    map: PotentiometerMap
    order: int
    held_out_rms: dict
    residual_rms: float
    slope: float
    slope_se: float
    offsets: dict
    n_samples: dict
    n_dropped: int
    n_saturated: int

    @property
    def x_range(self) -> tuple[float, float]:
        """The calibrated range ``(x_lo, x_hi)`` [-]."""
        return self.map.x_lo, self.map.x_hi


def _clean(n_read, q, branch, R: float):
    """Finite, unsaturated rows: ``(x, y, q, codes, labels, n_dropped, n_saturated)``."""
    y = np.asarray(n_read, dtype=float)
    qq = np.asarray(q, dtype=float)
    if y.ndim != 1 or qq.shape != y.shape:
        raise IdentificationError(
            f"n_read and q must be 1-D of one length, got shapes {y.shape} and {qq.shape}"
        )
    lab = np.zeros(y.shape) if branch is None else np.asarray(branch)
    if lab.shape != y.shape:
        raise IdentificationError(f"branch has shape {lab.shape}, expected {y.shape}")
    finite = np.isfinite(y) & np.isfinite(qq)
    if lab.dtype.kind in "fc":
        finite &= np.isfinite(lab)
    saturated = finite & (np.abs(y / R) >= SATURATION_X)
    keep = finite & ~saturated
    labels, codes = np.unique(lab[keep], return_inverse=True)
    labels = [None] if branch is None else [v.item() for v in labels]
    return (y[keep] / R, y[keep], qq[keep], codes, labels,
            int(np.count_nonzero(~finite)), int(np.count_nonzero(saturated)))  # fmt: skip


def _design(x, q_scaled, codes, n_branches: int, order: int) -> np.ndarray:
    """Columns: one indicator per branch, the scaled angle, the map's ``ψ_2 .. ψ_order``."""
    A = np.zeros((x.size, n_branches + order))
    A[np.arange(x.size), codes] = 1.0
    A[:, n_branches] = q_scaled
    A[:, n_branches + 1 :] = pot_basis(x, order)
    return A


def _solve(A: np.ndarray, y: np.ndarray):
    """Least squares by SVD: ``(theta, residual, (AᵀA)⁻¹)``; None if ``A`` is rank deficient."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s.size == 0 or s[-1] <= 1e-10 * s[0]:
        return None
    theta = Vt.T @ ((U.T @ y) / s)
    return theta, y - A @ theta, (Vt.T / s**2) @ Vt


def _fold_of(x: np.ndarray, folds: int) -> np.ndarray:
    """Fold of each sample: :data:`BLOCKS_PER_FOLD` contiguous blocks along ``x`` per fold,
    dealt in turn (so that no fold is only an end of the range, an extrapolation)."""
    blocks = np.array_split(np.argsort(x, kind="stable"), folds * BLOCKS_PER_FOLD)
    fold = np.empty(x.size, dtype=np.intp)
    for i, block in enumerate(blocks):
        fold[block] = i % folds
    return fold


def _held_out(A, y, fold, nb: int, max_order: int) -> dict[int, tuple[float, float]]:
    """``K -> (`` held-out mean square [m²], its standard error ``)`` over the folds.

    One design of the highest order serves every ``K`` (its first ``nb + K`` columns); each
    training set's normal equations are the whole sweep's less the fold's.  A branch absent
    from a training set is left out of it, and its held-out samples with it.
    """
    G, g = A.T @ A, A.T @ y
    sq: dict[int, list[np.ndarray]] = {k: [] for k in range(2, max_order + 1)}
    for f in range(int(fold.max()) + 1):
        At, yt = A[fold == f], y[fold == f]
        Gf, gf = G - At.T @ At, g - At.T @ yt
        present = np.diag(Gf)[:nb] > 0.5  # the branch columns are 0/1 indicators
        rows = present[np.argmax(At[:, :nb], axis=1)]
        for k in sq:
            cols = np.concatenate([np.flatnonzero(present), np.arange(nb, nb + k)])
            try:
                theta = np.linalg.solve(Gf[np.ix_(cols, cols)], gf[cols])
            except np.linalg.LinAlgError:
                continue
            sq[k].append((yt[rows] - At[np.ix_(rows, cols)] @ theta) ** 2)
    out = {}
    for k, parts in sq.items():
        e2 = np.concatenate(parts) if parts else np.array([np.inf])
        out[k] = (float(e2.mean()), float(e2.std() / math.sqrt(e2.size)))
    return out


def _choose_order(scores: dict[int, tuple[float, float]]) -> int:
    """Smallest ``K`` whose held-out mean square is within one standard error of the best."""
    best = min(scores, key=lambda k: scores[k][0])
    limit = scores[best][0] + scores[best][1]
    return min(k for k, (mse, _) in scores.items() if mse <= limit)


def _check_sweep(x: np.ndarray, codes: np.ndarray, labels: list) -> None:
    """Refuse a sweep too short, on one half of the range, or with a branch of too few
    samples."""
    if x.size == 0:
        raise IdentificationError("the sweep has no finite, unsaturated samples")
    lo, hi = float(x.min()), float(x.max())
    if hi - lo < MIN_SPAN or lo > -MID_RANGE_MARGIN or hi < MID_RANGE_MARGIN:
        raise IdentificationError(
            f"the sweep covers x in [{lo:.2f}, {hi:.2f}] of the potentiometer's range: need a "
            f"span >= {MIN_SPAN} reaching {MID_RANGE_MARGIN} past mid-range on both sides"
        )
    counts = np.bincount(codes, minlength=len(labels))
    for label, n in zip(labels, counts, strict=True):
        if n < MIN_BRANCH_SAMPLES:
            raise IdentificationError(
                f"branch {label!r} has {n} samples, need >= {MIN_BRANCH_SAMPLES}"
            )


def identify_potentiometer(
    n_read,
    q,
    branch=None,
    *,
    R: float = POT_RANGE,
    max_order: int = POT_MAP_MAX_ORDER,
    folds: int = FOLDS,
    residual_rms_max: float = RESIDUAL_RMS_MAX,
) -> PotentiometerIdentification:
    """Fit one potentiometer's :class:`~uhp.model.sensors.PotentiometerMap` from a locked sweep.

    Parameters
    ----------
    n_read : array_like, shape (N,)
        Potentiometer readings [m] (``n_SA`` or ``n_SB``).
    q : array_like, shape (N,)
        The drum's encoder angle [rad] (``q_m1`` for ``n_SA``, ``q_m2`` for ``n_SB``).
    branch : array_like, shape (N,), optional
        Backlash branch of each sample (e.g. the sign of the torque through the gear, ±1);
        None for a drive without backlash (one offset).
    R : float
        Potentiometer range [m] that scales ``x = n_read / R``.
    max_order : int
        Highest order ``K`` tried, ``2 .. POT_MAP_MAX_ORDER``.
    folds : int
        Contiguous blocks along ``x`` of the held-out choice of ``K`` (module docstring).
    residual_rms_max : float
        Largest residual RMS [m] of an accepted fit (:data:`RESIDUAL_RMS_MAX`).

    Returns
    -------
    PotentiometerIdentification

    Raises
    ------
    IdentificationError
        One line: shapes, a sweep too short or off mid-range, a branch with too few samples,
        a residual far above the potentiometer's noise (not a locked sweep), or an
        implausible map (:func:`~uhp.model.sensors.check_potentiometer_map`).
    """
    if not 2 <= max_order <= POT_MAP_MAX_ORDER or not folds >= 2:
        raise IdentificationError(
            f"need 2 <= max_order <= {POT_MAP_MAX_ORDER} and folds >= 2, got {max_order}, {folds}"
        )
    x, y, qq, codes, labels, n_dropped, n_saturated = _clean(n_read, q, branch, R)
    _check_sweep(x, codes, labels)
    nb = len(labels)
    q_scale = float(np.max(np.abs(qq))) or 1.0  # columns of one size: a well-conditioned SVD
    qs = qq / q_scale
    A = _design(x, qs, codes, nb, max_order)
    scores = _held_out(A, y, _fold_of(x, folds), nb, max_order)
    order = _choose_order(scores)
    fit = _solve(A[:, : nb + order], y)
    if fit is None:
        raise IdentificationError("the sweep does not determine the map (rank-deficient fit)")
    theta, resid, inv = fit
    dof = max(y.size - theta.size, 1)
    rms = float(np.sqrt(resid @ resid / y.size))
    if not rms <= residual_rms_max:
        raise IdentificationError(
            f"residual RMS {rms * 1e6:.1f} µm is far above the potentiometer's noise "
            f"({POT_NOISE_STD * 1e6:.0f} µm): not a locked sweep, or backlash branches missing"
        )
    cov = (resid @ resid / dof) * inv
    h = slice(nb + 1, None)
    pmap = PotentiometerMap(
        c=theta[h], cov=(cov[h, h] + cov[h, h].T) / 2, x_lo=x.min(), x_hi=x.max(), R=R
    )
    try:
        check_potentiometer_map(pmap)
    except ValueError as exc:
        raise IdentificationError(str(exc)) from None
    return PotentiometerIdentification(
        map=pmap,
        order=order,
        held_out_rms={k: math.sqrt(mse) for k, (mse, _) in scores.items()},
        residual_rms=rms,
        slope=float(theta[nb] / q_scale),
        slope_se=float(math.sqrt(cov[nb, nb]) / q_scale),
        offsets={lab: float(a) for lab, a in zip(labels, theta[:nb], strict=True)},
        n_samples={
            lab: int(n) for lab, n in zip(labels, np.bincount(codes, minlength=nb), strict=True)
        },
        n_dropped=n_dropped,
        n_saturated=n_saturated,
    )


# ---------------------------------------------------------------------------------------------
# a sweep log (``uhp simulate pot-sweep``): which rows calibrate which potentiometer

#: [rad] A drum *holds* while its encoder stays within this of its home angle ``q_m = 0``
#: (``P0``): 0.5 mm of cable at ``r_p1`` = 10 mm, ten times a drive's static error at rest
#: (the twin's PD: under 0.01 rad) and three times the largest play (2°: ±0.017 rad), a fiftieth
#: of a sweep (±2.7 rad nominal).
HOLD_ANGLE = 0.05
#: Share of the potentiometer's range (``x = n/R`` in ``[-1, 1]``) each drum's sweep must
#: span, while the other drum holds, for a log to be a sweep: ``x_hi - x_lo >= 2 SWEEP_SHARE``
#: (:func:`uhp.twin.scenarios.pot_sweep` spans 90 % of the range less the offsets, 1.8).
SWEEP_SHARE = 0.6
#: [N·m] Rows whose drum torque is within ± this of zero are left out: the gear is between its
#: flanks there (or, at rest, anywhere in its play).  Eight times the reported torque's noise
#: (6.4 mN·m, spec §6), ten times the play's torque width (the twin's tanh, 5 mN·m, is then
#: within 4e-9 of its flank), a third of the Coulomb friction (150 mN·m) a leg's torque jumps by
#: at a reversal of the drum.
TORQUE_BAND = 0.05

#: The potentiometer of each drum (drum 1 moves ``n_SA``, drum 2 ``n_SB``, spec §2).
_POTS = (("n_SA", "q_m1", "tau_m1", "q_m2"), ("n_SB", "q_m2", "tau_m2", "q_m1"))


def _runs(mask: np.ndarray) -> list[slice]:
    """The runs of consecutive True rows of ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [slice(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def sweep_rows(log: pd.DataFrame, drum: int) -> slice:
    """The rows of ``drum``'s (1 or 2) sweep: the longest span of the other drum holding
    (:data:`HOLD_ANGLE`) over which ``drum``'s potentiometer moves furthest, trimmed to the
    first and last row of ``drum`` away from home (its own rest is not used: at rest its gear
    sits anywhere in its play).  An empty slice if the drum never leaves home."""
    n_col, q_col, _, other = _POTS[drum - 1]
    q, q_other = log[q_col].to_numpy(float), log[other].to_numpy(float)
    x = log[n_col].to_numpy(float)
    best, best_span = slice(0, 0), -1.0
    for run in _runs(np.abs(q_other) <= HOLD_ANGLE):
        away = np.flatnonzero(np.abs(q[run]) > HOLD_ANGLE)
        if away.size == 0:
            continue
        rows = slice(run.start + int(away[0]), run.start + int(away[-1]) + 1)
        xr = x[rows][np.isfinite(x[rows])]
        span = float(np.ptp(xr)) if xr.size else 0.0
        if span > best_span:
            best, best_span = rows, span
    return best


def flank_rows(log: pd.DataFrame, drum: int) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, branch)``: the rows of ``drum``'s sweep (:func:`sweep_rows`) whose reported
    torque ``tau_mj`` is at least :data:`TORQUE_BAND` off zero, and the sign of that torque,
    the flank its gear bears on (the encoder reads the drum through the gear,
    :func:`uhp.model.sensors.gear_play`).  The rows left out are where the gear crosses its
    play: each leg once, where the torque ``K q ± F_c`` changes sign, and at the sweep's start
    and end (a NaN torque is left out too)."""
    sl = sweep_rows(log, drum)
    tau = log[_POTS[drum - 1][2]].to_numpy(float)[sl]
    flank = np.abs(tau) >= TORQUE_BAND
    return sl.start + np.flatnonzero(flank), np.sign(tau[flank])


def _sweep_span(log: pd.DataFrame, drum: int, R: float) -> tuple[float, float]:
    """``(x_lo, x_hi)`` of ``drum``'s potentiometer over its sweep rows (NaN if none)."""
    x = log[_POTS[drum - 1][0]].to_numpy(float)[sweep_rows(log, drum)] / R
    x = x[np.isfinite(x)]
    return (float(x.min()), float(x.max())) if x.size else (math.nan, math.nan)


def is_pot_sweep(log: pd.DataFrame, p: Params, *, R: float = POT_RANGE) -> bool:
    """Whether ``log`` is a potentiometer sweep (:func:`uhp.twin.scenarios.pot_sweep`).

    The rule: the Pantograph is locked at ``P0`` (:func:`uhp.identify.is_locked`), and each
    drum in turn, while the other holds at home (:data:`HOLD_ANGLE`), moves its
    potentiometer (``n_SA`` for drum 1, ``n_SB`` for drum 2) across ``2 SWEEP_SHARE`` of its
    range and past :data:`MID_RANGE_MARGIN` on both sides of mid-range.  A motor excitation moves
    both drums at once, never holding one for long: it is not a sweep, nor is a log where a
    drum covers a small part of its potentiometer.  A log without the columns is not one.
    """
    if not {"n_SA", "n_SB", "q_m1", "q_m2"} <= set(log.columns) or len(log) == 0:
        return False
    if not is_locked(log, p):
        return False
    for drum in (1, 2):
        lo, hi = _sweep_span(log, drum, R)
        if not (hi - lo >= 2.0 * SWEEP_SHARE and lo < -MID_RANGE_MARGIN and hi > MID_RANGE_MARGIN):
            return False
    return True


@dataclass(frozen=True)
class PotentiometerMaps:
    """Both potentiometers' fits from one sweep (:func:`potentiometer_maps`).

    Attributes
    ----------
    n_SA, n_SB : PotentiometerIdentification
        Drum 1's (``n_SA`` against ``q_m1``) and drum 2's (``n_SB`` against ``q_m2``).
    rows : dict
        ``"n_SA"``/``"n_SB" ->`` the log's rows of that drum's sweep, ``(start, stop)``.
    n_transition : dict
        ``"n_SA"``/``"n_SB" ->`` rows of the sweep left out with the torque inside
        :data:`TORQUE_BAND` (the gear between its flanks).
    """

    n_SA: PotentiometerIdentification
    n_SB: PotentiometerIdentification
    rows: dict
    n_transition: dict

    def __iter__(self):
        """``(name, identification)`` of ``n_SA`` then ``n_SB``."""
        return iter((("n_SA", self.n_SA), ("n_SB", self.n_SB)))


def potentiometer_maps(
    log: pd.DataFrame, p: Params, *, R: float = POT_RANGE, **options
) -> PotentiometerMaps:
    """Both potentiometers' maps from a sweep log (:func:`is_pot_sweep`).

    For each drum, the rows of its own sweep with its gear on a flank, and which
    (:func:`flank_rows`: the other drum holding, whose data is not used, its gear mid-play at
    zero torque; the rows with the torque near zero dropped; the branch the sign of the
    torque), then :func:`identify_potentiometer` on ``(n_S, q_m, branch)``; a drive without
    backlash gets two equal offsets.

    Parameters
    ----------
    log : DataFrame
        Columns ``n_SA, n_SB, q_m1, q_m2, tau_m1, tau_m2`` (spec §8, SI units).
    p : Params
        The prior set (for :func:`uhp.identify.is_locked`).
    R : float
        Potentiometer range [m].
    **options
        Passed to :func:`identify_potentiometer` (``max_order``, ``folds``,
        ``residual_rms_max``).

    Returns
    -------
    PotentiometerMaps

    Raises
    ------
    IdentificationError
        One line: a column missing, not a sweep (:func:`is_pot_sweep`), or a fit refused.
    """
    missing = [c for c in ("n_SA", "n_SB", "q_m1", "q_m2", "tau_m1", "tau_m2") if c not in log]
    if missing:
        raise IdentificationError(
            f"potentiometer calibration needs the columns {', '.join(missing)} (the torques "
            "give the gear's backlash branch)"
        )
    if not is_pot_sweep(log, p, R=R):
        raise IdentificationError(
            "not a potentiometer sweep: the Pantograph locked at P0 and each drum in turn, the "
            f"other holding, across {2 * SWEEP_SHARE:.1f} of its potentiometer's range (e.g. "
            "`uhp simulate pot-sweep`)"
        )
    fits, rows, transition = {}, {}, {}
    for drum, (n_col, q_col, _, _) in enumerate(_POTS, start=1):
        sl = sweep_rows(log, drum)
        used, branch = flank_rows(log, drum)
        try:
            fits[n_col] = identify_potentiometer(
                log[n_col].to_numpy(float)[used], log[q_col].to_numpy(float)[used], branch,
                R=R, **options,
            )  # fmt: skip
        except IdentificationError as exc:
            raise IdentificationError(f"{n_col} (drum {drum}): {exc}") from None
        rows[n_col] = (sl.start, sl.stop)
        transition[n_col] = (sl.stop - sl.start) - used.size
    return PotentiometerMaps(fits["n_SA"], fits["n_SB"], rows, transition)
