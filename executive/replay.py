"""Replay of a run directory: the status history and the tree's statuses at a chosen time."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ambidex.errors import ExecutiveError
from executive.clock import TIME_TOLERANCE_S
from executive.nodetable import NodeRow, read_table


@dataclass
class Recording:
    """A run directory read back."""

    rows: list[NodeRow]
    ticks: list[dict[str, Any]]
    events: list[dict[str, Any]]
    summary: dict[str, Any] | None

    @classmethod
    def read(cls, run_dir: Path | str) -> Recording:
        """Read a run directory; a missing summary means the run did not finish writing it.

        Raises:
            ExecutiveError: not a run directory.
        """
        run_dir = Path(run_dir)
        nodes = run_dir / "nodes.json"
        if not nodes.is_file():
            raise ExecutiveError(f"'{run_dir}' is not a run directory (no nodes.json)")
        try:
            rows = read_table(nodes)
        except (json.JSONDecodeError, TypeError) as e:
            raise ExecutiveError(f"'{nodes}' is not a node table: {e}") from e
        summary_path = run_dir / "summary.json"
        summary = None
        if summary_path.is_file():
            try:
                summary = json.loads(summary_path.read_text(encoding="utf-8"))
            except json.JSONDecodeError as e:
                raise ExecutiveError(f"'{summary_path}' is not valid JSON: {e}") from e
        return cls(
            rows=rows,
            ticks=_jsonl(run_dir / "ticks.jsonl"),
            events=_jsonl(run_dir / "events.jsonl"),
            summary=summary,
        )

    def end_time_s(self) -> float:
        """Time of the last recorded tick [s]."""
        return float(self.ticks[-1]["t"]) if self.ticks else 0.0

    def state_at(self, t_s: float | None = None) -> tuple[list[str], list[str]]:
        """Status and feedback of every node after the last tick at or before ``t_s``.

        ``None`` is the last tick. The final halt (nodes stopped when the run ended) is not
        applied, so the drawing shows what was running when the run stopped.
        """
        statuses = ["INVALID"] * len(self.rows)
        feedback = [""] * len(self.rows)
        for line in self.ticks:
            if line.get("halt") or (t_s is not None and line["t"] > t_s + TIME_TOLERANCE_S):
                break
            for node_id, status, message in line["s"]:
                statuses[node_id] = status
                feedback[node_id] = message
        return statuses, feedback

    def history_lines(self) -> list[str]:
        """The run in time order: delivered events, then the status changes of each tick."""
        entries: list[tuple[int, int, str]] = [
            (int(e["tick"]), 0, _event_line(e)) for e in self.events
        ]
        for line in self.ticks:
            changes = ", ".join(f"{self.rows[i].name}={s}" for i, s, _ in line["s"])
            halt = bool(line.get("halt"))
            tag = "halt" if halt else f"tick {line['tick']}"
            entries.append(
                (int(line["tick"]), 2 if halt else 1, f"{line['t']:10.3f} s  {tag:>10}  {changes}")
            )
        return [text for _, _, text in sorted(entries, key=lambda e: (e[0], e[1]))]


def _event_line(e: dict[str, Any]) -> str:
    return f"{e['t']:10.3f} s  {e['kind']:>10}  {e['name']} from {e['source']}"


def _jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    out = []
    for text in path.read_text(encoding="utf-8").splitlines():
        if not text.strip():
            continue
        try:
            out.append(json.loads(text))
        except json.JSONDecodeError:
            break  # a line cut short by a crash: everything before it is complete
    return out
