"""Small pieces the node adapters share: topic names, the lock-step parameter, state messages."""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from ..paramspec import ParamSpec

#: Topic names, in one place (relative names resolve in the node's namespace).
TOPICS = {
    "temperature": "/cryocooler/sensor/temperature",  # sensor_msgs/Temperature, deg C (the diode reading)
    "current_cmd": "/cryocooler/cmd/current_a",  # std_msgs/Float64, A (controller -> plant)
    "load": "/cryocooler/load/heat_w",  # std_msgs/Float64, W (load injector -> plant)
    "plant_state": "/cryocooler/plant/state",  # diagnostic_msgs/DiagnosticStatus
    "controller_state": "/cryocooler/controller/state",  # diagnostic_msgs/DiagnosticStatus
    "load_state": "/cryocooler/load/state",  # diagnostic_msgs/DiagnosticStatus
    "events": "/cryocooler/events",  # diagnostic_msgs/DiagnosticStatus (level = severity)
    "diagnostics": "/diagnostics",  # diagnostic_msgs/DiagnosticArray (housekeeping)
}

KELVIN_OFFSET = 273.15  # sensor_msgs/Temperature carries degrees Celsius

LOCKSTEP_SPEC = ParamSpec(
    "lockstep", "bool", False, "drive periodic work from the plant's lock-step ticks (simulated time, "
    "deterministic); false = real time on ROS timers", read_only=True,
)


def state_message(name: str, values: Mapping[str, Any], level: bytes = DiagnosticStatus.OK,
                  message: str = "") -> DiagnosticStatus:
    """A component state as ``diagnostic_msgs/DiagnosticStatus`` with one ``KeyValue`` per entry."""
    return DiagnosticStatus(level=level, name=name, message=message,
                            values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])


def state_bytes(name: str, values: Mapping[str, Any], level: bytes = DiagnosticStatus.OK, message: str = "",
                hardware_id: str = "") -> bytes:
    """:func:`state_message` serialised (CDR, as a ``DiagnosticStatus``), for ``publish`` of raw bytes.

    The same message on the wire without building one ``KeyValue`` object per entry (the state topics are the
    bulk of the graph's traffic).
    """
    out = bytearray(_LE_HEADER)
    out += level
    for text in (name, message, hardware_id):
        _put_str(out, text)
    out += b"\x00" * (-(len(out) - 4) % 4)
    out += struct.pack("<I", len(values))
    for k, v in values.items():
        _put_str(out, k)
        _put_str(out, _fmt(v))
    return bytes(out)


_LE_HEADER = b"\x00\x01\x00\x00"  # CDR encapsulation: little-endian
_SCALAR_FORMATS = {"Float64": "<d", "UInt64": "<Q", "Bool": "<?3x"}  # Bool padded as rclpy serialises it


def scalar_bytes(msg_type: type, value: Any) -> bytes:
    """A ``std_msgs`` ``Float64``/``UInt64``/``Bool``/``String`` with ``data=value``, serialised (CDR)."""
    name = msg_type.__name__
    if name == "String":
        data = str(value).encode()
        return _LE_HEADER + struct.pack("<I", len(data) + 1) + data + b"\x00"
    return _LE_HEADER + struct.pack(_SCALAR_FORMATS[name], value)


def _put_str(out: bytearray, text: str) -> None:
    pad = -(len(out) - 4) % 4  # a string's length (uint32) is 4-aligned relative to the payload
    if pad:
        out += b"\x00" * pad
    data = text.encode()
    out += struct.pack("<I", len(data) + 1)
    out += data
    out.append(0)


def _raw_items(data: bytes) -> list[tuple[str, str]]:
    """The ``(key, value)`` items of a CDR-serialised ``DiagnosticStatus``."""
    u32 = struct.Struct("<I" if data[1] == 1 else ">I").unpack_from
    pos = 5  # 4-byte encapsulation header, then the level byte

    def string() -> str:
        nonlocal pos
        pos += -(pos - 4) % 4
        (n,) = u32(data, pos)
        text = data[pos + 4:pos + 3 + n].decode()
        pos += 4 + n
        return text

    for _ in range(3):  # name, message, hardware_id
        string()
    pos += -(pos - 4) % 4
    (count,) = u32(data, pos)
    pos += 4
    return [(string(), string()) for _ in range(count)]


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def parse_state(msg: DiagnosticStatus | bytes) -> dict[str, Any]:
    """Inverse of :func:`state_message`: numbers as float, true/false as bool, the rest as str.

    ``msg`` may also be the serialised message (a ``raw=True`` subscription), which skips building the objects.
    """
    items = _raw_items(msg) if isinstance(msg, (bytes, bytearray)) else [(kv.key, kv.value) for kv in msg.values]
    out: dict[str, Any] = {}
    for key, v in items:
        if v == "true" or v == "false":
            out[key] = v == "true"
            continue
        try:
            out[key] = float(v)
        except ValueError:
            out[key] = v
    return out
