"""Geometry calibration (uhp.identify.geometry) and its calibration-jig scenario on the twin."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from conftest import assert_error_line, run_cli
from uhp.experiments import validation as va
from uhp.identify import IdentificationError, identify_logs
from uhp.identify import geometry as ig
from uhp.model.params import load_params, nominal
from uhp.model.sensors import IDEAL_SENSORS, INCL_TIME_CONSTANT, SPEC_SENSORS
from uhp.model.tolerances import JIG_ACCURACY, LENGTH_TOL, PULLEY_RADIUS_TOL
from uhp.twin.logs import simulate_log
from uhp.twin.scenarios import (
    JIG_POINTS,
    calibration_jig,
    motor_excitation,
    workspace_excitation,
)
from uhp.twin.truth import TruthRobot, truth_params

P = nominal()
SEEDS = range(8)
#: Perfect sensors but for the inclinometer's lag, which the calibration models (its prior is
#: the spec's 20 ms; a lag-free sensor is another sensor).
IDEAL = dataclasses.replace(IDEAL_SENSORS, incl_time_constant=INCL_TIME_CONSTANT)
#: Parameters the calibration identifies (docs/identification.md); L_C is checked as a sum.
IDENTIFIED = ("drive.r_p1", "pantograph.l3")
UNSEEN = ("drive.l2", "drive.r_p2", "pantograph.l6", "pantograph.l8", "pantograph.l9",
          "pantograph.l10")  # fmt: skip
#: A known geometry error for the round trip, every one within its tolerance.
ERRORS = {"drive.l1": 0.3e-3, "drive.r_p1": 0.03e-3, "drive.l2": 0.4e-3,
          "pantograph.l3": 0.4e-3, "pantograph.l4": 0.3e-3, "pantograph.l7": -0.4e-3}  # fmt: skip


def _value(p, name: str) -> float:
    sec, field = name.split(".")
    return float(getattr(getattr(p, sec), field))


def _strip(log):
    return log.drop(columns=[c for c in log.columns if c.startswith("true_")])


@pytest.fixture(scope="module")
def ideal():
    """Ideal sensors and a perfect jig on a robot with the known errors :data:`ERRORS`."""
    truth = ig.with_geometry(P, {n: _value(P, n) + e for n, e in ERRORS.items()})
    k_t = tuple(m.k_t for m in P.motors)
    robot = TruthRobot(params=truth, joint_damping=0.0, k_t_true=k_t, k_t_nominal=k_t, nominal=P)
    jig = simulate_log(calibration_jig(truth, accuracy=0.0), robot, IDEAL)
    ws = simulate_log(workspace_excitation(truth, duration=20.0), robot, IDEAL)
    return truth, jig, ws


def test_jig_log_clamps_the_handle_at_its_points():
    """13 marked windows, the true handle within the jig's accuracy (√2 of it in the plane)
    plus 5 µm of the fixture's give; no marks outside the windows."""
    robot = truth_params(P, 3)
    log = simulate_log(calibration_jig(robot.params, seed=3), robot, SPEC_SENSORS, seed=3)
    mark = np.isfinite(log["jig_x"]).to_numpy()
    assert np.array_equal(mark, np.isfinite(log["jig_y"]).to_numpy())
    starts = np.flatnonzero(mark & ~np.r_[False, mark[:-1]])
    assert len(starts) == len(JIG_POINTS)
    stated = log.loc[mark, ["jig_x", "jig_y"]].to_numpy()
    true = log.loc[mark, ["true_P_Cn_x", "true_P_Cn_y"]].to_numpy()
    assert np.max(np.linalg.norm(true - stated, axis=1)) < math.sqrt(2) * JIG_ACCURACY + 5e-6
    assert np.allclose(np.unique(stated, axis=0), np.unique(np.array(JIG_POINTS), axis=0))


def test_round_trip_on_ideal_sensors(ideal):
    """A known error recovered to a small fraction of its tolerance: r_p1 within 0.5 µm
    (tolerance ±50 µm), l3 within 10 µm and L_C within 5 µm (±0.5 mm, ±1.5 mm); what remains
    is the floor of the inclinometer's block weights, not a model error."""
    truth, jig, ws = ideal
    cal = ig.identify_geometry([("ws", ws), ("jig", jig)], P, jig_accuracy=1e-6)
    got = dict(zip(cal.names, cal.values, strict=True))
    assert abs(got["drive.r_p1"] - truth.drive.r_p1) < 0.5e-6
    assert abs(got["pantograph.l3"] - truth.pantograph.l3) < 10e-6
    assert abs(cal.L_C - truth.L_C) < 5e-6
    assert set(IDENTIFIED) <= set(cal.identified) and cal.L_C_identified
    assert abs(cal.params.L_C - truth.L_C) < 5e-6  # and the parameter set carries it


def test_what_no_log_sees_is_reported_and_kept(ideal):
    """The lower pulleys and the four-bar enter neither P_Cn nor the bar's tilt: their columns
    are zero, they keep the prior's value and σ, and the notes name them; only the sum
    l4 + d1 + l7 is seen; without a jig log L_C is not identified."""
    _, jig, ws = ideal
    cal = ig.identify_geometry([("ws", ws), ("jig", jig)], P, jig_accuracy=1e-6)
    t = cal.table()
    for name in UNSEEN:
        assert t.loc[name, "value"] == _value(P, name)
        band = PULLEY_RADIUS_TOL if name.endswith("r_p2") else LENGTH_TOL
        assert t.loc[name, "std"] == pytest.approx(band / math.sqrt(3), rel=1e-9)
        assert name not in cal.identified
    unseen_note = next(n for n in cal.notes if n.startswith("not identifiable: l2"))
    assert "l10" in unseen_note
    assert sum("only l4 + d1 + l7 enters P_Cn" in n for n in cal.notes) == 2
    assert not {"pantograph.l4", "pantograph.d1", "pantograph.l7"} & set(cal.identified)
    assert np.sum(cal.geometry_singular_values > 1.0) == 4  # r_p1, l3, L_C, l1
    alone = ig.identify_geometry([("ws", ws)], P, prior_std={"pantograph.l3": 1e-9})
    assert not alone.L_C_identified
    assert any("L_C" in n and "needs a jig log" in n for n in alone.notes)
    # a prior of its own holds l3 (a length measured otherwise): the data then move r_p1 alone
    i = alone.names.index("pantograph.l3")
    assert abs(alone.values[i] - P.pantograph.l3) < 1e-8 and "pantograph.l3" not in alone.identified


def test_sensitivities_do_not_depend_on_the_step(ideal):
    """Forward differences of FD_STEP and a quarter of it agree to 1e-3 of each column."""
    _, jig, ws = ideal
    logs = [("ws", ws.iloc[:8000]), ("jig", jig)]
    names, J = ig.sensitivities(logs, P)
    _, J4 = ig.sensitivities(logs, P, step=ig.FD_STEP / 4)
    norm = np.linalg.norm(J, axis=0)
    seen = norm > 0
    assert np.all(np.linalg.norm(J - J4, axis=0)[seen] <= 1e-3 * norm[seen])
    assert not seen[[names.index(n) for n in UNSEEN]].any()


def test_a_log_without_a_reference_is_refused():
    log = simulate_log(workspace_excitation(P, duration=2.0), truth_params(P, None), IDEAL_SENSORS)
    with pytest.raises(IdentificationError, match="inclinometer"):
        ig.identify_geometry([("w", log.drop(columns=["incl_x", "incl_y"]))], P)
    with pytest.raises(IdentificationError, match="geometry calibration needs"):
        identify_logs([("m", log.drop(columns=["incl_x", "incl_y"]))], P, "geometry")


# ---------------------------------------------------------------------------------------------
# the protocol's logs over truth seeds 0-7


@pytest.fixture(scope="module")
def seeds():
    """Per seed: the truth robot, the calibration (a locked motor log, a workspace sweep, the
    jig) and its kinematics experiment's P_Cn error against the truth with the nominal set,
    the calibrated one and the truth's own parameters (the floor of the log's sensors)."""
    out = {}
    for seed in SEEDS:
        robot = truth_params(P, seed)
        t = robot.params
        logs = [
            (name, _strip(simulate_log(sc, robot, SPEC_SENSORS, seed=seed, noise_seed=n)))
            for name, sc, n in (
                ("motor", motor_excitation(t, duration=20.0, seed=seed), 10 * seed + 1),
                ("workspace", workspace_excitation(t, duration=40.0, seed=seed), 10 * seed + 1),
                ("jig", calibration_jig(t, seed=seed), 10 * seed + 3),
            )
        ]  # fmt: skip
        cal = ig.identify_geometry(logs[1:], P, locked=logs[:1])
        err = {
            k: va.run_experiment("kinematics", q, robot, SPEC_SENSORS, seed=seed).metrics[
                "P_Cn.mean"
            ]["truth"]
            for k, q in (("nominal", P), ("calibrated", cal.params), ("truth", t))
        }
        out[seed] = (robot, cal, err)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", [*IDENTIFIED, "L_C"])
def test_identified_beats_nominal_on_every_seed(seeds, name):
    """The acceptance rule on seeds 0-7: identified error <= max(½ nominal error, 2 standard
    errors); the parameter is reported identified on every seed."""
    for seed, (robot, cal, _) in seeds.items():
        if name == "L_C":
            got, se, true, nom = cal.L_C, cal.L_C_std, robot.params.L_C, P.L_C
            assert cal.L_C_identified, seed
        else:
            i = cal.names.index(name)
            got, se, true, nom = (
                cal.values[i],
                cal.std[i],
                _value(robot.params, name),
                _value(P, name),
            )
            assert name in cal.identified, seed
        assert abs(got - true) <= max(0.5 * abs(nom - true), 2 * se), (seed, got - true, se)


@pytest.mark.slow
def test_the_kinematics_target(seeds):
    """The kinematics row against the truth: <= 0.3 mm on every seed, and within
    5 µm of what the truth's own parameters achieve (the potentiometers' bows and noise of
    the validation log itself: 0.10-0.20 mm); nominal is up to 0.58 mm.  The median target of
    0.15 mm is below that floor (median 0.177 mm) and is not claimed (docs)."""
    for seed, (_, _, err) in seeds.items():
        assert err["calibrated"] <= 0.3e-3, seed
        assert err["calibrated"] <= err["truth"] + 5e-6, seed
    cal = np.median([e["calibrated"] for _, _, e in seeds.values()])
    nom = np.median([e["nominal"] for _, _, e in seeds.values()])
    assert cal < 0.6 * nom


# ---------------------------------------------------------------------------------------------
# the command line


@pytest.mark.slow
def test_cli_simulates_a_jig_and_calibrates(tmp_path, capsys):
    """``uhp simulate calibration-jig`` writes the jig columns; ``uhp identify --what
    geometry`` prints the calibration and writes a valid set with the calibrated ``L_C``, on
    a robot (truth seed 11) whose ``L_C`` is 1.25 mm off the nominal set's."""
    jig, ws = tmp_path / "jig.parquet", tmp_path / "ws.parquet"
    code, text, err = run_cli(capsys, "simulate", "calibration-jig", "--duration", "26",
                              "--out", str(jig), "--truth-seed", "11")  # fmt: skip
    assert code == 0, err
    assert {"jig_x", "jig_y"} <= set(pd.read_parquet(jig).columns)
    code, _, err = run_cli(capsys, "simulate", "excite-workspace", "--duration", "10", "--out",
                           str(ws), "--truth-seed", "11")  # fmt: skip
    assert code == 0, err
    out = tmp_path / "g.toml"
    code, text, err = run_cli(capsys, "identify", str(ws), str(jig), "--what", "geometry",
                              "-o", str(out))  # fmt: skip
    assert code == 0, err
    assert "L_C = l4 + d1 + l7" in text and "identified" in text and "jig 1" in text
    p = load_params(out)
    true = truth_params(P, 11).params.L_C
    # within a tenth of the nominal set's error on this robot (1.25 mm): the calibration's
    # standard error is 28 µm, its error measured 1.3 µm; the nominal L_C is ten times the bound
    assert abs(p.L_C - true) < 0.1 * abs(P.L_C - true)
    assert abs(P.L_C - true) > 1e-3  # a robot on which the calibration has something to do
    assert p.pantograph.l3 != P.pantograph.l3 and p.drive.l2 == P.drive.l2


def test_cli_geometry_needs_a_reference(tmp_path, capsys):
    log = simulate_log(motor_excitation(P, duration=5.0), truth_params(P, None), IDEAL_SENSORS)
    path = tmp_path / "f.parquet"
    log.drop(columns=["incl_x", "incl_y"]).to_parquet(path)
    code, _, err = run_cli(capsys, "identify", str(path), "--what", "geometry", "-o",
                           str(tmp_path / "g.toml"))  # fmt: skip
    assert code == 1
    assert_error_line(err, "geometry calibration needs", "calibration-jig")
