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
from tenscli.model.kinematics import element_lengths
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


def _force_change_block(ctx: PlanContext, ev: StepEval, F_prev: np.ndarray) -> tuple[Block, Block] | None:
    """Eq. (3.15) between this step and the previous: ``Delta F -+ (F_k - F_k-1) >= 0``, scaled by Delta F."""
    if ctx.delta_F is None:
        return None
    d = (ev.F - F_prev) / ctx.delta_F
    J = ev.dF / ctx.delta_F
    labels = ctx.element_labels
    up = Block("maximum force change (3.15)", 1.0 - d - 1e-9, -J, labels)
    down = Block("minimum force change (3.15)", 1.0 + d - 1e-9, J, labels)
    return up, down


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


def _solve_step(ctx: PlanContext, k: int, z0: np.ndarray, active: np.ndarray, L_prev, F_prev, scales,
                extra_watch: np.ndarray | None = None):
    """One SLSQP solve of step k on a fixed active set. Returns (z, result, evaluation at z, watch, blocks)."""
    from scipy.optimize import minimize

    P0 = ctx.positions(z0)
    watch = ctx.watch_pairs(P0)
    if extra_watch is not None:
        watch = np.union1d(watch, extra_watch)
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
            blocks += list(fc)
        return blocks

    # Precondition: z = z0 + R w with R R^T the inverse of the Gauss-Newton Hessian of the
    # objective at z0, so that SLSQP's quasi-Newton start (the identity) is close to the truth.
    ev0 = memo(z0)
    H = 2.0 * max(ctx.plan.objective.control_effort, 1e-3) * (ev0.dL_t.T @ ev0.dL_t) / scales[0]
    H += (1e-3 * np.trace(H) / H.shape[0] + 1e-12) * np.eye(H.shape[0])
    R = np.linalg.inv(np.linalg.cholesky(H)).T

    def to_z(w):
        return z0 + R @ w

    constraints = []
    if _stack(eq_blocks(z0), z0.size)[0].size:
        constraints.append({"type": "eq", "fun": lambda w: _stack(eq_blocks(to_z(w)), z0.size)[0],
                            "jac": lambda w: _stack(eq_blocks(to_z(w)), z0.size)[1] @ R})
    constraints.append({"type": "ineq", "fun": lambda w: _stack(in_blocks(to_z(w)), z0.size)[0],
                        "jac": lambda w: _stack(in_blocks(to_z(w)), z0.size)[1] @ R})

    def fun_w(w):
        f, g = fun(to_z(w))
        return f, g @ R

    res = minimize(fun_w, np.zeros(z0.size), jac=True, method="SLSQP", constraints=constraints,
                   options={"maxiter": 500, "ftol": 1e-14})
    res.x = to_z(res.x)
    z = _project(ctx, k, res.x, active, watch)
    ev = ctx.evaluate(k, z, active, watch, mu_scale)
    return z, res, ev, watch, eq_blocks(z), in_blocks(z)


def plan_steps(ctx: PlanContext, progress: Callable[[int, int], None] | None = None) -> PlanResult:
    """The step-by-step reference trajectory (Section 3.4.4) for steps 0..ctx.steps."""
    s = ctx.structure
    EA = s.tendon_youngs_modulus * s.tendon_area
    scales = _objective_scales(ctx)
    P0 = s.nodes.copy()  # step 0 is the initial shape, whatever values the desired positions take later
    first = solve_statics(s, GRAVITY, P0)
    if not first.feasible:
        raise PlanInfeasibleError(f"step 0 (the initial shape): {first.message}", None)
    L0 = element_lengths(P0, s.tendons)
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


def _equality_conflict(ctx: PlanContext, k: int, z: np.ndarray) -> list[str]:
    """If the equalities alone (bar lengths, shape, held coordinates) cannot be met, say which."""
    from scipy.optimize import least_squares

    def residual(z):
        return _stack([_nonconstant(b) for b in ctx.equality_blocks(k, ctx.positions(z))], z.size)

    if not residual(z)[0].size:
        return []
    fit = least_squares(lambda z: residual(z)[0], z, jac=lambda z: residual(z)[1], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if np.max(np.abs(fit.fun)) < 1e-8:
        return []
    blocks = [_nonconstant(b) for b in ctx.equality_blocks(k, ctx.positions(fit.x))]
    return ["the equalities cannot all hold"] + _violations(blocks, [])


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
    extra_watch = np.zeros(0, int)
    conflicts = ctx.fixed_conflicts(k, ctx.positions(z), FEAS_TOL)
    if conflicts:
        raise PlanInfeasibleError(f"step {k} of {ctx.steps} infeasible: " + "; ".join(conflicts[:4]),
                                  _result(ctx, points, "step", complete=False, failed=k, failure=conflicts[0]))
    for _ in range(4 * s.n_tendons + 8):
        z, res, ev, watch, eqb, inb = _solve_step(ctx, k, z, active, prev.tendon_lengths, F_prev, scales, extra_watch)
        iterations += int(res.nit)
        c_eq = _stack(eqb, z.size)[0]
        c_in = _stack(inb, z.size)[0]
        feasible = (not c_eq.size or np.max(np.abs(c_eq)) < FEAS_TOL) and (not c_in.size or np.min(c_in) > -FEAS_TOL)
        F_t = ev.F[: s.n_tendons]
        mu = ev.forces.mu
        mu_tol = max(1.0, float(np.max(np.abs(mu), initial=0.0)))
        # Active set: a tendon reached alpha, or an active bound lost its multiplier. An infeasible
        # end near such a switch is a switch too (SLSQP stops against the bound of the old set).
        slack = 1e-7 if feasible else 1e-2
        reached = (~active) & (F_t - alpha <= slack * alpha)
        released = np.zeros_like(active)
        released[np.flatnonzero(active)] = mu <= slack * mu_tol
        options = [c for c in _valid_active_sets(ctx, ev.P, active, reached, released) if c.tobytes() not in tried]
        if not feasible:
            if options:
                active = options[0]
                tried.add(active.tobytes())
                switches += 1
                continue
            worst = _equality_conflict(ctx, k, z) or _violations(eqb, inb)
            partial = _result(ctx, points, "step", complete=False, failed=k, failure=f"step {k}: no feasible shape")
            raise PlanInfeasibleError(
                f"step {k} of {ctx.steps} infeasible ({str(res.message).strip()}): " + "; ".join(worst or ["no detail"]),
                partial,
            )
        if ctx.collision:  # a pair that was far at the start of the step may have come into contact
            from tenscli.checks.collision import collisions

            hits = np.setdiff1d(np.flatnonzero(collisions(ev.P, s.elements, ctx.radii).colliding), watch)
            if hits.size:
                extra_watch = np.union1d(extra_watch, hits)
                continue
        check = solve_statics(s, GRAVITY, ev.P)
        if not check.feasible:
            raise PlanInfeasibleError(f"step {k}: the statics re-solve is infeasible: {check.message}",
                                      _result(ctx, points, "step", complete=False, failed=k, failure=check.message))
        mismatch = float(np.max(np.abs(check.forces - ev.F)) / np.max(np.abs(check.forces)))
        if not (reached.any() or released.any()) and mismatch < 1e-7:
            break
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
    else:
        raise PlanInfeasibleError(
            f"step {k}: the statics QP's active set did not settle after {switches} switches (integrity, Eq. 2.59)",
            _result(ctx, points, "step", complete=False, failed=k, failure="active set did not settle"),
        )
    L_t = ev.L_t
    point = OperatingPoint(
        k, z, ev.P, check, L_t, rest_lengths(L_t, check.tendon_forces, EA), _conditions(ctx, ev.P),
        control_effort(L_t, prev.tendon_lengths), iterations, switches, str(res.message).strip(), mismatch)
    problems = point_problems(ctx, point, F_prev)
    if problems:  # the independent check: a solver's answer is accepted only if every constraint holds
        raise PlanInfeasibleError(f"step {k} of {ctx.steps} infeasible: the shape found fails the independent check: "
                                  + "; ".join(problems[:4]),
                                  _result(ctx, points, "step", complete=False, failed=k, failure=problems[0]))
    return point


def _result(ctx, points, mode, complete, failed=None, failure="", trajectory_objective=None, trajectory_status="not run"):
    total = float(sum(p.objective for p in points))
    return PlanResult(ctx, tuple(points), mode, total, trajectory_objective, trajectory_status, complete, failed, failure)


class _Manifold:
    """Step k's equality manifold near the step-by-step solution, parametrised by y.

    ``z(y)`` solves ``c(z) = 0`` with ``z = z_bar + N y + J_bar^T w`` (N a basis
    of the null space of the equality Jacobian J_bar at z_bar): Newton in w.
    Differentiating ``c(z(y)) = 0`` gives the exact
    ``dz/dy = N - J_bar^T (J J_bar^T)^-1 J N``.
    """

    def __init__(self, ctx: PlanContext, k: int, z_bar: np.ndarray):
        self.ctx, self.k, self.z_bar = ctx, k, z_bar
        c, J = self._eq(z_bar)
        if J.shape[0]:
            _, S, Vt = np.linalg.svd(J)
            rank = int(np.sum(S > 1e-10 * S[0]))
            self.N = Vt[rank:].T
            self.Jt = Vt[:rank].T  # a basis of the row space: dependent equality rows are harmless
        else:
            self.N = np.eye(z_bar.size)
            self.Jt = np.zeros((z_bar.size, 0))
        self.w = np.zeros(self.Jt.shape[1])
        self.converged = True

    @property
    def dim(self) -> int:
        return self.N.shape[1]

    def _eq(self, z):
        return _stack([_nonconstant(b) for b in self.ctx.equality_blocks(self.k, self.ctx.positions(z))], z.size)

    def __call__(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        base = self.z_bar + self.N @ y
        w = self.w.copy()
        for _ in range(20):
            z = base + self.Jt @ w
            c, J = self._eq(z)
            if not c.size or np.max(np.abs(c)) < 1e-15:
                break
            w = w - np.linalg.lstsq(J @ self.Jt, c, rcond=None)[0]
        self.w = w
        if not c.size:
            return z, self.N
        self.converged = bool(np.max(np.abs(c)) < 1e-10)
        JN = J @ self.N
        return z, self.N - self.Jt @ np.linalg.lstsq(J @ self.Jt, JN, rcond=None)[0]


def plan_trajectory(step_plan: PlanResult, progress: Callable[[int, int], None] | None = None) -> PlanResult:
    """Optimise all steps jointly (the sum of Eq. 3.20), warm-started from ``step_plan``.

    The equalities of each step (bar lengths, shape) are eliminated by
    parametrising its equality manifold (:class:`_Manifold`), so SLSQP works on
    the few remaining freedoms of all steps at once, under every inequality,
    the force change (3.15) between consecutive steps included. The active
    sets of the statics QP are those of the step-by-step plan; the integrity
    rows keep them valid.

    Returns the joint plan when it is feasible, verified and not worse than the
    step-by-step plan; otherwise ``step_plan`` with ``trajectory_status`` saying why.
    """
    from scipy.optimize import minimize

    ctx = step_plan.context
    s = ctx.structure
    EA = s.tendon_youngs_modulus * s.tendon_area
    scales = _objective_scales(ctx)
    base = step_plan.points
    N = len(base) - 1
    actives = [_strongly_active(p.statics) for p in base]
    watches = [ctx.watch_pairs(p.P) for p in base]
    manifolds = [None] + [_Manifold(ctx, k, base[k].z) for k in range(1, N + 1)]
    offsets = np.cumsum([0] + [m.dim for m in manifolds[1:]])
    mu_scales = [1.0]
    for k in range(1, N + 1):
        mu = ctx.evaluate(k, base[k].z, actives[k], watches[k]).forces.mu
        mu_scales.append(max(1.0, float(np.max(np.abs(mu)))) if mu.size else 1.0)
    L0, F0 = base[0].tendon_lengths, base[0].statics.forces
    w = ctx.plan.objective

    def evaluate_all(Y):
        out = []
        for k in range(1, N + 1):
            z, dz = manifolds[k](Y[offsets[k - 1] : offsets[k]])
            out.append((z, dz, ctx.evaluate(k, z, actives[k], watches[k], mu_scales[k])))
        return out

    memo = _Memo(evaluate_all)

    def fun(Y):
        evs = memo(Y)
        f, g = 0.0, np.zeros(Y.size)
        for k, (_, dz, ev) in enumerate(evs, start=1):
            prev = evs[k - 2] if k > 1 else None
            L_prev = L0 if prev is None else prev[2].L_t
            F_prev = F0 if prev is None else prev[2].F
            fk, gk = _step_objective(ctx, ev, L_prev, F_prev, scales)
            f += fk
            g[offsets[k - 1] : offsets[k]] += gk @ dz
            if prev is not None:  # the same term through the previous step
                gp = np.zeros(prev[2].dL_t.shape[1])
                if w.control_effort:
                    gp -= w.control_effort * 2 * ((ev.L_t - prev[2].L_t) @ prev[2].dL_t) / scales[0]
                if w.force_changes:
                    gp -= w.force_changes * 2 * ((ev.F - prev[2].F) @ prev[2].dF) / scales[1]
                g[offsets[k - 2] : offsets[k - 1]] += gp @ prev[1]
        return f, g

    def inequalities(Y):
        evs = memo(Y)
        values, jac = [], []
        for k, (_, dz, ev) in enumerate(evs, start=1):
            v, J = _stack(list(ev.ineq), dz.shape[0])
            rows = np.zeros((v.size, Y.size))
            rows[:, offsets[k - 1] : offsets[k]] = J @ dz
            values.append(v)
            jac.append(rows)
            if ctx.delta_F is not None:
                prev = evs[k - 2] if k > 1 else None
                F_prev = F0 if prev is None else prev[2].F
                d = (ev.F - F_prev) / ctx.delta_F
                Jk = (ev.dF @ dz) / ctx.delta_F
                rows = np.zeros((2 * d.size, Y.size))
                rows[: d.size, offsets[k - 1] : offsets[k]] = -Jk
                rows[d.size :, offsets[k - 1] : offsets[k]] = Jk
                if prev is not None:
                    Jp = (prev[2].dF @ prev[1]) / ctx.delta_F
                    rows[: d.size, offsets[k - 2] : offsets[k - 1]] = Jp
                    rows[d.size :, offsets[k - 2] : offsets[k - 1]] = -Jp
                values += [1.0 - d - 1e-9, 1.0 + d - 1e-9]
                jac.append(rows)
        return np.concatenate(values), np.vstack(jac)

    # Precondition as in _solve_step: Y = R V with R R^T the inverse Gauss-Newton Hessian of the
    # control effort, whose residuals L_k - L_k-1 couple neighbouring steps.
    evs0 = memo(np.zeros(offsets[-1]))
    Jr = np.zeros((N * s.n_tendons, offsets[-1]))
    for k, (_, dz, ev) in enumerate(evs0, start=1):
        rows = slice((k - 1) * s.n_tendons, k * s.n_tendons)
        Jr[rows, offsets[k - 1] : offsets[k]] = ev.dL_t @ dz
        if k > 1:
            Jr[rows, offsets[k - 2] : offsets[k - 1]] = -(evs0[k - 2][2].dL_t @ evs0[k - 2][1])
    H = 2.0 * max(w.control_effort, 1e-3) * (Jr.T @ Jr) / scales[0]
    H += (1e-3 * np.trace(H) / H.shape[0] + 1e-12) * np.eye(H.shape[0])
    R = np.linalg.inv(np.linalg.cholesky(H)).T

    def fun_v(V):
        f, g = fun(R @ V)
        return f, g @ R

    V = np.zeros(offsets[-1])
    f0 = fun_v(V)[0]
    keep = inequalities(R @ V)[0] < 0.5  # screening: rows within half their scale of the bound
    for _ in range(4):
        sel = np.flatnonzero(keep)
        res = minimize(fun_v, V, jac=True, method="SLSQP",
                       constraints=[{"type": "ineq", "fun": lambda V: inequalities(R @ V)[0][sel],
                                     "jac": lambda V: inequalities(R @ V)[1][sel] @ R}],
                       options={"maxiter": 300, "ftol": 1e-10 * max(f0, 1e-300)})
        V = res.x
        values = inequalities(R @ V)[0]
        missed = (values < 0) & ~keep
        if not missed.any():
            break
        keep |= values < 0.5
    res.x = R @ V
    status = str(res.message).strip()
    evs = memo(res.x)
    if not all(m.converged for m in manifolds[1:]):
        return _keep(step_plan, "joint solution rejected: the shape equalities could not be restored")
    points = [base[0]]
    for k, (z, _, ev) in enumerate(evs, start=1):
        check = solve_statics(s, GRAVITY, ev.P)
        if not check.feasible:
            return _keep(step_plan, f"joint solution rejected: statics infeasible at step {k}")
        mismatch = float(np.max(np.abs(check.forces - ev.F)) / np.max(np.abs(check.forces)))
        points.append(OperatingPoint(k, z, ev.P, check, ev.L_t, rest_lengths(ev.L_t, check.tendon_forces, EA),
                                     _conditions(ctx, ev.P), control_effort(ev.L_t, points[-1].tendon_lengths),
                                     int(res.nit), 0, status, mismatch))
        if progress:
            progress(k, N)
    joint = _result(ctx, points, "trajectory", complete=True)
    problems = verify_plan(joint)
    if problems:
        return _keep(step_plan, f"joint solution rejected ({status}): {problems[0]}")
    if max(p.model_mismatch for p in points) > 1e-6:
        return _keep(step_plan, "joint solution rejected: the statics re-solve gives other forces")
    before, after = weighted_objective(step_plan), weighted_objective(joint)
    if after > before:
        return _keep(step_plan, f"joint solution not better (weighted objective {after:.8g} > {before:.8g})")
    return PlanResult(ctx, joint.points, "trajectory", step_plan.step_objective, joint.step_objective,
                      f"accepted ({status}, {res.nit} iterations)", True)


def weighted_objective(plan: PlanResult) -> float:
    """The objective the solvers minimise (Section 3.4.2, scaled), summed over the plan's steps."""
    ctx = plan.context
    w = ctx.plan.objective
    s_L, s_dF, s_F = _objective_scales(ctx)
    total = 0.0
    for prev, p in zip(plan.points[:-1], plan.points[1:]):
        F, F_prev = p.statics.forces, prev.statics.forces
        total += w.control_effort * control_effort(p.tendon_lengths, prev.tendon_lengths) / s_L
        total += w.force_changes * float((F - F_prev) @ (F - F_prev)) / s_dF
        total += w.forces * float(F @ F) / s_F
        if w.manipulability:
            c = p.condition[ctx.condition_bars]
            total += w.manipulability * float(c @ c) / c.size
    return total


def _keep(step_plan: PlanResult, why: str) -> PlanResult:
    return PlanResult(step_plan.context, step_plan.points, "step", step_plan.step_objective, None, why, True)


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
