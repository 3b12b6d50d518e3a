"""``cryocooler scenario``: ``list`` the shipped scenarios, ``run FILE`` one and print its metrics.

``run`` records the scenario on the full graph (:func:`cryocooler_ros.runner.run_scenario`: MCAP, housekeeping
CSV, plots, summary.json), then prints the metrics computed from the recording
(:func:`cryocooler_ros.run_metrics.scenario_metrics`): step metrics per set-point step and per load change, the max
deviation from the set-point in closed loop, the time in the +-0.1 K band and the mean electrical power.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

NAME = "scenario"
HELP = "list the shipped scenarios, or run one on the graph and print its metrics (--json)"

_STEP_KEYS = ("peak_time_s", "overshoot_k", "settling_time_s", "rise_time_s")
_DIST_KEYS = ("peak_deviation_k", "peak_time_s", "settling_time_s")


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``list`` and ``run`` actions."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    lst = sub.add_parser("list", help="the scenarios in config/scenarios with their descriptions")
    lst.add_argument("--json", action="store_true", help="print a JSON list")
    r = sub.add_parser("run", help="run one scenario (file or name in config/scenarios) and print its metrics")
    r.add_argument("file", help="scenario file, or the name of one in config/scenarios")
    r.add_argument("--out", type=Path, help="output folder (default: ./runs/<scenario>-<time>)")
    r.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.add_argument("--timeout", type=float, help="give up after this many wall seconds")


def _list(args: argparse.Namespace) -> int:
    from ..scenario import load_scenario, shipped_scenarios

    rows = []
    for path in shipped_scenarios():
        s = load_scenario(path)
        rows.append({"name": s.name, "duration_s": s.duration_s, "description": s.description, "path": str(path)})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        width = max((len(r["name"]) for r in rows), default=4)
        for r in rows:
            print(f"{r['name']:<{width}}  {r['duration_s']:7g} s  {r['description']}")
    return 0


def _num(v: Any, unit: str, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f} {unit}".rstrip()


def _print_metrics(m: dict[str, Any]) -> None:
    for st in m.get("setpoint_steps", []):
        print(f"  set-point step at {st['t_s']:g} s, {st['from_k']:g} -> {st['to_k']:g} K: "
              + ", ".join(f"{k} {_num(st.get(k), '')}" for k in _STEP_KEYS if k in st))
    for d in m.get("disturbances", []):
        print(f"  load change at {d['t_s']:g} s, {d['from_w']:g} -> {d['to_w']:g} W "
              f"({'closed' if d.get('closed_loop') else 'open'} loop): "
              + ", ".join(f"{k} {_num(d.get(k), '')}" for k in _DIST_KEYS if k in d))
    print(f"  max deviation (closed loop): {_num(m.get('max_deviation_k'), 'K', 3)}")
    print(f"  time in the +-{m.get('band_k', 0.1):g} K band: {_num(m.get('time_in_band_s'), 's', 1)} "
          f"({_num(None if m.get('time_in_band_fraction') is None else 100 * m['time_in_band_fraction'], '%', 1)}"
          " of closed loop)")
    print(f"  mean electrical power: {_num(m.get('mean_power_w'), 'W', 3)} "
          f"(closed loop {_num(m.get('mean_power_closed_loop_w'), 'W', 3)})")


def _run(args: argparse.Namespace) -> int:
    from ..runner import default_out_dir, run_scenario
    from ..scenario import load_scenario, scenario_path

    scenario = load_scenario(scenario_path(args.file))
    out = args.out or default_out_dir(scenario.name)
    result = run_scenario(scenario, out, progress=not (args.quiet or args.json), timeout_s=args.timeout)
    summary = {"scenario": scenario.name, "completed": result.completed, "sim_time_s": result.sim_time_s,
               "wall_time_s": round(result.wall_time_s, 3), "out_dir": str(result.out_dir),
               "metrics": result.metrics, "files": result.files, "failures": result.failures}
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        print(f"scenario {scenario.name}: {'completed' if result.completed else 'NOT completed'}, "
              f"{result.sim_time_s:g} s simulated in {result.wall_time_s:.1f} s wall; outputs in {result.out_dir}")
        _print_metrics(result.metrics or {})
        for f in result.failures:
            print(f"  failure: {f.splitlines()[0]}")
    return 0 if result.completed and not result.failures and result.metrics else 1


def run(args: argparse.Namespace) -> int:
    """``list`` or ``run``; exit status 1 if the run did not complete or produced no metrics."""
    return _list(args) if args.action == "list" else _run(args)
