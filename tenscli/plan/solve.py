"""Solvers of the reference trajectory: step by step (Section 3.4.4) and whole trajectory.

Step by step: each step k minimises its term of Eq. (3.20),
``(L_t,k - L_t,k-1)^T (L_t,k - L_t,k-1)`` (plus the other weighted objective
terms), over the nodal positions, warm-started from step k-1, with SciPy's
SLSQP and the exact Jacobians of :mod:`tenscli.plan.problem`. The forces
inside the constraints are the statics QP's own (on its active set, see
:mod:`tenscli.plan.forces`); when a tendon reaches alpha or an active bound's
multiplier reaches zero, the active set is switched and the step solved again.
Every accepted step is then checked independently: the statics QP is solved
from scratch at the new shape (:func:`tenscli.statics.solve_statics`) and
must reproduce the planner's forces.

Whole trajectory: all steps jointly, minimising the sum of Eq. (3.20),
warm-started from the step-by-step plan, on the active sets found there. The
joint optimum is accepted only if it is feasible, verified like the step plan,
and not worse than the step-by-step plan; otherwise the step-by-step plan is
kept and the report says why.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from tenscli.errors import InfeasibleError
from tenscli.checks.manipulability import manipulability
from tenscli.plan.problem import Block, PlanContext, StepEval
from tenscli.statics import GRAVITY, StaticsSolution, rest_lengths, solve_statics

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


def _objective_scales(ctx: PlanContext) -> tuple[float, float, float]:
    s = ctx.structure
    n_e = s.n_tendons + s.n_bars
    step = abs(ctx.plan.shape.step) if ctx.plan.shape is not None else 0.01 * ctx.length_scale
    s_L = s.n_tendons * step**2
    s_dF = n_e * (ctx.delta_F if ctx.delta_F else float(np.max(s.min_tendon_force))) ** 2
    s_F = n_e * float(np.max(ctx.tendon_max)) ** 2
    return s_L, s_dF, s_F


def control_effort(L_t: np.ndarray, L_prev: np.ndarray) -> float:
    """One term of Eq. (3.20): (L_t,k - L_t,k-1)^T (L_t,k - L_t,k-1) [m^2]."""
    d = L_t - L_prev
    return float(d @ d)


def _step_objective(ctx: PlanContext, ev: StepEval, L_prev, F_prev, scales) -> tuple[float, np.ndarray]:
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


def _force_change_block(ctx: PlanContext, ev: StepEval, F_prev: np.ndarray, dF_prev: np.ndarray | None = None):
    """Eq. (3.15) between this step and the previous: ``Delta F -+ (F_k - F_k-1) >= 0``, scaled by Delta F."""
    if ctx.delta_F is None:
        return None
    d = (ev.F - F_prev) / ctx.delta_F
    J = ev.dF / ctx.delta_F
    labels = ctx.element_labels
    up = Block("maximum force change (3.15)", 1.0 - d - 1e-9, -J, labels)
    down = Block("minimum force change (3.15)", 1.0 + d - 1e-9, J, labels)
    return up, down, (-(dF_prev / ctx.delta_F) if dF_prev is not None else None)


def _stack(blocks: list[Block], n: int) -> tuple[np.ndarray, np.ndarray]:
    blocks = [b for b in blocks if b.values.size]
    if not blocks:
        return np.zeros(0), np.zeros((0, n))
    return np.concatenate([b.values for b in blocks]), np.vstack([b.jacobian for b in blocks])


def _nonconstant(block: Block) -> Block:
    """Drop equality rows that do not depend on z (e.g. a shape node whose coordinates are all fixed)."""
    keep = np.any(block.jacobian != 0, axis=1)
    if keep.all():
        return block
    return Block(block.name, block.values[keep], block.jacobian[keep], block.labels[keep])


def _violations(blocks_eq: list[Block], blocks_in: list[Block], limit: int = 4) -> list[str]:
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


class _Memo:
    """Evaluate a step once per z, shared by objective and constraint callbacks."""

    def __init__(self, fn):
        self.fn, self.z, self.value = fn, None, None

    def __call__(self, z):
        if self.z is None or not np.array_equal(z, self.z):
            self.z, self.value = z.copy(), self.fn(z)
        return self.value


def _project(ctx: PlanContext, k: int, z: np.ndarray, active, watch) -> np.ndarray:
    """Gauss-Newton steps onto the equality manifold, so equalities hold to rounding."""
    for _ in range(4):
        ev = ctx.evaluate(k, z, active, watch)
        c, J = _stack([_nonconstant(b) for b in ev.eq], z.size)
        if not c.size or np.max(np.abs(c)) < 1e-15:
            break
        z = z - np.linalg.lstsq(J, c, rcond=None)[0]
    return z


def _solve_step(ctx: PlanContext, k: int, z0: np.ndarray, active: np.ndarray, L_prev, F_prev, scales):
    """One SLSQP solve of step k on a fixed active set. Returns (z, result, evaluation at z, watch)."""
    from scipy.optimize import minimize

    P0 = ctx.positions(z0)
    watch = ctx.watch_pairs(P0)
    mu0 = ctx.evaluate(k, z0, active, watch).forces.mu
    mu_scale = max(1.0, float(np.max(np.abs(mu0)))) if mu0.size else 1.0
    memo = _Memo(lambda z: ctx.evaluate(k, z, active, watch, mu_scale))

    def fun(z):
        return _step_objective(ctx, memo(z), L_prev, F_prev, scales)

    def eq_blocks(z):
        return [_nonconstant(b) for b in memo(z).eq]

    def in_blocks(z):
        ev = memo(z)
        blocks = list(ev.ineq)
        fc = _force_change_block(ctx, ev, F_prev)
        if fc:
            blocks += [fc[0], fc[1]]
        return blocks

    constraints = []
    if _stack(eq_blocks(z0), z0.size)[0].size:
        constraints.append({"type": "eq", "fun": lambda z: _stack(eq_blocks(z), z.size)[0],
                            "jac": lambda z: _stack(eq_blocks(z), z.size)[1]})
    constraints.append({"type": "ineq", "fun": lambda z: _stack(in_blocks(z), z.size)[0],
                        "jac": lambda z: _stack(in_blocks(z), z.size)[1]})
    res = minimize(fun, z0, jac=True, method="SLSQP", constraints=constraints,
                   options={"maxiter": 500, "ftol": 1e-14})
    z = _project(ctx, k, res.x, active, watch)
    ev = ctx.evaluate(k, z, active, watch, mu_scale)
    return z, res, ev, watch, eq_blocks(z), in_blocks(z)


def plan_steps(ctx: PlanContext, progress: Callable[[int, int], None] | None = None) -> PlanResult:
    """The step-by-step reference trajectory (Section 3.4.4) for steps 0..ctx.steps."""
    s = ctx.structure
    EA = s.tendon_youngs_modulus * s.tendon_area
    scales = _objective_scales(ctx)
    P0 = ctx.positions(ctx.z0)
    first = solve_statics(s, GRAVITY, P0)
    if not first.feasible:
        raise PlanInfeasibleError(f"step 0 (the initial shape): {first.message}", None)
    L0 = np.linalg.norm(P0[s.tendons[:, 1]] - P0[s.tendons[:, 0]], axis=1)
    points = [OperatingPoint(0, ctx.z0.copy(), P0, first, L0, rest_lengths(L0, first.tendon_forces, EA),
                             _conditions(ctx, P0), 0.0, 0, 0, "initial shape", 0.0)]
    if progress:
        progress(0, ctx.steps)
    for k in range(1, ctx.steps + 1):
        points.append(_advance(ctx, k, points, scales, EA))
        if progress:
            progress(k, ctx.steps)
    return _result(ctx, points, "step", complete=True)


def _conditions(ctx: PlanContext, P: np.ndarray) -> np.ndarray:
    """Condition numbers of every bar (Section 3.1), monitored at each operating point."""
    s = ctx.structure
    return manipulability(P, s.tendons, s.bars, s.supported).condition_number


def _strongly_active(solution: StaticsSolution) -> np.ndarray:
    """Tendons at alpha with a positive multiplier (a degenerate bound is left to the inequality)."""
    mu = solution.bound_multipliers
    scale = float(np.max(mu)) if mu.size and np.max(mu) > 0 else 1.0
    return solution.active & (mu > 1e-9 * scale)


def _valid_active_sets(ctx: PlanContext, P: np.ndarray, active, reached, released) -> list[np.ndarray]:
    """Active sets that are consistent at P: regular KKT matrix, inactive tendons >= alpha, mu >= 0.

    At a degenerate point (a tendon reaches alpha while every freedom of the
    self-stress is already used) one bound has to leave; each choice is tried.
    """
    from tenscli.plan.forces import force_state

    s = ctx.structure
    alpha = s.min_tendon_force
    base = (active | reached) & ~released
    candidates = [base]
    for j in np.flatnonzero(base):
        c = base.copy()
        c[j] = False
        candidates.append(c)
    valid = []
    for c in candidates:
        fs = force_state(s, P, c, ctx.free)
        F_t = fs.x[: s.n_tendons]
        if fs.regular and np.all(F_t[~c] >= alpha[~c] * (1 - 1e-7)) and np.all(fs.mu >= -1e-9 * max(1.0, np.max(np.abs(fs.mu), initial=0))):
            valid.append(c)
    return valid


def _advance(ctx: PlanContext, k: int, points: list, scales, EA) -> OperatingPoint:
    """Solve step k from the last accepted point, switching the active set where the QP's changes."""
    s = ctx.structure
    prev = points[-1]
    F_prev = prev.statics.forces
    active = _strongly_active(prev.statics)
    z = prev.z.copy()
    iterations, switches = 0, 0
    tried = {active.tobytes()}
    alpha = s.min_tendon_force
    for _ in range(4 * s.n_tendons + 8):
        z, res, ev, watch, eqb, inb = _solve_step(ctx, k, z, active, prev.tendon_lengths, F_prev, scales)
        iterations += int(res.nit)
        c_eq = _stack(eqb, z.size)[0]
        c_in = _stack(inb, z.size)[0]
        feasible = (not c_eq.size or np.max(np.abs(c_eq)) < FEAS_TOL) and (not c_in.size or np.min(c_in) > -FEAS_TOL)
        if not feasible:
            worst = _violations(eqb, inb)
            partial = _result(ctx, points, "step", complete=False, failed=k, failure=f"step {k}: no feasible shape")
            raise PlanInfeasibleError(
                f"step {k} of {ctx.steps} infeasible ({str(res.message).strip()}): " + "; ".join(worst or ["no detail"]),
                partial,
            )
        check = solve_statics(s, GRAVITY, ev.P)
        if not check.feasible:
            raise PlanInfeasibleError(f"step {k}: the statics re-solve is infeasible: {check.message}",
                                      _result(ctx, points, "step", complete=False, failed=k, failure=check.message))
        mismatch = float(np.max(np.abs(check.forces - ev.F)) / np.max(np.abs(check.forces)))
        F_t = ev.F[: s.n_tendons]
        reached = (~active) & (F_t - alpha <= 1e-7 * alpha)
        mu = ev.forces.mu
        released = np.zeros_like(active)
        released[np.flatnonzero(active)] = mu <= 1e-7 * max(1.0, float(np.max(np.abs(mu), initial=0.0)))
        if not (reached.any() or released.any()) and mismatch < 1e-7:
            break
        options = [c for c in _valid_active_sets(ctx, ev.P, active, reached, released) if c.tobytes() not in tried]
        if not options:
            if mismatch < 1e-7:
                break  # on a boundary, but consistent with the QP: accept
            raise PlanInfeasibleError(
                f"step {k}: no consistent active set of the statics QP (integrity, Eq. 2.59) near the shape found",
                _result(ctx, points, "step", complete=False, failed=k, failure="active set"),
            )
        active = options[0]
        tried.add(active.tobytes())
        switches += 1
    L_t = ev.L_t
    return OperatingPoint(
        k, z, ev.P, check, L_t, rest_lengths(L_t, check.tendon_forces, EA), _conditions(ctx, ev.P),
        control_effort(L_t, prev.tendon_lengths), iterations, switches, str(res.message).strip(), mismatch)


def _result(ctx, points, mode, complete, failed=None, failure="", trajectory_objective=None, trajectory_status="not run"):
    total = float(sum(p.objective for p in points))
    return PlanResult(ctx, tuple(points), mode, total, trajectory_objective, trajectory_status, complete, failed, failure)
