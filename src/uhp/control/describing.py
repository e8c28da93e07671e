"""The coupled-stability sweep predicted without the twin: the linearised loop with its limits
and its noise (CONTROL.md §5 ``coupled_stability``, docs/control.md §3).  Instead of a
describing function of the saturation, a reduced-order nonlinear simulation: the linearised
loop's matrices with the safety layer's limits in them.

The sweep's criterion (a 5 N, 50 ms pulse at 2 s; stable if the handle's peak-to-peak motion
in the last 5 s of an 8 s run is under 0.5 mm, with no capped force there) is not the
small-signal stability that :func:`uhp.control.linear.linear_stability_limit` computes.  Each
candidate cause is predicted here from :func:`uhp.control.linear.loop_matrices` alone:

* **the limits and the window**: :func:`reduced_pulse_response` runs the linearised loop (its
  one-period matrices, no twin; compiled) through the pulse with the safety layer's force
  cap, anti-windup and torque limits (:class:`uhp.control.safety.SafetyLayer`'s, peak and
  continuous rating, ported step for step and tested equal) and the drum's Coulomb friction,
  and judges it by the sweep's criterion; :func:`saturated_stability_limit` bisects ``K_v``
  on it.  On ``sensor`` and ``truth`` the pulse starts a self-sustained oscillation at the
  torque's rating; on ``virtual`` the loop's slow decay is still above the criterion one
  second after the pulse (a settling time: no limit is reached).  The noise can drive it too
  (``noise``), but the prediction leaves it out: near the figure the draw moves the figure by
  -7 to +14 % on the sets measured (docs/control.md §3), which one figure cannot follow;
* **the noise**: the estimate's error (the potentiometers' noise and quantisation through the
  online estimator's solve, :func:`estimate_noise`, measured on the estimator itself) drives
  the handle through the loop; :func:`noise_peak_to_peak` is the expected peak-to-peak motion
  in the criterion's window of the linear loop driven by it, and :func:`noise_limit` the
  ``K_v`` where it crosses the criterion's 0.5 mm; :func:`noise_torque_std` is the drum
  torque's chatter the same noise causes.

The sweep's figure is predicted as the smaller of the two limits (:func:`predicted_limit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports)
from ..estimators.online import COLUMNS, OnlineEstimator
from ..model import drive
from ..model import pantograph as pg
from ..model.params import Params
from .controller import DEFAULT_SEA
from .linear import ARM, INPUTS, N_STATE, SLOTS, LoopMatrices, loop_matrices, plant_matrices
from .safety import SafetyLimits

__all__ = [
    "CRITERION",
    "LoopNoise",
    "PulseCriterion",
    "ReducedResponse",
    "estimate_noise",
    "noise_limit",
    "noise_peak_to_peak",
    "noise_std",
    "noise_torque_std",
    "predicted_limit",
    "reduced_pulse_response",
    "saturated_stability_limit",
]

_IN = {name: N_STATE + i for i, name in enumerate(INPUTS)}
_X, _I = SLOTS["x"], SLOTS["i"]
_F_EXT = _IN["F_ext"]


@dataclass(frozen=True)
class PulseCriterion:
    """The sweep's test (CONTROL.md §5): a ``size`` [N] tangential pulse of ``length`` [s] at
    ``at`` [s], the run from ``start`` to ``end`` [s]; stable when the handle's peak-to-peak
    motion in the last ``window`` [s] is under ``p2p`` [m] with no capped force there."""

    size: float = 5.0
    length: float = 0.050
    at: float = 2.0
    start: float = -0.5
    end: float = 8.0
    window: float = 5.0
    p2p: float = 0.5e-3


CRITERION = PulseCriterion()


@dataclass(frozen=True)
class LoopNoise:
    """White errors per control period (standard deviations): the position estimate's along
    the loop's axis ``eta`` [m], the encoder's ``e_q`` [rad], the force sensor's ``n_F`` [N]."""

    eta: float = 0.0
    e_q: float = 0.0
    n_F: float = 0.0

    def draw_std(self) -> np.ndarray:
        """The standard deviations in the order of ``INPUTS`` (``F_ext`` zero)."""
        return np.array([self.eta, self.e_q, self.n_F, 0.0])

    def draw(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Errors of ``shape + (len(INPUTS),)`` in the order of ``INPUTS`` (``F_ext`` zero)."""
        return rng.standard_normal(shape + (len(INPUTS),)) * self.draw_std()


def estimate_noise(
    p: Params,
    *,
    pot_std: float,
    pot_step: float,
    enc_step: float,
    n: int = 20000,
    seed: int = 0,
) -> LoopNoise:
    """The noise the loop's inputs carry, measured on the online estimator at the rest pose.

    The estimator (:class:`uhp.estimators.online.OnlineEstimator`, the ``virtual`` and ``sensor``
    feedbacks' position) is fed the rest pose's readings with the potentiometers' white noise
    ``pot_std`` [m] and their quantisation to ``pot_step`` [m]; ``eta`` is the standard
    deviation of its tangential handle position along ``x`` (the loop's axis) [m].  The
    encoder's error is its quantisation, ``enc_step / sqrt(12)`` [rad] (uniform error: the drums
    move by many counts in the sweep's responses).  ``n_F`` is left 0: the caller adds the force
    sensor's noise.
    """
    P_Tr = pg.P_Tr_from_angles(p, np.array(0.0), np.array(0.0))
    n_S = drive.spring_elongations(p, P_Tr, np.zeros(2))
    rng = np.random.default_rng(seed)
    nA, nB = (pot_step * np.round((n_S[j] + pot_std * rng.standard_normal(n)) / pot_step)
              for j in (0, 1))  # fmt: skip
    zeros = np.zeros(n)
    out = OnlineEstimator(p).step_many(np.arange(n) * 1e-3, zeros, zeros, nA, nB)
    x = out[n // 10 :, COLUMNS.index("P_Cn_x")]  # after the filters' start
    return LoopNoise(eta=float(np.std(x)), e_q=enc_step / math.sqrt(12.0))


class ReducedResponse(NamedTuple):
    """The reduced-order loop's pulse response."""

    t: np.ndarray  #: (n,) [s]
    x: np.ndarray  #: (n,) the handle's tangential position [m]
    tau: np.ndarray  #: (n,) the drum torque applied [N·m]
    capped: np.ndarray  #: (n,) the commanded force was capped (bool)
    p2p: float  #: [m] peak-to-peak of ``x`` in the criterion's window
    stable: bool  #: the sweep's criterion


class _Friction(NamedTuple):
    """The drum's Coulomb friction ``F_c tanh(c_f q')`` (Eq 19), stepped in ``n`` sub-periods
    of the plant (``Phi, Gam, Gam_F``), and the controller's feedforward of it on the set
    point's rate (if ``feedforward``); ``n = 0``: neither."""

    F_c: float
    c_f: float
    feedforward: bool
    n: int
    Phi: np.ndarray
    Gam: np.ndarray
    Gam_F: np.ndarray


@numba.njit(cache=True)
def _limit_torque(tau, prev, sq, sq_sum, k, lim):
    """:meth:`uhp.control.safety.SafetyLayer.limit_torque` on one drum, step for step (the
    test checks them equal): the torque ``tau`` [N·m] after the rate limit from ``prev``, the
    peak and, while the RMS over the ring ``sq`` of squares (``sq_sum`` their sum, ``k`` the
    period) is above it, the continuous rating; ``lim`` = (force cap, peak, rating, step).
    Returns the torque and the new sum (``sq`` updated in place)."""
    v = tau if math.isfinite(tau) else prev
    v = min(max(v, prev - lim[3]), prev + lim[3])
    rms = math.sqrt(max(sq_sum, 0.0) / sq.size)
    cap = lim[2] if rms > lim[2] else lim[1]
    v = min(max(v, -cap), cap)
    i = k % sq.size
    sq_sum += v * v - sq[i]
    sq[i] = v * v
    return v, sq_sum


@numba.njit(cache=True)
def _run_loop(A, b_tau, f_cmd, tau_s, tau_F, i_row, qd_des, inputs, lim, window, fr):
    """The reduced-order loop over the rows of ``inputs`` (the inputs of :data:`INPUTS` per
    period) from rest: the force loop's integral frozen when it would pass the cap (as the
    controller's anti-windup), the commanded force capped
    (:meth:`~uhp.control.safety.SafetyLayer.cap_force`, one axis), the drum torque limited
    (:func:`_limit_torque`), the plant in ``fr.n`` sub-periods with the drum's friction if
    ``fr.n`` (and its feedforward).  Returns the handle's position [m], the torque [N·m] and
    the capped flags per period."""
    n_s = A.shape[0]
    n = inputs.shape[0]
    x, tau_out, capped = np.empty(n), np.empty(n), np.zeros(n, np.bool_)
    s = np.zeros(A.shape[1])
    sq, sq_sum, prev = np.zeros(window), 0.0, 0.0
    F_c, c_f, feedforward, n_sub, Phi, Gam, Gam_F = fr
    for k in range(n):
        s[n_s:] = inputs[k]
        x[k] = s[_X]
        i_new = i_row @ s
        F = f_cmd @ s
        windup = abs(i_new) > lim[0]
        if windup:
            F -= i_new - s[_I]
        if abs(F) > lim[0]:
            F, capped[k] = math.copysign(lim[0], F), True
        tau = tau_s @ s + tau_F * F
        if n_sub > 0 and feedforward:
            tau += F_c * math.tanh(c_f * (qd_des @ s))
        tau, sq_sum = _limit_torque(tau, prev, sq, sq_sum, k, lim)
        prev = tau
        tau_out[k] = tau
        z = A @ s + b_tau * tau
        if n_sub > 0:  # the plant again, in sub-periods with the friction's torque
            zp = s[:4].copy()
            for _ in range(n_sub):
                zp = Phi @ zp + Gam * (tau - F_c * math.tanh(c_f * zp[3])) + Gam_F * s[_F_EXT]
            z[:4] = zp
        if windup:
            z[_I] = s[_I]
        s[:n_s] = z
    return x, tau_out, capped


def reduced_pulse_response(
    p: Params,
    K_v: float,
    feedback: str,
    *,
    noise: LoopNoise | None = None,
    limits: SafetyLimits | None = None,
    criterion: PulseCriterion = CRITERION,
    friction: bool = True,
    seed: int = 0,
    dt: float = 1e-3,
    **kw,
) -> ReducedResponse:
    """The pulse response of the linearised loop (:func:`uhp.control.linear.loop_matrices`,
    keywords passed on) with the safety layer's force cap and torque limits in it, driven by
    ``noise`` (none by default), and (``friction``) the drum's Coulomb friction and its
    feedforward, which the linear loop takes as cancelled (their tanh is linear only below
    ``1/c_f``, 0.02 rad/s: the pulse's tail); the sweep's criterion on it."""
    c = criterion
    L = loop_matrices(p, K_v, feedback, dt=dt, **kw)
    lim = limits or SafetyLimits()
    n_sub = 10 if friction else 0  # sub-periods: the friction's slope F_c c_f / I_m is ~1 ms
    (Phi, Gam, Gam_F), _ = plant_matrices(p, kw.get("arm", ARM), dt / max(n_sub, 1))
    sea = kw.get("sea", DEFAULT_SEA)
    fr = _Friction(p.motors[0].F_c, p.motors[0].c_f, sea.coulomb_feedforward, n_sub,
                   *(np.ascontiguousarray(a) for a in (Phi, Gam, Gam_F)))  # fmt: skip
    t = c.start + dt * np.arange(round((c.end - c.start) / dt))
    inputs = (noise or LoopNoise()).draw(np.random.default_rng(seed), t.shape)
    inputs[:, _IN["F_ext"] - N_STATE] = np.where((t >= c.at) & (t < c.at + c.length), c.size, 0)
    window = max(round(lim.rms_window / dt), 1)  # as the safety layer's
    lims = np.array([lim.force_max, lim.tau_peak, lim.tau_rms, lim.tau_rate * dt])
    x, tau, capped = _run_loop(L.A, L.b_tau, L.f_cmd, L.tau_s, L.tau_F, L.i_row, L.qd_des,
                               inputs, lims, window, tuple(fr))  # fmt: skip
    last = t >= c.end - c.window
    p2p = float(np.ptp(x[last])) if np.all(np.isfinite(x[last])) else math.inf
    return ReducedResponse(t, x, tau, capped, p2p, p2p < c.p2p and not np.any(capped[last]))


def _bisect(stable, K_range: tuple[float, float], rel_tol: float) -> tuple[float, bool]:
    """The largest ``K`` in ``K_range`` with ``stable(K)`` (geometric bisection, as the
    sweep's), and whether it is censored (stable at the top)."""
    lo, hi = K_range
    if stable(hi):
        return hi, True
    if not stable(lo):
        return lo, False
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo, False


def saturated_stability_limit(
    p: Params,
    feedback: str,
    *,
    K_range: tuple[float, float] = (50.0, 3000.0),
    rel_tol: float = 0.01,
    **kw,
) -> tuple[float, bool]:
    """The largest ``K_v`` [N/m] that passes the sweep's criterion on the reduced-order loop
    with its limits (:func:`reduced_pulse_response`, keywords passed on; noise-free by
    default), and whether it is censored."""
    return _bisect(lambda K: reduced_pulse_response(p, K, feedback, **kw).stable, K_range,
                   rel_tol)  # fmt: skip


def noise_peak_to_peak(
    p: Params,
    K_v: float,
    feedback: str,
    noise: LoopNoise,
    *,
    window: float = CRITERION.window,
    settle: float = 2.0,
    draws: int = 64,
    seed: int = 0,
    dt: float = 1e-3,
    **kw,
) -> float:
    """The expected peak-to-peak handle motion [m] in a ``window`` [s] of the linear loop
    driven by ``noise`` alone (the mean over ``draws`` windows after ``settle`` [s]; keywords
    to :func:`uhp.control.linear.loop_matrices`); ``inf`` if the loop is unstable."""
    T = loop_matrices(p, K_v, feedback, dt=dt, **kw).linear_map()
    if np.max(np.abs(np.linalg.eigvals(T[:, :N_STATE]))) >= 1.0:
        return math.inf
    n_settle, n_win = round(settle / dt), round(window / dt)
    u = noise.draw(np.random.default_rng(seed), (n_settle + n_win, draws))
    z = np.zeros((draws, N_STATE))
    x = np.empty((n_win, draws))
    A, B = T[:, :N_STATE].T, T[:, N_STATE:].T
    for k in range(n_settle + n_win):
        if k >= n_settle:
            x[k - n_settle] = z[:, _X]
        z = z @ A + u[k] @ B
    return float(np.mean(np.ptp(x, axis=0)))


def _stationary(L: LoopMatrices, noise: LoopNoise) -> tuple[np.ndarray, np.ndarray] | None:
    """The stationary covariances of the linear loop's states and of one period's inputs
    driven by ``noise`` (the discrete Lyapunov equation); None if the loop is unstable."""
    T = L.linear_map()
    A, B = T[:, :N_STATE], T[:, N_STATE:]
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return None
    S_u = np.diag(noise.draw_std() ** 2)
    return solve_discrete_lyapunov(A, B @ S_u @ B.T), S_u


def noise_std(p: Params, K_v: float, feedback: str, noise: LoopNoise, **kw) -> float:
    """The stationary standard deviation [m] of the handle's position of the linear loop
    driven by ``noise`` alone (keywords to :func:`uhp.control.linear.loop_matrices`); ``inf``
    if the loop is unstable."""
    cov = _stationary(loop_matrices(p, K_v, feedback, **kw), noise)
    return math.inf if cov is None else float(math.sqrt(max(cov[0][_X, _X], 0.0)))


def noise_torque_std(p: Params, K_v: float, feedback: str, noise: LoopNoise, **kw) -> float:
    """The stationary standard deviation [N·m] of the drum torque the linear loop commands
    when driven by ``noise`` alone, no limits (the torque's chatter; keywords to
    :func:`uhp.control.linear.loop_matrices`); ``inf`` if the loop is unstable."""
    L = loop_matrices(p, K_v, feedback, **kw)
    cov = _stationary(L, noise)
    if cov is None:
        return math.inf
    r = L.tau_s + L.tau_F * L.f_cmd  # the torque's row on the states and this period's inputs
    r_z, r_u = r[:N_STATE], r[N_STATE:]
    return float(math.sqrt(r_z @ cov[0] @ r_z + r_u @ cov[1] @ r_u))


def noise_limit(
    p: Params,
    feedback: str,
    noise: LoopNoise,
    *,
    threshold: float = CRITERION.p2p,
    K_range: tuple[float, float] = (50.0, 3000.0),
    rel_tol: float = 0.01,
    **kw,
) -> tuple[float, bool]:
    """The ``K_v`` [N/m] where the noise's expected peak-to-peak motion
    (:func:`noise_peak_to_peak`, keywords passed on, the same draws at every ``K_v``) crosses
    ``threshold`` [m], and whether it stays below it up to the top of ``K_range``."""
    return _bisect(lambda K: noise_peak_to_peak(p, K, feedback, noise, **kw) < threshold,
                   K_range, rel_tol)  # fmt: skip


def predicted_limit(
    p: Params, feedback: str, noise: LoopNoise, **kw
) -> tuple[float, bool, float, float]:
    """The sweep's figure predicted: (the smaller of the saturated and the noise limits
    [N/m], censored, the saturated limit, the noise limit)."""
    K_sat, c_sat = saturated_stability_limit(p, feedback, **kw)
    K_noise, c_noise = noise_limit(p, feedback, noise)
    return min(K_sat, K_noise), c_sat and c_noise, K_sat, K_noise
