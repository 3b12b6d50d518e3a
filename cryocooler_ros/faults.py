"""Sensor fault injection (pure): what the diode readout reports when something is wrong with it.

Faults act where they would on the rig: on the diode voltage (open circuit: the current source saturates at
its compliance voltage; short: ~0 V; drift: a growing offset; noise burst: extra voltage noise) or on the
readout (stuck: the last value repeats; nan: the converter reports an invalid sample; dropout: no sample at all).
The converted temperature follows from the voltage through the sensor's own curve, so an out-of-range voltage
gives an invalid reading (NaN), never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .paramspec import ParamSpec

FAULT_KINDS = ("none", "stuck", "nan", "invalid", "dropout", "open", "short", "noise_burst", "drift")
"""Fault kinds; ``invalid`` is another name for ``nan`` that survives params files whose writer leaves the string
``nan`` unquoted (the ROS YAML parser then reads a float NaN and the node refuses the value)."""

SENSOR_FAULT_SPECS = (
    ParamSpec("fault.sensor", "str", "none", "injected sensor fault", choices=FAULT_KINDS),
    ParamSpec("fault.start_s", "float", 0.0, "time since the plant started at which the fault starts (0 = now)", "s",
              0.0, 1e9),
    ParamSpec("fault.duration_s", "float", 0.0, "fault duration, from its start (0 = until fault.sensor is set to "
              "none)", "s", 0.0, 1e9),
    ParamSpec("fault.open_voltage_v", "float", 2.5, "diode voltage read with an open circuit (source compliance)",
              "V", 0.0, 20.0),
    ParamSpec("fault.short_voltage_v", "float", 0.0, "diode voltage read with a short circuit", "V", 0.0, 1.0),
    ParamSpec("fault.noise_rms_v", "float", 0.005, "extra voltage noise during a noise burst", "V", 0.0, 1.0),
    ParamSpec("fault.drift_v_per_s", "float", -1e-5, "voltage drift rate (negative reads warmer)", "V/s",
              -1.0, 1.0),
    ParamSpec("fault.seed", "int", 7, "seed of the noise-burst generator", "", 0, 2**31 - 1),
)


class _Reading(Protocol):
    voltage_v: float
    temperature_k: float
    valid: bool


@dataclass(frozen=True)
class FaultReading:
    """A readout sample after fault injection."""

    voltage_v: float
    temperature_k: float
    valid: bool


class SensorFaults:
    """The active fault and its state (stuck value, drift start, noise generator)."""

    def __init__(self, kind: str, start_s: float, duration_s: float, cfg: Mapping[str, Any]) -> None:
        if kind not in FAULT_KINDS:
            raise ValueError(f"fault.sensor: {kind!r} is not one of {', '.join(FAULT_KINDS)}")
        self.kind = kind
        self.start_s = start_s
        self.duration_s = duration_s
        self.cfg = dict(cfg)
        self._stuck: FaultReading | None = None
        self._last: FaultReading | None = None
        self._began_s: float | None = None
        self._rng = np.random.default_rng(int(cfg.get("fault.seed", 7)))

    @classmethod
    def from_params(cls, params: Mapping[str, Any], previous: SensorFaults | None = None) -> SensorFaults:
        new = cls(params["fault.sensor"], params["fault.start_s"], params["fault.duration_s"], params)
        if previous is not None:
            new._last = previous._last
        return new

    @property
    def active(self) -> str:
        """The configured fault kind (``none`` when none)."""
        return self.kind

    def _on(self, t_s: float) -> bool:
        """Whether the fault acts at ``t_s``. With ``start_s`` 0 ("at once") the fault starts at the first sample
        after it was configured and lasts ``duration_s`` from there, on any clock (lock-step simulated time or
        the wall clock of a real-time graph, whose origin is not 0)."""
        if self.kind == "none":
            return False
        if self.start_s == 0.0:
            if self._began_s is None:
                self._began_s = t_s
            start = self._began_s
        else:
            start = self.start_s
        if t_s < start:
            return False
        return self.duration_s == 0.0 or t_s < start + self.duration_s

    def apply(self, t_s: float, true_k: float, sensor: Any) -> FaultReading | None:
        """The readout at ``t_s`` for a diode at ``true_k``; None means no sample (dropout)."""
        healthy = sensor.read(true_k)
        if not self._on(t_s):
            out = FaultReading(healthy.voltage_v, healthy.temperature_k, healthy.valid)
            self._last = out
            self._stuck = None
            return out
        kind = self.kind
        if kind == "dropout":
            return None
        if kind == "stuck":
            if self._stuck is None:
                self._stuck = self._last or FaultReading(healthy.voltage_v, healthy.temperature_k, healthy.valid)
            return self._stuck
        if kind in ("nan", "invalid"):
            return FaultReading(math.nan, math.nan, False)
        if kind == "open":
            v = self.cfg["fault.open_voltage_v"]
        elif kind == "short":
            v = self.cfg["fault.short_voltage_v"]
        elif kind == "noise_burst":
            v = healthy.voltage_v + float(self._rng.normal(0.0, self.cfg["fault.noise_rms_v"]))
        else:  # drift
            v = healthy.voltage_v + self.cfg["fault.drift_v_per_s"] * (t_s - (self._began_s or self.start_s))
        r = sensor.convert(v)
        return FaultReading(r.voltage_v, r.temperature_k, r.valid)
