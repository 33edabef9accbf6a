"""Real time over zenoh: the free-running world's clock reconciled with the run's.

A ``--realtime`` world has been running since ``ambidex serve`` started; the remote world maps
its stamps onto the run's clock (``drivers/clock_map.py``) and every tick's ``step`` reply
shows at least one new servo step, so guards see monitors "evaluated since the previous tick" and
leaves compare stamps with the run's time as in-process. Worlds run in this process (servers read
directly) or as ``ambidex serve`` subprocesses (stopped by the test, also on failure); every wait
is bounded.
"""

from __future__ import annotations

import json
import math
import re
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from ambidex.errors import ConfigError
from ambidex.events import EventSource
from ambidex.session import JointLimitMonitor
from drivers.clock_map import WorldClockMap
from drivers.scenes import build_world
from drivers.zenoh.remote_world import connect_world
from drivers.zenoh.servo_watch import ServoWatch
from drivers.zenoh.world_server import WorldServer
from executive.cli import main as ambidex
from executive.loader import load_tree
from executive.runner import Runner, RunOptions
from tests.zenoh.test_remote_world import serve, stop

REPO = Path(__file__).resolve().parents[2]


def free_endpoint() -> str:
    """A loopback TCP endpoint that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def serve_in_process(scene: str, name: str, endpoint: str, realtime: bool) -> Iterator[WorldServer]:
    """A world server on ``endpoint`` in this process (stopped on exit, also on failure)."""
    config = zenoh.Config()
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    world = build_world(scene, 1, {})
    with (
        zenoh.open(config) as session,
        WorldServer(world, name, session, scene=scene, realtime=realtime) as server,
    ):
        yield server


def test_the_clock_map_is_monotonic_and_never_maps_past_the_latest_anchor() -> None:
    clock = WorldClockMap()
    assert clock.to_run(12.0) == 12.0  # no anchor yet: unchanged
    clock.anchor(12.0, 0.01)
    clock.anchor(12.004, 0.02)  # the world ran only 4 ms while the run ticked 10 ms
    clock.anchor(12.004, 0.03)  # no servo step since: ignored
    assert clock.to_run(12.002) == pytest.approx(0.015)  # inside (12.0, 12.004] -> (0.01, 0.02]
    assert clock.to_run(12.004) == pytest.approx(0.02)
    assert clock.to_run(12.5) == pytest.approx(0.02)  # after the latest anchor: not beyond it
    assert clock.to_run(11.0) == pytest.approx(-0.99)  # before the first: the same offset
    assert math.isnan(clock.to_run(math.nan))
    stamps = [12.0 + 0.0005 * k for k in range(-4, 20)]
    mapped = [clock.to_run(w) for w in stamps]
    assert mapped == sorted(mapped)


def test_every_realtime_step_shows_a_monitor_evaluated_since_the_previous_tick() -> None:
    """Wall-paced ticks on a realtime world: each tick's report is newer than the previous
    one's, and on the run's clock it lies in the tick that just ran (not seconds ahead)."""
    endpoint = free_endpoint()
    for server in serve_in_process("dual_panda", "rt1", endpoint, realtime=True):
        world = connect_world("rt1", [endpoint], timeout_s=10.0)
        try:
            assert world.realtime and world.deadman_s == pytest.approx(0.1)
            arm = world.robot.arms["left"]
            arm.hold()
            monitor = arm.attach_monitor(JointLimitMonitor(margin_rad=0.001))
            period = 0.01
            start = time.perf_counter()
            previous = -math.inf
            for k in range(40):
                delay = start + k * period - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)  # pacing the ticks on the wall clock, as WallClock does
                world.keepalive()
                world.advance(period)
                stamp = monitor.report().stamp_s
                if k == 0 and math.isnan(stamp):
                    continue  # attached just now: the first reply may precede its first step
                assert stamp > previous, f"tick {k}: report {stamp} not after {previous}"
                assert stamp <= (k + 1) * period + 1e-9
                previous = stamp
            assert previous > 0.2  # the world's own clock was seconds ahead before mapping
            assert world.measured().measurement["stamp_s"] <= 40 * period + 1e-9
        finally:
            world.close()
        assert server.requests > 40


def test_system_a_runs_in_real_time_over_zenoh(tmp_path: Path) -> None:
    """``ambidex serve torso_dual_arm --realtime`` and ``ambidex run ... --realtime``: the task
    runs through perception, reach and the squeeze with its crush guard (the run that failed on
    "crush monitor not evaluated" before the clocks were reconciled), cut by --max-time."""
    served = serve("torso_dual_arm", 1, "rta", "--realtime")  # its own process, as in use
    try:
        ambidex(
            ["run", str(REPO / "trees/system_a/box_task.yaml"), "--seed", "1", "--realtime",
             "--events", str(REPO / "trees/system_a/operator_demo.yaml"), "--max-time", "4.5",
             "--world", "zenoh:rta", "--connect", served.endpoint,
             "--record", str(tmp_path / "run"), "--summary-json", str(tmp_path / "s.json"),
             "--no-plots", "-q"]
        )  # fmt: skip
    finally:
        stop(served.process)
    summary = json.loads((tmp_path / "s.json").read_text())
    ticks = (tmp_path / "run" / "ticks.jsonl").read_text()
    assert "not evaluated" not in ticks
    # a session open costs a few ms of CPU under the world's lock, never an import (the first
    # dls open imported scipy and ruckig there: 462 ms of CPU, the servo loop held 2.7 s)
    opens = [OPEN_HOLD.search(line) for line in served.lines]
    costs = {m.group(1): float(m.group(2)) for m in opens if m is not None}
    assert all(cpu_ms < 50.0 for cpu_ms in costs.values()), costs
    assert any(line.startswith("ambidex.zenoh.world: INFO: world rta: servo loop") for line in
               served.lines), "the world did not report its servo stalls"  # fmt: skip
    # the first capture built GL contexts on the world's render thread, holding the GIL, and
    # so the servo loop, for ~270 ms: the executive's step waited, its keep-alives stopped and
    # the next open was refused ("the servo manager is held"); a real-time world warms them
    assert any("camera(s) warmed" in line for line in served.lines), served.lines
    assert "no keep-alive" not in ticks, "the executive was too slow for deadman_s (load?)"
    assert summary["outcome"] == "max_time", summary


OPEN_HOLD = re.compile(r"(ambidex/\S+/open) held the servo loop for [\d.]+ ms, ([\d.]+) ms of CPU")
"""A session open the world logged as holding its servo loop longer than one servo period."""


def test_the_servo_watch_tells_a_request_s_own_cost_from_the_machine_s_load() -> None:
    watch = ServoWatch("w", 0.002)
    watch.held("ambidex/w/step", 0.0015, 0.0015)  # within a period: not counted
    watch.held("ambidex/w/step", 0.004, 0.0005)  # waited for the CPU while holding the lock
    watch.held("ambidex/w/both/open", 0.3, 0.25)  # its own cost
    assert (watch.long_holds, watch.costly_holds) == (2, 1)
    assert watch.longest_hold == ("ambidex/w/both/open", 0.3)
    watch.stepped(1.000, 10.0)
    watch.stepped(1.002, 10.001)  # on time
    watch.held("ambidex/w/both/open", 0.01, 0.009)
    watch.stepped(1.013, 10.012)  # 11 ms late, a request held the lock meanwhile
    watch.stepped(1.033, 10.0125)  # 20 ms, 0.5 ms of CPU: the process was not scheduled
    summary = watch.summary()
    assert (summary["stalls"], summary["stalls_by_requests"], summary["starved"]) == (2, 1, 1)
    assert summary["longest_gap_ms"] == pytest.approx(20.0)
    assert summary["stall_wall_s"] == pytest.approx(0.031)
    assert watch.stall_cpu_s == pytest.approx(0.0115)


class _Watchdogged:
    """Just enough of a world for the runner's rate check: a name and its ``deadman_s``."""

    name = "w"
    event_sources: tuple[EventSource, ...] = ()

    def __init__(self, deadman_s: float | None) -> None:
        self.deadman_s = deadman_s

    def now_s(self) -> float:
        return 0.0

    def keepalive(self) -> None:
        pass

    def advance(self, duration_s: float) -> None:
        pass

    def close(self) -> None:
        pass


def _runner(tmp_path: Path, world: Any, rate_hz: float) -> Runner:
    tree = tmp_path / "t.yaml"
    tree.write_text("root:\n  running: {}\n")
    return Runner(load_tree(tree), world, options=RunOptions(rate_hz=rate_hz, max_time_s=0.05))


def test_the_rate_check_uses_the_world_s_own_deadman(tmp_path: Path) -> None:
    _runner(tmp_path, _Watchdogged(0.5), 4.0)  # 0.25 s ticks: two keep-alives per 0.5 s
    with pytest.raises(ConfigError, match=r"deadman_s = 0.5 s.*--rate 4 or more"):
        _runner(tmp_path, _Watchdogged(0.5), 3.0)
    _runner(tmp_path, _Watchdogged(None), 1.0)  # no watchdog: any rate
    with pytest.raises(ConfigError, match=r"deadman_s = 0.1 s"):
        _runner(tmp_path, _Watchdogged(0.1), 10.0)
