"""Perception tests render with MuJoCo's CPU renderer: select it before anything imports mujoco."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
