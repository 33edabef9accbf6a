"""AckChannel: the executive waits for a command's acknowledgement in the subscriber channel's
``recv`` (no callback thread), and a wait still ends at its timeout or when the world is lost."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from ambidex.errors import DriverError, SessionError
from drivers.zenoh import keys
from drivers.zenoh.link import open_link
from drivers.zenoh.sequencing import AckChannel
from drivers.zenoh.wire import encode_plain_message

WORLD = "lat"
STATUS_KEY = keys.session_status(WORLD, "left", "s1")


@pytest.fixture
def session() -> Iterator[zenoh.Session]:
    with open_link("executive") as s:  # no endpoints: puts reach this session's subscribers
        yield s


@pytest.fixture
def channel(session: zenoh.Session) -> Iterator[AckChannel]:
    ch = AckChannel(session, keys.session_status_any(WORLD), keys.ack_wake(WORLD))
    yield ch
    ch.close()


def ack(session: zenoh.Session, seq: int, key: str = STATUS_KEY) -> None:
    """Put an acknowledgement of ``seq`` as the world does."""
    reply = {"ok": True, "lifecycle": "active", "statuses": {}, "ack": seq}
    session.put(key, encode_plain_message(reply))


def alive() -> str | None:
    return None


def test_an_acknowledgement_put_before_the_wait_is_returned(
    session: zenoh.Session, channel: AckChannel
) -> None:
    ack(session, 1)
    reply = channel.wait("s1", 1, 5.0, alive, "cmd")
    assert reply["ack"] == 1 and reply["ok"] is True


def test_the_wait_returns_the_acknowledgement_put_while_it_waits(
    session: zenoh.Session, channel: AckChannel
) -> None:
    timer = threading.Timer(0.05, ack, (session, 2))
    timer.start()
    try:
        assert channel.wait("s1", 2, 5.0, alive, "cmd")["ack"] == 2
    finally:
        timer.join()


def test_older_and_other_sessions_acknowledgements_do_not_end_the_wait(
    session: zenoh.Session, channel: AckChannel
) -> None:
    ack(session, 1)
    ack(session, 7, keys.session_status(WORLD, "right", "s2"))
    t0 = time.monotonic()
    with pytest.raises(DriverError, match=r"no acknowledgement within 0\.3 s"):
        channel.wait("s1", 2, 0.3, alive, "cmd")
    assert 0.25 <= time.monotonic() - t0 < 3.0
    assert channel.wait("s2", 7, 1.0, alive, "cmd")["ack"] == 7  # kept for its own waiter


def test_a_world_lost_during_the_wait_ends_it_within_the_poll(channel: AckChannel) -> None:
    lost_at = time.monotonic() + 0.1

    def lost() -> str | None:
        return "world 'lat' is gone" if time.monotonic() >= lost_at else None

    with pytest.raises(SessionError, match="world 'lat' is gone; cmd was not acknowledged"):
        channel.wait("s1", 1, 30.0, lost, "cmd")
    assert time.monotonic() - lost_at < 2.0  # POLL_S is 0.1 s; 30 s is the timeout


def test_wake_ends_the_wait_at_once_when_the_liveliness_changes(channel: AckChannel) -> None:
    gone = threading.Event()

    def lost() -> str | None:
        return "world 'lat' is gone" if gone.is_set() else None

    def lose() -> None:
        gone.set()
        channel.wake()  # as the liveliness watcher's on_change does

    timer = threading.Timer(0.05, lose)
    timer.start()
    try:
        with pytest.raises(SessionError, match="is gone"):
            channel.wait("s1", 1, 30.0, lost, "cmd")
    finally:
        timer.join()


def test_an_undecodable_acknowledgement_is_skipped(
    session: zenoh.Session, channel: AckChannel
) -> None:
    session.put(STATUS_KEY, b"not json")
    ack(session, 1)
    assert channel.wait("s1", 1, 5.0, alive, "cmd")["ack"] == 1
