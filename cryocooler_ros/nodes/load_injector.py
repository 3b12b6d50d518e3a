"""``load_injector`` node: detector heat-load profiles of :mod:`cryocooler_ros.load` on ROS topics.

Publishes the total detector load (W) the plant adds to Q_ab and the injector's state. In real time the load is
published every ``publish.period_s``; in lock-step simulated time at every change of the profile (edges land
exactly on their time) and every ``publish.state_period_s``.

Commands (refused with a reason, nothing changed, when the core rejects them):

* parameter ``command.profile``: set to a profile name to start it ('' stops, back to the base load);
* service ``~/start_profile`` (``rcl_interfaces/srv/SetParameters`` used as a typed command): argument ``name``
  (string), e.g. ``{parameters: [{name: name, value: {type: 4, string_value: table2_pulse_330mw}}]}``;
* service ``~/pulse`` (same type): arguments ``amplitude_w`` and ``width_s`` (doubles): one pulse now;
* service ``~/trigger_pulse`` (``std_srvs/Trigger``): one pulse of ``pulse.amplitude_w`` for ``pulse.width_s``;
* service ``~/stop`` (``std_srvs/Trigger``): back to the base load.

The typed services answer with one ``SetParametersResult`` (``successful``, ``reason``).
"""

from __future__ import annotations

import copy
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ..errors import ConfigError, RangeError
from ..load.injector import LoadInjectorCore, resolve_profile_dir
from ..load.params import LOAD_PARAMS
from ..load.profiles import load_profile_dir
from ..paramspec import ParamSpec
from ..ros.lockstep import Participant
from ..ros.node_base import SpecParameters, run_node
from ..schedule import to_ns
from .common import LOCKSTEP_SPEC, TOPICS, state_bytes

NAME = "load_injector"

COMMAND_SPECS = (
    ParamSpec("command.profile", "str", "", "profile to run now ('' = base load only)"),
    ParamSpec("pulse.amplitude_w", "float", 0.5, "amplitude of a pulse fired by ~/trigger_pulse", "W", 0.0, 10.0),
    ParamSpec("pulse.width_s", "float", 45.0, "width of a pulse fired by ~/trigger_pulse", "s", 0.0, 86400.0),
    ParamSpec("lockstep_heartbeat_s", "float", 4.8, "lock-step: period of the state topic between changes (a "
              "heartbeat for the gateway's component health, at most its components.stale_s; 4.8 s = 4 controller "
              "periods, so the heartbeat shares the controller's ticks instead of costing a round trip of its own)",
              "s", 0.1, 3600.0, read_only=True),
    ParamSpec("schedule.times_s", "float_array", [], "scenario: times at which to start schedule.profiles", "s",
              0.0, 1e9, read_only=True),
    ParamSpec("schedule.profiles", "str_array", [], "scenario: profile started at each of schedule.times_s",
              read_only=True),
)


class LoadInjectorNode(Node):
    """Thin adapter around :class:`~cryocooler_ros.load.injector.LoadInjectorCore`."""

    SPECS = (*LOAD_PARAMS, *COMMAND_SPECS, LOCKSTEP_SPEC)

    def __init__(self) -> None:
        super().__init__(NAME)
        self.params = SpecParameters(self, self.SPECS,
                                     cross_check=self._cross_check, on_change=self._on_change)
        core_params = {s.name: self.params[s.name] for s in LOAD_PARAMS}
        profiles = load_profile_dir(resolve_profile_dir(core_params["profiles.directory"]))
        self.lock = Participant(self, NAME, lockstep=self.params["lockstep"], phase=1)
        t0 = self.lock.time_s()  # profiles start now on the node's clock (0 in simulated time)
        self.core = LoadInjectorCore(core_params, profiles, t0)
        self.load_pub = self.lock.publisher(Float64, TOPICS["load"])
        self.state_pub = self.lock.publisher(DiagnosticStatus, TOPICS["load_state"])
        if self.params["command.profile"]:
            self.core.start_profile(self.params["command.profile"], t0)
        self._events = sorted(zip((to_ns(t) for t in self.params["schedule.times_s"]),
                                  self.params["schedule.profiles"], strict=True))
        self.create_service(SetParameters, "~/start_profile", self.start_profile_callback)
        self.create_service(SetParameters, "~/pulse", self.pulse_callback)
        self.create_service(Trigger, "~/trigger_pulse", self.trigger_pulse_callback)
        self.create_service(Trigger, "~/stop", self.stop_callback)
        if self.lock.lockstep:
            self.lock.add_wake_source(self._next_event_ns, self._run_events)
            # Lock-step: load and state go out at t = 0 and at every change (edges land exactly on their time),
            # plus a slow heartbeat state: a state every publish.state_period_s would cost a tick round trip each.
            self.lock.add_wake_source(self._next_change_ns, self.publish_all)
            self.lock.add_wake_source(lambda t_ns: 0 if t_ns < 0 else None, self.publish_all)
            self.lock.every(self.params["lockstep_heartbeat_s"], self.publish_state)
        else:
            self.lock.every(self.core.publish_period_s, lambda t: (self._realtime_events(), self.publish_load(t)))
            self.lock.every(self.core.state_period_s, self.publish_state)
        self.get_logger().info(f"load injector up: base {self.core.base_load_w:g} W, "
                               f"profiles: {', '.join(self.core.profile_names)}")

    # -- commands ---------------------------------------------------------------------------------------
    def _cross_check(self, c: dict[str, Any]) -> None:
        known = self._profile_names(c["profiles.directory"])
        if len(c["schedule.times_s"]) != len(c["schedule.profiles"]):
            raise ConfigError("schedule.times_s and schedule.profiles must have the same length")
        for name in [*c["schedule.profiles"], c["command.profile"]]:
            if name and name not in known:
                raise ConfigError(f"profile {name!r} is unknown; known: {', '.join(known)}")
        core = getattr(self, "core", None)
        if core is not None:  # run time: a dry run on a copy, so the core's refusal is the parameter's refusal
            trial = copy.deepcopy(core)
            t = self.lock.time_s()
            if c["load.base_load_w"] != self.params["load.base_load_w"]:
                trial.set_base_load(c["load.base_load_w"])
            if c["command.profile"] != self.params["command.profile"] and c["command.profile"]:
                trial.start_profile(c["command.profile"], t)

    def _profile_names(self, directory: str) -> tuple[str, ...]:
        core = getattr(self, "core", None)
        if core is not None:
            return core.profile_names
        return tuple(sorted(load_profile_dir(resolve_profile_dir(directory))))

    def _on_change(self, changed: dict[str, Any]) -> None:
        if "load.base_load_w" in changed:
            self.core.set_base_load(changed["load.base_load_w"])
            self._changed()
        if "command.profile" in changed:
            t = self.lock.time_s()
            if changed["command.profile"]:
                self.core.start_profile(changed["command.profile"], t)
            else:
                self.core.stop(t)
            self._changed()

    @staticmethod
    def _arguments(request: SetParameters.Request, names: set[str]) -> dict[str, Any]:
        args = {p.name: parameter_value_to_python(p.value) for p in request.parameters}
        unknown, missing = sorted(set(args) - names), sorted(names - set(args))
        if unknown or missing:
            raise ConfigError(f"arguments: expected {', '.join(sorted(names))}"
                              + (f"; unknown {', '.join(unknown)}" if unknown else "")
                              + (f"; missing {', '.join(missing)}" if missing else ""))
        return args

    def _answer(self, response: SetParameters.Response, action) -> SetParameters.Response:
        try:
            text = action()
        except (RangeError, ConfigError, TypeError) as exc:
            response.results = [SetParametersResult(successful=False, reason=str(exc))]
            return response
        self._changed()
        response.results = [SetParametersResult(successful=True, reason=text)]
        return response

    def start_profile_callback(self, request: SetParameters.Request,
                               response: SetParameters.Response) -> SetParameters.Response:
        def action() -> str:
            name = self._arguments(request, {"name"})["name"]
            if not isinstance(name, str):
                raise ConfigError(f"name: expected a profile name, got {name!r}")
            self.core.start_profile(name, self.lock.time_s())
            return f"profile {name} started"
        return self._answer(response, action)

    def pulse_callback(self, request: SetParameters.Request,
                       response: SetParameters.Response) -> SetParameters.Response:
        def action() -> str:
            args = self._arguments(request, {"amplitude_w", "width_s"})
            self.core.trigger_pulse(args["amplitude_w"], args["width_s"], self.lock.time_s())
            return f"pulse {args['amplitude_w']:g} W for {args['width_s']:g} s started"
        return self._answer(response, action)

    def trigger_pulse_callback(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        amp, width = self.params["pulse.amplitude_w"], self.params["pulse.width_s"]
        try:
            self.core.trigger_pulse(amp, width, self.lock.time_s())
        except (RangeError, ConfigError) as exc:
            response.success, response.message = False, str(exc)
            return response
        self._changed()
        response.success, response.message = True, f"pulse {amp:g} W for {width:g} s started"
        return response

    def stop_callback(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.core.stop(self.lock.time_s())
        self._changed()
        response.success, response.message = True, f"back to base load {self.core.base_load_w:g} W"
        return response

    def _changed(self) -> None:
        if self.lock.lockstep:
            self.lock.notify_wake_changed()
        else:
            self.publish_all(self.lock.time_s())

    # -- scenario schedule ----------------------------------------------------------------------------------
    def _next_event_ns(self, t_ns: int) -> int | None:
        return next((t for t, _ in self._events if t > t_ns), None)

    def _run_events(self, t_s: float) -> None:
        t_ns = to_ns(t_s)
        for when, name in self._events:
            if when == t_ns:
                self.core.start_profile(name, t_s)
                self.get_logger().info(f"t={t_s:g} s: profile {name} started")
        self.publish_all(t_s)

    def _realtime_events(self) -> None:
        t_ns = to_ns(self.lock.time_s())
        while self._events and self._events[0][0] <= t_ns:
            _, name = self._events.pop(0)
            self.core.start_profile(name, t_ns / 1e9)

    # -- publishing -------------------------------------------------------------------------------------------
    def _next_change_ns(self, t_ns: int) -> int | None:
        t_s = t_ns / 1e9
        nxt = self.core.next_change_s(t_s)
        if nxt is None:
            return None
        n = to_ns(nxt)
        return n if n > t_ns else t_ns + to_ns(self.core.publish_period_s)

    def publish_load(self, t_s: float) -> None:
        self.load_pub.publish(Float64(data=self.core.load_w(t_s)))

    def publish_state(self, t_s: float) -> None:
        st = self.core.state(t_s)
        st = {k: ("" if v is None else v) for k, v in st.items()}
        st["time_s"] = t_s
        self.state_pub.publish(state_bytes(NAME, st))

    def publish_all(self, t_s: float) -> None:
        self.publish_load(t_s)
        self.publish_state(t_s)


def main(args: list[str] | None = None) -> int:
    """Console script ``load_injector``."""
    return run_node(LoadInjectorNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
