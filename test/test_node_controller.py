"""The ``controller`` node over real DDS in real time, against a stand-in temperature publisher (issue 4).

The test process publishes ``sensor_msgs/Temperature`` (deg C) on ``/cryocooler/sensor/temperature`` and reads
``/cryocooler/cmd/current_a`` and ``/cryocooler/controller/state``; every wait has a timeout, no result depends on
wall-clock timing (the controller samples at 0.1 s here, with the shipped gains and drive limits).
"""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from cryocooler_ros.config import config_path, load_node_params
from cryocooler_ros.control.params import CONTROLLER_PARAMS
from cryocooler_ros.nodes.common import KELVIN_OFFSET, TOPICS, parse_state
from cryocooler_ros.ros.client import GraphClient

pytestmark = pytest.mark.ros

CFG = load_node_params(config_path("controller.yaml"), "controller", CONTROLLER_PARAMS)
I_MIN, I_MAX = CFG["drive.current_min_a"], CFG["drive.current_max_a"]
TS = 0.1  # s, sample period of the node under test
SETPOINT_K = 150.0
WAIT_S = 15.0


class Bench:
    """Stand-in sensor plus recorders of the controller's outputs."""

    def __init__(self, client: GraphClient) -> None:
        self.client = client
        self.pub = client.node.create_publisher(Temperature, TOPICS["temperature"], 10)
        self.currents = client.subscribe(Float64, TOPICS["current_cmd"])
        self.states = client.subscribe(DiagnosticStatus, TOPICS["controller_state"])

    def feed(self, temp_k: float, samples: int) -> None:
        """Publish ``samples`` readings at twice the controller's rate, spinning in between."""
        for _ in range(samples):
            msg = Temperature(temperature=temp_k - KELVIN_OFFSET)
            msg.header.stamp = self.client.node.get_clock().now().to_msg()
            self.pub.publish(msg)
            self.client.spin_for(TS / 2)

    def state(self) -> dict:
        assert self.client.spin_until(lambda: bool(self.states), WAIT_S), "no controller state"
        return parse_state(self.states[-1])

    def wait_state(self, predicate, what: str) -> dict:
        ok = self.client.spin_until(lambda: bool(self.states) and predicate(parse_state(self.states[-1])), WAIT_S)
        assert ok, f"{what}: last state {parse_state(self.states[-1]) if self.states else None}"
        return parse_state(self.states[-1])

    def mark(self) -> int:
        return len(self.states)

    def since(self, mark: int) -> list[dict]:
        return [parse_state(m) for m in self.states[mark:]]


@pytest.fixture
def controller(ros_nodes):
    def start(**params):
        base = {"sample_period_s": TS, "startup.mode": "closed_loop", "startup.setpoint_k": SETPOINT_K,
                "structure": "1dof"}
        ros_nodes("controller", "controller", config_path("controller.yaml"), {**base, **params})
        client = GraphClient("test_controller")
        bench = Bench(client)
        assert client.wait_for_publisher(TOPICS["current_cmd"], WAIT_S)
        return client, bench

    clients = []

    def factory(**params):
        client, bench = start(**params)
        clients.append(client)
        return bench

    yield factory
    for c in clients:
        c.close()


def test_closed_loop_direction_limits_and_bad_samples(controller):
    b = controller()
    b.feed(SETPOINT_K + 0.5, 10)  # warmer than the set-point: more current
    warm = b.wait_state(lambda s: s["current_a"] > 0.0 and s["measurement_k"] == SETPOINT_K + 0.5, "warm")
    b.feed(SETPOINT_K + 0.5, 10)
    warmer = b.state()
    assert warmer["current_a"] > warm["current_a"]  # the integral keeps pushing the same way
    assert warmer["error_k"] == pytest.approx(-0.5, abs=1e-9)

    b.feed(SETPOINT_K - 0.5, 20)  # colder than the set-point: less current
    cold = b.state()
    assert cold["current_a"] < warmer["current_a"]

    b.feed(400.0, 20)  # far too warm (but a plausible reading): saturates at the drive limit
    hot = b.wait_state(lambda s: s["saturated"], "saturation")
    assert hot["current_a"] == pytest.approx(I_MAX, abs=1e-12)

    # invalid samples: never reach the integrator, counted, output held (stale.action hold)
    m = b.mark() - 1
    rejected0 = b.state()["rejected_samples"]
    bad = [math.nan, math.inf, -math.inf, 1e9, -1e9, 0.0, 600.0]
    for value in bad:
        b.feed(value, 2)  # 2 x 7 readings over ~7 sample periods, none valid
    after = b.wait_state(lambda s: s["rejected_samples"] >= rejected0 + 2 * len(bad), "rejected count")
    assert after["rejected_samples"] == rejected0 + 2 * len(bad)
    seq = b.since(m)
    first = next(k for k, s in enumerate(seq) if s["missed_samples"] > 0)
    held = seq[first - 1]  # the last update with a valid sample
    assert after["missed_samples"] >= CFG["stale.periods"] and after["stale"]
    for s in seq[first:]:
        assert s["i_term"] == pytest.approx(held["i_term"], abs=1e-12)
        assert s["current_a"] == pytest.approx(held["current_a"], abs=1e-12)
        assert s["measurement_k"] == pytest.approx(400.0, abs=1e-9)  # still the last valid sample

    # no sample ever left the drive limits, whatever the input
    values = [m.data for m in b.currents]
    assert len(values) > 30
    assert all(math.isfinite(v) and I_MIN <= v <= I_MAX for v in values)


def test_stale_input_sets_the_flag_and_a_safe_output(controller):
    reduced = 0.3
    b = controller(**{"stale.periods": 3, "stale.action": "reduce", "stale.reduced_current_a": reduced})
    b.feed(400.0, 20)  # 250 K too warm: the current climbs by ~0.4 A per sample
    live = b.wait_state(lambda s: s["current_a"] > reduced and not s["stale"], "driving")
    assert not live["stale"]
    stale = b.wait_state(lambda s: s["stale"], "stale flag")  # nothing published any more
    assert stale["missed_samples"] >= 3
    assert stale["current_a"] == pytest.approx(reduced, abs=1e-12)
    m = len(b.currents)
    b.client.spin_for(5 * TS)
    assert all(msg.data == pytest.approx(reduced, abs=1e-12) for msg in b.currents[m:])
    b.feed(SETPOINT_K + 5.0, 4)
    back = b.wait_state(lambda s: not s["stale"], "fresh again")
    assert back["missed_samples"] == 0


def _set(b: Bench, values: dict) -> tuple[bool, str]:
    (result,) = b.client.set_parameters("controller", values, WAIT_S)
    return result.successful, result.reason


def test_run_time_parameters_refused_or_bumpless(controller):
    b = controller()
    b.feed(SETPOINT_K + 0.5, 16)
    before = b.state()
    for values, word in (({"gains.kp": -1.0}, "gains.kp"), ({"gains.kp": 1e6}, "gains.kp"),
                         ({"gains.ki": math.nan}, "gains.ki"), ({"structure": "3dof"}, "structure"),
                         ({"setpoint_filter.a": 1.0}, "setpoint_filter.a"), ({"gains.kp": "ten"}, "")):
        ok, reason = _set(b, values)
        assert not ok and reason, values
        assert word in reason, (values, reason)
    b.feed(SETPOINT_K + 0.5, 2)
    same = b.state()
    assert (same["kp"], same["ki"], same["structure"], same["filter_a"]) == (
        before["kp"], before["ki"], before["structure"], before["filter_a"])

    # bumpless: at a constant reading, a gain or structure switch moves the current by no more than the regular
    # per-sample integral step (a bump would be the P term's change, kp * 0.5 K * drive gain)
    step_a = CFG["gains.ki"] * 0.5 * TS * CFG["drive.gain_a_per_unit"]
    for values, key, new in (({"gains.kp": 2 * CFG["gains.kp"]}, "kp", 2 * CFG["gains.kp"]),
                             ({"gains.ki": 2 * CFG["gains.ki"]}, "ki", 2 * CFG["gains.ki"]),
                             ({"structure": "2dof"}, "structure", "2dof"),
                             ({"structure": "1dof"}, "structure", "1dof")):
        b.feed(SETPOINT_K + 0.5, 4)
        m = b.mark() - 1
        ok, reason = _set(b, values)
        assert ok, reason
        b.feed(SETPOINT_K + 0.5, 6)
        seq = b.since(m)
        i = next(k for k, s in enumerate(seq) if s[key] == new)
        assert i > 0, "no state before the switch"
        bump = abs(seq[i]["current_a"] - seq[i - 1]["current_a"])
        assert bump <= 4 * max(step_a, seq[i]["ki"] * 0.5 * TS * CFG["drive.gain_a_per_unit"]), (values, bump)
        assert not seq[i]["saturated"]
    kp_bump = CFG["gains.kp"] * 0.5 * CFG["drive.gain_a_per_unit"]
    assert kp_bump > 10 * step_a  # the test could tell a bump from a step
