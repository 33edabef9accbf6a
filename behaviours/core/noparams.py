"""``NoParams``: the parameter model of node types that take no parameters."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class NoParams(BaseModel):
    """A node type without parameters."""

    model_config = ConfigDict(extra="forbid", frozen=True)
