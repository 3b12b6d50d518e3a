"""``tctm_gateway`` node: telecommands in, telemetry out, around :class:`cryocooler_ros.tctm.GatewayCore`.

Telecommands (verified by the core: accepted or rejected with a reason, sequence-numbered, counted):

* the service ``~/telecommand`` (``rcl_interfaces/srv/SetParameters``, handled by the gateway itself, not by
  rclpy's parameter server): each request parameter is one TC, its name the TC name and its value the argument
  (any type; ``PARAMETER_NOT_SET`` for a TC without argument). Unknown names, wrong types and NaN reach the
  dispatcher and are counted; each result reads ``#<seq> accepted`` or ``#<seq> rejected: <why>``. This is the
  path of ``cryocooler tc``;
* convenience: valued TCs are also the gateway's parameters of the same name (``ros2 param set /tctm_gateway
  setpoint_k 140.0``). A rejection carries ``#<seq> rejected: <why>``; an accepted TC's reason is dropped by
  rclpy, and a name that is not a declared parameter is refused by rclpy without reaching the gateway;
* discrete TCs are also ``std_srvs/srv/Trigger`` services ``~/noop``, ``~/reset_counters``, ``~/clear_safe``,
  ``~/enter_safe``.

Accepted TCs are forwarded to the controller and the load injector as their parameters; each forward is
confirmed by the target's ``SetParameters`` result (event ``FORWARD_CONFIRMED``: it took effect) or reported
(event ``FORWARD_FAILED`` with the target's reason; retried at the next housekeeping). Housekeeping goes out
every ``1 / tm.rate_hz`` on ``/diagnostics`` and ``/cryocooler/tm/housekeeping``, with typed topics for the
main channels, events on ``/cryocooler/events``. In lock-step simulated time the gateway runs in phase 0, so a
TC due at t reaches the controller before its sample at t, and it feeds samples to the core in time order, so
health and mode logic are deterministic.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.event_handler import PublisherEventCallbacks, QoSPublisherMatchedInfo
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from sensor_msgs.msg import Temperature
from std_msgs.msg import Bool, Float64, String, UInt64
from std_srvs.srv import Trigger

from ..errors import ConfigError
from ..paramspec import ParamSpec
from ..ros.lockstep import Participant
from ..ros.node_base import SpecParameters, run_node
from ..ros.qos import EVENTS, LATCHED, STREAM
from ..schedule import NS_PER_S
from ..tctm.dictionary import load_dictionary
from ..tctm.gateway_core import GatewayCore
from ..tctm.params import GATEWAY_PARAMS
from ..tctm.script import ScriptRunner, load_script
from .common import (
    KELVIN_OFFSET,
    LOCKSTEP_SPEC,
    TOPICS,
    diagnostic_array_bytes,
    format_value,
    parse_state,
    parse_temperature,
    scalar_bytes,
    state_message,
    status_bytes,
)

NAME = "tctm_gateway"

#: Gateway setting (TC name) -> the controller's parameter that carries it.
CONTROLLER_PARAMETERS = {
    "mode": "command.mode", "setpoint_k": "command.setpoint_k", "structure": "structure", "kp": "gains.kp",
    "ki": "gains.ki", "filter_a": "setpoint_filter.a", "open_loop_current_a": "command.open_loop_current_a",
}
#: Load-injector target name -> its parameter.
LOAD_PARAMETERS = {"base_load_w": "load.base_load_w"}
#: Channels with a typed topic of their own under /cryocooler/tm/.
TYPED_CHANNELS = {
    "cold_tip_k": Float64, "setpoint_k": Float64, "filtered_setpoint_k": Float64, "current_a": Float64,
    "power_w": Float64, "stroke_m": Float64, "load_w": Float64, "kp": Float64, "ki": Float64,
    "time_in_band_s": Float64, "mode": String, "controller": String, "health": String, "tc_accepted": UInt64,
    "tc_rejected": UInt64, "safe": Bool,
}
_SEVERITY = {"DIAGNOSTIC": DiagnosticStatus.OK, "ACTIVITY_LO": DiagnosticStatus.OK, "ACTIVITY_HI": DiagnosticStatus.OK,
             "INFO": DiagnosticStatus.OK, "WARNING_LO": DiagnosticStatus.WARN, "WARNING_HI": DiagnosticStatus.WARN,
             "WARN": DiagnosticStatus.WARN, "WARNING": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR,
             "FATAL": DiagnosticStatus.ERROR}
#: The fields of each component state the gateway uses (the rest is not parsed).
_CONTROLLER_KEYS = frozenset({"time_s", "filtered_setpoint_k", "current_a", "saturated", "mode", "structure", "kp",
                              "ki", "filter_a", "setpoint_k"})
_PLANT_KEYS = frozenset({"time_s", "input_power_w", "stroke_m", "current_a", "rejected_current_inputs",
                         "rejected_load_inputs"})
_LOAD_KEYS = frozenset({"time_s", "load_w"})
#: Look-ahead: how many housekeeping ticks the gateway may be behind the plant where no actuator waits for it.
LOOKAHEAD_LAG_TICKS = 8
#: Look-ahead: a script step due this close after the next housekeeping time counts as due at it (float times).
_TICK_SLACK_S = 1e-6
_HEALTH = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR,
           "STALE": DiagnosticStatus.STALE}

NODE_SPECS = (
    ParamSpec("script.file", "str", "", "TC script (YAML) run from t = 0 on the graph's clock ('' = none)",
              read_only=True),
    ParamSpec("mode", "str", "", "telecommand 'mode' (OFF, COOLDOWN, STANDBY, IMAGING, OPEN_LOOP)"),
    ParamSpec("components.stale_s", "float", 5.0, "a component silent this long is reported STALE", "s",
              0.1, 3600.0),
)


class TcTmGatewayNode(Node):
    """Thin adapter around :class:`~cryocooler_ros.tctm.gateway_core.GatewayCore`."""

    SPECS = (*GATEWAY_PARAMS, *NODE_SPECS, LOCKSTEP_SPEC)

    def __init__(self) -> None:
        super().__init__(NAME)
        self.dictionary = load_dictionary()
        valued = [n for n, tc in self.dictionary.telecommands.items() if tc.kind != "none"]
        self.params = SpecParameters(self, self.SPECS,
                                     delegate=self._tc_parameter, delegated=valued)
        core_params = {s.name: self.params[s.name] for s in GATEWAY_PARAMS}
        self.core = GatewayCore(core_params, self.dictionary)
        self.script = None
        if self.params["script.file"]:
            self.script = ScriptRunner(load_script(self.params["script.file"], self.dictionary))
        # Look-ahead in lock-step: time goes on while the gateway works (it feeds the loop only through forwards),
        # except at ticks it asked to block at, where it forwards to the actuators before their phase.
        self.lock = Participant(self, NAME, lockstep=self.params["lockstep"], phase=0, blocking=False,
                                block_request=self._wants_block, lag_ticks=LOOKAHEAD_LAG_TICKS)
        self._buffer: list[tuple[float, int, dict[str, Any]]] = []
        self._seen: dict[str, float] = {}
        self._sent: dict[str, dict[str, Any]] = {"controller": {}, "load_injector": {}}
        self._sent_at_s: dict[str, float] = {}
        self._states: dict[str, tuple[float, dict[str, Any]]] = {}  # latest full state per component
        self._failure: dict[str, str] = {}
        self.lock.subscription(Temperature, TOPICS["temperature"], self.temperature_callback, raw=True)
        # raw: parse_state reads the serialised states directly (no KeyValue objects)
        self.lock.subscription(DiagnosticStatus, TOPICS["controller_state"], self.controller_callback, raw=True)
        self.lock.subscription(DiagnosticStatus, TOPICS["plant_state"], self.plant_callback, raw=True)
        self.lock.subscription(DiagnosticStatus, TOPICS["load_state"], self.load_callback, raw=True)
        self.diag_pub = self.lock.publisher(DiagnosticArray, TOPICS["diagnostics"])
        self.hk_pub = self.lock.publisher(DiagnosticStatus, "/cryocooler/tm/housekeeping")
        self.event_pub = self.lock.publisher(DiagnosticStatus, TOPICS["events"], EVENTS)  # counted: recorded complete
        self._listeners: dict[str, int] = {}  # typed channel -> matched subscriptions (kept by matched events)
        self.typed = {ch: self._typed_publisher(ch, t) for ch, t in TYPED_CHANNELS.items()}
        self._latched: dict[str, bytes | None] = {ch: None for ch, t in TYPED_CHANNELS.items() if t is String}
        self._hk_items = HousekeepingItems()
        for name, tc in self.dictionary.telecommands.items():
            if tc.kind == "none":
                self.create_service(Trigger, f"~/{name}", self._trigger_handler(name))
        self.create_service(SetParameters, "~/telecommand", self.telecommand_callback)
        self._syncing = False
        self.param_clients = {"controller": self.create_client(SetParameters, "/controller/set_parameters"),
                        "load_injector": self.create_client(SetParameters, "/load_injector/set_parameters")}
        self.lock.every(self.core.tm_period_s, self.housekeeping_callback)
        self.get_logger().info(f"gateway up: mode {self.core.mode}, TM every {self.core.tm_period_s:g} s, "
                               f"script: {self.params['script.file'] or 'none'}")

    def _typed_publisher(self, channel: str, msg_type: type) -> Any:
        """The publisher of one typed channel; a matched event updates its subscriber count (no poll per packet)."""
        def matched(info: QoSPublisherMatchedInfo) -> None:
            self._listeners[channel] = info.current_count

        pub = self.create_publisher(msg_type, f"/cryocooler/tm/{channel}", LATCHED if msg_type is String else STREAM,
                                    event_callbacks=PublisherEventCallbacks(matched=matched))
        self._listeners[channel] = pub.get_subscription_count()
        return pub

    # -- telecommands --------------------------------------------------------------------------------------------
    def _tc_parameter(self, name: str, value: Any) -> tuple[bool, str]:
        if self._syncing:  # our own update of the parameter after a TC through ~/telecommand
            return True, "synchronised"
        return self.submit(name, value)

    def telecommand_callback(self, request: SetParameters.Request,
                             response: SetParameters.Response) -> SetParameters.Response:
        """``~/telecommand``: one TC per request parameter, in order, each verified and counted."""
        for p in request.parameters:
            value = _python_value(p.value)
            ok, reason = self.submit(p.name, value)
            response.results.append(SetParametersResult(successful=ok, reason=reason))
            if ok and value is not None and self.has_parameter(p.name):
                self._sync_parameter(p.name)
        return response

    def _sync_parameter(self, name: str) -> None:
        """Keep the parameter of a valued TC equal to the accepted setting (``ros2 param get`` shows it)."""
        value = self.core.mode if name == "mode" else self.core.settings.get(name)
        if value is None:
            return
        self._syncing = True
        try:
            self.set_parameters([Parameter(name, value=value)])
        finally:
            self._syncing = False

    def _trigger_handler(self, name: str):
        def handler(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            response.success, response.message = self.submit(name, None)
            return response
        return handler

    def submit(self, name: str, value: Any) -> tuple[bool, str]:
        """Verify and execute one TC; forward what changed; publish events. Returns (accepted, reason)."""
        result = self.core.submit_tc(name, value, self.lock.time_s())
        self._after_change()
        text = f"#{result.sequence} accepted" if result.accepted else f"#{result.sequence} rejected: {result.reason}"
        if result.accepted and result.reason:
            text += f": {result.reason}"
        return result.accepted, text

    def _after_change(self) -> None:
        self._forward()
        self._publish_events()

    def _unsent(self) -> dict[str, dict[str, Any]]:
        """Per target node, the parameters whose commanded value it has not been sent (or not confirmed)."""
        targets = {"controller": {CONTROLLER_PARAMETERS[k]: v for k, v in self.core.controller_targets().items()},
                   "load_injector": {LOAD_PARAMETERS.get(k, k): v
                                     for k, v in self.core.load_injector_targets().items()}}
        return {node: {k: v for k, v in values.items() if self._sent[node].get(k) != v}
                for node, values in targets.items()}

    def _wants_block(self) -> bool:
        """Look-ahead: must the next lock-step tick block (something to forward, or a script TC that may be due)?"""
        if any(self._unsent().values()):
            return True
        if self.script is None:
            return False
        return self.script.may_send_by(self.lock.time_s() + self.core.tm_period_s + _TICK_SLACK_S)

    def _forward(self) -> None:
        if self.lock.in_tick and not self.lock.tick_blocks:
            return  # a look-ahead tick nobody waits for: the next tick blocks (_wants_block) and forwards then
        for node, changed in self._unsent().items():
            if not changed:
                continue
            client = self.param_clients[node]
            if not client.service_is_ready():
                self.get_logger().warning(f"{node} not reachable; will retry: {changed}", throttle_duration_sec=5)
                continue
            self._sent[node].update(changed)
            self._sent_at_s[node] = self.lock.time_s()
            req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in changed.items()])
            self.lock.hold()
            future = client.call_async(req)
            future.add_done_callback(lambda f, node=node, changed=changed: self._forwarded(f, node, changed))

    def _forwarded(self, future: Any, node: str, changed: dict[str, Any]) -> None:
        try:
            results = future.result().results
            failed = [f"{k}: {r.reason}" for k, r in zip(changed, results, strict=True) if not r.successful]
        except Exception as exc:  # a lost peer is reported, never fatal
            failed = [str(exc)]
        if failed:
            for k in changed:
                self._sent[node].pop(k, None)
            reason = "; ".join(failed)
            if self._failure.get(node) != reason:  # retried every housekeeping packet: report a new failure once
                self._dictionary_event("FORWARD_FAILED", {"node": node, "reason": reason})
            self._failure[node] = reason
        else:
            self._failure.pop(node, None)
            shown = ", ".join(f"{k}={v}" for k, v in changed.items())
            self._dictionary_event("FORWARD_CONFIRMED", {"node": node, "parameters": shown})
        self.lock.release()

    # -- telemetry in ----------------------------------------------------------------------------------------
    def _sample(self, t_s: float, order: int, values: dict[str, Any], source: str,
                state: dict[str, Any] | None = None) -> None:
        """Queue (lock-step: fed in time order at the next housekeeping) or feed one sample of ``source``."""
        self._seen[source] = t_s
        if self.lock.lockstep:
            self._buffer.append((t_s, order, values, source, state))
        else:
            self._feed(t_s, values, source, state)

    def _feed(self, t_s: float, values: dict[str, Any], source: str = "", state: dict[str, Any] | None = None
              ) -> None:
        if state is not None:
            self._states[source] = (t_s, state)
        try:
            self.core.on_sample(t_s, values)
        except ConfigError as exc:  # a programming error in the mapping; report, never crash
            self.get_logger().error(str(exc))

    def temperature_callback(self, msg: bytes) -> None:
        stamp_ns, celsius = parse_temperature(msg)  # raw subscription: the serialised sensor_msgs/Temperature
        t = stamp_ns // NS_PER_S + (stamp_ns % NS_PER_S) * 1e-9  # as sec + nanosec * 1e-9 from the header
        k = celsius + KELVIN_OFFSET
        self._sample(t, 0, {"cold_tip_k": k, "sensor_valid": math.isfinite(k)}, "plant_simulator")

    def controller_callback(self, msg: DiagnosticStatus) -> None:
        s = parse_state(msg, _CONTROLLER_KEYS)
        values = {"filtered_setpoint_k": s.get("filtered_setpoint_k"), "current_a": s.get("current_a"),
                  "saturated": s.get("saturated")}
        self._sample(float(s.get("time_s", self.lock.time_s())), 1, values, "controller", s)

    def plant_callback(self, msg: DiagnosticStatus) -> None:
        s = parse_state(msg, _PLANT_KEYS)
        self._sample(float(s.get("time_s", self.lock.time_s())), 2,
                     {"power_w": s.get("input_power_w"), "stroke_m": s.get("stroke_m"),
                      "drive_current_a": s.get("current_a")}, "plant_simulator", s)

    def load_callback(self, msg: DiagnosticStatus) -> None:
        s = parse_state(msg, _LOAD_KEYS)
        self._sample(float(s.get("time_s", self.lock.time_s())), 3, {"load_w": s.get("load_w")}, "load_injector")

    # -- periodic ------------------------------------------------------------------------------------------------
    def _drain(self, t_s: float) -> None:
        self._buffer.sort(key=lambda item: (item[0], item[1]))
        due = [b for b in self._buffer if b[0] <= t_s + 1e-9]
        self._buffer = [b for b in self._buffer if b[0] > t_s + 1e-9]
        for t, _, values, source, state in due:
            self._feed(t, values, source, state)

    def _check_controller_applied(self) -> None:
        """Re-send what the controller reports differently from what was forwarded (e.g. after a restart).

        Only a state computed after the last forward counts, so a forward still on its way is not repeated.
        """
        if "controller" not in self._states:
            return
        t, state = self._states["controller"]
        if t < self._sent_at_s.get("controller", math.inf):
            return
        sent = self._sent["controller"]
        reported = {"command.mode": state.get("mode"), "structure": state.get("structure"),
                    "gains.kp": state.get("kp"), "gains.ki": state.get("ki"),
                    "setpoint_filter.a": state.get("filter_a"), "command.setpoint_k": state.get("setpoint_k")}
        stale = [k for k, v in reported.items() if k in sent and not _same(sent[k], v)]
        for k in stale:
            sent.pop(k)
        if stale:
            self.get_logger().warning(f"controller reports {', '.join(stale)} unlike commanded; re-sending")

    def housekeeping_callback(self, t_s: float) -> None:
        self._drain(t_s)
        self._check_controller_applied()
        packet = self.core.housekeeping(t_s)
        if self.script is not None and not self.script.done:
            self._run_script(t_s, packet)
        packet = dict(packet)
        packet["components"] = self._components(t_s)
        plant = self._states.get("plant_simulator", (0.0, {}))[1]
        for key in ("rejected_current_inputs", "rejected_load_inputs"):  # hostile inputs the plant refused
            packet[f"plant_{key}"] = int(plant.get(key, 0) or 0)
        # Telemetry nobody in the loop reads: built and published just after the lock-step ack (counted all the
        # same), so it overlaps with the next step.
        self.lock.after_ack(lambda: self._publish_housekeeping(packet), announce=(self.diag_pub, self.hk_pub))
        self._after_change()

    def _publish_housekeeping(self, packet: dict[str, Any]) -> None:
        level = _HEALTH.get(packet["health"], DiagnosticStatus.WARN)
        items = self._hk_items(packet)
        name, message, hw = "cryocooler/housekeeping", f"mode {packet['mode']}", "stirling_cryocooler"
        # Serialised by hand (one KeyValue object per channel costs more than the rest of the packet).
        status = status_bytes(name, items, level, message, hw)
        texts = dict(items)
        self.diag_pub.publish(diagnostics_bytes(texts, status))
        self.hk_pub.publish(status)
        # A typed channel goes out when someone listens (the recorder writes them from the packet itself); a
        # latched one also whenever its value changes, so a late subscriber still gets the current value.
        latched, listeners = self._latched, self._listeners
        for ch, pub in self.typed.items():
            if ch in latched:
                data = typed_channel_message(texts, ch)
                if latched[ch] != data or listeners[ch]:
                    latched[ch] = data
                    pub.publish(data)
            elif listeners[ch]:
                pub.publish(typed_channel_message(texts, ch))

    def _components(self, t_s: float) -> str:
        stale = self.params["components.stale_s"]
        parts = []
        for name in ("plant_simulator", "controller", "load_injector"):
            last = self._seen.get(name)
            parts.append(f"{name}:{'OK' if last is not None and t_s - last <= stale else 'STALE'}")
        return ",".join(parts)

    def _run_script(self, t_s: float, packet: dict[str, Any]) -> None:
        assert self.script is not None
        while True:
            actions = self.script.step(t_s, packet)
            sent = False
            for action in actions:
                if action.kind == "tc":
                    _, text = self.submit(action.command, action.value)
                    for follow in self.script.report(self.core.dispatcher.last, t_s):
                        self.get_logger().info(f"script t={t_s:g} s: {follow.kind}: {follow.message}")
                    self.get_logger().info(f"script t={t_s:g} s: {action.message}: {text}")
                    sent = True
                else:
                    self.get_logger().info(f"script t={t_s:g} s: {action.kind}: {action.message}")
            if not sent or self.script.done:
                return

    # -- events --------------------------------------------------------------------------------------------------
    def _publish_events(self) -> None:
        for ev in self.core.pop_events():
            self._emit(ev.name, ev.severity, ev.message, ev.time_s, ev.fields)

    def _dictionary_event(self, name: str, fields: dict[str, Any]) -> None:
        ev = self.dictionary.event(name)
        self._emit(name, ev.severity, ev.render(fields), self.lock.time_s(), fields)

    def _emit(self, name: str, severity: str, message: str, t_s: float, fields: Any) -> None:
        level = _SEVERITY.get(severity.upper(), DiagnosticStatus.WARN)
        values = {"severity": severity, "time_s": t_s, **{k: ("" if v is None else v) for k, v in fields.items()}}
        self.event_pub.publish(state_message(name, values, level, message))
        if level == DiagnosticStatus.OK:
            self.get_logger().info(f"event {name} [{severity}]: {message}")
        else:
            self.get_logger().warning(f"event {name} [{severity}]: {message}")


def housekeeping_items(packet: dict[str, Any]) -> list[tuple[str, str]]:
    """The housekeeping packet as the ``(key, text)`` items of its ``DiagnosticStatus`` (None as '')."""
    return [(k, "" if v is None else format_value(v)) for k, v in packet.items()]


class HousekeepingItems:
    """:func:`housekeeping_items` for a stream of packets: a channel whose value is the very object it was in the
    previous packet (the settings, most states) keeps its text. The values are immutable (numbers, str, None)."""

    def __init__(self) -> None:
        self._last: dict[str, tuple[Any, tuple[str, str]]] = {}  # channel -> (value, its item)

    def __call__(self, packet: dict[str, Any]) -> list[tuple[str, str]]:
        last = self._last
        items = []
        append = items.append
        for k, v in packet.items():
            cached = last.get(k)
            if cached is None or cached[0] is not v:
                cached = last[k] = (v, (k, "" if v is None else format_value(v)))
            append(cached[1])
        return items


def _typed_value(msg_type: type, text: str) -> Any:
    if msg_type is String:
        return text
    if text == "true" or text == "false":
        return (1.0 if text == "true" else 0.0) if msg_type is Float64 else int(text == "true")
    if msg_type is Float64:
        try:
            return float(text) if text else math.nan
        except ValueError:
            return math.nan
    try:
        number = int(text) if text else 0
    except ValueError:
        try:
            number = int(float(text))
        except (ValueError, OverflowError):  # not a number, nan or inf: an integer channel cannot carry it
            number = 0
    return bool(number) if msg_type is Bool else number


def typed_channel_message(items: dict[str, str], channel: str) -> bytes:
    """One typed channel's message (CDR, ``/cryocooler/tm/<channel>``) from the housekeeping packet's text items.

    One function for the gateway, which publishes it, and the recorder, which writes it into the recording from the
    housekeeping packet it received instead of subscribing to 16 more topics (a typed channel is a projection of the
    packet, so the recorded bytes are the published ones). A missing channel is NaN, 0, '' or false.
    """
    msg_type = TYPED_CHANNELS[channel]
    return scalar_bytes(msg_type, _typed_value(msg_type, items.get(channel, "")))


def diagnostics_bytes(items: dict[str, str], status: bytes) -> bytes:
    """The ``/diagnostics`` message (CDR ``DiagnosticArray``) of a housekeeping packet: its status, stamped with the
    packet's ``time_s``. One function for the gateway and the recorder, which writes it from the packet it received
    (as the typed channels), so the recorded bytes are the published ones."""
    return diagnostic_array_bytes(round(float(items.get("time_s") or 0.0) * NS_PER_S), status)


def _python_value(value: Any) -> Any:
    """A ``ParameterValue`` as the Python value the dispatcher judges (``None`` when not set)."""
    if value.type == ParameterType.PARAMETER_NOT_SET:
        return None
    try:
        out = parameter_value_to_python(value)
    except Exception:  # an unknown type code: let the dispatcher reject it as a wrong type
        return f"<parameter type {value.type}>"
    return list(out) if not isinstance(out, (str, bytes)) and hasattr(out, "__len__") else out


def _same(sent: Any, reported: Any) -> bool:
    """A forwarded value and the value the controller reports, equal (floats to 1e-9)."""
    if isinstance(sent, float) and isinstance(reported, float):
        return math.isclose(sent, reported, rel_tol=1e-9, abs_tol=1e-12)
    return sent == reported


def main(args: list[str] | None = None) -> int:
    """Console script ``tctm_gateway``."""
    return run_node(TcTmGatewayNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
