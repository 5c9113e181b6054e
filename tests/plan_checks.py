"""Independent checks of a plan artifact: every constraint recomputed from p_ref and F_ref.

Nothing here uses the planner's bookkeeping: lengths, curves and limits are
computed from the artifact's arrays and the structure with plain numpy, and the
statics QP is re-solved from p_ref.
"""

from __future__ import annotations

import numpy as np

from tenscli.artifacts import read_artifact
from tenscli.model.spec import StructureSpec
from tenscli.model.structure import Structure
from tenscli.plan.spec import PlanSpec
from tenscli.statics import solve_statics


def second_order(x, x0, x1, x2, x3, h, y0):
    """Eq. (5.1), written out again for the tests, one branch per line of the thesis."""
    A = h / ((x1 - x0) * (x3 - x1))

    def y(v):
        if v <= x0:
            return y0
        if v <= x1:
            return 0.5 * A * (v - x0) ** 2 + y0
        if v <= x2:
            return A * (x1 - x0) * (v - x1) + y(x1)
        if v <= x3:
            return -0.5 * A * (v - x2) ** 2 + A * (x1 - x0) * (v - x2) + y(x2)
        return y(x3)

    return y(x)


def load_plan_artifact(path):
    art = read_artifact(path, "plan")
    structure = Structure.from_spec(StructureSpec.model_validate_json(art.structure_json))
    plan = PlanSpec.model_validate_json(art.attrs["plan"])
    return art, structure, plan


def check_plan_artifact(path, resolve_every: int = 1) -> dict:
    """Assert every acceptance point of a plan artifact; return measured figures."""
    art, s, plan = load_plan_artifact(path)
    P = art.data["plan/p_ref"]
    F_t = art.data["plan/tendon_forces"]
    F_b = art.data["plan/bar_forces"]
    K = P.shape[0]
    assert K == plan.steps + 1
    figures = {}
    # shape nodes on their curves, Eq. (5.1)
    if plan.shape is not None:
        sh = plan.shape
        a, c = "xyz".index(sh.along), "xyz".index(sh.across)
        worst = 0.0
        for k in range(K):
            x0, x1, x2, x3 = (b + k * sh.step for b in sh.breakpoints)
            for row in sh.rows:
                for node in row.nodes:
                    y = second_order(P[k, node - 1, a], x0, x1, x2, x3, sh.height, sh.baseline) + row.offset
                    worst = max(worst, abs(P[k, node - 1, c] - y))
        assert worst <= 1e-8, worst
        figures["shape residual [m]"] = worst
    # joints and desired positions, Eq. (3.16)
    held = s.supported.copy()
    values = s.nodes.copy()
    for d in plan.desired_positions:
        for j, direction in enumerate(d.fixed):
            held[d.node - 1, "xyz".index(direction)] = True
            if d.value is not None:
                values[d.node - 1, "xyz".index(direction)] = d.value[j]
    dev = np.max(np.abs(P[:, held] - values[held]), initial=0.0)
    assert dev <= 1e-10, dev
    # bar lengths, Eq. (3.18), and minimum tendon length, Eq. (3.19)
    L_b = np.linalg.norm(P[:, s.bars[:, 1]] - P[:, s.bars[:, 0]], axis=2)
    L_b0 = np.linalg.norm(s.nodes[s.bars[:, 1]] - s.nodes[s.bars[:, 0]], axis=1)
    rel = np.max(np.abs(L_b - L_b0) / L_b0)
    assert rel <= 1e-10, rel
    figures["bar length drift [1]"] = rel
    L_t = np.linalg.norm(P[:, s.tendons[:, 1]] - P[:, s.tendons[:, 0]], axis=2)
    assert np.all(L_t >= plan.constraints.min_tendon_length * (1 - 1e-12))
    assert np.allclose(L_t, art.data["plan/tendon_lengths"], rtol=1e-14)
    # rest lengths, Eq. (3.21)
    EA = s.tendon_youngs_modulus * s.tendon_area
    assert np.allclose(art.data["plan/rest_lengths"], L_t / (1 + F_t / EA), rtol=1e-14)
    # statics re-solved from p_ref reproduces F_ref, every tendon >= alpha
    alpha = s.min_tendon_force
    worst = 0.0
    for k in range(0, K, resolve_every):
        sol = solve_statics(s, "gravity", P[k])
        assert sol.feasible
        worst = max(worst, float(np.max(np.abs(sol.tendon_forces - F_t[k]) / np.abs(F_t[k]))))
        assert np.all(sol.tendon_forces >= alpha * (1 - 1e-12))
    assert worst <= 1e-6, worst
    figures["statics re-solve difference [1]"] = worst
    # force limits, Eq. (3.12)-(3.14), with kappa
    assert np.all(F_t <= s.kappa_tendon_yield * s.tendon_yield_force * (1 + 1e-12))
    assert np.all(-F_b <= s.kappa_bar_buckling * s.bar_buckling_force)
    assert np.all(np.abs(F_b) <= s.kappa_bar_yield * s.bar_yield_force)
    # force change per step, Eq. (3.15)
    mfc = plan.constraints.max_force_change
    if mfc is not None:
        dF = mfc.absolute if mfc.absolute is not None else mfc.fraction_of_max_tendon_force * np.max(
            s.kappa_tendon_yield * s.tendon_yield_force)
        F = np.concatenate([F_t, F_b], axis=1)
        change = np.max(np.abs(np.diff(F, axis=0)))
        assert change <= dF * (1 + 1e-9), (change, dF)
        figures["max force change [N]"] = float(change)
        figures["allowed force change [N]"] = float(dF)
    figures["objective [m^2]"] = float(np.sum(np.diff(L_t, axis=0) ** 2))
    assert np.isclose(figures["objective [m^2]"], np.sum(art.data["plan/objective"]), rtol=1e-12)
    return figures
