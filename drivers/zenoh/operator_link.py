"""Operator events and commands over zenoh: a publisher (an ``EventSink``) and a subscriber source.

An operator process (``ambidex operator timeline|skeleton|emg|keyboard ... --publish NAME``)
polls its sources at times ``t = k / rate`` of its own clock into an ``OperatorPublisher``, which
puts every event and command on ``ambidex/operator/<NAME>/events``, then a watermark (nothing
with a time up to ``t`` is still coming), and at the end an end mark; it holds the token
``ambidex/operator/<NAME>/alive`` meanwhile. The executive (``ambidex run ... --events
zenoh:NAME``) polls a ``RemoteOperatorSource``, an ``EventSource`` that publishes what arrived
into the run's bus before each tick. The operator's clock starts at 0 when the run's first tick
declares ``ambidex/executive/<exec>/listens/<NAME>`` (``--wait-executive``): operator time is
run time.

Wire format (version ``WIRE_VERSION``), one JSON object per message::

    {"v": 2, "seq": 0, "t_s": 1.0, "kind": "event", "name": "start", "source": "timeline",
     "stamp_s": 1.0, "payload": {...}}
    {"v": 2, "seq": 1, "t_s": 1.04, "kind": "command", "name": "box_pose",
     "source": "skeleton", "stamp_s": 1.033, "value": {"$array": [[...], ...], "dtype": "float64"}}
    {"v": 2, "seq": 2, "t_s": 1.04, "kind": "watermark"}
    {"v": 2, "seq": 3, "t_s": 1.05, "kind": "end"}

``seq`` counts every message of a publisher from 0 by one; ``t_s`` is the operator time of the
poll that produced the message [s]; ``stamp_s`` is the item's own stamp (a timeline entry's
``at``, a decoded gesture's frame time) on the same clock. Arrays (a box pose is a 4x4
homogeneous matrix in the world frame [m]) travel tagged as ``{"$array": nested list, "dtype"}``
and come back as read-only numpy arrays; numpy scalars become plain numbers.

On the executive's side messages are taken in ``seq`` order (a duplicate or an older one is
dropped and counted ``out_of_order``; a gap counts the missing messages as ``lost``), then:

- **Lock-step** (simulated time): the poll at run time ``t`` waits until the watermark reaches
  ``t`` (at most ``start_timeout_s`` for the first, ``stall_timeout_s`` for each later one) and
  delivers exactly the items with ``t_s <= t``, with their own stamps. An in-process source
  polled at the same times delivers the same items at the same ticks, so a seed reproduces the
  run bit for bit (``ticks.jsonl``). A wait that runs out is counted (``stalls``) and logged, and
  from then on items are delivered as they arrive (an item delivered after its tick is
  ``late``); the operator's end mark ends the wait at once, its loss after ``LOSS_GRACE_S`` (the
  token's withdrawal can overtake the last messages).
- **Real time** (``--realtime``): everything received is delivered on the next tick in arrival
  (seq) order; stamps are mapped onto the run's clock by ``StreamClock`` (sender spacing and
  order kept, never later than the tick that delivers them), and an item whose mapped stamp
  lies more than one tick period before the tick that delivers it counts as ``late``.

When the operator's liveliness token goes without an end mark (the process crashed or froze for
a lease), a poll ``LOSS_GRACE_S`` or more after it publishes an ``operator_lost`` event (source
``zenoh:<NAME>``), so a tree can wait for it; an operator that ended normally is not lost.
``summary()`` is the source's entry in summary.json.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Self

import numpy as np
import zenoh

from ambidex.errors import DriverError
from ambidex.events import Command, Event, EventSink
from drivers.operator.inbox import Inbox
from drivers.operator.stream_clock import StreamClock
from drivers.zenoh import keys
from drivers.zenoh.liveliness import (
    LivelinessToken,
    LivelinessWatcher,
    apply_lease,
    has_subscribers,
)
from drivers.zenoh.security import config_for

log = logging.getLogger("ambidex.zenoh.operator")

OPERATOR_LOST_EVENT = "operator_lost"
"""The event a ``RemoteOperatorSource`` publishes when its operator's liveliness token goes."""

WIRE_VERSION = 2
"""Version of the operator message format; a receiver refuses any other (version 1 had no
``t_s``, watermarks or end marks)."""

TIME_TOLERANCE_S = 1e-9
"""Slack when comparing operator times with tick times [s] (both are ``k * period``)."""

START_TIMEOUT_S = 30.0
"""How long a lock-step run's first tick waits for the operator's first watermark [s] (the
operator process may still be starting: Python, zenoh, decoding a recording)."""

STALL_TIMEOUT_S = 5.0
"""How long a later lock-step tick waits for the watermark to reach it [s] before the source
delivers by arrival for the rest of the run (logged, counted as ``stalls``)."""

LOSS_GRACE_S = 0.5
"""How long a lock-step poll still waits for the stream once the operator's token went [s]: the
withdrawal can arrive before the last messages the operator put (its end mark among them)."""

INBOX_ITEMS = 1_000_000
"""Capacity of the receive queue: an operator publishing faster than real time into a lock-step
run can be seconds of messages ahead of a slow tick."""

Kind = Literal["event", "command", "watermark", "end"]

_ARRAY_TAG = "$array"


def _to_wire(value: Any) -> Any:
    """``value`` with numpy arrays tagged and numpy scalars as plain numbers (JSON-ready)."""
    if isinstance(value, np.ndarray):
        return {_ARRAY_TAG: value.tolist(), "dtype": str(value.dtype)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _to_wire(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_to_wire(v) for v in value]
    return value


def _from_wire(value: Any) -> Any:
    """Inverse of ``_to_wire``: tagged arrays back to read-only numpy arrays."""
    if isinstance(value, dict):
        if _ARRAY_TAG in value:
            array = np.asarray(value[_ARRAY_TAG], dtype=np.dtype(str(value.get("dtype"))))
            array.setflags(write=False)
            return array
        return {k: _from_wire(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_wire(v) for v in value]
    return value


def encode(seq: int, item: Event | Command, t_s: float | None = None) -> bytes:
    """One wire message for ``item`` with sequence number ``seq``, produced at operator time
    ``t_s`` [s] (default: the item's stamp)."""
    message: dict[str, Any] = {
        "v": WIRE_VERSION,
        "seq": seq,
        "t_s": float(item.stamp_s if t_s is None else t_s),
        "kind": "event" if isinstance(item, Event) else "command",
        "name": item.name,
        "source": item.source,
        "stamp_s": float(item.stamp_s),
    }
    if isinstance(item, Event):
        message["payload"] = _to_wire(item.payload)
    else:
        message["value"] = _to_wire(item.value)
    try:
        return json.dumps(message, allow_nan=False).encode()
    except (TypeError, ValueError) as e:
        raise DriverError(
            f"operator {message['kind']} '{item.name}' from '{item.source}' cannot be sent: {e} "
            "(payloads and values must be JSON data or numpy arrays, with finite numbers)"
        ) from e


def encode_mark(seq: int, kind: Literal["watermark", "end"], t_s: float) -> bytes:
    """A watermark (everything up to operator time ``t_s`` [s] was sent) or the end mark."""
    if not math.isfinite(t_s):
        raise DriverError(f"operator {kind} at t = {t_s!r} s: the time must be finite")
    return json.dumps({"v": WIRE_VERSION, "seq": seq, "t_s": float(t_s), "kind": kind}).encode()


@dataclass(frozen=True)
class OperatorMessage:
    """One received message.

    Attributes:
        seq: the sender's sequence number.
        t_s: operator time of the poll that produced it [s] (= run time in lock-step).
        kind: "event", "command", "watermark" or "end".
        item: the event or command (stamped with its own stamp [s]); None for marks.
    """

    seq: int
    t_s: float
    kind: Kind
    item: Event | Command | None = None


def decode(data: bytes) -> OperatorMessage:
    """The message in ``data``.

    Raises:
        DriverError: not JSON, another version, or a field missing or of the wrong type.
    """
    try:
        message = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DriverError(f"operator message is not JSON: {e}") from e
    if not isinstance(message, dict):
        raise DriverError("operator message is not a JSON object")
    if message.get("v") != WIRE_VERSION:
        raise DriverError(
            f"operator message version {message.get('v')!r}; this executive reads version "
            f"{WIRE_VERSION} (run the same ambidex on both sides)"
        )
    try:
        seq, kind, t_s = message["seq"], message["kind"], float(message["t_s"])
    except (KeyError, TypeError, ValueError) as e:
        raise DriverError(f"operator message lacks or mangles field {e}") from e
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0 or not math.isfinite(t_s):
        raise DriverError(f"operator message has a bad seq {seq!r} or time t_s {t_s!r}")
    if kind in ("watermark", "end"):
        return OperatorMessage(seq, t_s, kind)
    try:
        name, source, stamp_s = message["name"], message["source"], float(message["stamp_s"])
    except (KeyError, TypeError, ValueError) as e:
        raise DriverError(f"operator message lacks or mangles field {e}") from e
    if not isinstance(name, str) or not name:
        raise DriverError(f"operator message has a bad name {name!r}")
    if kind == "event":
        payload = _from_wire(message.get("payload", {}))
        if not isinstance(payload, dict):
            raise DriverError(f"operator event '{name}' has a payload that is not an object")
        return OperatorMessage(seq, t_s, "event", Event(name, str(source), stamp_s, payload))
    if kind == "command":
        value = _from_wire(message.get("value"))
        return OperatorMessage(seq, t_s, "command", Command(name, str(source), stamp_s, value))
    raise DriverError(
        f"operator message kind {kind!r}; expected 'event', 'command', 'watermark' or 'end'"
    )


class OperatorPublisher:
    """Puts events, commands and watermarks on ``ambidex/operator/<name>/events``; an
    ``EventSink``.

    A context manager: it holds the operator's liveliness token while open and sends the end
    mark on a normal exit (not when an exception leaves the block, so the run sees a loss).
    Items keep the stamps their sources gave them; ``at(t)`` sets the operator time the next
    items are produced at, ``watermark(t)`` says that everything up to ``t`` was sent.

    Args:
        session: an open zenoh session (``open_client("operator", ...)``, or a listening one).
        name: the operator's name (one key chunk).
    """

    def __init__(self, session: zenoh.Session, name: str) -> None:
        self.name = name
        self.key = keys.operator_events(name)
        self.sent = 0
        """Messages sent so far (items and marks): the next message's ``seq``."""
        self.items = 0
        """Events and commands sent so far."""
        self.t_s = 0.0
        """Operator time of the current poll [s]."""
        try:  # block, not drop, when a queue is full: an unpaced operator floods the link, and
            # a message dropped on the way is a lost event (measured: 2139 of 3003 under load)
            self._publisher = session.declare_publisher(
                self.key,
                congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE,
            )
        except zenoh.ZError as e:
            raise DriverError(f"cannot publish on '{self.key}': {e}") from e
        self._token = LivelinessToken(session, keys.operator_alive(name))

    def wait_subscribed(self, timeout_s: float) -> bool:
        """Block until a subscriber of the events is known here (True) or ``timeout_s`` [s]
        passed (False): what is put before the subscription reached this process is lost."""
        matched = threading.Event()

        def on_status(status: zenoh.MatchingStatus) -> None:
            if status.matching:
                matched.set()

        listener = self._publisher.declare_matching_listener(on_status)
        try:
            return has_subscribers(self._publisher) or matched.wait(timeout_s)
        finally:
            listener.undeclare()

    def _send(self, data: bytes) -> None:
        try:
            self._publisher.put(data)
        except zenoh.ZError as e:
            raise DriverError(f"cannot put on '{self.key}': {e}") from e
        self.sent += 1

    def at(self, t_s: float) -> None:
        """Items published from now on are produced at operator time ``t_s`` [s]."""
        self.t_s = t_s

    def publish_event(self, event: Event) -> None:
        """Send an event now."""
        self._send(encode(self.sent, event, self.t_s))
        self.items += 1

    def publish_command(self, command: Command) -> None:
        """Send a command's new value now."""
        self._send(encode(self.sent, command, self.t_s))
        self.items += 1

    def watermark(self, t_s: float) -> None:
        """Say that everything produced up to operator time ``t_s`` [s] was sent."""
        self._send(encode_mark(self.sent, "watermark", t_s))

    def end(self) -> None:
        """Say that nothing more will come (the run does not count the operator as lost)."""
        self._send(encode_mark(self.sent, "end", self.t_s))

    def close(self) -> None:
        """Withdraw the token and the publisher."""
        self._token.close()
        self._publisher.undeclare()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            if exc_type is None:
                self.end()
        finally:
            self.close()


class RemoteOperatorSource:
    """An ``EventSource`` of an operator process, received over zenoh (context manager).

    The subscriber callback (a zenoh thread) only decodes and queues; ``poll`` on the tick
    thread waits (lock-step), orders, counts and publishes (see the module docstring).

    Args:
        session: an open zenoh session; the source does not close it.
        name: the operator's name (``--events zenoh:NAME``).
        period_s: the run's tick period [s], the bound beyond which an item is ``late``.
        lockstep: deliver by operator time, waiting for the watermark (a simulated-time run);
            False: deliver by arrival (a ``--realtime`` run).
        start_timeout_s: lock-step: how long the first tick waits for the first watermark [s].
        stall_timeout_s: lock-step: how long a later tick waits for the watermark [s].
        loss_grace_s: how long after the operator's token went its last messages may still
            arrive [s] (``LOSS_GRACE_S``).
    """

    def __init__(
        self,
        session: zenoh.Session,
        name: str,
        period_s: float,
        lockstep: bool = False,
        start_timeout_s: float = START_TIMEOUT_S,
        stall_timeout_s: float = STALL_TIMEOUT_S,
        loss_grace_s: float = LOSS_GRACE_S,
    ) -> None:
        if not period_s > 0:
            raise DriverError(f"tick period must be > 0 s, got {period_s!r}")
        if not (start_timeout_s > 0 and stall_timeout_s > 0):
            raise DriverError(
                f"watermark timeouts must be > 0 s, got {start_timeout_s!r}, {stall_timeout_s!r}"
            )
        self.name = f"zenoh:{name}"
        self.operator = name
        self.period_s = period_s
        self.lockstep = lockstep
        self.start_timeout_s = start_timeout_s
        self.stall_timeout_s = stall_timeout_s
        self.loss_grace_s = loss_grace_s
        self.clock = StreamClock()
        self.inbox: Inbox[OperatorMessage] = Inbox(INBOX_ITEMS)
        self._arrived = threading.Condition()
        self.arrived = 0
        """Messages received so far, accepted or rejected (the subscriber's count)."""
        self._ingested = 0
        self.next_seq = 0
        self.watermark_s = -math.inf
        """Operator time up to which everything was received [s] (inf after the end mark)."""
        self.ended = False
        """Whether the operator's end mark arrived (it finished; it is not lost)."""
        self.waiting = lockstep
        """Whether polls still wait for the watermark (False after a stall in lock-step)."""
        self._pending: deque[OperatorMessage] = deque()
        self._polls = 0
        self.delivered = 0
        self.lost = 0
        self.late = 0
        self.out_of_order = 0
        self.stalls = 0
        self.max_lateness_s = 0.0
        self.waited_s = 0.0
        """Wall time the polls spent waiting for watermarks [s]."""
        key = keys.operator_events(name)
        try:
            self._subscriber = session.declare_subscriber(key, self._on_sample)
        except zenoh.ZError as e:
            raise DriverError(f"cannot subscribe to '{key}': {e}") from e
        self._session = session
        self.liveness = LivelinessWatcher(
            session, keys.operator_alive(name), what=f"operator '{name}'"
        )
        self.announce: str | None = None
        """Token to declare on the first poll (``connect_operator``: the run's
        ``ambidex/executive/<exec>/listens/<operator>``), or None."""
        self._reported_loss: float | None = None
        self.losses = 0
        """How often the operator's token went during the run (``operator_lost`` events)."""
        self.owned: contextlib.ExitStack | None = None
        """What the source opened for itself (``connect_operator``), closed with it."""

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            self.inbox.put(decode(sample.payload.to_bytes()))
        except DriverError as e:
            self.inbox.reject(f"{sample.key_expr}: {e}")
        with self._arrived:
            self.arrived += 1
            self._arrived.notify_all()

    def wait_for_messages(self, count: int, timeout_s: float) -> bool:
        """Block until ``count`` messages arrived in all (True) or ``timeout_s`` [s] passed."""
        with self._arrived:
            return self._arrived.wait_for(lambda: self.arrived >= count, timeout=timeout_s)

    def _ingest(self) -> None:
        """Move what arrived into the pending items, in ``seq`` order, counting gaps."""
        with self._arrived:
            self._ingested = self.arrived
        for message in sorted(self.inbox.drain(), key=lambda m: m.seq):
            if message.seq < self.next_seq:
                self.out_of_order += 1
                continue
            if message.seq > self.next_seq and self.lockstep and not self.lost:
                log.warning(
                    "operator '%s': messages %d..%d were lost on the way; this lock-step run is "
                    "not reproducible (a paced operator floods the link less than --unpaced)",
                    self.operator, self.next_seq, message.seq - 1,
                )  # fmt: skip
            self.lost += message.seq - self.next_seq
            self.next_seq = message.seq + 1
            if message.kind == "end":
                self.ended = True
                self.watermark_s = math.inf
            elif message.kind == "watermark":
                self.watermark_s = max(self.watermark_s, message.t_s)
            else:
                self._pending.append(message)

    def _wait_for_watermark(self, now_s: float) -> None:
        """Lock-step: block until everything up to ``now_s`` arrived, the operator ended or
        was lost, or the (bounded) wait ran out; a wait that runs out stops further waits."""
        first = self._polls == 1
        timeout_s = self.start_timeout_s if first else self.stall_timeout_s
        start = time.monotonic()
        deadline = start + timeout_s
        while self.watermark_s < now_s - TIME_TOLERANCE_S:
            lost_since = self.liveness.lost_since()
            if lost_since is not None:
                # a token's withdrawal may overtake the last puts (declarations and data travel
                # apart): wait up to LOSS_GRACE_S for them, then deliver by arrival for good
                deadline = min(deadline, lost_since + self.loss_grace_s)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.waiting = False
                if lost_since is not None:
                    break
                self.stalls += 1
                what = "its first watermark" if first else f"the watermark to reach t = {now_s:g} s"
                log.warning(
                    "operator '%s': waited %.3g s for %s (received up to %s s); delivering its "
                    "events as they arrive from now on, so this run is not reproducible "
                    "(start the operator with --wait-executive, at the run's --rate)",
                    self.operator, timeout_s, what, f"{self.watermark_s:g}",
                )  # fmt: skip
                break
            with self._arrived:  # wake on the next message, or re-check the liveness
                self._arrived.wait_for(
                    lambda: self.arrived != self._ingested, timeout=min(remaining, 0.1)
                )
            self._ingest()
        self.waited_s += time.monotonic() - start

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Publish what is due at ``now_s`` [s] (see the module docstring); then, once per loss,
        ``operator_lost`` when the operator's token went without an end mark."""
        self._polls += 1
        if self.announce is not None and self.owned is not None:
            key, self.announce = self.announce, None
            self.owned.enter_context(LivelinessToken(self._session, key))
        self._ingest()
        if self.waiting:
            self._wait_for_watermark(now_s)
        lost_since = self.liveness.lost_since()
        self._ingest()
        if lost_since is not None and not self.ended and lost_since != self._reported_loss:
            lost_since = self._await_end(lost_since)
        if self.lockstep:
            self._deliver_due(now_s, sink)
        else:
            self._deliver_arrived(now_s, sink)
        if lost_since is not None and lost_since != self._reported_loss and not self.ended:
            self._reported_loss = lost_since
            reason = self.liveness.lost_reason() or f"operator '{self.operator}' is gone"
            sink.publish_event(
                Event(
                    OPERATOR_LOST_EVENT,
                    self.name,
                    now_s,
                    {"operator": self.operator, "reason": reason},
                )
            )
            self.losses += 1

    def _await_end(self, lost_since: float) -> float | None:
        """The operator's token went at ``lost_since`` (monotonic [s]) with no end mark in yet.

        The withdrawal can overtake the operator's last messages, the end mark among them. In
        lock-step wait for them up to ``loss_grace_s`` after the loss; in real time do not
        block. Returns ``lost_since`` when the loss is to be reported now, else None (the end
        mark came, or in real time the grace has not passed: a later poll decides).
        """
        grace_end = lost_since + self.loss_grace_s
        if not self.lockstep:
            return lost_since if time.monotonic() >= grace_end else None
        while not self.ended and (remaining := grace_end - time.monotonic()) > 0:
            with self._arrived:
                self._arrived.wait_for(
                    lambda: self.arrived != self._ingested, timeout=min(remaining, 0.1)
                )
            self._ingest()
        return None if self.ended else lost_since

    def _deliver_due(self, now_s: float, sink: EventSink) -> None:
        """Lock-step: the pending items produced up to ``now_s``, with their own stamps."""
        pending = self._pending
        while pending and pending[0].t_s <= now_s + TIME_TOLERANCE_S:
            message = pending.popleft()
            lateness_s = now_s - message.t_s
            self.max_lateness_s = max(self.max_lateness_s, lateness_s)
            if lateness_s > self.period_s + TIME_TOLERANCE_S:
                self.late += 1
            self._publish(message, message.item.stamp_s if message.item else now_s, sink)

    def _deliver_arrived(self, now_s: float, sink: EventSink) -> None:
        """Real time: every pending item, stamps mapped onto the run's clock."""
        fresh = list(self._pending)
        self._pending.clear()
        stamps = self.clock.map(now_s, [m.item.stamp_s for m in fresh if m.item is not None])
        for message, stamp_s in zip(fresh, stamps, strict=True):
            lateness_s = now_s - stamp_s
            self.max_lateness_s = max(self.max_lateness_s, lateness_s)
            if lateness_s > self.period_s + TIME_TOLERANCE_S:
                self.late += 1
            self._publish(message, stamp_s, sink)

    def _publish(self, message: OperatorMessage, stamp_s: float, sink: EventSink) -> None:
        item = message.item
        if isinstance(item, Event):
            sink.publish_event(Event(item.name, item.source, stamp_s, item.payload))
        elif isinstance(item, Command):
            sink.publish_command(Command(item.name, item.source, stamp_s, item.value))
        self.delivered += 1

    def summary(self) -> dict[str, Any]:
        """Counts for summary.json: delivered, lost, late, out of order, rejected, stalls."""
        return {
            "operator": self.operator,
            "clock": "lockstep" if self.lockstep else "arrival",
            "delivered": self.delivered,
            "pending": len(self._pending),
            "lost": self.lost,
            "late": self.late,
            "out_of_order": self.out_of_order,
            "rejected": len(self.inbox.errors),
            "dropped": self.inbox.dropped,
            "stalls": self.stalls,
            "waited_s": round(self.waited_s, 6),
            "max_lateness_ms": round(self.max_lateness_s * 1000.0, 3),
            "clock_offset_s": self.clock.offset_s,
            "operator_alive": self.liveness.alive(),
            "operator_ended": self.ended,
            "operator_lost": self.losses,
        }

    def close(self) -> None:
        """Stop receiving (and close the session ``connect_operator`` opened)."""
        self.liveness.close()
        self._subscriber.undeclare()
        if self.owned is not None:
            owned, self.owned = self.owned, None
            owned.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


OPERATOR_LEASE_S = 2.0
"""Lease of the operator links (operator and the run's events session) [s]: longer than a world's
(``LEASE_S``, 0.5 s), because a link that lapses loses the messages in flight, and an operator's
loss needs no sub-second detection."""

CONNECT_TIMEOUT_S = 60.0
"""How long a client session keeps trying to reach its endpoint before ``open`` fails [s] (the
world or a listening operator may start a little later than the process connecting to it)."""


@contextlib.contextmanager
def open_client(
    role: str,
    connect: Sequence[str],
    security_dir: Path | None = None,
    identity: str | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> Iterator[zenoh.Session]:
    """A zenoh client session to ``connect`` that retries until ``connect_timeout_s`` [s].

    A client, not a peer: the world (router or peer) routes for the clients linked to it, so an
    operator and an executive that both connect to the world hear each other; two peers linked
    only through a third do not with scouting off (measured on zenoh 1.10). Its lease is
    ``OPERATOR_LEASE_S``.

    Raises:
        DriverError: no endpoint answered within ``connect_timeout_s``.
    """
    config = config_for(
        role, security_dir, listen=[], connect=list(connect), mode="client", identity=identity
    )
    config.insert_json5("connect/timeout_ms", json.dumps(round(connect_timeout_s * 1000)))
    apply_lease(config, OPERATOR_LEASE_S)
    try:
        session = zenoh.open(config)
    except zenoh.ZError as e:
        raise DriverError(
            f"the {role} could not reach {list(connect)} within {connect_timeout_s:g} s: {e}"
        ) from e
    try:
        yield session
    finally:
        session.close()


def connect_operator(
    name: str,
    period_s: float,
    connect: Sequence[str],
    security_dir: Path | None = None,
    executive_name: str | None = None,
    lockstep: bool = False,
) -> RemoteOperatorSource:
    """A ``RemoteOperatorSource`` on its own session (``--events zenoh:NAME``); close it after.

    On its first poll (the run's first tick) the session declares the token
    ``ambidex/executive/<exec>/listens/<NAME>`` (default exec name ``exec-<pid>``): an operator
    started with ``--wait-executive`` starts its clock then, so its t = 0 is the run's first
    tick, not the executive's start before a setup of seconds.

    Args:
        lockstep: deliver by operator time with watermarks (a simulated-time run).

    Raises:
        DriverError: the session could not be opened or the subscription declared.
    """
    stack = contextlib.ExitStack()
    try:
        session = stack.enter_context(open_client("executive", connect, security_dir))
        source = RemoteOperatorSource(session, name, period_s, lockstep=lockstep)
    except BaseException:
        stack.close()
        raise
    source.owned = stack
    source.announce = keys.executive_listens(executive_name or f"exec-{os.getpid()}", name)
    return source
