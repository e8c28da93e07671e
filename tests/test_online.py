"""The online estimator: equal to the batch path, causal, and never upset by a bad sample."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import NOMINAL, angles, fractions, on_sphere, workspace_xy
from uhp.estimators.differentiator import TrackingFilter
from uhp.estimators.online import COLUMNS, OnlineEstimator, online_config
from uhp.logs import files as uhp_io
from uhp.model import drive
from uhp.model.flags import Flag
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.truth import truth_params

INPUTS = ("t", "q_m1", "q_m2", "n_SA", "n_SB")


def make_twin_log() -> pd.DataFrame:
    """3 s of the whole experiment on truth robot 0, sensors of spec §6."""
    log = simulate_log("whole", truth_params(NOMINAL, 0), SPEC_SENSORS, duration=3.0)
    return log[list(INPUTS)].copy()


@pytest.fixture(scope="module")
def twin_log() -> pd.DataFrame:
    return make_twin_log()


def spoil(log: pd.DataFrame) -> pd.DataFrame:
    """Bad rows of every kind, in time order: bad inputs, a gap, a repeat, jitter, NaN time."""
    bad = log.copy()
    t = bad["t"].to_numpy().copy()
    bad.loc[400, "q_m1"] = np.nan
    bad.loc[401, "n_SB"] = np.inf
    bad.loc[650, "n_SA"] = 0.5  # beyond the stroke
    bad.loc[700, ["q_m1", "q_m2"]] = [-20.0, 20.0]  # no pose on the sphere
    t[1200:] += 0.0237  # a gap of 23.7 periods
    t[1500] = t[1499]  # a repeated time stamp (the row after it continues the grid)
    t[1700] = t[1699] + 0.4e-3  # jitter: a sample off the grid
    t[1900] = np.nan
    t[2300:] += 0.0101  # another gap, shorter than the filters' settling
    bad["t"] = t
    return bad


def batch(log: pd.DataFrame, force: str) -> pd.DataFrame:
    out, _ = uhp_io.estimate_log(
        NOMINAL, log, force=force, causal=True, velocity="tracking", dt=1e-3, rates=True
    )
    return out


def online(log: pd.DataFrame, force: str) -> np.ndarray:
    est = OnlineEstimator(NOMINAL, dt=1e-3, force=force)
    return est.step_many(*(log[c].to_numpy() for c in INPUTS))


def assert_equal_to_batch(b: pd.DataFrame, o: np.ndarray) -> None:
    """The required agreement: ``|online - batch| <= 1e-12 (1 + |batch|)``, identical flags."""
    for j, name in enumerate(COLUMNS):
        ref = b[name].to_numpy(dtype=float)
        if name == "flag":
            np.testing.assert_array_equal(o[:, j].astype(np.int64), ref.astype(np.int64))
            continue
        np.testing.assert_array_equal(np.isnan(o[:, j]), np.isnan(ref), err_msg=name)
        ok = ~np.isnan(ref)
        err = np.abs(o[ok, j] - ref[ok]) / (1.0 + np.abs(ref[ok]))
        assert err.max(initial=0.0) <= 1e-12, f"{name}: {err.max():.3g}"


def test_columns_are_the_spec_estimates_the_rates_and_the_flag():
    assert COLUMNS == (*uhp_io.ESTIMATE_COLUMNS[:-1], *uhp_io.RATE_COLUMNS, "flag")
    assert OnlineEstimator.columns == COLUMNS


@pytest.mark.parametrize("force", ["momentum", "inverse-dynamics"])
def test_online_equals_batch_on_a_twin_log_with_bad_rows_and_gaps(twin_log, force):
    log = spoil(twin_log)
    b, o = batch(log, force), online(log, force)
    assert_equal_to_batch(b, o)
    flags = o[:, -1].astype(np.int64)
    # every kind of bad row is there, named by its cause
    for row, cause in [
        (400, Flag.NON_FINITE_INPUT), (650, Flag.SPRING_OVER_RANGE),
        (700, Flag.OUTSIDE_WORKSPACE), (1200, Flag.TIME_GAP), (1500, Flag.TIME_REPEAT),
        (1700, Flag.TIME_JITTER), (1900, Flag.NON_FINITE_TIME), (2300, Flag.TIME_GAP),
    ]:  # fmt: skip
        assert flags[row] & cause, (row, cause)
    # most of the log has a force estimate
    assert np.mean(np.isfinite(o[:, COLUMNS.index("F_Cn_est_x")])) > 0.6


@pytest.mark.parametrize("force", ["momentum", "inverse-dynamics"])
def test_a_restart_is_flagged_for_exactly_as_long_as_it_needs(twin_log, force):
    log = twin_log.copy()
    log.loc[1000:, "t"] += 0.05  # a gap at row 1000
    o = online(log, force)
    flags = o[:, -1].astype(np.int64)
    cfg = online_config(force=force)
    n_settle, n_obs = int(cfg.n_settle), int(cfg.obs_settle)
    unavailable = np.flatnonzero(flags & Flag.DERIVATIVE_UNAVAILABLE)
    np.testing.assert_array_equal(
        unavailable, np.r_[np.arange(n_settle), 1000 + np.arange(n_settle)]
    )
    transient = np.flatnonzero(flags & Flag.OBSERVER_TRANSIENT)
    expected = (
        np.r_[n_settle + np.arange(n_obs), 1000 + n_settle + np.arange(n_obs)]
        if force == "momentum"
        else np.array([], dtype=int)
    )
    np.testing.assert_array_equal(transient, expected)
    assert np.all(np.isfinite(o[flags == 0, :-1]))


def test_a_skipped_sample_neither_corrupts_nor_advances_the_state(twin_log):
    # A repeated row, a jittered row and a bad row between good ones: every other row's
    # output is the one of the log without them, bit for bit.
    clean = twin_log.iloc[:1500].reset_index(drop=True)
    extra = clean.iloc[[700, 900]].copy()
    extra.loc[900, "t"] += 0.3e-3  # jitter after row 900
    junk = clean.iloc[[1100]].copy()
    junk["n_SA"] = np.nan  # a bad reading at row 1100's time
    log = pd.concat([clean, extra, junk]).sort_values("t", kind="stable")
    is_extra = np.r_[np.zeros(len(clean), bool), np.ones(3, bool)][
        np.argsort(np.r_[clean["t"], extra["t"], junk["t"]], kind="stable")
    ]
    o_clean, o = online(clean, "momentum"), online(log.reset_index(drop=True), "momentum")
    np.testing.assert_array_equal(o[~is_extra, :-1], o_clean[:, :-1])
    # the flags too, but for the row after the jittered one, whose own step is short
    after_jitter = np.flatnonzero(is_extra)[1] + 1
    kept = np.flatnonzero(~is_extra)
    same = kept != after_jitter
    np.testing.assert_array_equal(o[kept[same], -1], o_clean[same, -1])
    assert o[after_jitter, -1] == o_clean[~same, -1][0] + Flag.TIME_JITTER
    assert np.all(o[is_extra, -1].astype(int) & (Flag.TIME_REPEAT | Flag.TIME_JITTER | 1))


def test_step_is_step_many_and_reuses_one_buffer(twin_log):
    log = spoil(twin_log).iloc[1150:1750]
    est = OnlineEstimator(NOMINAL)
    block = est.step_many(*(log[c].to_numpy() for c in INPUTS))
    est.reset()
    first = est.step(*log.iloc[0][list(INPUTS)])
    rows = [first.copy()]
    for r in log.iloc[1:][list(INPUTS)].itertuples(index=False):
        out = est.step(*r)
        assert out is first  # the same buffer, overwritten
        rows.append(out.copy())
    np.testing.assert_array_equal(np.array(rows), block)
    est.reset()  # reset starts over: the same outputs again
    np.testing.assert_array_equal(est.step_many(*(log[c].to_numpy() for c in INPUTS)), block)


def test_step_never_raises_and_names_every_bad_input():
    est = OnlineEstimator(NOMINAL)
    junk = [np.nan, np.inf, -np.inf, 1e300, -1e300, 0.0, 5e-324]
    rng = np.random.default_rng(3)
    for k in range(400):
        args = [junk[i] if rng.uniform() < 0.5 else rng.normal() * 0.01 for i in rng.integers(
            0, len(junk), 5)]  # fmt: skip
        args[0] = k * 1e-3 if rng.uniform() < 0.5 else args[0]
        out = est.step(*args)
        flag = int(out[-1])
        if not np.all(np.isfinite(out[:3])):
            assert flag & int(Flag.NON_FINITE_INPUT | Flag.SPRING_OVER_RANGE
                              | Flag.OUTSIDE_WORKSPACE | Flag.NOT_CONVERGED)  # fmt: skip
        if flag == 0:
            assert np.all(np.isfinite(out))


def test_bad_settings_are_refused_with_their_name():
    for kwargs, word in [
        ({"dt": 0.0}, "dt"), ({"dt": np.nan}, "dt"), ({"gain": -1.0}, "gain"),
        ({"gain": np.inf}, "gain"), ({"force": "magic"}, "force"),
        ({"gap_tolerance": 0.7}, "tolerance"),
    ]:  # fmt: skip
        with pytest.raises(ValueError, match=word):
            OnlineEstimator(NOMINAL, **kwargs)
    with pytest.raises(ValueError, match="same length"):
        OnlineEstimator(NOMINAL).step_many([0.0, 1e-3], [0.0], [0.0], [0.0], [0.0])


def test_the_rates_follow_the_true_motion(twin_log):
    # Independent of the batch path: the tracking filter's rate against the truth's.
    log = simulate_log("whole", truth_params(NOMINAL, None), SPEC_SENSORS, duration=3.0)
    o = online(log, "momentum")
    ad = o[:, COLUMNS.index("alpha_dot")]
    ok = np.isfinite(ad)
    true_ad = np.gradient(log["true_alpha"].to_numpy(), log["t"].to_numpy())
    lag = TrackingFilter().frequency_response(np.array([0.5]), 1e-3)  # the motion is slow
    assert abs(lag[0]) == pytest.approx(1.0, abs=1e-3)
    err = ad[ok] - true_ad[ok]
    assert np.sqrt(np.mean(err**2)) < 0.05 * np.sqrt(np.mean(true_ad[ok] ** 2)) + 2e-3


@settings(max_examples=25)
@given(st.lists(st.tuples(fractions, angles), min_size=100, max_size=140), st.integers(0, 99))
def test_online_equals_batch_over_the_workspace(poses, seed):
    p = NOMINAL
    rng = np.random.default_rng(seed)
    P = np.array([on_sphere(p, workspace_xy(r, th)) for r, th in poses])
    q_m = rng.uniform(-1.5, 1.5, (len(P), 2))
    n = drive.spring_elongations(p, P, q_m)
    log = pd.DataFrame(
        {"t": np.arange(len(P)) * 1e-3, "q_m1": q_m[:, 0], "q_m2": q_m[:, 1],
         "n_SA": n[:, 0], "n_SB": n[:, 1]}
    )  # fmt: skip
    log.loc[rng.integers(0, len(P)), "n_SA"] = np.nan
    for force in ("momentum", "inverse-dynamics"):
        assert_equal_to_batch(batch(log, force), online(log, force))


def test_uhp_estimate_online_writes_what_the_estimator_gives(tmp_path, twin_log, capsys):
    from uhp.cli import main

    log = spoil(twin_log).iloc[:1400]
    log["note"] = "kept"
    src, out = tmp_path / "log.parquet", tmp_path / "online.parquet"
    uhp_io.write_log(log, src)
    assert main(["estimate", str(src), "--online", "-o", str(out)]) == 0
    got = uhp_io.read_log(out)
    assert list(got.columns) == [*log.columns, *COLUMNS]
    assert list(got["note"]) == ["kept"] * len(log)
    ref, _ = uhp_io.estimate_log_online(NOMINAL, log)  # dt: the log's own median step
    np.testing.assert_array_equal(got[list(COLUMNS)].to_numpy(), ref[list(COLUMNS)].to_numpy())
    np.testing.assert_allclose(ref[list(COLUMNS)], online(log, "momentum"), rtol=1e-9, atol=1e-9)
    assert "online" in capsys.readouterr().out
    assert main(["estimate", str(src), "--online", "--causal", "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--online" in err[0]
