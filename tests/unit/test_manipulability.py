"""Manipulability per bar (Section 3.1.2)."""

import numpy as np

from tenscli.checks.manipulability import bar_jacobians, manipulability
from tenscli.model.kinematics import element_lengths


def test_bar_jacobian_rows_are_the_attached_tendons(thesis2d):
    J = bar_jacobians(thesis2d.nodes, thesis2d.tendons, thesis2d.bars)
    # bar 1 (1-4): node 1 has tendons 1-2, 1-5, 1-6; node 4 has 6-4, 5-4, 4-10, 4-9 (Appendix A)
    assert J[0].shape == (7, 4)


def test_bar_jacobian_against_finite_differences(thesis2d):
    P = thesis2d.nodes
    J = bar_jacobians(P, thesis2d.tendons, thesis2d.bars)[0]
    i, j = thesis2d.bars[0]
    rows = np.flatnonzero(np.any(np.isin(thesis2d.tendons, (i, j)), axis=1))
    h = 1e-7
    for col, (node, d) in enumerate([(i, 0), (i, 1), (j, 0), (j, 1)]):
        dP = np.zeros_like(P)
        dP[node, d] = h
        fd = (element_lengths(P + dP, thesis2d.tendons) - element_lengths(P - dP, thesis2d.tendons))[rows] / (2 * h)
        assert np.allclose(J[:, col], fd, atol=1e-8)


def test_condition_number_is_scale_invariant(thesis2d):
    # dL/dp holds only unit vectors: scaling the structure changes no index.
    a = manipulability(thesis2d.nodes, thesis2d.tendons, thesis2d.bars)
    b = manipulability(3.7 * thesis2d.nodes + 1.0, thesis2d.tendons, thesis2d.bars)
    assert np.allclose(a.condition_number, b.condition_number, rtol=1e-12)
    assert not a.singular.any()


def test_singular_bar_detected():
    # A 2-D bar whose four tendons are all horizontal cannot be moved vertically (Fig. 3.2c):
    # four rows, but rank 2.
    P = np.array([[0, 0], [1, 0], [-1, 0], [2, 0], [-2, 0], [3, 0]], dtype=float)
    bars = np.array([[0, 1], [2, 3]])
    tendons = np.array([[2, 0], [1, 3], [4, 0], [1, 5]])
    m = manipulability(P, tendons, bars)
    assert m.singular[0] and np.isinf(m.condition_number[0])


def test_supported_coordinates_are_left_out(thesis2d):
    # bar 1 (1-4): node 1 is fixed in x, so its columns are 1y, 4x, 4y.
    J = bar_jacobians(thesis2d.nodes, thesis2d.tendons, thesis2d.bars, thesis2d.supported)
    assert J[0].shape == (7, 3)
    assert J[1].shape == (7, 2)  # bar 2 (2-3): node 2 fixed in x and y
