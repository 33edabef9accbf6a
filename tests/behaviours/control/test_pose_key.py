"""``PoseKey`` checks a read-only pose once per value written and re-reads anything else."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import py_trees
import pytest
from py_trees.blackboard import Blackboard

from ambidex.errors import BehaviourError
from behaviours.control.common import PoseKey


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    Blackboard.clear()
    yield
    Blackboard.clear()


def _key() -> PoseKey:
    client = py_trees.blackboard.Client(name="leaf")
    client.register_key("/box/pose", access=py_trees.common.Access.READ)
    return PoseKey(client, "/box/pose", "leaf")


def test_pose_key_returns_one_read_only_copy_per_read_only_value_written() -> None:
    key = _key()
    assert key.read() is None
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.0, 1.0]
    T.setflags(write=False)
    Blackboard.set("/box/pose", T)
    first = key.read()
    assert first is not None and first is not T and np.array_equal(first, T)
    assert not first.flags.writeable and key.read() is first
    moved = T.copy()
    moved[0, 3] = 0.6
    moved.setflags(write=False)
    Blackboard.set("/box/pose", moved)
    second = key.read()
    assert second is not None and second[0, 3] == 0.6


def test_pose_key_reads_a_writable_pose_again_on_every_read() -> None:
    key = _key()
    T = np.eye(4)
    Blackboard.set("/box/pose", T)
    assert key.read()[0, 3] == 0.0  # type: ignore[index]
    T[0, 3] = 0.25  # changed in place by its writer
    assert key.read()[0, 3] == 0.25  # type: ignore[index]
    T[1, 1] = np.nan
    with pytest.raises(BehaviourError, match="not a finite 4x4 pose"):
        key.read()
