"""Models shared by the control-skill tests: the real robot descriptions, built once."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.descriptions.panda import dual_panda
from drivers.descriptions.torso_dual_arm import torso_dual_arm
from skills.kinematics.model import RobotModel


@pytest.fixture(scope="session")
def torso_model() -> RobotModel:
    return torso_dual_arm().robot_model()


@pytest.fixture(scope="session")
def torso_home(torso_model: RobotModel) -> np.ndarray:
    home = torso_dual_arm().q_home
    return np.array([home[n] for n in torso_model.joint_names])


@pytest.fixture(scope="session")
def panda_arm() -> tuple[RobotModel, tuple[str, ...], np.ndarray]:
    d = dual_panda()
    model = d.arm_model("left")
    names = d.arms["left"]
    return model, names, np.array([d.q_home[n] for n in names])
