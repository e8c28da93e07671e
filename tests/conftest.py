"""Shared fixtures and Hypothesis strategies (poses drawn from the whole workspace), and how the
suite is spread over pytest-xdist's workers (the end of this file)."""

from __future__ import annotations

import os
import sys

# One BLAS thread per process, set before NumPy loads OpenBLAS: the parallelism is xdist's
# workers (one per core), and a second BLAS thread each only contends for the same two cores.
# Measured on this 2-core machine, under load, two identifications of one seed: 6.6 s against
# 17-21 s in one process, 14-17 s against 45-50 s each in two processes at once.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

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


# ---------------------------------------------------------------------------------------------
# Distribution over pytest-xdist's workers (pyproject.toml: ``--dist loadgroup``).  A test that
# uses a fixture wider than one test (module, class or package scope: the C library, the
# experiments' logs, the identified seeds) runs in its file's group, so that fixture is built
# once; a test that uses none is a work unit of its own, which either worker may take.  The
# units go out longest first (the durations of the last run, kept in pytest's cache; without
# them a ``slow`` test counts as SLOW_GUESS), so no long unit starts last.

SHARED_SCOPES = frozenset({"class", "module", "package"})
#: [s] The expected duration of a ``slow`` test and of another that the cache does not know.
SLOW_GUESS, FAST_GUESS = 20.0, 0.5
DURATIONS_KEY = "uhp/durations"


def _shares_a_fixture(item: pytest.Item) -> bool:
    """Whether ``item`` uses a fixture other tests share (True when pytest does not say)."""
    info = getattr(item, "_fixtureinfo", None)  # pytest's own record of the item's fixtures
    if info is None:
        return True
    return any(d.scope in SHARED_SCOPES for defs in info.name2fixturedefs.values() for d in defs)


def _group(item: pytest.Item) -> str | None:
    """The item's ``xdist_group`` name, as xdist reads it (None: a unit of its own)."""
    names = {str(m.args[0] if m.args else m.kwargs.get("name", "default"))
             for m in item.iter_markers("xdist_group")}  # fmt: skip
    return "_".join(sorted(names)) or None


def _expected(item: pytest.Item, known: dict[str, float]) -> float:
    if item.nodeid in known:
        return known[item.nodeid]
    return SLOW_GUESS if item.get_closest_marker("slow") else FAST_GUESS


@pytest.hookimpl(trylast=True)  # after pytest's own reordering by fixture parameters
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    units: dict[str, list[pytest.Item]] = {}
    for item in items:
        if item.get_closest_marker("xdist_group") is None and _shares_a_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
        units.setdefault(_group(item) or item.nodeid, []).append(item)
    if not hasattr(config, "workerinput"):
        return  # one process: the files' own order
    known = config.workerinput.get(DURATIONS_KEY, {})
    cost = {key: sum(_expected(i, known) for i in unit) for key, unit in units.items()}
    # every worker sorts the same collection the same way (xdist checks that they agree)
    order = sorted(units, key=lambda key: -cost[key])
    items[:] = [i for key in order for i in units[key]]


LAST_DURATIONS = pytest.StashKey[dict[str, float]]()


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:
    """Hand every worker the controller's one read of the cache: the workers must order the
    collection alike, even if another run rewrites the cache meanwhile."""
    config = node.config
    if LAST_DURATIONS not in config.stash:
        cache = getattr(config, "cache", None)
        config.stash[LAST_DURATIONS] = cache.get(DURATIONS_KEY, {}) if cache is not None else {}
    node.workerinput[DURATIONS_KEY] = config.stash[LAST_DURATIONS]


_durations: dict[str, float] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    _durations[report.nodeid] = _durations.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    if hasattr(session.config, "workerinput"):
        return  # the controller (or the one process) keeps what its workers measured
    _fail_on_skips_in_ci(session)
    cache = getattr(session.config, "cache", None)
    if cache is not None and _durations:
        cache.set(DURATIONS_KEY, {**cache.get(DURATIONS_KEY, {}), **_durations})


def _fail_on_skips_in_ci(session: pytest.Session) -> None:
    """In CI (``CI`` set, as CI services do) every test runs: a skip (no compiler, no MuJoCo,
    no ruff) fails the run, so a missing tool cannot pass for a passing suite."""
    if os.environ.get("CI", "").lower() in ("", "0", "false", "no"):
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter is not None else []
    if skipped:
        msg = f"CI={os.environ['CI']}: {len(skipped)} skipped, and in CI none may be"
        reporter.write_sep("!", msg, red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
