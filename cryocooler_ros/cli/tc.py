"""``cryocooler tc``: send telecommands to the ``tctm_gateway`` and print their verification.

* ``cryocooler tc --list`` prints the dictionary's telecommands (no ROS needed);
* ``cryocooler tc <command> [value] [--json]`` sends one TC through the gateway's TC service
  ``/tctm_gateway/telecommand`` (``rcl_interfaces/srv/SetParameters``, one parameter = one TC, see
  docs/tctm.md); exit status 0 when accepted, 1 when rejected, 3 when the gateway is unreachable;
* ``cryocooler tc --script FILE`` runs a YAML TC script on the graph's clock: the housekeeping packets
  (``/cryocooler/tm/housekeeping``) are the telemetry of the waits and their ``time_s`` the clock; each TC is sent
  as a single TC would be; exit status 0 only when the script completed.

The value typed on the command line is converted by the dictionary's argument kind (``140`` -> 140.0 for a float
TC, enums stay strings); a value that does not parse is still sent, so the gateway rejects and counts it.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from typing import Any

from ..tctm.dictionary import TcTmDictionary, load_dictionary
from ..tctm.script import ScriptRunner, load_script
from ..tctm.verification import TcResult

NAME = "tc"
HELP = "send a telecommand (or run a TC script) through the tctm_gateway and print its verification"

GATEWAY = "tctm_gateway"
HOUSEKEEPING_TOPIC = "/cryocooler/tm/housekeeping"
TC_SERVICE = "telecommand"
EXIT_REJECTED = 1
EXIT_USAGE = 2
EXIT_UNREACHABLE = 3
_SEQ_RE = re.compile(r"^\s*#(\d+)\s+(accepted|rejected)(?::\s*(.*))?$", re.DOTALL)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("command", nargs="?", help="telecommand name (see --list)")
    parser.add_argument("value", nargs="?", help="argument of a valued telecommand")
    parser.add_argument("--list", action="store_true", help="print the dictionary's telecommands and exit")
    parser.add_argument("--json", action="store_true", help="print JSON ({command, accepted, reason, sequence})")
    parser.add_argument("--script", metavar="FILE", help="run a YAML TC script on the graph's clock")
    parser.add_argument("--gateway", default=GATEWAY, help=f"gateway node name (default {GATEWAY})")
    parser.add_argument("--timeout-s", type=float, default=10.0,
                        help="wait this long for the gateway's services (wall time, s; default 10)")
    parser.add_argument("--tm-timeout-s", type=float, default=30.0,
                        help="--script: give up when no housekeeping packet arrives for this long (wall time, s)")


# -- values and verification ---------------------------------------------------------------------------------------
def typed_value(dictionary: TcTmDictionary, name: str, raw: Any) -> Any:
    """The value to send for ``raw``: a float for a float TC when it parses (``"140"`` -> 140.0, ``"nan"`` -> nan),
    otherwise ``raw`` unchanged (an enum, an unparsable string, an unknown TC), so the gateway judges it."""
    tc = dictionary.telecommands.get(name)
    if raw is None or isinstance(raw, bool) or tc is None or tc.kind != "float":
        return raw
    if isinstance(raw, (int, float)):
        return float(raw)
    if isinstance(raw, str):
        try:
            return float(raw)
        except ValueError:
            return raw
    return raw


def parse_reason(text: str) -> tuple[int | None, str]:
    """``("#7 rejected: out of range")`` -> ``(7, "out of range")``; ``(None, text)`` without a sequence."""
    m = _SEQ_RE.match(text or "")
    if not m:
        return None, text
    return int(m.group(1)), (m.group(3) or "")


def send_tc(client: Any, dictionary: TcTmDictionary, name: str, raw: Any = None, gateway: str = GATEWAY,
            timeout_s: float = 10.0) -> dict[str, Any]:
    """Send one TC through the gateway's ``~/telecommand`` service; returns ``{"command", "accepted", "reason",
    "sequence"}``.

    Every TC goes through that one service (``rcl_interfaces/srv/SetParameters``: one request parameter, name = TC
    name, value = argument, unset for none), so the gateway judges and counts everything, an unknown name or a
    wrong type included. ``reason`` is the gateway's full text (``#<seq> accepted`` / ``#<seq> rejected: <why>``);
    ``sequence`` is parsed from it. Raises ``TimeoutError`` when the gateway does not answer.
    """
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    value = typed_value(dictionary, name, raw)
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    resp = client.call(SetParameters, f"/{gateway.strip('/')}/{TC_SERVICE}", request, timeout_s)
    if len(resp.results) != 1:
        raise TimeoutError(f"gateway answered {len(resp.results)} results for one TC")
    accepted, reason = bool(resp.results[0].successful), str(resp.results[0].reason)
    sequence, _ = parse_reason(reason)
    return {"command": name, "accepted": accepted, "reason": reason, "sequence": sequence}


def format_verification(result: dict[str, Any], value: Any = None) -> str:
    """One line: ``TC #3 setpoint_k 150 accepted`` / ``TC #4 kp abc rejected: ...``."""
    seq = "#?" if result["sequence"] is None else f"#{result['sequence']}"
    _, why = parse_reason(result["reason"])
    shown = "" if value is None else f" {value}"
    verdict = "accepted" if result["accepted"] else "rejected"
    return f"TC {seq} {result['command']}{shown} {verdict}" + (f": {why}" if why else "")


# -- listing -------------------------------------------------------------------------------------------------------
def list_lines(dictionary: TcTmDictionary) -> list[str]:
    """The telecommand table as text lines (name, argument, allowed modes, description)."""
    rows = []
    for tc in dictionary.telecommands.values():
        modes = "all" if set(tc.modes) == set(dictionary.modes) else ",".join(tc.modes)
        rows.append((tc.name, tc.describe_argument(), modes, tc.description))
    widths = [max(len(r[i]) for r in [("TC", "ARGUMENT", "MODES", ""), *rows]) for i in range(3)]
    out = [f"{'TC':<{widths[0]}}  {'ARGUMENT':<{widths[1]}}  {'MODES':<{widths[2]}}  DESCRIPTION"]
    out += [f"{n:<{widths[0]}}  {a:<{widths[1]}}  {m:<{widths[2]}}  {d}" for n, a, m, d in rows]
    return out


def _list(dictionary: TcTmDictionary, as_json: bool) -> int:
    if as_json:
        print(json.dumps([{"name": tc.name, "type": tc.kind, "argument": tc.describe_argument(), "unit": tc.unit,
                           "min": tc.min, "max": tc.max, "choices": list(tc.choices), "modes": list(tc.modes),
                           "description": tc.description} for tc in dictionary.telecommands.values()]))
    else:
        print("\n".join(list_lines(dictionary)))
    return 0


# -- scripts -------------------------------------------------------------------------------------------------------
def packet_values(msg: Any) -> dict[str, Any]:
    """A housekeeping ``DiagnosticStatus`` as a dict (numbers as float, booleans, strings; empty -> ``None``)."""
    from ..nodes.common import parse_state

    return {k: (None if v == "" else v) for k, v in parse_state(msg).items()}


def run_script(client: Any, dictionary: TcTmDictionary, path: str, gateway: str = GATEWAY, timeout_s: float = 10.0,
               tm_timeout_s: float = 30.0, out: Any = None) -> int:
    """Run a TC script against the gateway; returns 0 when it completed, 1 otherwise (3: no telemetry/gateway)."""
    from diagnostic_msgs.msg import DiagnosticStatus

    out = out or sys.stdout
    runner = ScriptRunner(load_script(path, dictionary))
    box = client.subscribe(DiagnosticStatus, HOUSEKEEPING_TOPIC)
    print(f"script {runner.script.name or path}: {len(runner.script.steps)} steps", file=out, flush=True)
    while not runner.done:
        if not client.spin_until(lambda: len(box) > 0, tm_timeout_s):
            print(f"script: no housekeeping on {HOUSEKEEPING_TOPIC} for {tm_timeout_s:g} s; giving up",
                  file=out, flush=True)
            return EXIT_UNREACHABLE
        packet = packet_values(box[-1])  # the newest packet: the graph's present
        box.clear()
        t = packet.get("time_s")
        if not isinstance(t, float) or not math.isfinite(t):
            continue
        while not runner.done:
            actions = runner.step(t, packet)
            rel = t - (runner.start_s if runner.start_s is not None else t)
            tcs = []
            for action in actions:
                if action.kind == "tc":
                    tcs.append(action)
                else:
                    print(f"t={rel:.1f} s {action.kind}: {action.message}", file=out, flush=True)
            if not tcs:
                break
            action = tcs[0]
            try:
                res = send_tc(client, dictionary, action.command, action.value, gateway, timeout_s)
            except TimeoutError as exc:
                print(f"t={rel:.1f} s error: {exc}", file=out, flush=True)
                return EXIT_UNREACHABLE
            print(f"t={rel:.1f} s {format_verification(res, action.value)}", file=out, flush=True)
            _, why = parse_reason(res["reason"])
            result = TcResult(action.command, res["accepted"], why, -1 if res["sequence"] is None else res["sequence"],
                              typed_value(dictionary, action.command, action.value) if res["accepted"] else None,
                              "OK" if res["accepted"] else "REJECTED")
            for follow in runner.report(result, t):
                if follow.kind != "tc_result":
                    print(f"t={rel:.1f} s {follow.kind}: {follow.message}", file=out, flush=True)
    return 0 if runner.ok else EXIT_REJECTED


# -- entry point ---------------------------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> int:
    dictionary = load_dictionary()
    if args.list:
        return _list(dictionary, args.json)
    if not args.script and not args.command:
        print("cryocooler tc: give a telecommand, --list or --script FILE", file=sys.stderr)
        return EXIT_USAGE
    if args.script and args.command:
        print("cryocooler tc: give a telecommand or --script, not both", file=sys.stderr)
        return EXIT_USAGE
    from ..ros.client import GraphClient

    with GraphClient("cryocooler_tc") as client:
        if args.script:
            load_script(args.script, dictionary)  # refuse a bad script before waiting for the graph
            return run_script(client, dictionary, args.script, args.gateway, args.timeout_s, args.tm_timeout_s)
        started = time.monotonic()
        try:
            res = send_tc(client, dictionary, args.command, args.value, args.gateway, args.timeout_s)
        except TimeoutError as exc:
            print(f"cryocooler tc: gateway unreachable: {exc} ({time.monotonic() - started:.1f} s)", file=sys.stderr)
            return EXIT_UNREACHABLE
    if args.json:
        print(json.dumps(res))
    else:
        print(format_verification(res, args.value))
    return 0 if res["accepted"] else EXIT_REJECTED
