"""The command path over zenoh: an acknowledged command is served inline under the world's lock,
its acknowledgement reflects it, and the executive decodes statuses field by field.

One zenoh session without endpoints carries both sides (a put and a query reach the same
session's subscribers and queryables), so no port is opened.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator

import pytest

from ambidex.errors import SessionError
from ambidex.session import Freeze, Resume, ServoStatus, SessionState
from drivers.scenes import build_world
from drivers.zenoh.link import open_link
from drivers.zenoh.remote_world import RemoteWorld
from drivers.zenoh.wire import (
    WIRE_VERSION,
    WireError,
    encode_plain_message,
    plain_record,
    record_from_plain,
)
from drivers.zenoh.world_server import WorldServer


@pytest.fixture(scope="module")
def served() -> Iterator[tuple[WorldServer, RemoteWorld]]:
    """A lock-step dual_panda world and the executive's view of it, on one session."""
    world = build_world("dual_panda", 1, {})
    with (
        open_link("world") as session,
        WorldServer(world, "cmdpath", session, scene="dual_panda") as server,
    ):
        remote = RemoteWorld(session, "cmdpath", timeout_s=10.0)
        try:
            remote.keepalive()
            remote.advance(0.01)
            yield server, remote
        finally:
            remote.close()


def test_every_command_is_acknowledged_with_the_status_that_reflects_it(
    served: tuple[WorldServer, RemoteWorld],
) -> None:
    server, world = served
    handle = world.robot.arms["left"].hold()
    world.keepalive()
    world.advance(0.01)
    acknowledged, requests = server.acknowledged, server.requests
    for k in range(6):  # no step between: the world's status changes by the command alone
        frozen = k % 2 == 0
        handle.send(Freeze() if frozen else Resume())
        want = SessionState.FROZEN if frozen else SessionState.RUNNING
        assert handle.status().state is want
    assert server.acknowledged == acknowledged + 6
    assert server.requests == requests + 6
    sessions = [k for k in server._ack_pubs if "/_step/" not in k]  # the steps' aside
    assert len(sessions) == 1  # one publisher per session, declared on its first ack
    handle.close()


def test_a_command_to_a_closed_session_is_refused_as_in_process(
    served: tuple[WorldServer, RemoteWorld],
) -> None:
    server, world = served
    handle = world.robot.arms["right"].hold()
    handle.send(Freeze())
    handle.close()
    refusals = len(server.refusals)
    with pytest.raises(SessionError, match="session is closed; open a new session"):
        handle.send(Resume())
    assert len(server.refusals) == refusals + 1  # logged by the world too


def test_a_status_decodes_the_fields_it_carries_and_refuses_an_unknown_state() -> None:
    st = ServoStatus("left/hold#1", "hold", "left", stamp_s=0.019, state=SessionState.FROZEN)
    data = plain_record(st)
    back = record_from_plain(data)
    assert back == ServoStatus(
        "left/hold#1", "hold", "left", stamp_s=0.019, state=SessionState.FROZEN
    )
    assert back.state is SessionState.FROZEN and math.isnan(back.joint_error_rad)
    assert record_from_plain({**data, "v": 4}) == back  # a key that names no field: skipped
    with pytest.raises(WireError, match="'asleep' is not a valid SessionState"):
        record_from_plain({**data, "state": "asleep"})


def test_messages_are_written_as_the_standard_compact_json_encoder_writes_them() -> None:
    message = {
        "floats": [0.1 + 0.2, 1e-300, -0.0, math.nan, math.inf, -math.inf],
        "text": 'r\u00e9sum\u00e9 "quoted"\n', "nested": {"empty": [], "none": None, "ok": True},
        "status": plain_record(ServoStatus("left/hold#1", "hold", "left", stamp_s=0.019)),
    }  # fmt: skip
    standard = json.dumps({"v": WIRE_VERSION, **message}, separators=(",", ":"))
    assert encode_plain_message(message) == standard.encode()
    with pytest.raises(TypeError, match="not JSON serializable"):
        encode_plain_message({"x": object()})
