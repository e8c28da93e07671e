"""The sensors' calibration a parameter set carries: the potentiometers' maps (spec §6).

A lab calibrates the static nonlinearity of the upper-spring potentiometers (``n_SA``,
``n_SB``) against the encoders in a locked sweep (:mod:`uhp.identify.potentiometer`).  The
result, one :class:`PotentiometerMap` per potentiometer, is a property of one physical set of
sensors, stored with the parameter set (:class:`SensorCalibration`, the ``[sensors]`` table of
a parameter file, :mod:`uhp.model.params`) and applied to the readings by every estimator path
(the batch chain, the online step and its C translation, :mod:`uhp.estimators.online_kernels`).

This module needs NumPy only: the parameter set imports it, and ``uhp.nominal()`` loads no
compiler.  It holds the potentiometer's datasheet numbers that scale the map (:data:`POT_RANGE`,
:data:`POT_BOW_MAX`); :mod:`uhp.model.sensors` re-exports everything here with the rest of the
datasheet, and compiles :func:`pot_correction` for the kernels (``inline.pot_correction``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "NO_CALIBRATION",
    "POT_BOW_MAX",
    "POT_MAP_MAX_ORDER",
    "POT_MAP_NONLINEARITY_MAX",
    "POT_NONLINEARITY_FS",
    "POT_RANGE",
    "POT_TABLES",
    "UNCALIBRATED",
    "PotentiometerMap",
    "SensorCalibration",
    "check_potentiometer_map",
    "pot_basis",
    "pot_correction",
]

# Spec §6 numbers of the potentiometers, SI units (the rest of the datasheet: uhp.model.sensors).
POT_RANGE = 0.030  #: [m] linear potentiometer range ±30 mm (span 60 mm = "FS")
POT_NONLINEARITY_FS = 1e-3  #: [-] static nonlinearity ±0.1 % FS (FS = 60 mm span: ≤ 60 µm)
#: [m] the potentiometers' largest static bow, ``POT_NONLINEARITY_FS`` of the span (60 µm)
POT_BOW_MAX = POT_NONLINEARITY_FS * 2 * POT_RANGE


def pot_correction(reading, c2, c3, c4, c5, c6, R):
    """Corrected length ``n = reading - h(reading/R)`` [m] of :class:`PotentiometerMap`.

    ``h(x) = Σ_k c_k ψ_k(x)`` [m], ``ψ_k = x^k - 1`` for even ``k`` and ``x^k - x`` for odd
    ``k`` (zero at the terminals ``x = ±1``), is the map's static nonlinearity as a function
    of the *reading*, so one evaluation is the exact correction: the polynomial by Horner,
    less its chord through the terminals.
    """
    x = reading / R
    poly = x * x * (c2 + x * (c3 + x * (c4 + x * (c5 + x * c6))))
    return reading - (poly - (c2 + c4 + c6) - x * (c3 + c5))


# ---------------------------------------------------------------------------------------------
# The calibrated static nonlinearity of one potentiometer (fitted by uhp.identify.potentiometer).


def pot_basis(x, order: int) -> np.ndarray:
    """The map's basis ``ψ_k(x) = x^k - 1`` (even ``k``), ``x^k - x`` (odd ``k``), ``k = 2..order``.

    Each is zero at the terminals ``x = ±1`` (:class:`PotentiometerMap`).

    Parameters
    ----------
    x : array_like
        Readings on the unit range, ``reading / R`` [-].
    order : int
        ``K``, the highest power.

    Returns
    -------
    ndarray, shape ``x.shape + (order - 1,)``
        ``ψ_2(x), ..., ψ_K(x)`` [-].
    """
    x = np.asarray(x, dtype=float)[..., None]
    k = np.arange(2, order + 1)
    return x**k - np.where(k % 2 == 0, 1.0, x)


#: [-] Highest order ``K`` of a :class:`PotentiometerMap` (coefficients ``c_2 .. c_K``): the
#: number of coefficients :func:`pot_correction` takes.
POT_MAP_MAX_ORDER = 6
#: [m] Largest nonlinearity a map may claim (:func:`check_potentiometer_map`): three times the
#: datasheet's bow, 180 µm (argued there).
POT_MAP_NONLINEARITY_MAX = 3.0 * POT_BOW_MAX
#: Relative tolerance of the covariance's symmetry and positive semi-definiteness (rounding).
_COV_RTOL = 1e-9
_MAP_KEYS = ("c", "cov", "x_lo", "x_hi", "R")


@dataclass(frozen=True)
class PotentiometerMap:
    """Static nonlinearity of one potentiometer, ``h(x) = Σ_{k=2..K} c_k ψ_k(x)`` [m] (spec §6).

    ``x = reading / R`` is the *reading* on the unit range, so the corrected length is
    ``n = reading - h(x)`` in one evaluation (:func:`pot_correction`, :meth:`correct`).  The map
    is pinned at the potentiometer's terminals, ``h(-1) = h(1) = 0`` (``ψ_k = x^k - 1`` for
    even ``k``, ``x^k - x`` for odd ``k``): the terminal-based linearity of a potentiometer's
    datasheet, and the convention of every parameter set, whose geometry takes a reading at face
    value (an ideal potentiometer reads ``n`` on its terminal line).  The twin's bow
    ``b (1 - x²)`` (:func:`uhp.model.sensors.potentiometer_reading`) is ``c_2 = -b`` exactly (on
    the reading, to ``2 b²/R``).  Only the nonlinear part is identifiable from a locked sweep:
    an offset is one with the geometry's ``n_i0``, a slope one with ``r_p1``, the
    potentiometer's gain and the cable's compliance (:mod:`uhp.identify.potentiometer`); the
    pin fixes which affine part the map carries.  (Pinned at mid-range instead, ``h(0) =
    h'(0) = 0``, the exact map of the twin's bow would leave its mid-range offset ``b`` in every
    corrected reading: measured on a noiseless twin log, 240 µm of ``P_Cn`` error against 158
    µm uncorrected.)

    Attributes
    ----------
    c : tuple of float
        ``(c_2, ..., c_K)`` [m], ``K <= POT_MAP_MAX_ORDER``; empty for the identity map.
    cov : tuple of tuple of float
        Covariance of ``c`` [m²], ``(K-1, K-1)``, symmetric positive semi-definite.
    x_lo, x_hi : float
        Calibrated range of ``x`` [-], ``-1 <= x_lo < x_hi <= 1``; outside it the polynomial
        extrapolates (:meth:`outside`, and :meth:`std` grows).
    R : float
        Potentiometer range [m] that scales ``x`` (:data:`POT_RANGE`).
    """

    c: tuple[float, ...] = ()
    cov: tuple[tuple[float, ...], ...] = ()
    x_lo: float = -1.0
    x_hi: float = 1.0
    R: float = POT_RANGE

    def __post_init__(self) -> None:
        c = _map_array("c", self.c).reshape(-1)
        n = c.size
        if n > POT_MAP_MAX_ORDER - 1:
            raise ValueError(
                f"PotentiometerMap has {n} coefficients, at most {POT_MAP_MAX_ORDER - 1}"
            )
        cov = _map_array("cov", self.cov)
        cov = cov.reshape(0, 0) if cov.size == 0 else cov
        if cov.shape != (n, n):
            raise ValueError(f"PotentiometerMap.cov has shape {cov.shape}, expected {(n, n)}")
        x_lo, x_hi, R = (float(_map_array(k, getattr(self, k))) for k in ("x_lo", "x_hi", "R"))
        if not R > 0:
            raise ValueError(f"PotentiometerMap.R must be > 0, got {R!r}")
        if not -1.0 <= x_lo < x_hi <= 1.0:
            raise ValueError(
                f"PotentiometerMap range must satisfy -1 <= x_lo < x_hi <= 1, got [{x_lo}, {x_hi}]"
            )
        scale = float(np.max(np.abs(cov), initial=0.0))
        if np.any(np.abs(cov - cov.T) > _COV_RTOL * scale):
            raise ValueError("PotentiometerMap.cov must be symmetric")
        if n and np.linalg.eigvalsh(cov).min() < -_COV_RTOL * scale:
            raise ValueError("PotentiometerMap.cov must be positive semi-definite")
        object.__setattr__(self, "c", tuple(float(v) for v in c))
        object.__setattr__(self, "cov", tuple(tuple(float(v) for v in row) for row in cov))
        for k, v in (("x_lo", x_lo), ("x_hi", x_hi), ("R", R)):
            object.__setattr__(self, k, v)

    @classmethod
    def linear(cls, R: float = POT_RANGE) -> PotentiometerMap:
        """The identity map (no coefficients): a linear potentiometer, the correction is free."""
        return cls(R=R)

    @property
    def is_linear(self) -> bool:
        """True for the identity map (no coefficients)."""
        return not self.c

    @property
    def order(self) -> int:
        """``K``, the highest power of ``h`` (1 for the identity map) [-]."""
        return len(self.c) + 1

    @property
    def coefficients(self) -> tuple[float, float, float, float, float]:
        """``(c_2, ..., c_6)`` [m], padded with zeros: the arguments of :func:`pot_correction`."""
        pad = (0.0,) * (POT_MAP_MAX_ORDER - 1 - len(self.c))
        return self.c + pad  # type: ignore[return-value]

    def basis(self, x) -> np.ndarray:
        """``ψ_k(x)`` for ``k = 2..K`` (:func:`pot_basis`), shape ``x.shape + (K-1,)``."""
        return pot_basis(x, self.order)

    def h(self, x) -> np.ndarray:
        """``h(x)`` [m] at ``x`` [-] (array_like, any shape)."""
        return self.basis(x) @ np.asarray(self.c, dtype=float).reshape(-1)

    def std(self, x) -> np.ndarray:
        """Standard error of ``h(x)`` [m] from the coefficients' covariance (0 for identity)."""
        phi = self.basis(x)
        cov = np.asarray(self.cov, dtype=float).reshape(phi.shape[-1], phi.shape[-1])
        return np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", phi, cov, phi), 0.0))

    def correct(self, reading) -> np.ndarray:
        """Corrected length ``n = reading - h(reading/R)`` [m] (:func:`pot_correction`)."""
        r = np.asarray(reading, dtype=float)
        if self.is_linear:
            return r + 0.0
        return pot_correction(r, *self.coefficients, self.R)

    def outside(self, reading) -> np.ndarray:
        """True where a reading [m] is outside the calibrated range ``[x_lo, x_hi]·R``."""
        x = np.asarray(reading, dtype=float) / self.R
        return (x < self.x_lo) | (x > self.x_hi)

    def nonlinearity(self) -> float:
        """Terminal-based nonlinearity [m]: ``max |h - chord|`` over ``[x_lo, x_hi]``.

        The chord joins ``h`` at the ends of the range, so the measure does not depend on the
        affine part that the pin fixes; for the twin's bow ``b·(1 - x²)`` on ``[-1, 1]`` it
        is ``|b|``.  The extremes are at the ends, at the real roots of ``h' - slope``, and
        (against a near-double root's rounding) on a grid of 1001 points.
        """
        if self.is_linear:
            return 0.0
        lo, hi = self.x_lo, self.x_hi
        # h without its pin's affine terms: the deviation from a chord does not see them
        poly = np.polynomial.Polynomial([0.0, 0.0, *self.c])
        slope = (poly(hi) - poly(lo)) / (hi - lo)
        roots = (poly.deriv() - slope).roots()
        real = roots.real[(np.abs(roots.imag) < 1e-9) & (roots.real > lo) & (roots.real < hi)]
        x = np.concatenate([np.linspace(lo, hi, 1001), real])
        return float(np.max(np.abs(poly(x) - poly(lo) - slope * (x - lo))))

    def to_dict(self) -> dict[str, object]:
        """TOML-able form (lists of floats) that :meth:`from_dict` reads back to an equal map."""
        return {
            "c": list(self.c),
            "cov": [list(row) for row in self.cov],
            "x_lo": self.x_lo,
            "x_hi": self.x_hi,
            "R": self.R,
        }

    @classmethod
    def from_dict(cls, d) -> PotentiometerMap:
        """The map of :meth:`to_dict`'s form; ValueError on an unknown or missing key."""
        if not isinstance(d, Mapping):
            raise ValueError(f"a potentiometer map is a table, got {type(d).__name__}")
        unknown = sorted(set(d) - set(_MAP_KEYS))
        missing = [k for k in _MAP_KEYS if k not in d]
        if unknown or missing:
            raise ValueError(
                f"potentiometer map keys: unknown {unknown}, missing {missing} "
                f"(expected {list(_MAP_KEYS)})"
            )
        return cls(**{k: d[k] for k in _MAP_KEYS})


def _map_array(name: str, v) -> np.ndarray:
    """``v`` as a finite float array, or a one-line ValueError naming the field."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"PotentiometerMap.{name} must be numbers, got {v!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"PotentiometerMap.{name} must be finite")
    return a


def check_potentiometer_map(
    pmap: PotentiometerMap, limit: float = POT_MAP_NONLINEARITY_MAX
) -> PotentiometerMap:
    """Refuse a map whose nonlinearity exceeds ``limit`` [m]; return the map otherwise.

    The measure is :meth:`PotentiometerMap.nonlinearity` (deviation from the chord), not
    ``|h|`` itself: the pin at the terminals is not the datasheet's best line (a shape within
    the band can reach ``2·POT_BOW_MAX`` from the terminal line), and an affine part is not
    identifiable anyway.  The datasheet bounds the deviation
    from a straight line by ``POT_BOW_MAX`` (60 µm, spec §6), which bounds the deviation from
    the chord by ``2·POT_BOW_MAX`` whatever the shape (the chord is within the band too).  The
    default limit, ``3·POT_BOW_MAX`` (180 µm), leaves a margin of 1.5 over that and over the
    map's own scatter (a few µm), and is still 30 times below what a sweep that is not locked
    shows (millimetres): a map beyond it is of a broken potentiometer, the wrong units or a
    wrong sweep, not of a potentiometer within its datasheet.

    Raises
    ------
    ValueError
        One line naming the nonlinearity found and the limit.
    """
    found = pmap.nonlinearity()
    if not found <= limit:
        raise ValueError(
            f"potentiometer map nonlinearity {found * 1e6:.1f} µm over x in "
            f"[{pmap.x_lo:.2f}, {pmap.x_hi:.2f}] exceeds the plausible {limit * 1e6:.1f} µm"
        )
    return pmap


# ---------------------------------------------------------------------------------------------
# The calibration of one physical set of sensors, as a parameter set carries it.

#: The potentiometers a :class:`SensorCalibration` maps, in the order of its ``pot`` (``n_SA``,
#: ``n_SB``), by the name of their table in a parameter file (``[sensors.pot_A]``).
POT_TABLES = ("pot_A", "pot_B")
#: The map of an uncalibrated potentiometer: the identity over the whole range.
UNCALIBRATED = PotentiometerMap()


@dataclass(frozen=True)
class SensorCalibration:
    """The calibrated sensors of one physical set: the potentiometers' maps (spec §6).

    A parameter set carries it (:attr:`uhp.model.params.Params.sensors`, the ``[sensors]``
    table); the estimators correct each potentiometer reading by its map before the kinematic
    chain (:func:`uhp.estimators.online_kernels.pot_reading`).  A potentiometer is
    *calibrated* when its map differs from :data:`UNCALIBRATED`: only then is its reading
    corrected, its range checked (``Flag.OUTSIDE_POT_CALIBRATION``) and its uncertainty the
    map's own (:meth:`PotentiometerMap.std`) instead of the datasheet's bow band.

    Attributes
    ----------
    pot : (PotentiometerMap, PotentiometerMap)
        Maps of the ``n_SA`` and ``n_SB`` potentiometers (:data:`POT_TABLES`); default both
        :data:`UNCALIBRATED`.
    """

    pot: tuple[PotentiometerMap, PotentiometerMap] = (UNCALIBRATED, UNCALIBRATED)

    def __post_init__(self) -> None:
        pot = tuple(self.pot) if isinstance(self.pot, tuple | list) else ()
        if len(pot) != len(POT_TABLES) or not all(isinstance(m, PotentiometerMap) for m in pot):
            raise ValueError(
                f"SensorCalibration.pot must be {len(POT_TABLES)} PotentiometerMap "
                f"({', '.join(POT_TABLES)}), got {self.pot!r}"
            )
        object.__setattr__(self, "pot", pot)

    @property
    def calibrated(self) -> tuple[bool, bool]:
        """Whether each potentiometer (``n_SA``, ``n_SB``) has a map of its own."""
        return self.pot[0] != UNCALIBRATED, self.pot[1] != UNCALIBRATED

    @property
    def is_calibrated(self) -> bool:
        """True if any potentiometer is calibrated."""
        return any(self.calibrated)


#: The calibration of a set of uncalibrated sensors (the default of a parameter set).
NO_CALIBRATION = SensorCalibration()
