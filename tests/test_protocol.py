"""The paper's protocol (uhp.protocol, what ``uhp validate`` runs by default): the twin's
identification logs, an identification that tells a fit from no fit on truth seeds 0-7, and the
experiments estimated with the identified set beside the nominal one."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOMINAL
from uhp.protocol import (
    PROCEDURES,
    identify_on_twin,
    parameter_errors,
    protocol_logs,
    run_protocol,
)
from uhp.twin.truth import truth_params

SEEDS = tuple(range(8))

#: What docs/identification.md calls identified: on every seed of 0-7 the identified error is
#: at most max(half the nominal set's error, 2 standard errors).
IDENTIFIED = (
    "motor.drum1.B_m",
    "motor.drum2.B_m",
    "drive.r_p1",
    "M_alpha[0]",
)


@pytest.fixture(scope="module")
def protocol():
    out = {}
    for seed in SEEDS:
        robot = truth_params(NOMINAL, seed)
        ident = identify_on_twin(NOMINAL, robot, seed)
        out[seed] = (robot, ident, parameter_errors(ident, robot, NOMINAL))
    return out


def test_protocol_logs_are_a_labs_logs():
    """One log per run of every procedure, spec §8 columns only, each with its own noise."""
    robot = truth_params(NOMINAL, 2)
    logs = protocol_logs(NOMINAL, robot, 2)
    names = [n for n, _ in logs]
    assert names == [f"{p.name}{k}" for p in PROCEDURES for k in range(1, p.runs + 1)]
    for _, log in logs:
        assert not [c for c in log.columns if c.startswith("true_")]
    a, b = logs[0][1], logs[1][1]  # two runs of the motor excitation: same motion, new noise
    assert len(a) == len(b) and not np.array_equal(a["n_SA"], b["n_SA"])
    assert np.max(np.abs(a["q_m1"] - b["q_m1"])) < 0.05


@pytest.mark.slow
def test_the_truth_is_drawn_around_the_base_not_the_estimators_set():
    """``truth_base`` decides the truth robot: an estimator set with a wrong pretension is
    judged against the nominal robot and shows its error; nothing is identified."""
    import dataclasses

    bad = dataclasses.replace(NOMINAL, drive=dataclasses.replace(NOMINAL.drive, T0=150.0))
    res = run_protocol(bad, 3, truth_base=NOMINAL, identify=False, duration=6.0)
    assert res.robot == truth_params(NOMINAL, 3)
    assert res.identified is None and res.identification is None and res.main is res.nominal
    good = run_protocol(NOMINAL, 3, identify=False, duration=6.0)
    err = {k: r.nominal["pantograph"].metrics["F_Tr.mean"]["truth"] for k, r in
           (("bad", res), ("good", good))}  # fmt: skip
    assert err["bad"] > 3.0 * err["good"]


@pytest.mark.slow
@pytest.mark.parametrize("name", IDENTIFIED)
def test_identified_parameters_beat_the_nominal_set_on_every_seed(protocol, name):
    for seed, (_, _, errors) in protocol.items():
        row = errors.set_index("name").loc[name]
        assert row.discriminates, (seed, row.to_dict())


@pytest.mark.slow
def test_held_out_predictions_are_not_worse_than_nominal(protocol):
    for seed, (_, ident, _) in protocol.items():
        for kind, v in ident.validation.items():
            assert v["identified"] <= v["before"], (seed, kind, v)
