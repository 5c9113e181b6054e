"""The regular 3-bar prism (Snelson simplex): analytic self-stress at the stable twist.

Analytic solution (force density method, derived for this test): bottom nodes
b_i = R e^{2 pi i j/3}, top nodes t_i rotated by theta, height H; bars b_i-t_i,
vertical tendons b_i-t_{i-1}, rings of equal force density q_s. Vertical
balance at b_i gives q_v = -q_b; horizontal balance gives
-3 q_s + q_b e^{i theta} (1 - e^{-2 pi i/3}) = 0, real only for
theta = 5 pi / 6 (150 degrees), where q_b = -sqrt(3) q_s. Hence
q_s : q_v : q_b = 1 : sqrt(3) : -sqrt(3), and forces F = q L:
F_ring : F_vertical : F_bar = R sqrt(3) : sqrt(3) L_v : -sqrt(3) L_b.
"""

import numpy as np
import pytest

from tenscli.model.kinematics import element_lengths
from tenscli.statics import NO_GRAVITY, solve_statics
from tests.conftest import STRUCTURES, run_cli
from tests.reference.test_statics_thesis2d import check_gravity_free_optimum


def _geometry(structure):
    P = structure.nodes
    R = float(np.hypot(P[0, 0], P[0, 1]))
    H = float(P[3, 2] - P[0, 2])
    return R, H


def test_prism_is_at_the_stable_twist(prism3d):
    P = prism3d.nodes
    twist = np.degrees(np.arctan2(P[3, 1], P[3, 0]) - np.arctan2(P[0, 1], P[0, 0])) % 360
    assert twist == pytest.approx(150.0, abs=1e-9)


def test_force_ratios_match_the_analytic_solution(prism3d):
    sol = solve_statics(prism3d, NO_GRAVITY)
    assert sol.feasible
    R, _ = _geometry(prism3d)
    L_t = element_lengths(prism3d.nodes, prism3d.tendons)
    ring = np.isclose(L_t, R * np.sqrt(3), rtol=1e-12)
    assert ring.sum() == 6
    L_v = L_t[~ring][0]
    L_b = element_lengths(prism3d.nodes, prism3d.bars)
    unit = sol.tendon_forces[ring][0] / (R * np.sqrt(3))  # the force density q_s
    assert np.allclose(sol.tendon_forces[ring], unit * R * np.sqrt(3), rtol=1e-8)
    assert np.allclose(sol.tendon_forces[~ring], unit * np.sqrt(3) * L_v, rtol=1e-8)
    assert np.allclose(sol.bar_forces, -unit * np.sqrt(3) * L_b, rtol=1e-8)
    # one state of self-stress, scaled so the weakest tendons sit exactly at alpha
    assert sol.self_stress_states == 1
    assert np.min(sol.tendon_forces) == pytest.approx(np.min(prism3d.min_tendon_force), rel=1e-12)


def test_prism_gravity_free_optimum_is_kkt(prism3d):
    check_gravity_free_optimum(prism3d)


def _twisted(prism3d, degrees):
    P = prism3d.nodes.copy()
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    P[3:, :2] = P[3:, :2] @ np.array([[c, s], [-s, c]])
    return P


def test_twisted_away_is_infeasible(prism3d):
    sol = solve_statics(prism3d, NO_GRAVITY, P=_twisted(prism3d, 10.0))
    assert not sol.feasible
    assert sol.self_stress_states == 0
    assert "no state of self-stress" in sol.message


def test_twisted_prism_cli_exit_code(prism3d, tmp_path):
    import yaml

    from tenscli.model.load import _UniqueKeyLoader

    data = yaml.load((STRUCTURES / "prism3d.yaml").read_text(), Loader=_UniqueKeyLoader)  # noqa: S506
    data["nodes"] = _twisted(prism3d, 10.0).tolist()
    path = tmp_path / "twisted.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "twisted.h5"
    result = run_cli("statics", path, "-o", out, "-q")
    assert result.returncode == 3
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "infeasible" in lines[0] and "no state of self-stress" in lines[0]
    assert not out.exists()
