"""The twin's verbs: uhp simulate and uhp validate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from uhp.cli import main
from uhp.logs.files import REQUIRED_COLUMNS, estimate_log
from uhp.model.params import dump_params, load_params, nominal


def test_simulate_writes_a_sensor_log_that_estimates(tmp_path, capsys):
    out = tmp_path / "whole.csv"
    assert main(["simulate", "whole", "--duration", "1.5", "--out", str(out)]) == 0
    assert "1500 rows" in capsys.readouterr().out
    log = pd.read_csv(out)
    assert len(log) == 1500 and all(c in log.columns for c in REQUIRED_COLUMNS)
    assert {"tau_m1", "incl_x", "F_Cn_x", "true_P_Cn_x", "true_F_Cn_x"} <= set(log.columns)
    est, _ = estimate_log(nominal(), log.drop(columns=[c for c in log if c.startswith("true_")]))
    assert (est["flag"] == 0).mean() > 0.9  # a short log: the causal start-up rows are few
    err = (
        (est["P_Cn_x"] - log["true_P_Cn_x"]) ** 2 + (est["P_Cn_y"] - log["true_P_Cn_y"]) ** 2
    ) ** 0.5
    assert err.mean() < 2e-3


def test_simulate_rejects_bad_input(tmp_path, capsys):
    assert main(["simulate", "ballet", "--duration", "1", "--out", str(tmp_path / "x.csv")]) == 2
    assert main(["simulate", "whole", "--duration", "-1", "--out", str(tmp_path / "x.csv")]) == 1
    assert "positive" in capsys.readouterr().err
    assert main(["simulate", "whole", "--duration", "1", "--out", str(tmp_path / "x.txt")]) == 1


@pytest.mark.slow
def test_validate_writes_everything(tmp_path, capsys):
    out = tmp_path / "val"
    assert main(["validate", "--out", str(out), "--duration", "6"]) == 0
    text = capsys.readouterr().out
    assert "beats paper" in text and "paper results beaten" in text
    for f in ("table.md", "table.csv", "report.html"):
        assert (out / f).is_file()
    for name in ("kinematics", "drive", "pantograph", "whole"):
        assert (out / "logs" / f"{name}.parquet").is_file()
    table = pd.read_csv(out / "table.csv")
    assert set(table["experiment"]) == {"kinematics", "drive", "pantograph", "whole"}
    assert len(list((out / "figures").glob("*.png"))) >= 5
    assert len(list((out / "figures").glob("*.svg"))) >= 5
    # the protocol by default: identified beside nominal, the truth drawn around the nominal set
    assert text.startswith("truth robot: the built-in nominal set (spec §5)")
    assert "identified: paper results beaten" in text and "nominal: paper results beaten" in text
    for col in ("uhp_reference", "uhp_truth", "beats_paper", "nominal_reference",
                "nominal_truth", "nominal_beats_paper"):  # fmt: skip
        assert table[col].notna().any(), col
    assert not np.array_equal(table["uhp_truth"], table["nominal_truth"])
    identified = load_params(out / "identified.toml")
    assert identified != nominal() and identified.drive.T0 != nominal().drive.T0


@pytest.mark.slow
def test_validate_without_identification_judges_the_given_set(tmp_path, capsys):
    """--no-identify estimates with --params alone, on a truth robot drawn around the nominal
    set (not around --params): a set with springs 5 % too stiff shows its error."""
    bad = tmp_path / "bad.toml"
    p = nominal()
    stiff = tuple(1.05 * k for k in p.drive.k_S)
    bad.write_text(
        dump_params(dataclasses.replace(p, drive=dataclasses.replace(p.drive, k_S=stiff)))
    )
    runs = {}
    for name, params in (("nominal", []), ("bad", ["--params", str(bad)])):
        out = tmp_path / name
        argv = ["validate", "--no-identify", "--out", str(out), "--duration", "6", *params]
        assert main(argv) == 0
        text = capsys.readouterr().out
        assert "estimators:" in text and "(no identification)" in text
        assert "the built-in nominal set (spec §5) with the spec's tolerances" in text
        runs[name] = pd.read_csv(out / "table.csv")
        assert "nominal_truth" not in runs[name] and not (out / "identified.toml").exists()
    f_tr = (runs["nominal"]["quantity"] == "F_Tr error, mean") & (
        runs["nominal"]["experiment"] == "pantograph"
    )
    assert (
        runs["bad"].loc[f_tr, "uhp_truth"].item()
        > 2 * runs["nominal"].loc[f_tr, "uhp_truth"].item()
    )
