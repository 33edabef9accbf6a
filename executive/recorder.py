"""Run directory writer: tree, status changes per tick, events, signals and summary.

Layout of a run directory::

    run.json        how the run was started (tree, parameters, --set overrides, scene and its
                    options, seed, rate, clock, max time, timeline) and the ``ambidex run``
                    arguments that repeat it (``command``)
    timeline.yaml   a copy of the ``--events`` timeline file (only when the run had one)
                    (a timeline.yaml already there that is not the run's is replaced)
    tree.yaml       the tree as loaded (includes expanded, every parameter set)
    nodes.json      the node table (ids are depth-first indices)
    ticks.jsonl     one line per tick in which a status changed:
                    {"tick": k, "t": seconds, "s": [[id, "RUNNING", "feedback"], ...]}
                    (a final line with "halt": true lists nodes halted at the end of the run)
    events.jsonl    every delivered event and command with the tick it was delivered before
    signals.jsonl   signal samples reported by leaves: {"t": seconds, "name": ..., "value": ...}
    summary.json    outcome, sim and wall time, tick statistics, metrics (written at the end)

Every line is flushed when written, so a crash or Ctrl-C loses at most the tick in progress.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import shutil
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from ambidex.errors import ExecutiveError
from ambidex.events import Command, Event
from executive.bus import Delivery
from executive.metrics import SignalSample
from executive.nodetable import NodeRow, write_table
from executive.tree import LoadedTree

StatusChange = tuple[int, str, str]
"""(node id, status name, feedback message)."""


def to_json(value: Any) -> Any:
    """``json.dumps`` default: numpy arrays and scalars, dataclasses, enums, paths."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Path | set | frozenset | tuple):
        return str(value) if isinstance(value, Path) else list(value)
    return repr(value)


def dumps(value: Any) -> str:
    """One compact JSON line."""
    return json.dumps(value, default=to_json, separators=(",", ":"))


TIMELINE_COPY = "timeline.yaml"
"""Name of the copy of the run's ``--events`` timeline file in the run directory."""

RECORDING_FILES = (
    "run.json",
    "tree.yaml",
    "nodes.json",
    "ticks.jsonl",
    "events.jsonl",
    "signals.jsonl",
    "summary.json",
)
"""The files a recording consists of (a directory holding any of them holds a recording)."""


class _Streams:
    """The three line streams of a recording, open for writing."""

    def __init__(self, run_dir: Path) -> None:
        with ExitStack() as opened:
            self.ticks: IO[str] = opened.enter_context(_open(run_dir / "ticks.jsonl"))
            self.events: IO[str] = opened.enter_context(_open(run_dir / "events.jsonl"))
            self.signals: IO[str] = opened.enter_context(_open(run_dir / "signals.jsonl"))
            opened.pop_all()

    def close(self) -> None:
        for stream in (self.ticks, self.events, self.signals):
            stream.close()


def _open(path: Path) -> IO[str]:
    try:
        return open(path, "w", encoding="utf-8")
    except OSError as e:
        raise ExecutiveError(f"cannot write '{path}': {e.strerror}") from e


class Recorder:
    """Writes one run directory; a context manager that closes its files on exit.

    The directory is created if missing. One that already holds a recording is refused at
    construction (so that nothing starts), unless ``overwrite`` is set: then the previous
    recording's files are deleted when the run starts, so no stale file is mixed in.

    Args:
        run_dir: the run directory.
        overwrite: replace a recording already in ``run_dir``.

    Raises:
        ExecutiveError: ``run_dir`` holds a recording and ``overwrite`` is not set, or it is
            not a directory.
    """

    def __init__(self, run_dir: Path | str, overwrite: bool = False) -> None:
        self.run_dir = Path(run_dir)
        self.overwrite = overwrite
        if self.run_dir.exists() and not self.run_dir.is_dir():
            raise ExecutiveError(f"run directory '{run_dir}' exists and is not a directory")
        previous = self.previous_files()
        if previous and not overwrite:
            raise ExecutiveError(
                f"run directory '{run_dir}' already holds a recording ({', '.join(previous)}); "
                "choose another directory or allow overwriting it (ambidex run --overwrite)"
            )
        self._streams: _Streams | None = None

    def previous_files(self) -> list[str]:
        """Names of the recording files already in the run directory."""
        return [name for name in RECORDING_FILES if (self.run_dir / name).exists()]

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(
        self,
        tree: LoadedTree,
        rows: Sequence[NodeRow],
        run_info: dict[str, Any],
        timeline: Path | None = None,
    ) -> None:
        """Create the run directory and write what the run is: run.json, tree.yaml, nodes.json.

        ``timeline`` (the ``--events`` file), when given, is copied to ``timeline.yaml`` (unless
        it is that file already: a timeline kept in the run directory). The copy is not one of
        ``RECORDING_FILES``, so a directory holding only a timeline can still be recorded into.

        Raises:
            ExecutiveError: the directory or a file cannot be written.
        """
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            for name in self.previous_files():
                (self.run_dir / name).unlink()
            (self.run_dir / "run.json").write_text(
                json.dumps(run_info, default=to_json, indent=1) + "\n", encoding="utf-8"
            )
            (self.run_dir / "tree.yaml").write_text(
                yaml.safe_dump(json.loads(dumps(tree.to_data())), sort_keys=False),
                encoding="utf-8",
            )
            write_table(list(rows), self.run_dir / "nodes.json")
            copy = self.run_dir / TIMELINE_COPY
            if timeline is not None and not (copy.exists() and copy.samefile(timeline)):
                shutil.copyfile(timeline, copy)
        except OSError as e:
            raise ExecutiveError(f"cannot write run directory '{self.run_dir}': {e}") from e
        self._streams = _Streams(self.run_dir)

    def tick(
        self,
        tick: int,
        t_s: float,
        changes: list[StatusChange] | None,
        delivery: Delivery,
        samples: Sequence[SignalSample],
        halt: bool = False,
    ) -> None:
        """Record one tick: its status changes, the items delivered before it, new samples.

        Raises:
            ExecutiveError: called before ``start`` or after ``finish``.
        """
        streams = self._streams
        if streams is None:
            raise ExecutiveError(f"recorder of '{self.run_dir}' is not started (or finished)")
        if delivery:
            for item in delivery:
                streams.events.write(dumps(_delivered(tick, t_s, item)) + "\n")
            streams.events.flush()
        if samples:
            for s in samples:
                streams.signals.write(dumps({"t": s.stamp_s, "name": s.name, "value": s.value}))
                streams.signals.write("\n")
            streams.signals.flush()
        if changes:
            line: dict[str, Any] = {"tick": tick, "t": t_s, "s": changes}
            if halt:
                line["halt"] = True
            streams.ticks.write(dumps(line) + "\n")
            streams.ticks.flush()

    def finish(self, summary: dict[str, Any]) -> None:
        """Close the line files and write summary.json (atomically: it is complete or absent).

        Raises:
            ExecutiveError: summary.json cannot be written.
        """
        self.close()
        path = self.run_dir / "summary.json"
        tmp = path.with_suffix(".json.tmp")
        try:
            tmp.write_text(json.dumps(summary, default=to_json, indent=1) + "\n", encoding="utf-8")
            tmp.replace(path)
        except OSError as e:
            raise ExecutiveError(f"cannot write '{path}': {e.strerror}") from e

    def close(self) -> None:
        """Close the line files (idempotent); summary.json is only written by ``finish``."""
        if self._streams is not None:
            self._streams.close()
            self._streams = None


def _delivered(tick: int, t_s: float, item: Event | Command) -> dict[str, Any]:
    """The events.jsonl record of one delivered event or command."""
    record: dict[str, Any] = {
        "tick": tick,
        "t": t_s,
        "name": item.name,
        "source": item.source,
        "stamp_s": item.stamp_s,
    }
    if isinstance(item, Event):
        record["kind"] = "event"
        record["payload"] = item.payload
    else:
        record["kind"] = "command"
        record["value"] = item.value
    return record
