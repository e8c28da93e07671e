"""``uhp export-mjcf`` and the MJCF writer :mod:`uhp.export.mjcf` without MuJoCo.

Writing the model needs no MuJoCo, so these tests run everywhere; the one that compiles the
exported file skips when MuJoCo is absent (the physics is checked in ``test_mujoco.py``).
"""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import assert_error_line, run_cli
from uhp.cli import main
from uhp.export import mjcf
from uhp.model.params import dump_params, nominal, nominal_d1_zero


def _floats(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


def test_export_writes_the_model(capsys, tmp_path):
    out = tmp_path / "uhp.xml"
    code, text, err = run_cli(capsys, "export-mjcf", str(out))
    assert code == 0 and err == ""
    assert "built-in nominal" in text and "2 DoF" in text and str(out) in text
    root = ET.parse(out).getroot()
    assert root.tag == "mujoco"
    assert [b.get("name") for b in root.iter("body")] == ["bar", "E4", "E5"]
    joints = list(root.iter("joint"))
    assert [j.get("name") for j in joints] == list(mjcf.JOINT_NAMES)
    assert all(j.get("type") == "hinge" for j in joints)  # no ball joint anywhere
    (connect,) = root.iter("connect")
    assert (connect.get("body1"), connect.get("body2")) == ("E4", "E5")
    assert [t.get("name") for t in root.iter("spatial")] == list(mjcf.CABLE_NAMES)
    p = nominal()
    sites = {s.get("name"): s for s in root.iter("site") if s.get("name")}
    np.testing.assert_array_equal(_floats(sites["P_Cn"].get("pos")), [0.0, 0.0, p.L_C])
    np.testing.assert_array_equal(_floats(sites["P_Tr"].get("pos")), [0.0, 0.0, -p.pantograph.l3])
    masses = [float(i.get("mass")) for i in root.iter("inertial")]
    assert masses == pytest.approx([sum(p.pantograph.m[:3]), *p.pantograph.m[3:]], rel=1e-15)
    assert _floats(root.find("option").get("gravity"))[2] == -p.pantograph.g
    assert out.read_text() == mjcf.pantograph_mjcf(p)  # the CLI only calls the library


def test_export_options(capsys, tmp_path):
    params = tmp_path / "d1_zero.toml"
    params.write_text(dump_params(nominal_d1_zero()))
    out = tmp_path / "robot.XML"  # the suffix check ignores case
    code, text, _ = run_cli(
        capsys, "export-mjcf", str(out), "--params", str(params), "--no-tendons"
    )
    assert code == 0 and str(params) in text and "tendons: none" in text
    root = ET.parse(out).getroot()
    assert root.find("tendon") is None
    assert [g.get("name") for g in root.find("worldbody").iter("geom")] == ["bar", "E4", "E5"]
    sites = {s.get("name"): s for s in root.iter("site")}
    np.testing.assert_array_equal(
        _floats(sites["P_Cn"].get("pos")), [0.0, 0.0, nominal_d1_zero().L_C]
    )


def test_export_bad_inputs(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(dump_params(nominal()).replace("r_p1 = 0.01\n", "r_p1 = 0.3\n"))
    out = tmp_path / "x.xml"
    code, _, err = run_cli(capsys, "export-mjcf", str(out), "--params", str(bad))
    assert code == 1 and not out.exists()
    assert_error_line(err, "bad.toml", "drive.r_p1")

    code, _, err = run_cli(capsys, "export-mjcf", str(tmp_path / "missing.toml"))
    assert code == 1
    assert_error_line(err, "missing.toml", ".xml")  # never overwrite a parameter file

    code, _, err = run_cli(capsys, "export-mjcf", str(tmp_path / "no" / "dir" / "x.xml"))
    assert code == 1
    assert_error_line(err, "x.xml", "cannot write")

    code, out_text, err = run_cli(capsys, "export-mjcf")
    assert code == 2 and out_text == "" and "usage: uhp export-mjcf" in err


def test_export_help_has_an_example(capsys):
    code, out, _ = run_cli(capsys, "export-mjcf", "--help")
    assert code == 0
    assert "example" in out and "uhp export-mjcf " in out.split("example", 1)[1]


def test_python_m_uhp_export(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "uhp", "export-mjcf", "m.xml"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert (tmp_path / "m.xml").read_text().startswith("<mujoco")


def test_no_mujoco_import_at_import_time():
    code = (
        "import sys, uhp, uhp.export.mjcf, uhp.cli; "
        "uhp.export.mjcf.pantograph_mjcf(uhp.model.params.nominal()); "
        "assert 'mujoco' not in sys.modules, 'uhp imported mujoco'"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr


def test_load_model_without_mujoco_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` now raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'uhp\[mujoco\]'"):
        mjcf.load_model(nominal())


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"timestep": 0.0}, "timestep"),
        ({"timestep": float("nan")}, "timestep"),
        ({"integrator": "rk4"}, "integrator"),
    ],
)
def test_writer_refuses_bad_options(kw, match):
    with pytest.raises(ValueError, match=match):
        mjcf.pantograph_mjcf(nominal(), **kw)


def test_writer_round_trips_every_number():
    """Every number is written with repr, so the model holds the parameter set's doubles."""
    p = nominal()
    root = ET.fromstring(mjcf.pantograph_mjcf(p, timestep=1.25e-4))
    assert float(root.find("option").get("timestep")) == 1.25e-4
    (connect,) = root.iter("connect")
    solref = _floats(root.find("default/equality").get("solref"))
    assert solref[0] == mjcf.SOLREF_STEPS * 1.25e-4
    e4 = next(b for b in root.iter("body") if b.get("name") == "E4")
    assert _floats(e4.get("pos"))[2] == p.L_G
    assert connect.get("anchor") == next(
        s.get("pos") for s in root.iter("site") if s.get("name") == "P_H"
    )


def test_exported_file_loads_in_mujoco(capsys, tmp_path):
    mujoco = pytest.importorskip("mujoco", reason="compiling the export needs mujoco>=4.0.1")
    out = tmp_path / "uhp.xml"
    assert main(["export-mjcf", str(out)]) == 0
    capsys.readouterr()
    model = mujoco.MjModel.from_xml_path(str(out))
    assert (model.nq, model.neq, model.ntendon) == (5, 1, 4)
