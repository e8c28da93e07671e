"""Standard uncertainties of the estimates (``uhp estimate --uncertainty``), by linearisation.

Every component of ``P_Cn``, ``F_Tr`` and ``F_Cn_est`` gets a standard uncertainty
(:data:`UNCERTAINTY_COLUMNS`: ``P_Cn_x_std`` ... ``F_Cn_est_z_std``), the square root of the
sum of four independent parts (docs/estimators.md §10):

* **Sensor noise** (spec §6, :class:`SensorNoise` from :class:`uhp.model.sensors.SensorConfig`):
  encoder quantisation (uniform, ``step/√12``), potentiometer white noise and ADC
  quantisation, white from sample to sample.  ``P_Cn`` and ``F_Tr`` are functions of one
  sample's readings: their variance is ``H Σ Hᵀ`` with ``H`` the Jacobian of the estimate with
  respect to ``(q_m1, q_m2, n_SA, n_SB)`` (central differences of
  :func:`uhp.estimators.estimate.estimate_kinematics`, batched over the log).  ``F_Cn_est`` also
  sees the readings of the other samples of its differentiator window: the Savitzky-Golay fit's own
  coefficients (:meth:`uhp.estimators.differentiator.Differentiator.coefficients`, including the
  one-sided fits at the ends of every run) carry the pose's noise into the smoothed ``q``,
  ``q̇`` and ``q̈``, and the force's Jacobians with respect to those and to ``F_Tr``
  (differences of :func:`uhp.model.dynamics.inverse_dynamics_and_contact_force`) into the force.
* **Potentiometer bow** (``±0.1 %`` FS, uniform, fixed per sensor: ``σ = 60 µm/√3`` of the
  bow amplitude): a systematic error, propagated like a parameter.  For a potentiometer that
  the parameter set calibrates (``p.sensors``, :class:`uhp.model.calibration.PotentiometerMap`)
  the estimators correct the bow, and what is left is the map's own error: its coefficients'
  covariance, factored into independent directions like the parameters', each moved ``±``
  through the estimator (to first order, the map's standard error at the reading,
  :meth:`~uhp.model.calibration.PotentiometerMap.std`, through the estimate's slope).
* **Parameters** (:class:`ParameterCovariance`): an identified set's covariance (the
  ``[covariance]`` table of its file, :func:`read_covariance`), or the spec §6 tolerance bands
  around a nominal set (:func:`tolerance_covariance`, from :mod:`uhp.twin.truth`: uniform bands,
  ``σ = half-width/√3``).  The covariance is factored into independent directions
  (:meth:`ParameterCovariance.directions`); the whole estimator runs once with the parameters
  moved by ``±`` each direction, and the central difference is that direction's contribution.
* **The estimator's known model error**: an unmodelled viscous joint damping of the Pantograph,
  as far as the user knows it (``joint_damping``: e.g. the damping that the Pantograph
  identification fits on its logs,
  :attr:`uhp.identify.pantograph.PantographIdentification.damping`; none by default, since a
  lab cannot know the twin's).
  (The span form of ``F_Tr``, which the spec's estimators used, was one more, up to 0.2 N in
  ``z``; the estimators now use the energy gradient the drive exerts, docs/estimators.md §10.)

The motor current does not enter these columns (``uhp estimate`` estimates them from the
encoders and potentiometers alone), and neither do the motor parameters.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.signal import oaconvolve
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..model import dynamics as dy
from ..model.calibration import SensorCalibration
from ..model.params import (
    DRUMS,
    ParameterError,
    Params,
    params_from_dict,
    params_to_dict,
    with_motors,
)
from ..model.sensors import SPEC_SENSORS, SensorConfig, potentiometer_reading
from ..model.tolerances import (
    N_DRAWS,
    SPEC_TOLERANCES,
    Tolerances,
    params_from_draws,
)
from .differentiator import GAP_TOLERANCE, Differentiator, log_period, runs
from .estimate import estimate_contact_force, estimate_kinematics

__all__ = [
    "ESTIMATED",
    "UNCERTAINTY_COLUMNS",
    "ParameterCovariance",
    "SensorNoise",
    "UncertaintyParts",
    "check_covariance",
    "covariance_from_table",
    "covariance_toml",
    "force_jacobian",
    "parameter_names",
    "parameter_values",
    "read_covariance",
    "reading_jacobian",
    "tolerance_covariance",
    "uncertainty_parts",
    "with_parameters",
]

_XYZ = ("x", "y", "z")
#: The estimate columns that get a standard uncertainty, in the order of the arrays here.
ESTIMATED: tuple[str, ...] = (
    *(f"P_Cn_{a}" for a in _XYZ),
    *(f"F_Tr_{a}" for a in _XYZ),
    *(f"F_Cn_est_{a}" for a in _XYZ),
)
#: Their standard-uncertainty columns (``<estimate>_std``, SI units of the estimate).
UNCERTAINTY_COLUMNS: tuple[str, ...] = tuple(f"{c}_std" for c in ESTIMATED)

# ---------------------------------------------------------------------------------------------
# parameters by dotted name ("drive.l1", "drive.k_S[0]", "pantograph.I_E[1][2]")

_NAME = re.compile(r"^([A-Za-z_][\w]*(?:\.[A-Za-z_]\w*)*)((?:\[\d+\])*)$")


def _path(name: str) -> tuple[list[str], list[int]]:
    m = _NAME.match(name)
    if m is None:
        raise ParameterError(name, "not a parameter name (e.g. drive.l1, drive.k_S[0])")
    return m.group(1).split("."), [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]


def _leaf(tree: Any, name: str) -> tuple[Any, Any]:
    """The container holding parameter ``name`` in a params dict, and its key or index."""
    keys, idx = _path(name)
    node, key = tree, None
    try:
        for k in keys[:-1]:
            node = node[k]
        key = keys[-1]
        for i in idx:
            node, key = node[key], i
        value = node[key]
    except (KeyError, IndexError, TypeError):
        raise ParameterError(name, "no such parameter") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(name, "not a single number (give an element, e.g. [0])")
    return node, key


def parameter_names(p: Params, sections: Sequence[str] = ("drive", "pantograph")) -> list[str]:
    """Every scalar parameter of ``sections`` by dotted name, arrays element by element."""

    def walk(prefix: str, v: Any) -> list[str]:
        if isinstance(v, dict):
            return [n for k, x in v.items() for n in walk(f"{prefix}.{k}", x)]
        if isinstance(v, list):
            return [n for i, x in enumerate(v) for n in walk(f"{prefix}[{i}]", x)]
        return [prefix]

    d = params_to_dict(p)
    return [n for s in sections for n in walk(s, d[s])]


def _drum_motor(name: str) -> tuple[int, str] | None:
    """``(drum index, field)`` of a per-drum motor name ``motor.drumJ.X``, else None."""
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "motor" and parts[1] in DRUMS:
        return DRUMS.index(parts[1]), parts[2]
    return None


def parameter_values(p: Params, names: Sequence[str]) -> np.ndarray:
    """The values of the parameters ``names`` (dotted; a drum's motor as ``motor.drum1.k_t``)
    of ``p`` [SI]."""
    d = params_to_dict(p)
    out = []
    for n in names:
        drum = _drum_motor(n)
        if drum is not None:
            out.append(float(getattr(p.motors[drum[0]], drum[1])))
            continue
        node, key = _leaf(d, n)
        out.append(float(node[key]))
    return np.array(out)


def with_parameters(p: Params, names: Sequence[str], values: np.ndarray) -> Params:
    """``p`` with the parameters ``names`` (dotted) set to ``values`` [SI] (validated)."""
    values = np.asarray(values, dtype=float)
    motor = {}
    for n, v in zip(names, values, strict=True):
        drum = _drum_motor(n)
        if drum is not None:
            motor.setdefault(drum[0], {})[drum[1]] = float(v)
    for j, changes in motor.items():
        p = with_motors(p, j, **changes)
    d = params_to_dict(p)
    for n, v in zip(names, values, strict=True):
        if _drum_motor(n) is None:
            node, key = _leaf(d, n)
            node[key] = float(v)
    return params_from_dict(d)


# ---------------------------------------------------------------------------------------------
# parameter covariance


@dataclass(frozen=True)
class ParameterCovariance:
    """Standard errors and correlations of named parameters (the ``[covariance]`` table).

    Attributes
    ----------
    names : tuple of str
        Dotted parameter names (``"drive.T0"``, ``"drive.k_S[0]"``, ``"pantograph.m[2]"``).
    std : (n,) array
        Standard uncertainties [SI units of each parameter], ``>= 0``.
    corr : (n, n) array
        Correlation matrix: symmetric, unit diagonal, entries in ``[-1, 1]``.
    """

    names: tuple[str, ...]
    std: np.ndarray
    corr: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        std = np.asarray(self.std, dtype=float).reshape(-1)
        corr = np.asarray(self.corr, dtype=float)
        object.__setattr__(self, "names", tuple(str(x) for x in self.names))
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "corr", corr)
        if len(set(self.names)) != n:
            raise ValueError("covariance: a parameter name repeats")
        if std.shape != (n,) or corr.shape != (n, n):
            raise ValueError(f"covariance: need {n} std and an {n}x{n} corr for {n} names")
        if not (np.all(np.isfinite(std)) and np.all(std >= 0)):
            raise ValueError("covariance: std must be finite and >= 0")
        if not np.all(np.isfinite(corr)) or np.any(np.abs(corr) > 1.0 + 1e-9):
            raise ValueError("covariance: corr entries must be finite and in [-1, 1]")
        if not (np.allclose(corr, corr.T, atol=1e-9) and np.allclose(np.diag(corr), 1.0)):
            raise ValueError("covariance: corr must be symmetric with a unit diagonal")

    @classmethod
    def from_cov(cls, names: Sequence[str], cov: np.ndarray) -> ParameterCovariance:
        """From a covariance matrix [SI²]; parameters with zero variance are kept, corr 0."""
        cov = np.asarray(cov, dtype=float)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        s = np.where(std > 0, std, 1.0)
        corr = np.clip(cov / np.outer(s, s), -1.0, 1.0)
        corr[std == 0, :] = corr[:, std == 0] = 0.0
        np.fill_diagonal(corr, 1.0)
        return cls(tuple(names), std, 0.5 * (corr + corr.T))

    @property
    def cov(self) -> np.ndarray:
        """The covariance matrix ``diag(std) corr diag(std)`` [SI²]."""
        return self.corr * np.outer(self.std, self.std)

    def directions(self) -> np.ndarray:
        """Independent parameter changes ``(k, n)`` [SI] whose outer products sum to
        :attr:`cov`: the eigenvectors of ``corr`` scaled by ``std`` and the square roots of
        the eigenvalues (those below ``1e-12`` of the largest dropped), block by block of
        correlated parameters."""
        n = len(self.names)
        if n == 0:
            return np.zeros((0, 0))
        out = []
        # One block of correlated parameters at a time: a direction then moves only the
        # parameters of its block (uncorrelated ones alone), whatever eigh does with equal
        # eigenvalues.
        _, block = connected_components(csr_matrix(np.abs(self.corr) > 0), directed=False)
        for b in np.unique(block):
            idx = np.flatnonzero(block == b)
            lam, V = np.linalg.eigh(self.corr[np.ix_(idx, idx)])
            for j in np.flatnonzero(lam > 1e-12 * max(lam.max(), 1e-300)):
                d = np.zeros(n)
                d[idx] = self.std[idx] * V[:, j] * np.sqrt(lam[j])
                if np.any(d != 0):
                    out.append(d)
        return np.array(out).reshape(-1, n)

    def merged(self, other: ParameterCovariance) -> ParameterCovariance:
        """These parameters, then ``other``'s that are not among them (uncorrelated): an
        identified set's covariance completed by the tolerances of what it did not identify."""
        extra = [i for i, n in enumerate(other.names) if n not in self.names]
        n, m = len(self.names), len(extra)
        corr = np.eye(n + m)
        corr[:n, :n] = self.corr
        corr[n:, n:] = other.corr[np.ix_(extra, extra)]
        names = (*self.names, *(other.names[i] for i in extra))
        return ParameterCovariance(names, np.r_[self.std, other.std[extra]], corr)


def check_covariance(p: Params, cov: ParameterCovariance) -> None:
    """Refuse a covariance that the propagation cannot use with ``p``.

    Raises
    ------
    ParameterError
        A name is not a parameter of ``p``, or moving the parameters by one standard deviation
        along a direction of :meth:`ParameterCovariance.directions` makes an invalid set (the
        message names the parameters of that direction).
    """
    try:
        base = parameter_values(p, cov.names)
    except ParameterError as exc:
        raise ParameterError("[covariance]", str(exc)) from None
    for d in cov.directions():
        for sign in (1.0, -1.0):
            try:
                with_parameters(p, cov.names, base + sign * d)
            except ParameterError as exc:
                moved = ", ".join(n for n, x in zip(cov.names, d, strict=True) if x != 0)
                raise ParameterError(
                    "[covariance]", f"one standard deviation of {moved} gives {exc}"
                ) from None


def tolerance_covariance(
    p: Params, tolerances: Tolerances = SPEC_TOLERANCES
) -> ParameterCovariance:
    """The covariance of the spec §6 tolerances around ``p`` (a nominal set).

    The truth robot's parameters are a linear map of uniform draws in ``[-1, 1]``
    (:func:`uhp.model.tolerances.params_from_draws`, with its bands and its mixing of the
    principal second moments into the inertias); each draw has variance ``1/3``, so the
    covariance is ``T Tᵀ / 3`` with ``T`` the parameters' change per unit draw, computed by
    calling ``params_from_draws`` with one draw at a time.  Only the drive and Pantograph parameters
    are kept (the motor's do not enter the estimates), and only those with a band.  (A slider
    extension ``d1 = 0`` is reflected at zero by the draws: its band is taken as ``±``.)
    """
    names = parameter_names(p)
    base = parameter_values(p, names)
    T = np.empty((len(names), N_DRAWS))
    for i in range(N_DRAWS):
        u = np.zeros(N_DRAWS)
        u[i] = 1.0
        T[:, i] = parameter_values(params_from_draws(p, u, tolerances), names) - base
    cov = T @ T.T / 3.0
    keep = np.flatnonzero(np.diag(cov) > 0)
    return ParameterCovariance.from_cov([names[i] for i in keep], cov[np.ix_(keep, keep)])


def covariance_from_table(
    table: Mapping[str, Any], source: str = "[covariance]"
) -> ParameterCovariance:
    """A :class:`ParameterCovariance` from a ``[covariance]`` table (``names``, ``std``,
    ``corr``), as :func:`covariance_toml` writes it.

    Raises
    ------
    ParameterError
        A key is missing or has the wrong type or shape, or the matrix is not a correlation
        matrix; the message names ``source`` and the cause.
    """
    for key in ("names", "std", "corr"):
        if key not in table:
            raise ParameterError(source, f"missing key {key!r} (needs names, std, corr)")
    names, std, corr = table["names"], table["std"], table["corr"]
    if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise ParameterError(f"{source}.names", "must be a list of parameter names")
    try:
        std_a = np.array(std, dtype=float)
        corr_a = np.array(corr, dtype=float)
        return ParameterCovariance(tuple(names), std_a, corr_a)
    except (TypeError, ValueError) as exc:
        raise ParameterError(source, str(exc).removeprefix("covariance: ")) from None


def read_covariance(path: str | Path) -> ParameterCovariance | None:
    """The ``[covariance]`` table of a parameter file, or None when it has none.

    Raises
    ------
    ParameterError
        The file cannot be read or parsed, or its table is malformed (names the file).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(str(path), f"cannot read the covariance: {exc}") from None
    if "covariance" not in data:
        return None
    return covariance_from_table(data["covariance"], f"{path}: [covariance]")


def covariance_toml(cov: ParameterCovariance) -> str:
    """The ``[covariance]`` table as TOML text (floats in their shortest exact form), for an
    identified parameter file; :func:`covariance_from_table` reads it back equal."""
    rows = ",\n  ".join("[" + ", ".join(repr(float(x)) for x in r) + "]" for r in cov.corr)
    return (
        "[covariance]\n"
        f"names = [{', '.join(json.dumps(n) for n in cov.names)}]\n"
        f"std = [{', '.join(repr(float(s)) for s in cov.std)}]\n"
        f"corr = [\n  {rows},\n]\n"
    )


# ---------------------------------------------------------------------------------------------
# sensor noise


@dataclass(frozen=True)
class SensorNoise:
    """The spec §6 sensor errors that the estimates see, as standard deviations (SI).

    Attributes
    ----------
    encoder_std : float
        Encoder quantisation, ``step/√12`` [rad] (0 unquantised).
    pot_std : float
        Potentiometer white noise and ADC quantisation, ``√(σ² + LSB²/12)`` [m].
    pot_bow_std : float
        Bow amplitude, uniform in ``±bow_max``: ``bow_max/√3`` [m], fixed per sensor.
    pot_range : float
        The potentiometer's half range ``R`` of the bow's shape ``1 - (n/R)²`` [m].
    """

    encoder_std: float
    pot_std: float
    pot_bow_std: float
    pot_range: float

    @classmethod
    def from_config(cls, config: SensorConfig = SPEC_SENSORS) -> SensorNoise:
        """From the sensors' datasheet (:class:`uhp.model.sensors.SensorConfig`)."""
        enc = config.encoder_step / math.sqrt(12.0) if config.encoder_quantise else 0.0
        adc = config.adc_step**2 / 12.0 if config.pot_quantise else 0.0
        return cls(
            encoder_std=enc,
            pot_std=math.sqrt(config.pot_noise_std**2 + adc),
            pot_bow_std=config.pot_bow_max / math.sqrt(3.0),
            pot_range=config.pot_range,
        )

    @property
    def variances(self) -> np.ndarray:
        """``(σ²_q_m1, σ²_q_m2, σ²_n_SA, σ²_n_SB)`` of the white part [rad², m²]."""
        return np.array([self.encoder_std**2] * 2 + [self.pot_std**2] * 2)

    def bowed(self, n: np.ndarray, bow: float) -> np.ndarray:
        """A reading ``n`` [m] with a bow of amplitude ``bow`` [m] added (the twin's formula,
        :func:`uhp.model.sensors.potentiometer_reading` without noise or quantisation)."""
        return potentiometer_reading(n, bow, 0.0, self.pot_range, 0.0, 1.0, 1.0, False)


# ---------------------------------------------------------------------------------------------
# the estimator the propagation follows


class _Setup(NamedTuple):
    """The options of the estimator whose uncertainty is propagated."""

    force: bool  #: estimate F_Cn (inverse dynamics) or leave it NaN
    diff: Differentiator  #: the Savitzky-Golay differentiator of the inverse dynamics
    dt: float | None  #: the sample period [s] (None: fewer than two increasing times)
    tol: float  #: relative tolerance of a time step


def _setup(t: np.ndarray, force: str | None, causal: bool, dt: float | None, tol: float) -> _Setup:
    if force not in (None, "inverse-dynamics"):
        raise ValueError(
            f"uncertainty: only the inverse-dynamics force estimator is propagated, not {force!r}"
        )
    if dt is None:
        try:
            dt = log_period(t)
        except ValueError:
            dt = None
    return _Setup(force is not None, Differentiator(causal=causal), dt, tol)


def _estimates(p: Params, t, q_m, n_SA, n_SB, s: _Setup, base=None):
    """``(N, 9)`` estimates of :data:`ESTIMATED` as :func:`uhp.logs.files.estimate_frame` computes
    them, the kinematic estimate, and the force estimate (or None).

    ``base``: the ``(kinematic, force)`` estimates of the same readings with other parameters.
    Where this set gives the same pose ``(alpha, phi1)`` (a parameter that moves only ``F_Tr``
    or the dynamics), the differentiator's output is the same, and the force is the inverse
    dynamics of the base's derivatives (what the estimator computes, without differentiating
    again)."""
    est = estimate_kinematics(p, q_m, n_SA, n_SB)
    out = np.full((len(t), 9), np.nan)
    out[:, :3], out[:, 3:6] = est.P_Cn, est.F_Tr
    f = None
    same = base is not None and base[1] is not None
    same = same and all(
        np.array_equal(getattr(est, k), getattr(base[0], k), equal_nan=True)
        for k in ("alpha", "phi1")
    )
    if same:
        f = base[1]
        F = dy.inverse_dynamics_and_contact_force(p, f.q, f.q_dot, f.q_ddot, est.F_Tr).F_Cn
        out[:, 6:] = np.where(np.isfinite(f.F_Cn), F, np.nan)
    elif s.force:
        f = estimate_contact_force(
            p, t, np.stack([est.alpha, est.phi1], axis=-1), est.F_Tr,
            differentiator=s.diff, dt=s.dt, gap_tolerance=s.tol,
        )  # fmt: skip
        out[:, 6:] = f.F_Cn
    return out, est, f


def _central(f, x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``∂f/∂x`` ``(N, m, n)`` by central differences of steps ``h`` (n,), over the samples."""
    cols = []
    for j, hj in enumerate(h):
        e = np.zeros(x.shape[-1])
        e[j] = hj
        cols.append((f(x + e) - f(x - e)) / (2.0 * hj))
    return np.stack(cols, axis=-1)


# Central-difference steps: the readings (q_m [rad], n_S [m]); the force's (q, q̇, q̈, F_Tr).
_READING_STEPS = np.array([1e-5, 1e-5, 1e-6, 1e-6])
_FORCE_STEPS = np.array([1e-6, 1e-6, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2])


def reading_jacobian(p: Params, q_m: np.ndarray, n_SA, n_SB) -> np.ndarray:
    """``∂(P_Cn, F_Tr, alpha, phi1)/∂(q_m1, q_m2, n_SA, n_SB)`` per sample, ``(N, 8, 4)``
    [m/rad, m/m, N/rad, N/m, -, 1/m], by central differences of
    :func:`uhp.estimators.estimate.estimate_kinematics` (NaN where the estimate is)."""
    y = np.column_stack([q_m, n_SA, n_SB])

    def f(y: np.ndarray) -> np.ndarray:
        e = estimate_kinematics(p, y[:, :2], y[:, 2], y[:, 3])
        return np.column_stack([e.P_Cn, e.F_Tr, e.alpha, e.phi1])

    return _central(f, y, _READING_STEPS)


def force_jacobian(p: Params, q, q_dot, q_ddot, F_Tr) -> np.ndarray:
    """``∂F_Cn/∂(q, q̇, q̈, F_Tr)`` per sample, ``(N, 3, 9)``, by central differences of
    :func:`uhp.model.dynamics.inverse_dynamics_and_contact_force` (the inverse dynamics' force)."""
    x = np.column_stack([q, q_dot, q_ddot, F_Tr])

    def f(x: np.ndarray) -> np.ndarray:
        return dy.inverse_dynamics_and_contact_force(
            p, x[:, :2], x[:, 2:4], x[:, 4:6], x[:, 6:]
        ).F_Cn

    return _central(f, x, _FORCE_STEPS)


# ---------------------------------------------------------------------------------------------
# white sensor noise through the Savitzky-Golay fits

#: The pairs ``(a, b)`` of derivative orders (0: smoothed value, 1: rate, 2: acceleration).
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@lru_cache(maxsize=4096)
def _coeffs(diff: Differentiator, w: int, pos: int, dt: float) -> np.ndarray:
    """The fit's coefficients ``(3, w)`` of orders 0-2 at ``pos`` of a ``w``-sample window."""
    return np.stack([diff.coefficients(a, dt, n=w, pos=pos) for a in range(3)])


def _fit_rows(diff: Differentiator, n: int, dt: float):
    """For a run of ``n`` rows, the fit's window length ``w`` and, per row, the window's first
    row, the row's position in it and whether it has a fit (as
    :func:`uhp.estimators.differentiator.differentiate` fits them: centred, one-sided at the run's
    ends, past-only when causal); None for a run too short to fit."""
    k = np.arange(n)
    if diff.causal:
        w = diff.samples(dt)
        if n < w:
            return None
        start = np.maximum(k - w + 1, 0)
        return w, start, k - start, k >= w - 1
    w = min(diff.samples(dt), n if n % 2 else n - 1)
    if w < diff.min_samples(dt):
        return None
    start = np.clip(k - w // 2, 0, n - w)
    return w, start, k - start, np.ones(n, dtype=bool)


def _window_sums(diff: Differentiator, Q: np.ndarray, dt: float):
    """Per row of one run: ``S_ab = Σ_j c_a[j] c_b[j] Q_j`` over its window for the
    :data:`_PAIRS` ``(n, 6, 3)`` (``Q`` as ``(n, 3)``: the 00, 01, 11 entries of a symmetric
    2×2), and its own coefficients ``c_a[row]`` ``(n, 3)``; NaN for rows without a fit."""
    n = Q.shape[0]
    S, own = np.full((n, len(_PAIRS), 3), np.nan), np.full((n, 3), np.nan)
    fit = _fit_rows(diff, n, dt)
    if fit is None:
        return S, own
    w, start, pos, have = fit
    for pv in np.unique(pos[have]):
        rows = np.flatnonzero(have & (pos == pv))
        c = _coeffs(diff, w, int(pv), dt)
        kern = np.stack([c[a] * c[b] for a, b in _PAIRS])  # (6, w)
        own[rows] = c[:, pv]
        if rows.size > 16:  # the interior: one correlation over the run
            for i, kv in enumerate(kern):
                corr = oaconvolve(Q, kv[::-1, None], mode="valid", axes=0)
                S[rows, i] = corr[start[rows]]
        else:  # a one-sided fit at a run's end: one row per position
            for r in rows:
                S[r] = kern @ Q[start[r] : start[r] + w]
    return S, own


def _sym2(s: np.ndarray) -> np.ndarray:
    """``(..., 3)`` entries 00, 01, 11 as ``(..., 2, 2)`` symmetric matrices."""
    return np.stack(
        [np.stack([s[..., 0], s[..., 1]], -1), np.stack([s[..., 1], s[..., 2]], -1)], -2
    )


def _force_noise(p, t, est, f, Jy, var, s: _Setup) -> np.ndarray:
    """Covariance ``(N, 3, 3)`` of the inverse-dynamics ``F_Cn`` from white reading noise."""
    F_Tr = np.asarray(est.F_Tr)
    Jf = force_jacobian(p, f.q, f.q_dot, f.q_ddot, F_Tr)
    A, P = Jf[:, :, 6:], (Jf[:, :, 0:2], Jf[:, :, 2:4], Jf[:, :, 4:6])
    H, G = Jy[:, 3:6, :], Jy[:, 6:8, :]
    R = np.einsum("nik,k,njk->nij", H, var, H)
    Qm = np.einsum("nik,k,njk->nij", G, var, G)
    Q3 = np.stack([Qm[:, 0, 0], Qm[:, 0, 1], Qm[:, 1, 1]], -1)
    S, own = np.full((len(t), len(_PAIRS), 3), np.nan), np.full((len(t), 3), np.nan)
    order = np.argsort(t, kind="stable") if np.any(np.diff(t) < 0) else np.arange(len(t))
    ok = np.all(np.isfinite(Qm.reshape(len(t), -1)), axis=1) & np.all(np.isfinite(F_Tr), axis=1)
    for rows in runs(ok[order], t[order], s.dt, s.tol):
        S[order[rows]], own[order[rows]] = _window_sums(s.diff, Q3[order[rows]], s.dt)
    cov = np.einsum("nia,nab,njb->nij", A, R, A)
    for i, (a, b) in enumerate(_PAIRS):
        term = np.einsum("nia,nab,njb->nij", P[a], _sym2(S[:, i]), P[b])
        cov += term if a == b else term + np.swapaxes(term, 1, 2)
    W = sum(own[:, a, None, None] * P[a] for a in range(3))  # (N, 3, 2)
    X = np.einsum("nia,nak,k,nbk,njb->nij", A, H, var, G, W)
    return cov + X + np.swapaxes(X, 1, 2)


def _sensor_variance(p, t, q_m, n_SA, n_SB, est, f, noise: SensorNoise, s: _Setup):
    """``(N, 9)`` variances of :data:`ESTIMATED` from the white reading noise."""
    Jy = reading_jacobian(p, q_m, n_SA, n_SB)
    var = noise.variances
    out = np.full((len(t), 9), np.nan)
    out[:, :6] = np.einsum("nik,k->ni", Jy[:, :6] ** 2, var)
    if f is not None and s.dt is not None:
        out[:, 6:] = np.diagonal(_force_noise(p, t, est, f, Jy, var, s), axis1=1, axis2=2)
    return out


# ---------------------------------------------------------------------------------------------
# systematic parts: the bow and the parameters, by central differences of the estimator


def _bow_variance(p, t, q_m, n_SA, n_SB, noise: SensorNoise, s: _Setup) -> np.ndarray:
    """``(N, 9)`` variances from the two potentiometers' bows (one direction each), or for a
    calibrated one from its map's covariance (:func:`_map_sets`, one run per direction)."""
    out = np.zeros((len(t), 9))
    for which in (0, 1):
        if p.sensors.calibrated[which]:
            for plus, minus in _map_sets(p, which):
                pm = [_estimates(q, t, q_m, n_SA, n_SB, s)[0] for q in (plus, minus)]
                out += (0.5 * (pm[0] - pm[1])) ** 2
            continue
        if noise.pot_bow_std == 0:
            continue
        pm = []
        for sign in (1.0, -1.0):
            n = [np.asarray(n_SA, float), np.asarray(n_SB, float)]
            n[which] = noise.bowed(n[which], sign * noise.pot_bow_std)
            pm.append(_estimates(p, t, q_m, n[0], n[1], s)[0])
        out += (0.5 * (pm[0] - pm[1])) ** 2
    return out


@lru_cache(maxsize=8)
def _map_sets(p: Params, which: int) -> tuple[tuple[Params, Params], ...]:
    """``p`` with potentiometer ``which``'s map moved by ``+d`` and ``-d`` along every direction
    ``d`` of its coefficients' covariance (``cov = Σ d dᵀ``, from its eigenvectors)."""
    pmap = p.sensors.pot[which]
    if not pmap.c:
        return ()
    w, V = np.linalg.eigh(np.asarray(pmap.cov, dtype=float))
    c = np.asarray(pmap.c, dtype=float)
    out = []
    for k in np.flatnonzero(w > 0):
        d = V[:, k] * math.sqrt(w[k])
        pair = []
        for sign in (1.0, -1.0):
            moved = dataclasses.replace(pmap, c=tuple(c + sign * d))
            pot = tuple(moved if j == which else m for j, m in enumerate(p.sensors.pot))
            pair.append(dataclasses.replace(p, sensors=SensorCalibration(pot=pot)))
        out.append((pair[0], pair[1]))
    return tuple(out)


def _parameter_variance(p, t, q_m, n_SA, n_SB, cov: ParameterCovariance, s: _Setup, est0):
    """``(N, 9)`` variances from the parameter covariance (one estimator run per direction
    and sign; ``est0`` the kinematic and force estimates with ``p``)."""
    out = np.zeros((len(t), 9))
    key = (cov.names, cov.std.tobytes(), cov.corr.tobytes())
    for plus, minus in _perturbed_sets(p, key):
        pm = [_estimates(q, t, q_m, n_SA, n_SB, s, est0)[0] for q in (plus, minus)]
        out += (0.5 * (pm[0] - pm[1])) ** 2
    return out


@lru_cache(maxsize=8)
def _perturbed_sets(p: Params, key: tuple) -> tuple[tuple[Params, Params], ...]:
    """``p`` moved by ``+d`` and ``-d`` along every direction ``d`` of the covariance that
    ``key`` (names, std and corr bytes) fixes; built once for the chunks of a log and the logs
    estimated with one set (84 validated sets for the tolerance covariance)."""
    names, std, corr = key
    n = len(names)
    cov = ParameterCovariance(names, np.frombuffer(std), np.frombuffer(corr).reshape(n, n))
    base = parameter_values(p, names)
    return tuple(
        (with_parameters(p, names, base + d), with_parameters(p, names, base - d))
        for d in cov.directions()
    )


def _model_variance(p: Params, est, f, joint_damping: np.ndarray) -> np.ndarray:
    """``(N, 9)`` variances of the estimator's known model error (module docstring): the
    Pantograph's unmodelled joint damping, a generalised torque ``-joint_damping q̇`` the
    estimator leaves out (it enters ``F_Cn_est`` only)."""
    out = np.zeros((len(est.alpha), 9))
    if f is not None and np.any(joint_damping):
        zero = np.zeros((len(est.alpha), 3))
        damp = dy.tangential_contact_force(p, f.q, zero, -joint_damping * f.q_dot)
        out[:, 6:] = damp**2
    return out


def _damping(joint_damping: float | Sequence[float]) -> np.ndarray:
    """``joint_damping`` as a checked ``(2,)`` array [N·m·s/rad]."""
    b = np.broadcast_to(np.asarray(joint_damping, dtype=float), (2,)).copy()
    if not np.all(np.isfinite(b) & (b >= 0)):
        raise ValueError(f"joint_damping must be finite and >= 0 N·m·s/rad, got {joint_damping!r}")
    return b


class UncertaintyParts(NamedTuple):
    """The variances of :data:`ESTIMATED`, ``(N, 9)`` each [m², N²], by source.

    Attributes
    ----------
    sensor : white reading noise (encoder and ADC quantisation, potentiometer noise)
    bow : the potentiometers' static nonlinearity
    parameters : the parameter covariance
    model : the estimator's known model error (the joint damping the user states)
    """

    sensor: np.ndarray
    bow: np.ndarray
    parameters: np.ndarray
    model: np.ndarray

    @property
    def std(self) -> np.ndarray:
        """The standard uncertainty ``(N, 9)`` [m, N]: the root of the sum of the parts."""
        return np.sqrt(self.sensor + self.bow + self.parameters + self.model)


def uncertainty_parts(
    p: Params,
    t: np.ndarray,
    q_m: np.ndarray,
    n_SA: np.ndarray,
    n_SB: np.ndarray,
    *,
    covariance: ParameterCovariance | None = None,
    sensors: SensorConfig = SPEC_SENSORS,
    force: str | None = "inverse-dynamics",
    causal: bool = False,
    dt: float | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
    joint_damping: float | Sequence[float] = 0.0,
) -> UncertaintyParts:
    """The variances of ``P_Cn``, ``F_Tr`` and ``F_Cn_est`` by source (module docstring).

    Parameters
    ----------
    p : Params
        The parameter set the estimators use.
    t : (N,) array
        Sample times [s].
    q_m : (N, 2) array
        Drum angles [rad].
    n_SA, n_SB : (N,) arrays
        Upper spring elongations [m].
    covariance : ParameterCovariance, optional
        The parameters' covariance; default the spec §6 tolerances around ``p``
        (:func:`tolerance_covariance`).
    sensors : SensorConfig
        The sensors' specification (:class:`SensorNoise`).
    force : {"inverse-dynamics", None}
        The contact-force estimator (None: ``F_Cn_est`` is NaN, so is its uncertainty).
    causal : bool
        The causal Savitzky-Golay differentiator instead of the offline one.
    dt : float, optional
        Sample period [s]; default as :func:`uhp.logs.files.estimate_frame` takes it.
    gap_tolerance : float
        Relative tolerance of a time step [-].
    joint_damping : float or (2,) array
        The Pantograph's viscous damping on ``(alpha, phi1)`` [N·m·s/rad] that the estimator's
        model leaves out, as the user knows it (e.g. the Pantograph identification's fitted
        damping); it is banded as the model error of ``F_Cn_est``.  Default 0: no model term.

    Returns
    -------
    UncertaintyParts
        NaN where the estimate is NaN.
    """
    t = np.asarray(t, dtype=float)
    q_m = np.asarray(q_m, dtype=float).reshape(-1, 2)
    n_SA, n_SB = np.asarray(n_SA, dtype=float), np.asarray(n_SB, dtype=float)
    s = _setup(t, force, causal, dt, gap_tolerance)
    noise = SensorNoise.from_config(sensors)
    cov = tolerance_covariance(p) if covariance is None else covariance
    E, est, f = _estimates(p, t, q_m, n_SA, n_SB, s)
    nan = np.where(np.isfinite(E), 0.0, np.nan)
    return UncertaintyParts(
        sensor=_sensor_variance(p, t, q_m, n_SA, n_SB, est, f, noise, s) + nan,
        bow=_bow_variance(p, t, q_m, n_SA, n_SB, noise, s) + nan,
        parameters=_parameter_variance(p, t, q_m, n_SA, n_SB, cov, s, (est, f)) + nan,
        model=_model_variance(p, est, f, _damping(joint_damping)) + nan,
    )
