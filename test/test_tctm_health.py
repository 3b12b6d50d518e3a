"""Health checks: each trips after exactly its persistence, takes its action, and recovers."""

from __future__ import annotations

from pathlib import Path

import pytest

from cryocooler_ros.paramspec import defaults
from cryocooler_ros.tctm.dictionary import load_dictionary
from cryocooler_ros.tctm.gateway_core import GatewayCore
from cryocooler_ros.tctm.params import GATEWAY_PARAMS

REPO = Path(__file__).resolve().parents[1]
D = load_dictionary(REPO / "config" / "tctm_dictionary.yaml")
P = defaults(GATEWAY_PARAMS)
SP = P["setpoint_k"]
REC = P["health.recovery_persistence"]


def core_in(mode: str, **overrides) -> GatewayCore:
    g = GatewayCore({**P, **overrides}, D)
    for m in {"OFF": [], "COOLDOWN": ["COOLDOWN"], "IMAGING": ["COOLDOWN", "IMAGING"],
              "STANDBY": ["COOLDOWN", "STANDBY"], "OPEN_LOOP": ["OPEN_LOOP"]}[mode]:
        assert g.submit_tc("mode", m).accepted
    g.pop_events()
    return g


def names(g: GatewayCore) -> list[str]:
    return [e.name for e in g.pop_events()]


def feed(g: GatewayCore, t0: float, n: int, **tm) -> float:
    for i in range(n):
        g.on_sample(t0 + i, dict(tm))
    return t0 + n


@pytest.mark.parametrize(
    ("check", "mode", "bad", "good"),
    [
        ("cold_tip_high", "IMAGING", {"cold_tip_k": P["cold_tip_high_limit_k"] + 1}, {"cold_tip_k": SP}),
        ("cold_tip_low", "OPEN_LOOP", {"cold_tip_k": P["cold_tip_low_limit_k"] - 1}, {"cold_tip_k": SP}),
        ("sensor", "IMAGING", {"cold_tip_k": float("nan")}, {"cold_tip_k": SP}),
        ("sensor", "STANDBY", {"cold_tip_k": SP, "sensor_valid": False}, {"cold_tip_k": P["standby_setpoint_k"]}),
    ],
)
def test_sample_checks_trip_after_persistence_and_recover(check, mode, bad, good):
    g = core_in(mode)
    n = P[f"health.{check}.persistence"]
    action = P[f"health.{check}.action"]
    t = feed(g, 0.0, 3, **good)
    names(g)
    t = feed(g, t, n - 1, **bad)
    assert check not in g.housekeeping(t)["tripped_checks"]
    assert "LIMIT_VIOLATED" not in names(g)
    t = feed(g, t, 1, **bad)
    ev = names(g)
    assert "LIMIT_VIOLATED" in ev
    hk = g.housekeeping(t)
    if action == "safe":
        assert g.mode == "SAFE" and "SAFE_ENTERED" in ev
        assert hk["health"] == ("STALE" if check == "sensor" else "ERROR")  # invalid samples also age the last one
        assert hk["safe_cause"] == check
    else:
        assert g.mode == mode and check in hk["tripped_checks"] and hk["health"] == "WARN"
    if g.mode == "SAFE" and check not in hk["tripped_checks"]:
        return  # not monitored in SAFE: cleared on entry (reported)
    t = feed(g, t, REC - 1, **good)
    assert check in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, 1, **good)
    assert "LIMIT_RECOVERED" in names(g)
    assert check not in g.housekeeping(t)["tripped_checks"]


def test_cold_tip_low_goes_safe_with_reduced_drive():
    g = core_in("OPEN_LOOP")
    feed(g, 0.0, P["health.cold_tip_low.persistence"], cold_tip_k=P["cold_tip_low_limit_k"] - 0.5)
    assert g.mode == "SAFE"
    assert g.controller_targets()["open_loop_current_a"] == P["safe.current_a"]
    # still too cold in SAFE: stays tripped; clear_safe re-arms, the fault trips again after its persistence
    assert g.submit_tc("clear_safe").accepted and g.mode == P["safe.exit_mode"]


def test_safe_action_suppressed_in_off():
    g = core_in("OFF")
    feed(g, 0.0, P["health.sensor.persistence"], cold_tip_k=float("nan"))
    assert g.mode == "OFF" and "sensor" in g.housekeeping(3.0)["tripped_checks"]


def test_stale_sensor_detected_by_tick():
    g = core_in("IMAGING")
    g.on_sample(0.0, {"cold_tip_k": SP})
    stale = P["sensor.stale_s"]
    assert g.housekeeping(stale)["health"] != "STALE"
    n = P["health.sensor.persistence"]
    for i in range(n - 1):
        g.housekeeping(stale + 1 + i)
    assert g.mode == "IMAGING"
    hk = g.housekeeping(stale + n)
    assert hk["health"] == "STALE" and g.mode == "SAFE" and hk["safe_cause"] == "sensor"


def test_stability_trips_only_after_armed_and_recovers():
    g = core_in("IMAGING")
    band = P["stability_band_k"]
    n = P["health.stability.persistence"]
    t = feed(g, 0.0, 50, cold_tip_k=SP + 5 * band)  # settling: not armed yet
    assert "stability" not in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, 1, cold_tip_k=SP, filtered_setpoint_k=SP)
    t = feed(g, t, n - 1, cold_tip_k=SP + 2 * band, filtered_setpoint_k=SP)
    assert "stability" not in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, 1, cold_tip_k=SP + 2 * band, filtered_setpoint_k=SP)
    assert "stability" in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, REC, cold_tip_k=SP + 0.5 * band, filtered_setpoint_k=SP)
    assert "stability" not in g.housekeeping(t)["tripped_checks"]
    # the reference is the filtered set-point: tracking a filtered step is no violation
    assert g.submit_tc("setpoint_k", SP + 1).accepted
    t = feed(g, t, 3 * n, cold_tip_k=SP + 0.3, filtered_setpoint_k=SP + 0.3)
    assert "stability" not in g.housekeeping(t)["tripped_checks"]


def test_saturation_too_long():
    g = core_in("IMAGING")
    limit = P["saturation_limit_s"]
    t = feed(g, 0.0, int(limit) + 1, cold_tip_k=SP, saturated=True)  # saturated for exactly limit s
    assert "saturation" not in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, 1, cold_tip_k=SP, saturated=True)
    assert "saturation" in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, REC, cold_tip_k=SP, saturated=False)
    assert "saturation" not in g.housekeeping(t)["tripped_checks"]
    # without a saturated flag the current command is compared with health.saturation.high_a
    g2 = core_in("IMAGING")
    feed(g2, 0.0, int(limit) + 2, cold_tip_k=SP, current_a=P["health.saturation.high_a"])
    assert "saturation" in g2.housekeeping(limit + 2)["tripped_checks"]


def test_stall_in_cooldown():
    g = core_in("COOLDOWN")
    w = P["health.stall.window_s"]
    need = P["stall_min_drop_k"]
    n = P["health.stall.persistence"]
    temp, t = 250.0, 0.0
    g.on_sample(t, {"cold_tip_k": temp})
    for k in range(n):
        assert "stall" not in g.housekeeping(t)["tripped_checks"], k
        t += w
        temp -= 0.5 * need
        g.on_sample(t, {"cold_tip_k": temp})
    assert "stall" in g.housekeeping(t)["tripped_checks"]
    for _ in range(REC):
        t += w
        temp -= 2 * need
        g.on_sample(t, {"cold_tip_k": temp})
    assert "stall" not in g.housekeeping(t)["tripped_checks"]


def test_check_cleared_when_mode_stops_monitoring_it():
    g = core_in("IMAGING")
    feed(g, 0.0, P["health.cold_tip_high.persistence"], cold_tip_k=P["cold_tip_high_limit_k"] + 1)
    assert "cold_tip_high" in g.housekeeping(10.0)["tripped_checks"]
    names(g)
    assert g.submit_tc("mode", "OPEN_LOOP").accepted
    assert "LIMIT_RECOVERED" in names(g)
    assert g.housekeeping(10.0)["tripped_checks"] == ""


def test_threshold_tc_changes_the_check():
    g = core_in("IMAGING")
    limit = P["standby_setpoint_k"] + 1  # must stay above both set-points
    assert g.submit_tc("cold_tip_high_limit_k", limit).accepted
    feed(g, 0.0, P["health.cold_tip_high.persistence"], cold_tip_k=limit + 0.5)
    assert "cold_tip_high" in g.housekeeping(10.0)["tripped_checks"]


def test_action_configurable():
    g = core_in("IMAGING", **{"health.cold_tip_high.action": "safe"})
    feed(g, 0.0, P["health.cold_tip_high.persistence"], cold_tip_k=P["cold_tip_high_limit_k"] + 1)
    assert g.mode == "SAFE"
