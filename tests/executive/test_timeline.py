"""Timeline files: events at times, on blackboard conditions, commands, positioned errors."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import py_trees
import pytest
from py_trees.blackboard import Blackboard

from drivers.sources import section_names
from executive.bus import EventBus
from executive.diagnostics import Problems
from executive.timeline import load_timeline


def _load(path: Path) -> tuple[list, Problems]:  # type: ignore[type-arg]
    problems = Problems()
    return load_timeline(path, 0, problems), problems


def test_events_are_delivered_at_the_first_tick_at_or_after_their_time(
    write: Callable[[str, str], Path],
) -> None:
    sources, problems = _load(
        write(
            "tl.yaml",
            "events:\n  - {at: 0.015, event: start, payload: {hand: left}}\n"
            "  - {at: 0.02, command: box_pose, value: [1, 2, 3]}\n  - {at: 0.0, event: zero}\n",
        )
    )
    assert not problems and len(sources) == 1
    bus = EventBus(mirror_blackboard=False)
    delivered = []
    for k in range(4):
        sources[0].poll(k * 0.01, bus)
        delivered.append([(i.name, i.stamp_s) for i in bus.deliver(k * 0.01)])
    assert delivered == [[("zero", 0.0)], [], [("start", 0.015), ("box_pose", 0.02)], []]
    assert bus.events_after(0, {"start"})[0].payload == {"hand": "left"}
    command = bus.latest_command("box_pose")
    assert command is not None and command.value == [1, 2, 3]


def test_a_condition_entry_fires_once_after_its_delay(write: Callable[[str, str], Path]) -> None:
    py_trees.blackboard.Blackboard.clear()
    sources, problems = _load(
        write(
            "tl.yaml",
            "events:\n  - when: {key: /task/phase, op: eq, value: lift}\n"
            "    after_s: 0.02\n    event: release\n",
        )
    )
    assert not problems
    bus = EventBus(mirror_blackboard=False)
    fired = []
    for k in range(8):
        if k == 2:
            Blackboard.set("/task/phase", "lift")
        sources[0].poll(k * 0.01, bus)
        fired.append(len(bus.deliver(k * 0.01)))
    assert fired == [0, 0, 0, 0, 1, 0, 0, 0]  # true from t = 0.02, fires at 0.02 + 0.02


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "events:\n  - {at: 1.0}\n",
            ["tl.yaml:2:5: error: timeline entry: an entry needs exactly one of 'event' or "
             "'command'"],
        ),
        (
            "events:\n  - {at: 1.0, when: {key: /a}, event: x}\n",
            ["tl.yaml:2:5: error: timeline entry: an entry needs exactly one of 'at' (a time) or "
             "'when' (a condition)"],
        ),
        (
            "events:\n  - {at: -1, event: x}\n  - {at: 1, evnt: x}\n",
            ["tl.yaml:2:10: error: parameter 'at' of timeline entry: Input should be greater than "
             "or equal to 0 (got -1)",
             "tl.yaml:3:13: error: unknown parameter 'evnt' for timeline entry; did you mean "
             "'event'?"],
        ),
        (
            "evnts:\n  - {at: 1, event: x}\n",
            ["tl.yaml:1:1: error: unknown timeline section 'evnts'; known sections: "
             + ", ".join(["events", *section_names()])],
        ),
        ("events: {at: 1}\n", ["tl.yaml:1:9: error: 'events' must be a list of entries"]),
    ],
)  # fmt: skip
def test_bad_timelines_report_positions(
    text: str,
    expected: list[str],
    write: Callable[[str, str], Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    write("tl.yaml", text)
    monkeypatch.chdir(tmp_path)
    _, problems = _load(Path("tl.yaml"))
    assert [str(d) for d in problems.items] == expected
