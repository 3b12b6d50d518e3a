"""The ``tctm_gateway`` with the ``controller`` and the ``load_injector`` running, in real time (issue 5).

A stand-in sensor in the test process publishes the cold-tip temperature (``sensor_msgs/Temperature``, deg C).
Every TC goes through the gateway's ``~/telecommand`` service (as ``cryocooler tc`` does); its effect is observed
on the nodes' topics, bad TCs are rejected with a reason and change nothing, counters are exact in TM, and health
checks trip after their persistence, go SAFE when configured, and recover (events on ``/cryocooler/events``).
"""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from cryocooler_ros.cli.tc import send_tc
from cryocooler_ros.config import config_path
from cryocooler_ros.nodes.common import KELVIN_OFFSET, TOPICS, parse_state
from cryocooler_ros.ros.client import GraphClient
from cryocooler_ros.ros.qos import EVENTS
from cryocooler_ros.tctm.dictionary import load_dictionary

pytestmark = [pytest.mark.ros, pytest.mark.slow]

D = load_dictionary()
WAIT_S = 15.0
SENSOR_PERIOD_S = 0.05
WARM_K = 150.0  # above the imaging set-point (140 K) by more than the hand-over band: no automatic hand-over
HOT_K = 185.0  # above cold_tip_high_limit_k (180 K)
PERSISTENCE = 3
CONTROLLER = {"sample_period_s": 0.1}
LOAD = {"publish.period_s": 0.1, "publish.state_period_s": 0.1}
GATEWAY = {"tm.rate_hz": 5.0, "health.cold_tip_high.persistence": PERSISTENCE, "health.cold_tip_high.action": "safe",
           "health.sensor.persistence": PERSISTENCE, "health.recovery_persistence": PERSISTENCE}


class Graph:
    """The test's view of the graph: a stand-in sensor, recorders of every topic of interest, TCs."""

    def __init__(self) -> None:
        self.client = c = GraphClient("test_gateway")
        self.temp_k: float | None = WARM_K
        self.sensor = c.node.create_publisher(Temperature, TOPICS["temperature"], 10)
        c.node.create_timer(SENSOR_PERIOD_S, self._tick)
        self.hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
        self.events = c.subscribe(DiagnosticStatus, TOPICS["events"], EVENTS)
        self.ctl = c.subscribe(DiagnosticStatus, TOPICS["controller_state"])
        self.current = c.subscribe(Float64, TOPICS["current_cmd"])
        self.load = c.subscribe(Float64, TOPICS["load"])

    def _tick(self) -> None:
        if self.temp_k is not None:
            self.publish(self.temp_k)

    def publish(self, temp_k: float) -> None:
        msg = Temperature(temperature=temp_k - KELVIN_OFFSET)
        msg.header.stamp = self.client.node.get_clock().now().to_msg()
        self.sensor.publish(msg)

    def tc(self, name: str, value=None) -> dict:
        return send_tc(self.client, D, name, value, timeout_s=WAIT_S)

    def until(self, predicate, what: str, timeout_s: float = WAIT_S) -> None:
        assert self.client.spin_until(predicate, timeout_s), what

    def packet(self, after_tc: int = 0) -> dict:
        """The newest housekeeping packet that already counts TC ``after_tc``."""
        def fresh() -> bool:
            return bool(self.hk) and parse_state(self.hk[-1])["tc_sequence"] >= after_tc
        self.until(fresh, f"housekeeping after TC #{after_tc}")
        n = len(self.hk)
        self.until(lambda: len(self.hk) > n, "next housekeeping packet")  # one more: the newest state
        return {k: (None if v == "" else v) for k, v in parse_state(self.hk[-1]).items()}

    def controller(self, **want) -> dict:
        def ok() -> bool:
            if not self.ctl:
                return False
            s = parse_state(self.ctl[-1])
            return all(s.get(k) == v for k, v in want.items())
        self.until(ok, f"controller state {want}; last {parse_state(self.ctl[-1]) if self.ctl else None}")
        return parse_state(self.ctl[-1])

    def event_names(self, start: int = 0) -> list[str]:
        return [e.name for e in self.events[start:]]

    def wait_event(self, name: str, start: int, **fields) -> dict:
        def found() -> dict | None:
            for e in self.events[start:]:
                v = parse_state(e)
                if e.name == name and all(v.get(k) == x for k, x in fields.items()):
                    return {"message": e.message, **v}
            return None
        self.until(lambda: found() is not None, f"event {name} {fields}; got {self.event_names(start)}")
        return found()


@pytest.fixture
def graph(ros_nodes):
    def start(controller=None, gateway=None) -> Graph:
        ros_nodes("controller", "controller", config_path("controller.yaml"), {**CONTROLLER, **(controller or {})})
        ros_nodes("load_injector", "load_injector", config_path("load_injector.yaml"), LOAD)
        ros_nodes("tctm_gateway", "tctm_gateway", config_path("tctm_gateway.yaml"), {**GATEWAY, **(gateway or {})})
        g = Graph()
        made.append(g)
        g.until(lambda: len(g.hk) > 2 and bool(g.ctl) and bool(g.load), "graph output")
        return g

    made: list[Graph] = []
    yield start
    for g in made:
        g.client.close()


def _accept(g: Graph, expect: dict, name: str, value=None) -> dict:
    res = g.tc(name, value)
    expect["seq"] += 1
    expect["accepted"] += 1
    assert res["accepted"], res
    assert res["sequence"] == expect["seq"] and res["reason"].startswith(f"#{expect['seq']} accepted"), res
    return res


def test_every_tc_takes_effect_and_bad_ones_change_nothing(graph):
    g = graph()
    exp = {"seq": 0, "accepted": 0}
    ev0 = len(g.events)
    _accept(g, exp, "noop")
    _accept(g, exp, "kp", 12.5)
    g.controller(kp=12.5)
    _accept(g, exp, "ki", 0.4)
    g.controller(ki=0.4)
    _accept(g, exp, "filter_a", 0.95)
    g.controller(filter_a=0.95)
    _accept(g, exp, "controller", "1dof")
    g.controller(structure="1dof")
    _accept(g, exp, "base_load_w", 0.3)
    g.until(lambda: bool(g.load) and g.load[-1].data == pytest.approx(0.3, abs=1e-12), "load 0.3 W")
    g.wait_event("FORWARD_CONFIRMED", ev0, node="load_injector")
    _accept(g, exp, "open_loop_current_a", 1.2)
    _accept(g, exp, "mode", "OPEN_LOOP")
    g.controller(mode="open_loop")
    g.until(lambda: g.current[-1].data == pytest.approx(1.2, abs=1e-12), "open-loop current 1.2 A")
    _accept(g, exp, "mode", "COOLDOWN")
    g.until(lambda: g.current[-1].data == pytest.approx(2.0, abs=1e-12), "cool-down current")
    _accept(g, exp, "mode", "IMAGING")
    g.controller(mode="closed_loop", setpoint_k=140.0)
    _accept(g, exp, "setpoint_k", 145.0)
    g.controller(setpoint_k=145.0)
    _accept(g, exp, "standby_setpoint_k", 155.0)
    _accept(g, exp, "mode", "STANDBY")
    g.controller(mode="closed_loop", setpoint_k=155.0)
    limits = {"cold_tip_high_limit_k": 179.0, "cold_tip_low_limit_k": 126.0, "stability_band_k": 0.2,
              "saturation_limit_s": 100.0, "stall_min_drop_k": 0.5}
    for name, value in limits.items():
        _accept(g, exp, name, value)
    p = g.packet(exp["seq"])
    assert {k: p[k] for k in limits} == limits
    assert (p["mode"], p["kp"], p["ki"], p["filter_a"], p["controller"]) == ("STANDBY", 12.5, 0.4, 0.95, "1dof")
    assert (p["setpoint_k"], p["imaging_setpoint_k"], p["base_load_w"]) == (155.0, 145.0, 0.3)
    assert (p["tc_accepted"], p["tc_rejected"], p["tc_sequence"]) == (exp["accepted"], 0, exp["seq"])
    assert "FORWARD_FAILED" not in g.event_names(ev0)

    # every class of bad TC: rejected with its reason, counted, nothing changes
    ctl_before = g.controller()
    keys = ("mode", "kp", "ki", "filter_a", "controller", "setpoint_k", "standby_setpoint_k", "imaging_setpoint_k",
            "open_loop_current_a", "base_load_w", *limits)
    before = {k: p[k] for k in keys}
    ev1 = len(g.events)
    bad = [("bogus", 1.0, "UNKNOWN", "unknown command"), ("kp", "abc", "FORMAT_ERROR", "expects a number"),
           ("noop", 1.0, "FORMAT_ERROR", "takes no argument"), ("controller", "3dof", "FORMAT_ERROR", "not one of"),
           ("mode", True, "FORMAT_ERROR", "bool"), ("kp", [1.0, 2.0], "FORMAT_ERROR", "expects a number"),
           ("setpoint_k", None, "FORMAT_ERROR", "needs an argument"),
           ("kp", math.nan, "NOT_FINITE", "not finite"), ("ki", math.inf, "NOT_FINITE", "not finite"),
           ("kp", 1e9, "OUT_OF_RANGE", "outside"), ("filter_a", 1.0, "OUT_OF_RANGE", "outside"),
           ("open_loop_current_a", 2.3, "OUT_OF_RANGE", "outside"),  # above the drive limit (2.2 A)
           ("clear_safe", None, "MODE_ERROR", "not allowed in mode"),
           ("setpoint_k", 185.0, "EXECUTION_ERROR", "health limits"),
           ("cold_tip_low_limit_k", 160.0, "EXECUTION_ERROR", "must lie inside")]
    for name, value, code, word in bad:
        res = g.tc(name, value)
        exp["seq"] += 1
        assert not res["accepted"] and res["sequence"] == exp["seq"], res
        assert res["reason"].startswith(f"#{exp['seq']} rejected: ") and word in res["reason"], res
        g.wait_event("TC_REJECTED", ev1, sequence=float(exp["seq"]), code=code)
    p = g.packet(exp["seq"])
    assert (p["tc_accepted"], p["tc_rejected"], p["tc_sequence"]) == (exp["accepted"], len(bad), exp["seq"])
    assert {k: p[k] for k in keys} == before
    g.client.spin_for(0.5)
    ctl_after = g.controller()
    for k in ("mode", "structure", "setpoint_k", "kp", "ki", "filter_a"):
        assert ctl_after[k] == ctl_before[k], k
    assert g.load[-1].data == pytest.approx(0.3, abs=1e-12)
    assert "FORWARD_CONFIRMED" not in g.event_names(ev1)  # nothing was forwarded

    # discrete TCs
    ev2 = len(g.events)
    _accept(g, exp, "enter_safe")
    g.wait_event("SAFE_ENTERED", ev2)
    g.until(lambda: g.current[-1].data == pytest.approx(1.0, abs=1e-12), "SAFE current 1.0 A")
    assert g.packet(exp["seq"])["safe"] is True
    _accept(g, exp, "clear_safe")
    g.wait_event("SAFE_LEFT", ev2)
    g.controller(mode="off")
    _accept(g, exp, "reset_counters")
    p = g.packet(exp["seq"])
    assert (p["tc_accepted"], p["tc_rejected"], p["tc_sequence"], p["mode"]) == (1, 0, exp["seq"], "OFF")


def test_parameter_path_still_works(graph):
    g = graph()
    (ok,) = g.client.set_parameters("tctm_gateway", {"kp": 11.0}, WAIT_S)
    assert ok.successful
    g.controller(kp=11.0)
    (bad,) = g.client.set_parameters("tctm_gateway", {"kp": -1.0}, WAIT_S)
    assert not bad.successful and bad.reason.startswith("#2 rejected: ")
    res = g.tc("ki", 0.5)  # the service keeps the parameter in step
    assert res["accepted"]
    assert g.client.get_parameters("tctm_gateway", ["ki"], WAIT_S)["ki"] == pytest.approx(0.5, abs=1e-12)
    p = g.packet(3)
    assert (p["tc_accepted"], p["tc_rejected"], p["kp"], p["ki"]) == (2, 1, 11.0, 0.5)


def test_refused_forward_is_reported(graph):
    g = graph(controller={"drive.current_max_a": 1.0})  # narrower than the dictionary's 2.2 A
    ev0 = len(g.events)
    assert g.tc("open_loop_current_a", 1.5)["accepted"]  # within the dictionary: the gateway accepts it
    assert g.tc("mode", "OPEN_LOOP")["accepted"]
    failed = g.wait_event("FORWARD_FAILED", ev0, node="controller")
    assert "command.open_loop_current_a" in failed["reason"] and "drive limits" in failed["reason"], failed
    g.client.spin_for(1.0)  # retried every packet, reported once
    assert g.event_names(ev0).count("FORWARD_FAILED") == 1
    assert all(m.data <= 1.0 for m in g.current)
    assert g.tc("open_loop_current_a", 0.8)["accepted"]
    g.until(lambda: g.current[-1].data == pytest.approx(0.8, abs=1e-12), "0.8 A reaches the drive")


def test_health_checks_trip_after_persistence_and_recover(graph):
    g = graph()
    assert g.tc("mode", "COOLDOWN")["accepted"] and g.tc("mode", "IMAGING")["accepted"]
    g.controller(mode="closed_loop")
    ev0 = len(g.events)

    # cold_tip_high: persistence - 1 hot samples do nothing, one more trips it and, configured so, goes SAFE
    g.temp_k = None
    g.client.spin_for(0.2)
    for _ in range(PERSISTENCE - 1):
        g.publish(HOT_K)
        g.client.spin_for(SENSOR_PERIOD_S)
    g.publish(WARM_K)  # a good sample resets the count
    g.client.spin_for(SENSOR_PERIOD_S)
    for _ in range(PERSISTENCE - 1):
        g.publish(HOT_K)
        g.client.spin_for(SENSOR_PERIOD_S)
    g.client.spin_for(0.4)
    assert "LIMIT_VIOLATED" not in g.event_names(ev0)
    assert "cold_tip_high" not in (g.packet()["tripped_checks"] or "")
    g.publish(HOT_K)
    tripped = g.wait_event("LIMIT_VIOLATED", ev0, check="cold_tip_high")
    assert tripped["count"] == PERSISTENCE
    g.wait_event("SAFE_ENTERED", ev0, cause="cold_tip_high")
    g.temp_k = WARM_K
    p = g.packet()
    assert (p["mode"], p["safe"], p["safe_cause"], p["health"]) == ("SAFE", True, "cold_tip_high", "ERROR")
    g.until(lambda: g.current[-1].data == pytest.approx(1.0, abs=1e-12), "SAFE drive 1.0 A")
    g.wait_event("LIMIT_RECOVERED", ev0, check="cold_tip_high")  # SAFE does not monitor it
    assert g.tc("mode", "OFF")["reason"].find("not allowed in mode SAFE") > 0  # SAFE is left only by clear_safe
    assert g.tc("clear_safe")["accepted"]
    g.wait_event("SAFE_LEFT", ev0)
    g.controller(mode="off")

    # sensor: invalid samples trip it after its persistence (event only in OFF), valid ones recover it
    ev1 = len(g.events)
    g.temp_k = math.nan
    bad = g.wait_event("LIMIT_VIOLATED", ev1, check="sensor")
    assert bad["count"] == PERSISTENCE
    assert g.packet()["tm_invalid"] >= PERSISTENCE
    g.temp_k = WARM_K
    g.wait_event("LIMIT_RECOVERED", ev1, check="sensor")
    p = g.packet()
    assert p["mode"] == "OFF" and p["health"] == "OK" and not p["tripped_checks"], p
    assert "SAFE_ENTERED" not in g.event_names(ev1)  # a health check never moves OFF to SAFE


def test_typed_tm_channels_reach_their_subscribers_and_a_late_one_gets_the_latched_mode(graph):
    """Typed channels go out when subscribed (every packet) and the latched String ones whenever they change, so a
    subscriber joining late still receives the current mode; their values are the packet's."""
    from std_msgs.msg import String

    from cryocooler_ros.ros.qos import LATCHED

    g = graph()
    cold = g.client.subscribe(Float64, "/cryocooler/tm/cold_tip_k")
    n = len(g.hk)
    g.until(lambda: len(cold) >= 3 and len(g.hk) >= n + 3, "typed cold_tip_k messages")
    assert all(abs(m.data - WARM_K) < 0.5 for m in cold[-2:])  # the stand-in sensor's temperature
    late = g.client.subscribe(String, "/cryocooler/tm/mode", LATCHED)  # the mode has not changed for a while
    g.until(lambda: bool(late), "latched mode for a late subscriber")
    assert late[0].data == g.packet()["mode"]


def test_housekeeping_items_of_a_packet_stream_are_each_packets_own_text():
    """The gateway keeps a channel's text while its value is the same object; an equal value of another type or
    sign (1.0, 1, True; 0.0, -0.0) is formatted anew, a missing or new channel too."""
    from cryocooler_ros.nodes.tctm_gateway import HousekeepingItems, housekeeping_items

    kept = 145.00000000000003
    packets = [{"a": 1.0, "b": None, "c": "OFF", "d": kept}, {"a": 1, "b": 0.0, "c": "OFF", "d": kept},
               {"a": True, "b": -0.0, "c": "IMAGING", "d": kept}, {"b": math.nan, "d": None, "e": 7},
               {"a": 1.0, "b": math.inf, "d": kept, "e": 7}]
    items = HousekeepingItems()
    assert [items(p) for p in packets] == [housekeeping_items(p) for p in packets]
