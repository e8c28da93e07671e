"""Pantograph inertial identification: regressor form, base parameters, least squares (spec §3).

Model
-----
The Lagrangian of :mod:`uhp.model.dynamics` is ``½ M_alpha(phi1) α̇² + ½ M_phi(phi1) φ̇1² - g
cos(alpha) S(phi1)``, so ``Q = M q̈ + C q̇ + G`` is linear in the three scalar functions
``M_alpha``, ``M_phi`` and ``S = Σ m_i w_i``.  If ``M_alpha = Σ_j θ_j μ_j``, ``M_phi = Σ_j θ_j ν_j``
and ``S = Σ_j θ_j σ_j`` for known functions ``μ_j, ν_j, σ_j`` of ``phi1`` (``'`` = d/dphi1), then
``Q = Y θ`` with the columns (:func:`uhp.model.dynamics.inverse_dynamics` written per function)::

    Y_alpha,j = μ_j α̈ + μ_j' α̇ φ̇1 - g sin(alpha) σ_j
    Y_phi,j   = ν_j φ̈1 + ½ ν_j' φ̇1² - ½ μ_j' α̇² + g cos(alpha) σ_j'

**Standard parameters** (:data:`STANDARD_NAMES`, 16; the geometry is the parameter set's and is
not identified).  Bodies E1-E3 move rigidly with the actuated bar, centres at ``s_i (sin phi1,
cos phi1)`` in the plane (``s_1 = -l3 + lcm1``, ``s_2 = l4 + d1 - lcm2``, ``s_3 = l4 + d1 + lcm3``),
so they enter only as ``Σ m s²``, ``Σ m s`` and the sums of their axial, in-plane and normal
inertias.  E4's centre is ``P_G + d4 (cos phi3, sin phi3)`` with ``d4 = l8 - lcm4``: ``m4``,
``m4 d4``, ``m4 d4²`` and its inertias.  E5's is ``P_I + l5 (sin phi2, cos phi2)``, ``l5 =
lcm5``: ``m5 l5``, ``m5 l5²`` and its inertias (``m5`` alone never enters: a mass at the fixed
pivot ``P_I`` does not move).  With ``c1 = cos phi1`` etc.::

    M_alpha = (Σms² + ΣI_b) c1² + ΣI_a s1² + m4 (L_G c1 + d4 s3)² + I_a4 c3² + I_b4 s3²
              + (m5 l5² + I_b5) c2² + I_a5 s2²
    M_phi   = Σms² + ΣI_n + m4 (L_G² - 2 L_G d4 phi3' sin(phi1 + phi3) + d4² phi3'²) + I_n4 phi3'²
              + (m5 l5² + I_n5) phi2'²
    S       = (Σms + m4 L_G) c1 + m4 d4 s3 + m5 l5 c2

**Grouping.**  With ``c² = 1 - s²`` these are combinations of ten functions (:func:`_natural`):
``1, s1², s3², s2²`` and E4's coupling term in ``M_alpha``, ``1, phi3'², phi2'²`` in ``M_phi``,
``c1, c2`` (and the coupling's ``s3``) in ``S``.  So ``m4`` only adds a point mass at ``P_G`` to
the bar (``Σms² + m4 L_G²``, ``Σms + m4 L_G``); the bar's ``Σms²``, ``ΣI_b`` and ``ΣI_n`` are seen
only as ``Σms² + ΣI_b`` (in ``M_alpha``) and ``Σms² + ΣI_n`` (in ``M_phi``); and each bar's axial
and in-plane inertias only through their difference plus a shared constant.  The loop closure
adds one more relation, ``l9 cos phi2 = L_G cos phi1 + l8 sin phi3`` (and its square): a point
mass at ``P_H`` belongs to E4 (``d4 = l8``) or to E5 (``l5 = l9``) alike.  A QR-like greedy pass
over the ten functions on sampled states (:func:`base_map`) finds these dependencies numerically
and folds them, which leaves **9 base parameters** for a general four-bar and **4** for the
parallelogram (``d1 = 0``, ``l9 = l4 + l6``, ``l8 = l10``: ``phi2 = phi1``, ``phi3 = 0``).

**Base parameters** are then given coordinates that a motion about the rest pose can see: the
Taylor coefficients at ``phi1 = 0`` of ``M_alpha``, ``M_phi`` and ``S`` in ``u = phi1 /
phi_w``, where ``phi_w = asin(r_Tr_max / l3)`` is the largest bar tilt of the workspace
(13.6° nominal)::

    X[k] = X^(k)(0) phi_w^k / k!      (X = M_alpha, M_phi [kg·m²]; S [kg·m])

so ``X[k]`` is the size of the k-th order term at the workspace edge.  They are chosen greedily
in the order of :data:`FUNCTIONAL_ORDER` (values first, then ``S``'s curvature, slopes,
curvatures, third derivatives), skipping any that the previous ones determine.  Nominal set:
``M_alpha[0], M_phi[0], S[0], S[2], M_alpha[1], M_phi[1], M_alpha[2], M_phi[2], M_alpha[3]``
(``S[1]``, ``S[3]``, ... follow from these); ``d1 = 0``: ``M_alpha[0], M_phi[0], S[0],
M_alpha[2]``.  The change of coordinates is exact: ``regressor(p, q, q̇, q̈) @
base_parameters(p)`` equals :func:`uhp.model.dynamics.inverse_dynamics` to rounding.

Identifiability
---------------
* Structural (any motion): only the base parameters; :data:`STRUCTURAL_NOTES`.
* From a log: the data fix the functions only over the poses visited.  The paper's ``pantograph``
  experiment moves the bar by about ±0.09 rad (±37 % of ``phi_w``), so the low-order terms are well
  excited and ``M_alpha[2]``, ``M_phi[2]``, ``M_alpha[3]`` (and the small slopes ``M_alpha[1]``,
  ``M_phi[1]``) are not: their effect on ``Q`` is below the sensors' calibration
  errors.  :func:`uhp.twin.scenarios.pantograph_excitation` excites all but ``M_alpha[3]`` (1.4e-5
  kg·m² at the workspace edge, 1e-6 at the ±0.1 rad it visits, against ``M_alpha`` ≈ 0.43 kg·m²).
  The result lists which base parameters the log does not excite (standard error above
  :data:`POOR_EXCITATION` of the leading term).
* The gravity terms ``S[0]``, ``S[2]`` are quasi-static, like the force balance ``J_Trᵀ F_Tr = c
  J_Trᵀ F_Cn`` whose two sides are ~50 times larger.  With the drums held (the paper's experiment)
  the user's force is a function of the pose, so a force-sensor gain error looks exactly like
  gravity: the spec's ≤ 1 % gain error alone moved ``S[0]`` by 35 % and ``S[2]`` by 15 % (truth seed
  0), and with the gain columns below ``S[0]`` is not identifiable at all.
  :func:`uhp.twin.scenarios.pantograph_excitation` moves the drums as well (so ``F_Cn`` is not a
  function of the pose, and the gains become identifiable) and the handle faster (accelerations 15
  times the paper's experiment's); use it for identification and the ``pantograph`` experiment for
  validation.
* The drive's pretension ``T0`` (±10 % tolerance; locked-Pantograph logs cannot see it) makes
  a centring force on ``P_Tr`` (≈ ``T0 (1/l1 + 1/l2)`` per horizontal axis) that agrees with a
  gravity stiffness to second order in the pose: over the ±0.09 rad of the excitations above,
  97-99 % of the pretension's generalised force is a combination of the ``S`` columns, so
  there ``S`` and ``T0`` are confounded (with ``p``'s ``T0``, ``pretension="fixed"``, a 7 %
  error in ``T0`` moves ``S[0]`` and ``S[2]`` by ~44 % on truth seeds 0 and 1).  See
  "Pretension" below for what separates them.

Pretension
----------
``T0`` enters only through ``U_T0 = T0 Σ n_i``, a function of ``P_Tr`` alone (the drums' terms
cancel in each pair), and gravity through ``-g cos(alpha) S(phi1)``, also of the pose alone; no
velocity, acceleration or force measurement tells them apart, only their *shape* over the poses
visited.  Their difference is 0.9 % of the pretension's column at 37 % of the workspace radius,
2.2 % at 80 % and 2.9 % at its edge (its higher-order terms: cable geometry against ``cos
alpha``).  :func:`uhp.twin.scenarios.workspace_excitation` sweeps ``P_Tr`` over the whole disc
with the drums (nobody at the handle), which separates them: with the truth robot's drive on twin
logs, ideal sensors give ``T0`` to < 0.01 N and ``S`` to 0.02 %; spec sensors ``T0`` within
0.5 N and ``S`` within 2 % (standard error of ``S[0]`` ≈ 1.4 % from 40 s).  Two conditions:

* ``F_Tr`` must be the *gradient* form ``-Σ T_i ∂n_i/∂P_Tr`` (the force of the potential
  whose Lagrangian is fitted, and the twin's).  The span form differs by up to 0.86 N in a
  pose-dependent way and biases ``T0`` by ≈ 1 N and ``S`` by ≈ 4 % (truth seeds 0, 1).
* The drive's parameters must be right: a drum radius ``r_p1`` 30 µm off moves ``T0`` by 5 N
  (so identify the motors first, which measure it to ≈ 2 µm), the spring constants' split
  between upper and lower spring (±2 % each) moves ``S`` by up to 9 % (so fit it:
  ``springs=True``), the lengths ``l1, l2`` (±0.5 mm) by up to 3 % (not identified: fitting
  them from these logs made them worse).

``pretension="fit"`` fits ``T0`` freely and raises :class:`PretensionNotSeparated` when the logs
leave ``S[0]`` undetermined; ``pretension="gravity-prior"`` adds the bodies' prior on ``S``
(:func:`gravity_prior`), the honest combination for any set of logs (notes say whether the logs
informed ``S``), which :func:`uhp.identify.identify_logs` uses.

Method
------
From a log with the force sensor (spec §8 columns ``F_Cn_x/y/z``): ``q = (alpha, phi1)`` and the
tensions from :func:`uhp.estimators.estimate.estimate_kinematics`, the gradient-form ``F_Tr``
("Pretension") and the generalised force ``Q = J_Trᵀ (F_Tr - c F_Cn)``. ``q`` and ``Q`` are
low-passed by the *same* zero-phase Butterworth filter (:data:`FILTER_CUTOFF`,
:data:`FILTER_ORDER`; "parallel filtering") and ``q̇``, ``q̈`` are central differences of the
filtered ``q``. (The offline
Savitzky-Golay differentiator's smoother and second-derivative filters have different pass bands: at
the 8-12 Hz tremor that alone biases ``M_alpha[0]`` by +8 % on noiseless twin logs, against 0.6 %
here.) Rows within :data:`EDGE_TIME` of a run's ends are dropped (filter transients). Besides ``Y
θ`` the least squares fit nuisance columns, each optional: viscous joint damping per coordinate
(``q̇``), the force sensor's gain errors on ``x`` and ``y`` (``-c J_Tr[k]ᵀ F_Cn,k``: ``Q`` with the
true force minus ``Q`` with the measured one is linear in ``1 - 1/gain_k``), and constant torque
offsets (the potentiometers' zero errors move ``F_Tr`` by a nearly constant force), and optionally
the pretension error and the spring split ("Pretension"). Several logs are fitted together, the
damping per log (the twin caveat below depends on the scenario); the fit is weighted by each log's
and coordinate's residual standard deviation (two passes). Standard errors assume the filtered
residual has ``2 f_c`` independent samples per second; they do not contain the systematic errors.

The **physically consistent** fit (``physical=True``) then finds masses, centre-of-mass
distances and principal inertias, ``m >= 0``, inertias built from non-negative principal second
moments (``I_axial = S_in + S_n`` etc., as :mod:`uhp.twin.truth` does, so positive definite and
within the triangle inequality), that minimise the distance of their base parameters to the
estimate in the estimate's own metric (its inverse covariance: the least-squares cost of the
data) plus a prior towards the nominal set with the spec §6 tolerances as standard deviations
(:data:`PRIOR_MASS_REL`, :data:`PRIOR_CM_OFFSET`, :data:`PRIOR_SECOND_MOMENT_REL`).  Directions
the data fix follow the data; the others stay nominal.  :func:`apply_pantograph` writes them into
a parameter set.

Digital twin
------------
The twin evaluates the user's reference and tremor force at every integration stage and logs
``F_Cn`` at the period's start, so on twin logs the damping columns see the truth robot's joint
damping alone (0.02 N·m·s/rad; a run without it identifies about 0.003 or less).  An earlier
twin held them over each 1 ms period, which made the force lead the motion by half a sample
and appeared as an extra damping of 0.15-0.2 N·m·s/rad and 0.6 % of ``M``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import pandas as pd
from numpy.polynomial import chebyshev
from scipy.optimize import least_squares
from scipy.signal import butter, sosfiltfilt

from ..estimators.differentiator import runs, sample_period
from ..estimators.estimate import estimate_kinematics
from ..model import drive as dr
from ..model import dynamics as dy
from ..model import pantograph as pg
from ..model.constants import body_centres
from ..model.flags import INVALIDATING
from ..model.params import ParameterError, Params
from .motor import IdentificationError, require_columns

__all__ = [
    "EDGE_TIME",
    "FILTER_CUTOFF",
    "FILTER_ORDER",
    "FUNCTIONAL_ORDER",
    "MIN_DURATION",
    "POOR_EXCITATION",
    "PRIOR_CM_OFFSET",
    "PRIOR_INFORMED",
    "PRIOR_MASS_REL",
    "PRIOR_SECOND_MOMENT_REL",
    "REQUIRED_COLUMNS",
    "STANDARD_NAMES",
    "STANDARD_UNITS",
    "STRUCTURAL_NOTES",
    "BaseMap",
    "IdentificationError",
    "PantographIdentification",
    "PhysicalEstimate",
    "PretensionNotSeparated",
    "apply_pantograph",
    "base_map",
    "base_parameters",
    "gravity_prior",
    "identify_pantograph",
    "regressor",
    "standard_parameters",
    "standard_regressor",
    "validate_pantograph",
]

#: Log columns the identification needs (spec §8): time, drive sensors and the force sensor.
REQUIRED_COLUMNS = ("t", "q_m1", "q_m2", "n_SA", "n_SB", "F_Cn_x", "F_Cn_y", "F_Cn_z")

#: Standard inertial parameters (module docstring), in the order of :func:`standard_parameters`.
#: ``bar`` sums E1-E3 (positions ``s`` along the bar from ``P_E``); ``d4 = l8 - lcm4``,
#: ``l5 = lcm5``; inertias are about each centre of mass (axial, in-plane, normal).
STANDARD_NAMES = (
    "bar.m_s2", "bar.m_s", "bar.I_axial", "bar.I_inplane", "bar.I_normal",
    "E4.m", "E4.m_d4", "E4.m_d4_2", "E4.I_axial", "E4.I_inplane", "E4.I_normal",
    "E5.m_l5", "E5.m_l5_2", "E5.I_axial", "E5.I_inplane", "E5.I_normal",
)  # fmt: skip
#: SI units of :data:`STANDARD_NAMES`.
STANDARD_UNITS = (
    "kg m^2", "kg m", "kg m^2", "kg m^2", "kg m^2",
    "kg", "kg m", "kg m^2", "kg m^2", "kg m^2", "kg m^2",
    "kg m", "kg m^2", "kg m^2", "kg m^2", "kg m^2",
)  # fmt: skip

#: What no motion can identify (the grouping of the module docstring).
STRUCTURAL_NOTES = (
    "E5's mass m5 alone is not identifiable (a mass at the fixed pivot P_I does not move): only "
    "m5 lcm5, m5 lcm5^2 and its inertias enter",
    "E4's mass enters as a point mass at P_G on the actuated bar (sum m s^2 + m4 L_G^2, "
    "sum m s + m4 L_G) plus its offset terms m4 d4, m4 d4^2",
    "the actuated bar's sum m s^2 is seen only with its in-plane inertias (in M_alpha) and with "
    "its normal inertias (in M_phi); each bar's axial and in-plane inertias only through their "
    "difference and a constant shared by all bars",
    "a point mass at P_H belongs to E4 or to E5 alike (loop closure l9 cos phi2 = L_G cos phi1 + "
    "l8 sin phi3)",
)

#: Order of preference of the base-parameter coordinates ``(quantity, Taylor order)``: the
#: greedy choice of :func:`base_map` takes the next one that the previous ones do not determine.
FUNCTIONAL_ORDER = (
    ("M_alpha", 0), ("M_phi", 0), ("S", 0), ("S", 2), ("S", 1),
    ("M_alpha", 1), ("M_phi", 1), ("M_alpha", 2), ("M_phi", 2), ("S", 3),
    ("M_alpha", 3), ("M_phi", 3), ("S", 4), ("M_alpha", 4), ("M_phi", 4),
    ("S", 5), ("M_alpha", 5), ("M_phi", 5), ("S", 6), ("M_alpha", 6), ("M_phi", 6),
)  # fmt: skip
_QUANTITY_UNITS = {"M_alpha": "kg m^2", "M_phi": "kg m^2", "S": "kg m"}

#: Zero-phase Butterworth low-pass applied alike to ``q`` and ``Q`` [Hz].  It passes the
#: excitation's 2.7 Hz and the 8-12 Hz tremor's lower half, which carries most of the paper's
#: experiment's accelerations (at 5 Hz that experiment no longer excites ``M_alpha[0]``); above
#: it the potentiometer noise twice differentiated biases the inertias low (errors in the
#: variables, spec potentiometer noise alone on that experiment: ``M_alpha[0]`` -0.5 % at
#: 10 Hz, -23 % at 20 Hz).  The excitation's estimates change by < 0.4 % from 3 to 20 Hz.
FILTER_CUTOFF = 10.0
FILTER_ORDER = 4  #: order of that filter (applied forwards and backwards: 8 in effect)
#: Rows this close to a run's ends are dropped [s]: the filter's transient (the slowest pole pair
#: of the 10 Hz filter decays with a 42 ms time constant, to e^-7 in 0.3 s).
EDGE_TIME = 0.3
#: Shortest usable log after trimming [s]: a cycle of the slowest motion of both experiments.
MIN_DURATION = 5.0
#: A base parameter is "not excited" by a log when its standard error exceeds this fraction of
#: the leading term of its quantity (``M_alpha[0]``, ``M_phi[0]`` or ``S[0]`` of the parameter
#: set): the log then cannot tell its effect at the workspace edge to 2 % of the whole.
POOR_EXCITATION = 0.02
#: With ``pretension="gravity-prior"``, the logs count as separating the pretension from gravity
#: when they shrink the standard error of ``S[0]`` below this fraction of the prior's alone.
PRIOR_INFORMED = 0.8
#: Prior standard deviations of the physically consistent fit: the spec §6 tolerances (masses
#: ±5 %, centre-of-mass offsets ±5 mm, inertias ±10 %) that the truth robot is drawn within.
PRIOR_MASS_REL = 0.05
PRIOR_CM_OFFSET = 5e-3  # m
PRIOR_SECOND_MOMENT_REL = 0.10
_SECOND_MOMENT_FLOOR = 1e-9  # kg m^2: lower bound of a principal second moment (I > 0 strictly)

# Sampled states for the dependency search of base_map: poses over the workspace disc, unit
# random rates; a column whose residual after projection is below _FOLD_RTOL of the largest
# singular value is dependent (exact dependencies leave ~1e-15).
_FOLD_SAMPLES = 400
_FOLD_SEED = 20240521
_FOLD_RTOL = 1e-9
# Taylor coefficients: Chebyshev fit of degree _CHEB_DEGREE on _CHEB_NODES nodes over
# |phi1| <= phi_w (functions analytic far beyond: the fit is exact to ~1e-14), and a coordinate
# is new when its residual exceeds _FUNCTIONAL_RTOL of its quantity's leading row.
_CHEB_DEGREE = 18
_CHEB_NODES = 41
_FUNCTIONAL_RTOL = 1e-7
_RANK_RTOL = 1e-12  # scaled regressor: singular values below this (relative) are null
_N_NATURAL = 10


# ---------------------------------------------------------------------------------------------
# regressor form


def standard_parameters(p: Params) -> np.ndarray:
    """The 16 standard inertial parameters of ``p`` (:data:`STANDARD_NAMES`, SI units)."""
    return _standard(p, p.pantograph.m, p.pantograph.lcm, p.pantograph.I_E)


def _standard(p: Params, m, lcm, I_E) -> np.ndarray:
    m = np.asarray(m, dtype=float)
    I = np.asarray(I_E, dtype=float)
    *s, d4, l5 = body_centres(p.pantograph, lcm)
    s = np.array(s)
    bar = [np.dot(m[:3], s * s), np.dot(m[:3], s), *I[:3].sum(axis=0)]
    e4 = [m[3], m[3] * d4, m[3] * d4 * d4, *I[3]]
    e5 = [m[4] * l5, m[4] * l5 * l5, *I[4]]
    return np.array(bar + e4 + e5)


def _natural(p: Params, phi1: np.ndarray) -> np.ndarray:
    """The ten functions of the grouping, ``(μ, μ', ν, ν', σ, σ')`` each: shape (10, 6, ...)."""
    L_G = p.L_G
    f = np.asarray(phi1, dtype=float)
    fb = dy.fourbar_derivatives(p, f)
    s1, c1 = np.sin(f), np.cos(f)
    s2, c2 = np.sin(fb.phi2), np.cos(fb.phi2)
    s3, c3 = np.sin(fb.phi3), np.cos(fb.phi3)
    s13, c13 = np.sin(f + fb.phi3), np.cos(f + fb.phi3)
    p2, p3, pp2, pp3 = fb.d_phi2, fb.d_phi3, fb.dd_phi2, fb.dd_phi3
    z, o = np.zeros_like(f), np.ones_like(f)
    return np.array(
        [
            (o, z, z, z, z, z),  # M_alpha: 1
            (s1 * s1, 2 * s1 * c1, z, z, z, z),  # M_alpha: sin² phi1
            (s3 * s3, 2 * s3 * c3 * p3, z, z, z, z),  # M_alpha: sin² phi3
            (s2 * s2, 2 * s2 * c2 * p2, z, z, z, z),  # M_alpha: sin² phi2
            (  # E4's coupling, coefficient m4 d4
                2 * L_G * c1 * s3,
                2 * L_G * (c1 * c3 * p3 - s1 * s3),
                -2 * L_G * p3 * s13,
                -2 * L_G * (pp3 * s13 + p3 * (1 + p3) * c13),
                s3,
                c3 * p3,
            ),
            (z, z, o, z, z, z),  # M_phi: 1
            (z, z, p3 * p3, 2 * p3 * pp3, z, z),  # M_phi: phi3'²
            (z, z, p2 * p2, 2 * p2 * pp2, z, z),  # M_phi: phi2'²
            (z, z, z, z, c1, -s1),  # S: cos phi1
            (z, z, z, z, c2, -s2 * p2),  # S: cos phi2
        ]
    )


def _natural_map(p: Params) -> np.ndarray:
    """(10, 16): coefficients of the ten functions in terms of the standard parameters."""
    L_G = p.L_G
    K = np.zeros((_N_NATURAL, len(STANDARD_NAMES)))
    # (standard parameter, ((natural function, coefficient), ...)); c² = 1 - s² throughout
    entries = {
        "bar.m_s2": ((0, 1.0), (1, -1.0), (5, 1.0)),
        "bar.m_s": ((8, 1.0),),
        "bar.I_axial": ((1, 1.0),),
        "bar.I_inplane": ((0, 1.0), (1, -1.0)),
        "bar.I_normal": ((5, 1.0),),
        "E4.m": ((0, L_G**2), (1, -(L_G**2)), (5, L_G**2), (8, L_G)),
        "E4.m_d4": ((4, 1.0),),
        "E4.m_d4_2": ((2, 1.0), (6, 1.0)),
        "E4.I_axial": ((0, 1.0), (2, -1.0)),
        "E4.I_inplane": ((2, 1.0),),
        "E4.I_normal": ((6, 1.0),),
        "E5.m_l5": ((9, 1.0),),
        "E5.m_l5_2": ((0, 1.0), (3, -1.0), (7, 1.0)),
        "E5.I_axial": ((3, 1.0),),
        "E5.I_inplane": ((0, 1.0), (3, -1.0)),
        "E5.I_normal": ((7, 1.0),),
    }
    for name, terms in entries.items():
        for j, v in terms:
            K[j, STANDARD_NAMES.index(name)] += v
    return K


def _columns(p: Params, F: np.ndarray, q, q_dot, q_ddot) -> np.ndarray:
    """Regressor columns (..., 2, n) of functions ``F`` (n, 6, ...) (module docstring)."""
    q, qd, qdd = (np.asarray(v, dtype=float) for v in (q, q_dot, q_ddot))
    mu, dmu, nu, dnu, sg, dsg = (F[:, k] for k in range(6))
    g = p.pantograph.g
    a, ad, fd = q[..., 0], qd[..., 0], qd[..., 1]
    Ya = mu * qdd[..., 0] + dmu * ad * fd - g * np.sin(a) * sg
    Yf = nu * qdd[..., 1] + 0.5 * dnu * fd * fd - 0.5 * dmu * ad * ad + g * np.cos(a) * dsg
    return np.moveaxis(np.stack([Ya, Yf], axis=-1), 0, -1)


def standard_regressor(
    p: Params, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray
) -> np.ndarray:
    """Regressor of the standard parameters, shape (..., 2, 16) [N·m per unit parameter].

    ``standard_regressor(p, q, q̇, q̈) @ standard_parameters(p)`` is
    :func:`uhp.model.dynamics.inverse_dynamics` (``q`` etc. (..., 2), rad and its derivatives).
    """
    q = np.asarray(q, dtype=float)
    return _columns(p, _natural(p, q[..., 1]), q, q_dot, q_ddot) @ _natural_map(p)


class BaseMap(NamedTuple):
    """The base parameters of a geometry (:func:`base_map`).

    Attributes
    ----------
    names : tuple of str
        ``"M_alpha[k]"``, ``"M_phi[k]"``, ``"S[k]"``: the k-th Taylor coefficient at ``phi1 = 0``
        of that function of ``u = phi1 / phi_w`` (module docstring).
    units : tuple of str
    matrix : (n_base, 16) array
        ``base = matrix @ standard_parameters(p)``.
    phi_w : float
        The scale of ``u``: the workspace's largest bar tilt ``asin(r_Tr_max / l3)`` [rad].
    kept : tuple of int
        Which of the ten grouped functions span the base (internal).
    to_natural : (n_base, n_base) array
        Inverse of the Taylor coordinates: kept functions' coefficients from the base (internal).
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    matrix: np.ndarray
    phi_w: float
    kept: tuple[int, ...]
    to_natural: np.ndarray


def _sample_states(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(_FOLD_SEED)
    n = _FOLD_SAMPLES
    r = p.r_Tr_max * np.sqrt(rng.uniform(0.0, 1.0, n))
    th = rng.uniform(0.0, 2.0 * np.pi, n)
    l3 = p.pantograph.l3
    x, y = r * np.cos(th), r * np.sin(th)
    P = np.stack([x, y, l3 - np.sqrt(l3 * l3 - x * x - y * y)], axis=-1)
    q = np.stack(pg.plane_angles(p, P), axis=-1)
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


@lru_cache(maxsize=64)
def base_map(p: Params) -> BaseMap:
    """Base parameters of the geometry of ``p``: names, and the map from the standard ones.

    1. The ten grouped functions (module docstring) are tested for linear dependence on 400
       seeded states over the workspace, in order; a dependent one is written as a combination
       of the previous ones (exact to rounding) and folded into them.
    2. The kept functions' coefficients get Taylor coordinates ``X[k]``, chosen greedily in the
       order of :data:`FUNCTIONAL_ORDER`.

    Depends on the geometry of ``p`` only (lengths and ``r_Tr_max``), not on its masses.
    """
    q, qd, qdd = _sample_states(p)
    A = _columns(p, _natural(p, q[:, 1]), q, qd, qdd).reshape(-1, _N_NATURAL)
    smax = np.linalg.norm(A, 2)
    kept: list[int] = []
    fold = np.zeros((_N_NATURAL, _N_NATURAL))
    for j in range(_N_NATURAL):
        if kept:
            c, *_ = np.linalg.lstsq(A[:, kept], A[:, j], rcond=None)
            res = np.linalg.norm(A[:, j] - A[:, kept] @ c)
        else:
            c, res = np.zeros(0), np.linalg.norm(A[:, j])
        if res > _FOLD_RTOL * smax:
            kept.append(j)
            fold[j, j] = 1.0
        else:
            fold[kept, j] = c
    fold = fold[kept]  # (n_base, 10): kept coefficients from the ten
    phi_w = math.asin(p.r_Tr_max / p.pantograph.l3)
    rows, names = _taylor_rows(p, kept, phi_w)
    L = np.array(rows)
    matrix = L @ fold @ _natural_map(p)
    units = tuple(_QUANTITY_UNITS[n.split("[")[0]] for n in names)
    return BaseMap(tuple(names), units, matrix, phi_w, tuple(kept), np.linalg.inv(L))


def _taylor_rows(p: Params, kept: list[int], phi_w: float) -> tuple[list, list[str]]:
    """Greedy Taylor coordinates of the kept functions (step 2 of :func:`base_map`)."""
    nodes = phi_w * np.cos(np.pi * (np.arange(_CHEB_NODES) + 0.5) / _CHEB_NODES)
    F = _natural(p, nodes)[kept]  # (n_base, 6, nodes)
    coef = {}  # quantity -> (n_base, degree + 1) Taylor coefficients in u = phi1 / phi_w
    for qname, k in (("M_alpha", 0), ("M_phi", 2), ("S", 4)):
        cheb = chebyshev.chebfit(nodes / phi_w, F[:, k].T, _CHEB_DEGREE)  # (deg + 1, n_base)
        coef[qname] = np.zeros((len(kept), _CHEB_DEGREE + 1))
        for j, c in enumerate(cheb.T):
            mono = chebyshev.cheb2poly(c)  # (trailing zeros trimmed)
            coef[qname][j, : mono.size] = mono
    cand = [coef[qn][:, k] for qn, k in FUNCTIONAL_ORDER]
    scale = [max(np.linalg.norm(r), np.linalg.norm(coef[qn][:, 0]))
             for r, (qn, _) in zip(cand, FUNCTIONAL_ORDER, strict=True)]  # fmt: skip

    def novelty(i: int, chosen: list[int]) -> float:
        """Part of candidate ``i`` outside the span of the chosen ones, relative to its scale."""
        r = cand[i]
        if chosen:
            R = np.array([cand[j] for j in chosen]).T
            r = r - R @ np.linalg.lstsq(R, r, rcond=None)[0]
        return float(np.linalg.norm(r) / scale[i]) if scale[i] > 0 else 0.0

    chosen: list[int] = []
    for i in range(len(cand)):
        if len(chosen) < len(kept) and novelty(i, chosen) > _FUNCTIONAL_RTOL:
            chosen.append(i)
    # A nearly degenerate geometry (e.g. a parallelogram off by tolerances) keeps functions
    # whose Taylor rows are nearly dependent: complete with the most independent candidates.
    while len(chosen) < len(kept):
        rest = [i for i in range(len(cand)) if i not in chosen]
        best = max(rest, key=lambda i: novelty(i, chosen))
        if not novelty(best, chosen) > 0.0:  # pragma: no cover - the kept functions are independent
            raise RuntimeError("could not find Taylor coordinates for every base parameter")
        chosen.append(best)
    chosen.sort()
    rows = [cand[i] for i in chosen]
    names = [f"{FUNCTIONAL_ORDER[i][0]}[{FUNCTIONAL_ORDER[i][1]}]" for i in chosen]
    return rows, names


def base_parameters(p: Params) -> np.ndarray:
    """The base inertial parameters of ``p``, shape (n_base,) (:func:`base_map` names, SI)."""
    return base_map(p).matrix @ standard_parameters(p)


def regressor(p: Params, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
    """Regressor of the base parameters, ``Q = Y θ``, shape (..., 2, n_base).

    ``regressor(p, q, q̇, q̈) @ base_parameters(p)`` equals
    :func:`uhp.model.dynamics.inverse_dynamics` ``(p, q, q̇, q̈)`` [N·m] (module docstring).

    Parameters
    ----------
    p : Params
        Supplies the geometry (and ``g``); its masses and inertias do not enter.
    q, q_dot, q_ddot : (..., 2) arrays
        ``(alpha, phi1)`` [rad], rates [rad/s], accelerations [rad/s²].
    """
    bm = base_map(p)
    q = np.asarray(q, dtype=float)
    F = _natural(p, q[..., 1])[list(bm.kept)]
    return _columns(p, F, q, q_dot, q_ddot) @ bm.to_natural


# ---------------------------------------------------------------------------------------------
# identification


class PretensionNotSeparated(IdentificationError):
    """The logs do not separate the drive's pretension from gravity (:func:`identify_pantograph`
    with ``pretension="fit"``)."""


class PhysicalEstimate(NamedTuple):
    """Physically consistent body parameters (:func:`identify_pantograph`, SI units).

    Attributes
    ----------
    m : (5,) masses of E1..E5 [kg], ``>= 0``
    lcm : (5,) centre-of-mass distances (spec §5 conventions) [m]
    I_E : (5, 3) principal inertias (axial, in-plane, normal) [kg·m²], positive definite and
        within the triangle inequality
    base : (n_base,) their base parameters
    """

    m: np.ndarray
    lcm: np.ndarray
    I_E: np.ndarray
    base: np.ndarray


@dataclass(frozen=True, eq=False)
class PantographIdentification:
    """Result of :func:`identify_pantograph` (SI units; ``*_se`` are standard errors).

    Attributes
    ----------
    names, units : tuple of str
        Base parameters (:func:`base_map`).
    base, base_se : (n_base,) arrays
        Least-squares estimates of the base parameters.
    covariance : (n_base, n_base) array
        Their covariance (the nuisance parameters profiled out).
    excited : (n_base,) bool array
        False where the standard error exceeds :data:`POOR_EXCITATION` of the leading term.
    damping, damping_se : (2,) arrays, or (n_logs, 2) for several logs
        Viscous damping on ``alpha`` and ``phi1`` [N·m·s/rad], one pair per log (NaN when not
        fitted; see the module's twin caveat).
    force_gain, force_gain_se : (2,) arrays
        ``1 - 1/gain`` of the force sensor's ``x`` and ``y`` axes [-] (NaN when not fitted).
    offset, offset_se : (2,) arrays
        Constant generalised-force offsets [N·m] (NaN when not fitted).
    rms_residual : float
        RMS of the fit's residual over both coordinates [N·m].
    rows : int
        Samples used (each gives two equations).
    duration : float
        Their duration [s].
    condition : float
        Condition number of the column-normalised regressor (base and nuisance columns; of its
        informative part when columns without information, e.g. force-gain columns of a log
        without force, have infinite variance).
    physical : PhysicalEstimate or None
        The physically consistent fit (``physical=True``).
    notes : tuple of str
        What is not identifiable, structurally and from this log.
    pretension, pretension_se : float
        The drive's identified pretension ``T0`` [N] and its standard error
        (``pretension="fit"`` or ``"gravity-prior"``; NaN otherwise).
    spring_split, spring_split_se : (2,) arrays
        Per drum, ``δ`` added to the upper and taken from the lower spring constant [N/m]
        (``springs=True``; NaN otherwise).
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    base: np.ndarray
    base_se: np.ndarray
    covariance: np.ndarray
    excited: np.ndarray
    damping: np.ndarray
    damping_se: np.ndarray
    force_gain: np.ndarray
    force_gain_se: np.ndarray
    offset: np.ndarray
    offset_se: np.ndarray
    rms_residual: float
    rows: int
    duration: float
    condition: float
    physical: PhysicalEstimate | None
    notes: tuple[str, ...]
    pretension: float = math.nan
    pretension_se: float = math.nan
    spring_split: np.ndarray = dataclasses.field(default_factory=lambda: np.full(2, np.nan))
    spring_split_se: np.ndarray = dataclasses.field(default_factory=lambda: np.full(2, np.nan))

    def table(self) -> pd.DataFrame:
        """Base parameters as a table: unit, estimate, standard error, excited, physical fit."""
        phys = self.physical.base if self.physical is not None else np.full_like(self.base, np.nan)
        return pd.DataFrame(
            {"unit": self.units, "estimate": self.base, "se": self.base_se,
             "excited": self.excited, "physical": phys},
            index=pd.Index(self.names, name="parameter"),
        )  # fmt: skip


class _Rows(NamedTuple):
    """Filtered samples ready for the regression (edges trimmed)."""

    q: np.ndarray  # (N, 2) rad
    qd: np.ndarray  # (N, 2) rad/s
    qdd: np.ndarray  # (N, 2) rad/s^2
    Q: np.ndarray  # (N, 2) N m, from the drive and the force sensor
    gain_cols: np.ndarray  # (N, 2 coordinates, 2 axes) N m, force-gain nuisance columns
    t0_col: np.ndarray  # (N, 2) N m / N, dQ/dT0 = J_Trᵀ (-Σ ∂n_i/∂P_Tr) at the estimated P_Tr
    split_cols: np.ndarray  # (N, 2 coordinates, 2 drums) N m / (N/m), dQ/dδ_j of the split
    duration: float  # s


def _prepare(log: pd.DataFrame, p: Params, cutoff: float) -> _Rows:
    """Kinematics, ``Q`` and the parallel-filtered rows of a log (module docstring)."""
    require_columns(
        log, REQUIRED_COLUMNS, "the Pantograph identification (the handle's force sensor included)"
    )
    col = {
        c: pd.to_numeric(log[c], errors="coerce").to_numpy(dtype=float) for c in REQUIRED_COLUMNS
    }
    t = col["t"]
    try:
        dt = sample_period(t)
    except ValueError as exc:
        raise IdentificationError(f"the log's time column is unusable: {exc}") from exc
    if not 0.0 < cutoff < 0.5 / dt:
        raise IdentificationError(
            f"filter cutoff {cutoff!r} Hz must lie between 0 and the Nyquist frequency "
            f"{0.5 / dt:g} Hz"
        )
    q_m = np.stack([col["q_m1"], col["q_m2"]], axis=-1)
    est = estimate_kinematics(p, q_m, col["n_SA"], col["n_SB"])
    q = np.stack([est.alpha, est.phi1], axis=-1)
    F_Cn = np.stack([col["F_Cn_x"], col["F_Cn_y"], col["F_Cn_z"]], axis=-1)
    good = (est.flags & int(INVALIDATING)) == 0
    good &= np.all(np.isfinite(F_Cn), axis=1) & np.all(np.isfinite(q), axis=1)
    good &= np.all(np.isfinite(est.T), axis=1)
    J = pg.J_Tr(p, np.where(good, q[:, 0], 0.0), np.where(good, q[:, 1], 0.0))
    # The estimator's F_Tr is the gradient form -Σ T_i ∂n_i/∂P_Tr: the force of the potential
    # U_s whose Lagrangian is fitted (module docstring, "Pretension"; the span form differs by
    # up to 0.86 N).  Its regressor columns below need the same gradients ∂n_i/∂P_Tr.
    P_safe = np.where(good[:, None], est.P_Tr, pg.P_Tr_from_angles(p, 0.0, 0.0))
    grad = dr.cable_geometry(p, P_safe).grad  # (N, 4, 3)
    n_S = np.where(good[:, None], est.n_S, 0.0)
    F_Tr = np.where(good[:, None], est.F_Tr, 0.0)
    Q = np.einsum("nij,ni->nj", J, F_Tr - p.c * F_Cn)
    gain_cols = -p.c * J[:, :2, :] * F_Cn[:, :2, None]  # (N, axis, coordinate)
    gain_cols = np.swapaxes(gain_cols, 1, 2)  # (N, coordinate, axis)
    # F_Tr is linear in T0 and in each k_i: dF_Tr/dT0 = -Σ ∂n_i/∂P_Tr, dF_Tr/dk_i = -n_i ∂n_i/∂P_Tr
    t0_col = np.einsum("nij,nj->ni", np.swapaxes(J, 1, 2), -grad.sum(axis=1))
    dF_dk = -n_S[..., None] * grad  # (N, 4, 3)
    # a drum's split: k_upper + δ, k_lower - δ (cables A, C on drum 1; B, D on drum 2)
    dF_split = np.stack([dF_dk[:, 0] - dF_dk[:, 2], dF_dk[:, 1] - dF_dk[:, 3]], axis=1)
    split_cols = np.einsum("nij,nkj->nik", np.swapaxes(J, 1, 2), dF_split)  # (N, coord, drum)
    sos = butter(FILTER_ORDER, cutoff, fs=1.0 / dt, output="sos")
    trim = round(EDGE_TIME / dt)
    parts: list[tuple[np.ndarray, ...]] = []
    for rows in runs(good, t, dt):
        if rows.size <= 2 * trim + 2:
            continue
        qf = sosfiltfilt(sos, q[rows], axis=0)
        qd = np.gradient(qf, dt, axis=0)
        qdd = np.gradient(qd, dt, axis=0)
        Qf = sosfiltfilt(sos, Q[rows], axis=0)
        Gf = sosfiltfilt(sos, gain_cols[rows], axis=0)
        Tf = sosfiltfilt(sos, t0_col[rows], axis=0)
        Kf = sosfiltfilt(sos, split_cols[rows], axis=0)
        keep = slice(trim, rows.size - trim)
        parts.append((qf[keep], qd[keep], qdd[keep], Qf[keep], Gf[keep], Tf[keep], Kf[keep]))
    n = sum(len(x[0]) for x in parts)
    duration = n * dt
    if duration < MIN_DURATION:
        raise IdentificationError(
            f"the log has {duration:.3g} s of usable samples (valid kinematics and force, "
            f"{EDGE_TIME:g} s trimmed at each end of a run), fewer than the {MIN_DURATION:g} s "
            "the identification needs"
        )
    cat = [np.concatenate([x[k] for x in parts]) for k in range(7)]
    return _Rows(*cat, duration=duration)


def _design(
    p: Params,
    rows: _Rows,
    damping: bool,
    force_gain: bool,
    offset: bool,
    pretension: bool = False,
    springs: bool = False,
    log_index: np.ndarray | None = None,
):
    """Columns (N, 2, n) of the base parameters and the chosen nuisances, and their groups."""
    Y = regressor(p, rows.q, rows.qd, rows.qdd)
    blocks, groups = [Y], [("base", Y.shape[-1])]
    N = rows.q.shape[0]
    if damping:  # one pair per log (on twin logs it absorbs a scenario-dependent lead)
        li = np.zeros(N, dtype=int) if log_index is None else np.asarray(log_index)
        n_logs = int(li.max()) + 1
        D = np.zeros((N, 2, 2 * n_logs))
        rng = np.arange(N)
        D[rng, 0, 2 * li], D[rng, 1, 2 * li + 1] = rows.qd[:, 0], rows.qd[:, 1]
        blocks.append(D)
        groups.append(("damping", 2 * n_logs))
    if force_gain:
        blocks.append(rows.gain_cols)
        groups.append(("force_gain", 2))
    if offset:
        blocks.append(np.broadcast_to(np.eye(2), (N, 2, 2)))
        groups.append(("offset", 2))
    if pretension:
        # (Q is computed with p's T0: Q(p.T0) = Y θ - ΔT0 dQ/dT0, so the column is -dQ/dT0)
        blocks.append(-rows.t0_col[:, :, None])
        groups.append(("pretension", 1))
    if springs:  # likewise: Q(p) = Y θ - Σ δ_j dQ/dδ_j
        blocks.append(-rows.split_cols)
        groups.append(("spring_split", 2))
    return np.concatenate(blocks, axis=-1), groups


class _Fit(NamedTuple):
    theta: np.ndarray
    cov: np.ndarray
    rms: float
    condition: float
    null: np.ndarray  # (n,) bool: columns in the regressor's null space


def _solve(
    A: np.ndarray,
    b: np.ndarray,
    weighted: bool,
    n_eff: float,
    prior: tuple[np.ndarray, np.ndarray] | None = None,
    group: np.ndarray | None = None,
) -> _Fit:
    """(Weighted) least squares via the SVD of the column-normalised design (N, 2, n).

    ``weighted``: each coordinate's rows of each ``group`` (e.g. each log: ``(N,)`` ints) are
    weighted by the inverse of their residual standard deviation (two passes).
    ``prior = (R, r)``: extra whitened rows ``R x ≈ r`` (unit variance each), scaled to the
    data rows' variance of the previous pass (a Gaussian prior on ``R x``).
    """
    N, _, n = A.shape
    group = np.zeros(N, dtype=int) if group is None else np.asarray(group)
    labels, inverse = np.unique(group, return_inverse=True)
    w = np.ones((N, 2))
    sigma2 = None
    for _ in range(2 if weighted else 1):
        Aw = (A * w[:, :, None]).reshape(-1, n)
        bw = (b * w).reshape(-1)
        if prior is not None:
            if sigma2 is None:  # variance of a data row in this pass's weighting, first guess
                x0 = np.linalg.lstsq(Aw, bw, rcond=None)[0]
                r0 = bw - Aw @ x0
                sigma2 = float(r0 @ r0) / max(Aw.shape[0] - n, 1)
                sigma2 *= max(Aw.shape[0] / (2.0 * n_eff), 1.0)
            c = math.sqrt(sigma2)
            Aw = np.concatenate([Aw, c * prior[0]])
            bw = np.concatenate([bw, c * prior[1]])
        scale = np.linalg.norm(Aw, axis=0)
        scale[scale == 0.0] = 1.0
        U, s, Vt = np.linalg.svd(Aw / scale, full_matrices=False)
        ok = s > _RANK_RTOL * s[0]
        x = (Vt[ok].T @ ((U[:, ok].T @ bw) / s[ok])) / scale
        res = (b - np.einsum("nij,j->ni", A, x)).reshape(N, 2)
        sd = np.sqrt(
            np.stack([np.mean(res[inverse == k] ** 2, axis=0) for k in range(labels.size)])
        )  # (groups, 2)
        w_old, w = w, (1.0 / np.where(sd > 0, sd, 1.0))[inverse]
        if sigma2 is not None:  # the data rows' variance in the next pass's weighting
            rw_data = (res * w).reshape(-1)
            sigma2 = float(rw_data @ rw_data) / max(2 * N - int(ok.sum()), 1)
            sigma2 *= max(2 * N / (2.0 * n_eff), 1.0)
    w = w_old  # the weighting of the last solve
    dof = max(2 * N - int(ok.sum()), 1)
    rw = (b * w).reshape(-1) - (A * w[:, :, None]).reshape(-1, n) @ x
    # (with a prior, its rows were scaled by this pass's first guess of the same variance)
    sigma2 = float(rw @ rw) / dof * max(2 * N / (2.0 * n_eff), 1.0)
    V = Vt[ok].T / scale[:, None]
    cov = sigma2 * (V / s[ok] ** 2) @ V.T
    # a column with a share in the null space has no information: infinite variance
    null = np.any(np.abs(Vt[~ok]) > np.sqrt(0.5 / n), axis=0)
    cov[null, :] = np.inf
    cov[:, null] = np.inf
    cond = float(s[0] / s[ok][-1])  # of the informative part (null columns listed apart)
    return _Fit(x, cov, float(np.sqrt(np.mean(res**2))), cond, null)


def _leading(names: tuple[str, ...], nominal_base: np.ndarray) -> np.ndarray:
    """The leading term ``X[0]`` of each base parameter's quantity (for the excitation test)."""
    quantity = [n.split("[")[0] for n in names]
    lead: dict[str, float] = {}
    for qn, n, v in zip(quantity, names, nominal_base, strict=True):
        if n.endswith("[0]"):
            lead[qn] = abs(float(v))
    # (a quantity without its value term, e.g. S with g = 0: its largest term instead)
    largest = {qn: max(abs(float(v)) for q2, v in zip(quantity, nominal_base, strict=True)
                       if q2 == qn) for qn in quantity}  # fmt: skip
    return np.array([lead.get(qn, largest[qn]) for qn in quantity])


def _stacked_rows(
    log: pd.DataFrame | Sequence[pd.DataFrame], p: Params, cutoff: float
) -> tuple[int, _Rows, np.ndarray]:
    """The regression rows of one or several logs, stacked: the number of logs, the rows, and
    each row's log index (a log's error names it when there are several)."""
    logs = [log] if isinstance(log, pd.DataFrame) else list(log)
    if not logs:
        raise IdentificationError("no log given for the Pantograph identification")
    parts = []
    for i, one in enumerate(logs):
        try:
            parts.append(_prepare(one, p, cutoff))
        except IdentificationError as exc:
            if len(logs) == 1:
                raise
            raise IdentificationError(f"log {i + 1} of {len(logs)}: {exc}") from exc
    rows = _Rows(
        *(np.concatenate([getattr(r, f) for r in parts]) for f in _Rows._fields[:-1]),
        duration=sum(r.duration for r in parts),
    )
    group = np.concatenate([np.full(len(r.q), i) for i, r in enumerate(parts)])
    return len(parts), rows, group


def _require_excited(
    names: tuple[str, ...],
    se: np.ndarray,
    excited: np.ndarray,
    leading: list[int],
    condition: float,
    fit_t0: bool,
    force_gain: bool,
) -> None:
    """Raise unless the logs excite every leading base parameter (``leading`` indexes
    ``names``); the message says what is missing and, where it can, why.  ``fit_t0``: the
    pretension is fitted without the gravity prior."""
    if all(excited[i] for i in leading):
        return
    poor = [n for n, e in zip(names, excited, strict=True) if not e]
    hint = ""
    inertia_seen = all(excited[i] for i in leading if names[i].startswith("M_"))
    if fit_t0 and inertia_seen and "S[0]" in poor:
        raise PretensionNotSeparated(
            f"the logs do not separate the pretension T0 from gravity (S[0] standard error "
            f"{se[names.index('S[0]')]:.2g} kg m with T0 fitted, above "
            f"{POOR_EXCITATION:.0%} of S[0]): the centring force of T0 is a gravity "
            "stiffness to second order in the pose, so add a log that sweeps the whole "
            "workspace with the drums (workspace_excitation, `uhp simulate excite-workspace`), "
            "or hold gravity to the bodies' prior (pretension='gravity-prior')"
        )
    if force_gain and inertia_seen and "S[0]" in poor:
        hint = (
            "; with the drums held (as in the pantograph experiment) the user's force is a "
            "function of the pose and a force-sensor gain error looks like gravity: move "
            "the drums too (pantograph_excitation), or fit with force_gain=False and accept "
            "the gain error's bias on S"
        )
    raise IdentificationError(
        f"the log does not excite the base parameter(s) {', '.join(poor)} (standard error "
        f"above {POOR_EXCITATION:.0%} of the leading term, or no information at all; "
        f"regressor condition number {condition:.3g}): the Pantograph must move, with "
        f"accelerations, over a range of poses{hint}"
    )


def _pretension_note(
    p: Params,
    dT0: np.ndarray,
    dT0_se: np.ndarray,
    names: tuple[str, ...],
    theta: np.ndarray,
    se: np.ndarray,
    prior: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[float, float, str]:
    """The fitted pretension ``T0 = p.T0 + ΔT0`` [N], its standard error [N], and its note.

    ``prior`` is the gravity prior's ``(index, covariance)`` (:func:`gravity_prior`; None: no
    prior); with it the note says whether the logs, or the prior, fixed ``T0``.
    """
    T0, T0_se = p.drive.T0 + float(dT0[0]), float(dT0_se[0])
    if prior is None:
        return (
            T0,
            T0_se,
            (
                f"pretension fitted: T0 = {T0:.4g} ± {T0_se:.2g} N (p: {p.drive.T0:.4g} N), "
                "separated from gravity by the shape of its centring force over the poses "
                "visited"
            ),
        )
    i0 = names.index("S[0]")
    j0 = list(prior[0]).index(i0)
    prior_se = math.sqrt(prior[1][j0, j0])
    informed = se[i0] < PRIOR_INFORMED * prior_se
    return (
        T0,
        T0_se,
        (
            f"pretension fitted: T0 = {T0:.4g} ± {T0_se:.2g} N (p: {p.drive.T0:.4g} N), with "
            f"the bodies' prior on the gravity terms (gravity_prior): S[0] = {theta[i0]:.4g} "
            f"± {se[i0]:.2g} kg m, the prior alone ± {prior_se:.2g}; "
            + (
                "the logs separate T0 from gravity (a workspace sweep)"
                if informed
                else "the logs barely separate T0 from gravity, so T0 and S follow the "
                "prior (≈ 0.2 N of T0 per 1 % of S[0]): add a log that sweeps the "
                "workspace (workspace_excitation, `uhp simulate excite-workspace`)"
            )
        ),
    )


def _prior_rows(
    index: np.ndarray, mean: np.ndarray, pcov: np.ndarray, n_cols: int
) -> tuple[np.ndarray, np.ndarray]:
    """Regularisation rows ``(R, r)`` for the gravity prior (:func:`gravity_prior`): whitened,
    so that ``|R θ - r|²`` is the prior's Mahalanobis distance over the columns ``index``."""
    lam, V = np.linalg.eigh(pcov)
    keep = lam > 1e-12 * lam.max()
    Wp = (V[:, keep] / np.sqrt(lam[keep])).T  # whitening: Wp pcov Wpᵀ = I
    E = np.zeros((len(index), n_cols))
    E[np.arange(len(index)), index] = 1.0
    return Wp @ E, Wp @ mean


def _fit_notes(
    names: tuple[str, ...], se: np.ndarray, poor: list[str], damping: bool, force_gain: bool
) -> list[str]:
    """The notes of :func:`identify_pantograph` on what was fitted and what the log excites."""
    notes = list(STRUCTURAL_NOTES)
    notes.append(
        f"{len(names)} base parameters for this geometry ({', '.join(names)}); the other Taylor "
        "coefficients follow from them"
    )
    if poor:
        notes.append(
            "not excited by this log (standard error above "
            f"{POOR_EXCITATION:.0%} of the leading term): "
            + ", ".join(f"{n} (se {s:.2g})" for n, s in zip(names, se, strict=True) if n in poor)
        )
    if damping:
        notes.append(
            "the damping column also absorbs any lead of the force sensor on the motion (a "
            "sample-and-hold of the force, a filter's delay), not only the joint damping"
        )
    if not force_gain:
        notes.append(
            "force-sensor gain errors not fitted: with the drums held a gain error e biases "
            "S[0] and S[2] by about 30 e (the quasi-static force torques are ~50 times gravity's)"
        )
    return notes


def _nuisances(
    fit: _Fit, groups: list[tuple[str, int]], nb: int
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The fitted nuisance groups after the ``nb`` base parameters: name -> (values, errors)."""
    extra: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    i = nb
    for name, k in groups[1:]:
        extra[name] = (fit.theta[i : i + k], np.sqrt(np.diag(fit.cov)[i : i + k]))
        i += k
    return extra


def _excitation(
    names: tuple[str, ...],
    se: np.ndarray,
    null: np.ndarray,
    nominal_base: np.ndarray,
    prior_index: np.ndarray | None,
) -> tuple[np.ndarray, list[str], list[int]]:
    """Which base parameters the logs excite (standard error at most :data:`POOR_EXCITATION`
    of the leading term, and not in the regressor's null space), the names of those they do
    not, and the indices of the leading terms ``X[0]`` that must be (a gravity term held by
    the prior, ``prior_index``, need not)."""
    excited = (se <= POOR_EXCITATION * _leading(names, nominal_base)) & ~null
    poor = [n for n, e in zip(names, excited, strict=True) if not e]
    leading = [i for i, n in enumerate(names) if n.endswith("[0]")]
    if prior_index is not None:  # the gravity terms are the prior's: not the log's to excite
        leading = [i for i in leading if i not in set(prior_index.tolist())]
    return excited, poor, leading


def _split_note(split: np.ndarray, split_se: np.ndarray) -> str:
    """The note on the fitted spring split ``δ`` per drum [N/m]."""
    return "spring split fitted (k_upper + δ, k_lower - δ per drum): δ = " + ", ".join(
        f"{v:+.4g} ± {e:.2g} N/m" for v, e in zip(split, split_se, strict=True)
    )


def identify_pantograph(
    log: pd.DataFrame | Sequence[pd.DataFrame],
    p: Params,
    *,
    physical: bool = True,
    weighted: bool = True,
    damping: bool = True,
    force_gain: bool = True,
    offset: bool = True,
    pretension: str = "fixed",
    springs: bool = False,
    cutoff: float = FILTER_CUTOFF,
    gravity: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> PantographIdentification:
    """Identify the Pantograph's base inertial parameters from logs with the force sensor.

    Least squares on ``J_Trᵀ (F_Tr - c F_Cn) = Y(q, q̇, q̈) θ`` plus nuisance columns (module
    docstring, "Method").  The geometry and the drive of ``p`` are kept fixed (except what
    ``pretension`` and ``springs`` fit): ``F_Tr`` is the drive model's, so identify the drive
    first.

    Parameters
    ----------
    log : DataFrame or sequence of DataFrames
        Spec §8 logs with :data:`REQUIRED_COLUMNS` (e.g. from
        :func:`uhp.twin.scenarios.pantograph_excitation`,
        :func:`uhp.twin.scenarios.workspace_excitation` or the ``pantograph`` experiment), each
        with a uniform ``t``; several are fitted together (one set of parameters and
        nuisances).  Rows with invalid kinematics or force are gaps.
    p : Params
        Geometry, drive, and the nominal bodies (the physical fit's prior).
    physical : bool
        Also fit physically consistent masses, centres of mass and inertias.
    weighted : bool
        Weight each coordinate's rows by its residual standard deviation.
    damping, force_gain, offset : bool
        Fit the viscous joint damping, the force sensor's ``x``/``y`` gain errors, constant
        generalised-force offsets.
    pretension : {"fixed", "fit", "gravity-prior"}
        ``"fixed"``: the drive's ``T0`` is ``p``'s.  ``"fit"``: also fit the pretension error
        ``ΔT0`` (column ``J_Trᵀ ∂F_Tr/∂T0 = -J_Trᵀ Σ ∂n_i/∂P_Tr``).  Its centring force on
        ``P_Tr`` is, to second order in the pose, a gravity stiffness, so only a log that sweeps
        the workspace separates the two (:func:`uhp.twin.scenarios.workspace_excitation`;
        module docstring, "Pretension"); when the logs do not, the fit raises.
        ``"gravity-prior"``: fit ``ΔT0`` with the gravity terms ``S[k]`` held to
        :func:`gravity_prior` (``p``'s bodies, spec tolerances) by regularisation rows, for logs
        that cannot separate them.  The result reports ``pretension = p.T0 + ΔT0`` with its
        standard error (:func:`apply_pantograph` writes it into the drive).
    springs : bool
        Also fit each drum's split of its spring sum (``k_upper + δ_j``, ``k_lower - δ_j``; the
        sums are the motor identification's, :func:`uhp.identify.motor.apply_motor`).
    cutoff : float
        Cutoff of the zero-phase low-pass applied to ``q`` and ``Q`` [Hz].
    gravity : (index, mean, cov), optional
        A measured prior on ``S[k]`` instead of :func:`gravity_prior`'s, for any ``pretension``.

    Returns
    -------
    PantographIdentification

    Raises
    ------
    IdentificationError
        A required column is missing, a log is too short (:data:`MIN_DURATION` of usable
        samples), the logs do not excite the leading base parameters (the message names every
        base parameter they do not excite and the regressor's condition number), or, with
        ``pretension="fit"``, they do not separate the pretension from gravity
        (:class:`PretensionNotSeparated`: the gravity terms are then not excited).
    """
    if pretension not in ("fixed", "fit", "gravity-prior"):
        raise ValueError(f"pretension must be 'fixed', 'fit' or 'gravity-prior': {pretension!r}")
    fit_t0 = pretension != "fixed"
    use_prior = pretension == "gravity-prior" or gravity is not None
    n_logs, rows, group = _stacked_rows(log, p, cutoff)
    A, groups = _design(
        p, rows, damping, force_gain, offset, pretension=fit_t0, springs=springs, log_index=group
    )
    bm = base_map(p)
    nb = len(bm.names)
    prior = None
    if use_prior:
        index, mean, pcov = gravity_prior(p) if gravity is None else gravity
        prior = _prior_rows(index, mean, pcov, A.shape[-1])
    fit = _solve(A, rows.Q, weighted, n_eff=2.0 * cutoff * rows.duration, prior=prior, group=group)
    theta, cov = fit.theta[:nb], fit.cov[:nb, :nb]
    se = np.sqrt(np.diag(cov))
    excited, poor, leading = _excitation(
        bm.names, se, fit.null[:nb], base_parameters(p), index if use_prior else None
    )
    _require_excited(
        bm.names, se, excited, leading, fit.condition, fit_t0 and not use_prior, force_gain
    )
    extra = _nuisances(fit, groups, nb)
    nan2 = (np.full(2, np.nan), np.full(2, np.nan))
    notes = _fit_notes(bm.names, se, poor, damping, force_gain)
    T0, T0_se = math.nan, math.nan
    if fit_t0:
        gravity = (index, pcov) if use_prior else None
        T0, T0_se, note = _pretension_note(
            p, *extra.pop("pretension"), bm.names, theta, se, gravity
        )
        notes.append(note)
    split, split_se = np.full(2, np.nan), np.full(2, np.nan)
    if springs:
        split, split_se = extra.pop("spring_split")
        notes.append(_split_note(split, split_se))
    damp = extra.get("damping", nan2)
    if n_logs > 1 and damping:
        damp = (damp[0].reshape(-1, 2), damp[1].reshape(-1, 2))
    phys = _physical_fit(p, theta, cov) if physical else None
    return PantographIdentification(
        names=bm.names, units=bm.units, base=theta, base_se=se, covariance=cov, excited=excited,
        damping=damp[0], damping_se=damp[1],
        force_gain=extra.get("force_gain", nan2)[0],
        force_gain_se=extra.get("force_gain", nan2)[1],
        offset=extra.get("offset", nan2)[0], offset_se=extra.get("offset", nan2)[1],
        rms_residual=fit.rms, rows=int(rows.q.shape[0]), duration=float(rows.duration),
        condition=fit.condition, physical=phys, notes=tuple(notes),
        pretension=T0, pretension_se=T0_se, spring_split=split, spring_split_se=split_se,
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# physically consistent fit and parameter file


def _second_moments(I_E) -> np.ndarray:
    """Principal second moments ``S_k = (I_i + I_j - I_k)/2`` of (5, 3) inertias."""
    I = np.asarray(I_E, dtype=float)
    return 0.5 * (I.sum(axis=1, keepdims=True) - 2.0 * I)


def _inertias(S: np.ndarray) -> np.ndarray:
    """Principal inertias ``I_k = S_i + S_j`` from (5, 3) second moments."""
    return S.sum(axis=1, keepdims=True) - S


def _body_prior(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Prior mean and standard deviations of ``(m, lcm, second moments)``: ``p``'s bodies and
    the spec §6 tolerances (:data:`PRIOR_MASS_REL` etc.)."""
    pp = p.pantograph
    m0, c0 = np.asarray(pp.m, float), np.asarray(pp.lcm, float)
    S0 = _second_moments(pp.I_E)
    x0 = np.concatenate([m0, c0, S0.ravel()])
    sd = np.concatenate(
        [
            PRIOR_MASS_REL * np.maximum(m0, _SECOND_MOMENT_FLOOR),
            np.full(5, PRIOR_CM_OFFSET),
            PRIOR_SECOND_MOMENT_REL * np.maximum(S0.ravel(), _SECOND_MOMENT_FLOOR),
        ]
    )
    return x0, sd


def gravity_prior(p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prior of the gravity base parameters ``S[k]`` from ``p``'s bodies (CAD) and tolerances.

    The body prior of the physical fit (masses ±:data:`PRIOR_MASS_REL`, centres of mass
    ±:data:`PRIOR_CM_OFFSET`) propagated linearly through the base map (``S`` is linear in
    ``m`` and in ``m · lcm``; the product's curvature is second order).

    Returns
    -------
    index : (k,) int array
        Positions of the ``S[...]`` terms among :func:`base_map`'s names.
    mean, cov : (k,) and (k, k) arrays
        ``p``'s values and their prior covariance [kg·m, (kg·m)²].
    """
    bm = base_map(p)
    index = np.array([i for i, n in enumerate(bm.names) if n.startswith("S[")], dtype=int)
    x0, sd = _body_prior(p)

    def base_of(x: np.ndarray) -> np.ndarray:
        return bm.matrix @ _standard(p, x[:5], x[5:10], _inertias(x[10:].reshape(5, 3)))

    J = np.empty((len(index), x0.size))
    for j in range(x0.size):
        h = 1e-3 * sd[j]
        e = np.zeros_like(x0)
        e[j] = h
        J[:, j] = (base_of(x0 + e) - base_of(x0 - e))[index] / (2.0 * h)
    cov = (J * sd**2) @ J.T
    return index, base_of(x0)[index], cov


def _physical_fit(p: Params, theta: np.ndarray, cov: np.ndarray) -> PhysicalEstimate:
    """Bodies whose base parameters are nearest ``theta`` in its metric, near ``p`` a priori."""
    bm = base_map(p)
    x0, sd = _body_prior(p)
    # metric of the estimate: W with Wᵀ W = cov⁻¹ (directions without information get weight 0)
    lam, V = np.linalg.eigh(np.where(np.isfinite(cov), cov, 0.0))
    big = ~np.isfinite(np.diag(cov))
    with np.errstate(divide="ignore"):
        wl = np.where(lam > 0, 1.0 / np.sqrt(np.abs(lam)), 0.0)
    W = (V * wl).T
    W[:, big] = 0.0

    def split(x: np.ndarray):
        return x[:5], x[5:10], x[10:].reshape(5, 3)

    def base_of(x: np.ndarray) -> np.ndarray:
        m, lcm, S = split(x)
        return bm.matrix @ _standard(p, m, lcm, _inertias(S))

    def resid(x: np.ndarray) -> np.ndarray:
        return np.concatenate([W @ (base_of(x) - theta), (x - x0) / sd])

    lower = np.concatenate([np.zeros(5), np.full(5, -np.inf), np.full(15, _SECOND_MOMENT_FLOOR)])
    start = np.maximum(x0, lower)
    sol = least_squares(resid, start, bounds=(lower, np.inf), x_scale=sd, method="trf")
    m, lcm, S = split(sol.x)
    return PhysicalEstimate(m=m, lcm=lcm, I_E=_inertias(S), base=base_of(sol.x))


def apply_pantograph(p: Params, ident: PantographIdentification) -> Params:
    """The parameter set ``p`` with the identified bodies (masses, CM distances, inertias).

    Uses the physically consistent fit of ``ident`` (computed here, with ``p`` as the prior,
    when ``ident`` has none): a valid set whose base parameters are the identified ones as
    closely as the constraints and the data's precision allow, and nominal (``p``'s) in the
    directions the log does not determine.  The geometry, the drive and the motor are ``p``'s,
    except the drive's pretension ``T0`` and the spring split when ``ident`` fitted them.

    Raises
    ------
    IdentificationError
        ``ident`` was made for another geometry (other base parameters), or the result is not
        a valid parameter set.
    """
    if tuple(base_map(p).names) != tuple(ident.names):
        raise IdentificationError(
            f"the identification's base parameters {ident.names} are not those of this "
            f"parameter set's geometry {base_map(p).names}"
        )
    phys = ident.physical or _physical_fit(p, ident.base, ident.covariance)
    pan = dataclasses.replace(
        p.pantograph,
        m=tuple(float(v) for v in phys.m),
        lcm=tuple(float(v) for v in phys.lcm),
        I_E=tuple(tuple(float(v) for v in row) for row in phys.I_E),
    )
    drive = p.drive
    if math.isfinite(ident.pretension):
        drive = dataclasses.replace(drive, T0=float(ident.pretension))
    if np.all(np.isfinite(ident.spring_split)):
        d1, d2 = (float(v) for v in ident.spring_split)
        kA, kB, kC, kD = drive.k_S
        drive = dataclasses.replace(drive, k_S=(kA + d1, kB + d2, kC - d1, kD - d2))
    try:
        return dataclasses.replace(p, pantograph=pan, drive=drive)
    except ParameterError as exc:  # pragma: no cover - the bounds make every fit valid
        raise IdentificationError(f"the identified bodies are not physical: {exc}") from exc


def validate_pantograph(
    log: pd.DataFrame,
    p_identified: Params,
    *,
    damping: np.ndarray | float = 0.0,
    cutoff: float = FILTER_CUTOFF,
) -> float:
    """RMS error of the generalised force predicted by ``p_identified`` on a log [N·m].

    ``Q`` from the drive and the force sensor against ``M q̈ + C q̇ + G`` (+ ``damping · q̇``),
    both coordinates, with the processing of :func:`identify_pantograph` (same filter, edges
    trimmed).  Use a log the parameters were not identified from, e.g. the ``pantograph``
    experiment.

    Parameters
    ----------
    log : DataFrame
        Spec §8 log with :data:`REQUIRED_COLUMNS`.
    p_identified : Params
    damping : float or (2,) array
        Viscous damping on ``(alpha, phi1)`` [N·m·s/rad] to include, e.g.
        ``PantographIdentification.damping``.
    cutoff : float
        Low-pass cutoff [Hz].

    Raises
    ------
    IdentificationError
        As :func:`identify_pantograph` for missing columns or a too-short log.
    """
    rows = _prepare(log, p_identified, cutoff)
    pred = dy.inverse_dynamics(p_identified, rows.q, rows.qd, rows.qdd)
    pred = pred + np.asarray(damping, dtype=float) * rows.qd
    return float(np.sqrt(np.mean((rows.Q - pred) ** 2)))
