"""AprilTag 36h11 detection with OpenCV's aruco module: tag ids and image corners."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ambidex.errors import SkillError
from skills.perception.tag_layout import tag_dictionary


@dataclass(frozen=True)
class TagDetection:
    """One detected tag.

    Attributes:
        tag_id: AprilTag 36h11 id.
        corners_px: image corners (u, v) [px], shape (4, 2), in aruco order (top-left,
            top-right, bottom-right, bottom-left of the marker as printed).
    """

    tag_id: int
    corners_px: np.ndarray


@dataclass(frozen=True)
class TagDetectorParams:
    """Detector settings.

    Attributes:
        subpixel: refine corners to sub-pixel accuracy (``CORNER_REFINE_SUBPIX``, about
            +0.5 ms at 640 x 480); off uses the contour corners.
        min_marker_perimeter_rate: smallest marker perimeter as a fraction of the image's
            larger side (OpenCV ``minMarkerPerimeterRate``).
        edge_refine: move each corner to the intersection of lines fitted to the sub-pixel
            (half-way intensity) crossings of the marker's four outer edges. Contour and
            ``cornerSubPix`` corners sit about half a pixel inside a small blurred marker, a
            scale bias that becomes a depth bias of about 1.5 % on a 30 px tag.
        edge_samples: crossings measured along each edge for the line fit.
    """

    subpixel: bool = True
    min_marker_perimeter_rate: float = 0.03
    edge_refine: bool = True
    edge_samples: int = 10

    def __post_init__(self) -> None:
        if not 0.0 < self.min_marker_perimeter_rate <= 4.0:
            raise SkillError(
                f"min_marker_perimeter_rate must be in (0, 4], got {self.min_marker_perimeter_rate}"
            )
        if self.edge_samples < 3:
            raise SkillError(
                f"edge_samples must be at least 3 (a line fit), got {self.edge_samples}"
            )


class TagDetector:
    """Finds AprilTag 36h11 markers in an image."""

    def __init__(self, params: TagDetectorParams | None = None) -> None:
        import cv2  # on first use, so that discovering node types does not load OpenCV

        self.params = params or TagDetectorParams()
        dp = cv2.aruco.DetectorParameters()
        dp.cornerRefinementMethod = (
            cv2.aruco.CORNER_REFINE_SUBPIX if self.params.subpixel else cv2.aruco.CORNER_REFINE_NONE
        )
        dp.minMarkerPerimeterRate = self.params.min_marker_perimeter_rate
        self._detector = cv2.aruco.ArucoDetector(tag_dictionary(), dp)

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        """Every tag in a grey (H, W) or RGB (H, W, 3) uint8 image, sorted by id."""
        return self._detect(image, None)

    def detect_region(
        self, image: np.ndarray, region_px: tuple[int, int, int, int]
    ) -> list[TagDetection]:
        """Every tag inside ``region_px`` (u0, v0, u1, v1) [px] of ``image``, with corners in the
        whole image's pixels, sorted by id.

        Only the region is searched (its cost is about its share of the image). The smallest
        marker perimeter stays the one of the whole image (``min_marker_perimeter_rate`` of its
        larger side), so a region finds what the whole image would where it has no edge nearby.

        Raises:
            SkillError: not a uint8 image, or a region outside it.
        """
        u0, v0, u1, v1 = region_px
        h, w = image.shape[:2]
        if not (0 <= u0 < u1 <= w and 0 <= v0 < v1 <= h):
            raise SkillError(
                f"region {list(region_px)} is not inside the {w}x{h} image "
                "(u0 < u1 <= width, v0 < v1 <= height, all >= 0)"
            )
        found = self._detect(image[v0:v1, u0:u1], max(h, w))
        offset = np.array([u0, v0], dtype=float)
        return [TagDetection(d.tag_id, d.corners_px + offset) for d in found]

    def _detect(self, image: np.ndarray, full_side_px: int | None) -> list[TagDetection]:
        import cv2

        if image.dtype != np.uint8 or image.ndim not in (2, 3):
            raise SkillError(
                f"tag detection needs a uint8 grey or RGB image, got {image.dtype} {image.shape}"
            )
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
        detector = self._detector
        if full_side_px is not None and full_side_px != max(gray.shape):
            detector = self._region_detector(full_side_px / max(gray.shape))
        corners, ids, _ = detector.detectMarkers(gray)
        if ids is None:
            return []
        found = []
        for i, c in zip(ids.ravel(), corners, strict=True):
            c = np.asarray(c, dtype=float).reshape(4, 2)
            if self.params.edge_refine:
                c = refine_corners_on_edges(gray, c, self.params.edge_samples)
            found.append(TagDetection(int(i), c))
        return sorted(found, key=lambda d: d.tag_id)

    def _region_detector(self, scale: float) -> Any:
        """A detector for a crop whose larger side is 1 / ``scale`` of the image's: the same
        parameters with the smallest perimeter scaled, so it keeps its size in pixels (the
        largest, 4 sides of the crop, excludes nothing a crop can hold). About 1 us to make."""
        import cv2

        dp = self._detector.getDetectorParameters()
        dp.minMarkerPerimeterRate = self.params.min_marker_perimeter_rate * scale
        return cv2.aruco.ArucoDetector(tag_dictionary(), dp)


class _Line(NamedTuple):
    """An image line: a point on it [px], shape (2,), and its unit direction, shape (2,)."""

    point_px: np.ndarray
    direction: np.ndarray


def _fit_line(points: np.ndarray) -> _Line:
    """Total least-squares line through points (n, 2) [px]."""
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean)
    return _Line(mean, vt[0])


def _intersect(p: np.ndarray, d: np.ndarray, q: np.ndarray, e: np.ndarray) -> np.ndarray | None:
    A = np.column_stack([d, -e])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    t = np.linalg.solve(A, q - p)
    return p + t[0] * d


@functools.lru_cache(maxsize=8)
def _edge_fractions(samples: int) -> np.ndarray:
    """Where along an edge its ``samples`` profiles sit, 0.2 to 0.8 of its length (read-only)."""
    ts = np.linspace(0.2, 0.8, samples)
    ts.setflags(write=False)
    return ts


def _edge_frames(
    corners_px: np.ndarray, centre_px: np.ndarray, samples: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each edge's outward unit normal (4, 2) and its profile bases (4, samples, 2) [px]; edge
    k runs from corner k to corner k + 1 of ``corners_px`` (4, 2), and its bases sit 0.2 to 0.8
    of the way along it.

    All four edges at once: a 2-vector's norm and dot product here are the same two products
    and one sum that ``np.linalg.norm`` and ``@`` of one edge compute (numpy's 2-element dot
    fuses no multiply-add), so the values are a per-edge loop's to the bit (tests).
    """
    edges = corners_px[[1, 2, 3, 0]] - corners_px
    d = edges / np.sqrt((edges * edges).sum(axis=1))[:, None]
    normals = np.stack([d[:, 1], -d[:, 0]], axis=1)
    inward = (normals * (corners_px - centre_px)).sum(axis=1) < 0
    normals[inward] = -normals[inward]
    ts = _edge_fractions(samples)
    bases = corners_px[:, None, :] + ts[None, :, None] * edges[:, None, :]
    return normals, bases


def refine_corners_on_edges(gray: np.ndarray, corners_px: np.ndarray, samples: int) -> np.ndarray:
    """Corners (4, 2) [px] re-estimated from sub-pixel crossings of the four outer edges.

    Along each edge, intensity profiles across the edge (from the black border to the white
    margin, each one border cell deep) give the half-way crossing; a line is fitted through the
    crossings, and adjacent lines intersect in the new corners. A corner whose edges cannot be
    measured (too short, no contrast, crossing missing) keeps its input position.

    The profiles of all four edges are sampled in one ``cv2.remap`` and their crossings found
    in one pass over the (4 * samples, offsets) profile array; every value is the same
    element-wise arithmetic as a per-profile loop, so the corners are the same to the bit.
    """
    import cv2

    c = np.asarray(corners_px, dtype=float)
    centre = c.mean(axis=0)
    side = float(np.mean(np.linalg.norm(c - c[[1, 2, 3, 0]], axis=1)))
    reach = float(np.clip(side / 8.0 * 0.9, 1.0, 4.0))
    if side < 12.0:
        return c
    offsets = np.linspace(-reach, reach, max(5, int(reach / 0.25) * 2 + 1))
    normals, bases = _edge_frames(c, centre, samples)
    # profile points (edge, sample, offset, uv): base + offset * normal, as per edge
    pts = bases[:, :, None, :] + offsets[None, None, :, None] * normals[:, None, None, :]
    prof = cv2.remap(
        gray,
        pts[..., 0].reshape(4 * samples, -1).astype(np.float32),
        pts[..., 1].reshape(4 * samples, -1).astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(float)
    lo, hi = prof.min(axis=1), prof.max(axis=1)
    half = (lo + hi) / 2.0
    above = prof >= half[:, None]
    i = above.argmax(axis=1)  # the first offset at or above half-way (0 when there is none)
    measured = (hi - lo >= 20.0) & (i > 0)  # contrast, and the profile starts below half-way
    rows = np.nonzero(measured)[0]
    i = i[rows]
    before, at = prof[rows, i - 1], prof[rows, i]
    f = (half[rows] - before) / (at - before)
    s = offsets[i - 1] + f * (offsets[i] - offsets[i - 1])
    edge = rows // samples
    crossings = bases.reshape(-1, 2)[rows] + s[:, None] * normals[edge]
    counts = np.bincount(edge, minlength=4)
    if counts.min() >= 3 and counts.min() == counts.max():
        corners = _corners_of_lines(crossings.reshape(4, counts[0], 2))  # the usual case
        if corners is not None:
            near = np.linalg.norm(corners - c, axis=1) < reach + 1.0
            return np.where(near[:, None], corners, c)
    lines: list[_Line | None] = []
    for k in range(4):
        edge_pts = crossings[edge == k]
        lines.append(_fit_line(edge_pts) if len(edge_pts) >= 3 else None)
    out = c.copy()
    for k in range(4):
        before_line, after_line = lines[(k - 1) % 4], lines[k]
        if before_line is None or after_line is None:
            continue
        x = _intersect(before_line[0], before_line[1], after_line[0], after_line[1])
        if x is not None and np.linalg.norm(x - c[k]) < reach + 1.0:
            out[k] = x
    return out


def _corners_of_lines(edge_pts: np.ndarray) -> np.ndarray | None:
    """Corner k (4, 2) [px] where the lines through edges k - 1 and k meet, from crossings
    (4 edges, n, 2) [px]; None when two adjacent lines are parallel.

    The same fit and intersection as ``_fit_line`` and ``_intersect`` per edge and corner, in
    one batched SVD, determinant and solve (LAPACK per matrix: equal to the bit).
    """
    mean = edge_pts.mean(axis=1)
    _, _, vt = np.linalg.svd(edge_pts - mean[:, None, :])
    direction = vt[:, 0]
    prev = [3, 0, 1, 2]
    A = np.stack([direction[prev], -direction], axis=-1)  # columns d_(k-1), -d_k
    if np.abs(np.linalg.det(A)).min() < 1e-9:
        return None
    t = np.linalg.solve(A, (mean - mean[prev])[..., None])[..., 0]
    return mean[prev] + t[:, :1] * direction[prev]
