"""MuJoCo cross-check of the Pantograph model (:mod:`uhp.export.mjcf` against
:mod:`uhp.model.dynamics`, :mod:`uhp.model.pantograph` and :mod:`uhp.model.drive`).

MuJoCo is an independent multibody engine: it sees only the bodies, hinges and loop closure that
:mod:`uhp.export.mjcf` writes from the parameter set, never uhp's Lagrangian in ``q = (alpha,
phi1)``. Its joint-space quantities are reduced to ``q`` with MuJoCo's own loop-closure Jacobian
``J_c`` (3×5, the ``connect`` at ``P_H``): hinge rates ``v = T q̇`` with
``T = [I; -J_dep⁻¹ J_ind]``, so ``M_q = Tᵀ M T`` and ``C q̇ + G = Tᵀ (qfrc_bias + M Ṫ q̇)``
(``Ṫ q̇`` from ``J̇_c v`` by ``mj_jacDot``).

The measured figures are printed: ``python -m pytest tests/test_mujoco.py -q -s``; they are
recorded in ``docs/model.md`` ("MuJoCo cross-check").
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip(
    "mujoco",
    reason="the MuJoCo cross-check needs mujoco>=4.0.1 (pip install '.[test]' or 'uhp[mujoco]')",
)

from scipy.integrate import solve_ivp  # noqa: E402

from conftest import D1_ZERO, NOMINAL, on_sphere, random_workspace  # noqa: E402
from uhp.export import mjcf  # noqa: E402
from uhp.model import drive  # noqa: E402
from uhp.model import dynamics as dy  # noqa: E402
from uhp.model import pantograph as pg  # noqa: E402
from uhp.model.params import Params  # noqa: E402

PARAMS = {"nominal": NOMINAL, "d1_zero": D1_ZERO}

# Tolerances.  MuJoCo and uhp compute the same exact quantities by unrelated routes (composite
# rigid bodies and recursive Newton-Euler on five hinges, against uhp's closed forms in q), so
# agreement is to rounding: measured ≤ 1e-15 relative.  1e-12 leaves three decades for rounding
# on other poses and still catches any modelling difference: the smallest body term that enters
# M (E4's axial inertia 4.5e-5 kg m² against M ≈ 0.4 kg m²) is 1e-4 of it.
RTOL_DYNAMICS = 1e-12
# Positions from the two kinematics (MuJoCo's chain of body frames, uhp's plane-π formulas):
# a few ulps of 1 m.
ATOL_POSITION = 1e-14  # m
# Free motion, the acceptance bounds: P_Cn within 0.1 mm, loop residual at P_H below 10 µm.
ACCEPT_P_CN = 1e-4  # m
ACCEPT_LOOP = 1e-5  # m
# What the settings actually deliver, so a regression shows long before the acceptance bounds:
# RK4 at 0.1 ms is fourth order (measured 3.4e-10 m at 0.2 ms, 8e-11 m at 0.1 ms, where the
# loop residual's own effect dominates); spec §3 quotes a residual of ~1e-10 m for these
# solref/solimp.  Each bound is ten times the largest measured figure.
P_CN_TOL = 1e-9  # m
LOOP_TOL = 3e-9  # m
# Tendons: MuJoCo's helix against its closed form built from uhp's tangent geometry (derived in
# docs/model.md): both exact, measured 2e-16 m and 1.4e-15.
HELIX_ATOL = 1e-12  # m, and dimensionless for the Jacobians

DURATION = 1.0  # s, free-motion horizon
IVP_RTOL = 1e-10  # uhp's forward dynamics integrated with solve_ivp at rtol 1e-10
IVP_ATOL = 1e-12  # rad, rad/s: far below the 1e-9 m target at lever arms <= 1 m


def _report(what: str, value: float, unit: str = "") -> None:
    print(f"[mujoco] {what}: {value:.3g} {unit}".rstrip())


# --------------------------------------------------------------------------------------------
# helpers


def _dofs(model) -> np.ndarray:
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in mjcf.JOINT_NAMES]
    return np.asarray(model.jnt_dofadr[ids])


def _reduction(model, data) -> tuple[np.ndarray, np.ndarray]:
    """``T`` (nv×2, ``v = T q̇``) and ``Ṫ q̇`` (nv) from MuJoCo's loop-closure Jacobian."""
    nv = model.nv
    b1, b2 = int(model.eq_obj1id[0]), int(model.eq_obj2id[0])
    x = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ model.eq_data[0, 0:3]
    J1, J2, Jd1, Jd2 = (np.zeros((3, nv)) for _ in range(4))
    mujoco.mj_jac(model, data, J1, None, x, b1)
    mujoco.mj_jac(model, data, J2, None, x, b2)
    mujoco.mj_jacDot(model, data, Jd1, None, x, b1)
    mujoco.mj_jacDot(model, data, Jd2, None, x, b2)
    Jc, Jc_dot_v = J1 - J2, (Jd1 - Jd2) @ data.qvel
    d = _dofs(model)
    ind, dep = d[:2], d[2:]
    T = np.zeros((nv, 2))
    T[ind] = np.eye(2)
    T[dep] = -np.linalg.solve(Jc[:, dep], Jc[:, ind])
    T_dot_q_dot = np.zeros(nv)
    T_dot_q_dot[dep] = -np.linalg.solve(Jc[:, dep], Jc_dot_v)
    return T, T_dot_q_dot


def _full_mass(model, data) -> np.ndarray:
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


def _workspace_q(p: Params, n: int, seed: int) -> np.ndarray:
    """``n`` poses over the workspace disc plus the rest pose and four edge poses, as ``q``."""
    P, _ = random_workspace(p, n, seed=seed)
    th = np.linspace(0.0, 2.0 * np.pi, 4, endpoint=False) + 0.3
    edge = on_sphere(p, p.r_Tr_max * np.stack([np.cos(th), np.sin(th)], axis=-1))
    P = np.concatenate([np.zeros((1, 3)), edge, P])
    return np.stack(pg.plane_angles(p, P), axis=-1)


@pytest.fixture(scope="module", params=list(PARAMS))
def robot(request):
    p = PARAMS[request.param]
    model, data = mjcf.load_model(p, tendons=False)
    return request.param, p, model, data


# --------------------------------------------------------------------------------------------
# the model itself


def test_model_structure(robot):
    _, p, model, data = robot
    pp = p.pantograph
    assert (model.nq, model.nv, model.nu) == (5, 5, 0)
    assert [model.joint(i).name for i in range(model.njnt)] == list(mjcf.JOINT_NAMES)
    assert all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)  # no ball: no spurious spin
    assert list(model.jnt_qposadr) == list(range(5)) and not np.any(model.qpos0)
    assert model.neq == 1 and model.eq_type[0] == mujoco.mjtEq.mjEQ_CONNECT
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -pp.g])
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    np.testing.assert_allclose(model.eq_solref[0], [mjcf.SOLREF_STEPS * 1e-4, 1.0])
    np.testing.assert_allclose(mujoco.mj_getTotalmass(model), sum(pp.m), rtol=1e-15)
    # 5 hinges - 3 independent rows of the connect = 2 DoF, everywhere in the workspace.
    for q in _workspace_q(p, 5, seed=1):
        mjcf.set_state(model, data, p, q)
        T, _ = _reduction(model, data)
        assert np.linalg.matrix_rank(T) == 2
    # qpos0 is the rest pose: P_Tr at the origin, the handle above P_E, the loop closed.
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    site = {model.site(i).name: data.site_xpos[i] for i in range(model.nsite)}
    np.testing.assert_allclose(site["P_Tr"], 0.0, atol=ATOL_POSITION)
    np.testing.assert_allclose(site["P_E"], [0.0, 0.0, pp.l3], atol=ATOL_POSITION)
    np.testing.assert_allclose(site["P_Cn"], [0.0, 0.0, pp.l3 + p.L_C], atol=ATOL_POSITION)
    assert np.linalg.norm(mjcf.loop_residual(model, data)) <= ATOL_POSITION


def test_state_maps_match_uhp_kinematics(robot):
    """``set_state`` closes the loop (uhp's four-bar solution in MuJoCo's kinematics) and puts
    ``P_Tr``, ``P_G``, ``P_H``, ``P_Cn`` where :mod:`uhp.model.pantograph` puts them."""
    name, p, model, data = robot
    rng = np.random.default_rng(2)
    worst_pos, worst_T = 0.0, 0.0
    for q in _workspace_q(p, 30, seed=2):
        q_dot = rng.uniform(-2.0, 2.0, 2)
        mjcf.set_state(model, data, p, q, q_dot)
        P_Tr = pg.P_Tr_from_angles(p, q[0], q[1])
        kin = pg.pantograph_kinematics(p, P_Tr)
        site = {model.site(i).name: data.site_xpos[i] for i in range(model.nsite)}
        errs = [
            np.linalg.norm(mjcf.loop_residual(model, data)),
            np.linalg.norm(site["P_Tr"] - P_Tr),
            np.linalg.norm(site["P_G"] - kin.P_G),
            np.linalg.norm(site["P_H"] - kin.P_H),
            np.linalg.norm(site["P_Cn"] - kin.P_Cn),
        ]
        worst_pos = max(worst_pos, *errs)
        q_back, q_dot_back = mjcf.get_state(model, data)
        np.testing.assert_array_equal(q_back, q)
        np.testing.assert_array_equal(q_dot_back, q_dot)
        # uhp's four-bar rates against MuJoCo's loop-closure Jacobian
        T, _ = _reduction(model, data)
        T_uhp = np.stack([mjcf.joint_velocities(p, q, e) for e in np.eye(2)], axis=-1)
        worst_T = max(worst_T, float(np.max(np.abs(T - T_uhp))))
    _report(f"{name}: uhp vs MuJoCo kinematics, largest position difference", worst_pos, "m")
    _report(f"{name}: four-bar rate map vs MuJoCo's J_c null space", worst_T)
    assert worst_pos <= ATOL_POSITION
    assert worst_T <= RTOL_DYNAMICS


# --------------------------------------------------------------------------------------------
# (i) mass matrix, (ii) gravity and bias


def test_mass_matrix(robot):
    name, p, model, data = robot
    worst = 0.0
    for q in _workspace_q(p, 40, seed=3):
        mjcf.set_state(model, data, p, q)
        T, _ = _reduction(model, data)
        M_mj = T.T @ _full_mass(model, data) @ T
        M_uhp = dy.mass_matrix(p, q)
        worst = max(worst, float(np.max(np.abs(M_mj - M_uhp)) / np.max(np.abs(M_uhp))))
    _report(f"{name}: mass matrix, largest relative difference", worst)
    assert worst <= RTOL_DYNAMICS


def test_gravity(robot):
    name, p, model, data = robot
    worst = 0.0
    scale = p.pantograph.g * dy.mass_matrix_terms(p, 0.0).S  # N m: g Σ m_i w_i at rest
    for q in _workspace_q(p, 40, seed=4):
        mjcf.set_state(model, data, p, q)
        T, _ = _reduction(model, data)
        worst = max(worst, float(np.max(np.abs(T.T @ data.qfrc_bias - dy.gravity(p, q)))))
    _report(f"{name}: gravity G(q), largest difference", worst, "N m")
    assert worst <= RTOL_DYNAMICS * scale


def test_bias_forces(robot):
    """``Tᵀ (qfrc_bias + M Ṫ q̇)`` against uhp's ``C q̇ + G`` at joint rates up to 3 rad/s."""
    name, p, model, data = robot
    rng = np.random.default_rng(5)
    rate = 3.0  # rad/s, beyond what a user makes the handle do (0.64 m x 3 rad/s = 1.9 m/s)
    worst, worst_rel = 0.0, 0.0
    for q in _workspace_q(p, 40, seed=5):
        q_dot = rng.uniform(-rate, rate, 2)
        mjcf.set_state(model, data, p, q, q_dot)
        T, T_dot_q_dot = _reduction(model, data)
        M = _full_mass(model, data)
        b_mj = T.T @ (data.qfrc_bias + M @ T_dot_q_dot)
        b_uhp = dy.inverse_dynamics(p, q, q_dot, np.zeros(2))  # C q̇ + G
        # size of the terms that make the bias: gravity's g |S| and the velocity terms
        # |M'| q̇² (the bias itself vanishes at some poses, e.g. at rest when d1 = 0)
        t = dy.mass_matrix_terms(p, q[1])
        scale = p.pantograph.g * (abs(t.S) + abs(t.dS)) + (abs(t.dM_alpha) + abs(t.dM_phi)) * (
            q_dot @ q_dot
        )
        err = float(np.max(np.abs(b_mj - b_uhp)))
        worst = max(worst, err)
        worst_rel = max(worst_rel, err / scale)
    _report(f"{name}: bias C q̇ + G, largest difference", worst, "N m")
    _report(f"{name}: bias C q̇ + G, largest difference relative to its terms", worst_rel)
    assert worst_rel <= RTOL_DYNAMICS


def test_generalised_force(robot):
    """MuJoCo's site Jacobians at ``P_Tr`` and ``P_Cn`` against ``J_Trᵀ (F_Tr - c F_Cn)``."""
    name, p, model, data = robot
    rng = np.random.default_rng(7)
    s_tr, s_cn = model.site("P_Tr").id, model.site("P_Cn").id
    worst = 0.0
    for q in _workspace_q(p, 40, seed=7):
        F_Tr = rng.uniform(-p.F_Tr_max, p.F_Tr_max, 3)
        F_Cn = rng.uniform(-p.F_Cn_max, p.F_Cn_max, 3)
        mjcf.set_state(model, data, p, q)
        T, _ = _reduction(model, data)
        J_tr, J_cn = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, J_tr, None, s_tr)
        mujoco.mj_jacSite(model, data, J_cn, None, s_cn)
        Q_mj = T.T @ (J_tr.T @ F_Tr + J_cn.T @ F_Cn)
        Q_uhp = dy.generalised_force(p, q, F_Tr, F_Cn)
        scale = np.linalg.norm(F_Tr) * p.pantograph.l3 + np.linalg.norm(F_Cn) * p.L_C  # N m
        worst = max(worst, float(np.max(np.abs(Q_mj - Q_uhp))) / scale)
    _report(f"{name}: generalised force, largest difference relative to |F| x lever", worst)
    assert worst <= RTOL_DYNAMICS


def test_constrained_acceleration(robot):
    """MuJoCo's own constrained ``qacc`` against uhp's forward dynamics.

    MuJoCo's reference acceleration for the connect includes ``-J̇_c v`` (checked here), so the
    only difference left is the soft constraint: with impedance ``d = 0.9999`` (MuJoCo's
    largest) the constraint force falls short by about the fraction ``eps = (1 - d)/d = 1e-4``
    (times the spread of ``J_c M⁻¹ J_cᵀ`` against the diagonal MuJoCo scales it by).  So the
    difference is bounded by ``eps`` times the constraint's share of the acceleration,
    ``|qacc - qacc_smooth|``; measured a few per cent of that bound.  In a simulation the stiff
    ``solref`` spring takes the leak back (see the free-motion test).
    """
    name, p, model, data = robot
    rng = np.random.default_rng(8)
    b1, b2 = int(model.eq_obj1id[0]), int(model.eq_obj2id[0])
    d = mjcf.SOLIMP[1]
    eps = (1.0 - d) / d
    dofs = _dofs(model)
    worst, worst_share = 0.0, 0.0
    for q in _workspace_q(p, 40, seed=8):
        q_dot = rng.uniform(-3.0, 3.0, 2)
        mjcf.set_state(model, data, p, q, q_dot)
        x = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ model.eq_data[0, 0:3]
        Jd1, Jd2 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacDot(model, data, Jd1, None, x, b1)
        mujoco.mj_jacDot(model, data, Jd2, None, x, b2)
        # aref = -J̇_c v - b J_c v - k r, with J_c v and r at rounding level (k ≈ 4e6 s⁻²)
        stiff = float(np.max(data.efc_KBIP[:, 0]))
        np.testing.assert_allclose(
            data.efc_aref, -(Jd1 - Jd2) @ data.qvel, rtol=0, atol=stiff * ATOL_POSITION
        )
        q_ddot = dy.forward_dynamics(p, q, q_dot, np.zeros(3))
        diff = float(np.max(np.abs(data.qacc[dofs[:2]] - q_ddot)))
        share = float(np.max(np.abs(data.qacc - data.qacc_smooth)))
        worst = max(worst, diff)
        worst_share = max(worst_share, diff / (eps * share))
    _report(f"{name}: MuJoCo qacc vs uhp forward dynamics, largest difference", worst, "rad/s^2")
    _report(f"{name}: ... as a fraction of eps |qacc - qacc_smooth|", worst_share)
    assert worst_share <= 1.0


# --------------------------------------------------------------------------------------------
# (iii) free motion under gravity and constant F_Tr, F_Cn

# (label, q0 [rad], q0_dot [rad/s], F_Tr [N] at P_Tr, F_Cn [N] at P_Cn).  Under gravity alone
# the rest pose is an inverted pendulum (S = Σ m_i w_i > 0: growth rate sqrt(g S / M_alpha) ≈
# 4.4 /s), so most cases add a downward F_Tr (what the cables' pretension does on the robot)
# and an upward push on the handle, which keep the motion near the workspace for 1 s; one case
# is gravity alone.  All forces are inside spec §5's ranges (|F_Tr| <= 192 N, |F_Cn| <= 60 N).
FREE_MOTION = [
    ("released off-centre", (0.03, 0.02), (0.0, 0.0), (0.0, 0.0, -60.0), (0.0, 0.0, 0.0)),
    ("swing", (0.05, -0.08), (0.3, 0.5), (4.0, -3.0, -60.0), (2.0, 1.5, 10.0)),
    ("near the edge", (-0.1, 0.12), (-0.5, -0.4), (-5.0, 5.0, -80.0), (-3.0, 2.0, 15.0)),
    ("gravity alone", (0.02, -0.03), (0.1, 0.05), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of two 3-vectors: the products and differences of ``np.cross``, without its
    axis handling (which cost 85 µs a call, 80 % of a free-motion run's 40,000 calls)."""
    a1, a2, a3 = a
    b1, b2, b3 = b
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])


def _simulate(model, data, F_Tr, F_Cn, duration: float, *, per_stage: bool = True):
    """Step MuJoCo with constant world forces at the ``P_Tr`` and ``P_Cn`` sites.

    The forces enter through ``xfrc_applied`` on the bar as the force and its torque about the
    body's centre of mass.  That torque depends on the pose, so ``per_stage=True`` recomputes
    it in every RK4 stage (MuJoCo's control callback runs once per stage); ``per_stage=False``
    sets it once per step, which freezes the lever arms over the step (a first-order error,
    see :func:`test_wrench_once_per_step_is_first_order`).

    Returns ``P_Cn`` (n+1, 3) [m] and the loop residual norm (n+1,) [m] at every step.
    """
    bar = model.body("bar").id
    s_tr, s_cn = model.site("P_Tr").id, model.site("P_Cn").id
    F_Tr, F_Cn = np.asarray(F_Tr, float), np.asarray(F_Cn, float)
    force = F_Tr + F_Cn

    def wrench(m, d):
        c = d.xipos[bar]
        d.xfrc_applied[bar, :3] = force
        d.xfrc_applied[bar, 3:] = _cross(d.site_xpos[s_tr] - c, F_Tr) + _cross(
            d.site_xpos[s_cn] - c, F_Cn
        )

    n = round(duration / model.opt.timestep)
    P_Cn, loop = np.empty((n + 1, 3)), np.empty(n + 1)
    P_Cn[0], loop[0] = data.site_xpos[s_cn], np.linalg.norm(mjcf.loop_residual(model, data))
    if per_stage:
        mujoco.set_mjcb_control(wrench)
    try:
        for k in range(1, n + 1):
            if not per_stage:
                wrench(model, data)
            mujoco.mj_step(model, data)
            P_Cn[k] = data.site_xpos[s_cn]
            loop[k] = np.linalg.norm(mjcf.loop_residual(model, data))
    finally:
        mujoco.set_mjcb_control(None)
    return P_Cn, loop


def _uhp_contact_path(p: Params, q0, q0_dot, F_Tr, F_Cn, t: np.ndarray) -> np.ndarray:
    """``P_Cn(t)`` [m] from uhp's forward dynamics, integrated by ``solve_ivp`` (DOP853)."""
    F_Tr, F_Cn = np.asarray(F_Tr, float), np.asarray(F_Cn, float)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[2:], dy.forward_dynamics(p, y[:2], y[2:], F_Tr, F_Cn)])

    y0 = np.concatenate([q0, q0_dot]).astype(float)
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", rtol=IVP_RTOL, atol=IVP_ATOL, t_eval=t)
    assert sol.success, sol.message
    q = sol.y[:2].T
    return pg.contact_from_transmission(p, pg.P_Tr_from_angles(p, q[:, 0], q[:, 1]))


@pytest.mark.slow
@pytest.mark.parametrize("case", FREE_MOTION, ids=[c[0] for c in FREE_MOTION])
def test_free_motion(robot, case):
    name, p, model, data = robot
    label, q0, q0_dot, F_Tr, F_Cn = case
    mjcf.set_state(model, data, p, q0, q0_dot)
    P_mj, loop = _simulate(model, data, F_Tr, F_Cn, DURATION)
    t = np.arange(len(P_mj)) * model.opt.timestep
    P_uhp = _uhp_contact_path(p, q0, q0_dot, F_Tr, F_Cn, t)
    err = np.linalg.norm(P_mj - P_uhp, axis=-1)
    travel = float(np.max(np.linalg.norm(P_uhp - P_uhp[0], axis=-1)))
    _report(f"{name}, {label}: P_Cn travel", travel, "m")
    _report(f"{name}, {label}: P_Cn MuJoCo vs uhp, largest difference", float(err.max()), "m")
    _report(f"{name}, {label}: loop residual at P_H, largest", float(loop.max()), "m")
    assert err.max() < ACCEPT_P_CN and loop.max() < ACCEPT_LOOP  # the acceptance bounds
    assert err.max() < P_CN_TOL
    assert loop.max() < LOOP_TOL


def test_wrench_once_per_step_is_first_order():
    """The finding behind ``per_stage``: a wrench set once per 0.1 ms step misses the acceptance
    bound of 0.1 mm in 1 s (0.21-0.34 mm, measured), and the miss halves with the step.  The lever
    arms of the torque about the centre of mass are frozen at the step's start, a lag of half a
    step: a harness error, not a model error (per stage the two agree to 1e-10 m)."""
    p = NOMINAL
    label, q0, q0_dot, F_Tr, F_Cn = FREE_MOTION[1]
    duration = 0.25  # s: enough to see the slope, cheap
    errs = []
    for dt in (2e-4, 1e-4):
        model, data = mjcf.load_model(p, tendons=False, timestep=dt)
        mjcf.set_state(model, data, p, q0, q0_dot)
        P_mj, _ = _simulate(model, data, F_Tr, F_Cn, duration, per_stage=False)
        t = np.arange(len(P_mj)) * dt
        P_uhp = _uhp_contact_path(p, q0, q0_dot, F_Tr, F_Cn, t)
        errs.append(float(np.max(np.linalg.norm(P_mj - P_uhp, axis=-1))))
    _report(f"wrench once per step, {label}, 0.25 s: error at 0.2 ms / 0.1 ms", errs[0], "m")
    _report(f"wrench once per step, {label}, 0.25 s: error at 0.1 ms", errs[1], "m")
    assert errs[1] > 1e3 * P_CN_TOL  # far above what the per-stage harness achieves
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.05)  # first order in the step


# --------------------------------------------------------------------------------------------
# (iv) cables: tendon lengths and Jacobians over the workspace


class _TendonSample:
    """MuJoCo's tendon lengths and Jacobians at workspace poses, with uhp's cable geometry."""

    def __init__(self, p: Params) -> None:
        P, _ = random_workspace(p, 1500, seed=6)
        th = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
        edge = on_sphere(p, p.r_Tr_max * np.stack([np.cos(th), np.sin(th)], axis=-1))
        self.P = np.concatenate([np.zeros((1, 3)), edge, P])  # rest, the edge, the disc
        model, data = mjcf.load_model(p)
        self.L_rest = data.ten_length.copy()
        alpha, phi1 = pg.plane_angles(p, self.P)
        n = len(self.P)
        self.L = np.empty((n, 4))
        self.J_q = np.empty((n, 4, 2))
        dofs = _dofs(model)
        other = np.setdiff1d(np.arange(model.nv), dofs[:2])
        self.J_other = 0.0
        for k in range(n):
            mjcf.set_state(model, data, p, (alpha[k], phi1[k]))
            self.L[k] = data.ten_length
            J = mjcf.tendon_jacobian(model, data)
            self.J_q[k] = J[:, dofs[:2]]
            self.J_other = max(self.J_other, float(np.max(np.abs(J[:, other]))))
        # uhp: geometric part of n_i and its gradient; the tangent-plane projector P_t
        self.g = drive.cable_geometry(p, self.P)
        d = p.drive
        self.r = np.array([d.r_p1, d.r_p1, d.r_p2, d.r_p2])
        self.L0 = np.array([d.l1, d.l1, d.l2, d.l2])
        JT = pg.J_Tr(p, alpha, phi1)
        l3 = p.pantograph.l3
        inv = np.stack([1.0 / (l3 * np.cos(phi1)) ** 2, np.full(n, 1.0 / l3**2)], axis=-1)
        self.J_pinv = inv[..., :, None] * np.swapaxes(JT, -1, -2)  # (n, 2, 3)
        self.P_t = JT @ self.J_pinv
        # the helix model of docs/model.md from uhp's in-plane geometry
        u_axis = np.array([1, 0, 1, 0])  # world axis normal to each pulley plane
        self.u = self.P[:, u_axis]
        self.rho = np.sqrt(self.g.length**2 - self.u**2)  # in-plane span length
        self.h = mjcf.ANCHOR_DROP * self.r
        self.a = self.r * (self.g.wrap + 0.5 * np.pi) + self.h  # wrapped arc + drop
        self.l_p = self.rho + self.a  # developed in-plane length, P_Tr to the anchor
        self.L_helix = np.sqrt(self.l_p**2 + self.u**2)
        e_u = np.zeros((n, 4, 3))
        e_u[:, np.arange(4), u_axis] = 1.0
        e_rho = (self.g.l - self.u[..., None] * e_u) / self.rho[..., None]
        self.grad_helix = (self.l_p[..., None] * e_rho + self.u[..., None] * e_u) / self.L_helix[
            ..., None
        ]


@pytest.fixture(scope="module")
def tendons() -> _TendonSample:
    return _TendonSample(NOMINAL)


def _bounds(s: _TendonSample, rho, u, a) -> tuple[np.ndarray, np.ndarray]:
    """docs/model.md: |Δ length| <= |l| + a - L_helix (exact) and the Jacobian bound
    sqrt((a u/ρ²)² + (a u²/ρ³)² + (r u²/(2ρ³))²)."""
    dL = np.sqrt(rho**2 + u**2) + a - np.sqrt((rho + a) ** 2 + u**2)
    dJ = np.sqrt(
        (a * u / rho**2) ** 2 + (a * u**2 / rho**3) ** 2 + (s.r * u**2 / (2 * rho**3)) ** 2
    )
    return dL, dJ


def test_tendon_lengths(tendons):
    s, p = tendons, NOMINAL
    # At rest every cable is the span L0, a quarter turn to the far side and the drop.
    np.testing.assert_allclose(
        s.L_rest, s.L0 + s.r * (0.5 * np.pi + mjcf.ANCHOR_DROP), rtol=0, atol=HELIX_ATOL
    )
    assert np.all(s.g.wrap <= 0.0)  # docs/model.md §1: every wrap is negative off P0
    dL_mj = s.L - s.L_rest
    dL_uhp = s.g.length + s.r * s.g.wrap - s.L0  # geometric part of n_i, zero at rest
    diff = dL_uhp - dL_mj
    # MuJoCo is the helix over uhp's in-plane tangent geometry, to rounding
    helix = np.max(np.abs(s.L - s.L_helix))
    _report("tendon lengths: MuJoCo vs helix closed form from uhp's geometry", helix, "m")
    assert helix <= HELIX_ATOL
    # the difference is the planar-vs-helix one (exact per pose), never beyond the bound
    per_pose, _ = _bounds(s, s.rho, s.u, s.a)
    R = p.r_Tr_max
    a_max = s.r * 0.5 * np.pi + s.h  # wrap <= 0
    global_bound, _ = _bounds(s, s.L0 - R, R, a_max)
    worst = np.max(np.abs(diff), axis=0)
    for i, c in enumerate(mjcf.CABLE_NAMES):
        _report(f"tendon {c}: |l| + r vartheta vs MuJoCo, largest difference", worst[i], "m")
        _report(f"tendon {c}: bound from the parameters", global_bound[i], "m")
    assert np.all(diff >= -HELIX_ATOL)  # the helix (a geodesic) is never the longer path
    assert np.all(diff <= per_pose + HELIX_ATOL)
    assert np.all(worst <= global_bound)
    # spans in the pulley plane (u = 0): the two models coincide
    in_plane = np.abs(s.u) < 1e-12
    assert np.any(in_plane) and np.max(np.abs(diff[in_plane])) <= HELIX_ATOL


def test_tendon_jacobians(tendons):
    s, p = tendons, NOMINAL
    assert s.J_other == 0.0  # the cables see P_Tr only, i.e. the bar's two hinges
    J_mj = s.J_q @ s.J_pinv  # (n, 4, 3): ∂L/∂P_Tr on the tangent plane
    J_uhp = s.g.grad @ s.P_t  # drive.spring_jacobian projected on the tangent plane
    helix = np.max(np.abs(J_mj - s.grad_helix @ s.P_t))
    _report("tendon Jacobians: MuJoCo vs helix closed form", helix)
    assert helix <= HELIX_ATOL
    np.testing.assert_allclose(drive.spring_jacobian(p, s.P), s.g.grad, rtol=0, atol=0)
    diff = np.linalg.norm(J_uhp - J_mj, axis=-1)
    _, per_pose = _bounds(s, s.rho, s.u, s.a)
    R = p.r_Tr_max
    _, global_bound = _bounds(s, s.L0 - R, R, s.r * 0.5 * np.pi + s.h)
    worst = np.max(diff, axis=0)
    q_space = np.max(np.abs(s.g.grad @ pg.J_Tr(p, *pg.plane_angles(p, s.P)) - s.J_q), axis=0)
    for i, c in enumerate(mjcf.CABLE_NAMES):
        _report(f"tendon {c}: ∂n/∂P_Tr vs MuJoCo (tangent plane), largest |difference|", worst[i])
        _report(f"tendon {c}: bound from the parameters", global_bound[i])
        _report(f"tendon {c}: in q, largest |difference|", float(q_space[i].max()), "m/rad")
    assert np.all(diff <= per_pose + HELIX_ATOL)
    assert np.all(worst <= global_bound)
    in_plane = np.abs(s.u) < 1e-12
    assert np.max(diff[in_plane]) <= HELIX_ATOL
