"""The command path over zenoh: an acknowledged command is served inline under the world's lock,
its acknowledgement reflects it, and the executive decodes statuses field by field.

One zenoh session without endpoints carries both sides (a put and a query reach the same
session's subscribers and queryables), so no port is opened.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from ambidex.errors import SessionError
from ambidex.session import (
    Freeze,
    Lifecycle,
    MonitorReport,
    Resume,
    ServoStatus,
    SessionState,
    SetTargets,
    Trip,
)
from drivers.scenes import build_world
from drivers.zenoh.link import open_link
from drivers.zenoh.remote_world import RemoteWorld
from drivers.zenoh.wire import (
    WIRE_VERSION,
    WireError,
    decode_message,
    encode_acknowledgement,
    encode_command,
    encode_plain_message,
    plain_record,
    record_from_plain,
    record_json,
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


def _statuses_of_every_shape() -> list[Any]:
    """Records whose fields take every kind of value the wire writes: NaN and infinities,
    -0.0, numpy scalars, poses (``$f64``), short arrays (lists), None where the default is
    not None, mappings with None, trips, enums, strings that need escaping."""
    pose = np.arange(16.0).reshape(4, 4)
    trip = Trip("slip", 0.25, math.nan, 2.0, 'slip "left" r\u00e9sum\u00e9')
    # fmt: off
    return [
        ServoStatus("left/hold#1", "hold", "left"),  # NaN stamp, defaults
        ServoStatus(
            "left/dls#3", "dls", "left", stamp_s=1.5, state=SessionState.FAILED,
            lifecycle=Lifecycle.HELD, position_error_m=(0.001, -0.0),
            orientation_error_rad=(math.inf,), joint_error_rad=-math.inf,
            forces_n={"ft_left": 3.5, "gone": None}, squeeze_force_n=np.float64(4.25),
            squeeze_offset_m=0, frame_poses=(pose, pose), setpoints=(pose,),
            held_object_pose=pose, object_target=np.eye(4)[:2, :3], finished=True,
            missing_sensors=("ft_right",), detail={"rho_imp": 0.5},
            error="controller kind 'dls' raised\nValueError", trips=(trip,),
        ),
        MonitorReport("m1", 0.5, trip),
        MonitorReport("m2", math.nan, None),
        Freeze(),
        SetTargets((pose, pose), velocities_m_s=(np.zeros(3), np.ones(3))),
    ]
    # fmt: on


def test_records_are_written_as_the_walk_and_the_standard_encoder_write_them() -> None:
    for record in _statuses_of_every_shape():
        walked = encode_plain_message({"r": plain_record(record)})
        text = record_json(record)
        assert f'{{"v":{WIRE_VERSION},"r":{text}}}'.encode() == walked, type(record).__name__
        back = record_from_plain(decode_message(walked, "test")["r"])  # read-only arrays
        assert f'{{"v":{WIRE_VERSION},"r":{record_json(back)}}}'.encode() == (
            encode_plain_message({"r": plain_record(back)})
        )


def test_acknowledgements_and_commands_are_the_bytes_of_their_messages() -> None:
    status = _statuses_of_every_shape()[1]
    reply = {"ok": True, "lifecycle": "held", "statuses": {"left/dls#3": plain_record(status)}}
    assert encode_acknowledgement(7, "held", "left/dls#3", record_json(status)) == (
        encode_plain_message({**reply, "ack": 7})
    )
    targets = _statuses_of_every_shape()[-1]
    message = {"seq": 12, "op": "send", "command": plain_record(targets)}
    assert encode_command(12, targets) == encode_plain_message(message)


def test_a_message_is_decoded_as_json_loads_reads_it_and_bad_ones_are_refused() -> None:
    text = f'{{"v":{WIRE_VERSION},"x":[NaN,Infinity,-0.0,1e-300],"s":"r\\u00e9"}}'
    data = decode_message(text.encode(), "k")
    assert data["s"] == "r\u00e9" and math.isnan(data["x"][0]) and data["x"][1] == math.inf
    assert decode_message(f' {{"v":{WIRE_VERSION}}} '.encode(), "k") == {"v": WIRE_VERSION}
    for bad, why in [
        (b'{"v":5} {"v":5}', "Extra data"),
        (b"nope", "Expecting value"),
        (b'{"v":5', "Expecting"),
        (b"\xff\xfe", "not JSON"),
    ]:
        with pytest.raises(WireError, match=why):
            decode_message(bad, "k")
    with pytest.raises(WireError, match="k: wire version 4; this ambidex speaks version"):
        decode_message(b'{"v":4}', "k")


def test_a_record_without_fields_is_one_instance_and_others_are_fresh() -> None:
    assert record_from_plain({"type": "Freeze"}) is record_from_plain({"type": "Freeze"})
    assert record_from_plain({"type": "Resume", "v": 5}) == Resume()
    a, b = (record_from_plain({"type": "MonitorReport", "monitor_id": "m", "stamp_s": 1.0,
                                 "trip": None})
            for _ in range(2))  # fmt: skip
    assert a == b and a is not b
