"""The force density method (Schek 1974; Tibert and Pellegrino 2003 for tensegrities).

With force densities q_e = F_e / L_e (tension positive, bars negative) the equilibrium of
node i, sum_e q_e (p_j - p_i) + w_i = 0, is linear in the coordinates:

    D p = w,   D = C^T diag(q) C   (n_nodes x n_nodes, one system per coordinate),

C the element-node incidence matrix (+1 at the start, -1 at the end node). With the fixed
coordinates p_x given, the free ones solve D_ff p_f = w_f - D_fx p_x, one sparse
factorisation per coordinate direction (a direction's fixed set may differ from another's).
Loads may depend on the shape (the half bar weights m g / 2 of Eq. 2.46 change with the bar
lengths): they are re-evaluated and the system solved again until the shape settles.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
from scipy import sparse

from tenscli.errors import InfeasibleError


class FDMResult(NamedTuple):
    """The shape found: ``nodes (n_nodes, dim)`` [m], and how many load updates it took."""

    nodes: np.ndarray
    iterations: int
    change: float


def density_matrix(elements: np.ndarray, force_densities: np.ndarray, n_nodes: int) -> sparse.csc_matrix:
    """D = C^T diag(q) C, sparse ``(n_nodes, n_nodes)``."""
    elements = np.asarray(elements, dtype=int).reshape(-1, 2)
    m = elements.shape[0]
    C = sparse.csr_matrix((np.r_[np.ones(m), -np.ones(m)], (np.r_[np.arange(m), np.arange(m)],
                                                           np.r_[elements[:, 0], elements[:, 1]])), shape=(m, n_nodes))
    return (C.T @ sparse.diags(np.asarray(force_densities, float)) @ C).tocsc()


def force_density_method(
    *,
    nodes: np.ndarray,
    elements: np.ndarray,
    force_densities: np.ndarray,
    fixed: np.ndarray,
    loads: Callable[[np.ndarray], np.ndarray] | np.ndarray | None = None,
    max_iterations: int = 50,
    tol: float = 1e-12,
) -> FDMResult:
    """Coordinates in equilibrium with ``force_densities`` [N/m] (elements in the order of ``elements``).

    ``nodes (n, dim)`` gives the fixed coordinates (the free ones only start the load
    iteration); ``fixed (n, dim)`` bool marks them. ``loads`` [N]: an array ``(n, dim)``, or a
    function of the current nodes returning one. Raises InfeasibleError when a direction's
    D_ff is singular (a free part with no fixed coordinate to hold it: fix more).
    """
    from scipy.sparse.linalg import splu

    P = np.array(nodes, dtype=float)
    n, dim = P.shape
    fixed = np.asarray(fixed, bool).reshape(n, dim)
    D = density_matrix(elements, force_densities, n)
    factors = []
    for d in range(dim):
        free = np.flatnonzero(~fixed[:, d])
        if free.size == 0:
            factors.append((free, None))
            continue
        try:
            lu = splu(D[free][:, free].tocsc())
        except RuntimeError:
            lu = None
        if lu is None or not np.all(np.isfinite(lu.U.diagonal())) or np.min(np.abs(lu.U.diagonal())) <= 1e-12 * abs(D).max():
            raise InfeasibleError(f"formfind: the force density matrix is singular in direction {'xyz'[d]}: the free "
                                  "nodes are not held (fix more coordinates, or change the force densities)")
        factors.append((free, lu))
    change, previous = np.inf, np.inf
    for iteration in range(1, max_iterations + 1):
        w = np.zeros((n, dim)) if loads is None else np.asarray(loads(P) if callable(loads) else loads, float)
        new = P.copy()
        for d, (free, lu) in enumerate(factors):
            if lu is None:
                continue
            rhs = w[free, d] - D[free] @ np.where(fixed[:, d], P[:, d], 0.0)
            new[free, d] = lu.solve(rhs)
        change = float(np.max(np.abs(new - P)))
        P = new
        size = max(1.0, float(np.max(np.abs(P))))
        if not callable(loads) or change <= tol * size or (change >= previous and change <= 1e-9 * size):
            break  # settled, or down to rounding (the change no longer shrinks)
        previous = change
    return FDMResult(P, iteration, change)
