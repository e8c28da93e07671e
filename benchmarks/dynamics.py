"""Benchmark: batch inverse dynamics and contact-force estimate against MuJoCo's mj_inverse.

Measures, for 10^6 samples of (q, q̇, q̈, F_Tr) over the nominal workspace, the throughput of
``uhp.model.dynamics.inverse_dynamics_and_contact_force`` (``M``, ``C q̇``, ``G``, ``Q = M q̈ + C q̇ +
G`` and the tangential contact force, one compiled pass), against a baseline timed in the same
run: MuJoCo's ``mj_inverse`` called per sample from Python on the same Pantograph
(``uhp.export.mjcf.pantograph_mjcf``, no tendons), the straightforward way to get inverse dynamics
from an engine.  The baseline's per-sample work is only: write ``qpos``, ``qvel``, ``qacc``
(precomputed in joint space and in MuJoCo's address order, not timed, so each is one slice
assignment into the views of ``MjData`` fetched once), call ``mj_inverse``, copy
``qfrc_inverse``; it does not even compute a contact force, so the ratio is conservative.
Both sides are timed alike (``_timing.time_call``): one untimed warm-up call, then the median of
``--repeats`` timed calls.  The script checks that the two agree on the baseline subset (``Q``
mapped to ``q`` through the joint Jacobian).  One thread.  The last line is ``ratio: X``.

Run: ``python benchmarks/dynamics.py`` (about 5 s; ``--n`` and ``--baseline-n`` to shorten).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
from _timing import time_call  # noqa: E402

from uhp.export import mjcf  # noqa: E402
from uhp.model import dynamics as dy  # noqa: E402
from uhp.model import pantograph as pg  # noqa: E402
from uhp.model.params import nominal  # noqa: E402

AGREE_Q = 1e-6  # N m: MuJoCo's soft loop constraint leaks ~1e-4 of its force (docs/model.md)


def samples(p, n: int, seed: int):
    """Poses over the workspace disc, rates and accelerations of the experiments' size."""
    rng = np.random.default_rng(seed)
    r = p.r_Tr_max * np.sqrt(rng.uniform(0, 1, n))
    th = rng.uniform(0, 2 * np.pi, n)
    xy = np.stack([r * np.cos(th), r * np.sin(th)], -1)
    P, _ = pg.transmission_from_contact_xy(p, -p.c * xy)
    q = np.stack(pg.plane_angles(p, P), -1)
    qd = rng.normal(0, 0.5, (n, 2))
    qdd = rng.normal(0, 5.0, (n, 2))
    F = rng.normal(0, 60, (n, 3))
    return q, qd, qdd, F


def joint_space(p, q, qd, qdd):
    """Hinge positions, rates and accelerations of the MJCF model for ``(q, q̇, q̈)``."""
    theta = mjcf.joint_positions(p, q)
    theta_d = mjcf.joint_velocities(p, q, qd)
    fd = dy.fourbar_derivatives(p, q[:, 1])
    fdot = qd[:, 1]
    add, fdd = qdd[:, 0], qdd[:, 1]
    theta_dd = np.stack(
        [
            add,
            fdd,
            -(1.0 + fd.d_phi3) * fdd - fd.dd_phi3 * fdot**2,
            add,
            fd.d_phi2 * fdd + fd.dd_phi2 * fdot**2,
        ],
        -1,
    )
    J = np.zeros((len(q), 5, 2))  # ∂θ/∂q
    J[:, 0, 0] = J[:, 3, 0] = 1.0
    J[:, 1, 1] = 1.0
    J[:, 2, 1] = -(1.0 + fd.d_phi3)
    J[:, 4, 1] = fd.d_phi2
    return theta, theta_d, theta_dd, J


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--baseline-n", type=int, default=50_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    p = nominal()
    q, qd, qdd, F = samples(p, a.n, a.seed)
    print(f"samples: {a.n} (uhp), {a.baseline_n} (MuJoCo subset); nominal parameters; 1 thread")

    tu = time_call(lambda: dy.inverse_dynamics_and_contact_force(p, q, qd, qdd, F), a.repeats)
    res = tu.result
    uhp_rate = a.n / tu.median
    print(
        f"uhp: {tu.describe()} -> {uhp_rate / 1e6:.2f} M samples/s "
        f"({tu.median / a.n * 1e9:.0f} ns/sample)"
    )

    import mujoco

    model, data = mjcf.load_model(p, tendons=False)
    qadr, vadr = mjcf._addresses(model)
    nb = a.baseline_n
    theta, theta_d, theta_dd, J = joint_space(p, q[:nb], qd[:nb], qdd[:nb])
    # The whole state in MuJoCo's order (untimed), so that each write is one slice.
    QPOS = np.tile(model.qpos0, (nb, 1))
    QPOS[:, qadr] = theta
    QVEL = np.zeros((nb, model.nv))
    QVEL[:, vadr] = theta_d
    QACC = np.zeros((nb, model.nv))
    QACC[:, vadr] = theta_dd

    def baseline() -> np.ndarray:
        out = np.empty((nb, model.nv))
        # Views into MjData, fetched once (each attribute access builds a new array object).
        qpos, qvel, qacc, qfrc = data.qpos, data.qvel, data.qacc, data.qfrc_inverse
        inverse = mujoco.mj_inverse
        for i in range(nb):
            qpos[:] = QPOS[i]
            qvel[:] = QVEL[i]
            qacc[:] = QACC[i]
            inverse(model, data)
            out[i] = qfrc
        return out

    tb = time_call(baseline, a.repeats)
    Qj = tb.result
    mj_rate = nb / tb.median
    print(
        f"MuJoCo mj_inverse per sample, {nb} samples: {tb.describe()} -> {mj_rate:.0f} "
        f"samples/s ({tb.median / nb * 1e6:.2f} us/sample)"
    )

    Q_mj = np.einsum("nji,nj->ni", J, Qj[:, vadr])
    err = float(np.max(np.abs(Q_mj - res.Q[:nb])))
    print(f"agreement: max |Q_uhp - J_thetaᵀ qfrc_inverse| = {err:.2e} N m (bound {AGREE_Q:g})")
    if not err <= AGREE_Q:
        print("FAIL: uhp and MuJoCo disagree; no ratio", file=sys.stderr)
        return 1
    print(f"target >= 5 M samples/s: {'met' if uhp_rate >= 5e6 else 'NOT met'}")
    ratio = uhp_rate / mj_rate
    print(f"target ratio >= 10: {'met' if ratio >= 10 else 'NOT met'}")
    print(f"ratio: {ratio:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
