"""The online estimator's step: one sample through the whole chain, causally (docs/estimators.md).

Plain scalar Python in the style of :mod:`uhp.model.kernels`, written once and used three ways:
compiled by Numba for :class:`uhp.estimators.online.OnlineEstimator`, compiled over arrays for the
batch path's time base (:func:`schedule`, :func:`time_flags_array`), and translated to C99 for the
deployable library (:mod:`uhp.export.codegen`, ``uhp export-c``).

The step reads the model ``m`` (:class:`uhp.model.Model`) and the estimator's settings ``cfg``
(:class:`OnlineConfig`), and keeps everything it remembers in one float64 state vector ``s``
(slots :data:`STATE`), so that a C caller can allocate it as a plain struct.

Bad samples (one semantics, batch and online, docs/estimators.md):

* an input that is not finite, a spring over range, a pose outside the workspace, a solve that
  does not converge: the row's estimates are NaN and the filters skip it;
* a calibrated potentiometer's reading outside its calibrated range: flagged, kept, corrected by
  the map's extrapolation (:func:`pot_reading`, which both paths call on every reading first);
* the time step from the previous row is flagged by cause (:func:`time_flags`);
* the filters use a row only if it continues their grid (:func:`run_action`): one period after
  the last row they used.  A longer step (a gap, or rows skipped for bad input) or a step back
  restarts them; a shorter one (a repeat, jitter) is skipped, so it neither corrupts nor
  advances them.  After a restart the tracking filter's derivatives are unavailable for
  ``cfg.n_settle`` rows and the momentum observer is flagged converging for ``cfg.obs_settle``
  rows after that.
"""

from __future__ import annotations

from typing import NamedTuple, get_args, get_type_hints

import numba
import numpy as np

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from ..model import kernels as K
from ..model import sensors
from ..model.constants import Model
from ..model.flags import Flag
from ..model.kernels import (
    chain_fast,
    contact_force_sample,
    contact_row,
    contact_velocity,
    momentum_terms,
)
from ..model.sensors import pot_correction

# Flag bits as plain ints (compiled kernels read module-level ints, not enums).
DERIVATIVE_UNAVAILABLE = int(Flag.DERIVATIVE_UNAVAILABLE)
OBSERVER_TRANSIENT = int(Flag.OBSERVER_TRANSIENT)
TIME_GAP = int(Flag.TIME_GAP)
TIME_REPEAT = int(Flag.TIME_REPEAT)
TIME_BACKWARDS = int(Flag.TIME_BACKWARDS)
TIME_JITTER = int(Flag.TIME_JITTER)
NON_FINITE_TIME = int(Flag.NON_FINITE_TIME)
OUTSIDE_POT_CALIBRATION = int(Flag.OUTSIDE_POT_CALIBRATION)
INVALIDATING = K.INVALIDATING

#: What the filters do with a usable row (:func:`run_action`).
SKIP, CONTINUE, START = 0, 1, 2
#: Force estimators of the step (``OnlineConfig.force``).
FORCE_MOMENTUM, FORCE_INVERSE_DYNAMICS = 1.0, 2.0

#: The slots of the state vector, in order.  ``t_prev``: the last finite time seen [s];
#: ``t_used``: the time of the last row the filters used [s]; ``n_run``: rows in the filters'
#: current run; ``n_obs``: rows in the observer's run; ``z_*``: the tracking filter's two
#: delay states per coordinate (``a`` = alpha, ``f`` = phi1) and output (``x``, ``v``, ``a``);
#: ``r_*``: the observer's output [N·m]; ``p_*``, ``beta_*``: the last row's momentum
#: [kg·m²/s] and ``β`` [N·m].
STATE = (
    "t_prev", "t_used", "n_run", "n_obs",
    "z_ax0", "z_ax1", "z_av0", "z_av1", "z_aa0", "z_aa1",
    "z_fx0", "z_fx1", "z_fv0", "z_fv1", "z_fa0", "z_fa1",
    "r_a", "r_f", "p_a", "p_f", "beta_a", "beta_f",
)  # fmt: skip
N_STATE = len(STATE)
S_T_PREV, S_T_USED, S_N_RUN, S_N_OBS = 0, 1, 2, 3
S_Z_ALPHA, S_Z_PHI1 = 4, 10  # first of each coordinate's six filter states
S_R, S_P, S_BETA = 16, 18, 20  # first of each pair (alpha, phi1)

#: The step's outputs, in order (spec §8's estimate columns, the rates, the flag).
COLUMNS = (
    "P_Tr_x", "P_Tr_y", "P_Tr_z", "n_SC", "n_SD", "T_A", "T_B", "T_C", "T_D",
    "F_Tr_x", "F_Tr_y", "F_Tr_z", "tau_S1", "tau_S2", "alpha", "phi1", "phi2", "phi3",
    "P_H_x", "P_H_y", "P_H_z", "P_Cn_x", "P_Cn_y", "P_Cn_z",
    "F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z",
    "alpha_dot", "phi1_dot", "P_Cn_dot_x", "P_Cn_dot_y", "P_Cn_dot_z", "flag",
)  # fmt: skip
N_OUT = len(COLUMNS)
O_F_CN, O_RATES, O_FLAG = 24, 27, 32

Float2 = tuple[float, float]
Float3 = tuple[float, float, float]


class OnlineConfig(NamedTuple):
    """Settings of the online step, derived once by :func:`uhp.estimators.online.online_config`
    (SI).

    ``dt`` sample period [s]; ``gap_tolerance`` relative tolerance of a step [-]; ``force``
    (:data:`FORCE_MOMENTUM` or :data:`FORCE_INVERSE_DYNAMICS`); the tracking filter's Tustin
    numerators ``b_x`` [-], ``b_v`` [1/s], ``b_a`` [1/s²], denominator ``a_f`` (``a_f[0] =
    1``), the steady state of its delay line per unit input ``zi_x``, ``zi_v``, ``zi_a``, its
    settling ``n_settle`` [rows]; the observer's ``obs_a = exp(-K dt)`` and ``obs_settle``
    [rows]; the forward solve's ``solve_tol`` [m] and ``max_iter``.  Counts are floats so that
    the whole tuple is one float64 vector.
    """

    dt: float
    gap_tolerance: float
    force: float
    b_x: Float3
    b_v: Float3
    b_a: Float3
    a_f: Float3
    zi_x: Float2
    zi_v: Float2
    zi_a: Float2
    n_settle: float
    obs_a: float
    obs_settle: float
    solve_tol: float
    max_iter: float


def time_flags(t, t_prev, dt, tol):
    """Flag bits of a row's time ``t`` against the previous finite time ``t_prev`` (NaN: none).

    ``NON_FINITE_TIME``; else, with ``h = t - t_prev``: ``TIME_GAP`` for ``h > (1 + tol) dt``,
    ``TIME_BACKWARDS`` for ``h < -tol dt``, ``TIME_REPEAT`` for ``|h| <= tol dt``,
    ``TIME_JITTER`` for ``tol dt < h < (1 - tol) dt``; 0 within ``tol dt`` of the period.
    """
    if not np.isfinite(t):
        return NON_FINITE_TIME
    if not np.isfinite(t_prev):
        return 0
    h = t - t_prev
    if h > (1.0 + tol) * dt:
        return TIME_GAP
    if h < -tol * dt:
        return TIME_BACKWARDS
    if h <= tol * dt:
        return TIME_REPEAT
    if h < (1.0 - tol) * dt:
        return TIME_JITTER
    return 0


def run_action(t, t_used, n_run, dt, tol):
    """What the filters do with a usable row at ``t``: :data:`START`, :data:`CONTINUE` or
    :data:`SKIP`.

    They continue when ``t`` is one period (within ``tol dt``) after ``t_used``, the last row
    they used; a longer step or a step back starts a new run; a shorter one is skipped.
    """
    if n_run == 0.0:
        return START
    h = t - t_used
    if abs(h - dt) <= tol * dt:
        return CONTINUE
    if h > dt or h < -tol * dt:
        return START
    return SKIP


def biquad(x, b0, b1, b2, a1, a2, z0, z1):
    """One sample of a 2nd-order IIR filter, transposed direct form II (``lfilter``'s).

    Returns the output and the new delay states ``(y, z0', z1')``.
    """
    y = b0 * x + z0
    return y, z1 + b1 * x - a1 * y, b2 * x - a2 * y


def track(s, i, x, start, cfg):
    """The tracking filter of one coordinate: value, rate and acceleration of ``x``.

    Its six delay states are ``s[i:i + 6]`` (``x``, ``v``, ``a`` outputs, two each); on a
    ``start`` they are first set to the filter's steady state at ``x`` (from rest).
    """
    if start:
        s[i] = cfg.zi_x[0] * x
        s[i + 1] = cfg.zi_x[1] * x
        s[i + 2] = cfg.zi_v[0] * x
        s[i + 3] = cfg.zi_v[1] * x
        s[i + 4] = cfg.zi_a[0] * x
        s[i + 5] = cfg.zi_a[1] * x
    a1, a2 = cfg.a_f[1], cfg.a_f[2]
    y, z0, z1 = biquad(x, cfg.b_x[0], cfg.b_x[1], cfg.b_x[2], a1, a2, s[i], s[i + 1])
    s[i] = z0
    s[i + 1] = z1
    v, z0, z1 = biquad(x, cfg.b_v[0], cfg.b_v[1], cfg.b_v[2], a1, a2, s[i + 2], s[i + 3])
    s[i + 2] = z0
    s[i + 3] = z1
    acc, z0, z1 = biquad(x, cfg.b_a[0], cfg.b_a[1], cfg.b_a[2], a1, a2, s[i + 4], s[i + 5])
    s[i + 4] = z0
    s[i + 5] = z1
    return y, v, acc


def observe(s, sa, ca, s1, c1, ad, fd, Fx, Fy, Fz, m, cfg):
    """One step of the generalised-momentum observer; returns ``r`` [N·m] (alpha, phi1).

    ``r_k = a r_(k-1) + (1 - a) ((p_k - p_(k-1))/dt - (β_k + β_(k-1))/2)`` with ``a =
    exp(-K dt)``, the exact discretisation of ``ṙ = K (Q_ext - r)`` for ``Q_ext`` constant
    over a step (:func:`uhp.estimators.estimate.estimate_contact_force`); ``r = 0`` on a run's first
    row.
    """
    p_a, p_f, beta_a, beta_f = momentum_terms(sa, ca, s1, c1, ad, fd, Fx, Fy, Fz, m)
    r_a = 0.0
    r_f = 0.0
    if s[S_N_OBS] > 0.0:
        dt = cfg.dt
        a = cfg.obs_a
        u_a = (p_a - s[S_P]) / dt - 0.5 * (beta_a + s[S_BETA])
        u_f = (p_f - s[S_P + 1]) / dt - 0.5 * (beta_f + s[S_BETA + 1])
        r_a = (1.0 - a) * u_a + a * s[S_R]
        r_f = (1.0 - a) * u_f + a * s[S_R + 1]
    s[S_R] = r_a
    s[S_R + 1] = r_f
    s[S_P] = p_a
    s[S_P + 1] = p_f
    s[S_BETA] = beta_a
    s[S_BETA + 1] = beta_f
    s[S_N_OBS] = s[S_N_OBS] + 1.0
    return r_a, r_f


def reset_state(s):
    """The state of an estimator that has seen nothing."""
    for i in range(N_STATE):
        s[i] = 0.0
    s[S_T_PREV] = np.nan
    s[S_T_USED] = np.nan


def motion_step(s, t, alpha, phi1, usable, cfg):
    """The filters' part of a step: ``(ad, fd, add, fdd, bits)`` for a row's angles.

    Rates are NaN (and ``DERIVATIVE_UNAVAILABLE`` set for a usable row's angles) where the
    row is skipped or the tracking filter is still settling after a (re)start.
    """
    nan = np.nan
    if not usable:
        return nan, nan, nan, nan, 0
    act = run_action(t, s[S_T_USED], s[S_N_RUN], cfg.dt, cfg.gap_tolerance)
    if act == SKIP:
        return nan, nan, nan, nan, DERIVATIVE_UNAVAILABLE
    start = act == START
    if start:
        s[S_N_RUN] = 0.0
        s[S_N_OBS] = 0.0
    _, ad, add = track(s, S_Z_ALPHA, alpha, start, cfg)
    _, fd, fdd = track(s, S_Z_PHI1, phi1, start, cfg)
    s[S_N_RUN] = s[S_N_RUN] + 1.0
    s[S_T_USED] = t
    if s[S_N_RUN] <= cfg.n_settle:
        return nan, nan, nan, nan, DERIVATIVE_UNAVAILABLE
    return ad, fd, add, fdd, 0


def pot_reading(j, n, m):
    """Spring elongation of potentiometer ``j``'s reading ``n`` [m] and its flag bit.

    For a calibrated potentiometer (``m.pot_calibrated[j]``), the map's correction
    ``n - h(n/R)`` (:func:`uhp.model.sensors.pot_correction`) and
    :data:`OUTSIDE_POT_CALIBRATION` where the finite ``x = n/R`` is outside the calibrated
    range ``[x_lo, x_hi]``; otherwise the reading itself, untouched, and no flag.
    """
    if m.pot_calibrated[j] == 0.0:
        return n, 0
    R = m.pot_R[j]
    x = n / R
    bit = 0
    if np.isfinite(x) and (x < m.pot_x_lo[j] or x > m.pot_x_hi[j]):
        bit = OUTSIDE_POT_CALIBRATION
    k = 5 * j  # (m.pot_c holds c_2..c_6 of n_SA's map, then of n_SB's)
    c2, c3, c4, c5, c6 = m.pot_c[k], m.pot_c[k + 1], m.pot_c[k + 2], m.pot_c[k + 3], m.pot_c[k + 4]
    return pot_correction(n, c2, c3, c4, c5, c6, R), bit


def online_step(s, m, cfg, t, q1, q2, nA, nB, out):
    """One sample through the chain, the filters and the force estimator; returns the flag.

    ``nA``, ``nB`` are the potentiometer readings (:func:`pot_reading` makes them elongations).
    Writes the :data:`COLUMNS` to ``out`` (NaN for what cannot be computed) and updates ``s``.
    Never fails: every bad input ends as a flag bit (module docstring).
    """
    nA, bit_A = pot_reading(0, nA, m)
    nB, bit_B = pot_reading(1, nB, m)
    (
        _, _, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, alpha, phi1, phi2, phi3,
        Hx, Hy, Hz, Cx, Cy, Cz, tau1, tau2, x, y, z, bits,
    ) = chain_fast(q1, q2, nA, nB, m, cfg.solve_tol, cfg.max_iter)  # fmt: skip
    flag = int(bits) | bit_A | bit_B | time_flags(t, s[S_T_PREV], cfg.dt, cfg.gap_tolerance)
    if np.isfinite(t):
        s[S_T_PREV] = t
    usable = (flag & INVALIDATING) == 0 and np.isfinite(t)
    ad, fd, add, fdd, more = motion_step(s, t, alpha, phi1, usable, cfg)
    flag = flag | more
    if (flag & INVALIDATING) == 0 and not np.isfinite(t):
        flag = flag | DERIVATIVE_UNAVAILABLE
    sa, ca, s1, c1 = np.sin(alpha), np.cos(alpha), np.sin(phi1), np.cos(phi1)
    Ex, Ey, Ez = np.nan, np.nan, np.nan
    if np.isfinite(ad):
        if cfg.force == FORCE_MOMENTUM:
            r_a, r_f = observe(s, sa, ca, s1, c1, ad, fd, Fx, Fy, Fz, m, cfg)
            if s[S_N_OBS] <= cfg.obs_settle:
                flag = flag | OBSERVER_TRANSIENT
            Ex, Ey, Ez = contact_row(alpha, phi1, 0.0, 0.0, 0.0, r_a, r_f, m)
        else:
            Ex, Ey, Ez = contact_force_sample(alpha, phi1, ad, fd, add, fdd, Fx, Fy, Fz, m)
    vx, vy, vz = contact_velocity(sa, ca, s1, c1, ad, fd, m)
    write_outputs(out, x, y, z, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, tau1, tau2)
    out[14] = alpha
    out[15] = phi1
    out[16] = phi2
    out[17] = phi3
    out[18] = Hx
    out[19] = Hy
    out[20] = Hz
    out[21] = Cx
    out[22] = Cy
    out[23] = Cz
    out[O_F_CN] = Ex
    out[O_F_CN + 1] = Ey
    out[O_F_CN + 2] = Ez
    out[O_RATES] = ad
    out[O_RATES + 1] = fd
    out[O_RATES + 2] = vx
    out[O_RATES + 3] = vy
    out[O_RATES + 4] = vz
    out[O_FLAG] = float(flag)
    return flag


def write_outputs(out, x, y, z, n_C, n_D, TA, TB, TC, TD, Fx, Fy, Fz, tau1, tau2):
    """The drive's part of :data:`COLUMNS` (``P_Tr`` to ``tau_S2``) into ``out[0:14]``."""
    out[0] = x
    out[1] = y
    out[2] = z
    out[3] = n_C
    out[4] = n_D
    out[5] = TA
    out[6] = TB
    out[7] = TC
    out[8] = TD
    out[9] = Fx
    out[10] = Fy
    out[11] = Fz
    out[12] = tau1
    out[13] = tau2


# ---------------------------------------------------------------------------------------------
# Compiled variants, and the NamedTuples as flat float64 vectors (Numba unboxes a NamedTuple of
# fifty fields in microseconds per call, a vector in nanoseconds)


def field_widths(value: NamedTuple) -> tuple[int, ...]:
    """Number of floats in each field of ``value`` (1 for a float, k for a k-tuple)."""
    return tuple(len(v) if isinstance(v, tuple) else 1 for v in value)


def to_vector(value: NamedTuple) -> np.ndarray:
    """``value`` (a :class:`~uhp.model.Model` or :class:`OnlineConfig`) as one float64 vector."""
    out: list[float] = []
    for v in value:
        out.extend(v if isinstance(v, tuple) else (v,))
    return np.asarray(out, dtype=np.float64)


def _from_vector(cls: type, widths: tuple[int, ...]):
    """A compiled ``f(vector) -> cls(...)``, the inverse of :func:`to_vector`."""
    args, i = [], 0
    for w in widths:
        items = [f"v[{i + k}]" for k in range(w)]
        args.append(items[0] if w == 1 else "(" + ", ".join(items) + ",)")
        i += w
    src = f"def from_vector(v):\n    return {cls.__name__}({', '.join(args)})\n"
    scope = {cls.__name__: cls}
    exec(src, scope)  # a generated constructor: one line, from the fields' widths
    return numba.njit(cache=False, error_model="numpy")(scope["from_vector"])


#: The compiled variants of the step's formulas (:func:`uhp.model.kernels.compile_variants`);
#: the kernels' formulas they call are :mod:`uhp.model.kernels`' variants.
VARIANTS = {
    pot_reading: (K.INLINE,),
    biquad: (K.INLINE,),
    track: (K.EXACT,),
    time_flags: (K.EXACT,),
    run_action: (K.EXACT,),
    observe: (K.EXACT,),
    reset_state: (K.EXACT,),
    motion_step: (K.EXACT,),
    write_outputs: (K.INLINE,),
    online_step: (K.EXACT,),
}
# (no SIMD variants: the step runs one sample at a time)
exact, inline, _ = K.compile_variants(
    VARIANTS, __name__, using=(K.exact, K.inline, K.simd, sensors.inline)
)


def _example_model() -> Model:
    from ..model.constants import model
    from ..model.params import nominal

    return model(nominal())


MODEL_WIDTHS = field_widths(_example_model())
CONFIG_WIDTHS = tuple(len(get_args(h)) or 1 for h in get_type_hints(OnlineConfig).values())
#: Compiled: the :class:`~uhp.model.Model` of a vector of :func:`to_vector` (the compiled
#: callers' way to take the model: :mod:`uhp.control.sea`, :func:`step_vectors`).
model_from_vector = _from_vector(Model, MODEL_WIDTHS)
#: Compiled: the :class:`OnlineConfig` of a vector of :func:`to_vector`.
config_from_vector = _from_vector(OnlineConfig, CONFIG_WIDTHS)


@numba.njit(cache=True, error_model="numpy")
def step_vectors(s, P, C, t, q1, q2, nA, nB, out):
    """:func:`online_step` with the model and the settings as vectors (:func:`to_vector`)."""
    return exact.online_step(s, model_from_vector(P), config_from_vector(C), t, q1, q2, nA, nB, out)


@numba.njit(cache=True, error_model="numpy")
def step_block(s, P, C, t, q1, q2, nA, nB, OUT):
    """:func:`step_vectors` over a block of samples: row ``k`` of ``OUT`` (N, N_OUT)."""
    m = model_from_vector(P)
    cfg = config_from_vector(C)
    for k in range(t.shape[0]):
        exact.online_step(s, m, cfg, t[k], q1[k], q2[k], nA[k], nB[k], OUT[k])
    return OUT


@numba.njit(cache=True, error_model="numpy")
def reset_vector(s):
    """:func:`reset_state`, compiled."""
    exact.reset_state(s)


@numba.njit(cache=True, error_model="numpy")
def pot_readings(nA, nB, m):
    """:func:`pot_reading` of every row: the elongations ``(nA, nB)`` and the flag bits.

    The batch chain's first pass (:func:`uhp.estimators.estimate.estimate_kinematics`), the same
    arithmetic as the online step's; new arrays, the readings are not written to.
    """
    N = nA.shape[0]
    outA = np.empty(N)
    outB = np.empty(N)
    bits = np.zeros(N, dtype=np.int64)
    for k in range(N):
        outA[k], bA = inline.pot_reading(0, nA[k], m)
        outB[k], bB = inline.pot_reading(1, nB[k], m)
        bits[k] = bA | bB
    return outA, outB, bits


@numba.njit(cache=True, error_model="numpy")
def time_flags_array(t, dt, tol):
    """:func:`time_flags` of every row against the last finite time before it."""
    out = np.zeros(t.shape[0], dtype=np.int64)
    t_prev = np.nan
    for k in range(t.shape[0]):
        out[k] = exact.time_flags(t[k], t_prev, dt, tol)
        if np.isfinite(t[k]):
            t_prev = t[k]
    return out


@numba.njit(cache=True, error_model="numpy")
def schedule(t, usable, dt, tol):
    """The filters' run of each row (:func:`run_action`): ``0, 1, ...``, or -1 where skipped.

    ``usable`` marks the rows the filters may take (valid estimates, finite time); a row is
    used when it continues the current run by one period, starts a new one after a longer
    step or a step back, and is skipped after a shorter one.
    """
    run = np.full(t.shape[0], -1, dtype=np.int64)
    t_used = np.nan
    n_run = 0.0
    k_run = -1
    for k in range(t.shape[0]):
        if not usable[k] or not np.isfinite(t[k]):
            continue
        act = exact.run_action(t[k], t_used, n_run, dt, tol)
        if act == SKIP:
            continue
        if act == START:
            k_run += 1
            n_run = 0.0
        n_run += 1.0
        t_used = t[k]
        run[k] = k_run
    return run
