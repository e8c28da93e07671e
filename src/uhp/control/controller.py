"""The interaction controller: feedback, law, force loop, SEA force control and safety in one
object for the twin's controller hook or a rig's loop (CONTROL.md §1).

    readings -> screen (safety) -> feedback (virtual | sensor | truth) -> law -> F_h,des
             -> closed force loop (F_h,cmd = F_h,des + K_f (F_h,des - F_h,meas)) -> cap 20 N
             -> drum set points (2 x 2 solve at the estimated P_Tr, spring guards)
             -> encoder PD + Eq 19 feedforward -> mode (hold, passive) -> torque limits

Feedback sources (CONTROL.md §1): ``virtual`` takes everything from the online estimator
(:class:`uhp.estimators.online.OnlineEstimator`, momentum observer) fed with ``q_m, n_SA, n_SB``;
``sensor`` takes the handle force from the force sensor (projected on the tangent plane) and
the rest from the same estimator; ``sensor-inclinometer`` also takes ``P_Cn`` from the
inclinometer on the bar (its 20 ms lag makes it a poor feedback: a curiosity, CONTROL.md §1);
``truth`` takes the twin's true signals (the bound; the controller then has ``wants_truth``).
The controller imports nothing of the twin: ``step`` reads a mapping of the readings of
spec §8 (and, for ``truth``, one of the true signals).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from ..estimators.online import COLUMNS, OnlineEstimator
from ..model import drive
from ..model import flags as fl
from ..model import pantograph as pg
from ..model.params import Params
from . import FEEDBACKS
from .laws import Feedback, tangential
from .safety import Mode, SafetyLayer, SafetyLimits
from .sea import N_SETPOINT, SEAGains, drum_setpoints, model_vector

__all__ = [
    "BAD_FLAGS",
    "LOG_SIGNALS",
    "OBSERVER_GAIN",
    "ForceLoop",
    "InteractionController",
    "Law",
]

FeedbackSource = Literal["virtual", "sensor", "truth", "sensor-inclinometer"]
#: The controller's internal signals, one row per period (:meth:`InteractionController.log`).
LOG_SIGNALS: tuple[str, ...] = (
    "t", "safety_mode", "bad_sample", "force_capped", "guard_clipped",
    "fb_P_Cn_x", "fb_P_Cn_y", "fb_P_Cn_z", "fb_V_Cn_x", "fb_V_Cn_y", "fb_V_Cn_z",
    "fb_F_h_x", "fb_F_h_y", "fb_F_h_z", "F_h_des_x", "F_h_des_y", "F_h_des_z",
    "F_h_cmd_x", "F_h_cmd_y", "F_h_cmd_z", "q_des_1", "q_des_2", "tau_cmd_1", "tau_cmd_2",
)  # fmt: skip

#: Estimator flags that make a sample bad for control (its estimates or rates are missing).
BAD_FLAGS = int(fl.Flag.NON_FINITE_INPUT | fl.Flag.SPRING_OVER_RANGE | fl.Flag.OUTSIDE_WORKSPACE
           | fl.Flag.NOT_CONVERGED | fl.Flag.DERIVATIVE_UNAVAILABLE)  # fmt: skip
_I = {name: i for i, name in enumerate(COLUMNS)}
_EST = {k: _I[k] for k in ("P_Tr_x", "alpha", "phi1", "alpha_dot", "phi1_dot", "P_Cn_x",
                           "P_Cn_dot_x", "F_Cn_est_x", "flag")}  # fmt: skip


@dataclass(frozen=True)
class ForceLoop:
    """The closed force loop on the measured handle force (CONTROL.md §2.1: PI with
    anti-windup), ``F_h,cmd = F_h,des + K_f e_f + K_i ∫ e_f dt`` with ``e_f`` the error
    ``F_h,des - F_h,meas`` low-passed (first order at ``cutoff``).

    Attributes
    ----------
    K_f : float
        Proportional gain [-]: 1 halves the feedforward's model error.  At 2 the loop on the
        momentum observer's estimate (which lags the SEA by its 48 Hz bandwidth and sees the
        bar's inertia) drove the drums into their torque limit (17 % of the periods saturated
        in ``guidance``).
    K_i : float
        Integral gain [1/s]: 5 removes the slow bias (gravity, pretension) at the paths' 0.2-0.4
        Hz only partly but leaves the rigid contact stable; at 30 the integral made a lightly
        damped 2 Hz mode with the rigid contact (0.5 mm peak-to-peak 3 s after the pulse at
        ``K_v = 300`` on the truth; 0.05 mm at 5).
    cutoff : float
        [Hz] of the error's filter (the force estimate's noise).
    """

    K_f: float = 1.0
    K_i: float = 5.0
    cutoff: float = 20.0


DEFAULT_SEA = SEAGains()
DEFAULT_LIMITS = SafetyLimits()
DEFAULT_FORCE_LOOP = ForceLoop()
#: [1/s] The momentum observer's gain on ``virtual`` feedback, below the estimation default
#: (:data:`uhp.estimators.estimate.MOMENTUM_GAIN`, 300 1/s): the observer's inertia term carries the
#: tracking filter's acceleration of the position noise into the force loop, which at 300 1/s
#: makes the drum torque chatter (1.35 N·m RMS in ``guidance``, seed 0); at 100 1/s (a 10 ms
#: time constant) it is halved with the same force errors (docs/control.md §4).
OBSERVER_GAIN = 100.0


class Law(Protocol):
    """An interaction law (:mod:`uhp.control.laws`)."""

    name: str

    def reset(self) -> None: ...

    def force(self, t: float, fb: Feedback) -> np.ndarray: ...


class InteractionController:
    """One interaction law on one feedback source, with SEA force control and the safety
    layer (module docstring).

    Parameters
    ----------
    p : Params
        The controller's parameter set (nominal or identified; not the twin's truth).
    law : Law
        The interaction law.
    feedback : {"virtual", "sensor", "truth", "sensor-inclinometer"}
    force_loop : ForceLoop or None
        The closed force loop; None: open loop (the SEA loop alone tracks the set point).
    sea : SEAGains
    limits : SafetyLimits
    observer_gain : float
        The online estimator's momentum-observer gain [1/s] (``virtual``'s force).
    dt : float
        Control period [s].
    """

    def __init__(
        self,
        p: Params,
        law: Law,
        *,
        feedback: FeedbackSource = "virtual",
        force_loop: ForceLoop | None = DEFAULT_FORCE_LOOP,
        sea: SEAGains = DEFAULT_SEA,
        limits: SafetyLimits = DEFAULT_LIMITS,
        observer_gain: float = OBSERVER_GAIN,
        dt: float = 1e-3,
    ) -> None:
        if feedback not in FEEDBACKS:
            raise ValueError(f"unknown feedback {feedback!r} (expected one of {FEEDBACKS})")
        self.params, self.law, self.feedback = p, law, feedback
        self.force_loop, self.sea, self.dt = force_loop, sea, float(dt)
        self.wants_truth = feedback == "truth"
        self.safety = SafetyLayer(limits, dt=dt)
        self.estimator = OnlineEstimator(p, dt=dt, gain=observer_gain)
        self._P = model_vector(p)
        self._P_E = np.array([0.0, 0.0, p.pantograph.l3])
        self._sp = np.empty(N_SETPOINT)
        self._a_rate = math.exp(-dt / sea.rate_time_constant)
        fc = 1.0 if force_loop is None else force_loop.cutoff
        self._a_force = math.exp(-2.0 * math.pi * fc * dt)
        self.reset()

    def reset(self, p: Params | None = None) -> None:
        """Start afresh (the hook calls this with the twin's robot, which is ignored: the
        controller keeps its own parameter set)."""
        self.estimator.reset()
        self.safety.reset()
        self.law.reset()
        self._q_prev = None
        self._qd = np.zeros(2)
        self._held = None  # (q_des, tau_S) of the last good period
        self._rows: list[tuple] = []
        self._e_f = np.zeros(3)  # filtered force error [N]
        self._i_f = np.zeros(3)  # its integral term [N]

    # ------------------------------------------------------------------------------------

    def _feedback(self, r: Mapping[str, float], q, truth: Mapping[str, float] | None):
        """The pose, rates and handle force (``Feedback``, P_Tr, angles, rates) and whether
        the feedback is bad."""
        if truth is not None:
            P_Tr = (truth["P_Tr_x"], truth["P_Tr_y"], truth["P_Tr_z"])
            ang = (truth["alpha"], truth["phi1"], truth["alpha_dot"], truth["phi1_dot"])
            P = np.array([truth["P_Cn_x"], truth["P_Cn_y"], truth["P_Cn_z"]])
            V = np.array([truth["P_Cn_dot_x"], truth["P_Cn_dot_y"], truth["P_Cn_dot_z"]])
            F = np.array([truth["F_Cn_x"], truth["F_Cn_y"], truth["F_Cn_z"]])
            bad = False
        else:
            o = self.estimator.step(r["t"], *q)
            i = _EST
            P_Tr = tuple(o[i["P_Tr_x"] : i["P_Tr_x"] + 3])
            ang = (o[i["alpha"]], o[i["phi1"]], o[i["alpha_dot"]], o[i["phi1_dot"]])
            P = o[i["P_Cn_x"] : i["P_Cn_x"] + 3].copy()
            V = o[i["P_Cn_dot_x"] : i["P_Cn_dot_x"] + 3].copy()
            if self.feedback == "virtual":
                F = o[i["F_Cn_est_x"] : i["F_Cn_est_x"] + 3].copy()
            else:
                F = np.array([r["F_Cn_x"], r["F_Cn_y"], r["F_Cn_z"]])
            if self.feedback == "sensor-inclinometer":  # the bar's tilt: alpha, -phi1
                P = pg.contact_from_transmission(
                    self.params, pg.P_Tr_from_angles(self.params, r["incl_y"], -r["incl_x"])
                )
            bad = bool(int(o[i["flag"]]) & BAD_FLAGS) or not math.isfinite(float(F @ F))
        d = P - self._P_E
        r = math.sqrt(float(d @ d))
        e = d / r if math.isfinite(r) and r > 0.0 else np.array([0.0, 0.0, 1.0])
        fb = Feedback(P, V, -tangential(F, e), e)
        return fb, P_Tr, ang, bad

    def _drum_rate(self, q) -> np.ndarray:
        qa = np.array(q[:2])
        if self._q_prev is not None:
            a = self._a_rate
            self._qd = a * self._qd + (1.0 - a) * (qa - self._q_prev) / self.dt
        self._q_prev = qa
        return self._qd

    def _close_loop(self, F_des: np.ndarray, F_meas: np.ndarray) -> np.ndarray:
        """The PI force loop with anti-windup (the integral stops growing past the cap)."""
        loop = self.force_loop
        if loop is None:
            return F_des
        a = self._a_force
        self._e_f = a * self._e_f + (1.0 - a) * (F_des - F_meas)
        i_new = self._i_f + loop.K_i * self.dt * self._e_f
        if float(i_new @ i_new) <= self.safety.limits.force_max**2:
            self._i_f = i_new
        return F_des + loop.K_f * self._e_f + self._i_f

    def _law_torque(self, t: float, fb: Feedback, P_Tr, ang, q, qd):
        """The set points and the torque of the law (F_des, F_cmd, capped, q_des, tau)."""
        F_des = self.law.force(t, fb)
        F_cmd, capped = self.safety.cap_force(self._close_loop(F_des, fb.F_h))
        sp = self._sp
        drum_setpoints(self._P, *P_Tr, *ang, *F_cmd, sp)
        q_des, qd_des = sp[0:2].copy(), sp[2:4]
        g = self.sea
        if g.coulomb_feedforward:
            tau = sp[4:6] + drive.motor_friction(self.params, qd_des)
        else:
            tau = sp[4:6] + drive.motor_values(self.params, "B_m") * qd_des
        tau = tau + g.Kp * (q_des - np.array(q[:2])) + g.Kd * (qd_des - qd)
        self._held = (q_des, sp[4:6].copy())
        return F_des, F_cmd, capped, bool(sp[6]), q_des, tau

    def _hold_torque(self, q, qd) -> np.ndarray:
        """HOLD: the last good drum-angle set point on the encoder (the last torque if the
        encoder itself is at fault)."""
        if self._held is None or self.safety.latched:
            return self.safety.last_torque
        q_des, tau_S = self._held
        return tau_S + self.sea.Kp * (q_des - np.array(q[:2])) - self.sea.Kd * qd

    def step(
        self, t: float, readings: Mapping[str, float], truth: Mapping[str, float] | None = None
    ) -> tuple[float, float]:
        """One control period: the readings of spec §8 at ``t`` [s] (and the true signals
        for ``truth`` feedback) to the two drum torques [N·m]."""
        r = readings
        q, bad_reading = self.safety.screen(r["q_m1"], r["q_m2"], r["n_SA"], r["n_SB"])
        fb, P_Tr, ang, bad_fb = self._feedback(r, q, truth if self.wants_truth else None)
        qd = self._drum_rate(q)
        bad = bad_reading or bad_fb
        mode = self.safety.update(t, bad)
        nan3 = np.full(3, np.nan)
        F_des, F_cmd, capped, clipped, q_des = nan3, nan3, False, False, np.full(2, np.nan)
        if mode in (Mode.ACTIVE, Mode.RAMP_IN) and not bad:
            if mode is Mode.RAMP_IN and self.safety.blend(t) == 0.0:
                self.law.reset()
                self._e_f[:], self._i_f[:] = 0.0, 0.0
            F_des, F_cmd, capped, clipped, q_des, tau = self._law_torque(t, fb, P_Tr, ang, q, qd)
            w = self.safety.blend(t)
            tau = w * tau + (1.0 - w) * self.safety.passive_torque(t)
        elif mode is Mode.HOLD:
            tau = self._hold_torque(q, qd)
        else:
            tau = self.safety.passive_torque(t)
        tau = self.safety.limit_torque(tau)
        self._rows.append(np.concatenate(((t, int(mode), bad, capped, clipped), fb.P_Cn, fb.V_Cn,
                                          fb.F_h, F_des, F_cmd, q_des, tau)))  # fmt: skip
        return float(tau[0]), float(tau[1])

    def log(self) -> dict[str, np.ndarray]:
        """The internal signals of every period so far (:data:`LOG_SIGNALS`), as arrays."""
        A = np.array(self._rows, dtype=float).reshape(-1, len(LOG_SIGNALS))
        return {name: A[:, i] for i, name in enumerate(LOG_SIGNALS)}
