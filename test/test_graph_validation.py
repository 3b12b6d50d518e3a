"""``cryocooler validate --graph``: the running graph reproduces the core's experiments (issue 7)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from cryocooler_ros.control.params import load_controller_params
from cryocooler_ros.graph_validation import GRAPH_TOLERANCE_K, GraphProtocol, table1_scenario, table2_scenario
from cryocooler_ros.scenario import parse_scenario


def test_scenarios_are_valid_and_on_the_common_grid():
    proto = GraphProtocol()
    for data in (table1_scenario(proto.table1_order_a, proto.table1_segment_s, 151.26),
                 table2_scenario(1.8, 138.9, (0.1, 0.2, 0.3), 45.0, proto)):
        s = parse_scenario(data)
        times = [step["at_s"] for step in s.tc_script] + [ev.at_s for ev in s.load]
        # every TC and load time is on both the 1 s housekeeping and the 1.2 s controller grid
        assert all(abs(t / 6.0 - round(t / 6.0)) < 1e-9 for t in times), times
        assert s.plant.sensor_noise is False


def _collect_graph(tmp_path, arguments: str) -> dict:
    """``collect_graph(<arguments>, work_dir=tmp_path)`` in a fresh interpreter (its own rclpy context); its JSON."""
    code = ("import json\n"
            "from cryocooler_ros.graph_validation import GraphProtocol, collect_graph\n"
            f"print(json.dumps(collect_graph({arguments}, work_dir={str(tmp_path)!r})))\n")
    try:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    except subprocess.TimeoutExpired as exc:  # fail with the node logs' tails, the evidence of where it stalled
        tails = [f"--- {log}\n" + "\n".join(log.read_text(errors="replace").splitlines()[-15:])
                 for log in sorted(tmp_path.glob("*/logs/*.log"))]
        pytest.fail(f"collect_graph did not finish within {exc.timeout} s\n{exc.stderr}\n" + "\n".join(tails))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.ros
@pytest.mark.slow
def test_graph_agrees_with_core_table2_and_one_table1_row(tmp_path):
    """Table 2 (all rows) and Table 1 at 1.83 A through the graph vs the pure core, within 0.05 K."""
    data = _collect_graph(tmp_path, "parts=('table1', 'table2'), "
                          "proto=GraphProtocol(table1_order_a=(1.83,), table1_segment_s=1200.0)")
    assert [r["current_a"] for r in data["table1"]] == [1.83]
    assert len(data["table2"]) == 3
    for r in data["table1"]:
        assert {"current_a", "paper_k", "model_k", "error_k"} <= set(r)
        assert math.isfinite(r["model_k"])
        assert abs(r["model_k"] - r["core_k"]) <= GRAPH_TOLERANCE_K, r
        assert abs(r["drift_last_60s_k"]) < 0.01, r  # really steady, not still settling
    for r in data["table2"]:
        assert {"load_w", "pulse_s", "paper_peak_k", "model_peak_k", "error_k"} <= set(r)
        assert abs(r["model_peak_k"] - r["core_peak_k"]) <= GRAPH_TOLERANCE_K, r
        assert r["model_peak_k"] > r["baseline_k"] + 0.5  # the pulse did reach the plant
    assert data["graph"]["agree"] is True


@pytest.mark.ros
@pytest.mark.slow
def test_graph_agrees_with_core_on_a_table3_case(tmp_path):
    """One Table 3 case (1-DOF Kp 15: set-point step and 0.5 W pulse) through the graph vs the core: every
    temperature metric within 0.05 K and every time within two controller periods. The graph runs with the gateway's
    health monitoring live and sensor noise off, so a check that misfires on a noise-free reading (it once sent the
    loop to SAFE) shows here."""
    data = _collect_graph(tmp_path, "parts=('table3',), table3_cases=('1dof_kp15',)")
    sample_s = load_controller_params()["sample_period_s"]
    rows = data["table3"]
    assert {r["case"] for r in rows} == {"1dof_kp15"} and len(rows) == 6
    for r in rows:
        assert r["model"] is not None and r["core"] is not None, r
        tol = GRAPH_TOLERANCE_K if r["metric"].endswith("_k") else 2 * sample_s
        assert abs(r["model"] - r["core"]) <= tol, r
    assert data["graph"]["agree"] is True
