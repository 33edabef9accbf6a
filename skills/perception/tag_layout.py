"""Where fiducial tags sit on a box: tag placements, their poses in the box frame, their images.

Box frame: origin at the box centre, axes along the box edges, ``extents_m`` the full edge
lengths along x, y, z. A face is named by its outward normal (``"+y"``, ``"-x"``...). A face
frame has z along the outward normal and x / y in the face plane; for the side faces (±x, ±y)
y points up (box +z), for the top and bottom faces (±z) y points along box +x; x = y × z.

A tag frame is a face frame moved to the tag centre, so it matches OpenCV's aruco object points:
corner 0..3 at (-L/2, L/2), (L/2, L/2), (L/2, -L/2), (-L/2, -L/2) are the top-left, top-right,
bottom-right and bottom-left corners of the marker image as seen from outside the box (image
right = tag +x, image up = tag +y, tag z towards the viewer). ``L`` is the side of the black
square (the marker image of ``tag_image`` including its one-cell black border).

System A (Kruse et al.) grasps the box by squeezing two opposite faces with the palms; the
default layout puts a target tag at the centre of each grasp face (±y) and support tags around
it, which vote against the planar pose ambiguity of the target tag.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np

from ambidex.errors import SkillError

if TYPE_CHECKING:
    import cv2

Face = Literal["+x", "-x", "+y", "-y", "+z", "-z"]
FACES: tuple[Face, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
GRASP_FACES: tuple[Face, Face] = ("+y", "-y")
TAG_CELLS = 8
"""Cells across an AprilTag 36h11 marker image: 6 data cells plus a one-cell black border."""

Role = Literal["target", "support"]

TAG_SIZE_STEP_M = 0.01
"""``default_box_layout`` tag sides are whole centimetres."""


def face_rotation(face: Face) -> np.ndarray:
    """Rotation ``R_box_face`` (3x3) of a face frame: columns x, y, z in box coordinates."""
    if face not in FACES:
        raise SkillError(f"unknown box face '{face}'; faces: {', '.join(FACES)}")
    axis = "xyz".index(face[1])
    z = np.zeros(3)
    z[axis] = 1.0 if face[0] == "+" else -1.0
    y = np.array([1.0, 0.0, 0.0]) if axis == 2 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


class FaceSize(NamedTuple):
    """Size of one box face [m]: ``width_m`` along the face x axis, ``height_m`` along its y."""

    width_m: float
    height_m: float


def face_size_m(extents_m: np.ndarray, face: Face) -> FaceSize:
    """Width (along face x) and height (along face y) of a face [m]."""
    R = face_rotation(face)
    ext = np.asarray(extents_m, dtype=float)
    return FaceSize(float(np.abs(R[:, 0]) @ ext), float(np.abs(R[:, 1]) @ ext))


def T_box_face(extents_m: np.ndarray, face: Face) -> np.ndarray:
    """Pose (4x4) of the face frame at the face centre in the box frame [m]."""
    R = face_rotation(face)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = R[:, 2] * (0.5 * float(np.abs(R[:, 2]) @ np.asarray(extents_m, dtype=float)))
    return T


@dataclass(frozen=True)
class TagPlacement:
    """One tag on a box face.

    Attributes:
        tag_id: AprilTag 36h11 id.
        face: the face it is printed on, by outward normal.
        center_on_face_m: tag centre (x, y) in the face frame from the face centre [m].
        size_m: side of the black square [m].
        role: ``target`` (the tag the gripper aims at) or ``support`` (votes on the orientation).
    """

    tag_id: int
    face: Face
    center_on_face_m: tuple[float, float]
    size_m: float
    role: Role


@dataclass(frozen=True)
class BoxTagLayout:
    """The tags printed on one box.

    Attributes:
        extents_m: full box edge lengths along box x, y, z [m], shape (3,).
        tags: the placements; tag ids are unique.
    """

    extents_m: tuple[float, float, float]
    tags: tuple[TagPlacement, ...]

    def __post_init__(self) -> None:
        ids = [t.tag_id for t in self.tags]
        if len(set(ids)) != len(ids):
            raise SkillError(f"tag ids on a box must be unique, got {ids}")
        if min(self.extents_m) <= 0:
            raise SkillError(f"box extents must be positive [m], got {self.extents_m}")
        for t in self.tags:
            w, h = face_size_m(np.asarray(self.extents_m), t.face)
            u, v = t.center_on_face_m
            if abs(u) + t.size_m / 2 > w / 2 + 1e-9 or abs(v) + t.size_m / 2 > h / 2 + 1e-9:
                raise SkillError(
                    f"tag {t.tag_id} (side {t.size_m} m at {t.center_on_face_m}) does not fit "
                    f"on face {t.face} of {w:.3f} x {h:.3f} m"
                )

    def tag(self, tag_id: int) -> TagPlacement:
        """The placement of ``tag_id``."""
        for t in self.tags:
            if t.tag_id == tag_id:
                return t
        raise SkillError(f"tag {tag_id} is not on this box; tags: {self.tag_ids()}")

    def tag_ids(self, face: Face | None = None) -> list[int]:
        """Ids of every tag, or of the tags on one face."""
        return [t.tag_id for t in self.tags if face is None or t.face == face]

    def faces(self) -> list[Face]:
        """Faces that carry at least one tag, in ``FACES`` order."""
        used = {t.face for t in self.tags}
        return [f for f in FACES if f in used]

    def target_id(self, face: Face) -> int | None:
        """Id of the target tag of a face, or None if it has none."""
        return next((t.tag_id for t in self.tags if t.face == face and t.role == "target"), None)

    def target(self, face: Face) -> TagPlacement:
        """The target tag of a face."""
        tag_id = self.target_id(face)
        if tag_id is None:
            raise SkillError(f"face {face} has no target tag; faces with tags: {self.faces()}")
        return self.tag(tag_id)

    def T_box_tag(self, tag_id: int) -> np.ndarray:
        """Pose (4x4) of a tag frame in the box frame [m] (see the module docstring)."""
        t = self.tag(tag_id)
        T = T_box_face(np.asarray(self.extents_m), t.face)
        u, v = t.center_on_face_m
        T[:3, 3] += T[:3, 0] * u + T[:3, 1] * v
        return T


def tag_object_points(size_m: float) -> np.ndarray:
    """The four tag corners in the tag frame, OpenCV aruco order, shape (4, 3) [m]."""
    h = size_m / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def default_box_layout(
    extents_m: Sequence[float],
    faces: Sequence[Face] = GRASP_FACES,
    first_id: int = 0,
    max_tag_size_m: float = 0.08,
) -> BoxTagLayout:
    """A target tag at the centre of each face and four support tags on its diagonals.

    The tags on face ``faces[k]`` have ids ``first_id + 5k`` (target) to ``first_id + 5k + 4``.
    The tag side is a whole number of ``TAG_SIZE_STEP_M`` that keeps a 3 x 3 grid of tags with
    gaps of 0.4 tag sides and white margins of 0.25 on the face, capped at ``max_tag_size_m``;
    the pitch is 1.4 tag sides. So boxes whose faces differ by a centimetre or so (a randomised
    scene) carry the same tags at the same places on their faces, and a localiser that knows the
    nominal box only misplaces the box centre, never the tags.

    Args:
        extents_m: full box edge lengths along box x, y, z [m].
        faces: the faces that carry tags (default: the grasp faces ±y).
        first_id: the id of the first target tag.
        max_tag_size_m: upper bound on the tag side [m].
    """
    ext = np.asarray(extents_m, dtype=float)
    if ext.shape != (3,) or np.any(ext <= 0):
        raise SkillError(f"box extents must be three positive lengths [m], got {extents_m}")
    tags: list[TagPlacement] = []
    for k, face in enumerate(faces):
        w, h = face_size_m(ext, face)
        steps = np.floor(min(w, h) / 4.3 / TAG_SIZE_STEP_M)
        size = round(min(max_tag_size_m, float(steps) * TAG_SIZE_STEP_M), 9)
        if size <= 0:
            raise SkillError(f"face {face} of {w:.3f} x {h:.3f} m is too small for 3 x 3 tags")
        pitch = round(1.4 * size, 9)
        base = first_id + 5 * k
        tags.append(TagPlacement(base, face, (0.0, 0.0), size, "target"))
        for j, (su, sv) in enumerate([(-1, 1), (1, 1), (1, -1), (-1, -1)]):
            tags.append(TagPlacement(base + 1 + j, face, (su * pitch, sv * pitch), size, "support"))
    return BoxTagLayout(extents_m=(float(ext[0]), float(ext[1]), float(ext[2])), tags=tuple(tags))


def tag_dictionary() -> cv2.aruco.Dictionary:
    """The AprilTag 36h11 marker dictionary (OpenCV aruco)."""
    import cv2  # on first use, so that discovering node types does not load OpenCV

    return cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)


def tag_image(tag_id: int, side_px: int) -> np.ndarray:
    """The marker image of an AprilTag 36h11 tag, black border included, uint8 (side, side)."""
    import cv2

    dictionary = tag_dictionary()
    if not 0 <= tag_id < dictionary.bytesList.shape[0]:
        raise SkillError(
            f"tag id {tag_id} is not in AprilTag 36h11 (0..{dictionary.bytesList.shape[0] - 1})"
        )
    if side_px < TAG_CELLS:
        raise SkillError(f"tag image side must be at least {TAG_CELLS} px, got {side_px}")
    return cv2.aruco.generateImageMarker(dictionary, tag_id, side_px, borderBits=1)


def face_texture(layout: BoxTagLayout, face: Face, px_per_m: float = 2000.0) -> np.ndarray:
    """A white RGB image of one face with its tags, uint8 (H, W, 3).

    Row 0 is the top edge of the face (face +y), column 0 its left edge (face -x), seen from
    outside the box; the image spans the whole face, so pixel (r, c) sits at face coordinates
    x = (c + 0.5) / W * w - w / 2, y = h / 2 - (r + 0.5) / H * h.
    """
    w, h = face_size_m(np.asarray(layout.extents_m), face)
    W, H = round(w * px_per_m), round(h * px_per_m)
    img = np.full((H, W), 255, dtype=np.uint8)
    for t in layout.tags:
        if t.face != face:
            continue
        u, v = t.center_on_face_m
        side = round(t.size_m * px_per_m)
        c0 = round((u + w / 2) * px_per_m - side / 2)
        r0 = round((h / 2 - v) * px_per_m - side / 2)
        if c0 < 0 or r0 < 0 or c0 + side > W or r0 + side > H:
            raise SkillError(f"tag {t.tag_id} does not fit on the texture of face {face}")
        img[r0 : r0 + side, c0 : c0 + side] = tag_image(t.tag_id, side)
    return np.repeat(img[:, :, None], 3, axis=2)
