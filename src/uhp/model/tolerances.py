"""The manufacturing tolerances of the UHP (spec §6) and the parameter sets they span.

Spec §6: "The truth robot differs from the nominal one by seeded tolerances: lengths ±0.5 mm,
pulley radii ±0.05 mm, ``k_S`` ±2 %, masses ±5 %, inertias ±10 %, CM offsets ±5 mm, friction
±20 %, ``T0`` ±10 %, ``k_t`` ±5 %, and it has a small unmodelled viscous damping on both
Pantograph coordinates (0.02 N·m·s/rad) that the nominal model does not know."

A rig is built to these tolerances as much as the twin's truth robots are drawn from them, so
they live in the model layer: the estimators' uncertainty
(:func:`uhp.estimators.uncertainty.tolerance_covariance`) and the identification's priors read
them here, and the twin draws its truth robots through :func:`params_from_draws`
(:mod:`uhp.twin.truth`).

Every tolerance is a uniform band; the draws come in the fixed order of :data:`DRAW_ORDER`, each
in ``[-1, 1]``, scaled by the magnitudes of a :class:`Tolerances`, so that setting one
magnitude to zero leaves every other drawn value unchanged (the effect of one tolerance can be
isolated).  Two tolerances need care to keep the set physical (and the
:class:`~uhp.model.params.Params` valid):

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

Each drum has its own motor (:attr:`~uhp.model.params.Params.motors`), deviated by its own draws:
drum 1 by the groups ``drum_inertia``, ``friction``, ``k_t`` and drum 2 by ``drum_inertia_2``,
``friction_2``, ``k_t_2``, appended at the end of :data:`DRAW_ORDER` so that every seed kept
every draw it had before the drums were told apart (drum 2 used to share drum 1's).

The calibration jig's stated accuracy (:data:`JIG_ACCURACY`) is a tolerance of the lab's
equipment, read by the geometry calibration and by the twin's jig alike.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .params import DriveParams, MotorParams, PantographParams, Params

__all__ = [
    "CM_OFFSET_TOL",
    "DEVIATION_NAMES",
    "DRAW_ORDER",
    "FRICTION_REL_TOL",
    "GROUP_TOLERANCE",
    "INERTIA_REL_TOL",
    "JIG_ACCURACY",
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
    "deviation_bands",
    "params_from_draws",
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


#: Stated accuracy of a calibration jig's points, per horizontal axis [m]: each point lies
#: within ``±JIG_ACCURACY`` of its stated position (the twin's jig draws it uniformly).
JIG_ACCURACY = 0.02e-3


def _split(u: np.ndarray) -> dict[str, np.ndarray]:
    out, i = {}, 0
    for name, n in DRAW_ORDER:
        out[name] = u[i : i + n]
        i += n
    return out


def _band(tolerances: Tolerances) -> np.ndarray:
    """The half-width of the band of every draw, (N_DRAWS,) in :data:`DRAW_ORDER`."""
    return np.concatenate(
        [np.full(n, getattr(tolerances, GROUP_TOLERANCE[g]), dtype=float) for g, n in DRAW_ORDER]
    )


def deviation_bands(tolerances: Tolerances = SPEC_TOLERANCES) -> dict[str, float]:
    """The band half-width of every draw, by name (:data:`DEVIATION_NAMES`), in the units of
    :func:`drawn_deviations` (m, or a fraction of the nominal value)."""
    return {name: float(v) for name, v in zip(DEVIATION_NAMES, _band(tolerances), strict=True)}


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


def params_from_draws(
    p: Params, draws: np.ndarray, tolerances: Tolerances = SPEC_TOLERANCES
) -> Params:
    """The parameter set that deviates from ``p`` by the given draws, scaled by their bands.

    Each draw in ``[-1, 1]`` (one per entry of :data:`DRAW_ORDER`) times its band
    (:data:`GROUP_TOLERANCE`) is added to the nominal value: in metres for the lengths, pulley
    radii and ``lcm`` (``d1`` is then reflected at zero), as a fraction of the nominal value for
    ``k_S``, ``T0``, the masses, the principal second moments (module docstring), the two parts
    of ``I_m``, ``B_m``, ``F_c`` and ``k_t``.  Untouched: ``n_max``, ``N_gear``, ``eta_gear``,
    ``c_f``, ``g`` and the workspace.

    Parameters
    ----------
    p : Params
        Nominal parameter set.
    draws : (N_DRAWS,) array_like
        One value in ``[-1, 1]`` per draw; a zero leaves that value nominal, so draws that are
        all zero but one give the set that differs from ``p`` by that one deviation.
    tolerances : Tolerances
        Band half-widths; default :data:`SPEC_TOLERANCES`.

    Returns
    -------
    Params
        Validated.

    Raises
    ------
    uhp.model.params.ParameterError
        If the drawn set is invalid (only possible with tolerances far beyond spec §6).
    """
    u = np.asarray(draws, dtype=float)
    if u.shape != (N_DRAWS,):
        raise ValueError(f"need {N_DRAWS} draws, got shape {u.shape}")
    tol = tolerances
    e = _split(u * _band(tol))  # the drawn deviations, by group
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

    return Params(drive=drive, motors=motors, pantograph=pantograph, workspace=p.workspace)
