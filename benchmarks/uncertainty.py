"""Cost of ``uhp estimate --uncertainty``: the estimates with and without the uncertainty columns.

A twin log of the whole-system experiment (spec §7, spec §6 sensors, truth seed 0) of
``--seconds`` at 1 kHz; :func:`uhp.logs.files.estimate_frame` with the default offline inverse
dynamics, timed without the uncertainty (the baseline) and with it (the spec §6 tolerance
covariance, 42 parameters, computed once outside the timing as ``uhp estimate`` does), both by
:func:`_timing.time_call`.  Prints µs per sample of each and, last, ``ratio: X``: the time with
the uncertainty over the time without (the cost factor of the option).

    python benchmarks/uncertainty.py                 # 20 s of log, about a minute
    python benchmarks/uncertainty.py --seconds 60 --repeats 3
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from _timing import time_call

from uhp.estimators.uncertainty import tolerance_covariance
from uhp.logs import files as uhp_io
from uhp.model.params import nominal
from uhp.model.sensors import SPEC_SENSORS
from uhp.twin.logs import simulate_log
from uhp.twin.truth import truth_params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="log length [s] at 1 kHz")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls of each")
    args = ap.parse_args()
    p = nominal()
    log = simulate_log("whole", truth_params(p, 0), SPEC_SENSORS, seed=0, duration=args.seconds)
    log = log[[c for c in log.columns if not c.startswith("true_")]]
    n = len(log)
    cov = tolerance_covariance(p)
    base = time_call(lambda: uhp_io.estimate_frame(p, log), args.repeats)
    unc = time_call(lambda: uhp_io.estimate_frame(p, log, uncertainty=cov), args.repeats)
    print(f"{n} samples, {len(cov.names)} parameters, {len(cov.directions())} directions")
    print(f"estimates alone:        {1e6 * base.median / n:8.2f} µs/sample ({base.describe()})")
    print(f"with the uncertainty:   {1e6 * unc.median / n:8.2f} µs/sample ({unc.describe()})")
    print(f"an hour at 1 kHz:       {3.6e6 * unc.median / n / 60:8.1f} min with the uncertainty")
    print(f"ratio: {unc.median / base.median:.1f}")


if __name__ == "__main__":
    main()
