"""Real-time factor of the closed interaction-control loop beside the open-loop twin.

What is measured
----------------
The closed loop of ``uhp control``'s ``guidance`` exercise: the truth robot of seed 0 (spec §6
tolerances, its joint damping), the spec §6 sensors sampled in the loop, the passive user of
CONTROL.md §4, and the impedance controller (``K_v = 300 N/m``, ``B_v = 10 N·s/m``, the PI force
loop, SEA force control and the whole safety layer) on ``virtual`` feedback -- the online
estimator stepped on every period's readings -- compiled
(``uhp.control.compiled.compiled_impedance``, the twin's jitclass protocol; it gives the
Python controller's torques to rounding, ``tests/test_control.py``), 3 s pre-roll plus 20 s by
default (23 000 periods of 1 ms, RK4 with 2 substeps).  The figure is the real-time factor,
simulated seconds per wall-clock second.  The Python controller
(``uhp.control.InteractionController``) through the hook is timed too, on a shorter stretch.

The baseline, timed in the same run, is the open-loop twin on the same robot, user, sensors and
duration with the drums free (``controller=None``): what the loop costs without a controller.

Both sides are timed alike (``_timing.time_call``): one untimed warm-up call (for the compiled
controller it compiles the jitclass's loop, which Numba does not cache: 1-2 s, once per
process), then the median of ``--repeats`` timed calls.  Each timed call builds a fresh
controller (its construction is a few microseconds of the call).  One thread.

The last line printed is ``ratio: X`` with ``X`` = the closed loop's real-time factor (the
target: >= 100).  The open loop's factor is printed above it.

    python benchmarks/control.py
    python benchmarks/control.py --duration 5 --repeats 3   # quick
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
             "NUMEXPR_NUM_THREADS"):  # fmt: skip
    os.environ[_var] = "1"

import argparse  # noqa: E402

import numpy as np  # noqa: E402
from _timing import time_call  # noqa: E402

from uhp.control import Impedance, InteractionController  # noqa: E402
from uhp.control.compiled import compiled_impedance  # noqa: E402
from uhp.experiments import exercises as ex  # noqa: E402
from uhp.model.params import nominal  # noqa: E402
from uhp.model.sensors import SPEC_SENSORS  # noqa: E402
from uhp.twin.scenarios import PREROLL  # noqa: E402
from uhp.twin.sensors import loop_sensors  # noqa: E402
from uhp.twin.simulator import simulate, stage_signals  # noqa: E402
from uhp.twin.truth import truth_params  # noqa: E402
from uhp.twin.users import passive_user  # noqa: E402

TARGET_RTF = 100.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="logged seconds (default 20)")
    ap.add_argument("--python-duration", type=float, default=2.0,
                    help="seconds for the Python controller (default 2)")  # fmt: skip
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    p = nominal()
    robot = truth_params(p, 0)
    user = passive_user(robot.params)

    def setup(duration: float):
        n, t0 = round((PREROLL + duration) / ex.DT), -PREROLL
        S = loop_sensors(SPEC_SENSORS, np.random.default_rng(0), n, round(PREROLL / ex.DT), robot)
        U = stage_signals(user.signals, n, t0=t0)
        return n, t0, S, U, ex.path_reference(p, n, t0)

    def run(n, t0, S, U, controller):
        return simulate(robot.params, np.zeros(8), n, controller=controller, user=user.arm,
                        user_signals=U, sensors=S, t0=t0,
                        joint_damping=robot.joint_damping)  # fmt: skip

    n, t0, S, U, ref = setup(a.duration)
    sim_s = n * ex.DT
    open_t = time_call(lambda: run(n, t0, S, U, None), a.repeats)
    closed_t = time_call(lambda: run(n, t0, S, U, compiled_impedance(p, Impedance(ref))), a.repeats)
    res = closed_t.result
    P = np.stack([res.true(f"P_Cn_{c}") for c in "xyz"], 1)
    k = res.t >= 0
    err = 1e3 * np.mean(np.linalg.norm((ref.P - P)[k], axis=1))
    n2, t02, S2, U2, ref2 = setup(a.python_duration)
    py_t = time_call(lambda: run(n2, t02, S2, U2, InteractionController(p, Impedance(ref2))),
                     max(1, a.repeats // 2))  # fmt: skip
    rtf_open, rtf_closed = sim_s / open_t.median, sim_s / closed_t.median
    rtf_py = n2 * ex.DT / py_t.median
    print(f"simulated: {sim_s:.1f} s per run ({n} periods), guidance of the passive user")
    print(f"open-loop twin (free drums):      {open_t.describe()}: {rtf_open:.0f}x real time")
    print(f"closed loop, compiled controller: {closed_t.describe()}: {rtf_closed:.0f}x real time"
          f" (target {TARGET_RTF:.0f}x; position error mean {err:.1f} mm)")  # fmt: skip
    print(f"closed loop, Python controller:   {py_t.describe()} for {n2 * ex.DT:.1f} s: "
          f"{rtf_py:.1f}x real time")  # fmt: skip
    print(f"closed loop / open loop: {rtf_closed / rtf_open:.2f}")
    print(f"ratio: {rtf_closed:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
