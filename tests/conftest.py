"""Shared fixtures and Hypothesis strategies: poses drawn from the whole workspace."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(__file__))

from uhp.model.params import Params, nominal, nominal_d1_zero

settings.register_profile(
    "uhp", max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("uhp")

NOMINAL = nominal()
D1_ZERO = nominal_d1_zero()


@pytest.fixture(params=["nominal", "d1_zero"])
def params(request) -> Params:
    return NOMINAL if request.param == "nominal" else D1_ZERO


def on_sphere(p: Params, xy: np.ndarray) -> np.ndarray:
    """``P_Tr`` on the lower hemisphere (Eq 9) above horizontal position ``xy`` (..., 2)."""
    xy = np.asarray(xy, float)
    l3 = p.pantograph.l3
    z = l3 - np.sqrt(l3 * l3 - np.sum(xy * xy, axis=-1))
    return np.concatenate([xy, z[..., None]], axis=-1)


def workspace_xy(rho: float, theta: float, p: Params = NOMINAL) -> np.ndarray:
    """Horizontal position of ``P_Tr`` at fraction ``rho`` of the workspace radius."""
    r = p.r_Tr_max * np.sqrt(rho)
    return np.array([r * np.cos(theta), r * np.sin(theta)])


def random_workspace(p: Params, n: int, seed: int = 0, q_max: float = 2.5):
    """``n`` poses uniform over the workspace disc and drum angles in ``±q_max`` rad."""
    rng = np.random.default_rng(seed)
    r = p.r_Tr_max * np.sqrt(rng.uniform(0.0, 1.0, n))
    th = rng.uniform(0.0, 2.0 * np.pi, n)
    P = on_sphere(p, np.stack([r * np.cos(th), r * np.sin(th)], axis=-1))
    q = rng.uniform(-q_max, q_max, (n, 2))
    return P, q


# Hypothesis: a pose anywhere in the workspace disc (area-uniform radius fraction) and drum
# angles over the range that keeps the springs near their stroke (|r_p1 q| <= 35 mm).
fractions = st.floats(0.0, 1.0)
angles = st.floats(0.0, 2.0 * np.pi)
drum = st.floats(-3.5, 3.5)


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    """Run ``uhp`` in-process; return the exit code, stdout and stderr."""
    from uhp.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_error_line(err: str, *needles: str) -> None:
    """``err`` is one line ``uhp: error: ...`` (no traceback) that contains every needle."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # one line, no traceback
    assert lines[0].startswith("uhp: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, err)


#: The truth seeds and the bracket of the coupled-stability prediction (docs/control.md §3): on
#: each seed the twin passes the sweep's criterion at ``STABILITY_BRACKET[0]`` times the
#: prediction of :func:`uhp.control.describing.predicted_limit` and fails it at
#: ``STABILITY_BRACKET[1]`` times it, on the nominal set (tests/test_control.py) and on each
#: seed's identified set (tests/test_protocol.py).
STABILITY_SEEDS = (0, 1, 2, 3)
STABILITY_BRACKET = (0.9, 1.1)


def assert_stability_bracket(p: Params, feedback: str, seeds, robots=None) -> None:
    """The twin against the prediction made on ``p`` for ``feedback``, on the truth robots of
    ``seeds`` (``robots``: one per seed, default :func:`uhp.twin.truth.truth_params` of each):
    stable at the bracket's low end, unstable at its high end (:data:`STABILITY_BRACKET`)."""
    from uhp.control.describing import predicted_limit
    from uhp.experiments import exercises as ex
    from uhp.twin.truth import truth_params

    K_pred, censored, _, _ = predicted_limit(p, feedback, ex.loop_noise(p, feedback),
                                             K_range=ex.K_RANGE)  # fmt: skip
    assert not censored
    for i, seed in enumerate(seeds):
        robot = truth_params(NOMINAL, seed) if robots is None else robots[i]
        for factor, want in zip(STABILITY_BRACKET, (True, False), strict=True):
            stable, p2p, *_ = ex.pulse_response(p, robot, feedback, factor * K_pred, seed=seed)
            assert stable == want, (feedback, seed, factor, K_pred, p2p)
