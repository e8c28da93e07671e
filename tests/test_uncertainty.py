"""Standard uncertainties of the estimates (:mod:`uhp.estimators.uncertainty`, ``uhp estimate
--uncertainty``).

The Jacobians against independent finite differences of the NumPy model functions, the
propagated sensor part against a Monte Carlo over noise draws on a fixed robot, the parameter
covariance (tolerances, the ``[covariance]`` table), the column contract, a small calibration
check on tuning seeds (>= 1000) and the command-line option.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pandas as pd
import pytest

from conftest import NOMINAL, assert_error_line, run_cli
from fd import central_jacobian
from uhp.estimators import uncertainty as U
from uhp.estimators.differentiator import Differentiator, differentiate
from uhp.estimators.estimate import estimate_kinematics
from uhp.experiments.validation import force_series
from uhp.logs import files as uhp_io
from uhp.logs import stream
from uhp.model import drive, pantograph
from uhp.model import dynamics as dy
from uhp.model.flags import INVALIDATING
from uhp.model.params import ParameterError, dump_params, load_params
from uhp.model.sensors import IDEAL_SENSORS, SPEC_SENSORS, SensorConfig
from uhp.model.tolerances import LENGTH_TOL, SPRING_REL_TOL
from uhp.twin.logs import simulate_log
from uhp.twin.sensors import encoder, potentiometer
from uhp.twin.truth import truth_params

NO_PARAMETERS = U.ParameterCovariance((), np.zeros(0), np.zeros((0, 0)))


@pytest.fixture(scope="module")
def ideal_log():
    """3 s of the whole-system experiment on the nominal robot with perfect sensors."""
    robot = truth_params(NOMINAL, None)
    return simulate_log("whole", robot, IDEAL_SENSORS, seed=3, duration=3.0)


def _readings(log: pd.DataFrame):
    return (
        log["t"].to_numpy(), log[["q_m1", "q_m2"]].to_numpy(),
        log["n_SA"].to_numpy(), log["n_SB"].to_numpy(),
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Jacobians


def _composed(p, y: np.ndarray) -> np.ndarray:
    """``(P_Cn, F_Tr, alpha, phi1)`` from the readings by the model functions (not the kernel)."""
    sol = drive.solve_transmission_point(p, y[:, :2], y[:, 2], y[:, 3])
    ds = drive.drive_state(p, sol.P_Tr, y[:, :2])
    pk = pantograph.pantograph_kinematics(p, sol.P_Tr)
    return np.column_stack([pk.P_Cn, ds.F_Tr, pk.alpha, pk.phi1])


def test_reading_jacobian_against_finite_differences_of_the_model(ideal_log):
    _, q_m, a, b = _readings(ideal_log.iloc[::97])
    J = U.reading_jacobian(NOMINAL, q_m, a, b)
    y = np.column_stack([q_m, a, b])
    # another step (1e-7 in SI) on another path: the truncation error is ~h²·f''' and the
    # solver's 1e-14 m over the step, so the two agree to ~1e-6 of the entries' scale.
    ref = central_jacobian(lambda y: _composed(NOMINAL, y), y, 1e-7)
    scale = np.max(np.abs(ref), axis=(0, 2), keepdims=True)
    assert np.max(np.abs(J - ref) / scale) < 1e-5


def test_force_jacobian_against_the_numpy_dynamics(ideal_log):
    est = estimate_kinematics(NOMINAL, *_readings(ideal_log)[1:])
    q = np.column_stack([est.alpha, est.phi1])[::50]
    rng = np.random.default_rng(1)
    qd, qdd = rng.normal(0, 0.3, q.shape), rng.normal(0, 3.0, q.shape)
    F = np.asarray(est.F_Tr)[::50]
    J = U.force_jacobian(NOMINAL, q, qd, qdd, F)
    x = np.column_stack([q, qd, qdd, F])

    def f(x):  # the uncompiled model: inverse dynamics, then the tangential force
        Qn = dy.inverse_dynamics(NOMINAL, x[:, :2], x[:, 2:4], x[:, 4:6])
        return dy.tangential_contact_force(NOMINAL, x[:, :2], x[:, 6:], Qn)

    ref = central_jacobian(f, x, 1e-6)
    scale = np.max(np.abs(ref), axis=(0, 1), keepdims=True)
    assert np.max(np.abs(J - ref) / scale) < 1e-6


def test_parameter_directions_are_the_linearisation():
    """The σ-sized central difference of each direction equals the derivative along it (a
    100 times smaller step): the estimates are linear over the tolerance bands."""
    p = NOMINAL
    log = simulate_log("whole", truth_params(p, None), IDEAL_SENSORS, seed=1, duration=1.0)
    t, q_m, a, b = _readings(log)
    cov = U.tolerance_covariance(p)
    s = U._setup(t, "inverse-dynamics", False, None, 0.01)
    base = U.parameter_values(p, cov.names)
    dirs = cov.directions()
    for k in np.linspace(0, len(dirs) - 1, 8).astype(int):

        def at(scale, d=dirs[k]):
            pk = U.with_parameters(p, cov.names, base + scale * d)
            return U._estimates(pk, t, q_m, a, b, s)[0]

        big = 0.5 * (at(1.0) - at(-1.0))
        small = 0.5 * (at(0.01) - at(-0.01)) / 0.01
        ok = np.isfinite(big)
        # 2 % of the largest effect per column (and a floor for columns a direction misses)
        tol = 0.02 * np.nanmax(np.abs(small), axis=0) + 1e-9
        assert np.all(np.abs(big - small)[ok] <= np.broadcast_to(tol, big.shape)[ok]), k


# ---------------------------------------------------------------------------------------------
# the sensor part against a Monte Carlo over noise draws


@pytest.fixture(scope="module")
def monte_carlo(ideal_log):
    """Estimates of 200 noise draws of the potentiometers on the same true signals."""
    config = SensorConfig(encoder_quantise=False, pot_nonlinearity=0.0)
    t, q_m, _, _ = _readings(ideal_log)
    nA, nB = (ideal_log[f"true_n_S{c}"].to_numpy() for c in "AB")
    rng = np.random.default_rng(7)
    runs = []
    for _ in range(200):
        a = potentiometer(nA, rng, config, bow=0.0)
        b = potentiometer(nB, rng, config, bow=0.0)
        df = pd.DataFrame({"t": t, "q_m1": q_m[:, 0], "q_m2": q_m[:, 1], "n_SA": a, "n_SB": b})
        runs.append(uhp_io.estimate_frame(NOMINAL, df)[list(U.ESTIMATED)].to_numpy())
    parts = U.uncertainty_parts(
        NOMINAL, t, encoder(q_m, config), nA, nB, covariance=NO_PARAMETERS, sensors=config
    )
    return np.array(runs), parts


def test_sensor_part_matches_a_monte_carlo(monte_carlo):
    runs, parts = monte_carlo
    mc = np.var(runs, axis=0, ddof=1)  # (N, 9)
    n = mc.shape[0]
    edge = Differentiator().samples(1e-3) // 2
    interior = slice(edge, n - edge)
    ends = np.r_[0:edge, n - edge : n]
    for rows, tol in ((interior, 0.05), (ends, 0.10)):
        ratio = np.nanmean(parts.sensor[rows], axis=0) / np.nanmean(mc[rows], axis=0)
        # 200 draws: each row's variance is within ~10 % (1σ), the mean over hundreds of
        # partly correlated rows much closer; 5 % (10 % at the ends, 100 rows) leaves margin
        assert np.all(np.abs(ratio - 1.0) < tol), (rows, ratio)
    # the one-sided fits at the ends are several times noisier: the ends' coefficients matter
    assert np.nanmean(mc[:5, 6]) > 3 * np.nanmean(mc[interior, 6])


def test_bow_part_matches_its_band():
    """Bows drawn uniform in their band: the estimates' spread is the bow part."""
    log = simulate_log("kinematics", truth_params(NOMINAL, None), IDEAL_SENSORS, duration=1.0)
    t, q_m, a, b = _readings(log)
    noise = U.SensorNoise.from_config(SPEC_SENSORS)
    rng = np.random.default_rng(3)
    bows = SPEC_SENSORS.pot_bow_max * rng.uniform(-1, 1, (400, 2))
    est = [
        estimate_kinematics(NOMINAL, q_m, noise.bowed(a, u), noise.bowed(b, v)).P_Cn[:, :2]
        for u, v in bows
    ]
    parts = U.uncertainty_parts(NOMINAL, t, q_m, a, b, covariance=NO_PARAMETERS, force=None)
    ratio = np.var(np.array(est), axis=0).mean(0) / parts.bow[:, :2].mean(0)
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio  # 400 draws: ±7 % (1σ) on a variance


def test_with_perfect_sensors_f_tr_has_no_model_error(ideal_log):
    """Perfect sensors, the nominal robot, no parameter uncertainty: the estimated F_Tr is the
    twin's (both the energy gradient at the same P_Tr), so no model term is left in it; it was
    up to 0.2 N in z with the span form of the spec's estimators."""
    t, q_m, a, b = _readings(ideal_log)
    parts = U.uncertainty_parts(
        NOMINAL, t, q_m, a, b, covariance=NO_PARAMETERS, sensors=IDEAL_SENSORS
    )
    est = estimate_kinematics(NOMINAL, q_m, a, b)
    err = np.asarray(est.F_Tr) - ideal_log[[f"true_F_Tr_{c}" for c in "xyz"]].to_numpy()
    span = drive.transmission_force_span(NOMINAL, np.asarray(est.P_Tr), np.asarray(est.T))
    assert np.abs(span - np.asarray(est.F_Tr))[:, 2].max() > 0.01  # the span form's error
    assert np.abs(err).max() < 1e-6  # the solve's 1e-14 m on P_Tr, times the stiffness
    assert np.all(parts.model[:, :6] == 0)
    assert np.all(parts.sensor == 0) and np.all(parts.parameters == 0)


# ---------------------------------------------------------------------------------------------
# parameter covariance


def test_tolerance_covariance_bands():
    cov = U.tolerance_covariance(NOMINAL)
    std = dict(zip(cov.names, cov.std, strict=True))
    assert math.isclose(std["drive.l1"], LENGTH_TOL / math.sqrt(3), rel_tol=1e-12)
    assert math.isclose(std["drive.k_S[2]"], SPRING_REL_TOL * 4000 / math.sqrt(3), rel_tol=1e-9)
    assert not any(n.startswith("motor") for n in cov.names)
    assert "drive.n_max" not in std and "pantograph.g" not in std  # no band
    i, j = cov.names.index("pantograph.I_E[0][1]"), cov.names.index("pantograph.I_E[0][2]")
    assert cov.corr[i, j] > 0.5  # one second moment moves both bending inertias
    D = cov.directions()
    np.testing.assert_allclose(D.T @ D, cov.cov, rtol=1e-9, atol=1e-12 * cov.cov.max())


def test_covariance_table_round_trip_and_errors(tmp_path):
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    c = A @ A.T
    s = np.sqrt(np.diag(c))
    cov = U.ParameterCovariance(
        ("drive.T0", "drive.k_S[0]", "pantograph.m[2]"), s, c / np.outer(s, s)
    )
    text = dump_params(NOMINAL) + "\n" + U.covariance_toml(cov)
    path = tmp_path / "identified.toml"
    path.write_text(text + '\n[provenance]\n"drive.T0" = "tension meter"\n')
    back = U.read_covariance(path)
    assert back.names == cov.names
    assert np.array_equal(back.std, cov.std) and np.array_equal(back.corr, cov.corr)
    assert load_params(path) == NOMINAL  # the records are not parameters
    table = tomllib.loads(U.covariance_toml(cov))["covariance"]
    for bad, needle in (
        ({**table, "std": table["std"][:2]}, "3 std"),
        ({k: v for k, v in table.items() if k != "corr"}, "corr"),
        ({**table, "corr": (2 * np.eye(3)).tolist()}, "corr"),
    ):
        with pytest.raises(ParameterError, match=needle):
            U.covariance_from_table(bad)
    with pytest.raises(ParameterError, match="no such parameter"):
        U.parameter_values(NOMINAL, ["drive.l11"])
    merged = cov.merged(U.tolerance_covariance(NOMINAL))
    assert merged.names[:3] == cov.names and "drive.l1" in merged.names
    assert merged.names.count("drive.T0") == 1


# ---------------------------------------------------------------------------------------------
# the columns


def test_columns_rows_and_bad_samples():
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path)
    out, _ = uhp_io.estimate_log(NOMINAL, df, uncertainty=True)
    assert list(out.columns) == [*df.columns, *uhp_io.ESTIMATE_COLUMNS, *U.UNCERTAINTY_COLUMNS]
    assert out.index.equals(df.index)
    for est, std in zip(U.ESTIMATED, U.UNCERTAINTY_COLUMNS, strict=True):
        e, s = out[est].to_numpy(), out[std].to_numpy()
        assert np.array_equal(np.isnan(e), np.isnan(s)), est  # NaN exactly where the estimate is
        assert np.all(s[np.isfinite(s)] > 0)
    bad = (out["flag"].to_numpy() & int(INVALIDATING)) != 0
    assert bad.sum() >= 5 and np.all(np.isnan(out.loc[bad, "P_Cn_x_std"]))
    plain = uhp_io.estimate_frame(NOMINAL, df)
    pd.testing.assert_frame_equal(out[list(plain.columns)].reset_index(drop=True), plain)


def test_chunked_equals_whole(tmp_path, ideal_log):
    log = simulate_log("whole", truth_params(NOMINAL, 4), SPEC_SENSORS, seed=4, duration=1.5)
    log = log[[c for c in log.columns if not c.startswith("true_")]]
    src = tmp_path / "in.csv"
    uhp_io.write_log(log, src)
    whole, _ = uhp_io.estimate_log(NOMINAL, uhp_io.read_log(src), uncertainty=True)
    out = tmp_path / "out.csv"
    res = stream.estimate_file(NOMINAL, src, out, chunk_rows=700, uncertainty=True)
    assert res.chunked
    got = uhp_io.read_log(out)
    assert list(got.columns) == list(whole.columns)
    for col in U.UNCERTAINTY_COLUMNS:
        a, b = got[col].to_numpy(), whole[col].to_numpy()
        assert np.array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a, b, rtol=1e-9, err_msg=col)  # FFT lengths differ: rounding


def test_refuses_the_momentum_observer():
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path)
    with pytest.raises(uhp_io.LogFormatError, match="momentum"):
        uhp_io.estimate_frame(NOMINAL, df, force="momentum", uncertainty=True)


# ---------------------------------------------------------------------------------------------
# a small calibration check (the full one: scripts/uncertainty_calibration.py)

#: Tuning seeds (>= 1000, never the evaluation seeds 0-199) of the calibration check.
CALIBRATION_SEEDS = range(1000, 1030)


def _calibration(err: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Per column the mean band over the RMS error, their geometric mean over the columns,
    and the fraction of all samples within two bands (the columns weighted alike)."""
    ok = np.isfinite(err) & np.isfinite(std)
    n = ok.sum(0)
    rms = np.sqrt((np.where(ok, err, 0.0) ** 2).sum(0) / n)
    ratio = np.where(ok, std, 0.0).sum(0) / n / rms
    inside = (ok & (np.abs(err) <= 2 * std)).sum(0) / n
    return ratio, float(np.exp(np.mean(np.log(ratio)))), float(inside.mean())


@pytest.mark.slow
def test_calibration_on_tuning_seeds():
    """30 truth robots (tuning seeds 1000-1029), 1 s of the whole-system experiment each (the
    nine columns at once, through the spec sensors), estimated with the nominal set and the
    tolerance covariance, against the truth.  On one robot the error is mostly one draw of a
    fixed bias (the parameters dominate every column), so the number of robots, not the
    length of the logs, sets how well a few seeds measure the band: 30 short logs, not three
    long ones.

    The bounds, and why they catch a band off by 1.5 either way: a calibrated band's mean
    over the RMS error is 1 (0.89-1.08 per column over 200 seeds of 20 s logs, docs); scaling
    every band by ``c`` scales it by ``c``.  The geometric mean over the columns must lie
    within ``(1/√1.5, √1.5)``, half way (in log) between a correct band and one 1.5 times too
    wide or too narrow; each column within ``(1/√2, √2)``, half way to a factor of two on that
    column alone; and the fraction within 2σ (0.954 for a Gaussian error, 1 for a uniform one)
    within [0.90, 0.995].  Measured here: the geometric mean 1.039 (per column 0.89-1.19),
    0.972 within 2σ; the bands times 1.5 give 1.56 and 99.99 %, divided by 1.5 0.69 and
    83.7 %: each fails both pooled bounds, which the last loop asserts.  Checked by
    monkeypatching ``UncertaintyParts.std`` to 1.5 and 1/1.5 times itself: the test fails;
    unpatched it passes."""
    cov = U.tolerance_covariance(NOMINAL)
    errs, stds = [], []
    for seed in CALIBRATION_SEEDS:
        robot = truth_params(NOMINAL, seed)
        log = simulate_log("whole", robot, SPEC_SENSORS, seed=seed, duration=1.0)
        out, _ = uhp_io.estimate_log(NOMINAL, log, uncertainty=cov)
        true = np.column_stack([
            out[[f"true_P_Cn_{c}" for c in "xyz"]], out[[f"true_F_Tr_{c}" for c in "xyz"]],
            force_series(NOMINAL, out).F_Cn_true,
        ])  # fmt: skip
        errs.append(out[list(U.ESTIMATED)].to_numpy() - true)
        stds.append(out[list(U.UNCERTAINTY_COLUMNS)].to_numpy())
    err, std = np.concatenate(errs), np.concatenate(stds)
    ratio, pooled, inside = _calibration(err, std)
    assert np.all((ratio > 1 / math.sqrt(2)) & (ratio < math.sqrt(2))), ratio
    assert 1 / math.sqrt(1.5) < pooled < math.sqrt(1.5), pooled
    assert 0.90 <= inside <= 0.995, inside
    for c in (1.5, 1 / 1.5):  # the same data with the bands scaled: both pooled bounds fail
        _, pooled_c, inside_c = _calibration(err, c * std)
        assert not 1 / math.sqrt(1.5) < pooled_c < math.sqrt(1.5), (c, pooled_c)
        assert not 0.90 <= inside_c <= 0.995, (c, inside_c)


# ---------------------------------------------------------------------------------------------
# the command line


def test_cli_uncertainty(capsys, tmp_path):
    out = tmp_path / "e.csv"
    code, text, err = run_cli(capsys, "estimate", "--example", "-o", str(out), "--uncertainty")
    assert code == 0 and err == ""
    assert "spec §6 tolerances" in text
    df = pd.read_csv(out)
    assert list(df.columns[-9:]) == list(U.UNCERTAINTY_COLUMNS)
    # an identified file: its covariance replaces the tolerance of T0 (a larger std here)
    cov = U.ParameterCovariance(("drive.T0",), np.array([10.0]), np.eye(1))
    path = tmp_path / "id.toml"
    path.write_text(dump_params(NOMINAL) + "\n" + U.covariance_toml(cov))
    out2 = tmp_path / "e2.csv"
    code, text, err = run_cli(
        capsys, "estimate", "--example", "-o", str(out2), "--uncertainty", "--params", str(path)
    )
    assert code == 0 and "[covariance]" in text
    a, b = df["F_Tr_x_std"].to_numpy(), pd.read_csv(out2)["F_Tr_x_std"].to_numpy()
    assert np.nanmean(b) > 1.2 * np.nanmean(a)  # T0's 10 N against its 7.5 N


def test_cli_uncertainty_errors(capsys, tmp_path):
    out = str(tmp_path / "e.csv")
    code, _, err = run_cli(capsys, "estimate", "--example", "-o", out, "--uncertainty", "--online")
    assert code == 1
    assert_error_line(err, "--uncertainty", "--online")
    path = tmp_path / "id.toml"
    cov = U.ParameterCovariance(("drive.l99",), np.array([1e-3]), np.eye(1))
    path.write_text(dump_params(NOMINAL) + "\n" + U.covariance_toml(cov))
    code, _, err = run_cli(
        capsys, "estimate", "--example", "-o", out, "--uncertainty", "--params", str(path)
    )
    assert code == 1
    assert_error_line(err, str(path), "drive.l99")
    cov = U.ParameterCovariance(("drive.r_p1",), np.array([0.02]), np.eye(1))  # 2 cm on 1 cm
    path.write_text(dump_params(NOMINAL) + "\n" + U.covariance_toml(cov))
    code, _, err = run_cli(
        capsys, "estimate", "--example", "-o", out, "--uncertainty", "--params", str(path)
    )
    assert code == 1
    assert_error_line(err, str(path), "one standard deviation of drive.r_p1")


def test_sensor_noise_from_the_spec():
    n = U.SensorNoise.from_config(SPEC_SENSORS)
    assert math.isclose(n.encoder_std, 2 * math.pi / 52_000 / math.sqrt(12))
    assert math.isclose(n.pot_std, math.hypot(20e-6, 0.06 / 4096 / math.sqrt(12)))
    assert math.isclose(n.pot_bow_std, 60e-6 / math.sqrt(3))
    assert U.SensorNoise.from_config(dataclasses.replace(IDEAL_SENSORS)).pot_std == 0.0


def test_differentiator_positions_are_the_fits_own(ideal_log):
    """The rows' coefficients reproduce the differentiator's output on a run (ends included)."""
    t = ideal_log["t"].to_numpy()
    x = np.sin(7 * t) + 0.01 * np.random.default_rng(2).normal(size=t.size)
    d = differentiate(t, x, Differentiator())
    w, start, pos, _ = U._fit_rows(Differentiator(), t.size, 1e-3)
    for k in (0, 3, 49, 50, 51, 1000, t.size - 1):
        c = U._coeffs(Differentiator(), w, int(pos[k]), 1e-3)
        got = c @ x[start[k] : start[k] + w]
        # scipy fits the ends by polyfit on 0..100 (a Vandermonde matrix of condition ~1e11):
        # its rounding reaches ~1e-6 of the value there; the next position is off by O(1)
        np.testing.assert_allclose(got, [d.x[k], d.x_dot[k], d.x_ddot[k]], rtol=1e-5, atol=1e-7)


def test_causal_sensor_part_matches_a_monte_carlo(ideal_log):
    """The causal (past-only) fit: the same check on 100 draws, the first window unestimated."""
    config = SensorConfig(encoder_quantise=False, pot_nonlinearity=0.0)
    log = ideal_log.iloc[:1500]
    t, q_m, _, _ = _readings(log)
    nA, nB = (log[f"true_n_S{c}"].to_numpy() for c in "AB")
    rng = np.random.default_rng(11)
    runs = []
    for _ in range(100):
        a, b = potentiometer(nA, rng, config, bow=0.0), potentiometer(nB, rng, config, bow=0.0)
        df = pd.DataFrame({"t": t, "q_m1": q_m[:, 0], "q_m2": q_m[:, 1], "n_SA": a, "n_SB": b})
        runs.append(uhp_io.estimate_frame(NOMINAL, df, causal=True)["F_Cn_est_x"].to_numpy())
    parts = U.uncertainty_parts(
        NOMINAL, t, q_m, nA, nB, covariance=NO_PARAMETERS, sensors=config, causal=True
    )
    w = Differentiator(causal=True).samples(1e-3)
    assert np.all(np.isnan(parts.sensor[: w - 1, 6])) and np.all(parts.sensor[w - 1 :, 6] > 0)
    ratio = np.mean(parts.sensor[w - 1 :, 6]) / np.mean(np.var(runs, axis=0, ddof=1)[w - 1 :])
    assert abs(ratio - 1.0) < 0.10, ratio  # 100 draws over ~1300 rows: a few % (1σ)
