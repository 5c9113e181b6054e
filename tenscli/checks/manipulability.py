"""Manipulability of each bar, Section 3.1.2.

For bar b the Jacobian of Eq. (3.4)-(3.6), restricted to the tendons attached
to that bar and to that bar's nodal coordinates, is a ``(k_b, 2 dim)`` matrix
(k_b tendons on the bar's two nodes). Its singular values give the minimum
singular value and the condition number sigma_max / sigma_min of the bar; a
rank-deficient matrix (including fewer tendons than columns) is singular.

Columns of supported (fixed) coordinates are left out: a joint, not a tendon,
holds those directions, so they are no loss of manipulability. (The thesis
does not discuss supported bars; without this every bar on a pinned node of
the tower would count as singular.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tenscli.model.kinematics import length_jacobian


@dataclass(frozen=True)
class Manipulability:
    """Per-bar manipulability indices. Arrays of shape ``(n_b,)``; condition number inf when singular."""

    sigma_min: np.ndarray
    sigma_max: np.ndarray
    condition_number: np.ndarray
    singular: np.ndarray
    tendon_count: np.ndarray


def bar_jacobians(
    P: np.ndarray, tendons: np.ndarray, bars: np.ndarray, supported: np.ndarray | None = None
) -> list[np.ndarray]:
    """J_b for each bar: rows are the tendons attached to the bar, columns the bar's free coordinates.

    ``supported`` (n_nodes, dim) bool marks fixed coordinates (default: none). The rows of
    bar (i, j) are those of the length Jacobian (Eq. 3.4-3.5): -u_e at a tendon's start
    node, +u_e at its end; the tendons at each node come from a node-to-tendon index,
    so the cost is linear in the structure's size.
    """
    n, dim = P.shape
    tendons = np.asarray(tendons, dtype=int).reshape(-1, 2)
    t = P[tendons[:, 1]] - P[tendons[:, 0]]
    u = t / np.linalg.norm(t, axis=1, keepdims=True)
    free = np.ones((n, dim), bool) if supported is None else ~np.asarray(supported, bool)
    ends = tendons.reshape(-1)
    order = np.argsort(ends, kind="stable")
    starts = np.searchsorted(ends[order], np.arange(n + 1))
    at_node = [order[starts[k]:starts[k + 1]] // 2 for k in range(n)]
    out = []
    for i, j in bars:
        rows = np.union1d(at_node[i], at_node[j])
        blocks = []
        for node in (i, j):
            sign = (tendons[rows, 1] == node).astype(float) - (tendons[rows, 0] == node)
            blocks.append((sign[:, None] * u[rows])[:, free[node]])
        out.append(np.hstack(blocks))
    return out


def manipulability(
    P: np.ndarray, tendons: np.ndarray, bars: np.ndarray, supported: np.ndarray | None = None
) -> Manipulability:
    """Minimum singular value and condition number of every bar's Jacobian (Section 3.1)."""
    dim = P.shape[1]
    Js = bar_jacobians(P, tendons, bars, supported)
    smin, smax = np.zeros(len(Js)), np.zeros(len(Js))
    shapes: dict[tuple[int, int], list[int]] = {}
    for b, Jb in enumerate(Js):
        shapes.setdefault(Jb.shape, []).append(b)
    for (rows, cols), members in shapes.items():  # one batched SVD per matrix shape
        if rows == 0 or cols == 0:
            continue
        s = np.linalg.svd(np.stack([Js[b] for b in members]), compute_uv=False)
        full = np.zeros((len(members), cols))
        full[:, : s.shape[1]] = s[:, :cols]
        smin[members], smax[members] = full.min(axis=1), full.max(axis=1)
    count = [Jb.shape[0] for Jb in Js]
    tol = 2 * dim * np.finfo(float).eps * np.maximum(smax, 1e-300) * 10
    singular = smin <= tol
    with np.errstate(divide="ignore"):
        cond = np.where(singular, np.inf, smax / np.where(singular, 1.0, smin))
    return Manipulability(smin, smax, cond, singular, np.array(count))
