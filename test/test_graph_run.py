"""The running graph over real processes and DDS, in lock-step simulated time (issue 7)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from conftest import executable

from cryocooler_ros.recording import mcap_summary, read_csv_channels

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _run(scenario: str, out: Path, timeout_s: float = 240.0) -> dict:
    proc = subprocess.run([executable("cryocooler"), "run", scenario, "--out", str(out), "--json", "--quiet"],
                          capture_output=True, text=True, timeout=timeout_s)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    a, b = tmp_path_factory.mktemp("run_a"), tmp_path_factory.mktemp("run_b")
    summary = _run("smoke_short", a)
    _run("smoke_short", b)
    return a, b, summary


def test_scenario_completes_and_controls(two_runs):
    a, _, summary = two_runs
    assert summary["completed"] is True
    assert summary["sim_time_s"] >= 599.0
    ch = read_csv_channels(a / "housekeeping.csv")
    t, temp, mode = ch["time_s"], ch["cold_tip_k"], ch["mode"]
    assert len(t) >= 590
    assert "IMAGING" in set(mode)
    # closed loop holds the set-point before the step and follows the step to 143 K afterwards
    before = (t > 250) & (t < 300)
    after = (t > 520) & (t < 555)
    assert abs(temp[before].mean() - 145.0) < 0.1
    assert abs(temp[after].mean() - 143.0) < 0.2
    assert any(p.endswith(".png") for p in summary["files"]["plots"].split(", "))


def test_two_runs_record_identical_data(two_runs):
    a, b, _ = two_runs
    assert (a / "housekeeping.csv").read_bytes() == (b / "housekeeping.csv").read_bytes()
    assert (a / "controller_samples.csv").read_bytes() == (b / "controller_samples.csv").read_bytes()
    samples = read_csv_channels(a / "controller_samples.csv")
    assert len(samples["time_s"]) == 501  # t = 0, 1.2, ..., 600 s: one row per control period
    assert all(0.0 <= c <= 2.2 for c in samples["current_a"])


def test_scheduled_tc_reaches_the_controller_sample_at_its_time(two_runs):
    """smoke_short steps the set-point to 143 K at 300 s, a controller sample time (250 x 1.2 s): the gateway blocks at
    that tick (its look-ahead knows the script), so the sample at 300 s already uses it and the one before does not."""
    a, _, _ = two_runs
    s = read_csv_channels(a / "controller_samples.csv")
    at = {round(t, 6): sp for t, sp in zip(s["time_s"], s["setpoint_k"], strict=True)}
    assert at[298.8] == 145.0
    assert at[300.0] == 143.0


def test_gateway_decision_reaches_the_controller_at_its_next_tick(two_runs):
    """The cool-down hand-over is decided by the gateway at a housekeeping time t from telemetry; the look-ahead
    forwards it at the gateway's next tick t + 1 s (the TM period), so the first closed-loop sample is the first
    control period at or after t + 1 s, and every sample before it is still open loop."""
    a, _, _ = two_runs
    hk = read_csv_channels(a / "housekeeping.csv")
    t_handover = float(hk["time_s"][list(hk["mode"]).index("IMAGING")])
    s = read_csv_channels(a / "controller_samples.csv")
    times, modes = [float(t) for t in s["time_s"]], list(s["mode"])
    first = times[modes.index("closed_loop")]
    expected = min(t for t in times if t >= t_handover + 1.0 - 1e-9)
    assert first == pytest.approx(expected, abs=1e-9)
    assert all(m == "open_loop" for t, m in zip(times, modes, strict=True) if t_handover - 1.0 < t < first)


def test_recording_has_every_topic_without_gaps(two_runs):
    a, _, _ = two_runs
    summary = mcap_summary(a / "recording.mcap")
    topics = summary["topics"]
    for topic in ("/cryocooler/sensor/temperature", "/cryocooler/cmd/current_a", "/cryocooler/load/heat_w",
                  "/cryocooler/plant/state", "/cryocooler/controller/state", "/diagnostics",
                  "/cryocooler/tm/housekeeping"):
        assert topics[topic]["message_count"] > 0, topic
    # the typed TM channels (written from each housekeeping packet) are as complete as the packets themselves
    from cryocooler_ros.nodes.tctm_gateway import TYPED_CHANNELS

    hk = topics["/cryocooler/tm/housekeeping"]
    for channel in TYPED_CHANNELS:
        typed = topics[f"/cryocooler/tm/{channel}"]
        assert (typed["message_count"], typed["missing"]) == (hk["message_count"], 0), channel
    ch = read_csv_channels(a / "housekeeping.csv")
    seq = ch["sequence"]
    assert list(seq) == list(range(int(seq[0]), int(seq[0]) + len(seq))), "housekeeping sequence has a gap"


def test_plant_sees_the_load_profile_sample_by_sample_in_simulated_time(two_runs):
    """The 220.5 mW pulse of smoke_short starts at 560 s: every plant state (1 s grid) carries exactly the profile's
    load. A state at t reports the input held over the step that ends at t (the plant advances to t, then the
    injector acts at t), so the pulse shows from the 561 s state to the 605 s one: applied on [560, 605)."""
    from cryocooler_ros.nodes.common import parse_state
    from cryocooler_ros.recording import read_mcap

    a, _, _ = two_runs
    states = [parse_state(m) for _, m in read_mcap(a / "recording.mcap", ["/cryocooler/plant/state"])[
        "/cryocooler/plant/state"]]
    assert len(states) >= 600
    for s in states:
        expected = 0.2205 if 560.0 < s["time_s"] <= 605.0 else 0.0
        assert s["load_w"] == pytest.approx(expected, abs=1e-12), s["time_s"]


def test_every_component_reported_alive_in_simulated_time(two_runs):
    """The gateway's component health stays OK for all three peers once the graph runs (the load injector, which
    publishes on change in lock-step, sends a heartbeat state)."""
    from cryocooler_ros.nodes.common import parse_state
    from cryocooler_ros.recording import read_mcap

    a, _, _ = two_runs
    hk = [parse_state(m) for _, m in read_mcap(a / "recording.mcap", ["/cryocooler/tm/housekeeping"])[
        "/cryocooler/tm/housekeeping"]]
    late = [h for h in hk if h["time_s"] >= 10.0]
    assert len(late) > 500
    bad = [(h["time_s"], h["components"]) for h in late if "STALE" in str(h["components"])]
    assert not bad, bad[:3]
