"""Per-sample flags (spec §8): a bit mask whose members name the cause of a bad sample."""

from __future__ import annotations

import enum

import numpy as np

__all__ = [
    "GAP_TOLERANCE",
    "INVALIDATING",
    "Flag",
    "check_gap_tolerance",
    "describe_flags",
    "flag_counts",
]

#: Default relative tolerance of a time step [-]: a step within ``GAP_TOLERANCE`` sample
#: periods of one period is on the grid; beyond it the step is flagged (``TIME_GAP``,
#: ``TIME_JITTER``, ``TIME_REPEAT``) and the filters restart or skip the row
#: (docs/estimators.md §8).  ``uhp estimate --gap-tolerance`` changes it.
GAP_TOLERANCE = 0.01


def check_gap_tolerance(tol: float) -> float:
    """``tol`` as a float if it is a usable gap tolerance, in (0, 0.5) periods (beyond half a
    period a step could both continue a run and be skipped).

    Raises
    ------
    ValueError
        Otherwise, naming the value.
    """
    if not 0.0 < tol < 0.5:
        raise ValueError(f"the gap tolerance must lie in (0, 0.5) periods, got {tol!r}")
    return float(tol)


class Flag(enum.IntFlag):
    """Why a sample's estimates are missing or suspect (``0`` = good).

    Members
    -------
    NON_FINITE_INPUT
        An input (``q_m``, ``n_SA``, ``n_SB``) is NaN or infinite.
    SPRING_OVER_RANGE
        A spring elongation, measured or computed, is beyond its stroke ``|n| > n_max``.
    OUTSIDE_WORKSPACE
        ``P_Tr`` is off the sphere, beyond the workspace disc, or the four-bar cannot close
        (which is also where it is singular: parameter validation guarantees closure, away
        from the singularity, everywhere inside the disc).
    NOT_CONVERGED
        The forward drive solve (Newton) did not converge.
    SLACK_CABLE
        A cable tension ``T = T0 + k n`` is not positive: the cable is slack and the linear
        spring model overstates its force.  Estimates are kept; this flag warns only.
    DERIVATIVE_UNAVAILABLE
        The run of valid samples around the row is too short to differentiate (log start,
        a gap): the contact-force estimate is NaN, the kinematic estimates are kept.
    OBSERVER_TRANSIENT
        Within seven time constants of the start of a run, where the momentum observer is
        still converging (more than 0.1 % of its initial error left): ``F_Cn_est`` is kept
        but biased.  Warns only.
    TIME_GAP
        The step of ``t`` from the previous row is longer than the sample period (beyond the
        gap tolerance): samples are missing.  The derivatives restart at the next usable row.
    TIME_REPEAT
        ``t`` repeats the previous row's time (within the gap tolerance of a period).  The
        row's kinematic estimates are kept; the filters skip it (neither corrupted nor
        advanced), so it has no derivative or contact-force estimate.
    TIME_BACKWARDS
        ``t`` is earlier than the previous row's.  The batch path processes the log in time
        order; the online estimator cannot, and restarts its filters (a clock reset).
    TIME_JITTER
        The step from the previous row is positive but shorter than the sample period (beyond
        the gap tolerance): a sample off the grid, which the filters skip like a repeat.
    NON_FINITE_TIME
        ``t`` is NaN or infinite: the kinematic estimates are kept, the filters skip the row.
    OUTSIDE_POT_CALIBRATION
        A potentiometer reading is outside the range its calibration covered
        (:class:`uhp.model.calibration.PotentiometerMap`, ``x_lo..x_hi``): the estimates are
        kept, corrected by the map's extrapolation.  Warns only; never set for an
        uncalibrated potentiometer.
    """

    NON_FINITE_INPUT = 1
    SPRING_OVER_RANGE = 2
    OUTSIDE_WORKSPACE = 4
    NOT_CONVERGED = 8
    SLACK_CABLE = 16
    DERIVATIVE_UNAVAILABLE = 32
    OBSERVER_TRANSIENT = 64
    TIME_GAP = 128
    TIME_REPEAT = 256
    TIME_BACKWARDS = 512
    TIME_JITTER = 1024
    NON_FINITE_TIME = 2048
    OUTSIDE_POT_CALIBRATION = 4096


#: Flags for which a row's estimates are replaced by NaN.
INVALIDATING = (
    Flag.NON_FINITE_INPUT | Flag.SPRING_OVER_RANGE | Flag.OUTSIDE_WORKSPACE | Flag.NOT_CONVERGED
)


def flag_counts(flags: np.ndarray) -> dict[Flag, int]:
    """Number of samples carrying each flag (a sample may carry several)."""
    flags = np.asarray(flags)
    return {f: int(np.count_nonzero(flags & f)) for f in Flag}


def describe_flags(value: int) -> str:
    """Human-readable names of the bits set in ``value`` (``"OK"`` for 0)."""
    if value == 0:
        return "OK"
    return "|".join(f.name for f in Flag if value & f and f.name)
