"""Robot state of a world at one instant: joint positions, link and object poses, MuJoCo qpos.

A :class:`RobotSampler` reads a world only through its interfaces (``drivers.interfaces``): the
measured joint positions of every arm (``arm.state().q``) and the finger positions of every
gripper, the link poses by forward kinematics of the robot's model (its own copy, so the servo
loop's model is never touched), the true object poses from ``World.ground_truth`` (metrics and
viewers only), and -- only for a MuJoCo world, duck-typed on its ``model``/``data`` -- the
MuJoCo state vector ``qpos`` and the objects' geometry. It works the same for the in-process
MuJoCo world and the zenoh remote world (no ground truth there).

The link poses come from one compiled call (``skills.kinematics.link_poses``) on the model's
chain (``RobotModel.kinematic_tree``); pinocchio's ``framesForwardKinematics`` and
``SE3ToXYZQUAT`` per link (:meth:`RobotSampler.pinocchio_link_poses`) are the reference, equal to
~1e-16 (``tests/skills/kinematics/test_link_poses.py``), and the path of a model with other
joints. A MuJoCo world's object poses are read from the bodies' ``xmat``/``xpos`` (what its
ground truth returns, checked when the sampler is made) and converted by the same compiled
quaternion, which is pinocchio's bit for bit on the same matrix.

Poses are ``[x, y, z, qw, qx, qy, qz]`` in the world frame, metres (the robot.jsonl format of
``/work/notes/s3/viewer_contract.md``). Links are named ``"<arm>/<link>"``: a link belongs to the
smallest arm whose joints move it (finger links to the arm carrying the hand, fixed links such
as a torso base to ``"base"``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ambidex.errors import AmbidexError, DriverError
from drivers.interfaces import GroundTruth, World
from skills.kinematics.link_poses import (
    frame_poses_wxyz_into,
    pack_frames,
    rotation_poses_wxyz_into,
)
from skills.kinematics.model import RobotModel

BASE_GROUP = "base"
"""Arm name of links that no arm's joint moves (fixed bases, a table-mounted torso base)."""

_XYZQUAT_TO_WXYZ = np.array([0, 1, 2, 6, 3, 4, 5])
"""Columns taking pinocchio's ``[x, y, z, qx, qy, qz, qw]`` to ``[x, y, z, qw, qx, qy, qz]``."""

_MJ_GEOM_SHAPES = {2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box", 7: "mesh"}
"""MuJoCo ``mjtGeom`` values by name (the executive does not import MuJoCo)."""


@dataclass(frozen=True)
class RobotSample:
    """The robot and objects at one instant (every array owned by the record).

    Attributes:
        t_s: run time of the sample [s].
        q: measured joint positions per arm [rad or m], in each arm's ``joint_names`` order.
        links: link poses, shape (n_links, 7) ``[x, y, z, qw, qx, qy, qz]`` in the world frame
            [m], in the order of :attr:`RobotSampler.link_keys`.
        objects: true object poses, shape (n_objects, 7), world frame [m], in the order of
            :attr:`RobotSampler.objects` (empty without ground truth).
        qpos: the MuJoCo state vector (None when the world is not MuJoCo).
    """

    t_s: float
    q: Mapping[str, np.ndarray]
    links: np.ndarray
    objects: np.ndarray
    qpos: np.ndarray | None


class RobotSampler:
    """Reads :class:`RobotSample` records from a world (on the tick thread, between ticks).

    Args:
        world: the world (MuJoCo in-process or remote).

    Raises:
        DriverError: an arm or gripper names a joint the robot model lacks (a broken driver).
    """

    def __init__(self, world: World) -> None:
        self.world = world
        robot = world.robot
        shared = robot.model
        self.model = RobotModel(shared.pin_model, shared.frames)
        """A model of its own (own data buffer): the robot's is the servo loop's."""
        pm = self.model.pin_model
        self._pm = pm
        self._data = pm.createData()
        self.arms = tuple(robot.arms)
        self._arms = [robot.arms[a] for a in self.arms]
        self._arm_cols = [_q_columns(pm, arm.joint_names) for arm in self._arms]
        grippers = [g for g in robot.grippers.values() if g.finger_joint_names]
        self._grippers = grippers
        self._gripper_cols = [_q_columns(pm, g.finger_joint_names) for g in grippers]
        self._q = np.array(pin.neutral(pm))
        self._q[np.concatenate(self._arm_cols)] = np.concatenate([a.home for a in self._arms])
        owner = _link_owners(pm, {a: robot.arms[a].joint_names for a in self.arms})
        self._link_fids = tuple(sorted(owner))
        self.link_keys = tuple(f"{owner[f]}/{pm.frames[f].name}" for f in self._link_fids)
        """``"<arm>/<link>"`` of every recorded link, in the order of ``RobotSample.links``."""
        parents = _link_parents(pm, self._link_fids)
        self.link_parents = {
            self.link_keys[i]: (self.link_keys[p] if p is not None else None)
            for i, p in enumerate(parents)
        }
        """Each link's parent link key (None at the root): the chain a viewer draws."""
        self._truth = _ground_truth(world)
        self.objects = tuple(self._truth.objects) if self._truth is not None else ()
        self._mj = _mujoco_parts(world)
        self._gripper_qadr: list[np.ndarray] | None = None
        """MuJoCo ``qpos`` addresses of each gripper's fingers (a gripper's ``state()`` also
        sums its contact forces, which a sample does not need); None: not a MuJoCo world."""
        if self._mj is not None:
            mj_model = self._mj[0]
            self._gripper_qadr = [
                np.array(
                    [mj_model.jnt_qposadr[mj_model.joint(j).id] for j in g.finger_joint_names],
                    dtype=int,
                )
                for g in grippers
            ]
        self._objects = np.empty((len(self.objects), 7))
        """The object poses of a world without ground truth: none."""
        self._arm_slots = [_slot(cols) for cols in self._arm_cols]
        """Each arm's columns of the configuration, as a slice when they are consecutive (a
        slice assignment is cheaper than an indexed one)."""
        fingers = self._gripper_qadr or []
        self._finger_cols = np.concatenate([np.zeros(0, dtype=int), *self._gripper_cols])
        self._finger_qadr = np.concatenate([np.zeros(0, dtype=int), *fingers])
        """Every gripper's finger columns and their MuJoCo ``qpos`` addresses, concatenated."""
        names = [pm.frames[f].name for f in self._link_fids]
        unique = [self.model.frame_id(name) for name in names] == list(self._link_fids)
        tree = self.model.kinematic_tree(names) if unique else None
        self._packed = pack_frames(tree) if tree is not None else None
        """The links' chain for the compiled kinematics; None: pinocchio's (a joint that is
        not a 1-DoF revolute or prismatic one, or a link name two frames share)."""
        self._object_bodies = self._mujoco_object_bodies()
        """MuJoCo body index of each object, whose pose MuJoCo's ``xmat``/``xpos`` hold (the
        MuJoCo ground truth's own source); None: the poses through ``GroundTruth``."""
        # load the compiled functions now (on these very argument types), not in a run's first
        # tick; reads nothing of the world (a read draws the measurement noise)
        if self._packed is not None:
            frame_poses_wxyz_into(self._q, *self._packed, np.empty((len(self._link_fids), 7)))
        if self._object_bodies is not None and self._mj is not None:
            data = self._mj[1]
            rows = self._object_bodies
            rotation_poses_wxyz_into(data.xmat, data.xpos, rows, np.empty((len(rows), 7)))

    def sample(self, t_s: float) -> RobotSample:
        """The state now: measured joints, forward kinematics, true object poses, qpos."""
        q_full = self._q
        q_arms: dict[str, np.ndarray] = {}
        for name, arm, cols in zip(self.arms, self._arms, self._arm_slots, strict=True):
            q = arm.state().q
            q_arms[name] = q
            q_full[cols] = q
        if self._gripper_qadr is not None and self._mj is not None:
            if self._finger_cols.size:  # every gripper's fingers in one indexing
                q_full[self._finger_cols] = self._mj[1].qpos[self._finger_qadr]
        else:
            for gripper, cols in zip(self._grippers, self._gripper_cols, strict=True):
                q_full[cols] = gripper.state().q
        links = np.empty((len(self._link_fids), 7))
        if self._packed is not None:
            frame_poses_wxyz_into(q_full, *self._packed, links)
        else:
            self.pinocchio_link_poses(q_full, links)
        objects = self._objects
        truth = self._truth
        if self._object_bodies is not None and self._mj is not None:
            objects = np.empty((len(self.objects), 7))
            data = self._mj[1]
            rotation_poses_wxyz_into(data.xmat, data.xpos, self._object_bodies, objects)
        elif truth is not None:
            try:
                objects = self._truth_poses(truth)
            except AmbidexError:  # the truth went away (a remote world): no objects from now
                self._truth, self.objects = None, ()
                objects = self._objects = np.empty((0, 7))
        qpos = self._mj[1].qpos.copy() if self._mj is not None else None
        return RobotSample(t_s=t_s, q=q_arms, links=links, objects=objects, qpos=qpos)

    def pinocchio_link_poses(self, q_full: np.ndarray, out: np.ndarray) -> None:
        """The links' poses at the full configuration ``q_full`` by pinocchio (the reference of
        the compiled kinematics, and its fallback) into ``out`` ((n_links, 7), wxyz)."""
        pm, data = self._pm, self._data
        pin.framesForwardKinematics(pm, data, q_full)
        # one copy of every frame placement (indexing data.oMf costs ~5 us a frame), the poses
        # stacked by one np.array and reordered by one indexing
        oMf, to_xyzquat = data.oMf.tolist(), pin.SE3ToXYZQUAT
        xyzquat = np.array([to_xyzquat(oMf[fid]) for fid in self._link_fids]).reshape(-1, 7)
        out[:] = xyzquat[:, _XYZQUAT_TO_WXYZ]

    def _truth_poses(self, truth: GroundTruth) -> np.ndarray:
        """The objects' poses from the ground truth's ``T_world_object`` (n_objects, 7), wxyz.

        Raises:
            AmbidexError: the ground truth cannot answer (e.g. a remote world lost it).
        """
        n = len(self.objects)
        rotations, positions = np.empty((n, 9)), np.empty((n, 3))
        for k, name in enumerate(self.objects):
            T = np.asarray(truth.object_pose(name), dtype=float)
            rotations[k] = T[:3, :3].ravel()
            positions[k] = T[:3, 3]
        out = np.empty((n, 7))
        rotation_poses_wxyz_into(rotations, positions, np.arange(n, dtype=np.int64), out)
        return out

    def _mujoco_object_bodies(self) -> np.ndarray | None:
        """The MuJoCo body of each object, when the world is MuJoCo and its ground truth gives
        those bodies' ``xmat``/``xpos`` now (checked value for value); else None."""
        if self._mj is None or self._truth is None:
            return None
        model, data = self._mj
        try:
            bodies = np.array([model.body(name).id for name in self.objects], dtype=np.int64)
        except KeyError:  # an object that is not a body of that name
            return None
        for name, b in zip(self.objects, bodies, strict=True):
            T = np.asarray(self._truth.object_pose(name), dtype=float)
            if not (np.array_equal(T[:3, :3].ravel(), data.xmat[b]) and np.array_equal(
                T[:3, 3], data.xpos[b]
            )):  # fmt: skip
                return None
        return bodies

    def base_poses(self) -> dict[str, list[float]]:
        """Per arm, the world pose of its first joint's frame at the home configuration [m]."""
        pm, data = self._pm, self._data
        q = self._q.copy()
        pin.forwardKinematics(pm, data, q)
        out: dict[str, list[float]] = {}
        for name, arm in zip(self.arms, self._arms, strict=True):
            j = pm.getJointId(arm.joint_names[0])
            placement = data.oMi[pm.parents[j]] * pm.jointPlacements[j]
            out[name] = pin.SE3ToXYZQUAT(placement)[_XYZQUAT_TO_WXYZ].tolist()
        return out

    def object_shapes(self) -> dict[str, dict[str, Any]]:
        """Per object, its largest MuJoCo geom: ``{"shape", "size"}`` (full extents [m]).

        Without a MuJoCo model (a remote world) the shape is ``"unknown"`` with no size.
        """
        out: dict[str, dict[str, Any]] = {}
        for name in self.objects:
            out[name] = _geom_shape(self._mj[0], name) if self._mj is not None else {}
            out[name].setdefault("shape", "unknown")
        return out

    def qpos_names(self) -> list[str]:
        """Names of the MuJoCo ``qpos`` entries (a free joint's seven as ``name[x]`` ...)."""
        if self._mj is None:
            return []
        model = self._mj[0]
        names: list[str] = []
        widths = {0: 7, 1: 4, 2: 1, 3: 1}  # free, ball, slide, hinge
        for j in range(model.njnt):
            joint = model.joint(j).name or f"joint{j}"
            width = widths[int(model.jnt_type[j])]
            if width == 1:
                names.append(joint)
            else:
                parts = ("x", "y", "z", "qw", "qx", "qy", "qz")[-width:]
                names.extend(f"{joint}[{p}]" for p in parts)
        return names


def _q_columns(model: pin.Model, joints: Sequence[str]) -> np.ndarray:
    """Configuration columns of one-dof joints, in the order given."""
    cols = np.empty(len(joints), dtype=int)
    for k, name in enumerate(joints):
        if not model.existJointName(name):
            raise DriverError(
                f"joint {name!r} is not in the robot model; its joints are {list(model.names)[1:]}"
            )
        cols[k] = model.joints[model.getJointId(name)].idx_q
    return cols


def _slot(cols: np.ndarray) -> slice | np.ndarray:
    """``cols`` as the slice of the same entries when they are consecutive, else ``cols``."""
    if cols.size and np.array_equal(cols, np.arange(cols[0], cols[0] + cols.size)):
        return slice(int(cols[0]), int(cols[0]) + int(cols.size))
    return cols


def _link_owners(model: pin.Model, arms: Mapping[str, Sequence[str]]) -> dict[int, str]:
    """Body frame index -> the smallest arm whose joints move it (``BASE_GROUP`` if none).

    A link moved by no arm joint but by another joint (a finger) belongs to the arm that moves
    the joint's nearest ancestor that is an arm joint.
    """
    by_joint: dict[int, str] = {}
    for arm, joints in sorted(arms.items(), key=lambda item: -len(item[1])):
        for name in joints:  # the larger groups first, so the smallest arm wins
            by_joint[model.getJointId(name)] = arm
    out: dict[int, str] = {}
    for fid, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY or frame.name == "universe":
            continue
        j = frame.parentJoint
        while j > 0 and j not in by_joint:
            j = model.parents[j]
        out[fid] = by_joint.get(j, BASE_GROUP)
    return out


def _link_parents(model: pin.Model, fids: Sequence[int]) -> list[int | None]:
    """For each body frame in ``fids``, the index (in ``fids``) of its parent body frame."""
    index = {int(f): i for i, f in enumerate(fids)}
    out: list[int | None] = []
    for f in fids:
        parent = model.frames[int(f)].parentFrame
        while parent not in index and parent != 0:  # skip joint frames between two links
            parent = model.frames[parent].parentFrame
        out.append(index.get(parent))
    return out


def _ground_truth(world: World) -> GroundTruth | None:
    """The world's ground truth, or None when it has none or says it is not available."""
    try:
        truth = world.ground_truth
        if truth is not None:
            tuple(truth.objects)
    except (AmbidexError, NotImplementedError):  # e.g. a real robot's world: no truth
        return None
    return truth


def _mujoco_parts(world: World) -> tuple[Any, Any] | None:
    """``(MjModel, MjData)`` of a MuJoCo world, else None (duck-typed: no MuJoCo import)."""
    model, data = getattr(world, "model", None), getattr(world, "data", None)
    if model is None or data is None or not hasattr(data, "qpos") or not hasattr(model, "njnt"):
        return None
    return model, data


def _geom_shape(model: Any, body: str) -> dict[str, Any]:
    """``{"shape", "size"}`` of the largest geom of a MuJoCo body (full extents [m])."""
    bid = model.body(body).id
    start, count = int(model.body_geomadr[bid]), int(model.body_geomnum[bid])
    best: dict[str, Any] = {}
    best_volume = -1.0
    for g in range(start, start + count):
        shape = _MJ_GEOM_SHAPES.get(int(model.geom_type[g]))
        s = np.asarray(model.geom_size[g], dtype=float)
        if shape is None:
            continue
        if shape == "box":
            size = 2 * s
        elif shape in ("cylinder", "capsule"):
            size = np.array([2 * s[0], 2 * s[0], 2 * s[1]])
        elif shape == "sphere":
            size = np.full(3, 2 * s[0])
        else:
            size = 2 * s
        volume = float(np.prod(size))
        if volume > best_volume:
            best_volume = volume
            best = {"shape": shape, "size": [round(float(v), 6) for v in size]}
    return best
