"""Log formats (spec §8): read and write sample logs, append the estimates.

A log has one row per sample and one column per signal, named as in spec §8, in SI units:

* inputs (required): ``t`` [s], ``q_m1``, ``q_m2`` [rad], ``n_SA``, ``n_SB`` [m];
* inputs (optional): ``tau_m1``, ``tau_m2`` [N·m], ``incl_x``, ``incl_y`` [rad],
  ``F_Cn_x``, ``F_Cn_y``, ``F_Cn_z`` [N];
* estimates (written by :func:`estimate_log`): :data:`ESTIMATE_COLUMNS`;
* anything else passes through untouched, in its place.

Files are CSV (``.csv``) or Parquet (``.parquet``, ``.pq``), chosen by the extension.  Rows are
never dropped, reordered or deduplicated: a bad sample stays in its row, with NaN estimates and
a :class:`~uhp.flags.Flag` bit mask that names the cause.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
import pyarrow as pa

from ._kernels import contact_velocity
from ._online_kernels import time_flags_array
from .differentiator import GAP_TOLERANCE, Differentiator, TrackingFilter, sample_period
from .estimate import (
    MOMENTUM_GAIN,
    ForceEstimate,
    KinematicEstimate,
    estimate_contact_force,
    estimate_kinematics,
)
from .flags import Flag, flag_counts
from .model import model
from .online import COLUMNS, OnlineEstimator
from .params import Params

__all__ = [
    "ESTIMATE_COLUMNS",
    "EXAMPLE_LOG",
    "OPTIONAL_COLUMNS",
    "RATE_COLUMNS",
    "REQUIRED_COLUMNS",
    "LogFormatError",
    "ReplacedColumnsWarning",
    "coerce_required",
    "estimate_log",
    "estimate_log_online",
    "estimates_to_frame",
    "example_log",
    "log_format",
    "read_log",
    "write_log",
]

#: Input columns every log must have (spec §8).
REQUIRED_COLUMNS: tuple[str, ...] = ("t", "q_m1", "q_m2", "n_SA", "n_SB")
#: Input columns a log may have (spec §8); they pass through untouched.
OPTIONAL_COLUMNS: tuple[str, ...] = (
    "tau_m1", "tau_m2", "incl_x", "incl_y", "F_Cn_x", "F_Cn_y", "F_Cn_z",
)  # fmt: skip

_XYZ = ("x", "y", "z")
#: Estimate columns written by :func:`estimate_log`, in this order (spec §8).  ``n_SA`` and
#: ``n_SB`` are inputs, so only the computed lower springs ``n_SC``, ``n_SD`` are written.
#: ``F_Cn_est_x/y/z`` is the *tangential* part of the user's force (the part along the bar is
#: unobservable from the drive, spec §3); it is NaN when no force estimate is asked for.
ESTIMATE_COLUMNS: tuple[str, ...] = (
    *(f"P_Tr_{a}" for a in _XYZ),
    "n_SC", "n_SD",
    "T_A", "T_B", "T_C", "T_D",
    *(f"F_Tr_{a}" for a in _XYZ),
    "tau_S1", "tau_S2",
    "alpha", "phi1", "phi2", "phi3",
    *(f"P_H_{a}" for a in _XYZ),
    *(f"P_Cn_{a}" for a in _XYZ),
    *(f"F_Cn_est_{a}" for a in _XYZ),
    "flag",
)  # fmt: skip

#: The rates a controller needs, written by :func:`estimate_log` with ``rates=True`` and by
#: the online estimator (:data:`uhp.online.OnlineEstimator.columns`): ``alpha_dot``,
#: ``phi1_dot`` [rad/s] and the handle's velocity ``P_Cn_dot_x/y/z`` [m/s].
RATE_COLUMNS: tuple[str, ...] = ("alpha_dot", "phi1_dot", *(f"P_Cn_dot_{a}" for a in _XYZ))

#: File name of the shipped synthetic example log (in the package data ``uhp/data``).
EXAMPLE_LOG = "example_synthetic.csv"

_FORMATS: dict[str, Literal["csv", "parquet"]] = {
    ".csv": "csv",
    ".parquet": "parquet",
    ".pq": "parquet",
}

# pandas >= 3 parses floats exactly by default (and deprecates the option); older versions
# need the round-trip parser, since their default "high" converter may miss the last bit.
_CSV_READ_OPTIONS: dict[str, str] = (
    {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
)


class LogFormatError(ValueError):
    """A log cannot be read or written: unknown extension, unreadable or corrupt file, or a
    missing required column.  The message is one line and names the file and the reason."""


class ReplacedColumnsWarning(UserWarning):
    """:func:`estimate_log` replaced input columns that carry the name of an estimate."""


def log_format(path: str | Path) -> Literal["csv", "parquet"]:
    """The log format chosen by the extension of ``path`` (case-insensitive).

    Raises
    ------
    LogFormatError
        The extension is none of ``.csv``, ``.parquet``, ``.pq``.
    """
    path = Path(path)
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        known = ", ".join(_FORMATS)
        raise LogFormatError(
            f"{path}: unknown log format {path.suffix or '(no extension)'!r} (expected {known})"
        )
    return fmt


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror  # the file name is in the caller's message already
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _as_float(x: object) -> float:
    """Python's correctly rounded ``float()``, NaN for what is not a number."""
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def coerce_required(df: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, int]]:
    """Make the required columns float64, non-numeric cells becoming NaN.

    A cell that is not a number (text such as ``"ERR"``, an empty cell, ``None``) must neither
    crash the estimator nor drop its row: it becomes NaN, which the estimator flags
    ``NON_FINITE_INPUT`` (``t`` is not an estimator input and is not flagged).  Other columns
    are left untouched.

    Parameters
    ----------
    df : DataFrame
        A log with every column of :data:`REQUIRED_COLUMNS`.

    Returns
    -------
    df : DataFrame
        A copy with float64 required columns (``df`` itself is not modified).
    coerced : dict of str to int
        Number of cells per required column that held something other than a number or a
        missing value and became NaN; columns without such cells are omitted.
    """
    out = df.copy()
    coerced: dict[str, int] = {}
    for name in REQUIRED_COLUMNS:
        out[name], n_bad = _float_column(df[name])
        if n_bad:
            coerced[name] = n_bad
    return out, coerced


def _float_column(col: pd.Series) -> tuple[np.ndarray, int]:
    """``col`` as float64 and the number of its non-missing cells that are not numbers."""
    if pd.api.types.is_numeric_dtype(col.dtype):
        return col.to_numpy(dtype=float, na_value=np.nan), 0
    values = np.fromiter((_as_float(x) for x in col), dtype=float, count=len(col))
    return values, int(np.count_nonzero(np.isnan(values) & col.notna().to_numpy()))


def _check_required(df: pd.DataFrame, source: str) -> None:
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise LogFormatError(
            f"{source}: missing required column(s) {', '.join(missing)} "
            f"(a log needs {', '.join(REQUIRED_COLUMNS)})"
        )


def read_log(path: str | Path) -> pd.DataFrame:
    """Read a log (spec §8) from CSV or Parquet, by the extension of ``path``.

    The required columns (:data:`REQUIRED_COLUMNS`) are made float64; a non-numeric cell in
    them becomes NaN (see :func:`coerce_required`) and the number of such cells per column is
    left in ``df.attrs["coerced"]``.  Every other column, known or not, passes through
    untouched and in its place.  CSV cells that pandas reads as missing by default (empty,
    ``NA``, ``NaN``, ...) are NaN.

    Parameters
    ----------
    path : str or Path
        ``.csv``, ``.parquet`` or ``.pq`` file.

    Returns
    -------
    DataFrame
        One row per sample, in file order, with a default ``RangeIndex`` (a stored Parquet
        index that is not a plain range becomes leading column(s)).

    Raises
    ------
    LogFormatError
        Unknown extension, unreadable or corrupt file, or a missing required column.
    """
    path = Path(path)
    fmt = log_format(path)
    # pyarrow's messages for these name only the path: say what is wrong.
    if not path.exists():
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: No such file")
    if path.is_dir():
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: Is a directory")
    try:
        if fmt == "csv":
            df = pd.read_csv(path, **_CSV_READ_OPTIONS)
        else:
            df = pd.read_parquet(path)
    except (OSError, ValueError, pa.ArrowException) as exc:
        # OSError: missing, a directory, unreadable; ValueError: the parsers' errors
        # (pandas' ParserError and EmptyDataError, a bad encoding, pyarrow's ArrowInvalid).
        raise LogFormatError(f"{path}: cannot read as {fmt.upper()}: {_one_line(exc)}") from exc
    # A Parquet file may carry a stored index: it is data, so it becomes leading column(s).
    df = df.reset_index(drop=isinstance(df.index, pd.RangeIndex))
    _check_required(df, str(path))
    df, coerced = coerce_required(df)
    df.attrs["coerced"] = coerced
    return df


def write_log(df: pd.DataFrame, path: str | Path) -> None:
    """Write a log to CSV or Parquet, by the extension of ``path``.

    The index is not written.  CSV floats are written in their shortest exact form, so that
    :func:`read_log` reads back the same bits; NaN is an empty cell; lines end in ``\\n`` on
    every platform.

    Raises
    ------
    LogFormatError
        Unknown extension, or the frame cannot be stored in that format (e.g. a Parquet
        column mixing numbers and text).
    OSError
        The file cannot be written (missing directory, permissions).
    """
    path = Path(path)
    fmt = log_format(path)
    if fmt == "csv":
        df.to_csv(path, index=False, lineterminator="\n")
        return
    try:
        df.to_parquet(path, index=False)
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError) as exc:
        raise LogFormatError(f"{path}: cannot write as PARQUET: {_one_line(exc)}") from exc


def estimates_to_frame(
    est: KinematicEstimate,
    index: pd.Index | None = None,
    force: ForceEstimate | None = None,
) -> pd.DataFrame:
    """The estimates as columns named as in spec §8 (:data:`ESTIMATE_COLUMNS`).

    Parameters
    ----------
    est : KinematicEstimate
        From :func:`uhp.estimate.estimate_kinematics` over ``N`` samples (leading axes, if
        several, are flattened in C order).
    index : Index, optional
        Row labels of the result (default ``RangeIndex(N)``).
    force : ForceEstimate, optional
        From :func:`uhp.estimate.estimate_contact_force` over the same samples: fills
        ``F_Cn_est_x/y/z`` and adds its flags; without it those columns are NaN.

    Returns
    -------
    DataFrame
        ``N`` rows: ``P_Tr_x/y/z`` [m], ``n_SC``, ``n_SD`` [m], ``T_A..T_D`` [N],
        ``F_Tr_x/y/z`` [N] (span form), ``tau_S1``, ``tau_S2`` [N·m], ``alpha``, ``phi1``,
        ``phi2``, ``phi3`` [rad], ``P_H_x/y/z`` [m], ``P_Cn_x/y/z`` [m], ``F_Cn_est_x/y/z``
        [N] (tangential part), ``flag`` (int64, :class:`~uhp.flags.Flag` bits, 0 = good).
    """
    flags = np.asarray(est.flags).reshape(-1)
    if force is not None:
        flags = flags | np.asarray(force.flags).reshape(-1)
    n = flags.shape[0]

    def cols(a: np.ndarray, k: int) -> np.ndarray:
        return np.asarray(a, dtype=float).reshape(n, k)

    blocks = [
        cols(est.P_Tr, 3),
        cols(est.n_S, 4)[:, 2:],
        cols(est.T, 4),
        cols(est.F_Tr, 3),
        cols(est.tau_S, 2),
        np.stack([cols(a, 1)[:, 0] for a in (est.alpha, est.phi1, est.phi2, est.phi3)], axis=1),
        cols(est.P_H, 3),
        cols(est.P_Cn, 3),
        np.full((n, 3), np.nan) if force is None else cols(force.F_Cn, 3),
    ]
    values = np.concatenate(blocks, axis=1)
    data: dict[str, np.ndarray] = dict(zip(ESTIMATE_COLUMNS[:-1], values.T, strict=True))
    data["flag"] = flags.astype(np.int64)
    return pd.DataFrame(data, index=index if index is not None else pd.RangeIndex(n))


def estimate_log(
    p: Params,
    df: pd.DataFrame,
    *,
    force: Literal["inverse-dynamics", "momentum"] | None = "inverse-dynamics",
    causal: bool = False,
    gain: float = MOMENTUM_GAIN,
    velocity: Literal["savgol", "tracking"] = "savgol",
    dt: float | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
    rates: bool = False,
) -> tuple[pd.DataFrame, dict[Flag, int]]:
    """Run the estimators over a log and append the estimates (spec §8).

    :func:`~uhp.estimate.estimate_kinematics` sees ``q_m1``, ``q_m2``, ``n_SA``, ``n_SB``
    (non-numeric cells as NaN, see :func:`coerce_required`);
    :func:`~uhp.estimate.estimate_contact_force` then estimates the tangential part of the
    user's force on the handle, ``F_Cn_est_x/y/z``, from ``t``, the estimated ``(alpha,
    phi1)`` and ``F_Tr``.  The component of ``F_Cn`` along the bar is unobservable from the
    drive (spec §3) and is not estimated.  Every row's time step is flagged by cause
    (``TIME_GAP``, ``TIME_REPEAT``, ``TIME_JITTER``, ``NON_FINITE_TIME``: the estimators' one
    semantics of bad samples, docs/estimators.md), in time order: a log that goes back in time
    is processed sorted (``TIME_BACKWARDS`` is the online estimator's, which cannot sort).

    Parameters
    ----------
    p : Params
    df : DataFrame
        A log with the :data:`REQUIRED_COLUMNS`.
    force : {"inverse-dynamics", "momentum"} or None
        Contact-force estimator; None leaves ``F_Cn_est_*`` NaN.
    causal : bool
        Inverse dynamics with a causal (online) differentiator instead of the offline
        zero-phase one (the momentum observer is always causal).
    gain : float
        Momentum-observer gain [1/s].
    velocity : {"savgol", "tracking"}
        The causal derivatives (``causal`` or the momentum observer): the causal
        Savitzky-Golay fit, or the control-grade tracking filter
        (:class:`uhp.differentiator.TrackingFilter`, docs/estimators.md; the online
        estimator's).
    dt : float, optional
        Sample period [s]; default the median positive step of ``t``.
    gap_tolerance : float
        Relative tolerance of a time step [-] (:data:`uhp.differentiator.GAP_TOLERANCE`).
    rates : bool
        Also append :data:`RATE_COLUMNS` (the force estimator's ``alpha_dot``, ``phi1_dot``
        and the handle's velocity ``P_Cn_dot``), as the online estimator gives them.

    Returns
    -------
    out : DataFrame
        Every column of ``df`` in its order and with its values, then the
        :data:`ESTIMATE_COLUMNS` (and the rates, before ``flag``); same rows, same order, same
        index.  An input column with the name of an estimate (e.g. a log that was estimated
        before) is replaced by the new estimate, with a :class:`ReplacedColumnsWarning`.
    counts : dict of Flag to int
        Number of rows that carry each flag (a row may carry several).

    Raises
    ------
    LogFormatError
        A required column is missing, or the options are unusable.
    """
    _check_required(df, "log")
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise LogFormatError(f"log: the sample period must be positive and finite, got {dt!r} s")
    q_m1, q_m2, n_SA, n_SB = (_float_column(df[c])[0] for c in ("q_m1", "q_m2", "n_SA", "n_SB"))
    t = _float_column(df["t"])[0]
    est = estimate_kinematics(p, np.stack([q_m1, q_m2], axis=-1), n_SA, n_SB)
    try:
        period = sample_period(np.sort(t)) if dt is None else float(dt)  # (NaN sort last)
    except ValueError:  # no two increasing times: only the non-finite ones can be named
        period = np.nan
    f_est = None
    if force is not None or rates:
        diff = Differentiator()
        if causal or force == "momentum":
            diff = TrackingFilter() if velocity == "tracking" else Differentiator(causal=True)
        try:
            f_est = estimate_contact_force(
                p, t, np.stack([est.alpha, est.phi1], axis=-1), est.F_Tr,
                method=force or "inverse-dynamics", differentiator=diff, gain=gain,
                dt=dt, gap_tolerance=gap_tolerance,
            )  # fmt: skip
        except ValueError as exc:
            raise LogFormatError(f"log: cannot estimate the contact force: {exc}") from exc
    frame = estimates_to_frame(est, index=df.index, force=f_est if force else None)
    frame["flag"] |= _time_flags(t, period, gap_tolerance)
    if rates:
        frame = _with_rates(p, frame, est, f_est)
    return _appended(df, frame), flag_counts(frame["flag"].to_numpy())


def _appended(df: pd.DataFrame, frame: pd.DataFrame) -> pd.DataFrame:
    """``df``'s columns, then ``frame``'s; input columns named like an estimate are replaced
    (with a :class:`ReplacedColumnsWarning`)."""
    replaced = [c for c in df.columns if c in frame.columns]
    if replaced:
        warnings.warn(
            f"replaced existing column(s) {', '.join(map(str, replaced))} with new estimates",
            ReplacedColumnsWarning,
            stacklevel=3,
        )
    return pd.concat([df.drop(columns=replaced), frame.set_axis(df.index)], axis=1)


def estimate_log_online(
    p: Params,
    df: pd.DataFrame,
    *,
    force: Literal["momentum", "inverse-dynamics"] = "momentum",
    gain: float = MOMENTUM_GAIN,
    dt: float | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
) -> tuple[pd.DataFrame, dict[Flag, int]]:
    """What the robot would have estimated live: the log through the online estimator.

    Row by row in the log's order, as a control loop sees them
    (:class:`uhp.online.OnlineEstimator`: causal, the tracking filter's rates, the momentum
    observer by default).  A log that goes back in time is not sorted: the estimator flags
    ``TIME_BACKWARDS`` and restarts there, as it would have on the robot.

    Parameters
    ----------
    p : Params
    df : DataFrame
        A log with the :data:`REQUIRED_COLUMNS`.
    force : {"momentum", "inverse-dynamics"}
    gain : float
        Momentum-observer gain [1/s].
    dt : float, optional
        The loop's sample period [s]; default the median positive step of the sorted ``t``.
    gap_tolerance : float
        Relative tolerance of a time step [-].

    Returns
    -------
    out : DataFrame
        Every column of ``df``, then :data:`uhp.online.COLUMNS` (the spec §8 estimates, the
        rates, ``flag``); same rows, same order, same index.
    counts : dict of Flag to int

    Raises
    ------
    LogFormatError
        A required column is missing, or a setting is unusable.
    """
    _check_required(df, "log")
    t, q_m1, q_m2, n_SA, n_SB = (_float_column(df[c])[0] for c in REQUIRED_COLUMNS)
    try:
        period = sample_period(np.sort(t)) if dt is None else float(dt)
        est = OnlineEstimator(p, dt=period, force=force, gain=gain, gap_tolerance=gap_tolerance)
    except ValueError as exc:
        raise LogFormatError(f"log: cannot run the online estimator: {exc}") from exc
    frame = pd.DataFrame(est.step_many(t, q_m1, q_m2, n_SA, n_SB), columns=list(COLUMNS))
    frame["flag"] = frame["flag"].astype(np.int64)
    return _appended(df, frame), flag_counts(frame["flag"].to_numpy())


def _time_flags(t: np.ndarray, dt: float, gap_tolerance: float) -> np.ndarray:
    """Each row's time-step flags, in time order: the batch path sorts a log that goes back
    in time (so ``TIME_BACKWARDS`` is the online estimator's alone)."""
    order = np.argsort(t, kind="stable") if np.any(np.diff(t) < 0) else None
    ts = np.ascontiguousarray(t if order is None else t[order])
    flags = time_flags_array(ts, dt, gap_tolerance)
    if order is None:
        return flags
    out = np.empty_like(flags)
    out[order] = flags
    return out


def _with_rates(
    p: Params, frame: pd.DataFrame, est: KinematicEstimate, f: ForceEstimate
) -> pd.DataFrame:
    """``frame`` with the :data:`RATE_COLUMNS` before ``flag`` (:func:`estimate_log`)."""
    a, ph = np.asarray(est.alpha, float), np.asarray(est.phi1, float)
    ad, fd = f.q_dot[:, 0], f.q_dot[:, 1]
    with np.errstate(invalid="ignore"):
        v = contact_velocity(np.sin(a), np.cos(a), np.sin(ph), np.cos(ph), ad, fd, model(p))
    rate = dict(zip(RATE_COLUMNS, (ad, fd, *v), strict=True))
    flag = frame.pop("flag")
    return frame.assign(**rate, flag=flag)


@contextmanager
def example_log() -> Iterator[Path]:
    """Path of the shipped synthetic example log (``uhp/data/example_synthetic.csv``).

    A context manager, because an installed package may be a zip file: the path is valid
    inside the ``with`` block.  The log is generated by ``scripts/make_example_log.py``: 10 s
    at 100 Hz of the spec §7 kinematics drive at the springs' static equilibrium, followed by
    a few deliberately bad rows whose ``note`` says what is wrong with them.
    """
    with resources.as_file(resources.files("uhp.data").joinpath(EXAMPLE_LOG)) as path:
        yield Path(path)
