"""Online estimation: the estimators as virtual sensors inside a control loop.

:class:`OnlineEstimator` takes one sample at a time, causally, and returns every estimate of
spec §8, the rates a controller needs, and the sample's flag, in the order of
:attr:`OnlineEstimator.columns`.  Its step is one compiled call
(:mod:`uhp.estimators.online_kernels`): the kinematic chain, the control-grade tracking filter
(:class:`~uhp.estimators.differentiator. TrackingFilter`) for the rates, and the momentum observer
or causal inverse dynamics for the contact force.  It equals the batch path run with the same causal
options (:func:`uhp.logs.files.estimate_log` with ``velocity="tracking"`` and the same ``dt``) on a
log in time order, bad rows and gaps included (``tests/test_online.py``); the semantics of bad
samples are those of docs/estimators.md.

:class:`CEstimator` is the same estimator compiled from the generated C library
(``uhp export-c``, docs/deploy.md) and called through :mod:`ctypes`.
"""

from __future__ import annotations

import ctypes
import hashlib
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
from scipy.signal import lfilter_zi

from ..model import kernels as K
from ..model.constants import model
from ..model.flags import check_gap_tolerance
from ..model.params import Params, dump_params
from . import online_kernels as OK
from .differentiator import GAP_TOLERANCE, TrackingFilter
from .estimate import MOMENTUM_GAIN, OBSERVER_SETTLING

__all__ = ["COLUMNS", "CEstimator", "OnlineEstimator", "online_config"]

#: The online estimator's outputs, in order (also the C library's ``UHP_OUT_*`` indices).
COLUMNS: tuple[str, ...] = OK.COLUMNS

ForceMethod = Literal["momentum", "inverse-dynamics"]
_FORCE = {"momentum": OK.FORCE_MOMENTUM, "inverse-dynamics": OK.FORCE_INVERSE_DYNAMICS}


def online_config(
    *,
    dt: float = 1e-3,
    force: ForceMethod = "momentum",
    gain: float = MOMENTUM_GAIN,
    velocity: TrackingFilter | None = None,
    gap_tolerance: float = GAP_TOLERANCE,
) -> OK.OnlineConfig:
    """The online step's settings (:class:`uhp.estimators.online_kernels.OnlineConfig`), checked.

    Parameters
    ----------
    dt : float
        Sample period [s] of the control loop.
    force : {"momentum", "inverse-dynamics"}
        Contact-force estimator.
    gain : float
        Momentum-observer gain [1/s].
    velocity : TrackingFilter, optional
        The rates' filter (default :class:`~uhp.estimators.differentiator.TrackingFilter`, 20 Hz).
    gap_tolerance : float
        Relative tolerance of a time step [-] (docs/estimators.md).

    Raises
    ------
    ValueError
        A setting is out of range (the message names it).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"the sample period dt must be positive and finite, got {dt!r} s")
    if force not in _FORCE:
        raise ValueError(f"unknown force estimator {force!r} (expected one of {list(_FORCE)})")
    if not (np.isfinite(gain) and gain > 0):
        raise ValueError(f"the observer gain must be positive and finite, got {gain!r} 1/s")
    check_gap_tolerance(gap_tolerance)
    tf = velocity or TrackingFilter()
    b_x, b_v, b_a, a = tf.coefficients(dt)

    def zi(b: np.ndarray) -> tuple[float, float]:
        z = lfilter_zi(b, a)  # the delay line's steady state per unit input (scipy's)
        return float(z[0]), float(z[1])

    return OK.OnlineConfig(
        dt=float(dt),
        gap_tolerance=float(gap_tolerance),
        force=_FORCE[force],
        b_x=tuple(map(float, b_x)),
        b_v=tuple(map(float, b_v)),
        b_a=tuple(map(float, b_a)),
        a_f=tuple(map(float, a)),
        zi_x=zi(b_x),
        zi_v=zi(b_v),
        zi_a=zi(b_a),
        n_settle=float(tf.settling_samples(dt)),
        obs_a=float(np.exp(-gain * dt)),
        obs_settle=float(np.ceil(OBSERVER_SETTLING / (gain * dt))),
        solve_tol=K.SOLVE_TOL,
        max_iter=float(K.MAX_ITER),
    )


class OnlineEstimator:
    """The causal one-sample estimator of spec §8, for a control loop (module docstring).

    Parameters
    ----------
    p : Params
        The parameter set (nominal or identified).
    dt : float
        Sample period of the loop [s] (default 1 kHz).  Steps of ``t`` that differ from it
        by more than ``gap_tolerance · dt`` are flagged and restart or skip the filters.
    force : {"momentum", "inverse-dynamics"}
        Contact-force estimator: the generalised-momentum observer (default) or causal inverse
        dynamics, both on the tracking filter's rates.
    gain : float
        Momentum-observer gain [1/s].
    velocity : TrackingFilter, optional
        The rates' filter (default 20 Hz Butterworth).
    gap_tolerance : float
        Relative tolerance of a time step [-].

    Notes
    -----
    :meth:`step` returns one preallocated buffer, which the next call overwrites: copy it to
    keep it.  The step allocates nothing and never raises for numeric input: a bad sample
    ends as flag bits and NaN estimates.
    """

    #: Names of the entries of a step's output, in order (ends with ``flag``).
    columns: ClassVar[tuple[str, ...]] = COLUMNS

    def __init__(
        self,
        p: Params,
        *,
        dt: float = 1e-3,
        force: ForceMethod = "momentum",
        gain: float = MOMENTUM_GAIN,
        velocity: TrackingFilter | None = None,
        gap_tolerance: float = GAP_TOLERANCE,
    ) -> None:
        self.params = p
        self.config = online_config(
            dt=dt, force=force, gain=gain, velocity=velocity, gap_tolerance=gap_tolerance
        )
        self._P = OK.to_vector(model(p))
        self._C = OK.to_vector(self.config)
        self._s = np.empty(OK.N_STATE)
        self._out = np.empty(OK.N_OUT)
        self.reset()

    def reset(self) -> None:
        """Forget every sample seen: the next step starts the filters afresh."""
        OK.reset_vector(self._s)
        self._out[:] = np.nan

    def step(self, t: float, q_m1: float, q_m2: float, n_SA: float, n_SB: float) -> np.ndarray:
        """One sample: time [s], drum angles [rad], upper spring elongations [m].

        Returns
        -------
        (len(columns),) float64 array
            The estimates named by :attr:`columns` (``flag`` as a float); the same buffer
            every call, overwritten by the next.
        """
        OK.step_vectors(self._s, self._P, self._C, t, q_m1, q_m2, n_SA, n_SB, self._out)
        return self._out

    def step_many(
        self,
        t: np.ndarray,
        q_m1: np.ndarray,
        q_m2: np.ndarray,
        n_SA: np.ndarray,
        n_SB: np.ndarray,
    ) -> np.ndarray:
        """A block of samples in order, as :meth:`step` one by one; a new (N, len(columns))
        array."""
        cols = [np.ascontiguousarray(v, dtype=np.float64) for v in (t, q_m1, q_m2, n_SA, n_SB)]
        n = cols[0].shape[0]
        if any(c.shape != (n,) for c in cols):
            raise ValueError("t, q_m1, q_m2, n_SA, n_SB must be 1-D arrays of the same length")
        OUT = np.empty((n, OK.N_OUT))
        OK.step_block(self._s, self._P, self._C, *cols, OUT)
        if n:
            self._out[:] = OUT[-1]
        return OUT

    @property
    def state(self) -> np.ndarray:
        """A copy of the state vector (slots :data:`uhp.estimators.online_kernels.STATE`)."""
        return self._s.copy()


_DP = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_DP)


def _prototypes(lib: ctypes.CDLL) -> ctypes.CDLL:
    d, i = ctypes.c_double, ctypes.c_int
    lib.uhp_state_size.restype = i
    lib.uhp_state_size.argtypes = []
    lib.uhp_set_params.restype = i
    lib.uhp_set_params.argtypes = [_DP, _DP]
    lib.uhp_step.restype = i
    lib.uhp_step.argtypes = [_DP, d, d, d, d, d, _DP]
    lib.uhp_step_many.restype = None
    lib.uhp_step_many.argtypes = [_DP, i, _DP, _DP, _DP, _DP, _DP, _DP]
    return lib


def c_sources_for(p: Params, config: OK.OnlineConfig, provenance: str):
    """The C library's sources with ``p`` and ``config`` baked in
    (:func:`uhp.export.clib.c_library`), the SHA-256 of ``p``'s canonical TOML dump in the
    header."""
    from ..export import clib

    sha = hashlib.sha256(dump_params(p).encode("utf-8")).hexdigest()
    return clib.c_library(model(p), config, provenance=provenance, sha256=sha)


class CEstimator(OnlineEstimator):
    """:class:`OnlineEstimator` computed by the generated C library, through :mod:`ctypes`.

    The library (``uhp export-c``) is built on demand into a cache directory
    (:func:`uhp.export.clib.build`) with the nominal set baked in; ``p`` and the settings are loaded
    at run time with ``uhp_set_params``, as a lab loads an identified set on the robot.  Same
    parameters, interface and outputs as :class:`OnlineEstimator`.

    Parameters
    ----------
    library : path, optional
        A compiled copy to load instead of building one.

    Raises
    ------
    uhp.export.clib.CLibraryError
        No C compiler here (and no ``library``), or the build fails.
    """

    def __init__(
        self,
        p: Params,
        *,
        dt: float = 1e-3,
        force: ForceMethod = "momentum",
        gain: float = MOMENTUM_GAIN,
        velocity: TrackingFilter | None = None,
        gap_tolerance: float = GAP_TOLERANCE,
        library: str | Path | None = None,
    ) -> None:
        from ..export import clib
        from ..model.params import nominal

        if library is None:
            library = clib.build(c_sources_for(nominal(), online_config(), "built-in nominal"))
        self._lib = _prototypes(ctypes.CDLL(str(library)))
        super().__init__(
            p, dt=dt, force=force, gain=gain, velocity=velocity, gap_tolerance=gap_tolerance
        )

    def reset(self) -> None:
        """Load the parameter set into the C state, which starts the filters afresh."""
        size = self._lib.uhp_state_size()
        params = np.concatenate([self._P, self._C])
        if size != 8 * (params.size + OK.N_STATE):
            raise RuntimeError(
                f"the C library's state has {size} bytes; this uhp expects "
                f"{8 * (params.size + OK.N_STATE)} (a library of another version)"
            )
        self._cstate = np.zeros(size // 8)
        rc = self._lib.uhp_set_params(_ptr(self._cstate), _ptr(params))
        if rc != 0:
            raise ValueError(f"uhp_set_params refused the parameter set (check {rc})")
        self._out[:] = np.nan

    def step(self, t: float, q_m1: float, q_m2: float, n_SA: float, n_SB: float) -> np.ndarray:
        """One sample, as :meth:`OnlineEstimator.step` (the C library's ``uhp_step``)."""
        self._lib.uhp_step(_ptr(self._cstate), t, q_m1, q_m2, n_SA, n_SB, _ptr(self._out))
        return self._out

    def step_many(self, t, q_m1, q_m2, n_SA, n_SB) -> np.ndarray:
        """A block of samples (the C library's ``uhp_step_many``)."""
        cols = [np.ascontiguousarray(v, dtype=np.float64) for v in (t, q_m1, q_m2, n_SA, n_SB)]
        n = cols[0].shape[0]
        if any(c.shape != (n,) for c in cols):
            raise ValueError("t, q_m1, q_m2, n_SA, n_SB must be 1-D arrays of the same length")
        OUT = np.empty((n, OK.N_OUT))
        self._lib.uhp_step_many(_ptr(self._cstate), n, *map(_ptr, cols), _ptr(OUT))
        if n:
            self._out[:] = OUT[-1]
        return OUT

    @property
    def state(self) -> np.ndarray:
        """A copy of the filters' state vector (the C ``uhp_state.x``)."""
        return self._cstate[-OK.N_STATE :].copy()
