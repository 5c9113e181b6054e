"""Form-finding of tower3d.yaml: a 3-stage tower of stacked 3-bar prisms (Class 1).

Run ``python structures/make_tower.py``; it overwrites ``structures/tower3d.yaml``.

Topology (nodes numbered from 1; stage k = 0, 1, 2 owns nodes 6k+1 .. 6k+6):

* B_k,i = node 6k+1+i (bottom triangle), T_k,i = node 6k+4+i (top), i = 0, 1, 2;
* bars B_k,i - T_k,i (9 bars, no shared nodes);
* tendons, indices mod 3:
  - verticals   B_k,i - T_k,i-1          (each stage, as in prism3d.yaml),
  - top ring    T_2,i - T_2,i+1          (the top stage only),
  - saddle      T_k,i - B_k+1,i and T_k,i - B_k+1,i-1  (each top node of stage k
                tied to the two nearest bottom nodes of stage k+1),
  - top-top     T_k,i - T_k+1,i-1 and T_k,i - T_k+1,i+1,
  - bottom-bottom B_k,i - B_k+1,i-1.
  42 tendons; 9 + 42 = 51 elements against 45 free DOFs, so the shape has no
  mechanism and carries gravity (and any load) by pure statics.
* B_0,i (nodes 1-3) are supports fixed in x, y, z; no tendon joins two of them.

Target shape: stage k is a prism of radius R, height h, twist 150 degrees; stage
k+1 starts o below the top of stage k and is rotated 60 degrees against it, so
that its bottom triangle interleaves with stage k's top triangle.

Form-finding (force density method). At a free node i equilibrium reads
sum_j q_ij (p_j - p_i) = 0 with force densities q = force / length (q > 0 in
tendons, q < 0 in bars). The classic FDM fixes q and solves this linear system
for the free nodes, but with no loads and all supports in the plane z = 0 that
solution is flat (z = 0 everywhere) unless the system is singular. So here the
free coordinates *and* q are unknowns of one nonlinear least-squares problem:
equilibrium residuals plus a weight w times the distance to the target shape
(tendon q kept >= 1 by q = 1 + exp(s)). w is lowered from 1 to 1e-4 so the
result is an equilibrium close to the target. Finally q is projected onto the
null space of the equilibrium matrix, which makes it an exact state of
self-stress of the final shape (to rounding).

The script then checks: every tendon q > 0; full rank of the equilibrium matrix
(no mechanism); clearance between elements sharing no node above the sum of
their radii; positive-definite tangent stiffness on the free DOFs, with the
prestress scaled so the weakest tendon carries alpha = 0.06 of its yield force.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

R, H_STAGE, OVERLAP, TWIST, ROTATE = 0.15, 0.40, 0.08, 150.0, 60.0  # [m], [m], [m], [deg], [deg]
E_STEEL, YIELD = 2.07e11, 4.0e8
R_BAR_OUT, R_BAR_IN, R_TENDON = 10e-3, 7e-3, 1e-3
ALPHA = 0.06 * np.pi * R_TENDON**2 * YIELD  # minimum tendon force [N]
OUT = Path(__file__).with_name("tower3d.yaml")


def node(k: int, top: int, i: int) -> int:
    """0-based index of B_k,i (top=0) or T_k,i (top=1)."""
    return 6 * k + 3 * top + i % 3


def target_shape() -> np.ndarray:
    P, phi = np.zeros((18, 3)), 0.0
    for k in range(3):
        z0 = k * (H_STAGE - OVERLAP)
        for i in range(3):
            for top, angle, z in ((0, phi + 120 * i, z0), (1, phi + TWIST + 120 * i, z0 + H_STAGE)):
                a = np.radians(angle)
                P[node(k, top, i)] = [R * np.cos(a), R * np.sin(a), z]
        phi += TWIST + ROTATE
    return P


def topology() -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    tendons = [(node(k, 0, i), node(k, 1, i - 1)) for k in range(3) for i in range(3)]  # verticals
    tendons += [(node(2, 1, i), node(2, 1, i + 1)) for i in range(3)]  # top ring
    for k in range(2):
        for top_lo, top_hi, offset in ((1, 0, 0), (1, 0, -1), (1, 1, -1), (1, 1, 1), (0, 0, -1)):
            tendons += [(node(k, top_lo, i), node(k + 1, top_hi, i + offset)) for i in range(3)]
    bars = [(node(k, 0, i), node(k, 1, i)) for k in range(3) for i in range(3)]
    return tendons, bars


def equilibrium_matrix(P: np.ndarray, elements: np.ndarray, free: np.ndarray) -> np.ndarray:
    """A with A q = stacked sum_j q_ij (p_i - p_j) at the free DOFs (columns: element vectors)."""
    A = np.zeros((P.shape[0], 3, len(elements)))
    t = P[elements[:, 1]] - P[elements[:, 0]]
    cols = np.arange(len(elements))
    A[elements[:, 0], :, cols] -= t
    A[elements[:, 1], :, cols] += t
    return A.reshape(-1, len(elements))[free]


def segment_distances(P: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Exact distance between segments e1[k] and e2[k] (clamped closest points, Ericson 5.1.9)."""
    p1, p2 = P[e1[:, 0]], P[e2[:, 0]]
    d1, d2, r = P[e1[:, 1]] - p1, P[e2[:, 1]] - p2, p1 - p2
    a, e, b = (d1 * d1).sum(1), (d2 * d2).sum(1), (d1 * d2).sum(1)
    c, f = (d1 * r).sum(1), (d2 * r).sum(1)
    den = a * e - b * b
    parallel = den <= 1e-14 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, den), 0, 1))
    t = (b * s + f) / e
    s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    return np.linalg.norm(p1 + s[:, None] * d1 - p2 - t[:, None] * d2, axis=1)


def tangent_stiffness(P, elements, forces, EA, L0, free):
    """sum_e q_e [[I,-I],[-I,I]] + (EA/L0) [[uu^T,-uu^T],[-uu^T,uu^T]], restricted to the free DOFs."""
    K = np.zeros((P.size, P.size))
    for (a, b), f, ea, l0 in zip(elements, forces, EA, L0):
        t = P[b] - P[a]
        L = np.linalg.norm(t)
        u = t / L
        k = f / L * np.eye(3) + ea / l0 * np.outer(u, u)
        for i, j, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            K[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] += sign * k
    return K[np.ix_(free, free)]


def form_find(P0, elements, n_t, free_nodes, free):
    def unpack(z):
        P = P0.copy()
        P[free_nodes] = z[: free.size].reshape(-1, 3)
        q = np.concatenate([1.0 + np.exp(z[free.size : free.size + n_t]), z[free.size + n_t :]])
        return P, q

    def residual(z, w):
        P, q = unpack(z)
        return np.concatenate(
            [equilibrium_matrix(P, elements, free) @ q, w * (P - P0)[free_nodes].ravel(), 0.01 * w * z[free.size :]]
        )

    n_b = len(elements) - n_t
    z = np.concatenate([P0[free_nodes].ravel(), np.zeros(n_t), np.full(n_b, -2.0)])
    for w in (1.0, 1e-1, 1e-2, 1e-3, 1e-4):
        z = least_squares(residual, z, args=(w,), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    P, q = unpack(z)
    A = equilibrium_matrix(P, elements, free)
    q = q - np.linalg.pinv(A) @ (A @ q)  # exact self-stress of the final shape
    return P, q


def write_yaml(P, tendons, bars, fixed):
    def fmt(x):
        return repr(x) if abs(x) > 1e-15 else "0.0"

    names = [f"{'BT'[top]}_{k},{i}" for k in range(3) for top in range(2) for i in range(3)]
    lines = [
        "# Generated by structures/make_tower.py (force-density form-finding); do not edit by hand.",
        "name: tower3d",
        "description: >-",
        "  3-stage tower of stacked 3-bar prisms (Class 1): 9 bars, 42 tendons, 18 nodes, about",
        f"  {P[:, 2].max():.2f} m tall. Stage k owns nodes 6k+1..6k+3 (bottom B_k,i) and 6k+4..6k+6 (top",
        "  T_k,i); bars B_k,i-T_k,i. Each stage's bottom triangle sits below the previous stage's top",
        "  and interleaves with it. Nodes 1-3 stand on the ground, fixed in x, y, z. The shape carries",
        "  a state of self-stress with every tendon in tension (see make_tower.py).",
        "dimension: 3",
        "nodes:            # [m]",
        *(f"  - [{', '.join(fmt(float(x)) for x in p)}]   # {n + 1} {names[n]}" for n, p in enumerate(P)),
        "tendons:",
        *(f"  - [{a + 1}, {b + 1}]" for a, b in tendons),
        "bars:",
        *(f"  - [{a + 1}, {b + 1}]" for a, b in bars),
        "materials:",
        "  steel: {density: 7801, youngs_modulus: 2.07e11, yield_stress: 4.0e8, damping: 12}",
        "bar_sections:",
        "  tube: {outer_radius: 10.0e-3, inner_radius: 7.0e-3}",
        "tendon_sections:",
        "  wire: {radius: 1.0e-3}",
        "defaults: {bar_material: steel, bar_section: tube, tendon_material: steel, tendon_section: wire}",
        "supports:",
        *(f"  - {{node: {n + 1}, fixed: [x, y, z]}}" for n in fixed),
        "gravity: [0.0, 0.0, -9.81]",
        "integrity:",
        "  min_tendon_force: {fraction_of_yield: 0.06}",
        "  safety_factors: {tendon_yield: 0.7, bar_buckling: 0.7, bar_yield: 0.7}",
        "checks:",
        "  collision: true",
    ]
    OUT.write_text("\n".join(lines) + "\n")


def main() -> None:
    tendons, bars = topology()
    elements = np.array(tendons + bars)
    n_t = len(tendons)
    fixed = [node(0, 0, i) for i in range(3)]
    free_nodes = np.array([n for n in range(18) if n not in fixed])
    free = (3 * free_nodes[:, None] + np.arange(3)).ravel()

    P0 = target_shape()
    P, q = form_find(P0, elements, n_t, free_nodes, free)
    A = equilibrium_matrix(P, elements, free)
    L = np.linalg.norm(P[elements[:, 1]] - P[elements[:, 0]], axis=1)
    sv = np.linalg.svd(A, compute_uv=False)
    print(f"height {P[:, 2].max():.4f} m, max distance to target {np.abs(P - P0).max() * 1e3:.1f} mm")
    print(f"equilibrium residual {np.abs(A @ q).max():.1e}; tendon q in [{q[:n_t].min():.3f}, {q[:n_t].max():.3f}]")
    print(f"equilibrium matrix rank {np.linalg.matrix_rank(A)} of {free.size} free DOFs (smallest singular value {sv[-1]:.3g})")
    assert np.all(q[:n_t] > 0) and np.all(q[n_t:] < 0) and sv[-1] > 1e-6 * sv[0]

    radii = np.concatenate([np.full(n_t, R_TENDON), np.full(len(bars), R_BAR_OUT)])
    I, J = np.triu_indices(len(elements), 1)
    disjoint = np.array([not set(elements[i]) & set(elements[j]) for i, j in zip(I, J)])
    I, J = I[disjoint], J[disjoint]
    margin = segment_distances(P, elements[I], elements[J]) - radii[I] - radii[J]
    worst = int(np.argmin(margin))
    print(f"min clearance beyond radii {margin[worst] * 1e3:.2f} mm (elements {elements[I[worst]] + 1}, {elements[J[worst]] + 1})")
    assert margin[worst] > 0

    forces = q * L * ALPHA / np.min(q[:n_t] * L[:n_t])  # weakest tendon at alpha
    EA = np.concatenate([np.full(n_t, E_STEEL * np.pi * R_TENDON**2), np.full(len(bars), E_STEEL * np.pi * (R_BAR_OUT**2 - R_BAR_IN**2))])
    L0 = L / (1 + forces / EA)
    eig = np.linalg.eigvalsh(tangent_stiffness(P, elements, forces, EA, L0, free))
    print(f"tangent stiffness on free DOFs: smallest eigenvalue {eig[0]:.4g} N/m")
    assert eig[0] > 0

    write_yaml(P, tendons, bars, fixed)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
