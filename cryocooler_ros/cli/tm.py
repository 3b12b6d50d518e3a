"""``cryocooler tm``: telemetry of the ``tctm_gateway``.

* ``cryocooler tm`` prints one line per housekeeping packet (``/cryocooler/tm/housekeeping``) until Ctrl-C or
  ``--count`` packets; ``--events`` also prints the events of ``/cryocooler/events``;
* ``cryocooler tm --once --json`` prints one housekeeping packet as a JSON object (every channel; an empty or
  non-finite value is ``null``). Exit status 3 when no packet arrives within ``--timeout-s``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

NAME = "tm"
HELP = "print live telemetry (housekeeping packets, events) of the tctm_gateway; --once --json for one packet"

HOUSEKEEPING_TOPIC = "/cryocooler/tm/housekeeping"
EVENTS_TOPIC = "/cryocooler/events"
EXIT_NO_TELEMETRY = 3
#: Channels of the one-line live view, in order.
LINE_CHANNELS = ("mode", "cold_tip_k", "setpoint_k", "filtered_setpoint_k", "current_a", "power_w", "load_w",
                 "controller", "tc_accepted", "tc_rejected", "health", "safe", "time_in_band_s")
_INT_CHANNELS = ("sequence", "tc_accepted", "tc_rejected", "tc_sequence", "samples", "tm_invalid")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--once", action="store_true", help="print one housekeeping packet and exit")
    parser.add_argument("--json", action="store_true", help="print packets as JSON objects (one per line)")
    parser.add_argument("--count", type=int, default=0, help="stop after this many packets (0 = until Ctrl-C)")
    parser.add_argument("--events", action="store_true", help="also print events (/cryocooler/events)")
    parser.add_argument("--timeout-s", type=float, default=10.0,
                        help="give up when no packet arrives for this long (wall time, s; default 10)")


def packet_dict(msg: Any) -> dict[str, Any]:
    """A housekeeping ``DiagnosticStatus`` as a JSON-ready dict: numbers, booleans, strings; counters as int;
    empty and non-finite values as ``None``; plus ``level`` (0 OK, 1 WARN, 2 ERROR, 3 STALE)."""
    from ..nodes.common import parse_state

    out: dict[str, Any] = {}
    for key, value in parse_state(msg).items():
        if value == "" or (isinstance(value, float) and not math.isfinite(value)):
            value = None
        elif key in _INT_CHANNELS and isinstance(value, float) and value.is_integer():
            value = int(value)
        out[key] = value
    out["level"] = int.from_bytes(msg.level, "little") if isinstance(msg.level, bytes) else int(msg.level)
    return out


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_line(packet: dict[str, Any]) -> str:
    """One line of the live view."""
    t = packet.get("time_s")
    head = f"#{packet.get('sequence', '?')} t={_fmt(t)} s"
    return head + " " + " ".join(f"{k}={_fmt(packet.get(k))}" for k in LINE_CHANNELS)


def format_event(msg: Any) -> str:
    """One event line: ``EVENT name [severity] message``."""
    from ..nodes.common import parse_state

    values = parse_state(msg)
    return f"EVENT {msg.name} [{values.get('severity', '?')}] t={_fmt(values.get('time_s'))} s: {msg.message}"


def run(args: argparse.Namespace) -> int:
    from diagnostic_msgs.msg import DiagnosticStatus

    from ..ros.client import GraphClient
    from ..ros.qos import EVENTS

    limit = 1 if args.once else max(0, args.count)
    shown = 0
    with GraphClient("cryocooler_tm") as client:
        box = client.subscribe(DiagnosticStatus, HOUSEKEEPING_TOPIC)
        events = client.subscribe(DiagnosticStatus, EVENTS_TOPIC, EVENTS) if args.events and not args.once else []
        while limit == 0 or shown < limit:
            if not client.spin_until(lambda: bool(box) or bool(events), args.timeout_s):
                print(f"cryocooler tm: no housekeeping on {HOUSEKEEPING_TOPIC} for {args.timeout_s:g} s",
                      file=sys.stderr)
                return EXIT_NO_TELEMETRY
            for ev in list(events):
                print(json.dumps({"event": ev.name, "message": ev.message}) if args.json else format_event(ev),
                      flush=True)
            events.clear()
            msgs, box[:] = list(box), []
            for msg in msgs:
                packet = packet_dict(msg)
                print(json.dumps(packet) if args.json else format_line(packet), flush=True)
                shown += 1
                if limit and shown >= limit:
                    break
    return 0
