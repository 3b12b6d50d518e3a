"""``kill -9`` of each node in turn during IMAGING, in real time, then a restart (issue 8).

The four nodes run under :class:`cryocooler_ros.supervisor.Supervisor` with their shipped params files and ``-p``
overrides (real time, start at the operating point: plant at 145 K, controller and gateway in open loop at the
plant's equilibrium current for 145 K, then the ``mode IMAGING`` TC). Each test kills one node with SIGKILL, checks
that the survivors keep running and report the loss, restarts it and checks that it rejoins and the loop recovers.
The tests run in file order and share the graph.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import pytest

from cryocooler_ros.config import config_path, load_node_params
from cryocooler_ros.control.params import CONTROLLER_PARAMS
from cryocooler_ros.model.params import PlantParams
from cryocooler_ros.model.steady_state import current_for_cold_tip
from cryocooler_ros.nodes.common import parse_state

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CTRL = load_node_params(config_path("controller.yaml"), "controller", CONTROLLER_PARAMS)
I_MIN, I_MAX = CTRL["drive.current_min_a"], CTRL["drive.current_max_a"]
SETPOINT_K = 145.0
COMPONENT_STALE_S = 2.0
REDUCED_A = 1.0
# Start at the plant's own equilibrium for the set-point, so closed loop takes over without a transient.
HOLD_A = round(current_for_cold_tip(PlantParams.load(), SETPOINT_K), 4)
OVERRIDES: dict[str, dict[str, Any]] = {
    "plant_simulator": {"sim.initial_cold_tip_k": SETPOINT_K},
    "controller": {"startup.mode": "open_loop", "startup.current_a": HOLD_A, "startup.setpoint_k": SETPOINT_K,
                   "stale.action": "reduce", "stale.reduced_current_a": REDUCED_A},
    "load_injector": {},
    "tctm_gateway": {"initial_mode": "OPEN_LOOP", "open_loop_current_a": HOLD_A, "setpoint_k": SETPOINT_K,
                     "components.stale_s": COMPONENT_STALE_S},
}
FILES = {"plant_simulator": "plant.yaml", "controller": "controller.yaml", "load_injector": "load_injector.yaml",
         "tctm_gateway": "tctm_gateway.yaml"}


class Graph:
    """The supervised graph and a client collecting its topics."""

    def __init__(self, log_dir: Path) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from std_msgs.msg import Float64

        from cryocooler_ros.ros.client import GraphClient
        from cryocooler_ros.ros.qos import EVENTS
        from cryocooler_ros.supervisor import Child, Supervisor

        self.children = {n: Child(n, n, [config_path(f)], {"lockstep": False, **OVERRIDES[n]})
                         for n, f in FILES.items()}
        self.sup = Supervisor(list(self.children.values()), log_dir)
        self.client = GraphClient("crash_test")
        c = self.client
        self.ctrl = c.subscribe(DiagnosticStatus, "/cryocooler/controller/state")
        self.hk = c.subscribe(DiagnosticStatus, "/cryocooler/tm/housekeeping")
        self.plant = c.subscribe(DiagnosticStatus, "/cryocooler/plant/state")
        self.load = c.subscribe(DiagnosticStatus, "/cryocooler/load/state")
        self.cur = c.subscribe(Float64, "/cryocooler/cmd/current_a")
        self.events = c.subscribe(DiagnosticStatus, "/cryocooler/events", EVENTS)
        self.sup.start_all()

    def last(self, box: list) -> dict[str, Any]:
        return parse_state(box[-1])

    def components(self) -> dict[str, str]:
        return dict(p.split(":") for p in str(self.last(self.hk)["components"]).split(","))

    def wait(self, predicate, timeout_s: float, what: str) -> float:
        t0 = time.monotonic()
        if not self.client.spin_until(lambda: _safe(predicate), timeout_s):
            logs = "\n".join(f"--- {ch.name}:\n{ch.log_tail(8)}" for ch in self.children.values())
            pytest.fail(f"timeout after {timeout_s} s waiting for {what}\n{logs}")
        return time.monotonic() - t0

    def tc(self, name: str, value: Any) -> None:
        res = self.client.set_parameters("tctm_gateway", {name: value})
        assert res[0].successful, res[0].reason

    def kill(self, name: str) -> None:
        self.sup.kill(name)
        assert self.children[name].proc.returncode == -9

    def restart(self, name: str) -> None:
        self.sup.start(self.children[name])

    def event_since(self, n: int, name: str, check: str | None = None) -> bool:
        for e in self.events[n:]:
            fields = {kv.key: kv.value for kv in e.values}
            if e.name == name and (check is None or fields.get("check") == check):
                return True
        return False

    def fresh_measurement(self) -> bool:
        s = self.last(self.ctrl)
        return math.isfinite(float(s["measurement_k"])) and s["stale"] is False

    def settle(self) -> None:
        """Bring the graph back to IMAGING at the set-point: restart any dead node, wait for a fresh measurement
        before closing the loop (a loop closed on no sample holds the reduced current and drifts off), then wait
        until three successive samples are within 0.3 K of the set-point."""
        for child in self.children.values():
            if child.proc is None or child.proc.poll() is not None:
                self.restart(child.name)
        for name in FILES:
            assert self.client.wait_for_node(name, 30.0), name
        self.wait(lambda: len(self.hk) >= 2 and self.fresh_measurement(), 30.0, "a fresh measurement")
        if self.last(self.hk)["mode"] != "IMAGING":
            self.tc("mode", "IMAGING")
        self.wait(lambda: self.last(self.ctrl)["mode"] == "closed_loop", 10.0, "closed loop")
        self.wait(lambda: all(v == "OK" for v in self.components().values()), 20.0, "all components OK")
        self.wait(lambda: len(self.ctrl) >= 3 and all(
            abs(float(parse_state(s)["measurement_k"]) - SETPOINT_K) < 0.3 for s in self.ctrl[-3:]),
            120.0, "the loop settled at the set-point")

    def close(self) -> None:
        try:
            self.sup.stop_all()
        finally:
            self.client.close()


def _safe(predicate) -> bool:
    try:
        return bool(predicate())
    except (IndexError, KeyError, ValueError):
        return False


def _currents_ok(values) -> bool:
    return all(math.isfinite(v) and I_MIN - 1e-12 <= v <= I_MAX + 1e-12 for v in values)


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory):
    g = Graph(tmp_path_factory.mktemp("crash_logs"))
    try:
        yield g
    finally:
        g.close()


@pytest.fixture(autouse=True)
def _settled(graph: Graph) -> None:
    """Each test starts from IMAGING at the set-point with all four nodes alive, so one failure cannot cascade."""
    graph.settle()


def test_kill_load_injector(graph):
    g = graph
    g.kill("load_injector")
    g.wait(lambda: g.components()["load_injector"] == "STALE", COMPONENT_STALE_S + 4.0, "load_injector STALE")
    n = len(g.ctrl)
    g.client.spin_for(2.5)
    assert len(g.ctrl) - n >= 1 and all(parse_state(s)["mode"] == "closed_loop" for s in g.ctrl[n:])
    assert g.last(g.hk)["mode"] == "IMAGING"
    g.restart("load_injector")
    g.wait(lambda: g.components()["load_injector"] == "OK", 20.0, "load_injector back")
    assert _currents_ok(m.data for m in g.cur)


def test_kill_gateway_controller_keeps_mode_and_setpoint(graph):
    g = graph
    g.kill("tctm_gateway")
    n_ctrl, n_hk = len(g.ctrl), len(g.hk)
    g.client.spin_for(5.0)
    alone = [parse_state(s) for s in g.ctrl[n_ctrl:]]
    assert len(alone) >= 3, "controller stopped without the gateway"
    assert len(g.hk) - n_hk <= 1, "housekeeping from a dead gateway"
    assert all(s["mode"] == "closed_loop" and s["setpoint_k"] == SETPOINT_K for s in alone)
    assert all(abs(s["measurement_k"] - SETPOINT_K) < 1.0 for s in alone), [s["measurement_k"] for s in alone]
    # restart: a new gateway boots into its initial mode and commands the controller accordingly
    n_hk = len(g.hk)
    g.restart("tctm_gateway")
    g.wait(lambda: len(g.hk) > n_hk + 1, 20.0, "housekeeping from the restarted gateway")
    assert g.last(g.hk)["mode"] == "OPEN_LOOP"
    g.wait(lambda: all(v == "OK" for v in g.components().values()), 10.0, "components OK")
    n_cur = len(g.cur)
    g.tc("mode", "IMAGING")
    g.wait(lambda: g.last(g.ctrl)["mode"] == "closed_loop", 10.0, "closed loop again")
    g.client.spin_for(4.0)
    steps = [abs(b.data - a.data) for a, b in zip(g.cur[n_cur:], g.cur[n_cur + 1:], strict=False)]
    assert steps and max(steps) < 0.1, f"not bumpless: largest step {max(steps):.3f} A"
    assert abs(g.last(g.hk)["cold_tip_k"] - SETPOINT_K) < 1.0


def test_kill_plant_controller_goes_stale_and_safe(graph):
    g = graph
    n_ev = len(g.events)
    g.kill("plant_simulator")
    stale_s = CTRL["stale.periods"] * CTRL["sample_period_s"]
    g.wait(lambda: g.last(g.ctrl)["stale"] is True, stale_s + 3.0, "controller stale")
    assert g.last(g.ctrl)["current_a"] <= REDUCED_A + 1e-9
    g.wait(lambda: g.components()["plant_simulator"] == "STALE", COMPONENT_STALE_S + 4.0, "plant STALE")
    g.wait(lambda: g.event_since(n_ev, "LIMIT_VIOLATED", "sensor"), 10.0, "sensor check trip")
    g.wait(lambda: g.last(g.hk)["mode"] == "SAFE", 5.0, "SAFE")
    g.client.spin_for(1.5)
    assert all(parse_state(s)["current_a"] <= REDUCED_A + 1e-9 for s in g.ctrl[-2:])
    # restart: samples come back, the recovery is reported, the operator clears SAFE and cools down again
    n_ev = len(g.events)
    g.restart("plant_simulator")
    g.wait(lambda: g.event_since(n_ev, "LIMIT_RECOVERED", "sensor"), 20.0, "sensor recovery")
    g.wait(lambda: g.last(g.ctrl)["stale"] is False, 5.0, "controller fresh")
    from std_srvs.srv import Trigger

    resp = g.client.call(Trigger, "/tctm_gateway/clear_safe", Trigger.Request())
    assert resp.success, resp.message
    g.tc("mode", "COOLDOWN")
    g.wait(lambda: g.last(g.hk)["mode"] == "IMAGING", 20.0, "hand-over to IMAGING")
    g.wait(lambda: abs(g.last(g.hk)["cold_tip_k"] - SETPOINT_K) < 1.0, 20.0, "back near the set-point")
    assert all(v == "OK" for v in g.components().values())
    assert _currents_ok(m.data for m in g.cur)


def test_kill_controller_gateway_reports_stale_and_controller_rejoins(graph):
    g = graph
    g.kill("controller")
    g.wait(lambda: g.components()["controller"] == "STALE", COMPONENT_STALE_S + 4.0, "controller STALE")
    held = g.last(g.plant)["current_a"]
    n_plant = len(g.plant)
    g.client.spin_for(2.0)
    assert len(g.plant) > n_plant and all(parse_state(p)["current_a"] == held for p in g.plant[n_plant:]), \
        "the plant must hold the last valid current command"
    g.restart("controller")
    g.wait(lambda: g.components()["controller"] == "OK", 20.0, "controller back")
    # the restarted controller boots in open loop; the gateway (still in IMAGING) commands it back to closed loop
    g.wait(lambda: g.last(g.ctrl)["mode"] == "closed_loop", 10.0, "controller re-commanded to closed loop")
    assert _currents_ok(m.data for m in g.cur)


def test_fastdds_shm_clean_after_kills(graph):
    import shutil
    import subprocess
    import sys

    g = graph
    tool = shutil.which("fastdds") or str(Path(sys.executable).parent / "fastdds")
    assert Path(tool).exists(), "fastdds tool missing: supervisor.shm_clean() would do nothing"
    g.kill("load_injector")
    shm = Path("/dev/shm")
    before = {p.name for p in shm.glob("fastrtps_*")}
    proc = subprocess.run([tool, "shm", "clean"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    after = {p.name for p in shm.glob("fastrtps_*")}
    assert before - after, "fastdds shm clean removed nothing after a kill -9"
    # the survivors are not disturbed and the killed node comes back
    n_hk = len(g.hk)
    g.restart("load_injector")
    g.wait(lambda: len(g.hk) > n_hk + 2 and g.components()["load_injector"] == "OK", 20.0, "graph after clean")
