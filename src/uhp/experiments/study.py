"""Monte Carlo over the tolerances on Dask: how accurate the estimators are across the robots
that could be built (``uhp study``).

One task per truth seed runs :func:`run_seed`: what ``uhp validate --truth-seed S`` runs and
reports first, by default the paper's protocol (the identification logs simulated on the truth
robot and identified, :func:`uhp.experiments.protocol.identify_on_twin`, then the four
experiments estimated with the identified set); with ``StudyOptions(identify=False)``
(``uhp study --no-identify``, as ``uhp validate --no-identify``) the experiments estimated with
the given set alone.  It returns one flat row: every metric against the reference sensor and
against the truth, and the drawn deviation of every drawn value
(:func:`uhp.twin.truth.drawn_deviations`) and of every fixed sensor error
(:func:`uhp.twin.logs.experiment_sensor_errors`).  :func:`run_study` submits the tasks to a
``dask.distributed`` client (:func:`open_client`: a local cluster or an existing scheduler),
writes each row as it completes (``as_completed``) to ``DIR/seeds/``, then aggregates:

* :func:`load_rows`: the per-seed table (``DIR/per_seed.parquet``) and the failures;
* :func:`summarise`: per metric the median, 95th percentile, worst and the pass rate of the
  paper's rows (``DIR/summary.csv``);
* :func:`sensitivity`: which deviation drives each metric, by least squares on the
  standardised deviation and on its magnitude, with confidence intervals;
* :func:`one_at_a_time`: the top deviations checked by runs with only that deviation on;
* :mod:`uhp.experiments.study_report` writes ``summary.md``, the figures and ``study.html``.

Dask is imported only inside the functions that need it, so importing this module is cheap.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import time
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from ..model.params import Params, nominal
from ..model.sensors import SPEC_SENSORS
from ..model.tolerances import (
    DEVIATION_NAMES,
    N_DRAWS,
    SPEC_TOLERANCES,
    Tolerances,
    deviation_bands,
)
from ..twin.logs import experiment_sensor_errors
from ..twin.scenarios import DURATION, EXPERIMENTS
from ..twin.truth import drawn_deviations, truth_from_draws, truth_params
from .validation import EXTRA, PAPER, run_all_sets

__all__ = [
    "MAX_ONE_AT_A_TIME",
    "OAT_COLUMNS",
    "SENSOR_ERROR_NAMES",
    "SUMMARY_COLUMNS",
    "StudyOptions",
    "StudyResult",
    "StudyRun",
    "default_workers",
    "deviation_band",
    "headline_metrics",
    "load_rows",
    "load_tolerances",
    "metric_columns",
    "one_at_a_time",
    "open_client",
    "run_seed",
    "run_study",
    "scale_tolerances",
    "sensitivity",
    "sensor_deviations",
    "study",
    "summarise",
    "target",
]

#: The fixed errors of one experiment's sensors, as ``dev_<experiment>_<name>`` columns:
#: potentiometer bows [m], inclinometer biases [rad], force-sensor gain errors (gain - 1) [-].
SENSOR_ERROR_NAMES = (
    "pot_bow_A", "pot_bow_B", "incl_bias_x", "incl_bias_y",
    "force_gain_x", "force_gain_y", "force_gain_z",
)  # fmt: skip
AGAINST = ("reference", "truth")
SEEDS_DIR = "seeds"
CONFIG_FILE = "study.json"
MIN_SEEDS_FOR_FIT = 5  #: the fits have 3 coefficients: at least 2 residual degrees of freedom
CONFIDENCE = 0.95  #: of the sensitivity intervals


@dataclass(frozen=True)
class StudyOptions:
    """What every task of a study runs with (``uhp validate``'s options).

    Attributes
    ----------
    params : Params
        The parameter set the estimators use and the truth robots are drawn around.
    tolerances : Tolerances
        Band half-widths of the truth robots (default spec §6).
    duration : float
        Seconds logged per experiment [s].
    identify : bool
        True (default, as ``uhp validate``): each task runs the protocol, identifying a set on
        its truth robot (starting from ``params``) and estimating with it; False
        (``--no-identify``): the experiments estimated with ``params`` alone.
    """

    params: Params = field(default_factory=nominal)
    tolerances: Tolerances = SPEC_TOLERANCES
    duration: float = DURATION
    identify: bool = True

    @property
    def estimators(self) -> str:
        """What the tasks estimate with, in words (the first table of the study's report)."""
        if self.identify:
            return "the set the protocol identifies on each truth robot (as uhp validate)"
        return "the given set, no identification (as uhp validate --no-identify)"

    def to_json(self) -> dict[str, Any]:
        """The options as JSON-ready data (``DIR/study.json``; a resumed study must match)."""
        data = {
            "params": dataclasses.asdict(self.params),
            "tolerances": dataclasses.asdict(self.tolerances),
            "duration": self.duration,
            "identify": self.identify,
        }
        return json.loads(json.dumps(data))  # tuples as lists, as they read back


# ---------------------------------------------------------------------------------------------
# tolerances


def load_tolerances(path: str | Path) -> Tolerances:
    """Tolerances from a TOML file: ``[tolerances]`` with fields of :class:`Tolerances`.

    Fields left out keep spec §6's values, e.g. ``[tolerances] length = 0.0001`` asks what
    machining to ±0.1 mm buys.

    Raises
    ------
    OSError
        If the file cannot be read.
    ValueError
        One line naming the file and the cause: not TOML, no ``[tolerances]`` table, an unknown
        field, a value that is not a number or out of its range.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a TOML file: {exc}") from exc
    table = data.get("tolerances")
    if not isinstance(table, dict) or set(data) - {"tolerances"}:
        raise ValueError(f"{path}: need exactly one table [tolerances]")
    known = {f.name for f in dataclasses.fields(Tolerances)}
    for key, value in table.items():
        if key not in known:
            raise ValueError(f"{path}: [tolerances] {key}: unknown (known: {', '.join(known)})")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{path}: [tolerances] {key}: not a number: {value!r}")
    try:
        return dataclasses.replace(SPEC_TOLERANCES, **{k: float(v) for k, v in table.items()})
    except ValueError as exc:
        raise ValueError(f"{path}: [tolerances] {exc}") from exc


def scale_tolerances(scale: float, base: Tolerances = SPEC_TOLERANCES) -> Tolerances:
    """Every band of ``base`` times ``scale`` (the unmodelled joint damping is kept: it is a
    value, not a band).

    Raises
    ------
    ValueError
        If ``scale`` is negative or makes a relative band reach 1.
    """
    if not (math.isfinite(scale) and scale >= 0):
        raise ValueError(f"tolerance scale must be finite and >= 0, got {scale}")
    bands = {
        f.name: getattr(base, f.name) * scale
        for f in dataclasses.fields(Tolerances)
        if f.name != "joint_damping"
    }
    return dataclasses.replace(base, **bands)


# ---------------------------------------------------------------------------------------------
# one task


def sensor_deviations(seed: int) -> dict[str, float]:
    """The fixed sensor errors of every experiment of ``seed``, ``<experiment>_<name>``.

    Those of the spec §6 sensors that :func:`uhp.experiments.validation.run_all` uses, each
    experiment's own draw (:func:`uhp.twin.logs.experiment_sensor_errors`); names
    :data:`SENSOR_ERROR_NAMES`.
    """
    out: dict[str, float] = {}
    for name in EXPERIMENTS:
        e = experiment_sensor_errors(name, seed, SPEC_SENSORS)
        values = (*e.pot_bow, *e.incl_bias, *(e.force_gain - 1.0))
        for what, v in zip(SENSOR_ERROR_NAMES, values, strict=True):
            out[f"{name}_{what}"] = float(v)
    return out


def run_seed(
    seed: int, options: StudyOptions, *, draws: np.ndarray | None = None
) -> dict[str, float]:
    """One study task: what ``uhp validate --truth-seed seed`` runs and reports first, with
    ``options``, as one flat row.

    The truth robot is drawn around ``options.params`` with ``options.tolerances``.  With
    ``options.identify`` (the default, as ``uhp validate``) the protocol's identification
    logs are simulated on it and identified starting from ``options.params``
    (:func:`uhp.experiments.protocol.identify_on_twin`), and the four experiments are
    estimated with the identified set (:func:`uhp.experiments.protocol.run_protocol`'s
    ``main`` results); otherwise (``uhp validate --no-identify``) with ``options.params``.

    Parameters
    ----------
    seed : int
        The truth seed: it draws the robot, the tremor and the sensors (and the protocol's
        sensors and noise).
    options : StudyOptions
    draws : (N_DRAWS,) array_like, optional
        The robot's uniform draws instead of the seed's (a one-at-a-time run: see
        :func:`uhp.twin.truth.truth_from_draws`); the seed still draws tremor and sensors.

    Returns
    -------
    dict of str to float
        ``"<experiment>.<quantity>.<stat>.<reference|truth>"`` for every metric of
        :func:`uhp.experiments.validation.metrics` (SI units), then with the seed's own draws
        ``dev_<name>`` for :data:`uhp.model.tolerances.DEVIATION_NAMES` and for
        :func:`sensor_deviations`.

    Raises
    ------
    uhp.identify.IdentificationError
        A fit of the protocol fails (the study records the seed as failed).
    """
    from .protocol import identify_on_twin

    p = options.params
    if draws is None:
        robot = truth_params(p, seed, options.tolerances)
    else:
        robot = truth_from_draws(p, draws, options.tolerances, seed=seed)
    if options.identify:  # run_protocol's steps, on this robot (a one-at-a-time one too)
        p = identify_on_twin(p, robot, seed).params
    results = run_all_sets({"main": p}, robot, seed, duration=options.duration)["main"]
    row: dict[str, float] = {}
    for name, result in results.items():
        for key, values in result.metrics.items():
            for against in AGAINST:
                row[f"{name}.{key}.{against}"] = float(values[against])
    if draws is None:
        devs = {**drawn_deviations(seed, options.tolerances), **sensor_deviations(seed)}
        row.update({f"dev_{k}": v for k, v in devs.items()})
    return row


def _worker() -> str:
    """The address of the Dask worker running the current task ("local" outside Dask)."""
    from distributed import get_worker

    try:
        return str(get_worker().address)
    except ValueError:
        return "local"


def _task(job: Callable[..., dict], seed: int, options: StudyOptions, kwargs: dict) -> dict:
    """Run ``job(seed, options, **kwargs)`` and add ``seed``, ``wall_s`` and ``worker``."""
    t0 = time.perf_counter()
    row = job(seed, options, **kwargs)
    return {"seed": int(seed), **row, "wall_s": time.perf_counter() - t0, "worker": _worker()}


# ---------------------------------------------------------------------------------------------
# the per-seed files


def _seed_path(out: Path, seed: int, failed: bool = False) -> Path:
    return out / SEEDS_DIR / f"seed_{seed:08d}{'.failed' if failed else ''}.json"


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write atomically: an interrupted write leaves no file, never a partial one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(data, allow_nan=True), encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:  # also Ctrl-C: no temporary left either
        tmp.unlink(missing_ok=True)
        raise


def _prepare(out: Path, options: StudyOptions) -> None:
    """Create ``out/seeds``; record the options, or check that they are those recorded."""
    (out / SEEDS_DIR).mkdir(parents=True, exist_ok=True)
    config = out / CONFIG_FILE
    wanted = options.to_json()
    if config.exists():
        try:
            recorded = json.loads(config.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{config}: not a study record: {exc}") from exc
        if recorded != wanted:
            changed = sorted(k for k in wanted if recorded.get(k) != wanted[k])
            raise ValueError(
                f"{config}: this directory holds a study with other options "
                f"({', '.join(changed) or 'format'} differ); use another --out"
            )
    else:
        _write_json(config, wanted)


def load_rows(out: str | Path, seeds: Sequence[int]) -> tuple[pd.DataFrame, dict[int, str]]:
    """The per-seed results of ``seeds`` found under ``out/seeds`` and their failures.

    Returns
    -------
    table : DataFrame
        One row per seed done, in seed order: ``seed``, the metrics and deviations of
        :func:`run_seed`, ``wall_s`` [s] and ``worker``.
    failures : dict of int to str
        Seeds whose task failed (and that have no result), with the error.
    """
    out = Path(out)
    rows, failures = [], {}
    for seed in seeds:
        ok, bad = _seed_path(out, seed), _seed_path(out, seed, failed=True)
        if ok.exists():
            rows.append(json.loads(ok.read_text(encoding="utf-8")))
        elif bad.exists():
            failures[seed] = json.loads(bad.read_text(encoding="utf-8"))["error"]
    return pd.DataFrame(rows), failures


# ---------------------------------------------------------------------------------------------
# running on Dask


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``dask.distributed.Client``: on an existing scheduler, or on a local cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:PORT``) whose workers can import ``uhp``.
    workers : int, optional
        Without ``scheduler``: the local cluster's workers, one single-threaded process each
        (default :func:`default_workers`), listening on 127.0.0.1 only, no dashboard.

    Yields
    ------
    distributed.Client
        Closed (and the local cluster shut down) on exit.
    """
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="20s") as client:
            yield client
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"need at least one worker, got {n}")
    with _sigint_ignored():  # Ctrl-C is the client's: the workers, spawned now, ignore it
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=logging.ERROR,
        )  # fmt: skip
    with cluster, Client(cluster) as client:
        client.run(_quiet_dask_logs)  # in the workers' processes
        client.run(_quiet_dask_logs, nanny=True)  # and their nannies'
        yield client


def _quiet_dask_logs() -> None:
    """Dask's loggers in this process at CRITICAL only (a local cluster's workers and nannies).

    A task's error reaches the client with its future (a failed seed is reported, "Failures"),
    while a worker logs, as an ERROR with its traceback on the command's stderr, a heartbeat cut
    by the scheduler closing first, as after a Ctrl-C (seen once in a clean clone's CI run of
    tests/test_interrupt.py).  ``LocalCluster(silence_logs=)`` sets the client's side only.
    """
    import logging

    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.CRITICAL)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT meanwhile (in the main thread), so that processes started meanwhile
    inherit its being ignored: a terminal's Ctrl-C reaches the whole process group."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    table : DataFrame
        :func:`load_rows` of the seeds: every seed done, this run or an earlier one.
    failures : dict of int to str
        Seeds that failed (after their retry), with the error.
    seeds : tuple of int
        The seeds asked for.
    skipped : int
        Seeds found done and not run again.
    interrupted : bool
        The run was interrupted (Ctrl-C): ``table`` has the seeds done until then.
    wall_s : float
        Wall time of the run [s].
    """

    table: pd.DataFrame
    failures: dict[int, str]
    seeds: tuple[int, ...]
    skipped: int
    interrupted: bool
    wall_s: float


def _error_text(fut: Any) -> str:
    try:
        exc = fut.exception()
    except KeyboardInterrupt:
        raise
    except BaseException as err:  # cancelled: asking for the exception raises
        exc = err
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _record(out: Path, seed: int, fut: Any) -> None:
    """Write a finished task's row, or its failure, to ``out/seeds``."""
    if fut.status == "finished":
        _write_json(_seed_path(out, seed), fut.result())
        _seed_path(out, seed, failed=True).unlink(missing_ok=True)
    else:
        _write_json(_seed_path(out, seed, failed=True), {"seed": seed, "error": _error_text(fut)})


def run_study(
    client: Any,
    seeds: Sequence[int],
    out: str | Path,
    options: StudyOptions,
    *,
    job: Callable[..., dict] = run_seed,
    progress: Callable[[int, int, str], object] | None = None,
) -> StudyRun:
    """Run ``job`` for every seed not yet done under ``out``, one Dask task each.

    Each result is written to ``out/seeds/seed_<seed>.json`` as it completes (atomically: an
    interrupted run leaves only whole files); a task that raises is retried once, then its
    error is written to ``seed_<seed>.failed.json`` (a later run tries it again).  Ctrl-C
    cancels the remaining tasks and returns what is done.

    Parameters
    ----------
    client : distributed.Client
        From :func:`open_client`.
    seeds : sequence of int
        Truth seeds.
    out : str or Path
        Study directory; a directory of an earlier study must have the same ``options``.
    options : StudyOptions
    job : callable
        ``job(seed, options, **kwargs) -> dict`` (default :func:`run_seed`).
    progress : callable, optional
        ``progress(i, n, label)`` after each of the ``n`` tasks run.

    Returns
    -------
    StudyRun
    """
    from distributed import as_completed

    out = Path(out)
    _prepare(out, options)
    seeds = tuple(int(s) for s in seeds)
    t0 = time.perf_counter()
    todo = [s for s in seeds if not _seed_path(out, s).exists()]
    futures = {client.submit(_task, job, s, options, {}, retries=1, pure=False): s for s in todo}
    interrupted = False
    try:
        for i, fut in enumerate(as_completed(futures), 1):
            seed = futures[fut]
            _record(out, seed, fut)
            fut.release()
            if progress is not None:
                progress(i, len(todo), f"seed {seed}")
    except KeyboardInterrupt:
        interrupted = True
        client.cancel(list(futures))
    table, failures = load_rows(out, seeds)
    return StudyRun(
        table, failures, seeds, len(seeds) - len(todo), interrupted, time.perf_counter() - t0
    )


# ---------------------------------------------------------------------------------------------
# aggregation


def metric_columns(table: pd.DataFrame) -> list[str]:
    """The metric columns of a per-seed table (``<experiment>.<quantity>.<stat>.<against>``)."""
    return [c for c in table.columns if c.count(".") == 3]


SUMMARY_COLUMNS = ["experiment", "metric", "against", "quantity", "unit", "n", "median", "p95",
                   "worst", "target", "pass_rate", "in_paper"]  # fmt: skip
_UNITS = {key.split(".")[1]: unit for key, (_, _, unit) in {**PAPER, **EXTRA}.items()}


def target(metric: str) -> tuple[str, float, str]:
    """``(what, target, unit)`` of ``"<experiment>.<quantity>.<stat>"``: the paper's figure
    (:data:`uhp.experiments.validation.PAPER`), a further target (``EXTRA``), or NaN, in SI
    units."""
    if metric in PAPER:
        return PAPER[metric]
    if metric in EXTRA:
        return EXTRA[metric]
    _, quantity, stat = metric.split(".")
    return f"{quantity} error, {stat}", math.nan, _UNITS.get(quantity, "")


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    """Per metric: median, 95th percentile and worst over the seeds, and the pass rate.

    Returns
    -------
    DataFrame
        One row per metric column: ``experiment``, ``metric`` (``<quantity>.<stat>``),
        ``against`` (reference or truth), ``quantity``, ``unit`` (display: mm, N), ``n``
        (seeds with a value), ``median``, ``p95``, ``worst``, ``target`` (the paper's figure
        or a further target, NaN if none), ``pass_rate`` (fraction of the seeds done whose
        value is below the target; a missing value does not pass), ``in_paper``; values in
        display units.
    """
    rows = []
    for col in metric_columns(table):
        experiment, quantity, stat, against = col.split(".")
        what, goal, unit = target(f"{experiment}.{quantity}.{stat}")
        scale, shown = (1e3, "mm") if unit == "m" else (1.0, unit)
        v = table[col].to_numpy(dtype=float) * scale
        fin = v[np.isfinite(v)]
        have = fin.size > 0
        rows.append(
            {"experiment": experiment, "metric": f"{quantity}.{stat}", "against": against,
             "quantity": what, "unit": shown, "n": int(fin.size),
             "median": float(np.median(fin)) if have else math.nan,
             "p95": float(np.percentile(fin, 95)) if have else math.nan,
             "worst": float(fin.max()) if have else math.nan,
             "target": goal * scale,
             "pass_rate": float(np.mean(v < goal * scale)) if math.isfinite(goal) else math.nan,
             "in_paper": f"{experiment}.{quantity}.{stat}" in PAPER}
        )  # fmt: skip
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def deviation_band(options: StudyOptions) -> dict[str, float]:
    """The band half-width of every ``dev_`` column of :func:`run_seed`, by column name."""
    out = {f"dev_{k}": v for k, v in deviation_bands(options.tolerances).items()}
    c = SPEC_SENSORS
    sensor = (c.pot_bow_max,) * 2 + (c.incl_bias_max,) * 2 + (c.force_gain_error_max,) * 3
    for name in EXPERIMENTS:
        for what, band in zip(SENSOR_ERROR_NAMES, sensor, strict=True):
            out[f"dev_{name}_{what}"] = float(band)
    return out


def _fit(x: np.ndarray, y: np.ndarray, band: float) -> dict[str, float] | None:
    """Least squares ``y = b0 + b1 z + b2 w`` on the standardised deviation ``z`` and its
    standardised magnitude ``w``, with :data:`CONFIDENCE` intervals; None if it cannot be
    fitted (too few values, no spread, or deviations all of one sign).  ``fit_plus``,
    ``fit_minus``: the fitted change of ``y`` from a zero deviation to ``±band``, with the
    half-widths of their intervals."""
    ok = np.isfinite(y) & np.isfinite(x)
    x, y = x[ok], y[ok]
    n = x.size
    mag = np.abs(x)
    if n < MIN_SEEDS_FOR_FIT or not (np.ptp(x) > 0 and np.ptp(mag) > 0):
        return None
    sd, msd = float(x.std(ddof=1)), float(mag.std(ddof=1))
    X = np.column_stack([np.ones(n), (x - x.mean()) / sd, (mag - mag.mean()) / msd])
    beta, _, rank, _ = np.linalg.lstsq(X, y, rcond=None)
    if rank < 3:  # all of one sign: the magnitude is the deviation, the two not separable
        return None
    resid = y - X @ beta
    dof = n - 3
    cov = float(resid @ resid) / dof * np.linalg.inv(X.T @ X)
    t = float(stats.t.ppf(0.5 + CONFIDENCE / 2, dof))
    se = np.sqrt(np.diag(cov))
    tss = float(np.sum((y - y.mean()) ** 2))
    out = {
        "n": n, "r2": 1.0 - float(resid @ resid) / tss if tss > 0 else math.nan,
        "signed": float(beta[1]), "signed_lo": float(beta[1] - t * se[1]),
        "signed_hi": float(beta[1] + t * se[1]),
        "magnitude": float(beta[2]), "magnitude_lo": float(beta[2] - t * se[2]),
        "magnitude_hi": float(beta[2] + t * se[2]), "band": band,
    }  # fmt: skip
    for side, sign in (("plus", 1.0), ("minus", -1.0)):
        g = np.array([0.0, sign * band / sd, band / msd])
        out[f"fit_{side}"] = float(g @ beta)
        out[f"fit_{side}_ci"] = t * float(np.sqrt(g @ cov @ g))
    return out


def _aliases(table: pd.DataFrame) -> dict[str, list[str]]:
    """Per ``dev_`` column, the others proportional to it over the seeds (names without
    ``dev_``): their effects cannot be told apart (e.g. draws that share a random stream)."""
    devs = [c for c in table.columns if c.startswith("dev_") and np.ptp(table[c]) > 0]
    if len(table) < 3 or not devs:
        return {}
    corr = np.atleast_2d(np.corrcoef(table[devs].to_numpy(dtype=float), rowvar=False))
    out = {}
    for i, dev in enumerate(devs):
        same = [devs[j].removeprefix("dev_") for j in np.flatnonzero(np.abs(corr[i]) > 1 - 1e-9)]
        out[dev] = [d for d in same if d != dev.removeprefix("dev_")]
    return out


def sensitivity(table: pd.DataFrame, bands: Mapping[str, float]) -> pd.DataFrame:
    """Which deviation drives each metric: one least-squares fit per metric and deviation.

    The draws are independent, so each deviation is fitted on its own (the others act as
    noise, which the intervals include): the metric on the standardised deviation (a
    metric that grows with the deviation's sign) and on its standardised magnitude (one
    that grows with ``|Δ|`` whatever the sign, e.g. the drive's error with ``|Δk_t|``).  A
    metric is fitted on the robot's deviations and on its own experiment's sensor errors.

    Parameters
    ----------
    table : DataFrame
        The per-seed table (:func:`load_rows`).
    bands : mapping of str to float
        Band half-width of each ``dev_`` column (:func:`deviation_band`).

    Returns
    -------
    DataFrame
        One row per metric and deviation, the metric's deviations ranked by ``r2`` (the
        fraction of the metric's variance across the seeds that the fit explains; ``rank``
        1 is the largest): ``metric``, ``deviation``, ``rank``, ``n``, ``r2``, ``signed``
        and ``magnitude`` (the change of the metric per standard deviation of the deviation
        and of its magnitude, SI units) with ``_lo``/``_hi`` interval bounds, ``band`` and
        ``fit_plus``/``fit_minus`` (the fitted change at ``±band``) with their ``_ci``, and
        ``aliases``: the deviations proportional to this one over the seeds, whose effect the
        fit cannot tell from its own.
    """
    robot = [f"dev_{k}" for k in DEVIATION_NAMES if f"dev_{k}" in table.columns]
    aliases = _aliases(table)
    rows = []
    for col in metric_columns(table):
        own = [c for c in table.columns if c.startswith(f"dev_{col.split('.')[0]}_")]
        y = table[col].to_numpy(dtype=float)
        fits = []
        candidates = {d.removeprefix("dev_") for d in robot + own}
        for dev in robot + own:
            f = _fit(table[dev].to_numpy(dtype=float), y, float(bands.get(dev, math.nan)))
            if f is not None:
                same = ", ".join(a for a in aliases.get(dev, ()) if a in candidates)
                fits.append({"metric": col, "deviation": dev.removeprefix("dev_"), **f,
                             "aliases": same})  # fmt: skip
        fits.sort(key=lambda f: -f["r2"] if math.isfinite(f["r2"]) else math.inf)
        rows += [{**f, "rank": i} for i, f in enumerate(fits, 1)]
    columns = ["metric", "deviation", "rank", "n", "r2", "signed", "signed_lo", "signed_hi",
               "magnitude", "magnitude_lo", "magnitude_hi", "band", "fit_plus", "fit_plus_ci",
               "fit_minus", "fit_minus_ci", "aliases"]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)


OAT_COLUMNS = ["metric", "deviation", "rank", "oat_plus", "oat_minus", "fit_plus", "fit_plus_ci",
               "fit_minus", "fit_minus_ci", "error"]  # fmt: skip
#: At most this many deviations get a one-at-a-time check (two runs each, and one baseline).
MAX_ONE_AT_A_TIME = 8


def headline_metrics(table: pd.DataFrame) -> list[str]:
    """The metric columns that have a target (the paper's rows and the contact force's)."""
    return [c for c in metric_columns(table) if math.isfinite(target(c.rsplit(".", 1)[0])[1])]


def _robot_top(sens: pd.DataFrame, metrics: Sequence[str], top: int) -> pd.DataFrame:
    """The rows of ``sens`` whose robot deviation is among the ``top`` robot deviations of its
    metric (sensor errors left out of the ranking), with that rank as ``robot_rank``."""
    robot = sens[sens["deviation"].isin(DEVIATION_NAMES) & sens["metric"].isin(metrics)]
    robot = robot.assign(robot_rank=robot.groupby("metric")["r2"].rank(ascending=False))
    return robot[robot["robot_rank"] <= top]


def _oat_choice(top_rows: pd.DataFrame) -> list[str]:
    """The deviations of ``top_rows`` (:func:`_robot_top`), most often ranked first."""
    counts = top_rows.groupby("deviation")["r2"].agg(["count", "max"])
    counts = counts.sort_values(["count", "max"], ascending=False)
    return list(counts.index[:MAX_ONE_AT_A_TIME])


def one_at_a_time(
    client: Any,
    options: StudyOptions,
    sens: pd.DataFrame,
    seed: int,
    *,
    top: int = 1,
    metrics: Sequence[str] | None = None,
    job: Callable[..., dict] = run_seed,
) -> pd.DataFrame:
    """Check the top sensitivities with runs that have only that deviation on.

    For the robot deviations ranked in the ``top`` of some metric (at most
    :data:`MAX_ONE_AT_A_TIME`), the truth robot with that deviation alone at ``+band`` and
    at ``-band`` (every other drawn value nominal, :func:`uhp.twin.truth.truth_from_draws`),
    and the nominal robot, all with the tremor and sensors of ``seed``; the change of each
    metric from the nominal robot is set beside the fit's (:func:`sensitivity`).  Sensor
    errors get no such check (their draws are not an option of the runs).

    Returns
    -------
    DataFrame
        One row per (metric, deviation) checked: ``metric``, ``deviation``, ``rank``,
        ``oat_plus``, ``oat_minus`` (the runs' changes), ``fit_plus``, ``fit_minus`` and their
        ``_ci``, and ``error`` (a failed run's error, else empty).
    """
    from distributed import as_completed

    metrics = list(metrics) if metrics is not None else sorted(set(sens["metric"]))
    top_rows = _robot_top(sens, metrics, top)
    chosen = _oat_choice(top_rows)
    runs: dict[tuple[str, float], np.ndarray] = {("", 0.0): np.zeros(N_DRAWS)}
    for dev in chosen:
        for sign in (1.0, -1.0):
            draws = np.zeros(N_DRAWS)
            draws[DEVIATION_NAMES.index(dev)] = sign
            runs[(dev, sign)] = draws
    futures = {
        client.submit(_task, job, seed, options, {"draws": d}, retries=1, pure=False): k
        for k, d in runs.items()
    }
    got: dict[tuple[str, float], dict] = {}
    errors: dict[tuple[str, float], str] = {}
    for fut in as_completed(futures):
        if fut.status == "finished":
            got[futures[fut]] = fut.result()
        else:
            errors[futures[fut]] = _error_text(fut)
    rows = []
    base = got.get(("", 0.0), {})
    for r in top_rows[top_rows["deviation"].isin(chosen)].itertuples():
        plus, minus = got.get((r.deviation, 1.0), {}), got.get((r.deviation, -1.0), {})
        keys = (("", 0.0), (r.deviation, 1.0), (r.deviation, -1.0))
        err = [errors[k] for k in keys if k in errors]
        rows.append(
            {"metric": r.metric, "deviation": r.deviation, "rank": r.rank,
             "oat_plus": plus.get(r.metric, math.nan) - base.get(r.metric, math.nan),
             "oat_minus": minus.get(r.metric, math.nan) - base.get(r.metric, math.nan),
             "fit_plus": r.fit_plus, "fit_plus_ci": r.fit_plus_ci,
             "fit_minus": r.fit_minus, "fit_minus_ci": r.fit_minus_ci,
             "error": "; ".join(err)}
        )  # fmt: skip
    return pd.DataFrame(rows, columns=OAT_COLUMNS)


# ---------------------------------------------------------------------------------------------
# the whole study


@dataclass(frozen=True)
class StudyResult:
    """A study run and its aggregates (:func:`study`)."""

    run: StudyRun
    summary: pd.DataFrame  #: :func:`summarise`
    sensitivity: pd.DataFrame  #: :func:`sensitivity`
    one_at_a_time: pd.DataFrame  #: :func:`one_at_a_time`
    paths: dict[str, Path]  #: every file written, by name


def _write_frame(frame: pd.DataFrame, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if path.suffix == ".parquet":
            frame.to_parquet(tmp, index=False)
        else:
            frame.to_csv(tmp, index=False)
        os.replace(tmp, path)
    except BaseException:  # also Ctrl-C: no temporary left either
        tmp.unlink(missing_ok=True)
        raise


def _meta(run: StudyRun, options: StudyOptions, extra: Mapping[str, object]) -> dict:
    t = run.table
    changed = {
        f.name: getattr(options.tolerances, f.name)
        for f in dataclasses.fields(Tolerances)
        if getattr(options.tolerances, f.name) != getattr(SPEC_TOLERANCES, f.name)
    }
    seeds = run.seeds
    span = f"{seeds[0]}:{seeds[-1] + 1}" if seeds == tuple(range(seeds[0], seeds[-1] + 1)) else ""
    meta = {
        "seeds": f"{span} ({len(seeds)})" if span else str(len(seeds)),
        "done": f"{len(t)} ({run.skipped} from an earlier run)",
        "failed": len(run.failures),
        "interrupted": "yes: a partial result" if run.interrupted else "no",
        "estimators": options.estimators,
        "tolerances": "spec §6" + (f", except {changed}" if changed else ""),
        "duration per experiment": f"{options.duration:g} s",
        "wall time of this run's tasks": f"{run.wall_s:.1f} s",
    }
    if len(t):
        w = t["wall_s"].to_numpy(dtype=float)
        meta["task wall time"] = f"median {np.median(w):.2f} s, max {w.max():.2f} s"
        meta["workers"] = ", ".join(f"{k} ({v})" for k, v in t["worker"].value_counts().items())
    return {**meta, **extra}


def study(
    client: Any,
    seeds: Sequence[int],
    out: str | Path,
    options: StudyOptions,
    *,
    check_top: int = 1,
    job: Callable[..., dict] = run_seed,
    progress: Callable[[int, int, str], object] | None = None,
    meta: Mapping[str, object] | None = None,
    into: str | Path | None = None,
) -> StudyResult:
    """Run a study and write everything: :func:`run_study`, then the aggregates.

    Writes, under ``out``: ``seeds/`` (:func:`run_study`), ``per_seed.parquet``,
    ``summary.csv`` (:func:`summarise`), ``sensitivity.csv``, ``one_at_a_time.csv`` (the
    check of the ``check_top`` robot deviations of each metric with a target, with the
    tremor and sensors of the first seed; 0 or an interrupted run: none), ``failures.csv``,
    and :func:`uhp.experiments.study_report.write_study_report`'s ``summary.md``, figures and
    ``study.html``; ``meta`` is added to the run's description there.  ``into``: the
    directory the aggregates are written to instead (``seeds/`` stays under ``out``; ``uhp
    study`` writes them beside and renames them in when all are whole).
    """
    from .study_report import write_study_report

    out = Path(out)
    run = run_study(client, seeds, out, options, job=job, progress=progress)
    summary = summarise(run.table)
    sens = sensitivity(run.table, deviation_band(options))
    oat = pd.DataFrame(columns=OAT_COLUMNS)
    if check_top > 0 and len(sens) and not run.interrupted:
        try:
            oat = one_at_a_time(
                client, options, sens, run.seeds[0], top=check_top, job=job,
                metrics=headline_metrics(run.table),
            )  # fmt: skip
        except KeyboardInterrupt:
            run = dataclasses.replace(run, interrupted=True)
    into = out if into is None else Path(into)
    paths = {name: into / name for name in ("per_seed.parquet", "summary.csv", "sensitivity.csv",
             "one_at_a_time.csv", "failures.csv")}  # fmt: skip
    _write_frame(run.table, paths["per_seed.parquet"])
    _write_frame(summary, paths["summary.csv"])
    _write_frame(sens, paths["sensitivity.csv"])
    _write_frame(oat, paths["one_at_a_time.csv"])
    failures = pd.DataFrame(sorted(run.failures.items()), columns=["seed", "error"])
    _write_frame(failures, paths["failures.csv"])
    described = _meta(run, options, meta or {})
    paths.update(write_study_report(into, run.table, summary, sens, oat, run.failures, described))
    return StudyResult(run, summary, sens, oat, paths)
