"""Hand-written CDR of the lock-step and state messages equals what rclpy (de)serialises (issue 7: speed)."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Bool, Float64, String, UInt64

from cryocooler_ros.nodes.common import (
    diagnostic_array_bytes,
    format_value,
    parse_state,
    scalar_bytes,
    state_bytes,
    state_message,
    status_bytes,
)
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


@pytest.mark.parametrize(("values", "name", "message", "hardware_id"), STATES)
@pytest.mark.parametrize("frame_id", ["", "a", "abc", "abcd"])
def test_diagnostic_array_bytes_is_the_serialised_array(values, name, message, hardware_id, frame_id):
    status = state_message(name, values, DiagnosticStatus.WARN, message)
    status.hardware_id = hardware_id
    ref = DiagnosticArray(status=[status])
    ref.header.stamp = Time(sec=3599, nanosec=999_999_999)
    ref.header.frame_id = frame_id
    status_raw = status_bytes(name, [(k, format_value(v)) for k, v in values.items()], DiagnosticStatus.WARN, message,
                              hardware_id)
    raw = diagnostic_array_bytes(3599_999_999_999, status_raw, frame_id)
    assert len(raw) == len(serialize_message(ref))
    assert deserialize_message(raw, DiagnosticArray) == ref


def _old_typed(packet):
    """The typed channels as the gateway encoded them from the packet's values before (the reference)."""
    from cryocooler_ros.nodes.tctm_gateway import TYPED_CHANNELS

    out = []
    for ch, msg_type in TYPED_CHANNELS.items():
        v = packet.get(ch)
        if v is None:
            v = {Float64: math.nan, UInt64: 0, String: ""}.get(msg_type, False)
        out.append((ch, scalar_bytes(msg_type, v)))
    return out


def test_typed_channels_from_the_packet_text_are_the_published_bytes():
    """The recorder writes the typed channels from the housekeeping packet it received: the same bytes the gateway
    publishes, for real packets (closed loop, safe mode, missing channels) and through the packet's own text."""
    from cryocooler_ros.nodes.tctm_gateway import TYPED_CHANNELS, housekeeping_items, typed_channel_message
    from cryocooler_ros.paramspec import defaults
    from cryocooler_ros.tctm.dictionary import load_dictionary
    from cryocooler_ros.tctm.gateway_core import GatewayCore
    from cryocooler_ros.tctm.params import GATEWAY_PARAMS

    core = GatewayCore(defaults(GATEWAY_PARAMS), load_dictionary())
    packets = [dict(core.housekeeping(0.0))]
    core.submit_tc("setpoint_k", 140.0, 0.5)
    core.submit_tc("mode", "COOLDOWN", 0.5)
    for k in range(1, 6):
        core.on_sample(float(k), {"cold_tip_k": 145.0 - 0.1 * k, "sensor_valid": True, "current_a": 1.25,
                                  "power_w": 7.5, "load_w": 0.2205})
        packets.append(dict(core.housekeeping(float(k))))
    core.submit_tc("enter_safe", None, 6.0)
    packets.append(dict(core.housekeeping(6.0)))
    packets.append({"tc_accepted": 7, "safe": True, "mode": "SAFE"})  # most channels missing
    for packet in packets:
        items = housekeeping_items(packet)
        assert [(ch, typed_channel_message(dict(items), ch)) for ch in TYPED_CHANNELS] == _old_typed(packet)
        # as the recorder sees it: the items read back from the serialised packet
        from cryocooler_ros.nodes.common import raw_items

        texts = dict(raw_items(status_bytes("hk", items)))
        assert [(ch, typed_channel_message(texts, ch)) for ch in TYPED_CHANNELS] == _old_typed(packet)


@pytest.mark.parametrize("time_s", [0.0, 1.0, 3599.0, 86400.0, 0.333333333, 12345.6])
def test_diagnostics_from_the_packet_are_the_serialised_array_at_the_packet_time(time_s):
    """/diagnostics is the packet's status stamped with its time_s: what the gateway publishes and the recorder
    writes from the packet it received (one function); here against rclpy's serialisation of the same array."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from cryocooler_ros.nodes.common import raw_items
    from cryocooler_ros.nodes.tctm_gateway import diagnostics_bytes, housekeeping_items

    packet = {"time_s": time_s, "mode": "IMAGING", "cold_tip_k": 140.01, "safe": False, "health": "OK"}
    items = housekeeping_items(packet)
    status = status_bytes("cryocooler/housekeeping", items, DiagnosticStatus.OK, "mode IMAGING", "stirling_cryocooler")
    ns = round(time_s * 1e9)
    expected = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.OK, name="cryocooler/housekeeping", message="mode IMAGING",
        hardware_id="stirling_cryocooler", values=[KeyValue(key=k, value=v) for k, v in items])])
    expected.header.stamp.sec, expected.header.stamp.nanosec = ns // 10**9, ns % 10**9
    raw = diagnostics_bytes(dict(raw_items(status)), status)
    assert len(raw) == len(serialize_message(expected))  # same layout (rclpy leaves its padding bytes unset)
    assert deserialize_message(raw, DiagnosticArray) == expected


def test_status_texts_is_raw_items():
    """status_texts gives raw_items' items as a dict: ASCII (one decode), non-ASCII (raw_items itself), long
    and empty strings, a repeated key, no items."""
    from cryocooler_ros.nodes.common import raw_items, status_bytes, status_texts

    cases = [[("time_s", "1.5"), ("empty", ""), ("long", "x" * 300), ("a", "b" * 126), ("dup", "1"), ("dup", "2")],
             [("unit", "µK"), ("mode", "IMAGING")], []]
    messages = [status_bytes("hk", items, DiagnosticStatus.WARN, "msg", "hw") for items in cases]
    status = DiagnosticStatus(name="s", values=[KeyValue(key="k", value="v"), KeyValue(key="e", value="")])
    messages.append(serialize_message(status))  # rclpy's serialiser: the padding after the last string kept
    assert messages[0].isascii() and not messages[1].isascii()  # the fast path, and raw_items
    for data in messages:
        assert status_texts(data) == dict(raw_items(data))
    assert status_texts(messages[0])["long"] == "x" * 300 and status_texts(messages[0])["dup"] == "2"
    assert status_texts(messages[1]) == {"unit": "µK", "mode": "IMAGING"}
