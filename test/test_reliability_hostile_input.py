"""Hostile input on the real graph (issue 8): absurd values on the plant's input topics from a foreign publisher,
and a burst of telecommands through the gateway's ``SetParameters`` path.

Property-based TC tests (hypothesis: names, types, NaN, inf, huge, empty) are in ``test/test_tctm_hostile.py`` on
the core; here the same classes of bad values go through real processes and DDS.
"""

from __future__ import annotations

import math
import random

import pytest

from cryocooler_ros.config import config_path, load_node_params
from cryocooler_ros.model.params import PLANT_PARAMS
from cryocooler_ros.nodes.common import TOPICS, parse_state

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PLANT = load_node_params(config_path("plant.yaml"), "plant_simulator", PLANT_PARAMS)
MAX_CURRENT_A = PLANT["drive.max_current_a"]
MAX_LOAD_W = PLANT["drive.max_load_w"]

BAD_CURRENTS = (-1.0, math.nan, math.inf, -math.inf, 1e9, MAX_CURRENT_A * 1.0001, -1e-9)
BAD_LOADS = (math.nan, -0.5, 1e9, math.inf, -math.inf, MAX_LOAD_W * 1.0001)
GOOD_CURRENT_A = 1.5
GOOD_LOAD_W = 0.2
# A lower over-stroke limit than shipped (plant and gateway alike), so that a current inside the drive's range
# reaches it at 145 K (about 0.6 mm/A there); GOOD_CURRENT_A stays well below it.
MAX_STROKE_M = 1.0e-3


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory):
    """Plant and gateway in real time (no controller, no injector: the test is the only source of inputs)."""
    from cryocooler_ros.supervisor import Child, Supervisor

    children = [
        Child("plant_simulator", "plant_simulator", [config_path("plant.yaml")],
              {"lockstep": False, "sim.initial_cold_tip_k": 145.0, "drive.max_stroke_m": MAX_STROKE_M}),
        Child("tctm_gateway", "tctm_gateway", [config_path("tctm_gateway.yaml")],
              {"lockstep": False, "limits.max_stroke_m": MAX_STROKE_M}),
    ]
    sup = Supervisor(children, tmp_path_factory.mktemp("hostile_logs"))
    sup.start_all()
    from cryocooler_ros.ros.client import GraphClient

    client = GraphClient("hostile")
    try:
        for n in ("plant_simulator", "tctm_gateway"):
            assert client.wait_for_node(n, 30.0), n
        yield client
    finally:
        client.close()
        sup.stop_all()


def _publish_all(client, topic: str, values) -> None:
    from std_msgs.msg import Float64

    from cryocooler_ros.ros.qos import STREAM

    pub = client.node.create_publisher(Float64, topic, STREAM)
    assert client.spin_until(lambda: pub.get_subscription_count() > 0, 10.0), f"nobody subscribes to {topic}"
    for v in values:
        pub.publish(Float64(data=float(v)))
        client.spin_for(0.02)


def test_absurd_plant_inputs_are_rejected_and_counted(graph):
    from diagnostic_msgs.msg import DiagnosticStatus

    c = graph
    states = c.subscribe(DiagnosticStatus, TOPICS["plant_state"])
    assert c.spin_until(lambda: len(states) >= 1, 10.0)
    s0 = parse_state(states[-1])
    _publish_all(c, TOPICS["current_cmd"], [GOOD_CURRENT_A, *BAD_CURRENTS])
    _publish_all(c, TOPICS["load"], [GOOD_LOAD_W, *BAD_LOADS])
    want_i = s0["rejected_current_inputs"] + len(BAD_CURRENTS)
    want_l = s0["rejected_load_inputs"] + len(BAD_LOADS)
    assert c.spin_until(lambda: parse_state(states[-1])["rejected_load_inputs"] >= want_l
                        and parse_state(states[-1])["rejected_current_inputs"] >= want_i, 10.0)
    c.spin_for(1.5)
    s = parse_state(states[-1])
    assert s["rejected_current_inputs"] == want_i
    assert s["rejected_load_inputs"] == want_l
    # the last valid value stays in force; the state stays finite
    assert s["current_a"] == GOOD_CURRENT_A
    assert s["load_w"] == GOOD_LOAD_W
    assert all(math.isfinite(s[k]) for k in ("cold_tip_k", "stroke_m", "input_power_w"))


def test_rejected_plant_inputs_are_visible_in_tm(graph):
    from diagnostic_msgs.msg import DiagnosticStatus

    c = graph
    hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
    assert c.spin_until(lambda: len(hk) >= 2, 10.0)
    packet = parse_state(hk[-1])
    keys = [k for k in packet if "rejected" in k and ("current" in k or "load" in k or "input" in k)]
    assert keys, sorted(packet)
    assert any(packet[k] > 0 for k in keys)


def test_burst_of_200_tcs_counters_exact(graph):
    """200 valued TCs through SetParameters, a mix of valid and hostile values: each verified as expected, the
    counters exact, a rejected TC leaves the setting unchanged."""
    from diagnostic_msgs.msg import DiagnosticStatus

    c = graph
    hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
    assert c.spin_until(lambda: len(hk) >= 1, 10.0)
    h0 = parse_state(hk[-1])
    rng = random.Random(8)
    hostile = [math.nan, math.inf, -math.inf, -5.0, 1e9, 0.0, "abc", "", True, [1.0, 2.0]]
    plan = []
    for i in range(200):
        if i % 3 == 2:
            plan.append(("setpoint_k", hostile[i % len(hostile)], False))
        elif i % 3 == 1:
            plan.append(("kp", round(rng.uniform(1.0, 50.0), 3), True))
        else:
            plan.append(("setpoint_k", round(rng.uniform(135.0, 150.0), 3), True))
    plan.append(("kp", -1.0, False))
    last_ok = {}
    for name, value, ok in plan:
        res = c.set_parameters("tctm_gateway", {name: value})
        assert res[0].successful is ok, (name, value, res[0].reason)
        if ok:
            last_ok[name] = value
    n_ok = sum(ok for *_, ok in plan)
    n_bad = len(plan) - n_ok
    want = (h0["tc_accepted"] + n_ok, h0["tc_rejected"] + n_bad, h0["tc_sequence"] + len(plan))

    def counted() -> bool:
        p = parse_state(hk[-1])
        return (p["tc_accepted"], p["tc_rejected"], p["tc_sequence"]) == want
    assert c.spin_until(counted, 10.0), (parse_state(hk[-1]), want)
    p = parse_state(hk[-1])
    assert p["imaging_setpoint_k"] == pytest.approx(last_ok["setpoint_k"])
    assert p["kp"] == pytest.approx(last_ok["kp"])
    assert p["last_tc"] == "kp" and p["last_tc_accepted"] is False


def test_over_stroke_protection_in_the_drive_and_on_telecommands(graph):
    """A current command inside the drive's range but beyond the stroke limit is lowered by the drive (flagged in
    the plant state); a TC open_loop_current_a that would exceed the stroke limit is refused and changes nothing."""
    from diagnostic_msgs.msg import DiagnosticStatus

    c = graph
    states = c.subscribe(DiagnosticStatus, TOPICS["plant_state"])
    hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
    _publish_all(c, TOPICS["current_cmd"], [MAX_CURRENT_A])
    assert c.spin_until(lambda: len(states) >= 1 and parse_state(states[-1])["commanded_current_a"] == MAX_CURRENT_A,
                        10.0)
    c.spin_for(1.5)
    s = parse_state(states[-1])
    assert s["stroke_limited"] is True
    assert s["current_a"] < MAX_CURRENT_A
    assert s["stroke_m"] <= MAX_STROKE_M * (1 + 1e-6), s["stroke_m"]
    per_amp = s["stroke_m"] / s["current_a"]
    # the gateway: refuse a current whose stroke at this operating point exceeds the limit, accept one below it
    assert c.spin_until(lambda: len(hk) >= 2, 10.0)
    h0 = parse_state(hk[-1])
    too_much, fine = 1.05 * MAX_STROKE_M / per_amp, 0.8 * MAX_STROKE_M / per_amp
    assert too_much <= 2.2 and fine >= 0.0
    bad = c.set_parameters("tctm_gateway", {"open_loop_current_a": round(too_much, 3)})[0]
    assert not bad.successful and "stroke" in bad.reason, bad.reason
    ok = c.set_parameters("tctm_gateway", {"open_loop_current_a": round(fine, 3)})[0]
    assert ok.successful, ok.reason
    want = (h0["tc_accepted"] + 1, h0["tc_rejected"] + 1)
    assert c.spin_until(lambda: (parse_state(hk[-1])["tc_accepted"], parse_state(hk[-1])["tc_rejected"]) == want,
                        10.0), parse_state(hk[-1])
    _publish_all(c, TOPICS["current_cmd"], [GOOD_CURRENT_A])
    assert c.spin_until(lambda: parse_state(states[-1])["stroke_limited"] is False, 10.0)
