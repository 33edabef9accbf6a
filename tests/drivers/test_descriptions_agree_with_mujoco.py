"""Pinocchio models of the descriptions agree with MuJoCo compiled from the same URDF.

FK of every named frame vs MuJoCo site poses (1e-6 m, 1e-6 rad, 100 random configurations),
and for dual_panda the inverse dynamics vs ``mj_inverse``. In the dynamics comparison MuJoCo's
constraints (contacts, joint limits, frictionloss) are disabled and its joint damping (0.003
N m s/rad from the URDF) is added to pinocchio's RNEA; armature is checked to be zero.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from drivers.descriptions import Description
from drivers.descriptions.allegro import arm_hand
from drivers.descriptions.panda import dual_panda
from drivers.descriptions.torso_dual_arm import torso_dual_arm
from drivers.mujoco.urdf_loader import description_to_mjspec
from skills.kinematics.model import RobotModel

N_CONFIGS = 100


_BUILDERS = {"dual_panda": dual_panda, "arm_hand": arm_hand, "torso_dual_arm": torso_dual_arm}


class _Pair:
    """A description compiled both ways, with the qpos / dof addresses of the pinocchio joints."""

    def __init__(self, desc: Description) -> None:
        self.desc = desc
        self.model = RobotModel.from_urdf(desc.urdf, desc.frames)
        self.mj = description_to_mjspec(desc).compile()
        self.data = mujoco.MjData(self.mj)
        ids = [self.mj.joint(name).id for name in self.model.joint_names]
        self.qadr = self.mj.jnt_qposadr[ids]
        self.vadr = self.mj.jnt_dofadr[ids]

    def set_q(self, q: np.ndarray) -> None:
        self.data.qpos[:] = 0.0
        self.data.qpos[self.qadr] = q


@pytest.fixture(scope="module", params=list(_BUILDERS))
def pair(request: pytest.FixtureRequest) -> _Pair:
    return _Pair(_BUILDERS[request.param]())


def test_mujoco_has_exactly_the_pinocchio_joints_and_a_site_per_frame(pair: _Pair) -> None:
    mj_joints = {pair.mj.joint(i).name for i in range(pair.mj.njnt)}
    assert mj_joints == set(pair.model.joint_names)
    assert pair.mj.nq == pair.model.nq
    for name in pair.desc.frame_names:
        assert pair.mj.site(name).bodyid == pair.mj.body(pair.desc.frame(name).parent).id


def test_frame_poses_agree_with_mujoco_sites_over_random_configurations(pair: _Pair) -> None:
    rng = np.random.default_rng(11)
    worst_p = worst_r = 0.0
    for _ in range(N_CONFIGS):
        q = rng.uniform(pair.model.q_min, pair.model.q_max)
        pair.set_q(q)
        mujoco.mj_kinematics(pair.mj, pair.data)
        poses = pair.model.frame_poses(q, pair.desc.frame_names)
        for name, T in zip(pair.desc.frame_names, poses, strict=True):
            site = pair.data.site(name)
            worst_p = max(worst_p, float(np.abs(T[:3, 3] - site.xpos).max()))
            R_err = T[:3, :3].T @ site.xmat.reshape(3, 3)
            worst_r = max(worst_r, float(np.linalg.norm(pin.log3(R_err))))
    assert worst_p < 1e-6, f"worst position error {worst_p} m"
    assert worst_r < 1e-6, f"worst rotation error {worst_r} rad"


def test_home_pose_has_no_contacts_in_mujoco(pair: _Pair) -> None:
    q = np.array([pair.desc.q_home[n] for n in pair.model.joint_names])
    pair.set_q(q)
    mujoco.mj_forward(pair.mj, pair.data)
    touching = [
        (
            pair.mj.body(int(pair.mj.geom_bodyid[c.geom1])).name,
            pair.mj.body(int(pair.mj.geom_bodyid[c.geom2])).name,
        )
        for c in pair.data.contact[: pair.data.ncon]
    ]
    assert touching == []


def test_link_masses_agree_with_mujoco(pair: _Pair) -> None:
    pin_mass = sum(
        pair.model.pin_model.inertias[i].mass for i in range(pair.model.pin_model.njoints)
    )
    assert float(pair.mj.body_mass.sum()) == pytest.approx(pin_mass, rel=1e-9)


@pytest.fixture(scope="module")
def panda_pair() -> _Pair:
    p = _Pair(dual_panda())
    p.mj.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return p


def assert_rnea_matches_mj_inverse(p: _Pair, damping: np.ndarray, configs: int, seed: int) -> None:
    """RNEA plus URDF damping equals MuJoCo's inverse dynamics at random states (constraints off).

    ``qfrc_inverse = M ddq + bias - passive`` with ``passive = -damping * dq``.
    """
    rng = np.random.default_rng(seed)
    for _ in range(configs):
        q = rng.uniform(p.model.q_min, p.model.q_max)
        dq = rng.uniform(-p.model.dq_max, p.model.dq_max)
        ddq = rng.normal(scale=5.0, size=p.model.nv)
        p.set_q(q)
        p.data.qvel[:] = 0.0
        p.data.qacc[:] = 0.0
        p.data.qvel[p.vadr] = dq
        p.data.qacc[p.vadr] = ddq
        mujoco.mj_inverse(p.mj, p.data)
        expected = p.model.inverse_dynamics(q, dq, ddq) + damping * dq
        np.testing.assert_allclose(p.data.qfrc_inverse[p.vadr], expected, rtol=1e-7, atol=1e-7)


def test_dual_panda_inverse_dynamics_agrees_with_mj_inverse(panda_pair: _Pair) -> None:
    p = panda_pair
    assert np.all(p.mj.dof_armature == 0.0)
    damping = p.mj.dof_damping[p.vadr]
    np.testing.assert_allclose(damping, 0.003)  # the URDF's <dynamics damping>
    assert_rnea_matches_mj_inverse(p, damping, N_CONFIGS, seed=12)


def test_dual_panda_mass_matrix_and_gravity_agree_with_mujoco(panda_pair: _Pair) -> None:
    p = panda_pair
    rng = np.random.default_rng(13)
    M = np.zeros((p.mj.nv, p.mj.nv))
    for _ in range(10):
        q = rng.uniform(p.model.q_min, p.model.q_max)
        p.set_q(q)
        p.data.qvel[:] = 0.0
        mujoco.mj_forward(p.mj, p.data)
        mujoco.mj_fullM(p.mj, p.data, M)
        np.testing.assert_allclose(M[np.ix_(p.vadr, p.vadr)], p.model.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(p.data.qfrc_bias[p.vadr], p.model.gravity(q), atol=1e-8)


def test_arm_hand_mass_matrix_agrees_with_mujoco_after_inertia_balancing() -> None:
    p = _Pair(arm_hand())
    rng = np.random.default_rng(14)
    M = np.zeros((p.mj.nv, p.mj.nv))
    for _ in range(10):
        q = rng.uniform(p.model.q_min, p.model.q_max)
        p.set_q(q)
        mujoco.mj_forward(p.mj, p.data)
        mujoco.mj_fullM(p.mj, p.data, M)
        np.testing.assert_allclose(M[np.ix_(p.vadr, p.vadr)], p.model.mass_matrix(q), atol=1e-9)


def _urdf_damping(desc: Description, joints: tuple[str, ...]) -> np.ndarray:
    by_name = {j.get("name"): j for j in ET.fromstring(desc.urdf).iter("joint")}
    out = []
    for name in joints:
        dyn = by_name[name].find("dynamics")
        out.append(0.0 if dyn is None else float(dyn.get("damping", "0")))
    return np.array(out)


def test_inverse_dynamics_agrees_with_mj_inverse_for_every_description(pair: _Pair) -> None:
    """Constraints off for the comparison; URDF damping added to RNEA; no armature."""
    p = pair
    assert np.all(p.mj.dof_armature == 0.0)
    damping = _urdf_damping(p.desc, p.model.joint_names)
    np.testing.assert_allclose(p.mj.dof_damping[p.vadr], damping)
    saved = p.mj.opt.disableflags
    p.mj.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    try:
        assert_rnea_matches_mj_inverse(p, damping, 20, seed=15)
    finally:
        p.mj.opt.disableflags = saved
