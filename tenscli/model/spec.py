"""The structure file format, validated with pydantic v2.

This module only describes the *shape* of a structure file: types, units,
signs and cross-field rules within one record. Rules that need the whole
topology (node indices in range, Class 1, coincident nodes, ...) live in
:func:`tenscli.model.structure.check_topology`, which reports the element or
node involved.

Every quantity is SI; each field's description states its unit, and the JSON
Schema printed by ``tenscli schema`` carries those descriptions.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, model_validator

from tenscli.model.base import DIRECTIONS, Direction, Strict as _Strict, bounded
from tenscli.formfind.spec import FormfindSpec
from tenscli.plan.spec import PlanSpec

__all__ = ["DIRECTIONS", "Direction", "StructureSpec", "json_schema"]


#: The largest coordinate magnitude [m]: a structure a thousand kilometres across is a unit error, and
#: beyond it lengths and the coincidence tolerance (relative to the structure's size) lose their meaning.
COORDINATE_MAX = 1e6
Coordinate = bounded(-COORDINATE_MAX, COORDINATE_MAX, "[m]")

#: Cross-section radii [m]: a micrometre fibre to a 10 m column; beyond, the section is a typing error.
RADIUS_MIN, RADIUS_MAX = 1e-6, 10.0


class Material(_Strict):
    """An isotropic linear-elastic material (thesis Table A.1).

    The ranges span every engineering material (foams and hydrogels to carbon nanotubes);
    a value outside them is a typing or unit error, and would give infinite or zero forces.
    """

    density: float = Field(ge=1e-3, le=1e5, description="Mass density rho [kg/m^3], in [1e-3, 1e5].")
    youngs_modulus: float = Field(ge=1e3, le=1e13, description="Young's modulus E [N/m^2], in [1e3, 1e13].")
    yield_stress: float = Field(ge=1.0, le=1e11, description="Yield stress sigma_yield [N/m^2], in [1, 1e11].")
    damping: float = Field(
        0.0,
        ge=0,
        le=1e9,
        description="Tendon damping coefficient d_damp of Eq. (2.15) [N s/m], in [0, 1e9]; used for tendons only.",
    )


class BarSection(_Strict):
    """A round tube (inner_radius 0 for a solid rod)."""

    outer_radius: float = Field(ge=RADIUS_MIN, le=RADIUS_MAX, description="Outer radius r_bout [m], in [1e-6, 10].")
    inner_radius: float = Field(0.0, ge=0, description="Inner radius r_bin [m], below outer_radius.")

    @model_validator(mode="after")
    def _inner_below_outer(self) -> BarSection:
        if self.inner_radius >= self.outer_radius:
            raise ValueError(
                f"inner_radius {self.inner_radius:g} m must be below outer_radius {self.outer_radius:g} m"
            )
        return self


class TendonSection(_Strict):
    """A solid round tendon."""

    radius: float = Field(ge=RADIUS_MIN, le=RADIUS_MAX, description="Tendon radius r_t [m], in [1e-6, 10].")


def _pair_to_record(value: Any) -> Any:
    """Accept the short form ``[i, j]`` for ``{nodes: [i, j]}``."""
    if isinstance(value, (list, tuple)):
        return {"nodes": value}
    return value


class ElementRecord(_Strict):
    """One row of S_t or S_b: a node pair, optionally with its own material and section."""

    nodes: tuple[int, int] = Field(description="Start and end node, 1-based (a row of S_t or S_b).")
    material: str | None = Field(None, description="Name of an entry of `materials`; default from `defaults`.")
    section: str | None = Field(
        None, description="Name of an entry of `bar_sections` / `tendon_sections`; default from `defaults`."
    )


Element = Annotated[
    ElementRecord, BeforeValidator(_pair_to_record, json_schema_input_type=tuple[int, int] | ElementRecord)
]


class Defaults(_Strict):
    """Material and section used by elements that do not name their own."""

    bar_material: str | None = Field(None, description="Default material of bars.")
    bar_section: str | None = Field(None, description="Default entry of `bar_sections`.")
    tendon_material: str | None = Field(None, description="Default material of tendons.")
    tendon_section: str | None = Field(None, description="Default entry of `tendon_sections`.")


class Support(_Strict):
    """A joint to the fixed world: the listed directions of one node are fixed (Section 2.3.2, Eq. 3.16)."""

    node: int = Field(description="Supported node, 1-based.")
    fixed: list[Direction] = Field(min_length=1, description="Fixed global directions of the node, e.g. [x, y].")

    @model_validator(mode="after")
    def _unique_directions(self) -> Support:
        if len(set(self.fixed)) != len(self.fixed):
            raise ValueError(f"direction listed twice in {self.fixed}")
        return self


class Load(_Strict):
    """An external nodal force, part of w in Eq. (2.14)."""

    node: int = Field(description="Loaded node, 1-based.")
    force: list[float] = Field(description="Force vector [N], one entry per dimension.")


class MinTendonForce(_Strict):
    """The integrity bound alpha of Eq. (2.45)/(2.59): give exactly one of the two."""

    absolute: float | None = Field(None, gt=0, description="alpha [N], the same for every tendon.")
    fraction_of_yield: float | None = Field(
        None, gt=0, lt=1, description="alpha as a fraction of each tendon's yield force A_t sigma_yield [-]."
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> MinTendonForce:
        if (self.absolute is None) == (self.fraction_of_yield is None):
            raise ValueError("give exactly one of 'absolute' [N] or 'fraction_of_yield' [-]")
        return self


class SafetyFactors(_Strict):
    """The factors kappa of Eq. (3.12)-(3.14), 0 < kappa <= 1."""

    tendon_yield: float = Field(1.0, gt=0, le=1, description="kappa on tendon yield, Eq. (3.12) [-].")
    bar_buckling: float = Field(1.0, gt=0, le=1, description="kappa on bar Euler buckling, Eq. (3.13) [-].")
    bar_yield: float = Field(1.0, gt=0, le=1, description="kappa on bar compressive yield, Eq. (3.14) [-].")


class Integrity(_Strict):
    """Integrity and force-limit parameters (Sections 2.4 and 3.3)."""

    min_tendon_force: MinTendonForce = Field(description="The minimum tendon force alpha.")
    safety_factors: SafetyFactors = Field(default_factory=SafetyFactors, description="kappa factors.")


class Checks(_Strict):
    """Switches of the geometric checks."""

    collision: bool | None = Field(
        None,
        description=(
            "Check element collisions (Section 3.2). Default: on in 3-D, off in 2-D, where a planar "
            "structure overlaps by construction (Section 5.1.1)."
        ),
    )


class StructureSpec(_Strict):
    """A Class 1 tensegrity structure: geometry, topology, materials, supports and loads."""

    name: str = Field(description="Short name of the structure.")
    description: str = Field("", description="Free text.")
    dimension: Literal[2, 3] = Field(description="2 for a planar structure, 3 for a spatial one.")
    nodes: list[list[Coordinate]] = Field(
        min_length=2,
        description="Node coordinates p_i [m], node i+1 on line i; [x, y] in 2-D (a third entry must be 0), [x, y, z] "
                    "in 3-D; each in [-1e6, 1e6].",
    )
    tendons: list[Element] = Field(description="Tendon connectivity S_t, rows [start, end], 1-based nodes.")
    bars: list[Element] = Field(min_length=1, description="Bar connectivity S_b, rows [start, end], 1-based nodes.")
    materials: dict[str, Material] = Field(min_length=1, description="Named materials.")
    bar_sections: dict[str, BarSection] = Field(min_length=1, description="Named bar cross-sections.")
    tendon_sections: dict[str, TendonSection] = Field(min_length=1, description="Named tendon cross-sections.")
    defaults: Defaults = Field(default_factory=Defaults, description="Default material and section names.")
    supports: list[Support] = Field(default_factory=list, description="Joints to the fixed world.")
    gravity: list[float] | None = Field(
        None, description="Gravity vector G [m/s^2], one entry per dimension; omitted means no gravity."
    )
    loads: list[Load] = Field(default_factory=list, description="External nodal loads w [N].")
    integrity: Integrity = Field(description="Minimum tendon force and safety factors.")
    checks: Checks = Field(default_factory=Checks, description="Switches of geometric checks.")
    controlled: list[str] | None = Field(
        None,
        description=(
            "The controlled nodal directions p_cont (Eq. 5.2), e.g. [1y, 3y, 5x]: node number and direction; "
            "default: every free nodal direction."
        ),
    )
    plan: PlanSpec | None = Field(
        None, description="The shape change for `tenscli plan` (may also come from a separate plan file)."
    )
    formfind: FormfindSpec | None = Field(None, description="How `tenscli formfind` finds the shape of this file.")


def json_schema(plan: bool = False, sweep: bool = False) -> dict[str, Any]:
    """The JSON Schema of the structure file format, or of a plan or sweep file (for editor completion)."""
    if sweep:
        from tenscli.sweep.spec import SweepSpec

        model, title = SweepSpec, "tenscli sweep file"
    else:
        model, title = (PlanSpec, "tenscli plan file") if plan else (StructureSpec, "tenscli structure file")
    schema = model.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = title
    return schema
