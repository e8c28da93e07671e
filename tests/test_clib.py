"""The generated C library: compiles clean, and equals the Python online estimator."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import NOMINAL, angles, fractions, on_sphere, workspace_xy
from test_online import INPUTS, make_twin_log, spoil
from uhp.cli import main
from uhp.estimators.online import COLUMNS, OnlineEstimator, online_config
from uhp.export import clib
from uhp.export.cestimator import CEstimator, c_sources_for
from uhp.model import drive
from uhp.model.constants import model
from uhp.model.flags import Flag
from uhp.twin.truth import truth_params

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")
STRICT_FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]


@pytest.fixture(scope="module", autouse=True)
def private_cache(tmp_path_factory):
    """Build the libraries into a cache of this module's own, not the user's."""
    mp = pytest.MonkeyPatch()
    mp.setenv("UHP_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """``uhp export-c`` of the nominal set, compiled with the strict flags (``STRICT_FLAGS``)."""
    out = tmp_path_factory.mktemp("export")
    assert main(["export-c", str(out)]) == 0
    lib = out / "libuhp.so"
    cmd = [CC, *STRICT_FLAGS, "-shared", "-fPIC", "-o", str(lib), str(out / "uhp_estimator.c")]
    res = subprocess.run([*cmd, "-lm"], capture_output=True, text=True, check=False)
    assert res.returncode == 0 and not res.stderr, res.stderr
    return out, lib


def test_the_files_compile_without_a_warning_and_need_only_math_h(exported):
    out, _ = exported
    c = (out / "uhp_estimator.c").read_text()
    h = (out / "uhp_estimator.h").read_text()
    includes = [ln for ln in (c + h).splitlines() if ln.startswith("#include")]
    assert includes == ["#include <math.h>", '#include "uhp_estimator.h"']
    assert "malloc" not in c  # no allocation
    # no global state: every file-scope object is const (the rest are functions)
    globals_ = [ln for ln in c.splitlines() if ln.startswith("static") and "(" not in ln]
    assert globals_ and all(ln.startswith("static const ") for ln in globals_), globals_
    assert f"#define UHP_N_OUT {len(COLUMNS)}" in h
    names = ("UHP_OUT_P_CN_X", "UHP_OUT_F_CN_EST_Z", "UHP_OUT_FLAG", "UHP_ABI_VERSION")
    for name in (*names, "UHP_FLAG_NON_FINITE_INPUT", "UHP_FLAG_TIME_GAP", "UHP_PARAMS_SHA256"):
        assert f"#define {name} " in h
    assert f"#define UHP_OUT_FLAG {len(COLUMNS) - 1}" in h


def _compile_and_run(tmp_path, lib_dir, body: str) -> list[str]:
    """Compile ``body`` (after ``stdio.h`` and the header) with the library's source under the
    strict flags, run it, and return the words it printed."""
    prog, exe = tmp_path / "caller.c", tmp_path / "caller"
    prog.write_text('#include <stdio.h>\n#include "uhp_estimator.h"\n' + body)
    src = str(lib_dir / "uhp_estimator.c")
    cmd = [CC, *STRICT_FLAGS, f"-I{lib_dir}", "-o", str(exe), str(prog), src, "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()


def test_a_caller_allocates_the_state_from_the_header_alone(exported, tmp_path):
    # A LabVIEW-like caller: sizeof from the header equals uhp_state_size(); uhp_reset loads
    # the baked-in set; one step of a good sample gives flag 0 after the settling.
    out, _ = exported
    flag, z = _compile_and_run(
        tmp_path, out,
        "int main(void) {\n  uhp_state s; double o[UHP_N_OUT]; int k, f = -1;\n"
        "  if ((int)sizeof(uhp_state) != uhp_state_size()) return 3;\n  uhp_reset(&s);\n"
        "  for (k = 0; k < 200; k++) f = uhp_step(&s, k * 1e-3, 0.0, 0.0, 0.0, 0.0, o);\n"
        '  printf("%d %.17g\\n", f, o[UHP_OUT_P_CN_Z]);\n  return 0;\n}\n',
    )  # fmt: skip
    est = OnlineEstimator(NOMINAL)
    for k in range(200):
        ref = est.step(k * 1e-3, 0.0, 0.0, 0.0, 0.0)
    assert int(flag) == int(ref[-1]) and float(z) == ref[COLUMNS.index("P_Cn_z")]


def _baked(lib_path):
    """The library's own ``uhp_reset`` (baked-in set) through ctypes."""
    lib = ctypes.CDLL(str(lib_path))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.uhp_step.argtypes = [dp, *[ctypes.c_double] * 5, dp]
    lib.uhp_reset.argtypes = [dp]
    s = np.zeros(lib.uhp_state_size() // 8)
    lib.uhp_reset(s.ctypes.data_as(dp))

    def step(row, out):
        lib.uhp_step(s.ctypes.data_as(dp), *row, out.ctypes.data_as(dp))
        return out

    return step


@pytest.mark.parametrize("force", ["momentum", "inverse-dynamics"])
def test_c_equals_python_online_on_a_twin_log_with_bad_rows(twin_log, force, exported):
    log = spoil(twin_log)
    cols = [log[c].to_numpy() for c in INPUTS]
    ref = OnlineEstimator(NOMINAL, force=force).step_many(*cols)
    got = CEstimator(NOMINAL, force=force).step_many(*cols)
    np.testing.assert_array_equal(got, ref)  # the same bits, which is within 1e-12 (1 + |x|)
    if force == "momentum":  # the export's own baked-in set and uhp_reset
        step, out = _baked(exported[1]), np.empty(len(COLUMNS))
        rows = np.array([step(r, out).copy() for r in zip(*cols, strict=True)])
        np.testing.assert_array_equal(rows, ref)


def test_an_identified_set_is_loaded_at_run_time_without_recompiling(twin_log):
    p = truth_params(NOMINAL, 3).params  # another robot's parameters
    cols = [twin_log[c].to_numpy() for c in INPUTS]
    c = CEstimator(p)
    np.testing.assert_array_equal(c.step_many(*cols), OnlineEstimator(p).step_many(*cols))
    assert not np.array_equal(c.step_many(*cols), CEstimator(NOMINAL).step_many(*cols))
    rows = []
    c.reset()
    for r in zip(*cols[:], strict=True):
        rows.append(c.step(*r).copy())
    np.testing.assert_array_equal(np.array(rows), OnlineEstimator(p).step_many(*cols))


def test_set_params_refuses_an_inconsistent_set():
    lib = ctypes.CDLL(str(clib.build(c_sources_for(NOMINAL, online_config(), "test"))))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.uhp_set_params.argtypes = [dp, dp]
    from uhp.estimators import online_kernels as OK

    good = np.concatenate([OK.to_vector(model(NOMINAL)), OK.to_vector(online_config())])
    s = np.zeros(lib.uhp_state_size() // 8)
    assert lib.uhp_set_params(s.ctypes.data_as(dp), good.ctypes.data_as(dp)) == 0
    n_model = OK.to_vector(model(NOMINAL)).size
    for index, value in [(0, np.nan), (n_model, 0.0), (n_model + 1, 0.7), (n_model + 2, 3.0)]:
        bad = good.copy()
        bad[index] = value  # a NaN l1, dt = 0, a gap tolerance of 0.7, an unknown force
        assert lib.uhp_set_params(s.ctypes.data_as(dp), bad.ctypes.data_as(dp)) > 0


def test_the_params_struct_initialiser_compiles_and_is_the_set(tmp_path, capsys):
    p = truth_params(NOMINAL, 5).params
    f = tmp_path / "robot.toml"
    from uhp.model.params import dump_params

    f.write_text(dump_params(p))
    assert main(["export-c", "--params-struct", str(f)]) == 0
    init = capsys.readouterr().out
    out = tmp_path / "lib"
    assert main(["export-c", str(out)]) == 0
    capsys.readouterr()
    text = _compile_and_run(
        tmp_path, out,
        init + "int main(void) {\n"
        "  uhp_state s; double o[UHP_N_OUT]; int k, rc;\n  uhp_reset(&s);\n"
        "  rc = uhp_set_params(&s, &uhp_lab_params);\n  if (rc) return rc;\n"
        "  for (k = 0; k < 3; k++) uhp_step(&s, k * 1e-3, 0.1, -0.2, 0.001, 0.002, o);\n"
        '  printf("%.17g %.17g\\n", o[UHP_OUT_T_A], o[UHP_OUT_P_CN_X]);\n  return 0;\n}\n',
    )  # fmt: skip
    got = [float(v) for v in text]
    est = OnlineEstimator(p)
    for k in range(3):
        ref = est.step(k * 1e-3, 0.1, -0.2, 0.001, 0.002)
    assert got == [ref[COLUMNS.index("T_A")], ref[COLUMNS.index("P_Cn_x")]]


def test_no_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(clib.CLibraryError, match="no C compiler"):
        CEstimator(NOMINAL)


def test_export_c_bad_usage_is_one_line(capsys, tmp_path):
    assert main(["export-c"]) == 1
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["export-c", str(tmp_path), "--params", str(tmp_path / "missing.toml")]) == 1
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def c_estimators() -> dict[str, CEstimator]:
    """One C estimator per force method, for the examples to reset: a construction translates
    the built-in library's sources again (0.5-1 s), a reset only reloads the set."""
    return {force: CEstimator(NOMINAL, force=force) for force in ("momentum", "inverse-dynamics")}


@settings(max_examples=20)
@given(st.lists(st.tuples(fractions, angles), min_size=90, max_size=120), st.integers(0, 99))
def test_c_equals_python_online_over_the_workspace(c_estimators, poses, seed):
    rng = np.random.default_rng(seed)
    P = np.array([on_sphere(NOMINAL, workspace_xy(r, th)) for r, th in poses])
    q_m = rng.uniform(-1.5, 1.5, (len(P), 2))
    n = drive.spring_elongations(NOMINAL, P, q_m)
    n[rng.integers(0, len(P)), 0] = np.nan
    t = np.arange(len(P)) * 1e-3
    t[rng.integers(1, len(P))] += 0.01  # a gap
    cols = [t, q_m[:, 0], q_m[:, 1], n[:, 0], n[:, 1]]
    for force, c in c_estimators.items():
        ref = OnlineEstimator(NOMINAL, force=force).step_many(*cols)
        c.reset()  # the previous example's samples forgotten, as by a new estimator
        got = c.step_many(*cols)
        np.testing.assert_array_equal(got, ref)
        assert np.any(got[:, -1].astype(int) & Flag.TIME_GAP)


@pytest.fixture(scope="module")
def twin_log() -> pd.DataFrame:
    return make_twin_log()
