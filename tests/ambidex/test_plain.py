"""One walk behind both serialisers: strict JSON for records and logs, exact floats for the wire."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ambidex.plain import plain_encoder
from ambidex.servo import CommandMode
from ambidex.session import (
    ControllerSpec,
    FollowPlan,
    ServoStatus,
    SessionState,
    SetTargets,
    SlipMonitor,
    to_message,
)
from drivers.zenoh.wire import BINARY_MIN_VALUES, plain
from skills.control.kinds.hold import ConstantParams


def _status() -> ServoStatus:
    return ServoStatus(
        "s1", "dls", "left", stamp_s=0.5, state=SessionState.RUNNING,
        position_error_m=(0.01, 0.02), joint_error_rad=0.0, forces_n={"ft": 3.0},
        frame_poses=(np.eye(4),), detail={"rho": np.float64(0.25)},
    )  # fmt: skip


def test_the_strict_message_is_standard_json_with_every_field_and_nonfinite_as_null() -> None:
    status = ServoStatus("s1", "hybrid", "left")  # stamp_s and joint_error_rad are NaN
    message = to_message(status)
    assert message["stamp_s"] is None and message["joint_error_rad"] is None
    assert message["type"] == "ServoStatus" and message["trips"] == [] and message["error"] is None
    json.dumps(message, allow_nan=False)  # raises on a NaN left in


def test_a_nonfinite_controller_parameter_is_null_in_the_strict_message() -> None:
    spec = ControllerSpec("constant", ConstantParams(mode=CommandMode.POSITION, values=(1.0,)))
    with_inf = ControllerSpec("constant", spec.params.model_copy(update={"values": (math.inf,)}))
    assert to_message(spec)["params"]["values"] == [1.0]
    assert to_message(with_inf)["params"]["values"] == [None]  # pydantic's JSON mode keeps inf


def test_the_wire_keeps_nan_exactly_and_leaves_default_fields_out() -> None:
    message = plain(ServoStatus("s1", "hybrid", "left"))
    assert math.isnan(message["stamp_s"]) and "trips" not in message and "error" not in message


FINITE_RECORDS = [
    _status(),
    SetTargets((np.eye(4),)),
    SlipMonitor(5.0),
    FollowPlan(np.arange(3.0), np.zeros((3, 1, 4, 4))),
]


@pytest.mark.parametrize("record", FINITE_RECORDS, ids=["status", "targets", "monitor", "plan"])
def test_with_finite_floats_the_wire_message_is_the_strict_one_less_its_defaults(
    record: object,
) -> None:
    strict, wire = to_message(record), plain(record)
    assert wire == {k: v for k, v in strict.items() if k in wire}
    left_out = {k: strict[k] for k in strict.keys() - wire.keys()}
    assert all(v in (None, [], {}) for v in left_out.values()), left_out


def test_only_the_wire_sends_a_large_float_array_as_bytes() -> None:
    plan = FollowPlan(np.linspace(0.0, 1.0, BINARY_MIN_VALUES + 1), np.zeros((2, 1, 4, 4)))
    assert set(plain(plan)["stamps_s"]) == {"$f64", "shape"}
    assert to_message(plan)["stamps_s"] == pytest.approx(plan.stamps_s.tolist())


def test_a_walk_takes_its_field_table_and_array_writer_from_the_caller() -> None:
    walk = plain_encoder(
        strict=True, fields_of=lambda cls: (("arm", False, False),), array=lambda a: a.shape
    )
    assert walk(_status()) == {"type": "ServoStatus", "arm": "left"}
    assert walk({"a": np.zeros((2, 3)), "b": (np.float32(1.5), float("-inf"))}) == {
        "a": (2, 3), "b": [1.5, None]
    }  # fmt: skip


def test_to_message_refuses_what_is_not_a_record() -> None:
    with pytest.raises(TypeError, match=r"takes a record .* got dict"):
        to_message({"kind": "hold"})
