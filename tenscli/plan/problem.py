"""The optimisation problem of one step of the reference trajectory (Section 3.4.4).

Variables are the nodal positions (the thesis's choice, Section 3.4.3). The
linear equalities -- joints (3.16), desired positions (3.16 with A_eqP) and
mirror symmetries -- are eliminated up front: ``p = c + T z`` with z the
remaining variables. Everything else is a smooth function of z with an exact
Jacobian:

equalities
    bar lengths (3.18), nodes on the second-order shape (5.1), user shape
    expressions (3.17);
inequalities (>= 0, each scaled to O(1))
    minimum tendon length (3.19), integrity (F_t* >= alpha on the QP's active
    set, see :mod:`tenscli.plan.forces`), tendon yield (3.12), bar buckling
    and yield (3.13)-(3.14), bar condition numbers (Section 3.1) for the bars
    they concern, clearance of the element pairs that come close (Section
    3.2); the force change (3.15) couples two steps and is added by the solver.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tenscli.checks.collision import candidate_pairs, element_segments, segment_distances
from tenscli.checks.manipulability import bar_jacobians
from tenscli.errors import StructureError
from tenscli.model.base import DIRECTIONS
from tenscli.model.kinematics import element_lengths, length_jacobian
from tenscli.model.structure import Structure
from tenscli.plan.expressions import ExpressionError, ShapeExpression, compile_expression
from tenscli.plan.forces import ForceState, force_state
from tenscli.plan.shapes import second_order_curve
from tenscli.plan.spec import PlanSpec
from tenscli.model.labels import bar_label, element_label, tendon_label

#: Inequalities are imposed this much (relative) inside their bounds, so that the
#: independent verification with the exact bounds passes despite rounding.
SAFETY = 1e-9
#: Element pairs closer than this many times the sum of their radii are watched.
COLLISION_WATCH = 4.0
#: ``solver: auto`` plans with IPOPT (:mod:`tenscli.plan.nlp`) above this many free coordinates.
IPOPT_ABOVE = 120


@dataclass(frozen=True)
class Block:
    """One family of constraint rows: values, Jacobian w.r.t. z, and what each row is."""

    name: str
    values: np.ndarray
    jacobian: np.ndarray
    labels: np.ndarray  # object array of str, one per row
    fixed: np.ndarray | None = None  # equality rows that depend on no free coordinate (None: none)


@dataclass
class StepEval:
    """Everything about one step at one z."""

    P: np.ndarray
    L_t: np.ndarray
    dL_t: np.ndarray
    F: np.ndarray
    dF: np.ndarray
    forces: ForceState
    eq: list[Block]
    ineq: list[Block]
    condition: np.ndarray
    dcondition: np.ndarray


class PlanContext:
    """The fixed data of a plan: variable map, shape, limits, compiled expressions."""

    def __init__(self, structure: Structure, plan: PlanSpec, loc_prefix: tuple = ("plan",)):
        self.structure = structure
        self.plan = plan
        s = structure
        n, dim = s.n_nodes, s.dim
        self.n, self.dim = n, dim
        self.steps = plan.steps
        p0 = s.nodes.reshape(-1).copy()
        self.p0 = p0
        fixed = s.supported.reshape(-1).copy()
        values = p0.copy()
        for d in plan.desired_positions:
            for j, direction in enumerate(d.fixed):
                idx = (d.node - 1) * dim + DIRECTIONS.index(direction)
                fixed[idx] = True
                if d.value is not None:
                    values[idx] = d.value[j]
        # p = c + T z: fixed coordinates in c, mirror images follow their node.
        image_of: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}
        for m in plan.symmetry:
            normal = np.asarray(m.normal, float)
            normal = normal / np.linalg.norm(normal)
            R = np.eye(dim) - 2 * np.outer(normal, normal)
            d = 2 * (normal @ np.asarray(m.point, float)) * normal
            image_of[m.image - 1] = (m.node - 1, R, d)
        columns: dict[int, int] = {}
        for i in range(n * dim):
            if not fixed[i] and i // dim not in image_of:
                columns[i] = len(columns)
        T = np.zeros((n * dim, len(columns)))
        c = np.where(fixed, values, 0.0)
        for i, j in columns.items():
            T[i, j] = 1.0
        for image, (node, R, d) in image_of.items():
            rows = slice(image * dim, (image + 1) * dim)
            src = slice(node * dim, (node + 1) * dim)
            T[rows] = R @ T[src]
            c[rows] = R @ c[src] + d
        self.T, self.c = T, c
        free_mask = np.any(T != 0, axis=1)
        self.free = np.flatnonzero(free_mask)
        self.n_z = T.shape[1]
        self.z0 = np.linalg.lstsq(T, p0 - c, rcond=None)[0]
        self.L_b0 = s.bar_lengths
        self.length_scale = float(np.mean(self.L_b0))
        con = plan.constraints
        self.L_min = con.min_tendon_length
        self.tendon_max = s.kappa_tendon_yield * s.tendon_yield_force
        self.bar_min = -np.minimum(s.kappa_bar_buckling * s.bar_buckling_force, s.kappa_bar_yield * s.bar_yield_force)
        self.bar_max = s.kappa_bar_yield * s.bar_yield_force
        mfc = con.max_force_change
        if mfc is None:
            self.delta_F = None
        elif mfc.absolute is not None:
            self.delta_F = float(mfc.absolute)
        else:
            self.delta_F = float(mfc.fraction_of_max_tendon_force * np.max(self.tendon_max))
        self.max_condition = con.max_condition_number
        bars = np.arange(s.n_bars) if con.condition_bars is None else np.asarray(con.condition_bars) - 1
        self.condition_bars = bars
        self.collision = s.collision_check if con.collision is None else con.collision
        self.pairs = candidate_pairs(s.elements) if self.collision else np.zeros((0, 2), int)
        self.radii = s.element_radii
        self.expressions: list[ShapeExpression] = []
        for i, text in enumerate(plan.shape_constraints):
            try:
                expression = compile_expression(text, n, dim)
                self.expressions.append(replace(expression, where=f"{'.'.join(map(str, loc_prefix))}.shape_constraints[{i}]"))
            except ExpressionError as exc:
                raise StructureError(f"{'.'.join(map(str, loc_prefix))}.shape_constraints[{i}]: {exc}") from None
        self.tendon_labels = np.array([self.tendon_label(i) for i in range(s.n_tendons)], dtype=object)
        self.bar_labels = np.array([self.bar_label(i) for i in range(s.n_bars)], dtype=object)
        self.element_labels = np.concatenate([self.tendon_labels, self.bar_labels])
        self.pair_labels = np.array(
            [f"{self.element_labels[a]} / {self.element_labels[b]}" for a, b in self.pairs], dtype=object
        )
        self.shape_nodes: list[tuple[int, float]] = []
        if plan.shape is not None:
            for row in plan.shape.rows:
                self.shape_nodes += [(node - 1, row.offset) for node in row.nodes]
        self.shape_labels = np.array([f"node {i + 1}" for i, _ in self.shape_nodes], dtype=object)
        self.expression_labels = np.array([f"'{e.text}'" for e in self.expressions], dtype=object)
        # Equality rows that no variable moves: they hold at every step or make it infeasible.
        node_free = free_mask.reshape(n, dim)
        self.bar_fixed = ~node_free[s.bars].any(axis=(1, 2))
        shape = plan.shape
        self.shape_fixed = np.array(
            [not (node_free[i, DIRECTIONS.index(shape.along)] or node_free[i, DIRECTIONS.index(shape.across)])
             for i, _ in self.shape_nodes], dtype=bool)
        self.expression_fixed = np.array([not free_mask[list(e.depends)].any() for e in self.expressions], dtype=bool)
        self.solver = self._step_solver(plan.solver)

    def _step_solver(self, asked: str) -> str:
        """``slsqp`` or ``ipopt`` for ``asked`` (PlanSpec.solver): auto is IPOPT above IPOPT_ABOVE free coordinates."""
        from tenscli.plan import nlp

        why_not = nlp.supports(self)
        if asked == "ipopt" and why_not:
            raise StructureError(f"plan.solver: ipopt cannot plan this shape change: {why_not}; use slsqp")
        if asked == "auto":
            return "ipopt" if self.n_z > IPOPT_ABOVE and why_not is None else "slsqp"
        return asked

    # -- helpers -------------------------------------------------------------------
    def positions(self, z: np.ndarray) -> np.ndarray:
        """Nodal positions P (n, dim) for variables z."""
        return (self.c + self.T @ z).reshape(self.n, self.dim)

    def breakpoints(self, k: int) -> tuple[float, float, float, float]:
        shape = self.plan.shape
        return tuple(x + k * shape.step for x in shape.breakpoints)

    def shape_residuals(self, P: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance of each shape node from its curve, across [m], and its gradient (rows, n dim)."""
        shape = self.plan.shape
        if shape is None or not self.shape_nodes:
            return np.zeros(0), np.zeros((0, self.n * self.dim))
        a, c = DIRECTIONS.index(shape.along), DIRECTIONS.index(shape.across)
        nodes = np.array([i for i, _ in self.shape_nodes])
        offsets = np.array([o for _, o in self.shape_nodes])
        y, dy = second_order_curve(P[nodes, a], self.breakpoints(k), shape.height, shape.baseline)
        r = P[nodes, c] - y - offsets
        G = np.zeros((nodes.size, self.n * self.dim))
        G[np.arange(nodes.size), nodes * self.dim + c] = 1.0
        G[np.arange(nodes.size), nodes * self.dim + a] = -dy
        return r, G

    def condition_numbers(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Condition numbers of the chosen bars and their gradient w.r.t. p (rows, n dim).

        d sigma_i = u_i^T dJ v_i (simple singular values); dJ/dp holds the
        tendon-length Hessians (I - u u^T)/L.
        """
        s = self.structure
        n, dim = self.n, self.dim
        bars = self.condition_bars
        Js = bar_jacobians(P, s.tendons, s.bars[bars], s.supported)
        t = P[s.tendons[:, 1]] - P[s.tendons[:, 0]]
        L = np.linalg.norm(t, axis=1)
        u = t / L[:, None]
        Q = (np.eye(dim)[None] - u[:, :, None] * u[:, None, :]) / L[:, None, None]
        free = ~s.supported
        cond = np.zeros(bars.size)
        grad = np.zeros((bars.size, n * dim))
        for r, (b, Jb) in enumerate(zip(bars, Js)):
            i, j = s.bars[b]
            rows = np.flatnonzero(np.any(np.isin(s.tendons, (i, j)), axis=1))
            cols = [(i, d) for d in range(dim) if free[i, d]] + [(j, d) for d in range(dim) if free[j, d]]
            if not cols:
                cond[r] = 1.0  # both nodes fixed: nothing to manipulate
                continue
            U, S, Vt = np.linalg.svd(Jb, full_matrices=False)
            if S.size < len(cols) or S[-1] <= 1e-14 * S[0]:
                cond[r] = np.inf
                continue
            cond[r] = S[0] / S[-1]
            dsig = []
            for which in (0, -1):
                g = np.zeros((n, dim))
                for e_row, e in enumerate(rows):
                    a_e, b_e = s.tendons[e]
                    for col, (node, d) in enumerate(cols):
                        weight = U[e_row, which] * Vt[which, col]
                        if weight == 0.0 or node not in (a_e, b_e):
                            continue
                        # d^2 L_e / d p_node,d d p: +Q at the same node, -Q at the other end
                        other = b_e if node == a_e else a_e
                        g[node] += weight * Q[e, d]
                        g[other] -= weight * Q[e, d]
                dsig.append(g.reshape(-1))
            grad[r] = (dsig[0] * S[-1] - S[0] * dsig[1]) / S[-1] ** 2
        return cond, grad

    def watch_pairs(self, P: np.ndarray) -> np.ndarray:
        """Indices into ``self.pairs`` of the pairs close enough to matter."""
        if not self.pairs.size:
            return np.zeros(0, int)
        d, _ = segment_distances(*element_segments(P, self.structure.elements, self.pairs))
        r = self.radii[self.pairs[:, 0]] + self.radii[self.pairs[:, 1]]
        return np.flatnonzero(d < COLLISION_WATCH * r)

    def clearances(self, P: np.ndarray, watch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearance distance - r1 - r2 of the watched pairs [m] and its gradient (envelope theorem)."""
        n, dim = self.n, self.dim
        pairs = self.pairs[watch]
        if not pairs.size:
            return np.zeros(0), np.zeros((0, n * dim))
        elements = self.structure.elements
        p1, t1, p2, t2 = element_segments(P, elements, pairs)
        d, x = segment_distances(p1, t1, p2, t2)
        vec = p2 + x[:, 1:2] * t2 - p1 - x[:, 0:1] * t1
        unit = vec / np.maximum(d, 1e-300)[:, None]
        G = np.zeros((pairs.shape[0], n, dim))
        rows = np.arange(pairs.shape[0])
        e1, e2 = elements[pairs[:, 0]], elements[pairs[:, 1]]
        np.add.at(G, (rows, e1[:, 0]), -(1 - x[:, 0:1]) * unit)
        np.add.at(G, (rows, e1[:, 1]), -x[:, 0:1] * unit)
        np.add.at(G, (rows, e2[:, 0]), (1 - x[:, 1:2]) * unit)
        np.add.at(G, (rows, e2[:, 1]), x[:, 1:2] * unit)
        clearance = d - self.radii[pairs[:, 0]] - self.radii[pairs[:, 1]]
        return clearance, G.reshape(pairs.shape[0], n * dim)

    # -- labels ---------------------------------------------------------------------
    def tendon_label(self, i: int) -> str:
        return tendon_label(self.structure, i)

    def bar_label(self, i: int) -> str:
        return bar_label(self.structure, i)

    def element_label(self, e: int) -> str:
        return element_label(self.structure, e)

    # -- one step -------------------------------------------------------------------
    def equality_blocks(self, k: int, P: np.ndarray) -> list[Block]:
        """Bar lengths (3.18), the shape (5.1) and shape expressions (3.17) at step k, Jacobians w.r.t. z."""
        s, T = self.structure, self.T
        L_b = element_lengths(P, s.bars)
        dL_b = length_jacobian(P, s.bars) @ T
        eq = [Block("bar length (3.18)", (L_b - self.L_b0) / self.L_b0, dL_b / self.L_b0[:, None], self.bar_labels,
                    self.bar_fixed)]
        r, G = self.shape_residuals(P, k)
        if r.size:
            eq.append(Block("shape (5.1)", r / self.length_scale, (G @ T) / self.length_scale, self.shape_labels,
                            self.shape_fixed))
        if self.expressions:
            p_flat = P.reshape(-1)
            vals, grads = zip(*(e.evaluate(p_flat, k, k / self.steps) for e in self.expressions))
            eq.append(Block("shape expression (3.17)", np.array(vals), np.array(grads) @ T, self.expression_labels,
                            self.expression_fixed))
        return eq

    def fixed_conflicts(self, k: int, P: np.ndarray, tol: float) -> list[str]:
        """The equalities of step k that depend on no free coordinate and do not hold (|residual| > tol).

        No choice of the variables can satisfy them: the step is infeasible whatever the solver does.
        """
        found = []
        for block in self.equality_blocks(k, P):
            for v, label, fixed in zip(block.values, block.labels, block.fixed):
                if fixed and abs(v) > tol:
                    found.append(f"{block.name} {label} cannot hold: it depends on no free coordinate "
                                 f"(residual {v:.3g} at step {k})")
        return found

    def evaluate(self, k: int, z: np.ndarray, active: np.ndarray, watch: np.ndarray, mu_scale: float = 1.0,
                 derivatives: bool = True) -> StepEval:
        """Values and exact Jacobians of every local block of step k at z (without ``derivatives``: the values,
        and None for the Jacobians of the rows that hold forces)."""
        s = self.structure
        T = self.T
        P = self.positions(z)
        n_t, n_b = s.n_tendons, s.n_bars
        L_t = element_lengths(P, s.tendons)
        dL_t = length_jacobian(P, s.tendons) @ T
        fs = force_state(s, P, active, self.free, derivatives=derivatives)
        Tf = T[self.free]
        F = fs.x[: n_t + n_b]
        dF = (fs.dx @ Tf)[: n_t + n_b] if derivatives else None
        dmu = (fs.dmu @ Tf) / mu_scale if derivatives else None

        def scaled(rows, by):
            return None if dF is None else dF[rows] / by

        eq = self.equality_blocks(k, P)
        alpha = s.min_tendon_force
        inactive = ~active
        tendons, bars = np.arange(n_t), np.arange(n_t, n_t + n_b)
        ineq = [
            Block("minimum tendon length (3.19)", (L_t - self.L_min) / self.L_min - SAFETY, dL_t / self.L_min,
                  self.tendon_labels),
            Block("integrity F_t >= alpha (2.59)", (F[:n_t][inactive] - alpha[inactive]) / alpha[inactive] - SAFETY,
                  scaled(tendons[inactive], alpha[inactive, None]), self.tendon_labels[inactive]),
            Block("integrity multiplier (active set)", fs.mu / mu_scale, dmu, self.tendon_labels[active]),
            Block("tendon yield (3.12)", (self.tendon_max - F[:n_t]) / self.tendon_max - SAFETY,
                  scaled(tendons, -self.tendon_max[:, None]), self.tendon_labels),
            Block("bar buckling/yield (3.13)-(3.14)", (F[n_t:] - self.bar_min) / -self.bar_min - SAFETY,
                  scaled(bars, -self.bar_min[:, None]), self.bar_labels),
            Block("bar tensile yield", (self.bar_max - F[n_t:]) / self.bar_max - SAFETY,
                  scaled(bars, -self.bar_max[:, None]), self.bar_labels),
        ]
        needs_condition = self.max_condition is not None or self.plan.objective.manipulability > 0
        cond, dcond = self.condition_numbers(P) if needs_condition else (np.zeros(0), np.zeros((0, P.size)))
        if self.max_condition is not None:
            ineq.append(Block("manipulability (3.1)", (self.max_condition - cond) / self.max_condition - SAFETY,
                              -(dcond @ T) / self.max_condition,
                              self.bar_labels[self.condition_bars]))
        if self.collision and watch.size:
            clr, dclr = self.clearances(P, watch)
            rsum = self.radii[self.pairs[watch, 0]] + self.radii[self.pairs[watch, 1]]
            ineq.append(Block("collision (3.2)", clr / rsum - SAFETY, (dclr @ T) / rsum[:, None],
                              self.pair_labels[watch]))
        return StepEval(P=P, L_t=L_t, dL_t=dL_t, F=F, dF=dF, forces=fs, eq=eq, ineq=ineq,
                        condition=cond, dcondition=dcond @ T)
