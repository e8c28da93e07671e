"""uhp.experiments.study: tolerance files, the per-seed job, the aggregation, and the study on Dask
(local cluster and an external scheduler with ``dask scheduler`` / ``dask worker``): resume, a
failing task, Ctrl-C-free bookkeeping and bit-for-bit equality of the seeds' results."""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uhp.cli import main
from uhp.experiments import protocol, study
from uhp.experiments.study_report import summary_markdown
from uhp.experiments.validation import run_all
from uhp.model.tolerances import DEVIATION_NAMES, SPEC_TOLERANCES, Tolerances
from uhp.twin.scenarios import EXPERIMENTS

# the scheduler's HTTP server (no dashboard) tries 8787 on 127.0.0.1 first, then any free port
pytestmark = pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
SRC = str(Path(study.__file__).resolve().parents[1])
SHORT = 1.0  # [s] per experiment: the metrics are defined (EDGE is 0.5 * the 0.1 s span)
# the nominal set (--no-identify): a second per seed; the protocol (the default) is tested
# on one seed below (about 8 s of CPU per seed, and 1 s experiments do not shorten its logs)
OPTIONS = study.StudyOptions(duration=SHORT, identify=False)


# ---------------------------------------------------------------------------------------------
# tolerance files


def test_tolerance_file_overrides_fields(tmp_path):
    path = tmp_path / "tight.toml"
    path.write_text("[tolerances]\nlength = 0.0001\nk_t = 0.01\n")
    tol = study.load_tolerances(path)
    assert tol.length == 1e-4 and tol.k_t == 0.01
    assert tol.k_S == SPEC_TOLERANCES.k_S and tol.joint_damping == SPEC_TOLERANCES.joint_damping


@pytest.mark.parametrize(
    ("text", "cause"),
    [
        ("[tolerances]\nlenght = 0.001\n", "lenght: unknown"),
        ("[tolerances]\nlength = 'big'\n", "not a number"),
        ("[tolerances]\nk_t = 1.5\n", "must be < 1"),
        ("[tolerances]\nlength = -1e-3\n", "must be finite and >= 0"),
        ("[tol]\nlength = 1e-3\n", "[tolerances]"),
        ("length = = 1", "not a TOML file"),
    ],
)
def test_bad_tolerance_files_name_file_and_cause(tmp_path, text, cause):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        study.load_tolerances(path)
    assert str(path) in str(info.value) and cause in str(info.value)


def test_scaled_tolerances_keep_the_damping():
    tol = study.scale_tolerances(0.5)
    assert tol.length == 0.5 * SPEC_TOLERANCES.length and tol.k_t == 0.5 * SPEC_TOLERANCES.k_t
    assert tol.joint_damping == SPEC_TOLERANCES.joint_damping
    with pytest.raises(ValueError, match="k_S must be < 1"):
        study.scale_tolerances(100.0)


# ---------------------------------------------------------------------------------------------
# the per-seed job


def _assert_metrics_equal(row: dict, results: dict) -> None:
    for name, r in results.items():
        for key, values in r.metrics.items():
            for against in ("reference", "truth"):
                got, want = row[f"{name}.{key}.{against}"], values[against]
                assert got == want or (math.isnan(got) and math.isnan(want)), (name, key)


def test_run_seed_no_identify_is_what_validate_no_identify_runs():
    """Bit for bit the metrics of run_all (``uhp validate --no-identify --truth-seed 4``)."""
    row = study.run_seed(4, OPTIONS)
    _assert_metrics_equal(row, run_all(OPTIONS.params, 4, duration=SHORT))
    devs = [k for k in row if k.startswith("dev_")]
    assert devs[: len(DEVIATION_NAMES)] == [f"dev_{n}" for n in DEVIATION_NAMES]
    assert len(devs) == len(DEVIATION_NAMES) + len(EXPERIMENTS) * len(study.SENSOR_ERROR_NAMES)
    assert abs(row["dev_k_t"]) <= SPEC_TOLERANCES.k_t and row["dev_k_t"] != 0.0


def test_run_seed_by_default_is_what_validate_runs(monkeypatch):
    """The default task is the protocol: bit for bit the identified set's metrics of
    ``run_protocol`` (``uhp validate --truth-seed 2``), not the nominal set's.  The protocol's
    identification (8 s of CPU) runs once: the second call must get the same inputs
    (the prior, the truth robot, the seed) and is given the first call's result."""
    calls = []
    identify = protocol.identify_on_twin

    def once(p, robot, seed=0):
        if calls:
            assert (p, robot.params, seed) == calls[0][:3]
            return calls[0][3]
        calls.append((p, robot.params, seed, identify(p, robot, seed)))
        return calls[0][3]

    monkeypatch.setattr(protocol, "identify_on_twin", once)
    options = study.StudyOptions(duration=SHORT)
    assert options.identify and "identifies" in options.estimators
    row = study.run_seed(2, options)
    res = protocol.run_protocol(options.params, 2, duration=SHORT)
    assert len(calls) == 1 and res.identification is calls[0][3]
    _assert_metrics_equal(row, res.identified)
    nominal = study.run_seed(2, OPTIONS)
    _assert_metrics_equal(nominal, res.nominal)
    # the two sets' metrics differ (so the equalities above tell them apart)
    assert all(
        row[f"whole.{k}.truth"] != nominal[f"whole.{k}.truth"] for k in res.nominal["whole"].metrics
    )
    assert {k: v for k, v in row.items() if k.startswith("dev_")} == {
        k: v for k, v in nominal.items() if k.startswith("dev_")
    }


def test_tolerances_reach_the_robot():
    """With every band zero the metrics are the nominal robot's: the option is threaded."""
    zero = Tolerances(**{f: 0.0 for f in Tolerances.__dataclass_fields__})
    row = study.run_seed(4, study.StudyOptions(tolerances=zero, duration=SHORT, identify=False))
    assert all(row[f"dev_{n}"] == 0.0 for n in DEVIATION_NAMES)
    base = run_all(OPTIONS.params, 4, duration=SHORT, tolerances=zero)
    assert row["whole.P_Cn.max.truth"] == base["whole"].metrics["P_Cn.max"]["truth"]
    assert row["whole.P_Cn.max.truth"] != study.run_seed(4, OPTIONS)["whole.P_Cn.max.truth"]


# ---------------------------------------------------------------------------------------------
# aggregation, on tables made up so that the answer is known


def _made_up(n: int = 400, seed: int = 1) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    table = pd.DataFrame({"seed": np.arange(n)})
    for name in DEVIATION_NAMES[:6] + ("k_t",):
        table[f"dev_{name}"] = rng.uniform(-1, 1, n)
    table["dev_kinematics_incl_bias_x"] = rng.uniform(-1, 1, n)
    noise = 0.01 * rng.standard_normal(n)
    # signed in k_t, V-shaped in l3, its own sensor error: three known drivers
    table["drive.F_S.mean.reference"] = 2.0 + 0.5 * table["dev_k_t"] + noise
    table["drive.F_S.mean.truth"] = 1.0 + 0.8 * table["dev_l3"].abs() + noise
    table["kinematics.P_Cn.mean.reference"] = 2e-3 + 1e-3 * table["dev_kinematics_incl_bias_x"]
    table["kinematics.P_Cn.mean.truth"] = np.where(np.arange(n) % 10 == 0, np.nan, 4e-3)
    return table


def test_summary_statistics_and_pass_rates():
    table = _made_up()
    s = study.summarise(table).set_index(["experiment", "metric", "against"])
    v = table["drive.F_S.mean.reference"].to_numpy()
    row = s.loc[("drive", "F_S.mean", "reference")]
    assert row["median"] == pytest.approx(np.median(v)) and row["worst"] == v.max()
    assert row["p95"] == pytest.approx(np.percentile(v, 95))
    assert row["pass_rate"] == pytest.approx(np.mean(v < 2.0)) and row["in_paper"]
    mm = s.loc[("kinematics", "P_Cn.mean", "truth")]
    # shown in mm; the missing values (a tenth) count as not passing the 3 mm figure
    assert mm["unit"] == "mm" and mm["median"] == pytest.approx(4.0) and mm["n"] == 360
    assert mm["pass_rate"] == 0.0


def test_sensitivity_finds_the_drivers_with_intervals():
    table = _made_up()
    bands = {c: 1.0 for c in table.columns if c.startswith("dev_")}
    sens = study.sensitivity(table, bands)
    top = sens[sens["rank"] == 1].set_index("metric")
    assert top.loc["drive.F_S.mean.reference", "deviation"] == "k_t"
    assert top.loc["drive.F_S.mean.truth", "deviation"] == "l3"
    assert top.loc["kinematics.P_Cn.mean.reference", "deviation"] == "kinematics_incl_bias_x"
    # another experiment's sensor error is not a candidate for the drive's metric
    assert not (
        sens["metric"].str.startswith("drive") & sens["deviation"].str.contains("incl")
    ).any()
    k = top.loc["drive.F_S.mean.reference"]
    sd = table["dev_k_t"].std(ddof=1)
    assert k["signed_lo"] < 0.5 * sd < k["signed_hi"]  # per SD of the deviation
    assert k["magnitude_lo"] < 0.0 < k["magnitude_hi"]
    assert k["fit_plus"] == pytest.approx(0.5, abs=3 * k["fit_plus_ci"] + 1e-3)
    v = top.loc["drive.F_S.mean.truth"]
    assert v["signed_lo"] < 0.0 < v["signed_hi"] and v["magnitude_lo"] > 0.0
    assert v["fit_plus"] == pytest.approx(0.8, abs=0.02) and v["fit_minus"] == pytest.approx(
        0.8, abs=0.02
    )


def test_sensitivity_reports_aliased_deviations():
    table = _made_up()
    table["dev_l4"] = 0.5 * table["dev_l3"]  # proportional: indistinguishable
    sens = study.sensitivity(table, {})
    row = sens[(sens["metric"] == "drive.F_S.mean.truth") & (sens["deviation"] == "l3")]
    assert row["aliases"].iloc[0] == "l4"


# ---------------------------------------------------------------------------------------------
# on a local Dask cluster


@pytest.fixture(scope="module")
def client():
    with study.open_client(workers=2) as c:
        yield c


def fake_job(seed: int, options: study.StudyOptions, *, draws=None) -> dict:
    """A cheap stand-in for run_seed: a row whose values the seed fixes."""
    return {"kinematics.P_Cn.mean.reference": 1e-3 * (1 + seed % 4), "dev_l3": 0.1 * seed}


def failing_job(seed: int, options: study.StudyOptions, *, draws=None) -> dict:
    if seed == 2:
        raise RuntimeError(f"injected failure for seed {seed}")
    return fake_job(seed, options)


def flaky_job(seed: int, options: study.StudyOptions, *, marker: str, draws=None) -> dict:
    """Fails the first time it runs for each seed (a file marks the attempt)."""
    mark = Path(marker) / f"tried_{seed}"
    if not mark.exists():
        mark.write_text("")
        raise OSError(f"transient failure for seed {seed}")
    return fake_job(seed, options)


def refuse_job(seed: int, options: study.StudyOptions, *, draws=None) -> dict:
    if seed < 3:
        raise AssertionError(f"seed {seed} was done and must not run again")
    return fake_job(seed, options)


def test_failed_task_is_retried_once_then_reported(client, tmp_path):
    res = study.study(client, range(5), tmp_path, OPTIONS, job=failing_job, check_top=0)
    assert res.run.failures == {2: "RuntimeError: injected failure for seed 2"}
    assert list(res.run.table["seed"]) == [0, 1, 3, 4]
    md = (tmp_path / "summary.md").read_text()
    assert "injected failure for seed 2" in md
    assert f"| estimators | {OPTIONS.estimators} |" in md and "no identification" in md
    assert "injected failure" in (tmp_path / "study.html").read_text()
    assert pd.read_csv(tmp_path / "failures.csv")["seed"].tolist() == [2]
    # a transient failure is retried, and the retry's result kept
    marker = tmp_path / "marks"
    marker.mkdir()
    job = functools.partial(flaky_job, marker=str(marker))
    res = study.study(client, range(2), tmp_path / "flaky", OPTIONS, job=job, check_top=0)
    assert res.run.failures == {} and len(res.run.table) == 2


def test_resume_skips_the_seeds_done(client, tmp_path):
    first = study.study(client, range(3), tmp_path, OPTIONS, job=fake_job, check_top=0)
    files = sorted((tmp_path / "seeds").glob("*.json"))
    before = [f.read_bytes() for f in files]
    res = study.study(client, range(6), tmp_path, OPTIONS, job=refuse_job, check_top=0)
    assert res.run.skipped == 3 and res.run.failures == {}
    assert [f.read_bytes() for f in files] == before
    table = pd.read_parquet(tmp_path / "per_seed.parquet")
    assert list(table["seed"]) == list(range(6))
    assert table.iloc[:3]["wall_s"].tolist() == first.run.table["wall_s"].tolist()
    assert not list((tmp_path / "seeds").glob(".*tmp"))  # no temporary file left behind
    # another study's directory is refused: other durations, or the protocol's identified
    # sets where the nominal set's were run
    other = study.StudyOptions(duration=2 * SHORT, identify=False)
    with pytest.raises(ValueError, match="duration differ"):
        study.study(client, range(3), tmp_path, other, job=fake_job)
    with pytest.raises(ValueError, match="identify differ"):
        study.study(client, range(3), tmp_path, study.StudyOptions(duration=SHORT), job=fake_job)


def test_a_failed_seed_is_tried_again_on_resume(client, tmp_path):
    study.study(client, range(4), tmp_path, OPTIONS, job=failing_job, check_top=0)
    assert (tmp_path / "seeds" / "seed_00000002.failed.json").exists()
    res = study.study(client, range(4), tmp_path, OPTIONS, job=fake_job, check_top=0)
    assert res.run.skipped == 3 and res.run.failures == {}
    assert not (tmp_path / "seeds" / "seed_00000002.failed.json").exists()


@pytest.mark.slow
def test_study_end_to_end_local(client, tmp_path):
    """Six real seeds: the per-seed table, the summary, the sensitivities, the check, the
    files; each seed as run_seed gives it in this process."""
    res = study.study(client, range(6), tmp_path, OPTIONS, check_top=1)
    table = pd.read_parquet(tmp_path / "per_seed.parquet")
    assert list(table["seed"]) == list(range(6)) and res.run.failures == {}
    assert {"wall_s", "worker", "dev_l3", "dev_k_S_C", "dev_whole_force_gain_z"} <= set(table)
    assert set(table["worker"]) <= set(client.scheduler_info()["workers"])
    own = study.run_seed(5, OPTIONS)
    assert all(table.loc[5, k] == v for k, v in own.items() if not math.isnan(v))
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert len(summary) == len(study.metric_columns(table))
    assert len(res.sensitivity) and len(res.one_at_a_time)
    assert res.one_at_a_time["error"].fillna("").eq("").all()
    assert np.isfinite(res.one_at_a_time[["oat_plus", "oat_minus"]].to_numpy()).all()
    for name in ("summary.md", "study.html", "figures/histograms.png", "figures/sensitivity.svg"):
        assert (tmp_path / name).stat().st_size > 0
    md = summary_markdown(res.summary, res.sensitivity, res.one_at_a_time, {}, {})
    assert "## One-at-a-time check" in md and "| whole | P_Cn position error, max |" in md


# ---------------------------------------------------------------------------------------------
# on an external cluster started with Dask's own commands


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def external_cluster():
    """A scheduler and two single-threaded workers on 127.0.0.1, named study-w1, study-w2."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]  # Dask's own command, of this interpreter
    procs = [
        subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        for name in ("study-w1", "study-w2"):
            procs.append(
                subprocess.Popen(
                    [
                        *dask,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",  # one process each, so that killing it leaves nothing
                        "--name",
                        name,
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                    ],
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client

        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
            workers = {a: w["name"] for a, w in c.scheduler_info()["workers"].items()}
        yield address, workers
    finally:  # killed: a graceful shutdown takes seconds, and nothing of theirs is kept
        for p in procs:
            p.kill()
            p.wait(timeout=30)


@pytest.mark.slow
def test_external_scheduler_gives_the_same_seeds_bit_for_bit(external_cluster, tmp_path):
    address, workers = external_cluster
    assert sorted(workers.values()) == ["study-w1", "study-w2"]
    common = ["study", "--seeds", "0:3", "--duration", str(SHORT), "--check-top", "0",
              "--no-identify"]  # fmt: skip
    assert main([*common, "--workers", "2", "--out", str(tmp_path / "local")]) == 0
    assert main([*common, "--scheduler", address, "--out", str(tmp_path / "remote")]) == 0
    local = pd.read_parquet(tmp_path / "local" / "per_seed.parquet")
    remote = pd.read_parquet(tmp_path / "remote" / "per_seed.parquet")
    same = [c for c in local.columns if c not in ("wall_s", "worker")]
    assert same == [c for c in remote.columns if c not in ("wall_s", "worker")]
    for c in same:  # bit for bit: the seeds fix everything
        a, b = local[c].to_numpy(), remote[c].to_numpy()
        assert np.array_equal(a, b, equal_nan=True), c
    assert set(remote["worker"]) <= set(workers) and not set(local["worker"]) & set(workers)


@pytest.mark.slow
def test_ctrl_c_keeps_the_seeds_done_and_the_rerun_completes(tmp_path):
    """SIGINT to the command's whole process group, as a terminal's Ctrl-C: exit 130, no
    traceback, the seeds done so far kept in seeds/, no aggregates (nothing partial under their
    names, tests/test_interrupt.py); the rerun does only the rest."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "run"
    argv = ["study", "--seeds", "0:12", "--duration", "5", "--workers", "2", "--out", str(out),
            "--no-identify"]  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "uhp", *argv], env=env, start_new_session=True, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "seeds").glob("seed_*.json"))) < 3:
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and "Traceback" not in err and "interrupted" in err
    assert not (out / "per_seed.parquet").exists() and not (out / "summary.md").exists()
    done = sorted(int(f.stem.split("_")[1]) for f in (out / "seeds").glob("seed_*.json"))
    assert 3 <= len(done) < 12
    assert main([*argv, "--check-top", "0"]) == 0
    table = pd.read_parquet(out / "per_seed.parquet")
    assert list(table["seed"]) == list(range(12))
    assert f"({len(done)} from an earlier run)" in (out / "summary.md").read_text()


# ---------------------------------------------------------------------------------------------
# the command line


@pytest.mark.parametrize(
    ("argv", "status"),
    [
        (["--seeds", "5:2"], 2),
        (["--seeds", "x"], 2),
        (["--seeds", "3"], 2),
        (["--workers", "0"], 2),
        (["--tolerance-scale", "-1"], 1),
        (["--check-top", "-1"], 1),
        (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], 1),
    ],
)
def test_cli_bad_arguments(argv, status, tmp_path, capsys):
    assert main(["study", *argv, "--out", str(tmp_path)]) == status
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("uhp") and "Traceback" not in "\n".join(err)
    if status == 1:
        assert len(err) == 1 and err[0].startswith("uhp: error: ")


def test_cli_identifies_by_default(monkeypatch, tmp_path):
    """``uhp study`` runs the protocol's identified sets unless ``--no-identify``."""
    seen = []

    def stop(client, seeds, out, options, **kwargs):
        seen.append(options)
        raise KeyboardInterrupt  # no tasks: only the options are looked at

    monkeypatch.setattr(study, "open_client", lambda *args: contextlib.nullcontext())
    monkeypatch.setattr(study, "study", stop)
    for extra in ([], ["--no-identify"]):
        assert main(["study", *extra, "--out", str(tmp_path)]) == 130
    assert [o.identify for o in seen] == [True, False]


def test_cli_bad_tolerance_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "tol.toml"
    bad.write_text("[tolerances]\nlength = 'tight'\n")
    assert main(["study", "--tolerances", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "length" in err[0]
    missing = tmp_path / "nope.toml"
    assert main(["study", "--tolerances", str(missing), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(missing) in err[0]


def test_seed_files_are_json_rows(tmp_path, client):
    study.study(client, range(2), tmp_path, OPTIONS, job=fake_job, check_top=0)
    row = json.loads((tmp_path / "seeds" / "seed_00000001.json").read_text())
    assert row["seed"] == 1 and row["dev_l3"] == 0.1 and row["wall_s"] >= 0.0
    assert row["worker"] in client.scheduler_info()["workers"]
