"""Grasp matrix of a rigidly held object (Kruse et al., eq. 7).

For grippers at positions ``p_i`` holding an object with origin ``p_b``, ``r_i = p_i - p_b`` and::

    G_i = [[I, 0], [[r_i]x, I]]          (6 x 6: gripper wrench at p_i -> object wrench at p_b)
    G   = [G_1 ... G_k]                  (6 x 6k)

``G^T`` maps the object's twist ``(v_b, omega_b)`` to the grippers' twists
``(v_b + omega_b x r_i, omega_b)``: this is how the held-box task error is expressed for the
grippers. Twists and wrenches are (linear, angular) in world axes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skills.control.orientation import skew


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
