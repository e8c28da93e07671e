"""The potentiometer map (uhp.model.sensors.PotentiometerMap, pot_correction) and its fit from a
locked sweep (uhp.identify.potentiometer), on synthetic sweeps made here.

A sweep: the drum follows a triangle so that the true elongation ``n = n0 + r_p1 q_drum`` covers
``x = n/R`` in ``[-0.9, 0.9]`` in both directions at 1 kHz; the encoder reads the drum angle
plus the backlash offset ``±r_p1·δ`` (δ = 0.15°, half of a 0.3° backlash at the drum, the sign
of the torque through the gear taken as the sign of the velocity), rounded to its 52 000
counts/rev; the potentiometer reads through the twin's formula (spec §6: 20 µm white noise,
12-bit ADC).  The truth's nonlinear part is the exact inverse of its deviation, taken on the
reading (``g(r) = r - n(r)``, by fixed-point iteration), pinned like the map: less its chord
through the terminals ``x = ±1``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uhp.export.codegen import c_functions
from uhp.identify import IdentificationError
from uhp.identify import potentiometer as IP
from uhp.model.sensors import (
    POT_BOW_MAX,
    POT_MAP_NONLINEARITY_MAX,
    POT_RANGE,
    SPEC_SENSORS,
    PotentiometerMap,
    check_potentiometer_map,
    inline,
    pot_correction,
    potentiometer_reading,
)

R = POT_RANGE
R_P1 = 0.01  #: [m] the nominal drum radius (spec §5)
DELTA = math.radians(0.3) / 2  #: [rad] half the backlash at the drum
N0 = 3e-4  #: [m] the elongation at q = 0 (the geometry's n_i0)
HALF_CODES = float(2 ** (SPEC_SENSORS.adc_bits - 1))
#: RMS of the potentiometer's white noise and its ADC's quantisation (lsb²/12) [m]
NOISE_RMS = math.hypot(SPEC_SENSORS.pot_noise_std, SPEC_SENSORS.adc_step / math.sqrt(12))
#: Accuracy asked of the fitted nonlinear part over the swept range [m]
TOL = 5e-6
X_CHECK = np.array([-0.8, -0.4, 0.4, 0.8])  #: where the standard errors are checked


def bow(b):
    """The twin's bow ``b·(1 - x²)`` of the true elongation (its formula's deviation)."""
    return lambda n: b * (1.0 - np.clip(n / R, -1.0, 1.0) ** 2)


def s_curve(n):
    """An S-curve the twin does not use: ``200 µm·(x³ - x⁵)`` (37 µm peak at x = 0.77)."""
    x = n / R
    return 200e-6 * (x**3 - x**5)


def sweep(seed, dev=None, *, periods=1, b=0.0, amp=0.9, backlash=True):
    """``(n_read, q, branch, n_true)`` of a triangle sweep of 10 s per period (module doc).

    ``b`` is the twin's own bow (through :func:`potentiometer_reading`); ``dev`` another
    deviation of the true elongation, added to the reading before its quantisation.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(10_000 * periods) / 10_000
    n_true = R * amp * (2.0 * np.abs(2.0 * ((t + 0.25) % 1.0) - 1.0) - 1.0)
    branch = np.where(np.gradient(n_true) >= 0, 1.0, -1.0)
    q = (n_true - N0) / R_P1 + (DELTA * branch if backlash else 0.0)
    q = np.round(q / SPEC_SENSORS.encoder_step) * SPEC_SENSORS.encoder_step
    n_dev = n_true if dev is None else n_true + dev(n_true)
    noise = rng.standard_normal(n_true.size)
    args = (R, SPEC_SENSORS.pot_noise_std, SPEC_SENSORS.adc_step, HALF_CODES, True)
    # the twin's chain on n + dev: its bow b(1 - x²) then acts on n + dev, a change of
    # 2 b dev/R (< 0.2 µm here, and b = 0 whenever dev is given)
    return potentiometer_reading(n_dev, b, noise, *args), q, branch, n_true


def inverse_error(dev, x):
    """``g(r) = r - n(r)`` at ``r = x·R`` for ``r = n + dev(n)`` (fixed point, to rounding)."""
    r = np.asarray(x, dtype=float) * R
    n = r.copy()
    for _ in range(30):  # contraction by |dev'| < 0.02 per step
        n = r - dev(n)
    return r - n


def pinned_truth(dev, x):
    """The truth's nonlinear part on the reading, less its chord through the terminals."""
    g_lo, g_hi = inverse_error(dev, -1.0), inverse_error(dev, 1.0)
    x = np.asarray(x)
    return inverse_error(dev, x) - 0.5 * (g_hi + g_lo) - 0.5 * (g_hi - g_lo) * x


def max_error(res, dev):
    """Largest difference [m] of the nonlinear parts, ``h_fit - h_true`` less its chord over
    the calibrated range (the affine part is not the map's to identify: it is the offsets' and
    the slope's; where the map pins it, at the terminals, is an extrapolation of the sweep)."""
    x = np.linspace(res.map.x_lo, res.map.x_hi, 401)
    d = res.map.h(x) - pinned_truth(dev, x)
    return float(np.max(np.abs(d - d[0] - (d[-1] - d[0]) * (x - x[0]) / (x[-1] - x[0]))))


# ---------------------------------------------------------------------------------------------
# the fit


@pytest.mark.parametrize(
    ("case", "b", "dev"),
    [
        ("twin bow 60 µm", POT_BOW_MAX, bow(POT_BOW_MAX)),
        ("twin bow 120 µm (2x datasheet)", 2 * POT_BOW_MAX, bow(2 * POT_BOW_MAX)),
        ("S-curve", 0.0, s_curve),
        ("linear", 0.0, lambda n: 0.0 * n),
    ],
)
def test_the_fitted_nonlinear_part_is_within_5_um_of_the_truth(case, b, dev):
    """Over 3 seeds of a 20 s sweep; measured: at most 0.76 µm (bow), 1.27 µm (2x bow),
    2.80 µm (S-curve), 0.67 µm (linear, where it is |h| itself); over 50 seeds of a 10 s sweep
    at most 1.7 / 2.1 / 3.9 / 1.5 µm."""
    for seed in range(3):
        n_read, q, branch, _ = sweep(seed, None if b else dev, periods=2, b=b)
        res = IP.identify_potentiometer(n_read, q, branch)
        assert max_error(res, dev) < TOL, (case, seed, max_error(res, dev))
        assert res.map.x_lo < -0.89 and res.map.x_hi > 0.89


def test_the_fit_finds_the_branch_offsets_and_the_slope_and_leaves_only_the_noise():
    """The two branches' offsets differ by ``2 r_p1 δ`` (52 µm), the slope is ``r_p1``, each to
    3 standard errors, and the residual is the noise and the ADC's (within 3 %)."""
    n_read, q, branch, _ = sweep(7, b=POT_BOW_MAX)
    res = IP.identify_potentiometer(n_read, q, branch)
    assert sum(res.n_samples.values()) == 10_000 and res.n_dropped == 0
    assert all(abs(n - 5000) <= 2 for n in res.n_samples.values()), res.n_samples
    gap = res.offsets[-1.0] - res.offsets[1.0]
    assert gap == pytest.approx(2 * R_P1 * DELTA, abs=3 * NOISE_RMS / math.sqrt(2500))
    assert abs(res.slope - R_P1) < 3 * res.slope_se
    assert res.residual_rms == pytest.approx(NOISE_RMS, rel=0.03)


def test_the_order_is_2_for_the_bow_and_above_2_for_the_s_curve():
    """20 seeds each (measured over 50: K = 2 in 50 of 50 for the bow, K = 5 in 50 of 50 for
    the S-curve)."""
    bow_orders = [IP.identify_potentiometer(*sweep(s, b=POT_BOW_MAX)[:3]).order for s in range(20)]
    s_orders = [IP.identify_potentiometer(*sweep(s, s_curve)[:3]).order for s in range(20)]
    assert sum(k == 2 for k in bow_orders) >= 16, bow_orders
    assert all(k > 2 for k in s_orders), s_orders
    res = IP.identify_potentiometer(*sweep(0, s_curve)[:3])
    assert set(res.held_out_rms) == {2, 3, 4, 5, 6}
    assert res.held_out_rms[2] > res.held_out_rms[res.order]


@pytest.mark.parametrize(("case", "b", "dev"), [("bow", POT_BOW_MAX, None), ("S", 0.0, s_curve)])
def test_the_standard_errors_are_honest(case, b, dev):
    """Over 50 seeds the fitted ``h`` at four ``x`` lies within 2σ of the truth in 85-99 % of
    cases (95 % if honest; measured 94.0 % for the bow, 90.0 % for the S-curve; 90.0 % for
    the 2x bow, whose inverse on the reading has a cubic part of 0.5 µm that K = 2 leaves)."""
    truth_dev = bow(b) if b else dev
    truth = pinned_truth(truth_dev, X_CHECK)
    hits = []
    for seed in range(50):
        res = IP.identify_potentiometer(*sweep(100 + seed, dev, b=b)[:3])
        hits.append(np.abs(res.map.h(X_CHECK) - truth) <= 2 * res.map.std(X_CHECK))
    assert 0.85 <= np.mean(hits) <= 0.99, (case, np.mean(hits, axis=0))


def test_a_bow_beyond_the_plausible_is_refused():
    """A bow of 4x the datasheet's (240 µm, nonlinearity 194 µm over x in [-0.9, 0.9]) is
    refused; 2x (above) is calibrated."""
    n_read, q, branch, _ = sweep(0, b=4 * POT_BOW_MAX)
    with pytest.raises(IdentificationError, match=r"exceeds the plausible 180\.0 µm") as exc:
        IP.identify_potentiometer(n_read, q, branch)
    assert "\n" not in str(exc.value)


def test_nan_rows_are_dropped_and_counted_and_saturated_rows_too():
    n_read, q, branch, _ = sweep(1, b=POT_BOW_MAX)
    n_read[::100] = np.nan
    q[5::100] = np.inf
    branch = branch.copy()
    branch[7::1000] = np.nan
    n_read[3::1000] = R  # at the rail
    res = IP.identify_potentiometer(n_read, q, branch)
    assert res.n_dropped == 100 + 100 + 10 and res.n_saturated == 10
    assert sum(res.n_samples.values()) == 10_000 - 220


def one_line_error(match, *args, **kwargs):
    with pytest.raises(IdentificationError, match=match) as exc:
        IP.identify_potentiometer(*args, **kwargs)
    assert "\n" not in str(exc.value)


def test_bad_sweeps_are_refused_with_one_line():
    n_read, q, branch, _ = sweep(2, b=POT_BOW_MAX)
    one_line_error("covers x in", *sweep(2, b=POT_BOW_MAX, amp=0.4)[:3])  # too short
    one_line_error("covers x in", n_read[n_read > 0], q[n_read > 0], branch[n_read > 0])
    few = branch.copy()
    few[np.flatnonzero(branch < 0)[100:]] = 1.0  # 100 samples left on branch -1
    one_line_error("branch -1.0 has 100 samples", n_read, q, few)
    rng = np.random.default_rng(0)
    one_line_error("not a locked sweep", n_read, rng.permutation(q), branch)
    moving = 0.3e-3 * np.sin(2 * np.pi * 1.3 * np.arange(q.size) * 1e-3)  # not a function of x
    one_line_error("not a locked sweep", n_read + moving, q, branch)
    # an error that *is* a function of x passes for a map, and is refused as implausible
    one_line_error("exceeds the plausible", n_read + 1e-3 * np.sin(q), q, branch)
    one_line_error("1-D of one length", n_read, q[:-1], branch)
    one_line_error("branch has shape", n_read, q, branch[:-1])
    one_line_error("no finite", np.full(10, np.nan), np.zeros(10))
    one_line_error("max_order", n_read, q, branch, max_order=9)


def test_a_sweep_without_backlash_needs_no_branches():
    n_read, q, _, _ = sweep(3, b=POT_BOW_MAX, backlash=False)
    res = IP.identify_potentiometer(n_read, q)
    assert list(res.offsets) == [None] and res.n_samples == {None: 10_000}
    assert max_error(res, bow(POT_BOW_MAX)) < TOL


# ---------------------------------------------------------------------------------------------
# the map and its correction


def test_corrected_readings_of_a_bowed_potentiometer_are_the_true_length():
    """After the fit's map and its affine part (the branch offset and the slope, which the
    geometry's calibration supplies), the corrected reading is the true length to the noise:
    the mean error per 0.1 of x is within 5 µm + 3 noise standard errors."""
    n_read, q, branch, n_true = sweep(4, periods=2, b=POT_BOW_MAX)
    res = IP.identify_potentiometer(n_read, q, branch)
    n = res.map.correct(n_read)
    affine = np.array([res.offsets[v] for v in branch]) + res.slope * q
    # the affine model of n_true: n0 + r_p1 (q - δ·branch); the fit's offset holds the bow at 0
    err = (n - affine) - (n_true - (N0 + R_P1 * (q - DELTA * branch)))
    bins = np.digitize(n_true / R, np.linspace(-0.9, 0.9, 19))
    for k in np.unique(bins):
        e = err[bins == k]
        assert abs(e.mean()) < TOL + 3 * NOISE_RMS / math.sqrt(e.size), k
    assert np.std(err) == pytest.approx(NOISE_RMS, rel=0.05)
    uncorrected = (n_read - affine) - (n_true - (N0 + R_P1 * (q - DELTA * branch)))
    # the bow was there: 60 µm (1 - x²) is 40-60 µm higher at mid-range than beyond 0.8
    mid, ends = np.abs(n_true) < 0.2 * R, np.abs(n_true) > 0.8 * R
    assert np.mean(uncorrected[mid]) - np.mean(uncorrected[ends]) > 30e-6


@pytest.mark.parametrize("mult", [1, 2, 3])
def test_one_step_against_the_exact_inverse(mult):
    """For a map on the reading the correction is exact by construction; for a deviation of
    the *true* length taken as one (the twin's convention), one step errs by at most
    ``max|dh/dn|·max|h|``: measured 0.09 / 0.37 / 0.83 µm for the twin's bow at 1 / 2 / 3 x
    the datasheet's, 0.36 / 1.4 / 3.3 µm for a cubic of that size, all far below the noise."""
    b = mult * POT_BOW_MAX
    n = np.linspace(-R, R, 20_001)
    for dev, dh_dn in ((bow(b), 2 * b / R), (lambda n: b * (n / R) ** 3, 3 * b / R)):
        r = n + dev(n)
        one_step = r - dev(r)
        assert np.max(np.abs(one_step - n)) <= 1.01 * dh_dn * b
        assert np.max(np.abs(one_step - n)) < 0.2 * SPEC_SENSORS.pot_noise_std
    m = PotentiometerMap(c=(-b, 0.3 * b), cov=np.zeros((2, 2)))
    assert np.allclose(m.correct(n), n - m.h(n / R), rtol=0, atol=1e-15)  # one evaluation


def test_pot_correction_is_one_formula_for_numpy_numba_and_c():
    m = PotentiometerMap(c=(-6e-5, 1e-5, 2e-6, -3e-6, 1e-6), cov=np.zeros((5, 5)))
    r = np.linspace(-R, R, 7)
    want = r - m.h(r / R)
    assert np.allclose(pot_correction(r, *m.coefficients, R), want, rtol=0, atol=1e-15)
    got = [inline.pot_correction(v, *m.coefficients, R) for v in r]
    assert np.allclose(got, want, rtol=0, atol=1e-15)
    c_text = c_functions([pot_correction], param_types={})  # and it is in the C subset
    assert "poly = x * x * (c2 + x * (c3 + x * (c4 + x * (c5 + x * c6))));" in c_text
    assert "return reading - (poly - (c2 + c4 + c6) - x * (c3 + c5));" in c_text


def test_the_linear_map_is_the_identity():
    m = PotentiometerMap.linear()
    r = np.array([-0.02, 0.0, 0.01])
    assert m.is_linear and m.order == 1 and m.nonlinearity() == 0.0
    assert np.array_equal(m.correct(r), r) and m.correct(r) is not r
    assert np.array_equal(m.std(r / R), np.zeros(3)) and m.coefficients == (0.0,) * 5
    assert not m.outside(r).any()


def test_std_outside_and_nonlinearity():
    m = PotentiometerMap(c=(-6e-5,), cov=((4e-12,),), x_lo=-0.9, x_hi=0.8)
    assert m.std(0.5) == pytest.approx(2e-6 * 0.75)  # |ψ_2(0.5)| = |0.25 - 1|
    assert m.outside(np.array([-0.95, 0.0, 0.85]) * R).tolist() == [True, False, True]
    # chord from h(-0.9) to h(0.8), deviation of -6e-5 (x² - 1) from it, largest at x = -0.05
    chord = lambda x: -6e-5 * (0.81 + (0.64 - 0.81) * (x + 0.9) / 1.7 - 1.0)  # noqa: E731
    assert m.nonlinearity() == pytest.approx(abs(chord(-0.05) - m.h(-0.05)), rel=1e-9)
    full = PotentiometerMap(c=(-POT_BOW_MAX,), cov=((0.0,),))
    assert full.nonlinearity() == pytest.approx(POT_BOW_MAX)  # the twin's bow: its amplitude


def test_the_dict_form_round_trips_through_toml():
    import tomllib

    res = IP.identify_potentiometer(*sweep(5, s_curve)[:3])
    for m in (res.map, PotentiometerMap.linear()):
        d = m.to_dict()
        assert PotentiometerMap.from_dict(d) == m
        text = "\n".join(f"{k} = {toml(v)}" for k, v in d.items())  # as params.py writes
        assert PotentiometerMap.from_dict(tomllib.loads(text)) == m


def toml(v):
    if isinstance(v, list):
        return "[" + ", ".join(toml(x) for x in v) + "]"
    return repr(float(v))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"c": (1e-5, "a")}, "c must be numbers"),
        ({"c": (np.nan,), "cov": ((0.0,),)}, "c must be finite"),
        ({"c": (1e-5,), "cov": ((np.inf,),)}, "cov must be finite"),
        ({"c": (1e-5,) * 6, "cov": np.zeros((6, 6))}, "at most 5"),
        ({"c": (1e-5,)}, r"cov has shape \(0, 0\), expected \(1, 1\)"),
        ({"c": (1e-5, 0.0), "cov": ((1.0, 0.5), (0.4, 1.0))}, "symmetric"),
        ({"c": (1e-5, 0.0), "cov": ((1.0, 2.0), (2.0, 1.0))}, "positive semi-definite"),
        ({"x_lo": 0.5, "x_hi": 0.1}, "x_lo < x_hi"),
        ({"x_lo": -1.5}, "x_lo < x_hi"),
        ({"R": 0.0}, "R must be > 0"),
        ({"R": "x"}, "R must be numbers"),
    ],
)
def test_invalid_maps_give_one_line_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match) as exc:
        PotentiometerMap(**kwargs)
    assert "\n" not in str(exc.value)


def test_from_dict_and_the_plausibility_check_refuse_with_one_line():
    d = PotentiometerMap.linear().to_dict()
    for bad, match in (({**d, "k": 1}, r"unknown \['k'\]"), ({"c": []}, "missing"),
                       ([1.0], "is a table")):  # fmt: skip
        with pytest.raises(ValueError, match=match) as exc:
            PotentiometerMap.from_dict(bad)
        assert "\n" not in str(exc.value)
    ok = PotentiometerMap(c=(-2 * POT_BOW_MAX,), cov=((0.0,),))
    assert check_potentiometer_map(ok) is ok
    bad = PotentiometerMap(c=(-1.01 * POT_MAP_NONLINEARITY_MAX,), cov=((0.0,),))
    with pytest.raises(ValueError, match=r"nonlinearity 181\.8 µm .* exceeds") as exc:
        check_potentiometer_map(bad)
    assert "\n" not in str(exc.value)
