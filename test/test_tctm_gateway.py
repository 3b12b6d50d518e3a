"""GatewayCore: every TC accepted with its effect, every class of bad TC rejected changing nothing, counters,
modes and their transition table, hand-over, SAFE, housekeeping."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml

from cryocooler_ros.errors import ConfigError, RangeError
from cryocooler_ros.paramspec import defaults
from cryocooler_ros.tctm.dictionary import MODES, load_dictionary, parse_dictionary
from cryocooler_ros.tctm.gateway_core import GatewayCore
from cryocooler_ros.tctm.modes import TRANSITIONS
from cryocooler_ros.tctm.params import GATEWAY_PARAMS

REPO = Path(__file__).resolve().parents[1]
D = load_dictionary(REPO / "config" / "tctm_dictionary.yaml")
P = defaults(GATEWAY_PARAMS)


def core(**overrides) -> GatewayCore:
    return GatewayCore({**P, **overrides}, D)


def in_mode(mode: str) -> GatewayCore:
    """A core brought into ``mode`` the way an operator would."""
    g = core()
    path = {"OFF": [], "COOLDOWN": ["COOLDOWN"], "STANDBY": ["COOLDOWN", "STANDBY"],
            "IMAGING": ["COOLDOWN", "IMAGING"], "OPEN_LOOP": ["OPEN_LOOP"]}
    if mode == "SAFE":
        assert g.submit_tc("enter_safe").accepted
    for m in path.get(mode, []):
        assert g.submit_tc("mode", m).accepted
    assert g.mode == mode
    g.pop_events()
    return g


# ---- valued TCs: accepted, effect on the core -------------------------------------------------------------------
VALID = {
    "setpoint_k": (145.0, ("settings", "setpoint_k")),
    "standby_setpoint_k": (155.0, ("settings", "standby_setpoint_k")),
    "controller": ("1dof", ("settings", "controller")),
    "kp": (15.0, ("settings", "kp")),
    "ki": (0.5, ("settings", "ki")),
    "filter_a": (0.95, ("settings", "filter_a")),
    "open_loop_current_a": (1.83, ("settings", "open_loop_current_a")),
    "base_load_w": (0.5, ("settings", "base_load_w")),
    "cold_tip_high_limit_k": (190.0, ("settings", "cold_tip_high_limit_k")),
    "cold_tip_low_limit_k": (110.0, ("settings", "cold_tip_low_limit_k")),
    "stability_band_k": (0.2, ("settings", "stability_band_k")),
    "saturation_limit_s": (60.0, ("settings", "saturation_limit_s")),
    "stall_min_drop_k": (2.0, ("settings", "stall_min_drop_k")),
}


def test_every_valued_tc_is_covered():
    valued = {n for n, tc in D.telecommands.items() if tc.valued and n != "mode"}
    assert valued == set(VALID)


@pytest.mark.parametrize("name", sorted(VALID))
def test_valued_tc_accepted_and_applied(name):
    g = core()
    value, (section, key) = VALID[name]
    assert g.state()[section][key] != value
    r = g.submit_tc(name, value)
    assert (r.accepted, r.code, r.sequence, r.value) == (True, "OK", 1, value)
    assert g.state()[section][key] == value
    hk = g.housekeeping(1.0)
    assert (hk["tc_accepted"], hk["tc_rejected"], hk["tc_sequence"], hk["last_tc"]) == (1, 0, 1, name)
    events = g.pop_events()
    assert [e.name for e in events] == ["TC_ACCEPTED"]
    assert f"TC #1 {name}" in events[0].message


def test_tc_effects_reach_targets():
    g = in_mode("IMAGING")
    for name, value in [("setpoint_k", 145.0), ("controller", "1dof"), ("kp", 7.5), ("ki", 0.2), ("filter_a", 0.9)]:
        assert g.submit_tc(name, value).accepted
    assert g.controller_targets() == {"mode": "closed_loop", "setpoint_k": 145.0, "structure": "1dof", "kp": 7.5,
                                      "ki": 0.2, "filter_a": 0.9, "open_loop_current_a": P["open_loop_current_a"]}
    assert g.submit_tc("base_load_w", 0.25).accepted
    assert g.load_injector_targets() == {"base_load_w": 0.25}
    assert g.submit_tc("mode", "STANDBY").accepted
    assert g.controller_targets()["setpoint_k"] == P["standby_setpoint_k"]
    assert g.submit_tc("mode", "OPEN_LOOP").accepted and g.submit_tc("open_loop_current_a", 1.69).accepted
    assert g.controller_targets()["mode"] == "open_loop"
    assert g.controller_targets()["open_loop_current_a"] == 1.69


def test_string_numbers_and_enum_case_accepted():
    g = core()
    assert g.submit_tc("kp", " 12.5 ").value == 12.5
    assert g.submit_tc("ki", "3e-1").value == pytest.approx(0.3)
    assert g.submit_tc("controller", "1DOF").value == "1dof"
    assert g.submit_tc("mode", "cooldown").value == "COOLDOWN"


def test_discrete_tcs():
    g = core()
    assert g.submit_tc("noop").accepted
    assert g.submit_tc("kp", -1).accepted is False
    r = g.submit_tc("reset_counters")
    assert r.accepted and r.sequence == 3
    hk = g.housekeeping(0.0)
    # reset zeroes both counters, then counts itself
    assert (hk["tc_accepted"], hk["tc_rejected"], hk["tc_sequence"]) == (1, 0, 3)
    assert "COUNTERS_RESET" in [e.name for e in g.pop_events()]


# ---- bad TCs: rejected with reason, nothing changes -------------------------------------------------------------
BAD = [
    ("warp", 1, "UNKNOWN", "unknown command"),
    ("", None, "UNKNOWN", "unknown command"),
    (None, None, "UNKNOWN", "unknown command"),
    (42, 1.0, "UNKNOWN", "unknown command"),
    ("KP", 1.0, "UNKNOWN", "unknown command"),
    ("kp", None, "FORMAT_ERROR", "needs an argument"),
    ("kp", "", "FORMAT_ERROR", "empty string"),
    ("kp", "ten", "FORMAT_ERROR", "expects a number"),
    ("kp", "1_0", "FORMAT_ERROR", "expects a number"),
    ("kp", True, "FORMAT_ERROR", "bool"),
    ("kp", [1.0], "FORMAT_ERROR", "list"),
    ("kp", {"v": 1}, "FORMAT_ERROR", "dict"),
    ("kp", b"1", "FORMAT_ERROR", "bytes"),
    ("kp", 1 + 2j, "FORMAT_ERROR", "complex"),
    ("kp", float("nan"), "NOT_FINITE", "not finite"),
    ("kp", float("inf"), "NOT_FINITE", "not finite"),
    ("kp", "-inf", "NOT_FINITE", "not finite"),
    ("kp", "NaN", "NOT_FINITE", "not finite"),
    ("kp", 10**400, "NOT_FINITE", "not finite"),
    ("kp", "1e999", "NOT_FINITE", "not finite"),
    ("kp", -0.1, "OUT_OF_RANGE", r"outside \[0, 100\]"),
    ("kp", 1e300, "OUT_OF_RANGE", "outside"),
    ("ki", 10.5, "OUT_OF_RANGE", "outside"),
    ("filter_a", 1.0, "OUT_OF_RANGE", r"outside \[0, 1\)"),
    ("open_loop_current_a", 2.6, "OUT_OF_RANGE", "outside"),
    ("open_loop_current_a", -1, "OUT_OF_RANGE", "outside"),
    ("setpoint_k", 90.0, "OUT_OF_RANGE", "outside"),
    ("controller", "3dof", "FORMAT_ERROR", "not one of"),
    ("controller", 1, "FORMAT_ERROR", "expects one of"),
    ("mode", False, "FORMAT_ERROR", "quote it"),
    ("mode", "SAFE", "FORMAT_ERROR", "not one of"),
    ("mode", "", "FORMAT_ERROR", "not one of"),
    ("noop", 1, "FORMAT_ERROR", "takes no argument"),
    ("noop", "", "FORMAT_ERROR", "takes no argument"),
    ("clear_safe", None, "MODE_ERROR", "not allowed in mode OFF"),
    ("mode", "IMAGING", "EXECUTION_ERROR", "OFF -> IMAGING is not allowed"),
    ("setpoint_k", 124.0, "EXECUTION_ERROR", "inside the cold-tip health limits"),
    ("cold_tip_high_limit_k", 145.0, "EXECUTION_ERROR", "inside the cold-tip health limits"),
    ("cold_tip_low_limit_k", 190.0, "EXECUTION_ERROR", "must be below"),
]


@pytest.mark.parametrize(("name", "value", "code", "match"), BAD)
def test_bad_tc_rejected_without_state_change(name, value, code, match):
    g = core()
    g.on_sample(0.0, {"cold_tip_k": 290.0, "current_a": 0.0})
    g.pop_events()
    before = g.state()
    hk_before = g.housekeeping(1.0)
    r = g.submit_tc(name, value)
    assert (r.accepted, r.code, r.value, r.sequence) == (False, code, None, 1)
    assert r.reason and re.search(match, r.reason), r.reason
    after = g.state()
    assert after["hk_sequence"] == before["hk_sequence"] + 1
    after["hk_sequence"] = before["hk_sequence"]
    assert after == before
    hk = g.housekeeping(1.0)
    changed = {k for k in hk if hk[k] != hk_before[k]}
    assert changed - {"last_tc"} == {"sequence", "tc_rejected", "tc_sequence", "last_tc_accepted"}
    assert hk["last_tc"] == (name if isinstance(name, str) else repr(name))
    assert (hk["tc_accepted"], hk["tc_rejected"]) == (0, 1)
    events = g.pop_events()
    assert [e.name for e in events] == ["TC_REJECTED"] and events[0].severity == "WARNING"


# ---- modes ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("src", [m for m in MODES])
@pytest.mark.parametrize("dst", ["OFF", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP"])
def test_transition_table(src, dst):
    g = in_mode(src)
    before = g.state()
    r = g.submit_tc("mode", dst)
    allowed = dst == src or dst in TRANSITIONS[src]
    assert r.accepted is allowed, r.reason
    assert g.mode == (dst if allowed else src)
    if not allowed:
        assert r.code == ("MODE_ERROR" if src == "SAFE" else "EXECUTION_ERROR")
        assert g.state() == before
    elif dst == src:
        assert r.reason == f"already in {src}" and g.state() == {**before, "accepted": before["accepted"] + 1}


def test_mode_profiles():
    expect = {"OFF": ("off", 0.0), "COOLDOWN": ("open_loop", P["cooldown.current_a"]),
              "STANDBY": ("closed_loop", None), "IMAGING": ("closed_loop", None),
              "OPEN_LOOP": ("open_loop", P["open_loop_current_a"]), "SAFE": ("open_loop", P["safe.current_a"])}
    for mode, (cmode, current) in expect.items():
        t = in_mode(mode).controller_targets()
        assert t["mode"] == cmode
        if current is not None:
            assert t["open_loop_current_a"] == current
        assert t["setpoint_k"] == (P["standby_setpoint_k"] if mode == "STANDBY" else P["setpoint_k"])


def test_cooldown_hands_over_to_imaging_in_band():
    g = in_mode("COOLDOWN")
    band, n = P["cooldown.handover_band_k"], P["cooldown.handover_persistence"]
    sp = P["setpoint_k"]
    t = 0.0
    for temp in (300.0, 200.0, sp + band + 0.01):
        t += 1
        g.on_sample(t, {"cold_tip_k": temp})
    for i in range(n):
        assert g.mode == "COOLDOWN", i
        t += 1
        g.on_sample(t, {"cold_tip_k": sp + band - 0.01})
    assert g.mode == "IMAGING"
    names = [e.name for e in g.pop_events()]
    assert names[:2] == ["COOLDOWN_HANDOVER", "MODE_CHANGED"]
    assert g.controller_targets()["mode"] == "closed_loop"


def test_handover_needs_consecutive_samples():
    g = in_mode("COOLDOWN")
    sp, band = P["setpoint_k"], P["cooldown.handover_band_k"]
    for i in range(10):
        g.on_sample(float(i), {"cold_tip_k": sp if i % 2 else sp + band + 1})
    assert g.mode == "COOLDOWN"


def test_safe_entered_and_left_only_by_clear_safe():
    g = in_mode("IMAGING")
    assert g.submit_tc("enter_safe").accepted
    assert g.mode == "SAFE" and g.housekeeping(0)["safe"] is True
    assert g.controller_targets()["open_loop_current_a"] == P["safe.current_a"]
    names = [e.name for e in g.pop_events()]
    assert "SAFE_ENTERED" in names and "MODE_CHANGED" in names
    for m in ("OFF", "STANDBY", "IMAGING"):
        assert g.submit_tc("mode", m).code == "MODE_ERROR"
    assert g.submit_tc("enter_safe").code == "MODE_ERROR"
    r = g.submit_tc("clear_safe")
    assert r.accepted and g.mode == P["safe.exit_mode"]
    assert "SAFE_LEFT" in [e.name for e in g.pop_events()]
    g2 = core(**{"safe.exit_mode": "STANDBY"})
    g2.submit_tc("enter_safe")
    g2.submit_tc("clear_safe")
    assert g2.mode == "STANDBY"


# ---- housekeeping -----------------------------------------------------------------------------------------------
def test_housekeeping_has_every_channel_and_sequence():
    g = core()
    packets = [g.housekeeping(float(i)) for i in range(5)]
    assert [p["sequence"] for p in packets] == [1, 2, 3, 4, 5]
    assert set(packets[0]) == set(D.telemetry)
    for name, ch in D.telemetry.items():
        v = packets[0][name]
        kinds = {"float": (float, int), "int": (int,), "bool": (bool,), "str": (str,)}[ch.kind]
        assert v is None or isinstance(v, kinds), name
    assert packets[0]["health"] == "STALE"  # nothing received yet
    g.on_sample(5.0, {"cold_tip_k": 295.0, "current_a": 0.0, "load_w": 0.1, "power_w": 0.0, "stroke_m": 0.0,
                      "filtered_setpoint_k": float("nan"), "saturated": False})
    hk = g.housekeeping(5.5)
    assert (hk["cold_tip_k"], hk["load_w"], hk["health"], hk["tm_invalid"]) == (295.0, 0.1, "OK", 0)
    assert hk["filtered_setpoint_k"] is None
    assert hk["sample_age_s"] == pytest.approx(0.5)
    assert g.tm_period_s == pytest.approx(1.0 / P["tm.rate_hz"])


def test_time_in_band_accumulates_in_closed_loop():
    g = in_mode("IMAGING")
    sp = P["setpoint_k"]
    for i in range(11):
        g.on_sample(float(i), {"cold_tip_k": sp + 0.05})
    assert g.housekeeping(10.0)["time_in_band_s"] == pytest.approx(10.0)
    g.on_sample(11.0, {"cold_tip_k": sp + 0.5})
    assert g.housekeeping(11.0)["time_in_band_s"] == 0.0


def test_absurd_telemetry_never_raises_and_is_counted():
    g = core()
    for i, tm in enumerate([{"cold_tip_k": float("nan")}, {"cold_tip_k": -5.0}, {"cold_tip_k": "hot"},
                            {"current_a": float("inf")}, {"load_w": "x"}, {"saturated": "yes"},
                            {"sensor_valid": 1}]):
        g.on_sample(float(i), tm)
    assert g.housekeeping(7.0)["tm_invalid"] == 7
    g.on_sample(3.0, {"cold_tip_k": 200.0})  # older than the last one: dropped
    assert g.housekeeping(7.0)["tm_invalid"] == 8
    with pytest.raises(ConfigError, match="unknown telemetry key"):
        g.on_sample(8.0, {"cold_tipk": 1.0})


def test_channel_limits_raise_health_level():
    g = in_mode("OPEN_LOOP")
    g.on_sample(0.0, {"cold_tip_k": 150.0, "current_a": 2.45})
    assert g.housekeeping(0.0)["health"] == "WARN"


def test_health_level_checks_every_channel_the_dictionary_limits():
    """The channels with limits are taken from the dictionary (once, at start): a limit on any channel counts."""
    data = yaml.safe_load((REPO / "config" / "tctm_dictionary.yaml").read_text())
    next(e for e in data["telemetry"] if e["name"] == "power_w").update(warn_high=10.0, error_high=20.0)
    g = GatewayCore(P, parse_dictionary(data, "dict"))
    assert g.submit_tc("mode", "OPEN_LOOP").accepted
    levels = []
    for t, power_w in enumerate((5.0, 15.0, 25.0, 5.0)):
        g.on_sample(float(t), {"cold_tip_k": 150.0, "current_a": 1.5, "power_w": power_w})
        levels.append(g.housekeeping(float(t))["health"])
    assert levels == ["OK", "WARN", "ERROR", "OK"]


def test_controller_targets_follow_mode_and_settings_and_are_copies():
    """The targets are kept between changes: each mode change and accepted TC shows at once; a caller's copy is
    its own."""
    g = in_mode("IMAGING")
    first = g.controller_targets()
    first["setpoint_k"] = 0.0
    assert g.controller_targets()["setpoint_k"] == P["setpoint_k"]
    assert g.submit_tc("setpoint_k", 150.0).accepted
    assert g.controller_targets()["setpoint_k"] == 150.0
    assert not g.submit_tc("kp", -1.0).accepted
    assert g.controller_targets()["kp"] == P["kp"]
    assert g.submit_tc("mode", "STANDBY").accepted
    assert g.controller_targets()["setpoint_k"] == P["standby_setpoint_k"]
    assert g.submit_tc("enter_safe").accepted
    assert g.controller_targets()["open_loop_current_a"] == P["safe.current_a"]


def test_bad_params_refused_naming_key():
    with pytest.raises(RangeError, match="filter_a"):
        core(filter_a=1.0)
    with pytest.raises(ConfigError, match="setpoint_k"):
        core(setpoint_k=190.0)  # above the cold-tip high limit 180 K
    with pytest.raises(RangeError, match="kp"):
        core(kp=math.inf)
    with pytest.raises(ConfigError, match="unknown parameter"):
        core(bogus=1)


def test_docs_transition_table_matches_code():
    doc = (REPO / "docs" / "tctm.md").read_text()
    rows = [line for line in doc.splitlines() if re.match(r"\| (OFF|COOLDOWN|STANDBY|IMAGING|OPEN_LOOP|SAFE) \| "
                                                          r"(=|yes|no) \|", line)]
    cols = ["OFF", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP"]
    assert len(rows) == len(MODES)
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        src = cells[0]
        for dst, cell in zip(cols, cells[1:], strict=True):
            assert cell == ("=" if dst == src else "yes" if dst in TRANSITIONS[src] else "no"), (src, dst)


def test_bad_params_file_refused_naming_key(tmp_path):
    from cryocooler_ros.tctm.params import load_gateway_params

    text = (REPO / "config" / "tctm_gateway.yaml").read_text().replace("kp: 10.0", "kp: 1000.0")
    f = tmp_path / "g.yaml"
    f.write_text(text)
    with pytest.raises(RangeError, match="kp"):
        load_gateway_params(f)
    f.write_text(text.replace("kp: 1000.0", "kpp: 10.0"))
    with pytest.raises(ConfigError, match="kpp"):
        load_gateway_params(f)


def test_open_loop_current_beyond_the_stroke_limit_is_refused_and_changes_nothing():
    """Over-stroke protection on the uplink: the predicted stroke is the plant's stroke per ampere at the present
    operating point times the commanded current."""
    g = core(**{"limits.max_stroke_m": 1.2e-3})
    before = g.settings["open_loop_current_a"]
    assert g.predicted_stroke_m(2.0) is None  # no driven stroke reported yet: nothing to predict, accepted
    g.on_sample(1.0, {"cold_tip_k": 145.0, "stroke_m": 1.0e-3, "drive_current_a": 1.6})  # 0.625 mm/A
    assert g.predicted_stroke_m(2.0) == pytest.approx(1.25e-3)
    n_rej = g.dispatcher.rejected
    res = g.submit_tc("open_loop_current_a", 2.0)
    assert not res.accepted and res.code == "OUT_OF_RANGE" and "stroke" in res.reason and "1.250 mm" in res.reason
    assert g.settings["open_loop_current_a"] == before and g.dispatcher.rejected == n_rej + 1
    res = g.submit_tc("open_loop_current_a", 1.9)  # 1.1875 mm: inside
    assert res.accepted and g.settings["open_loop_current_a"] == 1.9
