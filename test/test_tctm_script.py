"""TC scripts: strict file validation, the condition grammar, and the runner end to end on synthetic telemetry."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cryocooler_ros.errors import ConfigError
from cryocooler_ros.paramspec import defaults
from cryocooler_ros.tctm.dictionary import load_dictionary
from cryocooler_ros.tctm.gateway_core import GatewayCore
from cryocooler_ros.tctm.params import GATEWAY_PARAMS
from cryocooler_ros.tctm.script import ScriptRunner, load_script, parse_condition, parse_script
from cryocooler_ros.tctm.verification import TcResult

REPO = Path(__file__).resolve().parents[1]
D = load_dictionary(REPO / "config" / "tctm_dictionary.yaml")
P = defaults(GATEWAY_PARAMS)
CH = list(D.telemetry)


# ---- conditions -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "tm", "expect"),
    [
        ("abs(cold_tip_k - setpoint_k) < 0.1", {"cold_tip_k": 140.05, "setpoint_k": 140.0}, True),
        ("abs(cold_tip_k - setpoint_k) < 0.1", {"cold_tip_k": 139.8, "setpoint_k": 140.0}, False),
        ("cold_tip_k - setpoint_k <= 2", {"cold_tip_k": 141.0, "setpoint_k": 140.0}, True),
        ("cold_tip_k<150", {"cold_tip_k": 149.0}, True),
        ("cold_tip_k >= -1e3", {"cold_tip_k": 1.0}, True),
        ("abs(current_a) > 1", {"current_a": -2.0}, True),
        ("mode == 'IMAGING'", {"mode": "IMAGING"}, True),
        ('mode != "IMAGING"', {"mode": "IMAGING"}, False),
        ("safe == true", {"safe": True}, True),
        ("tc_rejected == 0", {"tc_rejected": 0}, True),
        ("cold_tip_k < setpoint_k", {"cold_tip_k": 139.0, "setpoint_k": 140.0}, True),
        ("cold_tip_k < 150", {"cold_tip_k": None}, False),
        ("cold_tip_k < 150", {}, False),
        ("cold_tip_k < 150", {"cold_tip_k": float("nan")}, False),
        ("cold_tip_k < 150", {"cold_tip_k": "cold"}, False),
        ("mode == 'IMAGING'", {"mode": 3}, False),
    ],
)
def test_condition(text, tm, expect):
    assert parse_condition(text, CH).evaluate(tm) is expect


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("__import__('os').system('true')", "cannot parse"),
        ("cold_tip_k < 1; rm", "cannot parse"),
        ("cold_tip_k", "cannot parse"),
        ("cold_tip_k << 1", "cannot parse"),
        ("abs(cold_tip_k - setpoint_k - x) < 1", "cannot parse"),
        ("max(cold_tip_k) < 1", "cannot parse"),
        ("cold_tipk < 1", "unknown telemetry channel.*cold_tipk"),
        ("cold_tip_k < foo", "unknown telemetry channel.*foo"),
        ("mode < 'IMAGING'", "only with == or !="),
        ("", "cannot parse"),
        (3, "expected a condition string"),
    ],
)
def test_bad_condition_refused(text, match):
    with pytest.raises(ConfigError, match=match):
        parse_condition(text, CH)


# ---- file validation --------------------------------------------------------------------------------------------
def test_example_script_loads():
    script = load_script(REPO / "config" / "scripts" / "example_imaging.yaml", D)
    assert script.name == "example_imaging" and len(script.steps) > 5


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({"steps": [{"tc": "noop", "vaule": 1}]}, r"steps\[0\]: unknown key\(s\) vaule"),
        ({"steps": [{"tc": "warp"}]}, r"steps\[0\]\.tc: unknown telecommand 'warp'"),
        ({"steps": [{"value": 1}]}, r"steps\[0\]: missing key\(s\) tc"),
        ({"steps": [{"tc": "noop", "at_s": 1, "after_s": 2}]}, "not both"),
        ({"steps": [{"tc": "noop", "at_s": -1}]}, r"at_s: expected a finite number of seconds >= 0"),
        ({"steps": [{"tc": "noop", "after_s": "soon"}]}, "after_s"),
        ({"steps": [{"tc": "noop", "on_reject": "panic"}]}, "on_reject"),
        ({"steps": [{"wait": {"until": "cold_tip_k < 1"}}]}, r"wait: missing key\(s\) timeout_s"),
        ({"steps": [{"wait": {"until": "cold_tip_k < 1", "timeout_s": 1, "forr_s": 2}}]}, "unknown key.*forr_s"),
        ({"steps": [{"wait": {"until": "bogus < 1", "timeout_s": 1}}]}, "unknown telemetry channel"),
        ({"steps": [{"wait": {"until": "cold_tip_k < 1", "timeout_s": 1}, "tc": "noop"}]}, "unknown key.*tc"),
        ({"steps": []}, "non-empty list"),
        ({"stepz": [{"tc": "noop"}]}, "unknown key"),
        ({"steps": ["noop"]}, "expected a mapping"),
        ([1, 2], "expected a mapping"),
    ],
)
def test_bad_script_refused_naming_key(doc, match):
    with pytest.raises(ConfigError, match=match):
        parse_script(doc, D)


def test_bad_yaml_script(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("steps: [\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_script(f, D)


# ---- runner -----------------------------------------------------------------------------------------------------
def result(cmd: str, ok: bool, seq: int) -> TcResult:
    return TcResult(cmd, ok, "ok" if ok else "no", seq, None, "OK" if ok else "OUT_OF_RANGE")


def test_runner_timing_and_reject_policy():
    script = parse_script({"steps": [
        {"tc": "noop"},
        {"tc": "kp", "value": 5, "at_s": 10},
        {"tc": "ki", "value": 99, "after_s": 5, "on_reject": "continue"},
        {"tc": "ki", "value": 99, "after_s": 5},
        {"tc": "noop"},
    ]}, D)
    r = ScriptRunner(script)
    sent: list[tuple[float, str]] = []
    t = 0.0
    seq = 0
    while not r.done and t < 100:
        for a in r.step(t, {}):
            if a.kind == "tc":
                seq += 1
                sent.append((t, a.command))
                r.report(result(a.command, a.command != "ki", seq), t)
                r.step(t, {})
        t += 1.0
    assert sent == [(0.0, "noop"), (10.0, "kp"), (15.0, "ki"), (20.0, "ki")]
    assert r.done and not r.ok


def _predictions(script, telemetry):
    """Run ``script`` on a 1 s grid; per tick: (what may_send_by(t) said at the previous tick, whether a TC went)."""
    r = ScriptRunner(script)
    out = []
    said = r.may_send_by(0.0)  # before the start (the gateway's hello)
    for i in range(60):
        t = float(i)
        sent = False
        for a in r.run_step(t, telemetry(t), lambda c, v: result(c, True, 1)):
            sent = sent or a.kind == "tc"
        out.append((t, said, sent))
        said = r.may_send_by(t + 1.0)
    return out


def test_may_send_by_predicts_every_scheduled_tc_exactly():
    """The gateway's look-ahead: a tick blocks only when a TC may be due by then; for timed steps the prediction
    is exact (True at exactly the ticks that send), never a miss."""
    script = parse_script({"steps": [
        {"tc": "noop", "at_s": 0},
        {"tc": "kp", "value": 5, "at_s": 10},
        {"tc": "ki", "value": 0.2, "after_s": 7.5},
        {"tc": "noop"},
    ]}, D)
    log = _predictions(script, lambda t: {})
    sent_at = [t for t, _, sent in log if sent]
    assert sent_at == [0.0, 10.0, 18.0]  # 17.5 s falls between ticks: the next one sends ki and then noop
    assert [t for t, said, _ in log if said] == sent_at


def test_may_send_by_is_conservative_during_a_wait():
    """A wait may end at any tick, so every tick of a wait is predicted (no TC after a wait is ever missed)."""
    script = parse_script({"steps": [
        {"wait": {"until": "cold_tip_k < 150", "timeout_s": 100}},
        {"tc": "noop"},
        {"tc": "noop", "after_s": 20},
    ]}, D)
    log = _predictions(script, lambda t: {"cold_tip_k": 160.0 - t})
    sent_at = [t for t, _, sent in log if sent]
    assert sent_at == [11.0, 31.0]
    assert all(said for t, said, sent in log if sent)
    assert all(said for t, said, _ in log if t <= 11.0)  # waiting: every tick
    assert not any(said for t, said, _ in log if 11.0 < t < 31.0 or t > 31.0)  # timed, then done


def test_runner_wait_for_and_timeout():
    script = parse_script({"steps": [
        {"wait": {"until": "cold_tip_k < 150", "for_s": 5, "timeout_s": 100}},
        {"tc": "noop"},
        {"wait": {"until": "cold_tip_k < 0", "timeout_s": 10, "on_timeout": "continue"}},
        {"wait": {"until": "cold_tip_k < 0", "timeout_s": 10}},
        {"tc": "noop"},
    ]}, D)
    r = ScriptRunner(script)
    log = []
    for i in range(200):
        temp = 160.0 - i if i != 15 else 170.0  # a blip resets the for_s timer
        for a in r.run_step(float(i), {"cold_tip_k": temp}, lambda c, v: result(c, True, 1)):
            log.append((a.kind, a.time_s))
        if r.done:
            break
    kinds = dict((k, t) for k, t in log if k in ("wait_done", "wait_timeout", "done"))
    first_done = next(t for k, t in log if k == "wait_done")
    assert first_done == 21.0  # below 150 from t = 11, blip at 15, held again from 16 for 5 s
    timeouts = [t for k, t in log if k == "wait_timeout"]
    assert timeouts == [31.0, 41.0]
    assert kinds["done"] == 41.0 and r.done and not r.ok
    assert sum(1 for k, _ in log if k == "tc") == 1


class SyntheticPlant:
    """First-order cold tip: towards 300 K when off, towards T_ss(I) in open loop, towards the set-point in closed
    loop (a stand-in for plant + controller, for testing the gateway logic only)."""

    TAU_S = 60.0

    def __init__(self) -> None:
        self.temp_k = 300.0

    def step(self, dt: float, targets: dict) -> dict:
        if targets["mode"] == "off":
            goal, current = 300.0, 0.0
        elif targets["mode"] == "open_loop":
            current = targets["open_loop_current_a"]
            goal = 151.3 - (current - 1.55) * (151.3 - 139.5) / (1.83 - 1.55)
        else:
            goal, current = targets["setpoint_k"], 1.6
        self.temp_k += (goal - self.temp_k) * (1 - math.exp(-dt / self.TAU_S))
        return {"cold_tip_k": self.temp_k, "current_a": current, "filtered_setpoint_k": targets["setpoint_k"],
                "saturated": False, "load_w": 0.0, "power_w": 5.0, "stroke_m": 0.004}


def test_example_script_end_to_end():
    core = GatewayCore(P, D)
    plant = SyntheticPlant()
    runner = ScriptRunner(load_script(REPO / "config" / "scripts" / "example_imaging.yaml", D))
    t, dt = 0.0, 1.0
    log = []
    hk = core.housekeeping(t)
    while not runner.done and t < 20000:
        t += dt
        core.on_sample(t, plant.step(dt, core.controller_targets()))
        hk = core.housekeeping(t)
        log += runner.run_step(t, hk, lambda c, v, now=t: core.submit_tc(c, v, now))
    assert runner.done and runner.ok, [a.message for a in log if not a.ok]
    hk = core.housekeeping(t)
    results = [a for a in log if a.kind == "tc_result"]
    assert all(a.ok for a in results)
    assert hk["tc_accepted"] == len(results) and hk["tc_rejected"] == 0
    assert hk["mode"] == "STANDBY" and hk["setpoint_k"] == P["standby_setpoint_k"]
    assert hk["imaging_setpoint_k"] == 141.0 and hk["kp"] == 12.0
    assert hk["time_in_band_s"] >= 60.0
    events = [e.name for e in core.pop_events()]
    assert "COOLDOWN_HANDOVER" in events and "SAFE_ENTERED" not in events


def test_script_stops_on_rejection():
    core = GatewayCore(P, D)
    script = parse_script({"steps": [{"tc": "mode", "value": "IMAGING"}, {"tc": "noop"}]}, D)
    runner = ScriptRunner(script)
    log = runner.run_step(0.0, core.housekeeping(0.0), core.submit_tc)
    assert runner.done and not runner.ok
    assert [a.kind for a in log] == ["tc", "tc_result", "done"]
    assert core.dispatcher.accepted == 0 and core.dispatcher.rejected == 1
