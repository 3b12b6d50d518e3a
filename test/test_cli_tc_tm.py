"""``cryocooler tc`` / ``cryocooler tm`` against a running ``tctm_gateway`` (real time, default parameters).

The controller and the load injector are absent, so the gateway only warns that it cannot forward. Every TC goes
through the gateway's ``~/telecommand`` service, so unknown names and wrong types are counted too.
"""

from __future__ import annotations

import json
import subprocess

import pytest
from conftest import executable

from cryocooler_ros.cli import tc as tc_cli
from cryocooler_ros.tctm.dictionary import load_dictionary

CLI_TIMEOUT_S = 60.0


def cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([executable("cryocooler"), *argv], capture_output=True, text=True,
                          timeout=CLI_TIMEOUT_S, check=False)


def tc_json(*argv: str) -> tuple[int, dict]:
    proc = cli("tc", *argv, "--json")
    assert proc.stdout.strip(), proc.stderr
    return proc.returncode, json.loads(proc.stdout)


def tm_once() -> dict:
    proc = cli("tm", "--once", "--json")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


# -- pure parts ----------------------------------------------------------------------------------------------------
def test_typed_value_follows_the_dictionary():
    d = load_dictionary()
    assert tc_cli.typed_value(d, "setpoint_k", "140") == pytest.approx(140.0)
    assert isinstance(tc_cli.typed_value(d, "setpoint_k", "140"), float)
    assert isinstance(tc_cli.typed_value(d, "kp", 12), float)
    assert tc_cli.typed_value(d, "kp", "abc") == "abc"  # still sent, the gateway rejects and counts it
    assert tc_cli.typed_value(d, "controller", "1dof") == "1dof"
    assert tc_cli.typed_value(d, "bogus", "1") == "1"


def test_parse_reason():
    assert tc_cli.parse_reason("#12 rejected: kp expects a number") == (12, "kp expects a number")
    assert tc_cli.parse_reason("#3 accepted") == (3, "")
    assert tc_cli.parse_reason("parameter not declared") == (None, "parameter not declared")


def test_list_prints_every_telecommand():
    proc = cli("tc", "--list")
    assert proc.returncode == 0, proc.stderr
    names = {line.split()[0] for line in proc.stdout.splitlines()[1:] if line.strip()}
    assert names == set(load_dictionary().telecommands)
    rows = json.loads(cli("tc", "--list", "--json").stdout)
    assert [r["name"] for r in rows] == list(load_dictionary().telecommands)


# -- against the gateway -------------------------------------------------------------------------------------------
@pytest.mark.ros
def test_tc_verification_and_tm_counters(ros_nodes):
    ros_nodes("tctm_gateway", "tctm_gateway")
    rc, first = tc_json("noop")
    assert rc == 0 and first["accepted"] and first["command"] == "noop" and first["sequence"] == 1
    assert set(first) == {"command", "accepted", "reason", "sequence"}
    rc, second = tc_json("noop")
    assert rc == 0 and second["sequence"] == 2

    rc, sp = tc_json("setpoint_k", "150")
    assert rc == 0 and sp["accepted"], sp
    assert sp["sequence"] == 3 and sp["reason"].startswith("#3 accepted"), sp
    packet = tm_once()
    assert packet["imaging_setpoint_k"] == pytest.approx(150.0, abs=1e-9)
    assert packet["mode"] == "OFF"
    before = {k: packet[k] for k in ("imaging_setpoint_k", "standby_setpoint_k", "kp", "ki", "mode")}

    rejected = []
    for argv in (("setpoint_k", "nan"), ("setpoint_k", "1e9"), ("kp", "abc"), ("bogus", "1")):
        rc, res = tc_json(*argv)
        assert rc != 0 and not res["accepted"], res
        assert res["reason"], res
        rejected.append(res)
    assert "finite" in rejected[0]["reason"]
    assert "outside" in rejected[1]["reason"]
    assert "unknown command" in rejected[3]["reason"]
    assert [r["sequence"] for r in rejected] == [4, 5, 6, 7]

    packet = tm_once()
    assert packet["tc_accepted"] == 3
    assert packet["tc_rejected"] == 4
    assert {k: packet[k] for k in before} == before  # rejected TCs changed nothing
    for key in ("sequence", "mode", "cold_tip_k", "setpoint_k", "filtered_setpoint_k", "current_a", "load_w",
                "controller", "kp", "ki", "tc_accepted", "tc_rejected", "health", "safe"):
        assert key in packet

    text = cli("tc", "setpoint_k", "1e9")
    assert text.returncode == 1 and "rejected" in text.stdout


@pytest.mark.ros
def test_unknown_tc_is_counted_by_the_gateway(ros_nodes):
    ros_nodes("tctm_gateway", "tctm_gateway")
    rc, res = tc_json("bogus", "1")
    assert rc == 1 and not res["accepted"]
    assert res["sequence"] == 1 and "unknown command" in res["reason"], res
    rc, res = tc_json("noop", "1")  # an argument to a TC without one: sent, judged and counted by the gateway
    assert rc == 1 and res["sequence"] == 2 and "takes no argument" in res["reason"], res
    packet = tm_once()
    assert packet["tc_rejected"] == 2 and packet["tc_accepted"] == 0 and packet["tc_sequence"] == 2


@pytest.mark.ros
def test_tc_script_end_to_end(ros_nodes, tmp_path):
    ros_nodes("tctm_gateway", "tctm_gateway")
    script = tmp_path / "s.yaml"
    script.write_text(
        "name: cli_test\n"
        "steps:\n"
        "  - {tc: noop}\n"
        "  - {tc: setpoint_k, value: 141}\n"
        "  - wait: {until: \"imaging_setpoint_k == 141\", timeout_s: 10}\n"
        "  - {tc: kp, value: abc, on_reject: continue}\n"
        "  - {tc: ki, value: 0.5, after_s: 1}\n"
    )
    proc = cli("tc", "--script", str(script))
    assert "TC #2 setpoint_k 141 accepted" in proc.stdout, proc.stdout + proc.stderr
    assert "TC #3 kp abc rejected" in proc.stdout
    assert "TC #4 ki 0.5 accepted" in proc.stdout
    assert proc.returncode == 1  # completed, but with a rejected (continue) step
    packet = tm_once()
    assert packet["ki"] == pytest.approx(0.5, abs=1e-12) and packet["tc_rejected"] == 1

    stop = tmp_path / "stop.yaml"
    stop.write_text("steps:\n  - {tc: kp, value: 1e9}\n  - {tc: noop}\n")
    proc = cli("tc", "--script", str(stop))
    assert proc.returncode != 0 and "stopped" in proc.stdout and "noop" not in proc.stdout.split("rejected")[-1]
    assert tm_once()["tc_accepted"] == 3  # the noop after the stop was not sent
