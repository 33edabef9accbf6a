"""Liveliness: tokens and watchers across processes (SIGKILL, SIGSTOP), and the driver guard."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from ambidex.errors import DriverError
from drivers.zenoh.liveliness import LEASE_S, LivelinessToken, LivelinessWatcher, apply_lease
from executive.driver_guard import DRIVER_LOST_EVENT, DriverLoss
from executive.loader import load_tree
from executive.runner import Outcome, Runner, RunOptions
from tests.zenoh.processes import REPO, ExitWatch, free_endpoint, serve, stop, subprocess_env
from tests.zenoh.watched_world import WatchedWorld

TOKEN_PROCESS = """
import sys, threading, zenoh, json
sys.path.insert(0, sys.argv[3])
from drivers.zenoh.liveliness import apply_lease, LivelinessToken
config = zenoh.Config()
config.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
config.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(apply_lease(config)) as session, LivelinessToken(session, sys.argv[2]):
    print("ready", flush=True)
    sys.stdin.readline()
"""
"""A process that declares one token on a listening session until its stdin closes."""


def client_config(connect: str) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("connect/endpoints", json.dumps([connect]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return apply_lease(config)


@pytest.fixture
def token_process() -> Iterator[Callable[[str], tuple[subprocess.Popen[str], str]]]:
    """Start processes holding a token; every one is killed at the end, also on failure."""
    started: list[subprocess.Popen[str]] = []

    def start(key: str) -> tuple[subprocess.Popen[str], str]:
        endpoint = free_endpoint()
        proc = subprocess.Popen(
            [sys.executable, "-c", TOKEN_PROCESS, endpoint, key, str(REPO)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        started.append(proc)
        if proc.stdout is None or proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"token process for '{key}' did not start")
        return proc, endpoint

    yield start
    for proc in started:
        stop(proc)


def test_watcher_sees_a_sigkilled_process_token_go_within_100_ms(
    token_process: Callable[[str], tuple[subprocess.Popen[str], str]],
) -> None:
    proc, endpoint = token_process("ambidex/w/alive")
    with (
        zenoh.open(client_config(endpoint)) as session,
        LivelinessWatcher(session, "ambidex/w/alive", what="world 'w'") as watcher,
    ):
        assert watcher.wait_alive(5.0)
        assert watcher.lost_reason() is None
        killed = time.monotonic()
        proc.kill()
        assert watcher.wait_lost(5.0)
        lost = watcher.lost_since()
        assert lost is not None
        assert (lost - killed) * 1000.0 < 100.0
        reason = watcher.lost_reason()
        assert reason is not None and "world 'w'" in reason and "ambidex/w/alive" in reason


def test_watcher_sees_a_sigstopped_process_token_go_within_its_lease(
    token_process: Callable[[str], tuple[subprocess.Popen[str], str]],
) -> None:
    proc, endpoint = token_process("ambidex/w/alive")
    with (
        zenoh.open(client_config(endpoint)) as session,
        LivelinessWatcher(session, "ambidex/w/alive") as watcher,
    ):
        assert watcher.wait_alive(5.0)
        stopped = time.monotonic()
        proc.send_signal(signal.SIGSTOP)
        assert watcher.wait_lost(5.0)
        lost = watcher.lost_since()
        assert lost is not None
        detect_s = lost - stopped
        assert detect_s < 1.0  # the bound
        assert detect_s > LEASE_S / 4  # it was the lease, not a broken link, that ended it
        proc.kill()  # before the close: a frozen peer would hold zenoh's close until its timeout
        proc.wait(timeout=10)


def test_a_token_that_comes_back_clears_the_loss() -> None:
    endpoint = free_endpoint()
    listen = zenoh.Config()
    listen.insert_json5("listen/endpoints", json.dumps([endpoint]))
    listen.insert_json5("scouting/multicast/enabled", "false")
    with (
        zenoh.open(listen) as world,
        zenoh.open(client_config(endpoint)) as executive,
        LivelinessWatcher(executive, "ambidex/w/alive") as watcher,
    ):
        token = LivelinessToken(world, "ambidex/w/alive")
        assert watcher.wait_alive(5.0)
        token.close()
        assert watcher.wait_lost(5.0)
        with LivelinessToken(world, "ambidex/w/alive"):
            assert watcher.wait_alive(5.0)
            assert watcher.lost_since() is None
        assert [c.alive for c in watcher.changes][:3] == [True, False, True]


def test_a_watcher_refuses_a_wildcard_key() -> None:
    from ambidex.errors import ConfigError

    with zenoh.open(zenoh.Config()) as session, pytest.raises(ConfigError, match="wildcard"):
        LivelinessWatcher(session, "ambidex/*/alive")


class _RemoteLikeWorld(WatchedWorld):
    """A watched world whose step, once the world is gone, fails (lock-step: the step query
    finds no world) or is taken as a put (a free-running world)."""

    def __init__(self, liveness: LivelinessWatcher, fails_when_lost: bool) -> None:
        super().__init__(liveness)
        self.fails_when_lost = fails_when_lost
        self.advanced_after_loss_s = 0.0

    def advance(self, duration_s: float) -> None:
        if self.liveness.lost_since() is not None:
            if self.fails_when_lost:  # a lock-step world: the step query finds no world
                raise DriverError("world 'w' did not answer the step query")
            self.advanced_after_loss_s += duration_s  # a free-running world takes a put
        super().advance(duration_s)


GUARDED_TREE = """
root:
  selector:
    name: task_or_fallback
    memory: true          # BT.CPP Fallback: once the task failed, stay in the fallback
    children:
      - sequence:
          name: task
          children:
            - wait: {name: long_motion, duration_s: 100}
      - sequence:
          name: fallback
          children:
            - wait_for_event: {name: notice, event: driver_lost}
            - wait: {name: settle, duration_s: 0.1}
"""


@pytest.mark.parametrize(
    ("fails_when_lost", "lost_tick", "advanced_s"),
    [(False, 21, 0.21), (True, 20, 0.20)],
    ids=["seen-before-the-tick", "seen-when-the-step-fails"],
)
def test_driver_guard_fails_the_running_leaf_into_the_fallback_when_the_world_is_lost(
    tmp_path: Path, fails_when_lost: bool, lost_tick: int, advanced_s: float
) -> None:
    endpoint = free_endpoint()
    listen = zenoh.Config()
    listen.insert_json5("listen/endpoints", json.dumps([endpoint]))
    listen.insert_json5("scouting/multicast/enabled", "false")
    tree_file = tmp_path / "t.yaml"
    tree_file.write_text(GUARDED_TREE, encoding="utf-8")
    tree = load_tree(tree_file)
    with zenoh.open(listen) as world_side, zenoh.open(client_config(endpoint)) as exec_side:
        token = LivelinessToken(world_side, "ambidex/w/alive")
        watcher = LivelinessWatcher(exec_side, "ambidex/w/alive", what="world 'w'")
        assert watcher.wait_alive(5.0)
        world = _RemoteLikeWorld(watcher, fails_when_lost)
        runner = Runner(tree, world, (), RunOptions(rate_hz=100, max_time_s=5.0))

        seen: list[tuple[int, str, str]] = []

        def kill_world_at_tick_20(r: Runner) -> None:
            leaf = next(n for n in r.nodes if n.name == "long_motion")
            seen.append((r.tick_index, leaf.status.name, leaf.feedback_message))
            if r.tick_index == 20:
                token.close()
                assert watcher.wait_lost(5.0)

        runner.on_tick = kill_world_at_tick_20
        result = runner.run()
        watcher.close()
    assert result.outcome is Outcome.SUCCESS  # the fallback ran and succeeded
    lost = result.extra["driver_lost"]
    assert lost["tick"] == lost_tick
    assert lost["failed"] == ["/task_or_fallback/task/long_motion"]
    assert "world 'w'" in lost["reason"]
    assert lost["detect_ms"] < 100.0
    assert result.sim_time_s == pytest.approx(0.31)  # the fallback's 0.1 s wait ran
    assert world.advanced_s == pytest.approx(advanced_s)  # up to the loss, never after
    assert world.advanced_after_loss_s == pytest.approx(advanced_s - 0.20)  # not yet seen
    assert world.closed
    failed_at = [(k, feedback) for k, status, feedback in seen if status == "FAILURE"]
    assert failed_at[0][0] == 21  # the first tick after the loss was seen
    assert failed_at[0][1].startswith("driver lost: world 'w' is gone")
    assert all(status == "RUNNING" for k, status, _ in seen if k < 21)
    statuses = dict(zip([r.name for r in runner.rows], runner.statuses(), strict=True))
    assert statuses["fallback"] == "SUCCESS"
    assert DRIVER_LOST_EVENT in {e.name for e in runner.bus.events_after(0)}


def test_an_in_process_world_gets_no_guard(tmp_path: Path) -> None:
    tree_file = tmp_path / "t.yaml"
    tree_file.write_text("root:\n  success: {}\n", encoding="utf-8")
    runner = Runner(load_tree(tree_file), None, (), RunOptions())
    assert runner.guard is None


def test_a_sigkilled_executive_leaves_the_squeezed_box_held_by_the_world_watchdog(
    tmp_path: Path,
) -> None:
    """System B over zenoh in lock-step: kill the executive once the box is lifted, then run the
    world on (as a free-running robot would): its servo manager holds every arm within deadman_s
    of the last keep-alive and the box stays up (it is not dropped)."""
    import threading

    from ambidex.session import Lifecycle
    from drivers.scenes import build_world
    from drivers.zenoh.world_server import WorldServer
    from executive.serve_cli import connect_remote

    endpoint = free_endpoint()
    listen = zenoh.Config()
    listen.insert_json5("listen/endpoints", json.dumps([endpoint]))
    listen.insert_json5("scouting/multicast/enabled", "false")
    world = build_world("dual_panda", 1, {})
    truth = world.ground_truth
    assert truth is not None
    box = "box" if "box" in truth.objects else truth.objects[0]
    z0 = float(truth.object_pose(box)[2, 3])
    pause = threading.Event()
    executive: subprocess.Popen[str] | None = None
    with zenoh.open(apply_lease(listen)) as session:
        server = WorldServer(world, "b", session, scene="dual_panda", seed=1)
        with server:
            try:
                executive = subprocess.Popen(
                    [sys.executable, "-m", "executive.cli", "run",
                     "trees/system_b/pick_large_box.yaml", "--world", "zenoh:b",
                     "--connect", endpoint, "--events", "trees/system_b/events.yaml",
                     "--max-time", "60", "--record", str(tmp_path / "run"),
                     "--no-plots", "-q"],
                    cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                    env=subprocess_env(),
                )  # fmt: skip

                def box_z() -> float:
                    with server._lock:  # the server steps the world under it
                        return float(truth.object_pose(box)[2, 3])

                deadline = time.monotonic() + 60.0
                while box_z() < z0 + 0.03:
                    if executive.poll() is not None or time.monotonic() > deadline:
                        out = executive.stdout.read() if executive.stdout else ""
                        raise AssertionError(f"the box was never lifted by 3 cm: {out[-3000:]}")
                    pause.wait(0.02)
                lifted_z = box_z()
                executive.kill()
                executive.wait(timeout=10)
                with server._lock:  # no executive steps the world any more: run it on
                    killed_at_s = world.now_s()
                    dt = world.servo_dt_s
                    held_after_s = None
                    while world.now_s() < killed_at_s + 1.0:
                        world.advance(dt)
                        if held_after_s is None and world.manager.lifecycle is Lifecycle.HELD:
                            held_after_s = world.now_s() - killed_at_s
                    lifecycle = world.manager.lifecycle
                held_z = box_z()
                # re-attach: a new executive reads the running world and takes over; its first
                # keep-alive resumes the frozen sessions, so the box stays up while it runs
                (tmp_path / "reattach.yaml").write_text(REATTACH_TREE, encoding="utf-8")
                again = connect_remote("zenoh:b", [endpoint], None)
                arms = tuple(again.robot.arms)
                reattach = Runner(load_tree(tmp_path / "reattach.yaml"), again, (), RunOptions())
                reattached = reattach.run()
                with server._lock:
                    lifecycle_after = world.manager.lifecycle
                reattached_z = box_z()
            finally:
                if executive is not None and executive.poll() is None:
                    executive.kill()
                    executive.wait(timeout=10)
    assert lifecycle is Lifecycle.HELD
    assert held_after_s is not None and held_after_s <= 0.1 + 2 * dt  # deadman_s after the
    # last keep-alive, which came with the executive's last step
    assert held_z > z0 + 0.02, (z0, lifted_z, held_z)  # still up: the squeeze was kept
    assert abs(held_z - lifted_z) < 0.02
    assert arms == tuple(world.robot.arms)  # read from the running world
    assert reattached.outcome is Outcome.SUCCESS
    assert lifecycle_after is not Lifecycle.HELD  # its keep-alives took over
    assert abs(reattached_z - held_z) < 0.02  # the arms kept the box up through the hand-over


REATTACH_TREE = """
root:
  wait: {name: take_over, duration_s: 0.5}
"""


SERVED_TREE = """
root:
  selector:
    name: task_or_fallback
    memory: true
    children:
      - wait: {name: task, duration_s: 1000}
      - wait_for_event: {name: fallback, event: driver_lost}
"""


@pytest.mark.parametrize(
    ("sig", "bound_ms"), [(signal.SIGKILL, 100.0), (signal.SIGSTOP, 1000.0)], ids=["kill", "stop"]
)
def test_a_tree_on_a_served_world_falls_back_when_the_world_process_dies_or_freezes(
    tmp_path: Path, sig: signal.Signals, bound_ms: float
) -> None:
    """The guard sees the loss within ``bound_ms`` and the running leaf fails on the first tick
    that starts after the world's token went.

    SIGKILL counts from the end of the world process, not from the signal: the kernel frees a
    killed process's memory before it closes its sockets (40-60 CPU-ms for a served dual_panda
    world of ~400 MB), so nothing of the death can reach another process before it has ended,
    and on 2 loaded cores that took 60-535 ms of wall time (``bench/zenoh_liveliness.py``
    prints both spans). SIGSTOP counts from the signal: the world's lease bounds it.
    """
    from executive.serve_cli import connect_remote

    served = serve("dual_panda", 1, "w")
    watch: ExitWatch | None = None
    try:
        watch = ExitWatch(served.process)
        (tmp_path / "t.yaml").write_text(SERVED_TREE, encoding="utf-8")
        world = connect_remote("zenoh:w", [served.endpoint], None)
        runner = Runner(load_tree(tmp_path / "t.yaml"), world, (), RunOptions(max_time_s=600.0))
        sent: list[float] = []
        started: list[float] = []  # monotonic s at which each tick began (its guard check)
        statuses: list[str] = []  # the task's status after each tick
        guard = runner.guard
        assert guard is not None
        check = guard.check

        def stamped_check(tick: int, t_s: float) -> DriverLoss | None:
            started.append(time.monotonic())
            return check(tick, t_s)

        guard.check = stamped_check  # type: ignore[method-assign]

        def signal_world_at_tick_30(r: Runner) -> None:
            statuses.append(next(n for n in r.nodes if n.name == "task").status.name)
            if r.tick_index == 30:
                sent.append(watch.signal(sig))
            elif r.guard is not None and r.guard.lost and sig is signal.SIGSTOP:
                watch.kill()  # else zenoh's close waits ~10 s on the frozen world's socket

        runner.on_tick = signal_world_at_tick_30
        result = runner.run()
    finally:
        if watch is not None:
            watch.reap()
        served.background.stop()
    assert result.outcome is Outcome.SUCCESS  # the fallback took over
    loss = runner.guard.loss if runner.guard is not None else None
    assert loss is not None and loss.failed == ("/task_or_fallback/task",)
    assert result.extra["driver_lost"]["world"] == "w"
    token_lost_s = loss.seen_s - loss.detect_ms / 1000.0
    spans = {  # [ms] from the signal, for the failure message
        "exit": (watch.exited_s - sent[0]) * 1000.0 if watch.exited_s is not None else None,
        "exit_cpu": watch.exit_cpu_ms(),
        "token": (token_lost_s - sent[0]) * 1000.0,
        "guard": (loss.seen_s - sent[0]) * 1000.0,
    }
    if sig is signal.SIGKILL:
        assert watch.exited_s is not None, "the killed world never ended"
        start_s = watch.exited_s
    else:
        start_s = sent[0]
    assert (loss.seen_s - start_s) * 1000.0 < bound_ms, spans
    after = next(k for k, start in enumerate(started) if start > token_lost_s)
    assert statuses[after] == "FAILURE", (after, statuses[after - 2 : after + 1], spans)
    assert set(statuses[:31]) == {"RUNNING"}  # up to the signal


def test_a_sigstopped_executive_is_held_by_a_realtime_world_within_deadman_s_and_resumes(
    tmp_path: Path,
) -> None:
    """A free-running world holds every arm ``deadman_s`` after the frozen executive's last
    keep-alive (well within a lease), and the executive's next keep-alive resumes it."""
    import threading

    from ambidex.session import Lifecycle
    from drivers.scenes import build_world
    from drivers.zenoh.world_server import WorldServer

    endpoint = free_endpoint()
    listen = zenoh.Config()
    listen.insert_json5("listen/endpoints", json.dumps([endpoint]))
    listen.insert_json5("scouting/multicast/enabled", "false")
    (tmp_path / "t.yaml").write_text("root:\n  wait: {name: idle, duration_s: 1000}\n")
    world = build_world("dual_panda", 1, {})
    pause = threading.Event()
    executive: subprocess.Popen[str] | None = None
    with zenoh.open(apply_lease(listen)) as session:
        server = WorldServer(world, "b", session, scene="dual_panda", seed=1, realtime=True)
        with server:
            try:
                executive = subprocess.Popen(
                    [sys.executable, "-m", "executive.cli", "run", str(tmp_path / "t.yaml"),
                     "--world", "zenoh:b", "--connect", endpoint, "--realtime",
                     "--max-time", "120", "--record", str(tmp_path / "run"), "--no-plots"],
                    cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                    env=subprocess_env(),
                )  # fmt: skip
                assert executive.stdout is not None
                first = executive.stdout.readline()  # "running ..." after its first tick
                assert first.startswith("running"), first

                def wait_for(life: Lifecycle, timeout_s: float) -> tuple[float, float] | None:
                    """(world s, wall s) at which the lifecycle was first ``life``."""
                    end = time.monotonic() + timeout_s
                    while time.monotonic() < end:  # no lock: it would slow the free-running
                        if world.manager.lifecycle is life:  # world (reads are atomic)
                            return world.now_s(), time.monotonic()
                        pause.wait(0.005)
                    return None

                assert wait_for(Lifecycle.ACTIVE, 10.0) is not None
                end = time.monotonic() + 10.0  # the first keep-alive arms the watchdog
                while world.manager._keepalive_s is None and time.monotonic() < end:
                    pause.wait(0.005)  # (drivers/servo_manager.py docstring)
                assert world.manager._keepalive_s is not None, "no keep-alive arrived"
                stopped_wall, stopped_world = time.monotonic(), world.now_s()
                executive.send_signal(signal.SIGSTOP)
                held = wait_for(Lifecycle.HELD, 5.0)
                executive.send_signal(signal.SIGCONT)
                resumed = wait_for(Lifecycle.ACTIVE, 5.0)
            finally:
                if executive is not None and executive.poll() is None:
                    executive.send_signal(signal.SIGCONT)
                    executive.kill()
                    executive.wait(timeout=10)
    assert held is not None, "the world never held the arms"
    assert held[0] - stopped_world <= 0.1 + 0.05  # deadman_s after the last keep-alive
    assert held[1] - stopped_wall < 1.0  # within the lease bound of the issue
    assert resumed is not None, "the executive's keep-alives did not resume the world"
