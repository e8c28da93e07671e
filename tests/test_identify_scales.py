"""The absolute scales (uhp.identify.scales) on twin logs of the known-weights and
tension-meter procedures (uhp.twin.procedures), alone and through identify_logs."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from uhp.cli import main
from uhp.identify import IdentificationError, identify_logs
from uhp.identify import pantograph as ip
from uhp.identify import scales as S
from uhp.identify import unhooked as U
from uhp.identify.motor import apply_motor, identify_motor
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS, SensorConfig
from uhp.twin.logs import simulate_log
from uhp.twin.procedures import procedure_log, robot_sensor_errors
from uhp.twin.scenarios import (
    KNOWN_WEIGHTS,
    motor_excitation,
    pantograph_excitation,
    workspace_excitation,
)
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
    assert np.all(np.abs(r.incl_bias) < 1e-5)  # the pose at the unloaded rests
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
    _, w, t = ideal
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
# cables unhooked (uhp.identify.unhooked)


@pytest.fixture(scope="module")
def unhooked_ideal():
    robot = truth_params(P, 2)
    log = procedure_log("cables-unhooked", robot, IDEAL, duration=30.0, seed=2)
    return robot, log


def test_unhooked_twin_has_no_drive_force(unhooked_ideal):
    """With the cables unhooked the drive exerts nothing and the springs hang slack."""
    robot, log = unhooked_ideal
    assert np.all(log[["true_F_Tr_x", "true_F_Tr_y", "true_F_Tr_z"]].to_numpy() == 0.0)
    assert np.all(log[["true_T_A", "true_T_B", "true_T_C", "true_T_D"]].to_numpy() == 0.0)
    assert np.allclose(log["true_n_SA"], -robot.params.drive.T0 / robot.params.drive.k_S[0])
    assert not log["true_end_stop"].any() and np.all(log["cables_hooked"] == 0)
    assert U.is_unhooked_log(log) and not U.is_unhooked_log(log.drop(columns="cables_hooked"))


def test_unhooked_round_trip_on_ideal_sensors(unhooked_ideal):
    """Ideal sensors (no bias, no lag): the gravity terms within 0.15 %, the inertias within
    0.3 % of the truth (what the 3 Hz filter and differentiation of the inclinometer leave:
    measured ≤ 0.11 % and ≤ 0.22 % over seeds 0, 2, 5, against the nominal set's 1.5-2.4 %),
    no bias, a lag of 0 within 0.2 ms, the joints' damping 0.02 N·m·s/rad within 5 %."""
    robot, log = unhooked_ideal
    r = U.identify_unhooked(log, P)
    bt = ip.base_parameters(robot.params)
    for name, tol in (("M_alpha[0]", 3e-3), ("M_phi[0]", 3e-3), ("S[0]", 1.5e-3), ("S[2]", 1.5e-3)):
        i = r.names.index(name)
        assert abs(r.base[i] / bt[i] - 1) < tol, name
    assert abs(r.incl_bias[0]) < 1e-5 and r.incl_bias[1] == 0.0 and abs(r.lag) < 2e-4
    assert np.allclose(r.damping, robot.joint_damping, rtol=0.05)


def test_unhooked_identifiability(unhooked_ideal):
    """The column-scaled regressor's leading singular values: the base parameters and the
    damping all carry information (the smallest above 1e-3 of the largest); with a force
    sensor calibrated to 0.06 % (the known weights') the leading terms' standard errors are
    far inside the prior's (masses ±5 %: S[0] ±2.9 %); uncalibrated (±1 %) they are not."""
    _, log = unhooked_ideal
    raw = U.identify_unhooked(log, P)
    r = U.identify_unhooked(log, P, np.ones(3), np.full(3, 6e-4))
    assert r.singular_values[-1] > 1e-3 * r.singular_values[0]
    for name in ("M_alpha[0]", "M_phi[0]", "S[0]", "S[2]"):
        i = r.names.index(name)
        assert r.base_se[i] / abs(r.base[i]) < 0.029 / 5, name
        assert raw.base_se[i] / abs(raw.base[i]) > 0.005, name


# ---------------------------------------------------------------------------------------------
# the discriminating rule over truth seeds 0-7 (the acceptance rule, docs/identification.md)

SEEDS = range(8)


def _twin_log(robot, seed, err, kind, n, duration=None):
    """One log of the seed's robot (its one sensor set), the true_* columns dropped."""
    if kind in ("known-weights", "tension-meter", "cables-unhooked"):
        dur = {"known-weights": WEIGHTS_S, "tension-meter": 5.0, "cables-unhooked": 40.0}[kind]
        log = procedure_log(
            kind, robot, SPEC_SENSORS, duration=dur, seed=seed, noise_seed=10 * seed + n,
            sensor_errors=err,
        )  # fmt: skip
    else:
        make = {"motor": motor_excitation, "workspace": workspace_excitation,
                "pantograph": pantograph_excitation}[kind]  # fmt: skip
        if duration is None:
            duration = 40.0 if kind == "workspace" else 20.0
        sc = make(robot.params, duration=duration, seed=seed)
        log = simulate_log(
            sc, robot, SPEC_SENSORS, seed=seed, noise_seed=10 * seed + n, sensor_errors=err
        )
    return log.drop(columns=[c for c in log if c.startswith("true_")])


@pytest.fixture(
    scope="module",
    # one xdist group per seed: its two tests share its fits, and the seeds spread over the
    # workers
    params=[pytest.param(s, marks=pytest.mark.xdist_group(f"scales seed {s}")) for s in SEEDS],
    ids=[f"seed{s}" for s in SEEDS],
)
def procedures(request):
    """One truth seed of 0-7: the seed, its robot, its sensor errors, the motor fit of one
    locked log, the scales and the unhooked fit (the procedures' own fits, without the
    Pantograph's)."""
    seed = request.param
    robot = truth_params(P, seed)
    err = robot_sensor_errors(seed, SPEC_SENSORS)
    # 10 s of the motor excitation: the products g (k_upper + k_lower) as from 20 s
    # (within 0.01 %), in a seventh of the fit's time
    motor = identify_motor(_twin_log(robot, seed, err, "motor", 1, duration=10.0), P)
    w = _twin_log(robot, seed, err, "known-weights", 3)
    t = _twin_log(robot, seed, err, "tension-meter", 4)
    sc = S.identify_scales([w], [t], apply_motor(P, motor))
    u_log = _twin_log(robot, seed, err, "cables-unhooked", 5)
    un = U.identify_unhooked(
        u_log, P, sc.force_gain, sc.force_gain_se, sc.incl_bias, sc.incl_bias_se
    )
    return seed, robot, err, motor, sc, un


def _rule(err: float, nominal_err: float, se: float) -> bool:
    return abs(err) <= max(0.5 * abs(nominal_err), 2.0 * se)


@pytest.mark.slow
def test_scales_discriminate_on_seeds_0_to_7(procedures):
    """The tension meter's T0, each drum's spring sum, the force gains, k_t (the motor fit's
    products over the weights' spring sums): the identified error is at most max(½ × the
    nominal set's error, 2 standard errors) on every seed (for the gains the nominal is an
    uncalibrated sensor, gain 1)."""
    seed, robot, err, motor, sc, _ = procedures
    t = robot.params
    g = apply_motor(S.apply_scales(P, sc), motor)
    ts = _sums(t)
    checks = {"T0": (sc.T0 - t.drive.T0, P.drive.T0 - t.drive.T0, sc.T0_se)}
    for j in range(2):
        checks[f"sum{j + 1}"] = (
            sc.spring_sums[j] / ts[j] - 1, _sums(P)[j] / ts[j] - 1, sc.spring_sums_se[j] / ts[j],
        )  # fmt: skip
    for a in range(3):
        checks[f"gain_{a}"] = (
            sc.force_gain[a] - err.force_gain[a],
            1.0 - err.force_gain[a],
            sc.force_gain_se[a],
        )
    for j, m in enumerate(motor.motors):
        gk, tk = g.motors[j].k_t, t.motors[j].k_t
        k_se = S.torque_constant_se(sc, j, m.products_se[3] / m.products[3], gk)
        checks[f"k_t_{j + 1}"] = (gk / tk - 1, P.motors[j].k_t / tk - 1, k_se / tk)
    bad = [(seed, k, v) for k, v in checks.items() if not _rule(*v)]
    assert not bad, bad


@pytest.mark.slow
def test_unhooked_discriminates_on_seeds_0_to_7(procedures):
    """M_alpha[0], M_phi[0], S[0], S[2] from the unhooked log (the force calibrated by the
    weights, the inclinometer's biases from their rests), by the same rule on every seed; the
    biases within 3 standard errors of the sensor's."""
    seed, robot, err, _, sc, un = procedures
    bad = []
    if not np.all(np.abs(sc.incl_bias - err.incl_bias) < 3 * sc.incl_bias_se):
        bad.append((seed, "incl_bias", sc.incl_bias - err.incl_bias, sc.incl_bias_se))
    bt, bn = ip.base_parameters(robot.params), ip.base_parameters(P)
    for name in ("M_alpha[0]", "M_phi[0]", "S[0]", "S[2]"):
        i = un.names.index(name)
        e = un.base[i] / bt[i] - 1
        if not _rule(e, bn[i] / bt[i] - 1, un.base_se[i] / abs(bt[i])):
            bad.append((seed, name, e, un.base_se[i] / abs(bt[i])))
    assert not bad, bad


@pytest.mark.slow
def test_protocol_on_seed_5():
    """The whole protocol with the procedures on seed 5 (whose identified set predicted the
    held-out Pantograph log worse than the nominal one without them): every leading
    parameter and T0 by the rule, both held-out predictions better than the nominal set's."""
    robot = truth_params(P, 5)
    err = robot_sensor_errors(5, SPEC_SENSORS)
    kinds = (("motor", 1), ("motor", 2), ("workspace", 1), ("pantograph", 1), ("pantograph", 2),
             ("known-weights", 3), ("tension-meter", 4), ("cables-unhooked", 5))  # fmt: skip
    logs = [(f"{k}{n}", _twin_log(robot, 5, err, k, n)) for k, n in kinds]
    res = identify_logs(logs, P, "all")
    t, g = robot.params, res.params
    assert _rule(g.drive.T0 - t.drive.T0, P.drive.T0 - t.drive.T0, res.T0_se)
    bt, bn = ip.base_parameters(t), ip.base_parameters(P)
    names = list(res.pantograph.names)
    for name in ("M_alpha[0]", "M_phi[0]", "S[0]", "S[2]"):
        i = names.index(name)
        se = res.pantograph.base_se[i] / abs(bt[i])
        assert _rule(res.pantograph.base[i] / bt[i] - 1, bn[i] / bt[i] - 1, se), name
    vp, vm = res.validation["pantograph"], res.validation["motor"]
    assert vp["identified"] < ip.validate_pantograph(logs[4][1], P)
    assert vm["identified"] < vm["before"]


# ---------------------------------------------------------------------------------------------
# the command line


def test_cli_simulates_the_procedures_and_identify_reads_them(tmp_path, capsys):
    """uhp simulate writes each procedure's lab columns; --robot-sensors gives two logs of one
    seed the same sensor errors; a too-short procedure log is one line, exit 1."""
    t1, t2 = tmp_path / "t1.csv", tmp_path / "t2.csv"
    for out, noise in ((t1, "1"), (t2, "2")):
        args = ["simulate", "tension-meter", "--duration", "2", "--out", str(out)]
        assert main([*args, "--truth-seed", "3", "--noise-seed", noise, "--robot-sensors"]) == 0
    a, b = pd.read_csv(t1), pd.read_csv(t2)
    assert "T_meter_A" in a.columns and len(a) == 2000
    bias = [(g["n_SA"] - g["true_n_SA"]).mean() for g in (a, b)]  # the bow, at rest
    assert abs(bias[0] - bias[1]) < 2e-6  # one sensor, two noise draws
    u = tmp_path / "u.csv"
    assert main(["simulate", "cables-unhooked", "--duration", "12", "--out", str(u)]) == 0
    assert (pd.read_csv(u)["cables_hooked"] == 0).all()
    capsys.readouterr()
    bad = ["simulate", "known-weights", "--duration", "50", "--out", str(tmp_path / "w.csv")]
    assert main(bad) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 100 s" in err[0]
    assert (
        main(["identify", str(t1), str(u), "--what", "pantograph", "-o", str(tmp_path / "x.toml")])
        == 1
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "force sensor" in err[0]  # the unhooked log is not one for it
