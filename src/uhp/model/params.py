"""The UHP parameter set (spec §5): frozen dataclasses, TOML load/dump and validation.

The parameter set is the *model* in Pinocchio's sense: immutable data that every algorithm takes
as its first argument.  It is loaded from a TOML file with the layout of spec §5
(``[drive]``, ``[motor]``, ``[pantograph]``, plus an optional ``[workspace]`` table whose
defaults are the figures of paper §5).  Each drum has its own motor: ``[motor]`` holds
the values the two share, and the optional sub-tables ``[motor.drum1]`` and ``[motor.drum2]``
the values of one drum (drum 1 drives ``q_m1``, drum 2 ``q_m2``).  Two optional annex tables
that :func:`load_params` passes over are written by ``uhp identify``: ``[provenance]`` (the
procedure behind each identified value) and ``[covariance]`` (their standard errors and
correlations); :func:`load_annex` reads them.  An optional ``[sensors]`` table holds a lab's
calibration of the sensors (:class:`~uhp.model.calibration.SensorCalibration`): a sub-table
``[sensors.pot_A]``, ``[sensors.pot_B]`` per calibrated potentiometer with its map's fields
(:meth:`~uhp.model.calibration.PotentiometerMap.to_dict`: ``c``, ``cov`` [m, m²], ``x_lo``,
``x_hi`` [-], ``R`` [m]); a potentiometer without one is uncalibrated, and
:func:`dump_params` writes the table only for a calibrated set, so that an uncalibrated set's
file (``nominal.toml``, and its digest in the C library) is what it was before the table
existed.  :func:`load_params` validates everything and refuses a bad file with a
:class:`ParameterError` that names the parameter and the reason.

All values are SI: m, rad, N, N/m, kg, kg·m², N·m, s.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from .calibration import (
    NO_CALIBRATION,
    POT_TABLES,
    PotentiometerMap,
    SensorCalibration,
    check_potentiometer_map,
)

__all__ = [
    "ANNEX_TABLES",
    "DRUMS",
    "PARAM_UNITS",
    "PLAUSIBLE",
    "DriveParams",
    "MotorParams",
    "PantographParams",
    "ParameterError",
    "Params",
    "WorkspaceParams",
    "check_plausible",
    "derived_quantities",
    "dump_params",
    "load_annex",
    "load_params",
    "nominal",
    "nominal_d1_zero",
    "params_from_dict",
    "params_to_dict",
    "with_motors",
]


class ParameterError(ValueError):
    """A parameter file or value is invalid.

    Attributes
    ----------
    name : str
        Dotted name of the offending parameter, e.g. ``"drive.r_p1"``.
    reason : str
        Why it is refused.
    """

    def __init__(self, name: str, reason: str) -> None:
        self.name = name
        self.reason = reason
        super().__init__(f"{name}: {reason}")


@dataclass(frozen=True)
class DriveParams:
    """SEA drive geometry and springs (spec §2).

    Attributes
    ----------
    l1 : float
        Horizontal distance from ``P0`` to the actuated-pulley centres [m].
    l2 : float
        Horizontal distance from ``P0`` to the idler-pulley centres [m].
    r_p1 : float
        Actuated pulley (drum) radius [m].
    r_p2 : float
        Idler pulley radius [m].
    k_S : tuple of 4 floats
        Spring stiffnesses ``(k_A, k_B, k_C, k_D)`` [N/m].
    n_max : float
        Spring stroke: a spring is over range when ``|n| > n_max`` [m].
    T0 : float
        Cable pretension at rest [N]; ``T0 = 0`` reproduces the paper's printed form.
    """

    l1: float
    l2: float
    r_p1: float
    r_p2: float
    k_S: tuple[float, float, float, float]
    n_max: float
    T0: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_S", _frozen(self.k_S))


#: The drums, in the order of ``q_m``: ``Params.motors[j]`` drives ``q_m{j+1}`` (spec §2).
DRUMS: tuple[str, str] = ("drum1", "drum2")


@dataclass(frozen=True)
class MotorParams:
    """One drum's motor, gearhead and drum, referred to the drum (Eq 19, spec §2).

    Attributes
    ----------
    J_rotor : float
        Rotor inertia [kg·m²].
    N_gear : float
        Gear ratio (motor turns per drum turn) [-].
    eta_gear : float
        Gearhead efficiency, in ``(0, 1]`` [-].
    k_t : float
        Motor torque constant [N·m/A].
    I_m : float
        Total inertia at the drum, ``N²(J_rotor + J_gear) + J_drum`` [kg·m²].
    B_m : float
        Viscous friction at the drum [N·m·s/rad].
    F_c : float
        Coulomb friction at the drum [N·m].
    c_f : float
        Slope of the ``tanh`` friction model (the paper's ``beta_j``) [s/rad].
    """

    J_rotor: float
    N_gear: float
    eta_gear: float
    k_t: float
    I_m: float
    B_m: float
    F_c: float
    c_f: float


@dataclass(frozen=True)
class PantographParams:
    """Pantograph geometry and bodies (spec §3, §5).

    Attributes
    ----------
    l3, l4, d1, l6, l7, l8, l9, l10 : float
        Lengths of spec §3 [m]: ``l3`` ``P_Tr``–``P_E``; ``l4`` ``P_E`` to the slider base;
        ``d1`` slider extension (locked); ``l6`` slider base (+d1) to ``P_G``; ``l7`` slider
        base (+d1) to ``P_Cn``; ``l8`` transverse bar ``P_H``–``P_G``; ``l9`` parallel bar
        ``P_I``–``P_H``; ``l10`` ``P_E`` to ``P_I`` along ``+y``.
    g : float
        Gravitational acceleration [m/s²].
    m : tuple of 5 floats
        Masses of E1..E5 [kg].
    lcm : tuple of 5 floats
        Centre-of-mass distances of E1..E5 as described in spec §5 [m].
    I_E : tuple of 5 (axial, in-plane, normal) triples
        Principal inertias about each body's centre of mass [kg·m²].
    """

    l3: float
    l4: float
    d1: float
    l6: float
    l7: float
    l8: float
    l9: float
    l10: float
    g: float
    m: tuple[float, float, float, float, float]
    lcm: tuple[float, float, float, float, float]
    I_E: tuple[tuple[float, float, float], ...]

    def __post_init__(self) -> None:
        for name in ("m", "lcm", "I_E"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True)
class WorkspaceParams:
    """Workspace and force range (paper §5; optional table, these are the defaults).

    Attributes
    ----------
    r_Cn : float
        Radius of the horizontal disc the contact point ``P_Cn`` may move in [m].
    K_Cn_max : float
        Largest contact impedance for safe operation [N/m]; with ``r_Cn`` it sets the contact
        force range ``|F_Cn| <= K_Cn_max·r_Cn``.
    """

    r_Cn: float = 0.150
    K_Cn_max: float = 400.0


@dataclass(frozen=True)
class Params:
    """The complete UHP parameter set, validated on construction.

    Build it with :func:`load_params`, :func:`params_from_dict`, :func:`nominal`, or
    :func:`dataclasses.replace` on an existing set; an invalid combination raises
    :class:`ParameterError` at once, so no algorithm ever sees one.  ``motors`` holds one
    :class:`MotorParams` per drum, in the order of :data:`DRUMS` (:func:`with_motors` changes
    them).  ``sensors`` is the sensors' calibration (the potentiometers' maps; default none:
    the datasheet's sensors).
    """

    drive: DriveParams
    motors: tuple[MotorParams, MotorParams]
    pantograph: PantographParams
    workspace: WorkspaceParams = WorkspaceParams()
    sensors: SensorCalibration = NO_CALIBRATION

    def __post_init__(self) -> None:
        _validate(self)

    # Derived quantities (spec §3, §5). Properties, so they can never disagree with the data.
    @property
    def L_G(self) -> float:
        """``P_E`` to ``P_G`` along the actuated bar, ``l4 + d1 + l6`` [m]."""
        pp = self.pantograph
        return pp.l4 + pp.d1 + pp.l6

    @property
    def L_C(self) -> float:
        """``P_E`` to ``P_Cn`` along the actuated bar, ``l4 + d1 + l7`` [m] (Eq 29)."""
        pp = self.pantograph
        return pp.l4 + pp.d1 + pp.l7

    @property
    def c(self) -> float:
        """Pantograph ratio ``c = L_C / l3`` [-]: ``P_Cn = -c·P_Tr + (0, 0, l3 + L_C)``."""
        return self.L_C / self.pantograph.l3

    @property
    def r_Tr_max(self) -> float:
        """Workspace radius at ``P_Tr`` (horizontal), ``r_Cn / c`` [m]."""
        return self.workspace.r_Cn / self.c

    @property
    def F_Cn_max(self) -> float:
        """Contact force range ``K_Cn_max · r_Cn`` [N]."""
        return self.workspace.K_Cn_max * self.workspace.r_Cn

    @property
    def F_Tr_max(self) -> float:
        """Transmission force range ``c · F_Cn_max`` [N]."""
        return self.c * self.F_Cn_max

    def validated(self) -> Params:
        """Return ``self`` (validation already ran on construction); kept for chaining."""
        return self


#: SI unit of every parameter, by dotted name (for display and documentation).
PARAM_UNITS: dict[str, str] = {
    "drive.l1": "m", "drive.l2": "m", "drive.r_p1": "m", "drive.r_p2": "m",
    "drive.k_S": "N/m", "drive.n_max": "m", "drive.T0": "N",
    "motor.J_rotor": "kg m^2", "motor.N_gear": "-", "motor.eta_gear": "-",
    "motor.k_t": "N m/A", "motor.I_m": "kg m^2", "motor.B_m": "N m s/rad",
    "motor.F_c": "N m", "motor.c_f": "s/rad",
    "pantograph.l3": "m", "pantograph.l4": "m", "pantograph.d1": "m", "pantograph.l6": "m",
    "pantograph.l7": "m", "pantograph.l8": "m", "pantograph.l9": "m", "pantograph.l10": "m",
    "pantograph.g": "m/s^2", "pantograph.m": "kg", "pantograph.lcm": "m",
    "pantograph.I_E": "kg m^2",
    "workspace.r_Cn": "m", "workspace.K_Cn_max": "N/m",
}  # fmt: skip


#: Plausible range of every parameter in SI, by dotted name: ``(low, high, units)``, where
#: ``units`` are ``(unit, factor to SI)`` a value outside the range was probably given in (the
#: first whose conversion lands in the range is named).  A parameter file with a value outside
#: its range is refused (:func:`params_from_dict`), naming the parameter and that unit.  The
#: ranges are wide (a UHP-like robot of any sensible build fits) but exclude a factor 1000 on
#: the nominal set of spec §5.  Arrays are checked element by element.  See docs/logs.md.
PLAUSIBLE: dict[str, tuple[float, float, tuple[tuple[str, float], ...]]] = {
    **{f"drive.{n}": (1e-3, 2.0, (("mm", 1e-3),)) for n in ("l1", "l2")},
    **{f"drive.{n}": (1e-3, 0.2, (("mm", 1e-3),)) for n in ("r_p1", "r_p2")},
    "drive.n_max": (1e-3, 0.5, (("mm", 1e-3),)),
    "drive.k_S": (100.0, 1e6, (("N/mm", 1e3), ("kN/m", 1e3))),
    "drive.T0": (0.0, 5000.0, (("mN", 1e-3),)),
    "motor.J_rotor": (1e-9, 1e-2, (("g cm^2", 1e-7), ("kg mm^2", 1e-6))),
    "motor.N_gear": (1.0, 1000.0, ()),
    "motor.eta_gear": (0.05, 1.0, (("%", 1e-2),)),
    "motor.k_t": (1e-3, 5.0, (("mN m/A", 1e-3),)),
    "motor.I_m": (1e-6, 10.0, (("g cm^2", 1e-7), ("kg mm^2", 1e-6))),
    "motor.B_m": (0.0, 10.0, (("mN m s/rad", 1e-3),)),
    "motor.F_c": (0.0, 20.0, (("mN m", 1e-3),)),
    "motor.c_f": (0.1, 1e5, ()),
    **{
        f"pantograph.{n}": (1e-3, 2.0, (("mm", 1e-3),))
        for n in ("l3", "l4", "l6", "l7", "l8", "l9", "l10")
    },
    "pantograph.d1": (0.0, 1.0, (("mm", 1e-3),)),
    "pantograph.g": (0.0, 20.0, (("mm/s^2", 1e-3),)),
    "pantograph.m": (0.0, 50.0, (("g", 1e-3),)),
    "pantograph.lcm": (0.0, 2.0, (("mm", 1e-3),)),
    "pantograph.I_E": (0.0, 10.0, (("kg mm^2", 1e-6), ("g cm^2", 1e-7))),
    "workspace.r_Cn": (1e-3, 2.0, (("mm", 1e-3),)),
    "workspace.K_Cn_max": (1.0, 1e6, (("N/mm", 1e3),)),
}


def check_plausible(p: Params) -> None:
    """Refuse a parameter set with a value outside :data:`PLAUSIBLE` (wrong units, mostly).

    Raises
    ------
    ParameterError
        Naming the parameter, its value, the plausible SI range and the unit it probably is in.
    """
    _plausible_sections({sec: getattr(p, _ATTRIBUTE.get(sec, sec)) for sec in _SECTIONS})


def _plausible_sections(sections: Mapping[str, Any], guessed_only: bool = False) -> None:
    """:func:`check_plausible` on the sections of a set; ``guessed_only``: only values whose
    probable unit is known (to explain a failure of :class:`Params`' own checks)."""
    for name, (lo, hi, units) in PLAUSIBLE.items():
        sec, key = name.split(".")
        for prefix, obj in _section_objects(sec, sections[sec]):
            for v in _flatten(getattr(obj, key)):
                if lo <= v <= hi:
                    continue
                unit = PARAM_UNITS[name]
                guess = next((u for u, f in units if lo <= v * f <= hi), None)
                if guessed_only and guess is None:
                    continue
                hint = f"; probably in {guess}" if guess else ""
                raise ParameterError(
                    f"{prefix}.{key}",
                    f"{v!r} {unit} is implausible in SI (expected {lo:g} to {hi:g} {unit}){hint}",
                )


# ---------------------------------------------------------------------------------------------
# validation


def _check(cond: bool, name: str, reason: str) -> None:
    if not cond:
        raise ParameterError(name, reason)


def _motor_tables(motors: Any) -> list[tuple[str, MotorParams]]:
    """``(dotted prefix, motor)`` of each distinct motor: ``("motor", m)`` when both drums
    have the same one, else one ``("motor.drumJ", m)`` per drum (the names errors report)."""
    if motors[0] == motors[1]:
        return [("motor", motors[0])]
    return [(f"motor.{drum}", m) for drum, m in zip(DRUMS, motors, strict=True)]


def _section_objects(sec: str, obj: Any) -> list[tuple[str, Any]]:
    """The dataclasses of one section with their dotted prefixes (two for the motors)."""
    return _motor_tables(obj) if sec == "motor" else [(sec, obj)]


def _check_motors(motors: Any) -> None:
    ok = (
        isinstance(motors, tuple)
        and len(motors) == len(DRUMS)
        and all(isinstance(m, MotorParams) for m in motors)
    )
    _check(ok, "motor", f"need one MotorParams per drum ({len(DRUMS)}), got {motors!r}")


def _validate_motor(prefix: str, mo: MotorParams) -> None:
    for name in ("J_rotor", "N_gear", "k_t", "I_m", "c_f"):
        v = getattr(mo, name)
        _check(v > 0, f"{prefix}.{name}", f"must be positive, got {v!r}")
    _check(
        0 < mo.eta_gear <= 1,
        f"{prefix}.eta_gear",
        f"efficiency must be in (0, 1], got {mo.eta_gear!r}",
    )
    for name in ("B_m", "F_c"):
        v = getattr(mo, name)
        _check(v >= 0, f"{prefix}.{name}", f"friction cannot be negative, got {v!r}")
    rotor_at_drum = mo.N_gear**2 * mo.J_rotor
    _check(
        mo.I_m >= rotor_at_drum,
        f"{prefix}.I_m",
        f"drum inertia {mo.I_m!r} kg m^2 is below the rotor alone referred to the drum, "
        f"N_gear^2 * J_rotor = {rotor_at_drum:.4g} kg m^2",
    )


#: [m] Plausible range ``R`` of a potentiometer map (:func:`_validate_sensors`): a linear
#: potentiometer of a cable drive spans millimetres to a metre; a map in mm has ``R = 30``.
POT_RANGE_PLAUSIBLE = (1e-3, 1.0)


def _validate_sensors(cal: Any) -> None:
    """The sensors' calibration: each calibrated potentiometer's map is plausible
    (:func:`~uhp.model.calibration.check_potentiometer_map`, a range ``R`` in SI)."""
    _check(
        isinstance(cal, SensorCalibration),
        "sensors",
        f"must be a SensorCalibration, got {type(cal).__name__}",
    )
    lo, hi = POT_RANGE_PLAUSIBLE
    for name, pmap, calibrated in zip(POT_TABLES, cal.pot, cal.calibrated, strict=True):
        if not calibrated:
            continue
        hint = "; probably in mm" if lo <= pmap.R * 1e-3 <= hi else ""
        _check(
            lo <= pmap.R <= hi,
            f"sensors.{name}.R",
            f"{pmap.R!r} m is implausible in SI (expected {lo:g} to {hi:g} m){hint}",
        )
        try:
            check_potentiometer_map(pmap)
        except ValueError as exc:
            raise ParameterError(f"sensors.{name}", str(exc)) from None


def _validate(p: Params) -> None:
    _check_motors(p.motors)
    _validate_sensors(p.sensors)
    d, pp, ws = p.drive, p.pantograph, p.workspace
    for sec in _SECTIONS:
        for prefix, obj in _section_objects(sec, getattr(p, _ATTRIBUTE.get(sec, sec))):
            for f in fields(obj):
                v = getattr(obj, f.name)
                _check(
                    all(math.isfinite(x) for x in _flatten(v)),
                    f"{prefix}.{f.name}",
                    f"must be finite, got {v!r}",
                )

    for name in ("l1", "l2", "r_p1", "r_p2", "n_max"):
        v = getattr(d, name)
        _check(v > 0, f"drive.{name}", f"length must be positive, got {v!r} m")
    for i, k in enumerate(d.k_S):
        _check(k > 0, f"drive.k_S[{i}]", f"spring stiffness must be positive, got {k!r} N/m")
    _check(d.T0 >= 0, "drive.T0", f"pretension cannot be negative, got {d.T0!r} N")
    for name in ("l3", "l4", "l6", "l7", "l8", "l9", "l10"):
        v = getattr(pp, name)
        _check(v > 0, f"pantograph.{name}", f"length must be positive, got {v!r} m")
    _check(pp.d1 >= 0, "pantograph.d1", f"slider extension cannot be negative, got {pp.d1!r} m")
    _check(pp.g >= 0, "pantograph.g", f"gravity cannot be negative, got {pp.g!r} m/s^2")
    for i, mi in enumerate(pp.m):
        _check(mi >= 0, f"pantograph.m[{i}]", f"mass of E{i + 1} cannot be negative, got {mi!r} kg")
    for i, inertia in enumerate(pp.I_E):
        _check(
            all(v > 0 for v in inertia),
            f"pantograph.I_E[{i}]",
            f"inertia of E{i + 1} is not positive definite: principal values {inertia!r} kg m^2",
        )
        a, b, c = inertia
        _check(
            a + b >= c and b + c >= a and a + c >= b,
            f"pantograph.I_E[{i}]",
            f"principal inertias of E{i + 1} {inertia!r} violate the triangle inequality "
            "(no rigid body has them)",
        )
    for prefix, mo in _motor_tables(p.motors):
        _validate_motor(prefix, mo)
    _check(ws.r_Cn > 0, "workspace.r_Cn", f"workspace radius must be positive, got {ws.r_Cn!r} m")
    _check(ws.K_Cn_max > 0, "workspace.K_Cn_max", f"must be positive, got {ws.K_Cn_max!r} N/m")

    # Geometry that must hold over the whole workspace.
    r_tr = p.r_Tr_max
    _check(
        r_tr < pp.l3,
        "workspace.r_Cn",
        f"workspace radius {ws.r_Cn} m needs P_Tr at {r_tr:.4g} m from the axis, beyond the "
        f"sphere of radius l3 = {pp.l3} m",
    )
    # Tangent points exist only outside the pulleys; the workspace edge is the closest approach
    # (the in-plane distance to a pulley centre is at least l - r_Tr_max).
    for lname, rname in (("l1", "r_p1"), ("l2", "r_p2")):
        ldist, rad = getattr(d, lname), getattr(d, rname)
        _check(
            rad < ldist,
            f"drive.{rname}",
            f"pulley radius {rad} m is not smaller than its distance {lname} = {ldist} m",
        )
        _check(
            rad < ldist - r_tr,
            f"drive.{rname}",
            f"pulley radius {rad} m reaches into the workspace: {lname} - r_Tr_max = "
            f"{ldist - r_tr:.4g} m",
        )
    # The four-bar closes iff |l9 - l8| < |P_G - P_I| < l8 + l9.  |P_G - P_I|^2 =
    # L_G^2 + l10^2 - 2 L_G l10 sin(phi1) is monotonic in sin(phi1), so the two extreme phi1 of
    # the workspace (|y_Tr| <= r_Tr_max) decide for every pose in between.
    s_max = r_tr / pp.l3
    for s in (-s_max, s_max):
        dist = math.sqrt(p.L_G**2 + pp.l10**2 - 2.0 * p.L_G * pp.l10 * s)
        phi1_deg = math.degrees(math.asin(s))
        _check(
            abs(pp.l9 - pp.l8) < dist < pp.l8 + pp.l9,
            "pantograph.l8",
            f"the four-bar cannot close at phi1 = {phi1_deg:.2f} deg inside the workspace: "
            f"|P_G - P_I| = {dist:.4g} m is outside (|l9 - l8|, l8 + l9) = "
            f"({abs(pp.l9 - pp.l8):.4g}, {pp.l8 + pp.l9:.4g}) m",
        )


def with_motors(p: Params, drum: int | None = None, **changes: float) -> Params:
    """``p`` with ``changes`` to the motor of drum ``drum`` (0 or 1), or of both if None.

    Raises
    ------
    ParameterError
        If the changed set is invalid.
    """
    drums = range(len(DRUMS)) if drum is None else (drum,)
    motors = tuple(
        dataclasses.replace(m, **changes) if j in drums else m for j, m in enumerate(p.motors)
    )
    return dataclasses.replace(p, motors=motors)


def _frozen(v: Any) -> Any:
    """Nested lists/arrays to nested tuples of float, so a parameter set stays immutable."""
    if isinstance(v, str | bytes) or not hasattr(v, "__iter__"):
        return v
    return tuple(_frozen(x) for x in v)


def _flatten(v: Any) -> list[float]:
    if isinstance(v, tuple):
        out: list[float] = []
        for x in v:
            out.extend(_flatten(x))
        return out
    return [v]


# ---------------------------------------------------------------------------------------------
# dict / TOML conversion

_SECTIONS: dict[str, type] = {
    "drive": DriveParams,
    "motor": MotorParams,
    "pantograph": PantographParams,
    "workspace": WorkspaceParams,
}
#: The attribute of :class:`Params` that holds a section, where it differs from its name.
_ATTRIBUTE = {"motor": "motors"}
_SHAPES: dict[str, tuple[int, ...]] = {
    "drive.k_S": (4,),
    "pantograph.m": (5,),
    "pantograph.lcm": (5,),
    "pantograph.I_E": (5, 3),
}
_OPTIONAL_SECTIONS = {"workspace"}
#: The optional table of the sensors' calibration (module docstring), read apart from the
#: sections: its sub-tables are maps, not parameters.
SENSORS_TABLE = "sensors"
#: Top-level tables a parameter file may carry beside the parameters (module docstring).
ANNEX_TABLES = ("provenance", "covariance")


def _as_number(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ParameterError(name, f"must be a number, got {v!r}")
    return float(v)


def _as_array(name: str, v: Any, shape: tuple[int, ...]) -> tuple:
    if not isinstance(v, list | tuple) or len(v) != shape[0]:
        raise ParameterError(name, f"must be a list of {shape[0]} values, got {v!r}")
    if len(shape) == 1:
        return tuple(_as_number(f"{name}[{i}]", x) for i, x in enumerate(v))
    return tuple(_as_array(f"{name}[{i}]", x, shape[1:]) for i, x in enumerate(v))


def _build_section(sec: str, cls: type, table: Any, prefix: str | None = None) -> Any:
    """One section's dataclass from its table; errors name ``prefix.key`` (``sec.key``)."""
    prefix = prefix or sec
    if not isinstance(table, Mapping):
        raise ParameterError(prefix, "must be a table")
    names = [f.name for f in fields(cls)]
    for key in table:
        if key not in names:
            raise ParameterError(f"{prefix}.{key}", f"unknown key (expected one of {names})")
    kwargs: dict[str, Any] = {}
    for f in fields(cls):
        full, name = f"{sec}.{f.name}", f"{prefix}.{f.name}"
        if f.name not in table:
            if sec in _OPTIONAL_SECTIONS:
                continue  # dataclass default
            raise ParameterError(name, "missing key")
        v = table[f.name]
        kwargs[f.name] = (
            _as_array(name, v, _SHAPES[full]) if full in _SHAPES else _as_number(name, v)
        )
    return cls(**kwargs)


def _build_motors(table: Any) -> tuple[MotorParams, MotorParams]:
    """The two drums' motors from ``[motor]``: its values, overridden per drum by the
    sub-tables ``[motor.drum1]``, ``[motor.drum2]``."""
    if not isinstance(table, Mapping):
        raise ParameterError("motor", "must be a table")
    shared = {k: v for k, v in table.items() if not isinstance(v, Mapping)}
    for key, v in table.items():
        if isinstance(v, Mapping) and key not in DRUMS:
            raise ParameterError(f"motor.{key}", f"unknown sub-table (expected one of {DRUMS})")
    motors = []
    for drum in DRUMS:
        own = table.get(drum, {})
        if not isinstance(own, Mapping):
            raise ParameterError(f"motor.{drum}", "must be a table")
        prefix = f"motor.{drum}" if own else "motor"
        motors.append(_build_section("motor", MotorParams, {**shared, **own}, prefix))
    return motors[0], motors[1]


def _build_sensors(table: Any) -> SensorCalibration:
    """The sensors' calibration from ``[sensors]``: a map per ``[sensors.pot_X]`` sub-table,
    the identity (uncalibrated) where it is absent."""
    if not isinstance(table, Mapping):
        raise ParameterError(SENSORS_TABLE, "must be a table")
    for key in table:
        if key not in POT_TABLES:
            raise ParameterError(
                f"{SENSORS_TABLE}.{key}", f"unknown key (expected one of {list(POT_TABLES)})"
            )
    maps = []
    for name in POT_TABLES:
        if name not in table:
            maps.append(PotentiometerMap())
            continue
        try:
            maps.append(PotentiometerMap.from_dict(table[name]))
        except ValueError as exc:
            raise ParameterError(f"{SENSORS_TABLE}.{name}", str(exc)) from None
    return SensorCalibration(pot=(maps[0], maps[1]))


def params_from_dict(data: Mapping[str, Any]) -> Params:
    """Build and validate a :class:`Params` from a nested mapping with the TOML layout.

    Beyond the constraints of :class:`Params`, every value must be plausible in SI
    (:data:`PLAUSIBLE`, :func:`check_plausible`), which catches a file in mm, g or N/mm.  The
    annex tables (:data:`ANNEX_TABLES`) are passed over; :func:`load_annex` reads them.

    Raises
    ------
    ParameterError
        On an unknown or missing section or key, a value of the wrong type or shape, a
        violated constraint, or an implausible value; the message names the parameter.
    """
    for sec in data:
        if sec not in _SECTIONS and sec not in ANNEX_TABLES and sec != SENSORS_TABLE:
            expected = sorted([*_SECTIONS, SENSORS_TABLE])
            raise ParameterError(sec, f"unknown section (expected one of {expected})")
    built: dict[str, Any] = {}
    for sec, cls in _SECTIONS.items():
        if sec not in data:
            if sec in _OPTIONAL_SECTIONS:
                built[sec] = cls()
                continue
            raise ParameterError(sec, "missing section")
        built[sec] = (
            _build_motors(data[sec]) if sec == "motor" else _build_section(sec, cls, data[sec])
        )
    sensors = _build_sensors(data.get(SENSORS_TABLE, {}))
    try:
        p = Params(**{_ATTRIBUTE.get(sec, sec): v for sec, v in built.items()}, sensors=sensors)
    except ParameterError:
        _plausible_sections(built, guessed_only=True)  # a wrong unit explains it better
        raise
    check_plausible(p)
    return p


def _motors_to_dict(motors: tuple[MotorParams, MotorParams]) -> dict[str, Any]:
    """``[motor]``: the values both drums share, then a sub-table per drum for the rest."""
    names = [f.name for f in fields(MotorParams)]
    values = [{n: getattr(m, n) for n in names} for m in motors]
    table: dict[str, Any] = {n: values[0][n] for n in names if values[0][n] == values[1][n]}
    for drum, v in zip(DRUMS, values, strict=True):
        own = {n: x for n, x in v.items() if n not in table}
        if own:
            table[drum] = own
    return table


def params_to_dict(p: Params) -> dict[str, dict[str, Any]]:
    """The parameter set as a nested dict with the TOML layout (tuples become lists); the
    ``sensors`` table only for a calibrated set, with a sub-table per calibrated potentiometer."""

    def conv(v: Any) -> Any:
        return [conv(x) for x in v] if isinstance(v, tuple) else v

    out: dict[str, dict[str, Any]] = {}
    for sec in _SECTIONS:
        obj = getattr(p, _ATTRIBUTE.get(sec, sec))
        if sec == "motor":
            out[sec] = _motors_to_dict(obj)
        else:
            out[sec] = {f.name: conv(getattr(obj, f.name)) for f in fields(obj)}
    cal = p.sensors
    if cal.is_calibrated:
        out[SENSORS_TABLE] = {
            name: pmap.to_dict()
            for name, pmap, on in zip(POT_TABLES, cal.pot, cal.calibrated, strict=True)
            if on
        }
    return out


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ParameterError(str(path), f"cannot read file: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ParameterError(str(path), f"not a UTF-8 text file (byte {exc.start})") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(str(path), f"not valid TOML: {exc}") from exc


def load_params(path: str | Path) -> Params:
    """Load and validate a parameter file (TOML, spec §5 layout).

    Raises
    ------
    ParameterError
        The file cannot be read or parsed (``name`` is the path), or a parameter is invalid.
    """
    return params_from_dict(_read_toml(Path(path)))


def _toml_value(v: Any) -> str:
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(v))


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").isalnum() else _toml_value(k)


def _toml_table(name: str, table: Mapping[str, Any]) -> list[str]:
    """``[name]`` with its values, then its sub-tables as ``[name.sub]``."""
    lines = [f"[{name}]"]
    lines.extend(
        f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, Mapping)
    )
    lines.append("")
    for k, v in table.items():
        if isinstance(v, Mapping):
            lines.extend(_toml_table(f"{name}.{_toml_key(k)}", v))
    return lines


def dump_params(p: Params, annex: Mapping[str, Mapping[str, Any]] | None = None) -> str:
    """The parameter set as TOML text that :func:`load_params` reads back to an equal set.

    ``annex`` adds the tables of :data:`ANNEX_TABLES` (strings, numbers, lists of numbers),
    which :func:`load_annex` reads back.
    """
    lines: list[str] = []
    for sec, table in params_to_dict(p).items():
        lines.extend(_toml_table(sec, table))
    for name, table in (annex or {}).items():
        if name not in ANNEX_TABLES:
            raise ValueError(f"unknown annex table {name!r} (expected one of {ANNEX_TABLES})")
        lines.extend(_toml_table(name, table))
    return "\n".join(lines)


def load_annex(path: str | Path) -> dict[str, dict[str, Any]]:
    """The annex tables of a parameter file (:data:`ANNEX_TABLES`), empty where absent.

    Raises
    ------
    ParameterError
        The file cannot be read or parsed, or an annex entry is not a table.
    """
    data = _read_toml(Path(path))
    out: dict[str, dict[str, Any]] = {}
    for name in ANNEX_TABLES:
        table = data.get(name, {})
        if not isinstance(table, Mapping):
            raise ParameterError(name, "must be a table")
        out[name] = dict(table)
    return out


def _load_packaged(name: str) -> Params:
    text = resources.files("uhp.data").joinpath(name).read_text(encoding="utf-8")
    return params_from_dict(tomllib.loads(text))


def nominal() -> Params:
    """The nominal parameter set of spec §5 (shipped as ``uhp/data/nominal.toml``)."""
    return _load_packaged("nominal.toml")


def nominal_d1_zero() -> Params:
    """The ``d1 = 0`` variant of spec §5 (``l7 = 0.34`` keeps ``c = 3.2``): a parallelogram."""
    return _load_packaged("nominal_d1_zero.toml")


def derived_quantities(p: Params) -> dict[str, tuple[float, str, str]]:
    """Quantities derived from the parameter set, for display: ``name -> (value, unit, what)``."""
    pp, d = p.pantograph, p.drive
    tilt = math.asin(p.r_Tr_max / pp.l3)
    return {
        "c": (p.c, "-", "Pantograph ratio L_C / l3 (P_Cn = -c P_Tr + const)"),
        "L_G": (p.L_G, "m", "P_E to P_G, l4 + d1 + l6"),
        "L_C": (p.L_C, "m", "P_E to P_Cn, l4 + d1 + l7"),
        "r_Cn_max": (p.workspace.r_Cn, "m", "workspace radius at P_Cn"),
        "r_Tr_max": (p.r_Tr_max, "m", "workspace radius at P_Tr"),
        "tilt_max": (tilt, "rad", "largest bar tilt in the workspace"),
        "z_Tr_max": (pp.l3 * (1.0 - math.cos(tilt)), "m", "largest z_Tr in the workspace"),
        "F_S_max": (max(d.k_S) * d.n_max, "N", "spring force range +-k n_max"),
        "T_min": (d.T0 - max(d.k_S) * d.n_max, "N", "lowest tension inside the stroke"),
        "F_Cn_max": (p.F_Cn_max, "N", "contact force range K_Cn_max r_Cn"),
        "F_Tr_max": (p.F_Tr_max, "N", "transmission force range c F_Cn_max"),
        "tau_m_per_A": (
            p.motors[0].N_gear * p.motors[0].eta_gear * p.motors[0].k_t,
            "N m/A",
            "drum torque per motor ampere N eta k_t (drum 1)",
        ),
    }
