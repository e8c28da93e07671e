"""The truth robot of the digital twin: the nominal robot with seeded tolerances (spec §6).

Spec §6: "The truth robot differs from the nominal one by seeded tolerances: lengths ±0.5 mm,
pulley radii ±0.05 mm, ``k_S`` ±2 %, masses ±5 %, inertias ±10 %, CM offsets ±5 mm, friction
±20 %, ``T0`` ±10 %, ``k_t`` ±5 %, and it has a small unmodelled viscous damping on both
Pantograph coordinates (0.02 N·m·s/rad) that the nominal model does not know."

:func:`truth_params` draws one such robot from a seed.  Every tolerance is uniform in its band,
and the draws are made in the fixed order of :data:`DRAW_ORDER` from one call
``numpy.random.default_rng(seed).uniform(-1, 1, N_DRAWS)``, scaled afterwards by the magnitudes
of a :class:`Tolerances`; so a seed means the same robot forever (as long as NumPy keeps the
PCG64 stream of ``Generator.uniform``), and setting one magnitude to zero leaves every other
drawn value of that seed unchanged (the effect of one tolerance can be isolated).

Two tolerances need care to keep the robot physical (and the :class:`~uhp.model.params.Params`
valid):

* **Inertias.**  Drawing the three principal inertias of a slender bar independently would
  break the triangle inequality about half of the time (its in-plane and normal values are
  equal and the axial one is ~100 times smaller).  The draw perturbs instead the three principal
  *second moments* ``S_k = ∫ x_k² dm = (I_i + I_j - I_k)/2`` (all ``>= 0``), each by its own
  factor in ±10 %, and rebuilds ``I_i = S_j + S_k``: every inertia is then a positive
  combination of factors in the band, so it stays within ±10 % of nominal and the body stays
  a rigid body.  The drum inertia ``I_m`` is an inertia too: its rotor part ``N² J_rotor`` and
  the rest (gearhead and drum) get one factor each, which keeps ``I_m >= N² J_rotor``.
* **Slider extension** ``d1 >= 0``: the drawn ``d1`` is reflected at zero (``|d1 + e|``), which
  keeps it in its band and continuous; only the ``d1 = 0`` variant ever reflects.

Each drum has its own motor (:attr:`~uhp.model.params.Params.motors`), drawn by its own draws: drum
1 by the groups ``drum_inertia``, ``friction``, ``k_t`` and drum 2 by ``drum_inertia_2``,
``friction_2``, ``k_t_2``, appended at the end of :data:`DRAW_ORDER` so that every seed kept
every draw it had before the drums were told apart (drum 2 used to share drum 1's).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.params import DriveParams, MotorParams, PantographParams, Params

__all__ = [
    "CM_OFFSET_TOL",
    "DEVIATION_NAMES",
    "DRAW_ORDER",
    "FRICTION_REL_TOL",
    "GROUP_TOLERANCE",
    "INERTIA_REL_TOL",
    "JOINT_DAMPING",
    "K_T_REL_TOL",
    "LENGTH_NAMES",
    "LENGTH_TOL",
    "MASS_REL_TOL",
    "NO_TOLERANCES",
    "N_DRAWS",
    "PULLEY_RADIUS_TOL",
    "SPEC_TOLERANCES",
    "SPRING_REL_TOL",
    "T0_REL_TOL",
    "Tolerances",
    "TruthRobot",
    "deviation_bands",
    "drawn_deviations",
    "truth_draws",
    "truth_from_draws",
    "truth_params",
]

# Tolerance magnitudes of spec §6 (half-widths of uniform bands).
LENGTH_TOL = 0.5e-3  #: [m] every length of drive and Pantograph, ±0.5 mm
PULLEY_RADIUS_TOL = 0.05e-3  #: [m] pulley radii r_p1, r_p2, ±0.05 mm
SPRING_REL_TOL = 0.02  #: [-] spring stiffnesses k_S, ±2 %
MASS_REL_TOL = 0.05  #: [-] body masses, ±5 %
INERTIA_REL_TOL = 0.10  #: [-] body and drum inertias, ±10 %
CM_OFFSET_TOL = 5e-3  #: [m] centre-of-mass distances lcm, ±5 mm
FRICTION_REL_TOL = 0.20  #: [-] drum friction B_m and F_c, ±20 %
T0_REL_TOL = 0.10  #: [-] cable pretension T0, ±10 %
K_T_REL_TOL = 0.05  #: [-] motor torque constant k_t, ±5 %
JOINT_DAMPING = 0.02  #: [N·m·s/rad] unmodelled viscous damping on alpha and on phi1

#: Length parameters that get ``LENGTH_TOL`` (``drive.l1, l2`` and the Pantograph's eight).
LENGTH_NAMES = ("l1", "l2", "l3", "l4", "d1", "l6", "l7", "l8", "l9", "l10")
_DRIVE_LENGTHS = ("l1", "l2")

#: The fixed order of the draws: ``(group, count)``; a seed's robot depends on this order.
#: ``second_moments`` are 5 bodies x 3 axes (row-major); ``drum_inertia`` is (rotor, rest).
DRAW_ORDER: tuple[tuple[str, int], ...] = (
    ("lengths", len(LENGTH_NAMES)),
    ("pulley_radii", 2),  # r_p1, r_p2
    ("k_S", 4),  # k_A, k_B, k_C, k_D
    ("T0", 1),
    ("masses", 5),  # E1..E5
    ("second_moments", 15),  # E1..E5, each (axial, in-plane, normal)
    ("cm_offsets", 5),  # E1..E5
    ("drum_inertia", 2),  # N² J_rotor, N²·J_gear + J_drum
    ("friction", 2),  # B_m, F_c
    ("k_t", 1),
    # drum 2's motor (the groups above are drum 1's); appended, so older draws keep their place
    ("drum_inertia_2", 2),
    ("friction_2", 2),
    ("k_t_2", 1),
)
#: The motor groups of each drum, in the order of :data:`~uhp.model.params.DRUMS`.
_MOTOR_GROUPS = (("drum_inertia", "friction", "k_t"), ("drum_inertia_2", "friction_2", "k_t_2"))
#: Number of uniform draws per robot.
N_DRAWS = sum(n for _, n in DRAW_ORDER)

_BODIES = ("E1", "E2", "E3", "E4", "E5")
#: The name of each draw, in :data:`DRAW_ORDER` (``N_DRAWS`` names): the parameter it
#: deviates (``S_<body>_<axis>`` the principal second moments; ``I_m_rotor``, ``I_m_rest`` the
#: two parts of the drum inertia).
DEVIATION_NAMES: tuple[str, ...] = (
    *LENGTH_NAMES,
    "r_p1", "r_p2",
    "k_S_A", "k_S_B", "k_S_C", "k_S_D",
    "T0",
    *(f"m_{b}" for b in _BODIES),
    *(f"S_{b}_{axis}" for b in _BODIES for axis in ("axial", "in_plane", "normal")),
    *(f"lcm_{b}" for b in _BODIES),
    "I_m_rotor", "I_m_rest",
    "B_m", "F_c",
    "k_t",
    "I_m_rotor_2", "I_m_rest_2",
    "B_m_2", "F_c_2",
    "k_t_2",
)  # fmt: skip
#: The :class:`Tolerances` field that scales each group of :data:`DRAW_ORDER`.
GROUP_TOLERANCE: dict[str, str] = {
    "lengths": "length",
    "pulley_radii": "pulley_radius",
    "k_S": "k_S",
    "T0": "T0",
    "masses": "mass",
    "second_moments": "inertia",
    "cm_offsets": "cm_offset",
    "drum_inertia": "inertia",
    "friction": "friction",
    "k_t": "k_t",
    "drum_inertia_2": "inertia",
    "friction_2": "friction",
    "k_t_2": "k_t",
}


@dataclass(frozen=True)
class Tolerances:
    """Half-widths of the uniform tolerance bands (defaults: spec §6).

    Absolute bands are in SI units, relative ones are fractions of the nominal value.  A zero
    turns that tolerance off without changing the other draws of a seed.

    Attributes
    ----------
    length : float
        Every length in :data:`LENGTH_NAMES` [m].
    pulley_radius : float
        ``r_p1``, ``r_p2`` [m].
    k_S, T0, mass, inertia, friction, k_t : float
        Relative bands [-] of the spring stiffnesses, the pretension, the body masses, the body
        and drum inertias, the drum friction (``B_m``, ``F_c``) and the torque constant.
    cm_offset : float
        Centre-of-mass distances ``lcm`` [m].
    joint_damping : float
        The unmodelled viscous damping on both Pantograph coordinates [N·m·s/rad] (a value,
        not a band).
    """

    length: float = LENGTH_TOL
    pulley_radius: float = PULLEY_RADIUS_TOL
    k_S: float = SPRING_REL_TOL
    T0: float = T0_REL_TOL
    mass: float = MASS_REL_TOL
    inertia: float = INERTIA_REL_TOL
    cm_offset: float = CM_OFFSET_TOL
    friction: float = FRICTION_REL_TOL
    k_t: float = K_T_REL_TOL
    joint_damping: float = JOINT_DAMPING

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"tolerance {f.name} must be finite and >= 0, got {v!r}")
        for name in ("k_S", "T0", "mass", "inertia", "friction", "k_t"):
            if getattr(self, name) >= 1.0:
                raise ValueError(
                    f"relative tolerance {name} must be < 1, got {getattr(self, name)}"
                )


#: The tolerances of spec §6.
SPEC_TOLERANCES = Tolerances()
#: No tolerances and no extra damping: the truth robot is the nominal one.
NO_TOLERANCES = Tolerances(**{f.name: 0.0 for f in dataclasses.fields(Tolerances)})


@dataclass(frozen=True)
class TruthRobot:
    """A truth robot: the parameters the twin simulates, and what the nominal model does not know.

    Attributes
    ----------
    params : Params
        The true parameter set (validated); drum ``j``'s ``params.motors[j].k_t`` is
        ``k_t_true[j]``.
    joint_damping : float
        Unmodelled viscous damping on ``alpha`` and on ``phi1`` [N·m·s/rad]: the simulator adds
        the generalised torque ``-joint_damping · q̇`` to the Pantograph dynamics.
    k_t_true : (float, float)
        True motor torque constant of each drum [N·m/A]; the current is ``i = tau_m /
        (N·eta·k_t_true)``.
    k_t_nominal : (float, float)
        Torque constant the drive reports with, ``tau_m = N·eta·k_t_nominal·i`` [N·m/A], per
        drum; the ratio ``k_t_nominal / k_t_true`` is the "k_t gain error" of the torque signal.
    nominal : Params
        The nominal parameter set the robot was drawn from (what the estimators know).
    seed : int or None
        The seed it was drawn with; ``None`` for the nominal robot.
    """

    params: Params
    joint_damping: float
    k_t_true: tuple[float, float]
    k_t_nominal: tuple[float, float]
    nominal: Params
    seed: int | None = None

    def __post_init__(self) -> None:
        for name, p in (("k_t_true", self.params), ("k_t_nominal", self.nominal)):
            given = tuple(float(v) for v in getattr(self, name))
            if given != tuple(m.k_t for m in p.motors):
                raise ValueError(
                    f"{name} = {given} differs from the motors' k_t "
                    f"{tuple(m.k_t for m in p.motors)}"
                )
            object.__setattr__(self, name, given)
        if not (np.isfinite(self.joint_damping) and self.joint_damping >= 0.0):
            raise ValueError(f"joint_damping must be >= 0, got {self.joint_damping!r}")

    @property
    def k_t_gain(self) -> np.ndarray:
        """Gain of each drum's reported torque, ``k_t_nominal / k_t_true`` (2,) [-] (1 without
        error)."""
        return np.asarray(self.k_t_nominal) / np.asarray(self.k_t_true)


def _split(u: np.ndarray) -> dict[str, np.ndarray]:
    out, i = {}, 0
    for name, n in DRAW_ORDER:
        out[name] = u[i : i + n]
        i += n
    return out


def truth_draws(seed: int) -> np.ndarray:
    """The seed's ``N_DRAWS`` uniform draws in ``[-1, 1)``, in :data:`DRAW_ORDER` (spec §6).

    One call ``numpy.random.default_rng(seed).uniform(-1, 1, N_DRAWS)``: the only randomness
    of a truth robot (:func:`truth_params` scales them by the tolerances).
    """
    return np.random.default_rng(seed).uniform(-1.0, 1.0, N_DRAWS)


def _band(tolerances: Tolerances) -> np.ndarray:
    """The half-width of the band of every draw, (N_DRAWS,) in :data:`DRAW_ORDER`."""
    return np.concatenate(
        [np.full(n, getattr(tolerances, GROUP_TOLERANCE[g]), dtype=float) for g, n in DRAW_ORDER]
    )


def deviation_bands(tolerances: Tolerances = SPEC_TOLERANCES) -> dict[str, float]:
    """The band half-width of every draw, by name (:data:`DEVIATION_NAMES`), in the units of
    :func:`drawn_deviations` (m, or a fraction of the nominal value)."""
    return {name: float(v) for name, v in zip(DEVIATION_NAMES, _band(tolerances), strict=True)}


def drawn_deviations(seed: int, tolerances: Tolerances = SPEC_TOLERANCES) -> dict[str, float]:
    """The drawn deviation of every drawn value of the seed's truth robot, by name.

    Each is the draw of :func:`truth_draws` times its band (:data:`GROUP_TOLERANCE`), exactly
    what :func:`truth_params` adds to the nominal value: in metres for the lengths, pulley
    radii and ``lcm`` (``d1`` is then reflected at zero, which only a ``d1 = 0`` variant ever
    does), and as a fraction of the nominal value for ``k_S``, ``T0``, the masses, the second
    moments, the two parts of ``I_m``, ``B_m``, ``F_c`` and ``k_t``.

    Returns
    -------
    dict of str to float
        Keyed by :data:`DEVIATION_NAMES`, in that order.
    """
    dev = truth_draws(seed) * _band(tolerances)
    return {name: float(v) for name, v in zip(DEVIATION_NAMES, dev, strict=True)}


def _rel(nominal: float, dev: float) -> float:
    return float(nominal * (1.0 + dev))


def _drawn_motor(
    mo: MotorParams, inertia: np.ndarray, friction: np.ndarray, k_t: np.ndarray
) -> MotorParams:
    """One drum's motor with its drawn deviations: the drum inertia's two parts (rotor ``N²
    J_rotor``, and gearhead with drum), ``B_m``, ``F_c`` and ``k_t`` (fractions)."""
    rotor = mo.N_gear**2 * mo.J_rotor
    rest = mo.I_m - rotor  # gearhead and drum, >= 0 by validation
    return dataclasses.replace(
        mo,
        J_rotor=float(mo.J_rotor * (1.0 + inertia[0])),
        I_m=float(mo.I_m + rotor * inertia[0] + rest * inertia[1]),
        B_m=_rel(mo.B_m, friction[0]),
        F_c=_rel(mo.F_c, friction[1]),
        k_t=_rel(mo.k_t, k_t[0]),
    )


def _inertias(I_E: tuple[tuple[float, float, float], ...], factors: np.ndarray) -> tuple:
    """Principal inertias with each principal second moment scaled by its factor, (5, 3)."""
    I = np.asarray(I_E, dtype=float)
    S = 0.5 * (I.sum(axis=1, keepdims=True) - 2.0 * I)  # S_k = (I_i + I_j - I_k) / 2
    dS = S * (factors - 1.0)
    # I_k = S_i + S_j; adding the change (not rebuilding) keeps factors of 1 exact.
    I_new = I + dS.sum(axis=1, keepdims=True) - dS
    return tuple(tuple(float(v) for v in row) for row in I_new)


def truth_params(
    p: Params, seed: int | None, tolerances: Tolerances = SPEC_TOLERANCES
) -> TruthRobot:
    """Draw the truth robot for ``seed`` from the nominal parameter set ``p`` (spec §6).

    Parameters
    ----------
    p : Params
        Nominal parameter set.
    seed : int or None
        Seed of ``numpy.random.default_rng``.  ``None`` returns the nominal robot: ``params``
        is ``p`` itself, ``joint_damping = 0`` and ``k_t_true = k_t_nominal`` (for the twin's
        zero-error test).
    tolerances : Tolerances
        Band half-widths; default :data:`SPEC_TOLERANCES`.  :data:`NO_TOLERANCES` also gives the
        nominal robot (with ``seed`` recorded).

    Returns
    -------
    TruthRobot
        Every drawn value lies in its band around the nominal one: each of the lengths of
        :data:`LENGTH_NAMES` within ``tolerances.length`` [m] (``d1`` reflected at 0), ``r_p1``
        and ``r_p2`` within ``tolerances.pulley_radius`` [m], ``lcm`` within
        ``tolerances.cm_offset`` [m], and ``k_S``, ``T0``, ``m``, ``I_E``, ``I_m`` (and
        ``J_rotor``), ``B_m``, ``F_c``, ``k_t`` within their relative bands.  Untouched:
        ``n_max``, ``N_gear``, ``eta_gear``, ``c_f``, ``g`` and the workspace.

    Raises
    ------
    uhp.model.params.ParameterError
        If the drawn set is invalid (only possible with tolerances far beyond spec §6).
    """
    if seed is None:
        k_t_nom = tuple(m.k_t for m in p.motors)
        return TruthRobot(
            params=p, joint_damping=0.0, k_t_true=k_t_nom, k_t_nominal=k_t_nom, nominal=p
        )
    return truth_from_draws(p, truth_draws(seed), tolerances, seed=seed)


def truth_from_draws(
    p: Params,
    draws: np.ndarray,
    tolerances: Tolerances = SPEC_TOLERANCES,
    *,
    seed: int | None = None,
) -> TruthRobot:
    """The truth robot of given uniform draws (what :func:`truth_params` does with a seed's).

    Parameters
    ----------
    p : Params
        Nominal parameter set.
    draws : (N_DRAWS,) array_like
        One value in ``[-1, 1]`` per draw of :data:`DRAW_ORDER` (:func:`truth_draws`); a zero
        leaves that value nominal, so draws that are all zero but one give the robot that
        differs from the nominal one by that one deviation (a one-at-a-time study).
    tolerances : Tolerances
        Band half-widths; default :data:`SPEC_TOLERANCES` (its ``joint_damping`` is kept).
    seed : int, optional
        Recorded in :attr:`TruthRobot.seed`.

    Returns
    -------
    TruthRobot
        As :func:`truth_params`.
    """
    u = np.asarray(draws, dtype=float)
    if u.shape != (N_DRAWS,):
        raise ValueError(f"need {N_DRAWS} draws, got shape {u.shape}")
    tol = tolerances
    e = _split(u * _band(tol))  # the drawn deviations (drawn_deviations), by group
    d, pp = p.drive, p.pantograph

    lengths = {
        name: getattr(d if name in _DRIVE_LENGTHS else pp, name) + dev
        for name, dev in zip(LENGTH_NAMES, e["lengths"], strict=True)
    }
    lengths["d1"] = abs(lengths["d1"])  # a slider extension cannot be negative

    drive = DriveParams(
        l1=float(lengths["l1"]),
        l2=float(lengths["l2"]),
        r_p1=float(d.r_p1 + e["pulley_radii"][0]),
        r_p2=float(d.r_p2 + e["pulley_radii"][1]),
        k_S=tuple(_rel(k, dev) for k, dev in zip(d.k_S, e["k_S"], strict=True)),
        n_max=d.n_max,
        T0=_rel(d.T0, e["T0"][0]),
    )
    motors = tuple(
        _drawn_motor(mo, *(e[g] for g in groups))
        for mo, groups in zip(p.motors, _MOTOR_GROUPS, strict=True)
    )

    pantograph = PantographParams(
        **{name: float(lengths[name]) for name in LENGTH_NAMES if name not in _DRIVE_LENGTHS},
        g=pp.g,
        m=tuple(_rel(m, dev) for m, dev in zip(pp.m, e["masses"], strict=True)),
        lcm=tuple(float(c + dev) for c, dev in zip(pp.lcm, e["cm_offsets"], strict=True)),
        I_E=_inertias(pp.I_E, 1.0 + e["second_moments"].reshape(5, 3)),
    )

    true_p = Params(drive=drive, motors=motors, pantograph=pantograph, workspace=p.workspace)
    return TruthRobot(
        params=true_p,
        joint_damping=float(tol.joint_damping),
        k_t_true=tuple(m.k_t for m in motors),
        k_t_nominal=tuple(m.k_t for m in p.motors),
        nominal=p,
        seed=None if seed is None else int(seed),
    )
