"""The planner's exact Jacobians against central differences (test-only cross-check).

Every block of one step -- bar lengths, shape, expressions, tendon lengths,
integrity (forces and multipliers of the statics QP on its active set), force
limits, condition numbers, collision clearances -- is differentiated
analytically in :mod:`tenscli.plan.problem`; here each is compared with
central differences of the same function.
"""

import numpy as np
import pytest

from tenscli.plan.problem import PlanContext
from tenscli.plan.spec import PlanSpec
from tenscli.statics import solve_statics
from tests.conftest import load


def _context(name, **plan):
    structure = load(name)
    spec = PlanSpec.model_validate({"steps": 4, "constraints": {"min_tendon_length": 0.01, "max_condition_number": 50.0}, **plan})
    return structure, PlanContext(structure, spec)


CASES = {
    "thesis2d": dict(
        shape={"kind": "second_order", "height": 0.05, "breakpoints": [0.2, 0.4, 0.6, 0.8], "step": -0.01,
               "rows": [{"nodes": [1, 3, 5, 7, 9, 11]}, {"nodes": [2, 4, 6, 8, 10, 12], "offset": 0.25}]},
        shape_constraints=["y12 - y11 = 0.25 + 0.001 * sin(x5)"],
        desired_positions=[{"node": 11, "fixed": ["x"]}],
    ),
    "tower3d": dict(shape_constraints=["(x16 + x17 + x18) / 3 - 0.01 * s = 0"], constraints={
        "min_tendon_length": 0.01, "max_condition_number": 50.0, "collision": True}),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_step_jacobians_match_central_differences(name):
    structure, ctx = _context(name, **CASES[name])
    rng = np.random.default_rng(3)
    z = ctx.z0 + 2e-3 * rng.normal(size=ctx.z0.size)
    active = solve_statics(structure, "gravity", ctx.positions(z)).active
    watch = np.arange(len(ctx.pairs)) if ctx.collision else np.zeros(0, int)
    ev = ctx.evaluate(2, z, active, watch)
    blocks = ev.eq + ev.ineq
    h = 1e-6
    fd = [np.zeros_like(b.jacobian) for b in blocks]
    fd_L = np.zeros_like(ev.dL_t)
    for j in range(z.size):
        dz = np.zeros(z.size)
        dz[j] = h
        plus, minus = ctx.evaluate(2, z + dz, active, watch), ctx.evaluate(2, z - dz, active, watch)
        for i, (bp, bm) in enumerate(zip(plus.eq + plus.ineq, minus.eq + minus.ineq)):
            fd[i][:, j] = (bp.values - bm.values) / (2 * h)
        fd_L[:, j] = (plus.L_t - minus.L_t) / (2 * h)
    assert np.allclose(ev.dL_t, fd_L, atol=1e-8)
    for block, approx in zip(blocks, fd):
        scale = max(1.0, float(np.max(np.abs(approx))))
        err = float(np.max(np.abs(block.jacobian - approx), initial=0.0)) / scale
        # central differences with h = 1e-6 agree to ~1e-9 here; the bound leaves room for rounding
        assert err < 1e-7, (block.name, err)
    names = {b.name for b in blocks}
    assert "manipulability (3.1)" in names
    if ctx.collision:
        assert "collision (3.2)" in names
