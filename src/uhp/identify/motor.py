"""Motor and drive identification from logs with the Pantograph locked (Eq 19, spec §2, §7).

Model
-----
With the Pantograph locked at ``P_Tr = P0`` every span is at its rest length with no wrap, so
the corrected Eqs 3 and 15 give exactly ``n_A = r_p1 q_m1`` and ``n_C = -r_p1 q_m1`` (``n_B``,
``n_D`` likewise with ``q_m2``), and the spring torque (Eqs 20-23 corrected) is linear in the
drum angle::

    tau_S1 = r_p1 (T_A - T_C) = r_p1 (k_A n_A - k_C n_C) = r_p1² (k_A + k_C) q_m1

(``T0`` cancels).  The drive reports ``tau_m = N·eta·k_t_reported·i`` while the motor makes
``N·eta·k_t·i``, so the logged torque is the true one times the gain ``g = k_t_reported / k_t``
(spec §6).  Eq 19 at drum ``j`` is then linear in four products and one slope::

    tau_mj = gI q̈ + gB q̇ + gF tanh(c_f q̇) + gK q,      K = r_p1² (k_upper + k_lower)

with ``gI = g I_m``, ``gB = g B_m``, ``gF = g F_c``, ``gK = g K``.

Identifiability
---------------
* The products ``gI``, ``gB``, ``gF``, ``gK`` and ``c_f`` are identifiable from a rich enough
  excitation (:func:`uhp.twin.scenarios.motor_excitation`): the drum must reverse (``F_c`` against a
  torque offset), move at several speeds (``B_m`` against ``F_c``), accelerate at more than one
  frequency (``I_m``: for a single sinusoid ``q̈ = -ω² q`` and only ``gK - ω² gI`` is seen, as in
  the paper's ``drive`` experiment) and reverse slowly (``c_f``, below).
* The pretension ``T0`` does not enter at all, nor do ``l1``, ``l2``, ``r_p2`` or the Pantograph.
* Only the spring *sums* ``k_A + k_C`` and ``k_B + k_D`` enter (``n_C = -n_A``): the split
  between the upper and the lower spring is not identifiable.
* The torque gain enters only with the springs: ``gK`` gives ``g (k_upper + k_lower)`` (with the
  drum radius), never ``g`` or the spring sum alone.  To state physical ``I_m``, ``B_m``,
  ``F_c`` and ``k_t``, the spring sums are assumed at their values in the parameter set given
  (nominal): a spring-sum error ``e`` scales ``I_m``, ``B_m``, ``F_c`` by ``1 + e`` and ``k_t``
  by ``1/(1 + e)`` (spec §6: ``k_S`` ±2 % per spring, so ``|e| <= 2 %``); ``c_f`` is unaffected.
  Each drum has its own torque constant (``Params.motors``), so each drum's spring sum is
  assumed (:func:`apply_motor`).
* The drum radius ``r_p1`` *is* identifiable, from the potentiometers alone: ``n_SA = r_p1 q_m1``
  at ``P0``.  The slope is good to a few 1e-4 (the potentiometer's bow; its noise alone would
  allow 1e-5), far below the radius' ±0.5 % tolerance, which so drops out of the torque gain.
* ``c_f`` is only weakly identifiable: the friction's transition ``|q̇| < 1/c_f`` is crossed in
  ``2/(c_f |q̈|)`` (20 ms at 2 rad/s², 1 ms at 40 rad/s²), over about ``1/(c_f² |q̈|)`` of
  drum angle, one or two encoder counts at a slow reversal.  What the log shows of it is the
  asymmetry of a reversal (the friction flip itself changes the acceleration; the friction
  integrated over a symmetric crossing does not depend on ``c_f``).

Method
------
Derivatives of the encoder angle come from :mod:`uhp.estimators.differentiator` (offline, zero
phase).  At a velocity reversal the friction flips within a few ms, so the true ``q̈`` has a step
there that no polynomial window follows: measured on the twin (nominal robot, ideal sensors, the
excitation scenario, :data:`IDENT_DIFFERENTIATOR`), the torque residual is 49 mN·m RMS within 5 ms
of a reversal, 4 mN·m at 20-30 ms, and at its floor of 0.2-0.3 mN·m from half a window plus the
position loop's settling time (:data:`SETTLE_TIME`, 45 ms in all) on; with the spec's sensors
the floor is the current noise (4.8 mN·m).  So the rows that close to a reversal are left out
of the per-sample equation.  Each reversal is instead covered by one row of the *integrated*
Eq 19 over a window ``[t_a, t_b]`` with clean ends::

    ∫ tau_m dt = gI (q̇_b - q̇_a) + gB (q_b - q_a) + gF ∫ tanh(c_f q̇) dt + gK ∫ q dt

which needs no ``q̈`` inside; its velocity comes from a short window
(:data:`TRANSITION_DIFFERENTIATOR`), and only reversals slower than :data:`TRANSITION_MIN_TIME`
enter (faster ones carry nothing resolvable of ``c_f``, and their smoothed velocity biases it:
on the twin, a chirp alone gave +30 to +50 % with ideal sensors when they were let in).  The
torque is taken as held over each sample period (``torque_timing="hold"``, the twin's
zero-order hold): the per-sample rows use the mean of the two torques around the sample (a
centred derivative sees both), the windows the exact sum.

For a given ``c_f`` the problem is weighted linear least squares in ``(gI, gB, gF, gK)``;
``c_f`` is found by a bounded 1-D minimisation of the residual over ``log c_f`` (variable
projection, from a coarse grid).  The window rows are weighted first by their white-noise
standard deviation, then by their observed scatter (their velocity is less exact), and the
search repeated.  Standard errors: the linear parameters' from the least-squares covariance,
made robust to the per-sample rows' serial correlation (Newey-West, one differentiator window
of lags); ``c_f``'s from the curvature of the profiled residual in ``log c_f``, which is also
propagated to the linear parameters through their dependence on ``c_f``; the physical values'
by the delta method.  They contain neither the spring-sum assumption (systematic, above) nor,
for ``c_f``, the encoder's resolution of the crossing: on the twin with the spec's sensors,
``c_f`` scattered by ±20 % over 16 truth seeds while its standard error said 2-6 %.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
import pandas as pd
from scipy.optimize import minimize_scalar

from ..estimators.differentiator import Differentiator, differentiate, runs, sample_period
from ..model.drive import (
    motor_torque_required,
    motor_values,
    spring_elongations,
    spring_torques,
    tensions,
)
from ..model.params import MotorParams, ParameterError, Params
from ..model.sensors import POT_BOW_MAX, POT_RANGE

__all__ = [
    "C_F_BOUNDS",
    "IDENT_DIFFERENTIATOR",
    "INERTIA_MIN_SHARE",
    "LOCKED_RMS",
    "LOCK_RESIDUAL_MAX",
    "LOCK_SLOPE_RTOL",
    "MIN_CLEAN_ROWS",
    "MIN_DURATION",
    "MIN_PEAK_SPEED",
    "MIN_REVERSALS",
    "REQUIRED_COLUMNS",
    "SETTLE_TIME",
    "TRANSITION_DIFFERENTIATOR",
    "TRANSITION_MIN_TIME",
    "IdentificationError",
    "MotorEstimate",
    "MotorIdentification",
    "apply_motor",
    "identify_motor",
    "is_locked",
    "validate_motor",
]

#: Log columns the identification needs (spec §8): time, encoders, potentiometers, torques.
REQUIRED_COLUMNS = ("t", "q_m1", "q_m2", "n_SA", "n_SB", "tau_m1", "tau_m2")

#: Shortest log [s]: one period of the paper's drive sinusoid, i.e. both directions of motion
#: and two reversals per drum over the springs' range.
MIN_DURATION = 5.0
#: Smallest peak drum speed [rad/s] that counts as excitation: 25 times the friction's
#: transition width ``1/c_f`` (nominal 0.02 rad/s), so that the viscous term can be told from
#: the Coulomb term; the paper's drive experiment reaches 3.1 rad/s.
MIN_PEAK_SPEED = 0.5
#: Fewest velocity reversals per drum: without one, ``F_c tanh(c_f q̇)`` is a constant that
#: cannot be told from a torque offset.
MIN_REVERSALS = 2
#: Fewest per-sample rows away from reversals (1 s at 1 kHz; the drive experiment has 19 000).
MIN_CLEAN_ROWS = 1000
#: Largest RMS deviation [m] of a potentiometer from the line ``n = r q + n0`` for a locked
#: Pantograph: five times the potentiometer's noise (σ = 20 µm, spec §6), above its bow
#: (≤ 60 µm, mostly absorbed by the line) and quantisation (4 µm RMS): 20-24 µm on the twin.
#: With the Pantograph free (the kinematics experiment) it is 0.7 mm, and the slope 1.2 mm/rad.
LOCK_RESIDUAL_MAX = 0.1e-3
#: Largest relative difference of that line's slope from the parameter set's ``r_p1``: ten
#: times the spec's drum-radius tolerance (±0.05 mm of 10 mm).
LOCK_SLOPE_RTOL = 0.05
#: Default differentiator: half the offline default span, so that half as many rows are lost
#: around each of the ~40 reversals of the excitation.  With the spec's encoder (52 000
#: counts/rev) its acceleration noise (0.18 rad/s², 1.8 mN·m at the nominal ``I_m``) adds in
#: quadrature to the 4.5 mN·m of current noise left after the hold average (+7 % residual);
#: its gain is flat to 0.1 % up to 5 Hz.
IDENT_DIFFERENTIATOR = Differentiator(span=0.05, polyorder=5)
#: Velocity inside a reversal window, where only ``tanh(c_f q̇)`` needs it: a 20 ms window that
#: follows the friction's kink (on the twin with ideal sensors ``c_f`` within 0.6 %; a 50 ms
#: or a 10 ms window gave 2-3 %); much shorter ones meet the encoder's counts (at 0.02 rad/s
#: the drum turns one count in 6 ms).
TRANSITION_DIFFERENTIATOR = Differentiator(span=0.02, polyorder=3)
#: Shortest crossing [s] of the friction's transition, ``2/(c_f |q̈|)`` with the prior ``c_f``,
#: for a reversal to enter the fit (10 rad/s² at the nominal c_f): the crossing then spans at
#: least four samples.
TRANSITION_MIN_TIME = 0.004
#: Time [s] after a reversal's window edge during which the drum's position loop still rejects
#: the friction flip: two closed-loop time constants of the twin's PD loop (1/(ζ ω_n) ≈ 10 ms).
SETTLE_TIME = 0.02
#: Search interval of the friction slope ``c_f`` [s/rad] (the nominal value is 50).
C_F_BOUNDS = (1.0, 1.0e4)
#: Smallest share of the drum acceleration's energy (clean rows) that ``q``, ``q̇`` and
#: ``tanh(c_f q̇)`` leave unexplained, for ``I_m`` to be fitted.  The drive experiment's
#: sinusoid has 2e-5 (4e-3 with the encoder's noise), the excitation scenario 0.8.
INERTIA_MIN_SHARE = 0.02

TorqueTiming = Literal["hold", "sample"]
InertiaMode = Literal["auto", "fit", "prior"]

_POTS = ("n_SA", "n_SB")  # the potentiometer of drum 1 and drum 2
_C_F_GRID = 41  # points of the coarse log-spaced grid that brackets the c_f minimum
_C_F_XATOL = 1e-4  # tolerance of the bounded search in log(c_f)
_CURVATURE_STEP = 0.05  # step in log(c_f) of the residual's curvature (5 % in c_f)


class IdentificationError(ValueError):
    """A log cannot be used for identification (the message says why), or the fit failed."""


#: A log is "locked" (Pantograph held at P0) when the potentiometers follow the drums,
#: ``n_S ≈ r_p1 q_m``, to this RMS [m]: ten times the potentiometer's noise and bow (spec §6),
#: far below the millimetres a free Pantograph adds.
LOCKED_RMS = 0.5e-3


def is_locked(log: pd.DataFrame, p: Params) -> bool:
    """Whether a log was taken with the Pantograph locked at ``P0`` (module constant)."""
    r = p.drive.r_p1
    a = log["n_SA"].to_numpy(float) - r * log["q_m1"].to_numpy(float)
    b = log["n_SB"].to_numpy(float) - r * log["q_m2"].to_numpy(float)
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return False
    return bool(
        np.sqrt(np.mean(a[ok] ** 2)) < LOCKED_RMS and np.sqrt(np.mean(b[ok] ** 2)) < LOCKED_RMS
    )


class MotorEstimate(NamedTuple):
    """Identified Eq 19 parameters of one drum, with standard errors (``*_se``), SI units.

    Attributes
    ----------
    I_m : float
        Inertia at the drum [kg·m²]; the prior, with NaN standard error, if ``inertia_fitted``
        is False.
    B_m : float
        Viscous friction [N·m·s/rad].
    F_c : float
        Coulomb friction [N·m].
    c_f : float
        Slope of the ``tanh`` friction [s/rad]; standard error ``inf`` if not resolved.
    torque_gain : float
        ``g = k_t_reported / k_t`` [-], with this drum's spring sum at its assumed value.
    gain_spring_sum : float
        ``g (k_upper + k_lower)`` [N/m]: the identifiable product.
    k_t : float
        Torque constant implied by ``torque_gain`` [N·m/A].
    r_p1 : float
        Drum radius from the potentiometer slope [m].
    I_m_se, B_m_se, F_c_se, c_f_se, torque_gain_se, gain_spring_sum_se, k_t_se, r_p1_se : float
        Standard errors (module docstring: what they do not contain); ``r_p1_se`` counts the
        potentiometer's bow (:data:`POT_BOW_MAX`) as a uniform error.
    rms_residual : float
        RMS torque residual over the per-sample rows used [N·m].
    n_rows : int
        Per-sample rows used.
    n_reversals : int
        Velocity reversals found.
    n_windows : int
        Reversal windows used (rows of the integrated equation).
    inertia_fitted : bool
        Whether ``I_m`` was fitted (False: not identifiable from the log, held at the prior).
    products : tuple of 4 floats
        ``(gI, gB, gF, gK)`` [N·m·s²/rad, N·m·s/rad, N·m, N·m/rad]: Eq 19 as the torque signal
        sees it, before any assumption about the springs.
    products_se : tuple of 4 floats
        Their standard errors.
    """

    I_m: float
    B_m: float
    F_c: float
    c_f: float
    torque_gain: float
    gain_spring_sum: float
    k_t: float
    r_p1: float
    I_m_se: float
    B_m_se: float
    F_c_se: float
    c_f_se: float
    torque_gain_se: float
    gain_spring_sum_se: float
    k_t_se: float
    r_p1_se: float
    rms_residual: float
    n_rows: int
    n_reversals: int
    n_windows: int
    inertia_fitted: bool
    products: tuple[float, float, float, float]
    products_se: tuple[float, float, float, float]


@dataclass(frozen=True)
class MotorIdentification:
    """Result of :func:`identify_motor`: both drums, and what the log cannot tell.

    Attributes
    ----------
    motors : tuple of 2 MotorEstimate
        Drum 1 (cables A, C) and drum 2 (cables B, D), identified independently.
    k_t_reported : (float, float)
        Torque constant each drive reports with (the parameter set's ``k_t`` of each drum)
        [N·m/A].
    spring_sums : tuple of 2 floats
        Spring sums assumed for the torque gains, ``k_A + k_C`` and ``k_B + k_D`` [N/m].
    differentiator : Differentiator
        The differentiator of the per-sample rows.
    notes : tuple of str
        What is not identifiable, what was assumed, and anything unusual about this fit.
    """

    motors: tuple[MotorEstimate, MotorEstimate]
    k_t_reported: tuple[float, float]
    spring_sums: tuple[float, float]
    differentiator: Differentiator
    notes: tuple[str, ...]

    def table(self) -> pd.DataFrame:
        """The estimates, one row per drum (the fields of :class:`MotorEstimate`)."""
        rows = [m._asdict() for m in self.motors]
        return pd.DataFrame(rows, index=pd.Index([1, 2], name="drum"))


# ---------------------------------------------------------------------------------------------
# log checks and rows


class _Channel(NamedTuple):
    """One drum's data, ready for the fit (rows of the log, NaN where unusable)."""

    q: np.ndarray  # encoder angle [rad]
    qd: np.ndarray  # velocity, identification differentiator [rad/s]
    qdd: np.ndarray  # acceleration [rad/s²]
    v_tr: np.ndarray  # velocity, transition differentiator [rad/s]
    y: np.ndarray  # torque at the sample instant [N m]
    tau: np.ndarray  # logged torque [N m]
    clean: np.ndarray  # (N,) bool: rows of the per-sample equation
    windows: list[tuple[int, int]]  # [a, b] of the integrated rows
    n_reversals: int
    r: float  # drum radius from the potentiometer [m]
    r_se: float


def require_columns(log: pd.DataFrame, required: tuple[str, ...], purpose: str) -> None:
    """Raise :class:`IdentificationError` unless ``log`` is a DataFrame with ``required``."""
    if not isinstance(log, pd.DataFrame):
        raise IdentificationError(f"need a pandas DataFrame log, got {type(log).__name__}")
    missing = [c for c in required if c not in log.columns]
    if missing:
        raise IdentificationError(
            f"the log lacks the column(s) {', '.join(missing)}; {purpose} needs "
            f"{', '.join(required)} (spec §8)"
        )


def _prepare(
    log: pd.DataFrame, p: Params, diff: Differentiator, timing: TorqueTiming
) -> tuple[float, list[_Channel]]:
    """Check a log (columns, duration, excitation, lock) and build both drums' rows."""
    require_columns(log, REQUIRED_COLUMNS, "the identification with the Pantograph locked")
    if timing not in ("hold", "sample"):
        raise ValueError(f"torque_timing must be 'hold' or 'sample', got {timing!r}")
    if diff.causal:
        raise ValueError("identification needs an offline (zero-phase) differentiator")
    t = log["t"].to_numpy(dtype=float)
    try:
        dt = sample_period(t)
    except ValueError as exc:
        raise IdentificationError(f"the log's time column is unusable: {exc}") from exc
    span = float(np.nanmax(t) - np.nanmin(t)) + dt  # each sample covers one period
    if span < MIN_DURATION - 0.5 * dt:
        raise IdentificationError(
            f"the log is too short: {span:.3g} s; the identification needs at least "
            f"{MIN_DURATION} s (both directions of motion and two reversals per drum)"
        )
    half = diff.samples(dt) // 2
    n_guard = half + round(SETTLE_TIME / dt)
    a_max = 2.0 / (
        min(m.c_f for m in p.motors) * TRANSITION_MIN_TIME
    )  # fastest reversal for a window [rad/s²]
    channels = []
    for j, pot in enumerate(_POTS):
        q = log[f"q_m{j + 1}"].to_numpy(dtype=float)
        tau = log[f"tau_m{j + 1}"].to_numpy(dtype=float)
        n = log[pot].to_numpy(dtype=float)
        valid = np.isfinite(t) & np.isfinite(q) & np.isfinite(tau) & np.isfinite(n)
        d = differentiate(t, q, diff, valid=valid)
        v_tr = differentiate(t, q, TRANSITION_DIFFERENTIATOR, valid=valid).x_dot
        rr = _ranges(runs(valid, t, dt))
        interior = np.zeros(t.size, dtype=bool)  # the window is centred, not one-sided
        for a, b in rr:
            interior[a + half : b - half] = True
        interior &= d.available
        speed = np.abs(d.x_dot[interior])
        peak = float(np.max(speed)) if speed.size else 0.0
        if peak < MIN_PEAK_SPEED:
            raise IdentificationError(
                f"no excitation on drum {j + 1}: its peak speed is {peak:.3g} rad/s, the fit "
                f"needs at least {MIN_PEAK_SPEED} rad/s (drive the drums, e.g. with "
                "motor_excitation)"
            )
        r, r_se = _check_locked(j, q[valid], n[valid], p)
        y = tau
        if timing == "hold":
            # tau[k] is held over [t_k, t_k+1): a centred derivative sees tau[k-1] and tau[k]
            y = np.full(t.size, np.nan)
            for a, b in rr:
                y[a + 1 : b] = 0.5 * (tau[a : b - 1] + tau[a + 1 : b])
        # reversals: sign changes of the velocity between consecutive interior rows of a run;
        # changes closer than the guard (noise at a slow reversal) are one reversal
        pos = d.x_dot > 0.0
        changes = []
        for a, b in rr:
            k = np.flatnonzero(interior[a + 1 : b] & interior[a : b - 1]) + a + 1
            changes.extend(k[pos[k] != pos[k - 1]].tolist())
        groups = _group(changes, n_guard)
        if len(groups) < MIN_REVERSALS:
            raise IdentificationError(
                f"no excitation on drum {j + 1}: {len(groups)} velocity reversal(s), the fit "
                f"needs at least {MIN_REVERSALS} (the Coulomb friction is otherwise a torque "
                "offset)"
            )
        near = np.zeros(t.size, dtype=bool)
        for k in changes:
            near[max(k - n_guard, 0) : k + n_guard + 1] = True
        clean = interior & ~near & np.isfinite(y)
        windows = []
        for g in groups:
            a, b = g[0] - n_guard, g[-1] + n_guard
            if a < 0 or b >= t.size or not (interior[a] and interior[b]):
                continue  # too close to the log's (or a run's) ends
            if not any(lo <= a and b < hi for lo, hi in rr) or not np.all(
                np.isfinite(v_tr[a : b + 1])
            ):
                continue
            if abs(d.x_dot[b] - d.x_dot[a]) <= a_max * dt * (b - a):
                windows.append((a, b))
        channels.append(
            _Channel(q, d.x_dot, d.x_ddot, v_tr, y, tau, clean, windows, len(groups), r, r_se)
        )
    return dt, channels


def _ranges(rr: list[np.ndarray]) -> list[tuple[int, int]]:
    """``[start, stop)`` of each stretch of consecutive rows of the runs (a skipped row, such
    as a repeated time, splits a run: the fit's windows need consecutive rows)."""
    out = []
    for rows in rr:
        cuts = np.flatnonzero(np.diff(rows) != 1) + 1
        out += [(int(r[0]), int(r[-1]) + 1) for r in np.split(rows, cuts)]
    return out


def _group(changes: list[int], gap: int) -> list[list[int]]:
    """Sign changes closer than ``2 gap`` samples, as groups (one reversal each)."""
    groups: list[list[int]] = []
    for k in changes:
        if groups and k - groups[-1][-1] <= 2 * gap:
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


def _check_locked(j: int, q: np.ndarray, n: np.ndarray, p: Params) -> tuple[float, float]:
    """Fit ``n = r q + n0`` (potentiometer against encoder); refuse a log that is not locked."""
    A = np.stack([q, np.ones_like(q)], -1)
    coef, *_ = np.linalg.lstsq(A, n, rcond=None)
    res = n - A @ coef
    rms = float(np.sqrt(np.mean(res**2)))
    r = float(coef[0])
    r_nom = p.drive.r_p1
    if rms > LOCK_RESIDUAL_MAX or abs(r / r_nom - 1.0) > LOCK_SLOPE_RTOL:
        raise IdentificationError(
            f"the Pantograph is not locked at P0 (drum {j + 1}): {_POTS[j]} does not follow "
            f"r_p1·q_m{j + 1}; the line fit has slope {r * 1e3:.4g} mm/rad (r_p1 = "
            f"{r_nom * 1e3:.4g} mm, tolerance {LOCK_SLOPE_RTOL:.0%}) and RMS deviation "
            f"{rms * 1e6:.3g} µm (at most {LOCK_RESIDUAL_MAX * 1e6:.3g} µm)"
        )
    AtA_inv = np.linalg.inv(A.T @ A)
    var_noise = AtA_inv[0, 0] * float(res @ res) / max(q.size - 2, 1)
    # the bow b (1 - (n/R)²), |b| <= POT_BOW_MAX, biases the slope by b times the slope of the
    # unit bow in the same line fit; counted as a uniform error in that band
    x = np.clip(n / POT_RANGE, -1.0, 1.0)
    bow_slope = float((AtA_inv @ A.T @ (1.0 - x * x))[0])
    var_bow = (POT_BOW_MAX * bow_slope) ** 2 / 3.0
    return r, float(np.sqrt(var_noise + var_bow))


class _Rows(NamedTuple):
    """The weighted linear system of one drum; the c_f-dependent column is filled per c_f."""

    X: np.ndarray  # (n, 4) columns for (gI, gB, gF, gK)
    y: np.ndarray  # (n,)
    vel: list[np.ndarray]  # velocities in the tanh: the per-sample rows, then one per window
    wts: np.ndarray  # (n,) row weights
    n_clean: int  # the first n_clean rows are the per-sample ones, in time order


def _rows(ch: _Channel, dt: float, timing: TorqueTiming) -> _Rows:
    c = ch.clean
    Xc = np.stack([ch.qdd[c], ch.qd[c], np.zeros(c.sum()), ch.q[c]], -1)
    Xw, yw, ww, vel = [], [], [], [ch.qd[c]]
    for a, b in ch.windows:
        if timing == "hold":
            y_int = dt * float(np.sum(ch.tau[a:b]))  # exact for a zero-order hold
        else:
            y_int = float(np.trapezoid(ch.tau[a : b + 1], dx=dt))
        q_int = float(np.trapezoid(ch.q[a : b + 1], dx=dt))
        Xw.append([ch.qd[b] - ch.qd[a], ch.q[b] - ch.q[a], 0.0, q_int])
        yw.append(y_int)
        ww.append(1.0 / (dt * math.sqrt(b - a)))  # a sum of b - a white samples
        vel.append(ch.v_tr[a : b + 1])
    X = np.concatenate([Xc, np.asarray(Xw, dtype=float).reshape(-1, 4)])
    y = np.concatenate([ch.y[c], np.asarray(yw, dtype=float)])
    wts = np.concatenate([np.ones(int(c.sum())), np.asarray(ww, dtype=float)])
    return _Rows(X, y, vel, wts, int(c.sum()))


# ---------------------------------------------------------------------------------------------
# the fit of one drum


class _Fit(NamedTuple):
    theta: np.ndarray  # (4,) gI, gB, gF, gK
    cov: np.ndarray  # (5, 5) covariance of (gI, gB, gF, gK, c_f)
    c_f: float
    rms: float  # per-sample rows [N m]
    at_bound: bool
    resolved: bool  # the residual has a positive curvature in c_f


def _design(rows: _Rows, c_f: float, dt: float, inertia_ratio: float | None) -> np.ndarray:
    """Unweighted design for a given c_f: columns (gI, gB, gF, gK), or (gB, gF, gK) with
    ``gI = inertia_ratio · gK`` (``I_m`` held at a prior)."""
    X = rows.X.copy()
    X[: rows.n_clean, 2] = np.tanh(c_f * rows.vel[0])
    X[rows.n_clean :, 2] = [np.trapezoid(np.tanh(c_f * v), dx=dt) for v in rows.vel[1:]]
    if inertia_ratio is not None:
        X = np.stack([X[:, 1], X[:, 2], X[:, 3] + inertia_ratio * X[:, 0]], -1)
    return X


def _expand(sol: np.ndarray, inertia_ratio: float | None) -> np.ndarray:
    """(gB, gF, gK) with ``I_m`` held at a prior -> (gI, gB, gF, gK); otherwise unchanged."""
    if inertia_ratio is None:
        return sol
    return np.array([inertia_ratio * sol[2], sol[0], sol[1], sol[2]])


def _solve(
    rows: _Rows, c_f: float, dt: float, inertia_ratio: float | None
) -> tuple[np.ndarray, float]:
    """Weighted LS for a given c_f: ``(gI, gB, gF, gK)`` and the weighted residual sum."""
    Xw = _design(rows, c_f, dt, inertia_ratio) * rows.wts[:, None]
    yw = rows.y * rows.wts
    scale = np.linalg.norm(Xw, axis=0)
    scale[scale == 0.0] = 1.0
    sol, *_ = np.linalg.lstsq(Xw / scale, yw, rcond=None)
    sol = sol / scale
    res = yw - Xw @ sol
    return _expand(sol, inertia_ratio), float(res @ res)


def _search(rows: _Rows, dt: float, inertia_ratio: float | None) -> tuple[float, bool]:
    """``c_f`` minimising the weighted residual: a coarse grid in ``log c_f``, then a bounded
    search between the best point's neighbours.  Also whether it lies at a bound."""
    lo, hi = math.log(C_F_BOUNDS[0]), math.log(C_F_BOUNDS[1])

    def cost(lc: float) -> float:
        return _solve(rows, math.exp(lc), dt, inertia_ratio)[1]

    grid = np.linspace(lo, hi, _C_F_GRID)
    costs = np.array([cost(x) for x in grid])
    i = int(np.argmin(costs))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    opt = minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": _C_F_XATOL})
    lc = float(opt.x) if opt.fun <= costs[i] else float(grid[i])
    step = grid[1] - grid[0]
    return math.exp(lc), bool(lc - lo < step or hi - lc < step)


def _hac_covariance(X: np.ndarray, res: np.ndarray, n_serial: int, lag: int) -> np.ndarray:
    """Newey-West (Bartlett kernel) covariance of least-squares coefficients.

    The first ``n_serial`` rows (in time order) have serially correlated errors: the torque at
    a sample averages two held values, and the differentiator's noise is coloured over its
    window; the other rows (the windows) are independent.
    """
    A = np.linalg.pinv(X.T @ X)
    S = X * res[:, None]
    meat = S.T @ S
    Sc = S[:n_serial]
    for l in range(1, min(lag, n_serial - 1) + 1):
        G = Sc[l:].T @ Sc[:-l]
        meat += (1.0 - l / (lag + 1.0)) * (G + G.T)
    return A @ meat @ A


def _fit_channel(rows: _Rows, dt: float, inertia_ratio: float | None, lag: int) -> _Fit:
    """Variable-projection fit of one drum, with standard errors (module docstring)."""
    n = rows.n_clean
    c_f, at_bound = _search(rows, dt, inertia_ratio)
    if len(rows.vel) > 1:
        # weight the window rows by their observed scatter, then search again
        theta, _ = _solve(rows, c_f, dt, inertia_ratio)
        res = (rows.y - _design(rows, c_f, dt, None) @ theta) * rows.wts
        s_c, s_w = math.sqrt(np.mean(res[:n] ** 2)), math.sqrt(np.mean(res[n:] ** 2))
        if s_c > 0.0 and s_w > 0.0:
            wts = rows.wts.copy()
            wts[n:] *= s_c / s_w
            rows = rows._replace(wts=wts)
            c_f, at_bound = _search(rows, dt, inertia_ratio)
    theta, ss = _solve(rows, c_f, dt, inertia_ratio)
    Xw = _design(rows, c_f, dt, inertia_ratio) * rows.wts[:, None]
    sol = theta if inertia_ratio is None else theta[1:]
    res = rows.y * rows.wts - Xw @ sol
    scale = np.linalg.norm(Xw, axis=0)
    scale[scale == 0.0] = 1.0
    cov_lin = _hac_covariance(Xw / scale, res, n, lag) / np.outer(scale, scale)
    T = np.eye(4)  # (linear parameters) -> (gI, gB, gF, gK)
    if inertia_ratio is not None:
        T = np.array([[0, 0, inertia_ratio], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    cov = np.zeros((5, 5))
    cov[:4, :4] = T @ cov_lin @ T.T
    # c_f from the curvature of the profiled residual in u = log(c_f)
    s2 = ss / max(Xw.shape[0] - Xw.shape[1] - 1, 1)
    u, h = math.log(c_f), _CURVATURE_STEP
    th_p, ss_p = _solve(rows, math.exp(u + h), dt, inertia_ratio)
    th_m, ss_m = _solve(rows, math.exp(u - h), dt, inertia_ratio)
    curv = (ss_p - 2.0 * ss + ss_m) / h**2
    resolved = curv > 0.0
    if resolved:
        var_u = 2.0 * s2 / curv
        dth = (th_p - th_m) / (2.0 * h)  # d theta / d u
        cov[:4, :4] += var_u * np.outer(dth, dth)
        cov[:4, 4] = cov[4, :4] = c_f * var_u * dth
        cov[4, 4] = c_f**2 * var_u
    else:
        cov[4, 4] = math.inf
    res_c = rows.y[:n] - _design(rows, c_f, dt, None)[:n] @ theta
    rms = float(np.sqrt(np.mean(res_c**2)))
    return _Fit(theta, cov, c_f, rms, at_bound, bool(resolved))


def _inertia_share(ch: _Channel, c_f: float) -> float:
    """Share of the energy of q̈ (clean rows) that q, q̇ and tanh(c_f q̇) leave unexplained."""
    c = ch.clean
    A = np.stack([ch.qd[c], np.tanh(c_f * ch.qd[c]), ch.q[c]], -1)
    b = ch.qdd[c]
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    tot = float(b @ b)
    return float(np.sum((b - A @ coef) ** 2) / tot) if tot > 0 else 0.0


def _physical(
    fit: _Fit, ch: _Channel, spring_sum: float, I_prior: float | None, k_t_rep: float
) -> MotorEstimate:
    """Physical values and delta-method standard errors from the products (``I_prior``: the
    inertia held, None if fitted)."""
    gK = fit.theta[3]
    C = fit.cov
    fit_I = I_prior is None
    gs = gK / ch.r**2  # g·(spring sum) [N/m]
    g = gs / spring_sum
    rel_r = 2.0 * ch.r_se / ch.r

    def over_g(i: int) -> tuple[float, float]:
        # x = theta_i / g = theta_i spring_sum r² / gK
        x = fit.theta[i] / g
        rel = C[i, i] / fit.theta[i] ** 2 + C[3, 3] / gK**2 - 2.0 * C[i, 3] / (fit.theta[i] * gK)
        return float(x), float(abs(x) * math.sqrt(max(rel + rel_r**2, 0.0)))

    I_m, I_se = over_g(0) if fit_I else (I_prior, math.nan)
    B_m, B_se = over_g(1)
    F_c, F_se = over_g(2)
    gs_se = abs(gs) * math.sqrt(C[3, 3] / gK**2 + rel_r**2)
    g_se = gs_se / spring_sum
    k_t = k_t_rep / g
    return MotorEstimate(
        I_m=I_m,
        B_m=B_m,
        F_c=F_c,
        c_f=fit.c_f,
        torque_gain=float(g),
        gain_spring_sum=float(gs),
        k_t=float(k_t),
        r_p1=ch.r,
        I_m_se=I_se,
        B_m_se=B_se,
        F_c_se=F_se,
        c_f_se=float(math.sqrt(C[4, 4])),
        torque_gain_se=float(g_se),
        gain_spring_sum_se=float(gs_se),
        k_t_se=float(k_t * g_se / g),
        r_p1_se=ch.r_se,
        rms_residual=fit.rms,
        n_rows=int(ch.clean.sum()),
        n_reversals=ch.n_reversals,
        n_windows=len(ch.windows),
        inertia_fitted=fit_I,
        products=tuple(float(x) for x in fit.theta),
        products_se=tuple(float(math.sqrt(C[i, i])) for i in range(4)),
    )


# ---------------------------------------------------------------------------------------------
# public API


def _fit_drum(
    j: int,
    ch: _Channel,
    dt: float,
    p: Params,
    sums: tuple[float, float],
    inertia: InertiaMode,
    torque_timing: TorqueTiming,
    lag: int,
) -> tuple[MotorEstimate, list[str]]:
    """Fit drum ``j`` (0 or 1) of :func:`identify_motor`: its estimate and its notes."""
    mo = p.motors[j]
    notes: list[str] = []
    drum = f"Drum {j + 1}"
    if ch.clean.sum() < MIN_CLEAN_ROWS:
        raise IdentificationError(
            f"no excitation on drum {j + 1} that the fit can use: only "
            f"{int(ch.clean.sum())} rows lie away from velocity reversals (at least "
            f"{MIN_CLEAN_ROWS}); the rows within {SETTLE_TIME * 1e3:.0f} ms plus half a "
            "differentiator window of a reversal are not used, so reverse less often"
        )
    K_assumed = ch.r**2 * sums[j]
    fit_I = inertia == "fit" or (
        inertia == "auto" and _inertia_share(ch, mo.c_f) >= INERTIA_MIN_SHARE
    )
    ratio = None if fit_I else mo.I_m / K_assumed
    try:
        fit = _fit_channel(_rows(ch, dt, torque_timing), dt, ratio, lag=lag)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise IdentificationError(f"drum {j + 1}: the fit failed ({exc})") from exc
    if not (np.all(np.isfinite(fit.theta)) and np.all(np.isfinite(fit.cov[:4, :4]))):
        raise IdentificationError(f"drum {j + 1}: the fit failed (non-finite estimates)")
    if fit.theta[3] <= 0.0:
        raise IdentificationError(
            f"drum {j + 1}: the fit failed: the torque falls as the springs stretch "
            f"(g·K = {fit.theta[3]:.4g} N m/rad); check the signs of q_m{j + 1} and "
            f"tau_m{j + 1}"
        )
    motor = _physical(fit, ch, sums[j], None if fit_I else mo.I_m, mo.k_t)
    if not fit_I:
        c = ch.clean
        w2 = -float(ch.qdd[c] @ ch.q[c]) / float(ch.q[c] @ ch.q[c])  # ω² of q̈ ≈ -ω² q
        notes.append(
            f"{drum}: I_m is not identifiable from this log: the drum acceleration is "
            "almost proportional to its angle (q̈ ≈ -ω² q, as for a single sinusoid), so "
            "I_m q̈ cannot be told from the spring torque. I_m is held at the prior "
            f"{mo.I_m:.4g} kg m²; a prior error of 10 % moves the gain (and B_m, F_c) by "
            f"{10.0 * abs(w2) * mo.I_m / K_assumed:.2g} % (ω² I_m / K)."
        )
    if not fit.resolved or fit.at_bound:
        notes.append(
            f"{drum}: c_f is not resolved by this log (c_f = {fit.c_f:.4g} s/rad, at its "
            f"search bound or where the residual is flat in c_f); B_m, F_c do not depend "
            "on it (their rows are away from reversals)."
        )
    notes.append(
        f"{drum}: c_f is seen only at the {len(ch.windows)} slow reversals of "
        f"{ch.n_reversals} (crossing the friction's transition in >= "
        f"{TRANSITION_MIN_TIME * 1e3:.0g} ms), over one or two encoder counts; its standard "
        "error covers the torque noise, not that resolution (±20 % on the twin)."
    )
    return motor, notes


def _both_drums_notes(
    m1: MotorEstimate, m2: MotorEstimate, sums: tuple[float, float], p: Params
) -> list[str]:
    """The notes of :func:`identify_motor` that compare the two drums (and the drum radius)."""
    notes: list[str] = []
    ratio_se = (m1.gain_spring_sum / m2.gain_spring_sum) * math.hypot(
        m1.gain_spring_sum_se / m1.gain_spring_sum, m2.gain_spring_sum_se / m2.gain_spring_sum
    )
    notes.append(
        "Each drum has its own torque constant, so only the products g·(spring sum) are "
        "identifiable, not the ratio of the drums' spring sums: "
        f"g1 (k_A + k_C) / g2 (k_B + k_D) = {m1.gain_spring_sum / m2.gain_spring_sum:.5f}"
        f" ± {ratio_se:.1g} (parameter set, g = 1: {sums[0] / sums[1]:.5f})."
    )
    notes.append(
        "r_p1 from the potentiometer slopes (n_S = r_p1 q_m at P0): "
        f"{m1.r_p1 * 1e3:.5f} mm (drum 1), {m2.r_p1 * 1e3:.5f} mm (drum 2); parameter set "
        f"{p.drive.r_p1 * 1e3:.5f} mm."
    )
    return notes


def identify_motor(
    log: pd.DataFrame,
    p: Params,
    *,
    differentiator: Differentiator | None = None,
    inertia: InertiaMode = "auto",
    torque_timing: TorqueTiming = "hold",
) -> MotorIdentification:
    """Identify Eq 19 (``I_m``, ``B_m``, ``F_c``, ``c_f``) per drum from a locked-Pantograph log.

    Model, identifiability and method: see the module docstring.  The two drums are fitted
    independently.

    Parameters
    ----------
    log : DataFrame
        A log (spec §8) with the Pantograph locked at ``P0`` and the drums moving, e.g. the
        ``drive`` experiment or :func:`uhp.twin.scenarios.motor_excitation`: columns
        :data:`REQUIRED_COLUMNS` (SI units), at least :data:`MIN_DURATION` long.  Non-finite rows
        and time gaps are left out.
    p : Params
        The prior parameter set: its ``k_t`` is the one the drive reports with; its spring sums
        are assumed (to turn the products into physical values); its ``r_p1`` is checked
        against the potentiometers; its ``I_m`` is held where not identifiable; its ``c_f``
        sets which reversals are slow enough (:data:`TRANSITION_MIN_TIME`).
    differentiator : Differentiator, optional
        Offline differentiator of the encoder angle; default :data:`IDENT_DIFFERENTIATOR`.
        The rows within half its window plus :data:`SETTLE_TIME` of a reversal are not used.
    inertia : {"auto", "fit", "prior"}
        Fit ``I_m`` always, never (hold the drum's ``p.motors[j].I_m``), or when the drum
        acceleration is not almost proportional to the angle (the share of its energy that the
        other regressors
        leave is at least :data:`INERTIA_MIN_SHARE`; a single sinusoid fails this).
    torque_timing : {"hold", "sample"}
        ``"hold"``: ``tau_m[k]`` is the torque held from ``t_k`` to ``t_{k+1}`` (a digital
        controller's zero-order hold, as in the twin); ``"sample"``: the torque at ``t_k``.

    Returns
    -------
    MotorIdentification

    Raises
    ------
    IdentificationError
        Missing columns (named); a log shorter than :data:`MIN_DURATION`; no excitation (peak
        drum speed below :data:`MIN_PEAK_SPEED`, fewer than :data:`MIN_REVERSALS` velocity
        reversals, or fewer than :data:`MIN_CLEAN_ROWS` rows away from them); a Pantograph that
        is not locked (a potentiometer off the line ``r_p1 q_m``, :data:`LOCK_RESIDUAL_MAX`,
        :data:`LOCK_SLOPE_RTOL`); or a failed fit (non-finite, or a spring torque that falls as
        the springs stretch).
    """
    diff = IDENT_DIFFERENTIATOR if differentiator is None else differentiator
    if inertia not in ("auto", "fit", "prior"):
        raise ValueError(f"inertia must be 'auto', 'fit' or 'prior', got {inertia!r}")
    dt, channels = _prepare(log, p, diff, torque_timing)
    k = p.drive.k_S
    sums = (k[0] + k[2], k[1] + k[3])
    notes = [
        "T0 (pretension) does not enter a locked log: at P0, n_C = -n_A and n_D = -n_B, so "
        "tau_S = r_p1 (T_upper - T_lower) = r_p1² (k_upper + k_lower) q_m and T0 cancels; nor "
        "do l1, l2, r_p2 or the Pantograph.",
        "Only the spring sums k_A + k_C and k_B + k_D enter, not the upper/lower split.",
        "The torque gain g = k_t_reported / k_t enters only as g·(spring sum) "
        "(gain_spring_sum). torque_gain, k_t, I_m, B_m and F_c assume the spring sums of the "
        f"parameter set ({sums[0]:.6g}, {sums[1]:.6g} N/m): a spring-sum error e scales I_m, "
        "B_m, F_c by 1 + e and k_t by 1/(1 + e) (spec §6: k_S ±2 % per spring, so |e| <= 2 %); "
        "c_f is unaffected. The standard errors do not contain this.",
    ]
    motors = []
    for j, ch in enumerate(channels):
        motor, drum_notes = _fit_drum(
            j, ch, dt, p, sums, inertia, torque_timing, lag=diff.samples(dt)
        )
        motors.append(motor)
        notes += drum_notes
    m1, m2 = motors
    notes += _both_drums_notes(m1, m2, sums, p)
    return MotorIdentification(
        motors=(m1, m2),
        k_t_reported=(p.motors[0].k_t, p.motors[1].k_t),
        spring_sums=(float(sums[0]), float(sums[1])),
        differentiator=diff,
        notes=tuple(notes),
    )


def apply_motor(p: Params, ident: MotorIdentification, *, drive: bool = True) -> Params:
    """The parameter set ``p`` with each drum's identified motor (and, by default, ``r_p1``).

    Each drum's fit gives the products of its torque gain ``g_j = k_t_reported_j / k_t_j``
    with ``I_m, B_m, F_c`` and with its spring sum; the gain is split off with the drum's
    spring sum at its value in ``p`` (the assumption of :func:`identify_motor`; the absolute
    spring scale needs another procedure, docs/identification.md).  Then, per drum,

    * ``k_t = k_t_reported / g``; ``I_m``, ``B_m``, ``F_c`` are the products divided by ``g``
      (``p``'s ``I_m`` where it was not identified); ``c_f`` is the fit's.
    * ``J_rotor`` is scaled with ``I_m``: only the total inertia at the drum is identifiable;
      this keeps the rotor's share and ``I_m >= N² J_rotor``.
    * With ``drive=True``: ``r_p1`` becomes the drums' mean radius from the potentiometers
      (one drum radius in the drive model), and ``g`` refers to it.  With ``drive=False`` the
      drive of ``p`` is kept and ``g`` refers to its ``r_p1``.

    Eq 19 with the result then predicts the torque each drum's fit saw (:func:`validate_motor`).
    Everything else is ``p``'s.

    Parameters
    ----------
    p : Params
        The parameter set to update (normally the one identified with).
    ident : MotorIdentification
    drive : bool
        Also set ``r_p1`` (see above).

    Returns
    -------
    Params

    Raises
    ------
    IdentificationError
        The identified values do not make a valid parameter set (e.g. a negative friction).
    """
    d = p.drive
    k = np.asarray(d.k_S, dtype=float)
    sums = np.array([k[0] + k[2], k[1] + k[3]])
    r = float(np.mean([m.r_p1 for m in ident.motors])) if drive else d.r_p1
    try:
        motors = tuple(
            _identified_motor(mo, est, k_rep, est.products[3] / (r**2 * K))
            for mo, est, k_rep, K in zip(
                p.motors, ident.motors, ident.k_t_reported, sums, strict=True
            )
        )
        return dataclasses.replace(p, motors=motors, drive=dataclasses.replace(d, r_p1=r))
    except ParameterError as exc:
        raise IdentificationError(f"the identified values are not physical: {exc}") from exc


def _identified_motor(
    mo: MotorParams, est: MotorEstimate, k_t_reported: float, g: float
) -> MotorParams:
    """One drum's motor of :func:`apply_motor` from its estimate and its torque gain ``g``."""
    I_m = est.products[0] / g if est.inertia_fitted else mo.I_m
    return dataclasses.replace(
        mo,
        I_m=float(I_m),
        J_rotor=mo.J_rotor * I_m / mo.I_m,
        B_m=float(est.products[1] / g),
        F_c=float(est.products[2] / g),
        c_f=float(est.c_f),
        k_t=float(k_t_reported / g),
    )


def validate_motor(
    log: pd.DataFrame,
    p_identified: Params,
    *,
    k_t_reported: float | tuple[float, float] | None = None,
    differentiator: Differentiator | None = None,
    torque_timing: TorqueTiming = "hold",
) -> float:
    """RMS error [N·m] of the drum torque that Eq 19 predicts, on a log not used for fitting.

    The prediction is ``(k_t_reported / k_t) (I_m q̈ + B_m q̇ + F_c tanh(c_f q̇) + tau_S)`` with
    ``tau_S`` from the drive model at ``P0`` (:func:`uhp.model.drive.spring_torques`), over both
    drums and the rows the fit would use (away from reversals), so that it compares with
    :attr:`MotorEstimate.rms_residual`.

    Parameters
    ----------
    log : DataFrame
        A locked-Pantograph log, checked as by :func:`identify_motor`.
    p_identified : Params
        E.g. the result of :func:`apply_motor`.
    k_t_reported : float, optional
        Torque constant the drive reports ``tau_m`` with [N·m/A]; default: ``p_identified``'s
        own ``k_t`` (the convention of :func:`identify_motor` and
        :func:`uhp.experiments.validation.spring_series`: the drive reports with the set's
        constant), so the gain is 1.  For a set from :func:`apply_motor` pass
        :attr:`MotorIdentification.k_t_reported`, the constant the fit's torques were
        reported with: the drum torque is then ``tau_m k_t / k_t_reported`` with the
        identified ``k_t``.  For a log of the twin, whose drive reports with the nominal
        constant (spec §6), that is ``truth_params(...).k_t_nominal``.
    differentiator, torque_timing
        As for :func:`identify_motor`.

    Returns
    -------
    float

    Raises
    ------
    IdentificationError
        As for :func:`identify_motor`'s checks of the log.
    """
    k_t = motor_values(p_identified, "k_t")
    k_t_rep = k_t if k_t_reported is None else np.broadcast_to(k_t_reported, (2,))
    diff = IDENT_DIFFERENTIATOR if differentiator is None else differentiator
    _, channels = _prepare(log, p_identified, diff, torque_timing)
    g = k_t_rep / k_t
    q_m = np.stack([ch.q for ch in channels], -1)
    T, _ = tensions(p_identified, spring_elongations(p_identified, np.zeros(3), q_m))
    tau_S = spring_torques(p_identified, T)
    err = []
    for j, ch in enumerate(channels):
        c = ch.clean
        model = motor_torque_required(p_identified, ch.qd[c], ch.qdd[c], tau_S[c, j], drum=j)
        err.append(ch.y[c] - g[j] * model)
    e = np.concatenate(err)
    return float(np.sqrt(np.mean(e**2)))
