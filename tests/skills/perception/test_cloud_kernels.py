"""The compiled cloud products equal numpy's (OpenBLAS) products bit for bit."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from skills.perception import cloud_kernels, plane
from skills.perception.depth_cloud import transform_points


def _clouds() -> list[np.ndarray]:
    """Clouds of a few sizes (the BLAS kernel's tails) and scales, one with repeated points."""
    rng = np.random.default_rng(7)
    clouds = [
        rng.normal(size=(n, 3)) * rng.uniform(0.001, 50.0, size=(n, 1))
        for n in (64, 65, 67, 1001, 30011)
    ]
    clouds.append(np.repeat(rng.uniform(-2.0, 2.0, size=(50, 3)), 3, axis=0))
    return clouds


def test_the_blas_order_holds_on_this_machine() -> None:
    # the kernels are used only where this holds; elsewhere every caller keeps numpy's product
    assert cloud_kernels.matches_blas()


@pytest.mark.parametrize("k", range(6))
def test_transform_equals_numpys_product_to_the_bit(k: int) -> None:
    rng = np.random.default_rng(100 + k)
    points = _clouds()[k]
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = q, rng.normal(size=3)
    expected = points @ T[:3, :3].T + T[:3, 3]
    got = transform_points(T, points)
    assert got.dtype == np.float64 and got.shape == points.shape
    assert np.array_equal(got, expected)
    strided = np.asfortranarray(points)  # not C-ordered: the kernel takes a copy
    assert np.array_equal(transform_points(T, strided), expected)


def test_small_or_float32_clouds_keep_numpys_product() -> None:
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.2, 0.3)
    small = np.arange(12.0).reshape(4, 3)
    assert np.array_equal(transform_points(T, small), small @ T[:3, :3].T + T[:3, 3])
    f32 = np.ones((100, 3), dtype=np.float32)
    assert transform_points(T, f32).dtype == (f32 @ T[:3, :3].T).dtype


@pytest.mark.parametrize("k", range(6))
def test_plane_counts_equal_numpys_at_every_threshold(k: int) -> None:
    rng = np.random.default_rng(200 + k)
    points = _clouds()[k]
    normals = rng.normal(size=(41, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = rng.normal(size=41)
    d = np.abs(points @ normals.T + offsets)
    # thresholds exactly at products: one ulp off in any product moves a count
    for distance in (0.0, float(np.median(d)), float(d[3, 7]), float(d[-1, 40]), 1e9):
        got = cloud_kernels.plane_inlier_counts(points, normals, offsets, distance)
        assert got is not None
        assert np.array_equal(got, np.count_nonzero(d <= distance, axis=0))


def test_fit_plane_is_the_same_with_and_without_the_kernel(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(3)
    table = np.column_stack([rng.uniform(-0.5, 0.5, (3000, 2)), rng.normal(0.7, 0.002, 3000)])
    box = rng.uniform((-0.1, -0.1, 0.7), (0.1, 0.1, 0.9), (2000, 3))
    cloud = np.vstack([table, box])
    up = np.array([0.0, 0.0, 1.0])
    with_kernel = plane.fit_plane(cloud, 0.005, 200, up_hint=up, seed=4)
    monkeypatch.setattr(cloud_kernels, "plane_inlier_counts", lambda *a: None)
    without = plane.fit_plane(cloud, 0.005, 200, up_hint=up, seed=4)
    assert np.array_equal(with_kernel.normal, without.normal)
    assert with_kernel.offset_m == without.offset_m
    assert np.array_equal(with_kernel.inliers, without.inliers)
    assert 2900 < with_kernel.inliers.sum() < 3300  # the table's points


def test_a_kernel_off_by_one_ulp_is_caught_and_numpy_is_used(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    real = cloud_kernels._transform

    def off(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = real(points, R, t)
        out[5, 1] = np.nextafter(out[5, 1], np.inf)
        return out

    monkeypatch.setattr(cloud_kernels, "_transform", off)
    cloud_kernels.matches_blas.cache_clear()
    try:
        assert not cloud_kernels.matches_blas()
        points = _clouds()[3]
        assert cloud_kernels.plane_inlier_counts(points, np.eye(3), np.zeros(3), 1.0) is None
        T = np.eye(4)
        assert np.array_equal(transform_points(T, points), points @ T[:3, :3].T + T[:3, 3])
    finally:
        cloud_kernels.matches_blas.cache_clear()


def test_a_kernel_lets_other_threads_run_meanwhile() -> None:
    """The depth jobs run the kernels on a worker thread for tens of ms: the tick thread (here
    the test's) must get the GIL meanwhile, as it did while numpy's BLAS product ran."""
    rng = np.random.default_rng(3)
    points = rng.normal(size=(40_000, 3))
    normals = rng.normal(size=(1500, 3))
    offsets = rng.normal(size=1500)
    cloud_kernels.plane_inlier_counts(points[:64], normals[:2], offsets[:2], 0.1)  # compiled
    span: list[float] = []

    def job() -> None:
        span.append(time.perf_counter())
        cloud_kernels.plane_inlier_counts(points, normals, offsets, 0.1)
        span.append(time.perf_counter())

    worker = threading.Thread(target=job)
    stamps = []
    worker.start()
    try:
        while worker.is_alive():
            stamps.append(time.perf_counter())
            time.sleep(0.0005)  # gives the GIL up and takes it back: only free while it is free
    finally:
        worker.join(timeout=30.0)
    assert not worker.is_alive() and len(span) == 2
    during = [s for s in stamps if span[0] < s < span[1]]
    # holding the GIL the kernel would leave at most one stamp at each end of its call
    assert len(during) >= 5, f"{len(during)} stamps in {span[1] - span[0]:.3f} s"
