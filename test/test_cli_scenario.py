"""``cryocooler scenario list`` and ``cryocooler scenario run FILE --json`` (issue 7)."""

from __future__ import annotations

import json
import math
import subprocess

import pytest
from conftest import REPO, executable

from cryocooler_ros.cli import main


def test_list_shows_every_shipped_scenario(capsys):
    assert main(["scenario", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    names = {r["name"] for r in rows}
    shipped = {p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml")}
    assert shipped <= names


def test_run_refuses_an_unknown_scenario(capsys):
    assert main(["scenario", "run", "no_such_scenario_xyz"]) == 2
    assert "no_such_scenario_xyz" in capsys.readouterr().err


@pytest.mark.ros
@pytest.mark.slow
def test_run_smoke_short_prints_metrics_json(tmp_path):
    proc = subprocess.run([executable("cryocooler"), "scenario", "run", str(REPO / "config/scenarios/smoke_short.yaml"),
                           "--out", str(tmp_path / "run"), "--json"], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = json.loads(proc.stdout)
    assert data["completed"] is True
    m = data["metrics"]
    # the metrics contract (values depend on the plant's calibration, so only their presence and sanity here)
    for key in ("setpoint_steps", "disturbances", "max_deviation_k", "time_in_band_s", "mean_power_w",
                "closed_loop_s", "duration_s"):
        assert key in m, key
    assert m["duration_s"] >= 590.0
    assert isinstance(m["setpoint_steps"], list)
    for st in m["setpoint_steps"]:
        assert {"t_s", "from_k", "to_k", "settling_time_s", "overshoot_k"} <= set(st)
    # smoke_short starts one 220.5 mW pulse at 560 s: at least its leading edge is a disturbance event
    assert any(abs(d["to_w"] - 0.2205) < 1e-6 and 555.0 <= d["t_s"] <= 566.0 for d in m["disturbances"])
    assert math.isfinite(m["mean_power_w"]) and m["mean_power_w"] > 0.0
    if m["closed_loop_s"] > 0:
        assert m["time_in_band_s"] is not None and 0.0 <= m["time_in_band_s"] <= m["closed_loop_s"]
    assert (tmp_path / "run" / "housekeeping.csv").stat().st_size > 0
