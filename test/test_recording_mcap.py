"""MCAP recording with real CDR from rclpy's serialiser (no ROS process, no rclpy.init), and the schemas."""

from __future__ import annotations

import json
import math

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64, Header

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.nodes.common import TOPICS, parse_state, state_message
from cryocooler_ros.recording import (
    DEFINITION_SEPARATOR,
    McapRecorder,
    mcap_summary,
    message_definition,
    read_mcap,
)

SEC = 1_000_000_000


def test_diagnostic_status_schema_holds_keyvalue_once():
    text = message_definition("diagnostic_msgs/msg/DiagnosticStatus")
    assert text.startswith("# This message holds the status")
    assert "KeyValue[] values" in text
    assert text.count(f"{DEFINITION_SEPARATOR}\nMSG: diagnostic_msgs/KeyValue\n") == 1
    assert "string key" in text.split("MSG: diagnostic_msgs/KeyValue")[1]


def test_nested_dependencies_are_recursive_and_unique():
    text = message_definition("diagnostic_msgs/DiagnosticArray")  # short form accepted
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: diagnostic_msgs/DiagnosticStatus",
                       "MSG: diagnostic_msgs/KeyValue"]


def test_temperature_schema_reaches_time_through_header():
    text = message_definition("sensor_msgs/msg/Temperature")
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    assert "uint32 nanosec" in text


def test_builtin_only_type_has_no_dependency():
    text = message_definition("std_msgs/msg/Float64")
    assert DEFINITION_SEPARATOR not in text and "float64 data" in text


def test_bad_type_names_are_refused():
    with pytest.raises(RangeError, match="pkg/msg/Type"):
        message_definition("Float64")
    with pytest.raises(ConfigError, match="not found"):
        message_definition("std_msgs/msg/NoSuchType")


def _write_sample(path):
    status = state_message("plant", {"cold_tip_k": 151.25, "valid": True, "mode": "closed_loop"},
                           level=DiagnosticStatus.WARN, message="hello")
    temps = [Temperature(header=Header(stamp=Time(sec=k, nanosec=250_000_000), frame_id="cold_tip"),
                         temperature=-122.0 + 0.5 * k, variance=0.01) for k in range(3)]
    with McapRecorder(path) as rec:
        rec.add_topic(TOPICS["current_cmd"], "std_msgs/msg/Float64")
        rec.add_topic(TOPICS["temperature"], "sensor_msgs/msg/Temperature")
        rec.add_topic(TOPICS["plant_state"], "diagnostic_msgs/msg/DiagnosticStatus")
        rec.add_topic(TOPICS["events"], "diagnostic_msgs/msg/DiagnosticStatus")  # shares the schema, no message
        for k in range(5):
            rec.write(TOPICS["current_cmd"], serialize_message(Float64(data=1.55 + 0.01 * k)), k * SEC // 10)
        for k, msg in enumerate(temps):
            rec.write(TOPICS["temperature"], serialize_message(msg), k * SEC + 1, publish_time_ns=k * SEC)
        rec.write(TOPICS["plant_state"], serialize_message(status), 2 * SEC)
        assert rec.message_count == 9
    return status, temps


def test_mcap_round_trip_of_real_cdr(tmp_path):
    path = tmp_path / "sub" / "run.mcap"
    status, temps = _write_sample(path)
    data = read_mcap(path)
    assert set(data) == {TOPICS["current_cmd"], TOPICS["temperature"], TOPICS["plant_state"], TOPICS["events"]}
    assert data[TOPICS["events"]] == []
    cmd = data[TOPICS["current_cmd"]]
    assert [t for t, _ in cmd] == [k * SEC // 10 for k in range(5)]
    assert [m.data for _, m in cmd] == pytest.approx([1.55 + 0.01 * k for k in range(5)], abs=0.0)
    got_t = data[TOPICS["temperature"]]
    for (t, m), ref in zip(got_t, temps, strict=True):
        assert m.temperature == ref.temperature and m.variance == ref.variance
        assert m.header.frame_id == "cold_tip"
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (ref.header.stamp.sec, 250_000_000)
        assert t == ref.header.stamp.sec * SEC + 1
    (_, st), = data[TOPICS["plant_state"]]
    assert st.name == "plant" and st.message == "hello" and st.level == 1
    rebuilt = DiagnosticStatus(values=[KeyValue(key=kv.key, value=kv.value) for kv in st.values])
    assert parse_state(rebuilt) == parse_state(status) == {"cold_tip_k": 151.25, "valid": True, "mode": "closed_loop"}


def test_summary_counts_and_no_gap(tmp_path):
    path = tmp_path / "run.mcap"
    _write_sample(path)
    s = mcap_summary(path)
    json.dumps(s)
    assert s["message_count"] == 9
    assert s["start_ns"] == 0 and s["end_ns"] == 2 * SEC + 1
    cmd = s["topics"][TOPICS["current_cmd"]]
    assert cmd == {"type": "std_msgs/msg/Float64", "message_count": 5, "first_sequence": 0, "last_sequence": 4,
                   "missing": 0, "gaps": [], "out_of_order": 0}
    assert s["topics"][TOPICS["plant_state"]]["type"] == "diagnostic_msgs/msg/DiagnosticStatus"
    assert s["topics"][TOPICS["events"]]["message_count"] == 0


def test_summary_shows_sequence_gaps(tmp_path):
    path = tmp_path / "gaps.mcap"
    with McapRecorder(path) as rec:
        rec.add_topic("/a", "std_msgs/msg/Float64")
        rec.add_topic("/b", "std_msgs/msg/Float64")
        for seq in (0, 1, 2, 5, 6, 9):  # 3, 4, 7, 8 lost upstream
            rec.write("/a", serialize_message(Float64(data=float(seq))), seq * SEC, sequence=seq)
        for k in range(4):
            rec.write("/b", serialize_message(Float64(data=math.pi)), k * SEC)
    s = mcap_summary(path)
    a = s["topics"]["/a"]
    assert a["gaps"] == [[2, 5], [6, 9]] and a["missing"] == 4 and a["message_count"] == 6
    assert s["topics"]["/b"]["gaps"] == [] and s["topics"]["/b"]["last_sequence"] == 3
    assert [m.data for _, m in read_mcap(path, topics=["/a"])["/a"]] == [0.0, 1.0, 2.0, 5.0, 6.0, 9.0]


def test_recorder_refuses_bad_use_without_writing(tmp_path):
    rec = McapRecorder(tmp_path / "bad.mcap")
    rec.add_topic("/a", "std_msgs/msg/Float64")
    rec.add_topic("/a", "std_msgs/msg/Float64")  # same again: fine
    with pytest.raises(RangeError, match="already recorded"):
        rec.add_topic("/a", "sensor_msgs/msg/Temperature")
    with pytest.raises(RangeError, match="not added"):
        rec.write("/nope", b"", 0)
    with pytest.raises(RangeError, match="log_time_ns"):
        rec.write("/a", serialize_message(Float64(data=1.0)), -1)
    assert rec.message_count == 0
    rec.close()
    rec.close()
    with pytest.raises(RangeError, match="closed"):
        rec.write("/a", serialize_message(Float64(data=1.0)), 0)
    assert mcap_summary(tmp_path / "bad.mcap")["topics"]["/a"]["message_count"] == 0


def test_ament_index_lookup_and_field_syntax(tmp_path, monkeypatch):
    """A package found through AMENT_PREFIX_PATH; constants, defaults, arrays, bounds and Header are handled."""
    from mcap_ros2._dynamic import generate_dynamic

    prefix = tmp_path / "prefix"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "cc_test_msgs").write_text("")
    msg_dir = prefix / "share" / "cc_test_msgs" / "msg"
    msg_dir.mkdir(parents=True)
    (msg_dir / "Sample.msg").write_text(
        "# all field kinds\n"
        "int32 LIMIT=5 # a constant\n"
        "string NAME=\"a # not a comment\"\n"
        "Header header\n"
        "bool ok true\n"
        "byte b\nchar c\nfloat32 f 1.5\nfloat64[] xs\nint8[3] fixed [1, 2, 3]\nuint64[<=4] bounded\n"
        "string<=10 short\nwstring w\nint16 i16\nuint16 u16\nuint32 u32\nint64 i64\nuint8 u8\n"
        "Part[] parts  # same package\n"
        "cc_test_msgs/Part one  # qualified, same package\n"
        "std_msgs/Float64 value\n"
    )
    (msg_dir / "Part.msg").write_text("builtin_interfaces/Time stamp\nfloat64 x\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    text = message_definition("cc_test_msgs/msg/Sample")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: cc_test_msgs/Part",
                       "MSG: std_msgs/Float64"]
    assert "cc_test_msgs/Sample" in generate_dynamic("cc_test_msgs/msg/Sample", text.replace("wstring w\n", ""))
    # std_msgs is not in this prefix's index: the venv's share/ is the fallback
    assert "float64 data" in text.split("MSG: std_msgs/Float64")[1]
