"""Grey-box identification of the UHP's parameters from logs.

* :mod:`uhp.identify.motor`: Eq 19 per drum (``I_m``, ``B_m``, ``F_c``, ``c_f``), the torque
  gain and the drum radius, from logs with the Pantograph locked at ``P0``.
* :mod:`uhp.identify.pantograph`: the Pantograph's base inertial parameters (regressor form),
  from logs with the handle's force sensor, and a physically consistent parameter set.
* :mod:`uhp.identify.scales`: the absolute scales (force-sensor gains, each drum's spring sum,
  ``T0``) from known-weights and tension-meter logs, which the two fits above cannot separate.
* :mod:`uhp.identify.unhooked`: the Pantograph's gravity and inertia from logs with the
  drive's cables unhooked (no pretension), the pose from the inclinometer.
* :mod:`uhp.identify.potentiometer`: each potentiometer's static nonlinearity (its pinned map)
  from a slow sweep of each drum in turn with the Pantograph locked, against the encoders.
* :mod:`uhp.identify.geometry`: the lengths and pulley radii that ``P_Cn`` is sensitive to,
  from logs with a position reference (the inclinometer over a sweep, a calibration jig).
* :func:`identify_logs`: all of them, from a list of logs sorted by kind, each validated on a
  log (or the part of one) not used for fitting; this is what ``uhp identify`` runs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..model.calibration import SensorCalibration
from ..model.params import Params
from .geometry import GeometryCalibration, identify_geometry, is_jig_log
from .motor import (
    LOCKED_RMS,
    IdentificationError,
    MotorIdentification,
    apply_motor,
    identify_motor,
    is_locked,
    validate_motor,
)
from .pantograph import (
    PantographIdentification,
    apply_pantograph,
    identify_pantograph,
    validate_pantograph,
)
from .potentiometer import PotentiometerMaps, is_pot_sweep, potentiometer_maps
from .scales import (
    ScaleIdentification,
    apply_scales,
    correct_force,
    identify_scales,
    is_tension_log,
    is_weight_log,
    torque_constant_se,
)
from .unhooked import UnhookedIdentification, identify_unhooked, is_unhooked_log

__all__ = [
    "KINDS",
    "LOCKED_RMS",
    "GeometryCalibration",
    "IdentificationError",
    "IdentifyResult",
    "MotorIdentification",
    "PantographIdentification",
    "PotentiometerMaps",
    "ScaleIdentification",
    "UnhookedIdentification",
    "annex",
    "geometry_logs",
    "identify_logs",
    "is_locked",
    "is_pot_sweep",
    "stages",
]

#: What :func:`identify_logs` can identify, in the order it does.
KINDS = ("potentiometers", "motor", "geometry", "pantograph")

#: Fraction of a single log used for fitting when no second log of its kind is given; the
#: rest validates.
FIT_FRACTION = 0.7


@dataclass
class IdentifyResult:
    """What :func:`identify_logs` found, and the parameter set it makes."""

    params: Params
    motor: MotorIdentification | None = None
    pantograph: PantographIdentification | None = None
    scales: ScaleIdentification | None = None
    unhooked: UnhookedIdentification | None = None
    T0: float = math.nan  #: [N] the set's pretension when a procedure measured it
    T0_se: float = math.nan  #: [N] its standard error
    geometry: GeometryCalibration | None = None
    #: the potentiometers' maps from a sweep (:func:`~uhp.identify.potentiometer.
    #: potentiometer_maps`), also in ``params.sensors``
    potentiometers: PotentiometerMaps | None = None
    validation: dict[str, dict[str, float]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _split(
    logs: list[tuple[str, pd.DataFrame]],
) -> tuple[tuple[str, pd.DataFrame], tuple[str, pd.DataFrame]]:
    """Fit on the first log, validate on the second; one log: its first 70 % and the rest."""
    if len(logs) >= 2:
        return logs[0], logs[1]
    name, log = logs[0]
    n = int(FIT_FRACTION * len(log))
    return (f"{name} [first {FIT_FRACTION:.0%}]", log.iloc[:n].reset_index(drop=True)), (
        f"{name} [last {1 - FIT_FRACTION:.0%}]",
        log.iloc[n:].reset_index(drop=True),
    )


def _split_many(
    logs: list[tuple[str, pd.DataFrame]],
) -> tuple[list[tuple[str, pd.DataFrame]], tuple[str, pd.DataFrame]]:
    """Fit on every log but the last, validate on the last; one log: as :func:`_split`."""
    if len(logs) >= 2:
        return logs[:-1], logs[-1]
    fit, val = _split(logs)
    return [fit], val


def geometry_logs(
    logs: list[tuple[str, pd.DataFrame]], p: Params
) -> list[tuple[str, pd.DataFrame]]:
    """The logs with a position reference, for :func:`~uhp.identify.geometry.identify_geometry`:
    calibration-jig logs (:func:`~uhp.identify.geometry.is_jig_log`) and logs with the
    inclinometer and a free Pantograph (not :func:`is_locked`)."""
    return [
        (n, g)
        for n, g in logs
        if is_jig_log(g) or ({"incl_x", "incl_y"} <= set(g.columns) and not is_locked(g, p))
    ]


def stages(
    what: str | Collection[str], logs: list[tuple[str, pd.DataFrame]], p: Params
) -> set[str]:
    """The stages of :data:`KINDS` that :func:`identify_logs` runs for ``what`` on ``logs``:
    ``"all"`` is the motors and the Pantograph, the geometry when a jig log is given and the
    potentiometers when a sweep log is (:func:`~uhp.identify.potentiometer.is_pot_sweep`,
    with the prior set ``p``)."""
    if isinstance(what, str) and what == "all":
        jig = any(is_jig_log(g) for _, g in logs)
        sweep = any(is_pot_sweep(g, p) for _, g in logs)
        return (
            {"motor", "pantograph"}
            | ({"geometry"} if jig else set())
            | ({"potentiometers"} if sweep else set())
        )
    kinds = {what} if isinstance(what, str) else set(what)
    if not kinds or not kinds <= set(KINDS):
        raise ValueError(f"what must be all or some of {', '.join(KINDS)}, got {what!r}")
    return kinds


def _procedure(log: pd.DataFrame) -> bool:
    return is_weight_log(log) or is_tension_log(log) or is_unhooked_log(log)


def _sort(logs: list[tuple[str, pd.DataFrame]], p: Params) -> tuple[list, ...]:
    """The logs by kind: locked, with the force sensor, known weights, tension meter, cables
    unhooked, potentiometer sweeps.  A sweep is locked too, but is no motor excitation (slow,
    one drum at a time: no inertia, one speed) and stays out of the locked logs: the motor fit
    and its validation are those of the motor logs alone."""
    sweeps = [(n, g) for n, g in logs if is_pot_sweep(g, p)]
    logs = [(n, g) for n, g in logs if not any(g is s for _, s in sweeps)]  # (by identity)
    weights = [(n, g) for n, g in logs if is_weight_log(g)]
    tension = [(n, g) for n, g in logs if is_tension_log(g) and not is_weight_log(g)]
    unhooked = [(n, g) for n, g in logs if is_unhooked_log(g) and not is_weight_log(g)]
    rest = [(n, g) for n, g in logs if not _procedure(g)]
    forced_ok = [(n, g) for n, g in rest if not is_jig_log(g)]
    locked = [(n, g) for n, g in rest if is_locked(g, p)]
    forced = [
        (n, g)
        for n, g in forced_ok
        if not is_locked(g, p) and {"F_Cn_x", "F_Cn_y", "F_Cn_z"} <= set(g.columns)
    ]
    return locked, forced, weights, tension, unhooked, sweeps


def _potentiometer_stage(res: IdentifyResult, sweeps: list, p: Params) -> None:
    """Both potentiometers' maps from the first sweep log (the others are noted, unused)."""
    if not sweeps:
        raise IdentificationError(
            "potentiometer calibration needs a sweep log: the Pantograph locked at P0, each "
            "drum in turn across its potentiometer's range (e.g. `uhp simulate pot-sweep`)"
        )
    name, log = sweeps[0]
    try:
        res.potentiometers = maps = potentiometer_maps(log, p)
    except IdentificationError as exc:
        raise IdentificationError(f"{name}: {exc}") from None
    # into the set: every later stage's estimates read the corrected potentiometers
    pot = (maps.n_SA.map, maps.n_SB.map)
    res.params = dataclasses.replace(res.params, sensors=SensorCalibration(pot=pot))
    if len(sweeps) > 1:
        res.notes.append(
            "potentiometers: " + ", ".join(n for n, _ in sweeps[1:]) + " not used (one sweep)"
        )


def _scales_stage(res: IdentifyResult, weights: list, tension: list) -> None:
    """The absolute scales on the set identified so far (its drum radius and lengths: the
    known weights' lever): each drum's spring sum and ``T0`` into the set; with the motors
    identified, their ``k_t`` (and ``I_m, B_m, F_c``) from the fit's products and these sums."""
    res.scales = identify_scales([g for _, g in weights], [g for _, g in tension], res.params)
    res.params = apply_scales(res.params, res.scales)
    if res.motor is not None:
        res.params = apply_motor(res.params, res.motor, drive=False)
    if res.scales.T0_measured:
        res.T0, res.T0_se = res.scales.T0, res.scales.T0_se


def _motor_stage(res: IdentifyResult, locked: list, p: Params) -> None:
    """Fit the motors on the first locked log, validate on the second; set ``res.params``
    (with the set's spring sums: :func:`_scales_stage` replaces them when measured)."""
    if not locked:
        raise IdentificationError(
            "motor identification needs a log with the Pantograph locked at P0 "
            "(e.g. `uhp simulate excite-motor`); none of the logs is"
        )
    (fn, fit), (vn, val) = _split(locked)
    res.motor = identify_motor(fit, p)
    p_new = apply_motor(res.params, res.motor)
    # The logged torques are reported with p's k_t (identify_motor's assumption); the
    # identified set predicts them through its own k_t, the prior set with gain 1.
    k_t_rep = res.motor.k_t_reported
    res.validation["motor"] = {
        "log": vn,
        "identified": validate_motor(val, p_new, k_t_reported=k_t_rep),
        "before": validate_motor(val, p, k_t_reported=k_t_rep),
        "fit": fn,
    }
    res.params = p_new


def _geometry_stage(
    res: IdentifyResult,
    logs: list[tuple[str, pd.DataFrame]],
    locked: list[tuple[str, pd.DataFrame]],
) -> None:
    """The geometry after the motors, from every log with a position reference, the locked
    ones included (``P_Tr = 0``: the drum radius, which the motor fit measured from the same
    potentiometer slope); the motor fit's products ``g r_p1² k`` stay as identified: with the
    known weights' spring sums, ``k_t`` follows the new radius; without them, the springs are
    rescaled by ``(r_old / r_new)²``."""
    glogs = geometry_logs(logs, res.params)
    if not glogs:
        raise IdentificationError(
            "geometry calibration needs a calibration-jig log (columns jig_x, jig_y; e.g. "
            "`uhp simulate calibration-jig`) or an inclinometer log with a free Pantograph "
            "(e.g. `uhp simulate excite-workspace`)"
        )
    res.geometry = identify_geometry(glogs, res.params, locked=locked)
    p_new = res.geometry.params
    absolute = res.scales is not None and bool(np.all(np.isfinite(res.scales.spring_sums)))
    if res.motor is not None and absolute:  # the springs are the weights': k_t takes r_p1
        p_new = apply_motor(p_new, res.motor, drive=False)
    elif res.motor is not None:
        scale = (res.params.drive.r_p1 / p_new.drive.r_p1) ** 2
        k_S = tuple(float(k * scale) for k in p_new.drive.k_S)
        p_new = dataclasses.replace(p_new, drive=dataclasses.replace(p_new.drive, k_S=k_S))
    if not res.geometry.L_C_identified:
        res.notes.append("geometry: L_C = l4 + d1 + l7 not identified (no calibration-jig log)")
    res.params = p_new.validated()


def _pantograph_stage(res: IdentifyResult, forced: list, prior: Params) -> None:
    """Fit the Pantograph on every log with the force sensor but the last, validate on it
    (``before``: the ``prior`` set on the log as recorded; the identified set with the force
    sensor's identified gains, as a lab would use it)."""
    if not forced:
        raise IdentificationError(
            "Pantograph identification needs a log with the handle's force sensor "
            "(F_Cn_x/y/z) and a free Pantograph (e.g. `uhp simulate excite-pantograph`)"
        )
    sc = res.scales
    gains = sc is not None and bool(np.all(np.isfinite(sc.force_gain[:2])))
    fits, (vn, val) = _split_many(forced)
    before = validate_pantograph(val, prior)
    if gains:  # the force sensor calibrated by the known weights
        fits = [(n, correct_force(g, sc)) for n, g in fits]
        val = correct_force(val, sc)
    fn = ", ".join(n for n, _ in fits)
    # T0 is not identifiable from locked logs, and on the Pantograph only a sweep of the
    # whole workspace separates it from gravity: fit both, with the bodies' (CAD) prior on
    # gravity, so that logs without such a sweep still give a valid set (notes say which).
    # A tension meter's T0 (already in res.params) is kept: its error (±0.5 N) is unbiased,
    # the sweep's carries the CAD prior's bias on gravity; with gravity measured on unhooked
    # cables, the sweep's T0 is better than the meter's (docs/identification.md, "Absolute
    # scales").
    measured = sc is not None and sc.T0_measured
    gravity = None
    if res.unhooked is not None:  # gravity measured without the pretension
        u = res.unhooked
        index = np.array([i for i, n in enumerate(u.names) if n.startswith("S[")])
        gravity = (index, u.base[index], u.covariance[np.ix_(index, index)])
    res.pantograph = identify_pantograph(
        [g for _, g in fits], res.params, force_gain=not gains, springs=True,
        pretension="fixed" if measured and gravity is None else "gravity-prior", gravity=gravity,
    )  # fmt: skip
    p_new = apply_pantograph(res.params, res.pantograph)
    if measured and np.isfinite(res.pantograph.pretension):
        p_new = _combine_pretension(res, p_new)
    res.validation["pantograph"] = {
        "log": vn,
        "identified": validate_pantograph(val, p_new),
        "before": before,
        "fit": fn,
    }
    res.params = p_new


#: [N/m] How far the workspace sweep's ``T0`` moves per metre of drum radius (30 µm: 5 N,
#: docs/identification.md), to count the motor fit's ``r_p1`` uncertainty in its error.
T0_PER_DRUM_RADIUS = 5.0 / 30e-6


def _combine_pretension(res: IdentifyResult, p_new: Params) -> Params:
    """``p_new`` with ``T0`` the inverse-variance mean of the tension meter's and the sweep's
    (the latter's error with the drum radius's uncertainty); ``res.T0``, ``res.T0_se`` and a
    note record it."""
    sc, pi = res.scales, res.pantograph
    r_se = 0.0
    if res.motor is not None:
        r_se = float(np.hypot(*[m.r_p1_se for m in res.motor.motors])) / 2.0
    sweep_se = float(np.hypot(pi.pretension_se, T0_PER_DRUM_RADIUS * r_se))
    w = np.array([1.0 / sc.T0_se**2, 1.0 / sweep_se**2])
    T0 = float(w @ [sc.T0, pi.pretension] / w.sum())
    res.T0, res.T0_se = T0, float(1.0 / np.sqrt(w.sum()))
    res.notes.append(
        f"T0 = {T0:.2f} ± {res.T0_se:.2f} N: tension meter {sc.T0:.2f} ± {sc.T0_se:.2f} N and "
        f"workspace sweep {pi.pretension:.2f} ± {sweep_se:.2f} N (with the drum radius's "
        f"{r_se * 1e6:.1f} µm), weighted by their variances"
    )
    return dataclasses.replace(p_new, drive=dataclasses.replace(p_new.drive, T0=T0))


def identify_logs(
    logs: list[tuple[str, pd.DataFrame]],
    p: Params,
    what: str | Collection[str] = "all",
) -> IdentifyResult:
    """Identify from ``logs`` (``(name, DataFrame)``) and return the identified parameter set.

    The logs are sorted by kind, by what a lab can record with them:

    * known-weights logs (columns ``F_known_x/y/z``, :func:`uhp.identify.scales.is_weight_log`)
      and tension-meter logs (column ``T_meter_A``) fix the absolute scales first
      (:func:`uhp.identify.scales.identify_scales`): each drum's spring sum and ``T0`` go into
      the set, the force sensor's gains correct the force of every Pantograph log;
    * locked-Pantograph logs (:func:`is_locked`) serve the motor identification; its
      ``g × spring sum`` products then give ``k_t`` with the measured spring sums (else with
      the set's, whose ±2 % bound its error);
    * logs with the force sensor and a free Pantograph serve the Pantograph's, which also
      identifies each drum's split of its spring sum and, unless a tension meter measured it,
      the pretension ``T0``; ``T0`` is separated from gravity only by a log that sweeps the
      workspace (``uhp simulate excite-workspace``), and the gravity terms then carry the
      prior of the parameter set's bodies (``pretension="gravity-prior"`` of
      :func:`~uhp.identify.pantograph.identify_pantograph`; its notes say how much the logs
      added);
    * logs with the cables unhooked (column ``cables_hooked`` = 0,
      :func:`uhp.identify.unhooked.is_unhooked_log`) give the Pantograph's gravity without the
      pretension (:func:`uhp.identify.unhooked.identify_unhooked`), which replaces the bodies'
      prior in the Pantograph's fit;
    * logs with a position reference serve the geometry calibration (:func:`geometry_logs`:
      calibration-jig logs, which carry the columns ``jig_x, jig_y``, and logs with the
      inclinometer; the locked logs too, whose reference is ``P_Tr = 0``);
    * potentiometer sweeps (:func:`~uhp.identify.potentiometer.is_pot_sweep`: locked, each
      drum in turn across its potentiometer's range) give both potentiometers' maps
      (:func:`~uhp.identify.potentiometer.potentiometer_maps`, ``IdentifyResult.
      potentiometers``); they are locked logs but serve neither the motors nor the geometry.

    The stages run in the order of :data:`KINDS` after the scales: the potentiometers first
    (from their sweep alone, against the encoders), the motors, then the
    geometry (which refines the motors' drum radius with the other logs), then the Pantograph
    (``P_Tr`` and ``F_Tr`` of its fit depend on the geometry).  The motor fit uses the first
    locked log and is validated on the second; the Pantograph fit uses every log with the force
    sensor but the last (and but jig logs), which validates it.  A kind with one log is fitted
    on its first 70 % and validated on the rest.  The geometry uses every log with a position
    reference (no held-out log: the jig's points are few).

    Parameters
    ----------
    what : "all", one of :data:`KINDS`, or a collection of them
        ``"all"``: the motors and the Pantograph, the geometry when a jig log is given and
        the potentiometers when a sweep log is.

    Raises
    ------
    IdentificationError
        No log of a kind that ``what`` needs, or a fit fails (its message says why).
    """
    kinds = stages(what, logs, p)
    locked, forced, weights, tension, unhooked, sweeps = _sort(logs, p)
    res = IdentifyResult(params=p)
    if "potentiometers" in kinds:
        _potentiometer_stage(res, sweeps, p)
    if "motor" in kinds:
        _motor_stage(res, locked, p)
    if "geometry" in kinds:
        sweep_ids = {id(g) for _, g in sweeps}
        rest = [(n, g) for n, g in logs if not _procedure(g) and id(g) not in sweep_ids]
        _geometry_stage(res, rest, locked)
    if weights or tension:
        _scales_stage(res, weights, tension)
    if unhooked and "pantograph" in kinds:
        sc = res.scales
        gain = sc.force_gain if sc is not None and np.all(np.isfinite(sc.force_gain)) else None
        gain_se = sc.force_gain_se if gain is not None else None
        bias = bias_se = None
        if sc is not None and np.all(np.isfinite(sc.incl_bias)):  # from the weights' rests
            bias, bias_se = sc.incl_bias, sc.incl_bias_se
        res.unhooked = identify_unhooked(
            [g for _, g in unhooked], res.params, gain, gain_se, incl_bias=bias,
            incl_bias_se=bias_se,
        )  # fmt: skip
    if "pantograph" in kinds:
        _pantograph_stage(res, forced, p)
    return res


# ---------------------------------------------------------------------------------------------
# what the identified file records: the procedure behind each value, and its uncertainty

_MOTOR_PROCEDURE = "motor excitation, Pantograph locked (Eq 19 grey-box fit, spring sum assumed)"
_SWEEP_PROCEDURE = "workspace sweep and Pantograph excitation (Pantograph fit)"


def _motor_entries(res: IdentifyResult) -> list[tuple[str, str, float]]:
    out = []
    scaled = res.scales is not None and bool(np.all(np.isfinite(res.scales.spring_sums)))
    for j, est in enumerate(res.motor.motors):
        mo = res.params.motors[j]
        # with the spring sum K measured, k_t = k_t_reported / g and the drum's torque gain
        # g = gK / (r² K) share one relative error, K's and gK's (torque_constant_se)
        k_t_se = g_rel = math.nan
        if scaled:
            rel = est.products_se[3] / est.products[3]
            k_t_se = torque_constant_se(res.scales, j, rel, mo.k_t)
            g_rel = k_t_se / mo.k_t
        for i, name in enumerate(("I_m", "B_m", "F_c", "c_f", "k_t")):
            if name == "I_m" and not est.inertia_fitted:
                continue
            name_j, proc = f"motor.drum{j + 1}.{name}", _MOTOR_PROCEDURE
            se = float(getattr(est, f"{name}_se"))
            if scaled and name == "k_t":
                se, proc = k_t_se, res.scales.provenance[name_j]
            elif scaled and i < 3:  # a product g X over the measured gain
                se = getattr(mo, name) * math.hypot(est.products_se[i] / est.products[i], g_rel)
                proc = _MOTOR_PROCEDURE.replace("spring sum assumed", "spring sum measured")
            out.append((name_j, proc, float(se)))
    r_se = float(np.hypot(*(m.r_p1_se for m in res.motor.motors)) / 2.0)
    out.append(("drive.r_p1", "potentiometer slopes of the motor excitation", r_se))
    return out


def _drive_entries(res: IdentifyResult) -> list[tuple[str, str, float]]:
    """``T0`` and the four springs: each drum's sum from the known weights (if any), its
    upper/lower split from the Pantograph fit."""
    out = []
    pi, sc = res.pantograph, res.scales
    T0_se = res.T0_se if np.isfinite(res.T0_se) else (pi.pretension_se if pi else math.nan)
    if np.isfinite(T0_se):
        proc = sc.provenance.get("drive.T0", _SWEEP_PROCEDURE) if sc else _SWEEP_PROCEDURE
        out.append(("drive.T0", proc, float(T0_se)))
    k = res.params.drive.k_S
    sums = sc is not None and bool(np.all(np.isfinite(sc.spring_sums)))
    split = pi is not None and bool(np.all(np.isfinite(pi.spring_split)))
    for i in range(4):
        j = i % 2
        sum_se = k[i] * sc.spring_sums_se[j] / sc.spring_sums[j] if sums else math.nan
        split_se = float(pi.spring_split_se[j]) if split else math.nan
        if sums or split:
            se = math.sqrt(sum(v * v for v in (sum_se, split_se) if np.isfinite(v)))
            proc = ("known weights (the drum's spring sum); " if sums else "") + (
                "Pantograph fit (the upper/lower split)" if split else "")  # fmt: skip
            out.append((f"drive.k_S[{i}]", proc, se))
    return out


def _entries(res: IdentifyResult) -> list[tuple[str, str, float]]:
    """``(dotted name, procedure, standard error)`` of every identified parameter."""
    out: list[tuple[str, str, float]] = []
    if res.motor is not None:
        out += _motor_entries(res)
    out += _drive_entries(res)
    if res.pantograph is not None:
        gravity = "cables unhooked (gravity, inertia); " if res.unhooked is not None else ""
        for name in ("pantograph.m", "pantograph.lcm", "pantograph.I_E"):
            out.append((name, f"{gravity}Pantograph excitation (base parameters, physically "
                        "consistent fit with the bodies' CAD prior)", math.nan))  # fmt: skip
    return out


def annex(res: IdentifyResult) -> dict[str, dict]:
    """The annex tables of the identified parameter file (:func:`uhp.model.params.dump_params`).

    ``provenance``: the procedure behind each identified parameter (the others are the prior
    set's).  ``covariance``: ``names``, ``std`` (standard errors) and ``corr`` of the
    identified scalar parameters: the geometry calibration's block with its correlations (the
    sum ``l4 + d1 + l7`` is known better than its parts), the other fits' standard errors
    taken as independent of one another.  The Pantograph's bodies are identified as base
    parameters, not one by one: they have a provenance but no entry in the covariance.
    """
    entries = _entries(res)
    provenance = {name: proc for name, proc, _ in entries}
    geo_names: tuple[str, ...] = ()
    if res.geometry is not None:
        provenance |= res.geometry.provenance
        geo_names, geo_std, geo_corr = res.geometry.covariance_table()
    scalar = [(n, se) for n, _, se in entries if np.isfinite(se) and n not in geo_names]
    names = [n for n, _ in scalar] + list(geo_names)
    std = [se for _, se in scalar] + ([float(v) for v in geo_std] if geo_names else [])
    corr = np.eye(len(names))
    if geo_names:
        k = len(scalar)
        corr[k:, k:] = geo_corr
    return {
        "provenance": provenance,
        "covariance": {"names": names, "std": std, "corr": corr.tolist()},
    }
