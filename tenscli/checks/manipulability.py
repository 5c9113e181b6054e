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

    ``supported`` (n_nodes, dim) bool marks fixed coordinates (default: none).
    """
    n, dim = P.shape
    J = length_jacobian(P, tendons).reshape(len(tendons), n, dim)
    free = np.ones((n, dim), bool) if supported is None else ~np.asarray(supported, bool)
    out = []
    for i, j in bars:
        rows = np.flatnonzero(np.any(np.isin(tendons, (i, j)), axis=1))
        out.append(np.hstack([J[rows, i, :][:, free[i]], J[rows, j, :][:, free[j]]]))
    return out


def manipulability(
    P: np.ndarray, tendons: np.ndarray, bars: np.ndarray, supported: np.ndarray | None = None
) -> Manipulability:
    """Minimum singular value and condition number of every bar's Jacobian (Section 3.1)."""
    dim = P.shape[1]
    smin, smax, count = [], [], []
    for Jb in bar_jacobians(P, tendons, bars, supported):
        s = np.linalg.svd(Jb, compute_uv=False) if Jb.size else np.zeros(0)
        full = np.zeros(Jb.shape[1])
        full[: s.size] = s[: Jb.shape[1]]
        smin.append(full.min())
        smax.append(full.max())
        count.append(Jb.shape[0])
    smin, smax = np.array(smin), np.array(smax)
    tol = 2 * dim * np.finfo(float).eps * np.maximum(smax, 1e-300) * 10
    singular = smin <= tol
    with np.errstate(divide="ignore"):
        cond = np.where(singular, np.inf, smax / np.where(singular, 1.0, smin))
    return Manipulability(smin, smax, cond, singular, np.array(count))
