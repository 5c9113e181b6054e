"""Whole-structure rules of a plan section: every node, bar and direction it names must exist."""

from __future__ import annotations

import numpy as np

from tenscli.model.base import DIRECTIONS
from tenscli.model.structure import Structure, TopologyProblem, node_out_of_range
from tenscli.plan.expressions import ExpressionError, compile_expression
from tenscli.plan.spec import MAX_SHAPE_SIZE, MIN_CURVE_PART, MIN_FORCE_CHANGE, PlanSpec


def _node(node: int, structure: Structure, loc: tuple, what: str) -> None:
    if not 1 <= node <= structure.n_nodes:
        raise TopologyProblem(loc, f"{what}: {node_out_of_range(node, structure.n_nodes)}")


def _direction(direction: str, structure: Structure, loc: tuple, what: str) -> None:
    if DIRECTIONS.index(direction) >= structure.dim:
        raise TopologyProblem(loc, f"{what}: direction '{direction}' in a {structure.dim}-D structure")


def _shape_size(shape, structure: Structure) -> None:
    """Height and step at most MAX_SHAPE_SIZE times the structure's size, the curve's rising and falling parts
    at least MIN_CURVE_PART of it (so A of Eq. 5.1 and every breakpoint stay finite for any step)."""
    size = float(np.max(np.ptp(structure.nodes, axis=0)))
    for key in ("height", "step"):
        value = getattr(shape, key)
        if abs(value) > MAX_SHAPE_SIZE * size:
            raise TopologyProblem(("shape", key), f"must be in [-{MAX_SHAPE_SIZE * size:.4g}, {MAX_SHAPE_SIZE * size:.4g}] m "
                                  f"({MAX_SHAPE_SIZE:g} times the structure's size, {size:.4g} m) (got {value!r})")
    x0, x1, x2, x3 = shape.breakpoints
    if min(x1 - x0, x3 - x2) < MIN_CURVE_PART * size:
        raise TopologyProblem(("shape", "breakpoints"), f"x1 - x0 and x3 - x2 must be at least {MIN_CURVE_PART * size:.4g} m "
                              f"({MIN_CURVE_PART:g} of the structure's size, {size:.4g} m) (got {list(shape.breakpoints)})")


def _force_change(plan: PlanSpec, structure: Structure) -> None:
    """Delta F at least MIN_FORCE_CHANGE of the largest allowed tendon force: below it no force may change
    (to rounding), and its squares underflow in the planner's scaling."""
    mfc = plan.constraints.max_force_change
    if mfc is None or structure.n_tendons == 0:  # no tendons: the statics names that
        return
    largest = float(np.max(structure.kappa_tendon_yield * structure.tendon_yield_force))
    if mfc.absolute is not None and mfc.absolute < MIN_FORCE_CHANGE * largest:
        raise TopologyProblem(("constraints", "max_force_change", "absolute"),
                              f"must be at least {MIN_FORCE_CHANGE * largest:.4g} N ({MIN_FORCE_CHANGE:g} of the largest "
                              f"allowed tendon force, {largest:.4g} N) (got {mfc.absolute!r})")
    if mfc.fraction_of_max_tendon_force is not None and mfc.fraction_of_max_tendon_force < MIN_FORCE_CHANGE:
        raise TopologyProblem(("constraints", "max_force_change", "fraction_of_max_tendon_force"),
                              f"must be in [{MIN_FORCE_CHANGE:g}, 1] (got {mfc.fraction_of_max_tendon_force!r})")


def check_plan(plan: PlanSpec, structure: Structure) -> None:
    """Raise :class:`TopologyProblem` (location relative to the plan) for the first broken rule."""
    dim = structure.dim
    if plan.shape is not None:
        shape = plan.shape
        _shape_size(shape, structure)
        for key in ("along", "across"):
            _direction(getattr(shape, key), structure, ("shape", key), f"shape.{key}")
        seen: set[int] = set()
        for r, row in enumerate(shape.rows):
            for j, node in enumerate(row.nodes):
                loc = ("shape", "rows", r, "nodes", j)
                _node(node, structure, loc, "shape row")
                if node in seen:
                    raise TopologyProblem(loc, f"node {node} is on two shape rows")
                seen.add(node)
    held: set[tuple[int, str]] = set()
    for i, d in enumerate(plan.desired_positions):
        loc = ("desired_positions", i)
        _node(d.node, structure, loc + ("node",), "desired position")
        for direction in d.fixed:
            _direction(direction, structure, loc + ("fixed",), f"desired position of node {d.node}")
            if (d.node, direction) in held:
                raise TopologyProblem(loc + ("fixed",), f"node {d.node} {direction} is held twice")
            held.add((d.node, direction))
        if d.value is not None and len(d.value) != len(d.fixed):
            raise TopologyProblem(loc + ("value",), f"desired position of node {d.node}: {len(d.fixed)} directions but {len(d.value)} values")
    for i, m in enumerate(plan.symmetry):
        loc = ("symmetry", i)
        _node(m.node, structure, loc + ("node",), "symmetry")
        _node(m.image, structure, loc + ("image",), "symmetry")
        if m.node == m.image:
            raise TopologyProblem(loc + ("image",), f"node {m.node} cannot be its own mirror image")
        for key in ("point", "normal"):
            if len(getattr(m, key)) != dim:
                raise TopologyProblem(loc + (key,), f"symmetry {key}: expected {dim} components")
        normal = np.asarray(m.normal, float)
        if not np.linalg.norm(normal) >= 1e-12:
            raise TopologyProblem(loc + ("normal",), f"symmetry normal is zero (length {np.linalg.norm(normal):g}; "
                                  "at least 1e-12)")
        if any(other.image == m.node for other in plan.symmetry):
            raise TopologyProblem(loc + ("node",), f"node {m.node} is itself a mirror image; mirror from its source node instead")
        if sum(other.image == m.image for other in plan.symmetry) > 1:
            raise TopologyProblem(loc + ("image",), f"node {m.image} is the mirror image in two symmetries")
        if any(d.node == m.image for d in plan.desired_positions):
            raise TopologyProblem(loc + ("image",), f"node {m.image} is a mirror image; hold its source node {m.node} instead")
        if structure.supported[m.image - 1].any():
            raise TopologyProblem(loc + ("image",), f"node {m.image} is supported; it cannot also be a mirror image")
        n = normal / np.linalg.norm(normal)
        p, q = structure.nodes[m.node - 1], structure.nodes[m.image - 1]
        mirrored = p - 2 * ((p - np.asarray(m.point, float)) @ n) * n
        if np.linalg.norm(mirrored - q) > 1e-9 * max(1.0, float(np.max(np.abs(structure.nodes)))):
            raise TopologyProblem(loc, f"the initial shape is not symmetric: node {m.image} is not the mirror image of node {m.node}")
    for i, text in enumerate(plan.shape_constraints):
        try:
            compile_expression(text, structure.n_nodes, dim)
        except ExpressionError as exc:
            raise TopologyProblem(("shape_constraints", i), str(exc)) from None
    _force_change(plan, structure)
    if plan.constraints.condition_bars is not None:
        for j, b in enumerate(plan.constraints.condition_bars):
            if not 1 <= b <= structure.n_bars:
                raise TopologyProblem(("constraints", "condition_bars", j), f"bar {b} is out of range; the structure has {structure.n_bars} bars")
