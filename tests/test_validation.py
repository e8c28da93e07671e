"""The four validation experiments on the twin: their conditions, and the zero-error limit."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOMINAL
from uhp.experiments import validation as va
from uhp.model.sensors import IDEAL_SENSORS, SPEC_SENSORS
from uhp.twin.scenarios import EXPERIMENTS
from uhp.twin.truth import truth_params


@pytest.fixture(scope="module")
def ideal():
    tr = truth_params(NOMINAL, None)
    return {n: va.run_experiment(n, NOMINAL, tr, IDEAL_SENSORS, seed=0) for n in EXPERIMENTS}


def test_scenarios_have_the_papers_conditions(ideal):
    """drive: Pantograph locked; pantograph: drums held at 0; kinematics: nobody at the handle;
    the drives are 5 s sinusoids; 20 s logged at 1 kHz after the pre-roll."""
    for r in ideal.values():
        log = r.log
        assert len(log) == 20_000 and log["t"].iloc[0] == 0.0
        assert np.allclose(np.diff(log["t"]), 1e-3)
    d = ideal["drive"].log
    assert (d[["true_alpha", "true_phi1"]] == 0.0).all(axis=None)
    assert (d[["true_P_Tr_x", "true_P_Tr_y", "true_P_Tr_z"]] == 0.0).all(axis=None)
    pt = ideal["pantograph"].log
    # held at 0 by the PD loop: the spring torque (≤ ~1.5 N m) over Kp = 200 N m/rad
    assert np.abs(pt[["true_q_m1", "true_q_m2"]]).max().max() < 0.01
    assert np.hypot(pt["true_P_Cn_x"], pt["true_P_Cn_y"]).max() > 0.04  # the user moves it
    k = ideal["kinematics"].log
    assert (k[["true_F_Cn_x", "true_F_Cn_y", "true_F_Cn_z"]] == 0.0).all(axis=None)
    for name in ("kinematics", "drive", "whole"):
        q1 = ideal[name].log["true_q_m1"].to_numpy()
        # 5 s period: the drum angle repeats after 5000 samples (PD tracking, steady state)
        assert np.max(np.abs(q1[5000:10000] - q1[10000:15000])) < 1e-3
        spectrum = np.abs(np.fft.rfft(q1))
        assert np.argmax(spectrum[1:]) + 1 == 4  # 4 periods in 20 s


def test_without_noise_or_parameter_error_the_errors_vanish(ideal):
    """Nominal truth, ideal sensors: what is left is the model's own approximations.  Bounds:
    P_Cn 1e-9 m (rounding of the solve); spring forces 0.1 N mean (the differentiator on the
    drums and the tanh friction's kinks at speed reversals); F_Tr against the truth 1e-9 N (the
    estimator's F_Tr is the simulator's energy gradient, so only the solve's rounding, 1e-15 m,
    times the stiffness is left: 2e-13 N measured; the spec's span form was 0.05 N off); F_Cn
    0.03 N mean (the differentiator alone: 0.013 N measured)."""
    m = {n: r.metrics for n, r in ideal.items()}
    for n in ("kinematics", "pantograph", "whole"):
        assert m[n]["P_Cn.max"]["truth"] < 1e-9 and m[n]["P_Cn.max"]["reference"] < 1e-9
    assert m["drive"]["F_S.mean"]["truth"] < 0.1
    for n in ("pantograph", "whole"):
        assert m[n]["F_Tr.max"]["truth"] < 1e-9
        assert m[n]["F_Cn.mean"]["truth"] < 0.03


def test_with_the_spec_noise_the_paper_is_beaten_where_the_model_allows():
    """Seed 0 with the spec's sensors and tolerances: the kinematic and force rows beat the
    paper, and the contact force is within 1 N (the validation's target)."""
    tr = truth_params(NOMINAL, 0)
    for name in ("kinematics", "whole"):
        m = va.run_experiment(name, NOMINAL, tr, SPEC_SENSORS, seed=0).metrics
        assert m["P_Cn.mean"]["reference"] < va.PAPER[f"{name}.P_Cn.mean"][1]
        assert m["P_Cn.max"]["reference"] < va.PAPER[f"{name}.P_Cn.max"][1]
    m = va.run_experiment("pantograph", NOMINAL, tr, SPEC_SENSORS, seed=0).metrics
    assert m["F_Tr.mean"]["reference"] < va.PAPER["pantograph.F_Tr.mean"][1]
    assert m["F_Cn.mean"]["truth"] < 1.0
