"""``plant_simulator`` node: the Stirling cryocooler plant and its silicon-diode sensor on ROS topics.

Inputs: motor current command (A) and detector heat load (W); each sample is checked (finite, within the
drive's limits) and a bad one is rejected, counted and shown in the plant state, the last valid value staying
in force. Outputs: the diode reading as ``sensor_msgs/Temperature`` (degrees Celsius, as the message defines),
the plant state (``diagnostic_msgs/DiagnosticStatus``) and, in lock-step simulated time, ``/clock`` (at every time a
node acts): the plant is the clock master (:class:`cryocooler_ros.ros.lockstep.ClockMaster`).
"""

from __future__ import annotations

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from ..faults import SENSOR_FAULT_SPECS, SensorFaults
from ..model.diode import DiodeSensor
from ..model.params import PLANT_PARAMS, PlantParams
from ..model.plant import Plant
from ..paramspec import ParamSpec
from ..ros.lockstep import ClockMaster
from ..ros.node_base import SpecParameters, run_node
from ..ros.qos import STREAM
from ..schedule import NS_PER_S, to_ns
from .common import KELVIN_OFFSET, LOCKSTEP_SPEC, TOPICS, state_bytes, temperature_bytes

NAME = "plant_simulator"

SIM_SPECS = (
    ParamSpec("sim.sensor_period_s", "float", 0.6, "diode readout period (the controller samples the latest reading "
              "every sample_period_s; 0.6 s = two readouts per 1.2 s control period)", "s", 0.001, 100.0,
              read_only=True),
    ParamSpec("sim.state_period_s", "float", 1.0, "plant state publication period", "s", 0.001, 100.0,
              read_only=True),
    ParamSpec("sim.rate", "float", 0.0, "lock-step pacing as a real-time factor (0 = as fast as possible)", "",
              0.0, 1e6),
    ParamSpec("sim.end_time_s", "float", 0.0, "lock-step: stop advancing at this simulated time (0 = never)", "s",
              0.0, 1e9, read_only=True),
    ParamSpec("sim.initial_cold_tip_k", "float", 0.0, "initial cold-tip temperature (0 = cold_tip.initial_k)", "K",
              0.0, 600.0, read_only=True),
    ParamSpec("lockstep.ack_timeout_s", "float", 10.0, "lock-step: a participant silent this long (wall time) at a "
              "tick it is due at is declared lost and time goes on without it (0 = wait forever)", "s", 0.0, 3600.0,
              read_only=True),
    ParamSpec("lockstep.participants", "str_array", ["controller", "load_injector", "tctm_gateway"],
              "lock-step: nodes that must acknowledge each tick they are due at", read_only=True),
)


class PlantSimulatorNode(Node):
    """Thin adapter around :class:`~cryocooler_ros.model.plant.Plant` and the diode sensor."""

    SPECS = (*PLANT_PARAMS, *SIM_SPECS, *SENSOR_FAULT_SPECS, LOCKSTEP_SPEC)

    def __init__(self) -> None:
        super().__init__(NAME)
        self.params = SpecParameters(self, self.SPECS,
                                     on_change=self._on_change)
        plant_params = PlantParams.from_dict({s.name: self.params[s.name] for s in PLANT_PARAMS})
        t0 = self.params["sim.initial_cold_tip_k"] or None
        self.plant = Plant(plant_params, initial_cold_tip_k=t0)
        self.sensor = DiodeSensor(plant_params)
        self.faults = SensorFaults.from_params(self.params.values)
        self.current_a = 0.0
        self.load_w = 0.0
        self.rejected_inputs = {"current": 0, "load": 0}
        self.last_reading: Any = None
        self.t_ns = 0
        self.sensor_period_ns = to_ns(self.params["sim.sensor_period_s"])
        self.state_period_ns = to_ns(self.params["sim.state_period_s"])
        lockstep = self.params["lockstep"]
        if lockstep:
            end = self.params["sim.end_time_s"]
            self.master = ClockMaster(
                self, self.params["lockstep.participants"], self.advance_to, self.next_own_wake,
                end_ns=to_ns(end) if end > 0 else None, rate=self.params["sim.rate"], on_end=self._on_end,
                ack_timeout_s=self.params["lockstep.ack_timeout_s"])
            factory = self.master
        else:
            self.master = None
            factory = None
        pub = factory.publisher if factory else (lambda t, n: self.create_publisher(t, n, STREAM))
        sub = factory.subscription if factory else (lambda t, n, cb: self.create_subscription(t, n, cb, STREAM))
        self.temp_pub = pub(Temperature, TOPICS["temperature"])
        self.state_pub = pub(DiagnosticStatus, TOPICS["plant_state"])
        sub(Float64, TOPICS["current_cmd"], self.current_callback)
        sub(Float64, TOPICS["load"], self.load_callback)
        self._t0_ns = 0
        if not lockstep:
            self._wall_last_ns = self._t0_ns = self.get_clock().now().nanoseconds
            self.create_timer(self.params["sim.sensor_period_s"], self._realtime_sample)
            self.create_timer(self.params["sim.state_period_s"], self.publish_state)
        self.get_logger().info(f"plant up: T_E={self.plant.state[0]:.2f} K, lockstep={lockstep}")

    # -- inputs ---------------------------------------------------------------------------------------------
    def _check(self, kind: str, value: float, limit: float) -> bool:
        if math.isfinite(value) and 0.0 <= value <= limit:
            return True
        self.rejected_inputs[kind] += 1
        self.get_logger().warning(f"rejected {kind} input {value!r}: outside [0, {limit:g}]", throttle_duration_sec=5)
        return False

    def current_callback(self, msg: Float64) -> None:
        if self._check("current", msg.data, self.plant.params.drive__max_current_a):
            self.current_a = msg.data

    def load_callback(self, msg: Float64) -> None:
        if self._check("load", msg.data, self.plant.params.drive__max_load_w):
            self.load_w = msg.data

    def _on_change(self, changed: dict[str, Any]) -> None:
        if any(k.startswith("fault.") for k in changed):
            self.faults = SensorFaults.from_params(self.params.values, previous=self.faults)

    # -- time -----------------------------------------------------------------------------------------------
    def next_own_wake(self, t_ns: int) -> int:
        nxt = [(t_ns // p + 1) * p for p in (self.sensor_period_ns, self.state_period_ns)]
        return min(nxt)

    def advance_to(self, t_ns: int) -> None:
        """Lock-step: integrate to ``t_ns`` with the held inputs, then publish what is due at ``t_ns``."""
        dt_ns = t_ns - self.t_ns
        if dt_ns > 0:
            self.plant.advance(dt_ns / NS_PER_S, self.current_a, self.load_w)
        self.t_ns = t_ns
        if t_ns % self.sensor_period_ns == 0:
            self.publish_sample()
        if t_ns % self.state_period_ns == 0:
            self.publish_state()

    def _realtime_sample(self) -> None:
        now = self.get_clock().now().nanoseconds
        dt = min((now - self._wall_last_ns) / NS_PER_S, self.plant.params.simulation__max_dt_s)
        self._wall_last_ns = now
        if dt > 0:
            self.plant.advance(dt, self.current_a, self.load_w)
        self.t_ns = now
        self.publish_sample()

    # -- outputs --------------------------------------------------------------------------------------------
    def publish_sample(self) -> None:
        t_s = (self.t_ns - self._t0_ns) / NS_PER_S  # time since start: fault.start_s is relative to it
        true_k = float(self.plant.state[2])  # telemetry()["sensor_mount_k"] without the operating point
        reading = self.faults.apply(t_s, true_k, self.sensor)
        self.last_reading = reading
        if reading is None:  # dropout: the readout sends nothing
            return
        self.temp_pub.publish(temperature_bytes(self.t_ns, "cold_tip_diode", reading.temperature_k - KELVIN_OFFSET,
                                                self._variance_k2(true_k)))

    def _variance_k2(self, true_k: float) -> float:
        """The readout noise as a temperature variance (K^2): (noise_rms_v / |dV/dT|)^2; 0 with noise off."""
        p = self.plant.params
        if not (p.sensor__noise_enabled and p.sensor__noise_rms_v > 0):
            return 0.0
        try:
            slope = abs(self.sensor.curve.sensitivity_v_per_k(true_k))
        except ValueError:
            return 0.0
        return (p.sensor__noise_rms_v / slope) ** 2 if slope > 0 else 0.0

    def publish_state(self) -> None:
        tm: dict[str, Any] = self.plant.telemetry()
        tm["time_s"] = self.t_ns / NS_PER_S
        r = self.last_reading
        tm["diode_voltage_v"] = math.nan if r is None else r.voltage_v
        tm["sensor_valid"] = bool(r is not None and r.valid)
        tm["stroke_limited"] = bool(tm["stroke_limited"])  # the drive's over-stroke protection lowered the current
        tm["sensor_fault"] = self.faults.active
        tm["rejected_current_inputs"] = self.rejected_inputs["current"]
        tm["rejected_load_inputs"] = self.rejected_inputs["load"]
        level = DiagnosticStatus.OK if tm["sensor_valid"] else DiagnosticStatus.ERROR
        if self.master is None:
            self.state_pub.publish(state_bytes(NAME, tm, level))
        else:  # serialised and published while the participants work on this time (the ticks announce it)
            self.master.after_ticks(lambda: self.state_pub.publish(state_bytes(NAME, tm, level)),
                                    announce=(self.state_pub,))

    def _on_end(self) -> None:
        self.get_logger().info(f"simulation end reached at t={self.t_ns / NS_PER_S:g} s "
                               f"after {self.master.ticks if self.master else 0} ticks")


def main(args: list[str] | None = None) -> int:
    """Console script ``plant_simulator``."""
    return run_node(PlantSimulatorNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
