"""Tests of the ``uhp`` command (:mod:`uhp.cli`), through ``main([...])`` and the console script."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import assert_error_line, run_cli
from uhp.cli import PARAMETER_UNITS, main
from uhp.logs import files as uhp_io
from uhp.model.flags import Flag
from uhp.model.params import dump_params, nominal, params_to_dict

N_EXAMPLE = 1007  # rows of the shipped example (1001 good + 6 bad)


def _bad_params_file(tmp_path: Path) -> Path:
    text = dump_params(nominal())
    assert "r_p1 = 0.01\n" in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("r_p1 = 0.01\n", "r_p1 = 0.3\n"))
    return path


def _summary_counts(out: str) -> dict[str, int]:
    return {
        m.group(1): int(m.group(2))
        for m in re.finditer(r"^\s+([A-Z_]+)\s+(\d+)\s*$", out, flags=re.MULTILINE)
    }


# --------------------------------------------------------------------------------------------
# params


def test_units_cover_every_parameter():
    names = {f"{sec}.{k}" for sec, table in params_to_dict(nominal()).items() for k in table}
    assert set(PARAMETER_UNITS) == names


def test_params_show_nominal(capsys):
    code, out, err = run_cli(capsys, "params", "show")
    assert code == 0 and err == ""
    assert "built-in nominal" in out
    assert re.search(r"^\s+c\s+= 3\.2\s+\[-\]", out, flags=re.MULTILINE)
    assert re.search(r"^\s+k_S\s+= \[4000\.0, 4000\.0, 4000\.0, 4000\.0\]\s+\[N/m\]", out, re.M)
    assert re.search(r"^\s+T0\s+= 130\.0\s+\[N\]", out, flags=re.MULTILINE)
    assert re.search(r"^\s+F_Tr_max\s+= 192\s+\[N\]", out, flags=re.MULTILINE)
    p = nominal()
    for sec in ("drive", "motor", "pantograph", "workspace"):
        assert f"[{sec}]" in out
        for f in fields(p.motors[0] if sec == "motor" else getattr(p, sec)):
            unit = PARAMETER_UNITS[f"{sec}.{f.name}"]
            assert re.search(rf"^\s+{f.name}\s+= .*\[{re.escape(unit)}\]$", out, re.M), f.name
    assert "[?]" not in out


def test_params_show_d1_zero_and_file(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "params", "show", "--d1-zero")
    assert code == 0
    assert re.search(r"^\s+d1\s+= 0\.0\s", out, flags=re.MULTILINE)
    assert re.search(r"^\s+l7\s+= 0\.34\s", out, flags=re.MULTILINE)
    assert re.search(r"^\s+c\s+= 3\.2\s", out, flags=re.MULTILINE)

    path = tmp_path / "mine.toml"
    path.write_text(dump_params(nominal()).replace("T0 = 130.0", "T0 = 100.0"))
    code, out, _ = run_cli(capsys, "params", "show", str(path))
    assert code == 0 and str(path) in out
    assert re.search(r"^\s+T0\s+= 100\.0\s+\[N\]", out, flags=re.MULTILINE)
    assert re.search(r"^\s+T_min\s+= -20\s+\[N\]", out, flags=re.MULTILINE)


def test_params_check(capsys, tmp_path):
    good = tmp_path / "good.toml"
    good.write_text(dump_params(nominal()))
    code, out, err = run_cli(capsys, "params", "check", str(good))
    assert (code, out.strip(), err) == (0, "ok", "")

    bad = _bad_params_file(tmp_path)
    code, out, err = run_cli(capsys, "params", "check", str(bad))
    assert code == 1 and out == ""
    assert_error_line(err, str(bad), "drive.r_p1", "0.3")

    code, _, err = run_cli(capsys, "params", "check", str(tmp_path / "nope.toml"))
    assert code == 1
    assert_error_line(err, "nope.toml", "cannot read")

    broken = tmp_path / "broken.toml"
    broken.write_text("[drive\nl1 = ")
    code, _, err = run_cli(capsys, "params", "check", str(broken))
    assert code == 1
    assert_error_line(err, "broken.toml", "TOML")


def test_params_show_bad_file_is_an_error(capsys, tmp_path):
    code, out, err = run_cli(capsys, "params", "show", str(_bad_params_file(tmp_path)))
    assert code == 1 and out == ""
    assert_error_line(err, "drive.r_p1")


# --------------------------------------------------------------------------------------------
# estimate


@pytest.mark.parametrize("name", ["out.csv", "out.parquet"])
def test_estimate_example_summary_matches_output(capsys, tmp_path, name):
    out_path = tmp_path / name
    code, out, err = run_cli(capsys, "estimate", "--example", "-o", str(out_path))
    assert code == 0 and err == ""
    result = uhp_io.read_log(out_path)
    assert len(result) == N_EXAMPLE
    assert f"rows read: {N_EXAMPLE}, rows written: {N_EXAMPLE}" in out
    flags = result["flag"].to_numpy()
    counts = _summary_counts(out)
    assert counts == {f.name: int(np.count_nonzero(flags & int(f))) for f in Flag}
    assert counts["NON_FINITE_INPUT"] == 3 and counts["OUTSIDE_WORKSPACE"] == 2
    n_flagged = int(np.count_nonzero(flags))
    assert f"rows flagged: {n_flagged} ({N_EXAMPLE - n_flagged} good)" in out
    assert "1 non-numeric cell(s) in n_SB" in out
    assert "F_Cn_est" in out
    assert f"output: {out_path}" in out


def test_estimate_log_with_params(capsys, tmp_path):
    with uhp_io.example_log() as path:
        df = uhp_io.read_log(path).iloc[:50]
    df["extra"] = np.arange(50)
    log = tmp_path / "run.pq"
    uhp_io.write_log(df, log)
    params = tmp_path / "p.toml"
    params.write_text(dump_params(nominal()))
    out_path = tmp_path / "est.parquet"
    argv = ["estimate", str(log), "-o", str(out_path), "--params", str(params)]
    code, out, err = run_cli(capsys, *argv)
    assert code == 0 and err == ""
    assert f"input: {log}" in out and f"parameters: {params}" in out
    result = uhp_io.read_log(out_path)
    assert list(result.columns[: len(df.columns)]) == list(df.columns)
    assert (result["flag"] == 0).all() and result["P_Cn_x"].notna().all()
    assert _summary_counts(out) == {f.name: 0 for f in Flag}

    # Estimating the output again replaces the estimate columns, and says so.
    again = tmp_path / "again.csv"
    code, out, _ = run_cli(capsys, "estimate", str(out_path), "-o", str(again))
    assert code == 0 and "replaced existing column(s) P_Tr_x" in out
    assert list(uhp_io.read_log(again).columns) == list(result.columns)


def test_estimate_bad_inputs(capsys, tmp_path):
    bad_ext = tmp_path / "out.txt"
    code, out, err = run_cli(capsys, "estimate", "--example", "-o", str(bad_ext))
    assert code == 1 and out == "" and not bad_ext.exists()
    assert_error_line(err, "out.txt", "unknown log format")

    out_csv = tmp_path / "out.csv"
    code, _, err = run_cli(capsys, "estimate", str(tmp_path / "missing.csv"), "-o", str(out_csv))
    assert code == 1 and not out_csv.exists()
    assert_error_line(err, "missing.csv", "No such file")

    no_col = tmp_path / "no_col.csv"
    no_col.write_text("t,q_m1,q_m2,n_SA\n0,0,0,0\n")
    code, _, err = run_cli(capsys, "estimate", str(no_col), "-o", str(out_csv))
    assert code == 1
    assert_error_line(err, "no_col.csv", "n_SB")

    corrupt = tmp_path / "corrupt.parquet"
    corrupt.write_bytes(b"not parquet at all")
    code, _, err = run_cli(capsys, "estimate", str(corrupt), "-o", str(out_csv))
    assert code == 1
    assert_error_line(err, "corrupt.parquet")

    bad = _bad_params_file(tmp_path)
    code, _, err = run_cli(
        capsys, "estimate", "--example", "-o", str(out_csv), "--params", str(bad)
    )
    assert code == 1 and not out_csv.exists()
    assert_error_line(err, "bad.toml", "drive.r_p1")

    code, _, err = run_cli(capsys, "estimate", "--example", "-o", str(tmp_path / "no" / "x.csv"))
    assert code == 1
    assert_error_line(err, "x.csv", "cannot write")


@pytest.mark.parametrize(
    "argv",
    [
        ["estimate", "log.csv", "--example", "-o", "out.csv"],  # LOG and --example exclude
        ["estimate", "-o", "out.csv"],  # one of them is required
        ["estimate", "--example"],  # -o is required
        ["params"],
        ["frobnicate"],
        [],
    ],
)
def test_usage_errors_exit_2(capsys, argv):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == ""
    assert "usage: uhp" in err and "Traceback" not in err


@pytest.mark.parametrize("verb", [[], ["params"], ["params", "show"], ["params", "check"],
                                  ["estimate"]])  # fmt: skip
def test_help_has_an_example(capsys, verb):
    code, out, _ = run_cli(capsys, *verb, "--help")
    assert code == 0
    assert "example" in out and "uhp " in out.split("example", 1)[1]


def test_version(capsys):
    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and re.fullmatch(r"uhp \d+\.\d+\.\d+\S*\n", out)


# --------------------------------------------------------------------------------------------
# the installed console script and python -m uhp


def _console_script() -> str:
    exe = shutil.which("uhp", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.fail("the console script `uhp` is not installed next to the interpreter")
    return exe


def test_console_script_estimates_the_example(tmp_path):
    proc = subprocess.run(
        [_console_script(), "estimate", "--example", "-o", "tmp.csv"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    result = uhp_io.read_log(tmp_path / "tmp.csv")
    assert len(result) == N_EXAMPLE
    assert _summary_counts(proc.stdout)["NON_FINITE_INPUT"] == 3


def test_python_m_uhp_reports_errors_without_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "uhp", "estimate", "--example", "-o", "x.xlsx"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 1
    assert_error_line(proc.stderr, "x.xlsx", "unknown log format")


@pytest.mark.parametrize("force", ["inverse-dynamics", "momentum", "none"])
def test_estimate_force_options(tmp_path, capsys, force):
    out = tmp_path / "est.csv"
    assert main(["estimate", "--example", "-o", str(out), "--force", force]) == 0
    text = capsys.readouterr().out
    df = pd.read_csv(out)
    F = df[["F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z"]]
    good = df["flag"] == 0
    if force == "none":
        assert F.isna().all(axis=None) and "not estimated" in text
    else:
        assert F[good].notna().all(axis=None) and "unobservable" in text
        assert (F[good].abs() < 0.05).all(axis=None)  # nobody touches the example's handle
    if force == "momentum":
        assert (df["flag"] & int(Flag.OBSERVER_TRANSIENT)).any()


def test_estimate_rejects_a_bad_observer_gain(tmp_path, capsys):
    assert (
        main(["estimate", "--example", "-o", str(tmp_path / "x.csv"), "--observer-gain", "0"]) == 2
    )
    assert "must be positive" in capsys.readouterr().err


def test_estimate_causal_with_the_tracking_filter(capsys, tmp_path):
    """``--causal --velocity tracking``: the contact force from the tracking filter's
    derivatives (docs/estimators.md), the same rows and kinematics as the default run, a
    different force, and the summary says which derivatives were used."""
    a, b = tmp_path / "sg.csv", tmp_path / "tracking.csv"
    assert run_cli(capsys, "estimate", "--example", "--causal", "-o", str(a))[0] == 0
    code, out, err = run_cli(
        capsys, "estimate", "--example", "--causal", "--velocity", "tracking", "-o", str(b)
    )
    assert code == 0 and err == ""
    assert "(causal, tracking filter)" in out
    sg, tr = uhp_io.read_log(a), uhp_io.read_log(b)
    assert len(sg) == len(tr) == N_EXAMPLE
    np.testing.assert_array_equal(sg["P_Cn_x"], tr["P_Cn_x"])
    f_sg, f_tr = sg["F_Cn_est_x"].to_numpy(), tr["F_Cn_est_x"].to_numpy()
    both = np.isfinite(f_sg) & np.isfinite(f_tr)
    assert both.sum() > 500 and not np.allclose(f_sg[both], f_tr[both])
