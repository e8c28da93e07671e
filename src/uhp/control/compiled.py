"""The impedance controller on ``virtual`` feedback, compiled: the twin's jitclass protocol.

:class:`InteractionController` with an :class:`~uhp.control.laws.Impedance` law, ``virtual``
feedback, the PI force loop and the whole safety layer, as a Numba ``jitclass`` that the twin
steps inside its compiled loop (``reset(m)``, ``step(t, readings)`` with the readings a float64
row in spec §8 order): what a fast closed loop (``benchmarks/control.py``, Monte Carlo over
users) needs.  It is a port of the Python objects, step for step (the online estimator's and
the set points' kernels are the same compiled functions); ``tests/test_control.py`` checks that
it gives the Python controller's torques.  Build it with :func:`compiled_impedance`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.experimental import jitclass

from .. import _jit_cache  # noqa: F401 (keys Numba's cache on this module's imports
from ..estimators import online_kernels as OK
from ..estimators.online import OnlineEstimator
from ..model.params import Params
from .controller import (
    BAD_FLAGS,
    DEFAULT_FORCE_LOOP,
    DEFAULT_LIMITS,
    DEFAULT_SEA,
    OBSERVER_GAIN,
    ForceLoop,
)
from .laws import Impedance
from .safety import Mode, SafetyLimits
from .sea import N_SETPOINT, SEAGains, drum_setpoints, model_vector

__all__ = ["READING_COLUMNS", "compiled_impedance"]

#: spec §8's input columns, the order of a reading row (the twin's ``LOG_COLUMNS``).
READING_COLUMNS = ("t", "q_m1", "q_m2", "n_SA", "n_SB", "tau_m1", "tau_m2", "incl_x",
                   "incl_y", "F_Cn_x", "F_Cn_y", "F_Cn_z")  # fmt: skip
_ACTIVE, _HOLD = int(Mode.ACTIVE), int(Mode.HOLD)
_PASSIVE, _RAMP = int(Mode.PASSIVE), int(Mode.RAMP_IN)

_f8, _i8, _b1 = numba.float64, numba.int64, numba.boolean
_SPEC = [
    ("P", _f8[:]), ("C", _f8[:]), ("s", _f8[:]), ("o", _f8[:]), ("sp", _f8[:]),
    ("ref_P", _f8[:, :]), ("ref_V", _f8[:, :]), ("ref_t0", _f8), ("ref_dt", _f8),
    ("g", _f8[:]), ("lim", _f8[:]), ("motor", _f8[:, :]), ("P_E", _f8[:]),
    ("e_f", _f8[:]), ("i_f", _f8[:]), ("q_prev", _f8[:]), ("qd", _f8[:]), ("has_prev", _b1),
    ("mode", _i8), ("since", _f8), ("good_since", _f8), ("latched", _b1), ("last", _f8[:]),
    ("has_last", _b1), ("stuck", _i8[:]), ("stuck_q", _f8[:]), ("freeze", _f8[:]),
    ("tau_prev", _f8[:]), ("sq", _f8[:, :]), ("sq_sum", _f8[:]), ("k", _i8),
    ("held_q", _f8[:]), ("held_tau", _f8[:]), ("has_held", _b1),
]  # fmt: skip


@jitclass(_SPEC)
class _CompiledImpedance:
    def __init__(self, P, C, ref_P, ref_V, ref_t0, ref_dt, g, lim, motor, P_E, window):
        self.P, self.C, self.ref_P, self.ref_V = P, C, ref_P, ref_V
        self.ref_t0, self.ref_dt, self.g, self.lim, self.motor, self.P_E = (
            ref_t0, ref_dt, g, lim, motor, P_E)  # fmt: skip
        self.s = np.empty(OK.N_STATE)
        self.o = np.empty(OK.N_OUT)
        self.sp = np.empty(N_SETPOINT)
        self.sq = np.zeros((window, 2))
        self.e_f, self.i_f = np.zeros(3), np.zeros(3)
        self.q_prev, self.qd, self.last = np.zeros(2), np.zeros(2), np.zeros(4)
        self.stuck, self.stuck_q = np.zeros(2, np.int64), np.zeros(2)
        self.freeze, self.tau_prev, self.sq_sum = np.zeros(2), np.zeros(2), np.zeros(2)
        self.held_q, self.held_tau = np.zeros(2), np.zeros(2)
        self.reset_state()

    def reset_state(self):
        OK.reset_vector(self.s)
        self.e_f[:], self.i_f[:], self.qd[:], self.sq[:], self.sq_sum[:] = 0.0, 0.0, 0.0, 0.0, 0.0
        self.stuck[:], self.tau_prev[:], self.freeze[:] = 0, 0.0, 0.0
        self.has_prev, self.has_last, self.has_held, self.latched = False, False, False, False
        self.mode, self.since, self.good_since, self.k = _PASSIVE, -np.inf, np.nan, 0

    def reset(self, m):
        self.reset_state()

    def screen(self, r):
        """SafetyLayer.screen on the row ``r``: fills ``self.last``; returns bad."""
        lim = self.lim  # force_max, tau_peak, tau_rms, tau_rate, hold, ramp_out, good_time,
        # ramp_in, pot_range, encoder_jump, stuck_time, stuck_drum_motion, dt
        q1, q2, nA, nB = r[1], r[2], r[3], r[4]
        finite = np.isfinite(q1) and np.isfinite(q2) and np.isfinite(nA) and np.isfinite(nB)
        in_range = finite and abs(nA) <= lim[8] and abs(nB) <= lim[8]
        if self.has_last and finite:
            if abs(q1 - self.last[0]) > lim[9] or abs(q2 - self.last[1]) > lim[9]:
                self.latched = True
        stuck = False
        if self.has_last and in_range:
            for i in range(2):
                n, q = (nA, q1) if i == 0 else (nB, q2)
                if n == self.last[2 + i]:
                    self.stuck[i] += 1
                else:
                    self.stuck[i], self.stuck_q[i] = 0, q
                moved = abs(q - self.stuck_q[i]) >= lim[11]
                stuck = stuck or (self.stuck[i] * lim[12] >= lim[10] and moved)
        if not in_range:
            if not self.has_last:
                self.last[:] = 0.0
            return True, self.last[0], self.last[1], self.last[2], self.last[3]
        if not self.latched:
            self.last[0], self.last[1], self.last[2], self.last[3] = q1, q2, nA, nB
            self.has_last = True
        return stuck or self.latched, q1, q2, nA, nB

    def update(self, t, bad):
        lim = self.lim
        if bad:
            self.good_since = np.nan
        elif np.isnan(self.good_since):
            self.good_since = t
        if self.mode == _ACTIVE and bad:
            self.mode, self.since = _HOLD, t
        elif self.mode == _HOLD:
            if not bad:
                self.mode, self.since = _ACTIVE, t
            elif t - self.since >= lim[4] - 1e-9:
                self.freeze[:] = self.tau_prev
                self.mode, self.since = _PASSIVE, t
        elif self.mode == _PASSIVE:
            good = not np.isnan(self.good_since) and t - self.good_since >= lim[6]
            if good and not self.latched:
                self.mode, self.since = _RAMP, t
        elif self.mode == _RAMP:
            if bad:
                self.freeze[:] = self.tau_prev
                self.mode, self.since = _PASSIVE, t
            elif t - self.since >= lim[7]:
                self.mode, self.since = _ACTIVE, t

    def blend(self, t):
        if self.mode == _RAMP:
            return min(max((t - self.since) / self.lim[7], 0.0), 1.0)
        return 1.0 if self.mode == _ACTIVE else 0.0

    def passive(self, t, j):
        return max(1.0 - (t - self.since) / self.lim[5], 0.0) * self.freeze[j]

    def limit(self, t1, t2):
        lim = self.lim
        step = lim[3] * lim[12]
        i = self.k % self.sq.shape[0]
        for j in range(2):
            v = t1 if j == 0 else t2
            if not np.isfinite(v):
                v = self.tau_prev[j]
            v = min(max(v, self.tau_prev[j] - step), self.tau_prev[j] + step)
            rms = math.sqrt(max(self.sq_sum[j], 0.0) / self.sq.shape[0])
            cap = lim[2] if rms > lim[2] else lim[1]
            v = min(max(v, -cap), cap)
            self.sq_sum[j] += v * v - self.sq[i, j]
            self.sq[i, j] = v * v
            self.tau_prev[j] = v
        self.k += 1
        return self.tau_prev[0], self.tau_prev[1]

    def law_torque(self, t, q1, q2, fb_F, P, V, e):
        g, o = self.g, self.o  # g: K_v, B_v, K_f, K_i, a_f, Kp, Kd, coulomb, a_rate
        k = min(max(round((t - self.ref_t0) / self.ref_dt), 0), self.ref_P.shape[0] - 1)
        F_cmd = np.empty(3)
        F_des = np.empty(3)
        for j in range(3):
            F_des[j] = g[0] * (self.ref_P[k, j] - P[j]) + g[1] * (self.ref_V[k, j] - V[j])
        d = F_des[0] * e[0] + F_des[1] * e[1] + F_des[2] * e[2]
        i2 = 0.0
        for j in range(3):
            F_des[j] -= d * e[j]
            self.e_f[j] = g[4] * self.e_f[j] + (1.0 - g[4]) * (F_des[j] - fb_F[j])
            i2 += (self.i_f[j] + g[3] * self.lim[12] * self.e_f[j]) ** 2
        for j in range(3):
            if i2 <= self.lim[0] ** 2:
                self.i_f[j] += g[3] * self.lim[12] * self.e_f[j]
            F_cmd[j] = F_des[j] + g[2] * self.e_f[j] + self.i_f[j]
        f = math.sqrt(F_cmd[0] ** 2 + F_cmd[1] ** 2 + F_cmd[2] ** 2)
        if f > self.lim[0]:
            F_cmd *= self.lim[0] / f
        sp = self.sp
        drum_setpoints(self.P, o[0], o[1], o[2], o[14], o[15], o[27], o[28],
                       F_cmd[0], F_cmd[1], F_cmd[2], sp)  # fmt: skip
        mo = self.motor  # per drum: B_m, F_c, c_f
        q = (q1, q2)
        tau = np.empty(2)
        for j in range(2):
            fr = mo[j, 0] * sp[2 + j] + (mo[j, 1] * np.tanh(mo[j, 2] * sp[2 + j]) if g[7] else 0.0)
            tau[j] = sp[4 + j] + fr + g[5] * (sp[j] - q[j]) + g[6] * (sp[2 + j] - self.qd[j])
            self.held_q[j], self.held_tau[j] = sp[j], sp[4 + j]
        self.has_held = True
        return tau[0], tau[1]

    def step(self, t, r):
        bad_r, q1, q2, nA, nB = self.screen(r)
        o = self.o
        OK.step_vectors(self.s, self.P, self.C, r[0], q1, q2, nA, nB, o)
        P, V, Fc = o[21:24], o[29:32], o[24:27]
        bad = bad_r or (int(o[32]) & BAD_FLAGS) != 0 or not np.isfinite(Fc[0] + Fc[1] + Fc[2])
        d = P - self.P_E
        rn = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        e = d / rn if np.isfinite(rn) and rn > 0.0 else np.array([0.0, 0.0, 1.0])
        dF = Fc[0] * e[0] + Fc[1] * e[1] + Fc[2] * e[2]
        fb_F = -(Fc - dF * e)
        if self.has_prev:
            a = self.g[8]
            self.qd[0] = a * self.qd[0] + (1.0 - a) * (q1 - self.q_prev[0]) / self.lim[12]
            self.qd[1] = a * self.qd[1] + (1.0 - a) * (q2 - self.q_prev[1]) / self.lim[12]
        self.q_prev[0], self.q_prev[1], self.has_prev = q1, q2, True
        self.update(t, bad)
        if (self.mode == _ACTIVE or self.mode == _RAMP) and not bad:
            if self.mode == _RAMP and self.blend(t) == 0.0:
                self.e_f[:], self.i_f[:] = 0.0, 0.0
            t1, t2 = self.law_torque(t, q1, q2, fb_F, P, V, e)
            w = self.blend(t)
            t1 = w * t1 + (1.0 - w) * self.passive(t, 0)
            t2 = w * t2 + (1.0 - w) * self.passive(t, 1)
        elif self.mode == _HOLD:
            if not self.has_held or self.latched:
                t1, t2 = self.tau_prev[0], self.tau_prev[1]
            else:
                gk = self.g
                t1 = self.held_tau[0] + gk[5] * (self.held_q[0] - q1) - gk[6] * self.qd[0]
                t2 = self.held_tau[1] + gk[5] * (self.held_q[1] - q2) - gk[6] * self.qd[1]
        else:
            t1, t2 = self.passive(t, 0), self.passive(t, 1)
        return self.limit(t1, t2)


def compiled_impedance(
    p: Params,
    law: Impedance,
    *,
    force_loop: ForceLoop = DEFAULT_FORCE_LOOP,
    sea: SEAGains = DEFAULT_SEA,
    limits: SafetyLimits = DEFAULT_LIMITS,
    observer_gain: float = OBSERVER_GAIN,
    dt: float = 1e-3,
):
    """A compiled impedance controller on ``virtual`` feedback (module docstring), with the
    same settings as :class:`~uhp.control.controller.InteractionController`."""
    est = OnlineEstimator(p, dt=dt, gain=observer_gain)
    ref = law.reference
    a_f = math.exp(-2.0 * math.pi * force_loop.cutoff * dt)
    a_r = math.exp(-dt / sea.rate_time_constant)
    g = np.array([law.K_v, law.B_v, force_loop.K_f, force_loop.K_i, a_f, sea.Kp, sea.Kd,
                  float(sea.coulomb_feedforward), a_r])  # fmt: skip
    L = limits
    lim = np.array([L.force_max, L.tau_peak, L.tau_rms, L.tau_rate, L.hold, L.ramp_out,
                    L.good_time, L.ramp_in, L.pot_range, L.encoder_jump, L.stuck_time,
                    L.stuck_drum_motion, dt])  # fmt: skip
    mo = np.array([[m.B_m, m.F_c, m.c_f] for m in p.motors])
    return _CompiledImpedance(
        model_vector(p), OK.to_vector(est.config), np.ascontiguousarray(ref.P, dtype=float),
        np.ascontiguousarray(ref.V, dtype=float), float(ref.t0), float(ref.dt), g, lim,
        mo, np.array([0.0, 0.0, p.pantograph.l3]),
        max(round(L.rms_window / dt), 1),
    )  # fmt: skip
