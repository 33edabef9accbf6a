"""Decorator node types (exactly one child), over py_trees' own classes.

retry, timeout, inverter, repeat, oneshot, the status conversions and the eternal guard.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from typing import Any, cast

import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field, field_validator

from behaviours.context import EventView, context_from_kwargs
from behaviours.core.compare import BlackboardCondition
from behaviours.core.events import view_after_setup
from behaviours.core.noparams import NoParams
from behaviours.registry import BuildFn, NodeKind, NodeSpec, register

Behaviour = py_trees.behaviour.Behaviour


class RetryParams(BaseModel):
    """Parameters of ``retry``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    attempts: int = Field(..., ge=1, description="attempts before failing (1 = no retry) [-]")


class TimeoutParams(BaseModel):
    """Parameters of ``timeout``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    duration_s: float = Field(..., gt=0, description="time the child may run [s, run clock]")


class RepeatParams(BaseModel):
    """Parameters of ``repeat``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    count: int = Field(..., ge=-1, description="successes to repeat for; -1 repeats forever [-]")

    @field_validator("count")
    @classmethod
    def _not_zero(cls, value: int) -> int:
        if value == 0:
            raise ValueError("count must be -1 (forever) or at least 1")
        return value


class OneShotPolicy(StrEnum):
    """When a oneshot latches its child's result."""

    ON_COMPLETION = "on_completion"
    ON_SUCCESSFUL_COMPLETION = "on_successful_completion"


class OneShotParams(BaseModel):
    """Parameters of ``oneshot``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    policy: OneShotPolicy = Field(
        OneShotPolicy.ON_COMPLETION,
        description="on_completion: latch success or failure; on_successful_completion: "
        "latch success only, re-run after a failure",
    )


class GuardParams(BlackboardCondition):
    """Parameters of ``eternal_guard``: the condition checked before every tick of the child."""


class SimTimeout(py_trees.decorators.Timeout):
    """py_trees' Timeout measured on the run's clock (simulated or wall) instead of monotonic."""

    def __init__(self, name: str, child: Behaviour, duration: float) -> None:
        super().__init__(name=name, child=child, duration=duration)
        self._events: EventView | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the run's clock from the executive's context."""
        self._events = context_from_kwargs(kwargs, self.name).events

    def _clock(self) -> float:
        return view_after_setup(self, self._events).now_s()

    def initialise(self) -> None:
        """Start the countdown on the run's clock."""
        self.finish_time = self._clock() + self.duration
        self.feedback_message = ""

    def update(self) -> Status:
        """Fail and halt the child once the duration has passed while it still runs."""
        now = self._clock()
        if self.decorated.status == Status.RUNNING and now >= self.finish_time:
            self.feedback_message = f"timed out after {self.duration} s"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        if self.decorated.status == Status.RUNNING:
            self.feedback_message = f"{self.finish_time - now:.3f} s left"
        else:
            self.feedback_message = "child finished in time"
        return self.decorated.status


def _one(children: Sequence[Behaviour]) -> Behaviour:
    return children[0]


def _retry(name: str, params: BaseModel, children: Sequence[Behaviour]) -> Behaviour:
    p = cast(RetryParams, params)
    return py_trees.decorators.Retry(name, _one(children), num_failures=p.attempts)


def _timeout(name: str, params: BaseModel, children: Sequence[Behaviour]) -> Behaviour:
    p = cast(TimeoutParams, params)
    return SimTimeout(name, _one(children), duration=p.duration_s)


def _repeat(name: str, params: BaseModel, children: Sequence[Behaviour]) -> Behaviour:
    p = cast(RepeatParams, params)
    return py_trees.decorators.Repeat(name, _one(children), num_success=p.count)


def _oneshot(name: str, params: BaseModel, children: Sequence[Behaviour]) -> Behaviour:
    p = cast(OneShotParams, params)
    policy = (
        py_trees.common.OneShotPolicy.ON_COMPLETION
        if p.policy is OneShotPolicy.ON_COMPLETION
        else py_trees.common.OneShotPolicy.ON_SUCCESSFUL_COMPLETION
    )
    return py_trees.decorators.OneShot(name, _one(children), policy=policy)


def _eternal_guard(name: str, params: BaseModel, children: Sequence[Behaviour]) -> Behaviour:
    p = cast(GuardParams, params)
    variable = p.key.split(".", 1)[0]

    def condition(blackboard: py_trees.blackboard.Client) -> bool:
        return p.holds(blackboard.get)

    return py_trees.decorators.EternalGuard(
        name, _one(children), condition=condition, blackboard_keys=[variable]
    )


def _wrap(cls: type[py_trees.decorators.Decorator]) -> BuildFn:
    def build(name: str, params: BaseModel, children: Sequence[Behaviour]) -> Behaviour:
        return cls(name=name, child=_one(children))

    return build


def _decorator(type_name: str, params: type[BaseModel], build: BuildFn, summary: str) -> None:
    register(NodeSpec(type_name, NodeKind.DECORATOR, params, build, summary, "core"))


_decorator("retry", RetryParams, _retry, "Re-run the child after a failure, up to N attempts.")
_decorator(
    "timeout", TimeoutParams, _timeout, "Fail and halt the child if it runs longer than S seconds."
)
_decorator("repeat", RepeatParams, _repeat, "Re-run the child until it has succeeded N times.")
_decorator("oneshot", OneShotParams, _oneshot, "Run the child to completion once, then latch.")
_decorator(
    "eternal_guard",
    GuardParams,
    _eternal_guard,
    "Check a blackboard condition before every tick; halt the child and fail when it fails.",
)
_decorator("inverter", NoParams, _wrap(py_trees.decorators.Inverter), "Swap success and failure.")
for _type_name, _cls, _summary in (
    ("failure_is_success", py_trees.decorators.FailureIsSuccess, "Report failure as success."),
    ("failure_is_running", py_trees.decorators.FailureIsRunning, "Report failure as running."),
    ("success_is_failure", py_trees.decorators.SuccessIsFailure, "Report success as failure."),
    ("success_is_running", py_trees.decorators.SuccessIsRunning, "Report success as running."),
    ("running_is_success", py_trees.decorators.RunningIsSuccess, "Report running as success."),
    ("running_is_failure", py_trees.decorators.RunningIsFailure, "Report running as failure."),
):
    _decorator(_type_name, NoParams, _wrap(_cls), _summary)
