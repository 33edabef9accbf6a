"""Wrap-grasp hand poses for a multi-finger hand from a ranked antipodal pair (system C).

The ranked grasp (``skills.perception.grasp_points``) gives the contact pair on the object's
cutting plane, the object's main axis and an approach from the camera's side. An eye-to-hand
camera stands across the table from the arm, so that approach would have the palm face the
robot; and its frame puts the fingers along the main axis, which for the Allegro-like hand is a
hook on one face rather than a wrap. The wrap pose used here:

- centre: the point of the main axis at the pair's height (the pair's midpoint projected onto
  the axis line through the centroid), so the palm faces the object's middle;
- approach ``z``: perpendicular to the main axis, on the robot's side of the object; with
  ``approach="pair"`` also perpendicular to the pair's line (the ranked approach, flipped when it
  points towards the robot), with ``approach="robot"`` from the robot point towards the axis
  (for an object symmetric about its axis, such as a can, every side offers the same pair and
  this is the side the arm reaches best);
- fingers ``x``: perpendicular to the main axis and the approach, so the fingers curl around
  the object in its cutting plane; of the two choices, the one towards ``fingers_hint`` (by
  default the robot's left of the approach, which the right hand reaches without a wrist flip);
- ``y = z x x``.

The pre-grasp and approach poses are the grasp pose moved back along ``z``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ambidex.errors import SkillError

UP_WORLD = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class HandGrasp:
    """Hand poses of one wrap grasp (4x4 each, the hand's grasp frame in the world) [m].

    Attributes:
        T_world_grasp: the grasp pose (z approach, x fingers).
        T_world_approach: ``approach_m`` back along the approach, where the operator corrects.
        T_world_pregrasp: ``pregrasp_m`` back along the approach.
    """

    T_world_grasp: np.ndarray
    T_world_approach: np.ndarray
    T_world_pregrasp: np.ndarray


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-9:
        raise SkillError(f"wrap grasp: {what} is degenerate: {np.round(v, 4).tolist()}")
    return v / n


def backed_off(T_world_grasp: np.ndarray, distance_m: float) -> np.ndarray:
    """The grasp pose moved ``distance_m`` back along its approach (z) axis."""
    T = np.array(T_world_grasp, dtype=float, copy=True)
    T[:3, 3] -= distance_m * T[:3, 2]
    return T


def wrap_grasp(
    T_world_ranked: np.ndarray,
    centroid_m: np.ndarray,
    axis: np.ndarray,
    robot_point_m: np.ndarray,
    pregrasp_m: float = 0.10,
    approach_m: float = 0.05,
    fingers_hint: np.ndarray | None = None,
    approach: Literal["pair", "robot"] = "pair",
) -> HandGrasp:
    """The wrap-grasp poses for a ranked grasp (see the module docstring).

    Args:
        T_world_ranked: the ranked grasp frame (origin between the contacts, y along the pair,
            z the camera-side approach) [m].
        centroid_m: a point on the object's main axis (3,) [m].
        axis: the object's main axis (3,), either sign.
        robot_point_m: a point on the robot's side (e.g. the arm's base) (3,) [m].
        pregrasp_m: pre-grasp distance back along the approach [m] (paper: 10 cm).
        approach_m: distance of the approach pose back along the approach [m].
        fingers_hint: preferred finger direction (3,); None: the robot's left of the approach.
        approach: perpendicular to the pair's line (``pair``) or from the robot (``robot``).

    Raises:
        SkillError: the approach is degenerate (pair line along the axis, robot point on the
            axis), or distances are negative.
    """
    if pregrasp_m < 0 or approach_m < 0:
        raise SkillError(
            f"wrap grasp: need pregrasp_m >= 0 and approach_m >= 0 [m], got "
            f"{pregrasp_m}, {approach_m}"
        )
    T = np.asarray(T_world_ranked, dtype=float)
    a = _unit(np.asarray(axis, dtype=float), "main axis")
    c = np.asarray(centroid_m, dtype=float)
    centre = c + a * float((T[:3, 3] - c) @ a)
    towards = centre - np.asarray(robot_point_m, dtype=float)
    if approach == "robot":
        z = _unit(towards - a * float(towards @ a), "approach (robot point on the main axis)")
    else:
        z = _unit(np.cross(a, T[:3, 1]), "approach (pair line along the main axis)")
    if z @ towards < 0:
        z = -z
    x = _unit(np.cross(a, z), "finger direction")
    hint = np.cross(UP_WORLD, z) if fingers_hint is None else np.asarray(fingers_hint, float)
    if float(x @ hint) < 0 or (abs(float(x @ hint)) < 1e-6 and float(x @ UP_WORLD) < 0):
        x = -x
    G = np.eye(4)
    G[:3, 0], G[:3, 1], G[:3, 2], G[:3, 3] = x, np.cross(z, x), z, centre
    return HandGrasp(G, backed_off(G, approach_m), backed_off(G, pregrasp_m))
