"""Desired box pose from the operator's two hands (Kruse et al., system A teleoperation).

Position: the midpoint of the hands. Orientation: the grasped faces are orthogonal to the
hand-to-hand ray, so the box's y axis lies along the ray (from the right hand to the left hand);
rotation about the ray is not observable from two points and is held (z is the held "up"
reference projected orthogonal to the ray), which leaves 5 DoF. The operator-frame pose is
mapped into the robot's world frame by ``p_world = offset + scale * R p_operator``, clamped to a
workspace box and rate-limited; when the hands are not tracked the last command is held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ambidex.errors import SkillError
from skills.control.orientation import quaternion_wxyz, rodrigues_rows
from skills.operator.vec3 import Vec3, cross3, dot3, norm, norm3, scaled3, sub3

_X_F, _Y_F = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
"""The operator frame's x and y axes: the roll references after up and the last z."""


def _vec3(value: object, name: str) -> np.ndarray:
    v = np.array(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise SkillError(f"{name} must be 3 finite numbers, got {value!r}")
    v.setflags(write=False)
    return v


@dataclass(frozen=True)
class BoxPoseParams:
    """Mapping, limits and tracking rules of the box-pose command.

    Attributes:
        scale: operator metres -> robot metres (1.0: the box moves as far as the hands).
        R_world_operator: rotation of the operator (tracker) frame in the robot's world frame.
        offset_m: world position of the operator frame's origin after scaling [m].
        up_operator: the reference "up" in the operator frame that holds the roll about the ray.
        workspace_min_m: lower corner of the allowed box positions in the world [m].
        workspace_max_m: upper corner [m].
        max_speed_m_s: largest commanded box speed [m/s]. 0.25 m/s: a careful two-arm carry.
        max_angular_speed_rad_s: largest commanded box angular speed [rad/s]. 0.5 rad/s.
        max_step_dt_s: longest interval the rate limit credits between two fresh frames [s];
            after a tracking gap the command still moves at most this much time's worth. 0.1 s.
        min_hand_confidence: hands tracked below this confidence are "lost" [0-1]. 0.5.
        min_hand_distance_m: hands closer than this give no usable ray and hold [m]. 0.05 m.
        max_ray_up_cos: |cos| of the ray-to-up angle above which the roll reference is
            ill-conditioned and the previous box z axis is used instead (the operator frame's
            x, then y axis on a first frame with a vertical ray). 0.98 (about 11 deg).
    """

    scale: float = 1.0
    R_world_operator: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    up_operator: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    workspace_min_m: np.ndarray = field(default_factory=lambda: np.array([-1.0, -1.0, 0.0]))
    workspace_max_m: np.ndarray = field(default_factory=lambda: np.array([1.0, 1.0, 2.0]))
    max_speed_m_s: float = 0.25
    max_angular_speed_rad_s: float = 0.5
    max_step_dt_s: float = 0.1
    min_hand_confidence: float = 0.5
    min_hand_distance_m: float = 0.05
    max_ray_up_cos: float = 0.98

    def __post_init__(self) -> None:
        R = np.array(self.R_world_operator, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
            raise SkillError(f"R_world_operator must be a 3x3 rotation, got {R.tolist()}")
        if np.linalg.det(R) < 0:
            raise SkillError("R_world_operator must be a proper rotation (det +1)")
        R.setflags(write=False)
        object.__setattr__(self, "R_world_operator", R)
        for name in ("offset_m", "up_operator", "workspace_min_m", "workspace_max_m"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        if np.linalg.norm(self.up_operator) < 1e-9:
            raise SkillError("up_operator must not be zero")
        if np.any(self.workspace_min_m > self.workspace_max_m):
            raise SkillError(
                f"workspace_min_m {self.workspace_min_m.tolist()} exceeds "
                f"workspace_max_m {self.workspace_max_m.tolist()}"
            )
        for name in ("scale", "max_speed_m_s", "max_angular_speed_rad_s", "max_step_dt_s"):
            if not getattr(self, name) > 0:
                raise SkillError(f"{name} must be > 0, got {getattr(self, name)}")


def compute_box_pose_operator(
    left_hand_m: np.ndarray, right_hand_m: np.ndarray, z_reference: np.ndarray
) -> np.ndarray:
    """Box pose in the operator frame from the two hands (4x4) [m].

    Args:
        left_hand_m: left hand position (3,) [m].
        right_hand_m: right hand position (3,) [m].
        z_reference: the direction the box z axis should be closest to (holds the roll).

    Raises:
        SkillError: coincident hands, or a reference parallel to the ray.
    """
    # on floats (``skills.operator.vec3``): the operations numpy did on the 3-vectors, per frame
    left = np.asarray(left_hand_m, float).tolist()
    right = np.asarray(right_hand_m, float).tolist()
    ray = sub3(left, right)
    n = norm3(ray)
    if n < 1e-9:
        raise SkillError("hands coincide: the hand-to-hand ray is undefined")
    x, y, z, mid = _box_axes(left, right, scaled3(ray, n), np.asarray(z_reference, float).tolist())
    return np.array(
        (
            (x[0], y[0], z[0], mid[0]),
            (x[1], y[1], z[1], mid[1]),
            (x[2], y[2], z[2], mid[2]),
            (0.0, 0.0, 0.0, 1.0),
        )
    )


def _box_axes(left: Vec3, right: Vec3, y: Vec3, zr: Vec3) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """Axes x, y, z and the origin of the box in the operator frame [m], on floats.

    Args:
        left: left hand position [m].
        right: right hand position [m].
        y: the unit hand-to-hand ray (right to left).
        zr: the roll reference.

    Raises:
        SkillError: a reference parallel to the ray.
    """
    s = dot3(zr, y)
    z = (zr[0] - s * y[0], zr[1] - s * y[1], zr[2] - s * y[2])
    nz = norm3(z)
    if nz < 1e-9:
        raise SkillError("the roll reference is parallel to the hand-to-hand ray")
    z = scaled3(z, nz)
    mid = (0.5 * (left[0] + right[0]), 0.5 * (left[1] + right[1]), 0.5 * (left[2] + right[2]))
    return cross3(y, z), y, z, mid


@dataclass(frozen=True)
class BoxPoseCommand:
    """One output of the commander.

    Attributes:
        stamp_s: time of the frame it came from [s] (of the last fresh frame when held).
        T_world_box: desired box pose in the world (4x4) [m], read-only.
        fresh: False when tracking was lost and the last command is held.
        clamped: the target was outside the workspace and was clamped.
        rate_limited: the step was shortened by the speed limits.
    """

    stamp_s: float
    T_world_box: np.ndarray
    fresh: bool
    clamped: bool
    rate_limited: bool


class BoxPoseCommander:
    """Turns hand positions into a clamped, rate-limited box-pose command, frame by frame."""

    def __init__(self, params: BoxPoseParams | None = None) -> None:
        self.params = params or BoxPoseParams()
        self._last: BoxPoseCommand | None = None
        up = self.params.up_operator
        self._z_operator: Vec3 = (up / np.linalg.norm(up)).tolist()
        """The last box z axis in the operator frame (the up reference before a first frame)."""
        self._up_f: Vec3 = (up / norm(up)).tolist()
        """The unit up reference (the params are frozen: computed once, not per frame)."""
        self._workspace = (
            self.params.workspace_min_m.tolist(),
            self.params.workspace_max_m.tolist(),
        )
        """The workspace's lower and upper corners as floats [m]."""

    @property
    def last(self) -> BoxPoseCommand | None:
        """The latest command, or None before the first fresh frame."""
        return self._last

    def reset(self, T_world_box: np.ndarray | None, stamp_s: float = 0.0) -> None:
        """Start rate limiting from ``T_world_box`` (e.g. where the box is now), or forget it."""
        if T_world_box is None:
            self._last = None
            return
        T = np.array(T_world_box, dtype=float)
        T.setflags(write=False)
        self._last = BoxPoseCommand(stamp_s, T, False, False, False)

    def map_to_world(self, T_operator_box: np.ndarray) -> np.ndarray:
        """Apply the operator -> world mapping (rotation, scale, offset) to a box pose."""
        p = self.params
        T = np.eye(4)
        T[:3, :3] = p.R_world_operator @ T_operator_box[:3, :3]
        T[:3, 3] = p.offset_m + p.scale * (p.R_world_operator @ T_operator_box[:3, 3])
        return T

    def _hold(self) -> BoxPoseCommand | None:
        if self._last is None:
            return None
        last = self._last
        self._last = BoxPoseCommand(last.stamp_s, last.T_world_box, False, False, False)
        return self._last

    def update(
        self,
        stamp_s: float,
        left_hand_m: np.ndarray | None,
        right_hand_m: np.ndarray | None,
        confidence: float = 1.0,
    ) -> BoxPoseCommand | None:
        """Feed one frame's hands; returns the command (held when the hands are lost).

        Args:
            stamp_s: frame time [s].
            left_hand_m: left hand in the operator frame (3,) [m], or None if not tracked; a
                non-finite position (NaN, inf) counts as not tracked.
            right_hand_m: right hand (3,) [m], or None.
            confidence: the lower of the two hands' tracking confidences, in [0, 1].

        Returns:
            The new command, the held one (``fresh`` False), or None before any fresh frame.
        """
        p = self.params
        if left_hand_m is None or right_hand_m is None:
            return self._hold()
        # on floats (``skills.operator.vec3``), the same operations numpy did on the 3-vectors;
        # the 3x3 products stay numpy's: its matmul calls OpenBLAS, whose kernels fuse
        # multiply-adds (a float loop differs in most products' last bits)
        left = np.asarray(left_hand_m, float).tolist()
        right = np.asarray(right_hand_m, float).tolist()
        isfinite = math.isfinite
        if (
            not all(isfinite(v) for v in (*left, *right))
            or not isfinite(stamp_s)
            or not confidence >= p.min_hand_confidence
        ):
            return self._hold()
        ray = sub3(left, right)
        distance = norm3(ray)
        if distance < p.min_hand_distance_m:
            return self._hold()
        unit_ray = scaled3(ray, distance)
        candidates = (self._up_f, self._z_operator, _X_F, _Y_F)
        z_ref = next(c for c in candidates if abs(dot3(unit_ray, c)) <= p.max_ray_up_cos)
        x, y, z, mid = _box_axes(left, right, unit_ray, z_ref)
        self._z_operator = z
        R = p.R_world_operator
        rotation = R @ np.array(((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2])))
        at = (R @ np.array(mid)).tolist()
        o, k = self.params.offset_m.tolist(), p.scale
        lo, hi = self._workspace
        clamped = False
        position = []
        for i in range(3):
            v = o[i] + k * at[i]
            c = _clip(v, lo[i], hi[i])
            clamped = clamped or c != v
            position.append(c)
        r = rotation.tolist()
        target = np.array(
            (
                (*r[0], position[0]),
                (*r[1], position[1]),
                (*r[2], position[2]),
                (0.0, 0.0, 0.0, 1.0),
            )
        )
        limited = False
        if self._last is not None:
            dt = min(max(stamp_s - self._last.stamp_s, 0.0), p.max_step_dt_s)
            target, limited = _rate_limit(
                self._last.T_world_box, target, p.max_speed_m_s * dt, p.max_angular_speed_rad_s * dt
            )
        target.setflags(write=False)
        self._last = BoxPoseCommand(stamp_s, target, True, clamped, limited)
        return self._last


def _clip(v: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float: ``min(max(v, lo), hi)`` with numpy's picks between equal
    values (``max(0.0, -0.0)`` is ``-0.0``) and a NaN kept."""
    if v != v:
        return v
    v = v if v > lo else lo
    return v if v < hi else hi


def _rate_limit(
    T_from: np.ndarray, T_to: np.ndarray, max_step_m: float, max_step_rad: float
) -> tuple[np.ndarray, bool]:
    """Move from ``T_from`` toward ``T_to`` by at most the given translation and rotation."""
    T = np.array(T_to, dtype=float)
    limited = False
    p_from, p_to = T_from[:3, 3].tolist(), T_to[:3, 3].tolist()
    dp = sub3(p_to, p_from)
    dist = norm3(dp)
    if dist > max_step_m:
        k = max_step_m / dist
        T[:3, 3] = (p_from[0] + dp[0] * k, p_from[1] + dp[1] * k, p_from[2] + dp[2] * k)
        limited = True
    rx, ry, rz = _rotation_vector((T_from[:3, :3].T @ T_to[:3, :3]).tolist())
    angle = norm3((rx, ry, rz))
    if angle > max_step_rad:
        k = max_step_rad / angle
        step = np.array(rodrigues_rows(rx * k, ry * k, rz * k))
        T[:3, :3] = T_from[:3, :3] @ step
        limited = True
    return T, limited


def _rotation_vector(R: list[list[float]]) -> Vec3:
    """``skills.control.orientation.rotation_vector`` of a rotation's rows, on floats: the same
    operations (``math.atan2`` is the C library's ``atan2``, as numpy's ``arctan2`` here), at a
    fraction of the cost per 30 Hz frame."""
    w, x, y, z = quaternion_wxyz(R)
    s = norm3((x, y, z))
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    a = 2.0 * math.atan2(s, w)
    return (a * x / s, a * y / s, a * z / s)
