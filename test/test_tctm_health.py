"""Health checks: each trips after exactly its persistence, takes its action, and recovers."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cryocooler_ros.errors import ConfigError
from cryocooler_ros.paramspec import defaults
from cryocooler_ros.tctm.dictionary import load_dictionary
from cryocooler_ros.tctm.gateway_core import GatewayCore
from cryocooler_ros.tctm.params import GATEWAY_PARAMS, load_gateway_params

REPO = Path(__file__).resolve().parents[1]
D = load_dictionary(REPO / "config" / "tctm_dictionary.yaml")
P = defaults(GATEWAY_PARAMS)
SP = P["setpoint_k"]
REC = P["health.recovery_persistence"]
#: Synthetic, noise-free readings repeat exactly: checks other than ``frozen`` are tested with it off.
NO_FROZEN = {"health.frozen.enabled": False}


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
    g = core_in("IMAGING", **NO_FROZEN)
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
    g = core_in("IMAGING", **NO_FROZEN)
    limit = P["saturation_limit_s"]
    t = feed(g, 0.0, int(limit) + 1, cold_tip_k=SP, saturated=True)  # saturated for exactly limit s
    assert "saturation" not in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, 1, cold_tip_k=SP, saturated=True)
    assert "saturation" in g.housekeeping(t)["tripped_checks"]
    t = feed(g, t, REC, cold_tip_k=SP, saturated=False)
    assert "saturation" not in g.housekeeping(t)["tripped_checks"]
    # without a saturated flag the current command is compared with health.saturation.high_a
    g2 = core_in("IMAGING", **NO_FROZEN)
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


# -- frozen (stuck) reading ------------------------------------------------------------------------------------------
def noisy(k: int) -> float:
    """A live reading: never the same as the one before (steps of a few mK around the set-point)."""
    return SP + 0.005 * ((k % 3) - 1)


def test_frozen_reading_trips_after_persistence_repeats_and_goes_safe():
    g = core_in("IMAGING")
    n = P["health.frozen.persistence"]
    for k in range(5 * n):  # a live reading never trips
        g.on_sample(0.6 * k, {"cold_tip_k": noisy(k)})
    assert "LIMIT_VIOLATED" not in names(g)
    t = 0.6 * 5 * n
    stuck = noisy(5 * n)
    g.on_sample(t, {"cold_tip_k": stuck})
    for k in range(1, n):  # n - 1 repeats: not yet
        g.on_sample(t + 0.6 * k, {"cold_tip_k": stuck})
    assert "LIMIT_VIOLATED" not in names(g) and g.mode == "IMAGING"
    g.on_sample(t + 0.6 * n, {"cold_tip_k": stuck})  # the n-th repeat
    ev = g.pop_events()
    trip = next(e for e in ev if e.name == "LIMIT_VIOLATED")
    assert trip.fields["check"] == "frozen" and trip.fields["count"] == n
    assert P["health.frozen.action"] == "safe" and g.mode == "SAFE"
    assert g.housekeeping(t + 0.6 * n)["safe_cause"] == "frozen"


def test_frozen_recovers_when_the_reading_moves_again():
    g = core_in("IMAGING", **{"health.frozen.action": "event"})
    n = P["health.frozen.persistence"]
    t = feed(g, 0.0, n + 1, cold_tip_k=SP)
    hk = g.housekeeping(t)
    assert "frozen" in hk["tripped_checks"] and hk["health"] == "WARN" and g.mode == "IMAGING"
    names(g)
    for k in range(REC - 1):
        g.on_sample(t + k, {"cold_tip_k": noisy(k)})
    assert "frozen" in g.housekeeping(t + REC)["tripped_checks"]
    g.on_sample(t + REC, {"cold_tip_k": noisy(REC)})
    assert "LIMIT_RECOVERED" in names(g)
    assert "frozen" not in g.housekeeping(t + REC)["tripped_checks"]


@pytest.mark.parametrize(("mode", "overrides", "temp"), [
    ("OPEN_LOOP", {}, SP), ("COOLDOWN", {}, SP + 2 * P["cooldown.handover_band_k"]), ("IMAGING", NO_FROZEN, SP)])
def test_frozen_not_evaluated_open_loop_or_when_disabled(mode, overrides, temp):
    g = core_in(mode, **overrides)
    feed(g, 0.0, 3 * P["health.frozen.persistence"], cold_tip_k=temp)
    assert g.mode == mode
    assert not [e for e in g.pop_events() if e.fields.get("check") == "frozen"]


def test_frozen_looks_only_inside_the_stability_band():
    """Stuck outside the band the loop trips stability / saturation; frozen does not count those samples."""
    g = core_in("IMAGING")
    n = P["health.frozen.persistence"]
    far = SP + 2 * P["stability_band_k"]
    feed(g, 0.0, 3 * n, cold_tip_k=far, filtered_setpoint_k=SP)
    assert not [e for e in g.pop_events() if e.fields.get("check") == "frozen"]
    feed(g, 3 * n, n + 1, cold_tip_k=far, filtered_setpoint_k=far)  # the reference reaches it: now it counts
    assert [e.fields["check"] for e in g.pop_events() if e.name == "LIMIT_VIOLATED"] == ["frozen"]


def test_invalid_samples_do_not_break_a_frozen_run():
    """A stuck value with invalid samples in between is still the same stuck value."""
    g = core_in("IMAGING", **{"health.sensor.persistence": 1000})
    n = P["health.frozen.persistence"]
    for k in range(n + 1):
        g.on_sample(float(k), {"cold_tip_k": SP})
        g.on_sample(k + 0.5, {"cold_tip_k": float("nan")})
    assert any(e.fields.get("check") == "frozen" for e in g.pop_events() if e.name == "LIMIT_VIOLATED")


# -- drift: drive current against the load line ----------------------------------------------------------------------
CTRL_PERIOD_S = 1.2
SENSOR_PERIOD_S = 0.6


def loop(g: GatewayCore, t0: float, duration_s: float, current, load_w: float | None = None,
         temp=noisy) -> float:
    """A closed loop as the gateway sees it: readings every 0.6 s, current commands every 1.2 s (``current(t)``),
    optionally one load report at ``t0``."""
    if load_w is not None:
        g.on_sample(t0, {"load_w": load_w})
    k = 0
    while k * SENSOR_PERIOD_S < duration_s:
        t = t0 + k * SENSOR_PERIOD_S
        g.on_sample(t, {"cold_tip_k": temp(k), "sensor_valid": True})
        if k % 2 == 0:
            g.on_sample(t, {"current_a": current(t), "filtered_setpoint_k": SP, "saturated": False})
        k += 1
    return t0 + k * SENSOR_PERIOD_S


def drift_events(g: GatewayCore) -> list[tuple[str, float]]:
    return [(e.name, e.time_s) for e in g.pop_events() if e.fields.get("check") == "drift"]


def test_load_line_current_interpolates_the_table():
    g = core_in("IMAGING")
    ks, amps, per_w = (P[f"health.drift.load_line_{x}"] for x in ("k", "a", "a_per_w"))
    assert g.health.load_line_current_a(ks[2], 0.0) == pytest.approx(amps[2], abs=1e-12)
    mid = 0.5 * (ks[2] + ks[3])
    assert g.health.load_line_current_a(mid, 0.2) == pytest.approx(
        0.5 * (amps[2] + amps[3]) + 0.2 * 0.5 * (per_w[2] + per_w[3]), abs=1e-12)
    assert g.health.load_line_current_a(ks[0] - 0.1, 0.0) is None
    assert g.health.load_line_current_a(ks[-1] + 0.1, 0.0) is None


def test_load_line_table_is_the_calibrated_plants():
    """The shipped table is the plant's steady state (config/plant.yaml): re-derive it if the plant is re-fitted."""
    from cryocooler_ros.model.params import PlantParams
    from cryocooler_ros.model.steady_state import current_for_cold_tip

    plant = PlantParams.load(REPO / "config" / "plant.yaml")
    shipped = load_gateway_params(REPO / "config" / "tctm_gateway.yaml")
    temps = shipped["health.drift.load_line_k"]
    amps = [current_for_cold_tip(plant, t) for t in temps]
    per_w = [(current_for_cold_tip(plant, t, 0.1) - i0) / 0.1 for t, i0 in zip(temps, amps, strict=True)]
    derived = f"load_line_a: {[round(a, 4) for a in amps]}, load_line_a_per_w: {[round(w, 3) for w in per_w]}"
    assert shipped["health.drift.load_line_a"] == pytest.approx(amps, abs=1e-3), derived
    assert shipped["health.drift.load_line_a_per_w"] == pytest.approx(per_w, abs=1e-2), derived


def test_drift_silent_on_the_load_line_with_and_without_load():
    g = core_in("IMAGING")
    line = g.health.load_line_current_a
    t = loop(g, 0.0, 600.0, lambda t: line(SP, 0.0) + 0.004 * math.sin(t))
    t = loop(g, t, 600.0, lambda t: line(SP, 0.3) - 0.004 * math.cos(t), load_w=0.3)
    assert drift_events(g) == []


def test_drift_trips_when_the_drive_leaves_the_load_line_and_recovers():
    g = core_in("IMAGING")
    tol, settle, window = (P[f"health.drift.{x}"] for x in ("tolerance_a", "settle_s", "window_s"))
    n = P["health.drift.persistence"]
    off = g.health.load_line_current_a(SP, 0.0) + 2 * tol
    t = loop(g, 0.0, settle - 1.0, lambda t: off)  # not evaluated before settle_s
    assert drift_events(g) == []
    t = loop(g, t, window + n * CTRL_PERIOD_S, lambda t: off)
    ev = drift_events(g)
    assert [e[0] for e in ev] == ["LIMIT_VIOLATED"]
    assert settle <= ev[0][1] <= settle + (n + 1) * CTRL_PERIOD_S  # window filled since t = 0
    hk = g.housekeeping(t)
    assert "drift" in hk["tripped_checks"] and hk["health"] == "WARN" and g.mode == "IMAGING"
    # back on the line: recovered once the window mean is inside the tolerance for recovery_persistence samples
    t = loop(g, t, window + (REC + 1) * CTRL_PERIOD_S, lambda t: off - 2 * tol)
    assert "LIMIT_RECOVERED" in [e[0] for e in drift_events(g)]


def test_drift_trip_time_from_window_and_persistence():
    """Off the line by 2 x tolerance from a settled start: trips within window + persistence current samples."""
    g = core_in("IMAGING")
    tol, settle, window = (P[f"health.drift.{x}"] for x in ("tolerance_a", "settle_s", "window_s"))
    n = P["health.drift.persistence"]
    line = g.health.load_line_current_a(SP, 0.0)
    step_s = settle + 2 * window
    t = loop(g, 0.0, step_s, lambda t: line)
    loop(g, t, 3 * window, lambda t: line + 4 * tol)
    ev = drift_events(g)
    assert ev and ev[0][0] == "LIMIT_VIOLATED"
    assert step_s < ev[0][1] <= step_s + window + n * CTRL_PERIOD_S


@pytest.mark.parametrize("change", ["load", "setpoint", "mode"])
def test_drift_waits_settle_after_a_load_setpoint_or_mode_change(change):
    g = core_in("IMAGING")
    settle = P["health.drift.settle_s"]
    line = g.health.load_line_current_a
    t = loop(g, 0.0, settle + 60.0, lambda t: line(SP, 0.0))
    if change == "load":
        g.on_sample(t, {"load_w": 0.2})  # the current does not yet follow: transient, not a fault
    elif change == "setpoint":
        assert g.submit_tc("setpoint_k", SP + 0.05).accepted
    else:
        assert g.submit_tc("mode", "STANDBY").accepted and g.submit_tc("mode", "IMAGING").accepted
    names(g)
    t_change = t
    loop(g, t, settle, lambda t: line(SP, 0.0) + 0.05)
    assert drift_events(g) == []
    loop(g, t_change + settle, 60.0, lambda t: line(SP, 0.0) + 0.05)
    assert drift_events(g)


def test_drift_not_evaluated_outside_the_band_or_while_the_setpoint_moves():
    g = core_in("IMAGING")
    band, rate = P["stability_band_k"], P["health.drift.max_setpoint_rate_k_per_s"]
    far = g.health.load_line_current_a(SP, 0.0) + 0.1
    loop(g, 0.0, 600.0, lambda t: far, temp=lambda k: SP + 2 * band + 0.001 * (k % 2))
    assert drift_events(g) == []
    for k in range(1000):  # filtered set-point ramping at twice the allowed rate
        t = 1000.0 + CTRL_PERIOD_S * k
        g.on_sample(t, {"cold_tip_k": noisy(k)})
        g.on_sample(t, {"current_a": far, "filtered_setpoint_k": SP + 2 * rate * CTRL_PERIOD_S * (k % 20)})
    assert drift_events(g) == []


def test_drift_rejects_a_bad_load_line():
    with pytest.raises(ConfigError, match="load_line"):
        GatewayCore({**P, "health.drift.load_line_a": [1.8, 1.7]}, D)
    with pytest.raises(ConfigError, match="must increase"):
        GatewayCore({**P, "health.drift.load_line_k": [140.0, 140.0], "health.drift.load_line_a": [1.8, 1.7],
                     "health.drift.load_line_a_per_w": [1.0, 1.0]}, D)
