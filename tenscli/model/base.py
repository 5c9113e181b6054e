"""Base of every record of the YAML formats (structure and plan)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

Direction = Literal["x", "y", "z"]
DIRECTIONS: tuple[str, ...] = ("x", "y", "z")
PositiveFloat = Annotated[float, Field(gt=0)]


def bounded(low: float, high: float, unit: str, *, zero: bool = False):
    """A float type accepting ``[low, high]`` (and 0 with ``zero``), whose error names the range and the unit.

    The range is in the JSON schema too (``tenscli schema``). Used where the loader cannot name the range
    itself: items of lists and tuples, and ranges with 0 beside them.
    """
    accepted = f"in [{low:g}, {high:g}]" + (f" {unit}" if unit else "")
    accepted = f"0 or {accepted}" if zero else accepted

    def check(value: float) -> float:
        if not (low <= value <= high or (zero and value == 0)):
            raise ValueError(f"must be {accepted}")
        return value

    schema = {"maximum": high} | ({"minimum": 0 if zero else low})
    return Annotated[float, AfterValidator(check), Field(json_schema_extra=schema)]


class Strict(BaseModel):
    """Unknown keys are errors (STYLE.md habit 7); records are immutable; no number is infinite or NaN."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
