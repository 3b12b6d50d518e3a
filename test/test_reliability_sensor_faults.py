"""Sensor faults on the real graph (issue 8): stuck, NaN, dropout, open, short, noise burst, drift.

Two ways in. (1) Each shipped scenario ``config/scenarios/fault_<kind>.yaml`` runs on the full graph in lock-step
simulated time (``cryocooler run``): IMAGING at 145 K, the fault from 150 s for 30 s through the plant's
``fault.*`` parameters, then ``clear_safe`` and a new cool-down; the recording (MCAP) is read back. (2) A real-time
graph (plant, controller, gateway) gets the fault at run time through ``SetParameters`` on ``/plant_simulator``.

What must hold (the fault matrix, docs/faults.md): invalid samples never reach the integrator (controller state
finite, the held measurement unchanged), the current command never leaves the drive limits, a dropout makes the
controller stale and apply its configured stale output, the gateway's health check trips within its persistence
(event on ``/cryocooler/events``, health in housekeeping) and the recovery is reported; a stuck reading trips
``frozen`` and a slow drift trips ``drift`` during the fault.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import executable

from cryocooler_ros.config import config_path, load_node_params
from cryocooler_ros.control.params import CONTROLLER_PARAMS
from cryocooler_ros.nodes.common import parse_state
from cryocooler_ros.recording import read_mcap
from cryocooler_ros.scenario import load_scenario
from cryocooler_ros.tctm.params import GATEWAY_PARAMS

pytestmark = [pytest.mark.ros]

FAULTS = ("stuck", "nan", "dropout", "open", "short", "noise_burst", "drift")
#: Faults that make the sample invalid (the gateway's sensor check must trip, action SAFE).
INVALID = ("nan", "open", "short")
SENSOR_PERIOD_S = 0.6  # plant sim.sensor_period_s (config/plant.yaml default)
TOPICS = ("/cryocooler/events", "/cryocooler/controller/state", "/cryocooler/cmd/current_a",
          "/cryocooler/tm/housekeeping", "/cryocooler/plant/state")

CTRL = load_node_params(config_path("controller.yaml"), "controller", CONTROLLER_PARAMS)
GW = load_node_params(config_path("tctm_gateway.yaml"), "tctm_gateway", GATEWAY_PARAMS)
I_MIN, I_MAX = CTRL["drive.current_min_a"], CTRL["drive.current_max_a"]


class Run:
    """One recorded scenario run, decoded."""

    def __init__(self, kind: str, out: Path, summary: dict[str, Any]) -> None:
        self.kind = kind
        self.summary = summary
        self.scenario = load_scenario(config_path(f"scenarios/fault_{kind}.yaml"))
        params = self.scenario.plant.parameters
        self.start_s = float(params["fault.start_s"])
        self.end_s = self.start_s + float(params["fault.duration_s"])
        m = read_mcap(out / "recording.mcap", TOPICS)
        self.events = []
        for _, ev in m["/cryocooler/events"]:
            fields = {kv.key: kv.value for kv in ev.values}
            self.events.append((float(fields["time_s"]), ev.name, fields, ev.message))
        self.ctrl = [parse_state(s) for _, s in m["/cryocooler/controller/state"]]
        self.current = [c.data for _, c in m["/cryocooler/cmd/current_a"]]
        self.hk = [parse_state(s) for _, s in m["/cryocooler/tm/housekeeping"]]
        self.plant = [parse_state(s) for _, s in m["/cryocooler/plant/state"]]

    def limit_events(self, name: str, check: str) -> list[float]:
        return [t for t, n, f, _ in self.events if n == name and f.get("check") == check]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    out: dict[str, Run] = {}
    for kind in FAULTS:
        d = tmp_path_factory.mktemp(f"fault_{kind}")
        proc = subprocess.run([executable("cryocooler"), "run", str(config_path(f"scenarios/fault_{kind}.yaml")),
                               "--out", str(d), "--json", "--quiet"], capture_output=True, text=True, timeout=180)
        assert proc.returncode == 0, f"{kind}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}"
        out[kind] = Run(kind, d, json.loads(proc.stdout))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("kind", FAULTS)
def test_run_completes_and_fault_is_applied(runs, kind):
    r = runs[kind]
    assert r.summary["completed"] is True, r.summary["failures"]
    during = [p for p in r.plant if r.start_s + 1.0 <= p["time_s"] < r.end_s]
    before = [p for p in r.plant if p["time_s"] < r.start_s]
    assert during and before
    assert {p["sensor_fault"] for p in during} <= {kind, "invalid"} and before[-1]["sensor_fault"] in (kind, "invalid")
    if kind in INVALID or kind == "dropout":
        assert all(p["sensor_valid"] is False for p in during)
    else:
        assert all(p["sensor_valid"] is True for p in during)


@pytest.mark.slow
@pytest.mark.parametrize("kind", FAULTS)
def test_current_command_within_limits_and_controller_state_finite(runs, kind):
    r = runs[kind]
    assert len(r.current) >= 0.9 * r.scenario.duration_s / CTRL["sample_period_s"]
    assert all(math.isfinite(c) and I_MIN - 1e-12 <= c <= I_MAX + 1e-12 for c in r.current)
    for s in r.ctrl:
        for key in ("current_a", "p_term", "i_term", "measurement_k", "setpoint_k"):
            assert math.isfinite(s[key]), (kind, s["time_s"], key, s[key])


@pytest.mark.slow
@pytest.mark.parametrize("kind", (*INVALID, "dropout"))
def test_invalid_or_missing_samples_never_reach_the_integrator(runs, kind):
    r = runs[kind]
    before = [s for s in r.ctrl if s["time_s"] < r.start_s]
    during = [s for s in r.ctrl if r.start_s <= s["time_s"] < r.end_s]
    # the controller's measurement stays the last valid (pre-fault) one for the whole fault
    assert len({s["measurement_k"] for s in during}) == 1
    rejected = during[-1]["rejected_samples"] - before[-1]["rejected_samples"]
    if kind == "dropout":
        assert rejected == 0  # nothing arrives, nothing to reject
    else:
        n_fault_samples = round((r.end_s - r.start_s) / SENSOR_PERIOD_S)
        assert abs(rejected - n_fault_samples) <= 2, rejected
    # while still closed loop, the integrator did not move on an invalid sample
    closed = [s for s in during if s["mode"] == "closed_loop"]
    for a, b in itertools.pairwise(closed):
        assert abs(b["i_term"] - a["i_term"]) < 1e-9


@pytest.mark.slow
def test_dropout_makes_the_controller_stale_with_its_configured_output(runs):
    r = runs["dropout"]
    ctrl = r.scenario.controller_overrides
    assert ctrl["stale.action"] == "reduce"
    stale_after_s = CTRL["stale.periods"] * CTRL["sample_period_s"]
    during = [s for s in r.ctrl if r.start_s <= s["time_s"] < r.end_s]
    first_stale = next(s["time_s"] for s in during if s["stale"])
    assert first_stale - r.start_s <= stale_after_s + CTRL["sample_period_s"] + 1e-6
    assert all(s["stale"] for s in during if s["time_s"] >= first_stale)
    # the configured safe output: never more than the reduced current while stale
    assert all(s["current_a"] <= ctrl["stale.reduced_current_a"] + 1e-9 for s in during if s["stale"])
    after = [s for s in r.ctrl if s["time_s"] >= r.end_s + 2 * CTRL["sample_period_s"]]
    assert after and not any(s["stale"] for s in after)


def _hk_at(r: Run, t0: float, t1: float) -> list[dict[str, Any]]:
    return [h for h in r.hk if t0 <= h["time_s"] < t1]


@pytest.mark.slow
@pytest.mark.parametrize("kind", (*INVALID, "dropout"))
def test_sensor_check_trips_within_persistence_goes_safe_and_recovers(runs, kind):
    r = runs[kind]
    trips = r.limit_events("LIMIT_VIOLATED", "sensor")
    assert trips, [e[:2] for e in r.events]
    persistence = GW["health.sensor.persistence"]
    if kind == "dropout":  # stale after sensor.stale_s, then one evaluation per housekeeping tick
        budget = GW["sensor.stale_s"] + (persistence + 1) / GW["tm.rate_hz"]
    else:  # one evaluation per invalid sample
        budget = persistence * SENSOR_PERIOD_S
    assert r.start_s <= trips[0] <= r.start_s + budget + 1e-6, (trips[0], budget)
    safe = [t for t, n, _, _ in r.events if n == "SAFE_ENTERED"]
    assert safe and safe[0] == pytest.approx(trips[0])
    hk = _hk_at(r, trips[0] + 1.0, r.end_s)
    assert hk and all(h["mode"] == "SAFE" and h["health"] in ("ERROR", "STALE") for h in hk)
    assert all("sensor" in str(h["tripped_checks"]) for h in hk)
    # recovery: reported within recovery_persistence valid samples of the fault's end
    rec = [t for t in r.limit_events("LIMIT_RECOVERED", "sensor") if t >= r.end_s]
    assert rec and rec[0] <= r.end_s + (GW["health.recovery_persistence"] + 1) * SENSOR_PERIOD_S + 1e-6
    # after clear_safe and the new cool-down, the loop is back at the set-point
    tail = [h for h in r.hk if h["time_s"] >= r.scenario.duration_s - 30.0]
    assert all(h["mode"] == "IMAGING" for h in tail)
    assert all(abs(h["cold_tip_k"] - 145.0) < 0.3 for h in tail)


@pytest.mark.slow
def test_noise_burst_trips_stability_and_recovers(runs):
    r = runs["noise_burst"]
    trips = [t for t in r.limit_events("LIMIT_VIOLATED", "stability") if t >= r.start_s]
    assert trips and trips[0] <= r.start_s + GW["health.stability.persistence"] * CTRL["sample_period_s"] + 1e-6
    hk = _hk_at(r, trips[0] + 1.0, r.end_s)
    assert all(h["health"] == "WARN" and "stability" in str(h["tripped_checks"]) for h in hk)
    assert any(t > trips[0] for t in r.limit_events("LIMIT_RECOVERED", "stability"))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ("stuck", "drift"))
def test_stuck_and_drift_are_detected_during_the_fault(runs, kind):
    """stuck: ``frozen`` (the noisy reading repeats exactly) trips after its persistence of repeats, action SAFE;
    drift: ``drift`` (drive current off the load line of the reading) trips during the fault, action event."""
    r = runs[kind]
    check = {"stuck": "frozen", "drift": "drift"}[kind]
    n = GW[f"health.{check}.persistence"]
    # no false trip of the new checks before the fault (the loop has been closed since ~2 s)
    assert not [t for c in ("frozen", "drift") for t in r.limit_events("LIMIT_VIOLATED", c) if t < r.start_s]
    trips = [t for t in r.limit_events("LIMIT_VIOLATED", check) if r.start_s <= t < r.end_s]
    assert trips, [e[:2] for e in r.events]
    if kind == "stuck":  # the first stuck sample already repeats the last live one: n repeats, one per sample
        assert trips[0] <= r.start_s + n * SENSOR_PERIOD_S + 1e-6, trips[0]
        safe = [t for t, name, _, _ in r.events if name == "SAFE_ENTERED"]
        assert GW["health.frozen.action"] == "safe" and safe and safe[0] == pytest.approx(trips[0])
        hk = _hk_at(r, trips[0] + 1.0, r.end_s)  # frozen is not monitored in SAFE: cleared there, the cause stays
        assert hk and all(h["mode"] == "SAFE" and h["health"] == "ERROR" and h["safe_cause"] == "frozen" for h in hk)
    else:  # a full window after the drive has left the line, then n violating current samples
        assert trips[0] >= r.start_s + (n - 1) * CTRL["sample_period_s"] - 1e-6, trips[0]
        assert GW["health.drift.action"] == "event"
        hk = _hk_at(r, trips[0] + 1.0, r.end_s)
        assert hk and all(h["mode"] == "IMAGING" and h["health"] == "WARN" for h in hk)
        assert all("drift" in str(h["tripped_checks"]) for h in hk)


# -- (2) run-time injection through SetParameters on a real-time graph ----------------------------------------------

@pytest.fixture(scope="module")
def realtime_graph(tmp_path_factory: pytest.TempPathFactory):
    from cryocooler_ros.supervisor import Child, Supervisor

    common = {"lockstep": False}
    children = [
        Child("plant_simulator", "plant_simulator", [config_path("plant.yaml")],
              {**common, "sim.initial_cold_tip_k": 145.0}),
        Child("controller", "controller", [config_path("controller.yaml")],
              {**common, "startup.mode": "open_loop", "startup.current_a": 1.69, "startup.setpoint_k": 145.0}),
        Child("tctm_gateway", "tctm_gateway", [config_path("tctm_gateway.yaml")],
              {**common, "initial_mode": "OPEN_LOOP", "open_loop_current_a": 1.69, "setpoint_k": 145.0}),
    ]
    sup = Supervisor(children, tmp_path_factory.mktemp("rt_logs"))
    sup.start_all()
    try:
        yield sup
    finally:
        sup.stop_all()


@pytest.mark.slow
def test_runtime_injection_via_set_parameters(realtime_graph):
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_msgs.msg import Float64

    from cryocooler_ros.ros.client import GraphClient
    from cryocooler_ros.ros.qos import EVENTS

    with GraphClient("fault_injector") as c:
        for n in ("plant_simulator", "controller", "tctm_gateway"):
            assert c.wait_for_node(n, 20.0), n
        ctrl = c.subscribe(DiagnosticStatus, "/cryocooler/controller/state")
        hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
        cur = c.subscribe(Float64, "/cryocooler/cmd/current_a")
        events = c.subscribe(DiagnosticStatus, "/cryocooler/events", EVENTS)
        assert c.spin_until(lambda: len(hk) >= 2 and len(ctrl) >= 2, 15.0)
        res = c.set_parameters("tctm_gateway", {"mode": "IMAGING"})
        assert res[0].successful, res[0].reason
        assert c.spin_until(lambda: parse_state(ctrl[-1])["mode"] == "closed_loop", 10.0)
        c.spin_for(3.0)
        before = parse_state(ctrl[-1])
        # NaN readings, at once and until cleared
        res = c.set_parameters("plant_simulator", {"fault.sensor": "nan", "fault.start_s": 0.0,
                                                   "fault.duration_s": 0.0})
        assert res[0].successful, res[0].reason
        n_ev = len(events)

        def tripped() -> bool:
            return any(e.name == "LIMIT_VIOLATED" and any(kv.key == "check" and kv.value == "sensor"
                                                          for kv in e.values) for e in events[n_ev:])
        t0 = time.monotonic()
        assert c.spin_until(tripped, 10.0), [e.name for e in events]
        detect_s = time.monotonic() - t0
        n_ctrl = len(ctrl)
        assert c.spin_until(lambda: parse_state(hk[-1])["mode"] == "SAFE", 5.0)
        c.spin_for(3.0)  # at least two controller periods (1.2 s)
        mid = parse_state(ctrl[-1])
        assert mid["rejected_samples"] > before["rejected_samples"]
        # once the fault is seen, no NaN reaches the controller: its last valid measurement stays frozen
        during = [parse_state(s)["measurement_k"] for s in ctrl[n_ctrl:]]
        assert len(during) >= 2 and len(set(during)) == 1, during
        assert parse_state(hk[-1])["health"] in ("ERROR", "STALE")
        # dropout: the controller goes stale
        assert c.set_parameters("plant_simulator", {"fault.sensor": "dropout"})[0].successful
        assert c.spin_until(lambda: parse_state(ctrl[-1])["stale"] is True, 10.0)
        # cleared: recovery reported
        n_ev = len(events)
        assert c.set_parameters("plant_simulator", {"fault.sensor": "none"})[0].successful
        assert c.spin_until(lambda: any(e.name == "LIMIT_RECOVERED" for e in events[n_ev:]), 10.0)
        assert c.spin_until(lambda: parse_state(ctrl[-1])["stale"] is False, 5.0)
        assert all(math.isfinite(m.data) and I_MIN <= m.data <= I_MAX for m in cur)
        assert detect_s < 5.0


@pytest.mark.slow
def test_runtime_fault_with_a_duration_ends_by_itself(realtime_graph):
    """``fault.duration_s`` with ``fault.start_s`` 0 on a real-time graph (wall clock, not from 0)."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from cryocooler_ros.ros.client import GraphClient

    with GraphClient("fault_injector") as c:
        assert c.wait_for_node("plant_simulator", 20.0)
        plant = c.subscribe(DiagnosticStatus, "/cryocooler/plant/state")
        assert c.spin_until(lambda: len(plant) >= 1, 10.0)
        res = c.set_parameters("plant_simulator", {"fault.sensor": "short", "fault.start_s": 0.0,
                                                   "fault.duration_s": 3.0})
        assert res[0].successful, res[0].reason
        n = len(plant)
        assert c.spin_until(lambda: any(parse_state(p)["sensor_valid"] is False for p in plant[n:]), 5.0)
        n = len(plant)
        assert c.spin_until(lambda: len(plant) > n + 1 and parse_state(plant[-1])["sensor_valid"] is True, 8.0)
        assert c.set_parameters("plant_simulator", {"fault.sensor": "none"})[0].successful
