"""Sensor models of the twin (spec §6): identity when ideal, grids, noise levels, bow, lag,
inclinometer conventions, reproducibility, and the log columns of spec §8."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import NOMINAL
from uhp.model.pantograph import P_Tr_from_angles
from uhp.model.sensors import (
    IDEAL_SENSORS,
    SPEC_SENSORS,
    SensorConfig,
    SensorErrors,
    first_order_lag,
)
from uhp.twin.sensors import (
    LOG_COLUMNS,
    apply_sensors,
    draw_sensor_errors,
    encoder,
    force_sensor,
    inclinometer,
    motor_torque,
    potentiometer,
)
from uhp.twin.truth import truth_params

DT = 1e-3  # spec §6: 1 kHz
N_NOISE = 100_000  # samples for the noise checks
# The sample σ of N normal samples has relative standard deviation 1/sqrt(2N) = 0.22 %; 2 % is
# ~9 of those, so the checks cannot fail by chance and still catch a wrong σ.
NOISE_RTOL = 0.02
# Spec §6 figures written out independently of the module's constants.
SPEC_STEP_Q = 2 * math.pi / (500 * 4 * 26)  # rad per count at the drum
SPEC_LSB = 0.060 / 4096  # m per ADC code
NOMINAL_ROBOT = truth_params(NOMINAL, None)


def _truth(N: int = 2000, seed: int = 0) -> dict[str, np.ndarray]:
    """Smooth true signals of the spec §7 kind (5 s period sinusoids)."""
    t = np.arange(N) * DT
    w = 2 * np.pi / 5.0
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0, 2 * np.pi, 6)
    return {
        "t": t,
        "q_m": np.stack([3.5 * np.sin(w * t + ph[0]), 3.5 * np.cos(w * t + ph[1])], -1),
        "n_SA": 0.025 * np.sin(w * t + ph[2]),
        "n_SB": 0.025 * np.cos(w * t + ph[3]),
        "tau_m": np.stack([1.5 * np.sin(w * t), -1.2 * np.cos(w * t)], -1),
        "alpha": 0.2 * np.sin(w * t + ph[4]),
        "phi1": 0.2 * np.cos(w * t + ph[5]),
        "F_Cn": np.stack([40 * np.sin(w * t), 30 * np.cos(w * t), 5 + 0 * t], -1),
    }


def _flat_truth(tr: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {
        "t": tr["t"],
        "q_m1": tr["q_m"][:, 0],
        "q_m2": tr["q_m"][:, 1],
        "n_SA": tr["n_SA"],
        "n_SB": tr["n_SB"],
        "tau_m1": tr["tau_m"][:, 0],
        "tau_m2": tr["tau_m"][:, 1],
        "incl_x": -tr["phi1"],
        "incl_y": tr["alpha"],
        "F_Cn_x": tr["F_Cn"][:, 0],
        "F_Cn_y": tr["F_Cn"][:, 1],
        "F_Cn_z": tr["F_Cn"][:, 2],
    }


# --------------------------------------------------------------------------------- identity


def test_ideal_sensors_are_the_identity():
    tr = _truth()
    out = apply_sensors(tr, np.random.default_rng(1), IDEAL_SENSORS, DT, robot=NOMINAL_ROBOT)
    assert tuple(out) == LOG_COLUMNS
    for k, v in _flat_truth(tr).items():
        # inclinometer: atan2/asin round trip, a few ulps of 0.2 rad
        np.testing.assert_allclose(out[k], v, rtol=0, atol=1e-15, err_msg=k)
    assert SensorConfig.noiseless() == IDEAL_SENSORS


def test_noiseless_with_quantisation_is_identity_up_to_the_grids():
    tr = _truth()
    cfg = SensorConfig.noiseless(quantise=True)
    out = apply_sensors(tr, np.random.default_rng(1), cfg, DT, robot=NOMINAL_ROBOT)
    exp = _flat_truth(tr)
    for k in ("q_m1", "q_m2"):
        assert np.max(np.abs(out[k] - exp[k])) <= SPEC_STEP_Q / 2 * (1 + 1e-9)
    for k in ("n_SA", "n_SB"):
        assert np.max(np.abs(out[k] - exp[k])) <= SPEC_LSB / 2 * (1 + 1e-9)
    for k in LOG_COLUMNS:
        if k not in ("q_m1", "q_m2", "n_SA", "n_SB"):
            np.testing.assert_allclose(out[k], exp[k], rtol=0, atol=1e-15, err_msg=k)


# ----------------------------------------------------------------------------- quantisation


def test_encoder_grid_is_52000_counts_per_drum_turn():
    assert SPEC_SENSORS.encoder_counts_per_rev == 52_000
    q = np.linspace(-0.01, 0.01, 20_001)  # 20 mrad: ~165 counts, ~120 samples per count
    qq = encoder(q)
    steps = np.diff(np.unique(qq))
    np.testing.assert_allclose(steps, SPEC_STEP_Q, rtol=1e-9)
    counts = qq / SPEC_STEP_Q
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.max(np.abs(qq - q)) <= SPEC_STEP_Q / 2 * (1 + 1e-9)
    assert encoder(np.zeros(3)).tolist() == [0.0, 0.0, 0.0]
    # one full drum turn is 52 000 counts
    assert encoder(np.array([2 * np.pi]))[0] / SPEC_STEP_Q == pytest.approx(52_000)


def test_adc_grid_and_saturation():
    cfg = SensorConfig.noiseless(quantise=True)
    n = np.linspace(-0.035, 0.035, 70_001)  # beyond the ±30 mm range on both sides
    y = potentiometer(n, np.random.default_rng(0), cfg)
    levels = np.unique(y)
    np.testing.assert_allclose(np.diff(levels), SPEC_LSB, rtol=1e-9)
    assert len(levels) == 4096  # 12 bits
    assert levels[0] == pytest.approx(-0.030, abs=1e-15)  # saturates at -30 mm
    assert levels[-1] == pytest.approx(0.030 - SPEC_LSB, abs=1e-15)  # ... and at +30 mm - 1 LSB
    inside = np.abs(n) < 0.030 - SPEC_LSB
    assert np.max(np.abs(y - n)[inside]) <= SPEC_LSB / 2 * (1 + 1e-9)
    assert potentiometer(np.zeros(1), np.random.default_rng(0), cfg)[0] == 0.0


# ------------------------------------------------------------------------------------ noise


def _std_ok(x: np.ndarray, sigma: float) -> None:
    assert np.std(x) == pytest.approx(sigma, rel=NOISE_RTOL)


def test_potentiometer_noise_is_20_um():
    rng = np.random.default_rng(2)
    n = np.full(N_NOISE, 0.0123)
    no_quant = dataclasses.replace(SPEC_SENSORS, pot_quantise=False)
    y = potentiometer(n, rng, no_quant, bow=0.0)
    _std_ok(y - n, 20e-6)
    assert abs(np.mean(y - n)) < 5 * 20e-6 / math.sqrt(N_NOISE)
    # with the ADC on, the quantisation adds its LSB²/12 (the noise dithers it)
    y = potentiometer(n, rng, SPEC_SENSORS, bow=0.0)
    _std_ok(y - n, math.sqrt((20e-6) ** 2 + SPEC_LSB**2 / 12))


def test_current_noise_is_10_mA():
    mo = NOMINAL.motors[0]
    N_eta_kt = mo.N_gear * mo.eta_gear * mo.k_t
    tau = np.full((N_NOISE, 2), 0.7)
    y = motor_torque(tau, np.random.default_rng(3), SPEC_SENSORS, NOMINAL_ROBOT)
    for j in range(2):
        _std_ok((y[:, j] - tau[:, j]) / N_eta_kt, 10e-3)


def test_inclinometer_noise_is_0_01_deg():
    a = np.full(N_NOISE, 0.1)
    r = inclinometer(a, -a, DT, np.random.default_rng(4), SPEC_SENSORS, bias=np.zeros(2))
    _std_ok(r.incl_x - 0.1, math.radians(0.01))
    _std_ok(r.incl_y - 0.1, math.radians(0.01))


def test_force_noise_is_0_04_N():
    F = np.tile([10.0, -20.0, 5.0], (N_NOISE, 1))
    y = force_sensor(F, np.random.default_rng(5), SPEC_SENSORS, gain=np.ones(3))
    for j in range(3):
        _std_ok(y[:, j] - F[:, j], 0.04)


# ------------------------------------------------------------------------- fixed errors


def test_bow_is_smooth_bounded_by_60_um_and_fixed_per_sensor():
    cfg = dataclasses.replace(SensorConfig.noiseless(), pot_nonlinearity=1e-3)
    n = np.linspace(-0.030, 0.030, 601)
    worst = 0.0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        bow = potentiometer(n, rng, cfg) - n
        assert np.max(np.abs(bow)) <= 60e-6 * (1 + 1e-12)
        assert abs(bow[0]) < 1e-15 and abs(bow[-1]) < 1e-15  # end-point linearity
        # smooth: no sharper than a single arc of 60 µm over the 60 mm span, curvature 2A/R²
        h, R = n[1] - n[0], 0.030
        assert np.max(np.abs(np.diff(bow, 2))) <= 2 * 60e-6 * h**2 / R**2 * (1 + 1e-6)
        worst = max(worst, np.max(np.abs(bow)))
        # fixed per sensor: the same seed gives the same bow on any other signal
        again = potentiometer(n[::-1], np.random.default_rng(seed), cfg) - n[::-1]
        np.testing.assert_allclose(again[::-1], bow, atol=1e-18)
    assert worst > 55e-6  # the band is used, not just a corner of it


def test_fixed_errors_lie_in_their_bands():
    biases, gains = [], []
    for seed in range(300):
        e = draw_sensor_errors(np.random.default_rng(seed), SPEC_SENSORS)
        assert np.all(np.abs(e.pot_bow) <= 60e-6)
        biases.append(e.incl_bias)
        gains.append(e.force_gain)
    biases, gains = np.array(biases), np.array(gains)
    assert np.all(np.abs(biases) <= math.radians(0.05))
    assert np.max(np.abs(biases)) > 0.9 * math.radians(0.05)
    assert np.all(np.abs(gains - 1) <= 0.01)
    assert np.max(np.abs(gains - 1)) > 0.009
    z = draw_sensor_errors(np.random.default_rng(0), IDEAL_SENSORS)
    assert np.all(z.pot_bow == 0) and np.all(z.incl_bias == 0) and np.all(z.force_gain == 1)


def test_force_gain_error_is_a_per_axis_gain():
    cfg = dataclasses.replace(IDEAL_SENSORS, force_gain_error_max=0.01)
    F = np.random.default_rng(6).normal(0, 30, (500, 3))
    y = force_sensor(F, np.random.default_rng(7), cfg)
    g = y / F
    assert np.ptp(g, axis=0) == pytest.approx(np.zeros(3), abs=1e-12)  # one gain per axis
    assert np.all(np.abs(g[0] - 1) <= 0.01)


def test_k_t_error_is_a_torque_gain_error():
    robot = truth_params(NOMINAL, 5)
    tau = np.linspace(-2.4, 2.4, 101)[:, None] * np.ones(2)
    y = motor_torque(tau, np.random.default_rng(0), IDEAL_SENSORS, robot)
    # reported = N eta k_t_nominal i, with i = tau / (N eta k_t_true)
    k_t_nom = np.array([m.k_t for m in NOMINAL.motors])
    np.testing.assert_allclose(y, tau * k_t_nom / np.array(robot.k_t_true), rtol=1e-14)
    assert np.all(np.array(robot.k_t_true) != k_t_nom) and robot.k_t_true[0] != robot.k_t_true[1]


# -------------------------------------------------------------------------------------- lag


def test_lag_step_response_has_a_20_ms_time_constant():
    u = np.zeros(400)
    u[100:] = 1.0
    y = first_order_lag(u, DT, SPEC_SENSORS.incl_time_constant)
    assert np.all(y[:100] == 0.0)  # no start transient, nothing before the step
    # once the input is constant, the error decays by exp(-dt/tau) per sample exactly
    ratio = (1 - y[101:300]) / (1 - y[100:299])
    tau_fit = -DT / np.log(ratio)
    np.testing.assert_allclose(tau_fit, 0.020, rtol=1e-9)
    # ... and 1 - 1/e of the step is reached one time constant after it (the first-order-hold
    # input ramps over the sample before the step, so the response is half a sample late)
    t63 = np.interp(1 - math.exp(-1), y[99:200], np.arange(101) * DT) - DT / 2
    assert t63 == pytest.approx(0.020, abs=0.05 * DT)


def test_lag_matches_the_continuous_first_order_system_on_a_sine():
    # steady state of tau y' + y = sin(w t): amplitude 1/sqrt(1+(w tau)^2), phase -atan(w tau)
    tau, f = 0.020, 2.0
    w = 2 * np.pi * f
    t = np.arange(3000) * DT
    y = first_order_lag(np.sin(w * t), DT, tau)
    exact = np.sin(w * t - math.atan(w * tau)) / math.sqrt(1 + (w * tau) ** 2)
    late = t > 10 * tau  # after the start transient of the sine (y starts at u[0] = 0)
    # the first-order hold is exact for linear pieces; the curvature error is O((w dt)^2 / 12)
    assert np.max(np.abs(y - exact)[late]) < 1e-4


def test_inclinometer_starts_at_its_first_true_value():
    a = np.full(50, 0.1)
    lag_only = dataclasses.replace(IDEAL_SENSORS, incl_time_constant=0.020)
    r = inclinometer(a, 0.05 + 0 * a, DT, np.random.default_rng(0), lag_only)
    np.testing.assert_allclose(r.incl_y, 0.1, atol=1e-15)
    np.testing.assert_allclose(r.incl_x, -0.05, atol=1e-15)


# ------------------------------------------------------------------- inclinometer conventions


def _rot_x(b: float) -> np.ndarray:
    c, s = math.cos(b), math.sin(b)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


@pytest.mark.parametrize("alpha, phi1", [(0.1, 0.0), (0.0, 0.1), (-0.15, 0.2), (0.2, -0.12)])
def test_inclinometer_conventions(alpha, phi1):
    p = NOMINAL
    P_E = np.array([0.0, 0.0, p.pantograph.l3])
    e = (P_E - P_Tr_from_angles(p, alpha, phi1)) / p.pantograph.l3
    assert np.linalg.norm(e) == pytest.approx(1.0, abs=1e-15)
    r = inclinometer(
        np.array([alpha]), np.array([phi1]), DT, np.random.default_rng(0), IDEAL_SENSORS
    )
    # spec §6: incl_y = atan2(ê_x, ê_z) = alpha, incl_x = -asin(ê_y) = -phi1
    assert r.incl_y[0] == pytest.approx(math.atan2(e[0], e[2]), abs=1e-15)
    assert r.incl_x[0] == pytest.approx(-math.asin(e[1]), abs=1e-15)
    assert r.incl_y[0] == pytest.approx(alpha, abs=1e-15)
    assert r.incl_x[0] == pytest.approx(-phi1, abs=1e-15)
    # geometric meaning: the bar is vertical turned about world x by incl_x, then about world y
    # by incl_y (right-handed): positive incl_y tips it to +x, positive incl_x to -y
    np.testing.assert_allclose(_rot_y(r.incl_y[0]) @ _rot_x(r.incl_x[0]) @ [0, 0, 1], e, atol=1e-15)


# --------------------------------------------------------------------------- reproducibility


def test_seeds_reproduce_and_differ():
    tr = _truth()

    def run(seed):
        return apply_sensors(tr, np.random.default_rng(seed), SPEC_SENSORS, robot=NOMINAL_ROBOT)

    a, b, c = run(42), run(42), run(43)
    for k in LOG_COLUMNS:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        if k not in ("t", "q_m1", "q_m2"):  # the encoder is deterministic
            assert not np.array_equal(a[k], c[k]), k


def test_channels_are_independent_of_each_other():
    tr = _truth()
    full = apply_sensors(tr, np.random.default_rng(9), SPEC_SENSORS, robot=NOMINAL_ROBOT)
    part = {k: tr[k] for k in ("t", "q_m", "n_SA", "n_SB", "F_Cn")}
    some = apply_sensors(part, np.random.default_rng(9), SPEC_SENSORS)
    assert set(some) == {"t", "q_m1", "q_m2", "n_SA", "n_SB", "F_Cn_x", "F_Cn_y", "F_Cn_z"}
    for k in some:
        np.testing.assert_array_equal(some[k], full[k], err_msg=k)


def test_given_errors_are_used():
    tr = _truth(N=10)
    cfg = dataclasses.replace(IDEAL_SENSORS, incl_time_constant=0.0)
    e = SensorErrors(
        pot_bow=np.zeros(2), incl_bias=np.array([1e-3, -2e-3]), force_gain=np.array([1, 2, 3.0])
    )
    out = apply_sensors(tr, np.random.default_rng(0), cfg, errors=e, robot=NOMINAL_ROBOT)
    np.testing.assert_allclose(out["incl_x"], -tr["phi1"] + 1e-3, atol=1e-15)
    np.testing.assert_allclose(out["incl_y"], tr["alpha"] - 2e-3, atol=1e-15)
    np.testing.assert_allclose(out["F_Cn_z"], 3 * tr["F_Cn"][:, 2], atol=1e-12)


def test_apply_sensors_refuses_bad_input():
    tr = _truth(N=20)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="robot"):
        apply_sensors(tr, rng, SPEC_SENSORS)
    bad_t = dict(tr, t=tr["t"] ** 1.5)
    with pytest.raises(ValueError, match="uniformly"):
        apply_sensors(bad_t, rng, SPEC_SENSORS, robot=NOMINAL_ROBOT)
    with pytest.raises(ValueError, match="shape"):
        apply_sensors(dict(tr, n_SA=tr["n_SA"][:-1]), rng, SPEC_SENSORS, robot=NOMINAL_ROBOT)
    with pytest.raises(KeyError, match="q_m"):
        apply_sensors({"t": tr["t"]}, rng, SPEC_SENSORS)


def test_experiment_sensor_errors_are_the_logs(monkeypatch):
    """The fixed errors experiment_sensor_errors names are those simulate_log's run uses."""
    from uhp.twin import logs, sensors

    used = []

    def spy(*args, **kwargs):
        used.append(sensors.loop_sensors(*args, **kwargs))
        return used[-1]

    monkeypatch.setattr(logs, "loop_sensors", spy)
    robot = truth_params(NOMINAL, 3)
    for name in ("kinematics", "whole"):
        logs.simulate_log(name, robot, sensors.SPEC_SENSORS, seed=3, duration=0.2)
        e = logs.experiment_sensor_errors(name, 3, sensors.SPEC_SENSORS)
        assert used[-1].bow == tuple(e.pot_bow) and used[-1].incl_bias == tuple(e.incl_bias)
        assert used[-1].force_gain == tuple(e.force_gain)
    assert used[0].bow != used[1].bow  # each experiment its own draw
