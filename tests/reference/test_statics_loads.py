"""Statics with external loads and in 3-D: balance and global equilibrium from the returned forces."""

import dataclasses

import numpy as np
import pytest

from tenscli.model.kinematics import element_vectors
from tenscli.statics import GRAVITY, solve_statics
from tests.conftest import load


def _cases():
    cross = load("cross2d")
    loads = np.zeros_like(cross.nodes)
    loads[3] = [30.0, -50.0]  # [N] on node 4
    yield "cross2d + load", dataclasses.replace(cross, loads=loads)
    yield "tower3d (gravity -z)", load("tower3d")


@pytest.mark.parametrize("name, structure", list(_cases()), ids=lambda v: v if isinstance(v, str) else "")
def test_balance_and_global_equilibrium(name, structure):
    sol = solve_statics(structure, GRAVITY)
    assert sol.feasible, sol.message
    # every node: tendon + bar forces + load + half bar weight + reaction = 0
    F = structure.loads + sol.reactions
    for pairs, forces in ((structure.tendons, sol.tendon_forces), (structure.bars, sol.bar_forces)):
        t = element_vectors(structure.nodes, pairs)
        u = t / np.linalg.norm(t, axis=1, keepdims=True)
        np.add.at(F, pairs[:, 0], forces[:, None] * u)
        np.add.at(F, pairs[:, 1], -forces[:, None] * u)
    for k, (a, b) in enumerate(structure.bars):
        F[a] += 0.5 * structure.bar_masses[k] * structure.gravity
        F[b] += 0.5 * structure.bar_masses[k] * structure.gravity
    largest = np.max(np.abs(np.concatenate([sol.tendon_forces, sol.bar_forces])))
    assert np.max(np.abs(F)) <= 1e-9 * largest
    # globally: reactions carry the loads and the weight (force and moment about the origin)
    weight = structure.bar_masses.sum() * structure.gravity
    assert np.allclose(sol.reactions.sum(axis=0), -(structure.loads.sum(axis=0) + weight), atol=1e-9 * largest)
    if structure.dim == 3:
        r_c = 0.5 * (structure.nodes[structure.bars[:, 0]] + structure.nodes[structure.bars[:, 1]])
        moment = np.cross(structure.nodes, structure.loads + sol.reactions).sum(axis=0)
        moment += np.cross(r_c, structure.bar_masses[:, None] * structure.gravity).sum(axis=0)
        assert np.allclose(moment, 0.0, atol=1e-9 * largest)
    assert np.all(sol.tendon_forces >= structure.min_tendon_force * (1 - 1e-12))
