"""Benchmark: batch inverse dynamics and contact-force estimate against MuJoCo's mj_inverse.

Measures, for 10^6 samples of (q, q̇, q̈, F_Tr) over the nominal workspace, the throughput of
``uhp.dynamics.inverse_dynamics_and_contact_force`` (``M``, ``C q̇``, ``G``, ``Q = M q̈ + C q̇ +
G`` and the tangential contact force, one compiled pass), against a baseline timed in the same
run: MuJoCo's ``mj_inverse`` called per sample from Python on the same Pantograph
(``uhp.mjcf.pantograph_mjcf``, no tendons), the straightforward way to get inverse dynamics
from an engine.  The baseline's per-sample work is only: write ``qpos``, ``qvel``, ``qacc``
(precomputed in joint space, not timed), call ``mj_inverse``, read ``qfrc_inverse``; it does not
even compute a contact force, so the ratio is conservative.  The script checks that the two
agree on the baseline subset (``Q`` mapped to ``q`` through the joint Jacobian).  One thread.
The last line is ``ratio: X``.

Run: ``python benchmarks/dynamics.py`` (about 20 s; ``--n`` and ``--baseline-n`` to shorten).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from uhp import dynamics as dy  # noqa: E402
from uhp import mjcf  # noqa: E402
from uhp import pantograph as pg  # noqa: E402
from uhp.params import nominal  # noqa: E402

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

    dy.inverse_dynamics_and_contact_force(p, q[:100], qd[:100], qdd[:100], F[:100])  # JIT
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        res = dy.inverse_dynamics_and_contact_force(p, q, qd, qdd, F)
        times.append(time.perf_counter() - t0)
    t_uhp = float(np.median(times))
    uhp_rate = a.n / t_uhp
    print(
        f"uhp: median {t_uhp * 1e3:.1f} ms over {a.repeats} repeats -> "
        f"{uhp_rate / 1e6:.2f} M samples/s ({t_uhp / a.n * 1e9:.0f} ns/sample)"
    )

    model, data = mjcf.load_model(p, tendons=False)
    qadr, vadr = mjcf._addresses(model)
    nb = a.baseline_n
    theta, theta_d, theta_dd, J = joint_space(p, q[:nb], qd[:nb], qdd[:nb])
    import mujoco

    Qj = np.empty((nb, model.nv))
    t0 = time.perf_counter()
    for i in range(nb):
        data.qpos[qadr] = theta[i]
        data.qvel[vadr] = theta_d[i]
        data.qacc[vadr] = theta_dd[i]
        mujoco.mj_inverse(model, data)
        Qj[i] = data.qfrc_inverse
    t_mj = time.perf_counter() - t0
    mj_rate = nb / t_mj
    print(f"MuJoCo mj_inverse per sample: {nb} in {t_mj:.2f} s -> {mj_rate:.0f} samples/s")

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
