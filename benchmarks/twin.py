"""Real-time factor of the twin's simulator against ``scipy.integrate.solve_ivp`` (RK45).

What is measured
----------------
``uhp.twin.simulator.simulate`` on the ``whole`` experiment of spec §7 (``uhp.twin.scenarios
.scenario("whole", p)``: drums on the 5 s sinusoids ``q_m = 3.5 (sin, cos)(2πt/5)`` rad under the
drive's 1 kHz PD loop, the user's arm -- 1.5 kg, 400 N/m, 20 N·s/m -- holding the origin, with
tremor evaluated at every RK4 stage), called as ``uhp.twin.logs.run_scenario`` calls it once it
has solved for the static equilibrium (untimed, as before): the truth robot of seed 0 (spec §6
tolerances and its 0.02 N·m·s/rad joint damping), the spec §6 sensors sampled in the loop, 3 s
pre-roll plus 20 s by default (23 000 control periods of 1 ms, RK4 with the simulator's default
2 substeps of 0.5 ms).  The figure is the real-time factor, simulated seconds per wall-clock
second.  The user's signals at the stage times are the scenario's, precomputed once per
scenario (``Scenario.stage_signals``, as its arrays at the control rate always were, outside
the timed call); the script times that evaluation too and prints it.  Two more runs of the
same scenario replace the drive's PD by a trivial controller through the hook: an encoder PD as
a plain Python object, and the same as a compiled Numba jitclass (targets 50x and 300x).  The
time of ``simulate_log`` (the static equilibrium, the simulation and the log table) is printed
too.

The baseline, timed in the same run, is the same model integrated by SciPy: the compiled
right-hand side ``uhp.twin.physics.rhs`` (so the equations are identical) behind a thin
Python wrapper that evaluates the user's signals at the integrator's own times with ``math``
(``whole_signals_scalar``, checked against ``Scenario.user_signals`` to 1e-12: evaluating the
NumPy function on one-element arrays would make the baseline five times slower), and the same
1 kHz PD control with zero-order hold, computed from
the state at the start of each 1 ms period as the drive's loop does (gains, reference,
saturation); each
period is then integrated by its own ``solve_ivp(method="RK45", rtol=1e-8, atol=1e-10)`` call
and the state is carried to the next period.  ``atol`` = 1e-10 (rad, rad/s) is four orders
below the agreement bound, so it only matters where a component crosses zero; elsewhere
``rtol`` governs.  The baseline is slower, so it runs over a stretch of the scenario (by
default 10 s from ``t = 0``, the end of the pre-roll, where every input is at full amplitude,
under 2 s of wall time a call), starting from uhp's state there; its real-time factor is per
simulated second like uhp's.

Both sides are timed alike (``_timing.time_call``): one untimed warm-up call of the timed call
(for uhp it compiles or loads Numba's cache; for the baseline it pays SciPy's first-call
costs), then the median of ``--repeats`` timed calls.

Over that stretch the script compares the two trajectories, state by state at every control
period, and fails (exit 1, no ratio line) if the largest difference exceeds 5e-6 (rad, rad/s):
RK4 at its default 0.5 ms changes by 5e-7 rad/s in the drum rates when its step is halved
(``tests/test_twin_simulator.py``), so its own error is ~5e-7, and RK45 at rtol 1e-8 on states of
at most ~5 rad, rad/s should agree with it well inside that bound (measured: 7e-7 rad/s).

Everything runs on one thread: ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``,
``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` and ``NUMEXPR_NUM_THREADS`` are set to 1 below,
before NumPy, SciPy and Numba are imported.

The last line printed is ``ratio: X`` with ``X`` = uhp real-time factor / baseline real-time
factor.  Targets: the experiment >= 400x real time, a trivial Python controller
through the hook >= 50x, a trivial compiled one >= 300x.

Run it (about 20 s)::

    python benchmarks/twin.py
    python benchmarks/twin.py --duration 5 --baseline-duration 0.5 --repeats 3  # quick
"""

from __future__ import annotations

import os

for _var in (
    "NUMBA_NUM_THREADS",
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _timing import time_call  # noqa: E402
from numba import float64  # noqa: E402
from numba.experimental import jitclass  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from uhp.model.constants import model  # noqa: E402
from uhp.model.params import Params, nominal  # noqa: E402
from uhp.model.sensors import SPEC_SENSORS  # noqa: E402
from uhp.twin.logs import simulate_log, static_equilibrium  # noqa: E402
from uhp.twin.physics import N_SPRING, TwinConstants, rhs  # noqa: E402
from uhp.twin.scenarios import (  # noqa: E402
    PREROLL,
    TREMOR_AMPLITUDE,
    Scenario,
    scenario,
    tremor_parameters,
)
from uhp.twin.sensors import LoopSensors, loop_sensors  # noqa: E402
from uhp.twin.simulator import TAU_PEAK, SimResult, simulate, stage_signals  # noqa: E402
from uhp.twin.truth import TruthRobot, truth_params  # noqa: E402

TARGET_RTF = 400.0  # simulated s per wall s, one core: the experiments
TARGET_RTF_PYTHON = 50.0  # a trivial Python controller through the hook
TARGET_RTF_COMPILED = 300.0  # a trivial compiled controller
RTOL = 1e-8
ATOL = 1e-10  # rad, rad/s
TOL_STATE = 5e-6  # rad, rad/s: 10 x uhp's own step error (docstring)
SEED = 0  # the truth robot the experiments simulate by default


# ---------------------------------------------------------------------------------------------
# uhp


def run_uhp(
    p: Params, sc: Scenario, joint_damping: float, x0: np.ndarray, S: LoopSensors
) -> SimResult:
    """``simulate`` on scenario ``sc`` from ``x0``, called as ``run_scenario`` calls it (which
    first solves for the static equilibrium ``x0``, untimed here as before)."""
    return simulate(
        p, x0, len(sc.t), dt=float(sc.t[1] - sc.t[0]), position_loop=sc.position_loop,
        q_m_ref=sc.q_m_ref, q_m_dot_ref=sc.q_m_dot_ref, user=sc.user,
        user_signals=sc.stage_signals(), joint_damping=joint_damping, sensors=S,
        t0=float(sc.t[0]),
    )  # fmt: skip


class EncoderPD:
    """A trivial controller through the hook: PD on the encoder angles towards 0."""

    def reset(self, p: Params) -> None:
        self.q = None

    def step(self, t: float, r: dict) -> tuple[float, float]:
        q1, q2 = r["q_m1"], r["q_m2"]
        d1, d2 = (0.0, 0.0) if self.q is None else (q1 - self.q[0], q2 - self.q[1])
        self.q = (q1, q2)
        return -50.0 * q1 - 500.0 * d1, -50.0 * q2 - 500.0 * d2


@jitclass([("q1", float64), ("q2", float64)])
class CompiledEncoderPD:
    """The same controller, compiled (stepped inside the simulator's loop)."""

    def __init__(self):
        self.q1 = self.q2 = np.nan

    def reset(self, m):
        self.q1 = self.q2 = np.nan

    def step(self, t, r):
        d1 = 0.0 if np.isnan(self.q1) else r[1] - self.q1
        d2 = 0.0 if np.isnan(self.q2) else r[2] - self.q2
        self.q1, self.q2 = r[1], r[2]
        return -50.0 * r[1] - 500.0 * d1, -50.0 * r[2] - 500.0 * d2


def _sensors(truth: TruthRobot, n: int, n_preroll: int) -> LoopSensors:
    """The spec §6 sensors of ``simulate_log("whole", truth)`` (its noise streams)."""
    rng = np.random.default_rng([0, 3])
    return loop_sensors(SPEC_SENSORS, rng, n, n_preroll, truth)


def run_hooked(p: Params, sc: Scenario, jd: float, x0: np.ndarray, S: LoopSensors, ctrl):
    """The scenario's user and sensors, the drums driven by ``ctrl`` through the hook."""
    return simulate(
        p, x0, len(sc.t), dt=float(sc.t[1] - sc.t[0]), controller=ctrl, user=sc.user,
        user_signals=sc.stage_signals(), joint_damping=jd, sensors=S, t0=float(sc.t[0]),
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# baseline: the same right-hand side, one solve_ivp (RK45) call per control period


def whole_signals_scalar(p: Params, seed: int = 0):
    """The ``whole`` scenario's user signals at one time, with ``math`` (the straightforward fast
    way for a per-call integrator): ``P_ref`` the rest point, ``V_ref`` 0, ``F_ext`` the ramped
    tremor of ``tremor_parameters(default_rng(seed))`` (``scenario``'s draw).  ``main`` checks
    it against ``Scenario.user_signals``."""
    f, ph = tremor_parameters(np.random.default_rng(seed))
    w = [[2 * math.pi * float(f[a, i]) for i in range(2)] for a in range(3)]
    phs = [[float(ph[a, i]) for i in range(2)] for a in range(3)]
    rest = (0.0, 0.0, p.pantograph.l3 + p.L_C)

    def signals(t: float) -> np.ndarray:
        s = min(max((t + PREROLL) / PREROLL, 0.0), 1.0)
        r = s * s * (3 - 2 * s) * TREMOR_AMPLITUDE
        F = [r * (math.sin(w[a][0] * t + phs[a][0]) + math.sin(w[a][1] * t + phs[a][1]))
             for a in range(3)]  # fmt: skip
        return np.array([*rest, 0.0, 0.0, 0.0, *F])

    return signals


def _rhs_with_constants(m, tw):
    """``rhs`` with the model and the twin's constants compiled in as constants, so that a call
    from Python does not unbox them each time (10 µs a call otherwise)."""

    @numba.njit
    def rhs_fixed(y, t1, t2, u, sp, out):
        rhs(y, t1, t2, u, m, tw, sp, out)

    return rhs_fixed


def run_baseline(
    p: Params, sc: Scenario, joint_damping: float, x0: np.ndarray, k0: int, n: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """Periods ``k0 .. k0 + n - 1`` of ``sc`` from state ``x0``.

    Returns the state at the start of each period and after the last one (n + 1, 8), the PD
    torques (n, 2) and the total number of right-hand-side evaluations.
    """
    dt = float(sc.t[1] - sc.t[0])
    m = model(p)
    u = sc.user
    tw = TwinConstants(u.mass, u.stiffness, u.damping, joint_damping, sc.pantograph_locked,
                       p.workspace.r_Cn, 5.0e4, 300.0)  # fmt: skip
    pl, signals = sc.position_loop, whole_signals_scalar(p)
    rhs_fixed = _rhs_with_constants(m, tw)
    X = np.empty((n + 1, 8))
    TAU = np.empty((n, 2))
    x = np.array(x0, dtype=float)
    sp = np.empty(N_SPRING)
    nfev = 0
    for i in range(n):
        k = k0 + i
        X[i] = x
        # the drive's PD from the state at the start of the period, held over it
        t1 = pl.Kp * (sc.q_m_ref[k, 0] - x[4]) + pl.Kd * (sc.q_m_dot_ref[k, 0] - x[6])
        t2 = pl.Kp * (sc.q_m_ref[k, 1] - x[5]) + pl.Kd * (sc.q_m_dot_ref[k, 1] - x[7])
        t1 = min(max(t1, -TAU_PEAK), TAU_PEAK)
        t2 = min(max(t2, -TAU_PEAK), TAU_PEAK)
        TAU[i] = t1, t2

        def f(t, y, t1=t1, t2=t2):
            out = np.empty(8)
            rhs_fixed(y, t1, t2, signals(t), sp, out)
            return out

        t_k = float(sc.t[k])
        sol = solve_ivp(f, (t_k, t_k + dt), x, method="RK45", rtol=RTOL, atol=ATOL)
        if not sol.success:
            raise RuntimeError(f"baseline solve_ivp failed in period {k}: {sol.message}")
        nfev += sol.nfev
        x = sol.y[:, -1].copy()
    X[n] = x
    return X, TAU, nfev


# ---------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--duration",
        type=float,
        default=20.0,
        help="logged scenario [s] (default 20, + 3 pre-roll)",
    )
    ap.add_argument(
        "--baseline-duration",
        type=float,
        default=10.0,
        help="baseline stretch from t = 0 [s] (default 10, under 2 s of wall time a call)",
    )
    ap.add_argument(
        "--repeats", type=int, default=7, help="timed repeats, uhp and baseline (default 7)"
    )
    args = ap.parse_args(argv)
    if not (0.0 < args.baseline_duration <= args.duration) or args.repeats < 1:
        ap.error("need 0 < baseline-duration <= duration and repeats >= 1")

    truth = truth_params(nominal(), SEED)
    p, jd = truth.params, truth.joint_damping
    sc = scenario("whole", p, duration=args.duration)
    N = len(sc.t)
    dt = float(sc.t[1] - sc.t[0])
    T_sim = N * dt
    x0 = np.zeros(8)
    x0[:2] = static_equilibrium(p, sc.user)
    print(
        f"scenario: whole, truth robot seed {SEED} (joint damping {jd} N m s/rad), "
        f"{PREROLL:g} s pre-roll + {args.duration:g} s = {N} control periods of {dt * 1e3:g} ms"
    )
    print("threads: 1 (NUMBA/OMP/OPENBLAS/MKL/NUMEXPR_NUM_THREADS=1)")

    S = _sensors(truth, N, int(np.count_nonzero(sc.t < -1e-12)))
    # the user's signals at every stage time belong to the scenario (as its arrays at t do):
    # precomputed once, before the timed calls, and timed here for information
    tsig = time_call(lambda: stage_signals(sc.user_signals, N, dt=dt, t0=float(sc.t[0])), 1)
    sc.stage_signals()
    print(
        f"the scenario's user signals at the {2 * 2 * N + 1} half-step times (once per "
        f"scenario, untimed below): {tsig.median * 1e3:.1f} ms"
    )
    tu = time_call(lambda: run_uhp(p, sc, jd, x0, S), args.repeats)
    res = tu.result
    X_uhp = res.x
    rtf_uhp = T_sim / tu.median
    print(
        f"uhp simulate, {T_sim:g} simulated s: {tu.describe()} -> "
        f"{rtf_uhp:.0f}x real time ({tu.median / N * 1e6:.2f} us per control period)"
    )
    ts = time_call(lambda: simulate_log("whole", truth, SPEC_SENSORS), args.repeats)
    print(
        f"uhp simulate_log (simulate + log table): median {ts.median * 1e3:.1f} ms -> "
        f"{T_sim / ts.median:.0f}x real time (for information)"
    )
    rtf_hook = {}
    for label, make in (("Python", EncoderPD), ("compiled", CompiledEncoderPD)):
        th = time_call(lambda make=make: run_hooked(p, sc, jd, x0, S, make()), args.repeats)
        rtf_hook[label] = T_sim / th.median
        print(
            f"uhp simulate, trivial {label} controller through the hook: {th.describe()} -> "
            f"{rtf_hook[label]:.0f}x real time ({th.median / N * 1e6:.2f} us per period)"
        )

    # Baseline over a stretch from t = 0, from uhp's state there; its scalar user signals must
    # be the scenario's
    fast, ts_check = whole_signals_scalar(p), np.linspace(-PREROLL, args.duration, 97)
    ref = np.concatenate(sc.user_signals(ts_check), axis=1)
    dev = float(np.max(np.abs(np.array([fast(t) for t in ts_check]) - ref)))
    if not dev <= 1e-12:
        print(f"FAIL: the baseline's user signals differ from the scenario's by {dev:.3e}")
        return 1
    k0 = int(np.argmin(np.abs(sc.t)))
    n = min(round(args.baseline_duration / dt), N - k0)
    tb = time_call(lambda: run_baseline(p, sc, jd, X_uhp[k0], k0, n), args.repeats)
    X_b, TAU_b, nfev = tb.result
    rtf_base = n * dt / tb.median
    print(
        f"baseline solve_ivp RK45 (rtol {RTOL:g}, atol {ATOL:g}), {n * dt:g} simulated s from "
        f"t = {sc.t[k0]:g} s: {tb.describe()} -> {rtf_base:.1f}x real time "
        f"({tb.median / n * 1e6:.0f} us per control period, {nfev / n:.1f} evaluations per "
        "period)"
    )

    # Agreement: states at the start of every period of the stretch (and after the last one
    # when uhp has logged it), and the PD torques they give.
    m = n + 1 if k0 + n < N else n
    dX = np.abs(X_b[:m] - X_uhp[k0 : k0 + m])
    err = float(dX.max())
    parts = {
        "alpha, phi1 [rad]": dX[:, 0:2].max(),
        "alpha', phi1' [rad/s]": dX[:, 2:4].max(),
        "q_m1, q_m2 [rad]": dX[:, 4:6].max(),
        "q_m1', q_m2' [rad/s]": dX[:, 6:8].max(),
    }
    print(f"agreement uhp vs baseline over the stretch ({m} states, max abs difference):")
    for name, v in parts.items():
        print(f"  {name:>22}: {v:.3e}")
    print(f"  {'all states':>22}: {err:.3e} (bound {TOL_STATE:g})")
    d_tau = float(np.abs(TAU_b - res.tau_m[k0 : k0 + n]).max())
    print(f"  {'PD torques [N m]':>22}: {d_tau:.3e}")
    if not err <= TOL_STATE:  # `not <=` so that NaN fails too
        print(f"FAIL: max state difference {err:.3e} > {TOL_STATE:g} (rad, rad/s)", file=sys.stderr)
        return 1

    ratio = rtf_uhp / rtf_base
    for what, rtf, target in (
        ("the experiment", rtf_uhp, TARGET_RTF),
        ("a trivial Python controller", rtf_hook["Python"], TARGET_RTF_PYTHON),
        ("a trivial compiled controller", rtf_hook["compiled"], TARGET_RTF_COMPILED),
    ):
        ok = "met" if rtf >= target else "NOT met"
        print(f"target >= {target:.0f}x real time for {what} on one core: {ok} ({rtf:.0f}x)")
    print(f"ratio: {ratio:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
