"""The tag detector's edge refinement: the batched corner fit equals the per-edge one."""

from __future__ import annotations

import numpy as np

from skills.perception.tag_detector import _corners_of_lines, _fit_line, _intersect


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
