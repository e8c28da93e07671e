"""The registry of log formats (uhp.logs.formats): a new format is one module and one line.

The toy format (tests/toy_log_format.py, tab-separated values) is registered by the one line
``formats.register(toy.FORMAT)`` and nothing else: reading, the map's table of its options,
the chunked stream, ``uhp estimate`` and the command line's help and extension checks must all
find it through the registry.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import toy_log_format as toy
from uhp.cli import main
from uhp.logs import files as uhp_io
from uhp.logs import formats, stream
from uhp.logs.logmap import MapError, map_from_dict
from uhp.model.params import nominal


@pytest.fixture
def tsv():
    """The toy format, registered for one test (the one line), and removed after it."""
    formats.register(toy.FORMAT)
    try:
        yield toy.FORMAT
    finally:
        formats.unregister("tsv")


@pytest.fixture(scope="module")
def example() -> pd.DataFrame:
    with uhp_io.example_log() as path:
        return uhp_io.read_log(path)


def _numeric(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if pd.api.types.is_float_dtype(df[c].dtype)]


def test_the_shipped_formats_are_registered_in_order():
    assert [f.name for f in formats.formats()] == ["csv", "parquet", "tdms", "mat"]
    assert formats.FORMATS == {
        ".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".tdms": "tdms", ".mat": "mat",
    }  # fmt: skip
    assert [f.name for f in formats.writable()] == ["csv", "parquet", "mat"]
    assert formats.format_of("A.PQ").name == "parquet"  # case-insensitive
    with pytest.raises(formats.LogFormatError, match="cannot write TDMS"):
        formats.writer_of("x.tdms")


def test_a_new_format_reads_and_writes_through_files(tsv, example, tmp_path):
    path = tmp_path / "ex.tsv"
    uhp_io.write_log(example, path)
    assert path.read_text(encoding="utf-8").startswith("t\tq_m1\tq_m2\tn_SA\tn_SB\t")
    back = uhp_io.read_log(path)
    assert list(back.columns) == list(example.columns) and len(back) == len(example)
    for c in _numeric(example):  # floats to the bit, NaN where NaN
        assert np.array_equal(back[c].to_numpy(), example[c].to_numpy(), equal_nan=True), c
    assert (back["note"].astype(str) == example["note"].astype(str)).all()


def test_a_new_format_through_uhp_estimate(tsv, example, tmp_path, capsys):
    src = tmp_path / "in.tsv"
    uhp_io.write_log(example, src)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.tsv")]) == 0
    assert f"output: {tmp_path / 'out.tsv'}" in capsys.readouterr().out
    got = uhp_io.read_log(tmp_path / "out.tsv")
    ref, _ = uhp_io.estimate_log(nominal(), example)
    assert list(got.columns) == list(ref.columns)
    for c in _numeric(ref):  # the same inputs to the bit: the same estimates to the bit
        assert np.array_equal(got[c].to_numpy(), ref[c].to_numpy(), equal_nan=True), c


def test_a_new_format_in_chunks(tsv, example, tmp_path):
    """Read and written 37 rows at a time: the whole log's estimates, with a progress bar from
    the format's row count."""
    src = tmp_path / "in.tsv"
    uhp_io.write_log(example, src)
    seen: list[tuple[int, int]] = []
    res = stream.estimate_file(
        nominal(), src, tmp_path / "out.tsv", chunk_rows=37,
        progress=lambda i, n: seen.append((i, n)),
    )  # fmt: skip
    assert res.chunked and res.rows == len(example)
    assert len(seen) > 5 and seen[-1] == (len(example), len(example))
    got = uhp_io.read_log(tmp_path / "out.tsv")
    ref, _ = uhp_io.estimate_log(nominal(), example)
    for c in uhp_io.ESTIMATE_COLUMNS:
        a, b = got[c].to_numpy(float), ref[c].to_numpy(float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), c
        ok = ~np.isnan(b)
        assert np.all(np.abs(a[ok] - b[ok]) <= 1e-12 * (1 + np.abs(b[ok]))), c


def test_a_new_format_takes_its_options_from_the_map(tsv, example, tmp_path, capsys):
    src = tmp_path / "c.tsv"
    uhp_io.write_log(example, src)
    text = src.read_text(encoding="utf-8").splitlines(keepends=True)
    text[1:1] = ["# logged by the toy\n"]
    text[300:300] = ["# a pause\n"]
    src.write_text("".join(text), encoding="utf-8")
    (tmp_path / "m.toml").write_text('[tsv]\ncomment = "#"\n', encoding="utf-8")
    argv = ["estimate", str(src), "-o", str(tmp_path / "o.csv")]
    assert main([*argv, "--map", str(tmp_path / "m.toml")]) == 0
    assert len(pd.read_csv(tmp_path / "o.csv")) == len(example)
    # Without the option the comment is a row of the wrong width: the format's one-line error.
    assert main(argv) == 1
    assert "c.tsv: row 1 has 1 cells, the header 11" in capsys.readouterr().err
    with pytest.raises(MapError, match=r"m.toml: \[tsv\] unknown option\(s\) sep"):
        map_from_dict({"tsv": {"sep": ";"}}, "m.toml")


def test_uhp_simulate_writes_a_new_format(tsv, tmp_path, capsys):
    out = tmp_path / "s.tsv"
    assert main(["simulate", "whole", "--duration", "0.05", "--out", str(out)]) == 0
    assert "(50 rows)" in capsys.readouterr().out
    log = uhp_io.read_log(out)
    assert len(log) == 50 and {"t", "q_m1", "true_P_Cn_x"} <= set(log.columns)


def test_the_command_line_lists_a_new_format(tsv, tmp_path, capsys):
    for verb, words in (
        ("estimate", "(.csv/.parquet/.tdms/.mat/.tsv)"),
        ("identify", "(.csv/.parquet/.tdms/.mat/.tsv)"),
        ("simulate", "(.csv/.parquet/.mat/.tsv)"),
    ):
        assert main([verb, "--help"]) == 0
        assert words in " ".join(capsys.readouterr().out.split()), verb
    assert main(["estimate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "OUT: .csv, .parquet, .pq, .mat, .tsv)" in text
    assert "[sign], [tdms], [tsv], [encoder], [motor]; docs/logs.md)" in text  # --map's tables
    assert main(["estimate", "--example", "-o", str(tmp_path / "o.tdms")]) == 1
    assert "cannot write TDMS (write .csv, .parquet, .mat or .tsv)" in capsys.readouterr().err
    assert main(["estimate", str(tmp_path / "x.txt"), "-o", str(tmp_path / "o.csv")]) == 1
    assert "(expected .csv, .parquet, .pq, .tdms, .mat, .tsv)" in capsys.readouterr().err


def test_unregistered_the_format_is_unknown_again(tmp_path, capsys):
    formats.register(toy.FORMAT)
    formats.unregister("tsv")
    assert main(["estimate", str(tmp_path / "x.tsv"), "-o", str(tmp_path / "o.csv")]) == 1
    assert "unknown log format '.tsv'" in capsys.readouterr().err
    with pytest.raises(MapError, match="unknown table"):
        map_from_dict({"tsv": {"comment": "#"}}, "m.toml")


def test_register_refuses_what_a_format_does_not_implement(tsv):
    class Half(formats.LogFormat):
        name, extensions, writable = "half", (".half",), True

        def read_chunks(self, path, rows, options):
            yield pd.DataFrame()

    with pytest.raises(ValueError, match="declares write"):
        formats.register(Half())
    with pytest.raises(ValueError, match="named 'tsv'"):
        formats.register(toy.TsvFormat())
    Half.name, Half.writable, Half.extensions = "other", False, (".TSV",)
    with pytest.raises(ValueError, match="lower case"):
        formats.register(Half())
    Half.extensions = (".tsv",)
    with pytest.raises(ValueError, match="is tsv's already"):
        formats.register(Half())
    assert "other" not in {f.name for f in formats.formats()}


def test_the_registry_loads_no_format_library():
    """The registry and every shipped format module load pandas, pyarrow, npTDMS, h5py and
    SciPy only to read or write: ``uhp --help`` stays quick."""
    code = (
        "import sys\nimport uhp.logs.formats\nfrom uhp.cli import main\nmain(['--help'])\n"
        "heavy = [m for m in ('pandas', 'pyarrow', 'nptdms', 'h5py', 'scipy', 'numba',"
        " 'matplotlib') if m in sys.modules]\nprint('HEAVY', heavy)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        cwd=Path(__file__).parent,
    ).stdout  # fmt: skip
    assert "HEAVY []" in out
