"""MJCF export (tenscli.mjcf): the joints that reproduce the supports, loads, and the file itself."""

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tenscli import mjcf
from tenscli.dynamics import DynamicModel, equilibrium_state
from tenscli.errors import StructureError
from tenscli.model.kinematics import element_lengths
from tests.conftest import load


def _supported(structure, fixed: dict[int, str]):
    """The structure with supports ``{node (1-based): "xz", ...}`` instead of its own."""
    mask = np.zeros_like(structure.supported)
    for node, axes in fixed.items():
        for a in axes:
            mask[node - 1, "xyz".index(a)] = True
    return dataclasses.replace(structure, supported=mask)


def test_thesis2d_joints(thesis2d):
    joints = mjcf.bar_joints(thesis2d)
    # bar 1-4: node 1 fixed in x -> slide y and a hinge at node 1; bar 2-3: node 2 pinned -> a hinge there;
    # the other four bars: slides x, y and a hinge (planar free body)
    assert joints[0] == mjcf.BarJoints(0, 3, (1,), "hinge", 2)
    assert joints[1] == mjcf.BarJoints(1, 2, (), "hinge", 2)
    assert all(j.slides == (0, 1) and j.rotation == "hinge" and j.hinge_axis == 2 for j in joints[2:])


def test_a_support_loop_is_refused(thesis2d):
    # node 1 fixed in x and node 4 (same bar) in y: a ladder against a wall, a loop with the world
    s = _supported(thesis2d, {2: "xy", 1: "x", 4: "y"})
    with pytest.raises(StructureError, match=r"bar 1 \(1-4\): node 1 is fixed in x and node 4 in y"):
        mjcf.bar_joints(s)


# Support patterns per bar (prism3d: bars 1-4, 2-5, 3-6; cross2d: bars 1-4, 2-3) and the joints they give.
PATTERNS_3D = [
    ({1: "xyz", 4: "z"}, [(0, (), "hinge", 2)]),  # a pinned node and the other on a horizontal plane
    ({2: "xz", 5: "z"}, [None, (1, (1,), "hinge", 2)]),  # slide y, then a hinge about z
    ({3: "xy", 6: "xy"}, [None, None, (2, (2,), "none", None)]),  # both on vertical lines: translation in z
    ({4: "y"}, [(3, (0, 2), "ball", None)]),  # slides x, z then a ball at node 4
    ({}, [(0, (), "free", None)]),
]
PATTERNS_2D = [
    ({1: "y", 4: "y"}, [(0, (0,), "none", None)]),  # both nodes on horizontal lines: translation in x
    ({2: "xy", 3: "y"}, [None, (1, (), "none", None)]),  # pinned, the other on a line: held by its length
    ({}, [(0, (0, 1), "hinge", 2)]),
]


@pytest.mark.parametrize("name, fixed, expected", [("prism3d", *p) for p in PATTERNS_3D] + [("cross2d", *p) for p in PATTERNS_2D])
def test_joints_reproduce_the_supports_exactly(name, fixed, expected):
    mujoco = pytest.importorskip("mujoco")
    s = _supported(load(name), fixed)
    joints = mjcf.bar_joints(s)
    for j, e in zip(joints, expected):
        if e is not None:
            assert (j.root, j.slides, j.rotation, j.hinge_axis) == e
    model, data = mjcf.load_model(s, element_lengths(s.nodes, s.tendons), timestep=1e-5)
    # one MuJoCo coordinate per degree of freedom of our model, plus the spin of free and ball joints
    spins = sum(j.rotation in ("free", "ball") for j in joints)
    assert model.nv == DynamicModel(s).n_q - s.n_bars + spins
    # Large random joint motions keep every supported coordinate and every bar length (and 2-D in the plane).
    rng = np.random.default_rng(3)
    for _ in range(5):
        qpos = data.qpos.copy()
        mujoco.mj_integratePos(model, qpos, rng.standard_normal(model.nv) * 0.3, 1.0)
        P = mjcf.node_positions(model, data, 3, qpos=qpos)
        assert np.allclose(P[:, : s.dim][s.supported], s.nodes[s.supported], atol=1e-14)
        assert np.allclose(element_lengths(P, s.bars), s.bar_lengths, rtol=1e-14)
        assert s.dim == 3 or np.all(P[:, 2] == 0)


def test_loads_are_constant_world_forces(thesis2d):
    pytest.importorskip("mujoco")
    # thesis2d with loads on nodes 7 and 12: at the statics equilibrium with loads (Eq. 2.46-2.59,
    # Eq. 3.21) MuJoCo's accelerations vanish; without the load actuators they would not.
    loads = np.zeros_like(thesis2d.nodes)
    loads[6], loads[11] = [3.0, -5.0], [0.0, -8.0]  # [N]
    s = dataclasses.replace(thesis2d, loads=loads)
    rest = equilibrium_state(DynamicModel(s)).rest_lengths
    model, data = mjcf.load_model(s, rest, timestep=1e-5)
    assert model.nu == 2
    _, unloaded_data = mjcf.load_model(dataclasses.replace(s, loads=np.zeros_like(loads)), rest, timestep=1e-5)
    assert np.max(np.abs(data.qacc)) < 1e-6 * np.max(np.abs(unloaded_data.qacc))


def test_mjcf_text(thesis2d):
    rest = equilibrium_state(DynamicModel(thesis2d)).rest_lengths
    xml = mjcf.to_mjcf(thesis2d, rest, timestep=2e-5, comment="made -- here")
    assert xml == mjcf.to_mjcf(thesis2d, rest, timestep=2e-5, comment="made -- here")  # deterministic
    root = ET.fromstring(xml)
    option = root.find("option")
    assert option.get("integrator") == "RK4" and float(option.get("timestep")) == 2e-5
    assert option.find("flag").get("contact") == "disable"
    tendons = root.find("tendon").findall("spatial")
    assert len(tendons) == thesis2d.n_tendons
    first = tendons[0]
    EA = thesis2d.tendon_youngs_modulus[0] * thesis2d.tendon_area[0]
    assert [float(v) for v in first.get("springlength").split()] == [0.0, rest[0]]  # exact round trip
    assert float(first.get("stiffness")) == EA / rest[0] and float(first.get("damping")) == thesis2d.tendon_damping[0]
    assert [site.get("site") for site in first] == ["node1", "node2"]
    bodies = root.find("worldbody").findall("body")
    assert [float(b.find("inertial").get("mass")) for b in bodies] == list(thesis2d.bar_masses)


def test_default_timestep_is_a_fraction_of_the_fastest_period(thesis2d):
    # w_c = 9.8e3 rad/s bounds thesis2d's natural frequencies (highest 7.4e3 rad/s): 0.5 / w_c = 5.1e-5 s -> 5e-5 s
    assert mjcf.default_timestep(thesis2d) == 5e-5


def test_rest_lengths_are_checked(thesis2d):
    with pytest.raises(StructureError, match="rest_lengths must have shape"):
        mjcf.to_mjcf(thesis2d, np.ones(3))
    with pytest.raises(StructureError, match="tendon 2: rest length"):
        mjcf.to_mjcf(thesis2d, np.r_[1.0, -1.0, np.ones(thesis2d.n_tendons - 2)])
