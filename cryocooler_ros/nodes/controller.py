"""``controller`` node: the digital PI (1-DOF/2-DOF) of :mod:`cryocooler_ros.control` on ROS topics.

Subscribes to the diode temperature, publishes the motor current command and its internal state every sample
period (node clock, or lock-step ticks). What the gateway commands arrives as parameters (``command.mode``,
``command.setpoint_k``, ``command.open_loop_current_a``, ``structure``, ``gains.kp``, ``gains.ki``,
``setpoint_filter.a``): validated in the on-set callback, refused with a reason, applied bumplessly.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from ..control.controller import CryoController
from ..control.params import CONTROLLER_PARAMS, MODES, ControllerConfig
from ..errors import RangeError
from ..paramspec import ParamSpec
from ..ros.lockstep import Participant
from ..ros.node_base import SpecParameters, run_node
from .common import KELVIN_OFFSET, LOCKSTEP_SPEC, TOPICS, parse_temperature, scalar_bytes, state_bytes

NAME = "controller"

COMMAND_SPECS = (
    ParamSpec("command.mode", "str", "", "run-time mode commanded by the gateway ('' = startup.mode)",
              choices=("", *MODES)),
    ParamSpec("command.setpoint_k", "float", 0.0, "run-time set-point commanded by the gateway (0 = "
              "startup.setpoint_k)", "K", 0.0, 1000.0),
    ParamSpec("command.open_loop_current_a", "float", -1.0, "run-time open-loop current (-1 = startup.current_a)",
              "A", -1.0, 10.0),
)


class ControllerNode(Node):
    """Thin adapter: the core :class:`CryoController` does every computation."""

    SPECS = (*CONTROLLER_PARAMS, *COMMAND_SPECS, LOCKSTEP_SPEC)

    def __init__(self) -> None:
        super().__init__(NAME)
        self.params = SpecParameters(self, self.SPECS,
                                     cross_check=self._cross_check, on_change=self._on_change)
        core_params = {s.name: self.params[s.name] for s in CONTROLLER_PARAMS}
        self.core = CryoController(ControllerConfig.from_params(core_params))
        self._apply_commands({s.name: self.params[s.name] for s in COMMAND_SPECS})
        self.lock = Participant(self, NAME, lockstep=self.params["lockstep"], phase=1)
        self._latest_k: float | None = None
        self._fresh = False
        self.rejected_samples = 0
        self.lock.subscription(Temperature, TOPICS["temperature"], self.temperature_callback, raw=True)
        self.cmd_pub = self.lock.publisher(Float64, TOPICS["current_cmd"])
        self.state_pub = self.lock.publisher(DiagnosticStatus, TOPICS["controller_state"])
        self.lock.every(self.core.sample_period_s, self.sample_callback)
        self.get_logger().info(
            f"controller up: Ts={self.core.sample_period_s:g} s, structure={self.core.structure.value}, "
            f"mode={self.core.mode.value}, lockstep={self.lock.lockstep}")

    # -- parameters ------------------------------------------------------------------------------------
    def _cross_check(self, c: dict[str, Any]) -> None:
        sp = c["command.setpoint_k"]
        if sp and not c["setpoint.min_k"] <= sp <= c["setpoint.max_k"]:
            raise RangeError(f"command.setpoint_k: {sp:g} K is outside [{c['setpoint.min_k']:g}, "
                             f"{c['setpoint.max_k']:g}] K")
        cur = c["command.open_loop_current_a"]
        if cur >= 0 and not c["drive.current_min_a"] <= cur <= c["drive.current_max_a"]:
            raise RangeError(f"command.open_loop_current_a: {cur:g} A is outside the drive limits "
                             f"[{c['drive.current_min_a']:g}, {c['drive.current_max_a']:g}] A")

    def _on_change(self, changed: dict[str, Any]) -> None:
        if "structure" in changed:
            self.core.set_structure(changed["structure"])
        if "gains.kp" in changed or "gains.ki" in changed:
            self.core.set_gains(kp=changed.get("gains.kp"), ki=changed.get("gains.ki"))
        if "setpoint_filter.a" in changed:
            self.core.set_filter_a(changed["setpoint_filter.a"])
        if "antiwindup.strategy" in changed or "antiwindup.tracking_time_s" in changed:
            self.core.set_antiwindup(self.params["antiwindup.strategy"], self.params["antiwindup.tracking_time_s"])
        self._apply_commands({k: v for k, v in changed.items() if k.startswith("command.")})

    def _apply_commands(self, cmd: dict[str, Any]) -> None:
        if cmd.get("command.setpoint_k"):
            self.core.set_setpoint(cmd["command.setpoint_k"])
        mode = cmd.get("command.mode")
        current = cmd.get("command.open_loop_current_a", -1.0)
        if mode == "off":
            self.core.set_off()
        elif mode == "open_loop":
            self.core.set_open_loop(current if current >= 0 else None)
        elif mode == "closed_loop" and self.core.mode.value != "closed_loop":
            self.core.set_closed_loop()
        elif current >= 0 and self.core.mode.value == "open_loop" and not mode:
            self.core.set_open_loop(current)

    # -- data --------------------------------------------------------------------------------------------
    def temperature_callback(self, msg: bytes) -> None:
        """Keep the newest sample; a non-finite or implausible one (outside ``sensor.min_k..max_k``) is counted in
        ``rejected_samples`` and replaced by "no sample", so it never reaches the integrator. ``msg``: the
        serialised ``sensor_msgs/Temperature`` (raw subscription)."""
        t_k = parse_temperature(msg)[1] + KELVIN_OFFSET
        if math.isfinite(t_k) and self.core.config.sensor_min_k <= t_k <= self.core.config.sensor_max_k:
            self._latest_k = t_k
        else:
            self._latest_k = None
            self.rejected_samples += 1
        self._fresh = True

    def sample_callback(self, t_s: float) -> None:
        measurement = self._latest_k if self._fresh else None
        self._fresh = False
        current_a = self.core.update(measurement)
        self.cmd_pub.publish(scalar_bytes(Float64, float(current_a)))
        state = self.core.state()
        state["rejected_samples"] = self.rejected_samples
        state["time_s"] = t_s
        # The state is telemetry nobody in the loop waits for: serialised and published after the ack.
        self.lock.after_ack(lambda: self._publish_state(state), announce=(self.state_pub,))

    def _publish_state(self, state: dict[str, Any]) -> None:
        level = DiagnosticStatus.WARN if state["stale"] or state["saturated"] else DiagnosticStatus.OK
        self.state_pub.publish(state_bytes(NAME, state, level, "stale input" if state["stale"] else ""))


def main(args: list[str] | None = None) -> int:
    """Console script ``controller``."""
    return run_node(ControllerNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
