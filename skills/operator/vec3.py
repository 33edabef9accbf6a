"""Norm and cross product of one 3-vector, at a fraction of numpy's per-call cost.

For code that runs per frame or per servo step: the operator's decoders (a dozen joints at the
tracker's frame rate), the wrist F/T sensor's tool compensation, grasp targets.
``np.linalg.norm`` costs 2-5 us and ``np.cross`` about 20 us per call in dispatch alone.
:func:`norm` is ``np.linalg.norm``'s own formula for a real vector (``sqrt(x . x)``, the same
dot product), so it returns the same float; :func:`cross` is the cross product's three
differences of products, as ``np.cross`` computes them.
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
