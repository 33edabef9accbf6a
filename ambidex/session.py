"""Controller sessions: the messages that cross the arm boundary (see docs/architecture.md).

A leaf never holds a controller object. It opens a *session* on an arm with a
:class:`ControllerSpec` (a registered controller kind plus that skill's own pydantic parameter
model), sends typed :data:`SessionCommand` messages through the returned handle and reads typed
:class:`ServoStatus` snapshots back. Guards attach :data:`MonitorSpec` records, which the servo
manager evaluates at servo rate and latches. The same messages are passed by call in-process and
serialised by remote drivers (``drivers/zenoh/wire.py``: ``plain`` / ``record_from_plain``, floats
kept exactly); ``to_message`` below gives strict JSON (non-finite as null) for records and logs.
Both are walks of ``ambidex.plain``.

Frames and units: every pose is a 4x4 homogeneous matrix ``T_world_<frame>`` [m]; forces [N];
times are seconds on the run's clock (simulated or wall).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Literal, Protocol

import numpy as np
from pydantic import BaseModel

from ambidex.frozen import fast_init
from ambidex.plain import plain_encoder

DEFAULT_DEADMAN_S = 0.1
"""The servo watchdog's default ``deadman_s`` [s]: without a keep-alive from the executive for
this long every session freezes (arms hold, squeezes kept)."""


class Lifecycle(StrEnum):
    """Lifecycle state of a servo manager and its hardware (ros2_control's, simplified).

    ``inactive``: configured, nothing is commanded (brakes / drive holds). ``active``: sessions
    run once per servo period. ``held``: the watchdog fired (no keep-alive for ``deadman_s``):
    every session is frozen where it is until the executive sends keep-alives again.
    ``fault``: the hardware reported a fault; every group holds; ``reset_fault`` returns to
    inactive. ``estop``: emergency stop; only ``reset_fault`` leaves it.
    """

    INACTIVE = "inactive"
    ACTIVE = "active"
    HELD = "held"
    FAULT = "fault"
    ESTOP = "estop"


class SessionState(StrEnum):
    """State of one controller session.

    ``open``: accepted, no servo step yet. ``running``: stepped at least once and still drives its
    joints. ``frozen``: stopped where its set points are (Freeze, watchdog). ``replaced``: another
    session took some of its joints. ``failed``: the controller raised or returned a non-finite
    command; its joints hold and ``ServoStatus.error`` names the controller. ``closed``: closed
    by its owner.
    """

    OPEN = "open"
    RUNNING = "running"
    FROZEN = "frozen"
    REPLACED = "replaced"
    FAILED = "failed"
    CLOSED = "closed"


@dataclass(frozen=True)
class ControllerSpec:
    """What to run on an arm: a registered controller kind and its parameters.

    Attributes:
        kind: registered controller kind (``hold``, ``dls``, ``hybrid``, ``joint_trajectory``...).
        params: the skill's own pydantic parameter model for that kind (validated again on the
            driver side when it crosses a process boundary).
        monitors: monitors declared with the session, evaluated while it drives its joints.
    """

    kind: str
    params: BaseModel | None = None
    monitors: tuple[MonitorSpec, ...] = ()


@dataclass(frozen=True)
class SetTargets:
    """Retarget the task frames (DLS: every gripper; hybrid: the point of interest).

    Attributes:
        poses: one ``T_world_frame`` (4x4) per task frame, in the session's frame order.
        velocities_m_s: linear velocity (3,) per target, world axes [m/s], for moving targets;
            None: at rest.
    """

    poses: tuple[np.ndarray, ...]
    velocities_m_s: tuple[np.ndarray, ...] | None = None


@dataclass(frozen=True)
class SetGoals:
    """Move the targets to new goals through the session's jerk-limited smoother (servo rate).

    In the held-object mode of a DLS session, the one goal is the object's pose.

    Attributes:
        poses: one goal pose (4x4) per smoothed target.
        linear: the smoother's (velocity [m/s], acceleration [m/s^2], jerk [m/s^3]) limits for
            this motion; None: the session's own.
        angular: (velocity [rad/s], acceleration [rad/s^2], jerk [rad/s^3]); None: the
            session's own.
        velocities_m_s: each goal's linear velocity [m/s], shape (3,) in world axes, for a
            moving goal (an operator's hand): the smoother aims its stopping distance ahead so
            it does not trail the goal (``skills.control.tracking.braking_lead_m``). None:
            goals at rest.
    """

    poses: tuple[np.ndarray, ...]
    linear: tuple[float, float, float] | None = None
    angular: tuple[float, float, float] | None = None
    velocities_m_s: tuple[np.ndarray, ...] | None = None


@dataclass(frozen=True)
class FollowPlan:
    """Targets from a time-parameterised plan, sampled; started on the next servo step.

    The driver interpolates between samples (position linearly, rotation by slerp) and holds
    the last sample after the end; ``ServoStatus.finished`` turns true there.

    Attributes:
        stamps_s: sample times from the plan's start [s], shape (m,), increasing, first 0.
        poses: sampled poses, shape (m, k, 4, 4) for k task frames.
        velocities_m_s: sampled linear velocities, shape (m, k, 3) [m/s], or None.
    """

    stamps_s: np.ndarray
    poses: np.ndarray
    velocities_m_s: np.ndarray | None = None


@dataclass(frozen=True)
class SetJointGoal:
    """Move the joints to a configuration along a jerk-limited trajectory.

    Attributes:
        q: goal joint positions [rad], in the arm's joint order.
    """

    q: np.ndarray


@dataclass(frozen=True)
class SetForce:
    """Retarget the regulated force (DLS squeeze, hybrid force along the tip z axis).

    Attributes:
        force_n: desired force [N] (>= 0).
        enabled: False switches the force loop off (hybrid) or pauses the squeeze (DLS).
    """

    force_n: float
    enabled: bool = True


@dataclass(frozen=True)
class SetContact:
    """Pin the contact point the hybrid force fade measures from (None: the target's position).

    Attributes:
        point_m: contact point, world frame [m], shape (3,), or None.
    """

    point_m: np.ndarray | None


@dataclass(frozen=True)
class Freeze:
    """Safe state without removing the session: stop where the set points are now, freeze any
    squeeze (zero increment) and any smoother or plan, so a held object stays held."""


@dataclass(frozen=True)
class Resume:
    """Resume a frozen squeeze (the targets stay where Freeze put them)."""


@dataclass(frozen=True)
class HoldObject:
    """Switch a two-frame DLS session to the held-object task (Kruse et al., eq. 7).

    Attributes:
        T_world_object: the object's pose now (from perception) [m]; the grasp is fixed
            relative to the current set points.
    """

    T_world_object: np.ndarray


@dataclass(frozen=True)
class SetObjectTarget:
    """Retarget the held object's pose directly (needs HoldObject first).

    Attributes:
        T_world_object: desired object pose (4x4) [m].
    """

    T_world_object: np.ndarray


@dataclass(frozen=True)
class ReleaseObject:
    """Leave the held-object task; the frame targets stay where they are."""


@dataclass(frozen=True)
class SetGains:
    """Retarget the DLS gains while running.

    Attributes:
        position_gain_per_s: K of the position rows [1/s] (> 0).
        orientation_gain_per_s: K of the quaternion-vector rows [1/s] (> 0).
    """

    position_gain_per_s: float
    orientation_gain_per_s: float


@dataclass(frozen=True)
class SetViewTarget:
    """Retarget the point a session's keep-in-view potentials keep in the wrist cameras' view.

    Attributes:
        point_m: the point, world frame [m], shape (3,).
    """

    point_m: np.ndarray


SessionCommand = (
    SetTargets
    | SetGoals
    | FollowPlan
    | SetJointGoal
    | SetForce
    | SetContact
    | Freeze
    | Resume
    | HoldObject
    | SetObjectTarget
    | ReleaseObject
    | SetGains
    | SetViewTarget
)
"""Every command a session accepts (a kind rejects the ones it does not implement)."""


OnUnobservable = Literal["fail", "ignore"]
"""What a monitor does when its signal cannot be observed: trip ("fail", the default) or skip."""


@dataclass(frozen=True)
class SlipMonitor:
    """Trips when the grip force falls below ``min_force_n`` once it has reached it (or the
    reading is lost after that).

    Attributes:
        min_force_n: slip threshold [N] (> 0).
        on_unobservable: see :data:`OnUnobservable`.
    """

    min_force_n: float
    on_unobservable: OnUnobservable = "fail"
    kind: Literal["slip"] = "slip"


@dataclass(frozen=True)
class CrushMonitor:
    """Trips when a contact or grip force exceeds ``max_force_n``.

    Attributes:
        max_force_n: crush threshold [N] (> 0).
        on_unobservable: see :data:`OnUnobservable`.
    """

    max_force_n: float
    on_unobservable: OnUnobservable = "fail"
    kind: Literal["crush"] = "crush"


@dataclass(frozen=True)
class JointLimitMonitor:
    """Trips when a measured joint comes within ``margin_rad`` of a limit, or a task frame
    leaves the axis-aligned workspace box (when given).

    Attributes:
        margin_rad: distance from the limit [rad] (>= 0).
        workspace_lower_m: lower corner (3,) of the workspace box, world [m], or None.
        workspace_upper_m: upper corner (3,) [m], or None.
        on_unobservable: see :data:`OnUnobservable` (joints are always observable; the
            workspace needs a session that reports task-frame poses).
    """

    margin_rad: float = 0.02
    workspace_lower_m: tuple[float, float, float] | None = None
    workspace_upper_m: tuple[float, float, float] | None = None
    on_unobservable: OnUnobservable = "fail"
    kind: Literal["joint_limit"] = "joint_limit"


@dataclass(frozen=True)
class ContactLostMonitor:
    """Trips when the contact force of any of the arm's contacts falls below ``min_force_n``
    once it has reached it.

    Attributes:
        min_force_n: threshold [N] (> 0).
        on_unobservable: see :data:`OnUnobservable`.
    """

    min_force_n: float
    on_unobservable: OnUnobservable = "fail"
    kind: Literal["contact_lost"] = "contact_lost"


MonitorSpec = SlipMonitor | CrushMonitor | JointLimitMonitor | ContactLostMonitor
"""Every monitor kind the servo manager evaluates."""


@dataclass(frozen=True)
class Trip:
    """The first servo step on which a monitor's condition held (latched until detached).

    Attributes:
        monitor: the monitor kind (``slip``, ``crush``, ``joint_limit``, ``workspace``,
            ``contact_lost``) or ``unobservable`` when its signal could not be seen.
        stamp_s: servo time of the step [s].
        value: the offending value [N, rad or m]; NaN when unobservable.
        threshold: the threshold it crossed [same unit].
        message: a sentence naming value, threshold and what they belong to (for an
            unobservable signal: what could not be seen and why).
    """

    monitor: str
    stamp_s: float
    value: float
    threshold: float
    message: str


@dataclass(frozen=True)
class MonitorReport:
    """What a guard reads of its monitor.

    Attributes:
        monitor_id: the id ``attach_monitor`` returned.
        stamp_s: servo time of the latest evaluation [s]; NaN before the first.
        trip: the latched trip, or None while clear.
    """

    monitor_id: str
    stamp_s: float
    trip: Trip | None


@fast_init  # built once per session and servo step while monitors read it
@dataclass(frozen=True)
class ServoStatus:
    """A consistent snapshot of one session after one servo step.

    Every field comes from the same step (built once at the end of the step, never updated
    field by field). Poses and arrays are read-only.

    Attributes:
        session: session id.
        kind: controller kind.
        arm: the arm (joint group) it was opened on.
        stamp_s: servo time of the step [s]; NaN before the first step.
        state: the session's state.
        lifecycle: the manager's lifecycle state at that step.
        position_error_m: position error per task frame [m] (unsaturated).
        orientation_error_rad: orientation error angle per task frame [rad].
        joint_error_rad: max |q_goal - q| of a joint-space session [rad], NaN otherwise.
        forces_n: contact force per contact (F/T sensor name, or arm name for observer-based
            estimates) [N]; None where the reading is unobservable (sensor dropped out).
        squeeze_force_n: the grip force holding the object [N] (DLS: projected squeeze force;
            hybrid: contact force along the tip axis), None when not observable.
        squeeze_offset_m: inward set-point travel of a DLS squeeze [m].
        frame_poses: task frames' (points of interest) poses at the step, world [m].
        setpoints: poses the set points are driven to (targets shifted by the squeeze) [m].
        held_object_pose: the session's estimate of the held object's pose, implied by the set
            points [m] (never simulator ground truth), or None.
        object_target: the held object's desired pose [m], or None.
        finished: a plan, smoother or joint trajectory has reached its end.
        missing_sensors: F/T sensors absent from the step's measurement.
        detail: kind-specific scalars (e.g. ``rho_imp``, ``rho_frc``, ``force_command_n``).
        error: why the session stopped (names the controller and what it did), or None.
        trips: latched trips of the monitors declared with the session (``ControllerSpec``).
    """

    session: str
    kind: str
    arm: str
    stamp_s: float = math.nan
    state: SessionState = SessionState.OPEN
    lifecycle: Lifecycle = Lifecycle.ACTIVE
    position_error_m: tuple[float, ...] = ()
    orientation_error_rad: tuple[float, ...] = ()
    joint_error_rad: float = math.nan
    forces_n: Mapping[str, float | None] = field(default_factory=dict)
    squeeze_force_n: float | None = None
    squeeze_offset_m: float = 0.0
    frame_poses: tuple[np.ndarray, ...] = ()
    setpoints: tuple[np.ndarray, ...] = ()
    held_object_pose: np.ndarray | None = None
    object_target: np.ndarray | None = None
    finished: bool = False
    missing_sensors: tuple[str, ...] = ()
    detail: Mapping[str, float] = field(default_factory=dict)
    error: str | None = None
    trips: tuple[Trip, ...] = ()

    @property
    def stepped(self) -> bool:
        """Whether the snapshot comes from a servo step (not the empty one before the first)."""
        return not math.isnan(self.stamp_s)


class ControllerHandle(Protocol):
    """The executive's side of one session (in-process, or a proxy of a remote one)."""

    @property
    def session_id(self) -> str:
        """Unique id of the session on its manager."""

    @property
    def kind(self) -> str:
        """The controller kind."""

    @property
    def arm(self) -> str:
        """The arm (joint group) the session drives."""

    def send(self, command: SessionCommand) -> None:
        """Send one command; it takes effect from the next servo step.

        Raises:
            SessionError: the session is not running (replaced, failed, closed), the kind does
                not take this command, or the command is malformed; the message says which.
        """

    def status(self) -> ServoStatus:
        """The latest snapshot (a consistent record of one servo step)."""

    def close(self) -> None:
        """Stop the session; its joints hold where they are (idempotent)."""


class MonitorHandle(Protocol):
    """A guard's side of one attached monitor."""

    @property
    def monitor_id(self) -> str: ...

    def report(self) -> MonitorReport:
        """The latest evaluation (with the latched trip, if any)."""

    def reset(self) -> None:
        """Clear the latched trip."""

    def detach(self) -> None:
        """Stop evaluating the monitor (idempotent)."""


_STRICT = plain_encoder(strict=True)


def to_message(record: Any) -> dict[str, Any]:
    """A strict-JSON dict of a command, monitor spec, status or controller spec.

    Arrays become nested lists, enums their values, pydantic models their JSON-mode fields;
    the record's class name goes in ``"type"``; every field is written. Non-finite floats
    become None: recordings, logs and the live viewer's browser read strict JSON.

    This and ``drivers.zenoh.wire.plain`` are one walk (``ambidex.plain.plain_encoder``); the
    wire's differs on purpose: it keeps floats exactly (NaN before a status's first step must
    survive the trip), leaves fields at a None or empty default out and sends large float
    arrays as base64 bytes.

    Raises:
        TypeError: ``record`` is not a record (a dataclass instance).
    """
    if not dataclasses.is_dataclass(record) or isinstance(record, type):
        raise TypeError(f"to_message takes a record (a dataclass), got {type(record).__name__}")
    message: dict[str, Any] = _STRICT(record)
    return message


COMMAND_TYPES: Mapping[str, type] = {
    cls.__name__: cls
    for cls in (
        SetTargets,
        SetGoals,
        FollowPlan,
        SetJointGoal,
        SetForce,
        SetContact,
        Freeze,
        Resume,
        HoldObject,
        SetObjectTarget,
        ReleaseObject,
        SetGains,
        SetViewTarget,
    )
}
MONITOR_TYPES: Mapping[str, type] = {
    cls.__name__: cls for cls in (SlipMonitor, CrushMonitor, JointLimitMonitor, ContactLostMonitor)
}
