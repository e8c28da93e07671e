"""Column and unit maps of rig logs (``--map MAP.toml``): a lab's names and units to spec §8.

A rig logs with its own channel names and the sensors' native units (encoder counts, mm, ms,
motor current).  A map says, per spec column, where it is in the log and in what unit, and the
readers convert it to SI on reading (docs/logs.md)::

    [columns]            # spec name = name in the log
    t = "Time"
    q_m1 = "Encoder 1"
    [units]              # spec name = unit of that column in the log
    t = "ms"             # s, ms, us; or "labview" (absolute LabVIEW timestamps)
    q_m1 = "counts"      # rad, deg, counts (needs [encoder] counts_per_rev, at the drum)
    n_SA = "mm"          # m, mm; V or code (ADC codes) with a [scale] in SI per unit
    tau_m1 = "A"         # N m, mN m, or A (motor current, times N eta k_t of the parameters)
    [scale]              # SI = unit(sign * scale * (raw - offset))
    [offset]
    [sign]               # +1 or -1 (default +1)
    [tdms]               # a format's own options, in the table of its name
    group = "Sensors"
    [encoder]
    counts_per_rev = 52000
    [motor]
    k_t_reported = 0.0302

Converting is :meth:`Converter.si`: one raw column to SI, with the time origin of the log
(absolute timestamps become seconds since the log's first finite sample) fixed once so that
a log read in chunks converts exactly as a whole one.  :func:`check_plausible` refuses a log
whose values cannot be SI, naming the column and the unit it probably is in.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.flags import GAP_TOLERANCE
from ..model.params import Params, nominal
from . import formats

__all__ = [
    "GAP_TOLERANCE",
    "SPEC_KINDS",
    "UNITS",
    "Converter",
    "LogMap",
    "MapError",
    "check_plausible",
    "default_converter",
    "load_map",
    "map_from_dict",
    "map_tables",
]


#: The physical kind of every spec §8 input column.
SPEC_KINDS: dict[str, str] = {
    "t": "time",
    "q_m1": "angle", "q_m2": "angle",
    "n_SA": "length", "n_SB": "length",
    "tau_m1": "torque", "tau_m2": "torque",
    "incl_x": "angle", "incl_y": "angle",
    "F_Cn_x": "force", "F_Cn_y": "force", "F_Cn_z": "force",
}  # fmt: skip

#: Units a map may give, by kind: unit -> factor to SI (``None``: converted specially).
UNITS: dict[str, dict[str, float | None]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "labview": None},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0, "counts": None},
    "length": {"m": 1.0, "mm": 1e-3, "V": 1.0, "code": 1.0},
    "torque": {"N m": 1.0, "mN m": 1e-3, "A": None},
    "force": {"N": 1.0, "mN": 1e-3},
}
#: Units that are not a physical unit: they need a ``[scale]`` (SI per unit).
_NEEDS_SCALE = {"V", "code"}
_ALIASES = {"µs": "us", "Nm": "N m", "N·m": "N m", "mNm": "mN m", "mN·m": "mN m"}
_COLUMN_TABLES = ("columns", "units", "scale", "offset", "sign")
_DEVICE_TABLES = ("encoder", "motor")


def map_tables() -> tuple[str, ...]:
    """A map's tables: the columns', then one per registered format with options (``tdms``),
    then the devices'."""
    options = tuple(f.name for f in formats.formats() if f.has_options)
    return (*_COLUMN_TABLES, *options, *_DEVICE_TABLES)


class MapError(ValueError):
    """A map file is invalid, or a log does not fit its map; the message is one line."""


@dataclass(frozen=True)
class LogMap:
    """A log's column names and units (spec name -> value); empty for a spec §8 SI log.

    Attributes
    ----------
    columns : dict of str to str
        Spec name -> column (channel) name in the log; unmapped spec names are their own.
    units : dict of str to str
        Spec name -> unit of that column in the log (default SI).
    scale, offset, sign : dict of str to float
        ``SI = unit(sign * scale * (raw - offset))`` per spec name (defaults 1, 0, +1).
    format_options : dict of str to dict
        Each log format's own options, by format name, from the map's table of that name
        (``{"tdms": {"group": "Sensors"}}``: the TDMS group of the channels, optional when the
        file has one group); see :meth:`read_options`.
    counts_per_rev : float or None
        Encoder counts per drum revolution (for ``counts``).
    k_t_reported : float or None
        Torque constant [N m/A] the drive reports torque with: a torque column in N m (the
        default) or mN m is rescaled by ``k_t / k_t_reported`` to the parameter set's ``k_t`` of
        that drum (default: the nominal ``k_t``, so nothing changes with the nominal set).
    source : str
        Where the map came from (for messages).
    """

    columns: Mapping[str, str] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    scale: Mapping[str, float] = field(default_factory=dict)
    offset: Mapping[str, float] = field(default_factory=dict)
    sign: Mapping[str, float] = field(default_factory=dict)
    format_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    counts_per_rev: float | None = None
    k_t_reported: float | None = None
    source: str = "no map"

    def name(self, spec: str) -> str:
        """The log's name of spec column ``spec``."""
        return self.columns.get(spec, spec)

    def read_options(self) -> formats.ReadOptions:
        """What the readers take from the map: the formats' options and the log's name of
        ``t`` (:class:`uhp.logs.formats.ReadOptions`)."""
        return formats.ReadOptions(self.format_options, self.name("t"))

    def is_identity(self) -> bool:
        """Whether the map changes nothing (spec names, SI units)."""
        return not (self.columns or self.units or self.scale or self.offset or self.sign)


def _table(data: Mapping[str, Any], key: str, src: str) -> dict[str, Any]:
    t = data.get(key, {})
    if not isinstance(t, Mapping):
        raise MapError(f"{src}: [{key}] must be a table")
    return dict(t)


def _spec_keys(table: dict[str, Any], key: str, src: str) -> None:
    for name in table:
        if name not in SPEC_KINDS:
            raise MapError(
                f"{src}: [{key}] {name}: not a spec §8 input column "
                f"(expected one of {', '.join(SPEC_KINDS)})"
            )


def _numbers(table: dict[str, Any], key: str, src: str) -> dict[str, float]:
    out = {}
    for name, v in table.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise MapError(f"{src}: [{key}] {name}: must be a finite number, got {v!r}")
        out[name] = float(v)
    return out


def _units(table: dict[str, Any], src: str) -> dict[str, str]:
    out = {}
    for name, unit in table.items():
        unit = _ALIASES.get(str(unit).strip(), str(unit).strip())
        known = UNITS[SPEC_KINDS[name]]
        if unit not in known:
            raise MapError(
                f"{src}: [units] {name} = {unit!r}: unknown unit for a {SPEC_KINDS[name]} "
                f"(expected one of {', '.join(known)})"
            )
        out[name] = unit
    return out


def _positive(section: dict[str, Any], key: str, where: str, src: str) -> float | None:
    v = section.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not (v > 0 and math.isfinite(v)):
        raise MapError(f"{src}: [{where}] {key}: must be a positive number, got {v!r}")
    return float(v)


def map_from_dict(data: Mapping[str, Any], source: str = "map") -> LogMap:
    """Build and check a :class:`LogMap` from the TOML layout (see the module docstring).

    Raises
    ------
    MapError
        Unknown table or spec name, a unit that is not one of :data:`UNITS` for that column,
        a missing ``[scale]`` for V or codes, a missing ``counts_per_rev`` for counts, two
        spec names mapped to one column, a sign other than +-1.
    """
    tables = map_tables()
    for key in data:
        if key not in tables:
            raise MapError(f"{source}: unknown table [{key}] (expected {', '.join(tables)})")
    tabs = {k: _table(data, k, source) for k in tables}
    for k in ("columns", "units", "scale", "offset", "sign"):
        _spec_keys(tabs[k], k, source)
    columns = {k: str(v) for k, v in tabs["columns"].items()}
    seen: dict[str, str] = {}
    for spec, col in columns.items():
        if col in seen:
            raise MapError(f"{source}: [columns] {seen[col]} and {spec} are both {col!r}")
        seen[col] = spec
    units = _units(tabs["units"], source)
    m = LogMap(
        columns=columns,
        units=units,
        scale=_numbers(tabs["scale"], "scale", source),
        offset=_numbers(tabs["offset"], "offset", source),
        sign=_numbers(tabs["sign"], "sign", source),
        format_options=_format_options(tabs, source),
        counts_per_rev=_positive(tabs["encoder"], "counts_per_rev", "encoder", source),
        k_t_reported=_positive(tabs["motor"], "k_t_reported", "motor", source),
        source=source,
    )
    for name, s in m.sign.items():
        if s not in (1.0, -1.0):
            raise MapError(f"{source}: [sign] {name}: must be +1 or -1, got {s:g}")
    for name, unit in units.items():
        if unit in _NEEDS_SCALE and name not in m.scale:
            raise MapError(f"{source}: [units] {name} = {unit!r} needs a [scale] (SI per {unit})")
        if unit == "counts" and m.counts_per_rev is None:
            raise MapError(f"{source}: [units] {name} = 'counts' needs [encoder] counts_per_rev")
    return m


def _format_options(tabs: dict[str, dict[str, Any]], src: str) -> dict[str, dict[str, Any]]:
    """Each format's options from its table, as the format parses them."""
    out = {}
    for fmt in formats.formats():
        if fmt.has_options:
            try:
                out[fmt.name] = fmt.parse_options(tabs[fmt.name])
            except ValueError as exc:
                raise MapError(f"{src}: [{fmt.name}] {' '.join(str(exc).split())}") from exc
    return out


def load_map(path: str | Path) -> LogMap:
    """Read a map file (TOML); see :func:`map_from_dict` for what is checked.

    Raises
    ------
    MapError
        The file cannot be read, is not UTF-8 or not TOML, or the map is invalid.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
        data = tomllib.loads(text)
    except OSError as exc:
        raise MapError(f"{path}: cannot read map: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not a UTF-8 text file (byte {exc.start})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise MapError(f"{path}: not valid TOML: {' '.join(str(exc).split())}") from exc
    return map_from_dict(data, str(path))


def _seconds(raw: np.ndarray, origin: Any) -> np.ndarray:
    """Timestamps (datetime64) as seconds since ``origin`` (exact integer nanoseconds first)."""
    ns = raw.astype("datetime64[ns]").astype(np.int64)
    bad = raw.astype("datetime64[ns]") != raw.astype("datetime64[ns]")  # NaT
    out = (ns - np.int64(origin)).astype(float) * 1e-9
    out[bad] = np.nan
    return out


@dataclass(frozen=True)
class Converter:
    """Converts raw log columns to SI with a :class:`LogMap` and a parameter set.

    Attributes
    ----------
    logmap : LogMap
    p : Params
        The parameter set in use (motor current to drum torque: ``N eta k_t``).
    t_origin : float or int or None
        Time origin of absolute timestamps (LabVIEW seconds, or datetime64 nanoseconds): the
        log's first finite time.  Set by :meth:`anchored` from the first rows of the log.
    """

    logmap: LogMap
    p: Params
    t_origin: float | int | None = None

    def anchored(self, raw_t: np.ndarray) -> Converter:
        """This converter with the time origin taken from ``raw_t`` (the log's first rows)."""
        raw_t = np.asarray(raw_t)
        if np.issubdtype(raw_t.dtype, np.datetime64):
            ns = raw_t.astype("datetime64[ns]")
            ok = ns[~np.isnat(ns)]
            return replace(self, t_origin=int(ok[0].astype(np.int64)) if ok.size else 0)
        if self.logmap.units.get("t") == "labview":
            vals = np.asarray(raw_t, float)
            ok = vals[np.isfinite(vals)]
            return replace(self, t_origin=float(ok[0]) if ok.size else 0.0)
        return self

    def si(self, spec: str, raw: np.ndarray) -> np.ndarray:
        """Spec column ``spec`` in SI from its raw values (float64; NaN stays NaN).

        ``SI = unit(sign * scale * (raw - offset))``; counts are ``2 pi / counts_per_rev``
        rad; motor current [A] is ``N_gear eta_gear k_t`` N m at the drum; a torque in N m (the
        default) or mN m is rescaled by drum ``j``'s ``k_t / k_t_reported`` (1 with the nominal
        set); absolute times are seconds since the log's first.
        """
        m = self.logmap
        raw = np.asarray(raw)
        if spec == "t" and np.issubdtype(raw.dtype, np.datetime64):
            return _seconds(raw, self.t_origin or 0)
        x = self._linear(spec, raw)
        if SPEC_KINDS.get(spec) != "torque":
            return self._converted(spec, x)
        drum = int(spec[-1]) - 1  # tau_m1, tau_m2
        if m.units.get(spec) == "A":  # motor current to drum torque
            mo = self.p.motors[drum]
            return x * (mo.N_gear * mo.eta_gear * mo.k_t)
        reported = m.k_t_reported or nominal().motors[drum].k_t
        factor = UNITS["torque"][m.units.get(spec, "N m")] * self.p.motors[drum].k_t / reported
        return x if factor == 1.0 else x * factor

    def _linear(self, spec: str, raw: np.ndarray) -> np.ndarray:
        """``sign * scale * (raw - offset)`` (float64)."""
        m = self.logmap
        x = np.asarray(raw, dtype=float)
        if spec in m.offset:
            x = x - m.offset[spec]
        if spec in m.scale or spec in m.sign:
            x = m.sign.get(spec, 1.0) * m.scale.get(spec, 1.0) * x
        return x

    def _converted(self, spec: str, x: np.ndarray) -> np.ndarray:
        """A column other than a torque from its map unit to SI."""
        unit = self.logmap.units.get(spec)
        if unit is None:
            return x
        factor = UNITS[SPEC_KINDS[spec]][unit]
        if factor is not None:
            return x if factor == 1.0 else x * factor
        if unit == "labview":
            return x - (self.t_origin or 0.0)
        return x * (2.0 * math.pi / self.logmap.counts_per_rev)  # type: ignore[operator]  # counts


# ---------------------------------------------------------------------------------------------
# plausibility of a log in SI

#: A sample period outside this range [s] is no rate a UHP logs at (100 kHz to 10 Hz).
PLAUSIBLE_PERIOD = (1e-5, 0.1)
#: Largest median |q_m| [rad] at the drums: a few turns of cable (counts or degrees beyond).
PLAUSIBLE_DRUM_ANGLE = 50.0
#: Largest median |incl| [rad]: the bar tilts at most some 14 deg in the workspace.
PLAUSIBLE_TILT = 1.0
#: The median |n| may not exceed the stroke by this factor.
PLAUSIBLE_STROKE_FACTOR = 10.0


def _median_abs(x: np.ndarray) -> float:
    x = np.abs(np.asarray(x, float))
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else 0.0


def _guess(value: float, limit: float, candidates: tuple[tuple[str, float], ...]) -> str:
    for unit, factor in candidates:
        if value * factor <= limit:
            return f"probably {unit}"
    return "unit unknown"


def _check_period(dt: float, col: str, src: str) -> None:
    lo, hi = PLAUSIBLE_PERIOD
    if lo <= dt <= hi:
        return
    if dt > hi:
        hint = next((f"probably {u}" for u, f in (("ms", 1e-3), ("us", 1e-6)) if dt * f <= hi), "")
        hint = hint or "unit unknown"
    else:
        hint = "probably not seconds"
    raise MapError(
        f"{src}: column {col}: sample period {dt:.6g} s is implausible for a UHP log "
        f"({1 / hi:g} Hz to {1 / lo:g} Hz); {hint} (give its unit in a --map [units] t)"
    )


def check_plausible(si: Mapping[str, np.ndarray], p: Params, logmap: LogMap, src: str) -> None:
    """Refuse a log whose SI values cannot be SI (docs/logs.md, "Plausibility").

    Checks the median sample period (:data:`PLAUSIBLE_PERIOD`), the median ``|q_m|``
    (:data:`PLAUSIBLE_DRUM_ANGLE`), ``|incl|`` (:data:`PLAUSIBLE_TILT`) and ``|n_SA|``,
    ``|n_SB|`` (:data:`PLAUSIBLE_STROKE_FACTOR` times ``n_max``).  Medians, so that a few
    bad rows (which are flagged, not refused) do not refuse a log.

    Raises
    ------
    MapError
        Naming the log's column, the value and the unit it probably is in.
    """
    t = np.asarray(si["t"], float)
    steps = np.diff(t)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if steps.size:
        _check_period(float(np.median(steps)), logmap.name("t"), src)
    checks = (
        (("q_m1", "q_m2"), PLAUSIBLE_DRUM_ANGLE, "rad", (("deg", math.pi / 180.0),)),
        (("incl_x", "incl_y"), PLAUSIBLE_TILT, "rad", (("deg", math.pi / 180.0),)),
        (
            ("n_SA", "n_SB"),
            PLAUSIBLE_STROKE_FACTOR * p.drive.n_max,
            "m",
            (("mm", 1e-3), ("um", 1e-6)),
        ),
    )
    for names, limit, unit, candidates in checks:
        for name in names:
            if name not in si:
                continue
            v = _median_abs(si[name])
            if v > limit:
                hint = _guess(v, limit, candidates)
                if unit == "rad" and hint == "unit unknown":
                    hint = "probably encoder counts (give [encoder] counts_per_rev)"
                raise MapError(
                    f"{src}: column {logmap.name(name)}: median |{name}| = {v:.6g} {unit} "
                    f"is implausible (at most {limit:g} {unit}); {hint}"
                )


def default_converter(p: Params | None = None) -> Converter:
    """The converter of a spec §8 SI log (no map)."""
    return Converter(LogMap(), p if p is not None else nominal())
