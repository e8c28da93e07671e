"""Savitzky-Golay differentiator: exact on polynomials, runs and gaps, bad time vectors."""

from __future__ import annotations

import numpy as np
import pytest

from uhp.estimators.differentiator import (
    Differentiator,
    TrackingFilter,
    differentiate,
    runs,
    sample_period,
)


@pytest.mark.parametrize("causal", [False, True])
def test_exact_on_polynomials_of_its_order(causal):
    t = np.arange(500) * 1e-3
    x = np.stack([2 - 3 * t + 4 * t**2 - 5 * t**3, 0.5 * t**2], -1)
    xd = np.stack([-3 + 8 * t - 15 * t**2, t], -1)
    xdd = np.stack([8 - 30 * t, np.ones_like(t)], -1)
    diff = Differentiator(window=41, polyorder=3, causal=causal)
    d = differentiate(t, x, diff)
    ok = d.available
    # causal: from half a window on; offline: everywhere
    assert ok[diff.min_samples(1e-3) - 1 :].all() and ok.all() == (not causal)
    np.testing.assert_allclose(d.x[ok], x[ok], atol=1e-12)
    np.testing.assert_allclose(d.x_dot[ok], xd[ok], atol=1e-8)
    np.testing.assert_allclose(d.x_ddot[ok], xdd[ok], atol=1e-4)


def test_causal_uses_only_the_past():
    t = np.arange(300) * 1e-3
    x = np.sin(7 * t)
    x2 = x.copy()
    x2[200:] += 1.0  # a change in the future
    diff = Differentiator(causal=True)
    a, b = differentiate(t, x, diff), differentiate(t, x2, diff)
    np.testing.assert_array_equal(a.x_dot[:200], b.x_dot[:200])
    assert not np.allclose(a.x_dot[200:], b.x_dot[200:])


def test_offline_is_zero_phase_on_a_sinusoid():
    t = np.arange(4000) * 1e-3
    w = 2 * np.pi * 0.5
    d = differentiate(t, np.sin(w * t), Differentiator())
    inner = slice(100, -100)
    np.testing.assert_allclose(d.x_dot[inner], w * np.cos(w * t[inner]), atol=1e-6)


def test_gaps_split_runs_and_short_runs_are_unavailable():
    t = np.arange(200) * 1e-3
    t[120:] += 0.05  # a 50 ms hole in time
    x = t**2
    x[50] = np.nan
    rr = runs(np.isfinite(x), t, sample_period(t))
    assert [(int(r[0]), int(r[-1]) + 1) for r in rr] == [(0, 50), (51, 120), (120, 200)]
    assert all(np.array_equal(r, np.arange(r[0], r[-1] + 1)) for r in rr)
    d = differentiate(t, x, Differentiator(window=21, polyorder=2))
    assert np.isnan(d.x_dot[50]) and not d.available[50]
    np.testing.assert_allclose(d.x_dot[d.available], 2 * t[d.available], atol=1e-9)
    # a run of 2 samples cannot carry a quadratic fit
    x2 = t**2
    x2[[2, 5]] = np.nan
    d2 = differentiate(t, x2, Differentiator(window=21, polyorder=2))
    assert not d2.available[3:5].any() and d2.available[6:].all()


def test_bad_settings_and_time_vectors():
    with pytest.raises(ValueError, match="polyorder"):
        Differentiator(polyorder=1)
    with pytest.raises(ValueError, match="odd"):
        Differentiator(window=40)
    # repeats and steps back are gaps, not the period
    assert sample_period(np.array([0.0, 0.001, 0.001, 0.002, 0.001, 0.002])) == 0.001
    with pytest.raises(ValueError, match="no two consecutive"):
        sample_period(np.array([0.3, 0.2, np.nan, 0.1]))
    # the same fit evaluated at the newest sample is noisier than at the centre
    centred = Differentiator(window=41, polyorder=3)
    newest = Differentiator(window=41, polyorder=3, causal=True)
    assert centred.noise_gain(2, 1e-3) < newest.noise_gain(2, 1e-3)
    with pytest.raises(ValueError, match="span"):
        Differentiator(span=0.0)


def test_default_windows_are_time_spans():
    """One setting for 100 Hz and 1 kHz logs: 0.1 s offline (odd), 0.16 s causal."""
    assert Differentiator().samples(1e-3) == 101 and Differentiator().samples(1e-2) == 11
    assert Differentiator(causal=True).samples(1e-3) == 161
    assert Differentiator(causal=True).samples(1e-2) == 17
    assert Differentiator(window=41).samples(1e-2) == 41


# ----------------------------------------------------------------------------- tracking filter

DT_TRACK = 1e-3


def test_tracking_velocity_meets_the_control_grade_frequency_bounds():
    """The control-grade bounds, on the exact response of the discrete filter at 1 kHz: gain within
    [0.9, 1.1] and lag <= 45° up to 5 Hz; gain <= 1 and lag < 90° in the tremor band;
    gain <= 1.2 at every frequency up to 500 Hz."""
    f = TrackingFilter()
    low = np.linspace(0.01, 5.0, 500)
    tremor = np.linspace(8.0, 12.0, 200)
    every = np.linspace(0.01, 500.0, 20001)
    H = f.frequency_response(low, DT_TRACK)
    assert np.all((np.abs(H) >= 0.9) & (np.abs(H) <= 1.1))
    assert np.all(-np.degrees(np.angle(H)) <= 45.0)
    H = f.frequency_response(tremor, DT_TRACK)
    assert np.all(np.abs(H) <= 1.0) and np.all(-np.degrees(np.angle(H)) < 90.0)
    assert np.all(np.abs(f.frequency_response(every, DT_TRACK)) <= 1.2)
    # the acceleration carries the same low-pass (documented alike)
    Ha = f.frequency_response(low, DT_TRACK, deriv=2)
    assert np.all((np.abs(Ha) >= 0.9) & (np.abs(Ha) <= 1.1))


def test_tracking_coefficients_are_the_continuous_design_and_the_response_what_filtering_does():
    """Independent checks of the two routes: the discrete response matches the continuous
    L(s) = w² / (s² + 2 z w s + w²) below 12 Hz (the bilinear map's warping is 1e-3 there),
    and filtering a sinusoid gives, in steady state, exactly the predicted gain and phase."""
    f = TrackingFilter()
    w, z = 2 * np.pi * f.bandwidth, f.damping
    fr = np.array([0.5, 2.0, 5.0, 10.0, 12.0])
    s = 1j * 2 * np.pi * fr
    L = w * w / (s * s + 2 * z * w * s + w * w)
    np.testing.assert_allclose(f.frequency_response(fr, DT_TRACK), L, atol=1.5e-3)
    t = np.arange(0, 3.0, DT_TRACK)
    for hz in (3.0, 10.0):
        om = 2 * np.pi * hz
        d = differentiate(t, np.sin(om * t), f)
        late = t > 1.5  # the start-up transient is long gone
        H = f.frequency_response(np.array([hz]), DT_TRACK)[0]
        # predicted: Re/Im of H (jω) e^{jωt} for sin -> velocity H·ω·cos(ωt + arg H)
        pred = np.abs(H) * om * np.cos(om * t + np.angle(H))
        np.testing.assert_allclose(d.x_dot[late], pred[late], rtol=0, atol=1e-9 * om)


def test_tracking_noise_gain_and_restart():
    """The white-noise gain of the velocity is sqrt(Σ h²) of its impulse response (measured on
    noise to 3 %), and each run after a gap restarts with its settling rows unavailable."""
    f = TrackingFilter()
    _, b_v, _, a = f.coefficients(DT_TRACK)
    from scipy.signal import lfilter

    h = lfilter(b_v, a, np.r_[1.0, np.zeros(4000)])
    gain = np.sqrt(np.sum(h * h))
    noise = np.random.default_rng(3).standard_normal(200_000)
    t = np.arange(noise.size) * DT_TRACK
    v = differentiate(t, noise, f).x_dot
    assert np.nanstd(v) == pytest.approx(gain, rel=0.03)
    # a gap at 1 s: both runs start from rest; the settling rows are NaN, then values
    t = np.r_[np.arange(0, 1.0, DT_TRACK), 2.0 + np.arange(0, 1.0, DT_TRACK)]
    d = differentiate(t, np.sin(t), f)
    n = f.settling_samples(DT_TRACK)
    assert n == 82
    for start in (0, 1000):
        assert np.all(np.isnan(d.x_dot[start : start + n]))
        assert np.all(np.isfinite(d.x_dot[start + n : start + 1000]))
