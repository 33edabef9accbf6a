"""MuJoCo implementation of the driver interfaces: scenes, worlds, arms, grippers, cameras, faults.

Importing this package selects the CPU renderer (``MUJOCO_GL=osmesa``) when no display and no
other backend is configured, before anything imports ``mujoco``.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "osmesa"
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
