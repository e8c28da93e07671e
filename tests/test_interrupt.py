"""Outputs are never half-written: every verb that writes, interrupted by SIGINT or SIGTERM while
it runs, ends with the one line ``interrupted: OUT not written`` on stderr and exit status 130 or
143, leaves nothing at OUT (a file already there as it was) and no temporary; a normal run leaves
OUT and nothing else.

Each verb runs as ``python -m uhp`` in a subprocess, and the signal lands in one of two ways:

* mid-write, for every verb: a ``sitecustomize`` put on the subprocess's path (:data:`PAUSE`)
  holds the verb just after it opened the K-th file it writes in its directory (its temporary,
  or a file in a temporary directory; where a verb writes its target in place, the target)
  until the signal comes.  Without it a fast verb (``export-mjcf`` writes in microseconds)
  would be done before any signal;
* as it comes, where a run lasts: ``estimate`` of a 600 000-row Parquet once its temporary is
  being written in chunks (the signal lands in Numba kernels, pandas or pyarrow), ``validate``
  while its experiments run, ``control`` and ``study`` while their tasks run.

The command under test is the ``uhp`` imported here (``PYTHONPATH=.../src pytest ...`` picks
which source tree).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

import uhp
from uhp.logs.files import example_log

#: The source tree of the ``uhp`` under test, for the subprocesses.
SRC = str(Path(uhp.__file__).resolve().parents[1])
#: Longest wait for a subprocess to reach the point to interrupt, or to end [s] (a loaded
#: machine; a run that gets there takes seconds).
TIMEOUT = 600.0

#: ``sitecustomize`` of the subprocesses that pause: with ``UHP_TEST_PAUSE=MARKER|K|REGEX`` the
#: K-th file opened for writing whose absolute path matches REGEX is opened (so created, or
#: truncated), then MARKER is created and the process sleeps: the signal lands there.
PAUSE = """
import builtins, io, os, pathlib, re, time

_spec = os.environ.get("UHP_TEST_PAUSE")
if _spec:
    _marker, _k, _match = _spec.split("|", 2)
    _left = [int(_k)]
    _open = builtins.open

    def _paused_open(file, mode="r", *args, **kwargs):
        f = _open(file, mode, *args, **kwargs)
        if (
            isinstance(file, (str, os.PathLike))
            and any(c in mode for c in "wax+")
            and re.search(_match, os.path.abspath(file))
        ):
            _left[0] -= 1
            if _left[0] == 0:
                try:
                    pathlib.Path(_marker).touch()
                    time.sleep(600)
                except BaseException:
                    f.close()
                    raise
        return f

    builtins.open = io.open = _paused_open
"""

#: A progress bar's line on stderr (``\\r``-separated redraws), which may precede the one line.
_BAR = re.compile(r"(\r*\[[#.]{24}\] \d+/\d+ [^\r]*)+\r*")


# ---------------------------------------------------------------------------------------------
# running a verb


def _env(**extra: str) -> dict[str, str]:
    path = os.pathsep.join(p for p in (SRC, os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, **extra}


def _default_signals() -> None:
    # as a terminal's shell starts a command: SIGINT and SIGTERM not ignored (a test run in the
    # background of a shell would hand SIGINT down ignored)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _start(cwd: Path, argv: list[str], env: dict[str, str]) -> subprocess.Popen:
    out, err = (open(cwd.parent / f"{cwd.name}.{s}", "w") for s in ("stdout", "stderr"))
    with out, err:
        return subprocess.Popen(
            [sys.executable, "-m", "uhp", *argv], cwd=cwd, env=env, stdout=out, stderr=err,
            preexec_fn=_default_signals,
        )  # fmt: skip


def _output(cwd: Path, proc: subprocess.Popen) -> tuple[int, str, str]:
    try:
        proc.wait(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    read = [(cwd.parent / f"{cwd.name}.{s}").read_text() for s in ("stdout", "stderr")]
    return proc.returncode, read[0], read[1]


def _interrupt(
    cwd: Path, argv: list[str], sig: int, ready: Callable[[], bool], env: dict[str, str],
    delay: float = 0.0,
) -> tuple[int, str, str]:  # fmt: skip
    """Run ``uhp argv`` in ``cwd``; once ``ready()`` (and ``delay`` seconds more), send ``sig``;
    return the exit status, stdout and stderr."""
    proc = _start(cwd, argv, env)
    deadline = time.monotonic() + TIMEOUT
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            code, out, err = _output(cwd, proc)
            pytest.fail(f"uhp {' '.join(argv)} ended ({code}) before the signal:\n{out}\n{err}")
        time.sleep(0.01)
    time.sleep(delay)
    proc.send_signal(sig)
    return _output(cwd, proc)


def _paused(
    cwd: Path, argv: list[str], sig: int, k: int = 1, match: str = "", **env: str
) -> tuple[int, str, str]:
    """:func:`_interrupt` in the middle of writing the ``k``-th file that the verb writes in
    ``cwd`` (:data:`PAUSE`; ``match``: of those whose path in ``cwd`` matches it)."""
    shim = cwd.parent / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(PAUSE)
    marker = cwd.parent / f"{cwd.name}.paused"
    marker.unlink(missing_ok=True)
    where = re.escape(f"{cwd.resolve()}{os.sep}") + match
    env = _env(UHP_TEST_PAUSE=f"{marker}|{k}|{where}", **env)
    env["PYTHONPATH"] = os.pathsep.join([str(shim), env["PYTHONPATH"]])
    return _interrupt(cwd, argv, sig, marker.exists, env)


def _run(cwd: Path, argv: list[str]) -> tuple[int, str, str]:
    return _output(cwd, _start(cwd, argv, _env()))


def snapshot(root: Path) -> dict[str, str | None]:
    """Every file (its content's hash) and directory (None) under ``root``, hidden ones too."""
    found: dict[str, str | None] = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        found[rel] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    return found


def assert_interrupted(result: tuple[int, str, str], sig: int, out: str, note: str = "") -> None:
    """Exit 128 + sig, and stderr is the one line (after a progress bar, if one was drawn)."""
    code, stdout, stderr = result
    line = f"interrupted: {out} not written" + (f" ({note})" if note else "")
    lines = [ln for ln in stderr.split("\n") if ln and not _BAR.fullmatch(ln)]
    assert (code, lines) == (128 + sig, [line]), f"{code}\n{stderr}\n{stdout}"


def _old(cwd: Path, out: str, directory: bool) -> None:
    """An earlier OUT: a file, or a directory with a file of the verb's and one of the user's."""
    if directory:
        (cwd / out).mkdir()
        (cwd / out / "table.md").write_text("an earlier run's\n")
        (cwd / out / "uhp_estimator.h").write_text("an earlier run's\n")
        (cwd / out / "mine.txt").write_text("the user's own\n")
    else:
        (cwd / out).write_text("an earlier run's\n")


# ---------------------------------------------------------------------------------------------
# the verbs


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """Two locked-Pantograph logs (identify) and a 600 000-row Parquet log (estimate)."""
    d = tmp_path_factory.mktemp("inputs")
    for n in (1, 2):  # as tests/test_cli_identify.py: the second validates the first's fit
        argv = ["simulate", "excite-motor", "--duration", "12", "--out", f"motor{n}.parquet",
                "--noise-seed", str(n)]  # fmt: skip
        code, out, err = _run(d, argv)
        assert code == 0, out + err
    with example_log() as path:  # 10 s at 100 Hz of a 0.2 Hz circle: periodic
        one = pd.read_csv(path).drop(columns="note")
    one = one[one["t"] < 10.0 - 1e-9]
    big = pd.concat([one.assign(t=one["t"] + 10.0 * k) for k in range(600)], ignore_index=True)
    big.to_parquet(d / "big.parquet", index=False)
    return d


def _workdir(tmp_path: Path, inputs: Path, *names: str) -> Path:
    cwd = tmp_path / "run"
    cwd.mkdir()
    for name in names:
        (cwd / name).symlink_to(inputs / name)
    return cwd


#: Verb -> (argv, OUT, a directory, inputs, the K of :data:`PAUSE`): each writes OUT in the
#: current directory; K picks a file in the middle of a directory's.
FAST = {
    "estimate": (["estimate", "--example", "-o", "est.csv"], "est.csv", False, (), 1),
    "simulate": (["simulate", "kinematics", "--duration", "1", "--out", "sim.csv"], "sim.csv",
                 False, (), 1),
    "identify": (["identify", "motor1.parquet", "motor2.parquet", "--what", "motor", "-o",
                  "id.toml"], "id.toml", False, ("motor1.parquet", "motor2.parquet"), 1),
    "export-mjcf": (["export-mjcf", "uhp.xml"], "uhp.xml", False, (), 1),
    "export-c": (["export-c", "csrc"], "csrc", True, (), 2),
}  # fmt: skip
SLOW = {
    "validate": (["validate", "--no-identify", "--duration", "2", "--out", "val"], "val", True,
                 (), 3),
    "control": (["control", "--exercise", "guidance", "--feedback", "virtual", "--no-identify",
                 "--out", "ctl"], "ctl", True, (), 3),
}  # fmt: skip
# the nominal set (a second per seed; the protocol is what the seeds run, not how a study is
# interrupted, tests/test_study.py)
STUDY = ["study", "--seeds", "0:2", "--duration", "2", "--workers", "1", "--check-top", "0",
         "--no-identify"]  # fmt: skip


def _sigint_mid_write_then_an_earlier_out(case, inputs, tmp_path) -> tuple[Path, list, str, int]:
    """SIGINT in the middle of writing the ``k``-th file with no OUT yet: the one line, the exit
    status, the directory as it was; then an earlier OUT put in place.  Return ``cwd, argv,
    out, k``."""
    argv, out, directory, needs, k = case
    cwd = _workdir(tmp_path, inputs, *needs)
    before = snapshot(cwd)
    assert_interrupted(_paused(cwd, argv, signal.SIGINT, k), signal.SIGINT, out)
    assert snapshot(cwd) == before
    _old(cwd, out, directory)
    return cwd, argv, out, k


@pytest.mark.parametrize("verb", sorted(FAST))
def test_a_fast_verb_interrupted_mid_write_writes_nothing(verb, inputs, tmp_path):
    """SIGINT with no OUT yet, SIGTERM over an earlier OUT: the one line, the exit status, and
    the directory as it was before the run (no OUT, the earlier one unchanged, no temporary)."""
    cwd, argv, out, k = _sigint_mid_write_then_an_earlier_out(FAST[verb], inputs, tmp_path)
    before = snapshot(cwd)
    assert_interrupted(_paused(cwd, argv, signal.SIGTERM, k), signal.SIGTERM, out)
    assert snapshot(cwd) == before


@pytest.mark.parametrize("verb", sorted(FAST))
def test_a_normal_run_leaves_only_its_output(verb, inputs, tmp_path):
    """Over an earlier OUT: replaced (a directory's own other files kept), nothing else left."""
    argv, out, directory, needs, _ = FAST[verb]
    cwd = _workdir(tmp_path, inputs, *needs)
    _old(cwd, out, directory)
    before = snapshot(cwd)
    code, stdout, stderr = _run(cwd, argv)
    assert code == 0 and not stderr.strip(" \r\n"), stdout + stderr
    after = snapshot(cwd)
    new = {p for p in after if p not in before or after[p] != before[p]}
    if directory:
        assert new and all(p.startswith(f"{out}/") for p in new), new
        assert after[f"{out}/mine.txt"] == before[f"{out}/mine.txt"]
        assert f"{out}/table.md" not in new  # export-c writes no table: the earlier one stays
    else:
        assert new == {out}
    assert not [p for p in after if ".partial-" in p]


def test_estimate_interrupted_mid_run_in_compiled_code(inputs, tmp_path):
    """A 600 000-row Parquet, interrupted while its chunks are estimated and written (Numba,
    pandas, pyarrow: a SystemError or a writer's error must not stand for the interruption)."""
    cwd = _workdir(tmp_path, inputs, "big.parquet")
    argv = ["estimate", "big.parquet", "-o", "est.parquet"]
    # (its temporary is being written; or, where the output is written in place, the output)
    writing = lambda: any(cwd.glob(".est.partial-*")) or (cwd / "est.parquet").exists()  # noqa: E731
    before = snapshot(cwd)
    # (short delays: on a quiet machine the 600 000 rows are written within a second)
    for sig, delay in ((signal.SIGINT, 0.1), (signal.SIGTERM, 0.2)):
        result = _interrupt(cwd, argv, sig, writing, _env(), delay=delay)
        assert_interrupted(result, sig, "est.parquet")
        assert snapshot(cwd) == before


@pytest.mark.slow
@pytest.mark.parametrize("verb", sorted(SLOW))
def test_validate_and_control_interrupted_mid_write_and_mid_run(verb, inputs, tmp_path):
    """Mid-write (SIGINT, no OUT yet), and while the twin runs (SIGTERM over an earlier OUT)."""
    cwd, argv, out, _ = _sigint_mid_write_then_an_earlier_out(SLOW[verb], inputs, tmp_path)
    before = snapshot(cwd)
    stderr = cwd.parent / f"{cwd.name}.stderr"
    running = lambda: "[" in stderr.read_text()  # noqa: E731  (the progress bar is drawn)
    result = _interrupt(cwd, argv, signal.SIGTERM, running, _env(), delay=0.5)
    assert_interrupted(result, signal.SIGTERM, out)
    assert snapshot(cwd) == before


def _seed_files(cwd: Path) -> dict[str, str | None]:
    return {p: h for p, h in snapshot(cwd).items() if p.startswith("st/seeds/")}


@pytest.mark.slow
def test_study_interrupted_keeps_whole_seeds_and_writes_no_aggregates(inputs, tmp_path):
    """While its seeds run (SIGINT) and while its aggregates are written (SIGTERM): the one
    line, no aggregate under its name, no temporary; the seeds done kept, each a whole file; the
    rerun completes them."""
    cwd = _workdir(tmp_path, inputs)
    argv = [*STUDY, "--seeds", "0:20", "--out", "st"]
    note = "the seeds done are kept in st/seeds/: rerun to resume"
    done = lambda: any((cwd / "st" / "seeds").glob("seed_*.json"))  # noqa: E731
    # (Dask's warning that another cluster on this machine has its dashboard's port is not ours)
    env = _env(PYTHONWARNINGS="ignore::UserWarning:distributed.node")
    assert_interrupted(_interrupt(cwd, argv, signal.SIGINT, done, env), signal.SIGINT, "st", note)
    left = snapshot(cwd)
    assert set(left) == {"st", "st/study.json", "st/seeds", *_seed_files(cwd)}, left
    seeds = [json.loads((cwd / p).read_text()) for p in _seed_files(cwd)]
    assert 1 <= len(seeds) < 20 and all("seed" in s for s in seeds)
    argv = [*STUDY, "--out", "st"]  # seeds 0:2, of which some are done; paused mid-aggregates
    aggregates = r"(st|\.st\.partial-\d+)/(?!seeds/|\.?study\.json)"  # not the seeds' files
    result = _paused(cwd, argv, signal.SIGTERM, 1, aggregates, PYTHONWARNINGS=env["PYTHONWARNINGS"])
    assert_interrupted(result, signal.SIGTERM, "st", note)
    assert {p for p in snapshot(cwd) if not p.startswith("st/seeds/")} == {
        "st",
        "st/study.json",
        "st/seeds",
    }
    code, stdout, stderr = _run(cwd, argv)
    assert code == 0, stdout + stderr
    assert list(pd.read_parquet(cwd / "st" / "per_seed.parquet")["seed"]) == [0, 1]
    assert not [p for p in snapshot(cwd) if ".partial-" in p or p.endswith(".tmp")]


# ---------------------------------------------------------------------------------------------
# how an interruption may surface (in this process: a verb stood in by monkeypatch)


def _verb_interrupted_then(tmp_path, monkeypatch, capsys, then: Callable[[], None]):
    """``uhp estimate -o OUT`` whose handler writes half of OUT, takes a SIGINT whose exception
    a library swallows, then does ``then()``; return main's status and stderr."""
    import uhp.cli.estimate as verb
    from uhp.cli import main
    from uhp.cli.common import output_file

    def cmd(args):
        out = output_file(args.output)
        with out as path:
            path.write_text("half of it")
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)  # the handler raises in here
            except KeyboardInterrupt:
                pass  # swallowed, as a library's cleanup might
            then()
        return 0

    monkeypatch.setattr(verb, "cmd_estimate", cmd)
    (tmp_path / "old.csv").write_text("an earlier run's\n")
    # main keeps a SIGINT that the process inherited as ignored (nohup, a background job, as a
    # CI runner may start the suite); this test is about a SIGINT that is delivered
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code = main(["estimate", "--example", "-o", str(tmp_path / "old.csv")])
    finally:
        signal.signal(signal.SIGINT, inherited)
    return code, capsys.readouterr().err


def test_an_interruption_that_surfaces_as_another_error_is_the_interruption(
    tmp_path, monkeypatch, capsys
):
    """A SystemError (Numba's dispatcher: "returned a result with an exception set") or a
    writer's OSError after the signal: the one line and 130, not a traceback or an error."""
    for error in (SystemError("CPUDispatcher(<f>) returned a result with an exception set"),
                  OSError("Only 0 out of 75 columns are initialized")):  # fmt: skip

        def fail(error=error):
            raise error

        code, err = _verb_interrupted_then(tmp_path, monkeypatch, capsys, fail)
        assert (code, err) == (130, f"interrupted: {tmp_path / 'old.csv'} not written\n")
        assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]
        assert (tmp_path / "old.csv").read_text() == "an earlier run's\n"


def test_nothing_is_renamed_after_a_signal_whose_exception_was_swallowed(
    tmp_path, monkeypatch, capsys
):
    code, err = _verb_interrupted_then(tmp_path, monkeypatch, capsys, lambda: None)
    assert (code, err) == (130, f"interrupted: {tmp_path / 'old.csv'} not written\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]
    assert (tmp_path / "old.csv").read_text() == "an earlier run's\n"
