"""World poses ``[x, y, z, qw, qx, qy, qz]`` of a chain's frames and of rotation matrices,
compiled (numba): what ``pin.framesForwardKinematics`` and ``pin.SE3ToXYZQUAT`` per frame give,
in one call.

The robot recording (``executive/robot_state.py``) samples every link of the robot 50 times a
second; through pinocchio that is one kinematics call and then one ``SE3ToXYZQUAT`` Python call
per link. :func:`frame_poses_wxyz_into` does the same in one compiled call on the chain
representation of the compiled controllers (:class:`skills.kinematics.model.KinematicTree`, its
forward kinematics ``skills.control.dls_kernel.forward_kinematics``), and
:func:`rotation_poses_wxyz_into` writes poses given as rotation matrices and positions (the
objects' true poses) the same way.

The quaternion is pinocchio's (``pinocchio/math/quaternion.hxx``, ``assignQuaternion``, which is
Eigen's): from the trace when it is positive (then ``qw > 0``), else from the largest diagonal
entry ``i`` (then ``q_i > 0`` and ``qw`` takes either sign), the same float operations in the same
order, no normalisation. On the same matrix it is pinocchio's bit for bit. The link matrices
come from this module's kinematics, whose sums run in index order where pinocchio's composes
SE3s its own way: positions and quaternions agree with pinocchio's to rounding (~1e-16; the
tests compare them on random configurations of every robot to 1e-12), not bit for bit.

No ``fastmath``; ``cache=True``, keyed also on the source of ``dls_kernel`` (its kinematics are
compiled into these functions; ``ambidex.kernel_sources``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numba import njit

from ambidex.errors import SkillError
from ambidex.kernel_sources import sources_hash
from skills.control import dls_kernel
from skills.control.dls_kernel import forward_kinematics, frame_poses_into

if TYPE_CHECKING:  # the record only: this module needs no pinocchio
    from skills.kinematics.model import KinematicTree


class PackedFrames(NamedTuple):
    """A :class:`KinematicTree`'s joints and frames in two flat arrays (:func:`pack_frames`), so
    that one compiled call takes the whole chain as three arguments (numba's dispatch costs per
    array argument).

    Attributes:
        floats: joint placements (nj, 3, 4), joint axes (nj, 3), frame placements (nf, 3, 4).
        ints: nj, nf, parents (nj), q_index (nj), prismatic 0/1 (nj), frame joints (nf).
        work: scratch of the joints' world rotations (nj, 3, 3) and origins (nj, 3).
    """

    floats: np.ndarray
    ints: np.ndarray
    work: np.ndarray


def pack_frames(tree: KinematicTree) -> PackedFrames:
    """``tree``'s joints and all of its frames as flat arrays.

    Raises:
        SkillError: the tree's arrays disagree in their number of joints.
    """
    nj = tree.parents.shape[0]
    nf = tree.frame_joints.shape[0]
    shapes = (tree.placements.shape, tree.axes.shape, tree.q_index.shape, tree.prismatic.shape)
    if shapes != ((nj, 3, 4), (nj, 3), (nj,), (nj,)) or tree.frame_placements.shape != (nf, 3, 4):
        raise SkillError(f"link poses: a kinematic tree of {nj} joints with shapes {shapes}")
    floats = np.concatenate(
        [tree.placements.ravel(), tree.axes.ravel(), tree.frame_placements.ravel()]
    ).astype(np.float64)
    ints = np.concatenate(
        [[nj, nf], tree.parents, tree.q_index, tree.prismatic.astype(np.int64), tree.frame_joints]
    ).astype(np.int64)
    return PackedFrames(floats, ints, np.empty(12 * nj))


@njit(cache=True)
def _quaternion_into(
    r00: float,
    r01: float,
    r02: float,
    r10: float,
    r11: float,
    r12: float,
    r20: float,
    r21: float,
    r22: float,
    out: np.ndarray,
    at: int,
) -> None:  # pragma: no cover - compiled; tests compare it with pinocchio's
    """``out[at:at + 4] = [qw, qx, qy, qz]`` of a rotation matrix, as pinocchio's
    ``assignQuaternion`` (Eigen's algorithm, its float operations in its order)."""
    t = r00 + (r11 + r22)  # Eigen's trace() sums so (measured: the other orders differ)
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        out[at] = 0.5 * t
        t = 0.5 / t
        out[at + 1] = (r21 - r12) * t
        out[at + 2] = (r02 - r20) * t
        out[at + 3] = (r10 - r01) * t
        return
    i = 0
    if r11 > r00:
        i = 1
    if r22 > (r11 if i == 1 else r00):
        i = 2
    if i == 0:  # (i, j, k) = (0, 1, 2)
        t = math.sqrt(r00 - r11 - r22 + 1.0)
        out[at + 1] = 0.5 * t
        t = 0.5 / t
        out[at] = (r21 - r12) * t
        out[at + 2] = (r10 + r01) * t
        out[at + 3] = (r20 + r02) * t
    elif i == 1:  # (1, 2, 0)
        t = math.sqrt(r11 - r22 - r00 + 1.0)
        out[at + 2] = 0.5 * t
        t = 0.5 / t
        out[at] = (r02 - r20) * t
        out[at + 3] = (r21 + r12) * t
        out[at + 1] = (r01 + r10) * t
    else:  # (2, 0, 1)
        t = math.sqrt(r22 - r00 - r11 + 1.0)
        out[at + 3] = 0.5 * t
        t = 0.5 / t
        out[at] = (r10 - r01) * t
        out[at + 1] = (r02 + r20) * t
        out[at + 2] = (r12 + r21) * t


@njit(cache=True)
def rotation_poses_wxyz_into(
    rotations: np.ndarray, positions: np.ndarray, rows: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled; tests compare it with pinocchio's
    """``[x, y, z, qw, qx, qy, qz]`` of the poses ``rows`` of ``rotations`` ((n, 9), row-major
    3x3) and ``positions`` ((n, 3)) into ``out`` ((len(rows), 7), in ``rows`` order)."""
    for k in range(rows.shape[0]):
        r = rows[k]
        o = out[k]
        o[0], o[1], o[2] = positions[r, 0], positions[r, 1], positions[r, 2]
        m = rotations[r]
        _quaternion_into(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], o, 3)


def _build() -> Any:  # the closure's only cell is the callees' hash
    depends = sources_hash(dls_kernel)

    @njit(cache=True)
    def frame_poses_wxyz_into(
        q: np.ndarray, floats: np.ndarray, ints: np.ndarray, work: np.ndarray, out: np.ndarray
    ) -> None:  # pragma: no cover - compiled; tests compare it with pinocchio's
        """Every frame's world pose ``[x, y, z, qw, qx, qy, qz]`` [m] at ``q`` into ``out``
        ((nf, 7), the tree's frame order), for a :class:`PackedFrames` (its three arrays).

        ``T_world_frame = T_world_joint placement`` by ``dls_kernel.frame_poses_into`` (a frame
        of joint -1 is fixed in the world), then each frame's quaternion.
        """
        nj, nf = ints[0], ints[1]
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            nf = 0
        placements = floats[: 12 * nj].reshape((nj, 3, 4))
        axes = floats[12 * nj : 15 * nj].reshape((nj, 3))
        frame_placements = floats[15 * nj : 15 * nj + 12 * nf].reshape((nf, 3, 4))
        parents = ints[2 : 2 + nj]
        q_index = ints[2 + nj : 2 + 2 * nj]
        prismatic = ints[2 + 2 * nj : 2 + 3 * nj] != 0
        frame_joints = ints[2 + 3 * nj : 2 + 3 * nj + nf]
        R = work[: 9 * nj].reshape((nj, 3, 3))
        p = work[9 * nj : 12 * nj].reshape((nj, 3))
        forward_kinematics(q, parents, placements, axes, prismatic, q_index, R, p)
        poses = np.empty((nf, 4, 4))
        frame_poses_into(R, p, frame_joints, frame_placements, poses)
        for f in range(nf):
            T = poses[f]
            row = out[f]
            row[0], row[1], row[2] = T[0, 3], T[1, 3], T[2, 3]
            _quaternion_into(
                T[0, 0], T[0, 1], T[0, 2], T[1, 0], T[1, 1], T[1, 2], T[2, 0], T[2, 1], T[2, 2],
                row, 3,
            )  # fmt: skip

    return frame_poses_wxyz_into


frame_poses_wxyz_into = _build()


def warm_up() -> None:
    """Load (or compile) the functions now, on a one-joint chain, not in a run's first tick."""
    floats = np.zeros(12 + 3 + 12)
    floats[[0, 5, 10]] = 1.0
    floats[14] = 1.0  # the axis z
    floats[[15, 20, 25]] = 1.0
    ints = np.array([1, 1, -1, 0, 0, 0], dtype=np.int64)
    out = np.empty((1, 7))
    frame_poses_wxyz_into(np.zeros(1), floats, ints, np.empty(12), out)
    rotation_poses_wxyz_into(np.eye(3).reshape(1, 9), np.zeros((1, 3)), np.zeros(1, np.int64), out)


warm_up()  # at import: a sweep's warm server imports this module once for all its trials
