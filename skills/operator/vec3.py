"""Norm and cross product of one 3-vector, at a fraction of numpy's per-call cost.

For code that runs per frame or per servo step: the operator's decoders (a dozen joints at the
tracker's frame rate), the wrist F/T sensor's tool compensation, grasp targets.
``np.linalg.norm`` costs 2-5 us and ``np.cross`` about 20 us per call in dispatch alone.
:func:`norm` is ``np.linalg.norm``'s own formula for a real vector (``sqrt(x . x)``, the same
dot product), so it returns the same float; :func:`cross` is the cross product's three
differences of products, as ``np.cross`` computes them.

The ``*3`` functions do the same on 3 floats (a tuple or a list, e.g. an array's ``tolist()``)
for code that does a dozen operations per frame: ``dot3`` sums left to right as numpy's dot of
two 3-vectors does (no fused multiply-add; ``tests/skills/operator/test_vec3.py`` checks it on
random vectors), so a decoder on floats computes the floats it computed on arrays.

Products of 3x3 matrices (and a 3x3 matrix times a vector) are not written on floats: numpy's
matmul calls OpenBLAS, whose kernels fuse multiply-adds (a 3x3 product's entry is
``fma(a2, b2, fma(a1, b1, a0 * b0))`` here, the matrix-vector kernel sums in yet another way),
and Python 3.11 has no ``fma``; a plain loop differs from numpy in the last bits of most
products, so decoders keep those products in numpy.
"""

from __future__ import annotations

import math

import numpy as np


def norm(v: np.ndarray) -> float:
    """Euclidean norm of a contiguous real vector (equal to ``float(np.linalg.norm(v))``)."""
    return math.sqrt(float(v.dot(v)))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (equal to ``np.cross(a, b)``), shape (3,)."""
    (ax, ay, az), (bx, by, bz) = a.tolist(), b.tolist()
    return np.array((ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx))


Vec3 = tuple[float, float, float] | list[float]
"""A 3-vector as floats."""


def sub3(a: Vec3, b: Vec3) -> tuple[float, float, float]:
    """``a - b``."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot3(a: Vec3, b: Vec3) -> float:
    """``a . b`` summed left to right (equal to ``float(np.dot(a, b))`` for 3-vectors)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm3(a: Vec3) -> float:
    """``sqrt(a . a)`` (equal to :func:`norm` of the array)."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def cross3(a: Vec3, b: Vec3) -> tuple[float, float, float]:
    """``a x b`` (equal to :func:`cross` of the arrays)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def scaled3(a: Vec3, k: float) -> tuple[float, float, float]:
    """``a / k`` per component (as numpy divides an array by a float)."""
    return (a[0] / k, a[1] / k, a[2] / k)
