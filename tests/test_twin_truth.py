"""Truth robot (spec §6 tolerances): reproducible, in its bands, valid, nominal when asked."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import D1_ZERO, NOMINAL
from uhp.model.params import DRUMS, Params, params_to_dict
from uhp.model.tolerances import (
    DEVIATION_NAMES,
    LENGTH_NAMES,
    N_DRAWS,
    NO_TOLERANCES,
    SPEC_TOLERANCES,
    Tolerances,
    deviation_bands,
)
from uhp.twin.truth import (
    TruthRobot,
    drawn_deviations,
    truth_draws,
    truth_from_draws,
    truth_params,
)

# Relative slack on the band edges: the values are computed in floating point, so a draw at the
# very edge may overshoot by a few ulps of the nominal value.
EDGE = 1e-12


def _flat(p: Params) -> dict[str, float]:
    """Every scalar parameter by dotted name (arrays as name[i] / name[i][j])."""
    out: dict[str, float] = {}

    def walk(name: str, v) -> None:
        if isinstance(v, list):
            for i, x in enumerate(v):
                walk(f"{name}[{i}]", x)
        else:
            out[name] = float(v)

    sections = {"drive": p.drive, "pantograph": p.pantograph, "workspace": p.workspace}
    sections |= {f"motor.{drum}": m for drum, m in zip(DRUMS, p.motors, strict=True)}
    for sec, obj in sections.items():
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            walk(f"{sec}.{f.name}", list(np.asarray(v).tolist()) if isinstance(v, tuple) else v)
    return out


def _bands(p: Params, tol: Tolerances) -> dict[str, tuple[float, str]]:
    """Spec §6 bands by dotted name: (half-width, 'abs' or 'rel'), written out independently."""
    b: dict[str, tuple[float, str]] = {}
    for name in LENGTH_NAMES:
        sec = "drive" if name in ("l1", "l2") else "pantograph"
        b[f"{sec}.{name}"] = (tol.length, "abs")
    b["drive.r_p1"] = b["drive.r_p2"] = (tol.pulley_radius, "abs")
    for i in range(4):
        b[f"drive.k_S[{i}]"] = (tol.k_S, "rel")
    b["drive.T0"] = (tol.T0, "rel")
    for i in range(5):
        b[f"pantograph.m[{i}]"] = (tol.mass, "rel")
        b[f"pantograph.lcm[{i}]"] = (tol.cm_offset, "abs")
        for j in range(3):
            b[f"pantograph.I_E[{i}][{j}]"] = (tol.inertia, "rel")
    for drum in DRUMS:
        b[f"motor.{drum}.I_m"] = b[f"motor.{drum}.J_rotor"] = (tol.inertia, "rel")
        b[f"motor.{drum}.B_m"] = b[f"motor.{drum}.F_c"] = (tol.friction, "rel")
        b[f"motor.{drum}.k_t"] = (tol.k_t, "rel")
    return b


def test_same_seed_same_robot():
    assert truth_params(NOMINAL, 7) == truth_params(NOMINAL, 7)


def test_seed_pins_the_robot_forever():
    # A seed must mean the same robot across releases: pin a few drawn values of seed 0
    # (regenerate only on a deliberate, documented change of the draw order).
    r = truth_params(NOMINAL, 0)
    u = np.random.default_rng(0).uniform(-1.0, 1.0, 10)
    assert r.params.drive.l1 == pytest.approx(0.25 + 0.5e-3 * u[0], rel=0, abs=1e-15)
    assert r.params.pantograph.l3 == pytest.approx(0.20 + 0.5e-3 * u[2], rel=0, abs=1e-15)
    assert r.params.pantograph.l10 == pytest.approx(0.25 + 0.5e-3 * u[9], rel=0, abs=1e-15)
    # literal values (NumPy 2.4, PCG64): the first and last draws, and a rebuilt inertia
    assert r.params.drive.l1 == pytest.approx(0.25013696168732147, rel=1e-14)
    assert r.k_t_true[0] == pytest.approx(0.029376015932470807, rel=1e-14)
    # drum 2's motor: the draws appended after the 47 that drum 1 and everything else keep
    u = np.random.default_rng(0).uniform(-1.0, 1.0, N_DRAWS)
    assert N_DRAWS == 52 and np.array_equal(u[:47], np.random.default_rng(0).uniform(-1, 1, 47))
    assert r.k_t_true[1] == pytest.approx(0.0302 * (1 + 0.05 * u[51]), rel=1e-14)
    assert r.params.motors[1].B_m == pytest.approx(0.02 * (1 + 0.2 * u[49]), rel=1e-14)
    assert r.params.pantograph.I_E[0][1] == pytest.approx(0.012926063883005165, rel=1e-14)


def test_different_seeds_differ():
    robots = [truth_params(NOMINAL, s) for s in range(20)]
    flats = [_flat(r.params) for r in robots]
    for name, (w, _) in _bands(NOMINAL, SPEC_TOLERANCES).items():
        values = {f[name] for f in flats}
        assert w == 0 or len(values) == len(robots), name
    assert len({r.k_t_true for r in robots}) == len(robots)
    assert all(r.k_t_true[0] != r.k_t_true[1] for r in robots)  # each drum its own motor


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO], ids=["nominal", "d1_zero"])
def test_drawn_values_lie_in_their_bands_and_fill_them(p):
    nom = _flat(p)
    bands = _bands(p, SPEC_TOLERANCES)
    dev = {name: [] for name in nom}
    for seed in range(200):
        r = truth_params(p, seed)
        assert isinstance(r.params, Params)
        assert r.joint_damping == 0.02  # spec §6, N·m·s/rad
        assert r.k_t_nominal == tuple(m.k_t for m in p.motors)
        assert r.k_t_true == tuple(m.k_t for m in r.params.motors)
        assert r.nominal is p and r.seed == seed
        for name, v in _flat(r.params).items():
            dev[name].append(v - nom[name])
    for name, d in dev.items():
        d = np.array(d)
        if name not in bands:  # untouched: n_max, N_gear, eta_gear, c_f, g, workspace
            assert np.all(d == 0.0), name
            continue
        w, kind = bands[name]
        lim = w * (abs(nom[name]) if kind == "rel" else 1.0)
        assert np.all(np.abs(d) <= lim * (1 + EDGE) + EDGE * abs(nom[name])), name
        if name == "pantograph.d1" and p.pantograph.d1 == 0.0:
            assert np.all(d >= 0.0)  # reflected at zero: d1 >= 0
            continue
        # uniform over the band: 200 draws reach well into both halves (not a degenerate draw)
        assert d.max() > 0.5 * lim and d.min() < -0.5 * lim, name


def test_uniform_bands_are_uniform():
    # Directly drawn values are uniform in their band: mean ~0 and variance w²/3 over 400 seeds.
    ks = np.array([truth_params(NOMINAL, s).k_t_true for s in range(400)])
    e = (ks / NOMINAL.motors[0].k_t - 1.0) / SPEC_TOLERANCES.k_t
    assert np.all(np.abs(e.mean(axis=0)) < 0.1)  # sigma of the mean is sqrt(1/3/400) = 0.029
    np.testing.assert_allclose(np.var(e, axis=0), 1.0 / 3.0, rtol=0.15)
    assert abs(np.corrcoef(e.T)[0, 1]) < 0.15  # the drums are drawn independently


def test_inertias_stay_rigid_bodies():
    # Spec §5 bars have equal in-plane and normal inertias; independent draws would break the
    # triangle inequality.  The drawn robots must keep it (Params validates it, and we recheck).
    for seed in range(200):
        for a, b, c in truth_params(NOMINAL, seed).params.pantograph.I_E:
            assert a + b >= c and b + c >= a and a + c >= b
        for mo in truth_params(NOMINAL, seed).params.motors:
            assert mo.I_m >= mo.N_gear**2 * mo.J_rotor


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO], ids=["nominal", "d1_zero"])
def test_nominal_case_returns_p_unchanged(p):
    r = truth_params(p, None)
    assert r.params is p
    assert r.joint_damping == 0.0
    assert r.k_t_true == r.k_t_nominal == (p.motors[0].k_t, p.motors[1].k_t)
    assert np.all(r.k_t_gain == 1.0)
    assert r.seed is None
    # zero tolerances with a seed: the same parameter values, exactly
    z = truth_params(p, 3, NO_TOLERANCES)
    assert z.params == p and z.joint_damping == 0.0 and np.all(z.k_t_gain == 1.0)


def test_one_tolerance_off_keeps_the_others():
    full = truth_params(NOMINAL, 11)
    no_kt = truth_params(NOMINAL, 11, dataclasses.replace(SPEC_TOLERANCES, k_t=0.0))
    assert no_kt.k_t_true == (NOMINAL.motors[0].k_t, NOMINAL.motors[1].k_t)
    assert no_kt.params.pantograph == full.params.pantograph
    assert no_kt.params.drive == full.params.drive


def test_truth_robot_checks_consistency():
    r = truth_params(NOMINAL, 1)
    with pytest.raises(ValueError, match="k_t_true"):
        TruthRobot(r.params, 0.02, (r.k_t_true[0] * 1.01, r.k_t_true[1]), r.k_t_nominal, NOMINAL)
    with pytest.raises(ValueError, match="tolerance"):
        Tolerances(length=-1.0)


def test_drawn_deviations_are_what_the_robot_deviates_by():
    """Each named deviation against the robot built from the seed (absolute in m, relative as
    a fraction), read back from the parameters, not from the draw logic."""
    dev = drawn_deviations(7)
    assert list(dev) == list(DEVIATION_NAMES) and len(set(DEVIATION_NAMES)) == N_DRAWS
    p, t = NOMINAL, truth_params(NOMINAL, 7).params
    absolute = {
        "l1": (t.drive.l1, p.drive.l1), "l3": (t.pantograph.l3, p.pantograph.l3),
        "l10": (t.pantograph.l10, p.pantograph.l10), "r_p2": (t.drive.r_p2, p.drive.r_p2),
        "lcm_E4": (t.pantograph.lcm[3], p.pantograph.lcm[3]),
    }  # fmt: skip
    for name, (true, nom) in absolute.items():
        assert true - nom == pytest.approx(dev[name], abs=1e-15)
    relative = {
        "k_S_C": (t.drive.k_S[2], p.drive.k_S[2]), "T0": (t.drive.T0, p.drive.T0),
        "m_E2": (t.pantograph.m[1], p.pantograph.m[1]),
        "B_m": (t.motors[0].B_m, p.motors[0].B_m), "F_c": (t.motors[0].F_c, p.motors[0].F_c),
        "k_t": (t.motors[0].k_t, p.motors[0].k_t),
        "I_m_rotor": (t.motors[0].J_rotor, p.motors[0].J_rotor),
        "B_m_2": (t.motors[1].B_m, p.motors[1].B_m), "k_t_2": (t.motors[1].k_t, p.motors[1].k_t),
        "I_m_rotor_2": (t.motors[1].J_rotor, p.motors[1].J_rotor),
    }  # fmt: skip
    for name, (true, nom) in relative.items():
        assert true / nom - 1.0 == pytest.approx(dev[name], abs=1e-12)
    bands = deviation_bands()
    assert bands["l3"] == SPEC_TOLERANCES.length and bands["I_m_rest"] == SPEC_TOLERANCES.inertia
    assert all(abs(dev[k]) <= bands[k] for k in dev)


def test_truth_params_is_the_seeds_draws():
    a = truth_params(NOMINAL, 5)
    b = truth_from_draws(NOMINAL, truth_draws(5), seed=5)
    assert a == b


def test_one_deviation_alone():
    """All draws zero: the nominal robot (with the damping); one draw on: only that value."""
    zero = truth_from_draws(NOMINAL, np.zeros(N_DRAWS))
    assert params_to_dict(zero.params) == params_to_dict(NOMINAL)
    assert zero.joint_damping == SPEC_TOLERANCES.joint_damping
    u = np.zeros(N_DRAWS)
    u[DEVIATION_NAMES.index("k_t")] = 1.0
    only = truth_from_draws(NOMINAL, u)
    assert only.k_t_true[0] == pytest.approx(NOMINAL.motors[0].k_t * (1 + SPEC_TOLERANCES.k_t))
    assert only.k_t_true[1] == NOMINAL.motors[1].k_t
    assert only.params.drive == NOMINAL.drive and only.params.pantograph == NOMINAL.pantograph
    with pytest.raises(ValueError, match="draws"):
        truth_from_draws(NOMINAL, np.zeros(N_DRAWS - 1))


def test_no_log_draws_its_sensors_from_the_truth_robots_stream():
    """The truth robot draws ``default_rng(seed)``; a log's sensors must not: the kinematics
    experiment's used ``default_rng([seed, 0])``, which is the same stream (a trailing zero
    word leaves a SeedSequence unchanged), so its potentiometer bows were the robot's first
    length draws."""
    from uhp.model.sensors import SPEC_SENSORS
    from uhp.twin.logs import experiment_sensor_errors
    from uhp.twin.scenarios import EXPERIMENTS

    for seed in (0, 1, 7):
        u = truth_draws(seed)[:2]
        for name in EXPERIMENTS:
            bows = experiment_sensor_errors(name, seed, SPEC_SENSORS).pot_bow
            assert not np.allclose(bows / SPEC_SENSORS.pot_bow_max, u), (name, seed)
