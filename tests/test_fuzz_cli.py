"""No traceback on any input: every subcommand over generated files and arguments.

Each example runs ``uhp.cli.main`` in-process and asserts a clean exit (0, 1 for bad input,
2 for a malformed command line), no traceback, a one-line error for status 1, and, when a log
is estimated, that its rows are all written, in their order.
"""

from __future__ import annotations

import io
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uhp.cli import main
from uhp.logs import files as uhp_io
from uhp.model.params import dump_params, nominal


def fuzz(n: int) -> settings:
    """``n`` examples, no deadline (the first run compiles the kernels); capsys is reset by
    every example's own readouterr, so sharing it across examples is safe."""
    return settings(
        max_examples=n, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
    )


SETTINGS = fuzz(60)
COLUMNS = ["t", "q_m1", "q_m2", "n_SA", "n_SB", "note", "Time", "tau_m1"]

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.sampled_from(["", "ERR", "nan", "1e999", "-0", "0x10", '"a,b"', "inf", "1,5"]),
    st.integers(-(10**20), 10**20).map(str),
)


def _check(code: int, err: str) -> None:
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err, err
    if code == 1:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("uhp: error: "), err


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    cap = capsys.readouterr()
    _check(code, cap.err)
    return code, cap.out, cap.err


@st.composite
def csv_logs(draw) -> str:
    """CSV text: a header of spec and other names (maybe duplicated), rows of any cells, a
    last row that may be cut off, odd line ends."""
    names = draw(st.lists(st.sampled_from(COLUMNS), min_size=1, max_size=7))
    if draw(st.booleans()):
        names = ["t", "q_m1", "q_m2", "n_SA", "n_SB", *names[:2]]
    rows = draw(st.lists(st.lists(cells, min_size=len(names), max_size=len(names)), max_size=30))
    lines = [",".join(names)] + [",".join(r) for r in rows]
    text = "\n".join(lines) + ("\n" if draw(st.booleans()) else "")
    if draw(st.booleans()) and len(text) > 3:
        text = text[: draw(st.integers(1, len(text) - 1))]
    return text


@st.composite
def good_logs(draw) -> pd.DataFrame:
    """A plausible SI log (the example's rows, a random stretch, some cells spoilt)."""
    with uhp_io.example_log() as path:
        ex = uhp_io.read_log(path)
    a = draw(st.integers(0, len(ex) - 2))
    b = draw(st.integers(a + 1, min(len(ex), a + 300)))
    df = ex.iloc[a:b].reset_index(drop=True)
    for _ in range(draw(st.integers(0, 5))):
        i = draw(st.integers(0, len(df) - 1))
        c = draw(st.sampled_from(["t", "q_m1", "q_m2", "n_SA", "n_SB"]))
        # (1e3 rad in q_m1 once hit a division by zero in the compiled drive solve:
        # test_logs.py::test_kernel_zero_division_on_the_sphere_edge)
        df.loc[i, c] = draw(st.sampled_from([np.nan, np.inf, -1e9, 0.0, 1e2, -1e3, 1e3]))
    return df


@pytest.fixture
def work():
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


@SETTINGS
@given(text=csv_logs(), fmt=st.sampled_from([".csv", ".parquet", ".mat"]))
def test_estimate_any_csv(capsys, work, text, fmt):
    src = work / "log.csv"
    src.write_text(text, encoding="utf-8")
    code, _, _ = _run(capsys, "estimate", str(src), "-o", str(work / f"out{fmt}"))
    if code == 0 and fmt != ".mat":
        out = uhp_io.read_log(work / f"out{fmt}")
        ref = pd.read_csv(io.StringIO(text))
        assert len(out) == len(ref)


@fuzz(25)
@given(df=good_logs(), force=st.sampled_from(["inverse-dynamics", "momentum", "none"]))
def test_estimate_keeps_every_row_in_order(df, force):
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    try:
        uhp_io.write_log(df, d / "in.parquet")
        code = main(
            ["estimate", str(d / "in.parquet"), "-o", str(d / "o.parquet"), "--force", force]
        )
        assert code in (0, 1)
        if code == 0:
            out = uhp_io.read_log(d / "o.parquet")
            assert len(out) == len(df)
            assert np.array_equal(out["t"].to_numpy(), df["t"].to_numpy(), equal_nan=True)
            assert (out["note"] == df["note"]).all()
    finally:
        shutil.rmtree(d, ignore_errors=True)


@SETTINGS
@given(
    data=st.binary(max_size=600),
    ext=st.sampled_from([".tdms", ".mat", ".parquet", ".pq", ".csv", ".xlsx", ""]),
    prefix=st.sampled_from([b"", b"TDSm", b"PAR1", b"MATLAB 5.0 MAT-file", b"\x89HDF\r\n\x1a\n"]),
)
def test_estimate_any_bytes(capsys, work, data, ext, prefix):
    src = work / f"log{ext}"
    src.write_bytes(prefix + data)
    _run(capsys, "estimate", str(src), "-o", str(work / "o.parquet"))


@fuzz(20)
@given(cut=st.integers(0, 5000), fmt=st.sampled_from([".tdms", ".mat", ".parquet"]))
def test_estimate_cut_files(capsys, work, cut, fmt):
    """A real file of each binary format, cut off anywhere (a logger that died)."""
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path).drop(columns=["note"])
    full = work / f"full{fmt}"
    if fmt == ".tdms":
        from nptdms import ChannelObject, TdmsWriter

        with TdmsWriter(full) as w:
            w.write_segment([ChannelObject("G", c, df[c].to_numpy()) for c in df.columns])
    elif fmt == ".mat":
        uhp_io.write_log(df, full)
    else:
        uhp_io.write_log(df, full)
    data = full.read_bytes()
    src = work / f"cut{fmt}"
    src.write_bytes(data[: min(cut, len(data) - 1)])
    _run(capsys, "estimate", str(src), "-o", str(work / "o.csv"))


maps = st.fixed_dictionaries(
    {},
    optional={
        "columns": st.dictionaries(st.sampled_from(["t", "q_m1", "x"]), st.sampled_from(COLUMNS)),
        "units": st.dictionaries(
            st.sampled_from(["t", "q_m1", "n_SA", "tau_m1"]),
            st.sampled_from(["s", "ms", "counts", "mm", "V", "A", "h", "labview"]),
        ),
        "scale": st.dictionaries(st.sampled_from(["n_SA", "t"]), st.floats(-10, 10)),
        "encoder": st.fixed_dictionaries({"counts_per_rev": st.floats(-5, 1e5)}),
    },
)


def _toml(d: dict) -> str:
    out = []
    for table, entries in d.items():
        out.append(f"[{table}]")
        for k, v in entries.items():
            out.append(f"{k} = {v!r}".replace("'", '"'))
    return "\n".join(out) + "\n"


@SETTINGS
@given(m=maps, raw=st.binary(max_size=40), use_raw=st.booleans())
def test_estimate_any_map(capsys, work, m, raw, use_raw):
    with uhp_io.example_log() as path:
        log = Path(path)
        (work / "m.toml").write_bytes(raw if use_raw else _toml(m).encode())
        _run(capsys, "estimate", str(log), "-o", str(work / "o.csv"), "--map", str(work / "m.toml"))


@SETTINGS
@given(
    content=st.one_of(
        st.binary(max_size=200),
        st.builds(
            lambda key, v: dump_params(nominal()).replace(f"{key} = ", f"{key} = {v} # ", 1),
            st.sampled_from(["l1", "r_p1", "k_S", "m", "k_t", "l3", "T0", "eta_gear"]),
            st.sampled_from(["1e3", "-1", "nan", "inf", '"x"', "[]", "0", "1e-9", "true"]),
        ),
    ),
    verb=st.sampled_from(["show", "check"]),
)
def test_params_any_file(capsys, work, content, verb):
    f = work / "p.toml"
    f.write_bytes(content if isinstance(content, bytes) else content.encode())
    _run(capsys, "params", verb, str(f))


numbers = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "0", "-1", "1e400", "x", "1e-9", "0.02", "1"]),
    st.floats(-1e3, 1e4).map(repr),
)


@fuzz(30)
@given(
    scenario=st.sampled_from(
        [
            "whole",
            "kinematics",
            "excite-motor",
            "excite-pantograph",
            "excite-workspace",
            "calibration-jig",
            "pot-sweep",
            "x",
        ]
    ),
    duration=numbers,
    seed=st.sampled_from(["-1", "0", "3", "none", "x", "99999999999999999999"]),
    noise=st.sampled_from([None, "-1", "5", "1e3", "18446744073709551617"]),
    ext=st.sampled_from([".csv", ".parquet", ".tdms", ".txt"]),
    backlash=st.sampled_from([None, "0.3", "0", "-1", "2.5", "nan", "x"]),
)
def test_simulate_any_arguments(capsys, scenario, duration, seed, noise, ext, backlash):
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    try:
        dur = duration
        try:  # keep the successful runs short: what matters is the error path
            if 0.05 < float(duration) <= 3600:
                dur = "0.03"
        except ValueError:
            pass
        argv = ["simulate", scenario, "--duration", dur, "--out", str(d / f"s{ext}")]
        argv += ["--truth-seed", seed] + ([] if noise is None else ["--noise-seed", noise])
        argv += [] if backlash is None else ["--backlash", backlash]
        _run(capsys, *argv)
    finally:
        shutil.rmtree(d, ignore_errors=True)


@fuzz(15)
@given(
    texts=st.lists(csv_logs(), min_size=1, max_size=3),
    what=st.sampled_from(["motor", "geometry", "pantograph", "all"]),
    out=st.sampled_from(["i.toml", "i.txt"]),
)
def test_identify_any_logs(capsys, texts, what, out):
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    try:
        paths = []
        for k, text in enumerate(texts):
            (d / f"l{k}.csv").write_text(text, encoding="utf-8")
            paths.append(str(d / f"l{k}.csv"))
        _run(capsys, "identify", *paths, "--what", what, "-o", str(d / out))
    finally:
        shutil.rmtree(d, ignore_errors=True)


@fuzz(10)
@given(
    out=st.sampled_from(["m.xml", "m.toml", "no/m.xml", ""]),
    params=st.sampled_from([None, "missing.toml"]),
    tendons=st.booleans(),
)
def test_export_mjcf_any_arguments(capsys, out, params, tendons):
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    try:
        argv = ["export-mjcf", str(d / out) if out else ""]
        argv += [] if params is None else ["--params", str(d / params)]
        argv += [] if tendons else ["--no-tendons"]
        _run(capsys, *argv)
    finally:
        shutil.rmtree(d, ignore_errors=True)


@fuzz(12)
@given(
    out=st.sampled_from(["c", "no/such/c", ""]),
    params=st.sampled_from([None, "missing.toml", "bad.toml"]),
    struct=st.booleans(),
    dt=st.sampled_from([None, "1e-3", "0", "-1", "inf", "x"]),
    force=st.sampled_from([None, "momentum", "inverse-dynamics", "magic"]),
)
def test_export_c_any_arguments(capsys, out, params, struct, dt, force):
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    try:
        (d / "bad.toml").write_text("[drive]\nl1 = 'x'\n", encoding="utf-8")
        argv = ["export-c"] + ([str(d / out)] if out else [])
        if params is not None:
            argv += ["--params-struct" if struct else "--params", str(d / params)]
        argv += [] if dt is None else ["--dt", dt]
        argv += [] if force is None else ["--force", force]
        _run(capsys, *argv)
    finally:
        shutil.rmtree(d, ignore_errors=True)


@pytest.mark.slow
@fuzz(4)
@given(
    duration=st.sampled_from(["0.03", "-1", "inf", "nan"]),
    seed=st.sampled_from(["0", "none", "-2"]),
)
def test_validate_any_arguments(capsys, duration, seed):
    d = Path(tempfile.mkdtemp(prefix="uhp-fuzz-"))
    try:
        # the nominal set: these arguments reach the protocol as they reach the experiments,
        # and the protocol (whose logs no --duration shortens) runs in tests/test_cli_twin.py
        _run(capsys, "validate", "--no-identify", "--duration", duration, "--truth-seed", seed,
             "--out", str(d))  # fmt: skip
    finally:
        shutil.rmtree(d, ignore_errors=True)


def test_main_help_and_usage_errors(capsys):
    for argv in ([], ["--help"], ["nope"], ["estimate"], ["params"], ["simulate", "whole"]):
        code = main(argv)
        _check(code, capsys.readouterr().err)


@pytest.mark.parametrize(
    ("argv", "code", "words"),
    [
        (["simulate", "whole", "--duration", "inf", "--out", "{d}/s.csv"], 1, "--duration"),
        (["simulate", "excite-motor", "--duration", "1", "--out", "{d}/s.csv"], 1, "too short"),
        (["simulate", "whole", "--duration", "0.02", "--out", "{d}/s.csv", "--noise-seed", "-1"],
         1, "--noise-seed"),
        (["params", "check", "{d}/latin1.toml"], 1, "not a UTF-8 text file"),
        (["estimate", "--example", "-o", "{d}/o.csv", "--observer-gain", "inf"], 2, "finite"),
        (["estimate", "--example", "-o", "{d}/o.tdms"], 1, "cannot write TDMS"),
        (["estimate", "--example", "-o", "{d}/o.csv", "--gap-tolerance", "2"], 2, "below 0.5"),
    ],
)  # fmt: skip
def test_issue_examples_give_one_line(capsys, work, argv, code, words):
    """Inputs found by trying them: each is one line naming the cause."""
    (work / "latin1.toml").write_bytes("[drive]\nl1 = 0.25 # caf\xe9\n".encode("latin-1"))
    got = main([a.format(d=work) for a in argv])
    err = capsys.readouterr().err
    _check(got, err)
    assert got == code and words in err.strip().splitlines()[-1]


def test_help_does_not_load_the_heavy_modules():
    """`uhp --help` answers without SciPy's signal, Numba, Matplotlib or the twin (they
    are imported by the commands that need them)."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom uhp.cli import main\nmain(['--help'])\n"
        "heavy = [m for m in ('scipy.signal', 'numba', 'matplotlib', 'uhp.twin',"
        " 'uhp.estimators.estimate') if m in sys.modules]\nprint('HEAVY', heavy)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert "HEAVY []" in out
