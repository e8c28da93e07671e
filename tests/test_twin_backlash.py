"""The gears' backlash of the twin's truth robot (an option, off by default) and the slow
potentiometer sweep it matters in (``pot-sweep``): uhp.twin.truth, uhp.twin.sensors,
uhp.twin.scenarios.pot_sweep and ``uhp simulate pot-sweep``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from conftest import NOMINAL
from uhp.cli import main
from uhp.model.sensors import (
    BACKLASH_MAX,
    GEAR_PLAY_TORQUE_WIDTH,
    POT_RANGE,
    SPEC_SENSORS,
    encoder_reading,
    gear_play,
)
from uhp.twin import scenarios
from uhp.twin.logs import simulate_log
from uhp.twin.sensors import apply_sensors
from uhp.twin.truth import TruthRobot, truth_draws, truth_from_draws, truth_params

B = math.radians(0.3)  #: [rad] a real gearhead's backlash at the drum
DURATION = 45.0  #: [s] just over the shortest slow sweep of the robots used here (39-41 s)
STEP = SPEC_SENSORS.encoder_step  #: [rad] one encoder count at the drum
SEED = 2


def _sweep_log(robot: TruthRobot, duration: float = DURATION) -> pd.DataFrame:
    sc = scenarios.pot_sweep(robot.params, duration=duration)
    return simulate_log(sc, robot, SPEC_SENSORS, seed=SEED)


@pytest.fixture(scope="module")
def robot() -> TruthRobot:
    return truth_params(NOMINAL, SEED, backlash=B)


@pytest.fixture(scope="module")
def log(robot) -> pd.DataFrame:
    return _sweep_log(robot)


@pytest.fixture(scope="module")
def log_without(robot) -> pd.DataFrame:
    return _sweep_log(dataclasses.replace(robot, backlash=0.0))


def _legs(log: pd.DataFrame, j: int) -> list[np.ndarray]:
    """Row indices of drum ``j``'s legs (runs of one direction of its speed)."""
    qd = log[f"true_q_m{j}_dot"].to_numpy()
    sign = np.where(np.abs(qd) > 1e-3, np.sign(qd), 0.0)
    edges = np.flatnonzero(np.diff(sign) != 0) + 1
    runs = np.split(np.arange(len(log)), edges)
    return [r for r in runs if sign[r[0]] != 0.0 and r.size > 100]


def _full_legs(log: pd.DataFrame, j: int, robot: TruthRobot) -> list[np.ndarray]:
    """Drum ``j``'s legs across its whole sweep range (down, then up)."""
    lo, hi = scenarios.pot_sweep_range(robot.params)[j - 1]
    q = log[f"true_q_m{j}"].to_numpy()
    # (the drive's PD stops short of the ends by its static error tau/Kp <= 2.3/200 rad)
    return [r for r in _legs(log, j) if q[r].max() > hi - 0.02 and q[r].min() < lo + 0.02]


def test_backlash_is_an_option_checked_on_the_robot():
    """Default 0 (the spec's robot); one number is both drums'; outside [0, 2°] refused."""
    assert truth_params(NOMINAL, SEED).backlash == (0.0, 0.0)
    assert truth_from_draws(NOMINAL, truth_draws(SEED)).backlash == (0.0, 0.0)
    assert truth_params(NOMINAL, None, backlash=B).backlash == (B, B)
    r = dataclasses.replace(truth_params(NOMINAL, SEED), backlash=(B, 0.0))
    assert r.backlash == (B, 0.0)
    for bad in (-1e-6, BACKLASH_MAX * 1.001, math.nan, math.inf, (B, B, B), "x", None):
        with pytest.raises(ValueError, match="backlash must be") as exc:
            truth_params(NOMINAL, SEED, backlash=bad)
        assert "\n" not in str(exc.value)


def test_gear_play_formula():
    """±b/2 on the flanks, odd in the torque, 0 without backlash (signed zero aside)."""
    tau = np.array([-1.0, -10 * GEAR_PLAY_TORQUE_WIDTH, 0.0, 10 * GEAR_PLAY_TORQUE_WIDTH, 1.0])
    d = gear_play(tau, B, GEAR_PLAY_TORQUE_WIDTH)
    np.testing.assert_allclose(d, [-B / 2, -B / 2, 0.0, B / 2, B / 2], rtol=1e-8, atol=0)
    assert np.all(gear_play(tau, 0.0, GEAR_PLAY_TORQUE_WIDTH) == 0.0)


def test_encoder_reads_the_play_on_the_flank_of_the_torque(log, robot):
    """``q_enc - q_m = ±b/2`` (to the count grid) on the flank of the torque held over the
    period before the sample, on every drum."""
    for j in (1, 2):
        d = (log[f"q_m{j}"] - log[f"true_q_m{j}"]).to_numpy()
        tau = log[f"true_tau_m{j}"].to_numpy()
        tau_gear = np.r_[0.0, tau[:-1]]
        strong = np.abs(tau_gear) > 10 * GEAR_PLAY_TORQUE_WIDTH  # tanh within 4e-9 of ±1
        assert strong.mean() > 0.4  # its own half of the run (holding, it carries ~no torque)
        # the encoder rounds q_m + delta to its grid: within half a count of the play
        err = d[strong] - np.sign(tau_gear[strong]) * robot.backlash[j - 1] / 2
        assert np.max(np.abs(err)) <= 0.5 * STEP * (1 + 1e-6)
        assert np.all(np.abs(d) <= robot.backlash[j - 1] / 2 + 0.5 * STEP * (1 + 1e-6))


def test_each_branch_is_on_one_flank_and_flips_where_the_torque_does(log, robot):
    """On each full leg (down, up) of the moving drum: the play is +b/2 before the torque's
    sign change and -b/2 after it (or the reverse), within a count, and the switch (|delta|
    below b/4) straddles the torque's zero, within the tanh's width (tens of samples)."""
    for j in (1, 2):
        b = robot.backlash[j - 1]
        d = (log[f"q_m{j}"] - log[f"true_q_m{j}"]).to_numpy()
        tau_gear = np.r_[0.0, log[f"true_tau_m{j}"].to_numpy()[:-1]]
        legs = _full_legs(log, j, robot)
        directions = [np.sign(log[f"true_q_m{j}_dot"].to_numpy()[r[0]]) for r in legs]
        assert directions == [-1.0, 1.0]
        for r in legs:
            flips = np.flatnonzero(np.diff(np.sign(tau_gear[r])) != 0)
            assert flips.size == 1  # one sign change of the torque inside each branch
            k = int(flips[0])
            before, after = d[r[: k - 30]], d[r[k + 31 :]]
            s = np.sign(tau_gear[r[0]])
            assert np.max(np.abs(before - s * b / 2)) <= STEP
            assert np.max(np.abs(after + s * b / 2)) <= STEP
            switching = np.flatnonzero(np.abs(d[r]) < b / 4)
            assert switching.min() <= k + 1 <= switching.max() + 1 and np.ptp(switching) < 60


def test_without_backlash_the_log_is_bit_for_bit_the_default(log, log_without, robot):
    """b = 0 leaves the log as the option-less robot's, byte for byte, the encoders reading
    the true angle's count exactly; with backlash only the encoder columns change."""
    default = _sweep_log(truth_params(NOMINAL, SEED))
    assert list(default.columns) == list(log_without.columns)
    for c in default.columns:
        assert default[c].to_numpy().tobytes() == log_without[c].to_numpy().tobytes(), c
    for j in (1, 2):
        q = encoder_reading(default[f"true_q_m{j}"].to_numpy(), STEP, True)
        assert q.tobytes() == default[f"q_m{j}"].to_numpy().tobytes()
    changed = [c for c in log.columns if not np.array_equal(log[c], log_without[c])]
    assert changed == ["q_m1", "q_m2"]


def test_apply_sensors_has_the_loops_play(log, robot):
    """The NumPy sensors of a run's true signals read the loop's encoder angles (one formula:
    the tanh of NumPy and of the compiled loop may differ in an ulp, which rounds to the same
    count but at a grid boundary)."""
    tr = {
        "t": log["t"].to_numpy(),
        "q_m": log[["true_q_m1", "true_q_m2"]].to_numpy(),
        "n_SA": log["true_n_SA"].to_numpy(),
        "n_SB": log["true_n_SB"].to_numpy(),
        "tau_m": log[["true_tau_m1", "true_tau_m2"]].to_numpy(),
    }
    out = apply_sensors(tr, np.random.default_rng(0), SPEC_SENSORS, robot=robot)
    for j in (1, 2):
        same = out[f"q_m{j}"] == log[f"q_m{j}"].to_numpy()
        assert same.mean() > 0.999
        np.testing.assert_allclose(out[f"q_m{j}"], log[f"q_m{j}"], rtol=0, atol=1.01 * STEP)
    with pytest.raises(ValueError, match="needs tau_m"):
        apply_sensors({k: v for k, v in tr.items() if k != "tau_m"}, np.random.default_rng(0),
                      SPEC_SENSORS, robot=robot)  # fmt: skip


def test_sweep_covers_each_potentiometer_both_ways_within_every_limit(log, robot):
    """Each sensed spring runs across its range on the way down and on the way up (each
    branch on its own), the other drum holding; every cable taut, every spring within its
    stroke, the potentiometers short of saturation, no end stop."""
    p = robot.params
    lo, hi = POT_RANGE * np.array([-0.85, 0.85])  # the sweep's 90 %, less offsets and PD error
    for j, name in ((1, "n_SA"), (2, "n_SB")):
        legs = _full_legs(log, j, robot)
        assert len(legs) == 2
        other = log[f"true_q_m{3 - j}"].to_numpy()
        for r in legs:
            n_true, n_read = log[f"true_{name}"].to_numpy()[r], log[name].to_numpy()[r]
            assert n_true.min() < lo and n_true.max() > hi
            assert n_read.min() < lo and n_read.max() > hi
            assert np.max(np.abs(other[r])) < 0.01  # [rad] held by its drive's PD
    n = log[["true_n_SA", "true_n_SB", "true_n_SC", "true_n_SD"]].to_numpy()
    assert np.max(np.abs(n)) <= 0.9 * p.drive.n_max + 1e-3  # [m] (PD error and offsets)
    assert log[["true_T_A", "true_T_B", "true_T_C", "true_T_D"]].to_numpy().min() > 10.0
    assert not log["true_slack"].any() and not log["true_end_stop"].any()
    lsb = SPEC_SENSORS.adc_step
    for name in ("n_SA", "n_SB"):
        assert log[name].abs().max() < POT_RANGE - lsb  # never at the ADC's codes' end


def test_nominal_sweep_range_is_the_springs_and_potentiometers():
    """Nominal: stroke and potentiometer range (30 mm) bind, not the pretension (32.5 mm):
    ±0.9 · 30 mm / r_p1 = ±2.7 rad; a robot whose pretension binds sweeps less."""
    np.testing.assert_allclose(scenarios.pot_sweep_range(NOMINAL), [[-2.7, 2.7]] * 2, rtol=1e-12)
    slack_prone = dataclasses.replace(NOMINAL, drive=dataclasses.replace(NOMINAL.drive, T0=80.0))
    lim = scenarios.POT_SWEEP_SHARE * 80.0 / 4000.0 / NOMINAL.drive.r_p1  # T0/k binds: 1.8 rad
    np.testing.assert_allclose(scenarios.pot_sweep_range(slack_prone), [[-lim, lim]] * 2)


def test_sweep_refuses_a_fast_duration():
    """Nominal: ``I_m |q̈| <= 0.1 F_c`` needs 38.8 s (the leg of 2.7 rad, 6 v²/L)."""
    with pytest.raises(ValueError, match=r"at least 38\.8 s"):
        scenarios.pot_sweep(NOMINAL, duration=38.7)
    sc = scenarios.pot_sweep(NOMINAL, duration=38.9)
    qdd = np.gradient(sc.q_m_dot_ref, sc.t, axis=0)
    motor = NOMINAL.motors[0]
    assert np.max(np.abs(qdd)) * motor.I_m <= 0.1 * motor.F_c * (1 + 1e-3)  # (differencing)


def test_cli_writes_the_sweep_and_refuses_a_bad_backlash(tmp_path, capsys):
    out = tmp_path / "pots.parquet"
    args = ["simulate", "pot-sweep", "--duration", "45", "--out", str(out)]
    assert main([*args, "--truth-seed", str(SEED), "--backlash", "0.3"]) == 0
    assert "backlash 0.3°" in capsys.readouterr().out
    got = pd.read_parquet(out)
    want = _sweep_log(truth_params(NOMINAL, SEED, backlash=B))
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    for bad in ("2.5", "-0.1", "nan", "inf"):
        assert main([*args, "--backlash", bad]) == 1
        err = capsys.readouterr().err
        assert "--backlash must be in [0, 2] degrees" in err and err.count("\n") == 1
