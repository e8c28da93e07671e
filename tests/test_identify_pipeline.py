"""identify_logs end to end on twin logs of two truth seeds (spec §6 sensors)."""

from __future__ import annotations

import numpy as np
import pytest

from uhp.identify import identify_logs
from uhp.identify.pantograph import base_parameters
from uhp.model.params import nominal, with_motors
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.scenarios import motor_excitation, pantograph_excitation, workspace_excitation
from uhp.twin.truth import truth_params

P = nominal()
# The bound on I_m, B_m, F_c and on the base inertial parameters (docs/identification.md).
REL_TOL = 0.05


def _logs(seed):
    robot = truth_params(P, seed)
    out = []
    scenarios = (
        ("motor", motor_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
        ("workspace", workspace_excitation(robot.params, duration=40.0, seed=seed), (1,)),
        ("pantograph", pantograph_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
    )
    for kind, sc, noises in scenarios:
        for n in noises:  # pantograph2, motor2: held-out validation
            log = simulate_log(sc, robot, SPEC_SENSORS, seed=seed, noise_seed=10 * seed + n)
            out.append((f"{kind}{n}", log.drop(columns=[c for c in log if c.startswith("true_")])))
    return robot, out


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_without_the_absolute_scales_only_the_products_are_identified(seed):
    """The five logs of the old protocol (no known weights, no tension meter): each drum's
    ``I_m, B_m, F_c`` within 5 % (their error is the drum's spring-sum error, ±2 %), both
    held-out validations better than the nominal set's; but with the two drums' torque
    constants drawn apart the spring sums stay the set's, so gravity and ``T0`` are not
    separated from the springs' scale (``S[0]`` measured 1.1 % and 8.3 % off on seeds 0 and
    1, against ≤ 0.17 % with the full protocol, tests/test_protocol.py;
    docs/identification.md)."""
    robot, logs = _logs(seed)
    res = identify_logs(logs, P, "all")
    truth, got = robot.params, res.params
    # What the motor logs determine: each drum's I_m, B_m, F_c over its torque gain k_t (the
    # spring-sum error scales all four alike), within half the nominal set's error on the same
    # robot: identified 0.0-0.5 %, nominal 0.3-16 % on seeds 0-1 (the smallest margin: drum 1's
    # F_c on seed 1, 0.08 % against 0.27 %).
    for drum, (mo, tm, pm) in enumerate(zip(got.motors, truth.motors, P.motors, strict=True)):
        for f in ("I_m", "B_m", "F_c"):

            def err(m, f=f, tm=tm):
                return abs(getattr(m, f) / m.k_t / (getattr(tm, f) / tm.k_t) - 1)

            assert err(mo) <= 0.5 * err(pm), (drum, f, err(mo), err(pm))
    for mo, tm in zip(got.motors, truth.motors, strict=True):
        for f in ("I_m", "B_m", "F_c"):
            assert abs(getattr(mo, f) / getattr(tm, f) - 1) < REL_TOL, f
    # What they do not: each drum's spring sum (k_A + k_C, k_B + k_D) stays the prior's
    # (the Pantograph fit only splits it), so S[0] is off by the scale's error
    k, k0 = np.asarray(got.drive.k_S), np.asarray(P.drive.k_S)
    for a, b in ((0, 2), (1, 3)):
        assert k[a] + k[b] == pytest.approx(k0[a] + k0[b], rel=1e-9), (a, b)
    s0 = res.pantograph.names.index("S[0]")
    assert abs(base_parameters(got)[s0] / base_parameters(truth)[s0] - 1) > 5e-3
    for kind in ("motor", "pantograph"):
        v = res.validation[kind]
        assert v["identified"] < v["before"], kind


def test_motor_validation_does_not_depend_on_the_prior_torque_constant():
    """The logged torque is reported with the prior set's ``k_t`` (``identify_motor``'s
    assumption), so a prior whose ``k_t`` alone is 10 % off nominal identifies a ``k_t`` 10 %
    off too, and both validations, which read the torque through ``k_t / k_t_reported``, are
    the same as from the nominal prior (to rounding).  Had either used the nominal ``k_t`` as
    the reporting one, the 10 % would show as a torque error of ~40 mN·m against ~5."""
    robot = truth_params(P, 0)
    sc = motor_excitation(robot.params, duration=20.0, seed=0)
    logs = [
        (f"motor{n}", simulate_log(sc, robot, SPEC_SENSORS, seed=0, noise_seed=n)) for n in (1, 2)
    ]
    off = with_motors(P, k_t=1.1 * P.motors[0].k_t)
    ref, res = identify_logs(logs, P, "motor"), identify_logs(logs, off, "motor")
    for a, b in zip(res.params.motors, ref.params.motors, strict=True):
        assert a.k_t == pytest.approx(1.1 * b.k_t, rel=1e-12)
    for key in ("identified", "before"):
        assert res.validation["motor"][key] == pytest.approx(
            ref.validation["motor"][key], rel=1e-9
        ), key
    v = res.validation["motor"]
    assert v["identified"] < 0.2 * v["before"]
