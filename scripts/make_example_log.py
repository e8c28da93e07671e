"""Generate the shipped SYNTHETIC example log ``src/uhp/data/example_synthetic.csv``.

The data are not a measurement: they come from the model itself with the nominal parameter
set (spec §5), so the estimators must reproduce them to rounding.  Like the spec §7
"kinematics" experiment, nobody touches the handle (``F_Cn = 0``) while the drive moves ``P_Tr``
round a circle of about 30 mm with a 5 s period, for 10 s at 100 Hz (1001 rows).  The motion is
prescribed, ``(alpha, phi1) = A (sin, cos)(2πt/5)``, and
:func:`uhp.experiments.synthetic.synthetic_log` finds the drum angles at which the springs supply
exactly what the Pantograph's dynamics need (inertia, gravity); the potentiometer signals ``n_SA``,
``n_SB`` are the spring elongations there.  ``incl_x``, ``incl_y`` are an exact (noise-free,
lag-free) inclinometer, ``-phi1`` and ``alpha`` (spec §6), and ``F_Cn_x/y/z`` the (zero) reference
force sensor.

A pass-through column ``note`` says ``synthetic`` on every good row.  After the good rows come a
few deliberately bad rows (the next samples of the same motion with one signal corrupted); their
``note`` says what is wrong, and :func:`main` prints the flags the estimator gives them.

Run ``python scripts/make_example_log.py`` to regenerate the file, ``--check`` to verify that the
shipped file is up to date.  Generation is deterministic up to rounding: ``--check`` and
``tests/test_io.py`` both compare the shipped file's columns, rows and text exactly and its
floats to ``rtol = 1e-12`` (another CPU can round a value differently in its last bit).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from uhp.experiments.synthetic import circle, synthetic_log
from uhp.logs.files import EXAMPLE_LOG, estimate_log, read_log, write_log
from uhp.model.flags import INVALIDATING, describe_flags
from uhp.model.params import Params, nominal

DEFAULT_OUTPUT = Path(__file__).resolve().parents[1] / "src" / "uhp" / "data" / EXAMPLE_LOG

# like spec §7, experiment "kinematics"
RATE = 100.0  # Hz: the example is small; the experiments themselves log at 1 kHz
DURATION = 10.0  # s: two periods of the motion
PERIOD = 5.0  # s
R_TR = 0.030  # m: radius of P_Tr's circle (the spec's drive gives ~30 mm)

# Bad rows: sizes relative to the parameter set.
_OVERSHOOT = 5e-3  # m beyond the spring stroke n_max
_INSIDE = 1e-3  # m inside the stroke: a plausible n_SA with an impossible q_m1
_DISC_OVERSHOOT = 1.25  # encoder slip that moves P_Tr this many workspace radii

GOOD_NOTE = "synthetic"


def _bad_rows(p: Params) -> list[tuple[str, Callable[[dict[str, object]], None]]]:
    """The deliberately bad rows: ``(note, corrupt)``, ``corrupt`` editing one row in place."""
    d = p.drive
    n_over = d.n_max + _OVERSHOOT
    n_in = d.n_max - _INSIDE
    q_off = -p.pantograph.l3 / d.r_p1  # winding alone would pull P_Tr a bar length l3 in x
    slip = _DISC_OVERSHOOT * p.r_Tr_max / d.r_p1

    def set_(**values: object) -> Callable[[dict[str, object]], None]:
        return lambda row: row.update(values)

    def slip_q_m1(row: dict[str, object]) -> None:
        row["q_m1"] = float(row["q_m1"]) - slip  # type: ignore[arg-type]

    mm = 1e3
    return [
        ("bad row: n_SA missing (NaN), potentiometer dropout", set_(n_SA=math.nan)),
        ("bad row: q_m1 infinite, encoder fault", set_(q_m1=math.inf)),
        ("bad row: n_SB is the text 'ERR', logger fault", set_(n_SB="ERR")),
        (
            f"bad row: n_SA = {n_over * mm:.3g} mm, beyond the {d.n_max * mm:.3g} mm spring stroke",
            set_(n_SA=n_over),
        ),
        (
            f"bad row: n_SA = {n_in * mm:.3g} mm with q_m1 = {q_off:.3g} rad, "
            "no pose of P_Tr on the sphere",
            set_(n_SA=n_in, q_m1=q_off),
        ),
        (
            f"bad row: q_m1 slipped by {-slip:.3g} rad, P_Tr beyond the workspace disc "
            f"(radius {p.r_Tr_max * mm:.3g} mm)",
            slip_q_m1,
        ),
    ]


def make_example_frame(p: Params | None = None) -> pd.DataFrame:
    """The example log as a DataFrame (the content of ``example_synthetic.csv``).

    Parameters
    ----------
    p : Params, optional
        Parameter set (default: the nominal set of spec §5, which is what ships).

    Returns
    -------
    DataFrame
        Columns ``t`` [s], ``q_m1``, ``q_m2`` [rad], ``n_SA``, ``n_SB`` [m], ``incl_x``,
        ``incl_y`` [rad], ``F_Cn_x/y/z`` [N], ``note``; 1001 good rows, then the bad rows.
        ``n_SB`` is of object dtype because one bad row holds text.
    """
    p = nominal() if p is None else p
    bad = _bad_rows(p)
    n_good = round(DURATION * RATE) + 1
    t = np.arange(n_good + len(bad)) / RATE
    q, q_dot, q_ddot = circle(t, math.asin(R_TR / p.pantograph.l3), 1.0 / PERIOD)
    F_Cn = np.zeros((len(t), 3))
    log = synthetic_log(p, q, q_dot, q_ddot, F_Cn)
    rows: list[dict[str, object]] = [
        {
            "t": t[k],
            "q_m1": log.q_m[k, 0],
            "q_m2": log.q_m[k, 1],
            "n_SA": log.n_SA[k],
            "n_SB": log.n_SB[k],
            "incl_x": -q[k, 1],
            "incl_y": q[k, 0],
            "F_Cn_x": F_Cn[k, 0],
            "F_Cn_y": F_Cn[k, 1],
            "F_Cn_z": F_Cn[k, 2],
            "note": GOOD_NOTE,
        }
        for k in range(len(t))
    ]
    for row, (note, corrupt) in zip(rows[n_good:], bad, strict=True):
        corrupt(row)
        row["note"] = note
    df = pd.DataFrame(rows)
    for name in ("t", "q_m1", "q_m2", "n_SA", "incl_x", "incl_y", "F_Cn_x", "F_Cn_y", "F_Cn_z"):
        df[name] = df[name].astype(float)
    df["n_SB"] = df["n_SB"].astype(object)
    return df


#: Tolerances of ``--check`` (as tests/test_io.py): on another CPU a value can round differently
#: by an ulp, so the files are compared as parsed frames, floats to 1e-12 relative.
CHECK_RTOL, CHECK_ATOL = 1e-12, 1e-15


def _frames_agree(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """Same columns, rows and text; floats within :data:`CHECK_RTOL`, :data:`CHECK_ATOL`."""
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return False
    for c in a.columns:
        x, y = a[c], b[c]
        if x.dtype.kind == "f" and y.dtype.kind == "f":
            close = np.isclose(x.to_numpy(), y.to_numpy(), rtol=CHECK_RTOL, atol=CHECK_ATOL)
            if not np.all(close | (np.isnan(x.to_numpy()) & np.isnan(y.to_numpy()))):
                return False
        elif not x.equals(y):
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    """Write (or ``--check``) the example log and print what the estimator makes of it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT)
    parser.add_argument(
        "--check", action="store_true", help="only verify that OUTPUT is up to date"
    )
    args = parser.parse_args(argv)

    p = nominal()
    frame = make_example_frame(p)
    with tempfile.TemporaryDirectory() as tmp:
        fresh = Path(tmp) / EXAMPLE_LOG
        write_log(frame, fresh)
        text = fresh.read_bytes()
        if args.check:
            same = args.output.exists() and _frames_agree(read_log(args.output), read_log(fresh))
            print(f"{args.output}: {'up to date' if same else 'STALE, regenerate it'}")
            return 0 if same else 1
    args.output.write_bytes(text)
    print(f"wrote {len(frame)} rows to {args.output}")

    est, _ = estimate_log(p, read_log(args.output))
    good = (est["note"] == GOOD_NOTE).to_numpy()
    flag = est["flag"].to_numpy()
    r = np.hypot(est["P_Tr_x"], est["P_Tr_y"]).to_numpy()[good]
    print(
        f"radius of P_Tr (horizontal): mean {r.mean() * 1e3:.2f} mm, "
        f"min {r.min() * 1e3:.2f} mm, max {r.max() * 1e3:.2f} mm"
    )
    F = est.loc[good, ["F_Cn_est_x", "F_Cn_est_y", "F_Cn_est_z"]].to_numpy()
    print(f"estimated contact force (truth 0): max |F_Cn_est| {np.nanmax(np.abs(F)):.2e} N")
    r_Cn = np.hypot(est["P_Cn_x"], est["P_Cn_y"]).to_numpy()[good]
    print(f"contact point radius: mean {r_Cn.mean() * 1e3:.1f} mm")
    print(f"good rows flagged: {int(np.count_nonzero(flag[good]))}")
    for note, f in zip(est["note"][~good], flag[~good], strict=True):
        print(f"  {describe_flags(int(f)):<34} {note}")
    return 0 if not np.any(flag[good] & int(INVALIDATING)) else 1


if __name__ == "__main__":
    sys.exit(main())
