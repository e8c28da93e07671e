"""The model: every constant the code paths read, built once from a
:class:`~uhp.model.params.Params`.

Pinocchio's habit: the parameter set is the user's data (validated, with units and TOML); the
:class:`Model` is what the algorithms read.  It is a flat :class:`typing.NamedTuple` of floats
and small tuples of floats, so the same object serves the NumPy functions (attribute access on
Python floats), the compiled kernels (Numba passes a NamedTuple by value, fields by name) and the
twin.  Nothing in it is computed anywhere else: the cable table of spec §2, the Pantograph's
lengths of spec §3 and the body constants of :mod:`uhp.model.dynamics` stand here once.

:func:`model` builds it (cached on the parameter set, which is immutable and hashable).

Cable table (spec §2), cables ``A, B, C, D`` at indices ``0..3``:

=====  ==============  ===========  ========  =========  ======  ===========
cable  pulley plane    centre s_c   radius r  side σ     drum    motor sign
=====  ==============  ===========  ========  =========  ======  ===========
A      xz (s=x, u=y)   ``-l1``      ``r_p1``  ``+1``     1       ``+1``
B      yz (s=y, u=x)   ``+l1``      ``r_p1``  ``-1``     2       ``+1``
C      xz              ``+l2``      ``r_p2``  ``-1``     1       ``-1``
D      yz              ``-l2``      ``r_p2``  ``+1``     2       ``-1``
=====  ==============  ===========  ========  =========  ======  ===========

A cable's pulley plane and its drum are the same index (:data:`CABLE_AXIS`): A and C lie in
the xz-plane and wind on drum 1, B and D in the yz-plane on drum 2.  The spring elongation is
``n_i = |l_i| + r_i vartheta_i + s_i r_p1 q_m,drum(i) - L0_i`` (Eqs 3, 15 as corrected).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

from .params import PantographParams, Params

__all__ = ["CABLE_AXIS", "Model", "body_centres", "model"]

#: World axis of each cable's in-plane coordinate ``s`` (0 = x, 1 = y), which is also the index
#: of the drum that winds it (0 = q_m1, 1 = q_m2); the out-of-plane axis is ``1 - CABLE_AXIS``.
CABLE_AXIS = (0, 1, 0, 1)

Float2 = tuple[float, float]
Float4 = tuple[float, float, float, float]


class Model(NamedTuple):
    """Constants of the UHP model in SI units, named as in the paper and the spec.

    Drive (spec §2): ``l1, l2, r_p1, r_p2`` [m], ``k_S`` (4,) [N/m], ``T0`` [N], ``n_max`` [m]
    and the cable table ``cable_s_c`` [m], ``cable_r`` [m], ``cable_sigma`` [-], ``cable_s_m``
    (motor signs) [-], ``cable_L0`` (span at rest) [m], each (4,) in the order A, B, C, D.

    Motors (Eq 19, at the drum), one value per drum ``(drum 1, drum 2)``: ``I_m`` [kg·m²],
    ``B_m`` [N·m·s/rad], ``F_c`` [N·m], ``c_f`` [s/rad], ``k_t`` [N·m/A], ``N_gear``,
    ``eta_gear`` [-].

    Pantograph (spec §3): ``l3, L_G, L_C, l8, l9, l10`` [m], ``c = L_C / l3`` [-], the
    workspace radius at ``P_Tr`` ``r_Tr_max`` [m], ``g`` [m/s²].

    Bodies (:mod:`uhp.model.dynamics`): centres of mass of E1-E3 along the actuated bar from ``P_E``
    ``s_E1, s_E2, s_E3`` [m]; E4's centre from ``P_G`` along the transverse bar ``l84`` [m];
    E5's from ``P_I`` along the parallel bar ``lcm5`` [m]; masses ``m_E`` (5,) [kg]; principal
    inertias ``I_E`` (5 x (axial, in-plane, normal)) flattened to (15,) [kg·m²].

    Potentiometer maps (:class:`uhp.model.calibration.SensorCalibration`), one value per
    potentiometer ``(n_SA, n_SB)``: ``pot_calibrated`` (1.0 calibrated, 0.0 not: the reading is
    used as it is) [-], ``pot_c`` the coefficients ``c_2..c_6`` of ``n_SA``'s map then of
    ``n_SB``'s (10,) [m], the calibrated range ``pot_x_lo``, ``pot_x_hi`` [-] and the scale
    ``pot_R`` [m] of ``x = reading / R``.
    """

    l1: float
    l2: float
    r_p1: float
    r_p2: float
    k_S: Float4
    T0: float
    n_max: float
    cable_s_c: Float4
    cable_r: Float4
    cable_sigma: Float4
    cable_s_m: Float4
    cable_L0: Float4
    I_m: Float2
    B_m: Float2
    F_c: Float2
    c_f: Float2
    k_t: Float2
    N_gear: Float2
    eta_gear: Float2
    l3: float
    L_G: float
    L_C: float
    c: float
    l8: float
    l9: float
    l10: float
    r_Tr_max: float
    g: float
    s_E1: float
    s_E2: float
    s_E3: float
    l84: float
    lcm5: float
    m_E: tuple[float, float, float, float, float]
    I_E: tuple[float, ...]
    pot_calibrated: Float2
    pot_c: tuple[float, ...]
    pot_x_lo: Float2
    pot_x_hi: Float2
    pot_R: Float2


def body_centres(pp: PantographParams, lcm) -> tuple[float, float, float, float, float]:
    """Where the bodies' centres of mass sit along their bars (spec §5, :mod:`uhp.model.dynamics`)
    [m].

    ``(s_E1, s_E2, s_E3, l84, lcm5)``: E1-E3 from ``P_E`` along the actuated bar (``-l3 +
    lcm1``, ``l4 + d1 - lcm2``, ``l4 + d1 + lcm3``), E4 from ``P_G`` towards ``P_H`` (``l8 -
    lcm4``), E5 from ``P_I`` (``lcm5``), for the centre-of-mass distances ``lcm`` (5,) [m].
    """
    return (
        -pp.l3 + lcm[0], pp.l4 + pp.d1 - lcm[1], pp.l4 + pp.d1 + lcm[2], pp.l8 - lcm[3], lcm[4]
    )  # fmt: skip


def _f(values) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


@lru_cache(maxsize=64)
def model(p: Params) -> Model:
    """The :class:`Model` of parameter set ``p`` (built once per set; ``p`` is immutable)."""
    d, pp, pot = p.drive, p.pantograph, p.sensors.pot
    s_E1, s_E2, s_E3, l84, lcm5 = (float(v) for v in body_centres(pp, pp.lcm))
    return Model(
        l1=float(d.l1),
        l2=float(d.l2),
        r_p1=float(d.r_p1),
        r_p2=float(d.r_p2),
        k_S=_f(d.k_S),
        T0=float(d.T0),
        n_max=float(d.n_max),
        cable_s_c=_f((-d.l1, d.l1, d.l2, -d.l2)),
        cable_r=_f((d.r_p1, d.r_p1, d.r_p2, d.r_p2)),
        cable_sigma=(1.0, -1.0, -1.0, 1.0),
        cable_s_m=(1.0, 1.0, -1.0, -1.0),
        cable_L0=_f((d.l1, d.l1, d.l2, d.l2)),
        I_m=_f(m.I_m for m in p.motors),
        B_m=_f(m.B_m for m in p.motors),
        F_c=_f(m.F_c for m in p.motors),
        c_f=_f(m.c_f for m in p.motors),
        k_t=_f(m.k_t for m in p.motors),
        N_gear=_f(m.N_gear for m in p.motors),
        eta_gear=_f(m.eta_gear for m in p.motors),
        l3=float(pp.l3),
        L_G=float(p.L_G),
        L_C=float(p.L_C),
        c=float(p.c),
        l8=float(pp.l8),
        l9=float(pp.l9),
        l10=float(pp.l10),
        r_Tr_max=float(p.r_Tr_max),
        g=float(pp.g),
        s_E1=s_E1,
        s_E2=s_E2,
        s_E3=s_E3,
        l84=l84,
        lcm5=lcm5,
        m_E=_f(pp.m),
        I_E=_f(v for row in pp.I_E for v in row),
        pot_calibrated=_f(p.sensors.calibrated),
        pot_c=_f(c for pmap in pot for c in pmap.coefficients),
        pot_x_lo=_f(pmap.x_lo for pmap in pot),
        pot_x_hi=_f(pmap.x_hi for pmap in pot),
        pot_R=_f(pmap.R for pmap in pot),
    )
