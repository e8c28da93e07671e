"""Grey-box identification of the UHP's parameters from logs.

* :mod:`uhp.identify.motor`: Eq 19 per drum (``I_m``, ``B_m``, ``F_c``, ``c_f``), the torque
  gain and the drum radius, from logs with the Pantograph locked at ``P0``.
* :mod:`uhp.identify.pantograph`: the Pantograph's base inertial parameters (regressor form),
  from logs with the handle's force sensor, and a physically consistent parameter set.
* :func:`identify_logs`: both, from a list of logs sorted by kind, each validated on a log (or
  the part of one) not used for fitting; this is what ``uhp identify`` runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..params import Params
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
    "IdentificationError",
    "IdentifyResult",
    "MotorIdentification",
    "PantographIdentification",
    "annex",
    "identify_logs",
    "is_locked",
]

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


def identify_logs(
    logs: list[tuple[str, pd.DataFrame]],
    p: Params,
    what: str = "all",
) -> IdentifyResult:
    """Identify from ``logs`` (``(name, DataFrame)``) and return the identified parameter set.

    Locked-Pantograph logs (:func:`is_locked`) serve the motor identification, logs with the
    force sensor and a free Pantograph the Pantograph's; the drive and motors come first, since
    the Pantograph's fit uses the drive's force.  The Pantograph's fit also identifies the
    pretension ``T0`` and each drum's split of its spring sum; ``T0`` is separated from gravity
    only by a log that sweeps the workspace (``uhp simulate excite-workspace``), and the
    gravity terms carry the prior of the parameter set's bodies (``pretension="gravity-prior"``
    of :func:`~uhp.identify.pantograph.identify_pantograph`; its notes say how much the logs
    added).  The motor fit uses the first locked log and is validated on the second; the
    Pantograph fit uses every log with the force sensor but the last, which validates it.  A
    kind with one log is fitted on its first 70 % and validated on the rest.

    Parameters
    ----------
    what : {"motor", "pantograph", "all"}

    Raises
    ------
    IdentificationError
        No log of a kind that ``what`` needs, or a fit fails (its message says why).
    """
    if what not in ("motor", "pantograph", "all"):
        raise ValueError(f"what must be motor, pantograph or all, got {what!r}")
    locked = [(n, g) for n, g in logs if is_locked(g, p)]
    forced = [
        (n, g)
        for n, g in logs
        if not is_locked(g, p) and {"F_Cn_x", "F_Cn_y", "F_Cn_z"} <= set(g.columns)
    ]
    res = IdentifyResult(params=p)
    if what in ("motor", "all"):
        if not locked:
            raise IdentificationError(
                "motor identification needs a log with the Pantograph locked at P0 "
                "(e.g. `uhp simulate excite-motor`); none of the logs is"
            )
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
    if what in ("pantograph", "all"):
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


# ---------------------------------------------------------------------------------------------
# what the identified file records: the procedure behind each value, and its uncertainty

_MOTOR_PROCEDURE = "motor excitation, Pantograph locked (Eq 19 grey-box fit, spring sum assumed)"
_SWEEP_PROCEDURE = "workspace sweep and Pantograph excitation (Pantograph fit)"


def _entries(res: IdentifyResult) -> list[tuple[str, str, float]]:
    """``(dotted name, procedure, standard error)`` of every identified parameter."""
    out: list[tuple[str, str, float]] = []
    if res.motor is not None:
        for j, est in enumerate(res.motor.motors):
            for name in ("I_m", "B_m", "F_c", "c_f", "k_t"):
                se = float(getattr(est, f"{name}_se"))
                if name == "I_m" and not est.inertia_fitted:
                    continue
                out.append((f"motor.drum{j + 1}.{name}", _MOTOR_PROCEDURE, se))
        r_se = float(np.hypot(*(m.r_p1_se for m in res.motor.motors)) / 2.0)
        out.append(("drive.r_p1", "potentiometer slopes of the motor excitation", r_se))
    pi = res.pantograph
    if pi is not None:
        if np.isfinite(pi.pretension):
            out.append(("drive.T0", _SWEEP_PROCEDURE, float(pi.pretension_se)))
        if np.all(np.isfinite(pi.spring_split)):
            for i in range(4):  # the split of each drum's sum: +δ upper, -δ lower
                out.append((f"drive.k_S[{i}]", _SWEEP_PROCEDURE, float(pi.spring_split_se[i % 2])))
        for name in ("pantograph.m", "pantograph.lcm", "pantograph.I_E"):
            out.append((name, "Pantograph excitation (base parameters, physically consistent "
                        "fit with the bodies' CAD prior)", float("nan")))  # fmt: skip
    return out


def annex(res: IdentifyResult) -> dict[str, dict]:
    """The annex tables of the identified parameter file (:func:`uhp.params.dump_params`).

    ``provenance``: the procedure behind each identified parameter (the others are the prior
    set's).  ``covariance``: ``names``, ``std`` (the fits' standard errors) and ``corr`` of the
    identified scalar parameters; the fits are taken as independent of one another and their
    correlations within a fit are not kept (identity), so it is a diagonal covariance.  The
    Pantograph's bodies are identified as base parameters, not one by one: they have a
    provenance but no entry in the covariance.
    """
    entries = _entries(res)
    provenance = {name: proc for name, proc, _ in entries}
    scalar = [(name, se) for name, _, se in entries if np.isfinite(se)]
    names = [n for n, _ in scalar]
    corr = np.eye(len(names)).tolist()
    return {
        "provenance": provenance,
        "covariance": {"names": names, "std": [se for _, se in scalar], "corr": corr},
    }
