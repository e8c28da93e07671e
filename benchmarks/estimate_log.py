"""End-to-end ``uhp estimate`` on a long Parquet log: rows/s, peak memory, and the I/O floor.

Makes a log of ``--rows`` samples at 1 kHz (default 10 M, 2.8 h) in a temporary directory:
the shipped example's motion (spec §7 kinematics drive, 100 Hz) interpolated to 1 kHz and
repeated, written with pyarrow in row groups.  Then, each in a child process:

* ``uhp estimate LOG -o OUT.parquet`` (the default inverse-dynamics contact force), timed
  wall-clock, its peak RSS from ``os.wait4``;
* the I/O floor: reading the same input with pyarrow by record batches of the same size (row
  group by row group, as uhp reads) and
  writing the same columns as uhp's output (the input's and 28 float64 columns of estimates)
  with ``pyarrow.parquet.ParquetWriter`` and uhp's writer options
  (:data:`uhp.logs.stream.PARQUET_OPTIONS`).

Prints the rows/s, the peak RSS of both, and, last, ``ratio: X``: uhp's time over the floor's.
Targets: >= 0.5 M rows/s, ratio <= 3, peak < 1 GiB.  The files are deleted after.

    python benchmarks/estimate_log.py               # 10 M rows, a few minutes
    python benchmarks/estimate_log.py --rows 1000000
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
sys.path.insert(0, str(SRC))

from uhp.logs import files as uhp_io  # noqa: E402
from uhp.logs.stream import CHUNK_ROWS, PARQUET_OPTIONS  # noqa: E402

FLOOR = """
import sys
import numpy as np, pyarrow as pa, pyarrow.parquet as pq
src, out, rows, n_est = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
opts = eval(sys.argv[5])
f = pq.ParquetFile(src)
writer = None
batches = (b for g in range(f.num_row_groups) for b in f.iter_batches(rows, row_groups=[g]))
for batch in batches:  # by row group, as uhp reads
    cols = [batch.column(i) for i in range(batch.num_columns)]
    names = list(batch.schema.names)
    floats = [c for c in cols if pa.types.is_floating(c.type)]
    for k in range(n_est):
        cols.append(floats[k % len(floats)])
        names.append(f"est_{k}")
    table = pa.Table.from_arrays(cols, names=names)
    if writer is None:
        writer = pq.ParquetWriter(out, table.schema, **opts)
    writer.write_table(table)
writer.close()
"""


def make_log(path: Path, rows: int) -> None:
    """The example's motion at 1 kHz, repeated to ``rows`` samples, in row groups."""
    with uhp_io.example_log() as p:
        ex = uhp_io.read_log(p)
    ex = ex[ex["note"] == "synthetic"]
    t_src = ex["t"].to_numpy()
    period = t_src[-1]
    cols = ("q_m1", "q_m2", "n_SA", "n_SB")
    writer = None
    for a in range(0, rows, 1_000_000):
        n = min(1_000_000, rows - a)
        t = (a + np.arange(n)) * 1e-3
        phase = np.mod(t, period)
        data = {"t": t}
        for c in cols:
            data[c] = np.interp(phase, t_src, ex[c].to_numpy())
        table = pa.table(data)
        if writer is None:
            writer = pq.ParquetWriter(path, table.schema, **PARQUET_OPTIONS)
        writer.write_table(table, row_group_size=CHUNK_ROWS)
    writer.close()


def run_child(argv: list[str]) -> tuple[float, float, int, float]:
    """Wall time [s], peak RSS [bytes], exit status and CPU time (user + system) [s] of a
    child process."""
    env = dict(os.environ, PYTHONPATH=str(SRC))
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode() if proc.stderr else ""
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        print(err, file=sys.stderr)
    return wall, usage.ru_maxrss * 1024.0, proc.returncode, usage.ru_utime + usage.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=10_000_000)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="uhp-bench-"))
    try:
        src, out, floor_out = tmp / "log.parquet", tmp / "est.parquet", tmp / "floor.parquet"
        make_log(src, args.rows)
        size = src.stat().st_size / 2**20
        print(f"log: {args.rows} rows at 1 kHz ({args.rows / 3.6e6:.2f} h), {size:.0f} MiB")
        load = os.getloadavg()[0]
        # Warm-up: Numba's cache and the OS file cache, on a short run.
        run_child([sys.executable, "-m", "uhp", "estimate", "--example", "-o", str(out)])
        # (the I/O floor's CPU time exceeds its wall time: pyarrow reads and encodes on threads)
        wall, rss, code, cpu = run_child(
            [sys.executable, "-m", "uhp", "estimate", str(src), "-o", str(out)]
        )
        if code != 0:
            print("uhp estimate failed", file=sys.stderr)
            return 1
        rows_out = pq.ParquetFile(out).metadata.num_rows
        if rows_out != args.rows:
            print(f"uhp wrote {rows_out} rows of {args.rows}", file=sys.stderr)
            return 1
        n_est = len(uhp_io.ESTIMATE_COLUMNS)
        floor, floor_rss, code, floor_cpu = run_child(
            [sys.executable, "-c", FLOOR, str(src), str(floor_out), str(CHUNK_ROWS), str(n_est),
             repr(PARQUET_OPTIONS)]
        )  # fmt: skip
        if code != 0:
            return 1
        print(
            f"uhp estimate: {wall:.2f} s, {args.rows / wall / 1e6:.3f} M rows/s, "
            f"peak RSS {rss / 2**20:.0f} MiB, CPU {cpu:.2f} s"
        )
        print(
            f"I/O floor (pyarrow read + write of the same columns, {PARQUET_OPTIONS}): "
            f"{floor:.2f} s, {args.rows / floor / 1e6:.3f} M rows/s, peak RSS "
            f"{floor_rss / 2**20:.0f} MiB, CPU {floor_cpu:.2f} s"
        )
        print(
            f"load average before the runs: {load:.2f} on {os.cpu_count()} cores (shared machine)"
        )
        print("targets: >= 0.5 M rows/s, ratio <= 3, peak < 1024 MiB")
        print(f"ratio: {wall / floor:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
