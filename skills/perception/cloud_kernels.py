"""Point-cloud products in compiled single-thread loops, equal to numpy's BLAS results bit for bit.

Two products of a cloud (n, 3) with a few 3-vectors dominated the depth jobs of systems B and C:
the camera-to-world transform of the whole cloud (``depth_cloud.transform_points``, ~300 000
points) and RANSAC's distances of every point to 200 candidate planes (``plane.fit_plane``).
numpy hands both to OpenBLAS's ``dgemm``, which splits them over two threads: the second thread's
CPU (and its spinning) doubled their cost on the run's CPU (transform 81 against 4 CPU-ms a cloud;
RANSAC 98 against 53 on 36 000 points), and RANSAC also built (n, 200) temporaries four times.

The kernels here compute each element as OpenBLAS's ``dgemm`` does with an inner dimension of 3,
a chain of fused multiply-adds in order ``fma(a2, b2, fma(a1, b1, a0 * b0))`` (LLVM's ``llvm.fma``
intrinsic), so their floats are numpy's bit for bit. That order belongs to the BLAS build and the
CPU's kernel, so :func:`matches_blas` checks it once per process on a fixed random cloud; where it
does not hold the callers keep numpy's product. No ``fastmath``; ``cache=True`` keeps the machine
code beside this file; ``nogil=True``: a kernel runs for tens of milliseconds on a depth job's
thread, and the tick (and a real-time servo loop) must go on meanwhile, as they did while
OpenBLAS's ``dgemm`` ran without the GIL.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

MIN_POINTS = 64
"""Clouds smaller than this keep numpy's product (a few microseconds either way)."""


@intrinsic
def _fma_intrinsic(typingctx: Any, a: Any, b: Any, c: Any) -> Any:  # pragma: no cover - compiled
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


_fma = cast(Callable[[float, float, float], float], _fma_intrinsic)
"""``fma(a, b, c)`` in the kernels (the intrinsic as compiled code calls it)."""


@njit(cache=True, nogil=True)  # tens of ms on a job thread: the tick and servo threads run
def _transform(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:  # pragma: no cover
    """``points @ R.T + t`` for points (n, 3), R (3, 3), t (3,), all C-ordered float64."""
    n = points.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        for j in range(3):
            out[i, j] = _fma(z, R[j, 2], _fma(y, R[j, 1], x * R[j, 0])) + t[j]
    return out


@njit(cache=True, nogil=True)
def _plane_counts(
    points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, distance_m: float
) -> np.ndarray:  # pragma: no cover - compiled; tested through its output
    """Per plane j, the number of points with ``|points @ normals[j] + offsets[j]| <= distance_m``
    (the product as numpy's ``points @ normals.T``), shape (m,)."""
    n = points.shape[0]
    m = normals.shape[0]
    counts = np.zeros(m, dtype=np.int64)
    for j in range(m):
        a, b, c, off = normals[j, 0], normals[j, 1], normals[j, 2], offsets[j]
        k = 0
        for i in range(n):
            d = _fma(points[i, 2], c, _fma(points[i, 1], b, points[i, 0] * a)) + off
            if abs(d) <= distance_m:
                k += 1
        counts[j] = k
    return counts


@functools.cache
def matches_blas() -> bool:
    """Whether the kernels give numpy's products bit for bit here (checked once, a few ms: the
    order of ``dgemm``'s multiply-adds depends on the BLAS build and the CPU)."""
    rng = np.random.default_rng(20261218)
    points = rng.normal(size=(4099, 3)) * rng.uniform(0.01, 100.0, size=(4099, 1))
    R = rng.normal(size=(3, 3))
    t = rng.normal(size=3)
    if not np.array_equal(_transform(points, R, t), points @ R.T + t):
        return False
    normals = rng.normal(size=(37, 3))
    offsets = rng.normal(size=37)
    d = points @ normals.T + offsets
    distance = float(np.median(np.abs(d)))
    # thresholds at the products themselves: a one-ulp difference would move a count
    edge = float(np.abs(d[17, 5]))
    return bool(
        np.array_equal(
            _plane_counts(points, normals, offsets, distance),
            np.count_nonzero(np.abs(d) <= distance, axis=0),
        )
        and np.array_equal(
            _plane_counts(points, normals, offsets, edge),
            np.count_nonzero(np.abs(d) <= edge, axis=0),
        )
    )


def _cloud(points: np.ndarray) -> np.ndarray | None:
    """``points`` as a C-ordered float64 (n, 3) array if the kernels take it, else None."""
    if points.dtype != np.float64 or points.ndim != 2 or points.shape[1] != 3:
        return None
    if len(points) < MIN_POINTS or not matches_blas():
        return None
    return np.ascontiguousarray(points)


def transform(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``points @ R.T + t``: points (n, 3) [m] rotated by R (3, 3) and moved by t (3,) [m],
    numpy's floats on one thread."""
    cloud = _cloud(points)
    if cloud is None:
        return points @ R.T + t
    return _transform(  # type: ignore[no-any-return]
        cloud, np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(t, dtype=float)
    )


def plane_inlier_counts(
    points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, distance_m: float
) -> np.ndarray | None:
    """Per candidate plane ``normals[j] · p + offsets[j] = 0``, the number of points (n, 3) [m]
    within ``distance_m`` [m] of it, shape (m,); None where the kernel does not apply (the
    caller's numpy product then)."""
    cloud = _cloud(points)
    if cloud is None:
        return None
    return _plane_counts(  # type: ignore[no-any-return]
        cloud,
        np.ascontiguousarray(normals, dtype=float),
        np.ascontiguousarray(offsets, dtype=float),
        float(distance_m),
    )


def warm_up() -> None:
    """Load (or compile, the first time on a machine) both kernels and run the BLAS check, at a
    leaf's setup rather than inside the first depth job."""
    matches_blas()
