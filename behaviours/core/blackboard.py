"""Blackboard leaves: ``check_blackboard`` (compare a key with a value) and ``set_blackboard``."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.core.compare import BlackboardCondition, compare
from behaviours.registry import BLACKBOARD_EXTRA, register_leaf


class CheckBlackboardParams(BlackboardCondition):
    """Parameters of ``check_blackboard``: the condition that makes it succeed."""


@register_leaf("check_blackboard", CheckBlackboardParams, category="core")
class CheckBlackboard(py_trees.behaviour.Behaviour):
    """Succeed if the blackboard value compares true with the given value, else fail."""

    def __init__(self, name: str, params: CheckBlackboardParams) -> None:
        super().__init__(name)
        self.params = params
        self._bb = self.attach_blackboard_client(name=name)
        self._bb.register_key(params.key.split(".", 1)[0], access=py_trees.common.Access.READ)

    def update(self) -> Status:
        """Compare once per tick; a missing key fails."""
        p = self.params
        try:
            actual = self._bb.get(p.key)
        except KeyError:
            self.feedback_message = f"'{p.key}' is not set"
            return Status.FAILURE
        if compare(p.op, actual, p.value):
            self.feedback_message = f"{p.key} {p.op} {p.value!r}"
            return Status.SUCCESS
        self.feedback_message = f"{p.key} = {actual!r}, not {p.op} {p.value!r}"
        return Status.FAILURE


class SetBlackboardParams(BaseModel):
    """Parameters of ``set_blackboard``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    key: str = Field(
        ...,
        description="blackboard key to write, e.g. /task/phase",
        json_schema_extra={BLACKBOARD_EXTRA: "write"},
    )
    value: Any = Field(..., description="value to write (any YAML value)")
    overwrite: bool = Field(True, description="false: keep an existing value and still succeed")


@register_leaf("set_blackboard", SetBlackboardParams, category="core")
class SetBlackboard(py_trees.behaviours.SetBlackboardVariable):
    """Write a value to a blackboard key and succeed."""

    def __init__(self, name: str, params: SetBlackboardParams) -> None:
        super().__init__(
            name=name,
            variable_name=params.key,
            variable_value=params.value,
            overwrite=params.overwrite,
        )
        self.params = params
