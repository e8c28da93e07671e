"""The online estimator computed by its generated C library, through :mod:`ctypes`.

:class:`CEstimator` is :class:`uhp.estimators.online.OnlineEstimator` with its step in the C of
:mod:`uhp.export.clib` (``uhp export-c``): the same parameters, interface and outputs, so the
library a lab deploys is checked against the Python estimator sample by sample
(``tests/test_clib.py``).  :func:`c_sources_for` gives the library's sources for a parameter
set.
"""

from __future__ import annotations

import ctypes
import hashlib
from pathlib import Path

import numpy as np

from ..estimators import online_kernels as OK
from ..estimators.differentiator import GAP_TOLERANCE, TrackingFilter
from ..estimators.estimate import MOMENTUM_GAIN
from ..estimators.online import ForceMethod, OnlineEstimator, online_config
from ..model.constants import model
from ..model.params import Params, dump_params, nominal
from . import clib

__all__ = ["CEstimator", "c_sources_for"]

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
