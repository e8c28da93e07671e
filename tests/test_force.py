"""Contact-force estimators on exact synthetic data (spec §3; both causal-capable)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOMINAL
from synth import synthetic
from uhp.estimators.differentiator import Differentiator
from uhp.estimators.estimate import OBSERVER_SETTLING, estimate_contact_force, estimate_kinematics
from uhp.model.flags import Flag


def _force(t):
    return np.stack(
        [20 * np.sin(2 * np.pi * 0.3 * t), 15 * np.cos(2 * np.pi * 0.25 * t), -5 + 0 * t], -1
    )


@pytest.fixture(scope="module")
def log():
    t = np.arange(0, 6.0, 1e-3)
    return synthetic(NOMINAL, t, _force(t))


def _kin(log):
    est = estimate_kinematics(NOMINAL, log["q_m"], log["n_SA"], log["n_SB"])
    assert np.all(est.flags == 0)
    return est, np.stack([est.alpha, est.phi1], -1)


def test_kinematics_recover_the_synthetic_motion(log):
    _, q = _kin(log)
    np.testing.assert_allclose(q, log["q"], atol=1e-12)


def test_inverse_dynamics_offline_recovers_the_force(log):
    est, q = _kin(log)
    f = estimate_contact_force(NOMINAL, log["t"], q, est.F_Tr)
    inner = slice(100, -100)  # away from the ends, where the fit is one-sided
    err = np.linalg.norm(f.F_Cn[inner] - log["F_Cn_t"][inner], axis=-1)
    assert err.mean() <= 0.05 and err.max() <= 0.1
    assert np.all(f.flags == 0)
    # nothing along the bar (at the smoothed pose the estimator used): tangential
    from uhp.model.pantograph import P_Tr_from_angles

    P = P_Tr_from_angles(NOMINAL, f.q[:, 0], f.q[:, 1])
    e = (P - [0.0, 0.0, NOMINAL.pantograph.l3]) / NOMINAL.pantograph.l3
    assert np.max(np.abs(np.sum(f.F_Cn * e, -1))) < 1e-9


def test_inverse_dynamics_causal_recovers_the_force(log):
    est, q = _kin(log)
    causal = Differentiator(causal=True)
    f = estimate_contact_force(NOMINAL, log["t"], q, est.F_Tr, differentiator=causal)
    n0 = causal.min_samples(1e-3) - 1  # no estimate before a full past window
    assert np.all(np.isnan(f.F_Cn[:n0])) and np.all(np.isfinite(f.F_Cn[n0:]))
    err = np.linalg.norm(f.F_Cn[n0:] - log["F_Cn_t"][n0:], axis=-1)
    assert err.mean() <= 0.05


def test_momentum_observer_follows_the_filtered_force(log):
    """ṙ = K (Q_ext - r): after five time constants the estimate is the truth passed through
    the same first-order lag, and with a constant force it converges to the force itself."""
    K = 100.0
    est, q = _kin(log)
    f = estimate_contact_force(NOMINAL, log["t"], q, est.F_Tr, method="momentum", gain=K)
    n0 = Differentiator(causal=True).min_samples(1e-3) - 1  # rows before the velocity exists
    n5 = n0 + int(np.ceil(OBSERVER_SETTLING / (K * 1e-3)))
    assert np.all(f.flags[:n0] == Flag.DERIVATIVE_UNAVAILABLE)
    assert np.all(f.flags[n0:n5] == Flag.OBSERVER_TRANSIENT) and np.all(f.flags[n5:] == 0)
    from scipy.signal import lfilter

    a = np.exp(-K * 1e-3)
    lagged = lfilter([1 - a], [1, -a], log["F_Cn_t"], axis=0)
    err = np.linalg.norm(f.F_Cn[n5:] - lagged[n5:], axis=-1)
    assert err.mean() <= 0.05


def test_momentum_observer_converges_to_a_constant_force():
    t = np.arange(0, 1.0, 1e-3)
    F = np.tile([10.0, -8.0, 3.0], (t.size, 1))
    log = synthetic(NOMINAL, t, F)
    est, q = _kin(log)
    K = 100.0
    f = estimate_contact_force(NOMINAL, t, q, est.F_Tr, method="momentum", gain=K)
    n0 = Differentiator(causal=True).min_samples(1e-3) - 1
    err = np.linalg.norm(f.F_Cn - log["F_Cn_t"], axis=-1)[n0:]
    tau = int(1 / (K * 1e-3))
    assert err[0] > 5.0  # starts from zero
    # first-order: after k time constants e^-k of the initial error is left
    for k in (1, 2, 3, 5):
        assert err[k * tau] / err[0] == pytest.approx(np.exp(-k), rel=0.05, abs=1e-3)
    assert err[8 * tau :].max() <= 0.05


def test_force_rows_next_to_gaps_and_bad_rows():
    t = np.arange(0, 0.5, 1e-3)
    log = synthetic(NOMINAL, t, _force(t))
    nA = log["n_SA"].copy()
    nA[200] = np.nan
    est = estimate_kinematics(NOMINAL, log["q_m"], nA, log["n_SB"])
    q = np.stack([est.alpha, est.phi1], -1)
    n0 = Differentiator(causal=True).min_samples(1e-3) - 1  # the causal start-up of each run
    for method, start in (("inverse-dynamics", 0), ("momentum", n0)):
        f = estimate_contact_force(NOMINAL, t, q, est.F_Tr, method=method)
        assert np.all(np.isnan(f.F_Cn[200])) and f.flags[200] == 0  # the kinematics' NaN
        assert np.all(np.isnan(f.F_Cn[:start])) and np.all(np.isnan(f.F_Cn[201 : 201 + start]))
        assert np.all(f.flags[:start] == Flag.DERIVATIVE_UNAVAILABLE)
        assert np.all(np.isfinite(f.F_Cn[start:200]))
        assert np.all(np.isfinite(f.F_Cn[201 + start :]))


def test_bad_method_and_gain():
    t = np.arange(10) * 1e-3
    q = np.zeros((10, 2))
    with pytest.raises(ValueError, match="unknown method"):
        estimate_contact_force(NOMINAL, t, q, np.zeros((10, 3)), method="magic")
    with pytest.raises(ValueError, match="gain"):
        estimate_contact_force(NOMINAL, t, q, np.zeros((10, 3)), method="momentum", gain=0.0)
