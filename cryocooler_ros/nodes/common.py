"""Small pieces the node adapters share: topic names, the lock-step parameter, state messages."""

from __future__ import annotations

import math
import struct
import sys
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
                            values=[KeyValue(key=k, value=format_value(v)) for k, v in values.items()])


def state_bytes(name: str, values: Mapping[str, Any], level: bytes = DiagnosticStatus.OK, message: str = "",
                hardware_id: str = "") -> bytes:
    """:func:`state_message` serialised (CDR, as a ``DiagnosticStatus``), for ``publish`` of raw bytes.

    The same message on the wire without building one ``KeyValue`` object per entry (the state topics are the
    bulk of the graph's traffic).
    """
    return status_bytes(name, [(k, format_value(v)) for k, v in values.items()], level, message, hardware_id)


_LE_HEADER = b"\x00\x01\x00\x00"  # CDR encapsulation: little-endian
_SCALAR_FORMATS = {"Float64": "<d", "UInt64": "<Q", "Bool": "<?3x"}  # Bool padded as rclpy serialises it


def scalar_bytes(msg_type: type, value: Any) -> bytes:
    """A ``std_msgs`` ``Float64``/``UInt64``/``Bool``/``String`` with ``data=value``, serialised (CDR)."""
    name = msg_type.__name__
    if name == "String":
        data = str(value).encode()
        return _LE_HEADER + struct.pack("<I", len(data) + 1) + data + b"\x00"
    return _LE_HEADER + struct.pack(_SCALAR_FORMATS[name], value)


_U32 = struct.Struct("<I").pack
_U32_LE, _U32_BE = struct.Struct("<I"), struct.Struct(">I")
_PAD = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")
_KEY_CACHE: dict[str, bytes] = {}  # key -> its CDR string (length, text, NUL): state keys repeat every message


def _cdr_str(text: str) -> bytes:
    data = text.encode()
    return _U32(len(data) + 1) + data + b"\x00"


#: A CDR string's NUL plus the padding that aligns the next field to 4, by ``(text bytes + 1) % 4``.
_TAIL = (b"\x00", b"\x00\x00\x00\x00", b"\x00\x00\x00", b"\x00\x00")
_LEN = tuple(_U32(n) for n in range(256))  # CDR string length prefixes of short strings


def _cdr_str_aligned(text: str) -> bytes:
    """A CDR string starting 4-aligned, with the padding after it that 4-aligns what follows."""
    data = text.encode()
    n = len(data) + 1
    return (_LEN[n] if n < 256 else _U32(n)) + data + _TAIL[n % 4]


def status_bytes(name: str, items: list[tuple[str, str]], level: bytes = DiagnosticStatus.OK, message: str = "",
                 hardware_id: str = "") -> bytes:
    """A ``DiagnosticStatus`` (CDR) from already formatted ``(key, value text)`` items.

    Every string starts 4-aligned (the level byte is followed by 3 padding bytes), so each one is written with the
    padding after it, and the padding after the last one is cut off (a message ends with its last field).
    """
    cache = _KEY_CACHE
    lens, tail, u32 = _LEN, _TAIL, _U32
    parts = [_LE_HEADER, level, b"\x00\x00\x00", _cdr_str_aligned(name), _cdr_str_aligned(message),
             _cdr_str_aligned(hardware_id), u32(len(items))]
    append = parts.append
    last_n = 0
    for key, text in items:
        enc = cache.get(key)
        if enc is None:
            enc = cache[key] = _cdr_str_aligned(key)
        append(enc)
        data = text.encode()
        last_n = len(data) + 1
        append((lens[last_n] if last_n < 256 else u32(last_n)) + data + tail[last_n % 4])
    out = b"".join(parts)
    return out[:len(out) - (-last_n % 4)] if items else out  # without items the count ends the message


def diagnostic_array_bytes(stamp_ns: int, status: bytes, frame_id: str = "") -> bytes:
    """A ``diagnostic_msgs/DiagnosticArray`` (CDR) holding one status (as :func:`status_bytes` gives it), stamped
    ``stamp_ns``.

    A status holds no 8-byte field and starts 4-aligned in the array, so its bytes are the standalone message's.
    """
    header = struct.pack("<iI", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000) + _cdr_str(frame_id)
    return b"".join((_LE_HEADER, header, _PAD[-len(header) % 4], _U32(1), status[4:]))


def temperature_bytes(stamp_ns: int, frame_id: str, temperature: float, variance: float) -> bytes:
    """A ``sensor_msgs/Temperature`` (CDR): header (stamp, frame_id), then the two doubles, 8-aligned."""
    head = struct.pack("<iI", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000) + _cdr_str(frame_id)
    return _LE_HEADER + head + b"\x00" * (-len(head) % 8) + struct.pack("<dd", temperature, variance)


def parse_temperature(data: bytes) -> tuple[int, float]:
    """``(stamp_ns, temperature)`` of a serialised ``sensor_msgs/Temperature`` (a ``raw=True`` subscription)."""
    order = "<" if data[1] == 1 else ">"
    sec, nanosec, n = struct.unpack_from(order + "iII", data, 4)
    pos = 12 + n  # payload offset after the frame_id string
    pos += -pos % 8
    (temperature,) = struct.unpack_from(order + "d", data, 4 + pos)
    return sec * 1_000_000_000 + nanosec, temperature


def raw_items(data: bytes) -> list[tuple[str, str]]:
    """The ``(key, value)`` items of a CDR-serialised ``DiagnosticStatus``, in order (a repeated key kept)."""
    u32 = (_U32_LE if data[1] == 1 else _U32_BE).unpack_from
    pos = 5  # 4-byte encapsulation header, then the level byte (payload offsets are relative to byte 4)
    for _ in range(3):  # name, message, hardware_id
        pos += -(pos - 4) % 4
        pos += 4 + u32(data, pos)[0]
    pos += -(pos - 4) % 4
    (count,) = u32(data, pos)
    pos += 4
    out = []
    append = out.append
    for _ in range(count):  # inlined (a string reader per field costs more than the rest of the parse)
        pos += -(pos - 4) % 4
        n = u32(data, pos)[0]
        key = data[pos + 4:pos + 3 + n]
        pos += 4 + n
        pos += -(pos - 4) % 4
        n = u32(data, pos)[0]
        append((key.decode(), data[pos + 4:pos + 3 + n].decode()))
        pos += 4 + n
    return out


def status_texts(data: bytes) -> dict[str, str]:
    """The items of a CDR ``DiagnosticStatus`` as key -> text: ``dict(raw_items(data))``, faster for a little-endian
    ASCII message (decoded once, the string lengths read as a uint32 array: every length is 4-aligned in the
    buffer)."""
    if data[1] != 1 or sys.byteorder != "little" or not data.isascii():
        return dict(raw_items(data))
    lengths = memoryview(data)[:len(data) & ~3].cast("I")
    text = data.decode("ascii")
    pos = 8  # 4-byte encapsulation header, the level byte, 3 bytes of padding
    for _ in range(3):  # name, message, hardware_id
        pos += 4 + ((lengths[pos >> 2] + 3) & ~3)
    count = lengths[pos >> 2]
    pos += 4
    out = {}
    for _ in range(count):  # a string: its length (with the NUL), its bytes, the NUL, padding to 4
        n = lengths[pos >> 2]
        key = text[pos + 4:pos + 3 + n]
        pos += 4 + ((n + 3) & ~3)
        n = lengths[pos >> 2]
        out[key] = text[pos + 4:pos + 3 + n]
        pos += 4 + ((n + 3) & ~3)
    return out


def format_value(value: Any) -> str:
    """A state value as the text of its ``KeyValue`` (floats exact with ``repr``, booleans true/false)."""
    if value.__class__ is float:  # the common case first
        return "nan" if value != value else repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def parse_state(msg: DiagnosticStatus | bytes, keys: frozenset[str] | None = None) -> dict[str, Any]:
    """Inverse of :func:`state_message`: numbers as float, true/false as bool, the rest as str (only ``keys``, if
    given).

    ``msg`` may also be the serialised message (a ``raw=True`` subscription), which skips building the objects.
    """
    if isinstance(msg, (bytes, bytearray)):
        texts = status_texts(msg)
        items = list(texts.items()) if keys is None else [(k, v) for k, v in texts.items() if k in keys]
    else:
        items = [(kv.key, kv.value) for kv in msg.values if keys is None or kv.key in keys]
    return parse_items(items)


def parse_items(items: list[tuple[str, str]]) -> dict[str, Any]:
    """:func:`parse_state` of already extracted ``(key, text)`` items."""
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
