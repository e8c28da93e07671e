"""Generate the shipped SYNTHETIC example log ``src/uhp/data/example_synthetic.csv``.

The data are not a measurement: they come from the model itself with the nominal parameter
set (spec §5), so the estimator must reproduce them to rounding.  The drive follows the spec §7
"kinematics" experiment, ``q_m1 = 3.5 sin(2πt/5)``, ``q_m2 = 3.5 cos(2πt/5)`` rad, for 10 s at
100 Hz (1001 rows), nobody touches the handle, and the Pantograph is taken at the static
equilibrium of the springs alone (no gravity, no dynamics): the tangential part of the span-form
transmission force vanishes, ``J_Trᵀ F_Tr = 0``, solved per sample in ``(alpha, phi1)``.  The
potentiometer signals ``n_SA``, ``n_SB`` are the model's spring elongations there; ``incl_x``,
``incl_y`` are an exact (noise-free, lag-free) inclinometer, ``-phi1`` and ``alpha`` (spec §6).

A pass-through column ``note`` says ``synthetic`` on every good row.  After the good rows come a
few deliberately bad rows (the next samples of the same motion with one signal corrupted); their
``note`` says what is wrong, and :func:`main` prints the flags the estimator gives them.

Run ``python scripts/make_example_log.py`` to regenerate the file, ``--check`` to verify that the
shipped file is up to date.  Generation is deterministic; ``tests/test_io.py`` checks that
:func:`make_example_frame` reproduces the shipped file byte for byte.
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
from scipy import optimize

from uhp.drive import drive_state
from uhp.flags import INVALIDATING, describe_flags
from uhp.io import EXAMPLE_LOG, estimate_log, read_log, write_log
from uhp.pantograph import J_Tr, P_Tr_from_angles
from uhp.params import Params, nominal

DEFAULT_OUTPUT = Path(__file__).resolve().parents[1] / "src" / "uhp" / "data" / EXAMPLE_LOG

# spec §7, experiment "kinematics"
RATE = 100.0  # Hz: the example is small; the experiments themselves log at 1 kHz
DURATION = 10.0  # s: two periods of the drive
AMPLITUDE = 3.5  # rad
PERIOD = 5.0  # s

# Equilibrium solve.  xtol is hybr's relative step tolerance (smaller ones stall at rounding);
# the residual bound is ~1e4 times the rounding of J_Trᵀ F_Tr (|F_Tr| ~ 10 N, l3 = 0.2 m).
_XTOL = 1e-12
_RESIDUAL_MAX = 1e-9  # N m

# Bad rows: sizes relative to the parameter set.
_OVERSHOOT = 5e-3  # m beyond the spring stroke n_max
_INSIDE = 1e-3  # m inside the stroke: a plausible n_SA with an impossible q_m1
_DISC_OVERSHOOT = 1.25  # encoder slip that moves P_Tr this many workspace radii

GOOD_NOTE = "synthetic"


def drive_angles(t: np.ndarray) -> np.ndarray:
    """Drum angles of the spec §7 kinematics experiment [rad], shape (..., 2)."""
    w = 2.0 * np.pi * np.asarray(t, dtype=float) / PERIOD
    return np.stack([AMPLITUDE * np.sin(w), AMPLITUDE * np.cos(w)], axis=-1)


def _tangential_force(q: np.ndarray, p: Params, q_m: np.ndarray) -> np.ndarray:
    """``J_Trᵀ F_Tr`` at ``q = (alpha, phi1)`` [N m]: zero at the springs' static equilibrium."""
    P_Tr = P_Tr_from_angles(p, q[0], q[1])
    F_Tr = drive_state(p, P_Tr, q_m, form="span").F_Tr
    return J_Tr(p, q[0], q[1]).T @ F_Tr


def spring_equilibrium(p: Params, q_m: np.ndarray) -> np.ndarray:
    """Static equilibrium ``(alpha, phi1)`` of the springs alone for each drive sample [rad].

    Solved per sample with scipy's ``hybr``, each from the previous solution (the first from
    the rest pose ``P0``), so the result is deterministic.

    Parameters
    ----------
    q_m : ndarray, shape (N, 2)
        Drum angles [rad].

    Returns
    -------
    ndarray, shape (N, 2)
    """
    out = np.empty((len(q_m), 2))
    guess = np.zeros(2)
    for k, qk in enumerate(q_m):
        sol = optimize.root(
            _tangential_force, guess, args=(p, qk), method="hybr", options={"xtol": _XTOL}
        )
        resid = float(np.max(np.abs(_tangential_force(sol.x, p, qk))))
        if not (sol.success and resid < _RESIDUAL_MAX):
            raise RuntimeError(
                f"no spring equilibrium at sample {k} (q_m = {qk.tolist()}): {sol.message}, "
                f"residual {resid:.3g} N m"
            )
        out[k] = guess = sol.x
    return out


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
        ``incl_y`` [rad], ``note``; 1001 good rows, then the bad rows.  ``n_SB`` is of object
        dtype because one bad row holds text.
    """
    p = nominal() if p is None else p
    bad = _bad_rows(p)
    n_good = round(DURATION * RATE) + 1
    t = np.arange(n_good + len(bad)) / RATE
    q_m = drive_angles(t)
    q = spring_equilibrium(p, q_m)
    P_Tr = P_Tr_from_angles(p, q[:, 0], q[:, 1])
    n_S = drive_state(p, P_Tr, q_m).n_S
    rows: list[dict[str, object]] = [
        {
            "t": t[k],
            "q_m1": q_m[k, 0],
            "q_m2": q_m[k, 1],
            "n_SA": n_S[k, 0],
            "n_SB": n_S[k, 1],
            "incl_x": -q[k, 1],
            "incl_y": q[k, 0],
            "note": GOOD_NOTE,
        }
        for k in range(len(t))
    ]
    for row, (note, corrupt) in zip(rows[n_good:], bad, strict=True):
        corrupt(row)
        row["note"] = note
    df = pd.DataFrame(rows)
    for name in ("t", "q_m1", "q_m2", "n_SA", "incl_x", "incl_y"):
        df[name] = df[name].astype(float)
    df["n_SB"] = df["n_SB"].astype(object)
    return df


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
        same = args.output.exists() and args.output.read_bytes() == text
        print(f"{args.output}: {'up to date' if same else 'STALE, regenerate it'}")
        return 0 if same else 1
    args.output.write_bytes(text)
    print(f"wrote {len(frame)} rows to {args.output}")

    est, _ = estimate_log(p, read_log(args.output))
    good = (est["note"] == GOOD_NOTE).to_numpy()
    flag = est["flag"].to_numpy()
    r = np.hypot(est["P_Tr_x"], est["P_Tr_y"]).to_numpy()[good]
    print(
        f"equilibrium radius of P_Tr (horizontal): mean {r.mean() * 1e3:.2f} mm, "
        f"min {r.min() * 1e3:.2f} mm, max {r.max() * 1e3:.2f} mm"
    )
    r_Cn = np.hypot(est["P_Cn_x"], est["P_Cn_y"]).to_numpy()[good]
    print(f"contact point radius: mean {r_Cn.mean() * 1e3:.1f} mm")
    print(f"good rows flagged: {int(np.count_nonzero(flag[good]))}")
    for note, f in zip(est["note"][~good], flag[~good], strict=True):
        print(f"  {describe_flags(int(f)):<34} {note}")
    return 0 if not np.any(flag[good] & int(INVALIDATING)) else 1


if __name__ == "__main__":
    sys.exit(main())
