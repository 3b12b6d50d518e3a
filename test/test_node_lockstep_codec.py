"""Hand-written CDR of the lock-step and state messages equals what rclpy (de)serialises (issue 7: speed)."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Bool, Float64, String, UInt64

from cryocooler_ros.nodes.common import parse_state, scalar_bytes, state_bytes, state_message
from cryocooler_ros.ros.lockstep import _next_after, counts_of, decode, encode
from cryocooler_ros.schedule import Schedule

STATES = [
    ({"time_s": 12.0, "cold_tip_k": 145.0123456789, "valid": True, "mode": "closed_loop", "nan": math.nan,
      "n": 3, "unicode": "\u00e9\u00fc"}, "plant_simulator", "", ""),
    ({}, "n", "m", "hw"),  # every string length modulo 4
    ({"k" * 7: "v" * 5, "kk": ""}, "ab", "abc", "abcd"),
]


@pytest.mark.parametrize(("values", "name", "message", "hardware_id"), STATES)
@pytest.mark.parametrize("level", [DiagnosticStatus.OK, DiagnosticStatus.ERROR])
def test_state_bytes_is_the_serialised_state_message(values, name, message, hardware_id, level):
    ref = state_message(name, values, level, message)
    ref.hardware_id = hardware_id
    raw = state_bytes(name, values, level, message, hardware_id)
    assert len(raw) == len(serialize_message(ref))  # same layout (rclpy leaves its padding bytes unset)
    assert deserialize_message(raw, DiagnosticStatus) == ref
    assert repr(parse_state(raw)) == repr(parse_state(ref))  # the raw parser reads what the object parser reads
    assert repr(parse_state(serialize_message(ref))) == repr(parse_state(ref))


@pytest.mark.parametrize(("msg_type", "value"), [
    (Float64, 1.5), (Float64, -0.0), (Float64, math.inf), (UInt64, 0), (UInt64, 2**64 - 1), (Bool, True),
    (Bool, False), (String, ""), (String, "IMAGING"), (String, "\u00e9"),
])
def test_scalar_bytes_is_the_serialised_message(msg_type, value):
    raw = scalar_bytes(msg_type, value)
    assert len(raw) == len(serialize_message(msg_type(data=value)))
    assert deserialize_message(raw, msg_type).data == value


def test_lockstep_message_round_trip_and_wire_type():
    items = {"t_ns": 1_200_000_000, "phase": 1, "due": "controller,load_injector", "next_ns": "",
             "n:/cryocooler/sensor/temperature": 7, "n:/clock": 0}
    raw = encode("plant", "tick", items)
    assert decode(raw) == ("plant", "tick", {k: str(v) for k, v in items.items()})
    assert deserialize_message(raw, String).data.split("\t")[:2] == ["tick", "plant"]
    assert counts_of(decode(raw)[2]) == {"/cryocooler/sensor/temperature": 7, "/clock": 0}


def test_next_after_a_static_schedule():
    s = Schedule()
    s.every(10.0, lambda t: None)
    s.add_wake_source(lambda t: 35_000_000_000 if t < 35_000_000_000 else None, lambda t: None)
    assert _next_after(s, 0) == 0
    assert _next_after(s, 1) == 10_000_000_000
    assert _next_after(s, 30_000_000_001) == 35_000_000_000
    assert _next_after(s, 35_000_000_001) == 40_000_000_000
