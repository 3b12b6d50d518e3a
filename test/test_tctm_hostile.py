"""Hostile and malformed telecommands (property-based): no crash, no invalid TC accepted, a rejected TC changes
nothing, counters exact — also over bursts of 1000 TCs with telemetry interleaved."""

from __future__ import annotations

import math
import random
import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cryocooler_ros.paramspec import defaults
from cryocooler_ros.tctm.dictionary import load_dictionary
from cryocooler_ros.tctm.gateway_core import GatewayCore
from cryocooler_ros.tctm.params import GATEWAY_PARAMS

REPO = Path(__file__).resolve().parents[1]
D = load_dictionary(REPO / "config" / "tctm_dictionary.yaml")
P = defaults(GATEWAY_PARAMS)
NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")

names = st.one_of(
    st.sampled_from(list(D.telecommands)),
    st.text(max_size=20),
    st.sampled_from(["MODE", " kp", "kp ", "noop\n", "setpoint", "__class__", "0"]),
    st.none(), st.integers(), st.floats(), st.binary(max_size=4),
)
edge_floats = st.sampled_from([0.0, -0.0, 1.0, 0.98, 0.999999, 1.0 - 1e-16, 2.5, 2.5000001, 100.0, 100.0001, 10.0,
                               120.0, 119.999, 140.0, 150.0, 200.0, 1e308, -1e308, 5e-324, math.nan, math.inf,
                               -math.inf])
values = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True), edge_floats,
    st.text(max_size=12), st.sampled_from(["", " ", "nan", "-inf", "Infinity", "1e999", "1_0", "0x10", "1,5",
                                           "140", " 0.5 ", ".5", "5.", "+2", "--1", "1e-3"]),
    st.sampled_from(["OFF", "off", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP", "SAFE", "1dof", "2DOF", "3dof"]),
    st.lists(st.floats(), max_size=2), st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
    st.binary(max_size=3), st.complex_numbers(max_magnitude=10),
)


def syntactically_valid(name, value) -> bool:
    """Independent oracle of the argument rules in docs/tctm.md (not the code under test)."""
    if not isinstance(name, str) or name not in D.telecommands:
        return False
    tc = D.telecommands[name]
    if tc.kind == "none":
        return value is None
    if tc.kind == "enum":
        return isinstance(value, str) and value.strip().lower() in [c.lower() for c in tc.choices]
    if isinstance(value, bool):
        return False
    if isinstance(value, str):
        if not NUMBER.fullmatch(value.strip()):
            return False
        x = float(value.strip())
    elif isinstance(value, (int, float)):
        try:
            x = float(value)
        except OverflowError:
            return False
    else:
        return False
    if not math.isfinite(x):
        return False
    lo_ok = x > tc.min if tc.min_exclusive else x >= tc.min
    hi_ok = x < tc.max if tc.max_exclusive else x <= tc.max
    return lo_ok and hi_ok


def invariants(g: GatewayCore) -> None:
    s = g.settings
    assert s["cold_tip_low_limit_k"] < s["setpoint_k"] < s["cold_tip_high_limit_k"]
    assert s["cold_tip_low_limit_k"] < s["standby_setpoint_k"] < s["cold_tip_high_limit_k"]
    for name, value in s.items():
        assert syntactically_valid(name, value), (name, value)
    t = g.controller_targets()
    assert 0.0 <= t["open_loop_current_a"] <= 2.5 and 0.0 <= t["filter_a"] < 1.0


def check_one(g: GatewayCore, name, value, expect: dict) -> None:
    before = g.state()
    mode_before = g.mode
    r = g.submit_tc(name, value)
    expect["sequence"] += 1
    assert r.sequence == expect["sequence"]
    assert isinstance(r.reason, str) and r.reason
    if r.accepted:
        assert syntactically_valid(name, value), (name, value, r)
        assert mode_before in D.telecommands[name].modes
        if name == "reset_counters":
            expect["accepted"], expect["rejected"] = 1, 0
        else:
            expect["accepted"] += 1
        if D.telecommands[name].valued and name != "mode":
            assert g.settings[name] == r.value
    else:
        expect["rejected"] += 1
        assert r.value is None and r.code != "OK"
        assert g.state() == before
    assert (g.dispatcher.accepted, g.dispatcher.rejected) == (expect["accepted"], expect["rejected"])
    invariants(g)


@settings(max_examples=400, deadline=None)
@given(name=names, value=values, start=st.sampled_from(["OFF", "COOLDOWN", "IMAGING", "SAFE"]))
def test_single_hostile_tc(name, value, start):
    g = GatewayCore(P, D)
    for m in {"OFF": [], "COOLDOWN": ["COOLDOWN"], "IMAGING": ["COOLDOWN", "IMAGING"]}.get(start, []):
        g.submit_tc("mode", m)
    if start == "SAFE":
        g.submit_tc("enter_safe")
    expect = {"sequence": g.dispatcher.sequence, "accepted": g.dispatcher.accepted,
              "rejected": g.dispatcher.rejected}
    check_one(g, name, value, expect)


_FLOAT_TCS = [n for n, tc in D.telecommands.items() if tc.kind == "float"]
_POOL_VALUES = [None, True, False, "", " ", "nan", "-inf", "1e999", "abc", "OFF", "IMAGING", "2dof", "1dof",
                math.nan, math.inf, -math.inf, 10**400, -1, 0, 0.5, 0.98, 1.0, 2.4, 2.6, 10.0, 100.5, 130.0,
                145.0, 150.0, 181.0, [1.0], {"a": 1}, b"1"]
_POOL_NAMES = [*D.telecommands, "warp", "", "MODE", None, 7]


def _random_tc(rng):
    """A TC drawn from a mix of plausible and hostile commands (a burst generator seeded by hypothesis)."""
    kind = rng.random()
    if kind < 0.25:
        return "mode", rng.choice(["OFF", "COOLDOWN", "STANDBY", "IMAGING", "OPEN_LOOP", "SAFE", "imaging"])
    if kind < 0.35:
        return rng.choice(["noop", "clear_safe", "enter_safe", "reset_counters"]), None
    if kind < 0.65:
        return rng.choice(_FLOAT_TCS), rng.uniform(-10.0, 400.0)
    return rng.choice(_POOL_NAMES), rng.choice(_POOL_VALUES)


@settings(max_examples=10, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**64 - 1), hostile=st.lists(st.tuples(names, values), max_size=40),
       temps=st.lists(st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True), st.floats(100, 320)),
                      min_size=1, max_size=20))
def test_burst_of_1000_tcs(seed, hostile, temps):
    rng = random.Random(seed)
    burst = [_random_tc(rng) for _ in range(1000 - len(hostile))]
    for tc in hostile:
        burst.insert(rng.randrange(len(burst) + 1), tc)
    g = GatewayCore(P, D)
    expect = {"sequence": 0, "accepted": 0, "rejected": 0}
    hk_seq = 0
    verdicts = {True: 0, False: 0}
    for i, (name, value) in enumerate(burst):
        check_one(g, name, value, expect)
        verdicts[g.dispatcher.last.accepted] += 1
        temp = temps[i % len(temps)]
        if temp is not None:
            g.on_sample(float(i), {"cold_tip_k": temp, "current_a": 1.0, "saturated": False})
        if i % 10 == 0:
            hk = g.housekeeping(float(i))
            hk_seq += 1
            assert hk["sequence"] == hk_seq
            assert (hk["tc_accepted"], hk["tc_rejected"], hk["tc_sequence"]) == (
                expect["accepted"], expect["rejected"], expect["sequence"])
            assert hk["health"] in ("OK", "WARN", "ERROR", "STALE")
    assert expect["sequence"] == len(burst) == 1000
    assert verdicts[True] > 0 and verdicts[False] > 0  # the burst exercised both outcomes
    assert all(e.name in D.events for e in g.pop_events())
