"""Estimators: where the drive and the Pantograph meet at ``P_Tr``.

:func:`estimate_kinematics` is the sensor-only chain of the paper's Fig 2 and spec §8,
``(q_m, n_SA, n_SB) -> P_Tr -> n_S, T, F_Tr, tau_S -> alpha, phi1..3, P_H, P_Cn``, with a per
sample :class:`~uhp.model.flags.Flag` mask.  Rows flagged with an invalidating cause
(:data:`~uhp.model.flags.INVALIDATING`) get NaN estimates; a slack cable only warns.  Rows are never
dropped or reordered.  The chain runs as one compiled pass
(:func:`uhp.model.kernels.kinematic_chain`) over the same formulas as :mod:`uhp.model.drive` and
:mod:`uhp.model.pantograph`; the tests check that it equals their composition.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from scipy.signal import lfilter

from ..model import dynamics as dy
from ..model import kernels as K
from ..model.constants import model
from ..model.flags import Flag, check_gap_tolerance
from ..model.params import Params
from . import online_kernels as OK
from .differentiator import (
    GAP_TOLERANCE,
    Differentiator,
    TrackingFilter,
    differentiate,
    runs,
    sample_period,
)

__all__ = [
    "MOMENTUM_GAIN",
    "OBSERVER_SETTLING",
    "ForceEstimate",
    "KinematicEstimate",
    "estimate_contact_force",
    "estimate_kinematics",
]


class KinematicEstimate(NamedTuple):
    """Kinematic and drive estimates of :func:`estimate_kinematics` (SI units).

    Attributes
    ----------
    P_Tr : (..., 3) transmission point [m]
    n_S : (..., 4) spring elongations ``(n_SA, n_SB, n_SC, n_SD)`` [m]
    T : (..., 4) cable tensions [N]
    F_Tr : (..., 3) transmission force, gradient form [N]
    tau_S : (..., 2) spring torques on the drums [N m]
    alpha, phi1, phi2, phi3 : (...) Pantograph angles [rad]
    P_H : (..., 3) joint H [m]
    P_Cn : (..., 3) contact point [m]
    flags : (...) int bit mask of :class:`~uhp.model.flags.Flag`
    """

    P_Tr: np.ndarray
    n_S: np.ndarray
    T: np.ndarray
    F_Tr: np.ndarray
    tau_S: np.ndarray
    alpha: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    phi3: np.ndarray
    P_H: np.ndarray
    P_Cn: np.ndarray
    flags: np.ndarray


def estimate_kinematics(
    p: Params, q_m: np.ndarray, n_SA: np.ndarray, n_SB: np.ndarray
) -> KinematicEstimate:
    """Estimate every kinematic and drive quantity from the drive's sensors (spec §8).

    Parameters
    ----------
    p : Params
    q_m : array_like, shape (..., 2)
        Drum angles [rad] (encoders).
    n_SA, n_SB : array_like, shape (...)
        Upper spring elongations [m] as the potentiometers read them; a potentiometer that
        ``p.sensors`` calibrates has its reading corrected by its map first
        (:func:`uhp.estimators.online_kernels.pot_readings`), the others are used as they are.

    Returns
    -------
    KinematicEstimate
        Flags: ``NON_FINITE_INPUT``; ``SPRING_OVER_RANGE`` (measured or computed ``|n| >
        n_max``); ``OUTSIDE_WORKSPACE`` (no pose on the sphere, beyond the workspace disc, or
        no four-bar closure); ``NOT_CONVERGED``; ``SLACK_CABLE``; ``OUTSIDE_POT_CALIBRATION``
        (a calibrated reading beyond its map's range).  The first four make the row's
        estimates NaN.
    """
    q = np.asarray(q_m, dtype=float)
    a, b = np.broadcast_arrays(np.asarray(n_SA, dtype=float), np.asarray(n_SB, dtype=float))
    shape = np.broadcast_shapes(q.shape[:-1], a.shape)
    q = np.broadcast_to(q, (*shape, 2)).reshape(-1, 2)
    m = model(p)
    nA = K.kernel_array(np.broadcast_to(a, shape).ravel())
    nB = K.kernel_array(np.broadcast_to(b, shape).ravel())
    if p.sensors.is_calibrated:  # (else the readings are the elongations, as they are)
        nA, nB, pot_bits = OK.pot_readings(nA, nB, m)
    OUT, flags = K.kinematic_chain(
        K.kernel_array(q[:, 0]), K.kernel_array(q[:, 1]), nA, nB, m, K.SOLVE_TOL, K.MAX_ITER
    )
    if p.sensors.is_calibrated:
        flags |= pot_bits

    def rows(name: str) -> np.ndarray:
        # An estimate's rows of the kernel's (N_OUT, N) block as a (...) or (..., k) view.
        start, stop = K.CHAIN_ROWS[name]
        if stop - start == 1:  # one value per sample: the angles
            return OUT[start].reshape(shape)
        return OUT[start:stop].T.reshape((*shape, stop - start))

    return KinematicEstimate(
        **{name: rows(name) for name in K.CHAIN_ROWS}, flags=flags.reshape(shape)
    )


# ---------------------------------------------------------------------------------------------
# Contact force: the patient's force on the handle, from the drive's F_Tr and the motion


class ForceEstimate(NamedTuple):
    """Contact-force estimate of :func:`estimate_contact_force` (SI units).

    Attributes
    ----------
    F_Cn : (N, 3)
        Tangential part of the user's force on the handle [N], world frame.  The component
        along the bar is taken by the joint at ``P_E`` and cannot be seen from the drive
        (spec §3): it is not estimated.
    q, q_dot : (N, 2)
        Smoothed ``(alpha, phi1)`` [rad] and its rate [rad/s] used by the estimator.
    q_ddot : (N, 2)
        Acceleration [rad/s²] (inverse dynamics only; NaN for the momentum observer).
    flags : (N,) int
        ``DERIVATIVE_UNAVAILABLE`` where the run around the row is too short to
        differentiate (``F_Cn`` is NaN there), ``OBSERVER_TRANSIENT`` for the momentum
        observer's first ``OBSERVER_SETTLING / gain`` seconds after a run starts.
    """

    F_Cn: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    flags: np.ndarray


#: Default gain of the generalised-momentum observer [1/s]: a 3.3 ms time constant, the best
#: trade-off between lag and velocity noise with the spec's sensors (docs/estimators.md).
MOMENTUM_GAIN = 300.0
#: Time constants after a run starts during which the observer is flagged as converging
#: (``OBSERVER_TRANSIENT``): e^-7 < 0.1 % of the initial error is left after them.
OBSERVER_SETTLING = 7.0


def estimate_contact_force(
    p: Params,
    t: np.ndarray,
    q: np.ndarray,
    F_Tr: np.ndarray,
    *,
    method: Literal["inverse-dynamics", "momentum"] = "inverse-dynamics",
    differentiator: Differentiator | TrackingFilter | None = None,
    gain: float = MOMENTUM_GAIN,
    valid: np.ndarray | None = None,
    dt: float | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
) -> ForceEstimate:
    """Estimate the tangential contact force ``F_Cn`` from ``F_Tr`` and the motion (spec §3).

    The Pantograph obeys ``M q̈ + C q̇ + G = J_Trᵀ (F_Tr - c F_Cn)``, so the drive's force and
    the motion give ``J_Trᵀ F_Cn`` and hence the tangential part of ``F_Cn``.

    * ``"inverse-dynamics"``: ``q̇``, ``q̈`` from a differentiator
      (:mod:`uhp.estimators.differentiator`): the offline zero-phase Savitzky-Golay fit by
      default (``q`` smoothed by the same fit), causal with ``Differentiator(causal=True)`` or
      the control-grade
      :class:`~uhp.estimators.differentiator.TrackingFilter` (on the measured ``q``: the filter's
      own smoothed value lags).
    * ``"momentum"``: the generalised-momentum observer ``r = K (p - p(0) - ∫ (J_Trᵀ F_Tr +
      Cᵀ q̇ - G + r) dt)`` with ``p = M q̇`` (:func:`uhp.model.kernels.momentum_terms`, compiled,
      the online step's arithmetic), which
      needs no acceleration: ``r`` follows the user's generalised force ``-c J_Trᵀ F_Cn``
      through a first-order lag of time constant ``1/gain``.  Causal; its velocity comes from
      the causal differentiator by default.

    Bad rows follow the estimators' one semantics (docs/estimators.md,
    :func:`uhp.estimators.differentiator.runs`): unusable rows and steps that are not one period are
    skipped or restart the run; rows whose derivative is unavailable are flagged.

    Parameters
    ----------
    p : Params
    t : (N,) array
        Sample times [s].  Rows need not be in time order: they are processed in time order
        and the result is in the rows' order.
    q : (N, 2) array
        ``(alpha, phi1)`` [rad], e.g. from :func:`estimate_kinematics`.
    F_Tr : (N, 3) array
        Force of the drive on the Pantograph [N] (gradient form, from the same estimate).
    method : {"inverse-dynamics", "momentum"}
    differentiator : Differentiator or TrackingFilter, optional
        Default ``Differentiator()`` (offline) for inverse dynamics and
        ``Differentiator(causal=True)`` for the momentum observer.
    gain : float
        Momentum-observer gain ``K`` [1/s].
    valid : (N,) bool array, optional
        Rows to use; other rows are unusable.
    dt : float, optional
        Sample period [s]; default the median positive step of ``t``.
    gap_tolerance : float
        Relative tolerance of a time step [-].

    Returns
    -------
    ForceEstimate
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    F_Tr = np.asarray(F_Tr, dtype=float)
    ok = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(F_Tr), axis=1)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool)
    opts = {"method": method, "differentiator": differentiator, "gain": gain}
    if np.any(np.diff(t) < 0):
        # A log out of time order: estimate in time order, answer in the rows' order.
        order = np.argsort(t, kind="stable")
        f = estimate_contact_force(
            p, t[order], q[order], F_Tr[order], **opts, valid=ok[order], dt=dt,
            gap_tolerance=gap_tolerance,
        )  # fmt: skip
        back = np.empty_like(order)
        back[order] = np.arange(order.size)
        return ForceEstimate(*(a[back] for a in f))
    _check_options(method, gain, gap_tolerance)
    try:
        dt = sample_period(t) if dt is None else _period(dt)
    except ValueError:  # fewer than two increasing samples: nothing can be differentiated
        nan2 = np.full(q.shape, np.nan)
        flags = np.where(ok, int(Flag.DERIVATIVE_UNAVAILABLE), 0)
        return ForceEstimate(np.full(F_Tr.shape, np.nan), nan2, nan2, nan2, flags)
    if method == "inverse-dynamics":
        return _inverse_dynamics(p, t, q, F_Tr, ok, differentiator or Differentiator(), dt,
                                 gap_tolerance)  # fmt: skip
    diff = differentiator or Differentiator(causal=True)
    return _momentum(p, t, q, F_Tr, ok, diff, gain, dt, gap_tolerance)


def _check_options(method: str, gain: float, gap_tolerance: float) -> None:
    if method not in ("inverse-dynamics", "momentum"):
        raise ValueError(f"unknown method {method!r} (expected 'inverse-dynamics' or 'momentum')")
    if method == "momentum" and not (gain > 0 and np.isfinite(gain)):
        raise ValueError(f"observer gain must be positive and finite, got {gain!r} 1/s")
    check_gap_tolerance(gap_tolerance)


def _period(dt: float) -> float:
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"the sample period must be positive and finite, got {dt!r} s")
    return float(dt)


def _inverse_dynamics(p, t, q, F_Tr, ok, diff, dt, tol) -> ForceEstimate:
    """Inverse dynamics on the differentiator's derivatives (:func:`estimate_contact_force`)."""
    d = differentiate(t, q, diff, valid=ok, dt=dt, gap_tolerance=tol)
    # the tracking filter's value lags: the configuration is the measured one
    x = np.where(d.available[:, None], q, np.nan) if isinstance(diff, TrackingFilter) else d.x
    F = dy.inverse_dynamics_and_contact_force(p, x, d.x_dot, d.x_ddot, F_Tr).F_Cn
    flags = np.where(ok & ~d.available, int(Flag.DERIVATIVE_UNAVAILABLE), 0)
    F[~d.available] = np.nan
    return ForceEstimate(F, x, d.x_dot, d.x_ddot, flags)


def _momentum(p, t, q, F_Tr, ok, diff, gain, dt, tol) -> ForceEstimate:
    """The generalised-momentum observer (:func:`estimate_contact_force`)."""
    d = differentiate(t, q, diff, valid=ok, dt=dt, gap_tolerance=tol)
    # The observer runs on the measured q (no smoothing delay) with the differentiator's rate.
    qd = d.x_dot
    cols = [np.ascontiguousarray(v) for v in (*q.T, *qd.T, *F_Tr.T)]
    p_a, p_f, b_a, b_f = K.momentum_terms_batch(*cols, model(p))
    mom, beta = np.stack([p_a, p_f], axis=-1), np.stack([b_a, b_f], axis=-1)
    r = np.full(q.shape, np.nan)
    have = np.all(np.isfinite(qd), axis=1)
    flags = np.where(ok & ~have, int(Flag.DERIVATIVE_UNAVAILABLE), 0)
    a = np.exp(-gain * dt)
    n_settle = int(np.ceil(OBSERVER_SETTLING / (gain * dt)))
    for rows in runs(ok & have, t, dt, tol):
        # r_k = a r_(k-1) + (1 - a) Q̂_k with Q̂_k = (p_k - p_(k-1))/dt - (β_k + β_(k-1))/2:
        # the exact discretisation of ṙ = K (Q_ext - r) for Q_ext constant over a step.
        u = np.zeros((rows.size, 2))
        u[1:] = np.diff(mom[rows], axis=0) / dt - 0.5 * (beta[rows[1:]] + beta[rows[:-1]])
        r[rows] = lfilter([1.0 - a], [1.0, -a], u, axis=0)
        flags[rows[:n_settle]] |= int(Flag.OBSERVER_TRANSIENT)
    F = dy.tangential_contact_force(p, q, np.zeros_like(F_Tr), r)
    return ForceEstimate(F, q, qd, np.full(q.shape, np.nan), flags)
