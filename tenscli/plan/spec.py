"""The plan section: what shape change ``tenscli plan`` designs (Section 3.4, 5.1).

It may stand under ``plan:`` in a structure file or alone in a plan file.
Node numbers are 1-based; lengths in m, forces in N.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from tenscli.model.base import Direction, Strict, bounded

#: The largest length a plan may give [m] (breakpoints, baseline, offsets, held values, mirror points,
#: L_t,min): 1,000 km, far beyond any structure, so a larger number is a typo. Height and step are also
#: bounded by the structure's size (:func:`tenscli.plan.check.check_plan`).
MAX_LENGTH = 1e6
#: The smallest L_t,min [m]: the planner scales the constraint (3.19) by 1 / L_t,min.
MIN_TENDON_LENGTH = 1e-9
#: Objective weights are 0 (the term is off) or within [MIN_WEIGHT, MAX_WEIGHT]: the terms are scaled to
#: order 1 (tenscli.plan.points.objective_scales), so weights 1e12 apart cover every sensible trade-off.
MIN_WEIGHT, MAX_WEIGHT = 1e-12, 1e12
#: The largest force bound a plan may give [N] (Delta F): a million tonnes-force.
MAX_FORCE = 1e10
#: The largest bar condition-number bound (Section 3.1): 1e12 is singular to working precision.
MAX_CONDITION = 1e12
#: Height and step at most this many times the structure's size (the largest side of its nodes' bounding box),
#: and the rising and falling parts of the curve at least MIN_CURVE_PART of it (A of Eq. 5.1 stays finite).
MAX_SHAPE_SIZE, MIN_CURVE_PART = 10.0, 1e-6
#: Delta F at least this fraction of the largest allowed tendon force kappa A_t sigma_yield (a smaller bound
#: holds every force to rounding; :func:`tenscli.plan.check.check_plan`).
MIN_FORCE_CHANGE = 1e-9


Length = bounded(-MAX_LENGTH, MAX_LENGTH, "[m]")
Weight = bounded(MIN_WEIGHT, MAX_WEIGHT, "", zero=True)
NormalComponent = bounded(-MAX_LENGTH, MAX_LENGTH, "")


class ShapeRow(Strict):
    """Nodes that follow the curve, each at ``curve(along) + offset`` in the across direction."""

    nodes: list[int] = Field(min_length=1, description="Nodes on this row, 1-based.")
    offset: Length = Field(0.0, description="Offset of the row from the curve in the across direction [m]; "
                           "within +-1e6 m.")


class SecondOrderShape(Strict):
    """The second-order shape of Eq. (5.1), moving by ``step`` each step.

    y(x) = y0 for x <= x0; (A/2)(x - x0)^2 + y0 up to x1; linear up to x2;
    -(A/2)(x - x2)^2 + A (x1 - x0)(x - x2) + y(x2) up to x3; y(x3) beyond,
    with A = h / ((x1 - x0)(x3 - x1)). At step k every breakpoint is
    x_i(k) = x_i(0) + k * step. With x1 - x0 = x3 - x2 the curve is smooth
    and rises by exactly h.
    """

    kind: Literal["second_order"] = Field(description="Eq. (5.1).")
    height: Length = Field(description="h [m]: the rise of the curve (negative: a dip); at most 10 times the "
                           "structure's size (the largest side of its nodes' bounding box) in magnitude.")
    breakpoints: tuple[Length, Length, Length, Length] = Field(
        description="x0, x1, x2, x3 at step 0 [m], within +-1e6 m; x1 - x0 and x3 - x2 at least 1e-6 of the "
                    "structure's size.")
    step: Length = Field(description="Delta x [m] added to every breakpoint per step (negative: right to left); "
                         "at most 10 times the structure's size in magnitude.")
    baseline: Length = Field(0.0, description="y0 [m], within +-1e6 m.")
    along: Direction = Field("x", description="The coordinate the curve is a function of.")
    across: Direction = Field("y", description="The coordinate that follows the curve.")
    rows: list[ShapeRow] = Field(min_length=1, description="The nodes that follow the curve.")

    @model_validator(mode="after")
    def _ordered(self) -> SecondOrderShape:
        x0, x1, x2, x3 = self.breakpoints
        if not (x0 < x1 <= x2 < x3):
            raise ValueError(f"breakpoints must satisfy x0 < x1 <= x2 < x3, got {list(self.breakpoints)}")
        if self.along == self.across:
            raise ValueError("'along' and 'across' must be different directions")
        return self


class DesiredPosition(Strict):
    """Chosen nodal coordinates held at a value, Eq. (3.16) with A_eqP and p_position."""

    node: int = Field(description="Node, 1-based.")
    fixed: list[Direction] = Field(min_length=1, description="The coordinates held.")
    value: list[Length] | None = Field(None, description="Their values [m], one per entry of `fixed`, within +-1e6 m; "
                                       "default: the initial position.")


class Mirror(Strict):
    """Symmetry used to remove variables: node ``image`` is the mirror image of node ``node``."""

    node: int = Field(description="Node whose coordinates stay variables, 1-based.")
    image: int = Field(description="Node placed at the mirror image, 1-based.")
    point: list[Length] = Field(description="A point on the mirror plane (line in 2-D) [m], within +-1e6 m.")
    normal: list[NormalComponent] = Field(description="Normal of the mirror plane [-], components within "
                                                  "+-1e6, its length at least 1e-12.")


#: The most steps a plan may have: each is a nonlinear programme (tens of milliseconds at thesis size), so
#: more is hours of planning, and the artifacts of the later stages grow with the points.
MAX_STEPS = 100_000


class MaxForceChange(Strict):
    """Delta F of Eq. (3.15): give exactly one."""

    absolute: float | None = Field(None, gt=0, le=MAX_FORCE, description=f"Delta F [N], in (0, {MAX_FORCE:g}]; at "
                                   f"least {MIN_FORCE_CHANGE:g} of the largest allowed tendon force kappa A_t sigma_yield.")
    fraction_of_max_tendon_force: float | None = Field(
        None, ge=MIN_FORCE_CHANGE, le=1, description="Delta F as a fraction of the largest allowed tendon force kappa A_t sigma_yield "
        "[-]; at most 1 (a tendon force stays between alpha and that force, so no change is larger), at least "
        f"{MIN_FORCE_CHANGE:g}."
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> MaxForceChange:
        if (self.absolute is None) == (self.fraction_of_max_tendon_force is None):
            raise ValueError("give exactly one of 'absolute' [N] or 'fraction_of_max_tendon_force' [-]")
        return self


class Objective(Strict):
    """Weights of the objective terms, Section 3.4.2 (the thesis uses control effort alone)."""

    control_effort: Weight = Field(1.0, description="Weight of sum (L_t,k - L_t,k-1)^2, Eq. (3.20) [-] (each "
                                   "term is divided by its scale, tenscli.plan.points.objective_scales); "
                                   f"0 (off) or in [{MIN_WEIGHT:g}, {MAX_WEIGHT:g}], as every weight.")
    manipulability: Weight = Field(0.0, description="Weight of the sum of squared bar condition numbers [-].")
    forces: Weight = Field(0.0, description="Weight of sum F*^2 (all elements) [-].")
    force_changes: Weight = Field(0.0, description="Weight of sum (F*_k - F*_k-1)^2 [-].")

    @model_validator(mode="after")
    def _something(self) -> Objective:
        if not any((self.control_effort, self.manipulability, self.forces, self.force_changes)):
            raise ValueError("at least one objective weight must be positive")
        return self


class PlanConstraints(Strict):
    """Constraint parameters of Section 3.4.4 (integrity, limits and bar lengths always apply)."""

    min_tendon_length: float = Field(ge=MIN_TENDON_LENGTH, le=MAX_LENGTH, description="L_t,min of Eq. (3.19) [m], "
                                     f"in [{MIN_TENDON_LENGTH:g}, {MAX_LENGTH:g}].")
    max_force_change: MaxForceChange | None = Field(None, description="Delta F of Eq. (3.15); omitted: no limit.")
    max_condition_number: float | None = Field(
        None, gt=1, le=MAX_CONDITION, description=f"Upper bound on each bar's condition number (Section 3.1), in "
        f"(1, {MAX_CONDITION:g}]; omitted: monitored only."
    )
    condition_bars: list[int] | None = Field(None, description="Bars the bound applies to, 1-based; default all.")
    collision: bool | None = Field(None, description="Collision constraint (Section 3.2); default: the structure's checks.collision.")


class PlanSpec(Strict):
    """A shape change: steps, shape, held coordinates, objective, constraints."""

    steps: int = Field(ge=1, le=MAX_STEPS, description="Steps after the initial shape; the plan has steps + 1 "
                       f"operating points. At most {MAX_STEPS:,}.")
    shape: SecondOrderShape | None = Field(None, description="The second-order shape of Eq. (5.1).")
    shape_constraints: list[str] = Field(
        default_factory=list,
        description=(
            "Shape constraints f(p) = 0 of Eq. (3.17) as expressions, e.g. 'y12 - y11 = 0.25'. Names: x3, y3, z3 "
            "(coordinates of node 3 [m]), k (step), s = k / steps; functions sin cos tan sqrt exp log; pi."
        ),
    )
    desired_positions: list[DesiredPosition] = Field(default_factory=list, description="Held coordinates, Eq. (3.16).")
    symmetry: list[Mirror] = Field(default_factory=list, description="Mirror symmetries that remove variables.")
    objective: Objective = Field(default_factory=Objective, description="Objective weights.")
    constraints: PlanConstraints = Field(description="Constraint parameters.")
    whole_trajectory: bool = Field(
        False, description="Also optimise all steps jointly (sum of Eq. 3.20), warm-started from the step-by-step plan."
    )
    solver: Literal["auto", "slsqp", "ipopt"] = Field(
        "auto",
        description=(
            "The NLP solver of each step: slsqp (dense, the forces an implicit function of the shape), ipopt (sparse: "
            "the forces and the statics QP's multipliers as variables, tenscli.plan.nlp) or auto (ipopt above "
            "120 free coordinates where the plan bounds or weights no bar condition number)."
        ),
    )
