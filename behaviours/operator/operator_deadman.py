"""``operator_deadman`` guard: running while the operator's command stays fresh, failing after."""

from __future__ import annotations

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.operator.base import OperatorLeaf
from behaviours.registry import register_leaf
from skills.operator.deadman import DeadmanMonitor


class OperatorDeadmanParams(BaseModel):
    """Parameters of ``operator_deadman``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    command: str = Field("box_pose", min_length=1, description="command channel to watch")
    timeout_s: float = Field(
        0.5, gt=0, description="fail when the newest command is older than this [s]"
    )


@register_leaf("operator_deadman", OperatorDeadmanParams, category="guards")
class OperatorDeadman(OperatorLeaf):
    """Teleoperation dead-man: RUNNING while commands arrive, FAILURE once they stop."""

    def __init__(self, name: str, params: OperatorDeadmanParams) -> None:
        super().__init__(name)
        self.params = params
        self._deadman = DeadmanMonitor(params.timeout_s)

    def initialise(self) -> None:
        """Start the clock: a command is required within ``timeout_s``."""
        self._deadman.start(self.events().now_s())

    def update(self) -> Status:
        """Running while fresh, failure when stale."""
        view = self.events()
        cmd = view.latest_command(self.params.command)
        status = self._deadman.check(view.now_s(), None if cmd is None else cmd.stamp_s)
        if status.alive:
            self.feedback_later("'{}' fresh (age {:.3f} s)", self.params.command, status.age_s)
            return Status.RUNNING
        what = "no command" if not status.seen else "command stale"
        self.feedback_message = (
            f"dead-man tripped: {what} on '{self.params.command}' for {status.age_s:.2f} s "
            f"(limit {self.params.timeout_s} s)"
        )
        return Status.FAILURE
