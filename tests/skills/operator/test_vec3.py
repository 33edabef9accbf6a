"""The float 3-vector helpers compute the floats numpy computes on the arrays (bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

from skills.operator.vec3 import cross, cross3, dot3, norm, norm3, scaled3, sub3


def _same(a: object, b: object) -> bool:
    """Equal bit for bit (so -0.0 differs from 0.0), as float64 arrays."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return x.shape == y.shape and bool(np.array_equal(x.view(np.int64), y.view(np.int64)))


@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e3])
def test_float_helpers_equal_numpy_on_random_vectors(scale: float) -> None:
    rng = np.random.default_rng(7)
    A = rng.normal(0.0, scale, size=(5000, 3))
    B = rng.normal(0.0, 1.0, size=(5000, 3))
    A[:5] = 0.0  # zeros and negative zeros too
    B[:5] = -0.0
    for a, b in zip(A, B, strict=True):
        x, y = a.tolist(), b.tolist()
        assert dot3(x, y) == float(a.dot(b)) == float(a @ b)
        assert norm3(x) == norm(a) == float(np.linalg.norm(a))
        assert _same(cross3(x, y), cross(a, b))
        assert _same(cross3(x, y), np.cross(a, b))
        assert _same(sub3(x, y), a - b)
        k = norm(b) or 1.0
        assert _same(scaled3(x, k), a / k)
