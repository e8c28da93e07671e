"""Latency of the online estimator: one ``step`` from Python, and the C library's step in C.

What is measured
----------------
The input is a twin log of the paper's whole-arm experiment (truth robot 0, spec §6 sensors,
1 kHz, ``--seconds`` long): realistic motion, every sample valid after the filters settle.

* ``python_step_us``: ``uhp.estimators.online.OnlineEstimator(p).step(t, q_m1, q_m2, n_SA, n_SB)``
called
  once per sample from a Python loop (the inputs as Python floats, as a loop receives them),
  with the momentum observer: the whole chain, the tracking filter and the force estimate.
* The baseline, in the same run and timed alike: the batch API called with one sample,
  ``uhp.estimators.estimate.estimate_kinematics(p, q_m, n_SA, n_SB)`` on 1-sample arrays, the
  fastest straightforward use of it in a loop.  It computes the kinematic chain only: the batch
  force estimators need a window of samples and cannot run on one.
* ``c_step_us``: the generated C library (``uhp export-c``, compiled here with
  ``uhp.export.clib.CFLAGS``) driven by a small C program that reads the same log: the median over
  ``--repeats`` runs of the whole log of the time per sample (``clock_gettime`` around the
  loop), then every step timed on its own for the 99.9th percentile and the maximum (these
  include the clock's own cost, about 20 ns).

Both Python sides: one untimed warm-up pass of the same loop (Numba loads or compiles), then the
median of ``--repeats`` timed passes (``_timing.time_call``).  The C side warms up with one
pass too.  Last line: ``ratio: X``, the batch call's time per sample over the step's.

    python benchmarks/online.py                 # 20 s of log, about a minute
    python benchmarks/online.py --seconds 5     # quick
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import _timing
import numpy as np

from uhp.estimators.estimate import estimate_kinematics
from uhp.estimators.online import OnlineEstimator, online_config
from uhp.export import clib
from uhp.export.cestimator import c_sources_for
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.truth import truth_params

_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "uhp_estimator.h"

static double now(void) {
    struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y);
}
int main(int argc, char **argv) {
    if (argc != 4) return 1;
    FILE *f = fopen(argv[1], "rb"); long n = atol(argv[2]); int reps = atoi(argv[3]);
    double *in = malloc(sizeof(double) * 5 * n), *lat = malloc(sizeof(double) * n);
    double *block = malloc(sizeof(double) * reps), out[UHP_N_OUT], sink = 0.0;
    uhp_state s; long k; int r;
    if (fread(in, sizeof(double), 5 * n, f) != (size_t)(5 * n)) return 2;
    for (r = -1; r < reps; r++) {  /* r = -1: the warm-up pass */
        double t0;
        uhp_reset(&s);
        t0 = now();
        for (k = 0; k < n; k++) {
            double *x = in + 5 * k;
            uhp_step(&s, x[0], x[1], x[2], x[3], x[4], out);
            sink += out[UHP_OUT_F_CN_EST_X];
        }
        if (r >= 0) block[r] = (now() - t0) / (double)n;
    }
    uhp_reset(&s);
    for (k = 0; k < n; k++) {
        double *x = in + 5 * k, t0 = now();
        uhp_step(&s, x[0], x[1], x[2], x[3], x[4], out);
        lat[k] = now() - t0;
        sink += out[UHP_OUT_F_CN_EST_X];
    }
    qsort(block, reps, sizeof(double), cmp);
    qsort(lat, n, sizeof(double), cmp);
    printf("%.9g %.9g %.9g %.9g %g\n", block[reps / 2], lat[n / 2], lat[(long)(0.999 * n)],
           lat[n - 1], sink);
    return 0;
}
"""


def _c_latency(p, cols: list[np.ndarray], repeats: int, work: Path) -> tuple[float, ...]:
    """(median per sample over blocks, median, 99.9th percentile, max of single steps) [s]."""
    src = c_sources_for(p, online_config(), "benchmark: built-in nominal")
    (work / "uhp_estimator.h").write_text(src.header)
    (work / "uhp_estimator.c").write_text(src.source)
    (work / "bench.c").write_text(_HARNESS)
    exe = work / "bench"
    cc = clib.find_compiler()
    files = [str(work / "bench.c"), str(work / "uhp_estimator.c")]
    subprocess.run(
        [cc, *[f for f in clib.CFLAGS if f not in ("-pedantic", "-Werror")],
         "-D_POSIX_C_SOURCE=199309L", f"-I{work}", "-o", str(exe), *files, "-lm"],
        check=True,
    )  # fmt: skip
    data = np.ascontiguousarray(np.stack(cols, axis=1))
    data.tofile(work / "in.bin")
    res = subprocess.run(
        [str(exe), str(work / "in.bin"), str(len(cols[0])), str(repeats)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    return tuple(float(v) for v in res.stdout.split()[:4])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="log length [s] (1 kHz)")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    p = nominal()
    log = simulate_log("whole", truth_params(p, 0), SPEC_SENSORS, duration=args.seconds)
    cols = [log[c].to_numpy() for c in ("t", "q_m1", "q_m2", "n_SA", "n_SB")]
    rows = list(zip(*(c.tolist() for c in cols), strict=True))  # Python floats
    n = len(rows)
    est = OnlineEstimator(p)
    step = est.step

    def online_loop():
        est.reset()
        for r in rows:
            step(*r)

    def batch_loop():
        for _, q1, q2, a, b in rows:
            estimate_kinematics(p, np.array([q1, q2]), np.array(a), np.array(b))

    t_on = _timing.time_call(online_loop, args.repeats)
    t_ba = _timing.time_call(batch_loop, args.repeats)
    est.reset()
    flags = np.array([step(*r)[-1] for r in rows])
    print(f"samples: {n} (whole experiment, 1 kHz); flagged after the filters' settling: "
          f"{int(np.count_nonzero(flags[200:]))}")  # fmt: skip
    print(f"online step (Python, momentum observer): {t_on.describe()} per pass")
    print(f"batch estimate_kinematics, one sample a call: {t_ba.describe()} per pass")
    if shutil.which("cc") or shutil.which("gcc"):
        with tempfile.TemporaryDirectory() as tmp:
            blk, med, p999, worst = _c_latency(p, cols, args.repeats, Path(tmp))
        print(f"C step: {blk * 1e6:.3f} us per sample over the log (median of {args.repeats}); "
              f"single steps: median {med * 1e6:.3f} us, 99.9% {p999 * 1e6:.3f} us, "
              f"max {worst * 1e6:.3f} us")  # fmt: skip
        print(f"c_step_us: {blk * 1e6:.3f}")
    else:
        print("c_step_us: not measured (no C compiler)")
    py = t_on.median / n
    print(f"python_step_us: {py * 1e6:.3f}")
    print(f"batch_one_sample_us: {t_ba.median / n * 1e6:.3f}")
    print(f"ratio: {t_ba.median / t_on.median:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
