"""``servo_to_target`` leaf: visual servoing of both grippers to a box's grasp faces (Kruse et al.).

Reads the box pose the perception leaf writes (default ``/box/pose``: a 4x4 pose or a record with
``T_world_box``) on every tick and retargets its ``dls`` session to pre-grasp poses
``standoff_m`` outside the two grasp faces, palms facing the box, finger lines kept. Potentials:
joint limits, the configured walls, and keep-the-box-in-view for each wrist camera (the box's
position is the session's view target). The session opens on the first measured targets and is
handed on under ``session_out`` when set (a later squeeze starts where it stopped).

The width between the grasp faces comes from the measured palm targets ``localise_box_tags``
writes (``/box/grasp_poses``) by default; the nominal ``box_extents_m`` are used only when told to
(``grasp_poses_key: ''``). A nominal width on a box wider than nominal puts the palms inside it
and the squeeze crushes it, so the leaf never retargets on grasp poses whose width was not
measured (``/box/unseen_grasp_faces`` non-empty): it keeps its last measured targets (opens no
session before the first) and fails, naming the unseen face, when no width was measured for
``unmeasured_grace_s``.

The faces' target origins depend on the box estimate and the measured width only, so they are
computed once per estimate written (:class:`~behaviours.control.common.PoseKey`: the same
read-only array on the key is the same estimate); the targets, which keep each gripper's finger
line, follow the grippers every tick.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status
from pydantic import Field, model_validator

from ambidex.errors import BehaviourError
from ambidex.session import SetTargets, SetViewTarget
from behaviours.control.common import (
    DlsLeaf,
    DlsLeafParams,
    PoseKey,
    frames_by_role,
    pose_from_value,
)
from behaviours.key_reader import MISSING, KeyReader
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.control.grasp_targets import (
    FaceFrame,
    face_frames,
    measured_extents,
    targets_at_faces,
)
from skills.control.orientation import PoseDistance
from skills.control.potentials import KeepInViewParams


class ServoToTargetParams(DlsLeafParams):
    """Parameters of ``servo_to_target``."""

    box_pose_key: str = bb_read("/box/pose", "box pose in the world (4x4 or estimate) [m]")
    box_extents_m: tuple[float, float, float] = Field(
        (0.20, 0.30, 0.20), description="box size along its x, y, z axes [m]"
    )
    faces: tuple[str, str] = Field(("+y", "-y"), description="grasp faces by outward normal")
    grasp_poses_key: str = bb_read(
        "/box/grasp_poses",
        "palm targets on the measured grasp faces, {arm: 4x4} as localise_box_tags writes them "
        "(with its palm_standoff_m 0) [m]; the box extent between the two faces is measured from "
        "them (the leaf waits for them up to timeout_s); '' = use the nominal box_extents_m "
        "(only for a box of known size)",
    )
    unseen_faces_key: str = bb_read(
        "/box/unseen_grasp_faces",
        "grasp faces the localiser did not see (tuple of face names, as localise_box_tags "
        "writes it); while non-empty the width is unmeasured and the leaf does not retarget; "
        "'' or an absent key = all seen [-]",
    )
    unmeasured_grace_s: float = Field(
        0.5,
        ge=0,
        le=60,
        description="fail when the grasp width has been unmeasured (a grasp face unseen) for "
        "this long [s]",
    )
    standoff_m: float = Field(
        0.003,
        ge=0,
        le=0.5,
        description="pre-grasp distance of the palms outside the faces [m]; the squeeze closes "
        "it at K_f f_d (0.3 mm/s by default), so keep it to a few millimetres",
    )
    position_tolerance_m: float = Field(0.0005, gt=0, description="success radius [m]")
    orientation_tolerance_rad: float = Field(0.02, gt=0, description="success angle [rad]")
    keep_in_view: KeepInViewParams | None = Field(
        default_factory=KeepInViewParams,
        description="penalise wrist cameras that lose the box (null: off)",
    )
    session_out: str = bb_write(
        "", "hand the session on under this key when it opens (a squeeze continues it) [-]"
    )

    @model_validator(mode="before")
    @classmethod
    def _nominal_reads_no_unseen_faces(cls, data: Any) -> Any:
        """With nominal extents (grasp_poses_key '') the unseen faces are not read either, so
        the tree's blackboard check does not ask for a writer of them."""
        if isinstance(data, dict) and data.get("grasp_poses_key") == "":
            data = {"unseen_faces_key": "", **data}
        return data


@register_leaf("servo_to_target", ServoToTargetParams, category="control")
class ServoToTarget(DlsLeaf):
    """Servo both grippers to pre-grasp poses at the box's grasp faces, retargeting every tick."""

    params: ServoToTargetParams

    def __init__(self, name: str, params: ServoToTargetParams) -> None:
        super().__init__(name, params)
        self._unmeasured_since: float | None = None
        self._bb.register_key(params.box_pose_key, access=py_trees.common.Access.READ)
        for key in (params.grasp_poses_key, params.unseen_faces_key):
            if key and params.grasp_poses_key:
                self._bb.register_key(key, access=py_trees.common.Access.READ)
        self._box_key = PoseKey(self._bb, params.box_pose_key, name)
        self._palms_key = (
            KeyReader(self._bb, params.grasp_poses_key) if params.grasp_poses_key else None
        )
        self._unseen_key = (
            KeyReader(self._bb, params.unseen_faces_key)
            if params.grasp_poses_key and params.unseen_faces_key
            else None
        )
        self._unseen_value: Any = MISSING
        self._unseen_faces: tuple[str, ...] = ()
        self._frames_of: tuple[Any, ...] = ()
        """What ``_frames`` were computed from: the box pose and the palm targets (objects)."""
        self._frames: tuple[FaceFrame, ...] = ()
        self._view_sent: tuple[Any, ...] = ()
        """The session and the box pose of the last view target sent."""

    def _box(self) -> np.ndarray | None:
        return self._box_key.read()

    def _unseen(self) -> tuple[str, ...]:
        """Grasp faces the localiser reports unseen (nothing when nominal extents are used)."""
        if self._unseen_key is None:
            return ()
        value = self._unseen_key.value()
        if value is MISSING:
            return ()
        if value is not self._unseen_value:
            faces = tuple(str(f) for f in value)
            if not isinstance(value, tuple):  # a list may change in place: read it each time
                return faces
            self._unseen_value, self._unseen_faces = value, faces
        return self._unseen_faces

    def _source(self) -> str:
        """Which extents the targets come from, for the feedback message."""
        key = self.params.grasp_poses_key
        return f"measured grasp poses '{key}'" if key else "nominal box_extents_m"

    def _face_frames(self, T_box: np.ndarray) -> tuple[FaceFrame, ...] | None:
        """The grasp faces' target origins and normals, from the box extents with the one
        between the grasp faces measured from the palm targets; None while they are not on
        the blackboard (nominal extents when no key is set). Computed again only when the box
        pose or the palm targets are other objects than last time (read-only ones: a writable
        palm target is read every time)."""
        p = self.params
        if self._palms_key is None:
            source: tuple[Any, ...] = (T_box,)
            if _same(source, self._frames_of):
                return self._frames
            extents = np.array(p.box_extents_m, dtype=float)
        else:
            key = self._palms_key.key
            palms = self._palms_key.value()
            if palms is MISSING:
                return None
            if not isinstance(palms, dict) or len(palms) != 2:
                raise BehaviourError(
                    f"{self.name}: '{key}' holds no two palm targets: {palms!r}",
                    node=self.name,
                    key=key,
                )
            source = (T_box, palms, *palms.values())
            if _same(source, self._frames_of):
                return self._frames
            a, b = (pose_from_value(T, self.name, key) for T in palms.values())
            extents = measured_extents(
                T_box, np.array(p.box_extents_m, dtype=float), p.faces, a[:3, 3], b[:3, 3]
            )
        frames = face_frames(T_box, extents, p.faces, p.standoff_m)
        if all(_read_only(v) for v in source[2:]):  # palm targets that cannot change in place
            self._frames_of, self._frames = source, frames
        return frames

    def _retarget(self, T_box: np.ndarray) -> bool:
        """Aim at the faces of the box (opening the session on the first measured targets);
        False (nothing changed) without a measured width or when the arm refused a session."""
        p = self.params
        frames = self._face_frames(T_box)
        if frames is None or self._unseen():
            return False
        poses = [self.arm.frame_pose(f) for f in self._grippers]
        targets = targets_at_faces(frames, poses)
        handle = self._session
        if handle is None:
            params = p.session_params(keep_in_view=p.keep_in_view if self._views else None)
            handle = self.open_dls(params)
            if handle is None:
                self._refused = True
                return False
        if not self.send(handle, SetTargets(tuple(targets))):
            self._refused = True
            return False
        if self._views and not _same(self._view_sent, (handle, T_box)):
            # the same box pose is the same view target: sent once per estimate
            if not self.send(handle, SetViewTarget(T_box[:3, 3].copy())):
                self._refused = True
                return False
            self._view_sent = (handle, T_box)
        return True

    def _unmeasured(self) -> Status:
        """RUNNING on the last measured targets, FAILURE after unmeasured_grace_s (or timeout)."""
        p = self.params
        now = self.ctx.events.now_s()
        if self._unmeasured_since is None:
            self._unmeasured_since = now
        unseen = self._unseen()
        if unseen:
            why = (
                f"grasp face(s) {list(unseen)} unseen by the cameras: the box width between "
                f"the grasp faces is not measured"
            )
            limit_s = p.unmeasured_grace_s
        else:
            why = f"no grasp poses on '{p.grasp_poses_key}'"
            limit_s = p.timeout_s
        if now - self._unmeasured_since > limit_s or self.elapsed_s() > p.timeout_s:
            self.feedback_message = f"{why} for {limit_s:.1f} s: refusing to close in"
            return Status.FAILURE
        self.feedback_message = f"{why}: not retargeting"
        return Status.RUNNING

    def initialise(self) -> None:
        """Aim at the current box estimate (the session opens on the first measured targets)."""
        p = self.params
        self._grippers = frames_by_role(self.arm, "gripper", self.name)
        self._views: tuple[str, ...] = ()
        if p.keep_in_view is not None and p.keep_in_view.gamma > 0:
            self._views = frames_by_role(self.arm, "camera", self.name)
        self._session = None
        self._refused = False
        self._unmeasured_since = None
        self._view_sent = ()
        source = self._source()
        self._phrases = (
            f"at pre-grasp (from {source})",
            f"timeout after {p.timeout_s:.1f} s (from {source})",
            f"servoing on {source}",
        )
        self.start_clock()
        T_box = self._box()
        if T_box is not None:
            self._retarget(T_box)

    def update(self) -> Status:
        """Retarget to the latest estimate; succeed within tolerance, fail on timeout."""
        p = self.params
        if self._refused:
            return Status.FAILURE  # the arm or the session refused; the feedback says why
        T_box = self._box()
        if T_box is None:
            if self.elapsed_s() > p.timeout_s:
                self.feedback_message = f"no box pose on '{p.box_pose_key}' after {p.timeout_s} s"
                return Status.FAILURE
            self.feedback_message = f"waiting for a box pose on '{p.box_pose_key}'"
            return Status.RUNNING
        opened_before = self._session is not None
        if not self._retarget(T_box):
            return Status.FAILURE if self._refused else self._unmeasured()
        self._unmeasured_since = None
        if not opened_before:
            return Status.RUNNING
        st, early = self.stepped_status()
        if st is None or early is not None or not st.position_error_m:
            return early or Status.RUNNING
        e = PoseDistance(max(st.position_error_m), max(st.orientation_error_rad))
        arrived = (
            e.position_m <= p.position_tolerance_m and e.angle_rad <= p.orientation_tolerance_rad
        )
        at, timeout, moving = self._phrases
        return self.arrival(arrived, e, p.timeout_s, at=at, timeout=timeout, moving=moving)

    def halt(self, new_status: Status) -> None:
        """Stop where the set point is (the session stays, holding its targets)."""
        self.freeze()


def _same(a: tuple[Any, ...], b: tuple[Any, ...]) -> bool:
    """Whether two tuples hold the same objects."""
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))


def _read_only(value: Any) -> bool:
    """Whether ``value`` is an array that cannot change in place."""
    return isinstance(value, np.ndarray) and not value.flags.writeable
