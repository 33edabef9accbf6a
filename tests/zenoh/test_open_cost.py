"""A session open under a served world's lock costs little: the ``hybrid`` kind's reduced model
is built once per arm (``skills.control.kinds.hybrid.reduced_model``), by the world's kind
warm-up before it serves, not by each open."""

from __future__ import annotations

import pytest

from ambidex.session import ControllerSpec
from drivers.scenes import build_world
from drivers.zenoh.kind_warmup import warm_controller_kinds
from skills.control.kinds import hybrid
from skills.kinematics.model import RobotModel


def test_after_the_warm_up_a_hybrid_open_reduces_no_model(monkeypatch: pytest.MonkeyPatch) -> None:
    world = build_world("dual_panda", 1, {})
    try:
        warm = warm_controller_kinds(world.robot.arms)
        assert ("left", "hybrid") in warm.built and ("right", "hybrid") in warm.built
        calls: list[tuple[str, ...]] = []
        original = RobotModel.reduced

        def counted(self: RobotModel, joint_names: tuple[str, ...]) -> RobotModel:
            calls.append(tuple(joint_names))
            return original(self, joint_names)

        monkeypatch.setattr(RobotModel, "reduced", counted)
        world.keepalive()
        for arm in ("left", "right", "left"):
            handle = world.robot.arms[arm].open_session(ControllerSpec("hybrid"))
            world.advance(0.002)
            assert handle.status().state.value in ("open", "running")
        assert calls == []  # every open found its arm's reduced model in the cache
        ctx = world.robot.arms["left"].context()
        assert hybrid.reduced_model(ctx.model, ctx.joint_names) is hybrid.reduced_model(
            ctx.model, list(ctx.joint_names)
        )
    finally:
        world.close()
