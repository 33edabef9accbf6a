"""Fixed-status leaves: ``success``, ``failure``, ``running`` and ``scripted`` (a status list),
for stubbing branches, tests and demos."""

from __future__ import annotations

from enum import StrEnum

import py_trees
from pydantic import BaseModel, ConfigDict, Field

from behaviours.registry import register_leaf


class NoParams(BaseModel):
    """A leaf without parameters."""

    model_config = ConfigDict(extra="forbid", frozen=True)


@register_leaf("success", NoParams, category="core")
class AlwaysSuccess(py_trees.behaviours.Success):
    """Always succeed."""

    def __init__(self, name: str, params: NoParams) -> None:
        super().__init__(name)


@register_leaf("failure", NoParams, category="core")
class AlwaysFailure(py_trees.behaviours.Failure):
    """Always fail."""

    def __init__(self, name: str, params: NoParams) -> None:
        super().__init__(name)


@register_leaf("running", NoParams, category="core")
class AlwaysRunning(py_trees.behaviours.Running):
    """Always run."""

    def __init__(self, name: str, params: NoParams) -> None:
        super().__init__(name)


class StatusName(StrEnum):
    """A behaviour status as written in tree files."""

    SUCCESS = "success"
    FAILURE = "failure"
    RUNNING = "running"


_STATUS = {
    StatusName.SUCCESS: py_trees.common.Status.SUCCESS,
    StatusName.FAILURE: py_trees.common.Status.FAILURE,
    StatusName.RUNNING: py_trees.common.Status.RUNNING,
}


class ScriptedParams(BaseModel):
    """Parameters of ``scripted``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    statuses: tuple[StatusName, ...] = Field(
        ..., min_length=1, description="status returned on each successive tick"
    )
    eventually: StatusName | None = Field(
        None, description="status once the list is used up; none: start the list again"
    )


@register_leaf("scripted", ScriptedParams, category="core")
class Scripted(py_trees.behaviours.StatusQueue):
    """Return the listed statuses tick by tick (py_trees StatusQueue)."""

    def __init__(self, name: str, params: ScriptedParams) -> None:
        super().__init__(
            name,
            queue=[_STATUS[s] for s in params.statuses],
            eventually=None if params.eventually is None else _STATUS[params.eventually],
        )
        self.params = params
