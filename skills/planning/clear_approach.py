"""A collision-free reach to a wrap grasp among perceived obstacles: the approach side and a via
pose above the pre-grasp (system C).

The straight reach from the hand's start to the pre-grasp, and the approach from there, sweep the
hand (palm and open fingers) and the wrist (``panda_link6``/``panda_link7``, beside the palm on
the Allegro mount) through the space in front of the object, where the distractors stand. The
plan:

1. **Approach side and height.** An object symmetric about its main axis (the can) offers the
   same wrap grasp from every side, so the grasp, approach and pre-grasp poses may be turned
   about the axis by a yaw (0, +step, -step, ... up to ``max_yaw_rad``: the arm reaches around
   the object only so far) and moved up it (``raise_step_m`` steps, at most ``max_raise_m`` and
   ``min_grip_m`` below the object's top: above box-high distractors the open fingers pass over
   them). Candidates are tried by cost (a 1 cm raise costs ``raise_cost_rad_per_cm`` of turn,
   10 deg); the first whose path keeps every obstacle point at least ``margin_m`` outside the
   boxes of the hand's and wrist's parts (and, at the grasp, of what the closing fingers sweep)
   along the approach and along the reach (step 2) is taken; when none is, the one whose
   smallest clearance along both is largest (``clear`` False).
2. **Via poses.** For every candidate: when the direct reach from the hand's start to the
   pre-grasp is not clear, it first rises from where the hand is (``T_world_rise``: straight
   up, orientation kept) to the height of ``T_world_above``, the pre-grasp raised so the boxes'
   lowest corner clears the highest obstacle point by ``margin_m`` (at least ``min_lift_m``),
   moves across to it at that height, goes straight down to the pre-grasp, then along the
   approach (the via reach is kept when it is clearer than the direct one). Without vias
   ``T_world_rise`` is the start and ``T_world_above`` the pre-grasp.

Paths are checked at poses sampled every ``sample_m`` (positions interpolated linearly,
orientations by slerp, as the session's jerk-limited smoother moves them within a few mm). The
boxes are axis-aligned in the grasp frame (x fingers, y along the object's axis, z approach),
one per part (``HAND_BOXES_M``: the open fingers, palm, thumb, ``panda_link7``,
``panda_link6``). Obstacle points are thinned to one per ``voxel_m`` cube first. The forearm
(``panda_link5``) is a segment from the wrist towards the shoulder with a radius
(``forearm_clearance``): the arm's joints are not known here, and on these reaches, to a can
0.6-0.7 m out, the arm is nearly stretched.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import SkillError

Box = tuple[tuple[float, float, float], tuple[float, float, float]]
"""An axis-aligned box in the grasp frame: (lower, upper) corners [m]."""

HAND_BOXES_M: dict[str, Box] = {
    "fingers": ((-0.13, -0.07, -0.095), (0.025, 0.07, -0.065)),
    "palm": ((0.02, -0.06, -0.11), (0.115, 0.06, -0.055)),
    "thumb": ((0.06, -0.005, -0.11), (0.12, 0.165, -0.005)),
    "panda_link7": ((0.105, -0.055, -0.125), (0.18, 0.09, -0.035)),
    "panda_link6": ((0.145, -0.055, -0.235), (0.315, 0.07, -0.02)),
}
"""The open Allegro hand and the Panda's last two links in the grasp frame (x fingers, y along
the object's axis, z approach), bounding boxes of their collision geoms at the open pose
(measured on the ``arm_hand`` model, rounded out to 5 mm)."""

CLOSING_BOXES_M: dict[str, Box] = {
    "closing_fingers": ((-0.13, -0.07, -0.095), (0.025, 0.07, 0.045)),
}
"""What the fingers sweep while they close around the object at the grasp pose: from the open
plate forward past the object's axis (the fingertips' 13 cm reach)."""


class ClearApproachParams(BaseModel):
    """Settings of the clear-approach planner."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    margin_m: float = Field(
        default=0.02,
        ge=0.0,
        le=0.2,
        description="clearance kept between the boxes and any obstacle [m]",
    )
    max_yaw_rad: float = Field(
        default=0.785,
        ge=0.0,
        le=3.14,
        description="largest turn of the approach about the axis [rad] (45 deg: at 60 deg the "
        "forearm, which is not checked, hit a box and the reach did not arrive, seeds 6, 9)",
    )
    yaw_step_rad: float = Field(
        default=0.0873, gt=0.0, le=1.0, description="step between candidate turns [rad] (5 deg)"
    )
    min_lift_m: float = Field(
        default=0.03,
        ge=0.0,
        le=0.5,
        description="smallest rise of the via pose above the pre-grasp [m]",
    )
    max_raise_m: float = Field(
        default=0.06,
        ge=0.0,
        le=0.5,
        description="largest move of the grasp up the object's axis [m]",
    )
    raise_step_m: float = Field(
        default=0.02, ge=0.0, le=0.1, description="step between candidate raises [m] (0: no raise)"
    )
    raise_cost_rad_per_cm: float = Field(
        default=0.1745, ge=0.0, description="a raise of 1 cm is tried after turns up to this [rad]"
    )
    max_pitch_rad: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="largest downward tilt of the approach about the fingers' axis [rad] (0: "
        "level approaches only); pitched candidates are tried after every level one",
    )
    pitch_step_rad: float = Field(
        default=0.2618, gt=0.0, le=1.0, description="step between candidate tilts [rad] (15 deg)"
    )
    min_grip_m: float = Field(
        default=0.06,
        ge=0.0,
        le=0.5,
        description="a raised grasp stays this far below the object's top [m]",
    )
    sample_m: float = Field(default=0.01, gt=0.0, le=0.1, description="path sampling step [m]")
    sample_rad: float = Field(
        default=0.0873, gt=0.0, le=0.5, description="path sampling step of the turn [rad] (5 deg)"
    )
    closing_boxes_m: dict[str, Box] = Field(
        default_factory=lambda: dict(CLOSING_BOXES_M),
        description="what the closing fingers sweep, checked at the grasp pose only [m]",
    )
    voxel_m: float = Field(
        default=0.01, ge=0.0, le=0.05, description="obstacle points are thinned to one per cube [m]"
    )
    boxes_m: dict[str, Box] = Field(
        default_factory=lambda: dict(HAND_BOXES_M),
        description="the hand's and wrist's parts as boxes in the grasp frame (lower, upper) [m]",
    )
    wrist_m: tuple[float, float, float] = Field(
        default=(0.23, 0.0, -0.13),
        description="where the forearm starts, in the grasp frame [m] (the panda_link6 box's "
        "centre)",
    )
    shoulder_m: tuple[float, float, float] = Field(
        default=(0.0, 0.0, 0.333),
        description="the arm's shoulder in the world [m] (Panda joint 2), which the forearm "
        "points at",
    )
    forearm_length_m: float = Field(
        default=0.30,
        ge=0.0,
        le=1.0,
        description="length of the forearm segment checked from the wrist towards the shoulder "
        "[m] (0: no forearm check)",
    )
    forearm_radius_m: float = Field(
        default=0.06, ge=0.0, le=0.3, description="the forearm's radius about that segment [m]"
    )


@dataclass(frozen=True)
class ClearApproach:
    """The planned reach.

    Attributes:
        yaw_rad: turn of the approach about the object's axis [rad] (0: as given).
        T_world_grasp: the turned grasp pose (4x4) [m].
        T_world_approach: the turned approach pose (4x4) [m].
        T_world_pregrasp: the turned pre-grasp pose (4x4) [m].
        T_world_above: the via pose above the pre-grasp (4x4) [m].
        T_world_rise: the start pose raised to the via height (4x4) [m] (the start itself when
            it is already higher and clear).
        clearance_m: smallest distance from an obstacle point to the boxes along the path [m]
            (inf without obstacles).
        clear: the clearance is at least the margin.
        candidates: how many turns were checked.
        closest: the part closest to an obstacle on the path ('' without obstacles).
        raise_m: how far the grasp was moved up the object's axis [m].
        reachable: the arm's controller gets through the reach (``reachable`` of
            :func:`plan_clear_approach`; True when no such check was given).
        reach_checks: how many candidates' reaches were rolled out.
        pitch_rad: downward tilt of the approach about the fingers' axis [rad].
    """

    yaw_rad: float
    T_world_grasp: np.ndarray
    T_world_approach: np.ndarray
    T_world_pregrasp: np.ndarray
    T_world_above: np.ndarray
    T_world_rise: np.ndarray
    clearance_m: float
    clear: bool
    candidates: int
    closest: str = ""
    raise_m: float = 0.0
    reachable: bool = True
    reach_checks: int = 0
    pitch_rad: float = 0.0


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix (3x3) of ``angle_rad`` about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


def turned(T: np.ndarray, centre_m: np.ndarray, axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Pose ``T`` (4x4) turned by ``angle_rad`` about the line through ``centre_m`` along the
    unit ``axis``."""
    R = rotation_about(axis, angle_rad)
    out = np.eye(4)
    out[:3, :3] = R @ T[:3, :3]
    out[:3, 3] = centre_m + R @ (T[:3, 3] - centre_m)
    return out


def box_distance(points_local: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Signed distance (n,) of points (n, 3) to an axis-aligned box [m] (negative inside)."""
    centre, half = (lower + upper) / 2, (upper - lower) / 2
    q = np.abs(points_local - centre) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def _slerp_rotations(R0: np.ndarray, R1: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """Rotations (len(ts), 3, 3) from ``R0`` to ``R1`` along the shortest arc."""
    dR = R0.T @ R1
    c = np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)
    angle = float(np.arccos(c))
    if angle < 1e-9:
        return np.repeat(R0[None], len(ts), axis=0)
    w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
    n = np.linalg.norm(w)
    if n < 1e-9:  # 180 deg: the axis from the symmetric part
        _, vecs = np.linalg.eigh((dR + np.eye(3)) / 2)
        k = vecs[:, -1]
    else:
        k = w / n
    return np.array([R0 @ rotation_about(k, angle * float(t)) for t in ts])


def sample_path(
    waypoints: list[np.ndarray], step_m: float, step_rad: float = np.deg2rad(5.0)
) -> list[np.ndarray]:
    """Poses (4x4) along straight segments between ``waypoints``, every ``step_m`` of travel
    and ``step_rad`` of turn."""
    out: list[np.ndarray] = [waypoints[0]]
    for A, B in itertools.pairwise(waypoints):
        dist = float(np.linalg.norm(B[:3, 3] - A[:3, 3]))
        turn = float(np.arccos(np.clip((np.trace(A[:3, :3].T @ B[:3, :3]) - 1) / 2, -1, 1)))
        n = max(1, int(np.ceil(max(dist / step_m, turn / step_rad))))
        ts = np.linspace(0, 1, n + 1)[1:]
        Rs = _slerp_rotations(A[:3, :3], B[:3, :3], ts)
        for t, R in zip(ts, Rs, strict=True):
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = A[:3, 3] + t * (B[:3, 3] - A[:3, 3])
            out.append(T)
    return out


def forearm_clearance(
    poses: list[np.ndarray], obstacles_m: np.ndarray, params: ClearApproachParams
) -> float:
    """Smallest distance [m] from obstacle points (n, 3) to the forearm at any of the poses: a
    segment of ``forearm_length_m`` from the wrist (``wrist_m`` in the grasp frame) towards the
    shoulder, of radius ``forearm_radius_m`` (inf without points or with length 0). On these
    reaches the arm is nearly stretched (the can stands 0.6-0.7 m out), so the forearm lies
    close to the wrist-shoulder line (seeds 33 and 40: panda_link5 rested on a box 12 cm high
    beside the can, the elbow 4 cm below the box's top)."""
    if len(obstacles_m) == 0 or params.forearm_length_m <= 0:
        return float("inf")
    Ts = np.asarray(poses, dtype=float)
    wrist = np.einsum("pij,j->pi", Ts[:, :3, :3], np.asarray(params.wrist_m)) + Ts[:, :3, 3]
    towards = np.asarray(params.shoulder_m, dtype=float) - wrist
    length = np.maximum(np.linalg.norm(towards, axis=1), 1e-9)
    u = towards / length[:, None]
    reach = np.minimum(length, params.forearm_length_m)
    rel = obstacles_m[None] - wrist[:, None]  # (poses, n, 3)
    along = np.clip(np.einsum("pnk,pk->pn", rel, u), 0.0, reach[:, None])
    closest = wrist[:, None] + along[..., None] * u[:, None]
    d = np.linalg.norm(obstacles_m[None] - closest, axis=2)
    return float(d.min()) - params.forearm_radius_m


def path_clearance(
    poses: list[np.ndarray],
    obstacles_m: np.ndarray,
    params: ClearApproachParams,
    boxes_m: dict[str, Box] | None = None,
) -> tuple[float, str]:
    """Smallest signed distance from any obstacle point (n, 3) [m] to any part's box
    (``params.boxes_m`` unless ``boxes_m`` is given) at any of the poses [m], and that part
    (inf and '' without points). The points are taken as thinned cube centres: the distance is
    lowered by the cubes' half diagonal, so it never overstates the clearance of the points."""
    if len(obstacles_m) == 0:
        return float("inf"), ""
    Ts = np.asarray(poses, dtype=float)
    # points in each pose's frame: (poses, n, 3)
    local = np.einsum("pnk,pkj->pnj", obstacles_m[None] - Ts[:, None, :3, 3], Ts[:, :3, :3])
    flat = local.reshape(-1, 3)
    best, part = float("inf"), ""
    for name, (lo, hi) in (params.boxes_m if boxes_m is None else boxes_m).items():
        d = float(box_distance(flat, np.asarray(lo, float), np.asarray(hi, float)).min())
        if d < best:
            best, part = d, name
    if boxes_m is None:
        d = forearm_clearance(poses, obstacles_m, params)
        if d < best:
            best, part = d, "forearm"
    return best - params.voxel_m * np.sqrt(3.0) / 2, part


def thinned(points_m: np.ndarray, voxel_m: float) -> np.ndarray:
    """The centres of the ``voxel_m`` cubes that hold points (n, 3) [m] (all points when 0).
    Every point lies within ``voxel_m * sqrt(3) / 2`` of a centre (see ``path_clearance``)."""
    if voxel_m <= 0 or len(points_m) == 0:
        return points_m
    keys = np.unique(np.floor(points_m / voxel_m).astype(np.int64), axis=0)
    return (keys + 0.5) * voxel_m


def lowest_box_z(T: np.ndarray, params: ClearApproachParams) -> float:
    """World height of the lowest corner of the hand and wrist boxes at pose ``T`` [m]."""
    z = []
    for lo, hi in params.boxes_m.values():
        corners = np.array(
            [[x, y, w] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for w in (lo[2], hi[2])]
        )
        z.append(float((corners @ T[:3, :3].T + T[:3, 3])[:, 2].min()))
    return min(z)


class _Candidate(NamedTuple):
    yaw_rad: float
    raise_m: float
    pitch_rad: float = 0.0


def _candidates(p: ClearApproachParams, max_raise_m: float) -> list[_Candidate]:
    """Turns and raises by cost (a raise of 1 cm costs ``raise_cost_rad_per_cm`` of turn)."""
    steps = int(np.floor(p.max_yaw_rad / p.yaw_step_rad + 1e-9))
    yaws = [0.0] + [s * k * p.yaw_step_rad for k in range(1, steps + 1) for s in (1.0, -1.0)]
    raises = [0.0]
    if p.raise_step_m > 0:
        raises += [
            k * p.raise_step_m for k in range(1, int(max_raise_m / p.raise_step_m + 1e-9) + 1)
        ]
    out = [_Candidate(y, r) for r in raises for y in yaws]
    out.sort(key=lambda c: abs(c.yaw_rad) + c.raise_m * 100 * p.raise_cost_rad_per_cm)
    pitches = int(np.floor(p.max_pitch_rad / p.pitch_step_rad + 1e-9)) if p.pitch_step_rad else 0
    # every pitched set after the level one (and the smaller pitch first)
    tilted = [
        c._replace(pitch_rad=k * p.pitch_step_rad) for k in range(1, pitches + 1) for c in out
    ]
    return out + tilted


def plan_clear_approach(
    T_world_start: np.ndarray,
    T_world_grasp: np.ndarray,
    T_world_approach: np.ndarray,
    T_world_pregrasp: np.ndarray,
    centre_m: np.ndarray,
    axis: np.ndarray,
    obstacles_m: np.ndarray,
    params: ClearApproachParams | None = None,
    extent_m: float = 0.0,
    up_world: np.ndarray | None = None,
    reachable: Callable[[ClearApproach], bool] | None = None,
) -> ClearApproach:
    """The cheapest turn (and raise) of the wrap grasp about and along the object's axis whose
    reach is clear, with the via poses when the direct reach is not (see the module docstring).

    With ``reachable`` (the arm's kinematic check, ``skills.planning.reach_rollout``), only a
    plan it accepts is taken: the cheapest clear and reachable one; else the clearest reachable
    one; else, when no candidate is reachable, the cheapest clear one or the clearest
    (``reachable`` False). The check
    runs on clear candidates in cost order, then on the others by clearance, until one passes.

    Args:
        T_world_start: the hand's grasp frame now (4x4) [m].
        T_world_grasp: the wrap grasp pose (4x4) [m], y along the axis, z the approach.
        T_world_approach: where the approach stops (4x4) [m].
        T_world_pregrasp: the pre-grasp (4x4) [m].
        centre_m: the middle of the object's main axis (3,) [m].
        axis: the object's main axis (3,) (the turn's axis).
        obstacles_m: points of the other objects (n, 3) [m], world frame.
        params: the planner's settings.
        extent_m: the object's length along its axis [m] (raises stay ``min_grip_m`` below its
            upper end; 0: no raise).
        up_world: world up (3,); default +z.
        reachable: whether the arm's controller gets through a plan's reach (None: no check).

    Raises:
        SkillError: a degenerate axis or a non-finite pose or point.
    """
    p = params or ClearApproachParams()
    up = np.array([0.0, 0.0, 1.0]) if up_world is None else np.asarray(up_world, float)
    a = np.asarray(axis, dtype=float)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n < 1e-9:
        raise SkillError(f"clear approach: degenerate object axis {np.round(a, 4).tolist()}")
    a = a / n if float(a @ up) >= 0 else -a / n
    obstacles = np.asarray(obstacles_m, dtype=float).reshape(-1, 3)
    poses = (T_world_start, T_world_grasp, T_world_approach, T_world_pregrasp)
    if not all(np.all(np.isfinite(T)) for T in poses) or not np.all(np.isfinite(obstacles)):
        raise SkillError("clear approach: a pose or an obstacle point is not finite")
    obstacles = thinned(obstacles, p.voxel_m)
    c = np.asarray(centre_m, dtype=float)
    top = float((obstacles @ up).max()) if len(obstacles) else -np.inf
    height = float((np.asarray(T_world_grasp)[:3, 3] - c) @ a)
    max_raise = max(0.0, min(p.max_raise_m, extent_m / 2 - p.min_grip_m - height))
    candidates = _candidates(p, max_raise)
    start = np.array(T_world_start, dtype=float)
    # unclear candidates by clearance, cost order among equals: (-clearance, count, plan);
    # a candidate whose approach alone is no clearer than the best unclear plan so far waits
    # with its approach clearance (an upper bound) and its reach is checked only if it comes up
    unclear: list[tuple[float, int, ClearApproach | _Approach]] = []
    unreachable: list[ClearApproach] = []  # clear, but the arm does not get through
    best = -np.inf
    checks = 0
    for count, cand in enumerate(candidates, start=1):
        appr = _approach(
            cand, count, T_world_grasp, T_world_approach, T_world_pregrasp, c, a, up, obstacles, p
        )
        if appr.clearance_m < p.margin_m and appr.clearance_m <= best:
            heapq.heappush(unclear, (-appr.clearance_m, count, appr))
            continue
        plan = _with_reach(appr, start, obstacles, top, up, p)
        if not plan.clear:
            best = max(best, plan.clearance_m)
            heapq.heappush(unclear, (-plan.clearance_m, count, plan))
            continue
        if reachable is None:
            return plan
        checks += 1
        if reachable(plan):
            return replace(plan, reach_checks=checks)
        unreachable.append(plan)
    clearest: ClearApproach | None = None
    while unclear:
        _, count, item = heapq.heappop(unclear)
        if isinstance(item, _Approach):
            plan = _with_reach(item, start, obstacles, top, up, p)
            heapq.heappush(unclear, (-plan.clearance_m, count, plan))
            continue
        clearest = clearest or item
        if reachable is None:
            break
        checks += 1
        if reachable(item):
            return replace(item, candidates=len(candidates), reach_checks=checks)
    fallback = unreachable[0] if unreachable else clearest
    if fallback is None:
        raise SkillError("clear approach: no candidate turn")
    return replace(
        fallback,
        candidates=len(candidates),
        reachable=reachable is None,
        reach_checks=checks,
    )


class _Approach(NamedTuple):
    """A candidate's poses and the clearance of its approach and closing fingers alone."""

    cand: _Candidate
    order: int
    G: np.ndarray
    A: np.ndarray
    P: np.ndarray
    clearance_m: float
    closest: str


def _approach(
    cand: _Candidate,
    count: int,
    T_world_grasp: np.ndarray,
    T_world_approach: np.ndarray,
    T_world_pregrasp: np.ndarray,
    c: np.ndarray,
    a: np.ndarray,
    up: np.ndarray,
    obstacles: np.ndarray,
    p: ClearApproachParams,
) -> _Approach:
    """The candidate's turned, raised and tilted poses and its approach's clearance."""
    G, A, P = (
        turned(T, c, a, cand.yaw_rad) for T in (T_world_grasp, T_world_approach, T_world_pregrasp)
    )
    for T in (G, A, P):
        T[:3, 3] += a * cand.raise_m
    if cand.pitch_rad:
        # about the fingers' axis through the grasp origin, the approach tilted downwards
        origin, x = G[:3, 3].copy(), G[:3, 0].copy()
        tilt = cand.pitch_rad if float(G[:3, 1] @ up) >= 0 else -cand.pitch_rad
        G, A, P = (turned(T, origin, x, tilt) for T in (G, A, P))
    approach, part = path_clearance(sample_path([P, G], p.sample_m, p.sample_rad), obstacles, p)
    closing, cpart = path_clearance([G], obstacles, p, p.closing_boxes_m)
    if closing < approach:
        approach, part = closing, cpart
    return _Approach(cand, count, G, A, P, approach, part)


def _with_reach(
    appr: _Approach,
    start: np.ndarray,
    obstacles: np.ndarray,
    top: float,
    up: np.ndarray,
    p: ClearApproachParams,
) -> ClearApproach:
    """The candidate's plan: its approach and the reach to its pre-grasp."""
    reach = _reach(start, appr.P, obstacles, top, up, p)
    return ClearApproach(
        appr.cand.yaw_rad,
        appr.G,
        appr.A,
        appr.P,
        reach.T_world_above,
        reach.T_world_rise,
        min(appr.clearance_m, reach.clearance_m),
        bool(appr.clearance_m >= p.margin_m and reach.clearance_m >= p.margin_m),
        appr.order,
        appr.closest if appr.clearance_m <= reach.clearance_m else reach.closest,
        appr.cand.raise_m,
        pitch_rad=appr.cand.pitch_rad,
    )


class _Reach(NamedTuple):
    T_world_rise: np.ndarray
    T_world_above: np.ndarray
    clearance_m: float
    closest: str


def _reach(
    start: np.ndarray,
    P: np.ndarray,
    obstacles: np.ndarray,
    top: float,
    up: np.ndarray,
    p: ClearApproachParams,
) -> _Reach:
    """The reach from the hand's ``start`` to the pre-grasp ``P`` (4x4 each) [m]: direct when
    it keeps the margin, else via the rise and above poses (the module docstring, step 2), else
    whichever of the two is clearer."""
    direct, dpart = path_clearance(sample_path([start, P], p.sample_m, p.sample_rad), obstacles, p)
    if direct >= p.margin_m:
        return _Reach(start, P, direct, dpart)
    lift = max(p.min_lift_m, top + p.margin_m - lowest_box_z(P, p))
    above = P.copy()
    above[:3, 3] += up * lift
    rise = start.copy()
    rise[:3, 3] += up * max(
        0.0,
        float((above[:3, 3] - rise[:3, 3]) @ up),
        top + p.margin_m - lowest_box_z(rise, p),
    )
    via, vpart = path_clearance(
        sample_path([start, rise, above, P], p.sample_m, p.sample_rad), obstacles, p
    )
    if via >= direct:
        return _Reach(rise, above, via, vpart)
    return _Reach(start, P, direct, dpart)
