"""Small pieces the node adapters share: topic names, the lock-step parameter, state messages."""

from __future__ import annotations

import math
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


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def parse_state(msg: DiagnosticStatus) -> dict[str, Any]:
    """Inverse of :func:`state_message`: numbers as float, true/false as bool, the rest as str."""
    out: dict[str, Any] = {}
    for kv in msg.values:
        v = kv.value
        if v in ("true", "false"):
            out[kv.key] = v == "true"
            continue
        try:
            out[kv.key] = float(v)
        except ValueError:
            out[kv.key] = v
    return out
