"""The world-frame crop box of the depth-image leaves, as a parameter mix-in."""

from __future__ import annotations

from typing import Self

from pydantic import BaseModel, ConfigDict, Field, model_validator

Vec3 = tuple[float, float, float]


class WorkspaceParams(BaseModel):
    """A crop box in the world frame; subclasses set their scene's defaults."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    workspace_lower_m: Vec3 = Field(
        (-2.0, -2.0, -0.5), description="lower corner of the world crop box [m]"
    )
    workspace_upper_m: Vec3 = Field(
        (2.0, 2.0, 2.5), description="upper corner of the world crop box [m]"
    )

    @model_validator(mode="after")
    def _workspace_is_a_box(self) -> Self:
        lower, upper = self.workspace_lower_m, self.workspace_upper_m
        if any(lo >= hi for lo, hi in zip(lower, upper, strict=True)):
            raise ValueError(
                f"workspace_lower_m {lower} must be below workspace_upper_m {upper} on every "
                "axis [m]"
            )
        return self
