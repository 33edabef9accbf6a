"""Built-in leaves and the sim-clock timeout, tick by tick against tables of statuses."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import py_trees
from py_trees.blackboard import Blackboard

from ambidex.events import Event
from behaviours.context import LeafContext
from executive.bus import EventBus
from executive.loader import load_tree
from executive.metrics import RunMetrics

Behaviour = py_trees.behaviour.Behaviour


def _setup(text: str, write: Callable[[str, str], Path]) -> tuple[Behaviour, EventBus]:
    py_trees.blackboard.Blackboard.clear()
    root = load_tree(write("t.yaml", text)).build()
    bus = EventBus()
    py_trees.trees.setup(root, context=LeafContext(None, bus, RunMetrics(clock=bus.now_s)))
    return root, bus


def _run(
    root: Behaviour,
    bus: EventBus,
    period_s: float,
    ticks: int,
    events: dict[int, str] | None = None,
) -> list[str]:
    out = []
    for k in range(ticks):
        if events and k in events:
            bus.publish_event(Event(events[k], "test", k * period_s))
        bus.deliver(k * period_s)
        root.tick_once()
        out.append(root.status.name)
    return out


def test_wait_runs_for_its_duration_on_the_run_clock(write: Callable[[str, str], Path]) -> None:
    root, bus = _setup("root:\n  wait: {duration_s: 0.3}\n", write)
    # After success the next tick starts it again (standard behaviour-tree semantics).
    assert _run(root, bus, 0.1, 5) == ["RUNNING", "RUNNING", "RUNNING", "SUCCESS", "RUNNING"]


def test_timeout_fails_and_halts_its_child_on_the_run_clock(
    write: Callable[[str, str], Path],
) -> None:
    root, bus = _setup(
        "root:\n  timeout:\n    duration_s: 0.25\n    children: [{wait: {duration_s: 10}}]\n", write
    )
    statuses = _run(root, bus, 0.1, 4)
    assert statuses == ["RUNNING", "RUNNING", "RUNNING", "FAILURE"]
    assert root.children[0].status.name == "INVALID"
    assert root.feedback_message == "timed out after 0.25 s"


def test_wait_for_event_succeeds_on_an_event_delivered_just_before_its_first_tick(
    write: Callable[[str, str], Path],
) -> None:
    root, bus = _setup(
        "root:\n  sequence:\n    children:\n      - wait: {duration_s: 0.2}\n"
        "      - wait_for_event: {event: start, payload_to: /start/payload}\n",
        write,
    )
    bus.publish_event(Event("start", "early", 0.0))  # before the wait: must not count
    statuses = _run(root, bus, 0.1, 5, events={2: "start"})
    assert statuses == ["RUNNING", "RUNNING", "SUCCESS", "RUNNING", "RUNNING"]


def test_wait_for_event_ignores_other_sources_and_times_out(
    write: Callable[[str, str], Path],
) -> None:
    root, bus = _setup(
        "root:\n  wait_for_event: {event: start, sources: [gesture], timeout_s: 0.3}\n", write
    )
    statuses = _run(root, bus, 0.1, 5, events={1: "start"})  # source "test" is not accepted
    assert statuses == ["RUNNING", "RUNNING", "RUNNING", "FAILURE", "RUNNING"]


def test_event_received_succeeds_once_per_event_unless_latched(
    write: Callable[[str, str], Path],
) -> None:
    for latch, expected in (
        (False, ["FAILURE", "SUCCESS", "FAILURE", "SUCCESS", "FAILURE"]),
        (True, ["FAILURE", "SUCCESS", "SUCCESS", "SUCCESS", "SUCCESS"]),
    ):
        root, bus = _setup(f"root:\n  event_received: {{event: pause, latch: {latch}}}\n", write)
        assert _run(root, bus, 0.1, 5, events={1: "pause", 3: "pause"}) == expected


def test_event_received_restarted_later_ignores_events_from_before(
    write: Callable[[str, str], Path],
) -> None:
    root, bus = _setup(
        "root:\n  sequence:\n    children:\n      - wait: {duration_s: 0.3}\n"
        "      - failure_is_running: {children: [{event_received: {event: pause}}]}\n",
        write,
    )
    statuses = _run(root, bus, 0.1, 6, events={1: "pause", 4: "pause"})
    assert statuses == ["RUNNING", "RUNNING", "RUNNING", "RUNNING", "SUCCESS", "RUNNING"]


def test_set_then_check_blackboard_with_comparisons(write: Callable[[str, str], Path]) -> None:
    root, bus = _setup(
        "root:\n  sequence:\n    children:\n"
        "      - set_blackboard: {key: /arm/force_n, value: 12.5}\n"
        "      - check_blackboard: {key: /arm/force_n, op: gt, value: 10}\n"
        "      - check_blackboard: {key: /arm/force_n, op: le, value: 12.5}\n"
        "      - inverter: {children: [{check_blackboard: {key: /arm/force_n, value: 3}}]}\n",
        write,
    )
    assert _run(root, bus, 0.1, 1) == ["SUCCESS"]
    assert Blackboard.get("/arm/force_n") == 12.5


def test_check_blackboard_fails_on_a_missing_key_and_incomparable_values(
    write: Callable[[str, str], Path],
) -> None:
    root, bus = _setup(
        "inputs: [/never]\nroot:\n  check_blackboard: {key: /never, op: lt, value: 3}\n", write
    )
    assert _run(root, bus, 0.1, 1) == ["FAILURE"]
    assert root.feedback_message == "'/never' is not set"
    Blackboard.set("/never", "text")
    assert _run(root, bus, 0.1, 1) == ["FAILURE"]


def test_log_leaf_logs_its_message_and_succeeds(write: Callable[[str, str], Path], caplog) -> None:  # type: ignore[no-untyped-def]
    root, bus = _setup("root:\n  log: {message: 'hello arm', level: warning}\n", write)
    with caplog.at_level("INFO", logger="ambidex.tree"):
        assert _run(root, bus, 0.1, 1) == ["SUCCESS"]
    assert [(r.levelname, r.getMessage()) for r in caplog.records] == [
        ("WARNING", "log: hello arm")
    ]
