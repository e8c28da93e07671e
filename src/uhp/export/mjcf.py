"""MJCF (MuJoCo XML) model of the Pantograph, generated from the parameter set (spec §3, §5).

The model is what spec §3 "Joints as a multibody engine sees them" describes:

* ``bar`` (E1 + E2 + E3, one rigid body) pivots at ``P_E`` on two hinges: ``alpha`` about world
  ``y``, then ``phi1`` about the in-plane normal ``n = e_w × e_y`` (body ``-x``).  A universal
  joint, not a ball: the four-bar removes the bar's spin, and a ball joint would add it back.
* ``E4`` (transverse bar) is hinged to the bar at ``P_G`` about ``n`` (joint ``E4_G``).
* ``E5`` (parallel bar) pivots at ``P_I = P_E + l10 e_y`` on two hinges, ``E5_y`` about world
  ``y`` and ``E5_n`` about ``n``.
* A ``connect`` equality joins E4 and E5 at ``P_H``: 5 hinges - 3 constraint rows = 2 DoF.

Every body is written at the rest pose ``alpha = phi1 = 0`` with the four-bar's rest
configuration from :func:`uhp.model.pantograph.fourbar`, so ``qpos0 = 0`` is the rest pose and
MuJoCo builds the connect's second anchor from a closed loop.  Body frames are world-aligned at
rest, so body ``x`` is the plane normal (``n = -x``), ``y`` and ``z`` span plane π (``y``, ``w``).
The masses, centres of mass and body-fixed principal inertias are those of
:mod:`uhp.model.dynamics` (spec §5): E1-E3 merged exactly into one ``fullinertia`` by the
parallel-axis theorem, E4 and E5 each with their own.  Geoms are drawing only: contacts are
off and ``inertiafromgeom="false"``, so they add no mass.  Sites mark ``P_E``, ``P_Tr``,
``P_G``, ``P_Cn`` (on the bar), ``P_H`` (on E4) and ``P_I`` (on E5).

Optionally the four cables A-D are spatial tendons from the ``P_Tr`` site over their pulley
cylinder (spec §2 table: axle along ``y`` for A, C and along ``x`` for B, D; a side site above
the pulley selects the upper wrap) to an anchor site below the pulley's far side.  MuJoCo wraps
a cylinder along a helix (a geodesic of the developed surface), while spec §2 keeps the wrapped
arc in the pulley plane; ``docs/model.md`` ("MuJoCo cross-check") derives the difference.  The
tendons are passive (no stiffness): they measure lengths and Jacobians and do not change the
dynamics.

MuJoCo is imported only inside the functions that need it (:func:`load_model`,
:func:`set_state`, :func:`get_state`), never when :mod:`uhp` or this module is imported;
:func:`pantograph_mjcf` needs nothing beyond NumPy.  SI units throughout.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model import pantograph as pg
from ..model.params import Params

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

__all__ = [
    "ANCHOR_DROP",
    "CABLE_NAMES",
    "INTEGRATORS",
    "JOINT_NAMES",
    "SOLIMP",
    "SOLREF_STEPS",
    "get_state",
    "joint_positions",
    "joint_velocities",
    "load_model",
    "loop_residual",
    "pantograph_mjcf",
    "q_from_joints",
    "set_state",
    "tendon_jacobian",
]

#: Hinge joints in ``qpos`` order (= ``qvel`` order): the bar's ``alpha`` and ``phi1``, E4's
#: hinge at ``P_G`` (angle relative to the bar), E5's tilt about ``y`` and its in-plane angle.
JOINT_NAMES = ("alpha", "phi1", "E4_G", "E5_y", "E5_n")

#: Tendon names, in uhp's cable order (``A, B, C, D = 0, 1, 2, 3``).
CABLE_NAMES = ("A", "B", "C", "D")

#: Integrators MuJoCo's ``<option integrator=...>`` accepts.
INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")

#: Loop-closure time constant in time steps (``solref = (SOLREF_STEPS·timestep, 1)``): five
#: steps is 0.5 ms at the default 0.1 ms, as stiff as MuJoCo allows with margin (its
#: ``refsafe`` floor is two steps) and critically damped; with RK4 it keeps the loop closed to
#: well below a micrometre (measured in ``docs/model.md``).
SOLREF_STEPS = 5.0

#: Loop-closure impedance ``(dmin, dmax)``: 0.9999 is the largest MuJoCo accepts (it clips at
#: ``mjMAXIMP``); a fraction 1e-4 of the constraint acceleration then leaks, which the stiff
#: ``solref`` spring takes back, so the residual stays near 1e-10 m.
SOLIMP = (0.9999, 0.9999)

#: Anchor of each cable, in pulley radii below the pulley's far-side point: the cable leaves
#: the pulley vertically on the far side (towards the spring and motor), and the anchor must
#: lie outside the cylinder for MuJoCo to wrap.  It fixes the constant between MuJoCo's tendon
#: length and uhp's ``|l_i| + r_i vartheta_i`` (``r_i (pi/2 + ANCHOR_DROP)``) and the size of
#: the helix-vs-planar difference (``docs/model.md``).
ANCHOR_DROP = 1.0

# Drawing only (contacts are off, inertias are explicit): bar radius, pulley half-width,
# tendon width and site size as fractions of the drum radius r_p1, so the drawing scales with
# the robot.
_DRAW_BAR = 0.6
_DRAW_PULLEY_HALF_WIDTH = 0.5
_DRAW_TENDON = 0.1
_DRAW_SITE = 0.4


def _f(x: float) -> str:
    """A float as MJCF text that reads back to the same double."""
    return repr(float(x)) if x != 0 else "0"


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _rest(p: Params) -> pg.FourBar:
    """The four-bar at the rest pose ``phi1 = 0`` (plane coordinates, spec §3)."""
    fb = pg.fourbar(p, 0.0)
    if int(fb.flags) != 0:  # parameter validation guarantees closure; never trust silently
        raise ValueError("the four-bar does not close at the rest pose phi1 = 0")
    return fb


def _principal_inertia(psi: float, I_abn: tuple[float, float, float]) -> np.ndarray:
    """Inertia tensor (body frame, world-aligned at rest) of a bar in plane π at ``alpha = 0``.

    ``psi`` is the bar's direction angle from ``+w`` towards ``+y``; the principal axes are the
    bar axis ``(0, sin psi, cos psi)``, the in-plane normal ``(0, cos psi, -sin psi)`` and the
    plane normal ``x``, with moments ``I_abn = (axial, in-plane, normal)`` (spec §3, §5).
    """
    Ia, Ib, In = I_abn
    u = np.array([0.0, math.sin(psi), math.cos(psi)])
    v = np.array([0.0, math.cos(psi), -math.sin(psi)])
    nn = np.array([1.0, 0.0, 0.0])
    return Ia * np.outer(u, u) + Ib * np.outer(v, v) + In * np.outer(nn, nn)


def _shifted(inertia: np.ndarray, mass: float, d: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: inertia about a point at ``-d`` from the centre of mass."""
    return inertia + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def _fullinertia(inertia: np.ndarray) -> str:
    I = 0.5 * (inertia + inertia.T)
    return _v(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


def _bodies(p: Params) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """``name -> (mass, centre of mass, inertia about it)`` in each body's frame at rest."""
    pp = p.pantograph
    rest = _rest(p)
    m, lcm, I_E = pp.m, pp.lcm, pp.I_E
    # E1-E3 on the actuated bar, at s from P_E along the bar (uhp.model.Model.s_E1..s_E3).
    s = (-pp.l3 + lcm[0], pp.l4 + pp.d1 - lcm[1], pp.l4 + pp.d1 + lcm[2])
    m_bar = m[0] + m[1] + m[2]
    s_c = sum(mi * si for mi, si in zip(m[:3], s, strict=True)) / m_bar if m_bar > 0 else 0.0
    c_bar = np.array([0.0, 0.0, s_c])
    I_bar = np.zeros((3, 3))
    for i in range(3):
        d = np.array([0.0, 0.0, s[i] - s_c])
        I_bar += _shifted(_principal_inertia(0.0, I_E[i]), m[i], d)
    # E4 in its frame at P_G: CM lcm4 from P_H towards P_G, axis angle pi/2 - phi3.
    u4 = (rest.H - rest.G) / pp.l8
    c4 = np.array([0.0, *((pp.l8 - lcm[3]) * u4)])
    I4 = _principal_inertia(0.5 * math.pi - float(rest.phi3), I_E[3])
    # E5 in its frame at P_I: CM lcm5 from P_I towards P_H, axis angle phi2.
    phi2 = float(rest.phi2)
    c5 = np.array([0.0, lcm[4] * math.sin(phi2), lcm[4] * math.cos(phi2)])
    I5 = _principal_inertia(phi2, I_E[4])
    return {"bar": (m_bar, c_bar, I_bar), "E4": (m[3], c4, I4), "E5": (m[4], c5, I5)}


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    return f'<inertial pos="{_v(*com)}" mass="{_f(mass)}" fullinertia="{_fullinertia(inertia)}"/>'


def _pulleys(p: Params) -> list[dict[str, Any]]:
    """Spec §2 pulley table: centre, radius, axle and far-side direction of cables A-D."""
    d = p.drive
    table = (  # centre, radius, axle (world), far side (unit, away from P0)
        ((-d.l1, 0.0, -d.r_p1), d.r_p1, (0, 1, 0), (-1.0, 0.0, 0.0)),
        ((0.0, d.l1, -d.r_p1), d.r_p1, (1, 0, 0), (0.0, 1.0, 0.0)),
        ((d.l2, 0.0, -d.r_p2), d.r_p2, (0, 1, 0), (1.0, 0.0, 0.0)),
        ((0.0, -d.l2, -d.r_p2), d.r_p2, (1, 0, 0), (0.0, -1.0, 0.0)),
    )
    out = []
    for name, (c, r, axle, far) in zip(CABLE_NAMES, table, strict=True):
        c, far = np.array(c), np.array(far)
        up = np.array([0.0, 0.0, 1.0])
        out.append(
            {
                "name": name,
                "centre": c,
                "r": r,
                "axle": axle,
                "side": c + 2.0 * r * up,  # above the pulley: the upper wrap
                "anchor": c + r * far - ANCHOR_DROP * r * up,
            }
        )
    return out


def pantograph_mjcf(
    p: Params, *, tendons: bool = True, timestep: float = 1e-4, integrator: str = "RK4"
) -> str:
    """MJCF text of the Pantograph (spec §3 joints, spec §5 bodies), optionally with cables.

    Parameters
    ----------
    p : Params
        Parameter set; only ``pantograph`` (geometry, bodies, ``g``) and, for the tendons,
        ``drive`` (pulleys) are used.
    tendons : bool
        Add the four cables A-D as passive spatial tendons (see the module docstring).
    timestep : float
        Simulation time step [s]; the loop-closure time constant is ``SOLREF_STEPS`` steps.
    integrator : {"Euler", "RK4", "implicit", "implicitfast"}
        MuJoCo integrator.

    Returns
    -------
    str
        The MJCF document.  ``qpos`` follows :data:`JOINT_NAMES`; ``qpos0 = 0`` is the rest
        pose; gravity is ``-g e_z``.

    Raises
    ------
    ValueError
        A non-positive or non-finite ``timestep``, or an unknown ``integrator``.

    Examples
    --------
    >>> from uhp.model.params import nominal
    >>> xml = pantograph_mjcf(nominal())
    >>> xml.startswith("<mujoco")
    True
    """
    if not (isinstance(timestep, int | float) and math.isfinite(timestep) and timestep > 0):
        raise ValueError(f"timestep must be a positive number of seconds, got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    pp = p.pantograph
    rest = _rest(p)
    bodies = _bodies(p)
    r_bar = _DRAW_BAR * p.drive.r_p1
    solref = _v(SOLREF_STEPS * timestep, 1.0)
    solimp = _v(*SOLIMP)
    H4 = rest.H - rest.G  # P_H in E4's frame (plane coordinates)
    H5 = rest.H - np.array([pp.l10, 0.0])  # P_H in E5's frame
    lcn = p.L_C

    x: list[str] = [
        '<mujoco model="uhp_pantograph">',
        "  <!-- Generated by uhp.export.mjcf.pantograph_mjcf from the parameter set (SI units) -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(timestep)}" integrator="{integrator}" gravity="0 0 {_f(-pp.g)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <default>",
        '    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>',
        f'    <site size="{_f(_DRAW_SITE * p.drive.r_p1)}" rgba="0.9 0.2 0.2 1"/>',
        f'    <equality solref="{solref}" solimp="{solimp}"/>',
        "  </default>",
        "  <worldbody>",
        f'    <site name="P_E" pos="0 0 {_f(pp.l3)}"/>',
        "    <!-- E1-E3: the actuated bar, a universal joint at P_E (alpha about y, then phi1"
        " about n = -x) -->",
        f'    <body name="bar" pos="0 0 {_f(pp.l3)}">',
        '      <joint name="alpha" type="hinge" axis="0 1 0"/>',
        '      <joint name="phi1" type="hinge" axis="-1 0 0"/>',
        f"      {_inertial(*bodies['bar'])}",
        f'      <geom name="bar" type="capsule" size="{_f(r_bar)}" '
        f'fromto="0 0 {_f(-pp.l3)} 0 0 {_f(lcn)}"/>',
        f'      <site name="P_Tr" pos="0 0 {_f(-pp.l3)}"/>',
        f'      <site name="P_G" pos="0 0 {_f(p.L_G)}"/>',
        f'      <site name="P_Cn" pos="0 0 {_f(lcn)}"/>',
        "      <!-- E4: transverse bar, hinged at P_G about n -->",
        f'      <body name="E4" pos="0 0 {_f(p.L_G)}">',
        '        <joint name="E4_G" type="hinge" axis="-1 0 0"/>',
        f"        {_inertial(*bodies['E4'])}",
        f'        <geom name="E4" type="capsule" size="{_f(r_bar)}" fromto="0 0 0 0 {_v(*H4)}"/>',
        f'        <site name="P_H" pos="0 {_v(*H4)}"/>',
        "      </body>",
        "    </body>",
        "    <!-- E5: parallel bar, a universal joint at P_I (about y, then about n) -->",
        f'    <body name="E5" pos="0 {_f(pp.l10)} {_f(pp.l3)}">',
        '      <joint name="E5_y" type="hinge" axis="0 1 0"/>',
        '      <joint name="E5_n" type="hinge" axis="-1 0 0"/>',
        f"      {_inertial(*bodies['E5'])}",
        f'      <geom name="E5" type="capsule" size="{_f(r_bar)}" fromto="0 0 0 0 {_v(*H5)}"/>',
        '      <site name="P_I" pos="0 0 0"/>',
        "    </body>",
    ]
    pulleys = _pulleys(p) if tendons else []
    x += _pulley_elements(p, pulleys)
    x += [
        "  </worldbody>",
        "  <equality>",
        "    <!-- closes the four-bar at P_H: 5 hinges - 3 rows = 2 DoF -->",
        f'    <connect name="loop_H" body1="E4" body2="E5" anchor="0 {_v(*H4)}"/>',
        "  </equality>",
    ]
    x += _tendon_elements(p, pulleys)
    x.append("</mujoco>")
    return "\n".join(x) + "\n"


def _pulley_elements(p: Params, pulleys: list[dict[str, Any]]) -> list[str]:
    """Worldbody lines of the cables' pulleys: a cylinder, its side site and the anchor."""
    x: list[str] = []
    for c in pulleys:
        n = c["name"]
        x += [
            f'    <geom name="pulley_{n}" type="cylinder" pos="{_v(*c["centre"])}" '
            f'zaxis="{_v(*c["axle"])}" size="{_f(c["r"])} '
            f'{_f(_DRAW_PULLEY_HALF_WIDTH * p.drive.r_p1)}"/>',
            f'    <site name="side_{n}" pos="{_v(*c["side"])}"/>',
            f'    <site name="anchor_{n}" pos="{_v(*c["anchor"])}"/>',
        ]
    return x


def _tendon_elements(p: Params, pulleys: list[dict[str, Any]]) -> list[str]:
    """The ``<tendon>`` section: one spatial tendon per cable, P_Tr over its pulley to its
    anchor (nothing without pulleys)."""
    if not pulleys:
        return []
    x = ["  <tendon>"]
    for c in pulleys:
        n = c["name"]
        x += [
            f'    <spatial name="{n}" width="{_f(_DRAW_TENDON * p.drive.r_p1)}">',
            '      <site site="P_Tr"/>',
            f'      <geom geom="pulley_{n}" sidesite="side_{n}"/>',
            f'      <site site="anchor_{n}"/>',
            "    </spatial>",
        ]
    x.append("  </tendon>")
    return x


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:
        raise ImportError(
            "uhp.export.mjcf needs MuJoCo to build a model: pip install 'uhp[mujoco]' "
            "(mujoco>=4.0.1 from PyPI); pantograph_mjcf() alone works without it"
        ) from exc
    return mujoco


def load_model(p: Params, **kw: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile :func:`pantograph_mjcf` with MuJoCo; ``data`` is at the rest pose (forwarded).

    Parameters
    ----------
    p : Params
    **kw
        Passed to :func:`pantograph_mjcf` (``tendons``, ``timestep``, ``integrator``).

    Returns
    -------
    model : mujoco.MjModel
    data : mujoco.MjData

    Raises
    ------
    ImportError
        MuJoCo is not installed (``pip install 'uhp[mujoco]'``).
    """
    mj = _mujoco()
    model = mj.MjModel.from_xml_string(pantograph_mjcf(p, **kw))
    data = mj.MjData(model)
    mj.mj_forward(model, data)
    return model, data


# ---------------------------------------------------------------------------------------------
# State maps between uhp's q = (alpha, phi1) and the five hinges


def joint_positions(p: Params, q: np.ndarray) -> np.ndarray:
    """Hinge angles (:data:`JOINT_NAMES` order) of the pose ``q = (alpha, phi1)``, (..., 5).

    ``E4_G = (phi3_0 - phi3) - phi1`` (E4 turns by ``-phi3'`` in the plane, spec §3, relative
    to the bar), ``E5_y = alpha``, ``E5_n = phi2 - phi2_0``, with ``phi2, phi3`` from
    :func:`uhp.model.pantograph.fourbar` and ``_0`` their rest values.

    Raises
    ------
    ValueError
        Where the four-bar cannot close.
    """
    q = np.asarray(q, float)
    a, f = q[..., 0], q[..., 1]
    fb = pg.fourbar(p, f)
    if np.any(fb.flags):
        raise ValueError(f"the four-bar cannot close at phi1 = {f[fb.flags != 0]!r} rad")
    rest = _rest(p)
    phi2_0, phi3_0 = float(rest.phi2), float(rest.phi3)
    return np.stack([a, f, (phi3_0 - fb.phi3) - f, a, fb.phi2 - phi2_0], axis=-1)


def joint_velocities(p: Params, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
    """Hinge rates (:data:`JOINT_NAMES` order) of ``q̇ = (alpha_dot, phi1_dot)``, (..., 5).

    The time derivative of :func:`joint_positions`, with the four-bar rates of
    :func:`uhp.model.pantograph.fourbar_rates`.
    """
    q, qd = np.asarray(q, float), np.asarray(q_dot, float)
    f = q[..., 1]
    fb = pg.fourbar(p, f)
    d2, d3 = pg.fourbar_rates(p, f, fb.phi2, fb.phi3)
    ad, fd = np.broadcast_arrays(qd[..., 0], qd[..., 1])
    return np.stack([ad, fd, -(1.0 + d3) * fd, ad, d2 * fd], axis=-1)


def q_from_joints(qpos: np.ndarray) -> np.ndarray:
    """uhp's ``q = (alpha, phi1)`` (or ``q̇``) from hinge values in :data:`JOINT_NAMES` order."""
    return np.asarray(qpos, float)[..., :2].copy()


def _addresses(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    mj = _mujoco()
    ids = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    if min(ids) < 0:
        raise ValueError(f"the model lacks some of the joints {JOINT_NAMES}")
    return np.asarray(model.jnt_qposadr[ids]), np.asarray(model.jnt_dofadr[ids])


def set_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    p: Params,
    q: np.ndarray,
    q_dot: np.ndarray | None = None,
) -> None:
    """Put a :func:`pantograph_mjcf` model in the state ``(q, q̇)`` (loop closed) and forward it.

    Parameters
    ----------
    q, q_dot : array_like, shape (2,)
        ``(alpha, phi1)`` [rad] and their rates [rad/s] (``q_dot`` defaults to zero).
    """
    mj = _mujoco()
    qa, va = _addresses(model)
    qd = np.zeros(2) if q_dot is None else np.asarray(q_dot, float)
    data.qpos[qa] = joint_positions(p, q)
    data.qvel[va] = joint_velocities(p, q, qd)
    mj.mj_forward(model, data)


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """uhp's ``(q, q̇)`` of a :func:`pantograph_mjcf` model's current state, each (2,)."""
    qa, va = _addresses(model)
    return q_from_joints(data.qpos[qa]), q_from_joints(data.qvel[va])


def loop_residual(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Loop-closure residual at ``P_H``: E4's anchor minus E5's, world frame [m], shape (3,).

    Uses the positions of the last kinematics pass (``mj_forward``, ``mj_step``).
    """
    b1, b2 = int(model.eq_obj1id[0]), int(model.eq_obj2id[0])
    a1, a2 = model.eq_data[0, 0:3], model.eq_data[0, 3:6]
    x1 = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ a1
    x2 = data.xpos[b2] + data.xmat[b2].reshape(3, 3) @ a2
    return x1 - x2


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense tendon Jacobian ``∂(tendon length)/∂qvel``, shape (ntendon, nv) [m/rad].

    MuJoCo 4 stores ``data.ten_J`` compressed by rows (``model.ten_J_rowadr``,
    ``ten_J_rownnz``, ``ten_J_colind``); this scatters it into a dense matrix.
    """
    J = np.zeros((model.ntendon, model.nv))
    ten_J = np.asarray(data.ten_J).ravel()
    for i in range(model.ntendon):
        a, n = int(model.ten_J_rowadr[i]), int(model.ten_J_rownnz[i])
        J[i, model.ten_J_colind[a : a + n]] = ten_J[a : a + n]
    return J
