"""Kinematics and dynamics models (pinocchio) built from the robot descriptions."""

from skills.kinematics.model import FrameSpec, RobotModel

__all__ = ["FrameSpec", "RobotModel"]
