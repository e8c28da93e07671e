"""Interaction control (uhp.control, uhp.experiments.exercises): the set point solve against the
model, the laws on the twin against physics, and the safety layer under the faults of CONTROL.md
§3."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import uhp
from conftest import (
    NOMINAL,
    STABILITY_SEEDS,
    assert_error_line,
    assert_stability_bracket,
    on_sphere,
    run_cli,
    workspace_xy,
)
from uhp.control import (
    ForceLoop,
    Impedance,
    InteractionController,
    Mode,
    SafetyLayer,
    SafetyLimits,
    Transparency,
    drum_setpoints,
    model_vector,
)
from uhp.control.sea import GUARD_STROKE_MARGIN, GUARD_TENSION_MIN, N_SETPOINT
from uhp.experiments import exercises as ex
from uhp.model import drive
from uhp.model import dynamics as dy
from uhp.model import pantograph as pg
from uhp.twin.truth import truth_params
from uhp.twin.users import leading_user, passive_user

ROBOT = truth_params(NOMINAL, 0)
P_VEC = model_vector(NOMINAL)


def _pose(rho: float, theta: float):
    P = on_sphere(NOMINAL, workspace_xy(rho, theta))
    alpha, phi1 = pg.plane_angles(NOMINAL, P)
    return P, float(alpha), float(phi1)


# ---------------------------------------------------------------------------------------------
# the set point solve


@given(st.floats(0.0, 0.8), st.floats(0.0, 2 * np.pi), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_setpoints_give_the_generalised_force(rho, theta, fx, fy):
    """At ``q_des`` the drive's gradient-form force satisfies ``J_Trᵀ F_Tr = G - c J_Trᵀ F_h``
    (checked with the model modules, not the kernels), unless the guard clipped."""
    P, a, f = _pose(rho, theta)
    F = np.array([fx, fy, 0.0])
    out = np.empty(N_SETPOINT)
    drum_setpoints(P_VEC, *P, a, f, 0.0, 0.0, *F, out)
    if out[6]:
        return
    st_ = drive.drive_state(NOMINAL, P, out[:2], form="gradient")
    J = pg.J_Tr(NOMINAL, a, f)
    want = dy.gravity(NOMINAL, np.array([a, f])) - NOMINAL.c * J.T @ F
    np.testing.assert_allclose(J.T @ st_.F_Tr, want, atol=1e-9)  # a linear solve: rounding
    np.testing.assert_allclose(out[4:6], st_.tau_S, atol=1e-12)


def test_setpoint_rate_keeps_the_stretch():
    """``q̇_des`` moves the drums with the Pantograph so that the stiffness-weighted stretch
    rate of each drum's two springs is zero (finite difference over 1 µs)."""
    P, a, f = _pose(0.5, 1.0)
    ad, fd, h = 0.3, -0.2, 1e-6
    out = np.empty(N_SETPOINT)
    drum_setpoints(P_VEC, *P, a, f, ad, fd, 0.0, 0.0, 0.0, out)
    P2 = pg.P_Tr_from_angles(NOMINAL, a + ad * h, f + fd * h)
    q = np.array([0.3, -0.4])
    dn = (drive.spring_elongations(NOMINAL, P2, q + h * out[2:4])
          - drive.spring_elongations(NOMINAL, P, q)) / h  # fmt: skip
    k = np.asarray(NOMINAL.drive.k_S)
    s = np.array([1.0, 1.0, -1.0, -1.0])  # motor signs of A, B, C, D
    for cables in ((0, 2), (1, 3)):
        i = list(cables)
        assert abs(np.sum(k[i] * s[i] * dn[i])) < 1e-6 * np.sum(k[i] * np.abs(dn[i]) + 1.0)


def test_spring_guard_keeps_stroke_and_tension():
    """A force far beyond the drive's range is clipped to the guard's limits."""
    P, a, f = _pose(0.6, 0.3)
    out = np.empty(N_SETPOINT)
    drum_setpoints(P_VEC, *P, a, f, 0.0, 0.0, 400.0, -300.0, 0.0, out)
    assert out[6] == 1.0
    n = drive.spring_elongations(NOMINAL, P, out[:2])
    T, _ = drive.tensions(NOMINAL, n)
    assert np.all(np.abs(n) <= NOMINAL.drive.n_max - GUARD_STROKE_MARGIN + 1e-12)
    assert np.all(T >= GUARD_TENSION_MIN - 1e-9)


def test_control_does_not_import_the_twin():
    """The same controller runs on a rig: nothing in uhp.control imports uhp.twin."""
    for path in Path(uhp.__file__).parent.joinpath("control").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [(node.module or "")]
            assert not any("twin" in n for n in names), (path.name, names)


def _feedback_at(P, V=(0.0, 0.0, 0.0), F_h=(0.0, 0.0, 0.0)):
    from uhp.control import Feedback, tangential

    P = np.asarray(P, float)
    e = (P - [0.0, 0.0, NOMINAL.pantograph.l3]) / np.linalg.norm(P - [0, 0, NOMINAL.pantograph.l3])
    return Feedback(P, np.asarray(V, float), tangential(np.asarray(F_h, float), e), e)


@pytest.mark.parametrize("feedback, want", [("virtual", 0.0), ("sensor", -3.0),
                                             ("sensor-inclinometer", -3.0)])  # fmt: skip
def test_feedback_takes_the_force_from_its_source(feedback, want):
    """At rest with a force sensor reading 3 N along x (the handle static, so the estimator
    sees no force): `sensor` feeds back the sensor's F_h = -F_Cn, `virtual` the estimate's."""
    ctrl = InteractionController(NOMINAL, Transparency(), feedback=feedback)
    ctrl.reset()
    r = dict(q_m1=0.0, q_m2=0.0, n_SA=0.0, n_SB=0.0, incl_x=0.0, incl_y=0.0, F_Cn_x=3.0,
             F_Cn_y=0.0, F_Cn_z=0.0, tau_m1=0.0, tau_m2=0.0)  # fmt: skip
    for k in range(300):
        ctrl.step(k * 1e-3, dict(r, t=k * 1e-3))
    assert ctrl.log()["fb_F_h_x"][-1] == pytest.approx(want, abs=1e-6)  # exact inputs


def test_assist_is_zero_in_the_tunnel_and_pulls_outside():
    from uhp.control import AssistAsNeeded

    n, t0 = ex._grid(2.0, 1.0)
    ref = ex.path_reference(NOMINAL, n, t0)
    law = AssistAsNeeded(ref)
    k = ref.index(1.0)
    inside = _feedback_at(ref.P[k] + [0.005, 0.0, 0.0])
    assert np.all(law.force(1.0, inside) == 0.0)
    off = np.array([0.03, 0.0, 0.0])
    out = law.force(1.0, _feedback_at(ref.P[k] + off))
    # |F| = K_v (d - r) with d at most |off| (a nearer path point may exist), towards the path
    assert 0.0 < np.linalg.norm(out) <= 300.0 * (0.03 - 0.010) + 1e-9
    assert out @ off < 0.0


def test_admittance_reaches_the_damping_speed():
    """A constant tangential push ``F`` drives the virtual mass to ``F / B_v`` with the time
    constant ``M_v / B_v`` (0.1 s): after 1 s the speed is within 1e-4 of it."""
    from uhp.control import Admittance

    P_E = np.array([0.0, 0.0, NOMINAL.pantograph.l3])
    law = Admittance(P_E, NOMINAL.L_C)
    law.reset()
    rest = P_E + [0.0, 0.0, NOMINAL.L_C]
    for i in range(1000):
        law.force(i * 1e-3, _feedback_at(rest, F_h=(-2.0, 0.0, 0.0)))  # the user pushes +x, 2 N
    assert abs(law._v[0] - 2.0 / law.B_v) < 1e-4


# ---------------------------------------------------------------------------------------------
# the laws on the twin


class DoNothing:
    """Zero drum torque: the drums are free."""

    def reset(self, p):
        pass

    def step(self, t, r):
        return 0.0, 0.0


def _guidance_error(ctrl, duration=3.0, preroll=1.0):
    n, t0 = ex._grid(duration, preroll)
    ref = ex.path_reference(NOMINAL, n, t0)
    if ctrl is None:
        ctrl = DoNothing()
    else:
        ctrl = InteractionController(NOMINAL, Impedance(ref), feedback=ctrl)
    res = ex.simulate(
        ROBOT.params, np.zeros(8), n, controller=ctrl, user=passive_user(ROBOT.params).arm,
        user_signals=passive_user(ROBOT.params).signals, t0=t0,
    )  # fmt: skip
    P = ex._true(res, "P_Cn")
    k = res.t >= 0
    return 1e3 * np.mean(np.linalg.norm((ref.P - P)[k], axis=1)), res


@pytest.mark.parametrize("feedback", ["virtual", "sensor"])
def test_guidance_carries_the_passive_user(feedback):
    """Impedance guidance carries the relaxed arm along the 90 mm path: its lag is what the
    arm's 50 N/m pulls against the 300 N/m (about 90 · 50/300 = 15 mm), far below a
    do-nothing controller's, which leaves the handle at rest (about 90 mm off)."""
    err, res = _guidance_error(feedback)
    err0, _ = _guidance_error(None)
    assert err0 > 60.0
    assert err < 20.0
    assert not np.any(res.true("slack"))


def _transparency(force_loop, duration=4.0, preroll=1.0):
    n, t0 = ex._grid(duration, preroll)
    ctrl = InteractionController(NOMINAL, Transparency(), feedback="truth", force_loop=force_loop)
    res, _ = ex.simulate_control(ROBOT, ctrl, leading_user(ROBOT.params, 0, preroll=preroll), n,
                                 t0=t0)  # fmt: skip
    k = res.t >= 0
    rms = lambda v: float(np.sqrt(np.mean(np.sum(v[k] ** 2, 1))))  # noqa: E731
    return rms(ex._felt(res, ROBOT)), rms(ex.feedforward_error(NOMINAL, ROBOT, res)), res, k


def test_transparency_residual_is_the_feedforward_error():
    """Open loop, the felt force is the feedforward's model error (inertia, gravity and
    drive model errors from the truth; :func:`uhp.experiments.exercises.feedforward_error`) to
    within what the SEA's tracking leaves (0.15 N: the drum loop's 23 Hz against the tremor's 8-12
    Hz); a proportional loop of gain 1 on the true force halves it (within 10 % and that 0.05 N),
    and the default PI loop does at least as well."""
    felt0, _err0, res, k = _transparency(None)
    assert felt0 > 0.2  # there is a residual to remove (the bar's inertia alone)
    resid = ex._felt(res, ROBOT) - ex.feedforward_error(NOMINAL, ROBOT, res)
    assert float(np.sqrt(np.mean(np.sum(resid[k] ** 2, 1)))) < 0.15
    felt1, err1, *_ = _transparency(ForceLoop(K_f=1.0, K_i=0.0))
    assert felt1 <= 1.1 * err1 / 2.0 + 0.05
    felt_pi, err_pi, *_ = _transparency(ForceLoop())
    assert felt_pi <= err_pi / 2.0
    assert felt_pi < 0.3  # N: the bound, for this robot and user


# ---------------------------------------------------------------------------------------------
# the safety layer


def test_torque_limits():
    """Non-finite becomes the last torque; the rate limit and peak hold; a torque held above
    the continuous rating for a second is capped at it."""
    lim = SafetyLimits()
    s = SafetyLayer(lim)
    out = [s.limit_torque(np.array([10.0, -10.0])) for _ in range(1500)]
    assert np.allclose(out[0], [1.0, -1.0])  # 1 N m per period
    assert np.allclose(out[10], [4.0, -4.0])
    assert np.allclose(out[-1], [lim.tau_rms, -lim.tau_rms])
    assert np.all(np.isfinite(s.limit_torque(np.array([np.nan, np.inf]))))


#: The feedbacks the fault tests run on (truth seed 0, the nominal set; docs/control.md §2).
FAULT_FEEDBACKS = ("virtual", "sensor")
#: The injections: (kind, Fault keywords, detection time [s]) of the runs the tests share.
_FAULTS = {
    "nan-pot-1": ("nan-pot", {}, None),
    "nan-pot-30ms": ("nan-pot", {"duration": 0.030}, 0.0),
    "stuck-pot": ("stuck-pot", {"duration": 0.5}, 0.050),
    "encoder-jump": ("encoder-jump", {}, 0.0),
    "push-60N": ("push-60N", {}, None),
}


@pytest.fixture(scope="module")
def fault_runs():
    """Each injection of :data:`_FAULTS` on each feedback of :data:`FAULT_FEEDBACKS`, run once:
    ``{(name, feedback): (metrics, log)}``."""
    out = {}
    for fb in FAULT_FEEDBACKS:
        for name, (kind, kw, _) in _FAULTS.items():
            fault = ex.Fault(kind, **kw)
            res, log = ex.run_fault(NOMINAL, ROBOT, fb, fault)
            out[name, fb] = dict((m, v) for m, v, _ in ex.fault_metrics(res, log, fault)), log
    return out


def _no_harm(m):
    assert m["slack_cable"] == 0.0 and m["non_finite_torque"] == 0.0


@pytest.mark.parametrize("feedback", FAULT_FEEDBACKS)
def test_single_nan_is_held_over(fault_runs, feedback):
    m, _log = fault_runs["nan-pot-1", feedback]
    assert math.isnan(m["time_to_passive"])
    assert m["max_commanded_force"] < 20.0
    _no_harm(m)


@pytest.mark.parametrize("feedback", FAULT_FEEDBACKS)
@pytest.mark.parametrize("name", ["nan-pot-30ms", "stuck-pot", "encoder-jump"])
def test_faults_end_passive_in_time(fault_runs, name, feedback):
    """A fault that outlasts the 20 ms hold ends in passive mode after the detection time and
    the hold (within two periods of sampling), and the torque reaches zero at most the 80 ms
    ramp (and two periods) after that, inside the spec's 100 ms."""
    m, _log = fault_runs[name, feedback]
    lim, detect = SafetyLimits(), _FAULTS[name][2]
    assert abs(m["time_to_passive"] - (detect + lim.hold)) <= 2e-3
    assert m["time_to_zero_torque"] - m["time_to_passive"] <= lim.ramp_out + 2e-3
    _no_harm(m)


@pytest.mark.parametrize("feedback", FAULT_FEEDBACKS)
def test_push_is_capped_without_a_trip(fault_runs, feedback):
    """The 60 N push: the commanded force reaches the 20 N cap and no further; no trip."""
    m, log = fault_runs["push-60N", feedback]
    assert 19.9 <= m["max_commanded_force"] <= 20.0 + 1e-9
    assert math.isnan(m["time_to_passive"])
    assert not np.any(log["ctrl_safety_mode"].to_numpy()[log["t"].to_numpy() >= 0] == Mode.PASSIVE)
    _no_harm(m)


@pytest.mark.slow
def test_stiffness_sweep_finds_the_instability():
    """A too-stiff K_v on the rigid contact goes unstable (or saturates); a soft one decays;
    the linearised loop (uhp.control.linear) says the same at both points, and its limit is
    above the twin's (the twin's pulse response saturates the drum torque first: the SEA needs
    0.04 rad of drum per newton at the handle, 8 N m per newton through K_p)."""
    from uhp.control.linear import closed_loop_map, linear_stability_limit, spectral_radius

    assert ex.pulse_response(NOMINAL, ROBOT, "truth", 300.0)[0]
    assert not ex.pulse_response(NOMINAL, ROBOT, "truth", 3300.0)[0]
    assert spectral_radius(closed_loop_map(NOMINAL, 300.0, "truth")) < 1.0
    assert spectral_radius(closed_loop_map(NOMINAL, 3300.0, "truth")) > 1.0
    K_lin, censored = linear_stability_limit(NOMINAL, "virtual")
    assert not censored and K_lin < linear_stability_limit(NOMINAL, "truth")[0]


@pytest.mark.slow
@pytest.mark.parametrize("feedback", ["virtual", "truth"])
def test_linearised_limit_is_the_twins_small_signal_limit(feedback, monkeypatch):
    """With the torque and force limits out of the way (the sweep's limits are set by the
    drum torque's saturation, docs/control.md), the twin's pulse response decays at 0.9 of the
    linearised loop's K_v limit and grows at 1.1 of it (or grows until the safety layer's
    screen trips it: a spring beyond its range): the two agree within 10 %."""
    import functools

    from uhp.control.linear import linear_stability_limit

    K_lin, censored = linear_stability_limit(NOMINAL, feedback, K_range=(50.0, 10000.0))
    assert not censored
    big = SafetyLimits(force_max=1e4, tau_peak=1e4, tau_rms=1e4, tau_rate=1e9)
    monkeypatch.setattr(ex, "InteractionController",
                        functools.partial(InteractionController, limits=big))  # fmt: skip
    monkeypatch.setattr(ex, "simulate", functools.partial(ex.simulate, tau_peak=1e4))
    robot = truth_params(NOMINAL, None)
    for factor, grows in ((0.9, False), (1.1, True)):
        _, _, _, tripped, log = ex.pulse_response(NOMINAL, robot, feedback, factor * K_lin)
        x, t = log["true_P_Cn_x"].to_numpy(), log["t"].to_numpy()
        early = np.ptp(x[(t >= 3.0) & (t < 4.0)])
        late = np.ptp(x[(t >= 7.0) & (t < 8.0)])
        assert (late > early or tripped) == grows, (factor, early, late, tripped)


_NO_LIMITS = SafetyLimits(force_max=1e4, tau_peak=1e4, tau_rms=1e4, tau_rate=1e9)


def test_reduced_loop_without_limits_is_the_linear_map():
    """The reduced-order loop (uhp.control.describing) with its limits lifted, no noise and no
    friction is the linear map stepped (rounding only); the drum's Coulomb friction (which the
    linear loop takes as cancelled by its feedforward) slows the pulse's decay on virtual;
    with the limits, at K_v = 2000 N/m on truth, the
    pulse drives it into the torque limits and a self-sustained oscillation (over 10 mm peak
    to peak, capped force) where the linear map decays."""
    from uhp.control.describing import CRITERION, reduced_pulse_response
    from uhp.control.linear import N_STATE, loop_matrices

    r = reduced_pulse_response(NOMINAL, 1000.0, "virtual", limits=_NO_LIMITS, friction=False)
    T = loop_matrices(NOMINAL, 1000.0, "virtual").linear_map()
    s, x = np.zeros(T.shape[1]), []
    pulse = (r.t >= CRITERION.at) & (r.t < CRITERION.at + CRITERION.length)
    for on in pulse:
        s[-1] = CRITERION.size if on else 0.0  # F_ext, the last input
        x.append(s[0])
        s[:N_STATE] = T @ s
    np.testing.assert_allclose(r.x, x, rtol=0, atol=1e-12)
    assert not r.capped.any() and np.ptp(r.x) > 1e-3  # the pulse moved it
    assert reduced_pulse_response(NOMINAL, 1000.0, "virtual", limits=_NO_LIMITS).p2p > r.p2p
    sat = reduced_pulse_response(NOMINAL, 2000.0, "truth")
    lin = reduced_pulse_response(NOMINAL, 2000.0, "truth", limits=_NO_LIMITS, friction=False)
    assert sat.p2p > 10e-3 and sat.capped[sat.t >= 3.0].any() and np.max(np.abs(sat.tau)) == 4.0
    late, early = (np.ptp(lin.x[(lin.t >= a) & (lin.t < a + 1.0)]) for a in (7.0, 3.0))
    assert late < 0.5 * early


def _reference_pulse_response(p, K_v, feedback, n_sub=10):
    """The reduced-order loop stepped in Python with the safety layer's own methods
    (SafetyLayer.cap_force and limit_torque), the controller's anti-windup and the drum's
    friction in ``n_sub`` sub-periods: the reference for the compiled loop."""
    from uhp.control.describing import CRITERION
    from uhp.control.linear import ARM, N_STATE, SLOTS, loop_matrices, plant_matrices

    L = loop_matrices(p, K_v, feedback)
    (Phi, Gam, Gam_F), _ = plant_matrices(p, ARM, 1e-3 / n_sub)
    F_c, c_f = p.motors[0].F_c, p.motors[0].c_f
    safety, c = SafetyLayer(), CRITERION
    t = c.start + 1e-3 * np.arange(round((c.end - c.start) / 1e-3))
    s, x, taus = np.zeros(L.A.shape[1]), [], []
    for tk in t:
        s[-1] = c.size if c.at <= tk < c.at + c.length else 0.0  # F_ext, the last input
        x.append(s[0])
        i_new, F = L.i_row @ s, L.f_cmd @ s
        windup = abs(i_new) > safety.limits.force_max
        if windup:
            F -= i_new - s[SLOTS["i"]]
        F_cap, _ = safety.cap_force(np.array([F, 0.0, 0.0]))
        tau = L.tau_s @ s + L.tau_F * F_cap[0] + F_c * math.tanh(c_f * (L.qd_des @ s))
        tau = safety.limit_torque(np.array([tau, 0.0]))[0]
        taus.append(tau)
        z, zp = L.A @ s + L.b_tau * tau, s[:4].copy()
        for _ in range(n_sub):  # the plant with the friction's torque
            zp = Phi @ zp + Gam * (tau - F_c * math.tanh(c_f * zp[3])) + Gam_F * s[-1]
        z[:4] = zp
        if windup:
            z[SLOTS["i"]] = s[SLOTS["i"]]
        s[:N_STATE] = z
    return np.array(x), np.array(taus)


def test_reduced_loop_has_the_safety_layers_limits():
    """The compiled reduced-order loop (uhp.control.describing) is the Python loop with the
    safety layer's own force cap and torque limits, step for step, where the pulse drives it
    through the peak, the rating and the cap (K_v = 2000 N/m on truth)."""
    from uhp.control.describing import reduced_pulse_response

    r = reduced_pulse_response(NOMINAL, 2000.0, "truth")
    x, tau = _reference_pulse_response(NOMINAL, 2000.0, "truth")
    np.testing.assert_allclose(r.x, x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.tau, tau, rtol=0, atol=1e-9)
    assert r.capped.any() and np.max(np.abs(r.tau)) == 4.0
    assert np.any(np.isclose(np.abs(r.tau[r.t > 4.0]), SafetyLimits().tau_rms, atol=1e-12))


@pytest.mark.slow
@pytest.mark.parametrize(("feedback", "K_v"), [("virtual", 900.0), ("sensor", 1300.0)])
def test_reduced_loop_is_the_twins_pulse_response(feedback, K_v):
    """On the nominal robot with noiseless sensors the reduced-order loop (the linearised loop
    with the limits and the drum's friction) has the twin's pulse response: the criterion's
    peak-to-peak within 1 % (0.1 % measured; without the centring stiffness K_c and with the
    observer on the tracking filter's acceleration it was 15 % above)."""
    from uhp.control.describing import reduced_pulse_response
    from uhp.twin.sensors import SensorConfig

    robot = truth_params(NOMINAL, None)
    _, p2p, *_ = ex.pulse_response(NOMINAL, robot, feedback, K_v, sensors=SensorConfig.noiseless())
    assert reduced_pulse_response(NOMINAL, K_v, feedback).p2p == pytest.approx(p2p, rel=0.01)


def test_centring_stiffness_is_the_models():
    """The handle's stiffness with the drums held is the springs' series stiffness plus the
    pretension's geometric stiffness less gravity's: with T0 = 0 and no gravity it is the
    series stiffness alone, 2 k r_p1 / c times 1 / (c r_p1) (= K_F g_k, 781 N/m); with
    them, the energy's second derivative along alpha over (c l3)² (94 N/m more)."""
    import dataclasses

    from uhp.control.linear import ARM, centring_stiffness, plant_matrices

    k = plant_matrices(NOMINAL, ARM, 1e-3)[1]
    bare = dataclasses.replace(
        NOMINAL,
        drive=dataclasses.replace(NOMINAL.drive, T0=0.0),
        pantograph=dataclasses.replace(NOMINAL.pantograph, g=0.0),
    )
    assert centring_stiffness(bare) == pytest.approx(k["K_F"] * k["g_k"], rel=1e-6)
    q0 = np.zeros(2)

    def energy(a):
        P = pg.P_Tr_from_angles(NOMINAL, np.array(a), np.array(0.0))
        n = drive.spring_elongations(NOMINAL, P, q0)
        return float(
            drive.spring_energy(NOMINAL, n) + dy.gravity_energy(NOMINAL, np.array([a, 0.0]))
        )

    h = 1e-4
    K_energy = (
        (energy(h) - 2 * energy(0.0) + energy(-h)) / h**2 / (NOMINAL.c * NOMINAL.pantograph.l3) ** 2
    )
    assert centring_stiffness(NOMINAL) == pytest.approx(K_energy, rel=1e-4)
    assert k["K_c"] == pytest.approx(centring_stiffness(NOMINAL) - k["K_F"] * k["g_k"], rel=1e-12)


def test_estimate_noise_is_the_propagated_potentiometer_noise():
    """The online estimator's handle position error at rest (measured) is the potentiometers'
    noise and quantisation through the lever: c (sigma² + step²/12)^½ along x (each drum's
    potentiometer moves the handle c = 3.2 times its elongation at the rest pose); 20000
    samples estimate a standard deviation to 0.5 %, so 3 %."""
    from uhp.control.describing import estimate_noise

    sd, step = 20e-6, 60e-3 / 4096
    noise = estimate_noise(NOMINAL, pot_std=sd, pot_step=step, enc_step=0.0)
    assert noise.eta == pytest.approx(NOMINAL.c * math.sqrt(sd**2 + step**2 / 12), rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("feedback", ["virtual", "sensor", "truth"])
def test_sweep_agrees_with_the_prediction(feedback):
    """With the controllers on the nominal set, on truth seeds 0-3, the twin passes the
    sweep's criterion at 0.9 of the prediction made without the twin and fails it at 1.1
    (conftest.STABILITY_BRACKET; uhp.control.describing: the linearised loop with the torque
    and force limits and the drum's friction on the sweep's criterion, or the noise's crossing
    if lower).  The identified sets: tests/test_protocol.py."""
    assert_stability_bracket(NOMINAL, feedback, STABILITY_SEEDS)


@pytest.mark.slow
def test_virtual_sweep_figure_is_a_settling_time():
    """On virtual the sweep's figure is neither an instability nor the noise: at K_v = 1300
    N/m (1.4 times the figure, 0.6 of the linear limit) the 8 s run fails the criterion with the
    spec's sensors and as much without any sensor noise (within 15 %), without a capped
    force or a trip, yet the response decays (its last second under a fifth of its first in
    the window) and a 16 s run (the same criterion on its last 5 s) passes."""
    from uhp.model.sensors import SensorConfig

    runs = [ex.pulse_response(NOMINAL, ROBOT, "virtual", 1300.0, sensors=s)
            for s in (ex.SPEC_SENSORS, SensorConfig.noiseless())]  # fmt: skip
    (stable, p2p, sat, tripped, log), (stable_0, p2p_0, *_) = runs
    assert not stable and not stable_0 and not sat and not tripped
    assert p2p_0 == pytest.approx(p2p, rel=0.15)
    x, t = log["true_P_Cn_x"].to_numpy(), log["t"].to_numpy()
    assert np.ptp(x[t >= 7.0]) < 0.2 * np.ptp(x[(t >= 3.0) & (t < 4.0)])
    assert ex.pulse_response(NOMINAL, ROBOT, "virtual", 1300.0, end=16.0)[0]


@pytest.mark.slow
def test_noise_response_is_the_twins():
    """Without the pulse, near the virtual sweep's figure (900 N/m), the twin's handle moves by
    what the reduced-order loop driven by the estimate's noise predicts (uhp.control.describing,
    the mean over 8 draws; with the drum's friction, whose feedforward on the noisy rate set
    point no longer cancels it: the linear loop, noise_peak_to_peak, says 26 % less): within
    30 % per seed (one 5 s window's peak-to-peak scatters by 12.5 %, 1 sigma), and by under a
    fifth of the criterion's 0.5 mm; its drum torques chatter by the linear loop's RMS within
    20 % (5 s of 1 kHz samples: a sampling error of a few %; the linear loop leaves out the
    friction and the torque's rate limit)."""
    from uhp.control.describing import (
        PulseCriterion,
        noise_peak_to_peak,
        noise_torque_std,
        reduced_pulse_response,
    )

    noise = ex.loop_noise(NOMINAL, "virtual")
    no_pulse = PulseCriterion(size=0.0)
    draws = [reduced_pulse_response(NOMINAL, 900.0, "virtual", noise=noise, criterion=no_pulse,
                                    seed=s) for s in range(8)]  # fmt: skip
    want = np.mean([r.p2p for r in draws])
    assert noise_peak_to_peak(NOMINAL, 900.0, "virtual", noise) < 0.8 * want
    tau_sd = noise_torque_std(NOMINAL, 900.0, "virtual", noise)
    for seed in (0, 1):
        log = ex.pulse_response(NOMINAL, truth_params(NOMINAL, seed), "virtual", 900.0,
                                seed=seed, pulse=False)[-1]  # fmt: skip
        last = log["t"].to_numpy() >= 3.0
        assert np.ptp(log["true_P_Cn_x"].to_numpy()[last]) == pytest.approx(want, rel=0.3)
        for j in (1, 2):
            assert np.std(log[f"true_tau_m{j}"].to_numpy()[last]) == pytest.approx(tau_sd, rel=0.2)
    assert want < 0.2 * ex.STABLE_P2P


@pytest.mark.slow
def test_compiled_impedance_equals_the_python_controller():
    """The jitclass port gives the Python controller's torques (rounding only) with the spec's
    sensors, through a NaN potentiometer sample."""
    from uhp.control.compiled import READING_COLUMNS, compiled_impedance
    from uhp.model.sensors import SPEC_SENSORS
    from uhp.twin.sensors import LOG_COLUMNS, loop_sensors

    assert READING_COLUMNS == LOG_COLUMNS
    n, t0 = ex._grid(1.5, 1.0)
    ref = ex.path_reference(NOMINAL, n, t0)
    user = passive_user(ROBOT.params)
    taus = []
    for ctrl in (InteractionController(NOMINAL, Impedance(ref)),
                 compiled_impedance(NOMINAL, Impedance(ref))):  # fmt: skip
        S = loop_sensors(SPEC_SENSORS, np.random.default_rng(0), n, 1000, ROBOT)
        S.noise_nA[1200] = np.nan  # one NaN potentiometer sample
        res = ex.simulate(ROBOT.params, np.zeros(8), n, controller=ctrl, user=user.arm,
                          user_signals=user.signals, sensors=S, t0=t0)  # fmt: skip
        taus.append(res.tau_m)
    np.testing.assert_allclose(taus[1], taus[0], rtol=0, atol=1e-9)
    assert np.max(np.abs(taus[0][1100:])) > 0.05  # the loop was active after the NaN


# ---------------------------------------------------------------------------------------------
# the CLI


def test_cli_control_bad_params(capsys, tmp_path):
    code, _, err = run_cli(capsys, "control", "--params", str(tmp_path / "none.toml"))
    assert code == 1
    assert_error_line(err, "none.toml")


@pytest.mark.slow
def test_cli_control_writes_the_table(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "control", "--exercise", "safety", "--feedback", "truth",
                           "--out", str(tmp_path))  # fmt: skip
    assert code == 0
    import pandas as pd

    tab = pd.read_csv(tmp_path / "table.csv")
    assert list(tab.columns) == ["exercise", "law", "feedback", "fault", "metric", "value", "unit"]
    assert set(tab["fault"]) == set(ex.FAULTS)
    assert "max_commanded_force" in out
    assert list((tmp_path / "logs").glob("*.parquet"))
