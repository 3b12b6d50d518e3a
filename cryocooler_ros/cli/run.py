"""``cryocooler run [SCENARIO]``: the full graph on a scenario (default: config/scenarios/default.yaml)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NAME = "run"
HELP = "run the full node graph on a scenario (simulated time by default) and record it"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", default="default",
                        help="scenario file or name in config/scenarios (default: default)")
    parser.add_argument("--out", type=Path, help="output folder (default: ./runs/<scenario>-<time>)")
    parser.add_argument("--realtime", action="store_true", help="real time on ROS timers instead of lock-step")
    parser.add_argument("--rate", type=float, default=0.0,
                        help="lock-step pacing as a real-time factor (0 = as fast as possible)")
    parser.add_argument("--restart", action="store_true", help="restart a node that dies")
    parser.add_argument("--timeout", type=float, help="give up after this many wall seconds")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from ..runner import default_out_dir, run_scenario
    from ..scenario import load_scenario, scenario_path

    scenario = load_scenario(scenario_path(args.scenario))
    out = args.out or default_out_dir(scenario.name)
    result = run_scenario(scenario, out, realtime=args.realtime, rate=args.rate, progress=not args.quiet,
                          restart=args.restart, timeout_s=args.timeout)
    summary = {"scenario": scenario.name, "completed": result.completed, "sim_time_s": result.sim_time_s,
               "wall_time_s": round(result.wall_time_s, 3), "metrics": result.metrics, "files": result.files,
               "failures": result.failures}
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        m = result.metrics or {}
        print(f"scenario {scenario.name}: {'completed' if result.completed else 'NOT completed'}, "
              f"{result.sim_time_s:g} s simulated in {result.wall_time_s:.1f} s wall")
        for key in ("max_deviation_k", "time_in_band_s", "mean_power_w"):
            if key in m:
                print(f"  {key}: {m[key]}")
        for kind, path in result.files.items():
            print(f"  {kind}: {path}")
        for f in result.failures:
            print(f"  failure: {f.splitlines()[0]}")
    return 0 if result.completed and not result.failures else 1
