"""Region of interest for tag detection: where the tags of a box seen before will be next.

A continuous localiser (visual servoing) sees the same box in every image, moved by a few
millimetres. Projecting the tags of the previous estimate's box pose through the new camera
pose gives the rectangle they can be in; rendering and searching only that rectangle costs
about its share of the frame. The rectangle bounds the projected corners of the tags on the
faces that face the camera, grown by a margin for the motion since the estimate and for the
white quiet zone around each tag that the detector needs.

No region (None: search the whole image) when no tagged face faces the camera, when a corner is
behind or too near the camera (the projection of points around the camera is not their bounding
box), when the tags would be outside the image, or when the region would cover most of the
image anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ambidex.errors import SkillError
from skills.perception.tag_layout import BoxTagLayout, T_box_face, tag_object_points

PixelRegion = tuple[int, int, int, int]
"""(u0, v0, u1, v1) [px]: columns u0:u1, rows v0:v1 of an image (ends excluded)."""


@dataclass(frozen=True)
class TagRegionParams:
    """How the region around a predicted box is drawn.

    Attributes:
        margin_px: added on every side of the projected tags [px]. 24 px holds the largest
            image motion between two 30 Hz captures in system A (the wrist moves < 5 mm, the
            box 0.3-0.5 m away: < 10 px) with the detector's 3 px border distance and the
            tags' quiet zone to spare.
        margin_fraction: added on every side as a fraction of the projected tags' extent (a
            near box moves more pixels for the same motion) [-].
        min_depth_m: a tag corner nearer the camera than this gives no region [m].
        max_area_fraction: no region when it would cover more of the image than this [-]
            (the whole image costs about as much, and finds what is near the edges).
    """

    margin_px: float = 24.0
    margin_fraction: float = 0.05
    min_depth_m: float = 0.05
    max_area_fraction: float = 0.85

    def __post_init__(self) -> None:
        if not (self.margin_px >= 0.0 and self.margin_fraction >= 0.0):
            raise SkillError(
                f"region margins must be >= 0, got {self.margin_px} px and "
                f"{self.margin_fraction} of the box"
            )
        if not self.min_depth_m > 0.0:
            raise SkillError(f"min_depth_m must be > 0, got {self.min_depth_m}")
        if not 0.0 < self.max_area_fraction <= 1.0:
            raise SkillError(f"max_area_fraction must be in (0, 1], got {self.max_area_fraction}")


@dataclass(frozen=True)
class FaceTagPoints:
    """The tag corners of one box face, in the box frame.

    Attributes:
        corners_box_m: every tag corner on the face, shape (4 * tags, 3) [m].
        centre_box_m: the face centre, shape (3,) [m].
        normal_box: the face's outward unit normal, shape (3,).
    """

    corners_box_m: np.ndarray
    centre_box_m: np.ndarray
    normal_box: np.ndarray


def tag_points_by_face(layout: BoxTagLayout) -> tuple[FaceTagPoints, ...]:
    """The tag corners of each tagged face of ``layout`` (the points a region must hold)."""
    ext = np.asarray(layout.extents_m, dtype=float)
    out = []
    for face in layout.faces():
        corners = []
        for i in layout.tag_ids(face):
            T = layout.T_box_tag(i)
            corners.append(tag_object_points(layout.tag(i).size_m) @ T[:3, :3].T + T[:3, 3])
        T_face = T_box_face(ext, face)
        out.append(FaceTagPoints(np.concatenate(corners), T_face[:3, 3], T_face[:3, 2]))
    return tuple(out)


def predict_tag_region(
    T_world_box: np.ndarray,
    faces: tuple[FaceTagPoints, ...],
    T_world_camera: np.ndarray,
    K: np.ndarray,
    width_px: int,
    height_px: int,
    params: TagRegionParams,
) -> PixelRegion | None:
    """The image rectangle the tags of a box posed at ``T_world_box`` cover in a camera at
    ``T_world_camera`` (optical frame), grown by the margins; None for the whole image.

    Args:
        T_world_box: the box pose to predict from (4x4) [m], e.g. the previous estimate.
        faces: the tag corners per face (``tag_points_by_face``); faces turned away from the
            camera are left out.
        T_world_camera: the optical-frame pose of the image to come (4x4) [m].
        K: 3x3 camera matrix [px] (pinhole; the margin covers a small distortion).
        width_px: image width [px].
        height_px: image height [px].
        params: margins and limits.
    """
    T_camera_box = np.linalg.solve(T_world_camera, T_world_box)
    R, t = T_camera_box[:3, :3], T_camera_box[:3, 3]
    # a face faces the camera when the camera (the optical frame's origin) is on its outer side
    seen = [f.corners_box_m for f in faces if (R @ f.normal_box) @ (R @ f.centre_box_m + t) < 0]
    if not seen:
        return None
    p = np.concatenate(seen) @ R.T + t
    if p[:, 2].min() < params.min_depth_m:
        return None
    uv = p[:, :2] / p[:, 2:3] * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    grow = params.margin_px + params.margin_fraction * (hi - lo)
    u0 = max(0, math.floor(lo[0] - grow[0]))
    v0 = max(0, math.floor(lo[1] - grow[1]))
    u1 = min(width_px, math.ceil(hi[0] + grow[0]) + 1)
    v1 = min(height_px, math.ceil(hi[1] + grow[1]) + 1)
    if u1 <= u0 or v1 <= v0:
        return None  # predicted outside the image: look at all of it
    if (u1 - u0) * (v1 - v0) > params.max_area_fraction * width_px * height_px:
        return None
    return (u0, v0, u1, v1)
