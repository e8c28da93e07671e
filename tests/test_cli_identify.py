"""uhp identify: logs in, a complete parameter file out; clear errors on bad logs."""

from __future__ import annotations

import pandas as pd
import pytest

from conftest import assert_error_line, run_cli
from uhp.model.params import load_annex, load_params, nominal


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    from uhp.cli import main

    d = tmp_path_factory.mktemp("ident")
    for kind in ("motor", "pantograph"):
        for n in (1, 2):
            out = d / f"{kind}{n}.parquet"
            assert main(["simulate", f"excite-{kind}", "--duration", "12", "--out", str(out),
                         "--noise-seed", str(n)]) == 0  # fmt: skip
    out = d / "workspace1.parquet"
    assert main(["simulate", "excite-workspace", "--duration", "30", "--out", str(out)]) == 0
    return d


@pytest.mark.slow
def test_identify_writes_a_valid_parameter_file_and_validates(logs, tmp_path, capsys):
    out = tmp_path / "id.toml"
    files = [str(logs / f) for f in ("motor1.parquet", "motor2.parquet", "workspace1.parquet",
                                      "pantograph1.parquet", "pantograph2.parquet")]  # fmt: skip
    code, text, _ = run_cli(capsys, "identify", *files, "-o", str(out))
    assert code == 0, text
    p = load_params(out)  # complete and valid
    assert p != nominal()
    # T0 and the split are written, with the procedure behind each value and its uncertainty
    assert "T0 (pretension) = " in text
    assert p.drive.T0 != nominal().drive.T0 and "spring constants" in text
    annex = load_annex(out)
    assert "drive.T0" in annex["provenance"] and "motor.drum2.k_t" in annex["provenance"]
    cov = annex["covariance"]
    assert len(cov["names"]) == len(cov["std"]) == len(cov["corr"]) > 10
    assert all(s > 0 for s in cov["std"])
    pan = next(ln for ln in text.splitlines() if ln.strip().startswith("pantograph:"))
    assert pan.endswith("pantograph2.parquet"), pan  # the last Pantograph log validates
    assert "validation on data not used for fitting" in text and "± " in text
    # the identified motors predict the held-out log better than the nominal ones
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("motor:"))
    ident, before = (float(w) for w in (line.split()[1], line.split(",")[1].split()[0]))
    assert ident < before


def test_identify_bad_input(logs, tmp_path, capsys):
    out = tmp_path / "id.toml"
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"t": [0.0, 0.001], "q_m1": [0.0, 0.0]}).to_csv(bad, index=False)
    code, _, err = run_cli(capsys, "identify", str(bad), "-o", str(out))
    assert code == 1 and "missing required column" in err
    # a free-Pantograph log cannot identify the motors
    code, _, err = run_cli(
        capsys, "identify", str(logs / "pantograph1.parquet"), "--what", "motor", "-o", str(out)
    )
    assert code == 1
    assert_error_line(err, "cannot identify", "locked")
    # a too-short locked log
    short = tmp_path / "short.parquet"
    pd.read_parquet(logs / "motor1.parquet").iloc[:2000].to_parquet(short)
    code, _, err = run_cli(capsys, "identify", str(short), "--what", "motor", "-o", str(out))
    assert code == 1 and "cannot identify" in err
    code, _, err = run_cli(
        capsys, "identify", str(logs / "motor1.parquet"), "-o", str(tmp_path / "x.txt")
    )
    assert code == 1 and ".toml" in err
    assert not out.exists()
