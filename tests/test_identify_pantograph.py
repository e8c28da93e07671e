"""Pantograph inertial identification (uhp.identify.pantograph) on the digital twin.

Independent checks: the regressor against :func:`uhp.model.dynamics.inverse_dynamics`, the base
parameters against derivatives of :mod:`uhp.model.dynamics`' own ``M`` and ``S``, and the fits
against the truth robot's parameters, which the twin knows and the identification does not.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import D1_ZERO, NOMINAL, random_workspace
from uhp.identify import pantograph as ip
from uhp.model import dynamics as dy
from uhp.model import pantograph as pg
from uhp.model.params import Params, dump_params, params_from_dict
from uhp.model.sensors import IDEAL_SENSORS, SPEC_SENSORS
from uhp.model.tolerances import JOINT_DAMPING
from uhp.twin import scenarios
from uhp.twin.logs import simulate_log, true_signals
from uhp.twin.truth import truth_params

# Random states for the identities: poses over the whole workspace, rates and accelerations far
# beyond the experiments' (|Q| up to ~35 N m); float64 rounding of these sums stays near 1e-13.
N_STATES = 2000
RATE_SCALE = 2.0  # rad/s
ACCEL_SCALE = 20.0  # rad/s^2
IDENTITY_TOL = 1e-10  # N m (the brief's bound)

# A base parameter is "well determined" by a log when its standard error is below this share of
# its own value; the others are the higher-order Taylor terms, whose values are at most 6 % of
# their quantity's leading term (their effect at the workspace edge).
WELL_DETERMINED = 0.01
# Spec sensors: well-determined base parameters within 5 % of the truth (the brief's target).
REL_TOL = 0.05
# Higher-order terms: absolute bound of 2 % of the leading term, i.e. M_alpha, M_phi or S at the
# workspace edge known to 2 %; the twin meets it with a factor 2 to spare (worst of seeds 0-9:
# 1.2 %).  A term the log does not excite at all (relative standard error above
# POOR_EXCITATION, flagged in ``excited``) only has to lie within NOT_EXCITED_SIGMAS standard
# errors: its estimate is noise.
LEAD_TOL = 0.02
NOT_EXCITED_SIGMAS = 4.0
# Largest distance [standard errors] of the physical fit's well-determined base parameters
# from the least-squares estimate.
PHYSICAL_PULL_MAX = 4.0


def _states(p: Params, seed: int):
    P, _ = random_workspace(p, N_STATES, seed=seed)
    q = np.stack(pg.plane_angles(p, P), axis=-1)
    rng = np.random.default_rng(seed)
    return q, RATE_SCALE * rng.normal(size=q.shape), ACCEL_SCALE * rng.normal(size=q.shape)


def _with_nominal_bodies(truth: Params, nominal: Params) -> Params:
    """The truth robot's geometry and drive (known, e.g. identified before) with nominal bodies."""
    pan = dataclasses.replace(
        truth.pantograph,
        m=nominal.pantograph.m,
        lcm=nominal.pantograph.lcm,
        I_E=nominal.pantograph.I_E,
    )
    return dataclasses.replace(truth, pantograph=pan)


def _lead(names, values) -> np.ndarray:
    """|X[0]| of each parameter's quantity."""
    lead = {n.split("[")[0]: abs(v) for n, v in zip(names, values, strict=True) if "[0]" in n}
    return np.array([lead[n.split("[")[0]] for n in names])


def _table(res, truth_base) -> str:
    rows = [
        f"{n:>11} est {e: .5e} se {s:.2e} truth {t: .5e} err {(e - t) / abs(t): .2%}"
        for n, e, s, t in zip(res.names, res.base, res.base_se, truth_base, strict=True)
    ]
    return "\n".join(rows)


# ----------------------------------------------------------------------------- regressor form


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO], ids=["nominal", "d1_zero"])
def test_regressor_reproduces_inverse_dynamics(p):
    q, qd, qdd = _states(p, seed=11)
    tau = dy.inverse_dynamics(p, q, qd, qdd)
    Y = ip.regressor(p, q, qd, qdd)
    assert Y.shape == (N_STATES, 2, len(ip.base_map(p).names))
    assert np.max(np.abs(Y @ ip.base_parameters(p) - tau)) < IDENTITY_TOL
    Ys = ip.standard_regressor(p, q, qd, qdd)
    assert Ys.shape == (N_STATES, 2, len(ip.STANDARD_NAMES))
    assert np.max(np.abs(Ys @ ip.standard_parameters(p) - tau)) < IDENTITY_TOL
    # one sample is the case (...) = ()
    one = ip.regressor(p, q[0], qd[0], qdd[0])
    np.testing.assert_allclose(one, Y[0], rtol=0, atol=1e-14)
    # and the compiled equations of motion (the batch estimator's SIMD pass, the kernel the
    # twin integrates) agree with the regressor as well
    fused = dy.inverse_dynamics_and_contact_force(p, q, qd, qdd, np.zeros((len(q), 3)))
    assert np.max(np.abs(Y @ ip.base_parameters(p) - fused.Q)) < IDENTITY_TOL


@pytest.mark.parametrize("seed", [0, 1])
def test_regressor_of_truth_robots(seed):
    """Also for drawn robots, whose d1 = 0 variant is a parallelogram off by tolerances."""
    for p0 in (NOMINAL, D1_ZERO):
        p = truth_params(p0, seed).params
        q, qd, qdd = _states(p, seed=seed)
        tau = dy.inverse_dynamics(p, q, qd, qdd)
        # near-parallelogram: nearly dependent base coordinates (condition ~1e8) cost digits
        tol = IDENTITY_TOL if p0 is NOMINAL else 1e-9
        assert np.max(np.abs(ip.regressor(p, q, qd, qdd) @ ip.base_parameters(p) - tau)) < tol


@pytest.mark.parametrize(("p", "n_base"), [(NOMINAL, 9), (D1_ZERO, 4)], ids=["nominal", "d1_zero"])
def test_base_parameters_are_the_identifiable_combinations(p, n_base):
    """The standard regressor has rank n_base, and the base regressor full column rank."""
    q, qd, qdd = _states(p, seed=5)
    Ys = ip.standard_regressor(p, q, qd, qdd).reshape(-1, len(ip.STANDARD_NAMES))
    # (not column-normalised: a column that vanishes identically, e.g. E4's offset terms of a
    # parallelogram, would be blown up to rounding noise)
    s = np.linalg.svd(Ys, compute_uv=False)
    assert np.sum(s > 1e-9 * s[0]) == n_base
    Y = ip.regressor(p, q, qd, qdd).reshape(-1, n_base)
    sb = np.linalg.svd(Y / np.linalg.norm(Y, axis=0), compute_uv=False)
    assert sb[-1] > 1e-6 * sb[0]
    # the map reproduces the base parameters from the standard ones
    bm = ip.base_map(p)
    assert bm.matrix.shape == (n_base, len(ip.STANDARD_NAMES))
    np.testing.assert_allclose(bm.matrix @ ip.standard_parameters(p), ip.base_parameters(p))


def test_base_parameter_names():
    assert ip.base_map(NOMINAL).names == (
        "M_alpha[0]", "M_phi[0]", "S[0]", "S[2]", "M_alpha[1]", "M_phi[1]",
        "M_alpha[2]", "M_phi[2]", "M_alpha[3]",
    )  # fmt: skip
    assert ip.base_map(D1_ZERO).names == ("M_alpha[0]", "M_phi[0]", "S[0]", "M_alpha[2]")
    # the geometry alone decides: other bodies, same base
    heavier = dataclasses.replace(
        NOMINAL, pantograph=dataclasses.replace(NOMINAL.pantograph, m=(1.0, 1.0, 1.0, 1.0, 1.0))
    )
    assert ip.base_map(heavier).names == ip.base_map(NOMINAL).names
    np.testing.assert_array_equal(ip.base_map(heavier).matrix, ip.base_map(NOMINAL).matrix)


# Finite-difference steps [rad] for the Taylor checks, with the truncation and rounding they leave
# on the scaled coefficients (values ~0.01-1): h = 1e-4 on analytic first derivatives gives
# ~1e-10 for X[2]; X[3] needs a second difference, h = 2e-3 gives ~1e-8.
H2, H3 = 1e-4, 2e-3
TAYLOR_TOL = {0: 1e-12, 1: 1e-12, 2: 1e-9, 3: 1e-7}


@pytest.mark.parametrize("p", [NOMINAL, D1_ZERO], ids=["nominal", "d1_zero"])
def test_base_parameters_are_taylor_coefficients(p):
    """X[k] = X^(k)(0) phi_w^k / k! with X^(k) from uhp.model.dynamics (values, analytic
    derivatives)."""
    bm = ip.base_map(p)
    assert bm.phi_w == pytest.approx(np.arcsin(p.r_Tr_max / p.pantograph.l3), rel=1e-15)

    def terms(phi1):
        t = dy.mass_matrix_terms(p, np.asarray(phi1, float))
        return {"M_alpha": (t.M_alpha, t.dM_alpha), "M_phi": (t.M_phi, t.dM_phi), "S": (t.S, t.dS)}

    z = terms(0.0)
    p2, m2 = terms(H2), terms(-H2)
    p3, m3 = terms(H3), terms(-H3)
    for name, value in zip(bm.names, ip.base_parameters(p), strict=True):
        quantity, k = name.split("[")[0], int(name[-2])
        if k == 0:
            ref = z[quantity][0]
        elif k == 1:
            ref = z[quantity][1] * bm.phi_w
        elif k == 2:
            ref = (p2[quantity][1] - m2[quantity][1]) / (2 * H2) * bm.phi_w**2 / 2
        else:
            d = p3[quantity][1] - 2 * z[quantity][1] + m3[quantity][1]
            ref = d / H3**2 * bm.phi_w**3 / 6
        assert value == pytest.approx(float(ref), abs=TAYLOR_TOL[k]), name


# ----------------------------------------------------------------------------- twin fits


@pytest.fixture(scope="module")
def spec_fits():
    """Seeds 0 and 1: identification log (excitation), validation log (pantograph)."""
    out = {}
    for seed in (0, 1):
        robot = truth_params(NOMINAL, seed)
        p_fit = _with_nominal_bodies(robot.params, NOMINAL)
        sc = scenarios.pantograph_excitation(robot.params, seed=seed)
        log = simulate_log(sc, robot, SPEC_SENSORS, seed=seed)
        out[seed] = (robot, p_fit, log, ip.identify_pantograph(log, p_fit))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_base_parameters_within_5_percent_of_truth(spec_fits, seed):
    robot, _, _, res = spec_fits[seed]
    truth = ip.base_parameters(robot.params)
    msg = _table(res, truth)
    well = res.base_se < WELL_DETERMINED * np.abs(res.base)
    # the four leading terms: values of M_alpha, M_phi, S and the gravity stiffness in phi1
    assert [n for n, w in zip(res.names, well, strict=True) if w] == [
        "M_alpha[0]",
        "M_phi[0]",
        "S[0]",
        "S[2]",
    ], msg
    np.testing.assert_array_less(np.abs(res.base[well] / truth[well] - 1.0), REL_TOL, err_msg=msg)
    lead = _lead(res.names, truth)
    err = np.abs(res.base - truth)
    tiny = ~well & res.excited
    np.testing.assert_array_less(err[tiny], LEAD_TOL * lead[tiny], err_msg=msg)
    noise = ~res.excited
    assert "M_alpha[3]" in [n for n, x in zip(res.names, noise, strict=True) if x], msg
    np.testing.assert_array_less(err[noise], NOT_EXCITED_SIGMAS * res.base_se[noise], err_msg=msg)
    # the physically consistent fit: every base parameter within 5 %, and it follows the data
    # where they are informative (the prior alone, i.e. the nominal bodies, is 7-20 standard
    # errors away there; the fit's compromise with the prior stays within 2.6 for seeds 0-5)
    np.testing.assert_array_less(np.abs(res.physical.base / truth - 1.0), REL_TOL, err_msg=msg)
    pull = np.abs(res.physical.base - res.base) / res.base_se
    np.testing.assert_array_less(pull[well], PHYSICAL_PULL_MAX, err_msg=msg)
    assert res.rms_residual < 0.05  # N m: sensor noise and calibration, 2 % of |Q|


@pytest.mark.parametrize("seed", [0, 1])
def test_force_sensor_gains_identified(spec_fits, seed):
    """The nuisance columns recover the force sensor's gain errors (spec §6: up to 1 %)."""
    _, _, log, res = spec_fits[seed]
    gains = [
        np.polyfit(log[f"true_F_Cn_{a}"], log[f"F_Cn_{a}"], 1)[0] for a in "xy"
    ]  # measured against true force: the drawn gain
    np.testing.assert_allclose(res.force_gain, 1.0 - 1.0 / np.array(gains), rtol=0, atol=1e-3)


def test_joint_damping_identified_against_a_damping_free_twin(spec_fits):
    """The truth robot's joint damping (0.02 N m s/rad) is identified, and a run without it gives
    none: the twin's user force is evaluated at the integration stages, so no sample-and-hold
    lead appears as damping (it added ~0.17 N m s/rad to a sample-and-hold twin)."""
    robot, p_fit, _, res = spec_fits[0]
    free = dataclasses.replace(robot, joint_damping=0.0)
    sc = scenarios.pantograph_excitation(robot.params, seed=0)
    res0 = ip.identify_pantograph(
        simulate_log(sc, free, SPEC_SENSORS, seed=0), p_fit, physical=False
    )
    np.testing.assert_allclose(res.damping - res0.damping, JOINT_DAMPING, rtol=0.1)
    np.testing.assert_allclose(res.damping, JOINT_DAMPING, rtol=0.25)
    assert np.all(np.abs(res0.damping) < 0.005)


# Ideal sensors on the nominal robot: the twin's exact signals give the nominal bodies back at
# every period (the bounds date from the sample-and-hold twin, whose 0.6 % of M at 1 ms and
# 0.15 % at 0.25 ms they had to allow).
@pytest.mark.parametrize(
    ("p", "period", "rel_tol"),
    [(NOMINAL, 1e-3, 0.01), (NOMINAL, 0.25e-3, 0.003), (D1_ZERO, 0.25e-3, 0.003)],
    ids=["nominal-1ms", "nominal-0.25ms", "d1_zero-0.25ms"],
)
def test_ideal_sensors_recover_nominal_tightly(p, period, rel_tol):
    robot = truth_params(p, None)
    sc = scenarios.pantograph_excitation(p, duration=10.0, seed=3, dt=period)
    if period == 1e-3:
        log = simulate_log(sc, robot, IDEAL_SENSORS, seed=3)
    else:  # the twin's true signals at the finer period are what ideal sensors would log
        log = true_signals(p, sc, joint_damping=0.0)[list(ip.REQUIRED_COLUMNS)]
    res = ip.identify_pantograph(log, p)
    truth = ip.base_parameters(p)
    msg = _table(res, truth)
    lead = _lead(res.names, truth)
    leading = np.array([n.endswith("[0]") for n in res.names])
    np.testing.assert_array_less(
        np.abs(res.base[leading] / truth[leading] - 1.0), rel_tol, err_msg=msg
    )
    np.testing.assert_array_less(np.abs(res.base - truth), 3 * rel_tol * lead, err_msg=msg)
    np.testing.assert_array_less(np.abs(res.physical.base / truth - 1.0), rel_tol, err_msg=msg)
    np.testing.assert_allclose(res.force_gain, 0.0, atol=1e-4)


def test_physical_fit_gives_a_valid_parameter_set(spec_fits):
    robot, p_fit, _, res = spec_fits[1]
    p_id = ip.apply_pantograph(p_fit, res)
    assert isinstance(p_id, Params)  # validated on construction
    pan = p_id.pantograph
    assert min(pan.m) >= 0.0
    for a, b, c in pan.I_E:
        assert min(a, b, c) > 0.0 and a + b >= c and b + c >= a and a + c >= b
    np.testing.assert_allclose(ip.base_parameters(p_id), res.physical.base, rtol=1e-12)
    # only the bodies change; the file round-trips
    assert p_id.drive == p_fit.drive and p_id.motors == p_fit.motors
    assert dataclasses.replace(pan, m=p_fit.pantograph.m, lcm=p_fit.pantograph.lcm,
                               I_E=p_fit.pantograph.I_E) == p_fit.pantograph  # fmt: skip
    import tomllib

    assert params_from_dict(tomllib.loads(dump_params(p_id))) == p_id
    # without the physical fit, apply_pantograph makes the same one
    plain = dataclasses.replace(res, physical=None)
    np.testing.assert_allclose(
        ip.base_parameters(ip.apply_pantograph(p_fit, plain)), res.physical.base, rtol=1e-9
    )
    # masses stay within a few tolerances of the truth (the prior holds what the data cannot)
    np.testing.assert_allclose(pan.m, robot.params.pantograph.m, rtol=0.1)


def test_validate_on_the_pantograph_experiment():
    """Ideal sensors: the identified model predicts the paper's experiment as well as the truth,
    and better than the nominal bodies."""
    robot = truth_params(NOMINAL, 0)
    p_fit = _with_nominal_bodies(robot.params, NOMINAL)
    sc = scenarios.pantograph_excitation(robot.params, seed=0)
    res = ip.identify_pantograph(simulate_log(sc, robot, IDEAL_SENSORS, seed=0), p_fit)
    val = simulate_log("pantograph", robot, IDEAL_SENSORS, seed=0)
    p_id = ip.apply_pantograph(p_fit, res)
    e_id = ip.validate_pantograph(val, p_id, damping=res.damping)
    e_nom = ip.validate_pantograph(val, p_fit, damping=res.damping)
    e_true = ip.validate_pantograph(val, robot.params, damping=res.damping)
    assert e_id < 0.5 * e_nom
    assert e_id == pytest.approx(e_true, rel=0.2)


# ----------------------------------------------------------------------------- excitation


def test_pantograph_excitation_stays_in_range():
    robot = truth_params(NOMINAL, 0)
    sc = scenarios.pantograph_excitation(robot.params, seed=0)
    assert sc.name == "pantograph-excitation" and not sc.pantograph_locked
    log = simulate_log(sc, robot, IDEAL_SENSORS, seed=0)
    n = log[[f"true_n_S{s}" for s in "ABCD"]].abs().to_numpy()
    assert n.max() < NOMINAL.drive.n_max
    r_Cn = np.hypot(log["true_P_Cn_x"], log["true_P_Cn_y"]).max()
    assert r_Cn < NOMINAL.workspace.r_Cn
    with pytest.raises(ValueError, match="duration"):
        scenarios.pantograph_excitation(NOMINAL, duration=0.0)


# ----------------------------------------------------------------------------- bad input


@pytest.fixture(scope="module")
def pantograph_log():
    return simulate_log("pantograph", truth_params(NOMINAL, 0), SPEC_SENSORS, seed=0)


def test_missing_force_sensor(pantograph_log):
    log = pantograph_log.drop(columns=["F_Cn_x", "F_Cn_z"])
    with pytest.raises(ip.IdentificationError, match="F_Cn_x, F_Cn_z"):
        ip.identify_pantograph(log, NOMINAL)
    assert issubclass(ip.IdentificationError, ValueError)
    with pytest.raises(ip.IdentificationError, match="DataFrame"):
        ip.identify_pantograph(pantograph_log.to_numpy(), NOMINAL)


def test_too_short(pantograph_log):
    with pytest.raises(ip.IdentificationError, match="fewer than the 5 s"):
        ip.identify_pantograph(pantograph_log.iloc[:5000], NOMINAL)


def test_no_excitation_names_the_parameters():
    log = simulate_log("drive", truth_params(NOMINAL, 0), SPEC_SENSORS, seed=0)
    with pytest.raises(ip.IdentificationError, match=r"does not excite .*M_alpha\[0\].*condition"):
        ip.identify_pantograph(log, NOMINAL)


def test_held_drums_cannot_tell_force_gain_from_gravity(pantograph_log):
    """The paper's experiment: F_Cn is a function of the pose, so the gain columns take S[0]."""
    with pytest.raises(ip.IdentificationError, match=r"S\[0\].*force-sensor gain error"):
        ip.identify_pantograph(pantograph_log, NOMINAL)
    res = ip.identify_pantograph(pantograph_log, NOMINAL, force_gain=False, physical=False)
    assert np.all(np.isnan(res.force_gain))
    assert any("gain errors not fitted" in n for n in res.notes)
    assert any(n.startswith("not excited by this log") for n in res.notes)


# ----------------------------------------------------------------------------- pretension

# Pretension with the gravity prior ("gravity-prior"): on the excitation log alone T0 and the
# gravity terms are confounded, so the latter follow the prior of the nominal bodies
# (gravity_prior: ≈ 2.9 % on S[0]) and T0's error the bodies' error in S, ≈ 0.22 N per 1 % of
# S[0]: its standard error (≈ 0.66 N, nearly all from the prior) is the scale: PRETENSION_SIGMAS
# of it, against the spec's ±10 % (13 N) tolerance.
PRETENSION_SIGMAS = 3.0


@pytest.mark.parametrize("seed", [0, 1])
def test_pretension_with_gravity_prior_recovers_T0(spec_fits, seed):
    """Nominal T0 (130 N) where the truth robot's is drawn within ±10 %: "fixed" takes the
    missing centring force for gravity (S off by ~40 %); "fit" finds the log cannot separate
    them; "gravity-prior" finds T0 and keeps S, and says that the log barely informs S."""
    robot, p_fit, log, _ = spec_fits[seed]
    truth = robot.params
    p_t0 = dataclasses.replace(p_fit, drive=dataclasses.replace(p_fit.drive, T0=NOMINAL.drive.T0))
    assert abs(truth.drive.T0 - NOMINAL.drive.T0) > 5.0  # the seeds are informative
    tb = ip.base_parameters(truth)
    fixed = ip.identify_pantograph(log, p_t0, physical=False)
    assert np.isnan(fixed.pretension)
    i_S = ip.gravity_prior(p_t0)[0]
    assert np.all(np.abs(fixed.base[i_S] / tb[i_S] - 1.0) > 0.2), _table(fixed, tb)
    with pytest.raises(ip.PretensionNotSeparated, match="excite-workspace"):
        ip.identify_pantograph(log, p_t0, pretension="fit", physical=False)
    res = ip.identify_pantograph(log, p_t0, pretension="gravity-prior")
    msg = f"T0 {res.pretension} ± {res.pretension_se} truth {truth.drive.T0}\n" + _table(res, tb)
    assert 0.3 < res.pretension_se < 1.5, msg
    assert abs(res.pretension - truth.drive.T0) < PRETENSION_SIGMAS * res.pretension_se, msg
    np.testing.assert_array_less(np.abs(res.base[i_S] / tb[i_S] - 1.0), REL_TOL, err_msg=msg)
    assert any("barely separate T0 from gravity" in n for n in res.notes), res.notes
    # the inertias are not disturbed by the extra column
    for k in (0, 1):
        assert res.base[k] == pytest.approx(fixed.base[k], rel=2e-3), msg
    p_id = ip.apply_pantograph(p_t0, res)
    assert p_id.drive.T0 == res.pretension
    assert dataclasses.replace(p_id.drive, T0=p_t0.drive.T0) == p_t0.drive
    assert ip.apply_pantograph(p_t0, fixed).drive == p_t0.drive
    with pytest.raises(ValueError, match="pretension"):
        ip.identify_pantograph(log, p_t0, pretension="free")


# A sweep of the whole workspace separates T0 from gravity (their generalised forces agree to
# second order in the pose; the rest is ≈ 3 % of T0's at the edge).  With the truth robot's
# drive and geometry, T0 and the bodies' base parameters free, the data alone give:
#   ideal sensors: T0 to < 0.01 N, S to 0.02 % (the model is the twin's: the check of the
#   separation itself; the span form of F_Tr instead of the gradient form would bias T0 by ≈ 1 N)
#   spec sensors: T0 within 0.5 N, S within 2 % (seeds 0, 1; standard error of S[0] ≈ 1.4 %).
SWEEP_IDEAL_T0_TOL = 0.05  # N
SWEEP_IDEAL_REL_TOL = 1e-3
SWEEP_SPEC_T0_TOL = 1.0  # N
SWEEP_SPEC_REL_TOL = 0.03


@pytest.fixture(scope="module")
def sweep_logs():
    out = {}
    for seed in (0, 1):
        robot = truth_params(NOMINAL, seed)
        sc = scenarios.workspace_excitation(robot.params, seed=seed)
        out[seed] = (
            robot,
            {
                name: simulate_log(sc, robot, cfg, seed=seed)
                for name, cfg in (("ideal", IDEAL_SENSORS), ("spec", SPEC_SENSORS))
            },
        )
    return out


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("sensors", ["ideal", "spec"])
def test_workspace_sweep_separates_pretension_from_gravity(sweep_logs, seed, sensors):
    robot, logs = sweep_logs[seed]
    truth = robot.params
    p_fit = _with_nominal_bodies(truth, NOMINAL)
    p_fit = dataclasses.replace(p_fit, drive=dataclasses.replace(p_fit.drive, T0=NOMINAL.drive.T0))
    res = ip.identify_pantograph(
        logs[sensors], p_fit, pretension="fit", force_gain=False, physical=False
    )
    tb = ip.base_parameters(truth)
    msg = f"T0 {res.pretension} ± {res.pretension_se} truth {truth.drive.T0}\n" + _table(res, tb)
    t0_tol, rel = (
        (SWEEP_IDEAL_T0_TOL, SWEEP_IDEAL_REL_TOL)
        if sensors == "ideal"
        else (SWEEP_SPEC_T0_TOL, SWEEP_SPEC_REL_TOL)
    )
    assert abs(res.pretension - truth.drive.T0) < t0_tol, msg
    for name in ("M_alpha[0]", "M_phi[0]", "S[0]", "S[2]"):
        i = res.names.index(name)
        assert abs(res.base[i] / tb[i] - 1.0) < rel, f"{name}\n{msg}"
    assert any("separated from gravity" in n for n in res.notes)


@pytest.mark.slow
def test_spring_split_recovered_from_the_sweep(sweep_logs):
    """Each drum's spring sum kept, its split made even: the fit finds the truth's split."""
    robot, logs = sweep_logs[0]
    truth = robot.params
    k = np.asarray(truth.drive.k_S)
    even = ((k[0] + k[2]) / 2, (k[1] + k[3]) / 2, (k[0] + k[2]) / 2, (k[1] + k[3]) / 2)
    p_fit = _with_nominal_bodies(truth, NOMINAL)
    p_fit = dataclasses.replace(p_fit, drive=dataclasses.replace(p_fit.drive, k_S=even))
    res = ip.identify_pantograph(
        logs["ideal"], p_fit, pretension="fit", springs=True, force_gain=False, physical=False
    )
    want = np.array([(k[0] - k[2]) / 2, (k[1] - k[3]) / 2])
    assert np.all(np.abs(want) > 5.0)  # the seed's split is informative (N/m)
    np.testing.assert_allclose(res.spring_split, want, atol=0.5)
    p_id = ip.apply_pantograph(p_fit, res)
    np.testing.assert_allclose(p_id.drive.k_S, k, atol=0.5)
    assert abs(res.pretension - truth.drive.T0) < SWEEP_IDEAL_T0_TOL


def test_workspace_excitation_stays_in_the_workspace():
    """The sweep reaches the workspace's edge (it must, to separate T0) without leaving it."""
    for seed in (0, 1, 2):
        robot = truth_params(NOMINAL, seed)
        sc = scenarios.workspace_excitation(robot.params, seed=seed)
        tru = true_signals(robot.params, sc, robot.joint_damping)
        r = np.hypot(tru["P_Tr_x"], tru["P_Tr_y"]).to_numpy()
        assert 0.9 * NOMINAL.r_Tr_max < r.max() < NOMINAL.r_Tr_max, r.max()
        n = tru[["n_SA", "n_SB", "n_SC", "n_SD"]].to_numpy()
        assert np.abs(n).max() < NOMINAL.drive.n_max
    with pytest.raises(ValueError, match="duration"):
        scenarios.workspace_excitation(NOMINAL, duration=0.0)
