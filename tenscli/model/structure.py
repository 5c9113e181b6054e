"""The numeric structure model built from a validated spec.

:func:`check_topology` applies the whole-structure rules of a Class 1
tensegrity structure (Section 2.2: 2 n_b nodes, each the end of exactly one
bar); :class:`Structure` holds everything later stages need as plain arrays,
with 0-based node numbers (1-based numbers exist only in files and reports).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tenscli.model.spec import DIRECTIONS, StructureSpec

#: Two nodes closer than this fraction of the structure's size are coincident.
COINCIDENT_RTOL = 1e-9


class TopologyProblem(Exception):
    """A whole-structure rule broken at ``loc`` (a spec location) -- turned into a StructureError by the loader."""

    def __init__(self, loc: tuple, message: str):
        super().__init__(message)
        self.loc = loc
        self.message = message


def _element_label(kind: str, index: int, nodes: tuple[int, int]) -> str:
    return f"{kind} {index + 1} (nodes {nodes[0]}-{nodes[1]})"


def _pick(name: str | None, default: str | None, table: dict, what: str, loc: tuple, label: str) -> str:
    """Resolve an element's material/section name against ``table`` and the default."""
    chosen = name if name is not None else default
    if chosen is None:
        if len(table) == 1:
            return next(iter(table))
        raise TopologyProblem(loc, f"{label}: no {what} given and no default set (defaults.*_{what.split()[-1]})")
    if chosen not in table:
        close = difflib.get_close_matches(chosen, list(table), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else f" (known: {', '.join(sorted(table))})"
        field = "material" if what == "material" else "section"
        where = loc + (field,) if name is not None else ("defaults",)
        raise TopologyProblem(where, f"{label}: unknown {what} '{chosen}'{hint}")
    return chosen


def node_out_of_range(node, n: int) -> str:
    """The sentence for a node number outside 1..n (nodes count from 1, as in S_t and S_b)."""
    return f"node {node} is out of range: nodes count from 1 to {n}"


def check_topology(spec: StructureSpec) -> None:
    """Raise :class:`TopologyProblem` for the first broken whole-structure rule."""
    dim = spec.dimension
    n = len(spec.nodes)
    for i, coords in enumerate(spec.nodes):
        if dim == 2 and len(coords) == 3:
            if coords[2] != 0.0:
                raise TopologyProblem(("nodes", i), f"node {i + 1}: a 2-D structure needs z = 0, got z = {coords[2]:g}")
        elif len(coords) != dim:
            raise TopologyProblem(
                ("nodes", i), f"node {i + 1}: expected {dim} coordinates for a {dim}-D structure, got {len(coords)}"
            )
    P = np.array([c[:dim] for c in spec.nodes], dtype=float)
    if not np.all(np.isfinite(P)):
        bad = int(np.argwhere(~np.isfinite(P))[0, 0])
        raise TopologyProblem(("nodes", bad), f"node {bad + 1}: coordinates must be finite numbers")
    size = float(np.max(np.ptp(P, axis=0))) or 1.0

    _check_elements(spec, P, size)
    close = coincident_pair(P, COINCIDENT_RTOL * size)
    if close is not None:
        i, j = close
        raise TopologyProblem(("nodes", j), f"nodes {i + 1} and {j + 1} coincide")

    supported: set[int] = set()
    for s, support in enumerate(spec.supports):
        loc = ("supports", s)
        if not 1 <= support.node <= n:
            raise TopologyProblem(loc + ("node",), f"support of node {support.node}: {node_out_of_range(support.node, n)}")
        if support.node in supported:
            raise TopologyProblem(loc + ("node",), f"node {support.node} has two support entries; list its directions in one")
        supported.add(support.node)
        for direction in support.fixed:
            if DIRECTIONS.index(direction) >= dim:
                raise TopologyProblem(loc + ("fixed",), f"support of node {support.node}: direction '{direction}' in a {dim}-D structure")
    for j, load in enumerate(spec.loads):
        loc = ("loads", j)
        if not 1 <= load.node <= n:
            raise TopologyProblem(loc + ("node",), f"load on node {load.node}: {node_out_of_range(load.node, n)}")
        if len(load.force) != dim:
            raise TopologyProblem(loc + ("force",), f"load on node {load.node}: expected {dim} force components, got {len(load.force)}")
    for j, name in enumerate(spec.controlled or []):
        loc = ("controlled", j)
        node, direction = name[:-1], name[-1:]
        if not (node.isascii() and node.isdigit()) or direction not in DIRECTIONS[:dim]:
            raise TopologyProblem(loc, f"'{name}': expected a node number and a direction, e.g. 3y")
        if not 1 <= int(node) <= n:
            raise TopologyProblem(loc, f"'{name}': {node_out_of_range(node, n)}")
        if any(su.node == int(node) and direction in su.fixed for su in spec.supports):
            raise TopologyProblem(loc, f"'{name}' is fixed by a support and cannot be controlled")
    if spec.gravity is not None and len(spec.gravity) != dim:
        raise TopologyProblem(("gravity",), f"expected {dim} components for a {dim}-D structure, got {len(spec.gravity)}")


def coincident_pair(P: np.ndarray, tol: float) -> tuple[int, int] | None:
    """The first pair (i < j, in lexicographic order) of nodes at most ``tol`` apart, or None.

    A sweep per coordinate, without a k-d tree (whose import alone costs more than the check):
    nodes within ``tol`` of each other lie in one run of sorted values with gaps <= tol in every
    coordinate; runs are split coordinate by coordinate, and the pairs of the final (tiny) runs
    are measured.
    """
    n = P.shape[0]
    run = np.zeros(n, np.int64)
    for d in range(P.shape[1]):
        order = np.lexsort((P[:, d], run))
        new = np.ones(n, bool)
        new[1:] = (run[order][1:] != run[order][:-1]) | (np.diff(P[order, d]) > tol)
        run[order] = np.cumsum(new) - 1
    order = np.argsort(run, kind="stable")
    starts = np.flatnonzero(np.r_[True, run[order][1:] != run[order][:-1]])
    sizes = np.diff(np.r_[starts, n])
    found = []
    for start, size in zip(starts[sizes > 1], sizes[sizes > 1]):
        members = np.sort(order[start:start + size])
        for a in range(size):
            for b in range(a + 1, size):
                i, j = members[a], members[b]
                if np.linalg.norm(P[i] - P[j]) <= tol:
                    found.append((int(i), int(j)))
    return min(found) if found else None


def _check_elements(spec: StructureSpec, P: np.ndarray, size: float) -> None:
    """The element rules, in file order (tendons, then bars; per element: range, self-loop, duplicate,
    zero length, material, section, bars sharing a node), as vectorised screens.

    Each screen finds its first offending element; the earliest of those is reported, with the
    message the element-by-element reading would give.
    """
    n = P.shape[0]
    groups = (("tendons", "tendon", spec.defaults.tendon_material, spec.defaults.tendon_section, spec.tendon_sections),
              ("bars", "bar", spec.defaults.bar_material, spec.defaults.bar_section, spec.bar_sections))
    pairs = [np.array([e.nodes for e in getattr(spec, key)], dtype=np.int64).reshape(-1, 2) for key, *_ in groups]
    offsets = (0, pairs[0].shape[0])
    every = np.vstack(pairs)
    problems: list[tuple[int, int, tuple, str]] = []  # (element, rule, loc, message)

    def label(g: int) -> tuple[str, tuple, str]:
        which = int(g >= offsets[1])
        key, kind = groups[which][:2]
        k = g - offsets[which]
        a, b = every[g]
        return _element_label(kind, k, (int(a), int(b))), (key, k), kind

    def first(mask: np.ndarray, rule: int, message) -> None:
        hits = np.flatnonzero(mask)
        if hits.size:
            g = int(hits[0])
            text, loc, _ = label(g)
            problems.append((g, rule, loc + ("nodes",), f"{text}: {message(g)}"))

    out = (every < 1) | (every > n)
    first(out.any(axis=1), 0, lambda g: node_out_of_range(int(every[g][out[g]][0]), n))
    valid = ~out.any(axis=1)
    first(valid & (every[:, 0] == every[:, 1]), 1, lambda g: f"an element from node {every[g, 0]} to itself")
    key = np.sort(every, axis=1)
    order = np.lexsort((np.arange(every.shape[0]), key[:, 1], key[:, 0]))
    same = np.zeros(every.shape[0], bool)
    same[order[1:]] = np.all(key[order[1:]] == key[order[:-1]], axis=1)
    earlier = np.empty(every.shape[0], np.int64)
    if order.size:  # the first element of each run of equal pairs
        run_start = np.maximum.accumulate(np.where(~same[order], np.arange(order.size), 0))
        earlier[order] = order[run_start]
    first(same & valid, 2, lambda g: f"duplicates {label(int(earlier[g]))[0]}")
    safe = np.where(valid[:, None], every - 1, 0)
    lengths = np.linalg.norm(P[safe[:, 1]] - P[safe[:, 0]], axis=1)
    first(valid & (every[:, 0] != every[:, 1]) & (lengths <= COINCIDENT_RTOL * size), 3,
          lambda g: f"zero length (nodes {every[g, 0]} and {every[g, 1]} coincide)")
    for which, (key_name, kind, material_default, section_default, sections) in enumerate(groups):
        records = getattr(spec, key_name)
        named = {k for k, e in enumerate(records) if e.material is not None or e.section is not None}
        for attr in ("material", "section"):  # the first element that uses each default stands for all of them
            k = next((k for k, e in enumerate(records) if getattr(e, attr) is None), None)
            if k is not None:
                named.add(k)
        for k in sorted(named):
            e = records[k]
            g = offsets[which] + k
            text, loc, _ = label(g)
            for rule, (what, default, table) in ((4, ("material", material_default, spec.materials)),
                                                 (5, (f"{kind} section", section_default, sections))):
                try:
                    _pick(e.material if rule == 4 else e.section, default, table, what, loc, text)
                except TopologyProblem as exc:
                    problems.append((g, rule, exc.loc, exc.message))
    bars = pairs[1]
    flat = bars.reshape(-1)
    order = np.argsort(flat, kind="stable")
    repeated = np.zeros(flat.size, bool)
    repeated[order[1:]] = flat[order[1:]] == flat[order[:-1]]
    if repeated.any():
        j = int(np.flatnonzero(repeated)[0])
        node = int(flat[j])
        other = int(np.flatnonzero(flat == node)[0]) // 2
        text, loc, _ = label(offsets[1] + j // 2)
        problems.append((offsets[1] + j // 2, 6, loc + ("nodes",), f"{text}: node {node} is also on bar {other + 1}; "
                         "bars may not share nodes in a Class 1 structure"))
    if problems:
        _, _, loc, message = min(problems, key=lambda p: (p[0], p[1]))
        raise TopologyProblem(loc, message)
    on_bar = np.zeros(n + 1, bool)
    on_bar[flat] = True
    missing = np.flatnonzero(~on_bar[1:])
    if missing.size:
        i = int(missing[0])
        raise TopologyProblem(
            ("nodes", i), f"node {i + 1} is on no bar; every node of a Class 1 structure is a bar end (Section 2.2.1)"
        )


@dataclass(frozen=True, eq=False)
class Structure:
    """A validated structure as arrays (0-based nodes).

    Shapes: ``nodes (n_nodes, dim)``, ``tendons (n_t, 2)``, ``bars (n_b, 2)``,
    per-tendon arrays ``(n_t,)``, per-bar arrays ``(n_b,)``,
    ``supported (n_nodes, dim)`` bool, ``loads (n_nodes, dim)``, ``gravity (dim,)``.
    """

    spec: StructureSpec
    dim: int
    nodes: np.ndarray
    tendons: np.ndarray
    bars: np.ndarray
    tendon_youngs_modulus: np.ndarray
    tendon_area: np.ndarray
    tendon_radius: np.ndarray
    tendon_yield_stress: np.ndarray
    tendon_damping: np.ndarray
    bar_youngs_modulus: np.ndarray
    bar_density: np.ndarray
    bar_area: np.ndarray
    bar_second_moment: np.ndarray
    bar_outer_radius: np.ndarray
    bar_inner_radius: np.ndarray
    bar_yield_stress: np.ndarray
    supported: np.ndarray
    loads: np.ndarray
    gravity: np.ndarray
    min_tendon_force: np.ndarray
    kappa_tendon_yield: float
    kappa_bar_buckling: float
    kappa_bar_yield: float
    collision_check: bool

    @classmethod
    def from_spec(cls, spec: StructureSpec) -> Structure:
        """Build the arrays; ``spec`` must already have passed :func:`check_topology`."""
        dim = spec.dimension
        d = spec.defaults

        def resolve(elements, material_default, section_default, sections, kind):
            mats, secs = [], []
            for k, e in enumerate(elements):
                label = _element_label(kind, k, e.nodes)
                mats.append(spec.materials[_pick(e.material, material_default, spec.materials, "material", (), label)])
                secs.append(sections[_pick(e.section, section_default, sections, f"{kind} section", (), label)])
            return mats, secs

        t_mat, t_sec = resolve(spec.tendons, d.tendon_material, d.tendon_section, spec.tendon_sections, "tendon")
        b_mat, b_sec = resolve(spec.bars, d.bar_material, d.bar_section, spec.bar_sections, "bar")
        r_t = np.array([s.radius for s in t_sec], dtype=float)
        r_o = np.array([s.outer_radius for s in b_sec], dtype=float)
        r_i = np.array([s.inner_radius for s in b_sec], dtype=float)
        supported = np.zeros((len(spec.nodes), dim), dtype=bool)
        for s in spec.supports:
            for direction in s.fixed:
                supported[s.node - 1, DIRECTIONS.index(direction)] = True
        loads = np.zeros((len(spec.nodes), dim))
        for load in spec.loads:
            loads[load.node - 1] += load.force
        tendon_area = np.pi * r_t**2
        tendon_yield_stress = np.array([m.yield_stress for m in t_mat], dtype=float)
        mtf = spec.integrity.min_tendon_force
        if mtf.absolute is not None:
            alpha = np.full(len(spec.tendons), mtf.absolute)
        else:
            alpha = mtf.fraction_of_yield * tendon_area * tendon_yield_stress
        collision = spec.checks.collision if spec.checks.collision is not None else dim == 3
        sf = spec.integrity.safety_factors
        return cls(
            spec=spec,
            dim=dim,
            nodes=np.array([c[:dim] for c in spec.nodes], dtype=float),
            tendons=np.array([e.nodes for e in spec.tendons], dtype=int).reshape(-1, 2) - 1,
            bars=np.array([e.nodes for e in spec.bars], dtype=int).reshape(-1, 2) - 1,
            tendon_youngs_modulus=np.array([m.youngs_modulus for m in t_mat], dtype=float),
            tendon_area=tendon_area,
            tendon_radius=r_t,
            tendon_yield_stress=tendon_yield_stress,
            tendon_damping=np.array([m.damping for m in t_mat], dtype=float),
            bar_youngs_modulus=np.array([m.youngs_modulus for m in b_mat], dtype=float),
            bar_density=np.array([m.density for m in b_mat], dtype=float),
            bar_area=np.pi * (r_o**2 - r_i**2),
            bar_second_moment=np.pi / 4 * (r_o**4 - r_i**4),
            bar_outer_radius=r_o,
            bar_inner_radius=r_i,
            bar_yield_stress=np.array([m.yield_stress for m in b_mat], dtype=float),
            supported=supported,
            loads=loads,
            gravity=np.zeros(dim) if spec.gravity is None else np.array(spec.gravity, dtype=float),
            min_tendon_force=alpha,
            kappa_tendon_yield=sf.tendon_yield,
            kappa_bar_buckling=sf.bar_buckling,
            kappa_bar_yield=sf.bar_yield,
            collision_check=collision,
        )

    # -- sizes -----------------------------------------------------------------
    @property
    def controlled(self) -> np.ndarray:
        """Flat indices (node dim + direction) of the controlled directions p_cont, Eq. (5.2)."""
        if self.spec.controlled is None:
            return np.flatnonzero(~self.supported.reshape(-1))
        return np.array([(int(c[:-1]) - 1) * self.dim + DIRECTIONS.index(c[-1]) for c in self.spec.controlled])

    @property
    def n_nodes(self) -> int:
        return self.nodes.shape[0]

    @property
    def n_tendons(self) -> int:
        return self.tendons.shape[0]

    @property
    def n_bars(self) -> int:
        return self.bars.shape[0]

    @property
    def elements(self) -> np.ndarray:
        """All element node pairs, tendons first then bars, as in S = [S_t; S_b]. Shape (n_t + n_b, 2)."""
        return np.vstack([self.tendons, self.bars])

    @property
    def element_radii(self) -> np.ndarray:
        """Outer radius of every element [m], tendons first. Shape (n_t + n_b,)."""
        return np.concatenate([self.tendon_radius, self.bar_outer_radius])

    # -- derived physical properties ---------------------------------------------
    @cached_property
    def bar_lengths(self) -> np.ndarray:
        """Bar lengths L_b of the shape in the file [m] (constant, Eq. 3.18). Shape (n_b,)."""
        return np.linalg.norm(self.nodes[self.bars[:, 1]] - self.nodes[self.bars[:, 0]], axis=1)

    @cached_property
    def bar_masses(self) -> np.ndarray:
        """Bar masses m = rho A_b L_b [kg] (uniform tubes, Section 2.1). Shape (n_b,)."""
        return self.bar_density * self.bar_area * self.bar_lengths

    @property
    def tendon_yield_force(self) -> np.ndarray:
        """F_max,yield = A_t sigma_yield, Eq. (3.12) [N]. Shape (n_t,)."""
        return self.tendon_area * self.tendon_yield_stress

    @cached_property
    def bar_buckling_force(self) -> np.ndarray:
        """Euler buckling force pi^2 E I / L_b^2 (magnitude of Eq. 3.13) [N], pinned-pinned bars. Shape (n_b,)."""
        return np.pi**2 * self.bar_youngs_modulus * self.bar_second_moment / self.bar_lengths**2

    @property
    def bar_yield_force(self) -> np.ndarray:
        """A_b sigma_yield (magnitude of Eq. 3.14) [N]. Shape (n_b,)."""
        return self.bar_area * self.bar_yield_stress

    @cached_property
    def rigid_body_freedoms(self) -> int:
        """Number of rigid-body motions the supports leave free (0 when the structure is held).

        A rigid motion is v_i = v + omega x p_i; each fixed direction removes
        one linear combination. In 2-D there are 3 motions, in 3-D 6.
        """
        basis = rigid_motions(self.nodes)
        M = np.column_stack([b[self.supported] for b in basis]) if self.supported.any() else np.zeros((0, len(basis)))
        rank = np.linalg.matrix_rank(M) if M.size else 0
        return len(basis) - int(rank)


def rigid_motions(P: np.ndarray) -> list[np.ndarray]:
    """The rigid-body velocity fields v_i = v + omega x p_i of nodes ``P (n, dim)``: 3 in 2-D, 6 in 3-D, each (n, dim)."""
    n, dim = P.shape
    if dim == 2:
        return [np.tile([1.0, 0.0], (n, 1)), np.tile([0.0, 1.0], (n, 1)), np.column_stack([-P[:, 1], P[:, 0]])]
    return [np.tile(e, (n, 1)) for e in np.eye(3)] + [np.cross(e, P) for e in np.eye(3)]


def describe_directions(mask: np.ndarray) -> list[str]:
    """``supported`` mask -> ``['1x', '2x', '2y']`` (1-based nodes), for reports."""
    return [f"{i + 1}{DIRECTIONS[d]}" for i, d in zip(*np.nonzero(mask))]


def structure_summary(structure: Structure) -> dict:
    """A short JSON-ready description: name, dimension, counts, supports (``validate --json``, ``info``).

    ``supports`` lists the fixed nodal directions, 1-based (``['1x', '2x', '2y']``).
    """
    s = structure
    return {"name": s.spec.name, "dimension": s.dim, "nodes": s.n_nodes, "tendons": s.n_tendons, "bars": s.n_bars,
            "supports": describe_directions(s.supported), "supported_directions": int(s.supported.sum()),
            "gravity [m/s^2]": [float(g) for g in s.gravity]}
