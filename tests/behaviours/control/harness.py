"""A small harness for ticking control leaves against a real MuJoCo world (not a test module)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.context import LeafContext
from drivers.interfaces import World
from drivers.scenes import build_world
from executive.bus import EventBus
from executive.metrics import RunMetrics


class Harness:
    """World + event bus + metrics; ``run`` ticks leaves and advances 10 ms between ticks."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.bus = EventBus(mirror_blackboard=False)
        self.metrics = RunMetrics(clock=world.now_s)
        self.ctx = LeafContext(world=world, events=self.bus, metrics=self.metrics)

    def setup(self, *leaves: py_trees.behaviour.Behaviour) -> None:
        for leaf in leaves:
            leaf.setup(context=self.ctx)

    def run(
        self,
        leaves: Iterable[py_trees.behaviour.Behaviour],
        seconds: float,
        until: Callable[[list[Status]], bool] | None = None,
        each: Callable[[float], None] | None = None,
    ) -> list[Status]:
        """Tick every leaf each 10 ms for up to ``seconds``; stop when ``until(statuses)``."""
        leaves = list(leaves)
        statuses = [Status.INVALID] * len(leaves)
        for _ in range(round(seconds / 0.01)):
            self.bus.deliver(self.world.now_s())
            if each is not None:
                each(self.world.now_s())
            for leaf in leaves:
                leaf.tick_once()
            statuses = [leaf.status for leaf in leaves]
            if until is not None and until(statuses):
                return statuses
            self.world.advance(0.01)
        return statuses


def set_key(key: str, value: object) -> None:
    py_trees.blackboard.Blackboard.set(key, value)


@pytest.fixture
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def torso_world(seed: int = 1) -> World:
    return build_world("torso_dual_arm", seed, {"randomize": False})


BOX_EXTENTS_M = (0.20, 0.30, 0.20)  # the torso scene's nominal box (randomize=False)


def halt(*leaves: py_trees.behaviour.Behaviour) -> None:
    for leaf in leaves:
        if leaf.status is Status.RUNNING:
            leaf.stop(Status.INVALID)


def relative_position(T_a: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    return (np.linalg.inv(T_a) @ T_b)[:3, 3]
