"""Online estimation: the estimators as virtual sensors inside a control loop.

:class:`OnlineEstimator` takes one sample at a time, causally, and returns every estimate of
spec §8, the rates a controller needs, and the sample's flag, in the order of
:attr:`OnlineEstimator.columns`.  Its step is one compiled call
(:mod:`uhp.estimators.online_kernels`): the kinematic chain, the control-grade tracking filter
(:class:`~uhp.estimators.differentiator.TrackingFilter`) for the rates, and the momentum
observer or causal inverse dynamics for the contact force.  It equals the batch path run with
the same causal options (:func:`uhp.logs.files.estimate_log` with ``velocity="tracking"`` and
the same ``dt``) on a log in time order, bad rows and gaps included (``tests/test_online.py``);
the semantics of bad samples are those of docs/estimators.md.

:class:`CEstimator` is the same estimator compiled from the generated C library
(``uhp export-c``, docs/deploy.md) and called through :mod:`ctypes`.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from scipy.signal import lfilter_zi

from ..model import kernels as K
from ..model.constants import model
from ..model.flags import check_gap_tolerance
from ..model.params import Params
from . import online_kernels as OK
from .differentiator import GAP_TOLERANCE, TrackingFilter
from .estimate import MOMENTUM_GAIN, OBSERVER_SETTLING

__all__ = ["COLUMNS", "OnlineEstimator", "online_config"]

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
