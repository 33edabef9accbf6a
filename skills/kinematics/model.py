"""Pinocchio robot model with named frames: kinematics, Jacobians and rigid-body dynamics.

A :class:`RobotModel` is built from the same URDF text as the MuJoCo scene, plus a list of
:class:`FrameSpec` (tips, grippers, cameras, sensors). A frame's name is the MuJoCo site name, its
parent the URDF link name (== the MuJoCo body name), so a frame here and a site there are the same
point. Every method takes a configuration ``q`` (and velocities) as numpy arrays in pinocchio's
order (:attr:`RobotModel.joint_names`); :meth:`RobotModel.joint_index` maps names to columns.
A servo step that needs several frames, or frames and dynamics, gets them from one pinocchio
pass: :meth:`RobotModel.frame_kinematics` (a :class:`FrameKinematics`) and
:meth:`RobotModel.dynamics_terms` (a :class:`DynamicsTerms`). :meth:`RobotModel.with_frame` adds
a frame to a copy of the model (e.g. a controller's point of interest).

The model owns one pinocchio ``Data`` scratch buffer, so a ``RobotModel`` is not thread-safe: give
each thread (or each servo loop) its own model, e.g. with :meth:`RobotModel.reduced` or
:meth:`RobotModel.from_urdf`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ambidex.errors import SkillError

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD_CONVENTION = pin.Convention.WORLD
_frame_placement = pin.updateFramePlacement


@dataclass(frozen=True)
class FrameSpec:
    """A named frame rigidly attached to a link.

    Attributes:
        name: frame name; the MuJoCo site of the same name marks the same frame.
        parent: URDF link name the frame is attached to (== MuJoCo body name).
        T_parent_frame: 4x4 homogeneous pose of the frame in the parent link frame [m].
    """

    name: str
    parent: str
    T_parent_frame: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        T = np.array(self.T_parent_frame, dtype=float)
        if T.shape != (4, 4):
            raise SkillError(f"frame {self.name!r}: T_parent_frame must be 4x4, got {T.shape}")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise SkillError(f"frame {self.name!r}: T_parent_frame rotation is not a rotation")
        T.setflags(write=False)
        object.__setattr__(self, "T_parent_frame", T)


class FrameKinematics(NamedTuple):
    """Poses and Jacobians of several frames from one kinematics pass.

    Attributes:
        frames: the frame names, in the order of the other fields.
        poses: ``T_world_frame`` per frame (4x4 each, metres), owned by this record.
        jacobian: the frames' geometric Jacobians stacked in order, shape (6 k, nv) (k: all
            the frames, or the leading ones :meth:`RobotModel.frame_kinematics` was asked
            for): per frame, rows 0-2 map ``dq`` to the origin's linear velocity [m/s], rows
            3-5 to the angular velocity [rad/s], both in world axes (as
            :meth:`RobotModel.frame_jacobian`).
    """

    frames: tuple[str, ...]
    poses: tuple[np.ndarray, ...]
    jacobian: np.ndarray


class DynamicsTerms(NamedTuple):
    """Rigid-body dynamics terms and frame kinematics at one state, from one pass.

    Attributes:
        mass_matrix: M(q), (nv, nv), symmetric [kg m^2 / kg].
        coriolis: C(q, dq), (nv, nv), pinocchio's factorisation (dM/dt = C + C^T).
        gravity: g(q), (nv,) [N m / N]; None when the caller asked for no gravity.
        kinematics: poses and Jacobians of the requested frames at ``q``.
    """

    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray | None
    kinematics: FrameKinematics


class KinematicTree(NamedTuple):
    """A chain of 1-DoF joints and some frames on it as arrays, for compiled kinematics.

    Joints are pinocchio's movable joints in order (parents before children); with
    ``T_world_j = T_world_parent placement_j motion_j(q)``, a revolute joint's motion rotates by
    ``q`` about ``axes[j]``, a prismatic one's translates by ``q axes[j]`` (joint frame axes).

    Attributes:
        parents: (nj,) int: each joint's parent joint (-1: the world).
        placements: (nj, 3, 4): ``[R | p]`` of each joint frame in its parent's at q = 0 [m].
        axes: (nj, 3): unit joint axis in the joint frame.
        prismatic: (nj,) bool: the joint translates (else it rotates).
        q_index: (nj,) int: the joint's entry of ``q`` (== of ``dq``: nq == nv).
        frame_joints: (nf,) int: the joint each frame moves with (-1: fixed in the world).
        frame_placements: (nf, 3, 4): ``[R | p]`` of each frame in its joint's frame [m].
        moves: (nf, nj) bool: whether joint j moves frame f (j supports the frame's joint).
    """

    parents: np.ndarray
    placements: np.ndarray
    axes: np.ndarray
    prismatic: np.ndarray
    q_index: np.ndarray
    frame_joints: np.ndarray
    frame_placements: np.ndarray
    moves: np.ndarray


class BodyInertias(NamedTuple):
    """The bodies' inertia parameters of a :class:`KinematicTree`, for compiled dynamics.

    Attributes:
        masses: (nj,) each joint's body mass [kg] (pinocchio's ``model.inertias``; a body
            locked to its parent by ``reduced`` is merged into the parent's).
        coms: (nj, 3) the body's centre of mass in the joint frame [m].
        rot_inertias: (nj, 3, 3) the body's rotational inertia about its centre of mass, joint
            frame axes [kg m^2].
        armature: (nv,) the rotor inertia on M's diagonal [kg m^2 | kg].
        gravity: (3,) the gravity acceleration, world axes [m/s^2].
    """

    masses: np.ndarray
    coms: np.ndarray
    rot_inertias: np.ndarray
    armature: np.ndarray
    gravity: np.ndarray


_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_axis(joint: pin.JointModel) -> tuple[bool, tuple[float, float, float]] | None:
    """(prismatic, unit axis) of a 1-DoF pinocchio joint; None for other joint types."""
    name = joint.shortname()
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(joint.extract().axis, dtype=float)
        x, y, z = (axis / np.linalg.norm(axis)).tolist()
        return name.startswith("JointModelPrismatic"), (x, y, z)
    for kind, prismatic in (("JointModelR", False), ("JointModelP", True)):
        if name.startswith(kind) and name[len(kind) :] in _AXES:
            return prismatic, _AXES[name[len(kind) :]]
    return None


class RobotModel:
    """Kinematics and dynamics of a fixed-base robot described by URDF, with named frames."""

    def __init__(self, model: pin.Model, frames: Sequence[FrameSpec] = ()) -> None:
        """Wrap a pinocchio model; prefer :meth:`from_urdf`.

        Args:
            model: pinocchio model; frames in ``frames`` must already be added to it.
            frames: the named frames of this robot (their names must be frames of ``model``).
        """
        self._model = model
        self._data = model.createData()
        self._frames = tuple(frames)
        self._frame_ids: dict[str, int] = {}
        for spec in self._frames:
            if not model.existFrame(spec.name):
                raise SkillError(f"frame {spec.name!r} is not in the pinocchio model")
            self._frame_ids[spec.name] = model.getFrameId(spec.name)
        self._link_ids: dict[str, int] = {
            f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY
        }
        self._joint_names = tuple(
            model.names[j] for j in range(1, model.njoints) if model.joints[j].nv > 0
        )
        self._joint_ids = {
            model.names[j]: j for j in range(1, model.njoints) if model.joints[j].nv > 0
        }
        self._lower_rows, self._lower_cols = np.tril_indices(model.nv, -1)
        self._upper = np.triu(np.ones((model.nv, model.nv), dtype=bool))
        self._frame_id_cache: dict[tuple[str, ...], tuple[int, ...]] = {}
        self._q_min = np.array(model.lowerPositionLimit, dtype=float)
        self._q_max = np.array(model.upperPositionLimit, dtype=float)
        self._dq_max = np.array(model.velocityLimit, dtype=float)
        self._tau_max = np.array(model.effortLimit, dtype=float)
        for arr in (self._q_min, self._q_max, self._dq_max, self._tau_max):
            arr.setflags(write=False)

    @classmethod
    def from_urdf(cls, urdf_text: str, frames: Sequence[FrameSpec] = ()) -> RobotModel:
        """Build a fixed-base model from URDF text and attach the named frames.

        Args:
            urdf_text: the URDF document (its root link is fixed to the world).
            frames: frames to add, each on a URDF link (meshes are not loaded: kinematics and
                dynamics need no geometry).

        Raises:
            SkillError: the URDF does not parse, a frame names an unknown link, or two frames
                share a name.
        """
        try:
            model = pin.buildModelFromXML(urdf_text)
        except (RuntimeError, ValueError) as e:
            raise SkillError(f"pinocchio could not parse the URDF: {e}") from e
        links = {f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY}
        seen: set[str] = set()
        for spec in frames:
            if spec.name in seen or model.existFrame(spec.name):
                raise SkillError(f"frame name {spec.name!r} is used twice (or is a link name)")
            seen.add(spec.name)
            if spec.parent not in links:
                raise SkillError(
                    f"frame {spec.name!r}: unknown parent link {spec.parent!r}; "
                    f"links are {sorted(links)}"
                )
            parent_frame = model.frames[links[spec.parent]]
            placement = parent_frame.placement * pin.SE3(np.array(spec.T_parent_frame))
            model.addFrame(
                pin.Frame(
                    spec.name,
                    parent_frame.parentJoint,
                    links[spec.parent],
                    placement,
                    pin.FrameType.OP_FRAME,
                )
            )
        return cls(model, frames)

    @property
    def pin_model(self) -> pin.Model:
        """The underlying pinocchio model (read it, do not modify it)."""
        return self._model

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Movable joints in pinocchio order (the order of ``q`` and ``dq``)."""
        return self._joint_names

    @property
    def nq(self) -> int:
        """Configuration size."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Velocity (tangent) size."""
        return int(self._model.nv)

    @property
    def frames(self) -> tuple[FrameSpec, ...]:
        """The named frames of this robot."""
        return self._frames

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of the named frames (the MuJoCo site names)."""
        return tuple(s.name for s in self._frames)

    @property
    def link_names(self) -> tuple[str, ...]:
        """URDF link names (also accepted wherever a frame name is)."""
        return tuple(self._link_ids)

    @property
    def q_min(self) -> np.ndarray:
        """Lower joint position limits [rad or m], read-only."""
        return self._q_min

    @property
    def q_max(self) -> np.ndarray:
        """Upper joint position limits [rad or m], read-only."""
        return self._q_max

    @property
    def dq_max(self) -> np.ndarray:
        """Joint velocity limits [rad/s or m/s], read-only."""
        return self._dq_max

    @property
    def tau_max(self) -> np.ndarray:
        """Joint effort limits [N m or N], read-only."""
        return self._tau_max

    def neutral(self) -> np.ndarray:
        """The neutral configuration (zeros for revolute and prismatic joints)."""
        return np.array(pin.neutral(self._model))

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index of a named frame or a link.

        Raises:
            SkillError: unknown name; the message lists the named frames.
        """
        fid = self._frame_ids.get(frame)
        if fid is None:
            fid = self._link_ids.get(frame)
        if fid is None:
            raise SkillError(
                f"unknown frame {frame!r}; named frames are {list(self.frame_names)} "
                f"(link names are accepted too)"
            )
        return fid

    def joint_index(self, names: Sequence[str]) -> np.ndarray:
        """Velocity-vector columns of the named joints, in the order given.

        Raises:
            SkillError: unknown joint; the message lists the joints.
        """
        out = np.empty(len(names), dtype=int)
        for k, name in enumerate(names):
            jid = self._joint_ids.get(name)
            if jid is None:
                raise SkillError(f"unknown joint {name!r}; joints are {list(self._joint_names)}")
            out[k] = self._model.joints[jid].idx_v
        return out

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self._model.nq,):
            raise SkillError(f"q must have shape ({self._model.nq},), got {q.shape}")
        return q

    def _check_v(self, v: np.ndarray, what: str) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if v.shape != (self._model.nv,):
            raise SkillError(f"{what} must have shape ({self._model.nv},), got {v.shape}")
        return v

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World pose ``T_world_frame`` (4x4, metres) of a frame at configuration ``q``."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self._model, self._data, self._check_q(q))
        return np.array(pin.updateFramePlacement(self._model, self._data, fid).homogeneous)

    def frame_poses(self, q: np.ndarray, frames: Sequence[str]) -> list[np.ndarray]:
        """World poses of several frames with one forward-kinematics pass."""
        fids = [self.frame_id(f) for f in frames]
        pin.forwardKinematics(self._model, self._data, self._check_q(q))
        return [
            np.array(pin.updateFramePlacement(self._model, self._data, fid).homogeneous)
            for fid in fids
        ]

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Geometric Jacobian (6, nv) of a frame: world-aligned axes at the frame origin.

        Rows 0-2 map ``dq`` to the linear velocity of the frame origin [m/s] in world axes,
        rows 3-5 to the angular velocity [rad/s] in world axes.
        """
        fid = self.frame_id(frame)
        J = pin.computeFrameJacobian(self._model, self._data, self._check_q(q), fid, _WORLD_ALIGNED)
        return np.array(J)

    def stacked_jacobian(self, q: np.ndarray, frames: Sequence[str]) -> np.ndarray:
        """Frame Jacobians stacked in the order given: shape (6 k, nv), one kinematics pass.

        A joint shared by two frames' chains (e.g. a torso joint) has nonzero entries in both
        blocks, as in Kruse et al.'s 12 x 15 dual-arm Jacobian.
        """
        fids = [self.frame_id(f) for f in frames]
        pin.computeJointJacobians(self._model, self._data, self._check_q(q))
        out = np.empty((6 * len(fids), self._model.nv))
        for k, fid in enumerate(fids):
            out[6 * k : 6 * k + 6] = pin.getFrameJacobian(
                self._model, self._data, fid, _WORLD_ALIGNED
            )
        return out

    def _frame_ids_of(self, frames: Sequence[str]) -> tuple[tuple[str, ...], tuple[int, ...]]:
        names = frames if isinstance(frames, tuple) else tuple(frames)
        fids = self._frame_id_cache.get(names)
        if fids is None:
            fids = tuple(self.frame_id(f) for f in names)
            self._frame_id_cache[names] = fids
        return names, fids

    def _frames_from_data(
        self, names: tuple[str, ...], fids: tuple[int, ...], jacobians: int
    ) -> FrameKinematics:
        # needs data.oMi and data.J of the current q (computeJointJacobians, crba in the world
        # convention, computeCoriolisMatrix); placements frame by frame: for a few frames of a
        # large model one updateFramePlacement each is cheaper than updateFramePlacements and a
        # lookup in data.oMf
        model, data = self._model, self._data
        poses = tuple([_frame_placement(model, data, fid).homogeneous for fid in fids])
        if jacobians == 1:
            J = pin.getFrameJacobian(model, data, fids[0], _WORLD_ALIGNED)  # a fresh array
        else:
            J = np.empty((6 * jacobians, model.nv))
            for k in range(jacobians):
                J[6 * k : 6 * k + 6] = pin.getFrameJacobian(model, data, fids[k], _WORLD_ALIGNED)
        return FrameKinematics(names, poses, J)

    def frame_kinematics(
        self, q: np.ndarray, frames: Sequence[str], jacobians: int | None = None
    ) -> FrameKinematics:
        """Poses and stacked world-aligned Jacobians of several frames, one kinematics pass.

        Equal to :meth:`frame_poses` and :meth:`stacked_jacobian` (one ``computeJointJacobians``
        instead of two forward-kinematics passes).

        Args:
            q: configuration (nq,).
            frames: the frames, in the record's order.
            jacobians: how many of the leading frames get Jacobian rows (default: all); the
                record's ``jacobian`` is then (6 * jacobians, nv). Poses cost a fraction of a
                Jacobian: a caller needing the others' Jacobians only now and then asks
                :meth:`frame_jacobian` for them.

        Raises:
            SkillError: unknown frame, a ``q`` of the wrong shape, or ``jacobians`` out of range.
        """
        names, fids = self._frame_ids_of(frames)
        n_jac = len(fids) if jacobians is None else jacobians
        if not 0 <= n_jac <= len(fids):
            raise SkillError(f"jacobians must be in [0, {len(fids)}], got {jacobians}")
        pin.computeJointJacobians(self._model, self._data, self._check_q(q))
        return self._frames_from_data(names, fids, n_jac)

    def kinematic_tree(self, frames: Sequence[str]) -> KinematicTree | None:
        """The model's joints and ``frames`` as arrays (:class:`KinematicTree`), or None when a
        joint is not a revolute or prismatic 1-DoF joint (the compiled kinematics do not cover
        it: callers use pinocchio).

        Raises:
            SkillError: unknown frame.
        """
        model = self._model
        nj = model.njoints - 1
        parents = np.empty(nj, dtype=np.int64)
        placements = np.empty((nj, 3, 4))
        axes = np.empty((nj, 3))
        prismatic = np.empty(nj, dtype=np.bool_)
        q_index = np.empty(nj, dtype=np.int64)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            kind = _joint_axis(joint)
            if kind is None or joint.nq != 1 or joint.nv != 1 or joint.idx_q != joint.idx_v:
                return None
            prismatic[j - 1], axes[j - 1] = kind
            parents[j - 1] = model.parents[j] - 1
            placements[j - 1] = model.jointPlacements[j].homogeneous[:3]
            q_index[j - 1] = joint.idx_v
        _, fids = self._frame_ids_of(frames)
        frame_joints = np.array([model.frames[f].parentJoint - 1 for f in fids], dtype=np.int64)
        frame_placements = np.array([model.frames[f].placement.homogeneous[:3] for f in fids])
        moves = np.zeros((len(fids), nj), dtype=np.bool_)
        for row, fid in enumerate(fids):
            j = model.frames[fid].parentJoint
            while j > 0:
                moves[row, j - 1] = True
                j = model.parents[j]
        return KinematicTree(
            parents, placements, axes, prismatic, q_index, frame_joints,
            frame_placements.reshape(len(fids), 3, 4), moves,
        )  # fmt: skip

    def body_inertias(self) -> BodyInertias:
        """The inertia parameters of the joints of :meth:`kinematic_tree` (same order)."""
        model = self._model
        inertias = [model.inertias[j] for j in range(1, model.njoints)]
        return BodyInertias(
            np.array([i.mass for i in inertias], dtype=float),
            np.array([np.asarray(i.lever, dtype=float) for i in inertias]).reshape(-1, 3),
            np.array([np.asarray(i.inertia, dtype=float) for i in inertias]).reshape(-1, 3, 3),
            np.array(model.armature, dtype=float),
            np.array(model.gravity.linear, dtype=float),
        )

    def dynamics_terms(
        self, q: np.ndarray, dq: np.ndarray, frames: Sequence[str] = (), gravity: bool = True
    ) -> DynamicsTerms:
        """M, C and g at ``(q, dq)`` with the poses and Jacobians of ``frames``, one pass each.

        ``crba`` in the world convention (forward kinematics, the joint Jacobians and the upper
        triangle of M, mirrored here) and ``computeCoriolisMatrix`` (C), then
        ``computeGeneralizedGravity``; equal, to rounding, to :meth:`mass_matrix`,
        :meth:`coriolis`, :meth:`gravity` and :meth:`frame_kinematics` (and about half the
        instructions of ``computeAllTerms``, which computes much more, plus the Coriolis pass).

        Args:
            q: configuration (nq,). dq: joint velocities (nv,).
            frames: frames whose poses and stacked Jacobians the record carries.
            gravity: False skips g (the record's ``gravity`` is then None), for a caller
                that does not need it.

        Raises:
            SkillError: unknown frame, or ``q`` or ``dq`` of the wrong shape.
        """
        names, fids = self._frame_ids_of(frames)
        model, data = self._model, self._data
        q = self._check_q(q)
        dq = self._check_v(dq, "dq")
        U = pin.crba(model, data, q, _WORLD_CONVENTION)  # data.M: its upper triangle is M's
        M = np.where(self._upper, U, U.T)  # a fresh symmetric array
        C = np.array(pin.computeCoriolisMatrix(model, data, q, dq))  # also oMi and J at q
        kin = self._frames_from_data(names, fids, len(fids))
        g = np.array(pin.computeGeneralizedGravity(model, data, q)) if gravity else None
        return DynamicsTerms(M, C, g, kin)

    def servo_terms(
        self, q: np.ndarray, dq: np.ndarray, frame_id: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(M_upper, C, T, J)`` at ``(q, dq)`` for a servo-rate caller: four pinocchio calls.

        ``M_upper`` is ``crba``'s output (world convention), whose upper triangle is M's (the
        lower one is not filled); ``C`` the Coriolis matrix; ``T`` the pose (4x4) and ``J`` the
        world-aligned Jacobian (6, nv) of the frame ``frame_id`` (:meth:`frame_id`). Fresh
        arrays. The shapes of ``q`` and ``dq`` are the caller's to check once (pinocchio
        raises on a wrong size); :meth:`dynamics_terms` is the checked, symmetric form.
        """
        model, data = self._model, self._data
        U = pin.crba(model, data, q, _WORLD_CONVENTION)
        C = pin.computeCoriolisMatrix(model, data, q, dq)  # also oMi and J at q
        T = _frame_placement(model, data, frame_id).homogeneous
        return U, C, T, pin.getFrameJacobian(model, data, frame_id, _WORLD_ALIGNED)

    def with_frame(self, name: str, frame: str, T_frame_new: np.ndarray) -> RobotModel:
        """A copy of this model with one more named frame, rigidly attached to ``frame``.

        E.g. a controller's point of interest at an offset from a tip: the new frame's pose and
        Jacobian then come from pinocchio with the others (no shift per servo step).

        Args:
            name: the new frame's name (unused in this model).
            frame: an existing named frame or link the new frame is attached to.
            T_frame_new: pose of the new frame in ``frame`` (4x4) [m].

        Raises:
            SkillError: unknown ``frame``, a used ``name`` or a pose that is not rigid.
        """
        fid = self.frame_id(frame)
        if self._model.existFrame(name):
            raise SkillError(f"frame name {name!r} is used already")
        specs = {s.name: s for s in self._frames}
        parent = specs.get(frame)
        T = np.asarray(T_frame_new, dtype=float)
        if parent is None:  # a link
            spec = FrameSpec(name, frame, T)
        else:
            spec = FrameSpec(name, parent.parent, parent.T_parent_frame @ T)
        model = pin.Model(self._model)
        base = model.frames[fid]
        model.addFrame(
            pin.Frame(
                name,
                base.parentJoint,
                fid,
                base.placement * pin.SE3(T),
                pin.FrameType.OP_FRAME,
            )
        )
        return RobotModel(model, (*self._frames, spec))

    def reduced(self, joint_names: Sequence[str]) -> RobotModel:
        """A model with only ``joint_names`` movable; every other joint locked at neutral.

        Frames are kept. For arms on independent branches of a fixed base (dual_panda) the
        reduced model's kinematics and dynamics are exact for the kept arm.

        Raises:
            SkillError: unknown joint name.
        """
        self.joint_index(joint_names)  # validates the names
        keep = set(joint_names)
        lock = [self._joint_ids[n] for n in self._joint_names if n not in keep]
        model = pin.buildReducedModel(self._model, lock, pin.neutral(self._model))
        return RobotModel(model, self._frames)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q), shape (nv, nv) [kg m^2 / kg]."""
        # crba fills the upper triangle of its buffer only; copy it out, then mirror the upper
        # triangle into the lower one (cheaper than two np.triu)
        M = np.array(pin.crba(self._model, self._data, self._check_q(q)))
        M[self._lower_rows, self._lower_cols] = M[self._lower_cols, self._lower_rows]
        return M

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, dq), (nv, nv): ``C @ dq`` is the Coriolis/centrifugal torque.

        Pinocchio's factorisation satisfies dM/dt = C + C^T (the property momentum observers use).
        """
        return np.array(
            pin.computeCoriolisMatrix(
                self._model, self._data, self._check_q(q), self._check_v(dq, "dq")
            )
        )

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity torque g(q) [N m / N] (the torque that holds the robot still)."""
        return np.array(pin.computeGeneralizedGravity(self._model, self._data, self._check_q(q)))

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Joint torque M ddq + C dq + g for the given motion (RNEA), no friction or armature."""
        return np.array(
            pin.rnea(
                self._model,
                self._data,
                self._check_q(q),
                self._check_v(dq, "dq"),
                self._check_v(ddq, "ddq"),
            )
        )
