"""The twin's controller hook: what a controller sees, when, and what the loop does with its torque.

Independent checks: the readings against the sensor models applied to the recorded true signals
(offline, :mod:`uhp.twin.sensors`), the hook's timing against the result's own records, a
Python controller against the drive's compiled PD and against a compiled (jitclass) copy of
itself.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import float64
from numba.experimental import jitclass

from conftest import NOMINAL
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.physics import TRUTH_COLUMNS
from uhp.twin.sensors import LOG_COLUMNS, R_Q1, R_Q2, encoder, loop_sensors
from uhp.twin.simulator import TAU_PEAK, DrivePD, Fault, User, simulate
from uhp.twin.truth import truth_params

N = 400


class EncoderPD:
    """The documented example: PD on the encoder angle, finite-difference rate, towards 0."""

    def __init__(self, Kp: float = 50.0, Kd: float = 0.5) -> None:
        self.Kp, self.Kd = Kp, Kd
        self.seen: list[tuple[float, dict]] = []

    def reset(self, p) -> None:
        self.q_prev = None
        self.seen.clear()

    def step(self, t, readings):
        self.seen.append((t, dict(readings)))
        q = np.array([readings["q_m1"], readings["q_m2"]])
        qd = np.zeros(2) if self.q_prev is None else (q - self.q_prev) / 1e-3
        self.q_prev = q
        tau = -self.Kp * q - self.Kd * qd
        return float(tau[0]), float(tau[1])


X0 = np.array([0.0, 0.0, 0.0, 0.0, 0.3, -0.2, 0.0, 0.0])


def test_a_sensor_only_controller_never_receives_a_true_signal():
    robot = truth_params(NOMINAL, 3)
    S = loop_sensors(SPEC_SENSORS, np.random.default_rng(5), N, 100, robot)
    c = EncoderPD()
    r = simulate(robot.params, X0, N, controller=c, sensors=S, user=User(1.5, 200.0, 10.0))
    assert len(c.seen) == N
    for _, rd in c.seen:
        assert tuple(rd) == LOG_COLUMNS  # exactly the log's input columns, nothing true
    # what it saw are the sensor models of the true signals at the period's start
    seen = np.array([[rd[k] for k in LOG_COLUMNS] for _, rd in c.seen])
    np.testing.assert_array_equal(seen[:, 0], r.t)
    q_true = np.stack([r.true("q_m1"), r.true("q_m2")], -1)
    np.testing.assert_array_equal(seen[:, [R_Q1, R_Q2]], encoder(q_true, SPEC_SENSORS))
    assert np.ptp(seen[:, R_Q1]) > 0.1  # the drum moved: the controller acted
    # tau_m: the report of the previous period's torque (0 before the first)
    assert seen[0, 5] == 0.0 and seen[0, 6] == 0.0
    np.testing.assert_array_equal(seen[1:, 5:7], r.readings[:-1, 5:7])


def test_a_truth_controller_receives_the_truth_of_the_period():
    class TruthPD:
        wants_truth = True

        def reset(self, p):
            self.rows = []

        def step(self, t, readings, truth):
            self.rows.append(truth)
            return -200.0 * truth["q_m1"] - 2.0 * truth["q_m1_dot"], -200.0 * truth["q_m2"]

    c = TruthPD()
    r = simulate(NOMINAL, X0, N, controller=c)
    assert tuple(c.rows[0]) == TRUTH_COLUMNS
    got = np.array([[row[k] for k in TRUTH_COLUMNS] for row in c.rows])
    np.testing.assert_array_equal(got, r.truth)
    np.testing.assert_array_equal(r.true("q_m1"), r.x[:, 4])


def test_python_hook_equals_the_compiled_drive_pd_on_the_same_law():
    """The drive's PD (compiled, true state) and the same law through the hook with the truth
    give the same trajectory: the hook's timing is the drive's."""

    class SamePD:
        wants_truth = True

        def reset(self, p):
            pass

        def step(self, t, readings, truth):
            return (
                200.0 * (0.0 - truth["q_m1"]) + 2.0 * (0.0 - truth["q_m1_dot"]),
                200.0 * (0.0 - truth["q_m2"]) + 2.0 * (0.0 - truth["q_m2_dot"]),
            )

    a = simulate(NOMINAL, X0, N, position_loop=DrivePD())
    b = simulate(NOMINAL, X0, N, controller=SamePD())
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.tau_m, b.tau_m)


@jitclass([("Kp", float64), ("Kd", float64), ("q1", float64), ("q2", float64)])
class CompiledEncoderPD:
    def __init__(self, Kp, Kd):
        self.Kp, self.Kd = Kp, Kd
        self.q1 = self.q2 = np.nan

    def reset(self, m):
        self.q1 = self.q2 = np.nan

    def step(self, t, r):
        q1, q2 = r[1], r[2]
        d1 = 0.0 if np.isnan(self.q1) else (q1 - self.q1) / 1e-3
        d2 = 0.0 if np.isnan(self.q2) else (q2 - self.q2) / 1e-3
        self.q1, self.q2 = q1, q2
        return -self.Kp * q1 - self.Kd * d1, -self.Kp * q2 - self.Kd * d2


def test_compiled_controller_equals_the_python_one():
    a = simulate(NOMINAL, X0, N, controller=EncoderPD(50.0, 0.5))
    b = simulate(NOMINAL, X0, N, controller=CompiledEncoderPD(50.0, 0.5))
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)


def test_non_finite_torque_is_zero_torque_and_a_fault():
    class Broken:
        def reset(self, p):
            pass

        def step(self, t, r):
            return (np.nan, 10.0) if t >= 0.1 else (1.0, -1.0)

    r = simulate(NOMINAL, X0, 200, controller=Broken())
    k = int(np.searchsorted(r.t, 0.1 - 1e-12))
    assert np.all(r.faults[:k] == 0)
    assert np.all(r.faults[k:] == Fault.NON_FINITE_TORQUE | Fault.TORQUE_SATURATED)
    assert np.all(r.tau_m[k:, 0] == 0.0) and np.all(r.tau_m[k:, 1] == TAU_PEAK)
    assert np.all(np.isfinite(r.x))


def test_a_controller_that_returns_nonsense_gets_a_clear_error():
    class Wrong:
        def reset(self, p):
            pass

        def step(self, t, r):
            return None

    with pytest.raises(TypeError, match="two drum torques"):
        simulate(NOMINAL, X0, 5, controller=Wrong())


def test_hook_and_position_loop_are_exclusive():
    with pytest.raises(ValueError, match="not both"):
        simulate(NOMINAL, X0, 5, controller=EncoderPD(), position_loop=DrivePD())
