"""The recorder's line files: signal lines written directly, and buffered until a flush."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ambidex.events import EventSink
from executive import recorder
from executive.loader import load_tree
from executive.recorder import Recorder, dumps, signal_line
from executive.runner import Runner, RunOptions

SIGNALS: list[tuple[Any, Any, Any]] = [
    (0.0, "bb:/task/phase", "wait_start"),
    (0.01, "truth/box/x", 0.49539958693835456),
    (9.950000000000001, "squeeze.force_n", -1e-7),
    (1.5, "count", 3),
    (2.0, "flag", True),
    (2.0, "flag", False),
    (2.0, "nothing", None),
    (3.0, "box_m", [0.5, -0.25, 1e300]),
    (3.0, "empty", []),
    (3.0, "ints", [1, 2, -3]),
    (3.0, "mixed", [1.0, True]),
    (3.0, "nested", [[1.0, 2.0], [3.0]]),
    (3.0, "tuple", (1.0, 2.0)),
    (3.0, "dict", {"a": 1.0}),
    (3.0, "numpy", np.float64(0.1)),
    (3.0, "array", np.array([1.0, 2.0])),
    (3.0, "nan", math.nan),
    (3.0, "list with inf", [1.0, math.inf]),
    (math.nan, "nan stamp", 1.0),
    (4, "int stamp", 1.0),
    (4.0, 'naïve \u2603 "quoted"', "caf\u00e9\n"),
]


@pytest.mark.parametrize(("stamp", "name", "value"), SIGNALS)
def test_a_signal_line_is_the_text_dumps_writes_for_its_record(
    stamp: Any, name: Any, value: Any
) -> None:
    line = signal_line(stamp, name, value)
    assert line == dumps({"t": stamp, "name": name, "value": value})
    json.loads(line)  # strict JSON (NaN written as null with a note)


class _ReadsTicksFile:
    """An event source that reads ticks.jsonl on every poll (what a reader sees meanwhile)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.seen: list[int] = []

    def poll(self, now_s: float, sink: EventSink) -> None:
        text = self.path.read_text() if self.path.exists() else ""
        self.seen.append(len(text.splitlines()))


def _status_changing_tree(tmp_path: Path) -> Path:
    tree = tmp_path / "t.yaml"
    tree.write_text(
        "root:\n  sequence:\n    children:\n"
        + "".join(f"      - wait: {{name: w{i}, duration_s: 0.02}}\n" for i in range(5))
    )
    return tree


def test_lines_stay_buffered_between_flushes_and_the_finished_recording_is_complete(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(recorder, "FLUSH_PERIOD_S", math.inf)  # never by time during the run
    run_dir = tmp_path / "run"
    reader = _ReadsTicksFile(run_dir / "ticks.jsonl")
    tree = load_tree(_status_changing_tree(tmp_path))
    result = Runner(tree, None, [reader], RunOptions(), Recorder(run_dir)).run()
    assert result.outcome == "success"
    assert max(reader.seen) == 0  # nothing reached the file while the run ticked
    lines = [json.loads(x) for x in (run_dir / "ticks.jsonl").read_text().splitlines()]
    assert len(lines) >= 6 and lines[-1]["s"][0] == [0, "SUCCESS", ""]


def test_a_watched_run_flushes_its_lines_at_the_end_of_every_tick(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(recorder, "FLUSH_PERIOD_S", math.inf)
    run_dir = tmp_path / "run"
    reader = _ReadsTicksFile(run_dir / "ticks.jsonl")
    tree = load_tree(_status_changing_tree(tmp_path))
    runner = Runner(tree, None, [reader], RunOptions(), Recorder(run_dir))
    on_file: list[int] = []
    runner.tick_hooks.append(
        lambda r: on_file.append(len((run_dir / "ticks.jsonl").read_text().splitlines()))
    )
    runner.run()
    changed = [json.loads(x)["tick"] for x in (run_dir / "ticks.jsonl").read_text().splitlines()]
    # after tick k the file holds every line of the ticks up to k
    assert on_file == [sum(1 for c in changed if c <= k) for k in range(len(on_file))]


def test_a_run_flushes_by_time_when_nothing_watches_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(recorder, "FLUSH_PERIOD_S", 0.0)  # every end of tick is due
    run_dir = tmp_path / "run"
    reader = _ReadsTicksFile(run_dir / "ticks.jsonl")
    tree = load_tree(_status_changing_tree(tmp_path))
    Runner(tree, None, [reader], RunOptions(), Recorder(run_dir)).run()
    assert reader.seen[1] == 1  # tick 0's line was on the file when tick 1 polled


@pytest.mark.parametrize(
    "array",
    [
        np.eye(4),
        np.array([1.0, math.nan, math.inf]),
        np.arange(6, dtype=np.int32).reshape(2, 3),
        np.array([True, False]),
        np.array(2.5),
        np.zeros((0, 3)),
        np.array([0.1, 0.2], dtype=np.float32),
        np.array([1 + 2j]),
    ],
)
def test_a_small_array_is_summarised_as_its_numbers_are(array: np.ndarray) -> None:
    from executive.blackboard_log import summarise

    assert dumps(summarise(array)) == dumps(summarise(array.tolist()))
