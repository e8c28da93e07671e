"""Motor and drive identification with the Pantograph locked (Eq 19): the twin's truth robots
are recovered, what is not identifiable is not, and bad logs are refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from conftest import NOMINAL
from uhp.identify import motor as im
from uhp.model.params import Params, params_from_dict, params_to_dict
from uhp.model.sensors import IDEAL_SENSORS, SPEC_SENSORS
from uhp.twin import scenarios
from uhp.twin.logs import simulate_log
from uhp.twin.truth import truth_params

SEEDS = (0, 1, 2)
#: I_m, B_m, F_c against the truth robot's.  The spring-sum assumption alone
#: makes up to 2 % (spec §6: k_S ±2 %); the products g·I_m, g·B_m, g·F_c were within 0.6 % of
#: the truth on 8 truth seeds.
PHYSICAL_RTOL = 0.05
#: The products against the truth's, free of the spring-sum assumption: measured ≤ 0.6 %.
PRODUCT_RTOL = 0.01
#: c_f is seen only at slow reversals, over one or two encoder counts (module docstring); on 16
#: truth seeds (32 drums) with the spec's sensors it fell within 44-60 s/rad (truth 50).
C_F_RTOL = 0.30
#: The drum radius from the potentiometer slope: its tolerance is ±0.5 % (spec §6); measured to
#: 4e-4 (the bow does not average out in the sweep's skewed angle distribution).
R_P1_RTOL = 1e-3


def _truth_products(robot, j: int) -> np.ndarray:
    """(gI, gB, gF, gK) of drum j on the truth robot: g = k_t_nominal / k_t_true."""
    mo, d = robot.params.motors[j], robot.params.drive
    k = d.k_S
    K = d.r_p1**2 * (k[j] + k[j + 2])
    return robot.k_t_gain[j] * np.array([mo.I_m, mo.B_m, mo.F_c, K])


@pytest.fixture(scope="module")
def excitation():
    return scenarios.motor_excitation(NOMINAL)


@pytest.fixture(scope="module")
def spec_logs(excitation):
    """Excitation logs of the truth robots of SEEDS with the spec's sensors, and their fits."""
    out = {}
    for seed in SEEDS:
        robot = truth_params(NOMINAL, seed)
        log = simulate_log(excitation, robot, SPEC_SENSORS, seed=seed)
        out[seed] = (robot, log, im.identify_motor(log, NOMINAL))
    return out


@pytest.fixture(scope="module")
def drive_logs():
    out = {}
    for seed in SEEDS[:2]:
        robot = truth_params(NOMINAL, seed)
        log = simulate_log("drive", robot, SPEC_SENSORS, seed=seed)
        out[seed] = (robot, log, im.identify_motor(log, NOMINAL))
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_excitation_recovers_the_truth_robot(spec_logs, seed):
    """Spec sensors, truth seeds 0-2: I_m, B_m, F_c within 5 %, c_f within 30 %, the products
    within 1 %, the drum radius within 0.1 %; I_m is fitted."""
    robot, _, ident = spec_logs[seed]
    for j, m in enumerate(ident.motors):
        mo = robot.params.motors[j]
        assert m.inertia_fitted
        for name in ("I_m", "B_m", "F_c"):
            assert getattr(m, name) == pytest.approx(getattr(mo, name), rel=PHYSICAL_RTOL), name
        assert m.c_f == pytest.approx(mo.c_f, rel=C_F_RTOL)
        assert np.asarray(m.products) == pytest.approx(_truth_products(robot, j), rel=PRODUCT_RTOL)
        assert m.r_p1 == pytest.approx(robot.params.drive.r_p1, rel=R_P1_RTOL)
        # the torque gain is off by the spring sum's error only (the identifiability analysis)
        k = robot.params.drive.k_S
        sum_error = (NOMINAL.drive.k_S[j] + NOMINAL.drive.k_S[j + 2]) / (k[j] + k[j + 2])
        assert m.torque_gain / robot.k_t_gain[j] == pytest.approx(1.0 / sum_error, rel=PRODUCT_RTOL)
        # the residual is the current noise (σ 6.4 mN·m, halved in variance by the hold average)
        assert 4e-3 < m.rms_residual < 6e-3


def test_standard_errors_are_consistent_with_the_errors(spec_logs):
    """The products' errors against the truth stay within 4 standard errors (they are free of
    the spring-sum assumption, which the standard errors leave out)."""
    for robot, _, ident in spec_logs.values():
        for j, m in enumerate(ident.motors):
            err = np.asarray(m.products) - _truth_products(robot, j)
            assert np.all(np.abs(err[:3]) < 4.0 * np.asarray(m.products_se[:3]))


def test_drive_experiment_gives_friction_but_not_inertia(drive_logs):
    """The drive experiment's sinusoid has q̈ = -ω² q: I_m is held at the prior (and a forced
    fit of it is nonsense), B_m and F_c are still within 5 %."""
    for robot, _, ident in drive_logs.values():
        for mo, m in zip(robot.params.motors, ident.motors, strict=True):
            assert not m.inertia_fitted and m.I_m == NOMINAL.motors[0].I_m and np.isnan(m.I_m_se)
            assert m.B_m == pytest.approx(mo.B_m, rel=PHYSICAL_RTOL)
            assert m.F_c == pytest.approx(mo.F_c, rel=PHYSICAL_RTOL)
        assert any("I_m is not identifiable" in n for n in ident.notes)
    robot, log, _ = drive_logs[0]
    forced = im.identify_motor(log, NOMINAL, inertia="fit")
    assert all(
        abs(m.I_m / mo.I_m - 1.0) > 0.2
        for m, mo in zip(forced.motors, robot.params.motors, strict=True)
    )


def test_ideal_sensors_nominal_robot_recovers_nominal_tightly(excitation):
    """Nominal truth, ideal sensors: what is left is the differentiator and the kinks at the
    reversals.  Measured: I_m, B_m, F_c within 0.03 %, c_f within 0.6 %, residual 0.08 mN·m."""
    log = simulate_log(excitation, truth_params(NOMINAL, None), IDEAL_SENSORS)
    ident = im.identify_motor(log, NOMINAL)
    mo = NOMINAL.motors[0]
    for m in ident.motors:
        for name in ("I_m", "B_m", "F_c"):
            assert getattr(m, name) == pytest.approx(getattr(mo, name), rel=1e-3), name
        assert m.c_f == pytest.approx(mo.c_f, rel=0.02)
        assert m.torque_gain == pytest.approx(1.0, rel=1e-4)
        assert m.r_p1 == pytest.approx(NOMINAL.drive.r_p1, rel=1e-9)
        assert m.rms_residual < 5e-4


def test_pretension_and_spring_split_do_not_enter(excitation):
    """T0 and the upper/lower split of each spring sum leave the fit unchanged (to rounding),
    while the spring sum does change the identified gain·sum.  (While every cable is taut: with
    half the pretension the excitation's ±22 mm would slacken cables, 65 N - 4000 N/m x 22 mm
    < 0, and the twin's cables cannot push, so the variant raises T0 by half instead.)"""
    base = truth_params(NOMINAL, 0)
    d = base.params.drive
    k = d.k_S
    variants = {
        "T0": dataclasses.replace(d, T0=1.5 * d.T0),
        "split": dataclasses.replace(d, k_S=(k[2], k[3], k[0], k[1])),
        "sum": dataclasses.replace(d, k_S=(1.01 * k[0], k[1], k[2], k[3])),
    }
    sc = scenarios.motor_excitation(NOMINAL, duration=10.0)

    def fit(drv):
        robot = dataclasses.replace(base, params=dataclasses.replace(base.params, drive=drv))
        log = simulate_log(sc, robot, SPEC_SENSORS, seed=0)
        return np.array([m.products + (m.c_f,) for m in im.identify_motor(log, NOMINAL).motors])

    ref = fit(d)
    assert fit(variants["T0"]) == pytest.approx(ref, rel=1e-8)
    assert fit(variants["split"]) == pytest.approx(ref, rel=1e-8)
    changed = fit(variants["sum"])
    assert changed[0, 3] / ref[0, 3] - 1.0 == pytest.approx(0.01 * k[0] / (k[0] + k[2]), rel=0.05)


def test_motor_excitation_stays_in_its_limits(spec_logs, excitation):
    """Springs inside ±25 mm, the drum torque below the continuous 2.4 N·m (the PD saturates at
    4 N·m), Pantograph locked, references ramped in without steps, reversals slow and fast."""
    assert excitation.pantograph_locked and excitation.name == "excitation"
    assert np.all(excitation.q_m_ref[0] == 0.0) and np.all(excitation.q_m_dot_ref[0] == 0.0)
    # no step in the reference velocity: at most the sweep's 47 rad/s² (a step of 0.1 rad/s
    # would be 100 rad/s²)
    assert np.max(np.abs(np.diff(excitation.q_m_dot_ref, axis=0))) / scenarios.DT < 60.0
    for _, log, ident in spec_logs.values():
        assert np.max(np.abs(log[["true_n_SA", "true_n_SB"]].to_numpy())) < 0.025
        assert np.max(np.abs(log[["true_tau_m1", "true_tau_m2"]].to_numpy())) < 2.4
        assert (log[["true_P_Tr_x", "true_P_Tr_y", "true_P_Tr_z"]] == 0.0).all(axis=None)
        for m in ident.motors:
            assert m.n_reversals >= 30 and m.n_windows >= 12
            assert m.n_rows > 0.75 * len(log)


def test_apply_motor_gives_a_valid_parameter_set(spec_logs):
    """Valid (it survives a dict round trip), each drum's own motor: its ``I_m, B_m, F_c``
    within 1 % and its ``k_t`` within 0.2 % of the truth once the drum's spring-sum error
    (assumed nominal, not identifiable here) is taken out; the drive's radius updated."""
    robot, _, ident = spec_logs[0]
    p = im.apply_motor(NOMINAL, ident)
    assert isinstance(p, Params) and params_from_dict(params_to_dict(p)) == p
    for j, (mo, tm, est) in enumerate(
        zip(p.motors, robot.params.motors, ident.motors, strict=True)
    ):
        assert mo.I_m >= mo.N_gear**2 * mo.J_rotor
        # each drum's k_t is off by its spring sum's error (assumed nominal), the rest within 1 %
        k, kn = robot.params.drive.k_S, NOMINAL.drive.k_S
        sum_ratio = (kn[j] + kn[j + 2]) / (k[j] + k[j + 2])  # assumed over true
        assert mo.k_t == pytest.approx(tm.k_t * sum_ratio, rel=2e-3), j
        for name in ("I_m", "B_m", "F_c"):  # as k_t: true products over the assumed sum
            assert getattr(mo, name) == pytest.approx(getattr(tm, name) * sum_ratio, rel=0.01)
        assert mo.c_f == est.c_f
    assert p.motors[0] != p.motors[1]
    assert p.drive.r_p1 == pytest.approx(robot.params.drive.r_p1, rel=R_P1_RTOL)
    assert p.drive.k_S == NOMINAL.drive.k_S  # the spring sums are assumed, not identified
    assert p.drive.T0 == NOMINAL.drive.T0 and p.pantograph == NOMINAL.pantograph
    kept = im.apply_motor(NOMINAL, ident, drive=False)
    assert kept.drive == NOMINAL.drive


def test_apply_motor_refuses_unphysical_values(spec_logs):
    ident = spec_logs[0][2]
    bad = tuple(
        m._replace(products=(m.products[0], -m.products[1], *m.products[2:])) for m in ident.motors
    )
    with pytest.raises(im.IdentificationError, match="not physical"):
        im.apply_motor(NOMINAL, dataclasses.replace(ident, motors=bad))


def test_validate_motor_on_another_log_matches_the_fit(spec_logs, excitation):
    """The same robot, another noise draw (and the drive experiment): the prediction error is
    the fit's residual within 10 %; the nominal set predicts several times worse."""
    robot, _, ident = spec_logs[0]
    p = im.apply_motor(NOMINAL, ident)
    fit_rms = np.mean([m.rms_residual for m in ident.motors])
    other = simulate_log(excitation, robot, SPEC_SENSORS, seed=101)
    rms = im.validate_motor(other, p, k_t_reported=ident.k_t_reported)
    assert rms == pytest.approx(fit_rms, rel=0.1)
    drive_log = simulate_log("drive", robot, SPEC_SENSORS, seed=5)
    rms_drive = im.validate_motor(drive_log, p, k_t_reported=ident.k_t_reported)
    assert rms_drive == pytest.approx(fit_rms, rel=0.1)
    assert im.validate_motor(other, NOMINAL) > 3.0 * fit_rms


def _with_k_t(p: Params, scale: float) -> Params:
    motors = tuple(dataclasses.replace(m, k_t=scale * m.k_t) for m in p.motors)
    return dataclasses.replace(p, motors=motors)


def test_validate_motor_uses_the_torque_constant_of_the_set_it_is_given(spec_logs, excitation):
    """The drive reports ``tau_m`` with ``k_t_reported``, the drum torque is ``tau_m k_t /
    k_t_reported``: by default the set's own ``k_t`` is the reporting one (gain 1), so a set
    whose ``k_t`` alone differs predicts the same; with the reporting constant given, a ``k_t``
    ``s`` times the identified one predicts ``1/s`` of the torque.  The twin's drive reports
    with the nominal constant, so the truth robot's own set predicts to the noise floor only
    when told so, and with gain 1 shows its ``k_t`` error (2.8 % on truth seed 0)."""
    robot, _, ident = spec_logs[0]
    p = im.apply_motor(NOMINAL, ident)
    k_rep = ident.k_t_reported
    other = simulate_log(excitation, robot, SPEC_SENSORS, seed=101)
    fit_rms = np.mean([m.rms_residual for m in ident.motors])
    floor = im.validate_motor(other, p, k_t_reported=k_rep)
    assert floor == pytest.approx(fit_rms, rel=0.1)
    for q in (p, _with_k_t(p, 1.1), NOMINAL, _with_k_t(NOMINAL, 0.9)):
        k_own = tuple(m.k_t for m in q.motors)
        assert im.validate_motor(other, q) == im.validate_motor(other, q, k_t_reported=k_own)
    assert im.validate_motor(other, _with_k_t(NOMINAL, 0.9)) == pytest.approx(
        im.validate_motor(other, NOMINAL), rel=1e-12
    )
    # Only the ratio enters: scaling both constants changes nothing but rounding.
    scaled = im.validate_motor(other, _with_k_t(p, 1.1), k_t_reported=1.1 * np.asarray(k_rep))
    assert scaled == pytest.approx(floor, rel=1e-12)
    # A k_t s times too large predicts (1 - 1/s) of the torque too little; that error is
    # nearly uncorrelated with the noise floor (measured within 2 % of the quadrature sum).
    tau_rms = float(np.sqrt(np.mean(other[["tau_m1", "tau_m2"]].to_numpy() ** 2)))
    for s in (0.9, 1.05, 1.1):
        rms = im.validate_motor(other, _with_k_t(p, s), k_t_reported=k_rep)
        assert rms == pytest.approx(np.hypot(floor, (1.0 - 1.0 / s) * tau_rms), rel=0.05), s
    assert np.all(np.abs(robot.k_t_gain - 1.0) > 0.02)  # the premise of the next two checks
    truth_rms = im.validate_motor(other, robot.params, k_t_reported=robot.k_t_nominal)
    assert truth_rms == pytest.approx(fit_rms, rel=0.1)
    assert im.validate_motor(other, robot.params) > 2.0 * fit_rms


def test_notes_say_what_is_not_identifiable(spec_logs):
    ident = spec_logs[0][2]
    text = " ".join(ident.notes)
    for phrase in ("T0", "spring sums", "upper/lower split", "|e| <= 2 %", "r_p1", "c_f"):
        assert phrase in text
    table = ident.table()
    assert list(table.index) == [1, 2] and "gain_spring_sum" in table.columns


# ---------------------------------------------------------------------------------------------
# bad input


def _still_scenario(duration: float) -> scenarios.Scenario:
    sc = scenarios.motor_excitation(NOMINAL, duration=duration)
    return dataclasses.replace(
        sc, name="still", q_m_ref=0.0 * sc.q_m_ref, q_m_dot_ref=0.0 * sc.q_m_dot_ref
    )


def _one_way_scenario(duration: float, speed: float) -> scenarios.Scenario:
    """Both drums at constant speed through the logged part (the reversal is in the pre-roll)."""
    sc = scenarios.motor_excitation(NOMINAL, duration=duration)
    t = sc.t
    r, rd = scenarios.ramp(t, scenarios.PREROLL)
    q = speed * (t - 0.5 * duration)
    q_ref = np.stack([r * q, r * q], -1)
    qd_ref = np.stack([rd * q + r * speed] * 2, -1)
    return dataclasses.replace(sc, name="one-way", q_m_ref=q_ref, q_m_dot_ref=qd_ref)


def test_missing_columns_are_named(spec_logs):
    log = spec_logs[0][1].drop(columns=["tau_m2", "n_SA"])
    with pytest.raises(im.IdentificationError, match="tau_m2") as info:
        im.identify_motor(log, NOMINAL)
    assert "n_SA" in str(info.value)
    with pytest.raises(im.IdentificationError, match="DataFrame"):
        im.identify_motor(log.to_numpy(), NOMINAL)


def test_too_short_log_is_refused(spec_logs):
    log = spec_logs[0][1]
    short = log[log["t"] < 0.5 * im.MIN_DURATION]
    with pytest.raises(im.IdentificationError, match="too short"):
        im.identify_motor(short, NOMINAL)


def test_log_without_excitation_is_refused():
    robot = truth_params(NOMINAL, 0)
    still = simulate_log(_still_scenario(6.0), robot, SPEC_SENSORS)
    with pytest.raises(im.IdentificationError, match=r"no excitation.*peak speed"):
        im.identify_motor(still, NOMINAL)
    one_way = simulate_log(_one_way_scenario(6.0, 0.6), robot, SPEC_SENSORS)
    assert one_way["true_q_m1_dot"].min() > 0.5  # moving, but never reversing
    with pytest.raises(im.IdentificationError, match=r"no excitation.*reversal"):
        im.identify_motor(one_way, NOMINAL)


def test_log_with_a_free_pantograph_is_refused():
    """The kinematics experiment moves the drums with the Pantograph free: n_SA is not
    r_p1 q_m1, by millimetres."""
    log = simulate_log("kinematics", truth_params(NOMINAL, 0), SPEC_SENSORS, duration=6.0)
    with pytest.raises(im.IdentificationError, match="not locked"):
        im.identify_motor(log, NOMINAL)


def test_fit_failure_is_reported(spec_logs):
    """A torque of the wrong sign (the spring torque falls as the springs stretch)."""
    log = spec_logs[0][1].copy()
    log["tau_m1"] = -log["tau_m1"]
    with pytest.raises(im.IdentificationError, match="drum 1: the fit failed"):
        im.identify_motor(log, NOMINAL)


def test_gaps_and_non_finite_rows_are_left_out(spec_logs):
    """NaN rows split the log into runs; the fit uses the rest and barely moves."""
    _, log, ident = spec_logs[0]
    holed = log.copy()
    holed.loc[5000:5100, "tau_m1"] = np.nan
    holed.loc[12000:12010, "q_m2"] = np.nan
    again = im.identify_motor(holed, NOMINAL)
    for a, b in zip(again.motors, ident.motors, strict=True):
        assert a.n_rows < b.n_rows
        assert np.asarray(a.products) == pytest.approx(np.asarray(b.products), rel=2e-3)
    assert isinstance(holed, pd.DataFrame)
