"""Speed-up of ``uhp study`` from one Dask worker to two on this machine.

What is measured
----------------
:func:`uhp.experiments.study.run_study` (one task per truth seed running
:func:`uhp.experiments.study.run_seed`, each result written to ``DIR/seeds/`` as it completes)
over a fixed batch of seeds (``--seeds``, default 6, at the validation's 20 s per experiment),
with the nominal set (``uhp study --no-identify``: what ``uhp validate --no-identify
--truth-seed S`` runs, about a second per seed; ``--identify``: the study's default, the
protocol's identification first, tens of seconds per seed), on a local cluster
(:func:`uhp.experiments.study.open_client`) of one single-threaded worker process, then of two.  The
aggregation (summary, sensitivities, figures) is not timed: it runs once at the end of a study,
whatever the number of seeds per worker.

Both clusters are timed alike (``_timing.time_call``): one untimed warm-up call of exactly the
timed call (which makes every worker load Numba's compilation cache and run the whole batch
once), then the median of ``--repeats`` timed calls, each into a fresh directory.  The script
fails (exit 1, no ratio line) unless the two clusters' per-seed metrics and deviations are
equal bit for bit (the seeds fix everything).

The last line printed is ``ratio: X`` with ``X`` = time with one worker / time with two.
Target: >= 1.5 on this machine's two shared cores.

Run it (about 3 minutes)::

    python benchmarks/study.py
    python benchmarks/study.py --seeds 4 --duration 5      # quick
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # inherited by the workers: one thread each

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from _timing import time_call  # noqa: E402

from uhp.experiments import study  # noqa: E402


def timed_batch(workers: int, seeds: range, options: study.StudyOptions, repeats: int):
    """Time :func:`uhp.experiments.study.run_study` of ``seeds`` on ``workers`` local workers."""
    with study.open_client(workers=workers) as client, tempfile.TemporaryDirectory() as tmp:
        calls = iter(range(1 + repeats))

        def batch() -> pd.DataFrame:
            run = study.run_study(client, seeds, f"{tmp}/run{next(calls)}", options)
            if run.failures:
                raise RuntimeError(f"failed seeds: {run.failures}")
            return run.table

        return time_call(batch, repeats, warmup=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--seeds", type=int, default=6, help="seeds in the batch (default 6)")
    ap.add_argument("--duration", type=float, default=20.0, help="s per experiment")
    ap.add_argument("--repeats", type=int, default=1, help="timed calls per cluster")
    ap.add_argument(
        "--identify", action="store_true", help="the protocol per seed (the study's default)"
    )
    args = ap.parse_args(argv)
    seeds = range(args.seeds)
    options = study.StudyOptions(duration=args.duration, identify=args.identify)
    print(f"batch: seeds 0:{args.seeds}, {args.duration:g} s per experiment, 4 experiments, "
          f"estimators: {options.estimators}")  # fmt: skip
    t1 = timed_batch(1, seeds, options, args.repeats)
    t2 = timed_batch(2, seeds, options, args.repeats)
    a, b = t1.result, t2.result
    same = [c for c in a.columns if c not in ("wall_s", "worker")]
    for c in same:
        if not np.array_equal(a[c].to_numpy(), b[c].to_numpy(), equal_nan=True):
            print(f"FAIL: column {c} differs between one and two workers", file=sys.stderr)
            return 1
    for n, t in ((1, t1), (2, t2)):
        task = t.result["wall_s"].to_numpy()
        print(
            f"{n} worker{'s' if n > 1 else ''}: {t.describe()}; {args.seeds / t.median:.3f} "
            f"seeds/s; task wall time median {np.median(task):.2f} s (min {task.min():.2f}, "
            f"max {task.max():.2f})"
        )
    print(f"per-seed results identical with one and two workers ({len(same)} columns)")
    print(f"ratio: {t1.median / t2.median:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
