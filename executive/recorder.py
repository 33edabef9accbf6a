"""Run directory writer: tree, status changes per tick, events, signals and summary.

Layout of a run directory::

    run.json        how the run was started (tree, parameters, --set overrides, scene and its
                    options, seed, rate, clock, max time, timeline), the ``ambidex run``
                    arguments that repeat it (``command``) and the files this recording owns
                    (``recording_files``: all that ``--overwrite`` may delete)
    timeline.yaml   a copy of the ``--events`` timeline file (only when the run had one)
                    (a timeline.yaml already there that is not the run's is replaced)
    tree.yaml       the tree as loaded (includes expanded, every parameter set)
    nodes.json      the node table (ids are depth-first indices)
    ticks.jsonl     one line per tick in which a status changed:
                    {"tick": k, "t": seconds, "s": [[id, "RUNNING", "feedback"], ...]}
                    (a final line with "halt": true lists nodes halted at the end of the run)
    events.jsonl    every delivered event and command with the tick it was delivered before
    signals.jsonl   signal samples reported by leaves: {"t": seconds, "name": ..., "value": ...}
    blackboard.jsonl  one line per blackboard change (executive/blackboard_log.py), first a
                    header {"version": 1, "blackboard": true}, then
                    {"tick": k, "t": seconds, "key": "/box/pose", "value": JSON, "writer": uid}
                    (writer: the node's uid, or "executive" for what the event bus sets;
                    "unset": true when a key was removed)
    timing.jsonl    wall duration of every tick, in chunks: a header {"version": 1,
                    "period_s": ...}, then {"tick": first tick, "duration_ms": [...],
                    "lateness_ms": [...]} per TIMING_CHUNK ticks (and the rest at the end)
    summary.json    outcome, sim and wall time, tick statistics, metrics (written at the end)

Lines are buffered: the runner flushes them at the end of a tick at least every
``FLUSH_PERIOD_S`` of wall time (every tick while a viewer or hook watches the run), and every
way out of a run (its end, Ctrl-C, a leaf's exception) closes the files, so such a recording is
complete; a process killed outright loses at most the last ``FLUSH_PERIOD_S``. All JSON is
strict: a NaN or infinite number is written as null and its place is listed under
``"nonfinite"`` in the same record.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import json
import math
import shutil
import time
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from ambidex.errors import ExecutiveError
from ambidex.events import Command, Event
from executive.blackboard_log import BlackboardWrite
from executive.bus import Delivery
from executive.metrics import SignalSample
from executive.nodetable import NodeRow, write_table
from executive.recording_mirror import RecordingMirror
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


NONFINITE_KEY = "nonfinite"
"""Key listing, in a JSON record, the places of numbers written as null (NaN, inf)."""


def strict(value: Any) -> Any:
    """``value`` as plain JSON data with every NaN or infinity replaced by null.

    A mapping in which a number was replaced gets ``"nonfinite": [places]`` (``"a.b[2]"``) at
    its top, so that a strict reader sees null and a person sees why.
    """
    try:
        json.dumps(value, default=to_json, allow_nan=False)
    except ValueError:
        pass
    else:
        return value
    data = json.loads(json.dumps(value, default=to_json))
    places: list[str] = []
    data = _nulled(data, "", places)
    if isinstance(data, dict):
        data[NONFINITE_KEY] = places
    return data


def _nulled(value: Any, place: str, places: list[str]) -> Any:
    """``value`` with non-finite floats as None; their places appended to ``places``."""
    if isinstance(value, float) and not math.isfinite(value):
        places.append(place or "(value)")
        return None
    if isinstance(value, dict):
        return {
            k: _nulled(v, f"{place}.{k}" if place else str(k), places) for k, v in value.items()
        }
    if isinstance(value, list):
        return [_nulled(v, f"{place}[{i}]", places) for i, v in enumerate(value)]
    return value


_COMPACT = json.JSONEncoder(default=to_json, separators=(",", ":"), allow_nan=False)
"""The encoder of every compact line (what ``json.dumps`` with these options builds per call)."""

_ascii_string = json.encoder.encode_basestring_ascii  # what _COMPACT writes a str with
_float_repr = float.__repr__  # ... a float with (the C encoder calls float.__repr__)
_int_repr = int.__repr__


def _plain_number(value: Any) -> str | None:
    """The JSON text ``_COMPACT`` writes for a finite float or an int (not a bool), else None."""
    kind = type(value)
    if kind is float:
        return _float_repr(value) if math.isfinite(value) else None
    if kind is int:
        return _int_repr(value)
    return None


def _plain_value(value: Any) -> str | None:
    """The JSON text ``_COMPACT`` writes for a signal's usual values: a finite number, a str,
    None, a bool or a list of finite numbers; None for anything else (the caller encodes it)."""
    text = _plain_number(value)
    if text is not None:
        return text
    kind = type(value)
    if kind is str:
        return _ascii_string(value)
    if value is None:
        return "null"
    if kind is bool:
        return "true" if value else "false"
    if kind is list:
        parts = []
        for x in value:
            part = _plain_number(x)
            if part is None:
                return None
            parts.append(part)
        return "[" + ",".join(parts) + "]"
    return None


def signal_line(stamp_s: float, name: str, value: Any) -> str:
    """The signals.jsonl line of one sample (no newline): ``dumps({"t", "name", "value"})``,
    written directly for plain stamps, names and values (the same text, in half the time)."""
    t = _plain_number(stamp_s)
    v = _plain_value(value)
    if t is None or v is None or type(name) is not str:
        return dumps({"t": stamp_s, "name": name, "value": value})
    return '{"t":' + t + ',"name":' + _ascii_string(name) + ',"value":' + v + "}"


def dumps(value: Any, indent: int | None = None) -> str:
    """JSON text (one compact line unless ``indent``), strict: no NaN or infinity (see strict)."""
    if indent is None:
        try:
            return _COMPACT.encode(value)
        except ValueError:  # a NaN or infinity somewhere: written as null with a note
            return _COMPACT.encode(strict(value))
    try:
        return json.dumps(value, default=to_json, indent=indent, allow_nan=False)
    except ValueError:
        return json.dumps(strict(value), default=to_json, indent=indent, allow_nan=False)


TIMELINE_COPY = "timeline.yaml"
"""Name of the copy of the run's ``--events`` timeline file in the run directory."""

PLOT_FILES = ("plots/signals.png", "plots/timeline.png")
"""Plots drawn into a run directory after the run (``executive.plots``)."""

OWN_FILES_KEY = "recording_files"
"""Key of run.json listing every file the recording wrote (what ``--overwrite`` may remove)."""

RECORDING_FILES = (
    "run.json",
    "tree.yaml",
    "nodes.json",
    "ticks.jsonl",
    "events.jsonl",
    "signals.jsonl",
    "blackboard.jsonl",
    "timing.jsonl",
    "summary.json",
    "robot.json",  # the robot-state recording (executive/robot_recording.py, ROBOT_FILES)
    "robot.jsonl",
    "robot.urdf",
    "run.mcap",  # ambidex run --mcap (executive/mcap_writer.py)
)
"""The files a recording consists of (a directory holding any of them holds a recording)."""


BLACKBOARD_VERSION = 1
"""Format version of blackboard.jsonl (its header line)."""

TIMING_VERSION = 1
"""Format version of timing.jsonl (its header line)."""

TIMING_CHUNK = 100
"""Ticks per timing.jsonl line."""

FLUSH_PERIOD_S = 0.25
"""Longest wall time between two flushes of the line files while a run ticks [s]
(``Recorder.end_tick``); what a killed process can lose."""

LINE_BUFFER_BYTES = 1 << 16
"""Write buffer of each line file [bytes] (a write call when it fills, else at a flush)."""


class _Streams:
    """The line streams of a recording, open for writing."""

    def __init__(self, run_dir: Path) -> None:
        with ExitStack() as opened:
            self.ticks: IO[str] = opened.enter_context(_open(run_dir / "ticks.jsonl"))
            self.events: IO[str] = opened.enter_context(_open(run_dir / "events.jsonl"))
            self.signals: IO[str] = opened.enter_context(_open(run_dir / "signals.jsonl"))
            self.blackboard: IO[str] = opened.enter_context(_open(run_dir / "blackboard.jsonl"))
            self.timing: IO[str] = opened.enter_context(_open(run_dir / "timing.jsonl"))
            opened.pop_all()

    def flush(self) -> None:
        for stream in (self.ticks, self.events, self.signals, self.blackboard, self.timing):
            stream.flush()

    def close(self) -> None:
        for stream in (self.ticks, self.events, self.signals, self.blackboard, self.timing):
            stream.close()


def _open(path: Path) -> IO[str]:
    try:
        return open(path, "w", encoding="utf-8", buffering=LINE_BUFFER_BYTES)
    except OSError as e:
        raise ExecutiveError(f"cannot write '{path}': {e.strerror}") from e


class Recorder:
    """Writes one run directory; a context manager that closes its files on exit.

    The directory is created if missing (``prepare``). A directory that is not empty is used
    only when it holds an ambidex recording (its run.json lists the recording's files) and
    ``overwrite`` is set: then exactly the files that recording lists as its own are deleted
    when the run starts, so no stale file is mixed in and no other file is touched. A directory
    holding nothing but a timeline (``timeline.yaml``) is recorded into as well. Everything is
    refused at construction, so that nothing starts.

    Args:
        run_dir: the run directory.
        overwrite: replace a recording already in ``run_dir``.

    Raises:
        ExecutiveError: ``run_dir`` is not a directory, holds a recording and ``overwrite`` is
            not set, or is not empty and holds no recording.
    """

    def __init__(self, run_dir: Path | str, overwrite: bool = False) -> None:
        self.run_dir = Path(run_dir)
        self.overwrite = overwrite
        if self.run_dir.exists() and not self.run_dir.is_dir():
            raise ExecutiveError(f"run directory '{run_dir}' exists and is not a directory")
        self._previous = self._recorded_files()
        if self._previous and not overwrite:
            raise ExecutiveError(
                f"run directory '{run_dir}' already holds a recording "
                f"({', '.join(self._previous)}); choose another directory or allow overwriting "
                "it (ambidex run --overwrite)"
            )
        others = [] if self._previous else self._foreign_entries()
        if others:
            more = f" and {len(others) - 5} more" if len(others) > 5 else ""
            shown = ", ".join(others[:5]) + more
            raise ExecutiveError(
                f"run directory '{run_dir}' is not empty and holds no ambidex recording "
                f"(found {shown}); choose a new or empty directory (--overwrite only replaces "
                "a recording)"
            )
        self._streams: _Streams | None = None
        self._flushed_s = 0.0  # wall clock of the latest flush (time.monotonic) [s]
        self._timed = 0
        self._created: list[Path] = []
        self._written: list[str] = []
        self.mirrors: list[RecordingMirror] = []
        """Also given every record this recorder writes (the MCAP file, the live Foxglove
        server: ``executive/foxglove_channels.py``)."""

    def note_files(self, names: Sequence[str]) -> None:
        """Files another writer put into the run directory for this run (``discard`` removes
        them too); call after ``start``."""
        self._written += [n for n in names if n not in self._written]

    def previous_files(self) -> list[str]:
        """Files of the recording already in the run directory (relative names)."""
        return list(self._previous)

    def _recorded_files(self) -> list[str]:
        """The files that the recording in ``run_dir`` lists as its own and that exist."""
        info_path = self.run_dir / "run.json"
        if not info_path.is_file():
            return []
        try:
            info = json.loads(info_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            return []
        if not isinstance(info, dict) or "command" not in info:
            return []  # a run.json that ambidex did not write
        own = info.get(OWN_FILES_KEY)
        if not (isinstance(own, list) and all(isinstance(n, str) for n in own)):
            own = [*RECORDING_FILES, *PLOT_FILES]  # written before recordings listed their files
        allowed = {*RECORDING_FILES, *PLOT_FILES, TIMELINE_COPY}
        return [n for n in own if n in allowed and (self.run_dir / n).is_file()]

    def _foreign_entries(self) -> list[str]:
        """Entries of ``run_dir`` other than a timeline copy (it holds no recording)."""
        if not self.run_dir.is_dir():
            return []
        try:
            names = sorted(p.name for p in self.run_dir.iterdir())
        except OSError as e:
            raise ExecutiveError(f"cannot list run directory '{self.run_dir}': {e.strerror}") from e
        return [n for n in names if n != TIMELINE_COPY]

    def prepare(self) -> None:
        """Create the run directory (and its missing parents) and check that it is writable.

        Raises:
            ExecutiveError: it cannot be created or written.
        """
        missing = []
        parent = self.run_dir
        while not parent.exists() and parent != parent.parent:
            missing.append(parent)
            parent = parent.parent
        probe = self.run_dir / ".ambidex-write-test"
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            self._created = list(reversed(missing))
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as e:
            self.discard()
            raise ExecutiveError(
                f"cannot write run directory '{self.run_dir}': {e.strerror}"
            ) from e

    def discard(self) -> None:
        """Remove what this recorder wrote and the directories it created (a run never started).

        Files of a previous recording already deleted by ``start`` are gone; nothing else in the
        directory is touched.
        """
        self.close()
        for name in self._written:
            with contextlib.suppress(OSError):
                (self.run_dir / name).unlink()
        self._written = []
        for directory in reversed(self._created):
            with contextlib.suppress(OSError):
                directory.rmdir()  # only when empty
        self._created = []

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
        copy = self.run_dir / TIMELINE_COPY
        copied = timeline is not None and not (copy.exists() and copy.samefile(timeline))
        own = [*RECORDING_FILES, *PLOT_FILES, *([TIMELINE_COPY] if copied else [])]
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            for name in self._previous:
                (self.run_dir / name).unlink(missing_ok=True)
            self._previous = []
            self._written = ["run.json", "tree.yaml", "nodes.json"]
            if copied:
                self._written.append(TIMELINE_COPY)
            (self.run_dir / "run.json").write_text(
                dumps({**run_info, OWN_FILES_KEY: own}, indent=1) + "\n", encoding="utf-8"
            )
            (self.run_dir / "tree.yaml").write_text(
                yaml.safe_dump(json.loads(dumps(tree.to_data())), sort_keys=False),
                encoding="utf-8",
            )
            write_table(list(rows), self.run_dir / "nodes.json")
            if timeline is not None and copied:
                shutil.copyfile(timeline, copy)
        except OSError as e:
            raise ExecutiveError(f"cannot write run directory '{self.run_dir}': {e}") from e
        self._written += [
            "ticks.jsonl", "events.jsonl", "signals.jsonl", "blackboard.jsonl", "timing.jsonl"
        ]  # fmt: skip
        self._streams = _Streams(self.run_dir)
        self._streams.blackboard.write(dumps({"version": BLACKBOARD_VERSION, "blackboard": True}))
        self._streams.blackboard.write("\n")
        self._streams.blackboard.flush()
        period = run_info.get("rate_hz")
        self._streams.timing.write(
            dumps({"version": TIMING_VERSION, "period_s": 1.0 / period if period else None})
        )
        self._streams.timing.write("\n")
        self._streams.timing.flush()
        self._flushed_s = time.monotonic()
        self._timed = 0
        for mirror in self.mirrors:
            mirror.start(tree, rows, run_info)
            self.note_files(mirror.files)

    def tick(
        self,
        tick: int,
        t_s: float,
        changes: list[StatusChange] | None,
        delivery: Delivery,
        samples: Sequence[SignalSample],
        halt: bool = False,
        blackboard: Sequence[BlackboardWrite] = (),
    ) -> None:
        """Record one tick: status changes, items delivered before it, samples, blackboard writes.

        Raises:
            ExecutiveError: called before ``start`` or after ``finish``.
        """
        streams = self._streams
        if streams is None:
            raise ExecutiveError(f"recorder of '{self.run_dir}' is not started (or finished)")
        if delivery:
            for item in delivery:
                streams.events.write(dumps(delivered_record(tick, t_s, item)) + "\n")
        if samples:
            streams.signals.write(
                "".join([signal_line(s.stamp_s, s.name, s.value) + "\n" for s in samples])
            )
        if blackboard:
            for w in blackboard:
                record: dict[str, Any] = {
                    "tick": tick, "t": t_s, "key": w.key, "value": w.value, "writer": w.writer
                }  # fmt: skip
                if w.unset:
                    record["unset"] = True
                streams.blackboard.write(dumps(record) + "\n")
        if changes:
            line: dict[str, Any] = {"tick": tick, "t": t_s, "s": changes}
            if halt:
                line["halt"] = True
            streams.ticks.write(dumps(line) + "\n")
        for mirror in self.mirrors:
            mirror.tick(tick, t_s, changes, delivery, samples, halt=halt, blackboard=blackboard)

    def end_tick(self, every_tick: bool = False) -> bool:
        """The runner's tick is recorded: flush the line files when ``FLUSH_PERIOD_S`` of wall
        time passed since the last flush, or always with ``every_tick`` (a viewer reads them
        while the run goes on). Returns whether it flushed (the caller flushes its other
        writers with it: the robot recording)."""
        if self._streams is None:
            return False
        now = time.monotonic()
        if not every_tick and now - self._flushed_s < FLUSH_PERIOD_S:
            return False
        self._streams.flush()
        self._flushed_s = now
        return True

    def flush(self) -> None:
        """Write every buffered line to the files now (idempotent; nothing when closed)."""
        if self._streams is not None:
            self._streams.flush()

    def timing(self, durations_s: Sequence[float], lateness_s: Sequence[float]) -> None:
        """Write the tick durations not written yet, in whole chunks (``final``: all of them).

        Args:
            durations_s: wall duration of every tick of the run so far, by tick [s].
            lateness_s: how late every tick started [s].
        """
        self._write_timing(durations_s, lateness_s, final=False)

    def _write_timing(
        self, durations_s: Sequence[float], lateness_s: Sequence[float], final: bool
    ) -> None:
        streams = self._streams
        if streams is None:
            return
        while len(durations_s) - self._timed >= (1 if final else TIMING_CHUNK):
            first = self._timed
            end = min(first + TIMING_CHUNK, len(durations_s))
            line = {
                "tick": first,
                "duration_ms": [round(d * 1e3, 4) for d in durations_s[first:end]],
                "lateness_ms": [round(d * 1e3, 4) for d in lateness_s[first:end]],
            }
            streams.timing.write(dumps(line) + "\n")
            self._timed = end

    def finish_timing(self, durations_s: Sequence[float], lateness_s: Sequence[float]) -> None:
        """Write every tick duration not written yet (at the end of the run)."""
        self._write_timing(durations_s, lateness_s, final=True)

    def finish(self, summary: dict[str, Any]) -> None:
        """Close the line files and write summary.json (atomically: it is complete or absent).

        Raises:
            ExecutiveError: summary.json cannot be written.
        """
        for mirror in self.mirrors:
            mirror.finish(summary)
        self.close()
        path = self.run_dir / "summary.json"
        tmp = path.with_suffix(".json.tmp")
        self._written.append("summary.json")
        try:
            tmp.write_text(dumps(summary, indent=1) + "\n", encoding="utf-8")
            tmp.replace(path)
        except OSError as e:
            raise ExecutiveError(f"cannot write '{path}': {e.strerror}") from e

    def close(self) -> None:
        """Close the line files (idempotent); summary.json is only written by ``finish``."""
        if self._streams is not None:
            self._streams.close()
            self._streams = None
        for mirror in self.mirrors:
            mirror.close()


def delivered_record(tick: int, t_s: float, item: Event | Command) -> dict[str, Any]:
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
