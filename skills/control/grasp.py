"""Grasp matrix of a rigidly held object (Kruse et al., eq. 7).

For grippers at positions ``p_i`` holding an object with origin ``p_b``, ``r_i = p_i - p_b`` and::

    G_i = [[I, 0], [[r_i]x, I]]          (6 x 6: gripper wrench at p_i -> object wrench at p_b)
    G   = [G_1 ... G_k]                  (6 x 6k)

``G^T`` maps the object's twist ``(v_b, omega_b)`` to the grippers' twists
``(v_b + omega_b x r_i, omega_b)``: this is how the held-box task error is expressed for the
grippers. Twists and wrenches are (linear, angular) in world axes. Without an object estimate,
:func:`palm_midpoint_frame` gives the frame a two-palm grasp implies.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ambidex.errors import SkillError
from skills.control.orientation import skew

UP_WORLD = np.array([0.0, 0.0, 1.0])


def grasp_matrix(p_object: np.ndarray, p_grippers: Sequence[np.ndarray]) -> np.ndarray:
    """``G`` (6 x 6k) for grippers at ``p_grippers`` holding an object at ``p_object`` [m]."""
    blocks = []
    for p in p_grippers:
        Gi = np.eye(6)
        Gi[3:, :3] = skew(np.asarray(p, dtype=float) - np.asarray(p_object, dtype=float))
        blocks.append(Gi)
    return np.hstack(blocks)


def gripper_errors_from_object(G: np.ndarray, object_error: np.ndarray) -> np.ndarray:
    """Stacked gripper task errors ``G^T e_b`` (6k,) for an object pose error ``e_b`` (6,)."""
    return G.T @ np.asarray(object_error, dtype=float)


def palm_midpoint_frame(p_world_left_m: np.ndarray, p_world_right_m: np.ndarray) -> np.ndarray:
    """An object frame (4x4) at the palms' midpoint: y from the right palm to the left one, z
    as close to world up as y allows, x = y x z.

    Raises:
        SkillError: the palms coincide, or the line between them is vertical.
    """
    p_l, p_r = np.asarray(p_world_left_m, dtype=float), np.asarray(p_world_right_m, dtype=float)
    d = p_l - p_r
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        raise SkillError(f"palm frame: the palms coincide at {np.round(p_l, 4).tolist()} m")
    y = d / n
    z = UP_WORLD - y[2] * y
    nz = float(np.linalg.norm(z))
    if nz < 1e-9:
        raise SkillError(f"palm frame: the palm line {np.round(y, 4).tolist()} is vertical")
    z /= nz
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = np.cross(y, z), y, z, 0.5 * (p_l + p_r)
    return T
