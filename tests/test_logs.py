"""Rig logs: TDMS and MAT readers, column and unit maps, plausibility, chunked estimation."""

from __future__ import annotations

import itertools
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
import scipy.io
from nptdms import ChannelObject, GroupObject, TdmsWriter

from uhp.cli import main
from uhp.logs import files as uhp_io
from uhp.logs import stream
from uhp.logs.logmap import MapError, load_map, map_from_dict
from uhp.model.params import nominal, with_motors

CPR = 52000.0  # encoder counts per drum revolution
OFFSET = 1234.0  # the encoder count at the homing position
DT = 0.01  # the shipped example log is 100 Hz

MAP_TOML = """\
[columns]
t = "Time"
q_m1 = "Encoder 1"
q_m2 = "Encoder 2"
n_SA = "Pot A"
n_SB = "Pot B"
tau_m1 = "Current 1"
[units]
t = "ms"
q_m1 = "counts"
q_m2 = "counts"
n_SA = "mm"
n_SB = "mm"
tau_m1 = "A"
[offset]
q_m1 = 1234
q_m2 = 1234
[tdms]
group = "Sensors"
[encoder]
counts_per_rev = 52000
"""


def close(a: np.ndarray, b: np.ndarray, rtol: float = 1e-12) -> bool:
    """``|a - b| <= rtol (1 + |b|)`` elementwise, NaN where both are NaN."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    same_nan = np.isnan(a) == np.isnan(b)
    ok = np.isnan(a) | (np.abs(a - b) <= rtol * (1.0 + np.abs(b)))
    return bool(np.all(same_nan & ok))


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> dict[str, object]:
    """The example's good rows as a lab logs them (counts, mm, ms), and the same data in SI."""
    d = tmp_path_factory.mktemp("lab")
    with uhp_io.example_log() as path:
        ex = uhp_io.read_log(path)
    ex = ex[ex["note"] == "synthetic"].reset_index(drop=True)
    n = len(ex)
    counts = {k: np.round(ex[k].to_numpy() * CPR / (2 * np.pi)) + OFFSET for k in ("q_m1", "q_m2")}
    mm = {k: ex[k].to_numpy() * 1e3 for k in ("n_SA", "n_SB")}
    time_ms = np.arange(n) * (DT * 1e3)
    current = np.linspace(-0.5, 0.5, n)
    raw = {
        "Time": time_ms, "Encoder 1": counts["q_m1"], "Encoder 2": counts["q_m2"],
        "Pot A": mm["n_SA"], "Pot B": mm["n_SB"], "Current 1": current,
    }  # fmt: skip
    # The SI log, by the documented conversion SI = factor (raw - offset) written out here.
    # (Rounding the same numbers another way, e.g. mm / 1000, moves the inputs by an ulp,
    # which the second derivative amplifies by ~1/dt² to some 1e-11 N.)
    si = pd.DataFrame(
        {
            "t": np.arange(n) * DT,
            "q_m1": (counts["q_m1"] - OFFSET) * (2 * np.pi / CPR),
            "q_m2": (counts["q_m2"] - OFFSET) * (2 * np.pi / CPR),
            "n_SA": mm["n_SA"] * 1e-3,
            "n_SB": mm["n_SB"] * 1e-3,
        }
    )
    si.to_csv(d / "si.csv", index=False)
    (d / "map.toml").write_text(MAP_TOML, encoding="utf-8")
    pd.DataFrame(raw).to_csv(d / "lab.csv", index=False)
    scipy.io.savemat(d / "lab.mat", raw, oned_as="column")
    with h5py.File(d / "lab73.mat", "w", userblock_size=512) as f:
        for k, v in raw.items():
            f[k] = v.reshape(1, -1)  # MATLAB's column vector, as h5py sees it
    with open(d / "lab73.mat", "r+b") as f:
        f.write(b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 12 + b"\0\x02IM")
    props = {"wf_increment": DT, "wf_start_offset": 0.0,
             "wf_start_time": np.datetime64("2026-12-16T10:00:00")}  # fmt: skip
    with TdmsWriter(d / "lab.tdms") as w:
        for a in range(0, n, 300):  # several segments, as a logger writes them
            chans = [
                ChannelObject("Sensors", k, v[a : a + 300], properties=props)
                for k, v in raw.items()
                if k != "Time"
            ]
            w.write_segment([GroupObject("Sensors"), *chans])
        w.write_segment([ChannelObject("Meta", "Operator id", np.array([7.0]))])
    return {"dir": d, "n": n}


def _estimate(path: Path, out: Path, *extra: str) -> pd.DataFrame:
    assert main(["estimate", str(path), "-o", str(out), *extra]) == 0
    return uhp_io.read_log(out) if out.suffix != ".mat" else None


@pytest.mark.parametrize("name", ["lab.tdms", "lab.mat", "lab73.mat", "lab.csv"])
def test_lab_layout_gives_the_si_estimates(lab, name, capsys):
    d = lab["dir"]
    ref = _estimate(d / "si.csv", d / "ref.csv")
    out_path = d / f"out_{name}.csv"
    assert main(["estimate", str(d / name), "-o", str(out_path), "--map", str(d / "map.toml")]) == 0
    out = pd.read_csv(out_path)
    assert len(out) == lab["n"]
    for col in uhp_io.ESTIMATE_COLUMNS:
        assert close(out[col], ref[col]), col
    # The log's own columns are written as they were.
    assert "Encoder 1" in out.columns and "Current 1" in out.columns
    assert "map: " in capsys.readouterr().out


@pytest.mark.parametrize("name", ["lab.tdms", "lab.csv"])
def test_lab_layout_in_tiny_chunks(lab, name):
    """Read and estimated 37 rows at a time (TDMS channel ranges, CSV chunks): the SI log's."""
    d = lab["dir"]
    ref, _ = uhp_io.estimate_log(nominal(), uhp_io.read_log(d / "si.csv"))
    out = d / f"tiny_{name}.parquet"
    stream.estimate_file(nominal(), d / name, out, logmap=load_map(d / "map.toml"), chunk_rows=37)
    got = pd.read_parquet(out)
    assert len(got) == lab["n"] and list(got.columns[:2]) == (
        ["t", "Encoder 1"] if name.endswith(".tdms") else ["Time", "Encoder 1"]
    )
    for col in uhp_io.ESTIMATE_COLUMNS:
        assert close(got[col], ref[col]), col


def test_map_converts_to_si(lab):
    d = lab["dir"]
    m = load_map(d / "map.toml")
    df = uhp_io.read_log(d / "lab.tdms", m, nominal())
    si = pd.read_csv(d / "si.csv")
    for c in ("t", "q_m1", "q_m2", "n_SA", "n_SB"):
        assert close(df[c], si[c], 1e-15), c
    mo = nominal().motors[0]
    assert close(
        df["tau_m1"].iloc[[0, -1]], np.array([-0.5, 0.5]) * mo.N_gear * mo.eta_gear * mo.k_t
    )


def test_mat_output_round_trips(lab, capsys):
    d = lab["dir"]
    main(["estimate", str(d / "si.csv"), "-o", str(d / "o.mat")])
    back = scipy.io.loadmat(d / "o.mat")
    ref = pd.read_csv(d / "ref.csv") if (d / "ref.csv").exists() else None
    assert back["P_Tr_x"].shape == (lab["n"], 1)
    if ref is not None:
        assert close(back["P_Tr_x"].ravel(), ref["P_Tr_x"])
    assert "in memory" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------
# chunks


def _gappy_log(n_rep: int = 3) -> pd.DataFrame:
    """The example log repeated, with gaps, bad rows and a pass-through text column."""
    with uhp_io.example_log() as path:
        ex = uhp_io.read_log(path)
    parts = []
    for k in range(n_rep):
        part = ex.copy()
        part["t"] = part["t"] + k * 20.0  # a gap of ~10 s between copies
        parts.append(part)
    df = pd.concat(parts, ignore_index=True)
    df = df.drop(index=[50, 51, 52, 400]).reset_index(drop=True)  # short gaps
    df.loc[[36, 37, 74, 111, 700], "q_m1"] = np.nan  # bad rows near chunk edges of 37
    return df


@pytest.mark.parametrize("rows", [7, 37, 1000])
@pytest.mark.parametrize("fmt", [".csv", ".parquet"])
def test_chunked_equals_whole(tmp_path, rows, fmt):
    # 7-row chunks on one copy (its gaps and bad rows; 143 chunks), the long gaps between
    # copies at the 37- and 1000-row chunks' edges
    df = _gappy_log(1 if rows == 7 else 3)
    src = tmp_path / f"in{fmt}"
    uhp_io.write_log(df, src)
    p = nominal()
    whole, _ = uhp_io.estimate_log(p, uhp_io.read_log(src))
    out = tmp_path / f"out{fmt}"
    res = stream.estimate_file(p, src, out, chunk_rows=rows)
    assert res.chunked and res.rows == len(df)
    got = uhp_io.read_log(out)
    assert list(got.columns) == list(whole.columns)
    assert np.array_equal(got["t"].to_numpy(), whole["t"].to_numpy())  # no row lost or moved
    for col in uhp_io.ESTIMATE_COLUMNS:
        assert close(got[col], whole[col]), col
    assert np.isfinite(got["F_Cn_est_x"]).sum() > 0.9 * len(df)


@pytest.mark.parametrize("name", ["lab.tdms", "lab.csv"])
def test_progress_reaches_the_end(lab, name):
    seen: list[tuple[int, int]] = []
    m = load_map(lab["dir"] / "map.toml")
    stream.estimate_file(
        nominal(), lab["dir"] / name, lab["dir"] / "p.parquet", logmap=m, chunk_rows=100,
        progress=lambda i, n: seen.append((i, n)),
    )  # fmt: skip
    if name.endswith(".csv"):  # a CSV does not say its length: no bar
        assert seen == []
    else:
        assert seen[-1] == (lab["n"], lab["n"]) and len(seen) > 5
        assert all(a[0] <= b[0] for a, b in itertools.pairwise(seen))


def test_log_back_in_time_is_processed_in_memory(tmp_path):
    df = _gappy_log(2)
    df = pd.concat([df.iloc[1500:], df.iloc[:1500]], ignore_index=True)  # goes back in time
    src = tmp_path / "in.parquet"
    uhp_io.write_log(df, src)
    p = nominal()
    whole, _ = uhp_io.estimate_log(p, uhp_io.read_log(src))
    res = stream.estimate_file(p, src, tmp_path / "o.parquet", chunk_rows=50)
    assert not res.chunked and any("back in time" in n for n in res.notes)
    got = uhp_io.read_log(tmp_path / "o.parquet")
    for col in uhp_io.ESTIMATE_COLUMNS:
        assert close(got[col], whole[col]), col


def test_causal_paths_equal_whole(tmp_path):
    df = _gappy_log(1)
    src = tmp_path / "in.csv"
    uhp_io.write_log(df, src)
    p = nominal()
    whole, _ = uhp_io.estimate_log(p, uhp_io.read_log(src), force="momentum")
    res = stream.estimate_file(p, src, tmp_path / "o.csv", force="momentum", chunk_rows=20)
    assert any("causal" in n for n in res.notes)
    got = uhp_io.read_log(tmp_path / "o.csv")
    assert close(got["F_Cn_est_x"], whole["F_Cn_est_x"])


def test_rate_change_is_refused(tmp_path):
    t = np.r_[np.arange(600) * 0.01, 6.0 + np.arange(1, 600) * 0.005]
    df = pd.DataFrame({"t": t, "q_m1": 0.0, "q_m2": 0.0, "n_SA": 0.0, "n_SB": 0.0})
    uhp_io.write_log(df, tmp_path / "r.csv")
    with pytest.raises(uhp_io.LogFormatError, match="sample period"):
        stream.estimate_file(nominal(), tmp_path / "r.csv", tmp_path / "o.csv", chunk_rows=100)


# ---------------------------------------------------------------------------------------------
# plausibility and errors


@pytest.mark.parametrize(
    ("column", "factor", "words"),
    [("t", 1e3, "probably ms"), ("q_m1", CPR / (2 * np.pi), "counts"), ("n_SA", 1e3, "mm"),
     ("q_m2", 180 / np.pi, "probably deg")],
)  # fmt: skip
def test_wrong_units_are_refused(tmp_path, capsys, column, factor, words):
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path)
    df[column] = df[column] * factor
    uhp_io.write_log(df, tmp_path / "w.csv")
    assert main(["estimate", str(tmp_path / "w.csv"), "-o", str(tmp_path / "o.csv")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"column {column}" in err and words in err


@pytest.mark.parametrize(
    ("data", "words"),
    [
        ({"units": {"t": "h"}}, "unknown unit"),
        ({"units": {"q_m1": "counts"}}, "counts_per_rev"),
        ({"units": {"n_SA": "V"}}, "needs a [scale]"),
        ({"columns": {"q_m1": "E", "q_m2": "E"}}, "both"),
        ({"colums": {}}, "unknown table"),
        ({"columns": {"x": "E"}}, "not a spec"),
        ({"sign": {"q_m1": 2}}, "+1 or -1"),
    ],
)
def test_bad_maps_are_refused(data, words):
    with pytest.raises(MapError, match=words.replace("[", r"\[").replace("+", r"\+")):
        map_from_dict(data, "m.toml")


def test_duplicated_column_is_refused(tmp_path, capsys):
    (tmp_path / "d.csv").write_text("t,q_m1,q_m2,n_SA,n_SB,q_m1\n0,0,0,0,0,1\n", encoding="utf-8")
    assert main(["estimate", str(tmp_path / "d.csv"), "-o", str(tmp_path / "o.csv")]) == 1
    assert "'q_m1' appears more than once" in capsys.readouterr().err


def test_truncated_last_row_is_said(tmp_path, capsys):
    with uhp_io.example_log() as path:
        text = Path(path).read_text(encoding="utf-8")
    lines = text.splitlines()[:500]
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n" + lines[-1][:12], encoding="utf-8")
    assert main(["estimate", str(tmp_path / "c.csv"), "-o", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert "row 500) is truncated" in out
    assert len(pd.read_csv(tmp_path / "o.csv")) == 500


def test_tdms_channels_at_different_rates_are_refused(tmp_path):
    with TdmsWriter(tmp_path / "r.tdms") as w:
        w.write_segment(
            [ChannelObject("G", "a", np.zeros(10)), ChannelObject("G", "b", np.zeros(5))]
        )
    with pytest.raises(uhp_io.LogFormatError, match="different rates"):
        uhp_io.read_log(tmp_path / "r.tdms")


def test_identify_says_which_logs_it_cannot_use(tmp_path, capsys):
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path).drop(columns=["F_Cn_x", "F_Cn_y", "F_Cn_z"])
    log = _write(df, tmp_path / "free.csv")
    assert main(["identify", str(log), "-o", str(tmp_path / "i.toml")]) == 1
    cap = capsys.readouterr()
    assert "not used: neither taken with the Pantograph locked" in cap.out
    assert len(cap.err.strip().splitlines()) == 1


def test_labview_timestamps(tmp_path):
    base = 3.8e9  # seconds since 1904
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path)
    df["t"] = base + df["t"]
    m = map_from_dict({"units": {"t": "labview"}})
    got = uhp_io.read_log(_write(df, tmp_path / "l.csv"), m)
    # Seconds since 1904 as float64 resolve 0.5 us: the step is 0.01 s to that.
    assert abs(got["t"].iloc[1] - 0.01) < 1e-6 and got["t"].iloc[0] == 0.0


def _write(df: pd.DataFrame, path: Path) -> Path:
    uhp_io.write_log(df, path)
    return path


def test_kernel_zero_division_on_the_sphere_edge():
    """A bad row (q_m1 = 1000 rad, the example's row at t = 9.78 s otherwise) is flagged, not a
    crash: a Newton iterate on the sphere's edge divides by h = 0, which the kernels (IEEE
    arithmetic, as the generated C) turn into a non-finite step and a flag."""
    from uhp.estimators.estimate import estimate_kinematics

    est = estimate_kinematics(
        nominal(),
        np.array([[1000.0, -3.2604648972705146]]),
        np.array([0.0007132716581801299]),
        np.array([-0.0036080308393167046]),
    )
    assert est.flags[0] != 0


def test_identify_reads_through_the_map(lab, capsys):
    """`uhp identify --map` reads the lab's TDMS in SI (the example's motion is neither locked
    nor carries F_Cn: a note per log and a one-line refusal)."""
    d = lab["dir"]
    argv = ["identify", str(d / "lab.tdms"), "--map", str(d / "map.toml"), "-o", str(d / "i.toml")]
    assert main(argv) == 1
    cap = capsys.readouterr()
    assert f"{d / 'lab.tdms'}: not used" in cap.out
    assert cap.err.startswith("uhp: error: cannot identify") and len(cap.err.splitlines()) == 1


def test_torques_are_rescaled_to_each_drums_torque_constant(tmp_path):
    """A torque in N m is what the drive reports with ``k_t_reported`` (default: the nominal
    ``k_t``); the drum torque is ``tau_m k_t / k_t_reported`` with each drum's own ``k_t``:
    nothing changes with the nominal set, drum 2 alone with drum 2's constant changed."""
    t = np.arange(200) * 1e-3
    raw = pd.DataFrame(
        {"t": t, "q_m1": 0.0, "q_m2": 0.0, "n_SA": 0.0, "n_SB": 0.0,
         "tau_m1": np.sin(t), "tau_m2": np.cos(t)}
    )  # fmt: skip
    path = tmp_path / "torque.csv"
    raw.to_csv(path, index=False)
    k_nom = nominal().motors[0].k_t
    same = uhp_io.read_log(path, None, nominal())
    assert np.array_equal(same["tau_m1"], raw["tau_m1"])
    assert np.array_equal(same["tau_m2"], raw["tau_m2"])
    p = with_motors(nominal(), 1, k_t=1.1 * k_nom)
    got = uhp_io.read_log(path, None, p)
    assert np.array_equal(got["tau_m1"], raw["tau_m1"])
    np.testing.assert_allclose(got["tau_m2"], 1.1 * raw["tau_m2"], rtol=1e-15)
    (tmp_path / "map.toml").write_text(f"[motor]\nk_t_reported = {0.5 * k_nom!r}\n")
    mapped = uhp_io.read_log(path, load_map(tmp_path / "map.toml"), p)
    np.testing.assert_allclose(mapped["tau_m1"], 2.0 * raw["tau_m1"], rtol=1e-15)
    np.testing.assert_allclose(mapped["tau_m2"], 2.2 * raw["tau_m2"], rtol=1e-15)


def test_a_column_that_changes_type_along_the_log_is_written_whole(tmp_path):
    """Parquet has one schema per file: a pass-through column that is numbers in the first
    chunks and text later cannot be appended, so the log is processed whole (the chunk that
    mixes both types fails in pyarrow's conversion already, before the schema cast)."""
    df = _gappy_log(1).drop(columns=["note"])
    df["status"] = ["1.5"] * 500 + ["stuck"] * (len(df) - 500)
    src = tmp_path / "in.csv"
    df.to_csv(src, index=False)
    res = stream.estimate_file(nominal(), src, tmp_path / "o.parquet", chunk_rows=50)
    assert not res.chunked and res.rows == len(df)
    assert res.notes[-1].endswith("a pass-through column changes type along the log")
    got = pd.read_parquet(tmp_path / "o.parquet")
    assert list(got["status"].iloc[[0, -1]]) == ["1.5", "stuck"]


def test_a_read_only_format_is_refused_as_output(tmp_path):
    with uhp_io.example_log() as path, pytest.raises(uhp_io.LogFormatError) as exc:
        stream.estimate_file(nominal(), path, tmp_path / "o.tdms")
    assert (
        str(exc.value) == f"{tmp_path / 'o.tdms'}: cannot write TDMS (write .csv, .parquet or .mat)"
    )
    assert not (tmp_path / "o.tdms").exists()
