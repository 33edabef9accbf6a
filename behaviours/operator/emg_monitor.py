"""``emg_monitor`` leaf: count the operator's EMG commands by class over a run (task metrics).

Runs beside the task (it never ends by itself) and counts every EMG command delivered after it
started (``adjust`` and ``grasp`` events, from the EMG decoder or any other source, by
``skills.operator.emg_classes.class_of_event``). Reports ``<name>.classes`` (count per class),
``<name>.commands`` (total) and ``<name>.mean_confidence`` (of the events that carry one).
"""

from __future__ import annotations

from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from behaviours.operator.base import OperatorLeaf
from behaviours.operator.wait_for_emg import EMG_EVENT_NAMES
from behaviours.registry import register_leaf
from skills.operator.emg_classes import class_of_event


class EmgMonitorParams(BaseModel):
    """Parameters of ``emg_monitor``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    sources: tuple[str, ...] = Field((), description="count only these sources (empty: any)")


@register_leaf("emg_monitor", EmgMonitorParams, category="operator")
class EmgMonitor(OperatorLeaf):
    """Count EMG commands by class and report them; RUNNING until halted."""

    def __init__(self, name: str, params: EmgMonitorParams) -> None:
        super().__init__(name)
        self.params = params
        self._cursor = 0
        self._classes: dict[str, int] = {}
        self._confidences: list[float] = []
        self._counted = True
        """Whether the counts changed since the feedback was written."""

    def initialise(self) -> None:
        """Start counting from the events delivered for this tick on."""
        self._cursor = self.events().tick_cursor()
        self._classes, self._confidences = {}, []
        self._counted = True

    def update(self) -> Status:
        """Count the new commands."""
        view = self.events()
        for event in view.events_after(self._cursor, EMG_EVENT_NAMES):
            if self.params.sources and event.source not in self.params.sources:
                continue
            emg_class = class_of_event(event.name, event.payload)
            if emg_class is None:
                continue
            self._classes[emg_class.value] = self._classes.get(emg_class.value, 0) + 1
            self._counted = True
            confidence = event.payload.get("confidence")
            if isinstance(confidence, int | float):
                self._confidences.append(float(confidence))
            self._report()
        self._cursor = view.cursor()
        if self._counted:  # the text of unchanged counts is the same: built once per change
            self.feedback_message = f"{sum(self._classes.values())} commands: {self._classes}"
            self._counted = False
        return Status.RUNNING

    def _report(self) -> None:
        if self._metrics is None:
            return
        self._metrics.report(f"{self.name}.classes", dict(sorted(self._classes.items())))
        self._metrics.report(f"{self.name}.commands", sum(self._classes.values()))
        if self._confidences:
            mean = sum(self._confidences) / len(self._confidences)
            self._metrics.report(f"{self.name}.mean_confidence", round(mean, 3))

    def terminate(self, new_status: Status) -> None:
        """Report the counts (also when no command came)."""
        if self.status is Status.RUNNING:
            self._report()
