"""Test-suite-wide settings: headless rendering and deterministic property tests."""

import os

from hypothesis import settings

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

# Property tests draw the same examples on every run, so CI never turns red on a lucky draw;
# run `pytest --hypothesis-profile=explore` to search new examples locally.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
