"""The tag detector's edge refinement: the batched edge frames and corner fit equal the
per-edge ones."""

from __future__ import annotations

import numpy as np

from skills.perception.tag_detector import _corners_of_lines, _edge_frames, _fit_line, _intersect


def test_the_batched_corner_fit_equals_the_per_edge_fit_and_intersection_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(3, 18))
        centre = rng.uniform(50.0, 600.0, 2)
        side = rng.uniform(12.0, 200.0)
        square = centre + side / 2 * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
        t = np.linspace(0.2, 0.8, n)[:, None]
        # noisy crossings along each edge k, from corner k to corner k + 1
        edges = np.stack(
            [square[k] + t * (square[(k + 1) % 4] - square[k]) for k in range(4)]
        ) + rng.normal(0.0, 0.3, (4, n, 2))
        batched = _corners_of_lines(edges)
        assert batched is not None
        lines = [_fit_line(edges[k]) for k in range(4)]
        for k in range(4):
            before, after = lines[(k - 1) % 4], lines[k]
            x = _intersect(before[0], before[1], after[0], after[1])
            assert x is not None
            assert x.tobytes() == batched[k].tobytes()  # the same LAPACK calls per matrix


def test_parallel_adjacent_edges_give_no_batched_corners() -> None:
    t = np.linspace(0.0, 1.0, 5)[:, None]
    line = np.hstack([t * 100.0, np.zeros_like(t)])
    edges = np.stack([line + np.array([0.0, 10.0 * k]) for k in range(4)])  # all parallel
    assert _corners_of_lines(edges) is None


def test_the_batched_edge_frames_equal_the_per_edge_loop_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    for _ in range(500):
        samples = int(rng.integers(3, 16))
        # a skewed quadrilateral, either winding, at any scale and place in a 640 x 480 image
        corners = rng.uniform(0.0, 640.0, 2) + rng.uniform(5.0, 300.0) * (
            np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
            + rng.normal(0.0, 0.2, (4, 2))
        )
        if rng.random() < 0.5:
            corners = corners[::-1].copy()
        centre = corners.mean(axis=0)
        normals, bases = _edge_frames(corners, centre, samples)
        ts = np.linspace(0.2, 0.8, samples)
        for k in range(4):  # the loop the batched frames replace
            a, b = corners[k], corners[(k + 1) % 4]
            d = (b - a) / np.linalg.norm(b - a)
            n = np.array([d[1], -d[0]])
            if n @ (a - centre) < 0:
                n = -n
            assert n.tobytes() == normals[k].tobytes()
            base = a[None, :] + ts[:, None] * (b - a)[None, :]
            assert base.tobytes() == bases[k].tobytes()
