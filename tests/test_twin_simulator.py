"""The twin's simulator: energy balance, step convergence, locked modes, controller, user."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOMINAL
from uhp.model import drive
from uhp.model import dynamics as dy
from uhp.model import pantograph as pg
from uhp.model.params import with_motors
from uhp.twin.physics import TRUTH_COLUMNS
from uhp.twin.simulator import TAU_PEAK, DrivePD, EndStop, User, simulate, state_energy

X0 = np.array([0.1, -0.05, 0.2, -0.3, 0.5, -0.4, 1.0, 0.5])


def _frictionless(p):
    return with_motors(p, B_m=0.0, F_c=0.0)


def test_undamped_uncontrolled_simulation_conserves_energy():
    """No friction, no damping, no motor torque, nobody at the handle: over 5 s the total
    energy (kinetic + gravity + springs, ~10 J) is constant to ≤ 1e-6 J."""
    p = _frictionless(NOMINAL)
    r = simulate(p, X0, 5000)
    E = state_energy(p, r.x)
    assert np.ptp(r.x[:, 0]) > 0.1 and np.ptp(r.x[:, 4]) > 0.1  # everything really moved
    assert np.max(np.abs(E - E[0])) <= 1e-6


def test_energy_with_the_arm_mass_and_stiffness():
    """A passive arm (mass and spring to a fixed point, no damping) keeps the balance too."""
    p = _frictionless(NOMINAL)
    user = User(mass=1.5, stiffness=400.0, damping=0.0)
    r = simulate(p, X0, 3000, user=user)
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    P_Cn = pg.contact_from_transmission(p, pg.P_Tr_from_angles(p, r.x[:, 0], r.x[:, 1]))
    E = state_energy(p, r.x, user_mass=user.mass) + 0.5 * user.stiffness * np.sum(
        (P_Cn - rest) ** 2, -1
    )
    assert np.max(np.abs(E - E[0])) <= 1e-6


def test_halving_the_step_changes_little():
    """RK4 at the default 0.5 ms against 0.25 ms over 5 s of the full robot (controller,
    friction, user) on a smoothly ramped drive: the state differs by < 1e-6 (rad, rad/s;
    measured 5e-7 rad/s in the drum rates, 1e-11 rad in the angles; 16 times less again at
    0.25 against 0.125 ms: fourth order), far below the sensors' resolution (the encoder's
    step is 1.2e-4 rad).  (A step in the reference, through the torque saturation, converges only at
    first order: the experiments ramp their references in.)"""
    t = np.arange(5000) * 1e-3
    ramp = np.clip(t / 2, 0, 1) ** 2 * (3 - 2 * np.clip(t / 2, 0, 1))
    ref = ramp[:, None] * np.stack(
        [2.5 * np.sin(2 * np.pi * t / 5), 2.5 * np.cos(2 * np.pi * t / 5)], -1
    )
    kw = dict(position_loop=DrivePD(), q_m_ref=ref, user=User(1.5, 400.0, 20.0), joint_damping=0.02)
    a = simulate(NOMINAL, np.zeros(8), 5000, substeps=2, **kw)
    b = simulate(NOMINAL, np.zeros(8), 5000, substeps=4, **kw)
    c = simulate(NOMINAL, np.zeros(8), 5000, substeps=8, **kw)
    assert np.max(np.abs(a.x - b.x)) < 1e-6
    assert np.max(np.abs(a.x[:, :6] - b.x[:, :6])) < 1e-8  # angles
    assert np.max(np.abs(b.x - c.x)) < np.max(np.abs(a.x - b.x)) / 8  # converging fast


def test_dissipation_only_loses_energy():
    p = NOMINAL
    r = simulate(p, X0, 3000, joint_damping=0.02)
    E = state_energy(p, r.x)
    assert np.all(np.diff(E) <= 1e-9)
    assert E[-1] < E[0] - 0.1


def test_pd_loop_tracks_and_saturates():
    t = np.arange(3000) * 1e-3
    ref = np.stack([0.5 * np.sin(2 * np.pi * t / 5), np.zeros_like(t)], -1)
    wref = np.stack([0.5 * 2 * np.pi / 5 * np.cos(2 * np.pi * t / 5), np.zeros_like(t)], -1)
    pd = DrivePD()
    r = simulate(NOMINAL, np.zeros(8), 3000, position_loop=pd, q_m_ref=ref, q_m_dot_ref=wref)
    assert np.max(np.abs(r.x[500:, 4] - ref[500:, 0])) < 0.01  # spec §7: within ~10 mrad
    big = simulate(NOMINAL, np.zeros(8), 50, position_loop=pd, q_m_ref=np.full((50, 2), 1.0))
    assert np.max(np.abs(big.tau_m)) == pytest.approx(TAU_PEAK)
    assert big.faults[0] == 2  # Fault.TORQUE_SATURATED


def test_locked_pantograph_stays_at_P0():
    r = simulate(
        NOMINAL, np.zeros(8), 500, position_loop=DrivePD(), q_m_ref=np.full((500, 2), 0.3),
        pantograph_locked=True,
    )  # fmt: skip
    assert np.all(r.x[:, :4] == 0.0)
    assert abs(r.x[-1, 4] - 0.3) < 0.01
    with pytest.raises(ValueError, match="locked"):
        simulate(NOMINAL, X0, 10, pantograph_locked=True)


def test_static_equilibrium_stays_put():
    """At the joint equilibrium of Pantograph and free drums (springs against gravity, no
    spring torque on the drums), the simulated robot does not move: the simulator's forces
    agree with the model's statics (gradient-form F_Tr, tau_S, G)."""
    p = NOMINAL
    from scipy.optimize import root

    def residual(v):
        q, qm = v[:2], v[2:]
        st = drive.drive_state(p, pg.P_Tr_from_angles(p, q[0], q[1]), qm, form="gradient")
        return np.r_[dy.generalised_force(p, q, st.F_Tr) - dy.gravity(p, q), st.tau_S]

    v = root(residual, np.zeros(4), tol=1e-14).x
    assert np.max(np.abs(residual(v))) < 1e-12
    x0 = np.r_[v[:2], 0, 0, v[2:], 0, 0]
    r = simulate(p, x0, 1000)
    assert np.max(np.abs(r.x - x0)) < 1e-9


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_steps"):
        simulate(NOMINAL, np.zeros(8), 0)
    with pytest.raises(ValueError, match="shape"):
        simulate(NOMINAL, np.zeros(8), 10, position_loop=DrivePD(), q_m_ref=np.zeros((9, 2)))
    with pytest.raises(ValueError, match="position_loop"):
        simulate(NOMINAL, np.zeros(8), 10, q_m_ref=np.zeros((10, 2)))


def test_a_slack_cable_pushes_nothing_and_the_energy_still_balances():
    """A drum turned 4 rad past rest (beyond the springs' stroke) makes cable A slack: the twin
    clips its tension at 0 (the estimators keep the linear law), reports the slack rows in the
    truth, and the frictionless robot's energy with the clipped spring law (constant -T0²/2k
    once slack) stays put to 4e-5 J of ~15 J (measured 3.8e-5 J at 2 substeps, 7e-6 J at 4: the
    kink where the cable goes slack costs RK4 its order there)."""
    p = _frictionless(NOMINAL)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, -4.0, 0.0, 0.0, 0.0])
    r = simulate(p, x0, 3000, end_stop=None)
    T = r.truth[:, [TRUTH_COLUMNS.index(f"T_{c}") for c in "ABCD"]]
    slack = r.true("slack") == 1.0
    assert 100 < slack.sum() < 3000 and np.all(T >= 0.0)
    np.testing.assert_array_equal(slack, np.any(T == 0.0, axis=1))
    # the linear law would have given a negative tension on those rows
    n = r.truth[:, [TRUTH_COLUMNS.index(f"n_S{c}") for c in "ABCD"]]
    assert np.all(np.any(p.drive.T0 + 4000.0 * n[slack] < 0.0, axis=1))
    E = state_energy(p, r.x, end_stop=None)
    assert np.ptp(E) <= 4e-5


def test_end_stops_hold_the_handle_at_the_workspace_boundary():
    """A user pushing 60 N outwards: the handle stops a few mm past the 150 mm boundary, and
    without the stop's damping the energy (with the stop's ½ K δ² and the user's constant
    force's -F·P_Cn) balances to 7e-3 J (measured 6.8e-3 J; the stop's kink costs RK4 its
    order)."""
    p = _frictionless(NOMINAL)
    F = np.array([60.0, 0.0, 0.0])
    user = User(mass=1.5)
    for stop, bound in ((EndStop(), 0.010), (EndStop(damping=0.0), 0.025)):
        r = simulate(p, np.zeros(8), 3000, F_ext=lambda t: np.tile(F, (len(t), 1)), user=user,
                     end_stop=stop)  # fmt: skip
        C = r.truth[:, [TRUTH_COLUMNS.index("P_Cn_x"), TRUTH_COLUMNS.index("P_Cn_y")]]
        d = np.hypot(C[:, 0], C[:, 1])
        assert d.max() - p.workspace.r_Cn < bound
        assert r.true("end_stop").sum() > 100
    P_Cn = r.truth[:, [TRUTH_COLUMNS.index(f"P_Cn_{a}") for a in "xyz"]]
    E = state_energy(p, r.x, user_mass=1.5, end_stop=EndStop(damping=0.0)) - P_Cn @ F
    assert np.ptp(E) <= 7e-3
    free = simulate(p, np.zeros(8), 3000, F_ext=lambda t: np.tile(F, (len(t), 1)), user=user,
                    end_stop=None)  # fmt: skip
    assert np.max(np.abs(free.truth[:, TRUTH_COLUMNS.index("P_Cn_x")])) > 0.2  # it would go on


def test_a_moving_reference_evaluated_at_the_stage_times_converges_at_fourth_order():
    """The user's path given as a function of time is evaluated at every RK4 stage: halving
    the step shrinks the difference about 16 times.  Held over each period (an array), the
    same path converges only at first order and adds a damping-like error."""
    p = NOMINAL
    user = User(1.5, 1500.0, 30.0)
    rest = np.array([0.0, 0.0, p.pantograph.l3 + p.L_C])
    w = 2 * np.pi * 0.5

    def path(t):
        return rest + 0.05 * np.stack([np.sin(w * t), np.cos(w * t) - 1, 0 * t], -1)

    def vel(t):
        return 0.05 * w * np.stack([np.cos(w * t), -np.sin(w * t), 0 * t], -1)

    runs = [simulate(p, np.zeros(8), 2000, user=user, P_ref=path, V_ref=vel, substeps=s).x
            for s in (1, 2, 4)]  # fmt: skip
    e1, e2 = np.max(np.abs(runs[0] - runs[1])), np.max(np.abs(runs[1] - runs[2]))
    assert e2 < e1 / 10
    t = np.arange(2000) * 1e-3
    held = [simulate(p, np.zeros(8), 2000, user=user, P_ref=path(t), V_ref=vel(t), substeps=s).x
            for s in (2, 4)]  # fmt: skip
    # the hold itself is an error far above the integration error of the stage-time inputs
    assert np.max(np.abs(held[1] - runs[2])) > 100 * e2


def test_bad_signals_and_sensors_get_clear_errors():
    t_fn = lambda t: np.zeros((len(t), 3))  # noqa: E731
    with pytest.raises(ValueError, match="all as functions of time or all as arrays"):
        simulate(NOMINAL, np.zeros(8), 10, P_ref=np.zeros((10, 3)), F_ext=t_fn)
    with pytest.raises(ValueError, match="shape"):
        simulate(NOMINAL, np.zeros(8), 10, F_ext=lambda t: np.zeros((len(t), 2)))
    with pytest.raises(ValueError, match="user_signals or P_ref"):
        simulate(NOMINAL, np.zeros(8), 10, F_ext=t_fn, user_signals=lambda t: (t_fn(t),) * 3)
    from uhp.twin.sensors import ideal_loop_sensors

    with pytest.raises(ValueError, match="sensors have 5 samples"):
        simulate(NOMINAL, np.zeros(8), 10, sensors=ideal_loop_sensors(5))
    r = simulate(NOMINAL, np.zeros(8), 3)
    with pytest.raises(KeyError, match="no true signal named 'P_Cn'"):
        r.true("P_Cn")


def test_precomputed_stage_signals_are_the_function_evaluated_on_the_run_grid():
    """A scenario's signals precomputed once (Scenario.stage_signals) give the same run as the
    function itself, and a grid that is not the run's is refused."""
    from uhp.twin.scenarios import scenario

    sc = scenario("pantograph", NOMINAL, duration=0.5, preroll=0.2)
    kw = dict(dt=float(sc.t[1] - sc.t[0]), user=sc.user, t0=float(sc.t[0]))
    a = simulate(NOMINAL, np.zeros(8), len(sc.t), user_signals=sc.user_signals, **kw)
    b = simulate(NOMINAL, np.zeros(8), len(sc.t), user_signals=sc.stage_signals(), **kw)
    np.testing.assert_array_equal(a.x, b.x)
    assert sc.stage_signals() is sc.stage_signals()  # once per scenario
    with pytest.raises(ValueError, match="stage signals are for"):
        simulate(NOMINAL, np.zeros(8), len(sc.t), user_signals=sc.stage_signals(4), **kw)
