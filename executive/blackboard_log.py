"""Blackboard changes per tick, with the node that wrote each: what ``blackboard.jsonl`` holds.

Leaves write the blackboard through py_trees clients; py_trees' activity stream
(``Blackboard.enable_activity_stream``) logs every client access with the client's id, so the
writer of each change is known without touching the leaves. The log is enabled only while a run
records (it costs one small object per blackboard access) and drained after every tick: reads
are dropped, writes and unsets are kept (the last one per key and tick) when they change the
key's recorded value or its writer (a leaf that writes the same value every tick gives one
line). Items the event bus
writes itself (``/events/...``, ``/commands/...``, no client) are taken from the delivery, with
the writer ``"executive"``.

Values are written as strict JSON, summarised when large: a numeric array of more than
``MAX_NUMBERS`` numbers becomes ``{"shape": [...], "head": [first numbers]}``; an object JSON
cannot hold becomes its (shortened) ``repr``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import py_trees
from py_trees.blackboard import ActivityType, Blackboard

from ambidex.events import Command, Event
from executive.bus import COMMANDS_PREFIX, EVENTS_COUNT_PREFIX, EVENTS_LAST_PREFIX, Delivery

EXECUTIVE_WRITER = "executive"
"""Writer of the keys the event bus sets (no node wrote them)."""

MAX_NUMBERS = 64
"""Arrays with more numbers than this are recorded as shape and head."""

HEAD_NUMBERS = 8
"""How many numbers of a large array are kept (``head``)."""

MAX_REPR = 200
"""Longest ``repr`` kept for a value JSON cannot hold [characters]."""

STREAM_SIZE = 1_000_000
"""Activity-stream capacity; it is drained every tick, so this is never reached in practice
(py_trees drops the newest item when it is)."""

_KEPT = frozenset(
    {ActivityType.WRITE.value, ActivityType.INITIALISED.value, ActivityType.UNSET.value}
)


@dataclass(frozen=True)
class BlackboardWrite:
    """One blackboard change of a tick.

    Attributes:
        key: the absolute key (``/box/pose``).
        value: the new value, summarised as strict JSON (None when the key was unset).
        writer: the writing node's uid, or ``"executive"``.
        unset: the key was removed.
    """

    key: str
    value: Any
    writer: str
    unset: bool = False


class BlackboardLog:
    """Collects each tick's blackboard writes with their writers.

    Args:
        nodes: the run's py_trees nodes, by id.
        uids: the uid of every node, by id (``NodeRow.uid``).
    """

    def __init__(self, nodes: Sequence[py_trees.behaviour.Behaviour], uids: Sequence[str]) -> None:
        self._nodes = nodes
        self._uids = uids
        self._writers: dict[Any, str] = {}
        self._last: dict[str, tuple[Any, str, bool]] = {}
        self._raw: dict[str, tuple[Any, Any]] = {}

    def enable(self) -> None:
        """Start logging client accesses (py_trees' activity stream)."""
        Blackboard.activity_stream = None
        Blackboard.enable_activity_stream(maximum_size=STREAM_SIZE)

    @staticmethod
    def disable() -> None:
        """Stop logging."""
        Blackboard.disable_activity_stream()

    def drain(self, delivery: Delivery = ()) -> list[BlackboardWrite]:
        """The changes since the last call: the event bus's for ``delivery`` first, then the
        leaves' (last one per key, in order of first write), each only when it changed the
        key's value or writer."""
        written = delivery_writes(delivery) if delivery else []
        stream = Blackboard.activity_stream
        if stream is not None and stream.data:
            written += self._stream_writes(stream)
        if not written:
            return written
        last = self._last
        changed = []
        for w in written:
            record = (w.value, w.writer, w.unset)
            if last.get(w.key) != record:
                last[w.key] = record
                changed.append(w)
        return changed

    def _stream_writes(self, stream: Any) -> list[BlackboardWrite]:
        items, stream.data = stream.data, []
        latest: dict[str, BlackboardWrite] = {}
        raw = self._raw
        for item in items:
            if item.activity_type not in _KEPT:
                continue
            unset = item.activity_type == ActivityType.UNSET.value
            seen = raw.get(item.key)
            again = seen is not None and seen[0] is item.current_value
            if again and not unset and seen[1] == item.client_id:  # type: ignore[index]
                continue  # the same object written again by the same client: no change
            raw[item.key] = (item.current_value, item.client_id)
            latest[item.key] = BlackboardWrite(
                item.key,
                None if unset else summarise(item.current_value),
                self._writer(item.client_id),
                unset,
            )
        return list(latest.values())

    def _writer(self, client_id: Any) -> str:
        """The uid of the node owning a client (the map is rebuilt when a client is new)."""
        writer = self._writers.get(client_id)
        if writer is None:
            for node, uid in zip(self._nodes, self._uids, strict=False):
                for client in node.blackboards:
                    self._writers[client.id()] = uid or node.name
            writer = self._writers.setdefault(client_id, EXECUTIVE_WRITER)
        return writer


def delivery_writes(delivery: Delivery) -> list[BlackboardWrite]:
    """The keys the event bus set for ``delivery`` (``executive.bus``), as changes."""
    latest: dict[str, BlackboardWrite] = {}
    storage = Blackboard.storage
    for item in delivery:
        keys: tuple[str, ...]
        if isinstance(item, Event):
            keys = (EVENTS_LAST_PREFIX + item.name, EVENTS_COUNT_PREFIX + item.name)
        elif isinstance(item, Command):
            keys = (COMMANDS_PREFIX + item.name,)
        else:
            continue
        for key in keys:
            if key in storage:
                latest[key] = BlackboardWrite(key, summarise(storage[key]), EXECUTIVE_WRITER)
    return list(latest.values())


def summarise(value: Any) -> Any:
    """``value`` as strict JSON data, large numeric arrays as shape and head (module docstring)."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.generic):
        return summarise(value.item())
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
        if kind in "biuf" and value.size > MAX_NUMBERS:
            head = value.ravel()[:HEAD_NUMBERS]
            return {"shape": list(value.shape), "head": [summarise(x) for x in head.tolist()]}
        if kind in "biu" or (kind == "f" and bool(np.isfinite(value).all())):
            return value.tolist()  # plain numbers already: what the walk below returns
        return summarise(value.tolist())
    if isinstance(value, list | tuple):
        if len(value) > MAX_NUMBERS and all(isinstance(x, int | float) for x in value):
            return {"shape": [len(value)], "head": [summarise(x) for x in value[:HEAD_NUMBERS]]}
        return [summarise(x) for x in value]
    if isinstance(value, dict):
        return {str(k): summarise(v) for k, v in value.items()}
    if isinstance(value, enum.Enum):
        return summarise(value.value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return summarise(dataclasses.asdict(value))
    dump = getattr(value, "model_dump", None)
    if callable(dump):  # a pydantic model
        return summarise(dump(mode="json"))
    text = repr(value)
    return text if len(text) <= MAX_REPR else text[: MAX_REPR - 3] + "..."
