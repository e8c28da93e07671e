"""The potentiometers' calibration from a sweep log (uhp.identify.potentiometer.is_pot_sweep,
potentiometer_maps), as a stage of uhp.identify.identify_logs, of the protocol and of ``uhp
identify``, on the twin's sweep (uhp.twin.scenarios.pot_sweep) of truth robots whose
potentiometers carry their own bows (uhp.twin.procedures.robot_sensor_errors).

The truth: the twin's bow ``b (1 - x²)`` of the true elongation, pinned like the map at the
terminals, is itself.  The map is a function of the reading, the bow of the true ``n``: they
differ by ``max|dh/dn| max|h|`` (0.1 µm at the datasheet's bow, module docstring of
uhp.identify.potentiometer), far inside the 5 µm asked.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from conftest import NOMINAL, assert_error_line, run_cli
from uhp.experiments.protocol import (
    POT_SWEEP_DURATION,
    POT_SWEEP_PROCEDURE,
    PROCEDURES,
    protocol_logs,
)
from uhp.identify import IdentificationError, identify_logs, is_pot_sweep, stages
from uhp.identify import potentiometer as IP
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.procedures import robot_sensor_errors
from uhp.twin.scenarios import pot_sweep
from uhp.twin.truth import truth_params

SEEDS = (0, 1, 2)
B = math.radians(0.3)  #: [rad] a real gearhead's backlash at the drum
TOL = 5e-6  #: [m] accuracy asked of the fitted nonlinear part over the swept range
#: [m] RMS of the potentiometer's noise and its ADC's quantisation (spec §6)
NOISE_RMS = math.hypot(SPEC_SENSORS.pot_noise_std, SPEC_SENSORS.adc_step / math.sqrt(12))


def _lab(log):
    """A lab's log: the twin's ``true_*`` columns dropped."""
    return log.drop(columns=[c for c in log.columns if c.startswith("true_")])


def _sweep(seed, backlash=0.0, errors=None, lab=True):
    """The protocol's sweep (designed with the prior set) of truth robot ``seed``."""
    robot = truth_params(NOMINAL, seed, backlash=backlash)
    errors = robot_sensor_errors(seed, SPEC_SENSORS) if errors is None else errors
    sc = pot_sweep(NOMINAL, duration=POT_SWEEP_DURATION)
    log = simulate_log(sc, robot, SPEC_SENSORS, seed=seed, noise_seed=50 + seed,
                       sensor_errors=errors)  # fmt: skip
    return (_lab(log) if lab else log), errors


@pytest.fixture(scope="module")
def sweeps():
    """``(seed, backlash) -> (lab log, sensor errors)``."""
    return {(s, b): _sweep(s, b) for s in SEEDS for b in (0.0, B)}


def _max_error(fit, bow):
    x = np.linspace(fit.map.x_lo, fit.map.x_hi, 401)
    return float(np.max(np.abs(fit.map.h(x) - bow * (1.0 - x * x))))


def test_the_nonlinear_part_is_the_twins_bow_within_5_um(sweeps):
    """Three seeds, without and with 0.3° of backlash.  Measured: at most 0.9 µm (5 seeds, 40 to
    120 s sweeps); each map calibrated over 90 % of its range, of order 2 (the bow)."""
    for (seed, b), (log, errors) in sweeps.items():
        maps = IP.potentiometer_maps(log, NOMINAL)
        for (name, fit), bow in zip(maps, errors.pot_bow, strict=True):
            assert _max_error(fit, bow) < TOL, (seed, b, name, _max_error(fit, bow))
            assert fit.map.x_lo < -0.85 and fit.map.x_hi > 0.85, (seed, name, fit.x_range)
            assert fit.order == 2, (seed, b, name, fit.held_out_rms)


def test_linear_potentiometers_give_a_flat_map():
    """A robot whose potentiometers have no bow: ``|h| < 5 µm`` (measured: under 1 µm)."""
    errors = robot_sensor_errors(SEEDS[0], SPEC_SENSORS)._replace(pot_bow=np.zeros(2))
    log, _ = _sweep(SEEDS[0], B, errors)
    for name, fit in IP.potentiometer_maps(log, NOMINAL):
        x = np.linspace(fit.map.x_lo, fit.map.x_hi, 401)
        assert np.max(np.abs(fit.map.h(x))) < TOL, name


def test_the_branches_are_the_gears_flanks_and_leave_only_the_noise(sweeps):
    """With backlash the two offsets (torque < 0, torque > 0) differ by ``r_p1·b`` (the encoder
    reads the drum ``±b/2`` off on the two flanks), without it they agree; either way the
    residual is the potentiometer's noise (a branch left out adds ±26 µm), and the rows dropped
    as the gear crosses its play are few (the torque band at each sign change)."""
    r_p1 = NOMINAL.drive.r_p1  # the robot's differs by < 0.5 %: 0.3 µm of 52
    for (seed, b), (log, _) in sweeps.items():
        maps = IP.potentiometer_maps(log, NOMINAL)
        for name, fit in maps:
            assert set(fit.offsets) == {-1.0, 1.0}, fit.offsets
            gap = fit.offsets[-1.0] - fit.offsets[1.0]
            assert gap == pytest.approx(r_p1 * b, abs=2e-6), (seed, b, name, gap)
            assert fit.residual_rms == pytest.approx(NOISE_RMS, rel=0.05), (seed, b, name)
            start, stop = maps.rows[name]
            assert maps.n_transition[name] < 0.03 * (stop - start), maps.n_transition


def test_each_potentiometer_is_fitted_on_its_own_drums_sweep():
    """The rows of drum j's fit are those where it moves and the other drum holds (the twin's
    true angles say so): the holding drum's rows (its gear mid-play) are not used."""
    log, _ = _sweep(SEEDS[1], B, lab=False)
    maps = IP.potentiometer_maps(_lab(log), NOMINAL)
    for j, name in ((1, "n_SA"), (2, "n_SB")):
        start, stop = maps.rows[name]
        rows = slice(start, stop)
        own = log[f"true_q_m{j}"].to_numpy()
        other = log[f"true_q_m{3 - j}"].to_numpy()
        assert np.max(np.abs(other[rows])) < 0.01  # [rad] held by its drive
        assert np.ptp(own[rows]) > 5.0  # [rad] the whole sweep, ±2.7 rad
        outside = np.r_[own[:start], own[stop:]]
        # nothing of its sweep left out (the encoder it is selected on reads within b/2)
        assert np.max(np.abs(outside)) < IP.HOLD_ANGLE + B / 2 + SPEC_SENSORS.encoder_step
        fit = getattr(maps, name)
        assert sum(fit.n_samples.values()) + maps.n_transition[name] == stop - start


def test_each_row_fitted_is_on_the_flank_its_branch_says():
    """With 0.3° of backlash, on every row kept the encoder reads the drum ``branch · b/2`` off
    (the twin's true angle says so), to its count: the rows where the gear crosses its play
    (the torque near zero) are left out, and the torque's sign is the flank."""
    log, _ = _sweep(SEEDS[1], B, lab=False)
    step = SPEC_SENSORS.encoder_step
    for j in (1, 2):
        rows, branch = IP.flank_rows(_lab(log), j)
        d = (log[f"q_m{j}"] - log[f"true_q_m{j}"]).to_numpy()[rows]
        assert np.max(np.abs(d - branch * B / 2)) <= step, j
        assert {-1.0, 1.0} == set(branch)


def test_only_the_sweep_is_a_sweep(sweeps):
    """Of the protocol's logs only the sweep is recognised (the motor logs are locked too, but
    move both drums at once); a sweep of part of the range is not one; bad logs: one line."""
    seed = SEEDS[2]
    robot = truth_params(NOMINAL, seed)
    logs = dict(protocol_logs(NOMINAL, robot, seed, procedures=PROCEDURES + (POT_SWEEP_PROCEDURE,)))
    assert "pot-sweep" not in [p.name for p in PROCEDURES]  # not yet in uhp validate's protocol
    assert [n for n, g in logs.items() if is_pot_sweep(g, NOMINAL)] == ["pot-sweep"]
    log, _ = sweeps[(seed, B)]
    half = log[(log["q_m1"].abs() < 1.0) & (log["q_m2"].abs() < 1.0)]  # ±10 mm of ±27 mm
    assert not is_pot_sweep(half, NOMINAL)
    for bad, match in (
        (logs["motor1"], "not a potentiometer sweep"),
        (half, "not a potentiometer sweep"),
        (log.drop(columns=["tau_m2"]), "needs the columns tau_m2"),
    ):
        with pytest.raises(IdentificationError, match=match) as exc:
            IP.potentiometer_maps(bad, NOMINAL)
        assert "\n" not in str(exc.value)


def test_identify_logs_runs_the_potentiometers_first_and_leaves_the_motors_alone(sweeps):
    """A sweep among the motor logs gives both maps, in the set's ``sensors``, and changes
    nothing else of the result: the motor fit, its validation and the rest of the set are those
    of the motor logs alone, bit for bit (the sweep is locked, yet no motor log: put first, it
    would be the motor fit's log)."""
    seed = SEEDS[2]
    robot = truth_params(NOMINAL, seed)
    motor = tuple(p for p in PROCEDURES if p.name == "motor")
    motors = protocol_logs(NOMINAL, robot, seed, procedures=motor)
    sweep = ("pot-sweep", sweeps[(seed, 0.0)][0])
    assert stages("all", motors, NOMINAL) == {"motor", "pantograph"}
    assert stages("all", [sweep, *motors], NOMINAL) == {"potentiometers", "motor", "pantograph"}
    without = identify_logs(motors, NOMINAL, "motor")
    res = identify_logs([sweep, *motors], NOMINAL, ("potentiometers", "motor"))
    assert without.potentiometers is None
    assert res.potentiometers is not None
    maps = (res.potentiometers.n_SA.map, res.potentiometers.n_SB.map)
    assert res.params.sensors.pot == maps and without.params.sensors == NOMINAL.sensors
    assert dataclasses.replace(res.params, sensors=NOMINAL.sensors) == without.params
    assert res.validation == without.validation
    pd.testing.assert_frame_equal(res.motor.table(), without.motor.table(), check_exact=True)
    alone = identify_logs([sweep], NOMINAL, "potentiometers")
    assert alone.motor is None and alone.params.sensors.pot == maps
    assert dataclasses.replace(alone.params, sensors=NOMINAL.sensors) == NOMINAL
    for name, fit in alone.potentiometers:
        assert fit.map == getattr(res.potentiometers, name).map
    with pytest.raises(IdentificationError, match="needs a sweep log"):
        identify_logs(motors, NOMINAL, "potentiometers")
    with pytest.raises(IdentificationError, match="motor identification needs"):
        identify_logs([sweep], NOMINAL, "motor")


def test_cli_identify_prints_each_potentiometers_map(sweeps, tmp_path, capsys):
    log, _ = sweeps[(SEEDS[0], B)]
    path = tmp_path / "pots.parquet"
    log.to_parquet(path)
    out = tmp_path / "id.toml"
    code, text, _ = run_cli(capsys, "identify", str(path), "--what", "potentiometers", "-o",
                            str(out))  # fmt: skip
    assert code == 0 and out.exists(), text
    fits = dict(IP.potentiometer_maps(log, NOMINAL))
    for name in ("n_SA", "n_SB"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(f"{name}:"))
        fit = fits[name]
        assert f"order {fit.order}, residual RMS {fit.residual_rms * 1e6:.1f} µm" in line
        assert f"nonlinearity {fit.map.nonlinearity() * 1e6:.1f} µm" in line
        assert f"over x in [{fit.map.x_lo:.2f}, {fit.map.x_hi:.2f}]" in line
        assert "backlash branches" in line
    code, text, _ = run_cli(capsys, "identify", str(path), "--what", "motor", "-o", str(out))
    assert code == 1 and "not used: a potentiometer sweep" in text
    half = log[(log["q_m1"].abs() < 1.0) & (log["q_m2"].abs() < 1.0)]
    half.to_parquet(path)
    code, _, err = run_cli(capsys, "identify", str(path), "--what", "potentiometers", "-o",
                           str(out))  # fmt: skip
    assert code == 1
    assert_error_line(err, "needs a sweep log")
