"""Fixed-status leaves: ``success``, ``failure``, ``running`` and ``scripted`` (a status list).

For stubbing branches, tests and demos.
"""

from __future__ import annotations

from enum import StrEnum

import py_trees
from pydantic import BaseModel, ConfigDict, Field

from behaviours.core.noparams import NoParams
from behaviours.registry import register_leaf


class _Constant(py_trees.behaviour.Behaviour):
    STATUS = py_trees.common.Status.SUCCESS

    def __init__(self, name: str, params: NoParams) -> None:
        super().__init__(name)
        self.params = params

    def update(self) -> py_trees.common.Status:
        """Return the fixed status."""
        return self.STATUS


@register_leaf("success", NoParams, category="core")
class AlwaysSuccess(_Constant):
    """Always succeed."""

    STATUS = py_trees.common.Status.SUCCESS


@register_leaf("failure", NoParams, category="core")
class AlwaysFailure(_Constant):
    """Always fail."""

    STATUS = py_trees.common.Status.FAILURE


@register_leaf("running", NoParams, category="core")
class AlwaysRunning(_Constant):
    """Always run."""

    STATUS = py_trees.common.Status.RUNNING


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
