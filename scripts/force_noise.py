"""Contact-force estimators under the spec's sensor noise (spec §6): how large is the error?

The scenario is the spec §7 "pantograph" experiment, made exact with
:mod:`uhp.experiments.synthetic` instead of simulated:

* **Motion.**  The handle runs round a circle of ``R_CN`` = 90 mm at ``P_Cn``, 0.2 Hz, as
  ``q = (alpha, phi1) = A (sin wt, cos wt)`` (:func:`uhp.experiments.synthetic.circle`).  ``P_Cn =
  -c P_Tr + const`` and ``|P_Tr,xy| = l3 sin A`` at the four extremes, so ``A = asin(R_CN / (c
  l3))`` (0.1411 rad with the nominal ``c = 3.2``, ``l3 = 0.2 m``; between the extremes the radius
  dips by the fraction ``≈ A²/24``, 0.07 mm at ``P_Cn``).  The tremor shakes the handle by
  :data:`TREMOR_MOTION` = 30 µm per sine on top (``--shake``; 0 gives the bare circle).
* **User force.**  A smooth pattern of 0.2-0.3 Hz with ``|F_Cn|`` up to about 50 N
  (:data:`FORCE_PATTERN`), plus physiological tremor as spec §7 describes it: per axis two
  sines of 0.25 N at seeded frequencies in 8-12 Hz with seeded phases.
* **Sensors.**  :func:`uhp.experiments.synthetic.synthetic_log` gives the exact drum angles and
spring
  elongations; the spec §6 sensor models are then applied to them, each a small seeded
  function below: :func:`encoder` (quantisation, 52 000 counts per drum revolution),
  :func:`potentiometer_bow` (static nonlinearity, at most 0.1 % of the 60 mm span),
  :func:`potentiometer_noise` (white, σ = 20 µm) and :func:`adc` (12 bits over ±30 mm).

Every estimator of :func:`uhp.estimators.estimate.estimate_contact_force` is run on the noisy
readings after :func:`uhp.estimators.estimate.estimate_kinematics`, and the error ``|F_Cn_est -
F_Cn,t|`` (the norm of the 3-vector difference to the true tangential force) is taken over the rows
that both estimates flag 0.  The script prints Markdown tables:

1. every estimator with all of the spec's noise: mean, RMS and max error;
2. the error from each noise source alone (so a reader sees which dominates);
3. the drive estimate ``F_Tr`` (and ``P_Tr``) per noise source: the potentiometer bow is a
   bias that no estimator downstream can remove;
4. - 6. sweeps of the offline and causal differentiators (window, polyorder) and of the
   momentum observer's gain, each on exact and noisy data: the bias-noise trade-off.

The library defaults are not changed here; ``docs/estimators.md`` carries the output of
``python scripts/force_noise.py`` (about 20 s) and discusses it.  ``--quick`` runs 5 s of data
and a smaller sweep.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from scipy.signal import lfilter

from uhp.estimators.differentiator import Differentiator
from uhp.estimators.estimate import MOMENTUM_GAIN, estimate_contact_force, estimate_kinematics
from uhp.experiments.synthetic import SyntheticLog, circle, synthetic_log
from uhp.model.params import Params, nominal

# --- scenario (spec §7 "pantograph") ---------------------------------------------------------
RATE = 1000.0  # Hz, spec §6: all sensors sampled synchronously at 1 kHz
DURATION = 20.0  # s, spec §7: four periods of the 0.2 Hz circle
R_CN = 0.090  # m, radius of the handle's circle at P_Cn (spec §7 "pantograph")
F_CIRCLE = 0.2  # Hz
#: Smooth user force ``(amplitude [N], frequency [Hz], phase [rad], offset [N])`` per axis x,
#: y, z: tangential components of up to 35 N, a mostly axial (unobservable) -10 ± 5 N push.
FORCE_PATTERN = (
    (35.0, 0.25, 0.0, 0.0),
    (35.0, 0.30, math.pi / 3, 0.0),
    (5.0, 0.20, 0.0, -10.0),
)
TREMOR_AMPLITUDE = 0.25  # N per sine, two sines per axis (spec §7)
TREMOR_BAND = (8.0, 12.0)  # Hz
#: Shake of the handle under the tremor [m] per sine at P_Cn: 0.25 N on the spec §7 firm arm
#: (1.5 kg, 1500 N/m, 30 N s/m) plus the robot (≈ 900 N/m, ≈ 1 kg at the handle) at 10 Hz,
#: |k - m w² + j c w| ≈ 7.9 kN/m, moves it by ≈ 30 µm.  Its acceleration (≈ 0.13 m/s²) is
#: what a differentiator with too long a window smooths away.
TREMOR_MOTION = 30e-6

# --- sensors (spec §6) -----------------------------------------------------------------------
ENCODER_COUNTS = 4 * 500 * 26  # 500 CPT, quadrature x4 at the motor, x26 gear: per drum rev
POT_HALF_RANGE = 0.030  # m: the potentiometer reads ±30 mm
POT_SPAN = 2 * POT_HALF_RANGE  # m: its full scale (FS)
ADC_BITS = 12
POT_NOISE = 20e-6  # m, white-noise standard deviation
POT_NONLINEARITY = 1e-3  # of FS: |bow| <= 0.1 % of 60 mm = 60 µm

# --- evaluation ------------------------------------------------------------------------------
END_MARGIN = 0.1  # s: the "steady" max leaves out this much at both ends of the log
GAINS = (30.0, 100.0, MOMENTUM_GAIN)  # 1/s: momentum-observer gains of tables 1 and 2


# =============================================================================================
# Scenario


def circle_amplitude(p: Params, radius: float = R_CN) -> float:
    """Amplitude ``A`` [rad] of ``q = A (sin wt, cos wt)`` that puts ``P_Cn`` on ``radius`` [m].

    ``P_Cn = -c P_Tr + const`` (Eq 29) and at ``q = (A, 0)`` or ``(0, A)`` the horizontal
    distance of ``P_Tr`` from ``P0`` is ``l3 sin A``.
    """
    return math.asin(radius / (p.c * p.pantograph.l3))


class Tremor(NamedTuple):
    """Physiological tremor (spec §7): two sines per axis, seeded."""

    frequency: np.ndarray  #: (2, 3) [Hz], uniform in TREMOR_BAND
    phase: np.ndarray  #: (2, 3) [rad], uniform


def tremor(rng: np.random.Generator) -> Tremor:
    """Draw the tremor's frequencies and phases."""
    return Tremor(rng.uniform(*TREMOR_BAND, size=(2, 3)), rng.uniform(0.0, 2 * np.pi, (2, 3)))


def user_force(t: np.ndarray, tr: Tremor) -> np.ndarray:
    """The user's force on the handle [N], (N, 3): :data:`FORCE_PATTERN` plus tremor.

    The tremor is, per axis, two sines of :data:`TREMOR_AMPLITUDE` at ``tr``'s frequencies
    and phases (spec §7).
    """
    t = np.asarray(t, dtype=float)
    F = np.stack(
        [a * np.sin(2 * np.pi * f * t + ph) + off for a, f, ph, off in FORCE_PATTERN], axis=-1
    )
    for k in range(2):
        F += TREMOR_AMPLITUDE * np.sin(2 * np.pi * tr.frequency[k] * t[:, None] + tr.phase[k])
    return F


def tremor_motion(
    p: Params, t: np.ndarray, tr: Tremor, amplitude: float = TREMOR_MOTION
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The handle's shake under the tremor: ``(q, q̇, q̈)`` [rad, rad/s, rad/s²], (N, 2) each.

    ``amplitude`` [m] at ``P_Cn`` per sine, i.e. ``amplitude / (c l3)`` rad, at the x (for
    ``alpha``) and y (for ``phi1``) tremor frequencies of ``tr``.
    """
    t = np.asarray(t, dtype=float)[:, None]
    a = amplitude / (p.c * p.pantograph.l3)
    q, qd, qdd = (np.zeros((t.shape[0], 2)) for _ in range(3))
    for k in range(2):
        w = 2 * np.pi * tr.frequency[k, :2]
        s, c = np.sin(w * t + tr.phase[k, :2]), np.cos(w * t + tr.phase[k, :2])
        q += a * s
        qd += a * w * c
        qdd -= a * w * w * s
    return q, qd, qdd


class Scenario(NamedTuple):
    """Times, motion and exact log of the experiment (SI units)."""

    t: np.ndarray  #: (N,) [s]
    q: np.ndarray  #: (N, 2) true (alpha, phi1) [rad]
    F_Cn: np.ndarray  #: (N, 3) the user's full force [N]
    log: SyntheticLog  #: exact sensor readings and truth


def scenario(
    p: Params, duration: float, rng: np.random.Generator, shake: float = TREMOR_MOTION
) -> Scenario:
    """The exact log of ``duration`` [s] at :data:`RATE` (the module docstring's experiment).

    ``shake`` [m] is the handle's tremor motion per sine at ``P_Cn`` (:func:`tremor_motion`).
    """
    t = np.arange(round(duration * RATE)) / RATE
    tr = tremor(rng)
    q, qd, qdd = (
        a + b
        for a, b in zip(
            circle(t, circle_amplitude(p), F_CIRCLE), tremor_motion(p, t, tr, shake), strict=True
        )
    )
    F = user_force(t, tr)
    return Scenario(t, q, F, synthetic_log(p, q, qd, qdd, F))


# =============================================================================================
# Sensor models (spec §6).  Each takes the exact signal and returns the reading.


def encoder(q_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Encoder quantisation of the drum angles [rad], (N, 2).

    One count is ``2π / 52 000`` rad at the drum (500 CPT quadrature = 2000 counts per motor
    revolution, 26:1 gear), 0.12 mrad or 1.2 µm of cable on the 10 mm drum.  Where the true
    zero falls inside a count is unknown: a seeded phase ``u ~ U[0, 1)`` per motor, so the
    reading is ``step (round(q / step + u) - u)`` and the error is within half a count.
    """
    step = 2 * np.pi / ENCODER_COUNTS
    u = rng.uniform(0.0, 1.0, size=2)
    return step * (np.round(np.asarray(q_m) / step + u) - u)


def potentiometer_bow(n: np.ndarray, sign: float, zeroed: bool = False) -> np.ndarray:
    """Static nonlinearity of a potentiometer: the reading error [m] at elongation ``n`` [m].

    A parabolic bow referred to the end points of the ±30 mm range, ``sign · e (1 - (n /
    30 mm)²)`` with ``e = 0.1 % · 60 mm = 60 µm``: the worst case the spec allows, and at its
    largest mid-range, where the springs work.  ``zeroed`` subtracts the error at ``n = 0``, as
    a zero calibration at rest would (what is left is ``-sign · e (n / 30 mm)²``).
    """
    e = POT_NONLINEARITY * POT_SPAN
    x = np.asarray(n) / POT_HALF_RANGE
    return sign * e * ((0.0 if zeroed else 1.0) - x * x)


def potentiometer_noise(n: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """White measurement noise [m] of standard deviation :data:`POT_NOISE`, shaped like ``n``."""
    return rng.normal(0.0, POT_NOISE, np.shape(n))


def adc(n: np.ndarray) -> np.ndarray:
    """12-bit ADC over the ±30 mm range [m]: 4096 codes of 14.6 µm, code 2048 at ``n = 0``.

    Readings beyond the range saturate at the first and last codes.
    """
    lsb = POT_SPAN / 2**ADC_BITS
    code = np.clip(np.round((np.asarray(n) + POT_HALF_RANGE) / lsb), 0, 2**ADC_BITS - 1)
    return code * lsb - POT_HALF_RANGE


@dataclass(frozen=True)
class Sensors:
    """Which spec §6 effects to apply (all of them by default)."""

    encoder: bool = True
    adc: bool = True
    noise: bool = True
    bow: bool = True
    bow_zeroed: bool = False  #: calibrate the potentiometers' zero at rest

    @classmethod
    def none(cls) -> Sensors:
        """Exact readings."""
        return cls(encoder=False, adc=False, noise=False, bow=False)


class Readings(NamedTuple):
    """Sensor readings (SI units)."""

    q_m: np.ndarray  #: (N, 2) [rad]
    n_SA: np.ndarray  #: (N,) [m]
    n_SB: np.ndarray  #: (N,) [m]


def read_sensors(log: SyntheticLog, sensors: Sensors, seed: int) -> Readings:
    """Apply ``sensors`` to the exact readings of ``log``.

    Each effect draws from its own stream of ``seed``, so a source alone and all of them
    together see the same realisation (same noise, same encoder phase, same bow signs).
    """
    s_enc, s_noise, s_bow = np.random.SeedSequence([seed, 1]).spawn(3)
    q_m = encoder(log.q_m, np.random.default_rng(s_enc)) if sensors.encoder else log.q_m
    noise = np.random.default_rng(s_noise)
    signs = np.random.default_rng(s_bow).choice([-1.0, 1.0], size=2)
    out = []
    for n, sign in zip((log.n_SA, log.n_SB), signs, strict=True):
        r = n.copy()
        if sensors.bow:
            r += potentiometer_bow(n, sign, sensors.bow_zeroed)
        if sensors.noise:
            r += potentiometer_noise(n, noise)
        out.append(adc(r) if sensors.adc else r)
    return Readings(q_m, out[0], out[1])


#: The noise sources of table 2: each alone, then all together.
SOURCES: tuple[tuple[str, Sensors], ...] = (
    ("none (exact data)", Sensors.none()),
    ("encoder quantisation", replace(Sensors.none(), encoder=True)),
    ("potentiometer ADC (12 bit)", replace(Sensors.none(), adc=True)),
    ("potentiometer noise (20 µm)", replace(Sensors.none(), noise=True)),
    ("potentiometer bow (60 µm)", replace(Sensors.none(), bow=True)),
    ("potentiometer bow, zeroed at rest", replace(Sensors.none(), bow=True, bow_zeroed=True)),
    ("all (spec §6)", Sensors()),
    ("all, potentiometers zeroed at rest", Sensors(bow_zeroed=True)),
)


# =============================================================================================
# Estimators and metrics


class Estimator(NamedTuple):
    """One configuration of :func:`uhp.estimators.estimate.estimate_contact_force`."""

    label: str
    method: str
    differentiator: Differentiator | None = None
    gain: float = MOMENTUM_GAIN


def default_estimators() -> list[Estimator]:
    """Inverse dynamics offline and causal (library default windows), the observer at GAINS."""
    dt = 1.0 / RATE
    off, cau = Differentiator(), Differentiator(causal=True)
    out = [
        Estimator(
            f"inverse dynamics, offline ({off.samples(dt)}, {off.polyorder})", "inverse-dynamics"
        ),
        Estimator(
            f"inverse dynamics, causal ({cau.samples(dt)}, {cau.polyorder})",
            "inverse-dynamics",
            cau,
        ),
    ]
    for K in GAINS:
        default = " (default)" if K == MOMENTUM_GAIN else ""
        out.append(Estimator(f"momentum, K = {K:g} 1/s{default}", "momentum", gain=K))
    return out


class Metrics(NamedTuple):
    """Error statistics of ``|F_Cn_est - F_Cn,t|`` [N] over the rows flagged 0."""

    mean: float
    rms: float
    max: float
    max_steady: float  #: max over the rows at least END_MARGIN from both ends
    rows: int  #: rows flagged 0
    lagged_mean: float  #: mean error against the truth through the observer's lag (else NaN)


class Kinematics(NamedTuple):
    """Kinematic estimate of the readings, as the force estimators take it."""

    q: np.ndarray  #: (N, 2) [rad]
    F_Tr: np.ndarray  #: (N, 3) [N]
    P_Tr: np.ndarray  #: (N, 3) [m]
    flags: np.ndarray  #: (N,)


def kinematics(p: Params, r: Readings) -> Kinematics:
    """:func:`uhp.estimators.estimate.estimate_kinematics` of the readings."""
    k = estimate_kinematics(p, r.q_m, r.n_SA, r.n_SB)
    return Kinematics(np.stack([k.alpha, k.phi1], axis=-1), k.F_Tr, k.P_Tr, k.flags)


def force_error(p: Params, sc: Scenario, kin: Kinematics, est: Estimator) -> Metrics:
    """Run ``est`` on ``kin`` and compare with the true tangential force of ``sc``."""
    f = estimate_contact_force(
        p, sc.t, kin.q, kin.F_Tr, method=est.method, differentiator=est.differentiator,
        gain=est.gain,
    )  # fmt: skip
    truth = sc.log.F_Cn_t
    good = (f.flags == 0) & (kin.flags == 0)
    err = np.linalg.norm(f.F_Cn - truth, axis=-1)
    steady = good & (sc.t >= sc.t[0] + END_MARGIN) & (sc.t <= sc.t[-1] - END_MARGIN)
    lagged_mean = math.nan
    if est.method == "momentum":
        # The observer is a first-order lag of the generalised force: compare it also with
        # the truth through the same discrete lag, which leaves the noise part alone.
        a = math.exp(-est.gain / RATE)
        lagged = lfilter([1 - a], [1, -a], truth, axis=0)
        lagged_mean = float(np.mean(np.linalg.norm(f.F_Cn - lagged, axis=-1)[good]))
    e = err[good]
    return Metrics(
        float(e.mean()),
        float(np.sqrt(np.mean(e**2))),
        float(e.max()),
        float(err[steady].max()),
        int(good.sum()),
        lagged_mean,
    )


# =============================================================================================
# Tables


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _f(x: float, digits: int = 3) -> str:
    return "–" if math.isnan(x) else f"{x:.{digits}f}"


def table_estimators(p: Params, sc: Scenario, seed: int) -> str:
    """Table 1: every default estimator with all of the spec's noise."""
    kin = kinematics(p, read_sensors(sc.log, Sensors(), seed))
    rows = []
    for est in default_estimators():
        m = force_error(p, sc, kin, est)
        rows.append(
            [est.label, _f(m.mean), _f(m.rms), _f(m.max), _f(m.max_steady), _f(m.lagged_mean)]
        )
    header = [
        "estimator", "mean [N]", "RMS [N]", "max [N]",
        f"max, ≥ {END_MARGIN:g} s from the ends [N]", "mean vs lagged truth [N]",
    ]  # fmt: skip
    return _table(header, rows)


def table_sources(p: Params, sc: Scenario, seed: int) -> tuple[str, str]:
    """Tables 2 and 3: the force error and the drive estimate by noise source."""
    ests = default_estimators()
    rows, rows_tr = [], []
    for label, sensors in SOURCES:
        kin = kinematics(p, read_sensors(sc.log, sensors, seed))
        cells = [label]
        for est in ests:
            m = force_error(p, sc, kin, est)
            cells.append(f"{_f(m.mean)} / {_f(m.max_steady)}")
        rows.append(cells)
        good = kin.flags == 0
        dF = (kin.F_Tr - sc.log.F_Tr)[good]
        dP = np.linalg.norm(kin.P_Tr - sc.log.P_Tr, axis=-1)[good]
        nF = np.linalg.norm(dF, axis=-1)
        bias = dF.mean(axis=0)
        rows_tr.append(
            [
                label,
                _f(nF.mean()),
                _f(nF.max()),
                "(" + ", ".join(f"{b:+.3f}" for b in bias) + ")",
                _f(1e6 * dP.mean(), 1),
                _f(1e6 * dP.max(), 1),
            ]
        )
    header = ["noise source", *(e.label for e in ests)]
    header_tr = [
        "noise source", "F_Tr error mean [N]", "max [N]", "mean F_Tr error (bias) [N]",
        "P_Tr error mean [µm]", "max [µm]",
    ]  # fmt: skip
    return _table(header, rows), _table(header_tr, rows_tr)


def table_sweep(
    p: Params, sc: Scenario, seed: int, causal: bool, windows: Sequence[int], orders: Sequence[int]
) -> str:
    """Tables 4 and 5: inverse dynamics over differentiator windows and polyorders."""
    kins = [
        kinematics(p, read_sensors(sc.log, s, seed))
        for s in (Sensors.none(), replace(Sensors(), bow=False), Sensors())
    ]
    dt = 1.0 / RATE
    rows = []
    for order in orders:
        for w in windows:
            if not causal and w % 2 == 0:
                w += 1
            d = Differentiator(window=w, polyorder=order, causal=causal)
            est = Estimator("", "inverse-dynamics", d)
            m0, m1, m = (force_error(p, sc, k, est) for k in kins)
            rows.append(
                [
                    str(w), str(order), f"{d.noise_gain(1, dt):.1f}",
                    f"{d.noise_gain(2, dt):.0f}", _f(m0.mean, 4), _f(m0.max_steady, 4),
                    _f(m1.mean), _f(m.mean), _f(m.rms), _f(m.max_steady),
                ]
            )  # fmt: skip
    header = [
        "window", "polyorder", "q̇ noise gain [1/s]", "q̈ noise gain [1/s²]",
        "exact: mean [N]", "exact: max [N]", "no bow: mean [N]", "all: mean [N]",
        "all: RMS [N]", "all: max [N]",
    ]  # fmt: skip
    return _table(header, rows)


def table_observer(
    p: Params,
    sc: Scenario,
    seed: int,
    gains: Sequence[float],
    velocity: Sequence[Differentiator],
) -> str:
    """Table 6: the momentum observer over gains and velocity differentiators."""
    kin_exact = kinematics(p, read_sensors(sc.log, Sensors.none(), seed))
    kin = kinematics(p, read_sensors(sc.log, Sensors(), seed))
    rows = []
    for d in velocity:
        for K in gains:
            est = Estimator("", "momentum", d, K)
            m0 = force_error(p, sc, kin_exact, est)
            m = force_error(p, sc, kin, est)
            rows.append(
                [
                    f"{K:g}", f"{1e3 / K:.1f}", f"causal ({d.samples(1.0 / RATE)}, {d.polyorder})",
                    _f(m0.mean), _f(m.mean), _f(m.rms), _f(m.max_steady), _f(m.lagged_mean),
                ]
            )  # fmt: skip
    header = [
        "K [1/s]", "τ = 1/K [ms]", "velocity", "exact: mean (lag) [N]", "all: mean [N]",
        "all: RMS [N]", "all: max [N]", "all: mean vs lagged truth [N]",
    ]  # fmt: skip
    return _table(header, rows)


def report(p: Params, duration: float, seed: int, quick: bool, shake: float = TREMOR_MOTION) -> str:
    """All tables as one Markdown text."""
    sc = scenario(p, duration, np.random.default_rng(np.random.SeedSequence([seed, 0])), shake)
    r_cn = np.hypot(*(-p.c * sc.log.P_Tr[:, :2]).T)
    F_t = np.linalg.norm(sc.log.F_Cn_t, axis=-1)
    n = np.abs(np.stack([sc.log.n_SA, sc.log.n_SB]))
    lines = [
        f"Scenario: {duration:g} s at {RATE:g} Hz, seed {seed}; q = A (sin, cos)(2π "
        f"{F_CIRCLE:g} Hz t) with A = {circle_amplitude(p):.4f} rad: P_Cn on a circle of "
        f"{1e3 * r_cn.min():.1f}-{1e3 * r_cn.max():.1f} mm; |F_Cn| ≤ "
        f"{np.linalg.norm(sc.F_Cn, axis=-1).max():.1f} N, tangential part ≤ {F_t.max():.1f} N; "
        f"|n_SA|, |n_SB| ≤ {1e3 * n.max():.1f} mm; tremor: 2 × {TREMOR_AMPLITUDE:g} N per "
        f"axis at {TREMOR_BAND[0]:g}-{TREMOR_BAND[1]:g} Hz, shaking the handle by "
        f"{1e6 * shake:g} µm per sine.",
        "",
        "Errors are |F_Cn_est - F_Cn,t| (norm of the 3-vector difference to the true "
        "tangential force) over the rows flagged 0.",
        "",
        "**Table 1. Every estimator with all of the spec §6 noise.**",
        "",
        table_estimators(p, sc, seed),
        "",
    ]
    t2, t3 = table_sources(p, sc, seed)
    lines += [
        f"**Table 2. Force error by noise source: mean / max (≥ {END_MARGIN:g} s from the "
        "ends) [N].**",
        "",
        t2,
        "",
        "**Table 3. The drive estimate by noise source (no estimator downstream removes "
        "these errors).**",
        "",
        t3,
        "",
    ]
    if quick:
        off_w, causal_w, orders_off, orders_c = (21, 41, 81), (41, 81), (3,), (2, 3)
        gains, vel = (100.0, 300.0), (Differentiator(causal=True),)
    else:
        off_w, causal_w = (21, 41, 61, 81, 101, 151), (21, 41, 61, 81, 121, 161)
        orders_off, orders_c = (3, 5), (2, 3)
        gains = (30.0, 100.0, 300.0, 1000.0)
        vel = (
            Differentiator(causal=True),
            Differentiator(window=81, polyorder=2, causal=True),
            Differentiator(window=161, polyorder=2, causal=True),
        )
    lines += [
        "**Table 4. Inverse dynamics, offline (zero-phase) differentiator: window × polyorder; "
        f"errors on exact data, without the bow, with all the noise (max ≥ {END_MARGIN:g} s "
        "from the ends).**",
        "",
        table_sweep(p, sc, seed, False, off_w, orders_off),
        "",
        "**Table 5. Inverse dynamics, causal differentiator: window × polyorder (as table 4).**",
        "",
        table_sweep(p, sc, seed, True, causal_w, orders_c),
        "",
        "**Table 6. Momentum observer: gain × velocity differentiator; exact data and all the "
        f"noise (max ≥ {END_MARGIN:g} s from the ends).**",
        "",
        table_observer(p, sc, seed, gains, vel),
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the options, print the tables."""
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="example: python scripts/force_noise.py --seed 1 --quick",
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of tremor and sensors (0)")
    ap.add_argument("--duration", type=float, default=None, help="log length [s] (20, quick 5)")
    ap.add_argument("--quick", action="store_true", help="5 s of data and a small sweep")
    ap.add_argument(
        "--shake",
        type=float,
        default=TREMOR_MOTION * 1e6,
        help=f"tremor motion of the handle per sine [µm] ({TREMOR_MOTION * 1e6:g})",
    )
    args = ap.parse_args(argv)
    duration = args.duration or (5.0 if args.quick else DURATION)
    if not duration * RATE > 2 * END_MARGIN * RATE + 1:
        ap.error(f"--duration must exceed {2 * END_MARGIN:g} s")
    start = time.perf_counter()
    print(report(nominal(), duration, args.seed, args.quick, args.shake * 1e-6))
    print(f"\n({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
