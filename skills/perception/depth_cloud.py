"""Depth image to 3D points with pinhole intrinsics, and rigid transforms of point sets."""

from __future__ import annotations

import numpy as np

from ambidex.errors import SkillError
from skills.perception import cloud_kernels


def depth_to_points(depth_m: np.ndarray, K: np.ndarray, stride: int = 1) -> np.ndarray:
    """Points (n, 3) [m] in the optical frame (x right, y down, z forward) of valid pixels.

    Args:
        depth_m: depth along the optical axis [m], shape (H, W); 0, negative or non-finite
            where invalid.
        K: 3x3 camera matrix [px].
        stride: use every ``stride``-th row and column (uniform downsampling).
    """
    if depth_m.ndim != 2:
        raise SkillError(f"depth image must be (H, W), got shape {depth_m.shape}")
    if stride < 1:
        raise SkillError(f"stride must be at least 1, got {stride}")
    d = depth_m[::stride, ::stride]
    rows, cols = np.nonzero(np.isfinite(d) & (d > 0))
    z = d[rows, cols].astype(np.float64)
    x = (cols * stride - K[0, 2]) * (z / K[0, 0])
    y = (rows * stride - K[1, 2]) * (z / K[1, 1])
    return np.column_stack([x, y, z])


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Points (n, 3) given in frame b, expressed in frame a (numpy's ``points_b @ R.T + t``
    floats, computed on one thread: ``cloud_kernels``)."""
    return cloud_kernels.transform(np.asarray(points_b), T_a_b[:3, :3], T_a_b[:3, 3])


def crop_box(points: np.ndarray, lower_m: np.ndarray, upper_m: np.ndarray) -> np.ndarray:
    """The points (n, 3) inside the axis-aligned box ``lower_m`` to ``upper_m`` [m]."""
    inside = np.all((points >= np.asarray(lower_m)) & (points <= np.asarray(upper_m)), axis=1)
    return points[inside]
