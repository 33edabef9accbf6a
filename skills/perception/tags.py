"""Box pose from fiducial tags: target and support tags vote on the face orientation (Kruse et al.).

Each tag's planar pose is ambiguous (``tag_pose``). The tags of one face share one orientation,
so the localiser takes every solution of every tag on a face as a candidate face normal, counts
the tags that have a solution within ``vote_angle_rad`` of it (a majority vote), keeps for each
tag the solution that agrees with the winner, and refines the box pose on all corners of the
agreeing tags at once (Levenberg-Marquardt on the reprojection error, from the target tag's
chosen solution, or the best support tag's when the target is hidden). The camera pose comes
from the driver (from the arm's kinematics for a wrist camera), so the box pose is returned in
the world, with one palm target pose per grasp face.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ambidex.errors import SkillError
from skills.perception.tag_detector import TagDetection
from skills.perception.tag_layout import (
    GRASP_FACES,
    BoxTagLayout,
    Face,
    T_box_face,
    tag_object_points,
)
from skills.perception.tag_pose import (
    T_to_rvec_tvec,
    TagPoseCandidates,
    estimate_tag_pose,
    project_points,
    rvec_tvec_to_T,
)


@dataclass(frozen=True)
class BoxTagLocaliserParams:
    """Localiser settings.

    Attributes:
        min_votes: fewest tags of one face that must agree on its orientation.
        vote_angle_rad: two tag solutions agree when their face normals differ by less [rad].
        max_reprojection_px: RMS corner reprojection error above which the refined pose is
            rejected [px].
        palm_standoff_m: distance of the palm target poses outside the grasp faces [m].
    """

    min_votes: int = 3
    vote_angle_rad: float = np.deg2rad(15.0)
    max_reprojection_px: float = 3.0
    palm_standoff_m: float = 0.0

    def __post_init__(self) -> None:
        if self.min_votes < 1:
            raise SkillError(f"min_votes must be at least 1, got {self.min_votes}")
        if not 0 < self.vote_angle_rad < np.pi / 2:
            raise SkillError(f"vote_angle_rad must be in (0, pi/2), got {self.vote_angle_rad}")


@dataclass(frozen=True)
class FaceVote:
    """The orientation vote on one face.

    Attributes:
        face: the face.
        votes: tags whose chosen solution agrees with the winning orientation.
        tags_seen: ids of the face's tags in view.
        tags_agreeing: ids of the tags that voted for the winner.
        target_flipped: the target tag's best-reprojection solution lost the vote (None when
            the target is not in view).
    """

    face: Face
    votes: int
    tags_seen: tuple[int, ...]
    tags_agreeing: tuple[int, ...]
    target_flipped: bool | None


@dataclass(frozen=True)
class BoxTagEstimate:
    """A box localised from its tags.

    Attributes:
        camera: name of the camera that saw it.
        stamp_s: capture time [s].
        T_world_box: box pose in the world [m].
        T_camera_box: box pose in the camera's optical frame [m].
        T_world_target: pose of each visible face's target tag in the world [m].
        T_world_palm: palm target pose per grasp face in the world [m]: origin on the face
            centre (plus the standoff), z into the box, y along box +z, x = y × z.
        votes: total agreeing tags over the faces used.
        face_votes: the vote on each face in view.
        reprojection_px: RMS corner reprojection error of the refined pose [px].
        faces_used: the faces whose tags gave the pose.
    """

    camera: str
    stamp_s: float
    T_world_box: np.ndarray
    T_camera_box: np.ndarray
    T_world_target: dict[str, np.ndarray]
    T_world_palm: dict[str, np.ndarray]
    votes: int
    face_votes: tuple[FaceVote, ...]
    reprojection_px: float
    faces_used: tuple[Face, ...] = ()


@dataclass(frozen=True)
class TagsNotFound:
    """Too few tags to localise the box; ``message`` names the camera and the tags expected."""

    camera: str
    stamp_s: float
    expected_ids: tuple[int, ...]
    seen_ids: tuple[int, ...]
    message: str
    face_votes: tuple[FaceVote, ...] = field(default=())


class FaceVoteResult(NamedTuple):
    """The vote on one face and the pose solution each agreeing tag contributes.

    Attributes:
        vote: the vote.
        T_camera_tag: chosen solution per agreeing tag id, optical frame [m].
    """

    vote: FaceVote
    T_camera_tag: dict[int, np.ndarray]


class RefinedBoxPose(NamedTuple):
    """The box pose refined on the corners of every agreeing tag.

    Attributes:
        T_camera_box: box pose in the optical frame [m].
        reprojection_px: RMS corner reprojection error [px].
    """

    T_camera_box: np.ndarray
    reprojection_px: float


def palm_pose(T_box_face_: np.ndarray, standoff_m: float) -> np.ndarray:
    """Palm target on a face: z into the box, y along box +z (or face y on top/bottom faces)."""
    z = -T_box_face_[:3, 2]
    up = np.array([0.0, 0.0, 1.0])
    y = up - z * (up @ z)
    if np.linalg.norm(y) < 1e-6:
        y = T_box_face_[:3, 1].copy()
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    T[:3, 3] = T_box_face_[:3, 3] - z * standoff_m
    return T


class BoxTagLocaliser:
    """Localises one tagged box from tag detections in one camera image."""

    def __init__(self, layout: BoxTagLayout, params: BoxTagLocaliserParams | None = None) -> None:
        self.layout = layout
        self.params = params or BoxTagLocaliserParams()
        # the layout is frozen: each tag's pose and corners in the box frame, and the palm
        # targets in the box frame, once (per image they were rebuilt ~20 times)
        self._T_box_tag = {i: _read_only(layout.T_box_tag(i)) for i in layout.tag_ids()}
        self._corners_in_box = {
            i: _read_only(tag_object_points(layout.tag(i).size_m) @ T[:3, :3].T + T[:3, 3])
            for i, T in self._T_box_tag.items()
        }
        ext = np.asarray(layout.extents_m)
        self._T_box_palm = {
            f: _read_only(palm_pose(T_box_face(ext, f), self.params.palm_standoff_m))
            for f in GRASP_FACES
        }

    def compute_candidates(
        self, detections: Sequence[TagDetection], K: np.ndarray, dist: np.ndarray
    ) -> dict[int, TagPoseCandidates]:
        """Both pose solutions of every detected tag that belongs to this box."""
        known = set(self.layout.tag_ids())
        return {
            d.tag_id: estimate_tag_pose(
                d.tag_id, d.corners_px, self.layout.tag(d.tag_id).size_m, K, dist
            )
            for d in detections
            if d.tag_id in known
        }

    def vote_face(self, face: Face, candidates: dict[int, TagPoseCandidates]) -> FaceVoteResult:
        """Majority vote on a face's orientation; returns the vote and each agreeing tag's pose.

        Every solution's face normal (tag z in the camera frame) is a candidate; the one that
        most tags agree with wins, ties broken by the smaller summed reprojection error.
        """
        ids = [i for i in self.layout.tag_ids(face) if i in candidates]
        # every solution's normal against every solution's normal: angles[a, b] [rad]
        normals = np.concatenate([candidates[i].T_camera_tag[:, :3, 2] for i in ids])
        angles = np.arccos(np.clip(normals @ normals.T, -1.0, 1.0)).tolist()
        solutions = [(i, len(candidates[i].T_camera_tag)) for i in ids]
        errors = {i: candidates[i].reprojection_px.tolist() for i in ids}
        best: tuple[int, float] | None = None
        chosen: dict[int, int] = {}
        for row in angles:
            pick: dict[int, int] = {}
            err = 0.0
            col = 0
            for i, count in solutions:
                tag_angles = row[col : col + count]
                col += count
                k = tag_angles.index(min(tag_angles))  # the first smallest, as argmin
                if tag_angles[k] < self.params.vote_angle_rad:
                    pick[i] = k
                    err += errors[i][k]
            key = (len(pick), -err)
            if best is None or key > best:
                best, chosen = key, pick
        target_id = self.layout.target_id(face)
        flipped: bool | None = None
        if target_id is not None and target_id in candidates:
            flipped = chosen.get(target_id, -1) != 0
        vote = FaceVote(
            face=face,
            votes=len(chosen),
            tags_seen=tuple(ids),
            tags_agreeing=tuple(sorted(chosen)),
            target_flipped=flipped,
        )
        return FaceVoteResult(vote, {i: candidates[i].T_camera_tag[k] for i, k in chosen.items()})

    def refine(
        self,
        tag_poses: dict[int, np.ndarray],
        detections: dict[int, TagDetection],
        K: np.ndarray,
        dist: np.ndarray,
    ) -> RefinedBoxPose:
        """Box pose in the camera frame refined on every agreeing tag's corners, and its RMS [px].

        Starts from the target tag's chosen solution when it agrees, else from the tag with
        the most image area.
        """
        import cv2  # on first use, so that discovering node types does not load OpenCV

        targets = {t.tag_id for t in self.layout.tags if t.role == "target"}
        start = next((i for i in tag_poses if i in targets), None)
        if start is None:
            start = max(
                tag_poses,
                key=lambda i: cv2.contourArea(detections[i].corners_px.astype(np.float32)),
            )
        T_camera_box0 = tag_poses[start] @ np.linalg.inv(self._T_box_tag[start])
        obj_pts = np.concatenate([self._corners_in_box[i] for i in tag_poses])
        img_pts = np.concatenate([detections[i].corners_px for i in tag_poses])
        rvec, tvec = T_to_rvec_tvec(T_camera_box0)
        # solvePnPRefineLM refines (3, 1) arrays; flat (3,) ones come back unchanged.
        rvec, tvec = cv2.solvePnPRefineLM(
            obj_pts, img_pts, K, dist, rvec.reshape(3, 1).copy(), tvec.reshape(3, 1).copy()
        )
        T_camera_box = rvec_tvec_to_T(rvec, tvec)
        residual = project_points(obj_pts, T_camera_box, K, dist) - img_pts
        return RefinedBoxPose(T_camera_box, float(np.sqrt(np.mean(np.sum(residual**2, axis=1)))))

    def localise(
        self,
        detections: Sequence[TagDetection],
        K: np.ndarray,
        dist: np.ndarray,
        T_world_camera: np.ndarray,
        camera: str,
        stamp_s: float = 0.0,
    ) -> BoxTagEstimate | TagsNotFound:
        """The box pose in the world from one image's detections, or why it could not be found.

        Args:
            detections: tags found in the image (other boxes' tags are ignored).
            K: 3x3 camera matrix [px].
            dist: distortion coefficients (OpenCV order).
            T_world_camera: pose of the optical frame in the world at capture [m].
            camera: camera name, for the messages.
            stamp_s: capture time [s].
        """
        K = np.asarray(K, dtype=float)
        dist = np.asarray(dist, dtype=float)
        candidates = self.compute_candidates(detections, K, dist)
        by_id = {d.tag_id: d for d in detections}
        votes: list[FaceVote] = []
        agreeing: dict[int, np.ndarray] = {}
        for face in self.layout.faces():
            if not any(i in candidates for i in self.layout.tag_ids(face)):
                continue
            vote, poses = self.vote_face(face, candidates)
            votes.append(vote)
            if vote.votes >= self.params.min_votes:
                agreeing.update(poses)
        expected = tuple(self.layout.tag_ids())
        seen = tuple(sorted(candidates))
        if not agreeing:
            best = max((v.votes for v in votes), default=0)
            return TagsNotFound(
                camera,
                stamp_s,
                expected,
                seen,
                f"camera '{camera}' sees tags {list(seen)} of the box's {list(expected)}: "
                f"at most {best} agree on a face, need {self.params.min_votes}",
                tuple(votes),
            )
        T_camera_box, rms = self.refine(agreeing, by_id, K, dist)
        if rms > self.params.max_reprojection_px:
            return TagsNotFound(
                camera,
                stamp_s,
                expected,
                seen,
                f"camera '{camera}': box pose from tags {sorted(agreeing)} reprojects with "
                f"{rms:.2f} px RMS, above {self.params.max_reprojection_px} px",
                tuple(votes),
            )
        T_world_box = np.asarray(T_world_camera, dtype=float) @ T_camera_box
        used = [v for v in votes if v.votes >= self.params.min_votes]
        return BoxTagEstimate(
            camera=camera,
            stamp_s=stamp_s,
            T_world_box=T_world_box,
            T_camera_box=T_camera_box,
            T_world_target={
                v.face: T_world_box @ self._T_box_tag[tid]
                for v in used
                if (tid := self.layout.target_id(v.face)) is not None
            },
            T_world_palm={f: T_world_box @ T for f, T in self._T_box_palm.items()},
            votes=sum(v.votes for v in used),
            face_votes=tuple(votes),
            reprojection_px=rms,
            faces_used=tuple(v.face for v in used),
        )


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a
