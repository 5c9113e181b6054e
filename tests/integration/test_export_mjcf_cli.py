"""``tenscli export-mjcf``: the MuJoCo model of a structure at its statics equilibrium, and its exit codes."""

import numpy as np
import pytest
import yaml

from tests.conftest import STRUCTURES, run_cli


def test_export_thesis2d(tmp_path):
    out = tmp_path / "thesis2d.xml"
    result = run_cli("export-mjcf", STRUCTURES / "thesis2d.yaml", "-o", out, "--timestep", "1e-5")
    assert result.returncode == 0, result.stderr
    assert "6 bodies, 15 joint coordinates, 22 tendons, RK4 step 1e-05 s" in result.stdout
    text = out.read_text()
    assert "sha256" in text.splitlines()[1]  # provenance comment
    again = tmp_path / "again.xml"
    assert run_cli("export-mjcf", STRUCTURES / "thesis2d.yaml", "-o", again, "--timestep", "1e-5").returncode == 0
    assert again.read_bytes() == out.read_bytes()  # same input, same bytes
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=1000)  # 10 ms: at rest in the equilibrium (rest lengths Eq. 3.21)
    assert model.nv == 15 and np.max(np.abs(data.qpos - model.qpos0)) < 1e-12


def test_infeasible_statics_exits_3(prism3d, tmp_path):
    # the prism's top twisted 10 degrees away from its stable twist: no state of self-stress
    # (tests/reference/test_statics_prism.py)
    c, s = np.cos(np.radians(10.0)), np.sin(np.radians(10.0))
    nodes = prism3d.nodes.copy()
    nodes[3:, :2] = nodes[3:, :2] @ np.array([[c, s], [-s, c]])
    data = yaml.safe_load((STRUCTURES / "prism3d.yaml").read_text())
    data["nodes"] = nodes.tolist()
    path = tmp_path / "twisted.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "twisted.xml"
    result = run_cli("export-mjcf", path, "-o", out)
    assert result.returncode == 3
    assert "no state of self-stress" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_support_loop_exits_2(tmp_path):
    data = yaml.safe_load((STRUCTURES / "cross2d.yaml").read_text())
    data["supports"] = [{"node": 2, "fixed": ["x", "y"]}, {"node": 1, "fixed": ["x"]}, {"node": 4, "fixed": ["y"]}]
    path = tmp_path / "loop.yaml"
    path.write_text(yaml.safe_dump(data))
    result = run_cli("export-mjcf", path, "-o", tmp_path / "loop.xml")
    assert result.returncode == 2
    assert "bar 1 (1-4): node 1 is fixed in x and node 4 in y" in result.stderr
    assert not (tmp_path / "loop.xml").exists()
