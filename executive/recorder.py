"""Run directory writer: tree, status changes per tick, events, signals and summary.

Layout of a run directory::

    run.json        how the run was started (tree, parameters, scene, seed, period, clock)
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
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from ambidex.errors import ExecutiveError
from ambidex.events import Event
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


class Recorder:
    """Writes one run directory (created if missing; existing recordings are replaced)."""

    def __init__(self, run_dir: Path | str) -> None:
        self.run_dir = Path(run_dir)
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ExecutiveError(f"cannot create run directory '{run_dir}': {e.strerror}") from e
        (self.run_dir / "summary.json").unlink(missing_ok=True)
        self._ticks: IO[str] = open(self.run_dir / "ticks.jsonl", "w", encoding="utf-8")  # noqa: SIM115
        self._events: IO[str] = open(self.run_dir / "events.jsonl", "w", encoding="utf-8")  # noqa: SIM115
        self._signals: IO[str] = open(self.run_dir / "signals.jsonl", "w", encoding="utf-8")  # noqa: SIM115

    def start(self, tree: LoadedTree, rows: Sequence[NodeRow], run_info: dict[str, Any]) -> None:
        """Write what the run is: run.json, tree.yaml and nodes.json."""
        (self.run_dir / "run.json").write_text(
            json.dumps(run_info, default=to_json, indent=1) + "\n", encoding="utf-8"
        )
        (self.run_dir / "tree.yaml").write_text(
            yaml.safe_dump(json.loads(dumps(tree.to_data())), sort_keys=False), encoding="utf-8"
        )
        write_table(list(rows), self.run_dir / "nodes.json")

    def tick(
        self,
        tick: int,
        t_s: float,
        changes: list[StatusChange] | None,
        delivery: Delivery,
        samples: Sequence[SignalSample],
        halt: bool = False,
    ) -> None:
        """Record one tick: its status changes, the items delivered before it, new samples."""
        if delivery:
            for item in delivery:
                record: dict[str, Any] = {"tick": tick, "t": t_s, "name": item.name}
                record["source"] = item.source
                record["stamp_s"] = item.stamp_s
                if isinstance(item, Event):
                    record["kind"] = "event"
                    record["payload"] = item.payload
                else:
                    record["kind"] = "command"
                    record["value"] = item.value
                self._events.write(dumps(record) + "\n")
            self._events.flush()
        if samples:
            for s in samples:
                self._signals.write(dumps({"t": s.stamp_s, "name": s.name, "value": s.value}))
                self._signals.write("\n")
            self._signals.flush()
        if changes:
            line: dict[str, Any] = {"tick": tick, "t": t_s, "s": changes}
            if halt:
                line["halt"] = True
            self._ticks.write(dumps(line) + "\n")
            self._ticks.flush()

    def finish(self, summary: dict[str, Any]) -> None:
        """Write summary.json and close every file."""
        for f in (self._ticks, self._events, self._signals):
            f.close()
        path = self.run_dir / "summary.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(summary, default=to_json, indent=1) + "\n", encoding="utf-8")
        tmp.replace(path)
