"""The paper's protocol (uhp.experiments.protocol, what ``uhp validate`` runs by default): the
twin's identification logs, an identification that tells a fit from no fit on truth seeds 0-7, and
the experiments estimated with the identified set beside the nominal one."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOMINAL, STABILITY_SEEDS, assert_stability_bracket
from uhp.experiments.protocol import (
    PROCEDURES,
    identify_on_twin,
    parameter_errors,
    protocol_logs,
    run_protocol,
)
from uhp.twin.truth import truth_params

SEEDS = tuple(range(8))

#: What docs/identification.md calls identified: on every seed of 0-7 the identified error is
#: at most max(half the nominal set's error, 2 standard errors).  Not claimed (documented):
#: c_f (the truth robot does not draw it, spec §6, so the nominal value is exact), l4, d1, l7
#: one by one (only their sum L_C enters P_Cn), l1 (seen only through second-order terms) and
#: the higher-order base parameters (their standard errors exceed their size).
IDENTIFIED = (
    *(f"motor.drum{j}.{n}" for j in (1, 2) for n in ("I_m", "B_m", "F_c", "k_t")),
    "drive.r_p1",
    "drive.T0",
    *(f"drive.k_S[{i}]" for i in range(4)),
    "pantograph.l3",
    "M_alpha[0]",
    "M_phi[0]",
    "S[0]",
    "S[2]",
)


@pytest.fixture(
    scope="module",
    # one xdist group per seed: its two tests share its identification, and the eight seeds
    # (10 s each on a quiet machine) spread over the workers
    params=[pytest.param(s, marks=pytest.mark.xdist_group(f"protocol seed {s}")) for s in SEEDS],
    ids=[f"seed{s}" for s in SEEDS],
)
def protocol(request):
    """One truth seed of 0-7: the seed, its robot, the protocol's identification on it and the
    parameter errors."""
    seed = request.param
    robot = truth_params(NOMINAL, seed)
    ident = identify_on_twin(NOMINAL, robot, seed)
    return seed, robot, ident, parameter_errors(ident, robot, NOMINAL)


def test_protocol_logs_are_a_labs_logs():
    """One log per run of every procedure, spec §8 columns only, each with its own noise."""
    robot = truth_params(NOMINAL, 2)
    logs = protocol_logs(NOMINAL, robot, 2)
    names = [n for n, _ in logs]
    expected = [
        p.name if p.runs == 1 else f"{p.name}{k}" for p in PROCEDURES for k in range(1, p.runs + 1)
    ]
    assert names == expected and len(set(names)) == len(names)
    for _, log in logs:
        assert not [c for c in log.columns if c.startswith("true_")]
    by_name = dict(logs)
    assert {"F_known_x", "T_meter_A", "cables_hooked", "jig_x"} <= set().union(
        *(set(g.columns) for g in by_name.values())
    )
    a, b = by_name["motor1"], by_name["motor2"]  # two runs: the same motion, new noise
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
def test_identified_parameters_beat_the_nominal_set_on_every_seed(protocol):
    """The acceptance rule (docs/identification.md), on every seed (one test each) and every
    parameter claimed; and it can fail: the nominal set itself, taken as "identified", fails it
    on every seed."""
    seed, _, _, errors = protocol
    e = errors.set_index("name")
    assert set(IDENTIFIED) <= set(e.index), set(IDENTIFIED) - set(e.index)
    bad = [(seed, n, e.loc[n].to_dict()) for n in IDENTIFIED if not e.loc[n, "discriminates"]]
    as_prior = e.loc[list(IDENTIFIED)]
    fails = as_prior["prior_error"] > np.maximum(
        0.5 * as_prior["prior_error"], 2.0 * as_prior["se"]
    )
    assert fails.mean() > 0.8, seed
    assert not bad, bad


@pytest.mark.slow
def test_held_out_predictions_are_not_worse_than_nominal(protocol):
    seed, _, ident, _ = protocol
    for kind, v in ident.validation.items():
        assert v["identified"] <= v["before"], (seed, kind, v)


@pytest.mark.slow
@pytest.mark.parametrize("feedback", ["virtual", "sensor"])
@pytest.mark.parametrize(
    "protocol",
    [pytest.param(s, marks=pytest.mark.xdist_group(f"protocol seed {s}")) for s in STABILITY_SEEDS],
    ids=[f"seed{s}" for s in STABILITY_SEEDS],
    indirect=True,
)
def test_coupled_stability_prediction_on_the_identified_set(protocol, feedback):
    """docs/control.md §3: with the controllers on each seed's identified set (what ``uhp
    control`` runs by default), the twin passes the coupled-stability criterion at 0.9 of
    the prediction made on that set and fails it at 1.1, on truth seeds 0-3
    (conftest.STABILITY_BRACKET; the seed's identification is the fixture's, shared)."""
    seed, robot, ident, _ = protocol
    assert_stability_bracket(ident.params, feedback, [seed], [robot])
