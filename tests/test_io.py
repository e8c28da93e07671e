"""Tests of :mod:`uhp.logs.files`: log round trips, pass-through, row integrity, flags and
errors."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uhp.estimators.estimate import estimate_kinematics
from uhp.logs import files as uhp_io
from uhp.model.drive import drive_state
from uhp.model.flags import Flag
from uhp.model.pantograph import J_Tr, P_Tr_from_angles
from uhp.model.params import nominal

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "src" / "uhp" / "data" / "example_synthetic.csv"
GENERATOR = ROOT / "scripts" / "make_example_log.py"

# The spec §8 estimate columns, written out here independently of uhp.logs.files.ESTIMATE_COLUMNS.
SPEC_ESTIMATES = [
    "P_Tr_x", "P_Tr_y", "P_Tr_z", "n_SC", "n_SD", "T_A", "T_B", "T_C", "T_D",
    "F_Tr_x", "F_Tr_y", "F_Tr_z", "tau_S1", "tau_S2", "alpha", "phi1", "phi2", "phi3",
    "P_H_x", "P_H_y", "P_H_z", "P_Cn_x", "P_Cn_y", "P_Cn_z",
    "F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z", "flag",
]  # fmt: skip
FLOAT_ESTIMATES = SPEC_ESTIMATES[:-1]
# The per-row (kinematic and drive) estimates; F_Cn_est depends on the neighbouring rows.
ROW_ESTIMATES = SPEC_ESTIMATES[:-4]


@pytest.fixture(scope="module")
def p():
    return nominal()


@pytest.fixture(scope="module")
def generator():
    spec = importlib.util.spec_from_file_location("make_example_log", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def example():
    return uhp_io.read_log(SHIPPED)


@pytest.fixture
def good(example):
    """The example's good rows (at the springs' equilibrium), a fresh copy per test."""
    return example[example["note"] == "synthetic"].reset_index(drop=True).copy()


def _frame(n: int = 6, seed: int = 0) -> pd.DataFrame:
    """A log of awkward values: full-precision floats, extremes, NaN, inf, ints, text."""
    rng = np.random.default_rng(seed)
    df = pd.DataFrame(
        {
            "t": np.arange(n) / 1000.0,
            "q_m1": rng.normal(size=n) * 3.0,
            "q_m2": rng.normal(size=n) * 3.0,
            "n_SA": rng.normal(size=n) * 0.01,
            "n_SB": rng.normal(size=n) * 0.01,
        }
    )
    df.loc[1, "n_SA"] = np.nan
    df.loc[2, "q_m1"] = -np.inf
    df.loc[3, "n_SB"] = 5e-324  # smallest subnormal
    df.loc[4, "q_m2"] = 1.7976931348623157e308
    df["tau_m1"] = rng.normal(size=n)
    df["counter"] = np.arange(n, dtype=np.int64) * 7
    df["label"] = [f"row {i}, with comma" for i in range(n)]
    return df


# --------------------------------------------------------------------------------------------
# the shipped example


# The regenerated example is compared as parsed frames, not byte for byte: on another CPU (other
# SIMD paths in NumPy and libm) a value can round differently, and its shortest repr then differs
# in the last digits (measured: q_m2 by 1 ulp, 2.2e-16 rad, and n_SB by 3.5e-18 m, both in row
# 839).  rtol = 1e-12 is ~4500 ulps, far above such rounding (1e-15 relative) and far below what
# any change of the model, the parameters or the generator makes; atol = 1e-15 only serves
# values that are exactly zero in one file (the F_Cn columns).
EXAMPLE_RTOL = 1e-12
EXAMPLE_ATOL = 1e-15


def _assert_same_log(fresh: pd.DataFrame, shipped: pd.DataFrame) -> None:
    """Same columns, rows and coercions; non-float columns identical, floats within tolerance."""
    assert list(fresh.columns) == list(shipped.columns)
    assert len(fresh) == len(shipped)
    assert fresh.attrs == shipped.attrs
    for c in fresh.columns:
        a, b = fresh[c], shipped[c]
        assert a.dtype == b.dtype, c
        if a.dtype.kind == "f":
            np.testing.assert_allclose(
                a.to_numpy(), b.to_numpy(), rtol=EXAMPLE_RTOL, atol=EXAMPLE_ATOL, err_msg=c
            )
        else:
            pd.testing.assert_series_equal(a, b, check_exact=True)


def test_example_file_is_reproduced_by_its_generator(generator, tmp_path):
    fresh = tmp_path / uhp_io.EXAMPLE_LOG
    uhp_io.write_log(generator.make_example_frame(), fresh)
    try:
        _assert_same_log(uhp_io.read_log(fresh), uhp_io.read_log(SHIPPED))
    except AssertionError as exc:
        raise AssertionError(
            "src/uhp/data/example_synthetic.csv is stale: run scripts/make_example_log.py"
        ) from exc


@pytest.mark.parametrize("change", ["float", "text", "row", "column"])
def test_a_stale_example_file_is_caught(example, tmp_path, change):
    """The comparison above still fails for a real change: a value off by 1e-9 relative (a
    change of the model or of a parameter's last printed digit is larger), an edited note,
    a missing row or column."""
    stale = example.copy()
    if change == "float":
        stale.loc[500, "q_m2"] *= 1.0 + 1e-9
    elif change == "text":
        stale.loc[3, "note"] = "synthetic!"
    elif change == "row":
        stale = stale.iloc[:-1]
    else:
        stale = stale.drop(columns=["incl_x"])
    # Both through the same round trip, so that only the change differs (the shipped file's
    # 'ERR' cell is written back as NaN, without its coercion).
    same, path = tmp_path / "same.csv", tmp_path / "stale.csv"
    uhp_io.write_log(example, same)
    uhp_io.write_log(stale, path)
    reference = uhp_io.read_log(same)
    _assert_same_log(uhp_io.read_log(same), reference)
    with pytest.raises(AssertionError):
        _assert_same_log(uhp_io.read_log(path), reference)


def test_example_is_labelled_synthetic_and_shape(example):
    assert "synthetic" in SHIPPED.name
    assert len(example) == 1007
    notes = example["note"]
    assert (notes.iloc[:1001] == "synthetic").all()
    assert notes.iloc[1001:].str.startswith("bad row:").all()
    assert example["t"].iloc[1000] == 10.0
    assert example.attrs["coerced"] == {"n_SB": 1}  # the 'ERR' cell


def test_example_good_rows_obey_the_dynamics(p, good):
    out, counts = uhp_io.estimate_log(p, good)
    assert counts[Flag.NON_FINITE_INPUT] == 0 and (out["flag"] == 0).all()
    # The exact inclinometer columns give the pose independently of the drive's forward solve.
    alpha, phi1 = out["incl_y"].to_numpy(), -out["incl_x"].to_numpy()
    # 1e-12 rad: the forward solve's residual (~1e-15 m) plus rounding of the generator.
    np.testing.assert_allclose(out["alpha"], alpha, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["phi1"], phi1, rtol=0, atol=1e-12)
    # The springs supply what the Pantograph's motion needs: J_Trᵀ F_Tr = M q̈ + C q̇ + G,
    # with q̇, q̈ by finite differences of the inclinometer's pose (an independent route).
    P_Tr = P_Tr_from_angles(p, alpha, phi1)
    q_m = good[["q_m1", "q_m2"]].to_numpy()
    F_Tr = drive_state(p, P_Tr, q_m).F_Tr
    Q = np.einsum("nij,ni->nj", J_Tr(p, alpha, phi1), F_Tr)
    dt = float(np.diff(good["t"]).mean())
    q = np.stack([alpha, phi1], -1)
    qd = (q[2:] - q[:-2]) / (2 * dt)
    qdd = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt**2
    from uhp.model.dynamics import inverse_dynamics

    # central differences at 100 Hz of a 0.2 Hz motion: O((w dt)²) ~ 2e-5 relative
    np.testing.assert_allclose(Q[1:-1], inverse_dynamics(p, q[1:-1], qd, qdd), atol=2e-4)
    # the user does not touch the handle, and the reference force sensor says so
    assert (good[["F_Cn_x", "F_Cn_y", "F_Cn_z"]] == 0).all(axis=None)
    r = np.hypot(out["P_Tr_x"], out["P_Tr_y"])
    # P_Tr circles at 30 mm (spec §7's drive gives "≈ 31 mm"; the model's equilibrium 30.3 mm)
    assert np.all(np.abs(r - 0.030) < 1e-4)


EXPECTED_BAD = {
    "n_SA missing": Flag.NON_FINITE_INPUT,
    "q_m1 infinite": Flag.NON_FINITE_INPUT,
    "'ERR'": Flag.NON_FINITE_INPUT,
    "beyond the 30 mm spring stroke": Flag.SPRING_OVER_RANGE,
    "no pose of P_Tr on the sphere": Flag.OUTSIDE_WORKSPACE,
    "beyond the workspace disc": Flag.OUTSIDE_WORKSPACE,
}


def test_example_bad_rows_get_their_flags(p, example):
    out, _ = uhp_io.estimate_log(p, example)
    bad = out.iloc[1001:]
    assert len(bad) == len(EXPECTED_BAD)
    for key, flag in EXPECTED_BAD.items():
        row = bad[bad["note"].str.contains(key, regex=False)]
        assert len(row) == 1, key
        assert row["flag"].iloc[0] == flag, (key, Flag(int(row["flag"].iloc[0])))
        assert row[FLOAT_ESTIMATES].isna().all(axis=None), key


def test_example_log_context_manager_points_at_the_shipped_file():
    with uhp_io.example_log() as path:
        assert path.read_bytes() == SHIPPED.read_bytes()


# --------------------------------------------------------------------------------------------
# round trips and pass-through


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".pq", ".CSV"])
def test_round_trip_is_exact(tmp_path, suffix):
    df = _frame()
    path = tmp_path / f"log{suffix}"
    uhp_io.write_log(df, path)
    back = uhp_io.read_log(path)
    pd.testing.assert_frame_equal(back, df, check_exact=True)


def test_round_trip_of_estimates_is_exact(p, good, tmp_path):
    out, _ = uhp_io.estimate_log(p, good)
    for name in ("est.csv", "est.parquet"):
        uhp_io.write_log(out, tmp_path / name)
        pd.testing.assert_frame_equal(uhp_io.read_log(tmp_path / name), out, check_exact=True)


def test_unknown_and_optional_columns_pass_through_in_order(p, good):
    df = good[["n_SB", "q_m2", "t", "n_SA", "q_m1"]].copy()
    df.insert(0, "zeta", np.linspace(-1.0, 1.0, len(df)))
    df.insert(3, "my column", [f"s{i}" for i in range(len(df))])
    df["tau_m1"] = 0.25
    df["F_Cn_z"] = -1.5
    df["flags_of_my_own"] = np.arange(len(df)) % 3
    out, _ = uhp_io.estimate_log(p, df)
    assert list(out.columns) == [*df.columns, *SPEC_ESTIMATES]
    pd.testing.assert_frame_equal(out[list(df.columns)], df, check_exact=True)


def test_estimates_to_frame_names_and_maps_every_field(p, good):
    q_m = good[["q_m1", "q_m2"]].to_numpy()
    est = estimate_kinematics(p, q_m, good["n_SA"].to_numpy(), good["n_SB"].to_numpy())
    frame = uhp_io.estimates_to_frame(est)
    assert list(frame.columns) == SPEC_ESTIMATES
    assert frame["flag"].dtype == np.int64
    expected = {
        "P_Tr_x": est.P_Tr[:, 0], "P_Tr_y": est.P_Tr[:, 1], "P_Tr_z": est.P_Tr[:, 2],
        "n_SC": est.n_S[:, 2], "n_SD": est.n_S[:, 3],
        "T_A": est.T[:, 0], "T_B": est.T[:, 1], "T_C": est.T[:, 2], "T_D": est.T[:, 3],
        "F_Tr_x": est.F_Tr[:, 0], "F_Tr_y": est.F_Tr[:, 1], "F_Tr_z": est.F_Tr[:, 2],
        "tau_S1": est.tau_S[:, 0], "tau_S2": est.tau_S[:, 1],
        "alpha": est.alpha, "phi1": est.phi1, "phi2": est.phi2, "phi3": est.phi3,
        "P_H_x": est.P_H[:, 0], "P_H_y": est.P_H[:, 1], "P_H_z": est.P_H[:, 2],
        "P_Cn_x": est.P_Cn[:, 0], "P_Cn_y": est.P_Cn[:, 1], "P_Cn_z": est.P_Cn[:, 2],
        "F_Cn_est_x": np.nan, "F_Cn_est_y": np.nan, "F_Cn_est_z": np.nan,
        "flag": est.flags,
    }  # fmt: skip
    for name, values in expected.items():
        np.testing.assert_array_equal(
            frame[name].to_numpy(), np.broadcast_to(values, len(frame)), err_msg=name
        )


def test_existing_estimate_columns_are_replaced_with_a_warning(p, good):
    df = good.iloc[:5].copy()
    df["P_Tr_x"] = 99.0
    df["flag"] = -1
    with pytest.warns(uhp_io.ReplacedColumnsWarning, match=r"P_Tr_x, flag"):
        out, _ = uhp_io.estimate_log(p, df, force=None)
    assert list(out.columns) == [c for c in df.columns if c not in SPEC_ESTIMATES] + SPEC_ESTIMATES
    assert (out["flag"] == 0).all() and (np.abs(out["P_Tr_x"]) < p.r_Tr_max).all()


# --------------------------------------------------------------------------------------------
# rows are never dropped or reordered; bad rows are flagged one by one


def _bad_values(p) -> dict[str, tuple[dict[str, object], Flag]]:
    d = p.drive
    return {
        "nan_n_SA": ({"n_SA": math.nan}, Flag.NON_FINITE_INPUT),
        "inf_q_m1": ({"q_m1": math.inf}, Flag.NON_FINITE_INPUT),
        "neg_inf_n_SB": ({"n_SB": -math.inf}, Flag.NON_FINITE_INPUT),
        # 1.2 n_max: T = T0 + k n <= 0 for |n| >= T0 / k = 32.5 mm, so beyond the stroke one
        # spring (C here, as P_Tr moves towards it; B itself below) is also slack
        "over_stroke": ({"n_SA": 1.2 * d.n_max}, Flag.SPRING_OVER_RANGE | Flag.SLACK_CABLE),
        "under_stroke": (
            {"q_m1": 0.0, "q_m2": 0.0, "n_SB": -1.2 * d.n_max},  # at q_m = 0 P_Tr stays inside
            Flag.SPRING_OVER_RANGE | Flag.SLACK_CABLE,
        ),
        # winding alone would pull P_Tr further than the bar length l3: no pose on the sphere
        "off_sphere": ({"q_m1": -1.1 * p.pantograph.l3 / d.r_p1}, Flag.OUTSIDE_WORKSPACE),
        # on the sphere but 1.5 workspace radii out in -x, springs inside their stroke
        "beyond_disc": ({"q_m1": 1.5 * p.r_Tr_max / d.r_p1, "n_SA": 0.0}, Flag.OUTSIDE_WORKSPACE),
    }


def test_rows_are_never_dropped_or_reordered(p, good):
    rng = np.random.default_rng(1)
    n_bad = 4
    df = good.iloc[rng.permutation(len(good))].reset_index(drop=True)  # t is now shuffled
    bad_at = rng.choice(np.arange(1, len(df) - 1), size=n_bad, replace=False)
    df.loc[bad_at, "n_SA"] = np.nan
    df["row_id"] = np.arange(len(df))
    out, counts = uhp_io.estimate_log(p, df)
    assert len(out) == len(df)
    np.testing.assert_array_equal(out["t"], df["t"])
    np.testing.assert_array_equal(out["row_id"], np.arange(len(df)))
    assert counts[Flag.NON_FINITE_INPUT] == n_bad
    assert set(np.flatnonzero(out["flag"])) == set(bad_at)
    # Every row carries its own estimate: the same as the sorted log's row with that t.
    ref, _ = uhp_io.estimate_log(p, good)
    ref = ref.set_index("t")
    ok = out["flag"] == 0
    pd.testing.assert_frame_equal(
        out.loc[ok, ["t", *ROW_ESTIMATES]].set_index("t"),
        ref.loc[out.loc[ok, "t"], ROW_ESTIMATES],
        check_exact=True,
    )
    # the force is estimated in time order: away from the spoiled rows (whose NaN split the
    # runs) it is the sorted log's, to the rounding of the differentiator
    far = ok & np.all(
        np.abs(out["t"].to_numpy()[:, None] - df.loc[bad_at, "t"].to_numpy()) > 0.6, 1
    )
    np.testing.assert_allclose(
        out.loc[far, ["F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z"]].to_numpy(),
        ref.loc[out.loc[far, "t"], ["F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z"]].to_numpy(),
        atol=1e-9,
    )


@pytest.mark.parametrize(
    "cause",
    ["nan_n_SA", "inf_q_m1", "neg_inf_n_SB", "over_stroke", "under_stroke", "off_sphere",
     "beyond_disc"],
)  # fmt: skip
def test_each_bad_row_cause_flags_only_its_row(p, good, cause):
    values, flag = _bad_values(p)[cause]
    df = good.iloc[100:107].reset_index(drop=True)
    clean, _ = uhp_io.estimate_log(p, df, force=None)
    mid = 3
    for name, v in values.items():
        df.loc[mid, name] = v
    out, counts = uhp_io.estimate_log(p, df, force=None)
    assert out.loc[mid, "flag"] == flag, Flag(int(out.loc[mid, "flag"]))
    assert out.loc[[mid], FLOAT_ESTIMATES].isna().all(axis=None)
    assert counts == {f: int(f in flag) for f in Flag}
    others = out.index != mid
    pd.testing.assert_frame_equal(out[others], clean[others], check_exact=True)


def test_non_numeric_cells_become_nan_and_are_flagged(p, tmp_path):
    path = tmp_path / "log.csv"
    path.write_text(
        "t,q_m1,q_m2,n_SA,n_SB,note\n"
        "0.0,0.0,0.0,0.0,0.0,a\n"
        "0.001,ERR,0.0,0.0,0.0,b\n"
        "0.002,0.0,,0.0,0.0,c\n"
        "oops,0.0,0.0,0.0,0.0,d\n"
        "0.004,0.0,0.0,0.0,0.0,e\n"
    )
    df = uhp_io.read_log(path)
    assert len(df) == 5 and list(df["note"]) == list("abcde")
    assert df.attrs["coerced"] == {"t": 1, "q_m1": 1}  # an empty cell is missing, not text
    for name in uhp_io.REQUIRED_COLUMNS:
        assert df[name].dtype == np.float64
    out, _ = uhp_io.estimate_log(p, df, force=None)
    # a bad t is named as such (the kinematics, which do not need it, are kept), and the next
    # row is two periods after the last finite time: a gap
    assert list(out["flag"]) == [
        0, Flag.NON_FINITE_INPUT, Flag.NON_FINITE_INPUT, Flag.NON_FINITE_TIME, Flag.TIME_GAP
    ]  # fmt: skip
    assert np.isfinite(out.loc[3, "P_Cn_x"])


def test_estimate_log_coerces_a_text_column_it_is_given(p, good):
    df = good.iloc[:4].copy()
    df["q_m2"] = pd.Series([repr(v) for v in df["q_m2"]], dtype=object)
    df.loc[2, "q_m2"] = "ERR"
    out, counts = uhp_io.estimate_log(p, df, force=None)
    assert list(out["flag"]) == [0, 0, Flag.NON_FINITE_INPUT, 0]
    assert counts[Flag.NON_FINITE_INPUT] == 1
    assert list(out["q_m2"]) == list(df["q_m2"])  # the input column itself is left as given
    ref, _ = uhp_io.estimate_log(p, good.iloc[:4])
    np.testing.assert_array_equal(out.loc[[0, 1, 3], "P_Tr_x"], ref.loc[[0, 1, 3], "P_Tr_x"])


def test_estimate_log_keeps_a_duplicate_index(p, good):
    df = good.iloc[:4].copy()
    df.index = pd.Index([7, 7, 3, -1])
    out, _ = uhp_io.estimate_log(p, df, force=None)
    assert list(out.index) == [7, 7, 3, -1]
    assert (out["flag"] == 0).all()


def test_empty_log(p, tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("t,q_m1,q_m2,n_SA,n_SB\n")
    out, counts = uhp_io.estimate_log(p, uhp_io.read_log(path))
    assert len(out) == 0 and list(out.columns)[-len(SPEC_ESTIMATES) :] == SPEC_ESTIMATES
    assert sum(counts.values()) == 0


def test_force_columns_on_the_example_log(p):
    """Both estimators fill F_Cn_est; the example's user does not touch the handle and the
    example is dynamically exact, so the estimate is ~0 (the differentiator's error at 100 Hz,
    and the momentum observer's start-up)."""
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path)
    for force in ("inverse-dynamics", "momentum"):
        out, _ = uhp_io.estimate_log(p, df, force=force)
        good = out["flag"] == 0
        F = out.loc[good, ["F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z"]].to_numpy()
        assert good.sum() > 900 and np.all(np.isfinite(F))
        assert np.all(np.linalg.norm(F, axis=1) < 0.05)
        assert out.loc[~good, "F_Cn_est_x"].isna().all() or force == "momentum"
    none, _ = uhp_io.estimate_log(p, df, force=None)
    assert none[["F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z"]].isna().all(axis=None)


def test_force_on_tiny_and_unordered_logs(p, good):
    """A log too short to differentiate flags every row, it does not fail."""
    out, counts = uhp_io.estimate_log(p, good.iloc[:5])
    assert (out["flag"] == int(Flag.DERIVATIVE_UNAVAILABLE)).all()
    assert counts[Flag.DERIVATIVE_UNAVAILABLE] == 5
    one, _ = uhp_io.estimate_log(p, good.iloc[:1])
    assert one["flag"].iloc[0] == Flag.DERIVATIVE_UNAVAILABLE


# --------------------------------------------------------------------------------------------
# errors


def _assert_one_line(exc: pytest.ExceptionInfo, *needles: str) -> None:
    msg = str(exc.value)
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_missing_required_columns_are_named(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,q_m1,n_SA,extra\n0,0,0,0\n")
    with pytest.raises(uhp_io.LogFormatError) as exc:
        uhp_io.read_log(path)
    _assert_one_line(exc, str(path), "q_m2", "n_SB")
    assert "column(s) q_m2, n_SB (" in str(exc.value)  # names exactly the missing ones
    with pytest.raises(uhp_io.LogFormatError, match="n_SB"):
        uhp_io.estimate_log(nominal(), pd.DataFrame({"t": [0.0], "q_m1": [0.0], "q_m2": [0.0],
                                                     "n_SA": [0.0]}))  # fmt: skip


@pytest.mark.parametrize("name", ["log.txt", "log.xlsx", "log", "log.csv.gz"])
def test_unknown_extension(tmp_path, name):
    path = tmp_path / name
    path.write_text("t,q_m1,q_m2,n_SA,n_SB\n0,0,0,0,0\n")
    with pytest.raises(uhp_io.LogFormatError) as exc:
        uhp_io.read_log(path)
    _assert_one_line(exc, str(path), "unknown log format")
    with pytest.raises(uhp_io.LogFormatError):
        uhp_io.write_log(_frame(), tmp_path / ("out_" + name))
    assert not (tmp_path / ("out_" + name)).exists()


def _write_bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(
    ("name", "make", "reason"),
    [
        ("missing.csv", lambda p: p, "No such file"),
        ("missing.parquet", lambda p: p, "No such file"),
        ("adir.csv", lambda p: (p.mkdir(), p)[1], "directory"),
        ("empty.csv", lambda p: _write_bytes(p, b""), "No columns"),
        ("binary.csv", lambda p: _write_bytes(p, bytes(range(256)) * 4), "CSV"),
        ("corrupt.parquet", lambda p: _write_bytes(p, b"PAR1 not really"), "PARQUET"),
        ("text.pq", lambda p: _write_bytes(p, b"t,q_m1,q_m2,n_SA,n_SB\n"), "PARQUET"),
    ],
)
def test_unreadable_files(tmp_path, name, make, reason):
    path = make(tmp_path / name)
    with pytest.raises(uhp_io.LogFormatError) as exc:
        uhp_io.read_log(path)
    _assert_one_line(exc, str(path), reason)


def test_parquet_refuses_a_mixed_column(tmp_path):
    df = _frame()
    df["mixed"] = pd.Series([1.0, "x", 2.0, 3.0, 4.0, 5.0], dtype=object)
    with pytest.raises(uhp_io.LogFormatError) as exc:
        uhp_io.write_log(df, tmp_path / "out.parquet")
    _assert_one_line(exc, "out.parquet", "mixed")


def test_the_time_flags_and_the_filters_take_one_period(p, good):
    # Every third time is NaN: in time order the log's period is 10 ms (the finite steps next
    # to each other), while the finite times sorted together would give 15 ms; the flags use
    # the filters' period, so the pairs are on the grid and each step over a NaN is a gap.
    df = good.iloc[:300].copy().reset_index(drop=True)
    df.loc[2::3, "t"] = np.nan
    out, _ = uhp_io.estimate_log(p, df)
    flags = out["flag"].to_numpy()
    assert not np.any(flags & Flag.TIME_JITTER)
    np.testing.assert_array_equal(
        np.flatnonzero(flags & Flag.NON_FINITE_TIME), np.arange(2, 300, 3)
    )
    np.testing.assert_array_equal(np.flatnonzero(flags & Flag.TIME_GAP), np.arange(3, 300, 3))
