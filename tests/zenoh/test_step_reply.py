"""The lock-step step reply written directly (session 9): the same bytes as the dict walk.

The world writes each status and report as JSON text from the record's fields
(``wire.record_json``, containers and binary poses included) and the reply around them
(``wire.encode_step_reply``); the executive decodes what the walk (``plain_record`` +
``encode_plain_message``) wrote before. The state block's layout is built once per shape, and
the palms' contact scan reads MuJoCo's contact list as one array: same forces as the loop over
contact structs.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ambidex.session import Lifecycle, MonitorReport, ServoStatus, SessionState, Trip
from drivers.interfaces import GripperState
from drivers.mujoco.gripper import ContactMonitor
from drivers.zenoh.wire import (
    _to_json,
    encode_plain_message,
    encode_step_reply,
    plain_record,
    read_state_block,
    record_json,
    state_block,
)


def _pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    T[:3, 3] = rng.normal(size=3) / 3.0
    return T


def _dls_status() -> ServoStatus:
    trip = Trip("slip", 1.25, math.nan, 0.002, "slip of 'box' unobservable")
    return ServoStatus(
        "both/dls#12", "dls", "both", stamp_s=14.998, state=SessionState.RUNNING,
        lifecycle=Lifecycle.ACTIVE, position_error_m=(1.5e-4, math.nan),
        orientation_error_rad=(2.07e-06, math.inf), forces_n={"left_ft": 10.8, "right_ft": None},
        squeeze_force_n=9.87, squeeze_offset_m=0.003, frame_poses=(_pose(1), _pose(2)),
        setpoints=(_pose(3), _pose(4)), held_object_pose=_pose(5), object_target=np.eye(3),
        missing_sensors=("wrist",), detail={"rho_imp": 0.5, "squeeze_frozen": -0.0},
        trips=(trip,),
    )  # fmt: skip


def test_a_dls_status_and_a_report_are_written_as_the_walk_writes_them() -> None:
    records = [
        _dls_status(),
        ServoStatus("left/hold#1", "hold", "left", stamp_s=0.019),  # defaults left out
        ServoStatus("x#1", "dls", "x", position_error_m=(0.1,), object_target=np.ones(4)),
        MonitorReport("both/crush#3", 2.5, None),
        MonitorReport("both/slip#2", 2.5, Trip("slip", 2.0, 0.01, 0.002, "slipped")),
    ]
    for record in records:
        assert record_json(record) == _to_json(plain_record(record))


def test_the_step_reply_is_the_dict_walks_bytes() -> None:
    status, report = _dls_status(), MonitorReport("both/crush#3", 2.5, None)
    state = state_block(
        3.0, np.arange(3.0), np.ones(3), np.zeros(3), {"ft": np.arange(6.0)}, np.arange(5.0),
        {"left": GripperState(3.0, np.zeros(0), True, 1.5)}, {"box": _pose(7)},
    )  # fmt: skip
    reply = encode_step_reply(
        812, "active", {status.session: record_json(status)},
        {report.monitor_id: record_json(report)}, 3.0, state,
    )  # fmt: skip
    walked = {
        "ok": True, "lifecycle": "active", "statuses": {status.session: plain_record(status)},
        "monitors": {report.monitor_id: plain_record(report)}, "now_s": 3.0, "state": state,
        "ack": 812,
    }  # fmt: skip
    assert reply == encode_plain_message(walked)
    empty = encode_step_reply(1, "held", {}, {}, math.nan, state)
    assert empty == encode_plain_message(
        {"ok": True, "lifecycle": "held", "statuses": {}, "monitors": {}, "now_s": math.nan,
         "state": state, "ack": 1}
    )  # fmt: skip


def test_state_blocks_of_two_layouts_read_back_each_with_its_own() -> None:
    grippers = {"left": GripperState(1.0, np.array([0.01, 0.02]), False, 0.0)}
    objects = {"box": _pose(8)}
    for wrenches in ({"a": np.arange(6.0), "b": -np.arange(6.0)}, {"b": -np.arange(6.0)}):
        block = read_state_block(
            state_block(1.0, np.ones(2), np.zeros(2), np.ones(2), wrenches, np.arange(4.0),
                        grippers, objects)
        )  # fmt: skip
        assert block.measurement["wrenches"].keys() == wrenches.keys()
        for name, w in wrenches.items():
            assert np.array_equal(block.measurement["wrenches"][name], w)
        assert np.array_equal(block.q_model, np.arange(4.0))
        assert np.array_equal(block.grippers["left"].q, [0.01, 0.02])
        assert np.array_equal(block.objects["box"], objects["box"])


_SCENE = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="robot_base" pos="0 0 0.5">
      <geom type="box" size="0.05 0.05 0.05"/>
      <body name="palm" pos="0 0 -0.1">
        <joint type="slide" axis="0 0 1"/>
        <geom type="box" size="0.04 0.04 0.02"/>
      </body>
    </body>
    <body name="box" pos="0 0 0.05">
      <freejoint/>
      <geom type="box" size="0.1 0.1 0.05" mass="1"/>
    </body>
    <body name="ball" pos="0.3 0 0.05">
      <freejoint/>
      <geom type="sphere" size="0.05" mass="0.2"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_the_contact_scan_sums_the_palms_non_robot_contacts_as_the_struct_loop() -> None:
    model = mujoco.MjModel.from_xml_string(_SCENE)
    data = mujoco.MjData(model)
    robot = [model.body(b).id for b in ("robot_base", "palm")]
    monitor = ContactMonitor(model, data, ["palm"], robot)
    palm = model.body("palm").id
    f = np.zeros(6)
    touched = 0
    for _ in range(600):  # the palm slides down onto the box (gravity), the box on the floor
        mujoco.mj_step(model, data)
        want = 0.0
        for i in range(data.ncon):  # the reference: one contact struct at a time
            c = data.contact[i]
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            if (b1 == palm and b2 not in robot) or (b2 == palm and b1 not in robot):
                mujoco.mj_contactForce(model, data, i, f)
                want += float(f[0])
        assert monitor.normal_force_n() == want
        touched += want > 0.0
    assert touched > 100  # the palm rests on the box: the scan saw its contacts
