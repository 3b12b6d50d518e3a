"""Health checks of a real ``tctm_gateway`` over its topics: cold tip LOW, SATURATION and cool-down STALL (issue 5).

Only the gateway runs (real time, short persistence / limit / window overrides). The test process is the sensor
(``sensor_msgs/Temperature``, deg C) and the controller (its state message with ``time_s``,
``filtered_setpoint_k``, ``current_a``, ``saturated``). Every sample carries its own time stamp on a synthetic
timeline (``DT_S`` apart, exact nanoseconds), so saturation durations and stall windows are counted in samples, not
in wall-clock luck; each sample is sent only after the previous one shows in the housekeeping ``samples`` counter,
so the exact sample that trips or recovers a check is known. Events are read on ``/cryocooler/events``, state on
``/cryocooler/tm/housekeeping`` (``health``, ``tripped_checks``, ``mode``, ``safe``).
"""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import Temperature

from cryocooler_ros.cli.tc import send_tc
from cryocooler_ros.config import config_path
from cryocooler_ros.nodes.common import KELVIN_OFFSET, TOPICS, parse_state, state_message
from cryocooler_ros.ros.client import GraphClient
from cryocooler_ros.ros.qos import EVENTS, STREAM
from cryocooler_ros.tctm.dictionary import load_dictionary

pytestmark = [pytest.mark.ros]

D = load_dictionary()
WAIT_S = 10.0
DT_NS = 300_000_000  # spacing of the samples' own time stamps (0.3 s; never on a 1.0 s boundary)
DT_S = DT_NS * 1e-9
RECOVERY = 3
GATEWAY = {"tm.rate_hz": 20.0, "health.recovery_persistence": RECOVERY,
           "sensor.stale_s": 60.0}  # the synthetic timeline runs ahead of the wall clock: keep the sensor check out
HEALTH_EVENTS = ("LIMIT_VIOLATED", "LIMIT_RECOVERED", "SAFE_ENTERED")


class Rig:
    """Stand-in sensor and controller, housekeeping and event recorders, TCs, one sample at a time."""

    def __init__(self) -> None:
        self.client = c = GraphClient("test_gateway_health")
        self.temp_pub = c.node.create_publisher(Temperature, TOPICS["temperature"], STREAM)
        self.ctl_pub = c.node.create_publisher(DiagnosticStatus, TOPICS["controller_state"], STREAM)
        self.hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
        self.events = c.subscribe(DiagnosticStatus, TOPICS["events"], EVENTS)
        self.t_ns = (time.time_ns() // 1_000_000_000 + 1) * 1_000_000_000
        self.n = 0  # samples sent (and, after each step, counted by the gateway)
        self.until(lambda: self.temp_pub.get_subscription_count() > 0 and self.ctl_pub.get_subscription_count() > 0
                   and len(self.hk) > 1, "gateway subscribed and publishing housekeeping")

    def until(self, predicate, what: str) -> None:
        assert self.client.spin_until(predicate, WAIT_S), what

    def packet(self) -> dict:
        return {k: (None if v == "" else v) for k, v in parse_state(self.hk[-1]).items()}

    def tc(self, name: str, value=None) -> dict:
        res = send_tc(self.client, D, name, value, timeout_s=WAIT_S)
        assert res["accepted"], res
        return res

    def _next_stamp(self) -> int:
        t = self.t_ns
        self.t_ns += DT_NS
        return t

    def temperature(self, temp_k: float) -> dict:
        """Send one cold-tip sample; return the housekeeping packet after its events went out."""
        t = self._next_stamp()
        msg = Temperature(temperature=temp_k - KELVIN_OFFSET)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        self.temp_pub.publish(msg)
        return self._counted()

    def controller(self, saturated: bool, current_a: float, filtered_setpoint_k: float = 140.0) -> dict:
        """Send one controller state sample; return the housekeeping packet after its events went out."""
        values = {"time_s": self._next_stamp() * 1e-9, "filtered_setpoint_k": filtered_setpoint_k,
                  "current_a": current_a, "saturated": saturated}
        self.ctl_pub.publish(state_message("controller", values))
        return self._counted()

    def _counted(self) -> dict:
        self.n += 1
        self.until(lambda: bool(self.hk) and parse_state(self.hk[-1])["samples"] >= self.n, f"sample {self.n} counted")
        k = len(self.hk)
        self.until(lambda: len(self.hk) > k, "next housekeeping packet")  # events of that sample are out by now
        self.client.spin_for(0.02)
        p = self.packet()
        assert p["samples"] == self.n and p["tm_invalid"] == 0, p
        return p

    def health_events(self, start: int) -> list[tuple[str, str, float | None]]:
        """(name, check or cause, count) of the health events since index ``start``."""
        out = []
        for e in self.events[start:]:
            if e.name in HEALTH_EVENTS:
                v = parse_state(e)
                out.append((e.name, v.get("check", v.get("cause")), v.get("count")))
        return out


@pytest.fixture
def rig(ros_nodes):
    made: list[Rig] = []

    def start(gateway: dict) -> Rig:
        ros_nodes("tctm_gateway", "tctm_gateway", config_path("tctm_gateway.yaml"), {**GATEWAY, **gateway})
        r = Rig()
        made.append(r)
        return r

    yield start
    for r in made:
        r.client.close()


def _tripped(p: dict) -> list[str]:
    return (p["tripped_checks"] or "").split(",") if p["tripped_checks"] else []


def test_cold_tip_low_trips_after_persistence_goes_safe_and_recovers(rig):
    persistence, low_k, ok_k = 4, 120.0, 150.0  # default limit 125 K, default action safe (not overridden)
    r = rig({"health.cold_tip_low.persistence": persistence})
    r.tc("mode", "OPEN_LOOP")  # driven: cold_tip_low is monitored; no hand-over, no cold_tip_high here
    p = r.temperature(ok_k)
    assert (p["mode"], p["health"], p["cold_tip_low_limit_k"]) == ("OPEN_LOOP", "OK", 125.0), p
    ev0 = len(r.events)

    for _ in range(persistence - 1):
        p = r.temperature(low_k)
        assert "cold_tip_low" not in _tripped(p) and p["mode"] == "OPEN_LOOP", p
    r.temperature(ok_k)  # one good sample resets the count
    for _ in range(persistence - 1):
        p = r.temperature(low_k)
        assert "cold_tip_low" not in _tripped(p) and p["mode"] == "OPEN_LOOP", p
    assert r.health_events(ev0) == []

    p = r.temperature(low_k)  # the persistence-th consecutive violation
    assert r.health_events(ev0) == [("LIMIT_VIOLATED", "cold_tip_low", float(persistence)),
                                    ("SAFE_ENTERED", "cold_tip_low", None)]
    assert (p["mode"], p["safe"], p["safe_cause"], p["health"]) == ("SAFE", True, "cold_tip_low", "ERROR"), p
    assert _tripped(p) == ["cold_tip_low"]
    safe = [e for e in r.events[ev0:] if e.name == "SAFE_ENTERED"]
    assert parse_state(safe[0])["old"] == "OPEN_LOOP"

    # monitored in SAFE too: recovers after RECOVERY consecutive good samples (a violation restarts the count)
    ev1 = len(r.events)
    for _ in range(RECOVERY - 1):
        assert _tripped(r.temperature(ok_k)) == ["cold_tip_low"]
    assert _tripped(r.temperature(low_k)) == ["cold_tip_low"]
    for _ in range(RECOVERY - 1):
        assert _tripped(r.temperature(ok_k)) == ["cold_tip_low"]
    assert r.health_events(ev1) == []
    p = r.temperature(ok_k)
    assert r.health_events(ev1) == [("LIMIT_RECOVERED", "cold_tip_low", None)]
    assert (p["mode"], p["health"], _tripped(p)) == ("SAFE", "ERROR", []), p  # SAFE is left only by TC
    r.tc("clear_safe")
    p = r.temperature(ok_k)
    assert (p["mode"], p["health"], _tripped(p)) == ("OFF", "OK", []), p


def test_saturation_trips_after_limit_as_event_and_recovers(rig):
    limit_s = 1.0  # the lowest allowed; DT_S = 0.3 s: dur 0.9 s is within, 1.2 s (5th saturated sample) beyond
    within = int(limit_s // DT_S) + 1  # saturated samples with dur <= limit, counting the first (dur 0)
    r = rig({"saturation_limit_s": limit_s})
    r.tc("mode", "COOLDOWN")
    r.tc("mode", "IMAGING")
    p = r.temperature(140.0)  # a valid tip at the set-point: health not STALE, stability content
    assert (p["mode"], p["health"], p["saturation_limit_s"]) == ("IMAGING", "OK", limit_s), p
    ev0 = len(r.events)

    for _ in range(within):
        assert "saturation" not in _tripped(r.controller(True, 2.2))
    r.controller(False, 1.5)  # not saturated: the continuous time restarts
    for _ in range(within):
        assert "saturation" not in _tripped(r.controller(True, 2.2))
    assert r.health_events(ev0) == []
    p = r.controller(True, 2.2)  # saturated for within * DT_S > limit
    assert r.health_events(ev0) == [("LIMIT_VIOLATED", "saturation", 1.0)]  # persistence 1, action event
    assert (p["mode"], p["safe"], p["health"], _tripped(p)) == ("IMAGING", False, "WARN", ["saturation"]), p
    detail = parse_state(next(e for e in r.events[ev0:] if e.name == "LIMIT_VIOLATED"))["detail"]
    assert f"saturated for {within * DT_S:g} s" in detail, detail

    ev1 = len(r.events)
    for _ in range(RECOVERY - 1):
        assert _tripped(r.controller(False, 1.5)) == ["saturation"]
    assert r.health_events(ev1) == []
    p = r.controller(False, 1.5)
    assert r.health_events(ev1) == [("LIMIT_RECOVERED", "saturation", None)]
    assert (p["mode"], p["health"], _tripped(p)) == ("IMAGING", "OK", []), p


def test_cooldown_stall_trips_after_windows_and_recovers(rig):
    window_s, persistence = 1.0, 2  # default persistence 2 windows, stall_min_drop_k 1 K
    per_window = int(window_s // DT_S) + 1  # samples from one window's reference to the next evaluation (4)
    slow_k, fast_k = 0.2, 0.5  # per sample: 0.8 K per window (< 1 K, stall), 2 K per window (progress)
    r = rig({"health.stall.window_s": window_s})
    r.tc("mode", "COOLDOWN")
    temp = 200.0
    p = r.temperature(temp)  # the first window's reference
    assert (p["mode"], p["health"], p["stall_min_drop_k"]) == ("COOLDOWN", "OK", 1.0), p
    ev0 = len(r.events)

    for _ in range(per_window * persistence - 1):
        temp -= slow_k
        assert "stall" not in _tripped(r.temperature(temp))
    assert r.health_events(ev0) == []
    temp -= slow_k
    p = r.temperature(temp)  # end of the persistence-th slow window
    assert r.health_events(ev0) == [("LIMIT_VIOLATED", "stall", float(persistence))]  # action event
    assert (p["mode"], p["safe"], p["health"], _tripped(p)) == ("COOLDOWN", False, "WARN", ["stall"]), p

    ev1 = len(r.events)
    for _ in range(per_window * RECOVERY - 1):
        temp -= fast_k
        assert _tripped(r.temperature(temp)) == ["stall"]
    assert r.health_events(ev1) == []
    temp -= fast_k
    p = r.temperature(temp)  # end of the RECOVERY-th good window
    assert r.health_events(ev1) == [("LIMIT_RECOVERED", "stall", None)]
    assert (p["mode"], p["health"], _tripped(p)) == ("COOLDOWN", "OK", []), p
