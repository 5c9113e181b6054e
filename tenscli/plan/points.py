"""The reference trajectory's points, their result, their checks and the pieces both solvers share.

Every accepted step is checked independently: the statics QP is solved from
scratch at the new shape (:func:`tenscli.statics.solve_statics`) and must
reproduce the planner's forces (:func:`point_problems`, :func:`verify_plan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tenscli.errors import InfeasibleError
from tenscli.checks.manipulability import manipulability
from tenscli.model.kinematics import element_lengths
from tenscli.plan.problem import Block, PlanContext, StepEval
from tenscli.statics import StaticsSolution


#: Feasibility tolerance on the scaled constraints (values are O(1)).
FEAS_TOL = 1e-8


class PlanInfeasibleError(InfeasibleError):
    """A step with no feasible shape; carries the steps that were solved before it."""

    def __init__(self, message: str, partial: "PlanResult | None"):
        super().__init__(message)
        self.partial = partial


@dataclass(frozen=True)
class OperatingPoint:
    """One accepted step of the reference trajectory (forces from the independent statics re-solve)."""

    k: int
    z: np.ndarray
    P: np.ndarray
    statics: StaticsSolution
    tendon_lengths: np.ndarray
    rest_lengths: np.ndarray
    condition: np.ndarray
    objective: float
    iterations: int
    active_switches: int
    status: str
    model_mismatch: float


@dataclass(frozen=True)
class PlanResult:
    """The reference trajectory: operating points 0..steps (0 is the initial shape)."""

    context: PlanContext
    points: tuple[OperatingPoint, ...]
    mode: str
    step_objective: float
    trajectory_objective: float | None
    trajectory_status: str
    complete: bool
    failed_step: int | None = None
    failure: str = ""


def objective_scales(ctx: PlanContext) -> tuple[float, float, float]:
    s = ctx.structure
    n_e = s.n_tendons + s.n_bars
    # a shape that moves less than 1e-6 of the mean bar length per step (step 0, 5e-324) is scaled as no shape,
    # and a force scale below 1e-9 of the largest tendon force (alpha = 0): their squares would divide by zero
    step = abs(ctx.plan.shape.step) if ctx.plan.shape is not None else 0.0
    step = step if step >= 1e-6 * ctx.length_scale else 0.01 * ctx.length_scale
    s_L = s.n_tendons * step**2
    F_max = float(np.max(ctx.tendon_max))
    s_dF = n_e * max(ctx.delta_F if ctx.delta_F else float(np.max(s.min_tendon_force)), 1e-9 * F_max) ** 2
    s_F = n_e * F_max**2
    return s_L, s_dF, s_F


def control_effort(L_t: np.ndarray, L_prev: np.ndarray) -> float:
    """One term of Eq. (3.20): (L_t,k - L_t,k-1)^T (L_t,k - L_t,k-1) [m^2]."""
    d = L_t - L_prev
    return float(d @ d)


def step_objective(ctx: PlanContext, ev: StepEval, L_prev, F_prev, scales) -> tuple[float, np.ndarray]:
    """The weighted objective of one step (Section 3.4.2), scaled to O(1), and its gradient."""
    w = ctx.plan.objective
    s_L, s_dF, s_F = scales
    f, g = 0.0, np.zeros(ev.dL_t.shape[1])
    if w.control_effort:
        d = ev.L_t - L_prev
        f += w.control_effort * (d @ d) / s_L
        g += w.control_effort * 2 * (d @ ev.dL_t) / s_L
    if w.force_changes:
        d = ev.F - F_prev
        f += w.force_changes * (d @ d) / s_dF
        g += w.force_changes * 2 * (d @ ev.dF) / s_dF
    if w.forces:
        f += w.forces * (ev.F @ ev.F) / s_F
        g += w.forces * 2 * (ev.F @ ev.dF) / s_F
    if w.manipulability:
        c = ev.condition
        f += w.manipulability * (c @ c) / c.size
        g += w.manipulability * 2 * (c @ ev.dcondition) / c.size
    return f, g


def stack(blocks: list[Block], n: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The blocks' values and Jacobians one above the other (the Jacobian None where a block has none)."""
    blocks = [b for b in blocks if b.values.size]
    if not blocks:
        return np.zeros(0), np.zeros((0, n))
    values = np.concatenate([b.values for b in blocks])
    if any(b.jacobian is None for b in blocks):
        return values, None
    return values, np.vstack([b.jacobian for b in blocks])


def nonconstant(block: Block) -> Block:
    """Drop equality rows that do not depend on z (e.g. a shape node whose coordinates are all fixed)."""
    keep = np.any(block.jacobian != 0, axis=1)
    if keep.all():
        return block
    return Block(block.name, block.values[keep], block.jacobian[keep], block.labels[keep])


def violations(blocks_eq: list[Block], blocks_in: list[Block], limit: int = 4) -> list[str]:
    """The worst violated constraints, as readable phrases."""
    found = []
    for b in blocks_eq:
        for v, label in zip(b.values, b.labels):
            if abs(v) > 1e-6:
                found.append((abs(v), f"{b.name} of {label} (residual {v:.3g})"))
    for b in blocks_in:
        for v, label in zip(b.values, b.labels):
            if v < -1e-6:
                found.append((-v, f"{b.name} of {label} (violated by {-v:.3g} of its scale)"))
    found.sort(reverse=True)
    return [text for _, text in found[:limit]]


class Memo:
    """Evaluate a step once per z, shared by objective and constraint callbacks."""

    def __init__(self, fn):
        self.fn, self.z, self.value = fn, None, None

    def __call__(self, z):
        if self.z is None or not np.array_equal(z, self.z):
            self.z, self.value = z.copy(), self.fn(z)
        return self.value


def conditions(ctx: PlanContext, P: np.ndarray) -> np.ndarray:
    """Condition numbers of every bar (Section 3.1), monitored at each operating point."""
    s = ctx.structure
    return manipulability(P, s.tendons, s.bars, s.supported).condition_number


def strongly_active(solution: StaticsSolution) -> np.ndarray:
    """Tendons at alpha with a positive multiplier (a degenerate bound is left to the inequality)."""
    mu = solution.bound_multipliers
    scale = float(np.max(mu)) if mu.size and np.max(mu) > 0 else 1.0
    return solution.active & (mu > 1e-9 * scale)


def plan_result(ctx, points, mode, complete, failed=None, failure="", trajectory_objective=None, trajectory_status="not run"):
    total = float(sum(p.objective for p in points))
    return PlanResult(ctx, tuple(points), mode, total, trajectory_objective, trajectory_status, complete, failed, failure)


def _mirror(m, point: np.ndarray) -> np.ndarray:
    """The mirror image of ``point`` in the plane of symmetry ``m``."""
    n = np.asarray(m.normal, float) / np.linalg.norm(m.normal)
    return point - 2 * ((point - np.asarray(m.point, float)) @ n) * n


def verify_plan(plan: PlanResult, tol: float = 1e-9) -> list[str]:
    """Independent check of every constraint at every operating point, from positions and re-solved forces."""
    out = []
    for prev, p in zip((None,) + plan.points[:-1], plan.points):
        out += point_problems(plan.context, p, None if prev is None else prev.statics.forces, tol)
    return out


def point_problems(ctx: PlanContext, p: OperatingPoint, F_prev: np.ndarray | None, tol: float = 1e-9) -> list[str]:
    """The constraints one operating point violates, checked from its positions and re-solved forces."""
    s = ctx.structure
    P = p.P
    L_t = element_lengths(P, s.tendons)
    L_b = element_lengths(P, s.bars)
    F = p.statics.forces
    held = ~np.any(ctx.T != 0, axis=1) if p.k > 0 else s.supported.reshape(-1)  # step 0: the initial shape
    p_flat = P.reshape(-1)
    checks = {
        "bar length (3.18)": np.max(np.abs(L_b - ctx.L_b0) / ctx.L_b0) <= 1e-10,
        "joints and desired positions (3.16)": np.max(np.abs((p_flat - ctx.c)[held]), initial=0.0) <= 1e-10,
        "mirror symmetry": all(
            np.max(np.abs(_mirror(m, P[m.node - 1]) - P[m.image - 1])) <= 1e-10 for m in ctx.plan.symmetry
        ),
        "minimum tendon length (3.19)": np.all(L_t >= ctx.L_min * (1 - tol)),
        "integrity (2.59)": np.all(p.statics.tendon_forces >= s.min_tendon_force * (1 - tol)),
        "tendon yield (3.12)": np.all(p.statics.tendon_forces <= ctx.tendon_max * (1 + tol)),
        "bar buckling/yield (3.13)-(3.14)": np.all(p.statics.bar_forces >= ctx.bar_min * (1 + tol)),
        "bar tensile yield": np.all(p.statics.bar_forces <= ctx.bar_max * (1 + tol)),
    }
    if p.k > 0:
        for e in ctx.expressions:
            checks[f"shape expression (3.17) '{e.text}'"] = abs(e.evaluate(p_flat, p.k, p.k / ctx.steps)[0]) <= 1e-9
        r, _ = ctx.shape_residuals(P, p.k)
        checks["shape (5.1)"] = not r.size or np.max(np.abs(r)) <= 1e-8
        if ctx.delta_F is not None and F_prev is not None:
            checks["force change (3.15)"] = np.max(np.abs(F - F_prev)) <= ctx.delta_F * (1 + tol)
    if ctx.max_condition is not None:
        checks["manipulability (3.1)"] = np.all(p.condition[ctx.condition_bars] <= ctx.max_condition * (1 + tol))
    if ctx.collision:
        from tenscli.checks.collision import collisions

        checks["collision (3.2)"] = not collisions(P, s.elements, ctx.radii).colliding.any()
    return [f"step {p.k}: {name} violated" for name, ok in checks.items() if not ok]
