"""Log formats (spec §8): read and write sample logs, append the estimates.

A log has one row per sample and one column per signal, named as in spec §8, in SI units:

* inputs (required): ``t`` [s], ``q_m1``, ``q_m2`` [rad], ``n_SA``, ``n_SB`` [m];
* inputs (optional): ``tau_m1``, ``tau_m2`` [N·m], ``incl_x``, ``incl_y`` [rad],
  ``F_Cn_x``, ``F_Cn_y``, ``F_Cn_z`` [N];
* estimates (written by :func:`estimate_log`): :data:`ESTIMATE_COLUMNS`;
* anything else passes through untouched, in its place.

Files are of a registered format, chosen by the extension (:mod:`uhp.logs.formats`: CSV
``.csv``, Parquet ``.parquet`` ``.pq``, LabVIEW TDMS ``.tdms`` read only, MATLAB ``.mat``); a
rig's own column names and units are mapped to these by :mod:`uhp.logs.logmap`
(docs/logs.md).  Rows are never dropped, reordered or deduplicated: a bad sample stays in its
row, with NaN estimates and a :class:`~uhp.model.flags.Flag` bit mask that names the cause.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import pandas as pd

from ..estimators.differentiator import Differentiator, TrackingFilter, log_period
from ..estimators.estimate import (
    MOMENTUM_GAIN,
    ForceEstimate,
    KinematicEstimate,
    estimate_contact_force,
    estimate_kinematics,
)
from ..estimators.online import COLUMNS, OnlineEstimator
from ..estimators.online_kernels import time_flags_array
from ..model.constants import model
from ..model.flags import Flag, check_gap_tolerance, flag_counts
from ..model.kernels import contact_velocity
from ..model.params import Params
from .formats import LogFormatError, log_format, writer_of
from .logmap import GAP_TOLERANCE, SPEC_KINDS, Converter, LogMap, MapError, default_converter
from .readers import read_table, table_info

if TYPE_CHECKING:
    from ..estimators.uncertainty import ParameterCovariance

__all__ = [
    "ESTIMATE_COLUMNS",
    "EXAMPLE_LOG",
    "GAP_TOLERANCE",
    "OPTIONAL_COLUMNS",
    "RATE_COLUMNS",
    "REQUIRED_COLUMNS",
    "LogFormatError",
    "MapError",
    "ReplacedColumnsWarning",
    "apply_map",
    "coerce_required",
    "estimate_frame",
    "estimate_frame_online",
    "estimate_log",
    "estimate_log_online",
    "estimates_to_frame",
    "example_log",
    "log_format",
    "read_log",
    "time_values",
    "without_time",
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
#: the online estimator (:data:`uhp.estimators.online.OnlineEstimator.columns`): ``alpha_dot``,
#: ``phi1_dot`` [rad/s] and the handle's velocity ``P_Cn_dot_x/y/z`` [m/s].
RATE_COLUMNS: tuple[str, ...] = ("alpha_dot", "phi1_dot", *(f"P_Cn_dot_{a}" for a in _XYZ))

#: File name of the shipped synthetic example log (in the package data ``uhp/data``).
EXAMPLE_LOG = "example_synthetic.csv"


class ReplacedColumnsWarning(UserWarning):
    """:func:`estimate_log` replaced input columns that carry the name of an estimate."""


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


def apply_map(raw: pd.DataFrame, conv: Converter, source: str = "log") -> pd.DataFrame:
    """A raw log's columns under their spec §8 names, in SI (see :mod:`uhp.logs.logmap`).

    Mapped columns are renamed to their spec name and converted; the drum torques are
    rescaled to the parameter set's torque constants (:meth:`uhp.logs.logmap.Converter.si`); other
    columns pass through untouched and in their place.  The required columns are made float64 as by
    :func:`coerce_required` (the counts of non-numeric cells are left in
    ``attrs["coerced"]``, by the log's column name).

    Raises
    ------
    LogFormatError
        A mapped column is not in the log, or a mapped name collides with another column.
    """
    m = conv.logmap
    for spec, name in m.columns.items():
        if name not in raw.columns:
            raise LogFormatError(
                f"{source}: no column {name!r} (the map's {spec}; the log has "
                f"{', '.join(map(str, raw.columns[:12]))}{', ...' if raw.shape[1] > 12 else ''})"
            )
        if spec != name and spec in raw.columns:
            raise LogFormatError(
                f"{source}: column {spec!r} is in the log and the map names {name!r} as {spec}"
            )
    df = raw.rename(columns={v: k for k, v in m.columns.items()}) if m.columns else raw
    _check_required(df, source)
    df, coerced = coerce_required(df)
    for spec in (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS):
        if spec not in df.columns:
            continue
        col = raw[m.name(spec)]
        is_time = pd.api.types.is_datetime64_any_dtype(col.dtype)
        rescaled = SPEC_KINDS.get(spec) == "torque"  # by k_t / k_t_reported (logmap)
        if not (
            is_time or rescaled or any(spec in d for d in (m.units, m.scale, m.offset, m.sign))
        ):
            continue
        values = time_values(col) if is_time else _float_column(df[spec])[0]
        df[spec] = conv.si(spec, values)
        if is_time:
            coerced.pop(spec, None)
    df.attrs["coerced"] = {m.name(k): v for k, v in coerced.items()}
    return df


def time_values(col: pd.Series) -> np.ndarray:
    """A column as datetime64[ns] (UTC, zone dropped) when it holds timestamps, else as it is."""
    if not pd.api.types.is_datetime64_any_dtype(col.dtype):
        return col.to_numpy()
    return pd.to_datetime(col, utc=True).dt.tz_localize(None).to_numpy("datetime64[ns]")


def read_log(
    path: str | Path,
    logmap: LogMap | None = None,
    p: Params | None = None,
) -> pd.DataFrame:
    """Read a log (spec §8) of any registered format (:mod:`uhp.logs.formats`: CSV, Parquet,
    TDMS, MAT), by the extension of ``path``.

    The required columns (:data:`REQUIRED_COLUMNS`) are made float64; a non-numeric cell in
    them becomes NaN (see :func:`coerce_required`) and the number of such cells per column is
    left in ``df.attrs["coerced"]``.  Every other column, known or not, passes through
    untouched and in its place.  CSV cells that pandas reads as missing by default (empty,
    ``NA``, ``NaN``, ...) are NaN.  Notes about the file (a cut-off last row) are left in
    ``df.attrs["notes"]``.

    Parameters
    ----------
    path : str or Path
        A file with an extension of :data:`uhp.logs.formats.FORMATS` (``.csv``, ``.parquet``,
        ``.pq``, ``.tdms``, ``.mat``).
    logmap : LogMap, optional
        The log's column names and units, and the formats' options (:mod:`uhp.logs.logmap`);
        default spec §8 names in SI.
    p : Params, optional
        Parameter set for unit conversions that need one (motor current); default nominal.

    Returns
    -------
    DataFrame
        One row per sample, in file order, with a default ``RangeIndex`` (a stored Parquet
        index that is not a plain range becomes leading column(s)); spec names, SI units.

    Raises
    ------
    LogFormatError
        Unknown extension, unreadable or corrupt file, duplicated column names, a missing
        required or mapped column.
    """
    conv = default_converter(p)
    if logmap is not None:
        conv = Converter(logmap, conv.p)
    options = conv.logmap.read_options()
    info = table_info(path, options)
    if info.made_time:
        conv = Converter(without_time(conv.logmap), conv.p)
    raw = read_table(path, options)
    if conv.logmap.name("t") in raw.columns:
        conv = conv.anchored(time_values(raw[conv.logmap.name("t")]))
    df = apply_map(raw, conv, str(path))
    df.attrs["notes"] = list(info.notes)
    return df


def without_time(m: LogMap) -> LogMap:
    """``m`` without its entries for ``t`` (the reader made the time in seconds, as TDMS from
    waveform properties)."""
    from dataclasses import replace

    def drop(d: dict) -> dict:
        return {k: v for k, v in d.items() if k != "t"}

    return replace(
        m, columns=drop(m.columns), units=drop(m.units), scale=drop(m.scale),
        offset=drop(m.offset), sign=drop(m.sign),
    )  # fmt: skip


def write_log(df: pd.DataFrame, path: str | Path) -> None:
    """Write a log in a writable registered format (CSV, Parquet, MAT), by the extension of
    ``path``.

    The index is not written.  CSV floats are written in their shortest exact form, so that
    :func:`read_log` reads back the same bits; NaN is an empty cell; lines end in ``\\n`` on
    every platform.  MAT (v5) has one column vector per column.

    Raises
    ------
    LogFormatError
        Unknown or read-only extension (TDMS), or the frame cannot be stored in that format
        (e.g. a Parquet column mixing numbers and text).
    OSError
        The file cannot be written (missing directory, permissions).
    """
    path = Path(path)
    writer_of(path).write(df, path)


def estimates_to_frame(
    est: KinematicEstimate,
    index: pd.Index | None = None,
    force: ForceEstimate | None = None,
) -> pd.DataFrame:
    """The estimates as columns named as in spec §8 (:data:`ESTIMATE_COLUMNS`).

    Parameters
    ----------
    est : KinematicEstimate
        From :func:`uhp.estimators.estimate.estimate_kinematics` over ``N`` samples (leading axes,
        if several, are flattened in C order).
    index : Index, optional
        Row labels of the result (default ``RangeIndex(N)``).
    force : ForceEstimate, optional
        From :func:`uhp.estimators.estimate.estimate_contact_force` over the same samples: fills
        ``F_Cn_est_x/y/z`` and adds its flags; without it those columns are NaN.

    Returns
    -------
    DataFrame
        ``N`` rows: ``P_Tr_x/y/z`` [m], ``n_SC``, ``n_SD`` [m], ``T_A..T_D`` [N],
        ``F_Tr_x/y/z`` [N] (gradient form), ``tau_S1``, ``tau_S2`` [N·m], ``alpha``, ``phi1``,
        ``phi2``, ``phi3`` [rad], ``P_H_x/y/z`` [m], ``P_Cn_x/y/z`` [m], ``F_Cn_est_x/y/z``
        [N] (tangential part), ``flag`` (int64, :class:`~uhp.model.flags.Flag` bits, 0 = good).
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
    # One (27, N) block, column after column: pandas keeps it as is (no copy), and each column
    # is contiguous for the writers.  The kernels' outputs are rows already, so this is a copy.
    values = np.concatenate([b.T for b in blocks], axis=0)
    frame = pd.DataFrame(
        values.T, columns=list(ESTIMATE_COLUMNS[:-1]), copy=False,
        index=index if index is not None else pd.RangeIndex(n),
    )  # fmt: skip
    frame["flag"] = flags.astype(np.int64)
    return frame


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
    uncertainty: bool | ParameterCovariance = False,
) -> tuple[pd.DataFrame, dict[Flag, int]]:
    """Run the estimators over a log and append the estimates (spec §8).

    :func:`estimate_frame` on ``df``, appended to its columns (see there for the estimators
    and the parameters).

    Returns
    -------
    out : DataFrame
        Every column of ``df`` in its order and with its values, then the
        :data:`ESTIMATE_COLUMNS`; same rows, same order, same index.  An input column with the
        name of an estimate (e.g. a log that was estimated before) is replaced by the new
        estimate, with a :class:`ReplacedColumnsWarning` that names it.
    counts : dict of Flag to int
        Number of rows that carry each flag (a row may carry several).

    Raises
    ------
    LogFormatError
        A required column is missing, or the options are unusable.
    """
    frame = estimate_frame(
        p, df, force=force, causal=causal, gain=gain, velocity=velocity, dt=dt,
        gap_tolerance=gap_tolerance, rates=rates, uncertainty=uncertainty,
    )  # fmt: skip
    return _appended(df, frame), flag_counts(frame["flag"].to_numpy())


def estimate_frame(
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
    uncertainty: bool | ParameterCovariance = False,
) -> pd.DataFrame:
    """The estimates of every row of a log (spec §8), as columns :data:`ESTIMATE_COLUMNS`.

    :func:`~uhp.estimators.estimate.estimate_kinematics` sees ``q_m1``, ``q_m2``, ``n_SA``, ``n_SB``
    (non-numeric cells as NaN, see :func:`coerce_required`);
    :func:`~uhp.estimators.estimate.estimate_contact_force` then estimates the tangential part of
    the user's force on the handle, ``F_Cn_est_x/y/z``, from ``t``, the estimated ``(alpha,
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
        (:class:`uhp.estimators.differentiator.TrackingFilter`, docs/estimators.md; the online
        estimator's).
    dt : float, optional
        Sample period [s]; default the median positive step of ``t``.
    gap_tolerance : float
        Relative tolerance of a time step [-] (:data:`GAP_TOLERANCE`): a step within that
        fraction of the period continues a run (:func:`uhp.estimators.differentiator.runs`).
    rates : bool
        Also give :data:`RATE_COLUMNS` (the force estimator's ``alpha_dot``, ``phi1_dot``
        and the handle's velocity ``P_Cn_dot``) before ``flag``, as the online estimator does.
    uncertainty : bool or ParameterCovariance
        Also give the standard uncertainties :data:`uhp.estimators.uncertainty.UNCERTAINTY_COLUMNS`
        (``P_Cn_x_std`` ... ``F_Cn_est_z_std``) after ``flag``: with the parameters' covariance
        given, or (``True``) the spec §6 tolerances around ``p``, and the spec §6 sensors
        (:mod:`uhp.estimators.uncertainty`; the inverse-dynamics force with a Savitzky-Golay
        differentiator only).

    Returns
    -------
    DataFrame
        The :data:`ESTIMATE_COLUMNS` (see :func:`estimates_to_frame`), one row per row of
        ``df``, in its order, with its index.

    Raises
    ------
    LogFormatError
        A required column is missing, or the options are unusable.
    """
    check_gap_tolerance(gap_tolerance)
    _check_required(df, "log")
    _check_uncertainty(uncertainty, force, causal, velocity)
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise LogFormatError(f"log: the sample period must be positive and finite, got {dt!r} s")
    q_m1, q_m2, n_SA, n_SB = (_float_column(df[c])[0] for c in ("q_m1", "q_m2", "n_SA", "n_SB"))
    t = _float_column(df["t"])[0]
    est = estimate_kinematics(p, np.stack([q_m1, q_m2], axis=-1), n_SA, n_SB)
    try:
        period = log_period(t) if dt is None else float(dt)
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
                dt=period if np.isfinite(period) else None, gap_tolerance=gap_tolerance,
            )  # fmt: skip
        except ValueError as exc:
            raise LogFormatError(f"log: cannot estimate the contact force: {exc}") from exc
    frame = estimates_to_frame(est, index=df.index, force=f_est if force else None)
    frame["flag"] |= _time_flags(t, period, gap_tolerance)
    frame = _with_rates(p, frame, est, f_est) if rates else frame
    if uncertainty is False:
        return frame
    from ..estimators import uncertainty as unc

    parts = unc.uncertainty_parts(
        p, t, np.stack([q_m1, q_m2], axis=-1), n_SA, n_SB,
        covariance=None if uncertainty is True else uncertainty, force=force, causal=causal,
        dt=period if np.isfinite(period) else None, gap_tolerance=gap_tolerance,
    )  # fmt: skip
    std = pd.DataFrame(parts.std, columns=list(unc.UNCERTAINTY_COLUMNS), index=df.index)
    return pd.concat([frame, std], axis=1)


def _check_uncertainty(uncertainty: object, force: str | None, causal: bool, velocity: str):
    if uncertainty is not False and (force == "momentum" or (causal and velocity == "tracking")):
        raise LogFormatError(
            "log: the uncertainty is propagated through the inverse-dynamics force with a "
            "Savitzky-Golay differentiator, not the momentum observer or the tracking filter"
        )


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
    (:class:`uhp.estimators.online.OnlineEstimator`: causal, the tracking filter's rates, the
    momentum observer by default).  A log that goes back in time is not sorted: the estimator flags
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
        Every column of ``df``, then :data:`uhp.estimators.online.COLUMNS` (the spec §8 estimates,
        the rates, ``flag``); same rows, same order, same index.
    counts : dict of Flag to int

    Raises
    ------
    LogFormatError
        A required column is missing, or a setting is unusable.
    """
    frame = estimate_frame_online(p, df, force=force, gain=gain, dt=dt, gap_tolerance=gap_tolerance)
    return _appended(df, frame), flag_counts(frame["flag"].to_numpy())


def estimate_frame_online(
    p: Params,
    df: pd.DataFrame,
    *,
    force: Literal["momentum", "inverse-dynamics"] = "momentum",
    gain: float = MOMENTUM_GAIN,
    dt: float | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
) -> pd.DataFrame:
    """The online estimator's columns (:data:`uhp.estimators.online.COLUMNS`) of every row of a log,
    with its index (:func:`estimate_log_online`)."""
    _check_required(df, "log")
    t, q_m1, q_m2, n_SA, n_SB = (_float_column(df[c])[0] for c in REQUIRED_COLUMNS)
    try:
        period = log_period(t) if dt is None else float(dt)
        est = OnlineEstimator(p, dt=period, force=force, gain=gain, gap_tolerance=gap_tolerance)
    except ValueError as exc:
        raise LogFormatError(f"log: cannot run the online estimator: {exc}") from exc
    out = est.step_many(t, q_m1, q_m2, n_SA, n_SB)
    frame = pd.DataFrame(out, columns=list(COLUMNS), index=df.index)
    frame["flag"] = frame["flag"].astype(np.int64)
    return frame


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
