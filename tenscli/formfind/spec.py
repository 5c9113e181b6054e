"""The ``formfind`` section of a structure file: how ``tenscli formfind`` finds the shape.

The file's nodes are the start (``force_density``: the fixed coordinates; ``target_shape``:
the target), its supports the default fixed nodes. Force densities are in N/m.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from tenscli.model.base import Strict


class ForceDensities(Strict):
    """q = F / L per element [N/m]: one number for every tendon (bar), or a list in file order."""

    tendons: float | list[float] = Field(description="Tendon force densities [N/m], > 0 in tension.")
    bars: float | list[float] = Field(description="Bar force densities [N/m], < 0 in compression.")


class FormfindSpec(Strict):
    """Form-finding of the structure's shape (issue 13)."""

    method: Literal["force_density", "target_shape"] = Field(description=(
        "force_density: the coordinates for the given force densities, fixed nodes held; "
        "target_shape: coordinates and force densities together, close to the file's nodes."))
    force_densities: ForceDensities | None = Field(None, description="Needed by force_density.")
    fixed: list[int] | None = Field(None, description="Nodes held at their position, 1-based; default: the supported nodes.")
    gravity_loads: bool = Field(True, description="force_density: the half bar weights (Eq. 2.46) as loads when the file has gravity.")
