"""Replay of a run directory: the status history and the tree's statuses at a chosen time.

Every line of ``ticks.jsonl`` and ``events.jsonl`` is checked against the recorder's format
(a tick number, a finite time, status changes of known node ids); a line that is not is kept
out and reported as damage (``RUN/ticks.jsonl:2: damaged line (...)``), so that replay shows
what it could read and says that the recording is damaged instead of drawing a wrong tree.

A recording can be read while its run still writes it (the live viewer): ``refresh`` reads the
lines completed since the last read, and a line still being written waits for the next one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from executive.clock import TIME_TOLERANCE_S
from executive.diagnostics import Diagnostic, Mark, TreeLoadError
from executive.nodetable import NodeRow, read_table

STATUSES = ("INVALID", "RUNNING", "SUCCESS", "FAILURE")
"""Status names a tick line may hold."""


LINE_FILES = ("ticks.jsonl", "events.jsonl", "signals.jsonl", "blackboard.jsonl", "timing.jsonl")
"""The JSON-lines files of a run directory, read by ``Recording``."""


@dataclass
class Recording:
    """A run directory read back.

    Attributes:
        rows: the node table.
        ticks: the tick lines that are intact, in file order.
        events: the event lines that are intact, in file order.
        summary: summary.json, or None when the run did not finish writing it (or it is damaged).
        damage: one message per damaged line or file (``PATH:LINE: damaged line (why)``).
        run_dir: the run directory (None for a recording built in memory).
        signals: the signal samples (``signals.jsonl``), in file order.
        blackboard: the blackboard changes (``blackboard.jsonl`` after its header).
        timing: the tick-duration chunks (``timing.jsonl`` after its header).
    """

    rows: list[NodeRow]
    ticks: list[dict[str, Any]]
    events: list[dict[str, Any]]
    summary: dict[str, Any] | None
    damage: list[str] = field(default_factory=list)
    run_dir: Path | None = None
    signals: list[dict[str, Any]] = field(default_factory=list)
    blackboard: list[dict[str, Any]] = field(default_factory=list)
    timing: list[dict[str, Any]] = field(default_factory=list)
    _tails: dict[str, _Tail] = field(default_factory=dict, repr=False)

    @classmethod
    def read(cls, run_dir: Path | str, live: bool = False) -> Recording:
        """Read a run directory; damaged lines are left out and listed in ``damage``.

        Args:
            run_dir: the run directory.
            live: the run still writes it: a last line without its newline is not damage
                (it is read by a later ``refresh``).

        Raises:
            TreeLoadError: not a run directory, or its node table cannot be read (reported at
                ``RUN_DIR/nodes.json:LINE:COL``).
        """
        run_dir = Path(run_dir)
        nodes = run_dir / "nodes.json"
        if not nodes.is_file():
            raise _unreadable(
                Mark(nodes, 1, 1), f"'{run_dir}' is not a run directory (no nodes.json)"
            )
        try:
            rows = read_table(nodes)
        except json.JSONDecodeError as e:
            raise _unreadable(Mark(nodes, e.lineno, e.colno), f"not a node table: {e.msg}") from e
        except (OSError, ValueError, TypeError, KeyError) as e:  # UTF-8 or field errors
            raise _unreadable(Mark(nodes, 1, 1), f"not a node table: {_short(str(e))}") from e
        if [r.id for r in rows] != list(range(len(rows))):
            raise _unreadable(Mark(nodes, 1, 1), "not a node table: ids are not 0, 1, 2, ...")
        return cls.follow(run_dir, rows, live)

    @classmethod
    def follow(cls, run_dir: Path, rows: list[NodeRow], live: bool = True) -> Recording:
        """The recording of ``run_dir`` with a known node table (a run that is starting: its
        files may not exist yet); ``refresh`` reads them as they grow."""
        damage: list[str] = []
        summary = _summary(run_dir / "summary.json", damage)
        count = len(rows)
        recording = cls(rows=rows, ticks=[], events=[], summary=summary, damage=damage)
        recording.run_dir = run_dir
        recording._tails = {
            "ticks.jsonl": _Tail(
                run_dir / "ticks.jsonl", lambda d: _tick_problem(d, count), recording.ticks
            ),
            "events.jsonl": _Tail(run_dir / "events.jsonl", _event_problem, recording.events),
            "signals.jsonl": _Tail(run_dir / "signals.jsonl", _signal_problem, recording.signals),
            "blackboard.jsonl": _Tail(
                run_dir / "blackboard.jsonl", _blackboard_problem, recording.blackboard, header=True
            ),
            "timing.jsonl": _Tail(
                run_dir / "timing.jsonl", _timing_problem, recording.timing, header=True
            ),
        }
        recording.refresh(final=not live)
        return recording

    def refresh(self, final: bool = False) -> bool:
        """Read the lines written since the last read (and summary.json once it exists).

        Args:
            final: the run has ended: a last line without its newline is damage.

        Returns:
            Whether anything new was read.
        """
        grew = False
        for tail in self._tails.values():
            grew = tail.read(self.damage, final) or grew
        if self.summary is None and self.run_dir is not None:
            self.summary = _summary(self.run_dir / "summary.json", self.damage)
        return grew

    @property
    def outcome(self) -> str:
        """The run's outcome: ``damaged`` when any line is, else the summary's."""
        if self.damage:
            return "damaged"
        if self.summary is None:
            return "incomplete (no summary)"
        return str(self.summary.get("outcome", "unknown"))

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


def _summary(path: Path, damage: list[str]) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        summary = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError) as e:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        damage.append(f"{path}: damaged file ({_short(str(e))})")
        return None
    if not isinstance(summary, dict):
        damage.append(f"{path}: damaged file (not a JSON object)")
        return None
    return summary


class _Tail:
    """Reads the intact lines of a JSON-lines file as it grows, into ``out``.

    Args:
        path: the file (it may not exist yet).
        problem_of: what is wrong with a parsed line, or None.
        out: where intact lines are appended.
        header: the first line is a format header (``{"version": ...}``), kept in ``header``.
    """

    def __init__(
        self, path: Path, problem_of: Any, out: list[dict[str, Any]], header: bool = False
    ) -> None:
        self.path = path
        self.problem_of = problem_of
        self.out = out
        self.expect_header = header
        self.header: dict[str, Any] | None = None
        self._offset = 0
        self._number = 0
        self._failed = False

    def read(self, damage: list[str], final: bool) -> bool:
        """Append the lines completed since the last read; True when any was."""
        if self._failed or not self.path.is_file():
            return False
        try:
            with open(self.path, "rb") as f:
                f.seek(self._offset)
                data = f.read()
        except OSError as e:
            damage.append(f"{self.path}: cannot read ({e.strerror})")
            self._failed = True
            return False
        end = data.rfind(b"\n") + 1
        complete, rest = data[:end], data[end:]
        self._offset += end
        grew = False
        for raw in complete.split(b"\n")[:-1]:
            self._number += 1
            grew = self._line(raw, damage, cut=False) or grew
        if final and rest.strip():
            self._number += 1
            self._offset += len(rest)
            self._line(rest, damage, cut=True)
        return grew

    def _line(self, raw: bytes, damage: list[str], cut: bool) -> bool:
        if not raw.strip():
            return False
        where = f"{self.path}:{self._number}"
        try:
            value = json.loads(raw.decode("utf-8"))
        except ValueError as e:
            why = "cut short: the run stopped while writing it" if cut else _short(str(e))
            damage.append(f"{where}: damaged line ({why})")
            return False
        if self.expect_header and self.header is None and self._number == 1:
            if isinstance(value, dict) and _is_int(value.get("version")):
                self.header = value
                return False
            damage.append(f'{where}: damaged line (no format header {{"version": ...}})')
            return False
        problem = self.problem_of(value)
        if problem is not None:
            damage.append(f"{where}: damaged line ({problem})")
            return False
        self.out.append(value)
        return True


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_time(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _tick_problem(line: Any, node_count: int) -> str | None:
    """What is wrong with one ticks.jsonl record, or None."""
    if not isinstance(line, dict):
        return "not a JSON object"
    if not _is_int(line.get("tick")) or line["tick"] < 0:
        return "'tick' is not a tick number"
    if not _is_time(line.get("t")):
        return "'t' is not a finite time"
    changes = line.get("s")
    if not isinstance(changes, list):
        return "'s' is not a list of status changes"
    for change in changes:
        if not (isinstance(change, list) and len(change) == 3):
            return "a status change is not [id, status, feedback]"
        node_id, status, message = change
        if not _is_int(node_id) or not 0 <= node_id < node_count:
            return f"node id {node_id!r} is not one of the {node_count} nodes of nodes.json"
        if status not in STATUSES:
            return f"status {_short(repr(status))} is not one of {', '.join(STATUSES)}"
        if not isinstance(message, str):
            return "a feedback message is not text"
    return None


def _stamped_problem(line: Any, text_keys: tuple[str, ...]) -> str | None:
    """What is wrong with a record of a tick, a time and the text fields ``text_keys``, or None."""
    if not isinstance(line, dict):
        return "not a JSON object"
    if not _is_int(line.get("tick")):
        return "'tick' is not a tick number"
    if not _is_time(line.get("t")):
        return "'t' is not a finite time"
    for key in text_keys:
        if not isinstance(line.get(key), str):
            return f"'{key}' is not text"
    return None


def _event_problem(line: Any) -> str | None:
    """What is wrong with one events.jsonl record, or None."""
    return _stamped_problem(line, ("kind", "name", "source"))


def _signal_problem(line: Any) -> str | None:
    """What is wrong with one signals.jsonl record, or None."""
    if not isinstance(line, dict):
        return "not a JSON object"
    if not _is_time(line.get("t")):
        return "'t' is not a finite time"
    if not isinstance(line.get("name"), str):
        return "'name' is not text"
    return None


def _blackboard_problem(line: Any) -> str | None:
    """What is wrong with one blackboard.jsonl record, or None."""
    return _stamped_problem(line, ("key", "writer"))


def _timing_problem(line: Any) -> str | None:
    """What is wrong with one timing.jsonl record, or None."""
    if not isinstance(line, dict):
        return "not a JSON object"
    if not _is_int(line.get("tick")):
        return "'tick' is not a tick number"
    durations, lateness = line.get("duration_ms"), line.get("lateness_ms")
    if not (isinstance(durations, list) and all(_is_time(d) for d in durations)):
        return "'duration_ms' is not a list of times"
    if not (isinstance(lateness, list) and len(lateness) == len(durations)):
        return "'lateness_ms' is not a list as long as 'duration_ms'"
    return None


def _unreadable(mark: Mark, message: str) -> TreeLoadError:
    """The error of a recording that cannot be read at all, at its position."""
    return TreeLoadError([Diagnostic(mark, message)])


def _short(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
