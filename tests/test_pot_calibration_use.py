"""A calibrated potentiometer map carried through the parameter set and every estimator path.

The map (:class:`uhp.model.calibration.PotentiometerMap`) is stored in ``Params.sensors`` (the
``[sensors]`` table), reaches the :class:`~uhp.model.Model`, corrects the readings of the batch
chain, the online step and the C library, flags a reading beyond its range
(``Flag.OUTSIDE_POT_CALIBRATION``) and replaces the datasheet's bow band in the uncertainty.
An uncalibrated set is what it was, bit for bit.

The twin's bow ``b (1 - x²)`` (:func:`uhp.model.sensors.potentiometer_reading`) is, as a map
pinned at the terminals, ``c_2 = -b``: ``h(x) = b (1 - x²)`` on the reading (to ``2 b²/R ≈
0.2 µm``).
"""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pytest

from uhp.cli import main
from uhp.estimators.estimate import estimate_kinematics
from uhp.estimators.online import OnlineEstimator
from uhp.estimators.uncertainty import reading_jacobian, uncertainty_parts
from uhp.logs import files as uhp_io
from uhp.model.calibration import PotentiometerMap, SensorCalibration
from uhp.model.constants import model
from uhp.model.flags import Flag
from uhp.model.params import ParameterError, dump_params, load_params, nominal
from uhp.model.sensors import POT_RANGE, SPEC_SENSORS, SensorConfig, SensorErrors
from uhp.twin.logs import simulate_log
from uhp.twin.truth import truth_params

P = nominal()
R = POT_RANGE
BOW = np.array([60e-6, -45e-6])  # [m] the twin's bows of n_SA, n_SB (datasheet's 60 µm and less)
OUTSIDE = int(Flag.OUTSIDE_POT_CALIBRATION)
INPUTS = ("t", "q_m1", "q_m2", "n_SA", "n_SB")
P_CN = slice(21, 24)  # the online step's P_Cn columns (uhp.estimators.online.COLUMNS)


def calibrated(*maps: PotentiometerMap):
    """The nominal set with these maps for ``n_SA``, ``n_SB``."""
    return dataclasses.replace(P, sensors=SensorCalibration(pot=maps))


def bow_map(b: float, x_lo: float = -1.0, x_hi: float = 1.0, var: float = 1e-14):
    """The pinned map of the twin's bow ``b (1 - x²)``: ``h(x) = -b x²``."""
    return PotentiometerMap(c=(-b,), cov=((var,),), x_lo=x_lo, x_hi=x_hi)


@pytest.fixture(scope="module")
def logs():
    """The 'drive' experiment (springs over 0..25 mm, |x| up to 0.83) on the nominal robot,
    with the sensors' bows :data:`BOW`: noiseless, and with the spec's noise and ADC."""
    robot = truth_params(P, None)
    errors = SensorErrors(pot_bow=BOW, incl_bias=np.zeros(2), force_gain=np.ones(3))
    return {
        name: simulate_log("drive", robot, cfg, seed=3, duration=2.0, sensor_errors=errors)
        for name, cfg in (("noiseless", SensorConfig.noiseless()), ("spec", SPEC_SENSORS))
    }


def batch(p, log):
    q_m, n_SA, n_SB = (
        log[["q_m1", "q_m2"]].to_numpy(),
        log["n_SA"].to_numpy(),
        log["n_SB"].to_numpy(),
    )
    return estimate_kinematics(p, q_m, n_SA, n_SB)


def online(p, log):
    return OnlineEstimator(p).step_many(*(log[c].to_numpy() for c in INPUTS))


def rms_error(P_Cn, log):
    truth = log[["true_P_Cn_x", "true_P_Cn_y", "true_P_Cn_z"]].to_numpy()
    return float(np.sqrt(np.mean(np.sum((P_Cn - truth) ** 2, axis=1))))


def test_an_uncalibrated_set_leaves_the_readings_as_they_are_bit_for_bit(logs):
    """The default set (no map) and a 'calibrated' set whose map is zero give the same bits,
    batch and online: the correction ``reading - x² (0 + x (0 + ...))`` is the reading.  (That
    the default path is main's, bit for bit, was checked on this log against main's tree, and
    the existing suites pin their numbers.)"""
    zero = PotentiometerMap(c=(0.0, 0.0), cov=((0.0, 0.0), (0.0, 0.0)))
    pz = calibrated(zero, zero)
    assert model(pz).pot_calibrated == (1.0, 1.0) and model(P).pot_calibrated == (0.0, 0.0)
    for log in logs.values():
        ref, got = batch(P, log), batch(pz, log)
        for name in ref._fields:
            assert getattr(ref, name).tobytes() == getattr(got, name).tobytes(), name
        assert online(P, log).tobytes() == online(pz, log).tobytes()


def test_the_right_map_removes_the_bow_from_the_batch_and_online_estimates(logs):
    """Noiseless sensors: the bows left 158 µm RMS in ``P_Cn`` (measured); the exact map
    leaves 0.27 µm (the map's second-order ``2b²/R`` and the chain's rounding).  Asserted: a
    factor of 50.  With the spec's noise and ADC the bow's part goes and the noise's stays
    (183 -> 93 µm; asserted: below 0.75 times).  (With the map pinned at mid-range instead,
    its mid-range offset ``b`` stayed in every corrected reading: 240 µm against 158.)"""
    log = logs["noiseless"]
    pc = calibrated(bow_map(BOW[0]), bow_map(BOW[1]))
    err = {}
    for name, p in (("uncal", P), ("cal", pc)):
        e = batch(p, log)
        o = online(p, log)
        np.testing.assert_array_equal(o[:, P_CN], e.P_Cn)  # online = batch, bit for bit
        err[name] = rms_error(e.P_Cn, log)
    assert err["uncal"] > 80e-6 and err["cal"] < err["uncal"] / 50, err
    log = logs["spec"]
    e_unc, e_cal = rms_error(batch(P, log).P_Cn, log), rms_error(batch(pc, log).P_Cn, log)
    assert e_cal < 0.75 * e_unc, (e_unc, e_cal)


def test_the_flag_marks_exactly_the_rows_outside_the_calibrated_range(logs):
    """Maps calibrated over ``|x| <= 0.7`` (21 mm) and ``-0.2 <= x <= 0.75``: the rows whose
    reading is beyond its map's range are flagged, batch and online, and keep the estimates of
    the same polynomial over the whole range (the extrapolation); a NaN reading is not
    'outside' (it is a non-finite input)."""
    log = logs["spec"].copy()
    narrow = calibrated(bow_map(BOW[0], -0.7, 0.7), bow_map(BOW[1], -0.2, 0.75))
    wide = calibrated(bow_map(BOW[0]), bow_map(BOW[1]))
    k = int(np.flatnonzero(~narrow.sensors.pot[1].outside(log["n_SB"].to_numpy()))[0])
    log.loc[k, "n_SA"] = np.nan  # (a row whose n_SB is inside)
    a, b = log["n_SA"].to_numpy(), log["n_SB"].to_numpy()
    expected = narrow.sensors.pot[0].outside(a) | narrow.sensors.pot[1].outside(b)
    assert 100 < expected.sum() < len(log) - 100 and not expected[k]
    e_n, e_w = batch(narrow, log), batch(wide, log)
    assert np.array_equal((e_n.flags & OUTSIDE) != 0, expected)
    assert not np.any(e_w.flags & OUTSIDE)
    np.testing.assert_array_equal(e_n.P_Cn, e_w.P_Cn)
    np.testing.assert_array_equal(e_n.flags & ~OUTSIDE, e_w.flags)
    o = online(narrow, log)
    assert np.array_equal((o[:, -1].astype(np.int64) & OUTSIDE) != 0, expected)
    assert np.all(np.isfinite(e_n.P_Cn[expected]))  # kept: a warning only


def test_a_calibrated_set_round_trips_through_its_file_and_an_uncalibrated_one_has_no_table(
    tmp_path,
):
    pc = calibrated(bow_map(BOW[0], -0.9, 0.8), PotentiometerMap())
    text = dump_params(pc)
    assert "[sensors.pot_A]" in text and "pot_B" not in text
    f = tmp_path / "cal.toml"
    f.write_text(text)
    back = load_params(f)
    assert back == pc and model(back) == model(pc)
    assert "[sensors" not in dump_params(P)  # nominal.toml and its digest stay as they were
    m = model(pc)
    assert m.pot_c[:5] == (-BOW[0], 0.0, 0.0, 0.0, 0.0) and m.pot_c[5:] == (0.0,) * 5
    assert m.pot_x_lo == (-0.9, -1.0) and m.pot_x_hi == (0.8, 1.0) and m.pot_R == (R, R)


TABLE = "[sensors.pot_A]\nc = [-6e-05]\ncov = [[1e-14]]\nx_lo = -0.9\nx_hi = 0.9\nR = 0.03\n"


@pytest.mark.parametrize(
    ("change", "name", "words"),
    [
        (("x_lo = -0.9", "x_lo = -0.9\nnoise = 1.0"), "sensors.pot_A", "unknown ['noise']"),
        (("cov = [[1e-14]]", "cov = [[1e-14, 0.0]]"), "sensors.pot_A", "cov has shape"),
        (("c = [-6e-05]", "c = [-0.06]"), "sensors.pot_A", "exceeds the plausible"),
        (("R = 0.03", "R = 30.0"), "sensors.pot_A.R", "probably in mm"),
        (("x_hi = 0.9", "x_hi = 1.5"), "sensors.pot_A", "-1 <= x_lo < x_hi <= 1"),
        (("[sensors.pot_A]", "[sensors.pot_C]"), "sensors.pot_C", "unknown key"),
    ],
)
def test_a_bad_sensors_table_is_one_line_naming_it(tmp_path, capsys, change, name, words):
    f = tmp_path / "bad.toml"
    f.write_text(dump_params(P) + "\n" + TABLE.replace(*change))
    with pytest.raises(ParameterError) as info:
        load_params(f)
    assert info.value.name == name and words in info.value.reason, str(info.value)
    assert "\n" not in str(info.value)
    assert main(["params", "check", str(f)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and words in err[0], err


def test_params_show_and_check_a_calibrated_file(tmp_path, capsys):
    f = tmp_path / "cal.toml"
    f.write_text(dump_params(P) + "\n" + TABLE)
    assert main(["params", "check", str(f)]) == 0
    assert capsys.readouterr().out.strip() == "ok"
    assert main(["params", "show", str(f)]) == 0
    out = capsys.readouterr().out
    assert "[sensors.pot_A]" in out and "[sensors.pot_B]" not in out and "-6e-05" in out
    assert main(["params", "show"]) == 0
    assert "[sensors" not in capsys.readouterr().out


def test_uhp_estimate_uses_the_calibrated_file(logs, tmp_path, capsys):
    log = logs["spec"][list(INPUTS)]
    path = tmp_path / "run.csv"
    uhp_io.write_log(log, path)
    pc = calibrated(bow_map(BOW[0], -0.5, 0.5), bow_map(BOW[1]))
    params = tmp_path / "calibrated.toml"
    params.write_text(dump_params(pc))
    out_path = tmp_path / "est.csv"
    assert main(["estimate", str(path), "-o", str(out_path), "--params", str(params)]) == 0
    summary = capsys.readouterr().out
    got = uhp_io.read_log(out_path)
    ref = batch(pc, log)
    P_Cn = got[["P_Cn_x", "P_Cn_y", "P_Cn_z"]].to_numpy()
    np.testing.assert_allclose(P_Cn, ref.P_Cn, rtol=0, atol=1e-12)  # (the CSV round trip)
    n_out = int(np.count_nonzero(ref.flags & OUTSIDE))
    assert n_out > 0 and np.count_nonzero(got["flag"].to_numpy() & OUTSIDE) == n_out
    assert "OUTSIDE_POT_CALIBRATION" in summary
    assert not np.allclose(P_Cn, batch(P, log).P_Cn, rtol=0, atol=1e-9)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_c_equals_python_online_with_a_calibrated_map_across_the_range_and_beyond(
    logs, monkeypatch, tmp_path
):
    """A K = 5 map over ``|x| <= 0.6`` on the twin's log and on readings swept from -36 mm to
    +36 mm (beyond the range: extrapolated, flagged, then the springs over range): the C
    library's bits are the Python online estimator's."""
    from uhp.export.cestimator import CEstimator

    monkeypatch.setenv("UHP_CACHE_DIR", str(tmp_path))
    cov = np.diag([4.0, 2.0, 1.0, 0.5]) * 1e-12
    m_A = PotentiometerMap(c=(-50e-6, 8e-6, 6e-6, -3e-6), cov=cov, x_lo=-0.6, x_hi=0.6)
    m_B = PotentiometerMap(c=(30e-6, 0.0, -9e-6), cov=np.eye(3) * 1e-12, x_lo=-0.7, x_hi=0.5)
    pc = calibrated(m_A, m_B)
    log = logs["spec"]
    cols = [log[c].to_numpy() for c in INPUTS]
    sweep = np.linspace(-1.2 * R, 1.2 * R, 400)
    n = len(cols[0])
    cols = [
        np.concatenate([cols[0], cols[0][-1] + 1e-3 * np.arange(1, 401)]),
        np.concatenate([cols[1], np.zeros(400)]),
        np.concatenate([cols[2], np.zeros(400)]),
        np.concatenate([cols[3], sweep]),
        np.concatenate([cols[4], -0.5 * sweep]),
    ]
    ref = OnlineEstimator(pc).step_many(*cols)
    got = CEstimator(pc).step_many(*cols)
    np.testing.assert_array_equal(got, ref)
    flags = ref[:, -1].astype(np.int64)
    assert np.count_nonzero(flags[n:] & OUTSIDE) > 100 and np.count_nonzero(flags[:n] & OUTSIDE)
    assert not np.array_equal(ref, OnlineEstimator(P).step_many(*cols))


def test_the_calibrated_bow_part_is_the_maps_standard_error_propagated(logs):
    """Potentiometer A calibrated with a map of a given covariance, B not.  A's bow part of
    ``P_Cn`` (the total less B's datasheet band, which a zero-variance map of A isolates) is
    (a) the variance of the estimates over 400 draws of A's coefficients, within the draws'
    scatter (χ² with 400 degrees: 7 % per row; 25 % allowed per row, 10 % pooled), and (b) to
    first order the estimate's slope in ``n_SA`` times :meth:`PotentiometerMap.std` at the
    reading.  The default set's bow part is the datasheet's, as before."""
    log = logs["spec"].iloc[::50].reset_index(drop=True)  # 40 rows across the springs' range
    cov = np.array([[4.0, -1.0, 0.5], [-1.0, 2.0, 0.2], [0.5, 0.2, 1.0]]) * 1e-12
    m_A = PotentiometerMap(c=(-50e-6, 5e-6, 3e-6), cov=cov, x_lo=-0.9, x_hi=0.9)
    t, q = log["t"].to_numpy(), log[["q_m1", "q_m2"]].to_numpy()
    a, b = log["n_SA"].to_numpy(), log["n_SB"].to_numpy()

    def bow(p):
        return uncertainty_parts(p, t, q, a, b, force=None).bow[:, :3]

    bow_cal = bow(calibrated(m_A, PotentiometerMap()))
    bow_unc = bow(P)
    bow_B = bow(calibrated(bow_map(0.0, var=0.0), PotentiometerMap()))  # A's std is zero
    part_A = bow_cal - bow_B
    np.testing.assert_array_equal(bow(calibrated(PotentiometerMap(), PotentiometerMap())), bow_unc)
    # (a) Monte Carlo over A's coefficients.
    rng = np.random.default_rng(7)
    draws = rng.multivariate_normal(np.asarray(m_A.c), cov, size=400)
    est = np.stack(
        [batch(calibrated(dataclasses.replace(m_A, c=tuple(c)), PotentiometerMap()), log).P_Cn
         for c in draws]
    )  # fmt: skip
    mc = est.var(axis=0, ddof=1)
    big = part_A > 1e-3 * part_A.max()
    assert big.sum() >= 30  # (n_SA moves P_Cn_x; y and z hardly)
    np.testing.assert_allclose(mc[big], part_A[big], rtol=0.25)
    pooled = mc[big].sum() / part_A[big].sum()
    assert abs(pooled - 1.0) < 0.1, pooled
    # (b) First order: the slope of P_Cn in n_SA times the map's standard error at the reading
    # (the slope in the reading over dn/dreading = 1 - h'(x)/R, 0.3 % here).
    J = reading_jacobian(calibrated(m_A, PotentiometerMap()), q, a, b)[:, :3, 2]
    x = a / R
    dh = sum(k * c * x ** (k - 1) for k, c in enumerate(m_A.c, start=2))
    first = (J / (1.0 - dh / R)[:, None] * m_A.std(x)[:, None]) ** 2
    np.testing.assert_allclose(part_A, first, rtol=1e-3, atol=1e-3 * float(first.max()))
    # The map's band is far below the datasheet's (a few µm against 60 µm/√3 (1 - x²)).
    assert part_A[:, 0].sum() < 0.01 * (bow_unc - bow_B)[:, 0].sum()  # (x: what n_SA moves)
    assert math.isfinite(float(part_A.sum()))
