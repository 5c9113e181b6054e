"""``tenscli formfind``: a structure file's ``formfind`` section carried out, and the result as a structure file.

The shape found is checked (:func:`tenscli.formfind.checks.check_shape`); a compressed
tendon, a mechanism that the prestress does not stabilise, or colliding elements (when the
file checks collisions) is an InfeasibleError naming it. The output is the input file with
the found nodes and without its ``formfind`` section, headed by a comment saying how it was made.
The target-shape self-stress is scaled so that its weakest tendon carries alpha (Eq. 2.59)
before the checks, which add the file's loads and bar weights.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tenscli import __version__
from tenscli.errors import InfeasibleError, StructureError
from tenscli.formfind.checks import ShapeChecks
from tenscli.generate.document import StructureDocument, document_of
from tenscli.model.structure import node_out_of_range


class FormfindResult(NamedTuple):
    """The structure file found and what the checks say of it."""

    document: StructureDocument
    nodes: np.ndarray
    force_densities: np.ndarray
    checks: ShapeChecks


def _densities(structure, spec) -> np.ndarray:
    q = spec.force_densities
    if q is None:
        raise StructureError("formfind.force_densities: required by method force_density")
    out = []
    for key, count in (("tendons", structure.n_tendons), ("bars", structure.n_bars)):
        value = getattr(q, key)
        values = np.full(count, float(value)) if isinstance(value, (int, float)) else np.asarray(value, float)
        if values.size != count:
            raise StructureError(f"formfind.force_densities.{key}: {values.size} values for {count} {key}")
        if not np.all(np.isfinite(values)):
            raise StructureError(f"formfind.force_densities.{key}: values must be finite")
        out.append(values)
    return np.concatenate(out)


def run_formfind(structure, source: str = "", sha256: str = "") -> FormfindResult:
    """Carry out ``structure.spec.formfind``; InfeasibleError when the shape found fails a check."""
    from tenscli.formfind.checks import check_shape
    from tenscli.formfind.fdm import force_density_method
    from tenscli.model.labels import element_label, tendon_label
    from tenscli.statics import half_bar_weights

    s = structure
    spec = s.spec.formfind
    if spec is None:
        raise StructureError(f"{source}: no formfind section: say how to find the shape (method: force_density or target_shape)")
    fixed_nodes = (np.flatnonzero(s.supported.any(axis=1)) if spec.fixed is None else np.asarray(spec.fixed, int) - 1)
    if fixed_nodes.size and (fixed_nodes.min() < 0 or fixed_nodes.max() >= s.n_nodes):
        bad = int(fixed_nodes[(fixed_nodes < 0) | (fixed_nodes >= s.n_nodes)][0]) + 1
        raise StructureError(f"formfind.fixed: {node_out_of_range(bad, s.n_nodes)}")
    if spec.method == "force_density":
        q = _densities(s, spec)
        fixed = np.zeros_like(s.supported)
        fixed[fixed_nodes] = True

        def loads(P):
            if not spec.gravity_loads:
                return s.loads
            from dataclasses import replace

            return s.loads + half_bar_weights(replace(s, nodes=P))  # bar masses from the current lengths

        P = force_density_method(nodes=s.nodes, elements=s.elements, force_densities=q, fixed=fixed, loads=loads).nodes
        how = f"force density method, fixed nodes {', '.join(str(i + 1) for i in fixed_nodes[:10])}"
    else:
        from tenscli.formfind.target import target_shape_form_finding

        found = target_shape_form_finding(target=s.nodes, tendons=s.tendons, bars=s.bars, fixed_nodes=fixed_nodes)
        P, q = found.nodes, found.force_densities
        L_t = np.linalg.norm(P[s.tendons[:, 1]] - P[s.tendons[:, 0]], axis=1)
        q = q * float(np.max(s.min_tendon_force / (q[: s.n_tendons] * L_t)))  # the weakest tendon at alpha
        how = f"target-shape form-finding, within {found.distance_to_target * 1e3:.3g} mm of the file's nodes"
    checks = check_shape(s, P, q)
    if checks.compressed:
        names = ", ".join(tendon_label(s, i) for i in checks.compressed[:5])
        raise InfeasibleError(f"formfind: {len(checks.compressed)} tendon(s) in compression in the shape found: {names}")
    if checks.stable is False:
        raise InfeasibleError(f"formfind: the shape found has {checks.mechanisms} infinitesimal mechanism(s) that the "
                              f"prestress does not stabilise (smallest tangent stiffness {checks.min_stiffness:.3g} N/m)")
    if s.collision_check and checks.colliding:
        a, b = (element_label(s, e) for e in checks.colliding[0])
        raise InfeasibleError(f"formfind: {len(checks.colliding)} element pair(s) collide in the shape found, e.g. {a} and {b}")
    header = (f"Made by tenscli {__version__} formfind from {source} (sha256 {sha256}): {how}",
              f"states of self-stress {checks.states_of_self_stress}, infinitesimal mechanisms {checks.mechanisms} "
              f"({'stabilised by prestress' if checks.stable else 'stability not checked'}), "
              f"equilibrium residual of the projected forces {checks.equilibrium_residual:.1e}")
    doc = document_of(s.spec, P, header, exclude=("formfind",))
    return FormfindResult(doc, P, q, checks)
