"""The absolute scales (uhp.identify.scales) on twin logs of the known-weights and
tension-meter procedures (uhp.twin.procedures), alone and through identify_logs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uhp.identify import IdentificationError, identify_logs
from uhp.identify import pantograph as ip
from uhp.identify import scales as S
from uhp.params import nominal
from uhp.twin.logs import simulate_log
from uhp.twin.procedures import procedure_log, robot_sensor_errors
from uhp.twin.scenarios import (
    KNOWN_WEIGHTS,
    motor_excitation,
    pantograph_excitation,
    workspace_excitation,
)
from uhp.twin.sensors import SPEC_SENSORS, SensorConfig
from uhp.twin.truth import truth_params

P = nominal()
IDEAL = SensorConfig.noiseless()
WEIGHTS_S = 160.0  # [s] known-weights log (20 holds of 8 s)


def _sums(p):
    k = p.drive.k_S
    return np.array([k[0] + k[2], k[1] + k[3]])


@pytest.fixture(scope="module")
def ideal():
    """Truth seed 1 on ideal sensors: a known-weights log, a tension log whose meter reads
    the true tension."""
    robot = truth_params(P, 1)
    w = procedure_log("known-weights", robot, IDEAL, duration=WEIGHTS_S, seed=1)
    t = procedure_log("tension-meter", robot, IDEAL, duration=5.0, seed=1)
    t["T_meter_A"] = t["true_T_A"]
    return robot, w, t


def test_round_trip_on_ideal_sensors(ideal):
    """Ideal sensors and the truth's bodies: the gains are 1 to 1e-5 (the weights' ±0.1 %
    errors are drawn, so 1.5e-3 bounds the slope), the spring sums within 0.05 % (the
    residual ringing of the holds and the weights' errors: measured ≤ 0.03 %), T0 within
    0.05 N, the bows 0 within 2 µm."""
    robot, w, t = ideal
    truth = robot.params
    r = S.identify_scales([w], [t], truth)
    assert np.all(np.abs(r.force_gain - 1.0) < 1.5e-3)
    assert np.all(np.abs(r.spring_sums / _sums(truth) - 1.0) < 5e-4)
    assert abs(r.T0 - truth.drive.T0) < 0.05
    assert np.all(np.abs(r.pot_bow) < 2e-6)
    assert r.holds == len(KNOWN_WEIGHTS)


def test_round_trip_from_the_nominal_set(ideal):
    """From the nominal set (spring sums off by up to 1.6 %, T0 by 9.5 %) the spring sums come
    back within 0.3 % (the truth's lengths move the lever c, bodies the gravity; within 2
    standard errors) and T0 within 0.1 N."""
    robot, w, t = ideal
    truth = robot.params
    r = S.identify_scales([w], [t], P)
    err = r.spring_sums / _sums(truth) - 1.0
    assert np.all(np.abs(err) < 3e-3)
    assert np.all(np.abs(err) < 2 * r.spring_sums_se / _sums(truth))
    assert abs(r.T0 - truth.drive.T0) < 0.1


def test_identifiability(ideal):
    """The static fit's scaled Jacobian has four singular values within a factor 3 of each
    other (springs of both drums, both bows: all determined); the standard errors lie far
    inside the spec tolerances (springs ±2 %, gains ±1 %, T0 ±13 N, uniform)."""
    robot, w, t = ideal
    r = S.identify_scales([w], [t], P)
    sv = r.singular_values
    assert sv.shape == (4,) and sv[-1] > sv[0] / 3.0
    assert np.all(r.spring_sums_se / _sums(P) < 0.02 / math.sqrt(3) / 5)
    assert np.all(r.force_gain_se < 0.01 / math.sqrt(3) / 5)
    assert r.T0_se < 13.0 / math.sqrt(3) / 10
    cov = r.corr * np.outer(r.std, r.std)
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert r.names[:3] == ("drive.T0", "drive.spring_sum_1", "drive.spring_sum_2")


def test_one_direction_does_not_determine_both_drums(ideal):
    """Holds pulling along x alone leave drum 2's spring sum and the bow of n_SB open: the
    fit says so instead of returning a value."""
    _, w, _ = ideal
    x_only = w[(w["F_known_y"].fillna(0) == 0) & (w["F_known_z"].fillna(0) == 0)]
    x_only = x_only[x_only["t"] < 32.0]  # the +x and -x holds
    with pytest.raises(IdentificationError, match="pull along both x and y"):
        S.identify_scales([x_only], [], P)


def test_without_a_tension_meter_T0_is_the_prior(ideal):
    _, w, _ = ideal
    r = S.identify_scales([w], [], P)
    assert not r.T0_measured and r.T0 == P.drive.T0
    assert math.isclose(r.T0_se, 0.1 * P.drive.T0 / math.sqrt(3))
    assert "drive.T0" not in r.provenance


def test_identify_logs_sorts_the_procedures_out(ideal):
    """The procedure logs are recognised by their columns and used for nothing else: the
    tension log (at rest, drums at 0) is not taken for a locked log, the known-weights log
    (force sensor, free Pantograph) not for a Pantograph log."""
    _, w, t = ideal
    logs = [("w", w), ("t", t)]
    with pytest.raises(IdentificationError, match="none of the logs is"):
        identify_logs(logs, P, "motor")
    with pytest.raises(IdentificationError, match="force sensor"):
        identify_logs(logs, P, "pantograph")
    assert S.is_weight_log(w) and not S.is_tension_log(w)
    assert S.is_tension_log(t) and not S.is_weight_log(t)


def test_correct_force_divides_by_the_gains(ideal):
    _, w, t = ideal
    r = S.identify_scales([w], [t], P)
    c = S.correct_force(w, r)
    assert np.allclose(c["F_Cn_x"], w["F_Cn_x"] / r.force_gain[0])
    assert list(c.columns) == list(w.columns) and len(c) == len(w)


# ---------------------------------------------------------------------------------------------
# the discriminating rule over truth seeds 0-7 (issue 14, item 2)

SEEDS = range(8)


def _seed_logs(seed):
    robot = truth_params(P, seed)
    err = robot_sensor_errors(seed, SPEC_SENSORS)  # one sensor set
    out = []
    for kind, sc, noises in (
        ("motor", motor_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
        ("workspace", workspace_excitation(robot.params, duration=40.0, seed=seed), (1,)),
        ("pantograph", pantograph_excitation(robot.params, duration=20.0, seed=seed), (1, 2)),
    ):
        for n in noises:
            log = simulate_log(
                sc, robot, SPEC_SENSORS, seed=seed, noise_seed=10 * seed + n, sensor_errors=err
            )
            out.append((f"{kind}{n}", log))
    for name, dur, n in (("known-weights", WEIGHTS_S, 3), ("tension-meter", 5.0, 4)):
        log = procedure_log(
            name, robot, SPEC_SENSORS, duration=dur, seed=seed, noise_seed=10 * seed + n,
            sensor_errors=err,
        )  # fmt: skip
        out.append((name, log))
    clean = [(n, g.drop(columns=[c for c in g if c.startswith("true_")])) for n, g in out]
    return robot, err, clean


@pytest.fixture(scope="module")
def seeds():
    """identify_logs on each seed's logs: (robot, sensor errors, result, nominal held-out)."""
    out = {}
    for seed in SEEDS:
        robot, err, logs = _seed_logs(seed)
        res = identify_logs(logs, P, "all")
        nominal_val = ip.validate_pantograph(logs[4][1], P)
        out[seed] = (robot, err, res, nominal_val)
    return out


def _rule(err: float, nominal_err: float, se: float) -> bool:
    return abs(err) <= max(0.5 * abs(nominal_err), 2.0 * se)


@pytest.mark.slow
def test_scales_discriminate_on_seeds_0_to_7(seeds):
    """T0, each drum's spring sum, the force gains, k_t: the identified error is at most
    max(½ × the nominal set's error, 2 standard errors) on every seed (for the gains the
    nominal is an uncalibrated sensor, gain 1)."""
    bad = []
    for seed, (robot, err, res, _) in seeds.items():
        t, g, sc = robot.params, res.params, res.scales
        ts = _sums(t)
        checks = {"T0": (g.drive.T0 - t.drive.T0, P.drive.T0 - t.drive.T0, sc.T0_se)}
        for j in range(2):
            checks[f"sum{j + 1}"] = (
                _sums(g)[j] / ts[j] - 1, _sums(P)[j] / ts[j] - 1, sc.spring_sums_se[j] / ts[j]
            )
        for a in range(3):
            checks[f"gain_{a}"] = (
                sc.force_gain[a] - err.force_gain[a], 1.0 - err.force_gain[a], sc.force_gain_se[a]
            )
        gK = [m.products[3] for m in res.motor.motors]
        gK_se = np.hypot(*[m.products_se[3] for m in res.motor.motors]) / sum(gK)
        k_se = S.torque_constant_se(sc, gK_se, g.motor.k_t)
        checks["k_t"] = (
            g.motor.k_t / t.motor.k_t - 1, P.motor.k_t / t.motor.k_t - 1, k_se / t.motor.k_t
        )
        bad += [(seed, k, v) for k, v in checks.items() if not _rule(*v)]
    assert not bad, bad


@pytest.mark.slow
def test_inertia_discriminates_and_held_out_improves_on_seeds_0_to_7(seeds):
    """M_alpha[0], M_phi[0] by the same rule; the held-out Pantograph log (pantograph2, its
    force corrected by the identified gains) predicted better than the nominal set predicts
    the raw log, and the held-out motor log better than the nominal set, on every seed."""
    bad = []
    for seed, (robot, _, res, nominal_val) in seeds.items():
        names = list(res.pantograph.names)
        bt, bn = ip.base_parameters(robot.params), ip.base_parameters(P)
        for name in ("M_alpha[0]", "M_phi[0]"):
            i = names.index(name)
            e = res.pantograph.base[i] / bt[i] - 1
            if not _rule(e, bn[i] / bt[i] - 1, res.pantograph.base_se[i] / bt[i]):
                bad.append((seed, name, e))
        vp, vm = res.validation["pantograph"], res.validation["motor"]
        if not vp["identified"] < nominal_val:
            bad.append((seed, "pantograph held-out", vp["identified"], nominal_val))
        if not vm["identified"] < vm["before"]:
            bad.append((seed, "motor held-out", vm["identified"], vm["before"]))
    assert not bad, bad
