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


def _write_mixed(writer) -> None:
    """Schemas, channels and messages over several chunks: a channel registered between messages, log times out
    of order, a channel without messages, an empty message."""
    f64 = writer.register_schema(name="std_msgs/msg/Float64", encoding="ros2msg", data=b"float64 data")
    text = writer.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=b"string data")
    a = writer.register_channel(topic="/a", message_encoding="cdr", schema_id=f64)
    writer.register_channel(topic="/empty", message_encoding="cdr", schema_id=text)
    for k in range(300):
        writer.add_message(channel_id=a, log_time=k * 1000 + (500 if k % 7 == 3 else 0),
                           data=bytes([k % 251]) * (k % 40), publish_time=k, sequence=k)
        if k == 150:
            b = writer.register_channel(topic="/b", message_encoding="cdr", schema_id=text)
        if k > 150:
            writer.add_message(channel_id=b, log_time=k * 1000 - 200, data=b"xyz", publish_time=k, sequence=2 * k)
    writer.finish()


def test_chunked_writer_writes_what_mcap_writer_writes(tmp_path):
    """McapRecorder's fast writer: byte for byte mcap's Writer (chunks, message and chunk indexes, statistics,
    summary offsets, CRCs), and mcap reads it back through its indexes."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from cryocooler_ros.recording import _ChunkedWriter

    for name, make in (("ref", lambda f: Writer(f, chunk_size=1000, compression=CompressionType.ZSTD)),
                       ("fast", lambda f: _ChunkedWriter(f, chunk_size=1000))):
        with open(tmp_path / f"{name}.mcap", "wb") as f:
            writer = make(f)
            writer.start(profile="ros2", library="test")
            _write_mixed(writer)
    data = (tmp_path / "fast.mcap").read_bytes()
    assert data == (tmp_path / "ref.mcap").read_bytes()
    with open(tmp_path / "fast.mcap", "rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        assert (stats.message_count, stats.channel_count, stats.schema_count) == (449, 3, 2)
        assert stats.chunk_count > 5 and stats.channel_message_counts == {1: 300, 3: 149}
        assert (stats.message_start_time, stats.message_end_time) == (0, 299_000)
        b = [(m.log_time, m.sequence, m.data) for _, _, m in reader.iter_messages(topics=["/b"], log_time_order=True)]
        assert b == [(k * 1000 - 200, 2 * k, b"xyz") for k in range(151, 300)]


def test_appender_is_write_without_checks(tmp_path):
    path = tmp_path / "fast.mcap"
    with McapRecorder(path) as rec:
        rec.add_topic("/a", "std_msgs/msg/Float64")
        append = rec.appender("/a")
        with pytest.raises(RangeError, match="not added"):
            rec.appender("/nope")
        append(serialize_message(Float64(data=1.0)), 5)
        rec.write("/a", serialize_message(Float64(data=2.0)), 6, sequence=10)
        append(serialize_message(Float64(data=3.0)), 7)  # the channel's running sequence, shared with write
        assert rec.message_count == 3
    with pytest.raises(RangeError, match="closed"):
        append(b"", 8)
    s = mcap_summary(path)["topics"]["/a"]
    assert (s["first_sequence"], s["last_sequence"], s["gaps"]) == (0, 11, [[0, 10]])
    assert [(t, m.data) for t, m in read_mcap(path)["/a"]] == [(5, 1.0), (6, 2.0), (7, 3.0)]


@pytest.mark.ros
def test_recorder_writes_each_packet_as_the_reference_path(tmp_path):
    """The in-process recorder (typed-channel bytes remembered per value text, CSV cells from the texts) writes what
    typed_channel_message and write_row of the parsed packet write, also when values repeat and change back."""
    from mcap.reader import make_reader
    from rosgraph_msgs.msg import Clock

    from cryocooler_ros.nodes.common import parse_items, status_bytes
    from cryocooler_ros.nodes.tctm_gateway import TYPED_CHANNELS, housekeeping_items, typed_channel_message
    from cryocooler_ros.recording import CsvChannels
    from cryocooler_ros.runner import CSV_COLUMNS, _Recorder, recorded_topics

    base = {"sequence": 1, "time_s": 0.5, "mode": "IMAGING", "safe": False, "controller_mode": "closed_loop",
            "cold_tip_k": 140.00000000000003, "setpoint_k": 140.0, "filtered_setpoint_k": None, "current_a": 1.5,
            "power_w": 20.25, "stroke_m": 0.001, "load_w": 0.0, "controller": "2dof", "kp": 10.0, "ki": 0.3,
            "tc_accepted": 2, "tc_rejected": 0, "tripped_checks": "", "time_in_band_s": 0.0, "health": "OK"}
    changes = [{}, {"cold_tip_k": 139.5, "safe": True, "tc_accepted": 3, "mode": "SAFE"}, {"time_s": 2.5}]
    packets = [{**base, **change, "sequence": k + 1} for k, change in enumerate(changes)]
    rec = _Recorder(tmp_path / "run", 10.0, False, recorded_topics())
    clock, housekeeping = rec._callback("/clock"), rec._callback("/cryocooler/tm/housekeeping")
    expected = []
    with CsvChannels(tmp_path / "ref.csv", list(CSV_COLUMNS)) as ref:
        for k, packet in enumerate(packets):
            clock(serialize_message(Clock(clock=Time(sec=k))))
            items = housekeeping_items(packet)
            housekeeping(status_bytes("housekeeping", items))
            texts = dict(items)
            expected += [(k * SEC, f"/cryocooler/tm/{ch}", typed_channel_message(texts, ch)) for ch in TYPED_CHANNELS]
            parsed = parse_items(items)
            ref.write_row({("input_power_w" if key == "power_w" else key): v for key, v in parsed.items()})
        assert rec.latest == parsed
    rec.close()
    assert (tmp_path / "run" / "housekeeping.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    with open(tmp_path / "run" / "recording.mcap", "rb") as f:
        typed = [(m.log_time, ch.topic, m.data) for _, ch, m in make_reader(f).iter_messages(log_time_order=False)
                 if ch.topic.startswith("/cryocooler/tm/") and ch.topic != "/cryocooler/tm/housekeeping"]
    assert typed == expected

