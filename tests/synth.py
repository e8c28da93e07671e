"""Test helper: exact synthetic logs (see :mod:`uhp.experiments.synthetic`) as dicts."""

from __future__ import annotations

from uhp.experiments.synthetic import circle, synthetic_log


def synthetic(p, t, F_Cn, amplitude=0.12, frequency=0.2):
    """Sensor log and truth of the circle ``q = A (sin wt, cos wt)`` under ``F_Cn`` (N, 3)."""
    q, qd, qdd = circle(t, amplitude, frequency)
    s = synthetic_log(p, q, qd, qdd, F_Cn)
    return {
        "t": t,
        "q_m": s.q_m,
        "n_SA": s.n_SA,
        "n_SB": s.n_SB,
        "q": q,
        "q_dot": qd,
        "F_Cn_t": s.F_Cn_t,
    }
