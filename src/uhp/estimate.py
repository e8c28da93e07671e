"""Estimators: where the drive and the Pantograph meet at ``P_Tr``.

:func:`estimate_kinematics` is the sensor-only chain of the paper's Fig 2 and spec §8,
``(q_m, n_SA, n_SB) -> P_Tr -> n_S, T, F_Tr, tau_S -> alpha, phi1..3, P_H, P_Cn``, with a per
sample :class:`~uhp.flags.Flag` mask.  Rows flagged with an invalidating cause
(:data:`~uhp.flags.INVALIDATING`) get NaN estimates; a slack cable only warns.  Rows are never
dropped or reordered.  The chain runs as one compiled pass (:func:`uhp._kernels.kinematic_chain`)
over the same formulas as :mod:`uhp.drive` and :mod:`uhp.pantograph`; the tests check that it
equals their composition.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import _kernels as K
from .params import Params

__all__ = ["KinematicEstimate", "estimate_kinematics"]


class KinematicEstimate(NamedTuple):
    """Kinematic and drive estimates of :func:`estimate_kinematics` (SI units).

    Attributes
    ----------
    P_Tr : (..., 3) transmission point [m]
    n_S : (..., 4) spring elongations ``(n_SA, n_SB, n_SC, n_SD)`` [m]
    T : (..., 4) cable tensions [N]
    F_Tr : (..., 3) transmission force, span form [N]
    tau_S : (..., 2) spring torques on the drums [N m]
    alpha, phi1, phi2, phi3 : (...) Pantograph angles [rad]
    P_H : (..., 3) joint H [m]
    P_Cn : (..., 3) contact point [m]
    flags : (...) int bit mask of :class:`~uhp.flags.Flag`
    """

    P_Tr: np.ndarray
    n_S: np.ndarray
    T: np.ndarray
    F_Tr: np.ndarray
    tau_S: np.ndarray
    alpha: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    phi3: np.ndarray
    P_H: np.ndarray
    P_Cn: np.ndarray
    flags: np.ndarray


def estimate_kinematics(
    p: Params, q_m: np.ndarray, n_SA: np.ndarray, n_SB: np.ndarray
) -> KinematicEstimate:
    """Estimate every kinematic and drive quantity from the drive's sensors (spec §8).

    Parameters
    ----------
    p : Params
    q_m : array_like, shape (..., 2)
        Drum angles [rad] (encoders).
    n_SA, n_SB : array_like, shape (...)
        Upper spring elongations [m] (potentiometers).

    Returns
    -------
    KinematicEstimate
        Flags: ``NON_FINITE_INPUT``; ``SPRING_OVER_RANGE`` (measured or computed ``|n| >
        n_max``); ``OUTSIDE_WORKSPACE`` (no pose on the sphere, beyond the workspace disc, or
        no four-bar closure); ``NOT_CONVERGED``; ``SLACK_CABLE``.  All but the last make the
        row's estimates NaN.
    """
    q = np.asarray(q_m, dtype=float)
    a, b = np.broadcast_arrays(np.asarray(n_SA, dtype=float), np.asarray(n_SB, dtype=float))
    shape = np.broadcast_shapes(q.shape[:-1], a.shape)
    q = np.broadcast_to(q, (*shape, 2)).reshape(-1, 2)
    d, pp = p.drive, p.pantograph
    consts = K.chain_constants(
        d.l1, d.l2, d.r_p1, d.r_p2, d.k_S, d.n_max, d.T0,
        pp.l3, p.L_G, p.L_C, pp.l8, pp.l9, pp.l10, p.r_Tr_max,
    )  # fmt: skip
    OUT, flags = K.kinematic_chain(
        np.ascontiguousarray(q[:, 0]),
        np.ascontiguousarray(q[:, 1]),
        np.ascontiguousarray(np.broadcast_to(a, shape).ravel()),
        np.ascontiguousarray(np.broadcast_to(b, shape).ravel()),
        consts,
        K.SOLVE_TOL,
        K.MAX_ITER,
    )

    def rows(start: int, stop: int | None = None) -> np.ndarray:
        # Output rows of the kernel's (N_OUT, N) block as a (..., k) view (no copy).
        if stop is None:
            return OUT[start].reshape(shape)
        return OUT[start:stop].T.reshape((*shape, stop - start))

    return KinematicEstimate(
        P_Tr=rows(23, 26),
        n_S=rows(0, 4),
        T=rows(4, 8),
        F_Tr=rows(8, 11),
        tau_S=rows(21, 23),
        alpha=rows(11),
        phi1=rows(12),
        phi2=rows(13),
        phi3=rows(14),
        P_H=rows(15, 18),
        P_Cn=rows(18, 21),
        flags=flags.reshape(shape),
    )
