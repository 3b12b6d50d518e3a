"""The ``load_injector`` node over real DDS in real time (issue 6).

Short profiles of its own (a temporary profile folder) keep the test brief: the load published in the injector's
state must equal the profile evaluated at the state's own time stamp, sample by sample; bad requests are refused
with a reason and leave the output untouched; ``~/stop`` returns to the base load.
"""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from cryocooler_ros.load.profiles import load_profile_dir
from cryocooler_ros.nodes.common import TOPICS, parse_state
from cryocooler_ros.ros.client import GraphClient

pytestmark = pytest.mark.ros

BASE_W = 0.05
MAX_LOAD_W = 1.0
MAX_WIDTH_S = 100.0
PERIOD_S = 0.05
WAIT_S = 15.0
#: Epoch time stamps as float seconds resolve ~0.24 us: on the 0.3 W/s ramp that is < 1e-7 W.
LOAD_TOL_W = 1e-6
TRAIN = ("type: pulse_train\ndescription: test train\namplitude_w: 0.2\nperiod_s: 0.6\nwidth_s: 0.3\ncount: 3\n"
         "start_s: 0.2\n")
RAMP = "type: ramp\ndescription: test ramp\nfrom_w: 0.0\nto_w: 0.3\nduration_s: 1.0\nstart_s: 0.0\n"


@pytest.fixture
def injector(ros_nodes, tmp_path):
    (tmp_path / "train.yaml").write_text(TRAIN)
    (tmp_path / "ramp.yaml").write_text(RAMP)
    ros_nodes("load_injector", "load_injector", None, {
        "profiles.directory": str(tmp_path), "load.base_load_w": BASE_W, "load.max_load_w": MAX_LOAD_W,
        "load.max_width_s": MAX_WIDTH_S, "publish.period_s": PERIOD_S, "publish.state_period_s": PERIOD_S})
    client = GraphClient("test_load")
    loads = client.subscribe(Float64, TOPICS["load"])
    states = client.subscribe(DiagnosticStatus, TOPICS["load_state"])
    assert client.spin_until(lambda: bool(states) and bool(loads), WAIT_S), "no output from the injector"
    yield client, loads, states, load_profile_dir(tmp_path)
    client.close()


def _set(client, values: dict) -> tuple[bool, str]:
    results = client.set_parameters("load_injector", values, WAIT_S)
    return all(r.successful for r in results), "; ".join(r.reason for r in results if r.reason)


def _trigger(client, name: str) -> Trigger.Response:
    return client.call(Trigger, f"/load_injector/{name}", Trigger.Request(), WAIT_S)


def _check_against_profile(states: list[dict], profile, what: str) -> int:
    """Every state of the active profile: its load equals the profile at the state's time. Returns how many."""
    n = 0
    for s in states:
        if s["active_profile"] != what:
            continue
        rel = s["time_s"] - s["profile_start_s"]
        assert s["load_w"] == pytest.approx(profile.load_w(rel, BASE_W), abs=LOAD_TOL_W), (s, rel)
        n += 1
    return n


def test_published_load_follows_a_started_profile(injector):
    client, loads, states, profiles = injector
    assert parse_state(states[-1])["load_w"] == pytest.approx(BASE_W, abs=1e-12)
    m = len(states)
    ok, reason = _set(client, {"command.profile": "train"})
    assert ok, reason
    client.spin_until(lambda: bool(states[m:]) and parse_state(states[-1])["finished"] is True, WAIT_S)
    seen = [parse_state(x) for x in states[m:]]
    n = _check_against_profile(seen, profiles["train"], "train")
    assert n >= 20
    levels = {round(s["load_w"], 9) for s in seen if s["active_profile"] == "train"}
    assert levels == {BASE_W, round(BASE_W + 0.2, 9)}  # both edges were crossed
    assert all(x.data in (pytest.approx(BASE_W), pytest.approx(BASE_W + 0.2)) for x in loads)

    m = len(states)
    ok, reason = _set(client, {"command.profile": "ramp"})
    assert ok, reason
    client.spin_for(0.6)
    seen = [parse_state(x) for x in states[m:]]
    assert _check_against_profile(seen, profiles["ramp"], "ramp") >= 5
    ramp = [s["load_w"] for s in seen if s["active_profile"] == "ramp"]
    assert ramp == sorted(ramp) and ramp[-1] > ramp[0]

    resp = _trigger(client, "stop")
    assert resp.success, resp.message
    m, k = len(states), len(loads)
    client.spin_for(0.4)
    assert all(parse_state(x)["active_profile"] == "" for x in states[m + 1:])
    assert all(x.data == pytest.approx(BASE_W, abs=1e-12) for x in loads[k + 1:])
    assert len(loads) - k >= 3


def test_bad_requests_are_refused_and_change_nothing(injector):
    client, loads, states, _ = injector
    ok, reason = _set(client, {"command.profile": "ramp"})
    assert ok, reason
    client.spin_for(1.2)  # the ramp has reached its hold value
    before = parse_state(states[-1])
    hold_w = BASE_W + 0.3
    assert before["load_w"] == pytest.approx(hold_w, abs=1e-12)

    refused = []
    for values in ({"pulse.amplitude_w": math.nan}, {"pulse.amplitude_w": -0.1}, {"pulse.width_s": math.inf},
                   {"command.profile": "no_such_profile"}, {"load.base_load_w": -1.0}):
        ok, reason = _set(client, values)
        assert not ok and reason, values
        refused.append(reason)
    assert "no_such_profile" in refused[3]

    # values the parameter ranges allow but the injector's limits refuse: the service says why
    for values, word in (({"pulse.amplitude_w": 5.0, "pulse.width_s": 1.0}, "max_load_w"),
                         ({"pulse.amplitude_w": 0.1, "pulse.width_s": 2 * MAX_WIDTH_S}, "max_width_s")):
        ok, reason = _set(client, values)
        assert ok, reason
        resp = _trigger(client, "trigger_pulse")
        assert not resp.success and word in resp.message, resp.message
    ok, reason = _set(client, {"load.base_load_w": MAX_LOAD_W})  # base + active ramp above the limit
    assert not ok and "max_load_w" in reason, reason

    m, k = len(states), len(loads)
    client.spin_for(0.5)
    after = [parse_state(x) for x in states[m:]]
    assert after and all(s["active_profile"] == "ramp" and s["base_load_w"] == BASE_W for s in after)
    assert all(s["load_w"] == pytest.approx(hold_w, abs=1e-12) for s in after)
    assert len(loads) > k and all(x.data == pytest.approx(hold_w, abs=1e-12) for x in loads[k:])

    # a good pulse is accepted and shows
    ok, reason = _set(client, {"pulse.amplitude_w": 0.4, "pulse.width_s": 0.5})
    assert ok, reason
    resp = _trigger(client, "trigger_pulse")
    assert resp.success, resp.message
    assert client.spin_until(lambda: loads[-1].data == pytest.approx(BASE_W + 0.4, abs=1e-12), WAIT_S)
    assert client.spin_until(lambda: loads[-1].data == pytest.approx(BASE_W, abs=1e-12), WAIT_S)  # pulse over


def _command(client, service: str, args: dict):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in args.items()])
    return client.call(SetParameters, f"/load_injector/{service}", req, WAIT_S).results[0]


def test_typed_start_profile_and_pulse_services(injector):
    client, loads, states, _ = injector
    res = _command(client, "start_profile", {"name": "ramp"})
    assert res.successful, res.reason
    assert client.spin_until(lambda: bool(states) and parse_state(states[-1])["active_profile"] == "ramp", WAIT_S)
    for service, args, word in (("start_profile", {"name": "no_such_profile"}, "no_such_profile"),
                                ("start_profile", {"profile": "ramp"}, "name"),
                                ("pulse", {"amplitude_w": math.nan, "width_s": 1.0}, "amplitude_w"),
                                ("pulse", {"amplitude_w": 5.0, "width_s": 1.0}, "max_load_w"),
                                ("pulse", {"amplitude_w": 0.1}, "width_s")):
        res = _command(client, service, args)
        assert not res.successful and word in res.reason, (service, args, res.reason)
    m = len(states)
    client.spin_for(0.5)
    assert all(parse_state(s)["active_profile"] == "ramp" for s in states[m:])
    res = _command(client, "pulse", {"amplitude_w": 0.4, "width_s": 0.5})
    assert res.successful, res.reason
    assert client.spin_until(lambda: parse_state(states[-1])["active_profile"] == "triggered_pulse", WAIT_S)
    assert client.spin_until(lambda: any(abs(x.data - (BASE_W + 0.4)) < 1e-12 for x in loads[-5:]), WAIT_S)
