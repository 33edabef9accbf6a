"""Gripper targets at a box's faces, and the box extent measured between two grasp faces."""

from __future__ import annotations

import numpy as np
import pytest

from ambidex.errors import SkillError
from skills.control.grasp_targets import (
    FACE_NORMALS,
    along_face,
    face_frames,
    face_target,
    grasp_axis,
    measured_extents,
    nearest_face_targets,
    targets_at_faces,
)
from skills.control.orientation import matrix_from_rotation_vector

EXTENTS_M = np.array([0.20, 0.30, 0.25])


def _box() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = matrix_from_rotation_vector(np.array([0.0, 0.0, 0.4]))
    T[:3, 3] = [0.6, 0.0, 1.0]
    return T


def test_measured_extents_replaces_only_the_extent_between_the_two_faces() -> None:
    T_box = _box()
    y_world = T_box[:3, 1]
    a = T_box[:3, 3] + 0.16 * y_world + 0.03 * T_box[:3, 0]  # off-centre points on the faces
    b = T_box[:3, 3] - 0.17 * y_world - 0.05 * T_box[:3, 2]
    out = measured_extents(T_box, EXTENTS_M, ("+y", "-y"), a, b)
    np.testing.assert_allclose(out, [0.20, 0.33, 0.25], atol=1e-12)
    np.testing.assert_allclose(EXTENTS_M, [0.20, 0.30, 0.25])  # the input is not changed
    same = measured_extents(T_box, EXTENTS_M, ("-y", "+y"), b, a)  # order does not matter
    np.testing.assert_allclose(same, out, atol=1e-12)


def test_measured_extents_rejects_faces_that_are_unknown_or_not_opposite() -> None:
    p = np.zeros(3)
    with pytest.raises(SkillError, match="'y'"):
        measured_extents(_box(), EXTENTS_M, ("y", "-y"), p, p)
    with pytest.raises(SkillError, match="not opposite"):
        measured_extents(_box(), EXTENTS_M, ("+x", "-y"), p, p)
    with pytest.raises(SkillError, match="two faces"):
        measured_extents(_box(), EXTENTS_M, ("+x",), p, p)


def test_face_target_approaches_along_the_inward_normal_keeping_the_finger_line() -> None:
    T_box = _box()
    T_g = np.eye(4)
    T_g[:3, :3] = matrix_from_rotation_vector(np.array([0.3, 0.1, 0.0]))
    T = face_target(T_box, EXTENTS_M, "+y", T_g, 0.05)
    n = T_box[:3, 1]
    np.testing.assert_allclose(T[:3, 3], T_box[:3, 3] + (0.15 + 0.05) * n, atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], -n, atol=1e-12)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    x_g = T_g[:3, 0] - (T_g[:3, 0] @ n) * n
    assert T[:3, 0] @ x_g == pytest.approx(np.linalg.norm(x_g))  # the smallest turn
    with pytest.raises(SkillError, match=r"unknown face '\+w'"):
        face_target(T_box, EXTENTS_M, "+w", T_g, 0.05)


def test_nearest_face_targets_gives_each_gripper_its_own_nearest_face() -> None:
    T_box = _box()
    left, right = np.eye(4), np.eye(4)
    left[:3, 3] = T_box[:3, 3] + 0.4 * T_box[:3, 1]
    right[:3, 3] = T_box[:3, 3] - 0.4 * T_box[:3, 1]
    T_l, T_r = nearest_face_targets(T_box, EXTENTS_M, ("-y", "+y"), [left, right], 0.02)
    np.testing.assert_allclose(T_l[:3, 2], -T_box[:3, 1], atol=1e-12)
    np.testing.assert_allclose(T_r[:3, 2], T_box[:3, 1], atol=1e-12)
    with pytest.raises(SkillError, match="a face per gripper"):
        nearest_face_targets(T_box, EXTENTS_M, ("+y",), [left, right], 0.02)


def test_along_face_drops_the_offset_along_the_normal_whatever_its_length() -> None:
    n = np.array([0.0, 2.0, 0.0])  # not normalised
    np.testing.assert_allclose(along_face(np.array([0.01, 0.03, 0.05]), n), [0.01, 0.0, 0.05])
    tilted = np.array([1.0, 1.0, 0.0])
    out = along_face(np.array([0.0, 0.1, 0.0]), tilted)
    assert abs(out @ tilted) < 1e-15
    np.testing.assert_allclose(out, [-0.05, 0.05, 0.0], atol=1e-15)
    with pytest.raises(SkillError, match="nonzero"):
        along_face(np.ones(3), np.zeros(3))


def _array_face_target(
    T_box: np.ndarray, extents: np.ndarray, face: str, T_g: np.ndarray, standoff: float
) -> np.ndarray:
    """The target on 3-vector arrays (the formula as written before the float version)."""
    n_box = FACE_NORMALS[face]
    n = T_box[:3, :3] @ n_box
    centre = T_box[:3, 3] + (0.5 * float(np.abs(n_box) @ extents) + standoff) * n
    z = -n
    x = T_g[:3, 0] - (T_g[:3, 0] @ z) * z
    x = x / np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, centre
    return T


def test_targets_from_face_frames_are_the_array_formula_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        T_box = np.eye(4)
        T_box[:3, :3] = matrix_from_rotation_vector(rng.normal(size=3))
        T_box[:3, 3] = rng.normal(size=3)
        grippers = []
        for _ in range(2):
            T_g = np.eye(4)
            T_g[:3, :3] = matrix_from_rotation_vector(rng.normal(size=3))
            T_g[:3, 3] = T_box[:3, 3] + 0.3 * rng.normal(size=3)
            grippers.append(T_g)
        frames = face_frames(T_box, EXTENTS_M, ("+y", "-y"), 0.01)
        got = targets_at_faces(frames, grippers)
        assert [f.face for f in frames] == ["+y", "-y"]
        dists = [np.linalg.norm(np.array(f.origin_m) - grippers[0][:3, 3]) for f in frames]
        first = ("+y", "-y")[int(np.argmin(dists))]
        second = "-y" if first == "+y" else "+y"
        for T, face, T_g in zip(got, (first, second), grippers, strict=True):
            assert T.tobytes() == _array_face_target(T_box, EXTENTS_M, face, T_g, 0.01).tobytes()
        assert [T.tobytes() for T in got] == [
            T.tobytes()
            for T in nearest_face_targets(T_box, EXTENTS_M, ("+y", "-y"), grippers, 0.01)
        ]


def test_grasp_axis_is_the_axis_between_opposite_faces_and_rejects_others() -> None:
    assert [grasp_axis(f) for f in (("+x", "-x"), ("-y", "+y"), ("+z", "-z"))] == [0, 1, 2]
    for faces in (("+x", "-y"), ("y", "-y"), ("+x",), ("+x", "+x")):
        with pytest.raises(SkillError):
            grasp_axis(faces)
