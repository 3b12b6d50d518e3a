"""``cryocooler bench``: graph speed-up, determinism, real-time latency/jitter, model speed, bring-up, memory."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

NAME = "bench"
HELP = "benchmark the graph and the model (figures only, never pass/fail); run it inside scripts/netns_exec.sh"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="shorter runs (10 min simulated, 8 s real time)")
    parser.add_argument("--keep", type=Path, default=None, help="keep the runs in this folder")
    parser.add_argument("--only", action="append", choices=("graph_speedup", "realtime", "model"),
                        help="measure only this group (repeatable; default: all)")


def _fmt(v: Any, unit: str = "", digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}{unit}"


def run(args: argparse.Namespace) -> int:
    """Measure and print; exit status 0 (a benchmark does not fail on timing)."""
    from ..bench import run_bench

    data = run_bench(quick=args.quick, out=sys.stderr, work_dir=args.keep,
                     only=tuple(args.only) if args.only else None)
    if args.json or args.only:
        print(json.dumps(data, indent=2))
        return 0
    print(f"graph speed-up ({data['speedup_scenario_s']:g} s closed loop, recording): "
          f"{_fmt(data['graph_speedup'], 'x', 0)} (second run {_fmt(data['graph_speedup_second_run'], 'x', 0)})")
    print(f"deterministic (two runs, identical housekeeping CSV): {data['deterministic']}")
    lat, proc = data["latency_ms"], data["processing_latency_ms"]
    print(f"real time ({data['realtime_s']:g} s): sample -> command median {_fmt(lat['median'], ' ms')}, "
          f"p99 {_fmt(lat['p99'], ' ms')}; from the sample stamp median {_fmt(proc['median'], ' ms')}")
    print(f"controller period jitter p99 {_fmt(data['jitter_ms']['p99'], ' ms')}")
    print(f"model 20-min cool-down: fast path {_fmt(data['model_cooldown_s'], ' s', 3)}, solve_ivp "
          f"{_fmt(data['solve_ivp_cooldown_s'], ' s', 3)} (fast path {_fmt(data['model_speedup_vs_solve_ivp'], 'x')})")
    print(f"bring-up to first closed-loop command: {_fmt(data['bringup_s'], ' s')}")
    print("RSS per node: " + ", ".join(f"{k} {v:.0f} MiB" for k, v in data["rss_mib_per_node"].items()))
    return 0
