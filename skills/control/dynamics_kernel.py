"""Rigid-body terms of a serial or branched chain of 1-DoF joints, compiled (numba).

:func:`servo_terms_into` computes what ``RobotModel.servo_terms`` gets from four pinocchio
calls (``crba``, ``computeCoriolisMatrix``, the frame's placement and its Jacobian), in one
compiled pass, so that a compiled servo step (``skills.control.hybrid_kernel``) can have them
without a Python call. Pinocchio stays the reference: the tests compare M, C, T, J and g with
pinocchio's on random states to ~1e-12.

Everything is in the world frame, spatial vectors ``[linear; angular]`` at the world origin:

- a revolute joint ``j`` with world axis ``a`` through ``p``: ``S_j = [p x a; a]``; a prismatic
  one ``S_j = [a; 0]``; the body's velocity ``v_k = sum_{j supports k} S_j dq_j``;
- ``dS_j/dt = v_j x S_j`` (the motion cross product: the axis is fixed in its body);
- the body's spatial inertia at the world origin, from its mass ``m``, centre of mass ``c`` and
  rotational inertia ``I_c`` about ``c`` (world axes):
  ``I v = [m (v + w x c); c x m (v + w x c) + I_c w]``;
- ``M = sum_k J_k^T I_k J_k`` (+ the armature on the diagonal, as pinocchio's ``crba``);
- ``C = sum_k J_k^T (I_k dJ_k + B_k J_k)`` with
  ``B(I, v) u = 1/2 (v x* (I u) - I (v x u) + u x* (I v))`` (Echeandia and Wensing 2021): the
  Coriolis matrix of the Christoffel symbols, which is pinocchio's ``computeCoriolisMatrix``
  (``dM/dt = C + C^T``);
- ``g = -sum_k J_k^T I_k [g_world; 0]`` (pinocchio's ``computeGeneralizedGravity``).

Loops run in index order without ``fastmath`` (IEEE arithmetic in a fixed order); results equal
pinocchio's to rounding, not bit for bit (pinocchio sums through composite inertias).
``cache=True`` as the other kernels.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from ambidex.errors import SkillError
from skills.control import dls_kernel
from skills.control.dls_kernel import forward_kinematics, frame_jacobian_into, frame_poses_into

if TYPE_CHECKING:  # the records only: this module needs no pinocchio
    from skills.kinematics.model import BodyInertias, KinematicTree


@njit(cache=True)
def _inertia_times(m: float, c: np.ndarray, Ic: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """``out = I u`` for the spatial inertia of mass ``m`` [kg], centre ``c`` [m] and world
    rotational inertia ``Ic`` about ``c`` [kg m^2], ``u = [v; w]`` at the world origin."""
    wx, wy, wz = u[3], u[4], u[5]
    # velocity of the centre of mass: v + w x c
    vx = u[0] + (wy * c[2] - wz * c[1])
    vy = u[1] + (wz * c[0] - wx * c[2])
    vz = u[2] + (wx * c[1] - wy * c[0])
    fx, fy, fz = m * vx, m * vy, m * vz
    out[0], out[1], out[2] = fx, fy, fz
    out[3] = (c[1] * fz - c[2] * fy) + (Ic[0, 0] * wx + Ic[0, 1] * wy + Ic[0, 2] * wz)
    out[4] = (c[2] * fx - c[0] * fz) + (Ic[1, 0] * wx + Ic[1, 1] * wy + Ic[1, 2] * wz)
    out[5] = (c[0] * fy - c[1] * fx) + (Ic[2, 0] * wx + Ic[2, 1] * wy + Ic[2, 2] * wz)


@njit(cache=True)
def _motion_cross(v: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """``out = v x u`` for motions ``[lin; ang]``: ``[w x u_lin + v_lin x u_ang; w x u_ang]``."""
    ax, ay, az = v[3], v[4], v[5]
    lx, ly, lz = v[0], v[1], v[2]
    out[0] = (ay * u[2] - az * u[1]) + (ly * u[5] - lz * u[4])
    out[1] = (az * u[0] - ax * u[2]) + (lz * u[3] - lx * u[5])
    out[2] = (ax * u[1] - ay * u[0]) + (lx * u[4] - ly * u[3])
    out[3] = ay * u[5] - az * u[4]
    out[4] = az * u[3] - ax * u[5]
    out[5] = ax * u[4] - ay * u[3]


@njit(cache=True)
def _force_cross_add(v: np.ndarray, f: np.ndarray, scale: float, out: np.ndarray) -> None:
    """``out += scale (v x* f)``, motion ``v = [lin; ang]``, force ``f = [force; moment]``:
    ``v x* f = [w x f; w x n + v_lin x f]``."""
    ax, ay, az = v[3], v[4], v[5]
    lx, ly, lz = v[0], v[1], v[2]
    out[0] += scale * (ay * f[2] - az * f[1])
    out[1] += scale * (az * f[0] - ax * f[2])
    out[2] += scale * (ax * f[1] - ay * f[0])
    out[3] += scale * ((ay * f[5] - az * f[4]) + (ly * f[2] - lz * f[1]))
    out[4] += scale * ((az * f[3] - ax * f[5]) + (lz * f[0] - lx * f[2]))
    out[5] += scale * ((ax * f[4] - ay * f[3]) + (lx * f[1] - ly * f[0]))


@njit(cache=True)
def _dot6(a: np.ndarray, b: np.ndarray) -> float:
    """``a . b`` of two 6-vectors, linear and angular halves summed apart (a fixed order)."""
    return (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) + (a[3] * b[3] + a[4] * b[4] + a[5] * b[5])


def work_size(nj: int) -> int:
    """Floats of :func:`servo_terms_into`'s scratch for ``nj`` joints."""
    return 42 * nj + 33


class PackedDynamics(NamedTuple):
    """A chain, its bodies and one frame packed into two flat arrays (:func:`pack`), so that a
    compiled servo step takes the whole model as three arguments (numba's dispatch costs per
    array argument; thirteen separate arrays cost more than the terms' arithmetic).

    Attributes:
        floats: placements, axes, masses, centres, inertias, armature, gravity, the frame's
            placement (:func:`unpack` reads them back as views).
        ints: nj, nv, parents, q_index, prismatic (0/1), the frame's joint, its ``moves`` row.
        work: the scratch of :func:`servo_terms_into`.
    """

    floats: np.ndarray
    ints: np.ndarray
    work: np.ndarray


def pack(tree: KinematicTree, inertias: BodyInertias, frame: int = 0) -> PackedDynamics:
    """``tree``'s joints, ``inertias`` and the tree's frame number ``frame`` as flat arrays.

    Raises:
        SkillError: ``frame`` out of range, or inertias of another number of joints.
    """
    nj = tree.parents.shape[0]
    nv = inertias.armature.shape[0]
    if not 0 <= frame < tree.frame_joints.shape[0]:
        raise SkillError(f"dynamics: frame {frame} not in the tree's {tree.frame_joints.shape[0]}")
    if inertias.masses.shape != (nj,):
        raise SkillError(f"dynamics: {inertias.masses.shape[0]} bodies for {nj} joints")
    floats = np.concatenate(
        [
            tree.placements.ravel(),
            tree.axes.ravel(),
            inertias.masses,
            inertias.coms.ravel(),
            inertias.rot_inertias.ravel(),
            inertias.armature,
            inertias.gravity,
            tree.frame_placements[frame].ravel(),
        ]
    ).astype(np.float64)
    ints = np.concatenate(
        [
            [nj, nv],
            tree.parents,
            tree.q_index,
            tree.prismatic.astype(np.int64),
            [tree.frame_joints[frame]],
            tree.moves[frame].astype(np.int64),
        ]
    ).astype(np.int64)
    return PackedDynamics(floats, ints, np.empty(work_size(nj)))


_DEPENDS = hashlib.sha256(Path(dls_kernel.__file__).read_bytes()).hexdigest()  # type: ignore[arg-type]
"""The source of the kinematics called below: numba's cache keys a function on its own file
only, so the hash enters :func:`servo_terms_into` and :func:`servo_terms_packed` as a closure
constant (part of their cache key): a changed ``dls_kernel`` recompiles them."""


def _build():  # type: ignore[no-untyped-def]
    depends = _DEPENDS  # the closure's only cell: callees are globals (a pickled dispatcher
    # in the closure would change the cache key every process)

    @njit(cache=True)
    def servo_terms_into(  # type: ignore[no-untyped-def]
        q: np.ndarray,
        dq: np.ndarray,
        parents: np.ndarray,
        placements: np.ndarray,
        axes: np.ndarray,
        prismatic: np.ndarray,
        q_index: np.ndarray,
        masses: np.ndarray,
        coms: np.ndarray,
        rot_inertias: np.ndarray,
        armature: np.ndarray,
        gravity: np.ndarray,
        frame_joint: np.ndarray,
        frame_placement: np.ndarray,
        frame_moves: np.ndarray,
        work: np.ndarray,
        M: np.ndarray,
        C: np.ndarray,
        T: np.ndarray,
        J: np.ndarray,
        g: np.ndarray,
        with_gravity: bool,
    ) -> None:
        """M (full, symmetric), C, the frame's pose T (4x4), its world-aligned Jacobian J (6, nv)
        and, when ``with_gravity``, g, at ``(q, dq)``, into the given arrays.

        Args:
            q, dq: joint positions [rad | m] and velocities (nv,), nq == nv.
            parents ... q_index: the chain (``skills.kinematics.model.KinematicTree``).
            masses (nj,) [kg], coms (nj, 3) [m], rot_inertias (nj, 3, 3) [kg m^2]: each joint's
                body in the joint's frame (pinocchio's ``model.inertias``: mass, lever, inertia
                about the centre of mass).
            armature: (nv,) added to M's diagonal [kg m^2 | kg].
            gravity: (3,) the gravity acceleration, world axes [m/s^2].
            frame_joint, frame_placement, frame_moves: one frame (``KinematicTree``'s
                ``frame_joints``, ``frame_placements``, ``moves`` with one row).
            work: scratch of :func:`work_size` floats for ``nj`` joints.
        """
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            with_gravity = False
        nj = parents.shape[0]
        nv = dq.shape[0]
        # scratch views: joint rotations and origins, S, dS, body velocities, body inertia data
        o = 0
        R = work[o : o + 9 * nj].reshape((nj, 3, 3))
        o += 9 * nj
        p = work[o : o + 3 * nj].reshape((nj, 3))
        o += 3 * nj
        S = work[o : o + 6 * nj].reshape((nj, 6))
        o += 6 * nj
        dS = work[o : o + 6 * nj].reshape((nj, 6))
        o += 6 * nj
        V = work[o : o + 6 * nj].reshape((nj, 6))
        o += 6 * nj
        cw = work[o : o + 3 * nj].reshape((nj, 3))
        o += 3 * nj
        Iw = work[o : o + 9 * nj].reshape((nj, 3, 3))
        o += 9 * nj
        Iv = work[o : o + 6]
        IS = work[o + 6 : o + 12]
        F = work[o + 12 : o + 18]
        X = work[o + 18 : o + 24]
        Y = work[o + 24 : o + 30]
        forward_kinematics(q, parents, placements, axes, prismatic, q_index, R, p)
        for j in range(nj):
            ux, uy, uz = axes[j, 0], axes[j, 1], axes[j, 2]
            ax = R[j, 0, 0] * ux + R[j, 0, 1] * uy + R[j, 0, 2] * uz
            ay = R[j, 1, 0] * ux + R[j, 1, 1] * uy + R[j, 1, 2] * uz
            az = R[j, 2, 0] * ux + R[j, 2, 1] * uy + R[j, 2, 2] * uz
            if prismatic[j]:
                S[j, 0], S[j, 1], S[j, 2] = ax, ay, az
                S[j, 3], S[j, 4], S[j, 5] = 0.0, 0.0, 0.0
            else:
                px, py, pz = p[j, 0], p[j, 1], p[j, 2]
                S[j, 0], S[j, 1], S[j, 2] = py * az - pz * ay, pz * ax - px * az, px * ay - py * ax
                S[j, 3], S[j, 4], S[j, 5] = ax, ay, az
            x = dq[q_index[j]]
            par = parents[j]
            for r in range(6):
                V[j, r] = (0.0 if par < 0 else V[par, r]) + S[j, r] * x
            _motion_cross(V[j], S[j], dS[j])
            # the body's centre and rotational inertia in world axes
            for r in range(3):
                cw[j, r] = p[j, r] + (
                    R[j, r, 0] * coms[j, 0] + R[j, r, 1] * coms[j, 1] + R[j, r, 2] * coms[j, 2]
                )
            Ic = rot_inertias[j]
            for r in range(3):
                for c in range(3):
                    acc = 0.0
                    for a in range(3):
                        acc += R[j, r, a] * (
                            Ic[a, 0] * R[j, c, 0] + Ic[a, 1] * R[j, c, 1] + Ic[a, 2] * R[j, c, 2]
                        )
                    Iw[j, r, c] = acc
        M[:, :] = 0.0
        C[:, :] = 0.0
        if with_gravity:
            g[:] = 0.0
        for k in range(nj):
            m = masses[k]
            ck = cw[k]
            Ik = Iw[k]
            vk = V[k]
            _inertia_times(m, ck, Ik, vk, Iv)
            if with_gravity:  # g -= J_k^T I_k [g_world; 0]
                for r in range(6):
                    X[r] = gravity[r] if r < 3 else 0.0
                _inertia_times(m, ck, Ik, X, Y)
                r_j = k
                while r_j >= 0:
                    g[q_index[r_j]] -= _dot6(S[r_j], Y)
                    r_j = parents[r_j]
            c_j = k
            while c_j >= 0:  # the joints supporting body k, as columns
                col = q_index[c_j]
                Sc = S[c_j]
                _inertia_times(m, ck, Ik, Sc, IS)
                # F = I dS_c + B S_c,  B S_c = 1/2 (v x* (I S_c) - I (v x S_c) + S_c x* (I v))
                _inertia_times(m, ck, Ik, dS[c_j], F)
                _motion_cross(vk, Sc, X)
                _inertia_times(m, ck, Ik, X, Y)
                for r in range(6):
                    F[r] -= 0.5 * Y[r]
                _force_cross_add(vk, IS, 0.5, F)
                _force_cross_add(Sc, Iv, 0.5, F)
                r_j = k
                while r_j >= 0:  # ... and as rows
                    row = q_index[r_j]
                    C[row, col] += _dot6(S[r_j], F)
                    if row <= col:
                        M[row, col] += _dot6(S[r_j], IS)
                    r_j = parents[r_j]
                c_j = parents[c_j]
        for i in range(nv):
            M[i, i] += armature[i]
            for c in range(i + 1, nv):
                M[c, i] = M[i, c]
        frame_poses_into(R, p, frame_joint, frame_placement, T.reshape((1, 4, 4)))
        origin = work[o + 30 : o + 33]
        origin[0], origin[1], origin[2] = T[0, 3], T[1, 3], T[2, 3]
        frame_jacobian_into(R, p, axes, prismatic, q_index, frame_moves[0], origin, J)

    @njit(cache=True)
    def servo_terms_packed(  # type: ignore[no-untyped-def]
        q: np.ndarray,
        dq: np.ndarray,
        floats: np.ndarray,
        ints: np.ndarray,
        work: np.ndarray,
        M: np.ndarray,
        C: np.ndarray,
        T: np.ndarray,
        J: np.ndarray,
        g: np.ndarray,
        with_gravity: bool,
    ) -> None:
        """:func:`servo_terms_into` on a :class:`PackedDynamics` (its three arrays)."""
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            with_gravity = False
        nj, nv = ints[0], ints[1]
        o = 0
        placements = floats[o : o + 12 * nj].reshape((nj, 3, 4))
        o += 12 * nj
        axes = floats[o : o + 3 * nj].reshape((nj, 3))
        o += 3 * nj
        masses = floats[o : o + nj]
        o += nj
        coms = floats[o : o + 3 * nj].reshape((nj, 3))
        o += 3 * nj
        rot_inertias = floats[o : o + 9 * nj].reshape((nj, 3, 3))
        o += 9 * nj
        armature = floats[o : o + nv]
        o += nv
        gravity = floats[o : o + 3]
        o += 3
        frame_placement = floats[o : o + 12].reshape((1, 3, 4))
        parents = ints[2 : 2 + nj]
        q_index = ints[2 + nj : 2 + 2 * nj]
        prismatic = ints[2 + 2 * nj : 2 + 3 * nj] != 0
        frame_joint = ints[2 + 3 * nj : 3 + 3 * nj]
        moves = (ints[3 + 3 * nj : 3 + 4 * nj] != 0).reshape((1, nj))
        servo_terms_into(
            q, dq, parents, placements, axes, prismatic, q_index, masses, coms, rot_inertias,
            armature, gravity, frame_joint, frame_placement, moves, work, M, C, T, J, g,
            with_gravity,
        )  # fmt: skip

    return servo_terms_into, servo_terms_packed


servo_terms_into, servo_terms_packed = _build()


def chain_for_warm_up(n: int) -> PackedDynamics:
    """A packed chain of ``n`` unit bodies on z-axis revolute joints (no pinocchio): the
    argument types a servo step passes, for loading the compiled functions ahead of it."""
    placements = np.zeros((n, 3, 4))
    placements[:, :, :3] = np.eye(3)
    placements[1:, 2, 3] = 0.1
    from skills.kinematics.model import BodyInertias, KinematicTree

    tree = KinematicTree(
        np.arange(-1, n - 1, dtype=np.int64), placements, np.tile([0.0, 0.0, 1.0], (n, 1)),
        np.zeros(n, dtype=np.bool_), np.arange(n, dtype=np.int64),
        np.array([n - 1], dtype=np.int64), placements[:1].copy(), np.ones((1, n), dtype=np.bool_),
    )  # fmt: skip
    inertias = BodyInertias(
        np.ones(n), np.full((n, 3), 0.01), np.tile(np.eye(3) * 0.01, (n, 1, 1)), np.zeros(n),
        np.array([0.0, 0.0, -9.81]),
    )  # fmt: skip
    return pack(tree, inertias)
