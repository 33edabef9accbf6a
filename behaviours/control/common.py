"""Shared pieces of the moving leaves: parameter blocks, arm frames, DLS sessions, hand-over.

Not a leaf module (it registers nothing). The leaves that drive system A's task-space DLS open a
``dls`` session (:mod:`skills.control.kinds.dls`) through :class:`DlsLeaf`, send typed commands
and read the session's snapshots; they never hold the controller. A leaf that leaves its session
running for a later one writes the handle to its ``session_out`` key, the later leaf reads it
from ``session_in`` (both declared, so ``ambidex validate`` reports a read nothing writes).

Failure policy (docs/architecture.md): a wiring error (an arm without the frames a leaf needs)
raises at setup; a world or data condition (a pose key not set yet, a session that failed or was
replaced, a hand-over key nothing has written yet) is a FAILURE with a feedback message.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import BehaviourError
from ambidex.session import ControllerHandle, ControllerSpec, Freeze, ServoStatus
from behaviours.context import LeafContext
from behaviours.control.context_leaf import ContextLeaf, session_problem
from behaviours.key_reader import MISSING, KeyReader
from drivers.interfaces import Arm, World
from skills.control.dls import DlsParams
from skills.control.kinds.dls import DlsSessionParams
from skills.control.orientation import PoseDistance
from skills.control.potentials import KeepInViewParams, PotentialParams
from skills.control.squeeze import SqueezeParams
from skills.control.tracking import SmoothingLimits

DLS_KIND = "dls"

_ARRIVAL = "{}: {:.1f} mm, {:.2f} deg"
"""Feedback of :meth:`ArmLeaf.arrival`: the phrase, then the pose error (mm, deg)."""


class DlsLeafParams(BaseModel):
    """Parameters shared by the leaves that drive system A's task-space DLS (Kruse et al.)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arm: str = Field("both", min_length=1, description="joint group (both grippers: 'both')")
    dls: DlsParams = Field(default_factory=DlsParams, description="the DLS law (eq. 3)")
    potentials: PotentialParams = Field(
        default_factory=PotentialParams, description="joint-limit and wall potentials (eq. 4)"
    )
    timeout_s: float = Field(30.0, gt=0, description="fail when not done after this long [s]")

    def session_params(
        self,
        squeeze: SqueezeParams | None = None,
        keep_in_view: KeepInViewParams | None = None,
        smoothing: SmoothingLimits | None = None,
    ) -> DlsSessionParams:
        """The ``dls`` kind's parameters: this leaf's DLS and potentials plus the extras."""
        return DlsSessionParams(
            dls=self.dls,
            potentials=self.potentials,
            keep_in_view=keep_in_view,
            squeeze=squeeze,
            smoothing=smoothing or SmoothingLimits(),
        )


def pose_from_value(value: Any, who: str, key: str) -> np.ndarray:
    """A 4x4 pose from a blackboard value: an array, or a record with ``T_world_box`` or
    ``pose``. (A key not set yet is the caller's FAILURE: check ``exists`` first.)

    Raises:
        BehaviourError: the value holds no finite 4x4 pose (the key is wired to the wrong
            writer).
    """
    if value is not None and not isinstance(value, np.ndarray | list | tuple):
        value = getattr(value, "T_world_box", getattr(value, "pose", None))
    if value is None:
        raise BehaviourError(f"{who}: blackboard key '{key}' holds no pose", node=who, key=key)
    T = np.array(value, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise BehaviourError(
            f"{who}: blackboard key '{key}' is not a finite 4x4 pose (shape {T.shape})",
            node=who,
            key=key,
        )
    return T


class PoseKey:
    """A blackboard key holding a pose, read every tick, checked once per value written.

    :meth:`read` gives the pose of the key's value as :func:`pose_from_value` does, as a
    read-only array. A read-only array on the key (what the writers of poses write: the
    localiser, the operator leaf, ``offset_pose``) is checked and copied once: while the key
    holds the same object, each read returns the same pose. Any other value (a writable array
    or list, a record) is read and checked again on every read, since it may have changed in
    place.

    Args:
        client: the leaf's blackboard client (``key`` registered with it).
        key: the key.
        who: the leaf's name, for errors.
    """

    def __init__(self, client: py_trees.blackboard.Client, key: str, who: str) -> None:
        self.key = key
        self._reader = KeyReader(client, key)
        self._who = who
        self._value: Any = MISSING
        self._pose: np.ndarray | None = None

    def read(self) -> np.ndarray | None:
        """The pose (4x4, read-only), or None when the key is not set.

        Raises:
            BehaviourError: the value holds no finite 4x4 pose.
        """
        value = self._reader.value()
        if value is MISSING:
            return None
        if value is self._value:
            return self._pose
        T = pose_from_value(value, self._who, self.key)
        T.setflags(write=False)
        if isinstance(value, np.ndarray) and not value.flags.writeable:
            self._value, self._pose = value, T
        return T


def distance_m(p: np.ndarray, q: np.ndarray) -> float:
    """``|p - q|`` of two points (3,) [m], on floats: ``float(np.linalg.norm(p - q))`` to the
    bit (numpy adds a 3-vector's squares left to right too), without three array operations."""
    p0, p1, p2 = p.tolist()
    q0, q1, q2 = q.tolist()
    d0, d1, d2 = p0 - q0, p1 - q1, p2 - q2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


def frames_by_role(arm: Arm, role: str, who: str) -> tuple[str, ...]:
    """The arm's frames of one role: ``(role,)`` or ``(role_left, role_right)``.

    Raises:
        BehaviourError: the arm has no frame of that role (names its frames).
    """
    frames = arm.frames
    if f"{role}_left" in frames and f"{role}_right" in frames:
        return (frames[f"{role}_left"], frames[f"{role}_right"])
    if role in frames:
        return (frames[role],)
    raise BehaviourError(
        f"{who}: arm '{arm.name}' has no '{role}' frame; its frames are {dict(frames)}",
        node=who,
        arm=arm.name,
    )


def has_squeeze(status: ServoStatus) -> bool:
    """Whether a ``dls`` session's snapshot comes from a session with a squeeze."""
    return "squeeze_force_target_n" in status.detail


class ArmLeaf(ContextLeaf):
    """Base of the moving leaves: stores parameters; ``setup`` takes the world and the arm."""

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name, params)
        self._arm: Arm | None = None

    def take_drivers(self, ctx: LeafContext) -> None:
        """Take the arm named by ``params.arm``."""
        self._arm = ctx.arm(self.params.arm, self.name)

    @property
    def world(self) -> World:
        return self.ctx.require_world(self.name)

    @property
    def arm(self) -> Arm:
        if self._arm is None:
            raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
        return self._arm

    def arrival(
        self,
        arrived: bool,
        error: PoseDistance,
        timeout_s: float,
        *,
        at: str,
        timeout: str,
        moving: str,
    ) -> Status:
        """SUCCESS when ``arrived``, FAILURE once ``timeout_s`` has run out, else RUNNING; the
        feedback is the phrase for the outcome followed by the pose error (mm, deg)."""
        mm, deg = error.position_m * 1000, math.degrees(error.angle_rad)
        if arrived:
            self.feedback_later(_ARRIVAL, at, mm, deg)
            return Status.SUCCESS
        if self.elapsed_s() > timeout_s:
            self.feedback_later(_ARRIVAL, timeout, mm, deg)
            return Status.FAILURE
        self.feedback_later(_ARRIVAL, moving, mm, deg)
        return Status.RUNNING


class DlsLeaf(ArmLeaf):
    """Base of the leaves on a ``dls`` session: opening, hand-over keys, snapshot checks.

    ``params.session_in`` (when the model has it and it is set) names the blackboard key a
    running session is taken from; ``params.session_out`` the key this leaf's session is
    handed on under.
    """

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name, params)
        self._session: ControllerHandle | None = None
        self._bb = self.attach_blackboard_client(name=name)
        self._session_in: str = getattr(params, "session_in", "")
        self._session_out: str = getattr(params, "session_out", "")
        if self._session_in:
            self._bb.register_key(self._session_in, access=py_trees.common.Access.READ)
        if self._session_out:
            self._bb.register_key(self._session_out, access=py_trees.common.Access.WRITE)

    def handed_session(self) -> ControllerHandle | None:
        """The session on ``session_in``, or None (no key, nothing written yet)."""
        key = self._session_in
        if not key or not self._bb.exists(key):
            return None
        handle = self._bb.get(key)
        if handle is None:
            return None
        for attr in ("send", "status", "kind"):
            if not hasattr(handle, attr):
                raise BehaviourError(
                    f"{self.name}: '{key}' holds {type(handle).__name__}, not a session handle; "
                    "wire session_in to a key a session_out writes",
                    node=self.name,
                    key=key,
                )
        if handle.kind != DLS_KIND:
            raise BehaviourError(
                f"{self.name}: '{key}' holds a '{handle.kind}' session; this leaf continues "
                f"'{DLS_KIND}' sessions",
                node=self.name,
                key=key,
            )
        return handle  # type: ignore[no-any-return]

    def live_handed_session(self) -> tuple[ControllerHandle | None, str]:
        """The session on ``session_in`` when it still drives the arm, else None and why."""
        handle = self.handed_session()
        if handle is None:
            return None, f"no session on '{self._session_in}' (nothing handed one over yet)"
        problem = session_problem(handle.status())
        if problem is not None:
            return None, problem
        return handle, ""

    def handed_squeeze(self) -> tuple[ControllerHandle | None, str]:
        """The live session on ``session_in`` when it squeezes, else None and why."""
        handle, why = self.live_handed_session()
        if handle is not None and not has_squeeze(handle.status()):
            return None, f"the {handle.kind} session on '{self._session_in}' has no squeeze"
        return handle, why

    def open_dls(self, params: DlsSessionParams) -> ControllerHandle | None:
        """Open this leaf's ``dls`` session and hand it on under ``session_out``; None (the
        reason in ``feedback_message``) when the arm refuses it."""
        handle = self.open_session(self.arm, ControllerSpec(DLS_KIND, params))
        if handle is not None:
            self.adopt(handle)
        return handle

    def adopt(self, handle: ControllerHandle) -> None:
        """Make ``handle`` this leaf's session (and hand it on under ``session_out``)."""
        self._session = handle
        if self._session_out:
            self._bb.set(self._session_out, handle)

    def stepped_status(self) -> tuple[ServoStatus | None, Status | None]:
        """This leaf's session snapshot, or the status to return now: FAILURE (feedback set)
        when the session stopped, RUNNING before its first servo step of this activation."""
        if self._session is None:
            return None, Status.FAILURE
        st = self._session.status()
        problem = session_problem(st)
        if problem is not None:
            self.feedback_message = problem
            return None, Status.FAILURE
        if not st.stamp_s > self._start_s:
            return st, Status.RUNNING
        return st, None

    def freeze(self) -> None:
        """Freeze this leaf's session (set points stay, squeeze and smoother stop) if it runs."""
        if self._session is not None and session_problem(self._session.status()) is None:
            self.send(self._session, Freeze())
