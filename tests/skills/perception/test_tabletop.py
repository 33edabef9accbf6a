"""Table-top segmentation shared by the cloud-box and grasp-point pipelines."""

from __future__ import annotations

import numpy as np

from skills.perception.stopwatch import StageTimer
from skills.perception.tabletop import TabletopParams, segment_tabletop

PARAMS = TabletopParams(np.array([0.0, 0.0, 1.0]), 0.01, 200, np.deg2rad(15.0), 20, 2.0, 0.03, 10)


def _scene(rng: np.random.Generator) -> np.ndarray:
    table = np.c_[rng.uniform(-0.5, 0.5, (3000, 2)), np.zeros(3000)]
    below = np.c_[rng.uniform(-0.5, 0.5, (200, 2)), rng.uniform(-0.3, -0.05, 200)]
    g = np.linspace(-0.05, 0.05, 12)
    box = np.array([(x, y, z) for x in g for y in g for z in np.linspace(0.02, 0.12, 12)])
    return np.vstack([table, below, box + np.array([0.2, 0.1, 0.0])])


def test_the_table_and_what_lies_below_it_go_and_the_object_on_it_is_the_largest_cluster() -> None:
    timer = StageTimer()
    pts, clusters, table = segment_tabletop(_scene(np.random.default_rng(0)), PARAMS, timer)
    assert table is not None
    np.testing.assert_allclose(np.abs(table.normal), [0.0, 0.0, 1.0], atol=1e-3)
    assert (pts[:, 2] > 0.005).all()
    obj = pts[clusters[0]]
    np.testing.assert_allclose(obj.mean(axis=0), [0.2, 0.1, 0.07], atol=0.01)
    assert set(timer.stages_ms) == {"plane", "outliers", "dbscan"}
