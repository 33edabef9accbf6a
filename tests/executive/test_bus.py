"""Event bus: ordered delivery, blackboard mirror, cursors and commands."""

from __future__ import annotations

import py_trees
from py_trees.blackboard import Blackboard

from ambidex.events import Command, Event
from executive.bus import EventBus


def test_events_wait_in_the_queue_until_deliver_and_arrive_in_publication_order() -> None:
    bus = EventBus(mirror_blackboard=False)
    bus.publish_event(Event("start", "a", 0.1))
    bus.publish_event(Event("pause", "b", 0.2))
    assert bus.cursor() == 0 and bus.events_after(0) == []
    delivery = bus.deliver(0.3)
    assert [e.name for e in delivery] == ["start", "pause"]
    assert [e.name for e in bus.events_after(0)] == ["start", "pause"]
    assert bus.now_s() == 0.3 and bus.cursor() == 2 and bus.pending() == 0


def test_events_after_filters_by_name_and_cursor() -> None:
    bus = EventBus(mirror_blackboard=False)
    for i, name in enumerate(["start", "pause", "start"]):
        bus.publish_event(Event(name, "t", float(i)))
    bus.deliver(3.0)
    assert [e.stamp_s for e in bus.events_after(0, {"start"})] == [0.0, 2.0]
    assert [e.name for e in bus.events_after(1)] == ["pause", "start"]


def test_tick_cursor_points_before_the_latest_delivery() -> None:
    bus = EventBus(mirror_blackboard=False)
    bus.publish_event(Event("a", "t", 0.0))
    bus.deliver(0.0)
    bus.publish_event(Event("b", "t", 0.01))
    bus.deliver(0.01)
    assert [e.name for e in bus.events_after(bus.tick_cursor())] == ["b"]
    bus.deliver(0.02)
    assert bus.events_after(bus.tick_cursor()) == []


def test_latest_command_is_the_last_delivered_value() -> None:
    bus = EventBus(mirror_blackboard=False)
    bus.publish_command(Command("box_pose", "t", 0.0, 1))
    bus.publish_command(Command("box_pose", "t", 0.005, 2))
    assert bus.latest_command("box_pose") is None
    bus.deliver(0.01)
    command = bus.latest_command("box_pose")
    assert command is not None and command.value == 2
    assert bus.latest_command("other") is None


def test_delivery_mirrors_events_and_commands_onto_the_blackboard() -> None:
    py_trees.blackboard.Blackboard.clear()
    bus = EventBus()
    bus.publish_event(Event("start", "gesture", 0.5, {"confidence": 0.9}))
    bus.publish_event(Event("start", "gesture", 0.6))
    bus.publish_command(Command("box_pose", "hands", 0.5, [1.0, 2.0]))
    bus.deliver(0.6)
    assert Blackboard.get("/events/last/start").stamp_s == 0.6
    assert Blackboard.get("/events/count/start") == 2
    assert Blackboard.get("/commands/box_pose") == [1.0, 2.0]
