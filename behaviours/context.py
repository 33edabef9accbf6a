"""What the executive hands every behaviour in ``setup(context=...)``.

Behaviours never open a simulator, a file or a network session themselves: they get the world
(drivers), the event view, the metrics sink and the job queue (work off the tick) here.
``world`` is None when a tree is only validated or drawn, so ``__init__`` must not need it.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

from ambidex.errors import BehaviourError
from ambidex.events import Command, Event
from drivers.interfaces import Arm, Camera, Gripper, World


class EventView(Protocol):
    """Read access to the events and commands the executive has delivered so far.

    Events are delivered in order before each tick. A leaf that waits for an event takes a
    ``cursor()`` in ``initialise`` and asks for the events after it in ``update``.
    """

    def now_s(self) -> float:
        """The run's clock [s]."""

    def cursor(self) -> int:
        """Position after the newest delivered event."""

    def tick_cursor(self) -> int:
        """Position before the events delivered for the current tick (``<= cursor()``).

        A leaf that starts on this tick takes ``tick_cursor()`` so that an event delivered
        just before its first tick still counts.
        """

    def events_after(self, cursor: int, names: Collection[str] | None = None) -> list[Event]:
        """Delivered events after ``cursor``, oldest first, optionally only those named."""

    def latest_command(self, name: str) -> Command | None:
        """The newest value of a command channel, or None if none arrived yet."""


class MetricsSink(Protocol):
    """Where leaves report task metrics for the run summary and the recording."""

    def report(self, name: str, value: Any) -> None:
        """Record a named metric value (JSON-serialisable); the last report wins in the summary."""

    def signal(self, name: str, value: Any) -> None:
        """Record a time-stamped signal sample (e.g. squeeze force) in the recording."""


T = TypeVar("T")
T_co = TypeVar("T_co", covariant=True)


class PendingJob(Protocol[T_co]):
    """A computation a leaf submitted; poll ``done()`` each tick, then read ``result()``."""

    def done(self) -> bool:
        """Whether the result may be read now."""

    def result(self) -> T_co:
        """The computation's value (its exception is raised here)."""

    def wait(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` [s] of wall time for the computation; whether it finished.
        Only a leaf's ``setup`` may wait (camera warm-up): on the tick, poll ``done()``."""


class JobQueue(Protocol):
    """Where leaves put work longer than about 1 ms, so ``update`` never blocks.

    The executive's implementation (``executive/jobs.py``) runs jobs in worker threads; on the
    simulated clock a result is visible exactly ``latency_s`` after the submit (default: the
    pipeline's benchmark median), so runs stay reproducible.
    """

    def submit(
        self, name: str, fn: Callable[..., T], *args: Any, latency_s: float | None = None
    ) -> PendingJob[T]:
        """Start ``fn(*args)``; ``fn`` must read only its arguments (copies, snapshots)."""


class _Finished(Generic[T]):
    """A job computed when it was submitted."""

    def __init__(self, fn: Callable[..., T], args: tuple[Any, ...]) -> None:
        self._error: Exception | None = None
        try:
            self._value: T | None = fn(*args)
        except Exception as e:  # raised again from result(), as a pool's job would
            self._value, self._error = None, e

    def done(self) -> bool:
        return True

    def wait(self, timeout_s: float) -> bool:
        return True

    def result(self) -> T:
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]


class InlineJobs:
    """A job queue that computes each job at its submit (tools and tests that tick leaves
    without the runner; the runner hands leaves ``executive.jobs.JobService``)."""

    def submit(
        self, name: str, fn: Callable[..., T], *args: Any, latency_s: float | None = None
    ) -> PendingJob[T]:
        """Compute ``fn(*args)`` now; the job is done at once."""
        return _Finished(fn, args)


@dataclass(frozen=True)
class LeafContext:
    """Everything a behaviour may use at run time.

    Attributes:
        world: the simulated or remote world, or None when only validating or drawing.
        events: delivered events and commands.
        metrics: the run's metrics sink.
        jobs: where leaves submit long computations (default: computed at submit).
    """

    world: World | None
    events: EventView
    metrics: MetricsSink
    jobs: JobQueue = field(default_factory=InlineJobs)

    def require_world(self, who: str) -> World:
        """The world, or an error naming the node that needed it."""
        if self.world is None:
            raise BehaviourError(f"{who}: needs a world (a scene) to run; pass --scene", node=who)
        return self.world

    def arm(self, name: str, who: str) -> Arm:
        """The arm (joint group) named ``name``, or an error listing the robot's arms."""
        arms = self.require_world(who).robot.arms
        if name not in arms:
            raise BehaviourError(
                f"{who}: robot has no arm '{name}'; arms: {sorted(arms)}", node=who, arm=name
            )
        return arms[name]

    def gripper(self, name: str, who: str) -> Gripper:
        """The gripper named ``name``, or an error listing the robot's grippers."""
        grippers = self.require_world(who).robot.grippers
        if name not in grippers:
            raise BehaviourError(
                f"{who}: robot has no gripper '{name}'; grippers: {sorted(grippers)}", node=who
            )
        return grippers[name]

    def camera(self, name: str, who: str) -> Camera:
        """The camera named ``name``, or an error listing the robot's cameras."""
        cameras = self.require_world(who).robot.cameras
        if name not in cameras:
            raise BehaviourError(
                f"{who}: robot has no camera '{name}'; cameras: {sorted(cameras)}", node=who
            )
        return cameras[name]


def context_from_kwargs(kwargs: dict[str, Any], who: str) -> LeafContext:
    """Fetch the ``context`` keyword that the executive passes to ``setup``."""
    ctx = kwargs.get("context")
    if not isinstance(ctx, LeafContext):
        raise BehaviourError(
            f"{who}: setup() needs context=LeafContext(...) from the executive", node=who
        )
    return ctx
