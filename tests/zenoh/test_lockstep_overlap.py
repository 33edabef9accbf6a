"""Overlapped lock-step (``drivers.interfaces.SteppingAhead``): the world steps while the runner
records the tick, and nothing the executive does can tell it from the serial loop.

The identity of the recordings in-process and over zenoh with the overlap on is
``tests/zenoh/test_remote_world.py``; here: a real served world (``WorldServer`` in this process
on a loopback zenoh session) keeps the state before the step for reads between
``begin_advance`` and ``finish_advance``, and a request made meanwhile reaches the world after
the step; with a world whose liveliness is a real zenoh watcher, a loss while a step is pending
fails the tree through the driver guard exactly as a failing ``advance`` does, and a run that
ends with a step pending finishes it before the halt.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh

from ambidex.errors import DriverError
from ambidex.session import Freeze
from drivers.interfaces import SteppingAhead
from drivers.zenoh.liveliness import LivelinessToken, LivelinessWatcher, apply_lease
from drivers.zenoh.remote_world import RemoteWorld
from executive.loader import load_tree
from executive.runner import Outcome, Runner, RunOptions
from tests.zenoh.test_liveliness import GUARDED_TREE
from tests.zenoh.watched_world import WatchedWorld

PERIOD_S = 0.01


def free_endpoint() -> str:
    """A loopback TCP endpoint on a port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def sessions() -> tuple[zenoh.Config, zenoh.Config]:
    """A listening (world) and a connecting (executive) config on one loopback endpoint."""
    endpoint = free_endpoint()
    listen = zenoh.Config()
    listen.insert_json5("listen/endpoints", json.dumps([endpoint]))
    listen.insert_json5("scouting/multicast/enabled", "false")
    connect = zenoh.Config()
    connect.insert_json5("connect/endpoints", json.dumps([endpoint]))
    connect.insert_json5("scouting/multicast/enabled", "false")
    return apply_lease(listen), apply_lease(connect)


@pytest.fixture(scope="module")
def served() -> Iterator[RemoteWorld]:
    """System B's scene served in this process, and a remote world connected to it."""
    from drivers.scenes import build_world
    from drivers.zenoh.world_server import WorldServer

    listen, connect = sessions()
    world = build_world("dual_panda", 1, {})
    with (
        zenoh.open(listen) as world_side,
        WorldServer(world, "ov", world_side, scene="dual_panda", seed=1),
        zenoh.open(connect) as exec_side,
        RemoteWorld(exec_side, "ov", timeout_s=10.0) as remote,
    ):
        yield remote


def test_a_remote_lockstep_world_steps_ahead_and_reads_keep_the_state_before_the_step(
    served: RemoteWorld,
) -> None:
    world = served
    assert isinstance(world, SteppingAhead) and world.steps_ahead
    arm = world.robot.arms["left"]
    world.keepalive()
    world.advance(PERIOD_S)
    t0, q0 = world.now_s(), arm.state().q.copy()
    truth = world.ground_truth
    assert truth is not None
    box0 = truth.object_pose(truth.objects[0]).copy()
    world.keepalive()
    world.begin_advance(PERIOD_S)
    with pytest.raises(DriverError, match="a step is pending already"):
        world.begin_advance(PERIOD_S)
    assert world.now_s() == t0  # the cache is untouched until the finish
    assert np.array_equal(arm.state().q, q0)
    assert np.array_equal(truth.object_pose(truth.objects[0]), box0)
    world.finish_advance()
    assert world.now_s() == pytest.approx(t0 + PERIOD_S, abs=1e-9)
    world.finish_advance()  # nothing pending: a no-op
    assert world.now_s() == pytest.approx(t0 + PERIOD_S, abs=1e-9)


def test_a_request_between_begin_and_finish_reaches_the_world_after_the_step(
    served: RemoteWorld,
) -> None:
    world = served
    camera = next(iter(world.robot.cameras.values()))
    handle = world.robot.arms["left"].hold()
    try:
        world.keepalive()
        world.advance(PERIOD_S)
        t0 = world.now_s()
        world.keepalive()
        world.begin_advance(PERIOD_S)
        snap = camera.snapshot(depth=False)  # a query: finishes the step first
        assert snap.stamp_s == pytest.approx(t0 + PERIOD_S, abs=1e-9)  # taken after the step
        assert world.now_s() == pytest.approx(t0 + PERIOD_S, abs=1e-9)
        snap.render()  # a frame fetch on another thread would not wait for any step

        world.keepalive()
        world.begin_advance(PERIOD_S)
        handle.send(Freeze())  # an acknowledged command: after the step too
        stamp_s = handle.status().stamp_s  # the ack's status: its latest servo step ran in
        assert stamp_s > t0 + PERIOD_S  # the pending step (one before it would be <= t0 + 0.01)
        assert world.now_s() == pytest.approx(t0 + 2 * PERIOD_S, abs=1e-9)
    finally:
        handle.close()


def test_a_real_time_world_does_not_step_ahead() -> None:
    world = RemoteWorld.__new__(RemoteWorld)  # only the flag is read
    world.realtime, world._name = True, "rt"
    assert not world.steps_ahead
    with pytest.raises(DriverError, match="real time"):
        world.begin_advance(PERIOD_S)


class _SteppingWorld(WatchedWorld):
    """A ``WatchedWorld`` that steps ahead and logs its calls; its step fails once the watcher
    saw the world go (a lock-step step query that finds no world)."""

    steps_ahead = True

    def __init__(self, liveness: LivelinessWatcher) -> None:
        super().__init__(liveness)
        self.calls: list[str] = []
        self._pending: float | None = None

    def advance(self, duration_s: float) -> None:
        self.calls.append("advance")
        super().advance(duration_s)

    def begin_advance(self, duration_s: float) -> None:
        if self._pending is not None:
            raise DriverError("a step is pending already")
        self.calls.append("begin")
        self._pending = duration_s

    def finish_advance(self) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        self.calls.append("finish")
        if self.liveness.lost_since() is not None:
            raise DriverError("world 'w' did not answer the step query")
        self.advanced_s += pending

    def keepalive(self) -> None:
        self.calls.append("keepalive")

    def close(self) -> None:
        self.calls.append("close")
        super().close()


@pytest.fixture
def watched_token() -> Iterator[tuple[LivelinessToken, LivelinessWatcher]]:
    """A world-side liveliness token and the executive's watcher of it."""
    listen, connect = sessions()
    with zenoh.open(listen) as world_side, zenoh.open(connect) as exec_side:
        token = LivelinessToken(world_side, "ambidex/w/alive")
        watcher = LivelinessWatcher(exec_side, "ambidex/w/alive", what="world 'w'")
        try:
            assert watcher.wait_alive(5.0)
            yield token, watcher
        finally:
            watcher.close()
            token.close()


def test_a_world_lost_while_its_step_is_pending_fails_the_tree_through_the_driver_guard(
    tmp_path: Path, watched_token: tuple[LivelinessToken, LivelinessWatcher]
) -> None:
    token, watcher = watched_token
    (tmp_path / "t.yaml").write_text(GUARDED_TREE, encoding="utf-8")
    world = _SteppingWorld(watcher)
    runner = Runner(load_tree(tmp_path / "t.yaml"), world, (), RunOptions(max_time_s=5.0))
    seen: list[tuple[int, str]] = []

    def lose_the_world_at_tick_20(r: Runner) -> None:  # a hook: the step is pending
        leaf = next(n for n in r.nodes if n.name == "long_motion")
        seen.append((r.tick_index, leaf.status.name))
        if r.tick_index == 20:
            assert world.calls[-2:] == ["keepalive", "begin"]
            token.close()
            assert watcher.wait_lost(5.0)

    runner.on_tick = lose_the_world_at_tick_20
    result = runner.run()
    assert result.outcome is Outcome.SUCCESS  # the fallback ran
    lost = result.extra["driver_lost"]
    assert lost["tick"] == 20  # seen when the pending step failed, as a failing advance is
    assert lost["failed"] == ["/task_or_fallback/task/long_motion"]
    assert world.advanced_s == pytest.approx(0.20)  # up to the loss, never after
    assert "advance" not in world.calls  # every step ran ahead
    assert world.calls.count("begin") == world.calls.count("finish") == 21
    assert next(k for k, status in seen if status == "FAILURE") == 21
    assert result.sim_time_s == pytest.approx(0.31)  # the fallback's 0.1 s wait ran
    assert result.extra["steps_ahead"]["steps"] == 21
    assert world.calls[-1] == "close"


def test_a_run_stopped_with_a_step_pending_finishes_it_before_the_halt(
    tmp_path: Path, watched_token: tuple[LivelinessToken, LivelinessWatcher]
) -> None:
    _, watcher = watched_token
    (tmp_path / "t.yaml").write_text(GUARDED_TREE, encoding="utf-8")
    world = _SteppingWorld(watcher)
    runner = Runner(load_tree(tmp_path / "t.yaml"), world, (), RunOptions(max_time_s=5.0))

    def stop_at_tick_10(r: Runner) -> None:
        if r.tick_index == 10:
            r.request_stop()

    runner.on_tick = stop_at_tick_10
    result = runner.run()
    assert result.outcome is Outcome.INTERRUPTED
    assert world.calls[-3:] == ["begin", "finish", "close"]  # finished, then halted and closed
    assert world.advanced_s == pytest.approx(0.11)
    assert result.extra["steps_ahead"]["steps"] == 11


def test_a_run_that_ends_on_its_tick_begins_no_step(
    tmp_path: Path, watched_token: tuple[LivelinessToken, LivelinessWatcher]
) -> None:
    _, watcher = watched_token
    (tmp_path / "t.yaml").write_text("root:\n  wait: {duration_s: 0.05}\n", encoding="utf-8")
    world = _SteppingWorld(watcher)
    result = Runner(load_tree(tmp_path / "t.yaml"), world, (), RunOptions()).run()
    assert result.outcome is Outcome.SUCCESS
    assert world.calls.count("begin") == world.calls.count("finish") == 5
    assert world.calls[-2:] == ["finish", "close"]  # the last tick (SUCCESS) stepped nothing
