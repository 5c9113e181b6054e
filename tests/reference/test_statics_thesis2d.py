"""Statics of the thesis example (Appendix A) against the thesis's figures and independent checks."""

import numpy as np
import pytest

from tenscli.model.kinematics import element_vectors, topology_matrix
from tenscli.statics import GRAVITY, NO_GRAVITY, analyse_statics, rest_lengths, solve_statics


@pytest.fixture(scope="module")
def report(thesis2d):
    return analyse_statics(thesis2d)


def test_buckling_force_is_39_kN(thesis2d):
    # Section 5.1.1: "the buckling force is 39 kN". Independently from Table A.1:
    # I = pi/4 (r_o^4 - r_i^4), L_b = |(0.5, 0.25)|, F = pi^2 E I / L_b^2.
    I = np.pi / 4 * (0.010**4 - 0.007**4)
    expected = np.pi**2 * 2.07e11 * I / (0.5**2 + 0.25**2)
    assert np.allclose(thesis2d.bar_buckling_force, expected, rtol=1e-12)
    assert round(expected / 1e3) == 39


def test_alpha_is_six_percent_of_tendon_yield(thesis2d):
    assert np.allclose(thesis2d.min_tendon_force, 0.06 * np.pi * 1e-3**2 * 4e8, rtol=1e-14)


def test_gravity_statics_feasible_with_every_tendon_at_least_alpha(report, thesis2d):
    sol = report.solutions[GRAVITY]
    assert sol.feasible
    assert np.all(sol.tendon_forces >= thesis2d.min_tendon_force * (1 - 1e-12))


def _node_forces_without_bars(structure, sol):
    """Tendon forces + loads + reactions on every node (no bar force, no weight). Shape (n, dim)."""
    F = np.zeros((structure.n_nodes, structure.dim))
    t = element_vectors(structure.nodes, structure.tendons)
    u = t / np.linalg.norm(t, axis=1, keepdims=True)
    for k, (a, b) in enumerate(structure.tendons):
        F[a] += sol.tendon_forces[k] * u[k]  # a tendon pulls its start node towards its end
        F[b] -= sol.tendon_forces[k] * u[k]
    return F + structure.loads + sol.reactions


def test_nodal_balance_with_half_bar_weights_and_reactions(report, thesis2d):
    sol = report.solutions[GRAVITY]
    F = _node_forces_without_bars(thesis2d, sol)
    t = element_vectors(thesis2d.nodes, thesis2d.bars)
    u = t / np.linalg.norm(t, axis=1, keepdims=True)
    for k, (a, b) in enumerate(thesis2d.bars):
        half_weight = 0.5 * thesis2d.bar_masses[k] * thesis2d.gravity
        F[a] += sol.bar_forces[k] * u[k] + half_weight
        F[b] += -sol.bar_forces[k] * u[k] + half_weight
    largest = np.max(np.abs(np.concatenate([sol.tendon_forces, sol.bar_forces])))
    assert np.max(np.abs(F)) <= 1e-9 * largest


def test_rigid_bar_balance_eq_2_46_2_47(report, thesis2d):
    # Per bar, Eq. (2.46)-(2.47) with distributed weight: F_n1 + F_n2 + m G = 0 and
    # c_1 x F_n1 + c_2 x F_n2 = 0 (moments about the centre of mass). Independent of lumping.
    sol = report.solutions[GRAVITY]
    F = _node_forces_without_bars(thesis2d, sol)
    largest = np.max(np.abs(sol.tendon_forces))
    for k, (a, b) in enumerate(thesis2d.bars):
        c2 = 0.5 * (thesis2d.nodes[b] - thesis2d.nodes[a])
        force = F[a] + F[b] + thesis2d.bar_masses[k] * thesis2d.gravity
        cross = lambda u, v: u[0] * v[1] - u[1] * v[0]  # noqa: E731 - the 2-D cross product
        moment = cross(-c2, F[a]) + cross(c2, F[b])
        assert np.max(np.abs(force)) <= 1e-9 * largest
        assert abs(moment) <= 1e-9 * largest * np.linalg.norm(c2)


def test_bar_forces_eq_2_60_2_61(report, thesis2d):
    # F_b = t_b^T / L_b F_n2 (2.60) from the bar's free node; with (2.61) for the other end.
    sol = report.solutions[GRAVITY]
    F = _node_forces_without_bars(thesis2d, sol)
    t = element_vectors(thesis2d.nodes, thesis2d.bars)
    for k, (a, b) in enumerate(thesis2d.bars):
        u = t[k] / np.linalg.norm(t[k])
        half_weight = 0.5 * thesis2d.bar_masses[k] * thesis2d.gravity
        if not thesis2d.supported[b].any():
            assert u @ (F[b] + half_weight) == pytest.approx(sol.bar_forces[k], rel=1e-10)
        if not thesis2d.supported[a].any():
            assert -u @ (F[a] + half_weight) == pytest.approx(sol.bar_forces[k], rel=1e-10)


def test_reactions_carry_the_weight(report, thesis2d):
    sol = report.solutions[GRAVITY]
    weight = thesis2d.bar_masses.sum() * 9.81
    assert sol.reactions[:, 1].sum() == pytest.approx(weight, rel=1e-12)
    assert sol.reactions[:, 0].sum() == pytest.approx(0.0, abs=1e-9 * weight)


def _equilibrium_matrix_from_thesis(structure):
    """A_eq = C^T blockdiag(t_i / L_i), Eq. (2.43), assembled literally."""
    D, n = structure.dim, structure.n_nodes
    C = topology_matrix(structure.elements, n, D)
    t = (C @ structure.nodes.reshape(-1)).reshape(-1, D)
    blocks = np.zeros((t.shape[0] * D, t.shape[0]))
    for i, ti in enumerate(t):
        blocks[i * D : (i + 1) * D, i] = ti / np.linalg.norm(ti)
    return C.T @ blocks


def check_gravity_free_optimum(structure):
    """KKT conditions and A_eq F* = w for Eq. (2.44)-(2.45), plus an independent OSQP solve."""
    import cvxpy as cp

    sol = solve_statics(structure, NO_GRAVITY)
    assert sol.feasible
    F = sol.forces
    A = _equilibrium_matrix_from_thesis(structure)
    w = structure.loads.reshape(-1)
    assert np.allclose(sol.reactions, 0.0, atol=1e-9 * np.max(np.abs(F)))
    assert np.linalg.norm(A @ F - w) <= 1e-9 * np.linalg.norm(F)
    # KKT: 2 F* = A^T lambda + [mu; 0], mu >= 0, mu_j (F_t,j - alpha_j) = 0.
    alpha = structure.min_tendon_force
    mu = sol.bound_multipliers
    assert np.all(mu >= 0)
    assert np.all(np.abs(mu * (sol.tendon_forces - alpha)) <= 1e-9 * np.max(mu) * np.max(F))
    bound = np.concatenate([mu, np.zeros(structure.n_bars)])
    lam, *_ = np.linalg.lstsq(A.T, 2 * F - bound, rcond=None)
    assert np.linalg.norm(A.T @ lam + bound - 2 * F) <= 1e-8 * np.linalg.norm(2 * F)
    # Independent solve: another solver (OSQP) on the thesis's formulation.
    x = cp.Variable(F.size)
    cp.Problem(cp.Minimize(cp.sum_squares(x)), [A @ x == w, x[: structure.n_tendons] >= alpha]).solve(
        solver=cp.OSQP, eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True
    )
    assert np.allclose(x.value, F, rtol=1e-6, atol=1e-6 * np.max(np.abs(F)))
    return sol


def test_gravity_free_statics_is_kkt_optimal(thesis2d):
    check_gravity_free_optimum(thesis2d)


def test_largest_tendon_forces_are_the_horizontal_links(report, thesis2d):
    # Fig. 5.4 a): tendons 5-3, 6-4, 9-7 and 10-8 carry by far the largest forces.
    sol = report.solutions[GRAVITY]
    top4 = {tuple(sorted(thesis2d.tendons[i] + 1)) for i in np.argsort(sol.tendon_forces)[-4:]}
    assert top4 == {(3, 5), (4, 6), (7, 9), (8, 10)}


def test_rest_lengths_reproduce_the_forces(report, thesis2d):
    # Eq. (3.21) inverted through the spring law of Eq. (2.15): F = E A (L - L0) / L0.
    sol = report.solutions[GRAVITY]
    EA = thesis2d.tendon_youngs_modulus * thesis2d.tendon_area
    L0 = rest_lengths(report.tendon_lengths, sol.tendon_forces, EA)
    assert np.allclose(EA * (report.tendon_lengths - L0) / L0, sol.tendon_forces, rtol=1e-10)
    assert np.all(L0 < report.tendon_lengths)


def test_force_limits_hold_and_buckling_governs_bars(report):
    f = report.forces
    assert f.within_limits
    assert set(f.bar_governing) == {"buckling"}
    assert report.within_limits
