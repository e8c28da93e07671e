"""Grey-box identification of the UHP's parameters from logs.

* :mod:`uhp.identify.motor`: Eq 19 per drum (``I_m``, ``B_m``, ``F_c``, ``c_f``), the torque
  gain and the drum radius, from logs with the Pantograph locked at ``P0``.
* :mod:`uhp.identify.pantograph`: the Pantograph's base inertial parameters (regressor form),
  from logs with the handle's force sensor, and a physically consistent parameter set.
* :mod:`uhp.identify.geometry`: the lengths and pulley radii that ``P_Cn`` is sensitive to,
  from logs with a position reference (the inclinometer over a sweep, a calibration jig).
* :func:`identify_logs`: all three, from a list of logs sorted by kind, each validated on a log
  (or the part of one) not used for fitting; this is what ``uhp identify`` runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..params import Params
from .geometry import GeometryCalibration, identify_geometry, is_jig_log
from .motor import (
    IdentificationError,
    MotorIdentification,
    apply_motor,
    identify_motor,
    validate_motor,
)
from .pantograph import (
    PantographIdentification,
    apply_pantograph,
    identify_pantograph,
    validate_pantograph,
)

__all__ = [
    "KINDS",
    "GeometryCalibration",
    "IdentificationError",
    "IdentifyResult",
    "MotorIdentification",
    "PantographIdentification",
    "geometry_logs",
    "identify_logs",
    "is_locked",
    "stages",
]

#: What :func:`identify_logs` can identify, in the order it does.
KINDS = ("motor", "geometry", "pantograph")

#: A log is "locked" (Pantograph held at P0) when the potentiometers follow the drums,
#: ``n_S ≈ r_p1 q_m``, to this RMS [m]: ten times the potentiometer's noise and bow (spec §6),
#: far below the millimetres a free Pantograph adds.
LOCKED_RMS = 0.5e-3
#: Fraction of a single log used for fitting when no second log of its kind is given; the
#: rest validates.
FIT_FRACTION = 0.7


def is_locked(log: pd.DataFrame, p: Params) -> bool:
    """Whether a log was taken with the Pantograph locked at ``P0`` (module constant)."""
    r = p.drive.r_p1
    a = log["n_SA"].to_numpy(float) - r * log["q_m1"].to_numpy(float)
    b = log["n_SB"].to_numpy(float) - r * log["q_m2"].to_numpy(float)
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return False
    return bool(
        np.sqrt(np.mean(a[ok] ** 2)) < LOCKED_RMS and np.sqrt(np.mean(b[ok] ** 2)) < LOCKED_RMS
    )


@dataclass
class IdentifyResult:
    """What :func:`identify_logs` found, and the parameter set it makes."""

    params: Params
    motor: MotorIdentification | None = None
    pantograph: PantographIdentification | None = None
    geometry: GeometryCalibration | None = None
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


def stages(what: str | Collection[str], logs: list[tuple[str, pd.DataFrame]]) -> set[str]:
    """The stages of :data:`KINDS` that :func:`identify_logs` runs for ``what`` on ``logs``:
    ``"all"`` is the motors and the Pantograph, and the geometry when a jig log is given."""
    if isinstance(what, str) and what == "all":
        jig = any(is_jig_log(g) for _, g in logs)
        return {"motor", "pantograph"} | ({"geometry"} if jig else set())
    kinds = {what} if isinstance(what, str) else set(what)
    if not kinds or not kinds <= set(KINDS):
        raise ValueError(f"what must be all or some of {', '.join(KINDS)}, got {what!r}")
    return kinds


def _motor_stage(res: IdentifyResult, locked: list[tuple[str, pd.DataFrame]]) -> None:
    if not locked:
        raise IdentificationError(
            "motor identification needs a log with the Pantograph locked at P0 "
            "(e.g. `uhp simulate excite-motor`); none of the logs is"
        )
    p = res.params
    (fn, fit), (vn, val) = _split(locked)
    res.motor = identify_motor(fit, p)
    p_new = apply_motor(p, res.motor)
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
    potentiometer slope); the springs are then rescaled by ``(r_old / r_new)²`` so that the
    motor fit's products ``g r_p1² k`` stay as identified."""
    glogs = geometry_logs(logs, res.params)
    if not glogs:
        raise IdentificationError(
            "geometry calibration needs a calibration-jig log (columns jig_x, jig_y; e.g. "
            "`uhp simulate calibration-jig`) or an inclinometer log with a free Pantograph "
            "(e.g. `uhp simulate excite-workspace`)"
        )
    res.geometry = identify_geometry(glogs, res.params, locked=locked)
    p_new = res.geometry.params
    if res.motor is not None:
        scale = (res.params.drive.r_p1 / p_new.drive.r_p1) ** 2
        k_S = tuple(float(k * scale) for k in p_new.drive.k_S)
        p_new = dataclasses.replace(p_new, drive=dataclasses.replace(p_new.drive, k_S=k_S))
    if not res.geometry.L_C_identified:
        res.notes.append("geometry: L_C = l4 + d1 + l7 not identified (no calibration-jig log)")
    res.params = p_new.validated()


def identify_logs(
    logs: list[tuple[str, pd.DataFrame]],
    p: Params,
    what: str | Collection[str] = "all",
) -> IdentifyResult:
    """Identify from ``logs`` (``(name, DataFrame)``) and return the identified parameter set.

    Locked-Pantograph logs (:func:`is_locked`) serve the motor identification, logs with a
    position reference the geometry calibration (:func:`geometry_logs`: calibration-jig logs,
    which carry the columns ``jig_x, jig_y``, and logs with the inclinometer; the locked logs
    too, whose reference is ``P_Tr = 0``), logs with the force sensor and a free Pantograph
    (but jig logs) the Pantograph's.  The stages run in the order of :data:`KINDS`: the motors
    first, then the geometry (which refines the motors' drum radius with the other logs and
    keeps the motor fit's products ``g r_p1² k`` by rescaling the springs), then the Pantograph
    (``P_Tr`` and ``F_Tr`` of its fit depend on the geometry).  The Pantograph's fit also identifies
    the pretension ``T0`` and each drum's split of its spring sum; ``T0`` is separated from
    gravity only by a log that sweeps the workspace (``uhp simulate excite-workspace``), and
    the gravity terms carry the prior of the parameter set's bodies (``pretension="gravity-
    prior"`` of :func:`~uhp.identify.pantograph.identify_pantograph`; its notes say how much
    the logs added).  The motor fit uses the first locked log and is validated on the second;
    the Pantograph fit uses every log with the force sensor but the last, which validates it.
    A kind with one log is fitted on its first 70 % and validated on the rest.  The geometry
    uses every log with a position reference (no held-out log: the jig's points are few).

    Parameters
    ----------
    what : "all", one of :data:`KINDS`, or a collection of them
        ``"all"``: the motors and the Pantograph, and the geometry when a jig log is given.

    Raises
    ------
    IdentificationError
        No log of a kind that ``what`` needs, or a fit fails (its message says why).
    """
    kinds = stages(what, logs)
    locked = [(n, g) for n, g in logs if is_locked(g, p)]
    forced = [
        (n, g)
        for n, g in logs
        if not is_locked(g, p)
        and not is_jig_log(g)
        and {"F_Cn_x", "F_Cn_y", "F_Cn_z"} <= set(g.columns)
    ]
    res = IdentifyResult(params=p)
    if "motor" in kinds:
        _motor_stage(res, locked)
    if "geometry" in kinds:
        _geometry_stage(res, logs, locked)
    if "pantograph" in kinds:
        if not forced:
            raise IdentificationError(
                "Pantograph identification needs a log with the handle's force sensor "
                "(F_Cn_x/y/z) and a free Pantograph (e.g. `uhp simulate excite-pantograph`)"
            )
        fits, (vn, val) = _split_many(forced)
        fn = ", ".join(n for n, _ in fits)
        # T0 is not identifiable from locked logs, and on the Pantograph only a sweep of the
        # whole workspace separates it from gravity: fit both, with the bodies' (CAD) prior on
        # gravity, so that logs without such a sweep still give a valid set (notes say which).
        res.pantograph = identify_pantograph(
            [g for _, g in fits], res.params, pretension="gravity-prior", springs=True
        )
        p_new = apply_pantograph(res.params, res.pantograph)
        res.validation["pantograph"] = {
            "log": vn,
            "identified": validate_pantograph(val, p_new),
            "before": validate_pantograph(val, res.params),
            "fit": fn,
        }
        res.params = p_new
    return res
