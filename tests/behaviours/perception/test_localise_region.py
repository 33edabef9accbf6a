"""The continuous tag localiser's region of interest: the same estimates as whole images, a
whole image every full_frame_every-th capture and after a miss, and a lost box still fails."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from behaviours.context import LeafContext
from behaviours.perception.localise_box_tags import LocaliseBoxTags, LocaliseBoxTagsParams
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world
from executive.bus import EventBus
from executive.metrics import RunMetrics


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def track(
    world: MujocoWorld, params: LocaliseBoxTagsParams, ticks: int
) -> tuple[LocaliseBoxTags, RunMetrics, EventBus, list[Status]]:
    """Tick a continuous localiser every 10 ms for ``ticks`` ticks (or until it stops)."""
    bus = EventBus(mirror_blackboard=False)
    metrics = RunMetrics(clock=bus.now_s)
    leaf = LocaliseBoxTags("track", params)
    leaf.setup(context=LeafContext(world=world, events=bus, metrics=metrics))
    statuses = []
    for _ in range(ticks):
        bus.deliver(world.now_s())
        leaf.tick_once()
        statuses.append(leaf.status)
        if leaf.status != Status.RUNNING:
            break
        world.advance(0.01)
    return leaf, metrics, bus, statuses


def test_region_looks_give_the_whole_images_estimates_with_a_whole_image_every_third() -> None:
    params = {"continuous": True, "period_s": 0.05, "full_frame_every": 3}
    boxes = {}
    for roi in (True, False):
        world = build_world("torso_dual_arm", seed=1, options={"render": "thread"})
        assert isinstance(world, MujocoWorld)
        with world:
            leaf, metrics, _, _ = track(
                world, LocaliseBoxTagsParams(**params, region_of_interest=roi), 30
            )
            leaf.stop(Status.INVALID)
            boxes[roi] = np.array([s.value for s in metrics.samples("track.box_m")])
            if roi:
                # 6 captures per camera at t = 0, 0.05, ..., 0.25 s: whole, region, region,
                # whole, region, region
                assert metrics.metrics["track.region_looks"] == 2 * 4
    assert boxes[True].shape == boxes[False].shape == (6, 3)
    assert np.abs(boxes[True] - boxes[False]).max() < 2e-4  # [m]


def test_a_box_that_leaves_the_region_is_searched_for_everywhere_and_then_lost() -> None:
    world = build_world("torso_dual_arm", seed=1, options={"render": "thread"})
    assert isinstance(world, MujocoWorld)
    with world:
        params = LocaliseBoxTagsParams(
            cameras=("left_wrist",),
            continuous=True,
            period_s=0.05,
            lost_after_s=0.2,
            region_of_interest=True,
        )
        leaf, metrics, bus, statuses = track(world, params, 12)  # t = 0 .. 0.11 s: found
        assert set(statuses) == {Status.RUNNING} and len(metrics.samples("track.votes")) == 3
        # the box jumps half a metre up, out of the camera's view
        qadr = world.model.jnt_qposadr[world.model.joint("box_free").id]
        world.data.qpos[qadr + 2] += 0.5
        mujoco.mj_forward(world.model, world.data)
        for _ in range(60):
            bus.deliver(world.now_s())
            leaf.tick_once()
            if leaf.status != Status.RUNNING:
                break
            world.advance(0.01)
        assert leaf.status == Status.FAILURE and "left_wrist" in leaf.feedback_message
        leaf.stop(Status.FAILURE)
        # looks at 0, 0.05, 0.10 s found it (whole, region, region); 0.15 s: the region misses;
        # from 0.20 s on every look is of the whole image, until lost 0.2 s after 0.10 s
        assert metrics.metrics["track.region_looks"] == 3
        assert 0.30 <= world.now_s() <= 0.36
